"""Fast paths of the dense check and the time law's evaluation against plain references: the
law's derivatives from a grid plan against the closed forms written out here, the dense check
with its samples, the law's grid part and the (m, P) products kept against the check without a
cache, bit for bit."""

import numpy as np
import pytest

import jointtime
from jointtime import dense
from jointtime.scaling import EXP, RAMP_END, RAMP_START, ExponentialProfile


def _plain_derivatives(p: ExponentialProfile, u, seg, tau, jerk):
    """``(udot, uddot, udddot)`` from the profile's definition (eq. 17 and the ramp's closed
    forms), written out over masks of the points, in the operation order of the library's code
    (numpy's vectorised ``exp`` and powers differ from the scalar ones in the last bit)."""
    sd, sdd, sddd = np.empty(len(u)), np.empty(len(u)), np.zeros(len(u))
    b = p.beta
    h, kind = p.h[seg], p.kind[seg]
    e = kind == EXP
    ka, kb, la, t, he = p.ka[seg][e], p.kb[seg][e], p.la[seg][e], tau[e], h[e]
    k = ka + (kb - ka) * t / he
    v = np.exp(la + ka * t + (kb - ka) * t**2 / (2.0 * he))
    sd[e], sdd[e] = v, k * v**2
    sddd[e] = v**3 * ((kb - ka) / he + 2.0 * k**2)
    r = ~e
    start = kind[r] == RAMP_START
    hr = h[r]
    dist = np.where(start, tau[r], hr - tau[r]).clip(0.0, None)
    E = np.exp(p.la[seg][r])
    sd[r] = E * (dist / hr) ** b
    sdd[r] = np.where(start, 1.0, -1.0) * b * E**2 * dist ** (2 * b - 1) / hr ** (2 * b)
    if b * (2 * b - 1) != 0.0:
        sddd[r] = b * (2 * b - 1) * E**3 * dist ** (3 * b - 2) / hr ** (3 * b)
    return sd, sdd, sddd if jerk else None


def _profile(beta, ends=(RAMP_START, RAMP_END), seed=0):
    rng = np.random.default_rng(seed)
    u = np.r_[0.0, np.sort(rng.uniform(0.02, 0.98, 9)), 1.0]
    kind = np.full(10, EXP)
    kind[0], kind[-1] = ends
    ka, kb = rng.normal(size=10), rng.normal(size=10)
    ka[kind != EXP] = kb[kind != EXP] = 0.0
    return ExponentialProfile(u, kind, rng.normal(size=10) * 0.3, ka, kb, beta)


@pytest.mark.parametrize("beta", [2 / 3, 0.5])
@pytest.mark.parametrize("ends", [(RAMP_START, RAMP_END), (EXP, EXP), (RAMP_START, EXP)])
@pytest.mark.parametrize("jerk", [False, True])
def test_derivatives_from_a_plan_are_the_closed_forms_bit_for_bit(beta, ends, jerk):
    p = _profile(beta, ends)
    rng = np.random.default_rng(1)
    seg = np.sort(rng.integers(0, 10, 300))
    tau = rng.uniform(0.0, 1.0, 300) * p.h[seg]
    tau[:3] = 0.0  # a ramp's standstill and the cells' first nodes
    tau[-3:] = p.h[seg[-3:]]
    u = p.u[seg] + tau
    ref = _plain_derivatives(p, u, seg, tau, jerk)
    plan = p.sample_plan(u, seg, tau, jerk)
    # the plan serves every profile on the grid: another one's derivatives from the same plan
    other = ExponentialProfile(p.u, p.kind, p.la + 0.7, -p.ka, p.kb * 2.0, beta)
    for prof, want in ((p, ref), (other, _plain_derivatives(other, u, seg, tau, jerk))):
        for got in (prof.derivatives_at(plan, jerk), prof.derivatives(u, seg, tau, jerk)):
            for g, w in zip(got, want):
                if w is None:
                    assert g is None
                else:
                    assert g.tobytes() == w.tobytes()
    # without seg and tau: the segments and offsets from u
    assert p.derivatives(u[50:60])[0].tobytes() == _plain_derivatives(
        p, u[50:60], p.segment_of(u[50:60]), u[50:60] - p.u[p.segment_of(u[50:60])], True)[0].tobytes()


