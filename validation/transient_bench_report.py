"""The printed report of ``bench_transient.py``: one table per section of its results.

:func:`report` prints what :func:`bench_transient.main` measured (the accuracy
sweep, grid convergence, work-precision, speed, the skips, the physical mode,
the FiPy engine's profile); :func:`report_ratios` the ratios to the BVP of
the same run (the transient solve from rest and the finite-volume verdicts)
with the machine's load.
"""

from __future__ import annotations

import math
import statistics

__all__ = ["report", "report_ratios"]


def report_ratios(r):
    """The ratios section: transient from rest and fv verdicts against the cold BVP."""
    print(f"Ratios to the cold BVP, measured in one run (best of {r['repeat']} alternated repeats; "
          f"load average {r['load_before'][0]:.2f} before, {r['load_after'][0]:.2f} after, "
          f"{r['cpu_count']} CPUs)")
    for s in r["transient"]:
        t = s["timing"]
        parts = ("" if not t else f"; Jacobians {1e3 * t['jacobian']:.1f} ms ({t['jacobians']}), "
                 f"linear {1e3 * t['linear']:.1f} ms, residuals {1e3 * t['residual']:.1f} ms")
        print(f"  {s['scene']:8s} V={s['V']:<4g} from rest {1e3 * s['transient_s']:6.1f} ms "
              f"({s['steps']} steps, {1e3 * s['seconds_per_step']:.2f} ms per step{parts}), "
              f"BVP {1e3 * s['bvp_s']:5.1f} ms: {s['ratio']:.2f}x")
    for v in r["verdicts"]:
        print(f"  fv verdict {v['scene']:8s} V={v['V']:<8g} {v['drive']:8s} {1e3 * v['seconds']:6.1f} ms "
              f"(BVP at this V {1e3 * v['bvp_s']:5.1f} ms: {v['ratio']:.2f}x; rate {v['growth_rate']:.6g})")
    if r["verdicts"]:
        ratios = [v["ratio"] for v in r["verdicts"]]
        secs = [v["seconds"] for v in r["verdicts"]]
        print(f"  fv verdict: median {1e3 * statistics.median(secs):.1f} ms, median ratio "
              f"{statistics.median(ratios):.2f}x the BVP at the same V (max {max(ratios):.2f}x), "
              f"{statistics.median(secs) / r['paper_bvp_s']:.2f}x the paper's planar BVP "
              f"({1e3 * r['paper_bvp_s']:.1f} ms)")


