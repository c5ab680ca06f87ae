"""Branches of flows down an incline: the steady states over a range of theta or of H.

:func:`granflow.branch` calls :func:`incline_branch` for a scene with a free
surface. The parameters are the scene's constructor arguments, as in
:mod:`.continuation` (``"V"``, ``"g"``, ``"h"`` there): ``"theta"`` (degrees)
and ``"H"`` (grain diameters).

The states are traced by natural continuation of the BVP from the scene's own
value of the parameter (clipped into the range) toward both ends, each solve
warm-started from the last, the step growing after a success and halving after
a failure. A trace stops at an end of the range, at the window of steady flow
(theta outside it has no steady state: the solvers refuse it), or where the
continuation cannot go on (the step falls below its smallest value): there the
branch ends or turns, which the stop reason reports with the last value
reached. Near theta_max, for instance, a thin layer turns into a dilute gas
(hold-up -> 0, T -> infinity) at a finite H, below which no flowing state
exists.

With ``out`` each point is appended to a CSV file as it is found (flushed and
fsynced); a rerun computes the branch again (no resume).
"""

from __future__ import annotations

import csv
import io
import logging
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...physics.material import check_range
from ...scenes.base import H_RANGE, Scene
from ...scenes.inclined import THETA_RANGE
from ...solvers.bvp.incline import solve_incline
from ...solvers.bvp.solve import solve_bvp
from ...solvers.options import BVPOptions
from ...solvers.result import STATUS_FAILED, STATUS_NOT_CONVERGED, STATUS_SUCCESS, _num
from ..sweeps.io import write_error

log = logging.getLogger(__name__)

__all__ = ["INCLINE_PARAMETERS", "InclineBranch", "incline_branch", "incline_from_branch", "COLUMNS"]

#: Control parameters of the incline's branches (its constructor arguments).
INCLINE_PARAMETERS = ("theta", "H")
#: First and largest step: in degrees for theta, as a ratio of depths for H.
_STEPS = {"theta": (0.25, 1.0), "H": (1.15, 1.5)}
#: The smallest step before a trace stops (degrees; ratio of depths).
_MIN_STEPS = {"theta": 1e-3, "H": 1.0005}
#: Node budget of a continuation step (unless bvp_options set max_nodes).
_STEP_NODES = 5000
#: Columns of each point (after the parameter).
COLUMNS = ("u_surface", "u_mean", "u_slip", "mass_flux", "hold_up", "froude", "S")


@dataclass
class InclineBranch:
    """Steady flows of one inclined scene over a range of theta or H.

    Attributes
    ----------
    scene : Inclined
        The scene (its other parameters are held fixed).
    parameter : {"theta", "H"}
    value : ndarray
        The parameter of each point, increasing.
    u_surface, u_mean, u_slip, mass_flux, hold_up, froude, S : ndarray
        The outcomes of each point (:meth:`Inclined.outcomes`; S the stress on the base).
    status : int
        0 traced over the range (or to the window's ends inside it), 1 a
        trace stopped early (``message`` says where), 2 no state to start from.
    message : str
    seconds : float
    info : dict
        ``solves``, ``stop`` (the stop reason of each direction), ``window``
        (theta_min, theta_max), ``states`` (with ``keep_states``), ``out``.
    """

    scene: Scene
    parameter: str
    value: np.ndarray
    u_surface: np.ndarray
    u_mean: np.ndarray
    u_slip: np.ndarray
    mass_flux: np.ndarray
    hold_up: np.ndarray
    froude: np.ndarray
    S: np.ndarray
    status: int = STATUS_SUCCESS
    message: str = ""
    seconds: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status == STATUS_SUCCESS

    @property
    def states(self) -> list | None:
        """The SteadyState of each point (``keep_states=True``), else None."""
        return self.info.get("states")

    def __len__(self) -> int:
        return len(self.value)

    def points(self) -> list[dict]:
        """The points as JSON-ready dicts."""
        return [{self.parameter: _num(self.value[i]),
                 **{c: _num(getattr(self, c)[i]) for c in COLUMNS}} for i in range(len(self))]

    def to_dict(self) -> dict[str, Any]:
        """The branch as a JSON-ready dict."""
        return dict(scene=self.scene.describe(), parameter=self.parameter, points=self.points(),
                    status=self.status, success=self.success, message=self.message,
                    seconds=self.seconds, stop=self.info.get("stop"), solves=self.info.get("solves"))

    def csv_text(self) -> str:
        """The points as CSV, with a header line."""
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow([self.parameter, *COLUMNS])
        for i in range(len(self)):
            w.writerow([repr(float(self.value[i])), *(repr(float(getattr(self, c)[i])) for c in COLUMNS)])
        return buf.getvalue()

    def to_csv(self, path) -> None:
        """Write :meth:`csv_text` to ``path``."""
        with open(path, "w", newline="") as fh:
            fh.write(self.csv_text())


