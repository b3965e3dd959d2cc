"""The exponential time scaling: the path velocity ``udot(u)`` as a chain of exponentials.

Notation (paper, Sec. III, and ``docs/method.md``): on segment ``[u_i, u_{i+1}]``
the paper writes ``udot = p exp(-q u^2 - r u)`` (eq. 10).  We carry two node
quantities instead of ``(p, q, r)``:

- ``l(u) = log udot(u)``
- ``k(u) = uddot / udot^2 = dl/du = -(2 q u + r)``  (eq. 17)

With acceleration continuity (method ``"continuous"``) ``k`` is piecewise
linear and continuous, which *is* the paper's continuity condition (22), and
``l`` is its integral, so node values obey the trapezoid rule exactly::

    l_{i+1} = l_i + h_i (k_i + k_{i+1}) / 2          (h_i = u_{i+1} - u_i)

The paper's earlier variant (its ref. [16], ``udot = p exp(-q u)``, eq. 32,
method ``"discontinuous"``) has ``l`` piecewise linear and ``k`` constant per
segment, jumping at the nodes.

An exponential is never zero, so a motion that starts or ends at rest gets a
*ramp* segment at that end: ``udot = exp(l_a) (tau / h)^beta`` with ``tau`` the
distance from the resting end.  ``beta = 2/3`` is constant path jerk from rest
(``uddot = 0`` at the standstill, used by ``"continuous"``); ``beta = 1/2`` is
constant path acceleration (used by ``"discontinuous"``, which does not claim
continuity).  The ramp's only unknown is ``l_a``, its speed at the inner end.

Everything the optimiser needs -- ``l`` and ``k`` at any point of any segment
-- is affine in the unknown vector ``x``; :meth:`Parametrization.maps` returns
those affine maps as sparse matrices.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from .rows import csr, empty_csr

EXP, RAMP_START, RAMP_END = 0, 1, 2
BETA = {"continuous": 2.0 / 3.0, "discontinuous": 0.5}

@functools.cache
def _gauss_legendre(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1] (read-only, computed once per order:
    numpy computes them anew at every call)."""
    x, w = np.polynomial.legendre.leggauss(order)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    x.flags.writeable = w.flags.writeable = False
    return x, w


_GL_X, _GL_W = _gauss_legendre(16)
_GL_XC, _GL_WC = _GL_X[:, None].copy(), _GL_W[:, None].copy()  # as columns, for (16, n) rows


def _l_of(cells: tuple, tau: np.ndarray) -> np.ndarray:
    """``l = la + ka tau + (kb - ka) tau^2 / (2 h)`` in EXP cells (:meth:`ExponentialProfile._exp_cells`)
    at offsets ``tau``: one per cell (``(n,)``), or a quadrature rule's rows (``(r, n)``, which
    are overwritten)."""
    la, ka, dk, h2 = cells
    if tau.ndim == 1:
        return la + ka * tau + dk * tau**2 / h2
    l = ka * tau
    l += la
    np.square(tau, out=tau)
    tau *= dk
    tau /= h2
    l += tau
    return l


def _gl_quadrature(l: np.ndarray) -> np.ndarray:
    """``sum_i w_i exp(-l_i)`` over the 16 rows of ``l`` (16, n) of the Gauss-Legendre rule,
    ``l`` overwritten.  The sum is numpy's of a contiguous row of 16, ``(w exp(-l.T)).sum(axis=1)``,
    bit for bit: eight partial sums ``r_i = x_i + x_(i+8)``, combined as ``((r_0 + r_1) + (r_2 +
    r_3)) + ((r_4 + r_5) + (r_6 + r_7))``; on (16, n) rows each step is one pass over the ``n``
    cells or times instead of ``n`` reductions of 16 (``tests/test_fast_sp5dense.py`` compares
    the two)."""
    np.negative(l, out=l)
    np.exp(l, out=l)
    l *= _GL_WC
    r = l[:8] + l[8:]
    q = r[0::2] + r[1::2]
    p = q[0::2] + q[1::2]
    return p[0] + p[1]


#: Cells per half-width across a corner blend narrower than a uniform cell (:func:`make_grid`;
#: ``docs/decisions.md``, "Corner blends get cells of their own").
BLEND_CELLS = 4


