"""The continuation engine behind :func:`granflow.branch`: correctors, the tracer and turns.

A steady state with fast flow is a point (delta, p) of a curve, p the control
parameter. :class:`Tracer` holds the two correctors (delta fixed, p fixed);
:func:`trace_direction` follows the curve by pseudo-arclength steps with the
local parametrisation, :func:`trace_curve` both ways from two points (the
turns between traced points are refined in :mod:`granflow.studies.branches.turns`).
:func:`no_fast_branch` gives the state without fast
flow (delta = 0) and where it ends, :func:`seeds_at` every fast-flow state at
one parameter value.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, NamedTuple

import numpy as np
from scipy.optimize import brentq

from ...scenes.base import H_RANGE, V_RANGE, Scene
from ...scenes.planar import G_RANGE
from ...solvers.bvp.bed_profiles import onset_velocity
from ...solvers.bvp.solve import solve_bvp
from ...solvers.result import SteadyState
from .journal import MISSING, log_number

log = logging.getLogger(__name__)

__all__ = ["PARAMETERS", "P_SCALE", "RANGES", "Point", "Replayed", "TraceOptions", "Tracer",
           "trace_direction", "trace_curve", "onset_extrapolation", "no_fast_branch",
           "seeds_at", "covered"]

#: Control parameters that :func:`granflow.branch` can vary.
PARAMETERS = ("V", "g", "h")

#: Allowed range of each parameter, as (low, high, low_open, high_open): the scenes' ranges.
RANGES = {"V": (*V_RANGE, True, True), "g": (*G_RANGE, False, False),
          "h": (*H_RANGE, False, False)}

#: Default scale of each parameter in the arclength (delta is scaled by one grain diameter).
P_SCALE = {"V": 1.0, "g": 0.1, "h": 10.0}

_SECANT_ITER = 12          # bound on the secant iterations of the delta-fixed corrector (p = g, h)
_MIN_STEP_FACTOR = 1e-4    # smallest step, relative to max_step
_DELTA_FRACTION = 0.95     # the trace stops where the fast flow fills this fraction of the gap
_SEED_V_STEPS = 20.0       # seeds at a large V0: V scaled by V0 / this in the arclength


@dataclass
class Point:
    """One traced state: parameter p, fast-flow thickness, wall stress, wall velocity."""

    p: float
    delta: float
    S: float
    V: float
    state: Any = None       # SteadyState (warm start), dropped once far behind
    replayed: bool = False  # read back from the log of an earlier run (no state)

    def __post_init__(self):
        if isinstance(self.state, Replayed):
            self.state, self.replayed = None, True
        self.p, self.delta, self.S, self.V = (float(v) for v in (self.p, self.delta, self.S, self.V))


class _ReplayedScene(NamedTuple):
    V: float


@dataclass
class Replayed:
    """The outcome of a BVP solve read back from a log: the scalars, no profiles."""

    success: bool
    delta: float
    S: float
    scene: _ReplayedScene

    @classmethod
    def of(cls, value: dict) -> Replayed:
        return cls(bool(value["success"]), float(value["delta"]), float(value["S"]),
                   _ReplayedScene(float(value["V"])))


def _summary(res) -> dict | None:
    """What the log keeps of a solve: the scalars the tracer reads."""
    if res is None:
        return None
    return dict(success=bool(res.success), delta=float(res.delta), S=float(res.S),
                V=float(res.scene.V))


@dataclass(frozen=True)
class TraceOptions:
    """How one curve is followed (see :func:`granflow.branch` for the meaning of each)."""

    delta_min: float
    delta_max: float
    step: float
    max_step: float
    max_angle: float
    max_points: int
    inner: tuple[float, float]
    keep_states: bool = False


def in_range(parameter: str, p: float) -> bool:
    """Whether p lies in the allowed range of the parameter."""
    lo, hi, lo_open, hi_open = RANGES[parameter]
    return (p > lo if lo_open else p >= lo) and (p < hi if hi_open else p <= hi)


class Tracer:
    """Corrector solves in the (delta, p) plane for one scene and one parameter."""

    def __init__(self, scene: Scene, parameter: str, bvp_options: dict,
                 journal=None, p_scale: float | None = None):
        self.scene = scene
        self.parameter = parameter
        #: scale of the parameter in the arclength (default P_SCALE[parameter])
        self.p_scale = P_SCALE[parameter] if p_scale is None else float(p_scale)
        self.V0 = scene.V
        self.bvp = dict(bvp_options)
        self.solves = 0
        self.journal = journal      # a Journal: solves are read from and written to its log

    def scene_at(self, p: float) -> Scene:
        if self.parameter == "V":
            return self.scene.with_V(p)
        return self.scene.replace(**{self.parameter: p})

    def valid_p(self, p: float, delta: float = 0.0) -> bool:
        if not math.isfinite(p) or not in_range(self.parameter, p):
            return False
        return self.parameter != "h" or p >= 1.0001 * delta

    def bvp_solve(self, scene, *, count: bool = True, logged: bool = True, **kw):
        """One BVP solve; None when the scene or delta is outside a validated range.

        With a journal the outcome is read from its log when it is there (a
        :class:`Replayed`, without profiles) and logged otherwise. ``count``:
        add it to :attr:`solves`; ``logged``: use the journal.
        """
        journal = self.journal if logged else None
        key = None
        if journal is not None:
            key = (f"bvp h={log_number(scene.h)} V={log_number(scene.V)}"
                   + (f" g={log_number(scene.g)}" if scene.has_gravity else "")
                   + (f" delta={log_number(kw['delta'])}" if kw.get("delta") is not None else ""))
            hit = journal.take(key)
            if hit is not MISSING:
                return None if hit is None else Replayed.of(hit)
        if isinstance(kw.get("guess"), Replayed):
            kw["guess"] = None
        self.solves += bool(count)
        try:
            res = solve_bvp(scene, **kw, **self.bvp)
        except ValueError as exc:          # a step outside a validated range
            log.debug("corrector rejected: %s", exc)
            res = None
        if journal is not None:
            journal.put(key, _summary(res))
        return res

    @staticmethod
    def ok(res) -> bool:
        """A converged fast-flow state with finite, positive S and V."""
        return (res is not None and res.success and res.delta > 0 and math.isfinite(res.S)
                and res.S > 0 and math.isfinite(res.scene.V) and res.scene.V > 0)

    def fix_p(self, p: float, guess) -> Point | None:
        """The prescribed-p (natural) corrector, warm-started."""
        if not self.valid_p(p, guess.delta if guess is not None else 0.0):
            return None
        sc = self.scene_at(p)
        res = self.bvp_solve(sc, guess=guess)
        if not self.ok(res) or res.delta >= sc.h:
            return None
        return Point(p, res.delta, res.S, res.scene.V, res)

    def fix_delta(self, delta: float, p_pred: float, guess) -> Point | None:
        """The prescribed-delta corrector: V(delta) directly, or a secant in p on V(delta; p) = V."""
        if not (delta > 0):
            return None
        if self.parameter == "V":
            if delta >= self.scene.h:
                return None
            res = self.bvp_solve(self.scene, delta=delta, guess=guess)
            if not self.ok(res):
                return None
            return Point(res.scene.V, delta, res.S, res.scene.V, res)
        return self._secant_in_p(delta, p_pred, guess)

    def _secant_in_p(self, delta: float, p_pred: float, guess) -> Point | None:
        """V fixed, p unknown: a bounded secant iteration on F(p) = V(delta; p) - V0."""
        dp = 1e-3 * P_SCALE[self.parameter]

        def F(p):
            if not self.valid_p(p, delta) or delta >= self.scene_at(p).h:
                return None, None
            res = self.bvp_solve(self.scene_at(p), delta=delta, guess=guess)
            if not self.ok(res):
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
            lim = 0.5 * P_SCALE[self.parameter]
            pc = pb + max(-lim, min(lim, step))
            Fc, rc = F(pc)
            if Fc is None:
                return None
            pa, Fa, pb, Fb, rb = pb, Fb, pc, Fc, rc
        else:
            if abs(Fb) > 1e-7 * max(1.0, self.V0):
                return None
        return Point(pb, delta, rb.S, self.V0, rb)


def _scaled(pt: Point, ps: float) -> np.ndarray:
    return np.array([pt.delta, pt.p / ps])


def _corrector(tr: Tracer, pts: list[Point], ds: float, ps: float):
    """Predict along the secant of the last two points and correct; (new point, tangent)."""
    a, b = _scaled(pts[-2], ps), _scaled(pts[-1], ps)
    t = b - a
    nt = float(np.hypot(*t))
    if not nt > 0:
        return None, None
    t /= nt
    pred = b + ds * t
    guess = pts[-1].state
    if abs(t[0]) >= abs(t[1]):
        return tr.fix_delta(float(pred[0]), float(pred[1] * ps), guess), t
    return tr.fix_p(float(pred[1] * ps), guess), t


def _stop_reason(tr: Tracer, pts: list[Point], lo_stop, hi_stop, opt: TraceOptions,
                 entered: bool) -> str | None:
    """Why the trace stops at its newest point, or None to go on."""
    new = pts[-1]
    if new.delta < opt.delta_min:
        return "onset: delta fell below delta_min"
    h_new = new.p if tr.parameter == "h" else tr.scene.h
    if new.delta > min(opt.delta_max, _DELTA_FRACTION * h_new):
        return (f"delta exceeded min(delta_max, {_DELTA_FRACTION:g} h) at "
                f"{tr.parameter} = {new.p:.6g}")
    dp = new.p - pts[-2].p
    # stop when leaving the range upward. Below it the curve may still turn back at a
    # fold (for V it must, V > 0), so for V it is followed on; for g and h the trace
    # stops there too once it has been inside the range.
    below_stop = tr.parameter != "V" and entered
    if (new.p > hi_stop and dp > 0) or (new.p < lo_stop and dp < 0 and below_stop):
        return "left the parameter range"
    return None


def trace_direction(tr: Tracer, first: Point, second: Point, lo_stop, hi_stop,
                    opt: TraceOptions, on_point: Callable[[Point], None] | None = None):
    """Follow the curve from (first, second) onward; returns the points and the stop reason.

    ``on_point(point)`` is called for each new point as it is accepted.
    """
    ps = tr.p_scale
    pts = [first, second]
    ds = opt.step
    min_step = _MIN_STEP_FACTOR * opt.max_step
    reason = "point budget exhausted"
    cos_max = math.cos(opt.max_angle)
    lo_inner, hi_inner = opt.inner
    entered = any(lo_stop <= q.p <= hi_stop for q in pts)
    while len(pts) < opt.max_points:
        new, t = _corrector(tr, pts, ds, ps)
        if t is None:
            reason = "zero secant"
            break
        ok = new is not None
        if ok:
            d = _scaled(new, ps) - _scaled(pts[-1], ps)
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
        # drop old warm starts to bound memory, except around a turn (refined later)
        if len(pts) >= 3 and not opt.keep_states and not _near_turn(pts, len(pts) - 3):
            pts[-3].state = None
        pts.append(new)
        if on_point is not None:
            on_point(new)
        ang = math.acos(max(-1.0, min(1.0, float(d @ t) / nd)))
        ds = min(opt.max_step, ds * (1.5 if ang < 0.3 * opt.max_angle
                                     else 1.0 if ang < 0.7 * opt.max_angle else 0.7))
        entered = entered or lo_stop <= new.p <= hi_stop
        stop = _stop_reason(tr, pts, lo_stop, hi_stop, opt, entered)
        if stop is not None:
            reason = stop
            break
    return pts, reason


def _near_turn(pts: list[Point], k: int) -> bool:
    """Whether p, delta or S turns at pts[k - 1], pts[k] or pts[k + 1]."""
    for j in (k - 1, k, k + 1):
        if 1 <= j <= len(pts) - 2:
            a, b, c = pts[j - 1], pts[j], pts[j + 1]
            if any((getattr(b, x) - getattr(a, x)) * (getattr(c, x) - getattr(b, x)) < 0
                   for x in ("p", "delta", "S")):
                return True
    return False


def trace_curve(tr: Tracer, a: Point, b: Point, both: bool, lo_stop, hi_stop,
                opt: TraceOptions, on_point: Callable[[Point], None] | None = None):
    """One connected curve through a and b: forward, and backward when ``both``.

    Returns the points in order along the curve, the stop reason of each
    direction, and the points of the end that reached delta_min (or None).
    ``on_point(point)`` is called for a, b and each point as it is accepted.
    """
    if on_point is not None:
        on_point(a)
        on_point(b)
    states = (a.state, b.state)
    fwd, r1 = trace_direction(tr, a, b, lo_stop, hi_stop, opt, on_point)
    a.state, b.state = states          # the forward trace dropped them
    reasons = [r1]
    onset_pts = fwd if r1.startswith("onset") else None
    pts = fwd
    if both:
        bwd, r2 = trace_direction(tr, b, a, lo_stop, hi_stop, opt, on_point)
        reasons.append(r2)
        pts = bwd[::-1][:-2] + fwd
        if r2.startswith("onset"):
            onset_pts = bwd
    elif a.delta <= 1.0001 * opt.delta_min:
        onset_pts = [b, a]
    return pts, reasons, onset_pts


def onset_extrapolation(tr: Tracer, pts: list[Point], delta_min: float):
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


def no_fast_branch(tr: Tracer, lo: float, hi: float, n: int):
    """Points of the delta = 0 state in [lo, hi], where it ends and its S there."""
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
    out = []
    for p in sorted(set(ps)):
        sc = tr.scene_at(p)
        if tr.parameter == "V":
            sc = sc.with_V(min(p, onset_velocity(sc)))
        res = tr.bvp_solve(sc, count=False)
        if res is not None and res.success and res.delta == 0:
            out.append(Point(p, 0.0, res.S, sc.V, res))
    S_end = math.nan
    if math.isfinite(end):
        sc = tr.scene_at(end)
        if tr.parameter == "V":
            sc = sc.with_V(onset_velocity(sc))
        res = tr.bvp_solve(sc, count=False)
        S_end = res.S if res is not None and res.success else math.nan
    return out, end, S_end


def seeds_at(tr: Tracer, p: float, opt: TraceOptions) -> list[Point]:
    """Every fast-flow state at parameter p and wall velocity V0, for p = g or h.

    V(delta) of the scene at p is traced in delta (the V parametrisation, which
    passes its folds); each crossing of V0 is refined with the prescribed-V BVP.
    Each state's ``info["segment"]`` says where it lies on V(delta): "lower"
    on the piece from delta_min to the first turn of V(delta) along which V
    falls as delta grows (delta decreases as V grows), "upper" beyond.
    """
    sc = tr.scene_at(p)
    V0 = tr.V0
    # V in the arclength on the scale of V0 when that is large, so that a bounded number of
    # steps reaches it (each step changes V by at most max_step * V0 / 20)
    vt = Tracer(sc, "V", tr.bvp, tr.journal, p_scale=max(1.0, V0 / _SEED_V_STEPS))
    a = vt.fix_delta(opt.delta_min, V0, None)
    b = vt.fix_delta(opt.delta_min + opt.step, V0, a.state) if a is not None else None
    seeds: list[Point] = []
    if b is not None:
        big = 0.5 if V0 <= _SEED_V_STEPS else 1.0
        ov = replace(opt, inner=(0.0, math.inf), max_step=max(opt.max_step, big),
                     keep_states=False)
        warm: dict[int, Any] = {}           # the state beside each crossing of V0, kept
        last = b

        def keep(new):
            nonlocal last
            if (last.V - V0) * (new.V - V0) <= 0:
                warm[id(new)] = new.state if new.state is not None else last.state
            last = new
        pts, _ = trace_direction(vt, a, b, 0.0, 1.2 * V0 + 0.1, ov, keep)
        # the lower segment: from delta_min to the first turn of V(delta), V falling
        falls = [q1.V < q0.V for q0, q1 in zip(pts[:-1], pts[1:])]
        first_turn = falls.index(False) if False in falls else len(falls)
        for j, (q0, q1) in enumerate(zip(pts[:-1], pts[1:])):
            if (q0.V - V0) * (q1.V - V0) > 0 or q1.V == q0.V:
                continue
            w = (V0 - q0.V) / (q1.V - q0.V)
            near = warm.get(id(q1), q1.state if q1.state is not None else q0.state)
            r = vt.bvp_solve(sc, delta=q0.delta + w * (q1.delta - q0.delta), guess=near)
            r2 = vt.bvp_solve(sc, guess=r) if vt.ok(r) else None
            if vt.ok(r2) and not any(abs(r2.delta - q.delta) < 1e-3 * max(1.0, q.delta)
                                     for q in seeds):
                if isinstance(r2, SteadyState):
                    r2.info["segment"] = "lower" if j < first_turn else "upper"
                seeds.append(Point(p, r2.delta, r2.S, V0, r2))
    tr.solves += vt.solves
    return seeds


def covered(curves: list[list[Point]], seed: Point) -> bool:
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
