"""TOPP-RA (the ``toppra`` package) on our path and limits: the bang-bang baseline."""

from __future__ import annotations

import logging
import time

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint

from .errors import InfeasibleError, SolverError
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


def toppra_profile(
    path: JointPath, limits: Limits, grid_points: int = 1000, sd_start: float = 0.0, sd_end: float = 0.0
):
    """Run TOPP-RA; return ``(ConstantAccelerationProfile, details)``.

    Interpolation discretisation (constraints at grid points, ``udot^2`` linear
    between them) and the constant-acceleration time law between grid points,
    i.e. toppra's ``ParametrizeConstAccel``, evaluated on our path.
    """
    vlim = np.c_[-limits.velocity, limits.velocity]
    alim = np.c_[-limits.acceleration, limits.acceleration]
    constraints = [
        toppra.constraint.JointVelocityConstraint(vlim),
        toppra.constraint.JointAccelerationConstraint(
            alim, discretization_scheme=toppra.constraint.DiscretizationType.Interpolation
        ),
    ]
    grid = np.linspace(*path.interval, grid_points)
    instance = toppra.algorithm.TOPPRA(
        constraints, _ToppraPath(path), gridpoints=grid, parametrizer="ParametrizeConstAccel"
    )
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
