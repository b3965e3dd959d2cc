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
    velocity-limit curve ``log s(u)`` (eq. 20), +inf where unbounded.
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
    margin: np.ndarray
    pinned: np.ndarray

    def __len__(self) -> int:
        return len(self.u)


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

    def rows(self, pts: Points, lin, slack=None):
        """Rows ``L x <= log s + log margin - lc`` and each row's current ``|qdot| / v`` ratio."""
        keep = np.isfinite(pts.l_max)
        return pts.L[keep], (pts.l_max + np.log(pts.margin) - pts.lc)[keep], np.exp(lin[0] - pts.l_max)[keep]

    def ratio(self, pts_dq: np.ndarray, ddq: np.ndarray, sd: np.ndarray, sdd: np.ndarray):
        return (np.abs(pts_dq * sd[:, None]) / self.vmax).max(axis=1)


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
        self._cache = None  # row blocks that depend on the sample points only

    def linearisation_point(self, pts: Points, lin, slack=None) -> tuple[np.ndarray, np.ndarray]:
        """``(J_up, J_lo)``, shape (P, n_joints): slack values for the two rows.

        ``lin = (l, k)`` at the points is the iterate to linearise around;
        ``slack``, if given, replaces ``|g|`` as the paper's initial guess
        ``J^0``.  At pinned points ``J = |g|`` makes the row exact.
        """
        joints = self.joints
        a = self.amax[joints]
        l_cap = np.where(np.isfinite(pts.l_max), pts.l_max, 20.0)
        floor = a[None, :] * np.exp(-2.0 * l_cap)[:, None]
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

    def rows(self, pts: Points, lin, slack=None):
        """All rows (eq. 30) and each row's current value ``+-qddot_j / a_j``, ordered (sign, joint, point)."""
        J_up, J_lo = self.linearisation_point(pts, lin, slack)
        jj = self.joints
        nj, P = len(jj), len(pts)
        a, b = pts.dq[:, jj], pts.ddq[:, jj]
        g0 = b + a * pts.kc[:, None]  # g = a K x + g0
        am = self.amax[jj][None, :] * pts.margin[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            coef = np.stack([a / J_up, -a / J_lo])  # (2, P, nj)
            h = np.stack([1.0 + np.log(am / J_up) - 2.0 * pts.lc[:, None] - g0 / J_up,
                          1.0 + np.log(am / J_lo) - 2.0 * pts.lc[:, None] + g0 / J_lo])
        acc = (g0 + a * (lin[1] - pts.kc)[:, None]) * np.exp(2.0 * lin[0])[:, None] / self.amax[jj]
        score = np.stack([acc, -acc])
        keep = ((np.abs(a) + np.abs(b)) > _TINY)[None] & (np.stack([J_up, J_lo]) > 0)
        # reorder to (sign, joint, point) so that one block is one joint's rows
        coef, h, score, keep = (np.transpose(v, (0, 2, 1)).ravel() for v in (coef, h, score, keep))
        if self._cache is None or self._cache[0] is not pts:
            self._cache = (pts, sp.vstack([2.0 * pts.L] * (2 * nj), format="csr"),
                           sp.vstack([pts.K] * (2 * nj), format="csr"))
        _, L_rep, K_rep = self._cache
        G = L_rep + sp.diags(np.where(keep, coef, 0.0)) @ K_rep
        idx = np.flatnonzero(keep)
        return G[idx], h[idx], score[idx]

    def ratio(self, dq: np.ndarray, ddq: np.ndarray, sd: np.ndarray, sdd: np.ndarray):
        acc = dq * sdd[:, None] + ddq * (sd**2)[:, None]
        return (np.abs(acc) / self.amax).max(axis=1)


def kinematic_constraints(limits: Limits) -> list:
    """The constraint objects for joint velocity and acceleration limits."""
    return [JointVelocity(limits.velocity), JointAcceleration(limits.acceleration)]
