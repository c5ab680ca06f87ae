"""The model variants and the thin gaps by the BVP (issue 12): the numbers of the report.

Measures, with the BVP reference, for each variant of :class:`granflow.ModelOptions`
(the printed equations, the curvilinear shear rate, the centrifugal pressure,
both together, the kinetic bed, the 2J prefactor of (7)) and each closure set of
the literature (:data:`CLOSURES`: the radial distribution functions
``Material(g0=...)`` and eps from the friction mu = 0.5, ``Material.from_friction``):

* delta and S at the paper's cases (planar h = 70, V = 2, g = 0.05; the four
  annular cases of Fig. 9), with the invariants of each state;
* the onset velocity (threshold) of each variant in both scenes, against the
  paper's 0.25 (planar) and 0.1 (annular);
* the branch delta(V), S(V) over V in [0.3, 10] by :func:`granflow.branch`
  (h = 70 planar, h = 50 annular): folds, and whether delta or S has an
  interior maximum (the paper's annular maximum near V = 2.5);
* the curvilinear difference from the printed model at fixed delta for h from
  50 to 1e4 (it falls as 1/h);
* thin gaps: delta(V) and S(V) at h = 3, 5, 8 in both scenes across the change
  of regime (a bed / no bed), V_fill, the states on both sides and the jump;
  and a grid h in [2, 10], V up to 10, both scenes, that must converge.

Writes ``results/variants_bvp.json`` next to this script and prints a summary.

    python validation/variants_bvp.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

import granflow
from granflow import ANNULAR_PAPER, PLANAR_PAPER, Annular, ModelOptions, Planar
from granflow.solvers.bvp.solve import FILL_FRACTION, _fill_velocity
from granflow.solvers.diagnostics import check_invariants

RESULTS = Path(__file__).resolve().parent / "results" / "variants_bvp.json"

VARIANTS = {
    "printed": {},
    "curvilinear": dict(shear_rate="curvilinear"),
    "centrifugal": dict(pressure="centrifugal"),
    "curvilinear+centrifugal": dict(shear_rate="curvilinear", pressure="centrifugal"),
    "kinetic": dict(bed_energy="kinetic"),
    "2J": dict(correlation_prefactor="2J"),
}
#: The closure sets: changes of the paper's material sets (the printed options).
CLOSURES = {
    "g0 carnahan-starling": dict(g0="carnahan-starling"),
    "g0 torquato": dict(g0="torquato"),
    "g0 chialvo-sundaresan": dict(g0="chialvo-sundaresan"),
    "eps from mu=0.5": dict(mu=0.5, eps_rule="chialvo-sundaresan"),
}


def _mat(base, changes):
    return base.replace(**changes) if changes else base


CASES = {
    "planar h70 V2 g0.05": lambda o, m=None: Planar(options=o, material=_mat(PLANAR_PAPER, m)),
    "annular h50 V2.5": lambda o, m=None: Annular(options=o, material=_mat(ANNULAR_PAPER, m)),
    "annular h100 V2.5": lambda o, m=None: Annular(h=100.0, options=o,
                                                  material=_mat(ANNULAR_PAPER, m)),
    "annular h200 V2.5": lambda o, m=None: Annular(h=200.0, options=o,
                                                  material=_mat(ANNULAR_PAPER, m)),
    "annular h50 V1": lambda o, m=None: Annular(V=1.0, options=o, material=_mat(ANNULAR_PAPER, m)),
}


def all_variants():
    """(name, ModelOptions, material changes) of every variant, then of every closure set."""
    return ([(n, ModelOptions(**o), None) for n, o in VARIANTS.items()]
            + [(n, ModelOptions(), m) for n, m in CLOSURES.items()])
PAPER_THRESHOLD = {"planar": 0.25, "annular": 0.1}


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


def cases_table():
    rows = []
    for name, opt, mat in all_variants():
        for case, make in CASES.items():
            sc = make(opt, mat)
            t0 = time.perf_counter()
            r = granflow.solve(sc)
            rows.append(dict(variant=name, case=case, success=bool(r.success), delta=_num(r.delta),
                             S=_num(r.S), u_slip=_num(r.u_slip), regime=r.info.get("regime"),
                             seconds=time.perf_counter() - t0,
                             violations=check_invariants(r) if r.success else None,
                             message=r.message))
    return rows


def thresholds():
    out = []
    for name, opt, mat in all_variants():
        for kind, cls, base in (("planar", Planar, PLANAR_PAPER), ("annular", Annular, ANNULAR_PAPER)):
            V_on = granflow.onset_velocity(cls(options=opt, material=_mat(base, mat)))
            out.append(dict(variant=name, scene=kind, onset=_num(V_on),
                            paper=PAPER_THRESHOLD[kind]))
    return out


def _interior_max(V, x):
    """The largest x on the upper fast branch for V >= 1 (away from the onset and the fold),
    and whether it lies inside the traced range rather than at its end."""
    keep = V >= 1.0
    V, x = V[keep], x[keep]
    i = int(np.argmax(x))
    return dict(V=float(V[i]), value=float(x[i]), interior=bool(0 < i < len(x) - 1))


def branches(V_max):
    out = []
    for name, opt, mat in all_variants():
        for kind, cls, base in (("planar", Planar, PLANAR_PAPER), ("annular", Annular, ANNULAR_PAPER)):
            sc = cls(options=opt, material=_mat(base, mat))
            t0 = time.perf_counter()
            br = granflow.branch(sc, 0.3, V_max)
            V, d, S = (np.asarray(a, dtype=float) for a in (br.V, br.delta, br.S))
            fast = d > 0
            # the upper fast branch: from its largest-V end back to the fold (or the onset)
            order = np.argsort(V[fast])
            Vf, df, Sf = V[fast][order], d[fast][order], S[fast][order]
            upper = Vf >= (max(f.V for f in br.fold_points) if br.fold_points else 0.0)
            out.append(dict(
                variant=name, scene=kind, seconds=time.perf_counter() - t0, points=int(V.size),
                V_min=float(V.min()), V_max=float(V.max()),
                folds=[dict(V=f.V, delta=f.delta, S=f.S) for f in br.fold_points],
                onset=_num(br.onset.no_fast_end) if br.onset is not None else None,
                max_delta=_interior_max(Vf[upper], df[upper]),
                max_S=_interior_max(Vf[upper], Sf[upper]),
                curve=dict(V=V.tolist(), delta=d.tolist(), S=S.tolist())))
    return out


def curvilinear_limit():
    rows = []
    for h in (50.0, 100.0, 200.0, 500.0, 1000.0, 3000.0, 1e4):
        a = granflow.solve_bvp(Annular(h=h), delta=5.0)
        b = granflow.solve_bvp(Annular(h=h, options=ModelOptions(shear_rate="curvilinear")),
                               delta=5.0)
        dV = b.info["V"] / a.info["V"] - 1
        dS = b.S / a.S - 1
        rows.append(dict(h=h, V_printed=a.info["V"], V_curvilinear=b.info["V"], S_printed=a.S,
                         S_curvilinear=b.S, dV=dV, dS=dS, h_dV=h * dV, h_dS=h * dS))
    return dict(delta=5.0, rows=rows)


def thin_curve(kind, h, Vs):
    """delta(V), S(V) by V-continuation (warm starts), with the regime of each point."""
    cls = Planar if kind == "planar" else Annular
    pts, prev = [], None
    for V in Vs:
        r = granflow.solve(cls(h=h, V=float(V)), guess=prev)
        if not r.success:
            r = granflow.solve(cls(h=h, V=float(V)))
        pts.append(dict(V=float(V), success=bool(r.success), delta=_num(r.delta), S=_num(r.S),
                        regime=r.info.get("regime"),
                        nu_max=_num(np.max(r.nu)) if r.success else None))
        prev = r if r.success else None
    return pts


def regime_change(kind, h):
    """The states on both sides of V_fill, and the lower end of the state without bed."""
    cls = Planar if kind == "planar" else Annular
    opts = granflow.solvers.BVPOptions()
    V_fill = _fill_velocity(cls(h=h), opts)
    out = dict(scene=kind, h=h, V_fill=_num(V_fill), fill_fraction=FILL_FRACTION)
    if not math.isfinite(V_fill):
        return out
    bed = granflow.solve_bvp(cls(h=h), delta=FILL_FRACTION * h)
    nobed = granflow.solve(cls(h=h, V=V_fill), regime="no-bed")
    out.update(bed=dict(delta=bed.delta, S=bed.S, V=bed.info["V"]),
               no_bed=dict(success=bool(nobed.success), delta=_num(nobed.delta), S=_num(nobed.S),
                           nu_max=_num(np.max(nobed.nu)) if nobed.success else None))
    if nobed.success:
        out["jump"] = dict(delta=h - bed.delta, S=nobed.S - bed.S, S_relative=nobed.S / bed.S - 1)
    # the lowest V at which the state without bed has nu < nu_E everywhere: down by factors
    # of 0.8 until it fails, then bisection
    def exists(V):
        return granflow.solve(cls(h=h, V=V), regime="no-bed").success

    hi = V_fill
    lo = 0.8 * hi
    while lo > 0.05 and exists(lo):
        hi, lo = lo, 0.8 * lo
    if lo <= 0.05:
        out["no_bed_lower_end"] = None
        return out
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if exists(mid):
            hi = mid
        else:
            lo = mid
        if hi - lo < 1e-4 * hi:
            break
    out["no_bed_lower_end"] = hi
    return out


def thin_grid(hs, Vs):
    rows = []
    for kind, cls in (("planar", Planar), ("annular", Annular)):
        for h in hs:
            for V in Vs:
                t0 = time.perf_counter()
                r = granflow.solve(cls(h=float(h), V=float(V)))
                bad = check_invariants(r) if r.success else None
                rows.append(dict(scene=kind, h=float(h), V=float(V), success=bool(r.success),
                                 valid=bool(r.success and not bad), regime=r.info.get("regime"),
                                 delta=_num(r.delta), S=_num(r.S),
                                 seconds=time.perf_counter() - t0,
                                 message=None if r.success and not bad else (r.message, bad)))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer points (a check of the script)")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    report = dict(description="model variants and thin gaps by the BVP",
                  environment=dict(granflow=granflow.__version__,
                                   load_average=list(os.getloadavg())
                                   if hasattr(os, "getloadavg") else None))
    report["cases"] = cases_table()
    report["thresholds"] = thresholds()
    report["branches"] = branches(3.0 if args.quick else 10.0)
    report["curvilinear_limit"] = curvilinear_limit()
    Vs = np.geomspace(0.3, 10.0, 12 if args.quick else 40)
    report["thin_curves"] = [dict(scene=k, h=h, points=thin_curve(k, h, np.geomspace(
        0.3, 30.0 if k == "annular" else 10.0, 12 if args.quick else 50)))
        for k in ("planar", "annular") for h in (3.0, 5.0, 8.0)]
    report["regime_change"] = [regime_change(k, h) for k in ("planar", "annular")
                               for h in (3.0, 5.0, 8.0)]
    hs = [2.0, 5.0, 10.0] if args.quick else [2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]
    grid = thin_grid(hs, Vs)
    report["thin_grid"] = dict(n=len(grid), converged=sum(r["valid"] for r in grid), rows=grid)
    report["seconds"] = time.perf_counter() - t0

    print(f"{'variant':24s} {'case':22s} {'delta':>9s} {'S':>8s}  ok")
    for r in report["cases"]:
        print(f"{r['variant']:24s} {r['case']:22s} {r['delta'] or math.nan:9.4f} "
              f"{r['S'] or math.nan:8.4f}  {r['success'] and not r['violations']}")
    print("\nonset velocities (paper: planar 0.25, annular 0.1):")
    for r in report["thresholds"]:
        print(f"  {r['variant']:24s} {r['scene']:8s} {r['onset'] or math.nan:.4f}")
    print("\nbranches over V in [0.3, 10]:")
    for b in report["branches"]:
        print(f"  {b['variant']:24s} {b['scene']:8s} V {b['V_min']:.3g}..{b['V_max']:.3g} "
              f"folds {[round(f['V'], 4) for f in b['folds']]} max delta at V = "
              f"{b['max_delta']['V']:.3g} ({'interior' if b['max_delta']['interior'] else 'end'}),"
              f" max S at V = {b['max_S']['V']:.3g} "
              f"({'interior' if b['max_S']['interior'] else 'end'})")
    print("\ncurvilinear - printed at delta = 5:")
    for r in report["curvilinear_limit"]["rows"]:
        print(f"  h = {r['h']:7g}  dV = {r['dV']:+.3e} (h dV = {r['h_dV']:+.4f})  "
              f"dS = {r['dS']:+.3e} (h dS = {r['h_dS']:+.4f})")
    print("\nchange of regime at h = 3, 5, 8:")
    for r in report["regime_change"]:
        print(f"  {r}")
    g = report["thin_grid"]
    print(f"\nthin-gap grid: {g['converged']}/{g['n']} converged with valid invariants")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(report, indent=1) + "\n")
    print(f"wrote {RESULTS.name} in {report['seconds']:.0f} s")
    return 0 if g["converged"] == g["n"] else 1


if __name__ == "__main__":
    sys.exit(main())
