"""The finite-volume transient solver against the BVP reference and its own invariants."""

from __future__ import annotations

import numpy as np
import pytest

import granflow
from granflow.physics import boundary, closures
from granflow.scenes import Annular, Planar
from granflow.solvers.transient import TransientModel, TransientOptions, default_mesh, solve_transient


def _delta_tol(delta):
    return max(1e-3 * delta, 0.01)


def _velocity_errors(res, ref):
    """Fast flow: max |u - u_ref| / V; bed: max relative error down to u_ref/V = 1e-6."""
    V = res.scene.V
    u_ref = np.interp(res.y, ref.y, ref.u)
    fast = res.y >= res.scene.h - ref.delta
    e_fast = float(np.max(np.abs(res.u[fast] - u_ref[fast])) / V) if fast.any() else 0.0
    bed = ~fast & (u_ref > 1e-6 * V)
    e_bed = float(np.max(np.abs(res.u[bed] / u_ref[bed] - 1.0))) if bed.any() else 0.0
    return e_fast, e_bed


CASES = {
    "planar V=2": Planar(h=70.0, V=2.0, g=0.05),
    "annular h=50 V=2.5": Annular(h=50.0, V=2.5),
    "planar V=0.2 (no fast flow)": Planar(h=70.0, V=0.2, g=0.05),
}


@pytest.fixture(scope="module")
def solutions():
    out = {}
    for name, sc in CASES.items():
        out[name] = (solve_transient(sc), granflow.solve(sc, method="bvp"))
    return out


@pytest.mark.parametrize("name", list(CASES))
def test_steady_state_agrees_with_bvp(solutions, name):
    res, ref = solutions[name]
    assert res.success, res.message
    assert ref.success, ref.message
    assert res.method == "transient"
    assert abs(res.delta - ref.delta) <= _delta_tol(ref.delta)
    assert abs(res.S / ref.S - 1.0) <= 1e-3
    e_fast, e_bed = _velocity_errors(res, ref)
    assert e_fast <= 1e-3
    assert e_bed <= 1e-2


@pytest.mark.parametrize("name", list(CASES))
def test_results_are_finite_and_physical(solutions, name):
    res, _ = solutions[name]
    for a in (res.y, res.u, res.nu, res.T, res.Q):
        assert np.all(np.isfinite(a))
    assert np.all(res.T > 0)
    assert np.all(res.nu <= res.scene.material.nu_c)
    assert np.all(np.diff(res.y) > 0) and res.y[0] == 0.0 and res.y[-1] == res.scene.h
    assert res.info["converged"] and res.info["residual"] < 1e-9
    s = res.summary()
    assert s["method"] == "transient" and s["delta"] == pytest.approx(res.delta)


def test_no_fast_flow_state_has_zero_delta(solutions):
    res, ref = solutions["planar V=0.2 (no fast flow)"]
    assert res.delta == 0.0
    assert np.all(res.nu >= res.scene.material.nu_E * (1 - 1e-12))
    # T at the wall of the state without fast flow
    assert res.T_wall == pytest.approx(ref.T_wall, rel=1e-3)


def test_interface_flux_is_the_papers(solutions):
    """NOTES point 3: the converged flux into the bed is Eq. (13), computed here independently."""
    res, _ = solutions["planar V=2"]
    sc = res.scene
    m = TransientModel(sc, default_mesh(sc, fine_depth=res.info["fine_depth"]))
    f = m.interface_flux(res.info["state"])
    yE = f["y_E"]
    assert yE == pytest.approx(sc.h - res.delta)
    mat = sc.material
    T_E = float(sc.switch_temperature(yE))
    p_E = float(sc.pressure(yE))
    du_E = res.S / float(closures.viscosity(p_E, T_E, mat))        # planar: s = S
    L_E = float(closures.correlation_length(mat.nu_E, T_E, du_E, mat, sc.options))
    Q13 = float(boundary.bed_energy_flux(p_E, T_E, L_E, mat, sc.options))
    assert f["Q_paper"] == pytest.approx(Q13, rel=1e-3)
    # the flux the discrete solution actually carries, seen from both sides of the switch
    assert f["Q_fast"] == pytest.approx(Q13, rel=2e-3)
    assert f["Q_bed"] == pytest.approx(Q13, rel=2e-3)
    # and it differs from the fast-flow conductivity (5) at nu_E times T' = T/lambda
    k5 = float(closures.conductivity(closures.nu2g0_from_pressure(p_E, T_E, mat), T_E, mat))
    assert abs(-k5 * T_E / sc.decay_length / Q13 - 1.0) > 0.05


