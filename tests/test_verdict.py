"""The failure verdict near the fastest feasible start speed (``scp.failure.verdict``).

The path: a short straight leg into a corner blend, so that a moving start must brake
for the blend at once and its fastest feasible path speed is set by the braking arc.
The oracle is toppra itself on grids far finer than the verdict's, read through its own
controllable sets: its "interpolation" discretisation closes in on the path's fastest
start speed from below, "collocation" from above, and at 32,000 points the two bracket
it to 2e-4 (relative).
"""

import logging
import re

import numpy as np
import pytest
import toppra
import toppra.algorithm
import toppra.constraint

import jointtime
from jointtime.baselines import _ToppraPath
from jointtime.errors import InfeasibleError, SolverError
from jointtime.scp import failure

ORACLE_GRID = 32_000


@pytest.fixture(scope="module")
def braking_start():
    robot = jointtime.load_robot("panda")
    q0 = np.full(7, 0.1)
    d1 = np.r_[1, 1, 0, 0, 0, 0, 0] / np.sqrt(2)
    d2 = np.r_[0, 0, 1, -1, 1, 0, 0] / np.sqrt(3)
    W = np.array([q0, q0 + 0.05 * d1, q0 + 0.05 * d1 + 0.6 * d2])
    path = jointtime.JointPath.from_waypoints(W, max_deviation=0.01)
    limits = jointtime.Limits(robot.limits.velocity, robot.limits.acceleration).constraints
    assert failure.verdict_grid(path) == failure.VERDICT_GRID  # the blend does not refine it

    def fastest(scheme: str) -> float:
        cons = [toppra.constraint.JointVelocityConstraint(np.c_[-robot.limits.velocity, robot.limits.velocity]),
                toppra.constraint.JointAccelerationConstraint(
                    np.c_[-robot.limits.acceleration, robot.limits.acceleration],
                    discretization_scheme=getattr(toppra.constraint.DiscretizationType, scheme))]
        inst = toppra.algorithm.TOPPRA(cons, _ToppraPath(path), gridpoints=np.linspace(*path.interval, ORACLE_GRID))
        logging.getLogger("toppra").setLevel(logging.ERROR)
        return float(np.sqrt(inst.compute_controllable_sets(0.0, 0.0)[0, 1]))

    low, high = fastest("Interpolation"), fastest("Collocation")
    assert low <= high < low * (1 + 1e-3)
    return path, limits, low, high


def _bracket(message: str) -> tuple[float, float]:
    m = re.search(r"(?:between|about) ([0-9.]+)(?: and |-)([0-9.]+)", message)
    assert m, message
    return float(m.group(1)), float(m.group(2))


def test_a_feasible_start_just_below_the_fastest_gets_a_motion(braking_start):
    """A start speed the oracle's finer grid holds but the verdict's own grid, with the
    stricter discretisation, does not: the verdict must not call it infeasible (its
    earlier form did), and the motion it returns starts at that speed."""
    path, limits, low, high = braking_start
    sd0 = low * (1 - 1e-3)
    from jointtime.baselines import toppra_profile  # the verdict's first reading, by itself
    with pytest.raises(InfeasibleError):
        toppra_profile(path, limits, failure.VERDICT_GRID, sd0, 0.0)
    law, why = failure.verdict(path, limits, (sd0, 0.0, 0.0, 0.0))
    assert why is None and law is not None
    assert law.sd[0] == pytest.approx(sd0, rel=1e-9)


def test_a_start_within_the_grids_error_is_not_called_infeasible(braking_start):
    """Just above the oracle's bracket but within the verdict grid's error: undecided,
    so no_motion raises SolverError (not InfeasibleError) and names a bracket of the
    fastest start speed that overlaps the oracle's."""
    path, limits, low, high = braking_start
    sd0 = high * (1 + 5e-4)
    with pytest.raises(SolverError, match="cannot tell whether one exists") as e:
        failure.no_motion(path, limits, (sd0, 0.0, 0.0, 0.0), "test")
    assert not isinstance(e.value, InfeasibleError)
    a, b = _bracket(str(e.value))
    assert a <= high and b >= low and a < sd0 <= b


def test_a_start_clearly_too_fast_is_infeasible_with_the_fastest_speed_named(braking_start):
    path, limits, low, high = braking_start
    sd0 = 1.05 * high
    with pytest.raises(InfeasibleError, match="above the fastest feasible one") as e:
        failure.no_motion(path, limits, (sd0, 0.0, 0.0, 0.0), "test")
    a, b = _bracket(str(e.value))
    assert a <= low and high <= b and b < sd0
