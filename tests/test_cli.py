"""The command line: ``granflow solve`` against the library, exit codes, bad input."""

from __future__ import annotations

import argparse
import csv
import importlib
import json
import math
import os
import re
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import granflow
from granflow import cli
from granflow.cli import common

ROOT = Path(__file__).resolve().parents[1]

REQUIRED_KEYS = {"success", "status", "message", "method", "delta", "S", "u_wall", "nu_wall",
                 "T_wall", "seconds", "h", "V", "g"}


def run_cli(capsys, *argv):
    """Run the CLI in-process; return (exit code, stdout, stderr)."""
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_json(out: str) -> dict:
    """stdout must hold exactly one JSON object and nothing else."""
    obj = json.loads(out)  # raises on trailing text or several objects
    assert isinstance(obj, dict)
    assert out.strip().count("\n") == 0
    return obj


# --------------------------------------------------------------------------- JSON vs library
@pytest.fixture(scope="module")
def planar_v1():
    return granflow.solve(granflow.Planar(V=1.0), method="bvp")


def test_json_keys_and_values_match_the_library(capsys, planar_v1):
    code, out, err = run_cli(capsys, "solve", "planar", "--V", "1", "--json")
    assert code == 0, err
    obj = one_json(out)
    assert REQUIRED_KEYS <= set(obj)
    ref = planar_v1
    assert ref.success
    assert obj["success"] is True and obj["status"] == 0 and obj["method"] == "bvp"
    for key in ("delta", "S", "u_wall", "nu_wall", "T_wall"):
        assert obj[key] == pytest.approx(getattr(ref, key), rel=1e-9, abs=1e-14), key
    # the paper's planar geometry, V from the flag
    assert (obj["h"], obj["V"], obj["g"]) == (70.0, 1.0, 0.05)
    assert obj["seconds"] > 0
    assert obj["version"] == granflow.__version__
    assert err == ""


def test_defaults_are_the_papers(capsys):
    """No flags: planar sec. 2.3 set, h = 70, V = 2, g = 0.05 (values from the paper's text)."""
    code, out, _ = run_cli(capsys, "solve", "planar", "--json")
    obj = one_json(out)
    assert code == 0
    assert (obj["h"], obj["V"], obj["g"]) == (70.0, 2.0, 0.05)
    assert (obj["e"], obj["eps"], obj["nu_c"], obj["nu_E"]) == (0.9, 0.7, 0.587, 0.58)
    assert obj["psi"] == pytest.approx(math.pi / 6, rel=1e-15)
    assert obj["B"] == pytest.approx(math.pi / (12 * math.sqrt(2)), rel=1e-15)
    assert (obj["correlation_length"], obj["interface_L"], obj["bed_flux"]) == \
        ("printed", "fast", "paper")
    # the sanity anchor for this case
    assert obj["delta"] == pytest.approx(7.41, abs=0.01)
    assert obj["S"] == pytest.approx(0.4366, abs=1e-4)


def test_annular_defaults_and_no_gravity(capsys):
    code, out, _ = run_cli(capsys, "solve", "annular", "--json")
    obj = one_json(out)
    assert code == 0
    assert obj["scene"] == "annular"
    assert (obj["h"], obj["V"], obj["g"]) == (50.0, 2.5, 0.0)
    assert (obj["e"], obj["eps"], obj["nu_c"], obj["nu_E"]) == (0.7, 0.5, 0.587, 0.58)
    ref = granflow.solve(granflow.Annular())
    assert obj["delta"] == pytest.approx(ref.delta, rel=1e-9)
    assert obj["S"] == pytest.approx(ref.S, rel=1e-9)


def test_material_and_model_options_reach_the_solver(capsys):
    argv = ["solve", "planar", "--V", "0.2", "--e", "0.8", "--eps", "0.6", "--nu-c", "0.6",
            "--nu-E", "0.59", "--psi", "pi/4", "--B", "0.3", "--h", "40", "--g", "0.1",
            "--correlation-length", "floor", "--interface-L", "bed", "--bed-flux", "continuous",
            "--json"]
    code, out, err = run_cli(capsys, *argv)
    obj = one_json(out)
    mat = granflow.PLANAR_PAPER.replace(e=0.8, eps=0.6, nu_c=0.6, nu_E=0.59, psi=math.pi / 4,
                                        B=0.3)
    opts = granflow.ModelOptions(correlation_length="floor", interface_L="bed",
                                 bed_flux="continuous")
    ref = granflow.solve(granflow.Planar(h=40, V=0.2, g=0.1, material=mat, options=opts))
    assert code == (0 if ref.success else 1), err
    assert (obj["e"], obj["eps"], obj["nu_c"], obj["nu_E"], obj["B"]) == (0.8, 0.6, 0.6, 0.59, 0.3)
    assert obj["psi"] == pytest.approx(math.pi / 4, rel=1e-15)
    assert (obj["h"], obj["V"], obj["g"]) == (40.0, 0.2, 0.1)
    assert (obj["correlation_length"], obj["interface_L"], obj["bed_flux"]) == \
        ("floor", "bed", "continuous")
    assert obj["success"] == ref.success
    assert obj["delta"] == pytest.approx(ref.delta, rel=1e-9, abs=1e-14)
    assert obj["S"] == pytest.approx(ref.S, rel=1e-9)


