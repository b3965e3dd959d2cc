"""Every class of bad or awkward input: the exact exception, or the documented valid result.

Decisions (README, "Errors and edge cases"): an infinite limit means that joint
is unbounded; all waypoints identical is an error (zero-length path); ``t``
outside ``[0, T]`` raises; a scalar ``t`` gives one row; a path that comes back
along itself stops at the turning point.
"""

import warnings

import numpy as np
import pytest
from conftest import TOL, assert_valid

import jointtime
from jointtime import (InfeasibleError, InvalidInputError, JointPath, JointtimeError, Limits,
                       SolverError, retime)
from jointtime import qp as qp_module

PANDA = jointtime.load_robot("panda")
# kinematic limits only: these synthetic paths start at q = 0, which is outside the
# Panda's joint-4 range (position limits are tested in tests/test_planner_paths.py)
LIM = Limits(PANDA.limits.velocity, PANDA.limits.acceleration)
Z = np.zeros(7)
E = np.eye(7)


def _line(length=1.0, joint=0):
    return JointPath.from_waypoints([Z, length * E[joint]])


def _assert_valid(traj, path=None, samples=TOL["samples"]):
    """Finite, within the limits on an independent dense time sampling, from the first waypoint to the last."""
    assert_valid(traj, traj.limits.velocity, traj.limits.acceleration, path, samples)


# ------------------------------------------------------------------ shapes

@pytest.mark.parametrize("w", [np.zeros(3), np.zeros((2, 3, 1)), 5.0, [[[0.0]]]])
def test_waypoints_not_2d(w):
    with pytest.raises(InvalidInputError, match="2-D"):
        JointPath.from_waypoints(w)


def test_single_waypoint():
    with pytest.raises(InvalidInputError, match="at least 2 waypoints, got 1"):
        JointPath.from_waypoints([[0.0, 1.0, 2.0]])


@pytest.mark.parametrize("w, match", [(np.zeros((0, 3)), "got 0"), (np.zeros((4, 0)), "zero joints"),
                                      ([], "2-D"), ([[]], "zero joints")])
def test_empty_waypoints(w, match):
    with pytest.raises(InvalidInputError, match=match):
        JointPath.from_waypoints(w)


@pytest.mark.parametrize("v, a", [([], []), ([[1.0]], [[1.0]]), (1.0, 1.0)])
def test_empty_or_misshapen_limits(v, a):
    with pytest.raises(InvalidInputError, match="non-empty 1-D"):
        Limits(v, a)


def test_dof_mismatch():
    with pytest.raises(InvalidInputError, match="limits are for 6 joints but the path has 7"):
        retime(_line(), Limits(LIM.velocity[:6], LIM.acceleration[:6]))
    with pytest.raises(InvalidInputError, match="acceleration limits have 6 entries, expected 7"):
        Limits(LIM.velocity, LIM.acceleration[:6])


@pytest.mark.parametrize("w", [[["a", "b"], ["c", "d"]], [[0.0, 1.0], [2.0]], [[1 + 2j], [3j]]])
def test_non_numeric_or_ragged_waypoints(w):
    with pytest.raises(InvalidInputError):
        JointPath.from_waypoints(w)


def test_wrong_argument_types():
    with pytest.raises(InvalidInputError, match="path must be a JointPath"):
        retime(np.zeros((2, 7)), LIM)
    with pytest.raises(InvalidInputError, match="limits must be a Limits"):
        retime(_line(), (LIM.velocity, LIM.acceleration))


# ------------------------------------------------------------------ values

@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_waypoint_names_waypoint_and_joint(bad):
    w = np.zeros((3, 7))
    w[1] = 1.0
    w[2, 4] = bad
    with pytest.raises(InvalidInputError, match=f"waypoint 2, joint 4 is {bad}"):
        JointPath.from_waypoints(w)


