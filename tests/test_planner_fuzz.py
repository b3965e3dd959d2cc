"""Planner output as it really comes, judged independently (cases and judge:
:mod:`oracles.planner_fuzz`).

The default suite runs :data:`~oracles.planner_fuzz.N_FAST` small cases (a few seconds);
``pytest -m stress`` runs :data:`~oracles.planner_fuzz.N_STRESS`; ``python
comparisons/planner_fuzz.py`` runs many more through :func:`jointtime.retime_many` on a
local Dask cluster.
"""

from __future__ import annotations

import numpy as np
import pytest

from jointtime import retime
from oracles.planner_fuzz import (
    FAST_SEED0,
    KINDS,
    LIMIT_KINDS,
    N_FAST,
    N_STRESS,
    ROBOTS,
    STRESS_SEED0,
    Case,
    inside,
    make_case,
    robot,
    run_case,
    summarize,
)

# ---------------------------------------------------------------- the default suite


@pytest.mark.parametrize("seed", range(FAST_SEED0, FAST_SEED0 + N_FAST))
def test_planner_case(seed):
    case = make_case(seed, fast=True)
    out = run_case(case, samples=1001)
    assert out.ok, f"{out.kind}: {case.describe()}\n  {out.detail}"


def test_a_refinement_in_the_last_iteration_keeps_the_feasible_iterate():
    # a 22-waypoint blended Panda walk under a hundredth of libfranka's jerk: the SCP crawls
    # to max_iterations, and its last iteration was a refinement round, which makes the
    # iterate infeasible at the new points only; the loop then raised "no feasible iterate"
    # although that iterate held the limits up to the excess its dense check measured
    case = make_case(1_000_101)
    assert case.kind == "walk" and case.limit_kind == "jerk"
    out = run_case(case)
    assert out.kind == "valid", f"{out.kind}: {out.detail}"


def test_the_judge_reads_derivatives_within_one_cell_of_the_time_law():
    # a TALOS-arm blend whose jerk steps from -293 to 4478 rad/s^3 at a node 0.9 us from one
    # of the judge's instants: a central difference of the velocity across the node read the
    # acceleration 1.1e-3 of its limit off (a kink, not a wrong derivative: at a tenth of
    # the step it agrees to 6 digits); the judge keeps its stencils inside one cell
    case = make_case(1_000_267)
    out = run_case(case)
    assert out.kind == "valid", f"{out.kind}: {out.detail}"


@pytest.mark.filterwarnings("ignore::jointtime.errors.ConvergenceWarning")  # 40 iterations: the crawl's end, not the point
def test_a_guess_far_beyond_a_low_jerk_limit_is_held_within_reach_before_the_first_qp():
    # eight near-duplicate Panda waypoints blended within 1e-2 rad under a hundredth of
    # libfranka's jerk and torque limits: the first guess breaks the jerk limit 36x at the sample points next
    # to two blends, and the first QP's rows, linearised there, admitted only an 8,777 s
    # crawl, from which the SCP had not come back to within 18 % of the optimum after its
    # 40 iterations (4.447 s against 3.751 s when run to convergence)
    case = make_case(1_000_476)
    assert case.kind == "near_duplicates" and case.limit_kind == "jerk_torque" and case.jerk_scale == 0.01
    path, limits = case.path(), case.limits()
    traj = retime(path, limits, **case.boundary, **case.options)
    first = traj.info.details["durations"][0]
    assert first <= np.e * traj.duration, (first, traj.duration)
    out = run_case(case)
    assert out.kind == "valid", f"{out.kind}: {out.detail}"
    assert out.duration <= 1.01 * 3.7511, out.duration


def test_cases_cover_the_planner_inputs():
    cases = [make_case(s) for s in range(120)]
    assert {c.kind for c in cases} == set(KINDS)
    assert {c.limit_kind for c in cases} == set(LIMIT_KINDS)
    assert {c.robot for c in cases} == set(ROBOTS)
    assert sum(bool(c.boundary) for c in cases) >= 20
    assert sum(c.max_deviation is not None for c in cases) >= 60
    gaps = [np.linalg.norm(np.diff(c.waypoints, axis=0), axis=1).min() for c in cases if c.kind == "near_duplicates"]
    assert min(gaps) < 1e-11 and max(gaps) > 2e-3  # below and above the default merge tolerance


