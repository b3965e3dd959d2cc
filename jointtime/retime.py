"""The entry point: :func:`retime`."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from . import scp
from .baselines import toppra_profile
from .errors import InvalidInputError
from .limits import Limits
from .path import JointPath
from .trajectory import Trajectory, TrajectoryInfo

METHODS = ("continuous", "discontinuous", "toppra")
_OPTION_NAMES = {f.name for f in dataclasses.fields(scp.Options)}


def _boundary_value(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as e:
        raise InvalidInputError(f"{name} must be a number, got {value!r}") from e
    if not np.isfinite(v):
        raise InvalidInputError(f"{name} must be finite, got {v}")
    return v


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
    path : JointPath
        The geometric path, e.g. ``JointPath.from_waypoints(q)``.
    limits : Limits
        Per-joint velocity and acceleration bounds, shape (dof,) each.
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

    Returns
    -------
    Trajectory
        Holds the limits at every instant (checked densely before returning,
        see :meth:`Trajectory.limit_ratio`).

    Raises
    ------
    InvalidInputError
        Wrong shapes, non-finite values, unknown method or option.
    InfeasibleError
        A boundary state violates the limits, or no motion meets them.
    SolverError
        The numerical solver failed.
    """
    t0 = time.perf_counter()
    if not isinstance(path, JointPath):
        raise InvalidInputError(f"path must be a JointPath, got {type(path).__name__}")
    if not isinstance(limits, Limits):
        raise InvalidInputError(f"limits must be a Limits, got {type(limits).__name__}")
    if limits.dof != path.dof:
        raise InvalidInputError(f"limits are for {limits.dof} joints but the path has {path.dof}")
    if limits.jerk is not None:
        raise InvalidInputError("jerk limits are not enforced yet; pass Limits without jerk")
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

    if method == "toppra":
        if options:
            raise InvalidInputError(f"options {sorted(options)} do not apply to method 'toppra'")
        if int(grid_points) < 2:
            raise InvalidInputError(f"grid_points must be >= 2, got {grid_points}")
        scp._check_boundary(path, limits, (bc[0], 0.0, bc[2], 0.0))
        law, details = toppra_profile(path, limits, int(grid_points), bc[0], bc[2])
        info = TrajectoryInfo("toppra", "solved", 0, (), time.perf_counter() - t0, (), details)
        return Trajectory(path, law, limits, info)

    unknown = set(options) - _OPTION_NAMES
    if unknown:
        raise InvalidInputError(f"unknown options {sorted(unknown)}; valid: {sorted(_OPTION_NAMES)}")
    opts = scp.Options(**options)
    if opts.objective not in scp.OBJECTIVES:
        raise InvalidInputError(f"objective must be one of {scp.OBJECTIVES}, got {opts.objective!r}")
    if int(opts.segments) < 4:
        raise InvalidInputError(f"segments must be >= 4, got {opts.segments}")
    if not 0 < opts.ramp_fraction < 0.25:
        raise InvalidInputError(f"ramp_fraction must be in (0, 0.25), got {opts.ramp_fraction}")
    profile, sinfo = scp.solve(path, limits, method, opts, (bc[0], bc[1], bc[2], bc[3]))
    info = TrajectoryInfo(
        method, sinfo.status, sinfo.iterations, sinfo.history, time.perf_counter() - t0,
        sinfo.durations, dataclasses.asdict(sinfo),
    )
    return Trajectory(path, profile, limits, info)
