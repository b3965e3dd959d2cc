"""Changing course mid-motion (jointtime.replan, jointtime.retime_from, state paths).

Every property is checked through positions only, by finite differences of the public
``traj(t)`` (or ``path(u)``) at instants on either side of the switch, never by the
trajectory's own derivatives or its limit checker.
"""

import numpy as np
import pytest
from conftest import TOL

import jointtime
from jointtime import InfeasibleError, InvalidInputError, JointPath, retime
from jointtime.replan import SwitchedTrajectory, state_path
from oracles import switch_fd

#: Continuity at a switch (the issue's bar): position [rad], velocity [rad/s],
#: acceleration [fraction of its limit].
JUMP = {"position": 1e-9, "velocity": 1e-6, "acceleration": 1e-4}
#: Step [s] of the one-sided finite differences at a switch.
H_SWITCH = 1e-4


def one_sided_state(f, t0: float, side: int, h: float = H_SWITCH) -> np.ndarray:
    """``(q, qdot, qddot)`` of ``f`` at ``t0`` seen from one side, shape (3, dof).

    A quartic is fitted through ``f`` at ``t0 + side h k`` (``k = 1..5`` on the left, so
    no sample is at the switch itself; ``k = 0..4`` on the right, which owns ``t0``) and
    its value and first two derivatives at ``t0`` are returned.  Positions only.
    """
    k = np.arange(1, 6) if side < 0 else np.arange(5)
    x = side * h * k
    q = f(t0 + x)
    c = np.polynomial.polynomial.polyfit(x, q, 4)
    return np.array([c[0], c[1], 2.0 * c[2]])


def jumps_at(traj, ts: float, acceleration: np.ndarray) -> dict:
    """Largest jump of position, velocity and acceleration (relative to ``acceleration``) at
    ``ts``: the difference of the one-sided limits as the step goes to 0
    (:func:`switch_fd.jumps`), which a steep but continuous change farther than the finest
    step from ``ts`` does not enter."""
    span = (0.0, traj.duration)
    return {name: j for name, (j, _, _) in switch_fd.jumps(traj, ts, acceleration, span=span).items()}


def fd_ratios(traj, limits, samples: int = TOL["samples"], h: float = 1e-4) -> dict:
    """Worst ``|value| / limit`` over the whole motion by central differences of positions."""
    t = np.linspace(2 * h, traj.duration - 2 * h, samples)
    q = [traj(t + k * h) for k in (-2, -1, 0, 1, 2)]
    out = {"velocity": (np.abs(q[3] - q[1]) / (2 * h) / limits.velocity).max(),
           "acceleration": (np.abs(q[3] - 2 * q[2] + q[1]) / h**2 / limits.acceleration).max()}
    if limits.jerk is not None:
        out["jerk"] = (np.abs(q[4] - 2 * q[3] + 2 * q[1] - q[0]) / (2 * h**3) / limits.jerk).max()
    return out


@pytest.fixture(scope="module")
def panda(robots):
    return robots["panda"]


@pytest.fixture(scope="module")
def old(panda):
    """A rest-to-rest Panda motion along a seeded random path."""
    rng = np.random.default_rng(2701)
    return retime(JointPath.from_waypoints(panda.random_waypoints(4, rng, margin=0.2)), panda.limits)


def new_goals(panda, seed: int, n: int = 2) -> np.ndarray:
    lo, hi = np.maximum(panda.lower, -np.pi), np.minimum(panda.upper, np.pi)
    pad = 0.25 * (hi - lo)
    return np.random.default_rng(seed).uniform(lo + pad, hi - pad, size=(n, panda.dof))


@pytest.fixture(scope="module")
def switched(panda, old):
    ts = 0.43 * old.duration
    W = new_goals(panda, 11)
    return ts, W, jointtime.replan(old, ts, W, panda.limits)


# ------------------------------------------------------------------ replan


def test_replan_is_continuous_at_the_switch(panda, switched):
    ts, _, traj = switched
    jumps = jumps_at(traj, ts, panda.limits.acceleration)
    for name, bar in JUMP.items():
        assert jumps[name] <= bar, (name, jumps)


def test_the_oracle_sees_a_jump_that_is_there(panda, old):
    # the rest-to-rest retime of a new path from the same point: velocity drops to 0
    ts = 0.43 * old.duration
    W = new_goals(panda, 11)
    fresh = retime(JointPath.from_waypoints(np.vstack([old(ts), W])), panda.limits)
    glued = SwitchedTrajectory(old, ts, fresh, fresh.info)
    jumps = jumps_at(glued, ts, panda.limits.acceleration)
    assert jumps["position"] <= JUMP["position"]
    assert jumps["velocity"] > 1e3 * JUMP["velocity"]


