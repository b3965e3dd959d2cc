"""Scaling: solve time and duration against grid size and against the number of joints.

Grid size: on seeded random paths (panda, ur5, talos_arm in turn), ours with
``segments = n`` against TOPP-RA with ``grid_points = n`` for n in 50 .. 2000,
the two alternating per path and size.  Our grid has a few more nodes than
``segments`` (the geometric refinement towards the resting ends); the actual
node count is reported.  A size whose solve takes more than ``--cap`` seconds
ends the sweep for larger sizes on that path (reported, not hidden).

Joints: synthetic arms with 2..12 joints (per-joint limits drawn in
[1.5, 3] rad/s and [5, 15] rad/s^2, 5 waypoints uniform in [-2, 2] rad), plus
the real UR5 (6) and Panda (7), every method with its defaults.

Long paths: Panda random walks of 50 to 10,000 waypoints (100 to 20,000 cells),
ours against toppra's own defaults, TOPP-RA at our node count and COPP's
TOPP2-RA at our node count; time per cell and peak RSS.

    python comparisons/scaling.py [--quick] [--out DIR] [--cap SECONDS] [--walks 50,1000]
"""

from __future__ import annotations

import sys

import numpy as np

import common
import jointtime

SIZES = (50, 100, 200, 500, 1000, 2000)
DOFS = tuple(range(2, 13))


def synthetic_case(dof: int, index: int, seed: int = 11):
    rng = np.random.default_rng([seed, dof, index])
    limits = jointtime.Limits(rng.uniform(1.5, 3.0, dof), rng.uniform(5.0, 15.0, dof))
    W = rng.uniform(-2.0, 2.0, size=(5, dof))
    return limits, jointtime.JointPath.from_waypoints(W)


def grid_sweep(n_paths: int, sizes, cap: float, seed: int):
    rows = []  # (path, method, n, solve, duration, nodes)
    capped = []
    for i in range(n_paths):
        rob, path = common.random_case(i, seed)
        stop = False
        for n in sizes:
            if stop:
                capped.append((i, rob.name, n))
                continue
            calls = [("continuous", dict(segments=n)), ("toppra", dict(grid_points=n))]
            if i % 2:
                calls.reverse()
            for m, kw in calls:
                tr, wall = common.timed(jointtime.retime, path, rob.limits.without_jerk(), m, **kw)
                if isinstance(tr, Exception):
                    rows.append(dict(path=i, robot=rob.name, method=m, n=n, ok=False, error=str(tr), solve=wall))
                    continue
                nodes = tr.info.details.get("grid_points", n)
                rows.append(dict(path=i, robot=rob.name, method=m, n=n, ok=True, solve=wall,
                                 duration=tr.duration, nodes=nodes, iterations=tr.info.iterations,
                                 inner=tr.info.details.get("toppra_time", wall)))
                if m == "continuous" and wall > cap:
                    stop = True
            last = {r["method"]: r for r in rows[-2:]}
            print(f"path {i} {rob.name:9s} n={n:5d}  ours {last['continuous']['solve']:7.3f} s  "
                  f"toppra {last['toppra']['solve']:7.3f} s", flush=True)
    return rows, capped


WALKS = (50, 100, 250, 500, 1000, 2500, 5000, 10_000)
WALK_REPEATS = 3  # rounds per walk length (the fastest counts)

_RSS = common.PEAK_RSS + """
import sys, time, numpy as np, jointtime
n, seed = int(sys.argv[1]), int(sys.argv[2])
rob = jointtime.load_robot("panda")
rng = np.random.default_rng(seed)
w = rob.random_waypoints(1, rng) + np.cumsum(rng.normal(scale=0.01, size=(n, 7)), axis=0)
path = jointtime.JointPath.from_waypoints(w)
limits = jointtime.Limits(rob.limits.velocity, rob.limits.acceleration)  # the walk leaves the joint ranges
rss0 = peak_rss_mb()
t0 = time.perf_counter()
jointtime.retime(path, limits)
print(time.perf_counter() - t0, rss0, peak_rss_mb())  # MB = 10^6 B
"""


