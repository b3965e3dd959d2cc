"""Seeded planner-output cases for :func:`jointtime.retime` and their independent judge
(``tests/test_planner_fuzz.py``, ``comparisons/planner_fuzz.py``).

A case (:func:`make_case`) draws a robot (panda, ur5, talos_arm, ur10), an input
kind (:data:`KINDS`): near-duplicate consecutive waypoints (1e-12 to 3e-3 rad apart,
as start/goal duplication, shortcutting and IK round-off leave them), dense
planner walks of 20-200 waypoints, tiny motions, reversals (out and back) and
random waypoints; the default spline or corner blends (``max_deviation``, inside
the joint ranges); velocity/acceleration limits, torque limits, jerk limits (the
Panda's), or jerk and torque; rest or moving ends.  :func:`run_case` builds the
path as a user would (``JointPath.from_waypoints`` on the raw waypoints), retimes
it and judges the outcome without the library's own checks:

- a returned motion is sampled at 2001 instants plus every node of its time law:
  its velocities and accelerations must agree with central finite differences of
  the sampled positions (resp. velocities), hold the limits (``1 + TOL["limit"]``),
  the jerk limit as the mean jerk between samples, the torque limit by Pinocchio's
  RNEA on the samples; start and end exactly on the first and last given
  waypoint; stay within ``max_deviation`` of the polyline through *all* given
  waypoints (blends), or pass within ``merge_tol`` of every given waypoint
  (default spline); stay inside the joint ranges; and take at most
  :data:`ABSURD` times TOPP-RA's duration on the same path (1000 grid points and
  four per narrowest corner blend, :func:`reference_grid`; jerk ignored, so a lower
  bound for jerk-limited cases);
- an ``InfeasibleError`` must be confirmed by TOPP-RA on a fine grid
  (:data:`REFEREE_GRID` points) finding no motion within 0.95x the limits (jerk
  ignored; a moving end with jerk limits is not drawn, since TOPP-RA cannot
  referee it);
- a ``SolverError`` is a failure of the solver when TOPP-RA finds a motion, a wrong
  reason when it finds none;
- anything else is a crash.

The default suite runs :data:`N_FAST` small cases (a few seconds); ``pytest -m
stress`` runs :data:`N_STRESS`; ``python comparisons/planner_fuzz.py`` runs many
more through :func:`jointtime.retime_many` on a local Dask cluster.
"""

from __future__ import annotations

import collections
import time
import traceback
import warnings
from dataclasses import dataclass, field

import numpy as np

import jointtime
import jointtime.errors
from jointtime import InfeasibleError, InvalidInputError, JointPath, JointtimeError, Limits, retime
from jointtime.errors import SolverError
from jointtime.metrics import polyline_distance

from . import TOL
from .fuzz import robot  # the arms, loaded once per process

ROBOTS = ("panda", "ur5", "talos_arm", "ur10")
KINDS = {"near_duplicates": 3, "walk": 2, "tiny": 1, "reversal": 1, "random": 1}  # name: weight
LIMIT_KINDS = ("velocity_acceleration", "torque", "jerk", "jerk_torque")
#: torque and jerk limits as these fractions of the URDF efforts and the controller's jerk
#: limits (a few values, so that the cases share limits in groups for ``retime_many``)
TORQUE_SCALES = (0.6, 0.7, 0.8, 0.9, 1.0)
JERK_SCALES = (0.01, 0.03, 0.1, 0.3, 1.0)
N_FAST, FAST_SEED0 = 8, 0
N_STRESS, STRESS_SEED0 = 1000, 10_000
ABSURD = 100.0  # a returned motion this many times slower than TOPP-RA is a failure
REFEREE_GRID = 10_000  # TOPP-RA grid points that decide an InfeasibleError
SAMPLES = 2001


@dataclass
class Case:
    """A planner's waypoints as they come, with the limits and ends to retime them under."""

    seed: int
    robot: str  # the arm's name (:func:`robot` loads it once per process)
    kind: str  # a key of KINDS
    waypoints: np.ndarray  # as the planner hands them over (near-duplicates included)
    limit_kind: str = "velocity_acceleration"
    torque_scale: float = 1.0  # of the URDF efforts
    jerk_scale: float = 1.0  # of the controller's jerk limits
    max_deviation: float | None = None
    boundary: dict = field(default_factory=dict)  # start_velocity / end_velocity
    options: dict = field(default_factory=dict)  # retime()'s

    def limits(self) -> Limits:
        rb = robot(self.robot)
        lim = rb.limits
        jerk = self.jerk_scale * rb.jerk if "jerk" in self.limit_kind else None
        torque = self.torque_scale * rb.effort if "torque" in self.limit_kind else None
        return Limits(lim.velocity, lim.acceleration, jerk=jerk, torque=torque,
                      model=rb.model if torque is not None else None, position=lim.position)

    def path_options(self) -> dict:
        if self.max_deviation is None:
            return {}
        rb = robot(self.robot)
        return {"max_deviation": self.max_deviation, "position_limits": (rb.lower, rb.upper)}

    def path(self) -> JointPath:
        return JointPath.from_waypoints(self.waypoints, **self.path_options())

    def describe(self) -> str:
        return (f"seed {self.seed}: {self.robot}, {self.kind} ({len(self.waypoints)} waypoints), "
                f"{self.limit_kind} (torque x{self.torque_scale:.3g}, jerk x{self.jerk_scale:.3g}), max_deviation {self.max_deviation}, "
                f"boundary {self.boundary}, options {self.options}")


