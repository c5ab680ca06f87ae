"""The transcription choices and the model variants: what each changes in the paper's cases.

Every variant is computed live: the BVP at the paper's cases, the onset of the
state without fast flow, the fast branch traced by ``granflow.branch`` over V in
[V_LOW, 10] (threshold, largest delta and S, whether either has an interior
maximum), and the finite-volume transient solver wherever it accepts the variant
(``check_layout``), at the paper's cases and, for the variants drawn on the
delta(V) and S(V) figures, at a few V along the branch.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

import granflow
from granflow import (
    ANNULAR_PAPER,
    B_RICHMAN_PRINTED,
    PLANAR_PAPER,
    Annular,
    ModelOptions,
    Planar,
    onset_velocity,
)
from granflow.physics.bed import planar_scaled_bed_profile
from granflow.scenes.boundaries import check_layout

from . import closures
from .common import Page, Progress, TransientRuns, fmt, ok
from .curves import V_LOW, FastBranch, trace
from .diagnostics import bed_exponential_fit
from .siavoshi import SIAVOSHI


@dataclass(frozen=True)
class Variant:
    """A named choice: its label, the material changes and the model options it sets."""

    key: str            # short label (figures, claims)
    name: str           # the table's text
    material: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)
    drawn: bool = False  # overlaid on the delta(V), S(V) figures (the model variants of issue 12)


#: Every variant, the printed equations first: the transcription choices of the
#: reading notes, then the model variants of the physics the paper simplified.
VARIANTS = [
    Variant("printed", "default (printed equations, B = pi/(12 sqrt 2))"),
    Variant("B printed", "B = 12 pi / sqrt 2 (as printed)", dict(B=B_RICHMAN_PRINTED)),
    Variant("L floor", "L of Eq. (7) floored at 1 below nu = 0.49", {},
            dict(correlation_length="floor")),
    Variant("interface L bed", "interface L from Eq. (16) (bed)", {}, dict(interface_L="bed")),
    Variant("bed flux continuous", "bed flux continuous with (5)", {}, dict(bed_flux="continuous")),
    Variant("curvilinear", "shear rate u' + u/r (curvilinear)", {},
            dict(shear_rate="curvilinear"), True),
    Variant("centrifugal", "pressure dp/dy = -nu u^2/r (centrifugal)", {},
            dict(pressure="centrifugal"), True),
    Variant("curvilinear + centrifugal", "curvilinear shear rate and centrifugal pressure", {},
            dict(shear_rate="curvilinear", pressure="centrifugal"), True),
    Variant("kinetic bed", "bed with the conductivity (5) and dissipation (6) (kinetic)", {},
            dict(bed_energy="kinetic"), True),
    Variant("2J", "prefactor 2J in Eq. (7)", {}, dict(correlation_prefactor="2J"), True),
    # the closure sets of the literature: the material's g0, and eps from the friction mu
    Variant("g0 Carnahan-Starling", "g0 = (2 - nu)/(2 (1 - nu)^3), Carnahan & Starling 1969 "
            "(jammed at nu_c)", dict(g0="carnahan-starling")),
    Variant("g0 Torquato", "g0 of Torquato 1995 (Carnahan-Starling below 0.49, "
            "C/(nu_c - nu) above)", dict(g0="torquato")),
    Variant("g0 Chialvo-Sundaresan", "g0 = CS + 0.58 nu^2/(nu_c - nu)^(3/2), Chialvo & "
            "Sundaresan 2013", dict(g0="chialvo-sundaresan")),
    Variant("eps from mu", "eps = e - (3/2) mu exp(-3 mu) with mu = 0.5, Chialvo & Sundaresan "
            "2013", dict(mu=0.5, eps_rule="chialvo-sundaresan")),
]
#: The keys of the closure-set rows (the material's g0 and eps_rule), for the table of sources.
CLOSURE_KEYS = ("g0 Carnahan-Starling", "g0 Torquato", "g0 Chialvo-Sundaresan", "eps from mu")
#: The paper's thresholds of the fast flow.
PAPER_ONSET = dict(planar=0.25, annular=0.1)
#: The V range over which the largest delta and S are sought (the paper's Figs. 10-11
#: reach V = 10); the trace starts at V_LOW, below every variant's onset and fold.
V_RANGE = (0.3, 10.0)
#: Smallest delta and largest arclength step of the traces.
DELTA_START, MAX_STEP = 1e-3, 0.5
#: In quick mode (the test subset) only these (variant, scene) pairs are traced.
QUICK_TRACED = {("2J", "annular")}
#: V of the transient solves along the drawn variants' branches (full mode).
V_TRANSIENT = dict(planar=(0.5, 1.0, 2.0, 4.0, 6.0), annular=(0.5, 1.0, 2.5, 5.0, 10.0))
#: Colours of the overlaid variants (C0 is the transient default, C3 the paper's mark).
COLOURS = ("C1", "C2", "C4", "C5", "C6", "C8", "C9")
#: A variant within this fraction of the paper's threshold counts as reproducing it.
NEAR = 0.2


def scene_of(kind: str, v: Variant):
    """The paper's case of a scene under a variant (h = 70, V = 2, g = 0.05; h = 50, V = 2.5)."""
    base = PLANAR_PAPER if kind == "planar" else ANNULAR_PAPER
    mat = base.replace(**v.material) if v.material else base
    opts = ModelOptions(**v.options)
    return (Planar(h=70.0, V=2.0, g=0.05, material=mat, options=opts) if kind == "planar"
            else Annular(h=50.0, V=2.5, material=mat, options=opts))


