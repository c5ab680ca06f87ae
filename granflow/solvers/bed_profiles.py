"""Profiles of the analytic bed and the state without fast flow (delta = 0)."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from ..physics import closures
from ..physics.bed import bed_temperature, bed_velocity_prefactor
from ..scenes.base import Scene

__all__ = ["bed_profiles", "no_fast_flow_state", "onset_velocity"]


def bed_profiles(scene: Scene, y, delta, S, T_E, Q_E):
    """u, nu, T, Q in the bed y <= h - delta, from Eqs. (17)-(19) or (27)-(29).

    The flux in the bed is that of the linear equation (15) with a uniform
    conductivity, Q = Q_E T / T_E, which is Q_E at the interface (the bed of
    the finite-volume solver has the same uniform conductivity).
    """
    m = scene.material
    y = np.asarray(y, dtype=float)
    T = bed_temperature(y, T_E, scene.h - delta, scene.decay_length)
    u = scene.interface.velocity(S, T_E, scene.bed_shape(y, delta))
    nu, _ = closures.nu_from_pressure(scene.pressure(y), T, m)
    Q = Q_E * T / T_E
    return u, nu, T, Q


def _wall_pressure(scene: Scene) -> float:
    return float(scene.pressure(scene.top.position))


def _wall_lengths(scene: Scene, S: float, T_h: float) -> tuple[float, float]:
    """Correlation lengths (L_h of Eq. 12, L_E of Eq. 13/25) when the bed reaches the wall.

    The state without fast flow is the delta -> 0 limit of the fast-flow
    conditions: the wall condition (12) takes Eq. (7) at the wall, here with
    the bed shear rate of (14), u' = C (S/p) T^1/2, and the wall volume
    fraction; the bed flux (13)/(25) takes L by the interface rule
    (:func:`granflow.physics.boundary.interface_correlation_length`).
    """
    m = scene.material
    p_h = _wall_pressure(scene)
    nu_h, _ = closures.nu_from_pressure(p_h, T_h, m)
    du = bed_velocity_prefactor(m) * (S / p_h) * math.sqrt(T_h)
    L_h = float(closures.correlation_length(nu_h, T_h, du, m, scene.options))
    L_E = float(scene.interface.correlation_length(nu_h, T_h, du, L_fast=L_h))
    return L_h, L_E


def _wall_residual(scene: Scene, S: float, T_h: float) -> float:
    """Q(h) from the bed (13)/(25) less Q(h) from the wall (12), divided by T_h^1/2."""
    wall, bed = scene.top, scene.interface
    p_h = _wall_pressure(scene)
    L_h, L_E = _wall_lengths(scene, S, T_h)
    u_B = float(wall.slip(S, T_h, p_h))
    Q_E = float(bed.energy_flux(p_h, T_h, L_E))                              # Q(h) from the bed
    Q_w = float(wall.energy_flux(wall.energy_supply(S, u_B, T_h, L_h, p_h)))  # Q(h) = -Q_B
    return (Q_E - Q_w) / math.sqrt(T_h)


def _wall_velocity_factor(scene: Scene, S: float) -> float:
    """V / T_h^1/2 in the state without fast flow: S (C bed_shape(h) + c_slip / p)."""
    m = scene.material
    return S * (bed_velocity_prefactor(m) * float(scene.bed_shape(scene.h, 0.0))
                + scene.top.slip_coefficient / _wall_pressure(scene))


def _root_in_S(f) -> float:
    """Root of f(S) on (1e-4, 20), bracketed on a geometric grid; NaN if none."""
    grid = np.geomspace(1e-4, 20.0, 60)
    vals = [f(S) for S in grid]
    for a, b, fa, fb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:]):
        if math.isfinite(fa) and math.isfinite(fb) and fa * fb <= 0:
            return brentq(f, a, b, xtol=1e-14, rtol=1e-13, maxiter=200)
    return math.nan


def onset_velocity(scene: Scene) -> float:
    """Largest V for which the bed reaches the moving wall (nu(h) = nu_E).

    At this V the state without fast flow has T(h) equal to the switch
    temperature; above it that state would need nu(h) < nu_E.
    """
    T_sw = float(scene.switch_temperature(scene.h))
    S = _root_in_S(lambda S: _wall_residual(scene, S, T_sw))
    if not math.isfinite(S):
        return math.nan
    return _wall_velocity_factor(scene, S) * math.sqrt(T_sw)


def no_fast_flow_state(scene: Scene, y):
    """Profiles and scalars of the state with delta = 0 at the scene's V.

    The slip (11) with the bed velocity (19)/(29) at delta = 0 gives
    T_h^1/2 = V / (S (C bed_shape(h) + c_slip)); the wall energy flux (12)
    must then equal the flux drawn by the bed (13)/(25), which fixes S.

    Returns
    -------
    dict with S, T_h, u_slip, valid (nu(h) >= nu_E) and profiles u, nu, T, Q on y.
    """
    p_h = _wall_pressure(scene)

    def T_of(S):
        return (scene.top.velocity / _wall_velocity_factor(scene, S)) ** 2

    S = _root_in_S(lambda S: _wall_residual(scene, S, T_of(S)))
    T_h = T_of(S)
    _, L_E = _wall_lengths(scene, S, T_h)
    Q_h = float(scene.interface.energy_flux(p_h, T_h, L_E))
    u, nu, T, Q = bed_profiles(scene, y, 0.0, S, T_h, Q_h)
    valid = T_h <= float(scene.switch_temperature(scene.h))
    return dict(S=S, T_h=T_h, u_slip=float(scene.top.slip(S, T_h, p_h)), valid=valid,
                u=u, nu=nu, T=T, Q=Q)