def make_grid(u0: float, uf: float, segments: int, end_cells: tuple, grading: float = 2.0,
              ramp: float = 0.0, after_ramp: tuple = (None, None), blends: tuple = ()) -> np.ndarray:
    """Nodes ``u_0 < ... < u_N``: uniform, refined geometrically towards the ends.

    The interior has ``segments`` uniform cells.  ``end_cells = (h_start,
    h_end)`` asks for a cell of at most that length at each end (``None``: no
    refinement); the first uniform cell is then split geometrically, with
    ratio ``grading`` down to the rest ramp's length ``ramp`` and with ratio 2
    below it.  A resting end needs it because the profile from rest behaves
    like ``udot ~ tau^beta`` and the ramp cell sets how fast the acceleration
    builds up.  A slowly moving end needs the same grid and more: its first
    cell is as long as the distance over which the speed may change by a
    bounded factor (see :func:`jointtime.scp.grid.plan_ends`), which tends to 0 with the speed, so
    that a start at ``udot -> 0`` sees the rest grid plus a doubling chain of
    cells inside the ramp's length.

    ``after_ramp = (f_start, f_end)`` (``None``: nothing) grades the cells after a first
    cell of length ``r`` instead, from ``f r`` up by ``grading`` to the uniform length:
    after a jerk-limited rest ramp (see :func:`jointtime.scp.grid.ramp_lengths`), whose constant
    path jerk the motion keeps beyond it, and reverses, with ``k ~ 1 / distance``.

    ``blends``: ``(centre, half_width)`` pairs, corner blends narrower than a uniform cell
    (:func:`jointtime.scp.grid.corner_blends`).  Each gets :data:`BLEND_CELLS` cells per
    half-width across it, and cells growing by ``grading`` from there on either side up to
    the uniform length: through a blend the speed dips to what its curvature allows (which
    varies across the blend, as its curvature ramps up and down), and on either side it
    grows like ``udot^2 ~ dist`` as from a standstill, which the cells resolve as the rest
    grid resolves a resting end.  The nodes there that are coarser than the blend's cells
    make way for them, the finer ones (an end's grading, another blend) stay and a blend
    node closer to one than half its own cell gives way to it; the end cells stay as they are.
    """
    h = (uf - u0) / segments
    nodes = [np.linspace(u0, uf, segments + 1)]
    for end, sign, h_end in ((u0, 1.0, end_cells[0]), (uf, -1.0, end_cells[1])):
        if h_end is None or abs(h_end - h) <= 1e-9 * abs(h):  # (np.isclose's test, rtol 1e-9)
            continue
        if h_end > h:  # a first cell longer than the uniform ones (a jerk-limited rest ramp)
            # uniform nodes inside it go, and one less than h / 2 beyond it: a sliver
            # cell next to the ramp (1e-8 of the path when the ramp ended just short of
            # a node) made PIQP stall at the first iterate
            inner = np.abs(nodes[0] - end) < h_end + 0.5 * h
            nodes[0] = np.concatenate(([end], nodes[0][~inner]))
            nodes.append(np.array([end + sign * h_end]))
            continue
        coarse = max(h_end, min(ramp, h))
        n1 = int(np.ceil(np.log(h / coarse) / np.log(grading)))
        d = h * grading ** -np.arange(1, n1 + 1, dtype=float)
        if h_end < coarse:
            top = d[-1] if d.size else h  # (a uniform cell no longer than the ramp: no graded cells)
            n2 = int(np.ceil(np.log2(top / h_end) - 1e-9))
            d = np.concatenate((d, top * 0.5 ** np.arange(1, n2 + 1, dtype=float)))
        nodes.append(end + sign * d)
    nodes = np.unique(np.concatenate(nodes))
    for end, sign, f in ((u0, 1.0, after_ramp[0]), (uf, -1.0, after_ramp[1])):
        if f is None:
            continue
        dist = np.abs(nodes - end)
        r = np.sort(dist)[1]
        c, pos, extra = f * r, r, []
        while c < h and pos + c < 0.5 * (uf - u0) - h:  # (each end's cells and removals within its half)
            pos += c
            extra.append(pos)
            c *= grading
        # the graded cells replace the nodes they cover (the rest grid's, whose cells jump
        # from a fifth of h to h, and uniform ones), and a sliver beyond them
        if extra:
            nodes = nodes[(dist <= r * (1 + 1e-12)) | (dist >= pos + 0.5 * h)]
            nodes = np.unique(np.concatenate((nodes, end + sign * np.array(extra))))
    for c, rho in blends:
        if not 0.0 < rho < h:
            continue
        cell = rho / BLEND_CELLS
        steps = cell * grading ** np.arange(1, int(np.ceil(np.log(h / cell) / np.log(grading))))
        far = rho + np.cumsum(steps)
        mid = np.arange(-rho, rho + 0.5 * cell, cell)
        offset = np.r_[-far[::-1], mid, far]
        size = np.r_[steps[::-1], np.full(len(mid), cell), steps]  # the cell each node starts or ends
        # the nodes already there that are coarser than the blend's cells at their place go
        # (those within half a uniform cell beyond its reach too: no sliver), the end cells stay
        dist = np.abs(nodes - c)
        spacing = np.minimum(np.diff(nodes, prepend=-np.inf), np.diff(nodes, append=np.inf))
        reach = np.abs(offset).max()
        coarse = (dist < reach + 0.5 * h) & (spacing >= np.interp(dist, far, steps, left=cell))
        coarse[[0, 1, -2, -1]] = False
        nodes = nodes[~coarse]
        fine = c + offset
        inside = (fine > nodes[1]) & (fine < nodes[-2])
        fine, size = fine[inside], size[inside]
        # a blend node closer than half its cell to a finer node kept there gives way to it
        j = np.clip(np.searchsorted(nodes, fine), 1, len(nodes) - 1)
        gap = np.minimum(fine - nodes[j - 1], nodes[j] - fine)
        nodes = np.unique(np.r_[nodes, fine[gap >= 0.5 * size]])
    return nodes


