"""Shared helpers of the comparison scripts: seeded paths, provenance, tables, output folder.

The scripts are plain programs (``python comparisons/NAME.py [--quick] [--out DIR]``);
this module sits beside them and is imported as ``common``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import jointtime

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
QUICK_RESULTS = RESULTS / "quick"
METHODS = ("continuous", "discontinuous", "toppra")
ROBOTS = ("panda", "ur5", "talos_arm")


#: Prepended to the scripts that measure a fresh process's memory.  Linux keeps
#: ``ru_maxrss`` across fork and exec, so a child started from a large process reports
#: at least the parent's resident set at the fork (a child of a 600 MB process reported
#: 627 MB, its own high-water mark 11 MB); ``VmHWM`` is the new image's own.
PEAK_RSS = """
def peak_rss_mb():
    \"\"\"This process's own peak resident set [MB of 10^6 bytes] (``VmHWM``; elsewhere
    ``ru_maxrss``, which may include the parent's).\"\"\"
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024 / 1e6
    except OSError:
        pass
    import resource, sys
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / 1e6 if sys.platform == "darwin" else r * 1024 / 1e6  # (bytes on macOS, kB on Linux)
"""


def parse_args(description: str, argv=None, extra=None) -> argparse.Namespace:
    """``--quick`` (a small subset, for a smoke run) and ``--out`` (default results/ or results/quick/)."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--quick", action="store_true", help="a few paths only (smoke run)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default comparisons/results/, or results/quick/ with --quick)")
    if extra is not None:
        extra(p)
    args = p.parse_args(argv)
    if args.out is None:
        args.out = QUICK_RESULTS if args.quick else RESULTS
    args.out.mkdir(parents=True, exist_ok=True)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    return args


def comma_list(kind):
    """An argparse ``type``: ``"1,0.1"`` as a tuple of ``kind`` (for ``--levels``, ``--segments``)."""
    return lambda text: tuple(kind(x) for x in text.split(","))


def command_line(script: str, argv) -> str:
    """The command that reproduces an output, as written into the markdown files."""
    return " ".join(["python", f"comparisons/{Path(script).name}", *map(shlex.quote, argv)])


_ROBOT_CACHE: dict = {}


def robot(name: str) -> jointtime.Robot:
    if name not in _ROBOT_CACHE:
        _ROBOT_CACHE[name] = jointtime.load_robot(name)
    return _ROBOT_CACHE[name]


def random_case(index: int, seed: int = 2024, robots=ROBOTS, n_min: int = 2, n_max: int = 8):
    """Path number ``index`` of a seeded family: robot ``robots[index % len]``, 2..8 waypoints.

    Each path has its own generator ``np.random.default_rng([seed, index])``, so
    a subset (``--quick``) reproduces the same first paths as the full run.
    """
    rng = np.random.default_rng([seed, index])
    rob = robot(robots[index % len(robots)])
    n = int(rng.integers(n_min, n_max + 1))
    W = rob.random_waypoints(n, rng)
    return rob, jointtime.JointPath.from_waypoints(W)


def library_version() -> str:
    """The jointtime commit the numbers come from (``+dirty`` if its sources differ from it)."""
    pkg = Path(jointtime.__file__).resolve().parent
    stamp = pkg.parent / "COMMIT"
    if stamp.exists():  # an exported snapshot of a commit
        return stamp.read_text().strip()
    try:
        head = subprocess.run(["git", "-C", str(pkg), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(pkg), "status", "--porcelain", "--", "."],
                               capture_output=True, text=True, check=True).stdout.strip()
        return head + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return f"jointtime {jointtime.__version__} (no git)"


