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

With ``stability=True`` (or ``"sharp"``) each point gets the verdict of
:func:`granflow.studies.stability.verdicts.point_stability` from the sharp-interface
reference (:func:`granflow.solvers.sharp.sharp_stability`, linearised about
the BVP state, regular at folds); with ``stability="fv"`` from the
finite-volume model of the transient solver, with its physical mass, on a
mesh fitted to the point's interface.

Each point can be reported as it is found (``callback=``) and written to a
file (``out=``) from which a rerun with the same arguments resumes
(:mod:`granflow.studies.branches.journal`).

With a verdict at every point, the points where the leading rate crosses
zero (Hopf points and real crossings) are located between neighbouring
points of opposite sign (:mod:`granflow.studies.branches.crossings`), and
:meth:`Branch.stability_ranges` cuts each branch at folds and crossings.

The result objects are in :mod:`granflow.studies.branches.results`, the continuation
engine (correctors, tracer) in :mod:`granflow.studies.branches.continuation`, the
refinement of turns in :mod:`granflow.studies.branches.turns`, the rows (turns and
the states at the ends of the range among the traced points) in
:mod:`granflow.studies.branches.rows`, what happens to each point found in
:mod:`granflow.studies.branches.recorder`, :func:`states_at` in
:mod:`granflow.studies.branches.states`; this module assembles them.
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...physics.material import check_range
from ...scenes.base import Scene
from ...scenes.boundaries import DRIVES
from ...solvers.result import STATUS_FAILED, STATUS_NOT_CONVERGED, STATUS_SUCCESS
from ..stability.verdicts import METHODS as STABILITY_METHODS
from ..stability.verdicts import point_stability
from .continuation import (
    P_SCALE,
    PARAMETERS,
    RANGES,
    Point,
    TraceOptions,
    Tracer,
    covered,
    no_fast_branch,
    onset_extrapolation,
    seeds_at,
    trace_curve,
)
from .crossings import CROSSING_TOL, locate_crossings
from .journal import FORMAT
from .recorder import Recorder, open_journal, signature
from .results import Branch, Crossing, Fold, Onset
from .rows import assemble_rows, range_ends, turns_of
from .states import states_at
from .tables import csv_columns

log = logging.getLogger(__name__)

__all__ = ["branch", "states_at", "point_stability", "Branch", "Fold", "Crossing", "Onset",
           "PARAMETERS"]


_CONNECTED_TOL = 1e-3      # the two ends of the onset meet within this, in p and in S


@dataclass(frozen=True)
class _Settings:
    """The validated arguments of :func:`branch`."""

    p_min: float
    p_max: float
    lo_stop: float          # the trace stops beyond these (the range and its margin)
    hi_stop: float
    zero_points: int
    probe: int
    fold_tol: float
    trace: TraceOptions


def _settings(scene, p_min, p_max, parameter, *, delta_min, delta_max, step, max_step,
              max_angle, max_points, zero_points, fold_tol, margin, probe,
              keep_states, drive) -> _Settings:
    """Check every argument of :func:`branch` (ValueError naming the parameter)."""
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a granflow Scene, got {type(scene).__name__}")
    if parameter not in PARAMETERS:
        raise ValueError(f"parameter must be one of {PARAMETERS}, got {parameter!r}")
    if parameter == "g" and not scene.has_gravity:
        raise ValueError(f"parameter 'g' needs a scene with gravity, got a {scene.kind} scene")
    if drive not in DRIVES:
        raise ValueError(f"drive = {drive!r} is not allowed: choose one of {DRIVES}")
    limits = RANGES[parameter]
    name_min, name_max = f"{parameter}_min", f"{parameter}_max"
    p_min = check_range(name_min, p_min, *limits)
    p_max = check_range(name_max, p_max, *limits)
    if not p_max > p_min:
        raise ValueError(f"{name_max} = {p_max:g} must exceed {name_min} = {p_min:g}")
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
    trace = TraceOptions(delta_min=delta_min, delta_max=delta_max, step=min(step, max_step),
                         max_step=max_step, max_angle=max_angle, max_points=max_points,
                         inner=(p_min, p_max), keep_states=keep_states)
    return _Settings(p_min=p_min, p_max=p_max, lo_stop=max(p_min - margin, 0.5 * p_min),
                     hi_stop=p_max + margin, zero_points=zero_points, probe=probe,
                     fold_tol=fold_tol, trace=trace)


