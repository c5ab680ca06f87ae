"""Branches of steady states: every fast-flow state over a range of V (or g, or h), through folds.

A steady state with fast flow is a point of a curve in the plane (delta, p),
where p is the control parameter (the wall velocity V, the gravity g of the
planar scene, or the gap h). Natural continuation in p fails where the curve
turns back in p (a *fold*) and near the onset of the fast flow (delta -> 0).
:func:`branch` follows the curve by pseudo-arclength steps with a *local
parametrisation*: each corrector fixes whichever of delta or p changes faster
along the current tangent,

* delta fixed: the BVP with prescribed delta
  (``solve_bvp(scene, delta=d)``), which returns V; for p = g or h with V
  fixed, a secant iteration in p on V(delta; p) = V;
* p fixed: the BVP with prescribed V (``solve_bvp(scene_at(p), guess=...)``),
  warm-started from the previous point.

The curve therefore passes both folds in p (where delta is a good coordinate)
and extrema of delta (where p is a good coordinate). Each fold is refined by
a bounded scalar minimisation of +-p(delta) with the prescribed-delta BVP, each
extremum of delta by one of +-delta(p) with the prescribed-p BVP.

The state without fast flow (delta = 0, the bed reaches the moving wall) is
branch 0; it exists while nu(h) >= nu_E, i.e. for V <= onset_velocity(scene).
Where it ends and where the fast branch reaches delta -> 0 are recorded in
:class:`Onset`, with whether the two ends meet (``connected``): the fast flow
can be born continuously from the delta = 0 state, or the two branches can be
separated by a gap in V and a jump in S (which happens when the delta = 0
state is not the delta -> 0 limit of the fast-flow conditions, e.g. with a
different correlation length at the wall).

With ``stability=True`` each point gets the verdict of :func:`point_stability`
(the finite-volume model of the transient solver, with its physical mass,
linearised about the point; velocity-driven wall).
"""

from __future__ import annotations

import csv
import json
import logging
import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from ..physics.material import check_range
from ..scenes.base import Scene
from ..solvers.bed_profiles import onset_velocity
from ..solvers.bvp import solve_bvp
from ..solvers.result import STATUS_FAILED, STATUS_NOT_CONVERGED, STATUS_SUCCESS

log = logging.getLogger(__name__)

__all__ = ["branch", "states_at", "point_stability", "Branch", "Fold", "Onset", "PARAMETERS"]

#: Control parameters that :func:`branch` can vary.
PARAMETERS = ("V", "g", "h")

#: Default scale of each parameter in the arclength (delta is scaled by one grain diameter).
_P_SCALE = {"V": 1.0, "g": 0.1, "h": 10.0}

_SECANT_ITER = 12          # bound on the secant iterations of the delta-fixed corrector (p = g, h)
_REFINE_ITER = 40          # bound on the fold refinement
_MIN_STEP_FACTOR = 1e-4    # smallest step, relative to max_step
_DELTA_FRACTION = 0.95     # the trace stops where the fast flow fills this fraction of the gap


# ---------------------------------------------------------------------------------------------
# result objects
# ---------------------------------------------------------------------------------------------
@dataclass
class Fold:
    """A turning point of a branch.

    Attributes
    ----------
    kind : str
        ``"fold"``: the parameter turns back (dp/d delta = 0); ``"delta_max"`` /
        ``"delta_min"``: delta has an extremum in p (d delta/dp = 0);
        ``"S_min"`` / ``"S_max"``: the wall stress has an extremum along the
        branch (a fold when the wall is driven by a prescribed stress).
    parameter : str
        ``"V"``, ``"g"`` or ``"h"``.
    value : float
        The parameter at the turning point.
    V, delta, S : float
        Wall velocity, fast-flow thickness and wall stress there.
    extremum : str
        ``"min"`` or ``"max"``: what the turning coordinate (p for a fold,
        delta otherwise) has there.
    branch : int
        Branch id (1 = the fast branch).
    accuracy : float
        Estimated uncertainty of ``value`` (fold), ``delta`` or ``S`` (extrema):
        the change of the minimised quantity over the final bracket.
    converged : bool
        Whether the refinement met its tolerance.
    """

    kind: str
    parameter: str
    value: float
    V: float
    delta: float
    S: float
    extremum: str
    branch: int = 1
    accuracy: float = math.nan
    converged: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {k: _num(v) if isinstance(v, float) else v for k, v in asdict(self).items()}


@dataclass
class Onset:
    """Where the fast flow appears.

    Attributes
    ----------
    parameter : str
        The control parameter.
    fast_end : float
        Parameter value at which the fast branch reaches delta -> 0
        (linear extrapolation from the two smallest traced deltas); NaN if the
        traced branch does not reach small delta.
    fast_end_S : float
        Wall stress S there (same extrapolation).
    no_fast_end : float
        Parameter value at which the state without fast flow ceases to exist
        (nu(h) = nu_E); for p = V this is :func:`granflow.onset_velocity`.
        NaN if it does not end inside the searched range.
    no_fast_S : float
        Wall stress of the state without fast flow at that end.
    connected : bool
        True when both ends coincide (within 1e-3 in p and in S), i.e. the
        fast branch grows continuously out of the delta = 0 state.
    """

    parameter: str
    fast_end: float = math.nan
    fast_end_S: float = math.nan
    no_fast_end: float = math.nan
    no_fast_S: float = math.nan
    connected: bool = False

    @property
    def gap(self) -> float:
        """no_fast_end - fast_end: the range of p without a continuous path between the branches."""
        return self.no_fast_end - self.fast_end

    @property
    def S_jump(self) -> float:
        """no_fast_S - fast_end_S: the jump in wall stress between the two ends."""
        return self.no_fast_S - self.fast_end_S

    def to_dict(self) -> dict[str, Any]:
        d = {k: _num(v) if isinstance(v, float) else v for k, v in asdict(self).items()}
        d.update(gap=_num(self.gap), S_jump=_num(self.S_jump))
        return d