def _log_uniform(rng, lo, hi):
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def inside(rb, W) -> np.ndarray:
    """``W`` clipped into the joint ranges shrunk by 2 %."""
    pad = 0.02 * (rb.upper - rb.lower)
    return np.clip(W, rb.lower + pad, rb.upper - pad)


def _waypoints(rng, rb, kind: str, fast: bool = False) -> np.ndarray:
    if kind == "near_duplicates":
        base = (rb.random_polyline(int(rng.integers(3, 9)), rng) if rng.random() < 0.5
                else rb.random_waypoints(int(rng.integers(3, 7)), rng))
        rows = []
        for i, q in enumerate(base):
            rows.append(q)
            if rng.random() < 0.5 or i in (0, len(base) - 1) and rng.random() < 0.5:
                gap = 10.0 ** rng.choice([-12, -9, -6, -4, -3.3, -2.5])
                d = rng.normal(size=rb.dof)
                rows.append(q + gap * d / np.linalg.norm(d))
        return inside(rb, np.array(rows))
    if kind == "walk":  # a planner's dense polyline: short straight steps, corners at each
        n = int(rng.integers(20, 31 if fast else 201))
        return rb.random_polyline(n, rng, step=(0.02, 0.15))
    if kind == "tiny":
        base = rb.random_waypoints(1, rng)
        scale = _log_uniform(rng, 1e-6, 1e-2)
        return inside(rb, base + scale * rng.uniform(-1, 1, (int(rng.integers(2, 5)), rb.dof)))
    if kind == "reversal":
        out = rb.random_polyline(int(rng.integers(2, 5)), rng)
        return np.r_[out, out[-2::-1]]
    if kind == "random":
        return rb.random_waypoints(int(rng.integers(2, 8)), rng)
    raise ValueError(kind)


def make_case(seed: int, fast: bool = False) -> Case:
    """The case of ``seed``; ``fast`` (the default suite): walks of at most 30 waypoints,
    ``max_deviation`` at least 0.01 rad and jerk limits at least 0.1x the controller's."""
    rng = np.random.default_rng([30, seed])
    name = ROBOTS[int(rng.integers(len(ROBOTS)))]
    rb = robot(name)
    names, weights = zip(*KINDS.items())
    kind = names[int(rng.choice(len(names), p=np.array(weights) / sum(weights)))]
    case = Case(seed, name, kind, _waypoints(rng, rb, kind, fast))
    kinds = LIMIT_KINDS if rb.jerk is not None else LIMIT_KINDS[:2]
    case.limit_kind = kinds[int(rng.integers(len(kinds)))]
    if "torque" in case.limit_kind:
        case.torque_scale = float(rng.choice(TORQUE_SCALES))
    if "jerk" in case.limit_kind:
        case.jerk_scale = float(rng.choice(JERK_SCALES[2:] if fast else JERK_SCALES))
    if rng.random() < 0.5 or kind == "walk":
        case.max_deviation = float(10.0 ** rng.uniform(-2 if fast else -3, -1))
    if "jerk" not in case.limit_kind and rng.random() < 0.3:
        frac = rng.uniform(0.05, 0.5, 2) * (rng.random(2) < 0.7)
        try:  # a moving end: a fraction of the velocity cap of the path there
            path = case.path()
        except JointtimeError:
            return case
        for (k, u), f in zip((("start_velocity", path.interval[0]), ("end_velocity", path.interval[1])), frac):
            if f > 0:
                dq = np.abs(path(u, 1)[0])
                with np.errstate(divide="ignore"):
                    cap = float(np.min(rb.limits.velocity / dq))
                case.boundary[k] = f * cap
    return case


@dataclass
class Outcome:
    """``kind``: "valid", "infeasible" (confirmed), or a failure: "invalid_trajectory",
    "absurd_duration", "wrong_reason", "solver_error", "crash"."""

    kind: str
    detail: str = ""
    seconds: float = 0.0
    duration: float = float("nan")
    toppra: float = float("nan")  # TOPP-RA(1000)'s duration on the same path
    status: str = ""

    @property
    def ok(self) -> bool:
        return self.kind in ("valid", "infeasible")


