"""The stability section: the study of the decreasing-delta branch, the convergence of the
growth rates (sharp reference and finite volumes), and the cost of verdicts.

Reads ``stability_study.json`` (examples/stability_decreasing_branch.py),
``sharp_convergence.json`` (validation/sharp_convergence.py) and
``branch_benchmark.json`` (validation/bench_branch.py) from the results
directory; a missing file gets a line saying so.
"""

from __future__ import annotations

import statistics
from pathlib import Path

from .common import Page, fmt, written

__all__ = ["section", "study", "convergence", "benchmark", "FILES"]

#: The results files of this section, in the order shown.
FILES = ("stability_study.json", "sharp_convergence.json", "branch_benchmark.json")


def section(page: Page, results: Path) -> list[Path]:
    """Every file of :data:`FILES` found in ``results``; returns the ones rendered."""
    done = []
    for name, render in zip(FILES, (study, convergence, benchmark)):
        p = results / name
        if not p.exists():
            page.add(f"Not yet available: `validation/results/{name}` not found.\n")
            continue
        data = page.read_json(p)
        if data is None:
            continue
        try:
            render(page, p, data)
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            page.add(f"(part of `{p.name}` has an unexpected layout: {type(exc).__name__}: {exc})\n")
        done.append(p)
    return done


def _pct(x, digits=2):
    return "n/a" if x is None else f"{100 * x:+.{digits}f} %"


def _rel(a, b):
    return None if a is None or b is None or b == 0 else (a - b) / abs(b)