def _span(idx: np.ndarray):
    """``idx`` (sorted positions) as a slice where it is one run, for cheaper writes."""
    if idx.size and idx[-1] - idx[0] + 1 == idx.size:
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


class SamplePlan(NamedTuple):
    """The grid's part of :meth:`ExponentialProfile.derivatives` at ``n`` points
    (:meth:`ExponentialProfile.sample_plan`).  Points in exponential cells: their positions
    ``exp`` (a slice or indices), cells, offsets ``tau``, cell lengths ``h``, ``tau^2`` and
    ``2 h``.  Points in ramps: positions ``ramp``, cells, ``sign beta`` (+ from rest, - to
    rest), ``(dist / h)^beta``, ``dist^(2 beta - 1)`` and ``h^(2 beta)`` (and the jerk's
    ``dist^(3 beta - 2)``, ``h^(3 beta)``, or None) with ``dist`` the distance from rest."""

    n: int
    exp: slice | np.ndarray
    seg_exp: np.ndarray
    tau_exp: np.ndarray
    h_exp: np.ndarray
    tau2_exp: np.ndarray
    h2_exp: np.ndarray
    ramp: slice | np.ndarray
    seg_ramp: np.ndarray
    sign_beta: np.ndarray
    rise: np.ndarray
    dist_acc: np.ndarray
    h_acc: np.ndarray
    dist_jerk: np.ndarray | None
    h_jerk: np.ndarray | None


