"""The claims of sections 2.3 and 3.3 of the paper, each checked by one function.

Every function takes what it needs explicitly (the results of the figure
sections) and returns a :class:`Claim`; :func:`all_claims` lists them in the
order of the table and :func:`section` writes the table.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from granflow import Annular, Planar

from .common import MARKS, NOT_CHECKED, NOT_REPRODUCED, PARTLY, REPRODUCED, Page, fmt, fmt_list, ok
from .curves import VSweep
from .diagnostics import bed_exponential_fit, concavity
from .planar import PlanarSweeps
from .profiles import Profile, Profiles
from .siavoshi import Case
from .variants import NEAR, PAPER_ONSET, V_RANGE, VariantRuns


@dataclass(frozen=True)
class Claim:
    """One row of the claims table: where the paper says it, what, the mark and its numbers."""

    section: str
    text: str
    mark: str
    numbers: str

    def __post_init__(self):
        if self.mark not in MARKS:
            raise ValueError(f"mark must be one of {MARKS}, got {self.mark!r}")

    def row(self) -> list[str]:
        return [self.section, self.text, self.mark, self.numbers]


def _monotone(x, sign: int) -> bool:
    """Whether x increases (sign 1) or decreases (sign -1) strictly."""
    return bool(np.all(sign * np.diff(np.asarray(x, dtype=float)) > 0))


# -- planar, section 2.3 ---------------------------------------------------------------------
def planar_threshold(sw: VSweep) -> Claim:
    Vf, df = sw.fast.lowest()
    return Claim("2.3 / Fig. 3", "For g = 0.05 the fast flow disappears when V < 0.25",
                 REPRODUCED if abs(Vf - 0.25) / 0.25 < 0.2 else PARTLY,
                 f"a threshold exists, but the lowest V with fast flow is {fmt(Vf)} (fold, delta = "
                 f"{fmt(df)}) and the delta = 0 state exists up to V = {fmt(sw.onset)}; paper 0.25 "
                 f"(factor {fmt(Vf / 0.25, 3)})")


def planar_delta_rises_with_V(sw: VSweep) -> Claim:
    f = sw.fast
    Vf, df = f.lowest()
    up = f.rises("V", df)
    return Claim("2.3 / Figs. 2, 3", "delta increases with V (h = 70, g = 0.05)",
                 REPRODUCED if up else PARTLY,
                 f"on the branch above the fold V rises monotonically with delta from V = {fmt(Vf)} "
                 f"(delta = {fmt(df)}) to V = {fmt(f.V[-1])} (delta = {fmt(f.delta[-1])})"
                 + ("" if up else "; not monotone"))


def _g_trend(sweeps: PlanarSweeps, kind: str, sign: int, text: str, section: str, tail) -> Claim:
    good = sweeps.converged_g()
    x = np.array([getattr(r, kind) for _, r in good])
    mono = _monotone(x, sign)
    return Claim(section, text, REPRODUCED if mono else PARTLY,
                 f"{'delta = ' if kind == 'delta' else 'S = '}{fmt(x[0])} at g = {fmt(good[0][0], 3)}"
                 f" {'down ' if sign < 0 else ''}to {fmt(x[-1])} at g = {fmt(good[-1][0], 3)}, "
                 f"{'monotone' if mono else 'not monotone'}" + tail(len(good)))


def planar_delta_falls_with_g(sweeps: PlanarSweeps) -> Claim:
    return _g_trend(sweeps, "delta", -1, "delta decreases with g (h = 70, V = 2)",
                    "2.3 / Figs. 2, 4", lambda n: f" over {n} points")


def planar_S_rises_with_g(sweeps: PlanarSweeps) -> Claim:
    return _g_trend(sweeps, "S", 1, "S always increases with g (h = 70, V = 2)", "2.3 / Fig. 6",
                    lambda n: "")


def planar_S_rises_with_V(sw: VSweep) -> Claim:
    f = sw.fast
    Vf, _ = f.lowest()
    k = f.S_minimum()
    above = np.diff(f.S[k:]) > 0
    mono = bool(np.all(above)) if above.size else False
    return Claim("2.3 / Fig. 5", "S always increases with V (h = 70, g = 0.05)",
                 PARTLY if mono else NOT_REPRODUCED,
                 f"S increases with V only above V = {fmt(f.V[k])} (minimum S = {fmt(f.S[k])} at "
                 f"delta = {fmt(f.delta[k])}; {'monotone' if mono else 'not monotone'}"
                 f" from there to V = {fmt(f.V[-1])}, S = {fmt(f.S[-1])}); on the upper branch "
                 f"between the fold (V = {fmt(Vf)}) and V = {fmt(f.V[k])} S decreases as V grows "
                 f"(along the branch S falls from {fmt(f.S[0])} at delta = {fmt(f.delta[0])} to the "
                 f"minimum); the delta = 0 state has S from {fmt(sw.S0[0])} (V = {fmt(sw.V0[0], 3)}) "
                 f"to {fmt(sw.S0[-1])} at its end, V = {fmt(sw.onset)}")


def _exponential_bed(section: str, text: str, profiles: list[Profile], lam: float, label) -> Claim:
    fits = [(p.case, bed_exponential_fit(p.bvp)) for p in profiles if ok(p.bvp)]
    return Claim(section, text, REPRODUCED if all(f["r2"] > 0.99 for _, f in fits) else PARTLY,
                 label(fits) + f" (2 lambda = {fmt(2 * lam)})")


def planar_exponential_bed(profiles: Profiles) -> Claim:
    return _exponential_bed(
        "2.3 / Fig. 2", "Exponential behaviour of (18) in the slow flow (semi-log plot)",
        profiles.planar, Planar().decay_length,
        lambda fits: "ln u linear in y for 1e-6 < u/u_E < 0.1: R^2 = "
        + ", ".join(fmt(f["r2"], 6) for _, f in fits)
        + "; decay length of u = " + ", ".join(fmt(f["length"]) for _, f in fits))


def siavoshi_no_fast_flow(cases: list[Case]) -> Claim:
    nofast = [c.h for c in cases if ok(c.bvp) and c.bvp.delta == 0]
    return Claim("2.3 / Fig. 7", "No fast flow at V = 0.0015, g = 0.24 (Siavoshi cases)",
                 REPRODUCED if len(nofast) == len(cases) else NOT_REPRODUCED,
                 f"delta = 0 for h = {fmt_list(nofast)}; the full solution equals (20) to "
                 f"max abs(u/u_E - (20)) = {fmt(max(c.dev_bvp for c in cases), 2)}")


def siavoshi_experiments() -> Claim:
    return Claim("2.3 / Fig. 7", "Good agreement with the experiments of Siavoshi et al.",
                 NOT_CHECKED, "the experimental points are not available to this project; only "
                 "the prediction (20) is drawn")


# -- annular, section 3.3 --------------------------------------------------------------------
def _case(c) -> str:
    return f"h={c['h']:g}, V={c['V']:g}"


def annular_slip(profiles: Profiles) -> Claim:
    slips = [(p.case, p.bvp.u_slip / p.bvp.scene.V) for p in profiles.annular if ok(p.bvp)]
    return Claim("3.3 / Fig. 9", "A slip velocity at the inner cylinder (y = h)",
                 REPRODUCED if all(s > 0.01 for _, s in slips) else PARTLY,
                 "u_B/V = " + ", ".join(f"{fmt(s, 3)} ({_case(c)})" for c, s in slips))


def annular_exponential_bed(profiles: Profiles) -> Claim:
    return _exponential_bed(
        "3.3 / Fig. 9", "Exponential behaviour in the slow flow", profiles.annular,
        Annular().decay_length,
        lambda fits: "fit of ln u in y for 1e-6 < u/u_E < 0.1: R^2 = "
        + ", ".join(f"{fmt(f['r2'], 6)} (h={c['h']:g})" for c, f in fits)
        + f"; decay lengths {', '.join(fmt(f['length']) for _, f in fits)}")


def annular_concavity(profiles: Profiles) -> Claim:
    conc = {p.key: concavity(p.bvp) for p in profiles.annular if ok(p.bvp)}
    c50 = conc.get((50.0, 2.5), dict(n_u=0, n_lnu=0, where_lnu=[]))

    def where(v):
        return fmt_list(v["where_lnu"], 3) or "none"

    others = "; ".join(f"h = {k[0]:g}, V = {k[1]:g}: {v['n_lnu']} at h - y = {where(v)}"
                       for k, v in conc.items() if k != (50.0, 2.5))
    return Claim("3.3 / Fig. 9", "A change of concavity of the velocity profile in the fast flow "
                 "at h = 50, V = 2.5", REPRODUCED if c50["n_lnu"] > 0 else NOT_REPRODUCED,
                 f"in the semi-log plot (ln u against y) the fast-flow profile of h = 50, V = 2.5 has "
                 f"{c50['n_lnu']} inflection point(s), at h - y = {where(c50)}; other cases: {others}"
                 f". In linear axes u is convex throughout the fast flow ({c50['n_u']} sign "
                 "changes of d2u/dy2)")


def annular_delta_grows_with_h_and_V(profiles: Profiles) -> Claim:
    d9 = {p.key: p.bvp.delta for p in profiles.annular if ok(p.bvp)}
    hs = sorted(h for h, V in d9 if V == 2.5)
    inc_h = _monotone([d9[(h, 2.5)] for h in hs], 1)
    inc_V = d9.get((50.0, 1.0), math.inf) < d9.get((50.0, 2.5), -math.inf)
    return Claim("3.3 / Fig. 9", "delta increases with h and with V",
                 REPRODUCED if inc_h and inc_V and len(hs) > 1
                 else (PARTLY if inc_V else NOT_REPRODUCED),
                 "delta = " + ", ".join(f"{fmt(v)} (h={h:g}, V={V:g})"
                                        for (h, V), v in sorted(d9.items())))


def annular_threshold(sw: VSweep) -> Claim:
    Vf, df = sw.fast.lowest()
    return Claim("3.3 / Fig. 10", "delta = 0 when V < 0.1 (h = 50)",
                 REPRODUCED if abs(Vf - 0.1) < 0.02 else PARTLY,
                 f"delta = 0 is indeed the only state below V = {fmt(Vf)} (fold of the fast branch at "
                 f"delta = {fmt(df)}; the delta = 0 state exists up to V = {fmt(sw.onset)}), so "
                 f"the threshold is {fmt(Vf / 0.1, 3)} times the paper's 0.1")


def _grid(sw: VSweep):
    """V, delta and S of the prescribed-V solves with fast flow, and where each peaks."""
    good = sw.fast_grid()
    V = np.array([v for v, _ in good])
    d = np.array([r.delta for _, r in good])
    S = np.array([r.S for _, r in good])
    return V, d, S, int(np.argmax(d)), int(np.argmax(S))


def _interior(k: int, n: int) -> bool:
    return 0 < k < n - 1


_NO_MAX = " (end of the range: no maximum)"


def annular_delta_maximum(sw: VSweep) -> Claim:
    V, d, _, kd, _ = _grid(sw)
    f = sw.fast
    _, df = f.lowest()
    interior = _interior(kd, len(d))
    mono = f.rises("V", df)
    return Claim("3.3 / Fig. 10", "delta has a maximum near V = 2.5, then decreases slightly and "
                 "saturates", REPRODUCED if interior and abs(V[kd] - 2.5) < 1.0 else NOT_REPRODUCED,
                 f"over V in [{fmt(V[0])}, {fmt(V[-1])}] the largest delta is {fmt(d[kd])} at V = "
                 f"{fmt(V[kd])}{'' if interior else _NO_MAX}; delta = {fmt(np.interp(2.5, V, d))} at "
                 f"V = 2.5, {fmt(np.interp(5.0, V, d))} at V = 5, {fmt(d[-1])} at V = {fmt(V[-1])}; "
                 f"the traced branch is {'monotone' if mono else 'not monotone'} in V above the fold "
                 f"(up to delta = {fmt(f.delta[-1])}, V = {fmt(f.V[-1])})")


def annular_S_maximum(sw: VSweep) -> Claim:
    V, _, S, _, ks = _grid(sw)
    interior = _interior(ks, len(S))
    return Claim("3.3 / Fig. 11", "S has a maximum (near V = 2.5), then decreases markedly",
                 REPRODUCED if interior and S[-1] < 0.9 * S[ks] else NOT_REPRODUCED,
                 f"largest S = {fmt(S[ks])} at V = {fmt(V[ks])}{'' if interior else _NO_MAX}; "
                 f"S = {fmt(np.interp(2.5, V, S))} at V = 2.5, {fmt(S[-1])} at V = {fmt(V[-1])}")


def stability_note(path: Path) -> str:
    """What the stability study found for the annular scene, if its results file is present."""
    try:
        e = json.loads(path.read_text())["scenes"]["annular"]
        pts, f, z = e["points"], e["fold"], e["zeros"]
    except (OSError, ValueError, KeyError, TypeError):
        return "stability verdicts: not yet available"
    low = [q for q in pts if q["segment"] == "lower"]
    parts = []
    for d in ("velocity", "stress"):
        g = [q[f"sharp_{d}"] for q in low if q[f"sharp_{d}"] is not None]
        fv = [abs(q[f"fv_{d}"] - q[f"sharp_{d}"]) / abs(q[f"sharp_{d}"]) for q in low
              if q[f"fv_{d}"] is not None and q[f"sharp_{d}"]]
        parts.append(f"{d}-driven {sum(x > 0 for x in g)} of {len(g)} unstable (rates "
                     f"{fmt(min(g), 3)} to {fmt(max(g), 3)}; the finite-volume rates within "
                     f"{fmt(100 * max(fv), 2)} %)" if g and fv else f"{d}-driven: no verdicts")
    hopf = z.get("sharp_velocity_hopf")
    smin = z.get("sharp_stress_S_min")
    up = [q for q in pts if q["segment"] == "upper" and q["sharp_velocity"] is not None
          and (hopf is None or q["delta"] > hopf["delta"])]
    n_stable = sum(q["sharp_velocity"] < 0 for q in up)
    return (f"the only states with delta falling as V grows are on the lower segment between "
            f"the fold (V = {fmt(f['V'], 7)}) and the onset, not the paper's falling branch; "
            f"from {path.name}, sharp-interface reference: its {len(low)} traced states are "
            + "; ".join(parts)
            + (f"; above the fold the leading rate is still positive ({fmt(f['growth_rate'], 3)} "
               f"at the fold) up to a Hopf point at V = {fmt(hopf['V'], 7)}" if hopf else "")
            + (f"; velocity-driven {n_stable} of the {len(up)} traced upper states above it "
               f"(V = {fmt(min(q['V'] for q in up), 5)} to {fmt(max(q['V'] for q in up), 3)}) "
               "are stable" if up else "")
            + (f"; stress-driven it is unstable up to the minimum of S at V = {fmt(smin['V'], 5)}"
               if smin else ""))


def annular_falling_branch(sw: VSweep, note: str) -> Claim:
    V, d, S, kd, ks = _grid(sw)
    dec_d = [V[i + 1] for i in range(len(V) - 1) if d[i + 1] < d[i]]
    dec_S = [V[i + 1] for i in range(len(V) - 1) if S[i + 1] < S[i]]
    interior_s = _interior(ks, len(S))
    txt = (f"delta decreases with V at V = {fmt_list(dec_d)}" if dec_d else
           f"delta increases with V at all {len(V)} prescribed-V points in [{fmt(V[0])}, "
           f"{fmt(V[-1])}]")
    txt += (f"; S decreases with V only up to V = {fmt(max(dec_S))}, below its minimum near the "
            f"onset, never after a maximum" if dec_S and not interior_s else
            "; S increases with V at every point" if not dec_S else
            f"; S decreases with V at V = {fmt_list(dec_S)}")
    if not dec_d and not _interior(kd, len(d)):
        txt += (": the falling branch of the paper does not exist with the default model, "
                "so its stability cannot be checked here")
    return Claim("3.3 / Figs. 10, 11", "The states on which delta and S decrease with V (after "
                 "their maximum) may be unstable", NOT_CHECKED, txt + "; " + note)


# -- the same claims under the variants -----------------------------------------------------
def _closest(outs, paper: float):
    """The outcome whose onset or lowest fast V is nearest the paper's threshold, and that V."""
    def dist(o):
        return min(abs(o.onset - paper), abs(o.threshold - paper))
    o = min(outs, key=dist)
    V = o.onset if abs(o.onset - paper) <= abs(o.threshold - paper) else o.threshold
    return o, V


