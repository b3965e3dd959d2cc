"""Change course mid-motion: ``jointtime.replan`` and ``retime_from`` on seeded cases, against TOPP-RA.

Cases (``case(i)``, generator ``np.random.default_rng([seed, i])``): Panda and UR5 in turn,
every other Panda case with ``robot.controller_limits`` (libfranka's), the others with
``robot.limits`` (for the Panda both hold the same jerk limits; the UR5 has none); an old
rest-to-rest motion along a random 2-5 waypoint path; a switch time in turn at random, in
the start rest ramp, in the end rest ramp, at 1 % and at 99 % of the motion; 1-3 new
waypoints at random, every third case with a goal behind the direction of motion.  Each
case is checked by finite differences of positions sampled through the public
``traj(t)`` only: the jump of position, velocity and acceleration at the switch, by the
one-sided limits of ``oracles/switch_fd.py`` (one-sided cubics at steps ``1e-3 s / 2^i``,
Richardson's tableau over the finest four steps whose rounding stays within a quarter
of the bar, an error estimate from the tableau and the rounding) with two controls: the
old motion at the switch time without a switch (must report no jump) and the old
motion with an acceleration jump of 1e-4 of its limit added there (must report it);
also the single-step one-sided quartics at 1e-4 s and 1e-5 s the earlier reports used,
whose truncation error (about the jerk times the step) mixes with the jump; every limit
over the whole combined motion (central differences at 20,001 instants), and the peak
jerk within 10 ms after the switch against the old motion's within its first 10 ms
(third differences at 1e-5 s): how fast the acceleration changes after the switch
compared with a start from rest.  Per case it also retimes the
same new path with TOPP-RA from the same start speed (``toppra_profile``, 1000 grid
points, without jerk limits, which it cannot hold) and rest to rest with jointtime, and
times ``replan`` against that rest-to-rest ``retime`` (alternating, median of 3 each).  A second
part runs ``retime_from`` from random measured states (velocity and acceleration drawn
inside the limits, some at rest with an acceleration, some nearly at rest).  Writes
``results/replan.md``, ``results/replan.json`` and the figure ``results/replan.png``
(joint velocity and acceleration through one switch, jointtime against TOPP-RA).
``--only`` and ``--states`` run the listed replan cases and ``retime_from`` states alone
and print them (nothing is written).

    python comparisons/replan.py [--quick] [--cases 60] [--only 6,36] [--states 4,12]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the repository's oracles/
from common import comma_list, parse_args, provenance, robot, write_json, write_text  # noqa: E402

import jointtime  # noqa: E402
from jointtime import JointPath, retime  # noqa: E402
from jointtime.baselines import toppra_profile  # noqa: E402
from jointtime.replan import replan, replan_path, retime_from, state_path  # noqa: E402
from oracles.switch_fd import BAR, H0_VELOCITY, one_sided_limits, velocity_jumps, verdict  # noqa: E402
from oracles.switch_fd import jumps as limit_jumps  # noqa: E402

SWITCHES = ("random", "start ramp", "end ramp", "1 %", "99 %")
#: Steps [s] of the single-step one-sided finite differences at a switch: a controller's
#: period, and a tenth of it (each mixes a jump with its own truncation error, about the
#: jerk times the step; the sound measure is :func:`switch_fd.jumps`'s limit as the step
#: goes to 0, with its error bound).
FD_STEP, FD_FINE = 1e-4, 1e-5
#: The acceleration jump [of its limit] the oracle's control adds to the old motion at the
#: switch time, which the oracle must report.
CONTROL_JUMP = 1e-4
#: Window [s] after a switch over which the report reads how far the new motion's own
#: acceleration moves (a diagnosis of the "over" verdicts, not a check).
STEEP_WINDOW = 2e-5
#: Step [s] of the central differences of the limit check.
FD_LIMIT_STEP = 1e-4


# ------------------------------------------------------------------ oracles

def one_sided(traj, ts: float, side: int, h: float = FD_STEP) -> np.ndarray:
    """``(q, qdot, qddot)`` at ``ts`` from one side (``side = -1``: from ``t < ts``; ``+1``:
    from ``t >= ts``), shape (3, dof), from positions ``traj(t)`` only.

    The quartic through ``traj`` at ``ts + side h m``, ``m = 1..5`` on the left (no sample
    at ``ts``) and ``m = 0..4`` on the right, read at ``ts``: velocity error ``O(h^4)``,
    acceleration ``O(h^3)`` where the motion is smooth on that side.
    """
    m = np.arange(1, 6) if side < 0 else np.arange(5)
    x = side * h * m
    V = np.vander(x, 5, increasing=True)  # q(ts + x) = sum c_i x^i
    c = np.linalg.solve(V, traj(ts + x))
    return np.array([c[0], c[1], 2 * c[2]])


def switch_jumps(traj, ts: float, h: float = FD_STEP) -> np.ndarray:
    """``|jump|`` of position, velocity and acceleration of ``traj`` at ``ts``, shape (3, dof)."""
    return np.abs(one_sided(traj, ts, +1, h) - one_sided(traj, ts, -1, h))


def with_jump(traj, ts: float, da: np.ndarray):
    """Positions of ``traj`` plus ``da (t - ts)^2 / 2`` after ``ts``: the same motion with an
    acceleration jump of ``da`` at ``ts`` (the control of the continuity oracle)."""
    def f(t, order: int = 0):
        x = np.maximum(np.asarray(t, float) - ts, 0.0)[:, None]
        if order == 1:  # (its velocities, for switch_fd.velocity_jumps)
            return traj(t, 1) + da * x
        return traj(t) + 0.5 * da * x**2
    return f


def fd_limit_ratios(traj, limits, samples: int = 20001, h: float = FD_LIMIT_STEP) -> dict:
    """Worst ``|value| / limit`` by central differences of ``traj(t)`` over ``[h, T - h]``
    (``3 h`` for jerk): velocity, acceleration and, if limited, jerk."""
    T = traj.duration
    t = np.linspace(2 * h, T - 2 * h, samples)
    q = [traj(t + k * h) for k in (-2, -1, 0, 1, 2)]
    vel = (q[3] - q[1]) / (2 * h)
    acc = (q[3] - 2 * q[2] + q[1]) / h**2
    out = {"velocity": float((np.abs(vel) / limits.velocity).max()),
           "acceleration": float((np.abs(acc) / limits.acceleration).max())}
    if limits.jerk is not None:
        jerk = (q[4] - 2 * q[3] + 2 * q[1] - q[0]) / (2 * h**3)
        out["jerk"] = float((np.abs(jerk) / limits.jerk).max())
    return out


def peak_jerk(traj, t0: float, t1: float, h: float = 1e-5, samples: int = 2001) -> float:
    """Largest ``|qdddot_j|`` [rad/s^3] over ``[t0, t1]`` by third differences of ``traj(t)``
    (stencils ``t - 2h .. t + 2h`` kept inside the interval): how fast the acceleration
    changes there, resolved down to about ``h``."""
    t = np.linspace(t0 + 2 * h, t1 - 2 * h, samples)
    q = [traj(t + k * h) for k in (-2, -1, 1, 2)]
    return float(np.abs((q[3] - 2 * q[2] + 2 * q[1] - q[0]) / (2 * h**3)).max())


# ------------------------------------------------------------------ cases

def _inside(path, limits, margin: float = 0.0) -> bool:
    lo, hi = limits.position
    (qmin, _), (qmax, _) = path.position_extremes()
    return bool((qmin >= lo + margin).all() and (qmax <= hi - margin).all())


def ramp_end_time(traj, end: int) -> float:
    """Time [s] at which the old motion leaves (``end = 0``) or enters (1) its rest ramp:
    where ``s`` is ``ramp_fraction`` (2e-4) of the path from that end."""
    L = traj.path.length
    u0, uf = traj.path.interval
    target = u0 + 2e-4 * L if end == 0 else uf - 2e-4 * L
    lo, hi = 0.0, traj.duration
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if (traj.path_parameter(mid)[0] < target) == (end == 0):
            lo = mid
        else:
            hi = mid
    return lo if end == 0 else traj.duration - hi


def case(i: int, seed: int = 27):
    """Case ``i``: ``dict(robot, limits, old, ts, switch, goal_behind, waypoints)``."""
    rng = np.random.default_rng([seed, i])
    name = ("panda", "ur5")[i % 2]
    rb = robot(name)
    jerk = name == "panda" and (i // 2) % 2 == 1
    lim = rb.controller_limits if jerk else rb.limits
    old = retime(JointPath.from_waypoints(rb.random_waypoints(int(rng.integers(2, 6)), rng, margin=0.15)), lim)
    T = old.duration
    kind = SWITCHES[(i // 2) % len(SWITCHES)]
    if kind == "random":
        ts = rng.uniform(0.02, 0.98) * T
    elif kind == "start ramp":
        ts = rng.uniform(0.05, 0.95) * ramp_end_time(old, 0)
    elif kind == "end ramp":
        ts = T - rng.uniform(0.05, 0.95) * ramp_end_time(old, 1)
    else:
        ts = (0.01 if kind == "1 %" else 0.99) * T
    behind = i % 3 == 2
    q = old(ts)[0]
    qd = old(ts, 1)[0]
    lo, hi = np.maximum(rb.lower, -np.pi), np.minimum(rb.upper, np.pi)
    pad = 0.15 * (hi - lo)
    for _ in range(200):
        n = int(rng.integers(1, 4))
        W = rng.uniform(lo + pad, hi - pad, size=(n, rb.dof))
        if behind:  # the goal behind the arm: along -qd, 0.3-1 rad away
            e = qd / max(np.linalg.norm(qd), 1e-300)
            W[-1] = np.clip(q - rng.uniform(0.3, 1.0) * e + 0.1 * rng.normal(size=rb.dof), lo + pad, hi - pad)
            if n > 1:
                W = W[[-1]]  # one goal only: behind means the first waypoint too
        # keep goals whose new path stays in the joint ranges (a path that leaves them is
        # refused by retime whatever the start state; not what this run measures)
        try:
            if _inside(replan_path(old, ts, W, lim).path, lim, 1e-6):
                break
        except jointtime.JointtimeError:
            continue
    else:
        raise RuntimeError(f"case {i}: no new goal in 200 draws whose path stays in the joint ranges")
    return dict(index=i, robot=name, limits=lim, old=old, ts=ts, switch=kind, behind=behind, waypoints=W,
                jerk=lim.jerk is not None)


def random_state(i: int, seed: int = 270):
    """A measured state for ``retime_from``: ``dict(robot, limits, q, qd, qdd, waypoints, kind)``.

    Kinds in turn: moving (velocity up to 60 % and acceleration up to 80 % of the limits,
    each joint at random), at rest with an acceleration, nearly at rest (speed 1e-4 of
    that), moving with the goal behind.
    """
    rng = np.random.default_rng([seed, i])
    name = ("panda", "ur5")[i % 2]
    rb = robot(name)
    jerk = name == "panda" and (i // 2) % 2 == 1
    lim = rb.controller_limits if jerk else rb.limits
    kind = ("moving", "rest + acceleration", "nearly at rest", "behind")[(i // 2) % 4]
    lo, hi = np.maximum(rb.lower, -np.pi), np.minimum(rb.upper, np.pi)
    pad = 0.2 * (hi - lo)
    for _ in range(200):
        q = rng.uniform(lo + pad, hi - pad)
        qd = rng.uniform(-0.6, 0.6, rb.dof) * lim.velocity
        qdd = rng.uniform(-0.8, 0.8, rb.dof) * lim.acceleration
        if kind == "rest + acceleration":
            qd = 0 * qd
        elif kind == "nearly at rest":
            qd = 1e-4 * qd
        n = int(rng.integers(1, 4))
        W = rng.uniform(lo + pad, hi - pad, size=(n, rb.dof))
        if kind == "behind":
            W = np.clip(q - rng.uniform(0.3, 1.0) * qd / np.linalg.norm(qd), lo + pad, hi - pad)[None]
        try:
            sp = state_path(q, qd, qdd, W, limits=lim)
        except jointtime.JointtimeError:
            continue
        if _inside(sp.path, lim, 1e-6):
            break
    else:
        raise RuntimeError(f"state {i}: no goal in 200 draws whose path stays in the joint ranges")
    return dict(index=i, robot=name, limits=lim, q=q, qd=qd, qdd=qdd, waypoints=W, kind=kind,
                jerk=lim.jerk is not None)


def toppra_duration(sp, limits) -> float:
    """TOPP-RA (1000 grid points) on the new path from the same start speed, without jerk limits.

    Called through :func:`jointtime.baselines.toppra_profile`, not ``retime(method="toppra")``:
    retime first checks the start state with the path acceleration TOPP-RA can impose,
    zero, and a state whose tangential acceleration cancels part of ``q'' udot^2`` can
    break a limit at ``uddot = 0`` (TOPP-RA itself picks its first ``uddot``).
    """
    return toppra_profile(sp.path, limits.without_jerk(), 1000, sp.start.speed)[0].duration


def run_case(c: dict, repeats: int = 3) -> dict:
    """Replan case ``c``; the checks, TOPP-RA from the same start speed and the wall times."""
    lim, old, ts, W = c["limits"], c["old"], c["ts"], c["waypoints"]
    row = dict(index=c["index"], robot=c["robot"], jerk=c["jerk"], switch=c["switch"], behind=c["behind"],
               ts=ts, T_old=old.duration)
    try:
        traj = replan(old, ts, W, lim)
    except jointtime.JointtimeError as e:
        return {**row, "ok": False, "error": f"{type(e).__name__}: {e}"}
    sp = traj.info.details["state_path"]
    jumps = switch_jumps(traj, ts)
    floor = switch_jumps(old, ts)  # the same stencils on the unswitched motion: their own error
    fine = switch_jumps(traj, ts, FD_FINE)
    row.update(ok=True, new_duration=traj.after.duration, brake=sp.brake, start_speed=sp.start.speed,
               jump_q=float(jumps[0].max()), jump_v=float(jumps[1].max()),
               jump_a=float((jumps[2] / lim.acceleration).max()),
               floor_v=float(floor[1].max()), floor_a=float((floor[2] / lim.acceleration).max()),
               fine_q=float(fine[0].max()), fine_v=float(fine[1].max()),
               fine_a=float((fine[2] / lim.acceleration).max()),
               fd=fd_limit_ratios(traj, lim), own=traj.limit_ratio())
    # the sound measure: one-sided limits as the step goes to 0 (switch_fd), with error
    # bounds; its controls on the old motion at the same time, without a switch (must
    # report ~0) and with an added acceleration jump of CONTROL_JUMP (must report it)
    span = (0.0, old.duration)
    row["limit"] = limit_jumps(traj, ts, lim.acceleration, span=(0.0, traj.duration))
    row["control"] = limit_jumps(old, ts, lim.acceleration, span=span)
    # (diagnosis, not the check: how far the new motion's own acceleration moves in the
    # first STEEP_WINDOW after the switch, which the oracle's finest step cannot split)
    own = traj(np.array([ts, ts + STEEP_WINDOW]), 2)
    row["own_change"] = float((np.abs(own[1] - own[0]) / lim.acceleration).max())
    row["control_jump"] = limit_jumps(with_jump(old, ts, CONTROL_JUMP * lim.acceleration), ts, lim.acceleration,
                                      span=span)
    # the second reading: the acceleration jump from the sampled velocities (nanosecond
    # steps), with the same two controls
    row["velocity_fd"] = velocity_jumps(traj, ts, lim.acceleration, span=(0.0, traj.duration))
    row["velocity_fd_control"] = velocity_jumps(old, ts, lim.acceleration, span=span)
    row["velocity_fd_control_jump"] = velocity_jumps(with_jump(old, ts, CONTROL_JUMP * lim.acceleration), ts,
                                                     lim.acceleration, span=span)
    # how fast the acceleration changes in the first 10 ms after the switch, against the
    # first 10 ms of the old motion's own start from rest (its rest ramp)
    window = min(1e-2, 0.5 * traj.after.duration, 0.5 * old.duration)
    row.update(jerk_switch=peak_jerk(traj, ts, ts + window), jerk_rest=peak_jerk(old, 0.0, window))
    top = toppra_duration(sp, lim)
    row["toppra"] = top
    row["ratio_toppra"] = traj.after.duration / top
    # wall time: replan against a rest-to-rest retime of the same new path, alternating
    t_re, t_rest = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        replan(old, ts, W, lim)
        t_re.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        try:
            retime(sp.path, lim)
        except jointtime.JointtimeError as e:  # a rest-to-rest retime of the path can fail on its own
            row["rest_error"] = f"{type(e).__name__}: {e}"
        t_rest.append(time.perf_counter() - t0)
    row.update(wall=float(np.median(t_re)), wall_rest=float(np.median(t_rest)))
    return row


def run_state(c: dict) -> dict:
    """``retime_from`` case ``c``: start errors by finite differences and the limit check."""
    lim = c["limits"]
    row = dict(index=c["index"], robot=c["robot"], jerk=c["jerk"], kind=c["kind"])
    try:
        traj = retime_from(c["q"], c["qd"], c["qdd"], c["waypoints"], lim)
    except jointtime.JointtimeError as e:
        return {**row, "ok": False, "error": f"{type(e).__name__}: {e}"}
    want = np.array([c["q"], c["qd"], c["qdd"]])
    err = np.abs(one_sided(traj, 0.0, +1) - want)
    tol = np.array([np.full(lim.dof, BAR["position"]), np.full(lim.dof, BAR["velocity"]),
                    BAR["acceleration"] * lim.acceleration])
    lim_v, lim_e, lim_h = one_sided_limits(traj, 0.0, +1, tol, span=(0.0, traj.duration))
    d = np.abs(lim_v - want)
    d[2], lim_e[2] = d[2] / lim.acceleration, lim_e[2] / lim.acceleration
    limit = {k: (float(d[n].max()), float(lim_e[n].max()), float(lim_h[n, np.argmax(d[n])]))
             for n, k in enumerate(BAR)}
    fine = np.abs(one_sided(traj, 0.0, +1, FD_FINE) - want)
    # the second reading: the start acceleration from the sampled velocities (switch_fd.velocity_jumps)
    tol_v = np.array([np.full(lim.dof, BAR["velocity"]), BAR["acceleration"] * lim.acceleration,
                      np.full(lim.dof, np.inf)])
    vv, ve, vh = one_sided_limits(lambda t: traj(t, 1), 0.0, +1, tol_v, h0=H0_VELOCITY, span=(0.0, traj.duration))
    va, vae = np.abs(vv[1] - c["qdd"]) / lim.acceleration, ve[1] / lim.acceleration
    j = int(np.argmax(va))
    velocity_fd = {"acceleration": (float(va[j]), float(vae.max()), float(vh[1, j])),
                   "consistent": bool((np.abs(vv[0] - c["qd"]) <= ve[0] + BAR["velocity"]).all()),
                   "mismatch": (float(np.abs(vv[0] - c["qd"]).max()), float(ve[0].max()))}
    sp = traj.info.details["state_path"]
    top = toppra_duration(sp, lim)
    return {**row, "ok": True, "jet": sp.start.kind, "brake": sp.brake, "duration": traj.duration,
            "ratio_toppra": traj.duration / top,
            "jump_q": float(err[0].max()), "jump_v": float(err[1].max()),
            "jump_a": float((err[2] / lim.acceleration).max()), "fd": fd_limit_ratios(traj, lim),
            "fine_q": float(fine[0].max()), "fine_v": float(fine[1].max()),
            "fine_a": float((fine[2] / lim.acceleration).max()), "limit": limit, "velocity_fd": velocity_fd,
            "jerk_switch": peak_jerk(traj, 0.0, min(1e-2, 0.5 * traj.duration)),
            "own": traj.limit_ratio()}


def figure(c: dict, path: Path) -> None:
    """Joint velocity and acceleration through the switch of case ``c``: the old motion,
    the replanned one, and TOPP-RA on the same new path from the same start speed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lim, old, ts = c["limits"], c["old"], c["ts"]
    traj = replan(old, ts, c["waypoints"], lim)
    sp = traj.info.details["state_path"]
    law, _ = toppra_profile(sp.path, lim.without_jerk(), 1000, sp.start.speed)
    top = jointtime.Trajectory(sp.path, law, lim.without_jerk(), traj.info)
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    t_old = np.linspace(0, old.duration, 2000)
    t_new = np.linspace(0, traj.duration, 4000)
    t_top = np.linspace(0, top.duration, 2000)
    joints = np.argsort(-np.abs(old(ts, 2)[0]) / lim.acceleration)[:3]
    for ax, order, unit in ((axes[0], 1, "rad/s"), (axes[1], 2, "rad/s$^2$")):
        for n, j in enumerate(joints):
            col = f"C{n}"
            ax.plot(t_old, old(t_old, order)[:, j], color=col, lw=0.8, ls=":", alpha=0.7)
            ax.plot(t_new, traj(t_new, order)[:, j], color=col, lw=1.5, label=f"joint {j + 1}: jointtime replan")
            ax.plot(ts + t_top, top(t_top, order)[:, j], color=col, lw=0.8, ls="--",
                    label=f"joint {j + 1}: TOPP-RA, same start speed")
        ax.axvline(ts, color="k", lw=0.6)
        ax.set_ylabel(("velocity", "acceleration")[order - 1] + f" [{unit}]")
    axes[0].set_title(f"{c['robot']}: switch at t = {ts:.3f} s (dotted: the old motion)")
    axes[1].set_xlabel("t [s]")
    axes[0].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(f"wrote {path}")


