"""The FiPy engine: FiPy's coupled sweeps of the FiPy terms, against the NumPy engine on the same mesh.

The paper's cases and the whole benchmark sweep, against the BVP too, and
the engines' times are in validation/bench_transient.py; here small gaps
keep it fast.
"""

from __future__ import annotations

import json
import math
import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import granflow
from granflow import ModelOptions
from granflow.cli import main as cli_main
from granflow.scenes import Annular, Planar
from granflow.solvers.transient import TransientModel, default_mesh, fipy_engine, solve_transient
from granflow.solvers.transient.fipy_terms import linear_solver, solver_suite

SMALL = dict(dx_fine=0.25)
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def both():
    sc = Annular(h=8.0, V=1.2)
    return (solve_transient(sc, **SMALL), solve_transient(sc, engine="fipy", **SMALL))


def test_fipy_engine_converges_from_rest_to_the_numpy_engines_state(both):
    a, b = both
    assert a.success and b.success, (a.message, b.message)
    assert b.info["n_cells"] == a.info["n_cells"] and b.info["fine_depth"] == a.info["fine_depth"]
    assert abs(b.delta - a.delta) <= 1e-6 * max(a.delta, 1.0)
    assert abs(b.S / a.S - 1.0) <= 1e-6
    assert b.info["residual"] < 1e-9                      # the same stopping rule
    np.testing.assert_allclose(b.u, a.u, rtol=1e-6, atol=1e-9 * a.scene.V)
    np.testing.assert_allclose(np.log(b.T), np.log(a.T), atol=1e-6)


def test_fipy_engine_reports_engine_and_sweeps(both):
    a, b = both
    assert a.info["engine"] == "numpy" and a.info["sweeps"] == 0
    assert b.info["engine"] == "fipy" and b.method == "transient"
    seg = b.info["segregated_steps"]
    assert b.info["sweeps"] >= b.info["steps"] > 0                 # one coupled sweep per step
    assert b.info["sweeps"] <= b.info["steps"] + 2 * seg            # two sweeps per segregated step
    assert b.info["fipy_suite"] == solver_suite()
    assert "FiPy sweeps" in b.message
    assert b.info["residual_calls"] == 0                            # the NumPy assembly was not used


@pytest.mark.parametrize("scene", [
    Annular(h=8.0, V=1.2, options=ModelOptions(shear_rate="curvilinear")),
    Annular(h=8.0, V=1.2, options=ModelOptions(pressure="centrifugal")),
    Annular(h=8.0, V=1.2, options=ModelOptions(pressure="centrifugal", shear_rate="curvilinear")),
    Annular(h=8.0, V=1.2, options=ModelOptions(bed_energy="kinetic")),
    Annular(h=8.0, V=1.2, options=ModelOptions(correlation_prefactor="2J")),
    Annular(h=8.0, V=1.2, material=Annular().material.replace(g0="torquato")),
    Planar(h=5.0, V=5.0),
    Annular(h=3.0, V=2.5),
], ids=["curvilinear", "centrifugal", "curvilinear+centrifugal", "kinetic", "2J", "torquato g0",
        "thin gap planar", "thin gap annular"])
def test_fipy_engine_carries_every_variant_and_the_thin_gap(scene):
    """From rest, the FiPy engine's steady state is the NumPy engine's (the same discrete equations)."""
    kw = dict(dx_fine=0.25) if scene.h > 6 else {}
    a = solve_transient(scene, **kw)
    b = solve_transient(scene, engine="fipy", **kw)
    assert a.success and b.success, (a.message, b.message)
    assert b.info["n_cells"] == a.info["n_cells"]
    assert abs(b.delta - a.delta) <= 1e-6 * max(a.delta, 1.0), (a.delta, b.delta)
    assert abs(b.S / a.S - 1.0) <= 1e-6, (a.S, b.S)
    if scene.h < 6:                          # Richman's conditions at the fixed wall, no bed
        assert b.info["regime"] == "no-bed" and b.info["bottom_weight"] == 1.0
        assert b.u[0] == pytest.approx(a.u[0], rel=1e-6)
    if scene.options.pressure == "centrifugal":
        np.testing.assert_allclose(b.p, a.p, rtol=1e-8)


@pytest.fixture(scope="module")
def small_model():
    sc = Annular(h=8.0, V=1.2)
    res = solve_transient(sc, **SMALL)
    return TransientModel(sc, default_mesh(sc, fine_depth=res.info["fine_depth"], dx_fine=0.25)), res


