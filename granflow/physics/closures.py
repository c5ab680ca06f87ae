"""Constitutive relations of extended kinetic theory, Eqs. (2)-(10) and (14)-(16).

Everything is dimensionless: lengths in grain diameters d, velocities in
(P/rho_p)^1/2, stresses in the pressure P at the moving wall, so rho_p = d = 1.
Every function is vectorised over NumPy arrays and is the single home of its
formula: the BVP reference and the finite-volume solver call the same code.

Volume fraction near nu_c
-------------------------
Deep in the bed nu approaches nu_c to within round-off, so ``nu_c - nu`` must
never be formed by subtraction. :func:`nu_from_pressure` solves Eq. (2) for nu
given p/T and returns the pair (nu, nu_c - nu), both to full relative accuracy.
Wherever only nu^2 g0 is needed it is taken from p and T directly
(:func:`nu2g0_from_pressure`), which involves no cancellation at all.
"""

from __future__ import annotations

import numpy as np

from .coefficients import J_coefficient, M_coefficient
from .material import Material, ModelOptions

SQRT_PI = np.sqrt(np.pi)

__all__ = [
    "J_coefficient",
    "M_coefficient",
    "radial_distribution",
    "nu2g0",
    "d_nu2g0_dnu",
    "pressure",
    "nu_from_pressure",
    "nu2g0_from_pressure",
    "temperature_at",
    "viscosity",
    "shear_stress",
    "conductivity",
    "energy_flux",
    "correlation_length_bracket",
    "correlation_length",
    "dissipation",
    "bed_correlation_length",
    "bed_decay_length",
    "stress_ratio",
    "bed_conductivity",
    "nu_gradient",
]


def radial_distribution(nu, nu_c, dnu=None):
    """Radial distribution at contact g0 = 2/(nu_c - nu) (section 2.1).

    Pass ``dnu = nu_c - nu`` when it is known more accurately than ``nu``.
    """
    d = (nu_c - nu) if dnu is None else dnu
    return 2.0 / d


def nu2g0(nu, nu_c, dnu=None):
    """The combination nu^2 g0 = 2 nu^2 / (nu_c - nu)."""
    d = (nu_c - nu) if dnu is None else dnu
    return 2.0 * nu ** 2 / d


def d_nu2g0_dnu(nu, nu_c, dnu=None):
    """(nu^2 g0)_nu of Eq. (8): 2 nu (2 nu_c - nu) / (nu_c - nu)^2."""
    d = (nu_c - nu) if dnu is None else dnu
    return 2.0 * nu * (nu_c + d) / d ** 2


def pressure(nu, T, mat: Material, dnu=None):
    """Collisional pressure, Eq. (2): p = 2(1+e) nu^2 g0 T."""
    return 2.0 * (1 + mat.e) * nu2g0(nu, mat.nu_c, dnu) * T


def nu2g0_from_pressure(p, T, mat: Material):
    """nu^2 g0 = p / (2(1+e)T), Eq. (2) solved for the combination."""
    return p / (2.0 * (1 + mat.e) * T)


def nu_from_pressure(p, T, mat: Material):
    """Volume fraction from Eq. (2) given pressure and temperature.

    With a = p/(4(1+e)T), Eq. (2) reads nu^2 = a (nu_c - nu), whose positive
    root is computed as nu = 2 nu_c / (1 + sqrt(1 + 4 nu_c / a)); then
    nu_c - nu = nu^2 / a. Both forms are free of cancellation, so nu_c - nu
    keeps full relative accuracy when it is 1e-15 or smaller.

    Returns
    -------
    nu, dnu : ndarray
        The volume fraction and nu_c - nu.
    """
    a = np.asarray(p, dtype=float) / (4.0 * (1 + mat.e) * np.asarray(T, dtype=float))
    with np.errstate(divide="ignore"):
        # 2 nu_c / (1 + sqrt(1 + 4 nu_c / a)): no a*a, so no overflow for T -> 0.
        nu = 2.0 * mat.nu_c / (1.0 + np.sqrt(1.0 + 4.0 * mat.nu_c / a))
    dnu = nu * nu / a
    # For a >> 1 the root can round one ulp above nu_c; dnu is unaffected.
    return np.minimum(nu, mat.nu_c), dnu


def temperature_at(nu, p, mat: Material, dnu=None):
    """Temperature at which the pressure p holds volume fraction nu (Eq. 2 inverted)."""
    return p / (2.0 * (1 + mat.e) * nu2g0(nu, mat.nu_c, dnu))


def viscosity(p, T, mat: Material):
    """Effective viscosity eta with s = eta u'.

    Eq. (3) gives eta = 8 J nu^2 g0 T^1/2 / (5 pi^1/2); with Eq. (2) this is
    eta = 4 J p / (5 pi^1/2 (1+e) T^1/2), which is also the bed's stress ratio
    (14)/(26). One expression therefore serves fast flow and bed.
    """
    J = J_coefficient(mat.e)
    return 4.0 * J * p / (5.0 * SQRT_PI * (1 + mat.e) * np.sqrt(T))


