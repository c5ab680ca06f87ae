"""Annular shearing between coaxial bumpy cylinders, without gravity (section 3)."""

from __future__ import annotations

import numpy as np

from ..physics import closures
from ..physics.bed import annular_bed_shape, annular_curvilinear_bed_shape
from ..physics.material import ANNULAR_PAPER, Material, ModelOptions
from .base import Scene

__all__ = ["Annular"]


class Annular(Scene):
    """Grains sheared by the inner cylinder (y = h) moving at V; outer cylinder at y = 0.

    The inner radius equals h, so the distance from the axis is r = 2h - y.
    Uniform pressure p = 1; shear stress s = S (h/r)^2 (Eq. 21); bed velocity
    Eqs. (28)-(29). There is no gravity in this scene.

    With ``options.shear_rate = "curvilinear"`` the shear rate is u' + u/r
    (:meth:`curvature` 1/r) and the bed velocity
    :func:`~granflow.physics.bed.annular_curvilinear_bed_shape`; with
    ``options.pressure = "centrifugal"`` the pressure follows dp/dy = -nu u^2/r
    from p(0) = 1 (the confining pressure at the outer cylinder is the unit
    of stress) and is part of the solution (:attr:`pressure_is_known` False).

    Parameters
    ----------
    h : float
        Gap in grain diameters, in [1, 1e4] (paper: 50).
    V : float
        Tangential velocity of the inner cylinder, in (0, 1e3) (paper: 2.5).
    material : Material
        Default: :data:`granflow.ANNULAR_PAPER` (section 3.3).
    options : ModelOptions
        Default: the printed equations.
    """

    kind = "annular"
    summary = "coaxial cylinders, no gravity (sec. 3)"
    has_gravity = False

    def __init__(self, h: float = 50.0, V: float = 2.5,
                 material: Material = ANNULAR_PAPER, options: ModelOptions | None = None):
        super().__init__(h, V, material, options)

    def _args(self) -> dict:
        return dict(h=self.h, V=self.V, material=self.material, options=self.options)

    def pressure(self, y):
        """p = 1: uniform pressure (section 3).

        Raises
        ------
        ValueError
            With ``options.pressure = "centrifugal"``, where p is part of the
            solution (``SteadyState.p``).
        """
        self._pressure_known()
        return np.ones_like(self._as_array(y))

    def pressure_gradient(self, y):
        """p' = 0 (uniform pressure; see :meth:`pressure`)."""
        self._pressure_known()
        return np.zeros_like(self._as_array(y))

    def _pressure_known(self) -> None:
        if self.options.pressure == "centrifugal":
            raise ValueError("with pressure = 'centrifugal' the annular scene's pressure is part "
                             "of the solution (dp/dy = -nu u^2/r from p(0) = 1): it is not known "
                             "in advance")

    @property
    def uniform_pressure(self) -> bool:
        """Uniform unless the pressure is centrifugal."""
        return self.options.pressure != "centrifugal"

    def solved_pressure_gradient(self, nu, u, y):
        """The centrifugal pressure's dp/dy = -nu u^2/r (``options.pressure = "centrifugal"``)."""
        return closures.centrifugal_pressure_gradient(nu, u, self.curvature(y), self.options)

    @property
    def pressure_reference(self) -> tuple[float, float]:
        """p = 1 at the outer cylinder y = 0 (the confining pressure is the unit of stress)."""
        return 0.0, 1.0

    def curvature(self, y):
        """1/r = 1/(2h - y)."""
        return 1.0 / self.radius(y)

    def bed_shape_for(self, y, delta, lam):
        """Eq. (28) with T decaying over lam, or its curvilinear form."""
        if self.options.shear_rate == "curvilinear":
            return annular_curvilinear_bed_shape(y, delta, self.h, lam)
        return annular_bed_shape(y, delta, self.h, lam)

    def radius(self, y):
        """Distance from the axis, r = 2h - y; it makes s/S = (h/r)^2, Eq. (21)."""
        return 2.0 * self.h - self._as_array(y)

    def bed_shape(self, y, delta):
        """Bracket of Eq. (28)."""
        return annular_bed_shape(y, delta, self.h, self.decay_length)

    @classmethod
    def from_si(cls, d: float, rho_p: float, P: float, V: float, h: float,
                material: Material = ANNULAR_PAPER, options: ModelOptions | None = None) -> Annular:
        """Build the scene from SI values: d [m], rho_p [kg/m^3], P [Pa], V [m/s], h [m].

        The dimensionless controls are h/d and V (rho_p/P)^1/2.
        """
        u = cls._si_units(d, rho_p, P)
        scene = cls(h=h / d, V=V / u.velocity, material=material, options=options)
        scene.units = u
        return scene
