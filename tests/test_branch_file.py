"""The branch file: one name for each column, the scene without the parameter that varies, each
number named once, clean log keys, the requested ends as states, and files of format 1."""

import csv
import shutil
from pathlib import Path

import numpy as np
import pytest

import granflow as gf

DATA = Path(__file__).resolve().parent / "data"


def _table(path):
    lines = [ln for ln in path.read_text().splitlines() if ln and not ln.startswith("#")]
    return list(csv.DictReader(lines))


def test_columns_header_and_log_keys(tmp_path):
    out = tmp_path / "b.csv"
    b = gf.branch(gf.Planar(), 0.5, 0.7, probe=0, zero_points=2, out=out)
    text = out.read_text()
    rows = _table(out)
    assert list(rows[0]) == ["V", "delta", "S", "branch", "segment", "piece", "kind", "stable",
                             "growth_rate", "verdict"]
    assert {r["segment"] for r in rows} == {"upper"}           # the label, as in the JSON
    assert [int(r["piece"]) for r in rows] == list(b.piece)
    head = text.splitlines()[0]
    assert "V varies" in head and "V=" not in head and "h=70.0" in head
    (smin,) = [ln for ln in text.splitlines() if ln.startswith("# S_min:")]
    assert smin.count("V=") == 1 and "location_accuracy=" in smin
    keys = [ln for ln in text.splitlines() if ln.startswith("# log ")]
    assert keys and not any("np.float64" in k or "=None" in k for k in keys)
    assert any('"bvp h=70.0 V=2.0 g=0.05 delta=' in k for k in keys)


def test_the_requested_ends_are_states_of_the_branch():
    """[0.5, 0.7] started at 0.5053 (the first traced point); the ends are solved for."""
    b = gf.branch(gf.Planar(), 0.5, 0.7, probe=0, zero_points=2)
    fast = b.branch == 1
    assert b.V[fast][0] == 0.5 and b.V[fast][-1] == 0.7
    assert b.kinds[int(np.flatnonzero(fast)[0])] == "end"
    for V, d in ((0.5, b.delta[fast][0]), (0.7, b.delta[fast][-1])):
        assert gf.solve_bvp(gf.Planar(V=V)).delta == pytest.approx(d, rel=1e-6)
    # in order along the branch: the minimum of S (V = 0.69899) before the end at 0.7
    assert list(b.V[fast]) == sorted(b.V[fast])


def test_a_file_of_format_1_is_read_and_rewritten(tmp_path):
    """Written by granflow before this format (np.float64 and g=None in its keys, the piece
    index in 'segment'): its solves are read back, its verdicts computed again."""
    out = tmp_path / "old.csv"
    shutil.copy(DATA / "branch_format1_annular.csv", out)
    old = out.read_text()
    n_bvp = sum(ln.startswith("# log ") and '"bvp ' in ln for ln in old.splitlines())
    assert "np.float64(" in old and "g=None" in old
    kw = dict(probe=0, zero_points=3, stability=True)
    b = gf.branch(gf.Annular(), 0.37, 0.39, out=out, **kw)
    assert b.success and b.info["replayed"] >= n_bvp
    new = out.read_text()
    assert "file format 2" in new.splitlines()[0] and "np.float64(" not in new
    assert '"format": 2' in new
    ref = gf.branch(gf.Annular(), 0.37, 0.39, probe=0, zero_points=3)
    np.testing.assert_array_equal(b.V, ref.V)
    np.testing.assert_array_equal(b.delta, ref.delta)
    assert all(v in ("stable", "unstable", "marginal") for v in b.verdicts())
    again = gf.branch(gf.Annular(), 0.37, 0.39, out=out, **kw)      # format 2 now: all read back
    assert again.info["solves"] == 0 and list(again.verdicts()) == list(b.verdicts())
    # a format-1 file of other arguments is refused, naming what differs (not the format)
    shutil.copy(DATA / "branch_format1_annular.csv", out)
    with pytest.raises(ValueError, match=r"file format 1\) traced with other arguments \(margin, p_max"):
        gf.branch(gf.Annular(), 0.37, 0.395, out=out, **kw)
