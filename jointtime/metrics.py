"""Measures of a trajectory used by the demo, the tests and the comparisons."""

from __future__ import annotations

import numpy as np

from .trajectory import Trajectory


def acceleration_change(traj: Trajectory, dt: float = 1e-3, samples: int = 20001) -> np.ndarray:
    """Largest ``|qddot_j(t + dt) - qddot_j(t)|`` per joint over ``samples`` start times [rad/s^2].

    A jump in acceleration shows up in full however small ``dt`` is; a
    continuous acceleration gives a value that shrinks with ``dt``.
    """
    T = traj.duration
    t = np.linspace(0.0, max(T - dt, 0.0), samples)
    return np.abs(traj(np.minimum(t + dt, T), 2) - traj(t, 2)).max(axis=0)


def peak_jerk(traj: Trajectory, dt: float = 1e-4, samples: int = 20001) -> float:
    """Largest finite-difference joint jerk ``|dqddot| / dt`` [rad/s^3] (jumps give ~ jump / dt)."""
    return float(acceleration_change(traj, dt, samples).max() / dt)


def summary(traj: Trajectory, samples: int = 20001) -> dict[str, float]:
    """Duration, worst limit ratios, acceleration continuity and end accelerations."""
    ratio = traj.limit_ratio(samples)
    a = traj.limits.acceleration
    ends = traj(np.array([0.0, traj.duration]), 2)
    return {
        "duration": traj.duration,
        "velocity_ratio": ratio["velocity"],
        "acceleration_ratio": ratio["acceleration"],
        "acc_change_1ms": float((acceleration_change(traj, 1e-3, samples) / a).max()),
        "peak_jerk": peak_jerk(traj, 1e-4, samples),
        "end_acceleration": float((np.abs(ends) / a).max()),
        "solve_time": traj.info.solve_time,
    }


def polyline_distance(points, waypoints) -> np.ndarray:
    """Exact Euclidean distance of each point to the polyline through ``waypoints`` [rad].

    ``points`` (m, dof), ``waypoints`` (n, dof); the minimum over segments of the
    point-to-segment distance (projection clipped to the segment).  Independent
    of how a path was built, so tests and comparisons use it as the oracle.
    """
    P = np.asarray(points, dtype=float)
    W = np.asarray(waypoints, dtype=float)
    best = np.full(len(P), np.inf)
    for a, b in zip(W[:-1], W[1:]):
        ab = b - a
        n2 = float(ab @ ab)
        f = np.zeros(len(P)) if n2 == 0 else np.clip((P - a) @ ab / n2, 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(P - (a + f[:, None] * ab), axis=1))
    return best
