"""delta(V) and S(V) of a scene: the branch traced by ``granflow.branch``, BVP solves at
prescribed V, the state without fast flow, and the two figures drawn from them.

validation/ traces no branch itself: every branch and fold of the report comes from
``granflow.branch``, the tracer users call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import matplotlib.pyplot as plt
import numpy as np

import granflow
from granflow import onset_velocity
from granflow.solvers.bvp.bed_profiles import no_fast_flow_state

from .common import Page, Progress, fmt, ok

#: Lower end of every traced V range: below the onset and the fold of every variant.
V_LOW = 0.05


@dataclass
class FastBranch:
    """The fast-flow branch (branch 1) of a :class:`granflow.Branch`, in trace order.

    ``V``, ``delta`` and ``S`` are the traced points, the refined turning points
    included, from the smallest delta (the start of the trace) upward;
    ``states`` their steady states (profiles), used as warm starts.
    """

    V: np.ndarray
    delta: np.ndarray
    S: np.ndarray
    states: list
    traced: granflow.Branch

    @classmethod
    def of(cls, b: granflow.Branch) -> FastBranch:
        sel = b.branch == 1
        states = [s for s, k in zip(b.states or [None] * len(b), sel) if k]
        return cls(b.V[sel], b.delta[sel], b.S[sel], states, b)

    def __len__(self) -> int:
        return len(self.V)

    @property
    def others(self) -> int:
        """How many further fast-flow branches (isolas) the trace found."""
        return len(set(self.traced.branch.tolist()) - {0, 1})

    def lowest(self) -> tuple[float, float]:
        """(V, delta) of the smallest V with fast flow: the refined fold when the branch
        turns back, the start of the trace otherwise (NaN without a fast branch)."""
        if not len(self):
            return math.nan, math.nan
        k = int(np.argmin(self.V))
        return float(self.V[k]), float(self.delta[k])

    def fold(self):
        """The fold of the fast branch with the smallest V (a ``granflow.Fold``), or None."""
        folds = [f for f in self.traced.fold_points if f.branch == 1]
        return min(folds, key=lambda f: f.V) if folds else None

    def S_minimum(self) -> int:
        """Index of the smallest S along the branch (the refined S_min point when there is one)."""
        return int(np.argmin(self.S))

    def upper(self, delta_from: float) -> slice:
        """The points from the first one with delta >= delta_from to the end of the trace."""
        return slice(int(np.argmax(self.delta >= delta_from)), None)

    def rises(self, what: str, delta_from: float) -> bool:
        """Whether V (or S) increases strictly along the branch from delta_from on."""
        x = getattr(self, what)[self.upper(delta_from)]
        return bool(x.size > 1 and np.all(np.diff(x) > 0))

    def nearest_state(self, V: float):
        """The traced state above the fold whose V is nearest to V (None without states)."""
        up = self.upper(self.lowest()[1])
        states, Vs = self.states[up], self.V[up]
        if not states or states[0] is None:
            return None
        return states[int(np.argmin(np.abs(Vs - V)))]


def trace(scene, V_max: float, *, quick: bool = False, delta_min: float = 1e-4,
          max_step: float = 0.25, probe: int = 3, keep_states: bool = False) -> FastBranch:
    """The fast branch of ``scene`` for V in [V_LOW, V_max], traced with ``granflow.branch``.

    ``probe`` cold solves look for fast states off the traced branch (see
    ``granflow.branch``). Quick mode (the test subset) starts at delta = 0.02,
    takes longer steps and does not probe.
    """
    kw = (dict(delta_min=0.02, max_step=2.0, probe=0) if quick
          else dict(delta_min=delta_min, max_step=max_step, probe=probe))
    return FastBranch.of(granflow.branch(scene, V_LOW, V_max, zero_points=2,
                                         keep_states=keep_states, **kw))


def solves(scene, values, parameter: str = "V", guess=None) -> list:
    """BVP solves at prescribed values of V (or g): (value, SteadyState) pairs.

    ``guess(value)`` gives the warm start of each solve (a state at a nearby
    value, e.g. :meth:`FastBranch.nearest_state`); a solve that fails or ends
    without fast flow is repeated from the solver's own initial guess, as is
    every solve without ``guess``.
    """
    out = []
    for v in map(float, values):
        sc = scene.with_V(v) if parameter == "V" else scene.replace(**{parameter: v})
        start = guess(v) if guess is not None else None
        r = granflow.solve(sc, guess=start) if start is not None else None
        if not ok(r) or r.delta <= 0:
            r = granflow.solve(sc)
        out.append((v, r))
    return out


def no_fast_flow_curve(scene, V_on, n=25):
    """V and S of the delta = 0 state from V = V_on/100 up to its end V_on."""
    if not (math.isfinite(V_on) and V_on > 0):
        return np.array([]), np.array([])
    Vs = np.linspace(0.01 * V_on, V_on, n)
    S = np.array([no_fast_flow_state(scene.with_V(V), np.array([scene.h]))["S"] for V in Vs])
    return Vs, S


def join_text(delta, V, S, S0, V_on, rtol=0.02):
    """Whether the fast branch, at its smallest delta, meets the end of the delta = 0 state."""
    dS, dV = abs(S - S0) / S0, abs(V - V_on) / V_on
    where = f"at delta = {fmt(delta)} the fast branch differs from the end of the delta = 0 state by " \
            f"{fmt(100 * dV, 2)} % in V and {fmt(100 * dS, 2)} % in S"
    if dS < rtol and dV < rtol:
        return where + ": the two branches join."
    if dV < rtol:
        return where + ": they meet in V but not in S (S jumps where the fast flow vanishes)."
    return where + ": the two branches do not join."


@dataclass
class VSweep:
    """delta(V) and S(V) of one scene, as computed by a sweep section."""

    scene: object
    fast: FastBranch
    grid: list                      # (V, SteadyState) of the prescribed-V solves
    onset: float                    # largest V of the delta = 0 state
    V0: np.ndarray                  # V and S of the delta = 0 state up to the onset
    S0: np.ndarray
    transient: list = field(default_factory=list)   # (V, transient result)

    @classmethod
    def compute(cls, scene, V_max: float, Vs, *, quick: bool) -> VSweep:
        """Trace the branch up to V_max and solve at each V of ``Vs``."""
        on = onset_velocity(scene)
        V0, S0 = no_fast_flow_curve(scene, on)
        fast = trace(scene, V_max, quick=quick, keep_states=True)
        return cls(scene, fast, solves(scene, Vs, guess=fast.nearest_state), on, V0, S0)

    def add_transient(self, Vs, transient, label: str) -> None:
        """Transient solves at each V of ``Vs`` (the open symbols of the figures)."""
        prog = Progress(len(Vs), label)
        for V in Vs:
            self.transient.append((V, transient(self.scene.with_V(V))))
            prog.step()
        prog.done()

    def fast_grid(self) -> list:
        """The prescribed-V solves that converged with fast flow."""
        return [(V, r) for V, r in self.grid if ok(r) and r.delta > 0]

    def text(self) -> str:
        """The sentences on the fold and on where the fast branch meets the delta = 0 state."""
        V_fold, d_fold = self.fast.lowest()
        f = self.fast
        fold = f.fold()
        accuracy = ("" if fold is None else
                    f"; V to within {fmt(fold.accuracy, 2)}"
                    + ("" if fold.converged else ", short of the requested tolerance"))
        isolas = (f" The probes of `granflow.branch` found {f.others} further fast-flow "
                  "branch(es), not drawn." if f.others else "")
        return (f"The fast-flow branch turns back at V = {fmt(V_fold)} (delta = {fmt(d_fold)}"
                f"{accuracy}): "
                f"between the two values both states exist. At the smallest delta traced "
                f"({fmt(f.delta[0])}) the fast branch has V = {fmt(f.V[0])} and S = {fmt(f.S[0])}; "
                f"the delta = 0 state ends at V = {fmt(self.onset)} with S = {fmt(self.S0[-1])}: "
                + join_text(f.delta[0], f.V[0], f.S[0], self.S0[-1], self.onset) + isolas)


#: How the curves of the delta(V) and S(V) figures were computed.
METHOD_TEXT = ("Curves: the branch traced by `granflow.branch` (pseudo-arclength steps, each "
               "fixing delta or V, whichever changes faster), so the whole branch is drawn "
               "through the fold near the onset; dots: BVP solves at prescribed V, each "
               "warm-started from the nearest traced state above the fold; thick grey line: the "
               "state without fast flow (delta = 0), which exists for V <= {onset}.")


def figures(page: Page, sw: VSweep, *, v_paper, V_max, numbers, title, caption, overlay=None):
    """The delta(V) and S(V) figures of a scene: traced branch, prescribed-V points,
    the delta = 0 state and the transient points; ``overlay(ax, kind)``, if given,
    draws more curves on each (kind "delta" or "S") before the legend."""
    f = sw.fast
    for kind, n in zip(("delta", "S"), numbers):
        fig, ax = plt.subplots(figsize=(5.6, 4))
        y = getattr(f, kind)
        m = f.V <= 1.05 * V_max
        ax.plot(f.V[m], y[m], "k-", label="BVP, fast-flow branch")
        good = [(V, r) for V, r in sw.grid if ok(r)]
        ax.plot([V for V, _ in good], [getattr(r, kind) for _, r in good], "k.", ms=4,
                label="BVP at prescribed $V$")
        ax.plot(sw.V0, np.zeros_like(sw.V0) if kind == "delta" else sw.S0,
                "k-", lw=3, alpha=0.5, label=r"$\delta=0$ state")
        trs = [(V, r) for V, r in sw.transient if ok(r)]
        if trs:
            ax.plot([V for V, _ in trs], [getattr(r, kind) for _, r in trs], "s", color="C0",
                    mfc="none", label="transient")
        ax.axvline(v_paper[0], color="C3", lw=0.8, ls=":", label=v_paper[1])
        if overlay is not None:
            overlay(ax, kind)
        ax.set_xlabel(r"$V$")
        ax.set_ylabel(r"$\delta$" if kind == "delta" else r"$S$")
        ax.set_xlim(0, V_max)
        ax.legend(fontsize=8)
        ax.set_title(f"Fig. {n}: {title}")
        page.save(fig, f"fig{n}_{sw.scene.kind}_{kind}_V.png",
                  f"Fig. {n}: {'thickness of the fast flow' if kind == 'delta' else 'shear stress'}"
                  f" against V, {caption}")
