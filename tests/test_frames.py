"""The time-dependent frames: options, steady states, the fold, sharp against fv, mass conservation."""

import dataclasses
import math

import numpy as np
import pytest
from numpy.polynomial import polynomial as P

import granflow
from granflow import ModelOptions, solve_bvp
from granflow.cli import main
from granflow.physics import closures, dilatancy
from granflow.solvers.linalg.eigen import rightmost_eigenvalues
from granflow.solvers.sharp import (
    SharpModel,
    build_layout,
    initial_state,
    linearise,
    newton,
    sharp_stability,
    wall_values,
)
from granflow.solvers.sharp.grid import chebyshev, chebyshev_integral
from granflow.solvers.transient import solve_transient
from granflow.studies import point_stability
from granflow.studies.stability import state_stability
from granflow.studies.stability.verdicts import model_of

DILATANT = {"frame": "dilatant"}
FROZEN = {"bed_response": "frozen"}
BOTH = {"frame": "dilatant", "bed_response": "frozen"}
#: lower-segment states of the acceptance points (planar V = 0.42249, annular V = 0.38101)
PLANAR_LOWER = 0.24996236118036497
ANNULAR_LOWER = 0.040018615712189294


def in_frame(state, **options):
    return dataclasses.replace(state, scene=state.scene.replace(options=ModelOptions(**options)))


@pytest.fixture(scope="module")
def planar_lower():
    return solve_bvp(granflow.Planar(), delta=PLANAR_LOWER, tol=1e-10)


def test_options_are_validated_and_described():
    opt = ModelOptions(frame="dilatant", bed_response="frozen")
    assert opt.frame == "dilatant" and ModelOptions().frame == "isochoric"
    with pytest.raises(ValueError, match="frame"):
        ModelOptions(frame="lagrangian")
    with pytest.raises(ValueError, match="bed_response"):
        ModelOptions(bed_response="lagged")
    with pytest.raises(ValueError, match="centrifugal"):
        ModelOptions(frame="dilatant", pressure="centrifugal")
    d = granflow.Planar(options=opt).describe()
    assert d["frame"] == "dilatant" and d["bed_response"] == "frozen"
    kinetic = granflow.Planar(options=ModelOptions(bed_energy="kinetic", bed_response="frozen"))
    assert "no effect" in kinetic.describe()["bed_response"]


def test_dilatancy_closures_against_eq2():
    mat = granflow.PLANAR_PAPER
    p, lnT = 1.3, np.log(np.array([1e-12, 1e-4, 0.02]))
    nu, dnu = closures.nu_from_pressure(p, np.exp(lnT), mat)
    h = 1e-6
    _, dp = closures.nu_from_pressure(p, np.exp(lnT + h), mat)
    _, dm = closures.nu_from_pressure(p, np.exp(lnT - h), mat)
    fd = -(dp - dm) / (2 * h)                    # d nu / d ln T = -d(nu_c - nu) / d ln T
    assert np.allclose(dilatancy.nu_log_temperature_derivative(nu, mat, dnu), fd, rtol=1e-7)
    T = np.exp(lnT)
    closed = 4 * (1 + mat.e) * nu ** 2 * T / (2 * mat.nu_c - nu)
    assert np.allclose(dilatancy.dilatancy_capacity(nu, p, mat, dnu), closed, rtol=1e-12)


def test_chebyshev_integral_is_exact_for_polynomials():
    xi, _ = chebyshev(12)
    C = chebyshev_integral(12)
    f = 3 * xi ** 5 - xi
    assert np.allclose(C @ f, 0.5 * xi ** 2 - 0.5 * xi ** 6, atol=1e-13)


