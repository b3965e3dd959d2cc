"""The rows' pattern, the working set's matrix and the QP's preparation against independent
computations: per-row references from scipy's dense arrays and scipy's own operators."""

import numpy as np
import pytest
import scipy.sparse as sp

import jointtime
from jointtime import rows as rowsmod
from jointtime.rows import SampleMaps
from jointtime.scp import grid as gridmod
from jointtime.scp.options import Options
from jointtime.scp.problem import Problem


def reference_pattern(L, K, D):
    """Each point's columns in any of the maps, sorted and padded with 0, and each map's
    values there from its dense array: one row at a time."""
    mats = (L, K, D)
    dense = [M.toarray() for M in mats]
    per = [sorted(set().union(*(M.indices[M.indptr[i]:M.indptr[i + 1]].tolist() for M in mats)))
           for i in range(L.shape[0])]
    w = max([1] + [len(c) for c in per])
    cols = np.zeros((len(per), w), np.int32)
    vals = np.zeros((3, len(per), w))
    for i, c in enumerate(per):
        cols[i, :len(c)] = c
        for m in range(3):
            vals[m, i, :len(c)] = dense[m][i, c]
    return cols, vals, np.array([len(c) for c in per])


def assert_pattern(pat, L, K, D):
    cols, vals, nnz = reference_pattern(L, K, D)
    assert np.array_equal(pat.cols, cols) and pat.cols.dtype == np.int32
    for m, v in enumerate((pat.Lv, pat.Kv, pat.Dv)):
        assert np.array_equal(v, vals[m])
    assert np.array_equal(pat.nnz, nnz)


def random_maps(rng, P, nx, width=4, empty_d=False):
    """CSR maps with each row's entries in a window of ``width`` columns (as a cell's unknowns),
    some rows empty."""
    def one(density):
        base = rng.integers(0, nx - width, P)
        mask = rng.random((P, width)) < density
        r, c = np.nonzero(mask)
        M = sp.csr_matrix((rng.standard_normal(len(r)), (r, base[r] + c)), shape=(P, nx))
        M.indices = M.indices.astype(np.int32)
        M.indptr = M.indptr.astype(np.int32)
        return M
    L, K = one(0.6), one(0.5)
    D = rowsmod.empty_csr((P, nx)) if empty_d else one(0.3)
    z = np.zeros(P)
    return SampleMaps(L, z, K, z, D, z)


@pytest.mark.parametrize("empty_d", [False, True])
def test_pattern_against_dense_rows(empty_d):
    rng = np.random.default_rng(3)
    for P, nx in ((1, 10), (7, 12), (60, 40), (300, 101)):
        maps = random_maps(rng, P, nx, empty_d=empty_d)
        assert_pattern(maps.pattern(), maps.L, maps.K, maps.D)


@pytest.mark.parametrize("jerk", [False, True])
def test_first_points_pattern_from_the_grid(jerk):
    """A problem's first sample points carry the grid's pattern, which is that of their maps,
    and it stays so for a second problem on the same (cached) grid."""
    rb = jointtime.load_robot("panda")
    rng = np.random.default_rng([7, 1])
    for _ in range(2):
        W = rb.random_waypoints(3, rng)
        path = jointtime.JointPath.from_waypoints(W)
        lim = rb.limits if jerk else rb.limits.without_jerk()
        for _ in range(2):  # (the second on the cached grid)
            prob = Problem(gridmod.UnitPath(path), lim.constraints, "continuous", Options(), (0.0, 0.0, 0.0, 0.0))
            pts = prob.pts
            assert_pattern(pts.pattern, pts.L, pts.K, pts.D)
            assert not any(a.flags.writeable for a in pts.pattern)  # (shared by the grid's problems)
