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
from ..physics.radial import G0_MODELS
from .result import SteadyState

__all__ = ["energy_budget", "interface_height", "integrate_positive", "check_invariants", "ENERGY_TOL"]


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


def _interface_fluxes(y, Q, yE):
    """Q at y_E from each side: log-linearly from the bed (Q decays exponentially there),
    linearly from the fast flow.

    Q has a kink at y_E (the conductivity jumps there), so linear
    interpolation across it would be first-order wrong on coarse profiles.
    """
    bed = np.nonzero(y <= yE)[0]
    fast = np.nonzero(y > yE)[0]
    Q_bed = math.nan
    if bed.size >= 2 and Q[bed[-1]] * Q[bed[-2]] > 0:
        i, j = bed[-2], bed[-1]
        rate = math.log(Q[j] / Q[i]) / (y[j] - y[i])
        Q_bed = float(Q[j] * math.exp(rate * (yE - y[j])))
    elif bed.size:
        Q_bed = float(Q[bed[-1]])
    if fast.size >= 2:
        i, j = fast[0], fast[1]
        Q_fast = float(Q[i] + (yE - y[i]) * (Q[j] - Q[i]) / (y[j] - y[i]))
    elif fast.size == 1:
        Q_fast = float(Q[fast[0]])
    else:
        Q_fast = Q_bed
    return Q_bed, Q_fast


def _regime(res: SteadyState) -> str:
    """The regime of a state: "no-fast-flow", "bed" or "no-bed".

    As the result's ``info["regime"]`` states it; a result that does not
    state one is "no-fast-flow" at delta = 0 and "bed" otherwise (its fixed
    wall holds u = 0 even where its fast flow fills the gap).
    """
    regime = res.info.get("regime")
    if regime in ("no-fast-flow", "bed", "no-bed"):
        return regime
    return "no-fast-flow" if res.delta <= 0 else "bed"


def _weight(sc, y):
    """Weight of the energy balance: r with the curvilinear divergence, else 1.

    With the curvilinear divergence the balance is (rQ)' = r (s gamma - Gamma).
    """
    kappa = np.asarray(sc.curvature(y), dtype=float)
    if sc.options.shear_rate == "curvilinear" and np.any(kappa != 0):
        return 1.0 / kappa
    return np.ones_like(kappa)


def energy_budget(res: SteadyState) -> dict:
    """Terms of the fluctuation-energy budget of a steady state.

    With the curvilinear divergence the fast-flow terms are weighted by
    r / r(h) (the balance is (rQ)' = r (s gamma - Gamma)); without a bed the
    fast flow reaches the fixed wall, whose supply Q(0) = Q_B(0) is
    ``flux_from_fast`` with the opposite sign (``flux_into_bed`` is then 0).

    Returns
    -------
    dict
        wall_supply, production_fast, dissipation_fast, flux_into_bed (from the
        bed side), flux_from_fast (the fast side's flux at y_E), flux_bottom,
        dissipation_bed, fast_imbalance and bed_imbalance (relative),
        interface_jump (relative difference of the two one-sided fluxes),
        production_bed (the working of the stress in the bed, which the model
        neglects), work_bed (S u_E) and work_wall (S V).
    """
    sc = res.scene
    m = sc.material
    y, u, T, Q, p = (np.asarray(a, dtype=float) for a in (res.y, res.u, res.T, res.Q, res.p))
    regime = _regime(res)
    yE = sc.h - res.delta if regime == "bed" else (0.0 if regime == "no-bed" else sc.h)
    wall_supply = -float(Q[-1])
    if regime == "bed":
        Q_bed, Q_fast = _interface_fluxes(y, Q, yE)
        T_E = float(sc.interface.temperature(float(np.interp(yE, y, p))))
    elif regime == "no-bed":
        Q_bed, Q_fast, T_E = 0.0, float(Q[0]), float(T[0])
    else:
        Q_bed = Q_fast = float(Q[-1])
        T_E = float(T[-1])
    u_E = float(np.interp(yE, y, u))
    p_E = float(np.interp(yE, y, p))

    def with_interface(sel, first):
        """Profiles of one region with the interface point added at its end."""
        yy, uu, TT, pp = y[sel], u[sel], T[sel], p[sel]
        if first:
            return np.r_[yE, yy], np.r_[u_E, uu], np.r_[T_E, TT], np.r_[p_E, pp]
        return np.r_[yy, yE], np.r_[uu, u_E], np.r_[TT, T_E], np.r_[pp, p_E]

    def local(yy, TT, pp):
        nu, _ = closures.nu_from_pressure(pp, TT, m)
        n2g = closures.nu2g0_from_pressure(pp, TT, m)
        s = sc.shear_stress(yy, res.S)
        gamma = s / closures.viscosity(pp, TT, m)
        return nu, n2g, s, gamma

    r_h = float(_weight(sc, sc.h))
    fast_sel = y > yE + 1e-12
    if regime != "no-fast-flow" and fast_sel.sum() >= 1:
        if regime == "bed":
            yf, uf, Tf, pf = with_interface(fast_sel, first=True)
        else:
            yf, _uf, Tf, pf = y, u, T, p
        nu, n2g, s, gamma = local(yf, Tf, pf)
        L = closures.correlation_length(nu, Tf, gamma, m, sc.options)
        wf = _weight(sc, yf) / r_h
        prod = float(trapezoid(wf * s * gamma, yf))
        diss = float(trapezoid(wf * closures.dissipation(n2g, Tf, L, m), yf))
        r_E = float(wf[0])
    else:
        prod = diss = 0.0
        r_E = 1.0
    bed_sel = y < yE - 1e-12
    flux_bottom = -float(Q[0])
    if regime != "no-bed" and bed_sel.sum() >= 1 and T_E > 0:
        yb, ub, Tb, pb = with_interface(bed_sel, first=False)
        _, _, s, gamma = local(yb, Tb, pb)
        if sc.options.bed_energy == "kinetic":
            diss_bed = integrate_positive(closures.kinetic_bed_dissipation(pb, Tb, m), yb)
        else:
            # (15) with the uniform conductivity that carries the interface flux:
            # kappa_b T / lambda^2, kappa_b = -Q_E lambda / T_E.
            lam = sc.decay_length
            kappa = sc.interface.conductivity(Q_bed, T_E, lam)
            diss_bed = kappa / lam ** 2 * integrate_positive(Tb, yb)
        production_bed = integrate_positive(s * gamma, yb)
    else:
        diss_bed = production_bed = 0.0
    flux_bed = -Q_bed
    scale_f = max(abs(wall_supply) + abs(prod) + (abs(Q_fast) if regime == "no-bed" else 0.0),
                  1e-300)
    scale_b = max(abs(flux_bed), 1e-300)
    return dict(
        wall_supply=wall_supply, production_fast=prod, dissipation_fast=diss,
        flux_into_bed=flux_bed, flux_from_fast=-Q_fast, flux_bottom=flux_bottom,
        dissipation_bed=diss_bed,
        fast_imbalance=(wall_supply + prod - diss + r_E * Q_fast) / scale_f,
        bed_imbalance=(flux_bed - flux_bottom - diss_bed) / scale_b if flux_bed != 0 else math.nan,
        interface_jump=(Q_fast - Q_bed) / scale_b if flux_bed != 0 else 0.0,
        production_bed=production_bed, work_bed=res.S * u_E, work_wall=res.S * sc.V,
    )


