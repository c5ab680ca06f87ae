"""The fast-flow equations of sections 2.1/3.1 as a first-order system, and its boundary data.

Unknowns are z = ln T, u and Q on the fast layer y in [h - delta, h]. Integrating
ln T rather than nu (Eqs. 8/22) is equivalent (nu follows from p/T by
Eq. (2), cancellation-free) and keeps the system well scaled. The right-hand side
is (5) inverted for T', (9)/(23) for u' and (10)/(24) for Q'.
"""

from __future__ import annotations

import numpy as np

from ..physics import closures
from ..scenes.base import Scene

__all__ = ["FastLayer"]


class FastLayer:
    """Fast-flow ODEs of one scene and the values its boundaries impose.

    The fast layer lies between the scene's erodible bed (``scene.interface``,
    at y_E = h - delta) and its moving wall (``scene.top``, at y = h).
    """

    def __init__(self, scene: Scene):
        self.scene = scene
        self.mat = scene.material
        self.opt = scene.options
        self.wall = scene.top
        self.bed = scene.interface
        self.p_wall = float(scene.pressure(self.wall.position))

    def state(self, y, z, S):
        """Local closures at height y for ln T = z and wall stress S.

        Returns a dict with p, T, nu, dnu, nu2g0, s, du (u'), k, L, Gamma.
        """
        sc, m = self.scene, self.mat
        T = np.exp(z)
        p = sc.pressure(y)
        nu, dnu = closures.nu_from_pressure(p, T, m)
        n2g = closures.nu2g0_from_pressure(p, T, m)
        s = sc.shear_stress(y, S)
        du = s / closures.viscosity(p, T, m)                      # (9)/(23)
        k = closures.conductivity(n2g, T, m)                      # (5)
        L = closures.correlation_length(nu, T, du, m, self.opt)   # (7)
        G = closures.dissipation(n2g, T, L, m)                    # (6)
        return dict(p=p, T=T, nu=nu, dnu=dnu, nu2g0=n2g, s=s, du=du, k=k, L=L, Gamma=G)

    def rhs(self, y, Y, S):
        """d(z, u, Q)/dy at heights y (arrays of shape (3, n))."""
        z, u, Q = Y
        st = self.state(y, z, S)
        dz = -Q / (st["k"] * st["T"])                  # (5): T' = -Q/k
        return np.vstack((dz, st["du"], st["s"] * st["du"] - st["Gamma"]))  # (10)/(24)

    # -- interface y = h - delta --------------------------------------------------
    def interface_values(self, delta, S):
        """(T_E, u_E, Q_E) at y_E = h - delta: nu = nu_E, Eq. (19)/(29), Eq. (13)/(25)."""
        sc, bed = self.scene, self.bed
        yE = self.wall.position - delta
        p_E = float(sc.pressure(yE))
        T_E = float(bed.temperature(p_E))
        st = self.state(yE, np.log(T_E), S)
        L = float(bed.correlation_length(st["nu"], st["T"], st["du"], L_fast=st["L"]))
        Q_E = float(bed.energy_flux(p_E, T_E, L))
        u_E = bed.velocity(S, T_E, float(sc.bed_shape(yE, delta)))
        return T_E, u_E, Q_E

    # -- moving wall y = h -----------------------------------------------------------
    def wall_values(self, z_h, S):
        """(u_h, Q_h, u_B) at the moving wall: the grain velocity V - u_B with the slip
        u_B of Eq. (11), the energy flux -Q_B of Eq. (12) (L_h from (7)) and u_B."""
        st = self.state(self.wall.position, z_h, S)
        T_h = st["T"]
        u_B = self.wall.slip(S, T_h, self.p_wall)                                    # (11)
        Q_B = self.wall.energy_supply(S, u_B, T_h, st["L"], self.p_wall)             # (12)
        return self.wall.grain_velocity(u_B), self.wall.energy_flux(Q_B), u_B
