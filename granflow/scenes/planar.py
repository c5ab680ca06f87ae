"""Planar shearing under gravity between bumpy plates (section 2)."""

from __future__ import annotations

import numpy as np

from ..physics.bed import planar_bed_shape
from ..physics.material import PLANAR_PAPER, Material, ModelOptions, check_range
from .base import Scene

__all__ = ["Planar"]

#: Allowed gravity g (both ends included).
G_RANGE = (0.0, 100.0)
#: Depth-averaged volume fraction of Eq. (1).
NU_MEAN = 0.6


class Planar(Scene):
    """Grains sheared by the upper plate (y = h) moving at V, under gravity g.

    Pressure p = 1 + 0.6 g (h - y) (Eq. 1); uniform shear stress s = S;
    bed velocity Eqs. (18)-(19).

    Parameters
    ----------
    h : float
        Gap in grain diameters, in [1, 1e4] (paper: 70).
    V : float
        Velocity of the upper plate in units of (P/rho_p)^1/2, in (0, 1e3) (paper: 2).
    g : float
        Gravity in units of P/(rho_p d), in [0, 100] (paper: 0.05).
    material : Material
        Default: :data:`granflow.PLANAR_PAPER` (section 2.3).
    options : ModelOptions
        Default: the printed equations.
    """

    kind = "planar"
    summary = "shearing under gravity (paper sec. 2)"
    has_gravity = True

    def __init__(self, h: float = 70.0, V: float = 2.0, g: float = 0.05,
                 material: Material = PLANAR_PAPER, options: ModelOptions | None = None):
        super().__init__(h, V, material, options)
        self.g = check_range("g", g, *G_RANGE, low_open=False, high_open=False)

    def _args(self) -> dict:
        return dict(h=self.h, V=self.V, g=self.g, material=self.material, options=self.options)

    def pressure(self, y):
        """Eq. (1): p = 1 + 0.6 g (h - y)."""
        return 1.0 + NU_MEAN * self.g * (self.h - self._as_array(y))

    def pressure_gradient(self, y):
        """p' = -0.6 g."""
        return np.full_like(self._as_array(y), -NU_MEAN * self.g)

    def radius(self, y):
        """r = 1: no curvature, so the shear stress is uniform, s = S (section 2)."""
        return np.ones_like(self._as_array(y))

    def bed_shape(self, y, delta):
        """Bracket of Eq. (18)."""
        return planar_bed_shape(y, delta, self.h, self.g, self.decay_length)

    def bed_shape_for(self, y, delta, lam):
        """Eq. (18) with T decaying over lam (the kinetic bed at g = 0 has lam = l/2)."""
        return planar_bed_shape(y, delta, self.h, self.g, lam)

    @property
    def uniform_pressure(self) -> bool:
        """p is uniform only without gravity."""
        return self.g == 0.0

    @classmethod
    def from_si(cls, d: float, rho_p: float, P: float, V: float, h: float, g: float = 9.81,
                material: Material = PLANAR_PAPER, options: ModelOptions | None = None) -> Planar:
        """Build the scene from dimensional values in SI units.

        Parameters
        ----------
        d : grain diameter [m]; rho_p : grain density [kg/m^3];
        P : pressure at the moving plate [Pa]; V : plate velocity [m/s];
        h : gap [m]; g : gravity [m/s^2].

        The dimensionless controls are h/d, V (rho_p/P)^1/2 and g rho_p d / P;
        ``scene.units`` keeps the scales to convert results back.
        """
        u = cls._si_units(d, rho_p, P)
        scene = cls(h=h / d, V=V / u.velocity, g=g / u.acceleration, material=material,
                    options=options)
        scene.units = u
        return scene