def variants_thresholds(var: VariantRuns) -> Claim:
    near = {k: [o for o in var.of(k) if o.near_paper()] for k in ("planar", "annular")}
    parts = []
    for k in ("planar", "annular"):
        outs, p = var.of(k), PAPER_ONSET[k]
        o, V = _closest(outs, p)
        th = [x.threshold for x in outs]
        parts.append(f"{k}: thresholds {fmt(min(th))} to {fmt(max(th))} over {len(outs)} "
                     f"variants, closest to the paper's {p:g} the {o.variant.key} variant with "
                     f"{fmt(V)} ({fmt(V / p, 3)} times)")
    n = sum(bool(v) for v in near.values())
    traced = sum(o.fast is not None for o in var.outcomes)
    return Claim("2.3, 3.3 / Figs. 3, 10", "The thresholds V = 0.25 (planar) and 0.1 (annular), "
                 "under any variant of the model", REPRODUCED if n == 2 else
                 (PARTLY if n else NOT_REPRODUCED),
                 f"{'no' if not n else n} variant{'s' if n != 1 else ''} within "
                 f"{fmt(100 * NEAR)} %: " + "; ".join(parts)
                 + f" (threshold: the lowest V with fast flow where traced, {traced} of "
                   f"{len(var.outcomes)} rows, else the onset)")