def refusal(scene, method: str = "transient") -> str | None:
    """Why ``method`` refuses the scene (its ValueError), or None when it solves it."""
    try:
        check_layout(scene, method)
    except ValueError as exc:
        return str(exc)
    return None


@dataclass
class Extremum:
    """The largest delta (or S) on the fast branch over V_RANGE, and whether it is interior."""

    value: float
    V: float
    interior: bool          # a refined maximum of the branch inside the range
    where: str = ""         # otherwise: which end of the traced branch holds it

    def text(self) -> str:
        if not math.isfinite(self.value):
            return "not traced"
        return (f"{fmt(self.value)} at V = {fmt(self.V)}"
                + (" (interior maximum)" if self.interior else f" ({self.where})"))


@dataclass
class Outcome:
    """The numbers of one variant in one scene."""

    variant: Variant
    kind: str
    bvp: object                         # the BVP state at the paper's case
    refused: str | None                 # why the transient solver refuses it (None: it solves it)
    transient: object                   # its transient state at the paper's case (None: not run)
    onset: float                        # largest V of the delta = 0 state
    fast: FastBranch | None             # the traced fast branch (None: not traced)
    along: list = field(default_factory=list)   # (V, transient state, BVP state) on the branch
    seconds: float = 0.0

    @property
    def methods(self) -> str:
        return "bvp" if self.refused else "bvp, transient"

    @property
    def lowest(self) -> tuple[float, float]:
        """(V, delta) of the smallest V with fast flow (the fold), NaN when not traced."""
        return self.fast.lowest() if self.fast is not None else (math.nan, math.nan)

    @property
    def threshold(self) -> float:
        """The lowest V with fast flow where traced, else the onset: what the paper calls
        the threshold."""
        V = self.lowest[0]
        return V if math.isfinite(V) else self.onset

    def near_paper(self) -> bool:
        p = PAPER_ONSET[self.kind]
        return min(abs(self.onset - p), abs(self.threshold - p)) < NEAR * p

    def maximum(self, what: str) -> Extremum:
        """The largest delta or S of the fast branch for V in V_RANGE."""
        if self.fast is None or not len(self.fast):
            return Extremum(math.nan, math.nan, False)
        f = self.fast
        m = (f.V >= V_RANGE[0]) & (f.V <= V_RANGE[1])
        x, V = getattr(f, what)[m], f.V[m]
        k = int(np.argmax(x))
        inside = [t for t in f.traced.folds if t.kind == f"{what}_max" and t.branch == 1
                  and V_RANGE[0] <= t.V <= V_RANGE[1]]
        where = ("the largest V traced" if k == len(x) - 1 else
                 "the branch's end at delta -> 0, the onset" if k == 0 else
                 "a traced point, no refined maximum")
        return Extremum(float(x[k]), float(V[k]), bool(inside), where)

    @property
    def bed_decay(self) -> dict:
        """The fitted decay length of u in the bed and the scale it should have (2 lambda for
        the printed bed, whose T decays over lambda; l for the kinetic one, whose T^1/2 does)."""
        fit = bed_exponential_fit(self.bvp) if ok(self.bvp) else dict(length=math.nan, r2=math.nan)
        sc = self.bvp.scene
        scale = sc.bed.l if sc.options.bed_energy == "kinetic" else 2 * sc.decay_length
        return dict(fit, scale=scale)


