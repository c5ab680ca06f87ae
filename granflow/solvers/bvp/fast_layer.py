"""The fast-flow equations of sections 2.1/3.1 as a first-order system, and its boundary data.

Unknowns are z = ln T, u and Q on the fast layer (and p, with the centrifugal
pressure). Integrating ln T rather than nu (Eqs. 8/22) is equivalent (nu
follows from p/T by Eq. (2), cancellation-free) and keeps the system well
scaled. The right-hand side is (5) inverted for T', (9)/(23) for u' and
(10)/(24) for Q', through the closures of :mod:`granflow.physics.closures`
that carry the model variants: the shear rate gamma = s/eta, with
u' = gamma - u/r and Q' = s gamma - Gamma + Q/r for the curvilinear shear
rate, and p' = -nu u^2/r for the centrifugal pressure (which makes (22) gain
the p' term of (8)).
"""

from __future__ import annotations

import math

import numpy as np

from ...physics import closures
from ...scenes.base import Scene

__all__ = ["FastLayer"]


class FastLayer:
    """Fast-flow ODEs of one scene and the values its boundaries impose.

    The fast layer lies between the scene's erodible bed (``scene.interface``,
    at y_E = h - delta) and its moving wall (``scene.top``, at y = h); in a
    thin gap without bed it reaches the fixed wall (``scene.bottom``, y = 0).

    Attributes
    ----------
    n : int
        Number of unknowns: 3 (ln T, u, Q), 4 with the centrifugal pressure (p).
    centrifugal : bool
        Whether the pressure is an unknown.
    """

    def __init__(self, scene: Scene):
        self.scene = scene
        self.mat = scene.material
        self.opt = scene.options
        self.wall = scene.top
        self.bottom = scene.bottom
        self.bed = scene.interface
        self.centrifugal = not scene.pressure_is_known
        self.n = 4 if self.centrifugal else 3
        self.p_wall = None if self.centrifugal else float(scene.pressure(self.wall.position))

    def pressure(self, y, Y=None):
        """p at y: the scene's, or the unknown row of Y with the centrifugal pressure."""
        return Y[3] if self.centrifugal else self.scene.pressure(y)

    def state(self, y, z, S, p=None):
        """Local closures at height y for ln T = z and wall stress S (p: the local pressure).

        Returns a dict with p, T, nu, dnu, nu2g0, s, gamma (the shear rate
        s/eta), du (gamma, kept under its old name), k, L, Gamma.
        """
        sc, m = self.scene, self.mat
        T = np.exp(z)
        if p is None:
            p = sc.pressure(y)
        nu, dnu = closures.nu_from_pressure(p, T, m)
        n2g = closures.nu2g0_from_pressure(p, T, m)
        s = sc.shear_stress(y, S)
        gamma = s / closures.viscosity(p, T, m)                   # (9)/(23): gamma = s/eta
        k = closures.conductivity(n2g, T, m)                      # (5)
        L = closures.correlation_length(nu, T, gamma, m, self.opt)   # (7)
        G = closures.dissipation(n2g, T, L, m)                    # (6)
        return dict(p=p, T=T, nu=nu, dnu=dnu, nu2g0=n2g, s=s, gamma=gamma, du=gamma, k=k, L=L,
                    Gamma=G)

    def rhs(self, y, Y, S):
        """d(z, u, Q[, p])/dy at heights y (arrays of shape (n, m))."""
        z, u, Q = Y[0], Y[1], Y[2]
        st = self.state(y, z, S, self.pressure(y, Y))
        kappa = self.scene.curvature(y)
        dz = -Q / (st["k"] * st["T"])                                           # (5): T' = -Q/k
        du = closures.velocity_gradient(st["gamma"], u, kappa, self.opt)
        dQ = closures.energy_flux_gradient(st["s"] * st["gamma"], st["Gamma"], Q, kappa, self.opt)
        if not self.centrifugal:
            return np.vstack((dz, du, dQ))
        dp = closures.centrifugal_pressure_gradient(st["nu"], u, kappa, self.opt)
        return np.vstack((dz, du, dQ, dp))

    # -- interface y = h - delta --------------------------------------------------
    def interface_flux(self, yE, p_E, T_E, S, slope=None):
        """Q_E of (13)/(25) (or the kinetic bed's -k T') at the interface state (p_E, T_E)."""
        st = self.state(yE, math.log(T_E), S, p_E)
        L = float(self.bed.correlation_length(st["nu"], st["T"], st["gamma"], L_fast=st["L"]))
        return float(self.bed.energy_flux(p_E, T_E, L, slope))

    def interface_values(self, delta, S):
        """(T_E, u_E, Q_E) at y_E = h - delta: nu = nu_E, Eq. (19)/(29), Eq. (13)/(25).

        For a bed known in advance (not the centrifugal one), with its variants.
        """
        sc = self.scene
        yE = self.wall.position - delta
        p_E = float(sc.pressure(yE))
        T_E = float(self.bed.temperature(p_E))
        slope = float(sc.bed.log_slope(yE)) if self.opt.bed_energy == "kinetic" else None
        Q_E = self.interface_flux(yE, p_E, T_E, S, slope)
        u_E = float(self.bed.velocity(S, T_E, float(sc.bed.shape(yE, delta))))
        return T_E, u_E, Q_E

    # -- walls -------------------------------------------------------------------------
    def _wall(self, wall, y, z, S, p):
        st = self.state(y, z, S, p)
        s, T, p = st["s"], st["T"], st["p"]
        u_B = wall.slip(s, T, p)                                     # (11), local s/p
        Q_B = wall.energy_supply(s, u_B, T, st["L"], p)              # (12), local p
        return wall.grain_velocity(u_B), wall.energy_flux(Q_B), u_B

    def wall_values(self, z_h, S, p_h=None):
        """(u_h, Q_h, u_B) at the moving wall: the grain velocity V - u_B with the slip
        u_B of Eq. (11), the energy flux -Q_B of Eq. (12) (L_h from (7)) and u_B.

        ``p_h``: the pressure there (the centrifugal pressure; else the scene's)."""
        p = self.p_wall if p_h is None else p_h
        return self._wall(self.wall, self.wall.position, z_h, S, p)

    def bottom_values(self, z_0, S, p_0=None):
        """(u_0, Q_0, u_B) at the fixed wall reached by the fast flow (a thin gap, no bed).

        Richman's conditions with the outward normal -1: u(0) = u_B and
        Q(0) = +Q_B, with the local stress s(0), pressure and T.
        """
        y0 = self.bottom.position
        p = float(self.scene.pressure(y0)) if p_0 is None else p_0
        return self._wall(self.bottom, y0, z_0, S, p)
