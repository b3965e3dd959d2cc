"""Sequential convex programming for the exponential time scaling (paper Sec. IV).

The loop (:func:`solve`) reads as its steps; its state is one :class:`_State`:

1. **linearise**: every limit emits its rows at the sample points, the order-2
   ones linearised around the current iterate (eqs. 29-30, see
   :mod:`jointtime.constraints`), and the objective gets its quadratic model;
2. **solve the QP** (eq. 31) on a working set of rows, adding any row the
   solution breaks at a point where it also breaks a limit (:func:`_solve_qp`).
   Around an infeasible iterate (the first guess, or after a refinement) the
   linearised rows, inner
   approximations, can have no common point although motions exist; the QP is
   then solved in elastic (phase-1) form with one shared slack until the slack
   vanishes;
3. **accept**: the new iterate, with a line search on the true traversal time
   (convex combinations of points of the linearised feasible set stay in it);
4. **check and refine**: limits must hold at every instant, not only at the
   sample points, so every feasible iterate that has settled (objective change
   below ``settle_tol``) is checked densely inside every cell; where a limit is
   exceeded, the worst point becomes a new sample point, the cell's bounds are
   tightened by the excess, and the loop goes on;
5. **decide**: converged (objective change below ``tol`` after a step the line
   search took; a refused step is followed by one more linearisation around the
   same point) or not.

Exits, each with its status in :class:`ScpInfo`: ``"converged"``,
``"max_iterations"`` (the last feasible iterate), ``"stopped early: ..."`` (a
QP failed after a feasible iterate: that iterate).  Every failure goes
through one decision, :func:`_no_motion`: TOPP-RA's reachability analysis on
the same limits says whether any motion exists (:class:`InfeasibleError`) or
our solver failed on a solvable problem (:class:`SolverError`, naming what was
tried).  After the loop a last dense check and, rest-to-rest, a provable
uniform slow-down remove a residual excess below ``refine_above``.
"""

from __future__ import annotations

import collections
import ctypes
import functools
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from . import constraints as cons
from .constraints import Points, Rows
from .errors import InfeasibleError, SolverError
from .qp import SOLVED, QPSolver
from .trajectory import DENSE_POINTS
from .scaling import EXP, RAMP_END, RAMP_START, ExponentialProfile, Parametrization, make_grid

OBJECTIVES = ("time", "paper")


@dataclass(frozen=True)
class Options:
    """Discretisation and solver options of the exponential methods.

    segments : int
        Uniform grid cells along the path (before refinement towards resting ends).
    ramp_fraction : float
        Length of a rest ramp cell relative to the path length.  Smaller means a
        steeper start (shorter motion, larger jerk at the standstill).
    grading : float
        Ratio of neighbouring cell lengths in the refinement towards a resting
        end (1.25: measured smoother and 0.3 % shorter than 2.0 at equal cost).
    interior_points : int
        Constraint sample points inside each cell, besides its nodes.
    objective : {"time", "paper"}
        ``"time"``: the exact traversal time ``sum int exp(-l) du`` (convex, a
        Newton model per iteration with a line search); ``"paper"``: eq. (28),
        squared log-distance to the velocity limit curve.
    initial_slack : None, float or array
        ``J^0`` of eq. (29) for the first iteration; ``None`` linearises around
        the first guess instead.  Like every slack value it is floored at
        ``a / s(u)^2``, the bound at the velocity limit (a tangent above the
        velocity limit is never useful), so guesses below that floor give
        identical runs.
    tol : float
        Relative change of the objective that ends the SCP.
    max_iterations : int
        SCP iterations (QP solves) allowed in total, refinement included.
    check_points : int
        Dense check samples per cell for the a posteriori limit check.  The
        default is the density of retime's final gate (``DENSE_POINTS``): every
        check of a run then reuses the limits' coefficients at one set of samples
        (24, with the converged iterate checked at 32 apart, took 1.015x the wall
        time on 60 small Panda paths; durations within 3e-5).
    max_refinements, refine_above : int, float
        Cells whose dense check exceeds a limit by more than ``refine_above``
        (relative) get a new sample point at their worst instant and their
        bounds tightened by the excess; the SCP continues, at most
        ``max_refinements`` times at iterates that have not converged and as many
        again at converged ones (the last rounds are the converged iterate's, whatever
        the moving ones used).  What remains (at most ``refine_above`` after the last
        round, unless those rounds too run out) is removed by scaling the whole
        profile down, which costs at most that fraction of duration.
    settle_tol : float
        The dense check and refinement wait for an iterate whose objective
        changed by at most this (relative) since the last one, or the first of
        a phase: the peaks between the points of a profile still moving move on.
    active_threshold : float
        Rows whose value at the current iterate is below this fraction of
        their bound are left out of the QP unless the QP's solution breaks them.
    """

    segments: int = 60
    ramp_fraction: float = 2e-4
    grading: float = 1.25
    interior_points: int = 3
    objective: str = "time"
    initial_slack: object = None
    tol: float = 1e-4
    max_iterations: int = 40
    check_points: int = DENSE_POINTS
    max_refinements: int = 8
    active_threshold: float = 0.5
    refine_above: float = 1e-4
    settle_tol: float = 1e-3


@dataclass(frozen=True)
class ScpInfo:
    """What the SCP did.  ``history``: objective after each iteration."""

    status: str
    iterations: int
    history: tuple[float, ...]
    durations: tuple[float, ...]
    refinements: int
    sample_points: int
    grid_points: int
    solve_time: float
    qp_time: float
    worst_ratio_before_scaling: float
    scaled_by: float = 1.0
    phases: tuple[str, ...] = ()
    timings: dict = field(default_factory=dict)


class _UnitPath:
    """``path`` reparametrised to ``v = (u - u0) / L`` in [0, 1].

    The SCP works on this so that its numbers (``k ~ 1 / cell length``, ``log
    udot``) look alike for a 1e-6 rad and a 40 rad motion; ``l`` shifts by
    ``log L`` and ``k`` scales by ``L`` (see :func:`_to_path_units`).
    """

    interval = (0.0, 1.0)
    length = 1.0

    def __init__(self, path):
        self.base = path
        self.u0, self.L = path.interval[0], path.length
        self.dof = path.dof
        self.knots_u = (np.asarray(path.knots_u, dtype=float) - self.u0) / self.L

    def __call__(self, v, order: int = 0) -> np.ndarray:
        return self.base(self.u0 + self.L * np.asarray(v, dtype=float), order) * self.L**order


def _to_path_units(p: ExponentialProfile, unit: _UnitPath, shift: float = 0.0) -> ExponentialProfile:
    """The profile in the original path parameter (``l + log L``, ``k / L``), ``l`` shifted by ``shift``."""
    L = unit.L
    return ExponentialProfile(unit.u0 + L * p.u, p.kind, p.la + np.log(L) + shift, p.ka / L, p.kb / L, p.beta,
                              L * p.h)


def _order2_caps(limits, coeffs):
    """``(log curvature speed, path acceleration from rest)`` at the points of ``coeffs``
    (every limit's coefficients there), the smallest over order-2 limits."""
    n = len(coeffs[0])
    l_curv, alpha = np.full(n, np.inf), np.full(n, np.inf)
    for lim, cf in zip(limits, coeffs):
        if lim.order == 2:
            lc, al = cons.speed_caps(cf)
            l_curv, alpha = np.minimum(l_curv, lc), np.minimum(alpha, al)
    return l_curv, alpha


def _order3_cap(limits, coeffs) -> np.ndarray:
    """``log`` of the largest path speed at which the path's change of curvature alone
    (``k = k' = 0``) keeps every order-3 limit, at the points of ``coeffs`` (+inf if none)."""
    out = np.full(len(coeffs[0]), np.inf)
    for lim, cf in zip(limits, coeffs):
        if lim.order == 3:
            out = np.minimum(out, cons.jerk_speed_cap(cf))
    return out


def _order1_cap(limits, coeffs) -> np.ndarray:
    """``log`` of the largest path speed the order-1 limits allow at each point (+inf if none)."""
    out = np.inf
    for lim, cf in zip(limits, coeffs):
        if lim.order == 1:
            out = np.minimum(out, cons.log_speed_limit(cf))
    return np.broadcast_to(out, (len(coeffs[0]),)) if np.ndim(out) == 0 else out


def _below_cell_caps(cap: np.ndarray, seg: np.ndarray, point_cap: np.ndarray) -> np.ndarray:
    """``cap`` at the nodes, lowered to the smallest ``point_cap`` of the points in either
    cell next to each node (``seg``: each point's cell).

    A first guess's speed between two nodes interpolates theirs, and the QP's rows sit
    at the points inside the cells: a guess below the caps at its nodes alone broke
    them there 2.8-4.7x on random walks (a corner between two nodes), and the first QP,
    linearised so far from its rows, came out up to 7 % slower than the optimum.
    """
    cell = np.full(len(cap) - 1, np.inf)
    np.minimum.at(cell, seg, point_cap)
    out = cap.copy()
    out[:-1] = np.minimum(out[:-1], cell)
    out[1:] = np.minimum(out[1:], cell)
    return out


