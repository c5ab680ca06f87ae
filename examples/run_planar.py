"""Planar shearing under gravity: the three cases of the paper's Fig. 2.
=====================================================================

Grains between two bumpy plates (planar parameter set of section 2.3), the
upper plate moving at V, gravity g, gap h = 70. For each case the steady state
is computed with METHOD and, for comparison, with the paper's method (BVP). The
script prints delta, S and the wall slip and saves the Fig. 2 figure (u against
the distance from the moving plane, semi-log) to
``examples/output/fig2_planar.png``.

Run::

    python examples/run_planar.py

GRANFLOW_METHOD overrides METHOD ("transient" or "bvp"); GRANFLOW_QUICK=1 keeps
only the first case; GRANFLOW_OUTPUT sets the output directory.
"""

import os
from pathlib import Path

import numpy as np

import granflow

# --- parameters -----------------------------------------------------------------
METHOD = os.environ.get("GRANFLOW_METHOD", "transient")   # "transient" or "bvp"
H = 70.0
CASES = [  # (V, g) of Fig. 2, with the paper's line styles
    dict(V=2.0, g=0.05, style="-"),
    dict(V=2.0, g=0.5, style="--"),
    dict(V=1.0, g=0.05, style="-."),
]
if os.environ.get("GRANFLOW_QUICK") == "1":
    CASES = CASES[:1]
OUTPUT = Path(os.environ.get("GRANFLOW_OUTPUT", Path(__file__).resolve().parent / "output"))
FIGURE = OUTPUT / "fig2_planar.png"

# --- compute ------------------------------------------------------------------------
results = []
for case in CASES:
    scene = granflow.Planar(h=H, V=case["V"], g=case["g"])
    res = granflow.solve(scene, method=METHOD)
    ref = res if METHOD == "bvp" else granflow.solve(scene, method="bvp")
    results.append(dict(case=case, res=res, ref=ref))

rows = []
for r in results:
    res, ref, c = r["res"], r["ref"], r["case"]
    rows.append(f"{c['V']:5g} {c['g']:6g} {res.method:>9} {'yes' if res.success else 'no':>3} "
                f"{res.delta:8.4f} {res.S:8.5f} {res.u_slip / c['V']:7.4f} {res.seconds:8.3f} "
                f"{res.delta - ref.delta:9.2e} {(res.S - ref.S) / ref.S:9.2e}")

# --- output -------------------------------------------------------------------------
if __name__ == "__main__":
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    print(f"Planar shearing (Fig. 2), h = {H:g}, method = {METHOD}; differences against the BVP")
    print(f"{'V':>5} {'g':>6} {'method':>9} {'ok':>3} {'delta':>8} {'S':>8} {'u_B/V':>7} "
          f"{'time[s]':>8} {'d delta':>9} {'dS/S':>9}")
    print("\n".join(rows))

    OUTPUT.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for r in results:
        res, ref, c = r["res"], r["ref"], r["case"]
        label = f"$V={c['V']:g}$, $g={c['g']:g}$"
        if res.success:
            ax.semilogy(H - res.y, res.u, "k" + c["style"], label=label + f" ({METHOD})")
        if METHOD != "bvp" and ref.success:
            dist = np.linspace(0.0, H, 36)
            ax.semilogy(dist, np.interp(H - dist, ref.y, ref.u), "o", ms=3, mfc="none", color="C0",
                        label="BVP (the paper's method)" if r is results[0] else None)
    ax.set_xlabel(r"distance from the moving plane, $h-y$")
    ax.set_ylabel(r"$u$")
    ax.set_xlim(0, H)
    ax.set_ylim(1e-8, 3)
    ax.set_title(f"Planar shearing, $h={H:g}$ (Fig. 2)")
    ax.legend(fontsize=8)
    fig.savefig(FIGURE, dpi=120, bbox_inches="tight")
    print(f"figure saved to {FIGURE}")