def _traced(v: Variant, kind: str, quick: bool) -> bool:
    return not quick or (v.key, kind) in QUICK_TRACED


def evaluate(v: Variant, kind: str, quick: bool, transient: TransientRuns) -> Outcome:
    t = time.perf_counter()
    sc = scene_of(kind, v)
    r = granflow.solve_bvp(sc)
    why = refusal(sc)
    tr = transient(sc) if why is None else None
    fast = (trace(sc, V_RANGE[1], quick=quick, delta_min=DELTA_START, max_step=MAX_STEP, probe=0)
            if _traced(v, kind, quick) else None)
    out = Outcome(v, kind, r, why, tr, onset_velocity(sc), fast)
    if v.drawn and why is None and fast is not None:
        for V in V_TRANSIENT[kind]:
            x = transient(sc.with_V(V))
            if x is not None:
                out.along.append((V, x, granflow.solve_bvp(sc.with_V(V))))
    out.seconds = time.perf_counter() - t
    return out


#: Relative difference below which a variant's state is the printed model's (the BVP's
#: delta and S are accurate to about 1e-9 at its default tolerance).
SAME = 1e-7


def identical(v: Outcome, b: Outcome) -> bool:
    """Whether a variant gives the printed model's state at the paper's case (e.g. a curvature
    option in a planar gap)."""
    return (ok(v.bvp) and ok(b.bvp) and abs(v.bvp.delta - b.bvp.delta) <= SAME * b.bvp.delta
            and abs(v.bvp.S - b.bvp.S) <= SAME * b.bvp.S)


def same_branch(v: Outcome, b: Outcome) -> bool:
    """Whether a variant's traced branch is the printed model's (the paper's case alone when
    either is not traced)."""
    if v.fast is None or b.fast is None:
        return identical(v, b)
    f, g = v.fast, b.fast
    return (len(f) == len(g) and np.allclose(f.V, g.V, rtol=SAME, atol=0)
            and np.allclose(f.delta, g.delta, rtol=SAME, atol=0)
            and np.allclose(f.S, g.S, rtol=SAME, atol=0))


@dataclass
class VariantRuns:
    """Every outcome, in the order of :data:`VARIANTS`, both scenes."""

    outcomes: list[Outcome]
    quick: bool

    def of(self, kind: str, drawn: bool | None = None) -> list[Outcome]:
        return [o for o in self.outcomes if o.kind == kind
                and (drawn is None or o.variant.drawn == drawn)]

    def base(self, kind: str) -> Outcome:
        return next(o for o in self.outcomes if o.kind == kind and o.variant is VARIANTS[0])

    def overlaid(self, kind: str) -> list[Outcome]:
        """The traced outcomes of the variants drawn on a scene's delta(V), S(V) figures,
        those identical to the printed model left out (a curvature option in a planar gap)."""
        return [o for o in self.of(kind, drawn=True) if o.fast is not None and len(o.fast)
                and not same_branch(o, self.base(kind))]


def compute(quick: bool, transient: TransientRuns) -> VariantRuns:
    prog = Progress(2 * len(VARIANTS), "variants")
    out = []
    for v in VARIANTS:
        for kind in ("planar", "annular"):
            out.append(evaluate(v, kind, quick, transient))
            prog.step()
    prog.done()
    return VariantRuns(out, quick)


# -- the figures of delta(V) and S(V) -----------------------------------------------------
def overlay(outcomes, V_max: float):
    """``overlay(ax, kind)`` for :func:`curves.figures`: each variant's traced branch in its
    colour, its transient points (open squares) where the transient solver accepts it."""
    def draw(ax, kind):
        for o, colour in zip(outcomes, COLOURS):
            f = o.fast
            m = f.V <= 1.05 * V_max
            ax.plot(f.V[m], getattr(f, kind)[m], "-", lw=1.0, color=colour,
                    label=f"BVP, {o.variant.key}")
            pts = [(V, t) for V, t, _ in o.along if ok(t)]
            if pts:
                ax.plot([V for V, _ in pts], [getattr(t, kind) for _, t in pts], "s", ms=4,
                        mfc="none", color=colour)
    return draw


