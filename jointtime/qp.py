"""The one module that talks to the QP solver (PIQP).

Problem form: ``min 0.5 x'Px + c'x  s.t.  A x = b,  G x <= h``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import piqp
import scipy.sparse as sp

from .rows import csr, to_csc

try:  # scipy's kernel that multiplies each row of a CSR matrix by its own factor, in place
    from scipy.sparse._sparsetools import csr_scale_rows as _csr_scale_rows
except ImportError:  # pragma: no cover - another scipy layout: numpy's product serves
    _csr_scale_rows = None


SOLVED = "PIQP_SOLVED"


@dataclass(frozen=True)
class QPResult:
    x: np.ndarray
    status: str
    iterations: int
    setup_time: float  # [s] building the solver's data (factorisation pattern, scaling)
    solve_time: float  # [s] PIQP's own solve


class QPSolver:
    """Solves a sequence of QPs; reuses PIQP's set-up when the sparsity pattern repeats."""

    def __init__(self, eps_abs: float = 1e-9, eps_rel: float = 1e-10, max_iter: int = 250):
        self._settings = dict(eps_abs=eps_abs, eps_rel=eps_rel, max_iter=max_iter)
        self._solver = None
        self._pattern = None
        self._equalities = None  # (A, b) as given, and as normalised (the SCP passes the same ones)

    def _new_solver(self):
        s = piqp.SparseSolver()
        for k, v in self._settings.items():
            setattr(s.settings, k, v)
        s.settings.verbose = False
        # The SCP's QPs have several times more inequality rows than unknowns (a 100-node
        # grid: 202 unknowns, 104 equalities, ~800 rows; 10^4 waypoints: 40,000, 20,000 and
        # ~160,000), and each row touches the unknowns of one or two neighbouring cells.
        # PIQP's default factorises the whole KKT system, rows included; condensing the
        # inequalities into P + G' W G (banded like P) factorises one of unknowns and
        # equalities only, in as many PIQP iterations, to the same solution within its
        # tolerances (docs/decisions.md, "Condensed KKT systems").
        s.settings.kkt_solver = piqp.KKTSolver.sparse_ldlt_ineq_cond
        return s

    @staticmethod
    def _signature(*mats):
        return tuple((m.shape, m.indptr.tobytes(), m.indices.tobytes()) for m in mats)

    @staticmethod
    def _upper(P: sp.csc_matrix) -> bool:
        """Whether the CSC matrix ``P`` holds its upper triangle only (PIQP reads that part)."""
        col = np.repeat(np.arange(P.shape[1]), np.diff(P.indptr))
        return bool((P.indices <= col).all())

    @staticmethod
    def _normalise_rows(M, rhs):
        """Rows scaled to unit max-norm (the same set, better conditioned).

        Rows linearised far from their tangent point can carry coefficients of
        1e12 next to rows of order one; PIQP's own equilibration does not undo
        that within its iteration budget.
        """
        M = M if sp.isspmatrix_csr(M) else sp.csr_matrix(M)
        if M.shape[0] == 0:
            return M, rhs
        # row maxima straight from the CSR arrays (scipy's max(axis=1) and a diagonal
        # product cost more than the QP's own set-up at 100 grid nodes)
        start, end = M.indptr[:-1], M.indptr[1:]
        has = end > start
        if has.all():  # (the SCP's rows: every one has an unknown)
            norm = np.maximum.reduceat(np.abs(M.data), start)
        else:
            norm = np.zeros(M.shape[0])
            if has.any():
                norm[has] = np.maximum.reduceat(np.abs(M.data), start[has])
        norm[norm == 0] = 1.0
        if _csr_scale_rows is not None and M.data.dtype == np.float64 and M.indptr.dtype == M.indices.dtype:
            data = M.data.copy()  # (each entry times its row's 1 / norm, in place)
            _csr_scale_rows(M.shape[0], M.shape[1], M.indptr, M.indices, data, 1.0 / norm)
        else:
            data = M.data * np.repeat(1.0 / norm, end - start)
        M = csr(data, M.indices, M.indptr, M.shape)
        return M, rhs / norm

    def solve(self, P, c, A, b, G, h) -> QPResult:
        P = P if sp.isspmatrix_csc(P) else sp.csc_matrix(P)
        if not self._upper(P):
            P = sp.triu(P, format="csc")
        if self._equalities is not None and self._equalities[0] is A and self._equalities[1] is b:
            A, b = self._equalities[2:]
        else:
            A_in, b_in = A, b
            A, b = self._normalise_rows(A, np.asarray(b, dtype=float))
            A = to_csc(A)
            A.sort_indices()
            self._equalities = (A_in, b_in, A, b)
        G, h = self._normalise_rows(G, np.asarray(h, dtype=float))
        G = to_csc(G)
        for m in (P, G):
            m.sort_indices()
        sig = self._signature(P, A, G)
        t0 = time.perf_counter()
        if self._solver is not None and sig == self._pattern:
            self._solver.update(P=P, c=c, A=A, b=b, G=G, h_u=h)
        else:
            self._solver = self._new_solver()
            self._solver.setup(P, c, A, b, G, None, h)
            self._pattern = sig
        t1 = time.perf_counter()
        status = self._solver.solve()
        t2 = time.perf_counter()
        result = self._solver.result
        x = np.array(result.x, dtype=float)
        name = status.name
        if status == piqp.PIQP_SOLVED and not np.isfinite(x).all():
            name = "PIQP_NUMERICS"
        return QPResult(x, name, int(result.info.iter), t1 - t0, t2 - t1)

    @property
    def size(self) -> str:
        return "no QP set up" if self._pattern is None else (
            f"{self._pattern[0][0][0]} variables, {self._pattern[1][0][0]} equalities, "
            f"{self._pattern[2][0][0]} inequalities")
