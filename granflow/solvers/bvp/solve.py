"""The paper's method: the fast flow as a BVP with unknown delta and S, matched to the bed.

The fast layer y in [h - delta, h] is mapped onto x in [0, 1] (y = h - delta(1 - x))
and solved with :func:`scipy.integrate.solve_bvp` for z = ln T, u, Q (and p
with the centrifugal pressure) and the parameters (delta, S), with the five
conditions of sections 2.1/3.1 (:mod:`.problem`):

    x = 0:  T = T_E (nu = nu_E),  Q = Q_E (13)/(25),  u = u_E (19)/(29);
    x = 1:  u = V - u_B (11),     Q = -Q_B (12).

``solve_bvp(scene, delta=d)`` prescribes delta instead and returns the wall
velocity V that produces it (four conditions, unknown S), the mode used to
trace branches through folds; ``solve_bvp(scene, S=s)`` prescribes the wall
stress (unknown delta) and returns the V it reaches.

Regimes (``result.info["regime"]``)
-----------------------------------
``"no-fast-flow"``
    V at or below the onset velocity: the bed reaches the moving wall (delta = 0).
``"bed"``
    A fast flow of thickness 0 < delta < h above a bed.
``"no-bed"``
    A thin gap whose fast flow fills it: Richman's conditions at both walls,
    delta = h, valid where nu < nu_E everywhere.

The rule between the last two: the state with a bed wherever one is found
with 0 < delta < h; when none is found from the cold guesses, V_fill, the V
of the branch with a bed at delta = 0.999 h (where it reaches the fixed wall),
is computed, and for V >= V_fill the state without bed is the answer (the
branch with a bed has ended); below V_fill a search in delta for a state with
a bed comes first. Both states can exist at one V (below V_fill the state
without bed may already have nu < nu_E everywhere): the option
``regime="bed"`` or ``"no-bed"`` asks for one of them, and a warm start
(``guess``) continues the state of its guess, in its regime, wherever that
state exists (as it follows one branch of the states with a bed).

Cold start: the full problem is tried from crude straight-line guesses
(:mod:`.guess`) first; only when every one fails, a guess by shooting from
the interface and a secant search in delta (:mod:`.search`). With the
centrifugal pressure the state under the uniform pressure is solved first and
extended.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np

from ...physics.material import check_range
from ...scenes.base import V_RANGE, Scene
from ...scenes.boundaries import S_RANGE, check_layout, has_free_surface
from ..options import BVPOptions
from ..result import STATUS_FAILED, STATUS_NOT_CONVERGED, STATUS_SUCCESS, SteadyState
from . import search
from .bed import uniform_counterpart
from .bed_profiles import onset_velocity
from .guess import CRUDE_TRIALS, NO_BED_TRIALS, coupled_guess, crude_guess, no_bed_guess
from .incline import solve_incline
from .problem import REGIMES, FastLayerProblem
from .result import assemble, failure, no_fast_flow_result, status_of

log = logging.getLogger(__name__)

__all__ = ["solve_bvp", "BVPOptions"]

#: A warm start hands on at most this many nodes: solve_bvp only ever adds
#: nodes, so without resampling the mesh grows along a sweep.
_WARM_NODES = 201


# -- the entry point ---------------------------------------------------------------------------

def solve_bvp(scene: Scene, *, delta: float | None = None, S: float | None = None,
              guess: SteadyState | None = None, **options) -> SteadyState:
    """Steady state by the paper's method (BVP for the fast flow + the bed).

    Parameters
    ----------
    scene : Scene
        A scene with a bumpy wall at y = h, the erodible bed and a fixed wall
        at y = 0, and no body force (e.g. :class:`~granflow.Planar`,
        :class:`~granflow.Annular`), with any :class:`~granflow.ModelOptions`;
        or a layer with a free surface (:class:`~granflow.Inclined`), solved
        over its whole depth by :func:`.incline.solve_incline` (no delta, S
        or regime to prescribe there; ``bed_points`` is not used).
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
        not converge; it never raises for non-convergence. ``info["regime"]``
        says which state it is (module docstring: "bed", "no-bed", "no-fast-flow").
    """
    t0 = time.perf_counter()
    opts = BVPOptions.from_kwargs(**options)
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a granflow Scene, got {type(scene).__name__}")
    if guess is not None and not isinstance(guess, SteadyState):
        raise TypeError(f"guess must be a SteadyState (a previous result) or None, got "
                        f"{type(guess).__name__}")
    check_layout(scene, "bvp")
    if has_free_surface(scene):
        if delta is not None or S is not None:
            raise ValueError(f"the {scene.kind} scene has no moving wall: delta and S cannot be "
                             "prescribed (the whole layer flows, its stresses follow from its weight)")
        if opts.regime is not None:
            raise ValueError(f"regime = {opts.regime!r} is not allowed for the {scene.kind} scene: "
                             "it has no bed (leave regime unset)")
        return solve_incline(scene, guess=guess, tol=opts.tol, max_nodes=opts.max_nodes, t0=t0)
    if scene.has_body_force:
        raise ValueError(f"method 'bvp' cannot solve the {scene.kind} scene: it has a body force, "
                         "and the BVP's stress distribution and analytic bed assume none "
                         "(use method='transient')")
    if delta is not None and S is not None:
        raise ValueError("prescribe at most one of delta and S")
    with np.errstate(all="ignore"):
        if delta is not None:
            check_range("delta", delta, 0.0, scene.h)
            return _solve_prescribed_delta(scene, float(delta), guess, opts, t0)
        if S is not None:
            check_range("S", S, *S_RANGE)
            return _solve_prescribed_S(scene, float(S), guess, opts, t0)
        V_on = onset_velocity(scene)
        if guess is None and opts.regime is None and math.isfinite(V_on) and scene.V <= V_on:
            return no_fast_flow_result(
                scene, opts, t0, f"no fast flow: V = {scene.V:g} <= onset {V_on:.6g} (a state with a fast "
                "flow can coexist between the fold of its branch and the onset: regime='bed' "
                "seeks it, granflow.branch traces the branch)", V_on)
        return _solve_prescribed_V(scene, guess, opts, t0, V_on)


# -- warm and cold starts ------------------------------------------------------------------------

def _warm(prob: FastLayerProblem, guess: SteadyState | None):
    """(delta, x, Y, S) of a previous solution of the same layout, resampled; else None.

    A state without bed of another method (the transient's, ``info["regime"]``
    "no-bed") starts the regime without bed from its profiles.
    """
    if (guess is not None and guess.method != "bvp" and guess.success and prob.regime == "no-bed"
            and guess.info.get("regime") == "no-bed" and np.size(guess.y) >= 2):
        xn = np.linspace(0.0, 1.0, _WARM_NODES)
        x = np.asarray(guess.y, dtype=float) / prob.h
        rows = [guess.log_T, guess.u, guess.Q] + ([guess.p] if prob.fl.centrifugal else [])
        Y = np.vstack([np.interp(xn, x, np.asarray(row, dtype=float)) for row in rows])
        return (prob.h, xn, Y, guess.S) if np.all(np.isfinite(Y)) else None
    fl = guess.info.get("fast_layer") if guess is not None else None
    if (not fl or guess.method != "bvp" or not guess.success or guess.delta <= 0
            or fl.get("regime", "bed") != prob.regime or fl["y"].shape[0] != prob.n):
        return None
    x, Y = fl["x"], fl["y"]
    if x.size > _WARM_NODES:
        xn = np.linspace(0.0, 1.0, _WARM_NODES)
        Y = np.vstack([np.interp(xn, x, row) for row in Y])
        x = xn
    return guess.delta, x, Y, guess.S


def _valid(prob: FastLayerProblem, sol, delta, S) -> bool:
    """A converged state inside its regime: 0 < delta < h, S > 0, the fast flow looser than nu_E."""
    if sol.status != 0 or not (math.isfinite(delta) and math.isfinite(S) and S > 0):
        return False
    if prob.regime == "bed":
        return 0.0 < delta < prob.h
    fl = prob.fl
    y = prob.y_of(sol.x, delta)
    p = sol.y[3] if fl.centrifugal else prob.scene.pressure(y)
    nu = fl.state(y, sol.y[0], S, p)["nu"]
    return bool(np.all(nu < prob.scene.material.nu_E))


def _free(prob, x, Y, delta, S, opts):
    """The full problem (delta and S unknown, or S alone without bed) from a guess."""
    if prob.regime == "no-bed":
        sol = search.run(*prob.system(), x, Y, [math.log(S)], opts.tol, opts.max_nodes)
        return sol, prob.h, (math.exp(float(sol.p[0])) if sol.status == 0 else math.nan)
    sol = search.run(*prob.system(), x, Y, [math.log(delta), math.log(S)], opts.tol,
                     opts.max_nodes)
    if sol.status != 0:
        return sol, math.nan, math.nan
    return sol, math.exp(float(sol.p[0])), math.exp(float(sol.p[1]))


def _cold_trials(prob: FastLayerProblem, opts):
    """Crude guesses in turn (a bed known in advance, or no bed): the first valid solution."""
    sc = prob.scene
    if prob.regime == "no-bed":
        trials = [(sc.h, S0, no_bed_guess(prob, S0, a, b)) for S0, a, b in NO_BED_TRIALS]
    else:
        scale = min(sc.h, 10.0)
        trials = [(f * scale, S0, crude_guess(prob, f * scale, S0, r)) for f, S0, r in CRUDE_TRIALS]
    for delta0, S0, (x, Y) in trials:
        sol, d, s = _free(prob, x, Y, delta0, S0, opts)
        if _valid(prob, sol, d, s):
            return sol, d, s
    return None


def _from_uniform(prob: FastLayerProblem, opts, **mode):
    """Centrifugal: the uniform-pressure solution (same V, delta or S) extended to the full unknowns."""
    base = solve_bvp(uniform_counterpart(prob.scene), guess=None, **mode, **opts.__dict__)
    if not base.success or base.delta <= 0:
        return None, base
    fl = base.info["fast_layer"]
    if fl["regime"] != prob.regime:
        return None, base
    if prob.regime == "no-bed":
        Y = np.vstack((fl["y"], np.ones_like(fl["x"])))
    else:
        Y = coupled_guess(prob, fl["x"], fl["y"], base.delta, base.S)
    return (None if Y is None else (base.delta, fl["x"], Y, base.S)), base


# -- prescribed V ------------------------------------------------------------------------------

#: The prescribed delta, as a fraction of h, at which the branch with a bed is
#: taken to have reached the fixed wall (V_fill, the rule of the module docstring).
FILL_FRACTION = 0.999
#: Bound on the steps of the continuation in V of the state without bed.
_MAX_V_STEPS = 60


def _solve_prescribed_V(scene: Scene, guess, opts, t0, V_on) -> SteadyState:
    history: list = []
    info = dict(mode="prescribed V", history=history, onset_velocity=V_on, fast_flow=True)
    allowed = REGIMES if opts.regime is None else (opts.regime,)
    order = ("no-bed", "bed") if _guess_regime(guess) == "no-bed" else ("bed", "no-bed")
    for regime in (r for r in order if r in allowed):
        prob = FastLayerProblem(scene, regime)
        warm = _warm(prob, guess)
        if warm is None:
            continue
        delta, x, Y, S = warm
        sol, d, s = _free(prob, x, Y, delta, S, opts)
        if _valid(prob, sol, d, s):
            return _done(prob, sol, d, s, opts, dict(info, warm=True), t0)
        log.debug("warm start failed (%s)", sol.message)
    prob = FastLayerProblem(scene, "bed")
    thin = FastLayerProblem(scene, "no-bed")
    target = "no state with a bed was sought"
    if "bed" in allowed:
        found = _cold(prob, opts)
        if found is None and prob.coupled and math.isfinite(V_on):
            found = _from_lower_V(scene, V_on, opts)
        if found is not None:
            return _done(prob, *found, opts, info, t0)
        V_fill = _fill_velocity(scene, opts) if "no-bed" in allowed else math.nan
        info["V_fill"] = V_fill
        if math.isfinite(V_fill) and scene.V >= V_fill:
            found = _cold(thin, opts) or _continued_in_V(scene, V_fill, "no-bed", opts)
            if found is not None:
                return _done(thin, *found, opts, info, t0)
            return failure(scene, t0, STATUS_FAILED, f"V = {scene.V:g} is above V_fill = "
                            f"{V_fill:.6g}, where the fast flow with a bed reaches the fixed wall, "
                            "and no state without bed was found", **info)
        # the search in delta, from the warm start or by shooting
        warm = _warm(prob, guess)
        target = search.secant_in_delta(prob, opts, warm, history)
        if isinstance(target, str) and warm is not None:
            target = search.secant_in_delta(prob, opts, None, history)
        if not isinstance(target, str):
            delta, x, Y, S = target
            sol, d, s = _free(prob, x, Y, delta, S, opts)
            if _valid(prob, sol, d, s):
                return _done(prob, sol, d, s, opts, info, t0)
            target = f"solve_bvp: {sol.message}"
    if "no-bed" in allowed:
        found = _cold(thin, opts)
        if found is not None:
            return _done(thin, *found, opts, info, t0)
        if "bed" not in allowed:
            return failure(scene, t0, STATUS_FAILED, "no state without bed (nu < nu_E "
                            "everywhere) was found", **info)
    status = STATUS_NOT_CONVERGED if target.startswith("secant") else STATUS_FAILED
    return failure(scene, t0, status, target + _diagnose(prob, opts, V_on), **info)


def _done(prob, sol, delta, S, opts, info, t0):
    message = "converged" if prob.regime == "bed" else \
        "converged (no bed: the fast flow fills the gap)"
    return assemble(prob, sol, delta, S, opts, info, t0, STATUS_SUCCESS, message)


def _fill_velocity(scene: Scene, opts) -> float:
    """V_fill: the wall velocity at which the branch with a bed reaches the fixed wall.

    The V of the prescribed delta = FILL_FRACTION h; NaN where that solve fails.
    """
    r = _solve_prescribed_delta(scene, FILL_FRACTION * scene.h, None, opts, time.perf_counter(),
                                crude_only=True)
    return float(r.info["V"]) if r.success else math.nan


def _from_lower_V(scene: Scene, V_low: float, opts):
    """The state with a bed at the scene's V by continuation from a lower V (bounded).

    For the coupled (centrifugal) problem, whose cold start is the uniform-pressure
    state: at a fast wall the two differ too much for that start. The first of V/2,
    V/4, V/8, V/16 above ``V_low`` (the onset) where a cold solve converges starts
    a continuation in V with warm starts.
    """
    for k in range(1, 5):
        V_from = scene.V * 0.5 ** k
        if not V_from > V_low:
            break
        if _cold(FastLayerProblem(scene.with_V(V_from), "bed"), opts) is not None:
            return _continued_in_V(scene, V_from, "bed", opts)
    return None


def _continued_in_V(scene: Scene, V_from: float, regime: str, opts):
    """The state of ``regime`` at the scene's V by continuation in V from V_from (bounded)."""
    V_to = scene.V
    V, state = V_from, None
    step = 1.2
    for _ in range(_MAX_V_STEPS):
        prob = FastLayerProblem(scene.with_V(V), regime)
        if state is None:
            found = _cold(prob, opts)
        else:
            sol, d, s = _free(prob, state[0].x, state[0].y, state[1], state[2], opts)
            found = (sol, d, s) if _valid(prob, sol, d, s) else None
        if found is None:
            if state is None:
                V *= 1.05
                if V >= V_to:
                    return None
                continue
            step = 1.0 + 0.5 * (step - 1.0)
            if step < 1.001:
                return None
            V = min(state[3] * step, V_to)
        else:
            sol, d, s = found
            state = (sol, d, s, V)
            if V >= V_to:
                return sol, d, s
            step = min(step * 1.3, 2.0)
            V = min(V * step, V_to)
    return None