def variants_text(outcomes, variants, kind: str) -> str:
    """The sentence on the overlaid variants of a scene."""
    if variants is None:
        return "The model variants are not drawn: their section failed."
    if not outcomes:
        return "No model variant was traced in this run (quick mode traces only some)."
    tr = [o.variant.key for o in outcomes if not o.refused]
    others = [o.variant.key for o in variants.of(kind, drawn=True) if o not in outcomes]
    return ("Coloured lines: the model variants "
            + ", ".join(o.variant.key for o in outcomes)
            + ", each traced by `granflow.branch` like the default; open squares in a "
              "variant's colour: its transient solves, for the variants the transient solver "
              "accepts (" + (", ".join(tr) if tr else "none in this run") + ")."
            + (f" Not drawn: {', '.join(others)} (identical to the printed model here, or not "
               "traced in this run)." if others else "")
            + " Their numbers are in the variants section.")


# -- the page -------------------------------------------------------------------------------
def _num(x, bad="failed") -> str:
    return fmt(x) if x is not None and math.isfinite(x) else bad


def _transient_cells(o: Outcome, quick: bool) -> list[str]:
    if o.refused:
        return ["refused", "", ""]
    t = o.transient
    if t is None:
        return ["not run (quick mode)" if quick else "raised (see the build's log)", "", ""]
    if not ok(t):
        return ["failed", "", t.message]
    if not ok(o.bvp):
        return [fmt(t.delta), fmt(t.S), ""]
    return [fmt(t.delta), fmt(t.S), agreement(t, o.bvp)]


def agreement(t, b) -> str:
    """The difference of a transient state from the BVP's against the benchmark's tolerances
    (delta within max(1e-3 delta, 0.01), S within 1e-3)."""
    dd, dS = t.delta - b.delta, t.S - b.S
    good = abs(dd) <= max(1e-3 * b.delta, 0.01) and abs(dS) <= 1e-3
    return f"d delta = {fmt(dd, 2)}, dS = {fmt(dS, 2)} ({'within' if good else 'outside'})"


def _case_row(o: Outcome, quick: bool) -> list[str]:
    r, d = o.bvp, o.bed_decay
    good = ok(r)
    return [o.variant.name, o.kind, o.methods, _num(r.delta if good else None),
            _num(r.S if good else None, ""), _num(r.u_slip / r.scene.V if good else None, ""),
            _num(float(np.min(r.nu)) if good else None, ""),
            f"{fmt(d['length'], 3)} ({fmt(d['scale'], 3)})"] + _transient_cells(o, quick)


def _threshold_row(o: Outcome) -> list[str]:
    p = PAPER_ONSET[o.kind]
    Vl, dl = o.lowest
    low = (f"{fmt(Vl)} (delta = {fmt(dl, 3)})" if math.isfinite(Vl) else "not traced")
    return [o.variant.name, o.kind, fmt(o.onset), low, f"{fmt(o.threshold / p, 3)}",
            o.maximum("delta").text(), o.maximum("S").text(), fmt(o.seconds, 2)]


def _change(v: Outcome, b: Outcome) -> str:
    if not (ok(v.bvp) and ok(b.bvp)):
        return f"- {v.variant.name}, {v.kind}: the BVP failed ({v.bvp.message})"
    d0, d1, S0, S1 = b.bvp.delta, v.bvp.delta, b.bvp.S, v.bvp.S
    return (f"- {v.variant.name}, {v.kind}: delta {fmt(d0)} -> {fmt(d1)} "
            f"({fmt(100 * (d1 - d0) / d0, 3)} %), S {fmt(S0)} -> {fmt(S1)} "
            f"({fmt(100 * (S1 - S0) / S0, 3)} %), u_B/V {fmt(b.bvp.u_slip / b.bvp.scene.V, 3)} -> "
            f"{fmt(v.bvp.u_slip / v.bvp.scene.V, 3)}, onset V {fmt(b.onset)} -> {fmt(v.onset)}"
            + (f", lowest fast V {fmt(b.lowest[0])} -> {fmt(v.lowest[0])}"
               if v.fast is not None and b.fast is not None else ""))


