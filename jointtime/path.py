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
by (H) each lies in the hull of its control points on the corner's two
adjacent segments.  Cut into short pieces and written in Bezier form (whose
hull is tighter, and shrinks onto the curve as the pieces get shorter), each
curved span gets a proven bound of its distance to the polyline, since the
distance to a segment is a convex function and so is largest at a vertex of
the hull.  The same hull property keeps the path inside any box that holds
the waypoints.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.interpolate import BSpline, PPoly, make_interp_spline

from .errors import InfeasibleError, InvalidInputError

#: Default merge tolerance [rad] of :meth:`JointPath.from_waypoints`: a waypoint within
#: this joint-space distance (Euclidean norm) of the last kept one is merged into it.
MERGE_TOL = 1e-3

#: Default merge tolerance of a corner blend, relative to its ``max_deviation``: a short
#: segment between two kept waypoints gives both its corners blends of at most
#: ``ZONE_FRACTION`` of its length, nearly sharp corners the motion must almost stop at
#: and the SCP's grid must resolve; merged, the corner is one blend within the rest of
#: the deviation budget (:meth:`JointPath.from_waypoints`).
BLEND_MERGE_FRACTION = 0.25

#: Smallest merge tolerance [rad] a caller may set.  Two waypoints closer than this leave
#: the quintic fit a knot interval whose condition number (about ``(L / h)^5`` for a
#: path of length ``L``) exhausts double precision.
MIN_MERGE_TOL = 1e-9

#: A gap of the default quintic shorter than this fraction of its shorter neighbour is
#: given a knot interval of that fraction (:func:`_knot_intervals`).
SHORT_GAP_RATIO = 0.1

#: Default spacing [rad] of the ``is_valid`` samples along a corner-blend path (the
#: collision-check step of roboplan's RRT and TOPP-RA defaults).
DEFAULT_CHECK_STEP = 0.05

#: A corner's blend takes at most this fraction of each adjacent segment, so the blends
#: of neighbouring corners never share a knot (which would lower the continuity there).
ZONE_FRACTION = 0.49


def _points_range(x, name: str) -> tuple[np.ndarray, float, float]:
    """:func:`as_points` of ``x`` and its smallest and largest entry (``inf, -inf`` if empty)."""
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as e:
        raise InvalidInputError(f"{name} must be a number or an array of numbers, got {x!r}") from e
    if arr.ndim == 0:
        arr = arr.reshape(1)
    elif arr.ndim != 1:
        raise InvalidInputError(f"{name} must be a scalar or a 1-D array, got shape {arr.shape}")
    if not arr.size:
        return arr, np.inf, -np.inf
    lo, hi = float(arr.min()), float(arr.max())  # (NaN propagates through both)
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise InvalidInputError(f"{name} contains NaN or inf")
    return arr, lo, hi


def as_points(x, name: str = "u") -> np.ndarray:
    """Return ``x`` as a finite 1-D float array (a scalar becomes shape (1,))."""
    return _points_range(x, name)[0]


def _path_points(u, order: int, interval: tuple[float, float]) -> tuple[np.ndarray, bool, bool]:
    """Check a path evaluation's arguments; ``u`` as a 1-D array clipped to ``interval``, and
    whether any point is at (or clipped to) the start and the end.

    ``u`` may stray past the ends by rounding (1e-12 relative at the start, 1e-9 at
    the end, where a time law's last step accumulates); further is an error.
    """
    if order not in (0, 1, 2, 3):
        raise InvalidInputError(f"order must be 0, 1, 2 or 3, got {order!r}")
    u, lo, hi = _points_range(u, "u")
    u0, uf = interval
    if u.size and (lo < u0 - 1e-12 * max(1.0, abs(u0)) or hi > uf + 1e-9 * max(1.0, uf)):
        raise InvalidInputError(f"u outside the path interval [{u0}, {uf}]")
    if lo < u0 or hi > uf:
        u = np.clip(u, u0, uf)
    at_start, at_end = lo <= u0, hi >= uf
    return u, at_start, at_end


def _derivative_splines(spline: BSpline) -> list:
    """``[spline, spline', ..., spline^(k)]`` as B-splines, each the derivative of the one
    before: the numbers ``spline.derivative(m)`` gives, which repeats the same recurrence
    ``m`` times from ``spline``."""
    derivs = [spline]
    for _ in range(spline.k):
        derivs.append(derivs[-1].derivative())
    return derivs


def _piecewise_polynomials(derivs: list, end_points: np.ndarray) -> tuple[list, np.ndarray]:
    """The spline ``derivs[0]`` and its first three derivatives as ``scipy.interpolate.PPoly``
    (Taylor coefficients at each piece's left end, all joints at once), and ``q, q', q'', q'''``
    at the two ends, shape (4, 2, dof).  ``derivs``: :func:`_derivative_splines` of the spline.

    The same polynomials as the B-spline's, evaluated in half the time at a thousand
    samples (Horner's rule per sample instead of de Boor's recursion; the dense checks
    evaluate ``q'`` and ``q''`` at thousands of samples per SCP iteration); they agree
    with the B-spline to ~1e-15 relative.  The ends are returned exactly: ``q`` as
    ``end_points`` (both constructions interpolate the end waypoints; the B-spline sum
    leaves the last bit to rounding), its derivatives from the B-spline itself, since
    boundary states are checked against the end tangent and a polynomial summed out to
    the right end of its piece rounds differently from the B-spline's end coefficients
    (on fuzz paths it left 2e-16 where the B-spline gave an exact 0, and end states that
    the exact 0 allowed were refused).
    """
    spline = derivs[0]
    k = spline.k
    x = np.unique(spline.t[k:len(spline.t) - k])  # the pieces' ends
    # each derivative from the derivative spline's own coefficients: a joint that does not
    # move has exactly zero ones there, so its velocity and acceleration stay exactly 0
    coef = np.stack([derivs[m](x[:-1]) / math.factorial(m) for m in range(k, -1, -1)])  # (k + 1, pieces, dof)
    pp = PPoly(coef, x)
    ends = np.stack([end_points] + [derivs[m](x[[0, -1]]) for m in range(1, 4)])  # (degree >= 3)
    return [pp] + [pp.derivative(m) for m in range(1, 4)], ends


