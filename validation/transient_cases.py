"""The cases of the transient benchmarks and of the stored reference values.

:func:`sweep_cases` is the accuracy sweep of ``bench_transient.py`` (both
paper sets, large gravity, deep gaps, the delta = 0 states);
:data:`SPEED_CASES` the two cases its speed is measured on (the paper's
planar and annular flows at the default resolution, with the neighbouring
V of the warm start); :data:`ACCEPTANCE` the lower-segment states of the
stability study whose finite-volume verdicts the speed work must leave
unchanged, and :func:`acceptance_state` the BVP state at each;
:func:`errors` and :func:`passed` compare a transient result with the BVP
(the sweep's criteria).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from granflow.scenes import Annular, Planar
from granflow.solvers.bvp.bed_profiles import bed_profiles, no_fast_flow_state
from granflow.solvers.bvp.fast_layer import FastLayer

__all__ = ["sweep_cases", "SPEED_CASES", "ACCEPTANCE", "STABILITY_SCENES", "acceptance_state",
           "reference_profiles", "errors", "passed"]

#: The paper's two cases at the default resolution, and the V of the warm start.
SPEED_CASES = ((Planar(h=70, V=2.0, g=0.05), 1.9), (Annular(h=50, V=2.5), 2.4))

#: Lower-segment acceptance points of the stability study (V per scene).
ACCEPTANCE = {"planar": (0.42249, 0.42774, 0.43689), "annular": (0.37803, 0.38101)}

#: The scenes of the stability study.
STABILITY_SCENES = {"planar": Planar(h=70, g=0.05), "annular": Annular(h=50)}


def acceptance_state(kind: str, V: float):
    """The lower-segment BVP state (the smallest delta > 0) of a scene at V."""
    from granflow.studies import states_at
    states = [s for s in states_at(STABILITY_SCENES[kind].with_V(V)) if s.delta > 0]
    return min(states, key=lambda s: s.delta)


def sweep_cases(quick: bool):
    """(label, scene) of the accuracy sweep; ``quick`` keeps a subset."""
    cases = []
    Vs = (0.7, 2.0, 5.0) if quick else (0.7, 1.0, 2.0, 3.0, 5.0)
    for V in Vs:
        cases.append(("planar", Planar(h=70, V=V, g=0.05)))
    for g in ((0.5,) if quick else (0.1, 0.2, 0.5)):
        for V in ((2.0,) if quick else (0.7, 2.0, 5.0)):
            cases.append(("planar", Planar(h=70, V=V, g=g)))
    for h in ((30, 200) if quick else (30, 50, 100, 200)):
        cases.append(("planar", Planar(h=h, V=2.0, g=0.05)))
    for V in ((0.7, 2.5, 5.0) if quick else (0.7, 1.0, 2.5, 3.5, 5.0)):
        cases.append(("annular", Annular(h=50, V=V)))
    for h in ((30, 200) if quick else (30, 100, 200)):
        cases.append(("annular", Annular(h=h, V=2.5)))
    if not quick:
        cases.append(("annular", Annular(h=200, V=5.0)))
        cases.append(("planar", Planar(h=200, V=5.0, g=0.05)))
    for g in ((50.0,) if quick else (5.0, 20.0, 50.0, 100.0)):
        cases.append(("high g", Planar(h=70, V=2.0, g=g)))
    for h in ((2000.0,) if quick else (1000.0, 1300.0, 2000.0, 1.0e4)):
        cases.append(("deep gap", Planar(h=h, V=2.0, g=0.05)))
        cases.append(("deep gap", Annular(h=h, V=2.5)))
    cases.append(("delta=0", Planar(h=70, V=0.2, g=0.05)))
    for h in (4, 7, 10):
        cases.append(("delta=0 (Fig. 7)", Planar(h=h, V=0.0015, g=0.24)))
    return cases


def reference_profiles(ref, y):
    """u and ln T of a BVP solution at heights y, without interpolating the bed.

    The bed is evaluated from its analytic profile (17)-(19)/(27)-(29) with the
    BVP's delta and S, the fast layer by cubic interpolation of the BVP nodes.
    """
    sc = ref.scene
    y = np.asarray(y, dtype=float)
    if ref.delta <= 0 or "fast_layer" not in ref.info:
        st = no_fast_flow_state(sc, y)
        return st["u"], np.log(st["T"])
    fl = ref.info["fast_layer"]
    yE = sc.h - ref.delta
    T_E, _, Q_E = FastLayer(sc).interface_values(ref.delta, ref.S)
    u = np.empty_like(y)
    lnT = np.empty_like(y)
    bed = y < yE
    ub, _, Tb, _ = bed_profiles(sc, y[bed], ref.delta, ref.S, T_E, Q_E)
    u[bed], lnT[bed] = ub, np.log(Tb)
    yf = sc.h - ref.delta * (1.0 - fl["x"])
    u[~bed] = CubicSpline(yf, fl["y"][1])(y[~bed])
    lnT[~bed] = CubicSpline(yf, fl["y"][0])(y[~bed])
    return u, lnT


def errors(res, ref):
    """Errors of a transient result against a BVP state: delta, S, u (fast, bed), ln T (fast)."""
    sc = res.scene
    V = sc.V
    u_ref, lnT_ref = reference_profiles(ref, res.y)
    fast = res.y >= sc.h - ref.delta
    e_fast = float(np.max(np.abs(res.u[fast] - u_ref[fast])) / V) if fast.any() else 0.0
    bed = ~fast & (u_ref > 1e-6 * V)
    e_bed = float(np.max(np.abs(res.u[bed] / u_ref[bed] - 1.0))) if bed.any() else 0.0
    e_T = float(np.max(np.abs(np.log(res.T[fast]) - lnT_ref[fast]))) if fast.any() else 0.0
    return dict(delta=abs(res.delta - ref.delta), S=abs(res.S / ref.S - 1.0), u_fast=e_fast,
                u_bed=e_bed, lnT_fast=e_T)


def passed(res, ref, e):
    """Whether a transient result meets the sweep's criteria against the BVP state ``ref``."""
    tol_d = max(1e-3 * ref.delta, 0.01)
    return bool(res.success and e and e["delta"] <= tol_d and e["S"] <= 1e-3
                and e["u_fast"] <= 1e-3 and e["u_bed"] <= 1e-2)