def test_replan_keeps_every_limit_over_the_whole_motion(panda, switched):
    _, _, traj = switched
    for name, r in fd_ratios(traj, panda.limits).items():
        assert r <= 1 + TOL["limit"], (name, r)


def test_the_new_motion_goes_through_the_new_waypoints_to_the_goal(switched):
    ts, W, traj = switched
    t = np.linspace(ts, traj.duration, 40001)
    q = traj(t)
    step = np.abs(np.diff(q, axis=0)).max()  # the sampling's own resolution
    # the interior waypoints are corner-blended: each blend takes less than half of the
    # polyline's segments next to its waypoint, so the path passes closer than that
    poly = traj.info.details["state_path"].polyline
    for w in W[:-1]:
        i = int(np.argmin(np.linalg.norm(poly - w, axis=1)))
        half = 0.5 * min(np.linalg.norm(poly[i] - poly[i - 1]), np.linalg.norm(poly[i + 1] - poly[i]))
        assert np.linalg.norm(q - w, axis=1).min() <= half + step
    assert np.abs(traj(traj.duration)[0] - W[-1]).max() <= 1e-9
    # and it stays clear of the old goal it no longer goes to
    assert np.linalg.norm(q - traj.before(traj.before.duration)[0], axis=1).min() > 10 * step


def test_the_combined_trajectory_is_old_then_new(switched, old):
    ts, _, traj = switched
    assert isinstance(traj, SwitchedTrajectory)
    assert traj.info.details["switch_time"] == ts
    assert traj.switch_times == (ts,)
    assert traj.duration == pytest.approx(ts + traj.after.duration, rel=1e-15)
    t_old = np.linspace(0, ts, 50, endpoint=False)
    t_new = np.linspace(ts, traj.duration, 50)
    for order in range(4):
        np.testing.assert_array_equal(traj(t_old, order), old(t_old, order))
        np.testing.assert_array_equal(traj(t_new, order), traj.after(t_new - ts, order))
    # the reported derivatives are those of the positions
    tm = np.linspace(0.01, traj.duration - 0.01, 101)
    tm = tm[np.abs(tm - ts) > 1e-3]
    dt = 1e-6
    for order in (1, 2):
        fd = (traj(tm + dt, order - 1) - traj(tm - dt, order - 1)) / (2 * dt)
        np.testing.assert_allclose(traj(tm, order), fd, atol=1e-5 * np.abs(fd).max())


def test_sample_and_toppra_style_calls(switched):
    _, _, traj = switched
    t, q, qd, qdd = traj.sample(0.01)
    assert t[0] == 0 and t[-1] == traj.duration and np.all(np.diff(t) > 0)
    np.testing.assert_array_equal(q, traj(t))
    np.testing.assert_array_equal(qdd, traj(t, 2))
    assert traj.eval(0.5).shape == (traj.dof,)
    np.testing.assert_array_equal(traj.evald(np.array([0.5])), traj(np.array([0.5]), 1))
    ratios = traj.limit_ratio()
    assert set(ratios) >= {"velocity", "acceleration"}
    with pytest.raises(InvalidInputError, match="duration"):
        traj(traj.duration * 1.01)
    with pytest.raises(InvalidInputError, match="order"):
        traj(0.1, 4)
    with pytest.raises(InvalidInputError, match="dt"):
        traj.sample(0.0)


def test_replanning_twice(panda, switched):
    ts, _, first = switched
    t2 = ts + 0.3 * first.after.duration
    second = jointtime.replan(first, t2, new_goals(panda, 12, 1))
    assert second.switch_times == (ts, t2)
    lim = panda.limits
    for t in (ts, t2):
        jumps = jumps_at(second, t, lim.acceleration)
        for name, bar in JUMP.items():
            assert jumps[name] <= bar, (t, name, jumps)
    for name, r in fd_ratios(second, lim).items():
        assert r <= 1 + TOL["limit"], (name, r)


