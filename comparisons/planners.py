"""Paths from planners: jointtime's corner blend against the default spline and roboplan's TOPP-RA.

Part 1, the Panda (``jointtime.load_robot("panda")``, URDF limits): 100 seeded
RRT-like polylines (``Robot.random_polyline``: 4-12 waypoints, steps of 0.3-1.0
rad, inside the joint ranges).  Each is timed three ways with ``retime``'s
default method: the corner blend (``max_deviation=0.05``, the URDF position
limits), the default spline through the waypoints, and stopping at every
waypoint (each straight segment retimed rest to rest).  Reported: the dense
distance to the polyline (20001 samples, exact point-to-segment distance),
position-limit containment, the limit ratios, durations.

Part 2, roboplan 0.7 (``jointtime[roboplan]``): RRT paths of the FR3 in
roboplan's example obstacle scene (seeds 0..9, and the same paths shortcut by
roboplan's ``PathShortcutter``), timed by ``PathParameterizerJointtime`` and by
roboplan's ``PathParameterizerTOPPRA`` in its Hermite (default) and Adaptive
modes.  Reported per method: duration, wall time of ``generate`` at 1 ms (median
of 3, methods alternating), colliding samples at 1 ms (roboplan's
``hasCollisions``), limit ratios and the largest acceleration change over 0.1 ms
on the output sampled at 0.1 ms, and the largest distance from the planner's
polyline.  The default spline (``JointPath.from_waypoints(W)`` and ``retime``)
is shown for its deviation and collisions.

    python comparisons/planners.py [--quick] [--out DIR]

Two measurements of ``generate`` alone on the RRT paths (CPU time of the calling thread,
``time.thread_time``, so that other jobs on the machine do not count; printed, nothing written):

    python comparisons/planners.py --split [--baseline DIR] [--repeat 3]
        its parts (with ``--baseline``, those of the checkout ``DIR`` too, alternating): the corner blend without its collision checks, the checks
        (``scene.hasCollisions`` through the plugin's ``is_valid``), ``retime``, the time
        law at the output's times, the path there, and the rest (input, conversion into
        roboplan's ``JointTrajectory``); and roboplan's TOPP-RA (Adaptive) beside it
    python comparisons/planners.py --baseline DIR [--repeat 5]
        this plugin against the one of the checkout ``DIR`` (imported as
        ``jointtime_baseline``, as ``cost_model.py --baseline`` does) and roboplan's
        TOPP-RA (Adaptive), alternating on each path; outputs compared bit for bit
"""

from __future__ import annotations

import time

import common
import numpy as np

import jointtime
from jointtime import JointPath, retime
from jointtime.metrics import polyline_distance

DELTA = 0.05
CLOCK = time.thread_time


def panda_case(seed: int, robot) -> np.ndarray:
    rng = np.random.default_rng([10, seed])  # the seeds of tests/test_planner_paths.py
    return robot.random_polyline(int(rng.integers(4, 13)), rng)


def stop_at_every_waypoint(W: np.ndarray, limits) -> float:
    """Total duration of the straight segments, each retimed from rest to rest."""
    return sum(retime(JointPath.from_waypoints(W[i:i + 2]), limits).duration for i in range(len(W) - 1))


def part1(n: int):
    robot = common.robot("panda")
    box = (robot.lower, robot.upper)
    # the default spline leaves the joint ranges on some paths: it is timed without
    # position limits, to compare durations (the limits are reported separately)
    free = jointtime.Limits(robot.limits.velocity, robot.limits.acceleration)
    rows = []
    for seed in range(n):
        W = panda_case(seed, robot)
        blend = JointPath.from_waypoints(W, max_deviation=DELTA, position_limits=box)
        spline = JointPath.from_waypoints(W)
        u = np.linspace(*blend.interval, 20001)
        qb, qs = blend(u), spline(np.linspace(*spline.interval, 20001))
        tb, wall = common.timed(retime, blend, robot.limits.without_jerk())
        ts, _ = common.timed(retime, spline, free)
        row = {
            "seed": seed, "waypoints": len(W),
            "blend_distance": float(polyline_distance(qb, W).max()),
            "blend_bound": blend.deviation_bound,
            "blend_inside": bool(((qb >= robot.lower) & (qb <= robot.upper)).all()),
            "spline_distance": float(polyline_distance(qs, W).max()),
            "spline_inside": bool(((qs >= robot.lower) & (qs <= robot.upper)).all()),
            "blend_error": None if isinstance(tb, jointtime.Trajectory) else f"{type(tb).__name__}: {tb}",
            "spline_error": None if isinstance(ts, jointtime.Trajectory) else f"{type(ts).__name__}: {ts}",
            "blend_wall": wall,
        }
        if row["blend_error"] is None:
            row["blend_duration"] = tb.duration
            row["blend_check"] = tb.dense_check().worst
            row["blend_ratio"] = max(tb.limit_ratio().values())
        if row["spline_error"] is None:
            row["spline_duration"] = ts.duration
        row["stop_duration"] = stop_at_every_waypoint(W, free)
        rows.append(row)
        print(f"panda {seed}: {len(W)} waypoints, distance {row['blend_distance']:.4f}, "
              f"blend {row.get('blend_duration', float('nan')):.3f} s, spline "
              f"{row.get('spline_duration', float('nan')):.3f} s, stops {row['stop_duration']:.3f} s", flush=True)
    return rows


