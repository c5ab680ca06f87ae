"""The examples and the validation report generator, on small settings.

The report generator runs in its quick mode into a temporary directory; the
examples run their compute part with one case (GRANFLOW_QUICK=1), and once as
``__main__`` to check that each writes its figure.
"""

import importlib.util
import re
import runpy
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
REPORT = ROOT / "validation" / "report.py"


def _load_report():
    spec = importlib.util.spec_from_file_location("granflow_validation_report", REPORT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    mod = _load_report()
    path = mod.build(out, quick=True)
    return mod, out, path.read_text()


def test_report_builds_every_section(quick_report):
    mod, out, text = quick_report
    assert mod.build.failures == []
    assert "This section failed" not in text


def test_report_has_every_figure_with_its_image(quick_report):
    mod, out, text = quick_report
    for n in (2, 3, 4, 5, 6, 7, 9, 10, 11):
        assert f"Fig. {n}" in text, f"Fig. {n} missing from the report"
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(images) >= 9
    for img in images:
        p = out / img
        assert p.is_file(), img
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", img


def test_report_states_machine_and_versions(quick_report):
    mod, out, text = quick_report
    import numpy
    import scipy
    assert numpy.__version__ in text and scipy.__version__ in text
    assert "CPU(s)" in text
    assert re.search(r"\d{4}-\d{2}-\d{2} \d{2}:\d{2} UTC", text)


def test_report_sections_present(quick_report):
    mod, out, text = quick_report
    for heading in ("## Claims of sections 2.3 and 3.3", "## Transcription choices",
                    "## Grid convergence and work-precision", "## Branches and stability",
                    "## Numerical stress test"):
        assert heading in text


def test_claims_table_marks(quick_report):
    mod, out, text = quick_report
    section = text.split("## Claims of sections 2.3 and 3.3")[1].split("\n## ")[0]
    rows = [r for r in section.splitlines() if r.startswith("| ") and "---" not in r][1:]
    # planar: onset, delta(V), delta(g), S(V), S(g), exponential bed, Fig. 7 (two);
    # annular: slip, exponential bed, concavity, delta(h, V), onset, delta maximum, S maximum
    assert len(rows) >= 15
    for r in rows:
        cells = [c.strip() for c in r.strip("|").split("|")]
        assert cells[2] in mod.MARKS, r
        assert re.search(r"\d", cells[3]), f"no numbers behind the mark: {r}"
    # the onset claims quote a computed threshold
    assert re.search(r"V < 0\.25 \| \w[\w ]* \| a threshold exists", section)


def test_report_claims_are_consistent_with_the_solver(quick_report):
    """The trend marks follow from independent solves at two points."""
    mod, out, text = quick_report
    import granflow
    a = granflow.solve(granflow.Planar(V=1.0))
    b = granflow.solve(granflow.Planar(V=3.0))
    row = next(r for r in text.splitlines() if "delta increases with V (h = 70" in r)
    assert ("| reproduced |" in row) == (b.delta > a.delta)


def _run(name, monkeypatch, tmp_path, main=False, **env):
    monkeypatch.setenv("GRANFLOW_QUICK", "1")
    monkeypatch.setenv("GRANFLOW_OUTPUT", str(tmp_path))
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    return runpy.run_path(str(EXAMPLES / name), run_name="__main__" if main else "example")


def test_run_annular_compute(monkeypatch, tmp_path):
    ns = _run("run_annular.py", monkeypatch, tmp_path)
    assert ns["METHOD"] in ("transient", "bvp")
    assert len(ns["results"]) == 1
    r = ns["results"][0]
    res, ref, scene = r["res"], r["ref"], r["scene"]
    assert ref.success and ref.method == "bvp"
    assert res.success, res.message
    assert 0 < res.delta < scene.h
    assert np.all(np.diff(res.u) >= -1e-12 * scene.V)
    assert 0 < res.u_slip < scene.V
    assert abs(res.u[-1] + res.u_slip - scene.V) < 1e-6 * scene.V
    # the table reports the difference it claims
    y = np.linspace(0, scene.h, 4001)
    du = np.max(np.abs(np.interp(y, res.y, res.u) - np.interp(y, ref.y, ref.u))) / scene.V
    assert r["du"] == pytest.approx(du, rel=1e-12, abs=1e-15)
    assert ns["rows"] and f"{res.delta:8.4f}" in ns["rows"][0]


def test_run_annular_writes_figure(monkeypatch, tmp_path, capsys):
    _run("run_annular.py", monkeypatch, tmp_path, main=True, GRANFLOW_METHOD="bvp")
    assert (tmp_path / "fig9_annular.png").stat().st_size > 1000
    out = capsys.readouterr().out
    assert "delta" in out and "u_B/V" in out


def test_run_planar(monkeypatch, tmp_path):
    ns = _run("run_planar.py", monkeypatch, tmp_path, main=True, GRANFLOW_METHOD="bvp")
    res = ns["results"][0]["res"]
    assert res.success and 0 < res.delta < 70
    assert (tmp_path / "fig2_planar.png").stat().st_size > 1000


def test_siavoshi(monkeypatch, tmp_path):
    ns = _run("siavoshi.py", monkeypatch, tmp_path, main=True, GRANFLOW_METHODS="bvp")
    assert (tmp_path / "fig7_siavoshi.png").stat().st_size > 1000
    for h, (y, s) in ns["profiles"].items():
        assert s[-1] == pytest.approx(1.0)          # u = u_E at the moving plane
        assert abs(s[0]) < 1e-12                     # no slip at the fixed plane
        assert np.all(np.diff(s) > 0)
    for (h, method), res in ns["solutions"].items():
        assert res.success and res.delta == 0.0      # no fast flow, as the paper expects
        y, s = ns["profiles"][h]
        assert np.allclose(np.interp(y, res.y, res.u / res.u[-1]), s, atol=1e-3)


def test_failed_section_is_reported_not_raised(tmp_path):
    mod = _load_report()
    rep = mod.Report(tmp_path, quick=True)

    def broken():
        raise ZeroDivisionError("boom")

    assert mod._stage(rep, broken, "Broken section") is False
    assert rep.failures == ["Broken section"]
    text = "".join(rep.parts)
    assert "## Broken section" in text and "ZeroDivisionError: boom" in text
