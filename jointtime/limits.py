"""Per-joint kinematic limits, and limits on frames of the arm (:mod:`jointtime.frames`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InfeasibleError, InvalidInputError
from .frames import FrameLimit

#: [rad] A path may exceed a position limit by this much (rounding of the spline's
#: evaluation) before :meth:`Limits.check_positions` calls it outside.
POSITION_TOL = 1e-9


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


def _as_frames(value) -> tuple:
    """Validate ``frames``: a sequence of :class:`FrameLimit` (each validated by itself)."""
    if isinstance(value, FrameLimit):
        return (value,)
    try:
        items = tuple(value or ())
    except TypeError:
        raise InvalidInputError(f"frames must be a sequence of FrameLimit, got {type(value).__name__}") from None
    for i, f in enumerate(items):
        if not isinstance(f, FrameLimit):
            raise InvalidInputError(f"frames[{i}] must be a FrameLimit, got {type(f).__name__}")
    return items


def _as_range(value, dof: int) -> tuple[np.ndarray, np.ndarray]:
    """Validate a position range ``(lower, upper)``: shape (dof,) each, no NaN, lower <= upper."""
    try:
        lower, upper = value
        lo, hi = np.array(lower, dtype=float), np.array(upper, dtype=float)
    except (TypeError, ValueError) as e:
        raise InvalidInputError(f"position limits must be a pair (lower, upper) of arrays, got {value!r}") from e
    for name, b in (("lower", lo), ("upper", hi)):
        if b.shape != (dof,):
            raise InvalidInputError(f"position limits: {name} has shape {b.shape}, expected ({dof},)")
        bad = np.flatnonzero(np.isnan(b))
        if bad.size:
            raise InvalidInputError(f"joint {bad[0]}: {name} position limit is NaN")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        j = bad[0]
        raise InvalidInputError(f"joint {j}: lower position limit {lo[j]} is above the upper {hi[j]}")
    lo.setflags(write=False)
    hi.setflags(write=False)
    return lo, hi


@dataclass(frozen=True)
class Limits:
    """Per-joint bounds: ``|qdot_j| <= velocity[j]``, ``|qddot_j| <= acceleration[j]``, optionally torque.

    Parameters
    ----------
    velocity : array_like, shape (dof,)
        Joint speed limits [rad/s] (or [m/s] for prismatic joints).
    acceleration : array_like, shape (dof,)
        Joint acceleration limits [rad/s^2].
    jerk : array_like, shape (dof,), optional
        Joint jerk limits [rad/s^3], enforced by the ``"continuous"`` method (the
        other methods cannot hold them and refuse limits that carry them).
    torque : array_like, shape (dof,), optional
        Joint torque limits ``|tau_j| <= torque[j]`` [N m], with ``tau`` from the
        rigid-body dynamics of ``model`` (gravity included).
    model : pinocchio.Model, optional
        Required with ``torque`` and ``frames``; its ``nv`` must equal the dof.
    position : (lower, upper), optional
        Joint position range [rad], shape (dof,) each, ``lower <= upper``;
        ``-np.inf`` / ``np.inf`` for an open side.  :func:`jointtime.retime`
        refuses a path that leaves it (:meth:`check_positions`), since no time
        law can bring it back: build the path inside (``JointPath.from_waypoints(W,
        position_limits=...)``).

    ``np.inf`` means "unbounded" for that joint; every bound must be > 0 and
    not NaN.  At least one velocity, acceleration or torque bound must be
    finite, otherwise there is nothing to optimise against (the motion would
    take zero time).  :attr:`constraints` are the limit objects the solver
    uses (:mod:`jointtime.constraints`); :func:`jointtime.retime` also accepts
    a sequence of such objects directly.
    """

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray | None = None
    torque: np.ndarray | None = None
    model: object = None
    position: tuple | None = None
    frames: tuple = ()

    def __post_init__(self) -> None:
        v = _as_bound("velocity", self.velocity, None)
        a = _as_bound("acceleration", self.acceleration, v.size)
        object.__setattr__(self, "velocity", v)
        object.__setattr__(self, "acceleration", a)
        if self.jerk is not None:
            object.__setattr__(self, "jerk", _as_bound("jerk", self.jerk, v.size))
        if self.torque is not None:
            object.__setattr__(self, "torque", _as_bound("torque", self.torque, v.size))
            if self.model is None:
                raise InvalidInputError("torque limits need the arm's model: Limits(..., torque=..., model=...)")
        frames = _as_frames(self.frames)
        object.__setattr__(self, "frames", frames)
        if frames and self.model is None:
            raise InvalidInputError(
                f"frame limits ({', '.join(repr(f.frame) for f in frames)}) need the arm's model: "
                "Limits(..., frames=[...], model=robot.model)")
        if self.model is not None:
            if self.torque is None and not frames:
                raise InvalidInputError("a model was given without torque limits or frames (it is only "
                                        "used for those)")
            nv = getattr(self.model, "nv", None)
            if nv is None or not hasattr(self.model, "createData"):
                raise InvalidInputError(f"model must be a pinocchio.Model, got {type(self.model).__name__}")
            if nv != v.size:
                raise InvalidInputError(f"model has nv = {nv} joints but the limits have {v.size}")
            for f in frames:
                if not self.model.existFrame(f.frame):
                    raise InvalidInputError(
                        f"frame {f.frame!r} is not a frame of the model {self.model.name!r} (frames "
                        f"include {', '.join(repr(x.name) for x in list(self.model.frames)[-6:])})")
        if self.position is not None:
            object.__setattr__(self, "position", _as_range(self.position, v.size))
        bounded = [v, a] + ([self.torque] if self.torque is not None else [])
        if not any(np.isfinite(b).any() for b in bounded):
            kinds = "velocity, acceleration and torque" if self.torque is not None else "velocity and acceleration"
            raise InvalidInputError(f"all {kinds} limits are infinite: the motion would take zero time")

    @property
    def dof(self) -> int:
        return int(self.velocity.size)

    @property
    def constraints(self) -> tuple:
        """The limit objects, one per kind (velocity, acceleration, jerk and torque if given), then
        those of :attr:`frames` (built anew at each call: each holds its own Pinocchio data)."""
        from .constraints import JointAcceleration, JointJerk, JointTorque, JointVelocity

        out = [JointVelocity(self.velocity), JointAcceleration(self.acceleration)]
        if self.jerk is not None and np.isfinite(self.jerk).any():
            out.append(JointJerk(self.jerk))
        if self.torque is not None:
            out.append(JointTorque(self.torque, self.model))
        for f in self.frames:
            out.extend(f.constraints(self.model))
        return tuple(out)

    def scaled(self, velocity: float = 1.0, acceleration: float = 1.0, torque: float = 1.0,
               jerk: float = 1.0) -> "Limits":
        """Return limits with velocity, acceleration (and torque, jerk) multiplied by the given factors
        (frame limits unchanged)."""
        tau = None if self.torque is None else self.torque * torque
        jk = None if self.jerk is None else self.jerk * jerk
        return Limits(self.velocity * velocity, self.acceleration * acceleration, jk, tau, self.model,
                      self.position, self.frames)

    def without_jerk(self) -> "Limits":
        """The same limits without jerk (for the methods that cannot hold it)."""
        return Limits(self.velocity, self.acceleration, None, self.torque, self.model, self.position,
                      self.frames)

    def without_frames(self) -> "Limits":
        """The same limits without :attr:`frames` (the model kept only for torque)."""
        return Limits(self.velocity, self.acceleration, self.jerk, self.torque,
                      self.model if self.torque is not None else None, self.position)

    def check_positions(self, path) -> None:
        """Raise :class:`InfeasibleError` if ``path`` leaves :attr:`position` anywhere.

        The path's own extremes per joint (:meth:`jointtime.JointPath.position_extremes`:
        exact for the spline paths, from their critical points) are compared with
        the range, ``POSITION_TOL`` allowed for rounding; the message names the
        joint, the ``u`` and the excess.  Nothing to check without ``position``.
        A path inside the range by its enclosures (:meth:`jointtime.JointPath.position_enclosure`,
        then :meth:`jointtime.JointPath.piece_enclosure`) passes without its extremes.
        """
        if self.position is None:
            return
        lo, hi = self.position
        for name in ("position_enclosure", "piece_enclosure"):  # the cheaper first
            enclosure = getattr(path, name, None)
            if enclosure is not None:
                cmin, cmax = enclosure()
                if np.all(cmin >= lo) and np.all(cmax <= hi):
                    return
        (qmin, umin), (qmax, umax) = path.position_extremes()
        over, under = qmax - hi, lo - qmin
        j = int(np.argmax(np.maximum(over, under)))
        if max(over[j], under[j]) > POSITION_TOL:
            side, u, q, b = (("upper", umax[j], qmax[j], hi[j]) if over[j] >= under[j]
                             else ("lower", umin[j], qmin[j], lo[j]))
            raise InfeasibleError(
                f"the path leaves joint {j}'s position range at u = {u:.6g}: q = {q:.6g} is beyond its "
                f"{side} limit {b:.6g} by {abs(q - b):.3g} rad; no timing can fix that (build the path "
                "with JointPath.from_waypoints(W, position_limits=...) to stay inside)")
