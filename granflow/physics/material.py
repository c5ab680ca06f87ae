"""Material parameters and the model options of the extended kinetic theory.

A :class:`Material` holds the grain properties of the paper (e, eps, nu_c, nu_E,
psi) and Richman's wall constant B. :class:`ModelOptions` names the choices that
the printed paper leaves open (see the reading notes of the paper); every option
has the printed equations as its default, and any alternative is opt-in.

The paper's two parameter sets are :data:`PLANAR_PAPER` (section 2.3) and
:data:`ANNULAR_PAPER` (section 3.3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from .coefficients import EPS_RULES, PSI_SINGULAR, effective_restitution, wall_slip_coefficient
from .radial import G0_MODELS, G0_NAMES

__all__ = [
    "Material",
    "ModelOptions",
    "PLANAR_PAPER",
    "ANNULAR_PAPER",
    "B_RICHMAN_LIKELY",
    "B_RICHMAN_PRINTED",
    "CITATION",
    "check_range",
    "format_range",
    "Range",
    "MATERIAL_RANGES",
    "PSI_SINGULAR",
    "PSI_SINGULAR_BAND",
    "G0_NAMES",
    "EPS_RULE_NAMES",
    "EPS_DEFAULT",
    "MU_RANGE",
]

CITATION = (
    "'Dense, Inhomogeneous, Granular Shearing' (extended kinetic theory of "
    "planar and annular shearing); parameter sets of its sections 2.3 and 3.3."
)

#: Richman's constant as printed after Eq. (11): 12*pi/sqrt(2) (about 26.7).
B_RICHMAN_PRINTED = 12.0 * math.pi / math.sqrt(2.0)
#: The likely intended value pi/(12*sqrt(2)) (about 0.185); granflow's default.
B_RICHMAN_LIKELY = math.pi / (12.0 * math.sqrt(2.0))

#: Half-width of the excluded band of psi around the singularity of Eq. (11).
PSI_SINGULAR_BAND = 0.02


def format_range(low: float, high: float, low_open: bool = True, high_open: bool = True) -> str:
    """An interval as the messages and the help texts write it, e.g. ``(0, 1]``."""
    lb = "(" if low_open else "["
    rb = ")" if high_open else "]"
    return f"{lb}{low:g}, {high:g}{rb}"


def check_range(name: str, value: float, low: float, high: float,
                low_open: bool = True, high_open: bool = True) -> float:
    """Return ``float(value)`` or raise a ValueError naming the parameter.

    Parameters
    ----------
    name : str
        Parameter name as the user wrote it (used in the message).
    value : float
        The value to check; NaN, inf and booleans are rejected.
    low, high : float
        Allowed range.
    low_open, high_open : bool
        Whether each end is excluded.
    """
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    ok = math.isfinite(v)
    if ok:
        ok = (v > low if low_open else v >= low) and (v < high if high_open else v <= high)
    if not ok:
        raise ValueError(
            f"{name} = {value!r} is out of range: allowed {format_range(low, high, low_open, high_open)}"
        )
    return v


class Range(NamedTuple):
    """An allowed interval of a parameter (ends excluded unless said otherwise)."""

    low: float
    high: float
    low_open: bool = True
    high_open: bool = True

    def check(self, name: str, value) -> float:
        """``float(value)``, or a ValueError naming ``name`` and this range."""
        return check_range(name, value, self.low, self.high, self.low_open, self.high_open)

    def __str__(self) -> str:
        return format_range(self.low, self.high, self.low_open, self.high_open)


#: eps when neither it nor a friction rule is given: the paper's planar set (section 2.3).
EPS_DEFAULT = 0.7


class _Unset:
    """The default of Material.eps: 0.7, or the value of the material's eps_rule."""

    def __repr__(self) -> str:
        return f"<{EPS_DEFAULT:g}, or from eps_rule>"


_EPS_UNSET = _Unset()
#: Ways of setting eps: given outright (the paper), or from e and mu by a rule of EPS_RULES.
EPS_RULE_NAMES = ("given",) + tuple(EPS_RULES)

