"""Figs. 3-6: planar delta and S against V (h = 70, g = 0.05) and against g (h = 70, V = 2)."""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np

import granflow
from granflow import Planar

from .common import Page, Progress, TransientRuns, fmt, ok
from .curves import METHOD_TEXT, VSweep, figures, solves
from .variants import overlay, variants_text

#: Upper end of the traced V range (beyond the figure's V = 6).
V_TRACE = 6.5


@dataclass
class PlanarSweeps:
    """What the planar sweep section computed (read by the claims)."""

    V: VSweep
    g: list                 # (g, BVP result) at h = 70, V = 2
    transient_g: list       # (g, transient result)

    def converged_g(self) -> list:
        return [(g, r) for g, r in self.g if ok(r)]


def compute(quick: bool, transient: TransientRuns) -> PlanarSweeps:
    sc = Planar(h=70.0, V=2.0, g=0.05)
    prog = Progress(3, "planar sweeps (Figs. 3-6)")
    Vs = np.linspace(0.6, 6.0, 5 if quick else 28)
    sw = VSweep.compute(sc, V_TRACE, Vs, quick=quick)
    prog.step(2)
    gs = np.geomspace(0.005, 1.0, 6 if quick else 30)
    base = granflow.solve(sc)
    g_grid = solves(sc, gs, "g", guess=lambda g: base if ok(base) else None)
    prog.step()
    Vt = [0.3, 0.5, 0.8, 1.2, 2.0, 3.0, 4.0, 5.0] if not quick else [2.0]
    gt = [0.01, 0.02, 0.1, 0.2, 0.5, 1.0] if not quick else []
    sw.add_transient(Vt, transient, "planar transient points")
    return PlanarSweeps(sw, g_grid, [(g, transient(sc.replace(g=g))) for g in gt])


def _g_figures(page: Page, out: PlanarSweeps) -> None:
    good = out.converged_g()
    trs = [(g, r) for g, r in out.transient_g + [(0.05, r) for V, r in out.V.transient if V == 2.0]
           if ok(r)]
    for kind, n in (("delta", 4), ("S", 6)):
        fig, ax = plt.subplots(figsize=(5.6, 4))
        ax.semilogx([g for g, _ in good], [getattr(r, kind) for _, r in good], "k.-",
                    label="BVP")
        if trs:
            ax.semilogx([g for g, _ in trs], [getattr(r, kind) for _, r in trs], "s", color="C0",
                        mfc="none", label="transient")
        ax.set_xlabel(r"$g$")
        ax.set_ylabel(r"$\delta$" if kind == "delta" else r"$S$")
        ax.legend(fontsize=8)
        ax.set_title(f"Fig. {n}: planar, $h=70$, $V=2$")
        page.save(fig, f"fig{n}_planar_{kind}_g.png",
                  f"Fig. {n}: {'thickness of the fast flow' if kind == 'delta' else 'shear stress'}"
                  " against g, planar, h = 70, V = 2")


def section(page: Page, quick: bool, transient: TransientRuns, variants=None) -> PlanarSweeps:
    """Figs. 3-6, with the model variants of ``variants`` (a :class:`VariantRuns`, or None)
    on Figs. 3 and 5; returns the sweeps of the default model."""
    out = compute(quick, transient)
    sw = out.V
    outs = variants.overlaid("planar") if variants is not None else []
    page.add("## Figs. 3 and 5 — planar delta(V) and S(V), h = 70, g = 0.05\n")
    page.add(METHOD_TEXT.format(onset=fmt(sw.onset)) + " " + sw.text() + " "
             + variants_text(outs, variants, "planar") + "\n")
    figures(page, sw, v_paper=(0.25, "paper's onset $V=0.25$"), V_max=6, numbers=(3, 5),
            title="planar, $h=70$, $g=0.05$", caption="planar, h = 70, g = 0.05, with the "
            "model variants", overlay=overlay(outs, 6.0))
    page.add("## Figs. 4 and 6 — planar delta(g) and S(g), h = 70, V = 2\n")
    page.add(f"BVP solves at {len(out.g)} values of g, each warm-started from the state at "
             "g = 0.05.\n")
    _g_figures(page, out)
    fails = [g for g, r in out.g if not ok(r)]
    if fails:
        page.add(f"BVP failures in the g sweep at g = {', '.join(fmt(g, 3) for g in fails)}.\n")
    return out
