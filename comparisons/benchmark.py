"""Benchmark: ``jointtime.retime(path, limits)`` against TOPP-RA used with its own defaults.

On the same waypoints, in one process, the four calls alternate (the order
rotates from path to path):

- ``ours``: ``jointtime.retime(path, limits)`` with every default (the path,
  ``JointPath.from_waypoints``, is built beforehand and timed separately);
- ``toppra``: what a toppra user writes, ``toppra.SplineInterpolator(ss, W)``
  (built beforehand, timed separately) with ``ss`` the chord length of the
  waypoints (our path parameter), then
  ``toppra.algorithm.TOPPRA([JointVelocityConstraint, JointAccelerationConstraint], path)``
  with its default grid (``propose_gridpoints``) and ``compute_trajectory()``;
  construction (grid proposal) plus solve are timed;
- ``toppra-01``: the same with ``ss = linspace(0, 1, n)`` as in toppra's examples
  (a coarser default grid, since ``propose_gridpoints`` caps segment length at 0.05 in ``ss``);
- ``toppra-1000``: ``jointtime.retime(path, limits, method="toppra")``, TOPP-RA
  with 1000 grid points on our own path;
- ``toppra-grid``: the same with as many grid points as our grid has nodes;
- ``copp-grid``: COPP's TOPP2-RA (``copp-py``, ``pip install ".[compare]"``), the
  fastest bang-bang peer, on our path at the same stations count (sampling included).

Prints the median of the per-path time ratios and where our time goes
(``info.details["timings"]``: QP rows, objective model, PIQP; the rest of the
SCP is set-up, dense limit checks and refinement; the rest of ``retime`` is
input checks and building the Trajectory).

    python comparisons/benchmark.py [--quick] [--paths N] [--limit-paths M] [--seed S] [--robots panda,ur5] [--out DIR]

Then, on the first ``--limit-paths`` of them, the other limit kinds against their peers:
libfranka's jerk against COPP's TOPP3-SOCP (100 and 1000 stations), binding torque limits
against TOPP-RA with toppra's torque constraint (see :func:`run_limit_kinds`).

Every path gets its own line with the ratios (``benchmark.md``, ``benchmark.json``).
"""

from __future__ import annotations

import logging
import sys
import time

import numpy as np

import common
import jointtime

CALLS = ("ours", "toppra", "toppra-01", "toppra-1000", "toppra-grid", "copp-grid")


def toppra_own(W, limits, ss):
    """TOPP-RA the way its README does it; returns ``(duration or None, seconds, grid points, interp seconds)``."""
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    t0 = time.perf_counter()
    path = toppra.SplineInterpolator(ss, W)
    t_interp = time.perf_counter() - t0
    vlim = np.c_[-limits.velocity, limits.velocity]
    alim = np.c_[-limits.acceleration, limits.acceleration]
    t0 = time.perf_counter()
    instance = algo.TOPPRA([constraint.JointVelocityConstraint(vlim), constraint.JointAccelerationConstraint(alim)],
                           path)
    traj = instance.compute_trajectory()
    elapsed = time.perf_counter() - t0
    duration = None if traj is None else float(traj.duration)
    return duration, elapsed, len(instance.gridpoints), t_interp


