"""The shim that builds the FiPy engine's systems faster: the same systems as FiPy's own build.

:mod:`granflow.solvers.transient.fipy_shim` reproduces, from the terms'
coefficients, what FiPy's ``_buildMatrix`` computes for the FiPy terms the
engine uses, and hands one matrix per sweep to FiPy's solver. These tests
compare it with FiPy itself -- term by term, on the engine's own equations,
for coupled and segregated sweeps, the residual against
``justResidualVector`` and the solve against FiPy's ``sweep`` -- so they
fail if FiPy's behaviour under the shim changes.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from fipy import (
    CellVariable,
    CentralDifferenceConvectionTerm,
    DiffusionTerm,
    FaceVariable,
    Grid1D,
    ImplicitSourceTerm,
    PowerLawConvectionTerm,
    TransientTerm,
)

from granflow import Annular, ModelOptions, Planar
from granflow.solvers.transient import TransientModel, default_mesh, solve_transient
from granflow.solvers.transient import fipy_shim as shim
from granflow.solvers.transient.fipy_linear import newton_source_term
from granflow.solvers.transient.fipy_system import PIVOT_THRESHOLD, System
from granflow.solvers.transient.fipy_terms import FipyAssembly, linear_solver


def _native(eq, var, dt):
    """FiPy's own matrix and right-hand side of ``eq`` (``var=None``: a coupled equation)."""
    solver = linear_solver()
    solver = eq._prepareLinearSystem(var=var, solver=solver, boundaryConditions=(), dt=dt)
    return sp.csr_matrix(solver.matrix.matrix).toarray(), np.asarray(solver.RHSvector, dtype=float)


def _shim(system, dt, masses, block=None):
    rows, cols, vals, b = system.build(dt, masses, block)
    N = (system.nv if block is None else 1) * system.geom.n
    return sp.csr_matrix((vals, (rows, cols)), shape=(N, N)).toarray(), b


def _close(a, b, rtol=1e-12):
    scale = max(float(np.max(np.abs(b))), 1e-300)
    assert float(np.max(np.abs(a - b))) <= rtol * scale, float(np.max(np.abs(a - b))) / scale


@pytest.fixture()
def grid():
    """A non-uniform grid, two unknowns with the constraints the engine uses, a state."""
    mesh = Grid1D(dx=np.array([0.7, 1.0, 1.3, 0.9, 1.1, 0.6]))
    rng = np.random.default_rng(2)
    u = CellVariable(mesh=mesh, value=rng.standard_normal(6), hasOld=True)
    phi = CellVariable(mesh=mesh, value=rng.standard_normal(6), hasOld=True)
    u.constrain(0.3, mesh.facesLeft)
    phi.faceGrad.constrain([0.7], mesh.facesLeft)
    u.updateOld()
    phi.updateOld()
    u.setValue(u.value + 0.1)
    faces = FaceVariable(mesh=mesh, value=rng.uniform(0.5, 2.0, mesh.numberOfFaces))
    velocity = FaceVariable(mesh=mesh, rank=1, value=rng.standard_normal((1, mesh.numberOfFaces)))
    velocity.setValue(0.0, where=mesh.exteriorFaces)
    cells = CellVariable(mesh=mesh, value=rng.standard_normal(6))
    return mesh, u, phi, faces, velocity, cells


def _term_cases(mesh, u, phi, faces, velocity, cells):
    return {
        "diffusion, value constraint": DiffusionTerm(coeff=faces, var=u),
        "diffusion, gradient constraint": DiffusionTerm(coeff=faces, var=phi),
        "central convection": CentralDifferenceConvectionTerm(coeff=velocity, var=phi),
        "implicit source, both signs": ImplicitSourceTerm(coeff=cells, var=phi),
        "Newton source": newton_source_term(cells, phi),
        "explicit source": DiffusionTerm(coeff=faces, var=phi) + cells,
        "FiPy's own build (power law)": PowerLawConvectionTerm(coeff=velocity, var=phi),
        "cross-variable diffusion": DiffusionTerm(coeff=faces, var=u) + DiffusionTerm(coeff=faces, var=phi),
    }


