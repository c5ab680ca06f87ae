"""Linear and nonlinear stability of steady states: the sharp-interface reference and the finite-volume model.

Two methods give the leading growth rates of a steady state, J v = sigma M v
with the physical masses:

* ``method="sharp"`` (:func:`granflow.solvers.sharp.sharp_stability`): the
  continuum of the transient model with the bed and the fast flow as two
  domains joined at a moving interface, Chebyshev collocation, linearised
  about the BVP state. Its rates converge to 6-8 digits and it carries its
  own convergence estimate (two degrees); folds of V and extrema of S are
  regular points for it. It is the default wherever a BVP state is at hand.
* ``method="fv"``: the finite-volume model of the transient solver,
  linearised about its own steady state (:func:`linear_stability` with the
  model's coloured finite-difference Jacobian). It describes the dynamics of
  what ``solve(..., method="transient")`` computes, and it is the model of
  the nonlinear physical-time check (``nonlinear=True``). A BVP state is
  first taken onto a mesh fitted to its interface
  (:mod:`granflow.studies.fv_states`).

A model for :func:`linear_stability` is anything with

- ``residual(x) -> ndarray``: the right-hand side F of M(x) dx/dt = F(x);
- ``mass(x) -> ndarray``: the diagonal of the physical mass matrix M (> 0);
- optionally ``jacobian(x)`` returning dF/dx (dense or sparse); otherwise the
  Jacobian is formed by finite differences of ``residual``;
- optionally ``run(t_end, x0, ...)`` returning ``(times, states)`` for the
  physical-time evolution (used by :func:`nonlinear_growth_rate`).

Its eigenvalues come from :func:`granflow.studies.eigen.rightmost_eigenvalues`:
dense (BLAS threads limited) up to a few thousand unknowns, the sparse
shift ladder with its Cayley cross-check beyond.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..scenes.boundaries import DRIVES
from ..solvers.result import STATUS_FAILED, STATUS_NOT_CONVERGED, STATUS_SUCCESS, SteadyState
from .eigen import DENSE_LIMIT, rightmost_eigenvalues
from .eigen import METHODS as EIGEN_METHODS
from .fd_jacobian import central_jacobian
from .fv_states import bvp_state_of, fitted_mesh, fv_state

log = logging.getLogger(__name__)

__all__ = ["StabilityResult", "finite_difference_jacobian", "linear_stability",
           "nonlinear_growth_rate", "model_of", "state_stability", "point_stability", "DRIVES",
           "METHODS", "check_state"]

#: Stability methods: the sharp-interface reference and the finite-volume model.
METHODS = ("sharp", "fv")
#: Default Chebyshev degree of the sharp method in verdicts (its check uses 1.5 times it).
SHARP_N = 16
#: Two rates agree "at twice the resolution" when they differ by at most this fraction.
RESOLUTION_RTOL = 0.1


@dataclass
class StabilityResult:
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
        "stable", "unstable" or "marginal" (|growth_rate| <= tol); None on failure.
    residual_norm : float
        max |F(x*)|: how steady the state analysed actually is.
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

    @property
    def leading_eigenvector(self) -> np.ndarray | None:
        return None if self.eigenvectors is None else self.eigenvectors[:, 0]


def _failed_result(message, residual_norm=math.nan, method="fv", drive=None, **info):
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
                     dense_limit: int = DENSE_LIMIT) -> StabilityResult:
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
        Passed to :func:`~granflow.studies.eigen.rightmost_eigenvalues`
        ("auto": dense up to ``dense_limit`` unknowns, sparse beyond).
    dense_limit : int
        Size limit of the dense eigen-solver under "auto".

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
    m = np.asarray(model.mass(x_star), dtype=float)
    if np.any(~np.isfinite(m)) or np.any(m <= 0):
        raise ValueError("mass(x) must be finite and positive at the steady state")
    if hasattr(model, "jacobian"):
        J = model.jacobian(x_star)
    else:
        J = finite_difference_jacobian(model.residual, x_star, rel_step=rel_step, f0=f0)
    n = x_star.size
    k = min(int(n_eigs), n if (eigen_method == "dense" or
                               (eigen_method == "auto" and n <= dense_limit)) else n - 2)
    eig = rightmost_eigenvalues(J, m, k=k, method=eigen_method, dense_limit=dense_limit)
    info = dict(eigen_method=eig.method, n=n, eigen=dict(eig.info, message=eig.message))
    if eig.eigenvalues.size == 0:
        return _failed_result(f"no eigenvalue: {eig.message}", res_norm, "model", **info)
    w, v = eig.eigenvalues, eig.eigenvectors
    g = float(w[0].real)
    verdict = "marginal" if abs(g) <= tol else ("stable" if g < 0 else "unstable")
    status = STATUS_SUCCESS if eig.success else STATUS_NOT_CONVERGED
    return StabilityResult(success=bool(eig.success), status=status,
                           message=f"leading rate {g:.6g} ({eig.method} eigenvalues: {eig.message})",
                           eigenvalues=w, eigenvectors=v, growth_rate=g,
                           stable=None if verdict == "marginal" else g < -tol, verdict=verdict,
                           residual_norm=res_norm, info=info)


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


def model_of(result, drive: str = "velocity"):
    """The physical-mode finite-volume model of a transient steady state, and its state vector.

    Under ``drive="stress"`` the wall stress is held at the state's S, so the
    same steady state is analysed with a Neumann instead of a slip condition.
    """
    from ..solvers.transient import TransientModel, default_mesh
    if drive not in DRIVES:
        raise ValueError(f"drive = {drive!r} is not allowed: choose one of {DRIVES}")
    if result.method != "transient" or "state" not in result.info:
        raise ValueError("the finite-volume model needs a steady state from method='transient' "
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
    """Adapter giving a transient model an accurate sparse Jacobian of its residual.

    The pattern is that of the solver's coloured one-sided Jacobian; the values
    are coloured central differences (:mod:`granflow.studies.fd_jacobian`),
    whose error does not grow as the mesh is refined.
    """

    def __init__(self, model):
        from ..solvers.transient import jacobian
        self._model = model
        self._jac = jacobian

    def residual(self, x):
        return self._model.residual(x)

    def mass(self, x):
        return self._model.mass(x)

    def jacobian(self, x):
        return central_jacobian(self._model.residual, x, self._jac(self._model, x))

    def run(self, *a, **kw):
        return self._model.run(*a, **kw)


def check_state(state, name: str = "result") -> SteadyState:
    """``state`` if it is a converged SteadyState; otherwise a TypeError or ValueError naming it."""
    if not isinstance(state, SteadyState):
        raise TypeError(f"{name} must be a granflow SteadyState (from granflow.solve), got "
                        f"{type(state).__name__}")
    if not state.success:
        raise ValueError(
            f"{name} is not a converged steady state (method={state.method!r}, "
            f"success=False, status={state.status}, message={state.message!r}): stability is "
            "analysed about a steady state only; solve it to convergence first")
    return state


def _choose(method, state: SteadyState) -> str:
    if method is None:
        return "fv" if state.method == "transient" else "sharp"
    if method not in METHODS:
        raise ValueError(f"method = {method!r} is not allowed: choose one of {METHODS}")
    return method


def state_stability(result, *, method: str | None = None, drive: str = "velocity",
                    n_eigs: int = 6, tol: float = 1e-8, nonlinear: bool = False,
                    amplitude: float = 1e-4, n: int = SHARP_N, dx_fine: float | None = None,
                    fine_depth: float | None = None):
    """Linear stability of a steady state under velocity or stress driving.

    Parameters
    ----------
    result : SteadyState
        A converged steady state (``method="bvp"`` or ``"transient"``).
    method : {"sharp", "fv"}, optional
        Default: "sharp" for a BVP state (the converged reference), "fv" for
        a transient state (the model that produced it). A transient state
        given to "sharp" is first taken to its BVP state (the BVP with delta
        prescribed at its delta as a warm start, then at its V or S); a BVP
        state given to "fv" is first taken onto a mesh fitted to its
        interface (:func:`granflow.studies.fv_states.fv_state`).
    drive : {"velocity", "stress"}
        Wall held at the state's V (the paper's case) or at its S.
    n_eigs : int
        Leading eigenvalues kept, >= 1.
    tol : float
        Rates within +-tol are "marginal".
    nonlinear : bool
        "fv" only: also perturb along the leading eigenvector and measure the
        growth or decay rate in a physical-time run (``info["nonlinear_rate"]``).
    amplitude : float
        Size of that perturbation.
    n : int
        "sharp": Chebyshev degree (the convergence check uses 1.5 n).
    dx_fine, fine_depth : float, optional
        "fv": fine-zone spacing (upper bound, fitted to the interface) and
        depth; a transient state is analysed on its own mesh unless one is given.

    Returns
    -------
    StabilityResult ("fv") or SharpStabilityResult ("sharp")
        Both have success, status, message, method, drive, growth_rate,
        verdict, stable, eigenvalues, eigenvectors, residual_norm and info.

    Raises
    ------
    TypeError
        ``result`` is not a SteadyState (None, say).
    ValueError
        ``result`` did not converge (its message is quoted), or a bad option.
    """
    check_state(result)
    method = _choose(method, result)
    if drive not in DRIVES:
        raise ValueError(f"drive = {drive!r} is not allowed: choose one of {DRIVES}")
    if method == "sharp":
        if nonlinear:
            raise ValueError("nonlinear = True needs method = 'fv' (the run is one of the "
                             "finite-volume model)")
        from ..solvers.sharp import SharpStabilityResult, sharp_stability
        state = result
        if result.method != "bvp":
            state, why = bvp_state_of(result)
            if state is None:
                return SharpStabilityResult(success=False, status=STATUS_FAILED, message=why,
                                            drive=drive, delta=float(result.delta),
                                            V=float(result.V), S=float(result.S))
        return sharp_stability(state, drive=drive, n=n, k=n_eigs, tol=tol)
    tr, info = result, {}
    if result.method != "transient" or dx_fine is not None or fine_depth is not None:
        fv = fv_state(result, dx_fine=dx_fine, fine_depth=fine_depth)
        info.update(fv_solves=fv.attempts, dx_fine=fv.mesh.dx_fine, fine_depth=fv.mesh.fine_depth)
        if not fv.success:
            return _failed_result(fv.message, drive=drive, **info)
        tr = fv.result
        info["solve_drive"] = fv.solve_drive
    model, x = model_of(tr, drive)
    lin = _Linearised(model)
    with np.errstate(all="ignore"):
        res = linear_stability(lin, x, n_eigs=n_eigs, tol=tol)
    res.method, res.drive = "fv", drive
    res.info.update(info, drive=drive, n_cells=model.n, state=tr,
                    dx_fine=float(tr.info["dx_fine"]), fine_depth=float(tr.info["fine_depth"]))
    if nonlinear and res.growth_rate is not None:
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


def _num(x):
    return None if x is None or not math.isfinite(x) else float(x)


def _summary(res, state: SteadyState) -> dict[str, Any]:
    """The JSON-ready verdict of one analysis."""
    g = res.growth_rate
    d = dict(method=res.method, drive=res.drive, success=bool(res.success),
             stable=res.stable if g is not None else None, growth_rate=_num(g),
             verdict=res.verdict if g is not None else None, message=res.message,
             eigenvalues=[[float(z.real), float(z.imag)] for z in res.eigenvalues],
             delta=float(state.delta), S=float(state.S), V=float(state.V))
    if res.method == "sharp":
        d.update(rate_error=_num(res.rate_error), converged=bool(res.converged), n=list(res.n))
    else:
        tr = res.info.get("state")
        d.update(rate_error=None, n=int(res.info.get("n", 0)),
                 eigen_method=res.info.get("eigen_method"),
                 residual_norm=_num(res.residual_norm),
                 dx_fine=_num(res.info.get("dx_fine")), fine_depth=_num(res.info.get("fine_depth")),
                 solve_drive=res.info.get("solve_drive"))
        if tr is not None:
            d.update(delta_discrete=float(tr.delta), S_discrete=float(tr.S),
                     V_discrete=float(tr.V))
    return d


def point_stability(state, *, method: str = "sharp", drive: str = "velocity",
                    check_resolution: bool = False, n_eigs: int = 3, tol: float = 1e-8,
                    n: int = SHARP_N, dx_fine: float | None = None,
                    fine_depth: float | None = None) -> dict[str, Any]:
    """The stability verdict of one steady state, as a JSON-ready dict (used by ``branch``).

    Parameters
    ----------
    state : SteadyState
        A converged steady state (from the BVP, say; delta = 0 included).
    method : {"sharp", "fv"}
        "sharp" (default): the sharp-interface reference, converged to about
        1e-6 at n = 16 and regular at folds. "fv": the finite-volume model,
        on a mesh whose fine zone follows delta (spacing <= delta/32 down to
        0.001 and not above 0.1, the interface at a fixed place in its cell),
        with its steady state matched to the given one (delta within
        max(dx/4, 0.1 delta), S within 1e-3), or no verdict.
    drive : {"velocity", "stress"}
        Wall held at the state's V (the paper's case) or at its S.
    check_resolution : bool
        Repeat at twice the resolution ("fv": half the spacing, "sharp": twice
        the degree); ``resolution_converged`` says whether the two rates agree
        within 10 % and give the same verdict.
    n_eigs : int
        Leading eigenvalues kept.
    tol : float
        Rates within +-tol are "marginal".
    n : int
        "sharp": Chebyshev degree.
    dx_fine, fine_depth : float, optional
        "fv": largest fine-zone spacing and depth of the fine zone
        (:func:`granflow.studies.fv_states.fitted_mesh`).

    Returns
    -------
    dict
        ``method``, ``drive``, ``success``, ``stable`` (bool, or None when no
        verdict), ``growth_rate``, ``verdict`` ("stable", "unstable",
        "marginal" or None), ``message``, ``eigenvalues`` (list of [re, im]),
        ``delta``, ``S``, ``V`` (of the given state), ``rate_error`` (sharp:
        the difference between its two degrees), ``seconds``; "fv" also
        ``delta_discrete``, ``S_discrete``, ``V_discrete``, ``n`` (unknowns),
        ``dx_fine``, ``fine_depth``, ``solve_drive``, ``eigen_method``,
        ``residual_norm``; with ``check_resolution`` also ``growth_rate_2x``,
        ``verdict_2x``, ``rate_difference`` and ``resolution_converged``.
    """
    t0 = time.perf_counter()
    check_state(state, "state")
    if method not in METHODS:
        raise ValueError(f"method = {method!r} is not allowed: choose one of {METHODS}")
    kw = dict(method=method, drive=drive, n_eigs=n_eigs, tol=tol, n=n, dx_fine=dx_fine,
              fine_depth=fine_depth)
    with np.errstate(all="ignore"):
        res = state_stability(state, **kw)
        out = _summary(res, state)
        if check_resolution:
            if method == "sharp":
                kw["n"] = 2 * n
            else:
                dx = res.info.get("dx_fine") or fitted_mesh(state.delta, dx_fine).dx_fine
                kw["dx_fine"] = 0.5 * dx
            fine = _summary(state_stability(state, **kw), state)
            g1, g2 = out["growth_rate"], fine["growth_rate"]
            diff = None if g1 is None or g2 is None else abs(g2 - g1)
            same = (diff is not None and diff <= RESOLUTION_RTOL * max(abs(g1), abs(g2))
                    and fine["verdict"] == out["verdict"])
            out.update(growth_rate_2x=g2, verdict_2x=fine["verdict"], rate_difference=diff,
                       resolution_converged=bool(same), resolution_2x=fine.get("dx_fine")
                       if method == "fv" else 2 * n)
            if g2 is None:
                out["message"] += f"; at twice the resolution: {fine['message']}"
    out["seconds"] = time.perf_counter() - t0
    return out
