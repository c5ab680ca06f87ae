"""The model variants and the thin gaps by the finite-volume method, against the BVP (issue 12).

For each variant of :class:`granflow.ModelOptions` (the printed equations, the
curvilinear shear rate, the centrifugal pressure, both together, the kinetic
bed, the 2J prefactor of (7)), each closure set of ``variants_bvp.py`` (the radial
distribution functions and eps from friction) and each case of it (the paper's
planar case and the four annular cases of Fig. 9) it solves the scene by the
transient method (NumPy engine, from rest) and by the BVP, and records delta,
S, their differences and whether they agree to the transient benchmark's
tolerances (delta within max(1e-3 delta, 0.01), S within 1e-3), with the
invariants of the transient state and the times of both in the same run.

Thin gaps: h in {2, 3, 5, 8, 10}, V in {1, 2.5, 5, 7.5, 10}, both scenes: the
regime the transient reaches from rest, the BVP in each regime
(``regime="bed"`` and ``"no-bed"``), where both coexist, and the agreement
with the BVP state of the transient's regime (delta within 0.02, S within 2e-3).

Writes ``results/variants_transient.json`` next to this script and prints a summary.

    OPENBLAS_NUM_THREADS=1 python validation/variants_transient.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import granflow
from granflow import Annular, Planar
from granflow.solvers.diagnostics import check_invariants

sys.path.insert(0, str(Path(__file__).resolve().parent))
from variants_bvp import CASES, all_variants

RESULTS = Path(__file__).resolve().parent / "results" / "variants_transient.json"
THIN_H = (2.0, 3.0, 5.0, 8.0, 10.0)
THIN_V = (1.0, 2.5, 5.0, 7.5, 10.0)


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _timed(scene, **kw):
    t0 = time.perf_counter()
    res = granflow.solve(scene, **kw)
    return res, time.perf_counter() - t0


def variants_table():
    rows = []
    for variant, opts, mat in all_variants():
        for case, make in CASES.items():
            sc = make(opts, mat)
            tr, t_tr = _timed(sc, method="transient")
            ref, t_ref = _timed(sc, method="bvp")
            both = tr.success and ref.success
            dd = abs(tr.delta - ref.delta) if both else math.nan
            dS = abs(tr.S - ref.S) if both else math.nan
            rows.append(dict(
                variant=variant, case=case, transient_success=bool(tr.success),
                bvp_success=bool(ref.success), delta=_num(tr.delta), S=_num(tr.S),
                delta_bvp=_num(ref.delta), S_bvp=_num(ref.S), d_delta=_num(dd), d_S=_num(dS),
                agree=bool(both and dd <= max(1e-3 * ref.delta, 0.01) and dS <= 1e-3),
                invariants=check_invariants(tr) if tr.success else None,
                steps=tr.info.get("steps"), seconds=t_tr, seconds_bvp=t_ref,
                message=tr.message))
            r = rows[-1]
            print(f"{variant:24s} {case:22s} agree={r['agree']} d_delta={dd:.2e} d_S={dS:.2e} "
                  f"t={t_tr:.2f}s (bvp {t_ref:.2f}s)", flush=True)
    return rows


def thin_gap_table(hs=THIN_H, Vs=THIN_V):
    rows = []
    for kind, cls in (("planar", Planar), ("annular", Annular)):
        for h in hs:
            for V in Vs:
                sc = cls(h=h, V=V)
                tr, t_tr = _timed(sc, method="transient")
                refs = {reg: granflow.solve(sc, method="bvp", regime=reg) for reg in ("bed", "no-bed")}
                regime = tr.info.get("regime") if tr.success else None
                ref = refs.get(regime) if regime in refs else granflow.solve(sc, method="bvp")
                both = tr.success and ref.success
                dd = abs(tr.delta - ref.delta) if both else math.nan
                dS = abs(tr.S - ref.S) if both else math.nan
                rows.append(dict(
                    scene=kind, h=h, V=V, transient_success=bool(tr.success), regime=regime,
                    delta=_num(tr.delta), S=_num(tr.S),
                    bvp_bed=dict(success=bool(refs["bed"].success), delta=_num(refs["bed"].delta),
                                 S=_num(refs["bed"].S)),
                    bvp_no_bed=dict(success=bool(refs["no-bed"].success),
                                    delta=_num(refs["no-bed"].delta), S=_num(refs["no-bed"].S)),
                    coexist=bool(refs["bed"].success and refs["no-bed"].success),
                    d_delta=_num(dd), d_S=_num(dS),
                    agree=bool(both and dd <= 0.02 and dS <= 2e-3),
                    invariants=check_invariants(tr) if tr.success else None, seconds=t_tr))
                r = rows[-1]
                print(f"thin {kind:7s} h={h:<4g} V={V:<4g} {regime!s:8s} coexist={r['coexist']!s:5s} "
                      f"agree={r['agree']} d_delta={dd:.2e} d_S={dS:.2e}", flush=True)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a smaller thin-gap grid")
    args = ap.parse_args(argv)
    report = dict(variants=variants_table())
    report["thin_gaps"] = thin_gap_table(*(((3.0, 8.0), (2.5, 10.0)) if args.quick else ()))
    v, t = report["variants"], report["thin_gaps"]
    report["summary"] = dict(
        variants_agree=sum(r["agree"] for r in v), variants_n=len(v),
        variants_max_d_delta=max(r["d_delta"] or 0.0 for r in v),
        variants_max_d_S=max(r["d_S"] or 0.0 for r in v),
        variants_invalid=sum(bool(r["invariants"]) for r in v),
        thin_agree=sum(r["agree"] for r in t), thin_n=len(t),
        thin_max_d_delta=max(r["d_delta"] or 0.0 for r in t),
        thin_max_d_S=max(r["d_S"] or 0.0 for r in t),
        thin_invalid=sum(bool(r["invariants"]) for r in t),
        coexisting=[dict(scene=r["scene"], h=r["h"], V=r["V"], reached=r["regime"])
                    for r in t if r["coexist"]])
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(report, indent=1))
    print(json.dumps(report["summary"], indent=1))


if __name__ == "__main__":
    main()
