"""Where the leading rate crosses zero along a branch (Hopf points, real crossings), the sliver
between a fold and its Hopf point, and the marginal verdict at the minimum of S."""

import json

import pytest
from scipy.optimize import brentq

import granflow as gf
from granflow.solvers.sharp import sharp_stability

PLANAR = gf.Planar()


@pytest.fixture(scope="module")
def near_fold():
    """The planar default branch around its fold, velocity-driven verdicts."""
    return gf.branch(PLANAR, 0.418, 0.421, probe=0, zero_points=2, stability=True)


def test_hopf_point_of_the_planar_branch(near_fold):
    b = near_fold
    (c,) = b.hopf_points
    assert c.kind == "hopf" and c.branch == 1 and c.segment == "upper"
    assert c.converged and c.accuracy <= 1e-7
    assert c.V == pytest.approx(0.4197105, abs=1e-7)      # the stability study's Hopf point
    assert c.delta == pytest.approx(0.41998, abs=1e-5)
    assert c.frequency > 0.5 and c.frequency_accuracy < 1e-2 * c.frequency
    (f,) = b.fold_points
    assert 0 < c.V - f.V < 1e-5 and c.slope < 0          # stable above it in delta
    # in the JSON and the file too
    d = json.loads(b.to_json())
    assert d["hopf_points"][0]["V"] == pytest.approx(c.V, abs=1e-12)
    assert "# hopf: V=" in b.csv_text()


def test_hopf_point_against_an_independent_root(near_fold):
    """brentq on the sharp leading rate at n = 24 (check 36), on BVP states with delta
    prescribed at tol 1e-10: the crossing agrees within its stated accuracy."""
    (c,) = near_fold.hopf_points

    def rate(d):
        return sharp_stability(gf.solve_bvp(PLANAR, delta=d, tol=1e-10), n=24).growth_rate
    d_ref = brentq(rate, 0.4195, 0.4205, xtol=1e-8)
    V_ref = gf.solve_bvp(PLANAR, delta=d_ref, tol=1e-10).V
    assert abs(c.V - V_ref) <= c.accuracy + 1e-10
    assert abs(c.delta - d_ref) <= c.delta_accuracy + 1e-8


def test_the_sliver_between_the_fold_and_the_hopf_point_is_a_range(near_fold):
    b = near_fold
    (f,), (c,) = b.fold_points, b.hopf_points
    fast = [r for r in b.stability_ranges() if r["branch"] == 1]
    assert [(r["segment"], r["verdict"]) for r in fast] == [
        ("lower", "unstable"), ("upper", "unstable"), ("upper", "stable")]
    lower, sliver, upper = fast
    assert lower["ends"][1] == "fold" and lower["from"] == f.V
    assert sliver["ends"] == ["fold", "hopf"]
    assert (sliver["from"], sliver["to"]) == (f.V, c.V)
    assert (sliver["delta_from"], sliver["delta_to"]) == (f.delta, c.delta)
    assert upper["ends"][0] == "hopf" and upper["from"] == c.V


def test_the_minimum_of_S_is_marginal_under_stress_driving():
    """Its rate, 1.9e-7, was called unstable; it lies within the change of the rate over where
    the minimum may lie. A real eigenvalue crosses zero there."""
    b = gf.branch(PLANAR, 0.69, 0.71, probe=0, zero_points=2, stability=True, drive="stress")
    (f,) = [f for f in b.folds if f.kind == "S_min"]
    i = b.kinds.index("S_min")
    v = b.info["stability"][i]
    assert 0 < v["growth_rate"] < v["rate_uncertainty"]
    assert v["verdict"] == "marginal" and v["location_uncertainty"] > v["rate_error"]
    assert b.verdicts()[i - 1] == "unstable" and b.verdicts()[i + 1] == "stable"
    (c,) = b.hopf_points
    assert c.kind == "real" and c.frequency == 0 and c.converged
    assert abs(c.delta - f.delta) <= f.location_accuracy
    # the state at the crossing: its stress-driven rate is zero within its uncertainty
    r = sharp_stability(gf.solve_bvp(PLANAR, delta=c.delta), drive="stress")
    assert abs(r.growth_rate) <= 1e-6
    assert [(r["verdict"], r["ends"]) for r in b.stability_ranges()] == [
        ("unstable", ["point", "point"]), ("marginal", ["point", "real"]),
        ("stable", ["real", "point"])]
