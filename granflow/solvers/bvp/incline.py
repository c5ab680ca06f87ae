"""The incline by the BVP: the whole layer at once, with continuation in H where needed.

:func:`solve_incline` is what :func:`granflow.solve_bvp` calls for a scene
with a free surface. The problem is :class:`.incline_problem.InclineProblem`
(the pressure coordinate, in which the surface is a regular end).

Strategy (every loop bounded)
-----------------------------
1. An angle outside the window of steady flow ends at once in a result with
   success False naming the window (:meth:`Inclined.no_steady_flow`).
2. A warm start (``guess``: a BVP result of an incline, at a neighbouring
   theta or H), its nodes resampled and its heights rescaled to H.
3. The cold guess of the uniform core continued over the layer.
4. Failing both: continuation in H from :data:`START_DEPTHS`, where the
   cold guess converges, to the target H, with steps that shrink on failure
   (at most :data:`MAX_STEPS` solves and :data:`MAX_SECONDS` of wall time).

A converged solution counts only as a flowing state: finite, T > 0 with
ln T above :data:`STATIC_LOG_T` relative to the core's temperature at the
base (the layer at rest, T = 0, also solves the equations, and cold guesses
of thin layers can fall onto it), 0 < nu < nu_c, u rising from the base.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np
from scipy.integrate import solve_bvp as scipy_solve_bvp

from ...physics import incline
from ...scenes.base import Scene
from ..result import STATUS_FAILED, STATUS_NOT_CONVERGED, STATUS_SUCCESS, SteadyState
from .incline_problem import SINGULAR, InclineProblem

log = logging.getLogger(__name__)

__all__ = ["solve_incline", "START_DEPTHS", "MAX_STEPS", "MAX_SECONDS", "STATIC_LOG_T"]

#: Depths from which a continuation in H starts, tried in turn.
START_DEPTHS = (20.0, 40.0, 10.0, 80.0)
#: Bound on the solves of one continuation in H.
MAX_STEPS = 80
#: ln(T_base / T_core(base)) below which a converged state is the layer at rest.
STATIC_LOG_T = -12.0 * math.log(10.0)
#: Wall-time budget of one solve (the continuation stops when it runs out).
MAX_SECONDS = 60.0
#: Node budget of the intermediate solves of a continuation.
_STEP_NODES = 5000
#: The smallest step of the continuation, as a ratio of depths.
_MIN_STEP = 1.01
#: A warm start hands on at most this many nodes (solve_bvp only ever adds nodes).
_WARM_NODES = 201


def solve_incline(scene: Scene, *, guess: SteadyState | None = None, tol: float = 1e-6,
                  max_nodes: int = 20000, t0: float | None = None,
                  warm_only: bool = False, window: bool = True) -> SteadyState:
    """Steady flow of an inclined scene by the BVP over the whole layer.

    Parameters
    ----------
    scene : Inclined
        A scene with a free surface above a rigid bumpy base.
    guess : SteadyState, optional
        A previous BVP result of an inclined scene (warm start).
    tol, max_nodes
        Of :func:`scipy.integrate.solve_bvp` (``BVPOptions``).
    warm_only : bool
        With ``guess``: only the warm start (a continuation step that must
        stay on its branch; the trace of :func:`granflow.branch`).
    window : bool
        Refuse an angle outside the window of steady flow (default). False
        solves there too, for a study: a finite layer can flow a little below
        theta_min, where the base supplies the energy that no uniform core
        would (the validation measures how far).

    Returns
    -------
    SteadyState
        ``delta`` = H (the whole layer flows), ``S`` the shear stress at the
        base p(0) tan(theta), ``u_slip`` the slip u(0) of (11) at the base;
        ``info`` holds ``solution`` (the nodes, values and slopes of the
        collocation, and P), ``nodes``, ``route`` ("warm", "cold" or
        "continuation from H = ...") and ``solves``.
    """
    t0 = time.perf_counter() if t0 is None else t0
    why = scene.no_steady_flow() if window else None
    if why is not None:
        return _failure(scene, t0, STATUS_FAILED, why)
    if not window and guess is None:
        raise ValueError("window = False needs a guess (a flowing state inside the window to "
                         "continue from): the cold guesses are the window's uniform core")
    prob = InclineProblem(scene)
    solves = 0
    with np.errstate(all="ignore"):
        warm = _warm(prob, guess)
        if warm is not None:
            sol = _run(prob, *warm, tol, max_nodes)
            solves += 1
            if _flowing(prob, sol):
                return _result(prob, sol, t0, "warm", solves)
            if warm_only:
                return _failure(scene, t0, STATUS_FAILED, f"the warm start did not converge to a "
                                f"flowing state ({sol.message})", solves=solves)
        sol = _run(prob, *prob.guess(), tol, max_nodes)
        solves += 1
        if _flowing(prob, sol):
            return _result(prob, sol, t0, "cold", solves)
        reached = None
        for H0 in START_DEPTHS:
            if H0 == scene.h:
                continue
            start = InclineProblem(scene.replace(H=H0))
            sol0 = _run(start, *start.guess(), tol, max_nodes)
            solves += 1
            if not _flowing(start, sol0):
                continue
            sol, reached, n = _continue_in_H(scene, sol0, H0, tol, max_nodes, t0 + MAX_SECONDS)
            solves += n
            if sol is not None:
                return _result(prob, sol, t0, f"continuation from H = {H0:g}", solves)
            break
    if reached is None:
        return _failure(scene, t0, STATUS_FAILED, "no flowing steady state found: neither the cold "
                        f"guess at H = {scene.h:g} nor at H = {', '.join(f'{h:g}' for h in START_DEPTHS)} "
                        f"converged to one ({sol.message if sol is not None else 'no solve'})",
                        solves=solves)
    return _failure(scene, t0, STATUS_NOT_CONVERGED,
                    f"no flowing steady state found at H = {scene.h:g}: the branch continued in H "
                    f"from a flowing state could not be followed beyond H = {reached:.6g} (where "
                    "it ends or turns: granflow.branch over H traces it)", solves=solves,
                    reached_H=reached)


def _run(prob: InclineProblem, x, Y, par, tol, max_nodes):
    return scipy_solve_bvp(prob.rhs, prob.bc, x, Y, p=par, S=SINGULAR, tol=tol, max_nodes=max_nodes)


def _flowing(prob: InclineProblem, sol) -> bool:
    """A converged flowing state (not the layer at rest, not a non-physical iterate)."""
    if sol is None or sol.status != 0 or not np.all(np.isfinite(sol.y)) or not np.isfinite(sol.p[0]):
        return False
    P = math.exp(float(sol.p[0]))
    st = prob.local(P, sol.x, sol.y[2])
    sc = prob.scene
    # T/p of the uniform core (outside the window, a study's continuation: that of a dense state)
    Tp = float(incline.core_temperature_per_pressure(math.radians(sc.theta), sc.material,
                                                     sc.options)) if sc.in_window else 1e-2
    T_ref = max(Tp * P, 1e-300)
    return bool(sol.y[2, -1] - math.log(T_ref) > STATIC_LOG_T and np.all(st["nu"] < prob.mat.nu_c)
                and np.all(np.diff(sol.y[1]) <= 1e-12 * max(abs(sol.y[1, 0]), 1e-300))
                and sol.y[1, -1] > 0 and np.all(np.diff(sol.y[0]) < 0))


def _warm(prob: InclineProblem, guess):
    """(x, Y, par) from a BVP result of an incline, rescaled to this H; else None."""
    st = guess.info.get("solution") if isinstance(guess, SteadyState) else None
    if st is None or guess.method != "bvp" or not guess.success or "sigma" not in st:
        return None
    x, Y = np.asarray(st["sigma"], float), np.array(st["Y"], dtype=float)
    if x.size > _WARM_NODES:
        xn = np.linspace(0.0, 1.0, _WARM_NODES)
        Y = np.vstack([np.interp(xn, x, row) for row in Y])
        x = xn
    ratio = prob.H / float(Y[0, 0])
    Y[0] *= ratio
    # the core's p and u scale as H and H^3/2, T as p
    Y[2] += math.log(ratio)
    Y[1] *= ratio ** 1.5
    return x, Y, np.array([math.log(st["P"] * ratio)])


def _continue_in_H(scene: Scene, sol, H0: float, tol, max_nodes, deadline: float):
    """From the flowing state ``sol`` at H0 to the scene's H in geometric steps (bounded).

    Returns (solution or None, the last H reached, solves).
    """
    target, H, step = scene.h, H0, 1.5
    solves = 0
    for _ in range(MAX_STEPS):
        if time.perf_counter() > deadline:
            return None, H, solves
        up = target > H
        Hn = min(H * step, target) if up else max(H / step, target)
        prob = InclineProblem(scene.replace(H=Hn))
        x, Y, par = _resampled(sol)
        ratio = Hn / H
        Y[0] *= ratio
        Y[1] *= ratio ** 1.5
        Y[2] += math.log(ratio)
        last = Hn == target
        new = _run(prob, x, Y, par + math.log(ratio), tol, max_nodes if last else _STEP_NODES)
        solves += 1
        if _flowing(prob, new):
            sol, H = new, Hn
            if last:
                return sol, H, solves
            step = min(step * 1.3, 2.0)
        else:
            step = 1.0 + 0.5 * (step - 1.0)
            if step < _MIN_STEP:
                return None, H, solves
    return None, H, solves


def _resampled(sol):
    x, Y = sol.x, sol.y
    if x.size > _WARM_NODES:
        xn = np.linspace(0.0, 1.0, _WARM_NODES)
        Y = np.vstack([np.interp(xn, x, row) for row in Y])
        x = xn
    return x, Y.copy(), sol.p.copy()


def _result(prob: InclineProblem, sol, t0, route, solves) -> SteadyState:
    P = math.exp(float(sol.p[0]))
    prof = prob.profiles(sol.x, sol.y, sol.yp, P)
    u0, Q0, u_B, _ = prob.base_values(float(sol.y[2, -1]), P)
    info = dict(mode="incline", route=route, solves=solves, nodes=int(sol.x.size),
                bvp_message=sol.message, regime="no-bed", P=P,
                solution=dict(sigma=sol.x.copy(), Y=sol.y.copy(), yp=sol.yp.copy(), P=P))
    sc = prob.scene
    return SteadyState(success=True, status=STATUS_SUCCESS,
                       message=f"converged ({route}; {sol.x.size} nodes)", method="bvp", scene=sc,
                       delta=sc.h, S=P * sc.slope, u_slip=u_B, y=prof["y"], u=prof["u"],
                       nu=prof["nu"], T=prof["T"], Q=prof["Q"], p=prof["p"], log_T=prof["log_T"],
                       seconds=time.perf_counter() - t0, info=info)


def _failure(scene, t0, status, message, **info) -> SteadyState:
    return SteadyState(success=False, status=status, message=message, method="bvp", scene=scene,
                       seconds=time.perf_counter() - t0, info=dict(mode="incline", **info))

