"""The first iterate: TOPP-RA's bang-bang below the speed caps, with jerk limits averaged in time.

The SCP linearises its rows around the current iterate, so the first one decides
how many QP solves follow; :func:`first_iterate` builds it from the limits'
caps at the grid nodes and the sample points:

1. the speed caps: the order-1 limits and the speed at which the path's shape alone
   (``k = k' = 0``) uses an order-2 or order-3 limit (``speed_cap`` of
   :mod:`jointtime.constraints`), each node's lowered to the smallest at the
   sample points of its two cells (:func:`below_cell_caps`);
2. :func:`bang_bang`: accelerate from the start and decelerate into the end (and
   into every dip of the caps) as hard as the order-2 limits allow at the nodes;
3. with jerk limits, :func:`jerk_filtered`: the bang-bang averaged in time over
   ``alpha / j`` (:func:`moving_average`), which turns its jumps of acceleration
   into ramps of path jerk ``j`` (the double S);
4. no faster than a jerk-limited start from the boundary speed (:func:`jerk_start`), and
   from a moving end no faster than the jerk that the path acceleration causes through
   the curvature allows (:func:`curvature_start`);
   ``l = log udot`` at the nodes and ``k`` its derivative, the boundary state at a
   moving end.
"""

from __future__ import annotations

import numpy as np

from .. import constraints as cons


def below_cell_caps(cap: np.ndarray, seg: np.ndarray, point_cap: np.ndarray) -> np.ndarray:
    """``cap`` at the nodes, lowered to the smallest ``point_cap`` of the points in either
    cell next to each node (``seg``: each point's cell).

    A first guess's speed between two nodes interpolates theirs, and the QP's rows sit
    at the points inside the cells: a guess below the caps at its nodes alone can break
    them there (a corner between two nodes), far from where the first QP linearises.
    """
    cell = np.full(len(cap) - 1, np.inf)
    np.minimum.at(cell, seg, point_cap)
    out = cap.copy()
    out[:-1] = np.minimum(out[:-1], cell)
    out[1:] = np.minimum(out[1:], cell)
    return out


def bang_bang(limits, coeffs, u, l_cap, sd0: float, sdf: float, beta: float = 0.5) -> np.ndarray:
    """``udot^2`` at the nodes ``u``: TOPP-RA's forward and backward passes on the order-2 limits.

    With ``x = udot^2`` the path acceleration is ``x' / 2``, and an order-2 limit
    ``lo - c <= a uddot + b x <= hi - c`` bounds it between two lines in ``x``
    per component (``a != 0``).  Forward from ``x_0 = udot_0^2`` each node takes
    the largest acceleration the previous node allows, capped by ``exp(2 l_cap)``;
    backward from the end the largest deceleration; the result is the smaller.
    One pass is a loop over the nodes (a recurrence), a few array operations each.
    ``coeffs``: every limit's coefficients at ``u``.

    A resting end's first cell is the rest ramp ``udot = c tau^beta``, whose path
    acceleration ``beta c^2 tau^(2 beta - 1)`` grows along it for ``beta > 1/2``:
    held to ``alpha`` over the ramp, it reaches ``udot^2 = alpha h / beta`` at its inner
    node (``beta = 2/3``: three quarters of the bang-bang's ``2 alpha h``), and the
    acceleration phase after it runs ``h / 4`` behind the bang-bang's.  The passes
    leave a resting end that way (the start from rest is scale-free, so a guess that
    left it at ``2 alpha h`` would be too fast in the cells after the ramp on every path).
    """
    xcap = np.exp(2.0 * np.minimum(l_cap, 350.0))
    cfs = [cf for lim, cf in zip(limits, coeffs) if lim.order == 2]
    if not cfs:
        return xcap
    a, b, up, down = (np.hstack([getattr(cf, f) for cf in cfs]) if len(cfs) > 1 else getattr(cfs[0], f)
                      for f in ("a", "b", "up", "down"))
    flat = np.abs(a) <= cons._TINY
    with np.errstate(divide="ignore", invalid="ignore"):
        top = np.where(flat, np.inf, np.where(a > 0, up, -down) / a)  # uddot <= top - slope x
        bottom = np.where(flat, -np.inf, np.where(a > 0, -down, up) / a)  # uddot >= bottom - slope x
        slope = np.where(flat, 0.0, b / a)
        # where one line lies below the others over a node's whole range of x (forward), or
        # above them (backward), the recurrence evaluates that line alone
        sx = slope * xcap[:, None]
        n = len(u)
        pick = lowest_line(np.concatenate((top, -bottom)), np.concatenate((top - sx, sx - bottom)),
                           np.concatenate((xcap, xcap)))
        lowest, highest = pick[:n], pick[n:]
    # the recurrence on Python floats: a handful of components per node, for which
    # numpy's per-call overhead would dominate (same IEEE operations)
    nodes = np.arange(n)
    top1, slope_top = top[nodes, lowest].tolist(), slope[nodes, lowest].tolist()
    bottom1, slope_bottom = bottom[nodes, highest].tolist(), slope[nodes, highest].tolist()
    lowest, highest = (lowest >= 0).tolist(), (highest >= 0).tolist()
    h, cap = np.diff(u).tolist(), xcap.tolist()
    N = len(h)
    # the first step from a resting end: the rest ramp's law (2 in a bang-bang step)
    g0 = 1.0 / beta if sd0 == 0 else 2.0
    gf = 1.0 / beta if sdf == 0 else 2.0
    fwd = [min(sd0**2, cap[0])]
    for i in range(N):
        f = fwd[i]
        if lowest[i]:
            acc = top1[i] - slope_top[i] * f
        else:
            acc = min([t - s * f for t, s in zip(top[i].tolist(), slope[i].tolist())])
        fwd.append(min(cap[i + 1], max(f + (g0 if i == 0 else 2.0) * h[i] * acc, 0.0)))
    x = [0.0] * (N + 1)
    x[N] = min(sdf**2, fwd[N])
    for i in range(N - 1, -1, -1):
        xn = x[i + 1]
        if highest[i + 1]:
            dec = -(bottom1[i + 1] - slope_bottom[i + 1] * xn)
        else:
            dec = -max([t - s * xn for t, s in zip(bottom[i + 1].tolist(), slope[i + 1].tolist())])
        x[i] = min(fwd[i], max(xn + (gf if i == N - 1 else 2.0) * h[i] * dec, 0.0))
    return np.array(x)


