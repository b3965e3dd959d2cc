"""TOPP-RA (the ``toppra`` package) on our path and limits: the bang-bang baseline."""

from __future__ import annotations

import logging
import time

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint

from .errors import InfeasibleError, InvalidInputError, SolverError
from .limits import Limits
from .path import JointPath
from .scaling import ConstantAccelerationProfile


class _ToppraPath(toppra.interpolator.AbstractGeometricPath):
    """Our :class:`JointPath` seen through toppra's path interface (same geometry)."""

    def __init__(self, path: JointPath):
        self._path = path

    def __call__(self, ss, order=0):
        scalar = np.ndim(ss) == 0
        out = self._path(np.clip(ss, *self._path.interval), order)
        return out[0] if scalar else out

    @property
    def dof(self):
        return self._path.dof

    @property
    def path_interval(self):
        return np.array(self._path.interval)


def _toppra_instance(path: JointPath, limits, grid_points: int, discretization: str):
    """toppra's ``TOPPRA`` instance for ``limits`` (see :func:`toppra_profile`) on ``grid_points``
    uniform points, its constraints discretised by ``discretization``: ``"interpolation"``
    (each grid interval's constant path acceleration holds the limits at both of its ends:
    the stricter reading, which near the fastest feasible boundary speeds errs towards "no
    motion") or ``"collocation"`` (at the interval's first point only: the looser one, which
    errs towards a motion; the two close in on the path's own answer as the grid is refined)."""
    items = limits.constraints if isinstance(limits, Limits) else tuple(limits)
    missing = [lim.name for lim in items if not hasattr(lim, "toppra_constraint")]
    if missing:
        raise InvalidInputError(f"method 'toppra' cannot express the limits {missing} (no toppra_constraint())")
    if discretization not in ("interpolation", "collocation"):
        raise InvalidInputError(f"discretization must be 'interpolation' or 'collocation', got {discretization!r}")
    scheme = getattr(toppra.constraint.DiscretizationType, discretization.capitalize())
    constraints = [lim.toppra_constraint() for lim in items]
    for c in constraints:
        c.set_discretization_type(scheme)
    grid = np.linspace(*path.interval, grid_points)
    return toppra.algorithm.TOPPRA(constraints, _ToppraPath(path), gridpoints=grid,
                                   parametrizer="ParametrizeConstAccel"), grid


def toppra_fastest_start(path: JointPath, limits, grid_points: int, sd_end: float = 0.0,
                         discretization: str = "interpolation") -> float:
    """The fastest start path speed from which TOPP-RA's grid reaches the end speed ``sd_end``:
    the square root of the top of its controllable set at the path's start (0 if the set is
    empty; see :func:`_toppra_instance` for ``discretization``)."""
    instance, _ = _toppra_instance(path, limits, grid_points, discretization)
    logger = logging.getLogger("toppra")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        K = np.asarray(instance.compute_controllable_sets(sd_end, sd_end), dtype=float)
    finally:
        logger.setLevel(level)
    top = K[0, 1]
    return float(np.sqrt(top)) if np.isfinite(top) and top >= 0.0 and K[0, 0] <= top else 0.0


def toppra_profile(
    path: JointPath, limits, grid_points: int = 1000, sd_start: float = 0.0, sd_end: float = 0.0,
    discretization: str = "interpolation",
):
    """Run TOPP-RA; return ``(ConstantAccelerationProfile, details)``.

    ``limits``: a :class:`Limits` or a sequence of limit objects, each of which
    names its toppra equivalent (``toppra_constraint()``: toppra's own joint
    velocity, acceleration and torque constraints, the torque one with
    Pinocchio's inverse dynamics), so the baseline solves the same problem with
    its own code.  Interpolation discretisation by default (``discretization``, see
    :func:`_toppra_instance`; ``udot^2`` linear between grid points) and the
    constant-acceleration time law between grid points, i.e. toppra's
    ``ParametrizeConstAccel``, evaluated on our path.
    """
    instance, grid = _toppra_instance(path, limits, grid_points, discretization)
    # toppra logs warnings instead of raising; we turn its return code into errors
    logger = logging.getLogger("toppra")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        t0 = time.perf_counter()
        _, sd, _ = instance.compute_parameterization(sd_start, sd_end)
        elapsed = time.perf_counter() - t0
    finally:
        logger.setLevel(level)
    code = instance.problem_data.return_code
    if code != toppra.algorithm.ParameterizationReturnCode.Ok:
        if code == toppra.algorithm.ParameterizationReturnCode.FailUncontrollable:
            raise InfeasibleError(f"TOPP-RA: {code.value}")
        raise SolverError(f"TOPP-RA: {code.value}")
    sd = np.asarray(sd, dtype=float)
    if not np.isfinite(sd).all():
        raise SolverError("TOPP-RA returned non-finite path velocities")
    sd = np.maximum(sd, 0.0)
    return ConstantAccelerationProfile(grid, sd), {"grid_points": grid_points, "toppra_time": elapsed}
