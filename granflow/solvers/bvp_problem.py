"""The fast-layer BVP of one scene in the mapped coordinate, and its initial guess by shooting.

The fast layer y in [y_w - delta, y_w] (y_w = h, the moving wall) is mapped
onto x in [0, 1] (y = y_w - delta (1 - x)). :class:`FastLayerProblem` gives
:func:`scipy.integrate.solve_bvp` its right-hand side and boundary conditions
for z = ln T, u, Q with delta and S as parameters (either may be prescribed),
and the five conditions of sections 2.1/3.1, which the scene's erodible bed
and moving wall state:

    x = 0:  T = T_E (nu = nu_E),  Q = Q_E (13)/(25),  u = u_E (19)/(29);
    x = 1:  u = V - u_B (11),     Q = -Q_B (12).

:func:`initial_guess` builds a guess without user input by integrating upward
from the interface, where three of the five conditions fix the state.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from ..scenes.base import Scene
from .bed_profiles import no_fast_flow_state
from .fast_layer import FastLayer

__all__ = ["FastLayerProblem", "initial_guess", "guess_S"]

_Z_BLOWUP = 8.0          # ln T beyond which an upward integration is abandoned
_GUESS_NODES = 41


class FastLayerProblem:
    """The fast-layer BVP of one scene, in the mapped coordinate x.

    The layer runs from the scene's erodible bed (x = 0, y = y_w - delta) to
    its moving wall (x = 1, y = y_w). Of the two parameters delta and S, either
    may be prescribed; the conditions are then the five above, or four
    without the wall velocity (V is an outcome).
    """

    def __init__(self, scene: Scene):
        self.scene = scene
        self.fl = FastLayer(scene)
        self.h = scene.h
        self.y_w = self.fl.wall.position

    def y_of(self, x, delta):
        return self.y_w - delta * (1.0 - x)

    def conditions(self, Ya, Yb, delta, S, with_velocity: bool):
        """Residuals of the interface conditions and the wall conditions (u only ``with_velocity``)."""
        T_E, u_E, Q_E = self.fl.interface_values(delta, S)
        u_h, Q_h, _ = self.fl.wall_values(Yb[0], S)
        if with_velocity:
            return np.array([Ya[0] - math.log(T_E), Ya[1] - u_E, Ya[2] - Q_E,
                             Yb[1] - u_h, Yb[2] - Q_h])
        return np.array([Ya[0] - math.log(T_E), Ya[1] - u_E, Ya[2] - Q_E, Yb[2] - Q_h])

    def system(self, delta: float | None = None, S: float | None = None):
        """``(fun, bc)`` for solve_bvp; the unknown parameters are those not prescribed.

        Nothing prescribed: p = (delta, S), five conditions. ``delta`` given:
        p = (S,); ``S`` given: p = (delta,); four conditions each.
        """
        rhs, y_of, cond = self.fl.rhs, self.y_of, self.conditions
        if delta is None and S is None:
            return (lambda x, Y, p: p[0] * rhs(y_of(x, p[0]), Y, p[1]),
                    lambda Ya, Yb, p: cond(Ya, Yb, p[0], p[1], True))
        if S is None:
            return (lambda x, Y, p: delta * rhs(y_of(x, delta), Y, p[0]),
                    lambda Ya, Yb, p: cond(Ya, Yb, delta, p[0], False))
        if delta is None:
            return (lambda x, Y, p: p[0] * rhs(y_of(x, p[0]), Y, S),
                    lambda Ya, Yb, p: cond(Ya, Yb, p[0], S, False))
        raise ValueError("prescribe at most one of delta and S")

    def wall_velocity(self, Yb, S):
        """V that goes with the wall state Yb: u(h) + u_B."""
        _, _, u_B = self.fl.wall_values(Yb[0], S)
        return float(self.fl.wall.velocity_for(Yb[1], u_B))

    def shoot(self, delta, S, x):
        """Integrate upward from the interface; None if T runs away."""
        T_E, u_E, Q_E = self.fl.interface_values(delta, S)
        z0 = math.log(T_E)

        fun = self.system(delta=delta)[0]

        def f(xx, Y):
            return fun(np.atleast_1d(xx), Y.reshape(3, -1), [S]).ravel()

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


def initial_guess(prob: FastLayerProblem, delta0: float, S0: float):
    """Mesh, profiles and S for a trial delta, by shooting from the interface.

    For each trial delta (shrunk until integrations survive) S is scanned on a
    geometric grid; where the wall energy residual changes sign the root is
    bracketed and refined, so the guess satisfies the ODEs, the three interface
    conditions and (nearly) the wall energy condition. Returns
    (delta, x, Y, S) or None.
    """
    x = np.linspace(0.0, 1.0, _GUESS_NODES)
    delta = delta0
    grid = S0 * np.geomspace(0.25, 2.5, 12)
    for _ in range(30):
        shots = []
        for S in grid:
            Y = prob.shoot(delta, S, x)
            shots.append((S, Y, _wall_energy_residual(prob, Y, S) if Y is not None else math.nan))
        ok = [(S, Y, R) for S, Y, R in shots if Y is not None and math.isfinite(R)]
        if ok:
            for (Sa, Ya, Ra), (Sb, Yb, Rb) in zip(shots[:-1], shots[1:]):
                if Ya is not None and Yb is not None and math.isfinite(Ra) and math.isfinite(Rb) \
                        and np.sign(Ra) != np.sign(Rb):
                    for _ in range(30):             # bisection, bounded
                        Sm = 0.5 * (Sa + Sb)
                        Ym = prob.shoot(delta, Sm, x)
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
