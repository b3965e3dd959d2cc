"""Per-joint kinematic limits."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InvalidInputError


def _as_bound(name: str, value, dof: int | None) -> np.ndarray:
    """Validate one limit vector: finite-or-inf, strictly positive, shape (dof,)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise InvalidInputError(f"{name} limits must be numbers, got {value!r}") from e
    if arr.ndim != 1 or arr.size == 0:
        raise InvalidInputError(f"{name} limits must be a non-empty 1-D array, got shape {arr.shape}")
    if dof is not None and arr.size != dof:
        raise InvalidInputError(f"{name} limits have {arr.size} entries, expected {dof} (one per joint)")
    for j, x in enumerate(arr):
        if np.isnan(x):
            raise InvalidInputError(f"joint {j}: {name} limit is NaN")
        if x <= 0.0:
            raise InvalidInputError(f"joint {j}: {name} limit {float(x)} must be positive")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Limits:
    """Symmetric per-joint bounds ``|qdot_j| <= velocity[j]``, ``|qddot_j| <= acceleration[j]``.

    Parameters
    ----------
    velocity : array_like, shape (dof,)
        Joint speed limits [rad/s] (or [m/s] for prismatic joints).
    acceleration : array_like, shape (dof,)
        Joint acceleration limits [rad/s^2].
    jerk : array_like, shape (dof,), optional
        Joint jerk limits [rad/s^3].  Stored and validated; :func:`jointtime.retime`
        does not enforce jerk yet and refuses limits that carry it rather than
        silently ignoring them.

    ``np.inf`` means "unbounded" for that joint; every bound must be > 0 and
    not NaN.  At least one velocity or acceleration bound must be finite,
    otherwise there is nothing to optimise against (the motion would take zero
    time).
    """

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray | None = None

    def __post_init__(self) -> None:
        v = _as_bound("velocity", self.velocity, None)
        a = _as_bound("acceleration", self.acceleration, v.size)
        object.__setattr__(self, "velocity", v)
        object.__setattr__(self, "acceleration", a)
        if self.jerk is not None:
            object.__setattr__(self, "jerk", _as_bound("jerk", self.jerk, v.size))
        if not (np.isfinite(v).any() or np.isfinite(a).any()):
            raise InvalidInputError(
                "all velocity and acceleration limits are infinite: the motion would take zero time"
            )

    @property
    def dof(self) -> int:
        return int(self.velocity.size)

    def scaled(self, velocity: float = 1.0, acceleration: float = 1.0) -> "Limits":
        """Return limits with velocity and acceleration multiplied by the given factors."""
        return Limits(self.velocity * velocity, self.acceleration * acceleration, self.jerk)