def study(page: Page, p: Path, data: dict) -> None:
    """examples/stability_decreasing_branch.py: verdicts by segment, the fold, resolution."""
    page.add(f"### Stability of the decreasing-delta branch (from `validation/results/{p.name}`, "
             f"written {written(p)}; {fmt(data.get('seconds'), 3)} s; V in {data.get('V_range')})\n")
    page.add("Each traced state is labelled by its segment: *bed* (no fast flow), *lower* (between "
             "the onset and the fold of V(delta), delta below the fold's: the only states on "
             "which delta decreases as V grows) and *upper*. Rates are the leading "
             "max Re sigma of the sharp-interface reference (`method=\"sharp\"`, Chebyshev "
             "collocation about the BVP state) and of the finite-volume model at its default "
             "settings (`method=\"fv\"`), under a velocity-driven wall (the paper's) and a "
             "stress-driven one.\n")
    verdict = data.get("verdict") or []
    if verdict:
        page.add("Verdict of the study:\n\n" + "\n".join(
            ("    - " if v.startswith(" ") else "- ") + v.strip() for v in verdict) + "\n")
    rows = []
    for name, e in data["scenes"].items():
        for seg in ("lower", "upper", "bed"):
            pts = [q for q in e["points"] if q["segment"] == seg]
            if not pts:
                continue
            for d in ("velocity", "stress"):
                cells = [name, seg, fmt(len(pts)), d]
                for m in ("sharp", "fv"):
                    g = [q[f"{m}_{d}"] for q in pts if q[f"{m}_{d}"] is not None]
                    cells.append(f"{sum(x > 0 for x in g)} / {sum(x < 0 for x in g)}")
                    cells.append(f"{fmt(min(g), 3)} to {fmt(max(g), 3)}" if g else "n/a")
                same = sum(q[f"fv_{d}_verdict"] == q[f"sharp_{d}_verdict"] for q in pts)
                cells.append(f"{same} of {len(pts)}")
                diffs = [abs(_rel(q[f"fv_{d}"], q[f"sharp_{d}"])) for q in pts
                         if _rel(q[f"fv_{d}"], q[f"sharp_{d}"]) is not None]
                cells.append(_pct(max(diffs)) if diffs and seg == "lower" else "")
                rows.append(cells)
    page.add("Verdicts by segment (unstable / stable points), how many verdicts of the two "
             "methods agree, and on the lower segment the largest relative difference of the "
             "finite-volume rate from the sharp one (elsewhere rates cross zero, and relative "
             "differences mean nothing there):\n")
    page.table(["scene", "segment", "points", "drive", "sharp unstable / stable", "sharp rates",
                "fv unstable / stable", "fv rates", "same verdict",
                "largest |fv - sharp| / |sharp|"], rows)
    zrows = []
    for name, e in data["scenes"].items():
        f, z = e["fold"], e["zeros"]
        ev = f.get("eigenvalues") or [[None, None], [None, None]]
        for m in ("sharp", "fv"):
            h, s = z.get(f"{m}_velocity_hopf"), z.get(f"{m}_stress_S_min")
            zrows.append([name, m, fmt(f["V"], 8), fmt(f["delta"], 6),
                          fmt(f["growth_rate"], 4) if m == "sharp" else "",
                          fmt(ev[1][0], 2) if m == "sharp" else "",
                          fmt(h["delta"], 6) if h else "none", fmt(h["V"], 8) if h else "none",
                          fmt(h["V"] - f["V"], 2) if h else "n/a",
                          fmt(s["V"], 6) if s else "none", fmt(e["S_min"]["V"], 6)])
    page.add("Through the fold, velocity-driven: a real eigenvalue is zero at the fold itself, "
             "while the leading one is still positive there; above the fold the two real "
             "eigenvalues merge into a complex pair that turns stable at a Hopf point, so the "
             "upper branch is unstable on a sliver [fold, Hopf point]. Stress-driven: the "
             "leading rate crosses zero at the minimum of S.\n")
    page.table(["scene", "method", "fold V", "fold delta", "leading rate at the fold",
                "next eigenvalue there", "Hopf delta", "Hopf V", "Hopf V - fold V",
                "stress-driven zero at V", "minimum of S at V"], zrows)
    cols = data["scenes"][next(iter(data["scenes"]))].get("resolution_columns", {})
    ns, fs = cols.get("sharp_n", []), cols.get("fv_factors", [])
    rrows = []
    for name, e in data["scenes"].items():
        for r in e.get("resolution", []):
            for d in ("velocity", "stress"):
                rrows.append([name, r["segment"], fmt(r["V"], 6), fmt(r["delta"], 4), d]
                             + [fmt(x, 7) for x in r[f"sharp_{d}"]]
                             + [fmt(x, 5) for x in r[f"fv_{d}"]])
    page.add(f"Rate against resolution at 4 points per segment: sharp at Chebyshev degree n "
             f"(the convergence check uses 1.5 n), finite volumes with the fine-zone spacing bound "
             f"at {', '.join(fmt(f) for f in fs)} times its default (the default: 32 cells across "
             "delta, the interface 3/4 down its cell, not above 0.1):\n")
    page.table(["scene", "segment", "V", "delta", "drive"] + [f"sharp n = {n}" for n in ns]
               + [f"fv x {fmt(f)}" for f in fs], rrows)
    nl = []
    for name, e in data["scenes"].items():
        for c in e.get("nonlinear_checks", []):
            lin, non = c.get("growth_rate"), c.get("nonlinear_rate")
            nl.append([name, c.get("drive"), fmt(c.get("V")), fmt(c.get("delta")), fmt(lin),
                       fmt(non), fmt(abs(_rel(non, lin)) if _rel(non, lin) is not None else None, 2),
                       c.get("verdict")])
    if nl:
        page.add("Finite-volume linear rate against the rate measured in a nonlinear "
                 "(physical-time) run perturbed along the leading mode:\n")
        page.table(["scene", "drive", "V", "delta", "linear rate", "nonlinear rate",
                    "relative difference", "verdict"], nl)
    var = data.get("variants") or {}
    if var:
        page.add("Does any variant produce the paper's maximum of delta(V) (annular, h = 50)?\n")
        page.table(["variant", "largest delta", "at V", "largest S", "at V", "interior maximum",
                    "decreasing segments above V = 1"],
                   [[k, fmt(v.get("delta_max")), fmt(v.get("V_of_delta_max")),
                     fmt(v.get("S_max")), fmt(v.get("V_of_S_max")), fmt(v.get("interior_maximum")),
                     fmt(len(v.get("decreasing_segments_above_V1") or []))]
                    for k, v in var.items()])


