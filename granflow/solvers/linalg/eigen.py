"""Rightmost eigenvalues of a linearised model, J v = sigma M v, at any size.

A diagonal M may have zeros (algebraic rows: boundary and interface
conditions); they give infinite eigenvalues, which carry no dynamics.

Dense (up to ``dense_limit`` unknowns): with a diagonal M the algebraic
unknowns are eliminated (Schur complement) and LAPACK's ``geev`` solves the
standard problem that is left, balancing it first (which matters for the
graded, stiff matrices of diffusion operators); a full M whose algebraic
rows are zero (the dilatant frame's) is treated the same way, the dense mass
of the dynamic unknowns inverted; any other M, or an algebraic block that is
singular once its rows and columns are equilibrated, goes to QZ
(``scipy.linalg.eig(J, M)``) on the equilibrated pencil. The equilibration
matters: the rows of a stress condition in a deep, cold bed scale with its
viscosity, many decades above those of a velocity condition, and unscaled
such a block looked singular (condition 1e17), and unbalanced QZ returned
eigenvalues of 1e5 to 1e9 for rates of order one. BLAS threads are limited meanwhile (with
threadpoolctl when installed): on two cores the default threading made a
276-unknown solve about a hundred times slower.

Sparse (above): shift-invert Arnoldi finds the eigenvalues *nearest* its
shift, so a shift at 0 returns the slowest modes, not the fastest-growing
ones. The shifts here climb a geometric ladder of real values s_j, each
giving every eigenvalue in a disk |sigma - s_j| < R_j; for s well above the
rates of interest the nearest eigenvalues are the rightmost ones
(|sigma - s| ~ s - Re sigma + (Im sigma)^2 / 2s) and stiff modes are far from
every shift. The ladder ends past ``max_rate`` (default: a Gershgorin bound
of M^-1 J, capped) with a disk reaching back past the rightmost value found.
A Ritz value counts only if shift-invert next to it finds it again with a
small backward error (far from its shift, a Ritz value of a strongly
non-normal pencil can be a point of its pseudospectrum). A second method
checks the result: the Cayley transform C = (J - (b + a) M)^-1 (J - (b - a) M)
has mu = (sigma - b + a)/(sigma - b - a) outside the unit circle exactly when
Re sigma > b, so its largest-magnitude eigenvalues are those right of the
line Re sigma = b, found independently of the ladder; the two sets are
compared and the agreement reported. The sparse path is in
:mod:`granflow.solvers.linalg.eigen_sparse`.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse

from ...physics.material import check_range
from .eigen_sparse import sparse_rightmost

log = logging.getLogger(__name__)

__all__ = ["EigenResult", "rightmost_eigenvalues", "blas_threads", "DENSE_LIMIT", "METHODS"]

#: Default size up to which dense eigenvalues are used.
DENSE_LIMIT = 2000
#: Methods of :func:`rightmost_eigenvalues`.
METHODS = ("auto", "dense", "sparse")

_STATUS_OK, _STATUS_NOT_CONVERGED, _STATUS_FAILED = 0, 1, 2


@contextlib.contextmanager
def blas_threads(n: int = 1):
    """Limit the BLAS/OpenMP thread pools to ``n`` threads inside the block.

    Uses threadpoolctl when it is installed; otherwise does nothing. The
    thread pools are found once (the first call, after NumPy and SciPy have
    loaded their BLAS), not at every call: looking them up costs about 2 ms,
    as much as a small eigenproblem.
    """
    controller = _controller()
    if controller is None:       # optional: the solve is only slower without it
        yield
        return
    with controller.limit(limits=int(n)):
        yield


@functools.lru_cache(maxsize=1)
def _controller():
    """threadpoolctl's controller of the loaded BLAS/OpenMP pools (None without threadpoolctl)."""
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:
        return None
    return ThreadpoolController()