def _curves_in_V(tr: Tracer, cfg: _Settings, onset: Onset, rec: Recorder):
    """The fast branch from its delta -> 0 end, then any branch that a cold probe finds off it."""
    opt = cfg.trace
    curves: list[list[Point]] = []
    reasons: list[str] = []
    a = tr.fix_delta(opt.delta_min, cfg.p_min, None)
    b = tr.fix_delta(opt.delta_min + opt.step, cfg.p_min, a.state) if a is not None else None
    if b is not None:
        pts, rs, onset_pts = trace_curve(tr, a, b, False, cfg.lo_stop, cfg.hi_stop, opt,
                                         rec.on_curve(len(curves) + 1))
        curves.append(pts)
        reasons += rs
        if onset_pts is not None:
            onset.fast_end, onset.fast_end_S = onset_extrapolation(tr, onset_pts, opt.delta_min)
    for p in (np.linspace(cfg.p_min, cfg.p_max, cfg.probe) if cfg.probe > 0 else []):
        res = tr.bvp_solve(tr.scene.with_V(float(p)))
        if not tr.ok(res):
            continue
        seed = Point(float(p), res.delta, res.S, float(p), res)
        if covered(curves, seed):
            continue
        log.info("probe at V = %g found a state off the traced branch (delta = %g)",
                 p, res.delta)
        b = tr.fix_p(seed.p * (1 + opt.step), res)
        if b is None:
            continue
        pts, rs, _ = trace_curve(tr, seed, b, True, cfg.lo_stop, cfg.hi_stop, opt,
                                 rec.on_curve(len(curves) + 1))
        curves.append(pts)
        reasons += rs
    return curves, reasons


def _curves_in_p(tr: Tracer, cfg: _Settings, onset: Onset, rec: Recorder):
    """For p = g or h: every curve through the states at both ends and the middle of the range."""
    opt = cfg.trace
    ps = P_SCALE[tr.parameter]
    curves: list[list[Point]] = []
    reasons: list[str] = []
    for p in (cfg.p_min, 0.5 * (cfg.p_min + cfg.p_max), cfg.p_max):
        for seed in seeds_at(tr, float(p), opt):
            if covered(curves, seed):
                continue
            sgn = 1.0 if seed.p + opt.step * ps <= cfg.p_max else -1.0
            b = tr.fix_p(seed.p + sgn * opt.step * ps, seed.state)
            if b is None:
                continue
            a_, b_ = (seed, b) if sgn > 0 else (b, seed)
            pts, rs, onset_pts = trace_curve(tr, a_, b_, True, cfg.lo_stop, cfg.hi_stop, opt,
                                             rec.on_curve(len(curves) + 1))
            curves.append(pts)
            reasons += rs
            if onset_pts is not None and not math.isfinite(onset.fast_end):
                onset.fast_end, onset.fast_end_S = onset_extrapolation(tr, onset_pts,
                                                                       opt.delta_min)
    return curves, reasons


def _outcome(curves, zero, reasons):
    """(status, message, stop reasons) of the trace."""
    if not curves:
        reasons = ["no fast-flow state found to start from"]
        status = STATUS_FAILED if not zero else STATUS_SUCCESS
        message = ("no fast-flow state found in the range" +
                   ("" if zero else "; no state without fast flow either"))
        return status, message, reasons
    bad = [r for r in reasons if not (r.startswith("onset") or r.startswith("left")
                                      or r.startswith("delta exceeded"))]
    status = STATUS_NOT_CONVERGED if bad else STATUS_SUCCESS
    return status, "; ".join(reasons), reasons


def _connected(onset: Onset) -> bool:
    return bool(math.isfinite(onset.fast_end) and math.isfinite(onset.no_fast_end)
                and abs(onset.gap) <= _CONNECTED_TOL and abs(onset.S_jump) <= _CONNECTED_TOL)