@pytest.mark.parametrize("name", ["diffusion, value constraint", "diffusion, gradient constraint",
                                  "central convection", "implicit source, both signs", "Newton source",
                                  "explicit source", "FiPy's own build (power law)"])
def test_each_term_builds_as_fipy_builds_it(grid, name):
    """TransientTerm == the term, in its own variable: matrix, right-hand side and residual."""
    mesh, u, phi, faces, velocity, cells = grid
    term = _term_cases(*grid)[name]
    var = term.var
    mass = CellVariable(mesh=mesh, value=np.linspace(0.5, 2.0, 6))
    dt = 0.37
    L, b = _native(TransientTerm(coeff=mass, var=var) == term, var, dt)
    k = 0 if var is u else 1
    system = System(mesh, [u, phi], [term if k == 0 else 0.0 * cells, term if k == 1 else 0.0 * cells])
    masses = [mass.value, mass.value]
    Ls, bs = _shim(system, dt, masses, block=k)
    _close(Ls, L)
    _close(bs, b)
    # the residual of the balance as its equation writes it, the term negated on the left
    # (FiPy's upwinding follows that sign)
    _close(system.residual(k), -np.asarray((-term).justResidualVector(var=var), dtype=float))


def test_the_coupled_build_equals_fipys(grid):
    """Two balances in two unknowns with cross terms, built by FiPy's ``&`` and by the shim."""
    mesh, u, phi, faces, velocity, cells = grid
    m_u = CellVariable(mesh=mesh, value=np.linspace(1.0, 2.0, 6))
    m_p = CellVariable(mesh=mesh, value=np.linspace(0.5, 1.5, 6))
    rhs_u = (DiffusionTerm(coeff=faces, var=u) + CentralDifferenceConvectionTerm(coeff=velocity, var=phi)
             + newton_source_term(cells, phi) + cells)
    rhs_p = (DiffusionTerm(coeff=faces, var=phi) + DiffusionTerm(coeff=2.0 * faces, var=u)
             + ImplicitSourceTerm(coeff=-cells * cells, var=phi) + newton_source_term(cells, u))
    eq = (TransientTerm(coeff=m_u, var=u) == rhs_u) & (TransientTerm(coeff=m_p, var=phi) == rhs_p)
    L, b = _native(eq, None, 0.5)
    system = System(mesh, [u, phi], [rhs_u, rhs_p])
    Ls, bs = _shim(system, 0.5, [m_u.value, m_p.value])
    _close(Ls, L)
    _close(bs, b)


def test_face_values_and_gradients_are_fipys():
    """The assembly's face values and gradients of ln T on the interior faces: FiPy's."""
    sc = Planar(h=12.0, V=1.0, g=0.05)
    model = TransientModel(sc, default_mesh(sc, dx_fine=0.4))
    f = FipyAssembly(model)
    x = model.rest_state()
    x[model.n:] += np.sin(model.yc)
    f.set_state(x)
    f.refresh()
    inner = slice(1, model.n)
    _close(f.phi_face[inner], np.asarray(f.phi.faceValue.value)[inner])
    _close(f.grad_phi[inner], np.asarray(f.phi.faceGrad.value)[0][inner])


def test_set_value_is_setvalue():
    mesh = Grid1D(nx=5)
    a = CellVariable(mesh=mesh, value=1.0)
    b = CellVariable(mesh=mesh, value=1.0)
    twice = 2.0 * a + 1.0
    assert np.allclose(twice.value, 3.0)
    new = np.arange(5.0)
    shim.set_value(a, new)
    b.setValue(new)
    assert np.array_equal(a.value, b.value)
    assert np.allclose(twice.value, 2.0 * new + 1.0)           # its dependents follow
    new[0] = 99.0
    assert a.value[0] == 0.0                                    # a copy, as setValue makes


