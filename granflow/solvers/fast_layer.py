"""The fast-flow equations of sections 2.1/3.1 as a first-order system, and its boundary data.

Unknowns are z = ln T, u and Q on the fast layer y in [h - delta, h]. Integrating
ln T rather than nu (Eqs. 8/22) is equivalent (nu follows from p/T by
Eq. (2), cancellation-free) and keeps the system well scaled. The right-hand side
is (5) inverted for T', (9)/(23) for u' and (10)/(24) for Q'.
"""

from __future__ import annotations

import numpy as np

from ..physics import boundary, closures
from ..physics.bed import bed_velocity_prefactor
from ..scenes.base import Scene

__all__ = ["FastLayer"]


class FastLayer:
    """Fast-flow ODEs and boundary values of one scene."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.mat = scene.material
        self.opt = scene.options
        self.C_bed = bed_velocity_prefactor(self.mat)

    def state(self, y, z, S):
        """Local closures at height y for ln T = z and wall stress S.

        Returns a dict with p, T, nu, dnu, nu2g0, s, du (u'), k, L, Gamma.
        """
        sc, m = self.scene, self.mat
        T = np.exp(z)
        p = sc.pressure(y)
        nu, dnu = closures.nu_from_pressure(p, T, m)
        n2g = closures.nu2g0_from_pressure(p, T, m)
        s = S * sc.stress_shape(y)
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
        """(T_E, u_E, Q_E) at y = h - delta: nu = nu_E, Eq. (19)/(29), Eq. (13)/(25)."""
        sc, m = self.scene, self.mat
        yE = sc.h - delta
        T_E = float(sc.switch_temperature(yE))
        p_E = float(sc.pressure(yE))
        if self.opt.interface_L == "bed":
            L = sc.bed_L
        else:
            st = self.state(yE, np.log(T_E), S)
            L = float(st["L"])
        Q_E = float(boundary.bed_energy_flux(p_E, T_E, L, m, self.opt))
        u_E = self.C_bed * S * np.sqrt(T_E) * float(sc.bed_shape(yE, delta))
        return T_E, u_E, Q_E

    # -- moving wall y = h -----------------------------------------------------------
    def wall_values(self, z_h, S):
        """(u_B, Q_B) at the moving wall: Eqs. (11) and (12), L_h from (7)."""
        st = self.state(self.scene.h, z_h, S)
        T_h = st["T"]
        u_B = boundary.wall_slip(S, T_h, self.mat)                               # (11)
        Q_B = boundary.wall_energy_flux(S, u_B, T_h, st["L"], self.mat)          # (12)
        return u_B, Q_B
