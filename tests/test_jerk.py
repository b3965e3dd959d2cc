"""Jerk limits (order 3): checked by finite differences of the acceleration, not only by traj(t, 3)."""

import numpy as np
import pytest
from conftest import TOL, motion_ratios

import jointtime
from jointtime import InvalidInputError, JointPath, Limits, retime
from oracles.double_s import double_s_duration

PANDA = jointtime.load_robot("panda")
#: libfranka's franka::kMaxJointJerk [rad/s^3] (robots/panda.toml)
FRANKA_JERK = np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0])
JERK_TOL = 1e-3


def _path(seed):
    rng = np.random.default_rng([77, seed])
    if seed % 3 == 2:  # a short motion: 1e-4 .. 1e-2 rad per joint
        q0 = PANDA.random_waypoints(1, rng)[0]
        return JointPath.from_waypoints([q0, q0 + 10 ** rng.uniform(-4, -2) * rng.uniform(-1, 1, 7)])
    return JointPath.from_waypoints(PANDA.random_waypoints(int(rng.integers(2, 7)), rng))


def jerk_ratio_by_finite_differences(traj, jmax, samples=40001):
    """max |qddot(t + dt) - qddot(t)| / dt / jmax: by the mean value theorem a lower bound of
    the true peak jerk that converges to it as dt -> 0; time-law nodes are sampled too."""
    T = traj.duration
    t = np.unique(np.r_[np.linspace(0.0, T, samples), np.clip(traj.law.t_nodes, 0, T)])
    a = traj(t, 2)
    fd = np.abs(np.diff(a, axis=0)) / np.diff(t)[:, None]
    return float((fd / jmax).max())


@pytest.fixture(scope="module")
def jerk_cases():
    out = []
    for seed in range(6):
        path = _path(seed)
        free = retime(path, PANDA.limits.without_jerk())
        for f in (1.0, 0.1, 0.01):
            jmax = f * FRANKA_JERK
            lim = Limits(PANDA.limits.velocity, PANDA.limits.acceleration, jerk=jmax)
            out.append((seed, f, jmax, path, free, retime(path, lim)))
    return out


def test_jerk_holds_by_finite_differences(jerk_cases):
    for seed, f, jmax, path, free, traj in jerk_cases:
        assert jerk_ratio_by_finite_differences(traj, jmax) <= 1 + JERK_TOL, (seed, f)


def test_reported_jerk_is_the_derivative_of_the_acceleration(jerk_cases):
    for seed, f, jmax, path, free, traj in jerk_cases[:6]:
        T = traj.duration
        t = np.linspace(0.05 * T, 0.95 * T, 57)
        dt = 1e-7 * T
        fd = (traj(t + dt, 2) - traj(t - dt, 2)) / (2 * dt)
        jerk = traj(t, 3)
        assert np.abs(fd - jerk).max() <= 1e-3 * np.abs(jerk).max() + 1e-6 * jmax.max()


def test_velocity_and_acceleration_still_hold(jerk_cases):
    for seed, f, jmax, path, free, traj in jerk_cases:
        assert max(motion_ratios(traj, PANDA.limits.velocity, PANDA.limits.acceleration)) <= 1 + TOL["limit"]


def test_jerk_costs_time_only_where_it_binds(jerk_cases):
    for seed, f, jmax, path, free, traj in jerk_cases:
        # a further limit never shortens the motion beyond the SCP's tolerance (tol = 1e-4)
        assert traj.duration >= free.duration * (1 - 1e-4)
    # a tenth of libfranka's jerk binds on long paths, a hundredth everywhere
    slow = [traj.duration / free.duration for seed, f, _, _, free, traj in jerk_cases if f == 0.01]
    assert min(slow) > 1.01


def test_jerk_limits_that_never_bind_change_nothing():
    for seed in (0, 1, 3):
        path = _path(seed)
        free = retime(path, PANDA.limits.without_jerk())
        lim = Limits(PANDA.limits.velocity, PANDA.limits.acceleration, jerk=1e3 * FRANKA_JERK)
        assert retime(path, lim).duration == pytest.approx(free.duration, rel=1e-3)


def test_limit_ratio_reports_jerk(jerk_cases):
    seed, f, jmax, path, free, traj = jerk_cases[2]
    r = traj.limit_ratio(20001)
    t = np.linspace(0.0, traj.duration, 20001)
    assert r["jerk"] == pytest.approx((np.abs(traj(t, 3)) / jmax).max(), rel=1e-9)


