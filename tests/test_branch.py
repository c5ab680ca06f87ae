"""Branch tracing: the fast branch through its fold, the delta = 0 branch, the onset, g and h."""

import contextlib
import io
import json

import numpy as np
import pytest

import granflow as gf
from granflow.studies import Branch, branch

PAPER_SCENES = [gf.Planar(), gf.Annular()]


@pytest.fixture(scope="module", params=PAPER_SCENES, ids=lambda s: s.kind)
def traced(request):
    sc = request.param
    return sc, branch(sc, 0.3, 1.0)


def _fast(b: Branch):
    sel = b.branch >= 1
    return b.V[sel], b.delta[sel], b.S[sel], b.piece[sel]


def test_traced_over_the_range(traced):
    sc, b = traced
    assert b.success, b.message
    V, d, S, seg = _fast(b)
    assert V.size >= 10
    assert np.all(np.isfinite(V)) and np.all(np.isfinite(S)) and np.all(d > 0)
    assert V.min() >= 0.3 and V.max() <= 1.0
    # the trace reaches close to both ends of what exists in the range
    assert V.max() > 0.9
    assert d.min() <= 2e-3          # down to the onset delta -> 0
    # zero branch: delta = 0 exactly, only up to the onset velocity
    zero = b.branch == 0
    assert np.all(b.delta[zero] == 0)
    assert b.V[zero].max() == pytest.approx(gf.onset_velocity(sc), rel=1e-12)
    assert np.all(b.V[zero] <= gf.onset_velocity(sc) * (1 + 1e-12))


def test_points_are_states_of_the_prescribed_V_solver(traced):
    """Independent check: the prescribed-V BVP (no warm start) at V between traced points."""
    sc, b = traced
    V, d, S, seg = _fast(b)
    upper = seg == seg.max()
    Vu, du = V[upper], d[upper]
    for Vt in (0.6, 0.9):
        r = gf.solve_bvp(sc.with_V(Vt))
        assert r.success
        assert r.delta == pytest.approx(np.interp(Vt, Vu, du), rel=2e-2)


def test_fold_located_to_1e3_and_solution_count_changes(traced):
    sc, b = traced
    folds = b.fold_points
    assert len(folds) == 1
    f = folds[0]
    assert f.converged and f.extremum == "min"
    # independent: V(delta) on a fixed delta grid, prescribed-delta solves warm-started in turn
    grid = np.arange(0.05, 1.0, 0.03)
    Vd, prev = [], None
    for dd in grid:
        r = gf.solve_bvp(sc, delta=float(dd), guess=prev)
        assert r.success
        Vd.append(r.scene.V)
        prev = r
    Vd = np.array(Vd)
    # the grid minimum brackets the fold from above, within the grid's curvature error
    assert Vd.min() >= f.V - 1e-9
    assert Vd.min() - f.V < 1e-3
    # fewer/more states: no crossing below the fold value, two above it (+- 1e-3)
    for dV, n in ((-1e-3, 0), (+1e-3, 2)):
        crossings = np.count_nonzero(np.diff(np.sign(Vd - (f.V + dV))) != 0)
        assert crossings == n
    # dV/d delta changes sign across the fold
    lo = gf.solve_bvp(sc, delta=f.delta - 0.03).scene.V
    hi = gf.solve_bvp(sc, delta=f.delta + 0.03).scene.V
    assert lo > f.V and hi > f.V


def test_onset(traced):
    sc, b = traced
    o = b.onset
    assert o.no_fast_end == pytest.approx(gf.onset_velocity(sc), rel=1e-12)
    r0 = gf.solve_bvp(sc.with_V(o.no_fast_end))
    assert r0.delta == 0 and o.no_fast_S == pytest.approx(r0.S, rel=1e-9)
    zero = b.branch == 0
    for V, S in zip(b.V[zero], b.S[zero]):
        assert S == pytest.approx(gf.solve_bvp(sc.with_V(V)).S, rel=1e-9)
    # delta -> 0 end of the fast branch vs a direct solve at very small delta
    r = gf.solve_bvp(sc, delta=1e-5)
    assert o.fast_end == pytest.approx(r.scene.V, abs=1e-5)
    assert o.fast_end_S == pytest.approx(r.S, abs=1e-4)
    # connected, judged from the direct solves alone: the delta -> 0 state and the delta = 0
    # state at the onset velocity agree in V and S to well within the 1e-3 of `connected`
    gap, jump = o.no_fast_end - r.scene.V, r0.S - r.S
    assert abs(gap) < 1e-4 and abs(jump) < 1e-4
    assert o.connected is True
    assert o.gap == pytest.approx(gap, abs=1e-5) and o.S_jump == pytest.approx(jump, abs=1e-4)


