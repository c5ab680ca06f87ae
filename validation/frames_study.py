"""Stability verdicts in every time-dependent frame: both paper scenes, both drivings, per segment.

Run::

    python validation/frames_study.py            # writes validation/results/frames_study.json
    python validation/frames_study.py --quick    # fewer points (a smoke run, not written)

A frame changes the time derivatives only (``ModelOptions(frame=...,
bed_response=...)``; docs/guide/time-dependent-frames.md), so the steady
states are traced once (``granflow.branch``, planar h = 70, g = 0.05 and
annular h = 50, V in ``V_RANGE``, with extra states at prescribed delta
above the fold and on the state without fast flow) and every state gets a
verdict in each frame of :data:`FRAMES` under both drivings (the sharp-interface
reference, ``point_stability(method="sharp")``, n = 16 with its check at 24).
For each scene it then records

1. per segment (bed, lower, the sliver between the fold and the isochoric
   frame's Hopf point, upper) the verdicts and the range of rates in each
   frame, and whether every point has the same verdict in every frame;
2. per frame, where the leading rate crosses zero on the upper branch
   (velocity-driven: the Hopf point, located by brentq on the leading rate
   between the fold and the first stable state, with the imaginary part of
   the leading pair there; stress-driven: the real crossing), the same
   crossings as ``granflow.branch(..., stability=True).hopf_points`` finds
   them near the fold (an independent location), and the eigenvalue nearest
   zero at the fold (the fold's zero eigenvalue);
3. at the acceptance points of the stability study (planar V = 0.42249,
   0.42774, 0.43689; annular V = 0.37803, 0.38101; lower segment) the sharp
   rate with its convergence estimate and the finite-volume rate
   (``method="fv"``, the fitted mesh) in every frame and both drivings;
4. at planar V = 0.42249 (velocity-driven) the finite-volume rate against a
   physical-time run perturbed along the leading mode in each frame; in the
   dilatant frame also the mass in the gap and the fixed wall's displacement
   during that run.

Each finished verdict is appended to ``validation/results/frames_study_points.jsonl``
as it is computed. BLAS is limited to one thread inside the eigen-solvers.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import pathlib
import time

import numpy as np
from scipy.optimize import brentq, minimize_scalar

import granflow
from granflow import solve_bvp
from granflow.solvers.sharp import sharp_stability
from granflow.studies import point_stability
from granflow.studies.stability import state_stability
from granflow.studies.stability.verdicts import model_of

# -- parameters ---------------------------------------------------------------------------------
RESULTS = pathlib.Path(__file__).resolve().parent / "results"
OUT = RESULTS / "frames_study.json"
POINTS = RESULTS / "frames_study_points.jsonl"
FRAMES = {"isochoric": {}, "frozen bed": {"bed_response": "frozen"},
          "dilatant": {"frame": "dilatant"},
          "dilatant, frozen bed": {"frame": "dilatant", "bed_response": "frozen"}}
DRIVES = ("velocity", "stress")
V_RANGE = (0.3, 3.0)
ACCEPTANCE = {"planar": (0.42249, 0.42774, 0.43689), "annular": (0.37803, 0.38101)}
#: extra states above the fold: delta = delta_fold (1 + f)
ABOVE_FOLD = (0.002, 0.01, 0.03, 0.06, 0.1, 0.15, 0.2, 0.3, 0.4, 0.6, 0.8)
BED_POINTS = 5
BVP_TOL = 1e-10
SHARP_N = 16
NONLINEAR_V = 0.42249


def scenes():
    return {"planar": granflow.Planar(h=70, g=0.05), "annular": granflow.Annular(h=50)}


def in_frame(state, options):
    """The same steady state, its scene in another frame (a frame changes no steady state)."""
    sc = state.scene
    return dataclasses.replace(state, scene=sc.replace(options=granflow.ModelOptions(**options)))


def _log(rec):
    with open(POINTS, "a") as f:
        f.write(json.dumps(rec) + "\n")


def _num(x):
    return None if x is None or not math.isfinite(x) else float(x)


# -- the steady states --------------------------------------------------------------------------
def fold_of(scene, d_guess):
    """The fold of V(delta): the minimum of V over delta (BVP at prescribed delta)."""
    r = minimize_scalar(lambda d: solve_bvp(scene, delta=d, tol=BVP_TOL).V,
                        bracket=(0.6 * d_guess, d_guess, 1.5 * d_guess), method="brent", tol=1e-9)
    return float(r.x), float(r.fun)


def states_of(scene, quick):
    """Branch points (fast flow and bed) with their states and segments, plus the extra states."""
    br = granflow.branch(scene, *V_RANGE, keep_states=True)
    labels = br.segment_labels()
    fold = br.fold_points[0]
    d_f, V_f = fold_of(scene, fold.delta)
    pts = [dict(V=float(br.V[i]), delta=float(br.delta[i]), S=float(br.S[i]), segment=labels[i],
                state=st) for i, st in enumerate(br.states)]
    onset = br.onset.no_fast_end if br.onset is not None else math.nan
    if math.isfinite(onset):
        for V in np.linspace(V_RANGE[0], onset, BED_POINTS + 2)[1:-1]:
            st = solve_bvp(scene.with_V(float(V)), tol=BVP_TOL)
            if st.success and st.delta == 0.0:
                pts.append(dict(V=float(st.V), delta=0.0, S=float(st.S), segment="bed", state=st))
    for f in (ABOVE_FOLD[::3] if quick else ABOVE_FOLD):
        st = solve_bvp(scene, delta=d_f * (1 + f), tol=BVP_TOL)
        if st.success:
            pts.append(dict(V=float(st.V), delta=float(st.delta), S=float(st.S), segment="upper",
                            state=st))
    fst = solve_bvp(scene, delta=d_f, tol=BVP_TOL)
    pts.append(dict(V=float(fst.V), delta=d_f, S=float(fst.S), segment="fold", state=fst))
    if quick:
        pts = [p for k, p in enumerate(pts) if k % 4 == 0 or p["segment"] in ("fold", "lower")]
    pts.sort(key=lambda p: (p["delta"] > 0, p["delta"], p["V"]))
    return pts, dict(delta=d_f, V=V_f, S=float(fst.S)), br


def sharp_rate(state, options, drive, n=SHARP_N, k=4):
    res = sharp_stability(in_frame(state, options), drive=drive, n=n, k=k, vectors=False)
    return res


# -- zero crossings of the leading rate ---------------------------------------------------------
def crossing(scene, options, drive, lo, hi, f_lo, f_hi):
    """Where the leading sharp rate changes sign between delta = lo and hi (brentq)."""
    cache = {}

    def rate(d):
        if d not in cache:
            st = solve_bvp(scene, delta=d, tol=BVP_TOL)
            cache[d] = (st, sharp_rate(st, options, drive, n=24))
        return cache[d][1].growth_rate

    d = brentq(rate, lo, hi, xtol=1e-8, rtol=1e-10)
    rate(d)
    st, res = cache[d]
    lead = res.eigenvalues[0]
    return dict(delta=float(d), V=float(st.V), S=float(st.S), rate=_num(res.growth_rate),
                imag=float(abs(lead.imag)), kind="hopf" if abs(lead.imag) > 1e-6 else "real",
                bracket=[float(lo), float(hi)], rates=[_num(f_lo), _num(f_hi)])


def branch_hopf_points(scene, fold):
    """``Branch.hopf_points`` of ``granflow.branch(..., stability=True)`` near the fold, per frame.

    An independent location of the same crossings (Brent on the leading rate along the
    branch, refined to 1e-7 in V) to set against :func:`crossing`.
    """
    out = {}
    for name, options in FRAMES.items():
        sc = scene.replace(options=granflow.ModelOptions(**options))
        br = granflow.branch(sc, fold["V"] - 0.005, fold["V"] + 0.01, stability=True)
        out[name] = [c.to_dict() for c in br.hopf_points]
    return out


def find_crossings(scene, pts, rates):
    """Per frame and drive: the first sign change of the leading rate above the fold."""
    out = {}
    upper = [p for p in pts if p["segment"] in ("fold", "upper")]
    upper.sort(key=lambda p: p["delta"])
    for name, options in FRAMES.items():
        out[name] = {}
        for drive in DRIVES:
            seq = [(p["delta"], rates[id(p)][name][drive]) for p in upper
                   if rates[id(p)][name][drive] is not None]
            found = None
            for (d0, r0), (d1, r1) in zip(seq[:-1], seq[1:]):
                if r0 > 0 >= r1:
                    found = crossing(scene, options, drive, d0, d1, r0, r1)
                    break
            out[name][drive] = found
    return out


# -- the study of one scene ---------------------------------------------------------------------
def segment_of(p, hopf_delta):
    if p["segment"] == "fold":
        return "sliver"
    if p["segment"] != "upper":
        return p["segment"]
    return "sliver" if hopf_delta is not None and p["delta"] <= hopf_delta else "upper"


def summarise(pts, rates, verdicts, hopf_delta):
    """Per drive and segment: the verdicts and rates in each frame, and whether they all agree."""
    out = {}
    for drive in DRIVES:
        out[drive] = {}
        for seg in ("bed", "lower", "sliver", "upper"):
            sel = [p for p in pts if segment_of(p, hopf_delta) == seg]
            if not sel:
                continue
            by = {}
            for name in FRAMES:
                g = [rates[id(p)][name][drive] for p in sel if rates[id(p)][name][drive] is not None]
                v = [verdicts[id(p)][name][drive] for p in sel]
                by[name] = dict(unstable=v.count("unstable"), stable=v.count("stable"),
                                marginal=v.count("marginal"), none=v.count(None),
                                rate_min=_num(min(g)) if g else None,
                                rate_max=_num(max(g)) if g else None)
            differ = [dict(V=p["V"], delta=p["delta"],
                           verdicts={n: verdicts[id(p)][n][drive] for n in FRAMES})
                      for p in sel if len({verdicts[id(p)][n][drive] for n in FRAMES}) > 1]
            out[drive][seg] = dict(points=len(sel), same_in_every_frame=not differ,
                                   V_range=[min(p["V"] for p in sel), max(p["V"] for p in sel)],
                                   delta_range=[min(p["delta"] for p in sel),
                                                max(p["delta"] for p in sel)],
                                   by_frame=by, differing=differ)
    return out


def acceptance(scene, kind, fold):
    """Sharp and fv rates in every frame at the acceptance points (lower segment, below the fold)."""
    rows = []
    for V in ACCEPTANCE[kind]:
        d = brentq(lambda d, V=V: solve_bvp(scene, delta=d, tol=BVP_TOL).V - V,
                   1e-3, fold["delta"] * (1 - 1e-6), xtol=1e-12)
        st = solve_bvp(scene, delta=d, tol=BVP_TOL)
        for drive in DRIVES:
            row = dict(V=V, delta=float(st.delta), drive=drive, frames={})
            for name, options in FRAMES.items():
                s = in_frame(st, options)
                a = sharp_stability(s, drive=drive, n=SHARP_N, k=2, vectors=False)
                b = point_stability(s, method="fv", drive=drive, n_eigs=2)
                g = b["growth_rate"]
                row["frames"][name] = dict(
                    sharp=_num(a.growth_rate), sharp_error=_num(a.rate_error), fv=_num(g),
                    fv_unknowns=b.get("n"), fv_eigen_method=b.get("eigen_method"),
                    rel_diff=None if g is None or a.growth_rate is None
                    else float((g - a.growth_rate) / abs(a.growth_rate)),
                    verdict=a.verdict)
                _log(dict(kind=kind, what="acceptance", V=V, drive=drive, frame=name,
                          **row["frames"][name]))
            rows.append(row)
    return rows


def nonlinear(scene):
    """fv linear rate against a physical-time run along the leading mode (velocity-driven)."""
    out = []
    st0 = solve_bvp(scene, delta=0.24996236118036497, tol=BVP_TOL)
    for name, options in FRAMES.items():
        st = in_frame(st0, options)
        t0 = time.perf_counter()
        res = state_stability(st, method="fv", nonlinear=True)
        rec = dict(frame=name, V=float(st.V), delta=float(st.delta), growth_rate=_num(res.growth_rate),
                   nonlinear_rate=_num(res.info.get("nonlinear_rate")),
                   seconds=time.perf_counter() - t0)
        if options.get("frame") == "dilatant":
            tr = res.info["state"]
            model, x = model_of(tr, "velocity")
            v = res.eigenvectors[:, 0].real
            v = v / np.max(np.abs(v))
            rate = abs(res.growth_rate)
            t_end = 2.0 / rate
            times, _, info = model.run(t_end, x + 1e-4 * v, dt0=0.002 / rate, dt_max=0.02 / rate)
            sb = info["steps_bottom"]
            m = sb["mass"]
            rec.update(mass_steps=len(m), mass_max_rel_change=float(np.max(np.abs(m - m[0])) / m[0]),
                       bottom_final=float(sb["bottom"][-1]), run_t_end=float(times[-1]),
                       run_status=info["status"])
        out.append(rec)
        _log(dict(what="nonlinear", **rec))
    return out


def study_scene(kind, scene, quick):
    t0 = time.perf_counter()
    pts, fold, br = states_of(scene, quick)
    rates, verdicts = {}, {}
    for p in pts:
        rates[id(p)], verdicts[id(p)] = {}, {}
        for name, options in FRAMES.items():
            rates[id(p)][name], verdicts[id(p)][name] = {}, {}
            for drive in DRIVES:
                res = sharp_rate(p["state"], options, drive)
                g = res.growth_rate if res.success or res.growth_rate is not None else None
                rates[id(p)][name][drive] = _num(g)
                verdicts[id(p)][name][drive] = res.verdict
                _log(dict(kind=kind, what="point", V=p["V"], delta=p["delta"], segment=p["segment"],
                          frame=name, drive=drive, rate=_num(g), verdict=res.verdict,
                          rate_error=_num(res.rate_error), success=bool(res.success)))
    cross = find_crossings(scene, pts, rates)
    hopf_default = (cross["isochoric"]["velocity"] or {}).get("delta")
    # at the fold: the leading rate and the eigenvalue nearest zero, in every frame
    fst = next(p["state"] for p in pts if p["segment"] == "fold")
    at_fold = {}
    for name, options in FRAMES.items():
        at_fold[name] = {}
        for drive in DRIVES:
            res = sharp_rate(fst, options, drive, n=24, k=6)
            z = res.eigenvalues[int(np.argmin(np.abs(res.eigenvalues)))]
            at_fold[name][drive] = dict(leading=_num(res.growth_rate), nearest_zero=[float(z.real),
                                                                                    float(z.imag)])
    points = [dict(V=p["V"], delta=p["delta"], S=p["S"], segment=segment_of(p, hopf_default),
                   rates=rates[id(p)], verdicts=verdicts[id(p)]) for p in pts]
    out = dict(fold=dict(fold, frames=at_fold), points=points, crossings=cross,
               branch_hopf_points=branch_hopf_points(scene, fold),
               segments=summarise(pts, rates, verdicts, hopf_default),
               S_min=next(({"V": f.V, "delta": f.delta} for f in br.folds if f.kind == "S_min"),
                          None))
    if not quick:
        out["acceptance"] = acceptance(scene, kind, fold)
        if kind == "planar":
            out["nonlinear"] = nonlinear(scene)
    out["seconds"] = time.perf_counter() - t0
    return out


def verdict_lines(data):
    lines = []
    for kind, e in data["scenes"].items():
        for drive in DRIVES:
            for seg, s in e["segments"][drive].items():
                rng = "; ".join(f"{n} {fr['rate_min']:.3g} to {fr['rate_max']:.3g}"
                                for n, fr in s["by_frame"].items() if fr["rate_min"] is not None)
                same = ("the same verdict in every frame" if s["same_in_every_frame"] else
                        f"verdicts differ between frames at {len(s['differing'])} of "
                        f"{s['points']} points")
                lines.append(f"{kind}, {drive}-driven, {seg} ({s['points']} points): {same}; "
                             f"rates {rng}")
        for name, c in e["crossings"].items():
            h = c.get("velocity")
            lines.append(f"{kind}, {name}: velocity-driven zero of the leading rate above the fold "
                         + (f"at delta = {h['delta']:.5g}, V = {h['V']:.8g} ({h['kind']}, "
                            f"frequency {h['imag']:.3g}; {h['V'] - e['fold']['V']:.2g} above the "
                            "fold in V)" if h else "not found in the traced range"))
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer points, nothing written")
    args = ap.parse_args(argv)
    from granflow.solvers.linalg.eigen import blas_threads
    t0 = time.perf_counter()
    if not args.quick:
        POINTS.write_text("")
    data = dict(frames=FRAMES, V_range=list(V_RANGE), drives=list(DRIVES), sharp_n=SHARP_N,
                scenes={})
    with blas_threads(1):
        for kind, scene in scenes().items():
            data["scenes"][kind] = study_scene(kind, scene, args.quick)
    data["verdict"] = verdict_lines(data)
    data["seconds"] = time.perf_counter() - t0
    for line in data["verdict"]:
        print(line)
    if not args.quick:
        OUT.write_text(json.dumps(data, indent=1))
        print(f"written {OUT}")


if __name__ == "__main__":
    main()
