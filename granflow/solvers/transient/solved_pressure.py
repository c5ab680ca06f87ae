"""The solved pressure of the finite-volume model: a third unknown per cell.

Where the pressure is part of the solution (:attr:`Scene.pressure_is_known`
False) the scene states its normal balance dp/dy = g(nu, u, y)
(:meth:`Scene.solved_pressure_gradient`) and the height where p is known
(:attr:`Scene.pressure_reference`):

* the centrifugal pressure of the annular cell (``pressure="centrifugal"``):
  dp/dy = -nu u^2/r from p(0) = 1, the confining pressure at the outer cylinder;
* the incline: dp/dy = -nu cos(theta) from p(H) = 0 at the free surface.

Its rows are algebraic (no mass in pseudo time) and local (the Jacobian stays
banded). Before each evaluation the model's pressure fields are set from the
state (:func:`set_pressure`): faces, walls and the switch temperature at the
local pressure, so the wall's p_h and the interface's p_E follow.
"""

from __future__ import annotations

import numpy as np

from ...physics import closures

__all__ = ["set_pressure", "pressure_at", "pressure_residual", "pressure_scale", "consistent_pressure"]

#: Bound on the sweeps of :func:`consistent_pressure`.
_SWEEPS = 200


def set_pressure(model, p_cells, u=None, T=None) -> None:
    """The pressure fields of the state being evaluated.

    From the cell pressures: the reference value on the face at the reference
    height (the fixed wall y = 0 -- or the mesh's bottom in a deep bed, at rest
    below -- or the free surface y = h). The other faces: linearly between the
    centres and extrapolated linearly at the far end; under a free surface,
    where p ~ (H - y)^2 and linear interpolation misses the faces of the top
    cells by O(1), from the normal balance itself when the state's u and T
    are given -- each face reached from the centre below with the mean of g
    over the half segment (g at the centre and g interpolated to the face),
    exact for a quadratic p -- and the base with g of its cell. The gradients
    at the centres are kept for the rows (:func:`pressure_residual`). Then
    the switch temperature (nu = nu_E, Eq. 2) at the local pressure, so that
    the wall's and the interface's pressure follow the state (T = 0 without a
    bed: every cell is fast).
    """
    p = np.asarray(p_cells, dtype=float)
    yc, yf = model.yc, model.yf
    pf = np.empty(model.n + 1)
    g = model.g_c = None
    if T is not None:
        nu, _ = closures.nu_from_pressure(p, T, model.mat)
        g = model.g_c = np.asarray(model.scene.solved_pressure_gradient(nu, u, yc), dtype=float)
    if g is None or not model.p_top_reference:
        pf[1:-1] = p[:-1] + model.w_face * (p[1:] - p[:-1])
        lo = p[0] - (yc[0] - yf[0]) * (p[1] - p[0]) / model.dyc[0]
        hi = p[-1] + (model.h - yc[-1]) * (p[-1] - p[-2]) / model.dyc[-1]
    else:
        g_f = g[:-1] + model.w_face * (g[1:] - g[:-1])
        pf[1:-1] = p[:-1] + model.half_hi[:-1] * 0.5 * (g[:-1] + g_f)
        lo, hi = p[0] - model.half_lo[0] * g[0], p[-1] + model.half_hi[-1] * g[-1]
    pf[0], pf[-1] = (lo, model.p_ref) if model.p_top_reference else (model.p_ref, hi)
    model.p_c, model.p_f = p, pf
    model.p_h = model.p_wall = float(pf[-1])
    model.p_wall0 = float(pf[0])
    pn = np.append(p, model.p_h)
    model.p_n = pn
    if model.bed is None:                 # no bed: the switch is never reached
        model.phisw_n = np.full(pn.size, -np.inf)
        model.phisw_0 = -np.inf
        model.sigma_n = np.zeros(model.n)
        return
    model.phisw_n = np.log(np.asarray(model.bed.temperature(pn), dtype=float))
    model.phisw_0 = float(np.log(model.bed.temperature(model.p_wall0)))
    model.sigma_n = np.diff(model.phisw_n) / model.dyn


