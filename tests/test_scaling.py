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


@pytest.mark.parametrize("ends", [(0.25, None), (None, 0.3), (0.25, 1e-3), (0.1 + 1e-12, 0.45)])
def test_grid_first_cell_longer_than_a_uniform_one(ends):
    """A jerk-limited rest ramp can be longer than a uniform cell: it is then one cell of
    exactly that length, followed by the uniform cells beyond it."""
    g = make_grid(0.0, 1.0, 10, ends, 1.25, ramp=2e-4)
    h = np.diff(g)
    assert g[0] == 0.0 and g[-1] == 1.0 and np.all(h > 0)
    for end, cell in ((ends[0], h[0]), (ends[1], h[-1])):
        if end is not None and end > 0.1:
            assert cell == pytest.approx(end, rel=1e-9)
    assert h.max() <= max(0.1, *(e for e in ends if e is not None)) * (1 + 1e-9)
    # no sliver cells: the graded chain's cells are (1 - 1 / 1.25) of their distance to the end
    assert h.min() >= 0.2 * min([1e-3] + [e for e in ends if e is not None]) * (1 - 1e-9)


def test_a_short_end_cell_on_a_grid_finer_than_the_ramp_gets_a_doubling_chain():
    # uniform cells (1e-4) shorter than the ramp's length (2e-4): no graded cells, only the chain
    g = make_grid(0.0, 1.0, 10000, (1e-7, None), 1.25, ramp=2e-4)
    h = np.diff(g)
    assert (h > 0).all() and h[0] <= 1e-7
    np.testing.assert_allclose(h[1:12] / h[:11], np.r_[1.0, np.full(10, 2.0)][:11], rtol=1e-9)
    np.testing.assert_allclose(h[-1], 1e-4, rtol=1e-9)
