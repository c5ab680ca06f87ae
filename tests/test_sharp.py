"""The sharp-interface model: steady state, convergence of the growth rate, the fold, input checks."""

import json
import math

import numpy as np
import pytest

import granflow
from granflow import solve_bvp
from granflow.solvers.linalg.eigen import rightmost_eigenvalues
from granflow.solvers.sharp import (
    SharpModel,
    build_layout,
    chebyshev,
    initial_state,
    linearise,
    newton,
    sharp_stability,
    wall_values,
)

PLANAR = granflow.Planar(h=70, g=0.05)
ANNULAR = granflow.Annular(h=50)


@pytest.fixture(scope="module")
def lower_planar():
    """The lower-segment state at V = 0.42774 (delta ~ 0.15, below the fold's 0.412)."""
    return solve_bvp(PLANAR, delta=0.15)


def test_chebyshev_differentiation_is_spectral():
    xi, D = chebyshev(16)
    f = np.exp(3 * xi)
    assert np.max(np.abs(D @ f - 3 * f)) < 1e-9 * np.max(f)
    assert xi[0] == 0.0 and xi[-1] == 1.0


def test_layout_follows_the_interface():
    lay = build_layout(70.0, 0.25, 1.87, 12)
    kinds = [d.kind for d in lay.domains]
    assert kinds[-1] == "fast" and kinds.count("fast") == 1 and kinds[0] == "bed"
    ends = [d.ends(lay.yI0) for d in lay.domains]
    assert ends[0][0] == 0.0 and ends[-1][1] == pytest.approx(70.0)
    for (_a0, b0), (a1, _b1) in zip(ends[:-1], ends[1:]):
        assert b0 == pytest.approx(a1)
    # moving y_I by 0.1 moves the interface and the layers above the deepest one, not the walls
    moved = [d.ends(lay.yI0 + 0.1) for d in lay.domains]
    assert moved[-1][0] == pytest.approx(lay.yI0 + 0.1) and moved[-1][1] == pytest.approx(70.0)
    assert moved[0][0] == 0.0


@pytest.mark.parametrize("scene, delta", [(PLANAR, 0.15), (ANNULAR, 0.04), (PLANAR, 7.4)])
def test_newton_polish_reproduces_the_bvp_state(scene, delta):
    st = solve_bvp(scene, delta=delta)
    lay = build_layout(scene.h, st.delta, scene.decay_length, 16)
    m = SharpModel(st.scene, lay, drive="velocity", free="V", V=st.V,
                   scales=dict(u=st.V, S=st.S, Q=0.01))
    x, rep = newton(m, initial_state(st, lay))
    assert rep["converged"], rep["message"]
    w = wall_values(m, x)
    # an independent computation of the same steady state: V and S agree with the BVP
    assert abs(w["V"] - st.V) < 1e-7 and abs(w["S"] - st.S) < 1e-7
    assert w["delta"] == pytest.approx(st.delta, abs=1e-12)
    assert w["T_E"] == pytest.approx(float(scene.switch_temperature(scene.h - delta)), rel=1e-12)


def test_eulerian_interface_column_vanishes_in_the_fast_interior(lower_planar):
    """At fixed height the fast-flow equations do not see where the interface is."""
    lin = linearise(lower_planar, 16)
    lay, J = lin["layout"], lin["J"]
    fast = lay.first_fast
    rows = np.r_[lay.u_slice(fast)][1:-1]
    scale = np.max(np.abs(J[rows, :-1]))
    assert np.max(np.abs(J[rows, -1])) < 1e-8 * scale


@pytest.mark.parametrize("drive", ["velocity", "stress"])
def test_growth_rate_converges_with_n(lower_planar, drive):
    rates = []
    for n in (10, 14, 20):
        lin = linearise(lower_planar, n, drive)
        w = rightmost_eigenvalues(lin["J"], lin["M"], k=2, method="dense",
                                                          vectors=False).eigenvalues
        rates.append(w[0].real)
    rates = np.array(rates)
    assert np.all(np.abs(np.diff(rates)) < 1e-5 * abs(rates[-1]))
    res = sharp_stability(lower_planar, drive=drive, n=12, k=3)
    assert res.success and res.converged, res.message
    assert res.verdict == "unstable" and res.stable is False
    assert res.rate_error < 1e-4 * abs(res.growth_rate)
    assert res.growth_rate == pytest.approx(rates[-1], rel=1e-5)