#: Margin (relative to the lines' magnitudes over the range) by which :func:`lowest_line`'s
#: line lies below the others: far above the rounding of ``t - s x`` (two operations).
LINE_MARGIN = 1e-12


def lowest_line(at_0: np.ndarray, at_cap: np.ndarray, cap: np.ndarray) -> np.ndarray:
    """Per node (row), the component (column) whose line ``t - s x`` is the lowest over the
    whole range ``0 <= x <= cap`` by more than rounding, or -1; ``at_0``, ``at_cap``: every
    line's value at both ends (``t`` and ``t - s cap``).

    A line below every other at both ends of the range is below it all along (the
    difference of two lines is linear in ``x``).  Beyond :data:`LINE_MARGIN` times the
    lines' magnitudes there, the rounding of ``t - s x`` (at most a few units in the last
    place of ``|t| + 2 |s x|``) cannot reorder them, so the smallest of all the
    components' values, computed as in :func:`bang_bang`, is that line's value bit for
    bit; a line at ``+inf`` at both ends (a component that does not bound the node) is above
    any finite one.  Non-finite lowest lines and ranges give -1 (the full minimum decides)."""
    rows = np.arange(len(at_0))
    first = at_0.argmin(axis=1)
    low_0, low_cap = at_0[rows, first][:, None], at_cap[rows, first][:, None]
    with np.errstate(invalid="ignore", over="ignore"):
        margin = LINE_MARGIN * (np.abs(at_0) + np.abs(low_0) + 2.0 * (np.abs(at_0 - at_cap) + np.abs(low_0 - low_cap)))
        below = ((at_0 - low_0 > margin) & (at_cap - low_cap > margin)) | ((at_0 == np.inf) & (at_cap == np.inf))
    below[rows, first] = True
    one = below.all(axis=1) & np.isfinite(low_0[:, 0]) & np.isfinite(low_cap[:, 0]) & np.isfinite(cap)
    return np.where(one, first, -1)


def _law_position(t: np.ndarray, tn: np.ndarray, un: np.ndarray, vn: np.ndarray) -> np.ndarray:
    """``u(t)`` of a law with constant acceleration between nodes ``(tn, un, vn)`` (time,
    position, speed), continued at its end speeds outside ``[tn_0, tn_N]``."""
    i = np.clip(np.searchsorted(tn, t, side="right") - 1, 0, len(tn) - 2)
    dt = tn[i + 1] - tn[i]
    s = np.clip(t - tn[i], 0.0, dt)
    with np.errstate(divide="ignore", invalid="ignore"):
        acc = np.where(dt > 0, (vn[i + 1] - vn[i]) / dt, 0.0)
    inside = un[i] + vn[i] * s + 0.5 * acc * s * s
    before, after = un[0] + vn[0] * (t - tn[0]), un[-1] + vn[-1] * (t - tn[-1])
    return np.where(t < tn[0], before, np.where(t > tn[-1], after, inside))


