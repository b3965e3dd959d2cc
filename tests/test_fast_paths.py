"""Fast paths of the per-call code against the general ones: the sparse helpers of jointtime.rows
against scipy's own constructors and operators, q' and q'' evaluated together against apart."""

import numpy as np
import pytest
import scipy.sparse as sp

from jointtime import rows


def _random_csr(rng, m, n, density):
    M = sp.random(m, n, density, format="csr", random_state=rng)
    M.sum_duplicates()
    return sp.csr_matrix((M.data, M.indices.astype(np.int32), M.indptr.astype(np.int32)), shape=M.shape)


@pytest.mark.parametrize("shape", [(0, 5), (7, 1), (40, 30), (300, 200)])
def test_assembled_matrices_are_scipy_matrices(shape):
    rng = np.random.default_rng(3)
    M = _random_csr(rng, *shape, 0.05)
    A = rows.csr(M.data, M.indices, M.indptr, M.shape)
    assert type(A) is sp.csr_matrix and A.shape == M.shape
    np.testing.assert_array_equal(A.toarray(), M.toarray())
    # operations that read the structure (transpose, products, slicing, conversion) agree
    np.testing.assert_array_equal((A.T @ A).toarray(), (M.T @ M).toarray())
    np.testing.assert_array_equal(A[::2].toarray(), M[::2].toarray())
    C = rows.to_csc(A)
    ref = M.tocsc()
    assert type(C) is sp.csc_matrix
    np.testing.assert_array_equal(C.indptr, ref.indptr)
    np.testing.assert_array_equal(C.indices, ref.indices)
    np.testing.assert_array_equal(C.data, ref.data)
    C2 = rows.csc(ref.data, ref.indices, ref.indptr, ref.shape)
    np.testing.assert_array_equal(C2.toarray(), M.toarray())
    assert rows.empty_csr(shape).nnz == 0 and rows.empty_csr(shape).shape == shape


def test_matvec_is_scipys_product_bit_for_bit():
    rng = np.random.default_rng(5)
    M = _random_csr(rng, 250, 120, 0.04)
    x = rng.normal(size=120)
    assert np.array_equal(rows.matvec(M, x), M @ x)
    assert np.array_equal(rows.matvec(M, x[::-1]), M @ x[::-1])  # (a strided view)
    Z = rows.empty_csr((4, 120))
    assert np.array_equal(rows.matvec(Z, x), np.zeros(4))
    # not a float CSR matrix: scipy's operator
    assert np.array_equal(rows.matvec(M.tocsc(), x), M @ x)
    assert np.array_equal(rows.matvec(M, np.arange(120)), M @ np.arange(120))


@pytest.mark.parametrize("blend", [None, 0.05])
def test_velocity_acceleration_together_bit_for_bit(blend):
    """One evaluation of q' and q'' gives the numbers of path(u, 1) and path(u, 2), ends included,
    on the quintic through the waypoints and on the corner blend; through the unit path too."""
    import jointtime
    from jointtime.dense import SamePoints
    from jointtime.scp.grid import UnitPath

    rng = np.random.default_rng(21)
    for n in (2, 3, 6):
        W = rng.uniform(-1.5, 1.5, size=(n, 7))
        path = jointtime.JointPath.from_waypoints(W, max_deviation=blend)
        u0, uf = path.interval
        u = np.r_[u0, u0 - 1e-13, np.sort(rng.uniform(u0, uf, 300)), path.knots_u, uf, uf + 1e-10]
        for p, x in ((path, u), (UnitPath(path), (np.clip(u, u0, uf) - u0) / path.length)):
            q1, q2 = p.velocity_acceleration(x)
            assert np.array_equal(q1, p(x, 1)) and np.array_equal(q2, p(x, 2))
            same = SamePoints(p)
            assert np.array_equal(same(x, 2), p(x, 2)) and np.array_equal(same(x, 1), p(x, 1))


def test_fallbacks_give_the_same_motion(monkeypatch):
    """Without the direct assembly and the kernels (another scipy's layout), retime builds its
    matrices with scipy's constructors and operators: the same motion bit for bit."""
    import jointtime

    rb = jointtime.load_robot("panda")
    W = rb.random_waypoints(3, np.random.default_rng(4))
    path = jointtime.JointPath.from_waypoints(W)
    fast = jointtime.retime(path, rb.limits.without_jerk())
    monkeypatch.setattr(rows, "_DIRECT", False)
    monkeypatch.setattr(rows, "_csr_matvec", None)
    monkeypatch.setattr(rows, "_csr_tocsc", None)
    M = rows.csr(np.ones(1), np.array([1], np.int32), np.array([0, 1], np.int32), (1, 2))
    assert type(M) is sp.csr_matrix and M.toarray().tolist() == [[0.0, 1.0]]
    slow = jointtime.retime(path, rb.limits.without_jerk())
    assert slow.duration == fast.duration
    t = np.linspace(0.0, fast.duration, 50)
    assert np.array_equal(slow(t, 2), fast(t, 2))


def test_rest_to_rest_joint_limits_skip_a_check_that_finds_nothing():
    """retime skips scp.check_boundary from rest to rest under joint velocity, acceleration and
    jerk limits: there each limit's value at the ends is exactly 0, so the check cannot fire."""
    import importlib

    import jointtime

    rt = importlib.import_module("jointtime.retime")  # (the module: jointtime.retime is the function)
    from jointtime.scp.failure import _boundary_values

    rb = jointtime.load_robot("panda")
    rng = np.random.default_rng(8)
    for n in (2, 4):
        path = jointtime.JointPath.from_waypoints(rb.random_waypoints(n, rng))
        cons = rb.limits.constraints  # velocity, acceleration and jerk
        assert rt._at_rest_within_joint_limits(cons, [0.0, 0.0, 0.0, 0.0])
        seen = 0
        for lim, cf, val, r in _boundary_values(cons, path, (0.0, 0.0, 0.0, 0.0)):
            assert np.all(val == 0.0) and np.all(r == 0.0)
            seen += 1
        assert seen == 2  # the two limits a boundary state fixes (orders 1 and 2)
    assert not rt._at_rest_within_joint_limits(cons, [0.1, 0.0, 0.0, 0.0])
    assert not rt._at_rest_within_joint_limits(list(cons) + [object()], [0.0, 0.0, 0.0, 0.0])


def test_moving_joints_from_the_spline_coefficients():
    """A finite bound on a joint the path moves bounds the motion; finite bounds on still joints
    only do not (the sampled check then names the moving joints), on both path kinds."""
    import jointtime
    from jointtime.errors import InvalidInputError

    rng = np.random.default_rng(13)
    W = rng.uniform(-1.0, 1.0, size=(4, 7))
    W[:, 2] = 0.3  # joint 2 stays still
    inf = np.full(7, np.inf)
    only_still = inf.copy()
    only_still[2] = 1.0
    one_moving = inf.copy()
    one_moving[5] = 1.0
    for blend in (None, 0.05):
        path = jointtime.JointPath.from_waypoints(W, max_deviation=blend)
        lo, hi = path.position_enclosure()
        assert hi[2] == lo[2] and np.all(hi[[0, 1, 3, 4, 5, 6]] > lo[[0, 1, 3, 4, 5, 6]])
        with pytest.raises(InvalidInputError, match="zero time"):
            jointtime.retime(path, jointtime.Limits(only_still, only_still))
        tr = jointtime.retime(path, jointtime.Limits(one_moving, one_moving))
        q1 = tr(np.linspace(0.0, tr.duration, 2001), 1)
        assert np.abs(q1[:, 5]).max() <= 1.0 + 1e-4  # the one finite bound holds
