"""Cost model of one ``jointtime.retime`` call on the benchmark's Panda paths.

Splits the CPU time of ``retime(path, limits)`` (every default) into its parts,
each counted exclusively (a part's time excludes the parts it calls):

- PIQP's own set-up and solve (``QPResult.setup_time + solve_time``) and the
  QP's preparation in Python (row scaling, format conversion, pattern check);
- the rows (linearisation of every limit at the sample points, eqs. 29-30), and
  the working set's passes over them (values, redundant rows, the sparse matrix);
- the objective's Newton model; the dense limit checks (SCP and retime's gate);
- the first guess; the problem's set-up (end cells, grid data, first samples);
- the refinement's new sample points; the line search and feasibility test;
- the path's evaluation (``JointPath.__call__``) and the limits' coefficients,
  wherever they are called from;
- retime's input checks and final gate, and the rest (the loop's own code,
  ``retime``'s own code).

Times are CPU times of the calling thread (``time.thread_time``): the machine may
be shared, and wall time then counts the waits for a core.  TOPP-RA with its
defaults (as ``benchmark.py`` calls it: ``SplineInterpolator`` on the chord length,
velocity and acceleration constraints, default grid, ``compute_trajectory``) runs
alternating with ours on each path, timed the same way, for the ratio.  The
wrappers themselves cost two clock reads per wrapped call (~80 wrapped calls per
retime, 2 us each here: about 1 % of a call).

``--why`` (two-waypoint lines by default) says why each call solves the QPs it does: per
call the QP count, every SCP iterate's step from the last (largest change of ``l = log udot``
at the sample points), its objective change, whether it converged, and every refinement
round's cells above ``refine_above`` (excess, where in the cell).  Then the same call with
its first round placed before the first QP (the round's cells, sample points and
tightenings, known from the default call: an oracle no call has) and one SCP iteration
(``max_iterations=1``), alternating with the default (CPU time): what a call that knew its
round in advance would cost, its duration against the default's, the first iterate's
excess over the limits between the sample points (the gate's zoomed check), its step
from the first guess, and how much the next QP would still change the objective.
``--why-part`` places only part of the round: ``ramps`` (the first exponential cell at each
rest ramp), ``no-cap`` (all but the speed cap's transition), ``points`` (no tightening); or
a round no oracle gives: ``guess`` (from a dense check of the first guess), ``projected``
(of the first guess moved onto the equalities, which the first QP then starts from).

Last, ``import jointtime`` plus the first ``retime`` of a fresh process (wall and CPU).

``--baseline DIR`` compares this jointtime with the one in ``DIR`` (a checkout of another
commit, e.g. ``git archive COMMIT | tar -x -C DIR``), imported in the same process under the
name ``jointtime_baseline``: on each path the two alternate ``--repeat`` times (CPU time, the
median per side), and it prints the median time ratio this / baseline and the durations'
relative change, overall and per waypoint count, as ``--ab`` does; ``--kind jerk`` or
``--kind torque`` adds jerk limits (a tenth of libfranka's, as ``jerk.py``) or torque limits
(``torque.py``'s) to the Panda's.

``--ab VARIANT`` instead compares ``retime`` with a variant, the two alternating on
each path (CPU time): ``VARIANT`` is JSON, with retime options (``{"segments": 40}``),
PIQP settings under the key ``"piqp"`` (``{"piqp": {"eps_abs": 1e-7}}``,
``{"piqp": {"kkt_solver": "sparse_ldlt"}}``), or refinement variants under the key
``"refine"``: ``{"refine": {"near": 1e-2}}`` (a round also samples the cells within
that of a limit at their worst instant), ``{"refine": {"tighten": 1e-3}}`` (a round
tightens its cells' bounds by that much more), ``{"refine": {"zoom": true}}`` (every
round's check zoomed), ``{"refine": {"neighbours": 2, "hot": 1e-3, "share": 0.3}}`` (a round
also samples the two cells on either side of each cell above 1e-3 and tightens them by 0.3 of
its excess), or the windowed QP after a local refinement under the key ``"window"``:
``{"window": {"min_cells": 0, "fraction": 1.0}}`` (on every grid, whatever the window's size).
It prints the median time ratio variant / default and the
durations' relative change, overall and per waypoint count (``--per-path``: per path,
with ``L a / v^2`` for straight lines).

    python comparisons/cost_model.py [--paths 60] [--seed 7] [--waypoints 2,3] [--no-import]
    python comparisons/cost_model.py --ab '{"segments": 40}' [--waypoints 2] [--paths 120] [--robots panda,ur5]
        [--per-path]
    python comparisons/cost_model.py --why [--waypoints 2] [--paths 240] [--repeat 3]
    python comparisons/cost_model.py --baseline DIR [--repeat 3] [--kind joint|jerk|torque] [--waypoints 2]
        [--paths 60] [--per-path]
"""

