"""Benchmark of the BVP reference solver (issue 2, "Done when").

Measures, for the planar (h = 70, g = 0.05) and annular (h = 50) scenes of the paper:

* cold solve: no guess, at the paper's V (planar 2, annular 2.5);
* warm solve: the same scene at V * 1.01, warm-started from the solution at V;
* their ratio, cold / warm (goal: at most 5);
* sweep: 50 values of V, each warm-started from the previous point (the first one cold);
  the time per point is the sweep's wall time divided by 50;
* the tolerance trade-off: warm solve time and node count at tol = 1e-6, 1e-7, 1e-8 (default),
  and the error in delta and S against a tol = 1e-10 solution;
* a candidate improvement, measured but not part of granflow: the sweep again with each
  warm start resampled onto a fresh uniform mesh of 101 nodes (solve_bvp only ever adds
  nodes, so a mesh handed from point to point keeps every node it ever needed);
* with ``--profile``, where the time of a warm solve goes (cProfile, top functions).

Each number is the median over repeats. Prints a table and writes
``results/bvp_benchmark.json`` next to this script.

The machine's load average is recorded with the numbers: timings on a shared
machine scale with it.

Run:  python validation/bench_bvp.py [--repeats N] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import io
import json
import os
import platform
import pstats
import statistics
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np
import scipy
from scipy.interpolate import CubicSpline

import granflow

RESULTS = Path(__file__).resolve().parent / "results" / "bvp_benchmark.json"

SCENES = {
    "planar": (granflow.Planar(h=70.0, V=2.0, g=0.05), (0.6, 5.0)),
    "annular": (granflow.Annular(h=50.0, V=2.5), (0.5, 5.0)),
}
SWEEP_POINTS = 50
TARGET_WARM_MS = 20.0
#: Goal for a cold solve, in warm solves.
TARGET_COLD_OVER_WARM = 5.0


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def bench_cold(scene, repeats):
    times, res = [], None
    for _ in range(repeats):
        dt, res = _timed(partial(granflow.solve, scene))
        times.append(dt)
    return times, res


def bench_warm(scene, base, repeats, **opts):
    target = scene.with_V(scene.V * 1.01)
    times, res = [], None
    for _ in range(repeats):
        dt, res = _timed(partial(granflow.solve, target, guess=base, **opts))
        times.append(dt)
    return times, res


def resampled(res, nodes=101):
    """A copy of a BVP result whose fast-layer guess is resampled onto a uniform mesh."""
    fl = res.info["fast_layer"]
    x = np.linspace(0.0, 1.0, nodes)
    info = dict(res.info, fast_layer=dict(x=x, y=CubicSpline(fl["x"], fl["y"], axis=1)(x), p=fl["p"]))
    return dataclasses.replace(res, info=info)


def bench_sweep(scene, V_range, repeats, remesh=False):
    Vs = np.linspace(*V_range, SWEEP_POINTS)
    totals, rows = [], []
    for _ in range(repeats):
        rows = []
        prev = None
        t0 = time.perf_counter()
        for V in Vs:
            guess = resampled(prev) if (remesh and prev is not None) else prev
            r = granflow.solve(scene.with_V(float(V)), guess=guess)
            if r.success:
                prev = r
            rows.append(dict(V=float(V), success=bool(r.success), delta=float(r.delta), S=float(r.S),
                             nodes=r.info.get("nodes"), seconds=float(r.seconds)))
        totals.append(time.perf_counter() - t0)
    return totals, rows


def bench_tolerance(scene, base, repeats):
    target = scene.with_V(scene.V * 1.01)
    ref = granflow.solve(target, guess=base, tol=1e-10, max_nodes=200000)
    out = []
    for tol in (1e-6, 1e-7, 1e-8):
        times, r = bench_warm(scene, base, repeats, tol=tol)
        cold_times, c = [], None
        for _ in range(max(1, repeats // 4)):
            dt, c = _timed(partial(granflow.solve, target, tol=tol))
            cold_times.append(dt)
        out.append(dict(tol=tol, warm_ms=1e3 * statistics.median(times), nodes=r.info.get("nodes"),
                        success=bool(r.success),
                        delta_rel_error=abs(r.delta - ref.delta) / ref.delta,
                        S_rel_error=abs(r.S - ref.S) / ref.S,
                        cold_ms=1e3 * statistics.median(cold_times), cold_nodes=c.info.get("nodes"),
                        cold_delta_rel_error=abs(c.delta - ref.delta) / ref.delta,
                        cold_S_rel_error=abs(c.S - ref.S) / ref.S))
    return dict(reference=dict(tol=1e-10, delta=ref.delta, S=ref.S, nodes=ref.info.get("nodes")),
                rows=out)


def profile_warm(scene, base, top=12):
    target = scene.with_V(scene.V * 1.01)
    pr = cProfile.Profile()
    pr.enable()
    for _ in range(10):
        granflow.solve(target, guess=base)
    pr.disable()
    buf = io.StringIO()
    pstats.Stats(pr, stream=buf).sort_stats("cumulative").print_stats(top)
    return buf.getvalue()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="repeats per measurement (median taken)")
    ap.add_argument("--profile", action="store_true", help="print a cProfile of warm solves")
    args = ap.parse_args(argv)
    rep = max(1, args.repeats)

    report = dict(
        description="granflow BVP benchmark: wall time per solve (median of repeats)",
        target_warm_ms=TARGET_WARM_MS,
        target_cold_over_warm=TARGET_COLD_OVER_WARM,
        repeats=rep,
        sweep_points=SWEEP_POINTS,
        environment=dict(python=platform.python_version(), numpy=np.__version__, scipy=scipy.__version__,
                         granflow=granflow.__version__, machine=platform.machine(),
                         cpu_count=os.cpu_count(),
                         load_average_before=list(os.getloadavg()) if hasattr(os, "getloadavg") else None),
        scenes={},
    )
    for name, (scene, V_range) in SCENES.items():
        granflow.solve(scene)                       # warm the import and caches once
        cold_t, base = bench_cold(scene, rep)
        if not base.success:
            print(f"{name}: cold solve failed: {base.message}", file=sys.stderr)
            return 1
        warm_t, warm = bench_warm(scene, base, max(rep, 11))
        sweep_t, rows = bench_sweep(scene, V_range, max(1, rep // 2))
        remesh_t, remesh_rows = bench_sweep(scene, V_range, max(1, rep // 2), remesh=True)
        agree = max(max(abs(a["delta"] - b["delta"]) / max(a["delta"], 1e-300),
                        abs(a["S"] - b["S"]) / a["S"])
                    for a, b in zip(rows, remesh_rows) if a["success"] and b["success"])
        if args.profile:
            print(f"--- {name}: cProfile of 10 warm solves ---")
            print(profile_warm(scene, base))
        tol = bench_tolerance(scene, base, max(rep, 11))
        report["scenes"][name] = dict(
            scene=scene.describe(),
            cold=dict(ms=1e3 * statistics.median(cold_t), min_ms=1e3 * min(cold_t),
                      nodes=base.info.get("nodes"), delta=base.delta, S=base.S),
            warm=dict(ms=1e3 * statistics.median(warm_t), min_ms=1e3 * min(warm_t),
                      nodes=warm.info.get("nodes"), V=warm.scene.V, delta=warm.delta, S=warm.S,
                      success=bool(warm.success)),
            cold_over_warm=statistics.median(cold_t) / statistics.median(warm_t),
            sweep=dict(V_range=list(V_range), ms_per_point=1e3 * statistics.median(sweep_t) / SWEEP_POINTS,
                       total_s=statistics.median(sweep_t),
                       converged=sum(r["success"] for r in rows),
                       max_nodes=max(r["nodes"] or 0 for r in rows), points=rows),
            sweep_resampled_warm_start=dict(
                note="candidate improvement, not granflow's behaviour: each warm start resampled "
                     "onto 101 uniform nodes",
                ms_per_point=1e3 * statistics.median(remesh_t) / SWEEP_POINTS,
                converged=sum(r["success"] for r in remesh_rows),
                max_nodes=max(r["nodes"] or 0 for r in remesh_rows),
                max_rel_difference_delta_S=agree),
            tolerance=tol,
        )

    report["environment"]["load_average_after"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    print(f"{'scene':8s} {'cold ms':>9s} {'warm ms':>9s} {'sweep ms/pt':>12s} {'converged':>10s} "
          f"{'nodes cold/sweep max':>21s} {'resampled sweep ms/pt':>22s} {'nodes':>6s}")
    for name, d in report["scenes"].items():
        rs = d["sweep_resampled_warm_start"]
        print(f"{name:8s} {d['cold']['ms']:9.1f} {d['warm']['ms']:9.1f} {d['sweep']['ms_per_point']:12.1f} "
              f"{d['sweep']['converged']:>5d}/{SWEEP_POINTS:<4d} "
              f"{d['cold']['nodes']!s:>10s}/{d['sweep']['max_nodes']:<10d}"
              f" {rs['ms_per_point']:22.1f} {rs['max_nodes']:>6d}")
    print("load average before/after:", report["environment"]["load_average_before"],
          report["environment"]["load_average_after"])
    print("\nsolve time against tol (warm from the default-tol solution at V; errors against tol = 1e-10):")
    print(f"{'scene':8s} {'tol':>7s} {'warm ms':>9s} {'nodes':>6s} {'delta err':>10s} {'S err':>9s}"
          f" {'cold ms':>9s} {'nodes':>6s} {'delta err':>10s} {'S err':>9s}")
    for name, d in report["scenes"].items():
        for row in d["tolerance"]["rows"]:
            print(f"{name:8s} {row['tol']:7.0e} {row['warm_ms']:9.1f} {row['nodes']!s:>6s} "
                  f"{row['delta_rel_error']:10.2e} {row['S_rel_error']:9.2e} {row['cold_ms']:9.1f} "
                  f"{row['cold_nodes']!s:>6s} {row['cold_delta_rel_error']:10.2e} "
                  f"{row['cold_S_rel_error']:9.2e}")
    worst = max(d["warm"]["ms"] for d in report["scenes"].values())
    report["warm_within_target"] = worst <= TARGET_WARM_MS
    print(f"\nworst warm solve {worst:.1f} ms (target <= {TARGET_WARM_MS:.0f} ms): "
          + ("met" if worst <= TARGET_WARM_MS else "NOT met"))
    ratios = {name: d["cold_over_warm"] for name, d in report["scenes"].items()}
    report["cold_within_target"] = max(ratios.values()) <= TARGET_COLD_OVER_WARM
    print("cold / warm: " + ", ".join(f"{name} {r:.2f}" for name, r in ratios.items())
          + f" (target <= {TARGET_COLD_OVER_WARM:g}): "
          + ("met" if report["cold_within_target"] else "NOT met"))

    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {RESULTS.relative_to(Path(__file__).resolve().parent.parent)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
