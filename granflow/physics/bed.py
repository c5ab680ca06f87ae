"""The analytic bed: temperature (17), velocity (18)-(20) and (27)-(29), and closed-form variants.

The printed forms multiply exponentials of large arguments by exponential
integrals of large arguments (small g, large h), which overflows. Here they are
rewritten with the scaled functions

    F(x) = e^x E1(x),      H(x) = 1 - x F(x)      and      G(x) = e^x E3(x),   x > 0,

(recall -Ei(-x) = E1(x)), which are O(1/x) for large x and are evaluated
without overflow or cancellation. The rewritten expressions are identical to
the printed ones; the tests check them against quadrature of (14)/(26) with (17).

The bed of the curvilinear shear rate (annular, (26) with u' + u/r) has the
closed form :func:`annular_curvilinear_bed_shape` in G; the kinetic bed at
uniform pressure is the printed bed with the decay length of T equal to l/2
(:func:`granflow.physics.closures.kinetic_bed_decay_length`). Beds without a
closed form are integrated in :mod:`granflow.physics.bed_equations`.
"""

from __future__ import annotations

import numpy as np
from scipy.special import exp1, expn

from .coefficients import J_coefficient
from .material import Material

__all__ = [
    "scaled_exp1",
    "scaled_exp1_complement",
    "scaled_exp3",
    "annular_curvilinear_bed_shape",
    "bed_temperature",
    "bed_velocity_prefactor",
    "bed_velocity",
    "planar_bed_shape",
    "annular_bed_shape",
    "planar_bed_velocity",
    "annular_bed_velocity",
    "planar_scaled_bed_profile",
]

_DIRECT_LIMIT = 10.0
_CF_TERMS = 20


def _cf_tail(x):
    """c(x) = 1/(x + 3 - 4/(x + 5 - 9/(x + 7 - ...))), evaluated backwards.

    With it, e^x E1(x) = 1/(x + 1 - c) (the even contraction of the
    continued fraction of E1); with 20 terms it is exact to round-off for
    x >= 10 (below that the direct form e^x E1(x) is used).
    """
    if np.ndim(x) == 0:            # plain floats: several times faster than 0-d arrays
        xf, t = float(x), 0.0
        for k in range(_CF_TERMS, 0, -1):
            t = k * k / (xf + 2 * k + 1 - t)
        return np.float64(t)
    x = np.asarray(x, dtype=float)
    t = np.zeros_like(x)
    for k in range(_CF_TERMS, 0, -1):
        t = k * k / (x + 2 * k + 1 - t)
    return t


def scaled_exp1(x):
    """F(x) = e^x E1(x) for x > 0 (equal to e^x (-Ei(-x))), without overflow."""
    x = np.asarray(x, dtype=float)
    out = np.empty_like(x)
    small = x < _DIRECT_LIMIT
    xs = x[small]
    out[small] = np.exp(xs) * exp1(xs)
    xl = x[~small]
    out[~small] = 1.0 / (xl + 1.0 - _cf_tail(xl))
    return out if out.ndim else float(out)


def scaled_exp1_complement(x):
    """H(x) = 1 - x e^x E1(x) for x > 0, without cancellation for large x.

    H(x) -> 1/x as x -> infinity; H(0) = 1.
    """
    x = np.asarray(x, dtype=float)
    out = np.empty_like(x)
    small = x < _DIRECT_LIMIT
    xs = x[small]
    out[small] = 1.0 - xs * np.exp(xs) * exp1(xs)
    xl = x[~small]
    c = _cf_tail(xl)
    out[~small] = (1.0 - c) / (xl + 1.0 - c)
    return out if out.ndim else float(out)


def scaled_exp3(x):
    """G(x) = e^x E3(x) for x >= 0, without overflow or cancellation.

    E3(x) = [e^-x (1 - x) + x^2 E1(x)] / 2, so G = (1 - x H(x)) / 2; for
    x >= 10, with the continued fraction of :func:`scaled_exp1`,
    G = (1 + (x - 1) c) / (2 (x + 1 - c)), a sum of positive terms.
    G(0) = 1/2 and G(x) -> 1/x as x -> infinity.
    """
    x = np.asarray(x, dtype=float)
    out = np.empty_like(x)
    small = x < _DIRECT_LIMIT
    xs = x[small]
    out[small] = np.exp(xs) * expn(3, xs)
    xl = x[~small]
    c = _cf_tail(xl)
    out[~small] = (1.0 + (xl - 1.0) * c) / (2.0 * (xl + 1.0 - c))
    return out if out.ndim else float(out)


def bed_temperature(y, T_E, y_E, lam):
    """Bed temperature, Eq. (17): T = T_E exp(-(y_E - y)/lambda), y_E = h - delta."""
    return T_E * np.exp(-(y_E - np.asarray(y, dtype=float)) / lam)


