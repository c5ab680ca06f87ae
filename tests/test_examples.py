"""The examples and the validation report generator, on small settings.

The report generator runs in its quick mode into a temporary directory; the
examples run their compute part with one case (GRANFLOW_QUICK=1), and once as
``__main__`` to check that each writes its figure.
"""

import importlib.util
import re
import runpy
from pathlib import Path
from types import SimpleNamespace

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
    built = mod.build(out, quick=True)
    return mod, out, built.path.read_text(), built


def test_report_builds_every_section(quick_report):
    mod, out, text, built = quick_report
    assert built.failures == []
    assert "This section failed" not in text


def test_report_has_every_figure_with_its_image(quick_report):
    mod, out, text, built = quick_report
    for n in (2, 3, 4, 5, 6, 7, 9, 10, 11):
        assert f"Fig. {n}" in text, f"Fig. {n} missing from the report"
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(images) >= 9
    for img in images:
        p = out / img
        assert p.is_file(), img
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", img


def test_report_states_machine_and_versions(quick_report):
    mod, out, text, built = quick_report
    import numpy
    import scipy
    assert numpy.__version__ in text and scipy.__version__ in text
    assert "CPU(s)" in text
    assert re.search(r"\d{4}-\d{2}-\d{2} \d{2}:\d{2} UTC", text)


def test_report_sections_present(quick_report):
    mod, out, text, built = quick_report
    for heading in ("## Claims of sections 2.3 and 3.3", "## Transcription choices",
                    "## Thin gaps", "## Grid convergence and work-precision",
                    "## Branches and stability", "## Numerical stress test"):
        assert heading in text


def _table(section, first_cell, nth=0):
    """The rows (lists of cells) of the nth Markdown table whose header starts with first_cell."""
    lines = section.splitlines()
    start = [i for i, r in enumerate(lines) if r.startswith(f"| {first_cell} |")][nth]
    rows = []
    for r in lines[start + 2:]:
        if not r.startswith("|"):
            break
        rows.append([c.strip() for c in r.strip().strip("|").split("|")])
    return rows


def test_variants_table_has_every_variant_and_its_methods(quick_report):
    """One row per variant and scene; the transient is named where it accepts the variant."""
    mod, out, text, built = quick_report
    from reporting import variants

    from granflow.scenes.boundaries import check_layout
    section = text.split("## Transcription choices")[1].split("\n## ")[0]
    rows = _table(section, "variant")
    assert [(r[0], r[1]) for r in rows] == [(v.name, k) for v in variants.VARIANTS
                                            for k in ("planar", "annular")]
    for v, r in zip([v for v in variants.VARIANTS for _ in (0, 1)], rows):
        try:
            check_layout(variants.scene_of(r[1], v), "transient")
            accepted = True
        except ValueError:
            accepted = False
        assert r[2] == ("bvp, transient" if accepted else "bvp"), r
        assert (r[8] == "refused") == (not accepted), r
        # delta >= 0: under the Carnahan-Starling g0 the planar case has no fast flow
        assert float(r[3]) >= 0 and float(r[4]) > 0, r
        assert float(r[3]) > 0 or v.material.get("g0") == "carnahan-starling", r
    # the second table: thresholds and maxima, one row per variant and scene, with the onset
    limits = _table(section, "variant", 1)
    assert [(r[0], r[1]) for r in limits] == [(r[0], r[1]) for r in rows]
    assert all(float(r[2]) > 0 for r in limits)


def test_thin_gap_section_reports_the_change_of_regime(quick_report):
    """V_fill of the table separates the states with and without bed of independent solves,
    and the jump of S it reports is the one between them."""
    mod, out, text, built = quick_report
    import granflow
    section = text.split("## Thin gaps")[1].split("\n## ")[0]
    assert "figures/thin_gap_delta_S_V.png" in section
    row = next(r for r in _table(section, "scene") if r[0] == "planar" and r[1] == "5")
    V_fill = float(row[2].split()[0])
    jump = float(row[5].split()[0])
    below = granflow.solve(granflow.Planar(h=5.0, V=0.99 * V_fill))
    above = granflow.solve(granflow.Planar(h=5.0, V=1.01 * V_fill))
    assert below.info["regime"] == "bed" and 0.9 * 5.0 < below.delta < 5.0
    assert above.info["regime"] == "no-bed" and above.delta == 5.0
    assert abs((above.S - below.S) - jump) < 0.2 * abs(jump)
    assert "delta is continuous at V_fill" in section


def test_claims_table_marks(quick_report):
    mod, out, text, built = quick_report
    section = text.split("## Claims of sections 2.3 and 3.3")[1].split("\n## ")[0]
    rows = [r for r in section.splitlines() if r.startswith("| ") and "---" not in r][1:]
    # planar: onset, delta(V), delta(g), S(V), S(g), exponential bed, Fig. 7 (two);
    # annular: slip, exponential bed, concavity, delta(h, V), onset, delta maximum, S maximum;
    # under the variants: the thresholds, the annular maximum
    assert len(rows) >= 17
    assert any("under any variant" in r for r in rows)
    for r in rows:
        cells = [c.strip() for c in r.strip("|").split("|")]
        assert cells[2] in mod.MARKS, r
        assert re.search(r"\d", cells[3]), f"no numbers behind the mark: {r}"
    # the onset claims quote a computed threshold
    assert re.search(r"V < 0\.25 \| \w[\w ]* \| a threshold exists", section)


