"""Steady flow down a bumpy incline: profiles at three angles and the flow rule.
=============================================================================

A layer of depth H of the planar material (section 2.3) flows down a bumpy
plane inclined at theta (degrees) to a free surface. Units: lengths in d,
velocities in (g d)^1/2, stresses in rho_p g d. For each angle the steady
state is computed with METHOD and with the other method for comparison; the
flow rule is the Froude number u_mean / (H cos theta)^1/2 against H/h*, where
h* = cos(theta)^1/2 / (3 A / 5) and A is Bagnold's coefficient of the uniform
core (u_s - u = A (H - y)^3/2): deep flows approach Froude = H/h* at every
angle. The script prints a table and saves ``examples/output/inclined.png``.

Run::

    python examples/run_inclined.py

GRANFLOW_METHOD overrides METHOD ("bvp" or "transient"); GRANFLOW_QUICK=1
keeps one angle and a short range of depths; GRANFLOW_OUTPUT sets the output
directory.
"""

import os
from pathlib import Path

import numpy as np

import granflow

# --- parameters -----------------------------------------------------------------
METHOD = os.environ.get("GRANFLOW_METHOD", "bvp")        # "bvp" or "transient"
OTHER = "transient" if METHOD == "bvp" else "bvp"
H = 20.0                                                  # depth of the profiles
ANGLES = [20.0, 23.0, 26.0]                               # degrees, inside the window
H_RANGE = (2.0, 160.0)                                    # depths of the flow rule
MATERIAL = granflow.PLANAR_PAPER
if os.environ.get("GRANFLOW_QUICK") == "1":
    ANGLES, H_RANGE = ANGLES[1:2], (5.0, 20.0)
OUTPUT = Path(os.environ.get("GRANFLOW_OUTPUT", Path(__file__).resolve().parent / "output"))
FIGURE = OUTPUT / "inclined.png"

# --- compute ------------------------------------------------------------------------
results = []
for theta in ANGLES:
    scene = granflow.Inclined(theta=theta, H=H, material=MATERIAL)
    res = granflow.solve(scene, method=METHOD)
    other = granflow.solve(scene, method=OTHER)
    flow_rule = granflow.branch(scene, *H_RANGE, parameter="H")
    results.append(dict(theta=theta, scene=scene, res=res, other=other, flow_rule=flow_rule))

rows = []
for r in results:
    sc, a, b = r["scene"], r["res"].summary(), r["other"].summary()
    diff = max(abs(b[k] / a[k] - 1.0) for k in sc.outcome_keys) if a["success"] and b["success"] else np.nan
    rows.append(f"{r['theta']:6.1f} {sc.nu_core:8.4f} {a['u_surface']:10.4f} {a['u_mean']:9.4f} "
                f"{a['u_slip']:7.4f} {a['hold_up']:8.4f} {a['froude']:7.4f} {sc.flow_rule_length:7.3f} "
                f"{diff:10.2e}")

# --- output -------------------------------------------------------------------------
if __name__ == "__main__":
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lo, hi = results[0]["scene"].window
    print(f"Flow down an incline, H = {H:g}, method {METHOD} (window {lo:.3f} to {hi:.3f} deg); "
          f"the last column is the largest relative difference from {OTHER}")
    print(f"{'theta':>6} {'nu_core':>8} {'u_surface':>10} {'u_mean':>9} {'u_slip':>7} {'hold_up':>8} "
          f"{'Froude':>7} {'h*':>7} {'vs ' + OTHER:>10}")
    print("\n".join(rows))

    OUTPUT.mkdir(parents=True, exist_ok=True)
    fig, (ax_u, ax_nu, ax_fr) = plt.subplots(1, 3, figsize=(12, 4))
    for k, r in enumerate(results):
        res, other, sc = r["res"], r["other"], r["scene"]
        colour = f"C{k}"
        label = rf"$\theta = {r['theta']:g}^\circ$"
        if res.success:
            ax_u.plot(res.u, res.y, color=colour, label=label)
            ax_nu.plot(res.nu, res.y, color=colour, label=label)
            ax_nu.axvline(sc.nu_core, color=colour, ls=":", lw=0.8)
        if other.success:
            pick = slice(None, None, max(other.y.size // 25, 1))
            ax_u.plot(other.u[pick], other.y[pick], "o", ms=3, mfc="none", color=colour)
            ax_nu.plot(other.nu[pick], other.y[pick], "o", ms=3, mfc="none", color=colour)
        b = r["flow_rule"]
        ax_fr.loglog(b.value / sc.flow_rule_length, b.froude, "-", color=colour, label=label)
    x = np.geomspace(*ax_fr.get_xlim(), 10)
    ax_fr.loglog(x, x, "k--", lw=0.8, label="Bagnold: Fr = H/h*")
    ax_u.set_xlabel("$u$ [$(g d)^{1/2}$]")
    ax_u.set_ylabel("$y$ [$d$]")
    ax_u.set_title(f"velocity, $H = {H:g}$ (lines {METHOD}, circles {OTHER})", fontsize=9)
    ax_nu.set_xlabel(r"$\nu$ (dotted: $\nu_{core}$)")
    ax_nu.set_title("volume fraction", fontsize=9)
    ax_fr.set_xlabel("$H / h^*$")
    ax_fr.set_ylabel(r"Froude $= u_{mean} / (H \cos\theta)^{1/2}$")
    ax_fr.set_title("flow rule", fontsize=9)
    for ax in (ax_u, ax_nu, ax_fr):
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(FIGURE, dpi=120, bbox_inches="tight")
    print(f"figure saved to {FIGURE}")
