"""One matrix per sweep: the FiPy engine's systems assembled from the terms' entries, solved by FiPy.

:class:`System` assembles the entries of the balances' FiPy terms
(:class:`.fipy_shim.Terms`) into the system of a pseudo step --
``TransientTerm(m) == terms`` for every balance, coupled (all balances and
all unknowns in one matrix, as FiPy's ``&`` of the equations builds it) or
one balance in its own unknown (FiPy's ``sweep(var=...)``, the other
unknowns at their current values) -- builds the matrix of FiPy's loaded
solver suite once (``solver._matrixClass``; for SciPy's suite its CSR
matrix directly, with the entries' pattern kept between sweeps), hands it to
the solver (``solver._storeMatrix``) and has the suite solve it
(``solver._solve_``, the body of FiPy's ``Solver._solve``).

Before the solver sees it, the system is equilibrated: rows, then columns,
divided by their largest entry (FiPy's LU solver divides the whole matrix by
its largest diagonal entry only), and scaled so that the diagonal pivot
threshold FiPy's LU solver hands SuperLU is :data:`PIVOT_THRESHOLD`. The
same solution, but the deep bed's balances and velocities, many decades
smaller than the fast flow's, keep their relative accuracy.
``tests/test_fipy_shim.py`` checks the build and the solve against FiPy's own.
"""

from __future__ import annotations

import numpy as np

from .fipy_shim import Terms, set_value

__all__ = ["System", "PIVOT_THRESHOLD"]

#: The diagonal pivot threshold the equilibrated system gives FiPy's LU solver (through
#: the size of its largest diagonal entry, which that solver passes to SuperLU): 0.1, the
#: NumPy engine's. SuperLU's partial pivoting (threshold 1) loses the velocities of a deep
#: bed (1e-53 of the wall's at h = 1000) to round-off.
PIVOT_THRESHOLD = 0.1




