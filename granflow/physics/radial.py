"""Radial distribution functions at contact g0(nu), and the normal balance (2) solved for nu.

The paper takes g0 = 2/(nu_c - nu), "the dense limit of a fit to the results of
numerical simulations of simple shearing" (section 2.1). The material chooses a
radial distribution function by name (``Material(g0=NAME)``, :data:`G0_MODELS`):

``"paper"``
    2/(nu_c - nu): the paper, section 2.1 (for e < 0.95).
``"carnahan-starling"``
    (2 - nu)/(2 (1 - nu)^3): the contact value of the equation of state of
    Carnahan & Starling (1969), Z = (1 + nu + nu^2 - nu^3)/(1 - nu)^3 = 1 + 4 nu g0.
    It does not diverge at nu_c (only at nu = 1): see "Jamming" below.
``"torquato"``
    Torquato (1995): Carnahan-Starling below the freezing fraction nu_f = 0.49,
    CS(nu_f) (nu_c - nu_f)/(nu_c - nu) above it, with the material's nu_c.
``"chialvo-sundaresan"``
    Chialvo & Sundaresan (2013): (2 - nu)/(2 (1 - nu)^3) + 0.58 nu^2/(nu_c - nu)^{3/2}.

The citations are in :data:`G0_MODELS` (``.citation``) and in the guide's page on
closures. Each model states g0, dg0/dnu, nu^2 g0 and (nu^2 g0)_nu of Eq. (8), and
solves nu^2 g0(nu) = X (the normal balance (2), X = p/(2(1+e)T)) for nu.

Accuracy near the divergence
----------------------------
Deep in a bed X grows by many decades and nu approaches nu_c to within
round-off. Every function takes the distance to nu_c as ``dnu`` when the
caller knows it better than nu, and the inversions return nu and nu_c - nu
both to full relative accuracy (:mod:`granflow.physics.normal_balance`): in
closed form for the paper's g0 and Torquato's dense branch (the root of a
quadratic), and otherwise by a bracketed Newton iteration. nu^2 g0 is strictly
increasing on [0, nu_c) for every model here (the tests check it), so the
root is unique.

Jamming
-------
Under a g0 that diverges at nu_c, nu stays below nu_c however cold the grains
(the bed approaches nu_c as T -> 0 at fixed p, which is what the bed of
Eqs. (15)-(17), with L of (16) at nu_c, assumes). The Carnahan-Starling g0
stays finite there: nu^2 g0(nu) = X has a root below nu_c only for
X < X_c = nu_c^2 CS(nu_c) (at the paper's nu_c = 0.587, X_c = 3.456 against
X_E = 3.224 at nu_E = 0.58: T falls below T_c = 0.933 T_E a small fraction of
a decay length into the bed). Colder states would need nu > nu_c, beyond the
critical fraction and, past 0.64, where the bracket of (7) diverges. granflow
takes such states as jammed at nu_c: nu = nu_c, the collisional pressure
2(1+e) nu_c^2 CS(nu_c) T carrying only part of p and the enduring contacts of
section 2.2 the rest. The bed's T and u, Eqs. (14)-(20) and (26)-(29), do not
involve g0 and are unchanged; nu (the profiles, the centrifugal bed's
pressure gradient, L of (7) at a wall that the bed reaches) follows g0 up to
nu_c and is nu_c below. So for every model 0 < nu <= nu_c, nu_E < nu_c is
below the jamming point, and the range of (7) is respected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .normal_balance import dense_root_log, solve_logit, solve_scalar

__all__ = ["G0_MODELS", "G0_NAMES", "NU_FREEZING", "CS_ALPHA", "RadialModel", "model_of",
           "carnahan_starling", "carnahan_starling_derivative"]

#: Freezing fraction of Torquato's g0: the switch from Carnahan-Starling to the dense form.
NU_FREEZING = 0.49
#: Coefficient of the divergent term of the Chialvo-Sundaresan g0.
CS_ALPHA = 0.58


def carnahan_starling(nu):
    """(2 - nu)/(2 (1 - nu)^3), the Carnahan-Starling contact value."""
    return (2.0 - nu) / (2.0 * (1.0 - nu) ** 3)


def carnahan_starling_derivative(nu):
    """d/dnu of :func:`carnahan_starling`: (5 - 2 nu)/(2 (1 - nu)^4)."""
    return (5.0 - 2.0 * nu) / (2.0 * (1.0 - nu) ** 4)


def _gap(nu, nu_c, dnu):
    return (nu_c - nu) if dnu is None else dnu


# -- the four models: g0, dg0/dnu, nu^2 g0, (nu^2 g0)_nu, given nu and dnu = nu_c - nu ----------

def _paper(nu, nu_c, dnu):
    d = _gap(nu, nu_c, dnu)
    return 2.0 / d


def _paper_d(nu, nu_c, dnu):
    d = _gap(nu, nu_c, dnu)
    return 2.0 / d ** 2


def _paper_n2g(nu, nu_c, dnu):
    d = _gap(nu, nu_c, dnu)
    return 2.0 * nu ** 2 / d


def _paper_dn2g(nu, nu_c, dnu):
    d = _gap(nu, nu_c, dnu)
    return 2.0 * nu * (nu_c + d) / d ** 2


def _cs(nu, nu_c, dnu):
    return carnahan_starling(nu)


def _cs_d(nu, nu_c, dnu):
    return carnahan_starling_derivative(nu)


def _cs_n2g(nu, nu_c, dnu):
    return nu ** 2 * carnahan_starling(nu)


def _cs_dn2g(nu, nu_c, dnu):
    # 2 nu g0 + nu^2 g0' = nu (4 - nu) / (2 (1 - nu)^4)
    return nu * (4.0 - nu) / (2.0 * (1.0 - nu) ** 4)


def _torquato_constant(nu_c):
    """C of Torquato's dense branch g0 = C/(nu_c - nu): CS(nu_f) (nu_c - nu_f)."""
    return carnahan_starling(NU_FREEZING) * (nu_c - NU_FREEZING)


