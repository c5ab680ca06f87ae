"""Profiles of the analytic bed and the state without fast flow (delta = 0)."""

from __future__ import annotations

import math

import numpy as np

from ..physics import boundary, closures
from ..physics.bed import bed_temperature, bed_velocity_prefactor
from ..scenes.base import Scene

__all__ = ["bed_profiles", "no_fast_flow_state", "onset_velocity"]


def bed_profiles(scene: Scene, y, delta, S, T_E, Q_E):
    """u, nu, T, Q in the bed y <= h - delta, from Eqs. (17)-(19) or (27)-(29).

    The flux in the bed is that of the linear equation (15) with a uniform
    conductivity, Q = Q_E T / T_E, which is Q_E at the interface.
    """
    m = scene.material
    y = np.asarray(y, dtype=float)
    T = bed_temperature(y, T_E, scene.h - delta, scene.decay_length)
    u = bed_velocity_prefactor(m) * S * math.sqrt(T_E) * scene.bed_shape(y, delta)
    nu, _ = closures.nu_from_pressure(scene.pressure(y), T, m)
    Q = Q_E * T / T_E
    return u, nu, T, Q


def _no_fast_flow_stress(scene: Scene) -> float:
    """S with the bed at the moving wall (delta = 0).

    Slip (11), wall flux (12) with the bed L of (16), and the bed flux (25)/(13)
    at p = 1 give c_slip S^2 T^1/2 - c_w T^1/2 / L = c_E T^1/2: T cancels and
    S = [(c_E + c_w / L) / c_slip]^1/2, independent of V.
    """
    m = scene.material
    L = scene.bed_L
    c_E = -float(boundary.bed_energy_flux(1.0, 1.0, L, m, scene.options))
    c_w = boundary.wall_dissipation_coefficient(m)
    c_s = boundary.slip_coefficient(m)
    if c_s <= 0:
        return math.nan
    return math.sqrt((c_E + c_w / L) / c_s)


def _wall_velocity_factor(scene: Scene, S: float) -> float:
    """V / T_h^1/2 in the state without fast flow: S (C bed_shape(h) + c_slip)."""
    m = scene.material
    return S * (bed_velocity_prefactor(m) * float(scene.bed_shape(scene.h, 0.0))
                + boundary.slip_coefficient(m))


def onset_velocity(scene: Scene) -> float:
    """Largest V for which the bed reaches the moving wall (nu(h) = nu_E).

    Below it no fast flow exists on the branch that starts from rest; above
    it the state without fast flow would need nu(h) < nu_E.
    """
    S = _no_fast_flow_stress(scene)
    if not math.isfinite(S):
        return math.nan
    T_sw = float(scene.switch_temperature(scene.h))
    return _wall_velocity_factor(scene, S) * math.sqrt(T_sw)


def no_fast_flow_state(scene: Scene, y):
    """Profiles and scalars of the state with delta = 0.

    Returns
    -------
    dict with S, T_h, u_slip, valid (nu(h) >= nu_E) and profiles u, nu, T, Q on y.
    """
    m = scene.material
    S = _no_fast_flow_stress(scene)
    T_h = (scene.V / _wall_velocity_factor(scene, S)) ** 2
    Q_h = float(boundary.bed_energy_flux(1.0, T_h, scene.bed_L, m, scene.options))
    u, nu, T, Q = bed_profiles(scene, y, 0.0, S, T_h, Q_h)
    valid = T_h <= float(scene.switch_temperature(scene.h))
    return dict(S=S, T_h=T_h, u_slip=float(boundary.wall_slip(S, T_h, m)), valid=valid,
                u=u, nu=nu, T=T, Q=Q)
