"""The sharp method's rates against the stored ones (validation/sharp_rates.py has the full table)."""

import json
import pathlib

import pytest

import granflow
from granflow.physics.material import ModelOptions
from granflow.solvers.sharp import sharp_stability
from granflow.studies.stability.verdicts import SHARP_N

STORED = pathlib.Path(__file__).resolve().parents[1] / "validation" / "results" / "sharp_rates.json"


def _stored(scene, point, frame, drive):
    rows = json.loads(STORED.read_text())["rows"]
    (row,) = [r for r in rows if (r["scene"], r["point"], r["frame"], r["drive"]) ==
              (scene, point, frame, drive)]
    return row


@pytest.mark.parametrize("frame, drive", [("default", "velocity"), ("dilatant", "stress"),
                                          ("frozen", "velocity")])
def test_rates_equal_the_stored_ones(frame, drive):
    row = _stored("planar", "lower V=0.42249", frame, drive)
    sc = granflow.Planar(h=70, g=0.05, options=ModelOptions(**row["options"]))
    st = granflow.solve_bvp(sc, delta=row["delta"], tol=1e-10)
    r = sharp_stability(st, drive=drive, n=SHARP_N, k=4, vectors=False)
    assert r.success
    for key in ("growth_rate", "growth_rate_coarse"):
        assert abs(r.__dict__[key] - row[key]) <= 1e-8 * abs(row[key])


@pytest.fixture(scope="module")
def lower_state():
    row = _stored("planar", "lower V=0.42249", "default", "velocity")
    return granflow.solve_bvp(granflow.Planar(h=70, g=0.05), delta=row["delta"], tol=1e-10)


@pytest.mark.parametrize("drive", ["velocity", "stress"])
def test_near_check_gives_the_dense_rates(lower_state, drive):
    dense = sharp_stability(lower_state, drive=drive, n=SHARP_N, k=3, vectors=False)
    near = sharp_stability(lower_state, drive=drive, n=SHARP_N, k=3, vectors=False, check="near")
    assert near.info["runs"][1]["eigen"]["method"] == "shift-invert"
    assert abs(near.growth_rate - dense.growth_rate) <= 1e-9 * abs(dense.growth_rate)
    assert near.growth_rate_coarse == dense.growth_rate_coarse
    assert near.verdict == dense.verdict and near.converged


def test_near_check_leaves_a_rate_that_is_not_converged_to_the_dense_solve(lower_state):
    r = sharp_stability(lower_state, n=SHARP_N, k=3, vectors=False, check="near", rtol=1e-12,
                        atol=0.0)
    run = r.info["runs"][1]
    assert run["eigen"]["method"] == "dense-schur"
    assert "dense solve decides" in run["eigen_near"]["message"]
    assert not r.converged and r.status == 1
    with pytest.raises(ValueError, match="check"):
        sharp_stability(lower_state, check="sparse")
