"""Benchmark: one stability verdict, and a branch of about 100 points with verdicts.

Run::

    python validation/bench_branch.py            # both paper scenes, both methods
    python validation/bench_branch.py --json     # one JSON object on stdout
    python validation/bench_branch.py --method fv --no-verdicts

1. **One verdict.** At the lower-segment acceptance points of issue 9
   (planar h = 70, g = 0.05: V = 0.42249, 0.42774, 0.43689; annular h = 50:
   V = 0.37803, 0.38101) and at one upper-branch state of each scene, the
   time of ``point_stability`` at the default settings, per method and drive
   (best of --repeat), against the time of the cold BVP solve of the same
   state in the same run (the ratio is what carries over between machines).
   The issue's target: <= 1 s per verdict.
2. **A branch.** For each paper scene the branch over V in [0.05, 6] is traced
   with a step chosen so that the fast branch has about 100 points, with the
   verdicts of each method and the crossings of zero by the leading rate
   (Hopf points); the script prints the wall time of the trace and of the
   verdicts, the time per point and its ratio to a cold BVP solve at V = 1
   timed in the same run (before and after the branch), the 1-minute load
   average at the start and the end, the number of points and BVP solves,
   the folds, the onset, where delta decreases with V and the stability
   ranges. The issue's target: <= 60 s for 100 points with verdicts.

3. **The summary** (one run, the 1-minute load at its start and end): the
   median cold BVP solve of the verdict states, each method's median verdict
   and its ratio to it (the median of the per-state ratios), and per scene
   the branch with each method's verdicts against the branch without them
   (traced in the same run), and against its own trace (its time less that
   of its verdicts: the branch without verdicts takes 3.4 to 4.8 s from one
   run to the next on a shared machine, so both are given). The issue's
   targets: a verdict at most 1.5 cold BVP solves, a branch with verdicts at
   most 2.5 times the branch without.

BLAS is limited to one thread inside the eigen-solver and the sharp method. Writes
``validation/results/branch_benchmark.json`` unless ``--no-save``.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import time
from functools import partial

import granflow as gf
from granflow.studies import branch, states_at
from granflow.studies.stability.verdicts import METHODS, point_stability

RESULTS = pathlib.Path(__file__).resolve().parent / "results" / "branch_benchmark.json"
POINTS = {"planar": (0.42249, 0.42774, 0.43689, 1.0), "annular": (0.37803, 0.38101, 1.0)}
SCENES = {"planar": gf.Planar(h=70, g=0.05), "annular": gf.Annular(h=50)}


def _best(fn, repeat):
    best, out = None, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t0
        best = dt if best is None else min(best, dt)
    return best, out


def bench_verdicts(methods, repeat):
    rows = []
    for kind, scene in SCENES.items():
        for V in POINTS[kind]:
            states = [s for s in states_at(scene.with_V(V)) if s.delta > 0]
            st = min(states, key=lambda s: s.delta) if V < 0.5 else max(states, key=lambda s: s.delta)
            t_bvp, _ = _best(partial(gf.solve_bvp, scene.with_V(V)), repeat)
            for method in methods:
                for drive in ("velocity", "stress"):
                    dt, v = _best(partial(point_stability, st, method=method, drive=drive), repeat)
                    rows.append(dict(scene=kind, V=V, delta=float(st.delta),
                                     segment=st.info.get("segment"), method=method, drive=drive,
                                     seconds=dt, bvp_seconds=t_bvp, ratio_to_bvp=dt / t_bvp,
                                     growth_rate=v["growth_rate"], verdict=v["verdict"],
                                     unknowns=v.get("n")))
    return rows


def bvp_reference(scene, repeat=5):
    """Median time of a cold BVP solve at V = 1 (the unit the branch times are given in)."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        gf.solve_bvp(scene.with_V(1.0))
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_branch(scene, V_min, V_max, max_step, repeat, method):
    t_bvp0 = bvp_reference(scene)
    load0 = os.getloadavg()[0]
    dt, b = _best(partial(branch, scene, V_min, V_max, max_step=max_step,
                                 stability=method or False), repeat)
    t_bvp = 0.5 * (t_bvp0 + bvp_reference(scene))      # before and after, same run
    n_fast = int((b.branch >= 1).sum())
    per_point = dt / max(len(b), 1)
    return dict(scene=scene.kind, method=method, V_min=V_min, V_max=V_max, max_step=max_step,
                seconds=dt, stability_seconds=b.info.get("stability_seconds", 0.0),
                stability_ranges=b.stability_ranges() if method else None, points=len(b),
                fast_points=n_fast, bvp_solves=b.info["solves"],
                seconds_per_point=per_point, bvp_seconds=t_bvp, ratio_to_bvp=per_point / t_bvp,
                load_average=[load0, os.getloadavg()[0]],
                hopf_points=[c.to_dict() for c in b.hopf_points],
                status=b.status, message=b.message,
                folds=[dict(V=f.V, delta=f.delta, S=f.S) for f in b.fold_points],
                delta_extrema=[dict(kind=f.kind, V=f.V, delta=f.delta, S=f.S)
                               for f in b.folds if f.kind.startswith("delta")],
                S_extrema=[dict(kind=f.kind, V=f.V, delta=f.delta, S=f.S)
                           for f in b.folds if f.kind.startswith("S_")],
                onset=b.onset.to_dict(), decreasing_segments=b.decreasing_segments(),
                delta_at_V_max=float(b.delta[b.branch >= 1].max()) if n_fast else None)