@pytest.fixture(scope="module")
def engine_case():
    """A model with the centrifugal pressure and the curvilinear shear rate, a perturbed steady state."""
    sc = Annular(h=8.0, V=1.2, options=ModelOptions(pressure="centrifugal", shear_rate="curvilinear"))
    res = solve_transient(sc, dx_fine=0.25)
    model = TransientModel(sc, default_mesh(sc, fine_depth=res.info["fine_depth"], dx_fine=0.25))
    x = res.info["state"].copy()
    rng = np.random.default_rng(7)
    n = model.n
    x[:n] *= 1.0 + 0.02 * rng.standard_normal(n)
    x[n: 2 * n] += 0.02 * rng.standard_normal(n)
    return model, x


def _assembly(model, x):
    """A fresh FiPy assembly at x (FiPy's terms keep the matrix of their first build, so a
    coupled and a segregated build by FiPy need terms of their own)."""
    f = FipyAssembly(model)
    f.set_state(x)
    f.refresh()
    for v in f.variables:
        v.updateOld()
    return f


def _equations(f, m, k=None):
    """TransientTerm == terms for u and phi, and 0 == the pressure rows (their terms negated)."""
    from fipy import TransientTerm as TT
    eqs = f.fipy_equations()
    full = [TT(coeff=CellVariable(mesh=f.mesh, value=m), var=f.u) == eqs[0],
            TT(coeff=CellVariable(mesh=f.mesh, value=m), var=f.phi) == eqs[1], -eqs[2] == 0]
    return full[0] & full[1] & full[2] if k is None else full[k]


def test_the_engines_equations_build_as_fipy_builds_them(engine_case):
    """Every term of the three balances, coupled and each in its own variable, and the residual."""
    model, x = engine_case
    n = model.n
    m = np.linspace(1.0, 3.0, n)
    masses = [m, m, None]
    dt = 3.0
    f = _assembly(model, x)
    L, b = _native(_equations(f, m), None, dt)
    Ls, bs = _shim(f.system, dt, masses)
    _close(Ls, L, 1e-11)
    _close(bs, b, 1e-11)
    for k in range(3):
        f = _assembly(model, x)
        Lk, bk = _native(_equations(f, m, k), f.variables[k], dt)
        Lks, bks = _shim(f.system, dt, masses, block=k)
        _close(Lks, Lk, 1e-11)
        _close(bks, bk, 1e-11)
    for mine, fipys in zip(f.residuals(), f.fipy_residuals()):
        _close(mine, fipys, 1e-11)


def test_a_sweep_through_the_shim_is_fipys_sweep(engine_case):
    """Without equilibration the shim's solve gives FiPy's own sweep; with it, the same state."""
    model, x = engine_case
    n = model.n
    m = np.linspace(1.0, 3.0, n)
    f = _assembly(model, x)
    _equations(f, m).sweep(dt=2.0, solver=linear_solver())
    native = f.state()
    for equilibrate in (False, True):
        f = _assembly(model, x)
        f.system.solve(linear_solver(), 2.0, [m, m, None], equilibrate=equilibrate)
        np.testing.assert_allclose(f.state(), native, rtol=1e-9, atol=1e-12)


def test_fipys_lu_takes_the_pivot_threshold_from_the_diagonal(engine_case, monkeypatch):
    """FiPy's LinearLUSolver passes its matrix's largest diagonal entry to SuperLU as the
    diagonal pivot threshold; the equilibrated system makes that PIVOT_THRESHOLD."""
    import fipy.solvers.scipy.linearLUSolver as lu_module
    model, x = engine_case
    f = _assembly(model, x)
    seen = {}
    real = lu_module.splu

    def spy(A, **kw):
        seen.update(kw)
        return real(A, **kw)

    monkeypatch.setattr(lu_module, "splu", spy)
    n = model.n
    f.system.solve(linear_solver(), 2.0, [np.ones(n), np.ones(n), None])
    assert seen["diag_pivot_thresh"] == pytest.approx(PIVOT_THRESHOLD, rel=1e-12)