def test_discrete_bed_is_exactly_exponential(solutions):
    """In the bed T_{i+1}/T_i = exp(dy/lambda) on any (coarse) cells."""
    res, _ = solutions["annular h=50 V=2.5"]
    sc = res.scene
    y, T, nu = res.y[1:-1], res.T[1:-1], res.nu[1:-1]
    bed = nu > sc.material.nu_E
    bed[np.nonzero(bed)[0][-3:]] = False          # stay clear of the switch cell
    yb, Tb = y[bed], T[bed]
    slope = np.diff(np.log(Tb)) / np.diff(yb)
    assert np.diff(yb).max() > 0.5                 # coarse cells are involved
    np.testing.assert_allclose(slope, 1.0 / sc.decay_length, rtol=1e-6)


def test_physical_and_pseudo_modes_reach_the_same_state():
    sc = Planar(h=12.0, V=1.0, g=0.05)
    a = solve_transient(sc, mode="pseudo", dx_fine=0.2)
    b = solve_transient(sc, mode="physical", dx_fine=0.2)
    assert a.success and b.success, (a.message, b.message)
    assert b.info["physical_time"] > 0 and b.info["physical_steps"] > 10
    assert b.delta == pytest.approx(a.delta, abs=1e-6)
    assert b.S == pytest.approx(a.S, rel=1e-7)
    np.testing.assert_allclose(b.u, a.u, rtol=1e-5, atol=1e-8)
    np.testing.assert_allclose(np.log(b.T), np.log(a.T), atol=1e-5)


def test_warm_start_needs_fewer_steps(solutions):
    sc = CASES["planar V=2"].with_V(2.2)
    cold = solve_transient(sc)
    warm = solve_transient(sc, initial=solutions["planar V=2"][0])
    warm_bvp = solve_transient(sc, initial=solutions["planar V=2"][1])
    assert cold.success and warm.success and warm_bvp.success
    assert warm.info["steps"] < cold.info["steps"]
    assert warm_bvp.info["steps"] < cold.info["steps"]
    assert warm.delta == pytest.approx(cold.delta, abs=1e-5)
    assert warm_bvp.S == pytest.approx(cold.S, rel=1e-4)      # another mesh


def test_budget_exhausted_returns_failure_without_raising():
    res = solve_transient(Planar(), max_steps=2)
    assert res.success is False
    assert res.status == 1
    assert "not converged" in res.message and res.info["steps"] <= 2


def test_perturbed_steady_state_relaxes_back(solutions):
    res, _ = solutions["planar V=2"]
    y_top = res.scene.h

    def bump(y):
        return 0.02 * np.exp(-((y - y_top + 3.0) / 1.5) ** 2), 0.1 * np.exp(-((y - y_top + 3.0) / 1.5) ** 2)

    back = solve_transient(res.scene, initial=res, perturbation=bump)
    assert back.success
    assert back.delta == pytest.approx(res.delta, abs=1e-6)
    assert back.S == pytest.approx(res.S, rel=1e-7)


@pytest.mark.parametrize("bottom", [0.0, 9000.0])
def test_mesh_geometry_is_fipys(bottom):
    """The NumPy geometry of a mesh is FiPy's Grid1D's, to the last bit (the grid is built lazily)."""
    from granflow.solvers.transient.mesh import build_mesh
    m = build_mesh(1e4 if bottom else 70.0, 10.0, 0.0076, bottom=bottom)
    assert m._fipy_mesh is None
    g = m.fipy_mesh
    assert np.array_equal(m.dx, np.asarray(g.cellVolumes))
    assert np.array_equal(m.yc, np.asarray(g.cellCenters.value[0]))
    assert np.array_equal(m.yf, np.asarray(g.faceCenters.value[0]))


