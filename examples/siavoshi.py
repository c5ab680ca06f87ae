"""The slider experiments of Siavoshi et al. (the paper's Fig. 7): scaled bed profiles.
====================================================================================

A slider pulled at V = 0.0015 over a layer of glass spheres under g = 0.24
(dimensionless), for layer thicknesses h = 4, 7, 10. No fast flow is expected,
so the velocity profile is the analytic bed profile of Eq. (20), u/u_E, which
is computed here with :func:`granflow.physics.bed.planar_scaled_bed_profile`.
The full steady state of each method is computed for the same cases and
scaled by its velocity at the moving plane (u_E when delta = 0).

The experimental points of Siavoshi et al. are not available to this project;
the figure shows the predictions only. Output:
``examples/output/fig7_siavoshi.png``.

GRANFLOW_METHODS (comma-separated, default "bvp,transient") selects the methods
of the full solution; a method that is not installed is skipped with a note;
GRANFLOW_OUTPUT sets the output directory.
"""

import os
from pathlib import Path

import numpy as np

import granflow
from granflow.physics.bed import planar_scaled_bed_profile

# --- parameters -----------------------------------------------------------------
V = 0.0015
G = 0.24
HEIGHTS = [4.0, 7.0, 10.0]
STYLES = {4.0: "-.", 7.0: "--", 10.0: "-"}     # the paper's line styles
METHODS = os.environ.get("GRANFLOW_METHODS", "bvp,transient").split(",")
OUTPUT = Path(os.environ.get("GRANFLOW_OUTPUT", Path(__file__).resolve().parent / "output"))
FIGURE = OUTPUT / "fig7_siavoshi.png"

# --- compute ------------------------------------------------------------------------
profiles = {}     # h -> (y, u/u_E) of Eq. (20)
solutions = {}    # (h, method) -> SteadyState
for h in HEIGHTS:
    scene = granflow.Planar(h=h, V=V, g=G)
    y = np.linspace(0.0, h, 201)
    profiles[h] = (y, planar_scaled_bed_profile(y, 0.0, h, G, scene.decay_length))
    for method in METHODS:
        solutions[(h, method)] = granflow.solve(scene, method=method)

rows = []
for (h, method), res in solutions.items():
    if res.success:
        scaled = res.u / res.u[-1]
        eq20 = planar_scaled_bed_profile(res.y, 0.0, h, G, res.scene.decay_length)
        dev = float(np.max(np.abs(scaled - eq20)))
    else:
        dev = float("nan")
    rows.append(f"{h:4g} {method:>9} {'yes' if res.success else 'no':>3} {res.delta:8.4f} "
                f"{res.S:8.5f} {dev:12.2e}")

# --- output -------------------------------------------------------------------------
if __name__ == "__main__":
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    print(f"Siavoshi et al. cases (Fig. 7): V = {V:g}, g = {G:g}")
    print(f"{'h':>4} {'method':>9} {'ok':>3} {'delta':>8} {'S':>8} {'max|u/u_E-(20)|':>12}")
    print("\n".join(rows))
    print("The experimental points of Siavoshi et al. are not available: predictions only.")

    OUTPUT.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 4.2))
    markers = {"bvp": "^", "transient": "o"}
    for h in HEIGHTS:
        y, s = profiles[h]
        ax.semilogy(h - y, s, "k" + STYLES[h], label=f"$h={h:g}$, Eq. (20)")
        for method in METHODS:
            res = solutions[(h, method)]
            if res.success:
                step = max(len(res.y) // 20, 1)
                ax.semilogy(h - res.y[::step], res.u[::step] / res.u[-1], markers.get(method, "s"),
                            ms=4, mfc="none", label=f"$h={h:g}$, {method}")
    ax.set_xlabel(r"distance from the moving plane, $h-y$")
    ax.set_ylabel(r"$u/u_E$")
    ax.set_title(r"Fig. 7: $V=0.0015$, $g=0.24$ (experimental points not available)")
    ax.legend(fontsize=7)
    fig.savefig(FIGURE, dpi=120, bbox_inches="tight")
    print(f"figure saved to {FIGURE}")
