"""The time-dependent frames: which stability verdicts hold in every frame.

Reads ``frames_study.json`` (written by validation/frames_study.py) from the
results directory; a missing file gets a line saying so.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt

from .common import Page, fmt, written

__all__ = ["section", "FILE"]

#: The results file of this section.
FILE = "frames_study.json"
_SEGMENTS = ("bed", "lower", "sliver", "upper")
_STYLES = ("-", "--", "-.", ":")


def section(page: Page, results: Path) -> Path | None:
    """The frames study, if its results file is there; returns the file rendered."""
    page.add("## Time-dependent frames\n")
    p = Path(results) / FILE
    if not p.exists():
        page.add(f"Not yet available: `validation/results/{FILE}` not found (run "
                 "`python validation/frames_study.py`).\n")
        return None
    data = page.read_json(p)
    if data is None:
        return None
    frames = list(data["frames"])
    page.add(f"From `validation/results/{FILE}` (written {written(p)}; {fmt(data.get('seconds'), 3)} s). "
             "The paper writes steady equations only; a time-dependent frame is a choice "
             "(`ModelOptions(frame=..., bed_response=...)`, docs/guide/time-dependent-frames.md) "
             "that changes growth rates and never a steady state. Frames compared: "
             + "; ".join(f"*{k}* ({', '.join(f'{a}={b}' for a, b in v.items()) or 'the default'})"
                         for k, v in data["frames"].items())
             + f". The states are traced once (V in {data.get('V_range')}, plus states at "
             "prescribed delta above the fold and on the state without fast flow); each gets a "
             f"verdict by the sharp-interface reference (n = {data.get('sharp_n')}, checked at "
             "1.5 n) in every frame and under both drivings. Segments: *bed* (no fast flow), "
             "*lower* (onset to fold), *sliver* (the fold to the isochoric frame's Hopf point, "
             "the fold included), *upper* (beyond it).\n")
    verdict = data.get("verdict") or []
    page.add("What holds in every frame, and where the verdict depends on the frame (from the "
             "tables below):\n\n" + "\n".join(f"- {c}" for c in _conclusions(data)) + "\n")
    rows = []
    for kind, e in data["scenes"].items():
        for drive, segs in e["segments"].items():
            for seg in _SEGMENTS:
                s = segs.get(seg)
                if s is None:
                    continue
                cells = [kind, drive, seg, fmt(s["points"]),
                         "yes" if s["same_in_every_frame"] else f"no ({len(s['differing'])})"]
                for name in frames:
                    fr = s["by_frame"][name]
                    cells.append(f"{fr['unstable']}/{fr['stable']}"
                                 + (f"/{fr['marginal']}m" if fr["marginal"] else "")
                                 + f": {fmt(fr['rate_min'], 3)} to {fmt(fr['rate_max'], 3)}")
                rows.append(cells)
    page.add("Per segment: the number of points, whether every point has the same verdict in "
             "every frame (else how many differ), and per frame the unstable/stable counts and "
             "the range of leading rates:\n")
    page.table(["scene", "drive", "segment", "points", "same verdict in every frame"]
               + frames, rows)
    crow = []
    for kind, e in data["scenes"].items():
        f = e["fold"]
        for name in frames:
            h = e["crossings"][name].get("velocity")
            s = e["crossings"][name].get("stress")
            at = f["frames"][name]
            bh = [c for c in (e.get("branch_hopf_points") or {}).get(name, [])
                  if c.get("kind") == "hopf"]
            crow.append([kind, name, fmt(at["velocity"]["leading"], 4),
                         fmt(abs(complex(*at["velocity"]["nearest_zero"])), 2),
                         fmt(h["delta"], 6) if h else "none", fmt(h["V"], 8) if h else "none",
                         fmt(bh[0]["V"], 8) if bh else "n/a",
                         fmt(h["V"] - f["V"], 2) if h else "n/a",
                         fmt(h["imag"], 3) if h else "n/a",
                         fmt(s["delta"], 6) if s else "none", fmt(s["V"], 6) if s else "none"])
    page.add("At the fold (V, delta of the fold of V(delta) located on the BVP) the leading "
             "velocity-driven rate and the eigenvalue nearest zero; above the fold, where the "
             "leading rate crosses zero velocity-driven (a Hopf point: a complex pair, its "
             "frequency; brentq on the sharp rate at n = 24, and `Branch.hopf_points` of "
             "`granflow.branch(..., stability=True)` in the same frame, an independent location) "
             "and stress-driven (a real eigenvalue, at the minimum of S in the isochoric frame): "
             + "; ".join(f"{k}: fold V = {fmt(e['fold']['V'], 8)}, delta = {fmt(e['fold']['delta'], 6)}"
                         + (f", minimum of S at V = {fmt(e['S_min']['V'], 6)}" if e.get("S_min") else "")
                         for k, e in data["scenes"].items()) + ".\n")
    page.table(["scene", "frame", "leading rate at the fold", "|sigma| nearest zero there",
                "Hopf delta", "Hopf V", "Branch.hopf_points V", "Hopf V - fold V", "frequency",
                "stress-driven zero delta", "at V"], crow)
    arows = []
    for kind, e in data["scenes"].items():
        for a in e.get("acceptance", []):
            cells = [kind, fmt(a["V"], 6), fmt(a["delta"], 4), a["drive"]]
            for name in frames:
                r = a["frames"][name]
                diff = "n/a" if r["rel_diff"] is None else f"{100 * r['rel_diff']:+.2f} %"
                cells.append(f"{fmt(r['sharp'], 6)} / {fmt(r['fv'], 6)} ({diff})")
            arows.append(cells)
    if arows:
        page.add("At the acceptance points of the stability study (lower segment): the sharp "
                 "rate / the finite-volume rate at its default settings (the fitted mesh), and "
                 "their relative difference, in every frame:\n")
        page.table(["scene", "V", "delta", "drive"] + frames, arows)
    nl = data["scenes"].get("planar", {}).get("nonlinear") or []
    if nl:
        page.add("Finite-volume linear rate against the rate of a physical-time run perturbed "
                 "along the leading mode (planar, velocity-driven); in the dilatant frame the "
                 "same run's mass in the gap and the displacement of the fixed wall:\n")
        page.table(["frame", "V", "linear rate", "nonlinear rate", "largest relative change of "
                    "the mass", "fixed wall moved by"],
                   [[r["frame"], fmt(r["V"], 6), fmt(r["growth_rate"], 5),
                     fmt(r["nonlinear_rate"], 5), fmt(r.get("mass_max_rel_change"), 2),
                     fmt(r.get("bottom_final"), 3)] for r in nl])
    if verdict:
        page.add("Summary of the study:\n\n" + "\n".join(f"- {v}" for v in verdict) + "\n")
    _figure(page, data, frames)
    return p


def _conclusions(data: dict) -> list[str]:
    """Per scene and drive: the segments whose verdict is the same in every frame, and the
    stretch of the upper branch between the frames' zero crossings."""
    out = []
    for kind, e in data["scenes"].items():
        for drive, segs in e["segments"].items():
            same = []
            for seg in _SEGMENTS:
                s = segs.get(seg)
                if s is None or not s["same_in_every_frame"]:
                    continue
                counts = next(iter(s["by_frame"].values()))
                word = ("unstable" if counts["unstable"] == s["points"] else
                        "stable" if counts["stable"] == s["points"] else "mixed")
                same.append(f"{seg} {word}")
            zeros = [c.get(drive) for c in e["crossings"].values() if c.get(drive)]
            line = f"{kind}, {drive}-driven: the same verdict in every frame on " + \
                ", ".join(same)
            if zeros:
                lo = min(zeros, key=lambda z: z["delta"])
                hi = max(zeros, key=lambda z: z["delta"])
                up = [q for q in e["points"] if q["segment"] in ("sliver", "upper")]
                below = {v for q in up if q["delta"] < lo["delta"]
                         for v in (q["verdicts"][n][drive] for n in q["verdicts"])}
                above = {v for q in up if q["delta"] > hi["delta"]
                         for v in (q["verdicts"][n][drive] for n in q["verdicts"])}
                line += (f"; on the upper branch the leading rate crosses zero between delta = "
                         f"{fmt(lo['delta'], 5)} (V = {fmt(lo['V'], 7)}) and "
                         f"{fmt(hi['delta'], 5)} (V = {fmt(hi['V'], 7)}) depending on the frame, "
                         f"with verdicts {'/'.join(sorted(map(str, below)))} below and "
                         f"{'/'.join(sorted(map(str, above)))} above in every frame, and "
                         "frame-dependent between")
            out.append(line)
    return out


