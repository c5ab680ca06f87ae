"""The matrix of one implicit step, M/dt - J, factorised for repeated solves.

The finite-volume Jacobian couples each cell to its two neighbours (a band
once the unknowns are ordered cell by cell) and, through the bed
conductivity, the bed's energy rows to the few cells around each interface
(a handful of columns reaching far from the diagonal). :class:`StepMatrix`
factorises the band by LAPACK's banded LU (``gbtrf``, partial pivoting) and
eliminates the unknowns of the far columns by their Schur complement (a
bordered band: one extra banded solve per far column). For a few hundred cells this is several times
cheaper than a general sparse LU, whose set-up dominates at that size. A
matrix with more far columns than :data:`MAX_FAR_COLUMNS`, a singular band
or a Schur complement with a tiny pivot falls back to SuperLU
(``splu``), and so does every solve whose residual is not small
(componentwise, :data:`SOLVE_RTOL`): the banded path is a faster way to the same solution,
never a different one.

Both paths equilibrate the matrix by rows and then by columns first.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.linalg import lu_factor, lu_solve
from scipy.linalg.lapack import dgbtrf, dgbtrs
from scipy.sparse.linalg import splu

__all__ = ["StepMatrix", "MAX_FAR_COLUMNS", "SOLVE_RTOL"]

#: Columns with entries beyond the band that the low-rank correction takes (more: SuperLU).
MAX_FAR_COLUMNS = 40
#: A banded solve is kept when |A x - r| <= SOLVE_RTOL (|A| |x| + |r|) in every row; else SuperLU's.
SOLVE_RTOL = 1e-12
_RCOND_MIN = 1e-12            # smallest pivot of the Schur complement, relative to the largest


_ORDERS: dict = {}


def _orders(N: int, blocks: int):
    """The cell-by-cell order: new index q = cell * blocks + var <-> old index var * n + cell."""
    key = (N, blocks)
    if key not in _ORDERS:
        n = N // blocks
        old = (np.arange(blocks)[None, :] * n + np.arange(n)[:, None]).ravel()
        new = np.empty(N, dtype=int)
        new[old] = np.arange(N)
        if len(_ORDERS) > 64:
            _ORDERS.clear()
        _ORDERS[key] = (old, new)
    return _ORDERS[key]


class StepMatrix:
    """LU factors of (M/dt - J), equilibrated by rows and columns, for repeated solves.

    Parameters
    ----------
    J : sparse matrix
        The Jacobian dR/dx (N x N).
    mass : ndarray (N)
        The diagonal mass M.
    dt : float
        The step (``inf``: the Newton matrix -J).
    blocks : int
        Unknowns per cell (the state is ``[var 0 of every cell, var 1 ..., ...]``):
        the band is that of the cell-by-cell ordering.

    Attributes
    ----------
    banded : bool
        Whether the banded factorisation is used (False: SuperLU).
    """

    def __init__(self, J, mass, dt, blocks: int = 1):
        N = J.shape[0]
        A = J.tocsc(copy=True)
        A.sum_duplicates()
        A.data *= -1.0
        if np.isfinite(dt):
            counts = np.diff(A.indptr)
            diag = np.flatnonzero(A.indices == np.repeat(np.arange(N), counts))
            if diag.size == N:                       # the diagonal is in the pattern
                A.data[diag] += mass / dt
            else:
                A = (A + sp.diags(mass / dt, format="csc")).tocsc()
                A.sum_duplicates()
        absd = np.abs(A.data)
        rmax = np.zeros(N)
        np.maximum.at(rmax, A.indices, absd)
        self.rs = 1.0 / np.maximum(rmax, 1e-300)
        A.data *= self.rs[A.indices]
        counts = np.diff(A.indptr)
        cmax = np.zeros(N)
        nz = counts > 0
        cmax[nz] = np.maximum.reduceat(np.abs(A.data), A.indptr[:-1][nz])
        self.cs = 1.0 / np.maximum(cmax, 1e-300)
        A.data *= np.repeat(self.cs, counts)
        self.A = A
        self._lu = None
        self._absA = None
        self.banded = N > 0 and self._factor_banded(A, max(int(blocks), 1))
        if not self.banded:
            self._superlu()

    # ------------------------------------------------------------------ factorisations
    def _superlu(self):
        if self._lu is None:
            self._lu = splu(self.A, permc_spec="COLAMD", diag_pivot_thresh=0.1)
        return self._lu

    def _factor_banded(self, A, blocks: int) -> bool:
        N = A.shape[0]
        if N % blocks:
            return False
        old, new = _orders(N, blocks)
        r = new[A.indices]
        c = new[np.repeat(np.arange(N), np.diff(A.indptr))]
        v = A.data
        b = 3 * blocks - 1                           # a cell, its neighbours and one more
        far = np.unique(c[np.abs(r - c) > b])        # the columns reaching beyond the band
        if far.size > MAX_FAR_COLUMNS:
            return False
        # bordered system: the far columns' unknowns (and their rows) last, eliminated by
        # their Schur complement; the rest is a band (indices renumbered without them)
        keep = np.ones(N, dtype=bool)
        keep[far] = False
        idx = np.cumsum(keep) - 1                    # position among the kept unknowns
        in_r, in_c = keep[r], keep[c]
        bb = in_r & in_c
        Nb = N - far.size
        rb, cb = idx[r[bb]], idx[c[bb]]
        ab = np.zeros((3 * b + 1, Nb))
        ab[2 * b + rb - cb, cb] = v[bb]
        lu, piv, info = dgbtrf(ab, b, b, overwrite_ab=True)
        if info != 0:
            return False
        self._band = (lu, piv, b)
        self._new, self._old, self._keep, self._far = new, old, keep, far
        if far.size:
            pos = np.searchsorted(far, c)
            A_bf = np.zeros((Nb, far.size))
            sel = in_r & ~in_c
            A_bf[idx[r[sel]], pos[sel]] = v[sel]
            A_fb = np.zeros((far.size, Nb))
            sel = ~in_r & in_c
            A_fb[np.searchsorted(far, r[sel]), idx[c[sel]]] = v[sel]
            A_ff = np.zeros((far.size, far.size))
            sel = ~in_r & ~in_c
            A_ff[np.searchsorted(far, r[sel]), pos[sel]] = v[sel]
            Z, info = dgbtrs(lu, b, b, A_bf, piv)
            if info != 0 or not np.all(np.isfinite(Z)):
                return False
            S = lu_factor(A_ff - A_fb @ Z, check_finite=False)
            d = np.abs(np.diag(S[0]))                # pivots of the Schur complement
            if not np.all(np.isfinite(S[0])) or d.min() < _RCOND_MIN * max(d.max(), 1e-300):
                return False
            self._A_bf, self._A_fb, self._Z, self._S = A_bf, A_fb, Z, S
        return True

    # ------------------------------------------------------------------ solves
    def _solve_banded(self, r):
        lu, piv, b = self._band
        rp = r[self._old]
        r_b = rp[self._keep]
        x = np.empty_like(rp)
        if self._far.size:
            y, info = dgbtrs(lu, b, b, r_b, piv)
            if info != 0:
                return None
            x_f = lu_solve(self._S, rp[self._far] - self._A_fb @ y, check_finite=False)
            r_b = r_b - self._A_bf @ x_f
            x[self._far] = x_f
        x_b, info = dgbtrs(lu, b, b, r_b, piv)
        if info != 0:
            return None
        x[self._keep] = x_b
        return x[self._new]

    def solve(self, R):
        """x with (M/dt - J) x = R."""
        r = self.rs * np.asarray(R, dtype=float)
        if self.banded:
            x = self._solve_banded(r)
            if x is not None and np.all(np.isfinite(x)):
                # componentwise backward error |A x - r| / (|A| |x| + |r|) (Oettli-Prager)
                if self._absA is None:
                    A = self.A
                    self._absA = sp.csc_matrix((np.abs(A.data), A.indices, A.indptr), shape=A.shape)
                err = np.abs(self.A @ x - r) / (self._absA @ np.abs(x) + np.abs(r) + 1e-300)
                if not err.size or float(np.max(err)) <= SOLVE_RTOL:
                    return self.cs * x
        return self.cs * self._superlu().solve(r)
