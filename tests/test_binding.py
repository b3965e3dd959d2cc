"""The order-2 entries left out of the QP (``constraints.order2_binding``) are implied by the
others: checked by an independent LP (scipy's HiGHS) per entry, over the states a point
admits, on the Panda's curved paths, a straight line and with torque limits."""

import numpy as np
import pytest
from scipy.optimize import linprog

import jointtime
from jointtime import constraints as cons

PANDA = jointtime.load_robot("panda")


def _limits(robot, path, torque: bool):
    if not torque:
        return robot.limits.without_jerk()
    return jointtime.Limits(robot.limits.velocity, robot.limits.acceleration,
                            torque=np.asarray(robot.model.effortLimit, dtype=float), model=robot.model)


def _lp_needed(w: np.ndarray, bound: np.ndarray, r: int, X: float) -> bool:
    """Whether row ``r`` of ``w x <= bound`` can be broken at some ``x = (udot^2, uddot)``
    with ``0 <= udot^2 <= X`` that keeps every other row (LP maximum above its bound)."""
    others = np.delete(np.arange(len(w)), r)
    res = linprog(-w[r], A_ub=w[others], b_ub=bound[others], bounds=[(0.0, X), (None, None)], method="highs")
    if res.status == 3:  # unbounded: the row can be broken by any amount
        return True
    assert res.status == 0, res.message
    return -res.fun > bound[r] * (1.0 + 1e-7)


@pytest.mark.parametrize("waypoints, torque", [(2, False), (4, False), (6, False), (4, True)])
def test_left_out_entries_are_implied(waypoints, torque):
    panda = PANDA
    rng = np.random.default_rng([11, waypoints])
    path = jointtime.JointPath.from_waypoints(panda.random_waypoints(waypoints, rng))
    limits = _limits(panda, path, torque).constraints
    u = np.linspace(*path.interval, 13)  # (both ends: zero curvature there)
    coeffs = [lim.coefficients(path, u) for lim in limits]
    l_speed = cons.smallest(limits, coeffs, "speed_cap", orders=(1,))
    checked = 0
    for lim, cf in zip(limits, coeffs):
        if lim.order != 2:
            continue
        binds = cons.order2_binding(cf, l_speed, np.ones(len(u)))
        up, down = np.broadcast_to(cf.up, cf.a.shape), np.broadcast_to(cf.down, cf.a.shape)
        m = cf.a.shape[1]
        for p in range(len(u)):
            w = np.r_[np.c_[cf.b[p], cf.a[p]], -np.c_[cf.b[p], cf.a[p]]]  # rows s (b x_1 + a x_2) <= B_s
            bound = np.r_[up[p], down[p]]
            for r in range(2 * m):
                if not binds[p, r // m, r % m]:
                    assert not _lp_needed(w, bound, r, float(np.exp(2 * l_speed[p]))), (lim.name, p, r)
                    checked += 1
    assert checked > 0


def test_straight_line_keeps_the_binding_joint_per_sign():
    panda = PANDA
    rng = np.random.default_rng(3)
    W = panda.random_waypoints(2, rng)
    path = jointtime.JointPath.from_waypoints(W)
    lim = panda.limits.without_jerk().constraints
    u = np.linspace(*path.interval, 9)
    cf = lim[1].coefficients(path, u)
    l_speed = lim[0].coefficients(path, u)
    binds = cons.order2_binding(cf, cons.Order1.speed_cap(l_speed), np.ones(len(u)))
    d = np.abs(W[1] - W[0])
    worst = int(np.argmax(d / panda.limits.acceleration))  # the joint that bounds uddot along the line
    assert (binds.sum(axis=2) == 1).all()
    assert (binds[:, :, worst]).all()


def test_retime_keeps_every_entry_it_leaves_out():
    panda = PANDA
    """A motion retimed with the reduced rows keeps every joint's acceleration limit (central
    differences of sampled velocities) and is no faster than TOPP-RA's on a fine grid."""
    rng = np.random.default_rng(5)
    path = jointtime.JointPath.from_waypoints(panda.random_waypoints(5, rng))
    lim = panda.limits.without_jerk()
    tr = jointtime.retime(path, lim)
    t = np.linspace(0.0, tr.duration, 20001)
    _, qd, _ = tr.states(t)
    dt = t[1] - t[0]
    qdd = (qd[2:] - qd[:-2]) / (2 * dt)
    assert (np.abs(qdd) <= lim.acceleration * (1 + 2e-3)).all()
    assert (np.abs(qd) <= lim.velocity * (1 + 1e-4)).all()
    ref = jointtime.retime(path, lim, "toppra", grid_points=4000)
    assert tr.duration >= ref.duration * (1 - 1e-3)
