"""Tool-frame limits: jointtime against Drake's Toppra on the same paths and limits.

Panda (frame ``panda_hand``) and UR5 (``tool0``) paths through 3-5 random waypoints, joint
limits from ``robots/``.  Speed cases: a tool speed limit of 0.25 m/s and of 1.0 m/s;
acceleration cases: 0.5 m/s^2 on each world axis of the tool's acceleration (the form of
Drake's ``AddFrameAccelerationLimit``) with 1.0 m/s on its speed.  Only cases where the
frame limit binds (the path is slower with it than without) are counted.  Drake's
``Toppra`` gets the same path (our quintic B-spline as a ``BsplineTrajectory``, exact), the
same joint limits and ``AddFrameTranslationalSpeedLimit`` / ``AddFrameAccelerationLimit``,
on a uniform grid of 1000 points.  Each result's worst tool speed and acceleration come
from finite differences of the frame's positions (Pinocchio's forward kinematics) at
20001 instants, for both methods.  Wall times: jointtime's ``retime`` with and without the
frame limit, alternating on each path (median of 3 each).  The polygon that holds the
acceleration norm (``FrameLimit(acceleration=...)``, 0.5 m/s^2) is priced on the
acceleration paths: its duration against a 512-gon's (the exact norm to 1.9e-5) and the
circumscribed polygon's (a relaxation), which bracket the exact norm's.  The figure: tool
speed over time on the first speed case.

    python comparisons/frames.py [--quick] [--paths 13]
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from common import md_table, parse_args, provenance, robot, write_json, write_text

from jointtime import JointPath, Limits, retime
from jointtime.frames import FrameAcceleration, FrameLimit
from jointtime.robots import _urdf_root

TOOL = {"panda": "panda_hand", "ur5": "tool0"}
URDF = {"panda": "panda_description/urdf/panda.urdf", "ur5": "ur_description/urdf/ur5_robot.urdf"}
INSTANTS = 20001
GRID = 1000
SPEEDS = (0.25, 1.0)
AXIS_ACC, ACC_SPEED = 0.5, 1.0


def tool_motion(model, frame, q, t):
    """Worst speed [m/s], acceleration norm [m/s^2] and per-axis acceleration [m/s^2] of
    ``frame``: finite differences of its positions at joint positions ``q`` (N, nv), times ``t``."""
    data, fid = model.createData(), model.getFrameId(frame)
    p = np.empty((len(q), 3))
    for i, qi in enumerate(q):
        pin.forwardKinematics(model, data, qi)
        p[i] = pin.updateFramePlacement(model, data, fid).translation
    dt = np.diff(t)
    v = np.linalg.norm(np.diff(p, axis=0), axis=1) / dt
    acc = (p[2:] - 2.0 * p[1:-1] + p[:-2]) / (dt[1:, None] * dt[:-1, None])
    return v, np.linalg.norm(acc, axis=1), np.abs(acc).max(axis=1)


def drake_plant(name: str):
    """A Drake ``MultibodyPlant`` of the arm from the same URDF, without geometry, base welded,
    the joints jointtime locks (Panda's fingers) fixed."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    text = (_urdf_root() / URDF[name]).read_text()
    text = re.sub(r"<(visual|collision)\b.*?</\1>", "", text, flags=re.S)
    for j in ("panda_finger_joint1", "panda_finger_joint2"):
        text = re.sub(rf'(<joint\s+name="{j}"\s+type=")prismatic"', r'\1fixed"', text)
    plant = MultibodyPlant(0.0)
    models = Parser(plant).AddModelsFromString(text, "urdf")
    children = {plant.get_joint(j).child_body().name() for j in plant.GetJointIndices(models[0])}
    root = [plant.get_body(b) for b in plant.GetBodyIndices(models[0]) if plant.get_body(b).name() not in children]
    if root:  # (a URDF whose root link is "world" is attached to Drake's world already)
        plant.WeldFrames(plant.world_frame(), root[0].body_frame())
    plant.Finalize()
    return plant


def drake_path(path: JointPath):
    """Our path as Drake's ``BsplineTrajectory`` (same knots and control points, exact)."""
    from pydrake.math import BsplineBasis
    from pydrake.trajectories import BsplineTrajectory

    spl = path._spline  # (scipy BSpline; jointtime evaluates its piecewise polynomials)
    k = spl.k
    n = len(spl.t) - k - 1
    basis = BsplineBasis(k + 1, list(spl.t))
    return BsplineTrajectory(basis, [np.asarray(c, dtype=float).reshape(-1, 1) for c in spl.c[:n]])


def drake_toppra(plant, path: JointPath, rb, frame, speed=None, axis_acc=None):
    """Drake's Toppra on the path: ``(duration, wall, s(t) or None)``."""
    from pydrake.multibody.optimization import Toppra

    traj = drake_path(path)
    grid = np.linspace(traj.start_time(), traj.end_time(), GRID)
    t0 = time.perf_counter()
    tp = Toppra(traj, plant, grid)
    v, a = rb.limits.velocity, rb.limits.acceleration
    tp.AddJointVelocityLimit(-v, v)
    tp.AddJointAccelerationLimit(-a, a)
    F = plant.GetFrameByName(frame)
    if speed is not None:
        tp.AddFrameTranslationalSpeedLimit(F, speed)
    if axis_acc is not None:
        big = 1e6  # (the angular part unbounded)
        tp.AddFrameAccelerationLimit(F, np.r_[np.full(3, -big), np.full(3, -axis_acc)],
                                     np.r_[np.full(3, big), np.full(3, axis_acc)])
    s = tp.SolvePathParameterization()
    wall = time.perf_counter() - t0
    if s is None:
        return None, wall, None
    return s.end_time() - s.start_time(), wall, s


def _limits(rb, **frame) -> Limits:
    return Limits(rb.limits.velocity, rb.limits.acceleration, position=rb.limits.position, model=rb.model,
                  frames=[FrameLimit(TOOL[rb.name], **frame)])


def _best_of(fn, n=3):
    best, out = np.inf, None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def _median_wall(fn, n=3):
    walls = []
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        walls.append(time.perf_counter() - t0)
    return out, float(np.median(walls))


def run_case(rb, plant, path, kind, value):
    frame = TOOL[rb.name]
    if kind == "speed":
        lim, dk = _limits(rb, speed=value), dict(speed=value)
        bound_v, bound_a = value, None
    else:
        lim, dk = _limits(rb, speed=ACC_SPEED, axis_acceleration=value), dict(speed=ACC_SPEED, axis_acc=value)
        bound_v, bound_a = ACC_SPEED, value
    # wall times side by side: with and without the frame limit, alternating
    walls, free_walls = [], []
    for _ in range(3):
        t0 = time.perf_counter()
        ours = retime(path, lim)
        walls.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        free = retime(path, rb.limits)
        free_walls.append(time.perf_counter() - t0)
    T_d, wall_d, s = drake_toppra(plant, path, rb, frame, **dk)
    t = np.linspace(0.0, ours.duration, INSTANTS)
    v, a, ax = tool_motion(rb.model, frame, ours(t), t)
    row = dict(robot=rb.name, kind=kind, value=value, duration=ours.duration, free_duration=free.duration,
               binding=bool(ours.duration > free.duration * (1 + 1e-3)),
               speed_ratio=float(v.max() / bound_v),
               axis_acc_ratio=float(ax.max() / bound_a) if bound_a else None,
               wall=float(np.median(walls)), free_wall=float(np.median(free_walls)),
               drake_duration=T_d, drake_wall=wall_d)
    if s is not None:
        td = np.linspace(s.start_time(), s.end_time(), INSTANTS)
        u = np.clip(np.array([s.value(x)[0, 0] for x in td]), *path.interval)
        vd, _, axd = tool_motion(rb.model, frame, path(u), td - td[0])
        row.update(drake_speed_ratio=float(vd.max() / bound_v),
                   drake_axis_acc_ratio=float(axd.max() / bound_a) if bound_a else None,
                   ratio=ours.duration / T_d)
        row["_curves"] = (t, v, td - td[0], vd)
    return row


def polygon_price(rb, path, amax):
    """Durations with the inscribed polygon (the library's), a 512-gon (inscribed, within
    ``cos(pi/512) = 1 - 1.9e-5`` of the disc: the exact norm to that much) and the circumscribed
    32-gon (each side at ``amax``: contains the disc, a relaxation); the exact norm's lies
    between the last two."""
    frame = TOOL[rb.name]
    inner = retime(path, _limits(rb, acceleration=amax))
    fine = retime(path, list(rb.limits.constraints) + [FrameAcceleration(rb.model, frame, amax, pairs=256)])
    tf = np.linspace(0.0, fine.duration, INSTANTS)
    _, af, _ = tool_motion(rb.model, frame, fine(tf), tf)
    outer_lim = FrameAcceleration(rb.model, frame, amax)
    outer_lim.shrink = 1.0
    outer = retime(path, list(rb.limits.constraints) + [outer_lim])
    t = np.linspace(0.0, inner.duration, INSTANTS)
    _, a, _ = tool_motion(rb.model, frame, inner(t), t)
    to = np.linspace(0.0, outer.duration, INSTANTS)
    _, ao, _ = tool_motion(rb.model, frame, outer(to), to)
    return dict(robot=rb.name, inner=inner.duration, fine=fine.duration, outer=outer.duration,
                price=inner.duration / outer.duration, price_fine=inner.duration / fine.duration,
                inner_acc_ratio=float(a.max() / amax), fine_acc_ratio=float(af.max() / amax),
                outer_acc_ratio=float(ao.max() / amax),
                free=retime(path, rb.limits).duration)


def _stats(x):
    x = np.asarray([v for v in x if v is not None], dtype=float)
    return f"{np.median(x):.4f} ({x.min():.4f}-{x.max():.4f})" if len(x) else "n/a"


def figure(row, out: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, v, td, vd = row["_curves"]
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.plot(0.5 * (t[1:] + t[:-1]), v, label=f"jointtime ({row['duration']:.3f} s)")
    ax.plot(0.5 * (td[1:] + td[:-1]), vd, "--", label=f"Drake Toppra, {GRID} points ({row['drake_duration']:.3f} s)")
    ax.axhline(row["value"], color="k", lw=0.8, ls=":", label=f"limit {row['value']} m/s")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"|v| of {TOOL[row['robot']]} [m/s]")
    ax.legend(fontsize=8)
    ax.set_title(f"{row['robot']}: tool speed, finite differences of {INSTANTS} positions", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    args = parse_args(__doc__.splitlines()[0], argv, lambda p: p.add_argument("--paths", type=int, default=13))
    per = 2 if args.quick else args.paths
    rows, prices = [], []
    for name in ("panda", "ur5"):
        rb, plant = robot(name), drake_plant(name)
        cases = [("speed", v) for v in SPEEDS] + [("acceleration", AXIS_ACC)]
        for kind, value in cases:
            got, seed = 0, 0
            while got < per and seed < 4 * per + 10:
                rng = np.random.default_rng([41, seed, int(value * 100)])
                seed += 1
                path = JointPath.from_waypoints(rb.random_waypoints(int(rng.integers(3, 6)), rng))
                row = run_case(rb, plant, path, kind, value)
                row["seed"] = seed - 1
                if not row["binding"]:
                    print(name, kind, value, "seed", seed - 1, "not binding: skipped", flush=True)
                    continue
                got += 1
                rows.append(row)
                if kind == "acceleration" and len([p for p in prices if p["robot"] == name]) < max(2, per // 2):
                    prices.append(polygon_price(rb, path, AXIS_ACC))
                print(name, kind, value, "seed", row["seed"], *(f"{k}={row.get(k)}" for k in (
                    "ratio", "speed_ratio", "axis_acc_ratio", "drake_speed_ratio", "drake_axis_acc_ratio")),
                    f"wall {row['wall'] / row['free_wall']:.2f}x", flush=True)
    fig_row = next(r for r in rows if r["kind"] == "speed" and "_curves" in r)
    args.out.mkdir(parents=True, exist_ok=True)
    figure(fig_row, args.out / "frames_tool_speed.png")
    for r in rows:
        r.pop("_curves", None)
    sp = [r for r in rows if r["kind"] == "speed"]
    ac = [r for r in rows if r["kind"] == "acceleration"]
    body = []
    for title, group in (("speed 0.25 m/s", [r for r in sp if r["value"] == 0.25]),
                         ("speed 1.0 m/s", [r for r in sp if r["value"] == 1.0]),
                         (f"axis acceleration {AXIS_ACC} m/s^2 (+ speed {ACC_SPEED} m/s)", ac)):
        wall = [r["wall"] / r["free_wall"] for r in group]
        body.append([title, f"{len(group)}", _stats([r.get("ratio") for r in group]),
                     f"1 {max(r['speed_ratio'] for r in group) - 1:+.1e}",
                     f"1 {max(r.get('drake_speed_ratio') or 0 for r in group) - 1:+.1e}",
                     (f"1 {max(r['axis_acc_ratio'] for r in group) - 1:+.1e}" if group[0]["axis_acc_ratio"] else ""),
                     (f"1 {max(r.get('drake_axis_acc_ratio') or 0 for r in group) - 1:+.1e}"
                      if group[0]["axis_acc_ratio"] else ""),
                     _stats(wall), f"{np.median([r['wall'] for r in group]) * 1e3:.0f} ms",
                     f"{np.median([r['drake_wall'] for r in group]) * 1e3:.0f} ms"])
    drake_failed = [r for r in rows if r["drake_duration"] is None]
    all_wall = [r["wall"] / r["free_wall"] for r in rows]
    table = md_table(["cases (binding)", "paths", "duration / Drake: median (range)", "worst speed / limit",
                      "Drake's worst speed / limit", "worst axis acc / limit", "Drake's worst axis acc / limit",
                      "wall / without frame limit: median (range)", "wall (ours)", "wall (Drake)"], body)
    ptable = md_table(["robot", "32-gon (library) [s]", "512-gon [s]", "circumscribed 32-gon [s]",
                       "32-gon / 512-gon", "32-gon / circumscribed", "worst |a| / limit (32-gon)",
                       "worst |a| / limit (512-gon)", "worst |a| / limit (circumscribed)", "without [s]"],
                      [[p["robot"], f"{p['inner']:.4f}", f"{p['fine']:.4f}", f"{p['outer']:.4f}",
                        f"{p['price_fine']:.5f}", f"{p['price']:.5f}", f"{p['inner_acc_ratio']:.5f}",
                        f"{p['fine_acc_ratio']:.5f}", f"{p['outer_acc_ratio']:.5f}", f"{p['free']:.4f}"]
                       for p in prices])
    text = "\n".join([
        "# Tool-frame limits against Drake's Toppra", "", provenance("frames.py", args.argv), "",
        __doc__.split("\n\n")[1], "", table, "",
        f"All {len(rows)} cases: wall time with the frame limit / without, median {np.median(all_wall):.2f}; "
        f"Drake found no parameterization on {len(drake_failed)}.", "",
        f"## The acceleration norm's polygon ({AXIS_ACC} m/s^2 on |a|)", "",
        "32-gon: the library's polygon, inscribed in the disc, each component at cos(pi/32) of the bound "
        "(conservative); 512-gon: the same with 256 pairs (inscribed, within 1.9e-5 of the disc: the exact "
        "norm, conservatively); circumscribed: the 32-gon's components at the bound (contains the disc: a "
        "relaxation, lets the norm exceed the bound). The exact norm's duration lies between the 512-gon's "
        "and the circumscribed one's. Worst |a|: finite differences of the frame's positions at "
        f"{INSTANTS} instants.", "", ptable,
        "", f"32-gon / 512-gon: median {np.median([p['price_fine'] for p in prices]):.5f}, "
        f"worst {max(p['price_fine'] for p in prices):.5f}; "
        f"32-gon / circumscribed: median {np.median([p['price'] for p in prices]):.5f}, "
        f"worst {max(p['price'] for p in prices):.5f}", ""])
    write_text(args.out / "frames.md", text)
    write_json(args.out / "frames.json", dict(cases=rows, polygon=prices))
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
