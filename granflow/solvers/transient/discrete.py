"""Discrete helpers of the finite-volume operators: means, weights and the steep-jump factor."""

from __future__ import annotations

import numpy as np

__all__ = ["sinhc", "log_mean_exp", "half_cell_mean", "steep_factor", "one_sided_weights", "STEEP"]

#: |jump of ln T| between neighbours beyond which the face fluxes are boosted.
STEEP = 3.0


def sinhc(x):
    """sinh(x)/x, accurate near 0 (the series 1 + x^2/6 for |x| < 1e-4)."""
    x = np.asarray(x, dtype=float)
    small = np.abs(x) < 1e-4
    if not small.any():
        return np.sinh(x) / x
    xs = np.where(small, 1.0, x)
    return np.where(small, 1.0 + x * x / 6.0, np.sinh(xs) / xs)


def log_mean_exp(a, b):
    """Logarithmic mean of e^a and e^b: (e^b - e^a)/(b - a)."""
    return np.exp(0.5 * (a + b)) * sinhc(0.5 * (b - a))


def half_cell_mean(m, face, cell):
    """The cell mean of exp(f): log means over its two half cells, in one call.

    ``face`` and ``cell`` are f at the faces and centres of the mesh ``m``
    (its ``half_lo``, ``half_hi`` weights of the lower and upper half cells).
    """
    means = log_mean_exp(np.concatenate((face[:-1], cell)), np.concatenate((cell, face[1:])))
    return m.half_lo * means[:m.n] + m.half_hi * means[m.n:]


def steep_factor(dphi):
    """1 for |dphi| <= STEEP (exact exponential fluxes), growing like e^(|dphi|/2) beyond.

    For a jump of ln T far larger than any resolved profile has (a cold cell
    next to a hot one, met only on the way to steady state) the face value
    exp(phi_face) of an exponential interpolant would carry almost no flux and
    the cold cell could never warm up; this factor (C^1, and exactly 1 on
    every resolved profile) restores a flux of the order of the hot side's.
    """
    if isinstance(dphi, float):          # one face (the series face of a crossing)
        z = max(abs(dphi) - STEEP, 0.0)
        return 1.0 if z == 0.0 else float(np.cosh(0.5 * z) ** 2)
    z = np.maximum(np.abs(dphi) - STEEP, 0.0)
    return np.cosh(0.5 * z) ** 2


def one_sided_weights(x0, x1, x2):
    """Weights (a0, a1, a2) with f'(x0) = a0 f(x0) + a1 f(x1) + a2 f(x2) (quadratic fit)."""
    d1, d2 = x1 - x0, x2 - x0
    a1 = d2 / (d1 * (d2 - d1))
    a2 = -d1 / (d2 * (d2 - d1))
    a0 = -(a1 + a2)
    return float(a0), float(a1), float(a2)