def run(n_paths: int, seed: int, robots=common.ROBOTS):
    logging.getLogger("toppra").setLevel(logging.ERROR)
    rows = []
    for i in range(n_paths):
        rob, _ = common.random_case(i, seed, robots)
        # rebuild the same waypoints, timing our path construction
        rng = np.random.default_rng([seed, i])
        W = rob.random_waypoints(int(rng.integers(2, 9)), rng)
        t0 = time.perf_counter()
        path = jointtime.JointPath.from_waypoints(W)
        t_path = time.perf_counter() - t0
        chord = path.knots_u
        row = {"index": i, "robot": rob.name, "waypoints": len(W), "path_build": t_path}
        nodes = common.grid_nodes(path, rob.limits.without_jerk())
        k = i % len(CALLS)
        order = CALLS[k:] + CALLS[:k]
        for c in order:
            if c == "ours":
                t0 = time.perf_counter()
                tr = jointtime.retime(path, rob.limits.without_jerk())
                wall = time.perf_counter() - t0
                d = tr.info.details
                row[c] = {"time": wall, "duration": tr.duration, "iterations": tr.info.iterations,
                          "info_time": tr.info.solve_time,
                          "scp": d.get("solve_time"), "qp_time": d.get("qp_time"),
                          "timings": dict(d.get("timings", {})), "grid_points": d.get("grid_points"),
                          "sample_points": d.get("sample_points"), "refinements": d.get("refinements")}
            elif c == "copp-grid":
                dur, wall = common.copp_topp2(path, rob.limits.without_jerk(), nodes)
                row[c] = {"time": wall, "duration": dur, "grid_points": nodes}
            elif c in ("toppra-1000", "toppra-grid"):
                t0 = time.perf_counter()
                tr = jointtime.retime(path, rob.limits.without_jerk(), "toppra", grid_points=1000 if c == "toppra-1000" else nodes)
                row[c] = {"time": time.perf_counter() - t0, "duration": tr.duration,
                          "toppra_time": tr.info.details.get("toppra_time"), "info_time": tr.info.solve_time,
                          "grid_points": tr.info.details.get("grid_points")}
            else:
                ss = chord if c == "toppra" else np.linspace(0.0, 1.0, len(W))
                dur, wall, grid, t_interp = toppra_own(W, rob.limits.without_jerk(), ss)
                row[c] = {"time": wall, "duration": dur, "grid_points": grid, "interp_build": t_interp}
        row["ratios"] = {c: row["ours"]["time"] / row[c]["time"] for c in CALLS[1:]}
        rows.append(row)
        print(f"[{i + 1:3d}/{n_paths}] {rob.name:9s} {len(W)} wp  ours {1e3 * row['ours']['time']:6.1f} ms "
              f"({row['ours']['iterations']} its)  " + "  ".join(
                  f"{c} {1e3 * row[c]['time']:6.1f} ms ({row['ratios'][c]:.2f}x)" for c in CALLS[1:]), flush=True)
    return rows


def run_limit_kinds(n_paths: int, seed: int):
    """Jerk- and torque-limited retiming against the peer for each, alternating per path.

    The first ``n_paths`` benchmark paths (Panda): ``robot.limits`` (libfranka's
    jerk) against COPP's TOPP3-SOCP at 100 and 1000 stations (``jerk.copp_topp3``, as in
    ``jerk.py``), and torque limits from ``torque.torque_limits`` (torque binds) against
    ``retime(method="toppra")`` with toppra's ``JointTorqueConstraint`` (1000 grid points).
    Returns one dict per path: wall times and durations (None where a call failed).
    """
    import jerk
    import torque

    rb = jointtime.load_robot("panda")
    calls = ("ours-jerk", "copp3-100", "copp3-1000", "ours-torque", "toppra-torque")
    rows = []
    for i in range(n_paths):
        rng = np.random.default_rng([seed, i])
        path = jointtime.JointPath.from_waypoints(rb.random_waypoints(int(rng.integers(2, 9)), rng))
        lim_j = rb.limits
        lim_t = jointtime.Limits(rb.limits.velocity, rb.limits.acceleration, torque=torque.torque_limits(rb, path),
                                 model=rb.model)
        row = {"index": i, "waypoints": len(path.waypoints)}
        k = i % len(calls)
        for c in calls[k:] + calls[:k]:
            if c.startswith("copp3"):
                res, wall = jerk.copp_topp3(path, lim_j, int(c.split("-")[1]))
                dur = res["duration"] if isinstance(res, dict) else None
            else:
                lim, method = (lim_j, "continuous") if c == "ours-jerk" else (
                    lim_t, "continuous" if c == "ours-torque" else "toppra")
                out, wall = common.timed(jointtime.retime, path, lim, method)
                dur = out.duration if isinstance(out, jointtime.Trajectory) else None
            row[c] = {"time": wall, "duration": dur}
        rows.append(row)
        print(f"[{i + 1:3d}/{n_paths}] limit kinds: " + "  ".join(
            f"{c} {1e3 * row[c]['time']:.1f} ms" for c in calls), flush=True)
    return rows


