"""Rows of a shape the SCP imposes at a moving end (not a limit): leave like a rest ramp."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .. import constraints as cons
from ..constraints import Linearisation
from ..rows import Points, Rows


#: Width of the band at the end itself, relative to the largest path acceleration of the
#: iterate near the end: a moving end's cells keep their bounds ``refine_above`` inside the
#: limits (:class:`jointtime.scp.problem.Problem`), which a boundary state at a limit can
#: meet only with a step of that size in the acceleration.
BAND_FLOOR = 2e-4


def leave_like_rest_rows(pts: Points, lin: Linearisation, reach: np.ndarray, jerk: np.ndarray) -> Rows | None:
    """Rows that make a moving end leave (or arrive) the way a rest ramp does.

    A rest ramp has constant path jerk ``j`` (see :func:`jointtime.scp.grid.ramp_jerk`),
    and a motion from rest with ``|udddot| <= j`` has ``d(uddot^2)/dt <= 2 j uddot``,
    so ``uddot^2 <= 2 j udot``: in the unknowns, ``k udot^(3/2) <= sqrt(2 j)``
    (``k = uddot / udot^2``), which the ramp meets with equality where it ends at
    its acceleration.  The cells at a moving end have no ramp's shape; without
    this bound a start at ``udot -> 0`` can come out faster than the same start from
    rest (the acceleration builds up within a few tiny cells).  Imposed within the
    ramp's length ``reach`` of a moving end (``s k``, ``s = -1`` at the final end,
    time reversed), it makes the result continuous as ``udot_0 -> 0``.

    The DC split of eq. (30) with exponent 3/2: ``1.5 l + log(s k) <= log sqrt(2 j)``,
    ``log`` linearised by its tangent at ``K^k`` (above it, so a point meeting the
    row meets the bound), ``K^k`` the iterate's ``s k`` between the bound at the speed
    cap and at the iterate's speed.  The bound involves ``l`` and ``k`` only,
    continuous at the nodes, so no one-sided samples are needed; it is a shape,
    not a limit the controller checks, so the dense check leaves it out.  Returns
    None where neither end has such rows (``jerk`` infinite).
    """
    l, k = lin.l, lin.k
    parts = []
    for end, sign in ((0, 1.0), (1, -1.0)):
        if not np.isfinite(jerk[end]):
            continue
        near = pts.u <= reach[0] if end == 0 else pts.u >= 1.0 - reach[1]
        p = np.flatnonzero(near & ~pts.pinned)
        if not p.size:
            continue
        log_c = 0.5 * np.log(2.0 * jerk[end])
        with np.errstate(over="ignore"):  # (a floor beyond range is inf: the clip then gives the cap)
            K = np.clip(sign * k[p], np.exp(log_c - 1.5 * pts.l_cap[p]), np.exp(log_c - 1.5 * np.minimum(l[p], 350.0)))
        with np.errstate(over="ignore"):
            score = sign * k[p] * np.exp(1.5 * l[p] - log_c)
        parts.append(Rows(p, np.full(p.size, 1.5), sign / K,
                          log_c - np.log(K) + 1.0 - 1.5 * pts.lc[p] - sign * pts.kc[p] / K, score,
                          shape=np.ones(p.size, bool)))
    return Rows.concat(parts) if parts else None


def time_from_end(dist: np.ndarray, l: np.ndarray) -> np.ndarray:
    """Time [s] from the end to each point, ``t = int_0^dist exp(-l)``: the trapezoid rule
    on the points sorted by their distance ``dist`` from the end (the end itself among them,
    ``dist = 0``).  ``exp(-l)`` is convex in ``dist`` only approximately; near a moving end
    the points are dense (the grid's doubling chain) and ``l`` changes little between them."""
    order = np.argsort(dist, kind="stable")
    with np.errstate(over="ignore"):  # udot underflowing: such a point is infinitely far in time
        d, w = dist[order], np.exp(-l[order])
    t = np.empty(len(d))
    t[order] = np.r_[0.0, np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(d))]
    return t


