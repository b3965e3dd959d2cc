"""The grid: end cells, rest ramps, sample points and their maps, the time quadrature.

The SCP works on the unit path (:class:`UnitPath`, ``u`` in [0, 1]).  Its grid
(:func:`plan_ends`, then :func:`jointtime.scaling.make_grid`) is uniform inside and
graded towards a resting end, whose first cell is the rest ramp; at a moving end the
first cell is as long as the boundary state stays admissible.  What depends on the
grid alone (the parametrization, its equalities, the time quadrature and its Gram
pattern, the first sample points and their maps) is :class:`GridData`, kept in a
small cache shared by every problem on one grid (:func:`grid_data`).
"""

from __future__ import annotations

import collections
import functools
import threading
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from .. import constraints as cons
from ..rows import RowPattern, SampleMaps, csc, empty_csr, sorted_unique
from ..scaling import EXP, RAMP_END, RAMP_START, ExponentialProfile, Parametrization, make_grid
from . import shape
from .options import Boundary, Options


def corner_blends(path) -> tuple:
    """``(centre, half_width)`` in ``path``'s parameter of each of its corner blends
    (:meth:`jointtime.JointPath.from_waypoints` with ``max_deviation``; straight-on corners,
    which are not blended, left out); ``()`` for any other path.  A blend is centred on its
    interior waypoint, which such a path's parameter, the polyline's chord length, places
    at the lengths of the segments before it."""
    radii = getattr(path, "corner_radii", None)
    if radii is None:
        return ()
    W = np.asarray(path.waypoints, dtype=float)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(W, axis=0), axis=1))]
    return tuple((float(c), float(r)) for c, r in zip(s[1:-1], radii) if r > 0)


class UnitPath:
    """``path`` reparametrised to ``v = (u - u0) / L`` in [0, 1].

    The SCP works on this so that its numbers (``k ~ 1 / cell length``, ``log
    udot``) look alike for a 1e-6 rad and a 40 rad motion; ``l`` shifts by
    ``log L`` and ``k`` scales by ``L`` (see :func:`to_path_units`).
    """

    interval = (0.0, 1.0)
    length = 1.0

    def __init__(self, path):
        self.base = path
        self.u0, self.L = path.interval[0], path.length
        self.dof = path.dof
        self.knots_u = (np.asarray(path.knots_u, dtype=float) - self.u0) / self.L
        self.blends = tuple(((c - self.u0) / self.L, r / self.L) for c, r in corner_blends(path))

    def __call__(self, v, order: int = 0) -> np.ndarray:
        return self.base(self.u0 + self.L * np.asarray(v, dtype=float), order) * self.L**order

    def velocity_acceleration(self, v) -> tuple[np.ndarray, np.ndarray]:
        """``(self(v, 1), self(v, 2))`` (one evaluation where the base path has one)."""
        both = getattr(self.base, "velocity_acceleration", None)
        if both is None:
            return self(v, 1), self(v, 2)
        q1, q2 = both(self.u0 + self.L * np.asarray(v, dtype=float))
        return q1 * self.L**1, q2 * self.L**2


def to_path_units(p: ExponentialProfile, unit: UnitPath, shift: float = 0.0) -> ExponentialProfile:
    """The profile in the original path parameter (``l + log L``, ``k / L``), ``l`` shifted by ``shift``."""
    L = unit.L
    return ExponentialProfile(unit.u0 + L * p.u, p.kind, p.la + np.log(L) + shift, p.ka / L, p.kb / L, p.beta,
                              L * p.h)


#: Longest jerk-limited rest ramp (of the path): a jerk-limited rest-to-rest motion along a
#: line reverses its jerk within 1/12 of the path from each end (the double S: the first
#: jerk phase covers ``J T^3 / 6`` of at least ``2 J T^3``)
RAMP_CAP = 1.0 / 12.0

#: Share of that first jerk phase the rest ramp covers.  The ramp holds one constant path
#: jerk, that of the limits at the resting end; along a curved path the jerk the limits
#: allow changes within the phase (``q''`` and ``q'''`` enter it), and a ramp over the whole
#: phase stays below the limit over most of it.  Graded cells take over from half of it
#: (``docs/decisions.md``, "Jerk-limited rest ramps").
RAMP_SHARE = 0.5

#: First cell after a jerk-limited rest ramp, relative to the ramp's length.  Beyond the
#: ramp the motion keeps (or reverses) its constant path jerk ``udot^3 (k' + 2 k^2)`` while
#: ``k ~ 1 / dist``; a cell's linear ``k`` follows ``2 k^2`` only over a small fraction of
#: the distance, so the cells after the ramp start small and grow by ``grading`` up to the
#: uniform length (``docs/decisions.md``, "Jerk-limited rest ramps").
AFTER_JERK_RAMP = 0.05

