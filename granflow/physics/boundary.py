"""Boundary conditions: Richman's bumpy wall, Eqs. (11)-(12), and the erodible bed, (13)/(25).

Eqs. (11)-(12) are printed for the moving wall, where the pressure is the unit
of stress (p = 1). For a wall under another pressure p the slip takes the
stress ratio S/p and the wall dissipation scales with p, which is what the
optional argument ``p`` does; with p = 1 they are the printed forms.

Signs: S is the shear stress s = eta u' at the wall and u_B the slip of the
grains relative to the wall, of the sign of S; Q_B is the energy the wall
supplies to the grains. Which way these act on the profiles depends on the
side of the gap the wall is on; the boundary objects of
:mod:`granflow.scenes.boundaries` apply them by their outward normal.
"""

from __future__ import annotations

import numpy as np

from . import coefficients
from .closures import (
    SQRT_PI,
    M_coefficient,
    bed_correlation_length,
    correlation_length,
    kinetic_bed_decay_length,
)
from .material import Material, ModelOptions

__all__ = [
    "slip_coefficient",
    "wall_slip",
    "wall_dissipation_coefficient",
    "wall_energy_flux",
    "bed_flux_coefficient",
    "bed_energy_flux",
    "kinetic_bed_energy_flux",
    "interface_correlation_length",
    "bed_conductivity_for_flux",
]


def slip_coefficient(mat: Material) -> float:
    """The factor c with u_B = c (S/p) T_h^1/2 in Eq. (11).

    c = (pi/2)^1/2 { [1 - 5(1+e)(1+B) sin^2 psi / (2^5/2 J)]
                     / [(2/3) csc^2 psi (1 - cos psi) - cos psi] + 5(1+e)/(2^3/2 J) }.
    """
    return coefficients.wall_slip_coefficient(mat.e, mat.psi, mat.B)


def wall_slip(S, T_h, mat: Material, p=1.0):
    """Slip velocity at a bumpy wall, Eq. (11): u_B = c (S/p) T_h^1/2."""
    return slip_coefficient(mat) * (S / p) * np.sqrt(T_h)


def wall_dissipation_coefficient(mat: Material) -> float:
    """The factor c_w of the wall dissipation c_w p T_h^1/2 / L_h in Eq. (12).

    c_w = 2^3/2 (1 - cos psi) csc^2 psi (1 - eps) / pi^1/2.
    """
    return coefficients.wall_dissipation_coefficient(mat.eps, mat.psi)


def wall_energy_flux(S, u_B, T_h, L_h, mat: Material, p=1.0):
    """Energy supplied to the flow by a bumpy wall, Eq. (12).

    Q_B = S u_B - 2^3/2 (1 - cos psi) csc^2 psi (1 - eps) p T_h^1/2 / (pi^1/2 L_h).
    At the moving wall y = h the condition is Q(h) = -Q_B (Q points from the
    fixed wall to the moving one).
    """
    return S * u_B - wall_dissipation_coefficient(mat) * p * np.sqrt(T_h) / L_h


def bed_flux_coefficient(L, mat: Material):
    """The factor 2 [3 M (1-eps) / (pi L)]^1/2 of Eqs. (13)/(25).

    Infinite (not an exception) where L = 0, the limit of (7) for states so
    dilute that its bracket vanishes.
    """
    M = M_coefficient(mat.e)
    with np.errstate(divide="ignore"):
        return 2.0 * np.sqrt(3.0 * M * (1.0 - mat.eps) / (np.pi * np.asarray(L, dtype=float)))


def kinetic_bed_energy_flux(p_E, T_E, slope, mat: Material):
    """Energy flux at the top of the kinetic bed, Q_E = -k T'.

    Q_E = -4 M p_E rho_E T_E^1/2 / (pi^1/2 (1+e)): k is the conductivity (5)
    at the interface state and rho_E = w'/w of w = T^1/2 there
    (k T' = 4 M p w' / ((1+e) pi^1/2)); rho_E = 1/l at uniform pressure
    (:func:`granflow.physics.closures.kinetic_bed_decay_length`). The ratio
    to (13)/(25) at rho_E = 1/l is (2(1+eps))^1/2 / (1+e).
    """
    return -4.0 * M_coefficient(mat.e) * p_E * slope * np.sqrt(T_E) / (SQRT_PI * (1 + mat.e))


def bed_energy_flux(p_E, T_E, L, mat: Material, options: ModelOptions | None = None, slope=None):
    """Energy flux at the erodible bed, Eqs. (13) (planar) and (25) (annular).

    Q_E = -2 p_E [3 M (1-eps) / (pi L)]^1/2 T_E^1/2, with p_E = 1 + 0.6 g delta
    in the planar scene (13) and p_E = 1 in the annular one (25): the flux
    toward a bed that lies below the fast flow. With
    ``options.bed_flux == "continuous"`` it is divided by (1 + e): the flux of
    a bed whose conductivity is that of Eq. (5) at nu_E (see
    :func:`granflow.physics.closures.bed_conductivity`). With
    ``options.bed_energy == "kinetic"`` it is :func:`kinetic_bed_energy_flux`
    with ``slope`` = w'/w at the interface (default 1/l, uniform pressure);
    L is then not used.
    """
    if options is not None and options.bed_energy == "kinetic":
        if slope is None:
            slope = 1.0 / kinetic_bed_decay_length(mat)
        return kinetic_bed_energy_flux(p_E, T_E, slope, mat)
    Q = -p_E * bed_flux_coefficient(L, mat) * np.sqrt(T_E)
    if options is not None and options.bed_flux == "continuous":
        Q = Q / (1 + mat.e)
    return Q


def interface_correlation_length(nu, T, du, mat: Material, options: ModelOptions | None = None,
                                 L_fast=None):
    """The correlation length L_{h-delta} that enters the bed flux (13)/(25).

    ``options.interface_L == "fast"`` (default): Eq. (7) with the fast-flow
    state at the interface (volume fraction nu, temperature T, shear rate du),
    or ``L_fast`` when the caller has already evaluated (7) there;
    ``"bed"``: L of Eq. (16), the value behind the decay length (15). Where
    the bed reaches the moving wall (no fast flow) the same rule applies with
    the wall state, the delta -> 0 limit of the fast-flow conditions.
    """
    if options is not None and options.interface_L == "bed":
        return bed_correlation_length(mat)
    return correlation_length(nu, T, du, mat, options) if L_fast is None else L_fast


def bed_conductivity_for_flux(Q_E, T_E, lam):
    """The uniform bed conductivity kappa_b that draws Q_E under Eq. (17).

    In a bed with T = T_E exp(-(y_E - y)/lambda) the flux -kappa_b T' at the
    interface is -kappa_b T_E / lambda; it equals Q_E when
    kappa_b = -Q_E lambda / T_E.
    """
    return -Q_E * lam / T_E