@dataclass
class Branch:
    """Steady states of one scene over a range of a control parameter.

    Points are ordered branch by branch, and along each branch by arclength.

    Attributes
    ----------
    scene : Scene
        The scene (its other parameters are held fixed).
    parameter : str
        ``"V"``, ``"g"`` or ``"h"``.
    value, V, delta, S : ndarray
        Parameter, wall velocity, fast-flow thickness, wall stress of each point.
    branch : ndarray of int
        0 for the state without fast flow (delta = 0), 1 for the fast branch.
    segment : ndarray of int
        Index of the monotone piece of the branch between folds (0, 1, ...).
    folds : list of Fold
        Turning points of the parameter (``kind == "fold"``), extrema of
        delta (``"delta_max"``/``"delta_min"``) and of S (``"S_min"``/``"S_max"``),
        inside the range.
    onset : Onset
        Ends of the fast branch (delta -> 0) and of the delta = 0 branch.
    stable, growth_rate : ndarray
        Placeholders for the linear stability verdict, NaN until computed.
    status : int
        0 traced to the ends of the range, 1 step or point budget exhausted,
        2 the branch could not be started.
    message : str
        What happened.
    seconds : float
        Wall time.
    info : dict
        Diagnostics: number of BVP solves, stop reason of each direction.
    """

    scene: Scene
    parameter: str
    value: np.ndarray
    V: np.ndarray
    delta: np.ndarray
    S: np.ndarray
    branch: np.ndarray
    segment: np.ndarray
    folds: list[Fold] = field(default_factory=list)
    onset: Onset | None = None
    stable: np.ndarray | None = None
    growth_rate: np.ndarray | None = None
    status: int = STATUS_SUCCESS
    message: str = ""
    seconds: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        n = len(self.V)
        if self.stable is None:
            self.stable = np.full(n, np.nan)
        if self.growth_rate is None:
            self.growth_rate = np.full(n, np.nan)

    @property
    def success(self) -> bool:
        return self.status == STATUS_SUCCESS

    @property
    def states(self) -> list | None:
        """The SteadyState of each point (``branch(..., keep_states=True)``), else None."""
        return self.info.get("states")

    def __len__(self) -> int:
        return len(self.V)

    @property
    def fold_points(self) -> list[Fold]:
        """Only the folds of the parameter (where it turns back)."""
        return [f for f in self.folds if f.kind == "fold"]

    def decreasing_segments(self) -> list[tuple[float, float]]:
        """Ranges of the parameter, on the fast branch, over which delta decreases as p grows.

        Computed from consecutive traced points (resolution: the traced step).
        """
        out = []
        sel = np.flatnonzero(self.branch == 1)
        cur = None
        for a, b in zip(sel[:-1], sel[1:]):
            dp = self.value[b] - self.value[a]
            dd = self.delta[b] - self.delta[a]
            dec = dp != 0 and dd / dp < 0
            lo, hi = sorted((float(self.value[a]), float(self.value[b])))
            if dec:
                cur = (min(cur[0], lo), max(cur[1], hi)) if cur else (lo, hi)
            elif cur:
                out.append(cur)
                cur = None
        if cur:
            out.append(cur)
        return out

    def points(self) -> list[dict[str, Any]]:
        """One JSON-ready dict per point (``stable``/``growth_rate`` None until computed)."""
        out = []
        for i in range(len(self)):
            st = self.stable[i]
            out.append(dict(V=_num(self.V[i]), delta=_num(self.delta[i]), S=_num(self.S[i]),
                            branch=int(self.branch[i]), segment=int(self.segment[i]),
                            **({self.parameter: _num(self.value[i])} if self.parameter != "V" else {}),
                            stable=None if not np.isfinite(st) else bool(st),
                            growth_rate=_num(self.growth_rate[i])))
        verdicts = self.info.get("stability")
        if verdicts:
            for d, v in zip(out, verdicts):
                d["verdict"] = v.get("verdict")
                if "resolution_converged" in v:
                    d["resolution_converged"] = v["resolution_converged"]
        return out

    def stability_ranges(self) -> list[dict[str, Any]]:
        """Runs of consecutive points of one branch with the same verdict, as parameter ranges."""
        out: list[dict[str, Any]] = []
        for i in range(len(self)):
            st = self.stable[i]
            verdict = None if not np.isfinite(st) else ("stable" if st else "unstable")
            b = int(self.branch[i])
            v = float(self.value[i])
            if out and out[-1]["branch"] == b and out[-1]["verdict"] == verdict:
                last = out[-1]
                last["from"], last["to"] = min(last["from"], v), max(last["to"], v)
                last["points"] += 1
            else:
                out.append({"branch": b, "verdict": verdict, "from": v, "to": v, "points": 1})
        return out

    def to_dict(self) -> dict[str, Any]:
        """The whole result as one JSON-ready object (the CLI's ``--json``)."""
        return dict(scene=self.scene.describe(), parameter=self.parameter,
                    success=self.success, status=int(self.status), message=self.message,
                    points=self.points(),
                    folds=[f.to_dict() for f in self.folds if f.kind == "fold"],
                    delta_extrema=[f.to_dict() for f in self.folds if f.kind.startswith("delta")],
                    S_extrema=[f.to_dict() for f in self.folds if f.kind.startswith("S_")],
                    onset=self.onset.to_dict() if self.onset else None,
                    decreasing_segments=[list(s) for s in self.decreasing_segments()],
                    stability_ranges=self.stability_ranges()
                    if np.any(np.isfinite(self.stable)) else None,
                    seconds=float(self.seconds),
                    bvp_solves=int(self.info.get("solves", 0)))

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), **kw)

    def to_csv(self, path) -> None:
        """One row per point: parameter, V, delta, S, branch, segment, stable, growth_rate.

        Folds and onset go into ``#`` comment lines at the top.
        """
        with open(path, "w", newline="") as fh:
            described = ", ".join(f"{k}={v}" for k, v in self.scene.describe().items())
            fh.write(f"# granflow branch: {described}\n")
            fh.write(f"# parameter={self.parameter}, status={self.status}, message={self.message}\n")
            for f in self.folds:
                fh.write(f"# {f.kind}: {self.parameter}={f.value!r}, V={f.V!r}, "
                         f"delta={f.delta!r}, S={f.S!r}\n")
            if self.onset:
                fh.write("# onset: " + ", ".join(f"{k}={v}" for k, v in self.onset.to_dict().items())
                         + "\n")
            w = csv.writer(fh)
            cols = ([self.parameter] if self.parameter != "V" else []) + \
                ["V", "delta", "S", "branch", "segment", "stable", "growth_rate"]
            w.writerow(cols)
            for i in range(len(self)):
                row = ([repr(float(self.value[i]))] if self.parameter != "V" else []) + \
                    [repr(float(self.V[i])), repr(float(self.delta[i])), repr(float(self.S[i])),
                     int(self.branch[i]), int(self.segment[i]),
                     "" if not np.isfinite(self.stable[i]) else int(bool(self.stable[i])),
                     "" if not np.isfinite(self.growth_rate[i]) else repr(float(self.growth_rate[i]))]
                w.writerow(row)

    def __repr__(self) -> str:
        return (f"Branch({self.scene.kind}, parameter={self.parameter!r}, points={len(self)}, "
                f"folds={len(self.fold_points)}, status={self.status}, message={self.message!r})")


