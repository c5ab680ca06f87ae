"""The sub-cell interface of the finite-volume model: crossings, fast fractions, series flux.

The switch function D = phi - ln T_switch(y) (D > 0: fast) is known at the
nodes (cell centres and the moving wall). In a segment between two nodes where
it changes sign the interface y_E lies inside the segment: it is placed where
the two one-sided slopes of phi carry the same energy flux (the conductivity
jumps at nu_E by the ratio bed / fast), the face in that segment carries the
series combination of its bed part and its fast part, and the two half cells
of the segment are fast in proportion. delta, S and the fluxes then vary
continuously with the state. The bed on each side of a crossing has the
uniform conductivity that draws the paper's flux (13)/(25) at the crossing
(the erodible bed of the scene, :class:`granflow.scenes.boundaries.ErodibleBed`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...physics import closures
from .discrete import steep_factor

__all__ = ["Crossing", "L_MIN", "locate_crossing", "interface_conductivity", "series_flux",
           "fast_part", "fast_fractions", "bed_conductivities", "top_interface"]

#: Guard on the correlation length: L = 0 (no shear) would make Gamma infinite.
L_MIN = 1e-12


@dataclass(frozen=True, slots=True)
class Crossing:
    """A switch between bed and fast flow inside segment k (between nodes k and k + 1).

    Attributes
    ----------
    k : int
        The segment.
    yE : float
        Height of the interface.
    theta : float
        Its fraction of the way from node k to node k + 1.
    up : bool
        True when the fast flow lies above the interface (the bed below).
    kappa : float
        Uniform bed conductivity -Q_E lambda / T_E at this interface.
    ratio : float
        Conductivity jump at nu_E, bed over fast.
    """

    k: int
    yE: float
    theta: float
    up: bool
    kappa: float
    ratio: float


def interface_conductivity(model, yE: float, F) -> tuple[float, float]:
    """Bed conductivity -Q_E lambda / T_E and the fast conductivity (5) at an interface y_E.

    The scene is asked at y_E itself (pressure, radius, switch temperature);
    the stress there comes from the face momentum fluxes F = r^2 s.
    """
    sc, mat, bed = model.scene, model.mat, model.bed
    p_E = float(sc.pressure(yE))
    T_E = float(bed.temperature(p_E))
    r2 = float(sc.radius(yE)) ** 2
    s_E = float(np.interp(yE, model.yf, F)) / r2
    du_E = s_E / float(closures.viscosity(p_E, T_E, mat))
    L_E = max(float(bed.correlation_length(model.nu_E, T_E, du_E)), L_MIN)
    Q_E = float(bed.energy_flux(p_E, T_E, L_E))
    kappa = bed.conductivity(Q_E, T_E, model.lam)
    k_fast = float(closures.conductivity(closures.nu2g0_from_pressure(p_E, T_E, mat), T_E, mat))
    return kappa, k_fast


def locate_crossing(model, k: int, Dn, F, up: bool) -> Crossing:
    """The interface in segment k: where the one-sided fluxes of phi agree.

    With the slopes of D on both sides and the slope sigma of ln T_switch,
    the flux balance is a quadratic in theta; two fixed iterations (the
    conductivity ratio depends on y_E) keep it a smooth function of the state.
    """
    dy = model.dyn[k]
    y0 = model.yn[k]
    sig = model.sigma_n[k]
    Glo = -Dn[k] / dy
    Ghi = Dn[k + 1] / dy
    sgn = 1.0 if up else -1.0
    B, Fh = sgn * Glo, sgn * Ghi           # both >= 0
    theta = B / (B + Fh) if B + Fh > 0 else 0.5
    kappa = None
    ratio = 1.0
    for _ in range(2):                      # fixed count: a smooth function of the state
        yE = y0 + theta * dy
        kappa, k_fast = interface_conductivity(model, yE, F)
        ratio = kappa / k_fast               # conductivity jump bed / fast at nu_E
        w_lo, w_hi = (ratio, 1.0) if up else (1.0, ratio)
        aB, wF = w_lo * B, w_hi * Fh
        c = sgn * (w_hi - w_lo) * sig
        bq = aB + wF + c
        disc = max(bq * bq - 4.0 * c * aB, 0.0)
        den = bq + math.sqrt(disc)
        theta = 2.0 * aB / den if den > 0 else 0.5
        theta = min(max(theta, 0.0), 1.0)
    yE = y0 + theta * dy
    return Crossing(k=k, yE=float(yE), theta=theta, up=up, kappa=kappa, ratio=ratio)


def series_flux(model, c: Crossing, phi, kappa_bed: float) -> float:
    """Energy flux at the face inside the segment of crossing c: bed and fast parts in series."""
    k = c.k
    if k + 1 >= model.n:
        return math.nan
    phin_k, phin_k1 = phi[k], phi[k + 1]
    yfk = model.yf[k + 1]
    ya, yb = model.yc[k], model.yc[k + 1]
    th_b = c.theta if c.up else 1.0 - c.theta
    th_f = 1.0 - th_b
    if c.up:
        y_bed = ya + th_b * (yfk - ya)
        y_fast = yb - th_f * (yb - yfk)
    else:
        y_fast = ya + th_f * (yfk - ya)
        y_bed = yb - th_b * (yb - yfk)
    wb = (y_bed - ya) / (yb - ya)
    wf = (y_fast - ya) / (yb - ya)
    boost = float(steep_factor(phin_k1 - phin_k))
    T_bed = math.exp(phin_k + wb * (phin_k1 - phin_k)) * boost
    T_fast = math.exp(phin_k + wf * (phin_k1 - phin_k)) * boost
    p_fast = model.p_c[k] + wf * (model.p_c[k + 1] - model.p_c[k])
    mat = model.mat
    A_b = kappa_bed * T_bed
    A_f = float(closures.conductivity(closures.nu2g0_from_pressure(p_fast, T_fast, mat),
                                      T_fast, mat)) * T_fast
    res = th_b / A_b + th_f / A_f
    return -(phin_k1 - phin_k) / ((yb - ya) * res)


def fast_part(a, b, yE, up):
    """Fraction of [a, b] that is fast when the crossing is at yE (fast above it if up)."""
    if b <= a:
        return 0.0
    if up:
        return min(max((b - max(a, yE)) / (b - a), 0.0), 1.0)
    return min(max((min(b, yE) - a) / (b - a), 0.0), 1.0)


def fast_fractions(model, fastn, crossings) -> np.ndarray:
    """Fast fraction of each cell, from its two half cells.

    The lower half of cell i lies in segment i - 1 (cell 0: its own side),
    the upper half in segment i; a half in a segment without a crossing is
    all fast or all bed.
    """
    n = model.n
    frac_lo = np.where(fastn[:-1], 1.0, 0.0)
    frac_lo[1:] = np.where(fastn[:-2] & fastn[1:-1], 1.0, 0.0)
    frac_hi = np.where(fastn[:-1] & fastn[1:], 1.0, 0.0)
    for c in crossings:
        k, yE, up = c.k, c.yE, c.up
        # upper half of cell k: [yc_k, yf_{k+1}]
        frac_hi[k] = fast_part(model.yc[k], model.yf[k + 1], yE, up)
        if k + 1 < n:       # lower half of cell k+1: [yf_{k+1}, yc_{k+1}]
            frac_lo[k + 1] = fast_part(model.yf[k + 1], model.yc[k + 1], yE, up)
    return (frac_lo * model.half_lo + frac_hi * model.half_hi) / model.dx


def bed_conductivities(y_lower, crossings, wall_kappa):
    """Bed conductivity of each cell and the one of a bed that reaches the moving wall.

    A cell's bed region is that of the nearest up-crossing above its lower
    face ``y_lower``; cells above every up-crossing belong to a bed that
    reaches the moving wall, whose conductivity ``wall_kappa()`` gives (called
    only then). Returns (kappa per cell, the wall's kappa or None).
    """
    kappa_c = np.full(y_lower.size, np.nan)
    for c in sorted((c for c in crossings if c.up), key=lambda c: c.yE):   # from the bottom up
        sel = (y_lower < c.yE) & np.isnan(kappa_c)
        kappa_c[sel] = c.kappa
    kappa_wall = None
    if np.any(np.isnan(kappa_c)):
        kappa_wall = wall_kappa()
        kappa_c[np.isnan(kappa_c)] = kappa_wall
    return kappa_c, kappa_wall


def top_interface(crossings, fast_frac, h: float) -> float:
    """y_E of the crossing nearest the moving wall (h when the wall is in the bed).

    With only down crossings the bed lies above a fast zone (h); without any
    crossing the gap is all bed (h, delta = 0) or all fast (0, delta = h).
    """
    ups = [c.yE for c in crossings if c.up]
    if ups:
        return float(max(ups))
    if crossings:
        return float(h)
    return float(h) if fast_frac[-1] == 0 else 0.0
