"""solve_transient: relax a scene to its steady state on the finite-volume mesh."""

from __future__ import annotations

import logging
import math
import time

import numpy as np

from ...physics.material import check_range
from ...scenes.base import Scene
from ...scenes.boundaries import has_free_surface
from ..bvp.bed import uniform_counterpart
from ..options import DEFAULT_DX_FINE, TransientOptions
from ..result import STATUS_FAILED, STATUS_NOT_CONVERGED, STATUS_SUCCESS, SteadyState
from . import resolution
from .fipy_engine import PROGRESS_SECONDS, fipy_pseudo_transient
from .mesh import DEFAULT_GROWTH, default_fine_depth, default_mesh
from .model import TransientModel
from .stepping import integrate, pseudo_transient

log = logging.getLogger(__name__)

__all__ = ["solve_transient"]

_MAX_REMESH = 2
_FROM_REST = object()        # initial: from rest, without the centrifugal pressure's second start


def solve_transient(scene: Scene, *, initial=None, perturbation=None, callback=None, terms=(),
                    **options) -> SteadyState:
    """Steady state of a scene by time stepping the finite-volume equations.

    Parameters
    ----------
    scene : Scene
        A scene with a bumpy wall at y = h, the erodible bed and a fixed wall
        at y = 0 (e.g. Planar or Annular).
    initial : SteadyState or ndarray, optional
        Warm start: a previous solution (BVP or transient), interpolated onto
        the mesh, or a state vector of the model. Default: grains at rest with
        a bed temperature profile.
    perturbation : callable or ndarray, optional
        Added to the initial state: an array of the state's length
        ``[u cells..., ln T cells...]``, or ``f(y) -> (du, dlnT)`` evaluated at
        the cell centres.
    callback : callable, optional
        Called after each step with a dict (step, dt, residual, delta, S).
    terms : sequence of Term, optional
        Terms added to the model's balances (:mod:`.terms`); a term written
        in FiPy form only is carried by ``engine="fipy"`` alone.
    **options
        The fields of :class:`granflow.solvers.options.TransientOptions`, with
        their defaults and ranges there: ``engine`` ("numpy": Newton steps on
        the NumPy assembly of the terms, the default; "fipy": FiPy's sweeps of
        the FiPy equations of the same terms, ``sweeps`` per step, bounded by
        ``max_steps`` and ``max_seconds``), ``mode`` ("pseudo": pseudo-transient
        continuation with local time steps, the fastest; "physical":
        time-accurate implicit steps with the physical mass rho nu,
        (3/2) rho nu, the true start-up in units d (rho_p/P)^1/2, until the
        relative residual falls below ``physical_until``, then continuation
        steps with the same mass; both converge to the same discrete steady
        state), ``tol`` (on the largest relative residual of the cell
        balances), ``max_steps``, ``bottom``, ``drive`` and ``S`` (with
        ``drive="stress"`` the result's ``scene.V`` is the wall velocity
        reached), the mesh (``n_cells``, ``fine_depth``, ``dx_fine``,
        ``growth``, ``dx_max``; without ``dx_fine`` and ``n_cells`` the
        spacing is the default or, under a steep pressure at the wall, a
        fraction of its scale height, :mod:`.resolution`), ``dt0``,
        ``remesh`` (if the interface leaves the fine zone the mesh is
        rebuilt around it and the solve continues),
        and for the physical mode ``rtol``, ``physical_until`` and ``t_end``.
        The physical mode steps in the scene's time-dependent frame
        (``scene.options.frame``, ``bed_response``; :mod:`~granflow.solvers.transient.frames`): with
        ``bed_response="frozen"`` kappa_b is held at its value in ``initial``
        (required then), in the dilatant frame the fixed wall moves with the
        conserved mass (``info["physical_bottom"]``: its displacement when
        the time stepping hands over). The continuation that follows solves
        the steady equations, which are the same in every frame, at the
        scene's gap.

    Notes
    -----
    From rest, a fine zone finer than half the default spacing, or one of more
    than :data:`~.resolution.MAX_FINE_CELLS` cells before delta is known, is
    reached by mesh sequencing (:func:`~.resolution.sequence_spacing`): the
    steady state on a coarser mesh (reached the same way) starts the solve;
    ``info["sequence"]`` lists those levels, whose steps count in
    ``info["steps"]`` and in the budget. A level that does not converge is
    the result, its message naming the level. With the centrifugal pressure
    a solve from rest (pseudo mode) starts from the state under the uniform
    pressure, as the BVP does (``info["start"]``).

    A warm start from a transient result of the same gap reuses its mesh
    (``info["fine_depth"]``, ``info["dx_fine"]``) and its state vector, so the
    model of a result is ``TransientModel(scene, default_mesh(scene,
    fine_depth=info["fine_depth"], dx_fine=info["dx_fine"]))`` and
    ``info["state"]`` is its steady state.

    Returns
    -------
    SteadyState
        method "transient"; ``info`` holds engine, steps, sweeps (FiPy sweeps,
        0 for the NumPy engine), ``seconds_per_step`` (the solve's wall time
        over its steps), residual, n_cells, converged, remeshes, history and
        the final state vector ``state`` (and ``fipy_suite``, the FiPy solver
        suite, for the FiPy engine). The NumPy engine's ``info["timing"]``
        says where the pseudo steps' time went: ``jacobian``, ``linear`` (the
        factorisations and solves of the step matrix) and ``residual`` (the
        steps' own evaluations), in seconds, ``jacobians`` (how many) and
        ``seconds`` (the whole solve's, mesh sequencing and set-up included;
        physical-time steps are in neither part).
    """
    t0 = time.perf_counter()
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a granflow Scene, got {type(scene).__name__}")
    opts = TransientOptions.from_kwargs(**options)
    if opts.engine == "numpy":          # the FiPy engine logs its own progress lines
        callback = _LoggedProgress.around(callback)
    if initial is _FROM_REST:
        initial = None
    elif (initial is None and perturbation is None and opts.mode == "pseudo"
            and scene.options.pressure == "centrifugal" and not has_free_surface(scene)):
        return _centrifugal_from_rest(scene, t0, callback, terms, options)
    if has_free_surface(scene):
        _check_free_surface(scene, opts)
        why = scene.no_steady_flow()
        if why is not None:
            return SteadyState(success=False, status=STATUS_FAILED, message=why, method="transient",
                               scene=scene, seconds=time.perf_counter() - t0,
                               info=dict(engine=opts.engine, steps=0, converged=False))
    _check_array_like("initial", initial, "a SteadyState (a previous result), a state vector or None")
    if not callable(perturbation):
        _check_array_like("perturbation", perturbation, "a state vector, a function of y or None")
    engine = opts.engine
    mode, tol, max_steps, n_cells = opts.mode, opts.tol, opts.max_steps, opts.n_cells
    bottom = scene.bottom.thermal if opts.bottom is None else opts.bottom
    drive, S_drive = opts.drive, opts.S
    fine_depth, dx_fine, growth, dx_max, dt0 = (opts.fine_depth, opts.dx_fine, opts.growth,
                                                opts.dx_max, opts.dt0)
    remesh, rtol, physical_until, t_end = opts.remesh, opts.rtol, opts.physical_until, opts.t_end
    same_mesh = (isinstance(initial, SteadyState) and initial.method == "transient"
                 and "fine_depth" in initial.info and initial.scene.h == scene.h
                 and n_cells is None and growth is None and dx_max is None)
    known = (initial.delta if isinstance(initial, SteadyState) and initial.success
             and math.isfinite(initial.delta) else None)
    if same_mesh:
        # warm start from a transient solution: keep its mesh (and its state vector)
        fine_depth = initial.info["fine_depth"] if fine_depth is None else fine_depth
        dx_fine = initial.info["dx_fine"] if dx_fine is None else dx_fine
    elif dx_fine is None and n_cells is None:
        dx_fine = resolution.spacing(scene)
    if fine_depth is None:
        fine_depth = default_fine_depth(scene) if known is None else resolution.fine_depth_for(scene, known)
    sequence = []
    carried = {}                       # the coarser levels' time by part (mesh sequencing)
    if initial is None and perturbation is None and mode == "pseudo":
        target = (dx_fine if dx_fine is not None else DEFAULT_DX_FINE if n_cells is None
                  else min(min(fine_depth, scene.h) / n_cells, 1.0))
        level = resolution.sequence_spacing(target, min(fine_depth, scene.h),
                                            delta_known=opts.fine_depth is not None)
        if level is not None:
            # mesh sequencing: the state at a coarser spacing (reached the same way) starts this one
            coarse = solve_transient(scene, callback=callback, terms=terms, **dict(
                options, n_cells=None, dx_fine=level, fine_depth=opts.fine_depth))
            own = coarse.info.get("sequence", [])
            sequence = own + [dict(
                dx_fine=coarse.info["dx_fine"], n_cells=coarse.info["n_cells"],
                steps=coarse.info["steps"] - sum(level["steps"] for level in own),
                sweeps=coarse.info["sweeps"] - sum(level["sweeps"] for level in own),
                success=bool(coarse.success))]
            carried = coarse.info.get("timing", {})
            if coarse.success:
                initial = coarse
                if opts.fine_depth is None and n_cells is None:
                    fine_depth = resolution.fine_depth_for(scene, coarse.delta)
    if sequence and not sequence[-1]["success"]:
        # the coarser level used the budget without converging: its result says so
        coarse.message += f" (at the mesh sequence's level dx_fine = {coarse.info['dx_fine']:.3g})"
        coarse.info["sequence"] = sequence[:-1]
        coarse.seconds = time.perf_counter() - t0
        return coarse
    mesh_kw = dict(n_cells=n_cells, fine_depth=fine_depth, dx_fine=dx_fine)
    if growth is not None:
        mesh_kw["growth"] = growth
    if dx_max is not None:
        mesh_kw["dx_max"] = check_range("dx_max", dx_max, 0.0, scene.h, high_open=False)
    mesh = default_mesh(scene, **mesh_kw)
    model = TransientModel(scene, mesh, mode=mode, bottom=bottom, drive=drive, S=S_drive, terms=terms)
    if engine == "numpy":
        model.require_numpy()
    x0 = _initial_state(model, initial)
    frozen = mode == "physical" and scene.options.bed_response == "frozen"
    if frozen:                        # kappa_b held at its value in the state perturbed
        if initial is None:
            raise ValueError("bed_response = 'frozen' holds the bed conductivity at its value in the "
                             "state being perturbed: give initial= (a steady state or a state "
                             "vector) with mode = 'physical'")
        model.freeze_bed(x0)
    x0 = _perturb(model, x0, perturbation)
    total_steps = sum(level["steps"] for level in sequence)
    total_sweeps = sum(level["sweeps"] for level in sequence)
    total_segregated = 0
    timing = {k: carried.get(k, 0) for k in ("jacobian", "linear", "residual", "jacobians")}
    calls = 0
    remeshes = 0
    history = []
    physical = None
    deadline = t0 + opts.max_seconds

    def relax(model, x0, steps_left, warm):
        budget = dict(tol=tol, max_steps=steps_left, callback=callback,
                      dt0=_first_step(dt0, mode, warm),
                      max_seconds=max(deadline - time.perf_counter(), 0.0))
        if engine == "fipy":
            return fipy_pseudo_transient(model, x0, sweeps=opts.sweeps, budget=opts.max_seconds,
                                         **budget)
        # from rest the Jacobian is kept three steps when the residual stops falling; a warm
        # start refreshes it at once (near a fold a kept Jacobian stalls the last steps)
        return pseudo_transient(model, x0, jac_min_age=1 if warm else 3, **budget)

    with np.errstate(all="ignore"):
        if mode == "physical":
            times, states, physical = integrate(
                model, t_end, x0, dt0=1e-3 if dt0 is None else dt0, rtol=rtol,
                max_steps=max_steps, steady_tol=max(physical_until, tol),
                callback=callback)
            total_steps += physical["steps"]
            x0 = states[-1]
            physical["times"] = times
            # the steady state is the paper's in every frame: the continuation that follows
            # solves the steady equations at the scene's gap, kappa_b from the state
            physical["bottom"] = float(model.bottom_shift)
            model.frozen_kappa = None
            if model.bottom_shift != 0.0:
                model.set_bottom(0.0)
            if physical["status"] == "failed":
                log.info("physical stepping failed (%s); continuing with continuation steps",
                         physical["message"])
        for attempt in range(_MAX_REMESH + 1):
            out = relax(model, x0, max(max_steps - total_steps, 0), initial is not None or attempt > 0)
            total_steps += out["steps"]
            total_sweeps += out.get("sweeps", 0)
            total_segregated += out.get("segregated_steps", 0)
            for key, value in out.get("timing", {}).items():
                timing[key] += value
            history.extend(out["history"])
            if not out["converged"] or not remesh or attempt == _MAX_REMESH:
                break
            prof = model.profiles(out["x"], out["ev"])
            yE = prof["y_E"]
            margin = 2.0 + 0.1 * prof["delta"]
            if prof["delta"] <= 0 or mesh.in_fine_zone(yE, margin) or total_steps >= max_steps:
                break
            log.info("interface at delta = %.4g outside the fine zone (%.4g): remeshing",
                     prof["delta"], mesh.fine_depth)
            mesh_kw["fine_depth"] = resolution.fine_depth_for(scene, prof["delta"])
            mesh = default_mesh(scene, **mesh_kw)
            new = TransientModel(scene, mesh, mode=mode, bottom=bottom, drive=drive, S=S_drive,
                                 terms=terms)
            x0 = new.state_from_profiles(prof["y"], prof["u"], prof["T"], prof["p"], prof["log_T"])
            calls += model.counters["residual_calls"]
            model = new
            remeshes += 1
    x = out["x"]
    converged = bool(out["converged"])
    if out["ev"] is None and not converged:
        # refused before any state was assembled (the FiPy engine and a fast first cell):
        # no profiles, which a term without NumPy assembly could not give anyway
        return SteadyState(success=False, status=STATUS_FAILED, message=out["message"],
                           method="transient", scene=scene, seconds=time.perf_counter() - t0,
                           info=dict(engine=engine, steps=total_steps, sweeps=total_sweeps,
                                     n_cells=model.n, converged=False, mode=mode,
                                     dx_fine=mesh.dx_fine, fine_depth=mesh.fine_depth,
                                     sequence=sequence, history=history))
    prof = model.profiles(x, out["ev"])
    if converged:
        status = STATUS_SUCCESS
        message = (f"converged: relative residual {out['residual']:.2e} < tol {tol:g} after "
                   f"{total_steps} steps" + (f" ({total_sweeps} FiPy sweeps)" if engine == "fipy" else "")
                   + (f" ({remeshes} remesh)" if remeshes else ""))
        if prof["bottom"] >= 1.0 and scene.interface is not None:
            message += ("; no bed: the fast flow fills the gap, with Richman's conditions "
                        "(11)-(12) at the fixed wall")
        under = prof["T"] < np.finfo(float).tiny
        if np.any(under):
            message += (f"; T underflows double precision below y = {prof['y'][under].max():.4g} "
                        "(a bed hundreds of decay lengths deep, at rest there)")
    elif total_steps >= max_steps or out.get("budget"):
        status, message = STATUS_NOT_CONVERGED, out["message"]
    else:
        status, message = STATUS_FAILED, out["message"]
    if not converged and total_steps != out["steps"]:
        # the last stepping's count alone would read "after 0 steps" after a sequence or remesh
        message += (f" ({total_steps} steps in all, with the mesh sequence, the physical "
                    f"steps and remeshes; {time.perf_counter() - t0:.3g} s)")
    info = dict(engine=engine, steps=total_steps, sweeps=total_sweeps, residual=out["residual"],
                n_cells=model.n, converged=converged,
                remeshes=remeshes, mode=mode, bottom=bottom, drive=drive, V=prof["V"],
                fine_depth=mesh.fine_depth,
                dx_fine=mesh.dx_fine, growth=mesh_kw.get("growth", DEFAULT_GROWTH),
                dx_max=mesh_kw.get("dx_max", scene.decay_length), history=history,
                rejected=out.get("rejected", 0),
                sequence=sequence, mesh_bottom=mesh.bottom,
                state=x.copy(), y_E=prof["y_E"], residual_calls=calls + model.counters["residual_calls"],
                regime=("no-bed" if prof["bottom"] >= 1.0 else "bed" if prof["delta"] > 0
                        else "no-fast-flow"),
                bottom_weight=float(prof["bottom"]))
    seconds = time.perf_counter() - t0
    info["seconds_per_step"] = seconds / total_steps if total_steps else math.nan
    if engine == "numpy":
        info["timing"] = dict(timing, seconds=seconds)
    if engine == "fipy":
        info["fipy_suite"] = out.get("suite")
        info["segregated_steps"] = total_segregated
    if physical is not None:
        info["physical_time"] = float(physical["t"])
        info["physical_steps"] = int(physical["steps"])
        info["physical_status"] = physical["status"]
        info["physical_bottom"] = physical["bottom"]
    if drive == "stress" and converged and math.isfinite(prof["V"]) and prof["V"] > 0:
        scene = scene.with_V(prof["V"])     # the wall velocity is an outcome
    return SteadyState(success=converged, status=status, message=message, method="transient",
                       scene=scene, delta=float(prof["delta"]), S=float(prof["S"]),
                       u_slip=float(prof["u_slip"]), y=prof["y"], u=prof["u"], nu=prof["nu"],
                       T=prof["T"], Q=prof["Q"], p=prof["p"], log_T=prof["log_T"],
                       seconds=time.perf_counter() - t0, info=info)