def report(out):
    print("Accuracy sweep (default resolution, from rest): NumPy engine | FiPy engine")
    print(f"{'set':17s} {'h':>5s} {'V':>6s} {'g':>5s} {'delta_bvp':>9s} {'d_err':>8s} {'S_err':>8s} "
          f"{'u_fast':>8s} {'u_bed':>8s} {'t_fv':>6s} {'t_bvp':>6s} ok | {'d_err':>8s} {'S_err':>8s} "
          f"{'dS_np':>8s} {'t_fipy':>6s} {'sweeps':>6s} {'seg':>4s} {'/np':>5s} ok")
    for r in out["sweep"]:
        e = r["errors"] or {}
        f = r["fipy"]
        ef = f["errors"] or {}
        print(f"{r['set']:17s} {r['h']:5.0f} {r['V']:6.4g} {r['g']:5.3g} {r['delta_bvp']:9.4f} "
              f"{e.get('delta', math.nan):8.1e} {e.get('S', math.nan):8.1e} {e.get('u_fast', math.nan):8.1e} "
              f"{e.get('u_bed', math.nan):8.1e} {r['t_transient']:6.2f} {r['t_bvp']:6.2f} "
              f"{'yes' if r['passed'] else 'NO'} | {ef.get('delta', math.nan):8.1e} "
              f"{ef.get('S', math.nan):8.1e} {f['S_rel_diff']:8.1e} {f['seconds']:6.2f} {f['sweeps']:6d} "
              f"{f.get('segregated_steps') or 0:4d} {f.get('over_numpy', math.nan):5.2f} "
              f"{'yes' if f['passed'] and f['same_as_numpy'] else 'NO'}")
    print("\nGrid convergence against a tight BVP")
    for c in out["convergence"]:
        print(f"{c['scene']} h={c['h']:g} V={c['V']:g}")
        print(f"  {'dx_fine':>8s} {'cells':>6s} {'d_err':>9s} {'S_err':>9s} {'u_fast':>9s} {'u_bed':>9s} "
              f"{'lnT':>9s} {'sec':>6s} {'fipy sec':>8s} {'sweeps':>6s} {'fipy S_err':>10s}")
        for p, q in zip(c["points"], c["fipy_points"]):
            print(f"  {p['dx_fine']:8.4f} {p['n_cells']:6d} {p['err_delta']:9.2e} {p['err_S']:9.2e} "
                  f"{p['err_u_fast']:9.2e} {p['err_u_bed']:9.2e} {p['err_lnT_fast']:9.2e} "
                  f"{p['seconds']:6.2f} "
                  f"{q['seconds']:8.2f} {q['sweeps']:6d} {q['err_S']:10.2e}")
        print("  fitted orders: " + ", ".join(f"{k} {v:.2f}" for k, v in c["orders"].items()))
    print("\nWork-precision (error in S): time at equal error")
    for w in out["work_precision"]:
        print(f"{w['scene']}: BVP " + ", ".join(f"tol {p['tol']:.0e}: {p['err_S']:.1e} in {p['seconds']:.3f}s"
                                               for p in w["bvp"]))
        for a in w["at_equal_error"]:
            fmt = lambda v: "n/a" if v is None else f"{v:.3f}s"      # noqa: E731
            print(f"   err_S <= {a['err_S']:.0e}: BVP {fmt(a['bvp_s'])}, NumPy engine {fmt(a['numpy_s'])}, "
                  f"FiPy engine {fmt(a['fipy_s'])} ({a['fipy_sweeps']} sweeps)")
    print("\nSpeed at the default resolution (best of the alternated repeats)")
    for s in out["speed"]:
        print(f"{s['scene']} V={s['V']:g}: from rest NumPy {s['from_rest_s']:.3f}s "
              f"({s['steps_from_rest']} steps, "
              f"{s['n_cells']} cells), FiPy {s['fipy_from_rest_s']:.2f}s ({s['fipy_steps']} steps, "
              f"{s['fipy_sweeps']} sweeps, {s['fipy_ms_per_sweep']:.1f} ms per sweep), "
              f"BVP {s['bvp_s']:.3f}s; "
              f"FiPy/NumPy {s['fipy_over_numpy']:.0f}x, FiPy/BVP {s['fipy_over_bvp']:.0f}x, "
              f"NumPy/BVP {s['numpy_over_bvp']:.2f}x; "
              f"warm from V-0.1: NumPy {s['warm_from_transient_s']:.3f}s "
              f"({s['steps_warm']} steps), FiPy {s['fipy_warm_from_transient_s']:.2f}s "
              f"({s['fipy_sweeps_warm']} sweeps); warm from BVP {s['warm_from_bvp_s']:.3f}s "
              f"({s['steps_warm_bvp']} steps)")
    k = out["skips"]
    print(f"\nSkips: residual {k['residual_fast_cells_only_ms']:.3f} ms with fast closures only in "
          f"fast cells ({100 * k['fast_cell_fraction']:.0f}% of {k['n_cells']}); Jacobian coloured "
          f"{k['jacobian_coloured_ms']:.1f} ms vs column by column "
          f"{k['jacobian_column_by_column_ms']:.0f} ms "
          f"(max rel. difference {k['jacobian_max_relative_difference']:.1e}); the same residual by the FiPy "
          f"assembly {k['fipy_assembly_residual_ms']:.1f} ms, with the derivatives of a coupled sweep "
          f"{k.get('fipy_assembly_refresh_with_derivatives_ms', math.nan):.1f} ms")
    print(f"Jacobian reuse: from rest {k['jacobian_lagged_s']:.3f}s ({k['jacobian_lagged_steps']} steps, "
          f"{k['jacobian_lagged_residual_calls']} residuals) vs fresh every step "
          f"{k['jacobian_every_step_s']:.3f}s ({k['jacobian_every_step_steps']} steps, "
          f"{k['jacobian_every_step_residual_calls']} residuals); same S to {k['jacobian_lag_same_S']:.1e}")
    for s in out["physical"]:
        print(f"Physical mode {s['scene']}: {s['seconds']:.2f}s to steady state from rest "
              f"({s['physical_steps']} time-accurate steps to t = {s['physical_time']:.1f}, then "
              f"{s['steps'] - s['physical_steps']} continuation steps); |delta - delta_pseudo| = "
              f"{s['delta_diff']:.1e}, |S/S_pseudo - 1| = {s['S_diff']:.1e}")
    prof = out.get("fipy_profile")
    if prof:
        print(f"\nFiPy engine, {prof['scene']} V={prof['V']:g} from rest: {prof['total_s']:.3f}s, "
              f"{prof['steps']} steps, {prof['sweeps']} sweeps, {prof['ms_per_step']:.1f} ms per step")
        for k, v in prof["parts"].items():
            print(f"  {k:45s} {v['seconds']:7.3f}s {100 * v['share']:5.1f}%")
    n_ok = sum(r["passed"] for r in out["sweep"])
    n_fp = sum(r["fipy"]["passed"] and r["fipy"]["same_as_numpy"] for r in out["sweep"])
    env = out.get("environment", {})
    print(f"\n{n_ok}/{len(out['sweep'])} sweep cases within the issue-3 tolerances (NumPy engine), "
          f"{n_fp}/{len(out['sweep'])} for the FiPy engine (and agreeing with the NumPy engine); "
          f"total {out['total_seconds']:.0f}s; load average before {env.get('load_average_before')}, "
          f"after {env.get('load_average_after')}")
