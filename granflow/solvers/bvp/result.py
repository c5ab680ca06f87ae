"""Results of the BVP: profiles over [0, h] assembled from a solution and its bed.

:func:`assemble` joins the fast layer (or the whole gap without bed) and the
bed (known in advance, or the centrifugal bed region of the solution) into a
:class:`~granflow.solvers.result.SteadyState`, with ``info["regime"]`` and,
where T underflows to 0 deep in a thick bed, ``info["T_underflow_below"]``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ...scenes.base import Scene
from ..result import STATUS_FAILED, STATUS_NOT_CONVERGED, STATUS_SUCCESS, SteadyState
from .bed import coupled_bed_profiles
from .bed_profiles import bed_state, no_fast_flow_state
from .problem import FastLayerProblem

__all__ = ["assemble", "no_fast_flow_result", "failure", "status_of"]


def status_of(sol) -> int:
    """The result status of a ``scipy.integrate.solve_bvp`` solution.

    0 success, 1 node budget exhausted, anything else failed.
    """
    return STATUS_SUCCESS if sol.status == 0 else (
        STATUS_NOT_CONVERGED if sol.status == 1 else STATUS_FAILED)


def assemble(prob: FastLayerProblem, sol, delta, S, opts, info, t0, status, message):
    """Profiles over [0, h] from a solution and its bed."""
    sc, fl = prob.scene, prob.fl
    nf = prob.nf
    z, uf, Qf = sol.y[0], sol.y[1], sol.y[2]
    yf = prob.y_of(sol.x, delta)
    pf = sol.y[3] if fl.centrifugal else sc.pressure(yf)
    st = fl.state(yf, z, S, pf)
    u_h, _, u_B = fl.wall_values(z[-1], S, pf[-1] if fl.centrifugal else None)
    parts = []
    if prob.regime == "bed":
        y_E = sc.h - delta
        yb = np.linspace(0.0, y_E, opts.bed_points, endpoint=False)
        if prob.coupled:
            Yb = sol.sol(yb / y_E)[nf:] if sol.sol is not None else None
            bed = coupled_bed_profiles(sc, yb, Yb, S, float(Qf[0]), float(z[0]))
        else:
            bed = bed_state(sc, yb, delta, S, float(np.exp(z[0])), float(Qf[0]))
        parts.append((yb, bed))
    fast = dict(u=uf, nu=st["nu"], T=st["T"], Q=Qf, p=np.asarray(pf, dtype=float), log_T=z)
    parts.append((yf, fast))
    cat = {k: np.concatenate([np.asarray(b[k], dtype=float) for _, b in parts])
           for k in ("u", "nu", "T", "Q", "p", "log_T")}
    y = np.concatenate([yy for yy, _ in parts])
    info = dict(info, regime=prob.regime, nodes=int(sol.x.size),
                max_rms_residual=float(np.max(sol.rms_residuals))
                if getattr(sol, "rms_residuals", None) is not None else math.nan,
                V_computed=prob.wall_velocity(sol.y[:, -1], S))
    if prob.regime == "no-bed":
        info["u_slip_bottom"] = float(uf[0])
    res = SteadyState(
        success=status == STATUS_SUCCESS, status=status, message=message, method="bvp",
        scene=sc, delta=float(delta), S=float(S), u_slip=float(u_B), y=y,
        u=cat["u"], nu=cat["nu"], T=cat["T"], Q=cat["Q"], p=cat["p"], log_T=cat["log_T"],
        seconds=time.perf_counter() - t0, info=info)
    res.info["fast_layer"] = dict(x=sol.x.copy(), y=sol.y.copy(), p=np.asarray(sol.p).copy()
                                  if sol.p is not None else np.empty(0), regime=prob.regime)
    _note_underflow(res)
    return res


def _note_underflow(res: SteadyState) -> None:
    """Say where T underflows to 0 (deep in a thick bed); ``log_T`` keeps it there."""
    if res.success and np.size(res.T) and np.any(res.T == 0.0):
        res.info["T_underflow_below"] = res.T_underflow


def no_fast_flow_result(scene: Scene, opts, t0, message, V_on) -> SteadyState:
    """The state without fast flow (the bed up to the moving wall) as a successful result."""
    y = np.linspace(0.0, scene.h, opts.bed_points + 1)
    st = no_fast_flow_state(scene, y)
    if not st["success"]:
        return failure(scene, t0, STATUS_FAILED, "the state without fast flow: " + st["message"])
    res = SteadyState(success=True, status=STATUS_SUCCESS, message=message, method="bvp",
                      scene=scene, delta=0.0, S=st["S"], u_slip=st["u_slip"], y=y, u=st["u"],
                      nu=st["nu"], T=st["T"], Q=st["Q"], p=st["p"], log_T=st["log_T"],
                      seconds=time.perf_counter() - t0,
                      info=dict(onset_velocity=V_on, fast_flow=False, regime="no-fast-flow"))
    _note_underflow(res)
    return res


def failure(scene, t0, status, message, **info) -> SteadyState:
    """A BVP result that did not converge, with its status, reason and diagnostics."""
    return SteadyState(success=False, status=status, message=message, method="bvp", scene=scene,
                       seconds=time.perf_counter() - t0, info=info)
