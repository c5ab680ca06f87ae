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
  (:mod:`granflow.studies.stability.fv_states`).

The model-level machinery (:func:`linear_stability`, :func:`nonlinear_growth_rate`,
:class:`StabilityResult`) is in :mod:`granflow.studies.stability.linear`, the matching of
finite-volume states to BVP states in :mod:`granflow.studies.stability.fv_states`; both
are re-exported here.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Any

import numpy as np

from ...scenes.boundaries import DRIVES, check_layout
from ...solvers.linalg.fd_jacobian import central_jacobian
from ...solvers.linalg.modes import declared_neutral_modes, is_converged, rate_verdict
from ...solvers.result import STATUS_FAILED, SteadyState, time_frame
from .fv_states import bvp_state_of, fitted_mesh, fv_state
from .linear import (
    StabilityResult,
    failed_result,
    finite_difference_jacobian,
    linear_stability,
    nonlinear_growth_rate,
)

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
#: Largest Chebyshev degree a verdict that is not converged is raised to.
SHARP_N_MAX = 80
#: Absolute resolution of a rate (the sharp method's convergence floor, ``atol``).
RATE_ATOL = 1e-6


def model_of(result, drive: str = "velocity"):
    """The physical-mode finite-volume model of a transient steady state, and its state vector.

    Under ``drive="stress"`` the wall stress is held at the state's S, so the
    same steady state is analysed with a Neumann instead of a slip condition.
    """
    from ...solvers.transient import TransientModel, default_mesh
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
    if sc.options.bed_response == "frozen":   # kappa_b held at its value in this state
        model.freeze_bed(x)
    return model, x


class _Linearised:
    """Adapter giving a transient model an accurate sparse Jacobian of its residual.

    The pattern is that of the solver's coloured one-sided Jacobian; the values
    are coloured central differences (:mod:`granflow.solvers.linalg.fd_jacobian`),
    whose error does not grow as the mesh is refined.
    """

    def __init__(self, model):
        from ...solvers.transient import frames, jacobian
        self._model = model
        self._jac = jacobian
        self._frames = frames
        self.dilatant = model.opt.frame == "dilatant"
        self.state_size = model.size
        self._M = None

    def residual(self, x):
        return self._model.residual(x)

    def mass(self, x):
        if self.dilatant:             # the dilatant frame's (sparse) mass, built with its Jacobian
            if self._M is None:
                self.jacobian(x)
            return self._M
        return self._model.mass(x)

    def jacobian(self, x):
        J = central_jacobian(self._model.residual, x, self._jac(self._model, x))
        if self.dilatant:             # with the face sums and the fixed wall's position appended
            J, self._M = self._frames.linearised(self._model, x, J)
        return J

    def run(self, *a, **kw):
        return self._model.run(*a, **kw)

    def neutral_modes(self, x):
        """The model's declared neutral directions (:mod:`granflow.solvers.linalg.modes`)."""
        return declared_neutral_modes(self._model, x)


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
                    fine_depth: float | None = None, vectors: bool = True):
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
        interface (:func:`granflow.studies.stability.fv_states.fv_state`).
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
    vectors : bool
        Also compute the eigenvectors. "sharp": without them (what a verdict
        does) the finer degree's eigenvalues are those next to the first
        degree's leading one (``sharp_stability(..., check="near")``), at
        about a third of the cost of all of them with vectors. "fv":
        ``eigenvectors`` is None without them, unless the frame declares
        neutral modes or ``nonlinear`` asks for the leading one.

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
        from ...solvers.sharp import SharpStabilityResult, sharp_stability
        state, why = result, None
        if result.method != "bvp":
            state, why = bvp_state_of(result)
        if state is not None and state.info.get("regime") == "no-bed":
            state, why = None, ("the state has no bed (the fast flow fills the gap): the "
                                "sharp model joins a fast flow to a bed and does not describe "
                                "it; method 'fv' does")
        if state is None:
            return SharpStabilityResult(success=False, status=STATUS_FAILED, message=why,
                                        drive=drive, delta=float(result.delta),
                                        V=float(result.V), S=float(result.S))
        return sharp_stability(state, drive=drive, n=n, k=n_eigs, tol=tol, vectors=vectors,
                               check="dense" if vectors else "near")
    check_layout(result.scene, "fv")
    tr, info = result, {}
    if result.method != "transient" or dx_fine is not None or fine_depth is not None:
        fv = fv_state(result, dx_fine=dx_fine, fine_depth=fine_depth)
        info.update(fv_solves=fv.attempts, dx_fine=fv.mesh.dx_fine, fine_depth=fv.mesh.fine_depth)
        if not fv.success:
            return failed_result(fv.message, drive=drive, **info)
        tr = fv.result
        info["solve_drive"] = fv.solve_drive
    model, x = model_of(tr, drive)
    lin = _Linearised(model)
    with np.errstate(all="ignore"):
        res = linear_stability(lin, x, n_eigs=n_eigs, tol=tol, vectors=vectors or nonlinear)
    res.method, res.drive = "fv", drive
    res.info.update(info, drive=drive, n_cells=model.n, state=tr, frame=time_frame(tr.scene),
                    dx_fine=float(tr.info["dx_fine"]), fine_depth=float(tr.info["fine_depth"]))
    if nonlinear and res.growth_rate is not None:
        sigma = res.leading_eigenvalue
        rate = abs(sigma.real) if sigma.real != 0 else 1.0
        t_end = 3.0 / rate
        fastest = max(rate, abs(sigma.imag))
        # implicit Euler measures -ln(1 - sigma dt)/dt: steps of 0.02/|sigma| bias it by ~1 %
        nl = nonlinear_growth_rate(lin, x, res.leading_eigenvector, amplitude=amplitude,
                                   t_end=t_end, dt0=0.002 / fastest, dt_max=0.02 / fastest,
                                   t_eval=np.linspace(0.0, t_end, 120), max_steps=20000)
        res.info["nonlinear_rate"] = nl["rate"]
        res.info["nonlinear_success"] = nl["success"]
    return res


