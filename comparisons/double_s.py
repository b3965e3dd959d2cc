"""Jerk-limited motions along a line against the analytic optimum, the double S.

Along a straight line in joint space every joint's velocity, acceleration and jerk
limit is a limit on the path speed, acceleration and jerk, so the time-optimal
rest-to-rest motion is the double S (Biagiotti & Melchiorri, 2008, sec. 3.4;
``oracles/double_s.py``).  Lines between random Panda
configurations (6 long, 4 scaled to 1e-3..1e-1 of that), jerk at 1, 0.1 and 0.01 of
libfranka's, ``retime`` with 60 (default), 120 and 240 segments: the duration over the
double S's, which no valid motion can beat.  It measures how well the exponential cells
hold a constant-jerk phase.

    python comparisons/double_s.py [--quick] [--levels 1,0.1,0.01] [--segments 60,120,240]
                                   [--copp] [--out DIR]

``--copp`` adds COPP's TOPP3-SOCP at 1000 stations on each line, set up as in ``jerk.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from common import comma_list, parse_args, provenance, write_json, write_text

import jointtime
from jointtime import JointPath, JointtimeError, Limits, retime

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the repository's oracles/
from oracles.double_s import double_s_duration  # noqa: E402

LEVELS = (1.0, 0.1, 0.01)
SEGMENTS = (60, 120, 240)


def lines(n_long: int, n_short: int):
    rb = jointtime.load_robot("panda")
    lo, hi = rb.limits.position
    rng = np.random.default_rng(0)
    out = []
    for i in range(n_long + n_short):
        q0, q1 = (lo + (hi - lo) * rng.uniform(0.2, 0.8, 7) for _ in range(2))
        if i >= n_long:
            q1 = q0 + (q1 - q0) * 10 ** rng.uniform(-3, -1)
        out.append((q0, q1))
    return rb, out


def main(argv=None) -> int:
    def extra(p):
        p.add_argument("--levels", type=comma_list(float), default=LEVELS,
                       help="jerk levels, x libfranka's (comma-separated)")
        p.add_argument("--segments", type=comma_list(int), default=SEGMENTS,
                       help="grid segments to run (comma-separated)")
        p.add_argument("--copp", action="store_true",
                       help="also COPP's TOPP3-SOCP at 1000 stations (jerk.py's set-up; the compare extra)")

    args = parse_args(__doc__.splitlines()[0], argv, extra)
    levels, segments = args.levels, args.segments
    rb, pairs = lines(*((2, 1) if args.quick else (6, 4)))
    rows = []
    for i, (q0, q1) in enumerate(pairs):
        path = JointPath.from_waypoints([q0, q1])
        d = np.abs(q1 - q0) / np.linalg.norm(q1 - q0)
        for level in levels:
            lim = Limits(rb.limits.velocity, rb.limits.acceleration, jerk=level * rb.jerk)
            best = double_s_duration(path.length, *(np.min(x / d) for x in (lim.velocity, lim.acceleration,
                                                                               lim.jerk)))
            for seg in segments:
                try:
                    traj = retime(path, lim, segments=seg)
                except JointtimeError as e:  # counted and listed, not hidden
                    rows.append(dict(line=i, length=path.length, level=level, segments=seg, ratio=None,
                                     error=f"{type(e).__name__}: {e}"))
                    print(i, f"{path.length:.4f}", level, seg, rows[-1]["error"][:120], flush=True)
                    continue
                rows.append(dict(line=i, length=path.length, level=level, segments=seg,
                                 ratio=traj.duration / best, iterations=traj.info.iterations))
                print(i, f"{path.length:.4f}", level, seg, f"{rows[-1]['ratio']:.4f}", flush=True)
            if args.copp:
                from jerk import copp_topp3

                res, _ = copp_topp3(path, lim, 1000)
                ok = isinstance(res, dict)
                rows.append(dict(line=i, length=path.length, level=level, segments="COPP-1000",
                                 ratio=res["duration"] / best if ok else None, error=None if ok else res))
                print(i, f"{path.length:.4f}", level, "COPP-1000", rows[-1]["ratio"] or res, flush=True)
    lines_md = ["# Jerk-limited motions along a line against the double S", "",
                provenance("double_s.py", args.argv), "",
                f"{len(pairs)} lines, duration / double S (median, range over the lines):", "",
                "| jerk (x libfranka) | " + " | ".join(f"{s} segments" for s in segments)
                + (" | COPP TOPP3-SOCP, 1000 stations" if args.copp else "") + " |",
                "| :--- | " + " | ".join("---:" for _ in segments) + (" | ---:" if args.copp else "") + " |"]
    for level in levels:
        cells = []
        for seg in segments + (("COPP-1000",) if args.copp else ()):
            got = [x for x in rows if x["level"] == level and x["segments"] == seg]
            r = np.array([x["ratio"] for x in got if x["ratio"] is not None])
            failed = len(got) - len(r)
            cells.append((f"{np.median(r):.4f} ({r.min():.4f}-{r.max():.4f})" if len(r) else "-")
                         + (f", {failed} failed" if failed else ""))
        lines_md.append(f"| {level:g} | " + " | ".join(cells) + " |")
    worst = min(x["ratio"] for x in rows if x["ratio"] is not None and x["segments"] != "COPP-1000")
    lines_md += ["", f"Smallest ratio over all runs: {worst:.6f} (below 1 would be a motion faster than "
                 "the optimum, i.e. a broken limit)."]
    fails = [x for x in rows if x["ratio"] is None]
    if fails:
        what = {x["segments"]: f"{x['segments']} segments" if isinstance(x["segments"], int)
                else x["segments"] for x in fails}
        lines_md += ["", "Failures:", ""] + [f"- line {x['line']} (length {x['length']:.4g}), jerk {x['level']:g}, "
                                             f"{what[x['segments']]}: {x['error'][:300]}" for x in fails]
    write_text(args.out / "double_s.md", "\n".join(lines_md) + "\n")
    write_json(args.out / "double_s.json", rows)
    print("\n".join(lines_md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
