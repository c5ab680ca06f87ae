"""Sparse Jacobians by coloured central differences, for linearisations that must be accurate.

The transient solver's Jacobian (:func:`granflow.solvers.transient.jacobian`)
is built for Newton steps: one-sided differences, whose truncation error is
harmless there. In a stability analysis it is not: the leading growth rate of
the finite-volume model, computed with it, drifts away from its converged
value as the mesh is refined (by +0.9 % and -0.6 % at delta/dx = 65, planar
delta = 0.05; validation/sharp_convergence.py measures it). Central
differences on the same sparsity pattern remove the drift.

:func:`central_jacobian` takes the pattern (any sparse matrix with the
nonzero structure, e.g. the one-sided Jacobian), colours its columns so that
no two columns of a colour share a row (greedy, largest columns first), and
evaluates two residuals per colour.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["column_colours", "central_jacobian", "FD_REL"]

#: Relative step of the central differences (error ~ step^2 against roundoff ~ eps/step).
FD_REL = 1e-7


def column_colours(pattern) -> np.ndarray:
    """Colour of each column: columns of one colour share no row (greedy colouring)."""
    P = sp.csc_matrix(pattern, dtype=bool).astype(np.int8)
    P.data[:] = 1
    n = P.shape[1]
    adj = (P.T @ P).tocsr()               # columns that share a row
    order = np.argsort(-np.diff(P.indptr), kind="stable")
    colour = np.full(n, -1, dtype=int)
    for j in order:
        nb = adj.indices[adj.indptr[j]:adj.indptr[j + 1]]
        used = set(colour[nb][colour[nb] >= 0].tolist())
        c = 0
        while c in used:
            c += 1
        colour[j] = c
    return colour


def central_jacobian(residual, x, pattern, *, rel_step: float = FD_REL, steps=None):
    """dF/dx at x on the nonzero pattern of ``pattern``, by coloured central differences.

    Parameters
    ----------
    residual : callable
        F(x) -> ndarray.
    x : ndarray
        Where to differentiate.
    pattern : sparse matrix
        Its nonzero structure (stored entries, explicit zeros included) is
        the structure of the result.
    rel_step : float
        Step of unknown j: rel_step * max(|x_j|, 1), unless ``steps`` is given.
    steps : ndarray, optional
        The step of each unknown.
    """
    x = np.asarray(x, dtype=float)
    P = sp.csc_matrix(pattern)
    n = x.size
    if P.shape != (n, n):
        raise ValueError(f"pattern has shape {P.shape}, expected ({n}, {n})")
    h = rel_step * np.maximum(np.abs(x), 1.0) if steps is None else np.asarray(steps, float)
    colour = column_colours(P)
    rows_all, cols_all, vals_all = [], [], []
    for c in range(int(colour.max()) + 1 if n else 0):
        cols = np.flatnonzero(colour == c)
        xp, xm = x.copy(), x.copy()
        xp[cols] += h[cols]
        xm[cols] -= h[cols]
        dR = np.asarray(residual(xp), float) - np.asarray(residual(xm), float)
        for j in cols:
            r = P.indices[P.indptr[j]:P.indptr[j + 1]]
            rows_all.append(r)
            cols_all.append(np.full(r.size, j))
            vals_all.append(dR[r] / (2.0 * h[j]))
    if not rows_all:
        return sp.csc_matrix((n, n))
    return sp.csc_matrix((np.concatenate(vals_all), (np.concatenate(rows_all),
                                                      np.concatenate(cols_all))), shape=(n, n))
