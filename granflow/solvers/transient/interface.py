"""The switch at nu_E of the finite-volume model: crossings, fast fractions, bed conductivities.

The switch function D = phi - ln T_switch(y) (D > 0: fast) is known at the
nodes (cell centres and the moving wall). In a segment between two nodes where
it changes sign the interface y_E lies inside the segment: it is placed where
the two one-sided slopes of phi carry the same energy flux (the conductivity
jumps at nu_E by the ratio bed / fast), the face in that segment carries the
series combination of its bed part and its fast part, and the two half cells
of the segment are fast in proportion (the series flux is the energy-flux
term's, :class:`.energy_terms.EnergyFlux`). delta, S and the fluxes then vary
continuously with the state. The bed on each side of a crossing has the
uniform conductivity that draws the paper's flux (13)/(25) at the crossing
(the erodible bed of the scene, :class:`granflow.scenes.boundaries.ErodibleBed`).

Both assemblies (NumPy and FiPy) locate the switch with these functions, each
from its own cell values and momentum fluxes; ``geom`` is the model's
geometry or the FiPy assembly's, which has the same attribute names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...physics import closures

__all__ = ["Crossing", "Switch", "L_MIN", "locate_switch", "locate_crossing", "bottom_fast_part",
           "interface_conductivity", "wall_conductivity",
           "fast_part", "fast_fractions", "bed_regions", "bed_conductivities", "top_interface",
           "WALL_REGION"]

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


@dataclass(slots=True)
class Switch:
    """Where the cells are fast (nu < nu_E) at one state, and the bed conductivities.

    Attributes
    ----------
    fastn : ndarray of bool (n + 1)
        Fast nodes (the cell centres and the moving wall).
    crossings : list of Crossing
        The interfaces, from the bottom up.
    kappa : ndarray (n)
        Bed conductivity of each cell's bed region.
    kappa_wall : float or None
        That of a bed reaching the moving wall (None if none does).
    fast_frac : ndarray (n)
        Fast fraction of each cell.
    bottom : float
        Fast fraction of the lower half of the first cell, next to the fixed
        wall (:func:`bottom_fast_part`): the weight of Richman's conditions there.
    wall0_fast : bool
        Whether the grains at the fixed wall itself are fast.
    """

    fastn: np.ndarray
    crossings: list
    kappa: np.ndarray
    kappa_wall: float | None
    fast_frac: np.ndarray
    bottom: float = 0.0
    wall0_fast: bool = False


def locate_switch(geom, phi, phi_h: float, F, wall) -> Switch:
    """The switch at nu_E for cell values phi, the wall value phi_h and momentum fluxes F.

    ``geom`` is the model's geometry (or the FiPy assembly's, with the same
    attribute names); ``wall`` the wall state (for a bed reaching the wall).
    D = phi - ln T_switch > 0 marks a fast node; a sign change between two
    nodes is a crossing (:func:`locate_crossing`). Without a bed
    (``geom.bed`` None, a rigid base) every node and cell is fast.
    """
    if geom.bed is None:
        n = phi.size
        return Switch(fastn=np.ones(n + 1, dtype=bool), crossings=[], kappa=np.zeros(n),
                      kappa_wall=None, fast_frac=np.ones(n), bottom=1.0, wall0_fast=True)
    Dn = np.empty(phi.size + 1)
    Dn[:-1] = phi - geom.phisw_n[:-1]
    Dn[-1] = phi_h - geom.phisw_n[-1]
    fastn = Dn > 0
    seg_cross = np.nonzero(fastn[:-1] != fastn[1:])[0]       # segment k: nodes k, k + 1
    crossings = [locate_crossing(geom, int(k), Dn, F, up=bool(fastn[k + 1])) for k in seg_cross]
    kappa, kappa_wall = bed_conductivities(geom.yf[:-1], crossings,
                                           lambda: wall_conductivity(geom, wall), bool(fastn[-1]))
    bottom, D_wall = bottom_fast_part(geom, phi)
    if 0.0 < bottom < 1.0 and not crossings and Dn[0] > 0:
        # the interface lies in the lower half of the first cell: its bed part draws (13)/(25) there
        kappa[0] = interface_conductivity(geom, bottom_interface(geom, bottom), F)[0]
    return Switch(fastn=fastn, crossings=crossings, kappa=kappa, kappa_wall=kappa_wall,
                  fast_frac=fast_fractions(geom, fastn, crossings, bottom), bottom=bottom,
                  wall0_fast=bool(D_wall > 0))


def bottom_fast_part(geom, phi) -> tuple[float, float]:
    """Fast fraction of the lower half of the first cell, and D = phi - ln T_switch at y = 0.

    D is continued linearly from the first two centres to the fixed wall (ln
    T_switch taken there exactly), and the fraction is that of the half cell
    [0, y_0] where this linear D is positive: a continuous function of the
    state, 0 while the bed covers the wall and 1 once the fast flow reaches
    it. Zero where the mesh stops in a deep bed above the wall; one without a bed.
    """
    if geom.bed is None:
        return 1.0, math.inf
    if getattr(geom, "mesh_bottom", geom.yf[0]) > 0.0 or phi.size < 2:
        return 0.0, -math.inf
    D0 = float(phi[0] - geom.phisw_n[0])
    phi_w = float(phi[0] - (phi[1] - phi[0]) * geom.half_lo[0] / (geom.yc[1] - geom.yc[0]))
    Dw = phi_w - geom.phisw_0
    if D0 > 0.0 and Dw >= 0.0:
        return 1.0, Dw
    if D0 <= 0.0 and Dw <= 0.0:
        return 0.0, Dw
    return (D0 / (D0 - Dw) if D0 > 0.0 else Dw / (Dw - D0)), Dw


def bottom_interface(geom, bottom: float) -> float:
    """y_E of an interface inside the lower half of the first cell, fast above it."""
    return float(geom.yc[0] - bottom * geom.half_lo[0])


def _frozen(geom):
    """kappa_b held at its value in a reference state (``bed_response="frozen"``), or None."""
    return getattr(geom, "frozen_kappa", None)


def wall_conductivity(geom, wall) -> float:
    """Bed conductivity when the bed reaches the moving wall: (13)/(25) with the wall's state."""
    if geom.kinetic:                 # the kinetic bed has (5) itself: no uniform kappa
        return float(closures.kinetic_bed_conductivity(geom.p_h, wall.T_h, geom.mat))
    if _frozen(geom) is not None:
        return float(_frozen(geom))
    bed = geom.bed
    L_w = max(float(bed.correlation_length(wall.nu_h, wall.T_h, wall.du_h, L_fast=wall.L_h)), L_MIN)
    Q_w = float(bed.energy_flux(geom.p_h, wall.T_h, L_w))
    return bed.conductivity(Q_w, wall.T_h, geom.lam)