def test_no_fast_flow_state(capsys):
    """Below the onset the bed reaches the wall: delta = 0, still a success."""
    code, out, _ = run_cli(capsys, "solve", "planar", "--V", "0.2", "--json")
    obj = one_json(out)
    assert code == 0 and obj["success"] is True
    assert obj["delta"] == 0.0
    assert obj["S"] > 0


def test_human_readable_table(capsys, planar_v1):
    code, out, err = run_cli(capsys, "solve", "planar", "--V", "1")
    assert code == 0, err
    with pytest.raises(json.JSONDecodeError):
        json.loads(out)
    rows = dict(line.split(None, 1) for line in out.strip().splitlines())
    assert {"scene", "method", "outcome", "delta", "S", "u_wall", "nu_wall", "T_wall",
            "seconds"} <= set(rows)
    assert float(rows["delta"].split()[0]) == pytest.approx(planar_v1.delta, rel=1e-5)
    assert float(rows["S"].split()[0]) == pytest.approx(planar_v1.S, rel=1e-5)
    assert rows["outcome"].startswith("converged")


# --------------------------------------------------------------------------- profile CSV
def read_profile(path):
    with open(path, newline="") as fh:
        lines = [line for line in fh if not line.startswith("#")]
    rows = list(csv.reader(lines))
    return rows[0], np.array(rows[1:], dtype=float)


def test_profile_csv(capsys, tmp_path, planar_v1):
    path = tmp_path / "profile.csv"
    code, out, err = run_cli(capsys, "solve", "planar", "--V", "1", "--json",
                             "--profile", str(path))
    assert code == 0, err
    obj = one_json(out)
    assert obj["profile"] == str(path)
    header, data = read_profile(path)
    assert header == ["y", "u", "nu", "T", "Q"]
    ref = planar_v1
    assert data.shape == (ref.y.size, 5)
    for j, name in enumerate(header):
        np.testing.assert_allclose(data[:, j], getattr(ref, name), rtol=1e-12, atol=0, err_msg=name)
    y = data[:, 0]
    assert y[0] == 0.0 and y[-1] == pytest.approx(70.0)
    assert np.all(np.diff(y) > 0)


def test_profile_not_written_when_not_converged(capsys, tmp_path):
    path = tmp_path / "never.csv"
    code, out, err = run_cli(capsys, "solve", "planar", "--max-nodes", "50", "--json",
                             "--profile", str(path))
    assert code == 1
    assert not path.exists()
    assert "not written" in err
    assert one_json(out)["profile"] is None


