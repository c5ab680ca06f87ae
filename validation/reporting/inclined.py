"""The incline section: both methods side by side, the deep-flow limit, and the published facts.

Reads ``inclined.json`` (validation/inclined.py) from the results directory;
a missing file gets a line saying so. Draws the profiles at three angles, the
flow rule and the deep-flow limit.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np

from .common import NOT_REPRODUCED, PARTLY, REPRODUCED, Page, fmt, written

__all__ = ["section", "FILE", "TOLERANCE"]

#: The results file of this section.
FILE = "inclined.json"
#: The agreement asked of the two methods (relative, in each outcome).
TOLERANCE = 5e-3
KEYS = ("u_surface", "u_mean", "u_slip", "mass_flux", "hold_up")


def section(page: Page, results: Path) -> None:
    """The section, from ``results / FILE``."""
    page.add("## Flow down an incline\n")
    p = results / FILE
    if not p.exists():
        page.add(f"Not yet available: `validation/results/{FILE}` not found (run "
                 "`python validation/inclined.py`).\n")
        return
    data = page.read_json(p)
    if data is None:
        return
    page.add(f"From `validation/results/{FILE}` (written {written(p)} by `validation/inclined.py`"
             f"{', quick mode' if data.get('quick') else ''}; {fmt(data.get('seconds'), 3)} s, load "
             f"average {fmt(data.get('load_average_start'), 2)} at the start). A layer of depth H "
             "flows down a bumpy plane inclined at theta over a rigid bumpy base at rest (Richman's "
             "(11)-(12) with the local pressure) to a free surface (p = s = Q = 0). Units: lengths "
             "in d, velocities in (g d)^1/2, stresses in rho_p g d. The momentum balances are exact "
             "for steady fully developed flow, s' = -nu sin(theta) and p' = -nu cos(theta), so "
             "s = p tan(theta) everywhere. The BVP solves the whole layer in the coordinate "
             "(p/p(0))^1/2, in which the surface is a regular end; the finite-volume transient "
             "(NumPy engine) steps the same equations with p as a third unknown per cell from the "
             "exact normal balance, from the uniform core continued over the layer (a layer at rest "
             "cannot start: L of (7) vanishes with u', and the dissipation (6) with it is "
             "infinite). The FiPy engine and the stability methods do not take this scene (they "
             "refuse it by name).\n")
    for title, fn in (("window", _window), ("agreement", _agreement), ("mesh", _mesh),
                      ("radial", _radial), ("deep", _deep), ("figures", _figures), ("facts", _facts)):
        try:
            fn(page, data)
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            page.add(f"(the {title} part of `{FILE}` has an unexpected layout: "
                     f"{type(exc).__name__}: {exc})\n")


def _window(page: Page, data: dict) -> None:
    page.add("### The uniform core and the window of steady flow\n")
    page.add("In a uniform core production equals dissipation; with (2), (3), (6) and (7) this "
             "fixes the bracket of (7), f(nu_core) = K / tan^2(theta) (K from J, eps, e and the "
             "prefactor of (7); g0 cancels), hence nu_core(theta) in closed form, and the window "
             "theta_min (nu_core = nu_c) to theta_max (nu_core = 0, or L_core = 1 with the floor "
             "L >= 1). 'root' columns: brentq on s u' - Gamma = 0 of a uniform state, computed "
             "from the closures alone.\n")
    rows = []
    for r in data["window"]:
        cores = {c["theta"]: c for c in r["cores"]}
        worst = max((abs(c["nu_core"] - c["root"]) for c in r["cores"] if c["nu_core"] is not None),
                    default=None)
        rows.append([r["material"], r["options"], fmt(r["theta_min"], 6),
                     fmt(r["theta_min"] - r["theta_min_root"], 2), fmt(r["theta_max"], 6),
                     fmt(r["theta_max"] - r["theta_max_root"], 2),
                     ", ".join(fmt(cores[t]["nu_core"], 4) for t in sorted(cores)), fmt(worst, 2)])
    page.table(["material", "options", "theta_min [deg]", "- root", "theta_max [deg]", "- root",
                "nu_core at 20, 22, 24, 26 deg", "max |nu_core - root|"], rows)


def _agreement(page: Page, data: dict) -> None:
    rows_in = data["agreement"]
    page.add("### Both methods side by side\n")
    ok = [r for r in rows_in if r["max_diff"] is not None]
    worst = max(ok, key=lambda r: r["max_diff"]) if ok else None
    page.add(f"Relative differences transient - BVP (in units of 1e-3), default settings of each "
             f"(BVP tol 1e-6; transient spacing 0.1, tol 1e-9). Asked: within "
             f"{TOLERANCE:g}. {len(ok)} of {len(rows_in)} cases converged by both; the largest "
             f"difference is {fmt(worst['max_diff'], 3) if worst else 'n/a'}"
             + (f" ({worst['material']}, theta = {worst['theta']:g}, H = {worst['H']:g})" if worst else "")
             + (": every case is within the tolerance.\n" if ok and worst["max_diff"] < TOLERANCE
                else ".\n"))
    rows = []
    for r in rows_in:
        d = r["rel_diff"]
        ratio = r["transient_seconds"] / r["bvp_seconds"] if r["bvp_seconds"] else None
        rows.append([r["material"].split(" (")[0], fmt(r["theta"]), fmt(r["H"]),
                     *(fmt(1e3 * d[k], 3) if k in d else "n/a" for k in KEYS),
                     fmt(r["bvp"]["froude"] if r["bvp"] else None, 4),
                     fmt(r["bvp_seconds"], 2), fmt(r["transient_seconds"], 2), fmt(ratio, 2),
                     fmt(r["steps"]), fmt(r["n_cells"])])
    page.table(["set", "theta", "H", "u_surface", "u_mean", "u_slip", "mass_flux", "hold_up",
                "Froude (BVP)", "BVP s", "transient s", "ratio", "steps", "cells"], rows)
    checks = {m: [r[f"{m}_checks"] for r in rows_in if r.get(f"{m}_checks")] for m in ("bvp", "transient")}
    crow = []
    for m, cs in checks.items():
        if not cs:
            continue
        crow.append([m, fmt(max(c["stress_ratio"] for c in cs), 2), fmt(max(c["shear_rate"] for c in cs), 2),
                     fmt(max(abs(c["imbalance"]) for c in cs), 2),
                     fmt(max(abs(c["work_imbalance"]) for c in cs), 2),
                     f"{sum(c['base_flux'] > 0 for c in cs)} of {len(cs)}"])
    page.add("Checks over the same cases (largest over the cases): at every node (BVP: collocation "
             "nodes below the surface; transient: faces) |s/p / tan(theta) - 1| and "
             "|(u'/T^1/2) / (5 pi^1/2 (1+e) tan(theta)/(4J)) - 1|; the fluctuation-energy balance "
             "(Q(0) + int (s u' - Gamma) dy) / int Gamma dy, and the work of gravity "
             "(int nu sin(theta) u dy - int Gamma dy - D_base) / int nu sin(theta) u dy. The "
             "BVP's are computed by Gauss quadrature of its collocation interpolant with the "
             "closures recomputed there; the transient's from its cells (its energy balance is a "
             "telescoping sum, its work balance is not). The last column: cases where the base "
             "supplies energy (Q(0) > 0).\n")
    page.table(["method", "s/p", "u'/T^1/2", "energy balance", "work of gravity", "base supplies"], crow)


def _mesh(page: Page, data: dict) -> None:
    page.add("### The transient's convergence with the mesh (theta = 22, H = 10, planar set)\n")
    rows = [[fmt(r["dx"]), fmt(r["n_cells"]), *(fmt(1e3 * r["rel_diff"][k], 3) for k in KEYS),
             fmt(r["seconds"], 2)] for r in data["mesh"]]
    page.table(["spacing", "cells", *(f"{k} [1e-3]" for k in KEYS), "s"], rows)
    md = [max(abs(v) for k, v in r["rel_diff"].items() if k in KEYS) for r in data["mesh"]]
    if len(md) >= 2:
        orders = [math.log2(a / b) for a, b in zip(md[:-1], md[1:]) if a > 0 and b > 0]
        page.add(f"Observed order of the largest difference: {', '.join(fmt(o, 3) for o in orders)} "
                 "(the layer under the free surface, where nu falls to 0 within a few diameters, "
                 "converges slowest).\n")


def _radial(page: Page, data: dict) -> None:
    rows = data.get("radial")
    if not rows:
        return
    page.add("### The radial distribution function (theta = 22, H = 20, planar set)\n")
    page.add("nu_core and the window do not depend on g0 (it cancels from production = "
             "dissipation); the core's temperature and Bagnold's coefficient A do.\n")
    page.table(["g0", "nu_core", "A", "u_surface (BVP)", "hold_up (BVP)", "Froude (BVP)",
                "max |transient/BVP - 1|"],
               [[r["g0"], fmt(r["nu_core"], 5), fmt(r["A"], 4),
                 fmt(r["bvp"]["u_surface"] if r["bvp"] else None, 5),
                 fmt(r["bvp"]["hold_up"] if r["bvp"] else None, 5),
                 fmt(r["bvp"]["froude"] if r["bvp"] else None, 4), fmt(r["max_diff"], 2)]
                for r in rows])


def _deep(page: Page, data: dict) -> None:
    page.add("### The deep-flow limit\n")
    page.add("Mid-depth nu against nu_core(theta); (u_s - u) / (A (H - y)^3/2) at mid-depth and its "
             "range over the middle half of the layer (Bagnold's profile with the closed-form A); "
             "Froude / (H/h*). The transient's columns are at theta = 22 only.\n")
    rows = []
    for r in data["deep"]:
        b, t = r.get("bvp", {}), r.get("transient") or {}
        rows.append([fmt(r["theta"]), fmt(r["H"]), fmt(r["nu_core"], 5),
                     fmt(b.get("nu_mid_minus_core"), 3), fmt(b.get("bagnold_mid"), 5),
                     f"{fmt(b.get('bagnold_min'), 4)} to {fmt(b.get('bagnold_max'), 4)}",
                     fmt(b.get("froude_over_bagnold"), 4), fmt(t.get("nu_mid_minus_core"), 3),
                     fmt(t.get("bagnold_mid"), 5)])
    page.table(["theta", "H", "nu_core", "nu_mid - nu_core", "Bagnold at mid-depth",
                "range (middle half)", "Fr / (H/h*)", "transient: nu_mid - nu_core",
                "transient: Bagnold"], rows)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    for th in sorted({r["theta"] for r in data["deep"]}):
        rs = [r for r in data["deep"] if r["theta"] == th and "nu_mid_minus_core" in r.get("bvp", {})]
        H = [r["H"] for r in rs]
        axes[0].loglog(H, [abs(r["bvp"]["nu_mid_minus_core"]) for r in rs], "o-", label=f"{th:g} deg")
        axes[1].semilogx(H, [r["bvp"]["bagnold_mid"] for r in rs], "o-", label=f"{th:g} deg")
    axes[0].set_xlabel("H")
    axes[0].set_ylabel(r"$|\nu_{mid} - \nu_{core}|$")
    axes[1].axhline(1.0, color="k", lw=0.8)
    axes[1].set_xlabel("H")
    axes[1].set_ylabel(r"$(u_s - u) / (A (H-y)^{3/2})$ at $y = H/2$")
    for ax in axes:
        ax.legend(fontsize=7)
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    fig.tight_layout()
    page.save(fig, "inclined_deep_limit.png", "Deep-flow limit (BVP): the mid-depth volume fraction "
              "approaches nu_core like 1/H^2; the velocity approaches Bagnold's profile, within 1 % "
              "at H = 320 at every angle (the layers under the surface and over the base shift it "
              "by an amount that falls about like 1/H).")


def _figures(page: Page, data: dict) -> None:
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8))
    for k, th in enumerate(sorted({p["theta"] for p in data["profiles"]})):
        c = f"C{k}"
        for p in (q for q in data["profiles"] if q["theta"] == th):
            style = dict(color=c) if p["method"] == "bvp" else dict(color=c, ls="none", marker="o",
                                                                     ms=2.5, mfc="none")
            label = f"{th:g} deg" if p["method"] == "bvp" else None
            axes[0].plot(p["u"], p["y"], label=label, **style)
            axes[1].plot(p["nu"], p["y"], label=label, **style)
            if p["method"] == "bvp":
                axes[1].axvline(p["nu_core"], color=c, ls=":", lw=0.8)
    for r, k in zip(data["flow_rule"], range(3)):
        x = np.array(r["H"]) / r["h_star"]
        axes[2].loglog(x, r["froude"], color=f"C{k}", label=f"{r['theta']:g} deg")
    if data["flow_rule"]:
        lims = axes[2].get_xlim()
        xs = np.geomspace(*lims, 10)
        axes[2].loglog(xs, xs, "k--", lw=0.8, label="Fr = H/h*")
    axes[0].set_xlabel(r"$u$ [$(gd)^{1/2}$]")
    axes[0].set_ylabel("$y$ [$d$]")
    axes[0].set_title("H = 20 (lines BVP, circles transient)", fontsize=9)
    axes[1].set_xlabel(r"$\nu$ (dotted: $\nu_{core}$)")
    axes[2].set_xlabel("$H/h^*$")
    axes[2].set_ylabel(r"$u_{mean}/(H\cos\theta)^{1/2}$")
    for ax in axes:
        ax.legend(fontsize=7)
    fig.tight_layout()
    page.save(fig, "inclined_profiles_flow_rule.png", "Profiles at three angles by both methods, and "
              "the flow rule: the Froude number against H/h*, h* = cos(theta)^1/2/(3A/5) set by "
              "Bagnold's coefficient A of the uniform core.")


def _facts(page: Page, data: dict) -> None:
    page.add("### What the model does and does not reproduce of the discrete-element facts\n")
    page.add("The facts are those of discrete-element simulations of frictional spheres down rough "
             "inclines (Silbert et al., Phys. Rev. E 64, 051302, 2001; Silbert, Landry and Grest, "
             "Phys. Fluids 15, 1, 2003; GDR MiDi, Eur. Phys. J. E 14, 341, 2004) and experiments "
             "(Pouliquen, Phys. Fluids 11, 542, 1999; Borzsonyi and Ecke, Phys. Rev. E 74, 061301, "
             "2006), stated qualitatively; the numbers are the model's (planar set unless said). "
             "Nothing was tuned.\n")
    win = {(r["material"], r["options"]): r for r in data["window"]}
    w = next(iter(win.values()))
    cores = [c for c in w["cores"] if c["nu_core"] is not None]
    deep = [r for r in data["deep"] if "bagnold_mid" in r.get("bvp", {})]
    big = max(deep, key=lambda r: r["H"]) if deep else None
    thin = data["thin"]
    reach_1 = [r for r in thin if r["H_lowest"] <= 1.0 + 1e-9]
    ends = [r for r in thin if r["H_lowest"] > 1.0 + 1e-9]
    below, above = data["edges"]["below"], data["edges"]["above"]
    mid = fmt(abs(big["bvp"]["nu_mid_minus_core"]), 2) if big else None
    rows = [
        ["steady flow in a window of angles only", REPRODUCED,
         f"a uniform core exists for {fmt(w['theta_min'], 4)} < theta < {fmt(w['theta_max'], 4)} deg "
         f"({w['material'].split(' (')[0]}, {w['options']}); "
         + "; ".join(f"{m.split(' (')[0]} {o}: {fmt(r['theta_min'], 4)} to {fmt(r['theta_max'], 4)}"
                     for (m, o), r in win.items() if (m, o) != (w["material"], w["options"]))],
        ["bulk volume fraction uniform with depth and falling as theta grows", REPRODUCED,
         "nu_core = " + ", ".join(f"{fmt(c['nu_core'], 4)} at {fmt(c['theta'])}" for c in cores)
         + (f"; at H = {fmt(big['H'])} the mid-depth nu is within {mid} of it" if big else "")],
        ["Bagnold's profile u_s - u ~ (H - y)^3/2 in thick layers", REPRODUCED,
         (f"at H = {fmt(big['H'])}, theta = {fmt(big['theta'])}: (u_s - u)/(A (H-y)^3/2) = "
          f"{fmt(big['bvp']['bagnold_mid'], 5)} at mid-depth (1/H convergence, table above)")
         if big else "n/a"],
        ["a minimum depth h_stop(theta) below which the layer stops, diverging near the "
         "repose angle", NOT_REPRODUCED,
         (f"flowing states down to H = 1 (the smallest depth a scene takes) at theta = "
          f"{', '.join(fmt(r['theta']) for r in reach_1)} deg (Froude there "
          f"{', '.join(fmt(r['froude'], 3) for r in reach_1)}; the base slip carries "
          f"{', '.join(fmt(r['u_slip_over_u_mean'], 2) for r in reach_1)} of u_mean)")
         + ("; " + "; ".join(f"at {fmt(r['theta'])} deg the branch ends at H = {fmt(r['H_lowest'], 4)}, "
                             f"where the layer turns into a dilute gas (hold-up/H = "
                             f"{fmt(r['hold_up_per_H'], 3)})" for r in ends) if ends else "")
         + ". The model has no h_stop; its thin layers slide on the base."],
        ["the flow rule Froude = beta H / h_stop(theta)", PARTLY,
         "thick layers follow Froude -> H/h* with h* = cos(theta)^1/2/(3A/5) from Bagnold's A "
         + (f"(Fr/(H/h*) = {fmt(big['bvp']['froude_over_bagnold'], 4)} at H = {fmt(big['H'])})"
            if big else "")
         + "; thin layers lie above the line (slip at the base) instead of stopping at h_stop"],
        ["flow stops below the repose angle at any depth", PARTLY,
         "a deep uniform core cannot flow below theta_min, but a finite layer, energised by its base, "
         "flows below it: " + ", ".join(f"down to {fmt(r['theta_lowest'], 5)} deg at H = {fmt(r['H'])} "
                                        f"({fmt(r['below_by'], 3)} below)" for r in below)
         + ", where T falls continuously to 0 (the layer comes to rest): so below theta_min the "
           "thinner layers flow and the deeper stop, the reverse of h_stop(theta); the solvers "
           "refuse theta < theta_min nonetheless: the window is that of the deep flow"],
        ["thin, fast layers at large angles become a dilute gas", REPRODUCED,
         "the branch in theta at fixed H ends below theta_max as the hold-up vanishes: "
         + ", ".join(f"H = {fmt(r['H'])}: theta up to {fmt(r['theta_highest'], 5)} deg "
                     f"(hold-up/H {fmt(r['hold_up_per_H'], 3)})" for r in above)
         + "; the dense-limit closures are used far outside their range there"],
    ]
    page.table(["fact", "mark", "the model (numbers measured here)"], rows)
    opts = data.get("thin_options") or []
    if opts:
        page.add("The lowest depth of the branch traced in H from 20 down to 1 under the model "
                 "options (the same trace as the h_stop row): "
                 + "; ".join(f"{r['options']}, {fmt(r['theta'])} deg: "
                             + (f"H = {fmt(r['H_lowest'], 4)} (hold-up/H {fmt(r['hold_up_per_H'], 3)})"
                                if "H_lowest" in r else "no flowing state at H = 20")
                             for r in opts)
                 + ". A lowest depth above 1 is where the branch ends as a dilute gas (hold-up -> 0 "
                   "at a finite H), not where a layer stops: an h_stop would end it with T -> 0.\n")
