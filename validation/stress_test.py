"""Numerical stress test: what fraction of a random parameter box each method solves.

Draws points from the box of issue 6 (g in [1e-6, 2] log-uniform, h in [2, 500]
log-uniform, V in [1e-4, 30] log-uniform, e in [0.5, 0.99], eps in [0.3, 0.95],
psi in [pi/12, pi/3]), half planar and half annular, solves each with every
method asked for, checks the invariants of a successful state, and writes one
JSON line per finished point to ``validation/results/stress_points.jsonl`` as it
goes (a rerun skips the points already there), then a summary to
``validation/results/stress_test.json`` (``--results DIR`` writes both elsewhere).
Each row records the regime of the state (``info["regime"]`` of the BVP: a bed,
no bed in a thin gap, or no fast flow).

    python validation/stress_test.py [--n 200] [--methods bvp,transient] [--seed 1]

``--cases`` runs instead the accepted inputs that crashed or that the BVP
missed in issue 22 (a fast wall in a wide gap, strong gravity in a wide gap,
the centrifugal pressure at a fast wall with each variant flag, a nearly
elastic gas), each with a box of neighbouring cases (other h, V, g, e, eps,
the other scene, other variant flags), by both methods, into
``stress_cases_points.jsonl`` and ``stress_cases.json``. Its outcomes are
converged, failed (with the solver's reason), invalid (a success whose
invariants fail) and crash (an exception from the solver: a ValueError from
a scene that was accepted counts as a crash too); the target is 0 crashes and
0 invalid.

    python validation/stress_test.py --cases [--methods bvp,transient]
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
from granflow.solvers.diagnostics import check_invariants

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"


def draw(n: int, seed: int):
    rng = np.random.default_rng(seed)
    pts = []
    for i in range(n):
        p = dict(
            index=i, scene="planar" if i % 2 == 0 else "annular",
            g=float(10 ** rng.uniform(-6, math.log10(2.0))),
            h=float(10 ** rng.uniform(math.log10(2.0), math.log10(500.0))),
            V=float(10 ** rng.uniform(-4, math.log10(30.0))),
            e=float(rng.uniform(0.5, 0.99)), eps=float(rng.uniform(0.3, 0.95)),
            psi=float(rng.uniform(math.pi / 12, math.pi / 3)),
        )
        pts.append(p)
    return pts


def make_scene(p):
    mat = granflow.Material(e=p["e"], eps=p["eps"], psi=p["psi"])
    if p["scene"] == "planar":
        return granflow.Planar(h=p["h"], V=p["V"], g=p["g"], material=mat)
    return granflow.Annular(h=p["h"], V=p["V"], material=mat)


def issue22_cases() -> list[dict]:
    """The crash cases of issue 22 and a box of neighbours around each (module docstring)."""
    cases = []

    def add(group, scene, **kw):
        cases.append(dict(index=len(cases), group=group, scene=scene, **kw))
    for scene in ("planar", "annular"):                 # 2: a fast wall in a wide gap
        for h in (3000.0, 10000.0):
            for V in (300.0, 999.0):
                add("fast wall, wide gap", scene, h=h, V=V)
    for g in (30.0, 100.0):                             # 3: strong gravity in a wide gap
        for h in (1000.0, 10000.0):
            for V in (1.0, 2.0, 10.0):
                add("strong gravity, wide gap", "planar", h=h, V=V, g=g)
    for flags in ({}, {"bed_energy": "kinetic"}, {"correlation_prefactor": "2J"},
                  {"correlation_length": "floor"}):      # 4: centrifugal pressure, fast wall
        for shear in ("curvilinear", "planar"):
            for V in (10.0, 30.0, 50.0, 200.0):
                add("centrifugal, fast wall", "annular", V=V,
                    options=dict(flags, shear_rate=shear, pressure="centrifugal"))
    for scene in ("planar", "annular"):                  # 8: a nearly elastic gas
        for e, eps in ((None, 0.999), (0.999, 0.999), (None, 0.995), (0.99, 0.99)):
            for V in (2.5, 50.0):
                add("nearly elastic", scene, V=V, e=e, eps=eps)
    for flags in ({"shear_rate": "curvilinear"}, {"bed_energy": "kinetic"},
                  {"correlation_prefactor": "2J"}, {"pressure": "centrifugal"},
                  {"correlation_length": "floor"}, {"interface_L": "bed"},
                  {"bed_flux": "continuous"}):            # 8: eps = 0.999 with each flag
        add("nearly elastic, variant", "annular", eps=0.999, options=flags)
    return cases


def make_case_scene(p):
    base = granflow.Planar() if p["scene"] == "planar" else granflow.Annular()
    mat = base.material.replace(**{k: p[k] for k in ("e", "eps") if p.get(k) is not None})
    kw = {k: p[k] for k in ("h", "V", "g") if p.get(k) is not None}
    if p.get("options"):
        kw["options"] = granflow.ModelOptions(**p["options"])
    return base.replace(material=mat, **kw)


def run_case(p, method):
    """One case of :func:`issue22_cases`: converged, failed, invalid or crash (never raises)."""
    t0 = time.perf_counter()
    try:
        sc = make_case_scene(p)
    except ValueError as exc:
        return dict(p, method=method, outcome="rejected", message=str(exc), seconds=0.0)
    try:
        with np.errstate(all="ignore"):
            res = granflow.solve(sc, method=method)
    except Exception as exc:                 # accepted input: any exception is a crash
        return dict(p, method=method, outcome="crash", seconds=time.perf_counter() - t0,
                    message=f"{type(exc).__name__}: {exc}")
    out = dict(p, method=method, seconds=time.perf_counter() - t0, message=res.message,
               delta=res.delta if res.success else None, S=res.S if res.success else None,
               regime=res.info.get("regime") if res.success else None, status=res.status)
    if res.success:
        finite = all(np.all(np.isfinite(a)) for a in (res.y, res.u, res.nu, res.log_T, res.Q))
        bad = [] if res.delta >= sc.h - 1e-6 else check_invariants(res)
        if not finite:
            bad = bad + ["non-finite profiles"]
        out["outcome"] = "converged" if not bad else "invalid"
        out["violations"] = bad
    else:
        out["outcome"] = "failed" if res.message else "invalid"
    return out


def run_cases(methods, results: Path, fresh: bool) -> dict:
    """Run :func:`issue22_cases` by each method, one JSON line per finished case, then the summary."""
    pts_file = results / "stress_cases_points.jsonl"
    done = {}
    if pts_file.exists() and not fresh:
        for line in pts_file.read_text().splitlines():
            try:
                r = json.loads(line)
            except json.JSONDecodeError:
                continue  # a truncated last line is recomputed
            done[(r["index"], r["method"])] = r
    rows = []
    cases = issue22_cases()
    t0 = time.perf_counter()
    with open(pts_file, "w" if fresh else "a") as fh:
        for k, p in enumerate(cases):
            for method in methods:
                r = done.get((p["index"], method))
                if r is None:
                    r = run_case(p, method)
                    fh.write(json.dumps(r) + "\n")
                    fh.flush()
                    os.fsync(fh.fileno())
                rows.append(r)
            print(f"\r{k + 1}/{len(cases)} cases", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    counts = {}
    for method in methods:
        for group in dict.fromkeys(c["group"] for c in cases):
            sel = [r for r in rows if r["method"] == method and r["group"] == group]
            counts.setdefault(method, {})[group] = {
                o: sum(r["outcome"] == o for r in sel)
                for o in ("converged", "failed", "invalid", "crash", "rejected")}
            counts[method][group]["max_seconds"] = max((r["seconds"] for r in sel), default=0.0)
    summary = dict(cases=len(cases), methods=list(methods), counts=counts,
                   written_utc=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                   load_average=list(os.getloadavg()), seconds=time.perf_counter() - t0,
                   not_converged=[{k: r.get(k) for k in ("index", "group", "scene", "method", "h",
                                                         "V", "g", "e", "eps", "options",
                                                         "outcome", "message", "seconds")}
                                  for r in rows if r["outcome"] != "converged"])
    (results / "stress_cases.json").write_text(json.dumps(summary, indent=1))
    for method, by in counts.items():
        for group, c in by.items():
            print(f"{method:10s} {group:26s} converged={c['converged']:3d} failed={c['failed']:3d} "
                  f"invalid={c['invalid']:3d} crash={c['crash']:3d} max_s={c['max_seconds']:.1f}")
    return summary


def run_point(p, method):
    t0 = time.perf_counter()
    try:
        sc = make_scene(p)
    except ValueError as exc:
        return dict(p, method=method, outcome="rejected", message=str(exc), seconds=0.0)
    res = granflow.solve(sc, method=method)
    out = dict(p, method=method, seconds=time.perf_counter() - t0, message=res.message,
               delta=res.delta if res.success else None, S=res.S if res.success else None,
               regime=res.info.get("regime") if res.success else None)
    if res.success:
        bad = check_invariants(res)
        out["outcome"] = "converged" if not bad else "invalid"
        out["violations"] = bad
    else:
        out["outcome"] = "failed"
    return out


def summarise(rows):
    summ = {}
    for method in sorted({r["method"] for r in rows}):
        rs = [r for r in rows if r["method"] == method and r["outcome"] != "rejected"]
        by = {}
        for key, f in (("all", lambda r: True),
                       ("planar", lambda r: r["scene"] == "planar"),
                       ("annular", lambda r: r["scene"] == "annular"),
                       ("V<0.5", lambda r: r["V"] < 0.5), ("V>=0.5", lambda r: r["V"] >= 0.5),
                       ("h<10", lambda r: r["h"] < 10), ("h>=10", lambda r: r["h"] >= 10),
                       ("g<1e-3", lambda r: r["scene"] == "planar" and r["g"] < 1e-3),
                       ("no-bed", lambda r: r.get("regime") == "no-bed")):
            sel = [r for r in rs if f(r)]
            if sel:
                by[key] = dict(n=len(sel),
                               converged=sum(r["outcome"] == "converged" for r in sel) / len(sel),
                               failed=sum(r["outcome"] == "failed" for r in sel) / len(sel),
                               invalid=sum(r["outcome"] == "invalid" for r in sel) / len(sel),
                               max_seconds=max(r["seconds"] for r in sel))
        summ[method] = by
    return summ


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--methods", default="bvp")
    ap.add_argument("--fresh", action="store_true", help="ignore points already computed")
    ap.add_argument("--cases", action="store_true",
                    help="the crash cases of issue 22 and their neighbours instead of random points")
    ap.add_argument("--results", type=Path, default=RESULTS,
                    help="directory of the output files (default validation/results)")
    args = ap.parse_args(argv)
    results = args.results
    results.mkdir(parents=True, exist_ok=True)
    if args.cases:
        run_cases(args.methods.split(","), results, args.fresh)
        return
    pts_file = results / "stress_points.jsonl"
    done = {}
    if pts_file.exists() and not args.fresh:
        for line in pts_file.read_text().splitlines():
            try:
                r = json.loads(line)
            except json.JSONDecodeError:
                continue  # a truncated last line is recomputed
            done[(r["index"], r["method"], args.seed)] = r
    rows = []
    methods = args.methods.split(",")
    pts = draw(args.n, args.seed)
    with open(pts_file, "w" if args.fresh else "a") as fh:
        for k, p in enumerate(pts):
            for method in methods:
                key = (p["index"], method, args.seed)
                if key in done:
                    rows.append(done[key])
                    continue
                r = run_point(p, method)
                rows.append(r)
                fh.write(json.dumps(r) + "\n")
                fh.flush()
                os.fsync(fh.fileno())
            print(f"\r{k + 1}/{len(pts)} points", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    summary = dict(n=args.n, seed=args.seed, methods=methods, summary=summarise(rows),
                   failures=[{k: r[k] for k in ("index", "scene", "method", "g", "h", "V", "e", "eps",
                                                "psi", "outcome", "message")}
                             | {"violations": r.get("violations", [])}
                             for r in rows if r["outcome"] in ("failed", "invalid")][:50])
    (results / "stress_test.json").write_text(json.dumps(summary, indent=1))
    for method, by in summary["summary"].items():
        for key, v in by.items():
            print(f"{method:10s} {key:8s} n={v['n']:4d} converged={v['converged']:.2f} "
                  f"failed={v['failed']:.2f} invalid={v['invalid']:.2f} max_s={v['max_seconds']:.2f}")


if __name__ == "__main__":
    main()
