"""The local slow-down of the converged iterate (``jointtime.scp.slowdown``).

Unit level, on a rest-to-rest grid and made-up excesses: the lowered unknowns satisfy the
parametrization's equalities, and the profile they describe (evaluated by the profile's own
derivatives, compared with the original's) is slower by at least ``log(r) / m`` in every cell
that exceeds, equal beyond the flanks, never faster, with a continuous ``k``.

End to end, on Panda paths that take it: limits at an independent time sampling (central
differences), acceleration continuous at the time law's nodes, the duration against the same
run with the local slow-down switched off (a refinement round and another QP) and against
TOPP-RA on a fine grid."""

import importlib

import numpy as np
import pytest
from conftest import assert_valid

import jointtime
from jointtime import dense
from jointtime.scaling import Parametrization
from jointtime.scp import grid as gridmod
from jointtime.scp import slowdown

loop = importlib.import_module("jointtime.scp.loop")


def _rest_profile(method: str):
    """A rest-to-rest grid's parametrization and the least-norm unknowns satisfying its equalities."""
    u = np.asarray(gridmod.rest_grid(60, 2e-4, 1.25))
    param = Parametrization(u, method, (0.0, 0.0, 0.0, 0.0))
    A, b = param.equalities()
    x0 = np.linalg.lstsq(A.toarray(), b, rcond=None)[0]
    return param, A, b, x0


@pytest.mark.parametrize("method", ["continuous", "discontinuous"])
def test_lowered_profile_is_slower_where_it_exceeds_and_the_same_elsewhere(method):
    param, A, b, x0 = _rest_profile(method)
    N = param.N
    orders = np.array([1.0, 2.0])
    per_limit = np.full((2, N), 0.97)
    # single cells, neighbours, and pairs two to six cells apart with unequal depths (merged
    # into one cluster: their flanks would overlap) in both orders
    excess = {(1, 3): 1.004, (1, 19): 1.00074, (1, 20): 1.0002, (0, 30): 1.0003, (1, 32): 1.002,
              (0, 45): 1.002, (1, 49): 1.0001, (1, 58): 1.0005, (0, 64): 1.003, (1, 80): 1.0007,
              (1, N - 2): 1.001}
    for (i, c), r in excess.items():
        per_limit[i, c] = r
    drop = slowdown.local_drop(param, per_limit, orders)
    x1 = slowdown.lowered(param, x0, *drop)
    np.testing.assert_allclose(A @ x1, b, atol=1e-10)  # a profile of the parametrization

    p0, p1 = param.profile(x0), param.profile(x1)
    cells = np.arange(N)
    f = np.linspace(0.0, 1.0, 41)[1:-1]
    u = (param.u[:-1, None] + param.h[:, None] * f).ravel()
    seg = cells.repeat(len(f))
    sd0 = p0.derivatives(u, seg, jerk=False)[0]
    sd1 = p1.derivatives(u, seg, jerk=False)[0]
    sigma = np.log(sd0 / sd1)
    assert sigma.min() >= -1e-12  # never faster
    for (i, c), r in excess.items():
        assert sigma[seg == c].min() >= np.log(r) / orders[i] - 1e-12, (i, c)
    hot = np.array(sorted({c for _, c in excess}))
    far = np.abs(cells[:, None] - hot[None, :]).min(axis=1) > slowdown.FLANK_CELLS + 1
    far &= cells > 6  # (the cluster at the start runs on to the rest ramp)
    far &= cells < N - 6
    assert far.sum() > 20
    assert np.abs(sigma[far[seg]]).max() <= 1e-12
    # k = uddot / udot^2 from both sides of every interior node: continuous ("continuous") or as
    # continuous as it was ("discontinuous": k is constant per cell)
    nodes = np.arange(1, N)
    for p in (p0, p1):
        left = p.derivatives(param.u[nodes], nodes - 1, param.h[nodes - 1], jerk=False)
        right = p.derivatives(param.u[nodes], nodes, np.zeros(len(nodes)), jerk=False)
        np.testing.assert_allclose(left[0], right[0], rtol=1e-10)  # udot continuous
        if method == "continuous":
            k_left, k_right = left[1] / left[0] ** 2, right[1] / right[0] ** 2
            np.testing.assert_allclose(k_left, k_right, rtol=1e-9, atol=1e-9 * np.abs(k_left).max())


