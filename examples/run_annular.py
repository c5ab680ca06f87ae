"""Annular shearing: the four cases of the paper's Fig. 9 with granflow's transient solver.
========================================================================================

Grains between two coaxial bumpy cylinders (annular parameter set of section
3.3), sheared by the inner cylinder at tangential velocity V. For each case the
steady state is computed with METHOD (the finite-volume transient solver by
default) and compared with the paper's method (the BVP). The script prints a
table of delta, S, the wall slip, the solve time and the difference from the
BVP, and saves the Fig. 9 figure (u/V against the distance from the inner
cylinder, semi-log) to ``examples/output/fig9_annular.png``.

Run::

    python examples/run_annular.py

The environment variable GRANFLOW_METHOD overrides METHOD ("transient" or
"bvp"); GRANFLOW_QUICK=1 keeps only the first case; GRANFLOW_OUTPUT sets
the output directory.
"""

import os
import time
from pathlib import Path

import numpy as np

import granflow

# --- parameters -----------------------------------------------------------------
METHOD = os.environ.get("GRANFLOW_METHOD", "transient")   # "transient" or "bvp"
CASES = [  # (h, V) of Fig. 9, with the paper's line styles
    dict(h=50.0, V=2.5, style="-"),
    dict(h=100.0, V=2.5, style="--"),
    dict(h=200.0, V=2.5, style="-."),
    dict(h=50.0, V=1.0, style=":"),
]
if os.environ.get("GRANFLOW_QUICK") == "1":
    CASES = CASES[:1]
OUTPUT = Path(os.environ.get("GRANFLOW_OUTPUT", Path(__file__).resolve().parent / "output"))
FIGURE = OUTPUT / "fig9_annular.png"

# --- compute ------------------------------------------------------------------------
t_start = time.perf_counter()
results = []
for case in CASES:
    scene = granflow.Annular(h=case["h"], V=case["V"])
    res = granflow.solve(scene, method=METHOD)
    ref = res if METHOD == "bvp" else granflow.solve(scene, method="bvp")
    y = np.linspace(0.0, scene.h, 4001)
    if res.success and ref.success:
        du = float(np.max(np.abs(np.interp(y, res.y, res.u) - np.interp(y, ref.y, ref.u))) / scene.V)
    else:
        du = float("nan")
    results.append(dict(case=case, scene=scene, res=res, ref=ref, du=du))
t_total = time.perf_counter() - t_start

header = (f"{'h':>5} {'V':>5} {'method':>9} {'ok':>3} {'delta':>8} {'S':>8} {'u_B/V':>7} "
          f"{'time[s]':>8} {'d delta':>9} {'dS/S':>9} {'max du/V':>9}")
rows = []
for r in results:
    res, ref, c = r["res"], r["ref"], r["case"]
    rows.append(f"{c['h']:5g} {c['V']:5g} {res.method:>9} {'yes' if res.success else 'no':>3} "
                f"{res.delta:8.4f} {res.S:8.5f} {res.u_slip / c['V']:7.4f} {res.seconds:8.3f} "
                f"{res.delta - ref.delta:9.2e} {(res.S - ref.S) / ref.S:9.2e} {r['du']:9.2e}")
    if not res.success:
        rows.append(f"      {res.method}: {res.message}")

# --- output -------------------------------------------------------------------------
if __name__ == "__main__":
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    print(f"Annular shearing (Fig. 9), method = {METHOD}; differences are against the BVP")
    print(header)
    print("\n".join(rows))
    print(f"total compute time {t_total:.2f} s")

    OUTPUT.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for r in results:
        res, ref, c = r["res"], r["ref"], r["case"]
        label = f"$h={c['h']:g}$, $V={c['V']:g}$"
        if res.success:
            ax.semilogy(c["h"] - res.y, res.u / c["V"], "k" + c["style"], label=label + f" ({METHOD})")
        if METHOD != "bvp" and ref.success:
            dist = np.linspace(0.0, 50.0, 26)
            ax.semilogy(dist, np.interp(c["h"] - dist, ref.y, ref.u) / c["V"],
                        "o", ms=3, mfc="none", color="C0",
                        label="BVP (the paper's method)" if r is results[0] else None)
    ax.set_xlabel(r"distance from the inner cylinder, $h-y$")
    ax.set_ylabel(r"$u/V$")
    ax.set_xlim(0, 60)
    ax.set_ylim(1e-6, 1.2)
    ax.set_title("Annular shearing (Fig. 9)")
    ax.legend(fontsize=8)
    fig.savefig(FIGURE, dpi=120, bbox_inches="tight")
    print(f"figure saved to {FIGURE}")
