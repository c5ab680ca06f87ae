"""The eigenvalues of J v = sigma M v next to a known point (shift-invert Arnoldi).

Where the neighbourhood of the eigenvalue wanted is known, the leading
eigenvalue of the same model at a coarser resolution say, shift-invert at
that point finds it in a few dozen solves with one factorisation, instead of
all n eigenvalues (what :func:`~granflow.solvers.linalg.eigen.rightmost_eigenvalues`
does densely). The price is what it does not see: an eigenvalue farther from
the shift than the ones returned.

* The factorisation of J - s M is equilibrated (rows, then columns, to unit
  max-norm) as in the sparse path (:mod:`~granflow.solvers.linalg.eigen_sparse`):
  unscaled, the pencils of a deep cold bed, whose rows span many decades,
  gave eigenvalues off in the fourth digit. A dense J is factorised densely
  (about five times faster than converting it to a sparse one).
* Each Ritz pair is kept only if its backward error
  ||J v - sigma M v|| / (||J v|| + |sigma| ||M v||) is below 1e-9: the
  eigenvalues next to the shift converge first, and those farther away,
  which Arnoldi stops on before they converge, are dropped.
* For a real pencil and a complex shift the eigenvalues in the shift's
  half-plane are kept and their exact conjugates added (the conjugates found
  directly are farther from the shift and less accurate).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

from ...physics.material import check_range
from .eigen import _STATUS_FAILED, _STATUS_NOT_CONVERGED, _STATUS_OK, EigenResult, _as_mass, blas_threads
from .eigen_sparse import _EquilibratedLU

__all__ = ["nearest_eigenvalues", "BACKWARD_ERROR"]

#: Largest backward error of a Ritz pair that counts as an eigenpair.
BACKWARD_ERROR = 1e-9
_RESTARTS = 100            # bound on the Arnoldi restarts


class _DenseLU:
    """LU factors of the equilibrated R A C of a dense A (R, C diagonal)."""

    def __init__(self, A):
        a = np.abs(A)
        r = a.max(axis=1)
        r = 1.0 / np.where(r > 0, r, 1.0)
        c = (a * r[:, None]).max(axis=0)
        c = 1.0 / np.where(c > 0, c, 1.0)
        self.r, self.c = r, c
        self._lu = scipy.linalg.lu_factor(A * r[:, None] * c[None, :], check_finite=False)

    def solve(self, y):
        return self.c * scipy.linalg.lu_solve(self._lu, self.r * y, check_finite=False)


def _pencil(J, m, Mfull, s):
    """(factorisation of J - s M, x -> M x, x -> J x)."""
    if scipy.sparse.issparse(J):
        Js = scipy.sparse.csc_matrix(J, dtype=float)
        Ms = scipy.sparse.diags(m).tocsc() if Mfull is None else scipy.sparse.csc_matrix(Mfull)
        return _EquilibratedLU((Js - s * Ms).tocsc()), (lambda x: Ms @ x), (lambda x: Js @ x)
    J = np.asarray(J, dtype=float)
    if Mfull is None:
        A = J.astype(type(s), copy=True)
        A[np.diag_indices_from(A)] -= s * m
        return _DenseLU(A), (lambda x: m[:, None] * x if x.ndim > 1 else m * x), (lambda x: J @ x)
    Md = Mfull.toarray() if scipy.sparse.issparse(Mfull) else np.asarray(Mfull, dtype=float)
    return _DenseLU(J - s * Md), (lambda x: Md @ x), (lambda x: J @ x)


def nearest_eigenvalues(J, M, shift, k: int = 4, *, tol: float = 1e-12,
                        threads: int = 1) -> EigenResult:
    """The eigenvalues of J v = sigma M v nearest ``shift``, up to ``k`` of them.

    Every eigenvalue within ``info["radius"]`` of the shift (the distance of
    the farthest one returned) is among them; nothing is said about
    eigenvalues farther away.

    Parameters
    ----------
    J : ndarray or sparse matrix, (n, n)
    M : ndarray (n,) or (n, n), sparse matrix or None
        As in :func:`~granflow.solvers.linalg.eigen.rightmost_eigenvalues`
        (a 1-D array is the diagonal, zeros allowed).
    shift : complex
        Where to look; a nonzero imaginary part is used as such.
    k : int
        Largest number of eigenvalues, in [1, n - 2]; Ritz pairs whose
        backward error exceeds :data:`BACKWARD_ERROR` are not returned.
    tol : float
        Arnoldi tolerance, in [0, 1e-2].
    threads : int
        BLAS threads during the solve.

    Returns
    -------
    EigenResult
        ``method`` "shift-invert", eigenvalues by decreasing real part, no
        eigenvectors; ``info``: shift, radius, linear_solves, dropped (Ritz
        values with a large backward error). ``success`` False (with the
        reason) when Arnoldi did not converge, J - shift M is singular, or
        no Ritz pair passed.
    """
    if not (scipy.sparse.issparse(J) or isinstance(J, np.ndarray)) or J.ndim != 2 \
            or J.shape[0] != J.shape[1]:
        raise ValueError("J must be a square NumPy array or SciPy sparse matrix")
    n = int(J.shape[0])
    k = int(check_range("k", k, 1, max(n - 2, 1), low_open=False, high_open=False))
    check_range("tol", tol, 0.0, 1e-2, low_open=False, high_open=False)
    shift = complex(shift)
    if not math.isfinite(abs(shift)):
        raise ValueError(f"shift = {shift} must be finite")
    m, Mfull = _as_mass(M, n)
    s = shift if shift.imag != 0 else shift.real
    dtype = complex if isinstance(s, complex) else float
    solves = [0]
    with blas_threads(threads), np.errstate(all="ignore"):
        try:
            lu, Mx, Jx = _pencil(J, m, Mfull, s)

            def apply(x):
                solves[0] += 1
                return lu.solve(Mx(x).astype(dtype, copy=False))

            op = scipy.sparse.linalg.LinearOperator((n, n), matvec=apply, dtype=dtype)
            conv = True
            try:
                mu, vec = scipy.sparse.linalg.eigs(op, k=k, which="LM", ncv=min(n - 1, max(2 * k + 1, 10)),
                                                   tol=tol, maxiter=_RESTARTS)
            except scipy.sparse.linalg.ArpackNoConvergence as err:
                mu, vec, conv = err.eigenvalues, err.eigenvectors, False
        except (RuntimeError, ValueError, np.linalg.LinAlgError) as err:
            return EigenResult(False, _STATUS_FAILED, f"shift-invert failed: {err}",
                               np.empty(0, complex), None, "shift-invert", n)
        keep = np.abs(mu) > 0
        w, vec = s + 1.0 / mu[keep], vec[:, keep]
        Jv, Mv = Jx(vec), Mx(vec)
        err = np.linalg.norm(Jv - w[None, :] * Mv, axis=0) / np.maximum(
            np.linalg.norm(Jv, axis=0) + np.abs(w) * np.linalg.norm(Mv, axis=0), 1e-300)
    good = np.isfinite(w) & (err <= BACKWARD_ERROR)
    dropped, w = w[~good], w[good]
    if shift.imag != 0 and not np.iscomplexobj(J):
        real = np.abs(w.imag) <= 1e-12 * np.maximum(np.abs(w), 1e-300)
        pairs = w[~real & (np.sign(w.imag) == np.sign(shift.imag))]
        w = np.concatenate([w[real].real + 0j, pairs, np.conj(pairs)])
        w = w[np.argsort(np.abs(w - shift), kind="stable")[:k]]
    w = np.asarray(w, dtype=complex)
    w = w[np.lexsort((-np.abs(w.imag), -w.real))]
    info = dict(shift=[shift.real, shift.imag], linear_solves=solves[0],
                radius=float(np.max(np.abs(w - shift))) if w.size else 0.0,
                dropped=[[float(z.real), float(z.imag)] for z in dropped])
    if w.size == 0:
        return EigenResult(False, _STATUS_FAILED, "no Ritz pair next to the shift "
                           f"{shift:.6g} has a backward error below {BACKWARD_ERROR:g}", w, None,
                           "shift-invert", n, info)
    if not conv:
        return EigenResult(False, _STATUS_NOT_CONVERGED, "Arnoldi did not converge next to the "
                           f"shift {shift:.6g}", w, None, "shift-invert", n, info)
    return EigenResult(True, _STATUS_OK, "converged", w, None, "shift-invert", n, info)