@dataclass(frozen=True)
class ExponentialProfile:
    """A piecewise exponential path-velocity profile: the time law ``u(t)``.

    Per segment ``i`` (``h = u[i+1] - u[i]``, ``tau = u - u[i]``):

    - ``EXP``: ``l = la + ka tau + (kb - ka) tau^2 / (2 h)``, ``k = ka + (kb - ka) tau / h``
    - ``RAMP_START``: ``udot = exp(la) (tau / h)^beta``
    - ``RAMP_END``: ``udot = exp(la) ((h - tau) / h)^beta``
    """

    u: np.ndarray  # (N + 1,) nodes
    kind: np.ndarray  # (N,) EXP / RAMP_START / RAMP_END
    la: np.ndarray  # (N,) l at the segment start (at the inner end for RAMP_START)
    ka: np.ndarray  # (N,) k at the segment start (EXP only)
    kb: np.ndarray  # (N,) k at the segment end (EXP only)
    beta: float
    # (N,) cell lengths, if known more precisely than np.diff(u): a cell of 1e-13
    # next to u = 1 is resolved by the nodes to 1e-3 only, and l changes by O(1) in it
    h: np.ndarray | None = None

    def __post_init__(self) -> None:
        # the one normalisation at construction (the dataclass idiom for a defaulted field)
        h = np.diff(self.u) if self.h is None else np.asarray(self.h, dtype=float)
        object.__setattr__(self, "h", h)

    # the time of each segment, computed when first asked for: the SCP's dense checks
    # build a profile per iterate and need no times
    @functools.cached_property
    def seg_t(self) -> np.ndarray:
        h = self.h
        seg_t = np.empty_like(h)
        e = self.kind == EXP
        with np.errstate(over="ignore"):  # a profile at standstill has an infinite duration (checked later)
            seg_t[e] = h[e] * _gl_quadrature(_l_of(self._exp_cells(e), _GL_XC * h[e]))
            seg_t[~e] = h[~e] * np.exp(-self.la[~e]) / (1.0 - self.beta)
        return seg_t

    @functools.cached_property
    def t_nodes(self) -> np.ndarray:
        return np.concatenate(([0.0], np.cumsum(self.seg_t)))

    @property
    def duration(self) -> float:
        return float(self.t_nodes[-1])

    def _exp_cells(self, seg):
        """The EXP segments ``seg`` (index or mask) as :func:`_l_of` takes them: ``(la, ka, kb - ka, 2 h)``."""
        ka = self.ka[seg]
        return self.la[seg], ka, self.kb[seg] - ka, 2.0 * self.h[seg]

    def segment_of(self, u: np.ndarray) -> np.ndarray:
        """Segment index of each ``u`` (half-open ``[u_i, u_{i+1})``, last one closed)."""
        return np.minimum(np.maximum(np.searchsorted(self.u, u, side="right") - 1, 0), len(self.kind) - 1)

    def derivatives(self, u: np.ndarray, seg: np.ndarray | None = None, tau: np.ndarray | None = None,
                    jerk: bool = True):
        """``(udot, uddot, udddot)`` at path positions ``u`` [1/s, 1/s^2, 1/s^3 in u units].

        ``seg`` forces the segment each point belongs to (used at nodes, where
        the ``"discontinuous"`` profile has two one-sided accelerations);
        ``tau``, the offsets into those segments, if known more precisely than
        ``u - u[seg]``.  ``jerk=False``: ``udddot`` is not computed (None), for
        callers with no limit of order 3.
        """
        return self.derivatives_at(self.sample_plan(u, seg, tau, jerk), jerk)

    def sample_plan(self, u: np.ndarray, seg: np.ndarray | None = None, tau: np.ndarray | None = None,
                    jerk: bool = True) -> "SamplePlan":
        """What :meth:`derivatives` takes from the grid alone (nodes, cell lengths and kinds,
        ``beta``) at the points ``u`` (``seg``, ``tau`` as there): any profile on this grid
        then evaluates them with :meth:`derivatives_at`, as the dense check does for every
        iterate at its first-level samples.  ``jerk``: the ramps' terms of ``udddot`` too (a plan
        without them gives ``udddot`` 0 in the ramps)."""
        u = np.asarray(u, dtype=float)
        seg = self.segment_of(u) if seg is None else seg
        tau = u - self.u[seg] if tau is None else np.asarray(tau, dtype=float)
        h = self.h[seg]
        kind = self.kind[seg]
        e = (kind == EXP).nonzero()[0]
        r = (kind != EXP).nonzero()[0]
        ta, hh = tau[e], h[e]
        b = self.beta
        s, hr = seg[r], h[r]
        start = kind[r] == RAMP_START
        dist = np.maximum(np.where(start, tau[r], hr - tau[r]), 0.0)
        ramp_jerk = jerk and b * (2 * b - 1) != 0.0
        return SamplePlan(len(u), _span(e), seg[e], ta, hh, ta**2, 2.0 * hh,
                          _span(r), s, np.where(start, 1.0, -1.0) * b, (dist / hr) ** b,
                          dist ** (2 * b - 1), hr ** (2 * b),
                          dist ** (3 * b - 2) if ramp_jerk else None, hr ** (3 * b) if ramp_jerk else None)

    def derivatives_at(self, plan: "SamplePlan", jerk: bool = True):
        """:meth:`derivatives` at the points of ``plan`` (:meth:`sample_plan`, of a profile on
        the same grid): per exponential cell ``udot = exp(l)``, ``uddot = k udot^2`` (eq. 17),
        ``udddot = udot^3 (k' + 2 k^2)``; per ramp the closed forms of ``d^m u / dt^m`` for
        ``udot = exp(l_a) (dist / h)^beta``, finite at ``dist = 0``."""
        sd, sdd = np.empty(plan.n), np.empty(plan.n)  # every entry is an EXP or a ramp one
        sddd = np.zeros(plan.n) if jerk else None
        if plan.seg_exp.size:
            s, ta, hh = plan.seg_exp, plan.tau_exp, plan.h_exp
            ka, dk = self.ka[s], (self.kb - self.ka)[s]
            k = ka + dk * ta / hh
            sd_e = np.exp(self.la[s] + ka * ta + dk * plan.tau2_exp / plan.h2_exp)
            sd[plan.exp] = sd_e
            sdd[plan.exp] = k * sd_e**2
            if jerk:
                sddd[plan.exp] = sd_e**3 * (dk / hh + 2.0 * k**2)
        if plan.seg_ramp.size:
            E = np.exp(self.la[plan.seg_ramp])
            sd[plan.ramp] = E * plan.rise
            sdd[plan.ramp] = plan.sign_beta * E**2 * plan.dist_acc / plan.h_acc
            if plan.dist_jerk is not None and jerk:
                b = self.beta
                sddd[plan.ramp] = b * (2 * b - 1) * E**3 * plan.dist_jerk / plan.h_jerk
        return sd, sdd, sddd

    def state(self, t: np.ndarray):
        """``(u, udot, uddot, udddot)`` at times ``t`` in ``[0, duration]``."""
        u, seg, tau = self._locate(t)
        return (u, *self.derivatives(u, seg, tau))

    def u_of_t(self, t: np.ndarray) -> np.ndarray:
        """Path position ``u(t)`` for ``t`` in ``[0, duration]`` (inverse of ``t(u)``)."""
        return self._locate(t)[0]

    def _locate(self, t):
        """``(u, seg, tau)`` at times ``t``.  Each time is located from the nearer end of
        its segment (``dt`` after its start or ``rem`` before its end), so that the
        offset is exact at both nodes: a cell of 1e-13 of the path next to the end of
        a 2 s motion spans a few 1e-7 s, which ``t - t_node`` resolves only to 1e-9."""
        t = np.asarray(t, dtype=float).clip(0.0, self.duration)
        seg = np.minimum(np.maximum(np.searchsorted(self.t_nodes, t, side="right") - 1, 0), len(self.kind) - 1)
        dt = np.maximum(t - self.t_nodes[seg], 0.0)
        rem = np.maximum(self.t_nodes[seg + 1] - t, 0.0)
        h = self.h[seg]
        tau = np.zeros(t.shape)
        kind = self.kind[seg]
        b = self.beta
        rs, re = kind == RAMP_START, kind == RAMP_END
        # ramp: time from the resting end = exp(-la) h^beta dist^(1 - beta) / (1 - beta), solved for dist
        for mask, elapsed in ((rs, dt[rs]), (re, rem[re])):
            if mask.any():
                s = seg[mask]
                dist = (elapsed * (1 - b) * np.exp(self.la[s]) / h[mask] ** b) ** (1 / (1 - b))
                tau[mask] = dist if mask is rs else h[mask] - dist
        e = kind == EXP
        for mask, from_end, elapsed in ((e & (dt <= rem), False, dt), (e & (dt > rem), True, rem)):
            if mask.any():
                off = self._invert_exp(seg[mask], elapsed[mask], h[mask], from_end)
                tau[mask] = h[mask] - off if from_end else off
        tau = tau.clip(0.0, h)
        return (self.u[seg] + tau).clip(self.u[0], self.u[-1]), seg, tau

    def _invert_exp(self, seg, dt, h, from_end: bool = False):
        """Solve ``int exp(-l) = dt`` over ``[0, d]`` (or ``[h - d, h]``, ``from_end``) for ``d``
        on EXP segments, by safeguarded Newton on :attr:`seg_t`'s 16-point Gauss-Legendre rule
        (:func:`_gl_quadrature`), the cells' coefficients gathered once."""
        cells = self._exp_cells(seg)
        lo, hi = np.zeros(len(dt)), h.copy()
        tol = 4e-16 * h
        d = h * (dt / self.seg_t[seg]).clip(0.0, 1.0)
        for _ in range(50):
            tau = _GL_XC * d  # the rule's points at distance d from the chosen end
            F = d * _gl_quadrature(_l_of(cells, np.subtract(h, tau, out=tau) if from_end else tau)) - dt
            np.copyto(lo, d, where=F < 0)
            np.copyto(hi, d, where=F > 0)
            new = d - F * np.exp(_l_of(cells, h - d if from_end else d))
            bad = (new < lo) | (new > hi)  # Newton left the bracket: bisect
            if bad.any():
                new[bad] = 0.5 * (lo[bad] + hi[bad])
            if (np.abs(new - d) <= tol).all():  # double precision reached
                return new
            d = new
        return d


