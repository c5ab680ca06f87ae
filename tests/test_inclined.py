"""Flow down a bumpy incline with a free surface: closed forms, both methods, checks, branches.

The full tables (the BVP/transient agreement over theta and H, the deep-flow
limit up to H = 160) are in validation/inclined.py; these are the lean cases.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
from scipy.optimize import brentq

import granflow
from granflow import ANNULAR_PAPER, PLANAR_PAPER, Inclined, ModelOptions
from granflow.cli import main
from granflow.physics import closures, incline
from granflow.scenes.boundaries import FreeSurface, check_layout
from granflow.solvers.incline_checks import energy_balance, node_checks

OPTIONS = [None, ModelOptions(correlation_length="floor"), ModelOptions(correlation_prefactor="2J")]
KEYS = ("u_surface", "u_mean", "u_slip", "mass_flux", "hold_up", "froude")


def _balance_residual(nu, theta, mat, opt):
    """s u' - Gamma of a uniform state at T = 1 (it scales as T^3/2), from the closures alone."""
    T = 1.0
    p = closures.pressure(nu, T, mat)
    s = p * math.tan(theta)
    du = s / closures.viscosity(p, T, mat)
    L = closures.correlation_length(nu, T, du, mat, opt)
    return s * du - closures.dissipation(closures.nu2g0(nu, mat), T, L, mat)


@pytest.mark.parametrize("mat", [PLANAR_PAPER, ANNULAR_PAPER], ids=["planar set", "annular set"])
@pytest.mark.parametrize("opt", OPTIONS, ids=["printed", "floor", "2J"])
def test_core_and_window_closed_forms_match_numerical_roots(mat, opt):
    lo, hi = incline.angle_window(mat, opt)
    for frac in (0.1, 0.5, 0.9):
        theta = lo + frac * (hi - lo)
        root = brentq(_balance_residual, 1e-9, mat.nu_c - 1e-12, args=(theta, mat, opt), xtol=1e-14)
        assert float(incline.core_volume_fraction(theta, mat, opt)) == pytest.approx(root, abs=1e-11)
    # theta_min: the uniform state at nu_c balances; theta_max: the one at nu -> 0 (or L_core = 1)
    edge = mat.nu_c * (1 - 1e-13)
    t_min = brentq(lambda t: _balance_residual(edge, t, mat, opt), 0.1, 1.4, xtol=1e-13)
    assert lo == pytest.approx(t_min, abs=1e-9)
    if opt is not None and opt.correlation_length == "floor":
        L1 = lambda t: float(incline.core_correlation_length(t, mat)) - 1.0   # noqa: E731
        assert hi == pytest.approx(brentq(L1, 0.1, 1.5, xtol=1e-13), abs=1e-9)
    else:
        t_max = brentq(lambda t: _balance_residual(1e-12, t, mat, opt), 0.1, 1.5, xtol=1e-13)
        assert hi == pytest.approx(t_max, abs=1e-6)
    # nu_core falls as theta grows (the bulk volume fraction of the discrete-element studies)
    thetas = np.linspace(lo, hi, 12)[1:-1]
    assert np.all(np.diff(incline.core_volume_fraction(thetas, mat, opt)) < 0)


def test_the_shear_rate_ratio_is_the_closed_form():
    J = closures.J_coefficient(0.9)
    th = math.radians(23.0)
    assert float(incline.shear_rate_ratio(th, PLANAR_PAPER)) == pytest.approx(
        5 * math.sqrt(math.pi) * 1.9 * math.tan(th) / (4 * J), rel=1e-14)


