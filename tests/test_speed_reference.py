"""The stored reference values of validation/speed_reference.py, for two cheap cases.

The whole comparison (every case of the transient benchmark, the finite-volume
rates at every acceptance point) is ``python validation/speed_reference.py``;
here the paper's planar case from rest and one finite-volume rate.
"""

from __future__ import annotations

import json
import pathlib
import sys

import pytest

from granflow.scenes import Planar
from granflow.solvers.transient import solve_transient
from granflow.studies.stability.verdicts import point_stability

VALIDATION = pathlib.Path(__file__).resolve().parents[1] / "validation"
STORED = json.loads((VALIDATION / "results" / "speed_reference.json").read_text())


def _stored_transient(h, V, g):
    return next(r for r in STORED["transient"]
                if r["scene"] == "planar" and r["h"] == h and r["V"] == V and r["g"] == g)


@pytest.mark.parametrize("V", [0.7, 2.0])
def test_transient_steady_state_unchanged(V):
    ref = _stored_transient(70, V, 0.05)
    res = solve_transient(Planar(h=70, V=V, g=0.05))
    assert res.success
    assert res.delta == pytest.approx(ref["delta"], rel=1e-8, abs=1e-8)
    assert res.S == pytest.approx(ref["S"], rel=1e-8)


def test_fv_rate_unchanged():
    sys.path.insert(0, str(VALIDATION))
    try:
        from transient_cases import acceptance_state
    finally:
        sys.path.remove(str(VALIDATION))
    ref = next(r for r in STORED["rates"]
               if r["scene"] == "planar" and r["V"] == 0.42249 and r["drive"] == "velocity")
    out = point_stability(acceptance_state("planar", 0.42249), method="fv", drive="velocity")
    # 1e-8, or twice the rates' own reproducibility over steady tolerances (speed_reference.py)
    spread = max(r["spread"] for r in STORED["rates"] if r["drive"] == "velocity")
    assert out["growth_rate"] == pytest.approx(ref["growth_rate"], rel=max(1e-8, 2 * spread))
