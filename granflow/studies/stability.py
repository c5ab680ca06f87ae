"""Linear and nonlinear stability of steady states of a discretised transient model.

A model is anything with

- ``residual(x) -> ndarray``: the right-hand side F of the semi-discrete system
  M(x) dx/dt = F(x), whose zeros are the steady states;
- ``mass(x) -> ndarray``: the diagonal of the physical mass matrix M;
- optionally ``run(t_end, x0, ...)`` returning ``(times, states)`` for the
  physical-time evolution (used by :func:`nonlinear_growth_rate`);
- optionally ``jacobian(x)`` returning dF/dx (dense or sparse); otherwise the
  Jacobian is formed by finite differences of ``residual``.

Linearising about a steady state x* gives J v = sigma M v; the growth rate is
the largest real part of sigma, and the state is stable when it is negative.
Dense eigenvalues are used for small systems, shift-invert Arnoldi
(:func:`scipy.sparse.linalg.eigs`) for large ones.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

log = logging.getLogger(__name__)

__all__ = ["StabilityResult", "finite_difference_jacobian", "linear_stability",
           "nonlinear_growth_rate"]

#: Systems up to this size use dense eigenvalues.
DENSE_LIMIT = 2500


@dataclass
class StabilityResult:
    """Outcome of a linear stability analysis.

    Attributes
    ----------
    eigenvalues : ndarray
        Leading eigenvalues sigma, sorted by decreasing real part.
    eigenvectors : ndarray
        The matching eigenvectors (columns), normalised to unit max-norm.
    growth_rate : float
        max Re(sigma); > 0 means unstable.
    stable : bool
        growth_rate < -tol.
    verdict : str
        "stable", "unstable" or "marginal" (|growth_rate| <= tol).
    residual_norm : float
        max |F(x*)|: how steady the state analysed actually is.
    """

    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    growth_rate: float
    stable: bool
    verdict: str
    residual_norm: float
    info: dict = field(default_factory=dict)

    @property
    def leading_eigenvector(self) -> np.ndarray:
        return self.eigenvectors[:, 0]


def finite_difference_jacobian(residual, x, *, rel_step=1e-7, abs_step=1e-10, f0=None):
    """Dense Jacobian dF/dx by one-sided differences, one column per unknown."""
    x = np.asarray(x, dtype=float)
    f0 = residual(x) if f0 is None else f0
    n = x.size
    J = np.empty((f0.size, n))
    for j in range(n):
        h = rel_step * max(abs(x[j]), 1.0) + abs_step
        xp = x.copy()
        xp[j] += h
        J[:, j] = (residual(xp) - f0) / h
    return J


def linear_stability(model, x_star, *, n_eigs: int = 6, tol: float = 1e-8,
                     rel_step: float = 1e-7) -> StabilityResult:
    """Leading eigenvalues of the model linearised about ``x_star``.

    Parameters
    ----------
    model : object
        Provides ``residual`` and ``mass`` (see the module docstring).
    x_star : ndarray
        A steady state (``model.residual(x_star)`` should be ~0).
    n_eigs : int
        Number of leading eigenvalues to return, >= 1.
    tol : float
        Growth rates within +-tol are called "marginal".
    """
    if int(n_eigs) < 1:
        raise ValueError(f"n_eigs = {n_eigs!r} is out of range: allowed >= 1")
    x_star = np.asarray(x_star, dtype=float)
    f0 = np.asarray(model.residual(x_star), dtype=float)
    res_norm = float(np.max(np.abs(f0))) if f0.size else 0.0
    m = np.asarray(model.mass(x_star), dtype=float)
    if np.any(~np.isfinite(m)) or np.any(m <= 0):
        raise ValueError("mass(x) must be finite and positive at the steady state")
    if hasattr(model, "jacobian"):
        J = model.jacobian(x_star)
    else:
        J = finite_difference_jacobian(model.residual, x_star, rel_step=rel_step, f0=f0)
    n = x_star.size
    A_is_sparse = scipy.sparse.issparse(J)
    if n <= DENSE_LIMIT:
        A = (J.toarray() if A_is_sparse else J) / m[:, None]
        w, v = scipy.linalg.eig(A)
        method = "dense"
    else:
        A = scipy.sparse.diags(1.0 / m) @ scipy.sparse.csc_matrix(J)
        k = min(max(int(n_eigs), 1), n - 2)
        # Shift-invert about 0 finds the eigenvalues nearest the imaginary axis.
        w, v = scipy.sparse.linalg.eigs(A, k=k, sigma=0.0, which="LM")
        method = "shift-invert Arnoldi"
    order = np.argsort(-w.real)
    w, v = w[order], v[:, order]
    k = min(int(n_eigs), w.size)
    w, v = w[:k], v[:, :k]
    v = v / np.max(np.abs(v), axis=0, keepdims=True)
    g = float(w[0].real)
    verdict = "marginal" if abs(g) <= tol else ("stable" if g < 0 else "unstable")
    return StabilityResult(eigenvalues=w, eigenvectors=v, growth_rate=g, stable=g < -tol,
                           verdict=verdict, residual_norm=res_norm,
                           info=dict(method=method, n=n))


def nonlinear_growth_rate(model, x_star, direction, *, amplitude: float = 1e-4,
                          t_end: float | None = None, rate_hint: float | None = None,
                          **run_options) -> dict:
    """Growth rate of a small perturbation measured in a physical-time run.

    The state x* + amplitude * direction (direction real, unit max-norm) is
    evolved with ``model.run``; the growth rate is the slope of
    ln ||x(t) - x*|| fitted over the second half of the run, where the leading
    mode dominates.

    Parameters
    ----------
    rate_hint : float, optional
        Expected |growth rate| (e.g. from :func:`linear_stability`); the run
        then lasts 3/|rate| unless ``t_end`` is given.

    Returns
    -------
    dict with ``rate``, ``times``, ``norms`` and ``success``.
    """
    x_star = np.asarray(x_star, dtype=float)
    d = np.real(np.asarray(direction))
    d = d / np.max(np.abs(d))
    if t_end is None:
        if not rate_hint:
            raise ValueError("give t_end or rate_hint")
        t_end = 3.0 / abs(rate_hint)
    times, states = model.run(t_end, x_star + amplitude * d, **run_options)
    times = np.asarray(times)
    norms = np.array([np.max(np.abs(np.asarray(s) - x_star)) for s in states])
    ok = np.isfinite(norms) & (norms > 0)
    half = times >= 0.5 * times[-1]
    sel = ok & half
    if sel.sum() < 3:
        return dict(rate=math.nan, times=times, norms=norms, success=False)
    slope = np.polyfit(times[sel], np.log(norms[sel]), 1)[0]
    return dict(rate=float(slope), times=times, norms=norms, success=True)
