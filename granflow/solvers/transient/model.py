"""The discretised physics: cell-centred finite volumes for u and phi = ln T.

Equations (rho_p = d = 1, so rho nu = nu)
-----------------------------------------
Momentum, everywhere (fast flow and bed; Eq. 3 with (2) equals (14)/(26))::

    nu du/dt = r^-2 d/dy (r^2 eta du/dy) + f,   eta = closures.viscosity(p, T)

with r the scene's momentum weight and f its body force (zero in the paper's scenes).

Energy, in the fast flow (nu < nu_E)::

    (3/2) nu dT/dt = -dQ/dy + s u' - Gamma,   Q = -k T',  k of Eq. (5),  Gamma of (6), L of (7)

Energy, in the bed (nu >= nu_E): a linear equation whose steady form is Eq. (15)::

    (3/2) nu dT/dt = -dQ/dy - kappa_b T / lambda^2,   Q = -kappa_b T',

with a conductivity kappa_b that is uniform over each bed region,
``kappa_b = -Q_E lambda / T_E``, Q_E the paper's interface flux (13)/(25) that
the scene's erodible bed (``scene.interface``) draws at the interface state
(T_E the switch temperature at the interface y_E, L_E per
``options.interface_L``). In steady state T'' = T/lambda^2 holds in the bed
whatever kappa_b is, the bottom condition T' = T/lambda selects the decaying
solution, so the bed draws -kappa_b T_E / lambda = Q_E from the fast flow:
**the energy flux Q is the conserved quantity across the switch** (one flux
per face, shared by the two cells), it is continuous at y_E, and its value
there is (13)/(25). When the bed reaches the moving wall (no fast flow) T_E
is the wall temperature and L_E the wall's L (Eq. 7 with the wall shear rate,
or (16) with ``interface_L="bed"``), the delta -> 0 limit used by the BVP's
state without fast flow; the wall flux (12) then uses the same L.
kappa_b is not lagged: it is recomputed from the state (interface position,
its temperature and shear rate) at every residual evaluation, so the residual
is a function of the state alone, and its dependence on the few cells around
the interface is part of the Jacobian (:func:`.coloured_jacobian.jacobian`).
nu always follows from the quasi-static normal balance (2),
closures.nu_from_pressure(p(y), T), cancellation-free.

The bed equation is a model of the steady bed, not a physical transient: in
physical time the bed relaxes towards (15) with the physical mass (3/2) rho nu.
These are the time derivatives of the isochoric frame (the default); the
dilatant frame and the frozen kappa_b (``scene.options.frame``,
``bed_response``) are in :mod:`~granflow.solvers.transient.frames`.

Discretisation
--------------
Each piece below is one term object of :mod:`.momentum_terms` or
:mod:`.energy_terms`, which assembles it for NumPy (:meth:`evaluate` sums
the terms) and as FiPy terms (:class:`.fipy_terms.FipyAssembly`); the list
of a balance is :func:`default_terms`, and ``terms=`` adds to it.

* Unknowns per cell: u_i and phi_i = ln T_i; the flat state vector is
  ``[u_0 .. u_{n-1}, phi_0 .. phi_{n-1}]``.
* Momentum face stress s_f = eta_eff (u_{i+1} - u_i)/(y_{i+1} - y_i): eta_eff
  is the viscosity at T_eff with T_eff^1/2 the logarithmic mean of
  T_i^1/2 and T_{i+1}^1/2, i.e. the exact harmonic average of 1/eta for ln T
  linear between centres; the bed velocity, u' ~ T^1/2, is then exact on coarse cells.
* Energy face flux Q_f = -k_f T_f (phi_{i+1} - phi_i)/(y_{i+1} - y_i) with
  T_f = exp(phi interpolated to the face): exact for exponential T. The bed
  sink integrates T over the cell with the exponential interpolant, so a bed
  profile T = T_E exp(-(y_E - y)/lambda) is an exact discrete steady state on any mesh.
* Switch: the sub-cell interface of :mod:`.interface` (crossings placed where
  the one-sided fluxes agree, series face flux, blended sources).
* Moving wall (``scene.top``, a bumpy wall at y = h): the slip (11) as a
  Robin condition, following FiPy's documented recipe (express the boundary
  value through the boundary gradient and eliminate it): u_h + l u'_h = V
  with the wall's slip length l and a second-order one-sided u'_h;
  S = eta_h u'_h. The wall energy flux (12) with T_h extrapolated linearly
  in phi. Fixed wall (``scene.bottom``): its velocity (0) and its condition
  on T where the bed reaches it, T' = T/lambda (``bottom="bed"``, the paper
  scenes' choice) or Q = 0 (``bottom="adiabatic"``). Where the fast flow
  reaches the fixed wall (a thin gap without bed), Richman's conditions
  there instead, with the sign of a lower wall: the slip (11) as a Robin
  condition and Q(0) = +Q_B(0) of (12), with the local s, p and T
  (:class:`.momentum_terms.FixedWallSlip`, :class:`.energy_terms.FixedWallSupply`),
  weighted by the fast fraction of the first cell's lower half
  (:func:`.interface.bottom_fast_part`, continuous in the state).

Variants (``scene.options``)
----------------------------
* ``bed_energy="kinetic"``: the bed's conductivity is (5) at the local state
  (no kappa_b, no jump at nu_E), its sink Gamma of (6) with L of (16)
  (:class:`.energy_terms.KineticBedSink`), no production, and the bottom
  condition T'/T = 2 w'/w of the scene's kinetic bed at y = 0.
* ``shear_rate="curvilinear"``: gamma = u' + u/r in the face stress, at both
  walls and in L; the fast flow's divergence (1/r)(rQ)' as the source Q/r
  (:class:`.energy_terms.CurvilinearDivergence`); the bed keeps the planar (15).
* ``pressure="centrifugal"``: p is a third unknown per cell (the state is
  ``[u, phi, p]``), with the algebraic rows dp/dy = -nu u^2/r from p(0) = 1
  (no mass in pseudo time); the switch temperature, the walls' and the
  interface's pressure follow the state (:meth:`TransientModel.set_pressure`,
  :mod:`.solved_pressure`).
* A free surface above a bumpy base, no bed (the incline): :mod:`.free_surface_terms`,
  p solved from p' = -nu cos(theta), p(h) = 0; every cell fast.
* Only fast or partly fast cells (and faces) evaluate the fast closures (L,
  Gamma, k). p(y), r(y), ln T_switch(y), the body force and all geometric
  weights at the nodes and faces are computed once per model; inside a step
  the scene is asked only at the interface positions (pressure, radius and
  switch temperature at each y_E, a few calls per crossing).
* A jump of ln T between neighbours beyond 3 (met only far from steady state)
  boosts the face temperature (:func:`.discrete.steep_factor`), so that a cold
  cell next to a hot one is never cut off; every resolved profile is unaffected.
"""