def _guess_regime(guess):
    if not isinstance(guess, SteadyState):
        return None
    fl = guess.info.get("fast_layer")
    return fl.get("regime", "bed") if fl else guess.info.get("regime")


def _cold(prob: FastLayerProblem, opts):
    """A cold solve of the full problem: crude guesses, or (centrifugal) the uniform-pressure one."""
    if not prob.coupled:
        return _cold_trials(prob, opts)
    start, _ = _from_uniform(prob, opts)
    if start is None:
        return None
    delta, x, Y, S = start
    sol, d, s = _free(prob, x, Y, delta, S, opts)
    return (sol, d, s) if _valid(prob, sol, d, s) else None


def _diagnose(prob: FastLayerProblem, opts, V_on) -> str:
    """Why no fast-flow state was found: compare V with the range of V(delta) on a coarse sample."""
    sc = prob.scene
    Vs = [V for _, V in search.sample_branch(prob, opts)]
    if not Vs:
        return "; the prescribed-delta problem failed on every sample of delta in (0, h)"
    lo, hi = min(Vs), max(Vs)
    if sc.V > hi and (not math.isfinite(V_on) or sc.V > V_on):
        return (f"; V exceeds the onset velocity {V_on:.4g} of the bed-only state and the sampled "
                f"fast-flow branch with a bed covers only V in [{lo:.4g}, {hi:.4g}] for delta in "
                f"(0, h), and no state without bed (the fast flow filling the gap) was found")
    return f"; sampled fast-flow branch covers V in [{lo:.4g}, {hi:.4g}] for delta in (0, h)"


