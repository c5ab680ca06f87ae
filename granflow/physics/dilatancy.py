"""The dilatant time-dependent frame: the normal velocity of the grains and its terms.

The paper writes steady equations only. In the dilatant frame
(``ModelOptions(frame="dilatant")``) the time-dependent balances conserve
mass; rho_p = d = 1 and, in the frame of the moving (shearing) wall, y in
[b(t), h] with the moving wall at y = h and the fixed wall at y = b(t)::

    mass            nu_t + r^-1 (r nu w)_y = 0,   w(h) = 0,   db/dt = w(b)
    normal momentum p = p(y), quasi-static as in the steady equations, so nu = nu(p, T) by Eq. (2)
    tangential      nu (u_t + w r^-1 (r u)_y) = r^-2 (r^2 s)_y
    energy          (3/2) nu (T_t + w T_y) = -Q_y + s gamma - Gamma - p r^-1 (r w)_y

with r the weight of the scene's momentum balance (1 in a planar gap, the
distance from the axis in an annular one; r^-1 (r u)_y is the advection of
angular momentum, r^-1 (r w)_y the divergence of w in that geometry). With
the mass balance the compression work is -p r^-1 (r w)_y = (p / nu) D nu / Dt,
D/Dt = d/dt + w d/dy, and at a fixed height p does not change, so
nu_t = (d nu / d ln T)_p (ln T)_t. The energy balance then reads, for phi = ln T,

    [(3/2) nu T + C_d] phi_t + [(3/2) nu T_y - (p / nu) nu_y] w = -Q_y + s gamma - Gamma,

with the dilatancy capacity C_d = -(p / nu) (d nu / d ln T)_p > 0 of
:func:`dilatancy_capacity`: heating at fixed p dilates the grains, and the
work they do against p is drawn from the fluctuation energy. In the bed the
same terms act on the bed balance (its nu is Eq. (2) too). The steady states
(w = 0) are those of the paper in every frame.

Each formula is written once here; the discrete models (the finite-volume
frame of :mod:`granflow.solvers.transient.frames` and the sharp-interface
frame of :mod:`granflow.solvers.sharp.frames`) call these functions.
"""

from __future__ import annotations

import numpy as np

from .closures import d_nu2g0_dnu, nu2g0
from .material import Material

__all__ = ["nu_log_temperature_derivative", "nu_pressure_derivative", "dilatancy_capacity",
           "energy_advection", "momentum_advection", "normal_velocity", "compression_work"]


def nu_log_temperature_derivative(nu, mat: Material, dnu=None):
    """(d nu / d ln T) at fixed p, from Eq. (2): -nu^2 g0 / (nu^2 g0)_nu (< 0).

    p = 2(1+e) nu^2 g0 T at fixed p gives (nu^2 g0)_nu d nu = -nu^2 g0 d ln T,
    with the material's g0 (``material.g0``). Pass ``dnu = nu_c - nu`` when it
    is known more accurately than ``nu`` (deep in the bed it is proportional to
    T under the paper's g0, and the derivative vanishes with it).
    """
    return -nu2g0(nu, mat, dnu) / d_nu2g0_dnu(nu, mat, dnu)


def nu_pressure_derivative(nu, p, mat: Material, dnu=None):
    """(d nu / d p) at fixed T, from Eq. (2): nu^2 g0 / (p (nu^2 g0)_nu) (> 0)."""
    return nu2g0(nu, mat, dnu) / (np.asarray(p, dtype=float) * d_nu2g0_dnu(nu, mat, dnu))


def dilatancy_capacity(nu, p, mat: Material, dnu=None):
    """C_d = -(p / nu) (d nu / d ln T)_p: the compression work per unit change of ln T.

    The energy per unit volume that grains heated at fixed pressure spend on
    dilating against p; it adds to (3/2) nu T, the mass of phi = ln T in the
    fluctuation energy balance. For Eq. (2) with g0 = 2/(nu_c - nu) it is
    4 (1+e) nu^2 T / (2 nu_c - nu): between 4 and 5 times (3/2) nu T in the
    dense states of the paper's sets.
    """
    return -np.asarray(p, dtype=float) * nu_log_temperature_derivative(nu, mat, dnu) / nu


def energy_advection(nu, dT, p, dnu_dy):
    """Coefficient of w in the energy balance: (3/2) nu T_y - (p / nu) nu_y.

    The advection of the fluctuation energy, (3/2) nu w T_y, and the part
    (p / nu) w nu_y of the compression work (p / nu) D nu / Dt that the grains
    carried by w meet in a density gradient.
    """
    return 1.5 * nu * dT - np.asarray(p, dtype=float) * dnu_dy / nu


def momentum_advection(nu, advected):
    """Coefficient of w in the tangential momentum balance: nu r^-1 (r u)_y (``advected``)."""
    return nu * advected


def normal_velocity(mass_flux, r, nu):
    """w from the normal mass flux r nu w (the integral of r nu_t from y up to the moving wall)."""
    return mass_flux / (np.asarray(r, dtype=float) * nu)


def compression_work(p, nu, material_rate):
    """The compression work -p div w = (p / nu) D nu / Dt, from the mass balance."""
    return np.asarray(p, dtype=float) * material_rate / nu