class _Writer:
    """Appends each point to the ``out`` CSV file as it is found (flushed, fsynced)."""

    def __init__(self, path, parameter):
        self.path = os.fspath(path)
        self.points = 0
        try:
            self.fh = open(self.path, "w", newline="")
            self.w = csv.writer(self.fh)
            self.w.writerow([parameter, *COLUMNS])
            self._sync()
        except OSError as exc:
            raise write_error(self.path, "the header", exc, "no point was computed") from exc

    def _sync(self):
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def add(self, p, out):
        try:
            self.w.writerow([repr(float(p)), *(repr(float(out[c])) for c in COLUMNS)])
            self._sync()
        except OSError as exc:
            raise write_error(self.path, f"the point {p:g}", exc,
                              f"the {self.points} points before it are intact") from exc
        self.points += 1

    def close(self):
        try:
            self.fh.close()
        except OSError:        # the write that failed already said what is intact
            pass


def _outcomes(res) -> dict:
    d = dict(res.scene.outcomes(res))
    d["S"] = float(res.S)
    return d


def incline_branch(scene: Scene, p_min: float, p_max: float, *, parameter: str = "theta",
                   max_points: int = 400, keep_states: bool = False,
                   callback: Callable[[dict], None] | None = None,
                   bvp_options: dict | None = None, out=None) -> InclineBranch:
    """Every steady flow of an inclined scene for ``parameter`` in [p_min, p_max].

    Parameters
    ----------
    scene : Inclined
        The scene; all its parameters but ``parameter`` are held fixed.
    p_min, p_max : float
        Range of the parameter: degrees in (0, 90) for ``"theta"``, grain
        diameters in [1, 1e4] for ``"H"``.
    parameter : {"theta", "H"}
    max_points : int
        Bound on the solves of each direction.
    keep_states : bool
        Keep each point's SteadyState in ``info["states"]``.
    callback : callable, optional
        ``callback(point)`` for each point as it is found (a dict with the
        parameter's name and value and the outcomes).
    bvp_options : dict, optional
        Passed to :func:`granflow.solve_bvp` (tol, max_nodes).
    out : str or path, optional
        A CSV file that receives each point as it is found.

    Returns
    -------
    InclineBranch
    """
    t0 = time.perf_counter()
    if parameter not in INCLINE_PARAMETERS:
        raise ValueError(f"parameter = {parameter!r} is not allowed for the {scene.kind} scene: "
                         f"choose one of {INCLINE_PARAMETERS}")
    lo_hi = THETA_RANGE if parameter == "theta" else H_RANGE
    closed = parameter == "H"
    p_min = check_range("p_min", p_min, *lo_hi, low_open=not closed, high_open=not closed)
    p_max = check_range("p_max", p_max, *lo_hi, low_open=not closed, high_open=not closed)
    if not p_max > p_min:
        raise ValueError(f"p_max = {p_max:g} must exceed p_min = {p_min:g}")
    check_range("max_points", max_points, 1, 1e6, low_open=False)
    bvp = dict(bvp_options or {})
    window = scene.window
    lo, hi = p_min, p_max
    if parameter == "theta":            # outside the window there is no steady state
        lo, hi = max(p_min, window[0] + 1e-9), min(p_max, window[1] - 1e-9)
    info: dict[str, Any] = dict(window=window, solves=0, stop={})
    writer = _Writer(out, parameter) if out is not None else None
    rows: list[tuple[float, dict, Any]] = []
    try:
        if not hi > lo:
            return _done(scene, parameter, rows, STATUS_FAILED,
                         f"the range [{p_min:g}, {p_max:g}] deg lies outside the window of steady flow "
                         f"({window[0]:.4f}, {window[1]:.4f}) deg", info, keep_states, t0)
        start = min(max(float(getattr(scene, parameter)), lo), hi)
        first = solve_bvp(scene.replace(**{parameter: start}), **bvp)
        info["solves"] += 1
        if not first.success:
            return _done(scene, parameter, rows, STATUS_FAILED, "no steady flow to start the trace "
                         f"from at {parameter} = {start:g}: {first.message}", info, keep_states, t0)
        _found(rows, start, first, writer, callback, parameter)
        for direction, end in ((+1, hi), (-1, lo)):
            info["stop"][f"{'up' if direction > 0 else 'down'}"] = _trace(
                scene, parameter, start, first, end, direction, max_points, bvp, rows, writer,
                callback, info)
    finally:
        if writer is not None:
            writer.close()
            info["out"] = writer.path
    stops = info["stop"]
    early = [r for r in stops.values() if not r.startswith("reached")]
    status = STATUS_NOT_CONVERGED if early else STATUS_SUCCESS
    message = "; ".join(f"{k}: {v}" for k, v in stops.items())
    if parameter == "theta" and (p_min < lo or p_max > hi):
        message += (f"; the window of steady flow ({window[0]:.4f}, {window[1]:.4f}) deg bounds "
                    "the range")
    return _done(scene, parameter, rows, status, message, info, keep_states, t0)


