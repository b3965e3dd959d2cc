"""Fast paths of a call's fixed costs against plain references: the cached rest-to-rest grid
against make_grid and the general end planning, the nodes' and first points' one evaluation
against separate ones, the first guess's one-line recurrence against the full minimum."""

import numpy as np
import pytest

import jointtime
from jointtime import constraints as cons
from jointtime.scaling import make_grid
from jointtime.scp import grid as gridmod
from jointtime.scp.options import Boundary, Options


def _general_rest_ends(path, limits, opts):
    """plan_ends's general computation at two resting ends without jerk limits: the ends'
    coefficients, ramp_lengths and each end cell the rest ramp."""
    cfs = [lim.coefficients(path, np.array([0.0, 1.0])) for lim in limits]
    alpha = cons.smallest(limits, cfs, "rate_cap", orders=(2,))
    speed = np.exp(cons.smallest(limits, cfs, "speed_cap", orders=(1,)))
    ramps, path_jerk = gridmod.ramp_lengths(limits, cfs, opts, False, alpha, speed)
    grid = make_grid(0.0, 1.0, opts.segments, (ramps[0], ramps[1]), opts.grading, ramp=opts.ramp_fraction,
                     after_ramp=(None, None))
    return ramps, path_jerk, grid


def _unit(W):
    from jointtime.dense import SamePoints
    return SamePoints(gridmod.UnitPath(jointtime.JointPath.from_waypoints(W)))


@pytest.mark.parametrize("method", ["continuous", "discontinuous"])
def test_rest_to_rest_ends_are_the_general_ones(method):
    """From rest to rest without jerk limits plan_ends gives bit for bit the general planning's
    ends and grid, on lines and curved paths, joint and torque limits, several options."""
    rng = np.random.default_rng(11)
    panda = jointtime.load_robot("panda")
    limit_sets = [panda.limits.without_jerk().constraints,
                  (cons.JointAcceleration(np.full(7, 3.0)),),
                  panda.limits.without_jerk().constraints + (cons.JointTorque(0.8 * panda.effort, panda.model),)]
    rest = Boundary(0.0, 0.0, 0.0, 0.0)
    for n in (2, 3, 7):
        path = _unit(panda.random_waypoints(n, rng))
        for limits in limit_sets:
            for opts in (Options(), Options(segments=20), Options(segments=137, ramp_fraction=1e-3, grading=1.5)):
                got = gridmod.plan_ends(path, limits, method, opts, rest, False)
                ramps, path_jerk, grid = _general_rest_ends(path, limits, opts)
                assert got.grid.tobytes() == grid.tobytes()
                assert got.ramps.tobytes() == ramps.tobytes() and got.band_reach.tobytes() == ramps.tobytes()
                assert got.path_jerk.tobytes() == path_jerk.tobytes()
                assert np.isinf(got.shape_jerk).all() and np.isinf(got.band_jerk).all()
                assert got.snap == (None, None)


def test_rest_grid_cache_is_make_grid_and_keys_every_input():
    """Each distinct (segments, ramp_fraction, grading), values or types, gets its own entry,
    and every entry, first computed or served from the cache, is make_grid's grid bit for bit."""
    gridmod._cached_rest_grid.cache_clear()
    inputs = [(60, 2e-4, 1.25), (61, 2e-4, 1.25), (60, 2.0001e-4, 1.25), (60, 2e-4, 1.2500001),
              (np.int64(60), 2e-4, 1.25), (60, np.float64(2e-4), 1.25), (60, 2e-4, np.float64(1.25)),
              (20, 2e-4, 1.25), (4, 0.2, 4.0)]
    assert len(inputs) <= gridmod.REST_GRID_CACHE_SIZE
    for rounds in range(2):  # computed, then served from the cache
        for seg, rf, gr in inputs:
            ref = make_grid(0.0, 1.0, seg, (np.float64(rf), np.float64(rf)), gr, ramp=rf)
            got = gridmod.rest_grid(seg, rf, gr)
            assert got.tobytes() == ref.tobytes() and not got.flags.writeable
        info = gridmod._cached_rest_grid.cache_info()
        assert info.currsize == len(inputs) and info.hits == rounds * len(inputs)
    big = gridmod.GRID_CACHE_CELLS + 1  # not kept, the same grid
    ref = make_grid(0.0, 1.0, big, (np.float64(2e-4), np.float64(2e-4)), 1.25, ramp=2e-4)
    assert gridmod.rest_grid(big, 2e-4, 1.25).tobytes() == ref.tobytes()
    assert gridmod._cached_rest_grid.cache_info().currsize == len(inputs)
    gridmod._cached_rest_grid.cache_clear()


