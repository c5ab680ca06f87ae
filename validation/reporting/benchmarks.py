"""The benchmark files of ``validation/results/``: the transient benchmark and the BVP timings.

Each renderer returns False when the file does not have the layout it knows
(the caller then shows the file generically).
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt

from .common import Page, fmt, fmt_list, label_convergence_axes, written


def _sweep_table(page: Page, sweep: list[dict]) -> None:
    def fipy_cols(r):
        f = r.get("fipy")
        if not f:
            return ["", "", "", "", "", "", "", ""]
        e = f.get("errors") or {}
        return [fmt(e.get("delta"), 2), fmt(e.get("S"), 2), fmt(f.get("seconds"), 3),
                fmt(f.get("steps")), fmt(f.get("sweeps")), fmt(f.get("segregated_steps")),
                fmt(f.get("over_numpy"), 2),
                fmt(bool(f.get("passed")) and bool(f.get("same_as_numpy")))]

    rows = [[r.get("set"), r.get("scene"), fmt(r.get("h")), fmt(r.get("V")), fmt(r.get("g")),
             fmt(r.get("delta_bvp")), fmt(r.get("delta")),
             fmt(abs(r["delta"] - r["delta_bvp"]) if r.get("success") else None, 2),
             fmt(abs(r["S"] - r["S_bvp"]) / r["S_bvp"] if r.get("success") else None, 2),
             fmt(r.get("t_transient"), 3), fmt(r.get("steps")), fmt(r.get("t_bvp"), 3),
             fmt(r.get("passed"))]
            + fipy_cols(r) for r in sweep]
    strict = any("segregated_steps" in (r.get("fipy") or {}) for r in sweep)
    page.add("Accuracy against the BVP at the default resolution, from rest, both engines "
             "(tolerance on delta: max(1e-3 delta, 0.01); on S: 1e-3 relative; the FiPy engine "
             "passes when it also agrees with the NumPy engine on the same mesh: delta within "
             + ("1e-6 max(delta, 1), S within 1e-6 relative" if strict else
                "1e-3 max(delta, 1), S within 1e-4 relative")
             + "; FiPy / NumPy is the ratio of the two engines' times in this run):\n")
    page.table(["set", "scene", "h", "V", "g", "delta BVP", "delta transient", "|d delta|",
                "|dS|/S", "NumPy engine [s]", "NumPy steps", "BVP [s]", "passed", "FiPy |d delta|",
                "FiPy |dS|/S", "FiPy engine [s]", "FiPy steps", "FiPy sweeps", "FiPy segregated steps",
                "FiPy / NumPy", "FiPy passed"], rows)
    n_fipy = sum(bool((r.get("fipy") or {}).get("passed"))
                 and bool((r.get("fipy") or {}).get("same_as_numpy")) for r in sweep)
    page.add(f"{sum(bool(r.get('passed')) for r in sweep)} of {len(sweep)} cases pass with the NumPy "
             f"engine, {n_fipy} of {len(sweep)} with the FiPy engine.\n")


def _convergence_tables(page: Page, conv: list[dict]) -> None:
    for c in conv:
        keys = [k for k in c["points"][0] if k.startswith("err_")]
        fipy = c.get("fipy_points") or [{} for _ in c["points"]]
        tab = [[fmt(q.get("dx_fine"), 3), fmt(q.get("n_cells")), fmt(q.get("seconds"), 3)]
               + [fmt(q.get(k), 3) for k in keys]
               + [fmt(f.get("seconds"), 3), fmt(f.get("sweeps")), fmt(f.get("err_S"), 3)]
               for q, f in zip(c["points"], fipy)]
        tab.append(["fitted order", "", ""] + [fmt(c.get("orders", {}).get(k[4:]), 3) for k in keys]
                   + ["", "", ""])
        page.add(f"Grid convergence, {c['scene']} (h = {fmt(c.get('h'))}, V = {fmt(c.get('V'))}; "
                 f"reference delta = {fmt(c.get('delta_ref'), 6)}, S = {fmt(c.get('S_ref'), 6)}; "
                 "seconds: NumPy engine, then the FiPy engine with its sweeps):\n")
        page.table(["dx fine", "cells", "seconds"] + keys + ["FiPy seconds", "FiPy sweeps", "FiPy err_S"],
                   tab)


def _convergence_figure(page: Page, p: Path, conv: list[dict], wp: list[dict]) -> list:
    """Grid convergence and work-precision from the file; returns the time-ratio rows."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for c in conv:
        mk = "o" if c["scene"] == "planar" else "s"
        for k, ls in (("err_S", "-"), ("err_delta", "--"), ("err_u_fast", ":")):
            pts = [(q["dx_fine"], q[k]) for q in c["points"] if q.get(k)]
            if pts:
                axes[0].loglog(*zip(*pts), mk + ls, label=f"{c['scene']}: {k[4:]} (order "
                               f"{fmt(c.get('orders', {}).get(k[4:]), 2)})")
    ratios = []
    for w in wp:
        mk = "o" if w["scene"] == "planar" else "s"
        tr = [(q["seconds"], q["err_S"]) for q in w.get("transient", []) if q.get("err_S")]
        fp = [(q["seconds"], q["err_S"]) for q in w.get("fipy", []) if q.get("err_S")]
        bv = [(q["seconds"], max(q["err_S"], 1e-16)) for q in w.get("bvp", [])
              if q.get("success", True) and q.get("err_S") is not None]
        if tr:
            axes[1].loglog(*zip(*sorted(tr)), mk + "-", label=f"{w['scene']}, NumPy engine")
        if fp:
            axes[1].loglog(*zip(*sorted(fp)), mk + "-.", label=f"{w['scene']}, FiPy engine")
        if bv:
            axes[1].loglog(*zip(*sorted(bv)), mk + "--", mfc="none", label=f"{w['scene']}, BVP")
        for a in w.get("at_equal_error") or []:
            tb, tn, tf = a.get("bvp_s"), a.get("numpy_s"), a.get("fipy_s")
            ratios.append([w["scene"], fmt(a.get("err_S"), 1), fmt(tb, 3), fmt(tn, 3), fmt(tf, 3),
                           fmt(a.get("fipy_sweeps")),
                           fmt(tn / tb if tn and tb else None, 3), fmt(tf / tb if tf and tb else None, 3),
                           fmt(tf / tn if tf and tn else None, 3)])
        if not w.get("at_equal_error"):
            for err, ratio in (w.get("time_ratio_at_err_S") or {}).items():
                ratios.append([w["scene"], err, "", "", "", "", fmt(ratio, 3), "", ""])
    label_convergence_axes(axes, "error against the BVP", "transient grid convergence",
                           "work-precision")
    page.save(fig, "transient_benchmark_convergence.png",
              f"From {p.name}: grid convergence of the transient solver (left) and "
              "work-precision of the BVP and of both transient engines (right)")
    return ratios


