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
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

from ..scenes.boundaries import DRIVES

log = logging.getLogger(__name__)

__all__ = ["StabilityResult", "finite_difference_jacobian", "linear_stability",
           "nonlinear_growth_rate", "model_of", "state_stability", "point_stability", "DRIVES"]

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
        return dict(rate=math.nan, times=times, amplitudes=amps, success=False)
    slope = np.polyfit(times[sel], np.log(amps[sel]), 1)[0]
    return dict(rate=float(slope), times=times, amplitudes=amps, success=True)


def model_of(result, drive: str = "velocity"):
    """The physical-mode finite-volume model of a transient steady state, and its state vector.

    Under ``drive="stress"`` the wall stress is held at the state's S, so the
    same steady state is analysed with a Neumann instead of a slip condition.
    """
    from ..solvers.transient import TransientModel, default_mesh
    if drive not in DRIVES:
        raise ValueError(f"drive = {drive!r} is not allowed: choose one of {DRIVES}")
    if result.method != "transient" or "state" not in result.info:
        raise ValueError("state_stability needs a steady state from method='transient' "
                         "(solve with granflow.solve(scene, method='transient'))")
    sc = result.scene
    mesh = default_mesh(sc, fine_depth=result.info["fine_depth"], dx_fine=result.info["dx_fine"])
    model = TransientModel(sc, mesh, mode="physical", bottom=result.info.get("bottom", "bed"),
                           drive=drive, S=result.S if drive == "stress" else None)
    x = np.asarray(result.info["state"], dtype=float)
    if x.shape != (model.size,):
        raise ValueError("the state of the result does not fit its mesh")
    return model, x


class _Linearised:
    """Adapter giving a transient model the sparse coloured Jacobian of its residual."""

    def __init__(self, model):
        from ..solvers.transient import jacobian
        self._model = model
        self._jac = jacobian

    def residual(self, x):
        return self._model.residual(x)

    def mass(self, x):
        return self._model.mass(x)

    def jacobian(self, x):
        return self._jac(self._model, x)

    def run(self, *a, **kw):
        return self._model.run(*a, **kw)


def state_stability(result, *, drive: str = "velocity", n_eigs: int = 6, tol: float = 1e-8,
                    nonlinear: bool = False, amplitude: float = 1e-4) -> StabilityResult:
    """Linear stability of a transient steady state under velocity or stress driving.

    Parameters
    ----------
    result : SteadyState
        A converged ``method="transient"`` state.
    drive : {"velocity", "stress"}
        Wall held at the state's V (the paper's case) or at its S.
    nonlinear : bool
        Also perturb along the leading eigenvector and measure the growth or
        decay rate in a physical-time run (``info["nonlinear_rate"]``).
    """
    model, x = model_of(result, drive)
    lin = _Linearised(model)
    res = linear_stability(lin, x, n_eigs=n_eigs, tol=tol)
    res.info.update(drive=drive, n_cells=model.n)
    if nonlinear:
        sigma = res.eigenvalues[0]
        rate = abs(sigma.real) if sigma.real != 0 else 1.0
        t_end = 3.0 / rate
        fastest = max(rate, abs(sigma.imag))
        # implicit Euler measures -ln(1 - sigma dt)/dt: steps of 0.02/|sigma| bias it by ~1 %
        nl = nonlinear_growth_rate(lin, x, res.eigenvectors[:, 0], amplitude=amplitude,
                                   t_end=t_end, dt0=0.002 / fastest, dt_max=0.02 / fastest,
                                   t_eval=np.linspace(0.0, t_end, 120), max_steps=20000)
        res.info["nonlinear_rate"] = nl["rate"]
        res.info["nonlinear_success"] = nl["success"]
    return res


def point_stability(state, *, check_resolution: bool = False, n_eigs: int = 3,
                    tol: float = 1e-8, match_tol: float = 0.05,
                    drive: str = "velocity") -> dict[str, Any]:
    """Linear stability of one steady state (wall driven at its V, or at its S).

    The state is taken onto the finite-volume model of the transient solver
    (``solve_transient`` warm-started from it, which converges to the nearby
    discrete steady state), and that model, with its physical mass matrix, is
    linearised there (:func:`linear_stability`, with
    the model's coloured finite-difference Jacobian).

    Parameters
    ----------
    state : SteadyState
        A converged steady state (from the BVP, say).
    check_resolution : bool
        Repeat at twice the resolution (half the fine-zone spacing) and report
        whether the verdict is the same.
    n_eigs : int
        Leading eigenvalues kept.
    tol : float
        Growth rates within +-tol are "marginal".
    match_tol : float
        The discrete state must have delta within max(match_tol, 5 %) of the
        given state's, or the verdict is withheld (it would belong to another state).
    drive : {"velocity", "stress"}
        Linearise with the wall held at the state's V (the paper's case) or at
        its wall stress S (a slider pulled by a given force).

    Returns
    -------
    dict
        ``stable`` (bool, or None when no verdict), ``growth_rate``,
        ``verdict`` ("stable", "unstable", "marginal" or None), ``eigenvalues``
        (list of [re, im]), ``delta_discrete``, ``n`` (unknowns), ``seconds``,
        ``message``; with ``check_resolution`` also ``growth_rate_2x``,
        ``verdict_2x`` and ``resolution_converged``.
    """
    from ..solvers.transient import solve_transient

    t0 = time.perf_counter()
    if state is None or not getattr(state, "success", False):
        return dict(stable=None, growth_rate=None, verdict=None,
                    message="no converged state to analyse", seconds=0.0)

    def one(dx_fine=None):
        kw = {} if dx_fine is None else dict(dx_fine=dx_fine)
        tr = solve_transient(state.scene, initial=state, **kw)
        if not tr.success:
            return None, f"the finite-volume model did not converge near the state: {tr.message}"
        d_ok = abs(tr.delta - state.delta) <= max(match_tol, 0.05 * state.delta)
        if not d_ok:
            return None, (f"the finite-volume model converged to another state (delta "
                          f"{tr.delta:.4g} instead of {state.delta:.4g})")
        ls = state_stability(tr, drive=drive, n_eigs=n_eigs, tol=tol)
        return (ls, tr), "ok"

    with np.errstate(all="ignore"):
        out, msg = one()
        if out is None:
            return dict(stable=None, growth_rate=None, verdict=None, message=msg,
                        seconds=time.perf_counter() - t0)
        ls, tr = out
        res = dict(stable=None if ls.verdict == "marginal" else bool(ls.stable),
                   growth_rate=float(ls.growth_rate), verdict=ls.verdict,
                   eigenvalues=[[float(w.real), float(w.imag)] for w in ls.eigenvalues],
                   delta_discrete=float(tr.delta), n=int(ls.info.get("n", 0)),
                   residual_norm=float(ls.residual_norm), message="ok")
        if check_resolution:
            out2, msg2 = one(0.5 * tr.info["dx_fine"])
            if out2 is None:
                res.update(growth_rate_2x=None, verdict_2x=None, resolution_converged=False,
                           message=f"at twice the resolution: {msg2}")
            else:
                ls2 = out2[0]
                res.update(growth_rate_2x=float(ls2.growth_rate), verdict_2x=ls2.verdict,
                           resolution_converged=ls2.verdict == ls.verdict)
    res["seconds"] = time.perf_counter() - t0
    return res
