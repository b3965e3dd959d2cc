"""The entry point: :func:`retime`."""

from __future__ import annotations

import dataclasses
import time
import warnings

import numpy as np

from . import scp
from .scp import linetable
from .errors import ConvergenceWarning, InfeasibleError, InvalidInputError, SolverError
from .limits import Limits
from .path import JointPath, as_path
from . import constraints as cons
from .dense import SamePoints
from .trajectory import DENSE_POINTS, Trajectory, TrajectoryInfo, as_constraints

METHODS = ("continuous", "discontinuous", "toppra")
_OPTION_NAMES = {f.name for f in dataclasses.fields(scp.Options)}
_SCP_INFO_FIELDS = dataclasses.fields(scp.ScpInfo)

#: A returned trajectory of the exponential methods has ``|value| / limit <= 1 + LIMIT_TOL``
#: at every sample of :meth:`Trajectory.dense_check`; otherwise retime raises SolverError.
LIMIT_TOL = 1e-4

# lower bounds of the numeric options (inclusive unless noted); integer-valued ones
_INT_OPTIONS = {"segments": 4, "interior_points": 1, "max_iterations": 1, "check_points": 2,
                "max_refinements": 0}
_POSITIVE_OPTIONS = ("tol", "refine_above", "settle_tol")

#: Default ``segments`` of a straight line (a path with one waypoint gap) from rest to rest
#: under joint velocity and acceleration limits: :data:`CRUISING_LINE_SEGMENTS` where the
#: motion cruises at the speed limit over most of the line (``L a / v^2 >=``
#: :data:`CRUISE`), :data:`LINE_SEGMENTS` otherwise (docs/decisions.md, "A coarser grid
#: for a straight line").
LINE_SEGMENTS = 40
CRUISING_LINE_SEGMENTS = 20
CRUISE = 4.0


def default_segments(path, constraints=(), moving: bool = False) -> int:
    """``segments`` when the caller gives none.

    The larger of ``Options.segments`` and two cells per waypoint gap, so that long
    waypoint lists get a grid that resolves them (corner blends narrower than a cell get
    cells of their own, :func:`jointtime.scaling.make_grid`); for a straight line (one gap) from rest
    to rest (``moving``: an end moves) under joint velocity and acceleration limits alone,
    fewer.  Along a line those limits bound the path speed and acceleration by constants
    ``v`` and ``a`` (the binding joints'), and the grid has only the rest ramps (refined
    towards the ends in any case) and the switches of the speed profile to resolve.  With
    ``L a / v^2 >= CRUISE`` the bang-bang motion cruises at ``v`` over at least
    ``1 - 1 / CRUISE`` of the line, and its switches sit within the refined end cells.
    """
    return _segments_of(path, line_caps(path, constraints, moving))


def _segments_of(path, caps: tuple[float, float] | None) -> int:
    """:func:`default_segments` from the path's :func:`line_caps`."""
    if caps is None:
        return max(scp.Options().segments, 2 * (len(path.knots_u) - 1))
    speed, accel = caps
    cruises = np.isfinite(accel) and path.length * accel >= CRUISE * speed**2
    return CRUISING_LINE_SEGMENTS if cruises else LINE_SEGMENTS


def line_caps(path, constraints=(), moving: bool = False) -> tuple[float, float] | None:
    """``(v, a)``, the path speed and acceleration that joint velocity and acceleration limits
    allow along a straight line (a path of two waypoints) from rest to rest (the binding
    joints'); None for any other path, limits or ends."""
    straight = isinstance(path, JointPath) and len(path.waypoints) == 2  # from_waypoints' line
    if not straight or moving or not constraints or not all(
            type(lim) in (cons.JointVelocity, cons.JointAcceleration) for lim in constraints):
        return None
    mid = np.array([0.5 * (path.interval[0] + path.interval[1])])
    same = SamePoints(path)  # (q' once for both limits)
    coeffs = [lim.coefficients(same, mid) for lim in constraints]
    speed = float(np.exp(cons.smallest(constraints, coeffs, "speed_cap", orders=(1,))[0]))
    accel = float(cons.smallest(constraints, coeffs, "rate_cap", orders=(2,))[0])
    return speed, accel