#: A moving end gets no band (:func:`jointtime.scp.shape.band_rows`) where its limits need
#: more than this many times the rest ramp's path jerk to leave the boundary state
#: (:func:`drift_jerk`): a path whose ``q'`` vanishes at the end (a joint state nearly at
#: rest, ``docs/replanning.md``) moves its joints' accelerations through ``q''`` alone.
BAND_DRIFT_MAX = 10.0

#: A braking moving end's band gets at least this many times the path jerk below which it
#: would stop the motion (:func:`stop_jerk`): ``udot`` then falls to at most half its
#: boundary value within the band.
BAND_STOP_MARGIN = 2.0


class Ends(NamedTuple):
    """How the grid meets the two ends (start, end), each a shape (2,) array.

    ``ramps``: the rest ramp's length (at a resting end) or the reach of the
    leave-like-rest rows (at a moving end); ``path_jerk``: the path jerk the order-3
    limits allow there (``inf`` without them), lowered to ``shape_jerk`` at a moving
    end; ``shape_jerk``: the path jerk of :func:`jointtime.scp.shape.leave_like_rest_rows`
    (``inf`` where it does not apply); ``grid``: the grid's nodes; ``band_jerk`` and
    ``band_reach``: the path jerk and the reach of :func:`jointtime.scp.shape.band_rows`
    (``inf`` and the ramp where it does not apply); ``snap``: the bound of
    :func:`jointtime.scp.shape.snap_rows` at each end (None where it does not apply).
    """

    ramps: np.ndarray
    path_jerk: np.ndarray
    shape_jerk: np.ndarray
    grid: np.ndarray
    band_jerk: np.ndarray = np.full(2, np.inf)
    band_reach: np.ndarray = np.zeros(2)
    snap: tuple = (None, None)