def test_a_goal_behind_brakes_along_the_path_then_turns_back(panda, old):
    ts = 0.5 * old.duration
    q_s, qd_s = old(ts)[0], old(ts, 1)[0]
    e = qd_s / np.linalg.norm(qd_s)
    lo, hi = np.maximum(panda.lower, -np.pi), np.minimum(panda.upper, np.pi)
    goal = np.clip(q_s - 0.6 * e, lo + 0.1, hi - 0.1)
    assert (goal - q_s) @ qd_s < 0  # behind the direction of motion
    traj = jointtime.replan(old, ts, goal[None])
    jumps = jumps_at(traj, ts, panda.limits.acceleration)
    for name, bar in JUMP.items():
        assert jumps[name] <= bar, (name, jumps)
    for name, r in fd_ratios(traj, panda.limits).items():
        assert r <= 1 + TOL["limit"], (name, r)
    # it goes on forwards, stops (every joint at once), then heads back to the goal
    t = np.linspace(ts, traj.duration, 20001)
    ahead = (traj(t) - q_s) @ e
    i = int(np.argmax(ahead))
    assert ahead[i] > 0 and 0 < i < t.size - 1
    dt = 1e-5
    v_stop = (traj(t[i] + dt) - traj(t[i] - dt))[0] / (2 * dt)
    assert np.linalg.norm(v_stop) <= 0.01 * np.linalg.norm(qd_s)
    assert np.abs(traj(traj.duration)[0] - goal).max() <= 1e-9


def test_replan_with_jerk_limits_keeps_the_jerk(robots):
    panda = robots["panda"]
    lim = panda.controller_limits
    rng = np.random.default_rng(2702)
    old = retime(JointPath.from_waypoints(panda.random_waypoints(3, rng, margin=0.2)), lim)
    # a switch where no joint rides its acceleration limit (states on the limit: the test
    # below and tests/test_replan_jerk.py)
    times = np.linspace(0.3, 0.7, 41) * old.duration
    off_limit = np.abs(old(times, 2) / lim.acceleration).max(axis=1) < 0.95
    ts = float(times[np.flatnonzero(off_limit)[0]])
    traj = jointtime.replan(old, ts, new_goals(panda, 13, 1), lim)
    jumps = jumps_at(traj, ts, lim.acceleration)
    for name, bar in JUMP.items():
        assert jumps[name] <= bar, (name, jumps)
    for name, r in fd_ratios(traj, lim).items():
        assert r <= 1 + TOL["limit"], (name, r)


def test_replan_from_a_joint_riding_its_acceleration_limit(robots):
    """The motion of the test above at 0.5 T: a joint at 0.99997 of its acceleration limit,
    libfranka's jerk limits.  The SCP finds no feasible iterate with the moving start's
    band and retries without it; the retry keeps the band's shape in its first guess
    (``scp.shape.guess_in_band``), without which its first QP has no point either."""
    panda = robots["panda"]
    lim = panda.controller_limits
    rng = np.random.default_rng(2702)
    old = retime(JointPath.from_waypoints(panda.random_waypoints(3, rng, margin=0.2)), lim)
    ts = 0.5 * old.duration
    assert np.abs(old(ts, 2)[0] / lim.acceleration).max() > 0.9999
    traj = jointtime.replan(old, ts, new_goals(panda, 13, 1), lim)
    got = switch_fd.jumps(traj, ts, lim.acceleration, span=(0.0, traj.duration))
    assert switch_fd.verdict(got) != "over", got
    for name, bar in JUMP.items():
        assert got[name][0] <= bar, (name, got)
    for name, r in fd_ratios(traj, lim).items():
        assert r <= 1 + TOL["limit"], (name, r)


