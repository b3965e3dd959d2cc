"""Jerk-limited retimes of a planner's polyline converge (the order-3 rows' slack floor).

A random walk of 1e-3 rad steps blended within 1e-4 rad under the Panda's default limits
(libfranka's jerk among them) stopped at ``max_iterations`` with a ``ConvergenceWarning``:
the order-3 rows, tangents of ``log S`` at the iterate's own ``|F|`` far below the bound,
let a joint's jerk grow by only the logarithm of its distance to the bound per SCP step
(``jointtime.constraints.SLACK_FLOOR``).  Oracles independent of the SCP: the joint jerk
by central differences of sampled accelerations, and TOPP-RA's jerk-free optimum, a lower
bound on any motion that also holds jerk limits.
"""

import warnings

import numpy as np
import pytest

import jointtime
from jointtime import JointPath, retime
from jointtime.errors import ConvergenceWarning

PANDA = jointtime.load_robot("panda")


def walk(n: int, seed: int) -> np.ndarray:
    """``n`` waypoints of a random walk with steps of 1e-3 rad (joint-space length) from the
    middle of the Panda's ranges."""
    rng = np.random.default_rng(seed)
    mid = 0.5 * (PANDA.lower + PANDA.upper)
    return mid + np.cumsum(rng.normal(scale=1e-3 / np.sqrt(PANDA.dof), size=(n, PANDA.dof)), axis=0)


def jerk_ratio_by_central_differences(traj, jmax, samples: int = 200_001) -> float:
    """max over sampled instants of ``|qddot(t + h) - qddot(t - h)| / (2 h) / jmax``: the mean
    jerk over ``[t - h, t + h]``, at most the peak jerk there (a jump of the jerk at a node is
    averaged, not amplified), at every time-law node and on a uniform grid."""
    T = traj.duration
    h = 0.25 * T / (samples - 1)
    t = np.unique(np.r_[np.linspace(h, T - h, samples), np.clip(traj.law.t_nodes, h, T - h)])
    fd = (traj(t + h, 2) - traj(t - h, 2)) / (2.0 * h)
    return float((np.abs(fd) / jmax).max())


@pytest.mark.parametrize("seed", [1])
def test_a_jerk_limited_walk_of_tiny_blends_converges_within_its_limits(seed):
    path = JointPath.from_waypoints(walk(20, seed), max_deviation=1e-4,
                                    position_limits=(PANDA.lower, PANDA.upper))
    lim = PANDA.limits
    assert lim.jerk is not None
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConvergenceWarning)  # stopping at max_iterations fails
        traj = retime(path, lim)
    assert traj.info.status == "converged"
    assert jerk_ratio_by_central_differences(traj, lim.jerk) <= 1 + 1e-3
    free = retime(path, lim.without_jerk(), "toppra", grid_points=2000).duration
    assert traj.duration >= free, (traj.duration, free)
