"""Stability of the branch on which delta decreases as V grows: both scenes, both drivings, both methods.
======================================================================================================

For the paper's planar (h = 70, g = 0.05) and annular (h = 50) sets it

1. traces every steady state over V_MIN <= V <= V_MAX through folds and
   labels each point by its segment: "bed" (no fast flow), "lower" (between
   the onset and the fold of V(delta), delta below the fold's: there delta
   decreases as V grows) or "upper";
2. gives every point the leading growth rate of both methods, the
   sharp-interface reference and the finite-volume model at its default
   settings, under a velocity-driven and a stress-driven wall, with their
   difference;
3. follows the leading rate through the fold (states with delta prescribed
   around the fold's delta) and locates where it crosses zero: under
   velocity driving a real eigenvalue is zero at the fold itself, and the
   leading rate crosses zero a little above it, where the complex pair born
   from two real eigenvalues turns stable (a Hopf point); under stress
   driving the leading rate crosses zero at the minimum of S;
4. tabulates the rate against resolution at 4 points per segment (sharp:
   Chebyshev degree n; finite volumes: the fine-zone spacing bound at 1, 1/2
   and 1/4 of its default);
5. checks the leading eigenvalue of the finite-volume model against a
   nonlinear physical-time run at one lower-segment point;
6. runs a slow ramp of V across the fold and the onset (hysteresis), and asks
   whether a named variant of the closures produces the paper's maximum of
   delta and S near V = 2.5 (annular, Figs. 10-11).

    python examples/stability_decreasing_branch.py              # about 4 minutes
    python examples/stability_decreasing_branch.py --plot-only  # the figure from the JSON

prints the verdict, writes ``validation/results/stability_study.json`` (read by
the validation report) and saves ``examples/output/stability_decreasing_branch.png``.
"""

# The documentation's gallery shows the figure of the last full run (this study is not run there).
# sphinx_gallery_thumbnail_path = '../validation/figures/stability_decreasing_branch.png'
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import brentq, minimize_scalar

import granflow
from granflow.studies.branches.hysteresis import ramp, reachable_states
from granflow.studies.stability.fv_states import fv_state
from granflow.studies.stability.verdicts import point_stability, state_stability

# ---- parameters -------------------------------------------------------------------
V_MIN, V_MAX = 0.3, 6.0
SCENES = {"planar": granflow.Planar(h=70, g=0.05), "annular": granflow.Annular(h=50)}
DRIVES = ("velocity", "stress")
METHODS = ("sharp", "fv")
SHARP_N = (8, 12, 16, 24)
FV_FACTORS = (1.0, 0.5, 0.25)
VARIANTS = {
    "printed (default)": (None, granflow.ModelOptions()),
    "B as printed": ("B", granflow.ModelOptions()),
    "interface L of (16)": (None, granflow.ModelOptions(interface_L="bed")),
    "bed flux continuous": (None, granflow.ModelOptions(bed_flux="continuous")),
    "L floored at 1": (None, granflow.ModelOptions(correlation_length="floor")),
}
HERE = Path(__file__).resolve().parent
OUT_JSON = HERE.parent / "validation" / "results" / "stability_study.json"
OUT_PNG = HERE / "output" / "stability_decreasing_branch.png"


def _progress(msg):
    print(msg, file=sys.stderr, flush=True)


def rates(state, **kw):
    """Leading rate (and verdict) of one state by both methods under both drives."""
    out = {}
    for m in METHODS:
        for d in DRIVES:
            v = point_stability(state, method=m, drive=d, **kw)
            out[f"{m}_{d}"] = v["growth_rate"]
            out[f"{m}_{d}_verdict"] = v["verdict"]
    return out


def rel(a, b):
    return None if a is None or b is None or b == 0 else (a - b) / abs(b)


class AtDelta:
    """BVP states with delta prescribed, cached, warm-started from the nearest one."""

    def __init__(self, scene):
        self.scene, self.cache = scene, {}

    def __call__(self, d):
        d = round(float(d), 12)
        if d not in self.cache:
            near = min(self.cache, key=lambda k: abs(k - d)) if self.cache else None
            st = granflow.solve_bvp(self.scene, delta=d, tol=1e-10,
                                    guess=self.cache.get(near))
            if not st.success:
                st = granflow.solve_bvp(self.scene, delta=d, tol=1e-10)
            self.cache[d] = st
        return self.cache[d]