def _velocity_acceleration(derivs: list) -> PPoly:
    """``q'`` and ``q''`` as one piecewise polynomial (values of shape (2, dof)): the second's
    Taylor coefficients padded with zeros of higher degree, which add exact zeros, so that one
    evaluation gives both bit for bit as the two polynomials of ``derivs`` do apart."""
    c1, c2 = derivs[1].c, derivs[2].c
    pad = np.zeros((c1.shape[0] - c2.shape[0],) + c2.shape[1:])
    return PPoly(np.stack((c1, np.concatenate((pad, c2))), axis=2), derivs[1].x)


def narrowest_blend(path) -> float:
    """The smallest corner-blend half-width ``rho`` [rad of ``u``] of ``path``
    (:attr:`JointPath.corner_radii`, straight-on corners left out); ``inf`` for a path
    without corner blends, or any other object."""
    radii = getattr(path, "corner_radii", None)
    radii = np.asarray([] if radii is None else radii, dtype=float)
    radii = radii[radii > 0]
    return float(radii.min()) if radii.size else np.inf


def _merge_close(w: np.ndarray, tol: float) -> tuple[np.ndarray, float]:
    """Merge consecutive waypoints closer than ``tol`` [rad]; returns ``(kept, distance)``.

    A waypoint within ``tol`` of the last kept one is dropped.  The first and the last
    waypoint are always kept (an interior waypoint within ``tol`` of the last one is
    dropped in its favour), so the path starts and ends exactly where asked; they are
    merged only if exactly equal, so a motion shorter than ``tol`` becomes the straight
    line between its ends.  Only given waypoints are kept (none is moved or averaged),
    so every box that holds the waypoints holds the kept ones.

    ``distance`` is the largest distance of a dropped waypoint to the kept segment it
    lies between.  It bounds the Hausdorff distance between the polyline through the
    kept waypoints and the one through all of them: the distance to a segment ``AC`` is
    convex, so on the original polyline between ``A`` and ``C`` it is largest at a
    dropped vertex; conversely that polyline runs from ``A`` to ``C``, so it passes
    every point of ``AC`` in projection, at a distance no larger.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        steps = np.linalg.norm(np.diff(w, axis=0), axis=1)
    if (steps >= tol).all():
        return w, 0.0
    keep = [0]
    for i in range(1, len(w) - 1):
        if np.linalg.norm(w[i] - w[keep[-1]]) >= tol:
            keep.append(i)
    while len(keep) > 1 and np.linalg.norm(w[keep[-1]] - w[-1]) < tol:  # merged into the goal
        keep.pop()
    if np.any(w[keep[-1]] != w[-1]):
        keep.append(len(w) - 1)
    kept = np.asarray(keep)
    seg = np.clip(np.searchsorted(kept, np.arange(len(w)), side="right") - 1, 0, max(len(kept) - 2, 0))
    if len(kept) < 2:
        return w[kept], 0.0
    far = _segment_distance(w, w[kept[seg]], w[kept[seg + 1]]).max()
    return w[kept], float(far)


def _knot_intervals(steps: np.ndarray) -> np.ndarray:
    """Knot intervals of the default quintic: the chord lengths ``steps``, each floored
    at ``SHORT_GAP_RATIO`` times the shorter of its neighbouring chords.

    With chord-length knots a gap ``h`` much shorter than its neighbours is crossed at
    ``|q'| = 1`` in the gap's own direction (round-off, for near-duplicates); the
    spline, C4 across the gap, turns into it over an interval of length ``h`` and the
    continuity carries that turn into both neighbouring pieces as a swing outside the
    waypoints.  With the floor the parameter moves slowly through the gap
    (``|q'| ~ h / du``), the turn costs no curvature at ordinary speed and the
    neighbours keep their shape.  A gap no shorter than ``SHORT_GAP_RATIO`` times its
    neighbours keeps its chord length, and the conditioning of the fit does not depend
    on ``h`` (figures: ``docs/decisions.md``, "Knot floor for short gaps").
    """
    du = steps.copy()
    if len(steps) > 1:
        neighbour = np.minimum(np.r_[np.inf, steps[:-1]], np.r_[steps[1:], np.inf])
        du = np.maximum(steps, SHORT_GAP_RATIO * neighbour)
    return du


def _check_waypoints(waypoints, merge_tol) -> tuple[np.ndarray, float]:
    """``waypoints`` as a finite (n >= 2, dof >= 1) float array with close ones merged
    (:func:`_merge_close`); returns ``(kept, merge distance)``."""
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
    tol = _positive("merge_tol", merge_tol)
    if tol < MIN_MERGE_TOL:
        raise InvalidInputError(f"merge_tol must be >= {MIN_MERGE_TOL} rad, got {tol}")
    kept, far = _merge_close(w, tol)
    if len(kept) < 2:
        same = "are identical" if (w == w[0]).all() else (
            f"lie within merge_tol = {tol:g} rad of the first, which is also the last")
        raise InvalidInputError(
            f"all {n} waypoints {same}: the path has zero length, so there is no motion to retime")
    return kept, far


def _check_position_limits(position_limits, w: np.ndarray, original) -> tuple[np.ndarray, np.ndarray]:
    """``(lower, upper)``, shape (dof,) each; every waypoint inside, else the first outside is named."""
    from .limits import _as_range

    try:
        lo, hi = _as_range(position_limits, w.shape[1])
    except InvalidInputError as e:
        raise InvalidInputError(f"position_limits: {e}") from None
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

#: :meth:`JointPath.piece_enclosure` bounds each polynomial piece on this many equal parts.
ENCLOSURE_PARTS = 4


@functools.cache
def _power_to_bernstein(degree: int, parts: int = ENCLOSURE_PARTS) -> np.ndarray:
    """The matrix taking a polynomial's power-basis coefficients on ``[0, 1]`` (``t^j``,
    ``j = 0..degree``) to its Bernstein coefficients on each of ``parts`` equal parts of
    ``[0, 1]``, stacked: ``(parts * (degree + 1), degree + 1)``.

    On the part ``[s, s + w]`` the polynomial is ``sum_m c_m t^m`` with ``c_m = sum_(j >= m)
    C(j, m) s^(j - m) w^m a_j`` (``t`` in ``[0, 1]``), and its Bernstein coefficients are
    ``b_i = sum_(m <= i) C(i, m) / C(degree, m) c_m``."""
    n = degree + 1
    bern = np.array([[math.comb(i, m) / math.comb(degree, m) if m <= i else 0.0 for m in range(n)]
                     for i in range(n)])
    w = 1.0 / parts
    out = np.vstack([bern @ np.array([[math.comb(j, m) * (p * w) ** (j - m) * w**m if j >= m else 0.0
                                       for j in range(n)] for m in range(n)]) for p in range(parts)])
    out.flags.writeable = False  # (kept per degree)
    return out


def _corner_pattern(degree: int) -> np.ndarray:
    """The knots of a corner's blend on [-1, 1] (times ``rho``, around the corner's ``s``).

    ``3 d - 1`` of them (:func:`_knots_per_corner`), symmetric, with a wide gap in
    the middle: the knots of each side run from 0.8 to 1, denser outwards (plus
    a knot at 0 when their number is odd).  One polynomial piece then turns
    the corner, and the blend uses its whole width.  Measured on a right-angle
    corner of the quintic, per unit ``rho``, against 14 uniform knots: largest
    ``|q''|`` 0.87 instead of 3.1, ``|q'''|`` 1.9 instead of 15.8 (the passing
    distance grows from 0.07 to 0.23, so under a binding ``max_deviation`` the
    blend is narrower, but no sharper).
    """
    m = _knots_per_corner(degree)
    n = m // 2
    side = 1.0 - 0.2 * (np.arange(n - 1, -1, -1) / (n - 1)) ** 2  # 0.8 .. 1
    return np.r_[-side[::-1], [0.0] * (m % 2), side]


def _knots_per_corner(degree: int) -> int:
    """``3 d - 1`` knots per corner give ``2 d`` Greville points made of that
    corner's knots alone, ``d`` on each side, so that every window of ``d + 1``
    control points that straddles the corner uses only those points."""
    return 3 * degree - 1


@functools.cache
def _corner_shape(degree: int) -> float:
    """``a`` of the unit corner (knots :func:`_corner_pattern` around 0).

    The spline at the corner's own parameter is ``W + a rho (e_out - e_in)``, i.e.
    at distance ``a rho |e_out - e_in|`` from the waypoint: by the symmetry of the
    knots the two sides' control points have equal weights.
    """
    d = degree
    tau = _corner_pattern(d)
    t = np.r_[np.full(d + 1, -10.0), tau, np.full(d + 1, 10.0)]  # far ends do not matter
    xi = sliding_window_view(t[1:-1], d).mean(axis=1)
    hinge = BSpline(t, np.maximum(xi, 0.0), d)  # sum of the right side's weights x distance
    return float(hinge(0.0))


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
    """B-spline of degree ``d`` with knots ``s_i + rho_i * _corner_pattern(d)`` per corner.

    ``rho[i]`` belongs to interior waypoint ``i + 1``.  Returns ``(spline, t, xi)``.
    """
    tau = _corner_pattern(d)
    inner = [c.s[i + 1] + r * tau for i, r in enumerate(rho)]
    for i, k in enumerate(inner):
        if not (np.diff(k) > 0).all():  # a blend below the parameter's rounding there
            rho_min = 16.0 * np.spacing(abs(c.s[i + 1])) / np.diff(tau).min()  # knots 16 roundings apart
            raise InvalidInputError(
                f"the corner blend at waypoint {i + 1} would be {rho[i]:.3g} rad wide, below the rounding of "
                f"the path parameter there (u = {c.s[i + 1]:.6g}): its knots coincide; use a max_deviation "
                f"at least {rho_min / rho[i]:.1g} times as large")
    t = np.r_[np.full(d + 1, c.s[0]), *inner, np.full(d + 1, c.s[-1])]
    xi = sliding_window_view(t[1:-1], d).mean(axis=1)  # Greville abscissae, (G)
    xi[0], xi[-1] = c.s[0], c.s[-1]  # exactly: clamped ends interpolate W[0] and W[-1]
    return BSpline(t, c.gamma(xi), d), t, xi


def _curved_spans(c: _Corners, t: np.ndarray, xi: np.ndarray, d: int) -> np.ndarray:
    """The spans that are not on the polyline: rows ``(u_lo, u_hi, i)``, ``i`` the corner.

    By (G), a span whose window of ``d + 1`` Greville points lies on one segment
    is that segment.  The others straddle exactly one corner (the blends of
    neighbouring corners are kept apart, :data:`ZONE_FRACTION`), with all their
    control points on its two adjacent segments.
    """
    win = sliding_window_view(xi, d + 1)  # span k = [t_{k+d}, t_{k+d+1}] uses row k
    lo, hi = win[:, 0], win[:, -1]
    interior = c.s[1:-1]
    first = np.searchsorted(interior, lo, side="right")  # corners strictly inside (lo, hi)
    count = np.searchsorted(interior, hi, side="left") - first
    if (count > 1).any():  # the construction keeps blends apart: a bug if not
        raise AssertionError("a B-spline window straddles two corners")
    rows = np.flatnonzero(count == 1)
    spans = np.c_[t[rows + d], t[rows + d + 1], first[rows]]
    return spans[spans[:, 1] > spans[:, 0]]


@functools.cache
def _bezier_terms(d: int) -> tuple:
    """The map of :func:`_bernstein` from Taylor coefficients ``c_j`` to Bezier points
    ``b_i = sum_k B_ik sum_j S_kj c_j`` as its nonzero terms ``(j, w)``, ``w[i] = B_ik S_kj``,
    in the order of ``(k, j)``: ``S`` shifts the expansion point from the middle of the
    interval to its start, ``S_kj = C(j, k) (-1/2)^(j - k)`` for ``j >= k``, ``B`` maps to the
    Bernstein basis, ``B_ik = C(i, k) / C(d, k)`` for ``k <= i``."""
    from math import comb

    terms = []
    for k in range(d + 1):
        to_bern = np.array([comb(i, k) / comb(d, k) if k <= i else 0.0 for i in range(d + 1)])
        for j in range(k, d + 1):
            w = to_bern * (comb(j, k) * (-0.5) ** (j - k))
            w.flags.writeable = False
            terms.append((j, w[None, :, None]))
    return tuple(terms)


def _bernstein(derivs: list, a: np.ndarray, b: np.ndarray, d: int) -> np.ndarray:
    """Bezier control points of the polynomial pieces on ``[a_p, b_p]``, shape (P, d + 1, dof),
    of the spline ``derivs[0]`` (``derivs``: :func:`_derivative_splines`).

    Each interval lies inside one knot span.  Taylor coefficients at the midpoint
    (exact for a polynomial of degree ``d``) are shifted to the interval's start
    and mapped to the Bernstein basis, ``b_i = sum_{k <= i} C(i, k) / C(d, k) a_k``
    (:func:`_bezier_terms`, summed term by term).
    """
    from math import factorial

    h, m = b - a, 0.5 * (a + b)
    # Taylor coefficients c_k h^k in tau - 1/2, tau in [0, 1]: (P, d + 1, dof)
    c = np.stack([derivs[k](m) / factorial(k) * (h**k)[:, None] if k else derivs[0](m)
                  for k in range(d + 1)], axis=1)
    out = np.zeros_like(c)
    for j, w in _bezier_terms(d):
        out += w * c[:, None, j, :]
    return out


def _segment_distance(P: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points ``P`` (..., dof) to the segments ``[a, b]`` (broadcast)."""
    ab = b - a
    f = np.clip(np.einsum("...n,...n->...", P - a, ab) / np.einsum("...n,...n->...", ab, ab), 0.0, 1.0)
    return np.linalg.norm(P - (a + f[..., None] * ab), axis=-1)


#: Sub-intervals per curved knot span for :func:`_deviation_bounds` (4: the bound is
#: within a few percent of the true largest distance).
BOUND_PIECES = 4


def _deviation_bounds(c: _Corners, derivs: list, spans: np.ndarray, d: int) -> np.ndarray:
    """Proven upper bound, per interior waypoint, of the blend's distance to the polyline
    (the spline ``derivs[0]``; ``derivs``: :func:`_derivative_splines`).

    Each curved span is cut into ``BOUND_PIECES`` intervals and written in
    Bezier form; each piece lies in the hull of its ``d + 1`` Bezier points (H).
    The distance to a segment is a convex function, so on that hull it is at
    most its largest value at the points; the piece's distance to the polyline
    is at most the smaller of these maxima for the corner's two segments.
    """
    bound = np.zeros(len(c.s) - 2)
    if not len(spans):
        return bound
    f = np.linspace(0.0, 1.0, BOUND_PIECES + 1)
    lo = (spans[:, :1] + (spans[:, 1:2] - spans[:, :1]) * f[:-1]).ravel()
    hi = (spans[:, :1] + (spans[:, 1:2] - spans[:, :1]) * f[1:]).ravel()
    corner = np.repeat(spans[:, 2].astype(int), BOUND_PIECES)
    B = _bernstein(derivs, lo, hi, d)  # (P, d + 1, dof)
    w = c.w
    seg_in = _segment_distance(B, w[corner][:, None], w[corner + 1][:, None]).max(axis=1)
    seg_out = _segment_distance(B, w[corner + 1][:, None], w[corner + 2][:, None]).max(axis=1)
    np.maximum.at(bound, corner, np.minimum(seg_in, seg_out))
    return bound


def _corner_radii(c: _Corners, max_deviation: float, d: int) -> np.ndarray:
    """First guess of the blend half-width ``rho`` per corner.

    With ``a`` from :func:`_corner_shape`, the blend passes the waypoint at
    ``a rho |e_out - e_in|``; ``rho`` makes that ``max_deviation``, capped at
    ``ZONE_FRACTION`` of each adjacent segment.  :meth:`JointPath._blend` then
    shrinks it where the proven distance bound is larger.  A straight-on corner
    (cos = 1 in floating point) gets the segment caps: it still has its blend, so
    that no window of control points straddles two corners (the proof's
    premise), but the blend is straight.
    """
    a = _corner_shape(d)
    gap = np.sqrt(np.maximum(0.0, 2.0 - 2.0 * c.cos))  # |e_out - e_in|
    with np.errstate(divide="ignore"):
        rho = np.minimum.reduce([ZONE_FRACTION * c.L[:-1], ZONE_FRACTION * c.L[1:],
                                 max_deviation / (a * gap)])
    return rho


class _PathBase:
    """What both path types share: ``dof`` from the waypoints, ``length`` from the interval."""

    waypoints: np.ndarray

    @property
    def dof(self) -> int:
        return int(self.waypoints.shape[1])

    @property
    def length(self) -> float:
        u0, uf = self.interval
        return uf - u0


class JointPath(_PathBase):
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
        waypoints' for the default spline; for a corner blend the waypoints' and,
        per bending corner, the blend's ends and its middle piece's ends.  Dense
        limit checks cut their pieces here.
    corner_radii : ndarray, shape (n - 2,), optional
        Corner blend only: half-width ``rho`` [rad of ``u``] of the blend at each
        interior waypoint (0: straight on, not blended).
    deviation_bound : float, optional
        Corner blend only: a proven upper bound of the distance [rad] from any
        point of the path to the polyline through the given waypoints (those
        merged away included).
    derivatives : list, optional
        ``[spline, spline', ..., spline^(k)]`` as B-splines, if already at hand
        (the corner blend's bound needs them); computed from ``spline`` if not given.

    Attributes
    ----------
    merged : int
        Waypoints dropped by :meth:`from_waypoints`' merge (``merge_tol``); 0 for
        a path built otherwise.
    merge_distance : float
        [rad] Bound of the distance between the polyline through ``waypoints``
        (the kept ones) and the one through all given waypoints; 0 if none merged.
    """

    def __init__(self, spline: BSpline, waypoints: np.ndarray, knots_u: np.ndarray, *,
                 corner_radii: np.ndarray | None = None, deviation_bound: float | None = None,
                 derivatives: list | None = None, line: np.ndarray | None = None):
        self._spline = spline
        # the constant q' of a path that is one straight segment (``spline`` is then that line
        # to rounding): its derivatives are evaluated as such (see _line_derivative)
        self._line = line
        derivatives = _derivative_splines(spline) if derivatives is None else derivatives
        self._derivs, self._ends = _piecewise_polynomials(derivatives, waypoints[[0, -1]])
        self._pair = _velocity_acceleration(self._derivs)
        self.waypoints = waypoints
        self.knots_u = knots_u
        self.corner_radii = corner_radii
        self.deviation_bound = deviation_bound
        self.merged = 0
        self.merge_distance = 0.0

    def __setstate__(self, state: dict) -> None:
        # unpickling: fresh copies of the spline's arrays, since a deserialiser may
        # hand back unaligned buffers (Dask's do), which scipy's compiled evaluation
        # refuses ("Expected a 1-dim C contiguous array")
        self.__dict__.update(state)
        self.__dict__.setdefault("_line", None)  # (a path pickled before it had one: evaluated as a spline)
        sp = self._spline
        spline = BSpline(np.array(sp.t, dtype=float), np.array(sp.c, dtype=float), sp.k)
        self._spline = spline
        self._derivs, self._ends = _piecewise_polynomials(_derivative_splines(spline), self.waypoints[[0, -1]])
        self._pair = _velocity_acceleration(self._derivs)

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
        degree: int = 5,
        merge_tol: float | None = None,
    ) -> "JointPath":
        """A path through or along waypoints, parametrised by joint-space arc length.

        With only ``waypoints`` (the default): a quintic spline through every
        waypoint.  The path parameter ``u`` is the cumulative joint-space distance
        between waypoints (the chord length, [rad]), so ``u`` starts at 0 and ends
        at about the polyline length, and ``|q'(u)|`` stays close to 1; a gap
        shorter than a tenth of its shorter neighbour (``SHORT_GAP_RATIO``) is
        given a tenth of it in ``u`` instead (crossed at ``|q'| < 1``), so that the
        spline does not swing out around it (:func:`_knot_intervals`).  The spline is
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
            proven per corner (the hull bound of :func:`_deviation_bounds`; the
            waypoint distance is evaluated exactly, no sampling), and the
            largest bound is recorded in ``deviation_bound``.  ``None``:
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

        merge_tol : float
            [rad] Waypoint hygiene, the first step of both constructions: a
            waypoint closer than ``merge_tol`` (Euclidean joint-space distance)
            to the last kept one is merged into it (:func:`_merge_close`); the
            first and last waypoints are always kept, so the path starts and
            ends exactly at ``W[0]`` and ``W[-1]``.  Default: :data:`MERGE_TOL`
            (1e-3 rad); with a corner blend and ``max_deviation``, the larger of
            that and ``BLEND_MERGE_FRACTION * max_deviation`` (a quarter of it).  At least
            :data:`MIN_MERGE_TOL` (1e-9 rad).  With a corner blend and
            ``max_deviation``, the tolerance used is at most ``max_deviation / 2``,
            and the blend is built within ``max_deviation`` minus the merge's
            distance, so the path stays within ``max_deviation`` of the polyline
            through *all* given waypoints.  ``merged`` on the
            path counts the dropped waypoints, ``merge_distance`` bounds how far
            the kept polyline is from the given one.

        Why merge: two waypoints ``h`` apart make the path traverse a piece of
        length ``h`` between two pieces of ordinary length.  The quintic, C4
        across that piece, must leave it along the chord between the two
        points, whose direction is round-off when ``h`` is tiny, so it swings
        out (whatever ``h``; ``docs/decisions.md``, "Merge consecutive waypoints"), and below
        about 1e-9 rad its fit is numerically singular.  A corner blend may
        take at most ``ZONE_FRACTION`` of each segment, so the corners on both
        sides of the short segment become nearly sharp (curvature about
        ``1 / h``) and the motion must almost stop twice.  Points that close
        carry no geometry a controller can follow, so they are one waypoint.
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
        blend = max_deviation is not None or position_limits is not None or is_valid is not None
        delta = np.inf if max_deviation is None else _positive("max_deviation", max_deviation, True)
        if merge_tol is None:
            merge_tol = max(MERGE_TOL, BLEND_MERGE_FRACTION * delta) if blend and delta < np.inf else MERGE_TOL
        if blend and delta < np.inf:
            merge_tol = min(_positive("merge_tol", merge_tol), max(0.5 * delta, MIN_MERGE_TOL))
        w, far = _check_waypoints(waypoints, merge_tol)
        merged = len(np.asarray(waypoints, dtype=float)) - len(w)
        if not blend:
            return cls._quintic(w)._merged(merged, far)
        box = None if position_limits is None else _check_position_limits(position_limits, w, waypoints)
        if is_valid is not None and not callable(is_valid):
            raise InvalidInputError(f"is_valid must be a callable q -> bool, got {is_valid!r}")
        step = _positive("check_step", check_step)
        for name, v, lo, hi in (("max_tightenings", max_tightenings, 0, None), ("degree", degree, 3, 5)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo or (hi and v > hi):
                raise InvalidInputError(f"{name} must be an integer in [{lo}, {hi or 'inf'}], got {v!r}")
        corners = _Corners(w)
        delta -= far  # the kept polyline is within `far` of the given one
        rho = _corner_radii(corners, delta, int(degree))
        for _ in range(int(max_tightenings) + 1):
            path, spans = cls._blend(corners, rho, int(degree), delta, box)
            path._merged(merged, far)
            if is_valid is None:
                return path
            bad = _first_invalid_per_corner(path, spans[corners.cos[spans[:, 2].astype(int)] < 1.0],
                                            is_valid, step)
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
        """The default path: a quintic interpolating spline by chord length, short gaps
        given the knot interval :func:`_knot_intervals` floors them to."""
        dof = w.shape[1]
        with np.errstate(over="ignore", invalid="ignore"):
            steps = np.linalg.norm(np.diff(w, axis=0), axis=1)
        if not np.isfinite(steps).all():
            raise InvalidInputError("waypoints are so large that the path length overflows")
        du = _knot_intervals(steps)
        u = np.r_[0.0, np.cumsum(du)]
        d0 = (w[1] - w[0]) / du[0]
        d1 = (w[-1] - w[-2]) / du[-1]
        zero = np.zeros(dof)
        spline = make_interp_spline(u, w, k=5, bc_type=([(1, d0), (2, zero)], [(1, d1), (2, zero)]))
        # a joint with the same value at every waypoint stays exactly still
        # (the solve leaves ~1e-16 ripples; equal coefficients give zero derivatives)
        still = np.ptp(w, axis=0) == 0
        spline.c[:, still] = w[0, still]
        # two waypoints: the quintic with these end conditions is the line itself
        return cls(spline, w, u, line=d0 if len(w) == 2 else None)

    @classmethod
    def _blend(cls, corners: _Corners, rho: np.ndarray, d: int, delta: float, box):
        """The corner blend for radii ``rho``, its guarantee verified; returns ``(path, spans)``.

        ``rho`` is shrunk (in place) where rounding makes a proven bound exceed
        ``delta``; ``spans`` are the curved spans of :func:`_curved_spans`.
        """
        interior = corners.s[1:-1]
        for _ in range(60):
            spline, t, xi = _blend_spline(corners, rho, d)
            if box is not None:
                # the control points are convex combinations of waypoints inside the
                # box; clipping only removes rounding of the last bit
                spline.c[:] = np.clip(spline.c, box[0], box[1])
            spans = _curved_spans(corners, t, xi, d)
            derivs = _derivative_splines(spline)
            # margin for the rounding of the Bezier conversion (~1e-15 rad)
            bound = _deviation_bounds(corners, derivs, spans, d) + 1e-12
            # the distance at which the path passes each interior waypoint, exactly
            # (de Boor evaluation, no sampling)
            passing = np.linalg.norm(spline(interior) - corners.w[1:-1], axis=1) if len(interior) else bound
            worst = np.maximum(bound, passing)
            target = delta * (1.0 - 1e-9)  # so that another evaluation's rounding stays below delta
            over = worst > target
            if not over.any():
                break
            # a blend not capped by its segments scales with rho (its control points
            # are all its own), so one rescaling nearly always suffices
            rho[over] *= np.minimum(target / worst[over], 1.0 - 1e-9)
        else:  # pragma: no cover - the rescaling converges geometrically
            raise AssertionError("corner blend: the deviation bound did not converge")
        # dense checks (and retime's default grid, two cells per piece) cut where
        # the curvature changes character: at each bending blend's ends, where its
        # middle piece starts and ends, and at the waypoint.  Not at every knot:
        # the short outer spans only ramp the curvature up (q'' is C3 across them),
        # and cutting at all 14 knots per corner measured 0.8 % shorter motions
        # for twice the solve time on 30 RRT-like Panda paths, and 30,000 grid
        # cells on a 1000-waypoint walk.  (A straight-on blend is a straight line.)
        m = _knots_per_corner(d)
        inner = _corner_pattern(d)[[0, m // 2 - 1, m - m // 2, m - 1]]  # -1, -0.8, 0.8, 1
        bending = corners.cos < 1.0
        cuts = (interior[bending, None] + rho[bending, None] * inner).ravel()
        knots = np.unique(np.r_[corners.s[0], cuts, interior, corners.s[-1]])
        path = cls(spline, corners.w, knots, corner_radii=rho.copy(),
                   deviation_bound=float(bound.max(initial=0.0)), derivatives=derivs)
        return path, spans

    def _merged(self, merged: int, distance: float) -> "JointPath":
        """Record the waypoint merge (:func:`_merge_close`); the deviation bound then
        holds against the polyline through every given waypoint."""
        self.merged = int(merged)
        self.merge_distance = float(distance)
        if self.deviation_bound is not None:
            self.deviation_bound += self.merge_distance
        return self

    def position_enclosure(self):
        """``(lower, upper)`` per joint, shape (dof,): bounds the path never leaves.

        A B-spline lies in the convex hull of its coefficients, so their range per
        joint encloses the path; cheap, and tight enough to settle most position
        checks without :meth:`position_extremes`' root finding.
        """
        sp = self._spline
        c = sp.c[: len(sp.t) - sp.k - 1]  # (entries past that count are not used by the spline)
        return c.min(axis=0), c.max(axis=0)

    def piece_enclosure(self):
        """``(lower, upper)`` per joint, shape (dof,): bounds the path never leaves, tighter
        than :meth:`position_enclosure`'s.

        A polynomial lies in the convex hull of its Bezier (Bernstein) coefficients, which
        its Taylor coefficients give by a fixed linear map; each piece is bounded on
        :data:`ENCLOSURE_PARTS` equal parts (the spline's coefficients after inserting knots
        there, so the range lies inside the spline's and closes in on the path's).
        Computed from the rounded Taylor coefficients, the bounds hold up to rounding (~1e-15
        relative), far below :data:`jointtime.limits.POSITION_TOL`.
        """
        pp = self._derivs[0]
        k = pp.c.shape[0] - 1
        # Taylor coefficient of (u - u_i)^j times the piece's length^j: the power basis on [0, 1]
        power = pp.c[::-1] * np.diff(pp.x)[None, :, None] ** np.arange(k + 1)[:, None, None]
        bezier = (_power_to_bernstein(k) @ power.reshape(k + 1, -1)).reshape(-1, self.dof)  # every part's
        return bezier.min(axis=0), bezier.max(axis=0)

    def position_extremes(self):
        """``((qmin, u_of_min), (qmax, u_of_max))`` per joint over the whole path, each shape (dof,).

        Exact up to rounding: a spline's extremes are at the ends or where its
        derivative (a spline of one degree less) vanishes, and those roots are
        found piece by piece as polynomial roots (``scipy.interpolate.PPoly``), all
        joints at once: the derivative's Taylor coefficients at the left end of
        each piece are its derivatives there.
        """
        u0, uf = self.interval
        roots = list(self._derivs[1].roots(extrapolate=False))  # q' as piecewise polynomials, per joint
        r = np.concatenate(roots)
        joint = np.repeat(np.arange(self.dof), [len(x) for x in roots])
        inside = (r >= u0) & (r <= uf)
        u = np.concatenate(([u0, uf], r[inside]))
        q = self(u)
        # each joint looks at the two ends and its own critical points (the others masked out,
        # so that the first of equal extremes is the same one in the same order)
        own = np.ones((len(u), self.dof), dtype=bool)
        own[2:] = joint[inside, None] == np.arange(self.dof)
        lo, hi = np.where(own, q, np.inf).argmin(axis=0), np.where(own, q, -np.inf).argmax(axis=0)
        j = np.arange(self.dof)
        return (q[lo, j], u[lo]), (q[hi, j], u[hi])

    @property
    def interval(self) -> tuple[float, float]:
        """``(u0, uf)``, the range of the path parameter."""
        return float(self.knots_u[0]), float(self.knots_u[-1])

    def __call__(self, u, order: int = 0) -> np.ndarray:
        """Evaluate ``d^order q / du^order`` at ``u``; returns shape (len(u), dof)."""
        u, at_start, at_end = _path_points(u, order, self.interval)
        q = self._derivs[order](u).reshape(u.size, self.dof) if self._line is None else self._line_derivative(u, order)
        return self._pin_ends(q, order, u, at_start, at_end)

    def _line_derivative(self, u: np.ndarray, order: int) -> np.ndarray:
        """``d^order q / du^order`` of a straight segment at ``u``: ``q_0 + (u - u_0) q'``, ``q'``,
        then zeros (the spline's own pieces give the same to rounding, at several times the cost
        on the dense checks' thousands of samples; the callers pin the ends to the spline's)."""
        if order == 0:
            return self.waypoints[0] + (u - self.interval[0])[:, None] * self._line
        out = np.zeros((u.size, self.dof))
        if order == 1:
            out[:] = self._line
        return out

    def _pin_ends(self, q: np.ndarray, order, u: np.ndarray, at_start: bool, at_end: bool) -> np.ndarray:
        """``q`` (derivative ``order`` at ``u``, or the derivatives of a slice of orders) with the
        ends' values exactly (see :func:`_piecewise_polynomials`) where ``u`` is at them."""
        if at_start:
            q[u <= self.interval[0]] = self._ends[order, 0]
        if at_end:
            q[u >= self.interval[1]] = self._ends[order, 1]
        return q

    def velocity_acceleration(self, u) -> tuple[np.ndarray, np.ndarray]:
        """``(self(u, 1), self(u, 2))``, the same numbers from one pass over the pieces (the
        acceleration limits and the checks ask for both at every set of samples)."""
        u, at_start, at_end = _path_points(u, 1, self.interval)
        if self._line is not None:
            return tuple(self._pin_ends(self._line_derivative(u, k), k, u, at_start, at_end) for k in (1, 2))
        both = self._pin_ends(self._pair(u).reshape(u.size, 2, self.dof), slice(1, 3), u, at_start, at_end)
        return both[:, 0].copy(), both[:, 1].copy()


def _first_invalid_per_corner(path: JointPath, spans: np.ndarray, is_valid, step: float) -> dict:
    """``{corner index: u}`` of the first failing ``is_valid`` sample in each blend of
    ``spans`` (the bending ones); key ``-1`` for a failing sample elsewhere, which is
    on the polyline itself."""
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


class ProtocolPath(_PathBase):
    """Any path with toppra's geometric-path protocol, seen as a :class:`JointPath`.

    toppra's paths (``toppra.SplineInterpolator``, ``toppra.PolynomialPath``,
    or any object with ``path_interval`` and ``__call__(s, order)``) answer
    ``(N, dof)`` for an array of ``s`` and ``(dof,)`` for a scalar; this
    adapter gives them :class:`JointPath`'s interface, so that
    :func:`jointtime.retime` accepts them unchanged.

    ``knots_u`` (where dense checks cut) are the path's own breakpoints when it
    exposes them (``ss_waypoints``, as toppra's spline interpolator does), else
    ``DEFAULT_PIECES`` equal pieces of the interval.  ``waypoints`` are the path
    at ``knots_u`` (used only to see which joints move).  Order 3 is passed on;
    toppra's interpolators stop at order 2, so a jerk query raises
    :class:`InvalidInputError` naming the path's type.
    """

    DEFAULT_PIECES = 100

    def __init__(self, path):
        self.base = path
        name = type(path).__name__
        try:
            u0, uf = (float(x) for x in np.asarray(path.path_interval, dtype=float).reshape(2))
        except (TypeError, ValueError) as e:
            raise InvalidInputError(f"{name}.path_interval must be two numbers (s0, sf): {e}") from e
        if not (np.isfinite(u0) and np.isfinite(uf) and uf > u0):
            raise InvalidInputError(f"{name}.path_interval must be finite with sf > s0, got ({u0}, {uf})")
        self._interval = (u0, uf)
        knots = getattr(path, "ss_waypoints", None)
        try:
            knots = np.unique(np.clip(np.asarray(knots, dtype=float).reshape(-1), u0, uf))
        except (TypeError, ValueError):
            knots = None
        if knots is None or knots.size < 2 or not np.isfinite(knots).all():
            knots = np.linspace(u0, uf, self.DEFAULT_PIECES + 1)
        self.knots_u = np.unique(np.r_[u0, knots, uf])
        q = self._eval(self.knots_u, 0)
        if q.ndim != 2 or q.shape[1] == 0:
            raise InvalidInputError(f"{name}({self.knots_u.size} positions) must return (N, dof), got shape {q.shape}")
        self.waypoints = q

    def _eval(self, u: np.ndarray, order: int) -> np.ndarray:
        name = type(self.base).__name__
        try:
            out = np.asarray(self.base(u, order), dtype=float)
        except Exception as e:  # the protocol does not promise every order
            need = (" (the jerk, and so jerk limits, need the path's third derivative: build the "
                    "path with jointtime.JointPath, or retime without jerk limits, Limits.without_jerk())"
                    if order == 3 else "")
            raise InvalidInputError(f"{name} cannot evaluate derivative order {order}{need}: {e}") from e
        out = out.reshape(u.size, -1)
        if not np.isfinite(out).all():
            raise InvalidInputError(f"{name} returned non-finite values at order {order}")
        return out

    def position_extremes(self, points: int = 64):
        """Like :meth:`JointPath.position_extremes`, but sampled (the path is a black box):
        ``points`` per piece between ``knots_u``, then each joint's extremes refined by
        a bounded scalar search around the best sample."""
        from scipy.optimize import minimize_scalar

        a, w = self.knots_u[:-1], np.diff(self.knots_u)
        u = np.unique(np.r_[(a[:, None] + w[:, None] * np.linspace(0, 1, points)).ravel(), self.knots_u])
        q = self(u)
        out = np.empty((4, self.dof))
        for j in range(self.dof):
            for row, sign in ((0, 1.0), (2, -1.0)):
                k = int(np.argmin(sign * q[:, j]))
                lo, hi = u[max(k - 1, 0)], u[min(k + 1, len(u) - 1)]
                res = minimize_scalar(lambda x, s=sign, j=j: s * self(x)[0, j], bounds=(lo, hi),
                                      method="bounded")
                if res.fun < sign * q[k, j]:  # the search found a more extreme value
                    out[row, j], out[row + 1, j] = sign * float(res.fun), float(res.x)
                else:
                    out[row, j], out[row + 1, j] = q[k, j], u[k]
        return (out[0], out[1]), (out[2], out[3])

    @property
    def interval(self) -> tuple[float, float]:
        return self._interval

    def __call__(self, u, order: int = 0) -> np.ndarray:
        """Evaluate ``d^order q / ds^order`` at ``u``; returns shape (len(u), dof)."""
        u = _path_points(u, order, self.interval)[0]
        return self._eval(u, order) if u.size else np.zeros((0, self.dof))


def as_path(path) -> "JointPath | ProtocolPath":
    """``path`` itself if a :class:`JointPath`, else wrapped in :class:`ProtocolPath`.

    Raises :class:`InvalidInputError` if it has neither interface.
    """
    if isinstance(path, (JointPath, ProtocolPath)):
        return path
    if hasattr(path, "path_interval") and callable(path):
        return ProtocolPath(path)
    raise InvalidInputError(
        f"path must be a JointPath or follow toppra's geometric-path protocol (path_interval and "
        f"__call__(s, order)), got {type(path).__name__}"
    )