def _velocity_summary(ok: list, names: dict) -> list[str]:
    """The acceleration at the switch read from the sampled velocities (switch_fd.velocity_jumps)."""
    def verdict_a(j):
        jump, err, _ = j["acceleration"]
        bar = BAR["acceleration"]
        return "over" if jump - err > bar else ("within" if jump + err <= bar else "undecided")
    vf = [r["velocity_fd"] for r in ok]
    ver = [verdict_a(j) for j in vf]
    steps = np.array([j["acceleration"][2] for j in vf])
    lines = [f"  - the acceleration from the sampled velocities traj(t, 1) (oracles/switch_fd.py velocity_jumps: "
             f"the same one-sided cubics and Richardson on velocities, steps {H0_VELOCITY:g} s / 2^i, read at "
             f"{steps.min():.1e}-{steps.max():.1e} s): jump at most {max(j['acceleration'][0] for j in vf):.2e} of "
             f"the limit (error at most {max(j['acceleration'][1] for j in vf):.1e}); {ver.count('within')} within "
             f"1e-4 of the limit, {ver.count('undecided')} undecided, {ver.count('over')} over"
             + ("" if ver.count("within") == len(ver) else
                ": " + ", ".join(names[r["index"]] for r, v in zip(ok, ver) if v != "within"))]
    lines.append(f"    - the velocity samples are the positions' derivative there (one-sided velocity of each side by "
                 f"both readings, within their errors + 1e-6 rad/s): {sum(j['consistent'] for j in vf)} of {len(vf)}; "
                 f"largest difference {max(j['mismatch'][0] for j in vf):.1e} rad/s")
    if "velocity_fd_control" in ok[0]:
        cv = [verdict_a(r["velocity_fd_control"]) for r in ok]
        kj = [r["velocity_fd_control_jump"]["acceleration"] for r in ok]
        lines.append(f"    - controls: on the old motion at the switch time, no switch: {cv.count('within')} within, "
                     f"{cv.count('undecided')} undecided, {cv.count('over')} over; with an added acceleration jump of "
                     f"{CONTROL_JUMP:g} of the limit: reported {min(j for j, _, _ in kj):.3e}-"
                     f"{max(j for j, _, _ in kj):.3e}, within the error in "
                     f"{sum(abs(j - CONTROL_JUMP) <= e for j, e, _ in kj)} of {len(kj)}")
    return lines