@pytest.mark.parametrize("jerk, match", [
    (np.ones(6), "jerk limits have 6 entries, expected 7"),
    (np.r_[np.ones(6), np.nan], "joint 6: jerk limit is NaN"),
    (np.r_[np.ones(6), 0.0], "joint 6: jerk limit 0.0 must be positive"),
    (-np.ones(7), "joint 0: jerk limit -1.0 must be positive"),
])
def test_bad_jerk_input(jerk, match):
    with pytest.raises(InvalidInputError, match=match):
        Limits(PANDA.limits.velocity, PANDA.limits.acceleration, jerk=jerk)


def test_infinite_jerk_means_unbounded():
    path = _path(0)
    lim = Limits(PANDA.limits.velocity, PANDA.limits.acceleration, jerk=np.full(7, np.inf))
    assert retime(path, lim).duration == retime(path, PANDA.limits.without_jerk()).duration


@pytest.mark.parametrize("seed", [0, 2, 4, 5])
def test_jerk_with_moving_ends(seed):
    """Stitching under libfranka's jerk: ends moving at a tenth of the velocity limit curve.

    The boundary states are met, jerk holds by finite differences, and velocity and
    acceleration by the independent checker.  (A bang-bang first guess from such an end
    starts with path jerk ~ alpha^2 / udot_0: seeds 2 and 5, short motions, raised
    SolverError before the guess became a jerk-limited start.)"""
    path = _path(seed)
    lim = Limits(PANDA.limits.velocity, PANDA.limits.acceleration, jerk=FRANKA_JERK)
    speed = []
    for u in path.interval:
        d1 = path(np.array([u]), 1)[0]
        speed.append(0.1 * float(np.min(PANDA.limits.velocity / np.maximum(np.abs(d1), 1e-12))))
    traj = retime(path, lim, start_velocity=speed[0], end_velocity=speed[1])
    s, sd, sdd, _ = traj.path_state(np.array([0.0, traj.duration]))
    assert np.allclose(sd, speed, rtol=1e-6) and np.abs(sdd).max() <= 1e-6 * max(speed) ** 2 / path.length
    assert jerk_ratio_by_finite_differences(traj, FRANKA_JERK) <= 1 + JERK_TOL
    assert max(motion_ratios(traj, PANDA.limits.velocity, PANDA.limits.acceleration)) <= 1 + TOL["limit"]


def test_binding_jerk_is_reached(jerk_cases):
    """A motion that jerk limits slow down must use them: its peak jerk (by finite
    differences) reaches the limit.  A profile slowed down uniformly after the SCP (as when
    the jerk between sample points was left unconstrained at the cells' end nodes) has
    peak jerk ``s^3`` of the limit: 0.84 slower gave 0.59."""
    for seed, f, jmax, path, free, traj in jerk_cases:
        if traj.duration > 1.01 * free.duration:
            assert jerk_ratio_by_finite_differences(traj, jmax) >= 0.99, (seed, f)


@pytest.mark.parametrize("seed, scale", [(1, 1.0), (2, 1.0), (3, 1e-2), (4, 1e-3)])
def test_motion_along_a_line_against_the_double_s(seed, scale):
    # along a line every joint's limit is a limit on the path speed, acceleration and jerk,
    # so the analytic optimum is the double S: no valid motion is faster, and a long
    # jerk-limited rest ramp (at most a fifth of the path before) made short motions 1.32x it
    lo, hi = PANDA.limits.position
    rng = np.random.default_rng(seed)
    q0, q1 = (lo + (hi - lo) * rng.uniform(0.2, 0.8, 7) for _ in range(2))
    q1 = q0 + scale * (q1 - q0)
    path = JointPath.from_waypoints([q0, q1])
    d = np.abs(q1 - q0) / np.linalg.norm(q1 - q0)
    for f in (1.0, 0.1, 0.01):
        lim = Limits(PANDA.limits.velocity, PANDA.limits.acceleration, jerk=f * FRANKA_JERK)
        best = double_s_duration(path.length, *(np.min(x / d) for x in (lim.velocity, lim.acceleration, lim.jerk)))
        ratio = retime(path, lim).duration / best
        assert 1.0 - 1e-6 <= ratio <= 1.2, (f, ratio)


