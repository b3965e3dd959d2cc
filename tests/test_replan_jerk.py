"""Changing course with jerk limits from states near a limit (issue 27, "every case returns a
trajectory"): libfranka's jerk limits on the Panda.

Every motion is checked through positions only: finite differences of the public
``traj(t)`` for the limits (:func:`test_replan.fd_ratios`) and the one-sided limits of
:mod:`oracles.switch_fd` for the continuity at the switch; durations against TOPP-RA on the same
path from the same start speed (which holds no jerk limits, so no motion that holds them
is faster by more than its grid error).
"""

import numpy as np
import pytest
import scipy.sparse as sp
from conftest import TOL
from scipy.optimize import linprog
from test_replan import JUMP, fd_ratios, new_goals

import jointtime
from jointtime import JointPath, retime
from jointtime.baselines import toppra_profile
from jointtime.qp import QPSolver
from jointtime.replan import replan_path, retime_from
from jointtime.scp import failure, guess, loop
from oracles import switch_fd


@pytest.fixture(scope="module")
def lim(robots):
    return robots["panda"].controller_limits


def toppra_duration(traj, lim) -> float:
    """TOPP-RA (1000 grid points) on the trajectory's new path from its start speed, without jerk."""
    sp_ = traj.info.details["state_path"]
    return toppra_profile(sp_.path, lim.without_jerk(), 1000, sp_.start.speed)[0].duration


def check_switch(traj, ts: float, lim) -> None:
    got = switch_fd.jumps(traj, ts, lim.acceleration, span=(0.0, traj.duration))
    for name, bar in JUMP.items():
        if name != "acceleration":  # (the acceleration's verdict at a steep start: test_replan.py)
            assert got[name][0] <= bar, (name, got)
    for name, r in fd_ratios(traj, lim).items():
        assert r <= 1 + TOL["limit"], (name, r)


def test_replan_at_one_percent_from_a_joint_near_its_acceleration_limit(robots, lim):
    """Case 46 of comparisons/replan.py: the switch at 1 % of the old motion, joint 2 at 0.995
    of its acceleration limit.  The first QPs around the first guess are infeasible (their
    order-3 rows in the first cells and the order-2 rows at 1e-3 of the path), and the
    elastic QP that follows needs PIQP to go past its iteration limit unless its objective is
    handed over in the slack's units (``loop.solve_elastic``)."""
    old_w = np.array([
        [-1.7066712795903147, -0.7953606259396643, -1.1142895779898963, -0.6743424801021349,
         -1.6931807032603186, 1.5441997626086152, 0.605185103782302],
        [-0.21080353962622556, -1.001422456850494, 0.7697328025031935, -2.0964374578983054,
         -1.9799563122284818, 1.801955532500043, -0.5255659246417561],
        [0.03400612271242842, 0.6062658998233474, -1.9857950072822936, -0.7623284321813011,
         -0.3128924915801543, 0.9249748526043298, -1.1168883348708252],
        [1.6771890112991543, -0.6812142724395932, -0.6079890201907983, -0.5620612185623628,
         0.9549981230506015, 1.92896584958655, 0.6615680029935818]])
    goals = np.array([
        [-1.79687734060089, 1.158242347690935, -0.8550694963305725, -1.1635229443367427,
         0.09697302797092311, 1.8317229240854274, 1.681996042703327],
        [0.6261928379267698, -1.1938407480794775, -0.17493143956033919, -2.106693469491569,
         -1.265520548080746, 0.5709752303391453, 1.6754478300904303],
        [1.201781011056879, 1.1929818134892154, -2.0071952073363395, -2.588127820374409,
         1.3227987101455074, 2.3968759928941363, -1.9143220484006973]])
    old = retime(JointPath.from_waypoints(old_w), lim)
    ts = 0.01 * old.duration
    ratio = np.abs(old(ts, 2)[0] / lim.acceleration)
    assert 0.99 < ratio.max() < 1.0, ratio
    traj = jointtime.replan(old, ts, goals, lim)
    check_switch(traj, ts, lim)
    assert traj.after.duration <= 1.1 * toppra_duration(traj, lim)


