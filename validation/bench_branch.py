"""Benchmark: the time to trace a branch of about 100 points, with linear-stability verdicts.

Run::

    python validation/bench_branch.py            # both paper scenes, V in [0.05, 6]
    python validation/bench_branch.py --json     # one JSON object on stdout

For each paper scene the branch over V in [0.05, 6] is traced with a step
chosen so that the fast branch has about 100 points; the script prints the
wall time of the trace and of the verdicts (best of --repeat runs), the number
of points and BVP solves, the folds, the onset, where delta decreases with V
and the stable/unstable ranges. The issue's target is <= 60 s for 100 points
with verdicts. ``--no-stability`` times the trace alone.
"""

from __future__ import annotations

import argparse
import json
import time

import granflow as gf
from granflow.studies import branch


def bench(scene, V_min, V_max, max_step, repeat, stability=True):
    best = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        b = branch(scene, V_min, V_max, max_step=max_step, stability=stability)
        dt = time.perf_counter() - t0
        if best is None or dt < best[0]:
            best = (dt, b)
    dt, b = best
    n_fast = int((b.branch >= 1).sum())
    return dict(scene=scene.kind, V_min=V_min, V_max=V_max, max_step=max_step,
                seconds=dt, stability_seconds=b.info.get("stability_seconds", 0.0),
                stability_ranges=b.stability_ranges() if stability else None, points=len(b),
                fast_points=n_fast, bvp_solves=b.info["solves"],
                seconds_per_point=dt / max(len(b), 1), status=b.status, message=b.message,
                folds=[dict(V=f.V, delta=f.delta, S=f.S) for f in b.fold_points],
                delta_extrema=[dict(kind=f.kind, V=f.V, delta=f.delta, S=f.S)
                               for f in b.folds if f.kind.startswith("delta")],
                S_extrema=[dict(kind=f.kind, V=f.V, delta=f.delta, S=f.S)
                           for f in b.folds if f.kind.startswith("S_")],
                onset=b.onset.to_dict(), decreasing_segments=b.decreasing_segments(),
                delta_at_V_max=float(b.delta[b.branch >= 1].max()) if n_fast else None)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--V-min", type=float, default=0.05)
    ap.add_argument("--V-max", type=float, default=6.0)
    ap.add_argument("--max-step", type=float, default=0.16,
                    help="largest arclength step (0.16 gives about 100 points on [0.05, 6])")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--no-stability", dest="stability", action="store_false")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rows = [bench(sc, args.V_min, args.V_max, args.max_step, args.repeat, args.stability)
            for sc in (gf.Planar(), gf.Annular())]
    if args.json:
        print(json.dumps(dict(benchmark="branch", results=rows)))
        return 0
    for r in rows:
        print(f"{r['scene']:8s} V in [{r['V_min']:g}, {r['V_max']:g}]: {r['points']} points "
              f"({r['fast_points']} fast), {r['bvp_solves']} BVP solves, {r['seconds']:.2f} s "
              f"({1e3 * r['seconds_per_point']:.1f} ms/point; verdicts "
              f"{r['stability_seconds']:.2f} s of it), status {r['status']}")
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
            print(f"         branch {s['branch']}: {s['verdict'] or 'no verdict'} for V in "
                  f"[{s['from']:.5g}, {s['to']:.5g}] ({s['points']} points)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
