"""What every scene provides to the solvers."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..physics import closures
from ..physics.material import Material, ModelOptions, check_range

__all__ = ["Scene", "Units"]

H_RANGE = (1.0, 1.0e4)
V_RANGE = (0.0, 1.0e3)


@dataclass(frozen=True)
class Units:
    """Scales that make a scene dimensionless (section 2.1).

    Lengths are scaled by the grain diameter d, velocities by (P/rho_p)^1/2,
    stresses by the pressure P at the moving wall, energy flux by
    (P^3/rho_p)^1/2, time by d (rho_p/P)^1/2 and gravity by P/(rho_p d).
    """

    d: float
    rho_p: float
    P: float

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
    """Base of the scenes: a gap [0, h] sheared by the wall at y = h moving at V.

    Subclasses define :meth:`pressure`, :meth:`stress_shape` (s/S),
    :meth:`radius` (the momentum weight r of r^-2 (r^2 s)' = 0) and
    :meth:`bed_shape` (the analytic bed velocity divided by C S T_E^1/2).
    """

    kind = "scene"
    has_gravity = False

    def __init__(self, h: float, V: float, material: Material, options: ModelOptions | None):
        self.h = check_range("h", h, *H_RANGE, low_open=False, high_open=False)
        self.V = check_range("V", V, *V_RANGE)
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
        """Stated by each scene."""

    @abstractmethod
    def pressure_gradient(self, y):
        """Stated by each scene."""

    @abstractmethod
    def stress_shape(self, y):
        """Stated by each scene."""

    @abstractmethod
    def radius(self, y):
        """Stated by each scene."""

    @abstractmethod
    def bed_shape(self, y, delta):
        """Stated by each scene."""

    # -- shared derived quantities ------------------------------------------------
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
        m = self.material
        return closures.temperature_at(m.nu_E, self.pressure(y), m, dnu=m.nu_c - m.nu_E)

    def with_V(self, V: float) -> "Scene":
        """The same scene with another wall velocity."""
        return self.replace(V=V)

    def replace(self, **changes) -> "Scene":
        """A copy with some constructor arguments changed (validated again)."""
        args = self._args()
        args.update(changes)
        new = type(self)(**args)
        new.units = self.units
        return new

    @abstractmethod
    def _args(self) -> dict:
        """Constructor arguments of the scene."""

    def describe(self) -> dict:
        """Control parameters as a plain dict (used in JSON and CSV headers)."""
        d = dict(scene=self.kind, **{k: v for k, v in self._args().items()
                                      if k not in ("material", "options")})
        m = self.material
        d.update(e=m.e, eps=m.eps, nu_c=m.nu_c, nu_E=m.nu_E, psi=m.psi, B=m.B)
        d.update(correlation_length=self.options.correlation_length,
                 interface_L=self.options.interface_L, bed_flux=self.options.bed_flux)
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
