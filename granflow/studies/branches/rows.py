"""The rows of a branch: traced points, refined turns and the states at the ends of the range.

:func:`turns_of` refines the folds of the parameter and the extrema of delta
and S of every traced curve; :func:`range_ends` solves for the state at each
end of the range that a curve crosses; :func:`assemble_rows` puts them in
order along each curve, numbers the monotone pieces between folds and clips
to the range.
"""

from __future__ import annotations

import logging
import math
from typing import Any, NamedTuple

import numpy as np

from .continuation import Point, Tracer
from .turns import Turn, refine_turn, turning_indices

log = logging.getLogger(__name__)

__all__ = ["Row", "turns_of", "range_ends", "assemble_rows"]


class Row(NamedTuple):
    p: float
    V: float
    delta: float
    S: float
    branch: int
    segment: int            # the index of the monotone piece (Branch.piece)
    state: Any
    kind: str = "point"     # or the kind of a refined turn ("fold", "S_min", ...)


def turns_of(tr: Tracer, curves, cfg) -> list[Turn]:
    """Folds of p and extrema of delta and S of every curve, refined, inside the range."""
    turns: list[Turn] = []
    for cid, pts in enumerate(curves, start=1):
        if len(pts) < 3:
            continue
        coords = {"fold": [q.p for q in pts], "delta": [q.delta for q in pts],
                  "S": [q.S for q in pts]}
        for kind, x in coords.items():
            for i in turning_indices(np.array(x)):
                t = refine_turn(tr, pts, i, kind, cfg.fold_tol)
                if t is not None:
                    t.fold.branch = cid
                    turns.append(t)
    turns = [t for t in turns if cfg.p_min <= t.fold.value <= cfg.p_max]
    turns.sort(key=lambda t: (t.fold.branch, t.fold.delta))
    return turns


def range_ends(tr: Tracer, curves, cfg) -> list[tuple[int, int, Point]]:
    """The state at p_min and at p_max wherever a curve crosses them: (curve id, index, point).

    The index k says the state lies between pts[k] and pts[k + 1]. It is the
    prescribed-p solve warm-started from the prescribed-delta solve at the
    interpolated delta (or from the traced state beside it), kept only when
    its delta lies between the two traced ones.
    """
    out = []
    for cid, pts in enumerate(curves, start=1):
        for k, (q0, q1) in enumerate(zip(pts[:-1], pts[1:])):
            for e in (cfg.p_min, cfg.p_max):
                if (q0.p - e) * (q1.p - e) >= 0:
                    continue
                lo, hi = sorted((q0.delta, q1.delta))
                slack = 0.05 * (hi - lo) + 1e-9 * max(1.0, hi)
                w = (e - q0.p) / (q1.p - q0.p)
                # warm-started from a cold solve at the interpolated delta, so that the state
                # does not depend on which traced states were kept (nor on a resumed run);
                # then from the traced state beside it
                for attempt in range(2):
                    if attempt == 0:
                        g = tr.fix_delta(q0.delta + w * (q1.delta - q0.delta), e, None)
                        near = None if g is None else g.state
                    else:
                        near = q0.state if abs(w) <= 0.5 and q0.state is not None \
                            else q1.state or q0.state
                    pt = tr.fix_p(float(e), near)
                    if pt is not None and lo - slack <= pt.delta <= hi + slack:
                        out.append((cid, k, pt))
                        break
                else:
                    log.info("no state at the end %s = %g of the range between the traced "
                             "points at delta = %g and %g", tr.parameter, e, q0.delta, q1.delta)
    return out


def assemble_rows(zero, curves, turns: list[Turn], cfg, ends=()) -> list[Row]:
    """Every point of the result, clipped to the range, with the refined turns and the states
    at the ends of the range among them."""
    rows = [Row(q.p, q.V, 0.0, q.S, 0, 0, q.state) for q in zero]
    for cid, pts in enumerate(curves, start=1):
        # the refined turning points become points too, between their neighbours: on the
        # side of pts[i] (the traced extreme) where the refined coordinate lies; the states
        # at the ends of the range after the traced point before them
        extra = []
        for t in (t for t in turns if t.fold.branch == cid):
            i, xa, xb, x = t.where
            f = t.fold
            extra.append((i if (x - xb) * (xa - xb) > 0 else i + 1,
                          Row(f.value, f.V, f.delta, f.S, cid, 0, t.point.state, f.kind)))
        for c, k, q in ends:
            if c == cid:
                extra.append((k + 1, Row(q.p, q.V, q.delta, q.S, cid, 0, q.state, "end")))
        rows_c = [Row(q.p, q.V, q.delta, q.S, cid, 0, q.state) for q in pts]

        def order(e, pts=pts):        # by index, then by the distance from the point before
            at, r = e
            q = pts[max(at - 1, 0)]
            return at, math.hypot(r.delta - q.delta, r.p - q.p)
        # inserted from the back, the farthest of one gap first: each lands before the last
        for at, row in sorted(extra, key=order, reverse=True):
            rows_c.insert(at, row)
        # segments: monotone pieces in p, counted along the curve (a fold point ends its piece)
        pv = np.array([r.p for r in rows_c])
        seg = np.zeros(len(rows_c), dtype=int)
        for i in (turning_indices(pv) if len(rows_c) >= 3 else []):
            seg[i + 1:] += 1
        rows += [r._replace(segment=int(sg)) for r, sg in zip(rows_c, seg)
                 if cfg.p_min <= r.p <= cfg.p_max]
    return rows