def moving_average(u: np.ndarray, sq: np.ndarray, tau: float) -> np.ndarray:
    """``udot^2`` at the nodes ``u`` of a law averaged over a window of ``tau`` in time.

    The bang-bang law (``sq = udot^2`` linear in ``u`` per cell) has constant path
    acceleration per cell: cell ``i`` takes ``2 h_i / (udot_i + udot_(i+1))`` and its
    speed is linear in time.  The moving average of the speed over ``[t - tau/2, t +
    tau/2]`` is then exactly ``(u(t + tau/2) - u(t - tau/2)) / tau``: it reaches the same
    end in ``tau`` more time, keeps its speed and acceleration within the largest the
    law had, and turns every jump of the acceleration by ``da`` into a ramp of path jerk
    ``da / tau``.  That is how a FIR filter of length ``tau = alpha / j`` turns a
    trapezoidal speed profile into the jerk-limited double S (Biagiotti & Melchiorri,
    *Trajectory Planning for Automatic Machines and Robots*, 2008, sec. 4.4).  Before
    and after, the law goes on at its end speeds (at rest: stays), so the averaged
    position runs from ``u_0 - udot_0 tau / 2`` to ``u_N + udot_N tau / 2``; the averaged
    law's speed is read back at the nodes through that position, the integral of its
    speed on a fine time grid.
    """
    v = np.sqrt(sq)
    with np.errstate(divide="ignore"):
        tn = np.r_[0.0, np.cumsum(2.0 * np.diff(u) / (v[:-1] + v[1:]))]
    t = np.linspace(-0.5 * tau, tn[-1] + 0.5 * tau, max(20 * len(u), 2000))
    v_avg = (_law_position(t + 0.5 * tau, tn, u, v) - _law_position(t - 0.5 * tau, tn, u, v)) / tau
    u_avg = np.r_[0.0, np.cumsum(0.5 * (v_avg[1:] + v_avg[:-1]) * np.diff(t))]
    first, last = u[0] - 0.5 * tau * v[0], u[-1] + 0.5 * tau * v[-1]
    u_avg = first + u_avg * ((last - first) / u_avg[-1])  # (the trapezoid sum's last digits)
    moves = np.r_[True, np.diff(u_avg) > 0]
    return np.interp(u, u_avg[moves], v_avg[moves]) ** 2


def jerk_bound_peak_speed(length: float, j: float) -> float:
    """Peak speed of the rest-to-rest double S over ``length`` bound by the jerk ``j`` alone:
    four phases of ``T_j = sqrt(v_r / j)`` (jerk ``+j, -j, -j, +j``) cover ``2 v_r T_j``."""
    return (0.5 * length * np.sqrt(j)) ** (2.0 / 3.0)


def double_s_peak_speed(length: float, a: float, j: float) -> float:
    """Peak speed of the rest-to-rest double S over ``length`` that reaches the acceleration
    ``a`` and does not cruise: ``length = v (v / a + a / j)``.

    A bang-bang law without a cruise switches from ``+a`` to ``-a`` at its peak, which
    :func:`moving_average` over ``a / j`` turns into a path jerk of ``2 j``; below this
    speed it cruises for ``a / j`` there, and its average is that double S.
    """
    return 0.5 * (np.sqrt(a**4 / j**2 + 4.0 * length * a) - a**2 / j)


def jerk_bound_double_s(u: np.ndarray, sq: np.ndarray, j: float) -> np.ndarray:
    """``udot^2`` at the nodes ``u`` of the rest-to-rest double S bound by the jerk ``j`` alone,
    below ``sq`` (the bang-bang law) before averaging.

    The law at its peak speed ``v_r`` (:func:`jerk_bound_peak_speed`), a rectangle of
    ``L / v_r = 2 T_j`` in time, averaged twice over ``T_j = sqrt(v_r / j)`` (see
    :func:`moving_average`): the acceleration becomes a triangle of ``2 T_j`` up and one
    down, jerk ``+j, -j, -j, +j``, which is that double S (Biagiotti & Melchiorri's FIR
    cascade with the acceleration never at its limit).
    """
    v_r = jerk_bound_peak_speed(u[-1] - u[0], j)
    t_j = np.sqrt(v_r / j)
    return moving_average(u, moving_average(u, np.minimum(sq, v_r**2), t_j), t_j)