def _num(x):
    return None if x is None or not math.isfinite(x) else float(x)


def _summary(res, state: SteadyState, tol: float) -> dict[str, Any]:
    """The JSON-ready verdict of one analysis."""
    g = res.growth_rate
    lead = res.leading_eigenvalue if g is not None else None
    neutral = res.neutral if res.neutral.size == res.eigenvalues.size else np.zeros(0, bool)
    d = dict(method=res.method, drive=res.drive, success=bool(res.success),
             stable=res.stable if g is not None else None, growth_rate=_num(g),
             verdict=res.verdict if g is not None else None, message=res.message,
             eigenvalues=[[float(z.real), float(z.imag)] for z in res.eigenvalues],
             leading_eigenvalue=None if lead is None else [float(lead.real), float(lead.imag)],
             frequency=None if lead is None else abs(float(lead.imag)),
             neutral_eigenvalues=[[float(z.real), float(z.imag)] for z in res.eigenvalues[neutral]],
             delta=float(state.delta), S=float(state.S), V=float(state.V), tol=float(tol),
             frame=time_frame(state.scene))
    if res.method == "sharp":
        d.update(rate_error=_num(res.rate_error), rate_uncertainty=_num(res.rate_error),
                 converged=bool(res.converged), n=list(res.n))
    else:
        tr = res.info.get("state")
        d.update(rate_error=None, rate_uncertainty=None, converged=None,
                 n=int(res.info.get("n", 0)), eigen_method=res.info.get("eigen_method"),
                 residual_norm=_num(res.residual_norm),
                 dx_fine=_num(res.info.get("dx_fine")), fine_depth=_num(res.info.get("fine_depth")),
                 solve_drive=res.info.get("solve_drive"))
        if tr is not None:
            d.update(delta_discrete=float(tr.delta), S_discrete=float(tr.S),
                     V_discrete=float(tr.V))
    return d


def _seen(out: dict) -> dict[str, Any]:
    """One entry of ``rates_seen``: the resolution, the rate and its error."""
    res = dict(n=out["n"]) if out["method"] == "sharp" else dict(dx_fine=out.get("dx_fine"))
    return dict(res, growth_rate=out["growth_rate"], rate_error=out.get("rate_error"),
                verdict=out["verdict"])


def _sharp_ladder(state, kw: dict, out: dict, seen: list) -> dict:
    """Raise the degree (n -> 1.5 n, up to SHARP_N_MAX) while the verdict is "not converged"."""
    n = kw["n"]
    while out["verdict"] == "not converged" and round(1.5 * n) <= SHARP_N_MAX:
        n = int(round(1.5 * n))
        log.info("sharp verdict not converged (rate %s +- %s): degree raised to %d",
                 out["growth_rate"], out["rate_error"], n)
        out = _summary(state_stability(state, **dict(kw, n=n)), state, kw["tol"])
        seen.append(_seen(out))
    return out


def _compare(out: dict, fine: dict, method: str, tol: float) -> dict:
    """``out`` with the check at a finer resolution: the difference is the rate's uncertainty (fv)."""
    g1, g2 = out["growth_rate"], fine["growth_rate"]
    diff = None if g1 is None or g2 is None else abs(g2 - g1)
    same = (diff is not None and diff <= RESOLUTION_RTOL * max(abs(g1), abs(g2))
            and fine["verdict"] == out["verdict"])
    out = dict(out, growth_rate_2x=g2, verdict_2x=fine["verdict"], rate_difference=diff,
               resolution_converged=bool(same),
               resolution_2x=fine.get("dx_fine") if method == "fv" else fine["n"][0])
    if g2 is None:
        out["message"] += f"; at twice the resolution: {fine['message']}"
    elif method == "fv":
        conv = is_converged(g1, diff, rtol=RESOLUTION_RTOL, atol=RATE_ATOL)
        out.update(rate_error=diff, rate_uncertainty=diff, converged=conv,
                   verdict=rate_verdict(g1, diff, tol=tol, converged=conv))
        out["stable"] = None if out["verdict"] not in ("stable", "unstable") else \
            out["verdict"] == "stable"
    return out