def variants_annular_maximum(var: VariantRuns) -> Claim:
    outs = [o for o in var.of("annular") if o.fast is not None]
    if not outs:
        return Claim("3.3 / Figs. 10, 11", "A maximum of delta and S near V = 2.5, under any "
                     "variant of the model", NOT_CHECKED, "no annular variant was traced "
                     "(0 rows)")
    found = [(o, w, o.maximum(w)) for o in outs for w in ("delta", "S") if o.maximum(w).interior]
    near = [x for x in found if abs(x[2].V - 2.5) < 1.0]
    dmax = [(o, o.maximum("delta")) for o in outs]
    lo, hi = min(dmax, key=lambda x: x[1].value), max(dmax, key=lambda x: x[1].value)
    txt = (", ".join(f"{o.variant.key}: {w} {m.text()}" for o, w, m in found) if found else
           f"none of the {len(outs)} traced variants has an interior maximum of delta or S over "
           f"V in [{V_RANGE[0]:g}, {V_RANGE[1]:g}]")
    return Claim("3.3 / Figs. 10, 11", "A maximum of delta and S near V = 2.5, under any variant "
                 "of the model", REPRODUCED if near else (PARTLY if found else NOT_REPRODUCED),
                 txt + f"; the largest delta ranges from {fmt(lo[1].value)} ({lo[0].variant.key}, "
                 f"V = {fmt(lo[1].V)}) to {fmt(hi[1].value)} ({hi[0].variant.key}, V = "
                 f"{fmt(hi[1].V)})")