def test_retime_from_a_state_nearly_at_rest_with_a_large_acceleration(panda):
    """State 36 of comparisons/replan.py: speed 1e-4 of the limits, acceleration up to 0.56 of
    them; its state path leaves along a tangent of length 0.002 (the "slow" jet).  The
    SCP's first iterate breaks the limits (1.04 s); it converges to 2.72 s, which the
    post-solve rule measures against TOPP-RA's motion on the same path instead."""
    q = np.array([1.3353558909341914, 0.2526162235040341, 1.4657539367875632, -0.6978028524355555,
                  -1.1362250021677347, 2.197699499439905, -0.7301081670138925])
    qd = np.array([-6.7076585339494667e-05, 7.1543315569289154e-05, -1.1911389995645545e-04,
                   1.3045594234443130e-04, 1.1021599906996843e-04, 8.6594611442521538e-05,
                   -4.7735284164433076e-05])
    qdd = np.array([-5.553620392221303, 5.162918606936579, -2.254055766523794, -1.5085372945176159,
                    -3.6745949861059124, -11.264118204343333, -8.616964630531971])
    W = np.array([[-0.27176906647832366, 0.449791807184003, 0.4550181753272369, -0.9445508116678987,
                   -1.3886250679795094, 0.7227535367247878, -0.7333881902235462],
                  [1.359876419816615, -0.5473005442013115, 0.16561584132655782, -1.8591097693625032,
                   1.4199360672003494, 1.5137280268975957, 1.310571728614306],
                  [-0.5773156445537655, 0.2952722945064057, -1.5081859973567024, -1.6279923033782113,
                   1.20652067430656, 1.004051619882913, 0.4622947616999109]])
    traj = jointtime.retime_from(q, qd, qdd, W, panda.limits)
    assert traj.info.details["state_path"].start.kind == "slow"
    ref = retime(traj.path, panda.limits.without_jerk(), "toppra", grid_points=2000,
                 start_velocity=traj.info.details["state_path"].start.speed).duration
    assert traj.duration <= 1.05 * ref
    for name, r in fd_ratios(traj, panda.limits).items():
        assert r <= 1 + TOL["limit"], (name, r)
    tol = np.array([np.full(7, JUMP["position"]), np.full(7, JUMP["velocity"]),
                    JUMP["acceleration"] * panda.limits.acceleration])
    got, err, _ = switch_fd.one_sided_limits(traj, 0.0, +1, tol, span=(0.0, traj.duration))
    assert np.all(np.abs(got[:2] - [q, qd]) <= tol[:2])


def test_retime_from_rest_with_an_acceleration_is_near_toppra(panda):
    """State 10 of comparisons/replan.py: at rest, accelerating at up to 0.67 of the limits.
    Its state path leaves with ``q' = 0`` (the "slow" jet), where ``q'' udot^2`` caps the path
    speed; the grid's first cell ends before the caps double (``scp.grid.cap_length``), not
    a uniform cell later, through which the motion would crawl at the cusp's speed."""
    q = np.array([-0.9685073953383122, -0.04142875893429943, -0.9752696215662426, -2.242886566808018,
                  -1.6537789434794092, 1.3844889363367847, 1.3117180092514016])
    qdd = np.array([9.02685139852502, 3.936960894796757, -4.159471653564271, -8.318624826618462,
                    3.5882605039300683, 7.478148987533104, -3.921443307735406])
    W = np.array([[0.8906598362057541, -0.0930471137207971, 0.14799064950892848, -1.6643829667498828,
                   -1.0408708876908996, 2.2896543922265113, 1.125428444487041],
                  [-1.51813036296868, -0.9696879551894471, 0.40227741875297895, -1.3880543885718655,
                   0.962773005095882, 2.337715587495651, 1.0787356265939414],
                  [1.471192248251752, 0.4056351534533136, 0.6625464532276026, -1.2305726219133521,
                   1.2025982477811084, 1.2638395393959696, -1.012646418470139]])
    traj = jointtime.retime_from(q, np.zeros(7), qdd, W, panda.limits)
    sp = traj.info.details["state_path"]
    assert sp.start.kind == "slow"
    ref = retime(traj.path, panda.limits.without_jerk(), "toppra", grid_points=2000,
                 start_velocity=sp.start.speed).duration
    assert traj.duration <= 1.05 * ref
    for name, r in fd_ratios(traj, panda.limits).items():
        assert r <= 1 + TOL["limit"], (name, r)


def test_replan_at_rest_is_a_rest_to_rest_retime(panda, old):
    W = new_goals(panda, 14)
    traj = jointtime.replan(old, old.duration, W)
    rest = retime(JointPath.from_waypoints(np.vstack([old(old.duration), W])), panda.limits)
    assert traj.after.duration == pytest.approx(rest.duration, rel=1e-9)


def test_replan_input_errors(panda, old):
    W = new_goals(panda, 15)
    with pytest.raises(InvalidInputError, match="t must lie"):
        jointtime.replan(old, 1.5 * old.duration, W)
    with pytest.raises(InvalidInputError, match="t must be a number"):
        jointtime.replan(old, "soon", W)
    with pytest.raises(InvalidInputError, match=r"waypoints must have shape \(n, 7\)"):
        jointtime.replan(old, 0.5, W[:, :3])
    with pytest.raises(InvalidInputError, match="finite"):
        jointtime.replan(old, 0.5, np.full((1, 7), np.nan))
    with pytest.raises(InvalidInputError, match="trajectory"):
        jointtime.replan(object(), 0.5, W, panda.limits)
    with pytest.raises(InvalidInputError, match="limits"):
        jointtime.replan(old, 0.5, W, limits=panda.limits.velocity)
    with pytest.raises(InvalidInputError, match="no motion"):
        jointtime.replan(old, old.duration, old(old.duration))


