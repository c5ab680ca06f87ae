"""Closed forms of steady, fully developed flow down an incline: the uniform core.

Units of the incline: lengths in d, velocities in (g d)^1/2, stresses in
rho_p g d (dimensionless gravity 1). Angles here are in radians.

The balance of momentum of a steady, fully developed flow down a plane
inclined at theta is exact: s' = -nu sin(theta) and p' = -nu cos(theta), so
with s = p = 0 at the free surface s = p tan(theta) at every depth. Then
(2) and (3) fix the shear rate in units of the temperature everywhere,

    u' / T^1/2 = 5 pi^1/2 (1 + e) tan(theta) / (4 J)        (:func:`shear_rate_ratio`),

whatever the volume fraction. Where the flow is uniform (the core of a deep
flow, Q = 0), production equals dissipation, s u' = Gamma; with (2), (6) and
the ratio above this fixes the correlation length

    L_core = 6 (1 - eps^2) / ((1 + e) pi^1/2 tan(theta) gamma)
           = 24 J (1 - eps^2) / (5 pi (1 + e)^2 tan^2 theta)   (:func:`core_correlation_length`),

and (7), L = c f(nu)^3/2 gamma with gamma = u'/T^1/2, c the prefactor of (7)
and f its bracket, then fixes the bracket of the core,

    f(nu_core) = [L_core / (c gamma)]^2/3 = K / tan^2 theta,
    K = [96 J^2 (1 - eps^2) / (25 pi^3/2 (1 + e)^3 c)]^2/3     (:func:`core_bracket`),

which the bracket's inverse turns into nu_core(theta) (:func:`core_volume_fraction`).
f grows with nu, so nu_core falls as theta grows. A uniform core exists
between theta_min, where nu_core = nu_c (tan^2 theta_min = K / f(nu_c)),
and theta_max, where nu_core = 0 (tan^2 theta_max = K / f(0), when f(0) > 0);
with the floor L >= 1 (``correlation_length="floor"``) the balance also needs
L_core >= 1, tan^2 theta <= 24 J (1 - eps^2) / (5 pi (1 + e)^2)
(:func:`angle_window`). The radial distribution g0 does not enter nu_core: it
cancels between (2), (3) and (6), so nu_core and the window are the same for
every g0 of :mod:`granflow.physics.radial` (the material's ``g0``); the
temperature of the core and Bagnold's coefficient below do depend on it.

In the core the pressure grows as p = nu_core cos(theta) (H - y), T = p /
(2 (1 + e) nu_core^2 g0(nu_core)) grows linearly with depth and u' =
gamma T^1/2 gives Bagnold's profile u_s - u = A (H - y)^3/2
(:func:`bagnold_coefficient`); its depth average makes the Froude number
u_mean / (H cos theta)^1/2 = H / h* with h* = cos(theta)^1/2 / (3 A / 5)
when the slip at the base is neglected (:func:`flow_rule_length`).
"""

from __future__ import annotations

import math

import numpy as np

from .closures import (
    J_coefficient,
    correlation_length_bracket,
    correlation_prefactor,
    pressure,
    stress_ratio,
)
from .material import Material, ModelOptions

__all__ = ["shear_rate_ratio", "core_correlation_length", "core_bracket", "bracket_inverse",
           "core_volume_fraction", "angle_window", "bagnold_coefficient", "flow_rule_length",
           "core_temperature_per_pressure"]

#: The ends 0.49 and 0.64 of the bracket of Eqs. (7)/(16).
_NU_LOW, _NU_HIGH = 0.49, 0.64


def shear_rate_ratio(theta, mat: Material):
    """u'/T^1/2 = 5 pi^1/2 (1 + e) tan(theta) / (4 J): (2) and (3) with s/p = tan(theta).

    The inverse of :func:`granflow.physics.closures.stress_ratio` at s/p = tan(theta).
    """
    return np.tan(theta) / stress_ratio(1.0, 1.0, mat)


def core_correlation_length(theta, mat: Material):
    """L of a uniform core, from s u' = Gamma: 24 J (1 - eps^2) / (5 pi (1 + e)^2 tan^2 theta)."""
    J = J_coefficient(mat.e)
    return 24.0 * J * (1.0 - mat.eps ** 2) / (5.0 * math.pi * (1 + mat.e) ** 2 * np.tan(theta) ** 2)


