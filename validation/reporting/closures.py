"""The closure sets under every model variant, read from ``results/closures_matrix.json``.

Written by ``validation/closures_matrix.py``; shown at the end of the variants section.
"""

from __future__ import annotations

from pathlib import Path

from .common import RESULTS, Page, fmt, written

FILE = "closures_matrix.json"


def _cell(x, digits=4):
    return "failed" if x is None else fmt(x, digits)


def tables(page: Page, results: Path = RESULTS) -> None:
    """The matrix of g0 x model options by both methods, the stability pairs, the inversion."""
    p = results / FILE
    if not p.exists():
        page.add(f"The closure sets under the model variants: not yet available (`{FILE}` not "
                 "found; `validation/closures_matrix.py` writes it).\n")
        return
    data = page.read_json(p)
    if data is None:
        return
    s = data.get("summary", {})
    page.add(f"The closure sets under the model variants, from `validation/results/{FILE}` "
             f"(written {written(p)} by `validation/closures_matrix.py`): each g0 with each model "
             "variant at the paper's cases, by the BVP and the transient solver (from rest). "
             f"{s.get('agree', '?')} of {s.get('states', '?')} states agree within the transient "
             f"benchmark's tolerances (largest differences {fmt(s.get('max_d_delta'), 2)} in delta, "
             f"{fmt(s.get('max_d_S'), 2)} in S); {s.get('invalid', '?')} break an invariant.\n")
    rows = data.get("matrix", [])
    page.table(["g0", "options", "scene", "BVP delta", "BVP S", "transient delta", "transient S",
                "agree"],
               [[r["g0"], r["options"], r["scene"], _cell(r["delta"]), _cell(r["S"]),
                 _cell(r["delta_transient"]), _cell(r["S_transient"]),
                 "yes" if r["agree"] else "no"] for r in rows])
    stab = [r for r in rows if r.get("stability")]
    if stab:
        page.add("Stability of the printed model's state under each g0: the leading rate by the "
                 "sharp-interface model (about the BVP state) and by the finite-volume model "
                 "(about the transient state).\n")
        page.table(["g0", "scene", "sharp rate", "fv rate", "fv / sharp", "verdicts"],
                   [[r["g0"], r["scene"], _cell(r["stability"]["sharp"], 5),
                     _cell(r["stability"]["fv"], 5), _cell(r["stability"]["ratio"], 4),
                     f"{r['stability']['sharp_verdict']}, {r['stability']['fv_verdict']}"]
                    for r in stab])
    inv = data.get("inversion", {})
    if inv:
        page.add("The normal balance (2) solved for nu, against 50-digit references: the largest "
                 "relative error of nu and of nu_c - nu over nu_c - nu from 0.5 down to 1e-298 "
                 "(Carnahan-Starling: down to 1e-12, below which it is jammed at nu_c; its "
                 "g0 is regular at nu_c, where nu_c - nu is neither needed nor well conditioned "
                 "in p/T).\n")
        page.table(["g0", "points", "max rel. error of nu", "max rel. error of nu_c - nu"],
                   [[k, fmt(v["points"]), fmt(v["max_rel_nu"], 2),
                     "-" if v["max_rel_gap"] is None else fmt(v["max_rel_gap"], 2)]
                    for k, v in inv.items()])