def test_replan_under_tighter_limits_names_the_broken_one(panda, old):
    ts = 0.5 * old.duration
    qd = np.abs(old(ts, 1)[0])
    j = int(np.argmax(qd / panda.limits.velocity))
    vel = panda.limits.velocity.copy()
    vel[j] = 0.5 * qd[j]
    tight = jointtime.Limits(vel, panda.limits.acceleration)
    with pytest.raises(InfeasibleError, match=f"joint {j} velocity"):
        jointtime.replan(old, ts, new_goals(panda, 16, 1), tight)


# ------------------------------------------------------------------ retime_from


def random_state(panda, seed: int, speed: float = 0.5, accel: float = 0.6):
    rng = np.random.default_rng(seed)
    lim = panda.limits
    lo, hi = np.maximum(panda.lower, -np.pi), np.minimum(panda.upper, np.pi)
    q = rng.uniform(lo + 0.3 * (hi - lo), hi - 0.3 * (hi - lo))
    return (q, rng.uniform(-speed, speed, panda.dof) * lim.velocity,
            rng.uniform(-accel, accel, panda.dof) * lim.acceleration)


@pytest.mark.parametrize("kind", ["moving", "at rest with an acceleration"])
def test_retime_from_a_measured_state_continues_it(panda, kind):
    q, qd, qdd = random_state(panda, 2703)
    if kind != "moving":
        qd = 0 * qd
    W = new_goals(panda, 17)
    traj = jointtime.retime_from(q, qd, qdd, W, panda.limits)
    got = one_sided_state(traj, 0.0, +1)
    assert np.abs(got[0] - q).max() <= JUMP["position"]
    assert np.abs(got[1] - qd).max() <= JUMP["velocity"]
    assert (np.abs(got[2] - qdd) / panda.limits.acceleration).max() <= JUMP["acceleration"]
    for name, r in fd_ratios(traj, panda.limits).items():
        assert r <= 1 + TOL["limit"], (name, r)
    assert np.abs(traj(traj.duration)[0] - W[-1]).max() <= 1e-9


def test_retime_from_rest_is_the_rest_to_rest_retime(panda):
    q, _, _ = random_state(panda, 2704)
    W = new_goals(panda, 18)
    zero = np.zeros(panda.dof)
    traj = jointtime.retime_from(q, zero, zero, W, panda.limits)
    rest = retime(JointPath.from_waypoints(np.vstack([q, W])), panda.limits)
    assert traj.duration == pytest.approx(rest.duration, rel=1e-9)
    t = np.linspace(0, rest.duration, 101)
    np.testing.assert_allclose(traj(t), rest(t), atol=1e-9)


def test_retime_from_a_state_beyond_a_limit_names_it(panda):
    q, qd, qdd = random_state(panda, 2705)
    lim = panda.limits
    W = new_goals(panda, 19, 1)
    fast = qd.copy()
    fast[3] = 1.2 * lim.velocity[3]
    with pytest.raises(InfeasibleError, match=r"joint 3 velocity .* exceeds its limit"):
        jointtime.retime_from(q, fast, qdd, W, lim)
    hard = qdd.copy()
    hard[5] = -1.1 * lim.acceleration[5]
    with pytest.raises(InfeasibleError, match=r"joint 5 acceleration .* exceeds its limit"):
        jointtime.retime_from(q, qd, hard, W, lim)
    ranged = jointtime.Limits(lim.velocity, lim.acceleration, position=(panda.lower, panda.upper))
    out = q.copy()
    out[1] = panda.upper[1] + 0.1
    with pytest.raises(InfeasibleError, match=r"joint 1 position .* outside its range"):
        jointtime.retime_from(out, qd, qdd, W, ranged)


def test_retime_from_a_state_that_cannot_stop_before_a_joint_range(panda):
    lim = panda.limits
    ranged = jointtime.Limits(lim.velocity, lim.acceleration, position=(panda.lower, panda.upper))
    q = 0.5 * (panda.lower + panda.upper)
    q[0] = panda.upper[0] - 0.01
    qd = np.zeros(panda.dof)
    qd[0] = 0.8 * lim.velocity[0]  # outwards, 0.01 rad from the range's end
    goal = q.copy()
    goal[0] -= 0.5  # behind: the arm must brake along +joint 0 first
    with pytest.raises(InfeasibleError, match="joint 0 .* cannot stop before its upper position limit"):
        jointtime.retime_from(q, qd, np.zeros(panda.dof), goal[None], ranged)


