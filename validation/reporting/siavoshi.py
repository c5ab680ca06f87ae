"""Fig. 7: scaled bed profiles of the Siavoshi et al. cases against Eq. (20)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np

import granflow
from granflow import Planar
from granflow.physics.bed import planar_scaled_bed_profile

from .common import Page, TransientRuns, fmt, ok
from .diagnostics import sampled

SIAVOSHI = dict(V=0.0015, g=0.24, hs=(4.0, 7.0, 10.0))
_STYLES = {4.0: "-.", 7.0: "--", 10.0: "-"}


@dataclass
class Case:
    """One gap of Fig. 7: both solutions and their largest deviation from Eq. (20)."""

    h: float
    bvp: object
    transient: object
    dev_bvp: float
    dev_transient: float


def _deviation(res, delta, lam):
    """max |u/u_E - (20)| over the points of a solution (u_E: its velocity at y = h)."""
    sc = res.scene
    return float(np.max(np.abs(res.u / res.u[-1]
                               - planar_scaled_bed_profile(res.y, delta, sc.h, sc.g, lam))))


def section(page: Page, quick: bool, transient: TransientRuns) -> list[Case]:
    """Fig. 7 and its table; returns the cases."""
    V, g = SIAVOSHI["V"], SIAVOSHI["g"]
    page.add("## Fig. 7 — scaled bed profiles of the Siavoshi et al. experiments\n")
    page.add("The experimental points of Siavoshi et al. are not available to this project, so "
             "the figure shows the prediction only: Eq. (20) (lines) and the full solution of "
             "each method (symbols), scaled by its velocity at the moving plane (for delta = 0 "
             "that is u_E).\n")
    fig, ax = plt.subplots(figsize=(5.6, 4))
    rows, cases = [], []
    for h in SIAVOSHI["hs"]:
        sc = Planar(h=h, V=V, g=g)
        rb, rt = granflow.solve(sc), transient(sc)
        lam = sc.decay_length
        yy = np.linspace(0, h, 200)
        ax.semilogy(h - yy, planar_scaled_bed_profile(yy, 0.0, h, g, lam), "k" + _STYLES[h],
                    label=f"$h={h:g}$, Eq. (20)")
        first = h == SIAVOSHI["hs"][0]
        dev = dt = math.nan
        if ok(rb):
            ax.semilogy(*sampled(rb, h, 12, rb.u[-1]), "^", ms=4, mfc="none", color="k",
                        label="BVP" if first else None)
            dev = _deviation(rb, rb.delta, lam)
        if ok(rt):
            ax.semilogy(*sampled(rt, h, 12, rt.u[-1]), "o", ms=4, mfc="none", color="C0",
                        label="transient" if first else None)
            dt = _deviation(rt, 0.0, lam)
        cases.append(Case(h, rb, rt, dev, dt))
        rows.append([fmt(h), fmt(rb.delta) if ok(rb) else "failed", fmt(rb.S) if ok(rb) else "",
                     fmt(dev, 2), fmt(rt.delta) if ok(rt) else ("failed" if rt else "n/a"),
                     fmt(dt, 2), fmt(float(planar_scaled_bed_profile(0.5 * h, 0.0, h, g, lam)))])
    ax.set_xlabel(r"distance from the moving plane, $h-y$")
    ax.set_ylabel(r"$u/u_E$")
    ax.legend(fontsize=7)
    ax.set_title(r"Fig. 7: $V=0.0015$, $g=0.24$")
    page.save(fig, "fig7_siavoshi.png",
              "Fig. 7: scaled bed velocity u/u_E, V = 0.0015, g = 0.24, h = 4, 7, 10 "
              "(experimental points not available)")
    page.table(["h", "BVP delta", "BVP S", "max abs(BVP u/u_E - (20))", "transient delta",
                "max abs(transient u/u_E - (20))", "(20) at y = h/2"], rows)
    return cases
