"""The terms of a layer with a free surface on an incline (NumPy assembly).

* :class:`FreeSurfaceStress` (momentum): no stress through the top face,
  s(h) = 0; the surface state (T, u extrapolated from the top cells) stands in
  for the moving wall's.
* :class:`FreeSurfaceFlux` (energy): no energy flux through the top face, Q(h) = 0.
* :class:`SlopeWeight` (momentum): gravity along the slope, nu sin(theta) per
  unit volume, written as tan(theta) times the weight the normal balance
  carries in the cell: nu_i cos(theta) = (p_i^- - p_i^+) / dx_i with the face
  pressures of the solved pressure (:mod:`.solved_pressure`, p' = -nu cos(theta)
  from p(h) = 0). Summed from the surface down, the steady momentum balance
  then gives s = p tan(theta) on every face, exactly as the continuous
  balances do (s' = -nu sin(theta), p' = -nu cos(theta)).

They have no FiPy form, so the FiPy engine refuses them by name
(:func:`granflow.solve_transient` refuses ``engine="fipy"`` for such a scene first).
"""

from __future__ import annotations

import math

from .assembly import WallState
from .terms import Term

__all__ = ["FreeSurfaceStress", "FreeSurfaceFlux", "SlopeWeight"]


class FreeSurfaceStress(Term):
    """The free surface at y = h: no momentum flux through the top face.

    The surface state of the assembly (``a.wall``) has S = 0, no slip, and
    u extrapolated linearly from the two top cells; ln T from them with a
    zero slope at the surface (its energy flux Q = -k T' vanishes faster
    than k there: T' -> 0), phi = a + b (h - y)^2; nu = 0 there (p = 0), and
    with it the viscosity.
    """

    balance = "momentum"
    name = "free surface s = 0"

    def numpy(self, a) -> None:
        m = a.m
        d1, d2 = m.h - m.yc[-1], m.h - m.yc[-2]
        b = (a.phi[-2] - a.phi[-1]) / (d2 * d2 - d1 * d1)
        phi_h = float(a.phi[-1] - b * d1 * d1)
        T_h = math.exp(phi_h)
        u1, u2 = float(a.u[-1]), float(a.u[-2])
        u_h = u1 + (m.h - m.yc[-1]) * (u1 - u2) / m.dyc[-1]
        a0, a1, a2 = m.alpha
        du_h = a0 * u_h + a1 * u1 + a2 * u2
        a.wall = WallState(phi_h, T_h, 0.0, u_h, du_h, 0.0, 0.0, m.top.volume_fraction, 0.0)
        a.F[-1] = m.top.shear_stress


class FreeSurfaceFlux(Term):
    """The free surface at y = h: no energy flux through the top face, Q(h) = 0."""

    name = "free surface Q = 0"

    def numpy(self, a) -> None:
        a.wall.Q_B = 0.0
        a.Q[-1] = a.m.top.energy_flux()


class SlopeWeight(Term):
    """Gravity along the slope, tan(theta) (p_i^- - p_i^+) / dx_i per unit volume (= nu_i sin(theta)).

    Parameters
    ----------
    slope : float
        tan(theta) (the scene's :attr:`~granflow.scenes.base.Scene.slope`).
    """

    balance = "momentum"
    name = "weight along the slope"

    def __init__(self, slope: float):
        self.slope = float(slope)

    def numpy(self, a) -> None:
        m = a.m
        a.add_source("momentum", self.slope * (m.p_f[:-1] - m.p_f[1:]) / m.dx)