def reference_grid(path, grid: int = 1000) -> int:
    """TOPP-RA grid points for ``path``: ``grid``, and at least four per narrowest corner
    blend (a uniform grid coarser than a blend steps over its corner), at most 40,000."""
    radii = getattr(path, "corner_radii", None)
    radii = np.asarray(() if radii is None else radii, dtype=float)
    radii = radii[radii > 0]
    if radii.size:
        grid = max(grid, int(min(2.0 * path.length / radii.min(), 40_000)))
    return grid


def toppra_duration(path, limits: Limits, boundary: dict, grid: int = 1000, factor: float = 1.0) -> float:
    """TOPP-RA's duration on ``path`` within ``factor`` times the limits (jerk ignored), on
    :func:`reference_grid` points; ``inf`` if it finds no motion."""
    grid = reference_grid(path, grid)
    lim = Limits(factor * limits.velocity, factor * limits.acceleration,
                 torque=None if limits.torque is None else factor * limits.torque, model=limits.model)
    try:
        return retime(path, lim, "toppra", grid_points=grid, **boundary).duration
    except JointtimeError:
        return float("inf")


def check_motion(case: Case, traj, limits: Limits, samples: int = SAMPLES) -> list[str]:
    """The independent checks of a returned motion (see the module docstring)."""
    fails = []
    T = traj.duration
    if not (np.isfinite(T) and T > 0):
        return [f"duration {T!r}"]
    nodes = np.asarray(getattr(traj.law, "t_nodes", []), dtype=float)
    t = np.unique(np.clip(np.r_[np.linspace(0.0, T, samples), nodes], 0.0, T))
    q, qd, qdd = (traj(t, k) for k in range(3))
    if not all(np.isfinite(x).all() for x in (q, qd, qdd)):
        return ["non-finite values"]
    # the derivatives are those of the positions: central differences at interior instants
    # whose stencil stays within one cell of the time law (at a node the jerk may step, and
    # a stencil across it reads the acceleration off by about h |jerk step| / 4)
    h = 1e-6 * T
    tm = np.linspace(0.02 * T, 0.98 * T, 97)
    if nodes.size:
        gap = np.abs(tm[:, None] - nodes[None, :]).min(axis=1)
        tm = tm[gap > 2 * h]
    for k, lim in ((0, limits.velocity), (1, limits.acceleration)):
        fd = (traj(tm + h, k) - traj(tm - h, k)) / (2 * h)
        scale = np.where(np.isfinite(lim), lim, 1.0)
        err = np.abs(fd - traj(tm, k + 1)) / scale
        if err.max() > 1e-3:
            fails.append(f"derivative {k + 1} is not the slope of derivative {k} ({err.max():.2e})")
    lim = 1 + TOL["limit"]
    for name, x, bound in (("velocity", qd, limits.velocity), ("acceleration", qdd, limits.acceleration)):
        r = (np.abs(x) / bound).max()
        if r > lim:
            fails.append(f"{name} ratio {r:.6f}")
    if limits.jerk is not None:
        mean_jerk = np.diff(qdd, axis=0) / np.diff(t)[:, None]
        r = (np.abs(mean_jerk) / limits.jerk).max()
        if r > lim:
            fails.append(f"jerk ratio {r:.6f} (mean between samples)")
    if limits.torque is not None:
        import pinocchio as pin

        rb = robot(case.robot)
        data = rb.model.createData()
        sub = np.linspace(0, len(t) - 1, 401).astype(int)
        tau = np.array([pin.rnea(rb.model, data, q[i], qd[i], qdd[i]) for i in sub])
        r = (np.abs(tau) / limits.torque).max()
        if r > lim:
            fails.append(f"torque ratio {r:.6f} (RNEA)")
    W = case.waypoints
    if np.abs(q[0] - W[0]).max() > 1e-9 or np.abs(q[-1] - W[-1]).max() > 1e-9:
        fails.append("does not start/end on the first/last given waypoint")
    lo, hi = limits.position
    if (q < lo - 1e-9).any() or (q > hi + 1e-9).any():
        fails.append("leaves the joint ranges")
    if case.max_deviation is not None:
        d = polyline_distance(q, W).max()
        if d > case.max_deviation + 1e-9:
            fails.append(f"{d:.3g} rad from the polyline, max_deviation {case.max_deviation:.3g}")
    else:
        import jointtime.path as jp

        MERGE_TOL = getattr(jp, "MERGE_TOL", 1e-12)
        # every given waypoint is passed: refine the nearest sample's neighbourhood
        step = np.linalg.norm(np.diff(q, axis=0), axis=1).max()
        for w in W:
            d = np.linalg.norm(q - w, axis=1).min()
            if d > MERGE_TOL + step:
                fails.append(f"passes {d:.3g} rad from a given waypoint")
                break
    return fails