def test_a_failed_step_back_keeps_the_feasible_iterate():
    # a 2.4e-3 rad line (double_s.py's line 7) on a fine grid: a step from a feasible
    # iterate broke the jerk at the points and no step back held it; the SCP took the
    # infeasible point, its QPs returned it unchanged, and it raised "no feasible
    # iterate in 40 SCP iterations".  It must keep the feasible iterate and converge.
    lo, hi = PANDA.limits.position
    rng = np.random.default_rng(0)
    for i in range(8):  # the lines of comparisons/double_s.py, up to its line 7
        q0, q1 = (lo + (hi - lo) * rng.uniform(0.2, 0.8, 7) for _ in range(2))
        if i >= 6:
            q1 = q0 + (q1 - q0) * 10 ** rng.uniform(-3, -1)
    path = JointPath.from_waypoints([q0, q1])
    assert path.length == pytest.approx(2.395e-3, rel=1e-3)
    jmax = 0.1 * FRANKA_JERK
    lim = Limits(PANDA.limits.velocity, PANDA.limits.acceleration, jerk=jmax)
    traj = retime(path, lim, segments=240)
    d = np.abs(q1 - q0) / np.linalg.norm(q1 - q0)
    best = double_s_duration(path.length, *(np.min(x / d) for x in (lim.velocity, lim.acceleration, lim.jerk)))
    assert 1.0 - 1e-6 <= traj.duration / best <= 1.1
    assert jerk_ratio_by_finite_differences(traj, jmax) <= 1 + JERK_TOL
    assert max(motion_ratios(traj, lim.velocity, lim.acceleration)) <= 1 + TOL["limit"]


def _double_s_lines():
    """double_s.py's lines: 6 long ones, then short ones (1e-3 to 1e-1 of a long one)."""
    lo, hi = PANDA.limits.position
    rng = np.random.default_rng(0)
    lines = []
    for i in range(8):
        q0, q1 = (lo + (hi - lo) * rng.uniform(0.2, 0.8, 7) for _ in range(2))
        if i >= 6:
            q1 = q0 + (q1 - q0) * 10 ** rng.uniform(-3, -1)
        lines.append((q0, q1))
    return lines


def _against_double_s(q0, q1, level: float, at_most: float, what):
    jmax = level * FRANKA_JERK
    lim = Limits(PANDA.limits.velocity, PANDA.limits.acceleration, jerk=jmax)
    path = JointPath.from_waypoints([q0, q1])
    d = np.abs(q1 - q0) / np.linalg.norm(q1 - q0)
    best = double_s_duration(path.length, *(np.min(x / d) for x in (lim.velocity, lim.acceleration, lim.jerk)))
    traj = retime(path, lim)
    assert 1.0 - 1e-6 <= traj.duration / best <= at_most, (what, traj.duration / best)
    assert jerk_ratio_by_finite_differences(traj, jmax) <= 1 + JERK_TOL, what
    assert max(motion_ratios(traj, lim.velocity, lim.acceleration)) <= 1 + TOL["limit"], what


def test_the_cells_after_a_jerk_limited_ramp_keep_its_jerk():
    # at a hundredth of libfranka's jerk: the rest ramp is the double S's first jerk phase,
    # and the cells after it continue (then reverse) that constant jerk while k ~ 1 /
    # distance.  With the rest grid's cells after it (a quarter of the ramp and more) the
    # ramp held 0.76 of the jerk limit and the reversal took ~5 cells: 1.076x the double S
    # on the 2.4e-3 rad line 7 and 1.112x on line 4 (now 1.055 and 1.025)
    lines = _double_s_lines()
    for i in (4, 7):
        _against_double_s(*lines[i], 0.01, 1.06, i)


def test_the_cells_after_a_jerk_limited_ramp_grow_smoothly_to_the_uniform_ones():
    # at a tenth of libfranka's jerk the ramp is shorter than a uniform cell; the rest
    # grid's cells after it jumped from a fifth of a uniform cell to a whole one while the
    # motion still reversed its jerk: 1.0057x and 1.011x the double S on lines 3 and 6
    # (1.0038 and 1.0050 with cells growing by 1.25 up to the uniform length)
    lines = _double_s_lines()
    for i, at_most in ((3, 1.0048), (6, 1.008)):
        _against_double_s(*lines[i], 0.1, at_most, i)


