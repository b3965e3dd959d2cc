"""Corner-blend paths for planner output: ``JointPath.from_waypoints(W, max_deviation=...,
position_limits=..., is_valid=...)``.

Every guarantee is checked against an oracle that does not use the construction:
the exact point-to-segment distance to the polyline on a dense sampling
(:func:`jointtime.metrics.polyline_distance`), the position box, finite
differences for smoothness, and the dense limit check of the retimed motion.
"""

import numpy as np
import pytest
from conftest import TOL
from scipy.optimize import minimize_scalar

import jointtime
from jointtime import InfeasibleError, InvalidInputError, JointPath, retime
from jointtime.metrics import polyline_distance

PANDA = jointtime.load_robot("panda")
BOX = (PANDA.lower, PANDA.upper)
DENSE = 20001


def rrt_like(seed: int) -> np.ndarray:
    """The issue's family: 4-12 waypoints, steps of 0.3-1.0 rad, inside the Panda's ranges."""
    rng = np.random.default_rng([10, seed])
    return PANDA.random_polyline(int(rng.integers(4, 13)), rng)


def dense(path, order=0, n=DENSE):
    return path(np.linspace(*path.interval, n), order)


def closest_approach(path, w, q, u):
    """Smallest distance of the path to point ``w``: the best dense sample, then refined."""
    k = int(np.argmin(np.linalg.norm(q - w, axis=1)))
    lo, hi = u[max(k - 1, 0)], u[min(k + 1, len(u) - 1)]
    res = minimize_scalar(lambda x: np.linalg.norm(path(x)[0] - w), bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-12})
    return min(float(res.fun), float(np.linalg.norm(q[k] - w)))


@pytest.mark.parametrize("block", range(4))
def test_100_rrt_like_paths_stay_within_the_deviation_and_the_ranges(block):
    delta = 0.05
    for seed in range(25 * block, 25 * block + 25):
        W = rrt_like(seed)
        path = JointPath.from_waypoints(W, max_deviation=delta, position_limits=BOX)
        u = np.linspace(*path.interval, DENSE)
        q = path(u)
        dist = polyline_distance(q, W)
        assert dist.max() <= delta, seed
        assert dist.max() <= path.deviation_bound + 1e-12  # the reported bound is a true bound
        assert (q >= PANDA.lower).all() and (q <= PANDA.upper).all(), seed
        # ends exactly on the first and last waypoint, within delta of every other one
        np.testing.assert_array_equal(path(path.interval[0])[0], W[0])
        np.testing.assert_array_equal(path(path.interval[1])[0], W[-1])
        for w in W[1:-1]:
            assert closest_approach(path, w, q, u) <= delta, seed
        # arc-length-like parameter: |q'| <= 1, and u spans the polyline length
        assert np.linalg.norm(dense(path, 1), axis=1).max() <= 1 + 1e-12
        assert path.length == pytest.approx(np.linalg.norm(np.diff(W, axis=0), axis=1).sum())


@pytest.mark.parametrize("delta", [1e-4, 0.01, 0.3, 2.0])
def test_deviation_holds_for_small_and_large_bounds_and_wide_paths(delta):
    rng = np.random.default_rng(int(delta * 1e4))
    for _ in range(10):
        W = PANDA.random_waypoints(int(rng.integers(3, 9)), rng, margin=0.02, spline_inside=False)  # wide
        path = JointPath.from_waypoints(W, max_deviation=delta, position_limits=BOX)
        q = dense(path)
        assert polyline_distance(q, W).max() <= delta
        assert (q >= PANDA.lower).all() and (q <= PANDA.upper).all()


def test_position_limits_alone_keep_wide_paths_inside_where_the_default_spline_leaves():
    rng = np.random.default_rng(7)
    left = 0
    for _ in range(20):
        W = PANDA.random_waypoints(int(rng.integers(3, 9)), rng, margin=0.02, spline_inside=False)
        q0 = dense(JointPath.from_waypoints(W), n=4001)
        left += not ((q0 >= PANDA.lower).all() and (q0 <= PANDA.upper).all())
        q = dense(JointPath.from_waypoints(W, position_limits=BOX))
        assert (q >= PANDA.lower).all() and (q <= PANDA.upper).all()
    assert left > 0  # the family is one where the default spline does leave the ranges


def test_waypoint_outside_the_position_limits_names_it():
    W = rrt_like(0)
    W[2, 3] = PANDA.upper[3] + 0.01
    with pytest.raises(InvalidInputError, match=r"waypoint 2, joint 3 .* outside its position range"):
        JointPath.from_waypoints(W, max_deviation=0.05, position_limits=BOX)