def test_retime_from_bad_shapes(panda):
    q, qd, qdd = random_state(panda, 2706)
    W = new_goals(panda, 20, 1)
    lim = panda.limits
    with pytest.raises(InvalidInputError, match=r"qd must have shape \(7,\)"):
        jointtime.retime_from(q, qd[:6], qdd, W, lim)
    with pytest.raises(InvalidInputError, match=r"q must have shape \(7,\)"):
        jointtime.retime_from(np.r_[q, 0.0], qd, qdd, W, lim)
    with pytest.raises(InvalidInputError, match="qdd: joint 2"):
        jointtime.retime_from(q, qd, np.where(np.arange(7) == 2, np.inf, qdd), W, lim)
    with pytest.raises(InvalidInputError, match="waypoints must have shape"):
        jointtime.retime_from(q, qd, qdd, np.zeros((2, 3)), lim)
    with pytest.raises(InvalidInputError, match="limits must be a jointtime.Limits"):
        jointtime.retime_from(q, qd, qdd, W, (lim.velocity, lim.acceleration))
    with pytest.raises(InvalidInputError, match="end must be a pair"):
        jointtime.retime_from(q, qd, qdd, W, lim, end=qd)


# ------------------------------------------------------------------ state paths


def path_jet(path, u: float, side: int, h: float = 1e-4) -> np.ndarray:
    """``(q, q', q'')`` of ``path`` at ``u`` by a one-sided quartic fit of positions."""
    return one_sided_state(lambda x: path(np.atleast_1d(x)), u, side, h)


def test_a_state_path_meets_the_joint_state_at_both_ends(panda):
    q, qd, qdd = random_state(panda, 2707)
    _, qdf, qddf = random_state(panda, 2708, speed=0.2, accel=0.3)
    W = new_goals(panda, 21, 3)
    sp = state_path(q, qd, qdd, W, end=(qdf, qddf))
    u0, uf = sp.path.interval
    for (u, side, jet, want_v, want_a) in ((u0, +1, sp.start, qd, qdd), (uf, -1, sp.end, qdf, qddf)):
        x, d1, d2 = path_jet(sp.path, u, side)
        # (R1) qdot = q' udot, (R2) qddot = q' uddot + q'' udot^2, by the path's positions
        scale = np.abs(want_a).max()
        np.testing.assert_allclose(d1 * jet.speed, want_v, atol=1e-6 * np.abs(want_v).max())
        np.testing.assert_allclose(d1 * jet.accel + d2 * jet.speed**2, want_a, atol=1e-4 * scale)
    np.testing.assert_allclose(sp.path(np.array([u0]))[0], q, atol=1e-12)
    np.testing.assert_allclose(sp.path(np.array([uf]))[0], W[-1], atol=1e-12)
    for w in W[:-1]:  # past every interior waypoint, closer than half its polyline segments
        s = np.linspace(u0, uf, 40001)
        i = int(np.argmin(np.linalg.norm(sp.polyline - w, axis=1)))
        half = 0.5 * min(np.linalg.norm(sp.polyline[i] - sp.polyline[i - 1]),
                         np.linalg.norm(sp.polyline[i + 1] - sp.polyline[i]))
        assert np.linalg.norm(sp.path(s) - w, axis=1).min() <= half + 2 * (uf - u0) / 40000


def test_retime_from_to_a_moving_end(panda):
    q, qd, qdd = random_state(panda, 2709)
    _, qdf, qddf = random_state(panda, 2710, speed=0.1, accel=0.05)
    W = new_goals(panda, 22, 2)
    traj = jointtime.retime_from(q, qd, qdd, W, panda.limits, end=(qdf, qddf))
    T = traj.duration
    start, end = one_sided_state(traj, 0.0, +1), one_sided_state(traj, T, -1)
    lim = panda.limits
    for got, want in ((start, (q, qd, qdd)), (end, (W[-1], qdf, qddf))):
        assert np.abs(got[0] - want[0]).max() <= JUMP["position"]
        assert np.abs(got[1] - want[1]).max() <= JUMP["velocity"]
        assert (np.abs(got[2] - want[2]) / lim.acceleration).max() <= JUMP["acceleration"]


