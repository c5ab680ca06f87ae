"""Thin gaps: delta and S against V at h = 3, 5, 8 across the change of regime.

In a thin gap the fast flow grows with V until it reaches the fixed wall: the
branch with a bed ends at V_fill (delta -> h), and above it the fast flow fills
the gap, with Richman's conditions at both walls (the regime without bed). The
section measures both regimes with the BVP, where the branch with a bed ends,
what delta and S do there, where the state without bed ceases to exist below
V_fill (nu reaches nu_E at the fixed wall), and the transient solver at a few V.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import matplotlib.pyplot as plt
import numpy as np

import granflow
from granflow import Annular, Planar

from .common import Page, Progress, TransientRuns, fmt, ok
from .curves import FastBranch, trace

#: The gaps of the figure.
HS = (3.0, 5.0, 8.0)
#: V range of each scene (annular: beyond 10, where the gap h = 5 fills).
V_SPAN = dict(planar=(0.3, 10.0), annular=(0.3, 30.0))
#: delta/h of the last states of the branch with a bed (prescribed delta): where it ends.
FILL = (0.999, 0.9999)
#: The trace reaches at most 0.95 h (where ``granflow.branch`` stops); it counts as
#: reaching the fixed wall from this fraction on.
NEAR_FILL = 0.9
#: V of the transient solves of each scene (full mode).
V_TRANSIENT = dict(planar=(0.5, 1.0, 2.0, 5.0, 10.0), annular=(0.5, 2.0, 5.0, 10.0, 30.0))
#: In quick mode (the test subset): the only case, its one transient solve, and the
#: delta/h of the prescribed-delta solves that stand for the traced branch with a bed.
QUICK_CASE, QUICK_TRANSIENT = ("planar", 5.0), 2.0
QUICK_DELTAS = (0.05, 0.2, 0.4, 0.6, 0.8, 0.95)
#: Thin-gap tolerances of issue 12: delta within 0.02, S within 2e-3.
TOL_DELTA, TOL_S = 0.02, 2e-3
#: Bisection steps for the lowest V of the state without bed, and the steps down (by a
#: factor) that bracket it when the state exists at the start of the range.
BISECTIONS, DOWN_STEPS, DOWN_FACTOR = 14, 12, 0.8
_OUTSIDE = "outside the paper's model"


def outside_model(res) -> bool:
    """Whether a transient state says it lies outside the model it solves."""
    return _OUTSIDE in res.message


@dataclass
class ThinCase:
    """Both regimes of one scene and gap."""

    kind: str
    h: float
    fast: FastBranch                  # the branch with a bed, traced up to 0.95 h
    filled: list                      # (delta/h, state) on the branch with a bed, delta prescribed
    no_bed: list                      # (V, state) without bed at prescribed V (converged only)
    jumps: list                       # (delta/h, V, S with a bed, S without) at the fill
    grid: list = field(default_factory=list)        # the prescribed V of the state without bed
    lower: float = math.nan           # lowest V of the state without bed
    lower_step: float = math.nan      # its uncertainty (bisection bracket or grid step)
    lowest: object = None             # the state without bed there
    below: object = None              # the state with a bed there
    transient: list = field(default_factory=list)   # (V, transient, BVP of the same regime)
    seconds: float = 0.0

    @property
    def fills(self) -> bool:
        return bool(self.filled) and all(ok(r) for _, r in self.filled)

    @property
    def V_fill(self) -> float:
        return self.filled[-1][1].info["V"] if self.fills else math.nan

    @property
    def dV_fill(self) -> float:
        """The change of V between the last two fill fractions (how converged V_fill is)."""
        return abs(self.filled[-1][1].info["V"] - self.filled[-2][1].info["V"]) \
            if self.fills else math.nan

    def scene(self, V):
        return (Planar if self.kind == "planar" else Annular)(h=self.h, V=float(V))


def _no_bed(sc, guess=None):
    r = granflow.solve(sc, guess=guess, regime="no-bed") if guess is not None else None
    if not ok(r):
        r = granflow.solve(sc, regime="no-bed")
    return r


def _lowest_no_bed(c: ThinCase, quick: bool) -> None:
    """The lowest V of the state without bed: between the largest grid V without it and the
    smallest with it, by bisection (full mode), and the state with a bed there."""
    if not c.no_bed:
        return
    hi, state = c.no_bed[0]
    lo = max([V for V in c.grid if V < hi], default=math.nan)   # a grid V without it
    if not math.isfinite(lo) and not quick:     # it exists at the range's start: look below
        for _ in range(DOWN_STEPS):
            V = DOWN_FACTOR * hi
            r = _no_bed(c.scene(V), state)
            if not ok(r):
                lo = V
                break
            hi, state = V, r
    if math.isfinite(lo) and not quick:
        for _ in range(BISECTIONS):
            mid = math.sqrt(lo * hi)
            r = _no_bed(c.scene(mid), state)
            if ok(r):
                hi, state = mid, r
            else:
                lo = mid
    c.lower, c.lower_step, c.lowest = hi, hi - lo if math.isfinite(lo) else math.nan, state
    if hi < c.no_bed[0][0]:
        c.no_bed.insert(0, (hi, state))         # the curve starts where the state does
    if math.isfinite(lo) and not quick:
        r = granflow.solve(c.scene(hi), regime="bed")
        c.below = r if ok(r) else None


def _delta_grid(sc) -> FastBranch:
    """Quick mode: the branch with a bed from BVP solves at prescribed delta (not traced)."""
    good = [r for r in (granflow.solve_bvp(sc, delta=q * sc.h) for q in QUICK_DELTAS) if ok(r)]
    V, d, S = (np.array([getattr(r, k) if k != "V" else r.info["V"] for r in good])
               for k in ("V", "delta", "S"))
    return FastBranch(V, d, S, good, None)


def compute_case(kind: str, h: float, quick: bool, transient: TransientRuns) -> ThinCase:
    t0 = time.perf_counter()
    sc = (Planar if kind == "planar" else Annular)(h=h, V=1.0)
    lo, hi = V_SPAN[kind]
    fast = (trace(sc, hi, delta_min=1e-3, max_step=0.5, probe=0) if not quick
            else _delta_grid(sc))
    filled = ([(q, granflow.solve_bvp(sc, delta=q * h)) for q in FILL]
              if len(fast) and np.max(fast.delta) >= NEAR_FILL * h else [])
    c = ThinCase(kind, h, fast, filled, [], [])
    prev = None
    c.grid = [float(V) for V in np.geomspace(lo, hi, 6 if quick else 30)]
    for V in c.grid:
        r = _no_bed(sc.with_V(V), prev)
        if ok(r):
            c.no_bed.append((float(V), r))
            prev = r
    if c.fills:
        for q, b in filled:
            r = _no_bed(sc.with_V(b.info["V"]), prev)
            c.jumps.append((q, b.info["V"], b.S, r.S if ok(r) else math.nan))
    _lowest_no_bed(c, quick)
    Vt = V_TRANSIENT[kind] if not quick else [QUICK_TRANSIENT]
    for V in Vt:
        t = transient(sc.with_V(V), in_quick=True)
        if t is None:
            continue
        regime = "no-bed" if ok(t) and t.delta >= h * (1 - 1e-9) else "bed"
        c.transient.append((V, t, granflow.solve(sc.with_V(V), regime=regime)))
    c.seconds = time.perf_counter() - t0
    return c


def compute(quick: bool, transient: TransientRuns) -> list[ThinCase]:
    cases = [(k, h) for k in ("planar", "annular") for h in HS]
    if quick:
        cases = [QUICK_CASE]
    prog = Progress(len(cases), "thin gaps")
    out = []
    for k, h in cases:
        out.append(compute_case(k, h, quick, transient))
        prog.step()
    prog.done()
    return out


# -- the page -------------------------------------------------------------------------------
def _figure(page: Page, cases: list[ThinCase]) -> None:
    kinds = [k for k in ("planar", "annular") if any(c.kind == k for c in cases)]
    fig, axes = plt.subplots(2, len(kinds), figsize=(5.2 * len(kinds), 7.6), squeeze=False,
                             layout="constrained")
    for j, kind in enumerate(kinds):
        for c, colour in zip([c for c in cases if c.kind == kind], ("C0", "C1", "C2")):
            f = c.fast
            up = f.upper(0.0)
            Vb = list(f.V[up]) + [r.info["V"] for _, r in c.filled if ok(r)]
            for i, what in enumerate(("delta", "S")):
                ax = axes[i, j]
                yb = list(getattr(f, what)[up]) + [getattr(r, what) for _, r in c.filled if ok(r)]
                ax.plot(Vb, yb, "-", color=colour, label=f"$h={c.h:g}$, with a bed")
                if c.no_bed:
                    ax.plot([V for V, _ in c.no_bed], [getattr(r, what) for _, r in c.no_bed],
                            "--", color=colour, label=f"$h={c.h:g}$, without bed")
                if c.fills:
                    ax.axvline(c.V_fill, color=colour, lw=0.6, ls=":")
                    if what == "S" and math.isfinite(c.jumps[-1][3]):
                        _, V, Sb, Sn = c.jumps[-1]
                        ax.plot([V, V], [Sb, Sn], "-", color=colour, lw=2.5, alpha=0.5)
                for V, t, _ in c.transient:
                    if ok(t):
                        ax.plot(V, getattr(t, what), "x" if outside_model(t) else "s",
                                mfc="none", ms=6, color=colour)
        for i, what in enumerate(("delta", "S")):
            ax = axes[i, j]
            ax.set_xscale("log")
            ax.set_xlabel(r"$V$")
            ax.set_ylabel(r"$\delta$" if what == "delta" else r"$S$")
            ax.set_title(f"{kind}" + (", $g=0.05$" if kind == "planar" else ", inner radius $h$"))
            ax.legend(fontsize=6)
    page.save(fig, "thin_gap_delta_S_V.png",
              "Thin gaps: delta and S against V at h = 3, 5, 8 (solid: with a bed; dashed: the "
              "fast flow fills the gap; dotted vertical: V_fill; thick vertical bar: the jump of "
              "S at V_fill; squares: transient; crosses: transient states that say they lie "
              "outside the transient model)")


def _lower_text(c: ThinCase) -> str:
    if not c.no_bed:
        return f"none for V up to {fmt(V_SPAN[c.kind][1])}"
    if not math.isfinite(c.lower_step):
        return f"below {fmt(c.lower)}"
    return f"{fmt(c.lower)} (+-{fmt(c.lower_step, 2)})"


def _no_bed_state_text(c: ThinCase) -> str:
    """Why there is no state with a bed at the lowest V of the state without bed."""
    V_low = c.fast.lowest()[0]
    if math.isfinite(c.lower_step) and math.isfinite(V_low) and c.lower < V_low:
        return f"none (the branch with a bed reaches down to V = {fmt(V_low)} only)"
    return "n/a"


def _jump_row(c: ThinCase) -> list[str]:
    if not c.fills:
        top = float(np.max(c.fast.delta)) if len(c.fast) else math.nan
        return [c.kind, fmt(c.h), f"none (largest delta {fmt(top)} at V = {fmt(c.fast.V[-1])})",
                "", "", "", "", _lower_text(c), "", ""]
    (q0, _, Sb0, Sn0), (q1, V1, Sb1, Sn1) = c.jumps[-2], c.jumps[-1]
    below = c.below
    return [c.kind, fmt(c.h), f"{fmt(V1, 6)} (+-{fmt(c.dV_fill, 2)})",
            fmt(Sb1, 6), fmt(Sn1, 6),
            f"{fmt(Sn1 - Sb1, 4)} ({fmt(100 * (Sn1 - Sb1) / Sb1, 3)} %); at {q0:g} h: "
            f"{fmt(Sn0 - Sb0, 4)}",
            f"{fmt(c.h * (1 - q1), 2)} over dV = {fmt(c.dV_fill, 2)}",
            _lower_text(c),
            fmt(below.delta) if below is not None else _no_bed_state_text(c),
            fmt(below.S - c.lowest.S if below is not None else math.nan, 3)]


def _transient_rows(cases: list[ThinCase]) -> list[list[str]]:
    rows = []
    for c in cases:
        for V, t, b in c.transient:
            if not ok(t):
                rows.append([c.kind, fmt(c.h), fmt(V), "failed", "", "", "", t.message])
                continue
            good = ok(b)
            dd, dS = (t.delta - b.delta, t.S - b.S) if good else (math.nan, math.nan)
            agree = good and abs(dd) <= TOL_DELTA and abs(dS) <= TOL_S
            rows.append([c.kind, fmt(c.h), fmt(V), b.info.get("regime", "") if good else "failed",
                         fmt(t.delta), fmt(t.S), f"{fmt(dd, 2)}, {fmt(dS, 2)}",
                         ("within" if agree else "outside")
                         + ("; says: outside the transient model" if outside_model(t) else "")])
    return rows


def section(page: Page, quick: bool, transient: TransientRuns) -> list[ThinCase]:
    """The thin-gap figure, the change of regime in numbers, the transient points."""
    cases = compute(quick, transient)
    page.add("## Thin gaps: the fast flow reaches the fixed wall\n")
    which = "; ".join(f"{k} h = {', '.join(fmt(c.h) for c in cases if c.kind == k)}"
                      for k in ("planar", "annular") if any(c.kind == k for c in cases))
    page.add(f"BVP, default model, computed in this run for {which} (planar with g = 0.05; "
             "annular with the inner radius equal to h). The branch with a bed is traced by "
             "`granflow.branch` (which stops at delta = 0.95 h"
             + ("; in quick mode it is not traced but solved at delta/h = "
                + ", ".join(f"{q:g}" for q in QUICK_DELTAS) if quick else "") + ") and "
             "continued by prescribed-delta solves at delta = "
             f"{', '.join(f'{q:g}' for q in FILL)} h; "
             "its end, where the fast flow reaches the fixed wall, is V_fill (the V at "
             f"delta = {FILL[-1]:g} h, with the change from delta = {FILL[0]:g} h as its "
             "uncertainty). The state without bed (Richman's conditions at both walls) is solved "
             "at prescribed V with `regime=\"no-bed\"`; it exists where nu < nu_E everywhere, "
             "down to the 'lowest V without bed' (by bisection" + (", not in quick mode" if quick
                                                                     else "") + "). "
             "The planar scene is the paper's setting for thin layers (Fig. 7: h = 4 to 10); in "
             "the annular one a gap of 3 to 8 diameters means an inner cylinder of that radius, "
             "far from the paper's h = 50, so its curves show what the printed model gives "
             "there, no more.\n")
    _figure(page, cases)
    page.table(["scene", "h", "V_fill", "S with a bed at V_fill", "S without bed at V_fill",
                "jump of S at V_fill", "h - delta at V_fill", "lowest V without bed",
                "delta with a bed there", "S with a bed - S without there"],
               [_jump_row(c) for c in cases])
    page.add(_text(cases) + "\n")
    rows = _transient_rows(cases)
    if rows:
        page.add(f"Transient solves from rest at a few V, against the BVP state of the same "
                 f"regime (without bed when the transient fast flow fills the gap); the "
                 f"thin-gap tolerances are delta within {TOL_DELTA:g} and S within {TOL_S:g}.\n")
        page.table(["scene", "h", "V", "BVP regime", "transient delta", "transient S",
                    "d delta, dS", "agreement"], rows)
    return cases


def _text(cases: list[ThinCase]) -> str:
    """The paragraph on continuity and jumps, with the numbers of this run."""
    parts = []
    for c in cases:
        if not c.fills:
            parts.append(f"{c.kind} h = {fmt(c.h)}: the branch with a bed does not reach the "
                         f"fixed wall for V up to {fmt(V_SPAN[c.kind][1])} (largest delta "
                         f"{fmt(float(np.max(c.fast.delta)) if len(c.fast) else math.nan)}), so "
                         "there is no change of regime in the range")
            continue
        _, V1, Sb, Sn = c.jumps[-1]
        s = (f"{c.kind} h = {fmt(c.h)}: delta is continuous at V_fill = {fmt(V1, 5)} (the branch "
             f"with a bed reaches h - delta = {fmt(c.h * (1 - FILL[-1]), 2)} there and the state "
             f"without bed has delta = h), S jumps from {fmt(Sb, 5)} to {fmt(Sn, 5)} "
             f"({fmt(100 * (Sn - Sb) / Sb, 3)} %)")
        if c.below is not None and c.lower < V1:
            s += (f"; both states exist for V from {fmt(c.lower)} to V_fill, and coming down in V "
                  f"the state without bed ends (lowest V: {_lower_text(c)}), where the one "
                  f"with a bed has delta = {fmt(c.below.delta)}: delta jumps there by "
                  f"{fmt(c.h - c.below.delta)} and S by {fmt(c.below.S - c.lowest.S, 3)}")
        elif math.isfinite(c.lower) and c.lower < V1:
            s += (f"; the state without bed exists below V_fill too (lowest V: {_lower_text(c)}; "
                  f"state with a bed there: {_no_bed_state_text(c)})")
        parts.append(s)
    return "Measured in this run: " + "; ".join(parts) + "."