def test_path_length_overflow():
    with pytest.raises(InvalidInputError, match="overflows"):
        JointPath.from_waypoints([[-1e308, 1e308], [1e308, -1e308]])


@pytest.mark.parametrize("kind", ["velocity", "acceleration"])
def test_nan_limit_names_the_joint(kind):
    v, a = LIM.velocity.copy(), LIM.acceleration.copy()
    (v if kind == "velocity" else a)[3] = np.nan
    with pytest.raises(InvalidInputError, match=f"joint 3: {kind} limit is NaN"):
        Limits(v, a)


@pytest.mark.parametrize("value", [0.0, -2.0, -np.inf])
def test_zero_or_negative_limit_names_joint_and_value(value):
    a = LIM.acceleration.copy()
    a[5] = value
    with pytest.raises(InvalidInputError, match=f"joint 5: acceleration limit {value} must be positive"):
        Limits(LIM.velocity, a)


def test_infinite_velocity_limit_means_unbounded_for_that_joint():
    path = JointPath.from_waypoints([Z, E[0] + 0.1 * E[1]])
    v = LIM.velocity.copy()
    v[0] = np.inf
    free = retime(path, Limits(v, LIM.acceleration))
    _assert_valid(free)
    bounded = retime(path, LIM)
    peak = np.abs(free(np.linspace(0, free.duration, 2001), 1)[:, 0]).max()
    assert peak > 1.2 * LIM.velocity[0]  # joint 0 really is unbounded ...
    assert free.duration < bounded.duration  # ... and the motion is faster for it


def test_infinite_acceleration_limit_means_unbounded_for_that_joint():
    # joint 0's acceleration limit binds (15 / 0.98 < 7.5 / 0.196 in path units)
    path = JointPath.from_waypoints([Z, E[0] + 0.2 * E[1]])
    a = LIM.acceleration.copy()
    a[0] = np.inf
    traj = retime(path, Limits(LIM.velocity, a))
    _assert_valid(traj)
    assert traj.duration < retime(path, LIM).duration


def test_all_limits_infinite_is_an_error():
    with pytest.raises(InvalidInputError, match="all velocity and acceleration limits are infinite"):
        Limits(np.full(7, np.inf), np.full(7, np.inf))


def test_every_moving_joint_unbounded_is_an_error():
    v, a = np.full(7, np.inf), np.full(7, np.inf)
    v[3] = a[3] = 1.0  # joint 3 is bounded but does not move
    with pytest.raises(InvalidInputError, match=r"joints 0\) has infinite velocity and acceleration"):
        retime(_line(), Limits(v, a))


def test_only_acceleration_limits():
    """Velocity unbounded on every joint: an acceleration-limited motion, near the bang-bang time."""
    path = _line(1.0)
    traj = retime(path, Limits(np.full(7, np.inf), LIM.acceleration))
    _assert_valid(traj)
    bang_bang = 2 * np.sqrt(1.0 / LIM.acceleration[0])
    assert bang_bang <= traj.duration <= 1.1 * bang_bang


def test_only_velocity_limits():
    """Acceleration unbounded on every joint: a velocity-limited motion, near length / vmax."""
    path = _line(1.0)
    traj = retime(path, Limits(LIM.velocity, np.full(7, np.inf)))
    _assert_valid(traj)
    assert 1.0 / LIM.velocity[0] <= traj.duration <= 1.1 / LIM.velocity[0]


@pytest.mark.parametrize("c", [0.1, 30.0])
def test_extreme_limit_scales(c):
    """Velocity limits times c and acceleration limits times c^2 (1e-2 and 900): time over c."""
    path = JointPath.from_waypoints(PANDA.random_waypoints(4, np.random.default_rng(8)))
    ref = retime(path, LIM)
    traj = retime(path, LIM.scaled(c, c**2))
    _assert_valid(traj)
    # q(c t) is feasible for the scaled limits iff q(t) is for the originals
    assert traj.duration * c == pytest.approx(ref.duration, rel=1e-3)


