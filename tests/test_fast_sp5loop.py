"""The position check's shortcuts against independent computations: the pieces' Bezier
enclosure against the path sampled densely and the Bernstein form evaluated term by term,
the exact extremes against the per-joint loop written out, the check's verdict against the
path's sampled range."""

import math

import numpy as np
import pytest

import jointtime
from jointtime.errors import InfeasibleError
from jointtime.path import ENCLOSURE_PARTS, JointPath, _power_to_bernstein


def _paths(seed: int):
    """Quintics, corner blends of every degree, a joint that does not move, a line."""
    rng = np.random.default_rng([29, seed])
    W = rng.uniform(-2.0, 2.0, size=(int(rng.integers(3, 9)), 6))
    still = W.copy()
    still[:, 3] = 0.7
    yield JointPath.from_waypoints(W)
    yield JointPath.from_waypoints(still)
    yield JointPath.from_waypoints(W[:2])
    for degree in (3, 4, 5):
        yield JointPath.from_waypoints(W, max_deviation=0.1, degree=degree)


@pytest.mark.parametrize("degree", [3, 4, 5])
def test_power_to_bernstein_is_the_bernstein_form_of_each_part(degree):
    """On each of the parts, sum_i b_i C(n, i) t^i (1 - t)^(n - i) equals the power form at
    the part's points (random polynomials)."""
    M = _power_to_bernstein(degree)
    assert M.shape == (ENCLOSURE_PARTS * (degree + 1), degree + 1)
    rng = np.random.default_rng(degree)
    t = np.linspace(0.0, 1.0, 41)
    basis = np.stack([math.comb(degree, i) * t**i * (1 - t) ** (degree - i) for i in range(degree + 1)])
    for _ in range(5):
        a = rng.normal(size=degree + 1)
        b = (M @ a).reshape(ENCLOSURE_PARTS, degree + 1)
        for p in range(ENCLOSURE_PARTS):
            x = (p + t) / ENCLOSURE_PARTS  # the part's points in [0, 1]
            power = sum(a[j] * x**j for j in range(degree + 1))
            assert np.allclose(b[p] @ basis, power, rtol=0, atol=1e-12 * np.abs(a).sum())


@pytest.mark.parametrize("seed", range(4))
def test_piece_enclosure_contains_the_path_inside_the_spline_hull(seed):
    """The enclosure holds a dense sampling of the path (to rounding), lies inside the spline's
    coefficient hull (to rounding) and closes in on the sampled range far more than it does."""
    for path in _paths(seed):
        q = path(np.linspace(*path.interval, 40001))
        qmin, qmax = q.min(axis=0), q.max(axis=0)
        scale = 1e-13 * max(1.0, np.abs(q).max())
        lo, hi = path.piece_enclosure()
        assert lo.shape == hi.shape == (path.dof,)
        assert np.all(lo <= qmin + scale) and np.all(hi >= qmax - scale)
        clo, chi = path.position_enclosure()
        assert np.all(clo <= lo + scale) and np.all(hi <= chi + scale)
        # a quarter of each piece is bounded by its Bezier points to within its own variation
        assert np.all(qmin - lo <= 0.25 * (qmax - qmin) + scale)
        assert np.all(hi - qmax <= 0.25 * (qmax - qmin) + scale)


def _extremes_by_joint(path):
    """position_extremes' per-joint loop: each joint's ends and its own critical points."""
    u0, uf = path.interval
    roots = path._derivs[1].roots(extrapolate=False)
    crit = [r[(r >= u0) & (r <= uf)] for r in roots]
    u = np.concatenate([[u0, uf], *crit])
    q = path(u)
    own = np.concatenate([[0, 1], *[np.full(len(c), 2 + j) for j, c in enumerate(crit)]])
    out = np.empty((4, path.dof))
    for j in range(path.dof):
        i = np.flatnonzero((own < 2) | (own == 2 + j))
        lo, hi = i[np.argmin(q[i, j])], i[np.argmax(q[i, j])]
        out[:, j] = q[lo, j], u[lo], q[hi, j], u[hi]
    return (out[0], out[1]), (out[2], out[3])


@pytest.mark.parametrize("seed", range(4))
def test_position_extremes_are_the_per_joint_loops(seed):
    """Bit for bit the per-joint loop's extremes and their u, and on the sampled range."""
    for path in _paths(seed):
        got, want = path.position_extremes(), _extremes_by_joint(path)
        for g, w in zip((*got[0], *got[1]), (*want[0], *want[1])):
            assert g.tobytes() == w.tobytes()
        q = path(np.linspace(*path.interval, 40001))
        assert np.allclose(got[0][0], q.min(axis=0), atol=1e-7) and np.allclose(got[1][0], q.max(axis=0), atol=1e-7)


