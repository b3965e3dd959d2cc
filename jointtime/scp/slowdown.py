"""A local slow-down: what the converged iterate still exceeds between its sample points,
removed where it sits.

At the converged iterate the dense check (zoomed, as dense as retime's final gate) can find
a few cells where a limit is exceeded between the sample points.  Beyond ``refine_above``
the SCP's answer is a refinement round: tighten those cells, add sample points, solve
another QP (:func:`jointtime.scp.loop.refine`).  Below it, a uniform slow-down
``udot -> s udot`` (:func:`jointtime.scp.loop.finish`), exact but paid over the whole motion.

This module lowers ``l = log udot`` by ``sigma(u) >= 0`` near those cells only:

- ``sigma`` is C1 and piecewise quadratic on the grid (its slope ``sigma'`` piecewise
  linear, ``sigma`` the trapezoid integral of ``sigma'``), so ``(l - sigma, k - sigma')`` at
  the nodes is again a profile of the parametrization: the trapezoid equalities (from eq. 22)
  hold, acceleration stays continuous (eq. 22, C_cont), and the rest ramps keep their law,
  scaled (a ramp's level is its inner node's ``l``, its ``k`` stays ``beta / h``).
- On a cluster of cells with an excess, ``sigma`` is flat at the depth
  ``max_i log(r_i) / m_i`` (``r_i``: limit ``i``'s worst ratio in the cells, ``m_i`` its
  order).  There an order-``m`` limit without a value at rest scales by ``exp(-m sigma)``,
  as under the uniform slow-down.
- On :data:`FLANK_CELLS` cells on either side, ``sigma`` rises from 0 and falls back.
  There ``udot^2`` shrinks and ``uddot = k udot^2`` gains ``-sigma' udot^2``.  That term
  is not bounded here: the dense check of the result measures it.  A flank that would
  reach a rest ramp is not built; the flat part then runs on to the resting end instead.

The result is accepted only through the caller's checks (:func:`jointtime.scp.loop.slow_down_locally`,
which :func:`jointtime.scp.loop.solve` calls rest to rest under joint velocity and acceleration
limits): the equalities, a dense check of the new profile as dense as the gate's, and the
uniform slow-down of what that check still finds.
"""

from __future__ import annotations

import numpy as np

from ..scaling import EXP

#: Cells over which ``sigma`` rises to a cluster's depth, and falls back after it.
FLANK_CELLS = 3


def depth_per_cell(per_limit: np.ndarray, orders: np.ndarray) -> np.ndarray:
    """``max_i log(r_i) / m_i`` over the limits ``i`` exceeded in each cell (0 elsewhere):
    the drop in ``l`` a flat slow-down needs there (``per_limit``: (n_limits, N) worst
    ratios, ``orders``: (n_limits,))."""
    with np.errstate(divide="ignore"):
        need = np.log(np.maximum(per_limit, 1.0)) / orders[:, None]
    return need.max(axis=0)


def _clusters(hot: np.ndarray, gap: int):
    """Runs of nodes ``[a, b]`` covering the ``hot`` cells (cell ``c``: nodes ``c``, ``c + 1``),
    merged where fewer than ``gap`` nodes separate them."""
    cells = np.flatnonzero(hot)
    if cells.size == 0:
        return []
    runs = [[int(cells[0]), int(cells[0]) + 1]]
    for c in cells[1:].tolist():
        if c <= runs[-1][1] + gap:
            runs[-1][1] = c + 1
        else:
            runs.append([c, c + 1])
    return runs


def _rise(u: np.ndarray, start: int, end: int) -> tuple[np.ndarray, np.ndarray]:
    """``(S, S')`` at nodes ``start..end``: ``S`` rises from 0 to 1 with ``S'`` a tent (0 at both
    ends, piecewise linear) and ``S`` its trapezoid integral."""
    v = u[start:end + 1]
    tent = np.minimum(v - v[0], v[-1] - v)
    h = np.diff(v)
    area = float(np.sum(h * (tent[:-1] + tent[1:]) / 2.0))
    slope = tent / area
    level = np.concatenate(([0.0], np.cumsum(h * (slope[:-1] + slope[1:]) / 2.0)))
    level[-1] = 1.0  # (the integral, exact up to rounding)
    return level, slope


def local_drop(param, per_limit: np.ndarray, orders: np.ndarray,
               floor: float = 0.0) -> tuple[np.ndarray, np.ndarray] | None:
    """``(sigma, sigma')`` at the nodes of ``param``'s grid for the cells' excesses
    ``per_limit``, or None if no cell needs a drop in ``l`` above ``floor`` (the cells below
    it are left to the uniform slow-down) or a ratio is not finite.  Rest to rest only (the outer node of each end's
    rest ramp keeps its fixed unknowns)."""
    flank = FLANK_CELLS
    depth = depth_per_cell(per_limit, orders)
    if not np.isfinite(depth).all():  # (a ratio that is not finite: no drop removes it)
        return None
    runs = _clusters(depth > floor, 2 * flank)
    if not runs:
        return None
    N, u = param.N, param.u
    # the nodes a flank may use: between the rest ramps' inner nodes
    first = 1 if param.kind[0] != EXP else 0
    last = N - 1 if param.kind[-1] != EXP else N
    sigma, slope = np.zeros(N + 1), np.zeros(N + 1)
    for a, b in runs:
        D = float(depth[a:b].max())
        lo, hi = a - flank, b + flank
        if lo < first:  # flat on to the resting end
            lo = a = first
        if hi > last:
            hi = b = last
        # (merged clusters' flanks do not overlap)
        sigma[a:b + 1] = D
        if lo < a:
            s, ds = _rise(u, lo, a)
            sigma[lo:a + 1], slope[lo:a + 1] = D * s, D * ds
        if b < hi:
            s, ds = _rise(u, b, hi)
            sigma[b:hi + 1], slope[b:hi + 1] = D * (1.0 - s), -D * ds
    if param.kind[0] != EXP:
        sigma[0] = slope[0] = 0.0
    if param.kind[-1] != EXP:
        sigma[-1] = slope[-1] = 0.0
    return sigma, slope


def lowered(param, x: np.ndarray, sigma: np.ndarray, slope: np.ndarray) -> np.ndarray:
    """The unknowns of ``x``'s profile with ``l`` lowered by ``sigma`` and ``k`` by ``sigma'``
    (the fixed unknowns as they are)."""
    if param.continuous:
        dx = param.to_x(sigma, slope)
    else:
        dx = param.to_x(sigma)
    out = x - dx
    fixed = ~np.isnan(param.fixed)
    out[fixed] = x[fixed]
    return out