@dataclass(frozen=True)
class ConstantAccelerationProfile:
    """TOPP-RA's time law: ``udot^2`` linear in ``u`` on each grid segment.

    ``sd`` are the path velocities at the grid nodes ``u``; the path
    acceleration is constant on each segment and jumps at the nodes.
    """

    u: np.ndarray
    sd: np.ndarray

    @functools.cached_property
    def acc(self) -> np.ndarray:
        """Path acceleration on each segment, ``(sd_(i+1)^2 - sd_i^2) / (2 h_i)``."""
        return (self.sd[1:] ** 2 - self.sd[:-1] ** 2) / (2.0 * np.diff(self.u))

    @functools.cached_property
    def t_nodes(self) -> np.ndarray:
        """Time at each node (each segment takes ``2 h / (sd_i + sd_(i+1))``)."""
        seg_t = 2.0 * np.diff(self.u) / (self.sd[1:] + self.sd[:-1])
        return np.r_[0.0, np.cumsum(seg_t)]

    @property
    def duration(self) -> float:
        return float(self.t_nodes[-1])

    def derivatives(self, u: np.ndarray, seg: np.ndarray | None = None, tau: np.ndarray | None = None,
                    jerk: bool = True):
        """``(udot, uddot, udddot)`` at path positions ``u`` (segments ``seg``, offsets ``tau`` if given;
        ``udddot`` is zero, or None with ``jerk=False``)."""
        u = np.asarray(u, dtype=float)
        if seg is None:
            seg = np.clip(np.searchsorted(self.u, u, side="right") - 1, 0, len(self.acc) - 1)
        tau = u - self.u[seg] if tau is None else tau
        a = self.acc[seg]
        sd = np.sqrt(np.maximum(self.sd[seg] ** 2 + 2.0 * a * tau, 0.0))
        return sd, a, np.zeros_like(u) if jerk else None

    def state(self, t: np.ndarray):
        """``(u, udot, uddot, udddot)`` at times ``t``."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        seg = np.clip(np.searchsorted(self.t_nodes, t, side="right") - 1, 0, len(self.acc) - 1)
        tau = t - self.t_nodes[seg]
        a = self.acc[seg]
        u = np.clip(self.u[seg] + self.sd[seg] * tau + 0.5 * a * tau**2, self.u[0], self.u[-1])
        return u, self.sd[seg] + a * tau, a, np.zeros_like(t)


def _csr_from_triplets(r: np.ndarray, c: np.ndarray, v: np.ndarray, shape) -> sp.csr_matrix:
    """The CSR matrix with entries ``v`` at ``(r, c)``, duplicates summed, zeros left out, indices
    sorted: what ``csr_matrix((v, (r, c)))`` and ``eliminate_zeros()`` give, in one construction
    (scipy's COO route cost more than the maps' own arithmetic on a 100-node grid)."""
    order = np.lexsort((c, r))
    r, c, v = r[order], c[order], v[order]
    if r.size:
        new = np.concatenate(([True], (r[1:] != r[:-1]) | (c[1:] != c[:-1])))
        if not new.all():
            start = np.flatnonzero(new)
            r, c, v = r[start], c[start], np.add.reduceat(v, start)
    nz = v != 0
    r, c, v = r[nz], c[nz], v[nz]
    indptr = np.zeros(shape[0] + 1, dtype=np.int32)
    np.cumsum(np.bincount(r, minlength=shape[0]), out=indptr[1:])
    return csr(v.astype(np.float64, copy=False), c.astype(np.int32), indptr, shape)


class Parametrization:
    """Maps the QP unknowns ``x`` to the profile for one method on one grid.

    Unknowns: ``"continuous"``: ``x = (l_0..l_N, kappa_0..kappa_N)`` with
    ``k_i = kappa_i / H_i`` and ``H_i`` the shorter cell next to node ``i``: ``k``
    grows like ``1 / distance`` towards a resting or slow end, and measured in
    its own cell's length every unknown stays of order one, whatever the
    refinement (the QP is scale-free).  ``"discontinuous"``: ``x = (l_0..l_N)``.

    ``boundary = (udot_0, uddot_0, udot_f, uddot_f)``.  Unknowns that the
    equalities fix on their own (unused ramp nodes, ``l`` and ``k`` at a moving
    end) are folded into the constants of :meth:`maps`: a row at a point that
    depends on fixed unknowns only is a constant, and rows built on them would
    carry coefficients such as ``q' / |g|`` with ``|g|`` a rounding error.
    """

    def __init__(self, u: np.ndarray, method: str, boundary):
        if method not in BETA:
            raise ValueError(method)
        sd0, _, sdf, _ = boundary
        self.u = u
        self.h = np.diff(u)
        self.N = len(u) - 1
        self.method = method
        self.beta = BETA[method]
        self.continuous = method == "continuous"
        self.nx = 2 * (self.N + 1) if self.continuous else self.N + 1
        kind = np.full(self.N, EXP)
        if sd0 == 0:
            kind[0] = RAMP_START
        if sdf == 0:
            kind[-1] = RAMP_END
        self.kind = kind
        self.col_scale = np.ones(self.nx)
        if self.continuous:
            H = np.minimum(np.r_[self.h[0], self.h], np.r_[self.h, self.h[-1]])
            self.col_scale[self.N + 1:] = 1.0 / H  # k = kappa / H
        self.A, self.b = self._equalities(*boundary)
        self.fixed = self._fixed_unknowns()

    def il(self, i):
        return np.asarray(i)

    def ik(self, i):
        return self.N + 1 + np.asarray(i)

    def anchor(self, seg: np.ndarray) -> np.ndarray:
        """Index of the ``l`` unknown that sets each segment's level."""
        return np.where(self.kind[seg] == RAMP_START, seg + 1, seg)

    def to_x(self, l: np.ndarray, k: np.ndarray | None = None) -> np.ndarray:
        """Unknowns from node values ``l`` (and ``k``)."""
        return l.copy() if not self.continuous else np.r_[l, k] / self.col_scale

    def _fixed_unknowns(self) -> np.ndarray:
        """Values of the unknowns the equalities fix by themselves (NaN for the others)."""
        A = self.A.tocsr()
        val = np.full(self.nx, np.nan)
        short = np.flatnonzero(np.diff(A.indptr) <= 2)  # boundary and ramp rows (trapezoid rows have 4)
        for _ in range(2):  # a fixed unknown can fix its neighbour ("discontinuous" moving end)
            for r in short:
                cols = A.indices[A.indptr[r]:A.indptr[r + 1]]
                coef = A.data[A.indptr[r]:A.indptr[r + 1]]
                free = np.isnan(val[cols])
                if free.sum() == 1:
                    val[cols[free][0]] = (self.b[r] - coef[~free] @ val[cols[~free]]) / coef[free][0]
        return val

    def maps(self, seg: np.ndarray, tau: np.ndarray):
        """Affine maps ``l = L x + lc``, ``k = K x + kc`` at points ``(seg, tau)``.

        Returns ``(L, lc, K, kc)`` with ``L, K`` sparse CSR of shape (P, nx).
        Ramp points must have ``0 < dist <= h`` from the resting end.
        """
        P = len(seg)
        h = self.h[seg]
        kind = self.kind[seg]
        lc, kc = np.zeros(P), np.zeros(P)
        e = kind == EXP
        s, t, hh = seg[e], tau[e], h[e]
        # per point its entries in increasing columns: an EXP point's two nodes' l and k
        # (eq. 17 integrated: l = l_i + k_i tau - ..., k linear), a ramp point's anchor
        if self.continuous:
            Lc = (self.il(s), self.ik(s), self.ik(s + 1))
            Lv = (np.ones_like(t), t - t**2 / (2 * hh), t**2 / (2 * hh))
            Kc, Kv = Lc[1:], (1 - t / hh, t / hh)
        else:
            Lc = Kc = (self.il(s), self.il(s + 1))
            Lv, Kv = (1 - t / hh, t / hh), (-1 / hh, 1 / hh)
        L_cols, L_vals, L_has = self._point_rows(e, Lc, Lv, P)
        K_cols, K_vals, K_has = self._point_rows(e, Kc, Kv, P)
        r = ~e
        if r.any():
            s = seg[r]
            start = kind[r] == RAMP_START
            dist = np.where(start, tau[r], h[r] - tau[r])
            L_cols[r, 0], L_vals[r, 0], L_has[r, 0] = self.anchor(s), 1.0, True
            lc[r] = self.beta * np.log(dist / h[r])
            kc[r] = np.where(start, 1.0, -1.0) * self.beta / dist
        L, lc = self._fold_rows(L_cols, L_vals, L_has, lc)
        K, kc = self._fold_rows(K_cols, K_vals, K_has, kc)
        return L, lc, K, kc

    @functools.cached_property
    def _is_fixed(self) -> np.ndarray:
        """The unknowns the equalities fix by themselves (a mask, see :meth:`_fixed_unknowns`)."""
        return ~np.isnan(self.fixed)

    @staticmethod
    def _point_rows(e: np.ndarray, cols: tuple, vals: tuple, P: int):
        """(P, w) columns, values and presence of each point's entries, those of the points ``e``
        (a mask) given per entry (``cols[i]``, ``vals[i]`` over the points of ``e``)."""
        w = len(cols)
        C, V, has = np.zeros((P, w), dtype=np.int64), np.zeros((P, w)), np.zeros((P, w), dtype=bool)
        at = slice(None) if e.all() else e
        for j in range(w):
            C[at, j], V[at, j] = cols[j], vals[j]
        has[at] = True
        return C, V, has

    def _fold_rows(self, cols: np.ndarray, vals: np.ndarray, has: np.ndarray, const: np.ndarray):
        """:meth:`_fold_triplets` of entries given per point (row): ``cols``, ``vals``, ``has`` of
        shape (P, w), each row's columns increasing and distinct, so that the rows in order are
        the CSR layout; the fixed unknowns' part moves into ``const``, summed per row in the
        order of the entries."""
        fx = has & self._is_fixed[cols]
        if fx.any():
            part = np.where(fx, vals * self.fixed[cols], 0.0)
            total = np.zeros(len(const))
            for j in range(part.shape[1]):
                total += part[:, j]
            const = const + total
        v = vals * self.col_scale[cols]
        keep = has & ~fx & (v != 0)
        indptr = np.zeros(len(const) + 1, dtype=np.int32)
        np.cumsum(keep.sum(axis=1), out=indptr[1:])
        return csr(v[keep], cols[keep].astype(np.int32), indptr, (len(const), self.nx)), const

    def slope_map(self, seg: np.ndarray, tau: np.ndarray):
        """Affine map ``k' = dk/du = D x + dc`` at points ``(seg, tau)`` (for jerk, eq. of
        ``qdddot``): ``(k_{i+1} - k_i) / h_i`` in an EXP cell of ``"continuous"``, 0 in one of
        ``"discontinuous"`` (``k`` is constant there), ``-beta / dist^2`` in a ramp."""
        P = len(seg)
        h = self.h[seg]
        kind = self.kind[seg]
        dc = np.zeros(P)
        e = np.flatnonzero(kind == EXP)
        r = kind != EXP
        dist = np.where(kind[r] == RAMP_START, tau[r], h[r] - tau[r])
        dc[r] = -self.beta / dist**2
        if not (self.continuous and e.size):
            return empty_csr((P, self.nx)), dc
        s = seg[e]
        return self._fold_triplets([e, e], [self.ik(s), self.ik(s + 1)], [-1.0 / h[e], 1.0 / h[e]], P, dc)

    def _fold_triplets(self, r_, c_, v_, P: int, const: np.ndarray):
        """The sparse matrix given by triplets (lists of arrays), its columns scaled to ``x``
        and the fixed unknowns' part moved into ``const``, in one CSR construction."""
        if not r_:
            return empty_csr((P, self.nx)), const
        r, c = np.concatenate(r_), np.concatenate(c_)
        v = np.concatenate(v_).astype(float)
        fixed = ~np.isnan(self.fixed)
        fx = fixed[c]
        if fx.any():
            const = const + np.bincount(r[fx], weights=v[fx] * self.fixed[c[fx]], minlength=P)
        keep = ~fx
        return _csr_from_triplets(r[keep], c[keep], v[keep] * self.col_scale[c[keep]], (P, self.nx)), const

    def _equalities(self, sd0: float, sdd0: float, sdf: float, sddf: float):
        """Linear equalities in ``(l, k)``: trapezoid rule, ramp joins and boundary states.

        - continuity and node consistency of ``l`` (trapezoid rule, from eq. 22),
        - ``k`` at a ramp's inner end equals the ramp's ``k`` (acceleration continuity),
        - ``l = log udot`` and ``k = uddot / udot^2`` at moving ends (eqs. 5, 6, 21, C_aeq).
        """
        N, h = self.N, self.h
        r, c, v, b = [], [], [], []

        def add(cols, vals, rhs):
            """Append rows; ``cols``/``vals`` are lists of equal-length column/value arrays."""
            n = len(np.atleast_1d(rhs))
            first = len(b)
            for cc, vv in zip(cols, vals):
                r.append(first + np.arange(n))
                c.append(np.broadcast_to(cc, n))
                v.append(np.broadcast_to(vv, n))
            b.extend(np.broadcast_to(rhs, n))

        if self.continuous:
            i = np.flatnonzero(self.kind == EXP)
            add([self.il(i + 1), self.il(i), self.ik(i), self.ik(i + 1)],
                [1.0, -1.0, -h[i] / 2, -h[i] / 2], np.zeros(len(i)))
        ends = ((0, RAMP_START, 1, sd0, sdd0, 1.0), (N - 1, RAMP_END, N - 1, sdf, sddf, -1.0))
        for seg, ramp_kind, inner, sd, sdd, sign in ends:
            outer = 0 if ramp_kind == RAMP_START else N
            if self.kind[seg] == ramp_kind:
                add([self.il(outer)], [1.0], 0.0)  # unused
                if self.continuous:
                    add([self.ik(outer)], [1.0], 0.0)
                    add([self.ik(inner)], [1.0], sign * self.beta / h[seg])
            else:
                add([self.il(outer)], [1.0], float(np.log(sd)))
                if self.continuous:
                    add([self.ik(outer)], [1.0], sdd / sd**2)
                else:
                    lo, hi = (0, 1) if ramp_kind == RAMP_START else (N - 1, N)
                    add([self.il(hi), self.il(lo)], [1 / h[seg], -1 / h[seg]], sdd / sd**2)
        A = sp.csr_matrix((np.concatenate(v), (np.concatenate(r), np.concatenate(c))),
                          shape=(len(b), self.nx))
        return A, np.array(b, dtype=float)

    def equalities(self):
        """``A x = b`` in the unknowns ``x`` (see :meth:`_equalities`)."""
        return (self.A @ sp.diags(self.col_scale)).tocsr(), self.b

    def time_quadrature(self, order: int = 8):
        """``(L, lc, w)`` with traversal time ``T(x) = sum w exp(-(L x + lc))``.

        Gauss-Legendre on EXP segments; a ramp contributes its closed-form time
        ``h exp(-l_a) / (1 - beta)`` as one term.
        """
        gx, gw = _gauss_legendre(order)
        ex = np.flatnonzero(self.kind == EXP)
        seg = np.repeat(ex, order)
        tau = (self.h[ex][:, None] * gx).ravel()
        w = (self.h[ex][:, None] * gw).ravel()
        L, lc, _, _ = self.maps(seg, tau)
        ramps = np.flatnonzero(self.kind != EXP)
        if ramps.size:
            Lr, lr = self._fold_triplets([np.arange(ramps.size)], [self.anchor(ramps)], [np.ones(ramps.size)],
                                         ramps.size, np.zeros(ramps.size))
            L = sp.vstack([L, Lr]).tocsr()
            lc = np.r_[lc, lr]
            w = np.r_[w, self.h[ramps] / (1 - self.beta)]
        return L, lc, w

    @functools.cached_property
    def _profile_index(self):
        """What :meth:`profile` takes from the grid alone: the fixed unknowns (mask), each
        segment's ``l`` anchor and ``k`` unknowns at its ends, and the ramps (mask, or None)."""
        seg = np.arange(self.N)
        ramp = self.kind != EXP
        return (~np.isnan(self.fixed), self.anchor(seg), self.ik(seg), self.ik(seg + 1), ramp if ramp.any() else None)

    def profile(self, x: np.ndarray) -> ExponentialProfile:
        """The time law described by unknowns ``x``."""
        fixed, anchor, k_start, k_end, ramp = self._profile_index
        x = np.where(fixed, self.fixed, x * self.col_scale)  # (l, k) at the nodes
        la = x[anchor]
        if self.continuous:
            ka, kb = x[k_start], x[k_end]
        else:
            ka = kb = (x[1:] - x[:-1]) / self.h
        if ramp is not None:
            ka = np.where(ramp, 0.0, ka)
            kb = np.where(ramp, 0.0, kb)
        return ExponentialProfile(self.u, self.kind, la, ka, kb, self.beta, self.h)
