"""Sequential convex programming for the exponential time scaling (paper Sec. IV).

Each iteration linearises the concave part of the acceleration rows around
the previous iterate (eq. 29-30), builds the objective's quadratic model and
solves one sparse QP (eq. 31).  The loop stops, as in the paper, when the
iterate is feasible and the objective changed by less than a tolerance.

Limits must hold at every instant, not only at the sample points (notes,
section 5), so after convergence the profile is checked densely inside every
segment; where a limit is exceeded the worst point becomes a new sample
point and the SCP continues from the current iterate.  A last, provable
safeguard scales the whole motion down if a residual excess remains.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .constraints import Points, Rows, kinematic_constraints, velocity_limit_curve
from .errors import InfeasibleError, SolverError
from .limits import Limits
from .path import JointPath
from .qp import SOLVED, QPSolver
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
        Dense check samples per cell for the a posteriori limit check.
    max_refinements, refine_above : int, float
        Cells whose dense check exceeds a limit by more than ``refine_above``
        (relative) get a new sample point at their worst instant and their
        bounds tightened by the excess; the SCP continues, at most
        ``max_refinements`` times.  What remains (at most
        ``refine_above`` after the last round) is removed by scaling the whole
        profile down, which costs at most that fraction of duration.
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
    check_points: int = 24
    max_refinements: int = 8
    active_threshold: float = 0.5
    refine_above: float = 1e-4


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

    def __init__(self, path: JointPath):
        self.base = path
        self.u0, self.L = path.interval[0], path.length
        self.dof = path.dof
        self.knots = (path.knots_u - self.u0) / self.L  # the waypoints' parameters

    def __call__(self, v, order: int = 0) -> np.ndarray:
        return self.base(self.u0 + self.L * np.asarray(v, dtype=float), order) * self.L**order


def _to_path_units(p: ExponentialProfile, unit: _UnitPath, shift: float = 0.0) -> ExponentialProfile:
    """The profile in the original path parameter (``l + log L``, ``k / L``), ``l`` shifted by ``shift``."""
    L = unit.L
    return ExponentialProfile(unit.u0 + L * p.u, p.kind, p.la + np.log(L) + shift, p.ka / L, p.kb / L, p.beta)


class _Problem:
    """One method on one grid: sample points, equalities, objective pieces."""

    def __init__(self, path: JointPath, limits: Limits, method: str, opts: Options, boundary):
        sd0, sdd0, sdf, sddf = boundary
        u0, uf = path.interval
        L = uf - u0

        def end_cell(sd, sdd):
            if sd == 0:
                return opts.ramp_fraction * L
            k = abs(sdd) / sd**2
            # cells shorter than the profile's own length scale 1/k: with k pinned
            # over the first cell ("discontinuous") the acceleration grows by e^(2 k h)
            return 0.05 / k if k > 0 else None

        grid = make_grid(u0, uf, opts.segments, (end_cell(sd0, sdd0), end_cell(sdf, sddf)), opts.grading)
        self.path, self.limits, self.opts = path, limits, opts
        self.boundary = boundary
        self.param = Parametrization(grid, method, sd0 == 0, sdf == 0)
        self.constraints = kinematic_constraints(limits)
        self.A, self.b = self.param.equalities(sd0, sdd0, sdf, sddf)
        self.Lq, self.lcq, self.wq = self.param.time_quadrature()
        self.l_reach = self._reachable_speed()
        seg, tau = self._initial_samples()
        self.set_points(seg, tau, np.ones(len(seg)))
        self._dense = None  # cached path derivatives at the dense check samples
        self._paper = None

    def _reachable_speed(self) -> float:
        """``log`` of a path speed the motion cannot exceed, times e (a finite cap where
        ``s(u)`` is unbounded): ``udot^2 <= udot_0^2 + udot_f^2 + 2 alpha L`` with ``alpha``
        the largest path acceleration the joint limits allow anywhere on the grid."""
        dq = self.path(self.param.u, 1)
        lmax = velocity_limit_curve(dq, self.limits.velocity)
        with np.errstate(divide="ignore"):
            alpha = np.min(self.limits.acceleration / np.abs(dq), axis=1)
        alpha = alpha[np.isfinite(alpha)]
        sd0, _, sdf, _ = self.boundary
        if alpha.size:
            return 0.5 * float(np.log(sd0**2 + sdf**2 + 2.0 * alpha.max() * self.path.length)) + 1.0
        finite = lmax[np.isfinite(lmax)]
        return float(finite.max()) + 1.0 if finite.size else 20.0

    def _initial_samples(self):
        p, n = self.param, self.opts.interior_points
        seg, tau = [], []
        frac = np.arange(n + 1) / (n + 1)
        for i in range(p.N):
            h = p.h[i]
            if p.kind[i] == EXP:
                f = frac
                nxt_exp = i + 1 < p.N and p.kind[i + 1] == EXP
                if not p.continuous or not nxt_exp:
                    f = np.r_[f, 1.0]
            else:  # distance from the resting end; 0 itself is trivially feasible
                d = np.array([1.0, 0.75, 0.5, 0.25, 0.1, 0.01])
                f = d if p.kind[i] == RAMP_START else 1.0 - d
            seg.append(np.full(len(f), i))
            tau.append(f * h)
        return np.concatenate(seg), np.concatenate(tau)

    def set_points(self, seg, tau, margin):
        u = self.param.u[seg] + tau
        dq, ddq = self.path(u, 1), self.path(u, 2)
        L, lc, K, kc = self.param.maps(seg, tau)
        lmax = velocity_limit_curve(dq, self.limits.velocity)
        p = self.param
        pinned = np.diff(K.indptr) == 0  # inside a rest ramp
        if p.kind[0] == EXP:  # moving start: k(u0) is fixed by the boundary acceleration
            pinned |= (seg == 0) & (tau == 0)
        if p.kind[-1] == EXP:
            pinned |= (seg == p.N - 1) & (tau == p.h[-1])
        self.pts = Points(seg, tau, u, dq, ddq, L, lc, K, kc, lmax, np.minimum(lmax, self.l_reach),
                          margin, pinned)

    def refine(self, cells, tau, worst):
        """Add a sample point at ``tau`` in each of ``cells`` and tighten the cells' bounds.

        Between sample points a limit overshoots by about the curvature of the
        profile times the spacing squared, which changes little from one
        iteration to the next; dividing the cell's bounds by the overshoot just
        seen removes most of it in one round, the new point the rest.
        """
        factor = np.ones(self.param.N)
        factor[cells] = 1.0 / worst
        margin = np.r_[self.pts.margin * factor[self.pts.seg], factor[cells]]
        self.set_points(np.r_[self.pts.seg, cells], np.r_[self.pts.tau, tau], margin)

    def rows(self, lin, slack=None) -> Rows:
        """All constraint rows, linearised at ``lin``."""
        return Rows.concat([c.rows(self.pts, lin, slack) for c in self.constraints])

    def lk(self, x):
        return self.pts.L @ x + self.pts.lc, self.pts.K @ x + self.pts.kc

    def ratio_at_points(self, x):
        l, k = self.lk(x)
        sd = np.exp(l)
        sdd = k * sd**2
        return max(c.ratio(self.pts.dq, self.pts.ddq, sd, sdd).max() for c in self.constraints)

    def time(self, x) -> float:
        return float(np.sum(self.wq * np.exp(-(self.Lq @ x + self.lcq))))

    def objective_value(self, x, phase: str) -> float:
        if phase == "time":
            return self.time(x)
        i, ls = self._paper_nodes()
        return float(np.sum((x[i] - ls) ** 2))

    def _paper_nodes(self):
        """Node indices and ``log s(u_i)`` entering eq. (28)."""
        if self._paper is None:
            p = self.param
            nodes = np.unique(p.anchor(np.arange(p.N)))
            ls = velocity_limit_curve(self.path(p.u[nodes], 1), self.limits.velocity)
            self._paper = nodes, np.minimum(ls, self.l_reach)
        return self._paper

    def objective_model(self, x, phase: str):
        """``(P, c)`` of the QP objective ``0.5 x'Px + c'x`` for ``phase`` "paper" or "time"."""
        nx = self.param.nx
        reg = sp.identity(nx, format="csc") * 1e-9
        if phase == "paper":  # eq. (28)
            i, ls = self._paper_nodes()
            w = np.zeros(nx)
            w[i] = 2.0
            c = np.zeros(nx)
            c[i] = -2.0 * ls
            return sp.diags(w) + reg, c
        e = self.wq * np.exp(-(self.Lq @ x + self.lcq))
        T = e.sum()
        H = (self.Lq.T @ sp.diags(e / T) @ self.Lq).tocsc()
        grad = -(self.Lq.T @ e) / T
        return H + reg, grad - H @ x

    def initial_x(self, boundary=None):
        """A first profile: constant path acceleration from/to the boundary speeds, capped by s(u).

        ``udot^2 = udot_end^2 + 2 alpha dist`` near each end, with ``alpha`` the
        path acceleration the joint limits allow at that end, and the velocity
        limit curve elsewhere; ``k`` is its log-derivative.  This is only the
        point the first QP linearises around.
        """
        p = self.param
        u0, uf = self.path.interval
        dq = self.path(p.u, 1)
        l0 = velocity_limit_curve(dq, self.limits.velocity)
        l0 = np.minimum(l0, self.l_reach)
        # ... and by the speed at which the path's curvature alone uses the
        # acceleration limits (k = 0), so the first linearisation is near the mark
        ddq = self.path(p.u, 2)
        with np.errstate(divide="ignore"):
            l_curv = 0.5 * np.log(np.min(self.limits.acceleration / np.abs(ddq), axis=1))
        l0 = np.minimum(l0, l_curv)
        k0 = np.gradient(l0, p.u)
        sd0, _, sdf, _ = self.boundary
        for sd, dist, node, sign in ((sd0, p.u - u0, 0, 1.0), (sdf, uf - p.u, -1, -1.0)):
            with np.errstate(divide="ignore"):
                alpha = np.min(self.limits.acceleration / np.abs(dq[node]))
            if not np.isfinite(alpha):
                continue
            sq = sd**2 + 2.0 * alpha * dist
            with np.errstate(divide="ignore", over="ignore"):
                l_acc = 0.5 * np.log(sq)
                k_acc = sign * alpha / np.maximum(sq, 1e-300)
            use = l_acc < l0
            l0 = np.where(use, l_acc, l0)
            k0 = np.where(use, k_acc, k0)
        l0 = np.where(np.isfinite(l0), l0, 0.0)
        # moving ends: start exactly on the boundary state, so that the rows at
        # the (pinned) boundary nodes are linearised at their true |g|
        sd0, sdd0, sdf, sddf = self.boundary
        if sd0 > 0:
            l0[0], k0[0] = np.log(sd0), sdd0 / sd0**2
        if sdf > 0:
            l0[-1], k0[-1] = np.log(sdf), sddf / sdf**2
        if p.continuous:
            return np.r_[l0, k0]
        if sd0 > 0:  # k of the first cell is (l_1 - l_0) / h_0
            l0[1] = l0[0] + p.h[0] * k0[0]
        if sdf > 0:
            l0[-2] = l0[-1] - p.h[-1] * k0[-1]
        return l0

    def _ratios(self, profile: ExponentialProfile, seg, tau, dq=None, ddq=None):
        """True limit ratios of each constraint at points ``(seg, tau)``, shape (n_c, P)."""
        u = self.param.u[seg] + tau
        sd, sdd, _ = profile.derivatives(u, seg)
        if dq is None:
            dq, ddq = self.path(u, 1), self.path(u, 2)
        return np.array([c.ratio(dq, ddq, sd, sdd) for c in self.constraints])

    def dense_check(self, profile: ExponentialProfile):
        """Worst ratio of each constraint in each cell, and where the overall worst sits.

        Samples ``check_points`` per piece (the cells, split further at the
        path's waypoints, where the path's curvature changes character), then
        zooms in around each piece's worst sample (half as many points, within
        one sample spacing) so that a peak between samples is located to a
        fraction of the spacing.  Returns ``(per_constraint (n_c, N), worst (N,),
        tau_of_worst (N,))``.
        """
        p, m = self.param, self.opts.check_points
        N = p.N
        f = (np.arange(m) + 0.5) / m
        if self._dense is None:  # the first-level samples are fixed: evaluate the path once
            edges = np.unique(np.r_[p.u, self.path.knots[(self.path.knots > 0) & (self.path.knots < 1)]])
            a, w = edges[:-1], np.diff(edges)
            cell = np.clip(np.searchsorted(p.u, a + 0.5 * w, side="right") - 1, 0, N - 1)
            tau = (a - p.u[cell])[:, None] + w[:, None] * f
            cells = np.repeat(cell, m)
            u = p.u[cells] + tau.ravel()
            first = np.r_[0, np.flatnonzero(np.diff(cell)) + 1]  # first piece of each cell
            self._dense = (cell, w, tau, first, self.path(u, 1), self.path(u, 2))
        cell, w, tau, first, dq, ddq = self._dense
        n = len(cell)
        r = self._ratios(profile, np.repeat(cell, m), tau.ravel(), dq, ddq).reshape(-1, n, m)
        j = r.max(axis=0).argmax(axis=1)
        centre = tau[np.arange(n), j]
        mz = max(m // 2, 2)
        zoom = (np.arange(mz) + 0.5) / mz * 2.0 - 1.0  # in (-1, 1) sample spacings
        tau2 = np.clip(centre[:, None] + zoom[None, :] * w[:, None] / m, 0.0, p.h[cell][:, None])
        r2 = self._ratios(profile, np.repeat(cell, mz), tau2.ravel()).reshape(-1, n, mz)
        per_piece = np.maximum(r.max(axis=2), r2.max(axis=2))
        k = r2.max(axis=0).argmax(axis=1)
        best2 = r2.max(axis=0)[np.arange(n), k]
        best1 = r.max(axis=0)[np.arange(n), j]
        where_piece = np.where(best2 >= best1, tau2[np.arange(n), k], centre)
        worst_piece = np.maximum(best1, best2)
        per = np.maximum.reduceat(per_piece, first, axis=1)
        worst = np.maximum.reduceat(worst_piece, first)
        hit = np.flatnonzero(worst_piece >= worst[cell])
        _, pick = np.unique(cell[hit], return_index=True)
        return per, worst, where_piece[hit[pick]]


def _check_boundary(path: JointPath, limits: Limits, boundary):
    sd0, sdd0, sdf, sddf = boundary
    u0, uf = path.interval
    for where, u, sd, sdd in (("start", u0, sd0, sdd0), ("end", uf, sdf, sddf)):
        dq, ddq = path(u, 1)[0], path(u, 2)[0]
        vel = np.abs(dq * sd)
        acc = np.abs(dq * sdd + ddq * sd**2)
        for name, val, bound in (("velocity", vel, limits.velocity), ("acceleration", acc, limits.acceleration)):
            j = int(np.argmax(val / bound))
            if val[j] > bound[j] * (1 + 1e-9):
                raise InfeasibleError(
                    f"{where} state: joint {j} {name} {val[j]:.6g} exceeds its limit {bound[j]:.6g}"
                )


def _no_motion(path: JointPath, limits: Limits, boundary, what: str):
    """Raise the right error when the SCP finds no feasible profile.

    The SCP's failure alone proves nothing (its rows are inner approximations
    on a finite grid), so TOPP-RA's reachability analysis decides: if it finds
    no motion either the problem is infeasible; if it does, our grid was too
    coarse for it (TOPP-RA cannot impose boundary accelerations, so those are
    left out of its check).
    """
    from .baselines import toppra_profile

    try:
        toppra_profile(path, limits, 1000, boundary[0], boundary[2])
    except InfeasibleError as e:
        raise InfeasibleError(
            "no velocity profile meets the limits and the boundary states (confirmed by "
            f"TOPP-RA's reachability analysis: {e}); {what}"
        ) from None
    raise SolverError(
        f"no feasible profile found although TOPP-RA finds a motion for the boundary speeds: {what}; "
        "a finer grid (option segments) or a smaller boundary acceleration may help"
    )


#: Price of breaking the linearised rows by one (log) unit in elastic mode.
ELASTIC_WEIGHT = 1e3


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


@dataclass
class _QPState:
    """The QP side of the SCP: the solver, whether it is in elastic mode, counters."""

    qp: QPSolver
    elastic: bool = False
    elastic_iterations: int = 0
    qp_solves: int = 0
    qp_time: float = 0.0


def _solve_linearised(st: _QPState, prob: "_Problem", rows: Rows, active, P, c, x_feasible, no_motion):
    """One SCP iteration's QP, with the working set and the fall-backs.

    Solves with the ``active`` rows, adding rows the solution breaks (and those
    within 5 % of their bound) until none is broken.  When PIQP does not
    solve: all rows; elastic mode if the iterate is infeasible (the
    linearisation around it, an inner approximation, can be empty although
    motions exist); a fresh solver with more iterations.  Returns ``(result,
    statuses tried)``; in elastic mode ``result.x`` is the ``x`` part.
    """
    tried = []
    for _ in range(12):
        if st.elastic:  # all rows: the slack must see every broken one
            active[:] = True
        G = rows.matrix(prob.pts, active, prob.param.nx)
        if st.elastic:
            res, x_el, sigma = _solve_elastic(st.qp, P, c, prob.A, prob.b, G, rows.h[active])
        else:
            res = st.qp.solve(P, c, prob.A, prob.b, G, rows.h[active])
        st.qp_time += res.setup_time + res.solve_time
        st.qp_solves += 1
        if res.status != SOLVED:
            tried.append(f"{res.status} ({st.qp.size})")
            if not active.all():  # a left-out row may be what bounds the QP
                active[:] = True
            elif res.status == "PIQP_PRIMAL_INFEASIBLE" and not x_feasible and not st.elastic:
                st.elastic = True
            elif len(tried) < 4:  # once more from a fresh factorisation, more iterations
                st.qp = QPSolver(max_iter=2000)
            else:
                return res, tried
            continue
        if st.elastic:
            st.elastic_iterations += 1
            st.elastic = sigma > 1e-7  # leave elastic mode once no row needs the slack
            if st.elastic and st.elastic_iterations >= 12:
                no_motion(f"{st.elastic_iterations} elastic SCP iterations still break a "
                          f"linearised limit by {sigma:.3g} (log units)")
            return dataclasses.replace(res, x=x_el), tried
        value = rows.values(prob.pts, res.x)
        if not (~active & (value > rows.h + 1e-9)).any():
            return res, tried
        # rows are in log form (value - h ~ log of the limit ratio near the
        # tangent): with the broken ones also take those within 5 % of their
        # bound, which would likely break at the next solve
        active |= value > rows.h - 0.05
    return res, tried


def solve(path: JointPath, limits: Limits, method: str, opts: Options, boundary) -> tuple:
    """Run the SCP; returns ``(profile, ScpInfo)``.

    ``boundary = (udot_0, uddot_0, udot_f, uddot_f)`` in the path's parameter.
    """
    t_start = time.perf_counter()
    _check_boundary(path, limits, boundary)
    unit = _UnitPath(path)
    boundary_in = boundary
    boundary = tuple(b / unit.L for b in boundary)  # udot and uddot both scale by 1 / L
    prob = _Problem(unit, limits, method, opts, boundary)
    x = prob.initial_x(boundary)
    x_feasible = False
    lin = prob.lk(x)
    slack = opts.initial_slack  # used by the first iteration only (eq. 29 at k = 0)
    # The time objective's quadratic model only trusts steps of about one
    # e-fold in udot, so from a poor start it would crawl; eq. (28) has no such
    # limit.  "time" therefore runs (28) to convergence first, then polishes.
    phase = "paper"
    # a uniform slow-down would break moving boundary states, so refine fully there
    can_scale = boundary[0] == 0 and boundary[2] == 0
    refine_above = opts.refine_above if can_scale else 1e-7
    history, durations, phases = [], [], []
    t_rows = t_model = 0.0
    st = _QPState(QPSolver())

    def no_motion(what: str):
        _no_motion(path, limits, boundary_in, f"{what} on a grid of {prob.param.N} cells")

    refinements = 0
    status = "max_iterations"
    prev = None
    for it in range(opts.max_iterations):
        t0 = time.perf_counter()
        rows = prob.rows(lin, slack)
        # Working set: rows whose limit the iterate is far from stay out of the
        # QP; if the solution breaks one of them it joins and the QP is solved
        # again, so the result is the optimum of the full QP.
        active = rows.score >= opts.active_threshold if slack is None else np.ones(len(rows), bool)
        slack = None
        t1 = time.perf_counter()
        P, c = prob.objective_model(x, phase)
        t_rows += t1 - t0
        t_model += time.perf_counter() - t1
        res, tried = _solve_linearised(st, prob, rows, active, P, c, x_feasible, no_motion)
        if res.status != SOLVED:
            what = "PIQP returned " + ", then ".join(tried) + " (all rows, elastic, fresh solver)"
            if st.elastic and res.status != "PIQP_PRIMAL_INFEASIBLE":  # (the phase-1 QP is always feasible)
                no_motion(f"the elastic (phase-1) QP failed after {st.elastic_iterations} iterations: {what}")
            if not x_feasible:
                raise SolverError(f"SCP iteration {it + 1}: {what}")
            status = f"stopped early: {what}"  # keep the last feasible iterate
            break
        x_new = res.x
        if x_feasible and phase == "time":
            # line search on the true traversal time; convex combinations of
            # feasible points of the linearised problem stay feasible (inner approx.)
            T_old = prob.time(x)
            for alpha in (1.0, 0.5, 0.25, 0.125, 0.0):
                x_new = x + alpha * (res.x - x)
                if prob.time(x_new) <= T_old:
                    break
        x = x_new
        lin = prob.lk(x)
        obj = prob.objective_value(x, phase)
        history.append(obj)
        durations.append(prob.time(x))
        phases.append(phase)
        x_feasible = prob.ratio_at_points(x) <= 1 + 1e-6
        tol = opts.tol if phase == opts.objective else 10 * opts.tol  # (28) only warms up "time"
        converged = x_feasible and prev is not None and abs(obj - prev) <= tol * max(abs(obj), 1e-12)
        prev = obj
        if x_feasible and refinements < opts.max_refinements:
            # check between the sample points as soon as the iterate is feasible,
            # so that refinement and convergence proceed together
            _, worst, where = prob.dense_check(prob.param.profile(x))
            bad = np.flatnonzero(worst > 1 + refine_above)
            if bad.size:
                refinements += 1
                prob.refine(bad, where[bad], worst[bad])
                lin = prob.lk(x)
                x_feasible = False
                continue
        if not converged:
            continue
        if phase != opts.objective:  # (28) converged: polish the traversal time
            phase, prev = opts.objective, None
            continue
        status = "converged"
        break
    else:
        if not x_feasible:
            raise SolverError(f"SCP found no feasible iterate in {opts.max_iterations} iterations")
    profile = prob.param.profile(x)
    per_kind, worst, _ = prob.dense_check(profile)
    worst_ratio = float(worst.max())
    shift = 0.0
    if worst_ratio > 1.0:
        if not can_scale:
            if worst_ratio > 1 + 1e-6:
                raise SolverError(
                    f"limits exceeded by {worst_ratio - 1:.2e} (relative) after {refinements} "
                    "refinements, and a uniform slow-down would change the moving boundary states"
                )
        else:
            # udot -> c udot scales a limit of order m (velocity 1, acceleration 2) by c^m
            # and keeps k: a provable fix that leaves rest-to-rest boundaries intact
            scale = min(float(r.max()) ** (-1.0 / c.order)
                        for c, r in zip(prob.constraints, per_kind) if r.max() > 1.0)
            shift = float(np.log(scale * (1 - 1e-12)))
    profile = _to_path_units(profile, unit, shift)
    info = ScpInfo(
        status=status,
        iterations=len(history),
        history=tuple(history),
        durations=tuple(durations),
        refinements=refinements,
        sample_points=len(prob.pts),
        grid_points=prob.param.N + 1,
        solve_time=time.perf_counter() - t_start,
        qp_time=st.qp_time,
        worst_ratio_before_scaling=worst_ratio,
        scaled_by=float(np.exp(shift)),
        timings={"rows": t_rows, "objective": t_model, "qp": st.qp_time, "qp_solves": st.qp_solves,
                 "elastic_iterations": st.elastic_iterations},
        phases=tuple(phases),
    )
    return profile, info