def summary(out):
    """Medians of the verdicts against the cold BVP, and the branches with against without verdicts."""
    rows = out["verdicts"]
    sm = dict(load_average=out.get("load_average"))
    if rows:
        bvp = {(r["scene"], r["V"]): r["bvp_seconds"] for r in rows}
        sm["bvp_median_seconds"] = statistics.median(bvp.values())
        for method in out["methods"]:
            mine = [r for r in rows if r["method"] == method]
            sm[method] = dict(median_seconds=statistics.median(r["seconds"] for r in mine),
                              median_ratio_to_bvp=statistics.median(r["ratio_to_bvp"] for r in mine),
                              max_ratio_to_bvp=max(r["ratio_to_bvp"] for r in mine))
    plain = {r["scene"]: r for r in out["branches"] if r["method"] is None}
    sm["branches"] = [dict(scene=r["scene"], method=r["method"], seconds=r["seconds"],
                           seconds_without=plain[r["scene"]]["seconds"],
                           ratio_to_without=r["seconds"] / plain[r["scene"]]["seconds"],
                           # the same from within the run: the trace's own time, verdicts removed
                           ratio_to_own_trace=r["seconds"] / (r["seconds"] - r["stability_seconds"]),
                           stability_seconds=r["stability_seconds"], points=r["points"])
                      for r in out["branches"] if r["method"] is not None and r["scene"] in plain]
    return sm


def _print_summary(sm):
    print(f"summary (load {sm['load_average'][0]:.2f} to {sm['load_average'][1]:.2f}):")
    if "bvp_median_seconds" in sm:
        print(f"  cold BVP solve of the verdict states: median {1e3 * sm['bvp_median_seconds']:.1f} ms")
    for method in METHODS:
        if method in sm:
            m = sm[method]
            print(f"  {method} verdict: median {1e3 * m['median_seconds']:.1f} ms, "
                  f"{m['median_ratio_to_bvp']:.2f} x the cold BVP (median of the ratios; "
                  f"largest {m['max_ratio_to_bvp']:.2f})")
    for b in sm["branches"]:
        print(f"  {b['scene']:8s} branch with {b['method']} verdicts {b['seconds']:.2f} s, without "
              f"{b['seconds_without']:.2f} s: {b['ratio_to_without']:.2f} x ({b['points']} points; "
              f"{b['ratio_to_own_trace']:.2f} x its own trace, {b['stability_seconds']:.2f} s of "
              "verdicts taken out)")


