"""The bed of a scene (the slow flow below the interface), by the model options.

:attr:`Scene.bed <granflow.scenes.base.Scene.bed>` is one of these. Each states,
for an interface at y_E with temperature T_E:

* :meth:`log_temperature` ln T(y) in the bed (kept as a logarithm: deep in a
  thick bed T underflows);
* :meth:`log_slope` rho = w'/w of w = T^1/2;
* :meth:`shape` the bed velocity u(y) / (C S T_E^1/2), zero at the fixed wall;
* :meth:`energy_flux` Q(y) (positive toward the moving wall) and
  :meth:`dissipation` the sink of its energy balance, from the interface flux.

:class:`PaperBed`
    Eqs. (15)-(17): T = T_E e^{-(y_E - y)/lambda}, a uniform conductivity
    kappa_b = -Q_E lambda / T_E; the velocity (18)/(28), or its curvilinear
    form (:func:`granflow.physics.bed.annular_curvilinear_bed_shape`).
:class:`KineticBed`
    The fast flow's conductivity (5) and dissipation (6) with L of (16):
    (p w')' = p w / l^2. At uniform pressure w decays as e^{-(y_E - y)/l}
    and the scene's closed forms hold with the decay length l/2 of T;
    otherwise (the planar bed under gravity) the profile is integrated
    (:func:`granflow.physics.bed_equations.kinetic_bed_profile`).
:class:`CentrifugalBed`
    The bed of ``pressure="centrifugal"``: its pressure depends on its
    velocity, so it is solved with the flow (the BVP's bed region); it has
    no profile in advance.
"""

from __future__ import annotations

import math

import numpy as np

from ..physics import closures
from ..physics.bed_equations import bed_log_slope, kinetic_bed_profile

__all__ = ["Bed", "PaperBed", "KineticBed", "CentrifugalBed", "bed_of"]


class Bed:
    """The bed of one scene; see the module docstring. ``closed_form``: known before the solve."""

    closed_form = True
    kind = "bed"

    def __init__(self, scene):
        self.scene = scene
        self.material = scene.material
        self.options = scene.options

    def temperature(self, y, T_E, y_E):
        """T(y) in the bed (may underflow to 0 deep in it; see :meth:`log_temperature`)."""
        return np.exp(self.log_temperature(y, math.log(T_E), y_E))

    def velocity(self, y, S, T_E, delta):
        """u(y) = C S T_E^1/2 shape(y) (Eqs. 18/28 and their variants)."""
        return self.scene.interface.velocity(S, T_E, self.shape(y, delta))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.scene!r})"


class PaperBed(Bed):
    """The printed bed, Eqs. (15)-(20) and (27)-(29), or (26) with the curvilinear shear rate."""

    kind = "paper"

    @property
    def decay_length(self) -> float:
        """lambda of Eq. (15): T decays as e^{-(y_E - y)/lambda}."""
        return self.scene.decay_length

    def log_temperature(self, y, z_E, y_E):
        """Eq. (17): ln T = ln T_E - (y_E - y)/lambda."""
        return z_E - (y_E - np.asarray(y, dtype=float)) / self.decay_length

    def log_slope(self, y):
        """w'/w = 1/(2 lambda)."""
        return np.full_like(np.asarray(y, dtype=float), 0.5 / self.decay_length)

    def shape(self, y, delta):
        """(18)/(28), or the scene's curvilinear form."""
        return self.scene.bed_shape_for(y, delta, self.decay_length)

    def energy_flux(self, y, Q_E, z_E, y_E):
        """Q = Q_E T/T_E: (15) with the uniform conductivity that draws Q_E."""
        return Q_E * np.exp(self.log_temperature(y, z_E, y_E) - z_E)

    def dissipation(self, y, Q_E, z_E, y_E):
        """kappa_b T / lambda^2 with kappa_b = -Q_E lambda / T_E: -Q_E T / (T_E lambda)."""
        return -self.energy_flux(y, Q_E, z_E, y_E) / self.decay_length


class KineticBed(Bed):
    """The bed with the conductivity (5) and dissipation (6), L of (16), at the local pressure."""

    kind = "kinetic"

    def __init__(self, scene):
        super().__init__(scene)
        self.l = float(closures.kinetic_bed_decay_length(self.material))
        self.uniform = bool(scene.uniform_pressure)
        self._profile = None

    @property
    def profile(self):
        """The integrated profile (rho, R, U) of a bed under a varying pressure."""
        if self._profile is None:
            sc = self.scene
            self._profile = kinetic_bed_profile(
                sc._distribution_key(), lambda y: float(sc.pressure(y)),
                lambda y: float(sc.pressure_gradient(y)), lambda y: float(sc.stress_shape(y)),
                lambda y: float(sc.curvature(y)), sc.h, self.material, self.options)
        return self._profile

    def log_temperature(self, y, z_E, y_E):
        """ln T = ln T_E + 2 ln(w/w_E): -2 (y_E - y)/l at uniform pressure."""
        y = np.asarray(y, dtype=float)
        if self.uniform:
            return z_E - 2.0 * (y_E - y) / self.l
        return z_E + 2.0 * self.profile.log_w_rise(y, y_E)

    def log_slope(self, y):
        """rho = w'/w: 1/l at uniform pressure."""
        y = np.asarray(y, dtype=float)
        if self.uniform:
            return np.full_like(y, 1.0 / self.l)
        return self.profile.log_slope(y)

    def shape(self, y, delta):
        """(14)/(26) with this bed's T: the scene's closed form with the decay length l/2 of T,
        or the integrated profile."""
        if self.uniform:
            return self.scene.bed_shape_for(y, delta, 0.5 * self.l)
        return self.profile.shape(y, self.scene.h - delta)

    def energy_flux(self, y, Q_E, z_E, y_E):
        """Q = -k T' = -4 M p rho w / ((1+e) pi^1/2), scaled to Q_E at the interface."""
        y = np.asarray(y, dtype=float)
        p, p_E = self.scene.pressure(y), float(self.scene.pressure(y_E))
        rho, rho_E = self.log_slope(y), float(self.log_slope(y_E))
        w_ratio = np.exp(0.5 * (self.log_temperature(y, z_E, y_E) - z_E))
        return Q_E * (p * rho * w_ratio) / (p_E * rho_E)

    def dissipation(self, y, Q_E, z_E, y_E):
        """Gamma of (6) with L of (16) at the local p and T."""
        y = np.asarray(y, dtype=float)
        T = np.exp(self.log_temperature(y, z_E, y_E))
        return closures.kinetic_bed_dissipation(self.scene.pressure(y), T, self.material)


class CentrifugalBed(Bed):
    """The bed under the centrifugal pressure: solved together with the flow."""

    closed_form = False
    kind = "centrifugal"

    def __init__(self, scene):
        super().__init__(scene)
        self.rho_paper = bed_log_slope(self.material, None)

    def _refuse(self, *_args, **_kw):
        raise ValueError("the bed under the centrifugal pressure is coupled to the flow above it: "
                         "its profiles come with the solution (there is no profile in advance)")

    log_temperature = log_slope = shape = energy_flux = dissipation = _refuse


def bed_of(scene) -> Bed:
    """The bed the scene's options call for."""
    opt = scene.options
    if opt.pressure == "centrifugal" and np.any(scene.curvature(np.array([0.0, scene.h])) != 0):
        return CentrifugalBed(scene)
    if opt.bed_energy == "kinetic":
        return KineticBed(scene)
    return PaperBed(scene)
