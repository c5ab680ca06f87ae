"""The BVPs of one scene in mapped coordinates, for :func:`scipy.integrate.solve_bvp`.

With a bed (``regime="bed"``) the fast layer y in [y_w - delta, y_w]
(y_w = h, the moving wall) is mapped onto x in [0, 1] (y = y_w - delta (1 - x)),
with z = ln T, u, Q (and p with the centrifugal pressure) and the five
conditions of sections 2.1/3.1, which the scene's erodible bed and moving
wall state:

    x = 0:  T = T_E (nu = nu_E),  Q = Q_E (13)/(25),  u = u_E (19)/(29);
    x = 1:  u = V - u_B (11),     Q = -Q_B (12).

Of delta and S either may be prescribed (four conditions: V is then an
outcome). The parameters are ln delta and ln S, which keeps both positive
through the Newton iterations. A bed known in advance (``scene.bed.closed_form``)
gives u_E and Q_E as functions of (delta, S); the centrifugal bed is a second
region solved with the fast layer, on y = (h - delta) x, whose unknowns
(:mod:`granflow.physics.bed_equations`) start from U = P = 0 at the fixed wall
and meet the fast layer at the interface (p, u, w = T^1/2 continuous).

Without a bed (``regime="no-bed"``: a thin gap whose fast flow reaches the
fixed wall) the fast layer is the whole gap y = h x, with Richman's conditions
at both walls (u(0) = u_B(0), Q(0) = +Q_B(0); p(0) = 1 with the centrifugal
pressure) and S unknown.
"""

from __future__ import annotations

import math

import numpy as np

from ...physics import bed_equations
from ...physics.bed import bed_velocity_prefactor
from ...scenes.base import Scene
from .fast_layer import FastLayer

__all__ = ["FastLayerProblem", "REGIMES", "exp_of"]

#: The regimes of a steady state with fast flow: a bed below it, or none (thin gaps).
REGIMES = ("bed", "no-bed")


def exp_of(q) -> float:
    """e^q of a logarithmic parameter, capped so that a wild Newton trial gives inf, not an error."""
    return math.exp(min(float(q), 700.0))


