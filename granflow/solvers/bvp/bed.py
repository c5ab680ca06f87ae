"""The centrifugal bed as a BVP: alone (the state without fast flow, the onset) and its profiles.

With ``pressure="centrifugal"`` the bed's pressure falls by the centrifugal
term from p(0) = 1, so neither its velocity nor its pressure at the top is
known before the solve (:mod:`granflow.physics.bed_equations`, unknowns
U, P, W = ln T^1/2 and, in the kinetic bed, rho). Where the bed reaches the
moving wall (no fast flow) it is solved on y = h x with ln S unknown and the
conditions

    x = 0:  U = 0, P = 0 (u(0) = 0, p(0) = 1) [, rho = 1/l];
    x = 1:  u + u_B = V (11) with the local p_h, and Q_bed = -Q_B (12) with p_h,

or, for the onset, nu(h) = nu_E in place of the velocity condition (V is then
the outcome). The initial guess is the same state under the uniform
pressure, integrated upward with the centrifugal terms.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.integrate import solve_bvp, solve_ivp

from ...physics import bed_equations, closures
from ...physics.bed import bed_velocity_prefactor
from ...scenes.base import Scene

__all__ = ["Finite", "centrifugal_bed_alone", "coupled_bed_profiles", "uniform_counterpart",
           "bed_region_guess", "wall_closure"]

_NODES = 61
_TOL = 1e-8


class Finite:
    """A right-hand side for solve_bvp that never hands it NaN for long.

    A non-finite value (a Newton trial outside the equations' domain) is
    replaced by a large one, so that the line search of solve_bvp shortens
    the step; after ``budget`` such evaluations the solve is ended with a
    FloatingPointError (it would otherwise keep adding nodes up to its budget).
    """

    BIG = 1e30

    def __init__(self, fun, budget: int = 20):
        self.fun = fun
        self.budget = budget

    def __call__(self, *args):
        values = self.fun(*args)
        bad = ~np.isfinite(values)
        if np.any(bad):
            self.budget -= 1
            if self.budget < 0:
                raise FloatingPointError("non-finite values in the equations")
            values = np.where(bad, self.BIG, values)
        return values


def uniform_counterpart(scene: Scene) -> Scene:
    """The same scene under the uniform pressure (the start of a centrifugal solve)."""
    return scene.replace(options=replace(scene.options, pressure="uniform"))


def wall_closure(scene: Scene, S: float, T_h: float, p_h: float, slope=None):
    """Q(h) drawn by the bed and Q(h) = -Q_B of the wall where the bed reaches the wall.

    The state without fast flow is the delta -> 0 limit of the fast-flow
    conditions: the wall condition (12) takes Eq. (7) at the wall, here with
    the bed shear rate of (14), gamma = C (S/p) T^1/2, and the wall volume
    fraction; the bed flux (13)/(25) takes L by the interface rule
    (:func:`granflow.physics.boundary.interface_correlation_length`), and the
    kinetic bed's flux the slope w'/w there (``slope``).

    Returns
    -------
    Q_bed, Q_wall, u_B : float
    """
    m = scene.material
    wall, interface = scene.top, scene.interface
    nu_h, _ = closures.nu_from_pressure(p_h, T_h, m)
    gamma = bed_velocity_prefactor(m) * (S / p_h) * math.sqrt(T_h)
    L_h = float(closures.correlation_length(nu_h, T_h, gamma, m, scene.options))
    L_E = float(interface.correlation_length(nu_h, T_h, gamma, L_fast=L_h))
    u_B = float(wall.slip(S, T_h, p_h))
    Q_bed = float(interface.energy_flux(p_h, T_h, L_E, slope))
    Q_wall = float(wall.energy_flux(wall.energy_supply(S, u_B, T_h, L_h, p_h)))
    return Q_bed, Q_wall, u_B


def _bed_rhs(scene, y, Y, S):
    return bed_equations.coupled_bed_rhs(
        y, Y, S, scene.stress_shape(y), scene.curvature(y), scene.material, scene.options,
        bed_equations.bed_log_slope(scene.material, None))


def bed_region_guess(scene: Scene, x, y_top, S, z_top):
    """Unknowns (U, P, W[, rho]) of the centrifugal bed on y = y_top x, integrated upward.

    From U = P = 0 at y = 0 with the level W(0) that a uniform-pressure bed
    of temperature exp(z_top) at y_top would have there; used as a guess.
    """
    mat, opt = scene.material, scene.options
    rho = bed_equations.bed_log_slope(mat, opt)
    Y0 = [0.0, 0.0, 0.5 * z_top - rho * y_top] + ([rho] if opt.bed_energy == "kinetic" else [])
    ys = y_top * np.asarray(x, dtype=float)
    sol = solve_ivp(lambda yy, Y: _bed_rhs(scene, np.atleast_1d(yy), Y.reshape(-1, 1), S).ravel(),
                    (0.0, y_top), Y0, t_eval=ys, method="LSODA", rtol=1e-8, atol=1e-12)
    if sol.status != 0 or sol.y.shape[1] != ys.size:
        return None
    return sol.y


def coupled_bed_profiles(scene: Scene, y, Yb, S, Q_E, z_E) -> dict:
    """u, nu, T, Q, p, ln T of the centrifugal bed from its unknowns Yb at heights y."""
    mat, opt = scene.material, scene.options
    st = bed_equations.coupled_bed_state(Yb, S, mat)
    log_T = 2.0 * Yb[2]
    nu, _, _ = closures.nu_from_log_temperature(st["p"], log_T, mat)
    with np.errstate(under="ignore"):
        if opt.bed_energy == "kinetic":
            rho, rho_E = Yb[3], Yb[3, -1]
            p_E = st["p"][-1]
            Q = Q_E * st["p"] * rho * np.exp(0.5 * (log_T - z_E)) / (p_E * rho_E)
        else:
            Q = Q_E * np.exp(log_T - z_E)         # (15) with a uniform conductivity
        T = np.exp(log_T)
    return dict(u=st["u"], nu=nu, T=T, Q=Q, p=st["p"], log_T=log_T)


def _top(scene, Yb, S):
    st = bed_equations.coupled_bed_state(Yb, S, scene.material)
    return float(st["u"]), float(st["p"]), float(st["T"])


def _conditions(scene, Ya, Yb, S, onset):
    opt = scene.options
    kinetic = opt.bed_energy == "kinetic"
    u_h, p_h, T_h = _top(scene, Yb, S)
    if not (p_h > 0 and T_h > 0):
        return np.full(4 + kinetic, math.nan)
    slope = float(Yb[3]) if kinetic else None
    Q_bed, Q_wall, u_B = wall_closure(scene, S, T_h, p_h, slope)
    res = [Ya[0], Ya[1]]
    if kinetic:
        res.append(Ya[3] - bed_equations.bed_log_slope(scene.material, opt))
    if onset:
        res.append(math.log(T_h) - math.log(float(scene.interface.temperature(p_h))))
    else:
        res.append((u_h + u_B) / scene.V - 1.0)
    res.append((Q_bed - Q_wall) / math.sqrt(T_h))
    return np.array(res)


def centrifugal_bed_alone(scene: Scene, start: dict, y=None, onset: bool = False) -> dict:
    """The state without fast flow under the centrifugal pressure (or its onset).

    Parameters
    ----------
    scene : Scene
        A scene with ``pressure="centrifugal"``.
    start : dict
        The same state under the uniform pressure (``no_fast_flow_state`` of
        :func:`uniform_counterpart`, at the onset for ``onset``): its S and T_h
        start the solve.
    y : array, optional
        Heights for the profiles (default: the solver's nodes).
    onset : bool
        Solve for the largest V at which the bed reaches the moving wall
        (nu(h) = nu_E) instead of the state at the scene's V.

    Returns
    -------
    dict with success, message, S, T_h, u_slip, V, valid (nu(h) >= nu_E),
    p_h, and profiles u, nu, T, Q, p, log_T on y.
    """
    h = scene.h
    nan = dict(success=False, S=math.nan, T_h=math.nan, u_slip=math.nan, V=math.nan,
               valid=False, p_h=math.nan)
    if not start["success"]:
        return dict(nan, message="no state without fast flow under the uniform pressure to "
                                 "start from: " + start["message"])
    st0 = start
    x = 0.5 * (1.0 - np.cos(np.pi * np.linspace(0.0, 1.0, _NODES)))   # nodes crowd at both ends
    S0 = st0["S"]
    Y = bed_region_guess(scene, x, h, S0, math.log(st0["T_h"]))
    if Y is None:
        return dict(nan, message="the upward integration of the centrifugal bed failed")

    def fun(xx, YY, q):
        return h * _bed_rhs(scene, h * xx, YY, math.exp(q[0]))

    def bc(Ya, Yb, q):
        return _conditions(scene, Ya, Yb, math.exp(q[0]), onset)

    try:
        with np.errstate(all="ignore"):
            sol = solve_bvp(Finite(fun), bc, x, Y, p=[math.log(S0)], tol=_TOL, max_nodes=20000)
    except (ValueError, ZeroDivisionError, OverflowError, FloatingPointError) as exc:
        return dict(nan, message=f"the centrifugal bed BVP: {exc}")
    if sol.status != 0:
        return dict(nan, message=f"the centrifugal bed BVP: {sol.message}")
    S = math.exp(float(sol.p[0]))
    u_h, p_h, T_h = _top(scene, sol.y[:, -1], S)
    u_B = float(scene.top.slip(S, T_h, p_h))
    V = u_h + u_B
    yy = sol.x * h if y is None else np.asarray(y, dtype=float)
    Yy = sol.sol(yy / h)
    slope = float(sol.y[3, -1]) if scene.options.bed_energy == "kinetic" else None
    Q_h, _, _ = wall_closure(scene, S, T_h, p_h, slope)
    prof = coupled_bed_profiles(scene, yy, Yy, S, Q_h, math.log(T_h))
    valid = T_h <= float(scene.interface.temperature(p_h)) * (1 + 1e-9 if onset else 1.0)
    return dict(prof, success=True, message="", S=S, T_h=T_h, u_slip=u_B, V=V, valid=valid,
                p_h=p_h, nodes=int(sol.x.size))