def _summary(rows: list, label: str, key_t: str | None) -> list[str]:
    ok = [r for r in rows if r["ok"]]
    lines = [f"- {label}: {len(ok)} of {len(rows)} returned a trajectory"]
    if not ok:
        return lines
    worst = {k: max(r[k] for r in ok) for k in ("jump_q", "jump_v", "jump_a")}
    lines.append(f"  - at the switch, single-step quartic one-sided differences at {FD_STEP:g} s: position {worst['jump_q']:.2e} rad, "
                 f"velocity {worst['jump_v']:.2e} rad/s, acceleration {worst['jump_a']:.2e} of its limit (worst)")
    for key, h in (("jump", FD_STEP), ("fine", FD_FINE)):  # single steps (truncation included)
        bad = [r for r in ok if r[f"{key}_q"] > 1e-9 or r[f"{key}_v"] > 1e-6 or r[f"{key}_a"] > 1e-4]
        lines.append(f"  - single-step quartic one-sided differences at {h:g} s: {len(ok) - len(bad)} of {len(ok)} within 1e-9 rad, 1e-6 "
                     "rad/s and 1e-4 of the acceleration limit" + (
                         ": over them " + ", ".join(f"{r['index']} ({r.get('switch', r.get('kind'))})" for r in bad)
                         if bad else ""))
    ver = {r["index"]: verdict(r["limit"]) for r in ok}
    names = {r["index"]: f"{r['index']} ({r.get('switch', r.get('kind'))})" for r in ok}
    wl = {k: max(ok, key=lambda r: r["limit"][k][0])["limit"][k] for k in BAR}
    steps = np.array([r["limit"]["acceleration"][2] for r in ok])
    lines.append("  - one-sided limits as the step goes to 0 (oracles/switch_fd.py: one-sided cubics at steps "
                 "1e-3 s / 2^i, Richardson over the finest four whose rounding stays within a quarter of the bar; "
                 "error: the tableau's changes plus the positions' rounding): "
                 + ", ".join(f"{k} {j:.2e} (error {e:.1e})" for k, (j, e, _) in wl.items())
                 + f" (worst jump); the acceleration read at steps {steps.min():.1e}-{steps.max():.1e} s")
    steep = {r["index"]: r.get("own_change") for r in ok}
    ctrl = {r["index"]: verdict(r["control"]) if "control" in r else None for r in ok}
    for v in ("within", "undecided", "over"):
        idx = [i for i, x in ver.items() if x == v]
        what = {"within": "within the bar (1e-9 rad, 1e-6 rad/s, 1e-4 of the acceleration limit; jump + error)",
                "undecided": "undecided (the error straddles the bar)",
                "over": "over the bar (jump - error)"}[v]
        lines.append(f"    - {what}: {len(idx)}"
                     + (": " + ", ".join(names[i] + (f" [{steep[i]:.1e}, control {ctrl[i]}]" if steep[i] is not None
                                                     else "") for i in idx) if idx and v != "within" else ""))
    if any(v is not None for v in steep.values()):
        lines.append(f"    - [in brackets: how far the new motion's own acceleration moves in the first "
                     f"{STEEP_WINDOW * 1e6:g} us after the switch, of its limit (a diagnosis from traj(t, 2), not "
                     "the check), and the oracle's verdict on the old motion at the same time (no switch)]")
    if "control" in ok[0]:
        cj = [r["control"]["acceleration"] for r in ok]
        kj = [r["control_jump"]["acceleration"] for r in ok]
        cv = [verdict(r["control"]) for r in ok]
        lines.append(f"  - its control on the old motion at the switch time, no switch: acceleration jump at most "
                     f"{max(j for j, _, _ in cj):.2e} of the limit (error at most {max(e for _, e, _ in cj):.1e}); "
                     f"{cv.count('within')} within, {cv.count('undecided')} undecided, {cv.count('over')} over")
        lines.append(f"  - its control with an added acceleration jump of {CONTROL_JUMP:g} of the limit at the switch "
                     f"time: reported {min(j for j, _, _ in kj):.3e}-{max(j for j, _, _ in kj):.3e}; the added jump "
                     f"within the error in {sum(abs(j - CONTROL_JUMP) <= e for j, e, _ in kj)} of {len(kj)}")
    if "velocity_fd" in ok[0]:
        lines.extend(_velocity_summary(ok, names))
    if "floor_v" in ok[0]:
        lines.append(f"  - the same stencils on the old motion without a switch: velocity "
                     f"{max(r['floor_v'] for r in ok):.2e} rad/s, acceleration {max(r['floor_a'] for r in ok):.2e} "
                     "of its limit (their own error)")
    if "jerk_rest" in ok[0]:
        js = np.array([r["jerk_switch"] / r["jerk_rest"] for r in ok])
        lines.append(f"  - peak jerk within 10 ms after the switch / within the old motion's first 10 ms (its rest "
                     f"ramp), third differences at 1e-5 s: median {np.median(js):.3g}, range {js.min():.3g}-"
                     f"{js.max():.3g}; {int((js > 10).sum())} cases above 10")
    elif "jerk_switch" in ok[0]:
        js = np.array([r["jerk_switch"] for r in ok])
        lines.append(f"  - peak jerk within 10 ms of the start, third differences at 1e-5 s: median {np.median(js):.3g} "
                     f"rad/s^3, range {js.min():.3g}-{js.max():.3g}")
    fd = {k: max(r["fd"].get(k, 0.0) for r in ok) for k in ("velocity", "acceleration", "jerk")}
    lines.append("  - worst |value| / limit over the whole motion by central differences: "
                 + ", ".join(f"{k} {v:.6f}" for k, v in fd.items() if v > 0))
    for jerk in (False, True):
        rt = np.array([r["ratio_toppra"] for r in ok if r["jerk"] == jerk])
        if rt.size:
            lines.append(f"  - {'with' if jerk else 'without'} jerk limits ({rt.size}): duration / TOPP-RA (same "
                         f"new path, same start speed): median {np.median(rt):.4f}, range {rt.min():.4f}-"
                         f"{rt.max():.4f}")
    if key_t:
        w = np.array([r["wall"] / r["wall_rest"] for r in ok])
        lines.append(f"  - wall time replan / rest-to-rest retime of the same new path: median {np.median(w):.2f} "
                     f"(worst {w.max():.2f}); medians {np.median([r['wall'] for r in ok]) * 1e3:.1f} ms vs "
                     f"{np.median([r['wall_rest'] for r in ok]) * 1e3:.1f} ms")
    return lines


