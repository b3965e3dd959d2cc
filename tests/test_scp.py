"""The SCP itself: linearisation is an inner approximation; robustness to the initial slack (Fig. 4)."""

import numpy as np
import pytest
from conftest import random_path

from jointtime import retime


def test_linearised_rows_are_inner_approximations_at_random_points(robots):
    # eq. (30): any (l, k) satisfying the linearised rows, whatever the iterate they were
    # linearised at, satisfies the true limit udot^2 |q' k + q''| <= a at that point
    from jointtime.scp import Options, Problem, UnitPath

    robot = robots["panda"]
    path = random_path(robot, seed=4, n_min=4)
    unit = UnitPath(path)
    prob = Problem(unit, robot.limits.constraints, "continuous", Options(), (0.0, 0.0, 0.0, 0.0))
    rng = np.random.default_rng(0)
    x0 = prob.initial_x()
    checked = 0
    for _ in range(20):
        l0, k0, kd0 = prob.lk(x0 + rng.normal(scale=0.3, size=x0.size))
        rows = prob.rows((l0, k0, kd0, 0.25 * (np.abs(k0) + 1.0)))
        for _ in range(20):
            x = x0 + rng.normal(scale=0.5, size=x0.size)
            ok_rows = rows.values(prob.pts, x) <= rows.h
            l, k, _ = prob.lk(x)
            sd = np.exp(l)
            # independent: joint accelerations from the path's own derivatives
            acc = unit(prob.pts.u, 2) * (sd**2)[:, None] + unit(prob.pts.u, 1) * (k * sd**2)[:, None]
            vel = unit(prob.pts.u, 1) * sd[:, None]
            for p in np.unique(rows.point):
                if ok_rows[rows.point == p].all():
                    assert (np.abs(acc[p]) <= robot.limits.acceleration * (1 + 1e-9)).all()
                    assert (np.abs(vel[p]) <= robot.limits.velocity * (1 + 1e-9)).all()
                    checked += 1
    assert checked > 100


@pytest.mark.parametrize("robot_name, seed", [("panda", 21), ("ur5", 22)])
def test_same_duration_from_initial_slacks_over_six_orders_of_magnitude(robots, robot_name, seed):
    robot = robots[robot_name]
    path = random_path(robot, seed=seed, n_min=4)
    runs = {J0: retime(path, robot.limits, initial_slack=J0) for J0 in 10.0 ** np.arange(-3, 4)}
    final = np.array([tr.duration for tr in runs.values()])
    assert final.max() / final.min() <= 1.005
    for tr in runs.values():
        d = np.array(tr.info.durations)
        reached = np.flatnonzero(np.abs(d / final.min() - 1) <= 0.005)
        assert reached.size and reached[0] + 1 <= 8


def test_objectives_both_converge_and_history_is_recorded(robots):
    # info.history holds one objective value per iteration, info.durations the traversal
    # time after each; in the "time" phase the objective is the traversal time itself.
    # Oracle for the last duration: the trajectory's own duration (time law integrated by
    # the Trajectory), times the uniform slow-down's factor on udot
    robot = robots["panda"]
    path = random_path(robot, seed=5, n_min=3)
    t_time = retime(path, robot.limits, objective="time")
    t_paper = retime(path, robot.limits, objective="paper")
    assert t_time.duration <= t_paper.duration * (1 + 1e-3)
    for traj, objective in ((t_time, "time"), (t_paper, "paper")):
        info, d = traj.info, traj.info.details
        assert info.status == "converged"
        assert len(info.history) == len(info.durations) == len(d["phases"]) == info.iterations >= 2
        assert d["phases"][-1] == objective
        for phase, value, duration in zip(d["phases"], info.history, info.durations):
            if phase == "time":
                assert value == duration
            else:  # eq. (28): a sum of squares
                assert value >= 0.0
        # the last iterate's time, lengthened by the local and the uniform slow-down
        np.testing.assert_allclose(info.durations[-1] * d["lowered_by"], traj.duration * d["scaled_by"], rtol=1e-6)
        # converged: the last step changed the objective by at most tol (1e-4, relative)
        assert abs(info.history[-1] - info.history[-2]) <= 1e-4 * abs(info.history[-1])


