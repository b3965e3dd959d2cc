"""The time law: derivatives, inverse and traversal time agree with independent computation."""

import numpy as np
import pytest
from scipy.integrate import quad

from jointtime.scaling import EXP, RAMP_END, RAMP_START, ExponentialProfile, make_grid


def _profile(beta):
    u = np.array([0.0, 0.05, 0.3, 0.7, 1.0])
    kind = np.array([RAMP_START, EXP, EXP, RAMP_END])
    la = np.array([0.2, 0.2, 0.1, -0.3])
    ka = np.array([0.0, beta / 0.05, 0.4, 0.0])
    kb = np.array([0.0, 0.4, -2.0, 0.0])
    return ExponentialProfile(u, kind, la, ka, kb, beta)


@pytest.mark.parametrize("beta", [2 / 3, 0.5])
def test_duration_is_the_integral_of_one_over_udot(beta):
    prof = _profile(beta)
    total = sum(quad(lambda x: 1 / prof.derivatives(np.array([x]))[0][0], a, b, limit=200)[0]
                for a, b in zip(prof.u[:-1], prof.u[1:]))
    assert prof.duration == pytest.approx(total, rel=1e-8)


@pytest.mark.parametrize("beta", [2 / 3, 0.5])
def test_time_derivatives_of_u_of_t(beta):
    prof = _profile(beta)
    t = np.linspace(0.01, prof.duration - 0.01, 41)
    dt = 1e-5
    u, sd, sdd, sddd = prof.state(t)
    up, um = prof.u_of_t(t + dt), prof.u_of_t(t - dt)
    np.testing.assert_allclose(sd, (up - um) / (2 * dt), rtol=1e-6)
    sd_p, sd_m = prof.state(t + dt)[1], prof.state(t - dt)[1]
    np.testing.assert_allclose(sdd, (sd_p - sd_m) / (2 * dt), rtol=1e-4, atol=1e-6)


def test_u_of_t_inverts_t_of_u():
    prof = _profile(2 / 3)
    u = np.linspace(0, 1, 101)
    t = np.array([quad(lambda x: 1 / prof.derivatives(np.array([x]))[0][0], 0, ui, limit=200)[0] for ui in u])
    np.testing.assert_allclose(prof.u_of_t(t), u, atol=1e-10)
    assert prof.u_of_t(np.array([prof.duration]))[0] == 1.0


def test_ramp_from_rest_has_zero_speed_and_acceleration_and_finite_jerk():
    prof = _profile(2 / 3)
    _, sd, sdd, sddd = prof.state(np.array([0.0, prof.duration]))
    assert np.all(sd == 0) and np.all(sdd == 0) and np.all(np.isfinite(sddd))


def test_grid_is_refined_towards_resting_ends_only():
    g = make_grid(0.0, 1.0, 10, (1e-3, None))
    h = np.diff(g)
    assert h[0] <= 1e-3 and h[-1] == pytest.approx(0.1)
    assert np.all(np.diff(g) > 0)
