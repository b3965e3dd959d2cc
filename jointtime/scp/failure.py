"""Boundary states against the limits, and the one decision when no profile is found."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .. import constraints as cons
from ..errors import InfeasibleError, SolverError
from ..path import narrowest_blend
from .options import Boundary


def _boundary_values(limits, path, boundary):
    """Each limit's true ratio at the two ends, for the boundary states ``(sd0, sdd0, sdf, sddf)``
    (the limits whose value the state fixes: orders 1 and 2)."""
    u0, uf = path.interval
    sd = np.array([boundary[0], boundary[2]])
    sdd = np.array([boundary[1], boundary[3]])
    for lim in limits:
        if not cons.order_of(lim).state_bounded:
            continue
        cf = lim.coefficients(path, np.array([u0, uf]))
        yield lim, cf, cons.values(lim.order, cf, sd, sdd), cons.ratios(lim.order, cf, sd, sdd)


def check_boundary(path, limits, boundary) -> None:
    """Raise :class:`InfeasibleError` if a boundary state breaks a limit (naming the joint)."""
    for lim, cf, val, r in _boundary_values(limits, path, boundary):
        for e, where in enumerate(("start", "end")):
            j = int(np.argmax(r[e]))
            if r[e, j] > 1 + 1e-9:
                bound = cf.hi[e, j] if val[e, j] >= 0 else cf.lo[e, j]
                raise InfeasibleError(
                    f"{where} state: {cons.subject(lim, j)} {val[e, j]:.6g} exceeds its limit {bound:.6g}")


def end_headroom(path, limits, boundary, headroom: float) -> np.ndarray:
    """The headroom (relative to the limits) the cells at each end keep: ``headroom``, or
    half the room the end's state leaves below its nearest limit, if less.

    The cells at a moving end keep their bounds ``headroom`` inside the limits
    (:class:`jointtime.scp.problem.Problem`: no uniform slow-down can take back an
    excess there).  A state nearer its limit than that (a replanning switch from a joint
    riding its velocity or acceleration limit) must leave its ratio before the first sample
    points, very close to the end; with jerk limits the ratio can fall only at the
    rate they allow, and the first QP has no point (``docs/decisions.md``, "A boundary
    state inside the moving end's headroom").  ``boundary`` and ``path`` in the same
    units; orders 1 and 2, the limits the state fixes; shape (2,): start, end."""
    out = np.full(2, float(headroom))
    for _, _, _, r in _boundary_values(limits, path, boundary):
        out = np.minimum(out, 0.5 * (1.0 - r.max(axis=1)))
    return np.maximum(out, 0.0)


def shed_distance(boundary, path_jerk: np.ndarray, headroom: float) -> np.ndarray:
    """How far from each moving end (start, end) its path speed can first fall by ``headroom``
    (relative) at the path jerk ``path_jerk``: ``udot = udot_0 + uddot_0 t - j t^2 / 2`` reaches
    ``(1 - headroom) udot_0`` at ``t = (uddot_0 + sqrt(uddot_0^2 + 2 j headroom udot_0)) / j``
    (``uddot_0`` towards the path, time reversed at the final end), covering about ``udot_0 t``;
    0 at a resting end or without jerk limits (``path_jerk`` infinite)."""
    sd = np.array([boundary[0], boundary[2]])
    sdd = np.array([boundary[1], -boundary[3]])
    j = np.asarray(path_jerk, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (sdd + np.sqrt(sdd**2 + 2.0 * j * headroom * sd)) / j
    return np.where((sd > 0) & np.isfinite(j) & np.isfinite(t), sd * t, 0.0)


def cell_margins(u: np.ndarray, headroom: float, path, limits, boundary, ramps, path_jerk) -> np.ndarray:
    """Each cell's bounds relative to the limits with a moving end (grid nodes ``u``):
    ``1 - headroom``, and near an end whose state lies inside the headroom
    (:func:`end_headroom`) ``1`` less half the state's own room, within the larger of the
    end's ``ramps`` and its :func:`shed_distance` (a state riding its velocity limit sheds
    the headroom of its speed only at the jerk limits' pace)."""
    margin = np.full(len(u) - 1, 1.0 - headroom)
    room = end_headroom(path, limits, boundary, headroom)
    reach = np.maximum(ramps, shed_distance(boundary, path_jerk, headroom))
    moving = Boundary(*boundary).moving
    for near, end in ((u[:-1] < reach[0], 0), (u[1:] > 1.0 - reach[1], 1)):
        if moving[end]:
            margin[near] = np.maximum(margin[near], 1.0 - room[end])
    return margin


#: TOPP-RA grid points of the "is there any motion" verdict: fine enough that nearly
#: infeasible paths get no spurious motion (``docs/decisions.md``, "Failure verdicts").
VERDICT_GRID = 2000

#: Most grid points of the verdict on a corner-blend path (:func:`verdict_grid`).
VERDICT_GRID_MAX = 40_000


def verdict_grid(path) -> int:
    """TOPP-RA grid points of the verdict on ``path``: :data:`VERDICT_GRID`, or on a
    corner-blend path enough for four points in the narrowest blend (at most
    :data:`VERDICT_GRID_MAX`).  A blend narrower than a grid cell is stepped over, and
    TOPP-RA then finds a motion the path does not have."""
    rho = narrowest_blend(path)
    if rho == np.inf:
        return VERDICT_GRID
    return int(min(max(VERDICT_GRID, np.ceil(4.0 * path.length / rho)), VERDICT_GRID_MAX))


class Verdict(NamedTuple):
    """Why :func:`verdict` found no motion: ``decided`` (both discretisations agree) and the text."""

    decided: bool
    why: str


def verdict(path, limits, boundary):
    """TOPP-RA's verdict on whether any motion along ``path`` meets the order-1 and -2
    ``limits`` from and to the boundary speeds ``boundary[0]``, ``boundary[2]``; returns
    ``(law, why)``: TOPP-RA's time law, or None and why there is none.

    It holds neither jerk limits nor boundary accelerations: no motion that holds them too
    is faster, and where TOPP-RA finds no motion there is none.  Its answer is a grid's
    (:func:`verdict_grid` points), and near the fastest feasible boundary speeds the two
    discretisations of its constraints disagree (:func:`jointtime.baselines.toppra_profile`):
    "interpolation" (the limits at both ends of every interval) errs towards no motion,
    "collocation" (at one end) towards one.  So interpolation gives the motion, and "no
    motion" needs both: where only interpolation finds none, the grid is refined four times
    over, up to :data:`VERDICT_GRID_MAX` points, until it finds one; if it never does, the
    verdict is undecided (``why`` says so and gives the bracket of the fastest feasible start
    speed where the start moves), and :func:`no_motion` does not call the problem infeasible.
    """
    from ..baselines import toppra_fastest_start, toppra_profile

    order12 = [lim for lim in limits if lim.order <= 2]
    sd0, sdf = float(boundary[0]), float(boundary[2])
    n = verdict_grid(path)
    try:
        return toppra_profile(path, order12, n, sd0, sdf)[0], None
    except InfeasibleError as e:
        first = str(e)
    try:
        toppra_profile(path, order12, n, sd0, sdf, discretization="collocation")
    except InfeasibleError:
        why = f"{first} on {n} grid points, with the limits held at both ends of every interval and at one end"
        outer = toppra_fastest_start(path, order12, n, sdf, discretization="collocation") if sd0 > 0.0 else 0.0
        if sd0 > outer:
            why += (f"; the start path speed {sd0:.6g} is above the fastest feasible one, about "
                    f"{toppra_fastest_start(path, order12, n, sdf):.6g}-{outer:.6g}")
        return None, Verdict(True, why)
    grid = n
    while grid < VERDICT_GRID_MAX:
        grid = min(4 * grid, VERDICT_GRID_MAX)
        try:
            return toppra_profile(path, order12, grid, sd0, sdf)[0], None
        except InfeasibleError:
            continue
    why = (f"TOPP-RA finds no motion with the limits held at both ends of every grid interval "
           f"(up to {grid} points) but finds one with them held at one end ({n} points)")
    if sd0 > 0.0:
        inner = toppra_fastest_start(path, order12, grid, sdf)
        outer = toppra_fastest_start(path, order12, n, sdf, discretization="collocation")
        why += (f": the start path speed {sd0:.6g} lies within the grids' error of the fastest "
                f"feasible one, between {inner:.6g} and {outer:.6g}")
    return None, Verdict(False, why)


def verdict_profile(path, limits, boundary):
    """TOPP-RA's time law of :func:`verdict`; raises :class:`InfeasibleError` if it finds none
    (decided or not: the callers use it as a reference duration)."""
    law, why = verdict(path, limits, boundary)
    if law is None:
        raise InfeasibleError(why.why)
    return law


#: Share of a limit from which a moving boundary state is said to ride it (:func:`nearest_limits`).
RIDES_LIMIT = 0.9


def nearest_limits(path, limits, boundary) -> str:
    """What an infeasible moving end's state is nearest to: for each moving end whose state
    uses at least :data:`RIDES_LIMIT` of a limit (orders 1 and 2), that limit and its share,
    as a clause for an error message ("" if none)."""
    moving = (boundary[0] > 0, boundary[2] > 0)
    best = [(0.0, ""), (0.0, "")]
    for lim, _, _, r in _boundary_values(limits, path, boundary):
        for e in (0, 1):
            j = int(np.argmax(r[e]))
            if moving[e] and r[e, j] > best[e][0]:
                best[e] = (float(r[e, j]), cons.subject(lim, j))
    parts = [f"the {where} state uses {ratio:.5f} of the {subject} limit"
             for where, (ratio, subject) in zip(("start", "end"), best) if ratio >= RIDES_LIMIT]
    return "; ".join(["", *parts]) if parts else ""


def no_motion(path, limits, boundary, what: str):
    """Raise the right error when the SCP finds no valid profile.

    The SCP's failure alone proves nothing (its rows are inner approximations
    on a finite grid), so TOPP-RA's reachability analysis decides (:func:`verdict`): if it
    finds no motion either, under both of its discretisations, the problem is infeasible
    (:class:`InfeasibleError`); if it finds one, our solver failed (:class:`SolverError`,
    naming what was tried); if its discretisations disagree on every grid it tries, the
    boundary speeds are within its grids' error of the fastest feasible ones, and that is
    a :class:`SolverError` too, which says so.
    """
    law, why = verdict(path, limits, boundary)
    if why is not None and why.decided:
        raise InfeasibleError(
            "no velocity profile meets the limits and the boundary states (confirmed by "
            f"TOPP-RA's reachability analysis: {why.why}){nearest_limits(path, limits, boundary)}; {what}"
        ) from None
    if why is not None:
        raise SolverError(
            f"no valid profile found, and TOPP-RA cannot tell whether one exists: {why.why}"
            f"{nearest_limits(path, limits, boundary)}; {what}; a slightly slower boundary state "
            "(or a finer grid, option segments) may help"
        )
    raise SolverError(
        f"no valid profile found although TOPP-RA finds a motion for the boundary speeds: {what}; "
        "a finer grid (option segments) or a smaller boundary acceleration may help"
    )