# ---------------------------------------------------------------- the opt-in stress run


@pytest.mark.stress
def test_stress_planner_fuzz():
    cases = {s: make_case(s) for s in range(STRESS_SEED0, STRESS_SEED0 + N_STRESS)}
    outcomes = {s: run_case(c) for s, c in cases.items()}
    print("\n" + summarize(cases, outcomes))
    bad = [s for s, o in outcomes.items() if not o.ok]
    assert not bad, summarize({s: cases[s] for s in bad}, {s: outcomes[s] for s in bad})


# ---------------------------------------------------------------- near-duplicates, one gap at a time

GAPS = (1e-12, 1e-9, 1e-6, 1e-4)  # below the default merge tolerance
ABOVE = (2e-3, 1e-2)  # above it


def with_near_duplicates(seed: int, gap: float, blend: bool) -> tuple[Case, np.ndarray]:
    """A seeded path, and the same with a near-duplicate ``gap`` rad after its first
    waypoint, before its last and after an interior one (start/goal duplication and a
    shortcut's leftover); returns ``(case with the duplicates, the clean waypoints)``."""
    rng = np.random.default_rng([31, seed])
    name = ROBOTS[seed % len(ROBOTS)]
    rb = robot(name)
    n = int(rng.integers(3, 7))
    W = rb.random_polyline(n, rng) if blend else rb.random_waypoints(n, rng)

    def near(q):
        d = rng.normal(size=rb.dof)
        return q + gap * d / np.linalg.norm(d)

    i = int(rng.integers(1, n - 1))
    rows = [W[0], near(W[0])] + list(W[1:i + 1]) + [near(W[i])] + list(W[i + 1:-1]) + [near(W[-1]), W[-1]]
    case = Case(seed, name, "near_duplicates", inside(rb, np.array(rows)))
    if blend:
        case.max_deviation = 0.05
    return case, W


def near_duplicate_ratio(seed: int, gap: float, blend: bool) -> float:
    """Duration with the near-duplicates / without them; the motion with them checked."""
    case, W = with_near_duplicates(seed, gap, blend)
    out = run_case(case)
    assert out.kind == "valid", f"{out.kind}: {case.describe()} gap {gap}: {out.detail}"
    clean = Case(seed, case.robot, "random", W, max_deviation=case.max_deviation)
    ref = retime(clean.path(), clean.limits())
    return out.duration / ref.duration


@pytest.mark.parametrize("blend", [False, True])
@pytest.mark.parametrize("gap", GAPS)
def test_near_duplicates_retime_like_the_clean_path(gap, blend):
    """One seeded path per gap and construction (50 under ``-m stress``)."""
    r = near_duplicate_ratio(0, gap, blend)
    assert 0.95 < r <= 1.05, (gap, blend, r)


@pytest.mark.parametrize("blend", [False, True])
@pytest.mark.parametrize("gap", ABOVE)
def test_near_duplicates_above_the_tolerance(gap, blend):
    """Kept as waypoints: the path through them is another path, judged on its own: valid
    and within 1.05x of TOPP-RA on it, or confirmed infeasible."""
    case, _ = with_near_duplicates(0, gap, blend)
    out = run_case(case)
    assert out.ok, f"{out.kind}: {case.describe()}: {out.detail}"
    if out.kind == "valid":
        assert out.duration <= 1.05 * out.toppra, out.duration / out.toppra


@pytest.mark.stress
@pytest.mark.parametrize("blend", [False, True])
@pytest.mark.parametrize("gap", GAPS)
def test_stress_near_duplicates_on_50_paths(gap, blend):
    r = np.array([near_duplicate_ratio(seed, gap, blend) for seed in range(50)])
    print(f"\ngap {gap:g}, blend {blend}: duration ratio to the clean path min {r.min():.4f}, "
          f"median {np.median(r):.4f}, max {r.max():.4f}")
    assert (r > 0.95).all() and (r <= 1.05).all(), np.round(r, 4)
