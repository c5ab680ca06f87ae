"""Ranges of one verdict along a branch, bounded by folds and by the crossings of the leading rate.

:func:`stability_ranges` cuts each branch, in the order of its points, where
the segment label changes (a fold ends the lower segment), where the verdict
changes and where a crossing (a Hopf point or a real crossing of the leading
eigenvalue) lies between two points. A range reaches to the fold that bounds
it and to the crossing that bounds it, so the sliver of the upper segment
between the fold and its Hopf point is a range of its own, from the fold's
value to the Hopf point's.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["stability_ranges"]


def _verdict_of(b, i: int) -> str | None:
    verdicts = b.info.get("stability")
    if verdicts:
        return verdicts[i].get("verdict")
    st = b.stable[i]
    return None if not np.isfinite(st) else ("stable" if st else "unstable")


def _crossing_between(b, i: int, j: int):
    """The crossing of branch b.branch[i] that lies between points i and j (None: none)."""
    lo_d, hi_d = sorted((float(b.delta[i]), float(b.delta[j])))
    lo_p, hi_p = sorted((float(b.value[i]), float(b.value[j])))
    for c in b.hopf_points:
        if c.branch != int(b.branch[i]):
            continue
        if b.branch[i] > 0 and lo_d < hi_d:
            if lo_d <= c.delta <= hi_d:
                return c
        elif lo_p <= c.value <= hi_p:
            return c
    return None


def stability_ranges(b) -> list[dict[str, Any]]:
    """Runs of points of one branch with one segment label and one verdict.

    Returns
    -------
    list of dict
        Each with ``branch``, ``segment`` (label), ``verdict`` (None without a
        verdict), ``from`` and ``to`` (the parameter's range), ``delta_from``
        and ``delta_to``, ``points`` (how many points of the branch it holds)
        and ``ends``: what bounds it at either end, in the order of the
        points ("point": the last point with the verdict, "fold", "hopf" or
        "real": a crossing of the leading eigenvalue, which the range reaches).
    """
    labels = b.segment_labels()
    kinds = b.kinds
    out: list[dict[str, Any]] = []
    cur = None
    for i in range(len(b)):
        verdict, label, br = _verdict_of(b, i), labels[i], int(b.branch[i])
        p, d = float(b.value[i]), float(b.delta[i])
        same = (cur is not None and cur["branch"] == br and cur["segment"] == label
                and cur["verdict"] == verdict)
        cross = _crossing_between(b, i - 1, i) if cur is not None and cur["branch"] == br else None
        if same and cross is None:
            _extend(cur, p, d)
            cur["points"] += 1
            continue
        new = dict(branch=br, segment=label, verdict=verdict, **{"from": p, "to": p},
                   delta_from=d, delta_to=d, points=1, ends=["point", "point"])
        if cur is not None and cur["branch"] == br:
            if cross is not None:           # both ranges reach the crossing
                for r, end in ((cur, 1), (new, 0)):
                    _extend(r, cross.value, cross.delta)
                    r["ends"][end] = cross.kind
            elif kinds[i] == "fold":         # the fold ends the range before it too
                _extend(cur, p, d)
                cur["ends"][1] = "fold"
                new["ends"][0] = "fold"
            elif kinds[i - 1] == "fold":
                _extend(new, float(b.value[i - 1]), float(b.delta[i - 1]))
                new["ends"][0] = cur["ends"][1] = "fold"
        out.append(new)
        cur = new
    for r in out:
        for k in ("from", "to", "delta_from", "delta_to"):
            r[k] = float(r[k]) if math.isfinite(r[k]) else None
    return out


def _extend(r: dict, p: float, d: float) -> None:
    r["from"], r["to"] = min(r["from"], p), max(r["to"], p)
    r["delta_from"], r["delta_to"] = min(r["delta_from"], d), max(r["delta_to"], d)
