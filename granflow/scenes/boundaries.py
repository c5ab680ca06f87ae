"""Boundaries of a scene: the walls of the gap and the interface between fast flow and bed.

A scene states its boundaries as objects (:attr:`Scene.top`, :attr:`Scene.bottom`,
:attr:`Scene.interface`); the solvers ask them for the conditions they impose
instead of writing the conditions themselves. The formulas stay in
:mod:`granflow.physics.boundary` (one home each); these objects call them and
apply them on their side of the gap.

Kinds
-----
:class:`BumpyWall`
    A rigid bumpy wall with Richman's slip (11) and energy flux (12). It works
    on either side of the gap by its outward normal n (+1 at y = h, -1 at
    y = 0): the grains next to a wall moving at V_w move at V_w - n u_B, and
    the energy flux there is Q = -n Q_B, so at the top u(h) = V - u_B and
    Q(h) = -Q_B, at the bottom u(0) = V_w + u_B and Q(0) = +Q_B. The
    formulas take the local pressure p (the printed (11)-(12) have p = 1,
    the pressure at the moving wall).
:class:`MovingBumpyWall`
    The wall that shears the grains (y = h in the paper's scenes), at the
    scene's V, driven either at that velocity or by a prescribed shear stress
    S (:data:`DRIVES`).
:class:`FixedBumpyWall`
    The wall at rest (y = 0). Where the bed reaches it the grains do not slip
    (u = 0, the limit of (11) at the bed's vanishing temperature) and the
    temperature obeys the bed's condition (:data:`THERMAL_CONDITIONS`): the
    decay (17) continued to the wall, T' = T/lambda (``"bed"``), or no flux
    (``"adiabatic"``). Where a fast flow reaches it, Richman's conditions with
    n = -1 apply (:meth:`BumpyWall.slip`, :meth:`BumpyWall.energy_flux`).
:class:`ErodibleBed`
    The interface y_E = h - delta where nu = nu_E, with the bed's energy flux
    (13)/(25) and the bed velocity (19)/(29) on the fast-flow side.

:class:`FreeSurface`
    The top of a layer that flows down an incline: p = s = 0 and no energy
    flux, Q = 0. The pressure and the stress build with depth by the weight
    of the grains (the scene's normal balance, :meth:`Scene.solved_pressure_gradient`),
    and with the dense-limit closures nu -> 0 there at a finite T.

A scene without an erodible bed (its :attr:`Scene.interface` is None, a
rigid base such as the incline's) has the fast-flow closures everywhere.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from ..physics import boundary, closures
from ..physics.bed import bed_velocity
from ..physics.material import Material, ModelOptions

__all__ = ["DRIVES", "S_RANGE", "THERMAL_CONDITIONS", "METHOD_OPTIONS", "FREE_SURFACE_METHODS",
           "Boundary", "BumpyWall", "MovingBumpyWall", "FixedBumpyWall", "ErodibleBed", "FreeSurface",
           "check_layout", "has_free_surface"]

#: Ways of driving the moving wall: at a prescribed velocity V (the paper's
#: case) or by a prescribed shear stress S (a slider pulled by a given force).
DRIVES = ("velocity", "stress")
#: Allowed wall stress S of a stress-driven wall (ends excluded).
S_RANGE = (0.0, 10.0)
#: Conditions on T at a fixed wall that the bed reaches: T' = T/lambda, or no flux.
THERMAL_CONDITIONS = ("bed", "adiabatic")


class Boundary:
    """A boundary of the fast flow, of a given material and model options.

    Attributes
    ----------
    kind : str
        What the boundary is (``"bumpy wall"``, ``"erodible bed"``).
    normal : int
        Outward normal of the region it bounds: +1 where that region lies
        below the boundary (y increasing out of it), -1 where it lies above.
    """

    kind = "boundary"

    def __init__(self, normal: int, material: Material, options: ModelOptions | None = None):
        if normal not in (1, -1):
            raise ValueError(f"normal = {normal!r} is not allowed: choose +1 or -1")
        if not isinstance(material, Material):
            raise ValueError(f"material must be a granflow Material, got {type(material).__name__}")
        self.normal = int(normal)
        self.material = material
        self.options = options if options is not None else ModelOptions()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(normal={self.normal:+d})"


class BumpyWall(Boundary):
    """A rigid bumpy wall at y = ``position`` moving at ``velocity``: Eqs. (11)-(12).

    Parameters
    ----------
    position : float
        Height of the wall, in grain diameters.
    normal : {+1, -1}
        Outward normal of the gap at the wall: +1 for a wall above the grains
        (y = h), -1 for a wall below them (y = 0).
    velocity : float
        Velocity of the wall along x, in units of (P/rho_p)^1/2.
    material, options
        Of the scene.

    Sign conventions: s = eta u' is the shear stress at the wall and the slip
    u_B = c (s/p) T^1/2 has its sign; the grains at the wall move at
    V_w - n u_B. Q_B = s u_B - c_w p T^1/2 / L is the energy the wall
    supplies, and Q (positive toward +y) at the wall is -n Q_B.
    """

    kind = "bumpy wall"

    def __init__(self, position: float, normal: int, velocity: float, material: Material,
                 options: ModelOptions | None = None):
        super().__init__(normal, material, options)
        self.position = float(position)
        self.velocity = float(velocity)

    @cached_property
    def slip_coefficient(self) -> float:
        """c of Eq. (11): u_B = c (S/p) T^1/2."""
        return boundary.slip_coefficient(self.material)

    def slip(self, s, T, p=1.0):
        """Slip u_B of the grains relative to the wall, Eq. (11), for stress s, temperature T, pressure p."""
        return boundary.wall_slip(s, T, self.material, p)

    def grain_velocity(self, u_B):
        """Velocity of the grains at the wall: V_w - n u_B."""
        return self.velocity - self.normal * u_B

    def velocity_for(self, u, u_B):
        """Wall velocity at which grains moving at u slip by u_B: u + n u_B (a stress-driven wall)."""
        return u + self.normal * u_B

    def slip_length(self, T, eta, p=1.0):
        """The length l of the Robin form of (11): u + n l u' = V_w, with s = eta u'.

        l = c T^1/2 eta / p, since u_B = c (eta u'/p) T^1/2.
        """
        return self.slip_coefficient * np.sqrt(T) * eta / p

    def energy_supply(self, s, u_B, T, L, p=1.0):
        """Energy Q_B supplied by the wall, Eq. (12), with L the correlation length (7) there."""
        return boundary.wall_energy_flux(s, u_B, T, L, self.material, p)

    def energy_flux(self, Q_B):
        """The energy flux Q (positive toward +y) at the wall that supplies Q_B: -n Q_B."""
        return -self.normal * Q_B

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(position={self.position:g}, normal={self.normal:+d}, "
                f"velocity={self.velocity:g})")


class MovingBumpyWall(BumpyWall):
    """The wall that shears the grains: at y = h (normal +1), moving at V.

    It is driven at the velocity V (the paper's case) or by a prescribed
    shear stress S in :data:`S_RANGE` (a slider pulled by a given force); the
    solvers choose with their ``drive`` option (:data:`DRIVES`), and then V is
    an outcome.
    """

    def __init__(self, h: float, V: float, material: Material, options: ModelOptions | None = None):
        super().__init__(h, 1, V, material, options)


class FixedBumpyWall(BumpyWall):
    """The wall at rest at y = 0 (normal -1), below the bed.

    Parameters
    ----------
    thermal : {"bed", "adiabatic"}
        Condition on T where the bed reaches the wall (:data:`THERMAL_CONDITIONS`).
    """

    def __init__(self, material: Material, options: ModelOptions | None = None,
                 thermal: str = "bed"):
        super().__init__(0.0, -1, 0.0, material, options)
        if thermal not in THERMAL_CONDITIONS:
            raise ValueError(f"thermal = {thermal!r} is not allowed: choose one of {THERMAL_CONDITIONS}")
        self.thermal = thermal

    def log_temperature_slope(self, lam: float, thermal: str | None = None) -> float:
        """d(ln T)/dy at the wall where the bed reaches it.

        ``"bed"``: the decay (17) continued to the wall, T' = -n T/lambda
        (T'(0) = T(0)/lambda at the bottom); ``"adiabatic"``: 0. ``thermal``
        overrides the wall's own condition.
        """
        thermal = self.thermal if thermal is None else thermal
        if thermal not in THERMAL_CONDITIONS:
            raise ValueError(f"bottom = {thermal!r} is not allowed: choose one of {THERMAL_CONDITIONS}")
        return -self.normal / lam if thermal == "bed" else 0.0


class ErodibleBed(Boundary):
    """The interface between the fast flow and the bed, where nu = nu_E.

    It bounds the fast flow on the side of the bed (normal -1: the bed lies
    below, as in both paper scenes); its position y_E = h - delta is an
    outcome. On the fast-flow side it imposes nu = nu_E (so T = T_E, the
    switch temperature), the energy flux (13)/(25) and the bed velocity
    (19)/(29).
    """

    kind = "erodible bed"

    def __init__(self, material: Material, options: ModelOptions | None = None, normal: int = -1):
        super().__init__(normal, material, options)
        m = self.material
        self.nu_E = m.nu_E
        self.dnu_E = m.nu_c - m.nu_E

    def temperature(self, p):
        """T_E at which the pressure p holds nu = nu_E, Eq. (2)."""
        return closures.temperature_at(self.nu_E, p, self.material, dnu=self.dnu_E)

    def correlation_length(self, nu, T, du, L_fast=None):
        """L of the bed flux (13)/(25), by ``options.interface_L`` (fast-flow state nu, T, du).

        ``L_fast``: Eq. (7) at that state, when already evaluated.
        """
        return boundary.interface_correlation_length(nu, T, du, self.material, self.options, L_fast)

    def energy_flux(self, p, T, L, slope=None):
        """The flux Q (positive toward +y) the bed draws at the interface: (13)/(25) by the normal.

        With ``bed_energy = "kinetic"`` it is -k T' of the kinetic bed, with
        ``slope`` = w'/w of w = T^1/2 at the interface (None: 1/l, uniform
        pressure); L is then unused.
        """
        return -self.normal * boundary.bed_energy_flux(p, T, L, self.material, self.options,
                                                       slope)

    def velocity(self, S, T_E, shape):
        """Bed velocity C S T_E^1/2 shape, Eqs. (18)/(28); (19)/(29) with the shape at y_E."""
        return bed_velocity(S, T_E, shape, self.material)

    @staticmethod
    def conductivity(Q_E, T_E, lam):
        """The uniform bed conductivity that draws Q_E from a bed decaying over lambda."""
        return boundary.bed_conductivity_for_flux(Q_E, T_E, lam)


class FreeSurface(Boundary):
    """The free surface of a layer at y = ``position`` (outward normal +1): p = s = 0, Q = 0.

    No stress and no energy cross it: the momentum flux and the energy flux
    vanish there, and so does the pressure (where the solved pressure of the
    normal balance starts). With the dense-limit closures nu -> 0 there at a
    finite temperature, and so do the viscosity and the conductivity, which
    both scale with p.
    """

    kind = "free surface"
    #: p, s and Q at the surface.
    pressure = 0.0
    shear_stress = 0.0
    flux = 0.0
    #: nu there: p = 2 (1 + e) nu^2 g0 T = 0 at a finite T.
    volume_fraction = 0.0

    def __init__(self, position: float, material: Material, options: ModelOptions | None = None):
        super().__init__(1, material, options)
        self.position = float(position)

    def energy_flux(self, *_args) -> float:
        """The energy flux Q at the surface: 0."""
        return self.flux

    def velocity_for(self, u, u_B=0.0):
        """The velocity of the surface: that of the grains there (nothing slips at it)."""
        return u

    def __repr__(self) -> str:
        return f"{type(self).__name__}(position={self.position:g})"


def has_free_surface(scene) -> bool:
    """Whether the scene's top is a free surface (the incline's layout)."""
    return isinstance(scene.top, FreeSurface)


#: Model options each method solves besides the printed equations' values, by
#: option name; a method not listed solves every value.
METHOD_OPTIONS = {
    "sharp": {"shear_rate": ("planar",), "pressure": ("uniform",), "bed_energy": ("paper",)},
    # the centrifugal pressure is an algebraic unknown without mass: no eigenproblem yet
    "fv": {"pressure": ("uniform",)},
}


#: Methods that solve a layer with a free surface above a rigid bumpy base (the incline).
FREE_SURFACE_METHODS = ("bvp", "transient")


def check_layout(scene, method: str) -> None:
    """Raise a ValueError unless the scene has the layout the solvers handle.

    Every method solves a gap with a bumpy wall at y = h (normal +1) that
    drives the grains, the erodible bed below the fast flow and a fixed bumpy
    wall at y = 0, with the model options of :data:`METHOD_OPTIONS`. The
    steady methods (:data:`FREE_SURFACE_METHODS`) also solve a layer with a
    free surface at y = h above a fixed bumpy base at y = 0 and no bed.
    """
    if has_free_surface(scene):
        if method not in FREE_SURFACE_METHODS:
            raise ValueError(f"method {method!r} does not solve the {scene.kind} scene (a free "
                             f"surface above a rigid base): the methods "
                             f"{', '.join(map(repr, FREE_SURFACE_METHODS))} solve it")
        top, bottom = scene.top, scene.bottom
        problems = []
        if top.position != scene.h:
            problems.append(f"top = {top!r} (needs the free surface at y = h)")
        if not (isinstance(bottom, FixedBumpyWall) and bottom.position == 0.0):
            problems.append(f"bottom = {bottom!r} (needs a fixed bumpy wall at y = 0)")
        if scene.interface is not None:
            problems.append(f"interface = {scene.interface!r} (a free-surface layer has no bed)")
        if problems:
            raise ValueError(f"method {method!r} cannot solve this scene: " + "; ".join(problems))
        return
    for name, allowed in METHOD_OPTIONS.get(method, {}).items():
        value = getattr(scene.options, name)
        if value not in allowed:
            others = [m for m, table in METHOD_OPTIONS.items()
                      if m != method and value in table.get(name, (value,))]
            raise ValueError(f"method {method!r} does not solve the option {name} = {value!r} "
                             f"(it solves {', '.join(map(repr, allowed))}); the steady solvers "
                             "('bvp', 'transient') solve every option"
                             + (f", and so does method {others[0]!r}" if others else ""))
    problems = []
    top, bottom, interface = scene.top, scene.bottom, scene.interface
    if not (isinstance(top, BumpyWall) and top.normal == 1 and top.position == scene.h):
        problems.append(f"top = {top!r} (needs a bumpy wall at y = h)")
    if not (isinstance(bottom, FixedBumpyWall) and bottom.position == 0.0):
        problems.append(f"bottom = {bottom!r} (needs a fixed bumpy wall at y = 0)")
    if not (isinstance(interface, ErodibleBed) and interface.normal == -1):
        problems.append(f"interface = {interface!r} (needs an erodible bed below the fast flow)")
    if problems:
        raise ValueError(f"method {method!r} cannot solve this scene: " + "; ".join(problems))