@pytest.mark.parametrize("options", [DILATANT, FROZEN, BOTH])
def test_steady_state_is_the_default_in_every_frame(options):
    """Physical-time start from a perturbed state, then continuation: the default's state."""
    sc = granflow.Planar(V=1.0)
    st = solve_bvp(sc, tol=1e-10)
    kw = dict(mode="physical", tol=1e-12, t_end=5.0,
              perturbation=lambda y: (0.0, 0.05 * np.exp(-(70.0 - y))))
    base = solve_transient(sc, initial=st, **kw)
    other = solve_transient(sc.replace(options=ModelOptions(**options)), initial=st, **kw)
    assert base.success and other.success, other.message
    assert other.info["physical_steps"] > 3
    assert abs(other.delta - base.delta) < 1e-10 * base.delta
    assert abs(other.S - base.S) < 1e-10 * base.S
    if options.get("frame") == "dilatant":          # the start-up moved the fixed wall
        assert abs(other.info["physical_bottom"]) > 1e-4
    # the sharp method polishes the same steady state in every frame
    st2 = solve_bvp(granflow.Planar(V=1.0, options=ModelOptions(**options)), tol=1e-10)
    assert st2.delta == st.delta and st2.S == st.S


def test_frozen_physical_run_needs_the_state_perturbed():
    sc = granflow.Planar(options=ModelOptions(**FROZEN))
    with pytest.raises(ValueError, match="initial"):
        solve_transient(sc, mode="physical", t_end=1.0)


def _sharp_V(scene, delta, n=16):
    """V of the sharp model's steady state at prescribed delta (Newton to round-off)."""
    st = solve_bvp(scene, delta=delta, tol=1e-10)
    lay = build_layout(scene.h, delta, scene.decay_length, n)
    model = SharpModel(scene, lay, drive="velocity", free="V", V=st.V,
                       scales=dict(u=st.V, S=st.S, Q=0.01))
    x, _ = newton(model, initial_state(st, lay), tol=1e-12)
    return wall_values(model, x)["V"]


@pytest.fixture(scope="module")
def planar_fold():
    """The fold of the sharp model's V(delta) at n = 16: the root of the slope of a quartic fit."""
    sc = granflow.Planar()
    d0, h = 0.41177, 2e-3
    ds = d0 + h * np.arange(-2, 3)
    c = P.polyfit((ds - d0) / h, [_sharp_V(sc, d) for d in ds], 4)
    roots = P.polyroots(P.polyder(c))
    delta = d0 + h * float(roots[np.argmin(np.abs(roots))].real)
    return {k: solve_bvp(sc, delta=delta + k, tol=1e-10) for k in (-1e-4, 0.0, 1e-4)}


def _nearest_zero(state, options):
    # n_check < n: the eigenvalues reported are those at n = 16, the model of the fold
    res = sharp_stability(in_frame(state, **options), n=24, n_check=16, k=6, vectors=False)
    assert res.success, res.message
    return res, res.eigenvalues[int(np.argmin(np.abs(res.eigenvalues)))]


@pytest.mark.parametrize("options", [{}, DILATANT])
def test_the_fold_has_a_zero_eigenvalue(planar_fold, options):
    """A real eigenvalue crosses zero at the fold, where the leading one is still unstable.

    The tolerance is 1e-5, not 1e-6: with the finite-difference Jacobian of
    the sharp model the eigenvalue at the fold moves by up to 3e-6 when the
    difference step changes from 1e-4 to 3e-3 (measured); across the fold
    it runs at about 200 per unit delta, so 1e-5 places it within 5e-8 of the fold.
    """
    res, z = _nearest_zero(planar_fold[0.0], options)
    assert abs(z) < 1e-5
    assert res.growth_rate > 0.1
    below, above = (_nearest_zero(planar_fold[k], options)[1] for k in (-1e-4, 1e-4))
    assert below.imag == 0 and above.imag == 0 and below.real < -1e-3 < 1e-3 < above.real


def test_frozen_bed_has_no_zero_eigenvalue_at_the_fold(planar_fold):
    """Holding kappa_b changes the Jacobian, not only the time derivatives: the paper's fold
    (where the steady Jacobian, with kappa_b following the state, is singular) is no longer
    where an eigenvalue crosses zero."""
    for options in (FROZEN, BOTH):
        res, z = _nearest_zero(planar_fold[0.0], options)
        assert abs(z) > 0.1 and res.growth_rate > 0.5


@pytest.mark.parametrize("options, kind", [(DILATANT, "planar"), (FROZEN, "annular"),
                                           (BOTH, "planar")])
