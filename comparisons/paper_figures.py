"""Analogues of the paper's Fig. 3 (profiles) and Fig. 4 (SCP robustness to the initial slack).

Fig. 3: on one Panda and one UR5 path, the path speed ``udot(u)`` of the three
methods against the velocity limit curve ``s(u)``, and the joint accelerations
of each method against their limits (with a zoom on the largest jump).

Fig. 4: on the Panda path, the SCP progress per iteration for the initial slack
``J^0`` in ``10**arange(-3, 4)`` (seven guesses over six orders of magnitude),
for the paper's objective (eq. 28, ``objective="paper"``) and for the default
(eq. 28 first, then the traversal time); prints the iteration from which each
guess stays within 0.5% of the final duration.

    python comparisons/paper_figures.py [--quick] [--out DIR]
"""

from __future__ import annotations

import sys

import numpy as np

import common
import jointtime
from jointtime.metrics import summary

# (robot, waypoints, seed, margin): margin shrinks the sampling box of
# Robot.random_waypoints so that the Panda path is not velocity-bound almost
# everywhere (its acceleration limits are high); both paths switch between
# velocity- and acceleration-limited arcs, like the paper's example.
FIG3_PATHS = (("panda", 5, 1, 0.30), ("ur5", 5, 2, 0.05))
SLACKS = 10.0 ** np.arange(-3, 4)
BAND = 0.005


def fig3_path(name, n, seed, margin):
    rob = common.robot(name)
    W = rob.random_waypoints(n, np.random.default_rng(seed), margin=margin)
    return rob, jointtime.JointPath.from_waypoints(W)


def settle_iteration(durations, final, band=BAND) -> int | None:
    """First iteration (1-based) from which the iterate's duration stays within ``band`` of ``final``."""
    d = np.asarray(durations)
    ok = np.abs(d - final) <= band * final
    for i in range(len(d)):
        if ok[i:].all():
            return i + 1
    return None


def main(argv=None) -> int:
    args = common.parse_args(__doc__.splitlines()[0], argv)
    from figures import figure_convergence, figure_fig3

    out = args.out
    md = ["# Paper figures: Fig. 3 and Fig. 4 analogues", "", common.provenance("paper_figures.py", args.argv), ""]

    # ---- Fig. 3 ---------------------------------------------------------
    md += ["## Fig. 3: path speed and joint accelerations", "",
           "Worst ratios over 20001 instants; max dacc/1ms: largest change of a joint acceleration "
           "over 1 ms divided by its limit; end acc: |qddot|/limit at t = 0 and T.", ""]
    for spec in FIG3_PATHS:
        name, n, seed, margin = spec
        rob, path = fig3_path(*spec)
        trajs = {m: jointtime.retime(path, rob.limits.without_jerk(), m) for m in common.METHODS}
        rows = []
        for m, tr in trajs.items():
            s = summary(tr)
            rows.append([m, f"{s['duration']:.4f}", f"{s['duration'] / trajs['toppra'].duration:.4f}",
                         f"{s['velocity_ratio']:.6f}", f"{s['acceleration_ratio']:.6f}",
                         f"{s['acc_change_1ms']:.3f}", f"{s['peak_jerk']:.3g}", f"{s['end_acceleration']:.2f}",
                         f"{1e3 * s['solve_time']:.0f}"])
        f = figure_fig3(path, rob.limits.without_jerk(), trajs, out / f"fig3_{name}.png",
                        title=f"{name}: {n} waypoints (seed {seed}, margin {margin}), "
                              f"path length {path.length:.2f} rad")
        print(f"{name}: " + ", ".join(f"{m} {tr.duration:.4f} s" for m, tr in trajs.items()))
        md += [f"### {name} ({rob.dof} joints, {n} waypoints, seed {seed}, margin {margin}, "
               f"length {path.length:.2f} rad)", "", f"![{f.name}]({f.name})", "",
               common.md_table(["method", "T [s]", "T / toppra", "vel ratio", "acc ratio", "max dacc/1ms",
                                "peak jerk [rad/s^3]", "end acc", "solve [ms]"], rows), ""]

    # ---- Fig. 4 ---------------------------------------------------------
    rob, path = fig3_path(*FIG3_PATHS[0])
    slacks = SLACKS[::3] if args.quick else SLACKS  # quick: 1e-3, 1, 1e3
    runs, rows = {}, []
    final_default = None
    for J0 in slacks:
        tr = jointtime.retime(path, rob.limits.without_jerk(), initial_slack=float(J0))
        tp = jointtime.retime(path, rob.limits.without_jerk(), initial_slack=float(J0), objective="paper")
        label = f"1e{int(np.log10(J0)):+d}"
        runs[label] = {"paper": tp.info.history, "durations": tr.info.durations}
        final_default = tr.duration if final_default is None else final_default
        it_d = settle_iteration(tr.info.durations, tr.duration)
        it_p = settle_iteration(tp.info.durations, tp.duration)
        phases = tr.info.details.get("phases", ())
        paper_its = sum(1 for p in phases if p == "paper")
        rows.append([label, f"{tr.info.durations[0]:.4g}", str(it_d), str(tr.info.iterations), str(paper_its),
                     f"{tr.duration:.5f}", str(it_p), str(tp.info.iterations), f"{tp.duration:.5f}",
                     f"{tp.info.history[-1]:.4f}"])
        print(f"initial_slack {J0:8.0e}: default within 0.5% from iteration {it_d} of {tr.info.iterations} "
              f"(T = {tr.duration:.5f} s); objective='paper' from {it_p} of {tp.info.iterations} "
              f"(T = {tp.duration:.5f} s)")
    finals = [float(r[5]) for r in rows]
    f = figure_convergence(runs, out / "fig4_panda.png", final=float(np.median(finals)), band=BAND,
                           title="panda path of Fig. 3: SCP from initial slacks J^0 = "
                                 + ", ".join(runs))
    md += [f"## Fig. 4: SCP from {len(slacks)} initial slacks (Panda path above)", "", f"![{f.name}]({f.name})", "",
           "`within 0.5% from`: first SCP iteration from which the traversal time of every later iterate "
           "is within 0.5% of the final duration. `(28) its`: iterations spent on eq. (28) before the "
           "time polish. Iteration 1 is the first QP solve, linearised at the initial slack.", "",
           common.md_table(["J^0", "T after it. 1 [s]", "within 0.5% from", "iterations", "(28) its",
                            "final T [s]", "paper: within 0.5% from", "paper: iterations", "paper: final T [s]",
                            "paper: final (28)"], rows), "",
           f"Spread of final durations (default objective): {min(finals):.6f} .. {max(finals):.6f} s "
           f"({(max(finals) / min(finals) - 1) * 100:.2g}%)."]
    common.write_text(out / "paper_figures.md", "\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