class System(Terms):
    """The FiPy equations of the balances, built and solved as FiPy would, one matrix per sweep.

    Parameters: those of :class:`.fipy_shim.Terms`.
    """

    def build(self, dt, masses, block=None):
        """Rows, columns, values and right-hand side of ``TransientTerm(m) == terms`` over dt.

        ``masses[k]`` is balance k's transient coefficient (None: no
        transient term, an algebraic balance). ``block=None`` builds the
        coupled system of all balances; ``block=k`` balance k in its own
        variable, the other variables' terms at their current values.
        """
        g, n = self.geom, self.geom.n
        x = [np.asarray(v.value, dtype=float) for v in self.vars]
        eqs = range(self.nv) if block is None else [block]
        R, C, Vv, B = [], [], [], []
        for row, k in enumerate(eqs):
            b = np.zeros(n)
            m = masses[k]
            if m is not None:
                mv = np.broadcast_to(np.asarray(m, dtype=float), (n,)) * g.vol / dt
                R.append(g.cells + row * n)
                C.append(g.cells + (k if block is None else 0) * n)
                Vv.append(mv)
                b += mv * np.asarray(self.vars[k].old.value, dtype=float)
            for l, e in self.entries(k, masses, dt):
                b += e.s
                if e.lagged is not None:
                    b[e.lagged[0]] += e.lagged[1] * x[l][e.lagged[0]]
                if block is None or l == k:
                    col = l if block is None else 0
                    R.append(e.rows + row * n)
                    C.append(e.cols + col * n)
                    Vv.append(-e.vals)
                else:                      # another variable: at its current value
                    np.add.at(b, e.rows, e.vals * x[l][e.cols])
            B.append(b)
        return np.concatenate(R), np.concatenate(C), np.concatenate(Vv), np.concatenate(B)

    def _matrix(self, solver, neq, rows, cols, vals):
        """The solver suite's matrix of the entries, built once (one ``addAt``).

        For SciPy's suite the CSR matrix is assembled here directly, with
        the entries' pattern (fixed by the terms) kept between sweeps, and
        handed to the suite's matrix class as its pre-assembled matrix.
        """
        cls = solver._matrixClass
        N = neq * self.geom.n
        if getattr(cls, "__name__", "") == "_ScipyMeshMatrix":
            import scipy.sparse as sp
            key = (neq, rows.size)
            pat = self._patterns.get(key)
            if pat is None or not (np.array_equal(pat[0], rows) and np.array_equal(pat[1], cols)):
                A = sp.csr_matrix((np.arange(1, rows.size + 1, dtype=float), (rows, cols)), shape=(N, N))
                lin = rows.astype(np.int64) * N + cols
                order = np.unique(lin, return_inverse=True)[1]
                A.sum_duplicates()
                pat = self._patterns[key] = (rows.copy(), cols.copy(), A.indptr, A.indices, order)
            data = np.bincount(pat[4], weights=vals, minlength=pat[3].size)
            csr = sp.csr_matrix((data, pat[3], pat[2]), shape=(N, N))
            return cls(mesh=self.mesh, numberOfVariables=neq, numberOfEquations=neq, matrix=csr)
        matrix = cls(mesh=self.mesh, numberOfVariables=neq, numberOfEquations=neq)
        matrix.addAt(vals, rows, cols)
        return matrix

    def jacobian(self):
        """The steady system's matrix (d residual / d unknowns, cell integrals), every part implicit."""
        import scipy.sparse as sp
        rule, self.sign_rule = self.sign_rule, False
        try:
            rows, cols, vals, _ = self.build(1.0, [None] * self.nv)
        finally:
            self.sign_rule = rule
        N = self.nv * self.geom.n
        return sp.csr_matrix((-vals, (rows, cols)), shape=(N, N))

    def solve(self, solver, dt, masses, block=None, equilibrate=True) -> None:
        """One sweep: build the system once, hand it to FiPy's solver, set the variables.

        With ``equilibrate`` the rows, then the columns, are divided by their
        largest entry before the solver sees the system (FiPy's LU solver
        divides the whole matrix by its largest diagonal entry only), and the
        system is scaled for the pivot threshold :data:`PIVOT_THRESHOLD`: the
        same solution, but the deep bed's balances and its velocities, many
        decades smaller than the fast flow's, keep their relative accuracy.
        """
        from fipy.variables.coupledCellVariable import _CoupledCellVariable
        rows, cols, vals, b = self.build(dt, masses, block)
        neq = self.nv if block is None else 1
        N = neq * self.geom.n
        cs = None
        if equilibrate:
            big = np.zeros(N)
            np.maximum.at(big, rows, np.abs(vals))
            rs = 1.0 / np.where(big > 0, big, 1.0)
            vals = vals * rs[rows]
            b = b * rs
            big = np.zeros(N)
            np.maximum.at(big, cols, np.abs(vals))
            cs = 1.0 / np.where(big > 0, big, 1.0)
            vals = vals * cs[cols]
            # FiPy's LinearLUSolver hands the largest |diagonal entry| of the system to
            # SuperLU as its diagonal pivot threshold: scaled to PIVOT_THRESHOLD, it prefers
            # the diagonal as the NumPy engine's LU does
            on = rows == cols
            diag = float(np.max(np.abs(np.bincount(rows[on], weights=vals[on], minlength=N))))
            if diag > 0:
                vals = vals * (PIVOT_THRESHOLD / diag)
                b = b * (PIVOT_THRESHOLD / diag)
        matrix = self._matrix(solver, neq, rows, cols, vals)
        var = _CoupledCellVariable(self.vars) if block is None else self.vars[block]
        solver._storeMatrix(var=var, matrix=matrix, RHSvector=b)
        L, x, rhs = solver._Lxb
        if cs is not None:
            x = x / cs                           # the start of the refinement, in scaled unknowns
        x = solver._solve_(L, x, rhs)
        x = np.asarray(solver._scatterGhosts(x), dtype=float)
        solver._cleanup()
        if cs is not None:
            x = x * cs
        targets = self.vars if block is None else [self.vars[block]]
        for j, v in enumerate(targets):
            set_value(v, x[j * self.geom.n:(j + 1) * self.geom.n])
