"""Steady flow down a bumpy incline: a layer of depth H with a free surface.

Identical spheres flow steadily down a plane inclined at theta over a rigid
bumpy base at rest (y = 0) to a free surface (y = H). Unlike the paper's
scenes the top is not a wall, the stress is not uniform and gravity tilts.

Units of this scene: lengths in d, velocities in (g d)^1/2, stresses in
rho_p g d, energy flux in rho_p (g d)^3/2 (so the dimensionless gravity is 1;
:meth:`Units.from_gravity`), not the pressure at a wall.

Physics (the paper's closures, no new constant):

* momentum, exact for steady fully developed flow: s' = -nu sin(theta) and
  p' = -nu cos(theta) with the local nu (:meth:`Inclined.solved_pressure_gradient`);
  with s = p = 0 at the surface, s = p tan(theta) everywhere (:attr:`Inclined.slope`);
* the closures (2), (3), (5), (6), (7) everywhere, with the options that make
  sense here (``correlation_length``, ``correlation_prefactor``); nu_E is not
  used (there is no erodible bed: :attr:`Inclined.interface` is None);
* the base: Richman's bumpy wall at rest, the slip (11) and the flux (12)
  with the local pressure (:class:`~granflow.scenes.boundaries.FixedBumpyWall`,
  normal -1, so u(0) = u_B and Q(0) = +Q_B);
* the free surface: p = s = 0, Q = 0 (:class:`~granflow.scenes.boundaries.FreeSurface`);
* a uniform core of a deep flow and the window of angles where one exists:
  :mod:`granflow.physics.incline`.
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np

from ..physics import incline
from ..physics.material import PLANAR_PAPER, Material, ModelOptions, check_range
from .base import Scene, Units
from .boundaries import FixedBumpyWall, FreeSurface

__all__ = ["Inclined", "THETA_RANGE", "INCLINE_OPTIONS", "EPS_PRINTED_MIN"]

#: Allowed inclination theta in degrees (ends excluded); steady flow needs the window too.
THETA_RANGE = (0.0, 90.0)
#: The model options that mean something on an incline (the others concern the
#: erodible bed or the annular cell, and must keep their printed values).
INCLINE_OPTIONS = ("correlation_length", "correlation_prefactor")
#: With the printed L of (7) the bracket must stay positive down to nu = 0 (the
#: free surface): 1 - 26 (1 - eps) 0.49 / (15 0.64) > 0, i.e. eps above this.
EPS_PRINTED_MIN = 1.0 - 15.0 * 0.64 / (26.0 * 0.49)


class Inclined(Scene):
    """A layer of depth H flowing down a bumpy plane inclined at theta (degrees).

    Units: lengths in d, velocities in (g d)^1/2, stresses in rho_p g d
    (dimensionless gravity 1). The base at y = 0 is a fixed bumpy wall with
    Richman's slip (11) and flux (12); y = H is a free surface (p = s = Q = 0).
    The pressure is part of the solution (p' = -nu cos(theta) with the local
    nu, :attr:`pressure_is_known` False) and s = p tan(theta) everywhere.

    A steady flow with a uniform core exists for theta in the window
    (``theta_min``, ``theta_max``) of :func:`granflow.physics.incline.angle_window`;
    outside it both methods end in a result with success False that names it
    (:meth:`no_steady_flow`).

    Parameters
    ----------
    theta : float
        Inclination of the plane in degrees, in (0, 90) (default 24).
    H : float
        Depth of the layer (base to free surface) in grain diameters, in [1, 1e4]
        (default 20).
    material : Material
        Default: :data:`granflow.PLANAR_PAPER` (section 2.3; nu_E is not used).
    options : ModelOptions
        Default: the printed equations. Only ``correlation_length`` and
        ``correlation_prefactor`` may differ from their printed values
        (:data:`INCLINE_OPTIONS`); with the printed L, ``eps`` must exceed
        :data:`EPS_PRINTED_MIN` (about 0.246), below which the bracket of (7)
        vanishes inside the dilute layer under the surface.

    Attributes
    ----------
    theta, H : float
        As given (H is also ``h``, the height of the top).
    slope : float
        tan(theta).
    """

    kind = "inclined"
    summary = "flow down a bumpy incline with a free surface (units d, (g d)^1/2, rho_p g d)"
    has_gravity = False       # gravity is the unit of this scene: no g argument
    has_moving_wall = False   # a free surface on top: no V

    def __init__(self, theta: float = 24.0, H: float = 20.0, material: Material = PLANAR_PAPER,
                 options: ModelOptions | None = None):
        theta = check_range("theta", theta, *THETA_RANGE)
        super().__init__(H, None, material, options)
        self.theta = theta
        self.H = self.h
        for name, printed in ((k, v[0]) for k, v in ModelOptions._ALLOWED.items()
                              if k not in INCLINE_OPTIONS):
            value = getattr(self.options, name)
            if value != printed:
                raise ValueError(f"option {name} = {value!r} is not allowed for the inclined scene "
                                 "(it concerns the erodible bed, the annular cell or a frame that "
                                 f"needs a pressure known in advance): leave it at {printed!r}; "
                                 f"the options of the incline are {', '.join(INCLINE_OPTIONS)}")
        if self.options.correlation_length == "printed" and not self.material.eps > EPS_PRINTED_MIN:
            raise ValueError(f"eps = {self.material.eps:g} is out of range for the inclined scene with "
                             f"the printed Eq. (7): allowed ({EPS_PRINTED_MIN:.4f}, 1), where its "
                             "bracket stays positive as nu -> 0 under the free surface (or choose "
                             "correlation_length = 'floor')")
        self._rad = math.radians(theta)
        self.slope = math.tan(self._rad)

    def _args(self) -> dict:
        return dict(theta=self.theta, H=self.H, material=self.material, options=self.options)

    # -- the layer's boundaries ------------------------------------------------------
    @cached_property
    def top(self) -> FreeSurface:
        """The free surface at y = H."""
        return FreeSurface(self.h, self.material, self.options)

    @cached_property
    def bottom(self) -> FixedBumpyWall:
        """The rigid bumpy base at rest at y = 0."""
        return FixedBumpyWall(self.material, self.options)

    @property
    def interface(self):
        """None: the base is rigid, there is no erodible bed (nu_E is not used)."""
        return None

    @property
    def bed(self):
        raise ValueError("the inclined scene has no bed: its base is rigid")

    # -- the normal balance: the pressure is part of the solution -------------------
    @property
    def pressure_is_known(self) -> bool:
        """False: p follows p' = -nu cos(theta) with the local nu."""
        return False

    @property
    def uniform_pressure(self) -> bool:
        return False

    def pressure(self, y):
        raise ValueError("the inclined scene's pressure is part of the solution (p' = -nu cos(theta) "
                         "from p(H) = 0 with the local nu): it is not known in advance")

    pressure_gradient = pressure

    def solved_pressure_gradient(self, nu, u, y):
        """The normal balance p' = -nu cos(theta), exact for a steady, fully developed flow."""
        return -np.asarray(nu, dtype=float) * math.cos(self._rad)

    @property
    def pressure_reference(self) -> tuple[float, float]:
        """p = 0 at the free surface y = H."""
        return self.h, self.top.pressure

    def radius(self, y):
        """r = 1: a plane layer."""
        return np.ones_like(self._as_array(y))

    def bed_shape(self, y, delta):
        raise ValueError("the inclined scene has no bed: its base is rigid")

    def shear_stress(self, y, S):
        raise ValueError("the inclined scene's shear stress is s = p tan(theta) with the solved "
                         "pressure, not a distribution known in advance")

    # -- the uniform core and the window ---------------------------------------------
    @property
    def window(self) -> tuple[float, float]:
        """(theta_min, theta_max) in degrees: where a uniform core exists."""
        lo, hi = incline.angle_window(self.material, self.options)
        return math.degrees(lo), math.degrees(hi)

    @property
    def in_window(self) -> bool:
        lo, hi = self.window
        return lo < self.theta < hi

    @property
    def nu_core(self) -> float:
        """nu of the uniform core of a deep flow (NaN outside the window)."""
        if not self.in_window:
            return math.nan
        return float(incline.core_volume_fraction(self._rad, self.material, self.options))

    @property
    def bagnold_coefficient(self) -> float:
        """A of u_s - u = A (H - y)^3/2 in a deep flow (NaN outside the window)."""
        if not self.in_window:
            return math.nan
        return float(incline.bagnold_coefficient(self._rad, self.material, self.options))

    @property
    def flow_rule_length(self) -> float:
        """h* with Froude = H / h* in Bagnold's deep-flow limit (NaN outside the window)."""
        if not self.in_window:
            return math.nan
        return float(incline.flow_rule_length(self._rad, self.material, self.options))

    @property
    def shear_rate_ratio(self) -> float:
        """u'/T^1/2 = 5 pi^1/2 (1 + e) tan(theta) / (4 J), at every depth."""
        return float(incline.shear_rate_ratio(self._rad, self.material))

    def no_steady_flow(self) -> str | None:
        """The message for an angle outside the window, else None."""
        if self.in_window:
            return None
        lo, hi = self.window
        side = ("below theta_min: no uniform core holds its grains in motion (nu_core would "
                "exceed nu_c)" if self.theta <= lo else
                "above theta_max: production outweighs dissipation at every volume fraction "
                "(the layer accelerates)")
        return (f"theta = {self.theta:g} deg is outside the window of steady flow "
                f"(theta_min, theta_max) = ({lo:.4f}, {hi:.4f}) deg of this material and options, "
                f"{side}")

    def core_profiles(self, y) -> dict:
        """The deep-flow (uniform core) state continued over the whole layer, as arrays of y.

        p = nu_core cos(theta) (H - y), T = p (T/p)_core, nu = nu_core and
        u = A (H^3/2 - (H - y)^3/2) (no slip); a starting guess for the
        solvers, inside the window only (T vanishes at the surface, where the
        true layer has a finite T).
        """
        if not self.in_window:
            raise ValueError(self.no_steady_flow())
        y = self._as_array(y)
        depth = np.maximum(self.h - y, 0.0)
        nu = self.nu_core
        p = nu * math.cos(self._rad) * depth
        Tp = float(incline.core_temperature_per_pressure(self._rad, self.material, self.options))
        A = self.bagnold_coefficient
        return dict(p=p, T=p * Tp, nu=np.full_like(y, nu), u=A * (self.h ** 1.5 - depth ** 1.5))

    @property
    def velocity_scale(self) -> float:
        """The Bagnold surface velocity A H^3/2 (at least 1), the unit the solvers measure u in."""
        A = self.bagnold_coefficient
        return max(1.0, A * self.h ** 1.5) if math.isfinite(A) else 1.0

    # -- outcomes --------------------------------------------------------------------
    outcome_keys = ("u_surface", "u_mean", "u_slip", "mass_flux", "hold_up", "froude")

    def outcomes(self, result) -> dict:
        """u_surface, u_mean, u_slip, mass_flux, hold_up and froude of a result's profiles.

        u_mean = (1/H) int u dy, mass_flux = int nu u dy, hold_up = int nu dy
        (the trapezoid rule on the result's points: the BVP's dense output, or
        the transient's walls and cell centres) and froude = u_mean / (H cos theta)^1/2.
        """
        y, u, nu = (np.asarray(a, dtype=float) for a in (result.y, result.u, result.nu))
        u_mean = float(np.trapezoid(u, y)) / self.h
        return dict(u_surface=float(u[-1]), u_mean=u_mean, u_slip=float(u[0]),
                    mass_flux=float(np.trapezoid(nu * u, y)), hold_up=float(np.trapezoid(nu, y)),
                    froude=u_mean / math.sqrt(self.h * math.cos(self._rad)))

    def describe(self) -> dict:
        """Control parameters, the window and the units (the SI scales with ``from_si``)."""
        d = super().describe()
        lo, hi = self.window
        d.update(theta_min=lo, theta_max=hi, nu_core=self.nu_core,
                 units="lengths d, velocities (g d)^1/2, stresses rho_p g d")
        if self.units is not None:
            d.update(d_si=self.units.d, rho_p_si=self.units.rho_p, g_si=self.units.acceleration)
        return d

    @classmethod
    def from_si(cls, d: float, rho_p: float, theta: float, H: float, g: float = 9.81,
                material: Material = PLANAR_PAPER, options: ModelOptions | None = None) -> Inclined:
        """Build the scene from SI values: d [m], rho_p [kg/m^3], theta [deg], H [m], g [m/s^2].

        The dimensionless depth is H/d; ``scene.units`` (:meth:`Units.from_gravity`)
        converts results back: velocities times (g d)^1/2, stresses times rho_p g d.
        """
        for name, value in (("d", d), ("rho_p", rho_p), ("g", g)):
            check_range(name, value, 0.0, float("inf"))
        scene = cls(theta=theta, H=H / d, material=material, options=options)
        scene.units = Units.from_gravity(d, rho_p, g)
        return scene
