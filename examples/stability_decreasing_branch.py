"""Stability of the branch on which delta decreases as V grows (both scenes, both drivings).

For the paper's planar (h = 70, g = 0.05) and annular (h = 50) sets, traces every
steady state over V_MIN <= V <= V_MAX through folds (BVP with delta
prescribed), gives each point a linear-stability verdict from the finite-volume
model under a velocity-driven and a stress-driven wall, and checks the leading
eigenvalue against a nonlinear physical-time run at one point of each segment
with delta decreasing. A slow ramp of V up and down across the fold shows the
hysteresis, and at one V of the bistable range the transient is started from
rest and from a hot state. It also asks whether any named variant of the closures
produces the paper's maximum of delta and S near V = 2.5 (annular, Figs. 10-11).

    python examples/stability_decreasing_branch.py

prints the verdict, writes ``validation/results/stability_study.json`` (read by
the validation report) and saves ``examples/output/stability_decreasing_branch.png``.
"""

import json
import sys
import time
from pathlib import Path

import numpy as np

import granflow
from granflow.studies.hysteresis import ramp, reachable_states
from granflow.studies.stability import state_stability

# ---- parameters -------------------------------------------------------------------
V_MIN, V_MAX = 0.3, 6.0
SCENES = {"planar": granflow.Planar(), "annular": granflow.Annular()}
DRIVES = ("velocity", "stress")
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


