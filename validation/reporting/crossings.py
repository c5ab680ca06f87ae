"""The section on the crossings of zero by the leading rate: Hopf points, the marginal minimum of S.

Reads ``hopf_points.json`` (validation/hopf_points.py) from the results
directory; a missing file gets a line saying so.
"""

from __future__ import annotations

from pathlib import Path

from .common import RESULTS, Page, fmt, written

__all__ = ["section", "FILE"]

#: The results file of this section.
FILE = "hopf_points.json"


def _when(p: Path, data: dict) -> str:
    return data.get("written_utc") or written(p)


def section(page: Page, results: Path = RESULTS) -> None:
    """Hopf points by tolerance against independent roots; the stress-driven real crossing."""
    page.add("## Hopf points and marginal verdicts\n")
    p = results / FILE
    if not p.exists():
        page.add(f"Not yet available: `validation/results/{FILE}` not found (run "
                 "`python validation/hopf_points.py`).\n")
        return
    data = page.read_json(p)
    if data is None:
        return
    load = data.get("load_average") or [None, None]
    page.add(f"From `validation/results/{FILE}` (written {_when(p, data)}; "
             f"{fmt(data.get('seconds'), 3)} s at a 1-minute load of {fmt(load[0], 2)} to "
             f"{fmt(load[1], 2)}). `granflow.branch(..., stability=True)` locates where the "
             "leading rate crosses zero between neighbouring points of opposite sign (Brent's "
             "method on the rate along the branch, each evaluation a BVP solve with delta "
             "prescribed and a sharp verdict at the default degree 16, checked at 24). The "
             f"independent root is Brent's method on the sharp rate at degree "
             f"{data.get('n_reference')} (checked at 1.5 times that) on BVP states solved to tol "
             f"{data.get('bvp_tol'):.0e}; the finite-volume crossing is the branch's with "
             "`stability=\"fv\"`, another discretisation of the same continuum.\n")
    rows = []
    for name, s in data["scenes"].items():
        h = s["hopf"]
        ref = h["reference"]
        for t in h["tolerances"]:
            c = t.get("hopf")
            if c is None:
                rows.append([name, f"{t['tol']:.0e}", "none", "", "", "", "", ""])
                continue
            rows.append([name, f"{t['tol']:.0e}", fmt(c["V"], 10), fmt(c["accuracy"], 2),
                         fmt(c["dV_to_reference"], 2), fmt(c["delta"], 7),
                         fmt(c["frequency"], 5), fmt(c["evaluations"])])
        rows.append([name, "independent", fmt(ref["V"], 10), "", "", fmt(ref["delta"], 7),
                     fmt(ref["frequency"], 5), fmt(ref.get("evaluations"))])
        if h.get("fv"):
            c = h["fv"]
            rows.append([name, "finite volumes", fmt(c["V"], 10), fmt(c["accuracy"], 2),
                         fmt(c["dV_to_reference"], 2), fmt(c["delta"], 7), fmt(c["frequency"], 5),
                         fmt(c["evaluations"])])
    page.add("The Hopf point above the fold (velocity-driven wall), by the tolerance of the "
             "crossing in V; the stated accuracy is the final bracket plus the shift that the "
             "rates' uncertainty allows:\n")
    page.table(["scene", "tolerance", "Hopf V", "stated accuracy", "minus independent V",
                "delta", "frequency", "evaluations"], rows)
    srows = []
    for name, s in data["scenes"].items():
        h = s["hopf"]
        f = h["fold"]
        sl = [r for r in h.get("stability_ranges") or [] if r.get("ends") == ["fold", "hopf"]]
        srows.append([name, fmt(f["V"], 10), fmt(sl[0]["to"], 10) if sl else "none",
                      fmt(sl[0]["to"] - f["V"], 3) if sl else "",
                      fmt(sl[0]["delta_from"], 6) if sl else "", fmt(sl[0]["delta_to"], 6) if sl
                      else "", sl[0]["verdict"] if sl else ""])
    page.add("The sliver of the upper segment between the fold and its Hopf point, reported by "
             "`Branch.stability_ranges()` as a range of its own (at the default tolerance):\n")
    page.table(["scene", "fold V", "Hopf V", "width in V", "delta from", "delta to", "verdict"],
               srows)
    mrows = []
    for name, s in data["scenes"].items():
        st = s["stress"]
        f, v, c, ref = st["S_min"], st["S_min_verdict"], st.get("crossing"), st["reference"]
        mrows.append([name, fmt(f["delta"], 8), fmt(f["location_accuracy"], 2),
                      fmt(st["S_min_reference"]["delta"], 8), fmt(v["growth_rate"], 3),
                      fmt(v["rate_error"], 2), fmt(v["location_uncertainty"], 2), v["verdict"],
                      fmt(c["V"], 10) if c else "none", fmt(c["accuracy"], 2) if c else "",
                      fmt(ref["V"], 10), c["kind"] if c else ""])
    page.add("Stress-driven wall: the refined minimum of S and its verdict (its rate against its "
             "discretisation error and the change of the rate over where the minimum may lie), "
             "and the real crossing of the leading eigenvalue beside it:\n")
    page.table(["scene", "S_min delta", "located to", "independent S_min delta",
                "rate there", "rate error", "location uncertainty", "verdict",
                "crossing V", "accuracy", "independent V", "kind"], mrows)