def _centrifugal_from_rest(scene, t0, callback, terms, options) -> SteadyState:
    """The centrifugal pressure from the uniform-pressure state, as the BVP starts it; else from rest.

    From rest at a fast wall (annular V = 30 to 50, curvilinear shear rate)
    the pseudo steps pass through states whose centrifugal pressure
    collapses at the wall and diverge; the state under the uniform pressure
    (:func:`~granflow.solvers.bvp.bed.uniform_counterpart`) is a start close
    to the centrifugal one. Its steps count in the budget (``info["start"]``
    says which start it was).
    """
    opts = TransientOptions.from_kwargs(**options)
    base = solve_transient(uniform_counterpart(scene), callback=callback, terms=terms, **options)
    left = dict(options, max_steps=max(opts.max_steps - base.info.get("steps", 0), 1))
    start = "uniform pressure" if base.success else "rest"
    res = solve_transient(scene, initial=base if base.success else _FROM_REST, callback=callback,
                          terms=terms, **left)
    res.info["steps"] += base.info.get("steps", 0)
    res.info["start"] = start
    if base.success:
        res.message += f" (from the uniform-pressure state, reached in {base.info['steps']} steps)"
    res.seconds = time.perf_counter() - t0
    if not base.success:
        res.message += f" (from rest; the uniform-pressure state to start from: {base.message})"
    return res