from __future__ import annotations

import numpy as np

from ...physics import closures
from ...scenes.base import Scene
from ...scenes.boundaries import check_layout, has_free_surface
from ..options import BOTTOM_CONDITIONS, MODES, TransientOptions
from . import frames, solved_pressure
from . import profiles as model_profiles
from . import states as model_states
from .assembly import NumpyAssembly
from .discrete import one_sided_weights
from .energy_terms import (
    BedSink,
    CurvilinearDivergence,
    Dissipation,
    EnergyFlux,
    FixedWallSupply,
    FixedWallTemperature,
    KineticBedSink,
    Production,
    WallEnergySupply,
)
from .evaluation import Evaluation
from .free_surface_terms import FreeSurfaceFlux, FreeSurfaceStress, SlopeWeight
from .interface import bottom_interface, locate_switch
from .mesh import DEFAULT_DX_FINE, TransientMesh, default_mesh
from .momentum_terms import BodyForce, FixedWallSlip, FixedWallVelocity, StressFlux, WallSlip
from .terms import Term, split_terms

__all__ = ["TransientModel", "BOTTOM_CONDITIONS", "MODES", "default_mesh", "default_terms"]

_TINY = 1e-300


def default_terms(scene: Scene, slope: float, drive: str = "velocity",
                  S: float | None = None) -> tuple[Term, ...]:
    """The terms of the paper's balances for a scene, momentum first.

    ``slope`` is d(ln T)/dy at the fixed wall (:meth:`FixedBumpyWall.log_temperature_slope`).
    A free surface replaces the moving wall's slip and supply; a slope adds its weight."""
    free = has_free_surface(scene)
    momentum = [StressFlux(), FreeSurfaceStress() if free else WallSlip(drive, S),
                FixedWallVelocity(scene.bottom.velocity), FixedWallSlip(scene.bottom)]
    if scene.has_body_force:
        momentum.append(BodyForce(scene))
    if scene.slope:
        momentum.append(SlopeWeight(scene.slope))
    energy = [EnergyFlux(), FreeSurfaceFlux() if free else WallEnergySupply(),
              FixedWallTemperature(slope), FixedWallSupply(scene.bottom), Production(), Dissipation()]
    if scene.interface is not None:
        energy.append(KineticBedSink() if scene.options.bed_energy == "kinetic" else BedSink())
    if scene.options.shear_rate == "curvilinear" and scene.curvature(scene.h) != 0:
        energy.append(CurvilinearDivergence())
    return tuple(momentum + energy)


