"""The converged iterate's local slow-down (``jointtime.scp.slowdown``) on the benchmark's paths.

On the benchmark's Panda paths (seed 7, 2-8 waypoints; ``--kind torque`` adds
``torque.py``'s torque limits), every call's attempts at the converged iterate
(``scp.loop.slow_down_locally``): how many, how many kept, and for each kept one its cost
on the duration (local drop and the uniform slow-down of what its check still finds)
against what the uniform slow-down alone would cost for the same excess.  Then each path
once more with the local slow-down switched off (the refinement round and another QP, as
before it existed): the durations' relative change and the QP solves per call.

    python comparisons/local_slowdown.py [--paths 60] [--kind joint|torque]
"""

from __future__ import annotations

import argparse
import importlib

import numpy as np
from cost_model import _limits_of, benchmark_paths

import jointtime

loop = importlib.import_module("jointtime.scp.loop")


def run(n: int, kind: str) -> dict:
    own = loop.slow_down_locally
    tries = []

    def recorded(st, prob, chk, points, refine_above):
        kept = own(st, prob, chk, points, refine_above)
        uniform = float(np.expm1(-loop.uniform_shift(prob.limits, chk)))  # 1/s - 1, the same excess
        cost = None
        if kept:
            shift = loop.uniform_shift(prob.limits, st.slowed.result)
            cost = prob.time(st.slowed.lowered) * np.exp(-shift) / st.durations[-1] - 1
        tries.append((kept, cost, uniform))
        return kept

    rows = []
    for rb, W, path in benchmark_paths(n, 7):
        lim = _limits_of(jointtime, rb, path, kind)
        loop.slow_down_locally = recorded
        first = len(tries)
        try:
            on = jointtime.retime(path, lim)
            loop.slow_down_locally = lambda *args: False
            off = jointtime.retime(path, lim)
        finally:
            loop.slow_down_locally = own
        qp_on, qp_off = (tr.info.details["timings"]["qp_solves"] for tr in (on, off))
        rows.append((len(W), on.duration / off.duration - 1, qp_on, qp_off, len(tries) - first))
    return {"rows": rows, "tries": tries}


def report(res: dict, kind: str) -> str:
    rows, tries = np.array(res["rows"], dtype=float), res["tries"]
    kept = [(c, u) for k, c, u in tries if k]
    lines = [(f"{len(rows)} Panda paths ({kind} limits): {len(tries)} attempts at a converged iterate, "
              f"{len(kept)} kept")]
    if kept:
        c, u = np.array(kept).T
        lines.append(f"  kept: cost on the duration median {np.median(c):.2e} (largest {c.max():.2e}); the uniform "
                     f"slow-down of the same excess {np.median(u):.2e} ({u.max():.2e}); ratio local / uniform "
                     f"median {np.median(c / u):.3f}, range {np.min(c / u):.3f}..{np.max(c / u):.3f}")
    d = rows[:, 1]
    lines.append(f"  against the refinement round instead: durations median {np.median(d):+.2e}, "
                 f"range {d.min():+.2e}..{d.max():+.2e}; QP solves per call {rows[:, 3].mean():.2f} -> "
                 f"{rows[:, 2].mean():.2f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paths", type=int, default=60)
    ap.add_argument("--kind", choices=("joint", "torque"), default="joint")
    args = ap.parse_args(argv)
    print(report(run(args.paths, args.kind), args.kind))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