def _num(x):
    x = float(x)
    return x if math.isfinite(x) else None


# ---------------------------------------------------------------------------------------------
# the tracer
# ---------------------------------------------------------------------------------------------
@dataclass
class _Pt:
    p: float
    delta: float
    S: float
    V: float
    state: Any = None       # SteadyState (warm start), dropped once far behind

    def __post_init__(self):
        self.p, self.delta, self.S, self.V = (float(v) for v in (self.p, self.delta, self.S, self.V))


class _Tracer:
    """Corrector solves in the (delta, p) plane for one scene and one parameter."""

    def __init__(self, scene: Scene, parameter: str, bvp_options: dict):  # noqa: D107
        self.scene = scene
        self.parameter = parameter
        self.V0 = scene.V
        self.bvp = dict(bvp_options)
        self.solves = 0

    def scene_at(self, p: float) -> Scene:
        if self.parameter == "V":
            return self.scene.with_V(p)
        return self.scene.replace(**{self.parameter: p})

    def valid_p(self, p: float, delta: float = 0.0) -> bool:
        if not math.isfinite(p):
            return False
        if self.parameter == "V":
            return 0.0 < p < 1e3
        if self.parameter == "g":
            return 0.0 <= p <= 100.0
        return max(1.0, 1.0001 * delta) <= p <= 1e4

    def _bvp(self, scene, **kw):
        self.solves += 1
        try:
            return solve_bvp(scene, **kw, **self.bvp)
        except ValueError as exc:          # a step outside a validated range
            log.debug("corrector rejected: %s", exc)
            return None

    @staticmethod
    def _ok(res) -> bool:
        return (res is not None and res.success and res.delta > 0 and math.isfinite(res.S)
                and res.S > 0 and math.isfinite(res.scene.V) and res.scene.V > 0)

    def fix_p(self, p: float, guess) -> _Pt | None:
        """The prescribed-p (natural) corrector, warm-started."""
        if not self.valid_p(p, guess.delta if guess is not None else 0.0):
            return None
        sc = self.scene_at(p)
        res = self._bvp(sc, guess=guess)
        if not self._ok(res) or res.delta >= sc.h:
            return None
        return _Pt(p, res.delta, res.S, res.scene.V, res)

    def fix_delta(self, delta: float, p_pred: float, guess) -> _Pt | None:
        """The prescribed-delta corrector: V(delta) directly, or a secant in p on V(delta; p) = V."""
        if not (delta > 0):
            return None
        if self.parameter == "V":
            if delta >= self.scene.h:
                return None
            res = self._bvp(self.scene, delta=delta, guess=guess)
            if not self._ok(res):
                return None
            return _Pt(res.scene.V, delta, res.S, res.scene.V, res)
        # V fixed, p unknown: secant on F(p) = V(delta; p) - V0
        dp = 1e-3 * _P_SCALE[self.parameter]

        def F(p):
            if not self.valid_p(p, delta) or delta >= self.scene_at(p).h:
                return None, None
            res = self._bvp(self.scene_at(p), delta=delta, guess=guess)
            if not self._ok(res):
                return None, None
            return res.scene.V - self.V0, res

        pa = p_pred
        Fa, _ = F(pa)
        if Fa is None:
            return None
        pb = pa + dp
        Fb, rb = F(pb)
        if Fb is None:
            pb = pa - dp
            Fb, rb = F(pb)
            if Fb is None:
                return None
        for _ in range(_SECANT_ITER):
            if abs(Fb) <= 1e-9 * max(1.0, self.V0):
                break
            if Fb == Fa:
                return None
            pc = pb - Fb * (pb - pa) / (Fb - Fa)
            step = pc - pb
            lim = 0.5 * _P_SCALE[self.parameter]
            pc = pb + max(-lim, min(lim, step))
            Fc, rc = F(pc)
            if Fc is None:
                return None
            pa, Fa, pb, Fb, rb = pb, Fb, pc, Fc, rc
        else:
            if abs(Fb) > 1e-7 * max(1.0, self.V0):
                return None
        res = rb
        return _Pt(pb, delta, res.S, self.V0, res)