def test_no_excess_or_an_infinite_one_no_drop():
    param, _, _, _ = _rest_profile("continuous")
    per_limit = np.full((2, param.N), 0.999)
    assert slowdown.local_drop(param, per_limit, np.array([1.0, 2.0])) is None
    per_limit[1, 30] = 1 + 1e-6
    assert slowdown.local_drop(param, per_limit, np.array([1.0, 2.0]), floor=1e-5) is None
    per_limit[1, 30] = np.inf
    assert slowdown.local_drop(param, per_limit, np.array([1.0, 2.0])) is None


def _panda_path(seed: int):
    rb = jointtime.load_robot("panda")
    rng = np.random.default_rng(seed)
    return rb, jointtime.JointPath.from_waypoints(rb.random_waypoints(int(rng.integers(3, 7)), rng))


@pytest.mark.parametrize("method, seed", [("continuous", 4), ("continuous", 8), ("continuous", 9),
                                          ("discontinuous", 3), ("discontinuous", 12)])
def test_local_slow_down_keeps_the_limits_and_the_duration(monkeypatch, method, seed):
    rb, path = _panda_path(seed)
    lim = rb.limits.without_jerk()
    traj = jointtime.retime(path, lim, method=method)
    d = traj.info.details
    assert d["lowered_by"] > 1.0  # these paths take it
    assert_valid(traj, lim.velocity, lim.acceleration)
    if method == "continuous":
        # acceleration continuous at the time law's nodes (central differences of the velocity
        # just before and after each node)
        t_n = np.asarray(traj.law.t_nodes)[1:-1]
        eps = 1e-7 * traj.duration
        before = (traj(t_n - eps, 1) - traj(t_n - 3 * eps, 1)) / (2 * eps)
        after = (traj(t_n + 3 * eps, 1) - traj(t_n + eps, 1)) / (2 * eps)
        assert np.abs(after - before).max() <= 1e-3 * lim.acceleration.min()

    # the figures retime reports are those of a fresh dense check of the returned law
    fresh = dense.dense_check(traj.path, traj.law, traj.constraints, dense.DENSE_POINTS)
    assert d["check"]["samples"] == fresh.samples
    for name, ratio in fresh.ratios.items():
        assert d["check"][name] == pytest.approx(ratio, rel=1e-12)

    monkeypatch.setattr(loop, "slow_down_locally", lambda *args: False)
    rounds = jointtime.retime(path, lim, method=method)
    assert rounds.info.details["lowered_by"] == 1.0
    assert rounds.info.details["timings"]["qp_solves"] > d["timings"]["qp_solves"]
    assert abs(traj.duration / rounds.duration - 1) <= 1e-4
    ref = jointtime.retime(path, lim, "toppra", grid_points=4000)
    assert traj.duration >= ref.duration * (1 - 1e-3)


@pytest.mark.parametrize("seed", [4, 8, 9])
def test_local_slow_down_costs_at_most_refine_above(monkeypatch, seed):
    """With a small ``refine_above`` a slow-down that would cost more is not taken: the motion
    is at most that much longer than with the refinement round in its place."""
    rb, path = _panda_path(seed)
    lim = rb.limits.without_jerk()
    small = 2e-5
    traj = jointtime.retime(path, lim, refine_above=small)
    assert_valid(traj, lim.velocity, lim.acceleration)
    monkeypatch.setattr(loop, "slow_down_locally", lambda *args: False)
    rounds = jointtime.retime(path, lim, refine_above=small)
    assert traj.duration <= rounds.duration * (1 + small)
