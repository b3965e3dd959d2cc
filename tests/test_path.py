import numpy as np
import pytest

from jointtime import InvalidInputError, JointPath


def test_passes_through_waypoints_in_order_with_chord_length_parameter():
    W = np.random.default_rng(0).uniform(-2, 2, (6, 4))
    path = JointPath.from_waypoints(W)
    u = np.r_[0, np.cumsum(np.linalg.norm(np.diff(W, axis=0), axis=1))]
    assert path.interval == pytest.approx((0.0, u[-1]))
    np.testing.assert_allclose(path(u), W, atol=1e-12)
    assert path.dof == 4


def test_two_waypoints_give_a_straight_line():
    W = np.array([[0.0, 1.0, -1.0], [1.0, -1.0, 2.0]])
    path = JointPath.from_waypoints(W)
    u = np.linspace(*path.interval, 50)
    direction = (W[1] - W[0]) / np.linalg.norm(W[1] - W[0])
    np.testing.assert_allclose(path(u), W[0] + u[:, None] * direction, atol=1e-12)
    np.testing.assert_allclose(path(u, 2), 0.0, atol=1e-10)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_derivatives_match_finite_differences(order):
    path = JointPath.from_waypoints(np.random.default_rng(1).uniform(-1, 1, (5, 3)))
    u = np.linspace(0.1, path.interval[1] - 0.1, 37)
    h = 1e-5
    fd = (path(u + h, order - 1) - path(u - h, order - 1)) / (2 * h)
    np.testing.assert_allclose(path(u, order), fd, rtol=1e-5, atol=1e-5)


def test_c3_across_waypoints():
    W = np.random.default_rng(2).uniform(-1, 1, (6, 2))
    path = JointPath.from_waypoints(W)
    for uk in path.knots_u[1:-1]:
        for order in (1, 2, 3):
            left, right = path(uk - 1e-9, order), path(uk + 1e-9, order)
            np.testing.assert_allclose(left, right, atol=1e-5)


def test_consecutive_duplicates_are_merged():
    W = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    path = JointPath.from_waypoints(W)
    assert len(path.waypoints) == 3
    assert path.interval[1] == pytest.approx(2.0)


@pytest.mark.parametrize(
    "bad",
    [np.zeros(3), np.zeros((1, 3)), np.zeros((0, 3)), np.zeros((3, 0)), [[0, 1], [np.nan, 2]],
     [[0, 1], [np.inf, 2]], np.ones((4, 2)), [["a", "b"], ["c", "d"]]],
)
def test_bad_waypoints_raise_invalid_input(bad):
    with pytest.raises(InvalidInputError):
        JointPath.from_waypoints(bad)


def test_evaluation_outside_interval_and_bad_order():
    path = JointPath.from_waypoints([[0.0], [1.0]])
    with pytest.raises(InvalidInputError):
        path([2.0])
    with pytest.raises(InvalidInputError):
        path([0.5], order=4)
    assert path(0.5).shape == (1, 1)
    assert path(np.empty(0)).shape == (0, 1)


@pytest.mark.parametrize("seed", range(6))
def test_position_enclosure_contains_the_path_and_its_exact_extremes(seed):
    """The coefficient hull (the position check's shortcut) encloses a dense sampling, and
    the exact extremes lie on the sampled curve's range to within its resolution."""
    rng = np.random.default_rng([5, seed])
    W = rng.uniform(-2, 2, size=(int(rng.integers(2, 9)), 6))
    path = JointPath.from_waypoints(W, max_deviation=0.05 if seed % 2 else None)
    q = path(np.linspace(*path.interval, 20001))
    lo, hi = path.position_enclosure()
    assert np.all(lo <= q.min(axis=0) + 1e-12) and np.all(hi >= q.max(axis=0) - 1e-12)
    (qmin, _), (qmax, _) = path.position_extremes()
    assert np.all(lo <= qmin + 1e-12) and np.all(qmax <= hi + 1e-12)
    assert np.allclose(qmin, q.min(axis=0), atol=1e-6) and np.allclose(qmax, q.max(axis=0), atol=1e-6)
