"""Corner blends narrower than a grid cell get cells of their own (``scaling.make_grid``).

The path: three Panda waypoints (the first of ``random_waypoints(3, default_rng(0))``'s
draw) blended at one corner with ``max_deviation`` down to 1e-6 rad. The oracles: the
limits by the conftest's dense sampling with finite-difference checks (``assert_valid``),
and TOPP-RA (toppra's own constraints) on a grid refined around the blend by this test,
for the duration.
"""

import logging

import numpy as np
import pytest
import toppra
import toppra.algorithm
import toppra.constraint
from conftest import TOL, assert_valid, polyline_distance

import jointtime
from jointtime import InvalidInputError, JointPath, retime
from jointtime.baselines import _ToppraPath
from jointtime.scp.grid import corner_blends

PANDA = jointtime.load_robot("panda")
W = PANDA.random_waypoints(3, np.random.default_rng(0))


def toppra_duration(path, velocity, acceleration) -> float:
    """TOPP-RA's time on a grid of 4000 uniform points plus, around each blend, 80 points
    across it and points growing geometrically from it to the path's ends."""
    L = path.length
    grid = [np.linspace(0.0, L, 4000)]
    for c, rho in corner_blends(path):
        out = rho * np.geomspace(1.0, L / rho, 400)
        grid.append(c + np.r_[-out, rho * np.linspace(-1.0, 1.0, 81), out])
    grid = np.unique(np.clip(np.concatenate(grid), 0.0, L))
    cons = [toppra.constraint.JointVelocityConstraint(np.c_[-velocity, velocity]),
            toppra.constraint.JointAccelerationConstraint(
                np.c_[-acceleration, acceleration],
                discretization_scheme=toppra.constraint.DiscretizationType.Interpolation)]
    logging.getLogger("toppra").setLevel(logging.ERROR)
    inst = toppra.algorithm.TOPPRA(cons, _ToppraPath(path), gridpoints=grid, parametrizer="ParametrizeConstAccel")
    return float(inst.compute_trajectory().duration)


@pytest.mark.parametrize("delta", [1e-3, 1e-6])
@pytest.mark.parametrize("jerk", [False, True], ids=["no jerk", "libfranka jerk"])
def test_a_narrow_blend_is_retimed_within_the_limits_near_toppra_on_a_small_grid(delta, jerk):
    """A 1e-3 rad blend under the Panda's default limits (libfranka's jerk included) was a
    SolverError on a 60-cell uniform grid, and without jerk it took 2,823 uniform cells."""
    path = JointPath.from_waypoints(W, max_deviation=delta)
    (c, rho), = corner_blends(path)
    assert rho < path.length / 60  # narrower than a uniform cell
    lim = PANDA.limits if jerk else PANDA.limits.without_jerk()
    traj = retime(path, lim)
    assert_valid(traj, lim.velocity, lim.acceleration)
    if jerk:  # the jerk, sampled, against the acceleration's central differences as its oracle
        t = np.linspace(0.0, traj.duration, TOL["samples"])
        dt = 1e-7 * traj.duration
        fd = (traj(t[1:-1] + dt, 2) - traj(t[1:-1] - dt, 2)) / (2 * dt)
        assert (np.abs(fd) / lim.jerk).max() <= 1 + 1e-3
    T_ref = toppra_duration(path, lim.velocity, lim.acceleration)
    assert T_ref * (1 - 1e-3) <= traj.duration <= 1.02 * T_ref
    assert traj.info.details["grid_points"] <= 300


def test_the_grid_around_a_blend_grows_geometrically_from_cells_inside_it():
    path = JointPath.from_waypoints(W, max_deviation=1e-5)
    traj = retime(path, PANDA.limits.without_jerk())
    u = traj.law.u  # the grid in the path's parameter
    (c, rho), = corner_blends(path)
    h = np.diff(u)
    inside = (u[:-1] >= c - rho) & (u[1:] <= c + rho)
    assert inside.sum() >= 6 and h[inside].max() <= 0.5 * rho
    growth = h[1:] / h[:-1]
    near = np.abs(u[1:-1] - c) < 0.5 * path.length / 60  # within half a uniform cell of it
    assert growth[near].max() <= 2.0 and growth[near].min() >= 0.5


def test_a_blend_below_the_parameter_rounding_is_refused_naming_the_waypoint():
    with pytest.raises(InvalidInputError, match="corner blend at waypoint 1 .* below the rounding"):
        JointPath.from_waypoints(W, max_deviation=1e-13)
    path = JointPath.from_waypoints(W, max_deviation=1e-10)  # representable: retimed
    assert_valid(retime(path, PANDA.limits.without_jerk()), PANDA.limits.velocity, PANDA.limits.acceleration)


#: Back and forth along joint 1 and back again: two reversals, each blended within ``delta``.
REVERSALS = np.array([[0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0], [0.5, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0],
                      [0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0], [0.5, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0]])


@pytest.mark.parametrize("delta", [1e-7, 1e-9])
def test_reversals_blended_within_a_microradian_keep_the_jerk_limits_through_the_blend(delta):
    """Through a blend this narrow the jerk limit caps the speed orders of magnitude below
    its neighbours' caps; the first guess cut at the caps had a notch whose path jerk broke
    the limits by up to 1e10, and the SCP's first QPs had no solution (SolverError at
    1e-9, 33 iterations from a 1e154 s first iterate at 1e-7).  Oracles: central
    differences of the sampled positions, velocities and accelerations over a window of
    time around each blend, sampled finely enough to resolve the blend, and the distance
    to the polyline."""
    path = JointPath.from_waypoints(REVERSALS, max_deviation=delta)
    lim = PANDA.limits
    traj = retime(path, lim)
    assert_valid(traj, lim.velocity, lim.acceleration)
    law = traj.law
    blends = corner_blends(path)
    assert len(blends) == 2
    for c, rho in blends:
        tc = float(np.interp(c, law.u, law.t_nodes))
        t = np.clip(tc + np.linspace(-2e-2, 2e-2, 40001), 0.0, traj.duration)
        dt = 1e-7
        q, v, a = (traj(t, k) for k in (0, 1, 2))
        assert np.isfinite(q).all()
        s0, s1 = traj.path_parameter(np.array([t[0], t[-1]]))
        assert s0 < c - 10 * rho and s1 > c + 10 * rho  # the window holds the blend and its approach
        fd_v = (traj(t + dt) - traj(t - dt)) / (2 * dt)
        fd_a = (traj(t + dt, 1) - traj(t - dt, 1)) / (2 * dt)
        fd_j = (traj(t + dt, 2) - traj(t - dt, 2)) / (2 * dt)
        assert (np.abs(fd_v) / lim.velocity).max() <= 1 + 1e-3
        assert (np.abs(fd_a) / lim.acceleration).max() <= 1 + 1e-3
        assert (np.abs(fd_j) / lim.jerk).max() <= 1 + 1e-3
        assert np.allclose(fd_v, v, rtol=0, atol=1e-6) and np.allclose(fd_a, a, rtol=0, atol=1e-3)
        assert polyline_distance(q, REVERSALS).max() <= delta * (1 + 1e-6) + 1e-12
    T_ref = toppra_duration(path, lim.velocity, lim.acceleration)  # without jerk: a lower bound
    assert T_ref * (1 - 1e-3) <= traj.duration <= 1.05 * T_ref
