"""The closure sets under every model variant, by every method: the table behind the guide's page.

For each radial distribution function (``Material(g0=...)``) and each model
variant of :class:`granflow.ModelOptions` (printed, kinetic bed, centrifugal
pressure, curvilinear shear rate, 2J prefactor; the annular-only options in the
annular scene only) at the paper's planar and annular cases:

* the BVP and the transient solver (NumPy engine, from rest), their difference
  against the transient benchmark's tolerances (delta within max(1e-3 delta,
  0.01), S within 1e-3) and the invariants of both states;
* with the printed options, the stability of the BVP state by the sharp model
  and of the transient state by the finite-volume model (the leading rate of
  each and their ratio);
* the inversion of the normal balance (2): the relative error of nu_c - nu over
  decades of nu_c - nu, against 50-digit references (:mod:`decimal`).

Writes ``results/closures_matrix.json`` next to this script and prints a summary.

    OPENBLAS_NUM_THREADS=1 python validation/closures_matrix.py
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from decimal import Decimal, getcontext
from pathlib import Path

import numpy as np

import granflow
from granflow import ANNULAR_PAPER, PLANAR_PAPER, Annular, ModelOptions, Planar
from granflow.physics import closures
from granflow.physics.radial import G0_NAMES, NU_FREEZING
from granflow.solvers.diagnostics import check_invariants
from granflow.studies import state_stability

RESULTS = Path(__file__).resolve().parent / "results" / "closures_matrix.json"
OPTIONS = {"printed": {}, "kinetic": dict(bed_energy="kinetic"),
           "centrifugal": dict(pressure="centrifugal"), "curvilinear": dict(shear_rate="curvilinear"),
           "2J": dict(correlation_prefactor="2J")}
ANNULAR_ONLY = ("centrifugal", "curvilinear")


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


def scene(kind, g0, opts):
    base, cls = (PLANAR_PAPER, Planar) if kind == "planar" else (ANNULAR_PAPER, Annular)
    return cls(material=base.replace(g0=g0), options=ModelOptions(**opts))


def matrix():
    rows = []
    for g0 in G0_NAMES:
        for name, opts in OPTIONS.items():
            for kind in ("planar", "annular"):
                if kind == "planar" and name in ANNULAR_ONLY:
                    continue
                sc = scene(kind, g0, opts)
                t0 = time.perf_counter()
                b = granflow.solve(sc, method="bvp")
                t1 = time.perf_counter()
                t = granflow.solve(sc, method="transient")
                t2 = time.perf_counter()
                both = b.success and t.success
                dd, dS = (abs(t.delta - b.delta), abs(t.S - b.S)) if both else (math.nan, math.nan)
                row = dict(g0=g0, options=name, scene=kind, bvp_success=bool(b.success),
                           transient_success=bool(t.success), delta=_num(b.delta), S=_num(b.S),
                           delta_transient=_num(t.delta), S_transient=_num(t.S),
                           d_delta=_num(dd), d_S=_num(dS),
                           agree=bool(both and dd <= max(1e-3 * b.delta, 0.01) and dS <= 1e-3),
                           invariants_bvp=check_invariants(b) if b.success else None,
                           invariants_transient=check_invariants(t) if t.success else None,
                           seconds_bvp=t1 - t0, seconds_transient=t2 - t1)
                if name == "printed" and both:
                    sh, fv = state_stability(b, method="sharp"), state_stability(t, method="fv")
                    row["stability"] = dict(
                        sharp=_num(sh.growth_rate) if sh.success else None, sharp_verdict=sh.verdict,
                        fv=_num(fv.growth_rate) if fv.success else None, fv_verdict=fv.verdict,
                        ratio=_num(fv.growth_rate / sh.growth_rate)
                        if sh.success and fv.success else None)
                rows.append(row)
                print(f"{g0:20s} {name:12s} {kind:8s} agree={row['agree']} d_delta={dd:.2e} "
                      f"d_S={dS:.2e}" + (f" rates {row['stability']}" if "stability" in row else ""),
                      flush=True)
    return rows


def inversion_accuracy():
    """max relative error of nu_c - nu and of nu over decades of nu_c - nu, per g0."""
    getcontext().prec = 60
    nu_c, nu_f = Decimal("0.587"), Decimal(NU_FREEZING)

    def cs(v):
        return (2 - v) / (2 * (1 - v) ** 3)

    def n2g(name, d):
        v = nu_c - d
        g = {"paper": lambda: 2 / d, "carnahan-starling": lambda: cs(v),
             "torquato": lambda: cs(v) if v < nu_f else cs(nu_f) * (nu_c - nu_f) / d,
             "chialvo-sundaresan": lambda: cs(v) + Decimal("0.58") * v * v / d ** Decimal("1.5")}
        return v * v * g[name]()

    out = {}
    decades = [10.0 ** -k for k in range(1, 301, 3)] + [0.5, 0.3, 0.2]
    for name in G0_NAMES:
        m = PLANAR_PAPER.replace(g0=name)
        e = Decimal(m.e)
        rows = []
        for dnu in sorted(decades, reverse=True):
            if name == "carnahan-starling" and dnu < 1e-12:
                continue      # jammed at nu_c for nu_c - nu below the root's (checked in the tests)
            d = Decimal(dnu)
            log_T = float(-(2 * (1 + e) * n2g(name, d)).ln())
            nu, gap, log_gap = closures.nu_from_log_temperature(1.0, log_T, m)
            # under Carnahan-Starling g0 is regular at nu_c: nu_c - nu is not needed and is as
            # ill-conditioned in p/T as any difference (only nu is compared)
            rel_gap = (None if name == "carnahan-starling" else
                       float(abs(Decimal(float(gap)) - d) / d) if gap > 0
                       else abs(float(log_gap) - float(d.ln())))
            rows.append(dict(dnu=dnu, rel_gap=rel_gap,
                             rel_nu=float(abs(Decimal(float(nu)) - (nu_c - d)) / (nu_c - d))))
        gaps = [r["rel_gap"] for r in rows if r["rel_gap"] is not None]
        out[name] = dict(max_rel_gap=max(gaps) if gaps else None,
                         max_rel_nu=max(r["rel_nu"] for r in rows), points=len(rows), rows=rows)
        print(f"inversion {name:20s} max rel. error of nu {out[name]['max_rel_nu']:.2e}"
              + (f", of nu_c - nu {out[name]['max_rel_gap']:.2e}" if gaps else "")
              + f" over {len(rows)} decades", flush=True)
    return out


def main() -> int:
    t0 = time.perf_counter()
    report = dict(description="closure sets under the model variants, by every method",
                  environment=dict(granflow=granflow.__version__,
                                   load_average=list(os.getloadavg())
                                   if hasattr(os, "getloadavg") else None))
    report["inversion"] = inversion_accuracy()
    rows = matrix()
    report["matrix"] = rows
    stab = [r["stability"] for r in rows if "stability" in r]
    report["summary"] = dict(
        states=len(rows), agree=sum(r["agree"] for r in rows),
        max_d_delta=max(r["d_delta"] or 0.0 for r in rows),
        max_d_S=max(r["d_S"] or 0.0 for r in rows),
        invalid=sum(bool(r["invariants_bvp"]) or bool(r["invariants_transient"]) for r in rows),
        stability_pairs=len(stab),
        stability_max_rate_difference=max(abs(s["ratio"] - 1) for s in stab if s["ratio"]),
        inversion_max_rel_gap=max(v["max_rel_gap"] for v in report["inversion"].values()
                                  if v["max_rel_gap"] is not None),
        inversion_max_rel_nu=max(v["max_rel_nu"] for v in report["inversion"].values()))
    report["seconds"] = time.perf_counter() - t0
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps(report["summary"], indent=1))
    print(f"wrote {RESULTS.name} in {report['seconds']:.0f} s")
    s = report["summary"]
    return 0 if s["agree"] == s["states"] and not s["invalid"] else 1


if __name__ == "__main__":
    np.seterr(all="ignore")
    sys.exit(main())