def zero_of(f, lo, hi):
    """Where f changes sign in (lo, hi) (brentq), or None (no sign change, or a failed rate)."""
    def g(x):
        y = f(x)
        if y is None:
            raise ArithmeticError(f"no rate at delta = {x}")
        return y
    try:
        flo, fhi = g(lo), g(hi)
        if flo * fhi > 0:
            return None
        return float(brentq(g, lo, hi, xtol=1e-7))
    except ArithmeticError as exc:
        _progress(f"  no zero located: {exc}")
        return None


def through_the_fold(scene, at, d_fold, d_Smin):
    """The leading rates on states around the fold, and the zeros of the leading rate."""
    ds = np.concatenate((np.linspace(0.6, 0.97, 10), np.linspace(0.98, 1.06, 17),
                         np.linspace(1.08, 1.6, 9))) * d_fold
    rows = []
    for d in ds:
        st = at(d)
        rows.append(dict(delta=float(d), V=float(st.V), S=float(st.S), **rates(st)))

    def lead(method, drive):
        return lambda d: point_stability(at(d), method=method, drive=drive)["growth_rate"]
    zeros = {}
    for m in METHODS:
        zeros[f"{m}_velocity_hopf"] = zero_of(lead(m, "velocity"), d_fold * 1.0001, 1.6 * d_fold)
        zeros[f"{m}_stress_S_min"] = zero_of(lead(m, "stress"), 0.8 * d_Smin, 1.2 * d_Smin)
    for k, d in list(zeros.items()):
        zeros[k] = None if d is None else dict(delta=d, V=float(at(d).V), S=float(at(d).S))
    at_fold = point_stability(at(d_fold), n_eigs=4)
    return rows, zeros, at_fold


def resolution_table(points):
    """Rates against resolution: sharp degree n, FV spacing bound (x1, 1/2, 1/4 of default)."""
    from granflow.studies.stability.fv_states import fitted_mesh
    table = []
    for seg, st in points:
        dx0 = fitted_mesh(st.delta).dx_fine
        row = dict(segment=seg, V=float(st.V), delta=float(st.delta), dx_default=dx0)
        for d in DRIVES:
            row[f"sharp_{d}"] = [point_stability(st, drive=d, n=n)["growth_rate"] for n in SHARP_N]
            row[f"fv_{d}"] = [point_stability(st, method="fv", drive=d,
                                              dx_fine=f * dx0)["growth_rate"] for f in FV_FACTORS]
        table.append(row)
    return table


