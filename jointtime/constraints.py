"""Constraint kinds: each turns the limits into sparse QP rows at sample points.

Two shapes cover the kinematic (and, later, the dynamic) limits of an arm:

- first order, ``lo <= udot a(u) <= hi``: joint velocity (``a = q'``);
- second order, ``lo <= udot^2 (a(u) k + b(u)) <= hi``: joint acceleration
  (``a = q'``, ``b = q''``, paper eqs. 7-9); joint torque has the same form.

A constraint object gives, for the sample points ``pts`` (a :class:`Points`):

- ``rows(pts, lin)``: linear rows ``G x <= h`` valid for the current SCP
  iterate ``lin`` (exact for first order; the DC linearisation for second order),
  and each row's value at the iterate relative to its bound (the SCP keeps
  rows far from their bound out of the QP while they stay satisfied),
- ``ratio(pts, sd, sdd)``: the true worst ``|value| / bound`` per point for a
  given ``(udot, uddot)``, used for feasibility checks and refinement.

Adding a kind of limit means adding one class here and listing it in
:func:`kinematic_constraints`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .limits import Limits

#: Joint motion coefficients below this are treated as "joint not moving here".
_TINY = 1e-14


@dataclass(frozen=True)
class Points:
    """Sample points along the path where constraints are imposed.

    ``seg``/``tau`` locate each point (segment index, offset into the segment);
    ``dq``/``ddq`` are ``q'(u), q''(u)`` there, shape (P, dof); ``L, lc, K, kc``
    are the affine maps ``l = L x + lc`` and ``k = K x + kc``.  ``l_max`` is the
    velocity-limit curve ``log s(u)`` (eq. 20), +inf where unbounded; ``l_cap``
    is ``l_max`` capped by a speed the motion can never reach (finite everywhere).
    ``margin`` (<= 1) multiplies every bound at a point: the refinement lowers
    it in cells whose limits are exceeded between the points.  ``pinned``
    marks points whose ``k`` the equalities fix (inside a rest ramp, at a
    moving boundary node), where linearising at the exact ``|g|`` is exact.
    """

    seg: np.ndarray
    tau: np.ndarray
    u: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    L: sp.csr_matrix
    lc: np.ndarray
    K: sp.csr_matrix
    kc: np.ndarray
    l_max: np.ndarray
    l_cap: np.ndarray
    margin: np.ndarray
    pinned: np.ndarray

    def __len__(self) -> int:
        return len(self.u)

    @property
    def pattern(self):
        """``(cols, Lv, Kv, nnz)``: each point's ``L`` row pattern (a superset of its ``K``
        row's) padded to a common width, with ``L`` and ``K`` values on it."""
        if "_pattern" not in self.__dict__:
            L, K = self.L, self.K
            nnz = np.diff(L.indptr)
            w = max(int(nnz.max(initial=0)), 1)
            cols = np.zeros((len(self), w), dtype=np.int64)
            valid = np.arange(w)[None, :] < nnz[:, None]
            cols[valid] = L.indices
            Lv = np.zeros((len(self), w))
            Lv[valid] = L.data
            Kv = np.asarray(K[np.arange(len(self))[:, None], cols].todense()) * valid
            object.__setattr__(self, "_pattern", (cols, Lv, Kv, nnz))
        return self.__dict__["_pattern"]


@dataclass(frozen=True)
class Rows:
    """Linear rows ``(alpha L_p + beta K_p) x <= h`` on sample points ``p``.

    Every row a constraint emits is a combination of the affine maps of ``l``
    and ``k`` at one point, so rows are stored by their point and two
    coefficients; :meth:`matrix` builds the sparse matrix of any subset.
    ``score`` is each row's value at the current iterate relative to its bound.
    """

    point: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    h: np.ndarray
    score: np.ndarray

    @staticmethod
    def concat(parts: list["Rows"]) -> "Rows":
        return Rows(*(np.concatenate([getattr(r, f) for r in parts]) for f in
                      ("point", "alpha", "beta", "h", "score")))

    def __len__(self) -> int:
        return len(self.h)

    def values(self, pts: Points, x: np.ndarray) -> np.ndarray:
        """``G x`` for every row (without building ``G``)."""
        Lx, Kx = pts.L @ x, pts.K @ x
        return self.alpha * Lx[self.point] + self.beta * Kx[self.point]

    def matrix(self, pts: Points, select: np.ndarray, nx: int) -> sp.csr_matrix:
        """CSR matrix of the rows ``select`` (index or boolean mask)."""
        cols, Lv, Kv, nnz = pts.pattern
        p = self.point[select]
        data = self.alpha[select][:, None] * Lv[p] + self.beta[select][:, None] * Kv[p]
        valid = np.arange(cols.shape[1])[None, :] < nnz[p][:, None]
        indptr = np.r_[0, np.cumsum(nnz[p])]
        return sp.csr_matrix((data[valid], cols[p][valid], indptr), shape=(len(p), nx))


def velocity_limit_curve(dq: np.ndarray, vmax: np.ndarray) -> np.ndarray:
    """``log s(u) = min_j log(vmax_j / |q'_j(u)|)`` (eq. 20, per joint); +inf if unbounded."""
    with np.errstate(divide="ignore"):
        r = np.where(np.abs(dq) > _TINY, vmax / np.abs(dq), np.inf)
    return np.log(r.min(axis=1))


