"""Geometric joint-space paths ``q(u)``."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import BSpline, make_interp_spline

from .errors import InvalidInputError

#: Waypoints closer than this (Euclidean norm, [rad]) to the previous kept one are merged.
DUPLICATE_TOL = 1e-12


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


class JointPath:
    """A C4 geometric path through joint space, ``q(u)`` for ``u`` in ``interval``.

    Build one with :meth:`from_waypoints`.  Calling the path evaluates it or its
    derivatives with respect to the path parameter ``u``::

        path(u, order=0) -> (len(u), dof)   # q, q', q'', q''' for order 0..3

    Parameters
    ----------
    spline : scipy.interpolate.BSpline
        Vector-valued spline ``u -> q``; its coefficients have shape (n, dof).
    waypoints : ndarray, shape (n, dof)
        The points the path was built through (kept for reference and plots).
    knots_u : ndarray, shape (n,)
        Path parameter of each waypoint.
    """

    def __init__(self, spline: BSpline, waypoints: np.ndarray, knots_u: np.ndarray):
        self._spline = spline
        self._derivs = [spline] + [spline.derivative(m) for m in range(1, 4)]
        self.waypoints = waypoints
        self.knots_u = knots_u

    @classmethod
    def from_waypoints(cls, waypoints) -> "JointPath":
        """Interpolate waypoints with a quintic spline parametrised by chord length.

        The path parameter ``u`` is the cumulative joint-space distance between
        waypoints (the chord length, [rad]), so ``u`` starts at 0 and ends at the
        polyline length, and ``|q'(u)|`` stays close to 1.  The spline is quintic
        (C4, so jerk and its rate are continuous), passes through every
        waypoint in order, leaves the first waypoint along the chord to the
        second and arrives at the last along the last chord, with zero
        curvature ``q''`` at both ends.  Two waypoints give a straight line.
        A joint with the same value at every waypoint does not move: its
        derivatives are exactly zero.

        A waypoint closer than ``DUPLICATE_TOL`` [rad] to the last one kept is
        dropped (a repeated point carries no geometric information); the last
        waypoint is always kept, so the path ends exactly where asked.
        A path that comes back along itself (``A, B, A``) is allowed: the
        spline then has ``q'(u) = 0`` at the turning point, so every joint
        stops there whatever the path speed.

        Raises
        ------
        InvalidInputError
            If ``waypoints`` is not a finite (n, dof) array with ``n >= 2`` and
            ``dof >= 1``, or all its points are identical (zero-length path).
        """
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