def _bang_bang(limits, coeffs, u, l_cap, sd0: float, sdf: float, beta: float = 0.5) -> np.ndarray:
    """``udot^2`` at the nodes ``u``: TOPP-RA's forward and backward passes on the order-2 limits.

    With ``x = udot^2`` the path acceleration is ``x' / 2``, and an order-2 limit
    ``lo - c <= a uddot + b x <= hi - c`` bounds it between two lines in ``x``
    per component (``a != 0``).  Forward from ``x_0 = udot_0^2`` each node takes
    the largest acceleration the previous node allows, capped by ``exp(2 l_cap)``;
    backward from the end the largest deceleration; the result is the smaller.
    One pass is a loop over the nodes (a recurrence), a few array operations each.
    ``coeffs``: every limit's coefficients at ``u``.

    A resting end's first cell is the rest ramp ``udot = c tau^beta``, whose path
    acceleration ``beta c^2 tau^(2 beta - 1)`` grows along it for ``beta > 1/2``:
    held to ``alpha`` over the ramp, it reaches ``udot^2 = alpha h / beta`` at its inner
    node (``beta = 2/3``: three quarters of the bang-bang's ``2 alpha h``), and the
    acceleration phase after it runs ``h / 4`` behind the bang-bang's.  The passes
    leave a resting end that way.  From ``2 alpha h`` the guess had been up to 15 %
    too fast in the dozen cells after the ramp (the same on every path: the start from
    rest is scale-free), the first QP, linearised there, 1-2 % too slow, and a second
    refinement round followed on most paths.
    """
    xcap = np.exp(2.0 * np.minimum(l_cap, 350.0))
    cfs = [cf for lim, cf in zip(limits, coeffs) if lim.order == 2]
    if not cfs:
        return xcap
    a, b = np.hstack([cf.a for cf in cfs]), np.hstack([cf.b for cf in cfs])
    up, down = np.hstack([cf.up for cf in cfs]), np.hstack([cf.down for cf in cfs])
    flat = np.abs(a) <= cons._TINY
    with np.errstate(divide="ignore", invalid="ignore"):
        top = np.where(flat, np.inf, np.where(a > 0, up, -down) / a)  # uddot <= top - slope x
        bottom = np.where(flat, -np.inf, np.where(a > 0, -down, up) / a)  # uddot >= bottom - slope x
        slope = np.where(flat, 0.0, b / a)
    # the recurrence on Python floats: a handful of components per node, for which
    # numpy's per-call overhead was most of the first guess's cost (same IEEE operations)
    h, cap = np.diff(u).tolist(), xcap.tolist()
    top, bottom, slope = top.tolist(), bottom.tolist(), slope.tolist()
    N = len(h)
    # the first step from a resting end: the rest ramp's law (2 in a bang-bang step)
    g0 = 1.0 / beta if sd0 == 0 else 2.0
    gf = 1.0 / beta if sdf == 0 else 2.0
    fwd = [min(sd0**2, cap[0])]
    for i in range(N):
        f = fwd[i]
        acc = min([t - s * f for t, s in zip(top[i], slope[i])])
        fwd.append(min(cap[i + 1], max(f + (g0 if i == 0 else 2.0) * h[i] * acc, 0.0)))
    x = [0.0] * (N + 1)
    x[N] = min(sdf**2, fwd[N])
    for i in range(N - 1, -1, -1):
        xn = x[i + 1]
        dec = -max([t - s * xn for t, s in zip(bottom[i + 1], slope[i + 1])])
        x[i] = min(fwd[i], max(xn + (gf if i == N - 1 else 2.0) * h[i] * dec, 0.0))
    return np.array(x)


