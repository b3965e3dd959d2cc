"""Joint torque limits: Pinocchio's inverse dynamics as the oracle, TOPP-RA's torque constraint as the peer."""

import numpy as np
import pinocchio as pin
import pytest
from conftest import TOL, random_path

import jointtime
from jointtime import InfeasibleError, InvalidInputError, Limits, retime
from jointtime.constraints import JointTorque

PANDA = jointtime.load_robot("panda")


def _tight_torque(robot, path, fraction=0.3, margin=1.2):
    """Torque limits that bind but leave a motion: max(fraction effort, margin x peak gravity)."""
    data = robot.model.createData()
    q = path(np.linspace(*path.interval, 200))
    g = np.array([pin.computeGeneralizedGravity(robot.model, data, qi) for qi in q])
    return np.maximum(fraction * robot.effort, margin * np.abs(g).max(axis=0))


def _rnea(robot, q, v, a):
    data = robot.model.createData()
    return np.array([pin.rnea(robot.model, data, q[i], v[i], a[i]) for i in range(len(q))])


def test_coefficients_match_the_rnea_identity():
    # tau(q, q' sd, q' sdd + q'' sd^2) == sd^2 (m k + b) + g for any sd, sdd (k = sdd / sd^2)
    path = random_path(PANDA, seed=8, n_min=4)
    u = np.linspace(*path.interval, 25)
    cf = JointTorque(PANDA.effort, PANDA.model).coefficients(path, u)
    rng = np.random.default_rng(1)
    sd, sdd = rng.uniform(0.1, 2.0, len(u)), rng.uniform(-3.0, 3.0, len(u))
    d1, d2 = path(u, 1), path(u, 2)
    want = _rnea(PANDA, path(u), d1 * sd[:, None], d1 * sdd[:, None] + d2 * (sd**2)[:, None])
    got = cf.a * sdd[:, None] + cf.b * (sd**2)[:, None] + cf.c
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-9)


@pytest.fixture(scope="module")
def torque_cases():
    out = []
    for i, name in enumerate(("panda", "panda", "panda", "ur5")):
        robot = jointtime.load_robot(name)
        path = random_path(robot, seed=300 + i, n_min=3, n_max=6)
        tau = _tight_torque(robot, path, fraction=0.3 if name == "panda" else 0.15)
        lim = Limits(robot.limits.velocity, robot.limits.acceleration, torque=tau, model=robot.model)
        out.append((robot, path, tau, lim, retime(path, lim), retime(path, robot.limits)))
    return out


def test_torque_holds_on_5000_instants_by_rnea(torque_cases):
    for robot, path, tau, lim, traj, _ in torque_cases:
        t = np.linspace(0.0, traj.duration, 5000)
        torque = _rnea(robot, traj(t), traj(t, 1), traj(t, 2))
        assert (np.abs(torque) / tau).max() <= 1 + TOL["limit"]
        for order, bound in ((1, robot.limits.velocity), (2, robot.limits.acceleration)):
            assert (np.abs(traj(t, order)) / bound).max() <= 1 + TOL["limit"]


def test_torque_binds_and_costs_time(torque_cases):
    active = 0
    for robot, path, tau, lim, traj, kinematic in torque_cases:
        assert traj.duration >= kinematic.duration * (1 - 1e-6)  # a further limit never speeds up
        t = np.linspace(0.0, traj.duration, 2000)
        peak = (np.abs(_rnea(robot, traj(t), traj(t, 1), traj(t, 2))) / tau).max()
        active += peak > 0.99 and traj.duration > kinematic.duration * 1.001
    assert active >= 3


def test_duration_against_toppra_with_its_torque_constraint(torque_cases):
    ratios = []
    for robot, path, tau, lim, traj, _ in torque_cases:
        ref = retime(path, lim, "toppra")
        ratios.append(traj.duration / ref.duration)
    assert np.median(ratios) <= 1.03 and min(ratios) >= 0.995


def test_limit_ratio_reports_torque(torque_cases):
    robot, path, tau, lim, traj, _ = torque_cases[0]
    r = traj.limit_ratio(3001)
    assert set(r) == {"velocity", "acceleration", "torque"}
    t = np.linspace(0.0, traj.duration, 3001)
    want = (np.abs(_rnea(robot, traj(t), traj(t, 1), traj(t, 2))) / tau).max()
    assert r["torque"] == pytest.approx(want, rel=1e-9)


def test_the_gate_reports_what_a_check_of_its_own_finds(torque_cases):
    # retime's gate reuses the SCP's coefficients at the samples of the law's nodes (RNEA
    # for torque); the public dense check recomputes every one: the same figures, bit for bit
    for robot, path, tau, lim, traj, _ in torque_cases[:3]:
        fresh = traj.dense_check()
        assert traj.info.details["check"] == {**fresh.ratios, "samples": fresh.samples}
        assert fresh.ratios["torque"] <= 1 + TOL["limit"]


