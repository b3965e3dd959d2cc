"""Fast paths of a call's fixed costs (the grid, the first guess, the problem's set-up) against
plain references: the cached rest-to-rest grid against make_grid and the general end planning."""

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
    gridmod._rest_grid.cache_clear()
    inputs = [(60, 2e-4, 1.25), (61, 2e-4, 1.25), (60, 2.0001e-4, 1.25), (60, 2e-4, 1.2500001),
              (np.int64(60), 2e-4, 1.25), (60, np.float64(2e-4), 1.25), (60, 2e-4, np.float64(1.25)),
              (20, 2e-4, 1.25), (4, 0.2, 4.0)]
    assert len(inputs) <= gridmod.REST_GRID_CACHE_SIZE
    for rounds in range(2):  # computed, then served from the cache
        for seg, rf, gr in inputs:
            ref = make_grid(0.0, 1.0, seg, (np.float64(rf), np.float64(rf)), gr, ramp=rf)
            got = gridmod.rest_grid(seg, rf, gr)
            assert got.tobytes() == ref.tobytes() and not got.flags.writeable
        info = gridmod._rest_grid.cache_info()
        assert info.currsize == len(inputs) and info.hits == rounds * len(inputs)
    gridmod._rest_grid.cache_clear()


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