def walk(n: int, seed: int):
    """Panda random walk of ``n`` waypoints, steps N(0, 0.01) rad per joint (a planner's dense output).

    Returns ``(limits, W, path)``: the Panda's velocity and acceleration limits without its
    position ranges, which a long walk leaves (``retime`` refuses such a path)."""
    rob = common.robot("panda")
    rng = np.random.default_rng(seed)
    W = rob.random_waypoints(1, rng) + np.cumsum(rng.normal(scale=0.01, size=(n, 7)), axis=0)
    return jointtime.Limits(rob.limits.velocity, rob.limits.acceleration), W, jointtime.JointPath.from_waypoints(W)


def walk_sweep(sizes, seed: int):
    """Default ``retime`` on random walks of growing length against toppra (own defaults, and at
    our grid size on our path) and COPP's TOPP2-RA at our grid size, alternating per size; then
    ours alone in a fresh process for its peak RSS."""
    import subprocess

    from benchmark import toppra_own

    def measure(c, path, limits, W, nodes):
        """One call ``c`` on one walk: its row entry, ``time`` its wall-clock seconds."""
        if c == "ours":
            tr, wall = common.timed(jointtime.retime, path, limits)
            ok = not isinstance(tr, Exception)
            return dict(time=wall, ok=ok, duration=tr.duration if ok else None,
                        iterations=tr.info.iterations if ok else None,
                        timings=dict(tr.info.details["timings"]) if ok else None,
                        grid_points=tr.info.details["grid_points"] if ok else None,
                        error=None if ok else f"{type(tr).__name__}: {tr}")
        if c == "toppra":
            dur, wall, grid, _ = toppra_own(W, limits, path.knots_u)
            return dict(time=wall, duration=dur, grid_points=grid)
        if c == "toppra-grid":
            tr, wall = common.timed(jointtime.retime, path, limits, "toppra", grid_points=nodes)
            ok = not isinstance(tr, Exception)
            return dict(time=wall, duration=tr.duration if ok else None,
                        inner=tr.info.details.get("toppra_time") if ok else None)
        dur, wall = common.copp_topp2(path, limits, nodes)
        return dict(time=wall, duration=dur)

    calls = ["ours", "toppra", "toppra-grid", "copp-grid"]
    # untimed warm-up of every call: the first one in a process pays for lazy imports and
    # first-use set-ups
    limits, W, path = walk(20, seed)
    for c in calls:
        measure(c, path, limits, W, common.grid_nodes(path))
    rows = []
    for k, n in enumerate(sizes):
        limits, W, path = walk(n, seed)
        nodes = common.grid_nodes(path)
        row = dict(waypoints=n, nodes=nodes)
        # WALK_REPEATS rounds, the calls in turn: each keeps its fastest round (this
        # machine's speed moves single calls by up to 2x, a call after an idle spell most)
        for _ in range(WALK_REPEATS):
            for c in calls[k % 4:] + calls[:k % 4]:
                res = measure(c, path, limits, W, nodes)
                if c not in row or res["time"] < row[c]["time"]:
                    row[c] = res
        out = subprocess.run([sys.executable, "-c", _RSS, str(n), str(seed)], capture_output=True, text=True)
        try:
            t_alone, rss0, rss = map(float, out.stdout.split())
            row["alone"] = dict(time=t_alone, rss_after_imports_mb=rss0, peak_rss_mb=rss)
        except ValueError:
            row["alone"] = dict(error=out.stderr[-500:])
        rows.append(row)
        print(f"walk {n:6d} wp ({nodes} nodes): ours {row['ours']['time']:7.2f} s  toppra "
              f"{row['toppra']['time']:6.2f} s  toppra-grid {row['toppra-grid']['time']:6.2f} s  copp "
              f"{row['copp-grid']['time']:6.3f} s  alone {row['alone'].get('time', float('nan')):7.2f} s "
              f"{row['alone'].get('peak_rss_mb', float('nan')):6.0f} MB", flush=True)
    return rows


