"""The FiPy engine: FiPy's own sweeps step the FiPy equations of the terms to steady state.

Each balance of the model is the FiPy equation its terms assemble
(:class:`~.fipy_terms.FipyAssembly`), with a ``TransientTerm`` whose
coefficient is the pseudo-time mass (each balance scaled by the magnitude of
its terms, u measured in V: local time steps, as in the NumPy engine)::

    TransientTerm(r^2 m_u, u) == momentum terms,   TransientTerm(m_E, phi) == energy terms.

A pseudo step of size dt makes ``sweeps`` segregated sweeps -- refresh the
momentum coefficients from phi and sweep u, then the switch and the energy
coefficients from the new u and sweep phi -- each solved by the LU solver of
FiPy's loaded suite. The coefficients are lagged from sweep to sweep (Picard);
the sources enter linearised (``ImplicitSourceTerm``), and phi = ln T keeps
the coefficients, which span many decades, well scaled. A sweep changes ln T
by at most 1.5 (the NumPy engine's limit). After each step the steady
residual of both balances is evaluated by FiPy (``justResidualVector``), and
dt follows switched evolution relaxation: dt_{k+1} = dt_k ||R_{k-1}|| /
||R_k||, capped; a step whose residual turns non-finite or grows fifty-fold
is undone and retried with dt / 4, and six steps in a row that do not bring
the residual 5 % below its best cut dt by 4 (lagged coefficients can cycle at
too large a dt: a thin layer under strong gravity, say).

The stopping rule is the NumPy engine's: the largest relative residual of
the cell balances (each cell's residual over the magnitude of its terms)
below ``tol``. The run is bounded by its budget of steps (each of
``sweeps`` sweeps) and of wall time; it then ends with a reason.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np

from .fipy_terms import FipyAssembly, linear_solver, solver_suite
from .momentum_terms import FixedWallRefusal
from .stepping import _norm, stop_reason

log = logging.getLogger(__name__)

__all__ = ["fipy_pseudo_transient"]

_MAX_DPHI = 1.5           # largest change of ln T in one sweep
_STALL_STEPS = 6          # steps without a 5 % fall below the best residual before dt is cut
_STALL_CUT = 4.0          # by this factor
_DT_MIN = 1e-6            # a run whose cut dt falls below this stops: the sweeps do not settle


def _relative(model, ev):
    """Each cell's residual over the magnitude of its terms (the NumPy engine's unit, one home)."""
    scale = model.residual_scale(None, ev)
    su, sE = scale[: model.n], scale[model.n: 2 * model.n]
    return np.concatenate((ev.R_u / su, ev.R_E / sE)), su, sE


def fipy_pseudo_transient(model, x0, *, tol=1e-9, max_steps=2000, sweeps=3, dt0=10.0,
                          dt_max=1e12, ser_cap=2.0, max_seconds=600.0, callback=None,
                          max_retries=12):
    """Pseudo-transient continuation of ``model`` from x0 with FiPy sweeps.

    Parameters
    ----------
    model : TransientModel
        The model; its terms' FiPy forms are assembled on its mesh.
    x0 : ndarray
        Initial state [u..., ln T...].
    tol : float
        Stop when the largest relative residual falls below it.
    max_steps, sweeps : int
        Budget of pseudo steps and the sweeps made in each.
    dt0, dt_max, ser_cap : float
        First pseudo step, the largest, and the largest growth per step.
    max_seconds : float
        Wall-time budget.
    callback : callable, optional
        Called after each accepted step with a dict (step, dt, residual, delta, S, sweeps).

    Returns
    -------
    dict with x, converged, steps, sweeps, residual (max relative), history,
    message, rejected, ev (the FiPy assembly's :class:`~.evaluation.Evaluation`
    of the final state), suite, budget (True when a budget ran out).
    """
    try:
        return _run(model, x0, tol=tol, max_steps=max_steps, sweeps=sweeps, dt0=dt0,
                    dt_max=dt_max, ser_cap=ser_cap, max_seconds=max_seconds, callback=callback,
                    max_retries=max_retries)
    except FixedWallRefusal as exc:
        return dict(x=np.asarray(x0, dtype=float), converged=False, steps=0, sweeps=0,
                    residual=math.inf, history=[], rejected=0, ev=None, suite=solver_suite(),
                    message=str(exc), budget=False)


def _run(model, x0, *, tol, max_steps, sweeps, dt0, dt_max, ser_cap, max_seconds, callback,
         max_retries):
    from fipy import CellVariable, TransientTerm
    t_start = time.perf_counter()
    f = FipyAssembly(model)
    f.set_state(x0)
    solver = linear_solver()
    m_u = CellVariable(mesh=f.mesh, value=1.0)
    m_E = CellVariable(mesh=f.mesh, value=1.0)
    eq_u = TransientTerm(coeff=m_u, var=f.u) == f.eq_u
    eq_E = TransientTerm(coeff=m_E, var=f.phi) == f.eq_E
    vs = max(model.V, 1e-6)

    def evaluate():
        with np.errstate(all="ignore"):
            try:
                ev = f.evaluation(full=True)
            except FixedWallRefusal:
                raise
            except (ArithmeticError, ValueError):       # a state the closures cannot take
                nan = np.full(2 * model.n, np.nan)
                return None, nan, nan[: model.n], nan[: model.n]
            rel, su, sE = _relative(model, ev)
        return ev, rel, su, sE

    ev, rel, su, sE = evaluate()
    if ev is None or not np.all(np.isfinite(rel)):
        return dict(x=f.state(), converged=False, steps=0, sweeps=0, residual=math.inf,
                    history=[], rejected=0, ev=ev, suite=solver_suite(),
                    message="the initial state gives a non-finite residual")
    fnorm = best = _norm(rel)
    rmax = float(np.max(np.abs(rel)))
    dt = float(dt0)
    history = [(0, dt, rmax)]
    steps = n_sweeps = rejected = stalled = 0
    message = ""
    budget = False
    for steps in range(1, max_steps + 1):
        stop = stop_reason(rmax, tol, t_start, max_seconds, f" ({n_sweeps} sweeps)")
        if stop is not None:
            steps -= 1
            budget, message = stop
            break
        x_old = f.state()
        m_u.setValue(f.w_u * su / vs)
        m_E.setValue(sE)
        accepted = False
        for _ in range(max_retries):
            f.u.updateOld()
            f.phi.updateOld()
            ok = True
            with np.errstate(all="ignore"):
                for _s in range(sweeps):
                    phi_prev = np.array(f.phi.value, dtype=float)
                    try:
                        f.refresh_momentum()
                        eq_u.sweep(var=f.u, dt=dt, solver=solver)
                        f.refresh_energy()
                        eq_E.sweep(var=f.phi, dt=dt, solver=solver)
                    except FixedWallRefusal:
                        raise
                    except (RuntimeError, ValueError, ZeroDivisionError) as exc:   # a singular system
                        log.debug("sweep failed (%s); dt %g -> %g", exc, dt, dt / 4)
                        ok = False
                        break
                    n_sweeps += 1
                    dphi = np.asarray(f.phi.value, dtype=float) - phi_prev
                    if not (np.all(np.isfinite(dphi)) and np.all(np.isfinite(f.u.value))):
                        ok = False
                        break
                    big = float(np.max(np.abs(dphi))) if dphi.size else 0.0
                    if big > _MAX_DPHI:
                        f.phi.setValue(phi_prev + dphi * (_MAX_DPHI / big))
            if ok:
                evn, reln, sun, sEn = evaluate()
                ok = evn is not None and bool(np.all(np.isfinite(reln)))
            if ok:
                fn = _norm(reln)
                if not (fn > 50.0 * fnorm and fnorm > tol):
                    accepted = True
                    break
            f.set_state(x_old)
            dt /= 4.0
            rejected += 1
        if not accepted:
            f.set_state(x_old)
            message = (f"step {steps}: no acceptable step after {max_retries} retries "
                       f"(dt = {dt:.3g})")
            break
        ratio = fnorm / fn if fn > 0 else ser_cap
        if fn < 0.95 * best:
            best, stalled = fn, 0
        else:
            stalled += 1
        if stalled >= _STALL_STEPS and float(np.max(np.abs(reln))) > 0.9:
            # a cell whose residual is its one term (a start-up from rest, where a slow bed
            # has not yet answered the wall): the dynamics, not cycling sweeps; no cut
            stalled, best = 0, fn
        elif stalled >= _STALL_STEPS:
            # the lagged coefficients cycle instead of settling at this dt: a smaller
            # step weights the pseudo-time term more and makes the sweeps contract
            ratio, stalled, best = 1.0 / _STALL_CUT, 0, fn
            if dt < _DT_MIN:
                message = (f"not converged: relative residual {float(np.max(np.abs(reln))):.2e} "
                           f"stopped falling and dt fell below {_DT_MIN:g} ({n_sweeps} sweeps)")
                ev, rel, su, sE, fnorm = evn, reln, sun, sEn, fn
                rmax = float(np.max(np.abs(rel)))
                break
        dt = min(dt * min(max(ratio, 1.0 / _STALL_CUT), ser_cap), dt_max)
        ev, rel, su, sE, fnorm = evn, reln, sun, sEn, fn
        rmax = float(np.max(np.abs(rel)))
        history.append((steps, dt, rmax))
        if callback is not None:
            callback(dict(step=steps, t=math.nan, dt=dt, residual=rmax, sweeps=n_sweeps,
                          delta=model.h - ev.interface_height(model.h), S=float(ev.S)))
        log.debug("fipy step %d: dt %.3g, residual %.3g", steps, dt, rmax)
    converged = rmax < tol
    if converged:
        message = (f"converged: relative residual {rmax:.2e} < tol {tol:g} after {steps} steps "
                   f"({n_sweeps} sweeps)")
    elif not message:
        budget = True
        message = (f"not converged: relative residual {rmax:.2e} after {steps} steps "
                   f"({n_sweeps} sweeps; max_steps)")
    return dict(x=f.state(), converged=converged, steps=steps, sweeps=n_sweeps, residual=rmax,
                history=history, message=message, rejected=rejected, ev=ev, suite=solver_suite(),
                budget=budget and not converged)