def _fields(c):
    return (c.ratios, c.kind, c.joint, c.u, c.value, c.bound, c.finite, c.samples, c.piece_cell.tobytes(),
            c.piece_worst.tobytes(), c.piece_tau.tobytes(), c.worst_of)


def _laws(traj, n=4):
    """The returned law and others on its grid (other levels and slopes), as the SCP's iterates."""
    law = traj.law
    rng = np.random.default_rng(3)
    out = [law]
    for _ in range(n - 1):
        out.append(ExponentialProfile(law.u, law.kind, law.la + rng.normal(0, 0.05, law.la.shape),
                                      law.ka * rng.uniform(0.8, 1.2, law.ka.shape),
                                      law.kb * rng.uniform(0.8, 1.2, law.kb.shape), law.beta, law.h))
    return out


@pytest.mark.parametrize("case", ["line", "curved", "jerk", "torque", "moving", "discontinuous"])
def test_cached_check_is_the_uncached_check_bit_for_bit(robots, case, monkeypatch):
    """A check that keeps its first-level samples, the law's grid part there and the joint
    acceleration's coefficients in (m, P) layout gives what a check without any cache and
    without the (m, P) products gives (every limit through :func:`jointtime.constraints.values`
    and ``_ratios_of`` at (P, m)), for several laws on one grid in turn, zoomed and not."""
    rb = robots["panda" if case != "torque" else "ur5"]
    rng = np.random.default_rng(11)
    W = rb.random_waypoints(2 if case == "line" else 5, rng)
    path = jointtime.JointPath.from_waypoints(W)
    kw = {}
    lim = rb.limits.without_jerk()
    if case == "jerk":
        lim = rb.limits
    elif case == "torque":
        import sys
        from pathlib import Path
        sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "comparisons"))
        import torque as tq

        lim = jointtime.Limits(lim.velocity, lim.acceleration, torque=tq.torque_limits(rb, path), model=rb.model)
    elif case == "moving":
        kw = dict(start_velocity=0.3, end_velocity=0.2)
    elif case == "discontinuous":
        kw = dict(method="discontinuous")
    traj = jointtime.retime(path, lim, **kw)
    cons = traj.constraints
    cache = dense.SampleCache()
    for law in _laws(traj):
        for zoom in (False, True):
            kept = dense.dense_check(traj.path, law, cons, 32, cache, zoom=zoom)
            with monkeypatch.context() as m:
                m.setattr(dense, "_box_order2", lambda lim, cf: False)
                fresh = dense.dense_check(traj.path, law, cons, 32, None, zoom=zoom)
            assert _fields(kept) == _fields(fresh)
    assert any(isinstance(v, dense._FirstLevel) and v.transposed is not None and any(
        t is not None for t in v.transposed) for v in cache.values())  # the (m, P) products were used


def test_a_law_on_another_grid_empties_the_cache(robots):
    """The kept samples belong to one grid (nodes, cell lengths and kinds): a law with the same
    nodes but other cells (a moving end instead of a ramp) is checked afresh."""
    rb = robots["panda"]
    path = jointtime.JointPath.from_waypoints(rb.random_waypoints(3, np.random.default_rng(5)))
    traj = jointtime.retime(path, rb.limits.without_jerk())
    law = traj.law
    kind = law.kind.copy()
    kind[0] = EXP
    moving = ExponentialProfile(law.u, kind, law.la, np.where(kind == EXP, law.ka, 0.0) + (kind != law.kind) * 0.1,
                                law.kb, law.beta, law.h)
    cache = dense.SampleCache()
    dense.dense_check(traj.path, law, traj.constraints, 32, cache)
    got = dense.dense_check(traj.path, moving, traj.constraints, 32, cache)
    assert _fields(got) == _fields(dense.dense_check(traj.path, moving, traj.constraints, 32))
    assert _fields(got) != _fields(dense.dense_check(traj.path, law, traj.constraints, 32))