@pytest.mark.parametrize("degree", [3, 4, 5])
def test_smooth_to_degree_minus_one_with_bounded_third_derivative(degree):
    W = rrt_like(3)
    path = JointPath.from_waypoints(W, max_deviation=0.05, degree=degree)
    u = np.linspace(0.01, path.length - 0.01, 3001)
    h = 1e-6
    for order in (1, 2, 3):
        fd = (path(u + h, order - 1) - path(u - h, order - 1)) / (2 * h)
        # a central difference across a knot averages a jump of the next order: compare
        # away from knots only
        away = np.abs(u[:, None] - path.knots_u[None, :]).min(axis=1) > 10 * h
        scale = np.abs(path(u, order)).max() + 1
        np.testing.assert_allclose(path(u, order)[away], fd[away], atol=1e-4 * scale)
    # continuity across every knot: C2, and for degree 4 and 5 also the third
    # derivative; a jump is O(1), a continuous value moves by eps * max|next derivative|
    eps = 1e-10
    for order in range(min(degree, 4)):
        ud = np.linspace(*path.interval, DENSE)
        nxt = path(ud, order + 1) if order < 3 else np.diff(path(ud, 3), axis=0) / (ud[1] - ud[0])
        tol = 4 * eps * np.abs(nxt).max() + 1e-9  # 2x margin: the sampled max is a lower estimate
        for uk in path.knots_u[1:-1]:
            left, right = path(uk - eps, order), path(uk + eps, order)
            assert np.abs(left - right).max() <= tol, (order, uk)
    assert np.isfinite(dense(path, 3)).all()


def test_straight_and_two_point_paths_are_the_polyline_itself():
    W = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [2.5, 2.5]])  # collinear
    path = JointPath.from_waypoints(W, max_deviation=0.1)
    u = np.linspace(*path.interval, 101)
    np.testing.assert_allclose(path(u), (u / np.sqrt(2))[:, None] * np.ones(2), atol=1e-12)
    line = JointPath.from_waypoints(W[[0, -1]], max_deviation=0.1)
    np.testing.assert_allclose(line(u), path(u), atol=1e-12)


def test_reversal_stops_at_the_turn_and_retimes():
    home = 0.5 * (PANDA.lower + PANDA.upper)
    W = home + np.array([[0.0] * 7, [0.1] * 7, [0.0] * 7])
    path = JointPath.from_waypoints(W, max_deviation=0.02)
    s = path.knots_u[np.argmin(np.abs(path.knots_u - path.length / 2))]
    np.testing.assert_allclose(path(s, 1), 0.0, atol=1e-12)  # q' = 0 at the turn
    traj = retime(path, PANDA.limits)
    assert max(traj.limit_ratio().values()) <= 1 + TOL["limit"]


def test_a_still_joint_stays_exactly_still():
    W = rrt_like(5)
    W[:, 4] = 0.3
    q = dense(JointPath.from_waypoints(W, max_deviation=0.05), 1)
    assert (q[:, 4] == 0).all()


@pytest.mark.parametrize("seed", range(4))
def test_retimed_blend_holds_the_limits_and_follows_the_path(seed):
    W = rrt_like(seed)
    path = JointPath.from_waypoints(W, max_deviation=0.05, position_limits=BOX)
    traj = retime(path, PANDA.limits)
    assert traj.dense_check().worst <= 1 + TOL["limit"]
    assert max(traj.limit_ratio().values()) <= 1 + TOL["limit"]
    t = np.linspace(0, traj.duration, 2001)
    assert polyline_distance(traj(t), W).max() <= 0.05


# ------------------------------------------------------------------ is_valid

def _disk_world():
    """2-D: a polyline bending around a disk; a wide corner blend would cut into it."""
    W = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    centre, radius = np.array([1.85, 0.15]), 0.12  # 0.15 from both segments

    def is_valid(q):
        return float(np.linalg.norm(q - centre)) > radius
    return W, centre, radius, is_valid


def test_is_valid_tightens_the_corner_until_every_sample_is_valid():
    W, centre, radius, is_valid = _disk_world()
    wide = JointPath.from_waypoints(W)  # blend as wide as the segments allow
    wide_blend = JointPath.from_waypoints(W, max_deviation=1.0)
    assert (np.linalg.norm(dense(wide_blend) - centre, axis=1) <= radius).any()  # it would collide
    path = JointPath.from_waypoints(W, max_deviation=1.0, is_valid=is_valid, check_step=0.01)
    assert path.corner_radii[0] < wide_blend.corner_radii[0]
    d = np.linalg.norm(dense(path) - centre, axis=1)  # the oracle: exact distance to the disk
    assert d.min() > radius
    assert polyline_distance(dense(path), W).max() <= 1.0
    assert wide.deviation_bound is None  # the default spline carries no bound


def test_is_valid_failing_on_the_polyline_itself_raises_where():
    W, _, _, _ = _disk_world()

    def is_valid(q):  # forbids a spot on the first straight segment (samples every 0.01:
        # the first inside is u = 0.45, 0.005 within the radius, not on its edge)
        return float(np.linalg.norm(q - np.array([0.5, 0.0]))) > 0.055
    with pytest.raises(InfeasibleError, match=r"u = 0\.45 \(between waypoints 0 and 1.*polyline itself"):
        JointPath.from_waypoints(W, max_deviation=0.1, is_valid=is_valid, check_step=0.01)


