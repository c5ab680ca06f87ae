"""The matrix of one implicit step, M/dt - J, factorised for repeated solves.

The finite-volume Jacobian couples each cell to its two neighbours (a band
once the unknowns are ordered cell by cell) and, through the bed
conductivity, the bed's energy rows to the few cells around each interface
(a handful of columns reaching far from the diagonal). :class:`StepMatrix`
factorises the band by LAPACK's banded LU (``gbtrf``, partial pivoting) and
eliminates the unknowns of the far columns by their Schur complement (a
bordered band: one extra banded solve per far column). For a few hundred
cells this costs about half of a general sparse LU, whose set-up dominates
at that size. A matrix with more far columns than :data:`MAX_FAR_COLUMNS`, a
singular band or a Schur complement with a tiny pivot falls back to SuperLU
(``splu``), and so does every solve whose componentwise backward error
exceeds :data:`SOLVE_RTOL`: the banded path is a faster way to the same
solution, never a different one.

Both paths equilibrate the matrix by rows and then by columns first.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.linalg import lu_factor, lu_solve
from scipy.linalg.lapack import dgbtrf, dgbtrs
from scipy.sparse.linalg import splu

__all__ = ["StepMatrix", "StepPattern", "MAX_FAR_COLUMNS", "SOLVE_RTOL"]

#: Columns with entries beyond the band that the bordered system takes (more: SuperLU).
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


class StepPattern:
    """The structure of a Jacobian, analysed once for the step matrices built on it.

    The canonical CSC arrays with the diagonal stored, and for the banded
    factorisation the cell-by-cell order, the band's half width, the far
    columns and where each stored entry goes (band storage, or one of the
    blocks of the bordered system). A Jacobian kept over several steps is
    analysed once (:class:`StepMatrix` accepts either).
    """

    def __init__(self, J, blocks: int = 1):
        A = sp.csc_matrix(J, copy=True)
        A.sum_duplicates()
        N = A.shape[0]
        col_of = np.repeat(np.arange(N), np.diff(A.indptr))
        diag = np.flatnonzero(A.indices == col_of)
        if diag.size != N:                           # store the diagonal (explicit zeros)
            A = sp.csc_matrix((np.concatenate((A.data, np.zeros(N))),
                               (np.concatenate((A.indices, np.arange(N))),
                                np.concatenate((col_of, np.arange(N))))), shape=A.shape)
            A.sum_duplicates()
            col_of = np.repeat(np.arange(N), np.diff(A.indptr))
            diag = np.flatnonzero(A.indices == col_of)
        self.N, self.J_data = N, A.data
        self.indices, self.indptr, self.col_of, self.diag = A.indices, A.indptr, col_of, diag
        self.counts = np.diff(A.indptr)
        self.banded = N > 0 and self._analyse(max(int(blocks), 1))

    def _analyse(self, blocks: int) -> bool:
        N = self.N
        if N % blocks:
            return False
        old, new = _orders(N, blocks)
        r, c = new[self.indices], new[self.col_of]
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
        Nb = N - far.size
        self.b, self.Nb, self.old, self.new, self.keep, self.far = b, Nb, old, new, keep, far
        self.sel_bb = np.flatnonzero(in_r & in_c)
        self.pos_bb = (2 * b + idx[r[self.sel_bb]] - idx[c[self.sel_bb]]) * Nb + idx[c[self.sel_bb]]
        m = far.size
        pos_c, pos_r = np.searchsorted(far, c), np.searchsorted(far, r)
        self.sel_bf = np.flatnonzero(in_r & ~in_c)
        self.pos_bf = idx[r[self.sel_bf]] * m + pos_c[self.sel_bf]
        self.sel_fb = np.flatnonzero(~in_r & in_c)
        self.pos_fb = pos_r[self.sel_fb] * Nb + idx[c[self.sel_fb]]
        self.sel_ff = np.flatnonzero(~in_r & ~in_c)
        self.pos_ff = pos_r[self.sel_ff] * m + pos_c[self.sel_ff]
        return True


class StepMatrix:
    """LU factors of (M/dt - J), equilibrated by rows and columns, for repeated solves.

    Parameters
    ----------
    J : sparse matrix or StepPattern
        The Jacobian dR/dx (N x N), or its analysed pattern.
    mass : ndarray (N)
        The diagonal mass M.
    dt : float
        The step (``inf``: the Newton matrix -J).
    blocks : int
        Unknowns per cell (the state is ``[var 0 of every cell, var 1 ..., ...]``):
        the band is that of the cell-by-cell ordering (with a sparse ``J``).
    banded : bool
        Try the banded factorisation (False: SuperLU only).

    Attributes
    ----------
    banded : bool
        Whether the banded factorisation is used (False: SuperLU).
    fell_back : bool
        Whether a banded solve failed its check and SuperLU's was returned
        (a caller may then skip the banded path for the matrices that follow:
        in a bed hundreds of decay lengths deep every banded solve can fail it).
    """

    def __init__(self, J, mass, dt, blocks: int = 1, banded: bool = True):
        pat = J if isinstance(J, StepPattern) else StepPattern(J, blocks)
        N = pat.N
        data = -pat.J_data
        if np.isfinite(dt):
            data[pat.diag] += mass / dt
        rmax = np.zeros(N)
        np.maximum.at(rmax, pat.indices, np.abs(data))
        self.rs = 1.0 / np.maximum(rmax, 1e-300)
        data *= self.rs[pat.indices]
        cmax = np.zeros(N)
        nz = pat.counts > 0
        cmax[nz] = np.maximum.reduceat(np.abs(data), pat.indptr[:-1][nz])
        self.cs = 1.0 / np.maximum(cmax, 1e-300)
        data *= self.cs[pat.col_of]
        self.A = sp.csc_matrix((data, pat.indices, pat.indptr), shape=(N, N))
        self._pat = pat
        self._lu = None
        self._absA = None
        self.fell_back = False
        self.banded = banded and pat.banded and self._factor_banded(data)
        if not self.banded:
            self._superlu()

    # ------------------------------------------------------------------ factorisations
    def _superlu(self):
        if self._lu is None:
            self._lu = splu(self.A, permc_spec="COLAMD", diag_pivot_thresh=0.1)
        return self._lu

    def _factor_banded(self, v) -> bool:
        p = self._pat
        b, Nb, m = p.b, p.Nb, p.far.size
        ab = np.zeros((3 * b + 1) * Nb)
        ab[p.pos_bb] = v[p.sel_bb]
        lu, piv, info = dgbtrf(ab.reshape(3 * b + 1, Nb), b, b, overwrite_ab=True)
        if info != 0:
            return False
        self._band = (lu, piv)
        if m:
            A_bf = np.zeros(Nb * m)
            A_bf[p.pos_bf] = v[p.sel_bf]
            A_bf = A_bf.reshape(Nb, m)
            A_fb = np.zeros(m * Nb)
            A_fb[p.pos_fb] = v[p.sel_fb]
            A_fb = A_fb.reshape(m, Nb)
            A_ff = np.zeros(m * m)
            A_ff[p.pos_ff] = v[p.sel_ff]
            Z, info = dgbtrs(lu, b, b, A_bf, piv)
            if info != 0 or not np.all(np.isfinite(Z)):
                return False
            S = lu_factor(A_ff.reshape(m, m) - A_fb @ Z, check_finite=False)
            d = np.abs(np.diag(S[0]))                # pivots of the Schur complement
            if not np.all(np.isfinite(S[0])) or d.min() < _RCOND_MIN * max(d.max(), 1e-300):
                return False
            self._A_bf, self._A_fb, self._S = A_bf, A_fb, S
        return True

    # ------------------------------------------------------------------ solves
    def _solve_banded(self, r):
        p = self._pat
        lu, piv = self._band
        rp = r[p.old]
        r_b = rp[p.keep]
        x = np.empty_like(rp)
        if p.far.size:
            y, info = dgbtrs(lu, p.b, p.b, r_b, piv)
            if info != 0:
                return None
            x_f = lu_solve(self._S, rp[p.far] - self._A_fb @ y, check_finite=False)
            r_b = r_b - self._A_bf @ x_f
            x[p.far] = x_f
        x_b, info = dgbtrs(lu, p.b, p.b, r_b, piv)
        if info != 0:
            return None
        x[p.keep] = x_b
        return x[p.new]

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
            self.fell_back = True
        return self.cs * self._superlu().solve(r)