def interface_conductivity(model, yE: float, F) -> tuple[float, float]:
    """Bed conductivity -Q_E lambda / T_E and the fast conductivity (5) at an interface y_E.

    The scene is asked at y_E itself (pressure, radius, switch temperature);
    the stress there comes from the face momentum fluxes F = r^2 s. A model
    with ``frozen_kappa`` set (``bed_response="frozen"``,
    :func:`~granflow.solvers.transient.frames.freeze_bed`)
    returns that value as the bed conductivity.
    """
    sc, mat, bed = model.scene, model.mat, model.bed
    p_E = float(model.pressure_at(yE))
    T_E = float(bed.temperature(p_E))
    r2 = float(sc.radius(yE)) ** 2
    s_E = float(np.interp(yE, model.yf, F)) / r2
    k_fast = float(closures.conductivity(closures.nu2g0_from_pressure(p_E, T_E, mat), T_E, mat))
    if model.kinetic:                # the kinetic bed: (5) on both sides, no jump at nu_E
        return k_fast, k_fast
    if _frozen(model) is not None:   # held at its value in the state perturbed
        return float(_frozen(model)), k_fast
    du_E = s_E / float(closures.viscosity(p_E, T_E, mat))
    L_E = max(float(bed.correlation_length(model.nu_E, T_E, du_E)), L_MIN)
    Q_E = float(bed.energy_flux(p_E, T_E, L_E))
    kappa = bed.conductivity(Q_E, T_E, model.lam)
    return kappa, k_fast


def locate_crossing(model, k: int, Dn, F, up: bool) -> Crossing:
    """The interface in segment k: where the one-sided fluxes of phi agree.

    With the slopes of D on both sides and the slope sigma of ln T_switch,
    the flux balance is a quadratic in theta; two fixed iterations (the
    conductivity ratio depends on y_E) keep it a smooth function of the state.
    """
    # Python floats: the same double arithmetic as NumPy scalars', without their overhead
    dy = float(model.dyn[k])
    y0 = float(model.yn[k])
    sig = float(model.sigma_n[k])
    Glo = -float(Dn[k]) / dy
    Ghi = float(Dn[k + 1]) / dy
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