def test_is_valid_that_no_tightening_satisfies_raises_after_the_budget():
    W, _, _, _ = _disk_world()

    def is_valid(q):  # only the polyline itself is valid: every blend fails
        return bool(polyline_distance(q[None], W)[0] < 1e-12)
    with pytest.raises(InfeasibleError, match=r"blend at waypoint 1 after 3 tightenings"):
        JointPath.from_waypoints(W, max_deviation=0.1, is_valid=is_valid, max_tightenings=3)


@pytest.mark.parametrize("kwargs, match", [
    ({"max_deviation": 0.0}, "max_deviation"), ({"max_deviation": -1}, "max_deviation"),
    ({"max_deviation": np.nan}, "max_deviation"), ({"max_deviation": "x"}, "max_deviation"),
    ({"position_limits": [0, 1]}, "position_limits"),
    ({"position_limits": (np.zeros(3), np.ones(3))}, r"lower has shape \(3,\), expected \(2,\)"),
    ({"position_limits": (np.ones(2), np.zeros(2))}, "joint 0: lower position limit 1.0 is above the upper 0.0"),
    ({"position_limits": ([np.nan, 0], [1, 1])}, "joint 0: lower position limit is NaN"),
    ({"is_valid": 3}, "callable"), ({"max_deviation": 1, "check_step": 0}, "check_step"),
    ({"max_deviation": 1, "degree": 2}, "degree"), ({"max_deviation": 1, "degree": 3.0}, "degree"),
    ({"max_deviation": 1, "max_tightenings": -1}, "max_tightenings"),
])
def test_bad_options_name_what_is_wrong(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        JointPath.from_waypoints([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], **kwargs)


# ------------------------------------------------------------------ position limits in Limits

def _wide_path(seed):
    """Like the issue's 200 wide paths: 3-8 waypoints over 2-98 % of the ranges, default spline."""
    rng = np.random.default_rng([20, seed])
    W = PANDA.random_waypoints(int(rng.integers(3, 9)), rng, margin=0.02, spline_inside=False)
    return JointPath.from_waypoints(W)


def test_a_wide_path_that_leaves_the_ranges_is_refused_naming_joint_u_and_excess():
    refused = 0
    for seed in range(12):
        path = _wide_path(seed)
        u = np.linspace(*path.interval, 200001)
        q = path(u)
        excess = np.maximum(q - PANDA.upper, PANDA.lower - q)  # the oracle: dense sampling
        if excess.max() <= 0:
            assert retime(path, PANDA.limits).duration > 0
            continue
        refused += 1
        with pytest.raises(InfeasibleError, match="position range") as err:
            retime(path, PANDA.limits)
        i, j = np.unravel_index(np.argmax(excess), excess.shape)
        msg = str(err.value)
        assert f"joint {j}'s" in msg
        reported_u = float(msg.split("at u = ")[1].split(":")[0])
        reported = float(msg.split(" by ")[1].split(" rad")[0])
        assert reported_u == pytest.approx(u[i], abs=1e-3)
        assert reported == pytest.approx(excess.max(), rel=1e-2)
    assert refused >= 3  # the family does leave the ranges


def test_robot_limits_carry_the_urdf_ranges_and_scaled_keeps_them():
    lo, hi = PANDA.limits.position
    np.testing.assert_array_equal(lo, PANDA.model.lowerPositionLimit)
    np.testing.assert_array_equal(hi, PANDA.model.upperPositionLimit)
    half = PANDA.limits.scaled(0.5, 0.5)
    np.testing.assert_array_equal(half.position[0], lo)
    np.testing.assert_array_equal(half.position[1], hi)
    np.testing.assert_array_equal(half.velocity, 0.5 * PANDA.limits.velocity)


def test_a_blend_with_the_ranges_of_a_wide_path_is_accepted():
    for seed in range(3):
        W = _wide_path(seed).waypoints
        traj = retime(JointPath.from_waypoints(W, position_limits=BOX), PANDA.limits)
        q = traj(np.linspace(0, traj.duration, 20001))
        assert (q >= PANDA.lower).all() and (q <= PANDA.upper).all()


@pytest.mark.parametrize("position, match", [
    ((np.zeros(6), np.ones(7)), r"lower has shape \(6,\)"),
    ((np.ones(7), np.zeros(7)), "joint 0: lower position limit 1.0 is above the upper 0.0"),
    ((np.full(7, np.nan), np.ones(7)), "joint 0: lower position limit is NaN"),
    (np.zeros(7), "pair"),
])
def test_bad_position_limits_name_what_is_wrong(position, match):
    with pytest.raises(InvalidInputError, match=match):
        jointtime.Limits(PANDA.limits.velocity, PANDA.limits.acceleration, position=position)