def _plain_piece_worst(path, law, limits, points):
    """Each limit's worst ratio per piece, piece by piece: its first-level samples, then a zoom
    of :data:`jointtime.dense.ZOOM_OFFSETS` around the vertex of the parabola through the worst
    sample of the piece's worst limit and of each other limit within ``ZOOM_NEAR`` of its bound
    (limits with no value at rest, whose shifted ratios are the true ones)."""
    from jointtime.constraints import ratios

    cell, t0, w = dense._pieces(law, np.asarray(path.knots_u, dtype=float))
    nodes = np.asarray(law.u)
    f = np.linspace(0.0, 1.0, points)

    def at(i, frac):
        tau = t0[i] + w[i] * frac
        u = np.minimum(nodes[cell[i]] + tau, nodes[-1])
        sd, sdd, sddd = law.derivatives(u, np.full(len(u), cell[i]), tau)
        return np.array([ratios(lim.order, lim.coefficients(path, u), sd, sdd, sddd=sddd).max(axis=1)
                         for lim in limits])

    out = np.zeros((len(limits), len(cell)))
    others = twice = 0
    for i in range(len(cell)):
        r = at(i, f)
        top = r.max(axis=1)
        owner = int(top.argmax())
        zoomed = [owner] + [g for g in range(len(limits)) if g != owner and top[g] >= 1.0 - dense.ZOOM_NEAR]
        others += len(zoomed) - 1
        twice += len(zoomed) > 2
        best = top.copy()
        for g in zoomed:
            c = int(r[g].argmax())
            mid = min(max(c, 1), points - 2)
            y0, y1, y2 = r[g, mid - 1], r[g, mid], r[g, mid + 1]
            den = y0 - 2.0 * y1 + y2
            vertex = mid + 0.5 * (y0 - y2) / den if den < 0 else float(c)
            vertex = min(max(vertex, c - 1, 0), c + 1, points - 1)
            best = np.maximum(best, at(i, np.clip((vertex + dense.ZOOM_OFFSETS) / (points - 1), 0.0, 1.0)).max(axis=1))
        out[:, i] = best
    return out, others, twice


def test_pieces_worst_are_a_plain_piecewise_check(robots, monkeypatch):
    """Each limit's worst ratio per piece, the zooms of the pieces' worst limits and of other
    limits near their bounds assigned to their pieces, as a piece-by-piece check finds them
    (velocity, acceleration and jerk limits, with a wider ``ZOOM_NEAR``, so that many pieces
    zoom a second limit and some a third)."""
    monkeypatch.setattr(dense, "ZOOM_NEAR", 0.9)
    rb = robots["panda"]
    path = jointtime.JointPath.from_waypoints(rb.random_waypoints(4, np.random.default_rng(2)))
    lim = rb.limits
    traj = jointtime.retime(path, jointtime.Limits(lim.velocity, lim.acceleration, jerk=0.1 * lim.jerk))
    cache = dense.SampleCache()
    for law in _laws(traj, 2):
        want, others, twice = _plain_piece_worst(traj.path, law, traj.constraints, 32)
        assert others > 20 and twice > 5  # pieces where a second (and a third) limit is zoomed too
        for c in (None, cache):
            got = dense.dense_check(traj.path, law, traj.constraints, 32, c)
            np.testing.assert_allclose(got.piece_worst, want, rtol=1e-12, atol=0)
            assert got.ratios == pytest.approx({lim.name: want[i].max() for i, lim in enumerate(traj.constraints)},
                                               rel=1e-12)


def _triplet_maps(p, seg, tau):
    """``(L, lc, K, kc)`` of :meth:`Parametrization.maps` through scipy's COO constructor: each
    point's entries as triplets (all points' first entries, then their second ones, ...), the
    fixed unknowns' part summed into the constants by ``np.bincount``, zeros eliminated."""
    import scipy.sparse as sp

    from jointtime.scaling import EXP as E

    P, h, kind = len(seg), p.h[seg], p.kind[seg]
    e = np.flatnonzero(kind == E)
    s, t, hh = seg[e], tau[e], h[e]
    n1 = p.N + 1
    if p.continuous:
        L = [(e, s, np.ones_like(t)), (e, n1 + s, t - t**2 / (2 * hh)), (e, n1 + s + 1, t**2 / (2 * hh))]
        K = [(e, n1 + s, 1 - t / hh), (e, n1 + s + 1, t / hh)]
    else:
        L = [(e, s, 1 - t / hh), (e, s + 1, t / hh)]
        K = [(e, s, -1 / hh), (e, s + 1, 1 / hh)]
    lc, kc = np.zeros(P), np.zeros(P)
    r = np.flatnonzero(kind != E)
    if r.size:
        start = kind[r] == RAMP_START
        dist = np.where(start, tau[r], h[r] - tau[r])
        L.append((r, np.where(start, seg[r] + 1, seg[r]), np.ones(r.size)))
        lc[r] = p.beta * np.log(dist / h[r])
        kc[r] = np.where(start, 1.0, -1.0) * p.beta / dist
    out = []
    for parts, const in ((L, lc), (K, kc)):
        rr, cc, vv = (np.concatenate([x[i] for x in parts]) for i in range(3))
        fx = ~np.isnan(p.fixed[cc])
        if fx.any():
            const = const + np.bincount(rr[fx], weights=vv[fx] * p.fixed[cc[fx]], minlength=P)
        M = sp.csr_matrix((vv[~fx] * p.col_scale[cc[~fx]], (rr[~fx], cc[~fx])), shape=(P, p.nx))
        M.eliminate_zeros()
        M.sort_indices()
        out += [M, const]
    return out