#: Newton steps of :func:`jerk_start`.
JERK_START_STEPS = 60


def jerk_start(dist: np.ndarray, sd: float, j: float) -> np.ndarray:
    """Path speed at distance ``dist`` of a start from speed ``sd`` at zero acceleration and
    constant path jerk ``j``: ``udot = sd + j t^2 / 2`` where ``dist = sd t + j t^3 / 6``.

    ``t`` by :data:`JERK_START_STEPS` steps of Newton's method from ``min(dist / sd, (6 dist /
    j)^(1/3))``, an upper bound of the root of this convex increasing cubic, so the iterates
    decrease to it; in floating point they end on a fixed point or alternating between two
    neighbours in the last bit.  Each entry's step is a function of that entry alone, so once
    the iterate is the one of two steps before, bit for bit, the iterates alternate between the
    last two: the result of the remaining steps is one of them, by their count's parity."""
    if not np.isfinite(j):
        return np.full(len(dist), np.inf)
    dist = np.maximum(dist, 0.0)
    with np.errstate(divide="ignore"):
        t = np.minimum(dist / sd if sd > 0 else np.inf, np.cbrt(6.0 * dist / j))
    t_before = None  # the iterate before t
    for i in range(JERK_START_STEPS):
        f = sd * t + j * t**3 / 6.0 - dist
        new = np.maximum(t - f / np.maximum(sd + 0.5 * j * t**2, 1e-300), 0.0)
        if t_before is not None and new.tobytes() == t_before.tobytes():
            t = new if (JERK_START_STEPS - 1 - i) % 2 == 0 else t
            break
        t_before, t = t, new
    return sd + 0.5 * j * t**2


def curvature_jerk(limits, cfs) -> np.ndarray:
    """``rho`` at the points of ``cfs`` (every limit's coefficients): ``udot uddot <= 1 / rho``
    keeps the jerk that the path acceleration causes through the curvature within the
    order-3 limits.

    An order-3 limit reads ``|udot^3 (a X + 3 b k + e)| <= B`` (``X = k' + 2 k^2``, the
    path jerk over ``udot^3``; ``k = uddot / udot^2``); its middle term, ``3 b udot
    uddot`` (``3 q'' udot uddot`` for the joint jerk), alone within ``B`` for every
    component gives ``rho = max_j 3 |b_j| / B_j`` (``B_j`` the smaller shifted bound).
    The path jerk could take it back along the tangent ``a`` only, by an ``X`` of order
    ``b k / a``: where the tangent nearly vanishes (the *slow* jet of
    :func:`jointtime.replan.start_jet`) that is a path jerk the first guess does not have,
    and its rows would be linearised around a jerk many times the limits."""
    rho = np.zeros(len(cfs[0]))
    for lim, cf in zip(limits, cfs):
        if lim.order == 3:
            with np.errstate(divide="ignore", invalid="ignore"):
                r = 3.0 * np.abs(cf.b) / np.minimum(cf.up, cf.down)
            rho = np.maximum(rho, np.where(np.isfinite(r), r, 0.0).max(axis=1))
    return rho


def curvature_start(u: np.ndarray, sd: float, rho: np.ndarray) -> np.ndarray:
    """Path speed at the nodes ``u`` (distances from a moving end, increasing) of the fastest
    start from ``sd`` with ``udot uddot <= 1 / rho`` (:func:`curvature_jerk`): ``udot^3 <= sd^3
    + 3 int 1 / rho``, the integral by the trapezoid rule on ``rho`` (finite unless ``rho``
    vanishes at both nodes of a cell); +inf at a resting end (its rest ramp leaves it)."""
    if sd == 0:
        return np.full(len(u), np.inf)
    with np.errstate(divide="ignore"):
        step = 3.0 * np.diff(u) * 2.0 / (rho[1:] + rho[:-1])
    return np.cbrt(sd**3 + np.r_[0.0, np.cumsum(step)])