def all_claims(profiles: Profiles, planar: PlanarSweeps, siavoshi: list[Case], annular: VSweep,
               note: str, variants: VariantRuns | None = None) -> list[Claim]:
    """Every claim, in the order of the table (the last two under the variants, when given)."""
    if variants is None:
        last = [Claim("2.3, 3.3", "The thresholds and the annular maximum under the variants",
                      NOT_CHECKED, "0 variants: the variants section failed")]
    else:
        last = [variants_thresholds(variants), variants_annular_maximum(variants)]
    return [planar_threshold(planar.V), planar_delta_rises_with_V(planar.V),
            planar_delta_falls_with_g(planar), planar_S_rises_with_V(planar.V),
            planar_S_rises_with_g(planar), planar_exponential_bed(profiles),
            siavoshi_no_fast_flow(siavoshi), siavoshi_experiments(),
            annular_slip(profiles), annular_exponential_bed(profiles), annular_concavity(profiles),
            annular_delta_grows_with_h_and_V(profiles), annular_threshold(annular),
            annular_delta_maximum(annular), annular_S_maximum(annular),
            annular_falling_branch(annular, note)] + last


def section(page: Page, claims: list[Claim]) -> None:
    page.add("## Claims of sections 2.3 and 3.3\n")
    page.add("Each claim is checked with the default model (printed equations, B = pi/(12 sqrt 2)) "
             "by the BVP, with numbers from this run; the last two rows check the thresholds and "
             "the annular maximum under every variant of the variants section. Marks: reproduced "
             "/ partly / not reproduced / not checkable.\n")
    page.table(["section / figure", "claim of the paper", "mark", "numbers behind the mark"],
               [c.row() for c in claims])
    counts = {m: sum(c.mark == m for c in claims) for m in MARKS}
    page.add("Summary: " + ", ".join(f"{n} {m}" for m, n in counts.items()) + ".\n")