def test_refinement_waits_for_a_settled_profile():
    # a 41-waypoint walk (fuzz case 100086) whose time falls 7 % over its SCP iterations:
    # refining every feasible iterate spent all 8 rounds on peaks that then moved on, and
    # a uniform slow-down of 2 % removed what remained (1.083x TOPP-RA at 4000 points);
    # refined once settled it is 1.064x.  Oracle: TOPP-RA, limits by finite differences
    from conftest import assert_valid
    from oracles.fuzz import make_case

    from jointtime import JointPath, Limits

    case = make_case(100086, fast=False)
    path = JointPath.from_waypoints(case.waypoints)
    limits = Limits(case.velocity, case.acceleration)
    traj = retime(path, limits, case.method, **case.boundary, **case.options)
    assert traj.duration <= 1.07 * retime(path, limits, "toppra", grid_points=4000).duration
    assert_valid(traj, case.velocity, case.acceleration)


def test_a_long_walk_solves_fewer_than_two_qps_per_iteration():
    # the working set re-solves for left-out rows the QP breaks only where a limit breaks
    # too: rows linearised far from where they bind are conservative, and a 300-waypoint
    # walk took 16 QP solves for 7 iterations re-solving for rows at points far below
    # their limits (11 for 8 now; other seeds up to 1.67 per iteration).  A work count,
    # not a timing: deterministic
    import jointtime

    robot = jointtime.load_robot("panda")
    rng = np.random.default_rng(0)
    w = robot.random_waypoints(1, rng) + np.cumsum(rng.normal(scale=0.01, size=(300, 7)), axis=0)
    limits = jointtime.Limits(robot.limits.velocity, robot.limits.acceleration)
    traj = retime(jointtime.JointPath.from_waypoints(w), limits)
    d = traj.info.details
    assert d["timings"]["qp_solves"] < 2 * d["iterations"], (d["timings"]["qp_solves"], d["iterations"])
    ref = retime(traj.path, limits, "toppra", grid_points=2000).duration
    assert traj.duration <= 1.05 * ref


def test_a_converged_iterate_is_checked_whatever_the_tolerances():
    # with tol above settle_tol a converged iterate had not "settled", so it was neither
    # checked densely nor refined: with moving ends, where no uniform slow-down may take
    # the excess out, retime raised SolverError on 3 of 4 such paths.  Oracle: the limits
    # by finite differences, and the motion must exist (TOPP-RA with the same end speeds)
    from conftest import assert_valid

    import jointtime

    robot = jointtime.load_robot("panda")
    for seed in range(4):
        path = random_path(robot, seed=seed, n_min=3)
        traj = retime(path, robot.limits, start_velocity=0.3, end_velocity=0.2, tol=5e-3)
        assert_valid(traj, robot.limits.velocity, robot.limits.acceleration)


def test_a_window_qp_is_the_qp_with_the_other_unknowns_held():
    # oracle: the whole QP with equality rows x_j = x0_j for the held unknowns
    import scipy.sparse as sp

    from jointtime.qp import SOLVED, QPSolver
    from jointtime.scp import solve_in_window

    rng = np.random.default_rng(3)
    n, me, mi = 30, 6, 40
    M = rng.normal(size=(n, n))
    P = sp.triu(sp.csc_matrix(M @ M.T + 0.1 * np.eye(n)), format="csc")
    c = rng.normal(size=n)
    A = sp.random(me, n, density=0.15, random_state=1, format="csr")
    A = A + sp.csr_matrix((np.ones(me), (np.arange(me), np.arange(me))), shape=(me, n))  # no empty row
    x0 = rng.normal(size=n)
    b = A @ x0
    G = sp.random(mi, n, density=0.15, random_state=2, format="csr")
    h = G @ x0 + rng.uniform(0.1, 1.0, mi)  # x0 strictly feasible
    cols = np.zeros(n, bool)
    cols[5:17] = True
    res, x = solve_in_window(QPSolver(), P, c, A, b, G, h, x0, cols)
    assert res.status == SOLVED
    held = np.flatnonzero(~cols)
    pin = sp.csr_matrix((np.ones(len(held)), (np.arange(len(held)), held)), shape=(len(held), n))
    ref = QPSolver().solve(P, c, sp.vstack([A, pin]), np.r_[b, x0[held]], G, h)
    assert ref.status == SOLVED
    np.testing.assert_array_equal(x[~cols], x0[~cols])
    np.testing.assert_allclose(x[cols], ref.x[cols], atol=1e-6)
    assert (G @ x <= h + 1e-7).all() and np.allclose(A @ x, b, atol=1e-7)


