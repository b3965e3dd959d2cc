"""toppra users switch with one line: ``retime`` takes toppra's paths, and the
``Trajectory`` answers like toppra's output.  Tested with real toppra objects."""

import numpy as np
import pytest
import toppra
import toppra.algorithm
import toppra.constraint
from conftest import TOL

import jointtime
from jointtime import InvalidInputError, retime

PANDA = jointtime.load_robot("panda")
# toppra's paths have no third derivative, so no jerk limit: the paper's velocity and acceleration
LIMITS = PANDA.limits.without_jerk()


def toppra_spline(seed=0, n=5):
    """The path of toppra's tutorial: a SplineInterpolator on s in [0, 1] (waypoints in the
    middle of the ranges, so that toppra's cubic stays inside them: retime checks)."""
    rng = np.random.default_rng(seed)
    return toppra.SplineInterpolator(np.linspace(0, 1, n), PANDA.random_waypoints(n, rng, margin=0.3))


def toppra_trajectory(path):
    vlim = np.c_[-PANDA.limits.velocity, PANDA.limits.velocity]
    alim = np.c_[-PANDA.limits.acceleration, PANDA.limits.acceleration]
    instance = toppra.algorithm.TOPPRA(
        [toppra.constraint.JointVelocityConstraint(vlim),
         toppra.constraint.JointAccelerationConstraint(alim)], path, parametrizer="ParametrizeConstAccel")
    return instance.compute_trajectory()


def consume(traj):
    """Code written against toppra's output: only its interface."""
    ts = np.linspace(0, traj.duration, 200)
    lo, hi = traj.path_interval
    return {"q": traj.eval(ts), "qd": traj.evald(ts), "qdd": traj.evaldd(ts), "q0": traj.eval(0.0),
            "call": traj(ts), "span": (lo, hi), "T": traj.duration}


def test_toppra_code_runs_unchanged_on_our_trajectory():
    path = toppra_spline()
    theirs, ours = consume(toppra_trajectory(path)), consume(retime(path, LIMITS))
    for key in ("q", "qd", "qdd", "q0", "call"):
        assert ours[key].shape == theirs[key].shape, key
    assert ours["span"] == (0.0, ours["T"])
    # both start and end where toppra's path does
    for got in (ours, theirs):
        np.testing.assert_allclose(got["q"][[0, -1]], path([0.0, 1.0]), atol=1e-9)


@pytest.mark.parametrize("make", [
    lambda: toppra_spline(1, 6),
    lambda: toppra.PolynomialPath(np.c_[0.5 * (PANDA.lower + PANDA.upper),
                                        np.random.default_rng(2).uniform(-0.2, 0.2, (7, 3))]),
], ids=["SplineInterpolator", "PolynomialPath"])
def test_retime_follows_a_toppra_path_within_the_limits(make):
    path = make()
    traj = retime(path, LIMITS)
    t = np.linspace(0, traj.duration, TOL["samples"])
    s = traj.path_parameter(t)
    # on the path: q(t) is toppra's own path at s(t)
    np.testing.assert_allclose(traj.eval(t), path(s), atol=TOL["on_path"])
    assert max(traj.limit_ratio().values()) <= 1 + TOL["limit"]
    assert traj.dense_check().worst <= 1 + TOL["limit"]
    # derivatives by finite differences of toppra-style evaluations (the oracle)
    h = 1e-6
    tm = t[1000:-1000:500]
    np.testing.assert_allclose(traj.evald(tm), (traj.eval(tm + h) - traj.eval(tm - h)) / (2 * h),
                               atol=1e-5 * PANDA.limits.velocity.max())
    np.testing.assert_allclose(traj.evaldd(tm), (traj.evald(tm + h) - traj.evald(tm - h)) / (2 * h),
                               atol=1e-4 * PANDA.limits.acceleration.max())


def test_spline_breakpoints_are_where_the_checks_cut():
    path = toppra_spline(3, 7)
    traj = retime(path, LIMITS)
    np.testing.assert_array_equal(traj.path.knots_u, path.ss_waypoints)


def test_jerk_of_a_toppra_path_says_what_is_missing():
    traj = retime(toppra_spline(), LIMITS)
    with pytest.raises(InvalidInputError, match="SplineInterpolator cannot evaluate derivative order 3"):
        traj(0.5 * traj.duration, 3)
    # the arm's own limits carry jerk limits (the Panda's libfranka jerk): the error says so
    with pytest.raises(InvalidInputError, match="derivative order 3 .*Limits.without_jerk"):
        retime(toppra_spline(), jointtime.load_robot("panda").limits)


def test_objects_without_the_protocol_are_rejected_by_name():
    class NotAPath:
        path_interval = (0.0, 1.0)
    with pytest.raises(InvalidInputError, match="JointPath or follow toppra's"):
        retime(NotAPath(), LIMITS)

    class Backwards:
        path_interval = (1.0, 0.0)

        def __call__(self, s, order=0):
            return np.zeros((np.size(s), 7))
    with pytest.raises(InvalidInputError, match="sf > s0"):
        retime(Backwards(), LIMITS)


def test_a_toppra_path_leaving_the_ranges_is_refused():
    W = PANDA.random_waypoints(6, np.random.default_rng(5), margin=0.02, spline_inside=False)
    path = toppra.SplineInterpolator(np.linspace(0, 1, 6), W)
    q = path(np.linspace(0, 1, 100001))
    assert ((q < PANDA.lower) | (q > PANDA.upper)).any()  # the oracle: it does leave
    with pytest.raises(jointtime.InfeasibleError, match="position range"):
        retime(path, LIMITS)