def bed_velocity_prefactor(mat: Material) -> float:
    """C = 5 pi^1/2 (1+e) / (4J), the inverse of the factor of (14)/(26)."""
    return float(5.0 * np.sqrt(np.pi) * (1 + mat.e) / (4.0 * J_coefficient(mat.e)))


def bed_velocity(S, T_E, shape, mat: Material):
    """Bed velocity u = C S T_E^1/2 shape, Eqs. (18)/(28), with the scene's bracket ``shape``."""
    return bed_velocity_prefactor(mat) * S * np.sqrt(T_E) * shape


def planar_bed_shape(y, delta, h, g, lam):
    """Bracket of Eq. (18): u = C S T_E^1/2 * shape(y) in the planar bed.

    Printed: u = C S T_E^1/2 / (0.6 g) exp(a_E) [E1(a(y)) - E1(a(0))] with
    a(y) = (1 + 0.6 g (h - y)) / (1.2 g lambda). Rewritten with F:
    shape = e^{-(h-delta-y)/(2 lambda)} A(y) - e^{-(h-delta)/(2 lambda)} A(0),
    A(y) = 2 lambda a(y) F(a(y)) / p(y) = 2 lambda (1 - H(a(y))) / p(y), which
    tends to 2 lambda / p as g -> 0 (g = 0 is handled as that exact limit).
    """
    y = np.asarray(y, dtype=float)

    def A(yy):
        p = 1.0 + 0.6 * g * (h - yy)
        if g == 0.0:
            return 2.0 * lam / p
        return 2.0 * lam * (1.0 - scaled_exp1_complement(p / (1.2 * g * lam))) / p

    yE = h - delta
    return np.exp(-(yE - y) / (2 * lam)) * A(y) - np.exp(-yE / (2 * lam)) * A(np.zeros_like(y))


def annular_bed_shape(y, delta, h, lam):
    """Bracket of Eq. (28): u = C S T_E^1/2 * shape(y) in the annular bed.

    With r = 2h - y and the printed Ei terms rewritten through H::

        shape = h^2 [ e^{-(h-delta-y)/(2 lambda)} H(r/(2 lambda))/r
                      - e^{-(h-delta)/(2 lambda)} H(h/lambda)/(2h) ].
    """
    y = np.asarray(y, dtype=float)
    r = 2.0 * h - y
    yE = h - delta
    return h * h * (np.exp(-(yE - y) / (2 * lam)) * scaled_exp1_complement(r / (2 * lam)) / r
                    - np.exp(-yE / (2 * lam)) * scaled_exp1_complement(h / lam) / (2 * h))


def annular_curvilinear_bed_shape(y, delta, h, lam):
    """The annular bed with the curvilinear shear rate: u = C S T_E^1/2 * shape(y).

    The stress ratio (26) with the shear rate u' + u/r (r = 2h - y) reads
    u' + u/r = C (s/p) T^1/2 with s = S h^2/r^2, p = 1 and T of (17); since
    d(u/r)/dy = (u' + u/r)/r, with u(0) = 0,

        u(y) = C S T_E^1/2 h^2 r(y) int_0^y e^{-(y_E - y')/(2 lambda)} / r(y')^3 dy'.

    With t = r(y') and int_x^inf e^{-a t} t^-3 dt = x^-2 E3(a x), a = 1/(2 lambda):

        shape = h^2 r [ e^{-(y_E - y)/(2 lambda)} G(r/(2 lambda)) / r^2
                        - e^{-y_E/(2 lambda)} G(h/lambda) / (4 h^2) ],

    G(x) = e^x E3(x) (:func:`scaled_exp3`), y_E = h - delta. For lambda/r -> 0,
    G(x) ~ 1/x and it tends to the printed (28), 2 lambda h^2 / r^2 at y_E.
    """
    y = np.asarray(y, dtype=float)
    r = 2.0 * h - y
    yE = h - delta
    return h * h * r * (np.exp(-(yE - y) / (2 * lam)) * scaled_exp3(r / (2 * lam)) / (r * r)
                        - np.exp(-yE / (2 * lam)) * scaled_exp3(h / lam) / (4 * h * h))


def planar_bed_velocity(y, S, T_E, delta, h, g, lam, mat: Material):
    """Bed velocity of the planar scene, Eq. (18); Eq. (19) at y = h - delta."""
    return bed_velocity(S, T_E, planar_bed_shape(y, delta, h, g, lam), mat)


def annular_bed_velocity(y, S, T_E, delta, h, lam, mat: Material):
    """Bed velocity of the annular scene, Eq. (28); Eq. (29) at y = h - delta."""
    return bed_velocity(S, T_E, annular_bed_shape(y, delta, h, lam), mat)


def planar_scaled_bed_profile(y, delta, h, g, lam):
    """Scaled bed velocity u/u_E of Eq. (20) (planar; independent of S and T_E)."""
    return planar_bed_shape(y, delta, h, g, lam) / planar_bed_shape(h - delta, delta, h, g, lam)
