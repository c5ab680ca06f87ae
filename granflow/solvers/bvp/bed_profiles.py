"""Profiles of the bed and the state without fast flow (delta = 0), for every bed variant.

The bed below the interface is the scene's :attr:`~granflow.scenes.base.Scene.bed`
(:mod:`granflow.scenes.beds`). Where it is known in advance (the printed bed,
the curvilinear and kinetic ones) the state without fast flow follows from
the wall conditions by a root in S; the centrifugal bed is solved as a BVP
with the wall conditions (:mod:`~granflow.solvers.bvp.bed`).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from ...physics import closures
from ...physics.bed import bed_velocity_prefactor
from ...scenes.base import Scene
from .bed import centrifugal_bed_alone, uniform_counterpart, wall_closure

__all__ = ["bed_profiles", "bed_state", "no_fast_flow_state", "onset_velocity"]


def bed_state(scene: Scene, y, delta, S, T_E, Q_E) -> dict:
    """u, nu, T, Q, p and ln T in a bed known in advance, y <= h - delta.

    T from the bed's ln T (Eq. 17, or the kinetic bed's), u = C S T_E^1/2
    shape (Eqs. 18/28 or their variants), Q from the bed's energy equation
    with Q = Q_E at the interface (the printed bed: a uniform conductivity,
    Q = Q_E T / T_E; the finite-volume bed has the same).
    """
    m, bed = scene.material, scene.bed
    y = np.asarray(y, dtype=float)
    y_E = scene.h - delta
    z_E = math.log(T_E)
    log_T = bed.log_temperature(y, z_E, y_E)
    with np.errstate(under="ignore"):
        T = np.exp(log_T)
        u = scene.interface.velocity(S, T_E, bed.shape(y, delta))
        Q = bed.energy_flux(y, Q_E, z_E, y_E)
    p = scene.pressure(y)
    nu, _, _ = closures.nu_from_log_temperature(p, log_T, m)
    return dict(u=u, nu=nu, T=T, Q=Q, p=p, log_T=log_T)


def bed_profiles(scene: Scene, y, delta, S, T_E, Q_E):
    """u, nu, T, Q in the bed y <= h - delta (see :func:`bed_state`)."""
    st = bed_state(scene, y, delta, S, T_E, Q_E)
    return st["u"], st["nu"], st["T"], st["Q"]


def _wall_pressure(scene: Scene) -> float:
    return float(scene.pressure(scene.top.position))


def _slope_at_wall(scene: Scene):
    return float(scene.bed.log_slope(scene.h)) if scene.options.bed_energy == "kinetic" else None


def _wall_residual(scene: Scene, S: float, T_h: float) -> float:
    """Q(h) from the bed (13)/(25) less Q(h) from the wall (12), divided by T_h^1/2."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        Q_bed, Q_wall, _ = wall_closure(scene, S, T_h, _wall_pressure(scene), _slope_at_wall(scene))
        return (Q_bed - Q_wall) / math.sqrt(T_h)


def _wall_velocity_factor(scene: Scene, S: float) -> float:
    """V / T_h^1/2 in the state without fast flow: S (C bed_shape(h) + c_slip / p)."""
    m = scene.material
    return S * (bed_velocity_prefactor(m) * float(scene.bed.shape(scene.h, 0.0))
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
    temperature; above it that state would need nu(h) < nu_E. NaN when the
    wall conditions have no root.
    """
    if not scene.bed.closed_form:
        base = uniform_counterpart(scene)
        V0 = onset_velocity(base)
        if not math.isfinite(V0):
            return math.nan
        st = centrifugal_bed_alone(scene, no_fast_flow_state(base.with_V(V0), [scene.h]),
                                   onset=True)
        return st["V"] if st["success"] else math.nan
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
    (The centrifugal bed: a BVP with the same conditions, :mod:`~granflow.solvers.bvp.bed`.)

    Returns
    -------
    dict with S, T_h, u_slip, valid (nu(h) >= nu_E), success and profiles
    u, nu, T, Q, p, log_T on y.
    """
    if not scene.bed.closed_form:
        return centrifugal_bed_alone(scene, no_fast_flow_state(uniform_counterpart(scene),
                                                               [scene.h]), y=y)
    p_h = _wall_pressure(scene)

    def T_of(S):
        return (scene.top.velocity / _wall_velocity_factor(scene, S)) ** 2

    S = _root_in_S(lambda S: _wall_residual(scene, S, T_of(S)))
    nan = np.full(np.shape(y), math.nan)
    if not math.isfinite(S):
        return dict(S=math.nan, T_h=math.nan, u_slip=math.nan, valid=False, success=False,
                    u=nan, nu=nan, T=nan, Q=nan, p=nan, log_T=nan,
                    message="the wall conditions have no root in S in (1e-4, 20)")
    T_h = T_of(S)
    Q_h, _, u_B = wall_closure(scene, S, T_h, p_h, _slope_at_wall(scene))
    st = bed_state(scene, y, 0.0, S, T_h, Q_h)
    valid = T_h <= float(scene.switch_temperature(scene.h))
    return dict(st, S=S, T_h=T_h, u_slip=u_B, valid=valid, success=True, message="")
