"""Accepted input that crashed, files lost or left unreadable, and answers the BVP missed (issue 22).

Each test failed before its fix: a sweep emptied a file it had not written;
the transient method raised "math domain error" where T underflows below a
deep bed, refused its own coarser level as ``initial`` there, and divided by a
vanishing wall pressure under the centrifugal pressure at a fast wall; a full
disk ended in an internal error without the result; the BVP found no state
without bed for a nearly elastic gas.
"""

import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import granflow
from granflow.studies import SerialExecutor, read_sweep, sweep
from granflow.studies.sweeps import io as sweep_io


def _square(point):
    return {"y": point["x"] ** 2}


# -- 1. a sweep never truncates a file it did not write ------------------------------------

@pytest.mark.parametrize("name,text", [
    ("mine.csv", "a,b\n1,2\n3,4\n"),                          # a user's own table
    ("branch.csv", "# granflow branch, format 2\n# log signature {} 00000000\nV,delta\n1,2\n"),
    ("mine.jsonl", '{"x": 1}\n{"x": 2}\n'),                    # JSON lines, not a sweep's
    ("half.csv", "no newline at the end"),
])
def test_sweep_refuses_a_file_it_did_not_write(tmp_path, name, text):
    out = tmp_path / name
    out.write_text(text)
    with pytest.raises(ValueError, match="out = .* is not a sweep file"):
        sweep(_square, [{"x": 1}, {"x": 2}], out, executor=SerialExecutor())
    with pytest.raises(ValueError, match="is not a sweep file"):
        read_sweep(out)
    assert out.read_text() == text               # left as it was


def test_sweep_still_resumes_its_own_file_with_a_broken_line(tmp_path):
    out = tmp_path / "s.csv"
    res = sweep(_square, [{"x": 1}, {"x": 2}], out, executor=SerialExecutor())
    assert res.complete
    with open(out, "a") as fh:
        fh.write('"{""x"":3}",3,9,,,deadbeef\n')    # a line with a wrong checksum
    res = sweep(_square, [{"x": 1}, {"x": 2}, {"x": 3}], out, executor=SerialExecutor())
    assert res.dropped == 1 and res.resumed == 2 and res.computed == 1 and res.complete


# -- 5. write failures: one line, what is intact -------------------------------------------

def _read_only(monkeypatch):
    """Opening for writing fails as in a read-only directory (the tests may run as root)."""
    real = open

    def fake(path, mode="r", *args, **kwargs):
        if any(c in mode for c in "wax+"):
            raise PermissionError(13, "Permission denied", str(path))
        return real(path, mode, *args, **kwargs)
    monkeypatch.setattr(sweep_io, "open", fake, raising=False)


def test_complete_sweep_in_a_read_only_directory_needs_no_writing(tmp_path, monkeypatch):
    out = tmp_path / "s.jsonl"
    sweep(_square, [{"x": 1}, {"x": 2}], out, executor=SerialExecutor())
    before = out.read_text()
    _read_only(monkeypatch)
    res = sweep(_square, [{"x": 1}, {"x": 2}], out, executor=SerialExecutor())
    assert res.complete and res.resumed == 2 and res.computed == 0
    assert out.read_text() == before


def test_sweep_that_cannot_write_says_what_is_intact(tmp_path, monkeypatch):
    out = tmp_path / "s.csv"
    sweep(_square, [{"x": 1}], out, executor=SerialExecutor())
    before = out.read_text()
    _read_only(monkeypatch)
    with pytest.raises(OSError, match=r"could not write the sweep file to .*s\.csv "
                                      r"\(Permission denied\); the 1 records in it are intact"):
        sweep(_square, [{"x": 1}, {"x": 2}], out, executor=SerialExecutor())
    assert out.read_text() == before