def fast_part(a, b, yE, up):
    """Fraction of [a, b] that is fast when the crossing is at yE (fast above it if up)."""
    if b <= a:
        return 0.0
    if up:
        return min(max((b - max(a, yE)) / (b - a), 0.0), 1.0)
    return min(max((min(b, yE) - a) / (b - a), 0.0), 1.0)


def fast_fractions(model, fastn, crossings, bottom: float = 0.0) -> np.ndarray:
    """Fast fraction of each cell, from its two half cells.

    The lower half of cell i lies in segment i - 1, the upper half in
    segment i; a half in a segment without a crossing is all fast or all
    bed. The lower half of cell 0 is fast by ``bottom``
    (:func:`bottom_fast_part`).
    """
    n = model.n
    frac_lo = np.empty(n)
    frac_lo[0] = bottom
    frac_hi = (fastn[:-1] & fastn[1:]).astype(float)      # 1.0 where both nodes are fast
    frac_lo[1:] = frac_hi[:-1]
    for c in crossings:
        k, yE, up = c.k, c.yE, c.up
        # upper half of cell k: [yc_k, yf_{k+1}]
        frac_hi[k] = fast_part(model.yc[k], model.yf[k + 1], yE, up)
        if k + 1 < n:       # lower half of cell k+1: [yf_{k+1}, yc_{k+1}]
            frac_lo[k + 1] = fast_part(model.yf[k + 1], model.yc[k + 1], yE, up)
    return (frac_lo * model.half_lo + frac_hi * model.half_hi) / model.dx


#: Region of the cells above every up-crossing (a bed reaching the moving wall).
WALL_REGION = -1


def bed_regions(y_lower, crossings) -> np.ndarray:
    """The bed region of each cell: the index in ``crossings`` of the nearest up-crossing
    above its lower face ``y_lower``, or :data:`WALL_REGION` above every up-crossing."""
    ups = sorted((i for i, c in enumerate(crossings) if c.up), key=lambda i: crossings[i].yE)
    if not ups:
        return np.full(y_lower.size, WALL_REGION, dtype=int)
    # from the bottom up: the first up-crossing with y_E above the cell's lower face
    above = np.searchsorted(np.array([crossings[i].yE for i in ups]), y_lower, side="right")
    return np.append(ups, WALL_REGION)[above]


def bed_conductivities(y_lower, crossings, wall_kappa, wall_fast: bool = False):
    """Bed conductivity of each cell and the one of a bed that reaches the moving wall.

    Each cell takes the conductivity of its bed region (:func:`bed_regions`);
    cells above every up-crossing belong to a bed that reaches the moving
    wall, whose conductivity ``wall_kappa()`` gives (called only then). When
    the wall itself is fast (``wall_fast``) above an up-crossing, those cells
    are all fast and no bed reaches the wall: they take the top up-crossing's
    conductivity (which no term reads there) and the wall's is None.
    Returns (kappa per cell, the wall's kappa or None).
    """
    region = bed_regions(y_lower, crossings)
    # the kappa of each region, the last entry (WALL_REGION = -1) for the bed at the wall
    kappa_c = np.array([c.kappa for c in crossings] + [np.nan])[region]
    kappa_wall = None
    top = region == WALL_REGION
    if top.any():
        ups = [c for c in crossings if c.up]
        if wall_fast and ups:
            kappa_c[top] = max(ups, key=lambda c: c.yE).kappa
        else:
            kappa_wall = wall_kappa()
            kappa_c[top] = kappa_wall
    return kappa_c, kappa_wall


def top_interface(crossings, fast_frac, h: float, y_bottom: float = 0.0) -> float:
    """y_E of the crossing nearest the moving wall (h when the wall is in the bed).

    With only down crossings the bed lies above a fast zone (h); without any
    crossing the gap is all bed (h, delta = 0) or fast down to ``y_bottom``
    (0 when the fast flow reaches the fixed wall, delta = h).
    """
    ups = [c.yE for c in crossings if c.up]
    if ups:
        return float(max(ups))
    if crossings:
        return float(h)
    return float(h) if fast_frac[-1] == 0 else float(y_bottom)