def branch(scene: Scene, p_min: float, p_max: float, *, parameter: str = "V",
           delta_min: float = 1e-3, delta_max: float | None = None, step: float = 0.02,
           max_step: float = 0.25, max_angle: float = 0.35, max_points: int = 2000,
           zero_points: int = 11, fold_tol: float = 1e-4, crossing_tol: float = CROSSING_TOL,
           margin: float | None = None,
           probe: int = 3, keep_states: bool = False, stability: bool | str = False,
           check_resolution: bool = False, drive: str = "velocity",
           stability_options: dict | None = None, bvp_options: dict | None = None,
           callback: Callable[[dict], None] | None = None,
           out: str | os.PathLike | None = None) -> Branch:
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
    crossing_tol : float
        With ``stability``: tolerance on the parameter value of each point
        where the leading rate crosses zero (``Branch.hopf_points``), in units
        of the parameter's scale (1 for V, 0.1 for g, 10 for h); default 1e-7.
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
    stability : bool or {"sharp", "fv"}
        Give each point a linear-stability verdict (:func:`point_stability`);
        fills ``stable`` and ``growth_rate``, and ``info["stability"]`` with
        each verdict, and locates where the leading rate crosses zero
        (``hopf_points``). ``True`` or ``"sharp"``: the sharp-interface
        reference (converged to about 1e-6, a verdict at folds too); ``"fv"``:
        the finite-volume model of the transient solver. Default False.
    check_resolution : bool
        With ``stability``: repeat each verdict at twice the resolution and
        record whether the rates agree within 10 % (``resolution_converged``).
    drive : {"velocity", "stress"}
        With ``stability``: how the wall is driven in the linearisation.
    stability_options : dict, optional
        Passed to :func:`point_stability` (``n``, ``dx_fine``, ``fine_depth``,
        ``n_eigs``, ``tol``).
    bvp_options : dict, optional
        Passed to :func:`granflow.solve_bvp` (tol, max_nodes, bed_points).
    callback : callable, optional
        Called as ``callback(point)`` for each point in the range as it is
        found, ``point`` a dict with ``kind`` ("point", or the kind of a
        refined turn such as "fold"), ``parameter``, ``value``, ``V``,
        ``delta``, ``S``, ``branch``, ``stable``, ``growth_rate``, ``verdict``
        and ``resumed`` (read back from ``out``). It does not change the result.
    out : str or path, optional
        A CSV file that receives each point as it is found (flushed and
        fsynced), with a log of every BVP solve and verdict in ``#`` lines;
        at the end it holds what :meth:`Branch.to_csv` writes, then the log.
        If the file exists (an interrupted or finished run with the same
        arguments) the trace resumes from it: what is in its log is read,
        not computed again (see :mod:`granflow.studies.branches.journal`); a file
        written with other arguments is refused (ValueError). States read
        back have no profiles (``Branch.states`` holds None for them).

    Returns
    -------
    Branch
        Points within [p_min, p_max]: branch 0 (delta = 0) and branch 1 (fast
        flow), folds and extrema of delta refined with the BVP, and the onset;
        with ``stability`` the verdicts and the crossings of zero by the
        leading rate (Hopf points and real crossings, ``hopf_points``).
        ``status`` is 0 when the branch was followed to the ends of the range
        (or to delta -> 0 / delta_max), 1 when a step or point budget ran out
        first, 2 when no fast-flow state could be found to start from.
    """
    t0 = time.perf_counter()
    cfg = _settings(scene, p_min, p_max, parameter, delta_min=delta_min, delta_max=delta_max,
                    step=step, max_step=max_step, max_angle=max_angle, max_points=max_points,
                    zero_points=zero_points, fold_tol=fold_tol, margin=margin, probe=probe,
                    keep_states=keep_states, drive=drive)
    if callback is not None and not callable(callback):
        raise ValueError(f"callback must be callable, got {type(callback).__name__}")
    stability, sopts = _stability_settings(stability, stability_options)
    crossing_tol = check_range("crossing_tol", crossing_tol, 0.0, 1.0)
    bvp = dict(bvp_options or {})
    journal = None
    if out is not None:
        sig = signature(scene, cfg, format=FORMAT, parameter=parameter,
                        stability=stability or False, check_resolution=bool(check_resolution),
                        drive=drive, bvp_options=bvp, crossing_tol=crossing_tol,
                        **({"stability_options": sopts} if sopts else {}))
        journal = open_journal(out, sig, csv_columns(parameter), hold=bool(stability),
                               scene_defaults=_default_description(scene))
    try:
        res = _trace(scene, parameter, cfg, bvp, journal, stability=stability,
                     check_resolution=check_resolution, drive=drive, stability_options=sopts,
                     crossing_tol=crossing_tol,
                     callback=callback, keep_states=keep_states, t0=t0)
    except BaseException:
        if journal is not None:
            journal.close()
        raise
    if journal is not None:
        journal.finish(res.csv_text())
        res.info.update(out=journal.path, replayed=journal.replayed)
    log.info("branch %s: %d points, %d folds, %d BVP solves, %.2f s", parameter, len(res),
             len(res.fold_points), res.info["solves"], res.seconds)
    return res


def _default_description(scene: Scene) -> dict:
    """``describe()`` of the scene kind with its defaults (empty if it has no defaults)."""
    try:
        return type(scene)().describe()
    except (TypeError, ValueError):
        return {}


def _stability_settings(stability, options) -> tuple[str | None, dict]:
    """The verdict method of ``branch(stability=...)`` (None: no verdicts) and its options."""
    if stability is None or stability is False:
        method = None
    elif stability is True:
        method = "sharp"
    elif isinstance(stability, str) and stability in STABILITY_METHODS:
        method = stability
    else:
        raise ValueError(f"stability = {stability!r} is not allowed: choose True, False or one of "
                         f"{STABILITY_METHODS}")
    opts = dict(options or {})
    allowed = ("n", "dx_fine", "fine_depth", "n_eigs", "tol")
    unknown = sorted(set(opts) - set(allowed))
    if unknown:
        raise ValueError(f"stability_options has unknown key(s) {unknown}: allowed {allowed}")
    return method, opts


def _trace(scene, parameter, cfg, bvp, journal, *, stability, check_resolution, drive,
           stability_options, crossing_tol, callback, keep_states, t0) -> Branch:
    """The steps of :func:`branch`: delta = 0 branch, fast curves, turns, rows, verdicts."""
    tr = Tracer(scene, parameter, bvp, journal)
    rec = Recorder(tr, cfg, stability=stability, check_resolution=check_resolution,
                   drive=drive, options=stability_options, callback=callback, journal=journal)
    zero, no_fast_end, no_fast_S = no_fast_branch(tr, cfg.p_min, cfg.p_max, cfg.zero_points)
    for q in zero:
        rec.found(q, 0)
    onset = Onset(parameter=parameter, no_fast_end=no_fast_end, no_fast_S=no_fast_S)
    curves, reasons = (_curves_in_V if parameter == "V" else _curves_in_p)(tr, cfg, onset, rec)
    status, message, reasons = _outcome(curves, zero, reasons)
    onset.connected = _connected(onset)
    turns = turns_of(tr, curves, cfg)
    for t in turns:
        rec.found(t.point, t.fold.branch, t.fold.kind, turn=t)
    ends = range_ends(tr, curves, cfg)
    for cid, _, pt in ends:
        rec.found(pt, cid, "end")
    rows = assemble_rows(zero, curves, turns, cfg, ends)
    info: dict[str, Any] = {"stop": reasons}
    arr = np.array([r[:6] for r in rows], dtype=float).reshape(-1, 6)
    if keep_states:
        info["states"] = [r.state for r in rows]
    stable = growth = None
    crossings = []
    res = Branch(scene=scene, parameter=parameter, value=arr[:, 0], V=arr[:, 1], delta=arr[:, 2],
                 S=arr[:, 3], branch=arr[:, 4].astype(int), piece=arr[:, 5].astype(int),
                 folds=[t.fold for t in turns], onset=onset, kinds=[r.kind for r in rows],
                 status=status, message=message, info=info)
    if stability:
        stable, growth = rec.arrays(rows, info)
        info["stability_method"] = stability
        crossings = locate_crossings(tr, rec, rows, res.segment_labels(), info["stability"],
                                     tol=crossing_tol)
        info["stability_seconds"] = rec.seconds
    info["solves"] = tr.solves
    if journal is not None:
        journal.commit()
    res.stable, res.growth_rate, res.hopf_points = (
        stable if stable is not None else res.stable,
        growth if growth is not None else res.growth_rate, crossings)
    res.seconds = time.perf_counter() - t0
    return res