def test_profile_into_missing_directory_is_bad_input(capsys, tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(granflow.solvers, "solve", lambda *a, **k: calls.append(a))
    code, out, err = run_cli(capsys, "solve", "planar", "--profile",
                             str(tmp_path / "missing" / "p.csv"))
    assert code == 2
    assert "--profile" in err and err.count("\n") == 1
    assert calls == []  # rejected before any solve
    assert out == ""


# --------------------------------------------------------------------------- exit 1
def test_not_converged_exits_1_and_says_why(capsys):
    """A node budget of 50 is too small for the planar case (the library agrees)."""
    ref = granflow.solve(granflow.Planar(), max_nodes=50)
    assert not ref.success
    code, out, err = run_cli(capsys, "solve", "planar", "--max-nodes", "50", "--json")
    assert code == 1
    obj = one_json(out)
    assert obj["success"] is False
    assert obj["status"] == ref.status != 0
    assert obj["message"] == ref.message and obj["message"]
    # nothing non-finite passed off as an answer: strict JSON, unknowns are null
    assert obj["delta"] is None and obj["S"] is None


def test_not_converged_table(capsys):
    code, out, _ = run_cli(capsys, "solve", "planar", "--max-nodes", "50")
    assert code == 1
    rows = dict(line.split(None, 1) for line in out.strip().splitlines())
    assert rows["outcome"].startswith("NOT CONVERGED")
    assert "delta" not in rows and "S" not in rows  # no numbers passed off as an answer


# --------------------------------------------------------------------------- exit 2
BAD_INPUTS = [
    (("planar", "--h", "-5"), r"\bh = -5"),
    (("annular", "--h", "-1"), r"\bh = -1"),
    (("planar", "--h", "0"), r"\bh = 0"),
    (("planar", "--V", "0"), r"\bV = 0"),
    (("annular", "--V", "-2"), r"\bV = -2"),
    (("planar", "--V", "nan"), r"\bV = nan"),
    (("planar", "--e", "1"), r"\be = 1"),
    (("annular", "--e", "1.2"), r"\be = 1.2"),
    (("planar", "--eps", "1"), r"\beps = 1"),
    (("annular", "--eps", "1.5"), r"\beps = 1.5"),
    (("planar", "--nu-E", "0.6"), r"\bnu_E = 0.6"),
    (("annular", "--nu-E", "0.587"), r"\bnu_E = 0.587"),
    (("planar", "--nu-c", "0.57"), r"\bnu_E = 0.58"),  # nu_E >= nu_c
    (("planar", "--psi", "0"), r"\bpsi = 0"),
    (("planar", "--psi", "-0.1"), r"\bpsi = -0.1"),
    (("annular", "--psi", "1.6"), r"\bpsi = 1.6"),
    (("planar", "--B", "0"), r"\bB = 0"),
    (("planar", "--g", "-1"), r"\bg = -1"),
    (("annular", "--g", "0.05"), r"--g\b"),
    (("annular", "--g", "0"), r"--g\b"),
    (("planar", "--method", "foo"), r"--method"),
    (("planar", "--method", "fd"), r"--method"),
    (("planar", "--h", "abc"), r"--h\b"),
    (("planar", "--correlation-length", "bogus"), r"--correlation-length"),
    (("planar", "--bed-flux", "x"), r"--bed-flux"),
    (("planar", "--interface-L", "x"), r"--interface-L"),
    (("annular", "--shear-rate", "x"), r"--shear-rate"),
    (("annular", "--pressure", "x"), r"--pressure"),
    (("planar", "--bed-energy", "x"), r"--bed-energy"),
    (("planar", "--correlation-prefactor", "3J"), r"--correlation-prefactor"),
    (("planar", "--bed-energy", "kinetic", "--bed-flux", "continuous"), r"bed_flux = 'continuous'"),
    (("annular", "--method", "transient", "--engine", "fipy", "--mode", "physical"), r"mode"),
    (("planar", "--regime", "none"), r"--regime"),
    (("planar", "--h", "-inf"), r"\bh = -inf"),
    (("planar", "--V", "-1e3"), r"\bV = -1000"),
    (("planar", "--profile", "/proc/x.csv"), r"--profile = '/proc/x.csv' cannot be written"),
    (("planar", "--profile", ""), r"--profile = '' cannot be written"),
    (("planar", "--tol", "1"), r"\btol = 1"),
    (("planar", "--max-nodes", "0"), r"--max-nodes"),
    (("cylinder",), r"scene"),
    ((), r"scene"),
]


@pytest.mark.parametrize("argv, pattern", BAD_INPUTS, ids=[" ".join(a) or "none" for a, _ in BAD_INPUTS])
def test_bad_input_exits_2_with_one_line(capsys, argv, pattern):
    code, out, err = run_cli(capsys, "solve", *argv, "--json")
    assert code == 2
    assert out == ""  # no JSON, no table: nothing that looks like a result
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err
    assert re.search(pattern, err), err


@pytest.mark.parametrize("flag, value", [("--h", "-5"), ("--V", "0"), ("--e", "1"), ("--eps", "1"),
                                         ("--nu-E", "0.6"), ("--psi", "2")])
def test_range_messages_give_value_and_allowed_range(capsys, flag, value):
    code, _, err = run_cli(capsys, "solve", "planar", flag, value)
    assert code == 2
    assert "allowed" in err and re.search(r"[\[(][-0-9.e]+, [-0-9.e]+[\])]", err), err


def test_unknown_command_and_no_command(capsys):
    assert run_cli(capsys, "dance")[0] == 2
    code, _, err = run_cli(capsys)
    assert code == 2 and err.count("\n") == 1


# --------------------------------------------------------------------------- transient method
def test_broken_installation_is_an_internal_error(capsys, monkeypatch):
    """FiPy is a hard dependency: a transient solver that cannot be imported is a bug (exit 3,
    one line), never a fake result or a usage error."""
    monkeypatch.setitem(sys.modules, "granflow.solvers.transient", None)
    code, out, err = run_cli(capsys, "solve", "annular", "--method", "transient", "--json")
    assert code == 3 and out == ""
    assert "internal error" in err and err.count("\n") == 1


def test_solve_help_defaults_come_from_the_options_classes(capsys):
    from granflow.solvers import BVPOptions, TransientOptions
    code, out, _ = run_cli(capsys, "solve", "--help")
    assert code == 0
    text = " ".join(out.split())
    assert f"bvp default {BVPOptions().tol:g}; transient default {TransientOptions().tol:g}" in text
    assert f"bvp default {BVPOptions().tol:g}" == "bvp default 1e-06"
    assert f"(default {BVPOptions().max_nodes})" in text
    steps = TransientOptions.MAX_STEPS
    assert (f"(default {steps['pseudo']} pseudo, {steps['physical']} physical; "
            f"{TransientOptions.FIPY_MAX_STEPS} with --engine fipy)") in text
    assert "--mode {pseudo,physical}" in out


def _stub_transient(monkeypatch, calls_back=False):
    """Replace the transient solver by a stub that records its arguments."""
    seen = {}

    def fake_solve_transient(scene, **options):
        seen["scene"], seen["options"] = scene, dict(options)
        if calls_back and options.get("callback") is not None:
            for step in (1, 2):
                options["callback"](dict(step=step, dt=0.1, residual=10.0 ** -step,
                                         delta=1.5, S=0.5))
        res = granflow.solve(scene, method="bvp")
        res.method = "transient"
        return res

    fake = types.ModuleType("granflow.solvers.transient")
    fake.solve_transient = fake_solve_transient
    monkeypatch.setitem(sys.modules, "granflow.solvers.transient", fake)
    monkeypatch.setattr(granflow.solvers, "transient", fake, raising=False)
    return seen


def test_transient_goes_through_granflow_solve(capsys, monkeypatch):
    """--method transient calls granflow.solve(scene, method="transient") (solver stubbed)."""
    seen = _stub_transient(monkeypatch)
    code, out, err = run_cli(capsys, "solve", "annular", "--V", "1", "--h", "30",
                             "--method", "transient", "--json")
    assert code == 0, err
    obj = one_json(out)
    assert obj["method"] == "transient"
    assert isinstance(seen["scene"], granflow.Annular)
    assert (seen["scene"].h, seen["scene"].V) == (30.0, 1.0)
    assert seen["options"] == {}  # not a TTY: no progress callback, no options


def test_transient_options_and_progress(capsys, monkeypatch):
    seen = _stub_transient(monkeypatch, calls_back=True)
    code, out, err = run_cli(capsys, "solve", "planar", "--V", "0.2", "--method", "transient",
                             "--tol", "1e-7", "--max-steps", "7", "--n-cells", "50",
                             "--mode", "physical", "--progress", "--json")
    assert code == 0, err
    options = seen["options"]
    callback = options.pop("callback")
    assert callable(callback)
    assert options == dict(tol=1e-7, max_steps=7, n_cells=50, mode="physical")
    one_json(out)  # the progress goes to stderr, stdout stays one JSON object
    assert "step 2" in err and "residual 1.00e-02" in err and err.endswith("\n")


@pytest.mark.parametrize("argv, flag", [
    (("--method", "transient", "--max-nodes", "100"), "--max-nodes"),
    (("--method", "transient", "--bed-points", "10"), "--bed-points"),
    (("--mode", "physical"), "--mode"),
    (("--max-steps", "3"), "--max-steps"),
    (("--n-cells", "30"), "--n-cells"),
    (("--method", "transient", "--mode", "fast"), "--mode"),
])
def test_solver_options_of_the_other_method_are_rejected(capsys, argv, flag):
    code, out, err = run_cli(capsys, "solve", "planar", *argv)
    assert code == 2 and out == ""
    assert flag in err and err.count("\n") == 1


def test_real_transient_budget_exhausted_exits_1(capsys):
    """With a budget of 2 steps the transient solver cannot converge: exit 1, JSON says why."""
    code, out, err = run_cli(capsys, "solve", "planar", "--method", "transient",
                             "--max-steps", "2", "--json")
    assert code == 1, err
    obj = one_json(out)
    assert obj["success"] is False and obj["status"] != 0 and obj["message"]
    assert obj["method"] == "transient"


# --------------------------------------------------------------------------- pattern
def test_command_modules_follow_the_pattern():
    parser, runners = cli.build_parser()
    assert "solve" in cli.COMMANDS
    for name in cli.COMMANDS:
        module = importlib.import_module(f"granflow.cli.{name}")
        assert callable(module.add_parser) and callable(module.run), name
        assert module.run in runners.values(), name
    assert runners["solve"] is importlib.import_module("granflow.cli.solve").run


def test_number_parser():
    assert common.number("0.5") == 0.5
    assert common.number("pi/6") == pytest.approx(math.pi / 6)
    assert common.number("2pi/3") == pytest.approx(2 * math.pi / 3)
    assert common.number("0.5*pi") == pytest.approx(math.pi / 2)
    assert common.number("pi") == pytest.approx(math.pi)
    for bad in ("abc", "pi/0", "pi/", "1/2", ""):
        with pytest.raises(argparse.ArgumentTypeError, match="not a number"):
            common.number(bad)


# --------------------------------------------------------------------------- a real process
def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_process_exit_codes():
    """The exit codes reach the shell (python -m granflow)."""
    bad = subprocess.run([sys.executable, "-m", "granflow", "solve", "planar", "--h", "-5"],
                         capture_output=True, text=True, env=_env(), stdin=subprocess.DEVNULL,
                         timeout=120)
    assert bad.returncode == 2
    assert bad.stdout == "" and bad.stderr.count("\n") == 1 and "h = -5" in bad.stderr
    ok = subprocess.run([sys.executable, "-m", "granflow", "solve", "planar", "--V", "0.2",
                         "--json"], capture_output=True, text=True, env=_env(),
                        stdin=subprocess.DEVNULL, timeout=120)
    assert ok.returncode == 0, ok.stderr
    assert one_json(ok.stdout)["delta"] == 0.0


# --------------------------------------------------------------------------- issue 13
def test_unwritable_profile_is_refused_before_any_solve(capsys, monkeypatch):
    calls = []
    monkeypatch.setattr(granflow.solvers, "solve", lambda *a, **k: calls.append(a))
    for path in ("/proc/x.csv", ""):
        code, out, err = run_cli(capsys, "solve", "planar", "--profile", path)
        assert code == 2 and out == "" and err.count("\n") == 1
    assert calls == []


def test_checking_a_profile_path_leaves_no_file(capsys, tmp_path):
    path = tmp_path / "p.csv"
    common.check_output_path("--profile", str(path))
    assert not path.exists()
    path.write_text("kept")
    common.check_output_path("--profile", str(path))
    assert path.read_text() == "kept"


def test_unknown_argument_is_reported_by_the_subcommand(capsys):
    code, out, err = run_cli(capsys, "solve", "planar", "--bogus", "1")
    assert code == 2 and out == ""
    assert err.startswith("granflow solve: error: unrecognized arguments: --bogus 1")


def test_strong_gravity_exits_0_or_1_never_2(capsys):
    code, out, _ = run_cli(capsys, "solve", "planar", "--g", "20", "--json")
    assert code in (0, 1)
    assert one_json(out)["success"] is (code == 0)


def test_variant_flags_reach_the_solver_and_the_json(capsys):
    code, out, err = run_cli(capsys, "solve", "annular", "--shear-rate", "curvilinear",
                             "--pressure", "centrifugal", "--bed-energy", "kinetic",
                             "--correlation-prefactor", "2J", "--json")
    assert code == 0, err
    obj = one_json(out)
    opt = granflow.ModelOptions(shear_rate="curvilinear", pressure="centrifugal",
                                bed_energy="kinetic", correlation_prefactor="2J")
    ref = granflow.solve(granflow.Annular(options=opt))
    for key in ("shear_rate", "pressure", "bed_energy", "correlation_prefactor"):
        assert obj[key] == getattr(opt, key)
    assert obj["delta"] == pytest.approx(ref.delta, rel=1e-9) and obj["regime"] == "bed"
    code, out, _ = run_cli(capsys, "solve", "planar", "--h", "3", "--V", "5", "--json")
    assert code == 0 and one_json(out)["regime"] == "no-bed"
    code, out, _ = run_cli(capsys, "solve", "--help")
    for flag in ("--shear-rate", "--pressure", "--bed-energy", "--correlation-prefactor",
                 "--regime"):
        assert flag in out