# ---- computation (module level) -------------------------------------------------------
PLOT_ONLY = __name__ == "__main__" and "--plot-only" in sys.argv[1:]
t_start = time.perf_counter()
study = {}
for name, scene in ({} if PLOT_ONLY else SCENES).items():
    _progress(f"{name}: tracing V in [{V_MIN}, {V_MAX}]")
    br = granflow.branch(scene, V_MIN, V_MAX, keep_states=True)
    labels = br.segment_labels()
    at = AtDelta(scene)
    d_fold = float(minimize_scalar(lambda d, at=at: at(d).V, bracket=(0.5 * br.fold_points[0].delta,
                                   br.fold_points[0].delta, 2 * br.fold_points[0].delta),
                                   method="brent", tol=1e-9).x)
    s_min = [f for f in br.folds if f.kind == "S_min"]
    d_Smin = float(minimize_scalar(lambda d, at=at: at(d).S, bracket=(0.7 * s_min[0].delta,
                                   s_min[0].delta, 1.3 * s_min[0].delta),
                                   method="brent", tol=1e-9).x)
    _progress(f"{name}: verdicts of {len(br)} points by both methods and drives")
    points = []
    for i in range(len(br)):
        st = br.states[i]
        points.append(dict(V=float(br.V[i]), delta=float(br.delta[i]), S=float(br.S[i]),
                           branch=int(br.branch[i]), segment=labels[i], **rates(st)))
    _progress(f"{name}: the leading rate through the fold and its zeros")
    near_fold, zeros, at_fold = through_the_fold(scene, at, d_fold, d_Smin)
    # 4 points per segment for the resolution table: lower by delta, upper by V
    lower = [at(f * d_fold) for f in (0.1, 0.3, 0.6, 0.9)]
    upper = [at(1.5 * d_fold)] + [granflow.solve_bvp(scene.with_V(V)) for V in (0.5, 1.0, 2.0)]
    _progress(f"{name}: rates against resolution at 8 points")
    table = resolution_table([("lower", s) for s in lower] + [("upper", s) for s in upper])
    # a nonlinear check of the finite-volume rate at a lower-segment point
    tr = fv_state(at(0.5 * d_fold))
    checks = []
    for drive in DRIVES:
        s = state_stability(tr.result, drive=drive, nonlinear=True) if tr.success else None
        checks.append(dict(V=float(at(0.5 * d_fold).V), delta=float(tr.result.delta), drive=drive,
                           growth_rate=None if s is None else float(s.growth_rate),
                           nonlinear_rate=None if s is None else s.info.get("nonlinear_rate"),
                           verdict=None if s is None else s.verdict))
    fold = at(d_fold)
    study[name] = dict(
        points=points, near_fold=near_fold, zeros=zeros, resolution=table,
        resolution_columns=dict(sharp_n=list(SHARP_N), fv_factors=list(FV_FACTORS)),
        fold=dict(delta=d_fold, V=float(fold.V), S=float(fold.S),
                  growth_rate=at_fold["growth_rate"], eigenvalues=at_fold["eigenvalues"]),
        S_min=dict(delta=d_Smin, V=float(at(d_Smin).V), S=float(at(d_Smin).S)),
        folds=[dict(V=f.V, delta=f.delta, S=f.S) for f in br.fold_points],
        decreasing_segments=[list(s) for s in br.decreasing_segments()],
        onset={k: getattr(br.onset, k) for k in vars(br.onset)
               if isinstance(getattr(br.onset, k), (int, float))},
        delta_max_in_range=float(np.nanmax(br.delta)), nonlinear_checks=checks)

variants = {}
annular = SCENES["annular"]
for label, (mat_change, opts) in ({} if PLOT_ONLY else VARIANTS).items():
    mat = annular.material.replace(B=granflow.B_RICHMAN_PRINTED) if mat_change == "B" else annular.material
    _progress(f"annular variant: {label}")
    br = granflow.branch(annular.replace(material=mat, options=opts), 1.0, V_MAX, stability=False)
    fast = br.branch == 1
    i_max = int(np.argmax(np.where(fast, br.delta, -np.inf)))
    j_max = int(np.argmax(np.where(fast, br.S, -np.inf)))
    variants[label] = dict(
        V_of_delta_max=float(br.V[i_max]), delta_max=float(br.delta[i_max]),
        V_of_S_max=float(br.V[j_max]), S_max=float(br.S[j_max]),
        interior_maximum=bool(br.V[i_max] < 0.95 * V_MAX or br.V[j_max] < 0.95 * V_MAX),
        decreasing_segments_above_V1=[list(s) for s in br.decreasing_segments()])
hysteresis = {}
for name, scene in ({} if PLOT_ONLY else SCENES).items():
    e = study[name]
    fold, onset = e["fold"]["V"], granflow.onset_velocity(scene)
    _progress(f"{name}: ramp of V across [{0.9 * fold:.3f}, {1.05 * onset:.3f}] and back")
    r = ramp(scene, 0.9 * fold, 1.05 * onset, n=21)
    V_mid = 0.5 * (fold + onset)
    reach = reachable_states(scene.with_V(V_mid), mode="pseudo")
    hysteresis[name] = dict(fold=fold, onset=onset, jumps=r["jumps"],
                            all_converged=r["all_converged"], V_bistable=V_mid,
                            reached={k: v["delta"] for k, v in reach.items()})
seconds = time.perf_counter() - t_start