def test_model_api_residual_mass_and_run():
    sc = Annular(h=15.0, V=1.0)
    m = TransientModel(sc, 60, mode="physical")
    assert m.mesh.fipy_mesh.numberOfCells == m.n
    assert float(np.sum(m.mesh.fipy_mesh.cellVolumes)) == pytest.approx(sc.h)
    res = solve_transient(sc, initial=None, n_cells=60)
    x = m.state_from_profiles(res.y, res.u, res.T)
    R = m.residual(x)
    M = m.mass(x)
    assert R.shape == M.shape == (2 * m.n,)
    assert np.all(M > 0)
    # mass of phi = ln T is (3/2) nu T
    u, phi = m.split(x)
    nu, _ = closures.nu_from_pressure(sc.pressure(m.yc), np.exp(phi), sc.material)
    np.testing.assert_allclose(M[m.n:], 1.5 * nu * np.exp(phi), rtol=1e-12)
    # a physical run from rest heats the wall region and moves the grains, bounded
    x0 = m.rest_state()
    t, xs, info = m.run(0.05, x0, dt0=1e-5, rtol=1e-2, max_steps=400)
    assert info["status"] == "t_end" and t[-1] == pytest.approx(0.05)
    assert xs.shape == (t.size, 2 * m.n)
    assert np.all(np.isfinite(xs))
    assert xs[-1, m.n - 1] > 0.0                 # top cell set in motion
    assert xs[-1, 2 * m.n - 1] > x0[2 * m.n - 1]  # and heated by the wall
    t2, xs2, info2 = m.run(1e3, x0, max_steps=3)
    assert info2["status"] == "budget" and info2["steps"] == 3


def test_adiabatic_bottom_option_converges():
    sc = Planar(h=15.0, V=1.0, g=0.05)
    a = solve_transient(sc, bottom="adiabatic", dx_fine=0.2)
    b = solve_transient(sc, bottom="bed", dx_fine=0.2)
    assert a.success and b.success
    assert a.info["bottom"] == "adiabatic"
    # with zero flux at y = 0 the bottom temperature profile is flat there
    assert abs(np.log(a.T[2] / a.T[1])) < abs(np.log(b.T[2] / b.T[1]))


def test_dispatch_through_solve():
    res = granflow.solve(Planar(h=10.0, V=0.1), method="transient")
    assert res.method == "transient" and res.success and res.delta == 0.0


@pytest.mark.parametrize("kw", [dict(mode="fast"), dict(bottom="wall"), dict(tol=0.0),
                                dict(max_steps=0), dict(frobnicate=1)])
def test_bad_input_raises_value_error(kw):
    with pytest.raises(ValueError):
        solve_transient(Planar(), **kw)


def test_delta_varies_continuously_with_V():
    """The sub-cell switch: delta(V) on a fixed mesh has no cell-size jumps."""
    sc = Planar(h=20.0, V=1.0, g=0.05)
    mesh = default_mesh(sc, fine_depth=10.0, dx_fine=0.25)
    deltas = []
    prev = None
    Vs = np.linspace(1.0, 1.08, 9)
    for V in Vs:
        m = TransientModel(sc.with_V(V), mesh)
        from granflow.solvers.transient.stepping import pseudo_transient
        out = pseudo_transient(m, m.rest_state() if prev is None else prev, tol=1e-10)
        assert out["converged"]
        prev = out["x"]
        deltas.append(m.profiles(prev)["delta"])
    d = np.diff(deltas)
    assert np.all(d > 0)
    # smooth: no jumps of the order of the cell size as the crossing passes faces;
    # deviation from a quadratic fit far below the cell size 0.25
    fit = np.polyval(np.polyfit(Vs, deltas, 2), Vs)
    assert np.max(np.abs(deltas - fit)) < 0.01 * 0.25


