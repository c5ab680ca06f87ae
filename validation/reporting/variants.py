"""The transcription choices of the reading notes and what each changes in the paper's cases."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

import granflow
from granflow import (ANNULAR_PAPER, B_RICHMAN_PRINTED, PLANAR_PAPER, Annular, ModelOptions, Planar,
                      onset_velocity)

from .common import Page, Progress, fmt, ok
from .curves import V_LOW, solves, trace

#: (name, material changes, model options) of each variant; the default first.
VARIANTS = [
    ("default (B = pi/(12 sqrt 2), L printed, interface L fast, bed flux paper)", {}, {}),
    ("B = 12 pi / sqrt 2 (as printed)", dict(B=B_RICHMAN_PRINTED), {}),
    ("L of Eq. (7) floored at 1 below nu = 0.49", {}, dict(correlation_length="floor")),
    ("interface L from Eq. (16) (bed)", {}, dict(interface_L="bed")),
    ("bed flux continuous with (5)", {}, dict(bed_flux="continuous")),
]
#: The paper's thresholds of the fast flow.
PAPER_ONSET = dict(planar=0.25, annular=0.1)
#: Upper end of the traced V range of each scene (annular: up to the end of the V grid,
#: whose solves start from the traced states), and the smallest delta traced.
V_TRACE, DELTA_START = dict(planar=1.0, annular=10.0), 0.02
#: Largest arclength step of the trace (the fold is refined between its neighbours).
MAX_STEP = 1.0


@dataclass
class Outcome:
    """The numbers of one variant in one scene."""

    name: str
    kind: str
    delta: float
    S: float
    slip: float             # u_B / V
    onset: float            # largest V of the delta = 0 state
    lowest: float           # lowest V on the fast branch
    nu_min: float
    d_max: str              # the largest delta over the V grid (annular), as text
    interior: bool | None   # whether that maximum is inside the grid
    seconds: float

    def row(self) -> list[str]:
        return [self.name, self.kind, fmt(self.delta) if math.isfinite(self.delta) else "failed",
                fmt(self.S) if math.isfinite(self.S) else "",
                fmt(self.slip) if math.isfinite(self.slip) else "", fmt(self.onset),
                fmt(self.lowest), fmt(self.nu_min), self.d_max, fmt(self.seconds, 2)]


def scene_of(kind: str, mkw: dict, okw: dict):
    base = PLANAR_PAPER if kind == "planar" else ANNULAR_PAPER
    mat = base.replace(**mkw) if mkw else base
    opts = ModelOptions(**okw)
    return (Planar(h=70.0, V=2.0, g=0.05, material=mat, options=opts) if kind == "planar"
            else Annular(h=50.0, V=2.5, material=mat, options=opts))


def _delta_maximum(sc, Vlist, fast) -> tuple[str, bool | None]:
    """The largest delta of the prescribed-V solves and whether it is inside the grid."""
    cv = [(V, x) for V, x in solves(sc, Vlist, guess=fast.nearest_state) if ok(x) and x.delta > 0]
    if not cv:
        return "", None
    d = [x.delta for _, x in cv]
    k = int(np.argmax(d))
    interior = 0 < k < len(d) - 1
    return (f"max {fmt(d[k])} at V = {fmt(cv[k][0])}"
            + (" (interior)" if interior else " (end of range)")), interior


def evaluate(name, kind, mkw, okw, Vlist, quick) -> Outcome:
    t = time.perf_counter()
    sc = scene_of(kind, mkw, okw)
    r = granflow.solve_bvp(sc)
    fast = trace(sc, V_TRACE[kind], quick=quick, delta_min=DELTA_START, max_step=MAX_STEP,
                 probe=0, keep_states=kind == "annular")
    lowest, _ = fast.lowest()
    dmax, interior = _delta_maximum(sc, Vlist, fast) if kind == "annular" else ("", None)
    good = ok(r)
    return Outcome(name, kind, r.delta if good else math.nan, r.S if good else math.nan,
                   r.u_slip / sc.V if good else math.nan, onset_velocity(sc), lowest,
                   float(np.min(r.nu)) if good else math.nan, dmax, interior,
                   time.perf_counter() - t)


def _change(v: Outcome, b: Outcome) -> str:
    return (f"- {v.name}, {v.kind}: delta {fmt(b.delta)} -> {fmt(v.delta)} "
            f"({fmt(100 * (v.delta - b.delta) / b.delta, 3)} %), S {fmt(b.S)} -> {fmt(v.S)} "
            f"({fmt(100 * (v.S - b.S) / b.S, 3)} %), u_B/V {fmt(b.slip, 3)} -> {fmt(v.slip, 3)}, "
            f"onset V {fmt(b.onset)} -> {fmt(v.onset)}, lowest fast V {fmt(b.lowest)} -> "
            f"{fmt(v.lowest)}")


def section(page: Page, quick: bool) -> list[Outcome]:
    """The variants table, the change of each against the default, and which come near the paper."""
    variants = VARIANTS[:2] if quick else VARIANTS
    prog = Progress(2 * len(variants), "transcription variants")
    Vlist = np.linspace(0.75, 10.0, 6 if quick else 20)
    vals = []
    for name, mkw, okw in variants:
        for kind in ("planar", "annular"):
            vals.append(evaluate(name, kind, mkw, okw, Vlist, quick))
            prog.step()
    prog.done()
    page.add("## Transcription choices of the reading notes and what each changes\n")
    page.add("Computed by the BVP for the paper's cases (planar h = 70, V = 2, g = 0.05; annular "
             "h = 50, V = 2.5). 'onset V' is the largest V of the delta = 0 state, 'lowest fast V' "
             f"the smallest V on the fast-flow branch traced by `granflow.branch` from delta = "
             f"{DELTA_START:g}, for V from {V_LOW:g} to {V_TRACE['planar']:g} (planar) or "
             f"{V_TRACE['annular']:g} (annular): its fold, refined by a scalar minimisation, where "
             f"the branch turns back, else its V at delta = {DELTA_START:g}; "
             "the paper's thresholds are 0.25 (planar) and 0.1 "
             "(annular). 'min nu' is the smallest volume fraction anywhere: where it stays above "
             "0.49 the floor of L below nu = 0.49 cannot act. The last column is the largest "
             f"delta of the BVP solves at {len(Vlist)} prescribed V in [0.75, 10] (annular, each "
             "warm-started from the nearest traced state), the "
             "paper reporting an interior maximum near V = 2.5.\n")
    page.table(["variant", "scene", "delta", "S", "u_B/V", "onset V", "lowest fast V", "min nu",
                "delta(V) maximum", "seconds"], [v.row() for v in vals])
    base = {v.kind: v for v in vals if v.name == variants[0][0]}
    lines = [_change(v, base[v.kind]) for v in vals if v.name != variants[0][0]]
    page.add("Change of each variant against the default:\n\n" + "\n".join(lines) + "\n")
    near = [f"{v.name} ({v.kind})" for v in vals
            if min(abs(v.onset - PAPER_ONSET[v.kind]), abs(v.lowest - PAPER_ONSET[v.kind]))
            < 0.2 * PAPER_ONSET[v.kind]]
    maxima = [v.name for v in vals if v.interior]
    page.add("Variants whose onset or lowest fast V lies within 20 % of the paper's threshold: "
             + (", ".join(near) if near else "none") + ". Variants with an interior maximum of "
             "delta(V) (annular, V in [0.75, 10]): " + (", ".join(maxima) if maxima else "none")
             + ".\n")
    return vals