def convergence(page: Page, p: Path, data: dict) -> None:
    """validation/sharp_convergence.py: the reference converged, the FV rates against it."""
    page.add(f"### Convergence of the growth rates (from `validation/results/{p.name}`, written "
             f"{written(p)}; {fmt(data.get('seconds'), 3)} s)\n")
    ns = data.get("resolutions", [])
    rows = []
    for name, s in data["scenes"].items():
        worst = {}
        for t in s["table"]:
            for d in ("velocity", "stress"):
                r = t[d]
                ref = abs(r["rate"][-1])
                for n, diff in zip(r["n"], r["diff_to_finest"]):
                    if diff is not None and n != r["n"][-1]:
                        worst[n] = max(worst.get(n, 0.0), diff / max(ref, 1e-300))
        rows.append([name] + [fmt(worst.get(n), 2) for n in ns[:-1]])
    page.add(f"Sharp reference: the largest relative difference of the leading rate from its "
             f"value at n = {ns[-1] if ns else '?'}, over 4 points per segment and both drives:\n")
    page.table(["scene"] + [f"n = {n}" for n in ns[:-1]], rows)
    arows = []
    for name, s in data["scenes"].items():
        for a in s["acceptance"]:
            for r in a["fv"]:
                arows.append([name, fmt(a["V"], 6), fmt(a["delta"], 4), r["drive"],
                              fmt(a["sharp"][r["drive"]], 6), r.get("mesh"),
                              fmt(r.get("dx_fine"), 3), fmt(r.get("unknowns")),
                              r.get("eigen_method") or "n/a", fmt(r.get("rate"), 6),
                              _pct(r.get("rel_diff")), _pct(r.get("rel_diff_one_sided"))
                              if "rel_diff_one_sided" in r else ""])
    page.add("Finite-volume rates at the acceptance points of issue 9 against the sharp rate. "
             "*default*: `point_stability(method=\"fv\")`; *fitted*: the same mesh rule, 4 and "
             "16 times finer; *solver*: the transient solver's own mesh at that spacing, the "
             "interface anywhere in its cell (the last column: with the solver's one-sided "
             "Jacobian instead of central differences; above 2500 unknowns the eigenvalues come "
             "from the sparse shift ladder, cross-checked by the Cayley transform):\n")
    page.table(["scene", "V", "delta", "drive", "sharp rate", "mesh", "dx", "unknowns",
                "eigen-solver", "fv rate", "fv - sharp", "one-sided Jacobian"], arows)
    srows = []
    for name, s in data["scenes"].items():
        st = s.get("sawtooth")
        if not st:
            continue
        for r in st["rows"]:
            srows.append([name, fmt(st["V"], 6), fmt(r["fraction"], 2), fmt(r["dx_fine"], 4),
                          _pct(r.get("velocity_rel_diff")), _pct(r.get("stress_rel_diff"))])
    if srows:
        page.add("Why the fine zone is fitted: the finite-volume rate against where the interface "
                 "sits in its cell (spacing delta/(8 + f), f the fraction of the cell above the "
                 "interface), relative to the sharp rate. It jumps where the interface crosses a "
                 "cell face (f = 0) or centre (f = 0.5) and is near its mean midway, at f = 0.25 "
                 "or 0.75; the fitted mesh puts it at 0.75:\n")
        page.table(["scene", "V", "f", "dx", "velocity-driven", "stress-driven"], srows)
    frows = []
    for name, s in data["scenes"].items():
        fv, fs = s["fold"].get("velocity", {}), s["fold"].get("stress", {})
        cr, lead = fv.get("real_eigenvalue_zero") or {}, fv.get("leading_rate_zero_upper") or {}
        crs, leads = fs.get("real_eigenvalue_zero") or {}, fs.get("leading_rate_zero") or {}
        frows.append([name, fmt(s["extrema"]["V_fold"], 8), fmt(cr.get("V"), 8),
                      fmt(fv.get("dV_crossing_fold"), 2), fmt(fv.get("leading_rate_at_fold"), 4),
                      fmt(lead.get("V"), 8), fmt(s["extrema"]["V_at_S_min"], 6),
                      fmt(crs.get("V"), 6), fmt(leads.get("V"), 6)])
    page.add("Zeros of the sharp spectrum (bisection on the parity of the unstable count, and "
             "root of the leading rate):\n")
    page.table(["scene", "fold V", "real eigenvalue zero (velocity) at V", "minus fold V",
                "leading rate at the fold", "leading rate zero (Hopf) at V", "minimum of S at V",
                "real eigenvalue zero (stress) at V", "leading rate zero (stress) at V"], frows)
    urows = []
    for name, s in data["scenes"].items():
        up = s.get("upper", [])
        for d in ("velocity", "stress"):
            sv = [r for r in up if r[d]["verdict"] == "stable"]
            uv = [r for r in up if r[d]["verdict"] == "unstable"]
            agree = sum(r[d].get("fv_verdict") == r[d]["verdict"] for r in up if "fv_verdict" in r[d])
            urows.append([name, d, fmt(len(up)), fmt(len(uv)), fmt(len(sv)),
                          f"{fmt(min(r['V'] for r in uv), 6)} to {fmt(max(r['V'] for r in uv), 6)}"
                          if uv else "none", fmt(agree)])
    page.add("Verdicts along the upper branch (from 1e-4 above the fold's delta to V = 6):\n")
    page.table(["scene", "drive", "points", "unstable (sharp)", "stable (sharp)",
                "unstable for V in", "fv verdict the same"], urows)