@pytest.mark.parametrize("method", ["continuous", "discontinuous"])
@pytest.mark.parametrize("boundary", [(0.0, 0.0, 0.0, 0.0), (0.3, 0.1, 0.2, -0.1), (0.0, 0.0, 0.5, 0.0)])
def test_maps_are_the_triplets_through_scipy_bit_for_bit(method, boundary):
    """The sample points' maps built row by row are scipy's matrices of the same entries (values,
    column order, no stored zeros), their constants ``np.bincount``'s sums of the fixed part."""
    from jointtime.scaling import Parametrization

    rng = np.random.default_rng(4)
    u = np.unique(np.r_[0.0, rng.uniform(0, 1, 20), 1.0])
    p = Parametrization(u, method, boundary)
    seg = rng.integers(0, p.N, 60)
    tau = rng.uniform(0.01, 1.0, 60) * p.h[seg]
    tau[:4] = p.h[seg[:4]]  # cell ends (an entry of exactly 0 goes)
    start = p.kind[seg] == RAMP_START
    tau[4:8] = np.where(start[4:8], tau[4:8], 0.0)  # cell starts
    for sl in (slice(None), slice(0, 1), slice(4, 8), slice(0, 0)):
        got, want = p.maps(seg[sl], tau[sl]), _triplet_maps(p, seg[sl], tau[sl])
        for g, w in zip(got, want):
            if isinstance(w, np.ndarray):
                assert g.tobytes() == w.tobytes()
            else:
                assert g.shape == w.shape and g.nnz == w.nnz
                assert np.array_equal(g.indptr, w.indptr) and np.array_equal(g.indices, w.indices)
                assert g.data.tobytes() == w.data.tobytes()


@pytest.mark.parametrize("ties", [False, True])
def test_cell_check_is_each_cells_worst_piece(robots, monkeypatch, ties):
    """:meth:`Problem.dense_check` per cell: each limit's worst over the cell's pieces, the worst of
    all, and where the first piece that reaches it has its worst instant (a loop over cells);
    ``ties``: the pieces' figures rounded, so that pieces of one cell tie."""
    import dataclasses

    from jointtime.scp import problem as problem_module
    from jointtime.scp.grid import UnitPath
    from jointtime.scp.options import Options
    from jointtime.scp.problem import Problem

    if ties:
        plain = problem_module.dense_check

        def rounded(*a, **k):
            c = plain(*a, **k)
            return dataclasses.replace(c, piece_worst=np.round(c.piece_worst, 1))

        monkeypatch.setattr(problem_module, "dense_check", rounded)

    rb = robots["panda"]
    path = jointtime.JointPath.from_waypoints(rb.random_waypoints(5, np.random.default_rng(8)))
    prob = Problem(UnitPath(path), rb.limits.without_jerk().constraints, "continuous", Options(), (0.0,) * 4)
    x = prob.initial_x()
    for zoom in (False, True, True):  # (the last with the cells kept from the one before)
        got = prob.dense_check(prob.param.profile(x), zoom=zoom)
        chk = got.check
        assert len(got.worst) == prob.param.N
        shared = 0
        for c in range(prob.param.N):
            on = np.flatnonzero(chk.piece_cell == c)
            shared += (chk.piece_worst[:, on].max(axis=0) == chk.piece_worst[:, on].max()).sum() > 1
            per = chk.piece_worst[:, on].max(axis=1)
            assert np.array_equal(got.per_limit[:, c], per) and got.worst[c] == per.max()
            first = on[np.argmax(chk.piece_worst[:, on].max(axis=0) >= per.max())]
            assert got.tau[c] == chk.piece_tau[first] / prob.unit.L
        assert shared > 0 or not ties
        x = x + 0.01
