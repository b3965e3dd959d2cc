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


def test_pattern_of_points_appended():
    """RowPattern.extended (equal and different widths) is the pattern of the stacked maps."""
    rng = np.random.default_rng(5)
    for w_old, w_new in ((4, 4), (3, 5), (5, 2)):
        a, b = random_maps(rng, 40, 30, width=w_old), random_maps(rng, 9, 30, width=w_new)
        stacked = [sp.vstack([x, y], format="csr") for x, y in ((a.L, b.L), (a.K, b.K), (a.D, b.D))]
        got = a.pattern().extended(b.pattern())
        cols, vals, nnz = reference_pattern(*stacked)
        w = got.cols.shape[1]  # (the wider part's width, which may exceed the stacked rows' widest)
        assert w >= cols.shape[1] and not got.cols[:, cols.shape[1]:].any()
        assert np.array_equal(got.cols[:, :cols.shape[1]], cols) and np.array_equal(got.nnz, nnz)
        for m, v in enumerate((got.Lv, got.Kv, got.Dv)):
            assert np.array_equal(v[:, :cols.shape[1]], vals[m]) and not v[:, cols.shape[1]:].any()


def test_row_sums_are_numpys():
    """The norms' row sums are numpy's sum(axis=1) bit for bit, at every width (with zeros, as
    the padding gives, and magnitudes far apart, where the order of the additions shows)."""
    rng = np.random.default_rng(2)
    for w in range(1, 11):
        for P in (0, 1, 7, 3000):
            a = np.abs(rng.standard_normal((P, w)) * 10.0 ** rng.integers(-9, 9, (P, w)))
            a[rng.random((P, w)) < 0.3] = 0.0
            assert rowsmod._row_sums(a).tobytes() == a.sum(axis=1).tobytes()


def test_point_flags_from_scipy():
    """pinned, pinned_slope and free against scipy's per-row entry counts."""
    rng = np.random.default_rng(4)
    for empty_d in (False, True):
        maps = random_maps(rng, 200, 50, width=3, empty_d=empty_d)
        pts = rowsmod.Points.at(np.zeros(200, int), np.zeros(200), np.zeros(200), maps, (), np.zeros(200),
                                np.ones(200))
        nl, nk, nd = (M.getnnz(axis=1) for M in (maps.L, maps.K, maps.D))
        assert np.array_equal(pts.pinned, nk == 0)
        assert np.array_equal(pts.pinned_slope, (nk == 0) & (nd == 0))
        assert np.array_equal(pts.free, (nl > 0) | (nk > 0))
        assert (nk == 0).any() and (nl > 0)[nk == 0].any()  # (both kinds of pinned point occur)


def _random_rows_matrix(rng, m, n, empty_rows=False):
    M = sp.random(m, n, density=0.05, format="csr", random_state=rng,
                  data_rvs=lambda k: rng.standard_normal(k) * 10.0 ** rng.integers(-12, 12, k))
    if not empty_rows:
        M = (M + sp.csr_matrix((rng.standard_normal(m), (np.arange(m), rng.integers(0, n, m))), shape=(m, n))).tocsr()
    M.sum_duplicates()
    M.indices, M.indptr = M.indices.astype(np.int32), M.indptr.astype(np.int32)
    return M


@pytest.mark.parametrize("empty_rows", [False, True])
def test_normalised_rows_against_scipy(empty_rows):
    """Rows scaled to unit max-norm: scipy's row maxima and its diagonal product, bit for bit
    (each entry is one product by its row's 1 / max), empty and all-zero rows left as they are."""
    from jointtime.qp import QPSolver
    rng = np.random.default_rng(6)
    for m, n in ((1, 3), (50, 20), (900, 200)):
        M = _random_rows_matrix(rng, m, n, empty_rows)
        rhs = rng.standard_normal(m)
        norm = abs(M).max(axis=1).toarray().ravel()
        norm[norm == 0] = 1.0
        want = (sp.diags(1.0 / norm) @ M).tocsr()
        got, rhs_got = QPSolver._normalise_rows(M, rhs)
        assert np.array_equal(got.toarray(), want.toarray())
        assert np.array_equal(rhs_got, rhs / norm)
        assert np.array_equal(got.indices, M.indices) and np.array_equal(got.indptr, M.indptr)


def test_upper_triangle_check_against_scipy():
    """QPSolver._upper is scipy's ``P == triu(P)`` (pattern-wise), with and without empty columns."""
    from jointtime.qp import QPSolver
    rng = np.random.default_rng(8)
    for n in (1, 5, 60):
        for _ in range(20):
            P = sp.random(n, n, density=0.2, format="csc", random_state=rng)
            if rng.random() < 0.5:
                P = (P + sp.identity(n, format="csc")).tocsc()
            if rng.random() < 0.5:
                P = sp.triu(P, format="csc")
            P.sum_duplicates()
            want = sp.tril(P, -1, format="csc").nnz == 0
            assert QPSolver._upper(P) == want
