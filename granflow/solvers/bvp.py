"""The paper's method: the fast flow as a BVP with unknown delta and S, matched to the analytic bed.

The fast layer y in [h - delta, h] is mapped onto x in [0, 1] (y = h - delta(1 - x))
and solved with :func:`scipy.integrate.solve_bvp` for z = ln T, u, Q and the
parameters (delta, S), with the five conditions of sections 2.1/3.1:

    x = 0:  T = T_E (nu = nu_E),  Q = Q_E (13)/(25),  u = u_E (19)/(29);
    x = 1:  u = V - u_B (11),     Q = -Q_B (12).

``solve_bvp(scene, delta=d)`` prescribes delta instead and returns the wall
velocity V that produces it (four conditions, unknown S), the mode used to
trace branches through folds.

``solve_bvp(scene, S=s)`` prescribes the wall stress (four conditions, unknown
delta) and returns the V it reaches.

The problem itself and its initial guess are in :mod:`.bvp_problem`: the ODEs
are integrated upward from the interface (where three of the five conditions
fix the state) for a trial delta, which gives a guess that satisfies the ODEs
and the interface conditions exactly; here a secant iteration in delta on the
prescribed-delta problem then brings V close to its target before the full
problem is solved.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np
from scipy.integrate import solve_bvp as _scipy_solve_bvp

from ..physics.material import check_range
from ..scenes.base import Scene
from ..scenes.boundaries import S_RANGE, check_layout
from .bed_profiles import bed_profiles, no_fast_flow_state, onset_velocity
from .bvp_problem import FastLayerProblem, guess_S, initial_guess
from .options import BVPOptions
from .result import STATUS_FAILED, STATUS_NOT_CONVERGED, STATUS_SUCCESS, SteadyState

log = logging.getLogger(__name__)

__all__ = ["solve_bvp", "BVPOptions"]

_MAX_SECANT = 40         # bound on the secant iterations in delta

#: Tolerance of the intermediate prescribed-delta solves of a search (the final
#: solve uses the user's tol); they only have to locate delta.
_SEARCH_TOL = 1e-5


#: Node budget of those intermediate solves: a failing trial ends early.
_SEARCH_NODES = 3000


def _solve_delta(prob: FastLayerProblem, delta, x, Y, S, opts, tol=None):
    """Prescribed-delta solve; with ``tol`` given, an intermediate search step."""
    fun, bc = prob.system(delta=delta)
    if tol is None:
        return _scipy_solve_bvp(fun, bc, x, Y, p=[S], tol=opts.tol, max_nodes=opts.max_nodes)
    return _scipy_solve_bvp(fun, bc, x, Y, p=[S], tol=tol,
                            max_nodes=min(opts.max_nodes, _SEARCH_NODES))


def _assemble(prob: FastLayerProblem, sol, delta, S, opts, method_info, t0, status, message):
    """Profiles over [0, h] from a fast-layer solution and the analytic bed."""
    sc = prob.scene
    fl = prob.fl
    T_E, u_E, Q_E = fl.interface_values(delta, S)
    yb = np.linspace(0.0, sc.h - delta, opts.bed_points, endpoint=False)
    ub, nub, Tb, Qb = bed_profiles(sc, yb, delta, S, T_E, Q_E)
    xf = sol.x
    yf = prob.y_of(xf, delta)
    z, uf, Qf = sol.y
    st = fl.state(yf, z, S)
    _, _, u_B = fl.wall_values(z[-1], S)
    y = np.concatenate((yb, yf))
    res = SteadyState(
        success=status == STATUS_SUCCESS, status=status, message=message, method="bvp",
        scene=sc, delta=float(delta), S=float(S), u_slip=float(u_B),
        y=y, u=np.concatenate((ub, uf)), nu=np.concatenate((nub, st["nu"])),
        T=np.concatenate((Tb, st["T"])), Q=np.concatenate((Qb, Qf)),
        seconds=time.perf_counter() - t0,
        info=dict(method_info, nodes=int(xf.size), max_rms_residual=float(np.max(sol.rms_residuals))
                  if getattr(sol, "rms_residuals", None) is not None else math.nan,
                  V_computed=prob.wall_velocity(sol.y[:, -1], S)),
    )
    res.info["fast_layer"] = dict(x=sol.x.copy(), y=sol.y.copy(), p=np.asarray(sol.p).copy())
    return res


def _no_fast_flow_result(scene: Scene, opts, t0, message) -> SteadyState:
    y = np.linspace(0.0, scene.h, opts.bed_points + 1)
    st = no_fast_flow_state(scene, y)
    return SteadyState(success=True, status=STATUS_SUCCESS, message=message, method="bvp",
                       scene=scene, delta=0.0, S=st["S"], u_slip=st["u_slip"], y=y, u=st["u"],
                       nu=st["nu"], T=st["T"], Q=st["Q"], seconds=time.perf_counter() - t0,
                       info=dict(onset_velocity=onset_velocity(scene), fast_flow=False))


def _failure(scene, t0, status, message, **info) -> SteadyState:
    return SteadyState(success=False, status=status, message=message, method="bvp", scene=scene,
                       seconds=time.perf_counter() - t0, info=info)


def solve_bvp(scene: Scene, *, delta: float | None = None, S: float | None = None,
              guess: SteadyState | None = None, **options) -> SteadyState:
    """Steady state by the paper's method (BVP for the fast flow + analytic bed).

    Parameters
    ----------
    scene : Scene
        A scene with a bumpy wall at y = h, the erodible bed and a fixed wall
        at y = 0, and no body force (e.g. :class:`~granflow.Planar`,
        :class:`~granflow.Annular`).
    delta : float, optional
        Prescribe the thickness of the fast flow, in (0, h); the wall velocity
        that produces it is then an outcome, returned as ``result.info["V"]``
        and as ``result.scene.V``. Used to trace branches through folds.
    S : float, optional
        Prescribe the wall shear stress instead of V (a wall driven by a given
        force), in (0, 10); delta and V are outcomes (``result.scene.V``).
        Without ``guess`` the search starts from the state at ``scene.V``.
    guess : SteadyState, optional
        A previous BVP solution (warm start), e.g. at a neighbouring V.
    **options
        The fields of :class:`BVPOptions` (tol, max_nodes, bed_points).

    Returns
    -------
    SteadyState
        ``success`` False (with ``status`` and ``message``) when the BVP did
        not converge; it never raises for non-convergence.
    """
    t0 = time.perf_counter()
    opts = BVPOptions.from_kwargs(**options)
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a granflow Scene, got {type(scene).__name__}")
    check_layout(scene, "bvp")
    if scene.has_body_force:
        raise ValueError(f"method 'bvp' cannot solve the {scene.kind} scene: it has a body force, "
                         "and the BVP's stress distribution and analytic bed assume none "
                         "(use method='transient')")
    prob = FastLayerProblem(scene)
    V_on = onset_velocity(scene)
    with np.errstate(all="ignore"):
        if delta is not None and S is not None:
            raise ValueError("prescribe at most one of delta and S")
        if delta is not None:
            check_range("delta", delta, 0.0, scene.h)
            return _solve_prescribed_delta(prob, float(delta), guess, opts, t0)
        if S is not None:
            check_range("S", S, *S_RANGE)
            return _solve_prescribed_S(prob, float(S), guess, opts, t0)
        if guess is None and math.isfinite(V_on) and scene.V <= V_on:
            return _no_fast_flow_result(
                scene, opts, t0, f"no fast flow: V = {scene.V:g} <= onset {V_on:.6g}")
        return _solve_prescribed_V(prob, guess, opts, t0, V_on)


#: A warm start hands on at most this many nodes: solve_bvp only ever adds
#: nodes, so without resampling the mesh grows along a sweep.
_WARM_NODES = 201


def _warm(prob: FastLayerProblem, guess: SteadyState):
    fl = guess.info.get("fast_layer") if guess is not None else None
    if not fl or guess.method != "bvp" or not guess.success or guess.delta <= 0:
        return None
    x, Y = fl["x"], fl["y"]
    if x.size > _WARM_NODES:
        xn = np.linspace(0.0, 1.0, _WARM_NODES)
        Y = np.vstack([np.interp(xn, x, row) for row in Y])
        x = xn
    return guess.delta, x, Y, guess.S


def _continue_in_delta(prob, delta_from, x, Y, S, delta_to, opts):
    """Prescribed-delta solutions stepped from delta_from to delta_to (bounded)."""
    d = delta_from
    loose = max(opts.tol, _SEARCH_TOL)
    sol = _solve_delta(prob, d, x, Y, S, opts, tol=loose)
    if sol.status != 0:
        return sol, d
    step = 1.3
    for _ in range(200):
        if abs(d - delta_to) <= 1e-12 * delta_to:
            break
        nd = min(d * step, delta_to) if delta_to > d else max(d / step, delta_to)
        trial = _solve_delta(prob, nd, sol.x, sol.y, float(sol.p[0]), opts, tol=loose)
        if trial.status == 0:
            sol, d = trial, nd
            step = min(step * 1.2, 1.5)
        else:
            step = 1.0 + 0.5 * (step - 1.0)
            if step < 1.001:
                break
    if sol.status == 0 and loose > opts.tol:
        sol = _solve_delta(prob, d, sol.x, sol.y, float(sol.p[0]), opts)
    return sol, d


def _solve_prescribed_delta(prob, delta, guess, opts, t0):
    sc = prob.scene
    warm = _warm(prob, guess)
    if warm is not None:
        d0, x, Y, S = warm
    else:
        g = initial_guess(prob, delta, guess_S(sc))
        if g is None:
            return _failure(sc, t0, STATUS_FAILED, "could not build an initial guess for "
                            f"delta = {delta:g}: the upward integration ran away")
        d0, x, Y, S = g
    sol, d = _continue_in_delta(prob, d0, x, Y, S, delta, opts)
    if sol.status == 0 and abs(d - delta) > 1e-12 * delta:
        return _failure(sc, t0, STATUS_FAILED, f"continuation in delta stalled at delta = {d:g} "
                        f"before reaching {delta:g}")
    S = float(sol.p[0])
    V = prob.wall_velocity(sol.y[:, -1], S)
    status = STATUS_SUCCESS if sol.status == 0 else (STATUS_NOT_CONVERGED if sol.status == 1 else STATUS_FAILED)
    if status == STATUS_SUCCESS and not (math.isfinite(V) and V > 0):
        return _failure(sc, t0, STATUS_FAILED, f"delta = {delta:g} gives a non-positive wall velocity")
    new_scene = sc.with_V(V) if status == STATUS_SUCCESS else sc
    prob2 = FastLayerProblem(new_scene)
    return _assemble(prob2, sol, delta, S, opts, dict(mode="prescribed delta", V=V), t0, status,
                     "converged (delta prescribed)" if sol.status == 0 else f"solve_bvp: {sol.message}")


def _secant_in_delta(prob: FastLayerProblem, opts, start, history):
    """Secant iteration on delta with the prescribed-delta problem until V(delta) ~ V.

    ``start`` is (delta, x, Y, S) of a warm start, or None for the cold guess.
    Returns (delta, x, Y, S) close to the target, or a failure message.
    """
    sc = prob.scene
    V = sc.V
    S0 = guess_S(sc)
    if start is None:
        g = initial_guess(prob, min(max(2.0 * V, 1.0), 0.5 * sc.h), S0)
        if g is None:
            return "could not build an initial guess: the upward integration from the " \
                   "interface ran away for every trial delta"
        delta, x, Y, S = g
    else:
        delta, x, Y, S = start
    pts = []
    search_tol = max(opts.tol, _SEARCH_TOL)
    for _ in range(_MAX_SECANT):
        sol = _solve_delta(prob, delta, x, Y, S, opts, tol=search_tol)
        if sol.status != 0:
            if pts:
                # step back toward the last good delta
                delta = 0.5 * (delta + pts[-1][0])
                x, Y, S = pts[-1][2], pts[-1][3], pts[-1][4]
                continue
            delta *= 0.7
            gg = initial_guess(prob, delta, S0)
            if gg is None:
                break
            delta, x, Y, S = gg
            continue
        S = float(sol.p[0])
        Vd = prob.wall_velocity(sol.y[:, -1], S)
        pts.append((delta, Vd, sol.x, sol.y, S))
        history.append((delta, Vd))
        x, Y = sol.x, sol.y
        if abs(Vd - V) <= 1e-3 * V:
            return delta, x, Y, S
        if len(pts) == 1:
            new = delta * V / Vd if Vd > 0 else 1.5 * delta
        else:
            (d1, V1), (d2, V2) = pts[-2][:2], pts[-1][:2]
            slope = (V2 - V1) / (d2 - d1) if d2 != d1 else 0.0
            new = d2 + (V - V2) / slope if slope > 0 else d2 * 1.3 if V2 < V else d2 * 0.7
        delta = float(min(max(new, 0.5 * delta), 2.0 * delta, 0.95 * sc.h))
    if not pts:
        return "the prescribed-delta BVP failed for every trial delta"
    return f"secant iteration in delta did not reach V = {V:g} in {_MAX_SECANT} steps"


def _diagnose(prob: FastLayerProblem, opts, V_on) -> str:
    """Why no fast-flow state was found: compare V with the range of V(delta) on a coarse sample."""
    sc = prob.scene
    Vs = []
    for frac in (0.05, 0.25, 0.5, 0.75, 0.95):
        r = _solve_prescribed_delta(prob, frac * sc.h, None, opts, time.perf_counter())
        if r.success:
            Vs.append(r.info["V"])
    if not Vs:
        return "; the prescribed-delta problem failed on every sample of delta in (0, h)"
    lo, hi = min(Vs), max(Vs)
    if sc.V > hi and (not math.isfinite(V_on) or sc.V > V_on):
        return (f"; V exceeds the onset velocity {V_on:.4g} of the bed-only state and the sampled "
                f"fast-flow branch with a bed covers only V in [{lo:.4g}, {hi:.4g}] for delta in "
                f"(0, h): the fast flow would fill the gap, which this model (a bed below the fast "
                f"flow) does not describe")
    return f"; sampled fast-flow branch covers V in [{lo:.4g}, {hi:.4g}] for delta in (0, h)"


def _solve_prescribed_V(prob: FastLayerProblem, guess, opts, t0, V_on) -> SteadyState:
    sc = prob.scene
    history: list = []
    info = dict(mode="prescribed V", history=history, onset_velocity=V_on, fast_flow=True)
    warm = _warm(prob, guess)
    if warm is not None:
        # Direct solve from the neighbouring solution; on failure, search in delta from it.
        delta, x, Y, S = warm
        sol = _scipy_solve_bvp(*prob.system(), x, Y, p=[delta, S], tol=opts.tol,
                               max_nodes=opts.max_nodes)
        if sol.status == 0 and 0.0 < sol.p[0] < sc.h and sol.p[1] > 0:
            delta, S = (float(v) for v in sol.p)
            return _assemble(prob, sol, delta, S, opts, dict(info, warm=True), t0,
                             STATUS_SUCCESS, "converged")
        log.debug("warm start failed (%s); searching in delta from the guess", sol.message)
    found = _secant_in_delta(prob, opts, warm, history)
    if isinstance(found, str) and warm is not None:
        found = _secant_in_delta(prob, opts, None, history)   # cold, as a last resort
    if isinstance(found, str):
        status = STATUS_NOT_CONVERGED if found.startswith("secant") else STATUS_FAILED
        return _failure(sc, t0, status, found + _diagnose(prob, opts, V_on), history=history)
    delta, x, Y, S = found
    sol = _scipy_solve_bvp(*prob.system(), x, Y, p=[delta, S], tol=opts.tol,
                           max_nodes=opts.max_nodes)
    if sol.status != 0:
        status = STATUS_NOT_CONVERGED if sol.status == 1 else STATUS_FAILED
        return _failure(sc, t0, status, f"solve_bvp: {sol.message}", history=history)
    delta, S = (float(v) for v in sol.p)
    if not (0.0 < delta < sc.h and S > 0):
        return _failure(sc, t0, STATUS_FAILED,
                        f"BVP converged to an unphysical state (delta = {delta:g}, S = {S:g})",
                        history=history)
    return _assemble(prob, sol, delta, S, opts, info, t0, STATUS_SUCCESS, "converged")


def _solve_prescribed_S(prob: FastLayerProblem, S_target: float, guess, opts, t0) -> SteadyState:
    """Stress-driven wall: secant in delta on S(delta), then the BVP with unknown delta."""
    sc = prob.scene
    start = guess if _warm(prob, guess) is not None else _solve_prescribed_V(
        prob, None, opts, t0, onset_velocity(sc))
    if not start.success or start.delta <= 0:
        return _failure(sc, t0, STATUS_FAILED, "no fast-flow state to start the stress-driven "
                        "search from: " + start.message)
    delta, x, Y, S = _warm(prob, start)
    pts = []
    for _ in range(_MAX_SECANT):
        if abs(S - S_target) <= 1e-10 * S_target:
            break
        if len(pts) >= 2 and pts[-1][1] != pts[-2][1]:
            (d1, S1), (d2, S2) = pts[-2], pts[-1]
            new = d2 + (S_target - S2) * (d2 - d1) / (S2 - S1)
        else:
            new = delta * (1.05 if S < S_target else 0.95)
        new = float(min(max(new, 0.5 * delta), 2.0 * delta, 0.95 * sc.h))
        sol = _solve_delta(prob, new, x, Y, S, opts, tol=max(opts.tol, _SEARCH_TOL))
        if sol.status != 0:
            return _failure(sc, t0, STATUS_FAILED, f"prescribed-delta BVP failed at delta = {new:g} "
                            f"while searching for S = {S_target:g}: {sol.message}")
        delta, x, Y, S = new, sol.x, sol.y, float(sol.p[0])
        pts.append((delta, S))
        if abs(S - S_target) <= 1e-3 * S_target:
            break
    else:
        return _failure(sc, t0, STATUS_NOT_CONVERGED, f"secant iteration in delta did not reach "
                        f"S = {S_target:g} in {_MAX_SECANT} steps (last S = {S:g})")
    sol = _scipy_solve_bvp(*prob.system(S=S_target), x, Y, p=[delta], tol=opts.tol,
                           max_nodes=opts.max_nodes)
    if sol.status != 0 or not 0.0 < float(sol.p[0]) < sc.h:
        return _failure(sc, t0, STATUS_NOT_CONVERGED if sol.status == 1 else STATUS_FAILED,
                        f"stress-driven BVP: {sol.message}")
    delta = float(sol.p[0])
    V = prob.wall_velocity(sol.y[:, -1], S_target)
    prob2 = FastLayerProblem(sc.with_V(V))
    return _assemble(prob2, sol, delta, S_target, opts, dict(mode="prescribed S", V=V), t0,
                     STATUS_SUCCESS, "converged (S prescribed)")
