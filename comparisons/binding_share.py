"""How many order-2 entries the QP keeps (``constraints.order2_binding``), and whether each left out is implied.

On the benchmark's Panda paths (seed 7, 2-8 waypoints), with joint limits and with
``torque.py``'s torque limits, at ``--points`` evenly spaced points per path: the share of
the (point, sign, component) entries kept, against the share a test against every other
component's line would keep (the Pareto front of each point's lines at ``x_1 = 0`` and at the
speed cap), and with ``--lp`` every entry left out checked by scipy's LP (HiGHS): the largest
value its row reaches over the states the other rows admit, relative to its bound.

    python comparisons/binding_share.py [--paths 30] [--points 300] [--lp]
"""

from __future__ import annotations

import argparse

import numpy as np

import jointtime
from jointtime import constraints as cons


def pareto_kept(cf, X: np.ndarray) -> int:
    """Entries no other line of the same kind lies below at both ends of ``[0, X]``."""
    a, b = cf.a.T, cf.b.T
    up, down = np.broadcast_to(cf.up, cf.a.shape).T, np.broadcast_to(cf.down, cf.a.shape).T
    m = a.shape[0]
    first = (np.arange(m)[:, None] < np.arange(m)[None, :])[:, :, None]
    kept = 0
    with np.errstate(divide="ignore", invalid="ignore"):
        for t in (1.0, -1.0):
            sign_plus = (a > 0) if t > 0 else ~(a > 0)
            g = np.where(sign_plus, up, down) / np.abs(a)
            at_X = g + (-t * b / a) * X
            below = (g[:, None] <= g[None]) & (at_X[:, None] <= at_X[None])
            same = below & below.transpose(1, 0, 2)
            below &= ~same | first
            kept += int((~below.any(axis=0)).sum())
    return kept


def lp_excess(cf, p: int, sign: int, j: int, X: float) -> float:
    """Largest ``value / bound`` of entry ``(sign, j)`` at point ``p`` over the states the point's
    other entries admit with ``0 <= udot^2 <= X`` (inf if unbounded)."""
    from scipy.optimize import linprog

    w = np.r_[np.c_[cf.b[p], cf.a[p]], -np.c_[cf.b[p], cf.a[p]]]
    bound = np.r_[np.broadcast_to(cf.up, cf.a.shape)[p], np.broadcast_to(cf.down, cf.a.shape)[p]]
    r = (0 if sign > 0 else 1) * cf.a.shape[1] + j
    others = np.delete(np.arange(len(w)), r)
    res = linprog(-w[r], A_ub=w[others], b_ub=bound[others], bounds=[(0.0, X), (None, None)], method="highs")
    return np.inf if res.status == 3 else float(-res.fun / bound[r])


def main() -> None:
    import torque

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paths", type=int, default=30)
    ap.add_argument("--points", type=int, default=300)
    ap.add_argument("--lp", action="store_true", help="check every entry left out by an LP (slow)")
    args = ap.parse_args()
    rb = jointtime.load_robot("panda")
    total = kept = pareto = 0
    worst = 0.0
    for i in range(args.paths):
        rng = np.random.default_rng([7, i])
        path = jointtime.JointPath.from_waypoints(rb.random_waypoints(int(rng.integers(2, 9)), rng))
        for lim in (rb.limits.without_jerk(), jointtime.Limits(rb.limits.velocity, rb.limits.acceleration,
                                                               torque=torque.torque_limits(rb, path), model=rb.model)):
            cs = lim.constraints
            u = np.linspace(*path.interval, args.points)
            coeffs = [c.coefficients(path, u) for c in cs]
            l_speed = cons.smallest(cs, coeffs, "speed_cap", orders=(1,))
            X = np.exp(2.0 * l_speed)
            for c, cf in zip(cs, coeffs):
                if c.order != 2:
                    continue
                binds = cons.order2_binding(cf, l_speed, np.ones(len(u)))
                total += binds.size
                kept += int(binds.sum())
                pareto += pareto_kept(cf, X)
                if args.lp:
                    for p, s, j in zip(*np.nonzero(~binds)):
                        worst = max(worst, lp_excess(cf, p, 1 if s == 0 else -1, j, float(X[p])))
    print(f"{args.paths} paths x {args.points} points, joint and torque limits: {total} order-2 entries, "
          f"kept {kept} ({kept / total:.1%}); against every other line: {pareto} ({pareto / total:.1%})")
    if args.lp:
        print(f"largest value / bound of an entry left out, over the states the others admit: {worst:.9f}")


if __name__ == "__main__":
    main()