def _scaled(pt: _Pt, ps: float) -> np.ndarray:
    return np.array([pt.delta, pt.p / ps])


def _trace_direction(tr: _Tracer, first: _Pt, second: _Pt, lo_stop, hi_stop, *, delta_min,
                     delta_max, step, max_step, max_angle, max_points, inner, keep_states=False):
    """Follow the curve from (first, second) onward; returns the points and the stop reason."""
    ps = _P_SCALE[tr.parameter]
    pts = [first, second]
    ds = step
    min_step = _MIN_STEP_FACTOR * max_step
    reason = "point budget exhausted"
    cos_max = math.cos(max_angle)
    lo_inner, hi_inner = inner
    entered = any(lo_stop <= q.p <= hi_stop for q in pts)
    while len(pts) < max_points:
        a, b = _scaled(pts[-2], ps), _scaled(pts[-1], ps)
        t = b - a
        nt = float(np.hypot(*t))
        if not nt > 0:
            reason = "zero secant"
            break
        t /= nt
        pred = b + ds * t
        guess = pts[-1].state
        if abs(t[0]) >= abs(t[1]):
            new = tr.fix_delta(float(pred[0]), float(pred[1] * ps), guess)
        else:
            new = tr.fix_p(float(pred[1] * ps), guess)
        ok = new is not None
        if ok:
            c = _scaled(new, ps)
            d = c - b
            nd = float(np.hypot(*d))
            ok = nd > 0 and nd <= 2.0 * ds and float(d @ t) / nd >= cos_max
        if not ok:
            ds *= 0.5
            if ds < min_step:
                if not lo_inner < pts[-1].p < hi_inner:
                    reason = "left the parameter range (stopped by a failed step outside it)"
                    break
                reason = f"step fell below {min_step:g} at {tr.parameter} = {pts[-1].p:.6g}, " \
                         f"delta = {pts[-1].delta:.6g}"
                break
            continue
        # drop old warm starts to bound memory
        if len(pts) >= 3 and not keep_states:
            pts[-3].state = None
        pts.append(new)
        cosang = float(d @ t) / nd
        ang = math.acos(max(-1.0, min(1.0, cosang)))
        ds = min(max_step, ds * (1.5 if ang < 0.3 * max_angle else 1.0 if ang < 0.7 * max_angle else 0.7))
        if new.delta < delta_min:
            reason = "onset: delta fell below delta_min"
            break
        h_new = new.p if tr.parameter == "h" else tr.scene.h
        if new.delta > min(delta_max, _DELTA_FRACTION * h_new):
            reason = (f"delta exceeded min(delta_max, {_DELTA_FRACTION:g} h) at "
                      f"{tr.parameter} = {new.p:.6g}")
            break
        dp = new.p - pts[-2].p
        entered = entered or lo_stop <= new.p <= hi_stop
        # stop when leaving the range upward. Below it the curve may still turn back at a
        # fold (for V it must, V > 0), so for V it is followed on; for g and h the trace
        # stops there too once it has been inside the range.
        below_stop = tr.parameter != "V" and entered
        if (new.p > hi_stop and dp > 0) or (new.p < lo_stop and dp < 0 and below_stop):
            reason = "left the parameter range"
            break
    return pts, reason


def _refine_turn(tr: _Tracer, pts: list[_Pt], i: int, kind: str, tol: float) -> Fold | None:
    """Refine a turning point near pts[i]: "fold" p extremum in delta, "S" S extremum in delta,
    "delta" delta extremum in p."""
    a, b, c = pts[i - 1], pts[i], pts[i + 1]
    guess = b.state if b.state is not None else (a.state if a.state is not None else c.state)
    cache = {}
    if kind in ("fold", "S"):
        lo_x, hi_x = sorted((a.delta, c.delta))
        what = "p" if kind == "fold" else "S"
        sign = 1.0 if getattr(b, what) < getattr(a, what) else -1.0       # minimise sign * p (or S)

        def ev(x):
            if x not in cache:
                cache[x] = tr.fix_delta(x, b.p, guess)
            pt = cache[x]
            return math.inf if pt is None else sign * getattr(pt, what)
    else:
        lo_x, hi_x = sorted((a.p, c.p))
        sign = 1.0 if b.delta < a.delta else -1.0

        def ev(x):
            if x not in cache:
                cache[x] = tr.fix_p(x, guess)
            pt = cache[x]
            return math.inf if pt is None else sign * pt.delta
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
                converged=bool(r.success) and (not math.isfinite(acc) or acc <= tol))
    fold._state = best.state        # the steady state there (not a dataclass field)
    coord = (lambda q: q.p) if kind == "delta" else (lambda q: q.delta)
    fold._where = (i, coord(a), coord(b), float(r.x))
    return fold


def _turning_indices(x: np.ndarray) -> list[int]:
    dx = np.diff(x)
    return [i for i in range(1, len(x) - 1) if dx[i - 1] * dx[i] < 0]


