"""Profiles of a state of the finite-volume model: the walls, the cell centres and the interface fluxes."""

from __future__ import annotations

import math

import numpy as np

from ...physics import closures
from ...scenes.boundaries import has_free_surface

__all__ = ["profiles", "centre_fluxes", "interface_flux"]


def profiles(model, state, ev=None) -> dict:
    """Profiles on [0, h] (the two walls and the cell centres) and the scalars.

    Under a free surface S is the stress on the base and u_slip the slip there
    (the top has neither).
    """
    ev = model.evaluate(state) if ev is None else ev
    if model.solved_pressure:        # the pressure fields of this state (not of a later evaluation)
        x = np.asarray(state, dtype=float)
        model.set_pressure(x[2 * model.n:], x[: model.n], np.exp(x[model.n: 2 * model.n]))
    u, phi = model.split(state)
    y0 = float(model.yf[0])           # the mesh's bottom: the fixed wall, or a deep-bed cut
    decay = math.exp(-y0 * model.slope0)       # the decay continued to y = 0 below a cut
    y = np.concatenate(([0.0], model.yc, [model.h]))
    uu = np.concatenate(([ev.u0], u, [ev.u_h]))
    TT = np.concatenate(([ev.T0 * decay], ev.T, [ev.T_h]))
    if model.solved_pressure:
        p = np.concatenate(([model.p_wall0], model.p_c, [model.p_h]))
    else:
        p = np.concatenate(([float(model.scene.pressure(0.0)) if y0 > 0 else model.p_f[0]],
                            model.p_c, [model.p_h]))
    # T(0) underflows below a deep bed: nu = nu_c; p = 0 at a free surface: nu = 0
    with np.errstate(divide="ignore", invalid="ignore"):
        nu, _ = closures.nu_from_pressure(p, TT, model.mat)
    Qc = centre_fluxes(model, ev)
    Q = np.concatenate(([ev.Q[0] * decay], Qc, [ev.Q[-1]]))
    yE = ev.interface_height(model.h)
    # ln T from the unknowns: finite where T itself underflows below a deep bed
    log_T = np.concatenate(([ev.phi0 - y0 * model.slope0], phi, [ev.phi_h]))
    # with the fast flow reaching the fixed wall its slip (11) there, else 0
    u_slip0 = ev.u_B0 if ev.bottom > 0 else 0.0
    free = has_free_surface(model.scene)
    S = float(ev.F[0] / model.r_f2[0]) if free else ev.S
    return dict(y=y, u=uu, T=TT, log_T=log_T, nu=nu, Q=Q, p=p, delta=model.h - yE, S=S,
                u_slip=u_slip0 if free else ev.u_B,
                u_slip0=u_slip0, bottom=ev.bottom,
                y_E=yE, V=float(model.top.velocity_for(ev.u_h, ev.u_B)))


def centre_fluxes(model, ev) -> np.ndarray:
    """Q at the cell centres: the mean of the two faces, except across an interface.

    Q is continuous at y_E but its slope jumps there (the conductivity
    does), so in the cell whose half holds an up-crossing the centre value
    is interpolated from the interface, where Q is the bed's flux
    -kappa_b T_E / lambda (13)/(25), and the face on the centre's side.
    With the kinetic bed the conductivity is continuous but the sources
    jump (no production in the bed): Q_E is the bed's exponential flux
    continued from its last two faces.
    """
    Q = ev.Q
    Qc = 0.5 * (Q[1:] + Q[:-1])
    for c in ev.crossings:
        k = c.k
        if not c.up or k + 2 > model.n:
            continue
        yf = model.yf
        if not model.kinetic:
            Q_E = -c.kappa * model.switch_temperature_at(c.yE) / model.lam
        elif k >= 1 and Q[k] * Q[k - 1] > 0:
            # the kinetic bed: Q is continuous at y_E but its slope jumps (no production
            # in the bed); Q_E continues the bed's exponential flux from its last two faces
            Q_E = Q[k] * (Q[k] / Q[k - 1]) ** ((c.yE - yf[k]) / (yf[k] - yf[k - 1]))
        else:
            continue
        if c.yE >= yf[k + 1] and k + 1 < model.n:          # centre k + 1 above y_E: fast side
            i, y_far, Q_far = k + 1, yf[k + 2], Q[k + 2]
        elif c.yE < yf[k + 1]:                              # centre k below y_E: bed side
            i, y_far, Q_far = k, yf[k], Q[k]
        else:
            continue
        w = (model.yc[i] - c.yE) / (y_far - c.yE)
        Qc[i] = Q_E + w * (Q_far - Q_E)
    return Qc


def interface_flux(model, state) -> dict:
    """Energy flux at the interface nearest the moving wall, both sides, and (13)/(25).

    The flux has a kink at y_E (the conductivity jumps there), so it is
    extrapolated to y_E from each side: from the last bed face with the
    exact bed profile Q ~ exp(y/lambda), and linearly from the first two
    fast faces. ``Q_paper`` is Eq. (13)/(25) at the interface state,
    -kappa_b T_E / lambda.

    Returns
    -------
    dict with y_E, Q_bed, Q_fast, Q_paper, kappa (NaN without an interface).
    """
    if model.kinetic:
        raise ValueError("interface_flux compares with the printed bed's flux (13)/(25) and its "
                         "decay exp(y/lambda); with bed_energy = 'kinetic' neither holds")
    ev = model.evaluate(state)
    ups = [c for c in ev.crossings if c.up]
    if not ups:
        return dict(y_E=model.h, Q_bed=math.nan, Q_fast=math.nan, Q_paper=math.nan, kappa=math.nan)
    c = max(ups, key=lambda c: c.yE)
    k, yE, Q = c.k, c.yE, ev.Q
    Q_bed = float(Q[k] * math.exp((yE - model.yf[k]) / model.lam))
    if k + 3 <= model.n:
        y1, y2 = model.yf[k + 2], model.yf[k + 3]
        Q_fast = float(Q[k + 2] + (yE - y1) * (Q[k + 3] - Q[k + 2]) / (y2 - y1))
    else:
        Q_fast = float(Q[-1])
    T_E = model.switch_temperature_at(yE)
    return dict(y_E=yE, Q_bed=Q_bed, Q_fast=Q_fast, Q_paper=-c.kappa * T_E / model.lam,
                kappa=c.kappa)
