"""The SCP's per-iteration passes against plain reference implementations written here: the
order-2 rows of eq. (30), bit for bit, on joint-limit boxes and on bounds of every other kind."""

from types import SimpleNamespace

import numpy as np
import pytest

from jointtime import constraints as cons


def _reference_rows_order2(pts, cf, lin, slack=None):
    """Eq. (30) entry by entry: per point, component and sign one row (sign +1 first, then -1,
    each in point-major order), where the point is free, the component depends on ``udot``,
    the bound is finite and ``J > 0``."""
    P, m = cf.a.shape
    up, down = np.broadcast_to(cf.up, (P, m)), np.broadcast_to(cf.down, (P, m))
    out = {1.0: [], -1.0: []}
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for sign, side in ((1.0, up), (-1.0, down)):
            for p in range(P):
                if not pts.free[p]:
                    continue
                l, k = lin.l[p], lin.k[p]
                for j in range(m):
                    a, b = cf.a[p, j], cf.b[p, j]
                    if not abs(a) + abs(b) > cons._TINY:
                        continue
                    g, g0 = b + a * k, b + a * pts.kc[p]
                    value = g * np.exp(2.0 * l)
                    bounds = side[p, j] * pts.margin[p]
                    cap = bounds * np.exp(-2.0 * l)
                    floor = bounds * np.exp(-2.0 * pts.l_cap[p])
                    J = min(sign * g, cap) if slack is None else np.broadcast_to(slack, (2, P, m))[0 if sign > 0 else 1, p, j]
                    J = abs(g) if pts.pinned[p] else max(J, floor)
                    if not (np.isfinite(bounds) and J > 0):
                        continue
                    out[sign].append((p, sign * a / J, 1.0 + np.log(bounds / J) - 2.0 * pts.lc[p] - sign * g0 / J,
                                      sign * value / side[p, j]))
    rows = out[1.0] + out[-1.0]
    return [np.array([r[i] for r in rows], dtype=float) for i in range(4)]


def _problem(rng, P, m, kind):
    """Points and coefficients of one limit: ``kind`` "box" (lo = -hi, c = 0, one row over the
    points), "asymmetric" (one row, lo != -hi), "torque" (a value at rest, per-point bounds)."""
    a = rng.normal(size=(P, m))
    b = rng.normal(size=(P, m))
    a[rng.random((P, m)) < 0.1] = 0.0  # components that do not depend on udot at some points
    b[a == 0.0] = 0.0
    hi = rng.uniform(1.0, 5.0, m)
    if kind == "box":
        hi[-1] = np.inf  # an unbounded component
        lo, hi, c = cons._box(hi, P) + (cons._zeros((P, m)),)
    elif kind == "asymmetric":
        lo, hi, c = cons._rows_of(-0.5 * hi, P), cons._rows_of(hi, P), cons._zeros((P, m))
    else:
        c = rng.uniform(-0.5, 0.5, (P, m))
        lo, hi = -hi * rng.uniform(1.0, 2.0, (P, m)), hi * rng.uniform(1.0, 2.0, (P, m))
    cf = cons.Coefficients(a, b, c, lo, hi)
    pinned = rng.random(P) < 0.2
    pts = SimpleNamespace(free=~pinned | (rng.random(P) < 0.5), pinned=pinned, margin=rng.uniform(0.98, 1.0, P),
                          kc=rng.normal(size=P), lc=rng.normal(size=P), l_cap=rng.uniform(1.0, 2.0, P))
    lin = cons.Linearisation(rng.normal(size=P), rng.normal(size=P), np.zeros(P), np.zeros(P))
    return pts, cf, lin


@pytest.mark.parametrize("kind", ["box", "asymmetric", "torque"])
@pytest.mark.parametrize("slack", [None, 0.5, "per component"])
@pytest.mark.parametrize("chunk", [None, 7])
def test_order2_rows_are_eq30_bit_for_bit(kind, slack, chunk, monkeypatch):
    rng = np.random.default_rng([11, len(kind), chunk or 0])
    P, m = 40, 5
    pts, cf, lin = _problem(rng, P, m, kind)
    if slack == "per component":
        slack = rng.uniform(0.1, 2.0, m)
    if chunk:
        monkeypatch.setattr(cons, "_CHUNK", chunk)
    assert cf.same_sides == (kind == "box")
    rows = cons._rows_order2(pts, cf, lin, slack)
    point, beta, h, score = _reference_rows_order2(pts, cf, lin, slack)
    assert len(rows) == len(point) > 0
    assert rows.point.dtype.kind == "i" and np.array_equal(rows.point, point.astype(int))
    assert np.array_equal(rows.alpha, np.full(len(point), 2.0))
    for got, want in ((rows.beta, beta), (rows.h, h), (rows.score, score)):
        assert got.dtype == np.float64 and got.tobytes() == want.tobytes()


def test_order2_rows_of_no_points():
    pts, cf, lin = _problem(np.random.default_rng(2), 0, 3, "box")
    rows = cons._rows_order2(pts, cf, lin)
    assert len(rows) == 0 and rows.beta.shape == (0,)