def test_decreasing_segment_is_the_lower_piece(traced):
    sc, b = traced
    f = b.fold_points[0]
    segs = b.decreasing_segments()
    assert segs
    lo, hi = segs[0]
    assert lo == pytest.approx(f.V, abs=1e-9)
    assert hi == pytest.approx(b.onset.fast_end, abs=2e-3)


def test_segment_labels(traced):
    """bed: delta = 0; lower: between the onset and the fold, below the fold's delta; upper: the rest."""
    sc, b = traced
    f = b.fold_points[0]
    lab = np.array(b.segment_labels())
    assert np.all((lab == "bed") == (b.branch == 0))
    lower = lab == "lower"
    assert lower.sum() >= 3
    assert np.all(b.delta[lower] < f.delta) and np.all(b.V[lower] >= f.V)
    assert np.all(b.V[lower] <= b.onset.fast_end + 1e-9)
    upper = lab == "upper"
    assert np.all(b.delta[upper] >= f.delta)
    # the traced states at the same V on both sides of the fold get different labels
    lo, hi = b.decreasing_segments()[0]
    V = 0.5 * (lo + hi)
    for part, pick in (("lower", min), ("upper", max)):
        sel = (lab == part)
        assert np.interp(V, *zip(*sorted(zip(b.V[sel], b.delta[sel])))) == pytest.approx(
            pick(s.delta for s in gf.studies.states_at(sc.with_V(V)) if s.delta > 0), rel=0.05)
    assert [p["segment"] for p in b.points()] == list(lab) == list(b.segment)


def test_json_and_csv(traced, tmp_path):
    sc, b = traced
    d = b.to_dict()
    text = json.dumps(d, allow_nan=False)
    back = json.loads(text)
    assert len(back["points"]) == len(b)
    p = back["points"][-1]
    assert set(p) >= {"V", "delta", "S", "branch", "stable", "growth_rate"}
    assert p["stable"] is None and p["growth_rate"] is None
    assert {"V", "delta", "S"} <= set(back["folds"][0])
    assert back["onset"]["no_fast_end"] == pytest.approx(gf.onset_velocity(sc))
    path = tmp_path / "b.csv"
    b.to_csv(path)
    rows = [ln for ln in path.read_text().splitlines() if not ln.startswith("#")]
    assert rows[0].split(",")[:3] == ["V", "delta", "S"]
    assert len(rows) == len(b) + 1
    assert float(rows[-1].split(",")[1]) == pytest.approx(b.delta[-1])


def test_parameter_g_passes_a_maximum_of_delta():
    sc = gf.Planar(V=0.5)
    b = branch(sc, 0.06, 0.3, parameter="g")
    assert b.success, b.message
    ext = [f for f in b.folds if f.kind == "delta_max"]
    assert len(ext) == 1
    f = ext[0]
    assert 0.06 < f.value < 0.3 and f.V == 0.5
    # independent: cold prescribed-V solves on both sides have a smaller delta
    for g in (f.value - 0.03, f.value + 0.03):
        r = gf.solve_bvp(sc.replace(g=g))
        assert r.success and 0 < r.delta < f.delta
    # every traced fast point has the fixed V; points ordered within the range
    fast = b.branch >= 1
    assert np.allclose(b.V[fast], 0.5)
    assert np.all((b.value >= 0.06) & (b.value <= 0.3))


def test_parameter_h_matches_direct_solves():
    sc = gf.Annular()
    b = branch(sc, 45.0, 55.0, parameter="h", max_step=0.5)
    assert b.success, b.message
    fast = b.branch >= 1
    r = gf.solve_bvp(gf.Annular(h=50.0))
    h, d = b.value[fast], b.delta[fast]
    order = np.argsort(h)
    assert np.interp(50.0, h[order], d[order]) == pytest.approx(r.delta, rel=5e-3)


@pytest.mark.parametrize("kw, name", [
    (dict(p_min=1.0, p_max=0.5), "V_max"),
    (dict(p_min=-1.0, p_max=0.5), "V_min"),
    (dict(p_min=0.3, p_max=1.0, parameter="x"), "parameter"),
    (dict(p_min=0.3, p_max=1.0, delta_min=2.0), "delta_min"),
    (dict(p_min=0.3, p_max=1.0, max_points=1), "max_points"),
    (dict(p_min=0.3, p_max=1.0, stability="exact"), "stability = 'exact'"),
    (dict(p_min=0.3, p_max=1.0, stability=True, stability_options={"m": 1}),
     "stability_options"),
])
def test_bad_input(kw, name):
    with pytest.raises(ValueError, match=name):
        branch(gf.Planar(), **kw)


