"""Coefficients of the theory on plain numbers: J and M of Eqs. (3)/(5), the slip factor of (11).

Also the effective restitution eps from friction (:func:`effective_restitution`).
These depend on the restitution e, the bumpiness psi, Richman's constant B and
the friction coefficient mu only, so they take plain numbers and import nothing
else of granflow: the material validates itself with them, and the closures and
the boundary conditions build on them, without any import running back.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

__all__ = [
    "J_coefficient",
    "M_coefficient",
    "slip_denominator",
    "wall_slip_coefficient",
    "wall_dissipation_coefficient",
    "PSI_SINGULAR",
    "EPS_RULES",
    "effective_restitution",
]


def J_coefficient(e):
    """J(e) of Eq. (3): (1+e)/2 + pi(1+e)^2(3e-1)/[96 - 24(1-e)^2 - 20(1-e^2)]."""
    return (1 + e) / 2 + np.pi * (1 + e) ** 2 * (3 * e - 1) / (
        96 - 24 * (1 - e) ** 2 - 20 * (1 - e ** 2))


def M_coefficient(e):
    """M(e) of Eq. (5): (1+e)/2 + 9 pi (1+e)^2 (2e-1)/[128 - 56(1-e)]."""
    return (1 + e) / 2 + 9 * np.pi * (1 + e) ** 2 * (2 * e - 1) / (128 - 56 * (1 - e))


def slip_denominator(psi):
    """The denominator of Eq. (11): (2/3) csc^2 psi (1 - cos psi) - cos psi."""
    return (2.0 / 3.0) * (1.0 - np.cos(psi)) / np.sin(psi) ** 2 - np.cos(psi)


def _psi_singular() -> float:
    """Root of :func:`slip_denominator` on (0, pi/2).

    With c = cos psi, csc^2 psi (1 - c) = 1/(1 + c), so the condition is
    2/(3(1 + c)) = c, i.e. 3c^2 + 3c - 2 = 0, c = (-3 + sqrt(33))/6.
    """
    return math.acos((-3.0 + math.sqrt(33.0)) / 6.0)


#: Bumpiness at which the denominator of Eq. (11) vanishes (about 1.0957 rad).
PSI_SINGULAR = _psi_singular()


@lru_cache(maxsize=256)
def wall_slip_coefficient(e: float, psi: float, B: float) -> float:
    """The factor c with u_B = c (S/p) T^1/2 in Eq. (11).

    c = (pi/2)^1/2 { [1 - 5(1+e)(1+B) sin^2 psi / (2^5/2 J)]
                     / [(2/3) csc^2 psi (1 - cos psi) - cos psi] + 5(1+e)/(2^3/2 J) }.
    """
    J = J_coefficient(e)
    num = 1.0 - 5.0 * (1 + e) * (1 + B) * np.sin(psi) ** 2 / (2 ** 2.5 * J)
    return float(np.sqrt(np.pi / 2.0) * (num / slip_denominator(psi) + 5.0 * (1 + e) / (2 ** 1.5 * J)))


@lru_cache(maxsize=256)
def wall_dissipation_coefficient(eps: float, psi: float) -> float:
    """The factor c_w of the wall dissipation c_w p T^1/2 / L in Eq. (12).

    c_w = 2^3/2 (1 - cos psi) csc^2 psi (1 - eps) / pi^1/2.
    """
    return float(2 ** 1.5 * (1 - np.cos(psi)) / np.sin(psi) ** 2 * (1 - eps) / np.sqrt(np.pi))


#: Rules for the effective restitution eps from the normal restitution e and the
#: friction coefficient mu (``Material.from_friction``): name -> (formula, citation).
EPS_RULES = {
    "chialvo-sundaresan": (
        "eps = e - (3/2) mu exp(-3 mu)",
        "S. Chialvo and S. Sundaresan (2013), A modified kinetic theory for frictional granular "
        "flows in dense and dilute regimes, Phys. Fluids 25, 070603"),
}


def effective_restitution(e, mu, rule: str = "chialvo-sundaresan"):
    """The effective restitution eps of a frictional sphere from e and mu, by ``rule``.

    ``"chialvo-sundaresan"``: eps = e - (3/2) mu exp(-3 mu) (Chialvo & Sundaresan
    2013, :data:`EPS_RULES`), the restitution that, put in the dissipation of
    frictionless kinetic theory, accounts for the energy lost in sliding contacts.
    """
    if rule not in EPS_RULES:
        raise ValueError(f"eps_rule = {rule!r} is not allowed: choose one of "
                         + ", ".join(repr(r) for r in EPS_RULES))
    return e - 1.5 * mu * np.exp(-3.0 * mu)