def _figure(page: Page, data: dict, frames: list) -> None:
    """The leading rate along the fast branch against delta, one curve per frame."""
    scenes = list(data["scenes"])
    fig, axes = plt.subplots(len(scenes), 2, figsize=(11, 4 * len(scenes)), squeeze=False)
    for row, kind in zip(axes, scenes):
        e = data["scenes"][kind]
        pts = sorted((q for q in e["points"] if q["delta"] > 0), key=lambda q: q["delta"])
        for ax, drive in zip(row, ("velocity", "stress")):
            for name, ls in zip(frames, _STYLES):
                xy = [(q["delta"], q["rates"][name][drive]) for q in pts
                      if q["rates"][name][drive] is not None]
                if xy:
                    ax.plot(*zip(*xy), ls, marker=".", ms=3, label=name)
                h = e["crossings"][name].get(drive)
                if h:
                    ax.plot([h["delta"]], [0.0], "o", mfc="none", color=ax.lines[-1].get_color())
            ax.axvline(e["fold"]["delta"], color="0.6", lw=0.8)
            ax.axhline(0.0, color="k", lw=0.6)
            ax.set_xscale("log")
            ax.set_yscale("symlog", linthresh=0.1)
            ax.set_xlabel(r"$\delta$")
            ax.set_ylabel(r"leading rate $\max\,\mathrm{Re}\,\sigma$")
            ax.set_title(f"{kind}, {drive}-driven", fontsize=9)
            ax.legend(fontsize=7)
    fig.tight_layout()
    page.save(fig, "frames_rate_along_branch.png",
              "The leading growth rate along the fast-flow branch in every time-dependent frame "
              "(sharp reference; symlog scale, linear within 0.1 of zero; grey: the fold; "
              "circles: where the leading rate crosses zero)")
