"""Rightmost eigenvalues of a linearised model, J v = sigma M v, at any size.

A diagonal M may have zeros (algebraic rows: boundary and interface
conditions); they give infinite eigenvalues, which carry no dynamics.

Dense (up to ``dense_limit`` unknowns): with a diagonal M the algebraic
unknowns are eliminated (Schur complement) and LAPACK's ``geev`` solves the
standard problem that is left, balancing it first (which matters for the
graded, stiff matrices of diffusion operators); any other M goes to QZ
(``scipy.linalg.eig(J, M)``). BLAS threads are limited meanwhile (with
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
compared and the agreement reported.
"""

from __future__ import annotations

import contextlib
import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

from ..physics.material import check_range

log = logging.getLogger(__name__)

__all__ = ["EigenResult", "rightmost_eigenvalues", "blas_threads", "DENSE_LIMIT", "METHODS"]

#: Default size up to which dense eigenvalues are used.
DENSE_LIMIT = 2000
#: Methods of :func:`rightmost_eigenvalues`.
METHODS = ("auto", "dense", "sparse")

_STATUS_OK, _STATUS_NOT_CONVERGED, _STATUS_FAILED = 0, 1, 2
_MAX_SHIFTS = 40          # bound on the shift ladder
_LADDER_RATIO = 4.0       # s_{j+1} / s_j
_MAX_RATE_CAP = 1e4       # cap of the default bound on Re sigma, in units of the start shift
_ARNOLDI_RESTARTS = 100  # restarts of one Arnoldi run (partial results are kept)
_VERIFY_RESIDUAL = 1e-9   # backward error below which a Ritz pair is an eigenpair
_VERIFY_NEAR = 10.0       # ... if also found within this many |sigma| of its shift
_VERIFY_MOVE = 1e-6       # a re-found Ritz value may move by this much (relative)
_MERGE_RTOL = 1e-6        # two Ritz values this close (relative to their shift distance) are one