def _full(x, shape):
    return np.array(np.broadcast_to(x, shape))


@pytest.mark.parametrize("kind", ["box", "asymmetric", "torque"])
def test_shifted_bounds_and_reciprocals_bit_for_bit(kind):
    """The kept one-row shifted bounds and reciprocals are those of numpy's operators on the full
    (points, components) arrays, for a fresh set of coefficients of the same box too."""
    for P in (30, 9, 30):
        _, cf, _ = _problem(np.random.default_rng([8, len(kind)]), P, 4, kind)
        lo, hi, c = (_full(getattr(cf, f), cf.a.shape) for f in ("lo", "hi", "c"))
        with np.errstate(divide="ignore"):
            want = {"up": hi - c, "down": c - lo, "inv_hi": 1.0 / hi, "inv_lo": 1.0 / lo,
                    "inv_up": 1.0 / (hi - c), "neg_inv_down": -(1.0 / (c - lo))}
        sc = cf.scales
        got = {"up": cf.up, "down": cf.down, "inv_hi": sc.inv_hi, "inv_lo": sc.inv_lo, "inv_up": sc.inv_up,
               "neg_inv_down": sc.neg_inv_down}
        for name, x in got.items():
            assert x.shape == cf.a.shape and _full(x, x.shape).tobytes() == want[name].tobytes(), name
            assert kind == "torque" or not x.flags.writeable  # (a row over the points: shared)
        assert cf.c_zero == (not c.any()) == (kind != "torque")
        assert cf.symmetric == (kind == "box") == cf.same_sides
        assert sc.c_zero == cf.c_zero


@pytest.mark.parametrize("kind", ["box", "asymmetric", "torque"])
def test_order1_speed_cap_bit_for_bit(kind):
    _, cf, _ = _problem(np.random.default_rng([5, len(kind)]), 30, 4, kind)
    P, m = cf.a.shape
    up, down = _full(cf.up, (P, m)), _full(cf.down, (P, m))
    want = np.full(P, np.inf)
    with np.errstate(divide="ignore"):
        for p in range(P):  # eq. (20) entry by entry: the bound on the side a_j points to
            caps = [up[p, j] / cf.a[p, j] if cf.a[p, j] > cons._TINY else down[p, j] / -cf.a[p, j]
                    for j in range(m) if abs(cf.a[p, j]) > cons._TINY]
            if caps:
                want[p] = np.log(max(min(caps), 0.0))
    assert cons.Order1.speed_cap(cf).tobytes() == want.tobytes()


@pytest.mark.parametrize("jerk", [False, True])
def test_point_ratios_are_the_joint_ratios_at_the_points(jerk):
    """Problem.point_ratios: the worst joint velocity, acceleration (and jerk) ratio at each
    sample point, against the joint motion from the unit path's own derivatives, and bit for bit
    the largest of the limits' own ratios (``constraints.ratios``) at the points."""
    import jointtime
    from jointtime.scp import Options, Problem, UnitPath

    robot = jointtime.load_robot("panda")
    rng = np.random.default_rng(12)
    unit = UnitPath(jointtime.JointPath.from_waypoints(robot.random_waypoints(4, rng)))
    v, acc, j = robot.limits.velocity, robot.limits.acceleration, 0.1 * np.array([7500.0, 3750.0, 5000.0, 6250.0,
                                                                                7500.0, 10000.0, 10000.0])
    limits = jointtime.Limits(v, acc, jerk=j if jerk else None)
    prob = Problem(unit, limits.constraints, "continuous", Options(), (0.0, 0.0, 0.0, 0.0))
    x0 = prob.initial_x()
    u = prob.pts.u
    d1, d2, d3 = unit(u, 1), unit(u, 2), unit(u, 3)
    for _ in range(3):
        x = x0 + rng.normal(scale=0.1, size=x0.size)
        got = prob.point_ratios(x)
        l, k, kd = prob.lk(x)
        sd = np.exp(l)
        sdd = k * sd**2
        sddd = sd**3 * (kd + 2.0 * k**2)
        want = np.maximum(np.abs(d1 * sd[:, None]) / v, np.abs(d1 * sdd[:, None] + d2 * (sd**2)[:, None]) / acc)
        if jerk:
            want = np.maximum(want, np.abs(d1 * sddd[:, None] + 3.0 * d2 * (sd * sdd)[:, None]
                                           + d3 * (sd**3)[:, None]) / j)
        np.testing.assert_allclose(got, want.max(axis=1), rtol=1e-12, atol=0)
        per_limit = [cons.row_max(cons.ratios(lim.order, cf, sd, sdd, shifted=True, sddd=sddd if jerk else None))
                     for lim, cf in zip(prob.limits, prob.pts.coeffs)]
        assert got.tobytes() == np.max(per_limit, axis=0).tobytes()


