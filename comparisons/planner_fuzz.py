"""Planner-output fuzz at scale: the cases of oracles/planner_fuzz.py through ``retime_many`` on Dask.

The cases and their independent checker are those of ``oracles/planner_fuzz.py``
(see its docstring): near-duplicate waypoints, dense walks with corner blends, tiny
motions, reversals and random waypoints on four arms, with velocity/acceleration,
torque, jerk or jerk and torque limits and rest or moving ends.  The paths are built
here (``JointPath.from_waypoints`` on the raw waypoints, as a user would), retimed by
:func:`jointtime.retime_many` on a local Dask cluster, one batch per set of limits,
and the outcomes judged on the same cluster (the checker's TOPP-RA and RNEA runs are
the costly part).  Writes ``planner_fuzz.md`` and ``planner_fuzz.json``: the counts
per outcome, duration / TOPP-RA median, 99th percentile and worst per input kind,
and every case that did not end well with its seed.

    python comparisons/planner_fuzz.py --cases 30000 --workers 2
    python comparisons/planner_fuzz.py --quick            # 60 cases
    python -c "import oracles.planner_fuzz as f; \\
        c = f.make_case(SEED); print(c.describe()); print(f.run_case(c))"   # one case
"""

from __future__ import annotations

import collections
import concurrent.futures
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))  # the repository's oracles/
# the cluster's worker processes import the case generator too
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(HERE.parent), str(HERE)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])

import common  # noqa: E402
import numpy as np  # noqa: E402

import jointtime  # noqa: E402
import oracles.planner_fuzz as pf  # noqa: E402
from jointtime.batch import executor as batch_executor  # noqa: E402

SEED0 = 1_000_000


def _judge(seed: int, res, seconds: float) -> pf.Outcome:
    """On a worker: rebuild the case from its seed and judge the result."""
    case = pf.make_case(seed)
    path = res.path if isinstance(res, jointtime.Trajectory) else _path_or_none(case)
    return pf.judge(case, path, res, seconds)


def _path_or_none(case):
    try:
        return case.path()
    except jointtime.JointtimeError:
        return None


def _group_key(case: pf.Case) -> tuple:
    return (case.robot, case.limit_kind, case.torque_scale, case.jerk_scale)


def run(seeds, executor) -> tuple[dict, dict, float]:
    """Every case of ``seeds``: ``(cases, outcomes, wall seconds)``."""
    t0 = time.perf_counter()
    cases = {s: pf.make_case(s) for s in seeds}
    groups: dict = collections.defaultdict(list)
    results: dict = {}
    for s, c in cases.items():
        try:
            path = c.path()
        except Exception as e:  # noqa: BLE001 -- judged like any other outcome
            results[s] = (e, 0.0)
            continue
        groups[_group_key(c)].append((s, {"path": path, **c.boundary}))

    def batch(items):
        limits = cases[items[0][0]].limits()
        out = jointtime.retime_many([entry for _, entry in items], limits, executor=executor)
        return [(s, r) for (s, _), r in zip(items, out)]

    # one retime_many per set of limits, the batches side by side so the cluster stays busy
    with concurrent.futures.ThreadPoolExecutor(8) as threads:
        for done in threads.map(batch, groups.values()):
            for s, r in done:
                seconds = r.info.solve_time if isinstance(r, jointtime.Trajectory) else float("nan")
                results[s] = (r, seconds)
    print(f"retimed {len(cases)} cases in {time.perf_counter() - t0:.0f} s; judging", flush=True)
    order = sorted(results)
    futures = [executor.submit(_judge, s, *results[s]) for s in order]
    outcomes = {s: f.result() for s, f in zip(order, futures)}
    return cases, outcomes, time.perf_counter() - t0


