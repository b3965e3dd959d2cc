"""Limits along the path: one protocol, one generic implementation per order in ``udot``.

Every limit an arm's controller checks is, along a fixed path ``q(u)``, a
bound on a quantity that is a polynomial in the path speed ``udot`` with
coefficients that depend on ``u`` only.  Writing ``k = uddot / udot^2 = dl/du``
(``l = log udot``, paper eq. 17):

- **order 1** (joint velocity): ``value = udot a(u) + c(u)``;
- **order 2** (joint acceleration, joint torque): ``value = udot^2 (a(u) k + b(u)) + c(u)``
  (paper eqs. 7-9; for the acceleration ``a = q'``, ``b = q''``, ``c = 0``; for
  the torque ``a = M q'``, ``b = M q'' + C(q, q') q'``, ``c = g(q)``);
- **order 3** (joint jerk): ``value = udot^3 (a (k' + 2 k^2) + 3 b k + e)`` with
  ``a = q'``, ``b = q''``, ``e = q^(3)`` and ``k' = dk/du`` (see :func:`_rows_order3`).

and the limit is ``lo(u) <= value <= hi(u)`` per component.  ``c`` is the
value at rest (gravity for torques); the path can only be followed if
``lo < c < hi`` everywhere, so in *shifted* bounds ``lo - c < 0 < hi - c``.

A limit object (:class:`JointVelocity`, :class:`JointAcceleration`,
:class:`JointJerk`, :class:`JointTorque`, or a user's own) has a ``name``, an
``order`` and ``coefficients(path, u) -> Coefficients``; everything else is
generic, one class per order (:class:`Order1`, :class:`Order2`,
:class:`Order3`, looked up once by :func:`order_of`), each with the value, the
caps of the first guess and the QP rows of its order:

- ``rows``: the QP rows at sample points.  Order 1 is exact and linear in
  log space, ``l <= log((hi - c) / a)`` (eq. 19).  Order 2 is the paper's
  difference-of-convex split: with ``g = a k + b`` (linear in the unknowns) the
  upper limit reads ``2 l + log g <= log(hi - c)`` (eqs. 23-24); the slack of
  eq. (26), linearised by eq. (29) at ``J^k`` and eliminated (the optimal
  slack is ``J = |g|``), gives one linear row per component and sign::

      +g / J^k + 2 l <= 1 + log((hi - c) / J^k)
      -g / J^k + 2 l <= 1 + log((c - lo) / J^k)          (eq. 30)

  Each is the tangent of a convex function, so any point satisfying the row
  satisfies the true limit: every QP iterate is feasible at the sample points.
- :func:`ratios` (through ``values``): the worst ``value / bound`` per point for a given ``(udot,
  uddot)``, both in true units (what :meth:`Trajectory.dense_check` reports) and
  in shifted units (which scale as ``udot^order``, what a uniform slow-down
  acts on).
- ``speed_cap`` and ``rate_cap``: for the first guess, the largest speed at
  which a limit holds with ``k = k' = 0`` and the path acceleration (order 2)
  or path jerk (order 3) it allows from rest; :func:`smallest` takes either
  over a list of limits.

The QP row types are in :mod:`jointtime.rows`, the dense check in
:mod:`jointtime.dense`; both are re-exported here.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple, Protocol, Sequence

import numpy as np

from .errors import InfeasibleError
from .rows import Points, Rows, SampleMaps, sorted_unique  # noqa: F401  (re-exported)

#: Coefficients below this are treated as "this component does not depend on udot here".
_TINY = 1e-14
#: Points per chunk where rows are built piecewise (temporaries of ~0.5 MB instead of ~10 MB).
_CHUNK = 8192


@dataclass(frozen=True)
class Coefficients:
    """A limit's polynomial in ``udot`` at ``P`` points, for ``m`` components.

    ``value = udot a + c`` (order 1) or ``udot^2 (a k + b) + c`` (order 2);
    ``lo <= value <= hi``.  All arrays have shape (P, m); ``b`` is zero for
    order 1.  ``lo`` may be ``-inf`` and ``hi`` ``+inf`` (unbounded).
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    e: np.ndarray | None = None  # order 3 only: the coefficient of udot^3 alone (q^(3) for jerk)
    #: order 2 only, shape (P, 2, m): the entries (point, sign +1 / -1, component) that no other
    #: component of the point implies at the states it admits, the ones that give QP rows
    #: (:func:`order2_binding`); None: every entry
    binds: np.ndarray | None = None

    def __len__(self) -> int:
        return self.a.shape[0]

    @staticmethod
    def concat(parts: Sequence["Coefficients"]) -> "Coefficients":
        fields = ("a", "b", "c", "lo", "hi", "e", "binds")
        return Coefficients(*(None if any(getattr(p, f) is None for p in parts)
                              else _concat([getattr(p, f) for p in parts]) for f in fields))

    # the bounds' derived quantities (shifted bounds, reciprocals, flags): see Bounds
    @cached_property
    def bounds(self) -> "Bounds":
        """``lo``, ``hi`` and ``c`` with what is derived from them alone (:class:`Bounds`),
        shared by every set of coefficients whose three are the same rows over as many points."""
        return _bounds_of(self.lo, self.hi, self.c)

    up = property(lambda self: self.bounds.up, doc="Shifted upper bound ``hi - c`` (> 0).")
    down = property(lambda self: self.bounds.down, doc="Shifted lower bound magnitude ``c - lo`` (> 0).")
    c_zero = property(lambda self: self.bounds.c_zero, doc="No value at rest (``c = 0``).")
    symmetric = property(lambda self: self.bounds.symmetric, doc="``lo = -hi``, one row (see :class:`Bounds`).")
    same_sides = property(lambda self: self.bounds.same_sides, doc="``up`` and ``down`` the same row.")
    scales = property(lambda self: self.bounds.scales, doc="The reciprocal bounds :func:`ratios` multiplies by.")

    @cached_property
    def speed_ratio(self) -> np.ndarray:
        """Order 1 with ``c = 0`` and ``lo = -hi``: ``max_j |a_j| / hi_j`` per point, so that the
        worst ratio at speed ``udot`` is ``udot`` times it (no (P, m) pass per profile: the
        dense check keeps these coefficients at its first-level samples)."""
        return row_max(np.abs(self.a) * self.scales.inv_hi)


