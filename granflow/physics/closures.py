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

The radial distribution function g0 is the material's choice (``Material.g0``,
:mod:`granflow.physics.radial`): the paper's 2/(nu_c - nu) by default. Every
function here that needs g0 itself, rather than nu^2 g0, takes it from
:func:`radial_distribution` and its relatives, and the inversion of (2) from
the same model; ``nu_c - nu`` keeps full relative accuracy for every g0 that
diverges at nu_c. The Carnahan-Starling g0 does not: under it a cold bed is
jammed at nu_c (:mod:`granflow.physics.radial`, "Jamming").
"""

from __future__ import annotations

import warnings

import numpy as np

from . import normal_balance, radial
from .coefficients import J_coefficient, M_coefficient
from .material import Material, ModelOptions

SQRT_PI = np.sqrt(np.pi)

__all__ = [
    "J_coefficient",
    "M_coefficient",
    "radial_distribution",
    "radial_distribution_derivative",
    "nu2g0",
    "d_nu2g0_dnu",
    "pressure",
    "nu_from_pressure",
    "nu_from_log_temperature",
    "nu2g0_from_pressure",
    "temperature_at",
    "viscosity",
    "shear_stress",
    "conductivity",
    "energy_flux",
    "correlation_length_bracket",
    "correlation_prefactor",
    "correlation_length",
    "dissipation",
    "bed_correlation_length",
    "bed_decay_length",
    "stress_ratio",
    "bed_conductivity",
    "nu_gradient",
    "shear_rate",
    "velocity_gradient",
    "energy_flux_gradient",
    "centrifugal_pressure_gradient",
    "kinetic_bed_decay_length",
    "kinetic_bed_conductivity",
    "kinetic_bed_dissipation",
    "kinetic_bed_log_slope_gradient",
]


def _model_and_nu_c(material):
    """The radial model and nu_c of ``material``; a bare number is nu_c with the paper's g0.

    The number form is the former signature (``nu2g0(nu, nu_c)``): it ignores the
    material's choice of g0, so pass the Material.
    """
    if isinstance(material, Material):
        return radial.G0_MODELS[material.g0], material.nu_c
    if isinstance(material, (bool, np.bool_)) or not isinstance(material, (int, float, np.floating)):
        raise TypeError(f"material must be a granflow Material, got {type(material).__name__}")
    warnings.warn("passing nu_c instead of the Material is deprecated: it always takes the "
                  "paper's g0 = 2/(nu_c - nu); pass the Material so that its g0 applies",
                  DeprecationWarning, stacklevel=3)
    return radial.G0_MODELS["paper"], float(material)


def radial_distribution(nu, material, dnu=None):
    """Radial distribution function at contact g0(nu) of the material's choice (``material.g0``).

    ``"paper"`` (default): g0 = 2/(nu_c - nu) (section 2.1); the others are in
    :data:`granflow.physics.radial.G0_MODELS` with their sources. Pass
    ``dnu = nu_c - nu`` when it is known more accurately than ``nu`` (deep in a
    bed); the Carnahan-Starling g0 does not use it.

    Parameters
    ----------
    nu : float or ndarray
        Volume fraction.
    material : Material
        Its ``g0`` names the function and its ``nu_c`` enters it.
    dnu : float or ndarray, optional
        nu_c - nu.
    """
    model, nu_c = _model_and_nu_c(material)
    return model.g0(nu, nu_c, dnu)


def radial_distribution_derivative(nu, material, dnu=None):
    """dg0/dnu of :func:`radial_distribution` (the paper's: 2/(nu_c - nu)^2)."""
    model, nu_c = _model_and_nu_c(material)
    return model.dg0(nu, nu_c, dnu)


def nu2g0(nu, material, dnu=None):
    """The combination nu^2 g0 of Eqs. (2)-(6) (the paper's: 2 nu^2 / (nu_c - nu))."""
    model, nu_c = _model_and_nu_c(material)
    return model.n2g(nu, nu_c, dnu)


def d_nu2g0_dnu(nu, material, dnu=None):
    """(nu^2 g0)_nu of Eq. (8) (the paper's: 2 nu (2 nu_c - nu) / (nu_c - nu)^2)."""
    model, nu_c = _model_and_nu_c(material)
    return model.dn2g(nu, nu_c, dnu)


def pressure(nu, T, mat: Material, dnu=None):
    """Collisional pressure, Eq. (2): p = 2(1+e) nu^2 g0 T."""
    return 2.0 * (1 + mat.e) * nu2g0(nu, mat, dnu) * T


def nu2g0_from_pressure(p, T, mat: Material):
    """nu^2 g0 = p / (2(1+e)T), Eq. (2) solved for the combination."""
    return p / (2.0 * (1 + mat.e) * T)


def _log_nu2g0(p, log_T, mat: Material):
    """ln(nu^2 g0) = ln p - ln(2(1+e)) - ln T, Eq. (2)."""
    return (np.log(np.asarray(p, dtype=float)) - np.log(2.0 * (1 + mat.e))
            - np.asarray(log_T, dtype=float))


def _scalar(*arrays):
    """0-d arrays as NumPy scalars (what the closed forms return for float input)."""
    return tuple(a[()] if np.ndim(a) == 0 else a for a in arrays)


def nu_from_pressure(p, T, mat: Material):
    """Volume fraction from Eq. (2) given pressure and temperature.

    Paper's g0: with a = p/(4(1+e)T), Eq. (2) reads nu^2 = a (nu_c - nu), whose
    positive root is computed as nu = 2 nu_c / (1 + sqrt(1 + 4 nu_c / a)); then
    nu_c - nu = nu^2 / a (:func:`granflow.physics.normal_balance.dense_root`).
    Both forms are free of cancellation, so nu_c - nu keeps full relative
    accuracy when it is 1e-15 or smaller. The other g0s are inverted by
    :mod:`granflow.physics.radial` to the same accuracy.

    Returns
    -------
    nu, dnu : ndarray
        The volume fraction and nu_c - nu. Under the Carnahan-Starling g0
        (which does not diverge at nu_c) a cold bed is jammed: nu = nu_c and
        dnu = 0 there (:mod:`granflow.physics.radial`, "Jamming").
    """
    if mat.g0 != "paper":
        with np.errstate(divide="ignore"):
            log_X = _log_nu2g0(p, np.log(np.asarray(T, dtype=float)), mat)
        nu, dnu, _ = radial.G0_MODELS[mat.g0].invert(log_X, mat.nu_c)
        return _scalar(nu, dnu)
    a = np.asarray(p, dtype=float) / (4.0 * (1 + mat.e) * np.asarray(T, dtype=float))
    return normal_balance.dense_root(a, mat.nu_c)


def nu_from_log_temperature(p, log_T, mat: Material):
    """:func:`nu_from_pressure` for ln T given, where T itself may underflow.

    Paper's g0: ln a = ln p - ln(4(1+e)) - ln T;
    nu = 2 nu_c / (1 + sqrt(1 + 4 nu_c e^{-ln a})) and ln(nu_c - nu) = 2 ln nu - ln a,
    finite however small T is (nu_c - nu itself underflows to 0 with T, without
    a warning). The other g0s: :mod:`granflow.physics.radial` in the same form.

    Returns
    -------
    nu, dnu, log_dnu : ndarray
        The volume fraction, nu_c - nu and its logarithm (-inf where the
        Carnahan-Starling g0 jams nu at nu_c).
    """
    if mat.g0 != "paper":
        with np.errstate(under="ignore"):
            return _scalar(*radial.G0_MODELS[mat.g0].invert(_log_nu2g0(p, log_T, mat), mat.nu_c))
    log_a = (np.log(np.asarray(p, dtype=float)) - np.log(4.0 * (1 + mat.e))
             - np.asarray(log_T, dtype=float))
    return normal_balance.dense_root_log(log_a, mat.nu_c)


def temperature_at(nu, p, mat: Material, dnu=None):
    """Temperature at which the pressure p holds volume fraction nu (Eq. 2 inverted)."""
    return p / (2.0 * (1 + mat.e) * nu2g0(nu, mat, dnu))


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
    return 8.0 * J * nu2g0(nu, mat, dnu) * np.sqrt(T) * du / (5.0 * SQRT_PI)


def conductivity(nu2g0_value, T, mat: Material):
    """Conductivity k of Eq. (5), Q = -k T': k = 4 M nu^2 g0 T^1/2 / pi^1/2."""
    M = M_coefficient(mat.e)
    return 4.0 * M * nu2g0_value * np.sqrt(T) / SQRT_PI


def energy_flux(nu, T, dT, mat: Material, dnu=None):
    """Flux of fluctuation energy, Eq. (5): Q = -4 M nu^2 g0 T^1/2 T' / pi^1/2."""
    return -conductivity(nu2g0(nu, mat, dnu), T, mat) * dT


def bed_conductivity(p, T, mat: Material, options: ModelOptions | None = None):
    """Conductivity of the bed, the one that makes the interface flux (13)/(25).

    In the bed T' = T/lambda (Eq. 17), so the flux -k T' equals Eq. (13)/(25)
    when k = 2 M p / (pi^1/2 T^1/2); this is (1+e) times the fast-flow
    conductivity (5) evaluated at the same p and T. With
    ``options.bed_flux == "continuous"`` the factor (1+e) is dropped, and with
    ``options.bed_energy == "kinetic"`` the bed has (5) itself
    (:func:`kinetic_bed_conductivity`).
    """
    if options is not None and options.bed_energy == "kinetic":
        return kinetic_bed_conductivity(p, T, mat)
    M = M_coefficient(mat.e)
    k = 2.0 * M * p / (SQRT_PI * np.sqrt(T))
    if options is not None and options.bed_flux == "continuous":
        k = k / (1 + mat.e)
    return k


def correlation_length_bracket(nu, mat: Material):
    """Bracket of Eqs. (7)/(16): 1 + 26(1-eps)/15 * (nu - 0.49)/(0.64 - nu)."""
    return 1.0 + 26.0 * (1.0 - mat.eps) / 15.0 * (nu - 0.49) / (0.64 - nu)


def correlation_prefactor(mat: Material, options: ModelOptions | None = None) -> float:
    """Prefactor of Eq. (7): [4J/(15(1-eps^2))]^1/2 as printed, or [2J/(15(1-eps^2))]^1/2.

    In simple shearing the balance s u' = Gamma of (3) and (6) gives
    T/u'^2 = 2 J L / (15 (1 - eps^2)); with the 2J prefactor (7) then reduces
    to its bracket (what (16) calls L in simple shearing), with 4J to
    2^(1/3) times it. ``options.correlation_prefactor`` chooses ("4J" default).
    """
    k = 2.0 if options is not None and options.correlation_prefactor == "2J" else 4.0
    return float(np.sqrt(k * J_coefficient(mat.e) / (15.0 * (1.0 - mat.eps ** 2))))


def correlation_length(nu, T, du, mat: Material, options: ModelOptions | None = None):
    """Correlation length, Eq. (7).

    L = [4J/(15(1-eps^2))]^1/2 [1 + 26(1-eps)/15 (nu-0.49)/(0.64-nu)]^3/2 u'/T^1/2,
    with ``du`` the shear rate (u', or u' + u/r with the curvilinear option)
    and the prefactor of :func:`correlation_prefactor`.
    For nu < 0.49 the bracket is below 1 (printed form, default). With
    ``options.correlation_length == "floor"`` the result is floored at L = 1.
    The bracket is clipped at 0 so that very dilute states give L = 0 rather
    than NaN (the printed form is undefined there).
    """
    c = correlation_prefactor(mat, options)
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
    dn = d_nu2g0_dnu(nu, mat, dnu)
    return SQRT_PI * Q / (4.0 * M * dn * T ** 1.5) + dp / (2.0 * (1 + mat.e) * dn * T)


# -- the curvilinear shear rate and the centrifugal pressure (annular variants) ------------------

def _curvilinear(options) -> bool:
    return options is not None and options.shear_rate == "curvilinear"


def shear_rate(du, u, curvature, options: ModelOptions | None = None):
    """Shear rate gamma: u' as printed; u' + u/r with ``options.shear_rate == "curvilinear"``.

    In a Couette cell with r = 2h - y (dr/dy = -1) the rate of strain is
    r d(u/r)/dr = -(u' + u/r); ``curvature`` is 1/r (0 in a planar gap).
    """
    return du + curvature * u if _curvilinear(options) else du


def velocity_gradient(gamma, u, curvature, options: ModelOptions | None = None):
    """u' for the shear rate gamma: gamma, or gamma - u/r (curvilinear); :func:`shear_rate` inverted.

    In the fast flow gamma = s/eta (Eq. 3); in the bed gamma = C (s/p) T^1/2 (Eqs. 14/26).
    """
    return gamma - curvature * u if _curvilinear(options) else gamma


def energy_flux_gradient(production, dissipation_value, Q, curvature,
                         options: ModelOptions | None = None):
    """Q' from the fluctuation energy balance, Eq. (4)/(10)/(24): s gamma - Gamma.

    With the curvilinear option the divergence is cylindrical,
    (1/r) d(r Q_r)/dr with Q_r = -Q, which is Q' - Q/r; the balance
    -div Q + s gamma - Gamma = 0 then gives Q' = s gamma - Gamma + Q/r.
    """
    dQ = production - dissipation_value
    return dQ + curvature * Q if _curvilinear(options) else dQ


def centrifugal_pressure_gradient(nu, u, curvature, options: ModelOptions | None = None):
    """dp/dy of the radial momentum balance: -nu u^2 / r with ``options.pressure == "centrifugal"``.

    dp/dr = rho_p nu u^2 / r (the centripetal acceleration of the grains is
    borne by the pressure gradient) and dr/dy = -1; zero otherwise (the
    uniform pressure of section 3, or a planar gap).
    """
    if options is not None and options.pressure == "centrifugal":
        return -nu * u * u * curvature
    return np.zeros_like(np.asarray(u * curvature, dtype=float))


# -- the kinetic bed (bed_energy = "kinetic") ----------------------------------------------------

def kinetic_bed_decay_length(mat: Material):
    """Decay length l of T^1/2 in the kinetic bed: l^2 = 2 M L / (3 (1 - eps^2)), L of Eq. (16).

    With k of (5) and Gamma of (6) written with nu^2 g0 = p/(2(1+e)T) and
    w = T^1/2: k T' = 4 M p w' / ((1+e) pi^1/2) and
    Gamma = 6 (1-eps^2) p w / ((1+e) pi^1/2 L), so the steady bed without
    production, (k T')' = Gamma, is (p w')' = p w / l^2.
    """
    return np.sqrt(2.0 * M_coefficient(mat.e) * bed_correlation_length(mat)
                   / (3.0 * (1.0 - mat.eps ** 2)))


def kinetic_bed_conductivity(p, T, mat: Material):
    """Conductivity of the kinetic bed: (5) at the local state, 2 M p / ((1+e) pi^1/2 T^1/2)."""
    return conductivity(nu2g0_from_pressure(p, T, mat), T, mat)


def kinetic_bed_dissipation(p, T, mat: Material):
    """Dissipation in the kinetic bed: (6) with L of (16), 6 (1-eps^2) p T^1/2 / ((1+e) pi^1/2 L)."""
    return dissipation(nu2g0_from_pressure(p, T, mat), T, bed_correlation_length(mat), mat)


def kinetic_bed_log_slope_gradient(rho, dlnp, mat: Material):
    """rho' for rho = w'/w in the kinetic bed: 1/l^2 - rho^2 - (p'/p) rho.

    (p w')' = p w / l^2 divided by p w, with w''/w = rho' + rho^2. At uniform
    p the decaying solution has rho = 1/l; ``dlnp`` is p'/p.
    """
    l = kinetic_bed_decay_length(mat)
    return 1.0 / (l * l) - rho * rho - dlnp * rho
