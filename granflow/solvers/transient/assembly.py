"""The NumPy assembly of the finite-volume balances: the arrays the terms fill.

A :class:`NumpyAssembly` is made for one state. It holds the unknowns, the
face values of phi = ln T (linear between centres, from the constrained
gradient at the fixed wall, extrapolated linearly to the moving wall) and the
arrays the terms of :mod:`.momentum_terms` and :mod:`.energy_terms` fill: the
face fluxes ``F`` (momentum, r^2 s) and ``Q`` (energy), the cell sources and
their magnitudes. The model then forms the residuals

    R_u = (F_{i+1} - F_i) / (r_i^2 dx_i) + sources,   R_E = -(Q_{i+1} - Q_i) / dx_i + sources.
"""

from __future__ import annotations

import numpy as np

from ...physics import closures
from .interface import L_MIN

__all__ = ["NumpyAssembly", "WallState", "wall_correlation_length"]


class WallState:
    """Values at the moving wall y = h at one state.

    Attributes
    ----------
    phi_h, T_h, eta_h : float
        ln T, T and the viscosity at the wall.
    u_h, du_h, S, u_B : float
        Grain velocity, shear rate (u', or u' + u/r with the curvilinear
        shear rate), shear stress and slip (11) at the wall.
    nu_h, L_h : float
        Volume fraction and the correlation length (7) at the wall.
    Q_B : float or None
        Energy supplied by the wall (12), set by the wall-supply term.
    """

    __slots__ = ("phi_h", "T_h", "eta_h", "u_h", "du_h", "S", "u_B", "nu_h", "L_h", "Q_B")

    def __init__(self, phi_h, T_h, eta_h, u_h, du_h, S, u_B, nu_h, L_h):
        self.phi_h, self.T_h, self.eta_h = phi_h, T_h, eta_h
        self.u_h, self.du_h, self.S, self.u_B = u_h, du_h, S, u_B
        self.nu_h, self.L_h = nu_h, L_h
        self.Q_B = None


def wall_correlation_length(nu_h, T_h, du_h, mat, opt) -> float:
    """Eq. (7) at the wall (also when the bed reaches it: the delta -> 0 limit)."""
    return max(float(closures.correlation_length(nu_h, T_h, du_h, mat, opt)), L_MIN)


class NumpyAssembly:
    """The arrays of one residual evaluation of a :class:`~.model.TransientModel`.

    Attributes
    ----------
    m : TransientModel
        The model (geometry and scene fields computed once).
    u, phi, T : ndarray (n)
        The unknowns and T = exp(phi).
    phi_f : ndarray (n + 1)
        ln T at the faces.
    F, Q : ndarray (n + 1)
        Momentum (r^2 s) and energy fluxes at the faces, filled by the terms.
    src_u, src_E : ndarray (n)
        Cell sources per unit volume (momentum, energy).
    mag_u, mag_E : ndarray (n) or None
        Magnitudes of the sources (with ``full`` only).
    wall : WallState
        Set by the moving-wall term.
    bottom_wall : BottomWallState or None
        Set by the fixed wall's slip term when the fast flow reaches y = 0.
    switch : Switch
        Set between the balances (:func:`.interface.locate_switch`).
    P, G, sink : ndarray (n)
        Production, dissipation and bed sink, set by their terms.
    """

    def __init__(self, model, state, full: bool = False):
        m = model
        n = m.n
        x = np.asarray(state, dtype=float)
        self.m = m
        self.full = full
        self.u = x[:n]
        phi = self.phi = x[n: 2 * n]
        self.T = np.exp(phi)
        pf = np.empty(n + 1)
        pf[1:-1] = phi[:-1] + m.w_face * (phi[1:] - phi[:-1])
        pf[0] = phi[0] - m.d_lo[0] * m.grad_bottom if m.grad_bottom is not None else phi[0]
        pf[-1] = phi[-1] + (m.h - m.yc[-1]) * (phi[-1] - phi[-2]) / m.dyc[-1]
        self.phi_f = pf
        self.F = np.zeros(n + 1)
        self.Q = np.zeros(n + 1)
        self.src_u = np.zeros(n)
        self.src_E = np.zeros(n)
        self.mag_u = np.zeros(n) if full else None
        self.mag_E = np.zeros(n) if full else None
        self.wall = None
        self.bottom_wall = None
        self.switch = None
        self.P = self.G = self.sink = None
        self._fast = None

    def add_source(self, balance: str, values, where=None) -> None:
        """Add a cell source per unit volume (to every cell, or to the cells ``where``)."""
        src, mag = (self.src_u, self.mag_u) if balance == "momentum" else (self.src_E, self.mag_E)
        if where is None:
            src += values
            if mag is not None:
                mag += np.abs(values)
        else:
            src[where] += values
            if mag is not None:
                mag[where] += np.abs(values)

    def fast_cells(self):
        """Cells with a fast part, and their shear rate u' = s/eta, volume fraction and nu^2 g0.

        The cell stress is the mean of the momentum fluxes on its two faces
        over r^2; evaluated once and shared by production and dissipation.
        Under a free surface (``m.free_surface``) the stress vanishes like
        p ~ (H - y)^2 and that mean misses it by O(1) in the cells just under
        the surface: there the cell stress is the cell's p times the mean of
        the stress ratio s/p of its two faces (the top face, where both
        vanish, takes the ratio of the face below), which stays smooth up to
        the surface.
        """
        if self._fast is None:
            m, mat = self.m, self.m.mat
            idx = np.nonzero(self.switch.fast_frac > 0)[0]
            Ti, pi = self.T[idx], m.p_c[idx]
            if m.free_surface:
                ratio = np.empty(m.n + 1)
                ratio[:-1] = self.F[:-1] / (m.r_f2[:-1] * m.p_f[:-1])
                ratio[-1] = ratio[-2]
                s_i = pi * 0.5 * (ratio[idx] + ratio[idx + 1])
            else:
                s_i = 0.5 * (self.F[idx] + self.F[idx + 1]) / m.r_c2[idx]
            du_i = s_i / closures.viscosity(pi, Ti, mat)
            nu_i, _ = closures.nu_from_pressure(pi, Ti, mat)
            self._fast = (idx, s_i, du_i, nu_i, closures.nu2g0_from_pressure(pi, Ti, mat))
        return self._fast
