"""The time law's quadrature and inversion, and the dense check's bookkeeping, against plain
references: the Gauss-Legendre sum on (16, n) rows against numpy's reduction of the (n, 16)
layout, the traversal times and ``u(t)`` against the per-point formulas written out here (bit for
bit) and against scipy's adaptive quadrature of ``1 / udot``."""

import numpy as np
import pytest
from scipy.integrate import quad

from jointtime.scaling import EXP, RAMP_END, RAMP_START, ExponentialProfile, _gauss_legendre, _gl_quadrature

GX, GW = _gauss_legendre(16)


def _profile(beta, ends=(RAMP_START, RAMP_END), seed=0, cells=10):
    rng = np.random.default_rng(seed)
    u = np.r_[0.0, np.sort(rng.uniform(0.02, 0.98, cells - 1)), 1.0]
    kind = np.full(cells, EXP)
    kind[0], kind[-1] = ends
    ka, kb = rng.normal(size=cells) * 3, rng.normal(size=cells) * 3
    ka[kind != EXP] = kb[kind != EXP] = 0.0
    return ExponentialProfile(u, kind, rng.normal(size=cells) * 0.5, ka, kb, beta)


def _plain_l(p, seg, tau):
    """``l`` in EXP cells ``seg`` at offsets ``tau`` (``tau`` (n,) or (n, r) with per-cell rows)."""
    la, ka, kb, h = p.la[seg], p.ka[seg], p.kb[seg], p.h[seg]
    if np.ndim(tau) == 2:
        la, ka, kb, h = la[:, None], ka[:, None], kb[:, None], h[:, None]
    return la + ka * tau + (kb - ka) * tau**2 / (2.0 * h)


def _plain_seg_t(p):
    """Each cell's traversal time: 16-point Gauss-Legendre of ``exp(-l)`` in the (cells, 16) layout."""
    h, e = p.h, p.kind == EXP
    out = np.empty_like(h)
    out[e] = h[e] * (GW * np.exp(-_plain_l(p, e, h[e][:, None] * GX))).sum(axis=1)
    out[~e] = h[~e] * np.exp(-p.la[~e]) / (1.0 - p.beta)
    return out


def _plain_u_of_t(p, t):
    """``u(t)``: each time located from the nearer end of its cell, a ramp's closed form, and in
    an EXP cell safeguarded Newton on the quadrature in the (times, 16) layout."""
    t_nodes = np.concatenate(([0.0], np.cumsum(_plain_seg_t(p))))
    t = np.clip(t, 0.0, t_nodes[-1])
    seg = np.clip(np.searchsorted(t_nodes, t, side="right") - 1, 0, len(p.kind) - 1)
    dt = np.maximum(t - t_nodes[seg], 0.0)
    rem = np.maximum(t_nodes[seg + 1] - t, 0.0)
    h, kind, b = p.h[seg], p.kind[seg], p.beta
    tau = np.zeros_like(t)
    for mask, elapsed in ((kind == RAMP_START, dt), (kind == RAMP_END, rem)):
        dist = (elapsed[mask] * (1 - b) * np.exp(p.la[seg[mask]]) / h[mask] ** b) ** (1 / (1 - b))
        tau[mask] = dist if kind[mask][:1].tolist() == [RAMP_START] else h[mask] - dist
    e = kind == EXP
    for mask, from_end, elapsed in ((e & (dt <= rem), False, dt), (e & (dt > rem), True, rem)):
        if not mask.any():
            continue
        s, el, hh = seg[mask], elapsed[mask], h[mask]
        lo, hi = np.zeros_like(el), hh.copy()
        d = hh * np.clip(el / _plain_seg_t(p)[s], 0.0, 1.0)
        for _ in range(50):
            x = d[:, None] * GX
            F = d * (GW * np.exp(-_plain_l(p, s, hh[:, None] - x if from_end else x))).sum(axis=1) - el
            lo, hi = np.where(F < 0, d, lo), np.where(F > 0, d, hi)
            new = d - F * np.exp(_plain_l(p, s, hh - d if from_end else d))
            new = np.where((new < lo) | (new > hi), 0.5 * (lo + hi), new)
            done = np.all(np.abs(new - d) <= 4e-16 * hh)
            d = new
            if done:
                break
        tau[mask] = hh - d if from_end else d
    tau = np.clip(tau, 0.0, h)
    return np.clip(p.u[seg] + tau, p.u[0], p.u[-1])


