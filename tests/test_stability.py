"""Linear and nonlinear stability machinery on toy models with known spectra."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from granflow.studies.stability.verdicts import (
    finite_difference_jacobian,
    linear_stability,
    nonlinear_growth_rate,
)


class Toy:
    """M dx/dt = A (x - x*) + c (x - x*)^2 with known generalised eigenvalues."""

    def __init__(self, A, m, x_star, c=0.0):
        self.A, self.m, self.x_star, self.c = A, m, x_star, c

    def residual(self, x):
        d = x - self.x_star
        return self.A @ d + self.c * d ** 2

    def mass(self, x):
        return self.m

    def run(self, t_end, x0, n_out=200):
        sol = solve_ivp(lambda t, x: self.residual(x) / self.m, (0, t_end), x0,
                        t_eval=np.linspace(0, t_end, n_out), rtol=1e-10, atol=1e-14)
        return sol.t, sol.y.T


def _toy(sigmas, seed=0, c=0.0):
    rng = np.random.default_rng(seed)
    n = len(sigmas)
    P = rng.normal(size=(n, n)) + 3 * np.eye(n)
    m = rng.uniform(0.5, 2.0, n)
    # A = M P diag(sigma) P^-1 so that M^-1 A has eigenvalues sigma
    A = np.diag(m) @ P @ np.diag(sigmas) @ np.linalg.inv(P)
    return Toy(A, m, rng.normal(size=n), c)


def test_finite_difference_jacobian_of_linear_map_is_exact():
    toy = _toy([-1.0, -2.0, -3.0])
    J = finite_difference_jacobian(toy.residual, toy.x_star)
    assert np.allclose(J, toy.A, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("sigmas, verdict", [([-0.5, -2.0, -7.0], "stable"),
                                             ([0.3, -2.0, -7.0], "unstable")])
def test_linear_stability_recovers_generalised_eigenvalues(sigmas, verdict):
    toy = _toy(sigmas, c=0.1)
    res = linear_stability(toy, toy.x_star, n_eigs=3)
    assert res.verdict == verdict
    assert res.stable == (verdict == "stable")
    assert np.allclose(np.sort(res.eigenvalues.real)[::-1], sorted(sigmas, reverse=True), rtol=1e-5)
    assert res.growth_rate == pytest.approx(max(sigmas), rel=1e-5)
    assert res.residual_norm < 1e-12


@pytest.mark.parametrize("sigma0", [-0.5, 0.2])
def test_nonlinear_growth_matches_linear_rate(sigma0):
    toy = _toy([sigma0, -3.0, -6.0], seed=2, c=0.05)
    lin = linear_stability(toy, toy.x_star)
    nl = nonlinear_growth_rate(toy, toy.x_star, lin.leading_eigenvector, amplitude=1e-6,
                               rate_hint=lin.growth_rate)
    assert nl["success"]
    assert nl["rate"] == pytest.approx(lin.growth_rate, rel=0.1)


def test_bad_mass_is_rejected():
    toy = _toy([-1.0, -2.0])
    toy.m = np.array([1.0, 0.0])
    with pytest.raises(ValueError, match="mass"):
        linear_stability(toy, toy.x_star)


# -- the finite-volume model: velocity and stress driving ------------------------------

@pytest.fixture(scope="module")
def planar_state():
    import granflow
    r = granflow.solve_transient(granflow.Planar())
    assert r.success
    return r


def test_stress_driven_model_has_the_velocity_driven_state_as_steady_state(planar_state):
    import granflow
    r = planar_state
    # drive by the state's S from another V: it must come back to the same state and V = 2
    rs = granflow.solve_transient(granflow.Planar(V=1.5), drive="stress", S=r.S, initial=r)
    assert rs.success
    assert rs.scene.V == pytest.approx(2.0, rel=1e-6)
    assert rs.delta == pytest.approx(r.delta, abs=1e-6)


def test_bad_drive_is_rejected(planar_state):
    import granflow
    with pytest.raises(ValueError, match="drive"):
        granflow.TransientModel(granflow.Planar(), drive="force")
    with pytest.raises(ValueError, match="S"):
        granflow.TransientModel(granflow.Planar(), drive="stress")


@pytest.mark.parametrize("drive", ["velocity", "stress"])
def test_linear_and_nonlinear_rates_agree_on_the_model(planar_state, drive):
    from granflow.studies.stability.verdicts import state_stability
    st = state_stability(planar_state, drive=drive, nonlinear=True)
    assert st.residual_norm < 1e-8
    assert st.verdict in ("stable", "unstable")
    assert st.info["nonlinear_success"]
    # issue 4: within 10 % (implicit Euler with dt = 0.02/|sigma| biases the measurement by ~1 %)
    assert st.info["nonlinear_rate"] == pytest.approx(st.growth_rate, rel=0.1)


# -- input checks (issue 13, rows 6 and 13) ------------------------------------------

def test_state_stability_of_nothing_names_the_parameter():
    from granflow.studies.stability.verdicts import point_stability, state_stability
    for bad in (None, "x"):
        with pytest.raises(TypeError, match="result must be a granflow SteadyState"):
            state_stability(bad)
        with pytest.raises(TypeError, match="state must be a granflow SteadyState"):
            point_stability(bad)


def test_unconverged_state_is_refused_with_its_message():
    import granflow
    from granflow.studies.stability.verdicts import state_stability
    tr = granflow.solve(granflow.Planar(), method="transient", max_steps=2)
    assert not tr.success
    for method in ("fv", "sharp"):
        with pytest.raises(ValueError, match="not a converged steady state.*max_steps"):
            state_stability(tr, method=method)


def test_bad_method_and_options_are_rejected(lower_state):
    from granflow.studies.stability.verdicts import point_stability, state_stability
    with pytest.raises(ValueError, match="method = 'exact'"):
        state_stability(lower_state, method="exact")
    with pytest.raises(ValueError, match="nonlinear"):
        state_stability(lower_state, method="sharp", nonlinear=True)
    with pytest.raises(ValueError, match="dx_fine"):
        point_stability(lower_state, method="fv", dx_fine=2.0)


# -- the fitted mesh and the matching of states ---------------------------------------

def test_fitted_mesh_follows_delta_and_places_the_interface():
    from granflow.studies.stability.fv_states import CELLS_PER_DELTA, DX_FLOOR, fitted_mesh
    assert CELLS_PER_DELTA >= 8                   # spacing <= delta/8 down to the floor
    for delta in (0.0005, 0.001, 0.01, 0.04, 0.15, 0.4, 2.0, 7.4):
        m = fitted_mesh(delta)
        bound = min(0.1, max(delta / CELLS_PER_DELTA, DX_FLOOR))
        assert m.dx_fine <= bound * (1 + 1e-12)
        cells = delta / m.dx_fine
        assert cells - np.floor(cells) == pytest.approx(0.75, abs=1e-9)   # 3/4 down its cell
        assert m.fine_depth == pytest.approx(delta + 24 * m.dx_fine)
        if cells > 1:                   # the largest such spacing: one cell fewer is too coarse
            assert delta / (np.floor(cells) - 1 + 0.75) > bound
    assert fitted_mesh(0.15, dx_fine=0.01).dx_fine == pytest.approx(0.15 / 15.75)
    assert fitted_mesh(0.0).dx_fine == 0.1
    with pytest.raises(ValueError, match="delta"):
        fitted_mesh(-1.0)
    with pytest.raises(ValueError, match="fine_depth"):
        fitted_mesh(0.1, fine_depth=0.0)


def test_a_neighbouring_state_does_not_match():
    """Issue 9: a solve that ends at delta = 0.204 from annular delta = 0.16 is not that state."""
    from types import SimpleNamespace

    from granflow.studies.stability.fv_states import fitted_mesh, matches
    ref = SimpleNamespace(delta=0.16, S=0.5142)
    dx = fitted_mesh(0.16).dx_fine
    assert not matches(SimpleNamespace(delta=0.204, S=0.5098), ref, dx)[0]
    assert not matches(SimpleNamespace(delta=0.16, S=0.5162), ref, dx)[0]       # S off by 2e-3
    assert matches(SimpleNamespace(delta=0.1605, S=0.5143), ref, dx)[0]


# -- the two methods against each other ------------------------------------------------

@pytest.fixture(scope="module")
def lower_state():
    """Annular h = 50, V = 0.38101 on the lower segment (delta ~ 0.04)."""
    import granflow
    return granflow.solve_bvp(granflow.Annular(h=50), delta=0.04)


@pytest.mark.parametrize("drive", ["velocity", "stress"])
def test_fv_rate_at_the_default_settings_is_within_5_percent_of_the_sharp_rate(lower_state, drive):
    from granflow.studies.stability.verdicts import point_stability
    sharp = point_stability(lower_state, drive=drive)
    fv = point_stability(lower_state, drive=drive, method="fv")
    assert sharp["method"] == "sharp" and fv["method"] == "fv"
    assert sharp["verdict"] == fv["verdict"] == "unstable"
    assert sharp["rate_error"] < 1e-5 * sharp["growth_rate"]
    assert fv["growth_rate"] == pytest.approx(sharp["growth_rate"], rel=0.05)
    # the model state is the given one, tightly
    assert abs(fv["delta_discrete"] - lower_state.delta) <= max(fv["dx_fine"] / 4,
                                                                0.1 * lower_state.delta)
    assert abs(fv["S_discrete"] - lower_state.S) <= 1e-3
    assert fv["dx_fine"] <= lower_state.delta / 8 and fv["residual_norm"] < 1e-8


def test_fv_check_resolution_compares_rates(lower_state):
    from granflow.studies.stability.verdicts import point_stability
    v = point_stability(lower_state, method="fv", check_resolution=True)
    assert v["resolution_2x"] == pytest.approx(v["dx_fine"] / 2, rel=0.05)
    assert v["rate_difference"] == pytest.approx(abs(v["growth_rate_2x"] - v["growth_rate"]))
    assert v["rate_difference"] <= 0.1 * abs(v["growth_rate"])
    assert v["resolution_converged"] is True and v["verdict_2x"] == v["verdict"]


def test_fv_sparse_and_dense_eigenvalues_agree_on_the_model(lower_state):
    """The sparse shift ladder on the finite-volume pencil gives the dense rate."""
    from granflow.solvers.linalg.eigen import rightmost_eigenvalues
    from granflow.solvers.transient import jacobian
    from granflow.studies.stability.fv_states import fv_state
    from granflow.studies.stability.verdicts import model_of
    fv = fv_state(lower_state)
    assert fv.success, fv.message
    model, x = model_of(fv.result, "stress")
    J, m = jacobian(model, x), model.mass(x)
    dense = rightmost_eigenvalues(J, m, k=3, method="dense")
    sparse = rightmost_eigenvalues(J, m, k=3, method="sparse")
    assert sparse.success, sparse.message
    assert sparse.growth_rate == pytest.approx(dense.growth_rate, rel=1e-8)


def test_transient_state_by_the_sharp_method(planar_state):
    """A transient state goes to its BVP state; both methods agree on its rate."""
    from granflow.studies.stability.verdicts import state_stability
    sharp = state_stability(planar_state, method="sharp")
    fv = state_stability(planar_state)
    assert sharp.method == "sharp" and fv.method == "fv" and sharp.success and fv.success
    assert abs(sharp.delta - planar_state.delta) < 0.1 * planar_state.delta
    assert sharp.verdict == fv.verdict == "stable"
    assert fv.growth_rate == pytest.approx(sharp.growth_rate, rel=0.05)


def test_fold_point_has_a_verdict():
    """At the fold of V(delta) a real eigenvalue is zero and the leading rate is positive."""
    import granflow
    from granflow.studies.stability.verdicts import point_stability
    st = granflow.solve_bvp(granflow.Planar(h=70, g=0.05), delta=0.41177)   # the fold, to 1e-5
    sharp = point_stability(st, n_eigs=4)
    assert sharp["verdict"] == "unstable" and 0.1 < sharp["growth_rate"] < 0.3
    second = sharp["eigenvalues"][1]
    assert abs(second[0]) < 0.01 * sharp["growth_rate"] and second[1] == 0.0   # ~0 at the fold
    fv = point_stability(st, method="fv")        # held at its S: regular at the fold of V
    assert fv["verdict"] == "unstable" and fv["solve_drive"] == "stress"


def test_fv_state_at_the_minimum_of_S_falls_back_to_the_velocity_drive():
    """At the minimum of S the stress-driven solve is degenerate; the prescribed-V one is not."""
    import granflow
    from granflow.studies.stability.fv_states import fv_state
    st = granflow.solve_bvp(granflow.Annular(h=50), delta=1.8919)
    fv = fv_state(st)
    assert fv.success, fv.message
    assert fv.solve_drive == "velocity"
    assert fv.attempts[0]["drive"] == "stress" and not fv.attempts[0]["matched"]


def test_central_jacobian_of_a_known_map():
    """Coloured central differences reproduce an analytic sparse Jacobian."""
    import scipy.sparse as sp

    from granflow.solvers.linalg.fd_jacobian import central_jacobian, column_colours
    n = 40
    rng = np.random.default_rng(1)
    a = rng.uniform(0.5, 2.0, n)

    def F(x):                       # a tridiagonal nonlinear map plus one global coupling
        f = np.exp(x) * a - 2 * x ** 3
        f[1:] += np.sin(x[:-1])
        f[:-1] += x[1:] ** 2
        return f + 0.1 * x[0] ** 2

    x = rng.normal(size=n)
    J = (sp.diags(a * np.exp(x) - 6 * x ** 2) + sp.diags(np.cos(x[:-1]), -1)
         + sp.diags(2 * x[1:], 1)).tolil()
    J[:, 0] = J[:, 0].toarray() + 0.2 * x[0]
    J = J.tocsc()
    colours = column_colours(J)
    assert colours.max() + 1 <= 5                    # a band and one dense column
    Jc = central_jacobian(F, x, J)
    assert abs(Jc - J).max() < 1e-7 * abs(J).max()


def test_fv_rate_converges_to_the_sharp_rate_under_refinement():
    """On fitted meshes the finite-volume rate converges to the sharp one (no drift)."""
    import granflow
    from granflow.studies.stability.verdicts import point_stability
    st = granflow.solve_bvp(granflow.Planar(h=70, g=0.05), delta=0.05)
    ref = point_stability(st, drive="stress")["growth_rate"]
    for dx in (0.05 / 4.75, 0.05 / 64.75):
        fv = point_stability(st, drive="stress", method="fv", dx_fine=dx * 1.000001)
        assert fv["dx_fine"] == pytest.approx(dx)
        assert fv["growth_rate"] == pytest.approx(ref, rel=3e-3), dx