def walk_table(rows):
    """Markdown rows of the walk sweep, and ``(time per cell at the smallest and largest size)``."""
    table = []
    for r in rows:
        o = r["ours"]
        cells = (o.get("grid_points") or r["nodes"]) - 1
        tim = o.get("timings") or {}
        table.append([
            str(r["waypoints"]), str(cells), f"{o['time']:.2f}" if o["ok"] else "failed",
            f"{1e6 * o['time'] / cells:.0f}", str(o.get("iterations")),
            f"{tim.get('qp', float('nan')):.2f}", f"{tim.get('check', float('nan')):.2f}",
            f"{r['toppra']['time']:.2f}", f"{o['time'] / r['toppra']['time']:.2f}",
            f"{r['toppra-grid']['time']:.2f}", f"{o['time'] / r['toppra-grid']['time']:.2f}",
            f"{1e3 * r['copp-grid']['time']:.0f}", f"{o['time'] / r['copp-grid']['time']:.0f}",
            common.fmt(r["alone"].get("time"), ".2f"), common.fmt(r["alone"].get("peak_rss_mb"), ".0f"),
            common.fmt(o["duration"] / r["toppra-grid"]["duration"] if o["ok"] and r["toppra-grid"]["duration"]
                       else None, ".4f"),
        ])
    return table


def dof_sweep(n_paths: int, dofs, seed: int):
    rows = []
    cases = [(f"synthetic {d}", d, lambda d=d, k=0: synthetic_case(d, k, seed)) for d in dofs]
    cases += [("ur5", 6, None), ("panda", 7, None)]
    # paths outer, joint counts inner: a change of background load hits every joint count
    for k in range(n_paths):
        for label, dof, make in cases:
            if make is None:
                rob = common.robot(label)
                rng = np.random.default_rng([seed, dof, k])
                limits, path = rob.limits.without_jerk(), jointtime.JointPath.from_waypoints(rob.random_waypoints(5, rng))
            else:
                limits, path = synthetic_case(dof, k, seed)
            order = ("continuous", "toppra") if (k + dof) % 2 == 0 else ("toppra", "continuous")
            for m in order:
                tr, wall = common.timed(jointtime.retime, path, limits, m)
                ok = not isinstance(tr, Exception)
                rows.append(dict(case=label, dof=dof, path=k, method=m, ok=ok, solve=wall,
                                 duration=tr.duration if ok else None, error=None if ok else str(tr),
                                 inner=tr.info.details.get("toppra_time", wall) if ok else None))
        print(f"joint sweep: path {k + 1}/{n_paths} done", flush=True)
    return rows


