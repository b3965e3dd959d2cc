"""What the speed levers must keep: durations within 1e-3 (median) of the full grid's,
limits at a dense sampling, and the fine-grid TOPP-RA optimum as an independent bound."""

import numpy as np
import pytest
from conftest import assert_valid, motion_ratios, random_path

from jointtime import Limits, retime
from jointtime.retime import CRUISING_LINE_SEGMENTS, LINE_SEGMENTS, default_segments


@pytest.fixture(scope="module")
def lines(robots):
    """Straight lines (two waypoints) of the three arms, rest to rest, on the default grid:
    the Panda's cruise at the speed limit over most of the line, the others' do not."""
    out = []
    for i in range(9):
        robot = robots[("panda", "ur5", "talos_arm")[i % 3]]
        path = random_path(robot, seed=900 + i, n_min=2, n_max=2)
        out.append((robot, path, retime(path, robot.limits.without_jerk())))
    return out


def _cruise(path, limits: Limits) -> float:
    """``L a / v^2`` of the binding joints, from the line's direction alone."""
    d = np.abs(path(np.array([0.0]), 1)[0])
    return path.length * np.min(limits.acceleration / d) / np.min(limits.velocity / d) ** 2


def test_a_line_from_rest_to_rest_gets_the_line_grid(lines, robots):
    kinds = set()
    for robot, path, traj in lines:
        limits = robot.limits.without_jerk()
        segments = default_segments(path, limits.constraints)
        assert segments == (CRUISING_LINE_SEGMENTS if _cruise(path, limits) >= 4 else LINE_SEGMENTS)
        kinds.add(segments)
        full = retime(path, limits, segments=60)
        assert traj.info.details["grid_points"] < full.info.details["grid_points"]
    assert kinds == {CRUISING_LINE_SEGMENTS, LINE_SEGMENTS}  # both kinds of line are tested
    robot, path, _ = lines[0]
    full = 60  # Options.segments
    assert default_segments(path, robot.limits.without_jerk().constraints, moving=True) == full
    assert default_segments(path, robot.limits.constraints) == full  # the Panda's jerk limits
    longer = random_path(robot, seed=5, n_min=8, n_max=8)
    assert default_segments(longer, robot.limits.without_jerk().constraints) == full


def test_lines_on_the_line_grid_hold_their_limits(lines):
    for robot, path, traj in lines:
        assert_valid(traj, robot.limits.velocity, robot.limits.acceleration, path)  # (no jerk)


def test_lines_on_the_line_grid_against_toppra_on_a_fine_grid(lines):
    # continuous acceleration costs 1-2.5 % against the bang-bang optimum on these lines
    # (on the full grid: 1.010-1.023); faster than it would break a limit
    for robot, path, traj in lines:
        ref = retime(path, robot.limits.without_jerk(), "toppra", grid_points=1000).duration
        assert 0.999 <= traj.duration / ref <= 1.025, traj.duration / ref


def test_lines_on_the_line_grid_keep_the_full_grids_durations(lines):
    # the promise is the median; single lines scatter by the grid's own error (the full
    # grid is 1.3e-3 to 2.2e-3 above a 400-cell one on these lines)
    change = np.array([traj.duration / retime(path, robot.limits.without_jerk(), segments=60).duration - 1
                       for robot, path, traj in lines])
    assert np.median(np.abs(change)) <= 1e-3, change
    assert np.abs(change).max() <= 2e-3, change


def test_the_gates_figures_match_an_independent_sampling(robots):
    # retime's final gate takes the SCP's last dense check of the law it returns, slowed
    # down exactly where the SCP slowed the law down: its figures must still be the motion's
    # worst ratios, which an independent time sampling (with finite differences) finds too
    robot = robots["panda"]
    limits = robot.limits.without_jerk()
    slowed = 0
    for seed in range(950, 958):
        traj = retime(random_path(robot, seed), limits)
        check = traj.info.details["check"]
        rv, ra = motion_ratios(traj, limits.velocity, limits.acceleration)
        for reported, sampled in ((check["velocity"], rv), (check["acceleration"], ra)):
            assert sampled <= reported + 1e-9  # the check sees every peak the sampling does
            assert reported - sampled <= 1e-4  # ... and reports no excess the motion lacks
        slowed += traj.info.details["scaled_by"] < 1.0
    assert slowed >= 3  # the slowed-down figures are tested, not only the unchanged ones


def test_a_run_converged_after_a_refinement_round_is_at_the_optimum(robots):
    # these runs stop on the step after their refinement round (objective change above tol:
    # the round's, not the descent's); iterated on to tol = 1e-7 they move by far less than tol
    robot = robots["panda"]
    limits = robot.limits.without_jerk()
    # (two-waypoint lines: with every option at its default the SCP starts from the line
    # table's rounds and iterate, jointtime.scp.linetable, and the same rule stops its first
    # QP; segments given leaves the table out)
    for seed in (912, 947):
        path = random_path(robot, seed)
        traj = retime(path, limits, segments=default_segments(path, limits.constraints))
        h = traj.info.history
        assert traj.info.details["refinements"] >= 1 and abs(h[-1] - h[-2]) > 1e-4 * h[-1]  # the rule stopped it
        tight = retime(path, limits, tol=1e-7)
        assert tight.info.iterations > traj.info.iterations
        assert abs(traj.duration / tight.duration - 1) <= 1e-5
        warm = retime(path, limits)
        assert warm.info.iterations <= traj.info.iterations
        assert abs(warm.duration / tight.duration - 1) <= 1e-5
