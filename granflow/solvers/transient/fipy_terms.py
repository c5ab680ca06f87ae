"""The FiPy assembly of the finite-volume balances: FiPy variables, equations and values.

A :class:`FipyAssembly` holds the FiPy ``CellVariable`` objects u and phi on
the model's ``Grid1D`` and the two balances as FiPy equations, each the sum
of its terms' FiPy forms (:meth:`.terms.Term.fipy`)::

    momentum:  DiffusionTerm(r_f^2 eta_f, u) + (wall flux).divergence + ImplicitSourceTerm(..., u) + r^2 f
    energy:    DiffusionTerm(A_f, phi) + CentralDifferenceConvectionTerm(..., phi) - (its lagged part)
               + (wall supply).divergence + sources + ImplicitSourceTerm(..., phi)

with ``u.constrain`` and ``phi.faceGrad.constrain`` at the fixed wall. Its
geometry comes from the FiPy mesh (cell centres, face centres, cell volumes,
the face-cell connectivity); face values and face gradients of phi are
FiPy's (``phi.faceValue``, ``phi.faceGrad``) on the interior faces, and at
the walls the constrained gradient (y = 0) or the linear extrapolation of
the two top cells (y = h). :meth:`refresh` recomputes every coefficient from
the current values of u and phi; :meth:`residuals` returns FiPy's
``justResidualVector`` of each balance; :meth:`evaluation` packs the state's
fluxes, sources and residuals as an :class:`~.evaluation.Evaluation` like the
NumPy assembly's, so both engines report through the same code.

FiPy is configured by the environment as FiPy itself reads it
(``FIPY_SOLVERS``); granflow sets nothing there and picks the LU solver of
whichever suite FiPy loaded (:func:`linear_solver`).
"""

from __future__ import annotations

import copy
import functools
import operator

import numpy as np

from ...physics import closures
from .discrete import one_sided_weights
from .evaluation import Evaluation
from .interface import locate_switch

__all__ = ["FipyAssembly", "fipy_residuals", "linear_solver", "solver_suite"]


#: Model options the FiPy terms carry, by option name (the NumPy engine carries every variant).
FIPY_OPTIONS = {"shear_rate": ("planar",), "pressure": ("uniform",), "bed_energy": ("paper",)}


def refuse_variants(options) -> None:
    """Raise a ValueError naming an option of the model that the FiPy terms do not carry."""
    for name, allowed in FIPY_OPTIONS.items():
        value = getattr(options, name)
        if value not in allowed:
            raise ValueError(f"engine='fipy' does not carry the option {name} = {value!r} (it "
                             f"carries {', '.join(map(repr, allowed))}); solve with "
                             "engine='numpy', which carries every variant")


def solver_suite() -> str:
    """The solver suite FiPy loaded (``fipy.solvers.solver_suite``)."""
    import fipy.solvers
    return str(fipy.solvers.solver_suite)


def linear_solver(iterations: int = 2):
    """A direct (LU) solver of the loaded suite, or its default solver if it has none.

    Its tolerance is 0, so every sweep solves (``iterations`` LU solves, the
    later ones refining): FiPy's default criterion would skip a solve whose
    residual is small next to the right-hand side, and the deep bed, whose
    equations are many decades smaller than the fast flow's, would never move.
    """
    import fipy.solvers
    cls = getattr(fipy.solvers, "LinearLUSolver", None) or fipy.solvers.DefaultAsymmetricSolver
    return cls(tolerance=0.0, iterations=iterations)