from __future__ import annotations

import argparse
import collections
import functools
import importlib
import logging
import subprocess
import sys
import textwrap
import time
import types

import numpy as np

import jointtime

CLOCK = time.thread_time

#: (part, functions "module:qualname"); a function missing in this version is skipped (and named)
PARTS = [
    ("QP: preparation in Python", ["jointtime.qp:QPSolver.solve"]),
    ("rows: linearisation", ["jointtime.scp.problem:Problem.rows"]),
    ("rows: working set (values, redundant, matrix)",
     ["jointtime.rows:Rows.matrix", "jointtime.rows:Rows.values", "jointtime.rows:Rows.redundant"]),
    ("objective model", ["jointtime.scp.problem:Problem.objective_model"]),
    ("dense checks (SCP and final gate)", ["jointtime.dense:dense_check"]),
    ("first guess", ["jointtime.scp.problem:Problem.initial_x"]),
    ("problem set-up (end cells, grid, first samples)", ["jointtime.scp.problem:Problem.__init__"]),
    ("refinement: new sample points", ["jointtime.scp.problem:Problem.refine"]),
    ("line search and feasibility", ["jointtime.scp.loop:accept"]),
    ("limit coefficients", ["jointtime.constraints:JointVelocity.coefficients",
                            "jointtime.constraints:JointAcceleration.coefficients"]),
    ("path evaluation", ["jointtime.path:JointPath.__call__"]),
    ("retime: final gate (rest of _verify)", ["jointtime.retime:_verify"]),
    ("retime: input checks", ["jointtime.retime:_check_constraints", "jointtime.retime:_check_options",
                              "jointtime.retime:_check_moving_joints", "jointtime.scp.failure:check_boundary",
                              "jointtime.limits:Limits.check_positions"]),
    ("SCP loop's own code (working-set loop, decisions)", ["jointtime.scp.loop:solve_qp", "jointtime.scp.loop:solve"]),
    ("retime's own code", ["jointtime.retime:retime"]),
]
PIQP = "QP: PIQP set-up + solve (C++)"


class Accounts:
    """Exclusive CPU time and call counts per part, through wrappers installed in place."""

    def __init__(self):
        self.time = collections.defaultdict(float)
        self.calls = collections.Counter()
        self._child = [0.0]
        self.enabled = False

    def wrap(self, part, f):
        @functools.wraps(f)
        def timed(*a, **k):
            if not self.enabled:
                return f(*a, **k)
            t0 = CLOCK()
            self._child.append(0.0)
            try:
                return f(*a, **k)
            finally:
                dt = CLOCK() - t0
                self.time[part] += dt - self._child.pop()
                self.calls[part] += 1
                self._child[-1] += dt
        return timed

    def install(self):
        for part, names in PARTS:
            for name in names:
                mod, qual = name.split(":")
                try:
                    owner = importlib.import_module(mod)
                    *outer, attr = qual.split(".")
                    for o in outer:
                        owner = getattr(owner, o)
                    f = getattr(owner, attr)
                except (ImportError, AttributeError):
                    print(f"(not found in this version, not timed apart: {name})")
                    continue
                g = self.wrap(part, f)
                setattr(owner, attr, g)
                if not outer:  # a function imported by name into other modules
                    for m in list(sys.modules.values()):
                        if getattr(m, "__name__", "").startswith("jointtime") and getattr(m, attr, None) is f:
                            setattr(m, attr, g)
        # PIQP's own times in QPResult, on the same clock
        from jointtime import qp
        qp.time = types.SimpleNamespace(perf_counter=CLOCK)