def _column_by_column(m, x):
    from granflow.solvers.transient.coloured_jacobian import _fd_steps
    R0 = m.residual(x)
    h = _fd_steps(m, x)
    Jd = np.empty((x.size, x.size))
    for j in range(x.size):
        xp = x.copy()
        xp[j] += h[j]
        Jd[:, j] = (m.residual(xp) - R0) / h[j]
    return Jd


def test_coloured_jacobian_equals_column_by_column():
    """Interface cells folded into four colours: 8 residuals, the same matrix as 2n columns.

    The kappa part of a bed row is subtracted in the rows a group shares with
    an interface cell, whose round-off the small steps of u amplify: the two
    agree to 1e-10 of the largest entry (the differences themselves are
    accurate to ~1e-7), where differencing every column the same way gave 1e-12.
    """
    from granflow.solvers.transient.coloured_jacobian import jacobian
    sc = Annular(h=8.0, V=1.2)
    res = solve_transient(sc, dx_fine=0.25)
    m = TransientModel(sc, default_mesh(sc, fine_depth=res.info["fine_depth"], dx_fine=0.25))
    x = res.info["state"]
    ev = m.evaluate(x)
    assert ev.crossings                  # the non-local bed conductivity is involved
    calls = m.counters["residual_calls"]
    J = jacobian(m, x, ev.residual, ev).toarray()
    assert m.counters["residual_calls"] - calls == 8
    Jd = _column_by_column(m, x)
    assert np.max(np.abs(J - Jd)) <= 1e-10 * np.max(np.abs(Jd))
    # three crossings, two of them one cell apart: their columns are differenced one by one
    sc = Planar(h=15.0, V=1.5, g=0.1)
    res = solve_transient(sc, dx_fine=0.2)
    m = TransientModel(sc, default_mesh(sc, fine_depth=res.info["fine_depth"], dx_fine=0.2))
    y = res.info["state"].copy()
    k = m.n // 3
    y[m.n + k] = m.phisw_n[k] + 0.3
    assert len(m.evaluate(y).crossings) == 3
    J = jacobian(m, y).toarray()
    Jd = _column_by_column(m, y)
    assert np.max(np.abs(J - Jd)) <= 1e-10 * np.max(np.abs(Jd))


def test_fine_mesh_from_rest_is_reached_by_mesh_sequencing():
    """1600 fine cells from rest: the states at 4x and 16x coarser spacings start the solve."""
    sc = Planar(h=70.0, V=2.0, g=0.05)
    res = solve_transient(sc, n_cells=1600)
    assert res.success, res.message
    assert res.info["n_cells"] >= 1600
    levels = res.info["sequence"]
    assert [lv["success"] for lv in levels] == [True, True]
    assert levels[0]["dx_fine"] == pytest.approx(0.1) and levels[1]["dx_fine"] < 0.05
    assert sum(lv["steps"] for lv in levels) < res.info["steps"] < TransientOptions.MAX_STEPS["pseudo"]
    # the same discrete state as a warm start on that mesh
    warm = solve_transient(sc, n_cells=1600, fine_depth=res.info["fine_depth"],
                           initial=solve_transient(sc))
    assert warm.info["n_cells"] == res.info["n_cells"]
    assert res.delta == pytest.approx(warm.delta, abs=1e-6)
    assert res.S == pytest.approx(warm.S, rel=1e-8)


def test_steep_pressure_refines_the_spacing_to_the_bvp():
    """g = 50: the fine zone resolves the pressure scale height 1/(0.6 g) at the wall."""
    sc = Planar(h=70.0, V=2.0, g=50.0)
    res = solve_transient(sc)
    assert res.success, res.message
    assert res.info["dx_fine"] == pytest.approx(1.0 / (0.6 * 50.0 * 6.0))
    ref = granflow.solve_bvp(sc, guess=res)        # the BVP from this start (cold it fails at g = 50)
    assert ref.success, ref.message
    assert abs(res.delta - ref.delta) <= _delta_tol(ref.delta)
    assert abs(res.S / ref.S - 1.0) <= 1e-3
    assert solve_transient(Planar(h=70.0, V=2.0, g=0.5)).info["dx_fine"] == pytest.approx(0.1)


