"""A straight line's SCP solution, tabulated: the first iterate and refinement rounds of a line.

Along a straight line from rest to rest under joint velocity and acceleration limits alone
(the case :func:`jointtime.retime.default_segments` gives its own grid), both limits bound
the path speed and acceleration by constants, ``V`` and ``A``: those of the binding joints
(:func:`jointtime.constraints.order2_binding` keeps the rows of one joint per sign).  On
the unit path ``s = u / L`` and in the time ``tau = t V / L`` the problem is
``ds/dtau <= 1``, ``|d^2 s / dtau^2| <= rho`` with the one number ``rho = L A / V^2``, and
the unknowns map exactly: ``l = log(udot)`` shifts by ``log(V / L)``, ``k = dl/ds`` is
unchanged.  So the SCP's run on every line with the same ``rho`` is the same run: its
refinement rounds (the cells where the limits are exceeded between the sample points, where
in them, by how much) and its last iterate.

The table holds them at :data:`RHO_STEP`-spaced ``rho`` (:func:`build`, on a one-joint line
of length 1 with ``V = 1``, ``A = rho``), stored with the package (``linetable.npz``).  For
a new line, :func:`lookup` interpolates the iterate between the two neighbouring entries (in
``log rho``) and takes the rounds of the nearer one; :func:`jointtime.scp.solve` places the
rounds before the first QP and starts from the iterate, whose step to the first QP's solution
is then within the convergence test's ``sqrt(tol)`` (``jointtime.scp.loop.decide``): one QP and
one dense check instead of two or three of each.  The table only starts the SCP; the rows, the
convergence test, the dense checks and the final gate are the same as without it, so an entry
that does not fit (a stale table, another machine's rounding) costs QPs, and at most the
tightening of its rounds' cells (a slightly slower motion), never a limit.

    python -c "from jointtime.scp import linetable; linetable.build()"   # after a change to the SCP
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import NamedTuple

import numpy as np

#: Range and spacing of the tabulated ``rho = L A / V^2`` (``log rho`` steps).
RHO_MIN, RHO_MAX, RHO_STEP = 0.05, 1000.0, 0.02

TABLE = Path(__file__).with_name("linetable.npz")


class Warm(NamedTuple):
    """A first iterate and the refinement rounds to place before it (:func:`jointtime.scp.solve`).

    ``l`` (relative to the order-1 speed cap, :func:`jointtime.scp.loop.line_speed`) and ``k``
    at the grid's nodes; ``rounds``: each round's ``(cells, tau, worst)``, as
    :meth:`jointtime.scp.problem.Problem.refine` takes them."""

    l: np.ndarray
    k: np.ndarray
    rounds: tuple


def rho_grid() -> np.ndarray:
    """The tabulated ``rho``."""
    return np.exp(np.arange(np.log(RHO_MIN), np.log(RHO_MAX) + 0.5 * RHO_STEP, RHO_STEP))


def _entry(rho: float) -> tuple[dict, int]:
    """The SCP's run on the one-joint line of length 1 with ``V = 1``, ``A = rho``: its record
    (:func:`jointtime.scp.solve`'s ``record``) and the grid's cells."""
    from ..limits import Limits
    from ..path import JointPath
    from ..retime import default_segments
    from . import Options, solve

    path = JointPath.from_waypoints(np.array([[0.0], [1.0]]))
    limits = Limits(np.array([1.0]), np.array([rho])).constraints
    segments = default_segments(path, limits)
    record: dict = {}
    solve(path, limits, "continuous", Options(segments=segments), (0.0, 0.0, 0.0, 0.0), record=record)
    return record, segments


def build(out: Path = TABLE) -> None:
    """Run :func:`_entry` at every tabulated ``rho`` and save the table to ``out``."""
    rhos = rho_grid()
    l_all, k_all, segs, n_nodes = [], [], [], []
    round_of_entry, cells, tau, worst, point_round = [], [], [], [], []
    for i, rho in enumerate(rhos):
        rec, segments = _entry(float(rho))
        l_all.append(rec["l"])
        k_all.append(rec["k"])
        segs.append(segments)
        n_nodes.append(len(rec["l"]))
        for c, t, w in rec["rounds"]:
            point_round.append(np.full(len(c), len(round_of_entry)))
            round_of_entry.append(i)
            cells.append(c)
            tau.append(t)
            worst.append(w)
    width = max(n_nodes)
    pad = lambda rows: np.array([np.r_[r, np.full(width - len(r), np.nan)] for r in rows], np.float32)  # noqa: E731
    # (single precision: a warm start needs l to 1e-7, far below the step the convergence test takes)
    np.savez_compressed(out, rho=rhos, segments=np.array(segs, np.int32), nodes=np.array(n_nodes, np.int32),
                        l=pad(l_all), k=pad(k_all), round_of_entry=np.array(round_of_entry, np.int32),
                        point_round=np.concatenate(point_round).astype(np.int32),
                        cells=np.concatenate(cells).astype(np.int32), tau=np.concatenate(tau).astype(np.float32),
                        worst=np.concatenate(worst).astype(np.float32))


@functools.cache
def _table() -> dict | None:
    """The stored table (None if the package has none)."""
    if not TABLE.exists():
        return None
    with np.load(TABLE, allow_pickle=False) as z:
        return {name: z[name] for name in z.files}


def _rounds(t: dict, entry: int) -> tuple:
    """Entry ``entry``'s rounds, each ``(cells, tau, worst)``."""
    out = []
    for r in np.flatnonzero(t["round_of_entry"] == entry):
        at = t["point_round"] == r
        out.append((t["cells"][at].astype(np.intp), t["tau"][at].astype(float), t["worst"][at].astype(float)))
    return tuple(out)


def lookup(rho: float, segments: int) -> Warm | None:
    """The warm start of a line with ``rho = L A / V^2`` on a grid of ``segments`` cells: the
    iterate interpolated in ``log rho`` between the two entries around it and the rounds of the
    nearer; None outside the table or where the entries around it have another grid."""
    t = _table()
    if t is None or not (np.isfinite(rho) and t["rho"][0] <= rho <= t["rho"][-1]):
        return None
    i = int(np.clip(np.searchsorted(t["rho"], rho, side="right") - 1, 0, len(t["rho"]) - 2))
    if t["segments"][i] != segments or t["segments"][i + 1] != segments or t["nodes"][i] != t["nodes"][i + 1]:
        return None
    w = (np.log(rho) - np.log(t["rho"][i])) / (np.log(t["rho"][i + 1]) - np.log(t["rho"][i]))
    n = int(t["nodes"][i])
    l = (1.0 - w) * t["l"][i, :n].astype(float) + w * t["l"][i + 1, :n]
    k = (1.0 - w) * t["k"][i, :n].astype(float) + w * t["k"][i + 1, :n]
    return Warm(l, k, _rounds(t, i if w <= 0.5 else i + 1))