@dataclass
class EigenResult:
    """Rightmost eigenvalues of J v = sigma M v.

    Attributes
    ----------
    success : bool
        True when the eigenvalues were found (and, for the sparse method,
        the cross-check agreed).
    status : int
        0 success, 1 not converged or not confirmed by the cross-check,
        2 failure (singular matrices, no eigenvalue found).
    message : str
        What happened.
    eigenvalues : ndarray
        The leading finite eigenvalues, by decreasing real part.
    eigenvectors : ndarray or None
        Matching eigenvectors (columns, unit max-norm) when requested.
    method : str
        "dense-schur", "dense-qz" or "sparse".
    n : int
        Number of unknowns.
    info : dict
        For the sparse method: ``shifts`` (list of [shift, radius, found]),
        ``imag_covered`` (the half-width in Im sigma within which no
        eigenvalue right of the leading one was missed by the largest disk),
        ``cross_check`` (method, the line b, the Cayley eigenvalues, the largest
        relative difference to the ladder's, agree, missed_by_ladder, and
        ``rejected``: Ritz values that shift-invert next to them did not
        confirm), ``rejected_ritz_values`` of the ladder.
    """

    success: bool
    status: int
    message: str
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray | None
    method: str
    n: int
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def growth_rate(self) -> float | None:
        """Largest real part, or None when no eigenvalue was found."""
        return float(self.eigenvalues[0].real) if self.eigenvalues.size else None


def _as_mass(M, n):
    """(diag or None, matrix or None): a 1-D mass is a diagonal."""
    if M is None:
        return np.ones(n), None
    if scipy.sparse.issparse(M):
        Mc = M.tocsr()
        off = Mc - scipy.sparse.diags(Mc.diagonal())
        if off.count_nonzero() == 0:
            return np.asarray(Mc.diagonal(), dtype=float), None
        return None, Mc
    M = np.asarray(M)
    if M.ndim == 1:
        return M.astype(float), None
    if M.shape != (n, n):
        raise ValueError(f"M has shape {M.shape}, expected ({n}, {n}) or ({n},)")
    if np.count_nonzero(M - np.diag(np.diag(M))) == 0:
        return np.diag(M).astype(float), None
    return None, M


def _order(w, v, k):
    finite = np.isfinite(w)
    w, v = w[finite], (v[:, finite] if v is not None else None)
    idx = np.lexsort((-np.abs(w.imag), -w.real))[:k]   # by real part; for a pair, +imag first
    w = w[idx]
    if v is not None:
        v = v[:, idx]
        v = v / np.maximum(np.max(np.abs(v), axis=0, keepdims=True), 1e-300)
    return w, v


def _equilibration(A):
    """Row and column scalings r, c (powers of 2) giving diag(r) A diag(c) unit max-norm rows and
    columns (zero rows and columns are left as they are)."""
    a = np.abs(A)
    rmax = a.max(axis=1)
    r = np.where(rmax > 0, np.exp2(-np.round(np.log2(np.where(rmax > 0, rmax, 1.0)))), 1.0)
    cmax = (a * r[:, None]).max(axis=0)
    c = np.where(cmax > 0, np.exp2(-np.round(np.log2(np.where(cmax > 0, cmax, 1.0)))), 1.0)
    return r, c


def _dense(J, m, Mfull, k, vectors):
    n = J.shape[0]
    J = J.toarray() if scipy.sparse.issparse(J) else np.asarray(J, dtype=float)
    if Mfull is None:
        alg = m == 0
        dyn = ~alg
        if not np.any(dyn):
            raise ValueError("M is zero: there are no dynamic unknowns")
        if np.any(alg):
            # the algebraic block equilibrated (rows, then columns, to unit max-norm): its
            # rows can differ by many decades (a stress condition in a deep, cold bed, where
            # the viscosity is huge, beside a velocity condition), which says nothing about
            # how well the block determines the algebraic unknowns
            Jaa = J[np.ix_(alg, alg)]
            r, c = _equilibration(Jaa)
            Jaa_s = Jaa * r[:, None] * c[None, :]
            try:
                lu = scipy.linalg.lu_factor(Jaa_s, check_finite=True)
                rc = 1.0 / max(np.linalg.cond(Jaa_s, 1), 1.0)
            except (ValueError, np.linalg.LinAlgError):
                rc = 0.0
            if rc > 1e-14:
                X = c[:, None] * scipy.linalg.lu_solve(lu, r[:, None] * J[np.ix_(alg, dyn)])
                A = J[np.ix_(dyn, dyn)] - J[np.ix_(dyn, alg)] @ X
            else:
                A = None
        else:
            A, X = J, None
        if A is not None:
            A = A / m[dyn][:, None]
            if vectors:
                w, vd = scipy.linalg.eig(A)
            else:
                w, vd = scipy.linalg.eig(A, right=False), None
            v = None
            if vectors:
                v = np.zeros((n, w.size), dtype=complex)
                v[dyn] = vd
                if np.any(alg):
                    v[alg] = -X @ vd
            w, v = _order(w, v, k)
            return w, v, "dense-schur", {}
        Mfull, full = np.diag(m), False
    else:
        full = True
    Md = Mfull.toarray() if scipy.sparse.issparse(Mfull) else np.asarray(Mfull, dtype=float)
    out = _dense_schur_full(J, Md, k, vectors) if full else None
    if out is not None:
        return out
    # QZ does not balance: scale rows and columns of the pencil (the eigenvalues stay)
    r, c = _equilibration(np.abs(J) + np.abs(Md))
    Js, Ms = J * r[:, None] * c[None, :], Md * r[:, None] * c[None, :]
    if vectors:
        w, v = scipy.linalg.eig(Js, Ms)
        v = c[:, None] * v
    else:
        w, v = scipy.linalg.eig(Js, Ms, right=False), None
    w = np.where(np.abs(w) > 1e12 * max(np.abs(Js).max(), 1.0), np.inf, w)
    w, v = _order(w, v, k)
    return w, v, "dense-qz", {}


