"""Limits on a frame of the arm (the tool): its speed and acceleration along the path.

A frame ``F`` of a Pinocchio model (the hand, the tool centre point) moves with
the joints.  Along a path ``q(u)`` followed at path speed ``udot`` and path
acceleration ``uddot`` (derivation in ``docs/frames.md``):

- its spatial velocity is ``V = J(q) qdot = (J q') udot`` (``J``: the frame
  Jacobian, world axes at the frame's origin), so the translational speed
  ``|v| = |J_v q'| udot`` and the rotational speed ``|w| = |J_w q'| udot`` are
  order-1 limits with one nonnegative coefficient each;
- the classical acceleration of its origin (the second time derivative of the
  origin's position) is ``a = (J_v q') uddot + (J_v q'' + (dJ_v/du) q') udot^2``,
  affine in ``(uddot, udot^2)``: an order-2 limit per component
  (paper eqs. 7-9 with ``a = J_v q'``, ``b = J_v q'' + (dJ_v/du) q'``).

Both vectors come from one call of Pinocchio's second-order forward kinematics
per point with ``(q, q', q'')`` in place of ``(q, qdot, qddot)``: the frame's
velocity is then ``J q'`` and its classical acceleration ``J q'' + (dJ/du) q'``
(``pin.getFrameVelocity``, ``pin.getFrameClassicalAcceleration`` with
``LOCAL_WORLD_ALIGNED``).

The norm ``|a| <= A`` is a second-order cone in ``(uddot, udot^2)``, not a
row of the paper's form.  :class:`FrameAcceleration` holds it through a
conservative polygon: at each point ``a`` lies in the plane spanned by
``J_v q'`` and ``b``, whatever ``(udot, uddot)``; in orthonormal coordinates of
that plane the disc ``|a| <= A`` contains the regular polygon with
``2 pairs`` sides inscribed in it, ``d_i . a <= A cos(pi / (2 pairs))``, and
each antipodal pair of sides is one symmetric component of the limit.  A motion
within the polygon is within the disc; the polygon costs at most a factor
``cos(pi / (2 pairs))`` of the acceleration, where the acceleration points
between two of its vertices.  :class:`FrameAxisAcceleration` bounds the three
components instead, in world axes or the frame's own.

Every object here is a limit of :mod:`jointtime.constraints` (``name``,
``order``, ``coefficients``, ``toppra_constraint``), so the SCP's rows, the
dense check, the refinement and the final gate hold it like a joint limit.
Users state them with :class:`FrameLimit` in :class:`jointtime.Limits`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .constraints import Coefficients
from .errors import InvalidInputError
from .kinematics import JointCoordinates

#: Antipodal pairs of sides of :class:`FrameAcceleration`'s polygon (32 sides): it keeps
#: ``cos(pi / 32) = 0.99518`` of the disc's radius in every direction.
POLYGON_PAIRS = 16

#: Path speed coefficient [m] below which a frame is taken as not translating (its
#: direction of motion is then undefined and the polygon's plane is spanned by ``b`` alone).
_TINY = 1e-14


def _row(values, P: int) -> np.ndarray:
    """One read-only row broadcast over ``P`` points (what the joint limits' boxes are: the
    dense check and the row builder treat such bounds once per component)."""
    r = np.asarray(values, dtype=float).reshape(1, -1)
    return np.broadcast_to(r, (P, r.shape[1]))


def _box(bound, P: int) -> tuple[np.ndarray, np.ndarray]:
    b = np.atleast_1d(np.asarray(bound, dtype=float))
    return _row(-b, P), _row(b, P)


def _zeros(P: int, m: int) -> np.ndarray:
    return np.broadcast_to(np.zeros((1, 1)), (P, m))


class FrameKinematics:
    """A frame's velocity and classical acceleration along a path, per path parameter.

    Evaluates, at points ``u`` of a path ``q(u)``, the frame's spatial velocity
    ``J q'`` and the classical acceleration of its origin ``J q'' + (dJ/du) q'``
    (world axes, at the frame's origin: ``LOCAL_WORLD_ALIGNED``), and the frame's
    rotation.  The last evaluation is kept: the limits of one frame (speed,
    acceleration) share it when they are evaluated at one ``u`` array (the dense
    check and the SCP pass one array to every limit; it is recognised by identity).

    Parameters
    ----------
    model : pinocchio.Model
        The arm; the path's dof equals ``model.nv`` (continuous joints as angles,
        mapped by :class:`jointtime.kinematics.JointCoordinates`).
    frame : str
        Name of a frame of ``model`` (``model.existFrame``).
    """

    def __init__(self, model, frame: str):
        import pinocchio as pin

        if not model.existFrame(frame):
            raise InvalidInputError(f"frame {frame!r} is not a frame of the model {model.name!r} "
                                    f"(its last frames: {', '.join(f.name for f in model.frames[-6:])})")
        self.model, self.frame = model, frame
        self.frame_id = model.getFrameId(frame)
        self._data = model.createData()
        self._to_q = JointCoordinates(model)
        self._pin = pin
        self._last = None  # (path, u, second order, result)
        #: set by the acceleration limits sharing this object: evaluate to second order always
        self.needs_acceleration = False
        #: set by the limits in the frame's own axes: evaluate its rotation too
        self.needs_rotation = False

    def __getstate__(self):  # Pinocchio's data is rebuilt, not pickled
        return {"model": self.model, "frame": self.frame, "needs_acceleration": self.needs_acceleration,
                "needs_rotation": self.needs_rotation}

    def __setstate__(self, state):
        self.__init__(state["model"], state["frame"])
        self.needs_acceleration = state["needs_acceleration"]
        self.needs_rotation = state["needs_rotation"]

    def __call__(self, path, u: np.ndarray, second_order: bool = True):
        """``(V, A, R)`` at the points ``u``: the frame's velocity per unit path speed
        ``J q'`` (P, 6) [m, rad per unit of ``u``], linear part first; its classical
        acceleration at ``udot = 1, uddot = 0``, ``J q'' + (dJ/du) q'`` (P, 6) (None
        without ``second_order``); its rotation ``R`` (P, 3, 3), world from frame."""
        last = self._last
        if last is not None and last[0] is path and last[1] is u and (last[2] or not second_order):
            return last[3]
        pin, model, data, fid = self._pin, self.model, self._data, self.frame_id
        second_order = second_order or self.needs_acceleration
        u = np.asarray(u, dtype=float)
        q, d1 = self._to_q(path(u, 0)), path(u, 1)
        P = len(u)
        V = np.empty((P, 6))
        A = np.empty((P, 6)) if second_order else None
        R = np.empty((P, 3, 3)) if self.needs_rotation else None
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        fk, velocity, acceleration = pin.forwardKinematics, pin.getFrameVelocity, pin.getFrameClassicalAcceleration
        # Pinocchio has no batched kinematics: one pass per point
        if second_order:
            d2 = path(u, 2)
            for i in range(P):
                fk(model, data, q[i], d1[i], d2[i])
                V[i] = velocity(model, data, fid, world).vector
                A[i] = acceleration(model, data, fid, world).vector
                if R is not None:
                    R[i] = pin.updateFramePlacement(model, data, fid).rotation
        else:
            for i in range(P):
                fk(model, data, q[i], d1[i])
                V[i] = velocity(model, data, fid, world).vector
                if R is not None:
                    R[i] = pin.updateFramePlacement(model, data, fid).rotation
        out = (V, A, R)
        self._last = (path, u, second_order, out)
        return out


class _FrameLimitBase:
    """What the frame limits share: the kinematics, validation of the bound, toppra."""

    order: int
    kind: str

    def __init__(self, model, frame: str, bound, kinematics: FrameKinematics | None = None):
        self.kinematics = kinematics if kinematics is not None else FrameKinematics(model, frame)
        self.frame = frame
        self.bound = _positive_bound(f"frame {frame!r}: {self.kind} limit", bound)
        self.name = f"{frame} {self.kind}"

    def subject(self, j: int) -> str:
        """What the limit bounds, for messages (one quantity of the frame, whatever ``j``)."""
        return f"frame {self.frame!r} {self.kind}"

    @property
    def model(self):
        return self.kinematics.model

    def toppra_constraint(self):
        """The same limit as a toppra constraint (toppra's generic canonical-linear form, with
        the coefficients of :meth:`coefficients` at toppra's grid points)."""
        return _toppra_constraint(self)


def _positive_bound(what: str, value) -> np.ndarray:
    try:
        b = np.array(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise InvalidInputError(f"{what} must be a number, got {value!r}") from e
    flat = np.atleast_1d(b)
    for x in flat:
        if not x > 0:  # (NaN included)
            raise InvalidInputError(f"{what} {float(x)} must be positive (np.inf: unbounded)")
    b.setflags(write=False)
    return b


class FrameSpeed(_FrameLimitBase):
    """``|v_F| = |J_v q'| udot <= speed`` [m/s] (or ``|w_F| <= speed`` [rad/s] with ``angular``).

    Order 1 with the single coefficient ``a = |J_v q'|`` (nonnegative: ``|value| <=
    hi`` is the norm bound itself).  ``J_v``: the rows of the frame Jacobian for the
    velocity of its origin in world axes (``J_w``: for its angular velocity).

    Parameters
    ----------
    model : pinocchio.Model
        The arm's model.
    frame : str
        A frame of ``model`` (e.g. ``"panda_hand"``).
    speed : float
        The bound, > 0: [m/s] for the translational speed, [rad/s] with ``angular``.
    angular : bool
        Bound the rotational speed ``|w_F|`` instead of the translational one.
    """

    order = 1

    def __init__(self, model, frame: str, speed: float, angular: bool = False,
                 kinematics: FrameKinematics | None = None):
        self.kind = "angular speed" if angular else "speed"
        self.angular = bool(angular)
        super().__init__(model, frame, speed, kinematics)
        if self.bound.ndim:
            raise InvalidInputError(f"frame {frame!r}: {self.kind} limit must be one number")

    def coefficients(self, path, u: np.ndarray) -> Coefficients:
        V, _, _ = self.kinematics(path, u, second_order=False)
        part = V[:, 3:] if self.angular else V[:, :3]
        a = np.sqrt(np.einsum("ij,ij->i", part, part))[:, None]
        z = _zeros(len(u), 1)
        return Coefficients(a, z, z, *_box(self.bound, len(u)))


class FrameAcceleration(_FrameLimitBase):
    """``|a_F| <= acceleration`` [m/s^2], the norm of the frame origin's acceleration.

    Held through the inscribed regular polygon of ``2 pairs`` sides in the plane of
    ``J_v q'`` and ``b = J_v q'' + (dJ_v/du) q'`` (see the module docstring): with
    ``(alpha, 0)`` and ``(beta_1, beta_2)`` the coordinates of ``J_v q'`` and ``b``
    in an orthonormal basis of that plane whose first axis is along ``J_v q'``,
    component ``i`` (direction ``phi_i = pi i / pairs``) is

        ``value_i = alpha cos(phi_i) uddot + (beta_1 cos(phi_i) + beta_2 sin(phi_i)) udot^2``

    with ``|value_i| <= acceleration cos(pi / (2 pairs))``.  Every component is an
    order-2 limit of the paper's form (eqs. 7-9); the components together imply
    the norm bound at every point where they hold.

    Parameters
    ----------
    model, frame
        As :class:`FrameSpeed`.
    acceleration : float
        The bound on the norm [m/s^2], > 0.
    pairs : int
        Antipodal pairs of sides of the polygon (>= 2); its radius in the worst
        direction is ``cos(pi / (2 pairs))`` of the disc's.
    """

    order, kind = 2, "acceleration"

    def __init__(self, model, frame: str, acceleration: float, pairs: int = POLYGON_PAIRS,
                 kinematics: FrameKinematics | None = None):
        super().__init__(model, frame, acceleration, kinematics)
        self.kinematics.needs_acceleration = True
        if self.bound.ndim:
            raise InvalidInputError(f"frame {frame!r}: acceleration limit must be one number "
                                    "(per-axis bounds: FrameLimit(axis_acceleration=...))")
        if isinstance(pairs, bool) or not isinstance(pairs, (int, np.integer)) or pairs < 2:
            raise InvalidInputError(f"frame {frame!r}: polygon pairs must be an integer >= 2, got {pairs!r}")
        self.pairs = int(pairs)
        phi = np.pi * np.arange(self.pairs) / self.pairs
        self._cos, self._sin = np.cos(phi), np.sin(phi)
        #: the polygon's inradius relative to the disc's: the bound each component carries
        self.shrink = math.cos(math.pi / (2 * self.pairs))

    def coefficients(self, path, u: np.ndarray) -> Coefficients:
        V, A, _ = self.kinematics(path, u)
        return polygon_coefficients(V[:, :3], A[:, :3], self.bound * self.shrink, self._cos, self._sin)


def polygon_coefficients(a: np.ndarray, b: np.ndarray, bound: float, cos: np.ndarray,
                         sin: np.ndarray) -> Coefficients:
    """Components of ``a uddot + b udot^2`` (``a``, ``b``: shape (P, 3)) along the directions
    ``(cos_i, sin_i)`` of an orthonormal basis of the plane of ``a`` and ``b`` whose first axis
    is along ``a`` (along ``b`` where ``a`` vanishes), with ``|component| <= bound``."""
    na = np.linalg.norm(a, axis=1)
    moving = na > _TINY
    e1 = np.where(moving[:, None], a / np.where(moving, na, 1.0)[:, None], 0.0)
    b1 = np.einsum("ij,ij->i", b, e1)
    b2 = np.linalg.norm(b - b1[:, None] * e1, axis=1)  # (= |b| where a vanishes)
    P = len(a)
    return Coefficients(na[:, None] * cos[None, :], b1[:, None] * cos[None, :] + b2[:, None] * sin[None, :],
                        _zeros(P, len(cos)), *_box(np.full(len(cos), bound), P))


class FrameAxisAcceleration(_FrameLimitBase):
    """``|a_F . e_k| <= acceleration[k]`` [m/s^2] for the three axes ``e_k`` of the world or
    of the frame itself (``axes="local"``: the components ``R^T a_F``).

    Order 2, three components, ``a = E^T J_v q'``, ``b = E^T (J_v q'' + (dJ_v/du) q')``
    with ``E`` the identity (world) or the frame's rotation ``R`` (local).  This is
    the form of Drake's ``Toppra.AddFrameAccelerationLimit`` (world axes).

    Parameters
    ----------
    model, frame
        As :class:`FrameSpeed`.
    acceleration : array_like, shape (3,) or float
        Bounds per axis [m/s^2], > 0 (``np.inf``: that axis unbounded).
    axes : {"world", "local"}
        The axes the components are taken in.
    """

    order, kind = 2, "axis acceleration"

    def __init__(self, model, frame: str, acceleration, axes: str = "world",
                 kinematics: FrameKinematics | None = None):
        if np.shape(acceleration) not in ((), (3,)):
            raise InvalidInputError(f"frame {frame!r}: axis acceleration limits must be one number or "
                                    f"three (x, y, z), got shape {np.shape(acceleration)}")
        super().__init__(model, frame, acceleration, kinematics)
        self.bound = np.broadcast_to(self.bound, (3,))
        self.kinematics.needs_rotation |= axes == "local"
        self.kinematics.needs_acceleration = True
        if axes not in ("world", "local"):
            raise InvalidInputError(f"frame {frame!r}: axes must be 'world' or 'local', got {axes!r}")
        self.axes = axes

    def subject(self, j: int) -> str:
        """The axis component ``j`` bounds: ``"frame 'panda_hand' acceleration along world x"``."""
        return f"frame {self.frame!r} acceleration along {self.axes} {'xyz'[j]}"

    def coefficients(self, path, u: np.ndarray) -> Coefficients:
        V, A, R = self.kinematics(path, u)
        a, b = V[:, :3], A[:, :3]
        if self.axes == "local":
            a, b = np.einsum("pji,pj->pi", R, a), np.einsum("pji,pj->pi", R, b)
        return Coefficients(a, b, _zeros(len(u), 3), *_box(self.bound, len(u)))


def _toppra_constraint(limit):
    """``limit`` (order 1 or 2) as a toppra ``LinearConstraint``.

    Order 1 with nonnegative ``a`` (the speeds): toppra's bound on ``x = udot^2``,
    ``x <= min_j (hi_j / a_j)^2`` at each grid point, as toppra's own joint velocity
    constraint gives it.  Order 2: the canonical form ``a uddot + b x + c = w``,
    ``[I; -I] w <= [hi; -lo]``, interpolation discretisation (as the joint acceleration
    constraint of :mod:`jointtime.constraints`).
    """
    from toppra.constraint import DiscretizationType, LinearConstraint, canlinear_colloc_to_interpolate

    class _Constraint(LinearConstraint):
        def __init__(self):
            super().__init__()
            self.dof = limit.model.nv
            if limit.order == 2:
                self.set_discretization_type(DiscretizationType.Interpolation)
            self._format_string = f"    jointtime limit {limit.name!r} (order {limit.order})\n"

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            s = np.asarray(gridpoints, dtype=float)
            cf = limit.coefficients(path, s)
            if limit.order == 1:
                with np.errstate(divide="ignore"):
                    top = np.where(cf.a > _TINY, cf.hi / np.maximum(cf.a, _TINY), np.inf).min(axis=1) ** 2
                xbound = np.c_[np.zeros(len(s)), np.minimum(top, 1e16)]
                return None, None, None, None, None, None, xbound
            m = cf.a.shape[1]
            F = np.vstack((np.eye(m), -np.eye(m)))
            g = np.hstack((cf.hi, -cf.lo))
            keep = np.isfinite(g).all(axis=0)  # (an unbounded side is no row)
            F, g = np.broadcast_to(F[keep], (len(s),) + F[keep].shape), np.ascontiguousarray(g[:, keep])
            return canlinear_colloc_to_interpolate(np.array(cf.a), np.array(cf.b), np.array(cf.c),
                                                   np.array(F), g, None, None, s)

    if limit.order not in (1, 2):
        raise InvalidInputError(f"method 'toppra' cannot express {limit.name!r} (order {limit.order})")
    return _Constraint()


@dataclass(frozen=True)
class FrameLimit:
    """Bounds on one frame of the arm's model, for :class:`jointtime.Limits` (``frames=[...]``).

    Parameters
    ----------
    frame : str
        Name of a frame of the model (``"panda_hand"``, ``"tool0"``; a URDF link or
        joint name).
    speed : float, optional
        Translational speed of the frame's origin ``|v|`` [m/s] (:class:`FrameSpeed`).
    angular_speed : float, optional
        Rotational speed ``|w|`` [rad/s].
    acceleration : float, optional
        Norm of the origin's acceleration ``|a|`` [m/s^2], held through an inscribed
        polygon (:class:`FrameAcceleration`, :data:`POLYGON_PAIRS`).
    axis_acceleration : float or array_like, shape (3,), optional
        Bounds per axis ``|a . e_k|`` [m/s^2] (:class:`FrameAxisAcceleration`), in
        ``axes``.
    axes : {"world", "local"}
        Axes of ``axis_acceleration``: the world's or the frame's own.

    Every bound must be > 0 (``np.inf``: unbounded); at least one must be given.
    """

    frame: str
    speed: float | None = None
    angular_speed: float | None = None
    acceleration: float | None = None
    axis_acceleration: object = None
    axes: str = "world"

    def __post_init__(self):
        if not isinstance(self.frame, str) or not self.frame:
            raise InvalidInputError(f"FrameLimit: frame must be a frame name (str), got {self.frame!r}")
        given = {k: getattr(self, k) for k in ("speed", "angular_speed", "acceleration", "axis_acceleration")
                 if getattr(self, k) is not None}
        if not given:
            raise InvalidInputError(f"FrameLimit({self.frame!r}) has no bound: give speed, angular_speed, "
                                    "acceleration or axis_acceleration")
        for k, v in given.items():
            b = _positive_bound(f"frame {self.frame!r}: {k.replace('_', ' ')} limit", v)
            if k != "axis_acceleration" and b.ndim:
                raise InvalidInputError(f"frame {self.frame!r}: {k.replace('_', ' ')} limit must be one number")
            if k == "axis_acceleration" and b.ndim and b.shape != (3,):
                raise InvalidInputError(f"frame {self.frame!r}: axis acceleration limits must be one number "
                                        f"or three (x, y, z), got shape {b.shape}")
        if self.axes not in ("world", "local"):
            raise InvalidInputError(f"frame {self.frame!r}: axes must be 'world' or 'local', got {self.axes!r}")

    def constraints(self, model) -> tuple:
        """The limit objects of this frame's bounds on ``model`` (one kinematics shared)."""
        kin = FrameKinematics(model, self.frame)
        out = []
        if self.speed is not None:
            out.append(FrameSpeed(model, self.frame, self.speed, kinematics=kin))
        if self.angular_speed is not None:
            out.append(FrameSpeed(model, self.frame, self.angular_speed, angular=True, kinematics=kin))
        if self.acceleration is not None:
            out.append(FrameAcceleration(model, self.frame, self.acceleration, kinematics=kin))
        if self.axis_acceleration is not None:
            out.append(FrameAxisAcceleration(model, self.frame, self.axis_acceleration, self.axes, kinematics=kin))
        return tuple(out)

    @classmethod
    def from_pilz(cls, source, frame: str) -> "FrameLimit":
        """The bounds of a MoveIt Pilz ``cartesian_limits.yaml`` on ``frame``.

        ``max_trans_vel`` [m/s] becomes ``speed``, ``max_rot_vel`` [rad/s]
        ``angular_speed``, and the smaller of ``max_trans_acc`` and ``|max_trans_dec|``
        [m/s^2] ``acceleration``: Pilz bounds the acceleration along its straight
        Cartesian segments, speeding up and slowing down apart; on a joint path the
        tool's acceleration has no single direction of travel, so the norm takes the
        stricter of the two.

        Parameters
        ----------
        source : str or os.PathLike
            The file's path, or its text (a string with a newline).
        frame : str
            The frame the limits apply to (Pilz applies them to its planning link).
        """
        import os

        import yaml

        if isinstance(source, os.PathLike) or (isinstance(source, str) and "\n" not in source):
            try:
                with open(source, encoding="utf-8") as f:
                    text = f.read()
            except OSError as e:
                raise InvalidInputError(f"cannot read Pilz cartesian limits {str(source)!r}: {e}") from None
        else:
            text = source
        try:
            doc = yaml.safe_load(text)
        except yaml.YAMLError as e:
            raise InvalidInputError(f"Pilz cartesian limits are not valid YAML: {e}") from None
        if isinstance(doc, dict) and isinstance(doc.get("cartesian_limits"), dict):
            doc = doc["cartesian_limits"]
        keys = ("max_trans_vel", "max_trans_acc", "max_trans_dec", "max_rot_vel")
        if not isinstance(doc, dict) or not any(k in doc for k in keys):
            raise InvalidInputError(f"Pilz cartesian limits: expected a 'cartesian_limits' mapping with "
                                    f"{', '.join(keys)}; got {doc!r}")
        vals = _numbers("Pilz cartesian limits", doc, keys)
        acc = [abs(vals[k]) if k == "max_trans_dec" else vals[k] for k in ("max_trans_acc", "max_trans_dec")
               if k in vals]
        for k in ("max_trans_vel", "max_rot_vel", "max_trans_acc"):
            if k in vals and not vals[k] > 0:
                raise InvalidInputError(f"Pilz cartesian limits: {k} {vals[k]} must be positive")
        if "max_trans_dec" in vals and vals["max_trans_dec"] == 0:
            raise InvalidInputError("Pilz cartesian limits: max_trans_dec 0.0 must be nonzero")
        return cls(frame, speed=vals.get("max_trans_vel"), angular_speed=vals.get("max_rot_vel"),
                   acceleration=min(acc) if acc else None)

    @classmethod
    def from_cartesian(cls, table, frame: str) -> "FrameLimit":
        """The bounds of a controller's Cartesian limits table on ``frame`` (the layout of
        libfranka's ``rate_limiting.h`` constants: ``max_trans_vel`` [m/s], ``max_trans_acc``
        [m/s^2], ``max_trans_jerk`` [m/s^3], ``max_rot_vel`` [rad/s], ``max_rot_acc``
        [rad/s^2], ``max_rot_jerk`` [rad/s^3]; e.g. the ``[cartesian]`` table of a robot's
        TOML file, as a dict).

        ``max_trans_vel`` becomes ``speed``, ``max_rot_vel`` ``angular_speed`` and
        ``max_trans_acc`` ``acceleration`` (libfranka bounds the norms of the translational
        and rotational parts of the end effector's twist and its derivatives).  The
        rotational acceleration and the two jerks have no :class:`FrameLimit` bound and are
        not held; a key outside these six is refused (a misspelt bound would otherwise be
        dropped silently).

        Parameters
        ----------
        table : mapping
            The limits, numbers > 0.
        frame : str
            The frame they apply to (libfranka's end effector ``O_T_EE``: with the Franka
            Hand's default ``F_T_EE``, the Panda model's ``panda_hand_tcp``).
        """
        keys = ("max_trans_vel", "max_trans_acc", "max_trans_jerk", "max_rot_vel", "max_rot_acc", "max_rot_jerk")
        if not isinstance(table, dict):
            raise InvalidInputError(f"Cartesian limits must be a mapping of {', '.join(keys)}; got {table!r}")
        unknown = sorted(set(table) - set(keys))
        if unknown:
            raise InvalidInputError(f"Cartesian limits: unknown key(s) {', '.join(map(repr, unknown))} "
                                    f"(expected {', '.join(keys)})")
        vals = _numbers("Cartesian limits", table, keys)
        for k, v in vals.items():
            if not v > 0:
                raise InvalidInputError(f"Cartesian limits: {k} {v} must be positive")
        if not any(k in vals for k in ("max_trans_vel", "max_rot_vel", "max_trans_acc")):
            raise InvalidInputError("Cartesian limits: none of max_trans_vel, max_rot_vel, max_trans_acc is given "
                                    "(the others are not held)")
        return cls(frame, speed=vals.get("max_trans_vel"), angular_speed=vals.get("max_rot_vel"),
                   acceleration=vals.get("max_trans_acc"))


def _numbers(what: str, doc: dict, keys) -> dict:
    """The entries ``keys`` of ``doc`` that are present, as floats (a typed error otherwise)."""
    vals = {}
    for k in keys:
        if k in doc:
            try:
                vals[k] = float(doc[k])
            except (TypeError, ValueError, OverflowError):
                raise InvalidInputError(f"{what}: {k} must be a number, got {doc[k]!r}") from None
            if math.isnan(vals[k]):
                raise InvalidInputError(f"{what}: {k} is NaN")
    return vals