def _double_s_by_phases(L, V, A, J, n=20_001):
    """Position and speed of the double S with both ``A`` and ``V`` reached, from its seven
    jerk phases (``+J, 0, -J, 0, -J, 0, +J``) in closed form: an oracle by construction."""
    tj, ta = A / J, V / A + A / J
    tv = L / V - ta
    assert V * J >= A * A and tv >= 0.0  # (the case these phases describe)
    pos, speed, (p, v, a) = [], [], (0.0, 0.0, 0.0)
    for d, j in zip([tj, ta - 2 * tj, tj, tv, tj, ta - 2 * tj, tj], [J, 0.0, -J, 0.0, -J, 0.0, J]):
        s = np.linspace(0.0, d, n)
        pos.append(p + v * s + a * s**2 / 2 + j * s**3 / 6)
        speed.append(v + a * s + j * s**2 / 2)
        p, v, a = pos[-1][-1], speed[-1][-1], a + j * d
    assert abs(p - L) < 1e-12 and abs(v) < 1e-12
    return np.concatenate(pos), np.concatenate(speed)


@pytest.mark.parametrize("L, V, A, J", [(1.0, 0.5, 2.0, 20.0), (2.0, 1.0, 1.0, 100.0),
                                        (1.0, 0.5, 1.0, 4.0)])
def test_the_first_guess_filter_turns_the_trapezoid_into_the_double_s(L, V, A, J):
    # with jerk limits the first guess is the bang-bang law averaged over tau = A / J in time
    # (scp.moving_average): along a line that is the classical FIR construction of the double
    # S from the trapezoid, so its speed profile must be the double S's, built here from its phases
    from jointtime import scp
    u = np.linspace(0.0, L, 2001)
    trapezoid = np.minimum.reduce([2.0 * A * u, np.full_like(u, V * V), 2.0 * A * (L - u)])
    guess = np.sqrt(scp.moving_average(u, trapezoid, A / J))
    pos, speed = _double_s_by_phases(L, V, A, J)
    # (a tau 10 % off gives 1.2e-4 and more)
    assert np.max(np.abs(guess - np.interp(u, pos, speed))) <= 1e-5 * V


@pytest.mark.parametrize("L, A, J", [(1.0, 2.0, 20.0), (0.05, 1.0, 100.0), (1.0, 1.0, 4.0)])
def test_the_first_guess_of_a_motion_without_cruise_is_its_double_s(L, A, J):
    # a bang-bang triangle switches from +A to -A at its peak, which the average over A / J
    # turns into a path jerk of 2 J; below the peak speed of the double S that reaches A
    # without cruising (scp.double_s_peak_speed) it cruises for A / J there, and its average
    # is that double S, built here from its phases (a cruise of 1e-12 of the motion)
    from jointtime import scp
    V = scp.double_s_peak_speed(L, A, J)
    u = np.linspace(0.0, L, 2001)
    triangle = np.minimum(2.0 * A * u, 2.0 * A * (L - u))
    guess = np.sqrt(scp.moving_average(u, np.minimum(triangle, V * V), A / J))
    pos, speed = _double_s_by_phases(L, V * (1.0 - 1e-12), A, J)
    assert np.max(np.abs(guess - np.interp(u, pos, speed))) <= 1e-5 * V


def test_the_first_guess_filter_keeps_a_motion_that_goes_on_at_its_end_speeds():
    # a moving end's law goes on at its speed before and after (scp.moving_average): a
    # constant speed averaged stays that speed up to both ends (held positions there, as
    # at rest, halved it at the ends)
    from jointtime import scp
    u = np.linspace(0.0, 0.3, 301)
    out = scp.moving_average(u, np.full_like(u, 0.7**2), 0.05)
    assert np.max(np.abs(np.sqrt(out) - 0.7)) <= 1e-9


