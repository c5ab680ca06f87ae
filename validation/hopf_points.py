"""Where the leading rate crosses zero along the paper's branches, and how converged that is.

For the paper's planar (h = 70, g = 0.05) and annular (h = 50) scenes:

1. **Hopf point (velocity-driven wall).** ``granflow.branch`` with
   ``stability=True`` over a narrow range around the fold locates the point
   above the fold where the complex pair born from two real eigenvalues turns
   stable, at tolerances ``crossing_tol`` = 1e-4 ... 1e-8 in V. Each result is
   compared with two independent determinations: Brent's method on the sharp
   leading rate at a higher resolution (n = 24, checked at 36, against the
   default 16 and 24) on BVP states with delta prescribed at tol 1e-10
   (xtol 1e-10 in delta); and the crossing that the branch finds with the
   finite-volume verdicts (``stability="fv"``: another discretisation of the
   same continuum).
2. **Real crossing (stress-driven wall).** The same at the minimum of S, where
   the stress-driven rate crosses zero through a real eigenvalue: the
   verdict of the refined minimum of S (marginal: its rate lies within the
   change of the rate over where the minimum may lie), the crossing, and
   the independent root (Brent at n = 24 on tol-1e-10 states) and minimum of S
   (bounded Brent on S(delta) at tol 1e-10).

    python validation/hopf_points.py            # about 3 minutes on an idle machine

writes ``validation/results/hopf_points.json`` (read by the validation report).
"""

from __future__ import annotations

import datetime
import json
import os
import sys
import time
from pathlib import Path

from scipy.optimize import brentq, minimize_scalar

import granflow as gf
from granflow.solvers.sharp import sharp_stability
from granflow.studies.branches.crossings import CROSSING_TOL

# ---- parameters -------------------------------------------------------------------------
SCENES = {"planar": gf.Planar(h=70, g=0.05), "annular": gf.Annular(h=50)}
NEAR_FOLD = {"planar": (0.418, 0.421), "annular": (0.376, 0.379)}     # V ranges around the fold
NEAR_S_MIN = {"planar": (0.69, 0.71), "annular": (0.565, 0.58)}
TOLERANCES = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8)      # must hold the default, CROSSING_TOL
N_REF = 24                        # Chebyshev degree of the independent root (checked at 1.5 N)
BVP_TOL = 1e-10
OUT = Path(__file__).resolve().parent / "results" / "hopf_points.json"


def _progress(msg):
    print(msg, file=sys.stderr, flush=True)


def independent_root(scene, drive, lo, hi):
    """Brent on the sharp leading rate at degree N_REF, on BVP states with delta prescribed."""
    cache = {}

    def rate(d):
        if d not in cache:
            st = gf.solve_bvp(scene, delta=d, tol=BVP_TOL)
            cache[d] = sharp_stability(st, drive=drive, n=N_REF)
        return cache[d].growth_rate
    d = brentq(rate, lo, hi, xtol=1e-10)
    st = gf.solve_bvp(scene, delta=d, tol=BVP_TOL)
    r = cache.get(d) or sharp_stability(st, drive=drive, n=N_REF)
    lead = r.leading_eigenvalue
    return dict(delta=d, V=float(st.V), S=float(st.S), frequency=abs(lead.imag),
                rate_error=r.rate_error, evaluations=len(cache))


def crossing_record(c, ref):
    d = c.to_dict()
    d.update(dV_to_reference=c.V - ref["V"], ddelta_to_reference=c.delta - ref["delta"],
             within_accuracy=bool(abs(c.V - ref["V"]) <= c.accuracy + 1e-10))
    return d