# -- prescribed delta --------------------------------------------------------------------------

def _solve_prescribed_delta(scene: Scene, delta, guess, opts, t0, crude_only=False):
    prob = FastLayerProblem(scene, "bed")
    warm = _warm(prob, guess)
    if warm is None and prob.fl.centrifugal:
        warm, base = _from_uniform(prob, opts, delta=delta)
        if warm is None:
            return failure(scene, t0, STATUS_FAILED, "no state under the uniform pressure to "
                            f"start the centrifugal one from: {base.message}")
    if warm is None:
        warm = search.crude_delta(prob, delta, opts)
    if warm is None and not crude_only:
        warm = search.shooting_guess(prob, delta, search.guess_S(scene))
    if warm is None:
        return failure(scene, t0, STATUS_FAILED, "could not build an initial guess for "
                        f"delta = {delta:g}")
    d0, x, Y, S = warm
    sol, d = search.continue_in_delta(prob, d0, x, Y, S, delta, opts)
    if sol.status == 0 and abs(d - delta) > 1e-12 * delta:
        return failure(scene, t0, STATUS_FAILED, f"continuation in delta stalled at delta = "
                        f"{d:g} before reaching {delta:g}")
    status = status_of(sol)
    if status != STATUS_SUCCESS:
        return failure(scene, t0, status, f"solve_bvp: {sol.message}")
    S = search.S_of(sol)
    V = prob.wall_velocity(sol.y[:, -1], S)
    if not (math.isfinite(V) and V > 0):
        return failure(scene, t0, STATUS_FAILED, f"delta = {delta:g} gives a non-positive wall "
                        "velocity")
    if not V < V_RANGE[1]:
        return failure(scene, t0, STATUS_FAILED, f"delta = {delta:g} needs the wall velocity "
                        f"V = {V:.6g}, outside the accepted range {V_RANGE}", V=V)
    prob2 = FastLayerProblem(scene.with_V(V), "bed")
    return assemble(prob2, sol, delta, S, opts, dict(mode="prescribed delta", V=V), t0, status,
                     "converged (delta prescribed)")