def _print(out):
    rows = out["verdicts"]
    if rows:
        print("one verdict at the default settings (best of "
              f"{out['repeat']}; cold BVP solve of the same state for scale):")
        for r in rows:
            print(f"  {r['scene']:8s} V = {r['V']:<8g} {r['segment']:5s} delta = {r['delta']:<8.4g} "
                  f"{r['method']:5s} {r['drive']:8s} {r['seconds']:6.3f} s "
                  f"({r['ratio_to_bvp']:5.2f} x BVP {r['bvp_seconds']:.3f} s)  rate {r['growth_rate']:.5g}")
        for method in out["methods"]:
            s = [r["seconds"] for r in rows if r["method"] == method]
            print(f"  {method}: median {statistics.median(s):.3f} s, max {max(s):.3f} s per verdict")
    for r in out["branches"]:
        print(f"{r['scene']:8s} V in [{r['V_min']:g}, {r['V_max']:g}], verdicts "
              f"{r['method'] or 'none'}: {r['points']} points ({r['fast_points']} fast), "
              f"{r['bvp_solves']} BVP solves, {r['seconds']:.2f} s "
              f"({1e3 * r['seconds_per_point']:.1f} ms/point = {r['ratio_to_bvp']:.2f} cold BVP "
              f"solves of {1e3 * r['bvp_seconds']:.1f} ms; verdicts "
              f"{r['stability_seconds']:.2f} s of it; load {r['load_average'][0]:.2f} to "
              f"{r['load_average'][1]:.2f}), status {r['status']}")
        for c in r.get("hopf_points") or []:
            print(f"         {c['kind']} crossing of the leading rate at V = {c['V']:.7f} "
                  f"(+- {c['accuracy']:.1g}), delta = {c['delta']:.5f}, frequency "
                  f"{c['frequency']:.4g}")
        for f in r["folds"]:
            print(f"         fold at V = {f['V']:.6f}, delta = {f['delta']:.4f}, S = {f['S']:.4f}")
        o = r["onset"]
        print(f"         fast branch ends (delta -> 0) at V = {o['fast_end']:.6f}, S = "
              f"{o['fast_end_S']:.4f}; delta = 0 state ends at V = {o['no_fast_end']:.6f}, "
              f"S = {o['no_fast_S']:.4f}; connected: {o['connected']}")
        print(f"         delta decreases with V on {r['decreasing_segments']}; "
              f"extrema of delta: {r['delta_extrema'] or 'none'}")
        for f in r["S_extrema"]:
            print(f"         {f['kind']} at V = {f['V']:.6f}, delta = {f['delta']:.4f}, S = {f['S']:.5f}")
        for s in r["stability_ranges"] or []:
            print(f"         branch {s['branch']} {s.get('segment', '')}: "
                  f"{s['verdict'] or 'no verdict'} for V in [{s['from']:.7g}, {s['to']:.7g}] "
                  f"({s['points']} points; {' to '.join(s.get('ends', []))})")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--V-min", type=float, default=0.05)
    ap.add_argument("--V-max", type=float, default=6.0)
    ap.add_argument("--max-step", type=float, default=0.16,
                    help="largest arclength step (0.16 gives about 100 points on [0.05, 6])")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--method", choices=METHODS + ("both",), default="both",
                    help="stability method of the verdicts")
    ap.add_argument("--no-stability", dest="stability", action="store_false",
                    help="time the branches without verdicts only (by default: without, then "
                         "with each method's)")
    ap.add_argument("--no-verdicts", dest="verdicts", action="store_false",
                    help="skip the single-verdict timings")
    ap.add_argument("--no-save", dest="save", action="store_false")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    methods = METHODS if args.method == "both" else (args.method,)
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    out = dict(benchmark="branch", repeat=args.repeat, methods=list(methods),
               verdicts=bench_verdicts(methods, args.repeat) if args.verdicts else [],
               branches=[bench_branch(sc, args.V_min, args.V_max, args.max_step, args.repeat, m)
                         for m in ((None,) + methods if args.stability else (None,))
                         for sc in (gf.Planar(), gf.Annular())])
    out["seconds"] = time.perf_counter() - t0
    out["load_average"] = [load0, os.getloadavg()[0]]     # 1-minute load, start and end
    out["cpus"] = os.cpu_count()
    out["summary"] = summary(out)
    if args.save:
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        RESULTS.write_text(json.dumps(out, indent=1))
    if args.json:
        print(json.dumps(out))
    else:
        _print(out)
        _print_summary(out["summary"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