#: Allowed values of the material parameters. nu_E must also stay below nu_c
#: (checked against the material's own nu_c), and psi away from PSI_SINGULAR.
MATERIAL_RANGES = {
    "e": Range(0.0, 1.0),
    "eps": Range(0.0, 1.0),
    "nu_c": Range(0.49, 0.64),
    "nu_E": Range(0.49, 0.64),
    "psi": Range(0.0, math.pi / 2.0, high_open=False),
    "B": Range(0.0, 1e6),
}
#: Allowed friction coefficient mu of a rule for eps (the eps it gives must lie in (0, 1)).
MU_RANGE = Range(0.0, math.inf, low_open=False)


@dataclass(frozen=True)
class ModelOptions:
    """Choices left open by the printed paper.

    Parameters
    ----------
    correlation_length : {"printed", "floor"}
        ``"printed"`` evaluates Eq. (7) as printed for every nu, so the bracket
        falls below 1 for nu < 0.49; ``"floor"`` applies L >= 1 (one diameter).
    interface_L : {"fast", "bed"}
        Which correlation length L_{h-delta} enters the erodible-bed flux
        (13)/(25). ``"fast"`` (default, the literal reading: "evaluated at
        y = h - delta", like L_h at the wall) uses Eq. (7) with the fast-flow
        shear rate at the interface; ``"bed"`` uses L of Eq. (16), the value
        that sets the decay length lambda of Eq. (15) from which (13) is derived.
        Only with ``bed_energy="paper"``: the kinetic bed's flux has no such L.
    bed_flux : {"paper", "continuous"}
        ``"paper"``: the bed draws the flux (13)/(25), i.e. its conductivity is
        2 M p / (pi^1/2 T^1/2), (1 + e) times the fast-flow conductivity (5)
        at nu_E. ``"continuous"``: the bed conductivity equals (5) at nu_E, so
        the flux into the bed is (13)/(25) divided by (1 + e). Only with
        ``bed_energy="paper"``: the kinetic bed is continuous by construction.
    shear_rate : {"planar", "curvilinear"}
        ``"planar"``: the shear rate is u' in both scenes, as printed.
        ``"curvilinear"``: in the annular scene the shear rate is the magnitude
        of r d(u/r)/dr, u' + u/r, in the fast flow (viscosity, production,
        L of (7)) and in the bed's stress ratio (26), and the fluctuation
        energy balance takes the cylindrical divergence (1/r) d(rQ)/dr in the
        fast flow. The bed's temperature keeps (15)/(17) (or the kinetic
        bed's planar form). In a planar gap (r infinite) it is the printed model.
    pressure : {"uniform", "centrifugal"}
        ``"uniform"``: p = 1 in the annular scene (section 3), as printed.
        ``"centrifugal"``: the radial momentum balance dp/dy = -nu u^2/r holds,
        with the pressure scale P the confining pressure at the outer cylinder
        (p(0) = 1), in the fast flow and in the bed; the wall conditions (11)-(12)
        and the bed flux (25) take the local pressure. No effect in a planar gap.
    bed_energy : {"paper", "kinetic"}
        ``"paper"``: the bed temperature of (15)-(17) and the interface flux
        (13)/(25), as printed. ``"kinetic"``: the bed has the fast flow's
        conductivity (5) and dissipation (6) with L of (16), at the local
        pressure and without production; then (p w')' = p w / l^2 for
        w = T^1/2, l^2 = 2 M L / (3 (1 - eps^2)), and the interface flux is -k T'.
    correlation_prefactor : {"4J", "2J"}
        The prefactor of Eq. (7): [4J/(15(1-eps^2))]^1/2 as printed, or
        [2J/(15(1-eps^2))]^1/2, with which (7) reduces to its bracket in simple
        shearing (what (16) calls L there).
    frame : {"isochoric", "dilatant"}
        The time-dependent frame (the paper writes steady equations only; a
        frame changes time derivatives only, never a steady state).
        ``"isochoric"``: nu slaved to (p, T) by Eq. (2), no normal velocity
        (granflow's frame since its first stability results). ``"dilatant"``:
        mass-conserving, with the normal velocity w of the grains from
        nu_t + r^-1 (r nu w)_y = 0 (zero at the moving wall), its advection in
        the momentum and energy balances and the compression work
        -p r^-1 (r w)_y; the moving wall holds its position under the fixed
        load (p = 1 there) and the fixed wall follows the conserved mass.
        Used by the physical-time mode of the transient method and by both
        stability methods (:mod:`granflow.physics.dilatancy`).
    bed_response : {"instantaneous", "frozen"}
        How the paper's bed conductivity kappa_b = -Q_E lambda / T_E (from the
        interface flux (13)/(25)) responds in time. ``"instantaneous"``: it is
        re-evaluated from the interface state at every instant.
        ``"frozen"``: it is held at its value in the state being perturbed
        (the steady state analysed, or the initial state of a physical-time
        run). With ``bed_energy="kinetic"`` the bed's conductivity (5) is
        local and this option has no effect (the scene's ``describe()`` says so).
    """

    correlation_length: str = "printed"
    interface_L: str = "fast"
    bed_flux: str = "paper"
    shear_rate: str = "planar"
    pressure: str = "uniform"
    bed_energy: str = "paper"
    correlation_prefactor: str = "4J"
    frame: str = "isochoric"
    bed_response: str = "instantaneous"

    _ALLOWED = {
        "correlation_length": ("printed", "floor"),
        "interface_L": ("fast", "bed"),
        "bed_flux": ("paper", "continuous"),
        "shear_rate": ("planar", "curvilinear"),
        "pressure": ("uniform", "centrifugal"),
        "bed_energy": ("paper", "kinetic"),
        "correlation_prefactor": ("4J", "2J"),
        "frame": ("isochoric", "dilatant"),
        "bed_response": ("instantaneous", "frozen"),
    }
    #: The options that change only the time-dependent model (never a steady state).
    TIME_DEPENDENT = ("frame", "bed_response")

    def __post_init__(self) -> None:
        for name, allowed in self._ALLOWED.items():
            value = getattr(self, name)
            if value not in allowed:
                raise ValueError(
                    f"option {name} = {value!r} is not allowed: choose one of "
                    + ", ".join(repr(a) for a in allowed)
                )
        if self.bed_energy == "kinetic":
            for name in ("interface_L", "bed_flux"):
                value = getattr(self, name)
                if value != self._ALLOWED[name][0]:
                    raise ValueError(
                        f"option {name} = {value!r} applies to bed_energy = 'paper' only: the "
                        "kinetic bed draws -k T' with the conductivity (5), continuous at nu_E "
                        f"and without an interface L; leave {name} at {self._ALLOWED[name][0]!r}")
        if self.frame == "dilatant" and self.pressure == "centrifugal":
            raise ValueError(
                "option frame = 'dilatant' needs a pressure known in advance at each height "
                "below the moving wall; with pressure = 'centrifugal' the pressure is part of the "
                "solution and would move with the grains (not implemented): use "
                "pressure = 'uniform' or frame = 'isochoric'")

    @property
    def bed_is_local(self) -> bool:
        """Whether the bed's conductivity is local (the kinetic bed): then ``bed_response`` has no effect."""
        return self.bed_energy == "kinetic"