def test_sharp_and_fv_agree_within_one_percent(options, kind):
    """At acceptance points of the stability study; the full table: validation/frames_study.py."""
    sc = granflow.Planar() if kind == "planar" else granflow.Annular()
    st = solve_bvp(sc, delta=PLANAR_LOWER if kind == "planar" else ANNULAR_LOWER, tol=1e-10)
    st = in_frame(st, **options)
    default = sharp_stability(in_frame(st), n=12, k=2, vectors=False).growth_rate
    for drive in ("velocity", "stress"):
        a = sharp_stability(st, drive=drive, n=12, k=2, vectors=False)
        b = point_stability(st, method="fv", drive=drive, n_eigs=2)
        assert a.converged and b["success"], b["message"]
        assert abs(b["growth_rate"] - a.growth_rate) < 0.01 * abs(a.growth_rate)
        assert a.info["frame"]["frame"] == options.get("frame", "isochoric")
    if "frame" in options:                # the dilatancy slows the instability several times
        assert default > 2.0 * sharp_stability(st, n=12, k=2, vectors=False).growth_rate


def test_dilatant_neutral_mode_is_removed(planar_lower):
    """With db/dt = w(b) instead of the mass held, a zero eigenvalue appears: the translation."""
    lin = linearise(in_frame(planar_lower, **DILATANT), 12)
    J, M = lin["J"].copy(), lin["M"].copy()
    held = rightmost_eigenvalues(J, M, k=3, vectors=False).eigenvalues
    b = J.shape[0] - 1
    M[b], J[b] = -J[b], 0.0
    M[b, b] = 1.0                      # sigma (delta b - Z(0)/(r nu)) = 0
    free = rightmost_eigenvalues(J, M, k=4)
    z = int(np.argmin(np.abs(free.eigenvalues)))
    assert abs(free.eigenvalues[z]) < 1e-10 and np.min(np.abs(held)) > 0.1
    v = free.eigenvectors[:, z]
    assert abs(v[b]) == pytest.approx(1.0) and np.max(np.abs(v[:b])) < 1e-6
    others = np.delete(free.eigenvalues, z)[:2]
    assert np.allclose(others, held[:2], rtol=1e-6)


def test_dilatant_physical_run_conserves_mass(planar_lower):
    """The perturbation grows (lower segment), the fixed wall moves, the mass in the gap stays."""
    res = state_stability(in_frame(planar_lower, **DILATANT), method="fv")
    model, x = model_of(res.info["state"], "velocity")
    v = res.eigenvectors[:, 0].real
    v /= np.max(np.abs(v))
    rate = res.growth_rate
    times, states, info = model.run(0.6 / rate, x + 1e-4 * v, dt0=0.002 / rate,
                                    dt_max=0.03 / rate)
    assert info["status"] == "t_end", info["message"]
    n, yf, dx = model.n, model.mesh.yf, model.mesh.dx
    masses = []
    for st, b in zip(states, info["bottom"]):
        nu, _ = closures.nu_from_pressure(model.p_c, np.exp(st[n:2 * n]), model.mat)
        cells = dx.copy()
        cells[0] = yf[1] - (yf[0] + b)           # the first cell ends at the moving fixed wall
        masses.append(float(np.sum(nu * cells)))
    masses = np.array(masses)
    assert np.max(np.abs(masses - masses[0])) < 1e-10 * masses[0]
    assert abs(info["bottom"][-1]) > 1e-7 and abs(info["bottom"][-1]) > 2 * abs(info["bottom"][1])
    amp = [np.max(np.abs(s[n:2 * n] - x[n:2 * n])) for s in (states[0], states[-1])]
    assert amp[1] > 1.3 * amp[0]                 # e^(0.6) growth, less the faster modes
    assert math.isclose(rate, sharp_stability(in_frame(planar_lower, **DILATANT), n=12,
                                              vectors=False).growth_rate, rel_tol=0.01)


def test_cli_takes_the_frame(capsys):
    import json
    code = main(["stability", "planar", "--V", "0.42249", "--frame", "dilatant", "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scene"]["frame"] == "dilatant"
    fast = [s for s in out["states"] if 0.2 < s["delta"] < 0.3]
    assert len(fast) == 1 and fast[0]["growth_rate"] == pytest.approx(2.0085, rel=1e-3)
