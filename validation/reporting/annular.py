"""Figs. 10-11: annular delta and S against V (h = 50), with the model variants overlaid."""

from __future__ import annotations

import numpy as np

from granflow import Annular

from .common import Page, Progress, TransientRuns, fmt
from .curves import METHOD_TEXT, VSweep, figures
from .variants import overlay, variants_text

#: Upper end of the traced V range (beyond the figure's V = 10).
V_TRACE = 12.0


def compute(quick: bool, transient: TransientRuns) -> VSweep:
    sc = Annular(h=50.0, V=2.5)
    prog = Progress(2, "annular sweeps (Figs. 10-11)")
    Vs = np.concatenate((np.linspace(0.5, 2.5, 3 if quick else 17),
                         np.linspace(2.75, 10.0, 3 if quick else 30)))
    sw = VSweep.compute(sc, V_TRACE, Vs, quick=quick)
    prog.step(2)
    Vt = [0.3, 0.5, 1.0, 1.5, 2.5, 4.0, 6.0, 8.0, 10.0] if not quick else [2.5]
    sw.add_transient(Vt, transient, "annular transient points")
    return sw


def section(page: Page, quick: bool, transient: TransientRuns, variants=None) -> VSweep:
    """Figs. 10 and 11 with the variants of ``variants`` (a :class:`VariantRuns`, or None);
    returns the sweep of the default model."""
    sw = compute(quick, transient)
    outs = variants.overlaid("annular") if variants is not None else []
    page.add("## Figs. 10 and 11 — annular delta(V) and S(V), h = 50\n")
    page.add(METHOD_TEXT.format(onset=fmt(sw.onset)) + " " + sw.text() + " "
             + variants_text(outs, variants, "annular") + "\n")
    figures(page, sw, v_paper=(2.5, "paper's maximum, $V\\approx2.5$"), V_max=10,
            numbers=(10, 11), title="annular, $h=50$", caption="annular, h = 50, with the "
            "model variants", overlay=overlay(outs, 10.0))
    return sw
