"""The limits' coefficient objects and their per-order passes against plain computations
written here (numpy's operators on the full (points, components) arrays, entry-by-entry loops),
bit for bit, on joint-limit boxes and on bounds of every other kind."""

import numpy as np
import pytest

from jointtime import constraints as cons


def _full(x, shape):
    return np.array(np.broadcast_to(x, shape))


def _coefficients(rng, P, m, kind, hi=None):
    """One limit's coefficients: ``kind`` "box" (lo = -hi, c = 0, one row over the points, as
    the joint limits make them), "asymmetric" (one row, lo != -hi), "torque" (a value at rest,
    per-point bounds)."""
    a = rng.normal(size=(P, m))
    b = rng.normal(size=(P, m))
    a[rng.random((P, m)) < 0.1] = 0.0
    hi = rng.uniform(1.0, 5.0, m) if hi is None else hi
    if kind == "box":
        return cons.JointAcceleration(hi).coefficients(lambda u, order: a if order == 1 else b, np.zeros(P))
    if kind == "asymmetric":
        return cons.Coefficients(a, b, cons._zeros((P, m)), cons._rows_of(-0.5 * hi, P), cons._rows_of(hi, P))
    c = rng.uniform(-0.5, 0.5, (P, m))
    return cons.Coefficients(a, b, c, -hi * rng.uniform(1.0, 2.0, (P, m)), hi * rng.uniform(1.0, 2.0, (P, m)))


def _derived(cf):
    """What the bounds give, computed here with numpy's operators on the full arrays."""
    shape = cf.a.shape
    lo, hi, c = (_full(getattr(cf, f), shape) for f in ("lo", "hi", "c"))
    with np.errstate(divide="ignore"):
        arrays = {"up": hi - c, "down": c - lo, "inv_hi": 1.0 / hi, "inv_lo": 1.0 / lo}
        if c.any():
            arrays.update(inv_up=1.0 / (hi - c), neg_inv_down=-(1.0 / (c - lo)))
        else:
            arrays.update(inv_up=arrays["inv_hi"], neg_inv_down=arrays["inv_lo"])
    rows = all(getattr(cf, f).strides[0] == 0 for f in ("lo", "hi", "c"))  # one row over the points
    flags = {"c_zero": not c.any(), "symmetric": bool((lo == -hi).all()) and cf.lo.strides[0] == cf.hi.strides[0] == 0,
             "same_sides": rows and arrays["up"].tobytes() == arrays["down"].tobytes()}
    return arrays, flags


def _got(cf):
    sc = cf.scales
    return {"up": cf.up, "down": cf.down, "inv_hi": sc.inv_hi, "inv_lo": sc.inv_lo, "inv_up": sc.inv_up,
            "neg_inv_down": sc.neg_inv_down}


@pytest.mark.parametrize("kind", ["box", "asymmetric", "torque"])
def test_bounds_are_numpys_operators_bit_for_bit(kind):
    """Shifted bounds, reciprocals and flags of fresh coefficients: those of numpy's operators on
    the full arrays, also for a second box at the same point count (values of its own) and for
    slices of the points (as the SCP takes them)."""
    rng = np.random.default_rng([3, len(kind)])
    first = {}
    for P, hi in ((30, None), (9, None), (30, None), (30, np.full(5, 2.0)), (30, np.full(5, 2.0))):
        cf = _coefficients(rng, P, 5, kind, hi)
        for view in (cf, cons.Coefficients(cf.a[3:], cf.b[3:], cf.c[3:], cf.lo[3:], cf.hi[3:])):
            want, flags = _derived(view)
            got = _got(view)
            for name, x in got.items():
                assert x.shape == view.a.shape, name
                assert _full(x, x.shape).tobytes() == want[name].tobytes(), name
            assert (view.c_zero, view.symmetric, view.same_sides) == (flags["c_zero"], flags["symmetric"],
                                                                       flags["same_sides"])
            assert view.scales.c_zero == view.c_zero
        first.setdefault((P, None if hi is None else hi.tobytes()), []).append(cf)
    if kind != "torque":  # rows over the points: one Bounds per box and point count
        twice = first[(30, np.full(5, 2.0).tobytes())]
        assert twice[0].bounds is twice[1].bounds
        assert twice[0].bounds is not first[(30, None)][0].bounds


def test_box_speed_ratio_is_the_worst_velocity_ratio():
    """``speed_ratio`` of joint velocity coefficients: ``max_j |a_j| / v_j``, entry by entry."""
    rng = np.random.default_rng(5)
    v = rng.uniform(1.0, 3.0, 7)
    for P in (1, 40, 300):
        a = rng.normal(size=(P, 7))
        cf = cons.JointVelocity(v).coefficients(lambda u, order: a, np.zeros(P))
        want = np.array([max(abs(a[p, j]) * (1.0 / v[j]) for j in range(7)) for p in range(P)])
        assert cf.speed_ratio.tobytes() == want.tobytes()


@pytest.mark.parametrize("kind", ["velocity", "acceleration", "jerk"])
def test_joint_limit_coefficients_hold_their_box(kind):
    """The joint limits' coefficients: the path's derivatives, zeros at rest, ``-bound <= value <=
    bound``, and the shared :class:`Bounds` of that box at that many points (the one looked up
    from their rows), whose values are numpy's operators on the full arrays."""
    rng = np.random.default_rng([9, len(kind)])
    bound = rng.uniform(1.0, 4.0, 6)
    limit = {"velocity": cons.JointVelocity, "acceleration": cons.JointAcceleration, "jerk": cons.JointJerk}[kind]
    for P in (17, 4, 17):
        d = {o: rng.normal(size=(P, 6)) for o in (1, 2, 3)}
        cf = limit(bound).coefficients(lambda u, order: d[order], np.zeros(P))
        assert cf.a is d[1]
        assert np.array_equal(cf.b, d[2] if kind != "velocity" else np.zeros((P, 6)))
        assert (cf.e is d[3]) if kind == "jerk" else cf.e is None
        assert not cf.c.any() and cf.c.shape == (P, 6)
        assert _full(cf.lo, (P, 6)).tobytes() == _full(-bound, (P, 6)).tobytes()
        assert _full(cf.hi, (P, 6)).tobytes() == _full(bound, (P, 6)).tobytes()
        assert cf.bounds is cons._bounds_of(cf.lo, cf.hi, cf.c)
        want, flags = _derived(cf)
        for name, x in _got(cf).items():
            assert _full(x, (P, 6)).tobytes() == want[name].tobytes(), name
        assert flags == {"c_zero": True, "symmetric": True, "same_sides": True}
        assert (cf.c_zero, cf.symmetric, cf.same_sides) == (True, True, True)
