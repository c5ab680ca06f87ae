"""Accuracy, grid convergence, work-precision and speed of the transient solver against the BVP.

Run:  python validation/bench_transient.py [--quick] [--ratios]

Everything is measured in this one run and written to
validation/results/transient_benchmark.json; a table is printed.

1. Accuracy sweep (issue 3): both paper sets over V in [0.7, 5], g in
   [0.05, 0.5], h from 30 to 200, and the delta = 0 states (planar V = 0.2, the
   Fig. 7 cases V = 0.0015, g = 0.24, h = 4, 7, 10), large gravity (g = 5 to
   100, where the default spacing follows the pressure scale height at the
   wall) and deep gaps (h = 1000 to 1e4, where the mesh stops 250 decay
   lengths below the fine zone): default resolution, from rest, with both
   engines (NumPy Newton steps and FiPy sweeps).
   Criteria: delta within max(1e-3 delta, 0.01), S within 1e-3 relative, u within
   1e-3 V in the fast flow and 1e-2 relative in the bed down to u/V = 1e-6; the
   FiPy engine also against the NumPy engine on the same mesh: delta within
   1e-6 max(delta, 1), S within 1e-6 relative (the two solve the same discrete
   equations to the same tolerance). Each case records both engines' steps,
   the FiPy engine's sweeps and segregated (fall-back) steps, and the time
   ratios FiPy / NumPy and FiPy / BVP of the same run.
2. Grid convergence: five or more resolutions (fine spacing, bed growth and
   largest bed cell refined together), errors against a tight BVP, fitted
   orders; both engines at each resolution.
3. Work-precision: error in S against run time for both engines at those
   resolutions (and the FiPy engine's sweeps) and for the BVP at several
   tolerances, and the time ratios at equal accuracy.
4. Speed at the default resolution: from rest (both engines and the BVP,
   alternated in the same run), warm-started from the solution at a
   neighbouring V (V - 0.1), the residual of each assembly and its share of
   fast cells, and what the skips save (coloured Jacobian against a
   column-by-column one; Jacobian reuse between steps; warm start).
5. Physical mode from rest against pseudo mode.
6. Where the FiPy engine's time goes: one solve of the paper's planar case
   from rest with its parts timed (the terms' refresh, the switch's
   derivatives, the build of the matrix, FiPy's LU solve, the residual).
7. The ratios to the cold BVP in one run (``--ratios`` measures these
   alone): the transient solve from rest of the paper's two cases (steps,
   time per step, time in Jacobians, linear solves and residuals) and the
   finite-volume verdicts at the acceptance points of the stability study,
   with the load average before and after.

Timings are single-threaded when run as below (OPENBLAS_NUM_THREADS=1);
the load average of the machine is recorded before and after.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from functools import partial

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.dirname(HERE))

from transient_bench_report import report, report_ratios  # noqa: E402
from transient_cases import (  # noqa: E402
    ACCEPTANCE,
    SPEED_CASES,
    acceptance_state,
    errors,
    passed,
    sweep_cases,
)

import granflow  # noqa: E402
from granflow.scenes import Annular, Planar  # noqa: E402
from granflow.solvers.bvp.solve import solve_bvp  # noqa: E402
from granflow.solvers.transient import (  # noqa: E402
    TransientModel,
    coloured_jacobian,
    default_mesh,
    solve_transient,
)
from granflow.solvers.transient.fipy_terms import FipyAssembly  # noqa: E402

RESULTS = os.path.join(HERE, "results", "transient_benchmark.json")


def timed(fn, repeat=1):
    best, out = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def reference(sc):
    """The BVP state of a scene, and how it was started.

    Cold when that converges; otherwise (the cold BVP fails at g >= 5) from
    a transient state on a fine mesh (dx_fine = 0.0025), a start the BVP
    then leaves for its own solution.
    """
    try:
        ref, t = timed(partial(solve_bvp, sc))
    except ValueError:
        ref, t = None, math.nan
    if ref is not None and ref.success:
        return ref, t, "cold"
    start = solve_transient(sc, dx_fine=0.0025)
    ref, t = timed(partial(solve_bvp, sc, guess=start))
    return ref, t, "from a fine transient state"


def run_sweep(quick):
    rows = []
    for label, sc in sweep_cases(quick):
        ref, t_bvp, ref_start = reference(sc)
        res, t_fv = timed(partial(solve_transient, sc))
        fp, t_fp = timed(partial(solve_transient, sc, engine="fipy"))
        e = errors(res, ref) if res.success and ref.success else {}
        ef = errors(fp, ref) if fp.success and ref.success else {}
        same = bool(fp.success and res.success and fp.info["n_cells"] == res.info["n_cells"]
                    and abs(fp.delta - res.delta) <= 1e-6 * max(res.delta, 1.0)
                    and abs(fp.S / res.S - 1.0) <= 1e-6)
        rows.append(dict(set=label, scene=sc.kind, h=sc.h, V=sc.V, g=getattr(sc, "g", 0.0),
                         delta_bvp=ref.delta, S_bvp=ref.S, delta=res.delta, S=res.S,
                         success=bool(res.success), steps=res.info.get("steps"),
                         n_cells=res.info.get("n_cells"), remeshes=res.info.get("remeshes"),
                         t_transient=t_fv, t_bvp=t_bvp, bvp_start=ref_start, errors=e,
                         dx_fine=res.info.get("dx_fine"),
                         delta_tol=max(1e-3 * ref.delta, 0.01), passed=passed(res, ref, e),
                         fipy=dict(success=bool(fp.success), delta=fp.delta, S=fp.S, seconds=t_fp,
                                   steps=fp.info.get("steps"), sweeps=fp.info.get("sweeps"),
                                   segregated_steps=fp.info.get("segregated_steps"),
                                   over_numpy=t_fp / t_fv, over_bvp=t_fp / t_bvp if t_bvp else None,
                                   errors=ef, passed=passed(fp, ref, ef), same_as_numpy=same,
                                   delta_diff=abs(fp.delta - res.delta),
                                   S_rel_diff=abs(fp.S / res.S - 1.0), message=fp.message)))
    return rows


def refined(r):
    """Mesh keywords of refinement level r (r = 1: the default resolution)."""
    return dict(dx_fine=0.1 / r, growth=1.0 + 0.12 / r)


def fitted_order(hs, errs):
    hs, errs = np.asarray(hs, float), np.asarray(errs, float)
    ok = errs > 0
    if ok.sum() < 2:
        return math.nan
    return float(np.polyfit(np.log(hs[ok]), np.log(errs[ok]), 1)[0])


def run_convergence(quick):
    levels = (0.25, 0.5, 1.0, 2.0, 4.0)
    out = []
    for sc in (Planar(h=70, V=2.0, g=0.05), Annular(h=50, V=2.5)):
        ref = solve_bvp(sc, tol=1e-10, max_nodes=200000)
        lam = sc.decay_length
        pts, fipy_pts = [], []
        for r in levels:
            kw = dict(refined(r), dx_max=min(lam / r, 4 * lam), tol=1e-11)
            res, t = timed(partial(solve_transient, sc, **kw))
            e = errors(res, ref)
            pts.append(dict(level=r, dx_fine=kw["dx_fine"], n_cells=res.info["n_cells"],
                            success=bool(res.success), seconds=t, **{f"err_{k}": v for k, v in e.items()}))
            fp, t = timed(partial(solve_transient, sc, engine="fipy", **kw))
            e = errors(fp, ref)
            fipy_pts.append(dict(level=r, dx_fine=kw["dx_fine"], n_cells=fp.info["n_cells"],
                                 success=bool(fp.success), seconds=t, sweeps=fp.info["sweeps"],
                                 steps=fp.info["steps"], err_S=e["S"], err_delta=e["delta"],
                                 S_rel_diff_numpy=abs(fp.S / res.S - 1.0)))
        hs = [p["dx_fine"] for p in pts]
        orders = {k: fitted_order(hs, [p[f"err_{k}"] for p in pts])
                  for k in ("delta", "S", "u_fast", "u_bed", "lnT_fast")}
        out.append(dict(scene=sc.kind, h=sc.h, V=sc.V, delta_ref=ref.delta, S_ref=ref.S,
                        points=pts, fipy_points=fipy_pts, orders=orders))
    return out


def run_work_precision(conv):
    """Error in S against time: both engines and the BVP, and the time ratios at equal accuracy."""
    out = []
    for c in conv:
        sc = Planar(h=70, V=2.0, g=0.05) if c["scene"] == "planar" else Annular(h=50, V=2.5)
        ref = solve_bvp(sc, tol=1e-11, max_nodes=400000)
        bvp_pts = []
        for tol in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8):
            res, t = timed(partial(solve_bvp, sc, tol=tol), repeat=2)
            bvp_pts.append(dict(tol=tol, seconds=t, err_S=abs(res.S / ref.S - 1.0),
                                err_delta=abs(res.delta - ref.delta), success=bool(res.success)))
        fv_pts = [dict(dx_fine=p["dx_fine"], seconds=p["seconds"], err_S=p["err_S"],
                       err_delta=p["err_delta"]) for p in c["points"]]
        fipy_pts = [dict(dx_fine=p["dx_fine"], seconds=p["seconds"], sweeps=p["sweeps"],
                         err_S=p["err_S"], err_delta=p["err_delta"], success=p["success"])
                    for p in c.get("fipy_points", [])]
        ratios, fipy_ratios, at_equal = {}, {}, []
        for target in (1e-3, 1e-4, 1e-5):
            tf, tb, tp = _time_at(fv_pts, target), _time_at(bvp_pts, target), _time_at(fipy_pts, target)
            ratios[f"{target:g}"] = (tf / tb) if (tf and tb) else None
            fipy_ratios[f"{target:g}"] = (tp / tb) if (tp and tb) else None
            best = min((p for p in fipy_pts if p["success"] and p["err_S"] <= target),
                       key=lambda p: p["seconds"], default=None)
            at_equal.append(dict(err_S=target, bvp_s=tb, numpy_s=tf, fipy_s=tp,
                                 fipy_sweeps=None if best is None else best["sweeps"]))
        out.append(dict(scene=c["scene"], transient=fv_pts, fipy=fipy_pts, bvp=bvp_pts,
                        time_ratio_at_err_S=ratios, fipy_time_ratio_at_err_S=fipy_ratios,
                        at_equal_error=at_equal))
    return out


def _time_at(pts, target):
    """Shortest time of the points reaching err_S <= target (None when none does)."""
    ok = [p["seconds"] for p in pts if p["err_S"] <= target]
    return min(ok) if ok else None


def run_speed(repeat):
    """From rest at the default resolution: NumPy engine, FiPy engine and BVP, alternated."""
    out = []
    for sc, V_near in SPEED_CASES:
        best = dict(numpy=math.inf, fipy=math.inf, bvp=math.inf)
        cold = fp = None
        for _ in range(repeat):           # alternated, so that the load hits all three alike
            cold, t = timed(partial(solve_transient, sc))
            best["numpy"] = min(best["numpy"], t)
            fp, t = timed(partial(solve_transient, sc, engine="fipy"))
            best["fipy"] = min(best["fipy"], t)
            _, t = timed(partial(solve_bvp, sc))
            best["bvp"] = min(best["bvp"], t)
        near = solve_transient(sc.with_V(V_near))
        warm, t_warm = timed(partial(solve_transient, sc, initial=near), repeat=repeat)
        near_bvp = solve_bvp(sc.with_V(V_near))
        warm_b, t_warm_b = timed(partial(solve_transient, sc, initial=near_bvp), repeat=repeat)
        fp_warm, t_fp_warm = timed(partial(solve_transient, sc, engine="fipy", initial=near),
                                   repeat=repeat)
        out.append(dict(scene=sc.kind, V=sc.V, from_rest_s=best["numpy"],
                        steps_from_rest=cold.info["steps"],
                        fipy_from_rest_s=best["fipy"], fipy_steps=fp.info["steps"],
                        fipy_sweeps=fp.info["sweeps"], fipy_segregated_steps=fp.info["segregated_steps"],
                        fipy_ms_per_sweep=1e3 * best["fipy"] / max(fp.info["sweeps"], 1),
                        fipy_over_numpy=best["fipy"] / best["numpy"],
                        fipy_over_bvp=best["fipy"] / best["bvp"],
                        numpy_over_bvp=best["numpy"] / best["bvp"],
                        fipy_delta_diff=abs(fp.delta - cold.delta),
                        fipy_S_rel_diff=abs(fp.S / cold.S - 1.0),
                        warm_from_transient_s=t_warm, steps_warm=warm.info["steps"],
                        warm_from_bvp_s=t_warm_b, steps_warm_bvp=warm_b.info["steps"],
                        fipy_warm_from_transient_s=t_fp_warm, fipy_sweeps_warm=fp_warm.info["sweeps"],
                        bvp_s=best["bvp"], n_cells=cold.info["n_cells"],
                        residual_calls_from_rest=cold.info["residual_calls"]))
    return out


def run_skips():
    """What each skip saves, measured on the default planar case."""
    sc = Planar(h=70, V=2.0, g=0.05)
    res = solve_transient(sc)
    m = TransientModel(sc, default_mesh(sc, fine_depth=res.info["fine_depth"]))
    x = res.info["state"]
    k = 300

    def per_call(model):
        t0 = time.perf_counter()
        for _ in range(k):
            model.residual(x)
        return (time.perf_counter() - t0) / k

    t_skip = per_call(m)
    frac_fast = float(np.mean(m.evaluate(x).fast_frac > 0))
    # coloured Jacobian against one residual per column
    _, t_col = timed(partial(coloured_jacobian.jacobian, m, x), repeat=3)
    R0 = m.residual(x)

    def dense():
        h = coloured_jacobian._fd_steps(m, x)
        J = np.empty((x.size, x.size))
        for j in range(x.size):
            xp = x.copy()
            xp[j] += h[j]
            J[:, j] = (m.residual(xp) - R0) / h[j]
        return J
    Jd, t_dense = timed(dense)
    f = FipyAssembly(m)
    f.set_state(x)
    f.evaluation()

    def fipy_residual():
        f.set_state(x)
        return f.evaluation()
    _, t_fipy_newton = timed(fipy_residual, repeat=20)      # the refresh with the Newton part
    f.linearise = False                                     # the terms' values and the residual
    _, t_fipy = timed(fipy_residual, repeat=20)
    Jc = coloured_jacobian.jacobian(m, x).toarray()
    jac_diff = float(np.max(np.abs(Jc - Jd)) / np.max(np.abs(Jd)))
    # Jacobian reuse in the pseudo-time steps (default: refreshed every 5 steps, or at 3 when
    # the residual stops falling) against a fresh Jacobian every step
    import functools

    import granflow.solvers.transient.solve as solve_mod
    orig = solve_mod.pseudo_transient
    lag = {}
    for age in (1, 3):                  # 3: the defaults
        solve_mod.pseudo_transient = (functools.partial(orig, jac_age=1, jac_min_age=1)
                                      if age == 1 else orig)
        try:
            r, t = timed(partial(solve_transient, sc), repeat=3)
        finally:
            solve_mod.pseudo_transient = orig
        lag[age] = (t, r.info["steps"], r.info["residual_calls"], r.S)
    return dict(jacobian_every_step_s=lag[1][0], jacobian_every_step_steps=lag[1][1],
                jacobian_every_step_residual_calls=lag[1][2],
                jacobian_lagged_s=lag[3][0], jacobian_lagged_steps=lag[3][1],
                jacobian_lagged_residual_calls=lag[3][2],
                jacobian_lag_same_S=abs(lag[1][3] / lag[3][3] - 1.0),
                residual_fast_cells_only_ms=t_skip * 1e3, fast_cell_fraction=frac_fast, n_cells=m.n,
                jacobian_coloured_ms=t_col * 1e3, jacobian_column_by_column_ms=t_dense * 1e3,
                jacobian_max_relative_difference=jac_diff, fipy_assembly_residual_ms=t_fipy * 1e3,
                fipy_assembly_refresh_with_derivatives_ms=t_fipy_newton * 1e3,
                annular_gravity="p(y), r(y) and ln T_switch(y) are computed once per model, so "
                                "neither scene evaluates pressure or gravity terms inside a step")


def run_physical():
    """Physical mode from rest: time-accurate start-up, then continuation; same state as pseudo."""
    out = []
    for sc in (Planar(h=70, V=2.0, g=0.05), Annular(h=50, V=2.5)):
        a = solve_transient(sc)
        b, t = timed(partial(solve_transient, sc, mode="physical"))
        out.append(dict(scene=sc.kind, seconds=t, success=bool(b.success), steps=b.info["steps"],
                        physical_steps=b.info["physical_steps"], physical_time=b.info["physical_time"],
                        delta_diff=abs(a.delta - b.delta), S_diff=abs(b.S / a.S - 1.0)))
    return out


def run_profile(repeat=3):
    """The FiPy engine's time by part: one solve of the planar case from rest, its parts timed.

    Each part is wrapped in a timer (no profiler overhead on the rest): the
    terms' refresh (momentum, energy and pressure terms), the energy
    balance's derivatives through the switch (:mod:`.fipy_interface`, part
    of the refresh), the assembly of the system's entries, the matrix, FiPy's
    LU solve and the residual. The best of ``repeat`` solves.
    """
    import fipy.solvers

    from granflow.solvers.transient import fipy_shim, fipy_system, fipy_terms
    sc = Planar(h=70, V=2.0, g=0.05)
    solver_cls = type(fipy_terms.linear_solver())
    parts = {"refresh (all terms, derivatives included)": (fipy_terms.FipyAssembly, "refresh"),
             "of which the switch's derivatives": (fipy_terms, "add_interface_derivatives"),
             "entries of the system (build)": (fipy_system.System, "build"),
             "matrix of the solver suite": (fipy_system.System, "_matrix"),
             "FiPy's LU solve (_solve_)": (solver_cls, "_solve_"),
             "residual from the face fluxes": (fipy_shim.Terms, "residual")}
    originals = {k: getattr(owner, name) for k, (owner, name) in parts.items()}
    spent = dict.fromkeys(parts, 0.0)

    def timed(key, fn):
        def wrapper(*args, **kw):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kw)
            finally:
                spent[key] += time.perf_counter() - t0
        return wrapper

    best = None
    solve_transient(sc, engine="fipy")               # imports and caches warmed
    for _ in range(repeat):
        for key in spent:
            spent[key] = 0.0
        for key, (owner, name) in parts.items():
            setattr(owner, name, timed(key, originals[key]))
        try:
            res, total = timed_call(partial(solve_transient, sc, engine="fipy"))
        finally:
            for key, (owner, name) in parts.items():
                setattr(owner, name, originals[key])
        if best is None or total < best[0]:
            best = (total, dict(spent), res.info["steps"], res.info["sweeps"])
    total, spent, steps, sweeps = best
    rows = {k: dict(seconds=v, share=v / total) for k, v in spent.items()}
    return dict(scene="planar", V=2.0, total_s=total, steps=steps, sweeps=sweeps,
                ms_per_step=1e3 * total / steps, parts=rows, suite=str(fipy.solvers.solver_suite))


def timed_call(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def run_ratios(repeat):
    """The issue's ratios in one run: the transient solve from rest and the fv verdicts, over the BVP.

    From rest: the paper's two cases at the default resolution, the NumPy
    engine alternated with the cold BVP (best of ``repeat`` each), with the
    steps and where the transient's time went (``info["timing"]``). Verdicts:
    ``point_stability(method="fv")`` at the acceptance points of the stability
    study, both drivings, against the cold BVP of the same scene and V in the
    same run (as in ``bench_branch.py``), and the median against the paper's
    planar BVP. The 1-minute load average before and after.
    """
    from granflow.studies.stability.verdicts import point_stability
    out = dict(repeat=repeat, cpu_count=os.cpu_count(), load_before=os.getloadavg(),
               transient=[], verdicts=[])
    for sc, _ in SPEED_CASES:
        solve_transient(sc)                                 # imports and caches warmed
        best_t = best_b = math.inf
        for _ in range(repeat):
            res, t = timed(partial(solve_transient, sc))
            best_t = min(best_t, t)
            _, t = timed(partial(solve_bvp, sc))
            best_b = min(best_b, t)
        out["transient"].append(dict(scene=sc.kind, V=sc.V, transient_s=best_t, bvp_s=best_b,
                                     ratio=best_t / best_b, steps=res.info["steps"],
                                     seconds_per_step=res.info.get("seconds_per_step", math.nan),
                                     timing=res.info.get("timing"), delta=res.delta, S=res.S))
    out["paper_bvp_s"] = out["transient"][0]["bvp_s"]
    for kind, Vs in ACCEPTANCE.items():
        for V in Vs:
            st = acceptance_state(kind, V)
            _, t_bvp = timed(partial(solve_bvp, st.scene), repeat=repeat)
            for drive in ("velocity", "stress"):
                v, t = timed(partial(point_stability, st, method="fv", drive=drive), repeat=repeat)
                out["verdicts"].append(dict(scene=kind, V=V, drive=drive, seconds=t, bvp_s=t_bvp,
                                            ratio=t / t_bvp, growth_rate=v["growth_rate"],
                                            verdict=v["verdict"], n=v.get("n")))
    out["load_after"] = os.getloadavg()
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer sweep cases and repeats")
    ap.add_argument("--ratios", action="store_true",
                    help="only the ratios to the BVP (stored under 'ratios' in the results)")
    args = ap.parse_args(argv)
    if args.ratios:
        return ratios_only(1 if args.quick else 5)
    t0 = time.perf_counter()
    out = dict(granflow=granflow.__version__, quick=args.quick,
               environment=dict(cpu_count=os.cpu_count(), load_average_before=os.getloadavg(),
                                blas_threads=os.environ.get("OPENBLAS_NUM_THREADS")))
    out["sweep"] = run_sweep(args.quick)
    out["convergence"] = run_convergence(args.quick)
    out["work_precision"] = run_work_precision(out["convergence"])
    out["speed"] = run_speed(1 if args.quick else 3)
    out["skips"] = run_skips()
    out["physical"] = run_physical()
    out["fipy_profile"] = run_profile(1 if args.quick else 3)
    out["ratios"] = run_ratios(1 if args.quick else 5)
    out["total_seconds"] = time.perf_counter() - t0
    out["environment"]["load_average_after"] = os.getloadavg()
    os.makedirs(os.path.dirname(RESULTS), exist_ok=True)
    with open(RESULTS, "w") as fh:
        json.dump(out, fh, indent=1, default=float)
    report(out)
    report_ratios(out["ratios"])
    return 0 if all(r["passed"] and r["fipy"]["passed"] and r["fipy"]["same_as_numpy"]
                    for r in out["sweep"]) else 1


def ratios_only(repeat):
    """Measure the ratios alone and store them under "ratios" in the results (the rest kept)."""
    out = {}
    if os.path.exists(RESULTS):
        with open(RESULTS) as fh:
            out = json.load(fh)
    out["ratios"] = run_ratios(repeat)
    with open(RESULTS, "w") as fh:
        json.dump(out, fh, indent=1, default=float)
    report_ratios(out["ratios"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
