"""Shared tolerances and fixtures.  One table, so a change of policy is one edit."""

import numpy as np
import pytest

import jointtime

TOL = {
    "limit": 1e-4,  # max |value| / limit <= 1 + this, on a dense sampling
    "continuity": 0.05,  # max change of a joint acceleration over 0.1 ms, relative to its limit
    "rest_acceleration": 1e-3,  # |qddot| / limit at t = 0 and t = T for rest-to-rest
    "on_path": 1e-9,  # traj(t) == path(s(t))
    "duration_worst": 1.08,  # duration / TOPP-RA(1000 grid points)
    "samples": 20001,  # dense sampling instants per trajectory
}


@pytest.fixture(scope="session")
def robots():
    return {n: jointtime.load_robot(n) for n in ("panda", "ur5", "talos_arm")}


def random_path(robot, seed: int, n_min: int = 2, n_max: int = 8):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(n_min, n_max + 1))
    return jointtime.JointPath.from_waypoints(robot.random_waypoints(n, rng))