@pytest.mark.parametrize("n", [1, 7, 16, 333])
def test_quadrature_on_rows_is_numpys_sum_of_the_transposed_layout(n):
    rng = np.random.default_rng(n)
    l = rng.normal(size=(16, n)) * 3
    l[0, :1] = -800.0  # exp overflows: inf
    l[3, -1:] = np.nan
    with np.errstate(over="ignore", invalid="ignore"):  # the (n, 16) layout of the quadrature, C order
        ref = (GW * np.exp(-np.ascontiguousarray(l.T))).sum(axis=1)
    with np.errstate(over="ignore", invalid="ignore"):
        got = _gl_quadrature(l.copy())
    np.testing.assert_array_equal(got, ref)
    assert got.tobytes() == ref.tobytes()


@pytest.mark.parametrize("beta", [2 / 3, 0.5])
@pytest.mark.parametrize("ends", [(RAMP_START, RAMP_END), (EXP, EXP), (EXP, RAMP_END)])
def test_traversal_times_are_the_plain_quadrature_and_the_integral_of_one_over_udot(beta, ends):
    p = _profile(beta, ends, seed=3, cells=40)
    assert p.seg_t.tobytes() == _plain_seg_t(p).tobytes()
    for i in np.flatnonzero(p.kind == EXP)[:8]:
        exact = quad(lambda tau: np.exp(-_plain_l(p, np.array([i]), np.array([tau]))[0]), 0.0, p.h[i],
                     epsabs=0, epsrel=1e-13)[0]
        assert abs(p.seg_t[i] - exact) <= 1e-11 * exact


@pytest.mark.parametrize("beta", [2 / 3, 0.5])
@pytest.mark.parametrize("ends", [(RAMP_START, RAMP_END), (EXP, EXP)])
def test_u_of_t_is_the_plain_newton_bit_for_bit_and_inverts_t_of_u(beta, ends):
    p = _profile(beta, ends, seed=5, cells=60)
    rng = np.random.default_rng(2)
    t = np.r_[0.0, np.sort(rng.uniform(0.0, p.duration, 3000)), p.t_nodes[1:-1], p.duration]
    u = p.u_of_t(t)
    assert u.tobytes() == _plain_u_of_t(p, t).tobytes()
    # t(u) by scipy's quadrature of 1 / udot from the start, at a few of the times
    for k in rng.choice(len(t), 12, replace=False):
        sd = lambda x: p.derivatives(np.array([x]), jerk=False)[0][0]  # noqa: E731
        cells = p.u[(p.u > 0.0) & (p.u < u[k])]
        tk = sum(quad(lambda x: 1.0 / sd(x), a, b, epsabs=1e-13, epsrel=1e-12)[0]
                 for a, b in zip(np.r_[0.0, cells], np.r_[cells, u[k]]))
        assert abs(tk - t[k]) <= 1e-9 * p.duration


def test_a_non_finite_speed_is_reported_as_an_infinite_ratio_at_its_cell():
    """A profile whose speed overflows in one cell: the check reports an infinite worst ratio for
    both joint limits, not finite, at a sample inside that cell (the acceleration's (m, P) products
    take the non-finite branch, the velocity's too)."""
    import jointtime
    from jointtime import dense

    W = np.array([[0.0, 0.1, -0.2], [0.6, -0.4, 0.3], [1.0, 0.2, -0.5]])
    path = jointtime.JointPath.from_waypoints(W)
    limits = [jointtime.constraints.JointVelocity(np.full(3, 1.0)), jointtime.constraints.JointAcceleration(np.full(3, 2.0))]
    u0, uf = path.interval
    p = _profile(2 / 3, seed=7, cells=12)
    law = ExponentialProfile(u0 + (uf - u0) * p.u, p.kind, p.la.copy(), p.ka / (uf - u0), p.kb / (uf - u0), p.beta,
                             (uf - u0) * p.h)
    law.la[5] = 800.0  # exp overflows in cell 5
    with np.errstate(over="ignore", invalid="ignore"):
        chk = dense.dense_check(path, law, limits, 16, {})
    assert not chk.finite
    assert chk.ratios["velocity"] == np.inf and chk.ratios["acceleration"] == np.inf
    assert law.u[5] <= chk.u <= law.u[6]
    assert np.isinf(chk.piece_worst[:, chk.piece_cell == 5]).all()
    assert np.isfinite(chk.piece_worst[:, np.abs(chk.piece_cell - 5) > 1]).all()