def limit_kinds_md(rows) -> list[str]:
    def ratio(a, b, what):
        r = np.array([x[a][what] / x[b][what] for x in rows if x[a]["duration"] and x[b]["duration"]])
        return f"{np.median(r):.3f} ({r.min():.3f}-{r.max():.3f})" if len(r) else "n/a"

    def med_ms(c):
        return f"{1e3 * np.median([x[c]['time'] for x in rows]):.1f}"

    def fails(c):
        return str(sum(x[c]["duration"] is None for x in rows))

    table = [["jerk (libfranka's, `robot.limits`)", "COPP TOPP3-SOCP, 100 stations", med_ms("ours-jerk"),
              med_ms("copp3-100"), ratio("ours-jerk", "copp3-100", "time"),
              ratio("ours-jerk", "copp3-100", "duration"), f"{fails('ours-jerk')} / {fails('copp3-100')}"],
             ["jerk (libfranka's, `robot.limits`)", "COPP TOPP3-SOCP, 1000 stations", med_ms("ours-jerk"),
              med_ms("copp3-1000"), ratio("ours-jerk", "copp3-1000", "time"),
              ratio("ours-jerk", "copp3-1000", "duration"), f"{fails('ours-jerk')} / {fails('copp3-1000')}"],
             ["torque (binding, `torque.py`'s rule)", "TOPP-RA + JointTorqueConstraint, 1000", med_ms("ours-torque"),
              med_ms("toppra-torque"), ratio("ours-torque", "toppra-torque", "time"),
              ratio("ours-torque", "toppra-torque", "duration"),
              f"{fails('ours-torque')} / {fails('toppra-torque')}"]]
    return ["## With every limit kind", "",
            f"The first {len(rows)} paths (Panda), the five calls alternating per path (`run_limit_kinds`). "
            "Ratios are ours / the peer per path, median (range); durations are not comparable across rows "
            "(different limits). Limit ratios of these motions are checked in `jerk.py` and `torque.py`.", "",
            common.md_table(["limits", "peer", "ours [ms]", "peer [ms]", "time ours / peer", "duration ours / peer",
                             "failures (ours / peer)"], table), ""]