def _dense_schur_full(J, Md, k, vectors):
    """A full M whose zero rows are algebraic: eliminate those unknowns, then geev.

    With x_a = -J_aa^-1 J_ad x_d (the rows without mass), J v = sigma M v is
    (J_dd - J_da X) v_d = sigma (M_dd - M_da X) v_d, X = J_aa^-1 J_ad, a
    standard problem once the (dense) mass of the dynamic unknowns is
    inverted. None when a block is singular or M has no dynamic row (then QZ).
    """
    alg = ~np.any(Md != 0, axis=1)
    dyn = ~alg
    if not np.any(dyn):
        return None
    try:
        if np.any(alg):               # equilibrated as in the diagonal case
            Jaa = J[np.ix_(alg, alg)]
            r, c = _equilibration(Jaa)
            Jaa_s = Jaa * r[:, None] * c[None, :]
            lu = scipy.linalg.lu_factor(Jaa_s, check_finite=True)
            if 1.0 / max(np.linalg.cond(Jaa_s, 1), 1.0) <= 1e-14:
                return None
            X = c[:, None] * scipy.linalg.lu_solve(lu, r[:, None] * J[np.ix_(alg, dyn)])
        else:
            X = np.zeros((0, int(dyn.sum())))
        A_J = J[np.ix_(dyn, dyn)] - J[np.ix_(dyn, alg)] @ X
        A_M = Md[np.ix_(dyn, dyn)] - Md[np.ix_(dyn, alg)] @ X
        rows = 1.0 / np.maximum(np.max(np.abs(A_M), axis=1), 1e-300)   # masses span decades
        A_M, A_J = A_M * rows[:, None], A_J * rows[:, None]
        if 1.0 / max(np.linalg.cond(A_M, 1), 1.0) <= 1e-14:
            return None
        A = scipy.linalg.solve(A_M, A_J)
    except (ValueError, np.linalg.LinAlgError):
        return None
    if vectors:
        w, vd = scipy.linalg.eig(A)
        v = np.zeros((J.shape[0], w.size), dtype=complex)
        v[dyn] = vd
        v[alg] = -X @ vd
    else:
        w, v = scipy.linalg.eig(A, right=False), None
    w, v = _order(w, v, k)
    return w, v, "dense-schur", {}


