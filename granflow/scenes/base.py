"""What every scene provides to the solvers.

A scene is one flow configuration: a gap y in [0, h] between two boundaries,
with the distributions of pressure and shear stress that the normal and
tangential momentum balances give, its boundaries as objects
(:mod:`granflow.scenes.boundaries`) and its analytic bed. The solvers ask the
scene for all of these and write none of them themselves.

Units and signs (as in the paper): lengths in grain diameters d, velocities
in (P/rho_p)^1/2, stresses in the pressure P at the moving wall (so
p(h) = 1), energy flux in (P^3/rho_p)^1/2. y points from the fixed wall
(y = 0) to the moving wall (y = h); u is the velocity along the moving wall,
s = eta u' the shear stress (positive when u grows with y) and Q the flux of
fluctuation energy, positive toward +y.

A scene may differ from the paper's layout where it says so: the incline
(:mod:`.inclined`) has no moving wall (:attr:`Scene.has_moving_wall` False,
V None), a free surface at y = h, no bed (:attr:`Scene.interface` None), a
pressure solved from its normal balance (:meth:`Scene.solved_pressure_gradient`,
:attr:`Scene.pressure_reference`) and its own units (stresses in rho_p g d).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, fields
from functools import cached_property

import numpy as np

from ..physics import closures
from ..physics.material import Material, ModelOptions, check_range
from .beds import Bed, bed_of
from .boundaries import Boundary, ErodibleBed, FixedBumpyWall, MovingBumpyWall

__all__ = ["Scene", "Units", "H_RANGE", "V_RANGE"]

#: Allowed gap h (both ends included).
H_RANGE = (1.0, 1.0e4)
#: Allowed wall velocity V (ends excluded).
V_RANGE = (0.0, 1.0e3)


@dataclass(frozen=True)
class Units:
    """Scales that make a scene dimensionless (section 2.1).

    Lengths are scaled by the grain diameter d, velocities by (P/rho_p)^1/2,
    stresses by a pressure P, energy flux by (P^3/rho_p)^1/2, time by
    d (rho_p/P)^1/2 and gravity by P/(rho_p d). In the paper's scenes P is the
    pressure at the moving wall; on an incline, where no wall bears a known
    pressure, it is rho_p g d (:meth:`from_gravity`): velocities in
    (g d)^1/2, time in (d/g)^1/2 and the dimensionless gravity 1.

    Attributes
    ----------
    d, rho_p, P : float
        Grain diameter [m], grain density [kg/m^3], the stress scale [Pa].
    stress_scale : str
        What P is, in words.
    """

    d: float
    rho_p: float
    P: float
    stress_scale: str = "the pressure P at the moving wall"

    @classmethod
    def from_gravity(cls, d: float, rho_p: float, g: float) -> Units:
        """The scales of a scene under gravity g [m/s^2] alone: P = rho_p g d."""
        return cls(d=float(d), rho_p=float(rho_p), P=float(rho_p * g * d),
                   stress_scale="rho_p g d (the dimensionless gravity is 1)")

    def describe(self) -> dict:
        """The scales as a plain dict (SI values of d, rho_p, P and the derived ones)."""
        return dict(d=self.d, rho_p=self.rho_p, P=self.P, stress_scale=self.stress_scale,
                    velocity=self.velocity, time=self.time, acceleration=self.acceleration)

    @property
    def velocity(self) -> float:
        return math.sqrt(self.P / self.rho_p)

    @property
    def time(self) -> float:
        return self.d / self.velocity

    @property
    def acceleration(self) -> float:
        return self.P / (self.rho_p * self.d)

    @property
    def energy_flux(self) -> float:
        return math.sqrt(self.P ** 3 / self.rho_p)


class Scene(ABC):
    """Base of the scenes: a gap [0, h] sheared by a bumpy wall at y = h moving at V.

    A subclass states, for heights ``y`` (a float or an array, in grain
    diameters; every method returns an array of the shape of ``y``):

    * :meth:`pressure` p(y) and :meth:`pressure_gradient` p'(y), from the
      normal momentum balance (p = 1 at the moving wall);
    * :meth:`radius` r(y), the weight of the tangential momentum balance
      r^-2 (r^2 s)' + f = 0 (1 in a planar gap, the distance from the axis
      in an annular one); the stress distribution :meth:`stress_shape`
      follows from it;
    * :meth:`bed_shape`, the analytic bed velocity divided by C S T_E^1/2;
    * :meth:`_args`, its constructor arguments (for :meth:`replace`).

    It may override :meth:`body_force` (default zero), :meth:`curvature`
    (default 0: a planar gap), :meth:`bed_shape_for` (the bed shape for
    another decay length of T, used by the model variants) and its
    boundaries :attr:`top`, :attr:`bottom` and :attr:`interface` (default:
    the paper's moving bumpy wall at y = h, fixed bumpy wall at y = 0 and
    erodible bed). Its bed below the interface, by the model options, is
    :attr:`bed` (:mod:`granflow.scenes.beds`).
    A scene is not changed after construction: :meth:`replace` and
    :meth:`with_V` make validated copies.

    Parameters
    ----------
    h : float
        Gap in grain diameters, in :data:`H_RANGE`.
    V : float or None
        Velocity of the moving wall, in :data:`V_RANGE` (None, and not used,
        for a scene without one: :attr:`has_moving_wall` False).
    material : Material
        Grain and wall properties.
    options : ModelOptions or None
        Choices left open by the paper (None: the printed equations).
    """

    #: Name of the scene (the CLI's scene argument).
    kind = "scene"
    #: One line on what the scene is (the CLI's help).
    summary = ""
    #: Whether the scene takes a gravity g (a constructor argument).
    has_gravity = False
    #: Whether a wall moving at V drives the grains (False: no V, as on an incline).
    has_moving_wall = True

    def __init__(self, h: float, V: float | None, material: Material, options: ModelOptions | None):
        self.h = check_range("h", h, *H_RANGE, low_open=False, high_open=False)
        # a scene without a moving wall (the incline's free surface) has no V
        self.V = check_range("V", V, *V_RANGE) if self.has_moving_wall else None
        if not isinstance(material, Material):
            raise ValueError(f"material must be a granflow Material, got {type(material).__name__}")
        self.material = material
        self.options = options if options is not None else ModelOptions()
        if not isinstance(self.options, ModelOptions):
            raise ValueError(f"options must be a granflow ModelOptions, got {type(options).__name__}")
        self.units: Units | None = None

    # -- what a subclass must state ------------------------------------------------
    @abstractmethod
    def pressure(self, y):
        """Pressure p(y), in units of the pressure at the moving wall (p(h) = 1)."""

    @abstractmethod
    def pressure_gradient(self, y):
        """dp/dy at y (negative under gravity: p grows with depth)."""

    @abstractmethod
    def radius(self, y):
        """Weight r(y) of the tangential momentum balance r^-2 d(r^2 s)/dy + f = 0.

        1 in a planar gap; the distance from the axis in an annular one.
        """

    @abstractmethod
    def bed_shape(self, y, delta):
        """The analytic bed velocity u(y) / (C S T_E^1/2) for a fast flow of thickness delta.

        C = 5 pi^1/2 (1+e) / (4J) and T_E the temperature at the interface
        y_E = h - delta; zero at the fixed wall y = 0. Defined for y <= y_E
        (dimensionless, a length: u' / (C S T_E^1/2) = (s/S) p^-1 (T/T_E)^1/2).
        """

    @abstractmethod
    def _args(self) -> dict:
        """Constructor arguments of the scene, by name."""

    # -- stated by default; a scene may override ----------------------------------
    #: tan(theta) of a scene that lies on an incline: gravity's component along the
    #: flow per unit of its normal component, so that s = p tan(theta) in a steady,
    #: fully developed flow (0: gravity normal to the flow, or none).
    slope = 0.0

    def solved_pressure_gradient(self, nu, u, y):
        """dp/dy from the local state, where the pressure is part of the solution.

        Stated by scenes whose :attr:`pressure_is_known` is False (the
        centrifugal pressure, the incline's normal balance); the solvers
        integrate it from :attr:`pressure_reference`.
        """
        raise ValueError(f"the {self.kind} scene states its pressure p(y) in advance")

    @property
    def pressure_reference(self) -> tuple[float, float]:
        """(y, p): where the solved pressure has a known value."""
        raise ValueError(f"the {self.kind} scene states its pressure p(y) in advance")

    @property
    def velocity_scale(self) -> float:
        """A velocity the solvers measure u in: the wall velocity V."""
        return float(self.V)

    def no_steady_flow(self) -> str | None:
        """Why the scene can have no steady flow, known before any solve (None: it may have one)."""
        return None

    #: Names of the scene's own scalars of a result (:meth:`outcomes`).
    outcome_keys: tuple[str, ...] = ()

    def outcomes(self, result) -> dict:
        """Scene-specific scalars of a converged result (the CLI's JSON adds them); none here."""
        return {}

    def body_force(self, y):
        """Body force along the flow per unit volume, f(y) (zero: no body force).

        The finite-volume momentum balance adds it; the BVP, whose stress
        distribution and analytic bed assume f = 0, refuses a scene that has one.
        """
        return np.zeros_like(self._as_array(y))

    def curvature(self, y):
        """1/r, r the distance from the axis of a curved gap (0: a planar gap, the default).

        It enters the curvilinear shear rate and divergence and the
        centrifugal pressure gradient (:mod:`granflow.physics.closures`).
        """
        return np.zeros_like(self._as_array(y))

    @property
    def uniform_pressure(self) -> bool:
        """Whether p is the same everywhere (then the kinetic bed has a closed form)."""
        y = np.linspace(0.0, self.h, 5)
        return bool(np.all(self.pressure_gradient(y) == 0.0))

    @property
    def pressure_is_known(self) -> bool:
        """False where the pressure is part of the solution (the centrifugal pressure)."""
        return self.bed.closed_form

    def bed_shape_for(self, y, delta, lam):
        """The bed velocity / (C S T_E^1/2) for a bed whose T decays as e^{-(y_E - y)/lam}.

        The scene's closed form with another decay length (the kinetic bed at
        uniform pressure has lam = l/2) and, in a curved gap, the shear-rate
        option. This default knows only the printed bed (:meth:`bed_shape`).
        """
        curved = np.any(self.curvature(np.array([0.0, self.h])) != 0)
        if lam == self.decay_length and not (curved and self.options.shear_rate == "curvilinear"):
            return self.bed_shape(y, delta)
        raise ValueError(f"the {self.kind} scene states its bed shape for the printed bed only "
                         f"(decay length {self.decay_length:g}), not for lam = {lam:g} or the "
                         f"shear rate {self.options.shear_rate!r}")

    @cached_property
    def bed(self) -> Bed:
        """The bed below the interface by the model options (:mod:`granflow.scenes.beds`)."""
        return bed_of(self)

    def _distribution_key(self) -> tuple:
        """What fixes the distributions of p, s/S and 1/r (a cache key): every argument but V."""
        return (type(self).__name__,) + tuple(
            (k, v) for k, v in sorted(self._args().items()) if k not in ("V", "material", "options"))

    @property
    def has_body_force(self) -> bool:
        """Whether the scene overrides :meth:`body_force`."""
        return type(self).body_force is not Scene.body_force

    @cached_property
    def top(self) -> Boundary:
        """The boundary at y = h: the bumpy wall moving at V."""
        return MovingBumpyWall(self.h, self.V, self.material, self.options)

    @cached_property
    def bottom(self) -> Boundary:
        """The boundary at y = 0: the fixed bumpy wall below the bed."""
        return FixedBumpyWall(self.material, self.options)

    @cached_property
    def interface(self) -> Boundary:
        """The interface between the fast flow and the bed (nu = nu_E)."""
        return ErodibleBed(self.material, self.options)

    # -- derived from what the scene states ----------------------------------------
    def stress_shape(self, y):
        """s/S = (r(h)/r(y))^2, from r^-2 (r^2 s)' = 0 with s(h) = S (no body force)."""
        return (self._radius_at_wall / self.radius(y)) ** 2

    @cached_property
    def _radius_at_wall(self) -> float:
        return float(self.radius(self.h))

    def shear_stress(self, y, S):
        """Shear stress s(y) for the stress S at the moving wall: S (r(h)/r(y))^2.

        Raises
        ------
        ValueError
            For a scene with a body force, whose stress is not known in advance.
        """
        if self.has_body_force:
            raise ValueError(f"the {self.kind} scene has a body force: its shear stress "
                             "is not S (r(h)/r(y))^2 and follows from the momentum balance")
        return S * self.stress_shape(y)

    @property
    def decay_length(self) -> float:
        """lambda of Eq. (15)."""
        return float(closures.bed_decay_length(self.material))

    @property
    def bed_L(self) -> float:
        """L of Eq. (16)."""
        return float(closures.bed_correlation_length(self.material))

    def switch_temperature(self, y):
        """Temperature at which nu = nu_E under the local pressure p(y)."""
        return self.interface.temperature(self.pressure(y))

    def with_V(self, V: float) -> Scene:
        """The same scene with another wall velocity."""
        if self.V is None:
            raise ValueError(f"the {self.kind} scene has no moving wall, so no wall velocity V")
        return self.replace(V=V)

    def replace(self, **changes) -> Scene:
        """A copy with some constructor arguments changed (validated again)."""
        args = self._args()
        args.update(changes)
        new = type(self)(**args)
        new.units = self.units
        return new

    def describe(self) -> dict:
        """Control parameters as a plain dict (used in JSON and CSV headers).

        With the material's fields (g0, mu and eps_rule among them) come the
        sources of g0 and eps, ``g0_source`` and ``eps_source``
        (:meth:`Material.citations <granflow.physics.material.Material.citations>`).
        Every model option is listed; with the kinetic bed (whose conductivity
        is local) ``bed_response`` reads "no effect (kinetic bed: local)".
        """
        d = dict(scene=self.kind, **{k: v for k, v in self._args().items()
                                      if k not in ("material", "options")})
        m = self.material
        d.update({f.name: getattr(m, f.name) for f in fields(m) if f.compare})
        d.update({f"{k}_source": v for k, v in m.citations().items()})
        d.update({f.name: getattr(self.options, f.name) for f in fields(self.options)})
        if self.options.bed_is_local:
            d["bed_response"] = "no effect (kinetic bed: local)"
        return d

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v!r}" for k, v in self._args().items() if k != "options")
        return f"{type(self).__name__}({inner})"

    @staticmethod
    def _si_units(d: float, rho_p: float, P: float) -> Units:
        """Validated scales of a dimensional scene (all three positive)."""
        for name, value in (("d", d), ("rho_p", rho_p), ("P", P)):
            check_range(name, value, 0.0, float("inf"))
        return Units(d=float(d), rho_p=float(rho_p), P=float(P))

    @staticmethod
    def _as_array(y):
        return np.asarray(y, dtype=float)
