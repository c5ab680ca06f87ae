"""Figs. 2 and 9: velocity profiles of the planar and annular cases, BVP and transient."""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib.pyplot as plt

import granflow
from granflow import Annular, Planar

from .common import Page, Progress, Rows, TransientRuns, fmt, ok
from .diagnostics import profile_difference, sampled

#: Cases of the profile figures (paper captions of Figs. 2 and 9).
FIG2_CASES = [dict(V=2.0, g=0.05, ls="-"), dict(V=2.0, g=0.5, ls="--"), dict(V=1.0, g=0.05, ls="-.")]
FIG9_CASES = [dict(h=50.0, V=2.5, ls="-"), dict(h=100.0, V=2.5, ls="--"),
              dict(h=200.0, V=2.5, ls="-."), dict(h=50.0, V=1.0, ls=":")]

_TABLE = ["case", "method", "delta", "S", "u_B/V", "seconds", "vs BVP"]


@dataclass
class Profile:
    """One case of a profile figure: its parameters, the BVP and the transient result."""

    case: dict
    bvp: object
    transient: object

    @property
    def key(self) -> tuple[float, float]:
        """(h, V) of an annular case."""
        return self.case["h"], self.case["V"]


@dataclass
class Profiles:
    """What the profile section computed (read by the claims)."""

    planar: list[Profile]
    annular: list[Profile]


def compute(quick: bool, transient: TransientRuns) -> Profiles:
    """Solve every case of Figs. 2 and 9 (in quick mode the annular h = 50 cases only)."""
    cases9 = FIG9_CASES if not quick else FIG9_CASES[:1] + FIG9_CASES[3:]
    prog = Progress(len(FIG2_CASES) + len(cases9), "profiles (Figs. 2, 9)")
    out = Profiles([], [])
    for cases, make, into in ((FIG2_CASES, lambda c: Planar(h=70.0, V=c["V"], g=c["g"]), out.planar),
                              (cases9, lambda c: Annular(h=c["h"], V=c["V"]), out.annular)):
        for k, c in enumerate(cases):
            sc = make(c)
            into.append(Profile(c, granflow.solve(sc), transient(sc, in_quick=k == 0)))
            prog.step()
    prog.done()
    return out


def table_rows(p: Profile, label: str):
    """The BVP row of a case and, when it was run, the transient row against it."""
    rb, rt = p.bvp, p.transient
    if ok(rb):
        rows = [[label, "bvp", fmt(rb.delta), fmt(rb.S), fmt(rb.u_slip / rb.scene.V),
                 fmt(rb.seconds, 2), ""]]
    else:
        rows = [[label, "bvp", "failed", "", "", "", rb.message]]
    if rt is not None:
        if ok(rt) and ok(rb):
            du, _ = profile_difference(rt, rb)
            rows.append([label, "transient", fmt(rt.delta), fmt(rt.S), fmt(rt.u_slip / rt.scene.V),
                         fmt(rt.seconds, 2),
                         f"d delta = {fmt(rt.delta - rb.delta, 2)}, dS/S = "
                         f"{fmt((rt.S - rb.S) / rb.S, 2)}, max du/V = {fmt(du, 2)}"])
        else:
            rows.append([label, "transient", "failed", "", "", fmt(rt.seconds, 2), rt.message])
    return rows[0] if len(rows) == 1 else Rows(rows)


def _figure(page: Page, profiles, *, label, scaled, dist_max, n_symbols, wall, ylabel, xlim, ylim,
            title, name, caption, delta_lines):
    """One semi-log profile figure (BVP lines, transient symbols) and its table."""
    fig, ax = plt.subplots(figsize=(6, 4.2))
    rows = []
    for i, p in enumerate(profiles):
        rb, rt, c = p.bvp, p.transient, p.case
        if ok(rb):
            scale = rb.scene.V if scaled else 1.0
            ax.semilogy(rb.scene.h - rb.y, rb.u / scale, "k" + c["ls"], label=label(c, True))
            if delta_lines:
                ax.axvline(rb.delta, color="0.7", lw=0.6, ls=c["ls"])
        if ok(rt):
            ax.semilogy(*sampled(rt, dist_max, n_symbols, rt.scene.V if scaled else 1.0), "o", ms=3,
                        mfc="none", color="C0", label="transient (symbols)" if i == 0 else None)
        rows.append(table_rows(p, label(c, False)))
    ax.set_xlabel(f"distance from the {wall}, $h-y$")
    ax.set_ylabel(ylabel)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.legend(fontsize=8)
    ax.set_title(title)
    page.save(fig, name, caption)
    page.table(_TABLE, rows)


def section(page: Page, quick: bool, transient: TransientRuns) -> Profiles:
    """Figs. 2 and 9 with their tables; returns the solutions."""
    out = compute(quick, transient)
    page.add("## Fig. 2 — planar velocity profiles\n")
    _figure(page, out.planar,
            label=lambda c, tex: (f"$V={c['V']:g}$, $g={c['g']:g}$" if tex
                                  else f"V={c['V']:g}, g={c['g']:g}"),
            scaled=False, dist_max=70.0, n_symbols=36, wall="moving plane", ylabel=r"$u$",
            xlim=(0, 70), ylim=(1e-8, 3), title=r"Fig. 2: planar, $h=70$",
            name="fig2_planar_profiles.png",
            caption="Fig. 2: u against the distance from the moving plane, h = 70 "
                    "(grey lines: delta)", delta_lines=True)
    page.add("## Fig. 9 — annular velocity profiles\n")
    _figure(page, out.annular,
            label=lambda c, tex: (f"$h={c['h']:g}$, $V={c['V']:g}$ (BVP)" if tex
                                  else f"h={c['h']:g}, V={c['V']:g}"),
            scaled=True, dist_max=50.0, n_symbols=26, wall="inner cylinder", ylabel=r"$u/V$",
            xlim=(0, 60), ylim=(1e-6, 1.2), title="Fig. 9: annular",
            name="fig9_annular_profiles.png",
            caption="Fig. 9: u/V against the distance from the inner cylinder", delta_lines=False)
    return out
