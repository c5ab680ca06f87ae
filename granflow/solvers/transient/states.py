"""States of the finite-volume model: at rest, the start of a solve, and from profiles.

The state vector is ``[u_0 .. u_{n-1}, phi_0 .. phi_{n-1}]`` (phi = ln T), with
the cell pressures appended where the pressure is solved.
"""

from __future__ import annotations

import math

import numpy as np

from . import solved_pressure
from .mesh import BED_DEPTH

#: The rest state's decay of ln T stops this many decay lengths below the moving wall:
#: deep enough that a mesh of the usual depth (the fine zone, then BED_DEPTH decay
#: lengths of bed) starts from the plain exponential, shallow enough that no closure
#: of exp(phi) underflows.
REST_DEPTH = 2.0 * BED_DEPTH

__all__ = ["rest_state", "start_state", "start_pressure", "state_from_profiles"]


def start_pressure(model) -> np.ndarray:
    """The solved pressure of a start: uniform (the annular cell at rest), or the incline's core's."""
    if model.p_top_reference:
        return np.asarray(model.scene.core_profiles(model.yc)["p"], dtype=float)
    return np.ones(model.n)


def rest_state(model, T_scale: float = 0.5) -> np.ndarray:
    """Grains at rest, T a bed profile just below the switch temperature at the wall.

    The start of a solve without a warm state in the paper's scenes (:func:`start_state`).
    """
    u0 = np.full(model.n, model.u_0)
    if model.solved_pressure:
        model.set_pressure(start_pressure(model))
    # the decay stops REST_DEPTH decay lengths down: deeper, exp(phi) would underflow in a
    # fine zone thousands of diameters deep (a fast wall in a wide gap) and the residual
    # of the start would not be finite; the steps take the deep bed to its own profile
    depth = np.minimum((model.h - model.yc) / model.lam, REST_DEPTH)
    phi = math.log(T_scale) + model.phisw_n[-1] - depth
    if model.solved_pressure:          # at rest the pressure is uniform
        return np.concatenate((u0, phi, np.ones(model.n)))
    return np.concatenate((u0, phi))


def start_state(model) -> np.ndarray:
    """The start of a solve without a warm state: :func:`rest_state`, or under a free surface the core.

    A layer on an incline cannot start from rest: with u' = 0 the correlation
    length (7), proportional to u', vanishes and the dissipation (6) is
    infinite, so T collapses where the grains have not yet sheared. Its start
    is the uniform core continued over the layer (:meth:`Inclined.core_profiles`:
    Bagnold's u, the core's T and p, T held at its value half a grain diameter
    under the surface), which uses nothing of the BVP, and the pressure that
    satisfies the algebraic rows for that u and T
    (:func:`.solved_pressure.consistent_pressure`).
    """
    if not model.free_surface:
        return rest_state(model)
    sc = model.scene
    core = sc.core_profiles(model.yc)
    T = sc.core_profiles(np.minimum(model.yc, model.h - 0.5))["T"]
    p = solved_pressure.consistent_pressure(model, core["u"], T, core["p"])
    return np.concatenate((core["u"], np.log(T), p))


def state_from_profiles(model, y, u, T, p=None, log_T=None) -> np.ndarray:
    """Interpolate profiles (u linearly, ln T linearly, p linearly) onto the cell centres.

    ``p`` is used with the solved pressure only (None: that of :func:`start_pressure`).
    ``log_T`` (ln T on y), if given, is used instead of ln ``T``: it stays
    finite where T underflows below a deep bed.
    """
    y = np.asarray(y, dtype=float)
    order = np.argsort(y, kind="stable")
    log_T = np.log(np.asarray(T, float)) if log_T is None or np.size(log_T) != y.size else log_T
    y, u, log_T = y[order], np.asarray(u, float)[order], np.asarray(log_T, float)[order]
    uc = np.interp(model.yc, y, u)
    phic = np.interp(model.yc, y, log_T)
    if not model.solved_pressure:
        return np.concatenate((uc, phic))
    pc = (start_pressure(model) if p is None or np.size(p) != y.size
          else np.interp(model.yc, y, np.asarray(p, float)[order]))
    return np.concatenate((uc, phic, pc))