@pytest.mark.parametrize("amplitude, level", [(1.2e-4, 0.01), (1.5e-4, 0.1), (1e-3, 0.01)])
def test_a_short_line_moving_at_both_ends_under_low_jerk(amplitude, level):
    # both ends at a tenth of the speed cap on a straight line: the constant-speed motion
    # is valid (no acceleration, no jerk), so the optimum exists and is no slower.  The
    # speed is ~1,700 path lengths per second there, and the order-3 secants' trust region
    # (0.05 in k) alone broke every row by up to 8,800x the room the jerk limit left: PIQP
    # found the QPs infeasible and retime raised SolverError (constraints.SECANT_ROOM)
    q0 = PANDA.random_waypoints(1, np.random.default_rng(5))[0]
    path = JointPath.from_waypoints([q0, q0 + amplitude * np.array([1, -1, 1, 1, -1, 1, -1])])
    jmax = level * FRANKA_JERK
    lim = Limits(PANDA.limits.velocity, PANDA.limits.acceleration, jerk=jmax)
    d1 = np.abs(path(np.array([path.interval[0]]), 1)[0])
    speed = 0.1 * float(np.min(PANDA.limits.velocity / d1))
    traj = retime(path, lim, start_velocity=speed, end_velocity=speed)
    assert traj.duration <= path.length / speed * (1 + 1e-9)
    _, sd, _, _ = traj.path_state(np.array([0.0, traj.duration]))
    assert np.allclose(sd, speed, rtol=1e-6)
    assert jerk_ratio_by_finite_differences(traj, jmax) <= 1 + JERK_TOL
    assert max(motion_ratios(traj, PANDA.limits.velocity, PANDA.limits.acceleration)) <= 1 + TOL["limit"]


@pytest.mark.parametrize("L, J", [(1.0, 20.0), (0.3, 5000.0), (2e-4, 50.0)])
def test_the_first_guess_of_a_motion_bound_by_jerk_alone_is_its_double_s(L, J):
    # too short for its acceleration limit, a rest-to-rest motion's guess is the rectangle at
    # the double S's peak speed averaged twice (scp.jerk_bound_double_s); against the four
    # jerk phases +J, -J, -J, +J of T_j = (L / (2 J))^(1/3) built in closed form
    from jointtime import scp
    t_j = (L / (2.0 * J)) ** (1.0 / 3.0)
    pos, speed, (p, v, a) = [], [], (0.0, 0.0, 0.0)
    for j in (J, -J, -J, J):
        s = np.linspace(0.0, t_j, 20_001)
        pos.append(p + v * s + a * s**2 / 2 + j * s**3 / 6)
        speed.append(v + a * s + j * s**2 / 2)
        p, v, a = pos[-1][-1], speed[-1][-1], a + j * t_j
    pos, speed = np.concatenate(pos), np.concatenate(speed)
    u = np.linspace(0.0, L, 2001)
    steep = 1e4 * J * t_j  # a bang-bang law whose acceleration is far from binding
    bang_bang = np.minimum.reduce([2.0 * steep * u, np.full_like(u, 1e9), 2.0 * steep * (L - u)])
    guess = np.sqrt(scp.jerk_bound_double_s(u, bang_bang, J))
    assert np.max(np.abs(guess - np.interp(u, pos, speed))) <= 1e-4 * speed.max()


def test_a_long_walk_under_a_tenth_of_the_jerk_limit_is_not_left_far_from_its_optimum():
    # a 500-waypoint random walk at a tenth of libfranka's jerk "converged" at 39.65 s, 1.25x
    # the 31.71 s it reaches now: from a first guess that broke the speed caps between its
    # nodes the first QP came out far too slow, and the steps in k stayed inside their trust
    # region (scp.below_cell_caps).  Oracle: TOPP-RA without jerk limits, a lower bound on
    # any jerk-limited motion up to its grid's error; jerk by finite differences
    rng = np.random.default_rng(0)
    w = PANDA.random_waypoints(1, rng) + np.cumsum(rng.normal(scale=0.01, size=(500, 7)), axis=0)
    path = JointPath.from_waypoints(w)
    free = Limits(PANDA.limits.velocity, PANDA.limits.acceleration)
    lim = Limits(PANDA.limits.velocity, PANDA.limits.acceleration, jerk=0.1 * FRANKA_JERK)
    traj = retime(path, lim)
    bound = retime(path, free, "toppra", grid_points=2000).duration
    assert traj.duration <= 1.08 * bound, traj.duration / bound
    assert jerk_ratio_by_finite_differences(traj, lim.jerk, samples=200_001) <= 1 + JERK_TOL
    assert max(motion_ratios(traj, PANDA.limits.velocity, PANDA.limits.acceleration)) <= 1 + TOL["limit"]