def band_rows(pts: Points, lin: Linearisation, reach: np.ndarray, jerk: np.ndarray) -> Rows | None:
    """Rows that keep a moving end's acceleration from leaving its given value faster than a rest ramp's.

    A rest ramp has constant path jerk ``j`` (see :func:`jointtime.scp.grid.ramp_jerk`):
    from rest its acceleration grows as ``uddot = j t``.  A moving end gets the same
    bound in both directions around its given acceleration ``uddot_0``,

        ``|uddot(t) - uddot_0| <= j t``        (``t``: time from the end),

    which is the ramp's own law at ``udot_0 = 0, uddot_0 = 0``, so the result is
    continuous as the boundary state goes to rest.  Without it nothing bounds how fast
    the acceleration leaves its given value: the first cell at a moving end can be a
    microsecond long (:func:`jointtime.scp.grid.frozen_length`) and ``k`` at its far
    node is free, so ``uddot`` could swing by twice its limit within it.  In the
    unknowns, ``uddot = k udot^2`` (eq. 17) is linearised about the iterate and divided
    by its ``udot^2``: ``k + 2 k^k (l - l^k)`` between ``(uddot_0 -+ j t) / udot_k^2``,
    with ``t`` (:func:`time_from_end`) taken at the iterate too: two rows linear in ``l``
    and ``k`` at each point within ``reach`` of the end, exact at a converged iterate,
    scaled by the largest acceleration the band allows there (the limits' rows are
    relative too, and the elastic slack prices both alike).  At the final end time runs
    backwards, and the bound is the same in ``uddot``.  The band starts ``BAND_FLOOR``
    wide at the end, and a point whose band is wider than twice every acceleration of
    the iterate near the end gets no row (it cannot bind at the next step).

    ``uddot_0`` is read at the end's sample point, where ``l`` and ``k`` are pinned.
    The rows involve ``l`` and ``k`` only, continuous at the nodes, so no one-sided
    samples are needed; it is a shape, not a limit the controller checks, so the dense
    check leaves it out.  Returns None where neither end has such rows (``jerk``
    infinite).
    """
    l, k = lin.l, lin.k
    parts = []
    for end in (0, 1):
        if not np.isfinite(jerk[end]):
            continue
        dist = pts.u if end == 0 else 1.0 - pts.u
        near = np.flatnonzero(dist <= reach[end])
        at_end = near[dist[near] == 0.0]
        if not at_end.size:
            continue
        a0 = float(k[at_end[0]] * np.exp(2.0 * l[at_end[0]]))
        with np.errstate(over="ignore"):
            top = max(abs(a0), float(np.abs(k[near] * np.exp(2.0 * l[near])).max()))
        band = jerk[end] * time_from_end(dist[near], l[near]) + BAND_FLOOR * top
        # (a band wider than twice any acceleration of the iterate there cannot bind next)
        free = ~pts.pinned[near] & (band > 0.0) & (band < 2.0 * (abs(a0) + top))
        p, band = near[free], band[free]
        if not p.size:
            continue
        with np.errstate(over="ignore"):
            to_k = np.exp(-2.0 * np.maximum(l[p], -350.0))  # 1 / udot^2 at the iterate
            dev = (k[p] / to_k - a0) / band  # (uddot - uddot_0) / (j t) at the iterate
        # uddot / udot_k^2 to first order about the iterate: k + 2 k_k (l - l_k)
        slope = 2.0 * k[p]
        base = slope * (l[p] - pts.lc[p]) - pts.kc[p]
        w = 1.0 / ((abs(a0) + band) * to_k)
        mid = a0 * to_k
        parts.append(Rows(p, slope * w, w, (mid + base) * w + band * to_k * w, dev, shape=np.ones(p.size, bool)))
        parts.append(Rows(p.copy(), -slope * w, -w, band * to_k * w - (mid + base) * w, -dev,
                          shape=np.ones(p.size, bool)))
    return Rows.concat(parts) if parts else None