def _check_free_surface(scene: Scene, opts: TransientOptions) -> None:
    """Refuse the options a layer with a free surface does not take (ValueError naming them)."""
    if opts.engine == "fipy":
        raise ValueError(f"engine = 'fipy' does not solve the {scene.kind} scene: its free surface, "
                         "the slope's weight and the solved pressure have no FiPy terms; use "
                         "engine = 'numpy'")
    if opts.drive != "velocity" or opts.S is not None:
        raise ValueError(f"drive and S are not allowed for the {scene.kind} scene: it has no moving "
                         "wall (its weight drives it)")
    if opts.bottom is not None:
        raise ValueError(f"bottom = {opts.bottom!r} is not allowed for the {scene.kind} scene: its "
                         "rigid base takes Richman's conditions (11)-(12), not a bed's")


class _LoggedProgress:
    """The step callback, and a progress line logged at INFO every ``every`` seconds of stepping.

    The NumPy engine's counterpart of the FiPy engine's progress lines, at the same interval.
    """

    every = PROGRESS_SECONDS

    def __init__(self, callback):
        self.callback = callback
        self.last = time.perf_counter()

    @classmethod
    def around(cls, callback):
        """The callback wrapped once, when INFO messages are shown (else as given)."""
        if isinstance(callback, cls) or not log.isEnabledFor(logging.INFO):
            return callback
        return cls(callback)

    def __call__(self, report):
        if self.callback is not None:
            self.callback(report)
        now = time.perf_counter()
        if now - self.last >= self.every:
            self.last = now
            log.info("transient: step %s, relative residual %.3g, delta %.4g, S %.4g",
                     report.get("step"), report.get("residual", math.nan),
                     report.get("delta", math.nan), report.get("S", math.nan))


