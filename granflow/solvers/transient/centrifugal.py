"""The centrifugal pressure of the finite-volume model (``pressure="centrifugal"``, annular).

The radial momentum balance dp/dy = -nu u^2/r with p(0) = 1 (the confining
pressure at the outer cylinder) makes p part of the solution: a third unknown
per cell, whose rows are algebraic (no mass in pseudo time) and local (the
Jacobian stays banded). Before each evaluation the model's pressure fields are
set from the state (:func:`set_pressure`): faces, walls and the switch
temperature at the local pressure, so the wall's p_h and the interface's p_E
follow.
"""

from __future__ import annotations

import numpy as np

from ...physics import closures

__all__ = ["set_pressure", "pressure_at", "pressure_residual"]


def set_pressure(model, p_cells) -> None:
    """The pressure fields of the state being evaluated (``pressure="centrifugal"``).

    From the cell pressures: the faces linearly between centres, p = 1 at
    the fixed wall (or at the mesh's bottom in a deep bed, at rest below),
    the moving wall's p_h extrapolated linearly; the switch temperature
    (nu = nu_E, Eq. 2) at the local pressure, so that the wall's and the
    interface's pressure follow the state.
    """
    p = np.asarray(p_cells, dtype=float)
    yc = model.yc
    pf = np.empty(model.n + 1)
    pf[1:-1] = p[:-1] + model.w_face * (p[1:] - p[:-1])
    pf[0] = 1.0
    pf[-1] = p[-1] + (model.h - yc[-1]) * (p[-1] - p[-2]) / model.dyc[-1]
    model.p_c, model.p_f = p, pf
    model.p_h = model.p_wall = float(pf[-1])
    model.p_wall0 = float(pf[0])
    pn = np.append(p, model.p_h)
    model.p_n = pn
    model.phisw_n = np.log(np.asarray(model.bed.temperature(pn), dtype=float))
    model.phisw_0 = float(np.log(model.bed.temperature(model.p_wall0)))
    model.sigma_n = np.diff(model.phisw_n) / model.dyn


def pressure_at(model, y) -> float:
    """The state's centrifugal pressure at a height y (linear between the nodes)."""
    if y <= model.yc[0]:
        return float(model.p_wall0 + (y - model.yf[0]) * (model.p_c[0] - model.p_wall0)
                     / (model.yc[0] - model.yf[0]))
    return float(np.interp(y, model.yn, model.p_n))


def pressure_residual(model, u, T) -> np.ndarray:
    """The rows dp/dy = -nu u^2/r: (p_i - p_{i-1})/dy + the mean of -dp/dy at the two nodes."""
    nu, _ = closures.nu_from_pressure(model.p_c, T, model.mat)
    g = closures.centrifugal_pressure_gradient(nu, u, model.kappa_c, model.opt)     # dp/dy
    p = model.p_c
    R = np.empty(model.n)
    R[0] = (p[0] - model.p_wall0) / (model.yc[0] - model.yf[0]) - g[0]
    R[1:] = (p[1:] - p[:-1]) / model.dyc - 0.5 * (g[1:] + g[:-1])
    return R
