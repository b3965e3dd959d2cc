"""Arm models from example-robot-data with per-robot limits from ``robots/NAME.toml``.

The URDFs come from the ``example-robot-data`` package (its files only; the
Python loaders are not needed): the model is built with
``pinocchio.buildModelFromUrdf`` and reduced to the arm joints.
"""

from __future__ import annotations

import importlib.metadata
import importlib.resources
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InvalidInputError
from .limits import Limits


@dataclass(frozen=True)
class Robot:
    """An arm: Pinocchio model of the arm joints and their limits.

    ``limits`` are the kinematic ones (velocity from the URDF, acceleration from
    ``robots/NAME.toml``); ``effort`` the URDF's torque limits, for
    ``Limits(..., torque=s * robot.effort, model=robot.model)``.
    """

    name: str
    model: object  # pinocchio.Model
    limits: Limits
    joint_names: tuple[str, ...]
    lower: np.ndarray  # position limits [rad]
    upper: np.ndarray
    sources: dict
    effort: np.ndarray | None = None  # URDF effort (torque) limits [N m]
    jerk: np.ndarray | None = None  # jerk limits [rad/s^3] where robots/NAME.toml has a source

    @property
    def controller_limits(self) -> Limits:
        """``limits`` plus the jerk limits the robot's controller checks (``jerk``), if known.

        Only the ``"continuous"`` method can hold jerk; ``limits`` stays jerk-free so
        that every method accepts it.
        """
        return self.limits if self.jerk is None else Limits(self.limits.velocity, self.limits.acceleration,
                                                             jerk=self.jerk, position=self.limits.position)

    @property
    def dof(self) -> int:
        return int(self.model.nv)

    def random_waypoints(self, n: int, rng: np.random.Generator, margin: float = 0.05,
                         spline_inside: bool = True) -> np.ndarray:
        """``n`` random configurations inside the joint ranges (shrunk by ``margin``, capped to +-pi).

        With ``spline_inside`` (default) and ``n >= 2``, the whole set is redrawn
        until the default path through it (:meth:`JointPath.from_waypoints`, which
        can bulge by more than a radian) stays inside the URDF ranges too, so that
        it can be retimed with :attr:`limits`, which carry them.  A first draw that
        is inside is returned as it is (the same numbers as without the check).
        """
        from .path import JointPath

        lo = np.maximum(self.lower, -np.pi)
        hi = np.minimum(self.upper, np.pi)
        pad = margin * (hi - lo)
        for _ in range(1000):
            W = rng.uniform(lo + pad, hi - pad, size=(n, self.dof))
            if not spline_inside or n < 2:
                return W
            (qmin, _), (qmax, _) = JointPath.from_waypoints(W).position_extremes()
            if (qmin >= self.lower).all() and (qmax <= self.upper).all():
                return W
        raise InvalidInputError(f"no {n} random waypoints in 1000 draws have a default spline inside the ranges")

    def random_polyline(self, n: int, rng: np.random.Generator, step: tuple[float, float] = (0.3, 1.0),
                        margin: float = 0.05) -> np.ndarray:
        """``n`` waypoints of a random walk inside the joint ranges, like a sampling planner's output.

        The first is drawn as in :meth:`random_waypoints`; each next one is a step
        of uniform length in ``step`` [rad] (Euclidean, joint space) in a uniform
        random direction, redrawn until it lands inside the ranges shrunk by
        ``margin``.  Raises :class:`InvalidInputError` if 1000 draws in a row miss.
        """
        lo = np.maximum(self.lower, -np.pi)
        hi = np.minimum(self.upper, np.pi)
        pad = margin * (hi - lo)
        lo, hi = lo + pad, hi - pad
        W = [rng.uniform(lo, hi)]
        while len(W) < n:
            for _ in range(1000):
                d = rng.normal(size=self.dof)
                q = W[-1] + rng.uniform(*step) * d / np.linalg.norm(d)
                if (q >= lo).all() and (q <= hi).all():
                    break
            else:
                raise InvalidInputError(f"no step of {step} rad from {W[-1]} stays inside the joint ranges")
            W.append(q)
        return np.array(W)


def _robot_files() -> dict[str, Path]:
    """``robots/*.toml``: installed as the package ``jointtime.robot_data``, or the
    source tree's ``robots/`` when jointtime is imported from a checkout."""
    try:
        root = Path(str(importlib.resources.files("jointtime.robot_data")))
    except ModuleNotFoundError:
        root = Path(__file__).resolve().parent.parent / "robots"
    return {p.stem: p for p in sorted(root.glob("*.toml"))}


def robot_names() -> list[str]:
    """Names accepted by :func:`load_robot`."""
    return sorted(_robot_files())


def _urdf_root() -> Path:
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))


def load_robot(name: str) -> Robot:
    """Load an arm by name (see :func:`robot_names`), e.g. ``"panda"``."""
    import pinocchio as pin

    files = _robot_files()
    if name not in files:
        raise InvalidInputError(f"unknown robot {name!r}; available: {', '.join(sorted(files))}")
    spec = tomllib.loads(files[name].read_text())
    urdf = _urdf_root() / spec["urdf"]
    if not urdf.exists():
        raise InvalidInputError(f"robot {name!r}: URDF {urdf} not found (is example-robot-data installed?)")
    model = pin.buildModelFromUrdf(str(urdf))
    locked = [model.getJointId(j) for j in spec.get("locked_joints", [])]
    if locked:
        model = pin.buildReducedModel(model, locked, pin.neutral(model))
    if model.nq != model.nv:
        raise InvalidInputError(f"robot {name!r}: continuous joints (nq != nv) are not supported")
    acc = np.array(spec["acceleration"]["values"], dtype=float)
    if acc.size != model.nv:
        raise InvalidInputError(f"robots/{name}.toml lists {acc.size} accelerations for {model.nv} joints")
    lower = np.array(model.lowerPositionLimit, dtype=float)
    upper = np.array(model.upperPositionLimit, dtype=float)
    # the URDF's position range too: retime refuses paths that leave it
    limits = Limits(np.array(model.velocityLimit, dtype=float), acc, position=(lower, upper))
    sources = {k: spec[k]["source"] for k in ("velocity", "acceleration", "jerk") if k in spec}
    jerk = np.array(spec["jerk"]["values"], dtype=float) if "jerk" in spec else None
    if jerk is not None:
        sources["jerk_values"] = jerk.tolist()
    return Robot(
        name=name,
        model=model,
        limits=limits,
        joint_names=tuple(model.names[1:]),
        lower=lower,
        upper=upper,
        sources=sources,
        effort=np.array(model.effortLimit, dtype=float),
        jerk=jerk,
    )