def test_a_local_refinement_is_solved_in_its_window(monkeypatch):
    # the 500-waypoint walk (1014 cells: windows are on by default) ends with refinements
    # that touch a few cells: their QPs move the unknowns of those cells and 4 on each side
    # only.  Against whole QPs (windows off): same limits by finite differences, and the
    # motion as fast within 1e-5 (a window holds the other cells: 7.6e-6 longer here) and
    # within 1.05x TOPP-RA at 2000 points
    from conftest import TOL, motion_ratios

    import jointtime
    from jointtime import scp

    robot = jointtime.load_robot("panda")
    rng = np.random.default_rng(0)
    w = robot.random_waypoints(1, rng) + np.cumsum(rng.normal(scale=0.01, size=(500, 7)), axis=0)
    limits = jointtime.Limits(robot.limits.velocity, robot.limits.acceleration)
    path = jointtime.JointPath.from_waypoints(w)
    traj = retime(path, limits)
    assert traj.info.details["grid_points"] - 1 >= scp.WINDOW_MIN_CELLS
    assert traj.info.details["timings"]["window_solves"] >= 1
    monkeypatch.setattr(scp.problem, "WINDOW_MIN_CELLS", 10**9)
    whole = retime(path, limits)
    assert whole.info.details["timings"]["window_solves"] == 0
    assert max(motion_ratios(traj, limits.velocity, limits.acceleration)) <= 1 + TOL["limit"]
    assert traj.duration <= whole.duration * (1 + 1e-5)
    assert traj.duration <= 1.05 * retime(path, limits, "toppra", grid_points=2000).duration


def test_the_first_guess_is_below_the_speed_caps_inside_the_cells_next_to_each_node():
    # a random walk bends between grid nodes (two cells per waypoint gap): the guess's speed at
    # a node must stay below the speed caps (joint velocity limits, and the speed at which the
    # curvature alone, k = 0, reaches an acceleration limit) at the QP's sample points in both
    # cells next to it (jointtime.scp.guess.below_cell_caps), not only at the node.  Oracle: q' and q'' by
    # central differences of the path's positions; the guess's speed at the node from its l
    import jointtime
    from jointtime.scp import Options, Problem, UnitPath

    robot = jointtime.load_robot("panda")
    rng = np.random.default_rng(3)
    w = robot.random_waypoints(1, rng) + np.cumsum(rng.normal(scale=0.01, size=(60, 7)), axis=0)
    unit = UnitPath(jointtime.JointPath.from_waypoints(w))
    limits = jointtime.Limits(robot.limits.velocity, robot.limits.acceleration)
    prob = Problem(unit, limits.constraints, "continuous", Options(), (0.0, 0.0, 0.0, 0.0))
    x = prob.initial_x()
    l_node = prob.param.profile(x).la  # l at each cell's start node
    u, seg = prob.pts.u, prob.pts.seg
    d = 1e-5
    mid = np.clip(u, d, 1.0 - d)  # (the differences stay inside the path)
    q_lo, q_mid, q_hi = unit(mid - d), unit(mid), unit(mid + d)
    dq, ddq = (q_hi - q_lo) / (2 * d), (q_hi - 2 * q_mid + q_lo) / d**2
    with np.errstate(divide="ignore"):
        cap = np.minimum(np.min(robot.limits.velocity / np.abs(dq), axis=1),
                         np.min(np.sqrt(robot.limits.acceleration / np.abs(ddq)), axis=1))
    exp = prob.param.kind == 0  # EXP cells (the rest ramps' la is their inner end's)
    worst = 0.0
    for c in np.flatnonzero(exp[1:-1]) + 1:
        node_speed = np.exp(l_node[c])  # at node c, shared by cells c - 1 and c
        near = (seg == c - 1) | (seg == c)
        worst = max(worst, node_speed / cap[near].min())
    assert worst <= 1 + 1e-4, worst


