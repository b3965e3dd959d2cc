"""Fast paths of the path construction and of roboplan's generate against the general ones:
the derivative splines and the Bezier points of the corner blend's bound against scipy's and
numpy's own operators, bit for bit."""

from math import comb, factorial

import numpy as np
import pytest
from scipy.interpolate import BSpline

from jointtime import JointPath
from jointtime import path as jp


def _paths():
    """Quintics through random waypoints and corner blends of degrees 3-5 along them."""
    rng = np.random.default_rng(17)
    for n in (2, 3, 7):
        W = rng.uniform(-2.0, 2.0, (n, 6))
        yield JointPath.from_waypoints(W)
        for degree in (3, 4, 5):
            yield JointPath.from_waypoints(W, max_deviation=0.1, degree=degree)


def test_derivative_splines_are_scipys_derivatives_bit_for_bit():
    for path in _paths():
        spline = path._spline
        derivs = jp._derivative_splines(spline)
        assert len(derivs) == spline.k + 1 and derivs[0] is spline
        for m in range(1, spline.k + 1):
            ref = spline.derivative(m)
            assert derivs[m].k == ref.k
            assert np.array_equal(derivs[m].t, ref.t)
            assert np.array_equal(derivs[m].c, ref.c)


def test_path_polynomials_are_those_of_scipys_derivatives():
    """The path's piecewise polynomials and end values come out as from spline.derivative(m)."""
    for path in _paths():
        spline = path._spline
        ref = [spline] + [spline.derivative(m) for m in range(1, spline.k + 1)]
        pp, ends = jp._piecewise_polynomials(ref, path.waypoints[[0, -1]])
        for a, b in zip(pp, path._derivs):
            assert np.array_equal(a.c, b.c) and np.array_equal(a.x, b.x)
        assert np.array_equal(ends, path._ends)


def _bernstein_reference(spline: BSpline, a, b, d):
    """Bezier points by the textbook matrices: the shift of the Taylor expansion from the
    middle to the start of the interval, then the change to the Bernstein basis."""
    h, m = b - a, 0.5 * (a + b)
    c = np.stack([spline.derivative(k)(m) / factorial(k) * (h**k)[:, None] if k else spline(m)
                  for k in range(d + 1)], axis=1)
    shift = np.array([[comb(k, j) * (-0.5) ** (k - j) if k >= j else 0.0 for k in range(d + 1)]
                      for j in range(d + 1)])
    to_bern = np.array([[comb(i, k) / comb(d, k) if k <= i else 0.0 for k in range(d + 1)]
                        for i in range(d + 1)])
    return np.einsum("ik,kj,pjn->pin", to_bern, shift, c)


@pytest.mark.parametrize("degree", [3, 4, 5])
def test_bezier_points_are_the_matrix_products_bit_for_bit(degree):
    rng = np.random.default_rng(degree)
    for _ in range(20):
        n = int(rng.integers(degree + 1, 30))
        t = np.r_[[0.0] * degree, np.sort(rng.uniform(0.0, 3.0, n - degree + 1)), [3.0] * degree]
        spline = BSpline(t, rng.normal(size=(n, int(rng.integers(1, 8)))) * 10.0 ** rng.integers(-3, 3), degree)
        spans = np.flatnonzero(np.diff(t) > 0)
        pick = rng.choice(spans, int(rng.integers(1, 40)))
        lo = t[pick] + (t[pick + 1] - t[pick]) * rng.uniform(0.0, 0.5, pick.size)
        hi = lo + (t[pick + 1] - lo) * rng.uniform(0.1, 1.0, pick.size)
        got = jp._bernstein(jp._derivative_splines(spline), lo, hi, degree)
        ref = _bernstein_reference(spline, lo, hi, degree)
        assert np.array_equal(got, ref)
        # and they are Bezier points: the curve at the interval's ends and middle
        assert np.allclose(got[:, 0], spline(lo), rtol=1e-12, atol=1e-9)
        assert np.allclose(got[:, -1], spline(hi), rtol=1e-12, atol=1e-9)
        mid = sum(comb(degree, i) * got[:, i] for i in range(degree + 1)) / 2.0**degree
        assert np.allclose(mid, spline(0.5 * (lo + hi)), rtol=1e-12, atol=1e-9)
