"""Solver options (validated dataclasses) and the table of methods."""

from __future__ import annotations

import dataclasses

import pytest

import granflow
from granflow.scenes.boundaries import DRIVES
from granflow.solvers import METHODS, BVPOptions, TransientOptions
from granflow.solvers.options import BOTTOM_CONDITIONS, ENGINES, MODES


def test_defaults_and_names():
    assert BVPOptions.defaults() == dict(tol=1e-6, max_nodes=20000, bed_points=400, regime=None)
    names = TransientOptions.names()
    for name in ("mode", "bottom", "drive", "S", "tol", "max_steps", "n_cells", "fine_depth",
                 "dx_fine", "growth", "dx_max", "dt0", "remesh", "rtol", "physical_until", "t_end"):
        assert name in names
    assert TransientOptions().max_steps == 400
    assert TransientOptions(mode="physical").max_steps == 3000
    assert TransientOptions(max_steps=7.0).max_steps == 7 and isinstance(
        TransientOptions(max_steps=7.0).max_steps, int)
    assert TransientOptions.CHOICES == {"engine": ENGINES, "mode": MODES,
                                        "bottom": BOTTOM_CONDITIONS, "drive": DRIVES}
    assert TransientOptions().engine == "numpy" and TransientOptions().max_seconds == float("inf")
    fipy = TransientOptions(engine="fipy")
    assert fipy.max_steps == TransientOptions.FIPY_MAX_STEPS
    assert fipy.max_seconds == TransientOptions.FIPY_MAX_SECONDS


@pytest.mark.parametrize("cls,kw,start", [
    (BVPOptions, dict(tol=0.5), "tol "),
    (BVPOptions, dict(max_nodes=3), "max_nodes "),
    (BVPOptions, dict(bed_points=float("nan")), "bed_points "),
    (TransientOptions, dict(mode="fast"), "mode "),
    (TransientOptions, dict(bottom="wall"), "bottom "),
    (TransientOptions, dict(drive="torque"), "drive "),
    (TransientOptions, dict(drive="stress"), "drive "),
    (TransientOptions, dict(drive="stress", S=20.0), "S "),
    (TransientOptions, dict(tol=0.0), "tol "),
    (TransientOptions, dict(max_steps=0), "max_steps "),
    (TransientOptions, dict(n_cells=2), "n_cells "),
    (TransientOptions, dict(dx_fine=2.0), "dx_fine "),
    (TransientOptions, dict(growth=3.0), "growth "),
    (TransientOptions, dict(dt0=-1.0), "dt0 "),
    (TransientOptions, dict(rtol=1.0), "rtol "),
    (TransientOptions, dict(engine="petsc"), "engine "),
    (TransientOptions, dict(engine="fipy", mode="physical"), "mode "),
    (TransientOptions, dict(sweeps=0), "sweeps "),
    (TransientOptions, dict(max_seconds=0.0), "max_seconds "),
])
def test_bad_options_name_the_parameter(cls, kw, start):
    with pytest.raises(ValueError) as err:
        cls.from_kwargs(**kw)
    assert str(err.value).startswith(start)


def test_unknown_options_list_the_allowed_ones():
    with pytest.raises(ValueError, match=r"unknown transient option\(s\) \['frobnicate'\].*drive, S"):
        TransientOptions.from_kwargs(frobnicate=1)
    with pytest.raises(ValueError, match=r"unknown BVP option\(s\) \['mode'\]"):
        BVPOptions.from_kwargs(mode="pseudo")


def test_options_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        BVPOptions().tol = 1.0


def test_methods_table():
    assert tuple(METHODS) == ("bvp", "transient")
    assert METHODS["bvp"].solver is granflow.solve_bvp
    assert METHODS["bvp"].options is BVPOptions and METHODS["transient"].options is TransientOptions
    assert all(callable(m.solver) and m.summary for m in METHODS.values())


def test_solve_looks_the_method_up_in_the_table(monkeypatch):
    seen = {}

    def fake(scene, **options):
        seen.update(scene=scene, options=options)
        return "a result"

    monkeypatch.setitem(METHODS, "fake", METHODS["bvp"]._replace(solver=fake))
    sc = granflow.Planar()
    assert granflow.solve(sc, method="fake", tol=1e-7) == "a result"
    assert seen == dict(scene=sc, options=dict(tol=1e-7))
    with pytest.raises(ValueError, match="'bvp', 'transient', 'fake'"):
        granflow.solve(sc, method="magic")
