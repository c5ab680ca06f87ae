"""Searches in delta behind the BVP, used when a direct solve from a guess fails.

:func:`run` wraps :func:`scipy.integrate.solve_bvp` (with the parameters as
logarithms, see :mod:`.problem`) so that a failure of the equations (a
trial outside their domain) is a failed solve, never an exception.
:func:`continue_in_delta` steps a prescribed-delta solution toward another
delta; :func:`secant_in_delta` brings V(delta) to the scene's V by a bounded
secant iteration on the prescribed-delta problem; :func:`sample_branch`
samples V(delta) over (0, h) to explain a failure.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
from scipy.integrate import solve_bvp as _scipy_solve_bvp

from .bed import Finite
from .guess import DELTA_TRIALS, crude_guess, guess_S, shooting_guess
from .problem import FastLayerProblem

__all__ = ["run", "solve_delta", "S_of", "continue_in_delta", "secant_in_delta", "crude_delta",
           "sample_branch", "SEARCH_TOL", "MAX_SECANT"]

MAX_SECANT = 40          # bound on the secant iterations in delta
#: Tolerance of the intermediate prescribed-delta solves of a search (the final
#: solve uses the user's tol); they only have to locate delta.
SEARCH_TOL = 1e-5
#: Node budget of those intermediate solves: a failing trial ends early.
SEARCH_NODES = 3000


def run(fun, bc, x, Y, q, tol, max_nodes):
    """solve_bvp with q as its parameters (None: none); a failure of the equations is status 2.

    Non-finite right-hand sides are bounded (:class:`.bed.Finite`).
    """
    try:
        with np.errstate(all="ignore"):
            if q is None:
                return _scipy_solve_bvp(Finite(fun), bc, x, Y, tol=tol, max_nodes=max_nodes)
            return _scipy_solve_bvp(Finite(fun), bc, x, Y, p=q, tol=tol, max_nodes=max_nodes)
    except (ValueError, ZeroDivisionError, OverflowError, FloatingPointError,
            np.linalg.LinAlgError) as exc:
        return SimpleNamespace(status=2, message=f"the equations failed: {exc}", x=x, y=Y,
                               p=q, success=False, sol=None, rms_residuals=None)


def solve_delta(prob: FastLayerProblem, delta, x, Y, S, opts, tol=None):
    """Prescribed-delta solve; with ``tol`` given, an intermediate search step."""
    fun, bc = prob.system(delta=delta)
    if tol is None:
        return run(fun, bc, x, Y, [math.log(S)], opts.tol, opts.max_nodes)
    return run(fun, bc, x, Y, [math.log(S)], tol, min(opts.max_nodes, SEARCH_NODES))


def S_of(sol) -> float:
    """S of a prescribed-delta solution (its one parameter is ln S)."""
    return math.exp(float(sol.p[0]))


def continue_in_delta(prob, delta_from, x, Y, S, delta_to, opts):
    """Prescribed-delta solutions stepped from delta_from to delta_to (bounded)."""
    d = delta_from
    loose = max(opts.tol, SEARCH_TOL)
    sol = solve_delta(prob, d, x, Y, S, opts, tol=loose)
    if sol.status != 0:
        return sol, d
    step = 1.3
    for _ in range(200):
        if abs(d - delta_to) <= 1e-12 * delta_to:
            break
        nd = min(d * step, delta_to) if delta_to > d else max(d / step, delta_to)
        trial = solve_delta(prob, nd, sol.x, sol.y, S_of(sol), opts, tol=loose)
        if trial.status == 0:
            sol, d = trial, nd
            step = min(step * 1.2, 1.5)
        else:
            step = 1.0 + 0.5 * (step - 1.0)
            if step < 1.01:
                break
    if sol.status == 0 and loose > opts.tol:
        sol = solve_delta(prob, d, sol.x, sol.y, S_of(sol), opts)
    return sol, d


def secant_in_delta(prob: FastLayerProblem, opts, start, history):
    """Secant iteration on delta with the prescribed-delta problem until V(delta) ~ V.

    ``start`` is (delta, x, Y, S) of a warm start, or None for the shooting
    guess (a bed known in advance). Returns (delta, x, Y, S) close to the
    target, or a failure message.
    """
    sc = prob.scene
    V = sc.V
    if start is None:
        if prob.coupled:
            return "no start for the search in delta"
        S0 = guess_S(sc)
        g = shooting_guess(prob, min(max(2.0 * V, 1.0), 0.5 * sc.h), S0)
        if g is None:
            return "could not build an initial guess: the upward integration from the " \
                   "interface ran away for every trial delta"
        delta, x, Y, S = g
    else:
        delta, x, Y, S = start
        S0 = S
    pts = []
    search_tol = max(opts.tol, SEARCH_TOL)
    for _ in range(MAX_SECANT):
        sol = solve_delta(prob, delta, x, Y, S, opts, tol=search_tol)
        if sol.status != 0:
            if pts:
                # step back toward the last good delta
                delta = 0.5 * (delta + pts[-1][0])
                x, Y, S = pts[-1][2], pts[-1][3], pts[-1][4]
                continue
            if prob.coupled:
                break
            delta *= 0.7
            gg = shooting_guess(prob, delta, S0)
            if gg is None:
                break
            delta, x, Y, S = gg
            continue
        S = S_of(sol)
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
    return f"secant iteration in delta did not reach V = {V:g} in {MAX_SECANT} steps"


def crude_delta(prob: FastLayerProblem, delta, opts, trials=DELTA_TRIALS):
    """A prescribed-delta solution from crude guesses (a bed known in advance), or None.

    Returns (delta, x, Y, S) at the search tolerance.
    """
    if prob.coupled:
        return None
    fun, bc = prob.system(delta=delta)
    for S0, r in trials:
        x, Y = crude_guess(prob, delta, S0, r)
        sol = run(fun, bc, x, Y, [math.log(S0)], max(opts.tol, SEARCH_TOL), opts.max_nodes)
        if sol.status == 0:
            return delta, sol.x, sol.y, S_of(sol)
    return None


def sample_branch(prob: FastLayerProblem, opts, fractions=(0.05, 0.25, 0.5, 0.75, 0.95)):
    """V(delta) of the prescribed-delta problem at delta = fraction * h, from crude guesses
    (the samples that fail are left out)."""
    out = []
    for frac in fractions:
        found = crude_delta(prob, frac * prob.h, opts, DELTA_TRIALS[:2])
        if found is not None:
            delta, _, Y, S = found
            out.append((delta, prob.wall_velocity(Y[:, -1], S)))
    return out