@pytest.mark.parametrize("jerk", [False, True])
def test_recorded_times_are_those_of_the_accepted_iterates(jerk, monkeypatch):
    """The SCP records each accepted iterate's traversal time (the line search's, reused) and
    objective: bit for bit ``Problem.time`` and ``Problem.objective_value`` of that iterate."""
    import jointtime
    from jointtime.scp import loop

    robot = jointtime.load_robot("panda")
    rng = np.random.default_rng(4)
    path = jointtime.JointPath.from_waypoints(robot.random_waypoints(5, rng))
    limits = jointtime.Limits(robot.limits.velocity, robot.limits.acceleration,
                              jerk=0.1 * np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0])
                              if jerk else None)
    plain, seen = loop.accept, []

    def accept(st, prob, x_qp):
        plain(st, prob, x_qp)
        assert st.durations[-1] == prob.time(st.x)
        assert st.history[-1] == prob.objective_value(st.x, st.phase)
        seen.append(st.phase)

    monkeypatch.setattr(loop, "accept", accept)
    jointtime.retime(path, limits)
    assert len(seen) >= 2 and "time" in seen


@pytest.mark.parametrize("empty_rows", [False, True])
def test_qp_rows_normalised_as_scipy_scales_them(empty_rows):
    """QPSolver._normalise_rows: each row times the reciprocal of its largest magnitude (scipy's
    own row maxima, bit for bit), an empty row left as it is."""
    import scipy.sparse as sp

    from jointtime.qp import QPSolver

    rng = np.random.default_rng([9, empty_rows])
    M = sp.random(60, 25, 0.15, format="csr", random_state=rng) * 1e3
    M = sp.csr_matrix(M + sp.csr_matrix((np.ones(60), (np.arange(60), np.arange(60) % 25)), shape=(60, 25)))
    # (every row has an entry ...)
    if empty_rows:
        M = sp.csr_matrix(sp.diags((np.arange(60) % 7 != 0).astype(float)) @ M)  # (... or not)
        M.eliminate_zeros()
    assert (np.diff(M.indptr) == 0).any() == empty_rows
    rhs = rng.normal(size=60)
    norm = np.asarray(abs(M).max(axis=1).todense()).ravel()
    norm[norm == 0] = 1.0
    want = M.toarray() * (1.0 / norm)[:, None]
    got, got_rhs = QPSolver._normalise_rows(M, rhs)  # (shares M's index arrays: after scipy's own)
    assert got.toarray().tobytes() == want.tobytes()
    assert got_rhs.tobytes() == (rhs / norm).tobytes()


@pytest.mark.parametrize("jerk", [False, True])
def test_row_matrix_values_and_redundant_rows_from_the_dense_maps(jerk):
    """Rows.matrix, Rows.values and Rows.redundant against the rows written out from the dense
    maps: row i is ``alpha_i L[p_i] + beta_i K[p_i] + gamma_i D[p_i]``, the matrix holds every
    column of the point's maps, ``values`` is its product with x, and a row is redundant where its
    bound exceeds 1e6 times its 1-norm."""
    import jointtime
    from jointtime.rows import Rows
    from jointtime.scp import Options, Problem, UnitPath

    robot = jointtime.load_robot("panda")
    rng = np.random.default_rng(7)
    unit = UnitPath(jointtime.JointPath.from_waypoints(robot.random_waypoints(3, rng)))
    limits = jointtime.Limits(robot.limits.velocity, robot.limits.acceleration,
                              jerk=np.full(7, 500.0) if jerk else None)
    prob = Problem(unit, limits.constraints, "continuous", Options(), (0.0, 0.0, 0.0, 0.0))
    pts, nx = prob.pts, prob.param.nx
    n = 3000
    point = rng.integers(0, len(pts), n).astype(np.int32)
    alpha = rng.integers(0, 4, n).astype(np.float32)
    rows = Rows(point, alpha, rng.normal(size=n), np.where(rng.random(n) < 0.1, 1e12, rng.normal(size=n)),
                rng.random(n).astype(np.float32), rng.normal(size=n) if jerk else None)
    L, K, D = (M.toarray() for M in (pts.L, pts.K, pts.D))
    gamma = rows.gamma if jerk else np.zeros(n)
    dense = alpha[:, None] * L[point] + rows.beta[:, None] * K[point] + gamma[:, None] * D[point]
    select = rng.random(n) < 0.4
    G = rows.matrix(pts, select, nx)
    assert np.array_equal(G.toarray(), dense[select])
    union = (L != 0) | (K != 0) | (D != 0)
    assert np.array_equal(np.diff(G.indptr), union[point[select]].sum(axis=1))
    x = rng.normal(size=nx)
    np.testing.assert_allclose(rows.values(pts, x), dense @ x, rtol=1e-12, atol=1e-12)
    norm = np.abs(alpha) * np.abs(L).sum(axis=1)[point] + np.abs(rows.beta) * np.abs(K).sum(axis=1)[point] \
        + np.abs(gamma) * np.abs(D).sum(axis=1)[point]
    assert np.array_equal(rows.redundant(pts), rows.h > 1e6 * norm)