class FastLayerProblem:
    """The BVP of one scene and regime, in the mapped coordinate x.

    Parameters
    ----------
    scene : Scene
    regime : {"bed", "no-bed"}
    """

    def __init__(self, scene: Scene, regime: str = "bed"):
        if regime not in REGIMES:
            raise ValueError(f"regime = {regime!r} is not allowed: choose one of {REGIMES}")
        self.scene = scene
        self.regime = regime
        self.fl = FastLayer(scene)
        self.h = scene.h
        self.y_w = self.fl.wall.position
        self.nf = self.fl.n
        self.coupled = regime == "bed" and not scene.bed.closed_form
        opt = scene.options
        self.nb = bed_equations.coupled_bed_size(opt) if self.coupled else 0
        self.n = self.nf + self.nb
        self.kinetic = opt.bed_energy == "kinetic"
        self.C = bed_velocity_prefactor(scene.material)
        if self.coupled:
            self.rho_paper = bed_equations.bed_log_slope(scene.material, None)
            self.rho_bottom = bed_equations.bed_log_slope(scene.material, opt)

    # -- geometry -------------------------------------------------------------------
    def y_of(self, x, delta):
        """Height of the fast layer's node x."""
        if self.regime == "no-bed":
            return self.h * x
        return self.y_w - delta * (1.0 - x)

    def bed_y_of(self, x, delta):
        """Height of the bed region's node x (the centrifugal bed)."""
        return (self.h - delta) * x

    # -- the equations ---------------------------------------------------------------
    def bed_rhs(self, y, Yb, S):
        """Right-hand side of the bed equations coupled to the fast layer.

        See :func:`granflow.physics.bed_equations.coupled_bed_rhs`.
        """
        sc = self.scene
        return bed_equations.coupled_bed_rhs(y, Yb, S, sc.stress_shape(y), sc.curvature(y),
                                             sc.material, sc.options, self.rho_paper)

    def rhs(self, x, Y, delta, S):
        """dY/dx at the nodes x."""
        if self.regime == "no-bed":
            return self.h * self.fl.rhs(self.y_of(x, delta), Y, S)
        f = delta * self.fl.rhs(self.y_of(x, delta), Y[:self.nf], S)
        if not self.coupled:
            return f
        yE = self.h - delta
        return np.vstack((f, yE * self.bed_rhs(self.bed_y_of(x, delta), Y[self.nf:], S)))

    def bed_top(self, Yb_top, S):
        """u, p, w at the top of the centrifugal bed from its unknowns there."""
        st = bed_equations.coupled_bed_state(Yb_top, S, self.scene.material)
        return float(st["u"]), float(st["p"]), float(st["w"])

    def interface_conditions(self, Ya, Yb, delta, S):
        """Residuals at the interface (x = 0 of the fast layer) and at the bottom of the bed."""
        fl = self.fl
        if not self.coupled:
            T_E, u_E, Q_E = fl.interface_values(delta, S)
            return [Ya[0] - math.log(T_E), Ya[1] - u_E, Ya[2] - Q_E]
        nf = self.nf
        yE = self.h - delta
        u_b, p_b, _ = self.bed_top(Yb[nf:], S)
        p_E, z_E = Ya[3], Ya[0]
        T_sw = float(fl.bed.temperature(p_E)) if p_E > 0 else math.nan
        slope = float(Yb[nf + 3]) if self.kinetic else None
        T_E = exp_of(z_E)
        Q_E = fl.interface_flux(yE, p_E, T_E, S, slope) if p_E > 0 else math.nan
        res = [z_E - math.log(T_sw), Ya[1] - u_b, Ya[2] - Q_E, p_E - p_b,
               Yb[nf + 2] - 0.5 * z_E, Ya[nf], Ya[nf + 1]]
        if self.kinetic:
            res.append(Ya[nf + 3] - self.rho_bottom)
        return res

    def wall_conditions(self, Yb, S, with_velocity: bool):
        """Residuals at the moving wall: u = V - u_B (``with_velocity``) and Q = -Q_B."""
        p_h = Yb[3] if self.fl.centrifugal else None
        if p_h is not None and not p_h > 0:
            return [math.nan, math.nan][: 1 + with_velocity]
        u_h, Q_h, _ = self.fl.wall_values(Yb[0], S, p_h)
        return ([Yb[1] - u_h] if with_velocity else []) + [Yb[2] - Q_h]

    def bottom_conditions(self, Ya, S):
        """Residuals at the fixed wall without bed: u(0) = u_B(0), Q(0) = Q_B(0) (p(0) = 1)."""
        p_0 = 1.0 if self.fl.centrifugal else None
        u_0, Q_0, _ = self.fl.bottom_values(Ya[0], S, p_0)
        res = [Ya[1] - u_0, Ya[2] - Q_0]
        if self.fl.centrifugal:
            res.append(Ya[3] - 1.0)
        return res

    def conditions(self, Ya, Yb, delta, S, with_velocity: bool):
        """All residuals (with the wall velocity only ``with_velocity``)."""
        if self.regime == "no-bed":
            first = self.bottom_conditions(Ya, S)
        else:
            first = self.interface_conditions(Ya, Yb, delta, S)
        return np.array(first + self.wall_conditions(Yb, S, with_velocity), dtype=float)

    def system(self, delta: float | None = None, S: float | None = None):
        """``(fun, bc)`` for solve_bvp; the unknown parameters are the logarithms of those not prescribed.

        With a bed, nothing prescribed: q = (ln delta, ln S); ``delta`` given:
        q = (ln S,); ``S`` given: q = (ln delta,). Without bed delta = h:
        q = (ln S,), or no parameter with ``S`` given.
        """
        rhs, cond = self.rhs, self.conditions
        h = self.h
        if self.regime == "no-bed":
            if delta is not None:
                raise ValueError("without a bed delta is the gap h: it cannot be prescribed")
            if S is None:
                return (lambda x, Y, q: rhs(x, Y, h, exp_of(q[0])),
                        lambda Ya, Yb, q: cond(Ya, Yb, h, exp_of(q[0]), True))
            return (lambda x, Y: rhs(x, Y, h, S), lambda Ya, Yb: cond(Ya, Yb, h, S, False))

        def d_of(q):
            d = exp_of(q)
            return d if d < h else math.nan

        if delta is None and S is None:
            return (lambda x, Y, q: rhs(x, Y, d_of(q[0]), exp_of(q[1])),
                    lambda Ya, Yb, q: cond(Ya, Yb, d_of(q[0]), exp_of(q[1]), True))
        if S is None:
            return (lambda x, Y, q: rhs(x, Y, delta, exp_of(q[0])),
                    lambda Ya, Yb, q: cond(Ya, Yb, delta, exp_of(q[0]), False))
        if delta is None:
            return (lambda x, Y, q: rhs(x, Y, d_of(q[0]), S),
                    lambda Ya, Yb, q: cond(Ya, Yb, d_of(q[0]), S, False))
        raise ValueError("prescribe at most one of delta and S")

    def wall_velocity(self, Yb, S):
        """V that goes with the wall state Yb: u(h) + u_B."""
        p_h = Yb[3] if self.fl.centrifugal else None
        _, _, u_B = self.fl.wall_values(Yb[0], S, p_h)
        return float(self.fl.wall.velocity_for(Yb[1], u_B))