def test_physical_time_under_a_stress_that_stops_the_wall_fails_without_raising():
    """A stress-driven wall below its steady stress comes to rest: T at the wall collapses."""
    sc = Planar(h=10.0, V=0.5, g=0.05)
    res = solve_transient(sc, dx_fine=0.25)
    mesh = default_mesh(sc, fine_depth=res.info["fine_depth"], dx_fine=0.25)
    m = TransientModel(sc, mesh, mode="physical", drive="stress", S=0.3 * res.S)
    t, xs, info = m.run(1e4, res.info["state"], dt0=1e-3, max_steps=5000, rtol=0.1)
    assert info["status"] == "failed" and "time step fell" in info["message"]
    assert info["steps"] < 5000 and np.all(np.isfinite(xs)) and t[-1] < 1e4


@pytest.mark.parametrize("sc", [Planar(h=2000.0), Annular(h=1.0e4)])
def test_deep_gaps_converge_from_rest_and_agree_with_the_bvp(sc):
    """The mesh stops BED_DEPTH decay lengths below the fine zone, where the bed is at rest."""
    from granflow.solvers.transient.mesh import BED_DEPTH
    res = solve_transient(sc)
    ref = granflow.solve_bvp(sc)
    assert res.success and ref.success, (res.message, ref.message)
    assert res.info["mesh_bottom"] == pytest.approx(
        sc.h - res.info["fine_depth"] - BED_DEPTH * sc.decay_length, rel=1e-9)
    assert abs(res.delta - ref.delta) <= _delta_tol(ref.delta)
    assert abs(res.S / ref.S - 1.0) <= 1e-3
    assert res.y[0] == 0.0 and res.u[0] == 0.0 and np.all(np.isfinite(res.T))
    assert res.T[1] > 0 and "T underflows" in res.message       # T(0) ~ exp(-h/lambda)


@pytest.mark.parametrize("kind,g,h,V,e,eps,psi", [
    ("annular", 0.0, 3.14, 4.83, 0.922, 0.87, 0.632),
    ("annular", 0.0, 3.43, 1.14, 0.819, 0.694, 0.289),
    ("planar", 1.64e-6, 5.61, 0.496, 0.78, 0.403, 1.01)])
def test_thin_gaps_satisfy_the_invariants(kind, g, h, V, e, eps, psi):
    """Points of the stress test that broke an invariant: the energy budget of the profiles
    (the flux at the centre next to the interface read across the kink of Q) or the
    crossing of nu_E (h ~ 3 on the default spacing)."""
    from granflow.solvers.diagnostics import check_invariants, energy_budget
    from granflow.solvers.transient.resolution import CELLS_PER_GAP
    mat = granflow.Material(e=e, eps=eps, psi=psi)
    sc = Planar(h=h, V=V, g=g, material=mat) if kind == "planar" else Annular(h=h, V=V, material=mat)
    res = solve_transient(sc)
    assert res.success, res.message
    assert res.info["dx_fine"] == pytest.approx(h / CELLS_PER_GAP)
    assert check_invariants(res) == []
    if res.delta < h:
        assert abs(energy_budget(res)["interface_jump"]) < 2e-3


@pytest.mark.parametrize("kw,name", [(dict(initial="x"), "initial"), (dict(initial={"u": 1}), "initial"),
                                     (dict(perturbation="abc"), "perturbation")])
def test_initial_and_perturbation_of_the_wrong_type_are_named(kw, name):
    with pytest.raises(TypeError, match=f"^{name} must be"):
        granflow.solve(Planar(), method="transient", **kw)


def test_info_says_where_the_time_went():
    res = solve_transient(Planar(h=70.0, V=2.0, g=0.05))
    info, t = res.info, res.info["timing"]
    assert info["steps"] > 0 and info["seconds_per_step"] * info["steps"] <= res.seconds
    assert t["jacobians"] >= 1 and min(t["jacobian"], t["linear"], t["residual"]) > 0
    assert t["jacobian"] + t["linear"] + t["residual"] <= t["seconds"] <= res.seconds