def _bvp_tolerances(bvp: dict) -> dict:
    """tol and max_nodes of the BVP options (validated; the others do not apply to the incline).

    A continuation step gets at most :data:`_STEP_NODES` nodes unless ``max_nodes`` is given:
    a step that fails near the end of a branch should fail fast.
    """
    opts = BVPOptions.from_kwargs(**bvp)
    return dict(tol=opts.tol, max_nodes=opts.max_nodes if "max_nodes" in bvp else _STEP_NODES)


def _found(rows, p, res, writer, callback, parameter):
    out = _outcomes(res)
    rows.append((float(p), out, res))
    if writer is not None:
        writer.add(p, out)
    if callback is not None:
        callback({parameter: float(p), "parameter": parameter, **out})


def _trace(scene, parameter, p0, res0, end, direction, max_points, bvp, rows, writer, callback,
           info) -> str:
    """Follow the branch from (p0, res0) to ``end``; returns the stop reason."""
    first, largest = _STEPS[parameter]
    smallest = _MIN_STEPS[parameter]
    step, p, res = first, p0, res0
    geometric = parameter == "H"
    for _ in range(max_points):
        if p == end:
            return f"reached {parameter} = {end:g}"
        nxt = (p * step ** direction) if geometric else (p + direction * step)
        nxt = min(nxt, end) if direction > 0 else max(nxt, end)
        new = solve_incline(scene.replace(**{parameter: nxt}), guess=res, warm_only=True,
                            **_bvp_tolerances(bvp))
        info["solves"] += 1
        if new.success:
            p, res = nxt, new
            _found(rows, p, res, writer, callback, parameter)
            step = min(step * 1.5, largest) if not geometric else min(step ** 1.5, largest)
            continue
        step = 0.5 * step if not geometric else math.sqrt(step)
        if step < smallest:
            return (f"stopped at {parameter} = {p:.6g}: no flowing state found beyond it (the "
                    f"branch ends or turns there; last failure: {new.message})")
    return f"stopped at {parameter} = {p:.6g}: max_points = {max_points} solves"


def _done(scene, parameter, rows, status, message, info, keep_states, t0) -> InclineBranch:
    rows = sorted(rows, key=lambda r: r[0])
    arr = {c: np.array([r[1][c] for r in rows], dtype=float) for c in COLUMNS}
    if keep_states:
        info["states"] = [r[2] for r in rows]
    return InclineBranch(scene=scene, parameter=parameter,
                         value=np.array([r[0] for r in rows], dtype=float), **arr, status=status,
                         message=message, seconds=time.perf_counter() - t0, info=info)


def incline_from_branch(scene, p_min, p_max, parameter, *, stability, check_resolution, drive,
                        stability_options, max_points, keep_states, callback, bvp_options, out):
    """:func:`granflow.branch` for a scene with a free surface: :func:`incline_branch`.

    The default parameter of :func:`granflow.branch` ("V") means "theta" here;
    the stability options are refused (the stability methods take no free surface).
    """
    parameter = "theta" if parameter == "V" else parameter
    asked = [name for name, value, default in (("stability", stability, False),
                                               ("check_resolution", check_resolution, False),
                                               ("drive", drive, "velocity"),
                                               ("stability_options", stability_options, None))
             if value != default and not (value is None and default is False)]
    if asked:
        raise ValueError(f"the {scene.kind} scene has no stability analysis: {', '.join(asked)} "
                         "cannot be set (the stability methods do not take a free surface)")
    return incline_branch(scene, p_min, p_max, parameter=parameter, max_points=max_points,
                          keep_states=keep_states, callback=callback, bvp_options=bvp_options,
                          out=out)
