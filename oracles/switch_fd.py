"""One-sided limits of a motion's position, velocity and acceleration from sampled positions only.

An oracle for continuity at a switch: it reads ``f(t)`` (positions, shape ``(m, dof)``
for ``m`` times) and nothing else, so it is independent of the trajectory's own
derivatives.  A one-sided finite difference at one step ``h`` mixes a real jump with its
own truncation error (about ``jerk * h`` in the acceleration); where the jerk changes
within the stencil, as it does at every grid node of an SCP motion, a coarse stencil
extrapolates the motion beyond the node back to ``t0``, and at a small ``h`` the rounding
of the positions (about ``eps / h^2``) takes over.

The estimate: a cubic through ``f`` at ``t0 + s h m`` (``m = 1..4``, ``s = -1`` left, ``+1``
right, no sample at ``t0``) gives each derivative at ``t0`` for the steps ``h = h0 / 2^i``.
Of these, the finest ``WINDOW`` steps whose rounding bound (:func:`noise` through the
stencil's weights) stays within ``RESOLVE`` of the tolerance are kept: the limit as
``h -> 0`` is read at the finest steps the positions resolve, not at coarse ones that
agree with one another about the motion beyond a node.  Over them Richardson's tableau
removes the ``h^2, h^3`` terms of the acceleration (``h^3, ...`` of the velocity, ``h^4,
...`` of the position); the entry with the smallest error estimate (Ridders' rule,
Numerical Recipes ``dfridr``: its change from its parents, and to the next finer level,
plus its rounding bound) is the limit, that estimate its error.  The oracle therefore
resolves a change of the acceleration as fast as about the finest kept step
(``jumps``' ``resolved``): an acceleration that moves by more than the tolerance within a
few microseconds is reported as a jump, which at that time scale it is.
"""

from __future__ import annotations

from math import factorial

import numpy as np

#: Largest step [s] and number of halvings of :func:`one_sided_limits` (down to 6e-8 s).
H0, LEVELS = 1e-3, 15
#: Points of each one-sided stencil (a polynomial of degree ``POINTS - 1``).
POINTS = 4
#: Steps of the tableau: the finest this many whose rounding bound is within ``RESOLVE``.
WINDOW = 4
#: Largest rounding bound of a kept step, relative to the tolerance.
RESOLVE = 0.25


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
    motion itself is a line to far below rounding; at least ``eps`` of the positions."""
    x = side * step * np.arange(1, samples + 1)
    q = np.asarray(f(t0 + x), float)
    A = np.vander(x, 2)
    fit = A @ np.linalg.lstsq(A, q, rcond=None)[0]
    return float(np.abs(q - fit).max()) + float(np.finfo(float).eps * np.abs(q).max())


def _ridders(est: np.ndarray, first_power: int, rounding: np.ndarray) -> tuple[float, float]:
    """Richardson's tableau over ``est`` (one component, steps halving level by level, error
    ``h^p``, ``p = first_power, first_power + 1, ...``): the entry with the smallest error
    estimate and that estimate.  The estimate of entry ``(j, i)`` (level ``j``, column
    ``i``) is the largest change from its two parents and to the same column one level
    finer, plus the rounding bound of its finest level (``rounding``, per level; each
    column at most triples it)."""
    n = len(est)
    if n == 1:
        return float(est[0]), float(np.inf)
    T = [[est[0]]]
    for j in range(1, n):
        row = [est[j]]
        for i in range(1, j + 1):
            r = 2.0 ** (first_power + i - 1)
            row.append((r * row[i - 1] - T[j - 1][i - 1]) / (r - 1.0))
        T.append(row)
    best, err = float(est[-1]), abs(float(est[-1] - est[-2])) + rounding[-1]
    for j in range(1, n):
        for i in range(1, j + 1):
            parts = [abs(T[j][i] - T[j][i - 1]), abs(T[j][i] - T[j - 1][i - 1])]
            if j + 1 < n:
                parts.append(abs(T[j + 1][i] - T[j][i]))
            e = max(parts) + 3.0**i * rounding[min(j + 1, n - 1)]
            if e < err:
                best, err = float(T[j][i]), float(e)
    return best, err


def one_sided_limits(f, t0: float, side: int, tol=None, h0: float = H0, levels: int = LEVELS,
                     span: tuple[float, float] = (-np.inf, np.inf)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(q, qdot, qddot)`` of ``f`` at ``t0`` as ``t -> t0`` from one side, their error
    estimates, and the finest step [s] each was read at.

    ``side = -1``: from ``t < t0``; ``+1``: from ``t > t0``.  ``tol``: the tolerance of each
    derivative, shape (3,) or (3, dof) (default: 1e-9 rad, 1e-6 rad/s, 1e-4 rad/s^2),
    which sets the finest step kept (its rounding bound at most ``RESOLVE`` of it).
    ``span``: the times ``f`` accepts (the largest step shrinks to keep the stencil inside).
    Returns three arrays of shape (3, dof).
    """
    room = (t0 - span[0]) if side < 0 else (span[1] - t0)
    h0 = min(h0, 0.999 * room / POINTS)
    if not h0 > 0:
        raise ValueError(f"no room on side {side} of t = {t0!r} within {span}")
    h = h0 / 2.0 ** np.arange(levels)
    est, gain = _stencil_estimates(f, t0, side, h)
    delta = noise(f, t0, side)
    dof = est.shape[2]
    tol = np.broadcast_to(np.asarray([1e-9, 1e-6, 1e-4] if tol is None else tol, float).reshape(3, -1), (3, dof))
    vals, errs, steps = np.empty((3, dof)), np.empty((3, dof)), np.empty((3, dof))
    for k in range(3):
        rounding = gain[k] * delta
        for j in range(dof):
            ok = np.flatnonzero(rounding <= RESOLVE * tol[k, j])
            last = int(ok[-1]) if ok.size else 0  # (rounding grows with every halving)
            keep = slice(max(0, last - WINDOW + 1), last + 1)
            vals[k, j], errs[k, j] = _ridders(est[k, keep, j], POINTS - k, rounding[keep])
            steps[k, j] = h[last]
    return vals, errs, steps