# ------------------------------------------------------------------ geometry

def test_consecutive_duplicates_are_merged_and_change_nothing():
    w = PANDA.random_waypoints(4, np.random.default_rng(1))
    dup = np.r_[w[:1], w[:1], w[1:2], w[1:2] + 1e-13, w[2:], w[-1:]]
    p1, p2 = JointPath.from_waypoints(w), JointPath.from_waypoints(dup)
    assert len(p2.waypoints) == 4
    np.testing.assert_array_equal(p2.waypoints[-1], dup[-1])  # ends exactly on the goal
    t1, t2 = retime(p1, LIM), retime(p2, LIM)
    assert t1.duration == pytest.approx(t2.duration, rel=1e-9)


def test_nearly_repeated_waypoint_is_merged_or_kept_on_request_and_retimed():
    # toppra's NaN complaint: a waypoint 1e-9 rad from its neighbour, in another direction
    w = np.array([Z, E[0], E[0] + 1e-9 * E[1], 2 * E[0] + E[1]])
    merged = JointPath.from_waypoints(w)
    assert len(merged.waypoints) == 3 and merged.merged == 1
    assert merged.merge_distance == pytest.approx(1e-9 / np.sqrt(2), rel=1e-6)
    kept = JointPath.from_waypoints(w, merge_tol=1e-9)
    assert len(kept.waypoints) == 4 and kept.merged == 0
    _assert_valid(retime(merged, LIM))
    _assert_valid(retime(kept, LIM))


def test_all_waypoints_identical_is_an_error():
    with pytest.raises(InvalidInputError, match="all 5 waypoints are identical"):
        JointPath.from_waypoints(np.tile(PANDA.random_waypoints(1, np.random.default_rng(0)), (5, 1)))


def test_joint_that_never_moves_stays_exactly_still():
    w = PANDA.random_waypoints(5, np.random.default_rng(2))
    w[:, 3] = -1.0
    traj = retime(JointPath.from_waypoints(w), LIM)
    _assert_valid(traj)
    t = np.linspace(0, traj.duration, 2001)
    assert np.all(traj(t, 1)[:, 3] == 0.0) and np.all(traj(t, 2)[:, 3] == 0.0)
    np.testing.assert_allclose(traj(t)[:, 3], -1.0, atol=1e-15)


