"""Initial guesses of the BVPs: crude profiles first, shooting from the interface when they fail.

A crude guess is a straight-line profile between the interface state (or the
fixed wall's, without bed) and a wall state a given factor hotter, for a trial
delta and S: :func:`scipy.integrate.solve_bvp` converges from it in most of
the parameter box, and costs one solve. :func:`shooting_guess` integrates
upward from the interface, where three of the five conditions fix the state,
for a scan in S (some twenty integrations); it is the fallback.
:func:`coupled_guess` extends a solution under the uniform pressure to the
unknowns of the centrifugal problem.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from ...physics import closures
from ...physics.bed import bed_velocity_prefactor
from ...scenes.base import Scene
from .bed import bed_region_guess
from .bed_profiles import no_fast_flow_state
from .problem import FastLayerProblem

__all__ = ["CRUDE_TRIALS", "DELTA_TRIALS", "NO_BED_TRIALS", "crude_guess", "no_bed_guess", "shooting_guess",
           "guess_S", "coupled_guess"]

_Z_BLOWUP = 8.0          # ln T beyond which an upward integration is abandoned
_GUESS_NODES = 41
_CRUDE_NODES = 21

#: (delta / min(h, 10), S, T_h / T_E) of the crude guesses tried in turn with a bed; a ratio
#: None takes T_h from V (:func:`crude_guess`).
CRUDE_TRIALS = ((0.3, 0.6, 10.0), (0.1, 0.3, 10.0), (0.1, 1.0, 3.0), (0.9, 0.6, 10.0),
                (0.3, 1.0, 30.0), (0.1, 0.6, 30.0), (2.0, 0.8, None), (0.5, 0.8, None))
#: (S, T_h / T_E) of the crude guesses of a prescribed delta (V unknown), in turn.
DELTA_TRIALS = ((0.6, 10.0), (0.3, 10.0), (1.0, 3.0), (0.3, 3.0), (1.0, 30.0), (0.6, 100.0),
                (2.0, 1000.0))
#: (S, T / T of a uniform shear, T_h / T(0)) of the crude guesses tried in turn without a bed.
#: The last two are for a nearly elastic gas (e or eps near 1: annular eps = 0.999 has
#: S = 0.046), whose small dissipation needs a stress an order of magnitude below the
#: paper's; from S = 0.5 or more its iteration meets non-finite values.
NO_BED_TRIALS = ((0.5, 1.0, 2.0), (0.4, 1.0, 1.0), (0.7, 1.0, 3.0), (0.5, 0.3, 2.0),
                 (1.0, 1.0, 2.0), (0.1, 1.0, 2.0), (0.03, 1.0, 2.0))


def _lines(x, a, b):
    return a + (b - a) * x


def crude_guess(prob: FastLayerProblem, delta0: float, S0: float, T_ratio: float | None):
    """Straight-line profiles of (ln T, u, Q[, p]) across a fast layer of thickness delta0.

    From the interface values (T_E, u_E, Q_E) for (delta0, S0) to the wall
    values of a wall T_ratio times hotter (u = V - u_B, Q = -Q_B there).
    With ``T_ratio`` None the wall temperature is that of a uniform shear
    carrying V: V = S T_h^1/2 (C delta0 / 2 + c) / p_h, C of (14) and c of
    (11). For a bed known in advance. Returns (x, Y).
    """
    fl, sc = prob.fl, prob.scene
    x = np.linspace(0.0, 1.0, _CRUDE_NODES)
    T_E, u_E, Q_E = fl.interface_values(delta0, S0)
    z_E = math.log(T_E)
    if T_ratio is None:
        C = bed_velocity_prefactor(sc.material)
        T_h = (sc.V * fl.p_wall / (S0 * (0.5 * C * delta0 + sc.top.slip_coefficient))) ** 2
        T_ratio = max(T_h / T_E, 2.0)
    z_h = z_E + math.log(T_ratio)
    _, Q_h, u_B = fl.wall_values(z_h, S0)
    u_h = prob.scene.V - u_B
    return x, np.vstack((_lines(x, z_E, z_h), _lines(x, u_E, max(u_h, u_E)), _lines(x, Q_E, Q_h)))


def no_bed_guess(prob: FastLayerProblem, S0: float, T_factor: float, tilt: float):
    """Profiles across the whole gap for the regime without bed.

    A uniform shear gives V = S T^1/2 (C h + c_0 + c_h) / p with C of (14)
    and c the slip factor of (11); T is taken from that level times
    ``T_factor``, tilted by the factor ``tilt`` from the fixed wall to the
    moving one, u from the bottom slip to V - u_B and Q from Q_B(0) to
    -Q_B(h), straight lines. Returns (x, Y).
    """
    fl, sc = prob.fl, prob.scene
    x = np.linspace(0.0, 1.0, _CRUDE_NODES)
    p0 = 1.0 if fl.centrifugal else float(sc.pressure(0.0))
    C = bed_velocity_prefactor(sc.material)
    level = sc.V * p0 / (S0 * (C * sc.h + 2.0 * sc.top.slip_coefficient))
    z_mid = math.log(T_factor * level * level)
    z0, z_h = z_mid - 0.5 * math.log(tilt), z_mid + 0.5 * math.log(tilt)
    p_h = 1.0 if fl.centrifugal else None
    u_0, Q_0, _ = fl.bottom_values(z0, S0, p0)
    _, Q_h, u_B = fl.wall_values(z_h, S0, p_h)
    rows = [_lines(x, z0, z_h), _lines(x, u_0, max(sc.V - u_B, u_0)), _lines(x, Q_0, Q_h)]
    if fl.centrifugal:
        rows.append(np.ones_like(x))
    return x, np.vstack(rows)


def coupled_guess(prob: FastLayerProblem, x, Yf, delta, S):
    """Unknowns of the centrifugal problem from a uniform-pressure fast layer (x, Yf).

    The pressure row is integrated from the interface with p' = -nu u^2/r on
    the guess (starting at 1), the bed rows upward from the fixed wall
    (:func:`granflow.solvers.bvp.bed.bed_region_guess`). None if that fails.
    """
    sc = prob.scene
    y = prob.y_of(x, delta)
    z, u = Yf[0], Yf[1]
    nu, _ = closures.nu_from_pressure(1.0, np.exp(z), sc.material)
    grad = -nu * u * u * sc.curvature(y)
    p = 1.0 + np.concatenate(([0.0], np.cumsum(0.5 * (grad[1:] + grad[:-1]) * np.diff(y))))
    Yb = bed_region_guess(sc, x, sc.h - delta, S, float(z[0]))
    if Yb is None:
        return None
    return np.vstack((Yf[:3], p[None, :], Yb))


# -- shooting (the fallback) ------------------------------------------------------------------

def _shoot(prob: FastLayerProblem, delta, S, x):
    """Integrate upward from the interface; None if T runs away."""
    T_E, u_E, Q_E = prob.fl.interface_values(delta, S)
    z0 = math.log(T_E)
    fun = prob.system(delta=delta)[0]
    q = [math.log(S)]

    def f(xx, Y):
        return fun(np.atleast_1d(xx), Y.reshape(3, -1), q).ravel()

    def runaway(xx, Y):
        return Y[0] - _Z_BLOWUP
    runaway.terminal = True

    def collapse(xx, Y):
        return Y[0] - (z0 - 5.0)
    collapse.terminal = True
    sol = solve_ivp(f, (0.0, 1.0), [z0, u_E, Q_E], t_eval=x, rtol=1e-6, atol=1e-9,
                    events=(runaway, collapse))
    if sol.status != 0 or sol.y.shape[1] != x.size or not np.all(np.isfinite(sol.y)):
        return None
    return sol.y


def guess_S(scene: Scene) -> float:
    """Centre of the scan for S: the stress of the state without fast flow."""
    S = no_fast_flow_state(scene, np.array([scene.h]))["S"]
    return S if math.isfinite(S) and S > 0 else 0.4


def _wall_energy_residual(prob: FastLayerProblem, Y, S) -> float:
    """Q(h) + Q_B: the wall energy condition (12) left unsatisfied by a shot profile."""
    _, Q_h, _ = prob.fl.wall_values(Y[0, -1], S)
    return float(Y[2, -1] - Q_h)


def shooting_guess(prob: FastLayerProblem, delta0: float, S0: float):
    """Mesh, profiles and S for a trial delta, by shooting from the interface.

    For each trial delta (shrunk until integrations survive) S is scanned on a
    geometric grid; where the wall energy residual changes sign the root is
    bracketed and refined, so the guess satisfies the ODEs, the three interface
    conditions and (nearly) the wall energy condition. Returns
    (delta, x, Y, S) or None. For a bed known in advance.
    """
    x = np.linspace(0.0, 1.0, _GUESS_NODES)
    delta = delta0
    grid = S0 * np.geomspace(0.25, 2.5, 12)
    for _ in range(30):
        shots = []
        for S in grid:
            Y = _shoot(prob, delta, S, x)
            shots.append((S, Y, _wall_energy_residual(prob, Y, S) if Y is not None else math.nan))
        ok = [(S, Y, R) for S, Y, R in shots if Y is not None and math.isfinite(R)]
        if ok:
            for (Sa, Ya, Ra), (Sb, Yb, Rb) in zip(shots[:-1], shots[1:]):
                if Ya is not None and Yb is not None and math.isfinite(Ra) and math.isfinite(Rb) \
                        and np.sign(Ra) != np.sign(Rb):
                    for _ in range(30):             # bisection, bounded
                        Sm = 0.5 * (Sa + Sb)
                        Ym = _shoot(prob, delta, Sm, x)
                        Rm = _wall_energy_residual(prob, Ym, Sm) if Ym is not None else math.nan
                        if not math.isfinite(Rm):
                            break
                        if np.sign(Rm) == np.sign(Ra):
                            Sa, Ya, Ra = Sm, Ym, Rm
                        else:
                            Sb, Yb, Rb = Sm, Ym, Rm
                        if abs(Sb - Sa) < 1e-4 * Sa:
                            break
                    S, Y, _ = min(((Sa, Ya, Ra), (Sb, Yb, Rb)), key=lambda t: abs(t[2]))
                    return delta, x, Y, S
            S, Y, _ = min(ok, key=lambda t: abs(t[2]))
            return delta, x, Y, S
        delta *= 0.7
    return None
