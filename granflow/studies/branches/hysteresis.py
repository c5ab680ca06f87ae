"""Which steady state the transient reaches, and what a slow ramp of V does (hysteresis).

Where several steady states exist at one V (between the fold of the fast branch
and the end of the state without fast flow), the state a run ends in depends
on where it starts. :func:`reachable_states` starts the finite-volume model
from rest, from a hot state and from each neighbouring branch;
:func:`ramp` changes V in small steps, up and then down, each step starting
from the state of the previous one (a quasi-static ramp), so that a jump
between branches shows as a hysteresis loop.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from ...physics.material import check_range
from ...scenes.base import Scene

log = logging.getLogger(__name__)

__all__ = ["reachable_states", "ramp"]


def _hot_state(model, T_factor: float):
    """u linear from 0 to V, ln T raised to T_factor times the switch temperature everywhere."""
    u = model.V * model.yc / model.h
    phi = np.log(T_factor) + model.phisw_n[:-1]
    return np.concatenate((u, phi))


def reachable_states(scene: Scene, *, hot_factor: float = 10.0, neighbours=None,
                     mode: str = "physical", **options) -> dict:
    """Steady states reached by the transient solver from several starts at the scene's V.

    Parameters
    ----------
    scene : Scene
        The scene at the V of interest.
    hot_factor : float
        The hot start has T = hot_factor times the switch temperature in every
        cell (all fast), with a linear velocity profile; in (1, 1e6).
    neighbours : dict of name -> SteadyState, optional
        States of neighbouring branches (e.g. from :func:`granflow.branch`
        with ``keep_states=True``) used as starts.
    mode : {"physical", "pseudo"}
        Physical time (the default: a real start-up) or pseudo time.

    Returns
    -------
    dict of start name -> dict(delta, S, success, message)
    """
    from ...solvers.transient import TransientModel, solve_transient
    check_range("hot_factor", hot_factor, 1.0, 1e6)
    starts = {"rest": None}
    model = TransientModel(scene)
    starts["hot"] = _hot_state(model, hot_factor)
    for name, st in (neighbours or {}).items():
        starts[f"from {name}"] = st
    out = {}
    for name, init in starts.items():
        kw = dict(options)
        if isinstance(init, np.ndarray):
            kw["n_cells"] = None
        r = solve_transient(scene, mode=mode, initial=init, **kw)
        out[name] = dict(delta=float(r.delta), S=float(r.S), success=bool(r.success),
                         message=r.message)
        log.info("start %s -> delta = %.4g (%s)", name, r.delta, r.message)
    return out


def ramp(scene: Scene, V_low: float, V_high: float, n: int = 25, **options) -> dict:
    """A quasi-static ramp of V from V_low to V_high and back, each step warm-started.

    Parameters
    ----------
    scene : Scene
        Scene (its V is replaced along the ramp).
    V_low, V_high : float
        Ends of the ramp, 0 < V_low < V_high.
    n : int
        Steps each way, in [2, 1000].

    A step whose pseudo-time solve fails (its branch has ended) is retried in
    physical time from the previous state; a step that still fails is NaN.

    Returns
    -------
    dict with ``V_up``, ``delta_up``, ``S_up``, ``V_down``, ``delta_down``,
    ``S_down`` (arrays), ``jumps`` (list of (direction, V_before, V_after,
    delta_before, delta_after) where delta changed by more than a third of its
    larger value) and ``all_converged``.
    """
    from ...solvers.transient import solve_transient
    V_low = check_range("V_low", V_low, 0.0, math.inf)
    V_high = check_range("V_high", V_high, V_low, math.inf)
    n = int(check_range("n", n, 2, 1000, False, False))
    up = np.linspace(V_low, V_high, n)
    path = list(up) + list(up[::-1][1:])
    prev = None
    rows = []
    ok = True
    for V in path:
        sc = scene.with_V(float(V))
        r = solve_transient(sc, initial=prev, **options)
        if not r.success and prev is not None:
            # the previous branch has ended (e.g. past the onset or a fold): follow the
            # real start-up from the previous state in physical time
            log.info("V = %g: pseudo-time step failed (%s); retrying in physical time", V, r.message)
            r = solve_transient(sc, initial=prev, **dict(options, mode="physical"))
        ok &= bool(r.success)
        if r.success:
            prev = r
            rows.append((float(V), float(r.delta), float(r.S)))
        else:
            rows.append((float(V), math.nan, math.nan))   # never a failed iterate as data
    rows = np.array(rows)
    k = n
    res = dict(V_up=rows[:k, 0], delta_up=rows[:k, 1], S_up=rows[:k, 2],
               V_down=rows[k - 1:, 0], delta_down=rows[k - 1:, 1], S_down=rows[k - 1:, 2],
               all_converged=ok)
    jumps = []
    for direction, V, d in (("up", res["V_up"], res["delta_up"]),
                            ("down", res["V_down"], res["delta_down"])):
        for i in range(len(V) - 1):
            if not (math.isfinite(d[i]) and math.isfinite(d[i + 1])):
                continue
            big = max(abs(d[i]), abs(d[i + 1]))
            if big > 0 and abs(d[i + 1] - d[i]) > big / 3:
                jumps.append((direction, float(V[i]), float(V[i + 1]), float(d[i]), float(d[i + 1])))
    res["jumps"] = jumps
    return res
