"""Implicit time stepping: Jacobian, pseudo-transient continuation, physical time.

Every step solves ``M (x_new - x_old)/dt = R(x_new)`` linearised about the
current state (one Newton iteration per step in pseudo time; Newton iterations
to convergence in physical time), with the Jacobian of the discrete residual
assembled by finite differences with coloured columns (:mod:`.coloured_jacobian`).
The linear systems are solved by a banded LU with a low-rank correction for the
bed's far couplings, equilibrated by rows and columns (:mod:`.step_matrix`).

Pseudo-transient continuation: dt_{k+1} = dt_k ||F_{k-1}|| / ||F_k|| (switched
evolution relaxation, capped), a step whose residual grows too much or turns
non-finite is retried with dt / 4, fifteen steps without progress near a
steady state (relative residual below 1e-2) with dt fallen below 1 raise dt
to 1e3 (a kink of the residual, where an interface reaches the first cell
centre, can trap ever smaller steps; at most three times), and the loop stops
on the relative steady residual of the discrete equations (not on the change
between steps). As dt grows the steps become Newton steps and converge
quadratically.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np

from ..options import TransientOptions
from .coloured_jacobian import jacobian
from .frames import stepper_for
from .step_matrix import StepMatrix, StepPattern

log = logging.getLogger(__name__)

__all__ = ["jacobian", "pseudo_transient", "integrate", "StepReport"]

_RANGES = TransientOptions.RANGES
_MAX_DPHI = 1.5           # largest change of ln T in one step (damping)
_DT_FLOOR = 1e-13         # physical time: smallest step, relative to t
_STALL_STEPS = 15         # pseudo steps without a 5 % fall below the best residual ...
_KICK_DT = 1e3            # ... before dt is raised to this (at most _MAX_KICKS times)
_MAX_KICKS = 3


class StepReport(dict):
    """Information handed to a progress callback (step, t, dt, residual, delta, S)."""


def _limit(model, dx):
    """Scale a step so that ln T changes by at most _MAX_DPHI."""
    dphi = np.max(np.abs(dx[model.n: 2 * model.n])) if dx.size else 0.0
    return dx * min(1.0, _MAX_DPHI / dphi) if dphi > 0 else dx


def stop_reason(rmax: float, tol: float, t_start: float, max_seconds: float, done: str = ""):
    """The stopping rule of both engines before a step: None to go on, else (budget, message).

    Converged when the largest relative residual ``rmax`` is below ``tol``
    (``(False, "")``); out of budget when ``max_seconds`` of wall time have
    passed since ``t_start`` (``(True, message)``, ``done`` appended to it).
    """
    if rmax < tol:
        return False, ""
    if time.perf_counter() - t_start > max_seconds:
        return True, (f"not converged: relative residual {rmax:.2e} when the time budget of "
                      f"{max_seconds:g} s ran out{done}")
    return None


def _norm(rel):
    """The root mean square of the relative residuals (the norm the step control follows)."""
    return float(np.sqrt(np.mean(rel * rel)))


def pseudo_transient(model, x0, *, tol=1e-9, max_steps=300, dt0=None, dt_max=1e12,
                     ser_cap=4.0, callback=None, max_retries=12, jac_age=5, jac_min_age=3,
                     max_seconds=math.inf):
    """Pseudo-transient continuation to the steady state of ``model`` from x0.

    Bounded by ``max_steps`` steps and ``max_seconds`` of wall time. The
    Jacobian is refreshed every ``jac_age`` steps, and once it is
    ``jac_min_age`` steps old when the residual stopped falling (by 10 %) or is
    within 1e3 tol of converged (over the cases of the transient benchmark, a
    fresh Jacobian at every such step cost 66 % more residual evaluations
    from rest, for 7 % fewer steps). ``solve_transient`` passes
    ``jac_min_age=1`` for a warm start: close to a fold, where the Jacobian is
    nearly singular, a kept one can stall the last steps of a warm start.

    Returns
    -------
    dict with x, converged, steps, residual (max relative), history, message,
    budget (True when a budget ran out) and timing (seconds spent in the
    Jacobians, the linear solves and the residuals of the steps, and the
    number of Jacobians).
    """
    t_start = time.perf_counter()
    x = np.asarray(x0, dtype=float).copy()
    if dt0 is None:
        dt0 = 10.0 if model.mode == "pseudo" else 1.0
    dt = dt0
    ev = model.evaluate(x, full=True)
    R = ev.residual
    rel = R / model.residual_scale(x, ev)
    if not np.all(np.isfinite(rel)):
        return dict(x=x, converged=False, steps=0, residual=math.inf, history=[], rejected=0,
                    ev=ev, message="the initial state gives a non-finite residual")
    fnorm = _norm(rel)
    rmax = float(np.max(np.abs(rel)))
    history = [(0, dt, rmax)]
    steps = 0
    rejected = 0
    message = ""
    J, age, improving = None, 0, True
    budget = False
    best, stalled, kicks = fnorm, 0, 0
    clock = dict(jacobian=0.0, linear=0.0, residual=0.0, jacobians=0)
    pattern = None                     # J's structure, analysed once per Jacobian
    banded = True                      # until a banded solve fails its check
    for steps in range(1, max_steps + 1):
        stop = stop_reason(rmax, tol, t_start, max_seconds)
        if stop is not None:
            steps -= 1
            budget, message = stop
            break
        if J is None or age >= jac_age or (not improving and age >= jac_min_age):
            J = _timed_jacobian(clock, model, x, R, ev)
            age = 0
        age += 1
        mass = model.time_mass(x, ev)
        accepted = False
        for _ in range(max_retries):
            t_lin = time.perf_counter()
            try:
                if pattern is None or pattern[0] is not J:
                    pattern = (J, StepPattern(J, model.nv))
                mat = StepMatrix(pattern[1], mass, dt, banded=banded)
                dx = mat.solve(R)
                banded = banded and not mat.fell_back
            except (RuntimeError, ValueError) as exc:    # singular matrix
                log.debug("linear solve failed (%s); dt %g -> %g", exc, dt, dt / 4)
                dt /= 4.0
                rejected += 1
                continue
            finally:
                clock["linear"] += time.perf_counter() - t_lin
            if not np.all(np.isfinite(dx)):
                dt /= 4.0
                rejected += 1
                continue
            dx = _limit(model, dx)
            xn = x + dx
            t_res = time.perf_counter()
            try:
                with np.errstate(all="ignore"):
                    evn = model.evaluate(xn, full=True)
                    Rn = evn.residual
                    reln = Rn / model.residual_scale(xn, evn)
            except ArithmeticError:     # outside the model's domain (a wall pressure of 0)
                reln = np.array([math.nan])
            clock["residual"] += time.perf_counter() - t_res
            if not np.all(np.isfinite(reln)):
                dt /= 4.0
                rejected += 1
                continue
            fn = _norm(reln)
            if fn > 50.0 * fnorm and fnorm > tol and age > 1:
                # a lagged Jacobian may be to blame: refresh it before shrinking dt
                J = _timed_jacobian(clock, model, x, R, ev)
                age = 1
                continue
            if fn > 50.0 * fnorm and fnorm > tol:
                dt /= 4.0
                rejected += 1
                continue
            accepted = True
            break
        if not accepted:
            message = f"step {steps}: no acceptable step after {max_retries} retries (dt = {dt:.3g})"
            break
        improving = fn < 0.9 * fnorm and rmax > 1e3 * tol
        ratio = fnorm / fn if fn > 0 else ser_cap
        dt = min(dt * min(max(ratio, 0.25), ser_cap), dt_max)
        if fn < 0.95 * best:
            best, stalled = fn, 0
        else:
            stalled += 1
        if stalled >= _STALL_STEPS and kicks < _MAX_KICKS and dt < 1.0 and rmax < 1e-2:
            # stuck at a kink of the residual (an interface reaching the first cell
            # centre, say) with ever smaller steps: one large step crosses it
            dt, stalled, kicks, J = _KICK_DT, 0, kicks + 1, None
            log.debug("pseudo step %d: no progress in %d steps; dt -> %g", steps, _STALL_STEPS, dt)
        x, ev, R, rel, fnorm = xn, evn, Rn, reln, fn
        rmax = float(np.max(np.abs(rel)))
        history.append((steps, dt, rmax))
        if callback is not None:
            callback(StepReport(step=steps, t=math.nan, dt=dt, residual=rmax,
                                delta=model.h - ev.interface_height(model.h), S=float(ev.S)))
        log.debug("pseudo step %d: dt %.3g, residual %.3g", steps, dt, rmax)
    converged = rmax < tol
    if converged:
        message = f"converged: relative residual {rmax:.2e} < tol {tol:g} after {steps} steps"
    elif not message:
        budget = True
        message = f"not converged: relative residual {rmax:.2e} after {steps} steps (max_steps)"
    return dict(x=x, converged=converged, steps=steps, residual=rmax, history=history,
                message=message, rejected=rejected, ev=ev, budget=budget and not converged,
                timing=clock)


def _timed_jacobian(clock, model, x, R, ev):
    """The Jacobian at x, its time and count added to ``clock``."""
    t0 = time.perf_counter()
    J = jacobian(model, x, R, ev)
    clock["jacobian"] += time.perf_counter() - t0
    clock["jacobians"] += 1
    return J


def _newton_implicit_euler(model, x_old, M, dt, x_guess, tol_newton, max_iter, J=None):
    """Solve M (x - x_old)/dt = R(x) by (chord) Newton iterations.

    The Jacobian ``J`` is reused when given (and refreshed once if the
    iteration stalls). Returns (x, converged, iterations, J).
    """
    x = x_guess.copy()
    n = model.n
    refreshed = J is None
    if J is None:
        J = jacobian(model, x)
    mat = StepMatrix(J, M, dt, model.nv)
    last = math.inf
    for it in range(1, max_iter + 1):
        R = model.residual(x)
        G = R - M * (x - x_old) / dt
        dx = mat.solve(G)
        if not np.all(np.isfinite(dx)):
            return x, False, it, J
        dx = _limit(model, dx)
        x = x + dx
        scale_u = np.maximum(np.abs(x[:n]), 1e-6 * max(model.V, 1e-6))
        err = max(float(np.max(np.abs(dx[:n]) / scale_u)), float(np.max(np.abs(dx[n:]))))
        if err < tol_newton:
            return x, True, it, J
        if err > 0.5 * last:                  # slow contraction: fresh Jacobian
            if refreshed:
                return x, False, it, J
            J = jacobian(model, x)
            mat = StepMatrix(J, M, dt, model.nv)
            refreshed = True
        last = err
    return x, False, max_iter, J


def _scale(model, x):
    n = model.n
    return np.concatenate((np.maximum(np.abs(x[:n]), 1e-3 * max(model.V, 1e-6)),
                           np.ones((model.nv - 1) * n)))


def integrate(model, t_end, state0, *, dt0=1e-3, rtol=1e-3, max_steps=2000, dt_max=None,
              t_eval=None, callback=None, steady_tol=None, newton_tol=1e-8, max_newton=8,
              max_retries=20):
    """Physical-time evolution with implicit Euler, adaptive steps and a bounded loop.

    Each step solves nu du/dt = R_u, (3/2) nu T dphi/dt = R_E (the physical
    mass, evaluated at the start of the step) by Newton iterations. The local
    error is estimated from the distance between the implicit solution and the
    linear extrapolation of the last two states; a step whose error exceeds
    ``rtol`` (u relative to max(|u|, 1e-3 V), ln T absolute) or whose Newton
    iteration fails is retried with a smaller step.

    Parameters
    ----------
    t_end : float
        Final time, in units d (rho_p/P)^1/2.
    state0 : ndarray
        Initial state [u..., ln T...].
    dt0 : float
        First step.
    rtol : float
        Local error tolerance per step.
    max_steps : int
        Budget of accepted steps.
    t_eval : array, optional
        Times at which to return states (linear interpolation between steps);
        default: every accepted step.
    callback : callable, optional
        Called after each step with a dict (step, t, dt, residual).
    steady_tol : float, optional
        Stop when the largest relative steady residual falls below it.

    In the dilatant frame (``scene.options.frame``) each step is one of
    :class:`.frames.DilatantStepper`: the normal velocity, its advection and
    the compression work, with the fixed wall moving so that the mass in the
    gap is that of ``state0``.

    Returns
    -------
    times : ndarray
    states : ndarray, shape (len(times), 2 n)
    info : dict
        steps, status ("t_end", "steady", "budget" or "failed"), message, t, residual;
        in the dilatant frame also ``bottom`` (the fixed wall's displacement at
        the returned times) and ``steps_bottom`` (times, displacement and the
        gap's mass at every accepted step).
        It never raises for a state it cannot follow: a step that fails after
        ``max_retries`` retries, or a step that falls below 1e-13 t (a state
        running into a singularity), ends the run with status "failed" and the
        reason.
    """
    for name, value in (("t_end", t_end), ("dt0", dt0), ("rtol", rtol), ("max_steps", max_steps)):
        _RANGES[name].check(name, value)
    max_steps = int(max_steps)
    x = np.asarray(state0, dtype=float).copy()
    if x.shape != (model.size,) or not np.all(np.isfinite(x)):
        raise ValueError(f"state0 must be a finite state vector of length {model.size}, got shape {x.shape}")
    t, dt = 0.0, float(dt0)
    dt_max = float(t_end) if dt_max is None else float(dt_max)
    times, states = [0.0], [x.copy()]
    x_prev = t_prev = None
    status, message = "budget", f"max_steps = {max_steps} reached"
    rel = math.nan
    steps = 0
    need_res = callback is not None or steady_tol is not None
    J = None
    frame = stepper_for(model)
    if frame is not None:
        frame.start(x)
    while steps < max_steps:
        if t >= t_end * (1.0 - 1e-12):
            status, message = "t_end", f"t_end = {t_end:g} reached"
            break
        dt = min(dt, t_end - t, dt_max)
        if dt <= _DT_FLOOR * max(t, float(dt0)):
            # steps this small no longer advance t: the state runs into a singularity
            # (T collapsing, as under a stress-driven wall that comes to rest)
            ev = model.evaluate(x)
            status = "failed"
            message = (f"step {steps + 1}: the time step fell to {dt:.2e} at t = {t:.6g} (T at the "
                       f"moving wall {ev.T_h:.2e}, delta {model.h - ev.interface_height(model.h):.4g}): "
                       "the state changes faster than implicit steps can follow, as when a "
                       "stress-driven wall comes to rest")
            break
        M = model.mass(x)
        ok = False
        err = 0.0
        for _ in range(max_retries):
            lag = t - t_prev if x_prev is not None else 0.0
            guess = x if lag <= 0.0 else x + (x - x_prev) * (dt / lag)
            if frame is None:
                xn, conv, its, J = _newton_implicit_euler(model, x, M, dt, guess, newton_tol,
                                                          max_newton, J)
            else:
                xn, conv, its, J = frame.step(x, dt, guess, newton_tol, max_newton, J, _limit)
            if not conv:
                dt *= 0.5
                J = None
                continue
            err = 0.0 if x_prev is None else 0.5 * float(np.max(np.abs(xn - guess) / _scale(model, xn)))
            if err > rtol:
                dt *= max(0.2, 0.9 * math.sqrt(rtol / err))
                continue
            ok = True
            break
        if not ok:
            status, message = "failed", f"step {steps + 1} failed at t = {t:.6g} (dt = {dt:.3g})"
            break
        steps += 1
        x_prev, t_prev = x, t
        x, t = xn, t + dt
        if frame is not None:
            frame.accept(x, t)
        times.append(t)
        states.append(x.copy())
        dt *= 2.0 if err == 0.0 else min(2.0, max(0.5, 0.9 * math.sqrt(rtol / err)))
        if need_res:
            rel = float(np.max(np.abs(model.relative_residual(x))))
            if callback is not None:
                callback(StepReport(step=steps, t=t, dt=dt, residual=rel))
            if steady_tol is not None and rel < steady_tol:
                status, message = "steady", f"steady residual {rel:.2e} < {steady_tol:g} at t = {t:.6g}"
                break
    times = np.array(times)
    states = np.array(states)
    if t_eval is not None:
        te = np.asarray(t_eval, dtype=float)
        te = te[(te >= 0) & (te <= times[-1])]
        idx = np.clip(np.searchsorted(times, te, side="right") - 1, 0, max(times.size - 2, 0))
        if times.size > 1:
            w = ((te - times[idx]) / (times[idx + 1] - times[idx]))[:, None]
            states = states[idx] * (1 - w) + states[idx + 1] * w
        else:
            states = np.repeat(states, te.size, axis=0)
        times = te
    extra = {}
    if frame is not None:
        tb, bb = np.array(frame.times), np.array(frame.positions)
        extra = dict(bottom=np.interp(times, tb, bb),
                     steps_bottom=dict(t=tb, bottom=bb, mass=np.array(frame.masses)))
    return times, states, dict(steps=steps, status=status, message=message, t=t, residual=rel,
                               **extra)
