"""Every steady state at one wall velocity: :func:`states_at` (the ``granflow stability`` command)."""

from __future__ import annotations

import math

from ...physics.material import check_range
from ...scenes.base import Scene
from ...solvers.bvp.bed_profiles import onset_velocity
from ...solvers.bvp.solve import solve_bvp
from .continuation import _DELTA_FRACTION, TraceOptions, Tracer, seeds_at

__all__ = ["states_at"]


def states_at(scene: Scene, *, delta_min: float = 1e-3, max_step: float = 0.25,
              bvp_options: dict | None = None) -> list:
    """Every steady state of ``scene`` at its wall velocity ``scene.V``.

    The state without fast flow (when V <= onset_velocity) and each fast-flow
    state, found as the crossings of V(delta) = V along the fast branch traced
    in delta from ``delta_min`` (so states on both sides of a fold are found).

    The state that ``solve_bvp(scene)`` finds (cold, at V) is always among
    them, also where the trace does not reach it (a state without bed, whose
    fast flow fills the gap; a V far above the fold).

    Returns
    -------
    list of SteadyState
        Sorted by delta (the delta = 0 state first); empty if none converged.
        Each state's ``info["segment"]`` says where it lies: "bed" (delta = 0),
        "lower" (between the onset and the fold of V(delta), where delta
        decreases as V grows) or "upper" (a state without bed included). A
        state found by the cold solve only is labelled by the local slope of
        V(delta) (one BVP with delta prescribed beside it).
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
            r0.info["segment"] = "bed"
            out.append(r0)
    # a tracer whose parameter (h) is held at its value: seeds at V = scene.V
    tr = Tracer(scene, "h", bvp)
    opt = TraceOptions(delta_min=delta_min, delta_max=math.inf, step=min(0.02, max_step),
                       max_step=max_step, max_angle=0.35, max_points=2000,
                       inner=(0.0, math.inf))
    out += [q.state for q in seeds_at(tr, scene.h, opt)]
    direct = solve_bvp(scene, **bvp)
    if direct.success and direct.delta > 0 and not any(
            abs(r.delta - direct.delta) < 1e-3 * max(1.0, direct.delta) for r in out):
        direct.info["segment"] = _segment_by_slope(scene, direct, bvp)
        out.append(direct)
    return sorted(out, key=lambda r: r.delta)


def _segment_by_slope(scene: Scene, state, bvp: dict) -> str:
    """"lower" where V falls as delta grows beside the state, "upper" otherwise (no bed: upper)."""
    if state.info.get("regime") == "no-bed" or state.delta >= _DELTA_FRACTION * scene.h:
        return "upper"
    d = state.delta * (1 + 1e-3)
    try:
        near = solve_bvp(scene, delta=d, guess=state, **bvp)
    except ValueError:
        return "upper"
    return "lower" if near.success and near.V < state.V else "upper"