def _torquato(nu, nu_c, dnu):
    d = _gap(nu, nu_c, dnu)
    with np.errstate(divide="ignore"):
        return np.where(nu < NU_FREEZING, carnahan_starling(nu), _torquato_constant(nu_c) / d)


def _torquato_d(nu, nu_c, dnu):
    d = _gap(nu, nu_c, dnu)
    with np.errstate(divide="ignore"):
        return np.where(nu < NU_FREEZING, carnahan_starling_derivative(nu),
                        _torquato_constant(nu_c) / d ** 2)


def _torquato_n2g(nu, nu_c, dnu):
    return nu ** 2 * _torquato(nu, nu_c, dnu)


def _torquato_dn2g(nu, nu_c, dnu):
    d = _gap(nu, nu_c, dnu)
    with np.errstate(divide="ignore"):
        return np.where(nu < NU_FREEZING, _cs_dn2g(nu, nu_c, None),
                        _torquato_constant(nu_c) * nu * (nu_c + d) / d ** 2)


def _chialvo(nu, nu_c, dnu):
    d = _gap(nu, nu_c, dnu)
    return carnahan_starling(nu) + CS_ALPHA * nu ** 2 / d ** 1.5


def _chialvo_d(nu, nu_c, dnu):
    d = _gap(nu, nu_c, dnu)
    return (carnahan_starling_derivative(nu)
            + CS_ALPHA * (2.0 * nu / d ** 1.5 + 1.5 * nu ** 2 / d ** 2.5))


def _chialvo_n2g(nu, nu_c, dnu):
    return nu ** 2 * _chialvo(nu, nu_c, dnu)


def _chialvo_dn2g(nu, nu_c, dnu):
    return 2.0 * nu * _chialvo(nu, nu_c, dnu) + nu ** 2 * _chialvo_d(nu, nu_c, dnu)


# -- inversions: nu^2 g0(nu) = X, given ln X -----------------------------------------------------

