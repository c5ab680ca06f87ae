"""What :func:`granflow.branch` does with each point as it is found.

:class:`Recorder` gives each point in the range its stability verdict (once,
or read back from the file's log), reports it to the callback and writes it
to the ``out`` file through its :class:`~granflow.studies.branches.journal.Journal`.
"""

from __future__ import annotations

import csv
import io
import math
import os
import time
from collections.abc import Callable

import numpy as np

from ...scenes.base import Scene
from ...solvers.linalg.modes import rate_verdict
from ..stability.verdicts import point_stability
from .continuation import Point, Tracer
from .journal import MISSING, Journal

__all__ = ["Recorder", "signature", "open_journal"]


class Recorder:
    """What happens to each point as it is found: its verdict, the callback, the file."""

    def __init__(self, tr: Tracer, cfg, *, stability: str | None, check_resolution: bool,
                 drive: str, callback: Callable | None, journal: Journal | None,
                 options: dict | None = None):
        self.tr, self.cfg, self.journal, self.callback = tr, cfg, journal, callback
        self.stability, self.check_resolution, self.drive = stability, check_resolution, drive
        self.options = dict(options or {})
        self.verdicts: dict[str, dict] = {}
        self.seconds = 0.0

    def on_curve(self, cid: int) -> Callable[[Point], None]:
        return lambda pt: self.found(pt, cid)

    def found(self, pt: Point, cid: int, kind: str = "point", turn=None) -> None:
        """A point was accepted: give it its verdict, report it and write it (in the range).

        ``turn``: the :class:`~granflow.studies.branches.turns.Turn` the point
        stands for; its verdict then weighs the change of the rate over the
        turn's location accuracy (:meth:`at_turn`).
        """
        if not self.cfg.p_min <= pt.p <= self.cfg.p_max:
            if self.journal is not None:
                self.journal.commit()
            return
        v = self.verdict(pt) if self.stability else {}
        if turn is not None and v.get("growth_rate") is not None:
            v = self.at_turn(pt, v, turn)
        d = dict(kind=kind, parameter=self.tr.parameter, value=pt.p, V=pt.V, delta=pt.delta,
                 S=pt.S, branch=cid, stable=v.get("stable"), growth_rate=v.get("growth_rate"),
                 verdict=v.get("verdict"), method=v.get("method"), resumed=pt.replayed)
        if self.journal is not None:
            self.journal.row(self._row(d))
            self.journal.commit()
        if self.callback is not None:
            self.callback(d)

    def _row(self, d: dict) -> str:
        """The row of a point as found (segment and piece are known at the end only)."""
        st, g = d["stable"], d["growth_rate"]
        cells = ([repr(d["value"])] if self.tr.parameter != "V" else []) + \
            [repr(d["V"]), repr(d["delta"]), repr(d["S"]), d["branch"], "", "", d["kind"],
             "" if st is None else int(bool(st)), "" if g is None else repr(float(g)),
             d["verdict"] or ""]
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(cells)
        return buf.getvalue()

    def verdict(self, pt: Point) -> dict:
        """The stability verdict of a point: computed once, or read from the log."""
        key = self._key(pt)
        if key in self.verdicts:
            return self.verdicts[key]
        v = self.journal.take(key) if self.journal is not None else MISSING
        if v is MISSING:
            t0 = time.perf_counter()
            state = pt.state if pt.state is not None or not pt.replayed else self._solve_again(pt)
            v = (point_stability(state, method=self.stability, drive=self.drive,
                                 check_resolution=self.check_resolution, **self.options)
                 if state is not None and state.success
                 else dict(verdict=None, method=self.stability, message="no state kept"))
            self.seconds += time.perf_counter() - t0
            if self.journal is not None:
                self.journal.put(key, v)
        self.verdicts[key] = v
        return v

    def at_turn(self, pt: Point, v: dict, turn) -> dict:
        """The verdict of a refined turn, its uncertainty widened by where the turn may lie.

        The turn is located only within ``turn.fold.location_accuracy`` along
        the curve; over that distance the rate changes by up to the largest
        slope to the traced points on either side times it. At the minimum of
        S under a stress-driven wall, say, the rate is zero and the state
        found a little beside it has a rate of 2e-7: within that change, so
        "marginal".
        """
        along = "p" if turn.fold.kind.startswith("delta") else "delta"
        dx = turn.fold.location_accuracy
        slopes = []
        for q in turn.around or ():
            w = self.verdict(q)
            if w.get("growth_rate") is not None and getattr(q, along) != getattr(pt, along):
                slopes.append(abs((w["growth_rate"] - v["growth_rate"]) /
                                  (getattr(q, along) - getattr(pt, along))))
        if not slopes or not math.isfinite(dx):
            return v
        u_loc = max(slopes) * dx
        total = (v.get("rate_uncertainty") or 0.0) + u_loc
        verdict = rate_verdict(v["growth_rate"], total, tol=v.get("tol") or 0.0,
                               converged=v.get("converged"))
        out = dict(v, location_uncertainty=u_loc, rate_uncertainty=total, verdict=verdict,
                   stable=None if verdict not in ("stable", "unstable") else verdict == "stable")
        self.verdicts[self._key(pt)] = out
        return out

    @staticmethod
    def _key(pt: Point) -> str:
        return f"verdict p={pt.p!r} delta={pt.delta!r} V={pt.V!r}"

    def _solve_again(self, pt: Point):
        """The state of a point read back from the log, for its verdict (not logged)."""
        tr = self.tr
        if pt.delta == 0:
            res = tr.bvp_solve(tr.scene_at(pt.p).with_V(pt.V), count=False, logged=False)
        else:
            sc = tr.scene if tr.parameter == "V" else tr.scene_at(pt.p)
            res = tr.bvp_solve(sc, delta=pt.delta, logged=False)
        return res if res is not None and res.success else None

    def arrays(self, rows: list, info: dict):
        """The verdicts of the rows into ``info``; the arrays stable and growth_rate."""
        verdicts = [self.verdict(Point(r.p, r.delta, r.S, r.V, r.state)) for r in rows]
        info["stability"] = verdicts
        info["stability_seconds"] = self.seconds
        stable = np.array([np.nan if v.get("stable") is None else float(v["stable"])
                           for v in verdicts])
        growth = np.array([v.get("growth_rate", np.nan) if v.get("growth_rate") is not None
                           else np.nan for v in verdicts], dtype=float)
        return stable, growth


def signature(scene: Scene, cfg, **args) -> dict:
    """The arguments that fix a trace, as stored in its file."""
    t = cfg.trace
    return dict(scene=scene.describe(), p_min=cfg.p_min, p_max=cfg.p_max,
                delta_min=t.delta_min, delta_max=t.delta_max, step=t.step, max_step=t.max_step,
                max_angle=t.max_angle, max_points=t.max_points, zero_points=cfg.zero_points,
                fold_tol=cfg.fold_tol, margin=[cfg.lo_stop, cfg.hi_stop], probe=cfg.probe, **args)


def open_journal(out, sig: dict, columns: list[str], *, hold: bool,
                 scene_defaults: dict | None = None) -> Journal:
    """The :class:`Journal` of ``out``; a ValueError naming ``out`` when it cannot be written."""
    if isinstance(out, bool) or not isinstance(out, (str, os.PathLike)):
        raise ValueError(f"out must be a path, got {type(out).__name__}")
    try:
        return Journal(out, sig, columns, hold=hold, scene_defaults=scene_defaults)
    except OSError as exc:
        raise ValueError(f"out = {os.fspath(out)!r} cannot be written ({exc.strerror or exc})") \
            from None