def ramp_jerk(ramp: np.ndarray, alpha: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Path jerk of a rest ramp of length ``ramp`` that ends at the path acceleration
    ``alpha`` or at the speed ``speed``, whichever comes first.

    ``udot = v (d / ramp)^(2/3)`` takes ``t = 3 ramp / v`` over the ramp, so its jerk
    is ``j = 2 v / t^2 = 2 v^3 / (9 ramp^2)``, and its acceleration at the inner end
    is ``2 v^2 / (3 ramp)``, so ``v^2 <= 1.5 alpha ramp``."""
    with np.errstate(invalid="ignore"):
        v = np.minimum(np.sqrt(1.5 * alpha * ramp), speed)
        return 2.0 * v**3 / (9.0 * ramp**2)


def ramp_lengths(limits, cfs, opts: Options, jerk: bool, alpha: np.ndarray,
                 s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Length of the rest ramp at each end: ``ramp_fraction``, or as far as the first jerk
    phase of a jerk-limited start goes; and that path jerk ``j`` (``inf`` without jerk limits).

    The ramp has constant path jerk ``j`` (``udot ~ dist^(2/3)``), which is exactly
    how a jerk-limited motion leaves rest, with ``j`` the path jerk the order-3 limits
    allow at the standstill (``bound / |a|``).  Along a line the time-optimal start
    (the double S) keeps ``+j`` until the path acceleration reaches ``alpha`` (the
    order-2 limits: at ``dist = alpha^3 / (6 j^2)``) or, if the speed limit ``s``
    (order 1) comes first, until half of it (at ``dist = s^(3/2) / (6 sqrt(j))``: the
    acceleration then falls with ``-j`` over the second half), and within
    :data:`RAMP_CAP` of the path; the ramp covers :data:`RAMP_SHARE` of it.  A ramp
    shorter than ``ramp_fraction`` is not used: jerk limits that do not bind leave the
    profile as it is without them.

    ``cfs``: every limit's coefficients at the two ends; ``alpha`` and ``s``: the path
    acceleration from rest and the order-1 speed cap there.
    """
    if not jerk:
        return np.full(2, opts.ramp_fraction), np.full(2, np.inf)
    j = cons.smallest(limits, cfs, "rate_cap", orders=(3,))
    with np.errstate(divide="ignore", invalid="ignore"):
        reach = RAMP_SHARE * np.minimum(alpha**3 / (6.0 * j**2), s**1.5 / (6.0 * np.sqrt(j)))
    reach = np.where(np.isfinite(reach), reach, 0.0)
    return np.clip(reach, opts.ramp_fraction, RAMP_CAP), j


def frozen_ratios(path, limits, end: int, sd: float, sdd: float, dist: np.ndarray) -> np.ndarray:
    """The largest order-1 and -2 limit ratio of the frozen boundary state ``udot = sd exp(k d)``
    (``k = sdd / sd^2``) at the distances ``dist`` from a moving end."""
    sign = 1.0 if end == 0 else -1.0
    u = (0.0 if end == 0 else 1.0) + sign * dist
    k = sdd / sd**2
    sdot = sd * np.exp(np.minimum(sign * k * dist, 50.0))
    ratio = np.zeros(len(dist))
    for lim in limits:
        if cons.order_of(lim).state_bounded:
            r = cons.ratios(lim.order, lim.coefficients(path, u), sdot, k * sdot**2)
            ratio = np.maximum(ratio, r.max(axis=1))
    return ratio


def frozen_length(path, limits, end: int, sd: float, sdd: float, h: float) -> float:
    """How far from a moving end the frozen boundary state keeps the limits with margin.

    In the first cell at a moving end ``l`` and ``k`` of the end node are pinned
    (``k = sdd / sd^2``); in ``"discontinuous"`` the whole cell is then fixed, and
    in ``"continuous"`` only ``k`` at the cell's other node is free, so the profile
    there is the frozen state ``udot = sd exp(k d)`` (``d`` into the path) up to
    second order.  Where the limits tighten along the path (a velocity cap that
    drops, curvature that grows, a start at the cap accelerating towards it) a cell
    longer than the distance over which that frozen state stays admissible has no
    feasible profile, although motions exist.  Returns the longest ``h 2^-j``
    (``j <= 40``) over which every limit ratio the state fixes (orders 1 and 2) stays
    below ``r_0 + (1 - r_0) / 2``, ``r_0`` its value at the end: half the headroom
    left for the free unknowns.
    """
    d = h * 2.0 ** -np.arange(41.0)[::-1]  # increasing
    dist = np.sort(np.r_[d, 0.5 * (d[:-1] + d[1:]), 0.0])
    ratio = frozen_ratios(path, limits, end, sd, sdd, dist)
    worst = np.maximum.accumulate(ratio)
    ok = worst <= ratio[0] + 0.5 * (1.0 - ratio[0])
    good = d[ok[np.searchsorted(dist, d)]]
    return float(good.max()) if good.size else float(d[0])


#: Largest growth of the speed caps (orders 1 and 2) over the first cell at a moving end
#: (:func:`cap_length`).
CAP_GROWTH = 2.0

#: Share of ``udot^2`` at a moving end that its first cell may give up where no band
#: (:func:`jointtime.scp.shape.band_rows`) bounds how fast the acceleration leaves its given
#: value (:func:`plan_ends`, ``end_cell``): the cell's linear ``k`` leaves the pinned
#: boundary acceleration over the whole cell, which costs a start that must brake (or
#: accelerate) at once about ``alpha h`` of ``udot^2`` (``docs/decisions.md``, "The first
#: cell at a moving end without a band").
FIRST_CELL_LOSS = 1e-4
#: Largest limit ratio of a boundary state that gets that first cell (:func:`plan_ends`).
FREE_STATE = 0.5

#: Shortest time [s] the first cell at a moving end lasts (:func:`leave_length`,
#: :func:`plan_ends`): a controller's period (1 kHz).  Within one cell ``l`` is one quadratic
#: in ``u`` (eq. 10), so the motion is smooth there; at a node its path jerk ``udot^3 (k' +
#: 2 k^2)`` steps with ``k'``.  Cells of microseconds at a slow moving end step the jerk
#: every few microseconds, and the acceleration then changes faster than positions sampled at
#: a controller's rate, or resolved in double precision, can tell from a jump
#: (``docs/decisions.md``, "A slow moving start's first cell in time").
FIRST_CELL_TIME = 1e-3


def cap_length(path, limits, end: int, h: float) -> float:
    """How far from a moving end the speed caps stay within ``CAP_GROWTH`` of their value at the end.

    A cell carries one smooth piece of ``l = log udot``; where the caps the order-1 and
    -2 limits set on ``udot`` grow steeply from the end (a path whose tangent nearly
    vanishes there, :func:`jointtime.replan.start_jet`'s *slow* jet: ``q'' udot^2`` caps
    ``udot`` at the end, and ``q'`` grows within a fraction of a uniform cell), a cell
    spanning that growth keeps the motion near the end's cap over all of it, and the SCP
    crawls through it.  Returns the longest ``h 2^-j`` (``j <= 40``) over which the caps
    (their minimum, in ``log``) rise by at most ``log CAP_GROWTH`` above the end's."""
    d = h * 2.0 ** -np.arange(41.0)[::-1]  # increasing
    u = np.r_[0.0, d] if end == 0 else 1.0 - np.r_[0.0, d]
    cfs = [lim.coefficients(path, u) for lim in limits]
    caps = cons.smallest(limits, cfs, "speed_cap", orders=(1, 2))
    if not np.isfinite(caps[0]):
        return h
    ok = np.maximum.accumulate(caps[1:]) <= caps[0] + np.log(CAP_GROWTH)
    return float(d[ok].max()) if ok.any() else float(d[0])


def drift_jerk(path, limits, end: int, sd: float, sdd: float, alpha: float) -> float:
    """Path jerk the order-2 limits need at a moving end for the band of
    :func:`jointtime.scp.shape.band_rows` to leave a motion.

    At constant ``uddot`` a limited quantity ``v = a uddot + b udot^2 + c`` (order 2)
    drifts as the path goes on, at ``dv/dt`` (the path's next derivatives enter).  Held
    at its bound it must be countered by the path jerk, ``|a| j >= |dv/dt|``; farther
    from it the headroom ``H`` towards the drift serves for the time ``t_r = 2 (|uddot_0|
    + alpha) / j`` the rows last (:func:`shape_reach`): ``j (|a| + H / (2 (|uddot_0| +
    alpha))) >= |dv/dt|``.  The largest such ``j`` over the limits' rows, from ``dv/dt``
    by a one-sided difference over ``delta`` along the frozen state.  It tends to 0 with
    ``udot_0``, so a slowly moving end keeps the rest ramp's path jerk."""
    delta = 1e-6 if sdd == 0 else min(1e-6, 0.25 * sd**2 / abs(sdd))
    sign = 1.0 if end == 0 else -1.0
    u = np.array([0.0, sign * delta]) + (0.0 if end == 0 else 1.0)
    sdot = np.sqrt(np.array([sd**2, sd**2 + sign * 2.0 * sdd * delta]))
    span = (2.0 * (abs(sdd) + alpha)) if np.isfinite(alpha) else np.inf
    j = 0.0
    for lim in limits:
        if cons.order_of(lim).state_bounded and lim.order == 2:
            cf = lim.coefficients(path, u)
            v = cons.values(2, cf, sdot, np.full(2, sdd))
            a = cons.values(2, cf, sdot, np.full(2, sdd + 1.0))[0] - v[0]
            rate = (v[1] - v[0]) * sign * sd / delta  # dv/dt (time runs backwards at the final end)
            head = np.where(rate > 0, cf.hi[0] - v[0], v[0] - cf.lo[0])
            with np.errstate(divide="ignore", invalid="ignore"):
                need = np.abs(rate) / (np.abs(a) + np.maximum(head, 0.0) / span)
            need = need[np.isfinite(need)]
            if need.size:
                j = max(j, float(need.max()))
    return j


def stop_jerk(sd: np.ndarray, sdd: np.ndarray) -> np.ndarray:
    """Path jerk below which a braking end's band (:func:`jointtime.scp.shape.band_rows`)
    admits only motions that stop: ``uddot_0^2 / (2 udot_0)`` where ``uddot_0 < 0``, else 0.

    Within the band ``uddot <= uddot_0 + j t``, so ``udot(t) <= udot_0 + uddot_0 t + j t^2 / 2``,
    whose minimum over ``t`` is ``udot_0 - uddot_0^2 / (2 j)``: positive only for ``j`` above
    this bound.  The law ``udot = p exp(...)`` never stops, so a band below it has no motion
    at all.  ``sdd`` in the end's direction of time (``-uddot_f`` at the final end)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where((sdd < 0) & (sd > 0), sdd**2 / (2.0 * np.where(sd > 0, sd, 1.0)), 0.0)


def shape_reach(ramps: np.ndarray, j: np.ndarray, alpha: np.ndarray, sd: np.ndarray, sdd: np.ndarray) -> np.ndarray:
    """How far from a moving end the rows of :func:`jointtime.scp.shape.band_rows` can bind.

    They bound ``|uddot - uddot_0|`` by ``j t``; the acceleration a motion can want
    differs from ``uddot_0`` by at most ``|uddot_0| + alpha`` (``alpha`` the path
    acceleration the limits allow at the end, doubled for a path whose limits widen
    along it), reached at ``t_r = 2 (|uddot_0| + alpha) / j``.  Within ``t_r`` the speed
    stays below ``udot_0 + |uddot_0| t_r + j t_r^2 / 2``, which bounds the distance;
    never less than the rest ramp's ``ramps``, never more than half the path."""
    with np.errstate(invalid="ignore", divide="ignore"):
        t_r = 2.0 * (np.abs(sdd) + np.where(np.isfinite(alpha), alpha, 0.0)) / j
        reach = t_r * (sd + np.abs(sdd) * t_r + 0.5 * j * t_r**2)
    return np.clip(np.where(np.isfinite(reach), reach, 0.5), ramps, 0.5)


#: Slopes ``k' h^2`` of the first cell's ``k`` that :func:`first_cell_admits` tries (both signs, and 0).
FIRST_CELL_SLOPES = 10.0 ** np.arange(-3.0, 3.5, 0.5)
#: Where in the first cell (fractions of its length) :func:`first_cell_admits` looks: evenly,
#: and halving towards the end, where the frozen state leaves its limits first.
FIRST_CELL_SAMPLES = np.unique(np.r_[np.linspace(0.0, 1.0, 17), 2.0 ** -np.arange(5.0, 41.0)])


def first_cell_admits(path, limits, end: int, sd: float, sdd: float, h: float) -> bool:
    """Some slope ``k'`` of ``k`` keeps the limits along a first cell of length ``h`` at a
    moving end (:func:`jointtime.scp.shape.first_cell_ratios`, ``k'`` among
    :data:`FIRST_CELL_SLOPES` over ``h^2``).

    In ``"continuous"`` the cell's ``l`` is one quadratic from the pinned ``l_0, k_0``
    (eq. 10) with the far node's ``k`` free: a boundary state that must leave its frozen
    continuation steeply (a start accelerating hard just below its speed cap, which it must
    stop accelerating before it reaches) may find no such quadratic over a long cell, and
    the SCP then finds no feasible iterate although motions exist.  A slope that keeps
    the limits only by bringing the motion near a standstill within the cell does not
    count: ``udot`` stays within :data:`jointtime.scp.shape.SNAP_GROWTH` of its end value."""
    kd = np.r_[0.0, FIRST_CELL_SLOPES, -FIRST_CELL_SLOPES] / h**2
    d = h * FIRST_CELL_SAMPLES
    k0 = (sdd if end == 0 else -sdd) / sd**2
    change = np.abs(k0 * d[None, :] + 0.5 * kd[:, None] * d[None, :] ** 2).max(axis=1)  # |l - l_0|
    held = shape.first_cell_ratios(path, limits, end, sd, sdd, h, kd, fractions=FIRST_CELL_SAMPLES) <= 1.0
    return bool((held & (change <= np.log(shape.SNAP_GROWTH))).any())


def leave_length(sd: float, sdd: float, T: float) -> float:
    """Distance [of the path] the boundary state ``udot = sd``, ``uddot = sdd`` covers in the
    time ``T`` at constant path acceleration, up to its stop where it brakes: ``sd T + sdd T^2 / 2``.
    (At a final end, the time-reversed motion's: ``sdd = -uddot_f``.)"""
    if sdd < 0.0 and sd + sdd * T < 0.0:
        return sd**2 / (2.0 * -sdd)
    return sd * T + 0.5 * sdd * T**2


REST_GRID_CACHE_SIZE = 16  # rest-to-rest grids kept (:func:`rest_grid`), of at most GRID_CACHE_CELLS cells


def _rest_grid(segments, ramp_fraction, grading, blends=()) -> np.ndarray:
    ramps = np.full(2, ramp_fraction)  # (make_grid's arguments as plan_ends passes them)
    grid = make_grid(0.0, 1.0, segments, (ramps[0], ramps[1]), grading, ramp=ramp_fraction, after_ramp=(None, None),
                     blends=blends)
    grid.flags.writeable = False
    return grid


@functools.lru_cache(maxsize=REST_GRID_CACHE_SIZE)
def _cached_rest_grid(segments, ramp_fraction, grading, types) -> np.ndarray:
    return _rest_grid(segments, ramp_fraction, grading)


def rest_grid(segments: int, ramp_fraction: float, grading: float, blends: tuple = ()) -> np.ndarray:
    """The grid of a motion from rest to rest without jerk limits (read-only), from a small cache.

    There :func:`plan_ends` asks :func:`jointtime.scaling.make_grid` for the rest ramp's
    ``ramp_fraction`` at both ends and nothing else of the path or the limits, so the grid
    is a function of these three options; the cache's key is their values and their types
    (``make_grid`` computes with the types it is given).  Grids of more than
    :data:`GRID_CACHE_CELLS` uniform cells are not kept (as in :func:`grid_data`), nor grids
    refined around a path's corner ``blends`` (:func:`corner_blends`), which are its own."""
    if segments > GRID_CACHE_CELLS or blends:
        return _rest_grid(segments, ramp_fraction, grading, blends)
    return _cached_rest_grid(segments, ramp_fraction, grading, (type(segments), type(ramp_fraction), type(grading)))


def plan_ends(path, limits, method: str, opts: Options, boundary: Boundary, jerk: bool,
              band: bool = True) -> Ends:
    """The ends' ramps and path jerks, and the grid (see :class:`Ends`).

    ``path``: the unit path (its evaluations shared by the limits); ``jerk``: order-3
    limits present; ``band``: the SCP imposes the moving ends' band where one is planned
    (``False``: the run without it, :func:`jointtime.scp.loop.solve`; ``band_jerk`` is
    still planned, for the first guess's shape).  A moving end leaves like a resting one:
    within the ramp's length, no faster than the ramp's path jerk allows
    (:func:`jointtime.scp.shape.leave_like_rest_rows`), the first guess too.
    """
    sd0, sdd0, sdf, sddf = boundary
    moving = boundary.moving
    if not (jerk or moving.any()):  # from rest to rest without jerk limits: the options (and blends) alone
        ramps = np.full(2, opts.ramp_fraction)
        grid = rest_grid(opts.segments, opts.ramp_fraction, opts.grading, getattr(path, "blends", ()))
        return Ends(ramps, np.full(2, np.inf), np.full(2, np.inf), grid, np.full(2, np.inf), ramps.copy())
    ends = np.array([0.0, 1.0])
    cfs_ends = [lim.coefficients(path, ends) for lim in limits]
    alpha_ends = cons.smallest(limits, cfs_ends, "rate_cap", orders=(2,))
    speed_ends = np.exp(cons.smallest(limits, cfs_ends, "speed_cap", orders=(1,)))
    ramps, path_jerk = ramp_lengths(limits, cfs_ends, opts, jerk, alpha_ends, speed_ends)
    shape_jerk = np.full(2, np.inf)
    band_jerk, band_reach = np.full(2, np.inf), ramps.copy()
    if method == "continuous" and moving.any():
        jk = np.minimum(ramp_jerk(ramps, alpha_ends, speed_ends), path_jerk)
        # the band (scp.shape.band_rows): the rest ramp's path jerk, or what the limits need
        # to leave the boundary state, or what a braking end needs not to stop; none where
        # they need far more (the acceleration must then leave its given value steeply
        # whatever the solver does)
        drift = np.array([drift_jerk(path, limits, e, sd, sdd, alpha_ends[e]) if sd > 0 else 0.0
                          for e, (sd, sdd) in enumerate(((sd0, sdd0), (sdf, sddf)))])
        need = np.maximum(drift, BAND_STOP_MARGIN * stop_jerk(np.array([sd0, sdf]), np.array([sdd0, -sddf])))
        band_jerk = np.where(moving & np.isfinite(jk) & (need <= BAND_DRIFT_MAX * jk), np.maximum(jk, need), np.inf)
        band_reach = np.where(np.isfinite(band_jerk), shape_reach(ramps, band_jerk, alpha_ends, np.array([sd0, sdf]),
                                                                  np.array([sdd0, sddf])), ramps)
        # (a boundary acceleration above the bound at the boundary speed raises it there)
        given = np.maximum([sdd0, -sddf], 0.0) ** 2 / (2.0 * np.maximum([sd0, sdf], 1e-300))
        jk = np.where(np.isfinite(jk), np.maximum(jk, given), jk)
        shape_jerk = np.where(moving, jk, np.inf)
        path_jerk = np.minimum(path_jerk, shape_jerk)

    def end_cell(end, sd, sdd, alpha, ramp):
        """The first cell at an end: the rest ramp, or at a moving end the distance over
        which the boundary state stays admissible and the speed changes by a bounded
        factor.  From ``udot = sd`` with the path acceleration ``alpha`` the joint limits
        allow, ``udot^2`` changes by ``sd^2`` over ``sd^2 / (2 alpha)``; with ``k =
        uddot / udot^2`` pinned by the boundary acceleration, ``udot`` changes by
        ``e^(k h)`` over ``h``; and the frozen boundary state keeps the limits only over
        :func:`frozen_length`; and the speed caps grow by at most ``CAP_GROWTH`` over it
        (:func:`cap_length`).  All but the last tend to 0 with ``sd``, so a slowly moving
        end gets the grid of a resting one and more.

        Where no band binds the end (none planned, or the run without it), nothing but
        this cell bounds how fast the acceleration leaves its given value: ``k`` is linear
        across the cell ("continuous"; constant, "discontinuous"), so a start that must
        leave its acceleration at once (brake for a corner just within reach) has on average
        about half the acceleration it needs over the cell and gives up ``~alpha h`` of
        ``udot^2``.  The cell then
        gives up at most :data:`FIRST_CELL_LOSS` of ``sd^2``: ``h <= FIRST_CELL_LOSS
        sd^2 / alpha``, where the end is fast (``sd^2 / (2 alpha)`` beyond a uniform cell:
        a slower end's first cell is already of its own speed-change scale, and the
        bound would take it to rounding) and its state uses at most :data:`FREE_STATE`
        of every limit (:func:`frozen_ratios`; a state nearer its limits must leave them
        through ``l`` too, which takes distance).

        Apart from that case these lengths give a slow end, and an end whose state leaves
        its limits soon (:func:`frozen_length`), cells of microseconds, and the path jerk
        steps at each of their nodes; the first cell there lasts at least
        :data:`FIRST_CELL_TIME` instead (:func:`leave_length`), one smooth piece of the
        profile, unless the frozen state's ``udot`` grows by more than :data:`CAP_GROWTH`
        over that distance (a boundary acceleration far beyond the speed's scale, which one
        quadratic ``l`` cannot follow), and at most a uniform cell.  Its far node's ``k``
        stays free, which sets the path jerk the cell leaves with and its ``l''`` (eq. 10):
        the frozen state is the cell's profile to first order only.  Where
        :data:`FIRST_CELL_LOSS` applies that freedom is what the bound keeps short, and the
        first cell stays as it is."""
        if sd == 0:
            return ramp
        h_uniform = 1.0 / opts.segments
        scale = sd**2 / (2.0 * alpha) if np.isfinite(alpha) else 0.0
        cands = [scale] if np.isfinite(alpha) else []
        k = abs(sdd) / sd**2
        if k > 0:
            cands.append(0.05 / k)
        cands.append(frozen_length(path, limits, end, sd, sdd, h_uniform))
        cands.append(cap_length(path, limits, end, h_uniform))
        if scale > h_uniform and not (band and np.isfinite(band_jerk[end])) \
                and frozen_ratios(path, limits, end, sd, sdd, np.zeros(1))[0] <= FREE_STATE:
            return min(*cands, FIRST_CELL_LOSS * sd**2 / alpha)
        if method != "continuous":
            return min(cands)
        leave = leave_length(sd, sdd if end == 0 else -sdd, FIRST_CELL_TIME)
        if k > 0:  # (the frozen state's udot = sd e^(k d) grows by at most CAP_GROWTH over it)
            leave = min(leave, np.log(CAP_GROWTH) / k)
        h, shortest = max(min(cands), min(leave, h_uniform)), min(cands)
        while h > shortest and not first_cell_admits(path, limits, end, sd, sdd, h):
            h = max(0.5 * h, shortest)
        return h

    # a jerk-limited rest ramp ends where the motion still keeps its constant path jerk
    # (udot ~ dist^(2/3), k ~ 1 / dist): the cells after it start at AFTER_JERK_RAMP of
    # its length (see that constant)
    after = tuple(AFTER_JERK_RAMP if jerk and sd == 0 and r > opts.ramp_fraction else None
                  for sd, r in ((sd0, ramps[0]), (sdf, ramps[1])))
    grid = make_grid(0.0, 1.0, opts.segments, (end_cell(0, sd0, sdd0, alpha_ends[0], ramps[0]),
                                               end_cell(1, sdf, sddf, alpha_ends[1], ramps[1])),
                     opts.grading, ramp=opts.ramp_fraction, after_ramp=after,
                     blends=getattr(path, "blends", ()))
    # the joint snap a moving end leaves with (scp.shape.snap_rows): a shape like the band,
    # imposed with it
    first = (grid[1] - grid[0], grid[-1] - grid[-2])
    snap = tuple(shape.snap_plan(path, limits, e, sd, sdd, first[e], shape_jerk[e])
                 if method == "continuous" and band and 0 < sd else None
                 for e, (sd, sdd) in enumerate(((sd0, sdd0), (sdf, sddf))))
    return Ends(ramps, path_jerk, shape_jerk, grid, band_jerk, band_reach, snap)


def sample_maps(param: Parametrization, seg: np.ndarray, tau: np.ndarray, jerk: bool) -> SampleMaps:
    """The affine maps from ``x`` to ``l``, ``k`` and ``k'`` at the points ``(seg, tau)``."""
    L, lc, K, kc = param.maps(seg, tau)
    if jerk:
        D, dc = param.slope_map(seg, tau)
    else:  # k' = dk/du enters the order-3 rows only
        D, dc = empty_csr((len(seg), param.nx)), np.zeros(len(seg))
    return SampleMaps(L, lc, K, kc, D, dc)


def initial_samples(p: Parametrization, n: int, jerk: bool) -> tuple[np.ndarray, np.ndarray]:
    """Sample points ``(seg, tau)``, cell by cell: the start node and ``n`` (``interior_points``)
    evenly spaced inside each exponential cell (the end node too where the next cell is
    not one, without continuity, or with jerk limits), distances 1 .. 0.01 of a ramp
    from its resting end."""
    cells = np.arange(p.N)
    exp = p.kind == EXP
    nxt_exp = np.r_[exp[1:], False]
    # a node's sample serves both cells where the limited quantity is continuous
    # there; it is not where k jumps ("discontinuous") or k' jumps (jerk, order 3:
    # the jerk has a one-sided value at each end of every cell)
    one_sided = not p.continuous or jerk
    ends = exp & (True if one_sided else ~nxt_exp)
    d = np.array([1.0, 0.75, 0.5, 0.25, 0.1, 0.01])  # ramps: 0 itself is trivially feasible
    groups = [(cells[exp], np.arange(n + 1) / (n + 1)),
              (cells[ends], np.ones(1)),
              (cells[p.kind == RAMP_START], d),
              (cells[p.kind == RAMP_END], 1.0 - d)]
    seg = np.concatenate([np.repeat(c, len(f)) for c, f in groups])
    frac = np.concatenate([np.tile(f, len(c)) for c, f in groups])
    order = np.argsort(seg, kind="stable")  # cell by cell, each group's order kept
    seg, frac = seg[order], frac[order]
    return seg, frac * p.h[seg]


class WeightedGram:
    """``M' diag(w) M + reg I`` for many weight vectors ``w``, on one fixed pattern.

    The Newton model of the traversal time (``T = sum w exp(-(M x + c))``) needs
    this matrix at every iteration; its pattern depends on ``M`` only.  Every
    row of ``M`` (a quadrature point) touches at most three unknowns, so the
    pairs of entries per row are listed once, and each call is one weighted
    ``bincount`` onto the upper triangle in CSC order (what PIQP reads) instead
    of two sparse products and a format conversion.
    """

    def __init__(self, M: sp.csr_matrix, reg: float):
        M = M.tocsr()
        M.sum_duplicates()
        P, nx = M.shape
        self.MT = M.T.tocsr()
        nnz = np.diff(M.indptr)
        w = max(int(nnz.max(initial=0)), 1)
        pos = M.indptr[:-1, None] + np.arange(w)[None, :]
        valid = np.arange(w)[None, :] < nnz[:, None]
        pos = np.where(valid, pos, 0)
        cols = np.where(valid, M.indices[pos] if M.nnz else 0, -1)
        vals = np.where(valid, M.data[pos] if M.nnz else 0.0, 0.0)
        # the pairs (entry i, entry j >= i) of each row, row by row: a row's columns are
        # sorted, so these are its upper-triangle pairs (only those: a long path has
        # hundreds of thousands of rows)
        i, j = np.triu_indices(w)
        a, b = cols[:, i].ravel(), cols[:, j].ravel()  # (P, pairs)
        keep = (a >= 0) & (b >= 0)
        v = (vals[:, i] * vals[:, j]).ravel()[keep]
        row = np.repeat(np.arange(P, dtype=np.int32), len(i))[keep]
        diag = np.arange(nx, dtype=np.int64)
        # (column * nx + row overflows int32 past ~46,000 unknowns)
        keys = np.r_[b[keep].astype(np.int64) * nx + a[keep], diag * nx + diag]  # CSC order: column, then row
        del a, b, keep
        uniq, slot = sorted_unique(keys, return_inverse=True)
        self._slot = slot.astype(np.int32)
        self._row, self._v = row, v
        self._reg = np.full(nx, reg)  # the diagonal's weights, after the pairs'
        self._n = len(uniq)
        self._indices = (uniq % nx).astype(np.int32)
        self._indptr = np.r_[0, np.cumsum(np.bincount(uniq // nx, minlength=nx))].astype(np.int32)
        self._shape = (nx, nx)

    def __call__(self, weights: np.ndarray) -> sp.csc_matrix:
        """Upper triangle of ``M' diag(weights) M + reg I``.  Nothing is kept: problems on one
        grid share this object."""
        w = np.concatenate((weights[self._row] * self._v, self._reg))
        data = np.bincount(self._slot, weights=w, minlength=self._n)
        return csc(data, self._indices.copy(), self._indptr.copy(), self._shape)


@dataclass(frozen=True)
class GridData:
    """What one problem needs that depends on its grid alone (not on the path or the limits):
    the parametrization, its equalities ``A x = b``, the time quadrature ``T = sum wq
    exp(-(Lq x + lcq))`` and its Gram pattern, the first sample points ``(seg, tau)``, their
    maps and the rows' pattern on them (:meth:`jointtime.rows.SampleMaps.pattern`).  Shared,
    read-only, by problems on one grid."""

    param: Parametrization
    A: sp.csr_matrix
    b: np.ndarray
    Lq: sp.csr_matrix
    lcq: np.ndarray
    wq: np.ndarray
    gram: WeightedGram
    seg: np.ndarray
    tau: np.ndarray
    maps: SampleMaps
    pattern: RowPattern


GRID_CACHE_SIZE = 8  # grids kept (a planner retimes many paths on one grid: rest to rest, no jerk)
GRID_CACHE_CELLS = 2_000  # larger grids are not kept (their set-up is a small part of a solve)
_grid_cache: collections.OrderedDict = collections.OrderedDict()
_grid_lock = threading.Lock()


def grid_data(grid: np.ndarray, method: str, boundary: Boundary, interior_points: int, jerk: bool) -> GridData:
    """:class:`GridData` for one grid, from a small cache of recent grids.

    Rest to rest without jerk limits the grid is the same for every path (the unit
    path's ``[0, 1]``, graded by the options alone), and its set-up is a noticeable
    share of a small path's solve.
    """
    key = (grid.tobytes(), method, tuple(float(b) for b in boundary), int(interior_points), bool(jerk))
    with _grid_lock:
        hit = _grid_cache.get(key)
        if hit is not None:
            _grid_cache.move_to_end(key)
            return hit
    param = Parametrization(grid, method, boundary)
    A, b = param.equalities()
    Lq, lcq, wq = param.time_quadrature()
    seg, tau = initial_samples(param, interior_points, jerk)
    maps = sample_maps(param, seg, tau, jerk)
    pattern = maps.pattern()
    data = GridData(param, A, b, Lq, lcq, wq, WeightedGram(Lq, 1e-9), seg, tau, maps, pattern)
    for arr in (b, lcq, wq, seg, tau, maps.lc, maps.kc, maps.dc, *pattern):
        arr.flags.writeable = False
    if param.N <= GRID_CACHE_CELLS:
        with _grid_lock:
            _grid_cache[key] = data
            while len(_grid_cache) > GRID_CACHE_SIZE:
                _grid_cache.popitem(last=False)
    return data


def clear_grid_cache() -> None:
    """Forget the cached grids (:func:`grid_data`)."""
    with _grid_lock:
        _grid_cache.clear()


def cached_grids() -> int:
    """Number of grids in the cache."""
    with _grid_lock:
        return len(_grid_cache)