def core_bracket(theta, mat: Material, options: ModelOptions | None = None):
    """The bracket f of Eq. (7) in a uniform core: [L_core / (c u'/T^1/2)]^2/3 = K / tan^2 theta."""
    c = correlation_prefactor(mat, options)
    return (core_correlation_length(theta, mat) / (c * shear_rate_ratio(theta, mat))) ** (2.0 / 3.0)


def bracket_inverse(f, mat: Material):
    """nu with f(nu) = f for the bracket of (7), 1 + a (nu - 0.49)/(0.64 - nu), a = 26(1 - eps)/15.

    (f - 1)(0.64 - nu) = a (nu - 0.49) gives nu = (0.64 (f - 1) + 0.49 a) / (f - 1 + a);
    the inverse of :func:`granflow.physics.closures.correlation_length_bracket` on nu < 0.64.
    """
    a = 26.0 * (1.0 - mat.eps) / 15.0
    f = np.asarray(f, dtype=float)
    return (_NU_HIGH * (f - 1.0) + _NU_LOW * a) / (f - 1.0 + a)


def core_volume_fraction(theta, mat: Material, options: ModelOptions | None = None):
    """nu_core(theta) of a uniform core: the bracket's inverse at :func:`core_bracket`.

    Meaningful inside :func:`angle_window` only (outside it is above nu_c or below 0).
    """
    return bracket_inverse(core_bracket(theta, mat, options), mat)


def angle_window(mat: Material, options: ModelOptions | None = None) -> tuple[float, float]:
    """(theta_min, theta_max) in radians: the angles at which a uniform core exists.

    theta_min: nu_core = nu_c; theta_max: nu_core = 0, or (with the floor
    L >= 1 of ``options.correlation_length``) L_core = 1, whichever is lower;
    pi/2 when neither bounds it (a bracket f(0) <= 0 and no floor).
    """
    K = core_bracket(math.pi / 4.0, mat, options)          # tan = 1: f_core = K
    theta_min = math.atan(math.sqrt(K / float(correlation_length_bracket(mat.nu_c, mat))))
    f0 = float(correlation_length_bracket(0.0, mat))
    theta_max = math.atan(math.sqrt(K / f0)) if f0 > 0 else math.pi / 2.0
    if options is not None and options.correlation_length == "floor":
        L1 = float(core_correlation_length(math.pi / 4.0, mat))   # L_core at tan = 1
        theta_max = min(theta_max, math.atan(math.sqrt(L1)))
    return theta_min, theta_max


def core_temperature_per_pressure(theta, mat: Material, options: ModelOptions | None = None):
    """T/p in the core: 1 / (2 (1 + e) nu_core^2 g0(nu_core)), Eq. (2) with the material's g0."""
    nu = core_volume_fraction(theta, mat, options)
    return 1.0 / pressure(nu, 1.0, mat)


def bagnold_coefficient(theta, mat: Material, options: ModelOptions | None = None):
    """A of Bagnold's profile u_s - u = A (H - y)^3/2 in a deep flow.

    With p = nu_core cos(theta) (H - y) and T = p (T/p)_core, u' = gamma T^1/2
    integrates to A = (2/3) gamma [nu_core cos(theta) (T/p)_core]^1/2.
    """
    nu = core_volume_fraction(theta, mat, options)
    Tp = core_temperature_per_pressure(theta, mat, options)
    return 2.0 / 3.0 * shear_rate_ratio(theta, mat) * np.sqrt(nu * np.cos(theta) * Tp)


def flow_rule_length(theta, mat: Material, options: ModelOptions | None = None):
    """h* = cos(theta)^1/2 / (3 A / 5): the Bagnold flow rule is Froude = H / h*.

    The depth average of u_s - A (H - y)^3/2 is u_s - (2/5) A H^3/2; with u_s
    = u_slip + A H^3/2 and the slip neglected, u_mean / (H cos theta)^1/2 =
    (3/5) A H / cos(theta)^1/2.
    """
    return np.sqrt(np.cos(theta)) / (0.6 * bagnold_coefficient(theta, mat, options))