class Bounds:
    """The bounds ``lo <= value <= hi`` of one :class:`Coefficients` and the value at rest ``c``
    (each (P, m)), with what the dense check, the ratios and the row builder derive from them
    alone, each computed on first use and kept.

    Where all three are one row broadcast over the points (the joint limits' boxes,
    ``c = 0``) these are functions of the rows and the point count alone, and one object,
    kept by :func:`_bounds_of`, serves every set of coefficients of that box at that many
    points: the SCP's after each refinement, every dense check's samples, the slices of
    them.  Derived rows stay one row broadcast over the points.
    """

    def __init__(self, lo: np.ndarray, hi: np.ndarray, c: np.ndarray):
        self.lo, self.hi, self.c = lo, hi, c

    @cached_property
    def up(self) -> np.ndarray:
        """Shifted upper bound ``hi - c`` (> 0)."""
        return _rowwise(np.subtract, self.hi, self.c)

    @cached_property
    def down(self) -> np.ndarray:
        """Shifted lower bound magnitude ``c - lo`` (> 0)."""
        return _rowwise(np.subtract, self.c, self.lo)

    @cached_property
    def c_zero(self) -> bool:
        """No value at rest (``c = 0``): everything but gravity torque."""
        return not (self.c[:1] if _is_row(self.c) else self.c).any()

    @cached_property
    def symmetric(self) -> bool:
        """``lo = -hi``, one row broadcast over the points (the joint limits' boxes)."""
        return _is_row(self.lo) and _is_row(self.hi) and bool((self.lo[:1] == -self.hi[:1]).all())

    @cached_property
    def same_sides(self) -> bool:
        """``up`` and ``down`` are one row broadcast over the points, the same bit for bit
        (``lo = -hi`` and ``c = 0``: the joint limits' boxes)."""
        return _is_row(self.up) and _is_row(self.down) and self.up[:1].tobytes() == self.down[:1].tobytes()

    @cached_property
    def scales(self) -> "RatioScales":
        """The reciprocal bounds :func:`ratios` multiplies by."""
        inv_hi, inv_lo = _reciprocal(self.hi), _reciprocal(self.lo)
        if self.c_zero:  # up = hi, down = -lo
            return RatioScales(inv_hi, inv_lo, inv_hi, inv_lo, True)
        return RatioScales(inv_hi, inv_lo, _reciprocal(self.up), -_reciprocal(self.down), False)


def _bounds_of(lo: np.ndarray, hi: np.ndarray, c: np.ndarray) -> Bounds:
    """:class:`Bounds` of ``lo``, ``hi`` and ``c``: the kept one where all three are one row
    broadcast over the points (:func:`_box_bounds`), else a new one."""
    if _is_row(lo) and _is_row(hi) and _is_row(c) and lo.shape == hi.shape == c.shape:
        return _box_bounds(len(lo), _row_key(lo), _row_key(hi), _row_key(c))
    return Bounds(lo, hi, c)


@functools.lru_cache(maxsize=256)
def _box_bounds(P: int, lo: tuple, hi: tuple, c: tuple) -> Bounds:
    """The :class:`Bounds` of rows (given by :func:`_row_key`) broadcast over ``P`` points."""
    return Bounds(*(_rows_of(np.frombuffer(b, dtype=d), P) for d, b in (lo, hi, c)))


class RatioScales(NamedTuple):
    """Reciprocal bounds of one :class:`Coefficients`, so that ratios are products (one pass
    cheaper than divisions, and an infinite bound gives an exact 0)."""

    inv_hi: np.ndarray  # 1 / hi
    inv_lo: np.ndarray  # 1 / lo
    inv_up: np.ndarray  # 1 / (hi - c)
    neg_inv_down: np.ndarray  # -1 / (c - lo)
    c_zero: bool  # c = 0: the shifted bounds are the true ones


def _is_row(x: np.ndarray) -> bool:
    """``x`` is one row broadcast over the points (joint limits of :func:`_box`, :func:`_zeros`)."""
    return x.ndim == 2 and x.strides[0] == 0


def _rows_of(row: np.ndarray, P: int) -> np.ndarray:
    """The one row ``row`` (shape (m,) or (1, m)) repeated over ``P`` points: a read-only
    (P, m) view with stride 0 along the points, as ``np.broadcast_to`` makes, built
    directly (``np.broadcast_to``'s argument handling costs more than the rest of a joint
    limit's coefficients on the SCP's few hundred points)."""
    r = np.ascontiguousarray(row).reshape(-1)
    out = np.ndarray((P, r.size), r.dtype, buffer=r, strides=(0, r.itemsize))
    out.flags.writeable = False
    return out


def _concat(arrays: Sequence[np.ndarray]) -> np.ndarray:
    """``np.concatenate`` along the points, which keeps one row broadcast over them a broadcast
    (every part the same row, bit for bit): a refined 10,000-waypoint path has ~93,000 points."""
    full = [x for x in arrays if len(x)]
    if full and all(_is_row(x) and x.dtype == full[0].dtype for x in arrays) \
            and all(x[0].tobytes() == full[0][0].tobytes() for x in full):
        return _rows_of(full[0][:1], sum(len(x) for x in arrays))
    return np.concatenate(arrays)