class TransientModel:
    """Discretised momentum and energy equations of one scene on a FiPy mesh.

    Parameters
    ----------
    scene : Scene
        A scene with a bumpy wall at y = h, the erodible bed and a fixed wall at y = 0.
    mesh_or_n_cells : TransientMesh, fipy.Grid1D, int or None
        A mesh, or the number of fine cells of the default mesh (None: default).
    mode : {"pseudo", "physical"}
        Which mass :meth:`time_mass` returns: the physical one (rho nu,
        (3/2) rho nu dT/dphi) or the pseudo-time one (each equation scaled by
        its own flux magnitude, i.e. local time steps).
    bottom : {"bed", "adiabatic"} or None
        Condition at y = 0: T' = T/lambda (consistent with the semi-infinite
        bed) or zero energy flux; None: the one the scene's fixed wall states.
    fine_depth : float, optional
        Depth of the fine zone of the default mesh.
    drive : {"velocity", "stress"}
        How the moving wall is driven: at its velocity V with the slip (11)
        (the paper's case, default), or by a prescribed wall shear stress
        ``S`` (a slider pulled by a given force): then eta u'(h) = S and the
        wall velocity V = u(h) + u_B is an outcome (``profiles(...)["V"]``).
    S : float
        The wall stress for ``drive="stress"``, in (0, 10).
    terms : sequence of Term, optional
        Terms added to the balances (after the paper's, :func:`default_terms`).

    Attributes
    ----------
    momentum, energy : tuple of Term
        The terms of each balance (:mod:`.terms`); the residual is their sum.
    """

    def __init__(self, scene: Scene, mesh_or_n_cells=None, mode: str = "pseudo",
                 bottom: str | None = None, fine_depth: float | None = None,
                 drive: str = "velocity", S: float | None = None, terms=()):
        if not isinstance(scene, Scene):
            raise ValueError(f"scene must be a granflow Scene, got {type(scene).__name__}")
        check_layout(scene, "transient")
        opts = TransientOptions(mode=mode, bottom=bottom, drive=drive, S=S)
        self.scene = scene
        self.mode = opts.mode
        self.bottom = scene.bottom.thermal if opts.bottom is None else opts.bottom
        self.drive = opts.drive
        self.S_drive = opts.S
        m = mesh_or_n_cells
        if isinstance(m, TransientMesh):
            mesh = m
        elif m is None or isinstance(m, (int, np.integer)):
            mesh = default_mesh(scene, n_cells=m, fine_depth=fine_depth)
        elif hasattr(m, "cellVolumes"):           # a FiPy Grid1D
            mesh = TransientMesh(np.asarray(m.cellVolumes, dtype=float), scene.h, DEFAULT_DX_FINE,
                                 bottom=float(np.asarray(m.faceCenters.value)[0][0]))
        else:
            raise ValueError("mesh_or_n_cells must be a TransientMesh, a fipy Grid1D, an int or None, "
                             f"got {type(m).__name__}")
        if abs(mesh.h - scene.h) > 1e-9 * scene.h:
            raise ValueError(f"mesh length {mesh.h:g} differs from the gap h = {scene.h:g}")
        self.mesh = mesh
        self._setup(tuple(terms) if terms is not None else ())

    # ------------------------------------------------------------------ set-up
    def _setup(self, extra) -> None:
        sc, mat, me = self.scene, self.scene.material, self.mesh
        self.mat = mat
        self.opt = sc.options
        self.top, self.bed, self.wall0 = sc.top, sc.interface, sc.bottom
        self.n = me.n_cells
        self.h = sc.h
        self.V = sc.velocity_scale                      # the unit u is measured in
        self.lam = sc.decay_length
        self.bed_L = sc.bed_L
        yc, yf, dx = me.yc, me.yf, me.dx
        self.yc, self.yf, self.dx = yc, yf, dx
        self.yn = np.append(yc, sc.h)                    # nodes: centres and the wall
        self.dyn = np.diff(self.yn)                      # segment lengths (n)
        self.half_lo = yc - yf[:-1]                      # lower and upper half cells
        self.half_hi = yf[1:] - yc
        self.w_face = (yf[1:-1] - yc[:-1]) / (yc[1:] - yc[:-1])
        self.dyc = yc[1:] - yc[:-1]
        self.r_c2 = np.asarray(sc.radius(yc), dtype=float) ** 2
        self.r_f2 = np.asarray(sc.radius(yf), dtype=float) ** 2
        self.f_c = np.asarray(sc.body_force(yc), dtype=float) if sc.has_body_force else None
        # the solved pressure (centrifugal, the incline's): a third unknown per cell (set_pressure)
        self.free_surface = has_free_surface(sc)
        self.solved_pressure = not sc.pressure_is_known
        self.centrifugal = self.solved_pressure and not self.free_surface   # the FiPy engine's
        self.nv = 3 if self.solved_pressure else 2
        if self.solved_pressure:
            y_ref, self.p_ref = sc.pressure_reference
            self.p_top_reference = bool(y_ref >= sc.h)
            self.set_pressure(model_states.start_pressure(self))
        else:
            # scene fields, computed once
            self.p_c = np.asarray(sc.pressure(yc), dtype=float)
            self.p_f = np.asarray(sc.pressure(yf), dtype=float)
            self.p_h = float(self.p_f[-1])
            # the wall formulas (11)-(12) take the scene's pressure at the wall itself
            self.p_wall = float(sc.pressure(self.top.position))
            # the fixed wall's Richman conditions (a fast flow reaching it): its pressure
            self.p_wall0 = float(sc.pressure(self.wall0.position))
            self.phisw_n = np.log(np.asarray(sc.switch_temperature(self.yn), dtype=float))
            self.phisw_0 = float(np.log(sc.switch_temperature(float(yf[0]))))
            # slope of ln T_switch per segment (zero in the annular scene)
            self.sigma_n = np.diff(self.phisw_n) / self.dyn
        # the second-order one-sided derivative at y = 0 from (0, y_0, y_1)
        self.beta = one_sided_weights(float(yf[0]), yc[0], yc[1]) if self.n > 1 else (0.0, 0.0, 0.0)
        self.d_lo = np.concatenate(([yc[0] - yf[0]], self.dyc))  # node distance, faces 0 .. n-1
        # second-order one-sided derivative at y = h from (h, y_{n-1}, y_{n-2})
        self.alpha = one_sided_weights(sc.h, yc[-1], yc[-2])
        # the fixed wall: its velocity and d(ln T)/dy where the bed reaches it
        self.u_0 = self.wall0.velocity
        # the model variants: the kinetic bed (conductivity (5) and sink (6) at the local state),
        # the curvilinear shear rate gamma = u' + u/r and divergence (1/r)(rQ)' of the fast flow
        self.kinetic = self.opt.bed_energy == "kinetic"
        self.curvilinear = self.opt.shear_rate == "curvilinear" and sc.curvature(sc.h) != 0
        self.kappa_c = np.asarray(sc.curvature(yc), dtype=float)
        self.kappa_f = np.asarray(sc.curvature(yf), dtype=float)
        # the decay length of T that the bed continues to the fixed wall: lambda of (15), or
        # 1/(2 rho) of the kinetic bed with rho = w'/w at y = 0
        if self.kinetic:
            rho0 = (float(sc.bed.log_slope(0.0)) if sc.bed.closed_form
                    else 1.0 / float(closures.kinetic_bed_decay_length(mat)))
            lam0 = 0.5 / rho0
        else:
            lam0 = self.lam
        self.slope0 = self.wall0.log_temperature_slope(lam0, self.bottom)
        self.nu_E = mat.nu_E
        # the balances as lists of terms, and the constraints their boundary terms state
        split = split_terms(default_terms(sc, self.slope0, self.drive, self.S_drive) + extra)
        self.momentum, self.energy = split["momentum"], split["energy"]
        self.u_bottom = self.grad_bottom = None
        for t in self.momentum + self.energy:
            kind = t.constraint
            if kind is not None and kind[1] == "bottom":
                if kind[0] == "value" and t.balance == "momentum":
                    self.u_bottom = kind[2]
                elif kind[0] == "gradient" and t.balance == "energy":
                    self.grad_bottom = kind[2]
        self.numpy_ready = all(t.has_numpy for t in self.momentum + self.energy)
        self.counters = dict(residual_calls=0, fast_cells=0, cells=0)
        # the time-dependent frame (solvers.transient.frames): kappa_b held, and the fixed
        # wall's displacement
        self.frozen_kappa = None
        self.bottom_shift = 0.0
        self.mesh_bottom = me.bottom
        frames.check_frame(self)

    @property
    def size(self) -> int:
        """Length of the state vector (2 n; 3 n with the solved pressure)."""
        return self.nv * self.n

    def split(self, state):
        """(u, phi) of a state vector."""
        x = np.asarray(state, dtype=float)
        return x[: self.n], x[self.n: 2 * self.n]

    # ------------------------------------------------------------------ the solved pressure
    def set_pressure(self, p_cells, u=None, T=None) -> None:
        """The pressure fields of the state being evaluated (:func:`.solved_pressure.set_pressure`)."""
        solved_pressure.set_pressure(self, p_cells, u, T)

    def pressure_at(self, y) -> float:
        """p at a height y inside the gap: the scene's, or the state's solved pressure."""
        if not self.solved_pressure:
            return float(self.scene.pressure(y))
        return solved_pressure.pressure_at(self, y)

    def switch_temperature_at(self, y) -> float:
        """T at which nu = nu_E under the pressure at y."""
        return float(self.bed.temperature(self.pressure_at(y)))

    def freeze_bed(self, state) -> float | None:
        """Hold kappa_b at its value in ``state`` (``bed_response="frozen"``).

        See :func:`~granflow.solvers.transient.frames.freeze_bed`.
        """
        return frames.freeze_bed(self, state)

    def set_bottom(self, b: float) -> None:
        """Move the fixed wall by b (the dilatant frame).

        See :func:`~granflow.solvers.transient.frames.set_bottom`.
        """
        frames.set_bottom(self, b)

    def require_numpy(self) -> None:
        """Raise a ValueError if a term has no NumPy assembly (the FiPy engine carries it)."""
        missing = [t.name for t in self.momentum + self.energy if not t.has_numpy]
        if missing:
            raise ValueError(f"the term(s) {missing} have no NumPy assembly: solve with "
                             "engine='fipy', which carries them")

    # ------------------------------------------------------------------ states
    def rest_state(self, T_scale: float = 0.5) -> np.ndarray:
        """Grains at rest, T a bed profile just below the switch temperature (:func:`.states.rest_state`)."""
        return model_states.rest_state(self, T_scale)

    def start_state(self) -> np.ndarray:
        """The start without a warm state: at rest, or the incline's core (:func:`.states.start_state`)."""
        return model_states.start_state(self)

    def state_from_profiles(self, y, u, T, p=None, log_T=None) -> np.ndarray:
        """Profiles interpolated onto the cell centres (:func:`.states.state_from_profiles`)."""
        return model_states.state_from_profiles(self, y, u, T, p, log_T)

    # ------------------------------------------------------------------ core
    def evaluate(self, state, full: bool = False) -> Evaluation:
        """All discrete quantities at a state (fluxes, sources, residual, interface...).

        The NumPy assembly of the terms: momentum terms, the switch at nu_E
        (:func:`.interface.locate_switch`), energy terms. With ``full`` the
        magnitudes of the terms of each balance (``scale_u``, ``scale_E``) are included.
        """
        if self.solved_pressure:
            x = np.asarray(state, dtype=float)
            self.set_pressure(x[2 * self.n:], x[: self.n], np.exp(x[self.n: 2 * self.n]))
        a = NumpyAssembly(self, state, full)
        self.counters["residual_calls"] += 1
        for t in self.momentum:
            t.numpy(a)
        w = a.wall
        a.switch = sw = locate_switch(self, a.phi, w.phi_h, a.F, w)
        for t in self.energy:
            t.numpy(a)
        n = self.n
        self.counters["fast_cells"] += int(np.count_nonzero(sw.fast_frac > 0))
        self.counters["cells"] += n
        F, Q = a.F, a.Q
        R_u = (F[1:] - F[:-1]) / (self.r_c2 * self.dx) + a.src_u
        R_E = -(Q[1:] - Q[:-1]) / self.dx + a.src_E
        zeros = np.zeros(n)
        ev = Evaluation(R_u=R_u, R_E=R_E, F=F, Q=Q, S=w.S, u_h=w.u_h, u_B=w.u_B, T_h=w.T_h,
                        phi_h=w.phi_h, nu_h=w.nu_h, Q_B=w.Q_B, L_h=w.L_h,
                        crossings=sw.crossings, kappa=sw.kappa, kappa_wall=sw.kappa_wall,
                        fast_frac=sw.fast_frac, T=a.T, P=zeros if a.P is None else a.P,
                        G=zeros if a.G is None else a.G, sink=zeros if a.sink is None else a.sink,
                        phi0=float(a.phi_f[0]))
        if self.solved_pressure:
            ev.R_p = solved_pressure.pressure_residual(self)
            if full:
                ev.scale_p = solved_pressure.pressure_scale(self)
        b = a.bottom_wall
        if b is not None:          # Richman's conditions at the fixed wall, by their weight
            ev.u0 = (1.0 - b.weight) * self.u_0 + b.weight * b.u
            ev.phi0 = (1.0 - b.weight) * a.phi_f[0] + b.weight * b.phi
            ev.u_B0 = b.u_B
            ev.bottom = b.weight
            ev.y_bottom = bottom_interface(self, b.weight) if b.weight < 1.0 else 0.0
        else:
            ev.u0 = self.u_0
        if full:
            ev.scale_u = (np.abs(F[1:]) + np.abs(F[:-1])) / (self.r_c2 * self.dx) + a.mag_u
            ev.scale_E = (np.abs(Q[1:]) + np.abs(Q[:-1])) / self.dx + a.mag_E
        return ev

    # ------------------------------------------------------------------ public API
    def residual(self, state) -> np.ndarray:
        """Steady residual [R_u, R_E] of the discrete equations (per unit volume).

        ``d(state)/dt = residual(state) / mass(state)`` in physical time.
        """
        return self.evaluate(state).residual

    def mass(self, state) -> np.ndarray:
        """Diagonal of the physical mass matrix: rho nu for u, (3/2) rho nu T for phi = ln T.

        These are the masses of the isochoric frame; the dilatant frame's
        are in :mod:`~granflow.solvers.transient.frames`
        (:func:`~granflow.solvers.transient.frames.linearised`,
        :class:`~granflow.solvers.transient.frames.DilatantStepper`).
        """
        u, phi = self.split(state)
        T = np.exp(phi)
        if self.solved_pressure:
            self.set_pressure(np.asarray(state, dtype=float)[2 * self.n:], u, T)
        nu, _ = closures.nu_from_pressure(self.p_c, T, self.mat)
        if self.solved_pressure:          # the pressure rows are algebraic: no mass
            return np.concatenate((nu, 1.5 * nu * T, np.zeros(self.n)))
        return np.concatenate((nu, 1.5 * nu * T))

    def residual_scale(self, state, ev: Evaluation | None = None) -> np.ndarray:
        """Magnitude of the terms of each cell balance (the unit of the relative residual)."""
        ev = self.evaluate(state, full=True) if ev is None or ev.scale_u is None else ev
        su, sE = ev.scale_u, ev.scale_E
        su = su + 1e-14 * np.max(su) + _TINY
        sE = sE + 1e-200 * np.max(sE) + _TINY
        if self.solved_pressure:
            return np.concatenate((su, sE, ev.scale_p))
        return np.concatenate((su, sE))

    def relative_residual(self, state) -> np.ndarray:
        """Residual of each cell balance divided by the magnitude of its terms."""
        ev = self.evaluate(state, full=True)
        return ev.residual / self.residual_scale(state, ev)

    def time_mass(self, state, ev: Evaluation | None = None) -> np.ndarray:
        """Mass used by the time stepper: physical (mode "physical") or pseudo."""
        if self.mode == "physical":
            return self.mass(state)
        return self.pseudo_mass(state, ev)

    def pseudo_mass(self, state, ev: Evaluation | None = None) -> np.ndarray:
        """Local-time-step mass: each balance divided by its scale, u measured in V."""
        sc = self.residual_scale(state, ev)
        vs = np.concatenate((np.full(self.n, max(self.V, 1e-6)), np.ones(self.n)))
        if self.solved_pressure:          # the pressure rows are algebraic: no mass
            return np.concatenate((sc[: 2 * self.n] / vs, np.zeros(self.n)))
        return sc / vs

    def interface_height(self, state) -> float:
        """y_E of the crossing nearest the moving wall (h when the wall is in the bed)."""
        return self.evaluate(state).interface_height(self.h)

    def profiles(self, state, ev: Evaluation | None = None) -> dict:
        """Profiles on [0, h] (the two walls and the cell centres) and the scalars
        (:func:`.profiles.profiles`)."""
        return model_profiles.profiles(self, state, ev)

    def interface_flux(self, state) -> dict:
        """Energy flux at the interface nearest the moving wall, both sides, and (13)/(25)
        (:func:`.profiles.interface_flux`)."""
        return model_profiles.interface_flux(self, state)

    # ------------------------------------------------------------------ time stepping
    def run(self, t_end: float, state0, dt0: float = 1e-3, **kw):
        """Physical-time evolution from ``state0`` to ``t_end`` (implicit, adaptive, bounded).

        See :func:`granflow.solvers.transient.stepping.integrate` for the keywords
        (rtol, max_steps, dt_max, t_eval, callback). Returns ``(times, states, info)``.
        """
        from .stepping import integrate
        return integrate(self, t_end, state0, dt0=dt0, **kw)