def _runs(pts, key, sign):
    """V ranges of consecutive fast-flow points whose rate has the given sign."""
    runs, cur = [], None
    for p in pts:
        g = p[key]
        if p["branch"] >= 1 and g is not None and (g > 0) == sign:
            cur = [min(cur[0], p["V"]), max(cur[1], p["V"])] if cur else [p["V"], p["V"]]
        elif cur:
            runs.append(cur)
            cur = None
    return runs + ([cur] if cur else [])


def verdict_lines():
    lines = []
    for name, e in study.items():
        pts = e["points"]
        f, z = e["fold"], e["zeros"]
        lines.append(f"{name}: fold of V(delta) at V = {f['V']:.7f}, delta = {f['delta']:.5f}; "
                     f"minimum of S at V = {e['S_min']['V']:.5f}, delta = {e['S_min']['delta']:.4f}")
        for seg in ("lower", "upper", "bed"):
            sel = [p for p in pts if p["segment"] == seg]
            if not sel:
                continue
            for d in DRIVES:
                parts = []
                for m in METHODS:
                    g = [p[f"{m}_{d}"] for p in sel if p[f"{m}_{d}"] is not None]
                    n_un = sum(x > 0 for x in g)
                    parts.append(f"{m} {n_un} unstable, {len(g) - n_un} stable"
                                 + (f" (rate {min(g):.3g} to {max(g):.3g})" if g else ""))
                diffs = [abs(rel(p[f"fv_{d}"], p[f"sharp_{d}"])) for p in sel
                         if rel(p[f"fv_{d}"], p[f"sharp_{d}"]) is not None]
                dtxt = f"; fv against sharp: largest difference {100 * max(diffs):.2g} %" \
                    if diffs and seg == "lower" else ""
                lines.append(f"{name} {seg} segment ({len(sel)} points), {d}-driven: "
                             + "; ".join(parts) + dtxt)
        hs, hf = z.get("sharp_velocity_hopf"), z.get("fv_velocity_hopf")
        ev = e["fold"]["eigenvalues"]
        lines.append(f"{name}: at the fold the leading rate is {f['growth_rate']:.4g} (velocity "
                     f"driving; the next eigenvalue is {ev[1][0]:.2g}, the one crossing zero)"
                     + (f"; the leading rate crosses zero at the Hopf point delta = "
                        f"{hs['delta']:.5f}, V = {hs['V']:.7f} (sharp; {hs['V'] - f['V']:.2g} above "
                        f"the fold in V)" if hs else "; no zero of the leading rate above the fold")
                     + (f", delta = {hf['delta']:.5f}, V = {hf['V']:.7f} (fv)" if hf else ""))
        sz = z.get("sharp_stress_S_min")
        if sz:
            lines.append(f"{name}: under stress driving the leading rate crosses zero at delta = "
                         f"{sz['delta']:.5f}, V = {sz['V']:.5f} (minimum of S at delta = "
                         f"{e['S_min']['delta']:.5f})")
        for d in DRIVES:
            for m in METHODS:
                txt = ", ".join(f"[{a:.5f}, {b:.5f}]" for a, b in _runs(pts, f"{m}_{d}", True))
                lines.append(f"{name}, {d}-driven wall ({m}): unstable fast-flow states for V in "
                             f"{txt or 'none'}")
        for c in e["nonlinear_checks"]:
            lines.append(f"  check at V = {c['V']:.5f} ({c['drive']}, fv): linear "
                         f"{c['growth_rate']:.4g}, nonlinear {c['nonlinear_rate']:.4g}")
    for name, hy in hysteresis.items():
        ups = [j for j in hy["jumps"] if j[0] == "up"]
        downs = [j for j in hy["jumps"] if j[0] == "down"]
        txt_up = ", ".join(f"{a:.4f} -> {b:.4f}" for _, a, b, _, _ in ups) or "none"
        txt_dn = ", ".join(f"{a:.4f} -> {b:.4f}" for _, a, b, _, _ in downs) or "none"
        reached = ", ".join(f"{k}: delta = {v:.3g}" for k, v in hy["reached"].items())
        lines.append(f"{name}: slow ramp of V (fold {hy['fold']:.4f}, onset {hy['onset']:.4f}): "
                     f"jump up at V {txt_up}, jump down at V {txt_dn}; at V = "
                     f"{hy['V_bistable']:.4f} the transient reaches {reached}")
    paper = [lab for lab, v in variants.items() if v["interior_maximum"]]
    lines.append("paper's maximum of delta and S near V = 2.5 (annular, h = 50): " +
                 ("reproduced by " + ", ".join(paper) if paper else
                  "not produced by the printed equations nor by any named variant "
                  f"(delta and S still rise at V = {V_MAX:g} in every variant)"))
    return lines