def report(cases, outcomes, wall: float, what: str, argv) -> tuple[str, dict]:
    count = collections.Counter(o.kind for o in outcomes.values())
    mix = collections.Counter((c.kind, c.max_deviation is not None) for c in cases.values())
    rows, stats = [], {}
    for kind in pf.KINDS:
        for blend in (False, True):
            sel = [s for s in outcomes if cases[s].kind == kind and (cases[s].max_deviation is not None) == blend]
            r = np.array([outcomes[s].duration / outcomes[s].toppra for s in sel
                          if outcomes[s].kind == "valid" and "jerk" not in cases[s].limit_kind])
            rj = np.array([outcomes[s].duration / outcomes[s].toppra for s in sel
                           if outcomes[s].kind == "valid" and "jerk" in cases[s].limit_kind])
            name = f"{kind}, {'corner blend' if blend else 'default spline'}"
            stats[name] = {"cases": len(sel), "valid_no_jerk": int(r.size), "valid_jerk": int(rj.size)}
            cells = [name, str(len(sel)), str(sum(outcomes[s].kind == "valid" for s in sel)),
                     str(sum(outcomes[s].kind == "infeasible" for s in sel)),
                     str(sum(not outcomes[s].ok for s in sel))]
            for a, key in ((r, "no_jerk"), (rj, "jerk")):
                if a.size:
                    q = (np.median(a), np.percentile(a, 99), a.max())
                    stats[name][key] = q
                    cells.append(" / ".join(f"{x:.4f}" for x in q))
                else:
                    cells.append("-")
            rows.append(cells)
    secs = np.array([o.seconds for o in outcomes.values() if np.isfinite(o.seconds)])
    bad = sorted(s for s, o in outcomes.items() if not o.ok)
    lines = [
        "# Planner-output fuzz through retime_many on a local Dask cluster", "",
        common.provenance(__file__, argv), "",
        f"{len(cases)} cases (seeds {min(cases)}..{max(cases)}) on {what}, wall time {wall:.0f} s.", "",
        "Outcomes: " + ", ".join(f"{k} {v}" for k, v in sorted(count.items())) + ".", "",
        "Input mix: " + ", ".join(f"{k}{' (blend)' if b else ''} {v}" for (k, b), v in sorted(mix.items())) + ".", "",
        f"Solve time of a returned motion: median {np.median(secs):.2f} s, max {secs.max():.1f} s; "
        f"over 60 s: {int((secs > 60).sum())}." if secs.size else "", "",
        "Duration / TOPP-RA on the same path (1000 grid points and four per narrowest corner "
        "blend; jerk ignored by TOPP-RA, so the jerk column is a ratio to a lower bound): "
        "median / 99th percentile / worst.", "",
        common.md_table(["input", "cases", "valid", "infeasible (confirmed)", "failed",
                         "no jerk", "jerk limits"], rows), "",
        f"Cases that did not end well: {len(bad)}.", "",
    ]
    for s in bad:
        lines.append(f"- {outcomes[s].kind}: {cases[s].describe()}: {outcomes[s].detail[:300]}")
    data = {"cases": len(cases), "wall_s": wall, "outcomes": dict(count), "stats": stats,
            "bad": {s: [outcomes[s].kind, outcomes[s].detail[:300]] for s in bad}}
    return "\n".join(lines), data


def main(argv=None) -> None:
    args = common.parse_args(__doc__.splitlines()[0], argv, extra=lambda p: (
        p.add_argument("--cases", type=int, default=None, help="number of cases (default 30000, quick 60)"),
        p.add_argument("--seed0", type=int, default=SEED0, help="first seed"),
        p.add_argument("--workers", type=int, default=None, help="Dask worker processes (default: all cores)")))
    n = args.cases or (60 if args.quick else 30_000)
    with batch_executor(None, args.workers, "dask") as (ex, what):
        cases, outcomes, wall = run(range(args.seed0, args.seed0 + n), ex)
    text, data = report(cases, outcomes, wall, what, args.argv)
    print(text)
    common.write_text(args.out / "planner_fuzz.md", text)
    common.write_json(args.out / "planner_fuzz.json", data)


if __name__ == "__main__":
    main()
