"""One-sided limits of a motion's position, velocity and acceleration from sampled positions only.

An oracle for continuity at a switch: it reads ``f(t)`` (positions, shape ``(m, dof)``
for ``m`` times) and nothing else, so it is independent of the trajectory's own
derivatives.  A one-sided finite difference at one step ``h`` mixes a real jump with its
own truncation error (about ``jerk * h`` in the acceleration, where the jerk changes
within the stencil, as it does at every grid node of an SCP motion); at a small ``h`` the
rounding error of the positions (about ``eps / h^2``) takes over.  Ridders' method
(Numerical Recipes, ``dfridr``) separates the three: a cubic through ``f`` at ``t0 + s h
m`` (``m = 1..4``, ``s = -1`` left, ``+1`` right, no sample at ``t0``) gives each
derivative at ``t0`` for steps ``h = h0 / 2^i``; Richardson's tableau removes the
``h^2, h^3, ...`` terms of the acceleration (``h^3, ...`` of the velocity, ``h^4, ...`` of the
position) level by level; the entry whose change from its neighbours is smallest is the
estimate and that change its error, per joint.  Where the motion is smooth on that side
within the stencil the tableau converges; where it is not (a node inside the stencil,
rounding) the neighbours disagree and the error estimate says by how much.
"""

from __future__ import annotations

from math import factorial

import numpy as np

#: Largest step [s] and number of halvings of :func:`one_sided_limits`: down to
#: ``1e-3 / 2^13`` (1.2e-7 s), where the rounding of positions near 1 rad (about 1e-16)
#: reaches 1e-2 rad/s^2 in the acceleration.
H0, LEVELS = 1e-3, 14
#: Points of each one-sided stencil (a polynomial of degree ``POINTS - 1``).
POINTS = 4


def _stencil_estimates(f, t0: float, side: int, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Derivatives 0-2 at ``t0`` from the one-sided polynomial at each step, shape (3, levels,
    dof), and each one's amplification of a position error, ``sum |w|`` of its weights
    (shape (3, levels))."""
    m = np.arange(1, POINTS + 1)
    t = t0 + side * h[:, None] * m[None, :]  # (levels, POINTS)
    q = np.asarray(f(t.ravel()), float).reshape(len(h), POINTS, -1)
    out = np.empty((3, len(h), q.shape[2]))
    gain = np.empty((3, len(h)))
    for i, hi in enumerate(h):
        x = (t[i] - t0) / hi  # the offsets as sampled, in steps (about side * m)
        inv = np.linalg.inv(np.vander(x, POINTS, increasing=True))
        for k in range(3):
            w = factorial(k) * inv[k] / hi**k
            out[k, i] = w @ q[i]
            gain[k, i] = np.abs(w).sum()
    return out, gain


def noise(f, t0: float, side: int, samples: int = 16, step: float = 1e-11) -> float:
    """Rounding error [rad] of ``f``'s positions near ``t0``: the largest deviation of
    ``samples`` positions ``step`` apart (on one side) from the line through them, where the
    motion itself is a line to far below rounding."""
    x = side * step * np.arange(1, samples + 1)
    q = np.asarray(f(t0 + x), float)
    A = np.vander(x, 2)
    fit = A @ np.linalg.lstsq(A, q, rcond=None)[0]
    return float(np.abs(q - fit).max()) + float(np.finfo(float).eps * np.abs(q).max())


def _ridders(est: np.ndarray, first_power: int, rounding: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Richardson's tableau over steps halving level by level (error ``h^p``, ``p = first_power,
    first_power + 1, ...``); per component the entry with the smallest error estimate and that
    estimate.  The estimate of entry ``(j, i)`` (level ``j``, column ``i``) is the largest
    change from its two parents (Ridders' rule) and to the same column one level finer,
    plus the rounding bound of its level (``rounding``, per level; each column at most
    triples it).  The finer level guards against two coarse levels that agree by chance
    (a grid node inside both stencils); the rounding term against fine levels that do."""
    levels = est.shape[0]
    T = [[est[0]]]
    for j in range(1, levels):
        row = [est[j]]
        for i in range(1, j + 1):
            r = 2.0 ** (first_power + i - 1)
            row.append((r * row[i - 1] - T[j - 1][i - 1]) / (r - 1.0))
        T.append(row)
    best = est[0].copy()
    err = np.full(est.shape[1:], np.inf)
    for j in range(1, levels - 1):
        for i in range(1, j + 1):
            e = np.maximum.reduce([np.abs(T[j][i] - T[j][i - 1]), np.abs(T[j][i] - T[j - 1][i - 1]),
                                   np.abs(T[j + 1][i] - T[j][i])]) + 3.0**i * rounding[j + 1]
            better = e < err
            best = np.where(better, T[j][i], best)
            err = np.where(better, e, err)
    return best, err


def one_sided_limits(f, t0: float, side: int, h0: float = H0, levels: int = LEVELS,
                     span: tuple[float, float] = (-np.inf, np.inf)) -> tuple[np.ndarray, np.ndarray]:
    """``(q, qdot, qddot)`` of ``f`` at ``t0`` as ``t -> t0`` from one side, and their error estimates.

    ``side = -1``: from ``t < t0``; ``+1``: from ``t > t0``; ``span``: the times ``f``
    accepts (the largest step shrinks to keep the stencil inside).  Returns two arrays of
    shape (3, dof): the extrapolated limits and the error estimate of each (Ridders'
    plus the rounding of the positions, :func:`noise`, through the stencil's weights).
    """
    room = (t0 - span[0]) if side < 0 else (span[1] - t0)
    h0 = min(h0, 0.999 * room / POINTS)
    if not h0 > 0:
        raise ValueError(f"no room on side {side} of t = {t0!r} within {span}")
    h = h0 / 2.0 ** np.arange(levels)
    est, gain = _stencil_estimates(f, t0, side, h)
    delta = noise(f, t0, side)
    vals, errs = zip(*(_ridders(est[k], POINTS - k, gain[k] * delta) for k in range(3)))
    return np.array(vals), np.array(errs)


def jumps(f, t0: float, scale: np.ndarray | None = None, **kw) -> dict:
    """Largest jump of position [rad], velocity [rad/s] and acceleration (over ``scale``, e.g.
    the acceleration limits; default 1) of ``f`` at ``t0``, and the oracle's error bound of
    each (the two sides' error estimates added), as ``{name: (jump, error)}``.  ``kw``:
    :func:`one_sided_limits`' ``h0``, ``levels`` and ``span``."""
    left, e_left = one_sided_limits(f, t0, -1, **kw)
    right, e_right = one_sided_limits(f, t0, +1, **kw)
    d, e = np.abs(right - left), e_left + e_right
    s = np.ones(d.shape[1]) if scale is None else np.asarray(scale, float)
    d[2], e[2] = d[2] / s, e[2] / s
    return {name: (float(d[k].max()), float(e[k].max())) for k, name in enumerate(("position", "velocity",
                                                                                  "acceleration"))}
