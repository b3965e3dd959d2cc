"""The SCP loop (paper Sec. IV): linearise, solve, accept, refine, decide.

:func:`solve` runs the steps on one :class:`State`:

1. **linearise** (:meth:`Problem.rows`): every limit emits its rows at the sample
   points, the order-2 ones linearised around the current iterate (eqs. 29-30), and
   the objective gets its quadratic model (:meth:`Problem.objective_model`);
2. **solve the QP** (eq. 31, :func:`solve_qp`) on a working set of rows, adding any
   row the solution breaks at a point where it also breaks a limit.  Around an
   infeasible iterate (the first guess, or after a refinement) the linearised rows,
   inner approximations, can have no common point although motions exist; the QP is
   then solved in elastic (phase-1) form with one shared slack until the slack vanishes;
3. **accept** (:func:`accept`): the new iterate, with a line search on the true
   traversal time (convex combinations of points of the linearised feasible set stay in it);
4. **refine** (:func:`refine`): limits must hold at every instant, not only at the
   sample points, so every feasible iterate that has settled is checked densely
   inside every cell; where a limit is exceeded, the worst point becomes a new sample
   point, the cell's bounds are tightened by the excess, and the loop goes on;
5. **decide** (:func:`decide`): converged (objective change below ``tol`` after a step
   the line search took; a refused step is followed by one more linearisation around
   the same point) or not.

Exits, each with its status in :class:`ScpInfo`: ``"converged"``,
``"max_iterations"`` (the last feasible iterate), ``"stopped early: ..."`` (a QP
failed after a feasible iterate: that iterate).  Every failure goes through
:func:`jointtime.scp.failure.no_motion`.  After the loop a last dense check and,
rest-to-rest, a provable uniform slow-down remove a residual excess below
``refine_above`` (:func:`finish`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .. import _allocator
from ..dense import DENSE_POINTS, slows_down_exactly
from ..qp import SOLVED, QPSolver
from ..rows import Rows, matvec
from .failure import no_motion
from .grid import UnitPath, to_path_units
from .options import Boundary, Options, ScpInfo, Solution
from .problem import CellCheck, Problem
from .shape import guess_in_band, guess_in_snap
from .slowdown import local_drop, lowered

#: Price of breaking the linearised rows by one (log) unit in elastic mode.
ELASTIC_WEIGHT = 1e3
#: Elastic iterations allowed before the SCP gives up finding a feasible iterate.
MAX_ELASTIC = 12
#: The first iterate after a refinement round is converged if its step is at most this times
#: ``sqrt(tol)``, where a local slow-down may stand in for its round (see :func:`decide`).
AFTER_ROUND_STEP = 2.0
#: Cells whose excess a drop in ``l`` of at most this times ``refine_above`` removes are left
#: out of a local slow-down (the uniform one after it removes their excess for at most a
#: quarter of ``refine_above`` of the duration; see :func:`slow_down_locally`).
LOCAL_FLOOR = 0.25
#: Local drops stacked at most (see :func:`slow_down_locally`).
LOCAL_PASSES = 2
#: Sample points from which the SCP hands freed memory back after each iteration
#: (:func:`jointtime._allocator.release_freed_memory`).
TRIM_POINTS = 20_000


@dataclass
class Checked:
    """The last dense check: of which iterate, at which density, with what result."""

    x: np.ndarray
    points: int
    zoom: bool
    result: CellCheck


@dataclass
class Slowed:
    """A local slow-down of the converged iterate ``x`` (:mod:`jointtime.scp.slowdown`):
    the unknowns of the lowered profile and its dense check (zoomed, as dense as the gate's)."""

    x: np.ndarray
    lowered: np.ndarray
    result: CellCheck


@dataclass
class State:
    """Everything the SCP loop changes."""

    x: np.ndarray
    qp: QPSolver
    phase: str
    feasible: bool = False  # x meets every limit at the sample points
    refined: bool = False  # x met them at the points before the refinement round just placed
    elastic: bool = False  # the QPs are solved in phase-1 form
    prev: float | None = None  # objective of the previous iterate (same phase)
    x_prev: np.ndarray | None = None  # the iterate the last rows were linearised at
    refinements: int = 0
    refinements_seen: int = 0  # refinements when the last iterate was decided on
    elastic_iterations: int = 0
    qp_solves: int = 0
    window_solves: int = 0  # QPs solved in the unknowns of a local refinement only
    qp_time: float = 0.0
    t_rows: float = 0.0
    t_model: float = 0.0
    t_check: float = 0.0
    warmed_up: bool = False  # eq. (28) was run first (see warm_up)
    rejected: int = 0  # consecutive QP steps the line search refused (see accept)
    checked: Checked | None = None
    slowed: Slowed | None = None  # a local slow-down that stands in for a refinement round (see refine)
    ratios: tuple | None = None  # (x, prob.point_ratios(x)) of the last QP solution solve_qp checked
    window: np.ndarray | None = None  # unknowns the next QP may move (after a local refinement), or all
    history: list = field(default_factory=list)
    durations: list = field(default_factory=list)
    rounds: list = field(default_factory=list)  # each refinement round's (cells, tau, worst)
    phases: list = field(default_factory=list)

    @property
    def usable(self) -> bool:
        """``x`` is a motion :func:`finish` can return: feasible at the points, or feasible
        before the refinement round just placed (up to the excess its dense check measured)."""
        return self.feasible or self.refined


def solve_elastic(qp: QPSolver, P, c, A, b, G, h):
    """Phase-1 QP: ``min 0.5 x'Px + c'x + W s  s.t.  A x = b,  G x - s <= h,  s >= 0``.

    One slack ``s`` shared by all rows (the largest violation) keeps the QP
    small and well conditioned; it is always feasible.  Returns ``(result, x, s)``.

    PIQP is handed the objective divided by ``W``, the slack at price 1: the same
    minimiser, but PIQP does not scale the cost (its ``preconditioner_scale_cost`` is
    off), and against a slack priced at ``W`` an objective of order one (the time's
    Newton model is relative) leaves its interior-point iterations crawling along the
    slack, past its iteration limit (``docs/decisions.md``, "The elastic QP's cost in the
    slack's units").
    """
    m, nx = G.shape
    Pe = sp.block_diag([P / ELASTIC_WEIGHT, sp.csr_matrix((1, 1))], format="csc")
    ce = np.r_[c / ELASTIC_WEIGHT, 1.0]
    Ae = sp.hstack([A, sp.csr_matrix((A.shape[0], 1))], format="csr")
    Ge = sp.vstack([sp.hstack([G, -np.ones((m, 1))]), sp.csr_matrix(([-1.0], ([0], [nx])), shape=(1, nx + 1))],
                   format="csr")
    res = qp.solve(Pe, ce, Ae, b, Ge, np.r_[h, 0.0])
    sigma = float(res.x[nx]) if res.status == SOLVED else np.inf
    return res, res.x[:nx], sigma


def _symmetric_product(U, x: np.ndarray) -> np.ndarray:
    """``P x`` for the symmetric ``P`` whose upper triangle ``U`` holds (PIQP's storage)."""
    return U @ x + U.T @ x - U.diagonal() * x


def solve_in_window(qp: QPSolver, P, c, A, b, G, h, x0: np.ndarray, cols: np.ndarray):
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


def solve_qp(st: State, prob: Problem, rows: Rows, active, P, c):
    """Step 2: the QP of one iteration on a working set; returns ``(x or None, statuses tried)``.

    Solves with the ``active`` rows, adding rows the solution breaks (and those
    within 5 % of their bound) until none is broken at a point where a limit
    is broken too; after a local refinement in the unknowns of ``st.window`` only
    (:func:`solve_in_window`), the whole QP if that fails.  When PIQP does not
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
            res, x, sigma = solve_elastic(st.qp, P, c, prob.A, prob.b, G, rows.h[active])
        elif window is not None:
            res, x = solve_in_window(st.qp, P, c, prob.A, prob.b, G, rows.h[active], st.x, window)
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
            # bounds): rows linearised far from where they bind are conservative.  The
            # limits hold at the point, which is what accept checks of the iterate; a
            # shape row is no limit
            st.ratios = x, prob.point_ratios(x)  # (accept's feasibility test of this x reads them)
            holds = st.ratios[1] <= prob.pts.margin
            broken &= ~holds[rows.point] if rows.shape is None else (~holds[rows.point] | rows.shape)
        if not broken.any():
            return x, tried
        # rows are in log form (value - h ~ log of the limit ratio near the
        # tangent): with the broken ones also take those within 5 % of their
        # bound, which would likely break at the next solve
        active |= value > rows.h - 0.05


def accept(st: State, prob: Problem, x_qp: np.ndarray) -> None:
    """Step 3: the new iterate; a line search on the true time once feasible in phase "time",
    and back towards a feasible iterate if the step left the limits at the points."""
    x_new = x_qp
    alpha = 1.0
    timed = None  # (x, its traversal time) of the line search's last trial
    if st.feasible and st.phase == "time":
        T_old = st.durations[-1]  # (st.x is the iterate accepted last)
        for alpha in (1.0, 0.5, 0.25, 0.125, 0.0):
            x_new = st.x + alpha * (x_qp - st.x)
            timed = x_new, prob.time(x_new)
            if timed[1] <= T_old:
                break
    refused = alpha == 0.0 and not np.array_equal(x_qp, st.x)
    feasible = not st.elastic and ratio_at_points(st, prob, x_new) <= 1 + 1e-6
    if st.feasible and not feasible:
        # only rows linearised by a tangent of a convex function (order 3, far from
        # binding) can do this: back towards the feasible iterate, and if no step back
        # holds the limits, stay on it (the feasible iterate must not be lost)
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
    T_new = timed[1] if timed is not None and timed[0] is x_new else prob.time(x_new)
    st.history.append(T_new if st.phase == "time" else prob.objective_value(x_new, st.phase))
    st.durations.append(T_new)
    st.phases.append(st.phase)
    st.feasible = feasible
    st.refined = False


def ratio_at_points(st: State, prob: Problem, x: np.ndarray) -> float:
    """:meth:`Problem.ratio_at_points` of ``x``, from the point ratios :func:`solve_qp` computed
    if they are of this very array (the QP solution taken without a line search)."""
    kept, st.ratios = st.ratios, None
    if kept is not None and kept[0] is x:
        return float(kept[1].max())
    return prob.ratio_at_points(x)


def poor_start(st: State, prob: Problem, t_guess: float) -> bool:
    """The first iterate of the time objective takes more than ``e`` times the guess's time.

    The guess is close to the optimal speed almost everywhere, so a first
    iterate slower by more than one e-fold in ``udot`` on average lies far
    below the optimum, where the time objective's Newton model (trusted to
    about one e-fold per step) would crawl back up.
    """
    return st.phase == "time" and st.durations[-1] > np.e * t_guess  # (the time of st.x, accepted last)


def checked(st: State, prob: Problem, points: int, zoom: bool = True) -> CellCheck:
    """:meth:`Problem.dense_check` of the current iterate with ``points`` per piece, run once per iterate."""
    c = st.checked
    if c is None or (c.points, c.zoom) != (points, zoom) or not np.array_equal(c.x, st.x):
        t0 = time.perf_counter()
        st.checked = c = Checked(st.x.copy(), points, zoom, prob.dense_check(prob.param.profile(st.x), points, zoom))
        st.t_check += time.perf_counter() - t0
    return c.result


def warm_up(st: State) -> bool:
    """Switch a run of the time objective to eq. (28) until that converges, once.

    Far from the optimum (a poor start, see :func:`poor_start`, or a first QP
    PIQP cannot solve: its Newton model weighs points by ``exp(-l)``, which spans
    many orders of magnitude near a slowly moving end) eq. (28), scale-free and
    without a step limit, gets the SCP close first.  Returns whether it switched.
    """
    if st.phase != "time" or st.warmed_up:
        return False
    st.phase, st.warmed_up, st.elastic, st.prev = "paper", True, False, None
    return True


def band_failed(st: State, prob: Problem) -> bool:
    """No feasible iterate found with a moving end's band (:func:`jointtime.scp.shape.band_rows`).

    The band is a shape, not a limit: a boundary state the limits make leave its
    acceleration faster than the band's path jerk allows (beyond what
    :func:`jointtime.scp.grid.drift_jerk` estimates) is then retimed without it, from the
    start (:func:`solve` with ``band=False``); the snap rows of
    :func:`jointtime.scp.shape.snap_rows`, a shape too, go with it."""
    shapes = bool(np.isfinite(prob.band_jerk).any()) or any(p is not None for p in prob.snap)
    return not st.feasible and shapes


def uniform_shift(limits, chk: CellCheck) -> float:
    """``log s`` of the uniform slow-down ``udot -> s udot`` that brings the worst ratios of
    ``chk`` to 1 (0 if none exceeds it): an order-``m`` limit without a value at rest scales by
    ``s^m``."""
    over = [float(r.max()) ** (-1.0 / lim.order) for lim, r in zip(limits, chk.per_limit) if r.max() > 1.0]
    return float(np.log(min(over) * (1 - 1e-12))) if over else 0.0


def slow_down_locally(st: State, prob: Problem, chk: CellCheck, points: int, refine_above: float) -> bool:
    """In place of a refinement round at the converged iterate: the local slow-down of
    :mod:`jointtime.scp.slowdown`, kept (``st.slowed``) if, with the uniform slow-down of what
    its dense check still finds, it lengthens the motion by at most ``refine_above`` and by
    no more than the uniform slow-down of ``chk``'s excess alone would.

    A flank of the drop can itself exceed a limit (its ``sigma'`` enters the acceleration):
    up to :data:`LOCAL_PASSES` drops are stacked, each for what the last one's check found.
    For limits the uniform slow-down scales exactly (:func:`jointtime.dense.slows_down_exactly`,
    as :func:`solve` calls it)."""
    orders = np.array([lim.order for lim in prob.limits], dtype=float)
    budget = st.durations[-1] * min(1.0 + refine_above, float(np.exp(-uniform_shift(prob.limits, chk))))
    x, found = st.x, chk
    for _ in range(LOCAL_PASSES):
        drop = local_drop(prob.param, found.per_limit, orders, LOCAL_FLOOR * refine_above)
        if drop is None:
            return False
        x = lowered(prob.param, x, *drop)
        if np.abs(prob.A @ x - prob.b).max(initial=0.0) > 1e-9:
            return False
        T = prob.time(x)
        if T > budget:  # (the uniform slow-down after it only adds)
            return False
        t0 = time.perf_counter()
        found = prob.dense_check(prob.param.profile(x), points, True)
        st.t_check += time.perf_counter() - t0
        if T * np.exp(-uniform_shift(prob.limits, found)) <= budget:
            st.slowed = Slowed(st.x.copy(), x, found)
            return True
    return False


def refine(st: State, prob: Problem, refine_above: float, points: int, zoom: bool, local: bool = False) -> bool:
    """Step 4: dense check of a feasible iterate; refine the cells that exceed a limit.

    Once a round is needed it takes every cell with any excess (not only those above
    ``refine_above``): the slow-down at the end then has less to remove.  ``local``: at the
    converged iterate (``zoom``) a local slow-down that costs at most ``refine_above`` of the
    duration stands in for the round (:func:`slow_down_locally`)."""
    chk = checked(st, prob, points, zoom)
    worst, where = chk.worst, chk.tau
    if not (worst > 1 + refine_above).any():
        return False
    if zoom and local and slow_down_locally(st, prob, chk, points, refine_above):
        return False
    bad = np.flatnonzero(worst > 1)
    st.refinements += 1
    st.rounds.append((bad, where[bad], worst[bad]))
    prob.refine(bad, where[bad], worst[bad])
    st.feasible, st.refined = False, True
    st.window = prob.window(bad)  # the other cells' profile stands: only these need a new QP
    return True


@dataclass(frozen=True)
class Decision:
    """What step 5 found about the iterate just accepted."""

    converged: bool  # feasible, objective settled below tol, after a step the line search took
    settled: bool  # its peaks between the points stay where they are: worth a dense check
    points: int  # the dense check's samples per piece
    budget: int  # refinement rounds allowed so far


def decide(st: State, opts: Options, gate_points: int, step: float = np.inf,
           after_round_step: float = 1.0) -> Decision:
    """Step 5: convergence, and whether (and how densely) to check the iterate.

    Converged: feasible, and the objective changed by at most ``tol`` (relative) since the
    last iterate, or, for the first iterate after a refinement round, the step from the
    last one (``step``: the largest change of ``l = log udot`` at the sample points) is at
    most ``after_round_step`` times ``sqrt(tol)``.  A round changes the problem (tighter
    bounds in a few cells), so the change since the last iterate measures the round, not the
    descent; an SCP step linearised at a point that close to the new iterate leaves a change
    of second order in the step for the next one (Newton's model of the time and the rows'
    tangents are exact to first order), below ``tol`` (``docs/decisions.md``, "Converged
    after a refinement round").  :func:`solve` passes 0 with order-3 limits (their rows are
    secants over a trust region, not tangents), :data:`AFTER_ROUND_STEP` where a local
    slow-down may stand in for the converged iterate's round, and 1 elsewhere (there a
    converged iterate's zoomed check, before a round that follows anyway, costs about what
    the QP it saves would: torque's Pinocchio evaluations at every zoom sample).

    An iterate still moving by more than ``settle_tol`` is not refined (its peaks move
    on); the first iterate of a phase is always checked, and a converged one too,
    whatever the two tolerances.  A converged iterate is checked as densely as retime's
    final gate will check it, so that the gate finds nothing the refinement could still
    fix; one still moving only places its refinements (no zoom).  Rounds at iterates
    still moving stop at ``max_refinements``; a converged iterate may use as many again.
    """
    obj = st.history[-1]
    tol = opts.tol if st.phase == opts.objective else 10 * opts.tol  # (28) only warms up "time"
    change = np.inf if st.prev is None else abs(obj - st.prev)  # since the last iterate (same phase)
    scale = max(abs(obj), 1e-12)
    after_round = st.refinements > st.refinements_seen
    st.refinements_seen = st.refinements
    small = change <= tol * scale or (after_round and st.rejected == 0 and after_round_step > 0
                                      and step <= after_round_step * np.sqrt(tol))
    converged = st.feasible and small and st.rejected != 1  # (twice in a row: no descent from here)
    settled = converged or st.prev is None or change <= opts.settle_tol * scale
    st.prev = obj
    return Decision(converged, settled, gate_points if converged else opts.check_points,
                    opts.max_refinements * (2 if converged else 1))


def finish(st: State, prob: Problem, limits, unit: UnitPath, gate_points: int, can_scale: bool, fail):
    """After the loop: the last dense check (at least as dense as retime's gate) and,
    rest-to-rest, the uniform slow-down that removes what remains.

    ``udot -> s udot`` scales a limit of order ``m`` by ``s^m`` in shifted bounds and
    keeps ``k``: a provable fix that leaves rest-to-rest boundaries intact.  A local
    slow-down kept for the converged iterate (``st.slowed``, :func:`slow_down_locally`) comes
    first, with its own dense check.  Returns ``(profile in path units, worst ratio before
    scaling, log of the slow-down, the local slow-down's factor on the duration)``.
    """
    slowed = st.slowed
    lowered_by = 1.0
    if slowed is not None and np.array_equal(slowed.x, st.x):
        profile, chk = prob.param.profile(slowed.lowered), slowed.result
        lowered_by = prob.time(slowed.lowered) / prob.time(st.x)
    else:
        profile, chk = prob.param.profile(st.x), checked(st, prob, gate_points)
    worst_ratio = float(chk.worst.max())
    shift = 0.0
    if worst_ratio > 1.0:
        if not can_scale:
            if worst_ratio > 1 + 1e-6:
                fail(f"limits exceeded by {worst_ratio - 1:.2e} (relative) after {st.refinements} "
                     "refinements, and a uniform slow-down would change the moving boundary states")
        else:
            shift = uniform_shift(limits, chk)
    law = to_path_units(profile, unit, shift)
    if gate_points == DENSE_POINTS and (shift == 0.0 or slows_down_exactly(limits)):
        # retime's gate would check this law at the same samples: the check just made,
        # slowed down exactly (LimitCheck.slowed_down), is its result
        prob.dense_samples["verified"] = law, chk.check.slowed_down(limits, float(np.exp(shift)))
    return law, worst_ratio, shift, lowered_by


def line_speed(prob: Problem) -> float:
    """``log`` of the order-1 speed cap in the middle of the grid (along a straight line the
    cap is one constant): the level :mod:`jointtime.scp.linetable` gives ``l`` relative to."""
    speed = prob.first_caps.speed
    return float(speed[len(speed) // 2])


def solve(path, limits, method: str, opts: Options, boundary, band: bool = True, warm=None,
          record: dict | None = None) -> Solution:
    """Run the SCP on ``path`` within ``limits``; returns a :class:`Solution`.

    Parameters
    ----------
    path : JointPath
    limits : sequence of limit objects (:mod:`jointtime.constraints`)
    method : {"continuous", "discontinuous"}
    opts : Options
    boundary : Boundary or 4-tuple
        ``(udot_0, uddot_0, udot_f, uddot_f)`` in the path's parameter, already
        through :func:`jointtime.scp.check_boundary` (as :func:`jointtime.retime` does first).
    band : bool
        Impose the moving ends' band (:func:`jointtime.scp.shape.band_rows`); a run that
        finds no feasible iterate with it starts again without (:func:`band_failed`).
    warm : jointtime.scp.linetable.Warm, optional
        A first iterate and refinement rounds known in advance (a straight line's, from
        :mod:`jointtime.scp.linetable`): the rounds are placed before the first QP and the
        SCP starts from the iterate, ``l`` relative to the order-1 speed cap (ignored if its
        grid is not this problem's).
    record : dict, optional
        Filled with what :mod:`jointtime.scp.linetable` tabulates: ``"l"`` and ``"k"`` at the
        nodes of the last iterate (``l`` relative to the order-1 speed cap) and ``"rounds"``,
        each refinement round's ``(cells, tau, worst)``.

    Returns
    -------
    Solution
        The profile, :class:`ScpInfo`, and the dense checks' cache for retime's final gate.
    """
    t_start = time.perf_counter()
    _allocator.warm_up()
    unit = UnitPath(path)
    boundary_in = Boundary(*boundary)
    prob = Problem(unit, limits, method, opts, boundary_in.per_length(unit.L), band)
    guess_jerk = prob.band_jerk  # (the first guess keeps the band's shape without its rows too)
    if not band:
        prob.band_jerk = np.full(2, np.inf)
    # The time objective's quadratic model only trusts steps of about one e-fold in udot;
    # the first guess is a bang-bang profile near the optimum, so "time" starts on it
    # directly, unless the first iterate shows a poor start (see poor_start)
    if warm is not None and len(warm.l) == prob.param.N + 1 and not prob.moving:
        if warm.rounds:  # (all rounds' points in one extension)
            prob.refine(*(np.concatenate(part) for part in zip(*warm.rounds)))
        x0 = prob.param.to_x(warm.l + line_speed(prob), warm.k)
    else:
        warm = None
        x0 = prob.initial_x()
        if prob.moving:  # a moving end's band (scp.shape) holds for the first iterate too
            x0 = guess_in_band(prob.param, x0, prob.boundary, prob.band_reach, guess_jerk)
            x0 = guess_in_snap(prob.param, x0, prob.snap)
    st = State(x=x0, qp=QPSolver(), phase=opts.objective)
    if warm is not None:
        st.refinements = len(warm.rounds)  # (the first iterate's step decides, see decide)
    t_guess = prob.time(st.x)
    gate_points = max(opts.check_points, DENSE_POINTS)
    # a uniform slow-down would break moving boundary states, so refine fully there
    can_scale = not prob.moving
    refine_above = opts.refine_above if can_scale else 1e-7
    # a local slow-down in place of the converged iterate's round: rest to rest (it ends in the
    # uniform one), without order-3 limits (its flanks' sigma'' enters the jerk directly), and
    # where the uniform slow-down scales every limit exactly (joint velocity and acceleration;
    # torque's dense checks cost what the saved QP would, docs/decisions.md)
    local = can_scale and not prob.jerk and slows_down_exactly(limits)
    after_round_step = 0.0 if prob.jerk else (AFTER_ROUND_STEP if local else 1.0)

    def fail(what: str):
        no_motion(path, limits, boundary_in, f"{what} (grid of {prob.param.N} cells, "
                                              f"{st.refinements} refinements)")

    slack = opts.initial_slack  # the paper's J^0, first iteration only
    status = "max_iterations"
    for it in range(opts.max_iterations):
        t0 = time.perf_counter()
        lin = prob.linearisation(st.x, st.x_prev)
        st.x_prev = st.x
        rows = None  # (the last iteration's rows go before the new ones are built)
        if len(prob.pts) >= TRIM_POINTS:
            _allocator.release_freed_memory()
        rows = prob.rows(lin, slack)  # 1. linearise
        # working set: rows far below their bound stay out while the QP keeps them
        active = rows.score >= opts.active_threshold if slack is None else np.ones(len(rows), bool)
        slack = None
        t1 = time.perf_counter()
        P, c = prob.objective_model(st.x, st.phase)
        st.t_rows += t1 - t0
        st.t_model += time.perf_counter() - t1
        x_qp, tried = solve_qp(st, prob, rows, active, P, c)  # 2. solve the QP
        if x_qp is None and band_failed(st, prob):
            return solve(path, limits, method, opts, boundary, band=False)
        if x_qp is None and not st.usable and warm_up(st):
            continue  # the time model failed far from the optimum: eq. (28) first
        if x_qp is None:
            what = f"SCP iteration {it + 1}: PIQP returned " + ", then ".join(tried)
            if not st.usable:
                fail(what)
            status = f"stopped early: {what}"  # keep the last feasible (or just refined) iterate
            break
        if st.elastic and st.elastic_iterations >= MAX_ELASTIC // 2 and band_failed(st, prob):
            return solve(path, limits, method, opts, boundary, band=False)
        if st.elastic and st.elastic_iterations >= MAX_ELASTIC:
            fail(f"{st.elastic_iterations} elastic SCP iterations still break a linearised limit")
        x_lin = st.x
        accept(st, prob, x_qp)  # 3. accept
        if it == 0 and poor_start(st, prob, t_guess):
            warm_up(st)
        step = float(np.abs(matvec(prob.pts.L, st.x - x_lin)).max(initial=0.0))
        d = decide(st, opts, gate_points, step, after_round_step)  # 5. decide (what to check)
        if st.feasible and d.settled and st.refinements < d.budget \
                and refine(st, prob, refine_above, d.points, d.converged, local and st.phase == opts.objective):
            continue  # 4. refined: the iterate is no longer feasible at the new points
        if not d.converged:
            continue
        if st.phase != opts.objective:  # (28) converged: polish the traversal time
            st.phase, st.prev = opts.objective, None
            continue
        status = "converged"
        break
    if not st.usable:
        fail(f"no feasible iterate in {len(st.history)} SCP iterations")
    # an iterate refined in the last iteration is feasible up to the excess its dense check
    # measured, which finish removes (rest to rest) or refuses (moving ends)
    if record is not None:
        lk = st.x * prob.param.col_scale
        record.update(l=lk[:prob.param.N + 1] - line_speed(prob), k=lk[prob.param.N + 1:], rounds=st.rounds)
    profile, worst_ratio, shift, lowered_by = finish(st, prob, limits, unit, gate_points, can_scale, fail)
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
        lowered_by=lowered_by,
        timings={"rows": st.t_rows, "objective": st.t_model, "qp": st.qp_time, "check": st.t_check,
                 "qp_solves": st.qp_solves, "window_solves": st.window_solves,
                 "elastic_iterations": st.elastic_iterations},
        phases=tuple(st.phases),
    )
    return Solution(profile, info, prob.dense_samples)
