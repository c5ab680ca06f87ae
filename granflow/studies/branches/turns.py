"""Turning points of a traced curve: folds of the parameter, extrema of delta and of S.

Between three traced points where a coordinate turns, :func:`refine_turn`
minimises it (or its negative) with a bounded scalar search, each evaluation
a corrector solve warm-started from the nearest state known (the traced ones
around the turn, then those of the search itself).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from .continuation import Point, Tracer
from .results import Fold

__all__ = ["Turn", "refine_turn", "turning_indices"]

_REFINE_ITER = 40          # bound on the fold refinement


@dataclass
class Turn:
    """A refined turning point: the :class:`Fold`, its state and where it sits on the curve.

    ``where`` is (i, x_a, x_b, x): the index of the traced extreme, the curve
    coordinate of its neighbour before it and of itself, and that of the
    refined point.
    """

    fold: Fold
    point: Point
    where: tuple[int, float, float, float]
    around: tuple[Point, Point] | None = None      # the traced points on either side



def _nearest_state(x: float, known: list[tuple[float, Any]]):
    """The state whose curve coordinate is nearest x (a warm start), or None."""
    near = [(abs(x - xk), i) for i, (xk, st) in enumerate(known) if st is not None]
    return known[min(near)[1]][1] if near else None


def refine_turn(tr: Tracer, pts: list[Point], i: int, kind: str, tol: float) -> Turn | None:
    """Refine a turning point near pts[i] by a bounded scalar minimisation.

    ``kind`` is "fold" (p extremum in delta), "S" (S extremum in delta) or
    "delta" (delta extremum in p). Returns the :class:`Turn`, or None when
    the refinement found no state.
    """
    a, b, c = pts[i - 1], pts[i], pts[i + 1]
    cache: dict[float, Point | None] = {}
    along = "p" if kind == "delta" else "delta"        # the coordinate minimised over
    # warm starts: the traced states around the turn, then every state found here
    known = [(getattr(q, along), q.state) for q in (b, a, c)]
    if kind in ("fold", "S"):
        what = "p" if kind == "fold" else "S"
        sign = 1.0 if getattr(b, what) < getattr(a, what) else -1.0       # minimise sign * p (or S)
    else:
        what = "delta"
        sign = 1.0 if b.delta < a.delta else -1.0
    lo_x, hi_x = sorted((getattr(a, along), getattr(c, along)))

    def ev(x):
        if x not in cache:
            guess = _nearest_state(x, known)
            pt = tr.fix_p(x, guess) if kind == "delta" else tr.fix_delta(x, b.p, guess)
            cache[x] = pt
            if pt is not None:
                known.append((x, pt.state))
        pt = cache[x]
        return math.inf if pt is None else sign * getattr(pt, what)
    if not hi_x > lo_x:
        return None
    xatol = 1e-4 * (hi_x - lo_x)
    r = minimize_scalar(ev, bounds=(lo_x, hi_x), method="bounded",
                        options=dict(xatol=xatol, maxiter=_REFINE_ITER))
    best = cache.get(r.x)
    if best is None:
        return None
    # accuracy: spread of the minimised quantity over the evaluations within a few xatol
    near = [v for x, v in cache.items() if v is not None and abs(x - r.x) <= 10 * xatol and x != r.x]
    key = {"fold": "p", "S": "S"}.get(kind, "delta")
    vals = [getattr(v, key) for v in near]
    ref = getattr(best, key)
    acc = max((abs(v - ref) for v in vals), default=math.nan)
    extremum = "min" if sign > 0 else "max"
    fk = "fold" if kind == "fold" else f"{'S' if kind == 'S' else 'delta'}_{extremum}"
    fold = Fold(kind=fk, parameter=tr.parameter, value=best.p, V=best.V, delta=best.delta, S=best.S,
                extremum=extremum, accuracy=acc,
                converged=bool(r.success) and (not math.isfinite(acc) or acc <= tol),
                location_accuracy=_location_accuracy(a, b, c, along, key, acc, xatol))
    coord = (lambda q: q.p) if kind == "delta" else (lambda q: q.delta)
    return Turn(fold, best, (i, coord(a), coord(b), float(r.x)), (a, c))


def _location_accuracy(a: Point, b: Point, c: Point, along: str, key: str, acc: float,
                       xatol: float) -> float:
    """How far along the curve the turn may lie: where the minimised quantity changes by acc.

    The curvature comes from the parabola through the three traced points
    around the turn; the result is at least the minimiser's ``xatol``.
    """
    x = [getattr(q, along) for q in (a, b, c)]
    f = [getattr(q, key) for q in (a, b, c)]
    try:
        f2 = 2.0 * ((f[2] - f[1]) / (x[2] - x[1]) - (f[1] - f[0]) / (x[1] - x[0])) / (x[2] - x[0])
    except ZeroDivisionError:
        return float(xatol)
    if not (math.isfinite(acc) and math.isfinite(f2) and f2 != 0):
        return float(xatol)
    return float(max(xatol, math.sqrt(2.0 * acc / abs(f2))))


def turning_indices(x: np.ndarray) -> list[int]:
    """Indices i where x changes direction between x[i-1], x[i], x[i+1]."""
    dx = np.diff(x)
    return [i for i in range(1, len(x) - 1) if dx[i - 1] * dx[i] < 0]
