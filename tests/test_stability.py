"""Linear and nonlinear stability machinery on toy models with known spectra."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from granflow.studies.stability import (finite_difference_jacobian, linear_stability,
                                        nonlinear_growth_rate)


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
    from granflow.studies.stability import state_stability
    st = state_stability(planar_state, drive=drive, nonlinear=True)
    assert st.residual_norm < 1e-8
    assert st.verdict in ("stable", "unstable")
    assert st.info["nonlinear_success"]
    # issue 4: within 10 % (implicit Euler with dt = 0.02/|sigma| biases the measurement by ~1 %)
    assert st.info["nonlinear_rate"] == pytest.approx(st.growth_rate, rel=0.1)
