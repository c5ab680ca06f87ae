"""Result objects of branch tracing: :class:`Fold`, :class:`Onset` and :class:`Branch`."""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ...scenes.base import Scene
from ...solvers.result import STATUS_SUCCESS, _num

__all__ = ["Fold", "Onset", "Branch"]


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
        """The fields as a JSON-ready dict (non-finite floats as None)."""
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
        """The fields as a JSON-ready dict (non-finite floats as None)."""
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
        Index of the monotone piece of the branch between folds (0, 1, ...);
        :meth:`segment_labels` names them "bed", "lower" or "upper".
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
        Diagnostics: ``solves`` (BVP solves of this call), ``stop`` (the stop
        reason of each direction); with ``out=`` also ``out`` and ``replayed``
        (solves and verdicts read back from the file).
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

    def segment_labels(self) -> list[str]:
        """Where each point lies: ``"bed"``, ``"lower"`` or ``"upper"``.

        "bed": the state without fast flow (branch 0). "lower": on a fast
        branch, the monotone piece that holds its smallest delta (the end at
        the onset, delta -> 0) when delta decreases as the parameter grows on
        it, and only below the delta of the fold that ends it (the segment
        between the onset and the fold). "upper": every other fast-flow point,
        the fold itself included.
        """
        out = ["upper"] * len(self)
        for b in np.unique(self.branch):
            idx = np.flatnonzero(self.branch == b)
            if b == 0:
                for i in idx:
                    out[i] = "bed"
                continue
            piece = idx[self.segment[idx] == self.segment[idx[np.argmin(self.delta[idx])]]]
            if piece.size < 2:
                continue
            a, z = piece[0], piece[-1]
            dp, dd = self.value[z] - self.value[a], self.delta[z] - self.delta[a]
            if dp == 0 or dd / dp >= 0:
                continue
            fold = [f.delta for f in self.folds if f.kind == "fold" and f.branch == b]
            top = min(fold) if fold else math.inf
            for i in piece:
                if self.delta[i] < top and not math.isclose(self.delta[i], top, rel_tol=1e-12):
                    out[i] = "lower"
        return out

    def points(self) -> list[dict[str, Any]]:
        """One JSON-ready dict per point (``stable``/``growth_rate`` None until computed)."""
        out = []
        labels = self.segment_labels()
        for i in range(len(self)):
            st = self.stable[i]
            out.append(dict(V=_num(self.V[i]), delta=_num(self.delta[i]), S=_num(self.S[i]),
                            branch=int(self.branch[i]), segment=int(self.segment[i]),
                            segment_label=labels[i],
                            **({self.parameter: _num(self.value[i])} if self.parameter != "V" else {}),
                            stable=None if not np.isfinite(st) else bool(st),
                            growth_rate=_num(self.growth_rate[i])))
        verdicts = self.info.get("stability")
        if verdicts:
            for d, v in zip(out, verdicts):
                d["verdict"] = v.get("verdict")
                d["method"] = v.get("method")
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
        """:meth:`to_dict` as a JSON string (keywords go to ``json.dumps``)."""
        return json.dumps(self.to_dict(), **kw)

    def csv_columns(self) -> list[str]:
        """The columns of :meth:`to_csv`."""
        return ([self.parameter] if self.parameter != "V" else []) + \
            ["V", "delta", "S", "branch", "segment", "stable", "growth_rate"]

    def to_csv(self, path) -> None:
        """One row per point: parameter, V, delta, S, branch, segment, stable, growth_rate.

        Folds and onset go into ``#`` comment lines at the top.
        """
        with open(path, "w", newline="") as fh:
            fh.write(self.csv_text())

    def csv_text(self) -> str:
        """What :meth:`to_csv` writes."""
        with io.StringIO(newline="") as fh:
            described = ", ".join(f"{k}={v}" for k, v in self.scene.describe().items())
            fh.write(f"# granflow branch: {described}\n")
            fh.write(f"# parameter={self.parameter}, status={self.status}, message={self.message}\n")
            for f in self.folds:
                fh.write(f"# {f.kind}: {self.parameter}={f.value!r}, V={f.V!r}, "
                         f"delta={f.delta!r}, S={f.S!r}\n")
            if self.onset:
                fh.write("# onset: " + ", ".join(f"{k}={v}" for k, v in self.onset.to_dict().items())
                         + "\n")
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(self.csv_columns())
            for i in range(len(self)):
                row = ([repr(float(self.value[i]))] if self.parameter != "V" else []) + \
                    [repr(float(self.V[i])), repr(float(self.delta[i])), repr(float(self.S[i])),
                     int(self.branch[i]), int(self.segment[i]),
                     "" if not np.isfinite(self.stable[i]) else int(bool(self.stable[i])),
                     "" if not np.isfinite(self.growth_rate[i]) else repr(float(self.growth_rate[i]))]
                w.writerow(row)
            return fh.getvalue()

    def __repr__(self) -> str:
        return (f"Branch({self.scene.kind}, parameter={self.parameter!r}, points={len(self)}, "
                f"folds={len(self.fold_points)}, status={self.status}, message={self.message!r})")
