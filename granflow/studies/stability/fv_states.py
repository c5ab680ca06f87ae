"""Steady states of the finite-volume model matched to BVP states, on meshes fitted to the interface.

The finite-volume model has no explicit interface: each cell switches
closures where nu crosses nu_E, and its leading growth rate depends on where
the interface sits inside its cell. Measured against the sharp-interface
reference, the rate is a sawtooth in the interface position with period
dx/2 (a jump each time the interface crosses a cell face or a cell centre);
in the middle of each half period it takes its mean value. The fitted mesh
therefore has

* a uniform fine zone whose spacing follows delta: the largest
  ``dx = delta / (k + 3/4)`` (k = 0, 1, ...) not above
  ``min(0.1, max(delta / CELLS_PER_DELTA, DX_FLOOR))`` (or not above a given
  ``dx_fine``), so that the interface lies three quarters of the way down its
  cell, midway between the cell's centre and its lower face. With 32 cells
  across the fast flow the rates on the decreasing segment were measured
  within 0.1 % of the reference below half the fold's delta, within 1 % down
  to 10 % below the fold's delta, 3 % at 3 % below and 6 % at 1 % below, where
  the two real eigenvalues that merge above the fold make the leading one
  sensitive (first-order convergence there); the floor keeps the
  warm-started solve converging (it stalls below dx of about 3e-4);
* a fine zone reaching ``CELLS_BELOW`` cells below the interface (the
  geometric bed below it starts at the same spacing).

:func:`fv_state` takes a BVP state onto that mesh: ``solve_transient``
warm-started from it, first with the wall held at the state's S (regular at
folds of V(delta), where the prescribed-V solve can land on another state),
then, if that does not match, at its V (regular at extrema of S). A solve
matches when its delta is within max(dx/4, 0.1 delta) of the state's and its S
within ``S_MATCH``. :func:`bvp_state_of` goes the other way, from a transient
result to the BVP state it approximates.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

from ...physics.material import check_range
from ...solvers.bvp.solve import solve_bvp
from ...solvers.options import DEFAULT_DX_FINE
from ...solvers.result import SteadyState

log = logging.getLogger(__name__)

__all__ = ["FittedMesh", "FVState", "fitted_mesh", "fv_state", "bvp_state_of", "matches",
           "DX_FLOOR", "CELLS_PER_DELTA", "CELLS_BELOW", "INTERFACE_FRACTION", "S_MATCH"]

#: The fine-zone spacing follows delta down to this floor.
DX_FLOOR = 0.001
#: At least this many cells across the fast flow (above the floor and below spacing 0.1).
CELLS_PER_DELTA = 32
#: Where the interface sits in its cell, as a fraction of the cell from its upper face.
INTERFACE_FRACTION = 0.75
#: The fine zone reaches this many cells below the interface.
CELLS_BELOW = 24
#: A model state matches a BVP state when S agrees to this (absolute; S in units of P).
S_MATCH = 1e-3
#: Bound on the steps of a warm-started solve (they converge in about 10).
MAX_STEPS = 60
#: Order of the wall conditions tried for the steady solve.
SOLVE_DRIVES = ("stress", "velocity")


@dataclass(frozen=True)
class FittedMesh:
    """Spacing and depth of the uniform fine zone at the moving wall."""

    dx_fine: float
    fine_depth: float


def fitted_mesh(delta: float, dx_fine: float | None = None,
                fine_depth: float | None = None) -> FittedMesh:
    """The fine zone for a state with fast-flow thickness ``delta`` (see the module docstring).

    Parameters
    ----------
    delta : float
        Thickness of the fast flow, >= 0 (0: the bed reaches the wall, and the
        spacing is ``dx_fine`` or the transient solver's default 0.1).
    dx_fine : float, optional
        Largest spacing allowed, in (0, 1] (default:
        min(0.1, max(delta / CELLS_PER_DELTA, DX_FLOOR))).
    fine_depth : float, optional
        Depth of the fine zone, > 0 (default: delta + CELLS_BELOW spacings).
    """
    delta = check_range("delta", delta, 0.0, math.inf, low_open=False)
    if dx_fine is not None:
        dx_fine = check_range("dx_fine", dx_fine, 0.0, 1.0, high_open=False)
    if fine_depth is not None:
        fine_depth = check_range("fine_depth", fine_depth, 0.0, math.inf)
    if delta > 0:
        target = dx_fine if dx_fine is not None else min(DEFAULT_DX_FINE,
                                                         max(delta / CELLS_PER_DELTA, DX_FLOOR))
        k = max(0, math.ceil(delta / target - INTERFACE_FRACTION - 1e-9))
        dx = delta / (k + INTERFACE_FRACTION)
    else:
        dx = DEFAULT_DX_FINE if dx_fine is None else dx_fine
    depth = delta + CELLS_BELOW * dx if fine_depth is None else fine_depth
    return FittedMesh(dx_fine=float(dx), fine_depth=float(depth))


def matches(model_state: SteadyState, state: SteadyState, dx: float) -> tuple[bool, str]:
    """Whether a model state is ``state`` (delta within max(dx/4, 0.1 delta), S within S_MATCH)."""
    d_tol = max(0.25 * dx, 0.1 * state.delta)
    dd = abs(model_state.delta - state.delta)
    dS = abs(model_state.S - state.S)
    if dd <= d_tol and dS <= S_MATCH:
        return True, "matched"
    return False, (f"delta {model_state.delta:.6g} and S {model_state.S:.6g} against the state's "
                   f"{state.delta:.6g} and {state.S:.6g} (allowed: delta within {d_tol:.3g}, "
                   f"S within {S_MATCH:g})")


@dataclass
class FVState:
    """A finite-volume steady state matched to a BVP state (or why none was).

    Attributes
    ----------
    success : bool
        A converged model state matched the given state.
    message : str
        What happened (each attempt, when none matched).
    result : SteadyState or None
        The matched transient result (``method="transient"``).
    mesh : FittedMesh
        The fine zone used.
    solve_drive : str or None
        The wall condition of the steady solve that matched.
    attempts : list of dict
        Each solve tried: drive, success, delta, S, matched, steps, seconds.
    """

    success: bool
    message: str
    result: SteadyState | None
    mesh: FittedMesh
    solve_drive: str | None = None
    attempts: list[dict[str, Any]] = field(default_factory=list)


def fv_state(state: SteadyState, *, dx_fine: float | None = None,
             fine_depth: float | None = None) -> FVState:
    """The finite-volume steady state matching ``state``, on the fitted mesh.

    Parameters
    ----------
    state : SteadyState
        A converged steady state (BVP, or transient: then it is solved again
        on the fitted mesh, warm-started from itself).
    dx_fine, fine_depth : float, optional
        See :func:`fitted_mesh`.
    """
    from ...solvers.transient import solve_transient

    mesh = fitted_mesh(state.delta, dx_fine, fine_depth)
    attempts = []
    for drive in SOLVE_DRIVES:
        kw = dict(dx_fine=mesh.dx_fine, fine_depth=mesh.fine_depth, remesh=False,
                  max_steps=MAX_STEPS)
        if drive == "stress":
            kw.update(drive="stress", S=float(state.S))
        scene = state.scene
        try:
            tr = solve_transient(scene, initial=state, **kw)
        except ValueError as exc:
            # the solve left a validated range on its way (under a held stress the wall
            # velocity is free: V beyond its range, say): this attempt has no state
            attempts.append(dict(drive=drive, success=False, delta=math.nan, S=math.nan,
                                 matched=False, steps=0, seconds=0.0,
                                 message=f"the solve stopped: {exc}"))
            log.debug("%s-driven finite-volume solve stopped: %s", drive, exc)
            continue
        ok, why = matches(tr, state, mesh.dx_fine) if tr.success else (False, tr.message)
        attempts.append(dict(drive=drive, success=bool(tr.success), delta=float(tr.delta),
                             S=float(tr.S), matched=ok, steps=int(tr.info.get("steps", 0)),
                             seconds=float(tr.seconds), message=why))
        if ok:
            return FVState(True, f"matched by the {drive}-driven steady solve", tr, mesh, drive,
                           attempts)
        log.debug("%s-driven finite-volume solve did not match: %s", drive, why)
    msg = "; ".join(f"{a['drive']}-driven solve: {a['message']}" for a in attempts)
    return FVState(False, f"no finite-volume steady state matches the state ({msg})", None, mesh,
                   None, attempts)


def bvp_state_of(result: SteadyState) -> tuple[SteadyState | None, str]:
    """The BVP state that a transient result approximates, warm-started from its delta.

    The BVP with delta prescribed at the result's delta (regular at folds)
    gives a warm start for the BVP at the result's V (or at its S, when the
    result was driven by a wall stress, or when the prescribed-V solve does
    not match). A BVP state matches when delta agrees to max(dx/4, 0.1 delta)
    (dx the result's fine-zone spacing) and S to ``S_MATCH``.

    Returns
    -------
    (state, message) : the matched BVP state, or None and why.
    """
    sc = result.scene
    dx = float(result.info.get("dx_fine", DEFAULT_DX_FINE))
    if result.delta <= 0:
        tries = [("V", lambda: solve_bvp(sc))]
    else:
        near = solve_bvp(sc, delta=float(result.delta))
        guess = near if near.success else None
        by_V = ("V", lambda: solve_bvp(sc, guess=guess))
        by_S = ("S", lambda: solve_bvp(sc, S=float(result.S), guess=guess))
        tries = [by_S, by_V] if result.info.get("drive") == "stress" else [by_V, by_S]
    notes = []
    for what, solve in tries:
        r = solve()
        if not r.success:
            notes.append(f"BVP at the result's {what}: {r.message}")
            continue
        ok, why = matches(r, result, dx)
        if ok:
            return r, f"BVP state at the result's {what}"
        notes.append(f"BVP at the result's {what}: {why}")
    return None, "no BVP state matches the transient result (" + "; ".join(notes) + ")"