def pressure_at(model, y) -> float:
    """The state's solved pressure at a height y (linear between the nodes)."""
    if y <= model.yc[0]:
        return float(model.p_wall0 + (y - model.yf[0]) * (model.p_c[0] - model.p_wall0)
                     / (model.yc[0] - model.yf[0]))
    return float(np.interp(y, model.yn, model.p_n))


def pressure_residual(model) -> np.ndarray:
    """The rows dp/dy = g of the scene's normal balance, from the reference end.

    Between neighbouring centres (p_i - p_{i-1})/dy minus the mean of g at the
    two; on the segment from the reference face to its cell: from the fixed
    wall (the centrifugal pressure) g of that cell, from the free surface the
    mean of g there and at the surface, where nu = 0 and so g = 0 (exact for
    the linear nu under the surface). g at the centres is that of the state
    last set (:func:`set_pressure` with its u and T).
    """
    g = model.g_c                                                          # dp/dy
    p = model.p_c
    R = np.empty(model.n)
    if model.p_top_reference:
        g_ref = model.scene.solved_pressure_gradient(model.top.volume_fraction, 0.0, model.h)
        R[-1] = (model.p_ref - p[-1]) / (model.h - model.yc[-1]) - 0.5 * (g[-1] + g_ref)
        R[:-1] = (p[1:] - p[:-1]) / model.dyc - 0.5 * (g[1:] + g[:-1])
        return R
    R[0] = (p[0] - model.p_wall0) / (model.yc[0] - model.yf[0]) - g[0]
    R[1:] = (p[1:] - p[:-1]) / model.dyc - 0.5 * (g[1:] + g[:-1])
    return R


def pressure_scale(model) -> np.ndarray:
    """Magnitude of the terms of each pressure row: |p_i| + |p of its neighbour|, over their distance."""
    p = model.p_c
    if model.p_top_reference:
        nb = np.append(p[1:], model.p_ref)
        d = np.append(model.dyc, model.h - model.yc[-1])
        return (np.abs(p) + np.abs(nb)) / d
    return (np.abs(p) + np.abs(np.append(model.p_wall0, p[:-1]))) / model.d_lo


def consistent_pressure(model, u, T, p) -> np.ndarray:
    """Cell pressures that satisfy the rows of :func:`pressure_residual` for the given u and T.

    The rows are a march from the reference end; they are solved by sweeps
    that take g from the current pressures and integrate it from the
    reference (each sweep is one cumulative sum; they converge linearly,
    halving the error under a free surface, where g ~ p^1/2). Used to make a
    starting state consistent with its algebraic rows, as a time-accurate
    start (physical mode) needs. Bounded by :data:`_SWEEPS` sweeps.
    """
    p = np.asarray(p, dtype=float).copy()
    u, T = np.asarray(u, dtype=float), np.asarray(T, dtype=float)
    top = model.p_top_reference
    for _ in range(_SWEEPS):
        nu, _ = closures.nu_from_pressure(np.maximum(p, 0.0), T, model.mat)
        g = np.asarray(model.scene.solved_pressure_gradient(nu, u, model.yc), dtype=float)
        seg = 0.5 * (g[1:] + g[:-1]) * model.dyc                    # p_{i+1} - p_i
        if top:
            g_ref = model.scene.solved_pressure_gradient(model.top.volume_fraction, 0.0, model.h)
            last = model.p_ref - 0.5 * (g[-1] + g_ref) * (model.h - model.yc[-1])
            new = last - np.concatenate((np.cumsum(seg[::-1])[::-1], [0.0]))
        else:
            first = model.p_ref + g[0] * (model.yc[0] - model.yf[0])
            new = first + np.concatenate(([0.0], np.cumsum(seg)))
        change = np.max(np.abs(new - p))
        p = new
        if change <= 1e-14 * max(np.max(np.abs(p)), 1e-300):
            break
    return p
