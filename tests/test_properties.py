"""Property-based tests over the parameter box of issue 6 (Hypothesis, fixed seed, small budget).

Every successful state must satisfy the invariants of
:func:`granflow.solvers.diagnostics.check_invariants`; an unsuccessful one must
say why and hold no NaN passed off as an answer. The longer run is
``validation/stress_test.py``.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import granflow
from granflow.solvers.diagnostics import check_invariants

box = dict(
    log_g=st.floats(-6.0, math.log10(2.0)),
    log_h=st.floats(math.log10(2.0), math.log10(500.0)),
    log_V=st.floats(-4.0, math.log10(30.0)),
    e=st.floats(0.5, 0.99),
    eps=st.floats(0.3, 0.95),
    psi=st.floats(math.pi / 12, math.pi / 3),
)

SETTINGS = settings(max_examples=12, derandomize=True, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


def _check(res):
    if res.success:
        assert res.status == 0
        assert check_invariants(res) == [], res.message
    else:
        assert res.status != 0
        assert res.message
        assert not math.isfinite(res.delta) or res.delta >= 0


@SETTINGS
@given(**box)
def test_planar_bvp_states_satisfy_invariants(log_g, log_h, log_V, e, eps, psi):
    mat = granflow.Material(e=e, eps=eps, psi=psi)
    sc = granflow.Planar(h=10 ** log_h, V=10 ** log_V, g=10 ** log_g, material=mat)
    with np.errstate(all="raise"):
        res = granflow.solve(sc, method="bvp")
    _check(res)


@SETTINGS
@given(log_h=box["log_h"], log_V=box["log_V"], e=box["e"], eps=box["eps"], psi=box["psi"])
def test_annular_bvp_states_satisfy_invariants(log_h, log_V, e, eps, psi):
    mat = granflow.Material(e=e, eps=eps, psi=psi)
    sc = granflow.Annular(h=10 ** log_h, V=10 ** log_V, material=mat)
    with np.errstate(all="raise"):
        res = granflow.solve(sc, method="bvp")
    _check(res)


def test_paper_states_energy_budget_closes():
    from granflow.solvers.diagnostics import energy_budget
    for sc in (granflow.Planar(), granflow.Annular()):
        b = energy_budget(granflow.solve(sc))
        assert abs(b["fast_imbalance"]) < 1e-4
        assert abs(b["bed_imbalance"]) < 1e-4
        # The bed's neglected production is reported and positive.
        assert b["production_bed"] > 0
        assert 0 < b["work_bed"] < b["work_wall"]


@pytest.mark.parametrize("V", [0.2, 0.0015])
def test_invariants_of_states_without_fast_flow(V):
    sc = granflow.Planar(V=V) if V > 0.01 else granflow.Planar(h=7, V=V, g=0.24)
    res = granflow.solve(sc)
    assert res.success and res.delta == 0.0
    assert check_invariants(res) == []


def _agree_or_other_state(tr, bv):
    """The transient state equals the BVP's, or is another steady state of the model.

    Between the fold and the onset several states coexist at one V (delta = 0,
    an unstable thin layer and a stable thicker one); the BVP then returns the
    delta = 0 state while the transient from rest may reach the thick one. That
    one is checked by prescribing its delta to the BVP, which must give back V.
    """
    if abs(tr.delta - bv.delta) <= max(2e-3 * bv.delta, 0.02):
        assert tr.S == pytest.approx(bv.S, rel=2e-3)
        return
    other = granflow.solve_bvp(tr.scene, delta=tr.delta)
    assert other.success, other.message
    assert other.scene.V == pytest.approx(tr.scene.V, rel=1e-2)
    assert other.S == pytest.approx(tr.S, rel=1e-2)


TRANSIENT_SETTINGS = settings(max_examples=6, derandomize=True, deadline=None,
                              suppress_health_check=[HealthCheck.too_slow])


@TRANSIENT_SETTINGS
@given(scene=st.sampled_from(["planar", "annular"]), **box)
def test_transient_states_satisfy_invariants_and_match_the_bvp(scene, log_g, log_h, log_V, e,
                                                               eps, psi):
    mat = granflow.Material(e=e, eps=eps, psi=psi)
    if scene == "planar":
        sc = granflow.Planar(h=10 ** log_h, V=10 ** log_V, g=10 ** log_g, material=mat)
    else:
        sc = granflow.Annular(h=10 ** log_h, V=10 ** log_V, material=mat)
    with np.errstate(all="raise"):
        tr = granflow.solve(sc, method="transient")
        bv = granflow.solve(sc, method="bvp")
    _check(tr)
    if tr.success and bv.success and tr.delta < sc.h - 1e-6:
        _agree_or_other_state(tr, bv)