def rightmost_eigenvalues(J, M=None, k: int = 6, *, method: str = "auto",
                          dense_limit: int = DENSE_LIMIT, vectors: bool = True,
                          tol: float = 1e-12, start_shift: float = 1.0,
                          max_rate: float | None = None, cross_check: bool = True,
                          threads: int = 1) -> EigenResult:
    """The ``k`` rightmost finite eigenvalues of J v = sigma M v.

    Parameters
    ----------
    J : ndarray or sparse matrix, (n, n)
        Jacobian of the model's right-hand side.
    M : ndarray (n,) or (n, n), sparse matrix or None
        Mass matrix; a 1-D array is its diagonal, zeros allowed (algebraic
        rows). None: the identity.
    k : int
        Number of eigenvalues returned, in [1, n] (dense) or [1, n - 2] (sparse).
    method : {"auto", "dense", "sparse"}
        "auto" uses dense eigenvalues up to ``dense_limit`` unknowns.
    dense_limit : int
        Size limit of the dense method under "auto", >= 1.
    vectors : bool
        Also return the eigenvectors.
    tol : float
        Arnoldi tolerance (sparse method), in [0, 1e-2].
    start_shift : float
        First shift of the sparse ladder, > 0 (default 1: rates of order one
        in the model's unit of time; the ladder climbs from there).
    max_rate : float, optional
        A bound on Re sigma that the ladder must pass (default: the Gershgorin
        bound of the dynamic rows of M^-1 J for a diagonal M, capped at 1e4
        start shifts).
    cross_check : bool
        Sparse method: confirm the eigenvalues right of the leading gap by the
        Cayley transform (``info["cross_check"]``).
    threads : int
        BLAS threads during the solve (default 1).

    Returns
    -------
    EigenResult
        Never raises for non-convergence: ``success``/``status``/``message``
        say what happened.
    """
    if method not in METHODS:
        raise ValueError(f"method = {method!r} is not allowed: choose one of {METHODS}")
    if not (scipy.sparse.issparse(J) or isinstance(J, np.ndarray)):
        raise TypeError(f"J must be a NumPy array or a SciPy sparse matrix, got {type(J).__name__}")
    if J.ndim != 2 or J.shape[0] != J.shape[1]:
        raise ValueError(f"J must be square, got shape {J.shape}")
    n = int(J.shape[0])
    dense_limit = int(check_range("dense_limit", dense_limit, 1, math.inf, low_open=False))
    use_dense = method == "dense" or (method == "auto" and n <= dense_limit)
    if n < (1 if use_dense else 3):
        raise ValueError(f"J has {n} unknowns: allowed n >= {1 if use_dense else 3} for the "
                         f"{'dense' if use_dense else 'sparse'} method")
    k = int(check_range("k", k, 1, n if use_dense else n - 2, low_open=False, high_open=False))
    check_range("tol", tol, 0.0, 1e-2, low_open=False, high_open=False)
    start_shift = check_range("start_shift", start_shift, 0.0, math.inf)
    if max_rate is not None:
        max_rate = check_range("max_rate", max_rate, -math.inf, math.inf)
    m, Mfull = _as_mass(M, n)
    if m is not None and (np.any(~np.isfinite(m)) or np.any(m < 0)):
        raise ValueError("the diagonal of M must be finite and non-negative")
    with blas_threads(threads), np.errstate(all="ignore"):
        if use_dense:
            try:
                w, v, name, info = _dense(J, m, Mfull, k, vectors)
            except (np.linalg.LinAlgError, ValueError) as err:
                return EigenResult(False, _STATUS_FAILED, f"dense eigenvalues failed: {err}",
                                   np.empty(0, complex), None, "dense", n)
            if w.size == 0:
                return EigenResult(False, _STATUS_FAILED, "no finite eigenvalue", w, v, name, n)
            return EigenResult(True, _STATUS_OK, "converged", w, v, name, n, info)
        try:
            out = sparse_rightmost(J, m, Mfull, k, vectors, tol, start_shift, max_rate,
                                  cross_check)
        except (RuntimeError, ValueError, np.linalg.LinAlgError) as err:
            return EigenResult(False, _STATUS_FAILED, f"sparse eigenvalues failed: {err}",
                               np.empty(0, complex), None, "sparse", n)
    if out is None:
        return EigenResult(False, _STATUS_FAILED, "no eigenvalue found by the shift ladder",
                           np.empty(0, complex), None, "sparse", n)
    w, v, info = out
    cc = info.get("cross_check")
    ok = cc["agree"] if cc is not None else info["arnoldi_converged"]
    if cc is None:
        msg = "converged" if ok else "Arnoldi did not converge at every shift"
    else:
        msg = (f"{'converged; the' if ok else 'not confirmed: the'} Cayley transform found "
               f"{cc['count_cayley']} eigenvalue(s) right of Re = {cc['line']:.6g}, the shift "
               f"ladder {cc['count_ladder']} (max relative difference {cc['max_difference']:.1e}, "
               f"{len(cc['missed_by_ladder'])} missed by the ladder)")
    return EigenResult(ok, _STATUS_OK if ok else _STATUS_NOT_CONVERGED, msg, w, v, "sparse", n, info)

