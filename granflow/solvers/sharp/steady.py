"""Steady states of the sharp-interface model: a BVP state taken onto the grid and polished.

The BVP's state solves the sharp model's steady equations exactly (its
analytic bed solves the bed equations with the condition at y = 0), so
Newton's method on the collocation residual, started from it, converges in a
few steps to the discrete steady state: a third, independent computation of
the steady state, whose V and S are compared with the BVP's.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import scipy.linalg
from scipy.interpolate import CubicSpline

from ...physics import closures
from ...physics.bed import bed_temperature, bed_velocity_prefactor
from ..bvp.bed_profiles import no_fast_flow_state
from .grid import Layout
from .model import SharpModel

log = logging.getLogger(__name__)

__all__ = ["initial_state", "newton", "wall_values"]

_MAX_NEWTON = 25
_MAX_HALVINGS = 12
_ROUNDOFF_STEP = 1e-7     # below this scaled step the residual is at its round-off floor
_CHORD_STEP = 1e-3        # after a full step below this (scaled), the Jacobian is kept


def _norm(R, rs):
    """Largest row residual relative to the row's sensitivity."""
    return float(np.max(np.abs(R * rs)))


def initial_state(state, layout: Layout) -> np.ndarray:
    """Nodal values (u, ln T) of a BVP steady state, with V as the extra unknown.

    The bed comes from the analytic profiles (17)-(19)/(27)-(29) at the
    nodes; the fast flow from a cubic spline through the BVP's collocation
    solution (ln T, u).
    """
    sc = state.scene
    mat = sc.material
    x = np.zeros(layout.size)
    delta = float(state.delta)
    if delta > 0:
        yI = sc.h - delta
        T_E = float(sc.switch_temperature(yI))
        fl = state.info["fast_layer"]
        xs, Y = np.asarray(fl["x"]), np.asarray(fl["y"])
        z_spl = CubicSpline(xs, Y[0])
        u_spl = CubicSpline(xs, Y[1])
    else:
        yI = sc.h
        T_E = float(no_fast_flow_state(sc, np.array([sc.h]))["T_h"])
    C = bed_velocity_prefactor(mat)
    beds = [i for i, d in enumerate(layout.domains) if d.kind == "bed"]
    if beds:                  # the analytic bed at every bed node in one call
        yb = np.concatenate([layout.domains[i].nodes(layout.yI0) for i in beds])
        Tb = bed_temperature(yb, T_E, yI, sc.decay_length)
        ub = C * state.S * math.sqrt(T_E) * np.asarray(sc.bed_shape(yb, delta), dtype=float)
        o = 0
        for i in beds:
            size = layout.domains[i].size
            x[layout.u_slice(i)] = ub[o:o + size]
            x[layout.phi_slice(i)] = np.log(Tb[o:o + size])
            o += size
    for i, d in enumerate(layout.domains):
        if d.kind != "bed":
            xi = np.clip((d.nodes(layout.yI0) - yI) / delta, 0.0, 1.0)
            x[layout.u_slice(i)] = u_spl(xi)
            x[layout.phi_slice(i)] = z_spl(xi)
    if layout.has_interface:
        x[-1] = sc.V
    return x


def _scales(model: SharpModel, x) -> np.ndarray:
    """Scale of each unknown for the step norm: 1 for ln T, V for u, the unknown for y_I / V."""
    lay = model.layout
    s = np.ones(model.n)
    for i in range(len(lay.domains)):
        s[lay.u_slice(i)] = model.sc["u"]
    if lay.has_interface:
        s[-1] = max(abs(x[-1]), 1e-12)
    return s


def newton(model: SharpModel, x0, *, tol: float = 1e-8, max_iter: int = _MAX_NEWTON):
    """Damped Newton iteration on the residual (bounded), with row and column equilibration.

    Returns
    -------
    (x, info) : info has converged, iterations, step (last scaled step),
    residual (largest row residual divided by the row's sensitivity
    sum_j |dR_i/dx_j| x_scale_j), residual0 (max |R| at the start) and message.
    """
    x = np.asarray(x0, dtype=float).copy()
    xs = _scales(model, x)
    with np.errstate(all="ignore"):
        R = model.residual(x)
    r0 = float(np.max(np.abs(R)))
    info = dict(converged=False, iterations=0, step=math.inf, residual=r0, residual0=r0)
    if not np.all(np.isfinite(R)):
        info["message"] = "the residual is not finite at the initial state"
        return x, info
    lu = None
    for it in range(1, max_iter + 1):
        fresh = lu is None
        if fresh:
            J = model.jacobian(x)
            if not np.all(np.isfinite(J)):
                info["message"] = "the Jacobian is not finite"
                return x, info
            Js = J * xs[None, :]
            rs = 1.0 / np.maximum(np.sum(np.abs(Js), axis=1), 1e-300)
            try:
                lu = scipy.linalg.lu_factor(Js * rs[:, None], check_finite=True)
            except (np.linalg.LinAlgError, ValueError) as err:
                info["message"] = f"singular Jacobian in Newton step {it}: {err}"
                return x, info
            if np.any(np.diag(lu[0]) == 0):
                info["message"] = f"singular Jacobian in Newton step {it}"
                return x, info
        dz = scipy.linalg.lu_solve(lu, -R * rs)
        dx = dz * xs
        lam = 1.0
        rn = _norm(R, rs)
        small = float(np.max(np.abs(dz))) < _ROUNDOFF_STEP
        for _ in range(_MAX_HALVINGS):
            xn = x + lam * dx
            with np.errstate(all="ignore"):
                Rn = model.residual(xn)
            if np.all(np.isfinite(Rn)) and (small or _norm(Rn, rs) <= rn * (1 - 1e-4 * lam)):
                break
            lam *= 0.5
        else:
            if not fresh:                 # the kept Jacobian is stale: a fresh one, same state
                lu = None
                continue
            info["message"] = f"no descent along the Newton step {it}"
            return x, info
        x, R = xn, Rn
        step = float(np.max(np.abs(lam * dz)))
        info.update(iterations=it, step=step, residual=float(np.max(np.abs(R * rs))))
        log.debug("Newton %d: step %.3g (lambda %g), scaled residual %.3g", it, step, lam,
                  info["residual"])
        if step < tol:
            info.update(converged=True, message=f"converged in {it} Newton steps")
            return x, info
        # close to the solution the Jacobian changes by about the step: keep its factors
        # (the iteration then contracts by that much per step instead of quadratically)
        if not (lam == 1.0 and step < _CHORD_STEP):
            lu = None
    info["message"] = f"Newton did not converge in {max_iter} steps (last step {info['step']:.2g})"
    return x, info


def wall_values(model: SharpModel, x) -> dict:
    """V, S, delta, u_slip, T_h and the interface temperature of a nodal state."""
    X = np.asarray(x, dtype=float).reshape(model.n, 1)
    yI, V = model._interface(X)
    F = model._domain_fields(X, yI)
    w = model._wall(F[-1])
    V_wall = float(F[-1]["u"][-1, 0] + w["u_B"][0])
    kappa, T_E, L_E = model.bed_conductivity(F, yI)
    nu_h, _ = closures.nu_from_pressure(w["p"][0], w["T"][0], model.mat)
    return dict(V=V_wall, S=float(w["S"][0]), delta=float(model.h - yI[0]),
                u_slip=float(w["u_B"][0]), T_h=float(w["T"][0]), nu_h=float(nu_h),
                T_E=float(T_E[0]), L_E=float(L_E[0]), kappa=float(kappa[0]))
