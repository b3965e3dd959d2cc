"""Command line: ``jointtime demo`` and ``jointtime compare``."""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from . import load_robot, retime
from .metrics import summary
from .path import JointPath

DEMO_SEED = 3


def demo_path(robot_name: str = "panda", waypoints: int = 5, seed: int = DEMO_SEED):
    robot = load_robot(robot_name)
    W = robot.random_waypoints(waypoints, np.random.default_rng(seed))
    return robot, JointPath.from_waypoints(W)


def format_table(rows: dict[str, dict[str, float]]) -> str:
    head = (f"{'method':<14}{'duration [s]':>13}{'vel ratio':>11}{'acc ratio':>11}"
            f"{'max dacc/1ms':>14}{'peak jerk':>12}{'end acc':>9}{'solve [ms]':>12}")
    lines = [head, "-" * len(head)]
    for name, m in rows.items():
        lines.append(
            f"{name:<14}{m['duration']:>13.4f}{m['velocity_ratio']:>11.6f}{m['acceleration_ratio']:>11.6f}"
            f"{m['acc_change_1ms']:>14.4f}{m['peak_jerk']:>12.4g}{m['end_acceleration']:>9.1e}"
            f"{1e3 * m['solve_time']:>12.1f}"
        )
    lines.append("ratios: worst |value| / limit over 20001 instants; max dacc/1ms: largest change of "
                 "a joint acceleration over 1 ms / its limit; end acc: |qddot| / limit at t = 0, T")
    return "\n".join(lines)


def demo(out: Path, robot_name: str = "panda") -> dict:
    robot, path = demo_path(robot_name)
    trajs = {m: retime(path, robot.limits, m) for m in ("continuous", "discontinuous", "toppra")}
    rows = {m: summary(t) for m, t in trajs.items()}
    print(f"{robot.name}: {robot.dof} joints, {len(path.waypoints)} waypoints, path length {path.length:.3f} rad")
    print(format_table(rows))
    try:
        from .plotting import figure_profiles
    except ImportError:  # matplotlib missing
        print("matplotlib is not installed: no figure written (pip install 'jointtime[plot]')")
        return rows
    out.mkdir(parents=True, exist_ok=True)
    f = figure_profiles(path, robot.limits, trajs, out / f"demo_{robot.name}.png")
    print(f"figure: {f}")
    return rows


COMPARISONS = ("paper_figures", "head_to_head", "benchmark", "scaling", "grid_study")


def comparisons_dir() -> Path:
    """The repository's ``comparisons/`` folder: under the working directory, else beside the package."""
    for root in (Path.cwd(), Path(__file__).resolve().parent.parent):
        d = root / "comparisons"
        if (d / "common.py").exists():
            return d
    raise FileNotFoundError(
        "no comparisons/ folder found (run `jointtime compare` from a checkout of the repository)")


def compare(quick: bool = False, only=None, out: Path | None = None) -> int:
    """Run the comparison scripts one after the other, each in its own process."""
    d = comparisons_dir()
    names = list(only or COMPARISONS)
    failed = []
    for name in names:
        cmd = [sys.executable, str(d / f"{name}.py")] + (["--quick"] if quick else [])
        if out is not None:
            cmd += ["--out", str(out)]
        print(f"== {name}: {' '.join(cmd[1:])}", flush=True)
        t0 = time.perf_counter()
        rc = subprocess.call(cmd)
        print(f"== {name}: {'ok' if rc == 0 else f'FAILED (exit {rc})'} in {time.perf_counter() - t0:.1f} s",
              flush=True)
        if rc:
            failed.append(name)
    where = out or d / "results" / ("quick" if quick else "")
    print(f"outputs in {where}" + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="jointtime")
    sub = parser.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="retime a Panda path with all three methods and print a table")
    d.add_argument("--robot", default="panda")
    d.add_argument("--out", type=Path, default=Path("jointtime-demo"))
    c = sub.add_parser("compare", help="run the comparisons/ scripts (results in comparisons/results/)")
    c.add_argument("--quick", action="store_true",
                   help="a small subset (few paths), written to comparisons/results/quick/")
    c.add_argument("--only", nargs="+", choices=COMPARISONS, help="run only these comparisons")
    c.add_argument("--out", type=Path, default=None, help="write every output here instead")
    args = parser.parse_args(argv)
    if args.command == "demo":
        demo(args.out, args.robot)
    elif args.command == "compare":
        return compare(args.quick, args.only, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