def _first_step(dt0, mode, warm):
    """First pseudo step: 10 from rest, 1e3 from a warm start or in the physical polish."""
    if dt0 is not None and mode == "pseudo":
        return float(dt0)
    return 1e3 if (warm or mode == "physical") else 10.0


def _check_array_like(name: str, value, allowed: str) -> None:
    """Raise a TypeError naming ``name`` unless ``value`` is None, a SteadyState or numbers."""
    if value is None or isinstance(value, SteadyState):
        return
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be {allowed}, got {type(value).__name__} {value!r:.40}") from None


def _initial_state(model: TransientModel, initial):
    if initial is None:
        return model.start_state()
    if isinstance(initial, SteadyState):
        st = initial.info.get("state") if initial.method == "transient" else None
        if st is not None and np.shape(st) == (model.size,) and initial.info.get("n_cells") == model.n:
            return np.array(st, dtype=float)
        # ln T, finite where T underflows below a deep bed
        log_T = np.asarray(initial.log_T, dtype=float)
        if (initial.y.size < 2 or log_T.shape != initial.y.shape or not np.all(np.isfinite(log_T))
                or not np.all(np.isfinite(initial.u))):
            raise ValueError("initial must be a SteadyState with finite, positive profiles "
                             f"(got success={initial.success}, message={initial.message!r})")
        return model.state_from_profiles(initial.y, initial.u, initial.T, initial.p, log_T)
    x = np.asarray(initial, dtype=float)
    if x.shape != (model.size,) or not np.all(np.isfinite(x)):
        raise ValueError(f"initial must be a SteadyState or a finite state vector of length "
                         f"{model.size}, got shape {x.shape}")
    return x.copy()


def _perturb(model: TransientModel, x, perturbation):
    if perturbation is None:
        return x
    if callable(perturbation):
        du, dphi = perturbation(model.yc.copy())
        d = np.concatenate((np.broadcast_to(np.asarray(du, float), (model.n,)),
                            np.broadcast_to(np.asarray(dphi, float), (model.n,)),
                            np.zeros((model.nv - 2) * model.n)))
    else:
        d = np.asarray(perturbation, dtype=float)
        if d.shape != x.shape:
            raise ValueError(f"perturbation must have length {x.size}, got shape {d.shape}")
    if not np.all(np.isfinite(d)):
        raise ValueError("perturbation must be finite")
    return x + d