def main(argv=None) -> int:
    def extra(p):
        p.add_argument("--paths", type=int, default=None, help="number of paths (default 60, quick 4)")
        p.add_argument("--limit-paths", type=int, default=None,
                       help="paths with jerk and with torque limits (default 20, quick 2)")
        p.add_argument("--seed", type=int, default=7)
        p.add_argument("--robots", default="panda", help="comma-separated, in turn (default panda)")

    args = common.parse_args(__doc__.splitlines()[0], argv, extra)
    n = args.paths or (4 if args.quick else 60)
    robots = tuple(args.robots.split(","))
    # warm-up (imports, first PIQP set-up, toppra's solver wrapper, COPP): not timed
    rob, path = common.random_case(0, args.seed + 1, robots)
    jointtime.retime(path, rob.limits.without_jerk())
    jointtime.retime(path, rob.limits.without_jerk(), "toppra")
    toppra_own(path.waypoints, rob.limits.without_jerk(), path.knots_u)
    common.copp_topp2(path, rob.limits.without_jerk(), 100)
    rows = run(n, args.seed, robots)
    kinds = run_limit_kinds(args.limit_paths or (2 if args.quick else 20), args.seed)

    t = {c: np.array([r[c]["time"] for r in rows]) for c in CALLS}
    ratio = {c: t["ours"] / t[c] for c in CALLS[1:]}
    table = []
    for c in CALLS:
        dur = [r[c]["duration"] for r in rows]
        fails = sum(d is None for d in dur)
        grid = [r[c].get("grid_points") for r in rows if r[c].get("grid_points") is not None]
        table.append([c, f"{1e3 * np.median(t[c]):.1f}", f"{1e3 * np.percentile(t[c], 90):.1f}",
                      "1" if c == "ours" else f"{np.median(ratio[c]):.2f}",
                      "–" if c == "ours" else f"{ratio[c].min():.2f} .. {ratio[c].max():.2f}",
                      f"{int(np.median(grid))}" if grid else ("1000" if c == "toppra-1000" else "–"),
                      str(fails)])
    # our duration relative to each toppra variant (different spline for the toppra-own rows)
    dur_rel = {c: np.median([r["ours"]["duration"] / r[c]["duration"] for r in rows if r[c]["duration"]])
               for c in CALLS[1:]}

    # where our time goes
    keys = ["rows", "objective", "qp", "check"]
    parts = {k: np.array([r["ours"]["timings"].get(k, np.nan) for r in rows]) for k in keys}
    scp = np.array([r["ours"]["scp"] for r in rows])
    total = t["ours"]
    scp_other = scp - sum(parts.values())
    outside = total - scp
    frac = [["QP rows (constraint assembly)", parts["rows"]], ["objective model", parts["objective"]],
            ["PIQP (set-up + solve)", parts["qp"]],
            ["dense checks in the SCP", parts["check"]],
            ["rest of the SCP (grid, sample points, refinement, line search)", scp_other],
            ["outside the SCP (input checks, final gate, Trajectory)", outside]]
    split = [[name, f"{1e3 * np.median(v):.1f}", f"{100 * np.median(v / total):.0f}%"] for name, v in frac]
    its = np.array([r["ours"]["iterations"] for r in rows])
    solves = [r["ours"]["timings"].get("qp_solves") for r in rows]
    solves = np.array([s for s in solves if s is not None])
    extra_info = (f"SCP iterations: median {np.median(its):.0f} (range {its.min()}..{its.max()})"
                  + (f"; QP solves: median {np.median(solves):.0f} (range {solves.min()}..{solves.max()})"
                     if solves.size else "")
                  + f"; grid points: median {np.median([r['ours']['grid_points'] for r in rows]):.0f}; "
                  f"sample points: median {np.median([r['ours']['sample_points'] for r in rows]):.0f}; "
                  f"time per SCP iteration: median {1e3 * np.median(scp / its):.1f} ms.")
    t1000 = np.array([r["toppra-1000"]["toppra_time"] or np.nan for r in rows])
    i1000 = np.array([r["toppra-1000"]["info_time"] for r in rows])
    iours = np.array([r["ours"]["info_time"] for r in rows])
    inner = (f"Inside `retime(method=\"toppra\")` (median): TOPP-RA's own `compute_parameterization` "
             f"{1e3 * np.nanmedian(t1000):.1f} ms, `info.solve_time` {1e3 * np.median(i1000):.1f} ms, the whole "
             f"call {1e3 * np.median(t['toppra-1000']):.1f} ms: the rest is our wrapper's path evaluation and the "
             f"final dense check of the returned trajectory (both inside `info.solve_time`). Ours: "
             f"`info.solve_time` {1e3 * np.median(iours):.1f} ms of {1e3 * np.median(total):.1f} ms. Ratio of "
             f"`info.solve_time`s, ours/toppra-1000: {np.median(iours / i1000):.1f}x; ours (whole call) / "
             f"TOPP-RA's own solve at 1000 points: {np.nanmedian(total / t1000):.1f}x.")
    print("  " + inner)
    pb = np.median([r["path_build"] for r in rows])
    ib = np.median([r["toppra"]["interp_build"] for r in rows])
    summary_line = (f"median per-path time ratio ours/toppra(own defaults) = {np.median(ratio['toppra']):.2f}x, "
                    f"ours/toppra(ss in [0,1]) = {np.median(ratio['toppra-01']):.2f}x, "
                    f"ours/toppra(1000 pts, our path) = {np.median(ratio['toppra-1000']):.2f}x, "
                    f"ours/toppra(our grid size) = {np.median(ratio['toppra-grid']):.2f}x, "
                    f"ours/COPP TOPP2-RA(our grid size) = {np.median(ratio['copp-grid']):.2f}x")
    print(summary_line)
    for name, ms, pc in split:
        print(f"  {name:50s} {ms:>7} ms  {pc:>4}")
    print("  " + extra_info)

    md = ["# Benchmark: solve time of jointtime against TOPP-RA", "",
          common.provenance("benchmark.py", args.argv), "",
          f"{n} seeded random paths ({', '.join(robots)} in turn, 2..8 waypoints, "
          f"`np.random.default_rng([{args.seed}, i])`), the {len(CALLS)} calls alternating in one process after an "
          "untimed warm-up. Times are wall-clock per call; ratios are ours / that call, per path, then the "
          "median. `toppra` is TOPP-RA as its documentation uses it: `SplineInterpolator(ss, waypoints)` with "
          "`ss` the chord length (the same parametrisation as ours), default constraints "
          "(`JointAccelerationConstraint` with interpolation discretisation), default grid from "
          "`propose_gridpoints`, `compute_trajectory()`; `toppra-01` uses `ss = linspace(0, 1, n)` as in "
          "toppra's examples; `toppra-1000` is `retime(path, limits, method=\"toppra\")` (1000 grid points, our "
          "quintic path, our constant-acceleration evaluation); `toppra-grid` the same with as many grid points as "
          "our grid has nodes; `copp-grid` is COPP's TOPP2-RA (`copp-py`) on our path at that many stations "
          "(path sampling included).", "",
          common.md_table(["call", "median [ms]", "90th pct [ms]", "ours / this (median)", "ours / this (range)",
                           "grid points (median)", "failures"], table), "",
          f"**{summary_line}.**", "", inner, "",
          "Our duration relative to each: " + ", ".join(f"{c} {v:.4f}" for c, v in dur_rel.items()) +
          " (the `toppra` and `toppra-01` rows follow toppra's own cubic spline through the waypoints, "
          "a different geometry from our quintic, so only `toppra-1000` compares durations on one path).", "",
          f"Path construction, not included above: `JointPath.from_waypoints` {1e3 * pb:.2f} ms, "
          f"`toppra.SplineInterpolator` {1e3 * ib:.2f} ms (medians).", "",
          "## Where our time goes (medians over the paths)", "",
          common.md_table(["part of `retime()`", "median [ms]", "share of the call (median)"], split), "",
          extra_info, "",
          *limit_kinds_md(kinds),
          "## Per path", "",
          common.md_table(["path", "robot", "waypoints", "ours [ms]", "SCP its", *(f"ours / {c}" for c in CALLS[1:])],
                          [[str(r["index"]), r["robot"], str(r["waypoints"]), f"{1e3 * r['ours']['time']:.1f}",
                            str(r["ours"]["iterations"]), *(f"{r['ratios'][c]:.2f}" for c in CALLS[1:])]
                           for r in rows])]
    common.write_text(args.out / "benchmark.md", "\n".join(md))
    common.write_json(args.out / "benchmark.json", {"command": common.command_line("benchmark.py", args.argv),
                                                  "library": common.library_version(), "rows": rows,
                                                  "limit_kinds": kinds})
    return 0


if __name__ == "__main__":
    sys.exit(main())
