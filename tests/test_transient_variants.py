"""The model variants in the finite-volume model, against the BVP (the reference).

One cheap agreement per variant (the benchmark's tolerances: delta within
max(1e-3 delta, 0.01), S within 1e-3). The FiPy engine carries every variant
too (tests/test_fipy_engine.py, tests/test_terms.py).
"""

from __future__ import annotations

import numpy as np
import pytest

import granflow
from granflow import Annular, ModelOptions, Planar
from granflow.solvers.transient import TransientModel, solve_transient


def _agree(scene):
    res = solve_transient(scene)
    ref = granflow.solve_bvp(scene)
    assert res.success and ref.success, (res.message, ref.message)
    assert abs(res.delta - ref.delta) <= max(1e-3 * ref.delta, 0.01), (res.delta, ref.delta)
    assert abs(res.S - ref.S) <= 1e-3, (res.S, ref.S)
    return res, ref


@pytest.mark.parametrize("scene", [
    Annular(V=1.0, options=ModelOptions(bed_energy="kinetic")),
    Planar(h=30.0, V=1.5, g=0.2, options=ModelOptions(bed_energy="kinetic")),
    Annular(V=1.0, options=ModelOptions(shear_rate="curvilinear")),
    Annular(h=20.0, V=2.0, options=ModelOptions(shear_rate="curvilinear", bed_energy="kinetic")),
    Annular(V=1.0, options=ModelOptions(correlation_prefactor="2J")),
    Annular(h=20.0, V=2.0, options=ModelOptions(pressure="centrifugal")),
    Annular(h=20.0, V=2.0, options=ModelOptions(pressure="centrifugal", shear_rate="curvilinear")),
], ids=["kinetic-annular", "kinetic-planar-gravity", "curvilinear", "curvilinear+kinetic", "2J",
        "centrifugal", "curvilinear+centrifugal"])
def test_the_variant_agrees_with_the_bvp(scene):
    _agree(scene)


def test_the_variants_change_the_state():
    """Each variant moves the state away from the printed model's (the check can fail)."""
    base = solve_transient(Annular(h=20.0, V=2.0))
    for opts in (dict(bed_energy="kinetic"), dict(shear_rate="curvilinear"),
                 dict(pressure="centrifugal")):
        res = solve_transient(Annular(h=20.0, V=2.0, options=ModelOptions(**opts)))
        assert res.success and abs(res.S - base.S) > 1e-3, opts


def test_the_kinetic_bed_continues_its_own_decay_to_the_fixed_wall():
    """Bottom T'/T = 2 w'/w of the scene's kinetic bed, 2/l at uniform pressure."""
    from granflow.physics import closures
    scene = Annular(options=ModelOptions(bed_energy="kinetic"))
    model = TransientModel(scene, 40)
    l = float(closures.kinetic_bed_decay_length(scene.material))
    assert model.slope0 == pytest.approx(2.0 / l, rel=1e-12)
    assert TransientModel(Annular(), 40).slope0 == pytest.approx(1.0 / scene.decay_length)


def test_the_centrifugal_pressure_is_part_of_the_state():
    """p(0) = 1 at the outer cylinder, falling toward the inner one as the BVP's does."""
    scene = Annular(h=20.0, V=4.0, options=ModelOptions(pressure="centrifugal"))
    res = solve_transient(scene)
    ref = granflow.solve_bvp(scene)
    assert res.success and res.info["n_cells"] * 3 == res.info["state"].size
    assert res.p[0] == 1.0 and res.p[-1] < 0.99
    assert res.p[-1] == pytest.approx(ref.p[-1], abs=1e-3)
    assert np.all(np.diff(res.p) <= 1e-12)


@pytest.mark.parametrize("scene", [
    Annular(h=8.0, V=1.2, options=ModelOptions(pressure="centrifugal", shear_rate="curvilinear")),
    Annular(h=8.0, V=1.2, options=ModelOptions(bed_energy="kinetic")),
    Annular(h=3.0, V=5.0),
], ids=["curvilinear+centrifugal", "kinetic", "thin-gap"])
def test_coloured_jacobian_equals_column_by_column(scene):
    """The pressure unknowns, the local kinetic bed and the fixed wall's Richman conditions
    keep the Jacobian banded: the coloured one equals the column-by-column one."""
    from granflow.solvers.transient.coloured_jacobian import _fd_steps, jacobian
    from granflow.solvers.transient.mesh import default_mesh
    res = solve_transient(scene, dx_fine=0.25 if scene.h > 5 else None)
    m = TransientModel(scene, default_mesh(scene, fine_depth=res.info["fine_depth"],
                                           dx_fine=res.info["dx_fine"]))
    x = res.info["state"].copy()
    x[: m.n] *= 1.01                                  # off the steady state
    ev = m.evaluate(x)
    J = jacobian(m, x, ev.residual, ev).toarray()
    R0, h = m.residual(x), _fd_steps(m, x)
    Jd = np.empty((x.size, x.size))
    for j in range(x.size):
        xp = x.copy()
        xp[j] += h[j]
        Jd[:, j] = (m.residual(xp) - R0) / h[j]
    assert np.max(np.abs(J - Jd)) <= 1e-9 * np.max(np.abs(Jd))