def hopf(name, scene):
    lo, hi = NEAR_FOLD[name]
    out = dict(range=[lo, hi], tolerances=[])
    _progress(f"{name}: Hopf point at tolerances {TOLERANCES}")
    default = None                  # the branch at the default tolerance
    for tol in TOLERANCES:
        t0 = time.perf_counter()
        b = gf.branch(scene, lo, hi, probe=0, zero_points=2, stability=True, crossing_tol=tol)
        hp = [c for c in b.hopf_points if c.kind == "hopf"]
        if tol == CROSSING_TOL:
            default = b
        out["tolerances"].append(dict(tol=tol, seconds=time.perf_counter() - t0,
                                      crossings=[c.to_dict() for c in b.hopf_points],
                                      hopf=hp[0].to_dict() if hp else None))
    f = default.fold_points[0]
    hp0 = next(c for c in default.hopf_points if c.kind == "hopf")
    _progress(f"{name}: independent root at n = {N_REF}")
    ref = independent_root(scene, "velocity", f.delta + 0.5 * (hp0.delta - f.delta),
                           hp0.delta + 2 * (hp0.delta - f.delta))
    out["reference"] = ref
    for row in out["tolerances"]:
        h = row["hopf"]
        if h:
            h.update(dV_to_reference=h["V"] - ref["V"], ddelta_to_reference=h["delta"] - ref["delta"],
                     within_accuracy=bool(abs(h["V"] - ref["V"]) <= h["accuracy"] + 1e-10))
    _progress(f"{name}: the crossing with finite-volume verdicts")
    bfv = gf.branch(scene, lo, hi, probe=0, zero_points=2, stability="fv")
    fv = [c for c in bfv.hopf_points if c.kind == "hopf"]
    out["fv"] = crossing_record(fv[0], ref) if fv else None
    out["fold"] = f.to_dict()
    out["stability_ranges"] = default.stability_ranges()
    return out


def s_minimum(name, scene):
    lo, hi = NEAR_S_MIN[name]
    _progress(f"{name}: the minimum of S under a stress-driven wall")
    b = gf.branch(scene, lo, hi, probe=0, zero_points=2, stability=True, drive="stress")
    (f,) = [f for f in b.folds if f.kind == "S_min"]
    v = b.info["stability"][b.kinds.index("S_min")]
    cross = [c for c in b.hopf_points if c.kind == "real"]
    m = minimize_scalar(lambda d: gf.solve_bvp(scene, delta=d, tol=BVP_TOL).S,
                        bounds=(f.delta - 0.05, f.delta + 0.05), method="bounded",
                        options=dict(xatol=1e-7))
    ref = independent_root(scene, "stress", f.delta - 0.05, f.delta + 0.05)
    return dict(range=[lo, hi], S_min=f.to_dict(),
                S_min_verdict={k: v.get(k) for k in ("verdict", "growth_rate", "rate_error",
                                                      "location_uncertainty", "rate_uncertainty")},
                crossing=crossing_record(cross[0], ref) if cross else None,
                reference=ref, S_min_reference=dict(delta=float(m.x), S=float(m.fun)),
                stability_ranges=b.stability_ranges())


# ---- computation (module level) -----------------------------------------------------------
t_start = time.perf_counter()
load0 = os.getloadavg()[0]
results = {name: dict(hopf=hopf(name, sc), stress=s_minimum(name, sc))
           for name, sc in SCENES.items()}
data = dict(scenes=results, n_reference=N_REF, bvp_tol=BVP_TOL,
            seconds=time.perf_counter() - t_start, load_average=[load0, os.getloadavg()[0]],
            written_utc=datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
            version=gf.__version__)

if __name__ == "__main__":
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(data, indent=1, allow_nan=False))
    for name, r in results.items():
        h, s = r["hopf"], r["stress"]
        ref = h["reference"]
        print(f"{name}: fold V = {h['fold']['V']:.9f}; independent Hopf point V = {ref['V']:.10f}, "
              f"delta = {ref['delta']:.7f}, frequency {ref['frequency']:.5g}")
        for row in h["tolerances"]:
            c = row["hopf"]
            print(f"  tol {row['tol']:.0e}: V = {c['V']:.10f} +- {c['accuracy']:.1e} "
                  f"(off by {c['dV_to_reference']:+.1e}; {c['evaluations']} evaluations, "
                  f"{row['seconds']:.1f} s)")
        if h["fv"]:
            print(f"  fv: V = {h['fv']['V']:.10f} (off by {h['fv']['dV_to_reference']:+.1e})")
        c = s["crossing"]
        print(f"  stress: minimum of S at delta = {s['S_min']['delta']:.7f} (+- "
              f"{s['S_min']['location_accuracy']:.1e}; independent {s['S_min_reference']['delta']:.7f})"
              f", verdict {s['S_min_verdict']['verdict']} (rate {s['S_min_verdict']['growth_rate']:.2e}"
              f" +- {s['S_min_verdict']['rate_uncertainty']:.1e}); real crossing at V = "
              f"{c['V']:.10f} +- {c['accuracy']:.1e}, independent {s['reference']['V']:.10f}")
    print(f"{data['seconds']:.0f} s; load {load0:.2f} to {data['load_average'][1]:.2f}")