def benchmark_paths(n: int, seed: int, robots=("panda",)):
    """The paths of ``benchmark.py`` (``np.random.default_rng([seed, i])``, 2..8 waypoints,
    ``robots`` in turn); ``(robot, waypoints, path)`` each."""
    loaded = [jointtime.load_robot(r) for r in robots]
    out = []
    for i in range(n):
        rb = loaded[i % len(loaded)]
        rng = np.random.default_rng([seed, i])
        W = rb.random_waypoints(int(rng.integers(2, 9)), rng)
        out.append((rb, W, jointtime.JointPath.from_waypoints(W)))
    return out


def toppra_defaults(W, limits, ss) -> float:
    """CPU seconds of TOPP-RA used with its defaults (construction and ``compute_trajectory``)."""
    import toppra
    import toppra.algorithm as algo
    from toppra import constraint

    path = toppra.SplineInterpolator(ss, W)
    t0 = CLOCK()
    inst = algo.TOPPRA([constraint.JointVelocityConstraint(np.c_[-limits.velocity, limits.velocity]),
                        constraint.JointAccelerationConstraint(np.c_[-limits.acceleration, limits.acceleration])],
                       path)
    inst.compute_trajectory()
    return CLOCK() - t0


def import_and_first_retime() -> dict:
    """``import jointtime``, then the first ``retime`` (a 3-waypoint path, the Panda's URDF
    velocity and acceleration limits given as arrays) in a fresh process; ``load_robot``
    (Pinocchio and the URDF) is timed apart, between the two."""
    code = textwrap.dedent("""
        import time
        w0, c0 = time.perf_counter(), time.process_time()
        import jointtime
        import numpy as np
        w1, c1 = time.perf_counter(), time.process_time()
        rb = jointtime.load_robot("panda")
        limits = jointtime.Limits(np.array(rb.limits.velocity), np.array(rb.limits.acceleration))
        w2, c2 = time.perf_counter(), time.process_time()
        W = np.array([[0, 0, 0, -1.5, 0, 1.5, 0], [0.5, -0.3, 0.2, -2.0, 0.1, 1.9, 0.2],
                      [0.9, 0.2, -0.3, -1.2, 0.4, 1.2, -0.5]])
        jointtime.retime(jointtime.JointPath.from_waypoints(W), limits)
        w3, c3 = time.perf_counter(), time.process_time()
        print(w1 - w0, c1 - c0, w2 - w1, c2 - c1, w3 - w2, c3 - c2)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    wi, ci, wl, cl, wr, cr = map(float, out)
    return {"import_wall": wi, "import_cpu": ci, "robot_wall": wl, "robot_cpu": cl, "retime_wall": wr,
            "retime_cpu": cr}


def run(n: int, seed: int, waypoints=None):
    logging.getLogger("toppra").setLevel(logging.ERROR)
    paths = benchmark_paths(n, seed)
    rb = paths[0][0]
    acc = Accounts()
    acc.install()
    jointtime.retime(paths[0][2], rb.limits.without_jerk())  # warm-up: imports, first PIQP set-up
    toppra_defaults(paths[0][1], rb.limits.without_jerk(), paths[0][2].knots_u)
    rows = []
    for i, (rb, W, path) in enumerate(paths):
        if waypoints and len(W) not in waypoints:
            continue
        ours = theirs = None
        for c in (("ours", "toppra") if i % 2 == 0 else ("toppra", "ours")):
            if c == "ours":
                acc.enabled = True
                t0 = CLOCK()
                tr = jointtime.retime(path, rb.limits.without_jerk())
                ours = CLOCK() - t0
                acc.enabled = False
            else:
                theirs = toppra_defaults(W, rb.limits.without_jerk(), path.knots_u)
        t = tr.info.details["timings"]
        acc.time[PIQP] += t["qp"]
        acc.calls[PIQP] += t["qp_solves"]
        rows.append((len(W), ours, theirs, t["qp_solves"], tr.info.iterations))
    acc.time["QP: preparation in Python"] -= acc.time[PIQP]
    return rows, acc


def _piqp_variant(settings: dict):
    """``(on, off)`` switching :class:`jointtime.qp.QPSolver` to PIQP ``settings`` and back."""
    import piqp

    from jointtime import qp

    plain = qp.QPSolver._new_solver

    def new_solver(self):
        s = plain(self)
        for k, v in settings.items():
            setattr(s.settings, k, getattr(piqp.KKTSolver, v) if k == "kkt_solver" else v)
        return s

    def on():
        qp.QPSolver._new_solver = new_solver

    def off():
        qp.QPSolver._new_solver = plain

    return on, off


def _refine_variant(near: float = 0.0, tighten: float = 0.0, zoom: bool = False, neighbours: int = 0,
                    hot: float = 1e-3, share: float = 0.0):
    """``(on, off)`` switching the SCP's refinement step (:func:`jointtime.scp.loop.refine`) to a variant.

    ``neighbours``: a round also samples the ``neighbours`` exponential cells on either side of
    each cell above ``1 + hot`` at their worst instant, and tightens them by ``share`` times that
    cell's excess (the speed cap's transition, which the round's tightening moves into them)."""
    from jointtime.scaling import EXP
    from jointtime.scp import loop

    plain = loop.refine

    def refine(st, prob, refine_above, points, zoomed):
        chk = loop.checked(st, prob, points, zoomed or zoom)
        if not (chk.worst > 1 + refine_above).any():
            return False
        worst = np.maximum(chk.worst, 1.0) * (1.0 + tighten)
        take = chk.worst > 1 - near
        for c in np.flatnonzero(chk.worst > 1 + hot) if neighbours else ():
            side = np.r_[c - neighbours:c, c + 1:c + neighbours + 1]
            side = side[(side >= 0) & (side < len(worst))]
            side = side[(prob.param.kind[side] == EXP) & ~(chk.worst[side] > 1)]
            take[side] = True
            worst[side] = np.maximum(worst[side], 1.0 + share * (chk.worst[c] - 1.0))
        bad = np.flatnonzero(take)
        st.refinements += 1
        prob.refine(bad, chk.tau[bad], worst[bad])
        st.feasible, st.refined = False, True
        st.window = prob.window(bad)
        return True

    def on():
        loop.refine = refine

    def off():
        loop.refine = plain

    return on, off


def _window_variant(min_cells: int = 1000, fraction: float = 0.1):
    """``(on, off)`` switching the windowed QP after a local refinement
    (:meth:`jointtime.scp.problem.Problem.window`) to other bounds."""
    from jointtime.scp import problem

    plain = problem.WINDOW_MIN_CELLS, problem.WINDOW_FRACTION

    def on():
        problem.WINDOW_MIN_CELLS, problem.WINDOW_FRACTION = min_cells, fraction

    def off():
        problem.WINDOW_MIN_CELLS, problem.WINDOW_FRACTION = plain

    return on, off


def _variant(variant: dict):
    """``(retime options, on, off)`` of an ``--ab`` variant."""
    options = {k: v for k, v in variant.items() if k not in ("piqp", "refine", "window")}
    switches = [_piqp_variant(variant.get("piqp", {}))]
    if "refine" in variant:
        switches.append(_refine_variant(**variant["refine"]))
    if "window" in variant:
        switches.append(_window_variant(**variant["window"]))

    def on():
        for s, _ in switches:
            s()

    def off():
        for _, s in switches:
            s()

    return options, on, off


def ab(variant: dict, n: int, seed: int, waypoints=None, robots=("panda",)) -> np.ndarray:
    """``retime`` with every default against ``variant``, alternating per path; rows of
    ``(waypoints, time ratio variant / default, relative duration change, QP solves default, variant)``."""
    paths = benchmark_paths(n, seed, robots)
    options, on, off = _variant(variant)
    jointtime.retime(paths[0][2], paths[0][0].limits)
    on()
    jointtime.retime(paths[0][2], paths[0][0].limits, **options)
    off()
    out = []
    for i, (rb, W, path) in enumerate(paths):
        if waypoints and len(W) not in waypoints:
            continue
        res = {}
        for which in ((0, 1) if i % 2 == 0 else (1, 0)):
            if which:
                on()
            t0 = CLOCK()
            tr = jointtime.retime(path, rb.limits.without_jerk(), **(options if which else {}))
            res[which] = (CLOCK() - t0, tr.duration, tr.info.details["timings"]["qp_solves"])
            off()
        out.append((len(W), res[1][0] / res[0][0], res[1][1] / res[0][1] - 1, res[0][2], res[1][2],
                    _cruise(path, rb.limits.without_jerk()), i))
    return np.array(out, dtype=float)


def load_baseline(directory: str):
    """The ``jointtime`` package of the checkout ``directory``, imported as ``jointtime_baseline``."""
    import importlib.util
    from pathlib import Path

    root = Path(directory).resolve() / "jointtime"
    spec = importlib.util.spec_from_file_location("jointtime_baseline", root / "__init__.py",
                                                  submodule_search_locations=[str(root)])
    mod = importlib.util.module_from_spec(spec)
    sys.modules["jointtime_baseline"] = mod
    spec.loader.exec_module(mod)
    return mod


def _limits_of(jt, rb, path, kind: str, jerk_level: float = 0.1):
    """``jt.Limits`` of the robot ``rb`` for ``--kind``: ``"joint"`` (velocity, acceleration),
    ``"jerk"`` (and ``jerk_level`` times libfranka's jerk, as ``jerk.py``), ``"torque"`` (and
    ``torque.py``'s torque limits, Pinocchio's model)."""
    lim = rb.limits
    extra = {}
    if kind == "jerk":
        import jerk

        extra = dict(jerk=jerk_level * jerk.panda_jerk(rb))
    elif kind == "torque":
        import torque

        extra = dict(torque=torque.torque_limits(rb, path), model=rb.model)
    return jt.Limits(lim.velocity, lim.acceleration, position=lim.position, **extra)


def ab_baseline(directory: str, n: int, seed: int, waypoints=None, robots=("panda",), repeat: int = 3,
                kind: str = "joint"):
    """This ``retime`` against the baseline's (:func:`load_baseline`), alternating per path;
    rows as :func:`ab`'s (the variant is this jointtime).  ``kind``: the limits (:func:`_limits_of`)."""
    base = load_baseline(directory)
    paths = benchmark_paths(n, seed, robots)
    lim0 = paths[0][0].limits.without_jerk()
    for jt in (base, jointtime):
        jt.retime(jt.JointPath.from_waypoints(paths[0][1]), jt.Limits(lim0.velocity, lim0.acceleration))
    out = []
    for i, (rb, W, path) in enumerate(paths):
        if waypoints and len(W) not in waypoints:
            continue
        limits = _limits_of(jointtime, rb, path, kind)
        sides = {0: (base, base.JointPath.from_waypoints(W), _limits_of(base, rb, path, kind)),
                 1: (jointtime, path, limits)}
        times = {0: [], 1: []}
        res = {}
        for r in range(repeat):
            for which in ((0, 1) if (i + r) % 2 == 0 else (1, 0)):
                jt, p, lim = sides[which]
                t0 = CLOCK()
                tr = jt.retime(p, lim)
                times[which].append(CLOCK() - t0)
                res[which] = (tr.duration, tr.info.details["timings"]["qp_solves"])
        out.append((len(W), np.median(times[1]) / np.median(times[0]), res[1][0] / res[0][0] - 1, res[0][1],
                    res[1][1], _cruise(path, limits.without_jerk()), i))
    return np.array(out, dtype=float)


#: ``--why-part``: which part of the default call's first round the oracle places before the first QP,
#: or (``guess``, ``projected``) a round taken from the first guess's own dense check instead
WHY_PARTS = ("all", "ramps", "no-cap", "points", "guess", "projected")


def _guess_round(prob, x0: np.ndarray, project: bool):
    """``(x0, round)``: the round a dense check of the first guess ``x0`` places (every cell above
    the limits), with ``project`` of ``x0`` moved first to the nearest point (least norm) that meets
    the equalities ``A x = b`` (the guess's ``k`` is the derivative of its ``l`` by differences, not
    the trapezoid rule's)."""
    import scipy.sparse.linalg as spl

    from jointtime.dense import DENSE_POINTS

    if project:
        A = prob.A.tocsr()
        x0 = x0 - A.T @ spl.spsolve((A @ A.T).tocsc(), A @ x0 - prob.b)
    chk = prob.dense_check(prob.param.profile(x0), DENSE_POINTS, False)
    bad = np.flatnonzero(chk.worst > 1)
    return x0, (bad, chk.tau[bad], chk.worst[bad])


def _round_part(part: str, cells, tau, worst, kind):
    """The part ``part`` (:data:`WHY_PARTS`) of a round ``(cells, tau, worst)`` (``kind``: the grid's cell kinds):
    all of it; the first exponential cell next to each rest ramp only (its excess is the same on every
    path); all but the cells above 2e-3 that are not next to a ramp (the speed cap's transition); or its
    sample points without the tightening."""
    from jointtime.scaling import EXP

    if part == "all":
        return cells, tau, worst
    if part == "points":
        return cells, tau, np.ones_like(worst)
    ramp = np.flatnonzero(kind != EXP)
    near = np.isin(cells, np.r_[ramp - 1, ramp + 1]) & (kind[cells] == EXP)
    keep = near if part == "ramps" else near | (worst <= 1 + 2e-3)
    return cells[keep], tau[keep], worst[keep]


def why(n: int, seed: int, waypoints=(2,), repeat: int = 3, part: str = "all"):
    """``--why`` (see the module): per path the default call's QPs and rounds, then the call
    with its first round placed before the first QP and one SCP iteration; prints a line per
    path and returns rows of ``(QP solves, time ratio oracle / default, duration change,
    first iterate's excess, its step from the guess, the relative change of the objective at the next
    QP of the same call run on, that change over the step squared)``."""
    from jointtime.dense import DENSE_POINTS
    from jointtime.rows import matvec
    from jointtime.scp import loop, problem

    plain = {name: getattr(loop, name) for name in ("accept", "decide", "refine")}
    plain_init = problem.Problem.initial_x
    log, first, mode = [], {}, {"oracle": False}

    def accept(st, prob, x_qp):
        x_lin = st.x
        plain["accept"](st, prob, x_qp)
        log.append(("step", float(np.abs(matvec(prob.pts.L, st.x - x_lin)).max(initial=0.0))))
        if mode["oracle"] and len(st.durations) == 1:
            chk = prob.dense_check(prob.param.profile(st.x), DENSE_POINTS, True)
            first["excess"] = float(chk.worst.max()) - 1.0

    def decide(st, opts, gate_points, step=np.inf, after_round_step=1.0):
        prev = st.prev
        d = plain["decide"](st, opts, gate_points, step, after_round_step)
        change = np.nan if prev is None else abs(st.history[-1] - prev) / abs(st.history[-1])
        log.append(("change", change, d.converged))
        return d

    def refine(st, prob, refine_above, points, zoom):
        chk = loop.checked(st, prob, points, zoom)
        done = plain["refine"](st, prob, refine_above, points, zoom)
        if done:
            if "round" not in first:  # the cells and tightenings the round took
                bad, by = prob.round_cells(chk.worst) if hasattr(prob, "round_cells") else \
                    (np.flatnonzero(chk.worst > 1), None)
                first["round"] = (bad, chk.tau[bad], chk.worst[bad] if by is None else by)
            big = np.flatnonzero(chk.worst > 1 + refine_above)
            log.append(("round", [(int(c), float(chk.worst[c] - 1), float(chk.tau[c] / prob.param.h[c]))
                                  for c in big]))
        return done

    def initial_x(prob):
        x0 = plain_init(prob)
        if mode["oracle"] and part in ("guess", "projected"):
            x0, placed = _guess_round(prob, x0, part == "projected")
            prob.refine(*placed)
        elif mode["oracle"]:
            prob.refine(*_round_part(part, *first["round"], prob.param.kind))
        return x0

    def on():
        loop.accept, loop.decide, loop.refine = accept, decide, refine
        problem.Problem.initial_x = initial_x

    def off():
        for name, f in plain.items():
            setattr(loop, name, f)
        problem.Problem.initial_x = plain_init

    paths = benchmark_paths(n, seed)
    jointtime.retime(paths[0][2], paths[0][0].limits.without_jerk())
    out = []
    on()
    try:
        for i, (rb, W, path) in enumerate(paths):
            if waypoints and len(W) not in waypoints:
                continue
            limits = rb.limits.without_jerk()
            log.clear()
            first.clear()
            mode["oracle"] = False
            tr = jointtime.retime(path, limits)
            events = list(log)
            if "round" not in first:
                continue
            times = {0: [], 1: []}
            for r in range(repeat):
                for which in ((0, 1) if (i + r) % 2 == 0 else (1, 0)):
                    mode["oracle"] = bool(which)
                    log.clear()
                    t0 = CLOCK()
                    res = jointtime.retime(path, limits, **({"max_iterations": 1} if which else {}))
                    times[which].append(CLOCK() - t0)
                    if which:
                        one, step1 = res, log[0][1]
            mode["oracle"] = True  # and on: how much the next QP still changes
            log.clear()
            jointtime.retime(path, limits)
            changes = [e[1] for e in log if e[0] == "change"]
            after = changes[1] if len(changes) > 1 else np.nan
            mode["oracle"] = False
            qps = tr.info.details["timings"]["qp_solves"]
            row = (qps, np.median(times[1]) / np.median(times[0]), one.duration / tr.duration - 1,
                   first["excess"], step1, after, after / step1**2)
            out.append(row)
            print(f"path {i:3d}: {qps} QPs, L a / v^2 {_cruise(path, limits):.2f}; oracle round, one QP: "
                  f"time {row[1]:.2f}, duration {row[2]:+.1e}, excess {row[3]:+.1e}, step from guess {row[4]:.3f}, "
                  f"next QP's change {row[5]:.1e} ({row[6]:.1e} step^2)")
            for e in events:
                if e[0] == "step":
                    print(f"    QP: step {e[1]:.2e}", end="")
                elif e[0] == "change":
                    print(f", change {e[1]:.1e}{', converged' if e[2] else ''}")
                else:
                    print("    round: " + ", ".join(f"cell {c} {w:.1e} at {t:.2f}" for c, w, t in e[1]))
    finally:
        off()
    return np.array(out, dtype=float)


def _cruise(path, limits) -> float:
    """``L a / v^2`` of a straight line (NaN otherwise): ``v`` and ``a`` the path speed and
    acceleration its binding joints allow; above 1 the bang-bang motion reaches ``v``."""
    if len(path.knots_u) != 2:
        return np.nan
    d = np.abs(path(np.array([path.interval[0]]), 1)[0])
    with np.errstate(divide="ignore"):
        v, a = np.min(limits.velocity / d), np.min(limits.acceleration / d)
    return path.length * a / v**2


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paths", type=int, default=60)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--waypoints", default="", help="comma-separated waypoint counts to keep (default all)")
    ap.add_argument("--no-import", action="store_true", help="skip the fresh-process import measurement")
    ap.add_argument("--ab", default=None, help="JSON variant to compare with the defaults (see above)")
    ap.add_argument("--robots", default="panda", help="--ab only: comma-separated robots, in turn (default panda)")
    ap.add_argument("--per-path", action="store_true", help="--ab only: one line per path")
    ap.add_argument("--baseline", default=None, help="a checkout of another commit to compare with (see above)")
    ap.add_argument("--repeat", type=int, default=3, help="--baseline only: alternating runs per path and side")
    ap.add_argument("--kind", default="joint", choices=("joint", "jerk", "torque"),
                    help="--baseline only: velocity and acceleration limits, and jerk (0.1x libfranka's) "
                         "or torque limits")
    ap.add_argument("--why", action="store_true", help="why each call solves its QPs (see above)")
    ap.add_argument("--why-part", default="all", choices=WHY_PARTS,
                    help="--why only: the part of the first round placed before the first QP")
    args = ap.parse_args(argv)
    keep = [int(w) for w in args.waypoints.split(",") if w]
    if args.why:
        a = why(args.paths, args.seed, keep or [2], args.repeat, args.why_part)
        counts = collections.Counter(a[:, 0].astype(int).tolist())
        print(f"{len(a)} paths: QP solves per call {a[:, 0].mean():.2f} ({dict(sorted(counts.items()))}); first round "
              f"placed before the first QP, one QP: time median {np.median(a[:, 1]):.3f}, duration change median "
              f"{np.median(a[:, 2]):+.1e} (range {a[:, 2].min():+.1e}..{a[:, 2].max():+.1e}), first iterate's "
              f"excess <= 1e-4 in {int((a[:, 3] <= 1e-4).sum())} (max {a[:, 3].max():.1e}), its step from the "
              f"guess {a[:, 4].min():.3f}..{a[:, 4].max():.3f} (median {np.median(a[:, 4]):.3f}); the next QP's "
              f"relative change {np.nanmedian(a[:, 5]):.1e} (max {np.nanmax(a[:, 5]):.1e}), over the step squared "
              f"{np.nanmedian(a[:, 6]):.1e} (max {np.nanmax(a[:, 6]):.1e})")
        return 0
    if args.ab is not None or args.baseline is not None:
        import json

        if args.baseline is not None:
            a = ab_baseline(args.baseline, args.paths, args.seed, keep, tuple(args.robots.split(",")), args.repeat,
                            args.kind)
            args.ab = f"this / {args.baseline} ({args.kind} limits)"
        else:
            a = ab(json.loads(args.ab), args.paths, args.seed, keep, tuple(args.robots.split(",")))
        d = a[:, 2]
        print(f"{args.ab}: {len(a)} paths, time variant / default median {np.median(a[:, 1]):.3f} "
              f"(geometric mean {np.exp(np.log(a[:, 1]).mean()):.3f}, range {a[:, 1].min():.2f}..{a[:, 1].max():.2f}); "
              f"duration change median {np.median(d):+.2e}, "
              f"|change| median {np.median(np.abs(d)):.2e}, max {np.abs(d).max():.2e}; QP solves per call "
              f"{a[:, 3].mean():.2f} -> {a[:, 4].mean():.2f}")
        for w in range(2, 9):
            s = a[a[:, 0] == w]
            if len(s):
                print(f"  {w} waypoints ({len(s):2d}): time {np.median(s[:, 1]):.3f}, duration {np.median(s[:, 2]):+.2e}")
        if args.per_path:
            robots = args.robots.split(",")
            for r in a[np.argsort(a[:, 5])] if keep == [2] else a:
                print(f"  path {int(r[6]):3d} {robots[int(r[6]) % len(robots)]:10s} {int(r[0])} wp  time {r[1]:.2f}  "
                      f"duration {r[2]:+.2e}" + ("" if np.isnan(r[5]) else f"  L a / v^2 {r[5]:.2f}"))
        return 0
    rows, acc = run(args.paths, args.seed, keep)
    n = len(rows)
    a = np.array(rows, dtype=float)
    total = a[:, 1].sum()
    print(f"{n} Panda paths (seed {args.seed}), CPU time per retime: mean {1e3 * total / n:.2f} ms, "
          f"median {1e3 * np.median(a[:, 1]):.2f} ms; QP solves per call {a[:, 3].mean():.2f}, "
          f"SCP iterations {a[:, 4].mean():.2f}")
    if acc.calls.get(PIQP):
        print(f"PIQP per solve: {1e3 * acc.time[PIQP] / acc.calls[PIQP]:.2f} ms")
    print()
    print("| part | ms per call | share | calls per retime |")
    print("| :--- | ---: | ---: | ---: |")
    for part, v in sorted(acc.time.items(), key=lambda kv: -kv[1]):
        print(f"| {part} | {1e3 * v / n:.2f} | {100 * v / total:.1f}% | {acc.calls[part] / n:.1f} |")
    print(f"| **all** | **{1e3 * total / n:.2f}** | 100% | |")
    print()
    ratio = a[:, 1] / a[:, 2]
    print(f"ours / toppra (defaults), CPU time per path, median: {np.median(ratio):.2f}")
    for w in range(2, 9):
        s = a[a[:, 0] == w]
        if len(s):
            print(f"  {w} waypoints ({len(s):2d} paths): ours {1e3 * np.median(s[:, 1]):5.1f} ms, toppra "
                  f"{1e3 * np.median(s[:, 2]):5.1f} ms, ratio {np.median(s[:, 1] / s[:, 2]):.2f}, "
                  f"QP solves {s[:, 3].mean():.2f}")
    if not args.no_import:
        runs = [import_and_first_retime() for _ in range(3)]
        m = {k: float(np.median([r[k] for r in runs])) for k in runs[0]}
        print(f"\nfresh process (median of 3): import jointtime {m['import_wall']:.3f} s wall "
              f"({m['import_cpu']:.3f} s CPU), first retime {m['retime_wall']:.3f} s wall ({m['retime_cpu']:.3f} s "
              f"CPU), together {m['import_wall'] + m['retime_wall']:.3f} s wall "
              f"({m['import_cpu'] + m['retime_cpu']:.3f} s CPU); load_robot('panda') apart "
              f"{m['robot_wall']:.3f} s wall ({m['robot_cpu']:.3f} s CPU)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
