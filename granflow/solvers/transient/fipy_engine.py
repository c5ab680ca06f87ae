"""The FiPy engine: FiPy's sweeps of the FiPy equations of the terms, coupled, to steady state.

Each balance of the model is the FiPy equation its terms assemble
(:class:`~.fipy_terms.FipyAssembly`), with a ``TransientTerm`` whose
coefficient is the pseudo-time mass (each balance scaled by the magnitude of
its terms, u measured in V: local time steps, as in the NumPy engine; the
centrifugal pressure's rows have none)::

    TransientTerm(r^2 m_u, u) == momentum terms,   TransientTerm(m_E, phi) == energy terms,
    0 == pressure rows.

**Coupled sweeps.** A pseudo step of size dt sweeps all balances together,
as one FiPy system in all the unknowns (FiPy's ``&`` of the equations):
the terms' FiPy forms and the derivatives they leave, written as FiPy
terms too (:mod:`.fipy_linear`), make the sweep a Newton step of the
implicit Euler step in pseudo time -- the NumPy engine's step, with FiPy's
terms, FiPy's treatment of its sources and FiPy's LU solver. The matrix is
built once per sweep from the terms' entries and handed to the solver
(:mod:`.fipy_system`, :mod:`.fipy_shim`); a step changes ln T by at most 1.5 (the NumPy
engine's limit). After each step every coefficient is refreshed at the new
state and the residual is the divergence of the terms' face fluxes plus
their sources; dt follows switched evolution relaxation, dt_{k+1} = dt_k
||R_{k-1}|| / ||R_k|| (at most ``ser_cap`` times larger), a step whose
residual turns non-finite or grows fifty-fold is undone and retried with
dt / 4.

**Segregated fall-back.** When coupled steps stall -- retried down to a
dt a thousand times smaller than where they started, or a solve fails, or
fifteen steps without a 5 % fall of the residual -- the engine makes
``SEGREGATED_STEPS`` steps of segregated sweeps instead (each balance in
its own variable, the others at their current values, ``sweeps`` rounds
per step: FiPy's ``sweep(var=...)`` of each equation), then returns to
coupled steps. ``info["segregated_steps"]`` counts them.

The stopping rule is the NumPy engine's: the largest relative residual of
the cell balances (each cell's residual over the magnitude of its terms)
below ``tol``. The run is bounded by its budget of steps and of wall time
(``max_seconds``, default ``TransientOptions.FIPY_MAX_SECONDS``); it then
ends with a reason. Every ``PROGRESS_SECONDS`` of wall time it logs a
progress line (INFO), and the callback sees every step.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np

from .fipy_shim import update_old
from .fipy_terms import FipyAssembly, linear_solver, solver_suite
from .stepping import _norm, stop_reason

log = logging.getLogger(__name__)

__all__ = ["fipy_pseudo_transient", "PROGRESS_SECONDS", "SEGREGATED_STEPS"]

_MAX_DPHI = 1.5           # largest change of ln T in one step
_STALL_STEPS = 15         # coupled steps without a 5 % fall below the best residual: a stall
_STALL_DT = 1e-3          # a coupled step retried below this fraction of its dt: a stall
#: Steps of segregated sweeps made when the coupled steps stall, before coupled steps resume.
SEGREGATED_STEPS = 10
#: Wall-time interval of the progress lines logged at INFO level.
PROGRESS_SECONDS = 5.0
#: The energy balance's derivatives through the switch (:mod:`.fipy_interface`) enter the
#: coupled steps once the largest relative residual is below this: far from steady state
#: they cost more steps than they save (the paper's planar case from rest: 32 steps, 38
#: with them from the start, 62 without them).
INTERFACE_BELOW = 0.1


def _relative(model, ev):
    """Each cell's residual over the magnitude of its terms (the NumPy engine's unit)."""
    scale = model.residual_scale(None, ev)
    return ev.residual / scale, scale


def fipy_pseudo_transient(model, x0, *, tol=1e-9, max_steps=2000, sweeps=1, dt0=10.0,
                          dt_max=1e12, ser_cap=4.0, max_seconds=120.0, callback=None,
                          max_retries=12, coupling="coupled", budget=None):
    """Pseudo-transient continuation of ``model`` from x0 with FiPy sweeps.

    Parameters
    ----------
    model : TransientModel
        The model; its terms' FiPy forms are assembled on its mesh.
    x0 : ndarray
        Initial state [u..., ln T...(, p...)].
    tol : float
        Stop when the largest relative residual falls below it.
    max_steps, sweeps : int
        Budget of pseudo steps, and the sweeps of each step (coupled sweeps,
        or rounds of segregated sweeps).
    dt0, dt_max, ser_cap : float
        First pseudo step, the largest, and the largest growth per step.
    max_seconds : float
        Wall-time budget of this run.
    budget : float, optional
        The whole solve's time budget, named in the message when it runs out
        (default ``max_seconds``; a solve with mesh sequencing or a remesh
        hands each run what is left of it).
    callback : callable, optional
        Called after each accepted step with a dict (step, dt, residual, delta, S, sweeps).
    coupling : {"coupled", "segregated"}
        Coupled steps with the segregated fall-back (default), or segregated
        sweeps only (for comparison).

    Returns
    -------
    dict with x, converged, steps, sweeps, residual (max relative), history,
    message, rejected, ev (the FiPy assembly's :class:`~.evaluation.Evaluation`
    of the final state), suite, budget (True when a budget ran out),
    segregated_steps.
    """
    if coupling not in ("coupled", "segregated"):
        raise ValueError(f"coupling = {coupling!r} is not allowed: choose 'coupled' or 'segregated'")
    t_start = time.perf_counter()
    try:
        f = FipyAssembly(model)
    except ValueError as exc:
        return dict(x=np.asarray(x0, dtype=float), converged=False, steps=0, sweeps=0,
                    residual=math.inf, history=[], rejected=0, ev=None, suite=solver_suite(),
                    message=str(exc), budget=False, segregated_steps=0)
    run = _Run(model, f, tol=tol, max_steps=max_steps, sweeps=sweeps, dt0=dt0, dt_max=dt_max,
               ser_cap=ser_cap, max_seconds=max_seconds, callback=callback,
               max_retries=max_retries, coupling=coupling, t_start=t_start,
               budget=max_seconds if budget is None else budget)
    return run(x0)


class _Run:
    """One run of the FiPy engine (its state between steps)."""

    def __init__(self, model, f, *, tol, max_steps, sweeps, dt0, dt_max, ser_cap, max_seconds,
                 callback, max_retries, coupling, t_start, budget):
        self.model, self.f = model, f
        self.tol, self.max_steps, self.sweeps = tol, max_steps, sweeps
        self.dt0, self.dt_max, self.ser_cap = dt0, dt_max, ser_cap
        self.max_seconds, self.callback, self.max_retries = max_seconds, callback, max_retries
        self.coupling, self.t_start, self.budget = coupling, t_start, budget
        self.solver = linear_solver()
        self.n_sweeps = 0
        self.segregated = 0
        self.vs = max(model.V, 1e-6)

    def evaluate(self):
        """Refresh at the current state: (Evaluation, relative residual, scale) or Nones."""
        with np.errstate(all="ignore"):
            try:
                ev = self.f.evaluation(full=True)
            except (ArithmeticError, ValueError):       # a state the closures cannot take
                return None, None, None
            rel, scale = _relative(self.model, ev)
        if not np.all(np.isfinite(rel)):
            return None, None, None
        return ev, rel, scale

    def masses(self, scale):
        n, f = self.model.n, self.f
        m = [f.w_u * scale[:n] / self.vs, scale[n: 2 * n]]
        if f.centrifugal:
            m.append(None)                   # the pressure rows are algebraic
        return m

    def step(self, x_old, dt, masses, segregated):
        """One pseudo step from x_old (the coefficients refreshed there); False if a solve failed."""
        f = self.f
        for v in f.variables:
            update_old(v)
        n = self.model.n
        rounds = self.sweeps
        with np.errstate(all="ignore"):
            for r in range(rounds):
                try:
                    if r > 0:
                        f.refresh()
                    if segregated:
                        for k in range(len(f.variables)):
                            if k > 0:
                                f.refresh()
                            f.system.solve(self.solver, dt, masses, block=k)
                            self.n_sweeps += 1
                    else:
                        f.system.solve(self.solver, dt, masses)
                        self.n_sweeps += 1
                except (RuntimeError, ValueError, ZeroDivisionError, ArithmeticError) as exc:
                    log.debug("sweep failed (%s) at dt %g", exc, dt)
                    return False
                x = f.state()
                if not np.all(np.isfinite(x)):
                    return False
                dx = x - x_old
                big = float(np.max(np.abs(dx[n: 2 * n]))) if n else 0.0
                if big > _MAX_DPHI:
                    f.set_state(x_old + dx * (_MAX_DPHI / big))
        return True

    def __call__(self, x0):
        model, f = self.model, self.f
        f.set_state(x0)
        ev, rel, scale = self.evaluate()
        if ev is None:
            return self._out(f.state(), False, 0, math.inf, [], 0, None,
                             "the initial state gives a non-finite residual", False)
        fnorm = best = _norm(rel)
        rmax = float(np.max(np.abs(rel)))
        dt = float(self.dt0)
        history = [(0, dt, rmax)]
        steps = rejected = stalled = 0
        seg_left = self.max_steps if self.coupling == "segregated" else 0
        message, budget = "", False
        last_log = self.t_start
        for steps in range(1, self.max_steps + 1):
            stop = stop_reason(rmax, self.tol, self.t_start, self.max_seconds)
            if stop is not None:
                steps -= 1
                budget = stop[0]
                if budget:
                    message = (f"not converged: relative residual {rmax:.2e} when the time budget "
                               f"of {self.budget:g} s ran out ({steps} steps, {self.n_sweeps} sweeps)")
                break
            x_old = f.state()
            masses = self.masses(scale)
            f.interface_derivatives = rmax < INTERFACE_BELOW
            accepted, dt_start = False, dt
            for _ in range(self.max_retries):
                segregated = seg_left > 0
                ok = self.step(x_old, dt, masses, segregated)
                if ok:
                    evn, reln, scalen = self.evaluate()
                    ok = evn is not None
                if ok:
                    fn = _norm(reln)
                    if not (fn > 50.0 * fnorm and fnorm > self.tol):
                        accepted = True
                        break
                f.set_state(x_old)
                f.refresh()                       # the coefficients of x_old again
                rejected += 1
                if not segregated and (not ok or dt < _STALL_DT * dt_start):
                    # the coupled step does not settle even at a much smaller dt: segregated sweeps
                    seg_left = SEGREGATED_STEPS
                    log.debug("coupled step %d stalls at dt %g: %d segregated steps", steps, dt,
                              SEGREGATED_STEPS)
                dt /= 4.0
            if not accepted:
                f.set_state(x_old)
                self.evaluate()
                message = (f"step {steps}: no acceptable step after {self.max_retries} retries "
                           f"(dt = {dt:.3g})")
                break
            if segregated:
                self.segregated += 1
                seg_left -= 1
            ratio = fnorm / fn if fn > 0 else self.ser_cap
            dt = min(dt * min(max(ratio, 0.25), self.ser_cap), self.dt_max)
            if fn < 0.95 * best:
                best, stalled = fn, 0
            else:
                stalled += 1
            if stalled >= _STALL_STEPS and not segregated and self.coupling == "coupled":
                seg_left, stalled, best = SEGREGATED_STEPS, 0, fn
                log.debug("coupled steps stall at step %d: %d segregated steps", steps, SEGREGATED_STEPS)
            ev, rel, scale, fnorm = evn, reln, scalen, fn
            rmax = float(np.max(np.abs(rel)))
            history.append((steps, dt, rmax))
            delta = model.h - ev.interface_height(model.h)
            if self.callback is not None:
                self.callback(dict(step=steps, t=math.nan, dt=dt, residual=rmax, sweeps=self.n_sweeps,
                                   delta=delta, S=float(ev.S)))
            now = time.perf_counter()
            if now - last_log >= PROGRESS_SECONDS:
                last_log = now
                log.info("FiPy engine: step %d, relative residual %.2e, delta %.4g, S %.5g, "
                         "%d sweeps, %.0f s (time budget %g s)", steps, rmax, delta, float(ev.S),
                         self.n_sweeps, now - self.t_start, self.budget)
            log.debug("fipy step %d: dt %.3g, residual %.3g%s", steps, dt, rmax,
                      " (segregated)" if segregated else "")
        converged = rmax < self.tol
        if converged:
            message = (f"converged: relative residual {rmax:.2e} < tol {self.tol:g} after {steps} steps "
                       f"({self.n_sweeps} sweeps)")
        elif not message:
            budget = True
            message = (f"not converged: relative residual {rmax:.2e} after {steps} steps "
                       f"({self.n_sweeps} sweeps; max_steps)")
        return self._out(f.state(), converged, steps, rmax, history, rejected, ev, message,
                         budget and not converged)

    def _out(self, x, converged, steps, rmax, history, rejected, ev, message, budget):
        return dict(x=x, converged=converged, steps=steps, sweeps=self.n_sweeps, residual=rmax,
                    history=history, message=message, rejected=rejected, ev=ev,
                    suite=solver_suite(), budget=budget, segregated_steps=self.segregated)
