"""Linear and nonlinear stability of a discretised model about a steady state.

A model is anything with

- ``residual(x) -> ndarray``: the right-hand side F of M(x) dx/dt = F(x);
- ``mass(x) -> ndarray``: the diagonal of the physical mass matrix M (> 0),
  or the matrix itself (dense or sparse; rows of zeros are algebraic), as
  the dilatant frame's, whose unknowns extend the state's: then the model
  says how many of them are the state's (``state_size``) and its Jacobian
  has the size of the mass;
- optionally ``jacobian(x)`` returning dF/dx (dense or sparse); otherwise the
  Jacobian is formed by finite differences of ``residual``;
- optionally ``run(t_end, x0, ...)`` returning ``(times, states)`` for the
  physical-time evolution (used by :func:`nonlinear_growth_rate`);
- optionally ``neutral_modes(x)`` returning the directions (columns) of
  modes that are neutral by construction (a rigid translation, say): their
  eigenvalues are reported and left out of the rate and the verdict
  (:mod:`granflow.solvers.linalg.modes`).

Linearising about x* gives J v = sigma M v; the growth rate is the largest
real part of sigma. The eigenvalues come from
:func:`granflow.solvers.linalg.eigen.rightmost_eigenvalues`: dense (BLAS threads
limited) up to a few thousand unknowns, the sparse shift ladder with its
Cayley cross-check beyond.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse

from ...solvers.linalg.eigen import DENSE_LIMIT, rightmost_eigenvalues
from ...solvers.linalg.eigen import METHODS as EIGEN_METHODS
from ...solvers.linalg.modes import (
    LeadingMode,
    declared_neutral_modes,
    leading_index,
    neutral_mask,
    rate_verdict,
)
from ...solvers.result import STATUS_FAILED, STATUS_NOT_CONVERGED, STATUS_SUCCESS

__all__ = ["StabilityResult", "finite_difference_jacobian", "linear_stability",
           "nonlinear_growth_rate", "failed_result"]


@dataclass
class StabilityResult(LeadingMode):
    """Outcome of a linear stability analysis of the finite-volume model (or any model).

    Attributes
    ----------
    success : bool
        True when the eigenvalues were found (and, for the sparse eigen-solver,
        confirmed by its cross-check).
    status : int
        0 success, 1 eigenvalues not confirmed, 2 failure (no rate).
    message : str
        What happened.
    eigenvalues : ndarray
        Leading eigenvalues sigma, sorted by decreasing real part.
    eigenvectors : ndarray or None
        The matching eigenvectors (columns), normalised to unit max-norm.
    growth_rate : float or None
        max Re(sigma); > 0 means unstable (None on failure).
    stable : bool or None
        growth_rate < -tol (None without a verdict).
    verdict : str or None
        "stable", "unstable" or "marginal" (|growth_rate| <= tol); None on failure
        (:func:`granflow.solvers.linalg.modes.rate_verdict`).
    residual_norm : float
        max |F(x*)|: how steady the state analysed actually is.
    neutral : ndarray of bool
        Which of ``eigenvalues`` are neutral modes the model declares
        (``model.neutral_modes(x)``, see :mod:`granflow.solvers.linalg.modes`):
        ``growth_rate`` and ``verdict`` leave them out.
    method : str
        "fv" (or "model" for a model given to :func:`linear_stability`).
    drive : str or None
        "velocity" or "stress" (None for a plain model).
    info : dict
        ``eigen_method`` ("dense-schur", "dense-qz" or "sparse"), ``eigen``
        (the eigen-solver's diagnostics), ``n`` (unknowns) and, from
        :func:`state_stability`, the mesh and the matched state.
    """

    success: bool
    status: int
    message: str
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray | None
    growth_rate: float | None
    stable: bool | None
    verdict: str | None
    residual_norm: float
    method: str = "model"
    drive: str | None = None
    info: dict = field(default_factory=dict)
    neutral: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))



def failed_result(message, residual_norm=math.nan, method="fv", drive=None, **info):
    """A stability result without a verdict, with the reason in ``message``."""
    return StabilityResult(False, STATUS_FAILED, message, np.empty(0, complex), None, None, None,
                           None, residual_norm, method, drive, info)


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
                     rel_step: float = 1e-7, eigen_method: str = "auto",
                     dense_limit: int = DENSE_LIMIT, vectors: bool = True) -> StabilityResult:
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
    rel_step : float
        Relative step of the finite-difference Jacobian (models without ``jacobian``).
    eigen_method : {"auto", "dense", "sparse"}
        Passed to :func:`~granflow.solvers.linalg.eigen.rightmost_eigenvalues`
        ("auto": dense up to ``dense_limit`` unknowns, sparse beyond).
    dense_limit : int
        Size limit of the dense eigen-solver under "auto".
    vectors : bool
        Also compute the eigenvectors (``eigenvectors`` is None without them;
        the dense eigenvalues alone cost about a third). A model declaring
        neutral modes always gets them: they tell which eigenvalues are neutral.

    Returns
    -------
    StabilityResult
        It does not raise when the eigen-solver fails: ``success`` is then
        False, ``growth_rate`` and ``verdict`` None.
    """
    if int(n_eigs) < 1:
        raise ValueError(f"n_eigs = {n_eigs!r} is out of range: allowed >= 1")
    if eigen_method not in EIGEN_METHODS:
        raise ValueError(f"eigen_method = {eigen_method!r} is not allowed: choose one of "
                         f"{EIGEN_METHODS}")
    x_star = np.asarray(x_star, dtype=float)
    f0 = np.asarray(model.residual(x_star), dtype=float)
    res_norm = float(np.max(np.abs(f0))) if f0.size else 0.0
    if hasattr(model, "jacobian"):
        J = model.jacobian(x_star)
    else:
        J = finite_difference_jacobian(model.residual, x_star, rel_step=rel_step, f0=f0)
    m = model.mass(x_star)
    if scipy.sparse.issparse(m) or np.ndim(m) == 2:
        if not np.all(np.isfinite(m.data if scipy.sparse.issparse(m) else m)):
            raise ValueError("mass(x) must be finite at the steady state")
    else:
        m = np.asarray(m, dtype=float)
        if np.any(~np.isfinite(m)) or np.any(m <= 0):
            raise ValueError("mass(x) must be finite and positive at the steady state")
    n = J.shape[0]
    directions = declared_neutral_modes(model, x_star)
    extra = 0 if directions is None else directions.shape[1]
    k = min(int(n_eigs) + extra, n if (eigen_method == "dense" or
                                       (eigen_method == "auto" and n <= dense_limit)) else n - 2)
    eig = rightmost_eigenvalues(J, m, k=k, method=eigen_method, dense_limit=dense_limit,
                                vectors=bool(vectors or directions is not None))
    info = dict(eigen_method=eig.method, n=n, eigen=dict(eig.info, message=eig.message))
    if eig.eigenvalues.size == 0:
        return failed_result(f"no eigenvalue: {eig.message}", res_norm, "model", **info)
    w, v = eig.eigenvalues, eig.eigenvectors
    size = getattr(model, "state_size", None)
    if v is not None and size is not None and size < v.shape[0]:     # the state's unknowns
        v = v[:size] / np.maximum(np.max(np.abs(v[:size]), axis=0, keepdims=True), 1e-300)
    neutral = neutral_mask(w, v, directions)
    lead = leading_index(w, neutral)
    if lead is None:
        return failed_result("no eigenvalue but the neutral ones", res_norm, "model", **info)
    g = float(w[lead].real)
    verdict = rate_verdict(g, None, tol=tol)
    status = STATUS_SUCCESS if eig.success else STATUS_NOT_CONVERGED
    msg = f"leading rate {g:.6g} ({eig.method} eigenvalues: {eig.message})"
    if np.any(neutral):
        msg += ("; left out as neutral (declared by the model): " +
                ", ".join(f"{z:.3g}" for z in w[neutral]))
    return StabilityResult(success=bool(eig.success), status=status, message=msg,
                           eigenvalues=w, eigenvectors=v, growth_rate=g,
                           stable=None if verdict == "marginal" else g < -tol, verdict=verdict,
                           residual_norm=res_norm, info=info, neutral=neutral)


def nonlinear_growth_rate(model, x_star, direction, *, amplitude: float = 1e-4,
                          t_end: float | None = None, rate_hint: float | None = None,
                          **run_options) -> dict:
    """Growth rate of a small perturbation measured in a physical-time run.

    The state x* + amplitude Re(v) (v the leading eigenvector, real or complex,
    scaled to unit max-norm) is evolved with ``model.run``. The deviation is
    projected onto the real subspace of the mode, x - x* ~ Re(c(t) v), by least
    squares; |c(t)| grows like exp(Re(sigma) t) whether or not the mode
    oscillates, and the rate is the slope of ln |c| fitted where |c| is still
    within three decades of its start (above the solver's noise floor) and
    after the first tenth of the run (once faster modes have decayed).

    Parameters
    ----------
    rate_hint : float, optional
        Expected |growth rate| (e.g. from :func:`linear_stability`); the run
        then lasts 3/|rate| unless ``t_end`` is given.

    Returns
    -------
    dict with ``rate``, ``times``, ``amplitudes`` (|c|) and ``success``.
    """
    x_star = np.asarray(x_star, dtype=float)
    v = np.asarray(direction, dtype=complex)
    v = v / np.max(np.abs(v))
    if t_end is None:
        if not rate_hint:
            raise ValueError("give t_end or rate_hint")
        t_end = 3.0 / abs(rate_hint)
    out = model.run(t_end, x_star + amplitude * v.real, **run_options)
    times, states = np.asarray(out[0]), out[1]
    basis = np.column_stack((v.real, -v.imag)) if np.any(v.imag != 0) else v.real[:, None]
    amps = []
    for st in states:
        dev = np.asarray(st, dtype=float) - x_star
        coef = np.linalg.lstsq(basis, dev, rcond=None)[0] if np.all(np.isfinite(dev)) else [np.nan]
        amps.append(float(np.hypot(*coef)) if len(coef) == 2 else float(abs(coef[0])))
    amps = np.array(amps)
    sel = (np.isfinite(amps) & (amps > 1e-3 * amps[0]) & (times >= 0.1 * times[-1])
           & (amps < 1e3 * amps[0]))
    if sel.sum() < 3:
        return dict(rate=None, times=times, amplitudes=amps, success=False)
    slope = np.polyfit(times[sel], np.log(amps[sel]), 1)[0]
    return dict(rate=float(slope), times=times, amplitudes=amps, success=True)