def _metrics(scene, group, W, traj_fine, traj_1ms, vmax, amax):
    q = np.array(traj_fine.positions)
    qd, qdd = np.array(traj_fine.velocities), np.array(traj_fine.accelerations)
    q1 = np.array(traj_1ms.positions)
    return {
        "duration": float(traj_1ms.times[-1]),
        "collisions": int(sum(scene.hasCollisions(scene.toFullJointPositions(group, x)) for x in q1)),
        "samples": len(q1),
        "velocity_ratio": float((np.abs(qd) / vmax).max()),
        "acceleration_ratio": float((np.abs(qdd) / amax).max()),
        "acc_change_01ms": float((np.abs(np.diff(qdd, axis=0)) / amax).max()),
        "deviation": float(polyline_distance(q, W).max()),
    }


def part2(n: int):
    from roboplan import core
    from roboplan.toppra import PathParameterizerTOPPRA, SplineFittingMode, TOPPRAOptions

    from roboplan_scene import example_scene, plan_rrt

    from jointtime.contrib.roboplan import PathParameterizerJointtime

    scene, group = example_scene()
    vmax = scene.getVelocityLimitVectors(group)[1]
    amax = scene.getAccelerationLimitVectors(group)[1]
    ours = PathParameterizerJointtime(scene, group)
    toppra = PathParameterizerTOPPRA(scene, group)
    shortcutter = core.PathShortcutter(scene, core.PathShortcuttingOptions(group_name=group))

    def opts(dt, mode=None):
        o = TOPPRAOptions()
        o.dt = dt
        if mode is not None:
            o.mode = mode
        return o

    class Spline:  # the default spline, for its deviation and collisions
        def generate(self, path, o):
            tr = retime(JointPath.from_waypoints(np.array(path.positions)),
                        jointtime.Limits(vmax, amax))
            T = tr.duration
            out = core.JointTrajectory()
            t = np.minimum(np.arange(int(np.ceil(T / o.dt)) + 1) * o.dt, T)
            out.times, out.positions = t.tolist(), list(tr(t))
            out.velocities, out.accelerations = list(tr(t, 1)), list(tr(t, 2))
            return out

    methods = {
        "jointtime": lambda p, dt: ours.generate(p, opts(dt)),
        "toppra_hermite": lambda p, dt: toppra.generate(p, opts(dt, SplineFittingMode.Hermite)),
        "toppra_adaptive": lambda p, dt: toppra.generate(p, opts(dt, SplineFittingMode.Adaptive)),
        "jointtime_default_spline": lambda p, dt: Spline().generate(p, opts(dt)),
    }
    rows = []
    for seed in range(n):
        raw = plan_rrt(scene, group, seed)
        for kind, path in (("rrt", raw), ("shortcut", shortcutter.shortcut(raw))):
            W = np.array(path.positions)
            walls = {m: [] for m in methods}
            for _ in range(3):  # alternate the methods, keep the median
                for m, gen in methods.items():
                    t0 = time.perf_counter()
                    gen(path, 1e-3)
                    walls[m].append(time.perf_counter() - t0)
            row = {"seed": seed, "kind": kind, "waypoints": len(W),
                   "length": float(np.linalg.norm(np.diff(W, axis=0), axis=1).sum())}
            for m, gen in methods.items():
                res = _metrics(scene, group, W, gen(path, 1e-4), gen(path, 1e-3), vmax, amax)
                res["wall"] = float(np.median(walls[m]))
                row[m] = res
            rows.append(row)
            print(f"fr3 {kind} {seed}: " + ", ".join(
                f"{m} {row[m]['duration']:.3f} s ({1e3 * row[m]['wall']:.0f} ms, {row[m]['collisions']} hits, "
                f"dev {row[m]['deviation']:.3f})" for m in methods), flush=True)
    return rows


