"""The FiPy assembly of the finite-volume balances: FiPy variables, equations and values.

A :class:`FipyAssembly` holds the FiPy ``CellVariable`` objects u, phi = ln T
(and p with the centrifugal pressure) on the model's ``Grid1D`` and each
balance as the FiPy terms of its terms (:meth:`.terms.Term.fipy`)::

    momentum:  DiffusionTerm(r_f^2 eta_f, u) + the walls' fluxes + sources + derivatives in phi (and p)
    energy:    DiffusionTerm(A_f, phi) + the walls' fluxes + sources + derivatives in phi, u (and p)
    pressure:  the rows dp/dy = -nu u^2/r as an upwinded convection of p (:mod:`.fipy_pressure`)

with ``u.constrain`` and ``phi.faceGrad.constrain`` at the fixed wall. The
derivatives that the terms' own FiPy forms do not carry are FiPy terms too
(:mod:`.fipy_linear`), so a sweep of all balances together is a Newton step.
:meth:`refresh` recomputes every coefficient from the current values (the
terms' :meth:`~.terms.Term.refresh`, between the balances the switch at nu_E
of :mod:`.interface`); :meth:`residuals` is each balance's residual from the
terms' face fluxes and sources (:meth:`.fipy_shim.Terms.residual`), and
:meth:`fipy_residuals` FiPy's own ``justResidualVector`` of the same
equations, the cross-check; :meth:`evaluation` packs the state's fluxes,
sources and residuals as an :class:`~.evaluation.Evaluation` like the NumPy
assembly's, so both engines report through the same code.

Geometry, face values and face gradients come from the FiPy mesh (its cell
and face centres, volumes and connectivity; ``tests/test_fipy_shim.py``
checks the face values and gradients against FiPy's ``faceValue`` and
``faceGrad``). FiPy is configured by the environment as FiPy itself reads
it (``FIPY_SOLVERS``); granflow sets nothing there and picks the LU solver
of whichever suite FiPy loaded (:func:`linear_solver`).
"""

from __future__ import annotations

import copy

import numpy as np

from ...physics import closures
from . import solved_pressure
from .discrete import one_sided_weights
from .evaluation import Evaluation
from .fipy_interface import add_interface_derivatives
from .fipy_linear import FaceJacobian, Linearisation, divergence_band, partials
from .fipy_shim import set_value
from .fipy_system import System
from .interface import bottom_interface, locate_switch

__all__ = ["FipyAssembly", "fipy_residuals", "linear_solver", "solver_suite", "refuse_scene"]

#: The balances of the FiPy assembly, in the order of its variables.
BALANCES = ("momentum", "energy", "pressure")


