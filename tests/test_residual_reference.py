"""The NumPy residual of the finite-volume model against stored values: a speed-up keeps it.

``tests/data/residual_reference.npz`` holds, for the paper's two cases, a thin
gap and the model variants, states met on the way from rest and a perturbed
steady state, each with its mesh, and the residual and interfaces the NumPy
assembly gave there. A change meant to make one evaluation cheaper (not to
change its arithmetic) must reproduce them to round-off; a deliberate change
of the discrete equations regenerates the file (``python
tests/test_residual_reference.py``) and says so.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from granflow import ModelOptions
from granflow.scenes import Annular, Inclined, Planar
from granflow.solvers.transient import TransientModel, solve_transient
from granflow.solvers.transient.mesh import TransientMesh

DATA = os.path.join(os.path.dirname(__file__), "data", "residual_reference.npz")

CASES = {
    "planar": lambda: Planar(),
    "annular": lambda: Annular(),
    "planar-no-bed": lambda: Planar(h=3.0, V=5.0),
    "planar-gravity-kinetic": lambda: Planar(h=30.0, V=1.5, g=0.2,
                                             options=ModelOptions(bed_energy="kinetic")),
    "annular-curvilinear": lambda: Annular(V=1.0, options=ModelOptions(shear_rate="curvilinear")),
    "annular-centrifugal": lambda: Annular(h=20.0, V=2.0, options=ModelOptions(pressure="centrifugal")),
    "inclined": lambda: Inclined(),
}

#: Round-off of a residual (relative to its largest entry).
RTOL = 1e-12


def _model(data, name):
    mesh = TransientMesh(data[f"{name}/dx"], float(data[f"{name}/fine_depth"]),
                         float(data[f"{name}/dx_fine"]), bottom=float(data[f"{name}/bottom"]))
    return TransientModel(CASES[name](), mesh)


@pytest.fixture(scope="module")
def data():
    return dict(np.load(DATA))


@pytest.mark.parametrize("name", list(CASES))
def test_the_residual_is_the_stored_one(data, name):
    model = _model(data, name)
    states, ref = data[f"{name}/states"].astype(float), data[f"{name}/residuals"]
    yE_ref = data[f"{name}/yE"]
    for x, r, yE in zip(states, ref, yE_ref):
        ev = model.evaluate(x)
        scale = np.max(np.abs(r))
        assert np.max(np.abs(ev.residual - r)) <= RTOL * scale, name
        stored = yE[np.isfinite(yE)]
        got = np.array([c.yE for c in ev.crossings])[: yE.size]
        assert got.size == stored.size, name
        np.testing.assert_allclose(got, stored, rtol=RTOL, atol=0.0)


def test_the_stored_states_meet_the_interfaces(data):
    """The stored states cross nu_E (the switch's code is exercised), and the check can fail."""
    crossings = sum(int(np.count_nonzero(np.isfinite(data[f"{n}/yE"]))) for n in CASES)
    assert crossings >= 20
    model = _model(data, "planar")
    x, r = data["planar/states"][0].astype(float), data["planar/residuals"][0]
    moved = x.copy()
    moved[model.n + 5] += 1e-6                   # ln T of one cell: its residual must move
    assert np.max(np.abs(model.evaluate(moved).residual - r)) > RTOL * np.max(np.abs(r))


def _generate(path=DATA, max_cross=4):
    """Solve each case from rest, keep two states the NumPy assembly met on the way (a
    third and two thirds of the way) and a perturbed steady state (in single precision,
    to keep the file small), with their residuals and y_E."""
    rng = np.random.default_rng(7)
    out = {}
    for name, make in CASES.items():
        seen = []
        original = TransientModel.evaluate

        def record(self, state, full=False, _seen=seen, original=original):
            _seen.append((self, np.array(state, dtype=float)))
            return original(self, state, full)

        TransientModel.evaluate = record
        try:
            solve_transient(make())
        finally:
            TransientModel.evaluate = original
        model = seen[-1][0]
        visited = [x for m, x in seen if m is model]
        k = len(visited)
        states = [visited[k // 3], visited[2 * k // 3],
                  visited[-1] * (1.0 + 0.05 * rng.standard_normal(visited[-1].size))]
        states = [x.astype(np.float32).astype(float) for x in states]
        mesh = model.mesh
        out[f"{name}/dx"] = mesh.dx
        out[f"{name}/fine_depth"] = mesh.fine_depth
        out[f"{name}/dx_fine"] = mesh.dx_fine
        out[f"{name}/bottom"] = mesh.bottom
        fresh = _model(out, name)                 # on the mesh as the test rebuilds it
        evs = [fresh.evaluate(x) for x in states]
        out[f"{name}/states"] = np.array(states, dtype=np.float32)
        out[f"{name}/residuals"] = np.array([ev.residual for ev in evs])
        yE = np.full((len(states), max_cross), np.nan)
        for i, ev in enumerate(evs):
            ys = [c.yE for c in ev.crossings][:max_cross]
            yE[i, : len(ys)] = ys
        out[f"{name}/yE"] = yE
    np.savez_compressed(path, **out)


if __name__ == "__main__":
    _generate()
