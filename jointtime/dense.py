"""The dense limit check: worst limit ratios between the sample points, for any time law.

The SCP imposes its limits at sample points; between them a limit can be exceeded.
:func:`dense_check` samples every piece between the time law's nodes and the
path's waypoints, zooms in on each piece's worst sample, and reports the worst
ratio per limit and per piece.  The SCP refines its grid where it finds an
excess (:mod:`jointtime.scp.loop`), and :func:`jointtime.retime` checks the
returned trajectory once more with it (:meth:`jointtime.Trajectory.dense_check`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .constraints import Limit, _ratios_of, joint_kinematic, row_max, values

#: Samples per piece (between consecutive waypoints / time-law nodes) of the final check
#: (:meth:`jointtime.Trajectory.dense_check`, retime's gate).
DENSE_POINTS = 32


@dataclass(frozen=True)
class LimitCheck:
    """Result of :func:`dense_check`.

    ``ratios``: worst true ``value / bound`` per limit name (1.0 = at the
    limit).  ``kind``, ``joint``, ``u``, ``value``, ``bound`` describe the worst
    sample overall; ``finite`` is False if a sample was NaN or inf.  Per piece
    (the path parameter range cut at every node of the time law and every
    waypoint): ``piece_cell`` (the time-law cell it lies in), ``piece_worst`` (worst ratio in shifted bounds, per limit, shape
    (n_limits, n_pieces): what a uniform slow-down acts on) and ``piece_tau`` (where the
    worst of all limits sits, as an offset into the piece's cell).
    """

    ratios: dict
    kind: str
    joint: int
    u: float
    value: float
    bound: float
    finite: bool
    samples: int
    piece_cell: np.ndarray
    piece_worst: np.ndarray
    piece_tau: np.ndarray
    worst_of: dict | None = None  # per limit name: (ratio, joint, u, value, bound) of its worst sample

    @property
    def worst(self) -> float:
        return max(self.ratios.values())

    def slowed_down(self, limits: Sequence[Limit], s: float) -> "LimitCheck":
        """This check of a law, for the law slowed down uniformly by ``s`` (``udot -> s udot``).

        A limit whose value has no part at rest (``c = 0``) and is homogeneous of degree
        ``order`` in ``(udot, uddot, udddot)`` takes ``s^order`` times its value at every
        sample; the samples themselves (the first level and each zoom's, placed by the vertex of
        a parabola, which scaling leaves where it is) do not move.  ``limits``: the checked
        limits, in order; each must be such a limit (see :func:`slows_down_exactly`).
        """
        factor = {lim.name: s ** lim.order for lim in limits}
        worst_of = {k: (r * factor[k], j, u, v * factor[k], b) for k, (r, j, u, v, b) in self.worst_of.items()}
        kind = max(worst_of, key=lambda k: worst_of[k][0])
        r, j, u, v, b = worst_of[kind]
        scale = np.array([factor[lim.name] for lim in limits])[:, None]
        return LimitCheck({k: w[0] for k, w in worst_of.items()}, kind, j, u, v, b, self.finite, self.samples,
                          self.piece_cell, self.piece_worst * scale, self.piece_tau, worst_of)


def slows_down_exactly(limits: Sequence[Limit]) -> bool:
    """Every limit is a joint velocity, acceleration or jerk limit
    (:data:`jointtime.constraints.JOINT_KINEMATIC`: each scales as ``s^order`` under ``udot ->
    s udot``), each name once, so that a check of a law serves for the law slowed down
    (:meth:`LimitCheck.slowed_down`)."""
    names = [lim.name for lim in limits]
    return len(set(names)) == len(names) and joint_kinematic(limits)


class SamePoints:
    """``path``, remembering its evaluations at the last ``u`` it was called with.

    Several limits evaluate the path at the same samples (velocity and
    acceleration both need ``q'``, torque needs ``q, q', q''``); callers that
    pass one array object to every limit get each derivative evaluated once.
    The array is recognised by identity, so nothing is hashed; the results are
    read-only (shared between limits).  ``q'`` and ``q''`` come together from a path
    that has ``velocity_acceleration(u)``.  Every other attribute is the path's.
    """

    def __init__(self, path):
        self._path = path
        self._u = None
        self._out: dict = {}

    def __call__(self, u, order: int = 0) -> np.ndarray:
        if u is not self._u:
            self._u, self._out = u, {}
        out = self._out.get(order)
        if out is None:
            both = getattr(self._path, "velocity_acceleration", None) if order in (1, 2) else None
            if both is not None:  # q' and q'' in one evaluation (see JointPath.velocity_acceleration)
                for o, q in zip((1, 2), both(u)):
                    q.flags.writeable = False
                    self._out.setdefault(o, q)
                return self._out[order]
            out = self._path(u, order)
            out.flags.writeable = False
            self._out[order] = out
        return out

    def __getattr__(self, name):
        return getattr(self._path, name)


def _pieces(law, knots: np.ndarray):
    """Pieces between the law's nodes and the knots: ``(cell, tau_start, width)`` in cell offsets
    (a piece that ends at its cell's end node gets the cell's own length, see ``law.h``)."""
    nodes = np.asarray(law.u, dtype=float)
    h = getattr(law, "h", None)
    h = np.diff(nodes) if h is None else h
    inner = knots[(knots > nodes[0]) & (knots < nodes[-1])]
    edges = np.unique(np.concatenate((nodes, inner)))
    a, b = edges[:-1], edges[1:]
    cell = np.minimum(np.maximum(np.searchsorted(nodes, a + 0.5 * (b - a), side="right") - 1, 0), len(nodes) - 2)
    t0 = a - nodes[cell]
    w = np.where(b >= nodes[cell + 1], h[cell] - t0, b - a)
    return cell, t0, w


#: where a zoom samples, in sample spacings from the peak :func:`_vertex` locates: the vertex
#: and an eighth and a quarter of a spacing either side (a peak far from a parabola at the
#: scale of one spacing is placed only roughly; ``docs/decisions.md``, "The zoom").
ZOOM_OFFSETS = np.array([-0.25, -0.125, 0.0, 0.125, 0.25])


def _vertex(r: np.ndarray, value: bool = False):
    """Where each row of samples ``r`` (evenly spaced, at least 3) peaks, in sample indices: the
    vertex of the parabola through the worst sample and its two neighbours (the first or last
    three at an end), within that worst sample's two spacings; the worst sample itself where
    the three are not concave (flat, or not finite).  ``value``: also that parabola's value
    there (the worst sample's, at least), an estimate of the peak."""
    c = r.argmax(axis=1)
    n = r.shape[1]
    flat = r.reshape(-1)
    row = np.arange(0, flat.size, n)
    top = flat[row + c]
    if n < 3:
        return (c.astype(float), top) if value else c.astype(float)
    mid = np.minimum(np.maximum(c, 1), n - 2)
    at_mid = row + mid
    y0, y1, y2 = flat[at_mid - 1], flat[at_mid], flat[at_mid + 1]
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        den = y0 - 2.0 * y1 + y2
        d = 0.5 * (y0 - y2) / den
        ok = (den < 0) & np.isfinite(d)
        at = np.minimum(np.maximum(np.where(ok, mid + d, c), np.maximum(c - 1, 0)), np.minimum(c + 1, n - 1))
        if not value:
            return at
        t = at - mid
        peak = np.where(ok, y1 + 0.5 * (y2 - y0) * t + 0.5 * den * t * t, top)
    return at, np.maximum(peak, top)


CACHE_ALL_SAMPLES = 20_000  # first-level samples up to which dense_check's cache keeps every limit
ZOOM_NEAR = 1e-2  # a limit whose first-level samples in a piece reach 1 - this gets its own zoom


class SampleCache(dict):
    """What :func:`dense_check` keeps between checks of laws on one grid, for one path and one
    list of limits: the pieces (they depend on the law's nodes only), and per chunk the
    first-level samples (:class:`_FirstLevel`: where they are, the law's grid part there and
    the limits' coefficients).  A law on another grid empties it.

    One SCP run owns one (:attr:`jointtime.scp.problem.Problem.dense_samples`) and hands
    it to retime's final gate with its result, whose law has the same nodes.
    """


@functools.lru_cache(maxsize=16)
def _fractions(points: int) -> np.ndarray:
    """``points`` evenly spaced fractions of a piece, both ends included (read-only)."""
    f = np.linspace(0.0, 1.0, points)
    f.flags.writeable = False
    return f


def _grid_key(law, nodes: np.ndarray) -> tuple:
    """What the first-level samples and the law's grid part there depend on: the nodes, the
    cell lengths and kinds and ``beta`` (bit for bit)."""
    h, kind = getattr(law, "h", None), getattr(law, "kind", None)
    return (nodes.tobytes(), None if h is None else np.asarray(h).tobytes(),
            None if kind is None else np.asarray(kind).tobytes(), getattr(law, "beta", None))


class _FirstLevel:
    """One chunk's first-level samples: ``tau`` (offsets in the pieces' cells), ``seg`` (the
    cells), ``u``; ``plan``, the law's grid part there (``law.sample_plan``, None for a law
    without one); ``coeffs``, each limit's coefficients there (None: computed per check), and
    ``transposed``, per limit, ``(a', b')`` in (m, P) layout for :func:`_box_order2` (None: made
    per check)."""

    def __init__(self, law, nodes, cell, t0, w, pieces, f, jerk):
        self.tau = (t0[pieces, None] + w[pieces, None] * f).ravel()
        self.seg = cell[pieces].repeat(len(f))
        self.u = np.minimum(nodes[self.seg] + self.tau, nodes[-1])
        plan = getattr(law, "sample_plan", None)
        self.plan = None if plan is None else plan(self.u, self.seg, self.tau, jerk)
        self.coeffs = self.transposed = None

    def keep(self, path, limits, cached, transpose: bool = True):
        """Compute the coefficients of the limits ``cached`` marks (and, ``transpose``, the (m, P)
        copies), to be kept with the samples."""
        self.coeffs = [lim.coefficients(path, self.u) if c else None for lim, c in zip(limits, cached)]
        if transpose:
            self.transposed = [(np.ascontiguousarray(cf.a.T), np.ascontiguousarray(cf.b.T))
                               if cf is not None and _box_order2(lim, cf) else None
                               for lim, cf in zip(limits, self.coeffs)]


def _box_order2(lim, cf) -> bool:
    """An order-2 limit with no value at rest and bounds ``-hi <= value <= hi`` with ``hi`` one
    row for all points (joint acceleration)."""
    return lim.order == 2 and cf.c_zero and cf.symmetric


def _scan(path, law, limits, nodes, best, jerk, tau, seg, u, plan, coeffs, transposed, shape):
    """Every limit's worst shifted ratio per sample (n_limits, *shape) at the samples ``(seg,
    tau)`` (at ``u``) of a law, and the worst true ratio of each limit so far in ``best``."""
    with np.errstate(over="ignore", invalid="ignore"):  # (an iterate's overflowing udot: inf ratios below)
        if plan is not None:
            sd, sdd, sddd = law.derivatives_at(plan, jerk)
        else:
            sd, sdd, sddd = law.derivatives(u, seg, tau, jerk=jerk)
    out = np.empty((len(limits), len(u)))
    cfs = [cf if cf is not None else lim.coefficients(path, u) for lim, cf in zip(limits, coeffs)]
    with np.errstate(invalid="ignore", over="ignore"):
        for i, (lim, cf) in enumerate(zip(limits, cfs)):
            if lim.order == 1 and cf.c_zero and cf.symmetric:
                # joint velocity: the worst ratio is udot max_j |q'_j| / v_j, with the max
                # kept on the (cached) coefficients: no (P, m) pass per profile
                worst = cf.speed_ratio * sd
                if not np.isfinite(np.add.reduce(worst)):
                    worst[~np.isfinite(worst)] = np.inf
                p = int(worst.argmax())
                j = int((np.abs(cf.a[p]) * cf.scales.inv_hi[p]).argmax())
                r, v = float(worst[p]), float(cf.a[p, j] * sd[p])
            elif _box_order2(lim, cf):
                # the same products as values() and _ratios_of(), per component over the points
                kept = None if transposed is None else transposed[i]
                aT, bT = kept if kept is not None else (np.ascontiguousarray(cf.a.T), np.ascontiguousarray(cf.b.T))
                sd2 = sd**2
                true = aT * sdd
                true += bT * sd2
                np.abs(true, out=true)
                true *= cf.scales.inv_hi[0][:, None]
                worst = np.maximum.reduce(true, axis=0)
                if not np.isfinite(np.add.reduce(worst)):  # (a NaN or inf reaches its point's worst)
                    true[np.isnan(true) | np.isinf(true)] = np.inf
                    worst = np.maximum.reduce(true, axis=0)
                p = int(worst.argmax())
                j = int(true[:, p].argmax())
                r, v = float(true[j, p]), float(cf.a[p, j] * sdd[p] + cf.b[p, j] * sd2[p])
            else:
                v_all = values(lim.order, cf, sd, sdd, sddd)
                true = _ratios_of(v_all, cf, shifted=False)
                # no value at rest (c = 0): the shifted bounds are the true ones
                worst = row_max(true if cf.c_zero else _ratios_of(v_all, cf, shifted=True))
                p, j = divmod(int(true.argmax()), true.shape[1])
                r, v = float(true[p, j]), float(v_all[p, j])
            if r > best[lim.name][0]:
                best[lim.name] = (r, int(j), float(u[p]), v, float(cf.hi[p, j] if v >= 0 else cf.lo[p, j]))
            out[i] = worst
    return out.reshape((len(limits), *shape)), tau.reshape(shape)


def dense_check(path, law, limits: Sequence[Limit], points: int, cache: dict | None = None,
                chunk: int = 20_000, zoom: bool = True) -> LimitCheck:
    """Worst limit ratios over a sampling that resolves both the path and the time law.

    The path parameter range is cut at every node of the time law and every
    waypoint (``path.knots_u``, where the path's curvature changes character);
    each piece gets ``points`` evenly spaced samples, both ends included,
    evaluated one-sided in the piece's own cell (so a jump of the time law at a
    node is seen from both sides), and then a zoom: :data:`ZOOM_OFFSETS` samples
    around the vertex of the parabola through the piece's worst sample and its
    neighbours (:func:`_vertex`; and around each other limit's where that limit
    comes within :data:`ZOOM_NEAR` of its bound), which locates a peak between
    samples to a small fraction of the spacing.  The limits are
    conditions on ``(u, udot(u), uddot(u))`` alone, so no time inversion is needed.

    ``zoom=False`` evaluates nothing between the first-level samples: each zoom's
    peak is the parabola's value at its vertex, an estimate (its error is of third
    order in the spacing), in ``piece_worst`` and ``piece_tau`` only, while the ratios
    reported per limit stay the worst values measured.  The SCP's iterates that
    have not converged are checked so, to place their refinements; the converged
    one and retime's final gate are zoomed.

    ``cache`` (a dict kept by the caller for one path and one list of limits) holds the
    pieces and, per chunk, the first-level samples with the law's grid part there
    (``law.sample_plan``) and the limits' coefficients, which depend on the time law's
    grid only: the SCP checks many profiles on one grid, and retime's final gate the
    last of them (beyond :data:`CACHE_ALL_SAMPLES` samples only the coefficients of
    limits whose ``cache_coefficients`` is not False are kept; the joint limits' are
    recomputed instead).  A law on another grid empties it.  Memory stays flat in chunks
    of ``chunk`` samples.
    """
    path = path if isinstance(path, SamePoints) else SamePoints(path)
    nodes = np.asarray(law.u, dtype=float)
    if cache is not None:
        key = _grid_key(law, nodes)
        if cache.get("grid") != key:
            cache.clear()  # (any dict serves; a SampleCache says what it holds)
            cache["grid"] = key
    if cache is not None and "pieces" in cache:
        cell, t0, w = cache["pieces"]
    else:
        cell, t0, w = _pieces(law, np.asarray(path.knots_u, dtype=float))
        if cache is not None:
            cache["pieces"] = cell, t0, w
    n = len(cell)
    f = _fractions(points)
    mz = len(ZOOM_OFFSETS)
    n_lim = len(limits)
    piece_worst = np.empty((n_lim, n))
    piece_tau = np.empty(n)
    best = {lim.name: (-np.inf, 0, 0.0, 0.0, 0.0) for lim in limits}  # ratio, joint, u, value, bound
    per = max(1, chunk // points)
    samples = n * points
    # on a small grid every limit's coefficients are kept (and the samples' places): recomputing
    # them is then most of a check's cost and keeping them costs little
    small = n * points <= CACHE_ALL_SAMPLES
    cached = [small or getattr(lim, "cache_coefficients", True) for lim in limits]
    jerk = any(lim.order == 3 for lim in limits)
    no_coeffs = [None] * n_lim
    lim_index = np.arange(n_lim)[:, None]

    for lo in range(0, n, per):
        pieces = np.arange(lo, min(lo + per, n))
        m = len(pieces)
        key = (points, lo, m)
        first = None if cache is None else cache.get(key)
        if not isinstance(first, _FirstLevel):
            kept, first = first, _FirstLevel(law, nodes, cell, t0, w, pieces, f, jerk)
            if kept is not None:  # (a large grid: the coefficients alone)
                first.coeffs = kept
            elif cache is not None and any(cached):
                first.keep(path, limits, cached, transpose=small)
                cache[key] = first if small else first.coeffs
        r1, u1 = _scan(path, law, limits, nodes, best, jerk, first.tau, first.seg, first.u, first.plan,
                       first.coeffs or no_coeffs, first.transposed, (m, points))
        top1 = np.maximum.reduce(r1, axis=2)  # (n_lim, pieces)
        # a zoom around the piece's worst sample, and one around the worst of each other
        # limit within ZOOM_NEAR of its bound there (a second limit's peak can sit between
        # the samples of a piece whose worst is another limit's)
        owner = top1.argmax(axis=0)
        near = (top1 >= 1.0 - ZOOM_NEAR) & (lim_index != owner)
        at1 = np.arange(m)
        row, lim_of = at1, owner  # each zoom's piece (position in `pieces`) and limit
        if near.any():
            other_lim, other = near.nonzero()
            row, lim_of = np.concatenate((at1, other)), np.concatenate((owner, other_lim))
        z = len(row)
        if zoom:
            frac2 = np.minimum(np.maximum((_vertex(r1[lim_of, row])[:, None] + ZOOM_OFFSETS) / (points - 1), 0.0), 1.0)
            pz = pieces[row]
            tau = (t0[pz, None] + w[pz, None] * frac2).ravel()
            seg = cell[pz].repeat(mz)
            r2, u2 = _scan(path, law, limits, nodes, best, jerk, tau, seg, np.minimum(nodes[seg] + tau, nodes[-1]),
                           None, no_coeffs, None, (z, mz))
            samples += z * mz
            z_lim = np.maximum.reduce(r2, axis=2)  # (n_lim, zooms)
            z_at = u2[np.arange(z), np.maximum.reduce(r2, axis=0).argmax(axis=1)]
        else:  # each zoom's limit at its vertex, estimated by the parabola (see the docstring)
            at, peak = _vertex(r1[lim_of, row], value=True)
            z_lim = np.full((n_lim, z), -np.inf)
            z_lim[lim_of, np.arange(z)] = peak
            z_at = t0[pieces[row]] + w[pieces[row]] * (at / (points - 1))  # (offsets in the cells, as _scan's)
        # each piece's worst over its zooms: the first len(pieces) zooms are the pieces' own
        # (in order), then each other limit's, at most one per piece per limit (in the order
        # of the limits); the worst instant of a piece is its first zoom's that reaches the
        # piece's zoom maximum
        z_val = np.maximum.reduce(z_lim, axis=0)
        top2, z_best, z_tau = z_lim[:, :m], z_val[:m], z_at[:m]
        if z > m:
            top2, z_best, z_tau = top2.copy(), z_best.copy(), z_tau.copy()
            ends = m + np.cumsum(near.sum(axis=1))
            for a, b in zip(np.concatenate(([m], ends[:-1])), ends):
                if b > a:
                    pc = row[a:b]
                    top2[:, pc] = np.maximum(top2[:, pc], z_lim[:, a:b])
                    better = z_val[a:b] > z_best[pc]
                    z_best[pc[better]], z_tau[pc[better]] = z_val[a:b][better], z_at[a:b][better]
        piece_worst[:, lo:lo + m] = np.maximum(top1, top2)
        # (a zoom that ties its piece's worst of the first level wins, as the finer location)
        first_level = np.maximum.reduce(r1, axis=0)
        j1 = first_level.argmax(axis=1)
        piece_tau[lo:lo + m] = np.where(z_best >= first_level[at1, j1], z_tau, u1[at1, j1])
    kind = max(best, key=lambda k: best[k][0])
    r, j, u_w, v, bnd = best[kind]
    return LimitCheck({k: b[0] for k, b in best.items()}, kind, j, u_w, v, bnd, bool(np.isfinite(r)),
                      samples, cell, piece_worst, piece_tau, best)
