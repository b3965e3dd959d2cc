"""A moving start just within reach of a corner: the motion must brake from its first instant.

Where no band shapes a moving end (:func:`jointtime.scp.shape.band_rows`), its first cell alone
bounds how fast the acceleration leaves its given value; a first cell of a uniform cell's length
gives up about ``alpha h`` of ``udot^2``, more than such a start has to spare
(``docs/decisions.md``, "The first cell at a moving end without a band").
"""

import numpy as np
import pytest
from conftest import assert_valid

import jointtime
from jointtime import retime

VELOCITY = np.array([5.0, 5.0])
ACCELERATION = np.array([1.0, 1.0])
#: TOPP-RA's fastest start from which the corner below can be taken (bisection on its
#: reachability at 20,000 grid points): the start brakes at the acceleration limit
#: all the way into the blend
FASTEST_START = 1.41139


def corner():
    """A straight line into a corner blend: the velocity limit is far off, the corner's speed cap is not."""
    return jointtime.JointPath.from_waypoints(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]), max_deviation=0.05)


@pytest.mark.parametrize("share", [0.995, 0.998])
def test_a_start_just_within_reach_of_a_corner_brakes_at_once(share):
    path, limits = corner(), jointtime.Limits(VELOCITY, ACCELERATION)
    sd0 = share * FASTEST_START
    with pytest.raises(jointtime.JointtimeError):  # the case is at the edge: a little faster has no motion
        retime(path, limits, method="toppra", grid_points=4000, start_velocity=1.01 * FASTEST_START)
    traj = retime(path, limits, start_velocity=sd0)
    assert_valid(traj, VELOCITY, ACCELERATION)
    u0 = path.interval[0]
    np.testing.assert_allclose(traj(0.0, 1)[0], path(np.array([u0]), 1)[0] * sd0, rtol=1e-9)
    ref = retime(path, limits, method="toppra", grid_points=4000, start_velocity=sd0)
    assert traj.duration <= 1.05 * ref.duration, (traj.duration, ref.duration)


@pytest.mark.stress
def test_planner_fuzz_seed_1000182_is_valid_and_near_toppra():
    """The planner-fuzz case that found it: UR10, a blended walk of 121 waypoints, torque at 0.6x,
    ``start_velocity`` 1.2396 (TOPP-RA's fastest start: 1.245-1.25)."""
    from oracles import planner_fuzz

    case = planner_fuzz.make_case(1000182)
    out = planner_fuzz.run_case(case)
    assert out.kind == "valid", out
    ref = retime(case.path(), case.limits(), method="toppra", grid_points=4000, **case.boundary)
    assert out.duration <= 1.05 * ref.duration, (out.duration, ref.duration)