@pytest.mark.parametrize("seed", range(3))
def test_check_positions_refuses_exactly_the_paths_that_leave(seed):
    """A range just inside the sampled range of one joint is refused (naming the joint); one just
    outside every joint's passes, whichever of the enclosures or the extremes settles it."""
    rng = np.random.default_rng([31, seed])
    n = 6
    v, a = np.full(n, 1.0), np.full(n, 2.0)
    for path in _paths(seed):
        q = path(np.linspace(*path.interval, 200001))
        qmin, qmax = q.min(axis=0), q.max(axis=0)
        jointtime.Limits(v, a, position=(qmin - 1e-6, qmax + 1e-6)).check_positions(path)
        j = int(rng.integers(n))
        if qmax[j] > qmin[j]:
            hi = qmax + 1e-6
            hi[j] = qmax[j] - 1e-6
            with pytest.raises(InfeasibleError, match=f"joint {j}'s position range"):
                jointtime.Limits(v, a, position=(qmin - 1e-6, hi)).check_positions(path)


def _jerk_start_all_steps(dist, sd, j, steps=60):
    """jerk_start's Newton iteration, every one of its steps taken."""
    dist = np.maximum(dist, 0.0)
    with np.errstate(divide="ignore"):
        t = np.minimum(dist / sd if sd > 0 else np.inf, np.cbrt(6.0 * dist / j))
    for _ in range(steps):
        f = sd * t + j * t**3 / 6.0 - dist
        t = np.maximum(t - f / np.maximum(sd + 0.5 * j * t**2, 1e-300), 0.0)
    return t


def test_jerk_start_is_every_newton_step_and_the_cubic_root():
    """jerk_start bit for bit as the iteration with all its steps (random scales, starts from rest
    and from a speed, zero distances), and its speed from the root of the cubic (to 1e-12)."""
    from jointtime.scp.guess import JERK_START_STEPS, jerk_start

    rng = np.random.default_rng(41)
    alternating = 0
    for k in range(200):
        dist = np.sort(rng.uniform(0.0, 1.0, 40)) * 10.0 ** rng.uniform(-6, 2)
        dist[0] = 0.0
        sd = 0.0 if k % 3 == 0 else 10.0 ** rng.uniform(-4, 1)
        j = 10.0 ** rng.uniform(-2, 4)
        t = _jerk_start_all_steps(dist, sd, j, JERK_START_STEPS)
        got = jerk_start(dist, sd, j)
        assert got.tobytes() == (sd + 0.5 * j * t**2).tobytes()
        alternating += _jerk_start_all_steps(dist, sd, j, JERK_START_STEPS + 1).tobytes() != t.tobytes()
        # the speed of the start whose distance is dist: udot = sd + j t^2 / 2, dist = sd t + j t^3 / 6
        assert np.allclose(sd * t + j * t**3 / 6.0, dist, rtol=1e-12, atol=1e-300)
    assert alternating > 0  # (inputs whose iterates alternate in the last bit, not only fixed points)
    assert np.isinf(jerk_start(np.linspace(0.0, 1.0, 5), 0.3, np.inf)).all()


def test_accept_reads_solve_qps_point_ratios_of_that_iterate_only(monkeypatch):
    """With jerk limits (solve_qp then checks the limits at the points of its solution), each of
    accept's feasibility tests is Problem.ratio_at_points of the very iterate, bit for bit, whether
    read from solve_qp's ratios or computed; the ratios are read, and those of another array (equal
    values, or a stale iterate's) are not."""
    from jointtime.scp import loop

    calls, reads = [], []
    plain = loop.ratio_at_points

    def recorded(st, prob, x):
        reads.append(st.ratios is not None and st.ratios[0] is x)
        got = plain(st, prob, x)
        assert st.ratios is None  # (read once)
        calls.append(got == prob.ratio_at_points(x))
        return got

    monkeypatch.setattr(loop, "ratio_at_points", recorded)
    panda = jointtime.load_robot("panda")
    lim = panda.limits
    limits = jointtime.Limits(lim.velocity, lim.acceleration, jerk=0.1 * lim.jerk, position=lim.position)
    rng = np.random.default_rng(7)
    for n in (3, 5, 8):
        jointtime.retime(JointPath.from_waypoints(panda.random_waypoints(n, rng)), limits)
    assert calls and all(calls)
    assert any(reads)

    class State:
        ratios = None

    st = State()
    prob = type("P", (), {"ratio_at_points": staticmethod(lambda x: float(np.abs(x).max()))})()
    x = np.array([0.5, -2.0, 1.0])
    st.ratios = x.copy(), np.zeros(3)  # an equal array's (here: wrong) ratios are not read
    assert plain(st, prob, x) == 2.0 and st.ratios is None
    st.ratios = x, np.array([0.25, 0.75, 0.5])
    assert plain(st, prob, x) == 0.75 and st.ratios is None
