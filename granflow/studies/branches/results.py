"""Result objects of branch tracing: :class:`Fold`, :class:`Onset` and :class:`Branch`."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ...scenes.base import Scene
from ...solvers.result import STATUS_SUCCESS, _num
from .ranges import stability_ranges
from .tables import csv_columns, csv_text

__all__ = ["Fold", "Crossing", "Onset", "Branch"]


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
    location_accuracy : float
        How far along the curve the turn may lie, in the coordinate it was
        located in (delta for folds and extrema of S, the parameter for
        extrema of delta): the half-width over which the minimised quantity
        changes by ``accuracy`` (from the curvature through the traced points
        around it), at least the minimiser's tolerance. A verdict at the turn
        counts the change of the rate over it as part of its uncertainty.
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
    location_accuracy: float = math.nan

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dict (non-finite floats as None)."""
        return {k: _num(v) if isinstance(v, float) else v for k, v in asdict(self).items()}


@dataclass
class Crossing:
    """Where the leading eigenvalue crosses zero along a branch: a Hopf point or a real crossing.

    Located between two neighbouring points whose leading rates have
    opposite signs, by a bracketing root-finder on the leading rate (modes the
    model declares neutral left out) with the branch's corrector, until the
    bracket spans at most the tolerance in the parameter.

    Attributes
    ----------
    kind : str
        ``"hopf"``: a complex pair crosses (frequency > 0), ``"real"``: a real
        eigenvalue does.
    parameter : str
        ``"V"``, ``"g"`` or ``"h"``.
    value : float
        The parameter at the crossing (interpolated in the final bracket).
    V, delta, S : float
        Wall velocity, fast-flow thickness and wall stress there.
    frequency : float
        |Im sigma| of the crossing eigenvalue (0 for a real crossing).
    branch : int
        Branch id.
    segment : str
        The segment label of the piece it lies on ("bed", "lower", "upper").
    slope : float
        d(rate)/d(delta) along the branch there (d(rate)/d(parameter) on the
        delta = 0 branch): its sign says on which side the states are unstable.
    accuracy : float
        Uncertainty of ``value``: the final bracket in the parameter plus the
        shift of the zero that the rates' own uncertainty allows.
    delta_accuracy, frequency_accuracy : float
        The same for ``delta`` and ``frequency`` (their change over the bracket).
    converged : bool
        ``accuracy`` is within the tolerance.
    evaluations : int
        States solved and analysed by the root-finder.
    method, drive : str
        The stability method and wall driving of the rates.
    """

    kind: str
    parameter: str
    value: float
    V: float
    delta: float
    S: float
    frequency: float
    branch: int
    segment: str
    slope: float = math.nan
    accuracy: float = math.nan
    delta_accuracy: float = math.nan
    frequency_accuracy: float = math.nan
    converged: bool = False
    evaluations: int = 0
    method: str = ""
    drive: str = ""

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
    piece : ndarray of int
        Index of the monotone piece of the branch between folds (0, 1, ...).
        Where each point lies by name is :attr:`segment` ("bed", "lower",
        "upper").
    folds : list of Fold
        Turning points of the parameter (``kind == "fold"``), extrema of
        delta (``"delta_max"``/``"delta_min"``) and of S (``"S_min"``/``"S_max"``),
        inside the range.
    onset : Onset
        Ends of the fast branch (delta -> 0) and of the delta = 0 branch.
    stable, growth_rate : ndarray
        The linear stability verdict (1 stable, 0 unstable, NaN: no verdict,
        "marginal" or "not converged"; see ``info["stability"]``) and the
        leading rate, NaN until computed.
    hopf_points : list of Crossing
        With stability: where the leading eigenvalue crosses zero along a
        branch, a complex pair (``kind == "hopf"``) or a real one (``"real"``).
    kinds : list of str
        What each point is: ``"point"`` (traced), ``"end"`` (the state at an
        end of the range), or the kind of the turn it is (``"fold"``,
        ``"S_min"``...).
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
        (solves and verdicts read back from the file); with stability
        ``stability`` (the verdict of each point, a dict).
    """

    scene: Scene
    parameter: str
    value: np.ndarray
    V: np.ndarray
    delta: np.ndarray
    S: np.ndarray
    branch: np.ndarray
    piece: np.ndarray
    folds: list[Fold] = field(default_factory=list)
    onset: Onset | None = None
    stable: np.ndarray | None = None
    growth_rate: np.ndarray | None = None
    hopf_points: list[Crossing] = field(default_factory=list)
    kinds: list[str] | None = None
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
        if self.kinds is None:
            self.kinds = ["point"] * n

    @property
    def success(self) -> bool:
        return self.status == STATUS_SUCCESS

    @property
    def states(self) -> list | None:
        """The SteadyState of each point (``branch(..., keep_states=True)``), else None."""
        return self.info.get("states")

    @property
    def segment(self) -> np.ndarray:
        """Where each point lies, by name: :meth:`segment_labels` as an array of str."""
        return np.array(self.segment_labels(), dtype=str)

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
            piece = idx[self.piece[idx] == self.piece[idx[np.argmin(self.delta[idx])]]]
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

    def verdicts(self) -> list[str | None]:
        """The verdict of each point ("stable", "unstable", "marginal", "not converged", None)."""
        given = self.info.get("stability")
        if given:
            return [v.get("verdict") for v in given]
        return [None if not np.isfinite(st) else ("stable" if st else "unstable")
                for st in self.stable]

    def points(self) -> list[dict[str, Any]]:
        """One JSON-ready dict per point (``stable``/``growth_rate`` None until computed)."""
        out = []
        labels = self.segment_labels()
        for i in range(len(self)):
            st = self.stable[i]
            out.append(dict(V=_num(self.V[i]), delta=_num(self.delta[i]), S=_num(self.S[i]),
                            branch=int(self.branch[i]), segment=labels[i],
                            piece=int(self.piece[i]), kind=self.kinds[i],
                            **({self.parameter: _num(self.value[i])} if self.parameter != "V" else {}),
                            stable=None if not np.isfinite(st) else bool(st),
                            growth_rate=_num(self.growth_rate[i])))
        verdicts = self.info.get("stability")
        if verdicts:
            for d, v in zip(out, verdicts):
                d["verdict"] = v.get("verdict")
                d["method"] = v.get("method")
                d["rate_uncertainty"] = v.get("rate_uncertainty")
                d["frequency"] = v.get("frequency")
                if "resolution_converged" in v:
                    d["resolution_converged"] = v["resolution_converged"]
        return out

    def stability_ranges(self) -> list[dict[str, Any]]:
        """Runs of points with one segment and one verdict, bounded by folds and crossings.

        See :func:`granflow.studies.branches.ranges.stability_ranges`: the
        sliver of the upper segment between a fold and its Hopf point is a
        range of its own.
        """
        return stability_ranges(self)

    def to_dict(self) -> dict[str, Any]:
        """The whole result as one JSON-ready object (the CLI's ``--json``)."""
        has = bool(np.any(np.isfinite(self.stable))) or bool(self.info.get("stability"))
        return dict(scene=self.scene.describe(), parameter=self.parameter,
                    success=self.success, status=int(self.status), message=self.message,
                    points=self.points(),
                    folds=[f.to_dict() for f in self.folds if f.kind == "fold"],
                    delta_extrema=[f.to_dict() for f in self.folds if f.kind.startswith("delta")],
                    S_extrema=[f.to_dict() for f in self.folds if f.kind.startswith("S_")],
                    hopf_points=[c.to_dict() for c in self.hopf_points] if has else None,
                    onset=self.onset.to_dict() if self.onset else None,
                    decreasing_segments=[list(s) for s in self.decreasing_segments()],
                    stability_ranges=self.stability_ranges() if has else None,
                    seconds=float(self.seconds),
                    bvp_solves=int(self.info.get("solves", 0)))

    def to_json(self, **kw) -> str:
        """:meth:`to_dict` as a JSON string (keywords go to ``json.dumps``)."""
        return json.dumps(self.to_dict(), **kw)

    def csv_columns(self) -> list[str]:
        """The columns of :meth:`to_csv`."""
        return csv_columns(self.parameter)

    def to_csv(self, path) -> None:
        """One row per point (:func:`~granflow.studies.branches.tables.csv_columns`).

        Folds, extrema, crossings and the onset go into ``#`` comment lines at the top.
        """
        with open(path, "w", newline="") as fh:
            fh.write(self.csv_text())

    def csv_text(self) -> str:
        """What :meth:`to_csv` writes (:func:`~granflow.studies.branches.tables.csv_text`)."""
        return csv_text(self)

    def __repr__(self) -> str:
        return (f"Branch({self.scene.kind}, parameter={self.parameter!r}, points={len(self)}, "
                f"folds={len(self.fold_points)}, hopf_points={len(self.hopf_points)}, "
                f"status={self.status}, message={self.message!r})")
