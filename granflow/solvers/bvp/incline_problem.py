"""The incline as one boundary-value problem over the whole layer, in the pressure coordinate.

Coordinate
----------
sigma = (p / P)^1/2 in [0, 1], P = p(0) the pressure at the base (an unknown
parameter, solved as ln P): sigma = 0 is the free surface, sigma = 1 the
base. Near the surface the dense-limit closures give nu ~ p^1/2 at a finite
T, so p ~ (H - y)^2 and sigma is linear in the depth there: the surface is
a regular end. Deep down p ~ nu cos(theta) (H - y) and sigma ~ (H - y)^1/2.

Unknowns
--------
y, u, z = ln T and R = Q / p (the energy flux per unit pressure), with

    dy/dsigma = 2 P sigma / p'           p' = -nu cos(theta), the scene's normal balance
    du/dsigma = u' dy/dsigma             u' = tan(theta) / (s/p per unit u'), (2) and (3)
    dz/dsigma = -(R / ((k/p) T)) dy/dsigma          (5): T' = -Q/k
    dR/dsigma = ((s u' - Gamma) / p) dy/dsigma - 2 R / sigma        (4), with Q = p R

Every right-hand side is finite at sigma = 0: p'/p^1/2 = -(nu/p^1/2) cos(theta)
with nu^2/p = (nu^2 g0 / p) / g0 from (2), and k, s u' and Gamma are all
proportional to p at a given T (their ratios to p are taken from the closures
at p = 1). The term -2R/sigma (from p'R/p and the normal balance) is
singular: it is passed to :func:`scipy.integrate.solve_bvp` as its matrix S,
and the regular solution has R(0) = 0 -- which is the free surface's Q = 0
(a finite flux Q = p R through the surface would be the singular mode R ~ 1/sigma^2).

Boundary conditions (five: four unknowns and P)
-----------------------------------------------
sigma = 0 (free surface): y = H, R = 0;
sigma = 1 (base): y = 0, u = u_B of (11) and Q = +Q_B of (12) of the scene's
fixed bumpy wall (normal -1), with s = P tan(theta), p = P and the local T.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from ...physics import closures
from ...scenes.base import Scene

__all__ = ["InclineProblem", "N_UNKNOWNS", "SINGULAR"]

#: Unknowns: y, u, ln T, Q/p.
N_UNKNOWNS = 4
#: The singular matrix of solve_bvp: dR/dsigma = ... - 2 R / sigma.
SINGULAR = np.diag([0.0, 0.0, 0.0, -2.0])
#: Depth (in grain diameters) below which the cold guess holds T at its value there.
_GUESS_SURFACE_DEPTH = 0.5


class InclineProblem:
    """The ODEs, boundary conditions, guess and profiles of one inclined scene."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.mat = scene.material
        self.opt = scene.options
        self.H = scene.h
        self.slope = scene.slope
        self.base = scene.bottom
        self.surface = scene.top

    # -- the closures in the pressure coordinate --------------------------------------
    def local(self, P, sigma, z) -> dict:
        """The local state at sigma for ln T = z and base pressure P (arrays).

        Returns p, T, nu, rho = nu / p^1/2, gamma = u', k1 = k/p, L, G1 =
        Gamma/p and P1 = s u'/p (s = p tan(theta)).
        """
        mat = self.mat
        T = np.exp(z)
        p = P * np.asarray(sigma, dtype=float) ** 2
        nu, dnu = closures.nu_from_pressure(p, T, mat)
        # at p = 0 the closure's nu_c - nu = nu^2/a is 0/0; nu = 0 exactly there
        dnu = np.where(p > 0, dnu, mat.nu_c - nu)
        n2g1 = closures.nu2g0_from_pressure(1.0, T, mat)            # nu^2 g0 / p, Eq. (2)
        rho = np.sqrt(n2g1 / closures.radial_distribution(nu, mat, dnu))
        gamma = self.slope / closures.stress_ratio(1.0, T, mat)     # (2)-(3): s/p = tan(theta)
        L = np.maximum(closures.correlation_length(nu, T, gamma, mat, self.opt), 1e-300)
        return dict(p=p, T=T, nu=nu, rho=rho, gamma=gamma, L=L,
                    k1=closures.conductivity(n2g1, T, mat),         # (5) per unit p
                    G1=closures.dissipation(n2g1, T, L, mat),       # (6) per unit p
                    P1=self.slope * gamma)                          # s u' per unit p

    def dy_dsigma(self, P, st, y=None):
        """2 P sigma / p' = 2 P^1/2 / (p'/p^1/2): p' of the scene's normal balance, linear in nu."""
        return 2.0 * math.sqrt(P) / self.scene.solved_pressure_gradient(st["rho"], 0.0, y)

    @staticmethod
    def base_pressure(par) -> float:
        """P from the parameter ln P (clipped so that a wild Newton iterate stays finite)."""
        return math.exp(min(max(float(par[0]), -600.0), 600.0))

    def rhs(self, sigma, Y, par):
        """d(y, u, ln T, R)/dsigma, without the singular -2R/sigma (solve_bvp's S)."""
        P = self.base_pressure(par)
        st = self.local(P, sigma, Y[2])
        dy = self.dy_dsigma(P, st, Y[0])
        return np.vstack((dy, st["gamma"] * dy, -Y[3] / (st["k1"] * st["T"]) * dy,
                          (st["P1"] - st["G1"]) * dy))

    def base_values(self, z_b, P):
        """(u_0, Q_0, u_B, the base state) at the base for ln T = z_b: (11)-(12) with normal -1."""
        st = self.local(P, np.array([1.0]), np.array([z_b]))
        T, L = float(st["T"][0]), float(st["L"][0])
        s = P * self.slope
        u_B = float(self.base.slip(s, T, P))
        Q_B = float(self.base.energy_supply(s, u_B, T, L, P))
        return float(self.base.grain_velocity(u_B)), float(self.base.energy_flux(Q_B)), u_B, st

    def bc(self, Ya, Yb, par):
        P = self.base_pressure(par)
        u0, Q0, _, _ = self.base_values(float(Yb[2]), P)
        return np.array([Ya[0] - self.H, Ya[3] - self.surface.flux, Yb[0], Yb[1] - u0, Yb[3] - Q0 / P])

    # -- the cold guess ----------------------------------------------------------------
    def guess(self, n: int = 101):
        """(sigma, Y, [ln P]) from the scene's uniform core continued over the layer.

        p = nu_core cos(theta) (H - y), so y = H (1 - sigma^2); T = p (T/p)_core,
        held at its value at a depth of half a grain diameter above it (the
        surface has a finite T); u Bagnold's profile above the slip (11) at the
        base; R = 0.
        """
        sc = self.scene
        sigma = np.linspace(0.0, 1.0, n)
        y = self.H * (1.0 - sigma ** 2)
        core = sc.core_profiles(np.minimum(y, max(self.H - _GUESS_SURFACE_DEPTH, 0.5 * self.H)))
        P = float(sc.core_profiles(0.0)["p"])
        T = core["T"]
        u_B = float(self.base.slip(P * self.slope, T[-1], P))
        u = u_B + sc.core_profiles(y)["u"]
        return sigma, np.vstack((y, u, np.log(T), np.zeros(n))), np.array([math.log(P)])

    # -- profiles ----------------------------------------------------------------------
    def spline(self, x, Y, yp):
        """The collocation's cubic interpolant (as solve_bvp's ``sol``), from nodes and slopes."""
        return CubicHermiteSpline(x, Y, yp, axis=1)

    def profiles(self, x, Y, yp, P, spacing: float = 0.05) -> dict:
        """Profiles on y ascending from the base to the surface: y, u, nu, T, Q, p, log_T.

        The collocation's own nodes plus points at most ``spacing`` apart in
        y, evaluated with its cubic interpolant.
        """
        spl = self.spline(x, Y, yp)
        fine = np.linspace(0.0, 1.0, max(4 * x.size, 2001))
        y_fine = spl(fine)[0]
        n_out = int(min(max(self.H / spacing, 200), 20000))
        targets = np.linspace(0.0, self.H, n_out + 1)
        sig = np.interp(targets, y_fine[::-1], fine[::-1])
        sig = np.unique(np.concatenate((x, sig)))[::-1]          # base (sigma = 1) first
        Yo = spl(sig)
        Yo[:, 0], Yo[:, -1] = Y[:, -1], Y[:, 0]                   # the nodes' own end values
        st = self.local(P, sig, Yo[2])
        y = Yo[0]
        y[0], y[-1] = 0.0, self.H
        return dict(y=y, u=Yo[1], nu=st["nu"], T=st["T"], log_T=Yo[2], Q=st["p"] * Yo[3],
                    p=st["p"], sigma=sig)