@pytest.mark.parametrize("fraction, order", [(0.48, 2), (0.49, 2), (0.53, 1)])
def test_replan_from_a_joint_inside_the_moving_ends_headroom(robots, lim, fraction, order):
    """The motion of test_replan.py's jerk tests at 0.48 T and 0.49 T (a joint at 0.99999 and
    0.99998 of its acceleration limit) and at 0.53 T (one at 0.999997 of its velocity limit):
    inside the 1e-4 the cells at a moving end keep from the limits.  Those cells keep half
    the state's own room instead (``failure.cell_margins``): with the full headroom the first
    sample points, 58 ns after the switch at 0.49 T, ask the acceleration to fall by 8e-5 of
    its limit there, 2.9x what the jerk limit allows; at 0.53 T the speed must fall by 1e-4
    before the second cell, 2.4e-4 of the path on, and the jerk limits need 7.8e-4."""
    panda = robots["panda"]
    rng = np.random.default_rng(2702)
    old = retime(JointPath.from_waypoints(panda.random_waypoints(3, rng, margin=0.2)), lim)
    ts = fraction * old.duration
    bound = lim.velocity if order == 1 else lim.acceleration
    assert np.abs(old(ts, order)[0] / bound).max() > 1 - 1e-4
    traj = jointtime.replan(old, ts, new_goals(panda, 13, 1), lim)
    check_switch(traj, ts, lim)
    assert traj.after.duration <= 1.1 * toppra_duration(traj, lim)


def test_replan_that_no_motion_can_leave_names_the_limit_the_state_rides(robots, lim):
    """At 0.46 T of the same motion (a joint at 0.99997 of its acceleration limit) the new
    path admits no motion from the switch state, by TOPP-RA (no jerk limits, so a superset of
    the motions) on it from the same start speed; the InfeasibleError names the joint whose
    acceleration, by central differences of the old motion's positions, is nearest its limit."""
    panda = robots["panda"]
    rng = np.random.default_rng(2702)
    old = retime(JointPath.from_waypoints(panda.random_waypoints(3, rng, margin=0.2)), lim)
    ts, h = 0.46 * old.duration, 1e-4
    acc = (old(ts + h)[0] - 2 * old(ts)[0] + old(ts - h)[0]) / h**2
    ratio = np.abs(acc) / lim.acceleration
    joint = int(np.argmax(ratio))
    assert ratio[joint] > 0.999
    W = new_goals(panda, 13, 1)
    sp = replan_path(old, ts, W, lim)
    with pytest.raises(jointtime.InfeasibleError):
        toppra_profile(sp.path, lim.without_jerk(), 2000, sp.start.speed)
    with pytest.raises(jointtime.InfeasibleError, match=f"start state uses 0.999[0-9]+ of the joint {joint} "
                                                        "acceleration limit"):
        jointtime.replan(old, ts, W, lim)


def test_retime_from_nearly_at_rest_along_a_slow_jet(lim):
    """State 12 of comparisons/replan.py: speed 1e-4 of the limits, accelerations up to 0.66 of
    them, a state path that leaves along a tangent of length 0.002 (the *slow* jet).  There the
    path acceleration causes a jerk ``3 q'' udot uddot`` that the path jerk can take back only
    along the tangent; a first guess that ignores it breaks the jerk limit 10x in the first
    cells, and the order-3 rows' trust region around it kept 12 elastic iterations from any
    feasible point (``guess.curvature_start``)."""
    q = np.array([-0.7340648758793826, 0.5795273613360017, 0.20644387647467788, -1.5653070637564497,
                  -1.5418027981454614, 1.3402397677770943, -0.013001472732542263])
    qd = np.array([-4.5841378732153790e-05, 1.9027288345768543e-05, 4.6761009486817143e-05,
                   -6.9574904610425774e-05, 1.4124437165596187e-04, -2.7455091460690740e-05,
                   -4.0737683423978189e-05])
    qdd = np.array([-2.0677302145474075, -0.21315231993161765, 0.8312570228792704, -5.712165577426069,
                    -0.09136168544043088, 5.353087833273005, -8.26047628935056])
    goals = np.array([
        [0.3500946599256898, -0.6577078198984072, -0.7697814395193316, -1.3028465554425732,
         0.29868567298548165, 0.7692508606551133, -1.3032531015226836],
        [-1.292005956984147, 0.41973030738126416, -1.228831917995676, -1.8355420302285403,
         -0.22615371096390868, 0.9513084118846105, -0.9262768993293329],
        [0.5846324994693364, 0.7489807475425558, -0.5624695431213613, -2.062098278566262,
         1.4574439345406687, 2.3187930362151077, -1.418821757214154]])
    traj = retime_from(q, qd, qdd, goals, lim)
    # the start state by one-sided differences of positions (switch_fd) ...
    tol = np.array([np.full(7, JUMP["position"]), np.full(7, JUMP["velocity"]),
                    JUMP["acceleration"] * lim.acceleration])
    got, err, _ = switch_fd.one_sided_limits(traj, 0.0, +1, tol, span=(0.0, traj.duration))
    assert np.abs(got[0] - q).max() <= 1e-9
    assert np.abs(got[1] - qd).max() <= 1e-6 + err[1].max()
    for name, r in fd_ratios(traj, lim).items():  # ... and the limits over the whole motion
        assert r <= 1 + TOL["limit"], (name, r)
    assert traj.duration <= 1.1 * toppra_duration(traj, lim)


