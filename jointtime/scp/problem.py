"""One method on one grid: the sample points, the rows, the objective and the dense check.

:class:`Problem` holds what the SCP loop (:mod:`jointtime.scp.loop`) asks of a
problem at every iteration; what depends on the grid alone comes from
:mod:`jointtime.scp.grid`, the first iterate from :mod:`jointtime.scp.guess`, the
rows from the limits' orders (:mod:`jointtime.constraints`).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from .. import constraints as cons
from ..dense import LimitCheck, SampleCache, SamePoints, dense_check
from ..rows import Points, Rows, matvec
from ..scaling import RAMP_END, RAMP_START, ExponentialProfile
from . import grid as gridmod
from .failure import cell_margins
from .guess import first_iterate
from .options import Boundary, Options
from .shape import band_rows, leave_like_rest_rows, snap_rows

#: A refinement that touches few cells is followed by a QP in the unknowns of those cells
#: and WINDOW_CELLS cells on each side only, the others held
#: (:func:`jointtime.scp.loop.solve_in_window`), if that is at most WINDOW_FRACTION of the
#: grid, and only on grids of WINDOW_MIN_CELLS cells or more, where a whole QP is costly
#: (``docs/decisions.md``, "Windowed QPs after a local refinement").
WINDOW_CELLS = 4
WINDOW_FRACTION = 0.1
WINDOW_MIN_CELLS = 1000


def _rows(cf: cons.Coefficients, rows: slice, copy: bool = False) -> cons.Coefficients:
    """``cf`` at the points ``rows``: views, or with ``copy`` read-only copies (that do not keep
    the other points' arrays alive) of all but the rows broadcast over the points."""
    def take(x):
        if x is None:
            return None
        if not copy or x.strides[0] == 0:
            return x[rows]
        y = x[rows].copy()
        y.flags.writeable = False
        return y
    return cons.Coefficients(take(cf.a), take(cf.b), take(cf.c), take(cf.lo), take(cf.hi), take(cf.e),
                             take(cf.binds))


class FirstCaps(NamedTuple):
    """The caps the first guess starts from (:func:`jointtime.scp.guess.first_iterate`): at the
    grid nodes the order-1 speed caps ``speed``, the order-2 and -3 ones ``curvature`` (log) and
    the order-2 path acceleration from rest ``rate``; at the first sample points (cells ``seg``)
    the smallest speed cap of all orders, within the reachable speed (``point``)."""

    speed: np.ndarray
    curvature: np.ndarray
    rate: np.ndarray
    seg: np.ndarray
    point: np.ndarray


class CellCheck(NamedTuple):
    """:meth:`Problem.dense_check` per grid cell: ``per_limit`` (n_limits, N), the worst
    shifted ratio of each limit; ``worst`` (N,), of all; ``tau`` (N,), where the worst sits
    (offset into the cell, in the unit path's parameter); ``check``: the check itself, in the
    path's units."""

    per_limit: np.ndarray
    worst: np.ndarray
    tau: np.ndarray
    check: LimitCheck | None = None


class Problem:
    """One method on one grid: sample points, equalities, objective pieces.

    Parameters
    ----------
    path : UnitPath
        The path in the unit parameter.
    limits : sequence of limit objects
    method : {"continuous", "discontinuous"}
    opts : Options
    boundary : Boundary or 4-tuple
        ``(udot_0, uddot_0, udot_f, uddot_f)`` in the unit path's parameter.
    band : bool
        The SCP imposes the moving ends' band (:func:`jointtime.scp.grid.plan_ends`).
    """

    def __init__(self, path: gridmod.UnitPath, limits, method: str, opts: Options, boundary, band: bool = True):
        boundary = Boundary(*boundary)
        self.unit = path
        path = SamePoints(path)  # the limits share path evaluations at the same samples
        self.path, self.limits, self.opts, self.boundary = path, limits, opts, boundary
        self.jerk = any(lim.order == 3 for lim in limits)  # order-3 (jerk-like) limits present
        ends = gridmod.plan_ends(path, limits, method, opts, boundary, self.jerk, band)
        self.ramps, self.path_jerk, self.shape_jerk = ends.ramps, ends.path_jerk, ends.shape_jerk
        self.band_jerk, self.band_reach = ends.band_jerk, ends.band_reach
        self.snap = ends.snap
        g = gridmod.grid_data(ends.grid, method, boundary, opts.interior_points, self.jerk)
        self.param, self.A, self.b = g.param, g.A, g.b
        self.Lq, self.lcq, self.wq, self._gram = g.Lq, g.lcq, g.wq, g.gram
        # the limits' coefficients at the nodes and at the first sample points in one evaluation
        # (a limit's coefficients at a point are those of that point alone), their caps in one pass
        n = self.param.N + 1
        u_first = self.param.u[g.seg] + g.tau
        both = [lim.coefficients(path, np.concatenate((self.param.u, u_first))) for lim in limits]
        self.node_coeffs = [_rows(cf, slice(None, n), copy=True) for cf in both]  # (kept with the problem)
        speed = cons.smallest(limits, both, "speed_cap", orders=(1,))
        curvature = cons.smallest(limits, both, "speed_cap", orders=(2, 3))
        rate = cons.smallest(limits, self.node_coeffs, "rate_cap", orders=(2,))
        self.l_reach = self._reachable_speed(rate, speed[:n])
        self.dense_samples = SampleCache()  # the dense checks' cache, shared with retime's gate
        # every cell's bounds relative to the limits (refinement lowers them).  With a moving
        # end no uniform slow-down can take back an excess between the sample points, so
        # the bounds start ``headroom`` (refine_above) inside the limits, as much as the
        # slow-down would cost rest-to-rest, and every refinement keeps that much more
        self.moving = bool(boundary.moving.any())
        self.headroom = opts.refine_above if self.moving else 0.0
        self.cell_margin = np.full(self.param.N, 1.0 - self.headroom)
        if self.moving:  # a state inside the headroom keeps half its own room near its end
            self.cell_margin = cell_margins(self.param.u, self.headroom, path, limits, boundary, self.ramps,
                                            self.path_jerk)
        self.pts = self._points(g.seg, g.tau, self.cell_margin[g.seg], maps=g.maps, pattern=g.pattern,
                                first=(u_first, [_rows(cf, slice(n, None)) for cf in both], speed[n:]))
        self.first_caps = FirstCaps(speed[:n].copy(), curvature[:n].copy(), rate, g.seg,
                                    np.minimum(self.pts.l_cap, curvature[n:]))

    def _reachable_speed(self, alpha: np.ndarray, l1: np.ndarray) -> float:
        """``log`` of a path speed the motion cannot exceed, times e (a finite cap where the
        order-1 limits leave ``udot`` unbounded): ``udot^2 <= udot_0^2 + udot_f^2 + 2 alpha L``
        with ``alpha`` the largest path acceleration the order-2 limits allow anywhere on the grid
        (``alpha``, ``l1``: the order-2 rate caps and the order-1 speed caps at the nodes)."""
        alpha = alpha[np.isfinite(alpha)]
        sd0, _, sdf, _ = self.boundary
        if alpha.size:
            return 0.5 * float(np.log(sd0**2 + sdf**2 + 2.0 * alpha.max())) + 1.0
        finite = l1[np.isfinite(l1)]
        return float(finite.max()) + 1.0 if finite.size else 20.0

    def _points(self, seg, tau, margin, old: Points | None = None, maps=None, pattern=None, first=None) -> Points:
        """Sample points ``(seg, tau)``; the first ``len(old)`` are ``old``'s (maps and coefficients
        reused); ``maps``: :func:`jointtime.scp.grid.sample_maps` of all of them, if known, and
        ``pattern`` their rows' pattern (:meth:`jointtime.rows.SampleMaps.pattern`), if known;
        ``first``: the points' ``u``, every limit's coefficients there and their order-1 speed
        caps, if known (the first points, see :meth:`__init__`)."""
        n_old = 0 if old is None else len(old)
        if maps is None:
            maps = gridmod.sample_maps(self.param, seg[n_old:], tau[n_old:], self.jerk)
        if first is None:
            u = self.param.u[seg] + tau
            u_new = u[n_old:]  # one array object for all limits (shared path evaluations)
            coeffs = [lim.coefficients(self.path, u_new) for lim in self.limits]
            speed = None
        else:
            u, coeffs, speed = first
            u_new = u
        for lim, cf in zip(self.limits, coeffs):
            cons.check_statically_feasible(lim, cf, u_new, self.path.L, self.path.u0)
        if speed is None:
            speed = cons.smallest(self.limits, coeffs, "speed_cap", orders=(1,))
        # the order-2 entries no other component of the point implies: those that give rows
        coeffs = [cf if (binding := cons.order_of(lim).binding) is None else binding(cf, speed, margin[n_old:])
                  for lim, cf in zip(self.limits, coeffs)]
        l_cap = np.minimum(speed, self.l_reach)
        if old is None:
            return Points.at(seg, tau, u, maps, coeffs, l_cap, margin, pattern)
        return old.extended(seg, tau, u, maps, coeffs, l_cap, margin)

    def refine(self, cells, tau, worst):
        """Add a sample point at ``tau`` in each of ``cells`` and tighten the cells' bounds.

        Between sample points a limit overshoots by about the curvature of the
        profile times the spacing squared, which changes little from one
        iteration to the next; dividing the cell's bounds by the overshoot just
        seen removes most of it in one round, the new point the rest.  With a moving
        end the bounds are divided by the overshoot times ``1 + headroom``: by the
        overshoot alone the next iterate lands on the new bound and overshoots between
        the points again by a little less, round after round.
        """
        p = self.param
        # a ramp's sample points keep a distance from its resting end (the map of l
        # is log(dist) there): a worst instant at the standstill itself, where the
        # ramp of "discontinuous" reaches its acceleration, moves to the smallest
        # distance the first samples use (its cell's bounds are tightened anyway)
        kind, h = p.kind[cells], p.h[cells]
        tau = np.where(kind == RAMP_START, np.maximum(tau, 0.01 * h),
                       np.where(kind == RAMP_END, np.minimum(tau, 0.99 * h), tau))
        # (a cell given twice, rounds placed at once, is divided twice; new points get their cell's bounds too)
        np.divide.at(self.cell_margin, cells, worst * (1.0 + self.headroom))
        seg = np.concatenate((self.pts.seg, cells))
        self.pts = self._points(seg, np.concatenate((self.pts.tau, tau)), self.cell_margin[seg], self.pts)

    def window(self, cells: np.ndarray) -> np.ndarray | None:
        """Unknowns of the cells within :data:`WINDOW_CELLS` of ``cells`` (a mask over ``x``),
        or None if those are more than :data:`WINDOW_FRACTION` of the grid."""
        p = self.param
        if p.N < WINDOW_MIN_CELLS:
            return None
        near = np.unique(np.clip(cells[:, None] + np.arange(-WINDOW_CELLS, WINDOW_CELLS + 1), 0, p.N - 1))
        if len(near) > WINDOW_FRACTION * p.N:
            return None
        nodes = np.unique(np.r_[near, near + 1])
        cols = np.zeros(p.nx, bool)
        cols[p.il(nodes)] = True
        if p.continuous:
            cols[p.ik(nodes)] = True
        return cols

    def linearisation(self, x: np.ndarray, x_prev: np.ndarray | None) -> cons.Linearisation:
        """``(l, k, k')`` of ``x`` at the points, and the last step in ``k`` (from ``x_prev``;
        the first: half of ``k``), the trust region of the order-3 rows."""
        l, k, kd = self.lk(x)
        step = 0.25 * (np.abs(k) + 1.0) if x_prev is None else matvec(self.pts.K, x - x_prev)
        return cons.Linearisation(l, k, kd, step)

    def rows(self, lin: cons.Linearisation, slack=None) -> Rows:
        """All rows of all limits, linearised at ``lin`` at the points."""
        lin = cons.Linearisation(*lin)
        parts = [cons.order_of(lim).rows(self.pts, cf, lin, slack) for lim, cf in zip(self.limits, self.pts.coeffs)]
        shape = leave_like_rest_rows(self.pts, lin, self.ramps, self.shape_jerk)
        if shape is not None:
            parts.append(shape)
        band = band_rows(self.pts, lin, self.band_reach, self.band_jerk)
        if band is not None:
            parts.append(band)
        snap = snap_rows(self.pts, lin, self.snap)
        if snap is not None:
            parts.append(snap)
        return Rows.concat(parts)  # (hands the parts over)

    def lk(self, x):
        """``(l, k, k')`` at the sample points."""
        p = self.pts
        return matvec(p.L, x) + p.lc, matvec(p.K, x) + p.kc, matvec(p.D, x) + p.dc

    def point_ratios(self, x, per_limit: bool = False) -> np.ndarray:
        """Worst limit ratio (shifted bounds) at each sample point for the unknowns ``x``;
        ``per_limit``: each limit's worst over the sample points instead."""
        p = self.pts
        l, k = matvec(p.L, x) + p.lc, matvec(p.K, x) + p.kc  # (k' only for the path jerk)
        # (a QP solution far out, before the line search, can overflow: its ratios are inf)
        with np.errstate(over="ignore", invalid="ignore"):
            sd = np.exp(l)
            sdd = k * sd**2
            # d^3u/dt^3 = udot^3 (k' + 2 k^2)
            sddd = sd**3 * ((matvec(p.D, x) + p.dc) + 2.0 * k**2) if self.jerk else None
            each = [cons.row_max(cons.ratios(lim.order, cf, sd, sdd, shifted=True, sddd=sddd))
                    for lim, cf in zip(self.limits, p.coeffs)]
            if per_limit:
                return np.array([r.max(initial=0.0) for r in each])
            return functools.reduce(np.maximum, each)

    def ratio_at_points(self, x) -> float:
        return float(self.point_ratios(x).max())

    def time(self, x) -> float:
        """The traversal time [s] of ``x`` (the unit path's; the time is invariant under ``u -> u / L``)."""
        with np.errstate(over="ignore"):  # a trial point at standstill takes forever: inf, not a warning
            return float(np.sum(self.wq * np.exp(-(matvec(self.Lq, x) + self.lcq))))

    def objective_value(self, x, phase: str) -> float:
        if phase == "time":
            return self.time(x)
        i, ls = self._paper_nodes
        return float(np.sum((x[i] - ls) ** 2))

    @functools.cached_property
    def _paper_nodes(self):
        """Node indices and the capped ``log s(u_i)`` entering eq. (28)."""
        p = self.param
        nodes = np.unique(p.anchor(np.arange(p.N)))
        nodes = nodes[np.isnan(p.fixed[nodes])]
        u = p.u[nodes]
        ls = cons.smallest(self.limits, [lim.coefficients(self.path, u) for lim in self.limits], "speed_cap",
                           orders=(1,))
        return nodes, np.minimum(ls, self.l_reach)

    def objective_model(self, x, phase: str):
        """``(P, c)`` of the QP objective ``0.5 x'Px + c'x`` for ``phase`` "paper" or "time"."""
        nx = self.param.nx
        if phase == "paper":  # eq. (28) on the free l unknowns
            reg = sp.identity(nx, format="csc") * 1e-9
            i, ls = self._paper_nodes
            w = np.zeros(nx)
            w[i] = 2.0
            c = np.zeros(nx)
            c[i] = -2.0 * ls
            return sp.diags(w) + reg, c
        with np.errstate(over="ignore"):
            e = self.wq * np.exp(-(matvec(self.Lq, x) + self.lcq))
        T = e.sum()
        if not (np.isfinite(T) and T > 0):  # an iterate at standstill somewhere: no Newton model
            return self.objective_model(x, "paper")  # of the time; eq. (28) is finite everywhere
        w = e / T
        H = self._gram(w)  # upper triangle of Lq' diag(w) Lq + 1e-9 I
        grad = -matvec(self._gram.MT, e) / T
        # minus H x without the 1e-9 (unknowns no row touches, fixed ones, may hold anything)
        return H, grad - matvec(self._gram.MT, w * matvec(self.Lq, x))

    def initial_x(self) -> np.ndarray:
        """The first iterate (:func:`jointtime.scp.guess.first_iterate`)."""
        return first_iterate(self)

    def dense_check(self, profile: ExponentialProfile, points: int | None = None, zoom: bool = True) -> CellCheck:
        """:func:`jointtime.dense.dense_check` of ``profile`` (unit path), per grid cell.

        ``points`` per piece (default ``opts.check_points``).  The check runs on the given
        path and the profile in its units, as retime's final gate does (``tau`` comes back
        in the SCP's): the coefficients kept at the first-level samples
        (:attr:`dense_samples`) then serve the gate too."""
        points = self.opts.check_points if points is None else points
        # the limits' coefficients at the first-level samples every iterate is checked with
        # are kept; a sampling of another density (a check_points below the gate's) is not
        cache = self.dense_samples if points == self.opts.check_points else None
        chk = dense_check(self.unit.base, gridmod.to_path_units(profile, self.unit), self.limits, points, cache,
                          zoom=zoom)
        # each cell's first piece and each piece's cell among them: the grid's, kept with the pieces
        cells = None if cache is None else cache.get("cells")
        if cells is None or cells[0] is not chk.piece_cell:
            first = np.concatenate(([0], np.flatnonzero(np.diff(chk.piece_cell)) + 1))
            cells = chk.piece_cell, first, np.searchsorted(chk.piece_cell[first], chk.piece_cell)
            if cache is not None:
                cache["cells"] = cells
        _, first, of_piece = cells
        per = np.maximum.reduceat(chk.piece_worst, first, axis=1)
        piece_all = chk.piece_worst.max(axis=0)
        worst = np.maximum.reduceat(piece_all, first)
        hit = np.flatnonzero(piece_all >= worst[of_piece])
        at = chk.piece_cell[hit]  # (sorted: each cell's first hit is its worst instant)
        pick = hit[np.flatnonzero(np.concatenate(([True], at[1:] != at[:-1])))]
        tau = chk.piece_tau[pick] / self.unit.L
        return CellCheck(per, worst, tau, chk)
