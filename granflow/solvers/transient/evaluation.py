"""What one evaluation of the finite-volume model yields: :class:`Evaluation`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .interface import Crossing, top_interface

__all__ = ["Evaluation"]


@dataclass(slots=True)
class Evaluation:
    """The discrete quantities of :meth:`TransientModel.evaluate` at one state.

    Arrays are per cell (n) or per face (n + 1, from y = 0 up to y = h).

    Attributes
    ----------
    R_u, R_E : ndarray (n)
        Steady residuals of the momentum and energy balances per unit volume.
    F : ndarray (n + 1)
        Momentum fluxes r^2 s at the faces.
    Q : ndarray (n + 1)
        Energy fluxes at the faces (positive toward the moving wall).
    S : float
        Shear stress at the moving wall.
    u_h, u_B : float
        Grain velocity at the moving wall and its slip (11).
    T_h, phi_h, nu_h : float
        Temperature, ln T and volume fraction at the moving wall.
    Q_B, L_h : float
        Energy supplied by the moving wall (12) and the correlation length there.
    crossings : list of Crossing
        The interfaces between bed and fast flow, from the bottom up.
    kappa : ndarray (n)
        Bed conductivity of each cell's bed region.
    kappa_wall : float or None
        Bed conductivity of a bed that reaches the moving wall (None if none does).
    fast_frac : ndarray (n)
        Fast fraction of each cell.
    T, P, G, sink : ndarray (n)
        Cell temperature, production s u', dissipation Gamma (fast cells) and
        the bed sink kappa_b T / lambda^2 per unit volume.
    phi0 : float
        ln T at the fixed wall (or at the mesh's bottom face below a deep bed);
        finite where T itself underflows (:attr:`T0`).
    u0, u_B0 : float
        Grain velocity at the fixed wall, and its slip (11) when the fast flow reaches it.
    bottom : float
        Weight of Richman's conditions at the fixed wall (the fast fraction
        of the first cell's lower half; 0 while the bed covers the wall).
    y_bottom : float
        Lowest height of the fast flow when it reaches down into the first cell.
    R_p : ndarray (n) or None
        With the centrifugal pressure: the rows of dp/dy = -nu u^2/r.
    scale_u, scale_E, scale_p : ndarray (n) or None
        Magnitude of the terms of each balance (with ``full=True`` only).
    """

    R_u: np.ndarray
    R_E: np.ndarray
    F: np.ndarray
    Q: np.ndarray
    S: float
    u_h: float
    u_B: float
    T_h: float
    phi_h: float
    nu_h: float
    Q_B: float
    L_h: float
    crossings: list[Crossing]
    kappa: np.ndarray
    kappa_wall: float | None
    fast_frac: np.ndarray
    T: np.ndarray
    P: np.ndarray
    G: np.ndarray
    sink: np.ndarray
    phi0: float
    u0: float = 0.0
    u_B0: float = 0.0
    bottom: float = 0.0
    y_bottom: float = 0.0
    R_p: np.ndarray | None = None
    scale_p: np.ndarray | None = None
    scale_u: np.ndarray | None = None
    scale_E: np.ndarray | None = None

    @property
    def T0(self) -> float:
        """Temperature at the fixed wall (0.0 where it underflows double precision)."""
        return math.exp(self.phi0)

    @property
    def residual(self) -> np.ndarray:
        """The state's residual [R_u, R_E] ([R_u, R_E, R_p] with the centrifugal pressure)."""
        if self.R_p is not None:
            return np.concatenate((self.R_u, self.R_E, self.R_p))
        return np.concatenate((self.R_u, self.R_E))

    def interface_height(self, h: float) -> float:
        """y_E of the interface nearest the moving wall at y = h (h when the wall is in the bed)."""
        return top_interface(self.crossings, self.fast_frac, h, self.y_bottom)
