"""Seeded fuzzing of :func:`jointtime.retime` (cases and judge: :mod:`oracles.fuzz`).

The default suite runs :data:`~oracles.fuzz.N_FAST` cases with small grids; ``pytest -m
stress`` or ``python comparisons/stress.py`` run 10,000 and print the counts.
Reproduce one case with ``python comparisons/stress.py --seed N -v``.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import TOL

from jointtime import JointPath, JointtimeError, Limits, retime
from oracles.fuzz import (FAST_SEED0, GEOMETRIES, N_FAST, N_STRESS, ROBOTS, STRESS_SEED0, Case, check_trajectory,
                          make_case, robot, run_case, summarize)


# ---------------------------------------------------------------- the default suite

@pytest.fixture(scope="module")
def fast_outcomes():
    return {}


@pytest.mark.parametrize("seed", range(FAST_SEED0, FAST_SEED0 + N_FAST))
def test_fuzz_case(seed, fast_outcomes):
    case = make_case(seed, fast=True)
    out = run_case(case)
    fast_outcomes[seed] = out
    assert out.ok, f"{out.kind}: {out.reason}\n  {case.describe()}\n  {out.detail}"


def test_fuzz_covers_every_kind_of_case():
    cases = [make_case(s) for s in range(FAST_SEED0, FAST_SEED0 + N_FAST)]
    assert {c.robot for c in cases} == set(ROBOTS)
    assert {c.geometry for c in cases} == set(GEOMETRIES)
    assert {c.method for c in cases} == {"continuous", "discontinuous"}
    assert sum(c.invalid is not None for c in cases) >= 5
    moving = [c for c in cases if c.boundary and not c.invalid]
    assert len(moving) >= N_FAST // 3  # stitching is as common as rest-to-rest in planners
    scales = np.array([np.nanmax(c.velocity[np.isfinite(c.velocity)] / robot(c.robot).limits.velocity[np.isfinite(c.velocity)])
                       for c in cases if not c.invalid and np.isfinite(c.velocity).any()])
    assert scales.min() < 0.05 and scales.max() > 200


@pytest.mark.parametrize("seed", [3, 11, 42, 2024])
def test_retime_is_deterministic_bit_for_bit(seed):
    case = make_case(seed)
    case.invalid = None
    runs = []
    for _ in range(2):
        path = JointPath.from_waypoints(case.waypoints)
        try:
            traj = retime(path, Limits(case.velocity, case.acceleration), case.method,
                          **case.boundary, **case.options)
        except JointtimeError as e:
            runs.append((type(e), str(e)))
            continue
        t = np.linspace(0.0, traj.duration, 501)
        law = traj.law
        runs.append([np.asarray(a).tobytes() for a in (law.u, law.la, law.ka, law.kb, traj(t), traj(t, 1),
                                                        traj(t, 2), np.array(traj.info.history))])
    assert runs[0] == runs[1]


#: Stress seeds on which the SCP found no motion although TOPP-RA finds one (``SolverError``),
#: by the mechanism that now gives each a valid trajectory (``docs/decisions.md``, "Moving
#: ends: first cells and bands without a motion"): in ``"discontinuous"`` a first cell longer
#: than its frozen state's admissible length; a braking end's band that admits only a stop; a
#: first cell in ``"continuous"`` that no slope of ``k`` keeps within the limits; and grids too
#: coarse for the law to follow the limits (retime's solve again on a 4x finer grid).
MOVING_END_SEEDS = {
    "discontinuous first cell": (100164, 100918, 101068, 101228, 101320, 101738, 102089, 102211, 102506,
                                 102760, 103722, 104345, 105369, 105427, 105481, 107029, 107459, 108528,
                                 108796),
    "braking band": (100582, 101914, 105395, 105682, 108981, 109051, 109961),
    "continuous first cell": (101513, 101747, 109765),
    "finer grid": (101276, 102286, 102796, 105730, 108278),
}
#: Three of the "finer grid" seeds (two solves each, several seconds) run with the opt-in stress tests only
SLOW_SEEDS = (101276, 102796, 108278)


@pytest.mark.parametrize("seed", [pytest.param(s, marks=pytest.mark.stress) if s in SLOW_SEEDS else s
                                  for seeds in MOVING_END_SEEDS.values() for s in seeds])
def test_moving_end_stress_cases(seed):
    case = make_case(seed, fast=False)
    out = run_case(case, samples=TOL["samples"])
    assert out.ok and out.kind == "valid", f"{out.kind}: {out.reason}\n  {case.describe()}\n  {out.detail}"


# ---------------------------------------------------------------- the opt-in stress run

@pytest.mark.stress
def test_stress_10000_cases():
    # every case valid or a typed error with the right reason: a SolverError is a failure
    # of the solver on a problem that has a motion (comparisons/results/stress.md)
    outcomes = {}
    for seed in range(STRESS_SEED0, STRESS_SEED0 + N_STRESS):
        outcomes[seed] = run_case(make_case(seed, fast=False), samples=TOL["samples"])
    print("\n" + summarize(outcomes))
    bad = {s: o for s, o in outcomes.items() if not o.ok}
    solver = {s: o.reason for s, o in bad.items() if o.kind == "solver_error"}
    other = {s: o for s, o in bad.items() if o.kind != "solver_error"}
    assert not other, "\n".join(f"seed {s}: {o.kind}: {o.reason}: {o.detail}" for s, o in list(other.items())[:20])
    assert not solver, "\n".join(f"seed {s}: {bad[s].reason}: {bad[s].detail}" for s in solver)


@pytest.mark.stress
def test_10000_waypoints_on_the_panda():
    """A planner's dense output (random walk, 0.01 rad steps): valid, within 60 s and 1.2 GB
    (README: 6.0 s and 0.46 GB alone on a 2-core machine; the margin is for a loaded
    one, and for ``ru_maxrss``, which here includes the test session's own memory)."""
    import resource

    rng = np.random.default_rng(0)
    rb = robot("panda")
    w = rb.random_waypoints(1, rng) + np.cumsum(rng.normal(scale=0.01, size=(10_000, 7)), axis=0)
    t0 = time.perf_counter()
    path = JointPath.from_waypoints(w)
    # velocity and acceleration only: a walk of 10,000 steps leaves the joint ranges
    traj = retime(path, Limits(rb.limits.velocity, rb.limits.acceleration))
    elapsed = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6  # [GB] (Linux reports kB)
    print(f"\n10,000 waypoints: {elapsed:.1f} s, max RSS {rss:.2f} GB, status {traj.info.status!r}")
    case = Case(0, "panda", "walk", w, rb.limits.velocity, rb.limits.acceleration)
    fails, ratio = check_trajectory(case, path, traj, 200_001)
    assert not fails and ratio <= 1 + TOL["limit"]
    assert elapsed < 60 and rss < 1.2