def provenance(script: str, argv) -> str:
    """A markdown block: command, library commit, date, machine."""
    import toppra  # noqa: F401  (version via metadata)
    from importlib.metadata import version

    from suite import DEFAULT, EXTRA

    name = Path(script).stem
    flags = (" --all" if name in EXTRA else "") + (" --quick" if "--quick" in argv else "")
    also = f" (or `jointtime compare{flags}`)" if name in DEFAULT + EXTRA else ""
    return "\n".join([
        f"Produced by `{command_line(script, argv)}`{also}.",
        "",
        f"- jointtime commit: `{library_version()}`; toppra {version('toppra')}, piqp {version('piqp')}, "
        f"numpy {np.__version__}, Python {platform.python_version()}",
        f"- date: {datetime.datetime.now().strftime('%Y-%m-%d %H:%M')}; machine: {platform.machine()}, "
        f"{os.cpu_count()} cores, shared with other jobs (timings are noisy; methods alternate per path)",
    ])


def md_table(header, rows, align=None) -> str:
    """A GitHub markdown table; ``rows`` are sequences of already formatted cells."""
    align = align or ["l"] + ["r"] * (len(header) - 1)
    sep = ["---:" if a == "r" else ":---" for a in align]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(sep) + " |"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def write_text(path: Path, text: str) -> Path:
    path.write_text(text.rstrip() + "\n")
    print(f"wrote {path}")
    return path


def write_json(path: Path, data) -> Path:
    def default(o):
        if isinstance(o, (np.floating, np.integer)):
            return o.item()
        if isinstance(o, np.ndarray):
            return o.tolist()
        raise TypeError(type(o))

    path.write_text(json.dumps(data, indent=1, default=default) + "\n")
    print(f"wrote {path}")
    return path


def timed(fn, *args, **kwargs):
    """``(result or exception, wall seconds)``; library errors are returned, not raised."""
    t0 = time.perf_counter()
    try:
        out = fn(*args, **kwargs)
    except jointtime.JointtimeError as e:
        out = e
    return out, time.perf_counter() - t0


def copp_topp2(path, limits, n: int):
    """COPP's TOPP2-RA (``copp-py``, the ``compare`` extra) on ``n`` uniform stations of ``path``.

    The same quintic path as ours, sampled (``q, q', q''``) at the stations, with the
    joint velocity and acceleration limits; rest to rest.  Returns ``(duration or None,
    seconds)``; the time covers the path sampling, the set-up and the solve (what
    ``retime(method="toppra")`` times as well), not the import.
    """
    import copp_py as copp

    t0 = time.perf_counter()
    s = np.linspace(*path.interval, n)
    rob = copp.Robot(path.dof)
    rob.append_s(s)
    rob.set_q(path(s, 0), path(s, 1), path(s, 2), 0)
    rob.add_velocity_limits(limits.velocity, -limits.velocity, start_idx_s=0)
    rob.add_acceleration_limits(limits.acceleration, -limits.acceleration, start_idx_s=0)
    try:
        a = copp.solver.topp2_ra.solve(copp.solver.topp2_ra.Problem(rob.constraints, (0, n - 1), (0.0, 0.0)))
    except copp.CoppError:
        return None, time.perf_counter() - t0
    elapsed = time.perf_counter() - t0
    duration, _ = copp.interpolation.s_to_t_topp2(s, np.maximum(a, 0.0))
    return float(duration), elapsed


def grid_nodes(path, limits=None, **options) -> int:
    """Grid nodes of ``retime(path, limits)`` rest to rest with ``options``, without solving
    (the default ``segments`` rule, :func:`jointtime.retime.default_segments`, and the
    refinement towards the ends)."""
    from jointtime.retime import default_segments
    from jointtime.scaling import make_grid
    from jointtime.scp import Options

    d = Options()
    constraints = () if limits is None else limits.constraints
    segments = options.get("segments", default_segments(path, constraints))
    ramp = options.get("ramp_fraction", d.ramp_fraction)
    return len(make_grid(0.0, 1.0, segments, (ramp, ramp), options.get("grading", d.grading), ramp=ramp))


def fmt(x, spec=".4f") -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "n/a"
    return format(x, spec)