def _path_jerk(limits, cfs) -> np.ndarray:
    """Path jerk ``udddot`` the order-3 limits allow at each point, from their ``a`` terms
    (``a udddot`` is what the path jerk adds to each component, ``a = q'`` for joint jerk):
    ``min bound / |a|`` over components and limits; ``inf`` where none bounds it."""
    out = np.full(len(cfs[0]), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for lim, cf in zip(limits, cfs):
            if lim.order == 3:
                bound = np.minimum(cf.up, cf.down)
                j = np.where(np.abs(cf.a) > 1e-14, bound / np.abs(cf.a), np.inf)
                out = np.minimum(out, j.min(axis=1))
    return out


def _law_position(t: np.ndarray, tn: np.ndarray, un: np.ndarray, vn: np.ndarray) -> np.ndarray:
    """``u(t)`` of a law with constant acceleration between nodes ``(tn, un, vn)`` (time,
    position, speed), continued at its end speeds outside ``[tn_0, tn_N]``."""
    i = np.clip(np.searchsorted(tn, t, side="right") - 1, 0, len(tn) - 2)
    dt = tn[i + 1] - tn[i]
    s = np.clip(t - tn[i], 0.0, dt)
    with np.errstate(divide="ignore", invalid="ignore"):
        acc = np.where(dt > 0, (vn[i + 1] - vn[i]) / dt, 0.0)
    inside = un[i] + vn[i] * s + 0.5 * acc * s * s
    before, after = un[0] + vn[0] * (t - tn[0]), un[-1] + vn[-1] * (t - tn[-1])
    return np.where(t < tn[0], before, np.where(t > tn[-1], after, inside))


def _moving_average(u: np.ndarray, sq: np.ndarray, tau: float) -> np.ndarray:
    """``udot^2`` at the nodes ``u`` of a law averaged over a window of ``tau`` in time.

    The bang-bang law (``sq = udot^2`` linear in ``u`` per cell) has constant path
    acceleration per cell: cell ``i`` takes ``2 h_i / (udot_i + udot_(i+1))`` and its
    speed is linear in time.  The moving average of the speed over ``[t - tau/2, t +
    tau/2]`` is then exactly ``(u(t + tau/2) - u(t - tau/2)) / tau``: it reaches the same
    end in ``tau`` more time, keeps its speed and acceleration within the largest the
    law had, and turns every jump of the acceleration by ``da`` into a ramp of path jerk
    ``da / tau``.  That is how a FIR filter of length ``tau = alpha / j`` turns a
    trapezoidal speed profile into the jerk-limited double S (Biagiotti & Melchiorri,
    *Trajectory Planning for Automatic Machines and Robots*, 2008, sec. 4.4).  Before
    and after, the law goes on at its end speeds (at rest: stays), so the averaged
    position runs from ``u_0 - udot_0 tau / 2`` to ``u_N + udot_N tau / 2``; the averaged
    law's speed is read back at the nodes through that position, the integral of its
    speed on a fine time grid.
    """
    v = np.sqrt(sq)
    with np.errstate(divide="ignore"):
        tn = np.r_[0.0, np.cumsum(2.0 * np.diff(u) / (v[:-1] + v[1:]))]
    t = np.linspace(-0.5 * tau, tn[-1] + 0.5 * tau, max(20 * len(u), 2000))
    v_avg = (_law_position(t + 0.5 * tau, tn, u, v) - _law_position(t - 0.5 * tau, tn, u, v)) / tau
    u_avg = np.r_[0.0, np.cumsum(0.5 * (v_avg[1:] + v_avg[:-1]) * np.diff(t))]
    first, last = u[0] - 0.5 * tau * v[0], u[-1] + 0.5 * tau * v[-1]
    u_avg = first + u_avg * ((last - first) / u_avg[-1])  # (the trapezoid sum's last digits)
    moves = np.r_[True, np.diff(u_avg) > 0]
    return np.interp(u, u_avg[moves], v_avg[moves]) ** 2


def _jerk_bound_peak_speed(length: float, j: float) -> float:
    """Peak speed of the rest-to-rest double S over ``length`` bound by the jerk ``j`` alone:
    four phases of ``T_j = sqrt(v_r / j)`` (jerk ``+j, -j, -j, +j``) cover ``2 v_r T_j``."""
    return (0.5 * length * np.sqrt(j)) ** (2.0 / 3.0)


def _double_s_peak_speed(length: float, a: float, j: float) -> float:
    """Peak speed of the rest-to-rest double S over ``length`` that reaches the acceleration
    ``a`` and does not cruise: ``length = v (v / a + a / j)``.

    A bang-bang law without a cruise switches from ``+a`` to ``-a`` at its peak, which
    :func:`_moving_average` over ``a / j`` turns into a path jerk of ``2 j``; below this
    speed it cruises for ``a / j`` there, and its average is that double S.
    """
    return 0.5 * (np.sqrt(a**4 / j**2 + 4.0 * length * a) - a**2 / j)


def _jerk_bound_double_s(u: np.ndarray, sq: np.ndarray, j: float) -> np.ndarray:
    """``udot^2`` at the nodes ``u`` of the rest-to-rest double S bound by the jerk ``j`` alone,
    below ``sq`` (the bang-bang law) before averaging.

    The law at its peak speed ``v_r`` (:func:`_jerk_bound_peak_speed`), a rectangle of
    ``L / v_r = 2 T_j`` in time, averaged twice over ``T_j = sqrt(v_r / j)`` (see
    :func:`_moving_average`): the acceleration becomes a triangle of ``2 T_j`` up and one
    down, jerk ``+j, -j, -j, +j``, which is that double S (Biagiotti & Melchiorri's FIR
    cascade with the acceleration never at its limit).  Measured alternating in one
    process on jerk.py's 10 short motions, against the one-window average: 0.036x the
    wall time at 0.01x libfranka's jerk (327 -> 30 SCP iterations), 0.098x at 0.1x
    (197 -> 71), unchanged at 1x, durations identical.  (A first version with ``v_r``
    2^(2/3) too high, a bell whose middle jerk is ``2 j``: 0.39x and 0.61x.)
    """
    v_r = _jerk_bound_peak_speed(u[-1] - u[0], j)
    t_j = np.sqrt(v_r / j)
    return _moving_average(u, _moving_average(u, np.minimum(sq, v_r**2), t_j), t_j)


def _jerk_start(dist: np.ndarray, sd: float, j: float) -> np.ndarray:
    """Path speed at distance ``dist`` of a start from speed ``sd`` at zero acceleration and
    constant path jerk ``j``: ``udot = sd + j t^2 / 2`` where ``dist = sd t + j t^3 / 6``.

    ``t`` by Newton's method from ``min(dist / sd, (6 dist / j)^(1/3))``, an upper bound
    of the root of this convex increasing cubic, so the iterates decrease to it."""
    if not np.isfinite(j):
        return np.full(len(dist), np.inf)
    dist = np.maximum(dist, 0.0)
    with np.errstate(divide="ignore"):
        t = np.minimum(dist / sd if sd > 0 else np.inf, np.cbrt(6.0 * dist / j))
    for _ in range(60):
        f = sd * t + j * t**3 / 6.0 - dist
        t = np.maximum(t - f / np.maximum(sd + 0.5 * j * t**2, 1e-300), 0.0)
    return sd + 0.5 * j * t**2


#: Longest jerk-limited rest ramp (of the path): a jerk-limited rest-to-rest motion along a
#: line reverses its jerk within 1/12 of the path from each end (the double S: the first
#: jerk phase covers ``J T^3 / 6`` of at least ``2 J T^3``)
RAMP_CAP = 1.0 / 12.0

#: Share of that first jerk phase the rest ramp covers.  The ramp holds one constant path
#: jerk, that of the limits at the resting end; along a curved path the jerk the limits
#: allow changes within the phase (``q''`` and ``q'''`` enter it), and a ramp over the whole
#: phase stays below the limit over most of it.  Graded cells take over from half of it.
#: Measured at 0.01 x libfranka's jerk (20 of jerk.py's Panda paths, alternating in one
#: process, after-ramp cells growing by 1.25): duration / COPP-1000 1.0063 (worst 1.0213)
#: with the whole phase, 1.0038 (1.0102) with half, 1.0047 (1.0109) with a quarter, at
#: 1.2x the wall time of the whole phase.
RAMP_SHARE = 0.5


#: First cell after a jerk-limited rest ramp, relative to the ramp's length.  Beyond the
#: ramp the motion keeps (or reverses) its constant path jerk ``udot^3 (k' + 2 k^2)`` while
#: ``k ~ 1 / dist``; a cell's linear ``k`` follows ``2 k^2`` only over a small fraction of
#: the distance.  The rest grid's 0.25 (grading 1.25) held it to 0.76 of the jerk limit
#: in the ramp and reversed it over ~5 cells.  Measured at 0.01 x libfranka's jerk
#: (jerk.py, 60 Panda paths): 1.0197 -> 1.0148 of COPP-1000 (worst 1.110 -> 1.058), wall
#: 0.182 -> 0.202 of COPP-1000's (scratch runs: 10-30 % of it from these cells); lines
#: (double_s.py) 1.076 -> 1.037 of the double S.  1/10 gave 1.0165 at the same wall time,
#: 0.02 (scratch) 1.0145 at 1.3x it.
AFTER_JERK_RAMP = 0.05

# Those cells grow by the rest grid's ``grading`` (1.25) up to the uniform length, replacing
# the rest grid's nodes there, whose cells jump from a fifth of a uniform cell to a whole
# one: where the motion still reverses its jerk, at a hundredth of libfranka's jerk ours
# took 7-20 % longer than COPP-1000 over the first and last 4 % of a path.  Measured at
# 0.01x (20 Panda paths of jerk.py, alternating in one process; first guess the plain
# bang-bang): duration / COPP-1000 1.0163 (worst 1.058) with the jump, 1.0117 (1.030) with
# growth 1.5, 1.0060 with 1.25 at 1.7x the wall time of the jump.  With the jerk-filtered
# first guess (:meth:`_Problem._jerk_filtered`) the SCP converges in about half the time,
# and 1.25 (with :data:`RAMP_SHARE`) gives, on 30 paths at 0.01x, 1.0031 (1.0102) instead
# of 1.5's 1.0120 (1.0213) at 1.37x the wall time; at 0.1x 0.9954 instead of 0.9959, at 1x
# 0.9953 either way, in the same time.


def _ramp_jerk(ramp: np.ndarray, alpha: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Path jerk of a rest ramp of length ``ramp`` that ends at the path acceleration
    ``alpha`` or at the speed ``speed``, whichever comes first.

    ``udot = v (d / ramp)^(2/3)`` takes ``t = 3 ramp / v`` over the ramp, so its jerk
    is ``j = 2 v / t^2 = 2 v^3 / (9 ramp^2)``, and its acceleration at the inner end
    is ``2 v^2 / (3 ramp)``, so ``v^2 <= 1.5 alpha ramp``."""
    with np.errstate(invalid="ignore"):
        v = np.minimum(np.sqrt(1.5 * alpha * ramp), speed)
        return 2.0 * v**3 / (9.0 * ramp**2)


def _leave_like_rest_rows(pts: Points, lin, reach: np.ndarray, jerk: np.ndarray) -> Rows:
    """Rows that make a moving end leave (or arrive) the way a rest ramp does.

    A rest ramp has constant path jerk ``j`` (see :func:`_ramp_jerk`), and a
    motion from rest with ``|udddot| <= j`` has ``d(uddot^2)/dt <= 2 j uddot``,
    so ``uddot^2 <= 2 j udot``: in the unknowns, ``k udot^(3/2) <= sqrt(2 j)``
    (``k = uddot / udot^2``), which the ramp meets with equality where it ends at
    its acceleration.  The cells at a moving end have no ramp's shape; without
    this bound a start at ``udot -> 0`` came out up to 1.5 % faster than the same
    start from rest (the acceleration built up within a few tiny cells).  Imposed
    within the ramp's length of a moving end (``s k``, ``s = -1`` at the final end,
    time reversed), it makes the result continuous as ``udot_0 -> 0``.

    The DC split of eq. (30) with exponent 3/2: ``1.5 l + log(s k) <= log sqrt(2 j)``,
    ``log`` linearised by its tangent at ``K^k`` (above it, so a point meeting the
    row meets the bound), ``K^k`` the iterate's ``s k`` between the bound at the speed
    cap and at the iterate's speed.  The bound involves ``l`` and ``k`` only,
    continuous at the nodes, so no one-sided samples are needed; it is a shape,
    not a limit the controller checks, so the dense check leaves it out.
    """
    l, k = lin[0], lin[1]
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


def _stack_rows(a: sp.csr_matrix, b: sp.csr_matrix) -> sp.csr_matrix:
    """``vstack([a, b])`` of two CSR matrices from their arrays (scipy's vstack costs more than
    a refinement's own maps on a 100-node grid)."""
    n, m = a.indptr[-1], b.indptr[-1]
    return sp.csr_matrix((np.concatenate((a.data[:n], b.data[:m])), np.concatenate((a.indices[:n], b.indices[:m])),
                          np.concatenate((a.indptr, b.indptr[1:] + n))), shape=(a.shape[0] + b.shape[0], a.shape[1]))


def _sample_maps(param: Parametrization, seg: np.ndarray, tau: np.ndarray, jerk: bool) -> tuple:
    """``(L, lc, K, kc, D, dc)``: the affine maps from ``x`` to ``l``, ``k`` and ``k'`` at the points."""
    L, lc, K, kc = param.maps(seg, tau)
    if jerk:
        D, dc = param.slope_map(seg, tau)
    else:  # k' = dk/du enters the order-3 rows only
        D, dc = sp.csr_matrix((len(seg), param.nx)), np.zeros(len(seg))
    return L, lc, K, kc, D, dc


def _initial_samples(p: Parametrization, n: int, jerk: bool):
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


@dataclass(frozen=True)
class _GridData:
    """What one problem needs that depends on its grid alone (not on the path or the limits):
    the parametrization, its equalities, the time quadrature and its Gram pattern, the
    initial sample points and their maps.  Shared, read-only, by problems on one grid."""

    param: Parametrization
    A: sp.csr_matrix
    b: np.ndarray
    Lq: sp.csr_matrix
    lcq: np.ndarray
    wq: np.ndarray
    gram: "_WeightedGram"
    seg: np.ndarray
    tau: np.ndarray
    maps: tuple


GRID_CACHE_SIZE = 8  # grids kept (a planner retimes many paths on one grid: rest to rest, no jerk)
GRID_CACHE_CELLS = 2_000  # larger grids are not kept (their set-up is a small part of a solve)
_grid_cache: collections.OrderedDict = collections.OrderedDict()
_grid_lock = threading.Lock()


def _grid_data(grid: np.ndarray, method: str, boundary, interior_points: int, jerk: bool) -> _GridData:
    """:class:`_GridData` for one grid, from a small cache of recent grids.

    Rest to rest without jerk limits the grid is the same for every path (the unit
    path's ``[0, 1]``, graded by the options alone), and building these took about a
    tenth of a call on small paths.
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
    seg, tau = _initial_samples(param, interior_points, jerk)
    maps = _sample_maps(param, seg, tau, jerk)
    data = _GridData(param, A, b, Lq, lcq, wq, _WeightedGram(Lq, 1e-9), seg, tau, maps)
    for arr in (b, lcq, wq, seg, tau, *maps[1::2]):
        arr.flags.writeable = False
    if param.N <= GRID_CACHE_CELLS:
        with _grid_lock:
            _grid_cache[key] = data
            while len(_grid_cache) > GRID_CACHE_SIZE:
                _grid_cache.popitem(last=False)
    return data


class _Problem:
    """One method on one grid: sample points, equalities, objective pieces."""

    def __init__(self, path: _UnitPath, limits, method: str, opts: Options, boundary):
        sd0, sdd0, sdf, sddf = boundary
        self.unit = path
        path = cons.SamePoints(path)  # the limits share path evaluations at the same samples
        self.path, self.limits, self.opts, self.boundary = path, limits, opts, boundary
        self.jerk = any(lim.order == 3 for lim in limits)  # order-3 (jerk-like) limits present
        ends = np.array([0.0, 1.0])
        cfs_ends = [lim.coefficients(path, ends) for lim in limits]
        _, alpha_ends = _order2_caps(limits, cfs_ends)
        speed_ends = np.exp(_order1_cap(limits, cfs_ends))  # the order-1 speed caps
        ramps, self.path_jerk = self._ramp_lengths(cfs_ends, alpha_ends, speed_ends)
        # a moving end leaves like a resting one: within the ramp's length, no faster than
        # the ramp's path jerk allows (see _leave_like_rest_rows); the first guess too
        moving = np.array([sd0 > 0, sdf > 0])
        self.ramps, self.shape_jerk = ramps, np.full(2, np.inf)
        if method == "continuous" and moving.any():
            jerk = np.minimum(_ramp_jerk(ramps, alpha_ends, speed_ends), self.path_jerk)
            # (a boundary acceleration above the bound at the boundary speed raises it there)
            given = np.maximum([sdd0, -sddf], 0.0) ** 2 / (2.0 * np.maximum([sd0, sdf], 1e-300))
            jerk = np.where(np.isfinite(jerk), np.maximum(jerk, given), jerk)
            self.shape_jerk = np.where(moving, jerk, np.inf)
            self.path_jerk = np.minimum(self.path_jerk, self.shape_jerk)

        def end_cell(end, sd, sdd, alpha, ramp):
            """The first cell at an end: the rest ramp, or at a moving end the distance over
            which the boundary state stays admissible and the speed changes by a bounded
            factor.  From ``udot = sd`` with the path acceleration ``alpha`` the joint limits
            allow, ``udot^2`` changes by ``sd^2`` over ``sd^2 / (2 alpha)``; with ``k =
            uddot / udot^2`` pinned by the boundary acceleration, ``udot`` changes by
            ``e^(k h)`` over ``h``; and the frozen boundary state keeps the limits only over
            :meth:`_frozen_length`.  All tend to 0 with ``sd``, so a slowly moving end gets
            the grid of a resting one and more."""
            if sd == 0:
                return ramp
            cands = [sd**2 / (2.0 * alpha)] if np.isfinite(alpha) else []
            k = abs(sdd) / sd**2
            if k > 0:
                cands.append(0.05 / k)
            cands.append(self._frozen_length(end, sd, sdd, 1.0 / opts.segments))
            return min(cands)

        # a jerk-limited rest ramp ends where the motion still keeps its constant path jerk
        # (udot ~ dist^(2/3), k ~ 1 / dist): the cells after it start at AFTER_JERK_RAMP of
        # its length (see that constant)
        after = tuple(AFTER_JERK_RAMP if self.jerk and sd == 0 and r > opts.ramp_fraction else None
                      for sd, r in ((sd0, ramps[0]), (sdf, ramps[1])))
        grid = make_grid(0.0, 1.0, opts.segments, (end_cell(0, sd0, sdd0, alpha_ends[0], ramps[0]),
                                                   end_cell(1, sdf, sddf, alpha_ends[1], ramps[1])),
                         opts.grading, ramp=opts.ramp_fraction, after_ramp=after)
        g = _grid_data(grid, method, boundary, opts.interior_points, self.jerk)
        self.param, self.A, self.b = g.param, g.A, g.b
        self.Lq, self.lcq, self.wq, self._gram = g.Lq, g.lcq, g.wq, g.gram
        self.l_reach = self._reachable_speed()
        self.dense_samples: dict = {}  # cons.dense_check's cache, shared with retime's gate
        # every cell's bounds relative to the limits (refinement lowers them).  With a moving
        # end no uniform slow-down can take back an excess between the sample points, so
        # the bounds start ``headroom`` (refine_above) inside the limits, as much as the
        # slow-down would cost rest-to-rest, and every refinement keeps that much more
        self.moving = sd0 > 0 or sdf > 0
        self.headroom = opts.refine_above if self.moving else 0.0
        self.cell_margin = np.full(self.param.N, 1.0 - self.headroom)
        self.pts = self._points(g.seg, g.tau, self.cell_margin[g.seg], maps=g.maps)
        self._paper = None

    def _frozen_length(self, end: int, sd: float, sdd: float, h: float) -> float:
        """How far from a moving end the frozen boundary state keeps the limits with margin.

        In the first cell at a moving end ``l`` and ``k`` of the end node are pinned
        (``k = sdd / sd^2``); in ``"discontinuous"`` the whole cell is then fixed, and
        in ``"continuous"`` only ``k`` at the cell's other node is free, so the profile
        there is the frozen state ``udot = sd exp(k d)`` (``d`` into the path) up to
        second order.  Where the limits tighten along the path (a velocity cap that
        drops, curvature that grows, a start at the cap accelerating towards it) a cell
        longer than the distance over which that frozen state stays admissible has no
        feasible profile, although motions exist.  Returns the longest ``h 2^-j``
        (``j <= 40``) over which every order-1 and order-2 limit ratio of the frozen
        state stays below ``r_0 + (1 - r_0) / 2``, ``r_0`` its value at the end: half
        the headroom left for the free unknowns.
        """
        d = h * 2.0 ** -np.arange(41.0)[::-1]  # increasing
        dist = np.sort(np.r_[d, 0.5 * (d[:-1] + d[1:]), 0.0])
        sign = 1.0 if end == 0 else -1.0
        u = (0.0 if end == 0 else 1.0) + sign * dist
        k = sdd / sd**2
        sdot = sd * np.exp(np.minimum(sign * k * dist, 50.0))
        ratio = np.zeros(len(dist))
        for lim in self.limits:
            if lim.order <= 2:
                r = cons.ratios(lim.order, lim.coefficients(self.path, u), sdot, k * sdot**2)
                ratio = np.maximum(ratio, r.max(axis=1))
        worst = np.maximum.accumulate(ratio)
        ok = worst <= ratio[0] + 0.5 * (1.0 - ratio[0])
        good = d[ok[np.searchsorted(dist, d)]]
        return float(good.max()) if good.size else float(d[0])

    def _ramp_lengths(self, cfs, alpha: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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
        if not self.jerk:
            return np.full(2, self.opts.ramp_fraction), np.full(2, np.inf)
        j = _path_jerk(self.limits, cfs)
        with np.errstate(divide="ignore", invalid="ignore"):
            reach = RAMP_SHARE * np.minimum(alpha**3 / (6.0 * j**2), s**1.5 / (6.0 * np.sqrt(j)))
        reach = np.where(np.isfinite(reach), reach, 0.0)
        return np.clip(reach, self.opts.ramp_fraction, RAMP_CAP), j

    @functools.cached_property
    def node_coeffs(self) -> list:
        """Every limit's coefficients at the grid nodes (the reachable speed and the first
        guess both read them; torque's are an RNEA pass over the nodes)."""
        return [lim.coefficients(self.path, self.param.u) for lim in self.limits]

    def _reachable_speed(self) -> float:
        """``log`` of a path speed the motion cannot exceed, times e (a finite cap where the
        order-1 limits leave ``udot`` unbounded): ``udot^2 <= udot_0^2 + udot_f^2 + 2 alpha L``
        with ``alpha`` the largest path acceleration the order-2 limits allow anywhere on the grid."""
        cfs = self.node_coeffs
        _, alpha = _order2_caps(self.limits, cfs)
        alpha = alpha[np.isfinite(alpha)]
        sd0, _, sdf, _ = self.boundary
        if alpha.size:
            return 0.5 * float(np.log(sd0**2 + sdf**2 + 2.0 * alpha.max())) + 1.0
        l1 = _order1_cap(self.limits, cfs)
        finite = l1[np.isfinite(l1)]
        return float(finite.max()) + 1.0 if finite.size else 20.0

    def _points(self, seg, tau, margin, old: Points | None = None, maps: tuple | None = None) -> Points:
        """Sample points ``(seg, tau)``; the first ``len(old)`` are ``old``'s (maps and coefficients
        reused); ``maps``: :func:`_sample_maps` of all of them, if known."""
        u = self.param.u[seg] + tau
        n_old = 0 if old is None else len(old)
        L, lc, K, kc, D, dc = new_maps = (_sample_maps(self.param, seg[n_old:], tau[n_old:], self.jerk)
                                          if maps is None else maps)
        u_new = u[n_old:]  # one array object for all limits (shared path evaluations)
        coeffs = [lim.coefficients(self.path, u_new) for lim in self.limits]
        for lim, cf in zip(self.limits, coeffs):
            cons.check_statically_feasible(lim, cf, u_new, self.path.L, self.path.u0)
        l_cap = np.minimum(_order1_cap(self.limits, coeffs), self.l_reach)  # (point by point)
        if old is None:
            return Points(seg, tau, u, L, lc, K, kc, D, dc, tuple(coeffs), l_cap, margin)
        L, K, D = (_stack_rows(a, b) for a, b in ((old.L, L), (old.K, K), (old.D, D)))
        lc, kc, dc, l_cap = (np.concatenate(p) for p in ((old.lc, lc), (old.kc, kc), (old.dc, dc), (old.l_cap, l_cap)))
        coeffs = [cons.Coefficients.concat([a, b]) for a, b in zip(old.coeffs, coeffs)]
        return old.extended(Points(seg, tau, u, L, lc, K, kc, D, dc, tuple(coeffs), l_cap, margin), *new_maps[::2])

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
        self.cell_margin[cells] /= worst * (1.0 + self.headroom)  # new points get their cell's bounds too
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

    def rows(self, lin, slack=None) -> Rows:
        """All rows of all limits, linearised at ``lin = (l, k)`` at the points."""
        parts = [cons.rows(lim.order, self.pts, cf, lin, slack) for lim, cf in zip(self.limits, self.pts.coeffs)]
        shape = _leave_like_rest_rows(self.pts, lin, self.ramps, self.shape_jerk)
        if shape is not None:
            parts.append(shape)
        return Rows.concat(parts)  # (hands the parts over)

    def lk(self, x):
        """``(l, k, k')`` at the sample points."""
        p = self.pts
        return p.L @ x + p.lc, p.K @ x + p.kc, p.D @ x + p.dc

    def point_ratios(self, x) -> np.ndarray:
        """Worst limit ratio (shifted bounds) at each sample point for the unknowns ``x``."""
        l, k, kd = self.lk(x)
        # (a QP solution far out, before the line search, can overflow: its ratios are inf)
        with np.errstate(over="ignore", invalid="ignore"):
            sd = np.exp(l)
            sddd = sd**3 * (kd + 2.0 * k**2)  # d^3u/dt^3 = udot^3 (k' + 2 k^2)
            return np.max([cons.row_max(cons.ratios(lim.order, cf, sd, k * sd**2, shifted=True, sddd=sddd))
                           for lim, cf in zip(self.limits, self.pts.coeffs)], axis=0)

    def ratio_at_points(self, x) -> float:
        return float(self.point_ratios(x).max())

    def time(self, x) -> float:
        with np.errstate(over="ignore"):  # a trial point at standstill takes forever: inf, not a warning
            return float(np.sum(self.wq * np.exp(-(self.Lq @ x + self.lcq))))

    def objective_value(self, x, phase: str) -> float:
        if phase == "time":
            return self.time(x)
        i, ls = self._paper_nodes()
        return float(np.sum((x[i] - ls) ** 2))

    def _paper_nodes(self):
        """Node indices and the capped ``log s(u_i)`` entering eq. (28)."""
        if self._paper is None:
            p = self.param
            nodes = np.unique(p.anchor(np.arange(p.N)))
            nodes = nodes[np.isnan(p.fixed[nodes])]
            u = p.u[nodes]
            ls = _order1_cap(self.limits, [lim.coefficients(self.path, u) for lim in self.limits])
            self._paper = nodes, np.minimum(ls, self.l_reach)
        return self._paper

    def objective_model(self, x, phase: str):
        """``(P, c)`` of the QP objective ``0.5 x'Px + c'x`` for ``phase`` "paper" or "time"."""
        nx = self.param.nx
        if phase == "paper":  # eq. (28) on the free l unknowns
            reg = sp.identity(nx, format="csc") * 1e-9
            i, ls = self._paper_nodes()
            w = np.zeros(nx)
            w[i] = 2.0
            c = np.zeros(nx)
            c[i] = -2.0 * ls
            return sp.diags(w) + reg, c
        with np.errstate(over="ignore"):
            e = self.wq * np.exp(-(self.Lq @ x + self.lcq))
        T = e.sum()
        if not (np.isfinite(T) and T > 0):  # an iterate at standstill somewhere: no Newton model
            return self.objective_model(x, "paper")  # of the time; eq. (28) is finite everywhere
        w = e / T
        H = self._gram(w)  # upper triangle of Lq' diag(w) Lq + 1e-9 I
        grad = -(self._gram.MT @ e) / T
        # minus H x without the 1e-9 (unknowns no row touches, fixed ones, may hold anything)
        return H, grad - self._gram.MT @ (w * (self.Lq @ x))

    def initial_x(self):
        """A first profile: TOPP-RA's bang-bang on the grid nodes, below the speed caps
        (with jerk limits averaged in time, :meth:`_jerk_filtered`).

        The caps are the order-1 limits and the speed at which the path's
        curvature alone uses an order-2 limit (``k = 0``) or an order-3 one (``k = k'
        = 0``: joint jerk ``q^(3) udot^3``, :func:`jointtime.constraints.jerk_speed_cap`).
        Without the last, at a hundredth of libfranka's jerk, the guess had broken the
        jerk limit a median 4.9x (12x at worst) at the sample points of a 250-waypoint
        walk, its first QP came out 8.5x slower than the optimum and eq. (28) had to
        run first; with it, Panda walks of 50, 250 and 1000 waypoints (two seeds,
        ``comparisons/jerk_walks.py``) take 8-20 SCP iterations instead of 17-26 and
        0.15-0.55x the wall time (0.21x in all), durations -3.7e-4 .. +9.3e-4 (small
        paths, with less change of curvature, are unchanged).  :func:`_bang_bang`
        accelerates from the start and decelerates into the end (and into every
        dip of the caps) as hard as the order-2 limits allow at the nodes; ``k``
        is the log-derivative.  It is only the point the first QP linearises
        around, but the closer it is, the fewer QP solves and SCP iterations:
        a 2000-waypoint random walk took 13 QP solves in 6 iterations instead of
        20 in 7 from the caps with constant-acceleration end ramps (the first
        iterate 8 % slower than the optimum).  A node's caps are also the smallest at
        the sample points of its two cells (:func:`_below_cell_caps`).  Measured
        alternating in one process against the nodes' caps alone: on Panda random walks
        of 50 to 2500 waypoints (two seeds each) 65 SCP iterations instead of 91, 0.72x
        the wall time (median), durations -3.7e-4 .. +1.0e-4; 60 small paths unchanged.
        With a tenth of libfranka's jerk the 500- and 1000-waypoint walks had "converged"
        in 6 iterations to motions 1.25x and 1.74x slower than they now reach (39.65 s
        against 31.71 s, 110.6 s against 63.7 s; 18 and 20 iterations): from the first
        QP so far off, the SCP's steps in ``k`` stayed within their trust region and the
        objective changed by less than ``tol`` per iteration long before the optimum.
        The price: at a hundredth of libfranka's jerk 20 of jerk.py's small paths take
        110 SCP iterations instead of 86 (durations within -1.1e-4 .. +1.6e-4; at a
        tenth and at libfranka's jerk unchanged).
        """
        p = self.param
        u = p.u
        cfs = self.node_coeffs
        l0 = np.minimum(_order1_cap(self.limits, cfs), self.l_reach)
        l_curv, alpha = _order2_caps(self.limits, cfs)
        l_curv = np.minimum(l_curv, _order3_cap(self.limits, cfs))
        sd0, sdd0, sdf, sddf = self.boundary
        point_caps = np.minimum(self.pts.l_cap, np.minimum(_order2_caps(self.limits, self.pts.coeffs)[0],
                                                           _order3_cap(self.limits, self.pts.coeffs)))
        cap = _below_cell_caps(np.minimum(l0, l_curv), self.pts.seg, point_caps)
        sq = _bang_bang(self.limits, cfs, u, cap, sd0, sdf, p.beta)
        if self.jerk:
            sq = self._jerk_filtered(u, sq, cap, alpha, cfs)
        # with jerk limits, no faster than a jerk-limited start (and stop) from the boundary
        # speed: a bang-bang start from a slowly moving end has path jerk ~ alpha^2 / udot_0
        sq = np.minimum(sq, np.minimum(_jerk_start(u, sd0, self.path_jerk[0]),
                                       _jerk_start(1.0 - u, sdf, self.path_jerk[1])) ** 2)
        with np.errstate(divide="ignore"):
            l0 = 0.5 * np.log(sq)
        fin = np.isfinite(l0)  # -inf at a resting end (its node is fixed or unused)
        l0 = np.where(fin, l0, l0[fin].min() if fin.any() else 0.0)
        k0 = np.gradient(l0, u)
        l0, k0 = np.where(fin, l0, 0.0), np.where(fin, k0, 0.0)
        if sd0 > 0:  # moving ends: start exactly on the boundary state
            l0[0], k0[0] = np.log(sd0), sdd0 / sd0**2
        if sdf > 0:
            l0[-1], k0[-1] = np.log(sdf), sddf / sdf**2
        if not p.continuous:
            if sd0 > 0:  # k of the first cell is (l_1 - l_0) / h_0
                l0[1] = l0[0] + p.h[0] * k0[0]
            if sdf > 0:
                l0[-2] = l0[-1] - p.h[-1] * k0[-1]
            return p.to_x(l0)
        return p.to_x(l0, k0)

    def _jerk_filtered(self, u, sq, cap, alpha, cfs) -> np.ndarray:
        """The bang-bang ``udot^2`` through :func:`_moving_average`
        with ``tau = alpha / j`` (median over the nodes), below the speed caps again.

        The bang-bang law jumps its acceleration (from 0 to ``alpha`` at rest, from
        ``alpha`` to a deceleration at a switch), which the jerk limits forbid; the SCP
        slowed those parts down over 12-24 iterations at a hundredth of libfranka's jerk,
        from a first guess 16-20 % faster than the result.  Averaged, the start from rest
        has exactly the path jerk ``j``, a switch twice that at most.  Measured alternating
        in one process on jerk.py's 60 Panda paths in 5 subsets of 12: at 0.01x libfranka's
        jerk 0.44-0.71x the wall time (median per subset; 224 -> 122 iterations on one),
        0.1x 0.67x, 1x 0.96x; durations within -0.9 % .. +0.07 % (the SCP's rows are not
        convex: another first guess can end in another local optimum).  Both ends moving at
        a tenth of the speed cap: 0.44x at 0.01x (191 -> 95 iterations on 15 paths),
        unchanged at 0.1x and 1x.

        A rest-to-rest motion too short for its acceleration limit (the double S's peak
        acceleration ``sqrt(v_r j)`` below ``alpha``, see :func:`_jerk_bound_double_s`) is
        over before one window: its average was a plateau at ``L / tau``, flat where the
        rest ramp's law ends with ``k = 2 / (3 r)`` (a short motion's ramp is 1/12 of the
        path), and broke the jerk limit 7-12x in the cell after the ramp.  Its guess is
        that double S instead.

        A longer rest-to-rest motion is no faster than the double S that reaches ``alpha``
        without cruising (:func:`_double_s_peak_speed`): a short motion at libfranka's jerk
        had been a triangle whose switch the average gave twice the jerk limit (2.1x at
        the sample points), and took 8-16 SCP iterations from it.  Measured alternating in
        one process on jerk.py's 60 paths: its short motions at 1x libfranka's jerk 0.21x
        the wall time (95 -> 44 iterations), at 0.1x 71 -> 33 iterations (two of them
        0.05 % and 0.09 % longer), the random paths and 0.01x unchanged (same iterations).
        """
        j = _path_jerk(self.limits, cfs)
        ratio = alpha / j
        known = np.isfinite(ratio) & (ratio > 0)
        if not known.any():
            return sq
        tau, j_med = float(np.median(ratio[known])), float(np.median(j[known]))
        length = u[-1] - u[0]
        # too short for alpha: the jerk-bound double S peaks below it (tau j: the alpha tau came from)
        jerk_bound = np.sqrt(_jerk_bound_peak_speed(length, j_med) * j_med) < tau * j_med
        if self.moving:
            smooth = _moving_average(u, sq, tau)
        elif jerk_bound:
            smooth = _jerk_bound_double_s(u, sq, j_med)
        else:  # no faster than the double S that reaches alpha without cruising
            v_a = _double_s_peak_speed(length, tau * j_med, j_med)
            smooth = _moving_average(u, np.minimum(sq, v_a**2), tau)
        if not np.isfinite(smooth).all():
            return sq
        return np.minimum(smooth, np.exp(2.0 * np.minimum(cap, 350.0)))

    def dense_check(self, profile: ExponentialProfile, points: int | None = None, zoom: bool = True):
        """Per cell: worst shifted ratio (n_limits, N), overall worst (N,), ``tau`` of the worst (N,).

        ``points`` per piece (default ``opts.check_points``); ``zoom``: see
        :func:`jointtime.constraints.dense_check`.  The check runs on the given
        path and the profile in its units, as retime's final gate does (``tau`` comes back
        in the SCP's): the coefficients kept at the first-level samples
        (:attr:`dense_samples`) then serve the gate too."""
        points = self.opts.check_points if points is None else points
        # the limits' coefficients at the first-level samples every iterate is checked with
        # are kept; a sampling of another density (a check_points below the gate's) is not
        cache = self.dense_samples if points == self.opts.check_points else None
        chk = cons.dense_check(self.unit.base, _to_path_units(profile, self.unit), self.limits, points, cache,
                               zoom=zoom)
        first = np.concatenate(([0], np.flatnonzero(np.diff(chk.piece_cell)) + 1))
        per = np.maximum.reduceat(chk.piece_worst, first, axis=1)
        piece_all = chk.piece_worst.max(axis=0)
        worst = np.maximum.reduceat(piece_all, first)
        cells = chk.piece_cell[first]
        hit = np.flatnonzero(piece_all >= worst[np.searchsorted(cells, chk.piece_cell)])
        _, pick = np.unique(chk.piece_cell[hit], return_index=True)
        tau = chk.piece_tau[hit[pick]] / self.unit.L
        return per, worst, tau


class _WeightedGram:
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
        # sorted, so these are its upper-triangle pairs (10^4 waypoints: 320,000 rows;
        # the 9 ordered pairs per row of all w * w took 30 MB more at the peak)
        i, j = np.triu_indices(w)
        a, b = cols[:, i].ravel(), cols[:, j].ravel()  # (P, pairs)
        keep = (a >= 0) & (b >= 0)
        v = (vals[:, i] * vals[:, j]).ravel()[keep]
        row = np.repeat(np.arange(P, dtype=np.int32), len(i))[keep]
        diag = np.arange(nx, dtype=np.int64)
        # (column * nx + row overflows int32 past ~46,000 unknowns)
        keys = np.r_[b[keep].astype(np.int64) * nx + a[keep], diag * nx + diag]  # CSC order: column, then row
        del a, b, keep
        uniq, slot = cons.sorted_unique(keys, return_inverse=True)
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
        return sp.csc_matrix((data, self._indices.copy(), self._indptr.copy()), shape=self._shape)


def _symmetric_product(U, x: np.ndarray) -> np.ndarray:
    """``P x`` for the symmetric ``P`` whose upper triangle ``U`` holds (PIQP's storage)."""
    return U @ x + U.T @ x - U.diagonal() * x


def _boundary_values(limits, path, boundary):
    """Each limit's true ratio at the two ends, for the boundary states ``(sd0, sdd0, sdf, sddf)``."""
    u0, uf = path.interval
    sd = np.array([boundary[0], boundary[2]])
    sdd = np.array([boundary[1], boundary[3]])
    for lim in limits:
        if lim.order > 2:  # the boundary state (udot, uddot) does not fix the jerk
            continue
        cf = lim.coefficients(path, np.array([u0, uf]))
        yield lim, cf, cons.values(lim.order, cf, sd, sdd), cons.ratios(lim.order, cf, sd, sdd)


def check_boundary(path, limits, boundary) -> None:
    """Raise :class:`InfeasibleError` if a boundary state breaks a limit (naming the joint)."""
    for lim, cf, val, r in _boundary_values(limits, path, boundary):
        for e, where in enumerate(("start", "end")):
            j = int(np.argmax(r[e]))
            if r[e, j] > 1 + 1e-9:
                bound = cf.hi[e, j] if val[e, j] >= 0 else cf.lo[e, j]
                raise InfeasibleError(
                    f"{where} state: joint {j} {lim.name} {val[e, j]:.6g} exceeds its limit {bound:.6g}")


def _no_motion(path, limits, boundary, what: str):
    """Raise the right error when the SCP finds no valid profile.

    The SCP's failure alone proves nothing (its rows are inner approximations
    on a finite grid), so TOPP-RA's reachability analysis decides: if it finds
    no motion either the problem is infeasible; if it does, our solver failed
    (TOPP-RA cannot impose boundary accelerations, so those are left out of its
    check).
    """
    from .baselines import toppra_profile

    # (TOPP-RA holds no jerk: without it, a "no motion" verdict still proves one.)  The
    # verdict comes from a fine grid: on nearly infeasible paths 1000 points gave
    # spurious "motions" of 5e5 s where 500, 2000, 4000 and 8000 found none.
    try:
        toppra_profile(path, [lim for lim in limits if lim.order <= 2], 2000, boundary[0], boundary[2])
    except InfeasibleError as e:
        raise InfeasibleError(
            "no velocity profile meets the limits and the boundary states (confirmed by "
            f"TOPP-RA's reachability analysis: {e}); {what}"
        ) from None
    raise SolverError(
        f"no valid profile found although TOPP-RA finds a motion for the boundary speeds: {what}; "
        "a finer grid (option segments) or a smaller boundary acceleration may help"
    )


#: Price of breaking the linearised rows by one (log) unit in elastic mode.
ELASTIC_WEIGHT = 1e3
#: Elastic iterations allowed before the SCP gives up finding a feasible iterate.
MAX_ELASTIC = 12


#: A refinement that touches few cells is followed by a QP in the unknowns of those cells
#: and WINDOW_CELLS cells on each side only, the others held (:func:`_solve_in_window`), if
#: that is at most WINDOW_FRACTION of the grid.  The last rounds on a 10,000-waypoint walk
#: refine 1-14 of 20,000 cells, each round a full QP of about a second before; an excess
#: that a refinement removes moves to the neighbouring cells at most (measured: 4 cells).
#: Only on grids of WINDOW_MIN_CELLS cells or more, where a whole QP costs 50 ms and more.
#: The window changes the iterates, and the SCP's stop (objective change below ``tol``)
#: can then come a few iterations earlier or later in a slow descent: on walks of 24-55
#: waypoints (~100 cells) 28 of 10,000 fuzz cases came out more than 0.1 % longer (at
#: most 0.58 %), for ~1 ms a round.  A whole QP after a window's convergence, to confirm
#: it, left 4 such cases (at most 0.39 %) but made the 10,000-waypoint walk slower than
#: without windows (21 QP solves instead of 17: the whole QP moved peaks, new rounds).
WINDOW_CELLS = 4
WINDOW_FRACTION = 0.1
WINDOW_MIN_CELLS = 1000

#: Sample points from which the SCP hands freed memory back after each iteration.
_TRIM_POINTS = 20_000


def _release_freed_memory() -> None:
    """Return the heap's free pages to the system (glibc's ``malloc_trim``; elsewhere nothing).

    glibc keeps freed heap memory for reuse, and after the first large array is freed
    it serves arrays up to that size from the heap: each SCP iteration's rows and
    temporaries then left ~20 MB more resident, 80 MB over a 10,000-waypoint walk
    (peak 510 MB; 428 MB with a fixed mmap threshold).  Trimming once per iteration
    releases what the last one freed, without changing the allocator's policy for the
    rest of the process.
    """
    libc = _glibc()
    if libc is not None:
        libc.malloc_trim(0)


@functools.cache
def _glibc():
    """glibc (``libc.so.6`` with ``malloc_trim``), or None elsewhere."""
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.malloc_trim  # noqa: B018 (raises AttributeError where it is not glibc)
    except (OSError, AttributeError):
        return None
    libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t]
    libc.free.restype, libc.free.argtypes = None, [ctypes.c_void_p]
    return libc


#: Block whose release sets glibc's dynamic mmap threshold (see :func:`_warm_allocator`).
_ALLOCATOR_BLOCK = 4 << 20


@functools.cache
def _warm_allocator() -> None:
    """Once per process: let glibc serve the SCP's temporaries from its heap.

    glibc maps every block above its mmap threshold (128 KiB at start) fresh from the
    system and returns its heap's top once more than twice that is free; both
    thresholds rise only when a mapped block is freed, to that block's size.  The
    SCP's temporaries on a 100-node grid are 150-300 KiB (2,600 samples x 7 joints),
    straddling the start values: each was mapped, faulted in page by page and
    unmapped again, ~140,000 page faults over 60 small paths.  Freeing one 4 MiB
    block, as any numpy program that once held such an array has done, moves the
    thresholds where glibc's own rule puts them (4 MiB, heap top kept up to 8 MiB):
    measured 10 % faster per path (alternating runs, 60 Panda paths), with glibc's
    adaptive policy left on (a fixed threshold, ``mallopt``, made the 10,000-waypoint
    walk 1.7x slower).  Nothing elsewhere than glibc.
    """
    libc = _glibc()
    if libc is not None:
        libc.free(libc.malloc(_ALLOCATOR_BLOCK))


def _solve_elastic(qp: QPSolver, P, c, A, b, G, h):
    """Phase-1 QP: ``min 0.5 x'Px + c'x + W s  s.t.  A x = b,  G x - s <= h,  s >= 0``.

    One slack ``s`` shared by all rows (the largest violation) keeps the QP
    small and well conditioned; it is always feasible.  Returns ``(result, x, s)``.
    """
    m, nx = G.shape
    Pe = sp.block_diag([P, sp.csr_matrix((1, 1))], format="csc")
    ce = np.r_[c, ELASTIC_WEIGHT]
    Ae = sp.hstack([A, sp.csr_matrix((A.shape[0], 1))], format="csr")
    Ge = sp.vstack([sp.hstack([G, -np.ones((m, 1))]), sp.csr_matrix(([-1.0], ([0], [nx])), shape=(1, nx + 1))],
                   format="csr")
    res = qp.solve(Pe, ce, Ae, b, Ge, np.r_[h, 0.0])
    sigma = float(res.x[nx]) if res.status == SOLVED else np.inf
    return res, res.x[:nx], sigma


def _solve_in_window(qp: QPSolver, P, c, A, b, G, h, x0: np.ndarray, cols: np.ndarray):
    """The QP with the unknowns outside ``cols`` held at ``x0``; returns ``(result, x)``.

    Rows that involve no unknown of the window are constants there and drop out; the
    others keep their part in the window, the held part moved to the right-hand side.
    The objective's cross terms (``P`` holds its upper triangle) enter the linear part.
    """
    held = np.where(cols, 0.0, x0)
    G, A = sp.csr_matrix(G), sp.csr_matrix(A)
    Gw, Aw = G[:, cols], A[:, cols]
    g_rows, a_rows = np.diff(Gw.indptr) > 0, np.diff(Aw.indptr) > 0
    Ph = _symmetric_product(P, held)
    res = qp.solve(P[cols][:, cols], c[cols] + Ph[cols], Aw[a_rows], (b - A @ held)[a_rows],
                   Gw[g_rows], (h - G @ held)[g_rows])
    x = x0.copy()
    if res.status == SOLVED:
        x[cols] = res.x
    return res, x


@dataclass
class _State:
    """Everything the SCP loop changes."""

    x: np.ndarray
    qp: QPSolver
    phase: str
    feasible: bool = False  # x meets every limit at the sample points
    elastic: bool = False  # the QPs are solved in phase-1 form
    prev: float | None = None  # objective of the previous iterate (same phase)
    refinements: int = 0
    elastic_iterations: int = 0
    qp_solves: int = 0
    window_solves: int = 0  # QPs solved in the unknowns of a local refinement only
    qp_time: float = 0.0
    t_rows: float = 0.0
    t_model: float = 0.0
    t_check: float = 0.0
    warmed_up: bool = False  # eq. (28) was run first (see _warm_up)
    rejected: int = 0  # consecutive QP steps the line search refused (see _accept)
    checked: tuple | None = None  # (x, points, dense check result) of the last dense check
    window: np.ndarray | None = None  # unknowns the next QP may move (after a local refinement), or all
    history: list = field(default_factory=list)
    durations: list = field(default_factory=list)
    phases: list = field(default_factory=list)


def _solve_qp(st: _State, prob: _Problem, rows: Rows, active, P, c):
    """Step 2: the QP of one iteration on a working set; returns ``(x or None, statuses tried)``.

    Solves with the ``active`` rows, adding rows the solution breaks (and those
    within 5 % of their bound) until none is broken at a point where a limit
    is broken too; after a local refinement in the unknowns of ``st.window`` only
    (:func:`_solve_in_window`), the whole QP if that fails.  When PIQP does not
    solve: all rows (a left-out row may be what bounds the QP); then, if the
    iterate is infeasible, elastic mode (an empty QP is often reported as
    "max iterations" rather than certified infeasible).
    """
    tried = []
    everything = ~rows.redundant(prob.pts)  # "all rows" below: all that can bind
    window, st.window = st.window, None  # one QP (and its working-set re-solves) per local refinement
    active &= everything
    while True:
        if st.elastic:  # all rows: the slack must see every broken one
            active |= everything
            window = None
        G = rows.matrix(prob.pts, active, prob.param.nx)
        if st.elastic:
            res, x, sigma = _solve_elastic(st.qp, P, c, prob.A, prob.b, G, rows.h[active])
        elif window is not None:
            res, x = _solve_in_window(st.qp, P, c, prob.A, prob.b, G, rows.h[active], st.x, window)
        else:
            res = st.qp.solve(P, c, prob.A, prob.b, G, rows.h[active])
            x = res.x
        st.qp_time += res.setup_time + res.solve_time
        st.qp_solves += 1
        if res.status != SOLVED:
            tried.append(f"{res.status} ({st.qp.size}{', elastic' if st.elastic else ''}"
                         f"{', window' if window is not None else ''})")
            if window is not None:  # the whole QP next
                window = None
            elif not active[everything].all():
                active |= everything
            elif not st.feasible and not st.elastic:  # the phase-1 QP always has a solution
                st.elastic = True
            else:
                return None, tried
            continue
        st.window_solves += window is not None
        value = rows.values(prob.pts, x)
        broken = ~active & (value > rows.h + 1e-9)
        if st.elastic and not broken.any():
            st.elastic_iterations += 1
            st.elastic = sigma > 1e-7  # leave elastic mode once no row needs the slack
            return x, tried
        if broken.any() and not st.elastic:
            # a row left out can be broken where every limit still holds (with its cell's
            # bounds): rows linearised far from where they bind are conservative, and a
            # 10,000-waypoint walk re-solved its QP up to 5 times per iteration for a few
            # such rows at points 30-70 % of the way to a limit.  The limits hold at the point,
            # which is what _accept checks of the iterate; a shape row is no limit
            holds = prob.point_ratios(x) <= prob.pts.margin
            broken &= ~holds[rows.point] if rows.shape is None else (~holds[rows.point] | rows.shape)
        if not broken.any():
            return x, tried
        # rows are in log form (value - h ~ log of the limit ratio near the
        # tangent): with the broken ones also take those within 5 % of their
        # bound, which would likely break at the next solve
        active |= value > rows.h - 0.05


def _accept(st: _State, prob: _Problem, x_qp: np.ndarray) -> None:
    """Step 3: the new iterate; a line search on the true time once feasible in phase "time",
    and back towards a feasible iterate if the step left the limits at the points."""
    x_new = x_qp
    alpha = 1.0
    if st.feasible and st.phase == "time":
        T_old = prob.time(st.x)
        for alpha in (1.0, 0.5, 0.25, 0.125, 0.0):
            x_new = st.x + alpha * (x_qp - st.x)
            if prob.time(x_new) <= T_old:
                break
    refused = alpha == 0.0 and not np.array_equal(x_qp, st.x)
    feasible = not st.elastic and prob.ratio_at_points(x_new) <= 1 + 1e-6
    if st.feasible and not feasible:
        # only rows linearised by a tangent of a convex function (order 3, far from
        # binding) can do this: back towards the feasible iterate, and if no step back
        # holds the limits, stay on it.  (Taking the infeasible point instead lost the
        # feasible iterate for good: the QPs around it returned it unchanged until the
        # iterations ran out, "no feasible iterate", on a short jerk-limited line.)
        for back in (0.5, 0.25, 0.125):
            x_try = st.x + back * (x_new - st.x)
            if prob.ratio_at_points(x_try) <= 1 + 1e-6:
                x_new, feasible = x_try, True
                break
        else:
            x_new, feasible, refused = st.x, True, True
    # a step refused entirely is not convergence: the rows were linearised too
    # conservatively around this iterate (an order-3 secant as wide as a long last step
    # can exclude the iterate itself); the next linearisation, around the same point
    # after a zero step, is the tight one
    st.rejected = st.rejected + 1 if refused else 0
    st.x = x_new
    st.history.append(prob.objective_value(x_new, st.phase))
    st.durations.append(prob.time(x_new))
    st.phases.append(st.phase)
    st.feasible = feasible


def _poor_start(st: _State, prob: _Problem, t_guess: float) -> bool:
    """The first iterate of the time objective takes more than ``e`` times the guess's time.

    The guess is close to the optimal speed almost everywhere, so a first
    iterate slower by more than one e-fold in ``udot`` on average lies far
    below the optimum, where the time objective's Newton model (trusted to
    about one e-fold per step) would crawl back up.
    """
    return st.phase == "time" and prob.time(st.x) > np.e * t_guess


def _checked(st: _State, prob: _Problem, points: int, zoom: bool = True):
    """:meth:`_Problem.dense_check` of the current iterate with ``points`` per piece, run once per iterate."""
    if st.checked is None or st.checked[1] != (points, zoom) or not np.array_equal(st.checked[0], st.x):
        t0 = time.perf_counter()
        st.checked = (st.x.copy(), (points, zoom), prob.dense_check(prob.param.profile(st.x), points, zoom))
        st.t_check += time.perf_counter() - t0
    return st.checked[2]


def _warm_up(st: _State) -> bool:
    """Switch a run of the time objective to eq. (28) until that converges, once.

    Far from the optimum (a poor start, see :func:`_poor_start`, or a first QP
    PIQP cannot solve: its Newton model weighs points by ``exp(-l)``, which spans
    many orders of magnitude near a slowly moving end) eq. (28), scale-free and
    without a step limit, gets the SCP close first.  Returns whether it switched.
    """
    if st.phase != "time" or st.warmed_up:
        return False
    st.phase, st.warmed_up, st.elastic, st.prev = "paper", True, False, None
    return True


def _refine(st: _State, prob: _Problem, refine_above: float, points: int, zoom: bool) -> bool:
    """Step 4: dense check of a feasible iterate; refine the cells that exceed a limit."""
    _, worst, where = _checked(st, prob, points, zoom)
    if not (worst > 1 + refine_above).any():
        return False
    # once a round is needed (an SCP iteration), it takes every cell with any
    # excess: the slow-down at the end then has less to remove (durations
    # measured shorter on 50 of 50 Panda paths, median 0.011 %)
    bad = np.flatnonzero(worst > 1)
    st.refinements += 1
    prob.refine(bad, where[bad], worst[bad])
    st.feasible = False
    st.window = prob.window(bad)  # the other cells' profile stands: only these need a new QP
    return True


def solve(path, limits, method: str, opts: Options, boundary) -> tuple:
    """Run the SCP; returns ``(profile, ScpInfo, dense_samples)``, the last the dense
    checks' cache (:func:`jointtime.constraints.dense_check`) for retime's final gate.

    ``limits`` is a sequence of limit objects (:mod:`jointtime.constraints`);
    ``boundary = (udot_0, uddot_0, udot_f, uddot_f)`` in the path's parameter, already
    through :func:`check_boundary` (as :func:`jointtime.retime` does first).
    """
    t_start = time.perf_counter()
    _warm_allocator()
    unit = _UnitPath(path)
    boundary_in = boundary
    boundary = tuple(b / unit.L for b in boundary)  # udot and uddot both scale by 1 / L
    prob = _Problem(unit, limits, method, opts, boundary)
    # The time objective's quadratic model only trusts steps of about one e-fold
    # in udot, so it would crawl from a start far below the optimum; the first
    # guess is a bang-bang profile near it, so "time" starts on it directly.
    # Measured on 50 Panda paths: 3 iterations (median) instead of 5-7 with
    # eq. (28) first, durations a median 0.005 % shorter.  A first iterate far
    # slower than the guess (an initial_slack far below |g|, say) is such a poor
    # start: eq. (28), which has no step limit, then runs to convergence first
    # (see _poor_start).
    st = _State(x=prob.initial_x(), qp=QPSolver(), phase=opts.objective)
    t_guess = prob.time(st.x)
    gate_points = max(opts.check_points, DENSE_POINTS)
    # a uniform slow-down would break moving boundary states, so refine fully there
    can_scale = not prob.moving
    refine_above = opts.refine_above if can_scale else 1e-7

    def fail(what: str):
        _no_motion(path, limits, boundary_in, f"{what} (grid of {prob.param.N} cells, "
                                              f"{st.refinements} refinements)")

    slack = opts.initial_slack  # the paper's J^0, first iteration only
    status = "max_iterations"
    x_prev = None
    for it in range(opts.max_iterations):
        t0 = time.perf_counter()
        l, k, kd = prob.lk(st.x)
        # the last step in k at each point: the trust region of order-3 rows (first: half of k)
        step = 0.25 * (np.abs(k) + 1.0) if x_prev is None else prob.pts.K @ (st.x - x_prev)
        x_prev = st.x
        rows = None  # (the last iteration's rows go before the new ones are built: 45 MB at 10^4 waypoints)
        if len(prob.pts) >= _TRIM_POINTS:
            _release_freed_memory()
        rows = prob.rows((l, k, kd, step), slack)  # 1. linearise
        # working set: rows far below their bound stay out while the QP keeps them
        active = rows.score >= opts.active_threshold if slack is None else np.ones(len(rows), bool)
        slack = None
        t1 = time.perf_counter()
        P, c = prob.objective_model(st.x, st.phase)
        st.t_rows += t1 - t0
        st.t_model += time.perf_counter() - t1
        x_qp, tried = _solve_qp(st, prob, rows, active, P, c)  # 2. solve the QP
        if x_qp is None and not st.feasible and _warm_up(st):
            continue  # the time model failed far from the optimum: eq. (28) first
        if x_qp is None:
            what = f"SCP iteration {it + 1}: PIQP returned " + ", then ".join(tried)
            if not st.feasible:
                fail(what)
            status = f"stopped early: {what}"  # keep the last feasible iterate
            break
        if st.elastic and st.elastic_iterations >= MAX_ELASTIC:
            fail(f"{st.elastic_iterations} elastic SCP iterations still break a linearised limit")
        _accept(st, prob, x_qp)  # 3. accept
        if it == 0 and _poor_start(st, prob, t_guess):
            _warm_up(st)
        obj = st.history[-1]
        tol = opts.tol if st.phase == opts.objective else 10 * opts.tol  # (28) only warms up "time"
        change = np.inf if st.prev is None else abs(obj - st.prev)  # since the last iterate (same phase)
        scale = max(abs(obj), 1e-12)
        converged = st.feasible and change <= tol * scale and st.rejected != 1  # (twice in a row: no descent from here)
        # the profile has settled: its peaks between the points stay where they are.  Refining
        # an iterate still moving by more than settle_tol spends the rounds on peaks that move
        # on (a 41-waypoint walk used all 8 while its time fell 7 %, and a uniform slow-down of
        # 2.7 % removed what remained); the first iterate of a phase is always checked, and a
        # converged one too whatever the two tolerances (with tol above settle_tol, moving ends
        # were left above a limit that no slow-down may remove)
        settled = converged or st.prev is None or change <= opts.settle_tol * scale
        st.prev = obj
        # a converged iterate is checked as densely as retime's final gate will
        # check it, so that the gate finds nothing the refinement could still fix; one
        # still moving only places its refinements, on the first-level samples with the
        # peaks between them estimated (no zoom: ~0.3 ms of a 1 ms check on small paths)
        points = gate_points if converged else opts.check_points
        # rounds at iterates still moving stop at max_refinements; a converged iterate may
        # use as many again.  With one budget, a jerk-limited walk spent it on the peaks of
        # iterates that crawled on, and its converged iterate, 1.9 % over the acceleration
        # limit, was slowed down uniformly by 0.94 % (refine_above promises 1e-4)
        budget = opts.max_refinements * (2 if converged else 1)
        if st.feasible and settled and st.refinements < budget and _refine(st, prob, refine_above, points, converged):
            continue  # 4. refined: the iterate is no longer feasible at the new points
        if not converged:  # 5. decide
            continue
        if st.phase != opts.objective:  # (28) converged: polish the traversal time
            st.phase, st.prev = opts.objective, None
            continue
        status = "converged"
        break
    if not st.feasible:
        fail(f"no feasible iterate in {len(st.history)} SCP iterations")
    profile = prob.param.profile(st.x)
    # the last check decides the slow-down: at least as dense as retime's final gate
    # (Trajectory.dense_check), so that a peak the gate would see is not left out
    per_limit, worst, _ = _checked(st, prob, gate_points)
    worst_ratio = float(worst.max())
    shift = 0.0
    if worst_ratio > 1.0:
        if not can_scale:
            if worst_ratio > 1 + 1e-6:
                fail(f"limits exceeded by {worst_ratio - 1:.2e} (relative) after {st.refinements} "
                     "refinements, and a uniform slow-down would change the moving boundary states")
        else:
            # udot -> s udot scales a limit of order m by s^m in shifted bounds and
            # keeps k: a provable fix that leaves rest-to-rest boundaries intact
            scale = min(float(r.max()) ** (-1.0 / lim.order)
                        for lim, r in zip(limits, per_limit) if r.max() > 1.0)
            shift = float(np.log(scale * (1 - 1e-12)))
    profile = _to_path_units(profile, unit, shift)
    info = ScpInfo(
        status=status,
        iterations=len(st.history),
        history=tuple(st.history),
        durations=tuple(st.durations),
        refinements=st.refinements,
        sample_points=len(prob.pts),
        grid_points=prob.param.N + 1,
        solve_time=time.perf_counter() - t_start,
        qp_time=st.qp_time,
        worst_ratio_before_scaling=worst_ratio,
        scaled_by=float(np.exp(shift)),
        timings={"rows": st.t_rows, "objective": st.t_model, "qp": st.qp_time, "check": st.t_check,
                 "qp_solves": st.qp_solves, "window_solves": st.window_solves,
                 "elastic_iterations": st.elastic_iterations},
        phases=tuple(st.phases),
    )
    return profile, info, prob.dense_samples