def test_finite_volume_rate_approaches_the_sharp_rate(lower_planar):
    """The FV model (another discretisation of the same equations) at fine spacing."""
    from granflow.solvers.transient import jacobian, solve_transient
    from granflow.studies.stability.verdicts import model_of
    ref = sharp_stability(lower_planar, drive="stress", n=12).growth_rate
    tr = solve_transient(lower_planar.scene, initial=lower_planar, dx_fine=0.0125)
    assert tr.success and abs(tr.delta - lower_planar.delta) < 0.01
    model, x = model_of(tr, "stress")
    fv = rightmost_eigenvalues(jacobian(model, x), model.mass(x), k=2)
    assert fv.success
    assert abs(fv.growth_rate - ref) < 0.05 * ref


def test_an_eigenvalue_crosses_zero_at_the_fold():
    """Velocity driving: one real eigenvalue changes sign where V(delta) turns (delta ~ 0.1888).

    Below the fold one eigenvalue is unstable; above it two are (a real one has
    crossed zero). Across a fold the count of unstable eigenvalues changes by
    exactly one: a complex pair would change it by two.
    """
    counts, Vs = [], []
    for d in (0.1838, 0.1938):
        st = solve_bvp(ANNULAR, delta=d, tol=1e-10)
        Vs.append(st.V)
        res = sharp_stability(st, drive="velocity", n=10, n_check=14, k=6)
        assert res.success, res.message
        counts.append(int(np.sum(res.eigenvalues.real > 0)))
    assert counts == [1, 2]
    assert max(Vs) - 0.377308 < 1e-4          # both within 1e-4 in V of the fold


def test_state_without_fast_flow_is_stable():
    st = solve_bvp(granflow.Annular(V=0.2))
    assert st.delta == 0.0
    for drive in ("velocity", "stress"):
        res = sharp_stability(st, drive=drive, n=10)
        assert res.success and res.verdict == "stable", res.message
        assert res.growth_rate < 0 and res.converged
    assert "V" in res.to_dict() and res.to_dict()["delta"] == 0.0


@pytest.mark.parametrize("options", [granflow.ModelOptions(interface_L="bed"),
                                     granflow.ModelOptions(bed_flux="continuous"),
                                     granflow.ModelOptions(correlation_length="floor")])
def test_model_options_are_honoured(options):
    """With each option the polished state is the BVP's with the same option."""
    scene = granflow.Annular(h=50, V=1.0, options=options)
    st = solve_bvp(scene, tol=1e-10)
    res = sharp_stability(st, n=16, n_check=20, k=2)
    assert res.success, res.message
    check = res.info["runs"][1]["steady_check"]
    assert abs(check["dV"]) < 1e-9 and abs(check["dS"]) < 1e-9


def test_result_is_json_ready_and_never_nan(lower_planar):
    res = sharp_stability(lower_planar, n=10, k=2, vectors=False)
    d = json.loads(json.dumps(res.to_dict()))
    assert d["method"] == "sharp" and d["drive"] == "velocity"
    assert all(v is None or not (isinstance(v, float) and math.isnan(v)) for v in d.values())
    assert res.eigenvectors is None and len(d["eigenvalues"]) == 2


def test_bad_input_is_rejected(lower_planar):
    with pytest.raises(TypeError, match="SteadyState"):
        sharp_stability("state")
    with pytest.raises(ValueError, match="drive"):
        sharp_stability(lower_planar, drive="force")
    with pytest.raises(ValueError, match="n = 4"):
        sharp_stability(lower_planar, n=4)
    with pytest.raises(ValueError, match="n_check"):
        sharp_stability(lower_planar, n=12, n_check=12)
    failed = granflow.SteadyState(success=False, status=2, message="x", method="bvp",
                                  scene=PLANAR)
    with pytest.raises(ValueError, match="converged"):
        sharp_stability(failed)
    tr = granflow.SteadyState(success=True, status=0, message="ok", method="transient",
                              scene=PLANAR, delta=0.1, S=0.5, u_slip=0.1, y=np.zeros(2),
                              u=np.zeros(2), nu=np.zeros(2), T=np.ones(2), Q=np.zeros(2))
    with pytest.raises(ValueError, match="method='bvp'"):
        sharp_stability(tr)


def test_failed_polish_is_a_result_not_an_exception(lower_planar):
    """A state far from any steady state: Newton fails, the result says so."""
    import copy
    bad = copy.copy(lower_planar)
    bad.info = dict(lower_planar.info)
    fl = dict(bad.info["fast_layer"])
    y = fl["y"].copy()
    y[0] += 30.0                          # ln T off by 30: T 1e13 times too hot
    fl["y"] = y
    bad.info["fast_layer"] = fl
    res = sharp_stability(bad, n=10)
    assert not res.success and res.status == 2
    assert res.growth_rate is None and res.verdict is None
    assert "polished" in res.message