def test_gravity_beyond_the_limit_is_infeasible():
    # the Panda's shoulder holds about 30 N m against gravity in most poses; 5 N m cannot
    path = random_path(PANDA, seed=9, n_min=3)
    tau = PANDA.effort.copy()
    tau[1] = 5.0
    lim = Limits(PANDA.limits.velocity, PANDA.limits.acceleration, torque=tau, model=PANDA.model)
    for method in ("continuous", "discontinuous", "toppra"):
        with pytest.raises(InfeasibleError, match="joint 1 torque"):
            retime(path, lim, method)


def test_gravity_beyond_the_limit_inside_the_path_names_u():
    # start and end poses hold, a pose in between does not: folded up (small gravity
    # torque on joint 1), then stretched out horizontally, then folded again
    q_fold = np.array([0.0, 0.0, 0.0, -2.5, 0.0, 2.5, 0.0])
    q_out = np.array([0.0, 1.5, 0.0, -0.1, 0.0, 1.6, 0.0])
    path = jointtime.JointPath.from_waypoints([q_fold, q_out, q_fold])
    data = PANDA.model.createData()
    g_fold = np.abs(pin.computeGeneralizedGravity(PANDA.model, data, q_fold))
    g_out = np.abs(pin.computeGeneralizedGravity(PANDA.model, data, q_out))
    assert g_out[1] > 2 * g_fold[1]
    tau = PANDA.effort.copy()
    tau[1] = 1.5 * g_fold[1]
    lim = Limits(PANDA.limits.velocity, PANDA.limits.acceleration, torque=tau, model=PANDA.model)
    with pytest.raises(InfeasibleError, match=r"joint 1 torque at rest .* at u = "):
        retime(path, lim)


def test_discontinuous_variant_takes_torque_too(torque_cases):
    robot, path, tau, lim, traj, _ = torque_cases[0]
    disc = retime(path, lim, "discontinuous")
    t = np.linspace(0.0, disc.duration, 3000)
    assert (np.abs(_rnea(robot, disc(t), disc(t, 1), disc(t, 2))) / tau).max() <= 1 + TOL["limit"]


@pytest.mark.parametrize("kwargs, match", [
    ({"torque": PANDA.effort}, "torque limits need the arm's model"),
    ({"torque": PANDA.effort[:6], "model": PANDA.model}, "torque limits have 6 entries, expected 7"),
    ({"torque": -PANDA.effort, "model": PANDA.model}, "joint 0: torque limit -87.0 must be positive"),
    ({"torque": np.r_[PANDA.effort[:6], np.nan], "model": PANDA.model}, "joint 6: torque limit is NaN"),
    ({"torque": PANDA.effort, "model": "panda"}, "model must be a pinocchio.Model"),
    ({"model": PANDA.model}, "a model was given without torque limits"),
])
def test_bad_torque_input(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        Limits(PANDA.limits.velocity, PANDA.limits.acceleration, **kwargs)


def test_model_of_another_arm_is_rejected():
    ur5 = jointtime.load_robot("ur5")
    with pytest.raises(InvalidInputError, match="model has nv = 6 joints but the limits have 7"):
        Limits(PANDA.limits.velocity, PANDA.limits.acceleration, torque=PANDA.effort, model=ur5.model)


def test_a_sequence_of_limit_objects_is_accepted(torque_cases):
    robot, path, tau, lim, traj, _ = torque_cases[0]
    again = retime(path, list(lim.constraints))
    assert again.duration == traj.duration


def test_an_iterator_of_limit_objects_is_read_once(torque_cases):
    # retime reads the limits for its checks and again for the Trajectory: a one-pass
    # iterator must give the same trajectory, which keeps its limits (limit_ratio by the
    # dense samples, and the torque by Pinocchio's RNEA on the samples)
    robot, path, tau, lim, traj, _ = torque_cases[0]
    again = retime(path, iter(lim.constraints))
    assert again.duration == traj.duration
    assert [c.name for c in again.constraints] == [c.name for c in lim.constraints]
    assert set(again.limit_ratio()) == {"velocity", "acceleration", "torque"}
    assert again.dense_check().worst <= 1 + TOL["limit"]


def test_gravity_beyond_the_limit_leaves_no_admissible_speed():
    # tau = udot^2 (m k + b) + g: where |g| > tau_max no speed holds the limit (log cap
    # -inf, without a warning); where |g| < tau_max with k = 0 the cap is
    # udot^2 = (tau_max - g) / b for b > 0, by hand
    import warnings

    from jointtime.constraints import Coefficients, Order2
    g = np.array([[5.0], [-0.5]])
    cf = Coefficients(a=np.ones((2, 1)), b=np.full((2, 1), 2.0), c=g, lo=np.full((2, 1), -1.0),
                      hi=np.full((2, 1), 1.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cap = Order2.speed_cap(cf)
    assert cap[0] == -np.inf
    assert cap[1] == pytest.approx(0.5 * np.log((1.0 + 0.5) / 2.0))
