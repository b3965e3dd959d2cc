"""Jerk-limited random walks: a planner's dense output under joint jerk limits.

Panda random walks (``scaling.walk``: steps N(0, 0.01) rad, seeds 0 and 1) of 50 to
1000 waypoints under libfranka's jerk limits times 1, 0.1 and 0.01 (velocity and
acceleration limits as in ``scaling.py``).  Per walk and level: SCP iterations, QP
solves, refinement rounds, the final uniform slow-down, wall time (the faster of two
rounds), the duration over TOPP-RA's without jerk limits at 2000 grid points (a lower
bound of any jerk-limited motion, up to TOPP-RA's own grid error), and the worst
velocity, acceleration and jerk ratios at 20001 instants (jerk also by finite
differences of the acceleration).  COPP's TOPP3 is not run: at the station counts such
walks need it takes minutes per walk.

    python comparisons/jerk_walks.py [--quick] [--out DIR]
"""

from __future__ import annotations

from common import md_table, parse_args, provenance, robot, timed, write_json, write_text
from jerk import ours_kinematics, panda_jerk, peak, ratios
from scaling import walk

import jointtime

SIZES = (50, 250, 1000)
SEEDS = (0, 1)
LEVELS = (1.0, 0.1, 0.01)


def run(sizes, seeds, levels):
    rb = robot("panda")
    j0 = panda_jerk(rb)
    warm, _, warm_path = walk(20, 0)
    timed(jointtime.retime, warm_path, warm)  # untimed warm-up
    rows = []
    for n in sizes:
        for seed in seeds:
            free, _, path = walk(n, seed)
            ref = jointtime.retime(path, free, "toppra", grid_points=2000).duration
            for level in levels:
                lim = jointtime.Limits(free.velocity, free.acceleration, jerk=level * j0)
                best = None
                for _ in range(2):
                    traj, wall = timed(jointtime.retime, path, lim)
                    best = wall if best is None else min(best, wall)
                row = dict(waypoints=n, seed=seed, level=level, wall=best)
                if isinstance(traj, Exception):
                    row["error"] = f"{type(traj).__name__}: {traj}"
                else:
                    d = traj.info.details
                    t, v, a, j = ours_kinematics(traj)
                    row.update(duration=traj.duration, over_toppra=traj.duration / ref,
                               iterations=traj.info.iterations, qp_solves=d["timings"]["qp_solves"],
                               refinements=d["refinements"], scaled_by=d["scaled_by"],
                               ratios=ratios(lim, v, a, j, t))
                rows.append(row)
                print(f"walk {n:5d} seed {seed} jerk x{level:g}: {row.get('iterations')} its, "
                      f"{best:6.2f} s, T/TOPP-RA {row.get('over_toppra', float('nan')):.4f}", flush=True)
    return rows


def main(argv=None) -> int:
    args = parse_args(__doc__.splitlines()[0], argv)
    sizes, seeds = ((50,), (0,)) if args.quick else (SIZES, SEEDS)
    rows = run(sizes, seeds, LEVELS)
    table = []
    for r in rows:
        if "error" in r:
            table.append([r["waypoints"], r["seed"], f"{r['level']:g}", "failed: " + r["error"][:80]] + [""] * 8)
            continue
        q = r["ratios"]
        table.append([r["waypoints"], r["seed"], f"{r['level']:g}", r["iterations"], r["qp_solves"],
                      r["refinements"], f"{r['scaled_by']:.6f}", f"{r['wall']:.2f}", f"{r['over_toppra']:.4f}",
                      peak(q["velocity"]), peak(q["acceleration"]), f"{peak(q['jerk'])} ({peak(q['jerk_fd'])})"])
    md = ["# Jerk-limited random walks", "", provenance("jerk_walks.py", args.argv), "",
          __doc__.split("\n\n")[1].replace("\n", " "), "",
          md_table(["waypoints", "seed", "jerk (x libfranka)", "SCP its", "QP solves", "refinements",
                    "slow-down", "wall [s]", "T / TOPP-RA no jerk", "peak vel", "peak acc",
                    "peak jerk (FD of acc)"], table)]
    write_text(args.out / "jerk_walks.md", "\n".join(md))
    write_json(args.out / "jerk_walks.json", dict(rows=rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