def test_g_needs_gravity():
    with pytest.raises(ValueError, match="parameter 'g'"):
        branch(gf.Annular(), 0.01, 0.1, parameter="g")


def _cli(argv):
    from granflow.cli import branch as cli_branch
    from granflow.cli.common import ArgumentParser
    parser = ArgumentParser(prog="granflow")
    sub = parser.add_subparsers(dest="command", parser_class=ArgumentParser)
    cli_branch.add_parser(sub)
    args = parser.parse_args(argv)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = cli_branch.run(args)
    return rc, buf.getvalue()


def test_cli_json(tmp_path):
    out = tmp_path / "b.csv"
    rc, text = _cli(["branch", "annular", "--V-min", "0.37", "--V-max", "0.40", "--json",
                     "--out", str(out), "--max-step", "0.1"])
    assert rc == 0
    d = json.loads(text)
    assert set(d) >= {"points", "folds", "onset"}
    pts = d["points"]
    assert all(set(p) >= {"V", "delta", "S", "branch", "stable", "growth_rate", "method",
                          "segment", "piece"} for p in pts)
    # the sharp reference gives every point a verdict, the fold itself included
    assert all(p["stable"] is not None and p["method"] == "sharp" for p in pts)
    assert all((p["growth_rate"] < 0) == p["stable"] for p in pts)
    assert len(d["folds"]) == 1 and 0.37 < d["folds"][0]["V"] < 0.40
    fold = next(p for p in pts if p["delta"] == d["folds"][0]["delta"])
    # at the fold one real eigenvalue is zero; the other unstable one is not
    assert fold["verdict"] == "unstable" and 0 < fold["growth_rate"] < 1
    assert {p["segment"] for p in pts} == {"bed", "lower", "upper"}
    assert all(p["verdict"] == "unstable" for p in pts if p["segment"] == "lower")
    assert out.exists()


def test_cli_no_stability_gives_null_verdicts():
    rc, text = _cli(["branch", "planar", "--V-min", "0.4", "--V-max", "0.5", "--json",
                     "--no-stability"])
    assert rc == 0
    assert all(p["stable"] is None and p["growth_rate"] is None for p in json.loads(text)["points"])


def test_cli_table_and_bad_range():
    rc, text = _cli(["branch", "planar", "--V-min", "0.4", "--V-max", "0.5", "--no-stability"])
    assert rc == 0 and "fold" in text and "onset" in text
    with pytest.raises(ValueError, match="V_max"):
        _cli(["branch", "planar", "--V-min", "0.5", "--V-max", "0.4"])


def test_cli_registered_main_exit_code():
    from granflow import cli
    with contextlib.redirect_stderr(io.StringIO()) as err:
        rc = cli.main(["branch", "planar", "--V-min", "0.5", "--V-max", "0.4"])
    assert rc == 2 and "V_max" in err.getvalue()


def test_probe_starts_a_branch_off_the_traced_one():
    """With the first trace cut short, the cold probes find states it missed and trace them."""
    b = branch(gf.Planar(), 0.3, 1.0, max_points=6, probe=3)
    assert b.status == 1                    # the point budget ran out: said so
    assert "budget" in b.message
    assert {0, 1, 2} <= set(b.branch.tolist())
    later = b.branch >= 2
    r = gf.solve_bvp(gf.Planar(V=0.65))          # the second probe
    assert np.any(np.isclose(b.delta[later], r.delta, rtol=1e-6))


def test_keep_states():
    b = branch(gf.Annular(), 0.35, 0.5, keep_states=True, probe=0)
    assert len(b.states) == len(b)
    for st, V, d in zip(b.states, b.V, b.delta):
        assert st.success and st.scene.V == pytest.approx(V, rel=1e-12) and st.delta == d


def test_states_at_counts_states_across_the_fold():
    from granflow.studies import states_at
    b = branch(gf.Planar(), 0.3, 0.6, probe=0)
    f, o = b.fold_points[0], b.onset
    lo, hi = sorted((o.fast_end, o.no_fast_end))
    # below the fold: the delta = 0 state only; between the fold and the first end of the
    # onset: delta = 0 and the two fast states on both sides of the fold; beyond: one
    cases = [(f.V - 0.01, 1), (0.5 * (f.V + lo), 3), (hi + 0.05, 1)]
    if hi - lo > 1e-3:          # a gap between the ends: two states there
        cases.append((0.5 * (lo + hi), 2))
    for V, n in cases:
        ss = states_at(gf.Planar(V=V))
        assert len(ss) == n, V
        assert all(s.success and s.scene.V == pytest.approx(V, rel=1e-9) for s in ss)
        assert (ss[0].delta == 0) == (V <= o.no_fast_end)


