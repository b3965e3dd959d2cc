"""The SCP itself: linearisation is an inner approximation; robustness to the initial slack (Fig. 4)."""

import numpy as np
import pytest
from conftest import random_path

from jointtime import retime


def test_linearised_acceleration_row_is_a_global_inner_approximation():
    # eq. (29): log J <= log J^k + (J - J^k) / J^k for all J > 0, so the row of
    # eq. (30) implies the true limit 2 l + log|g| <= log a wherever it holds.
    rng = np.random.default_rng(0)
    Jk = 10 ** rng.uniform(-3, 3, 1000)
    J = 10 ** rng.uniform(-3, 3, 1000)
    assert np.all(np.log(J) <= np.log(Jk) + (J - Jk) / Jk + 1e-12)


@pytest.mark.parametrize("robot_name, seed", [("panda", 21), ("ur5", 22)])
def test_same_duration_from_initial_slacks_over_six_orders_of_magnitude(robots, robot_name, seed):
    robot = robots[robot_name]
    path = random_path(robot, seed=seed, n_min=4)
    runs = {J0: retime(path, robot.limits, initial_slack=J0) for J0 in 10.0 ** np.arange(-3, 4)}
    final = np.array([tr.duration for tr in runs.values()])
    assert final.max() / final.min() <= 1.005
    for tr in runs.values():
        d = np.array(tr.info.durations)
        reached = np.flatnonzero(np.abs(d / final.min() - 1) <= 0.005)
        assert reached.size and reached[0] + 1 <= 8


def test_objectives_both_converge_and_history_is_recorded(robots):
    robot = robots["panda"]
    path = random_path(robot, seed=5, n_min=3)
    t_time = retime(path, robot.limits, objective="time")
    t_paper = retime(path, robot.limits, objective="paper")
    assert t_time.duration <= t_paper.duration * (1 + 1e-3)
    assert len(t_paper.info.history) == t_paper.info.iterations