def _onset_extrapolation(tr: _Tracer, pts: list[_Pt], delta_min: float):
    """(p, S) at delta -> 0 by linear extrapolation from the two smallest deltas of the branch end."""
    a, b = pts[-2], pts[-1]
    if b.delta > 5 * delta_min:
        return math.nan, math.nan
    # two dedicated solves at delta_min and delta_min / 2 for a clean extrapolation
    p1 = tr.fix_delta(delta_min, b.p, b.state)
    p2 = tr.fix_delta(0.5 * delta_min, b.p, p1.state if p1 else b.state) if p1 else None
    if p1 is None or p2 is None:
        p1, p2 = a, b
    slope_p = (p1.p - p2.p) / (p1.delta - p2.delta)
    slope_S = (p1.S - p2.S) / (p1.delta - p2.delta)
    return p2.p - p2.delta * slope_p, p2.S - p2.delta * slope_S


def _no_fast_branch(tr: _Tracer, lo: float, hi: float, n: int):
    """Points of the delta = 0 state in [lo, hi] and where it ends."""
    V0 = tr.V0

    def margin(p):           # >= 0 where the delta = 0 state exists (V <= onset velocity)
        sc = tr.scene_at(p)
        if tr.parameter == "V":
            return onset_velocity(sc) - p
        return onset_velocity(sc) - V0

    grid = np.linspace(lo, hi, max(n, 2))
    m = np.array([margin(p) for p in grid])
    end = math.nan
    for k in range(len(grid) - 1):
        if np.sign(m[k]) != np.sign(m[k + 1]) and np.isfinite(m[k]) and np.isfinite(m[k + 1]):
            end = brentq(margin, grid[k], grid[k + 1], xtol=1e-12, maxiter=200)
            break
    if tr.parameter == "V":
        end = onset_velocity(tr.scene)
    ps = [float(p) for p, mm in zip(grid, m) if mm >= 0]
    if math.isfinite(end) and lo <= end <= hi:
        ps.append(float(end))
    ps = sorted(set(ps))
    out = []
    for p in ps:
        sc = tr.scene_at(p)
        if tr.parameter == "V":
            sc = sc.with_V(min(p, onset_velocity(sc)))
        res = solve_bvp(sc, **tr.bvp)
        if res.success and res.delta == 0:
            out.append(_Pt(p, 0.0, res.S, sc.V, res))
    S_end = math.nan
    if math.isfinite(end):
        sc = tr.scene_at(end)
        if tr.parameter == "V":
            sc = sc.with_V(onset_velocity(sc))
        res = solve_bvp(sc, **tr.bvp)
        S_end = res.S if res.success else math.nan
    return out, end, S_end


def _seeds_at(tr: _Tracer, p: float, kw: dict) -> list[_Pt]:
    """Every fast-flow state at parameter p and wall velocity V0, for p = g or h.

    V(delta) of the scene at p is traced in delta (the V parametrisation, which
    passes its folds); each crossing of V0 is refined with the prescribed-V BVP.
    """
    sc = tr.scene_at(p)
    V0 = tr.V0
    vt = _Tracer(sc, "V", tr.bvp)
    dmin = kw["delta_min"]
    a = vt.fix_delta(dmin, V0, None)
    b = vt.fix_delta(dmin + kw["step"], V0, a.state) if a is not None else None
    seeds: list[_Pt] = []
    if b is not None:
        kv = dict(kw, inner=(0.0, math.inf), max_step=max(kw["max_step"], 0.5), keep_states=False)
        pts, _ = _trace_direction(vt, a, b, 0.0, 1.2 * V0 + 0.1, **kv)
        for q0, q1 in zip(pts[:-1], pts[1:]):
            if (q0.V - V0) * (q1.V - V0) > 0 or q1.V == q0.V:
                continue
            w = (V0 - q0.V) / (q1.V - q0.V)
            r = vt._bvp(sc, delta=q0.delta + w * (q1.delta - q0.delta))
            r2 = vt._bvp(sc, guess=r) if vt._ok(r) else None
            if vt._ok(r2) and not any(abs(r2.delta - q.delta) < 1e-3 * max(1.0, q.delta)
                                      for q in seeds):
                seeds.append(_Pt(p, r2.delta, r2.S, V0, r2))
    tr.solves += vt.solves
    return seeds


def _covered(curves: list[list[_Pt]], seed: _Pt) -> bool:
    """Whether the seed lies on one of the traced curves (interpolated at its p)."""
    for pts in curves:
        for q0, q1 in zip(pts[:-1], pts[1:]):
            lo, hi = sorted((q0.p, q1.p))
            if lo <= seed.p <= hi and hi > lo:
                w = (seed.p - q0.p) / (q1.p - q0.p)
                d = q0.delta + w * (q1.delta - q0.delta)
                if abs(d - seed.delta) <= 0.05 * max(1.0, seed.delta):
                    return True
            elif q0.p == q1.p == seed.p and min(abs(q0.delta - seed.delta),
                                                abs(q1.delta - seed.delta)) < 1e-3:
                return True
    return False


def _trace_curve(tr: _Tracer, a: _Pt, b: _Pt, both: bool, lo_stop, hi_stop, kw):
    """One connected curve through a and b: forward, and backward when ``both``."""
    states = (a.state, b.state)
    fwd, r1 = _trace_direction(tr, a, b, lo_stop, hi_stop, **kw)
    a.state, b.state = states          # the forward trace dropped them
    reasons = [r1]
    onset_pts = fwd if r1.startswith("onset") else None
    pts = fwd
    if both:
        bwd, r2 = _trace_direction(tr, b, a, lo_stop, hi_stop, **kw)
        reasons.append(r2)
        pts = bwd[::-1][:-2] + fwd
        if r2.startswith("onset"):
            onset_pts = bwd
    elif a.delta <= 1.0001 * kw["delta_min"]:
        onset_pts = [b, a]
    return pts, reasons, onset_pts