def refuse_scene(model) -> None:
    """Raise a ValueError for a model the FiPy assembly cannot carry: unknowns it does not know,
    or a term without a FiPy form (each named)."""
    expected = 3 if model.centrifugal else 2
    if model.nv != expected:
        raise ValueError(f"engine='fipy' does not carry the unknowns of the scene "
                         f"{type(model.scene).__name__} ({model.nv} per cell); solve with "
                         "engine='numpy'")
    missing = [t.name for t in model.momentum + model.energy if not t.has_fipy]
    if missing:
        raise ValueError(f"the term(s) {missing} have no FiPy form: engine='fipy' does not carry "
                         "them; solve with engine='numpy'")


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
    u, phi, p : fipy.CellVariable
        The unknowns (with old values, for time stepping); p only with the
        centrifugal pressure (``p_var`` is the pressure either way).
    variables : list of fipy.CellVariable
        The unknowns in the order of the balances.
    momentum, energy, pressure : tuple of Term
        The assembly's copies of the model's terms (the pressure rows are the assembly's).
    system : :class:`~.fipy_system.System`
        The balances' FiPy terms, built and solved once per sweep.
    """

    def __init__(self, model):
        refuse_scene(model)
        from fipy import CellVariable
        self.model = model
        sc = model.scene
        self.scene, self.mat, self.opt = sc, sc.material, sc.options
        self.top, self.bed, self.wall0 = sc.top, sc.interface, sc.bottom
        self.lam, self.nu_E, self.h = model.lam, model.nu_E, sc.h
        mesh = self.mesh = model.mesh.fipy_mesh
        n = self.n = int(mesh.numberOfCells)
        # geometry, from the FiPy mesh
        self.yc = np.asarray(mesh.cellCenters.value[0], dtype=float).copy()
        self.yf = np.asarray(mesh.faceCenters.value[0], dtype=float).copy()
        self.vol = np.asarray(mesh.cellVolumes, dtype=float).copy()
        ids = mesh.faceCellIDs
        interior = ~np.ma.getmaskarray(ids[1])
        if not (np.all(interior[1:n]) and not interior[0] and not interior[n]
                and np.all(np.asarray(ids[0])[1:n] == np.arange(n - 1))):
            raise ValueError("the FiPy assembly needs a Grid1D with its faces in order")
        self.interior = interior
        self.cell_faces = np.asarray(mesh.cellFaceIDs, dtype=int)            # (2, n)
        self.top_face = n
        self.dx = self.vol
        yc, yf = self.yc, self.yf
        self.dyc = yc[1:] - yc[:-1]
        self.w_face = (yf[1:-1] - yc[:-1]) / self.dyc
        self.d_lo = np.concatenate(([yc[0] - yf[0]], self.dyc))
        self.half_lo, self.half_hi = yc - yf[:-1], yf[1:] - yc
        self.yn = np.append(yc, self.h)
        self.dyn = np.diff(self.yn)
        self.alpha = one_sided_weights(self.h, yc[-1], yc[-2])
        self.beta = model.beta
        self.dphi_h_dphi = 1.0 + (self.h - yc[-1]) / (yc[-1] - yc[-2])
        # scene fields at FiPy's centres and faces
        self.r_c2 = np.asarray(sc.radius(yc), dtype=float) ** 2
        self.r_f2 = np.asarray(sc.radius(yf), dtype=float) ** 2
        self.r_h2 = float(self.r_f2[-1])
        self.w_u, self.w_E = self.r_c2, np.ones(n)                 # cell weights of the balances
        self.kinetic, self.curvilinear = model.kinetic, model.curvilinear
        self.centrifugal = model.centrifugal
        self.kappa_c, self.kappa_f = model.kappa_c, model.kappa_f
        if not self.centrifugal:
            self.p_c = np.asarray(sc.pressure(yc), dtype=float)
            self.p_f = np.asarray(sc.pressure(yf), dtype=float)
            self.p_h = float(self.p_f[-1])
            self.p_wall = float(sc.pressure(self.top.position))
            self.p_wall0 = model.p_wall0
            self.phisw_n = np.log(np.asarray(sc.switch_temperature(self.yn), dtype=float))
            self.phisw_0 = model.phisw_0
            self.sigma_n = np.diff(self.phisw_n) / self.dyn
        # the unknowns
        self.u = CellVariable(mesh=mesh, value=0.0, hasOld=True, name="u")
        self.phi = CellVariable(mesh=mesh, value=0.0, hasOld=True, name="ln T")
        self.variables = [self.u, self.phi]
        if self.centrifugal:
            self.p_ref, self.p_top_reference = model.p_ref, model.p_top_reference
            self.p = self.p_var = CellVariable(mesh=mesh, value=1.0, hasOld=True, name="p")
            self.variables.append(self.p)
            self.set_pressure(np.ones(n))
        else:
            self.p = None
            self.p_var = CellVariable(mesh=mesh, value=self.p_c)
        self.u_bottom = model.u_bottom
        self.grad_bottom = model.grad_bottom
        # the terms, their FiPy forms and the derivatives they leave, per balance
        from .fipy_pressure import CentrifugalPressure
        self.momentum = tuple(copy.copy(t) for t in model.momentum)
        self.energy = tuple(copy.copy(t) for t in model.energy)
        self.pressure = (CentrifugalPressure(),) if self.centrifugal else ()
        self.terms = dict(momentum=self.momentum, energy=self.energy, pressure=self.pressure)
        nb = len(self.variables)
        self.keys = ("u", "phi", "p")[:nb]
        self.linear = {}
        forms, newton = [], []
        for balance in BALANCES[:nb]:
            parts, lins = [], []
            for t in self.terms[balance]:
                p = t.fipy(self)
                if p is not None:
                    parts.extend(p if isinstance(p, tuple) else (p,))
            for key, var in zip(self.keys, self.variables):
                lin = self.linear[(balance, key)] = Linearisation(self, var)
                lins.extend(lin.terms)
            forms.append(parts)
            newton.append(lins)
        self.forms, self.newton_forms = forms, newton
        self.system = System(mesh, self.variables, forms, newton)
        self.wall = self.switch = self.bottom_wall = None
        self.F = self.Q = None
        self.P = self.G = self.sink = None
        self._fast = None
        self._equations = None
        self._J_face = None
        #: the energy balance's derivatives through the switch (:mod:`.fipy_interface`)
        self.interface_derivatives = True
        #: whether the terms' refresh states their derivatives (False: values only)
        self.linearise = True

    # ------------------------------------------------------------------ helpers for the terms
    def set(self, var, value) -> None:
        """Set a FiPy coefficient's value (:func:`.fipy_shim.set_value`)."""
        set_value(var, value)

    def set_pressure(self, p_cells) -> None:
        """The pressure fields of the state (centrifugal pressure), as the model's."""
        solved_pressure.set_pressure(self, p_cells)

    def pressure_at(self, y) -> float:
        """The pressure at y: the scene's, or the state's centrifugal pressure."""
        if not self.centrifugal:
            return float(self.scene.pressure(y))
        return solved_pressure.pressure_at(self, y)

    def on_top_face(self, value: float) -> np.ndarray:
        """A rank-1 face field that is ``value`` (along the outward normal) on the wall face only."""
        out = np.zeros((1, self.n + 1))
        out[0, self.top_face] = value
        return out

    def face_neighbours(self, cells, faces):
        """Values below and above each face: the two cells, or a cell and the wall's face value."""
        below = np.empty(self.n + 1)
        above = np.empty(self.n + 1)
        below[1:-1], above[1:-1] = cells[:-1], cells[1:]
        below[0], above[0] = faces[0], cells[0]
        below[-1], above[-1] = cells[-1], faces[-1]
        return below, above

    def fast_cells(self):
        """Fast cells, their stress, shear rate s/eta, volume fraction and nu^2 g0 (FiPy state)."""
        if self._fast is None:
            mat = self.mat
            idx = np.nonzero(self.switch.fast_frac > 0)[0]
            T = np.exp(self.x_phi[idx])
            p = self.p_c[idx]
            s = 0.5 * (self.F[idx] + self.F[idx + 1]) / self.r_c2[idx]
            du = s / closures.viscosity(p, T, mat)
            nu, _ = closures.nu_from_pressure(p, T, mat)
            self._fast = (idx, s, du, nu, closures.nu2g0_from_pressure(p, T, mat))
        return self._fast

    def partials(self, fn, args, steps):
        """:func:`.fipy_linear.partials`, or the value and zero derivatives when not linearising."""
        if not self.linearise:
            return fn(*args), [np.zeros_like(np.asarray(a, dtype=float)) for a in args]
        return partials(fn, args, steps)

    def add_flux_derivatives(self, balance: str, var: str, J: FaceJacobian, sign: float = 1.0,
                             carried: bool = False) -> None:
        """A face flux's derivatives in ``var``: into the balance's Newton part and its flux Jacobian.

        ``sign`` is +1 when the balance's cell integral is G_{i+1} - G_i
        (the momentum flux r^2 s), -1 when it is -(G_{i+1} - G_i) (the
        energy flux Q); ``carried``: the term's own FiPy form carries them
        already (they enter only the Jacobians ``dF`` of F and ``dG`` of
        G = -Q that chained sources use).
        """
        if not self.linearise:
            return
        store = self.dF if balance == "momentum" else self.dG
        store[var].add(J.lo, J.hi, J.far0, J.farn)
        if not carried:
            self.jac[(balance, var)] = self.jac[(balance, var)] + divergence_band(J, sign)

    def add_magnitude(self, balance: str, values, where=None) -> None:
        """Add |a cell source| per unit volume to the magnitude of the balance's terms."""
        mag = self.mag_u if balance == "momentum" else self.mag_E
        if where is None:
            mag += np.abs(values)
        else:
            mag[where] += np.abs(values)

    def add_source_derivatives(self, balance: str, var: str, band) -> None:
        """A cell source's derivatives in ``var`` (a band of cell integrals) into the Newton part."""
        if not self.linearise:
            return
        self.jac[(balance, var)] = self.jac[(balance, var)] + band

    # ------------------------------------------------------------------ state and refresh
    def set_state(self, state) -> None:
        """Set the unknowns from a state vector [u..., ln T...(, p...)]."""
        x = np.asarray(state, dtype=float)
        n = self.n
        for k, v in enumerate(self.variables):
            set_value(v, x[k * n:(k + 1) * n])

    def state(self) -> np.ndarray:
        return np.concatenate([np.asarray(v.value, float) for v in self.variables])

    def _faces(self) -> None:
        """Face values and gradients of phi: linear between centres, the wall rules on the walls."""
        phi = self.x_phi
        pf = np.empty(self.n + 1)
        pf[1:-1] = phi[:-1] + self.w_face * (phi[1:] - phi[:-1])
        pf[0] = phi[0] - self.d_lo[0] * self.grad_bottom if self.grad_bottom is not None else phi[0]
        pf[-1] = phi[-1] + (self.h - self.yc[-1]) * (phi[-1] - phi[-2]) / self.dyc[-1]
        grad = np.zeros(self.n + 1)
        grad[1:-1] = (phi[1:] - phi[:-1]) / self.dyc
        if self.grad_bottom is not None:
            grad[0] = self.grad_bottom
        self.phi_face, self.grad_phi = pf, grad
        if self._J_face is None:           # d(face value)/d(cell values): fixed by the mesh
            J = self._J_face = FaceJacobian(self.n)
            J.lo[1:-1] = 1.0 - self.w_face
            J.hi[1:-1] = self.w_face
            J.hi[0] = 1.0
            c = (self.h - self.yc[-1]) / self.dyc[-1]
            J.lo[-1] = 1.0 + c
            J.farn = -c
        self.J_phi_face = self._J_face

    def refresh(self) -> None:
        """Every coefficient, and the derivatives, at the current state."""
        n = self.n
        self.x_u = np.asarray(self.u.value, dtype=float)
        self.x_phi = np.asarray(self.phi.value, dtype=float)
        names = self.keys
        if self.centrifugal:
            self.x_p = np.asarray(self.p.value, dtype=float)
            self.set_pressure(self.x_p)
        self._faces()
        self.jac = {(b, v): np.zeros((3, n)) for b in BALANCES for v in names}
        self.dF = {v: FaceJacobian(n) for v in names}
        self.dG = {v: FaceJacobian(n) for v in names}
        self.F = np.zeros(n + 1)
        self.Q = np.zeros(n + 1)
        self.mag_u = np.zeros(n)
        self.mag_E = np.zeros(n)
        self.wall = self.bottom_wall = None
        self.P = self.G = self.sink = None
        self._fast = None
        for t in self.momentum:
            t.refresh(self)
        self.switch = locate_switch(self, self.x_phi, float(self.phi_face[-1]), self.F, self.wall)
        if self.interface_derivatives and self.linearise:
            add_interface_derivatives(self)
        self._fast = None
        for t in self.energy:
            t.refresh(self)
        for t in self.pressure:
            t.refresh(self)
        x = dict(zip(names, (self.x_u, self.x_phi, getattr(self, "x_p", None))))
        for (balance, var), lin in self.linear.items():
            lin.set(self.jac[(balance, var)], x[var])

    def energy_rows(self, switch) -> np.ndarray:
        """The energy balance's residual (cell integrals, without the Newton parts) under ``switch``.

        The energy terms are refreshed with that switch and everything they
        set is restored afterwards except their FiPy coefficients, which the
        refresh at the state's own switch sets last (:meth:`refresh`).
        """
        saved = (self.switch, self.Q.copy(), self.jac, self.dG, self.mag_E.copy(), self.P, self.G,
                 self.sink, self._fast)
        self.mag_E = self.mag_E.copy()
        self.switch, self._fast = switch, None
        self.linearise = False
        try:
            for t in self.energy:
                t.refresh(self)
            return self.system.residual(1, newton=False)
        finally:
            self.linearise = True
            (self.switch, self.Q, self.jac, self.dG, self.mag_E, self.P, self.G, self.sink,
             self._fast) = saved

    # ------------------------------------------------------------------ results
    def residuals(self):
        """Each balance's steady residual (cell integrals), from the terms' face fluxes and sources."""
        return tuple(self.system.residual(k) for k in range(len(self.variables)))

    def fipy_equations(self):
        """The steady balances as FiPy's own sums of terms (for ``justResidualVector``).

        The ``ImplicitSourceTerm`` parts in one variable are one term with
        the sum of their coefficients, as :class:`~.fipy_system.System` takes them.
        """
        if self._equations is None:
            import functools
            import operator

            from fipy import ImplicitSourceTerm
            eqs = []
            for parts, newton in zip(self.forms, self.newton_forms):
                parts = list(parts) + list(newton)
                implicit, others = {}, []
                for p in parts:
                    if type(p) is ImplicitSourceTerm:
                        implicit.setdefault(id(p.var), (p.var, []))[1].append(p.coeff)
                    else:
                        others.append(p)
                others += [ImplicitSourceTerm(coeff=functools.reduce(operator.add, c), var=v)
                           for v, c in implicit.values()]
                terms = [p for p in others if not _is_source(p)]
                sources = [p for p in others if _is_source(p)]
                eq = functools.reduce(operator.add, terms)
                eqs.append(eq + functools.reduce(operator.add, sources) if sources else eq)
            self._equations = eqs
        return self._equations

    def fipy_residuals(self):
        """FiPy's ``justResidualVector`` of each steady balance (the cross-check of :meth:`residuals`)."""
        return tuple(np.asarray(eq.justResidualVector(var=v), dtype=float)
                     for eq, v in zip(self.fipy_equations(), self.variables))

    def pressure_rows(self) -> np.ndarray:
        """The cell distance of each pressure row (its FiPy row over it is the model's row)."""
        return self.d_lo

    def evaluation(self, full: bool = True, refresh: bool = True) -> Evaluation:
        """The current state's fluxes, sources and residuals per unit volume (refreshes first)."""
        if refresh:
            self.refresh()
        res = self.residuals()
        F, Q, w, sw, n = self.F, self.Q, self.wall, self.switch, self.n
        zeros = np.zeros(n)
        P = zeros if self.P is None else self.P
        G = zeros if self.G is None else self.G
        sink = zeros if self.sink is None else self.sink
        ev = Evaluation(R_u=res[0] / (self.w_u * self.vol), R_E=res[1] / (self.w_E * self.vol), F=F, Q=Q,
                        S=w.S, u_h=w.u_h, u_B=w.u_B, T_h=w.T_h, phi_h=w.phi_h, nu_h=w.nu_h,
                        Q_B=w.Q_B, L_h=w.L_h, crossings=sw.crossings, kappa=sw.kappa,
                        kappa_wall=sw.kappa_wall, fast_frac=sw.fast_frac,
                        T=np.exp(self.x_phi), P=P, G=G, sink=sink,
                        phi0=float(self.phi_face[0]))
        b = self.bottom_wall
        if b is not None:          # Richman's conditions at the fixed wall, by their weight
            ev.u0 = (1.0 - b.weight) * self.model.u_0 + b.weight * b.u
            ev.phi0 = float((1.0 - b.weight) * self.phi_face[0] + b.weight * b.phi)
            ev.u_B0 = b.u_B
            ev.bottom = b.weight
            ev.y_bottom = bottom_interface(self, b.weight) if b.weight < 1.0 else 0.0
        else:
            ev.u0 = self.model.u_0
        if self.centrifugal:
            ev.R_p = res[2] / self.pressure_rows()
        if full:
            ev.scale_u = (np.abs(F[:-1]) + np.abs(F[1:])) / (self.r_c2 * self.vol) + self.mag_u
            ev.scale_E = (np.abs(Q[:-1]) + np.abs(Q[1:])) / self.vol + self.mag_E
            if self.centrifugal:
                ev.scale_p = (np.abs(self.p_c) + np.abs(np.append(self.p_wall0, self.p_c[:-1]))) / self.d_lo
        return ev


def _is_source(p) -> bool:
    from fipy.terms.term import Term as FipyTerm
    return not isinstance(p, FipyTerm)


def fipy_residuals(model, state):
    """FiPy's residual vectors of the balances at a state (``justResidualVector``).

    Returns
    -------
    tuple of ndarray
        The cell-integrated balances: momentum times r^2 (the model's
        residual times r^2 dx), energy (times dx), and with the centrifugal
        pressure its rows (times the cell distance).
    """
    f = FipyAssembly(model)
    f.set_state(state)
    f.refresh()
    return f.fipy_residuals()