@contextlib.contextmanager
def blas_threads(n: int = 1):
    """Limit the BLAS/OpenMP thread pools to ``n`` threads inside the block.

    Uses threadpoolctl when it is installed; otherwise does nothing.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:          # optional: the solve is only slower without it
        yield
        return
    with threadpool_limits(limits=int(n)):
        yield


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


def _dense(J, m, Mfull, k, vectors):
    n = J.shape[0]
    J = J.toarray() if scipy.sparse.issparse(J) else np.asarray(J, dtype=float)
    if Mfull is None:
        alg = m == 0
        dyn = ~alg
        if not np.any(dyn):
            raise ValueError("M is zero: there are no dynamic unknowns")
        if np.any(alg):
            Jaa = J[np.ix_(alg, alg)]
            try:
                lu = scipy.linalg.lu_factor(Jaa, check_finite=True)
                rc = 1.0 / max(np.linalg.cond(Jaa, 1), 1.0)
            except (ValueError, np.linalg.LinAlgError):
                rc = 0.0
            if rc > 1e-14:
                X = scipy.linalg.lu_solve(lu, J[np.ix_(alg, dyn)])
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
        Mfull = np.diag(m)
    Md = Mfull.toarray() if scipy.sparse.issparse(Mfull) else np.asarray(Mfull, dtype=float)
    if vectors:
        w, v = scipy.linalg.eig(J, Md)
    else:
        w, v = scipy.linalg.eig(J, Md, right=False), None
    w = np.where(np.abs(w) > 1e12 * max(np.abs(J).max(), 1.0), np.inf, w)
    w, v = _order(w, v, k)
    return w, v, "dense-qz", {}


class _Pencil:
    """Sparse J and M with factorisations of J - s M cached per shift."""

    def __init__(self, J, m, Mfull):
        self.J = scipy.sparse.csc_matrix(J, dtype=float)
        self.M = scipy.sparse.diags(m).tocsc() if Mfull is None else scipy.sparse.csc_matrix(Mfull)
        self.n = self.J.shape[0]
        self.solves = 0

    def lu(self, s):
        A = (self.J - s * self.M).tocsc()
        return scipy.sparse.linalg.splu(A)

    def _arnoldi(self, apply, k, tol, dtype, vectors):
        """Largest-magnitude eigenvalues of the operator x -> apply(x); partial results kept."""
        def mv(x):
            self.solves += 1
            return apply(x)
        op = scipy.sparse.linalg.LinearOperator((self.n, self.n), matvec=mv, dtype=dtype)
        ncv = min(self.n - 1, max(2 * k + 1, 30))
        try:
            out = scipy.sparse.linalg.eigs(op, k=k, which="LM", ncv=ncv, tol=tol,
                                           maxiter=_ARNOLDI_RESTARTS, return_eigenvectors=vectors)
            return (out if vectors else (out, None)), True
        except scipy.sparse.linalg.ArpackNoConvergence as err:
            return (err.eigenvalues, err.eigenvectors if vectors else None), False

    def nearest(self, s, k, tol):
        """The k eigenvalues nearest the shift s (shift-invert Arnoldi; s may be complex)."""
        lu = self.lu(s)
        dtype = complex if isinstance(s, complex) else float
        (mu, vec), conv = self._arnoldi(lambda x: lu.solve((self.M @ x).astype(dtype, copy=False)),
                                        k, tol, dtype, True)
        keep = np.abs(mu) > 0
        return s + 1.0 / mu[keep], vec[:, keep], conv

    def cayley(self, b, a, k, tol):
        """Eigenvalues right of Re sigma = b, from the Cayley transform with pole b + a."""
        lu = self.lu(b + a)
        B = (self.J - (b - a) * self.M).tocsc()
        (mu, _), conv = self._arnoldi(lambda x: lu.solve(B @ x), k, tol, float, False)
        mu = mu[np.abs(mu) > 1.0 + 1e-9]
        return b + a * (mu + 1.0) / (mu - 1.0), conv


def _gershgorin_bound(J, m, Mfull):
    """max_i (A_ii + sum_j |A_ij|) over the dynamic rows of A = M^-1 J (diagonal M only).

    A bound on Re sigma when M is positive; with algebraic unknowns it is the
    bound of the dynamic rows taken alone, an estimate of the scale only.
    """
    if Mfull is not None:
        return None
    Jc = scipy.sparse.csr_matrix(J)
    dyn = m > 0
    d = Jc.diagonal()
    off = np.asarray(abs(Jc).sum(axis=1)).ravel() - np.abs(d)
    return float(np.max((d[dyn] + off[dyn]) / m[dyn]))


def _merge(found, sig, vec, s, rtol):
    """Add (sigma, vector, distance to its shift); a repeat keeps the one nearest its shift."""
    for j, z in enumerate(sig):
        dist = abs(z - s)
        for i, (f, _, fd) in enumerate(found):
            if abs(z - f) <= rtol * max(abs(f), dist, fd, 1e-300):
                if dist < fd:
                    found[i] = (z, vec[:, j], dist)
                break
        else:
            found.append((z, vec[:, j], dist))


def _ladder(pen, kk, tol, start_shift, max_rate, found):
    """Shift-invert at s = start_shift * 4^j until s >= max_rate and the last disk reaches
    back past the rightmost eigenvalue found."""
    shifts = []
    converged = True
    s = start_shift
    for _ in range(_MAX_SHIFTS):
        try:
            sig, vec, conv = pen.nearest(s, kk, tol)
        except RuntimeError as err:       # J - s M exactly singular: nudge the shift
            log.debug("shift %g: %s", s, err)
            s *= 1.01
            continue
        converged &= conv
        R = float(np.max(np.abs(sig - s))) if sig.size else 0.0
        shifts.append([float(s), R, int(sig.size), bool(conv)])
        _merge(found, sig, vec, s, _MERGE_RTOL)
        lead = max(found, key=lambda t: t[0].real)[0] if found else None
        if lead is not None and s >= max_rate and R >= s - lead.real:
            return shifts, converged
        s = min(s * _LADDER_RATIO, max_rate) if s < max_rate else s * _LADDER_RATIO
    return shifts, False


def _sparse(J, m, Mfull, k, vectors, tol, start_shift, max_rate, cross_check):
    pen = _Pencil(J, m, Mfull)
    n = pen.n
    kk = min(max(k + 4, 8), n - 2)
    gersh = _gershgorin_bound(J, m, Mfull)
    if max_rate is None:
        max_rate = gersh if gersh is not None and math.isfinite(gersh) else math.inf
        max_rate = min(max_rate, _MAX_RATE_CAP * start_shift)
    max_rate = max(max_rate, start_shift)
    found: list = []
    shifts, converged = _ladder(pen, kk, tol, start_shift, max_rate, found)
    if not found:
        return None
    info = dict(shifts=shifts, max_rate=float(max_rate),
                gershgorin_bound=None if gersh is None else float(gersh))
    found, rejected = _verify(pen, found, k, tol)
    info["rejected_ritz_values"] = [[float(z.real), float(z.imag)] for z in rejected]
    if not found:
        return None
    if cross_check:
        cc = _cayley_check(pen, found, k, tol)
        missed = cc.pop("missed")
        genuine, spurious = _verify(pen, [(z, None, math.inf) for z in missed], len(missed), tol)
        for z, v, _ in genuine:          # eigenvalues the ladder missed: keep them
            _merge(found, np.array([z]), v[:, None], z, _MERGE_RTOL)
        cc["missed_by_ladder"] = [[float(z.real), float(z.imag)] for z, _, _ in genuine]
        cc["rejected"] = [[float(z.real), float(z.imag)] for z in spurious]
        cc["agree"] = bool(cc["ladder_matched"] and not genuine)
        info["cross_check"] = cc
    found.sort(key=lambda t: (-t[0].real, -abs(t[0].imag)))
    w = np.array([t[0] for t in found[:k]])
    v = np.column_stack([t[1] for t in found[:k]]) if vectors else None
    if v is not None:
        v = v / np.maximum(np.max(np.abs(v), axis=0, keepdims=True), 1e-300)
    lead = w[0]
    s_last, R_last = shifts[-1][0], shifts[-1][1]
    d = s_last - lead.real
    info["imag_covered"] = math.sqrt(max(R_last * R_last - d * d, 0.0))
    info["arnoldi_converged"] = bool(converged)
    info["linear_solves"] = pen.solves
    return w, v, info


def _backward_error(pen, z, v):
    """||J v - z M v|| / (||J v|| + |z| ||M v||)."""
    Jv, Mv = pen.J @ v, pen.M @ v
    return float(np.linalg.norm(Jv - z * Mv) / max(np.linalg.norm(Jv) + abs(z) * np.linalg.norm(Mv),
                                                   1e-300))


def _verify(pen, found, k, tol):
    """Keep a Ritz value only if shift-invert next to it finds it again, with a small residual.

    Far from its shift a Ritz value of a strongly non-normal pencil can be a
    point of the pseudospectrum rather than an eigenvalue (seen on the
    finite-volume Jacobians: values with backward errors of 1e-8 to 1e-4 that
    the dense solver does not have). Candidates are checked from the right
    until k + 2 have been confirmed; a confirmed complex value brings its
    conjugate.
    """
    cands = sorted(found, key=lambda t: (-t[0].real, -t[0].imag))
    kept, rejected = [], []
    for z, v, d in cands:
        if len(kept) >= k + 2:
            break
        if any(abs(z - w) <= _MERGE_RTOL * max(abs(w), 1e-300) for w, _, _ in kept):
            continue
        if d <= _VERIFY_NEAR * max(abs(z), 1.0) and _backward_error(pen, z, v) <= _VERIFY_RESIDUAL:
            zz, vv = z, v
        else:
            off = 1e-6 * max(abs(z), 1e-6)
            shift = complex(z.real + off, z.imag) if z.imag != 0 else float(z.real + off)
            try:
                sig, vec, _ = pen.nearest(shift, min(3, pen.n - 2), tol)
            except RuntimeError:
                rejected.append(z)
                continue
            if sig.size == 0:
                rejected.append(z)
                continue
            j = int(np.argmin(np.abs(sig - z)))
            zz, vv = sig[j], vec[:, j]
            if (abs(zz - z) > _VERIFY_MOVE * max(abs(z), 1e-300)
                    or _backward_error(pen, zz, vv) > _VERIFY_RESIDUAL):
                rejected.append(z)
                continue
        kept.append((zz, vv, 0.0))
        if abs(zz.imag) > 1e-12 * max(abs(zz), 1e-300) and not any(
                abs(np.conj(zz) - w) <= _MERGE_RTOL * abs(zz) for w, _, _ in kept):
            kept.append((np.conj(zz), np.conj(vv), 0.0))
    return kept, rejected


def _certification_line(w):
    """A line Re sigma = b in the widest gap between the real parts of the leading eigenvalues.

    Returns (b, d): the line and the half-width of its gap.
    """
    re = np.unique(np.round(np.array([z.real for z in w]), 12))[::-1]
    lead = re[0]
    scale = max(abs(w[0]), 1e-12)
    if re.size < 2:
        d = 0.5 * scale
        return lead - d, d
    gaps = re[:-1] - re[1:]
    i = int(np.argmax(gaps))
    d = 0.5 * max(gaps[i], 1e-6 * scale)
    return re[i] - d, d


def _cayley_check(pen, found, k, tol):
    """The eigenvalues right of a line Re sigma = b, found again by the Cayley transform."""
    w = sorted((t[0] for t in found), key=lambda z: (-z.real, -abs(z.imag)))[:k + 4]
    b, d = _certification_line(w)
    a = w[0].real - b + d                  # pole b + a = lead + d, between eigenvalues
    right = [z for z in w if z.real > b]
    kc = min(len(right) + 2, pen.n - 2)
    sig, conv = pen.cayley(b, a, kc, tol)
    diffs = [float(np.min(np.abs(sig - z))) / max(abs(z), 1e-300) if sig.size else math.inf
             for z in right]
    missed = [z for z in sig if not right or np.min(np.abs(np.array(right) - z))
              > _MERGE_RTOL * max(abs(z), 1e-300)]
    return dict(method="cayley", line=float(b), pole=float(b + a), count_ladder=len(right),
                count_cayley=int(sig.size) - len(missed),
                eigenvalues=[[float(z.real), float(z.imag)] for z in sig],
                max_difference=max(diffs) if diffs else 0.0,
                ladder_matched=bool(max(diffs) < _MERGE_RTOL if diffs else True),
                arnoldi_converged=bool(conv), missed=missed)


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
        Number of eigenvalues returned, in [1, n - 2].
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
    if n < 3:
        raise ValueError(f"J has {n} unknowns: allowed n >= 3")
    k = int(check_range("k", k, 1, n - 2, low_open=False, high_open=False))
    dense_limit = int(check_range("dense_limit", dense_limit, 1, math.inf, low_open=False))
    check_range("tol", tol, 0.0, 1e-2, low_open=False, high_open=False)
    start_shift = check_range("start_shift", start_shift, 0.0, math.inf)
    if max_rate is not None:
        max_rate = check_range("max_rate", max_rate, -math.inf, math.inf)
    m, Mfull = _as_mass(M, n)
    if m is not None and (np.any(~np.isfinite(m)) or np.any(m < 0)):
        raise ValueError("the diagonal of M must be finite and non-negative")
    use_dense = method == "dense" or (method == "auto" and n <= dense_limit)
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
            out = _sparse(J, m, Mfull, k, vectors, tol, start_shift, max_rate, cross_check)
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