@pytest.mark.parametrize("method, lag", [("continuous", 0.25), ("discontinuous", 0.0)])
def test_the_first_guess_leaves_a_resting_end_by_its_rest_ramp_law(method, lag):
    # the rest ramp udot = c tau^beta held to the path acceleration alpha reaches
    # udot^2 = alpha h / beta at its inner node; beyond it, at alpha, udot^2 = 2 alpha
    # (dist - lag h): a quarter of the ramp behind the bang-bang for beta = 2/3, none for
    # beta = 1/2.  On a line alpha is constant; the oracle takes it from the waypoints
    # (unit-path speed of joint j: its share of the chord), not from the path's evaluation
    import jointtime
    from jointtime.scp import Options, Problem, UnitPath

    robot = jointtime.load_robot("panda")
    w = robot.random_waypoints(2, np.random.default_rng(5))
    unit = UnitPath(jointtime.JointPath.from_waypoints(w))
    limits = jointtime.Limits(robot.limits.velocity, robot.limits.acceleration)
    prob = Problem(unit, limits.constraints, method, Options(), (0.0, 0.0, 0.0, 0.0))
    x = prob.initial_x()
    la, u = prob.param.profile(x).la, prob.param.u  # la: l at each cell's start (a ramp: its inner) node
    alpha = np.min(robot.limits.acceleration / np.abs(w[1] - w[0]))
    h = u[1] - u[0]  # the rest ramp at the start; the one at the end is as long
    assert np.isclose(u[-1] - u[-2], h, rtol=1e-9)
    start = np.exp(2 * la[1:11]) / (2 * alpha * (u[1:11] - lag * h))  # nodes 1 .. 10
    end = np.exp(2 * la[-10:]) / (2 * alpha * (1.0 - u[-11:-1] - lag * h))  # nodes N-10 .. N-1
    np.testing.assert_allclose(start, 1.0, rtol=1e-9)
    np.testing.assert_allclose(end, 1.0, rtol=1e-9)


def test_paths_on_one_grid_share_its_set_up_and_nothing_else(robots):
    # rest to rest, every path gets the same grid, whose set-up (parametrization,
    # equalities, quadrature and its Gram pattern, first sample points) is built once.
    # Solving a path after others, or in threads beside others, must give what a
    # first solve from nothing gives, bit for bit: nothing a problem changes may live
    # in the shared part
    from concurrent.futures import ThreadPoolExecutor

    from jointtime import scp

    robot = robots["panda"]
    paths = [random_path(robot, seed=s, n_min=3) for s in range(6)]

    def solve(p):
        t = retime(p, robot.limits)
        return t.duration, t.info.iterations, t(np.linspace(0.0, t.duration, 301), 2)

    cold = []
    for p in paths:
        scp.clear_grid_cache()
        cold.append(solve(p))
    assert scp.cached_grids() == 1  # (one grid for all of them)
    warm = [solve(p) for p in paths[::-1]][::-1]
    with ThreadPoolExecutor(3) as pool:
        threaded = list(pool.map(solve, paths * 2))
    for ref, *others in zip(cold, warm, threaded[:6], threaded[6:]):
        for other in others:
            assert other[:2] == ref[:2]
            np.testing.assert_array_equal(other[2], ref[2])


def test_a_refinement_keeps_the_rows_on_the_right_unknowns(robots):
    # the rows' matrix after refinements (points appended, their pattern carried over)
    # must be what the rows say: row r is alpha_r L_p + beta_r K_p + gamma_r D_p of its
    # point p.  Oracle: that sum by scipy's sparse products on the stacked maps
    import scipy.sparse as sp

    from jointtime.scp import Options, Problem, UnitPath

    robot = robots["panda"]
    prob = Problem(UnitPath(random_path(robot, seed=2, n_min=4)), robot.limits.constraints,
                   "continuous", Options(), (0.0, 0.0, 0.0, 0.0))
    rng = np.random.default_rng(1)
    x = prob.initial_x()
    for _ in range(3):
        prob.rows(prob.linearisation(x, None)).matrix(prob.pts, slice(None), prob.param.nx)  # (as the SCP's first)
        cells = np.sort(rng.choice(prob.param.N, 12, replace=False))
        prob.refine(cells, rng.uniform(0.05, 0.95, 12) * prob.param.h[cells], np.full(12, 1.01))
        pts = prob.pts
        rows = prob.rows(prob.linearisation(x, None))
        G = rows.matrix(pts, np.ones(len(rows), bool), prob.param.nx)
        gamma = np.zeros(len(rows)) if rows.gamma is None else rows.gamma
        ref = (sp.diags(rows.alpha.astype(float)) @ pts.L[rows.point] + sp.diags(rows.beta) @ pts.K[rows.point]
               + sp.diags(gamma) @ pts.D[rows.point])
        assert np.any(rows.point >= len(pts) - 12)  # the new points have rows
        np.testing.assert_allclose(G.toarray(), ref.toarray(), rtol=1e-12, atol=0)
        np.testing.assert_allclose(rows.values(pts, x), ref @ x, rtol=1e-12, atol=1e-12)