def test_report_claims_are_consistent_with_the_solver(quick_report):
    """The trend marks follow from independent solves at two points."""
    mod, out, text, built = quick_report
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
    # the table's max du/V (sampled on a uniform grid) against the exact largest difference
    # of the two piecewise-linear profiles, which lies on a node of one of them: it cannot
    # exceed it, and falls short by at most half a grid step times the slope of the difference
    nodes = np.union1d(np.union1d(res.y, ref.y), [0.0, scene.h])
    nodes = nodes[(nodes >= 0) & (nodes <= scene.h)]
    d = (np.interp(nodes, res.y, res.u) - np.interp(nodes, ref.y, ref.u)) / scene.V
    exact = np.max(np.abs(d))
    slack = 0.5 * np.max(np.abs(np.diff(d) / np.diff(nodes))) * scene.h / 4000
    assert 0 < slack < 0.5 * exact
    assert exact - slack <= r["du"] <= exact + 1e-15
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
    for _y, s in ns["profiles"].values():
        assert s[-1] == pytest.approx(1.0)          # u = u_E at the moving plane
        assert abs(s[0]) < 1e-12                     # no slip at the fixed plane
        assert np.all(np.diff(s) > 0)
    for (h, _method), res in ns["solutions"].items():
        assert res.success and res.delta == 0.0      # no fast flow, as the paper expects
        y, s = ns["profiles"][h]
        assert np.allclose(np.interp(y, res.y, res.u / res.u[-1]), s, atol=1e-3)


def test_failed_section_is_reported_not_raised(tmp_path):
    mod = _load_report()
    page, failures = mod.Page(tmp_path), []

    def broken(page):
        raise ZeroDivisionError("boom")

    assert mod.run_section(page, "Broken section", broken, failures=failures) == (False, None)
    assert failures == ["Broken section"]
    text = "".join(page.parts)
    assert "## Broken section" in text and "ZeroDivisionError: boom" in text


def _g_sweep(deltas, S):
    """The planar g sweep as the claims read it, from given values."""
    from reporting.planar import PlanarSweeps
    gs = np.geomspace(0.005, 1.0, len(deltas))
    states = [SimpleNamespace(success=True, delta=d, S=s) for d, s in zip(deltas, S)]
    return PlanarSweeps(V=None, g=list(zip(gs, states)), transient_g=[])


def test_claims_follow_their_inputs():
    """A claim's mark and numbers come from the inputs it is given, and only from them."""
    _load_report()
    from reporting import claims

    falling = _g_sweep([9.0, 7.0, 5.0, 3.0], [0.39, 0.45, 0.55, 0.66])
    c = claims.planar_delta_falls_with_g(falling)
    assert c.mark == claims.REPRODUCED
    assert "9 at g = 0.005 down to 3 at g = 1, monotone over 4 points" in c.numbers
    assert claims.planar_S_rises_with_g(falling).mark == claims.REPRODUCED
    bumpy = _g_sweep([9.0, 7.0, 7.5, 3.0], [0.39, 0.45, 0.44, 0.66])
    assert claims.planar_delta_falls_with_g(bumpy).mark == claims.PARTLY
    assert "not monotone" in claims.planar_S_rises_with_g(bumpy).numbers
    with pytest.raises(ValueError, match="mark"):
        claims.Claim("2.3", "a claim", "maybe", "1")


def _outcome(kind, onset, V=None, delta=None, folds=()):
    """A variant's outcome as the claims read it, from given values."""
    from reporting import variants
    from reporting.curves import FastBranch
    fast = None
    if V is not None:
        V, delta = np.asarray(V, float), np.asarray(delta, float)
        fast = FastBranch(V, delta, delta / 10, [], SimpleNamespace(folds=list(folds)))
    return variants.Outcome(variants.Variant("v", "v"), kind, None, None, None, onset, fast)


def test_variant_claims_follow_their_inputs():
    _load_report()
    from reporting import claims, variants
    far = [_outcome("planar", 0.42), _outcome("annular", 0.38)]
    c = claims.variants_thresholds(variants.VariantRuns(far, quick=True))
    assert c.mark == claims.NOT_REPRODUCED and "0.42 (1.68 times)" in c.numbers
    near = far + [_outcome("annular", 0.11)]
    assert claims.variants_thresholds(variants.VariantRuns(near, True)).mark == claims.PARTLY
    rising = _outcome("annular", 0.38, V=[0.4, 1.0, 2.5, 5.0, 9.9], delta=[0.1, 3, 7, 11, 16])
    c = claims.variants_annular_maximum(variants.VariantRuns([rising], True))
    assert c.mark == claims.NOT_REPRODUCED and "16 (v, V = 9.9)" in c.numbers
    top = SimpleNamespace(kind="delta_max", branch=1, V=2.5)
    peaked = _outcome("annular", 0.1, V=[0.4, 1.0, 2.5, 5.0, 9.9], delta=[0.1, 5, 7, 6.5, 6.4],
                      folds=[top])
    c = claims.variants_annular_maximum(variants.VariantRuns([rising, peaked], True))
    assert c.mark == claims.REPRODUCED and "7 at V = 2.5 (interior maximum)" in c.numbers
