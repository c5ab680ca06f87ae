"""Where the leading eigenvalue crosses zero along a branch: Hopf points and real crossings.

Once every point of a branch has its verdict, each pair of neighbouring points
of one branch whose leading rates have opposite signs (at least one of them a
definite "stable" or "unstable", neither "not converged") brackets a
crossing. It is located by a bracketing root-finder on the leading rate
(Brent's method; the bracket kept is the closest pair of evaluated points
with rates of opposite signs). Each evaluation is a corrector solve on the
branch and a verdict by the branch's method and driving: with delta
prescribed when delta changes more than the parameter (scaled) between the
two points, which keeps the solve regular next to a fold; with the parameter
prescribed otherwise, and always on the delta = 0 branch. The bracket shrinks
until it spans at most ``tol`` in the parameter; the zero is interpolated in
the final bracket and its accuracy is that bracket plus the shift of the zero
that the rates' own uncertainty allows (rate uncertainty over the slope of
the rate).

The rates are those of :func:`granflow.studies.stability.verdicts.point_stability`,
whose leading eigenvalue leaves out the modes a model declares neutral, so
the logic is the same in every time-dependent frame. Every solve and verdict
goes through the branch's tracer and recorder: it is logged in the ``out``
file and read back by a rerun.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np
from scipy.optimize import brentq

from .continuation import Point, Tracer
from .results import Crossing

log = logging.getLogger(__name__)

__all__ = ["locate_crossings", "CROSSING_TOL"]

#: Default tolerance on the parameter of a crossing (in units of the parameter's scale).
CROSSING_TOL = 1e-7
_MAX_EVALUATIONS = 40       # bound on the root-finder of one crossing (solves and verdicts)
_ROUNDS = 3                 # rounds of Brent's method with a tighter tolerance
_DEFINITE = ("stable", "unstable")


class _End:
    """One end of the bracket: curve coordinate, the point and its verdict."""

    def __init__(self, x: float, pt: Point, v: dict):
        self.x, self.pt, self.v = x, pt, v
        self.g = float(v["growth_rate"])

    @property
    def freq(self) -> float:
        lead = self.v.get("leading_eigenvalue")
        return abs(float(lead[1])) if lead else math.nan

    @property
    def unc(self) -> float:
        u = self.v.get("rate_uncertainty")
        return 0.0 if u is None else float(u)


def _usable(v: dict) -> bool:
    return (v.get("growth_rate") is not None and math.isfinite(v["growth_rate"])
            and v.get("verdict") not in (None, "not converged"))


def locate_crossings(tr: Tracer, rec, rows: list, labels: list[str], verdicts: list[dict], *,
                     tol: float = CROSSING_TOL) -> list[Crossing]:
    """Every crossing of zero by the leading rate between neighbouring rows of one branch.

    Parameters
    ----------
    tr : Tracer
        The branch's corrector solves.
    rec : Recorder
        Gives each evaluated state its verdict (logged and read back).
    rows : list
        The branch's rows in order (p, V, delta, S, branch, ..., state).
    labels : list of str
        The segment label of each row.
    verdicts : list of dict
        The verdict of each row.
    tol : float
        Tolerance on the parameter, in units of its scale (1e-7: 1e-7 in V).
    """
    out = []
    for i in range(len(rows) - 1):
        a, b = rows[i], rows[i + 1]
        va, vb = verdicts[i], verdicts[i + 1]
        if a.branch != b.branch or not (_usable(va) and _usable(vb)):
            continue
        if va["growth_rate"] * vb["growth_rate"] >= 0:
            continue
        if va["verdict"] not in _DEFINITE and vb["verdict"] not in _DEFINITE:
            continue
        label = labels[i] if labels[i] == labels[i + 1] else \
            (labels[i + 1] if getattr(a, "kind", "point") != "point" else labels[i])
        c = _refine(tr, rec, a, b, va, vb, tol * tr.p_scale)
        if c is not None:
            c.branch, c.segment = int(a.branch), label
            out.append(c)
            log.info("%s crossing on branch %d at %s = %.9g (+- %.2g), delta = %.6g, "
                     "frequency %.4g", c.kind, c.branch, c.parameter, c.value, c.accuracy,
                     c.delta, c.frequency)
    return out


def _refine(tr: Tracer, rec, a, b, va: dict, vb: dict, tol_p: float) -> Crossing | None:
    """The root of the leading rate between rows a and b (None when no state could be solved)."""
    fast = a.branch > 0
    use_delta = fast and abs(b.delta - a.delta) >= abs(b.p - a.p) / tr.p_scale
    coord = (lambda q: q.delta) if use_delta else (lambda q: q.p)
    pa = Point(a.p, a.delta, a.S, a.V, a.state)
    pb = Point(b.p, b.delta, b.S, b.V, b.state)
    lo, hi = sorted((a.delta, b.delta))
    known: list[tuple[float, Any]] = [(coord(pa), pa.state), (coord(pb), pb.state)]

    def solve(x: float) -> Point | None:
        near = [(abs(x - xk), k) for k, (xk, st) in enumerate(known) if st is not None]
        guess = known[min(near)[1]][1] if near else None
        if use_delta:
            w = (x - pa.delta) / (pb.delta - pa.delta)
            pt = tr.fix_delta(x, pa.p + w * (pb.p - pa.p), guess)
        elif fast:
            pt = tr.fix_p(x, guess)
            if pt is not None and not (lo - 1e-6 * (1 + hi) <= pt.delta <= hi + 1e-6 * (1 + hi)):
                pt = None               # landed on another state at this parameter
        else:
            res = tr.bvp_solve(tr.scene_at(x))
            pt = (Point(x, 0.0, res.S, res.scene.V, res)
                  if res is not None and res.success and res.delta == 0 else None)
        if pt is not None:
            known.append((x, pt.state))
        return pt

    def ev(x: float) -> _End | None:
        pt = solve(x)
        if pt is None:
            return None
        v = rec.verdict(pt)
        return _End(x, pt, v) if _usable(v) else None

    A, B = _End(coord(pa), pa, va), _End(coord(pb), pb, vb)
    seen: dict[float, _End] = {A.x: A, B.x: B}

    def f(x: float) -> float:
        if x not in seen:
            e = ev(x)
            if e is None:
                raise _NoRate(x)
            seen[x] = e
        return seen[x].g

    # Brent's method on the rate, in rounds of a tighter tolerance in the curve coordinate
    # until the bracket it leaves (two evaluated points of opposite sign) spans at most
    # tol_p in the parameter
    for _ in range(_ROUNDS):
        if abs(B.pt.p - A.pt.p) <= tol_p or abs(B.x - A.x) <= 1e-13 * max(1.0, abs(A.x)):
            break
        dpdx = abs(B.pt.p - A.pt.p) / abs(B.x - A.x)
        xtol = max(0.25 * tol_p / dpdx, 4e-16 * max(1.0, abs(A.x)))
        budget = _MAX_EVALUATIONS - (len(seen) - 2)
        if budget <= 0:
            break
        try:
            brentq(f, A.x, B.x, xtol=xtol, rtol=4 * np.finfo(float).eps, maxiter=budget)
        except _NoRate as exc:
            log.info("crossing between %s = %.6g and %.6g: no state or rate at %.9g",
                     tr.parameter, A.pt.p, B.pt.p, exc.x)
            A, B = _tightest(seen, A, B)
            break
        except RuntimeError:         # the evaluation budget ran out
            A, B = _tightest(seen, A, B)
            break
        A, B = _tightest(seen, A, B)
    return _crossing(tr, A, B, tol_p, len(seen) - 2, va, use_delta, fast)


class _NoRate(ArithmeticError):
    """An evaluation of the root-finder gave no state or no rate."""

    def __init__(self, x):
        super().__init__(f"no rate at {x!r}")
        self.x = x


def _tightest(seen: dict, A: _End, B: _End) -> tuple[_End, _End]:
    """The closest pair of evaluated points, one on each side of the zero, between A and B."""
    lo, hi = sorted((A.x, B.x))
    pts = sorted((e for e in seen.values() if lo <= e.x <= hi), key=lambda e: e.x)
    best = (A, B)
    for e0, e1 in zip(pts[:-1], pts[1:]):
        if e0.g * e1.g <= 0 and abs(e1.x - e0.x) < abs(best[1].x - best[0].x):
            best = (e0, e1)
    return best


def _crossing(tr: Tracer, A: _End, B: _End, tol_p: float, evaluations: int, v0: dict,
              use_delta: bool, fast: bool) -> Crossing:
    """The zero interpolated in the bracket [A, B], with its accuracy."""
    dg = B.g - A.g
    w = 0.5 if dg == 0 else min(1.0, max(0.0, -A.g / dg))

    def at(fa, fb):
        return fa + w * (fb - fa)
    dx = B.x - A.x
    slope_x = dg / dx if dx else math.inf
    u = max(A.unc, B.unc, float(v0.get("tol") or 0.0))
    shift_x = u / abs(slope_x) if slope_x else math.inf
    dp = abs(B.pt.p - A.pt.p)
    dd = abs(B.pt.delta - A.pt.delta)
    acc_p = dp + shift_x * (dp / abs(dx) if dx else (0.0 if use_delta else 1.0))
    acc_d = dd + shift_x * (dd / abs(dx) if dx else (1.0 if use_delta else 0.0))
    fA, fB = A.freq, B.freq
    complex_ends = (fA > 0, fB > 0)
    if all(complex_ends):
        kind = "hopf"
    elif not any(complex_ends):
        kind = "real"
    else:
        kind = "hopf" if (fA if abs(A.g) <= abs(B.g) else fB) > 0 else "real"
    d_delta = B.pt.delta - A.pt.delta
    slope = (dg / d_delta if fast and d_delta else dg / (B.pt.p - A.pt.p) if B.pt.p != A.pt.p
             else math.nan)
    return Crossing(kind=kind, parameter=tr.parameter, value=at(A.pt.p, B.pt.p),
                    V=at(A.pt.V, B.pt.V), delta=at(A.pt.delta, B.pt.delta),
                    S=at(A.pt.S, B.pt.S), frequency=at(fA, fB) if kind == "hopf" else 0.0,
                    branch=0, segment="", slope=float(slope), accuracy=float(acc_p),
                    delta_accuracy=float(acc_d),
                    frequency_accuracy=float(abs(fB - fA)) if kind == "hopf" else 0.0,
                    converged=bool(acc_p <= tol_p), evaluations=int(evaluations),
                    method=str(v0.get("method", "")), drive=str(v0.get("drive", "")))