def _kinetic_fig7(page: Page) -> None:
    """What the kinetic bed changes in the comparison of Fig. 7 (V = 0.0015, g = 0.24)."""
    rows = []
    for h in SIAVOSHI["hs"]:
        cells = [fmt(h)]
        for energy in ("paper", "kinetic"):
            r = granflow.solve_bvp(Planar(h=h, V=SIAVOSHI["V"], g=SIAVOSHI["g"],
                                          options=ModelOptions(bed_energy=energy)))
            cells += ([fmt(r.delta), fmt(float(np.interp(0.5 * h, r.y, r.u) / r.u[-1]))]
                      if ok(r) else ["failed", ""])
        lam = Planar().decay_length
        cells.append(fmt(float(planar_scaled_bed_profile(0.5 * h, 0.0, h, SIAVOSHI["g"], lam))))
        rows.append(cells)
    page.add("The comparison of Fig. 7 under the kinetic bed (BVP, V = 0.0015, g = 0.24, no "
             "fast flow in either): u/u_E at mid-gap.\n")
    page.table(["h", "printed bed: delta", "printed bed: u/u_E at h/2", "kinetic bed: delta",
                "kinetic bed: u/u_E at h/2", "Eq. (20) at h/2"], rows)


def summary(runs: VariantRuns) -> tuple[list[str], list[str]]:
    """The variants near the paper's threshold and those with an interior maximum (annular)."""
    near = [f"{o.variant.key} ({o.kind})" for o in runs.outcomes if o.near_paper()]
    maxima = [f"{o.variant.key} ({w})" for o in runs.of("annular") for w in ("delta", "S")
              if o.maximum(w).interior]
    return near, maxima


def _along_table(page: Page, runs: VariantRuns) -> None:
    """The transient solves along the drawn variants' branches against the BVP at the same V."""
    rows = [[o.variant.key, o.kind, fmt(V), fmt(t.delta) if ok(t) else "failed",
             fmt(t.S) if ok(t) else "", fmt(b.delta) if ok(b) else "failed",
             fmt(b.S) if ok(b) else "", agreement(t, b) if ok(t) and ok(b) else ""]
            for o in runs.outcomes for V, t, b in o.along]
    if not rows:
        return
    n_in = sum("(within)" in r[-1] for r in rows)
    page.add(f"Transient solves (from rest) along the branches of the drawn variants that the "
             f"transient solver accepts, against the BVP at the same V (its own initial guess): "
             f"{n_in} of {len(rows)} within the benchmark's tolerances.\n")
    page.table(["variant", "scene", "V", "transient delta", "transient S", "BVP delta", "BVP S",
                "transient vs BVP"], rows)