def branch(scene: Scene, p_min: float, p_max: float, *, parameter: str = "V",
           delta_min: float = 1e-3, delta_max: float | None = None, step: float = 0.02,
           max_step: float = 0.25, max_angle: float = 0.35, max_points: int = 2000,
           zero_points: int = 11, fold_tol: float = 1e-4, margin: float | None = None,
           probe: int = 3, keep_states: bool = False, stability: bool = False,
           check_resolution: bool = False, drive: str = "velocity",
           bvp_options: dict | None = None) -> Branch:
    """Every steady state of ``scene`` for a control parameter in [p_min, p_max].

    Parameters
    ----------
    scene : Scene
        The scene; all its parameters but ``parameter`` are held fixed.
    p_min, p_max : float
        Range of the parameter (``V_min``, ``V_max`` for ``parameter="V"``).
    parameter : {"V", "g", "h"}
        The control parameter. ``"g"`` needs a scene with gravity (planar).
        For ``"g"`` and ``"h"`` the wall velocity ``scene.V`` is held fixed.
    delta_min : float
        Smallest fast-flow thickness traced, in (0, 1); the fast branch's end
        at delta -> 0 (the onset) is extrapolated from there. Default 1e-3.
    delta_max : float, optional
        Stop where delta exceeds it (default: no limit beyond 0.95 h, where the
        fast flow fills the gap and the trace always stops).
    step, max_step : float
        First and largest arclength step in the plane (delta, p / p_scale)
        with p_scale = 1 for V, 0.1 for g, 10 for h (delta in grain diameters).
    max_angle : float
        Largest turn of the secant per step (rad); larger turns halve the step.
    max_points : int
        Bound on the traced points in each direction.
    zero_points : int
        Points of the delta = 0 branch over the range.
    fold_tol : float
        Tolerance on the parameter value of each fold (default 1e-4).
    margin : float, optional
        How far beyond the range the trace continues before it stops
        (default 10 % of the range, and never below p_min / 2), so that folds
        near the ends are seen; points outside the range are not returned.
    probe : int
        For ``parameter="V"``: cold prescribed-V solves at this many V in the
        range; a fast state that is not on the traced branch (an isola) starts
        another branch (default 3; 0 to skip).
    keep_states : bool
        Keep the :class:`~granflow.SteadyState` of every point in
        ``Branch.states`` (profiles, e.g. for a stability analysis); default
        False keeps memory bounded.
    stability : bool
        Give each point a linear-stability verdict (:func:`point_stability`:
        the finite-volume model with the physical mass, linearised about the
        point); fills ``stable`` and ``growth_rate``. Default False.
    check_resolution : bool
        With ``stability``: repeat each verdict at twice the resolution and
        record whether it is the same (``info["stability"]``).
    drive : {"velocity", "stress"}
        With ``stability``: how the wall is driven in the linearisation.
    bvp_options : dict, optional
        Passed to :func:`granflow.solve_bvp` (tol, max_nodes, bed_points).

    Returns
    -------
    Branch
        Points within [p_min, p_max]: branch 0 (delta = 0) and branch 1 (fast
        flow), folds and extrema of delta refined with the BVP, and the onset.
        ``status`` is 0 when the branch was followed to the ends of the range
        (or to delta -> 0 / delta_max), 1 when a step or point budget ran out
        first, 2 when no fast-flow state could be found to start from.
    """
    t0 = time.perf_counter()
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a granflow Scene, got {type(scene).__name__}")
    if parameter not in PARAMETERS:
        raise ValueError(f"parameter must be one of {PARAMETERS}, got {parameter!r}")
    if parameter == "g" and not scene.has_gravity:
        raise ValueError(f"parameter 'g' needs a scene with gravity, got a {scene.kind} scene")
    limits = {"V": (0.0, 1e3, True, True), "g": (0.0, 100.0, False, False),
              "h": (1.0, 1e4, False, False)}[parameter]
    name = {"V": "V_min"}.get(parameter, f"{parameter}_min")
    p_min = check_range(name, p_min, *limits)
    p_max = check_range(name.replace("min", "max"), p_max, *limits)
    if not p_max > p_min:
        raise ValueError(f"{name.replace('min', 'max')} = {p_max:g} must exceed {name} = {p_min:g}")
    check_range("delta_min", delta_min, 0.0, 1.0)
    check_range("step", step, 0.0, 10.0)
    check_range("max_step", max_step, 0.0, 10.0)
    check_range("max_angle", max_angle, 0.0, math.pi / 2)
    max_points = int(check_range("max_points", max_points, 3, 1e6, False, False))
    probe = int(check_range("probe", probe, 0, 1000, False, False))
    zero_points = int(check_range("zero_points", zero_points, 2, 1e5, False, False))
    check_range("fold_tol", fold_tol, 0.0, 1.0)
    delta_max = math.inf if delta_max is None else check_range("delta_max", delta_max, 0.0, math.inf)
    margin = 0.1 * (p_max - p_min) if margin is None else check_range(
        "margin", margin, 0.0, math.inf, False, True)
    lo_stop, hi_stop = max(p_min - margin, 0.5 * p_min), p_max + margin
    step = min(step, max_step)

    tr = _Tracer(scene, parameter, bvp_options or {})
    info: dict[str, Any] = {}
    # -- the delta = 0 branch -----------------------------------------------------------
    zero, no_fast_end, no_fast_S = _no_fast_branch(tr, p_min, p_max, zero_points)
    onset = Onset(parameter=parameter, no_fast_end=no_fast_end, no_fast_S=no_fast_S)

    # -- the fast branches ----------------------------------------------------------
    kw = dict(delta_min=delta_min, delta_max=delta_max, step=step, max_step=max_step,
              max_angle=max_angle, max_points=max_points, inner=(p_min, p_max),
              keep_states=keep_states or stability)
    ps = _P_SCALE[parameter]
    curves: list[list[_Pt]] = []
    reasons: list[str] = []
    if parameter == "V":
        a = tr.fix_delta(delta_min, p_min, None)
        b = tr.fix_delta(delta_min + step, p_min, a.state) if a is not None else None
        if b is not None:
            pts, rs, onset_pts = _trace_curve(tr, a, b, False, lo_stop, hi_stop, kw)
            curves.append(pts)
            reasons += rs
            if onset_pts is not None:
                onset.fast_end, onset.fast_end_S = _onset_extrapolation(tr, onset_pts, delta_min)
        for p in (np.linspace(p_min, p_max, probe) if probe > 0 else []):
            res = tr._bvp(scene.with_V(float(p)))
            if not tr._ok(res):
                continue
            seed = _Pt(float(p), res.delta, res.S, float(p), res)
            if _covered(curves, seed):
                continue
            log.info("probe at V = %g found a state off the traced branch (delta = %g)",
                     p, res.delta)
            b = tr.fix_p(seed.p * (1 + step), res)
            if b is None:
                continue
            pts, rs, onset_pts = _trace_curve(tr, seed, b, True, lo_stop, hi_stop, kw)
            curves.append(pts)
            reasons += rs
    else:
        for p in (p_min, 0.5 * (p_min + p_max), p_max):
            for seed in _seeds_at(tr, float(p), kw):
                if _covered(curves, seed):
                    continue
                sgn = 1.0 if seed.p + step * ps <= p_max else -1.0
                b = tr.fix_p(seed.p + sgn * step * ps, seed.state)
                if b is None:
                    continue
                a_, b_ = (seed, b) if sgn > 0 else (b, seed)
                pts, rs, onset_pts = _trace_curve(tr, a_, b_, True, lo_stop, hi_stop, kw)
                curves.append(pts)
                reasons += rs
                if onset_pts is not None and not math.isfinite(onset.fast_end):
                    onset.fast_end, onset.fast_end_S = _onset_extrapolation(tr, onset_pts,
                                                                            delta_min)
    if not curves:
        reasons = ["no fast-flow state found to start from"]
        status = STATUS_FAILED if not zero else STATUS_SUCCESS
        message = ("no fast-flow state found in the range" +
                   ("" if zero else "; no state without fast flow either"))
    else:
        bad = [r for r in reasons if not (r.startswith("onset") or r.startswith("left")
                                          or r.startswith("delta exceeded"))]
        status = STATUS_NOT_CONVERGED if bad else STATUS_SUCCESS
        message = "; ".join(reasons)
    info["stop"] = reasons
    tol_c = 1e-3
    onset.connected = bool(math.isfinite(onset.fast_end) and math.isfinite(onset.no_fast_end)
                           and abs(onset.gap) <= tol_c and abs(onset.S_jump) <= tol_c)

    # -- turning points -----------------------------------------------------------------
    folds: list[Fold] = []
    for cid, pts in enumerate(curves, start=1):
        if len(pts) < 3:
            continue
        pv = np.array([q.p for q in pts])
        dv = np.array([q.delta for q in pts])
        Sv = np.array([q.S for q in pts])
        for kind, idx in (("fold", _turning_indices(pv)), ("delta", _turning_indices(dv)),
                          ("S", _turning_indices(Sv))):
            for i in idx:
                f = _refine_turn(tr, pts, i, kind, fold_tol)
                if f is not None:
                    f.branch = cid
                    folds.append(f)
    folds = [f for f in folds if p_min <= f.value <= p_max]
    folds.sort(key=lambda f: (f.branch, f.delta))
    # -- assemble, clipped to the range --------------------------------------------------
    rows = [(q.p, q.V, 0.0, q.S, 0, 0, q.state) for q in zero]
    for cid, pts in enumerate(curves, start=1):
        rows_c = [(q.p, q.V, q.delta, q.S, cid, 0, q.state) for q in pts]
        # the refined turning points become points too, between their neighbours: on the
        # side of pts[i] (the traced extreme) where the refined coordinate lies
        mine = [f for f in folds if f.branch == cid and getattr(f, "_where", None)]
        for f in sorted(mine, key=lambda f: f._where[0], reverse=True):
            i, xa, xb, x = f._where
            at = i if (x - xb) * (xa - xb) > 0 else i + 1
            rows_c.insert(at, (f.value, f.V, f.delta, f.S, cid, 0, getattr(f, "_state", None)))
        # segments: monotone pieces in p, counted along the curve (a fold point ends its piece)
        pv = np.array([r[0] for r in rows_c])
        seg = np.zeros(len(rows_c), dtype=int)
        for i in (_turning_indices(pv) if len(rows_c) >= 3 else []):
            seg[i + 1:] += 1
        rows += [r[:5] + (int(sg), r[6]) for r, sg in zip(rows_c, seg) if p_min <= r[0] <= p_max]
    arr = np.array([r[:6] for r in rows], dtype=float).reshape(-1, 6)
    if keep_states:
        info["states"] = [r[6] for r in rows]
    info["solves"] = tr.solves
    stable = growth = None
    if stability:
        t_st = time.perf_counter()
        verdicts = [point_stability(r[6], check_resolution=check_resolution, drive=drive)
                    if r[6] is not None else dict(verdict=None, message="no state kept")
                    for r in rows]
        info["stability"] = verdicts
        info["stability_seconds"] = time.perf_counter() - t_st
        stable = np.array([np.nan if v.get("stable") is None else float(v["stable"])
                           for v in verdicts])
        growth = np.array([v.get("growth_rate", np.nan) if v.get("growth_rate") is not None
                           else np.nan for v in verdicts], dtype=float)
    res = Branch(scene=scene, parameter=parameter, value=arr[:, 0], V=arr[:, 1], delta=arr[:, 2],
                 S=arr[:, 3], branch=arr[:, 4].astype(int), segment=arr[:, 5].astype(int),
                 folds=folds, onset=onset, stable=stable, growth_rate=growth, status=status,
                 message=message, seconds=time.perf_counter() - t0, info=info)
    log.info("branch %s: %d points, %d folds, %d BVP solves, %.2f s", parameter, len(res),
             len(res.fold_points), tr.solves, res.seconds)
    return res