def _same(x, y) -> bool:
    return x.shape == y.shape and np.asarray(x).tobytes() == np.asarray(y).tobytes()


@pytest.mark.parametrize("kind", ["joint", "jerk", "torque", "moving"])
def test_nodes_and_first_points_in_one_evaluation(kind):
    """The Problem's coefficients at the nodes and the first sample points, and the caps the
    first guess starts from, are bit for bit those of separate evaluations at each set."""
    from jointtime.dense import SamePoints
    from jointtime.scp.problem import Problem

    panda = jointtime.load_robot("panda")
    limits = {"joint": panda.limits.without_jerk().constraints, "jerk": panda.limits.constraints,
              "torque": panda.limits.without_jerk().constraints + (cons.JointTorque(0.8 * panda.effort, panda.model),),
              "moving": panda.limits.without_jerk().constraints}[kind]
    boundary = (0.3, 0.2, 0.1, -0.05) if kind == "moving" else (0.0, 0.0, 0.0, 0.0)
    rng = np.random.default_rng(5)
    for n in (2, 4):
        unit = gridmod.UnitPath(jointtime.JointPath.from_waypoints(panda.random_waypoints(n, rng)))
        prob = Problem(unit, limits, "continuous", Options(), boundary)
        u_nodes, pts = prob.param.u, prob.pts
        u_first = prob.param.u[pts.seg] + pts.tau
        nodes = [lim.coefficients(SamePoints(unit), u_nodes) for lim in limits]
        first = [lim.coefficients(SamePoints(unit), u_first) for lim in limits]
        for got, ref in zip(prob.node_coeffs + list(pts.coeffs), nodes + first):
            for f in ("a", "b", "c", "lo", "hi", "e"):
                if getattr(ref, f) is None:
                    assert getattr(got, f) is None
                else:
                    assert _same(getattr(got, f), getattr(ref, f)), f
        speed1 = cons.smallest(limits, first, "speed_cap", orders=(1,))
        assert _same(pts.l_cap, np.minimum(speed1, prob.l_reach))
        caps = prob.first_caps
        assert _same(caps.speed, cons.smallest(limits, nodes, "speed_cap", orders=(1,)))
        assert _same(caps.curvature, cons.smallest(limits, nodes, "speed_cap", orders=(2, 3)))
        assert _same(caps.rate, cons.smallest(limits, nodes, "rate_cap", orders=(2,)))
        assert _same(caps.seg, pts.seg)
        assert _same(caps.point, np.minimum(pts.l_cap, cons.smallest(limits, first, "speed_cap", orders=(2, 3))))


def _bang_bang_reference(limits, coeffs, u, l_cap, sd0, sdf, beta):
    """The passes of guess.bang_bang with every component's line evaluated at every node."""
    xcap = np.exp(2.0 * np.minimum(l_cap, 350.0))
    cfs = [cf for lim, cf in zip(limits, coeffs) if lim.order == 2]
    a, b = np.hstack([cf.a for cf in cfs]), np.hstack([cf.b for cf in cfs])
    up, down = np.hstack([cf.up for cf in cfs]), np.hstack([cf.down for cf in cfs])
    flat = np.abs(a) <= cons._TINY
    with np.errstate(divide="ignore", invalid="ignore"):
        top = np.where(flat, np.inf, np.where(a > 0, up, -down) / a).tolist()
        bottom = np.where(flat, -np.inf, np.where(a > 0, -down, up) / a).tolist()
        slope = np.where(flat, 0.0, b / a).tolist()
    h, cap = np.diff(u).tolist(), xcap.tolist()
    N = len(h)
    g0, gf = (1.0 / beta if sd0 == 0 else 2.0), (1.0 / beta if sdf == 0 else 2.0)
    fwd = [min(sd0**2, cap[0])]
    for i in range(N):
        acc = min([t - s * fwd[i] for t, s in zip(top[i], slope[i])])
        fwd.append(min(cap[i + 1], max(fwd[i] + (g0 if i == 0 else 2.0) * h[i] * acc, 0.0)))
    x = [0.0] * (N + 1)
    x[N] = min(sdf**2, fwd[N])
    for i in range(N - 1, -1, -1):
        dec = -max([t - s * x[i + 1] for t, s in zip(bottom[i + 1], slope[i + 1])])
        x[i] = min(fwd[i], max(x[i + 1] + (gf if i == N - 1 else 2.0) * h[i] * dec, 0.0))
    return np.array(x)


class _Order2:
    order, name = 2, "test"