def _line_warm(path, caps: tuple[float, float] | None, method: str, segments: int):
    """The tabulated warm start (:mod:`jointtime.scp.linetable`) of a straight line from rest
    to rest with :func:`line_caps` ``caps``, for ``"continuous"``; None otherwise."""
    if method != "continuous" or caps is None or not (np.isfinite(caps[1]) and caps[0] > 0):
        return None
    speed, accel = caps
    return linetable.lookup(path.length * accel / speed**2, segments)


def _boundary_value(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as e:
        raise InvalidInputError(f"{name} must be a number, got {value!r}") from e
    if not np.isfinite(v):
        raise InvalidInputError(f"{name} must be finite, got {v}")
    return v


def _check_options(opts: scp.Options, dof: int) -> None:
    """Types and ranges of the exponential methods' options (the SCP trusts them)."""
    for name, low in _INT_OPTIONS.items():
        v = getattr(opts, name, low)
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise InvalidInputError(f"{name} must be an integer, got {v!r}")
        if v < low:
            raise InvalidInputError(f"{name} must be >= {low}, got {v}")
    for f in dataclasses.fields(opts):
        v = getattr(opts, f.name)
        if isinstance(f.default, float) and not (
            isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
            and np.isfinite(v)
        ):
            raise InvalidInputError(f"{f.name} must be a finite number, got {v!r}")
    for name in _POSITIVE_OPTIONS:
        v = getattr(opts, name, 1.0)
        if not v > 0:
            raise InvalidInputError(f"{name} must be > 0, got {v}")
    if opts.initial_slack is not None:
        try:
            J = np.asarray(opts.initial_slack, dtype=float)
        except (TypeError, ValueError) as e:
            raise InvalidInputError(f"initial_slack must be None or numbers, got {opts.initial_slack!r}") from e
        if J.ndim > 1 or (J.ndim == 1 and J.size != dof):
            raise InvalidInputError(
                f"initial_slack must be a scalar or have one entry per joint ({dof}), got shape {J.shape}"
            )
        if not (np.isfinite(J).all() and (J > 0).all()):
            raise InvalidInputError(f"initial_slack must be positive and finite, got {opts.initial_slack!r}")


def _check_constraints(path: JointPath, limits) -> tuple:
    """The limit objects of ``limits`` (a :class:`Limits` or a sequence of them), checked."""
    if isinstance(limits, Limits):
        if limits.dof != path.dof:
            raise InvalidInputError(f"limits are for {limits.dof} joints but the path has {path.dof}")
        return limits.constraints
    try:
        items = as_constraints(limits)
    except TypeError:
        raise InvalidInputError(
            f"limits must be a Limits or a sequence of limit objects, got {type(limits).__name__}") from None
    if not items:
        raise InvalidInputError("limits is an empty sequence")
    u = np.linspace(*path.interval, 3)
    for i, lim in enumerate(items):
        if getattr(lim, "order", None) not in (1, 2, 3) or not isinstance(getattr(lim, "name", None), str) \
                or not callable(getattr(lim, "coefficients", None)):
            raise InvalidInputError(
                f"limits must be a Limits or a sequence of limit objects; limits[{i}] "
                f"({type(lim).__name__}) is not one: it needs a str name, an order of 1, 2 or 3 and "
                "coefficients(path, u) (see jointtime.constraints)")
        cf = lim.coefficients(path, u)
        shapes = {f: np.shape(getattr(cf, f)) for f in ("a", "b", "c", "lo", "hi")}
        if len(set(shapes.values())) != 1 or len(shapes["a"]) != 2 or shapes["a"][0] != len(u):
            raise InvalidInputError(f"limit {lim.name!r}: coefficients must all have shape (P, m), got {shapes}")
        if np.isnan(cf.lo).any() or np.isnan(cf.hi).any() or (cf.lo > cf.hi).any():
            raise InvalidInputError(f"limit {lim.name!r}: bounds must satisfy lo <= hi and not be NaN")
    return items


def _check_moving_joints(path: JointPath, limits) -> None:
    """Some limit must bound the motion somewhere, or it would take zero time.

    On a :class:`JointPath` a joint moves exactly where its B-spline coefficients are not all
    equal (the B-splines are a basis: only equal coefficients give a constant); its ``q'`` is
    then nonzero somewhere, and a finite joint velocity or acceleration bound on it bounds
    ``udot`` there.  Otherwise the limits' coefficients are sampled along the path."""
    if isinstance(path, JointPath):
        lo, hi = path.position_enclosure()
        moving = hi > lo
        for lim in limits:
            bound = {cons.JointVelocity: "vmax", cons.JointAcceleration: "amax"}.get(type(lim))
            if bound is not None and (np.isfinite(getattr(lim, bound)) & moving).any():
                return
    u = np.unique(np.r_[np.linspace(*path.interval, 65), path.knots_u])
    for lim in limits:
        cf = lim.coefficients(path, u)
        coef = np.abs(cf.a) + np.abs(cf.b)
        if ((coef > 1e-14) & (np.isfinite(cf.hi) | np.isfinite(cf.lo))).any():
            return
    moving = np.flatnonzero(np.ptp(path.waypoints, axis=0) > 0)
    raise InvalidInputError(
        f"every joint that moves along the path (joints {', '.join(str(j) for j in moving)}) has infinite "
        f"{' and '.join(lim.name for lim in limits)} limits: the motion would take zero time"
    )


def _at_rest_within_joint_limits(limits, bc) -> bool:
    """Both ends at rest (``bc`` all zero) under joint velocity, acceleration and jerk limits
    alone (:data:`jointtime.constraints.JOINT_KINEMATIC`: their values are 0 at rest), so no
    boundary state can break them and :func:`scp.check_boundary` has nothing to find."""
    return not any(bc) and cons.joint_kinematic(limits)


def _check_boundary_direction(path: JointPath, limits, bc) -> None:
    """An end exactly at an order-1 (velocity) limit must not drive that joint past it.

    At the start ``value = bound`` with ``d value / dt`` pointing outwards breaks
    the limit at once; at the end, arriving at the bound with it pointing
    inwards means it was broken just before.  For ``value = udot a(u)``,
    ``d value / dt = uddot a + udot^2 a'(u)`` (``a'`` by a one-sided difference
    into the path).  (:func:`scp.check_boundary` has already checked the values.)
    """
    u0, uf = path.interval
    du = 1e-7 * path.length
    for where, u, sd, sdd, sign in (("start", u0, bc[0], bc[1], 1.0), ("end", uf, bc[2], bc[3], -1.0)):
        if sd == 0:
            continue
        for lim in limits:
            if lim.order != 1:
                continue
            cf = lim.coefficients(path, np.array([u, u + sign * du]))
            val = cf.a[0] * sd + cf.c[0]
            rate = cf.a[0] * sdd + sd**2 * sign * (cf.a[1] - cf.a[0]) / du
            with np.errstate(invalid="ignore"):
                at_hi = val >= cf.hi[0] - 1e-9 * np.abs(cf.hi[0])
                at_lo = val <= cf.lo[0] + 1e-9 * np.abs(cf.lo[0])
            tol = 1e-9 * (np.abs(cf.a[0]) * abs(sdd) + sd**2 * np.abs(cf.a[1] - cf.a[0]) / du)
            bad = np.flatnonzero((at_hi & (sign * rate > tol)) | (at_lo & (sign * rate < -tol)))
            if bad.size:
                j = bad[0]
                bound = cf.hi[0, j] if at_hi[j] else cf.lo[0, j]
                raise InfeasibleError(
                    f"{where} state: {cons.subject(lim, j)} {val[j]:.6g} is at its limit {abs(bound):.6g} "
                    + ("and changing beyond it" if sign > 0 else "and must have been beyond it just before")
                )


def _verify(traj: Trajectory, bc, check_limits: bool, samples: dict | None = None) -> dict:
    """The last gate: finite, boundary states met, limits held on a dense sampling.

    Returns the check's figures (stored in ``info.details["check"]``); raises
    :class:`SolverError` for a trajectory that must not be returned.  ``samples``: the
    SCP's dense-check cache, the limits' coefficients at the samples of this law's nodes
    (its checks ran on the same path and density), used instead of computed again.
    """
    method = traj.info.method
    T = traj.duration
    if not (np.isfinite(T) and T > 0):
        raise SolverError(f"{method}: the solver returned a motion of duration {T!r}")
    verified = None if samples is None else samples.get("verified")
    if verified is not None and verified[0] is traj.law \
            and set(verified[1].ratios) == {lim.name for lim in traj.constraints}:
        check = verified[1]  # the SCP's last check, of this law and these limits
    else:
        check = cons.dense_check(traj.path, traj.law, traj.constraints, DENSE_POINTS, samples)
    if not check.finite:
        raise SolverError(f"{method}: the solver returned non-finite joint velocities or accelerations")
    if check_limits and check.worst > 1 + LIMIT_TOL:
        by_name = {lim.name: lim for lim in traj.constraints}
        raise SolverError(
            f"{method}: {cons.subject(by_name[check.kind], check.joint)} {check.value:.6g} exceeds its limit "
            f"{check.bound:.6g} by {check.worst - 1:.2e} (relative) at u = {check.u:.6g} after the "
            f"solver's own checks (status {traj.info.status!r}); try more segments"
        )
    _, sd, sdd, _ = traj.path_state(np.array([0.0, T]))
    for i, where in enumerate(("start", "end")):
        want_sd, want_sdd = bc[2 * i], bc[2 * i + 1]
        pairs = [("velocity", sd[i], want_sd)]
        if method == "continuous" or (method == "discontinuous" and want_sd > 0):
            pairs.append(("acceleration", sdd[i], want_sdd))
        # the QP imposes log udot and k = uddot / udot^2 to its tolerance: relative
        # for udot; for uddot relative to udot^2 / length, the scale of k
        scale = {"velocity": abs(want_sd), "acceleration": abs(want_sdd) + want_sd**2 / traj.path.length}
        for name, got, want in pairs:
            if not abs(got - want) <= 1e-6 * scale[name] + 1e-12:
                raise SolverError(f"{method}: {where} path {name} is {got!r}, asked for {want!r}")
    return {**check.ratios, "samples": check.samples}


#: Post-solve rule: a motion more than ``SLOWDOWN_LIMIT`` times slower than the SCP's
#: first iterate (a bang-bang speed profile under the same limits) is not returned.
SLOWDOWN_LIMIT = 2.0
#: ... the solve is repeated once on a grid this many times finer, if that has at most
#: ``MAX_RETRY_SEGMENTS`` cells.
RETRY_REFINE, MAX_RETRY_SEGMENTS = 4, 20_000


def _toppra_duration(path, constraints, bc: tuple) -> float:
    """TOPP-RA's duration on ``path`` (:func:`jointtime.scp.failure.verdict_profile`: at
    most that of any motion within the limits, up to its grid; ``inf`` if none): the
    reference of the post-solve rule where the SCP's first iterate is faster than that (an
    iterate breaking the limits)."""
    try:
        return float(scp.failure.verdict_profile(path, constraints, bc).duration)
    except InfeasibleError:
        return np.inf


def _solve(path, constraints, method: str, opts, bc: tuple, warm=None) -> tuple:
    """:func:`scp.solve` with the post-solve rule: ``(profile, ScpInfo, samples)``.

    The first iterate starts from the caps of the limits at the sample points, so the
    optimum is close to it; a final motion more than ``SLOWDOWN_LIMIT`` times slower
    comes from a grid too coarse for a feature of the path (a sharp corner narrower
    than a cell), where the SCP descends from a far slower iterate by one e-fold per
    iteration, unless it is within that factor of TOPP-RA's motion on the same path
    (:func:`_toppra_duration`): then the first iterate broke the limits (a start state
    whose path tangent nearly vanishes, :func:`jointtime.replan.start_jet`) and was no
    reference.  It is solved again on a grid ``RETRY_REFINE`` times finer; if that is
    still too slow, :class:`SolverError` says so.

    The same finer grid serves where the SCP finds no profile at all although TOPP-RA
    finds a motion, or cannot tell (:func:`jointtime.scp.failure.no_motion` raises
    :class:`SolverError`): the SCP's rows are inner approximations on its grid, and a
    fast moving end's cells can be too long for the exponential law to follow the limits
    there, so that the phase-1 QPs settle at a positive slack; the error of the finer
    grid's solve is raised if it fails too.  A result that stopped before converging
    warns with :class:`ConvergenceWarning` (as well as ``info.status``).  ``warm``: the first
    solve's warm start (:func:`_line_warm`), not the finer grid's.
    """
    for attempt in range(2):
        finer = RETRY_REFINE * int(opts.segments)
        retry = not attempt and finer <= MAX_RETRY_SEGMENTS
        try:
            profile, sinfo, samples = scp.solve(path, constraints, method, opts, bc,
                                                warm=None if attempt else warm)
        except SolverError:
            if not retry:
                raise
            opts = dataclasses.replace(opts, segments=finer)
            continue
        first = sinfo.durations[0] if sinfo.durations else np.inf
        T = profile.duration
        if np.isfinite(T) and np.isfinite(first) and T <= SLOWDOWN_LIMIT * first:
            break  # (an infinite first iterate, a QP's step to a standstill, is no reference)
        if np.isfinite(T) and T <= SLOWDOWN_LIMIT * _toppra_duration(path, constraints, bc):
            break  # the first iterate broke the limits (faster than any motion): no reference
        if not retry:
            raise SolverError(
                f"{method}: the SCP's motion takes {T:.6g} s, more than {SLOWDOWN_LIMIT:g}x the "
                f"{first:.6g} s of its first iterate (status {sinfo.status!r}, grid of "
                f"{sinfo.grid_points - 1} cells): the grid does not resolve a feature of the path, "
                "such as a corner blend much narrower than a cell; try more segments")
        opts = dataclasses.replace(opts, segments=finer)
    if sinfo.status != "converged":
        warnings.warn(f"{method}: the SCP stopped before converging ({sinfo.status}); the motion "
                      "holds the limits but may be slower than the optimum", ConvergenceWarning,
                      stacklevel=3)
    return profile, sinfo, samples


def retime(
    path: JointPath,
    limits: Limits,
    method: str = "continuous",
    *,
    start_velocity: float = 0.0,
    end_velocity: float = 0.0,
    start_acceleration: float = 0.0,
    end_acceleration: float = 0.0,
    grid_points: int = 1000,
    **options,
) -> Trajectory:
    """Find the fastest motion along ``path`` within ``limits``.

    Parameters
    ----------
    path : JointPath or a toppra geometric path
        The geometric path, e.g. ``JointPath.from_waypoints(q)``; or any object
        with toppra's geometric-path protocol (``path_interval``,
        ``__call__(s, order)``), e.g. ``toppra.SplineInterpolator`` (see
        :class:`jointtime.path.ProtocolPath`).
    limits : Limits or sequence of limit objects
        Per-joint velocity, acceleration (and torque) bounds, shape (dof,)
        each; or limit objects of :mod:`jointtime.constraints` (``JointVelocity``,
        ``JointAcceleration``, ``JointTorque``, or one's own with ``name``,
        ``order`` and ``coefficients(path, u)``).
    method : {"continuous", "discontinuous", "toppra"}
        ``"continuous"`` (default): the paper's exponential time scaling
        ``udot = p exp(-q u^2 - r u)`` with continuous acceleration, from rest
        with zero acceleration.  ``"discontinuous"``: the paper's earlier
        variant ``udot = p exp(-q u)`` (its ref. [16]); acceleration jumps at
        grid nodes.  ``"toppra"``: TOPP-RA (toppra package) on the same path,
        bang-bang acceleration.
    start_velocity, end_velocity : float
        Path speed ``du/dt`` at the ends, in path units per second (the path
        parameter is chord length, so about joint-space speed) [1/s].  Zero
        means at rest.
    start_acceleration, end_acceleration : float
        Path acceleration ``d^2u/dt^2`` at the ends (eq. 6); must be 0 at an end
        that is at rest.  Ignored by ``"toppra"``, which cannot impose it.
    grid_points : int
        TOPP-RA only: number of grid points.
    **options
        Options of the exponential methods, see :class:`jointtime.scp.Options`
        (``segments``, ``ramp_fraction``, ``objective``, ``initial_slack``, ...).
        ``segments`` defaults to :func:`default_segments`: the larger of
        ``Options.segments`` and twice the number of waypoint gaps, so that long
        waypoint lists get a grid that resolves them, and fewer for a straight
        line (two waypoints) from rest to rest under velocity and acceleration limits.
        Such a line, with no option given, starts from the tabulated run of the
        SCP on lines (:mod:`jointtime.scp.linetable`): the same motion to within the
        SCP's tolerance (about 1e-5 of the duration) in fewer QPs.

    Returns
    -------
    Trajectory
        Checked before it is returned (:meth:`Trajectory.dense_check`: samples
        between every pair of waypoints and grid nodes): finite, boundary
        states met, and for the exponential methods ``|value| / limit <= 1 +
        LIMIT_TOL`` (1e-4).  For ``"toppra"`` the limits hold at its grid points
        and are exceeded between them by about the grid error; the check's
        figures are in ``info.details["check"]`` for every method.

    Raises
    ------
    InvalidInputError
        Wrong shapes, non-finite values, unknown method or option, an option
        of the wrong type or range, or every moving joint unbounded.
    InfeasibleError
        The path leaves ``limits.position`` (naming the joint, ``u`` and the
        excess), a boundary state violates the limits (or sits at a velocity limit
        while accelerating past it), or no motion meets them.
    SolverError
        The numerical solver failed, or its result did not pass the check, or it
        took more than ``SLOWDOWN_LIMIT`` times the first iterate's time even on a
        finer grid (see :func:`_solve`).

    Warns
    -----
    ConvergenceWarning
        The SCP stopped before converging (``info.status`` is not ``"converged"``).
    """
    t0 = time.perf_counter()
    path = as_path(path)  # a JointPath, or a toppra-style path seen as one
    constraints = _check_constraints(path, limits)
    if isinstance(limits, Limits):
        limits.check_positions(path)  # geometry alone: refuse before any solving
    else:
        limits = constraints  # (an iterator of limits is read once)
    if method not in METHODS:
        raise InvalidInputError(f"unknown method {method!r}; choose one of {METHODS}")
    bc = [_boundary_value(n, v) for n, v in (
        ("start_velocity", start_velocity), ("start_acceleration", start_acceleration),
        ("end_velocity", end_velocity), ("end_acceleration", end_acceleration))]
    for name, v in (("start_velocity", bc[0]), ("end_velocity", bc[2])):
        if v < 0:
            raise InvalidInputError(f"{name} must be >= 0 (the path is followed forwards), got {v}")
    for name, sd, sdd in (("start", bc[0], bc[1]), ("end", bc[2], bc[3])):
        if sd == 0 and sdd != 0:
            raise InvalidInputError(f"{name}_acceleration must be 0 when {name}_velocity is 0 (at rest)")
    _check_moving_joints(path, constraints)
    if method != "continuous" and any(lim.order == 3 for lim in constraints):
        raise InvalidInputError(
            f"method {method!r} cannot hold jerk limits (its acceleration jumps); use method "
            "'continuous' or pass the limits without jerk (Limits.without_jerk())")

    if method == "toppra":
        if options:
            raise InvalidInputError(f"options {sorted(options)} do not apply to method 'toppra'")
        if isinstance(grid_points, bool) or not isinstance(grid_points, (int, np.integer)):
            raise InvalidInputError(f"grid_points must be an integer, got {grid_points!r}")
        if grid_points < 2:
            raise InvalidInputError(f"grid_points must be >= 2, got {grid_points}")
        bc = [bc[0], 0.0, bc[2], 0.0]  # toppra cannot impose path accelerations
        scp.check_boundary(path, constraints, bc)
        from .baselines import toppra_profile  # lazily: toppra imports matplotlib when present

        law, details = toppra_profile(path, constraints, int(grid_points), bc[0], bc[2])
        info = TrajectoryInfo("toppra", "solved", 0, (), time.perf_counter() - t0, (), details)
        traj = Trajectory(path, law, limits, info)
        # constant acceleration between grid points exceeds the limits there by
        # about the grid error (the baseline's known flaw): recorded, not raised
        details["check"] = _verify(traj, bc, check_limits=False)
        traj.info = dataclasses.replace(info, solve_time=time.perf_counter() - t0)
        return traj

    unknown = set(options) - _OPTION_NAMES
    if unknown:
        raise InvalidInputError(f"unknown options {sorted(unknown)}; valid: {sorted(_OPTION_NAMES)}")
    # a straight line's caps (None otherwise), for its grid and, with no option given, the
    # line table's warm start
    caps = line_caps(path, constraints, moving=bc[0] > 0 or bc[2] > 0)
    any_option = bool(options)
    if "segments" not in options:
        # two cells per waypoint gap at least: a coarser grid cannot follow the
        # path's curvature (docs/decisions.md, "Two cells per waypoint gap"); corner
        # blends: a cell per half of the narrowest blend
        options["segments"] = _segments_of(path, caps)
    opts = scp.Options(**options)
    _check_options(opts, path.dof)
    if opts.objective not in scp.OBJECTIVES:
        raise InvalidInputError(f"objective must be one of {scp.OBJECTIVES}, got {opts.objective!r}")
    if int(opts.segments) < 4:
        raise InvalidInputError(f"segments must be >= 4, got {opts.segments}")
    if not 1e-5 <= opts.ramp_fraction < 0.25:  # below 1e-5 the QP becomes ill-conditioned
        raise InvalidInputError(f"ramp_fraction must be in [1e-5, 0.25), got {opts.ramp_fraction}")
    if not 1.0 < opts.grading <= 4.0:
        raise InvalidInputError(f"grading must be in (1, 4], got {opts.grading}")
    if not _at_rest_within_joint_limits(constraints, bc):
        scp.check_boundary(path, constraints, bc)
    _check_boundary_direction(path, constraints, bc)
    warm = None if any_option else _line_warm(path, caps, method, int(opts.segments))
    profile, sinfo, samples = _solve(path, constraints, method, opts, (bc[0], bc[1], bc[2], bc[3]), warm)
    # (ScpInfo holds numbers, strings, tuples of them and the timings' dict: a shallow copy
    # with its own dict is what dataclasses.asdict's recursive copy gives)
    details = {f.name: getattr(sinfo, f.name) for f in _SCP_INFO_FIELDS}
    details["timings"] = dict(details["timings"])
    info = TrajectoryInfo(
        method, sinfo.status, sinfo.iterations, sinfo.history, time.perf_counter() - t0,
        sinfo.durations, details,
    )
    traj = Trajectory(path, profile, limits, info)
    details["check"] = _verify(traj, bc, check_limits=True, samples=samples)
    traj.info = dataclasses.replace(info, solve_time=time.perf_counter() - t0)  # checks included
    return traj