#: Default closure tolerance of the energy budget, by method. The budget is
#: integrated from the result's profiles: the BVP's collocation mesh closes it
#: to ~1e-4; the finite-volume cell-centred profiles (spacing 0.1, a kink of Q
#: at the interface) to ~2.5e-3 at worst over the stress-test box.
ENERGY_TOL = {"bvp": 1e-3, "transient": 5e-3}


def check_invariants(res: SteadyState, energy_tol: float | None = None) -> list[str]:
    """Invariants every successful steady state must satisfy; returns the violations.

    u rises from 0 at the fixed wall (its slip (11) without bed) to the wall
    value; 0 < nu <= nu_c with nu_c - nu > 0 (its logarithm from p and ln T
    is finite; it is -inf where the Carnahan-Starling g0 jams nu at nu_c);
    T > 0 (ln T finite; T itself may underflow deep in a bed); S > 0; the
    energy budget closes within ``energy_tol`` (default :data:`ENERGY_TOL` of the result's method)
    in the fast flow and in the bed; the reported delta matches where nu
    crosses nu_E (within max(1e-3 delta, 0.02)).
    """
    if energy_tol is None:
        energy_tol = ENERGY_TOL.get(res.method, 1e-3)
    bad = []
    sc = res.scene
    m = sc.material
    if not (np.all(np.isfinite(res.u)) and np.all(np.isfinite(res.T))
            and np.all(np.isfinite(res.nu)) and np.all(np.isfinite(res.Q))):
        return ["non-finite profile values"]
    u_0 = sc.bottom.velocity
    if _regime(res) == "no-bed":
        # Richman's slip (11) at the fixed wall, with the local stress, pressure and T
        s_0 = float(sc.shear_stress(res.y[0], res.S))
        u_0 = float(sc.bottom.grain_velocity(sc.bottom.slip(s_0, res.T[0], res.p[0])))
    if abs(res.u[0] - u_0) > 1e-8 * sc.V + 1e-6 * abs(u_0):
        bad.append(f"u(0) = {res.u[0]:.3g} is not the fixed wall's {u_0:g}")
    if np.any(np.diff(res.u) < -1e-12 * sc.V):
        bad.append("u does not rise monotonically")
    if abs(res.u[-1] - (sc.V - res.u_slip)) > 1e-6 * sc.V:
        bad.append("u(h) differs from V - u_slip")
    gap = res.log_nu_gap                 # -inf where a g0 finite at nu_c jams nu there
    jammed = (gap == -np.inf) & (res.nu == m.nu_c) & (not G0_MODELS[m.g0].diverges)
    if not (np.all(res.nu > 0) and np.all(res.nu <= m.nu_c)
            and np.all(np.isfinite(gap) | jammed)):
        bad.append("nu outside (0, nu_c)")
    if not np.all(np.isfinite(res.log_T)):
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
