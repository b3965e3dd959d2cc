"""The QP's rows: sample points with their affine maps, and linear rows on them.

The SCP's unknowns ``x`` enter every limit through ``l = log udot``, ``k =
uddot / udot^2`` and ``k' = dk/du`` at sample points, each affine in ``x``
(:meth:`jointtime.scaling.Parametrization.maps`).  :class:`Points` holds those
maps at the points, :class:`Rows` linear rows ``(alpha L_p + beta K_p + gamma D_p)
x <= h`` stored by point and coefficients; the per-order builders in
:mod:`jointtime.constraints` emit them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

try:  # the kernels behind scipy's ``csr_matrix @ vector``, ``tocsc`` and ``tocoo``
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
    from scipy.sparse._sparsetools import csr_tocsc as _csr_tocsc
    from scipy.sparse._sparsetools import expandptr as _expandptr  # (each CSR entry's row)
except ImportError:  # pragma: no cover - another scipy layout: its methods serve
    _csr_matvec = _csr_tocsc = _expandptr = None


def _assembled(cls, data: np.ndarray, indices: np.ndarray, indptr: np.ndarray, shape) -> sp.spmatrix:
    """A scipy ``cls`` (``csr_matrix`` or ``csc_matrix``) holding the given arrays as they are.

    scipy's constructor checks and converts its arguments (index types from the indices'
    largest entry, array copies, the format): on the SCP's matrices of a few hundred rows, as
    much work as the arithmetic that builds them.  Every matrix built here comes from arrays
    the callers assemble in a valid layout (float64 data, index and pointer arrays of one
    integer type, the SCP's own int32), so the instance is filled in directly.  Where this
    scipy's matrices do not work so (:data:`_DIRECT`), the constructor builds them.
    """
    if not _DIRECT:
        return cls((data, indices, indptr), shape=shape)
    M = cls.__new__(cls)
    M.__dict__.update(_BLANK[cls])
    M.data, M.indices, M.indptr, M._shape = data, indices, indptr, (int(shape[0]), int(shape[1]))
    return M


def csr(data: np.ndarray, indices: np.ndarray, indptr: np.ndarray, shape) -> sp.csr_matrix:
    """``csr_matrix((data, indices, indptr), shape=shape)`` (see :func:`_assembled`)."""
    return _assembled(sp.csr_matrix, data, indices, indptr, shape)


def csc(data: np.ndarray, indices: np.ndarray, indptr: np.ndarray, shape) -> sp.csc_matrix:
    """``csc_matrix((data, indices, indptr), shape=shape)`` (see :func:`_assembled`)."""
    return _assembled(sp.csc_matrix, data, indices, indptr, shape)


def empty_csr(shape) -> sp.csr_matrix:
    """The all-zero CSR matrix of ``shape``."""
    return csr(np.zeros(0), np.zeros(0, np.int32), np.zeros(int(shape[0]) + 1, np.int32), shape)


def to_csc(M: sp.csr_matrix) -> sp.csc_matrix:
    """``M.tocsc()`` of a CSR matrix with int32 indices, by scipy's own kernel (sorted indices)."""
    if not _DIRECT or _csr_tocsc is None or type(M) is not sp.csr_matrix or M.indices.dtype != np.int32 \
            or M.indptr.dtype != np.int32 or M.data.dtype != np.float64:
        return M.tocsc()
    m, n = M.shape
    nnz = int(M.indptr[-1])
    indptr, indices, data = np.empty(n + 1, np.int32), np.empty(nnz, np.int32), np.empty(nnz)
    _csr_tocsc(m, n, M.indptr, M.indices, M.data, indptr, indices, data)
    return csc(data, indices, indptr, M.shape)


def _direct_works() -> bool:
    """Whether :func:`_assembled`'s instances behave as the constructor's in this scipy."""
    try:
        data, indices, indptr = np.array([1.0, 2.0, 3.0]), np.array([1, 0, 2], np.int32), np.array([0, 1, 3], np.int32)
        for cls, shape in ((sp.csr_matrix, (2, 3)), (sp.csc_matrix, (3, 2))):
            M = cls.__new__(cls)
            M.__dict__.update(_BLANK[cls])
            M.data, M.indices, M.indptr, M._shape = data, indices, indptr, shape
            ref = cls((data, indices, indptr), shape=shape)
            x = np.arange(1.0, shape[1] + 1)
            if M.shape != ref.shape or M.format != ref.format or not np.array_equal(M.toarray(), ref.toarray()) \
                    or not np.array_equal(M @ x, ref @ x) or not np.array_equal(M.T.toarray(), ref.T.toarray()):
                return False
        return True
    except (AttributeError, TypeError, ValueError):  # pragma: no cover - another scipy layout
        return False


try:  # the attributes scipy's constructor sets besides the arrays and the shape (maxprint),
    # without the cached facts about an empty matrix's indices (sorted, canonical), which
    # scipy must find out for the matrices filled in
    _BLANK = {cls: {k: v for k, v in cls((1, 1)).__dict__.items()
                    if k not in ("data", "indices", "indptr", "_shape") and not k.startswith("_has")}
              for cls in (sp.csr_matrix, sp.csc_matrix)}
    _DIRECT = _direct_works()
except (AttributeError, TypeError, ValueError):  # pragma: no cover - another scipy layout
    _BLANK, _DIRECT = {}, False


def matvec(M: sp.csr_matrix, x: np.ndarray) -> np.ndarray:
    """``M @ x`` for a CSR matrix ``M`` and a float vector ``x``, bit for bit.

    The SCP multiplies its maps ``L``, ``K``, ``D`` and the time quadrature by the
    unknowns at every step, on matrices of a few hundred rows, where scipy's operator
    dispatch (format, shape and index-type checks, the result's type) costs more than
    the product; this calls the same kernel directly.
    """
    if _csr_matvec is None or type(M) is not sp.csr_matrix or M.data.dtype != np.float64 \
            or M.indptr.dtype != M.indices.dtype:
        return M @ x
    x = np.ascontiguousarray(x, dtype=np.float64)
    if x.shape != (M.shape[1],):
        return M @ x
    y = np.zeros(M.shape[0])
    _csr_matvec(M.shape[0], M.shape[1], M.indptr, M.indices, M.data, x, y)
    return y


def _empty_rows(M: sp.csr_matrix) -> np.ndarray:
    """Which rows of the CSR matrix ``M`` hold no entry."""
    return M.indptr[1:] == M.indptr[:-1]


def _row_sums(a: np.ndarray) -> np.ndarray:
    """``a.sum(axis=1)`` of a (P, w) array, bit for bit: below eight columns numpy adds a row's
    entries one by one from the left (pairwise from eight on), and so does this, a column at a
    time, without numpy's per-row cost (``tests/test_fast_sp5rows.py`` checks it against numpy's)."""
    if not 1 < a.shape[1] < 8:
        return a.sum(axis=1)
    out = a[:, 0] + a[:, 1]
    for j in range(2, a.shape[1]):
        out += a[:, j]
    return out


def _read_only(x: np.ndarray) -> np.ndarray:
    x.flags.writeable = False
    return x


def _stack_rows(a: sp.csr_matrix, b: sp.csr_matrix) -> sp.csr_matrix:
    """``vstack([a, b])`` of two CSR matrices from their arrays (cheaper than scipy's vstack)."""
    n, m = a.indptr[-1], b.indptr[-1]
    return csr(np.concatenate((a.data[:n], b.data[:m])), np.concatenate((a.indices[:n], b.indices[:m])),
               np.concatenate((a.indptr, b.indptr[1:] + n)), (a.shape[0] + b.shape[0], a.shape[1]))


@dataclass(frozen=True)
class Points:
    """Sample points along the path where the rows are imposed.

    ``seg``/``tau`` locate each point (segment index, offset into it), ``u`` is
    its path parameter; ``L, lc, K, kc`` are the affine maps ``l = L x + lc``,
    ``k = K x + kc``, ``D, dc`` that of ``k' = dk/du``.  ``coeffs[i]`` are limit
    ``i``'s coefficients there.
    ``l_cap`` is the log of a speed the motion cannot exceed at the point (the
    order-1 limits and the reachable speed), finite everywhere.  ``margin``
    (<= 1) multiplies every shifted bound at a point: the refinement lowers it
    in cells whose limits are exceeded between the points.  ``pinned``: ``k``
    is known there (its row of ``K`` is empty: inside a rest ramp, at a moving
    boundary node), so the order-2 rows can be linearised exactly.
    """

    seg: np.ndarray
    tau: np.ndarray
    u: np.ndarray
    L: sp.csr_matrix
    lc: np.ndarray
    K: sp.csr_matrix
    kc: np.ndarray
    D: sp.csr_matrix  # k' = dk/du = D x + dc (order 3 only)
    dc: np.ndarray
    coeffs: tuple
    l_cap: np.ndarray
    margin: np.ndarray
    _pattern: "RowPattern | None" = field(default=None, repr=False, compare=False)

    def __len__(self) -> int:
        return len(self.u)

    # (computed once per set of points, read at every iterate: read-only)
    @cached_property
    def pinned(self) -> np.ndarray:
        return _read_only(_empty_rows(self.K))

    @cached_property
    def pinned_slope(self) -> np.ndarray:
        """``k`` and ``k'`` both known (inside a rest ramp): order-3 rows are exact there."""
        return _read_only(self.pinned & _empty_rows(self.D))

    @cached_property
    def free(self) -> np.ndarray:
        """Points whose ``l`` or ``k`` depends on the unknowns (rows elsewhere are constants)."""
        return _read_only(~(_empty_rows(self.L) & self.pinned))

    @cached_property
    def pattern(self) -> "RowPattern":
        """Each point's columns in ``L``, ``K`` or ``D``, padded to a common width, with the
        three maps' values on them (what :meth:`Rows.matrix` and :meth:`Rows.redundant` read);
        the one given to :meth:`at` or carried over by :meth:`extended`, if any."""
        return self._pattern if self._pattern is not None else _union_pattern(self.L, self.K, self.D)

    @cached_property
    def norms(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(|L_p|_1, |K_p|_1, |D_p|_1)`` per point: the row norms of :meth:`Rows.redundant`."""
        pat = self.pattern
        return tuple(_row_sums(np.abs(v)) for v in (pat.Lv, pat.Kv, pat.Dv))

    def extended(self, seg, tau, u, maps: "SampleMaps", coeffs, l_cap, margin) -> "Points":
        """These points followed by new ones: ``maps``, ``coeffs`` and ``l_cap`` are the new
        points' only, ``seg``, ``tau``, ``u`` and ``margin`` all points'.  A :attr:`pattern`
        already built is carried over with the new points' appended, not rebuilt."""
        L, K, D = (_stack_rows(a, b) for a, b in ((self.L, maps.L), (self.K, maps.K), (self.D, maps.D)))
        lc, kc, dc, l_cap = (np.concatenate(p) for p in ((self.lc, maps.lc), (self.kc, maps.kc),
                                                         (self.dc, maps.dc), (self.l_cap, l_cap)))
        coeffs = tuple(type(a).concat([a, b]) for a, b in zip(self.coeffs, coeffs))
        pattern = self.pattern.extended(maps.pattern()) if self.has_pattern else None
        return Points(seg, tau, u, L, lc, K, kc, D, dc, coeffs, l_cap, margin, _pattern=pattern)

    @classmethod
    def at(cls, seg, tau, u, maps: "SampleMaps", coeffs, l_cap, margin, pattern: "RowPattern | None" = None) -> "Points":
        """Points ``(seg, tau)`` at path parameters ``u`` with their maps and limit coefficients;
        ``pattern``: :meth:`SampleMaps.pattern` of ``maps``, if known (built on first use otherwise)."""
        return cls(seg, tau, u, maps.L, maps.lc, maps.K, maps.kc, maps.D, maps.dc, tuple(coeffs), l_cap, margin,
                   _pattern=pattern)

    @property
    def has_pattern(self) -> bool:
        """:attr:`pattern` has been built (a cached property)."""
        return "pattern" in self.__dict__


class SampleMaps(NamedTuple):
    """The affine maps from the unknowns ``x`` at sample points: ``l = L x + lc``,
    ``k = K x + kc``, ``k' = D x + dc`` (``D`` empty without order-3 limits)."""

    L: sp.csr_matrix
    lc: np.ndarray
    K: sp.csr_matrix
    kc: np.ndarray
    D: sp.csr_matrix
    dc: np.ndarray

    def pattern(self) -> "RowPattern":
        """The :class:`RowPattern` the rows at these points are built on."""
        return _union_pattern(self.L, self.K, self.D)


class RowPattern(NamedTuple):
    """The sparsity pattern the rows at a set of points are built on.

    ``cols`` (P, w): each point's columns in any of ``L``, ``K``, ``D``, padded with
    zeros to the widest point; ``Lv``, ``Kv``, ``Dv`` (P, w): each map's values on
    those columns (0 where a map has no entry); ``nnz`` (P,): each point's columns.
    """

    cols: np.ndarray
    Lv: np.ndarray
    Kv: np.ndarray
    Dv: np.ndarray
    nnz: np.ndarray

    def extended(self, new: "RowPattern") -> "RowPattern":
        """This pattern followed by ``new`` (the points appended), padded to the wider width."""
        n, w = len(self.nnz), max(self.cols.shape[1], new.cols.shape[1])
        merged = []
        for a, b in zip(self[:-1], new[:-1]):
            out = np.zeros((n + len(b), w), a.dtype)
            out[:n, :a.shape[1]], out[n:, :b.shape[1]] = a, b
            merged.append(out)
        return RowPattern(*merged, np.concatenate((self.nnz, new.nnz)))


def sorted_unique(a: np.ndarray, return_inverse: bool = False):
    """``np.unique`` of an integer array by sorting.

    numpy 2's ``unique`` hashes integer arrays, far slower than a sort for the
    ~10^6 keys of a 10,000-waypoint path (``docs/decisions.md``, "Sorting, not hashing").
    """
    order = np.argsort(a, kind="stable")
    s = a[order]
    first = np.concatenate(([True], s[1:] != s[:-1])) if len(s) else np.zeros(0, bool)
    uniq = s[first]
    if not return_inverse:
        return uniq
    inv = np.empty(len(a), dtype=np.int64)
    inv[order] = np.cumsum(first) - 1
    return uniq, inv


def _union_pattern(L: sp.csr_matrix, K: sp.csr_matrix, D: sp.csr_matrix) -> RowPattern:
    """:class:`RowPattern` of the maps ``L, K, D``, without sparse fancy indexing.

    Each entry of each matrix is keyed by ``row * ncols + col``; the union of
    the keys, sorted, is the common pattern, and each matrix's values land on it
    by a search in the sorted keys (linear in the entries, whatever the size).
    The entries' rows come from scipy's own CSR-to-COO kernel where it is found.
    """
    P, nx = L.shape
    mats = []
    for M in (L, K, D):
        M = M.tocsr()
        M.sum_duplicates()  # also sorts the indices
        mats.append(M)
    counts = [int(M.indptr[-1]) for M in mats]
    rows = np.empty(sum(counts), np.int32 if _expandptr is not None else np.int64)
    at = 0
    for M, n in zip(mats, counts):
        if n:
            if _expandptr is not None and M.indptr.dtype == np.int32:
                _expandptr(P, M.indptr, rows[at:at + n])
            else:
                rows[at:at + n] = np.repeat(np.arange(P), np.diff(M.indptr))
        at += n
    keys = rows.astype(np.int64)
    keys *= nx
    keys += np.concatenate([M.indices for M in mats])
    s = np.sort(keys)
    first = np.empty(len(s), bool)
    first[:1] = True
    np.not_equal(s[1:], s[:-1], out=first[1:])
    uniq = s[first]
    urow = uniq // nx
    nnz = np.bincount(urow, minlength=P)
    w = max(int(nnz.max(initial=0)), 1)
    # each union entry's place in the (P, w) arrays: its row's start, plus its rank in the row
    place = np.arange(0, P * w, w)
    place -= np.cumsum(nnz)
    place += nnz
    place = place.take(urow)
    place += np.arange(len(uniq))
    cols = np.zeros((P, w), dtype=np.int32)  # (CSR indices as scipy keeps them: no conversion per matrix)
    cols.ravel()[place] = uniq - urow * nx
    at_entry = place.take(np.searchsorted(uniq, keys))
    vals = np.zeros((3, P, w))
    flat = vals.reshape(3, P * w)
    at = 0
    for m, (M, n) in enumerate(zip(mats, counts)):
        flat[m][at_entry[at:at + n]] = M.data
        at += n
    return RowPattern(cols, vals[0], vals[1], vals[2], nnz)


def _row_blocks(n: int, block: int = 1 << 16):
    """Slices of ``block`` rows: per-row passes over the millions of rows of a refined
    long path keep their temporaries small and reused by the allocator, instead of
    allocating arrays of the whole row count at every pass."""
    return (slice(i, min(i + block, n)) for i in range(0, n, block))


#: ``Rows`` fields as :meth:`Rows.concat` stores them: name, dtype (None: float64 as built) and,
#: for the optional ones, what a part without the field contributes.
_ROW_FIELDS = (("point", np.int32, None), ("alpha", np.float32, None), ("beta", None, None),
               ("h", None, None), ("score", np.float32, None), ("gamma", np.float64, 0.0), ("shape", bool, False))


@dataclass
class Rows:
    """Linear rows ``(alpha L_p + beta K_p + gamma D_p) x <= h`` on sample points ``p``.

    Every row is a combination of the affine maps of ``l`` and ``k`` at one
    point, so rows are stored by their point and two coefficients;
    :meth:`matrix` builds the sparse matrix of any subset.  ``score`` is each
    row's value at the current iterate relative to its bound (the SCP keeps
    rows far from their bound out of the QP while they stay satisfied).  Not
    frozen: :meth:`concat` empties the parts it is handed, field by field.
    """

    point: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    h: np.ndarray
    score: np.ndarray
    gamma: np.ndarray | None = None  # coefficient on k' = dk/du (order 3); None: zeros
    # rows of a shape the SCP imposes, not of a limit (scp.rows.leave_like_rest_rows): the limit
    # ratios at their points say nothing about them; None: no such row
    shape: np.ndarray | None = None

    @staticmethod
    def concat(parts: list["Rows"]) -> "Rows":
        """One set of rows, in compact types: a refined long path has millions of rows,
        held while the next iterate's are built.  ``point`` fits int32,
        ``alpha`` (the power of ``udot``: 0 to 3) is exact in float32, ``score`` is only
        compared with thresholds (float32); ``gamma`` and ``shape`` stay None unless a part
        has them.

        ``parts`` is handed over: it is emptied field by field as the copy proceeds, so
        that the copy costs one field's memory on top of the parts instead of all fields.
        Callers keep no other reference to the parts."""
        sizes = [len(r) for r in parts]
        out = {}
        with np.errstate(over="ignore"):  # (a score beyond float32's range is inf: as far out)
            for f, dtype, fill in _ROW_FIELDS:
                arrays = [getattr(r, f) for r in parts]
                if fill is None or any(x is not None for x in arrays):
                    out[f] = np.concatenate([np.full(n, fill, dtype) if x is None else x
                                             for x, n in zip(arrays, sizes)], dtype=dtype, casting="same_kind")
                del arrays
                for r in parts:  # (handed over: nobody else sees them)
                    setattr(r, f, None)
        parts.clear()
        return Rows(**out)

    def __len__(self) -> int:
        return len(self.h)

    def values(self, pts: Points, x: np.ndarray) -> np.ndarray:
        """``G x`` for every row (without building ``G``)."""
        Lx, Kx = matvec(pts.L, x), matvec(pts.K, x)
        Dx = None if self.gamma is None else matvec(pts.D, x)
        v = np.empty(len(self))
        for r in _row_blocks(len(self)):
            p = self.point[r]
            out = v[r]
            np.multiply(self.alpha[r], Lx.take(p), out=out)
            out += self.beta[r] * Kx.take(p)
            if Dx is not None:
                out += self.gamma[r] * Dx.take(p)
        return v

    def redundant(self, pts: Points, reach: float = 1e6) -> np.ndarray:
        """Rows no unknown vector with entries below ``reach`` can break.

        A row linearised far from where it binds (the other sign of a joint's
        acceleration, at a speed far below the cap) can read ``1e-12 x <= 1e4``;
        such rows cost the QP its conditioning and nothing else.
        """
        nl, nk, nd = pts.norms
        out = np.empty(len(self), bool)
        for r in _row_blocks(len(self)):
            p = self.point[r]
            norm = np.abs(self.alpha[r]) * nl.take(p) + np.abs(self.beta[r]) * nk.take(p)
            if self.gamma is not None:
                norm += np.abs(self.gamma[r]) * nd.take(p)
            with np.errstate(invalid="ignore"):
                np.greater(self.h[r], reach * norm, out=out[r])
        return out

    def matrix(self, pts: Points, select: np.ndarray, nx: int) -> sp.csr_matrix:
        """CSR matrix of the rows ``select`` (index or boolean mask)."""
        cols, Lv, Kv, Dv, nnz = pts.pattern
        p = self.point[select]
        # (``take``, not fancy indexing: docs/decisions.md, "The working set's gathers by `take`")
        data = self.alpha[select][:, None] * Lv.take(p, axis=0) + self.beta[select][:, None] * Kv.take(p, axis=0)
        if self.gamma is not None:
            data += self.gamma[select][:, None] * Dv.take(p, axis=0)
        nnz_p = nnz.take(p)
        valid = np.arange(cols.shape[1])[None, :] < nnz_p[:, None]
        indptr = np.concatenate(([0], np.cumsum(nnz_p))).astype(np.int32)
        return csr(data[valid], cols.take(p, axis=0)[valid], indptr, (len(p), nx))