# -- prescribed S ------------------------------------------------------------------------------

def _solve_prescribed_S(scene: Scene, S_target: float, guess, opts, t0) -> SteadyState:
    """Stress-driven wall: secant in delta on S(delta), then the BVP with unknown delta."""
    prob = FastLayerProblem(scene, "bed")
    start = guess if _warm(prob, guess) is not None else _solve_prescribed_V(
        scene, None, opts, t0, onset_velocity(scene))
    if not start.success or start.delta <= 0 or start.info.get("regime") != "bed":
        return failure(scene, t0, STATUS_FAILED, "no fast-flow state with a bed to start the "
                        "stress-driven search from: " + start.message)
    delta, x, Y, S = _warm(prob, start)
    pts = []
    for _ in range(search.MAX_SECANT):
        if abs(S - S_target) <= 1e-10 * S_target:
            break
        if len(pts) >= 2 and pts[-1][1] != pts[-2][1]:
            (d1, S1), (d2, S2) = pts[-2], pts[-1]
            new = d2 + (S_target - S2) * (d2 - d1) / (S2 - S1)
        else:
            new = delta * (1.05 if S < S_target else 0.95)
        new = float(min(max(new, 0.5 * delta), 2.0 * delta, 0.95 * scene.h))
        sol = search.solve_delta(prob, new, x, Y, S, opts, tol=max(opts.tol, search.SEARCH_TOL))
        if sol.status != 0:
            return failure(scene, t0, STATUS_FAILED, f"prescribed-delta BVP failed at delta = "
                            f"{new:g} while searching for S = {S_target:g}: {sol.message}")
        delta, x, Y, S = new, sol.x, sol.y, search.S_of(sol)
        pts.append((delta, S))
        if abs(S - S_target) <= 1e-3 * S_target:
            break
    else:
        return failure(scene, t0, STATUS_NOT_CONVERGED, f"secant iteration in delta did not reach "
                        f"S = {S_target:g} in {search.MAX_SECANT} steps (last S = {S:g})")
    sol = search.run(*prob.system(S=S_target), x, Y, [math.log(delta)], opts.tol, opts.max_nodes)
    delta = math.exp(float(sol.p[0])) if sol.status == 0 else math.nan
    if sol.status != 0 or not 0.0 < delta < scene.h:
        return failure(scene, t0, status_of(sol) if sol.status != 0 else STATUS_FAILED,
                        f"stress-driven BVP: {sol.message}")
    V = prob.wall_velocity(sol.y[:, -1], S_target)
    if not 0.0 < V < V_RANGE[1]:
        return failure(scene, t0, STATUS_FAILED, f"S = {S_target:g} needs the wall velocity "
                        f"V = {V:.6g}, outside the accepted range {V_RANGE}", V=V)
    prob2 = FastLayerProblem(scene.with_V(V), "bed")
    return assemble(prob2, sol, delta, S_target, opts, dict(mode="prescribed S", V=V), t0,
                     STATUS_SUCCESS, "converged (S prescribed)")