def test_elastic_qp_is_the_shared_slack_minimum():
    """``loop.solve_elastic`` on rows with no common point: its slack is the least largest
    violation, as a linear programme (HiGHS) finds it, and its ``x`` meets every row within it."""
    rng = np.random.default_rng(5)
    n, m = 6, 40
    G = rng.normal(size=(m, n))
    h = rng.normal(size=m) - 3.0  # rows that a bounded x cannot all meet
    G = np.vstack([G, -G[:5]])
    h = np.r_[h, -h[:5] - 1.0]  # five pairs g x <= h_i and -g x <= -h_i - 1: empty
    A, b = sp.csr_matrix(np.ones((1, n))), np.array([0.5])
    P = sp.identity(n, format="csc") * 1e-3
    c = rng.normal(size=n)
    res, x, sigma = loop.solve_elastic(QPSolver(), P, c, A, b, sp.csr_matrix(G), h)
    assert res.status == "PIQP_SOLVED"
    rows = len(h)
    lp = linprog(np.r_[np.zeros(n), 1.0], A_ub=np.hstack([G, -np.ones((rows, 1))]), b_ub=h,
                 A_eq=np.c_[np.ones((1, n)), 0.0], b_eq=b, bounds=[(None, None)] * n + [(0, None)],
                 method="highs")
    assert lp.status == 0 and lp.fun >= 0.5  # (each pair needs 1 between them)
    assert sigma == pytest.approx(lp.fun, rel=1e-6, abs=1e-8)
    assert (G @ x - h).max() <= sigma + 1e-7
    assert abs(x.sum() - 0.5) <= 1e-8


def test_curvature_start_is_the_closed_form_at_constant_rho():
    """With ``udot uddot = 1 / rho`` held, ``d(udot^3)/du = 3 / rho``: at constant ``rho``
    ``udot^3 = sd^3 + 3 u / rho`` exactly, which the trapezoid rule reproduces; a resting end
    gets no cap (its rest ramp leaves it)."""
    u = np.r_[0.0, np.geomspace(1e-8, 1.0, 50)]
    got = guess.curvature_start(u, 0.01, np.full(len(u), 4.0))
    np.testing.assert_allclose(got, np.cbrt(0.01**3 + 0.75 * u), rtol=1e-12)
    assert np.isinf(guess.curvature_start(u, 0.0, np.ones(len(u)))).all()
    # a curvature along the tangent (rho = 0 at both nodes of a cell) leaves the speed free there
    rho = np.where(u > 0.5, 0.0, 1.0)
    cap = guess.curvature_start(u, 0.01, rho)
    first = np.flatnonzero(u > 0.5)[0]  # its cell has rho = 1 at the other node
    assert np.isfinite(cap[:first + 1]).all() and np.isinf(cap[first + 1:]).all()


def test_shed_distance_is_where_the_speed_has_fallen_by_the_headroom():
    """``failure.shed_distance``: the time at which ``udot_0 + uddot_0 t - j t^2 / 2`` first falls
    to ``(1 - h) udot_0`` (found here by bisection on a fine bracket), times ``udot_0``; the
    final end runs backwards in time; nothing at a resting end or without jerk limits."""
    h = 1e-4
    for sd, sdd, j in ((0.9, 0.45, 245.0), (0.48, -4.1, 221.0), (2.0, 0.0, 1e4)):
        lo, hi = 0.0, 10.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if sd + sdd * mid - 0.5 * j * mid**2 > (1 - h) * sd else (lo, mid)
        got = failure.shed_distance((sd, sdd, sd, -sdd), np.array([j, j]), h)
        np.testing.assert_allclose(got, sd * lo, rtol=1e-9)
    assert (failure.shed_distance((0.0, 0.0, 1.0, 0.0), np.array([100.0, np.inf]), h) == 0).all()
