"""A refinement round also takes the neighbours of a speed cap's transition
(``Problem.round_cells``): the lines it acts on keep their limits, their TOPP-RA bound and
their optimum within the accuracy."""

import numpy as np
import pytest
from conftest import assert_valid

import jointtime
from jointtime import retime
from jointtime.scaling import EXP, RAMP_END, RAMP_START
from jointtime.scp import problem
from jointtime.scp.problem import SHIFT_ABOVE, SHIFT_SHARE, Problem

#: Two-waypoint paths of the benchmark's set (``np.random.default_rng([7, i])``) whose first
#: round finds a speed cap's transition (2e-3 to 1.3e-2 above the acceleration limit)
CAP_LINES = (87, 96, 109, 137)


@pytest.fixture(scope="module")
def cap_lines(robots):
    robot = robots["panda"]
    out = []
    for i in CAP_LINES:
        rng = np.random.default_rng([7, i])
        W = robot.random_waypoints(int(rng.integers(2, 9)), rng)
        assert len(W) == 2
        out.append(jointtime.JointPath.from_waypoints(W))
    return robot, out


@pytest.fixture
def spy(monkeypatch):
    """Every round's cells and the cells above their limits it was given."""
    seen = []
    plain = Problem.round_cells

    def round_cells(self, worst):
        cells, by = plain(self, worst)
        seen.append((cells, np.flatnonzero(worst > 1)))
        return cells, by

    monkeypatch.setattr(Problem, "round_cells", round_cells)
    return seen


def test_cap_lines_hold_their_limits_and_the_toppra_bound(cap_lines, spy):
    robot, paths = cap_lines
    limits = robot.limits.without_jerk()
    for path in paths:
        spy.clear()
        traj = retime(path, limits)
        assert any(len(cells) > len(over) for cells, over in spy)  # the neighbours were taken
        assert_valid(traj, limits.velocity, limits.acceleration, path)
        ref = retime(path, limits, "toppra", grid_points=1000).duration
        assert 0.999 <= traj.duration / ref <= 1.025, traj.duration / ref


def test_cap_lines_stay_at_the_optimum_without_the_neighbours(cap_lines, monkeypatch):
    # the neighbours' tightening costs a little time; against the same lines without it,
    # iterated to tol = 1e-7, within the accuracy the SCP promises
    robot, paths = cap_lines
    limits = robot.limits.without_jerk()
    ours = [retime(path, limits).duration for path in paths]
    monkeypatch.setattr(problem, "SHIFT_CELLS", 0)
    ref = [retime(path, limits, tol=1e-7).duration for path in paths]
    change = np.array(ours) / np.array(ref) - 1
    assert (change >= -1e-6).all() and (change <= 2e-4).all(), change
    assert np.median(change) <= 1e-4, change


class _Grid:
    """A stand-in for a problem's grid: its cells' kinds (:meth:`Problem.round_cells` reads those
    and whether order-3 limits are present)."""

    def __init__(self, kind, jerk=False):
        self.param = type("P", (), {"kind": np.asarray(kind)})()
        self.jerk = jerk


def test_round_cells_takes_a_turns_neighbours_and_not_a_ramps():
    kind = [RAMP_START] + [EXP] * 10 + [RAMP_END]
    worst = np.ones(12)
    worst[1] = 1.0016  # the first cell after the start ramp: no neighbours
    worst[6] = 1.01  # a turn to cruise: two cells on either side
    worst[7] = 1.0005  # a neighbour above its limits is tightened by its own excess
    worst[3] = 0.999
    cells, by = Problem.round_cells(_Grid(kind), worst)
    assert cells.tolist() == [1, 4, 5, 6, 7, 8]
    expect = {1: 1.0016, 4: 1 + SHIFT_SHARE * 0.01, 5: 1 + SHIFT_SHARE * 0.01, 6: 1.01,
              7: 1.0005, 8: 1 + SHIFT_SHARE * 0.01}
    np.testing.assert_allclose(by, [expect[c] for c in cells.tolist()], rtol=0, atol=1e-15)
    # below the threshold, or with order-3 limits: the cells above their limits alone
    low = np.where(worst > 1, 1 + 0.5 * SHIFT_ABOVE, worst)
    for grid, w in ((_Grid(kind), low), (_Grid(kind, jerk=True), worst)):
        cells, by = Problem.round_cells(grid, w)
        assert cells.tolist() == np.flatnonzero(w > 1).tolist()
        np.testing.assert_array_equal(by, w[cells])