def test_coupled_and_segregated_steps_reach_the_same_state(small_model):
    model, ref = small_model
    x0 = model.rest_state()
    coupled = fipy_engine.fipy_pseudo_transient(model, x0)
    segregated = fipy_engine.fipy_pseudo_transient(model, x0, coupling="segregated", max_steps=1500)
    assert coupled["converged"] and segregated["converged"], (coupled["message"], segregated["message"])
    assert segregated["segregated_steps"] == segregated["steps"] and coupled["segregated_steps"] < 20
    assert segregated["sweeps"] > coupled["sweeps"]
    n = model.n
    np.testing.assert_allclose(segregated["x"][:n], coupled["x"][:n], rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(segregated["x"][n:], coupled["x"][n:], atol=1e-7)
    assert coupled["ev"].S == pytest.approx(ref.S, rel=1e-7)
    with pytest.raises(ValueError, match="coupling"):
        fipy_engine.fipy_pseudo_transient(model, x0, coupling="sideways")


def test_a_coupled_step_that_fails_falls_back_on_segregated_sweeps(small_model, monkeypatch):
    """Coupled solves that fail (a singular system, simulated) hand over to segregated sweeps."""
    from granflow.solvers.transient import fipy_system
    model, ref = small_model
    real = fipy_system.System.solve
    failures = {"left": 2}

    def failing(self, solver, dt, masses, block=None, **kw):
        if block is None and failures["left"] > 0:
            failures["left"] -= 1
            raise RuntimeError("singular matrix (simulated)")
        return real(self, solver, dt, masses, block=block, **kw)

    monkeypatch.setattr(fipy_system.System, "solve", failing)
    out = fipy_engine.fipy_pseudo_transient(model, model.rest_state())
    assert failures["left"] == 0 and out["segregated_steps"] >= fipy_engine.SEGREGATED_STEPS
    assert out["converged"], out["message"]
    assert out["ev"].S == pytest.approx(ref.S, rel=1e-7)


def test_fipy_engine_converges_in_a_bed_that_fills_the_gap():
    """Fig. 7's slow wall: no fast flow, the bed reaches the fixed wall, whose flux enters the sweeps."""
    sc = Planar(h=7.0, V=0.0015, g=0.24)
    a, b = solve_transient(sc), solve_transient(sc, engine="fipy")
    assert a.success and b.success, (a.message, b.message)
    assert a.delta == b.delta == 0.0 and abs(b.S / a.S - 1.0) <= 1e-4
    np.testing.assert_allclose(np.log(b.T), np.log(a.T), atol=1e-6)


def test_fipy_engine_warm_started_from_the_numpy_state_needs_few_steps(both):
    a, _ = both
    c = solve_transient(a.scene, engine="fipy", initial=a, **SMALL)
    assert c.success and c.info["steps"] <= 2, c.message
    assert c.S == pytest.approx(a.S, rel=1e-9)


@pytest.mark.parametrize("budget,words", [(dict(max_steps=3), "after 3 steps"),
                                          (dict(max_seconds=1e-3), "time budget")])
def test_fipy_engine_is_bounded_and_says_why(budget, words):
    res = solve_transient(Planar(h=10.0, V=1.0), engine="fipy", **SMALL, **budget)
    assert res.success is False and res.status == 1
    assert "not converged" in res.message and words in res.message
    assert res.info["steps"] <= 3
    assert math.isfinite(res.S) and math.isfinite(res.delta)
    assert np.all(np.isfinite(res.u)) and np.all(np.isfinite(res.T))


def test_the_time_budget_ends_a_run_with_its_reason_and_progress_is_logged(caplog, monkeypatch):
    """The engine's own wall-time budget (max_seconds) and a progress line at INFO level."""
    import logging
    monkeypatch.setattr(fipy_engine, "PROGRESS_SECONDS", 0.0)
    with caplog.at_level(logging.INFO, logger="granflow.solvers.transient.fipy_engine"):
        res = solve_transient(Planar(h=10.0, V=1.0), engine="fipy", max_steps=4, **SMALL)
    lines = [r.getMessage() for r in caplog.records if r.name.endswith("fipy_engine")]
    assert len(lines) == res.info["steps"] == 4
    assert lines[-1].startswith("FiPy engine: step 4, relative residual") and "budget" in lines[-1]
    res = solve_transient(Planar(h=10.0, V=1.0), engine="fipy", max_seconds=1e-3, **SMALL)
    assert not res.success and res.status == 1
    assert "time budget of 0.001 s ran out" in res.message
    assert granflow.solvers.TransientOptions(engine="fipy").max_seconds == \
        granflow.solvers.TransientOptions.FIPY_MAX_SECONDS


def test_a_term_without_a_fipy_form_is_refused_by_name():
    """A term written for NumPy alone: the FiPy engine says which, and does not drop it silently."""
    from granflow.solvers.transient import Term

    class NumpyOnly(Term):
        balance = "energy"
        name = "numpy-only sink"

        def numpy(self, a):
            a.add_source("energy", -1e-9 * a.T)

    assert NumpyOnly().has_numpy and not NumpyOnly().has_fipy
    res = solve_transient(Planar(h=10.0, V=1.0), engine="fipy", terms=[NumpyOnly()], **SMALL)
    assert not res.success and "numpy-only sink" in res.message and "no FiPy form" in res.message
    assert solve_transient(Planar(h=10.0, V=1.0), terms=[NumpyOnly()], **SMALL).success


def test_physical_mode_is_refused_by_the_fipy_engine():
    with pytest.raises(ValueError, match="engine = 'fipy'"):
        solve_transient(Planar(), engine="fipy", mode="physical")


def test_the_cli_takes_the_engine_and_its_time_budget(capsys):
    code = cli_main(["solve", "planar", "--h", "10", "--V", "0.1", "--method", "transient",
                     "--engine", "fipy", "--max-steps", "2", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 1 and not out["success"] and "not converged" in out["message"]
    assert out["info"]["engine"] == "fipy" and out["info"]["sweeps"] == out["info"]["steps"] == 2
    code = cli_main(["solve", "planar", "--h", "10", "--V", "0.1", "--method", "transient",
                     "--engine", "fipy", "--max-seconds", "0.001", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 1 and "time budget" in out["message"]


def test_fipy_is_configured_without_touching_the_environment():
    """Importing the solver sets no FIPY_SOLVERS; a user's choice is what FiPy loads."""
    code = ("import os, granflow.solvers.transient as t, fipy.solvers as s; "
            "from granflow.solvers.transient.fipy_terms import linear_solver; "
            "print(os.environ.get('FIPY_SOLVERS'), s.solver_suite, type(linear_solver()).__module__)")
    env = {k: v for k, v in __import__("os").environ.items() if k != "FIPY_SOLVERS"}
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True,
                         text=True, env=env, check=True).stdout.split()
    assert out[0] == "None"
    assert out[2].startswith(f"fipy.solvers.{out[1]}")
    assert type(linear_solver()).__module__.startswith(f"fipy.solvers.{solver_suite()}")
    assert granflow.solvers.METHODS["transient"].options.CHOICES["engine"] == ("numpy", "fipy")


def test_add_a_term_example(monkeypatch, tmp_path, capsys):
    """The example's FiPy-only term, checked against the same term assembled by NumPy."""
    monkeypatch.setenv("GRANFLOW_QUICK", "1")
    monkeypatch.setenv("GRANFLOW_OUTPUT", str(tmp_path))
    ns = runpy.run_path(str(EXAMPLES / "add_a_term.py"), run_name="__main__")
    assert (tmp_path / "add_a_term.png").stat().st_size > 1000
    assert "engine='fipy'" in ns["refused"] and "side-wall dissipation" in capsys.readouterr().out
    plain, (r,) = ns["plain"], ns["results"]
    res, W = r["res"], r["W"]
    assert plain.success and res.success, (plain.message, res.message)
    assert res.delta < plain.delta and res.S > plain.S           # the walls cool the fast flow

    class WithNumpy(ns["SideWallDissipation"]):
        def numpy(self, a):            # the same sink, assembled by NumPy
            m = a.m
            a.add_source("energy", -self.K * a.switch.fast_frac * m.p_c * np.sqrt(a.T))

    sc = res.scene
    by_numpy = solve_transient(sc, terms=[WithNumpy(W, sc.material)], initial=res, **ns["MESH"])
    assert by_numpy.success, by_numpy.message
    assert abs(by_numpy.delta - res.delta) <= 1e-3 * max(res.delta, 1.0)
    assert abs(by_numpy.S / res.S - 1.0) <= 1e-4