def guess_in_band(param, x: np.ndarray, boundary, reach: np.ndarray, jerk: np.ndarray) -> np.ndarray:
    """The first iterate ``x`` with its path acceleration at the nodes near a moving end
    clipped into the band of :func:`band_rows` (``l`` kept).

    The first guess leaves a moving end with the bang-bang's acceleration, not the given
    one; the order-2 rows linearised there (eq. 30, tangents at the guess's ``|g|``)
    then cannot reach the acceleration the band keeps near the end (a boundary state at
    a limit needs ``J^k`` at that limit), and the first QP has no point.  ``continuous``
    only (``"discontinuous"`` gets no band)."""
    if not param.continuous:
        return x
    n = param.N + 1
    v = x * param.col_scale
    l, k = v[:n].copy(), v[n:].copy()
    for end, (sd, sdd) in enumerate(((boundary[0], boundary[1]), (boundary[2], boundary[3]))):
        if not (sd > 0 and np.isfinite(jerk[end])):
            continue
        dist = param.u if end == 0 else 1.0 - param.u
        near = np.flatnonzero(dist <= reach[end])
        band = jerk[end] * time_from_end(dist[near], l[near])
        with np.errstate(over="ignore"):
            to_k = np.exp(-2.0 * np.maximum(l[near], -350.0))
            k[near] = np.clip(k[near] / to_k, sdd - band, sdd + band) * to_k
    return param.to_x(l, k)


#: Bound of the joint snap ``d^4 q / dt^4`` at a moving end, per unit of the joint's
#: acceleration limit [1/s^2] (:func:`snap_plan`).  A rest ramp leaves rest with none (its
#: path jerk is constant and ``udot = uddot = 0`` there); at this bound the snap moves the
#: acceleration by ``SNAP_RATE a_max t^2 / 2``, 5e-5 of the limit in the first 100 us
#: (``docs/decisions.md``, "A slow moving start's first cell in time").
SNAP_RATE = 1e4


#: Largest factor by which ``udot`` may change over the first cell at that ``k'`` (a ``k'``
#: that brings the motion to a near standstill keeps every limit too).
SNAP_GROWTH = 4.0


class SnapPlan(NamedTuple):
    """The joint snap at a moving end, ``A + B k_far`` per joint (``k_far``: ``k`` at the
    first cell's far node, the cell's one free unknown in ``"continuous"``), its bound
    ``bound`` per joint, and ``k_far`` at the smallest snap the first cell's limits allow
    (``k_guess``, for the first iterate)."""

    A: np.ndarray
    B: np.ndarray
    bound: np.ndarray
    k_guess: float


def first_cell_ratios(path, limits, end: int, sd: float, sdd: float, h: float, kd: np.ndarray,
                      shape_jerk: float = np.inf, fractions: np.ndarray = np.linspace(0.0, 1.0, 17)) -> np.ndarray:
    """Worst limit ratio along the first cell at a moving end, for each slope ``kd`` of its
    ``k`` (``k'``; ``l = l_0 + k_0 d + k' d^2 / 2`` at the distance ``d`` from the end, eq.
    10, time reversed at the final end), with the bound of :func:`leave_like_rest_rows` for
    ``shape_jerk`` as one more ratio.  All slopes at once, each at the distances
    ``fractions`` of ``h``."""
    sign = 1.0 if end == 0 else -1.0
    kd = np.asarray(kd, dtype=float)
    points = len(fractions)
    d = np.tile(h * fractions, len(kd))
    c = np.repeat(kd, points)
    at = np.tile(np.arange(points), len(kd))  # each (slope, distance) pair's distance
    u = (0.0 if end == 0 else 1.0) + sign * h * np.asarray(fractions, dtype=float)
    k0 = sign * sdd / sd**2
    out = np.zeros(len(d))
    with np.errstate(over="ignore", invalid="ignore"):
        l = np.log(sd) + k0 * d + 0.5 * c * d**2
        sdot = np.exp(np.minimum(l, 50.0))
        k = k0 + c * d
        sddot = sign * k * sdot**2  # eq. (17), in the path's direction of time
        sdddot = sdot**3 * (c + 2.0 * k**2)
        for lim in limits:  # (the coefficients at the distances once, for every slope)
            cf = lim.coefficients(path, u)
            cf = cons.Coefficients(*(None if x is None else x[at] for x in (cf.a, cf.b, cf.c, cf.lo, cf.hi, cf.e)))
            out = np.maximum(out, cons.ratios(lim.order, cf, sdot, sddot, sddd=sdddot).max(axis=1))
        if np.isfinite(shape_jerk):
            out = np.maximum(out, k * sdot**1.5 / np.sqrt(2.0 * shape_jerk))
    return out.reshape(len(kd), points).max(axis=1)


