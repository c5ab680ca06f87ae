"""The radial distribution functions in every method: the steady methods agree under each g0,
``granflow.branch`` passes each fold, every stability method takes each g0.

The independent checks: the BVP against the finite-volume transient solver (two
discretisations of the same equations), prescribed-delta solves on both sides of
each traced fold, the sharp-interface stability model against the finite-volume
one, and Torquato's g0 against the paper's at a rescaled temperature (above the
freezing fraction it is the paper's g0 times C/2, so T scales by 2/C and V by
(2/C)^1/2 while delta, S and nu do not change).
"""

import math

import numpy as np
import pytest

import granflow
from granflow import ANNULAR_PAPER, PLANAR_PAPER, Annular, Planar
from granflow.physics.radial import G0_MODELS, carnahan_starling
from granflow.solvers.diagnostics import check_invariants
from granflow.studies import state_stability
from granflow.studies.stability.verdicts import METHODS

G0S = ("carnahan-starling", "torquato", "chialvo-sundaresan")
KINDS = ("planar", "annular")


def scene(kind: str, g0: str, **kw):
    base = PLANAR_PAPER if kind == "planar" else ANNULAR_PAPER
    cls = Planar if kind == "planar" else Annular
    return cls(material=base.replace(g0=g0), **kw)


_STATES: dict = {}


def states(kind: str, g0: str):
    """(BVP, transient) at the paper's case of the scene under g0, solved once per module."""
    key = (kind, g0)
    if key not in _STATES:
        sc = scene(kind, g0)
        _STATES[key] = (granflow.solve(sc, method="bvp"), granflow.solve(sc, method="transient"))
    return _STATES[key]


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("g0", G0S)
def test_bvp_and_transient_agree_under_each_g0(g0, kind):
    b, t = states(kind, g0)
    assert b.success and t.success, (b.message, t.message)
    assert abs(t.delta - b.delta) <= max(1e-3 * b.delta, 0.01)
    assert abs(t.S - b.S) <= 1e-3
    assert check_invariants(b) == [] and check_invariants(t) == []
    # the closure matters: S differs from the paper's g0 by far more than the tolerance
    paper = states(kind, "paper")[0]
    assert abs(b.S - paper.S) > 1e-2
    m = b.scene.material
    assert np.all(b.nu <= m.nu_c) and np.all(b.nu[b.y > b.scene.h - b.delta + 1e-9] < m.nu_E)


def test_torquato_is_the_paper_at_a_rescaled_temperature():
    C = carnahan_starling(0.49) * (0.587 - 0.49)
    k = math.sqrt(2.0 / C)                     # V scale; T scales by k^2
    for kind, V in (("planar", 2.0), ("annular", 2.5)):
        t = states(kind, "torquato")[0]
        assert np.min(t.nu) > 0.49             # the dense branch everywhere
        p = granflow.solve_bvp(scene(kind, "paper", V=V / k))
        assert t.delta == pytest.approx(p.delta, rel=1e-7)
        assert t.S == pytest.approx(p.S, rel=1e-7)
        assert t.T[-1] == pytest.approx(k * k * p.T[-1], rel=1e-7)
        assert t.nu[-1] == pytest.approx(p.nu[-1], rel=1e-9)


def test_carnahan_starling_bed_is_jammed_at_nu_c():
    """Below T_c = 0.933 T_E the Carnahan-Starling g0 has no nu <= nu_c: nu = nu_c there."""
    ratio = G0_MODELS["carnahan-starling"].jamming_ratio(0.587, 0.58)
    for kind in KINDS:
        b, t = states(kind, "carnahan-starling")
        for r in (b, t):
            T_E = r.scene.switch_temperature(r.y)
            cold = r.T < 0.999 * ratio * T_E
            assert np.count_nonzero(cold) > 10 and np.all(r.nu[cold] == 0.587)
            assert np.all(r.nu[~cold] < 0.587)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("g0", G0S)
def test_branch_passes_the_fold_under_each_g0(g0, kind):
    sc = scene(kind, g0)
    on = granflow.onset_velocity(sc)
    b = granflow.branch(sc, 0.9 * on, 1.02 * on)
    assert b.success, b.message
    assert len(b.fold_points) == 1
    f = b.fold_points[0]
    assert f.converged and f.extremum == "min" and f.V < on
    fast = b.branch >= 1
    assert b.delta[fast].min() < 0.1 * f.delta and b.delta[fast].max() > 2 * f.delta
    # independent: the prescribed-delta BVP needs a larger V on both sides of the fold
    for d in (0.7 * f.delta, 1.3 * f.delta):
        r = granflow.solve_bvp(sc, delta=d)
        assert r.success and f.V < r.scene.V < f.V + 0.05 * on


@pytest.mark.parametrize("g0", G0S)
def test_every_stability_method_takes_each_g0(g0):
    b, t = states("annular", g0)
    by = {m: state_stability(b if m == "sharp" else t, method=m) for m in METHODS}
    assert set(by) == {"sharp", "fv"}
    for m, v in by.items():
        assert v.success and v.verdict == "stable", (m, v.message)
    assert by["fv"].growth_rate == pytest.approx(by["sharp"].growth_rate, rel=0.05)