def _synthetic(rng, P, m, kind):
    """Order-2 coefficients at P nodes for m components: lines that cross inside the range,
    lines within a few units in the last place of each other, flat components, random."""
    a = rng.uniform(0.2, 2.0, (P, m)) * rng.choice([-1.0, 1.0], (P, m))
    b = rng.normal(0.0, 1.0, (P, m))
    hi = rng.uniform(1.0, 5.0, (P, m))
    if kind == "near ties":  # every component the same line up to a few ulp of t and s
        a[:] = a[:, :1] * (1.0 + rng.integers(-3, 4, (P, m)) * 2.0**-52)
        b[:] = b[:, :1] * (1.0 + rng.integers(-3, 4, (P, m)) * 2.0**-52)
        hi[:] = hi[:, :1]
    elif kind == "flat":
        a[:, ::2] = 0.0
    return cons.Coefficients(a, b * np.abs(a), np.zeros((P, m)), -hi, hi)


@pytest.mark.parametrize("kind", ["random", "near ties", "flat", "crossing"])
def test_bang_bang_is_the_full_minimum_bit_for_bit(kind):
    """bang_bang, which evaluates one line where one lies below the others over a node's
    range, against the passes over every component's line, on adversarial coefficients."""
    from jointtime.scp.guess import bang_bang

    rng = np.random.default_rng(17)
    for trial in range(30):
        P, m = int(rng.integers(3, 80)), int(rng.integers(1, 15))
        u = np.r_[0.0, np.sort(rng.uniform(0.0, 1.0, P - 2)), 1.0]
        cf = _synthetic(rng, P, m, kind)
        l_cap = rng.uniform(-1.0, 2.0, P)
        if kind == "crossing":  # lines crossing within the range: x up to exp(2 l_cap) = 1e4
            l_cap[:] = np.log(100.0)
        if trial % 5 == 0:
            l_cap[rng.integers(0, P)] = np.inf
        for sd0, sdf, beta in ((0.0, 0.0, 2.0 / 3.0), (0.7, 0.0, 2.0 / 3.0), (0.3, 1.2, 0.5)):
            args = ((_Order2(),), (cf,), u, l_cap, sd0, sdf, beta)
            assert bang_bang(*args).tobytes() == _bang_bang_reference(*args).tobytes()


def test_bang_bang_on_problems_bit_for_bit():
    """The same on the grid nodes of Problems: lines and curved paths, joint and torque limits."""
    from jointtime.scp.guess import bang_bang
    from jointtime.scp.problem import Problem

    panda = jointtime.load_robot("panda")
    rng = np.random.default_rng(8)
    for limits in (panda.limits.without_jerk().constraints,
                   panda.limits.without_jerk().constraints + (cons.JointTorque(0.8 * panda.effort, panda.model),)):
        for n in (2, 3, 6):
            unit = gridmod.UnitPath(jointtime.JointPath.from_waypoints(panda.random_waypoints(n, rng)))
            prob = Problem(unit, limits, "continuous", Options(), (0.0, 0.0, 0.0, 0.0))
            args = (limits, prob.node_coeffs, prob.param.u, prob.first_caps.speed, 0.0, 0.0, prob.param.beta)
            assert bang_bang(*args).tobytes() == _bang_bang_reference(*args).tobytes()


def test_lowest_line_is_the_lowest_all_along():
    """Where lowest_line names a line, its computed t - s x is below every other line's at
    every x of a dense sampling of the range; crossing lines get -1."""
    from jointtime.scp.guess import lowest_line

    rng = np.random.default_rng(4)
    t = rng.uniform(1.0, 2.0, (400, 6))
    s = rng.normal(0.0, 1.0, (400, 6))
    cap = rng.uniform(0.0, 3.0, 400)
    # a quarter of the nodes: lines a few units in the last place apart, reordered by rounding
    near = slice(300, 400)
    t[near] = 1.5 + rng.integers(-6, 7, (100, 6)) * 2.0**-52
    s[near] = 0.7 + rng.integers(-6, 7, (100, 6)) * 2.0**-53
    pick = lowest_line(t, t - s * cap[:, None], cap)
    assert 0 < (pick >= 0).sum() < len(pick)  # both outcomes occur
    x = cap[:, None] * np.linspace(0.0, 1.0, 2001)[None, :]
    vals = t[:, :, None] - s[:, :, None] * x[:, None, :]  # (node, line, x)
    lowest = vals.argmin(axis=1)
    for i in np.flatnonzero(pick >= 0):
        assert (lowest[i] == pick[i]).all()
        others = np.delete(vals[i], pick[i], axis=0)
        assert (others > vals[i, pick[i]]).all()
    crossing = [i for i in range(400) if len(np.unique(lowest[i])) > 1]
    assert crossing and (pick[crossing] == -1).all()