def snap_plan(path, limits, end: int, sd: float, sdd: float, h: float,
              shape_jerk: float = np.inf) -> SnapPlan | None:
    """The bound of :func:`snap_rows` at a moving end whose first cell has length ``h``.

    Along ``q(u(t))`` the joint snap is ``q' u'''' + q'' (3 uddot^2 + 4 udot u''') + 6 q'''
    udot^2 uddot + q'''' udot^4`` (eq. 2 differentiated twice more), with the path jerk
    ``u''' = udot^3 (k' + 2 k^2)`` and the path snap ``u'''' = udot^4 k (7 k' + 6 k^2)``
    within a cell, ``k' = (k_far - k_0) / h``.  At the end ``udot``, ``uddot`` and ``k_0``
    are pinned, so the snap there is affine in the first cell's free ``k_far``: exact rows,
    no linearisation.  A first cell whose jerk follows ``udot^3`` as ``udot`` grows
    (:data:`jointtime.scp.grid.FIRST_CELL_TIME`) leaves a slow moving end with a large snap
    (about ``3 j uddot_0 / udot_0`` of path snap, ``4 q'' udot j`` more from a path whose
    ``q'`` nearly vanishes); without a bound the SCP takes any ``k_far`` its limits allow.

    The bound is :data:`SNAP_RATE` times each joint's acceleration limit.  It applies
    where some ``k'`` meets it and keeps the first cell's limits (:func:`first_cell_ratios`,
    with ``udot`` within :data:`SNAP_GROWTH` of its end value): the ``k'`` of the smallest
    snap (a min-max over the joints, convex and piecewise linear in ``k'``) or one of nine
    across the interval that meets the bound; the first iterate starts there
    (:func:`guess_in_snap`).  Elsewhere the limits make the state leave with more snap,
    and rows the first cell cannot meet only cost the SCP its retry without them: None.
    ``q''''`` is a difference of ``q'''`` over ``1e-3 h``.  None too without a joint
    acceleration limit."""
    sign = 1.0 if end == 0 else -1.0
    u0 = 0.0 if end == 0 else 1.0
    d1, d2, d3 = (sign**n * path(np.array([u0]), n)[0] for n in (1, 2, 3))
    delta = 1e-3 * h
    d4 = (sign**3 * path(np.array([u0 + sign * delta]), 3)[0] - d3) / delta
    a0 = sign * sdd  # time reversed at the final end
    k0 = a0 / sd**2
    amax = next((np.asarray(lim.amax, float) for lim in limits if getattr(lim, "name", None) == "acceleration"),
                None)
    if amax is None or not np.isfinite(amax).any():
        return None
    # (a joint without an acceleration limit gets no row)
    amax = np.where(np.isfinite(amax), amax, np.inf)

    def snap(kd):
        jerk = sd**3 * (kd + 2.0 * k0**2)
        path_snap = sd**4 * k0 * (7.0 * kd + 6.0 * k0**2)
        return d1 * path_snap + d2 * (4.0 * sd * jerk + 3.0 * a0**2) + 6.0 * d3 * sd**2 * a0 + d4 * sd**4

    bounded = np.isfinite(amax)
    target = SNAP_RATE * amax[bounded]
    a = snap(0.0)[bounded] / target
    b = snap(1.0)[bounded] / target - a  # per unit of k'

    # max_j |a_j + b_j k'| is convex and piecewise linear: its minimum is where two of its
    # lines cross (or one is zero); the rows apply where it can be at most 1
    i, j = np.triu_indices(len(a), 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        cand = np.concatenate([-a / b] + [(s * a[j] - a[i]) / (b[i] - s * b[j]) for s in (1.0, -1.0)])
        cand = cand[np.isfinite(cand)]
        if not cand.size:
            return None
        worst = np.abs(a[None, :] + b[None, :] * cand[:, None]).max(axis=1)
        if worst.min() > 1.0 or not (b != 0).any():
            return None
        edges = np.array([(-1.0 - a) / b, (1.0 - a) / b])[:, b != 0]
    lo, hi = edges.min(axis=0).max(), edges.max(axis=0).min()
    kd = np.r_[cand[np.argmin(worst)], np.linspace(lo, hi, 9)]
    # the first cell's limits along it, and udot within SNAP_GROWTH of its end value
    ok = (np.abs(k0 * h + 0.5 * kd * h**2) <= np.log(SNAP_GROWTH)) \
        & (first_cell_ratios(path, limits, end, sd, sdd, h, kd, shape_jerk) <= 1.0)
    if not ok.any():
        return None
    kd = kd[ok][np.argmin(np.abs(a[None, :] + b[None, :] * kd[ok][:, None]).max(axis=1))]
    # in k_far: k' = (k_far - k_0) / h; at the final end k_far is minus the reversed path's
    A, B = target * (a - b * k0 / h), target * b / h
    k_far = k0 + kd * h
    return SnapPlan(A, B if end == 0 else -B, target, k_far if end == 0 else -k_far)


def snap_rows(pts: Points, lin: Linearisation, plans) -> Rows | None:
    """Rows ``|A + B k_far| <= bound`` (:class:`SnapPlan`, relative to the bound) at the far
    node of each moving end's first cell, ``plans`` one per end (None: none there).  A
    shape, not a limit; exact in ``k``, so linear at any iterate."""
    parts = []
    for end, plan in enumerate(plans):
        if plan is None:
            continue
        node = np.flatnonzero((pts.seg == (1 if end == 0 else pts.seg.max())) & (pts.tau == 0.0))
        if not node.size:
            continue
        p = int(node[0])
        a, b = plan.A / plan.bound, plan.B / plan.bound
        m = len(a)
        value = a + b * lin.k[p]
        idx = np.full(m, p)
        parts.append(Rows(idx, np.zeros(m), b, 1.0 - a - b * pts.kc[p], value, shape=np.ones(m, bool)))
        parts.append(Rows(idx.copy(), np.zeros(m), -b, 1.0 + a + b * pts.kc[p], -value, shape=np.ones(m, bool)))
    return Rows.concat(parts) if parts else None


def guess_in_snap(param, x: np.ndarray, plans) -> np.ndarray:
    """The first iterate ``x`` with ``k`` at each first cell's far node at the plan's
    ``k_guess`` (:class:`SnapPlan`; ``l`` kept): the order-3 rows, linearised within the
    iterate's last step in ``k``, reach a far-off ``k_far`` only over many iterations."""
    if all(p is None for p in plans):
        return x
    n = param.N + 1
    v = x * param.col_scale
    l, k = v[:n].copy(), v[n:].copy()
    for end, plan in enumerate(plans):
        if plan is not None:
            k[1 if end == 0 else n - 2] = plan.k_guess
    return param.to_x(l, k)