def shear_stress(nu, T, du, mat: Material, dnu=None):
    """Shear stress, Eq. (3): s = 8 J nu^2 g0 T^1/2 u' / (5 pi^1/2)."""
    J = J_coefficient(mat.e)
    return 8.0 * J * nu2g0(nu, mat.nu_c, dnu) * np.sqrt(T) * du / (5.0 * SQRT_PI)


def conductivity(nu2g0_value, T, mat: Material):
    """Conductivity k of Eq. (5), Q = -k T': k = 4 M nu^2 g0 T^1/2 / pi^1/2."""
    M = M_coefficient(mat.e)
    return 4.0 * M * nu2g0_value * np.sqrt(T) / SQRT_PI


def energy_flux(nu, T, dT, mat: Material, dnu=None):
    """Flux of fluctuation energy, Eq. (5): Q = -4 M nu^2 g0 T^1/2 T' / pi^1/2."""
    return -conductivity(nu2g0(nu, mat.nu_c, dnu), T, mat) * dT


def bed_conductivity(p, T, mat: Material, options: ModelOptions | None = None):
    """Conductivity of the bed, the one that makes the interface flux (13)/(25).

    In the bed T' = T/lambda (Eq. 17), so the flux -k T' equals Eq. (13)/(25)
    when k = 2 M p / (pi^1/2 T^1/2); this is (1+e) times the fast-flow
    conductivity (5) evaluated at the same p and T. With
    ``options.bed_flux == "continuous"`` the factor (1+e) is dropped.
    """
    M = M_coefficient(mat.e)
    k = 2.0 * M * p / (SQRT_PI * np.sqrt(T))
    if options is not None and options.bed_flux == "continuous":
        k = k / (1 + mat.e)
    return k


def correlation_length_bracket(nu, mat: Material):
    """Bracket of Eqs. (7)/(16): 1 + 26(1-eps)/15 * (nu - 0.49)/(0.64 - nu)."""
    return 1.0 + 26.0 * (1.0 - mat.eps) / 15.0 * (nu - 0.49) / (0.64 - nu)


def correlation_length(nu, T, du, mat: Material, options: ModelOptions | None = None):
    """Correlation length, Eq. (7).

    L = [4J/(15(1-eps^2))]^1/2 [1 + 26(1-eps)/15 (nu-0.49)/(0.64-nu)]^3/2 u'/T^1/2.
    For nu < 0.49 the bracket is below 1 (printed form, default). With
    ``options.correlation_length == "floor"`` the result is floored at L = 1.
    The bracket is clipped at 0 so that very dilute states give L = 0 rather
    than NaN (the printed form is undefined there).
    """
    J = J_coefficient(mat.e)
    c = np.sqrt(4.0 * J / (15.0 * (1.0 - mat.eps ** 2)))
    f = np.maximum(correlation_length_bracket(nu, mat), 0.0)
    L = c * f ** 1.5 * np.abs(du) / np.sqrt(T)
    if options is not None and options.correlation_length == "floor":
        L = np.maximum(L, 1.0)
    return L


def dissipation(nu2g0_value, T, L, mat: Material):
    """Collisional dissipation, Eq. (6): Gamma = 12(1-eps^2) nu^2 g0 T^3/2 / (pi^1/2 L)."""
    return 12.0 * (1.0 - mat.eps ** 2) * nu2g0_value * T ** 1.5 / (SQRT_PI * L)


def bed_correlation_length(mat: Material):
    """Correlation length in the bed, Eq. (16): the bracket of (7) at nu_c."""
    return correlation_length_bracket(mat.nu_c, mat)


def bed_decay_length(mat: Material):
    """Decay length of T in the bed, Eq. (15): lambda = [L M / (3(1-eps))]^1/2."""
    return np.sqrt(bed_correlation_length(mat) * M_coefficient(mat.e) / (3.0 * (1.0 - mat.eps)))


def stress_ratio(du, T, mat: Material):
    """Bed stress ratio, Eqs. (14)/(26): s/p = 4J u' / (5 pi^1/2 (1+e) T^1/2)."""
    J = J_coefficient(mat.e)
    return 4.0 * J * du / (5.0 * SQRT_PI * (1 + mat.e) * np.sqrt(T))


def nu_gradient(nu, T, Q, dp, mat: Material, dnu=None):
    """Volume-fraction gradient of Eqs. (8)/(22).

    nu' = pi^1/2 Q / (4 M (nu^2 g0)_nu T^3/2) + p' / (2(1+e) (nu^2 g0)_nu T),
    with p' = -0.6 g (planar, Eq. 8) or 0 (annular, Eq. 22). The solvers
    integrate T instead of nu; this form is kept to check them against the print.
    """
    M = M_coefficient(mat.e)
    dn = d_nu2g0_dnu(nu, mat.nu_c, dnu)
    return SQRT_PI * Q / (4.0 * M * dn * T ** 1.5) + dp / (2.0 * (1 + mat.e) * dn * T)
