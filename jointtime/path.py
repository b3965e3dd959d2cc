"""Geometric joint-space paths ``q(u)``.

Two constructions, both parametrised by (about) joint-space arc length ``u``:

- the default: a quintic spline *through* every waypoint (C4, smooth, but it
  may bulge away from the straight segments between the waypoints);
- the corner blend (:meth:`JointPath.from_waypoints` with ``max_deviation``,
  ``position_limits`` or ``is_valid``): a B-spline whose control points lie on
  the polyline, so that it provably stays within a given distance of the
  polyline and inside a box of joint limits.  This is the path for a
  planner's output, whose straight segments have been collision-checked.

The corner blend's guarantee rests on two properties of B-splines (de Boor,
*A Practical Guide to Splines*, ch. IX and XI):

(H)  *Convex hull*: on a knot span ``[t_k, t_{k+1}]`` a degree-``d`` B-spline
     is a convex combination of the ``d + 1`` control points ``P_{k-d}..P_k``.
(G)  *Linear precision*: with the control points ``P_j = f(xi_j)`` at the
     Greville abscissae ``xi_j = (t_{j+1} + ... + t_{j+d}) / d``, the spline
     reproduces an affine ``f`` exactly.

The control points are ``P_j = gamma(xi_j)``, where ``gamma(s)`` is the
polyline parametrised by arc length ``s``.  By (G) the spline *is* the
polyline, at unit speed, on every span whose ``d + 1`` control points lie on
one segment; only spans whose control points straddle a corner are curved, and
by (H) each lies in the triangle spanned by the corner and its control
points on the two adjacent segments.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.interpolate import BSpline, make_interp_spline

from .errors import InfeasibleError, InvalidInputError

#: Waypoints closer than this (Euclidean norm, [rad]) to the previous kept one are merged.
DUPLICATE_TOL = 1e-12

#: Default spacing [rad] of the ``is_valid`` samples along a corner-blend path (the
#: collision-check step of roboplan's RRT and TOPP-RA defaults).
DEFAULT_CHECK_STEP = 0.05

#: A corner's blend takes at most this fraction of each adjacent segment, so the blends
#: of neighbouring corners never share a knot (which would lower the continuity there).
ZONE_FRACTION = 0.45


def as_points(x, name: str = "u") -> np.ndarray:
    """Return ``x`` as a finite 1-D float array (a scalar becomes shape (1,))."""
    try:
        arr = np.atleast_1d(np.asarray(x, dtype=float))
    except (TypeError, ValueError) as e:
        raise InvalidInputError(f"{name} must be a number or an array of numbers, got {x!r}") from e
    if arr.ndim != 1:
        raise InvalidInputError(f"{name} must be a scalar or a 1-D array, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise InvalidInputError(f"{name} contains NaN or inf")
    return arr


def _merge_duplicates(w: np.ndarray) -> np.ndarray:
    """Drop waypoints within ``DUPLICATE_TOL`` of the last kept one; keep the last waypoint."""
    with np.errstate(over="ignore", invalid="ignore"):
        steps = np.linalg.norm(np.diff(w, axis=0), axis=1)
    if (steps > DUPLICATE_TOL).all():
        return w
    keep = [0]
    for i in range(1, len(w)):
        if np.linalg.norm(w[i] - w[keep[-1]]) > DUPLICATE_TOL:
            keep.append(i)
    if len(keep) > 1:
        keep[-1] = len(w) - 1  # end exactly on the requested goal
    return w[keep]


def _check_waypoints(waypoints) -> np.ndarray:
    """``waypoints`` as a finite (n >= 2, dof >= 1) float array, consecutive duplicates merged."""
    try:
        w = np.array(waypoints, dtype=float)
    except (TypeError, ValueError) as e:
        raise InvalidInputError(f"waypoints must be a numeric (n, dof) array: {e}") from e
    if w.ndim != 2:
        raise InvalidInputError(f"waypoints must be a 2-D array (n, dof), got shape {w.shape}")
    n, dof = w.shape
    if dof == 0:
        raise InvalidInputError(f"waypoints have zero joints (shape {w.shape})")
    if n < 2:
        raise InvalidInputError(f"need at least 2 waypoints, got {n} (shape {w.shape})")
    bad = np.argwhere(~np.isfinite(w))
    if bad.size:
        i, j = bad[0]
        raise InvalidInputError(f"waypoint {i}, joint {j} is {w[i, j]} (must be finite)")
    w = _merge_duplicates(w)
    if len(w) < 2:
        raise InvalidInputError(
            f"all {n} waypoints are identical (within {DUPLICATE_TOL} rad): the path has zero "
            "length, so there is no motion to retime"
        )
    return w


def _check_position_limits(position_limits, w: np.ndarray, original) -> tuple[np.ndarray, np.ndarray]:
    """``(lower, upper)``, shape (dof,) each; every waypoint inside, else the joint is named."""
    dof = w.shape[1]
    try:
        lower, upper = position_limits
        lo = np.array(lower, dtype=float).reshape(-1)
        hi = np.array(upper, dtype=float).reshape(-1)
    except (TypeError, ValueError) as e:
        raise InvalidInputError(
            f"position_limits must be a pair (lower, upper) of arrays of numbers, got {position_limits!r}"
        ) from e
    for name, b in (("lower", lo), ("upper", hi)):
        if b.size != dof:
            raise InvalidInputError(
                f"position_limits: {name} has {b.size} entries, expected {dof} (one per joint)")
        if np.isnan(b).any():
            raise InvalidInputError(f"position_limits: joint {int(np.flatnonzero(np.isnan(b))[0])}: "
                                    f"{name} limit is NaN")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        j = bad[0]
        raise InvalidInputError(f"position_limits: joint {j}: lower {lo[j]} is above upper {hi[j]}")
    W = np.asarray(original, dtype=float)  # report the caller's waypoint numbers, not the merged ones
    out = (W < lo) | (W > hi)
    if out.any():
        i, j = np.argwhere(out)[0]
        raise InvalidInputError(
            f"waypoint {i}, joint {j} is {W[i, j]!r}, outside its position range "
            f"[{lo[j]!r}, {hi[j]!r}]: a path through it cannot stay inside the limits"
        )
    return lo, hi


def _positive(name: str, value, allow_inf: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as e:
        raise InvalidInputError(f"{name} must be a positive number, got {value!r}") from e
    if not (v > 0 and (np.isfinite(v) or (allow_inf and v == np.inf))):
        raise InvalidInputError(f"{name} must be a positive{'' if allow_inf else ' finite'} number, got {v}")
    return v


# ----------------------------------------------------------------- corner blend

def _knots_per_corner(degree: int) -> int:
    """``3 d - 1`` uniform knots per corner give ``2 d`` Greville points made of that
    corner's knots alone, ``d`` on each side, so that every window of ``d + 1``
    control points that straddles the corner uses only those points."""
    return 3 * degree - 1


def _corner_shape(degree: int) -> tuple[float, float]:
    """``(a, b)`` of the unit corner (knots ``linspace(-1, 1, 3d - 1)`` around 0).

    ``b``: the Greville points of the straddling windows lie within ``b rho`` of the
    corner.  ``a``: the spline at the corner's own parameter is ``W + a rho (e_out -
    e_in)``, i.e. at distance ``a rho |e_out - e_in|`` from the waypoint (by the
    symmetry of the knots the two sides have equal weights).
    """
    d = degree
    tau = np.linspace(-1.0, 1.0, _knots_per_corner(d))
    t = np.r_[np.full(d + 1, -10.0), tau, np.full(d + 1, 10.0)]  # far ends do not matter
    xi = sliding_window_view(t[1:-1], d).mean(axis=1)
    hinge = BSpline(t, np.maximum(xi, 0.0), d)  # sum of the right side's weights x distance
    return float(hinge(0.0)), float(1.0 - (d - 1) / (len(tau) - 1))


class _Corners:
    """The polyline and its corners: arc length ``s``, unit directions, turning cosines."""

    def __init__(self, w: np.ndarray):
        self.w = w
        self.L = np.linalg.norm(np.diff(w, axis=0), axis=1)
        if not np.isfinite(self.L).all():
            raise InvalidInputError("waypoints are so large that the path length overflows")
        self.s = np.r_[0.0, np.cumsum(self.L)]
        e = np.diff(w, axis=0) / self.L[:, None]
        # cosine of the angle between the incoming and the outgoing direction at each
        # interior waypoint: 1 = straight on, -1 = a full reversal
        self.cos = np.clip(np.einsum("ij,ij->i", e[:-1], e[1:]), -1.0, 1.0)

    def gamma(self, x: np.ndarray) -> np.ndarray:
        """The polyline at arc lengths ``x``: each point a convex combination of two waypoints."""
        k = np.clip(np.searchsorted(self.s, x, side="right") - 1, 0, len(self.L) - 1)
        f = np.clip((x - self.s[k]) / self.L[k], 0.0, 1.0)
        return self.w[k] + f[:, None] * (self.w[k + 1] - self.w[k])


def _blend_spline(c: _Corners, rho: np.ndarray, d: int):
    """B-spline of degree ``d`` with ``3d - 1`` knots on ``s_i + rho_i [-1, 1]`` per corner.

    ``rho[i]`` belongs to interior waypoint ``i + 1``; a zero skips the corner (it
    is straight).  Returns ``(spline, t, xi)``.
    """
    tau = np.linspace(-1.0, 1.0, _knots_per_corner(d))
    inner = [c.s[i + 1] + r * tau for i, r in enumerate(rho) if r > 0]
    t = np.r_[np.full(d + 1, c.s[0]), *inner, np.full(d + 1, c.s[-1])]
    xi = sliding_window_view(t[1:-1], d).mean(axis=1)  # Greville abscissae, (G)
    xi[0], xi[-1] = c.s[0], c.s[-1]  # exactly: clamped ends interpolate W[0] and W[-1]
    return BSpline(t, c.gamma(xi), d), t, xi


def _hull_bounds(c: _Corners, t: np.ndarray, xi: np.ndarray, d: int):
    """Proven distance bounds of the spline to the polyline, per corner, from (H).

    Every span's window of ``d + 1`` Greville points either lies on one segment
    (then the span is on the polyline, by (G)) or straddles exactly one corner
    ``W`` with all points within ``r`` of it on the adjacent segments.  The span
    then lies in the triangle ``conv(W - r e_in, W, W + r e_out)``, whose points
    are within ``(r / 2) sin(theta)`` of the two legs (theta: the interior angle;
    the farthest point is the midpoint of the third side).

    Returns ``(bound, reach, spans)``: ``bound[i]`` and ``reach[i]`` (the ``r``)
    per interior waypoint, and ``spans``, rows ``(u_lo, u_hi, i)`` of the curved spans.
    """
    win = sliding_window_view(xi, d + 1)  # span k = [t_{k+d}, t_{k+d+1}] uses row k
    lo, hi = win[:, 0], win[:, -1]
    interior = c.s[1:-1]
    first = np.searchsorted(interior, lo, side="right")  # corners strictly inside (lo, hi)
    count = np.searchsorted(interior, hi, side="left") - first
    if (count > 1).any():  # the construction keeps blends apart: a bug if not
        raise AssertionError("a B-spline window straddles two corners")
    bound = np.zeros(len(interior))
    reach = np.zeros(len(interior))
    rows = np.flatnonzero(count == 1)
    corner = first[rows]
    r = np.maximum(interior[corner] - lo[rows], hi[rows] - interior[corner])
    np.maximum.at(reach, corner, r)
    sin = np.sqrt(np.maximum(0.0, 1.0 - c.cos**2))
    bound = 0.5 * reach * sin
    spans = np.c_[t[rows + d], t[rows + d + 1], corner]
    return bound, reach, spans[spans[:, 1] > spans[:, 0]]


def _corner_radii(c: _Corners, max_deviation: float, d: int) -> np.ndarray:
    """Largest ``rho`` per corner meeting both distance conditions and the segment caps.

    With ``(a, b)`` from :func:`_corner_shape`: the curve passes the waypoint at
    ``a rho |e_out - e_in| <= delta`` and stays within ``(b rho / 2) sin(theta) <=
    delta`` of the polyline; the blend takes at most ``ZONE_FRACTION`` of each
    adjacent segment.  A straight-on corner (cos = 1) gets 0: nothing to blend.
    """
    a, b = _corner_shape(d)
    gap = np.sqrt(np.maximum(0.0, 2.0 - 2.0 * c.cos))  # |e_out - e_in|
    sin = np.sqrt(np.maximum(0.0, 1.0 - c.cos**2))
    with np.errstate(divide="ignore"):
        rho = np.minimum.reduce([
            ZONE_FRACTION * c.L[:-1], ZONE_FRACTION * c.L[1:],
            max_deviation / (a * gap), 2.0 * max_deviation / (b * sin),
        ])
    rho[gap == 0.0] = 0.0
    return rho


class JointPath:
    """A geometric path through joint space, ``q(u)`` for ``u`` in ``interval``.

    Build one with :meth:`from_waypoints`.  Calling the path evaluates it or its
    derivatives with respect to the path parameter ``u``::

        path(u, order=0) -> (len(u), dof)   # q, q', q'', q''' for order 0..3

    Parameters
    ----------
    spline : scipy.interpolate.BSpline
        Vector-valued spline ``u -> q``; its coefficients have shape (n, dof).
    waypoints : ndarray, shape (n, dof)
        The points the path was built from (kept for reference and plots).
    knots_u : ndarray
        Path parameters where the path's curvature changes character: the
        waypoints' for the default spline; the blend's knots and the waypoints'
        for a corner blend.  Dense limit checks cut their pieces here.
    corner_radii : ndarray, shape (n - 2,), optional
        Corner blend only: half-width ``rho`` [rad of ``u``] of the blend at each
        interior waypoint (0: straight on, not blended).
    deviation_bound : float, optional
        Corner blend only: a proven upper bound of the distance [rad] from any
        point of the path to the polyline through the waypoints.
    """

    def __init__(self, spline: BSpline, waypoints: np.ndarray, knots_u: np.ndarray, *,
                 corner_radii: np.ndarray | None = None, deviation_bound: float | None = None):
        self._spline = spline
        self._derivs = [spline] + [spline.derivative(m) for m in range(1, 4)]
        self.waypoints = waypoints
        self.knots_u = knots_u
        self.corner_radii = corner_radii
        self.deviation_bound = deviation_bound

    @classmethod
    def from_waypoints(
        cls,
        waypoints,
        max_deviation: float | None = None,
        position_limits: tuple | None = None,
        is_valid: Callable[[np.ndarray], bool] | None = None,
        *,
        check_step: float = DEFAULT_CHECK_STEP,
        max_tightenings: int = 10,
        degree: int = 3,
    ) -> "JointPath":
        """A path through or along waypoints, parametrised by joint-space arc length.

        With only ``waypoints`` (the default): a quintic spline through every
        waypoint.  The path parameter ``u`` is the cumulative joint-space distance
        between waypoints (the chord length, [rad]), so ``u`` starts at 0 and ends
        at the polyline length, and ``|q'(u)|`` stays close to 1.  The spline is
        quintic (C4, so jerk and its rate are continuous), passes through every
        waypoint in order, leaves the first waypoint along the chord to the
        second and arrives at the last along the last chord, with zero
        curvature ``q''`` at both ends.  Two waypoints give a straight line.
        Between waypoints it may bulge away from the straight segments (by
        about 1 rad on wide random paths) and leave the joint ranges.

        With ``max_deviation``, ``position_limits`` or ``is_valid``: a *corner
        blend*, the path to use for a planner's output, whose straight segments
        were collision-checked.  It is a B-spline of ``degree`` (C2 for the
        default 3, with bounded and piecewise-constant ``q'''``) whose control
        points lie on the polyline, ``3 degree - 1`` knots around each interior
        waypoint (module docstring, properties (H) and (G)).  It follows the
        polyline exactly, at ``|q'| = 1``, except in a blend of half-width
        ``corner_radii[i]`` around each interior waypoint, where it cuts the
        corner; everywhere ``|q'(u)| <= 1`` (the derivative's control points
        are chord slopes of the unit-speed polyline), so ``u`` is an upper bound
        of the distance travelled.  ``u`` runs from 0 to the polyline length.
        It starts exactly at ``W[0]`` and ends exactly at ``W[-1]``.

        Parameters
        ----------
        waypoints : array_like, shape (n, dof)
            ``n >= 2`` finite configurations.
        max_deviation : float, optional
            [rad] Euclidean distance in joint space (as MoveIt's TOTG measures
            it).  The path stays within this distance of the polyline at every
            ``u`` and passes within it of every interior waypoint.  Both are
            proven per corner (triangle bound of (H); the waypoint distance is
            evaluated exactly) and recorded in ``deviation_bound``.  ``None``:
            the blends are limited only by the segment lengths (each takes at
            most ``ZONE_FRACTION`` of its two segments).
        position_limits : (lower, upper), optional
            Per-joint position range [rad]; ``np.inf`` for none.  A corner blend
            stays inside the box because every control point is a convex
            combination of two waypoints (H); the waypoints themselves must be
            inside, or :class:`InvalidInputError` names the first one outside.
        is_valid : callable ``q -> bool``, optional
            E.g. a planner's collision check.  The path is sampled every
            ``check_step`` of ``u`` (so every ``check_step`` rad or less of joint
            space, as ``|q'| <= 1``), ends included.  Where a sample fails, the
            blend of that corner is halved and the path rebuilt, at most
            ``max_tightenings`` times per call.  A failing sample on a straight
            part is on the polyline itself, which no blend can change.
        check_step : float
            [rad] Sample spacing for ``is_valid``.
        max_tightenings : int
            Rounds of halving the failing corners' blends before giving up.
        degree : int
            B-spline degree of the corner blend, 3 to 5 (5: C4 like the default
            spline, with 14 instead of 8 knots per corner, so more grid cells
            for :func:`jointtime.retime`).

        Use the default for free-space motions whose waypoints are few and far
        apart and whose bulges do not matter; use a corner blend for planner
        output, with ``max_deviation`` about the clearance the planner kept, and
        ``position_limits`` (e.g. ``robot.lower, robot.upper``) whenever the
        waypoints come near the joint ranges.

        A waypoint closer than ``DUPLICATE_TOL`` [rad] to the last one kept is
        dropped (a repeated point carries no geometric information); the last
        waypoint is always kept, so the path ends exactly where asked.
        A path that comes back along itself (``A, B, A``) is allowed: the
        path then has ``q'(u) = 0`` at the turning point, so every joint stops
        there whatever the path speed.  A joint with the same value at every
        waypoint does not move: its derivatives are exactly zero.

        Raises
        ------
        InvalidInputError
            If ``waypoints`` is not a finite (n, dof) array with ``n >= 2`` and
            ``dof >= 1``, or all its points are identical (zero-length path); an
            option of the wrong type or range; a waypoint outside
            ``position_limits`` (naming waypoint and joint).
        InfeasibleError
            If ``is_valid`` still fails after ``max_tightenings`` rounds, or fails
            on the polyline itself; the message gives the ``u``, the waypoints
            around it and the configuration.
        """
        w = _check_waypoints(waypoints)
        blend = max_deviation is not None or position_limits is not None or is_valid is not None
        if not blend:
            return cls._quintic(w)
        delta = np.inf if max_deviation is None else _positive("max_deviation", max_deviation, True)
        box = None if position_limits is None else _check_position_limits(position_limits, w, waypoints)
        if is_valid is not None and not callable(is_valid):
            raise InvalidInputError(f"is_valid must be a callable q -> bool, got {is_valid!r}")
        step = _positive("check_step", check_step)
        for name, v, lo, hi in (("max_tightenings", max_tightenings, 0, None), ("degree", degree, 3, 5)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo or (hi and v > hi):
                raise InvalidInputError(f"{name} must be an integer in [{lo}, {hi or 'inf'}], got {v!r}")
        corners = _Corners(w)
        rho = _corner_radii(corners, delta, int(degree))
        for _ in range(int(max_tightenings) + 1):
            path, spans = cls._blend(corners, rho, int(degree), delta, box)
            if is_valid is None:
                return path
            bad = _first_invalid_per_corner(path, spans, is_valid, step)
            if not bad:
                return path
            straight = [u for i, u in bad.items() if i < 0]
            if straight:
                raise InfeasibleError(_invalid_message(corners, path, straight[0], "on the polyline itself "
                                      "(a straight part of the path), which no corner blend can change"))
            for i in bad:
                rho[i] *= 0.5  # halving the blend halves both distance bounds
        i, u = next(iter(bad.items()))
        raise InfeasibleError(_invalid_message(
            corners, path, u, f"in the blend at waypoint {i + 1} after {max_tightenings} tightenings "
            f"(blend half-width now {rho[i]:.3g} rad)"))

    @classmethod
    def _quintic(cls, w: np.ndarray) -> "JointPath":
        """The default path: a quintic interpolating spline by chord length."""
        n, dof = w.shape
        with np.errstate(over="ignore", invalid="ignore"):
            steps = np.linalg.norm(np.diff(w, axis=0), axis=1)
        if not np.isfinite(steps).all():
            raise InvalidInputError("waypoints are so large that the path length overflows")
        u = np.r_[0.0, np.cumsum(steps)]
        d0 = (w[1] - w[0]) / steps[0]
        d1 = (w[-1] - w[-2]) / steps[-1]
        zero = np.zeros(dof)
        spline = make_interp_spline(u, w, k=5, bc_type=([(1, d0), (2, zero)], [(1, d1), (2, zero)]))
        # a joint with the same value at every waypoint stays exactly still
        # (the solve leaves ~1e-16 ripples; equal coefficients give zero derivatives)
        still = np.ptp(w, axis=0) == 0
        spline.c[:, still] = w[0, still]
        return cls(spline, w, u)

    @classmethod
    def _blend(cls, corners: _Corners, rho: np.ndarray, d: int, delta: float, box):
        """The corner blend for radii ``rho``, its guarantee verified; returns ``(path, spans)``.

        ``rho`` is shrunk (in place) where rounding makes a proven bound exceed
        ``delta``; ``spans`` are the curved spans of :func:`_hull_bounds`.
        """
        interior = corners.s[1:-1]
        while True:
            spline, t, xi = _blend_spline(corners, rho, d)
            if box is not None:
                # the control points are convex combinations of waypoints inside the
                # box; clipping only removes rounding of the last bit
                spline.c[:] = np.clip(spline.c, box[0], box[1])
            bound, _, spans = _hull_bounds(corners, t, xi, d)
            # the distance at which the path passes each interior waypoint, exactly
            # (de Boor evaluation, no sampling)
            passing = np.linalg.norm(spline(interior) - corners.w[1:-1], axis=1) if len(interior) else bound
            over = (bound > delta) | (passing > delta)
            if not over.any():
                break
            rho[over] *= 1.0 - 1e-9
        knots = np.unique(np.r_[t, interior])
        path = cls(spline, corners.w, knots, corner_radii=rho.copy(),
                   deviation_bound=float(bound.max(initial=0.0)))
        return path, spans

    @property
    def dof(self) -> int:
        return int(self.waypoints.shape[1])

    @property
    def interval(self) -> tuple[float, float]:
        """``(u0, uf)``, the range of the path parameter."""
        return float(self.knots_u[0]), float(self.knots_u[-1])

    @property
    def length(self) -> float:
        return self.interval[1] - self.interval[0]

    def __call__(self, u, order: int = 0) -> np.ndarray:
        """Evaluate ``d^order q / du^order`` at ``u``; returns shape (len(u), dof)."""
        if order not in (0, 1, 2, 3):
            raise InvalidInputError(f"order must be 0, 1, 2 or 3, got {order!r}")
        u = as_points(u)
        u0, uf = self.interval
        if u.size and (u.min() < u0 - 1e-12 * max(1.0, abs(u0)) or u.max() > uf + 1e-9 * max(1.0, uf)):
            raise InvalidInputError(f"u outside the path interval [{u0}, {uf}]")
        out = self._derivs[order](np.clip(u, u0, uf))
        return out.reshape(u.size, self.dof)


def _first_invalid_per_corner(path: JointPath, spans: np.ndarray, is_valid, step: float) -> dict:
    """``{corner index: u}`` of the first failing ``is_valid`` sample in each blend;
    key ``-1`` for a failing sample on a straight part (the polyline itself)."""
    u0, uf = path.interval
    u = np.linspace(u0, uf, int(np.ceil((uf - u0) / step)) + 1)
    q = path(u)
    bad: dict = {}
    for uk, qk in zip(u, q):
        if is_valid(qk.copy()):
            continue
        hit = np.flatnonzero((spans[:, 0] <= uk) & (uk <= spans[:, 1]))
        corner = int(spans[hit[0], 2]) if hit.size else -1
        bad.setdefault(corner, float(uk))
    return bad


def _invalid_message(corners: _Corners, path: JointPath, u: float, where: str) -> str:
    k = int(np.clip(np.searchsorted(corners.s, u, side="right") - 1, 0, len(corners.L) - 1))
    q = np.array2string(path(u)[0], precision=4, separator=", ")
    return (f"is_valid(q) is False at u = {u:.6g} (between waypoints {k} and {k + 1}, q = {q}) {where}")