def jerk_filtered(u, sq, window: tuple, moving: bool) -> np.ndarray | None:
    """The bang-bang ``udot^2`` through :func:`moving_average` with ``tau = alpha / j``
    (``window = (tau, j)``, :func:`filter_window`), or None if that is not finite; the caller
    cuts it at the speed caps again.

    The bang-bang law jumps its acceleration (from 0 to ``alpha`` at rest, from
    ``alpha`` to a deceleration at a switch), which the jerk limits forbid; averaged,
    the start from rest has exactly the path jerk ``j``, a switch twice that at most.
    ``moving``: an end moves (the plain average then; the double S below is rest to rest).

    A rest-to-rest motion too short for its acceleration limit (the double S's peak
    acceleration ``sqrt(v_r j)`` below ``alpha``, see :func:`jerk_bound_double_s`) is
    over before one window, and its average would be a plateau at ``L / tau`` that breaks
    the jerk limit after the rest ramp: its guess is that double S instead.  A longer
    rest-to-rest motion is no faster than the double S that reaches ``alpha`` without
    cruising (:func:`double_s_peak_speed`), whose average keeps the jerk limit at the
    switch (``docs/decisions.md``, "The jerk-filtered first guess").
    """
    tau, j_med = window
    length = u[-1] - u[0]
    # too short for alpha: the jerk-bound double S peaks below it (tau j: the alpha tau came from)
    jerk_bound = np.sqrt(jerk_bound_peak_speed(length, j_med) * j_med) < tau * j_med
    if moving:
        smooth = moving_average(u, sq, tau)
    elif jerk_bound:
        smooth = jerk_bound_double_s(u, sq, j_med)
    else:  # no faster than the double S that reaches alpha without cruising
        v_a = double_s_peak_speed(length, tau * j_med, j_med)
        smooth = moving_average(u, np.minimum(sq, v_a**2), tau)
    return smooth if np.isfinite(smooth).all() else None


def filter_window(limits, cfs, alpha):
    """``(tau, j)``: the averaging window ``alpha / j`` of :func:`jerk_filtered` and the path
    jerk ``j`` (medians over the nodes), or None without a finite positive window."""
    j = cons.smallest(limits, cfs, "rate_cap", orders=(3,))
    with np.errstate(invalid="ignore", divide="ignore"):  # inf / inf where q' = 0 (a turning point)
        ratio = alpha / j
    known = np.isfinite(ratio) & (ratio > 0)
    if not known.any():
        return None
    return float(np.median(ratio[known])), float(np.median(j[known]))


#: Speed ratio of the averaged law to a cap above which :func:`plateau_caps` holds that cap.
NOTCH = 2.0


def plateau_caps(u: np.ndarray, cap: np.ndarray, smooth: np.ndarray, tau: float):
    """The speed caps ``cap`` (log, at the nodes ``u``) held over a plateau around each node where
    the averaged law ``smooth`` (``udot^2``) is more than :data:`NOTCH` times as fast as its
    cap, or None if there is none.

    An average over ``tau`` in time is at most ``c`` at a node only if the law it averages
    is at most ``c`` for ``tau / 2`` before and after it: a distance of ``c tau / 2`` on
    either side at that speed.  Where the caps dip deeper than the averaged law can follow
    (the narrow corner blend of a planner's polyline, whose jerk cap lies orders of
    magnitude below its neighbours'), cutting the average at the cap leaves a notch whose
    path jerk breaks the limits by as many orders; held over the plateau, the caps make
    the bang-bang stop there as a double S does: its average brakes at the path jerk and
    stays below the dip.  A shallow dip (a corner of a few degrees, a turning joint) leaves
    the average a few per cent above the cap, a kink the SCP's first iterations smooth
    out; held, it would slow the guess over ``c tau``, which at low jerk limits is a
    long stretch (``docs/decisions.md``, "Deep dips of the speed caps in the jerk-limited guess").
    """
    c = np.exp(np.minimum(cap, 350.0))
    over = np.flatnonzero(smooth > (NOTCH * c) ** 2)
    if len(over) == 0:
        return None
    out = cap.copy()
    half = 0.5 * tau * c[over]
    lo, hi = np.searchsorted(u, u[over] - half, "left"), np.searchsorted(u, u[over] + half, "right")
    for i, a, b in zip(over.tolist(), lo.tolist(), hi.tolist()):
        out[a:b] = np.minimum(out[a:b], cap[i])
    return out


