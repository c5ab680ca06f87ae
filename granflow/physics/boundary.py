"""Boundary conditions: Richman's bumpy wall, Eqs. (11)-(12), and the erodible bed, (13)/(25).

The pressure at the moving wall is the unit of stress, so the S of Eqs. (11)-(12)
is also the wall stress ratio S/p.
"""

from __future__ import annotations

import numpy as np

from .closures import J_coefficient, M_coefficient
from .material import Material, ModelOptions

__all__ = [
    "slip_coefficient",
    "wall_slip",
    "wall_dissipation_coefficient",
    "wall_energy_flux",
    "bed_flux_coefficient",
    "bed_energy_flux",
]


def slip_coefficient(mat: Material) -> float:
    """The factor c with u_B = c S T_h^1/2 in Eq. (11).

    c = (pi/2)^1/2 { [1 - 5(1+e)(1+B) sin^2 psi / (2^5/2 J)]
                     / [(2/3) csc^2 psi (1 - cos psi) - cos psi] + 5(1+e)/(2^3/2 J) }.
    """
    e, psi, B = mat.e, mat.psi, mat.B
    J = J_coefficient(e)
    s2 = np.sin(psi) ** 2
    num = 1.0 - 5.0 * (1 + e) * (1 + B) * s2 / (2 ** 2.5 * J)
    den = (2.0 / 3.0) * (1.0 - np.cos(psi)) / s2 - np.cos(psi)
    return float(np.sqrt(np.pi / 2.0) * (num / den + 5.0 * (1 + e) / (2 ** 1.5 * J)))


def wall_slip(S, T_h, mat: Material):
    """Slip velocity at the moving wall, Eq. (11): u_B = c S T_h^1/2."""
    return slip_coefficient(mat) * S * np.sqrt(T_h)


def wall_dissipation_coefficient(mat: Material) -> float:
    """The factor c_w of the wall dissipation c_w T_h^1/2 / L_h in Eq. (12).

    c_w = 2^3/2 (1 - cos psi) csc^2 psi (1 - eps) / pi^1/2.
    """
    psi = mat.psi
    return float(2 ** 1.5 * (1 - np.cos(psi)) / np.sin(psi) ** 2 * (1 - mat.eps) / np.sqrt(np.pi))


def wall_energy_flux(S, u_B, T_h, L_h, mat: Material):
    """Energy supplied to the flow by the moving wall, Eq. (12).

    Q_B = S u_B - 2^3/2 (1 - cos psi) csc^2 psi (1 - eps) T_h^1/2 / (pi^1/2 L_h).
    The condition at y = h is Q(h) = -Q_B (Q points from the fixed wall to
    the moving one).
    """
    return S * u_B - wall_dissipation_coefficient(mat) * np.sqrt(T_h) / L_h


def bed_flux_coefficient(L, mat: Material):
    """The factor 2 [3 M (1-eps) / (pi L)]^1/2 of Eqs. (13)/(25)."""
    M = M_coefficient(mat.e)
    return 2.0 * np.sqrt(3.0 * M * (1.0 - mat.eps) / (np.pi * L))


def bed_energy_flux(p_E, T_E, L, mat: Material, options: ModelOptions | None = None):
    """Energy flux at the erodible bed, Eqs. (13) (planar) and (25) (annular).

    Q_E = -2 p_E [3 M (1-eps) / (pi L)]^1/2 T_E^1/2, with p_E = 1 + 0.6 g delta
    in the planar scene (13) and p_E = 1 in the annular one (25). With
    ``options.bed_flux == "continuous"`` it is divided by (1 + e): the flux of
    a bed whose conductivity is that of Eq. (5) at nu_E (see
    :func:`granflow.physics.closures.bed_conductivity`).
    """
    Q = -p_E * bed_flux_coefficient(L, mat) * np.sqrt(T_E)
    if options is not None and options.bed_flux == "continuous":
        Q = Q / (1 + mat.e)
    return Q