class FipyAssembly:
    """The balances of a :class:`~.model.TransientModel` as FiPy equations on its mesh.

    Parameters
    ----------
    model : TransientModel
        The model; its terms are copied (each assembly owns its FiPy coefficients).

    Attributes
    ----------
    u, phi : fipy.CellVariable
        The unknowns (with old values, for time stepping).
    eq_u, eq_E : FiPy term
        The steady balances (sums of the terms' FiPy forms).
    momentum, energy : tuple of Term
        The assembly's copies of the model's terms.
    """

    def __init__(self, model):
        refuse_variants(model.scene.options)
        from fipy import CellVariable
        self.model = model
        sc = model.scene
        self.scene, self.mat, self.opt = sc, sc.material, sc.options
        self.top, self.bed = sc.top, sc.interface
        self.lam, self.nu_E, self.h = model.lam, model.nu_E, sc.h
        mesh = self.mesh = model.mesh.fipy_mesh
        n = self.n = int(mesh.numberOfCells)
        # geometry, from the FiPy mesh
        self.yc = np.asarray(mesh.cellCenters.value[0], dtype=float).copy()
        self.yf = np.asarray(mesh.faceCenters.value[0], dtype=float).copy()
        self.vol = np.asarray(mesh.cellVolumes, dtype=float).copy()
        ids = mesh.faceCellIDs
        self.interior = ~np.ma.getmaskarray(ids[1])
        self.lower_cell = np.asarray(ids[0].filled(0) if np.ma.isMaskedArray(ids[0]) else ids[0], int)
        self.upper_cell = np.where(self.interior, np.ma.filled(ids[1], 0), self.lower_cell).astype(int)
        self.cell_faces = np.asarray(mesh.cellFaceIDs, dtype=int)            # (2, n)
        self.d_face = np.where(self.interior, self.yc[self.upper_cell] - self.yc[self.lower_cell],
                               np.abs(self.yf - self.yc[self.lower_cell]))
        self.cell_halves = np.abs(self.yf[self.cell_faces] - self.yc[None, :])
        self.top_face = int(np.nonzero(np.asarray(mesh.facesRight))[0][0])
        self.normals = np.asarray(mesh.faceNormals, dtype=float)
        # scene fields at FiPy's centres and faces
        self.p_c = np.asarray(sc.pressure(self.yc), dtype=float)
        self.p_f = np.asarray(sc.pressure(self.yf), dtype=float)
        self.p_h = float(self.p_f[self.top_face])
        self.p_wall = float(sc.pressure(self.top.position))
        self.p_var = CellVariable(mesh=mesh, value=self.p_c)
        self.r_c2 = np.asarray(sc.radius(self.yc), dtype=float) ** 2
        self.r_f2 = np.asarray(sc.radius(self.yf), dtype=float) ** 2
        self.r_h2 = float(self.r_f2[self.top_face])
        self.w_u, self.w_E = self.r_c2, np.ones(n)                 # cell weights of the balances
        self.alpha = one_sided_weights(self.h, self.yc[-1], self.yc[-2])
        self.dphi_h_dphi = 1.0 + (self.h - self.yc[-1]) / (self.yc[-1] - self.yc[-2])
        # the switch's geometry (same names as the model's, see .interface)
        self.yn = np.append(self.yc, self.h)
        self.dyn = np.diff(self.yn)
        self.phisw_n = np.log(np.asarray(sc.switch_temperature(self.yn), dtype=float))
        self.sigma_n = np.diff(self.phisw_n) / self.dyn
        self.phisw_0, self.p_wall0, self.beta = model.phisw_0, model.p_wall0, model.beta
        self.kinetic, self.curvilinear = model.kinetic, model.curvilinear
        self.kappa_c, self.kappa_f = model.kappa_c, model.kappa_f
        self.half_lo, self.half_hi = self.cell_halves
        self.dx = self.vol
        # the unknowns and the equations
        self.u = CellVariable(mesh=mesh, value=0.0, hasOld=True, name="u")
        self.phi = CellVariable(mesh=mesh, value=0.0, hasOld=True, name="ln T")
        self.momentum = tuple(copy.copy(t) for t in model.momentum)
        self.energy = tuple(copy.copy(t) for t in model.energy)
        self.u_bottom = self.grad_bottom = None
        for t in self.momentum + self.energy:
            if t.constraint is not None and t.constraint[1] == "bottom":
                if t.constraint[0] == "value" and t.balance == "momentum":
                    self.u_bottom = t.constraint[2]
                elif t.constraint[0] == "gradient" and t.balance == "energy":
                    self.grad_bottom = t.constraint[2]
        self.eq_u = self._equation(self.momentum)
        self.eq_E = self._equation(self.energy)
        self.wall = self.switch = None
        self.F = self.Q = None
        self.P = self.G = self.sink = None
        self._fast = None

    def _equation(self, terms):
        """The sum of the terms' FiPy forms.

        A term returns a FiPy term, a cell variable (a source) or a tuple of
        them. The sources are summed into one variable and the
        ``ImplicitSourceTerm`` parts into one per variable before they are
        added to the other terms: the same equation, with fewer matrices for
        FiPy to build at every sweep.
        """
        from fipy import ImplicitSourceTerm
        from fipy.terms.term import Term as FipyTerm
        parts = []
        for t in terms:
            p = t.fipy(self)
            if p is not None:
                parts.extend(p if isinstance(p, tuple) else (p,))
        implicit, sources, others = {}, [], []
        for p in parts:
            if type(p) is ImplicitSourceTerm:
                implicit.setdefault(p.var, []).append(p.coeff)
            elif isinstance(p, FipyTerm):
                others.append(p)
            else:
                sources.append(p)
        others += [ImplicitSourceTerm(coeff=functools.reduce(operator.add, c), var=v)
                   for v, c in implicit.items()]
        eq = functools.reduce(operator.add, others)
        return eq + functools.reduce(operator.add, sources) if sources else eq

    # ------------------------------------------------------------------ helpers for the terms
    def pressure_at(self, y) -> float:
        """The scene's pressure at y (the FiPy terms take a known pressure)."""
        return float(self.scene.pressure(y))

    def on_top_face(self, value: float) -> np.ndarray:
        """A rank-1 face field that is ``value`` (along the outward normal) on the wall face only."""
        out = np.zeros((1, self.n + 1))
        out[0, self.top_face] = value * self.normals[0, self.top_face]
        return out

    def face_neighbours(self, cells, faces):
        """Values below and above each face: the two cells, or a cell and the wall's face value."""
        below = np.where(self.interior, cells[self.lower_cell], faces)
        above = np.where(self.interior, cells[self.upper_cell], faces)
        below[0], above[0] = faces[0], cells[0]
        below[self.top_face], above[self.top_face] = cells[-1], faces[self.top_face]
        return below, above

    def fast_cells(self):
        """Fast cells, their stress, shear rate s/eta, volume fraction and nu^2 g0 (FiPy state)."""
        if self._fast is None:
            mat = self.mat
            idx = np.nonzero(self.switch.fast_frac > 0)[0]
            T = np.exp(self.phi.value[idx])
            p = self.p_c[idx]
            s = self.F[self.cell_faces].mean(axis=0)[idx] / self.r_c2[idx]
            du = s / closures.viscosity(p, T, mat)
            nu, _ = closures.nu_from_pressure(p, T, mat)
            self._fast = (idx, s, du, nu, closures.nu2g0_from_pressure(p, T, mat))
        return self._fast

    # ------------------------------------------------------------------ state and refresh
    def set_state(self, state) -> None:
        """Set u and phi from a state vector [u..., ln T...]."""
        x = np.asarray(state, dtype=float)
        self.u.setValue(x[: self.n])
        self.phi.setValue(x[self.n:])

    def state(self) -> np.ndarray:
        return np.concatenate((np.asarray(self.u.value, float), np.asarray(self.phi.value, float)))

    def _faces(self) -> None:
        """Face values of phi: FiPy's interpolation inside, the wall rules on the two walls."""
        phi = np.asarray(self.phi.value, dtype=float)
        pf = np.array(self.phi.faceValue.value, dtype=float)
        grad = np.asarray(self.phi.faceGrad.value, dtype=float)[0]
        if self.grad_bottom is not None:
            pf[0] = phi[0] + (self.yf[0] - self.yc[0]) * self.grad_bottom
        below = self.top_face - 1                    # the last interior face
        pf[self.top_face] = phi[-1] + (self.h - self.yc[-1]) * grad[below]
        self.phi_face = pf

    def refresh_momentum(self) -> None:
        """Coefficients of the momentum terms at the current phi (and lagged u)."""
        self._faces()
        for t in self.momentum:
            t.refresh(self)

    def _face_fluxes(self, terms) -> np.ndarray:
        """The sum of the face fluxes of the terms that have one, at the current FiPy state."""
        out = np.zeros(self.n + 1)
        for t in terms:
            flux = getattr(t, "fipy_flux", None)
            if flux is not None:
                out += flux(self)
        return out

    def momentum_fluxes(self) -> np.ndarray:
        """Face fluxes r^2 s at the current u (and the wall state, ``self.wall``)."""
        self.F = self._face_fluxes(self.momentum)
        return self.F

    def refresh_energy(self) -> None:
        """The switch and the coefficients of the energy terms at the current u and phi."""
        self._faces()
        self.momentum_fluxes()
        self.switch = locate_switch(self, np.asarray(self.phi.value, float),
                                    float(self.phi_face[self.top_face]), self.F, self.wall)
        self._fast = None
        for t in self.energy:
            t.refresh(self)

    def refresh(self) -> None:
        """Every coefficient at the current state."""
        self.refresh_momentum()
        self.refresh_energy()

    def energy_fluxes(self) -> np.ndarray:
        """Face fluxes Q of the energy terms at the current state."""
        self.Q = self._face_fluxes(self.energy)
        return self.Q

    # ------------------------------------------------------------------ results
    def residuals(self):
        """FiPy's residual vectors of the two steady balances (cell-integrated, weighted)."""
        ru = np.asarray(self.eq_u.justResidualVector(var=self.u), dtype=float)
        rE = np.asarray(self.eq_E.justResidualVector(var=self.phi), dtype=float)
        return ru, rE

    def evaluation(self, full: bool = True) -> Evaluation:
        """The current state's fluxes, sources and residuals per unit volume (refreshes first)."""
        self.refresh()
        Q = self.energy_fluxes()
        ru, rE = self.residuals()
        F, w, sw, n = self.F, self.wall, self.switch, self.n
        zeros = np.zeros(n)
        P = zeros if self.P is None else self.P
        G = zeros if self.G is None else self.G
        sink = zeros if self.sink is None else self.sink
        ev = Evaluation(R_u=ru / (self.w_u * self.vol), R_E=rE / (self.w_E * self.vol), F=F, Q=Q,
                        S=w.S, u_h=w.u_h, u_B=w.u_B, T_h=w.T_h, phi_h=w.phi_h, nu_h=w.nu_h,
                        Q_B=w.Q_B, L_h=w.L_h, crossings=sw.crossings, kappa=sw.kappa,
                        kappa_wall=sw.kappa_wall, fast_frac=sw.fast_frac,
                        T=np.exp(np.asarray(self.phi.value, float)), P=P, G=G, sink=sink,
                        T0=float(np.exp(self.phi_face[0])))
        if full:
            lo, hi = self.cell_faces
            ev.scale_u = (np.abs(F[lo]) + np.abs(F[hi])) / (self.r_c2 * self.vol)
            force = self.model.f_c
            if force is not None:
                ev.scale_u = ev.scale_u + np.abs(force)
            ev.scale_E = ((np.abs(Q[lo]) + np.abs(Q[hi])) / self.vol
                          + sw.fast_frac * (P + G) + sink)
        return ev


def fipy_residuals(model, state):
    """FiPy's residual vectors of the momentum and energy balances at a state.

    Returns
    -------
    res_u, res_E : ndarray
        ``justResidualVector`` of the FiPy equations: the cell-integrated
        balances, the momentum one times r^2 (the model's residual times
        r^2 dx and dx).
    """
    f = FipyAssembly(model)
    f.set_state(state)
    f.refresh()
    return f.residuals()
