"""The banded factorisation of the step matrix solves what SuperLU solves."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse.linalg import splu

from granflow import Annular, ModelOptions, Planar
from granflow.solvers.transient import TransientModel, coloured_jacobian, default_mesh
from granflow.solvers.transient import step_matrix as sm

SCENES = {
    "planar": Planar(h=70.0, V=2.0, g=0.05),
    "annular": Annular(h=50.0, V=2.5),
    "centrifugal": Annular(h=20.0, V=2.0, options=ModelOptions(pressure="centrifugal")),
}


def _system(scene, dt):
    m = TransientModel(scene, default_mesh(scene))
    x = m.start_state()
    # a state with an interface: the fast flow's top cells warmed above the switch
    x[2 * m.n - 30: 2 * m.n] += 3.0
    x[m.n - 30: m.n] = np.linspace(0.0, 0.5 * scene.V, 30)
    ev = m.evaluate(x, full=True)
    J = coloured_jacobian.jacobian(m, x, ev.residual, ev)
    return m, J, m.time_mass(x, ev), ev.residual


def _superlu(M, R):
    return M.cs * splu(M.A, permc_spec="COLAMD", diag_pivot_thresh=0.1).solve(M.rs * R)


@pytest.mark.parametrize("name", list(SCENES))
@pytest.mark.parametrize("dt", [10.0, np.inf])
def test_banded_solve_equals_superlu(name, dt):
    m, J, mass, R = _system(SCENES[name], dt)
    M = sm.StepMatrix(J, mass, dt, m.nv)
    assert M.banded and M._pat.far.size > 0          # the bed's far couplings are there
    x, y = M.solve(R), _superlu(M, R)
    assert np.all(np.abs(x - y) <= 1e-9 * np.abs(y) + 1e-13 * np.max(np.abs(y)))


def test_without_the_band_it_is_superlu(monkeypatch):
    monkeypatch.setattr(sm, "MAX_FAR_COLUMNS", -1)
    m, J, mass, R = _system(SCENES["planar"], 10.0)
    M = sm.StepMatrix(J, mass, 10.0, m.nv)
    assert not M.banded
    np.testing.assert_array_equal(M.solve(R), _superlu(M, R))


def test_an_inaccurate_banded_solve_falls_back(monkeypatch):
    """A banded solution that fails the componentwise check is replaced by SuperLU's."""
    m, J, mass, R = _system(SCENES["planar"], 10.0)
    M = sm.StepMatrix(J, mass, 10.0, m.nv)
    assert not M.fell_back
    monkeypatch.setattr(M, "_solve_banded", lambda r: 1.001 * _superlu(M, r / M.rs) / M.cs)
    np.testing.assert_array_equal(M.solve(R), _superlu(M, R))
    assert M.fell_back