# ---- computation (module level) -------------------------------------------------------
t_start = time.perf_counter()
study = {}
for name, scene in SCENES.items():
    entry = {}
    traced = None
    for drive in DRIVES:
        _progress(f"{name}: tracing V in [{V_MIN}, {V_MAX}] with {drive}-driven verdicts")
        br = granflow.branch(scene, V_MIN, V_MAX, stability=True, drive=drive, keep_states=True)
        traced = traced or br
        entry[drive] = dict(V=br.V.tolist(), delta=br.delta.tolist(), S=br.S.tolist(),
                            branch=br.branch.tolist(), stable=br.stable.tolist(),
                            growth_rate=br.growth_rate.tolist())
    br = traced
    dec = br.decreasing_segments()
    checks = []
    for lo, hi in dec:
        # a point inside the segment: check linear against nonlinear growth there
        inside = [i for i in range(len(br)) if br.branch[i] == 1 and lo < br.V[i] < hi
                  and br.states and br.states[i] is not None]
        if not inside:
            continue
        i = inside[len(inside) // 2]
        tr = granflow.solve_transient(br.states[i].scene, initial=br.states[i])
        for drive in DRIVES:
            st = state_stability(tr, drive=drive, nonlinear=True) if tr.success else None
            checks.append(dict(V=float(br.V[i]), delta=float(tr.delta), drive=drive,
                               growth_rate=None if st is None else float(st.growth_rate),
                               nonlinear_rate=None if st is None else st.info.get("nonlinear_rate"),
                               verdict=None if st is None else st.verdict))
    entry.update(
        folds=[dict(V=f.V, delta=f.delta, S=f.S) for f in br.fold_points],
        decreasing_segments=[list(s) for s in dec],
        onset=None if br.onset is None else {k: getattr(br.onset, k) for k in vars(br.onset)
                                               if isinstance(getattr(br.onset, k), (int, float))},
        delta_max_in_range=float(np.nanmax(br.delta)), nonlinear_checks=checks,
    )
    study[name] = entry

variants = {}
annular = SCENES["annular"]
for label, (mat_change, opts) in VARIANTS.items():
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
for name, scene in SCENES.items():
    # a slow ramp of V across the fold and the onset, up then down, and the states
    # reached at one V inside the bistable range from rest and from a hot state
    e = study[name]
    fold = e["folds"][0]["V"] if e["folds"] else None
    onset = granflow.onset_velocity(scene)
    if fold is None:
        continue
    _progress(f"{name}: ramp of V across [{0.9 * fold:.3f}, {1.05 * onset:.3f}] and back")
    r = ramp(scene, 0.9 * fold, 1.05 * onset, n=21)
    V_mid = 0.5 * (fold + onset)
    reach = reachable_states(scene.with_V(V_mid), mode="pseudo")
    hysteresis[name] = dict(fold=fold, onset=onset, jumps=r["jumps"],
                            all_converged=r["all_converged"], V_bistable=V_mid,
                            reached={k: v["delta"] for k, v in reach.items()})
seconds = time.perf_counter() - t_start


def verdict_lines():
    lines = []
    for name, e in study.items():
        segs = e["decreasing_segments"]
        if not segs:
            lines.append(f"{name}: delta increases with V everywhere in [{V_MIN}, {V_MAX}]")
            continue
        for lo, hi in segs:
            for drive in DRIVES:
                d = e[drive]
                sel = [i for i, V in enumerate(d["V"]) if d["branch"][i] == 1 and lo < V < hi
                       and d["stable"][i] == d["stable"][i]]
                n_st = sum(d["stable"][i] == 1.0 for i in sel)
                n_un = sum(d["stable"][i] == 0.0 for i in sel)
                g = [d["growth_rate"][i] for i in sel]
                rng = f"growth rate {min(g):.3g} to {max(g):.3g}" if g else "no verdicts"
                lines.append(f"{name}: delta decreases as V grows for V in [{lo:.5f}, {hi:.5f}]; "
                             f"{drive}-driven: {n_un} unstable, {n_st} stable points ({rng})")
        for c in e["nonlinear_checks"]:
            lines.append(f"  check at V = {c['V']:.5f} ({c['drive']}): linear {c['growth_rate']:.4g}, "
                         f"nonlinear {c['nonlinear_rate']:.4g}")
    for name, e in study.items():
        for drive in DRIVES:
            d = e[drive]
            runs, cur = [], None
            for V, b, st in zip(d["V"], d["branch"], d["stable"]):
                if b == 1 and st == 0.0:
                    cur = [min(cur[0], V), max(cur[1], V)] if cur else [V, V]
                elif cur:
                    runs.append(cur)
                    cur = None
            if cur:
                runs.append(cur)
            txt = ", ".join(f"[{a:.4f}, {b:.4f}]" for a, b in runs) or "none"
            lines.append(f"{name}, {drive}-driven wall: unstable fast-flow states for V in {txt}")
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


result = dict(V_range=[V_MIN, V_MAX], scenes=study, variants=variants, hysteresis=hysteresis,
              seconds=seconds, verdict=verdict_lines())
OUT_JSON.parent.mkdir(parents=True, exist_ok=True)
OUT_JSON.write_text(json.dumps(result, indent=1, default=float))


def plot(path=OUT_PNG):
    import matplotlib
    import matplotlib.ticker
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(3, 2, figsize=(10, 10), sharex="col")
    for col, (name, e) in enumerate(study.items()):
        for drive, marker in zip(DRIVES, ("o", "s")):
            d = e[drive]
            V, delta, S = (np.asarray(d[k]) for k in ("V", "delta", "S"))
            st, g = np.asarray(d["stable"]), np.asarray(d["growth_rate"])
            off = 0 if drive == "velocity" else 1
            for ax, q in ((axes[0, col], delta), (axes[1, col], S)):
                if off == 0:
                    ax.plot(V, q, "-", color="0.6", lw=1)
                ax.plot(V[st == 1], q[st == 1], marker, ms=3 + 2 * off, mfc="none" if off else None,
                        color="tab:blue", ls="none", label=f"stable ({drive})")
                ax.plot(V[st == 0], q[st == 0], marker, ms=3 + 2 * off, mfc="none" if off else None,
                        color="tab:red", ls="none", label=f"unstable ({drive})")
            axes[2, col].plot(V, g, marker, ms=3, ls="none", label=f"{drive}-driven")
        axes[0, col].set_title(f"{name} (paper set)")
        axes[0, col].set_ylabel(r"$\delta$")
        axes[1, col].set_ylabel(r"$S$")
        axes[2, col].set_ylabel(r"growth rate $\max\,\mathrm{Re}\,\sigma$")
        axes[2, col].set_yscale("symlog", linthresh=1e-2)
        axes[2, col].axhline(0, color="k", lw=0.5)
        axes[2, col].set_xlabel(r"$V$")
        for ax in axes[:, col]:
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
            ax.set_xticks([0.3, 0.5, 1, 2, 3, 6])
        axes[0, col].legend(fontsize=7)
        axes[2, col].legend(fontsize=7)
    fig.suptitle("Branches of steady states and their linear stability")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


if __name__ == "__main__":
    for line in result["verdict"]:
        print(line)
    print(f"figure: {plot()}")
    print(f"results: {OUT_JSON}  ({seconds:.1f} s)")