#: The bar at a switch (the issue's): position [rad], velocity [rad/s], acceleration [of its limit].
BAR = {"position": 1e-9, "velocity": 1e-6, "acceleration": 1e-4}


def jumps(f, t0: float, acceleration: np.ndarray, **kw) -> dict:
    """Largest jump of position [rad], velocity [rad/s] and acceleration [of ``acceleration``,
    e.g. the limits] of ``f`` at ``t0``, as ``{name: (jump, error, step)}``: the difference
    of the two one-sided limits, the two sides' error estimates added, and the finest step
    [s] read (the time scale resolved).  Tolerances: :data:`BAR`.  ``kw``:
    :func:`one_sided_limits`' ``h0``, ``levels`` and ``span``."""
    scale = np.asarray(acceleration, float)
    tol = np.array([np.full_like(scale, BAR["position"]), np.full_like(scale, BAR["velocity"]),
                    BAR["acceleration"] * scale])
    left, e_left, h_left = one_sided_limits(f, t0, -1, tol, **kw)
    right, e_right, h_right = one_sided_limits(f, t0, +1, tol, **kw)
    d, e, h = np.abs(right - left), e_left + e_right, np.maximum(h_left, h_right)
    d[2], e[2] = d[2] / scale, e[2] / scale
    out = {}
    for k, name in enumerate(BAR):
        j = int(np.argmax(d[k]))
        out[name] = (float(d[k, j]), float(e[k].max()), float(h[k, j]))
    return out


def verdict(jump: dict) -> str:
    """``"within"`` (every jump plus its error under :data:`BAR`), ``"over"`` (a jump minus its
    error over it), else ``"undecided"`` (the oracle's error there is wider than the bar)."""
    if any(j - e > BAR[k] for k, (j, e, _) in jump.items()):
        return "over"
    return "within" if all(j + e <= BAR[k] for k, (j, e, _) in jump.items()) else "undecided"


#: Largest step [s] of :func:`velocity_jumps`: one-sided stencils of sampled velocities
#: resolve the acceleration at steps where positions would be lost in their rounding.
H0_VELOCITY = 1e-5


def velocity_jumps(traj, t0: float, acceleration: np.ndarray, span=(-np.inf, np.inf)) -> dict:
    """The acceleration jump at ``t0`` from the motion's sampled velocities ``traj(t, 1)``, with
    the check that those velocities are the positions' derivative there.

    A second reading, beside :func:`jumps`: the one-sided limits of :func:`one_sided_limits`
    applied to ``traj(t, 1)``, whose first derivative is the acceleration.  A velocity's
    rounding enters a stencil's acceleration as ``eps / h``, not ``eps / h^2``, so the
    steps go down to nanoseconds (:data:`H0_VELOCITY` halved :data:`LEVELS` times) and
    the stencils stay inside a cell of the time law however short.  It reads the motion's
    velocities, not its accelerations; that they belong to its positions is checked on each
    side: the one-sided velocity limit of the velocity samples against that of the
    positions (:func:`one_sided_limits` on ``traj(t)``), within their two error estimates.

    Returns ``{"acceleration": (jump, error, step), "consistent": bool, "mismatch": (rad/s,
    error)}``, the acceleration relative to ``acceleration`` (e.g. the limits).
    """
    scale = np.asarray(acceleration, float)
    tol_v = np.array([np.full_like(scale, BAR["velocity"]), BAR["acceleration"] * scale, np.full_like(scale, np.inf)])
    tol_q = np.array([np.full_like(scale, BAR["position"]), np.full_like(scale, BAR["velocity"]),
                      BAR["acceleration"] * scale])
    acc, mismatch = {}, []
    for side in (-1, 1):
        v, e, h = one_sided_limits(lambda t: traj(t, 1), t0, side, tol_v, h0=H0_VELOCITY, span=span)
        qv, qe, _ = one_sided_limits(traj, t0, side, tol_q, span=span)
        acc[side] = (v[1], e[1], h[1])
        mismatch.append((np.abs(v[0] - qv[1]), e[0] + qe[1]))
    d = np.abs(acc[1][0] - acc[-1][0]) / scale
    err = (acc[1][1] + acc[-1][1]) / scale
    j = int(np.argmax(d))
    gap = np.maximum(mismatch[0][0], mismatch[1][0])
    gap_err = np.maximum(mismatch[0][1], mismatch[1][1])
    return {"acceleration": (float(d[j]), float(err.max()), float(max(acc[1][2][j], acc[-1][2][j]))),
            "consistent": bool((gap <= gap_err + BAR["velocity"]).all()),
            "mismatch": (float(gap.max()), float(gap_err.max()))}