def benchmark(page: Page, p: Path, data: dict) -> None:
    """validation/bench_branch.py: one verdict, and a 100-point branch with verdicts."""
    load = data.get("load_average")
    page.add(f"### Cost of verdicts (from `validation/results/{p.name}`, written {written(p)}"
             + (f"; 1-minute load average {fmt(load[0], 2)} at the start and {fmt(load[1], 2)} at "
                f"the end on {data.get('cpus')} CPUs" if load else "") + ")\n")
    rows = data.get("verdicts") or []
    if rows:
        out = []
        for m in data.get("methods", []):
            sel = [r for r in rows if r["method"] == m]
            s = [r["seconds"] for r in sel]
            q = [r["ratio_to_bvp"] for r in sel]
            out.append([m, fmt(len(sel)), fmt(statistics.median(s), 3), fmt(max(s), 3),
                        fmt(statistics.median(q), 3), fmt(max(q), 3)])
        page.add("One verdict at the default settings (the lower-segment acceptance points and one "
                 "upper-branch state per scene, both drives), against a cold BVP solve of the "
                 "same state in the same run; target <= 1 s:\n")
        page.table(["method", "verdicts", "median s", "max s", "median / BVP", "max / BVP"], out)
    sm = data.get("summary") or {}
    if sm.get("branches"):
        page.add("In the same run: the median verdict against the median cold BVP solve "
                 f"({fmt(1e3 * sm['bvp_median_seconds'], 3)} ms), and each branch with verdicts "
                 "against the branch without them (and against its own trace, its verdicts' "
                 "time taken out); targets 1.5 and 2.5:\n")
        page.table(["method", "median verdict ms", "median verdict / BVP"]
                   + [f"{b} branch with / without (own trace)" for b in ("planar", "annular")],
                   [[m, fmt(1e3 * sm[m]["median_seconds"], 3), fmt(sm[m]["median_ratio_to_bvp"], 3)]
                    + [f"{fmt(b['ratio_to_without'], 3)} ({fmt(b.get('ratio_to_own_trace'), 3)})"
                       for b in sm["branches"] if b["method"] == m]
                    for m in data.get("methods", []) if m in sm])
    br = data.get("branches") or []
    if br:
        page.add("A branch of about 100 points over V in [0.05, 6] with a verdict at every point; "
                 "target <= 60 s:\n")
        page.table(["scene", "method", "points", "BVP solves", "seconds", "of which verdicts",
                    "ms per point"],
                   [[r["scene"], r.get("method") or "none", fmt(r["points"]), fmt(r["bvp_solves"]),
                     fmt(r["seconds"], 3), fmt(r["stability_seconds"], 3),
                     fmt(1e3 * r["seconds_per_point"], 3)] for r in br])