def _rrt_paths(n: int):
    from roboplan_scene import example_scene, plan_rrt

    scene, group = example_scene()
    return scene, group, [plan_rrt(scene, group, seed) for seed in range(n)]


def _options(dt: float = 1e-3, mode=None):
    from roboplan.toppra import TOPPRAOptions

    o = TOPPRAOptions()
    o.dt = dt
    if mode is not None:
        o.mode = mode
    return o


def split(n: int, repeat: int, directory: str | None = None) -> None:
    """Print the CPU time of ``generate``'s parts on ``n`` RRT paths (module docstring); with
    ``directory``, also those of that checkout's plugin, the two alternating on each path."""
    import importlib

    from roboplan.toppra import PathParameterizerTOPPRA, SplineFittingMode

    names = {"this": "jointtime"}
    if directory is not None:
        from cost_model import load_baseline

        load_baseline(directory)
        names[directory] = "jointtime_baseline"
    scene, group, paths = _rrt_paths(n)
    toppra = PathParameterizerTOPPRA(scene, group)
    saved, active = [], set()
    sides = {}
    for side, package in names.items():
        mod = {m: importlib.import_module(f"{package}.{m}") for m in ("contrib.roboplan", "path", "scaling", "trajectory")}
        parts = dict.fromkeys(("path", "checks", "retime", "time law", "states", "generate"), 0.0)
        calls = dict.fromkeys(parts, 0)

        def timed(owner, name, part, within=None, parts=parts, calls=calls):
            """owner.name's CPU time added to parts[part] (only inside the part `within`)"""
            f = owner.__dict__[name]
            fn = f.__func__ if isinstance(f, classmethod) else f

            def g(*a, **k):
                if within is not None and within not in active:
                    return fn(*a, **k)
                active.add(part)
                t0 = CLOCK()
                try:
                    return fn(*a, **k)
                finally:
                    parts[part] += CLOCK() - t0
                    calls[part] += 1
                    active.discard(part)
            saved.append((owner, name, f))
            setattr(owner, name, classmethod(g) if isinstance(f, classmethod) else g)

        plugin = mod["contrib.roboplan"]
        timed(plugin.PathParameterizerJointtime, "_is_valid", "checks")
        timed(mod["path"].JointPath, "from_waypoints", "path")
        timed(plugin, "retime", "retime")
        timed(mod["scaling"].ExponentialProfile, "state", "time law", within="states")
        timed(mod["trajectory"].Trajectory, "states", "states")
        timed(plugin.PathParameterizerJointtime, "generate", "generate")
        sides[side] = (plugin.PathParameterizerJointtime(scene, group), parts, calls)
    top, ratios = 0.0, {side: [] for side in sides}
    try:
        for r in range(repeat):
            for i, p in enumerate(paths):
                order = list(sides) if (i + r) % 2 == 0 else list(sides)[::-1]
                took = {}
                for side in order:
                    before = sides[side][1]["generate"]
                    sides[side][0].generate(p, _options())
                    took[side] = sides[side][1]["generate"] - before
                t0 = CLOCK()
                toppra.generate(p, _options(mode=SplineFittingMode.Adaptive))
                t = CLOCK() - t0
                top += t
                for side in sides:
                    ratios[side].append(took[side] / t)
    finally:
        for owner, name, f in saved[::-1]:
            setattr(owner, name, f)
    k = repeat * len(paths)
    print(f"generate on {len(paths)} RRT paths, {repeat} runs; roboplan TOPP-RA (Adaptive) {1e3 * top / k:.2f} ms "
          "CPU per call (mean)")
    for side, (_, parts, calls) in sides.items():
        # exclusive parts: the checks run inside the path's construction, the time law inside states
        shown = {"corner blend without the checks": parts["path"] - parts["checks"],
                 "collision checks": parts["checks"], "retime": parts["retime"],
                 "time law at the output's times": parts["time law"],
                 "path at the output's times": parts["states"] - parts["time law"]}
        total = parts["generate"]
        shown["the rest (input, conversion)"] = total - sum(shown.values())
        print(f"{side}: {1e3 * total / k:.2f} ms CPU per call (mean), median per-call ratio to TOPP-RA "
              f"{np.median(ratios[side]):.2f}; {calls['checks'] / k:.1f} collision checks per call")
        for name, v in shown.items():
            print(f"  {name:34s} {1e3 * v / k:6.2f} ms  {100 * v / total:5.1f} %")