def test_scene_states_its_layout_units_and_window():
    sc = Inclined(theta=22, H=15)
    assert isinstance(sc.top, FreeSurface) and sc.top.position == 15.0 and sc.interface is None
    assert sc.bottom.position == 0.0 and sc.bottom.normal == -1 and sc.bottom.velocity == 0.0
    assert sc.V is None and not sc.pressure_is_known and sc.slope == pytest.approx(math.tan(math.radians(22)))
    assert sc.pressure_reference == (15.0, 0.0)
    assert sc.solved_pressure_gradient(0.5, 0.0, 3.0) == pytest.approx(-0.5 * math.cos(math.radians(22)))
    d = sc.describe()
    assert (d["theta"], d["H"]) == (22.0, 15.0) and "rho_p g d" in d["units"]
    assert d["theta_min"] == pytest.approx(17.6955, abs=1e-4)
    assert d["theta_max"] == pytest.approx(29.8789, abs=1e-4)
    si = Inclined.from_si(d=2e-3, rho_p=2500.0, theta=24.0, H=0.04)
    assert si.H == pytest.approx(20.0) and si.units.velocity == pytest.approx(math.sqrt(9.81 * 2e-3))
    assert si.units.P == pytest.approx(2500 * 9.81 * 2e-3) and si.describe()["g_si"] == pytest.approx(9.81)
    assert sc.replace(theta=25).theta == 25 and sc.replace(H=30).top.position == 30.0
    with pytest.raises(ValueError, match="no moving wall"):
        sc.with_V(1.0)
    with pytest.raises(ValueError, match="part of the solution"):
        sc.pressure(1.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(theta=0.0), r"theta = 0.0 is out of range: allowed \(0, 90\)"),
    (dict(theta=95.0), r"theta = 95.0"),
    (dict(H=0.5), r"h = 0.5 is out of range"),
    (dict(options=ModelOptions(bed_energy="kinetic")), r"bed_energy = 'kinetic' is not allowed"),
    (dict(options=ModelOptions(pressure="centrifugal")), r"pressure = 'centrifugal'"),
    (dict(material=PLANAR_PAPER.replace(eps=0.2)), r"eps = 0.2 is out of range .* allowed \(0.246"),
])
def test_bad_input_is_refused_by_name(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Inclined(**kwargs)


def test_floor_option_takes_small_eps():
    sc = Inclined(theta=22.0, H=10.0, material=PLANAR_PAPER.replace(eps=0.2),
                  options=ModelOptions(correlation_length="floor"))
    assert sc.in_window


def test_outside_the_window_both_methods_fail_fast_and_name_it(capsys):
    for theta in (17.0, 30.5):
        sc = Inclined(theta=theta, H=20.0)
        lo, hi = sc.window
        for method in ("bvp", "transient"):
            t = time.perf_counter()
            res = granflow.solve(sc, method=method)
            assert time.perf_counter() - t < 5.0
            assert not res.success and res.status == 2
            assert f"{lo:.4f}" in res.message and f"{hi:.4f}" in res.message
            assert all(v is None for k, v in res.summary().items() if k in KEYS)
    assert main(["solve", "inclined", "--theta", "31", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["success"] is False and "theta_min" in out["message"] and out["u_surface"] is None


def test_other_methods_and_engines_refuse_the_scene_by_name():
    sc = Inclined()
    for method in ("sharp", "fv"):
        with pytest.raises(ValueError, match="does not solve the inclined scene"):
            check_layout(sc, method)
    with pytest.raises(ValueError, match="engine = 'fipy' does not solve the inclined scene"):
        granflow.solve(sc, method="transient", engine="fipy")
    with pytest.raises(ValueError, match="delta and S cannot be prescribed"):
        granflow.solve_bvp(sc, delta=3.0)
    with pytest.raises(ValueError, match="no stability analysis"):
        granflow.branch(sc, 20, 22, stability=True)


@pytest.fixture(scope="module")
def pair():
    sc = Inclined(theta=22.0, H=10.0)
    return sc, granflow.solve(sc, tol=1e-8), granflow.solve(sc, method="transient")


def test_bvp_node_identities_and_energy_balances(pair):
    sc, ref, _ = pair
    assert ref.success, ref.message
    nodes = node_checks(ref)
    assert nodes["n"] > 50 and nodes["stress_ratio"] < 1e-12 and nodes["shear_rate"] < 1e-12
    bal = energy_balance(ref)
    assert abs(bal["imbalance"]) < 1e-6 and abs(bal["work_imbalance"]) < 1e-6
    assert bal["base_flux"] > 0          # here the base supplies energy (slip work beats its dissipation)
    # the hold-up carried by the base is the normal balance's p(0) / cos(theta)
    out = sc.outcomes(ref)
    assert out["hold_up"] == pytest.approx(ref.p[0] / math.cos(math.radians(22.0)), rel=1e-5)
    assert ref.S == pytest.approx(ref.p[0] * sc.slope, rel=1e-12)
    assert ref.u[0] == pytest.approx(ref.u_slip) and np.all(np.diff(ref.u) > 0)
    assert ref.nu[-1] == 0.0 and ref.p[-1] == 0.0 and ref.Q[-1] == 0.0 and ref.T[-1] > 0


def test_transient_discrete_identities_and_energy_balance(pair):
    sc, _, res = pair
    assert res.success, res.message
    nodes = node_checks(res)
    assert nodes["stress_ratio"] < 1e-8 and nodes["shear_rate"] < 1e-8
    bal = energy_balance(res)
    assert abs(bal["imbalance"]) < 1e-8
    assert abs(bal["work_imbalance"]) < 2e-3          # not a telescoping sum: discretisation error


def test_both_methods_agree(pair):
    sc, ref, res = pair
    a, b = ref.summary(), res.summary()
    for k in KEYS:
        assert abs(b[k] / a[k] - 1.0) < 5e-3, k
    other = Inclined(theta=26.0, H=20.0, material=ANNULAR_PAPER)
    a, b = (granflow.solve(other, method=m).summary() for m in ("bvp", "transient"))
    assert a["success"] and b["success"]
    for k in KEYS:
        assert abs(b[k] / a[k] - 1.0) < 5e-3, k


def test_transient_converges_to_the_bvp_with_the_mesh(pair):
    sc, ref, _ = pair
    errs = []
    for dx in (0.2, 0.1, 0.05):
        r = granflow.solve(sc, method="transient", initial=ref, dx_fine=dx)
        assert r.success
        errs.append(max(abs(r.summary()[k] / ref.summary()[k] - 1) for k in KEYS))
    assert errs[0] / errs[1] > 2.5 and errs[1] / errs[2] > 2.5


def test_deep_flow_limit():
    theta = 22.0
    gaps, ratios = [], []
    for H in (20.0, 40.0, 80.0, 160.0):
        sc = Inclined(theta=theta, H=H)
        r = granflow.solve(sc)
        assert r.success, r.message
        gaps.append(abs(np.interp(0.5 * H, r.y, r.nu) - sc.nu_core))
        ratios.append((r.u[-1] - np.interp(0.5 * H, r.y, r.u)) / (sc.bagnold_coefficient * (0.5 * H) ** 1.5))
    gaps = np.array(gaps)
    assert np.all(gaps[:-1] / gaps[1:] > 3.0) and gaps[-1] < 1e-4
    dev = np.abs(np.array(ratios) - 1.0)
    assert dev[-1] < 1e-2 and dev[-1] < 0.2 * dev[0]


def test_cli_json_carries_the_incline_outcomes(capsys):
    assert main(["solve", "inclined", "--theta", "24", "--H", "10", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    ref = granflow.solve(Inclined(theta=24, H=10))
    for k in KEYS:
        assert out[k] == pytest.approx(ref.summary()[k], rel=1e-9), k
    assert out["froude"] == pytest.approx(out["u_mean"] / math.sqrt(10 * math.cos(math.radians(24))))
    assert out["theta"] == 24.0 and out["H"] == 10.0
    assert main(["solve", "inclined", "--V", "1"]) == 2
    assert "--theta --H" in capsys.readouterr().err


def test_branch_over_theta_and_H_passes_through_direct_solves(tmp_path):
    sc = Inclined(theta=22.0, H=10.0)
    bt = granflow.branch(sc, 21.0, 23.0, parameter="theta", out=tmp_path / "theta.csv")
    assert bt.success and bt.value[0] == 21.0 and bt.value[-1] == 23.0 and len(bt) >= 5
    assert np.all(np.diff(bt.froude) > 0) and np.all(np.diff(bt.hold_up) < 0)
    direct = granflow.solve(sc.replace(theta=bt.value[2])).summary()
    assert bt.u_mean[2] == pytest.approx(direct["u_mean"], rel=1e-5)
    assert (tmp_path / "theta.csv").read_text().count("\n") == len(bt) + 1
    bh = granflow.branch(sc, 5.0, 20.0, parameter="H")
    assert bh.success and np.all(np.diff(bh.froude) > 0)
    assert bh.froude[-1] == pytest.approx(granflow.solve(sc.replace(H=20.0)).summary()["froude"], rel=1e-5)


def test_physical_start_up_reaches_the_same_steady_state(pair):
    """Time-accurate steps from the uniform core (its pressure made consistent with the rows)."""
    sc, _, res = pair
    phys = granflow.solve(sc, method="transient", mode="physical")
    assert phys.success, phys.message
    assert phys.info["physical_status"] == "steady" and phys.info["physical_steps"] > 10
    for k in KEYS:
        assert phys.summary()[k] == pytest.approx(res.summary()[k], rel=1e-6), k


def test_the_materials_g0_follows_into_the_incline():
    """nu_core and the window do not depend on g0; the core's T, Bagnold's A and the flow do."""
    paper = Inclined(theta=22.0, H=10.0)
    cs = Inclined(theta=22.0, H=10.0, material=PLANAR_PAPER.replace(g0="carnahan-starling"))
    assert cs.nu_core == pytest.approx(paper.nu_core, rel=1e-14) and cs.window == paper.window
    assert cs.bagnold_coefficient > 1.5 * paper.bagnold_coefficient
    a, b = (granflow.solve(cs, method=m).summary() for m in ("bvp", "transient"))
    assert a["success"] and b["success"]
    for k in KEYS:
        assert abs(b[k] / a[k] - 1.0) < 5e-3, k
    assert a["u_surface"] > 1.5 * granflow.solve(paper).summary()["u_surface"]