class JointVelocity:
    """``|q'_j(u) udot| <= v_j``: in log space the linear row ``l(u) <= log s(u)`` (eq. 19)."""

    name = "velocity"
    order = 1  # power of udot in the limited quantity

    def __init__(self, vmax: np.ndarray):
        self.vmax = vmax

    def rows(self, pts: Points, lin, slack=None) -> Rows:
        """Rows ``l <= log s + log margin`` (eq. 19), scored by the current ``|qdot| / v``."""
        p = np.flatnonzero(np.isfinite(pts.l_max))
        one = np.ones(len(p))
        return Rows(p, one, 0 * one, (pts.l_max + np.log(pts.margin) - pts.lc)[p],
                    np.exp(lin[0] - pts.l_max)[p])

    def ratio(self, dq: np.ndarray, ddq: np.ndarray, sd: np.ndarray, sdd: np.ndarray):
        return (np.abs(dq * sd[:, None]) / self.vmax).max(axis=1)


class JointAcceleration:
    """``|q'_j(u) uddot + q''_j(u) udot^2| <= a_j`` in difference-of-convex form.

    With ``g = q'' + q' k`` (linear in ``x``) the limit reads
    ``2 l + log|g| <= log a`` (eqs. 23-24).  The slack split (26) with the
    linearisation (29) of ``log J`` at ``J^k``, and the slack eliminated
    (``J = |g|`` at the optimum, notes section 2), gives two linear rows::

        +g / J^k + 2 l <= 1 + log(a / J^k)
        -g / J^k + 2 l <= 1 + log(a / J^k)          (eq. 30)

    Both are tangent planes of a convex function, so every iterate satisfies
    the true limit at the sample points.  ``J^k`` is the current ``|g|`` per
    sign, floored at ``a / s(u)^2``, the bound at the velocity limit: a tangent
    point above the velocity limit is never useful and a tiny ``J^k`` would
    freeze ``g`` near zero.
    """

    name = "acceleration"
    order = 2

    def __init__(self, amax: np.ndarray):
        self.amax = amax
        self.joints = np.flatnonzero(np.isfinite(amax))

    def linearisation_point(self, pts: Points, lin, slack=None) -> tuple[np.ndarray, np.ndarray]:
        """``(J_up, J_lo)``, shape (P, n_joints): slack values for the two rows.

        ``lin = (l, k)`` at the points is the iterate to linearise around;
        ``slack``, if given, replaces ``|g|`` as the paper's initial guess
        ``J^0``.  At pinned points ``J = |g|`` makes the row exact.
        """
        joints = self.joints
        a = self.amax[joints]
        floor = a[None, :] * np.exp(-2.0 * pts.l_cap)[:, None]
        g = pts.ddq[:, joints] + pts.dq[:, joints] * lin[1][:, None]
        # an iterate that breaks the limit (the first guess may) is linearised
        # at the bound at its own speed instead: the tangent at the speed it has
        with np.errstate(over="ignore"):
            cap = a[None, :] * np.exp(-2.0 * lin[0])[:, None]
        J_up, J_lo = np.minimum(g, cap), np.minimum(-g, cap)
        if slack is not None:
            J_up = J_lo = np.broadcast_to(np.asarray(slack, dtype=float), floor.shape)
        fixed = pts.pinned[:, None]
        J_up = np.where(fixed, np.abs(g), np.maximum(J_up, floor))
        J_lo = np.where(fixed, np.abs(g), np.maximum(J_lo, floor))
        return J_up, J_lo

    def rows(self, pts: Points, lin, slack=None) -> Rows:
        """The rows of eq. (30), two per point and joint, scored by the current ``+-qddot_j / a_j``."""
        J_up, J_lo = self.linearisation_point(pts, lin, slack)
        jj = self.joints
        a, b = pts.dq[:, jj], pts.ddq[:, jj]
        g0 = b + a * pts.kc[:, None]  # g = a K x + g0
        am = self.amax[jj][None, :] * pts.margin[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            beta = np.stack([a / J_up, -a / J_lo])  # (2, P, nj)
            h = np.stack([1.0 + np.log(am / J_up) - 2.0 * pts.lc[:, None] - g0 / J_up,
                          1.0 + np.log(am / J_lo) - 2.0 * pts.lc[:, None] + g0 / J_lo])
        acc = (g0 + a * (lin[1] - pts.kc)[:, None]) * np.exp(2.0 * lin[0])[:, None] / self.amax[jj]
        score = np.stack([acc, -acc])
        keep = ((np.abs(a) + np.abs(b)) > _TINY)[None] & (np.stack([J_up, J_lo]) > 0)
        point = np.broadcast_to(np.arange(len(pts))[None, :, None], keep.shape)
        return Rows(point[keep], np.full(int(keep.sum()), 2.0), beta[keep], h[keep], score[keep])

    def ratio(self, dq: np.ndarray, ddq: np.ndarray, sd: np.ndarray, sdd: np.ndarray):
        acc = dq * sdd[:, None] + ddq * (sd**2)[:, None]
        return (np.abs(acc) / self.amax).max(axis=1)


def kinematic_constraints(limits: Limits) -> list:
    """The constraint objects for joint velocity and acceleration limits."""
    return [JointVelocity(limits.velocity), JointAcceleration(limits.acceleration)]