def _limited(limit, code, cwd):
    """Run python code with a file-size limit of ``limit`` bytes (RLIMIT_FSIZE)."""
    wrapper = textwrap.dedent(f"""
        import resource, runpy, sys
        resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))
    """) + textwrap.dedent(code)
    return subprocess.run([sys.executable, "-c", wrapper], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


def test_solve_under_a_file_size_limit_prints_its_result_and_exits_4(tmp_path):
    prof = tmp_path / "p.csv"
    prof.write_text("an older profile\n")
    r = _limited(1000, f"""
        from granflow.cli import main
        sys.exit(main(["solve", "planar", "--profile", {str(prof)!r}]))
    """, tmp_path)
    assert r.returncode == 4
    assert "delta" in r.stdout and "converged" in r.stdout      # the result is printed
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "could not write the profile" in lines[0]
    assert "File too large" in lines[0] and "as it was" in lines[0]
    assert prof.read_text() == "an older profile\n"
    assert sorted(os.listdir(tmp_path)) == ["p.csv"]             # no temporary file left


def test_branch_under_a_file_size_limit_exits_4_and_resumes(tmp_path):
    out = tmp_path / "b.csv"
    argv = ["branch", "annular", "--V-min", "2", "--V-max", "2.5", "--out", str(out)]
    r = _limited(2500, f"""
        from granflow.cli import main
        sys.exit(main({argv!r}))
    """, tmp_path)
    assert r.returncode == 4, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "could not write" in lines[0] and "intact" in lines[0]
    assert 0 < out.stat().st_size <= 2500
    from granflow.cli import main
    assert main(argv + ["--json"]) == 0                          # a rerun resumes from it


def test_sweep_under_a_file_size_limit_raises_one_clear_oserror(tmp_path):
    r = _limited(600, """
        from granflow.studies import SerialExecutor, sweep
        def f(p):
            return {"y": "x" * 100}
        try:
            sweep(f, [{"x": i} for i in range(20)], "s.jsonl", executor=SerialExecutor())
        except OSError as exc:
            print(exc.strerror)
    """, tmp_path)
    assert "could not write point" in r.stdout and "File too large" in r.stdout
    assert "records before it are intact" in r.stdout
    recs = read_sweep(tmp_path / "s.jsonl")                      # what was written reads back
    assert 1 <= len(recs) < 20


# -- 2, 3. the transient method where T underflows below a deep bed --------------------------

@pytest.mark.parametrize("cls", [granflow.Planar, granflow.Annular])
def test_transient_at_a_fast_wall_in_a_wide_gap_returns_a_result(cls):
    # was ValueError("math domain error"): ln of T underflowed at the mesh's bottom face
    res = granflow.solve(cls(h=10000, V=999), method="transient", max_steps=3)
    assert not res.success and res.status in (1, 2) and "not converged" in res.message
    assert "after 3 steps" in res.message and "level dx_fine" in res.message   # not "after 0"
    assert np.all(np.isfinite(res.log_T)) and np.all(np.isfinite(res.u))


def test_transient_where_T_underflows_agrees_with_the_bvp():
    # was "initial must be a SteadyState with finite, positive profiles" (its own coarse level)
    sc = granflow.Planar(h=10000, g=100)
    tr = granflow.solve(sc, method="transient")
    assert tr.success and "T underflows" in tr.message
    assert np.all(np.isfinite(tr.log_T)) and tr.T[0] == 0.0
    bv = granflow.solve(sc, method="bvp")
    assert bv.success
    assert abs(tr.delta - bv.delta) < max(1e-3 * bv.delta, 0.01)
    assert abs(tr.S - bv.S) < 1e-3 * bv.S
    again = granflow.solve(sc, method="transient", initial=tr, dx_fine=0.01)   # a warm start
    assert again.success


# -- 4. the centrifugal pressure at a fast wall ----------------------------------------------

def test_centrifugal_pressure_at_a_fast_wall_converges_like_the_bvp():
    # was ZeroDivisionError: from rest the wall pressure collapsed during the steps
    opts = granflow.ModelOptions(shear_rate="curvilinear", pressure="centrifugal")
    sc = granflow.Annular(V=50, options=opts)
    tr = granflow.solve(sc, method="transient")
    assert tr.success and tr.info["start"] == "uniform pressure"
    bv = granflow.solve(sc, method="bvp")
    assert bv.success
    assert abs(tr.delta - bv.delta) < 2e-3 * bv.delta
    assert abs(tr.S - bv.S) < 1e-3 * bv.S


# -- 8. the BVP's state without bed of a nearly elastic gas ----------------------------------

def test_bvp_finds_the_state_without_bed_at_eps_0999():
    sc = granflow.Annular(material=granflow.ANNULAR_PAPER.replace(eps=0.999))
    bv = granflow.solve(sc, method="bvp")
    assert bv.success and bv.info["regime"] == "no-bed" and bv.delta == sc.h
    tr = granflow.solve(sc, method="transient")
    assert tr.success and tr.info["regime"] == "no-bed"
    assert abs(tr.S - bv.S) < 1e-4 * bv.S
    warm = granflow.solve(sc, method="bvp", guess=tr)            # warm from the transient
    assert warm.success and abs(warm.S - bv.S) < 1e-6 * bv.S
    assert math.isfinite(warm.S)


# -- 12. help and messages -------------------------------------------------------------------

def test_help_states_each_engines_step_budget_and_the_resolution_checks(capsys):
    from granflow.cli import main
    from granflow.studies.stability.verdicts import SHARP_N
    main(["solve", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    opts = granflow.TransientOptions
    assert (f"default {opts.MAX_STEPS['pseudo']} pseudo, {opts.MAX_STEPS['physical']} physical; "
            f"{opts.FIPY_MAX_STEPS} with --engine fipy") in text
    main(["branch", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert f"default {SHARP_N}; each verdict's rate error compares N with 1.5 N" in text
    assert "--check-resolution repeats the verdict at 2 N" in text
    assert "sharp: twice the degree, 2 N with its own check at 3 N" in text


def test_sharp_checks_are_what_the_help_says():
    # each verdict compares n with 1.5 n; --check-resolution repeats it at 2 n
    from granflow.studies.stability.verdicts import SHARP_N, point_stability
    state = granflow.solve(granflow.Annular(V=2.5), method="bvp")
    out = point_stability(state, method="sharp", check_resolution=True)
    assert out["n"] == [SHARP_N, round(1.5 * SHARP_N)]
    assert out["resolution_2x"] == 2 * SHARP_N


def test_sweep_result_repr_is_short(tmp_path):
    res = sweep(_square, [{"x": i} for i in range(200)], tmp_path / "s.csv",
                executor=SerialExecutor())
    text = repr(res)
    assert len(text) < 400 and "records" not in text and "computed=200" in text


def test_verbose_transient_logs_progress_and_no_fipy_noise(monkeypatch, capsys):
    from granflow.cli import main
    from granflow.solvers.transient import solve as transient_solve
    monkeypatch.setattr(transient_solve._LoggedProgress, "every", 0.0)
    assert main(["solve", "planar", "--method", "transient", "-v"]) == 0
    err = capsys.readouterr().err
    assert "transient: step 1, relative residual" in err


def test_very_verbose_shows_granflow_alone():
    r = subprocess.run([sys.executable, "-m", "granflow", "solve", "planar", "--method",
                        "transient", "-vv"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert lines and all(" granflow." in ln for ln in lines), lines[:5]


# -- 10. the report leaves tracked files as they are and dates results by what they record ---

def _reporting():
    from pathlib import Path
    here = Path(__file__).resolve().parents[1] / "validation"
    if str(here) not in sys.path:
        sys.path.insert(0, str(here))
    import importlib

    from reporting import common, external
    return here, importlib.import_module("reporting.build"), common, external


def _in_git(here):
    r = subprocess.run(["git", "ls-files", "--error-unmatch", "report.md"], cwd=here,
                       capture_output=True, text=True)
    return r.returncode == 0


def test_report_dates_results_by_what_they_record(tmp_path):
    here, _, common, _ = _reporting()
    p = tmp_path / "r.json"
    p.write_text('{"written_utc": "2026-01-02 03:04 UTC", "x": 1}')
    os.utime(p, (0, 0))                                      # a file time of 1970
    assert common.written(p) == "2026-01-02 03:04 UTC"
    if not _in_git(here):
        pytest.skip("not a git checkout: no commit dates")
    stored = here / "results" / "stress_test.json"
    if subprocess.run(["git", "diff", "--quiet", "HEAD", "--", str(stored)], cwd=here).returncode:
        pytest.skip("the stored stress test is being rewritten in this checkout")
    assert common.written(stored).endswith("(commit date)")


def test_report_keeps_a_stored_example_figure_it_cannot_draw(tmp_path):
    here, build, common, external = _reporting()
    if not _in_git(here):
        pytest.skip("not a git checkout")
    stored = here / "figures" / "stability_decreasing_branch.png"
    before = stored.read_bytes()
    page = common.Page(tmp_path)
    external.copy_pngs(page, ("stabil",), (tmp_path / "absent",))   # no examples/output/
    assert page.figures == ["stability_decreasing_branch.png"]
    assert (tmp_path / "stability_decreasing_branch.png").read_bytes() == before
    assert "as stored with the report" in "".join(page.parts)
    # stale figures go, tracked ones stay
    (tmp_path / "stale.png").write_bytes(b"x")
    assert build.remove_stale(tmp_path, {"stability_decreasing_branch.png"}) == ["stale.png"]
    assert common.tracked(stored) and not common.tracked(tmp_path / "stale.png")
    assert stored.read_bytes() == before
