"""Boundary states against the limits, and the one decision when no profile is found."""

from __future__ import annotations

import numpy as np

from .. import constraints as cons
from ..errors import InfeasibleError, SolverError
from ..path import narrowest_blend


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
    riding its acceleration limit) must leave its ratio before the first sample points,
    nanoseconds away in the first cells; with jerk limits the ratio can fall only at the
    rate they allow, and the first QP has no point (``docs/decisions.md``, "A boundary
    state inside the moving end's headroom").  ``boundary`` and ``path`` in the same
    units; orders 1 and 2, the limits the state fixes; shape (2,): start, end."""
    out = np.full(2, float(headroom))
    for _, _, _, r in _boundary_values(limits, path, boundary):
        out = np.minimum(out, 0.5 * (1.0 - r.max(axis=1)))
    return np.maximum(out, 0.0)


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


def verdict_profile(path, limits, boundary):
    """TOPP-RA's time law on ``path`` under the order-1 and -2 ``limits`` for the boundary
    speeds ``boundary[0]``, ``boundary[2]``, on :func:`verdict_grid` points; raises
    :class:`InfeasibleError` if it finds none.  It holds neither jerk limits nor boundary
    accelerations: no motion that holds them too is faster, and its "no motion" proves
    there is none."""
    from ..baselines import toppra_profile

    law, _ = toppra_profile(path, [lim for lim in limits if lim.order <= 2], verdict_grid(path),
                            boundary[0], boundary[2])
    return law


def no_motion(path, limits, boundary, what: str):
    """Raise the right error when the SCP finds no valid profile.

    The SCP's failure alone proves nothing (its rows are inner approximations
    on a finite grid), so TOPP-RA's reachability analysis decides: if it finds
    no motion either the problem is infeasible (:class:`InfeasibleError`); if it
    does, our solver failed (:class:`SolverError`, naming what was tried)
    (:func:`verdict_profile`).
    """
    try:
        verdict_profile(path, limits, boundary)
    except InfeasibleError as e:
        raise InfeasibleError(
            "no velocity profile meets the limits and the boundary states (confirmed by "
            f"TOPP-RA's reachability analysis: {e}); {what}"
        ) from None
    raise SolverError(
        f"no valid profile found although TOPP-RA finds a motion for the boundary speeds: {what}; "
        "a finer grid (option segments) or a smaller boundary acceleration may help"
    )