def _cs_residual(nu, s, ln_nu, ln_s, nu_c, xp=np):
    """ln(nu^2 g0) and its derivative in w = ln(nu/s) for Carnahan-Starling (top = 1, s = 1 - nu).

    The log form of :func:`carnahan_starling` times nu^2 that the inversion needs
    (tests check the two against each other); ``xp`` is NumPy or ``normal_balance.Math``.
    """
    F = 2.0 * ln_nu + xp.log1p(s) - math.log(2.0) - 3.0 * ln_s
    return F, 2.0 * s + nu * (5.0 - 2.0 * nu) / (1.0 + s)


def _chialvo_residual(nu, d, ln_nu, ln_d, nu_c, xp=np):
    """ln(nu^2 g0) and its derivative in w = ln(nu/d), Chialvo-Sundaresan (top = nu_c, d = nu_c - nu).

    The log form of the Chialvo-Sundaresan g0 times nu^2 (the tests check it against it).
    """
    ln_cs = xp.log(2.0 - nu) - math.log(2.0) - 3.0 * xp.log1p(-nu)
    ln_div = math.log(CS_ALPHA) + 2.0 * ln_nu - 1.5 * ln_d
    F = 2.0 * ln_nu + xp.logaddexp(ln_cs, ln_div)
    rho = 0.5 * (1.0 + xp.tanh(0.5 * (ln_div - ln_cs)))     # share of the divergent term in g0
    d_dlog = ((1.0 - rho) * d * (5.0 - 2.0 * nu) / ((2.0 - nu) * (1.0 - nu))
              + rho * (2.0 * d / nu + 1.5))                  # d g0'/g0
    return F, 2.0 * d / nu_c + (nu / nu_c) * d_dlog


def _cs_invert(log_X, nu_c):
    """Carnahan-Starling: the root below nu_c, or nu_c itself (jammed) where none is.

    nu^2 g0 = X has a root below nu_c only for X < nu_c^2 CS(nu_c); colder
    states (larger X) are jammed at nu_c, where the collisional pressure
    2(1+e) nu_c^2 CS(nu_c) T carries only part of p (module docstring).
    """
    log_Xc = math.log(nu_c ** 2 * carnahan_starling(nu_c))
    if np.ndim(log_X) == 0:
        if log_X >= log_Xc:
            return np.float64(nu_c), np.float64(0.0), np.float64(-np.inf)
        nu = min(solve_scalar(log_X, 1.0, _cs_residual, -math.log(2.0), 3.0, nu_c)[0], nu_c)
        dnu = nu_c - nu
        return np.float64(nu), np.float64(dnu), np.float64(math.log(dnu) if dnu > 0 else -np.inf)
    log_X = np.asarray(log_X, dtype=float)
    jammed = log_X >= log_Xc
    nu, s, _ = solve_logit(np.where(jammed, log_Xc, log_X), 1.0, _cs_residual,
                           -math.log(2.0), 3.0, nu_c)
    nu = np.where(jammed, nu_c, np.minimum(nu, nu_c))
    dnu = nu_c - nu
    with np.errstate(divide="ignore"):
        return nu, dnu, np.log(dnu)


def _chialvo_invert(log_X, nu_c):
    args = (nu_c, _chialvo_residual, math.log(CS_ALPHA * nu_c ** 4), 1.5, nu_c)
    if np.ndim(log_X) == 0:
        return tuple(np.float64(v) for v in solve_scalar(log_X, *args))
    return solve_logit(log_X, *args)


def _paper_invert(log_X, nu_c):
    return dense_root_log(log_X - math.log(2.0), nu_c)


def _torquato_invert(log_X, nu_c):
    C = _torquato_constant(nu_c)
    log_Xf = math.log(NU_FREEZING ** 2 * carnahan_starling(NU_FREEZING))
    if np.ndim(log_X) == 0 and log_X < log_Xf:
        return _cs_invert(log_X, nu_c)
    nu_d, dnu_d, log_d = dense_root_log(log_X - math.log(C), nu_c)
    dilute = log_X < log_Xf
    if not np.any(dilute):
        return nu_d, dnu_d, log_d
    nu_s, dnu_s, log_s = _cs_invert(np.where(dilute, log_X, log_Xf), nu_c)
    return (np.where(dilute, nu_s, nu_d), np.where(dilute, dnu_s, dnu_d),
            np.where(dilute, log_s, log_d))