def ab_baseline(directory: str, n: int, repeat: int) -> None:
    """Print ``generate`` of this checkout against ``directory``'s (module docstring)."""
    import importlib

    from cost_model import load_baseline
    from roboplan.toppra import PathParameterizerTOPPRA, SplineFittingMode

    from jointtime.contrib.roboplan import PathParameterizerJointtime

    load_baseline(directory)
    base = importlib.import_module("jointtime_baseline.contrib.roboplan")
    scene, group, paths = _rrt_paths(n)
    gens = {"base": base.PathParameterizerJointtime(scene, group).generate,
            "this": PathParameterizerJointtime(scene, group).generate,
            "toppra": lambda p, o: toppra.generate(p, _options(mode=SplineFittingMode.Adaptive))}
    toppra = PathParameterizerTOPPRA(scene, group)
    for g in gens.values():
        g(paths[0], _options())
    rows, identical = [], 0
    for i, p in enumerate(paths):
        times, out = {m: [] for m in gens}, {}
        for r in range(repeat):
            for m in (list(gens) if (i + r) % 2 == 0 else list(gens)[::-1]):
                t0 = CLOCK()
                out[m] = gens[m](p, _options())
                times[m].append(CLOCK() - t0)
        same = all(np.array_equal(np.array(getattr(out["base"], f)), np.array(getattr(out["this"], f)))
                   for f in ("times", "positions", "velocities", "accelerations"))
        identical += same
        t = {m: np.median(v) for m, v in times.items()}
        rows.append((t["this"] / t["base"], t["this"] / t["toppra"], t["base"] / t["toppra"]))
        print(f"rrt {i}: this / base {rows[-1][0]:.3f}, this / TOPP-RA {rows[-1][1]:.2f}, base / TOPP-RA "
              f"{rows[-1][2]:.2f} ({1e3 * t['this']:.1f} / {1e3 * t['base']:.1f} / {1e3 * t['toppra']:.1f} ms), "
              f"output {'identical' if same else 'DIFFERENT'}", flush=True)
    R = np.array(rows)
    print(f"median per path: this / {directory} {np.median(R[:, 0]):.3f}; this / TOPP-RA (Adaptive) "
          f"{np.median(R[:, 1]):.2f}, baseline / TOPP-RA {np.median(R[:, 2]):.2f}; outputs bit-identical on "
          f"{identical} of {len(paths)} paths")