@dataclass(frozen=True)
class Material:
    """Grain and wall properties (dimensionless, as in the paper).

    Parameters
    ----------
    e : float
        Coefficient of normal restitution, in (0, 1). The dense-limit g0 of the
        paper holds for e < 0.95; values up to 0.99 are accepted.
    eps : float
        Effective coefficient of restitution (friction included), in (0, 1),
        given outright as in the paper (default 0.7, the planar set), or left
        out when ``eps_rule`` derives it from ``e`` and ``mu`` (see
        :meth:`from_friction`).
    nu_c : float
        Critical volume fraction, in (0.49, 0.64).
    nu_E : float
        Volume fraction at the fast-flow/bed interface, in (0.49, nu_c).
    psi : float
        Bumpiness of the walls in radians, in (0, pi/2], away from the
        singularity of Eq. (11) near 1.096 rad.
    B : float
        Richman's constant of Eq. (11), > 0 (default pi/(12 sqrt 2)).
    name : str
        A label.
    g0 : str
        The radial distribution function at contact (:data:`G0_NAMES`,
        :mod:`granflow.physics.radial`): ``"paper"`` (default), 2/(nu_c - nu),
        section 2.1; ``"carnahan-starling"``, (2 - nu)/(2 (1 - nu)^3), Carnahan &
        Starling, J. Chem. Phys. 51, 635 (1969); ``"torquato"``, Carnahan-Starling
        below nu_f = 0.49 and CS(nu_f) (nu_c - nu_f)/(nu_c - nu) above, Torquato,
        Phys. Rev. E 51, 3170 (1995); ``"chialvo-sundaresan"``, (2 - nu)/(2 (1 - nu)^3)
        + 0.58 nu^2/(nu_c - nu)^(3/2), Chialvo & Sundaresan, Phys. Fluids 25,
        070603 (2013).
    mu : float or None
        Coefficient of friction of the grains, in [0, inf), for ``eps_rule``.
    eps_rule : str
        ``"given"`` (default: eps as passed) or a rule of
        :data:`granflow.physics.coefficients.EPS_RULES`:
        ``"chialvo-sundaresan"``, eps = e - (3/2) mu exp(-3 mu) (Chialvo &
        Sundaresan 2013). :meth:`citations` names the source of g0 and eps.
    """

    e: float = 0.9
    eps: float = _EPS_UNSET  # type: ignore[assignment]
    nu_c: float = 0.587
    nu_E: float = 0.58
    psi: float = math.pi / 6.0
    B: float = B_RICHMAN_LIKELY
    name: str = field(default="custom", compare=False)
    g0: str = "paper"
    mu: float | None = None
    eps_rule: str = "given"

    def __post_init__(self) -> None:
        if not isinstance(self.g0, str) or self.g0 not in G0_MODELS:
            raise ValueError(f"g0 = {self.g0!r} is not allowed: choose one of "
                             + ", ".join(repr(n) for n in G0_NAMES))
        object.__setattr__(self, "eps", self._eps())
        checked = {}
        for name, allowed in MATERIAL_RANGES.items():
            if name == "nu_E":             # below the critical fraction of this material
                allowed = allowed._replace(high=checked["nu_c"])
            checked[name] = allowed.check(name, getattr(self, name))
        for name, value in checked.items():   # store floats, whatever was passed
            object.__setattr__(self, name, value)
        if abs(self.psi - PSI_SINGULAR) < PSI_SINGULAR_BAND:
            raise ValueError(
                f"psi = {self.psi!r} is too close to {PSI_SINGULAR:.4f} rad, where the "
                "wall slip (11) is singular: allowed (0, pi/2] outside "
                f"({PSI_SINGULAR - PSI_SINGULAR_BAND:.3f}, {PSI_SINGULAR + PSI_SINGULAR_BAND:.3f})"
            )
        c = wall_slip_coefficient(self.e, self.psi, self.B)
        if not c > 0:
            raise ValueError(
                f"psi = {self.psi!r} gives a non-positive wall-slip coefficient of Eq. (11) "
                f"({c:.3g}) for e = {self.e:g}, B = {self.B:g}: allowed psi in (0, pi/2] where "
                "it is positive (for the paper's sets, outside about 1.11 to 1.27 rad)")

    def _eps(self):
        """eps as given, or from e and mu by the rule (checked against a given eps)."""
        rule = self.eps_rule
        if not isinstance(rule, str) or rule not in EPS_RULE_NAMES:
            raise ValueError(f"eps_rule = {rule!r} is not allowed: choose one of "
                             + ", ".join(repr(r) for r in EPS_RULE_NAMES))
        if rule == "given":
            if self.mu is not None:
                raise ValueError(f"mu = {self.mu!r} is used only by a rule for eps: pass "
                                 f"eps_rule = one of {', '.join(map(repr, EPS_RULES))} "
                                 "(or Material.from_friction), or leave mu = None")
            return EPS_DEFAULT if self.eps is _EPS_UNSET else self.eps
        if self.mu is None:
            raise ValueError(f"eps_rule = {rule!r} needs the friction coefficient mu, in {MU_RANGE}")
        e = MATERIAL_RANGES["e"].check("e", self.e)
        mu = MU_RANGE.check("mu", self.mu)
        object.__setattr__(self, "mu", mu)
        value = float(effective_restitution(e, mu, rule))
        if self.eps is not _EPS_UNSET:
            given = MATERIAL_RANGES["eps"].check("eps", self.eps)
            if abs(given - value) > 1e-12 * abs(value):
                raise ValueError(f"eps = {self.eps!r} contradicts eps_rule = {rule!r}, which gives "
                                 f"eps = {value:.12g} for e = {e:g}, mu = {mu:g}: give eps or "
                                 "(mu, eps_rule), not both")
        if not 0.0 < value < 1.0:
            raise ValueError(f"mu = {mu:g} gives {EPS_RULES[rule][0]} = {value:.6g} for "
                             f"e = {e:g} (eps_rule = {rule!r}), out of range: eps must lie in "
                             f"{MATERIAL_RANGES['eps']}")
        return value

    @classmethod
    def from_friction(cls, *, e: float, mu: float, rule: str = "chialvo-sundaresan",
                      **kwargs) -> Material:
        """The material whose eps follows from e and the friction coefficient mu by ``rule``.

        ``"chialvo-sundaresan"`` (the only rule so far): eps = e - (3/2) mu exp(-3 mu),
        S. Chialvo and S. Sundaresan (2013), Phys. Fluids 25, 070603. For the
        paper's e = 0.9 and mu = 0.5 it gives eps = 0.7327 (the paper takes 0.7).
        ``kwargs`` are the other fields (nu_c, nu_E, psi, B, name, g0).
        """
        if "eps" in kwargs:
            raise ValueError("from_friction derives eps from e and mu: do not pass eps")
        return cls(e=e, mu=mu, eps_rule=rule, **kwargs)

    def citations(self) -> dict:
        """Where g0 and eps come from: the formula and the source of each."""
        model = G0_MODELS[self.g0]
        if self.eps_rule == "given":
            eps = ("given outright, as in the paper (section 2.1: an effective coefficient of "
                   "restitution that incorporates rolling and sliding, its ref. [18])")
        else:
            formula, source = EPS_RULES[self.eps_rule]
            eps = f"{formula} with mu = {self.mu:g}: {source}"
        return dict(g0=f"{model.formula}: {model.citation}", eps=eps)

    def replace(self, **changes) -> Material:
        """Return a copy with some fields changed (validated again).

        Under a rule for eps, eps follows the new e and mu; switching the rule
        off (``eps_rule="given"``) keeps the last eps and drops mu.
        """
        rule = changes.get("eps_rule", self.eps_rule)
        if rule != "given":
            changes.setdefault("eps", _EPS_UNSET)
        elif self.eps_rule != "given":
            changes.setdefault("mu", None)
        return replace(self, **changes)


#: Planar set of section 2.3 (e = 0.9, eps = 0.7, nu_c = 0.587, nu_E = 0.58, psi = pi/6).
PLANAR_PAPER = Material(e=0.9, eps=0.7, nu_c=0.587, nu_E=0.58, psi=math.pi / 6.0,
                       name="paper, planar set (sec. 2.3)")
#: Annular set of section 3.3 (e = 0.7, eps = 0.5, nu_c = 0.587, nu_E = 0.58, psi = pi/6).
ANNULAR_PAPER = Material(e=0.7, eps=0.5, nu_c=0.587, nu_E=0.58, psi=math.pi / 6.0,
                        name="paper, annular set (sec. 3.3)")
