"""The analytic optimum along a line with speed, acceleration and jerk bounds
(``tests/test_jerk.py``, ``comparisons/double_s.py``)."""

from __future__ import annotations

import numpy as np


def double_s_duration(L, V, A, J):
    """Time-optimal rest-to-rest motion over ``L`` with speed, acceleration and jerk bounds
    ``V, A, J`` (the "double S" of Biagiotti & Melchiorri, Trajectory Planning for Automatic
    Machines and Robots, 2008, sec. 3.4): the oracle for a motion along a line."""
    def accelerate(v):  # (time, distance) from rest to speed v as fast as A and J allow
        t = v / A + A / J if v * J >= A * A else 2.0 * np.sqrt(v / J)
        return t, 0.5 * v * t
    t, d = accelerate(V)
    if 2.0 * d <= L:
        return 2.0 * t + (L - 2.0 * d) / V
    lo, hi = 0.0, V  # no cruise: the peak speed at which both halves just meet
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if 2.0 * accelerate(mid)[1] < L else (lo, mid)
    return 2.0 * accelerate(hi)[0]