def report(p1, p2, argv) -> str:
    ok = [r for r in p1 if r["blend_error"] is None]
    both = [r for r in ok if r["spline_error"] is None]
    spline_ratio = np.array([r["blend_duration"] / r["spline_duration"] for r in both])
    stop_ratio = np.array([r["blend_duration"] / r["stop_duration"] for r in ok])
    lines = [
        # jointtime compare does not run this script: drop that mention
        "# Paths from planners", "",
        common.provenance("planners.py", argv).replace(" (or `jointtime compare`)", ""), "",
        f"## Panda: {len(p1)} RRT-like polylines (4-12 waypoints, steps 0.3-1.0 rad, inside the ranges)", "",
        f"Corner blend with `max_deviation={DELTA}` and the URDF position limits, `retime` default method.", "",
        f"- retimed: {len(ok)} of {len(p1)}"
        + "".join(f"; seed {r['seed']}: {r['blend_error']}" for r in p1 if r["blend_error"]),
        f"- largest dense distance to the polyline: {max(r['blend_distance'] for r in p1):.5f} rad "
        f"(bound {DELTA}; the reported `deviation_bound` is at least the measured distance on "
        f"{sum(r['blend_bound'] >= r['blend_distance'] for r in p1)} of {len(p1)})",
        f"- inside the position limits at all 20001 samples: {sum(r['blend_inside'] for r in p1)} of {len(p1)} "
        f"(default spline: {sum(r['spline_inside'] for r in p1)} of {len(p1)}, largest distance to the "
        f"polyline {max(r['spline_distance'] for r in p1):.3f} rad)",
        f"- worst limit ratio of the retimed blends (dense check): {max(r['blend_check'] for r in ok):.7f}",
        f"- duration / default spline: median {np.median(spline_ratio):.3f}, range "
        f"{spline_ratio.min():.3f} .. {spline_ratio.max():.3f} ({len(both)} paths)",
        f"- duration / stop at every waypoint: median {np.median(stop_ratio):.3f}, range "
        f"{stop_ratio.min():.3f} .. {stop_ratio.max():.3f}",
        f"- retime wall time of the blends: median {1e3 * np.median([r['blend_wall'] for r in ok]):.0f} ms",
        "",
    ]
    if p2:
        names = {"jointtime": "jointtime plugin", "toppra_hermite": "roboplan TOPP-RA, Hermite (default)",
                 "toppra_adaptive": "roboplan TOPP-RA, Adaptive",
                 "jointtime_default_spline": "jointtime, default spline (no plugin)"}
        for kind in ("rrt", "shortcut"):
            rows = [r for r in p2 if r["kind"] == kind]
            if not rows:
                continue
            ref = np.array([r["toppra_adaptive"]["duration"] for r in rows])
            ref_wall = np.array([r["toppra_adaptive"]["wall"] for r in rows])
            table = []
            for m, label in names.items():
                d = np.array([r[m]["duration"] for r in rows])
                w = np.array([r[m]["wall"] for r in rows])
                table.append([
                    label, f"{np.median(d / ref):.3f} ({(d / ref).min():.3f} .. {(d / ref).max():.3f})",
                    f"{1e3 * np.median(w):.0f} ({np.median(w / ref_wall):.1f}x)",
                    f"{sum(r[m]['collisions'] for r in rows)} / {sum(r[m]['samples'] for r in rows)} "
                    f"({sum(r[m]['collisions'] > 0 for r in rows)} paths)",
                    f"{max(r[m]['velocity_ratio'] for r in rows):.4f}",
                    f"{max(r[m]['acceleration_ratio'] for r in rows):.4f}",
                    f"{100 * max(r[m]['acc_change_01ms'] for r in rows):.1f} %",
                    f"{max(r[m]['deviation'] for r in rows):.3f}",
                ])
            lines += [
                f"## roboplan, FR3 in its example obstacle scene: {len(rows)} "
                + ("RRT paths" if kind == "rrt" else "RRT paths after roboplan's PathShortcutter"), "",
                f"{np.median([r['waypoints'] for r in rows]):.0f} waypoints, "
                f"{np.median([r['length'] for r in rows]):.2f} rad long (medians).  Duration relative to "
                "Adaptive TOPP-RA per path; wall time of `generate` at dt = 1 ms (median, and median ratio "
                "to Adaptive); collisions at the 1 ms samples; limit ratios, acceleration change and deviation "
                "from the polyline on the 0.1 ms samples (worst over the paths).", "",
                common.md_table(["timing", "duration / Adaptive, median (range)", "wall ms (x Adaptive)",
                                 "colliding samples", "velocity ratio", "acceleration ratio",
                                 "largest 0.1 ms acc. change / limit", "deviation [rad]"], table),
                "",
            ]
    return "\n".join(lines)


def _extra(p) -> None:
    p.add_argument("--split", action="store_true", help="print generate's parts on the RRT paths (CPU time)")
    p.add_argument("--baseline", default=None, help="print generate against the checkout in this folder")
    p.add_argument("--repeat", type=int, default=None, help="--split (default 3), --baseline (default 5)")


def main(argv=None) -> int:
    args = common.parse_args(__doc__.splitlines()[0], argv, extra=_extra)
    if args.split or args.baseline:
        n = 2 if args.quick else 10
        if args.split:
            split(n, args.repeat or 3, args.baseline)
        else:
            ab_baseline(args.baseline, n, args.repeat or 5)
        return 0
    p1 = part1(10 if args.quick else 100)
    try:
        import roboplan  # noqa: F401
        p2 = part2(2 if args.quick else 10)
    except ImportError:
        print('roboplan is not installed (pip install "jointtime[roboplan]"): part 2 skipped')
        p2 = []
    text = report(p1, p2, args.argv)
    print(text)
    common.write_json(args.out / "planners.json", {"panda": p1, "roboplan": p2})
    common.write_text(args.out / "planners.md", text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