def test_cli_stability_lists_states():
    rc, text = _cli(["stability", "planar", "--V", "0.43", "--json"])
    assert rc == 0
    d = json.loads(text)
    assert len(d["states"]) == 3
    assert [s["delta"] > 0 for s in d["states"]] == [False, True, True]
    # the S-shaped branch: the piece between the fold and the onset is the unstable one
    assert [s["verdict"] for s in d["states"]] == ["stable", "unstable", "stable"]
    assert [s["segment"] for s in d["states"]] == ["bed", "lower", "upper"]
    for s in d["states"]:
        assert set(s) >= {"growth_rate", "delta", "S", "verdict", "method", "segment"}
        assert s["method"] == "sharp" and s["rate_error"] < 1e-4 * abs(s["growth_rate"])


def test_cli_stability_fv_and_resolution():
    """--method fv at the default and at --dx-fine 0.003125: the rates agree within 5 %."""
    rc, text = _cli(["stability", "annular", "--V", "0.38101", "--method", "fv", "--json",
                     "--check-resolution"])
    assert rc == 0
    states = json.loads(text)["states"]
    low = next(s for s in states if s["segment"] == "lower")
    assert low["method"] == "fv" and low["dx_fine"] <= low["delta"] / 8
    assert low["resolution_converged"] is True
    assert low["rate_difference"] <= 0.1 * abs(low["growth_rate"])
    rc, text = _cli(["stability", "annular", "--V", "0.38101", "--method", "fv", "--json",
                     "--dx-fine", "0.003125"])
    other = next(s for s in json.loads(text)["states"] if s["segment"] == "lower")
    assert other["dx_fine"] <= 0.003125 and other["dx_fine"] != low["dx_fine"]
    assert other["growth_rate"] == pytest.approx(low["growth_rate"], rel=0.05)
    with pytest.raises(ValueError, match="--dx-fine applies to --method fv"):
        _cli(["stability", "annular", "--V", "0.38101", "--dx-fine", "0.01"])


def test_verdicts_agree_with_a_nonlinear_run():
    """Independent check: perturb each state of V = 0.43 and run the physical-time model."""
    from granflow.solvers.transient import solve_transient
    from granflow.studies import point_stability
    for st in states_at_043():
        v = point_stability(st, method="fv")
        assert v["verdict"] in ("stable", "unstable")
        assert point_stability(st)["verdict"] == v["verdict"]      # the sharp reference agrees
        ends = []
        for sign in (+1.0, -1.0):
            tr = solve_transient(st.scene, mode="physical", initial=st,
                                 perturbation=lambda y, s=sign: (0 * y, s * 0.05 + 0 * y))
            assert tr.success
            ends.append(tr.delta)
        back = [abs(e - v["delta_discrete"]) < 0.05 * max(1.0, st.delta) for e in ends]
        if v["stable"]:
            assert all(back), (st.delta, ends)
        else:                   # it leaves, to a different state on each side
            assert not any(back), (st.delta, ends)
            assert abs(ends[0] - ends[1]) > 0.1


def states_at_043():
    from granflow.studies import states_at
    return states_at(gf.Planar(V=0.43))


def test_branch_with_floating_point_errors_raised(fp_raise):
    b = branch(gf.Annular(), 0.36, 0.42, probe=1)
    assert b.success and len(b.fold_points) == 1
    assert np.all(np.isfinite(b.S))


def test_minimum_of_S_on_the_fast_branch():
    """The extremum of S (a fold under a prescribed wall stress), checked by direct solves."""
    sc = gf.Planar()
    b = branch(sc, 0.5, 1.0, probe=0)
    ext = [f for f in b.folds if f.kind == "S_min"]
    assert len(ext) == 1
    f = ext[0]
    for dd in (f.delta - 0.2, f.delta + 0.2):
        assert gf.solve_bvp(sc, delta=dd).S > f.S
    fast = b.branch == 1
    assert b.S[fast].min() == pytest.approx(f.S, abs=1e-12)     # it is one of the points


def test_branch_with_finite_volume_verdicts():
    """stability="fv": every point gets a verdict of the finite-volume model, by segment."""
    b = branch(gf.Annular(), 0.376, 0.381, probe=0, max_step=0.1, stability="fv")
    assert b.success and b.info["stability_method"] == "fv"
    pts = b.points()
    assert all(p["method"] == "fv" and p["verdict"] is not None for p in pts)
    lower = [p for p in pts if p["segment"] == "lower"]
    assert lower and all(p["verdict"] == "unstable" for p in lower)
    # the upper branch is stable a little above the fold (past its Hopf point)
    above = [p for p in pts if p["segment"] == "upper"
             and p["delta"] > 1.2 * b.fold_points[0].delta]
    assert above and all(p["verdict"] == "stable" for p in above)