def test_a_velocity_peak_in_a_piece_where_the_jerk_binds_is_seen():
    # the dense check zoomed only around each piece's worst sample over all limits; on this
    # path at a hundredth of libfranka's jerk that was the jerk's, and a velocity peak of
    # 1 + 8.3e-6 between two first-level samples of the same piece went unseen (no refinement,
    # no slow-down).  Each limit within constraints.ZOOM_NEAR of its bound now gets its own zoom.
    # Oracle: the velocity sampled in time (time-law inversion, not the u-domain check)
    rng = np.random.default_rng([43, 45])
    path = JointPath.from_waypoints(PANDA.random_waypoints(int(rng.integers(2, 9)), rng))
    lim = Limits(PANDA.limits.velocity, PANDA.limits.acceleration, jerk=0.01 * FRANKA_JERK,
                 position=PANDA.limits.position)
    traj = retime(path, lim)
    t = np.linspace(0.0, traj.duration, 200_001)
    assert (np.abs(traj(t, 1)) / lim.velocity).max() <= 1 + 1e-6


def test_the_first_guess_is_below_the_speed_at_which_the_path_alone_uses_the_jerk_limit():
    # with k = k' = 0 the joint jerk is q''' udot^3: a guess faster than
    # (j / |q'''|)^(1/3) breaks the jerk limit whatever the SCP does with k.  On a random
    # walk at a hundredth of libfranka's jerk the guess's node speeds must stay below that
    # cap at the sample points of both cells next to each node.  Oracle: q''' by central
    # differences of the path's positions, the node speed from the guess's l
    from jointtime.scp import Options, Problem, UnitPath

    robot = jointtime.load_robot("panda")
    rng = np.random.default_rng(3)
    w = robot.random_waypoints(1, rng) + np.cumsum(rng.normal(scale=0.01, size=(60, 7)), axis=0)
    unit = UnitPath(JointPath.from_waypoints(w))
    limits = Limits(robot.limits.velocity, robot.limits.acceleration, jerk=0.01 * FRANKA_JERK)
    prob = Problem(unit, limits.constraints, "continuous", Options(segments=120), (0.0, 0.0, 0.0, 0.0))
    l_node = prob.param.profile(prob.initial_x()).la
    u, seg = prob.pts.u, prob.pts.seg
    d = 1e-4
    mid = np.clip(u, 2 * d, 1.0 - 2 * d)
    q3 = (unit(mid + 2 * d) - 2 * unit(mid + d) + 2 * unit(mid - d) - unit(mid - 2 * d)) / (2 * d**3)
    with np.errstate(divide="ignore"):
        cap = np.min((0.01 * FRANKA_JERK / np.abs(q3)) ** (1.0 / 3.0), axis=1)
    exp = prob.param.kind == 0
    worst = max(np.exp(l_node[c]) / cap[(seg == c - 1) | (seg == c)].min() for c in np.flatnonzero(exp[1:-1]) + 1)
    assert worst <= 1 + 1e-3, worst


def test_a_converged_iterate_is_refined_even_after_the_rounds_of_the_moving_ones():
    # at a tenth of libfranka's jerk this 50-waypoint walk's iterates crawl for 20
    # iterations and each settled one took a refinement round: with one budget of 8 its
    # converged iterate was left 1.9 % over the acceleration limit, and the uniform
    # slow-down cost 0.94 %.  The converged iterate has rounds of its own: the motion is as
    # fast as with a budget five times larger (1e-4), the slow-down within refine_above,
    # and the limits hold by finite differences
    rng = np.random.default_rng(0)
    w = PANDA.random_waypoints(1, rng) + np.cumsum(rng.normal(scale=0.01, size=(50, 7)), axis=0)
    path = JointPath.from_waypoints(w)
    jmax = 0.1 * FRANKA_JERK
    lim = Limits(PANDA.limits.velocity, PANDA.limits.acceleration, jerk=jmax)
    traj = retime(path, lim)
    roomy = retime(path, lim, max_refinements=40)
    assert traj.duration <= roomy.duration * (1 + 1e-4), (traj.duration, roomy.duration)
    assert traj.info.details["scaled_by"] >= (1 + 1e-4) ** -0.5
    assert jerk_ratio_by_finite_differences(traj, jmax) <= 1 + JERK_TOL
    assert max(motion_ratios(traj, PANDA.limits.velocity, PANDA.limits.acceleration)) <= 1 + TOL["limit"]