def main(argv=None) -> int:
    def extra(p):
        p.add_argument("--cap", type=float, default=60.0, help="seconds per solve beyond which larger grids are skipped")
        p.add_argument("--seed", type=int, default=99)
        p.add_argument("--walks", default=None, help="comma-separated walk lengths (default "
                       + ",".join(map(str, WALKS)) + "; quick: 50,500); 0 skips the walk sweep")

    args = common.parse_args(__doc__.splitlines()[0], argv, extra)
    sizes = SIZES[:3] if args.quick else SIZES
    dofs = (2, 7, 12) if args.quick else DOFS
    n_grid, n_dof = (1, 1) if args.quick else (6, 5)
    walks = (50, 500) if args.quick else WALKS
    if args.walks is not None:
        walks = tuple(int(w) for w in args.walks.split(",") if int(w) > 0)
    walk_rows = walk_sweep(walks, 0)
    grid_rows, capped = grid_sweep(n_grid, sizes, args.cap, args.seed)
    dof_rows = dof_sweep(n_dof, dofs, args.seed)

    # --- grid table: per size, medians over paths; durations relative to toppra at the finest grid
    finest = max(sizes)
    ref = {r["path"]: r["duration"] for r in grid_rows if r["method"] == "toppra" and r["n"] == finest and r["ok"]}
    table, plot = [], {"continuous": ([], [], []), "toppra": ([], [], [])}
    ratios, inner_ratios = {}, {}
    for n in sizes:
        cell = {}
        for m in ("continuous", "toppra"):
            sub = [r for r in grid_rows if r["method"] == m and r["n"] == n and r["ok"]]
            cell[m] = sub
            if sub:
                plot[m][0].append(np.median([r["nodes"] for r in sub]))
                plot[m][1].append(np.median([r["solve"] for r in sub]))
                plot[m][2].append(np.median([r["duration"] / ref[r["path"]] for r in sub if r["path"] in ref]))
        pair = {r["path"]: r for r in cell["toppra"]}
        rr = [r["solve"] / pair[r["path"]]["solve"] for r in cell["continuous"] if r["path"] in pair]
        ri = [r["solve"] / pair[r["path"]]["inner"] for r in cell["continuous"] if r["path"] in pair]
        ratios[n] = float(np.median(rr)) if rr else float("nan")
        inner_ratios[n] = float(np.median(ri)) if ri else float("nan")
        c, t = cell["continuous"], cell["toppra"]
        table.append([
            str(n), f"{np.median([r['nodes'] for r in c]):.0f}" if c else "–",
            f"{1e3 * np.median([r['solve'] for r in c]):.0f}" if c else "capped",
            f"{1e3 * np.median([r['solve'] for r in t]):.1f}" if t else "–",
            f"{1e3 * np.median([r['inner'] for r in t]):.1f}" if t else "–",
            common.fmt(ratios[n], ".1f"), common.fmt(inner_ratios[n], ".1f"),
            f"{np.median([r['duration'] / ref[r['path']] for r in c if r['path'] in ref]):.4f}" if c else "–",
            f"{np.median([r['duration'] / ref[r['path']] for r in t if r['path'] in ref]):.4f}" if t else "–",
            f"{np.median([r['iterations'] for r in c]):.0f}" if c else "–",
            f"{len(c)}/{n_grid}",
        ])
    # --- dof table
    dtable, dplot = [], {"continuous": ([], []), "toppra": ([], []), "TOPP-RA own solve": ([], [])}
    for label in dict.fromkeys(r["case"] for r in dof_rows):
        sub = [r for r in dof_rows if r["case"] == label and r["ok"]]
        by = {m: {r["path"]: r for r in sub if r["method"] == m} for m in ("continuous", "toppra")}
        common_paths = sorted(set(by["continuous"]) & set(by["toppra"]))
        tc = [by["continuous"][k]["solve"] for k in common_paths]
        tt = [by["toppra"][k]["solve"] for k in common_paths]
        ti = [by["toppra"][k]["inner"] for k in common_paths]
        dr = [by["continuous"][k]["duration"] / by["toppra"][k]["duration"] for k in common_paths]
        dof = sub[0]["dof"] if sub else None
        if label.startswith("synthetic") and common_paths:
            dplot["continuous"][0].append(dof)
            dplot["continuous"][1].append(np.median(tc))
            dplot["toppra"][0].append(dof)
            dplot["toppra"][1].append(np.median(tt))
            dplot["TOPP-RA own solve"][0].append(dof)
            dplot["TOPP-RA own solve"][1].append(np.median(ti))
        dtable.append([label, str(dof), f"{1e3 * np.median(tc):.0f}" if tc else "–",
                       f"{1e3 * np.median(tt):.1f}" if tt else "–",
                       f"{1e3 * np.median(ti):.1f}" if ti else "–",
                       f"{np.median(np.array(tc) / np.array(tt)):.1f}" if tc else "–",
                       f"{np.median(np.array(tc) / np.array(ti)):.1f}" if tc else "–",
                       f"{np.median(dr):.4f}" if dr else "–",
                       f"{len(common_paths)}/{n_dof}"])

    from figures import figure_scaling

    f = figure_scaling({m: tuple(np.array(v) for v in plot[m]) for m in plot},
                       {m: tuple(np.array(v) for v in dplot[m]) for m in dplot}, args.out / "scaling.png")
    r100, r1000 = ratios.get(100, float("nan")), ratios.get(1000, float("nan"))
    x = lambda r: "n/a" if not np.isfinite(r) else f"{r:.1f}x"  # noqa: E731
    i100, i1000 = inner_ratios.get(100, float("nan")), inner_ratios.get(1000, float("nan"))
    headline = (f"median solve-time ratio ours/toppra at the same grid size: {x(r100)} at 100, "
                f"{x(r1000)} at 1000 grid points (against TOPP-RA's own solve, without our wrapper's final check: "
                f"{x(i100)} and {x(i1000)})" + (" (1000 not run with --quick)" if 1000 not in sizes else ""))
    print(headline)
    failures = [r for r in grid_rows + dof_rows if not r["ok"]]
    md = ["# Scaling with grid size and joint count", "", common.provenance("scaling.py", args.argv), "",
          f"![scaling]({f.name})", "",
          f"## Grid size ({n_grid} seeded paths: panda, ur5, talos_arm in turn, "
          f"`np.random.default_rng([{args.seed}, i])`)", "",
          f"`n` is `segments` for ours and `grid_points` for TOPP-RA; ours has `nodes` grid nodes (the extra "
          f"ones refine the rest ramps). Times are medians of wall-clock `retime()` calls; `TOPP-RA own` is "
          f"toppra's `compute_parameterization` alone (`info.details['toppra_time']`), without our wrapper's "
          f"final dense check of the returned trajectory; the ratios are medians over paths of ours/that on "
          f"the same path and `n`. Durations are relative to TOPP-RA at "
          f"n = {finest} on the same path.", "",
          common.md_table(["n", "ours: nodes", "ours [ms]", "toppra [ms]", "TOPP-RA own [ms]", "time ratio",
                           "ratio to TOPP-RA own", "ours: T/T_ref",
                           "toppra: T/T_ref", "ours: SCP its", "ours solved"], table), "",
          f"**{headline}.**", ""]
    slow = [r for r in grid_rows if r["method"] == "continuous" and r["solve"] > args.cap]
    if slow:
        md += ["Solves above the cap: " + ", ".join(
            f"path {r['path']} ({r['robot']}) n={r['n']}: {r['solve']:.1f} s" + ("" if r["ok"] else f" and failed "
                                                                                f"({r['error']})")
            for r in slow) + ".", ""]
    if capped:
        md += [f"Capped (a smaller grid already took more than {args.cap:g} s): "
               + ", ".join(f"path {i} ({rb}) n={n}" for i, rb, n in capped), ""]
    else:
        md += [f"No size was capped (cap: {args.cap:g} s per solve).", ""]
    if walk_rows:
        wt = walk_table(walk_rows)
        md += ["## Long paths: Panda random walks (steps N(0, 0.01) rad per joint, seed 0)", "",
               "Default `retime()` (two cells per waypoint gap), alternating per size with toppra as its "
               "documentation uses it (`toppra`: `SplineInterpolator` on the chord length, default grid, "
               "`compute_trajectory()`), TOPP-RA at our node count on our path (`retime(method=\"toppra\", "
               "grid_points=nodes)`, its final dense check included) and COPP's TOPP2-RA at our node count, "
               f"after an untimed warm-up of each; {WALK_REPEATS} rounds of the four in turn, each call's fastest "
               "round shown. `alone`: ours once more in a fresh process, for its time and peak RSS (its own "
               "high-water mark `VmHWM`, imports and the path included). `QP`/`checks`: `info.details['timings']`. Durations: ours over "
               "TOPP-RA at the same node count.", "",
               common.md_table(["waypoints", "cells", "ours [s]", "us per cell", "SCP its", "QP [s]", "checks [s]",
                                "toppra [s]", "ours / toppra", "toppra-grid [s]", "ours / toppra-grid",
                                "COPP [ms]", "ours / COPP", "alone [s]", "peak RSS [MB, 10^6 B]", "T / T_toppra-grid"], wt),
               ""]
        per_cell = [r["ours"]["time"] / ((r["ours"].get("grid_points") or r["nodes"]) - 1)
                    for r in walk_rows if r["ours"]["ok"]]
        if per_cell:
            md += [f"Time per cell: {1e6 * min(per_cell):.0f} to {1e6 * max(per_cell):.0f} us "
                   f"(max / min {max(per_cell) / min(per_cell):.2f}).", ""]
    md += [f"## Joint count ({n_dof} paths per row, defaults of each method)", "",
           "Synthetic rows: per-joint limits drawn in [1.5, 3] rad/s and [5, 15] rad/s^2, 5 waypoints uniform in "
           "[-2, 2] rad per joint; ur5 and panda: their own limits, 5 random waypoints.", "",
           common.md_table(["case", "joints", "ours [ms]", "toppra [ms]", "TOPP-RA own [ms]", "time ratio",
                            "ratio to TOPP-RA own", "T ours / T toppra",
                            "both solved"], dtable), ""]
    md += ["## Failures", ""] + ([f"- {r}" for r in failures] or ["none"])
    common.write_text(args.out / "scaling.md", "\n".join(md))
    common.write_json(args.out / "scaling.json", {"command": common.command_line("scaling.py", args.argv),
                                                "library": common.library_version(), "walk": walk_rows,
                                                "grid": grid_rows,
                                                "dof": dof_rows, "capped": capped})
    return 0


if __name__ == "__main__":
    sys.exit(main())