def point_stability(state, *, method: str = "sharp", drive: str = "velocity",
                    check_resolution: bool = False, n_eigs: int = 3, tol: float = 1e-8,
                    n: int = SHARP_N, dx_fine: float | None = None,
                    fine_depth: float | None = None) -> dict[str, Any]:
    """The stability verdict of one steady state, as a JSON-ready dict (used by ``branch``).

    Every converged state gets a verdict or the reason why not (``verdict``
    None and ``message``; a state without bed by the sharp method, say).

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
        within 10 % and give the same verdict. For "fv" the difference is the
        rate's uncertainty (without the check it is not estimated).
    n_eigs : int
        Leading eigenvalues kept.
    tol : float
        Rates within +-tol never get a sign.
    n : int
        "sharp": Chebyshev degree.
    dx_fine, fine_depth : float, optional
        "fv": largest fine-zone spacing and depth of the fine zone
        (:func:`granflow.studies.stability.fv_states.fitted_mesh`).

    Returns
    -------
    dict
        ``method``, ``drive``, ``success``, ``stable`` (bool, or None when no
        verdict), ``growth_rate``, ``verdict`` ("stable", "unstable",
        "marginal", "not converged" or None; see
        :func:`granflow.solvers.linalg.modes.rate_verdict`), ``message``,
        ``eigenvalues`` (list of [re, im]), ``leading_eigenvalue`` (that of
        the rate), ``frequency`` (its |Im|), ``neutral_eigenvalues`` (modes
        the model declares neutral, left out), ``delta``, ``S``, ``V`` (of
        the given state), ``frame`` (the time-dependent frame of the rate:
        frame, bed_response, neutral_mode;
        :func:`granflow.solvers.result.time_frame`), ``rate_error`` (sharp:
        the difference between its two degrees; fv: between the two spacings
        of the check, else None),
        ``rate_uncertainty`` (what the verdict weighs |rate| against),
        ``converged``, ``tol``, ``seconds``; "fv" also ``delta_discrete``,
        ``S_discrete``, ``V_discrete``, ``n`` (unknowns), ``dx_fine``,
        ``fine_depth``, ``solve_drive``, ``eigen_method``,
        ``residual_norm``; with ``check_resolution`` also ``growth_rate_2x``,
        ``verdict_2x``, ``rate_difference`` and ``resolution_converged``.
        Where the sharp verdict was "not converged" at degree n, the degree
        is raised (1.5 n each time, up to 80); ``rates_seen`` then lists
        each degree's rate, and a verdict still "not converged" says so.
    """
    t0 = time.perf_counter()
    check_state(state, "state")
    if method not in METHODS:
        raise ValueError(f"method = {method!r} is not allowed: choose one of {METHODS}")
    kw = dict(method=method, drive=drive, n_eigs=n_eigs, tol=tol, n=n, dx_fine=dx_fine,
              fine_depth=fine_depth, vectors=False)    # a verdict needs the eigenvalues alone
    with np.errstate(all="ignore"):
        res = state_stability(state, **kw)
        out = _summary(res, state, tol)
        seen = [_seen(out)]
        if method == "sharp":
            out = _sharp_ladder(state, kw, out, seen)
        raised = len(seen) > 1
        if check_resolution:
            if method == "sharp":
                fine_kw = dict(kw, n=2 * out["n"][0])
            else:
                dx = res.info.get("dx_fine") or fitted_mesh(state.delta, dx_fine).dx_fine
                fine_kw = dict(kw, dx_fine=0.5 * dx)
            fine = _summary(state_stability(state, **fine_kw), state, tol)
            out = _compare(out, fine, method, tol)
            seen.append(_seen(fine))
    if raised or out["verdict"] == "not converged":
        out["rates_seen"] = seen
    if out["verdict"] == "not converged":
        out["message"] = ("not converged: the rate's uncertainty is as large as the rate at "
                          "every resolution tried (" + ", ".join(
                              f"{_res_text(q)}: {q['growth_rate']:.6g}"
                              + (f" +- {q['rate_error']:.2g}" if q.get("rate_error") is not None
                                 else "")
                              for q in seen if q["growth_rate"] is not None) + ")")
    out["seconds"] = time.perf_counter() - t0
    return out


def _res_text(q: dict) -> str:
    if "n" in q:
        return f"n = {q['n'][0]}/{q['n'][1]}"
    return f"dx = {q['dx_fine']:.3g}"