def first_iterate(prob) -> np.ndarray:
    """The unknowns ``x`` of the first iterate of ``prob`` (a :class:`Problem`), see the module.

    It is only the point the first QP linearises around, but the closer it is to the
    optimum, the fewer QP solves and SCP iterations follow; with jerk limits a guess
    far off can also end the SCP early, in steps within the order-3 rows' trust region
    (``docs/decisions.md``, "The first guess's caps").
    """
    p = prob.param
    u = p.u
    limits, cfs, caps = prob.limits, prob.node_coeffs, prob.first_caps
    l0 = np.minimum(caps.speed, prob.l_reach)
    alpha = caps.rate
    sd0, sdd0, sdf, sddf = prob.boundary
    cap = below_cell_caps(np.minimum(l0, caps.curvature), caps.seg, caps.point)
    sq = bang_bang(limits, cfs, u, cap, sd0, sdf, p.beta)
    window = filter_window(limits, cfs, alpha) if prob.jerk else None
    smooth = None if window is None else jerk_filtered(u, sq, window, prob.moving)
    held = None if smooth is None else plateau_caps(u, cap, smooth, window[0])
    if held is not None:
        smooth = jerk_filtered(u, bang_bang(limits, cfs, u, held, sd0, sdf, p.beta), window, prob.moving)
    if smooth is not None:
        sq = np.minimum(smooth, np.exp(2.0 * np.minimum(cap, 350.0)))
    # with jerk limits, no faster than a jerk-limited start (and stop) from the boundary
    # speed: a bang-bang start from a slowly moving end has path jerk ~ alpha^2 / udot_0
    sq = np.minimum(sq, np.minimum(jerk_start(u, sd0, prob.path_jerk[0]),
                                   jerk_start(1.0 - u, sdf, prob.path_jerk[1])) ** 2)
    if prob.jerk and prob.moving:  # and no faster than the curvature's jerk allows from a moving end
        rho = curvature_jerk(limits, cfs)
        sq = np.minimum(sq, np.minimum(curvature_start(u, sd0, rho),
                                       curvature_start(1.0 - u[::-1], sdf, rho[::-1])[::-1]) ** 2)
    with np.errstate(divide="ignore"):
        l0 = 0.5 * np.log(sq)
    fin = np.isfinite(l0)  # -inf at a resting end (its node is fixed or unused)
    l0 = np.where(fin, l0, l0[fin].min() if fin.any() else 0.0)
    k0 = np.gradient(l0, u)
    l0, k0 = np.where(fin, l0, 0.0), np.where(fin, k0, 0.0)
    if sd0 > 0:  # moving ends: start exactly on the boundary state
        l0[0], k0[0] = np.log(sd0), sdd0 / sd0**2
    if sdf > 0:
        l0[-1], k0[-1] = np.log(sdf), sddf / sdf**2
    if not p.continuous:
        if sd0 > 0:  # k of the first cell is (l_1 - l_0) / h_0
            l0[1] = l0[0] + p.h[0] * k0[0]
        if sdf > 0:
            l0[-2] = l0[-1] - p.h[-1] * k0[-1]
        return within_reach(prob, l0, None, fin)
    return within_reach(prob, l0, k0, fin)


def within_reach(prob, l0: np.ndarray, k0, moves: np.ndarray) -> np.ndarray:
    """The unknowns of the guess ``(l0, k0)`` at the nodes, slowed down uniformly where it would
    take more than one e-fold of ``udot`` to hold the limits at the sample points.

    ``udot -> s udot`` scales an order-``m`` limit by ``s^m`` and keeps ``k`` (the uniform
    slow-down of :func:`jointtime.scp.loop.finish`), so the guess holds every limit at the
    points with ``s = min r_i^(-1/m_i)`` over the limits' worst ratios ``r_i > 1``.  The
    time objective's quadratic model trusts steps of about one e-fold in ``udot``
    (:func:`jointtime.scp.loop.poor_start`); a guess that far beyond the limits (a low jerk
    limit's averaging window against a planner's sharp corners) is no point to linearise
    the limits at: the first QP's rows around it admit only a crawl far below the optimum,
    which the SCP climbs back from one e-fold per iteration (``docs/decisions.md``, "A first
    guess beyond the time model's reach").  Slowed down, it starts feasible, within the
    model's reach of the optimum.
    Rest to rest only (``moves``: the nodes whose ``l0`` is a speed; the resting ends'
    are not), since a moving end's speed is given.
    """
    p = prob.param
    x = p.to_x(l0, k0)
    if prob.moving:
        return x
    r = prob.point_ratios(x, per_limit=True)
    orders = np.array([lim.order for lim in prob.limits])
    over = r > 1.0
    if not over.any():
        return x
    s = float(np.min(r[over] ** (-1.0 / orders[over])))
    if not s < np.exp(-1.0):
        return x
    return p.to_x(np.where(moves, l0 + np.log(s), l0), k0)