if PLOT_ONLY:
    result = json.loads(OUT_JSON.read_text())
    study = result["scenes"]
else:
    result = dict(V_range=[V_MIN, V_MAX], methods=list(METHODS), scenes=study, variants=variants,
                  hysteresis=hysteresis, seconds=seconds, verdict=verdict_lines())
    OUT_JSON.parent.mkdir(parents=True, exist_ok=True)
    OUT_JSON.write_text(json.dumps(result, indent=1, default=float))


def plot(path=OUT_PNG):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5))
    style = {("sharp", "velocity"): dict(color="tab:blue", ls="-"),
             ("sharp", "stress"): dict(color="tab:red", ls="-"),
             ("fv", "velocity"): dict(color="tab:blue", ls="none", marker="o", mfc="none", ms=4),
             ("fv", "stress"): dict(color="tab:red", ls="none", marker="s", mfc="none", ms=4)}
    for row, (name, e) in zip(axes, study.items()):
        pts, nf, f = e["points"], e["near_fold"], e["fold"]
        ax = row[0]
        for seg, c in (("bed", "0.5"), ("lower", "tab:orange"), ("upper", "tab:green")):
            sel = [p for p in pts if p["segment"] == seg]
            ax.plot([p["V"] for p in sel], [p["delta"] for p in sel], "o", ms=3, color=c,
                    label=f"{seg} segment")
        ax.plot(f["V"], f["delta"], "k*", ms=9, label="fold")
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.set_xticks([0.3, 0.5, 1, 2, 3, 6])
        ax.set_yscale("symlog", linthresh=1e-3)
        ax.set_ylim(bottom=0)
        ax.set_xlabel(r"$V$")
        ax.set_ylabel(r"$\delta$")
        ax.set_title(f"{name}: the branch by segment")
        ax.legend(fontsize=7)
        fast = [p for p in pts if p["branch"] >= 1]
        for ax, rows, title in ((row[1], fast, "along the fast branch"),
                                (row[2], nf, "through the fold")):
            x = np.array([p["delta"] for p in rows])
            o = np.argsort(x)
            for (m, d), st in style.items():
                g = np.array([np.nan if p[f"{m}_{d}"] is None else p[f"{m}_{d}"] for p in rows])
                ax.plot(x[o], g[o], label=f"{m}, {d}-driven", **st)
            ax.axvline(f["delta"], color="k", lw=0.7, ls=":")
            hs = e["zeros"].get("sharp_velocity_hopf")
            if hs:
                ax.axvline(hs["delta"], color="tab:blue", lw=0.7, ls="--")
            ax.axhline(0, color="k", lw=0.5)
            ax.set_yscale("symlog", linthresh=0.1)
            ax.set_xlabel(r"$\delta$ (fold dotted, Hopf point dashed)")
            ax.set_ylabel(r"leading rate $\max\,\mathrm{Re}\,\sigma$")
            ax.set_title(f"{name}: leading rate {title}")
        row[1].set_xscale("log")
        row[1].legend(fontsize=7)
        row[2].set_xlim(0.9 * f["delta"], 1.15 * f["delta"])
    fig.suptitle("Linear stability along the branches: sharp-interface reference (lines) and "
                 "finite-volume model (markers)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


if __name__ == "__main__":
    for line in result["verdict"]:
        print(line)
    print(f"figure: {plot()}")
    print(f"results: {OUT_JSON}  ({seconds:.1f} s)")