def run_case(case: Case, samples: int = SAMPLES) -> Outcome:
    """Retime ``case`` as a user would and judge the outcome (see the module docstring)."""
    t0 = time.perf_counter()
    path = None
    try:
        path = case.path()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", getattr(jointtime.errors, "ConvergenceWarning", Warning))
            res = retime(path, case.limits(), **case.boundary, **case.options)
    except Exception as e:  # noqa: BLE001 -- every outcome is judged below
        res = e
    return judge(case, path, res, time.perf_counter() - t0, samples)


def judge(case: Case, path, res, seconds: float, samples: int = SAMPLES) -> Outcome:
    """The outcome of ``res`` (a trajectory or the exception raised) for ``case`` on
    ``path`` (``None`` if building the path raised ``res``)."""
    limits = case.limits()
    if isinstance(res, InvalidInputError):
        return Outcome("wrong_reason", f"InvalidInputError on valid input: {res}", seconds)
    if isinstance(res, InfeasibleError):
        if path is None:  # the waypoints lie inside the ranges, and no case passes is_valid:
            # a corner blend is then inside by construction and has nothing to refuse
            return Outcome("wrong_reason", f"InfeasibleError building the path: {res}", seconds)
        q = path(np.linspace(*path.interval, 20001))
        lo, hi = limits.position
        if (q < lo).any() or (q > hi).any():  # the default spline leaves the ranges
            return Outcome("infeasible", f"path leaves the joint ranges: {res}", seconds)
        ref = toppra_duration(path, limits, case.boundary, REFEREE_GRID, factor=0.95)
        if np.isfinite(ref):
            return Outcome("wrong_reason", f"InfeasibleError, TOPP-RA({REFEREE_GRID}) at 0.95x the "
                           f"limits takes {ref:.4g} s: {res}", seconds)
        return Outcome("infeasible", str(res), seconds)
    if isinstance(res, SolverError):
        ref = toppra_duration(path, limits, case.boundary, REFEREE_GRID)
        if np.isfinite(ref):
            return Outcome("solver_error", f"TOPP-RA takes {ref:.4g} s: {res}", seconds, toppra=ref)
        return Outcome("wrong_reason", f"SolverError, TOPP-RA({REFEREE_GRID}) finds no motion: {res}", seconds)
    if isinstance(res, BaseException):
        detail = "".join(traceback.format_exception(type(res), res, res.__traceback__))
        return Outcome("crash", f"{type(res).__name__}: {detail}", seconds)
    return judge_motion(case, path, limits, res, seconds, samples)


def judge_motion(case: Case, path, limits: Limits, traj, seconds: float, samples: int = SAMPLES) -> Outcome:
    """The outcome of a returned motion ``traj`` of ``case`` on ``path``."""
    try:
        fails = check_motion(case, traj, limits, samples)
    except Exception:  # noqa: BLE001 -- evaluating a returned motion must not fail
        return Outcome("crash", "evaluation: " + traceback.format_exc(), seconds)
    ref = toppra_duration(path, limits, case.boundary)
    out = Outcome("valid", "", seconds, traj.duration, ref, traj.info.status)
    if fails:
        out.kind, out.detail = "invalid_trajectory", "; ".join(fails)
    elif traj.duration > ABSURD * ref:
        out.kind, out.detail = "absurd_duration", f"{traj.duration:.4g} s, TOPP-RA {ref:.4g} s"
    return out


def summarize(cases: dict[int, Case], outcomes: dict[int, Outcome]) -> str:
    """Counts by outcome, and duration / TOPP-RA (:func:`reference_grid`) per input kind."""
    count = collections.Counter(o.kind for o in outcomes.values())
    lines = [f"cases: {len(outcomes)}; " + ", ".join(f"{k} {v}" for k, v in sorted(count.items()))]
    for kind in KINDS:
        for blend in (False, True):
            r = np.array([o.duration / o.toppra for s, o in outcomes.items()
                          if o.kind == "valid" and cases[s].kind == kind
                          and (cases[s].max_deviation is not None) == blend
                          and "jerk" not in cases[s].limit_kind])
            if r.size:
                lines.append(f"  {kind:16s} {'blend ' if blend else 'spline'} (no jerk): {r.size:5d} valid, "
                             f"duration / TOPP-RA median {np.median(r):.4f}, "
                             f"p99 {np.percentile(r, 99):.4f}, max {r.max():.4f}")
    secs = np.array([o.seconds for o in outcomes.values()])
    lines.append(f"time per case: median {np.median(secs):.2f} s, max {secs.max():.1f} s")
    for s, o in outcomes.items():
        if not o.ok:
            lines.append(f"  {o.kind}: {cases[s].describe()}\n      {o.detail[:400]}")
    return "\n".join(lines)