@dataclass(frozen=True)
class RadialModel:
    """A radial distribution function at contact: its formulas, its source, its inversion.

    Attributes
    ----------
    name : str
        The name ``Material(g0=...)`` takes.
    formula : str
        g0 as the source writes it (with nu for the volume fraction).
    citation : str
        Where it comes from.
    diverges : bool
        Whether g0 diverges at nu_c (then nu stays below nu_c however cold the
        grains); Carnahan-Starling diverges only at nu = 1, and granflow jams
        it at nu_c (module docstring).
    g0, dg0, n2g, dn2g : callable
        ``f(nu, nu_c, dnu)``: g0, dg0/dnu, nu^2 g0 and (nu^2 g0)_nu, with
        dnu = nu_c - nu when known better than nu (else None).
    invert : callable
        ``invert(ln X, nu_c)``: (nu, nu_c - nu, ln(nu_c - nu)) with nu^2 g0(nu) = X.
    """

    name: str
    formula: str
    citation: str
    diverges: bool
    g0: object
    dg0: object
    n2g: object
    dn2g: object
    invert: object

    def jamming_ratio(self, nu_c: float, nu_E: float) -> float:
        """T_c / T_E: below T_c (at the pressure of T_E) nu is jammed at nu_c; 0 if it never is."""
        if self.diverges:
            return 0.0
        return float(self.n2g(nu_E, nu_c, None) / self.n2g(nu_c, nu_c, None))


#: The radial distribution functions by name (``Material(g0=NAME)``); "paper" is the default.
G0_MODELS = {m.name: m for m in (
    RadialModel("paper", "g0 = 2/(nu_c - nu)",
                "the paper, section 2.1 (Eq. (2) ff.): the dense limit of a fit to numerical "
                "simulations of simple shearing, for e < 0.95", True,
                _paper, _paper_d, _paper_n2g, _paper_dn2g, _paper_invert),
    RadialModel("carnahan-starling", "g0 = (2 - nu)/(2 (1 - nu)^3)",
                "N. F. Carnahan and K. E. Starling (1969), Equation of state for nonattracting "
                "rigid spheres, J. Chem. Phys. 51, 635-636: the contact value of their "
                "Z = (1 + nu + nu^2 - nu^3)/(1 - nu)^3 = 1 + 4 nu g0; it does not diverge at "
                "nu_c, and granflow jams nu at nu_c where (2) would need more", False,
                _cs, _cs_d, _cs_n2g, _cs_dn2g, _cs_invert),
    RadialModel("torquato",
                "g0 = (2 - nu)/(2 (1 - nu)^3) for nu < nu_f; "
                "(2 - nu_f)/(2 (1 - nu_f)^3) (nu_c - nu_f)/(nu_c - nu) for nu_f <= nu < nu_c, "
                "nu_f = 0.49",
                "S. Torquato (1995), Nearest-neighbor statistics for packings of hard spheres "
                "and disks, Phys. Rev. E 51, 3170-3182 (with the material's nu_c in place of "
                "random close packing)", True,
                _torquato, _torquato_d, _torquato_n2g, _torquato_dn2g, _torquato_invert),
    RadialModel("chialvo-sundaresan", "g0 = (2 - nu)/(2 (1 - nu)^3) + 0.58 nu^2/(nu_c - nu)^(3/2)",
                "S. Chialvo and S. Sundaresan (2013), A modified kinetic theory for frictional "
                "granular flows in dense and dilute regimes, Phys. Fluids 25, 070603", True,
                _chialvo, _chialvo_d, _chialvo_n2g, _chialvo_dn2g, _chialvo_invert),
)}
#: The names of :data:`G0_MODELS`, the default first.
G0_NAMES = tuple(G0_MODELS)


def model_of(name: str) -> RadialModel:
    """The :class:`RadialModel` called ``name``; a ValueError naming the choices otherwise."""
    try:
        return G0_MODELS[name]
    except (KeyError, TypeError):
        raise ValueError(f"g0 = {name!r} is not allowed: choose one of "
                         + ", ".join(repr(n) for n in G0_NAMES)) from None