def test_replan_leaves_the_acceleration_no_steeper_than_a_rest_start(panda, old):
    """After a switch late in the motion (99 %), each joint's acceleration changes within the
    first 1e-4 s by less than 2 % of its limit: about twice what the rest-to-rest motion
    itself does over any 1e-4 s (0.95 % here).  Second differences of positions (step
    1e-5 s) right of the switch against the old motion's at the switch."""
    lim = panda.limits

    def acc(f, t, h=1e-5):
        return (f(t + h) - 2 * f(t) + f(t - h)) / h**2

    own_t = np.linspace(2e-5, old.duration - 1.2e-4, 20001)
    own = (np.abs(acc(old, own_t + 1e-4) - acc(old, own_t)) / lim.acceleration).max()
    assert own < 0.015
    ts = 0.99 * old.duration
    traj = jointtime.replan(old, ts, new_goals(panda, 12), lim)
    t = ts + np.linspace(2e-5, 1e-4, 200)
    step = (np.abs(acc(traj, t) - acc(old, np.array([ts]))) / lim.acceleration).max()
    assert step < 0.02, step


def test_replan_at_the_turning_point_of_a_reversal():
    """At the middle of a back-and-forth path ``q'`` vanishes; the new motion starts from
    the measured state there, continuous, in a time of the order of TOPP-RA's from rest on
    its path (an arc-length jet divided by ``|p'|^5`` gives an absurd one)."""
    lim = jointtime.Limits(np.ones(2), 2 * np.ones(2))
    old = retime(JointPath.from_waypoints(np.array([[0.0, 0.0], [1.0, 1.0], [0.0, 0.0]])), lim)
    mid, lo, hi = old.path.knots_u[1], 0.0, old.duration
    for _ in range(80):  # the time at which s(t) reaches the turning point
        m = 0.5 * (lo + hi)
        lo, hi = (m, hi) if old.path_state(np.array([m]))[0][0] < mid else (lo, m)
    ts = 0.5 * (lo + hi)
    traj = jointtime.replan(old, ts, [[0.5, -0.5]], lim)
    jumps = jumps_at(traj, ts, lim.acceleration)
    for name, bar in JUMP.items():
        assert jumps[name] <= bar, (name, jumps)
    ref = retime(traj.after.path, lim, "toppra", grid_points=2000).duration
    assert traj.after.duration <= 2.0 * ref, (traj.after.duration, ref)


def test_measured_state_checks():
    lim = jointtime.Limits(np.ones(2), 2 * np.ones(2), position=(-np.ones(2), np.ones(2)))
    with pytest.raises(InfeasibleError, match="joint 0 is at rest at its position limit 1 and accelerating out"):
        jointtime.retime_from([1, 0], [0, 0], [0.5, 0.1], [[0, 0.5]], lim)
    with pytest.raises(InfeasibleError, match="end state: joint 0 velocity 5 exceeds its limit 1"):
        jointtime.retime_from([0, 0], [0, 0], [0, 0], [[0.5, 0]], lim, end=([5, 0], [0, 0]))
    # a goal within the merge tolerance of the point before it is kept, that point dropped
    sp = state_path(np.zeros(2), np.zeros(2), np.zeros(2), [[1, 0], [1, 0.0009]])
    assert np.array_equal(sp.path(np.array([sp.path.length]))[0], [1.0, 0.0009])


