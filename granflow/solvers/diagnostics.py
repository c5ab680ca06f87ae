"""Diagnostics of a steady state: energy budget and the location of the interface.

The budget is computed from the profiles of a :class:`SteadyState` alone, so it
checks any solver. With Q pointing toward the moving wall:

    fast flow  [y_E, h]:  Q_B + P_fast = D_fast + F_bed,
    bed        [0, y_E]:  F_bed - F_bottom = D_bed,

where Q_B = -Q(h) is the energy the wall supplies (S u_B less the wall
dissipation of Eq. 12), P_fast and D_fast the integrals of s u' and Gamma over
the fast flow, F_bed = -Q(y_E) the flux into the bed (Eq. 13/25), F_bottom =
-Q(0) what leaves through the fixed wall, and D_bed the bed dissipation. The
model neglects production in the bed; ``production_bed`` is the integral of
s u' over the bed that it drops, and ``work_bed`` = S u_E is compared with S V.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import trapezoid

from ..physics import closures
from .result import SteadyState

__all__ = ["energy_budget", "interface_height", "integrate_positive", "check_invariants"]


def integrate_positive(f, y) -> float:
    """Integral of a positive profile, exact when f is exponential on each interval.

    On [y_i, y_i+1] it uses (y_i+1 - y_i)(f_i+1 - f_i)/ln(f_i+1/f_i), which
    equals the trapezoid rule where f is nearly constant. Bed profiles decay
    exponentially, where the trapezoid rule would be first-order wrong on
    coarse intervals.
    """
    f = np.asarray(f, dtype=float)
    y = np.asarray(y, dtype=float)
    if f.size < 2:
        return 0.0
    a, b = f[:-1], f[1:]
    dy = np.diff(y)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.log(b / a)
        mean = np.where(np.abs(r) > 1e-8, (b - a) / r, 0.5 * (a + b))
    return float(np.sum(dy * mean))


def interface_height(y, nu, nu_E) -> float:
    """Highest y where nu crosses nu_E from above (bed) to below (fast), linearly interpolated.

    Returns y[-1] (delta = 0) when nu >= nu_E at the top, and y[0] when the
    whole gap is fast.
    """
    y = np.asarray(y, dtype=float)
    nu = np.asarray(nu, dtype=float)
    if nu[-1] >= nu_E:
        return float(y[-1])
    bed = np.nonzero(nu >= nu_E)[0]
    if bed.size == 0:
        return float(y[0])
    i = bed[-1]
    f = (nu[i] - nu_E) / (nu[i] - nu[i + 1])
    return float(y[i] + f * (y[i + 1] - y[i]))


def energy_budget(res: SteadyState) -> dict:
    """Terms of the fluctuation-energy budget of a steady state.

    Returns
    -------
    dict
        wall_supply, production_fast, dissipation_fast, flux_into_bed,
        flux_bottom, dissipation_bed, fast_imbalance (relative),
        bed_imbalance (relative), production_bed (the working of the stress in
        the bed, which the model neglects), work_bed (S u_E), work_wall (S V).
    """
    sc = res.scene
    m = sc.material
    y, u, T, Q = res.y, res.u, res.T, res.Q
    yE = sc.h - res.delta
    fast = y >= yE - 1e-12
    p = sc.pressure(y)
    nu, _ = closures.nu_from_pressure(p, T, m)
    n2g = closures.nu2g0_from_pressure(p, T, m)
    s = res.S * sc.stress_shape(y)
    du = s / closures.viscosity(p, T, m)
    wall_supply = -float(Q[-1])
    if res.delta > 0 and fast.sum() >= 2:
        yf = y[fast]
        L = closures.correlation_length(nu[fast], T[fast], du[fast], m, sc.options)
        prod = float(trapezoid(s[fast] * du[fast], yf))
        diss = float(trapezoid(closures.dissipation(n2g[fast], T[fast], L, m), yf))
        Q_E = float(np.interp(yE, y, Q))
    else:
        prod = diss = 0.0
        Q_E = float(Q[-1])
    flux_bed = -Q_E
    flux_bottom = -float(Q[0])
    # Bed dissipation of Eq. (15) with the uniform conductivity that carries Q_E:
    # kappa_b T / lambda^2, kappa_b = -Q_E lambda / T_E.
    lam = sc.decay_length
    T_E = float(np.interp(yE, y, T))
    bed = y <= yE + 1e-12
    if bed.sum() >= 2 and T_E > 0:
        kappa = -Q_E * lam / T_E
        diss_bed = kappa / lam ** 2 * integrate_positive(T[bed], y[bed])
        production_bed = integrate_positive(s[bed] * du[bed], y[bed])
    else:
        diss_bed = production_bed = 0.0
    scale_f = max(abs(wall_supply) + abs(prod), 1e-300)
    scale_b = max(abs(flux_bed), 1e-300)
    u_E = float(np.interp(yE, y, u))
    return dict(
        wall_supply=wall_supply, production_fast=prod, dissipation_fast=diss,
        flux_into_bed=flux_bed, flux_bottom=flux_bottom, dissipation_bed=diss_bed,
        fast_imbalance=(wall_supply + prod - diss - flux_bed) / scale_f,
        bed_imbalance=(flux_bed - flux_bottom - diss_bed) / scale_b if flux_bed != 0 else math.nan,
        production_bed=production_bed, work_bed=res.S * u_E, work_wall=res.S * sc.V,
    )


def check_invariants(res: SteadyState, energy_tol: float = 1e-3) -> list[str]:
    """Invariants every successful steady state must satisfy; returns the violations.

    u rises from 0 at the fixed wall to the wall value; 0 < nu <= nu_c with
    nu_c - nu > 0 (computed from p/T); T > 0; S > 0; the energy budget closes
    within ``energy_tol`` in the fast flow and in the bed; the reported delta
    matches where nu crosses nu_E (within max(1e-3 delta, 0.02)).
    """
    bad = []
    sc = res.scene
    m = sc.material
    if not (np.all(np.isfinite(res.u)) and np.all(np.isfinite(res.T))
            and np.all(np.isfinite(res.nu)) and np.all(np.isfinite(res.Q))):
        return ["non-finite profile values"]
    if abs(res.u[0]) > 1e-8 * sc.V:
        bad.append(f"u(0) = {res.u[0]:.3g} is not 0")
    if np.any(np.diff(res.u) < -1e-12 * sc.V):
        bad.append("u does not rise monotonically")
    if abs(res.u[-1] - (sc.V - res.u_slip)) > 1e-6 * sc.V:
        bad.append("u(h) differs from V - u_slip")
    if not (np.all(res.nu > 0) and np.all(res.nu <= m.nu_c) and np.all(res.nu_gap > 0)):
        bad.append("nu outside (0, nu_c)")
    if not np.all(res.T > 0):
        bad.append("T <= 0 somewhere")
    if not res.S > 0:
        bad.append(f"S = {res.S:.3g} is not positive")
    b = energy_budget(res)
    if abs(b["fast_imbalance"]) > energy_tol:
        bad.append(f"fast-flow energy budget off by {b['fast_imbalance']:.2e}")
    if math.isfinite(b["bed_imbalance"]) and abs(b["bed_imbalance"]) > energy_tol:
        bad.append(f"bed energy budget off by {b['bed_imbalance']:.2e}")
    d_cross = sc.h - interface_height(res.y, res.nu, m.nu_E)
    if abs(d_cross - res.delta) > max(1e-3 * res.delta, 0.02):
        bad.append(f"delta = {res.delta:.4g} but nu crosses nu_E at h - y = {d_cross:.4g}")
    return bad
