"""The sparse path of :func:`granflow.solvers.linalg.eigen.rightmost_eigenvalues`.

Shift-invert Arnoldi finds the eigenvalues *nearest* its shift, so a shift at
0 returns the slowest modes, not the fastest-growing ones. The shifts here
climb a geometric ladder of real values s_j, each giving every eigenvalue in a
disk |sigma - s_j| < R_j; for s well above the rates of interest the nearest
eigenvalues are the rightmost ones (|sigma - s| ~ s - Re sigma +
(Im sigma)^2 / 2s) and stiff modes are far from every shift. The ladder ends
past ``max_rate`` (default: a Gershgorin bound of M^-1 J, capped) with a disk
reaching back past the rightmost value found. A Ritz value counts only if
shift-invert next to it finds it again with a small backward error. The
Cayley transform C = (J - (b + a) M)^-1 (J - (b - a) M) has
mu = (sigma - b + a)/(sigma - b - a) outside the unit circle exactly when
Re sigma > b, so its largest-magnitude eigenvalues are those right of the line
Re sigma = b, found independently of the ladder: the cross-check.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import scipy.sparse
import scipy.sparse.linalg

log = logging.getLogger(__name__)

__all__ = ["sparse_rightmost"]

_MAX_SHIFTS = 40          # bound on the shift ladder
_LADDER_RATIO = 4.0       # s_{j+1} / s_j
_MAX_RATE_CAP = 1e4       # cap of the default bound on Re sigma, in units of the start shift
_ARNOLDI_RESTARTS = 100  # restarts of one Arnoldi run (partial results are kept)
_VERIFY_RESIDUAL = 1e-9   # backward error below which a Ritz pair is an eigenpair
_VERIFY_NEAR = 10.0       # ... if also found within this many |sigma| of its shift
_VERIFY_MOVE = 1e-6       # a re-found Ritz value may move by this much (relative)
_MERGE_RTOL = 1e-6        # two Ritz values this close (relative to their shift distance) are one


class _EquilibratedLU:
    """LU factors of R A C (R, C diagonal: rows, then columns scaled to unit max-norm).

    The shifted finite-volume pencils have condition numbers near 1e20 as
    they stand (rows of cells that differ by many decades); unscaled, the
    sparse LU's solves were accurate enough for shift-invert near the
    eigenvalues but not for the Cayley transform, whose Arnoldi then returned
    points of the pseudospectrum in about half of the runs.
    """

    def __init__(self, A):
        A = scipy.sparse.csr_matrix(A)
        dtype = A.dtype
        r = np.asarray(abs(A).max(axis=1).toarray()).ravel()
        r = 1.0 / np.where(r > 0, r, 1.0)
        A = scipy.sparse.diags(r) @ A
        c = np.asarray(abs(A).max(axis=0).toarray()).ravel()
        c = 1.0 / np.where(c > 0, c, 1.0)
        self.r, self.c = r.astype(dtype), c.astype(dtype)
        self._lu = scipy.sparse.linalg.splu((A @ scipy.sparse.diags(c)).tocsc())

    def solve(self, y):
        return self.c * self._lu.solve(self.r * y)


class _Pencil:
    """Sparse J and M with factorisations of J - s M cached per shift."""

    def __init__(self, J, m, Mfull):
        self.J = scipy.sparse.csc_matrix(J, dtype=float)
        self.M = scipy.sparse.diags(m).tocsc() if Mfull is None else scipy.sparse.csc_matrix(Mfull)
        self.n = self.J.shape[0]
        self.solves = 0

    def lu(self, s):
        return _EquilibratedLU((self.J - s * self.M).tocsc())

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


def sparse_rightmost(J, m, Mfull, k, vectors, tol, start_shift, max_rate, cross_check):
    """(eigenvalues, vectors, info) of the k rightmost eigenvalues by the shift ladder, or None."""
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
