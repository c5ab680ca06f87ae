"""What FiPy itself does for the FiPy engine, done faster: the terms' entries and residuals.

FiPy builds the linear system of an equation term by term: each term makes
its own sparse matrix (SciPy's suite adds one CSR matrix per ``addAt``) from
operator variables that FiPy re-evaluates at every sweep, and a coupled
equation builds every term once per variable. For the few hundred cells of
the transient model that machinery, not the physics or the LU solve, was
most of a sweep's time (about 65 % of 27 ms). This module reproduces what
FiPy's build computes for the FiPy terms the engine uses, from the terms'
own coefficients; :mod:`.fipy_system` assembles it into one matrix per
sweep for FiPy's solver.

* :class:`Terms` reads each FiPy term's coefficient (``term.coeff``, a FiPy
  variable, evaluated by FiPy) and turns it into the entries FiPy's
  ``_buildMatrix`` adds for that term on a 1D grid: ``DiffusionTerm``
  (second order, scalar face coefficient, with the value and gradient
  constraints of its variable on the boundary faces),
  ``CentralDifferenceConvectionTerm`` (on the interior faces),
  ``ImplicitSourceTerm`` (with FiPy's rule that a part whose sign would
  weaken the diagonal goes to the right-hand side at the current value),
  the FiPy engine's source term wholly in the matrix
  (:func:`.fipy_linear.newton_source_term`) and explicit sources. Any
  other FiPy term is built by FiPy itself (its ``_buildMatrix``).
* :meth:`Terms.residual` is each balance's residual as the divergence of
  the terms' face fluxes plus their cell sources (FiPy's
  ``justResidualVector`` of the steady equation, without a matrix).
* :func:`set_value` sets a variable's value in place and marks it fresh, as
  ``Variable.setValue`` does after converting its argument (the conversion,
  with masked arrays and units, costs about half a millisecond for a few
  hundred cells).

One deliberate difference: the diagonal sign that decides where an
``ImplicitSourceTerm`` part goes is taken from the current coefficients at
every build (FiPy fixes it when it first builds the term).
``tests/test_fipy_shim.py`` checks every entry, right-hand side, residual
and solve against FiPy's own build on the engine's equations, and fails if
FiPy's behaviour under the shim changes.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Terms", "flatten", "set_value", "update_old", "Geometry"]

def set_value(var, value) -> None:
    """``var.setValue(value)`` without its conversions: write in place, mark fresh.

    For a plain float array of the variable's shape; anything else goes
    through FiPy's ``setValue``.
    """
    current = getattr(var, "_value", None)
    if type(current) is np.ndarray and current.dtype == np.float64:
        try:
            current[...] = value
        except (ValueError, TypeError):
            var.setValue(value)
            return
        var._markFresh()
    else:
        var.setValue(value)


def update_old(var) -> None:
    """``var.updateOld()`` through :func:`set_value`."""
    set_value(var.old, var.value)


class Geometry:
    """The 1D grid as the shim uses it: face neighbours, distances, areas, volumes."""

    def __init__(self, mesh):
        if mesh.dim != 1:
            raise ValueError("the FiPy shim builds 1D grids only")
        ids = mesh.faceCellIDs
        self.n = n = int(mesh.numberOfCells)
        self.nf = int(mesh.numberOfFaces)
        self.interior = ~np.ma.getmaskarray(ids[1])
        first = np.asarray(np.ma.filled(ids[0], 0), dtype=int)
        second = np.asarray(np.ma.filled(ids[1], 0), dtype=int)
        self.jf = np.nonzero(self.interior)[0]                    # interior faces
        self.lo, self.hi = first[self.jf], second[self.jf]       # their cells (FiPy's id1, id2)
        self.jb = np.nonzero(~self.interior)[0]                   # boundary faces
        self.cb = first[self.jb]                                  # their cell
        self.nb = np.asarray(mesh.faceNormals, dtype=float)[0][self.jb]     # outward normal
        self.area = np.asarray(mesh._faceAreas, dtype=float)
        self.dist = np.asarray(mesh._cellDistances, dtype=float)
        self.vol = np.asarray(mesh.cellVolumes, dtype=float)
        self.cells = np.arange(n)

    def divergence(self, G, Gb=None) -> np.ndarray:
        """Cell integrals of the interior face fluxes G (+y) and the outward boundary fluxes Gb."""
        out = np.zeros(self.n)
        np.add.at(out, self.lo, G)
        np.add.at(out, self.hi, -G)
        if Gb is not None:
            np.add.at(out, self.cb, Gb)
        return out


def flatten(expr) -> list:
    """The unary FiPy terms of a sum of terms (a source variable becomes an explicit source)."""
    from fipy.terms.abstractBinaryTerm import _AbstractBinaryTerm
    from fipy.terms.explicitSourceTerm import _ExplicitSourceTerm
    from fipy.terms.term import Term as FipyTerm
    out, stack = [], [expr]
    while stack:
        t = stack.pop()
        if isinstance(t, _AbstractBinaryTerm):
            stack += [t.other, t.term]
        elif isinstance(t, FipyTerm):
            out.append(t)
        else:
            out.append(_ExplicitSourceTerm(coeff=t))
    return out


def _values(coeff, size):
    """A coefficient (FiPy variable or number) as a float array of ``size``."""
    v = np.asarray(getattr(coeff, "value", coeff), dtype=float)
    if v.size == size:
        return v.reshape(-1)
    return np.broadcast_to(v, (size,))


class _Entries:
    """One term's part of the system: R_T(x) = M x + s, M as (rows, cols, values).

    ``rows`` are the term's cells, ``cols`` the cells of its variable;
    ``lagged`` holds (cells, coefficients) of an ``ImplicitSourceTerm`` part
    that FiPy puts on the right-hand side at the current value.
    """

    __slots__ = ("rows", "cols", "vals", "s", "lagged", "native")

    def __init__(self, rows, cols, vals, s, lagged=None, native=False):
        self.rows, self.cols, self.vals, self.s = rows, cols, vals, s
        self.lagged, self.native = lagged, native


class Terms:
    """The FiPy terms of the balances: their entries and residuals, as FiPy's build computes them.

    Parameters
    ----------
    mesh : fipy mesh
        The 1D grid.
    variables : sequence of fipy.CellVariable
        The unknowns, in the order of the balances (balance k is solved for variable k).
    equations : sequence of FiPy term sums
        The steady terms of each balance (the right-hand side of
        ``TransientTerm == ...``), or lists of them.
    newton : sequence of lists of FiPy terms, optional
        Further terms of each balance that vanish at the current state
        (the Newton parts of :mod:`.fipy_linear`): built like the others,
        left out of :meth:`residual` on request.
    """

    def __init__(self, mesh, variables, equations, newton=None):
        from fipy.terms.abstractDiffusionTerm import _AbstractDiffusionTerm
        from fipy.terms.centralDiffConvectionTerm import CentralDifferenceConvectionTerm
        from fipy.terms.explicitDiffusionTerm import ExplicitDiffusionTerm
        from fipy.terms.explicitSourceTerm import _ExplicitSourceTerm
        from fipy.terms.implicitSourceTerm import ImplicitSourceTerm
        self.geom = Geometry(mesh)
        self.mesh = mesh
        self.vars = list(variables)
        self.nv = len(self.vars)
        self.index = {id(v): k for k, v in enumerate(self.vars)}
        self.terms = []
        self.is_newton = []
        for k, eq in enumerate(equations):
            parts = []
            for e in (eq if isinstance(eq, (list, tuple)) else [eq]):
                parts += flatten(e)
            extra = []
            for e in (newton[k] if newton is not None else []):
                extra += flatten(e)
            self.terms.append(parts + extra)
            self.is_newton.append([False] * len(parts) + [True] * len(extra))
        kinds = []
        for parts in self.terms:
            row = []
            for t in parts:
                if type(t) is _ExplicitSourceTerm:
                    kind = "source"
                elif type(t) is ImplicitSourceTerm:
                    kind = "implicit"
                elif getattr(type(t), "wholly_implicit", False):
                    kind = "newton"
                elif (isinstance(t, _AbstractDiffusionTerm) and not isinstance(t, ExplicitDiffusionTerm)
                      and t.order == 2):
                    kind = "diffusion"
                elif type(t) is CentralDifferenceConvectionTerm:
                    kind = "convection"
                else:
                    kind = "native"
                if kind != "source" and id(t.var) not in self.index:
                    raise ValueError(f"a FiPy term of the balances is in a variable ({t.var!r}) "
                                     "that is not one of the unknowns")
                row.append(kind)
            kinds.append(row)
        self.kinds = kinds
        self._negated = {}
        self._cons_cache = {}
        self._patterns = {}
        #: FiPy's rule for ImplicitSourceTerm (False: every part in the matrix, for diagnostics)
        self.sign_rule = True

    # ------------------------------------------------------------------ per term
    def _var(self, t):
        return self.index[id(t.var)]

    def _constraints(self, var):
        """(value mask, face values, gradient mask, face gradients) of a variable's constraints.

        Cached per variable while its lists of constraints hold the same
        constraint objects with the same plain values (a constraint whose
        value is a FiPy variable is read at every call).
        """
        cons = getattr(var, "faceConstraints", None) or []
        grad = var.faceGrad.constraints
        key = tuple((id(c), id(c.value), id(c.where)) for c in list(cons) + list(grad))
        hit = self._cons_cache.get(id(var))
        variable = any(hasattr(c.value, "value") for c in list(cons) + list(grad))
        if hit is not None and hit[0] == key and not variable:
            return hit[1]
        out = self._read_constraints(cons, grad)
        self._cons_cache[id(var)] = (key, out)
        return out

    def _where(self, c):
        if c.where is None:
            return np.ones(self.geom.nf, dtype=bool)
        return np.asarray(c.where, dtype=bool).reshape(-1)

    def _read_constraints(self, cons, grad):
        g = self.geom
        vmask = np.zeros(g.nf, dtype=bool)
        vval = np.zeros(g.nf)
        for c in cons:
            where = self._where(c)
            vmask |= where
            vval = np.where(where, _values(c.value, g.nf), vval)
        gmask = np.zeros(g.nf, dtype=bool)
        gval = np.zeros(g.nf)
        for c in grad:
            where = self._where(c)
            gmask |= where
            gval = np.where(where, _values(c.value, g.nf), gval)
        return vmask, vval, gmask, gval

    def _diffusion(self, t, var):
        g = self.geom
        gamma = _values(t.nthCoeff, g.nf)
        c = gamma * g.area / g.dist
        ci = c[g.jf]
        rows = np.concatenate((g.lo, g.lo, g.hi, g.hi))
        cols = np.concatenate((g.lo, g.hi, g.hi, g.lo))
        vals = np.concatenate((-ci, ci, -ci, ci))
        s = np.zeros(g.n)
        vmask, vval, gmask, gval = self._constraints(var)
        vb, gb = vmask[g.jb], gmask[g.jb]
        if vb.any():
            cb = c[g.jb][vb]
            rows = np.concatenate((rows, g.cb[vb]))
            cols = np.concatenate((cols, g.cb[vb]))
            vals = np.concatenate((vals, -cb))
            np.add.at(s, g.cb[vb], cb * vval[g.jb][vb])
        if gb.any():
            jb = g.jb[gb]
            np.add.at(s, g.cb[gb], gamma[jb] * gval[jb] * g.nb[gb] * g.area[jb])
        return _Entries(rows, cols, vals, s)

    def _interior_only(self, t, var) -> bool:
        """Whether a convection term has no part on a constrained boundary face (FiPy's outflow)."""
        g = self.geom
        v = _values(t.coeff, g.nf)
        vmask, _, gmask, _ = self._constraints(var)
        return not np.any((v[g.jb] != 0.0) & (vmask | gmask)[g.jb])

    def _convection(self, t, var):
        g = self.geom
        if not self._interior_only(t, var):
            return None                      # FiPy's constrained outflow: its own build
        v = _values(t.coeff, g.nf) * g.area
        ci = 0.5 * v[g.jf]
        rows = np.concatenate((g.lo, g.lo, g.hi, g.hi))
        cols = np.concatenate((g.lo, g.hi, g.hi, g.lo))
        vals = np.concatenate((ci, ci, -ci, -ci))
        return _Entries(rows, cols, vals, np.zeros(g.n))

    def _implicit(self, coeff, sign):
        """An ImplicitSourceTerm c: the cells where FiPy keeps c V in the matrix, the rest lagged."""
        g = self.geom
        cV = np.asarray(coeff, dtype=float) * g.vol
        keep = sign * np.sign(-cV) >= 0           # FiPy's test on the term of the equation, -c
        if not self.sign_rule:
            keep[:] = True
        cells = g.cells[keep]
        lagged = (g.cells[~keep], cV[~keep]) if not keep.all() else None
        return _Entries(cells, cells, cV[keep], np.zeros(g.n), lagged)

    def _native(self, t, k, l, dt, signs):
        """A term FiPy builds itself (as the negated term of ``TransientTerm == ...``)."""
        neg = self._negated.get(id(t))
        if neg is None:
            neg = self._negated[id(t)] = -t
        var = self.vars[l]
        transient, diffusion = signs.get((k, l), (None, None))
        _, L, b = neg._buildMatrix(var, self._solver_class(1), dt=1.0 if dt is None else dt,
                                   transientGeomCoeff=transient, diffusionGeomCoeff=diffusion)
        A = L.matrix.tocoo()
        return _Entries(A.row, A.col, -A.data, np.asarray(b, dtype=float).copy(), native=True)

    def _solver_class(self, nv):
        import fipy.solvers
        cls = fipy.solvers.DefaultSolver()._matrixClass

        def make(mesh, nonZerosPerRow=0, **kw):
            return cls(mesh=mesh, numberOfVariables=nv, numberOfEquations=nv,
                       nonZerosPerRow=nonZerosPerRow)
        return make

    # ------------------------------------------------------------------ FiPy's diagonal sign
    def _diagonal_signs(self, masses):
        """FiPy's diagonal sign of each (balance, variable) block of ``TransientTerm == terms``.

        From the transient coefficient of the block (balance k in variable k)
        if it has one, else from its diffusion terms (their coefficients in
        the equation are -Gamma), else 1 (``_NonDiffusionTerm._getDiagonalSign``).
        """
        g = self.geom
        out, geoms = {}, {}
        for k, parts in enumerate(self.terms):
            diff = {}
            for t, kind in zip(parts, self.kinds[k]):
                if kind == "diffusion":
                    l = self._var(t)
                    c = -_values(t.nthCoeff, g.nf) * g.area / g.dist
                    diff[l] = diff.get(l, 0.0) + c
            for l in range(self.nv):
                m = None if masses is None or masses[k] is None or l != k else masses[k] * g.vol
                d = diff.get(l)
                if m is not None and not np.all(m == 0):
                    sign = 2.0 * float(np.all(m >= 0)) - 1.0
                elif d is not None:
                    sign = 2.0 * float(np.all(d <= 0)) - 1.0
                else:
                    sign = 1.0
                out[(k, l)] = sign
                geoms[(k, l)] = (m, d)
        return out, geoms

    def entries(self, k, masses=None, dt=None):
        """The entries of every term of balance k: a list of (variable index, _Entries).

        The ``ImplicitSourceTerm`` parts of a balance in one variable are
        one source (their coefficients summed) before FiPy's sign rule
        splits it, as in the balance's FiPy equation
        (:meth:`.fipy_terms.FipyAssembly.fipy_equations`).
        """
        if "implicit" in self.kinds[k] or "native" in self.kinds[k]:
            signs, geoms = self._diagonal_signs(masses)
        else:
            signs = geoms = None
        out = []
        implicit = {}
        g = self.geom
        for t, kind in zip(self.terms[k], self.kinds[k]):
            if kind == "source":
                e = _Entries(np.zeros(0, int), np.zeros(0, int), np.zeros(0),
                             _values(t.coeff, g.n) * g.vol)
                out.append((k, e))
                continue
            l = self._var(t)
            var = self.vars[l]
            e = None
            if kind == "implicit":
                implicit[l] = implicit.get(l, 0.0) + _values(t.coeff, g.n)
                continue
            if kind == "newton":
                cV = _values(t.coeff, g.n) * g.vol
                out.append((l, _Entries(g.cells, g.cells, cV, np.zeros(g.n))))
                continue
            if kind == "diffusion":
                e = self._diffusion(t, var)
            elif kind == "convection":
                e = self._convection(t, var)
            if e is None:
                e = self._native(t, k, l, dt, self._native_geoms(geoms, k, l))
            out.append((l, e))
        for l, c in implicit.items():
            out.append((l, self._implicit(c, signs[(k, l)])))
        return out

    def _native_geoms(self, geoms, k, l):
        """FiPy's transient and diffusion geometric coefficients of block (k, l), for its own build."""
        from fipy import CellVariable, FaceVariable
        m, d = geoms[(k, l)]
        tr = None if m is None else CellVariable(mesh=self.mesh, value=m)
        df = None if d is None else FaceVariable(mesh=self.mesh, rank=1, value=d[None, :])
        return {(k, l): (tr, df)}

    # ------------------------------------------------------------------ residual
    def residual(self, k, newton: bool = True) -> np.ndarray:
        """Balance k's steady residual (cell integrals): the terms' face fluxes and sources.

        The same vector as FiPy's ``justResidualVector`` of the steady
        equation, evaluated from each term's fluxes without a matrix;
        ``newton=False`` leaves the Newton parts out.
        """
        g = self.geom
        out = np.zeros(g.n)
        x = [np.asarray(v.value, dtype=float) for v in self.vars]
        for t, kind, nt in zip(self.terms[k], self.kinds[k], self.is_newton[k]):
            if nt and not newton:
                continue
            if kind == "source":
                out += _values(t.coeff, g.n) * g.vol
                continue
            l = self._var(t)
            xv = x[l]
            if kind == "diffusion":
                gamma = _values(t.nthCoeff, g.nf)
                c = gamma * g.area / g.dist
                G = c[g.jf] * (xv[g.hi] - xv[g.lo])
                vmask, vval, gmask, gval = self._constraints(self.vars[l])
                Gb = np.where(vmask[g.jb], c[g.jb] * (vval[g.jb] - xv[g.cb]), 0.0)
                Gb = Gb + np.where(gmask[g.jb], gamma[g.jb] * gval[g.jb] * g.nb * g.area[g.jb], 0.0)
                out += g.divergence(G, Gb)
            elif kind == "convection" and self._interior_only(t, self.vars[l]):
                v = _values(t.coeff, g.nf) * g.area
                out += g.divergence(v[g.jf] * 0.5 * (xv[g.lo] + xv[g.hi]))
            elif kind in ("implicit", "newton"):
                out += _values(t.coeff, g.n) * g.vol * xv
            else:
                e = self._native(t, k, l, None, {})
                out += self._apply(e, xv)
        return out

    def _apply(self, e, xv):
        out = e.s.copy()
        np.add.at(out, e.rows, e.vals * xv[e.cols])
        if e.lagged is not None:
            out[e.lagged[0]] += e.lagged[1] * xv[e.lagged[0]]
        return out