def _speed_table(page: Page, speed: list[dict]) -> None:
    """Speed measures as rows, one column per scene."""
    keys = [k for k in speed[0] if not isinstance(speed[0][k], (dict, list, str))]
    page.add("Speed at the default resolution (seconds unless named otherwise; from rest, the "
             "best of repeats in which the NumPy engine, the FiPy engine and the BVP alternate):\n")
    page.table(["measure"] + [f"{r.get('scene')} V = {fmt(r.get('V'))}" for r in speed],
               [[k] + [fmt(r.get(k), 3) for r in speed] for k in keys])


def _profile_table(page: Page, prof: dict) -> None:
    """Where the FiPy engine's time goes (bench_transient.run_profile)."""
    page.add(f"Where the FiPy engine's time goes: the {prof.get('scene')} case (V = "
             f"{fmt(prof.get('V'))}) from rest, {fmt(prof.get('total_s'), 3)} s for "
             f"{fmt(prof.get('steps'))} steps ({fmt(prof.get('ms_per_step'), 3)} ms per step; each "
             "part timed on its own, the residual also inside the switch's derivatives):\n")
    page.table(["part", "seconds", "share"],
               [[k, fmt(v.get("seconds"), 3), fmt(100 * v.get("share", 0.0), 3) + " %"]
                for k, v in (prof.get("parts") or {}).items()])


