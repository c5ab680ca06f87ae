"""Beds without a closed form: the kinetic bed under a varying pressure and the centrifugal bed.

Both are written for w = T^1/2 and its logarithmic slope rho = w'/w, which is
1/(2 lambda) in the printed bed (17) and 1/l in the kinetic bed at uniform
pressure (:func:`granflow.physics.closures.kinetic_bed_decay_length`). The bed
velocity is scaled by the local C S w, u = C S w U, C = 5 pi^1/2 (1+e)/(4J),
so that (14)/(26), u' + k u = C (s/p) w (k = 1/r with the curvilinear shear
rate, else 0), becomes

    U' = (s/S)/p - (rho + k) U,        U(0) = 0,

which is bounded and smooth however far the bed extends (U ~ (s/S)/(p rho)).

Kinetic bed, pressure known (:func:`kinetic_bed_profile`)
    (p w')' = p w / l^2 gives rho' = 1/l^2 - rho^2 - (p'/p) rho. It is
    integrated upward from the fixed wall with rho(0) = 1/l (the decaying
    condition at uniform pressure, T' = 2T/l), which is the stable direction,
    together with R = int_0^y rho and U, once per scene. Then
    w(y) = w_E e^{R(y) - R(y_E)} for any interface y_E.

Centrifugal bed (:func:`coupled_bed_rhs`)
    The pressure falls by the centrifugal term, p' = -nu u^2/r, from p(0) = 1,
    so the bed's p, u and T are coupled to the state at the interface. With
    1 - p = (C S w)^2 P the unknowns are (U, P, W = ln w) and, in the kinetic
    bed, rho:

        U' = (s/S)/p - (rho + k) U,      P' = nu U^2 / r - 2 rho P,      W' = rho,
        rho' = 1/l^2 - rho^2 - (p'/p) rho   (kinetic; rho = 1/(2 lambda) in the paper's bed),

    with U(0) = P(0) = 0 (and rho(0) = 1/l); the BVP closes them at the interface.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from . import closures
from .bed import bed_velocity_prefactor
from .material import Material, ModelOptions

__all__ = ["KineticBedProfile", "kinetic_bed_profile", "coupled_bed_size", "coupled_bed_rhs",
           "coupled_bed_state", "bed_log_slope"]

#: Relative and absolute tolerances of the integration of the kinetic bed profile.
_RTOL, _ATOL = 1e-11, 1e-13


def bed_log_slope(mat: Material, options: ModelOptions | None) -> float:
    """rho = w'/w of w = T^1/2 at uniform pressure: 1/(2 lambda) (Eq. 17) or 1/l (kinetic)."""
    if options is not None and options.bed_energy == "kinetic":
        return float(1.0 / closures.kinetic_bed_decay_length(mat))
    return float(0.5 / closures.bed_decay_length(mat))


class KineticBedProfile:
    """rho(y), R(y) = int_0^y rho and U(y) of the kinetic bed under a known pressure, on [0, h].

    Built by :func:`kinetic_bed_profile`; evaluated through the dense output of
    the integration (DOP853, rtol 1e-11).
    """

    def __init__(self, sol, h: float):
        self._sol = sol
        self.h = h
        self.nfev = int(sol.nfev)

    def _at(self, y):
        y = np.clip(np.asarray(y, dtype=float), 0.0, self.h)
        return self._sol.sol(y)

    def log_slope(self, y):
        """rho = w'/w at y."""
        return self._at(y)[0]

    def log_w_rise(self, y, y_E):
        """ln(w(y)/w(y_E)) = R(y) - R(y_E) (negative below the interface)."""
        return self._at(y)[1] - self._at(y_E)[1]

    def shape(self, y, y_E):
        """u / (C S w_E) at y <= y_E: U(y) e^{R(y) - R(y_E)}."""
        Z = self._at(y)
        return Z[2] * np.exp(Z[1] - self._at(y_E)[1])


_PROFILES: dict = {}
_MAX_PROFILES = 64


def kinetic_bed_profile(key, pressure, dpressure, stress_shape, curvature, h, mat: Material,
                        options: ModelOptions) -> KineticBedProfile:
    """The kinetic bed under the known pressure p(y) of a scene, integrated once on [0, h].

    Parameters
    ----------
    key : hashable
        Identifies the scene's distributions (e.g. its kind, h and g): with
        the material and options it keys a cache of profiles.
    pressure, dpressure, stress_shape, curvature : callable
        p(y), p'(y), s/S and 1/r (0 in a planar gap) of the scene, on floats.
    h : float
        Height of the gap; the profile covers [0, h].
    mat, options
        Of the scene.
    """
    full_key = (key, mat, options)
    hit = _PROFILES.get(full_key)
    if hit is not None:
        return hit
    l = float(closures.kinetic_bed_decay_length(mat))
    curvilinear = options.shear_rate == "curvilinear"

    def f(y, Z):
        rho, _, U = Z
        p = float(pressure(y))
        k = float(curvature(y)) if curvilinear else 0.0
        return [float(closures.kinetic_bed_log_slope_gradient(rho, float(dpressure(y)) / p, mat)),
                rho, float(stress_shape(y)) / p - (rho + k) * U]

    sol = solve_ivp(f, (0.0, float(h)), [1.0 / l, 0.0, 0.0], method="DOP853", rtol=_RTOL,
                    atol=_ATOL, dense_output=True)
    if not sol.success:
        raise ArithmeticError(f"kinetic bed profile: {sol.message}")
    prof = KineticBedProfile(sol, float(h))
    if len(_PROFILES) >= _MAX_PROFILES:
        _PROFILES.pop(next(iter(_PROFILES)))
    _PROFILES[full_key] = prof
    return prof


def coupled_bed_size(options: ModelOptions) -> int:
    """Number of unknowns of the centrifugal bed: (U, P, W), and rho in the kinetic bed."""
    return 4 if options.bed_energy == "kinetic" else 3


def coupled_bed_state(Y, S, mat: Material):
    """w, T, u and p of the centrifugal bed from its unknowns (U, P, W, ...) and the stress S."""
    U, P, W = Y[0], Y[1], Y[2]
    w = np.exp(W)
    CSw = bed_velocity_prefactor(mat) * S * w
    return dict(w=w, T=w * w, u=CSw * U, p=1.0 - CSw * CSw * P)


def coupled_bed_rhs(y, Y, S, stress_shape, curvature, mat: Material, options: ModelOptions,
                    rho_paper: float):
    """d/dy of the centrifugal bed's unknowns (U, P, W[, rho]) at heights y (module docstring).

    ``stress_shape`` and ``curvature`` are s/S and 1/r at y; ``rho_paper`` is
    1/(2 lambda), used in the paper's bed.
    """
    st = coupled_bed_state(Y, S, mat)
    p = st["p"]
    nu, _ = closures.nu_from_pressure(p, st["T"], mat)
    kinetic = options.bed_energy == "kinetic"
    rho = Y[3] if kinetic else np.full_like(Y[0], rho_paper)
    k = curvature if options.shear_rate == "curvilinear" else 0.0
    U, P = Y[0], Y[1]
    dU = stress_shape / p - (rho + k) * U
    dP = nu * U * U * curvature - 2.0 * rho * P
    rows = [dU, dP, rho]
    if kinetic:
        dp = closures.centrifugal_pressure_gradient(nu, st["u"], curvature, options)
        rows.append(closures.kinetic_bed_log_slope_gradient(rho, dp / p, mat))
    return np.vstack(rows)