def section(page: Page, quick: bool, transient: TransientRuns) -> VariantRuns:
    """The variants tables, the change of each against the default, and which come near the
    paper; returns the outcomes (the delta(V), S(V) figures and the claims read them)."""
    runs = compute(quick, transient)
    page.add("## Transcription choices and model variants: what each changes\n")
    page.add("Every variant is a named option (`granflow.ModelOptions`, or a `Material` field); "
             "the first five rows are the transcription choices of the reading notes, the next "
             "five the model variants of the physics the paper simplified (issue 12), the last "
             "four the closure sets of the literature: the radial distribution function g0 "
             "(`Material(g0=...)`) and eps from the friction coefficient "
             "(`Material.from_friction`, here with the paper's mu = 0.5). Computed "
             "in this run for the paper's cases (planar h = 70, V = 2, g = 0.05; annular h = 50, "
             "V = 2.5). 'methods' names the methods that solve the variant (the finite-volume "
             "transient solver is asked through `check_layout`; where it accepts a variant its "
             "state at the paper's case is shown, with its difference from the BVP against the "
             "transient benchmark's tolerances, delta within max(1e-3 delta, 0.01) and S within "
             "1e-3). 'min nu' is the smallest volume fraction anywhere (where it stays above 0.49 "
             "the floor of L cannot act); 'u decay length' the decay length of u in the bed, "
             "fitted to ln u where 1e-6 < u/u_E < 0.1, with in brackets the scale of the bed's "
             "temperature law: 2 lambda for the printed bed (T decays over lambda), l for the "
             "kinetic bed (T^1/2 decays over l, l^2 = 2ML/(3(1 - eps^2))).\n")
    page.table(["variant", "scene", "methods", "delta", "S", "u_B/V", "min nu",
                "u decay length (scale)", "transient delta", "transient S", "transient vs BVP"],
               [_case_row(o, runs.quick) for o in runs.outcomes])
    traced = sum(o.fast is not None for o in runs.outcomes)
    page.add(f"Thresholds and maxima. 'onset V' is the largest V of the delta = 0 state; 'lowest "
             f"fast V' the smallest V on the fast-flow branch traced by `granflow.branch` from "
             f"delta = {DELTA_START:g}, for V from {V_LOW:g} to {V_RANGE[1]:g}: its fold, refined "
             f"by the tracer, where the branch turns back; 'lowest / paper' the threshold (the "
             f"lowest fast V, or the onset where not traced) over the paper's 0.25 (planar) or "
             f"0.1 (annular). The largest delta and S are over the traced branch for V in "
             f"[{V_RANGE[0]:g}, {V_RANGE[1]:g}]; 'interior maximum' means that `granflow.branch` "
             f"found and refined a maximum of delta (or S) in V inside the range, the paper "
             f"reporting one near V = 2.5 (annular); otherwise the largest value lies at an end "
             f"of the traced branch (its largest V, or delta -> 0 at the onset). 'seconds' is "
             f"the wall time of the variant's row (BVP, trace and transient solves). {traced} of "
             f"{len(runs.outcomes)} rows traced"
             + (" (quick mode: the others are not)" if traced < len(runs.outcomes) else "")
             + ".\n")
    page.table(["variant", "scene", "onset V", "lowest fast V", "lowest / paper",
                "largest delta, V in [0.3, 10]", "largest S, V in [0.3, 10]", "seconds"],
               [_threshold_row(o) for o in runs.outcomes])
    same = [f"{o.variant.key} ({o.kind}"
            + (", and along the whole traced branch)" if o.fast is not None and same_branch(
                o, runs.base(o.kind)) else ")")
            for o in runs.outcomes
            if o.variant is not VARIANTS[0] and identical(o, runs.base(o.kind))]
    lines = [_change(o, runs.base(o.kind)) for o in runs.outcomes if o.variant is not VARIANTS[0]]
    page.add("Change of each variant against the default:\n\n" + "\n".join(lines) + "\n")
    if same:
        page.add(f"Identical to the printed model at the paper's case (delta and S within "
                 f"{SAME:g} relative): " + ", ".join(same) + ".\n")
    near, maxima = summary(runs)
    page.add(f"Variants whose onset or lowest fast V lies within {100 * NEAR:g} % of the paper's "
             "threshold: " + (", ".join(near) if near else "none") + ". Variants with an interior "
             f"maximum of delta(V) or S(V) (annular, V in [{V_RANGE[0]:g}, {V_RANGE[1]:g}]): "
             + (", ".join(maxima) if maxima else "none") + ".\n")
    _along_table(page, runs)
    _closure_sources(page, runs)
    closures.tables(page)
    _kinetic_fig7(page)
    return runs


def _closure_sources(page: Page, runs: VariantRuns) -> None:
    """The closure-set rows: each one's source, and the eps it gives in each scene."""
    rows = []
    for o in runs.outcomes:
        if o.variant.key not in CLOSURE_KEYS:
            continue
        m = o.bvp.scene.material
        src = m.citations()
        rows.append([o.variant.key, o.kind, fmt(m.eps, 4),
                     src["g0"] if "g0" in o.variant.material else src["eps"]])
    if rows:
        page.add("The closure-set rows and their sources (the formula as the source writes it). "
                 "Under the Carnahan-Starling g0, finite at nu_c, a cold bed is jammed at nu_c "
                 "(see the guide's page on closures); the bed's T and u, Eqs. (14)-(20), do not "
                 "involve g0.\n")
        page.table(["variant", "scene", "eps", "source"], rows)
