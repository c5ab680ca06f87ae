"""branch(out=..., callback=...): each point written as found, resumed after an interruption;
the granflow branch command's --out, --progress and kill -9 resume."""

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import granflow as gf
from granflow.studies import branch

SCENE = gf.Annular()
RANGE = (0.36, 0.42)


def _rows(path):
    """The point rows of a branch file (its header row and '#' lines left out)."""
    lines = [ln for ln in path.read_text().splitlines() if ln and not ln.startswith("#")]
    return lines[1:]


def _log_entries(path):
    return sum(ln.startswith("# log ") for ln in path.read_text().splitlines()) - 1


@pytest.fixture(scope="module")
def reference():
    return branch(SCENE, *RANGE)


def _same(a, b, tol=0.0):
    assert len(a) == len(b)
    for name in ("value", "V", "delta", "S"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=tol)
    assert list(a.branch) == list(b.branch) and list(a.segment) == list(b.segment)
    assert [f.kind for f in a.folds] == [f.kind for f in b.folds]


def test_each_point_is_in_the_file_when_reported_and_the_result_is_unchanged(tmp_path, reference):
    out = tmp_path / "b.csv"
    seen = []

    def cb(point):
        seen.append((point["kind"], point["V"], len(_rows(out))))

    b = branch(SCENE, *RANGE, out=out, callback=cb)
    _same(b, reference)                           # bit for bit: out= changes nothing
    assert [f.to_dict() for f in b.folds] == [f.to_dict() for f in reference.folds]
    assert [n for _, _, n in seen] == list(range(1, len(seen) + 1))
    assert len(seen) == len(b) and {k for k, _, _ in seen} >= {"point", "fold"}
    # at the end the file is the table of to_csv, followed by the log
    table = out.read_text().split("# log ")[0]
    assert table == b.csv_text()


def test_rerun_reads_everything_back(tmp_path, reference):
    out = tmp_path / "b.csv"
    branch(SCENE, *RANGE, out=out)
    n_log = _log_entries(out)
    again = branch(SCENE, *RANGE, out=out)
    assert again.info["solves"] == 0 and again.info["replayed"] == n_log
    _same(again, reference)
    assert again.to_dict() | {"seconds": 0} == reference.to_dict() | {"seconds": 0, "bvp_solves": 0}


def test_interrupted_trace_resumes_where_it_stopped(tmp_path, reference):
    out = tmp_path / "b.csv"
    n = []

    def stop_at_6(point):
        n.append(point)
        if len(n) == 6:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        branch(SCENE, *RANGE, out=out, callback=stop_at_6)
    assert len(_rows(out)) == 6                   # the six points found are on disk
    n_log = _log_entries(out)
    resumed = []
    b = branch(SCENE, *RANGE, out=out, callback=resumed.append)
    assert b.info["replayed"] == n_log            # every logged solve read back, none redone
    assert b.info["solves"] < reference.info["solves"]
    # the points read back come first (the six written, and any whose solve was logged)
    flags = [p["resumed"] for p in resumed]
    k = flags.index(False)
    assert k >= 6 and not any(flags[k:])
    # the trace resumes from a cold solve: the same points within the solver's round-off
    _same(b, reference, tol=1e-9)
    fb, fr = b.fold_points[0], reference.fold_points[0]
    assert abs(fb.V - fr.V) <= max(fb.accuracy, fr.accuracy, 1e-12)


def test_verdicts_are_logged_and_read_back(tmp_path):
    out = tmp_path / "s.csv"
    b = branch(SCENE, 0.38, 0.40, max_step=0.1, probe=0, stability=True, out=out)
    assert b.info["stability_seconds"] > 0
    again = branch(SCENE, 0.38, 0.40, max_step=0.1, probe=0, stability=True, out=out)
    assert again.info["solves"] == 0 and again.info["stability_seconds"] == 0
    np.testing.assert_array_equal(again.stable, b.stable)
    np.testing.assert_array_equal(again.growth_rate, b.growth_rate)
    assert [v["verdict"] for v in again.info["stability"]] == \
        [v["verdict"] for v in b.info["stability"]]


def test_a_file_of_other_arguments_or_no_branch_is_refused(tmp_path):
    out = tmp_path / "b.csv"
    branch(SCENE, 0.38, 0.40, probe=0, out=out)
    before = out.read_text()
    with pytest.raises(ValueError, match="other arguments.*p_max"):
        branch(SCENE, 0.38, 0.41, probe=0, out=out)
    assert out.read_text() == before              # untouched
    other = tmp_path / "data.csv"
    other.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="not the file of a granflow branch"):
        branch(SCENE, 0.38, 0.40, out=other)
    with pytest.raises(ValueError, match="out"):
        branch(SCENE, 0.38, 0.40, out=str(tmp_path))
    with pytest.raises(ValueError, match="callback"):
        branch(SCENE, 0.38, 0.40, callback=3)


# -- the command line -------------------------------------------------------------------------

def _main(argv, stderr=None):
    from granflow import cli
    out, err = io.StringIO(), stderr or io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main(argv)
    return rc, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("path", ["/proc/x.csv", "", "DIR"])
def test_cli_unwritable_out_exits_2_before_any_solve(path, tmp_path, monkeypatch):
    module = sys.modules["granflow.studies.branches.branch"]
    calls = []
    monkeypatch.setattr(module, "branch", lambda *a, **k: calls.append(a))
    path = str(tmp_path) if path == "DIR" else path
    rc, out, err = _main(["branch", "annular", "--V-min", "0.3", "--V-max", "3", "--out", path])
    assert rc == 2 and calls == [] and out == ""
    assert "--out" in err and "cannot be written" in err and err.count("\n") == 1


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_cli_progress_on_a_terminal_only(tmp_path):
    argv = ["branch", "planar", "--V-min", "0.43", "--V-max", "0.44", "--no-stability", "--json"]
    rc, out, err = _main(argv, stderr=_Tty())
    assert rc == 0
    n = len(json.loads(out)["points"])
    assert err.count("\rgranflow branch: ") == n and f"{n} points" in err and err.endswith("\n")
    rc, out, err = _main(argv)
    assert rc == 0 and err == ""


def test_cli_killed_run_resumes_from_out(tmp_path):
    """kill -9 in the middle of `granflow branch --out`, then the same command again."""
    out = tmp_path / "k.csv"
    argv = [sys.executable, "-m", "granflow", "branch", "planar", "--V-min", "0.3", "--V-max",
            "1", "--no-stability", "--json", "--out", str(out)]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    root = os.path.dirname(os.path.dirname(os.path.abspath(gf.__file__)))
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if out.exists() and len(_rows(out)) >= 5:      # of 29: the delta = 0 ones, then fast
                break
            time.sleep(0.01)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    if proc.returncode != -signal.SIGKILL:
        pytest.fail(f"the command ended before it could be killed (exit {proc.returncode})")
    found = _rows(out)
    assert 5 <= len(found) < 29
    rerun = subprocess.run(argv, capture_output=True, text=True, timeout=120, env=env)
    assert rerun.returncode == 0, rerun.stderr
    d = json.loads(rerun.stdout)
    assert d["read_back"] >= len(found)           # the logged solves were not redone
    ref = branch(gf.Planar(), 0.3, 1.0)
    assert len(d["points"]) == len(ref)
    np.testing.assert_allclose([p["delta"] for p in d["points"]], ref.delta, atol=1e-9, rtol=0)
    assert len(d["folds"]) == 1 == len(ref.fold_points)