def _rowwise(op, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``op(x, y)``, computed once per component when both are one row broadcast over the points."""
    if _is_row(x) and _is_row(y) and x.shape == y.shape:
        return _rows_of(op(x[:1], y[:1]), len(x))
    return op(x, y)


def _reciprocal(x: np.ndarray) -> np.ndarray:
    """``1 / x``, computed once per component when ``x`` is one row broadcast over the points."""
    with np.errstate(divide="ignore"):
        if _is_row(x):
            return _rows_of(1.0 / x[:1], len(x))
        return 1.0 / x


def _row_key(x: np.ndarray) -> tuple:
    """One row broadcast over the points, as a key of :func:`_box_bounds`: its type and bytes."""
    return x.dtype.str, x[:1].tobytes()


class Limit(Protocol):
    """What the SCP, the checks and the baseline need from a limit."""

    name: str  # "velocity", "acceleration", "torque", ... (used in messages and reports)
    order: int  # power of udot in the limited quantity: 1, 2 or 3

    def coefficients(self, path, u: np.ndarray) -> Coefficients: ...

    # optional, default True: whether :func:`dense_check` may keep the coefficients at its
    # samples between iterates (False: cheaper to recompute than to keep, see JointVelocity)
    # cache_coefficients: bool

    # optional: ``subject(j) -> str``, what component ``j`` bounds, for messages
    # (default ``"joint {j} {name}"``; see :func:`subject`)


def subject(limit, j: int) -> str:
    """What component ``j`` of ``limit`` bounds, as messages name it: ``"joint 3 velocity"``
    for the joint limits (one component per joint), the limit's own ``subject(j)`` where it
    has one (a frame limit: ``"frame 'panda_hand' speed"``, whose components are not joints)."""
    own = getattr(limit, "subject", None)
    return own(int(j)) if callable(own) else f"joint {int(j)} {limit.name}"


def _row_reduce(op, x: np.ndarray) -> np.ndarray:
    """``op.reduce(x, axis=1)`` of a (P, m) array with few components, as ``m - 1`` column
    operations, which numpy runs faster than a reduction along short rows (the dense check
    does this for every limit twice per check)."""
    if x.ndim != 2 or not 1 <= x.shape[1] <= 32:
        return op.reduce(x, axis=1)
    out = x[:, 0].copy()
    for j in range(1, x.shape[1]):
        op(out, x[:, j], out=out)
    return out


def row_max(x: np.ndarray) -> np.ndarray:
    """``x.max(axis=1)`` (NaN propagates), see :func:`_row_reduce`."""
    return _row_reduce(np.maximum, x)


def row_min(x: np.ndarray) -> np.ndarray:
    """``x.min(axis=1)`` (NaN propagates), see :func:`_row_reduce`."""
    return _row_reduce(np.minimum, x)


# The broadcasts below are read-only and are kept: the SCP and its checks ask for the
# same few shapes again and again, and np.broadcast_to costs more than the rest of a
# velocity limit's coefficients.

@functools.lru_cache(maxsize=64)
def _zeros(shape) -> np.ndarray:
    """A read-only (P, m) array of zeros that takes no memory (a broadcast scalar)."""
    return np.broadcast_to(np.zeros(1), shape)


@functools.lru_cache(maxsize=64)
def _box_of(bound: bytes, P: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, Bounds]:
    """``lo = -bound``, ``hi = bound``, ``c = 0`` over ``P`` points and their :class:`Bounds`."""
    b = np.frombuffer(bound, dtype=float)
    lo, hi, c = _rows_of(-b, P), _rows_of(b, P), _zeros((P, len(b)))
    return lo, hi, c, _bounds_of(lo, hi, c)


def _box(bound: np.ndarray, P: int) -> tuple[np.ndarray, np.ndarray]:
    # both one row broadcast over the points (no (P, m) arrays: the dense check of a
    # 10,000-waypoint path holds coefficients for half a million samples)
    return _box_of(np.asarray(bound, dtype=float).tobytes(), P)[:2]


def _box_coefficients(bound: np.ndarray, a: np.ndarray, b: np.ndarray | None = None,
                      e: np.ndarray | None = None) -> Coefficients:
    """A joint limit's coefficients, ``|value_j| <= bound_j`` with no value at rest, at the points
    of ``a`` (``b`` None: zeros), holding the box's :class:`Bounds` from the start: the one
    :func:`_bounds_of` would find, without looking it up for every set of points."""
    lo, hi, c, bounds = _box_of(np.asarray(bound, dtype=float).tobytes(), len(a))
    cf = Coefficients(a, c if b is None else b, c, lo, hi, e)
    cf.__dict__["bounds"] = bounds  # (the cached property's slot)
    return cf


class JointVelocity:
    """``|qdot_j| = |q'_j(u) udot| <= v_j`` [rad/s]: order 1, ``a = q'``."""

    name, order = "velocity", 1
    # path derivatives only: on long paths recomputing them at the dense check's samples is
    # cheaper than keeping them (see Limit)
    cache_coefficients = False

    def __init__(self, vmax: np.ndarray):
        self.vmax = np.asarray(vmax, dtype=float)

    def coefficients(self, path, u: np.ndarray) -> Coefficients:
        return _box_coefficients(self.vmax, path(u, 1))

    def toppra_constraint(self):
        import toppra.constraint

        return toppra.constraint.JointVelocityConstraint(np.c_[-self.vmax, self.vmax])


class JointAcceleration:
    """``|qddot_j| = |udot^2 (q'_j k + q''_j)| <= a_j`` [rad/s^2]: order 2 (eq. 2)."""

    name, order = "acceleration", 2
    cache_coefficients = False  # path derivatives only (see JointVelocity)

    def __init__(self, amax: np.ndarray):
        self.amax = np.asarray(amax, dtype=float)

    def coefficients(self, path, u: np.ndarray) -> Coefficients:
        return _box_coefficients(self.amax, path(u, 1), path(u, 2))

    def toppra_constraint(self):
        import toppra.constraint

        return toppra.constraint.JointAccelerationConstraint(
            np.c_[-self.amax, self.amax],
            discretization_scheme=toppra.constraint.DiscretizationType.Interpolation)


class JointJerk:
    """``|qdddot_j| <= j_j`` [rad/s^3]: order 3, ``qdddot = q' u^(3) + 3 q'' u' u'' + q^(3) u'^3``."""

    name, order = "jerk", 3
    cache_coefficients = False  # path derivatives only (see JointVelocity)

    def __init__(self, jmax: np.ndarray):
        self.jmax = np.asarray(jmax, dtype=float)

    def coefficients(self, path, u: np.ndarray) -> Coefficients:
        return _box_coefficients(self.jmax, path(u, 1), path(u, 2), path(u, 3))


#: The joint kinematic limits: each value is ``udot`` times a polynomial in the path's
#: derivatives, ``k`` and ``k'`` with no part at rest (``c = 0``), homogeneous of degree
#: ``order`` in ``(udot, uddot, udddot)``: 0 at rest, and ``s^order`` times its value when the
#: motion is slowed down by ``s`` (``udot -> s udot``).
JOINT_KINEMATIC = (JointVelocity, JointAcceleration, JointJerk)


def joint_kinematic(limits) -> bool:
    """Every limit is one of :data:`JOINT_KINEMATIC`."""
    return all(type(lim) in JOINT_KINEMATIC for lim in limits)


class JointTorque:
    """``|tau_j| <= tau_max_j`` [N m] with ``tau = M(q) qddot + C(q, qdot) qdot + g(q)``: order 2.

    Along the path ``qdot = q' udot`` and ``qddot = q' uddot + q'' udot^2``, so
    ``tau = udot^2 (m k + b) + g`` with ``m = M q'``, ``b = M q'' + C(q, q') q'``
    (the Coriolis term is quadratic in the velocity) and ``g`` the gravity
    torque.  All three come from Pinocchio's recursive Newton-Euler algorithm:
    ``g = rnea(q, 0, 0)``, ``m = rnea(q, 0, q') - g``, ``b = rnea(q, q', q'') - g``.

    Parameters
    ----------
    tau_max : array_like, shape (nv,)
        Torque limits [N m] (force [N] for prismatic joints), symmetric.
    model : pinocchio.Model
        The arm's model, ``nv`` equal to the path's dof; gravity as in the model.
    """

    name, order = "torque", 2

    def __init__(self, tau_max: np.ndarray, model):
        import pinocchio as pin

        from .kinematics import JointCoordinates

        self.tau_max = np.asarray(tau_max, dtype=float)
        self.model = model
        self._data = model.createData()
        self._rnea = pin.rnea
        self._to_q = JointCoordinates(model)  # joint angles to configurations (continuous joints)

    def __getstate__(self):  # Pinocchio's data is rebuilt, not pickled
        return {"tau_max": self.tau_max, "model": self.model}

    def __setstate__(self, state):
        self.__init__(state["tau_max"], state["model"])

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        return np.array(self._rnea(self.model, self._data, self._to_q(q), v, a))

    def coefficients(self, path, u: np.ndarray) -> Coefficients:
        q, d1, d2 = self._to_q(path(u, 0)), path(u, 1), path(u, 2)
        P, n = d1.shape
        g, m, b = np.empty((P, n)), np.empty((P, n)), np.empty((P, n))
        zero = np.zeros(n)
        rnea, model, data = self._rnea, self.model, self._data
        for i in range(P):  # Pinocchio has no batched RNEA; three passes per point
            g[i] = rnea(model, data, q[i], zero, zero)
            m[i] = rnea(model, data, q[i], zero, d1[i])
            b[i] = rnea(model, data, q[i], d1[i], d2[i])
        lo, hi = _box(self.tau_max, P)
        return Coefficients(m - g, b - g, g, lo, hi)

    def toppra_constraint(self):
        import toppra.constraint

        return toppra.constraint.JointTorqueConstraint(
            self.inverse_dynamics, np.c_[-self.tau_max, self.tau_max], np.zeros(len(self.tau_max)),
            discretization_scheme=toppra.constraint.DiscretizationType.Interpolation)


# ---------------------------------------------------------------- per order


class Linearisation(NamedTuple):
    """The iterate the rows are linearised around, at the sample points (each shape (P,)).

    ``l = log udot``, ``k = uddot / udot^2``, ``dk = k' = dk/du`` and ``step``, the last
    SCP step in ``k`` (the trust region of the order-3 secants).
    """

    l: np.ndarray
    k: np.ndarray
    dk: np.ndarray
    step: np.ndarray


def _cap_of(coef: np.ndarray, cf: Coefficients) -> np.ndarray:
    """``min_j bound_j / |coef_j|`` per point, with the bound on the side ``coef`` points to
    (``inf`` where no component depends on it)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        side = np.where(coef > 0, cf.up, cf.down)
        return row_min(np.where(np.abs(coef) > _TINY, side / np.abs(coef), np.inf))


def _log_cap(cap: np.ndarray) -> np.ndarray:
    """``log`` of a speed cap; ``-inf`` where the cap is not positive: a value at rest
    (``c``, e.g. gravity torque) at or beyond its bound leaves no speed admissible there
    (:func:`check_statically_feasible` names such a point)."""
    with np.errstate(divide="ignore"):
        return np.log(np.maximum(cap, 0.0))  # (NaN stays NaN)


def _rate_of(cf: Coefficients) -> np.ndarray:
    """``min_j min(up_j, down_j) / |a_j|``: the largest path acceleration (order 2) or path
    jerk (order 3) from rest, ``a`` being what that path derivative adds to each component."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return row_min(np.where(np.abs(cf.a) > _TINY, np.minimum(cf.up, cf.down) / np.abs(cf.a), np.inf))


class Order1:
    """``value = udot a + c`` (joint velocity): exact and linear in log space (eq. 19)."""

    order = 1
    state_bounded = True  # the boundary state (udot, uddot) fixes the value at an end

    @staticmethod
    def values(cf: Coefficients, sd, sdd, sddd=None) -> np.ndarray:
        return cf.a * sd[:, None]

    @staticmethod
    def speed_cap(cf: Coefficients) -> np.ndarray:
        """``log`` of the largest ``udot`` the limit allows at each point (eq. 20); +inf if none."""
        with np.errstate(divide="ignore", invalid="ignore"):
            if cf.same_sides:  # up = down: both ``up / a`` and ``down / -a`` are ``up / |a|``
                abs_a = np.abs(cf.a)
                s = np.where(abs_a > _TINY, cf.up / abs_a, np.inf)
            else:
                s = np.where(cf.a > _TINY, cf.up / cf.a, np.where(cf.a < -_TINY, cf.down / -cf.a, np.inf))
        return _log_cap(row_min(s))

    rate_cap = None  # no path derivative is bounded from rest
    binding = None  # one row per point already (the smallest cap over the components)

    @staticmethod
    def rows(pts: Points, cf: Coefficients, lin: Linearisation, slack=None) -> Rows:
        return _rows_order1(pts, cf, lin)


class Order2:
    """``value = udot^2 (a k + b) + c`` (joint acceleration, torque): eqs. (7-9), rows (30)."""

    order = 2
    state_bounded = True

    @staticmethod
    def values(cf: Coefficients, sd, sdd, sddd=None) -> np.ndarray:
        return cf.a * sdd[:, None] + cf.b * (sd**2)[:, None]

    @staticmethod
    def speed_cap(cf: Coefficients) -> np.ndarray:
        """``log udot`` at which the limit binds with ``k = 0``: ``udot^2 <= bound / |b|``
        (the curvature speed)."""
        return 0.5 * _log_cap(_cap_of(cf.b, cf))

    #: the path acceleration ``uddot`` the limit allows from rest, ``bound / |a|``
    rate_cap = staticmethod(_rate_of)

    @staticmethod
    def rows(pts: Points, cf: Coefficients, lin: Linearisation, slack=None) -> Rows:
        return _rows_order2(pts, cf, lin, slack)

    @staticmethod
    def binding(cf: Coefficients, l_speed: np.ndarray, margin: np.ndarray) -> Coefficients:
        """``cf`` with :attr:`Coefficients.binds` (:func:`order2_binding`)."""
        return dataclasses.replace(cf, binds=order2_binding(cf, l_speed, margin))


class Order3:
    """``value = udot^3 (a (k' + 2 k^2) + 3 b k + e) + c`` (joint jerk), rows :func:`_rows_order3`."""

    order = 3
    state_bounded = False  # the boundary state (udot, uddot) does not fix the jerk

    @staticmethod
    def values(cf: Coefficients, sd, sdd, sddd=None) -> np.ndarray:
        return cf.a * sddd[:, None] + 3.0 * cf.b * (sd * sdd)[:, None] + cf.e * (sd**3)[:, None]

    @staticmethod
    def speed_cap(cf: Coefficients) -> np.ndarray:
        """``log udot`` at which the limit binds with ``k = k' = 0``: the value is then
        ``udot^3 e + c`` (for joint jerk ``e = q^(3)``), so ``udot^3 <= bound / |e|``."""
        return _log_cap(_cap_of(cf.e, cf)) / 3.0

    #: the path jerk ``udddot`` the limit allows from rest, ``bound / |a|`` (``a = q'`` for joint jerk)
    rate_cap = staticmethod(_rate_of)
    binding = None  # every component's rows (their secants are not reduced)

    @staticmethod
    def rows(pts: Points, cf: Coefficients, lin: Linearisation, slack=None) -> Rows:
        return _rows_order3(pts, cf, lin)


ORDERS = {1: Order1, 2: Order2, 3: Order3}


def order_of(limit) -> type:
    """The per-order class of ``limit`` (by its ``order``: 1, 2 or 3)."""
    try:
        return ORDERS[limit.order]
    except KeyError:
        raise ValueError(f"limits of order {limit.order} are not supported") from None


def smallest(limits: Sequence[Limit], coeffs: Sequence[Coefficients], cap: str,
             orders: tuple[int, ...] = (1, 2, 3)) -> np.ndarray:
    """The smallest ``cap`` (``"speed_cap"`` or ``"rate_cap"``) over the limits of ``orders``,
    at the points of ``coeffs`` (every limit's coefficients there); +inf where none bounds it."""
    out = np.full(len(coeffs[0]), np.inf)
    for lim, cf in zip(limits, coeffs):
        fn = getattr(ORDERS[lim.order], cap) if lim.order in orders else None
        if fn is not None:
            out = np.minimum(out, fn(cf))
    return out


def values(limit_order: int, cf: Coefficients, sd: np.ndarray, sdd: np.ndarray,
           sddd: np.ndarray | None = None) -> np.ndarray:
    """The limited quantity at points with path speed ``sd``, acceleration ``sdd`` and jerk
    ``sddd`` (order 3 only), shape (P, m)."""
    v = ORDERS[limit_order].values(cf, sd, sdd, sddd)
    if not cf.c_zero:  # a value at rest (gravity torque)
        v += cf.c
    return v


def ratios(limit_order: int, cf: Coefficients, sd, sdd, shifted: bool = False, sddd=None) -> np.ndarray:
    """``value / bound`` on the side the value is on, shape (P, m); NaN/inf values give inf.

    ``shifted``: relative to the shifted bounds (``(value - c) / (hi - c)``), which
    scale exactly as ``udot^order`` under a uniform slow-down.
    """
    return _ratios_of(values(limit_order, cf, sd, sdd, sddd), cf, shifted)


def _ratios_of(v: np.ndarray, cf: Coefficients, shifted: bool) -> np.ndarray:
    """:func:`ratios` for already computed values ``v`` (the dense check needs both kinds of one ``v``).

    With ``lo < c < hi`` the ratio on the side the value is on is the larger of
    the two signed products ``v / hi`` and ``v / lo`` (shifted: ``d / up`` and
    ``-d / down``, ``d = v - c``); a finite ``v`` gives a finite product, so a
    NaN marks a non-finite value (reported as inf).
    """
    inv_hi, inv_lo, inv_up, neg_inv_down, c_zero = cf.scales
    with np.errstate(invalid="ignore", over="ignore"):
        if shifted and not c_zero:
            d = v - cf.c
            r = np.maximum(d * inv_up, d * neg_inv_down)
        elif cf.symmetric:  # lo = -hi: the larger product is |v| / hi, bit for bit
            r = np.abs(v)
            r *= inv_hi
        else:
            r = np.maximum(v * inv_hi, v * inv_lo)
        # one reduction finds a NaN or inf (a sum of finite ratios that overflows is looked at too)
        if not np.isfinite(r.sum()):
            r[np.isnan(r) | np.isinf(r)] = np.inf
    return r


def log_speed_limit(cf: Coefficients) -> np.ndarray:
    """``log`` of the largest ``udot`` an order-1 limit allows at each point (eq. 20); +inf if none."""
    return Order1.speed_cap(cf)


def speed_caps(cf: Coefficients) -> tuple[np.ndarray, np.ndarray]:
    """For an order-2 limit: ``(log udot at which it binds with k = 0, path acceleration from rest)``."""
    return Order2.speed_cap(cf), Order2.rate_cap(cf)


def jerk_speed_cap(cf: Coefficients) -> np.ndarray:
    """For an order-3 limit: ``log udot`` at which it binds with ``k = k' = 0``."""
    return Order3.speed_cap(cf)


def rows(limit_order: int, pts: Points, cf: Coefficients, lin, slack=None) -> Rows:
    """The QP rows of one limit at the points ``pts``, linearised at ``lin`` (a :class:`Linearisation`)."""
    if limit_order not in ORDERS:
        raise ValueError(f"limits of order {limit_order} are not supported")
    return ORDERS[limit_order].rows(pts, cf, Linearisation(*lin), slack)


def check_statically_feasible(limit: Limit, cf: Coefficients, u: np.ndarray, scale: float = 1.0,
                              u0: float = 0.0) -> None:
    """Raise :class:`InfeasibleError` where the value at rest (``c``, e.g. gravity) is not strictly
    inside the bounds: there no speed at all keeps the limit (``u`` reported as ``u0 + scale u``)."""
    bad = ~((cf.lo < cf.c) & (cf.c < cf.hi))
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise InfeasibleError(
            f"{subject(limit, j)} at rest {cf.c[i, j]:.6g} is outside its limits "
            f"[{cf.lo[i, j]:.6g}, {cf.hi[i, j]:.6g}] at u = {u0 + scale * u[i]:.6g}: the path "
            f"cannot be followed at any speed")



def order2_binding(cf: Coefficients, l_speed: np.ndarray, margin: np.ndarray) -> np.ndarray:
    """The entries of an order-2 limit that the point's binding components do not imply,
    shape (P, 2, m) (point, sign +1 / -1, component): those whose rows the QP needs.

    At a point, in the state ``(x_1, x_2) = (udot^2, uddot)``, the entry of sign ``s`` and
    component ``j`` reads ``s (a_j x_2 + b_j x_1) <= B_sj`` (``B`` the shifted bound; the
    point's margin scales every ``B`` alike).  Where ``a_j != 0``, with ``t = s sign(a_j)``,
    it is a bound on ``t x_2`` linear in ``x_1``::

        t x_2 <= gamma_j + delta_j x_1,   gamma_j = B_sj / |a_j|,  delta_j = -s b_j / |a_j|

    over the speeds the point admits, ``0 <= x_1 <= X = exp(2 l_speed) max(margin, 1)``
    (``l_speed``: the order-1 limits' speed cap, ``+inf`` if none; ``X`` covers any later,
    smaller margin: the entries' lines scale with the margin as ``x_1`` does).  An entry
    whose line lies on or above another's of the same ``t`` at both ends of ``[0, X]`` lies
    above it everywhere between: that one implies it at every admissible state, so its row
    (eq. 30, an inner approximation of its own limit) can stay out of the QP and the QP's
    solutions keep it, as long as they keep ``x_1 <= X``.  They do: the order-1 rows are
    among the QP's rows, and :func:`jointtime.scp.loop.solve_qp` adds any row a solution
    breaks at a point where a limit is broken.

    The entry tested against is the lowest line at ``x_1 = 0``, the binding component from
    rest (of ties the first): on the Panda's paths that leaves about a sixth of the entries
    on a curved path, a few hundredths more than a test against every other line, and one
    per sign along a straight line (``b = 0``).  Entries with ``a_j = 0`` (a bound on the
    speed alone) all stay.
    """
    P, m = cf.a.shape
    if m < 2:
        return np.ones((P, 2, m), bool)
    X_all = np.exp(2.0 * np.asarray(l_speed, dtype=float)) * np.maximum(margin, 1.0)
    parts = []
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for start in range(0, P, _CHUNK):
            ch = slice(start, start + _CHUNK)
            a, b = cf.a[ch].T, cf.b[ch].T  # (m, n): [t, component, point] below
            up = (cf.up[:1] if _is_row(cf.up) else cf.up[ch]).T
            down = (cf.down[:1] if _is_row(cf.down) else cf.down[ch]).T
            n = a.shape[1]
            positive = a > 0
            inv = 1.0 / np.abs(a)
            # t = +1 and t = -1: the entry of sign +1 is t = +1's where a > 0, t = -1's elsewhere
            gamma = np.empty((2, m, n))
            np.multiply(np.where(positive, up, down), inv, out=gamma[0])
            np.multiply(np.where(positive, down, up), inv, out=gamma[1])
            # the lines' values at X (their slopes where X is infinite: the order at infinity)
            slope = -b / a
            at_X = np.empty((2, m, n))
            X = X_all[ch]
            if np.isinf(X).any():
                at_X[0], at_X[1] = np.where(np.isinf(X), slope, gamma[0] + slope * X), \
                    np.where(np.isinf(X), -slope, gamma[1] - slope * X)
            else:
                slope *= X
                np.add(gamma[0], slope, out=at_X[0])
                np.subtract(gamma[1], slope, out=at_X[1])
            off = ~((inv < 1.0 / _TINY) & np.isfinite(at_X))  # implies nothing (gamma inf too)
            gamma[off], at_X[off] = np.inf, np.inf
            best = gamma.argmin(axis=1)  # (2, n)
            at = best * n + (np.arange(2)[:, None] * (m * n) + np.arange(n))
            implied = (gamma.min(axis=1)[:, None] <= gamma) & (at_X.ravel().take(at)[:, None] <= at_X)
            implied &= np.arange(m)[None, :, None] != best[:, None]
            keep = off | ~implied
            out = np.empty((n, 2, m), bool)
            out[:, 0] = np.where(positive, keep[0], keep[1]).T
            out[:, 1] = np.where(positive, keep[1], keep[0]).T
            parts.append(out)
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


# ---------------------------------------------------------------- QP rows, per order

def _rows_order1(pts: Points, cf: Coefficients, lin: "Linearisation") -> Rows:
    """``l <= log s + log margin`` (eq. 19), scored by the iterate's speed relative to ``s``."""
    l_max = Order1.speed_cap(cf)
    p = np.flatnonzero(np.isfinite(l_max) & pts.free)
    one = np.ones(len(p))
    with np.errstate(over="ignore"):  # a first guess far above the limit scores inf: fine
        score = np.exp(lin.l - l_max)[p]
    return Rows(p, one, 0 * one, (l_max + np.log(pts.margin) - pts.lc)[p], score)


def _rows_order2(pts: Points, cf: Coefficients, lin: "Linearisation", slack=None) -> Rows:
    """The rows of eq. (30), one per point, component and sign, scored by ``value / bound``.

    ``J^k`` is the iterate's own ``|g|`` per sign, floored at the bound at the
    speed cap (``bound / udot_cap^2``: a tangent above the fastest possible
    speed is never useful, and a tiny ``J^k`` would freeze ``g`` near zero) and
    capped at the bound at the iterate's own speed (an iterate beyond the
    limit, such as a first guess, is linearised at the speed it has).  Where
    ``k`` is pinned ``J = |g|`` makes the row exact.  ``slack`` (a scalar or one
    value per component) replaces ``|g|`` as the paper's initial ``J^0``.

    Rows come at the entries that can give one (a point whose ``l`` or ``k`` is free, a
    component that depends on ``udot``, a finite bound, ``J > 0``, and one that can bind
    before the point's other components, :attr:`Coefficients.binds`): those of sign +1
    first, then those of -1, each in the order of their points and components.  Every
    entry is computed on the (points, components) arrays as they are, the dropped ones
    too; where the two shifted bounds are the same row (:attr:`Coefficients.same_sides`:
    the joint limits' boxes) their terms are computed once for both signs.
    """
    P, m = cf.a.shape
    if slack is not None:
        slack = np.broadcast_to(np.asarray(slack, dtype=float), (2, P, m))
    sides = ((1.0, cf.up), (-1.0, cf.down))
    out = ([[], [], [], []], [[], [], [], []])  # per sign: point, beta, h and score of each chunk
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        cap_scale, speed2 = np.exp(-2.0 * lin.l), np.exp(2.0 * lin.l)
        floor_scale = np.exp(-2.0 * pts.l_cap)
        lc2 = 2.0 * pts.lc
        # in chunks of points: the (P, m) masks of a refined 10,000-waypoint path would be
        # 1 MB each; the rows' terms are computed at the entries that give one only
        for start in range(0, P, _CHUNK):
            chunk = slice(start, start + _CHUNK)
            a, b = cf.a[chunk], cf.b[chunk]
            depends = pts.free[chunk][:, None] & ((np.abs(a) + np.abs(b)) > _TINY)
            for i, (sign, side) in enumerate(sides):
                bound = side[:1] if _is_row(side) else side[chunk]  # (the joint limits: one row)
                entry = depends & np.isfinite(bound)
                if cf.binds is not None:
                    entry &= cf.binds[chunk, i]
                e = np.flatnonzero(entry)  # (point, component) entries in order
                p = e // m + start
                a_e, b_e = a.take(e), b.take(e)
                bound_e = bound.take(e % m) if len(bound) == 1 else bound.take(e)
                g = b_e + a_e * lin.k.take(p)
                g0 = b_e + a_e * pts.kc.take(p)  # g = a (K x) + g0
                bounds = bound_e * pts.margin.take(p)
                cap = bounds * cap_scale.take(p)
                floor = bounds * floor_scale.take(p)
                s_g, s_a, s_g0 = (g, a_e, g0) if sign > 0 else (-g, -a_e, -g0)
                J = np.minimum(s_g, cap) if slack is None else slack[i][chunk].take(e)
                J = np.where(pts.pinned.take(p), np.abs(g), np.maximum(J, floor))
                keep = J > 0
                if not keep.all():
                    p, J, bounds, bound_e, g, s_g, s_a, s_g0 = (x[keep] for x in (p, J, bounds, bound_e, g, s_g,
                                                                                     s_a, s_g0))
                s_value = s_g * speed2.take(p)
                for f, x in zip(out[i], (p.astype(np.int32), s_a / J,
                                         1.0 + np.log(bounds / J) - lc2.take(p) - s_g0 / J, s_value / bound_e)):
                    f.append(x)
    if P == 0:
        return Rows(np.zeros(0, np.int32), np.zeros(0, np.float32), np.zeros(0), np.zeros(0), np.zeros(0))
    fields = []
    for up, down in zip(*out):  # (field by field, each field's chunks let go once joined)
        fields.append(np.concatenate(up + down))
        up.clear(), down.clear()
    return Rows(fields[0], np.full(len(fields[0]), 2.0, np.float32), *fields[1:])


#: Largest share of the room an order-3 limit leaves for ``F`` at the iterate's speed
#: (``B_s e^(-3 l) / |a|``) that the secant's excess ``2 |a| delta^2`` may take.  The width
#: floor ``0.05 (|k| + 1)`` alone is in units of the path length: where the path speed is
#: high (a short path with moving ends) the excess can exceed the room many times, and the
#: rows then exclude every point near the iterate (``docs/decisions.md``, "Secant room").
SECANT_ROOM = 0.1

#: Share of the slack an order-3 limit leaves at the iterate (``(B_s e^(-3 l) - s F) / |a|``,
#: what ``F`` may still grow by before the limit binds) that the secant's excess
#: ``2 |a| delta^2`` may always take: a width no narrower than that keeps the iterate strictly
#: inside its own row, so the excess costs the iterate nothing while it widens the trust region
#: where the limit does not bind.  The width from the last step alone collapses after one short
#: step and then only doubles per SCP step, a crawl the convergence test can take for
#: convergence (``docs/decisions.md``, "The order-3 secant's width at the limit's slack").
SECANT_SLACK = 0.25

#: Smallest ``S^k`` of an order-3 row as a share of ``B_s e^(-3 l)``, the bound at the
#: iterate's speed (but see :data:`SLACK_LOG_SHARE`).  The row is the tangent of the concave
#: ``log S`` at ``S^k``; at the iterate's own ``|F|`` far below that bound (a joint's jerk near
#: a change of sign, or at a point far below its speed cap, where the floor at the cap's
#: bound is small too) the tangent lets ``s F`` grow only to
#: ``S^k (1 + log(B_s e^(-3 l) / S^k))`` per SCP step, a factor of the logarithm of the
#: distance to the bound, and the SCP crawls (``docs/decisions.md``, "The order-3 slack's
#: floor").  From ``S^k`` at this share the row admits ``s F`` up to
#: ``SLACK_FLOOR (1 + log(1 / SLACK_FLOOR))`` of the bound (0.33 at 0.1) in one step.
SLACK_FLOOR = 0.1

#: ... and no more than this share of the way, in ``log S``, from the iterate's ``|F|`` to
#: ``B_s e^(-3 l)``: the row at ``S^k`` admits at the same ``F`` a speed-up of ``l`` by
#: ``(1 + log(B_s e^(-3 l) / S^k)) / 3``, and an iterate at a standstill (a first iterate
#: of 1e14 s) needs almost all of the exact ``log(B_s e^(-3 l) / |F|) / 3`` to come back in
#: a few steps; from ``S^k`` a quarter of the way it gets three quarters of it.
SLACK_LOG_SHARE = 0.25


def _rows_order3(pts: Points, cf: Coefficients, lin: "Linearisation") -> Rows:
    """Jerk-like limits ``lo <= udot^3 F <= hi`` with ``F = a k' + 2 a k^2 + 3 b k + e``.

    Derivation (the paper's DC scheme, eqs. 26-30, one order up).  For a sign
    ``s`` and its shifted bound ``B_s`` the limit reads ``3 l + log(s F) <= log B_s``.
    Split it with a slack: ``s F <= S`` and ``3 l + log S <= log B_s``.

    - ``log S`` is concave: its tangent at ``S^k`` lies above it (eq. 29), so
      ``3 l + log S^k + (S - S^k) / S^k <= log B_s`` implies the second part.
    - ``s F`` is linear in ``k'`` and quadratic in ``k`` with curvature ``4 s a``.
      Where ``s a <= 0`` it is concave in ``k`` and its tangent at ``k^k`` lies
      above it: ``s F <= s F(k^k) + s F_k(k^k) (k - k^k)``.  Where ``s a > 0``
      it is convex, and on an interval ``[k_1, k_2]`` the secant lies above it:
      ``k^2 <= (k_1 + k_2) k - k_1 k_2``; the interval becomes two rows
      ``k_1 <= k <= k_2`` (a trust region, centred on ``k^k``, as wide as the
      last step in ``k``, and at least as wide as :data:`SECANT_SLACK` of the
      limit's slack at the iterate allows (see below): the secant's
      excess at ``k^k`` is ``2 s a delta^2``, which vanishes as the iterates
      converge where the limit binds).  The width is also capped so that this excess stays within
      :data:`SECANT_ROOM` of ``B_s e^(-3 l) / |a|``, what the limit leaves for
      ``F`` at the iterate's speed: wider, the excess alone breaks the row at
      any point of the region (see :data:`SECANT_ROOM`).  The secant is used
      where the row is within 4x of its bound at the iterate (``value / bound >=
      0.25``); elsewhere the tangent, which leaves ``k`` free where the limit is
      far.  A step that makes such a row bind is caught by the feasibility check
      at the points, and the SCP then backtracks towards the last feasible
      iterate (:func:`jointtime.scp.loop.accept`), so that accepted iterates stay feasible at the
      sample points.

    Both replacements are upper bounds of ``s F``, so with the slack eliminated
    (the optimal ``S`` is the linear bound ``s F_lin``) every point that meets
    the row ``s F_lin / S^k + 3 l <= 1 + log(B_s / S^k)`` meets the true limit:
    iterates stay feasible at the sample points, as for order 2.  ``S^k`` is
    chosen as for order 2 (the iterate's own ``|F|``, floored at the bound at the
    speed cap, capped at the bound at the iterate's speed), and floored at
    :data:`SLACK_FLOOR` of the bound at the iterate's speed or :data:`SLACK_LOG_SHARE`
    of the way there from ``|F|`` in ``log S``, whichever is lower; at pinned points
    (``k`` and ``k'`` known: inside a rest ramp, where the path jerk is
    constant, and at a moving boundary node) ``F`` is a constant and the row
    ``3 l <= log(B_s / |F|)`` is exact.
    """
    l, k, kd, step = lin.l, lin.k, lin.dk, lin.step
    a, b, e = cf.a, cf.b, cf.e
    P, m = a.shape
    bounds = np.stack([cf.up, cf.down]) * pts.margin[None, :, None]  # (2, P, m)
    sign = np.array([1.0, -1.0])[:, None, None]
    F = a * (kd + 2.0 * k**2)[:, None] + 3.0 * b * k[:, None] + e
    with np.errstate(over="ignore"):
        cap = bounds * np.exp(-3.0 * l)[None, :, None]
    floor = bounds * np.exp(-3.0 * pts.l_cap)[None, :, None]
    pinned = pts.pinned_slope
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        value = F * np.exp(3.0 * l)[:, None]
        score = np.stack([value / cf.up, -value / cf.down])
    # the secant and its trust region where the row may bind (within 4x of its bound)
    near = (score >= 0.25).any(axis=(0, 2))
    convex = ((sign * a[None]) > 0) & near[None, :, None]  # (2, P, m)
    sF, two_a = sign * F[None], 2.0 * np.abs(a)[None]  # s F, and 2 |a| of the secant
    delta = np.maximum(2.0 * np.abs(step), 0.05 * (np.abs(k) + 1.0))  # k in units of 1 / path length
    # ... and as wide as the limit's slack at the iterate allows (see SECANT_SLACK) ...
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        unused = np.where(convex, (cap - sF) / two_a, np.inf).min(axis=(0, 2))
    delta = np.maximum(delta, np.sqrt(SECANT_SLACK * np.where(np.isfinite(unused), np.maximum(unused, 0.0), 0.0)))
    # ... but no wider than the jerk the limits leave at the iterate's speed allows: the
    # secant's excess 2 |a| delta^2 within SECANT_ROOM of that room (cap / |a|)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        room = np.where(convex, cap / two_a, np.inf).min(axis=(0, 2))
    delta = np.minimum(delta, np.sqrt(SECANT_ROOM * room))
    k1, k2 = k - delta, k + delta
    # S^k: the linear bound's value at the iterate (the secant's excess included)
    sF_lin = sF + np.where(convex, two_a * (delta**2)[None, :, None], 0.0)
    # (an iterate at standstill somewhere has an infinite cap there: no share of it)
    with np.errstate(invalid="ignore", over="ignore"):
        share = np.minimum(SLACK_FLOOR * cap, np.abs(F)[None] ** (1.0 - SLACK_LOG_SHARE) * cap ** SLACK_LOG_SHARE)
    share = np.where(np.isfinite(cap), share, 0.0)
    S = np.maximum(np.minimum(sF_lin, cap), np.maximum(floor, share))
    S = np.where(pinned[None, :, None], np.abs(F)[None], S)
    slope = np.where(convex, (k1 + k2)[None, :, None], (2.0 * k)[None, :, None])  # of the k^2 bound
    const = np.where(convex, (-k1 * k2)[None, :, None], (-(k**2))[None, :, None])
    # s F_lin = s (a k' + 2 a (slope k + const) + 3 b k + e) = ck k + cd k' + c0
    ck = sign * (2.0 * a[None] * slope + 3.0 * b[None])
    cd = sign * a[None]
    c0 = sign * (2.0 * a[None] * const + e[None])
    with np.errstate(divide="ignore", invalid="ignore"):
        beta, gamma = ck / S, cd / S
        h = 1.0 + np.log(bounds / S) - 3.0 * pts.lc[None, :, None] \
            - (c0 + ck * pts.kc[None, :, None] + cd * pts.dc[None, :, None]) / S
    moves = (np.abs(a) + np.abs(b) + np.abs(e)) > _TINY
    free = (np.diff(pts.L.indptr) > 0) | ~pinned  # (at a moving end k' still depends on k_1)
    keep = free[None, :, None] & moves[None] & np.isfinite(bounds) & (S > 0)
    point = np.broadcast_to(np.arange(P)[None, :, None], keep.shape)
    out = Rows(point[keep], np.full(int(keep.sum()), 3.0), beta[keep], h[keep], score[keep], gamma[keep])
    # trust-region rows k1 <= k <= k2 where a secant was used (pinned k needs none)
    box = np.flatnonzero((convex & keep).any(axis=(0, 2)) & ~pts.pinned)
    one = np.ones(len(box))
    box_score = np.repeat(score.max(axis=(0, 2))[box][None], 2, axis=0).ravel()  # with their rows
    trust = Rows(np.r_[box, box], np.zeros(2 * len(box)), np.r_[one, -one],
                 np.r_[k2[box] - pts.kc[box], pts.kc[box] - k1[box]], box_score, np.zeros(2 * len(box)))
    parts = [out, trust]
    del out, trust
    return Rows.concat(parts)


_DENSE_NAMES = ("dense_check", "LimitCheck", "SamePoints", "DENSE_POINTS", "ZOOM_OFFSETS", "ZOOM_NEAR",
                "CACHE_ALL_SAMPLES", "SampleCache", "_vertex")


def __getattr__(name):  # the dense check's names, from their own module (imported on first use)
    if name in _DENSE_NAMES:
        from . import dense

        return getattr(dense, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
