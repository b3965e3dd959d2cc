"""The SCP's options, its result record, and the named values that cross its modules."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..dense import DENSE_POINTS

OBJECTIVES = ("time", "paper")


@dataclass(frozen=True)
class Options:
    """Discretisation and solver options of the exponential methods (``retime(**options)``).

    segments : int
        Uniform grid cells along the path (before refinement towards resting ends).
    ramp_fraction : float
        Length of a rest ramp cell relative to the path length.  Smaller means a
        steeper start (shorter motion, larger jerk at the standstill).
    grading : float
        Ratio of neighbouring cell lengths in the refinement towards a resting end.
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
        Dense check samples per piece for the a posteriori limit check; the default is
        the density of retime's final gate (:data:`jointtime.dense.DENSE_POINTS`), so
        that every check of a run reuses the limits' coefficients at one set of samples.
    max_refinements, refine_above : int, float
        Cells whose dense check exceeds a limit by more than ``refine_above``
        (relative) get a new sample point at their worst instant and their
        bounds tightened by the excess; the SCP continues, at most
        ``max_refinements`` times at iterates that have not converged and as many
        again at converged ones.  What remains (at most ``refine_above`` after the
        last round, unless those rounds too run out) is removed by scaling the whole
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
    """What the SCP did (``Trajectory.info.details`` holds these fields).

    status : str
        ``"converged"``, ``"max_iterations"`` or ``"stopped early: ..."``.
    iterations : int
        SCP iterations (accepted QP solutions).
    history, durations : tuple of float
        The objective, and the traversal time [s], after each iteration.
    refinements : int
        Refinement rounds (dense check found an excess between the sample points).
    sample_points, grid_points : int
        Sample points where the rows were imposed at the end; grid nodes.
    solve_time, qp_time : float
        Wall time [s] of the SCP and of its QP solves.
    worst_ratio_before_scaling : float
        Worst limit ratio of the last dense check, before the uniform slow-down.
    scaled_by : float
        The uniform slow-down's factor on ``udot`` (1: none).
    lowered_by : float
        The local slow-down's factor on the duration (1: none; :mod:`jointtime.scp.slowdown`),
        applied before the uniform one.
    phases : tuple of str
        The objective of each iteration (``"paper"`` while eq. (28) warms up).
    timings : dict
        Wall time [s] per step (rows, objective, qp, check) and counters.
    """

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
    lowered_by: float = 1.0
    phases: tuple[str, ...] = ()
    timings: dict = field(default_factory=dict)


class Boundary(NamedTuple):
    """Boundary states of the path parameter: speed ``udot`` [1/s] and acceleration
    ``uddot`` [1/s^2] at the start and the end (in the path's units unless noted)."""

    sd0: float
    sdd0: float
    sdf: float
    sddf: float

    def per_length(self, length: float) -> "Boundary":
        """The states for ``u / length`` (the unit path): ``udot`` and ``uddot`` both divide."""
        return Boundary(*(b / length for b in self))

    @property
    def moving(self) -> np.ndarray:
        """Whether each end (start, end) moves."""
        return np.array([self.sd0 > 0, self.sdf > 0])


class Solution(NamedTuple):
    """What :func:`jointtime.scp.solve` returns."""

    profile: object  # the time law (ExponentialProfile) in the path's parameter
    info: ScpInfo
    samples: dict  # the dense checks' cache (jointtime.dense.SampleCache), for retime's gate