@pytest.mark.parametrize("w", [
    [Z, E[0], Z],  # A, B, A on a line, one joint
    [Z, E[0] + E[1], Z],
    "random",  # out and back along a curve through random waypoints
])
def test_path_that_stops_and_reverses(w):
    """Out along a path and back along the same path: every joint stops at the far end."""
    if isinstance(w, str):
        out = PANDA.random_waypoints(4, np.random.default_rng(5))
        w = np.r_[out, out[-2::-1]]
    w = np.asarray(w, dtype=float)
    path = JointPath.from_waypoints(w)
    traj = retime(path, LIM)
    _assert_valid(traj)
    turn = path.knots_u[len(w) // 2]  # the middle waypoint
    # q'(u) = 0 at the turning point, so the joint velocity is zero whatever udot is
    assert np.abs(path(turn, 1)).max() <= 1e-9
    lo, hi = 0.0, traj.duration  # the instant the path parameter reaches the turn
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if traj.path_parameter(mid)[0] < turn else (lo, mid)
    t_turn = 0.5 * (lo + hi)
    np.testing.assert_allclose(traj(t_turn)[0], w[len(w) // 2], atol=1e-9)  # reaches the far end
    t = np.linspace(0, traj.duration, 20001)
    speed = np.linalg.norm(traj(t, 1), axis=1)
    assert np.linalg.norm(traj(t_turn, 1)) <= 1e-6 * speed.max()  # and stops there
    assert 0 < t_turn < traj.duration and speed[t > t_turn].max() > 0.1 * speed.max()  # then comes back
    assert np.all(np.diff(traj.path_parameter(t)) >= 0)  # forwards along the path: the reversal is in q


@pytest.mark.parametrize("size", [1e-6, 1e-4])
def test_tiny_motion(size):
    """1e-6 rad: valid and as fast as the limits allow (the duration scales like sqrt(length))."""
    path = JointPath.from_waypoints([Z, size * (E[0] + E[2])])
    traj = retime(path, LIM)
    _assert_valid(traj)
    ref = retime(path, LIM, "toppra")
    assert traj.duration <= TOL["duration_worst"] * ref.duration


def test_long_motion_several_full_turns():
    w = np.array([Z, 8 * np.pi * np.ones(7), 4 * np.pi * np.ones(7) + E[0]])
    path = JointPath.from_waypoints(w)
    traj = retime(path, LIM)
    _assert_valid(traj)
    assert traj.duration >= 8 * np.pi / LIM.velocity.min()  # no joint is faster than its limit
    assert traj.duration <= TOL["duration_worst"] * retime(path, LIM, "toppra").duration


def test_1000_waypoints():
    rng = np.random.default_rng(3)
    w = np.cumsum(rng.normal(scale=0.01, size=(1000, 7)), axis=0)  # a planner's dense output
    path = JointPath.from_waypoints(w)
    traj = retime(path, LIM)
    assert traj.info.details["grid_points"] >= 1000  # the grid resolves the waypoints
    _assert_valid(traj)


def test_coarse_grid_on_many_waypoints_fails_clearly():
    """Fewer cells than waypoint gaps: the SCP misses peaks between them, and the last check says so."""
    rng = np.random.default_rng(3)
    path = JointPath.from_waypoints(np.cumsum(rng.normal(scale=0.01, size=(1000, 7)), axis=0))
    try:
        traj = retime(path, LIM, segments=50)
    except SolverError as e:
        assert "exceeds its limit" in str(e) and "segments" in str(e)
    else:  # if the SCP ever resolves the path on a coarse grid, the result must still be valid
        _assert_valid(traj)


# ------------------------------------------------------------------ boundary states

@pytest.mark.parametrize("where", ["start", "end"])
def test_boundary_velocity_above_the_limit(where):
    with pytest.raises(InfeasibleError, match=f"{where} state: joint 0 velocity 3 exceeds its limit 2.175"):
        retime(_line(), LIM, **{f"{where}_velocity": 3.0})


@pytest.mark.parametrize("where", ["start", "end"])
def test_negative_boundary_velocity(where):
    with pytest.raises(InvalidInputError, match=f"{where}_velocity must be >= 0"):
        retime(_line(), LIM, **{f"{where}_velocity": -0.5})


@pytest.mark.parametrize("value", [np.nan, np.inf, "fast", None])
def test_non_finite_or_non_numeric_boundary(value):
    with pytest.raises(InvalidInputError, match="start_velocity must be"):
        retime(_line(), LIM, start_velocity=value)


def test_acceleration_at_rest():
    with pytest.raises(InvalidInputError, match="end_acceleration must be 0 when end_velocity is 0"):
        retime(_line(), LIM, end_acceleration=-1.0)


def test_boundary_acceleration_above_the_limit():
    with pytest.raises(InfeasibleError, match="start state: joint 0 acceleration 20 exceeds its limit 15"):
        retime(_line(), LIM, start_velocity=1.0, start_acceleration=20.0)


@pytest.mark.parametrize("where, sdd", [("start", 1.0), ("end", -1.0)])
def test_at_the_velocity_limit_accelerating_past_it(where, sdd):
    with pytest.raises(InfeasibleError, match=f"{where} state: joint 0 velocity 2.175 is at its limit"):
        retime(_line(), LIM, **{f"{where}_velocity": 2.175, f"{where}_acceleration": sdd})


def test_at_the_velocity_limit_braking_is_fine():
    traj = retime(_line(), LIM, start_velocity=2.175, start_acceleration=-1.0)
    _assert_valid(traj)
    _, sd, sdd, _ = traj.path_state(0.0)
    assert sd[0] == pytest.approx(2.175, rel=1e-12) and sdd[0] == pytest.approx(-1.0, abs=1e-9)


def test_stop_that_cannot_be_made():
    # 2 rad/s with 0.01 rad to stop needs 200 rad/s^2; the limit is 15
    with pytest.raises(InfeasibleError):
        retime(_line(0.01), LIM, start_velocity=2.0)


# ------------------------------------------------------------------ options

@pytest.mark.parametrize("options, match", [
    ({"segments": 2}, "segments must be >= 4"),
    ({"segments": 10.5}, "segments must be an integer"),
    ({"segments": "many"}, "segments must be an integer"),
    ({"max_iterations": 0}, "max_iterations must be >= 1"),
    ({"tol": -1.0}, "tol must be > 0"),
    ({"tol": np.nan}, "tol must be a finite number"),
    ({"ramp_fraction": 0.5}, "ramp_fraction must be in"),
    ({"initial_slack": -1.0}, "initial_slack must be positive"),
    ({"initial_slack": [1.0, 2.0]}, "initial_slack must be a scalar or have one entry"),
    ({"objective": "fast"}, "objective must be one of"),
    ({"nonsense": 1}, "unknown options"),
])
def test_bad_options(options, match):
    with pytest.raises(InvalidInputError, match=match):
        retime(_line(), LIM, **options)


def test_bad_method_grid_and_jerk():
    with pytest.raises(InvalidInputError, match="unknown method"):
        retime(_line(), LIM, "magic")
    with pytest.raises(InvalidInputError, match="grid_points must be an integer"):
        retime(_line(), LIM, "toppra", grid_points=10.5)
    with pytest.raises(InvalidInputError, match="do not apply to method 'toppra'"):
        retime(_line(), LIM, "toppra", segments=10)
    for method in ("discontinuous", "toppra"):
        with pytest.raises(InvalidInputError, match=f"method '{method}' cannot hold jerk limits"):
            retime(_line(), Limits(LIM.velocity, LIM.acceleration, np.ones(7)), method)


# ------------------------------------------------------------------ evaluation

@pytest.fixture(scope="module")
def traj():
    return retime(JointPath.from_waypoints(PANDA.random_waypoints(3, np.random.default_rng(4))), LIM)


def test_t_outside_the_motion_raises(traj):
    T = traj.duration
    for t in (-1e-3, T * (1 + 1e-6) + 1e-6, [0.0, T + 1.0]):
        with pytest.raises(InvalidInputError, match=r"t must lie in \[0, "):
            traj(t)
    # within 1e-9 T of the ends: clamped (rounding of a caller's time grid)
    np.testing.assert_array_equal(traj(T * (1 + 1e-10)), traj(T))
    np.testing.assert_array_equal(traj(-1e-10 * T), traj(0.0))


def test_scalar_t_gives_one_row(traj):
    for order in range(4):
        out = traj(0.3 * traj.duration, order)
        assert out.shape == (1, 7)
        np.testing.assert_array_equal(out, traj(np.array([0.3 * traj.duration]), order))


def test_empty_t(traj):
    for order in range(4):
        assert traj(np.empty(0), order).shape == (0, 7)
    assert traj.path_parameter([]).shape == (0,)


@pytest.mark.parametrize("t", [np.nan, [0.1, np.inf], np.zeros((2, 2)), "now"])
def test_bad_t(traj, t):
    with pytest.raises(InvalidInputError):
        traj(t)


def test_bad_order_and_sample_period(traj):
    with pytest.raises(InvalidInputError, match="order must be 0, 1, 2 or 3"):
        traj(0.0, 4)
    for dt in (0.0, -1e-3, np.nan):
        with pytest.raises(InvalidInputError, match="dt must be a positive finite number"):
            traj.sample(dt)


# ------------------------------------------------------------------ solver statuses

STATUSES = ["PIQP_MAX_ITER_REACHED", "PIQP_PRIMAL_INFEASIBLE", "PIQP_DUAL_INFEASIBLE",
            "PIQP_NUMERICS", "PIQP_UNSOLVED", "PIQP_INVALID_SETTINGS"]


def test_piqp_statuses_map_to_names():
    """Real PIQP runs: an infeasible QP, an unbounded QP, an iteration cap."""
    import scipy.sparse as sp

    P, A, b = sp.csc_matrix((1, 1)), sp.csc_matrix((0, 1)), np.empty(0)
    G = sp.csc_matrix(np.array([[1.0], [-1.0]]))
    assert qp_module.QPSolver().solve(P, [0.0], A, b, G, [-1.0, -1.0]).status == "PIQP_PRIMAL_INFEASIBLE"
    assert qp_module.QPSolver().solve(P, [1.0], A, b, G[:1], [0.0]).status == "PIQP_DUAL_INFEASIBLE"
    P2 = sp.csc_matrix(np.eye(1))
    capped = qp_module.QPSolver(max_iter=1).solve(P2, [1.0], A, b, G, [-0.5, 1.0])
    assert capped.status == "PIQP_MAX_ITER_REACHED"


@pytest.mark.parametrize("status", STATUSES)
@pytest.mark.parametrize("from_call", [1, 2])
def test_every_piqp_failure_is_typed_or_the_result_still_valid(monkeypatch, status, from_call):
    """Inject a PIQP failure from the n-th QP solve on: a typed error, or a checked trajectory."""
    real = qp_module.QPSolver.solve
    calls = {"n": 0}

    def failing(self, P, c, A, b, G, h):
        calls["n"] += 1
        res = real(self, P, c, A, b, G, h)
        if calls["n"] < from_call:
            return res
        return qp_module.QPResult(np.full_like(res.x, np.nan), status, res.iterations,
                                  res.setup_time, res.solve_time)

    monkeypatch.setattr(qp_module.QPSolver, "solve", failing)
    path = JointPath.from_waypoints(PANDA.random_waypoints(4, np.random.default_rng(6)))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            traj = retime(path, LIM)
        except (InfeasibleError, SolverError) as e:
            assert status in str(e)  # says what PIQP returned
            if isinstance(e, InfeasibleError):
                assert status == "PIQP_PRIMAL_INFEASIBLE" and from_call == 1
            traj = None
    if traj is not None:
        assert from_call > 1 and status in traj.info.status  # stopped early, said so
        # and told the caller: the motion holds the limits but is not the converged one
        told = [w for w in caught if issubclass(w.category, jointtime.errors.ConvergenceWarning)]
        assert len(told) == 1 and status in str(told[0].message)
        _assert_valid(traj)
    assert calls["n"] >= from_call  # the failure was injected


def test_transient_piqp_failure_is_retried(monkeypatch):
    real = qp_module.QPSolver.solve
    calls = {"n": 0}

    def flaky(self, P, c, A, b, G, h):
        calls["n"] += 1
        res = real(self, P, c, A, b, G, h)
        if calls["n"] == 3:
            return qp_module.QPResult(res.x, "PIQP_NUMERICS", res.iterations, res.setup_time, res.solve_time)
        return res

    path = JointPath.from_waypoints(PANDA.random_waypoints(4, np.random.default_rng(6)))
    ref = retime(path, LIM)
    monkeypatch.setattr(qp_module.QPSolver, "solve", flaky)
    traj = retime(path, LIM)
    _assert_valid(traj)
    assert traj.duration == pytest.approx(ref.duration, rel=1e-6)


def test_errors_share_one_base_class():
    for exc in (InvalidInputError, InfeasibleError, SolverError):
        assert issubclass(exc, JointtimeError)
    assert issubclass(InvalidInputError, ValueError)