#: Old paths and new goals of cases 27 (UR5, no jerk limits) and 16 (Panda, libfranka's jerk
#: limits) of comparisons/replan.py, switched at 1 % of the old motion.
SLOW_SWITCHES = {
    "ur5": (np.array([[1.0890946713266603, 1.764051542775067, -0.7242865668496643, -1.3993692333076495,
                       -0.24361830875893675, -2.105056540261557],
                      [-0.7628020979214354, 1.6965693004433846, 0.9412994913967849, -0.4467959457050603,
                       0.6026787872982724, -0.7318120533337751],
                      [0.6187426112454211, -1.3102271213049326, -0.8946793455914186, 0.6245419136362735,
                       0.2460190176601471, 1.166786518705326],
                      [-1.8885775747476994, 1.4992932171804054, 0.9786241652052032, -0.7024690676433292,
                       -1.3614163011745841, -0.8889441630834924]]),
            np.array([[-0.24352708846356474, 0.6169474128974994, -1.628135781174823, -1.4588993992613122,
                       -2.058511368871123, 1.672552714340605]])),
    "panda": (np.array([[1.833507848469477, 0.3659527600055499, 1.8998800125263435, -2.561772071098748,
                         1.5528026709165976, 1.076416787569212, 0.46059121313420137],
                        [1.0775643974448368, 0.21095481051720966, -0.4225310628807162, -2.575150478793324,
                         0.6147694705942235, 2.367887107126306, -1.4894587335996752],
                        [-0.8991574647617231, -0.12630822525941232, 1.2030879469617588, -0.6652078636707885,
                         -0.09721243523889012, 0.804322360140143, -1.4461890143757736]]),
              np.array([[-0.2513692350439294, 0.27509150518144154, -0.9812835878303001, -1.9073498304778351,
                         -1.7856612475914078, 2.3524461744573992, 0.6210163087331129]])),
}


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_a_slow_switch_leaves_without_an_acceleration_step(robots, name):
    """A switch at 1 % of a rest-to-rest motion (the old motion still slow, accelerating):
    the new motion's acceleration leaves the switch in one smooth piece over its first
    cell (``scp.grid.FIRST_CELL_TIME``), so the one-sided limits of positions on both
    sides agree within 1e-4 of the acceleration limit, their error included (the
    verdict "within"), where cells of microseconds stepped the jerk from cell to cell.
    Positions and velocities are read from sampled positions; the acceleration from sampled
    velocities (``switch_fd.velocity_jumps``, checked against the positions), since the
    positions' own reading of it has an error of about the bar itself here."""
    rb = robots[name]
    waypoints, goal = SLOW_SWITCHES[name]
    old = retime(JointPath.from_waypoints(waypoints), rb.limits)
    ts = 0.01 * old.duration
    traj = jointtime.replan(old, ts, goal, rb.limits)
    got = switch_fd.jumps(traj, ts, rb.limits.acceleration, span=(0.0, traj.duration))
    for key in ("position", "velocity"):
        jump, err, _ = got[key]
        assert jump + err <= switch_fd.BAR[key], (key, got)
    assert switch_fd.verdict(got) != "over", got  # (the positions' own reading: no jump beyond its error)
    vel = switch_fd.velocity_jumps(traj, ts, rb.limits.acceleration, span=(0.0, traj.duration))
    assert vel["consistent"], vel
    jump, err, _ = vel["acceleration"]
    assert jump + err <= switch_fd.BAR["acceleration"], vel
    for key, r in fd_ratios(traj, rb.limits).items():
        assert r <= 1 + TOL["limit"], (key, r)


def test_retime_from_nearly_at_rest_leaves_without_an_acceleration_step(panda):
    """State 4 of comparisons/replan.py: the Panda at 1e-4 of its speed limits, accelerating
    at up to 0.7 of its limits, libfranka's jerk limits; the "slow" jet (``q' = qd / sigma``).
    The path jerk its tiny ``q'`` needs makes ``4 q'' udot u'''`` of joint snap at the start
    (3e6 rad/s^4) unless the first cell's snap is bounded (``scp.shape.snap_rows``); then
    the one-sided limits of positions at t = 0 match the measured state within 1e-4 of the
    acceleration limit, their error included."""
    q = np.array([-0.9259400794593968, 0.19105120414509003, 1.7083364095824767, -1.2529246293376723,
                  1.1720574464401168, 0.7461741632833738, -1.1172757093093804])
    qd = np.array([-1.3614824149557093e-05, 8.2671214804857558e-05, -1.0913315710283138e-04,
                   3.1233139926133598e-05, -1.1342138730658327e-04, 7.4107191196790998e-05,
                   5.3001511963621321e-05])
    qdd = np.array([-4.4318281138262625, -2.954633814578006, 3.8277729136767613, 8.66944498009065,
                    -8.131299898158812, -8.784123785176, 12.522084163032655])
    W = np.array([[-0.0859210689173624, 0.04267767405193679, 1.2945372507128756, -2.2320197743444794,
                   -1.381054534715276, 1.7285553871116681, 0.7606740874639193]])
    traj = jointtime.retime_from(q, qd, qdd, W, panda.limits)
    assert traj.info.details["state_path"].start.kind == "slow"
    tol = np.array([np.full(7, JUMP["position"]), np.full(7, JUMP["velocity"]),
                    JUMP["acceleration"] * panda.limits.acceleration])
    got, err, _ = switch_fd.one_sided_limits(traj, 0.0, +1, tol, span=(0.0, traj.duration))
    assert np.all(np.abs(got - [q, qd, qdd]) + err <= tol), (np.abs(got - [q, qd, qdd]) + err) / tol
    for name, r in fd_ratios(traj, panda.limits).items():
        assert r <= 1 + TOL["limit"], (name, r)