def states_at(scene: Scene, *, delta_min: float = 1e-3, max_step: float = 0.25,
              bvp_options: dict | None = None) -> list:
    """Every steady state of ``scene`` at its wall velocity ``scene.V``.

    The state without fast flow (when V <= onset_velocity) and each fast-flow
    state, found as the crossings of V(delta) = V along the fast branch traced
    in delta from ``delta_min`` (so states on both sides of a fold are found).

    Returns
    -------
    list of SteadyState
        Sorted by delta (the delta = 0 state first); empty if none converged.
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a granflow Scene, got {type(scene).__name__}")
    check_range("delta_min", delta_min, 0.0, 1.0)
    check_range("max_step", max_step, 0.0, 10.0)
    bvp = dict(bvp_options or {})
    out = []
    if scene.V <= onset_velocity(scene):
        r0 = solve_bvp(scene, **bvp)
        if r0.success:
            out.append(r0)
    # a tracer whose parameter (h) is held at its value: seeds at V = scene.V
    tr = _Tracer(scene, "h", bvp)
    kw = dict(delta_min=delta_min, delta_max=math.inf, step=min(0.02, max_step),
              max_step=max_step, max_angle=0.35, max_points=2000, inner=(0.0, math.inf))
    out += [q.state for q in _seeds_at(tr, scene.h, kw)]
    return sorted(out, key=lambda r: r.delta)


def point_stability(state, *, check_resolution: bool = False, n_eigs: int = 3,
                    tol: float = 1e-8, match_tol: float = 0.05,
                    drive: str = "velocity") -> dict[str, Any]:
    """Linear stability of one steady state (wall driven at its V, or at its S).

    The state is taken onto the finite-volume model of the transient solver
    (``solve_transient`` warm-started from it, which converges to the nearby
    discrete steady state), and that model, with its physical mass matrix, is
    linearised there (:func:`granflow.studies.stability.linear_stability`, with
    the model's coloured finite-difference Jacobian).

    Parameters
    ----------
    state : SteadyState
        A converged steady state (from the BVP, say).
    check_resolution : bool
        Repeat at twice the resolution (half the fine-zone spacing) and report
        whether the verdict is the same.
    n_eigs : int
        Leading eigenvalues kept.
    tol : float
        Growth rates within +-tol are "marginal".
    match_tol : float
        The discrete state must have delta within max(match_tol, 5 %) of the
        given state's, or the verdict is withheld (it would belong to another state).
    drive : {"velocity", "stress"}
        Linearise with the wall held at the state's V (the paper's case) or at
        its wall stress S (a slider pulled by a given force).

    Returns
    -------
    dict
        ``stable`` (bool, or None when no verdict), ``growth_rate``,
        ``verdict`` ("stable", "unstable", "marginal" or None), ``eigenvalues``
        (list of [re, im]), ``delta_discrete``, ``n`` (unknowns), ``seconds``,
        ``message``; with ``check_resolution`` also ``growth_rate_2x``,
        ``verdict_2x`` and ``resolution_converged``.
    """
    from ..solvers.transient import solve_transient
    from .stability import state_stability

    t0 = time.perf_counter()
    if state is None or not getattr(state, "success", False):
        return dict(stable=None, growth_rate=None, verdict=None,
                    message="no converged state to analyse", seconds=0.0)

    def one(dx_fine=None):
        kw = {} if dx_fine is None else dict(dx_fine=dx_fine)
        tr = solve_transient(state.scene, initial=state, **kw)
        if not tr.success:
            return None, f"the finite-volume model did not converge near the state: {tr.message}"
        d_ok = abs(tr.delta - state.delta) <= max(match_tol, 0.05 * state.delta)
        if not d_ok:
            return None, (f"the finite-volume model converged to another state (delta "
                          f"{tr.delta:.4g} instead of {state.delta:.4g})")
        ls = state_stability(tr, drive=drive, n_eigs=n_eigs, tol=tol)
        return (ls, tr), "ok"

    with np.errstate(all="ignore"):
        out, msg = one()
        if out is None:
            return dict(stable=None, growth_rate=None, verdict=None, message=msg,
                        seconds=time.perf_counter() - t0)
        ls, tr = out
        res = dict(stable=None if ls.verdict == "marginal" else bool(ls.stable),
                   growth_rate=float(ls.growth_rate), verdict=ls.verdict,
                   eigenvalues=[[float(w.real), float(w.imag)] for w in ls.eigenvalues],
                   delta_discrete=float(tr.delta), n=int(ls.info.get("n", 0)),
                   residual_norm=float(ls.residual_norm), message="ok")
        if check_resolution:
            out2, msg2 = one(0.5 * tr.info["dx_fine"])
            if out2 is None:
                res.update(growth_rate_2x=None, verdict_2x=None, resolution_converged=False,
                           message=f"at twice the resolution: {msg2}")
            else:
                ls2 = out2[0]
                res.update(growth_rate_2x=float(ls2.growth_rate), verdict_2x=ls2.verdict,
                           resolution_converged=ls2.verdict == ls.verdict)
    res["seconds"] = time.perf_counter() - t0
    return res