def transient_benchmark(page: Page, p: Path) -> bool:
    """The transient benchmark (validation/bench_transient.py)."""
    try:
        data = json.loads(p.read_text())
        sweep, conv, wp = data["sweep"], data["convergence"], data["work_precision"]
    except (OSError, KeyError, json.JSONDecodeError):
        return False
    env = data.get("environment") or {}
    page.add(f"### Transient benchmark (from `validation/results/{p.name}`, written {written(p)}"
             f"{', quick run' if data.get('quick') else ''}; "
             f"{fmt(data.get('total_seconds'), 3)} s"
             + (f"; {env.get('cpu_count')} CPU(s), BLAS threads {env.get('blas_threads')}, load "
                f"average before {fmt_list(env.get('load_average_before') or [], 3)}, after "
                f"{fmt_list(env.get('load_average_after') or [], 3)}" if env else "") + ")\n")
    try:
        _sweep_table(page, sweep)
        _convergence_tables(page, conv)
        ratios = _convergence_figure(page, p, conv, wp)
        if ratios:
            page.add("Time at equal error of S (the fastest run of each method reaching it; the "
                     "two transient engines solve the same discrete equations, so they reach "
                     "the same error on the same mesh):\n")
            page.table(["scene", "error of S", "BVP [s]", "NumPy engine [s]", "FiPy engine [s]",
                        "FiPy sweeps", "NumPy / BVP", "FiPy / BVP", "FiPy / NumPy"], ratios)
        speed = data.get("speed") or []
        if speed:
            _speed_table(page, speed)
        prof = data.get("fipy_profile")
        if prof:
            _profile_table(page, prof)
        skips = data.get("skips") or {}
        if skips:
            page.add("What the skips save:\n")
            page.table(["measure", "value"], [[k, fmt(v, 3)] for k, v in skips.items()])
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        page.add(f"(part of `{p.name}` has an unexpected layout: {type(exc).__name__}: {exc})\n")
    return True


def bvp_benchmark(page: Page, p: Path) -> bool:
    """The BVP benchmark (validation/bench_bvp.py)."""
    try:
        data = json.loads(p.read_text())
        scenes = data["scenes"]
        env = data.get("environment", {})
        rows, tol_rows = [], []
        for name, d in scenes.items():
            rows.append([name, fmt(d["cold"]["ms"], 3), fmt(d["cold"].get("nodes")),
                         fmt(d["warm"]["ms"], 3), fmt(d["sweep"]["ms_per_point"], 3),
                         f"{d['sweep'].get('converged')}/{data.get('sweep_points', '?')}",
                         fmt(d["sweep"].get("max_nodes"))])
            for r in d["tolerance"]["rows"]:
                tol_rows.append([name, fmt(r["tol"], 2), fmt(r["warm_ms"], 3), fmt(r.get("nodes")),
                                 fmt(r["delta_rel_error"], 2), fmt(r["S_rel_error"], 2)])
    except (OSError, KeyError, TypeError, json.JSONDecodeError):
        return False
    page.add(f"### BVP timings (from `validation/results/{p.name}`, written {written(p)})\n")
    page.add(f"Medians over {data.get('repeats', '?')} repeats; machine {env.get('machine', '?')}, "
             f"{env.get('cpu_count', '?')} CPU(s), load average before "
             f"{fmt_list(env.get('load_average_before') or [], 3)}.\n")
    page.table(["scene", "cold solve [ms]", "nodes", "warm solve [ms]", "sweep [ms/point]",
                "sweep converged", "max nodes"], rows)
    page.add("Work-precision of the BVP (warm solve, error against tol = 1e-10):\n")
    page.table(["scene", "tol", "warm solve [ms]", "nodes", "delta rel. error", "S rel. error"],
               tol_rows)
    fig, ax = plt.subplots(figsize=(5.6, 4))
    for name in scenes:
        pts = [(float(r[2]), float(r[4]), float(r[5])) for r in tol_rows if r[0] == name]
        ax.loglog([x[0] for x in pts], [max(x[1], 1e-16) for x in pts], "o-",
                  label=f"{name}: $\\delta$")
        ax.loglog([x[0] for x in pts], [max(x[2], 1e-16) for x in pts], "s--",
                  label=f"{name}: $S$")
    ax.set_xlabel("warm solve time [ms]")
    ax.set_ylabel("relative error")
    ax.legend(fontsize=8)
    ax.set_title("BVP work-precision (tolerance scan)")
    page.save(fig, "bvp_work_precision.png", "BVP work-precision: relative error of delta and S "
              "against solve time over the tolerance scan")
    return True