def main(argv=None) -> int:
    def extra(p):
        p.add_argument("--cases", type=int, default=60)
        p.add_argument("--only", type=comma_list(int), default=None,
                       help="replan cases to run, e.g. 6,36 (prints, writes nothing)")
        p.add_argument("--states", type=comma_list(int), default=None,
                       help="retime_from states to run, e.g. 4,12 (prints, writes nothing)")
    args = parse_args(__doc__.splitlines()[0], argv, extra)
    n = 10 if args.quick else args.cases
    subset = args.only is not None or args.states is not None
    rows, states = [], []
    for i in (args.only or ()) if subset else range(n):
        c = case(i)
        r = run_case(c)
        rows.append(r)
        print(i, r["robot"], "jerk" if r["jerk"] else "", r["switch"], "behind" if r["behind"] else "",
              "ok" if r["ok"] else r["error"][:200],
              *([f"jumps {r['jump_q']:.1e} {r['jump_v']:.1e} {r['jump_a']:.1e}",
                 f"fd {max(r['fd'].values()):.6f}", f"/toppra {r['ratio_toppra']:.4f}",
                 f"limit {verdict(r['limit'])} a {r['limit']['acceleration'][0]:.1e}+-{r['limit']['acceleration'][1]:.1e}",
                 f"from velocities a {r['velocity_fd']['acceleration'][0]:.1e}+-{r['velocity_fd']['acceleration'][1]:.1e}",
                 f"control a {r['control']['acceleration'][0]:.1e} jump {r['control_jump']['acceleration'][0]:.2e}",
                 f"jerk {r['jerk_switch']:.3g}/{r['jerk_rest']:.3g}",
                 f"wall {r['wall'] * 1e3:.0f}/{r['wall_rest'] * 1e3:.0f} ms"] if r["ok"] else []), flush=True)
        if i == 0 and not subset:
            figure(c, args.out / "replan.png")
    for i in (args.states or ()) if subset else range(n):
        r = run_state(random_state(i))
        states.append(r)
        print("state", i, r["robot"], r["kind"], "ok" if r["ok"] else r["error"][:200],
              *([r["jet"], f"jumps {r['jump_q']:.1e} {r['jump_v']:.1e} {r['jump_a']:.1e}",
                 f"limit {verdict(r['limit'])} a {r['limit']['acceleration'][0]:.1e}+-{r['limit']['acceleration'][1]:.1e}",
                 f"from velocities a {r['velocity_fd']['acceleration'][0]:.1e}+-{r['velocity_fd']['acceleration'][1]:.1e}",
                 f"fd {max(r['fd'].values()):.6f}", f"/toppra {r['ratio_toppra']:.4f}"] if r["ok"] else []),
              flush=True)
    if subset:
        return 0
    lines = ["# Replanning mid-motion", "", provenance("replan.py", args.argv), "",
             *_summary(rows, "replan", "wall"), *_summary(states, "retime_from (random measured states)", None)]
    fails = [r for r in rows + states if not r["ok"]]
    if fails:
        lines += ["", "Failures:", ""] + [
            f"- {'retime_from state' if 'kind' in r else 'replan case'} {r['index']} ({r['robot']}"
            f"{', jerk limits' if r['jerk'] else ''}, {r.get('switch', r.get('kind'))}): {r['error'][:300]}"
            for r in fails]
    write_text(args.out / "replan.md", "\n".join(lines))
    write_json(args.out / "replan.json", {"replan": rows, "retime_from": states})
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
