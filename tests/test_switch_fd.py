"""The continuity oracle of oracles/switch_fd.py on motions whose one-sided limits are known.

Each motion is a smooth one plus pieces whose jerk jumps at instants 0.2-1.2 ms from the
test time (as an SCP motion's does at its grid nodes), with and without a jump of velocity
or acceleration at the test time itself; and one whose acceleration moves within 2 us,
faster than the positions resolve, which the oracle reports as the jump it is at its
time scale.  The second reading (``velocity_jumps``, from sampled velocities) on the same
motions, and on velocities that are not the positions' derivative.
"""

import numpy as np
import pytest

from oracles import switch_fd

T0 = 0.7
ACC = np.array([10.0, 15.0, 7.5])  # acceleration scale [rad/s^2] of the three joints


def kinked(t: np.ndarray) -> np.ndarray:
    """Smooth positions near 1 rad, plus jerk steps of 500-3000 rad/s^3 at 0.2, 0.5 and 1.2 ms
    after ``T0`` and 0.3 and 1 ms before it: continuous up to the acceleration."""
    t = np.asarray(t, float)
    base = np.stack([1.0 + 0.3 * np.sin(2 * t), -0.8 + 0.5 * t**2, 0.4 * np.cos(3 * t) + 0.2 * t], axis=1)
    for at, jerk in ((2e-4, 3000.0), (5e-4, -2000.0), (1.2e-3, 800.0), (-3e-4, 1500.0), (-1e-3, -500.0)):
        base += (jerk * np.maximum(t - T0 - at, 0.0) ** 3 / 6.0)[:, None] * np.array([1.0, -0.5, 0.7])
    return base


def with_jump(dv: np.ndarray, da: np.ndarray):
    def f(t):
        x = np.maximum(np.asarray(t, float) - T0, 0.0)[:, None]
        return kinked(t) + dv * x + 0.5 * da * x**2
    return f


def test_no_jump_reports_none():
    got = switch_fd.jumps(kinked, T0, ACC)
    assert switch_fd.verdict(got) == "within", got


@pytest.mark.parametrize("rel", [1e-4, 1e-3])
def test_an_acceleration_jump_is_reported(rel):
    da = rel * ACC * np.array([1.0, -1.0, 0.5])
    j, err, _ = switch_fd.jumps(with_jump(0.0 * ACC, da), T0, ACC)["acceleration"]
    assert abs(j - rel) <= err <= 0.5 * switch_fd.BAR["acceleration"]


def test_a_velocity_jump_is_reported():
    dv = np.array([0.0, 5e-6, 0.0])
    got = switch_fd.jumps(with_jump(dv, 0.0 * ACC), T0, ACC)
    j, err, _ = got["velocity"]
    assert abs(j - 5e-6) <= err <= 0.5 * switch_fd.BAR["velocity"]
    assert switch_fd.verdict(got) == "over"


def test_one_sided_limits_match_the_known_derivatives():
    """Right of T0 the motion is the smooth one plus the jerk steps before T0 (those after it
    are zero up to 0.2 ms)."""
    tol = np.array([np.full(3, 1e-9), np.full(3, 1e-6), 1e-4 * ACC])
    vals, errs, _ = switch_fd.one_sided_limits(kinked, T0, +1, tol)
    t = np.array([T0])
    want_v = np.array([0.6 * np.cos(2 * T0), T0, -1.2 * np.sin(3 * T0) + 0.2])
    want_a = np.array([-1.2 * np.sin(2 * T0), 1.0, -3.6 * np.cos(3 * T0)])
    for at, jerk in ((-3e-4, 1500.0), (-1e-3, -500.0)):
        x = T0 - (T0 + at)
        want_v += jerk * x**2 / 2 * np.array([1.0, -0.5, 0.7])
        want_a += jerk * x * np.array([1.0, -0.5, 0.7])
    assert np.allclose(vals[0], kinked(t)[0], atol=1e-12)
    assert np.all(np.abs(vals[1] - want_v) <= errs[1] + 1e-12)
    assert np.all(np.abs(vals[2] - want_a) <= errs[2] + 1e-9)
    assert np.all(errs[1:] <= 0.5 * tol[1:])


def test_a_change_faster_than_the_positions_resolve_counts_as_a_jump():
    """An acceleration that moves by 1e-3 of its scale within 2 us after T0 (jerk 5000-7500
    rad/s^3, then none): at the finest step the rounding allows (microseconds) that is a jump."""
    da = 1e-3 * ACC

    def f(t):
        x = np.asarray(t, float) - T0
        ramp = (np.clip(x, 0.0, 2e-6) ** 3 / 6 + np.maximum(x - 2e-6, 0.0) ** 2 * 2e-6 / 2
                + np.maximum(x - 2e-6, 0.0) * 2e-12)[:, None] * da / 2e-6
        return kinked(t) + ramp
    got = switch_fd.jumps(f, T0, ACC)
    j, err, step = got["acceleration"]
    assert switch_fd.verdict(got) == "over"
    assert abs(j - 1e-3) <= 0.1 * 1e-3 + err and step > 2e-6


class _Motion:
    """``kinked`` with optional jumps at ``T0``, as a trajectory: ``f(t)`` and its exact
    velocities ``f(t, 1)``, the latter optionally wrong by ``dv_bad`` after ``T0``."""

    def __init__(self, da=0.0 * ACC, dv_bad=0.0 * ACC):
        self.da, self.dv_bad = da, dv_bad

    def __call__(self, t, order=0):
        t = np.asarray(t, float)
        x = np.maximum(t - T0, 0.0)[:, None]
        if order == 0:
            return kinked(t) + 0.5 * self.da * x**2
        base = np.stack([0.6 * np.cos(2 * t), t, -1.2 * np.sin(3 * t) + 0.2], axis=1)
        for at, jerk in ((2e-4, 3000.0), (5e-4, -2000.0), (1.2e-3, 800.0), (-3e-4, 1500.0), (-1e-3, -500.0)):
            base += (jerk * np.maximum(t - T0 - at, 0.0) ** 2 / 2.0)[:, None] * np.array([1.0, -0.5, 0.7])
        return base + self.da * x + self.dv_bad * (x > 0)


def test_velocity_reading_sees_no_jump_and_resolves_it_finely():
    got = switch_fd.velocity_jumps(_Motion(), T0, ACC)
    j, err, step = got["acceleration"]
    # a quarter of the bar, read inside 1e-8 s of T0: within any cell of the time law
    assert got["consistent"] and j + err <= 0.25 * switch_fd.BAR["acceleration"]
    assert step < 1e-8


@pytest.mark.parametrize("rel", [1e-4, 1e-3])
def test_velocity_reading_reports_an_acceleration_jump(rel):
    da = rel * ACC * np.array([0.5, -1.0, 1.0])
    got = switch_fd.velocity_jumps(_Motion(da=da), T0, ACC)
    j, err, _ = got["acceleration"]
    assert got["consistent"] and abs(j - rel) <= err <= 0.25 * switch_fd.BAR["acceleration"]


def test_velocity_reading_checks_the_velocities_against_the_positions():
    """Velocities that are not the positions' derivative (off by 1e-5 rad/s after T0) are
    flagged, whatever they say about the acceleration."""
    got = switch_fd.velocity_jumps(_Motion(dv_bad=np.array([0.0, 1e-5, 0.0])), T0, ACC)
    assert not got["consistent"] and got["mismatch"][0] == pytest.approx(1e-5, rel=0.05)
