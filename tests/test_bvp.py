"""The BVP reference (the paper's method) checked against its own equations, independently.

The checks here do not use the solver's right-hand side or boundary function:
the ODEs of sections 2.1/3.1 are re-assembled below from the closures
((3) solved for u', (5) for T', (4) with (6) and (7)), and the five boundary
conditions are evaluated with the boundary functions of granflow.physics.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import granflow
from granflow import Annular, Planar
from granflow.physics import boundary, closures
from granflow.physics.bed import annular_bed_velocity, planar_bed_velocity

pytestmark = pytest.mark.usefixtures("fp_raise")   # NumPy floating-point errors raise

FAST = ["planar", "planar_V1", "planar_g0.5", "annular", "annular_V1", "annular_h100"]


# -- an independent statement of the fast-flow problem ---------------------------------------------

def _p_s(scene, y):
    """Pressure and shear stress shape written out: Eq. (1) and s = S (planar), p = 1 and Eq. (21)."""
    y = np.asarray(y, dtype=float)
    if scene.kind == "planar":
        return 1.0 + 0.6 * scene.g * (scene.h - y), np.ones_like(y), -0.6 * scene.g
    return np.ones_like(y), (scene.h / (2 * scene.h - y)) ** 2, 0.0


def local(scene, y, T, S):
    """Closures at height y, temperature T and wall stress S."""
    m, opt = scene.material, scene.options
    p, shape, _ = _p_s(scene, y)
    nu, dnu = closures.nu_from_pressure(p, T, m)
    n2g = closures.nu2g0(nu, m, dnu)
    s = S * shape
    du = s / closures.shear_stress(nu, T, 1.0, m, dnu)           # (3) solved for u': (9)/(23)
    L = closures.correlation_length(nu, T, du, m, opt)           # (7)
    return dict(p=p, nu=nu, dnu=dnu, n2g=n2g, s=s, du=du, L=L)


def rhs(scene, y, Y, S):
    """d/dy of (ln T, u, Q): (5) solved for T', (9)/(23), (10)/(24)."""
    z, u, Q = Y
    T = np.exp(z)
    st = local(scene, y, T, S)
    dT = Q / closures.energy_flux(st["nu"], T, 1.0, scene.material, st["dnu"])   # Q = -k T'
    dQ = st["s"] * st["du"] - closures.dissipation(st["n2g"], T, st["L"], scene.material)
    return np.vstack([dT / T, st["du"], dQ])


def interface_conditions(scene, delta, S):
    """T_E (nu = nu_E), u_E of (19)/(29) and Q_E of (13)/(25) at y = h - delta."""
    m, opt = scene.material, scene.options
    h, yE = scene.h, scene.h - delta
    p_E = float(_p_s(scene, yE)[0])
    # nu_E from (2): T_E = p_E / (2 (1+e) nu_E^2 g0(nu_E))
    T_E = p_E / (2 * (1 + m.e) * 2 * m.nu_E ** 2 / (m.nu_c - m.nu_E))
    lam = closures.bed_decay_length(m)
    if scene.kind == "planar":
        u_E = planar_bed_velocity(yE, S, T_E, delta, h, scene.g, lam, m)
    else:
        u_E = annular_bed_velocity(yE, S, T_E, delta, h, lam, m)
    L = (closures.bed_correlation_length(m) if opt.interface_L == "bed"
         else local(scene, yE, T_E, S)["L"])
    Q_E = boundary.bed_energy_flux(p_E, T_E, L, m, opt)
    return T_E, float(u_E), float(Q_E)


def wall_conditions(scene, T_h, S):
    """u_B of (11) and Q_B of (12) at y = h, L_h from (7)."""
    m = scene.material
    u_B = boundary.wall_slip(S, T_h, m)
    L_h = local(scene, scene.h, T_h, S)["L"]
    return float(u_B), float(boundary.wall_energy_flux(S, u_B, T_h, L_h, m))


def fast_layer(res):
    fl = res.info["fast_layer"]
    y = res.scene.h - res.delta * (1 - fl["x"])
    return y, fl["y"]


def interval_defects(scene, y, Y, S, rtol=1e-11):
    """Integrate the ODEs across every mesh interval from its left node (all intervals at once);
    return the defect at the right node divided by (interval length * max |Y'|), per component."""
    n = y.size - 1
    hstep = np.diff(y)
    y0 = y[:-1]

    def f(t, w):
        W = w.reshape(3, n)
        return (rhs(scene, y0 + t * hstep, W, S) * hstep).ravel()

    sol = solve_ivp(f, (0.0, 1.0), Y[:, :-1].ravel(), method="DOP853", rtol=rtol, atol=1e-14)
    assert sol.success
    end = sol.y[:, -1].reshape(3, n)
    scale = np.max(np.abs(rhs(scene, y, Y, S)), axis=1)
    return np.abs(end - Y[:, 1:]) / (hstep * scale[:, None])


# -- the sanity anchor ------------------------------------------------------------------------------

def test_sanity_anchor_planar_V2_g005_h70(bvp_states):
    r = bvp_states["planar"]
    assert r.success and r.status == 0 and r.method == "bvp"
    assert r.delta == pytest.approx(7.41, abs=0.01)
    assert r.S == pytest.approx(0.4366, abs=1e-4)


# -- the solution against its own equations ---------------------------------------------------------

@pytest.mark.parametrize("name", FAST)
def test_ode_residual_on_the_fast_layer(bvp_states, name):
    r = bvp_states[name]
    assert r.success
    y, Y = fast_layer(r)
    d = interval_defects(r.scene, y, Y, r.S)
    assert np.max(d) < 1e-6, np.max(d, axis=1)


def test_residual_check_detects_a_wrong_solution(bvp_states):
    # the check above can fail: with S off by 1e-4 the same profiles violate the ODEs
    r = bvp_states["planar"]
    y, Y = fast_layer(r)
    assert np.max(interval_defects(r.scene, y, Y, r.S * (1 + 1e-4))) > 1e-5


@pytest.mark.parametrize("name", FAST)
def test_five_boundary_conditions(bvp_states, name):
    r = bvp_states[name]
    sc = r.scene
    y, Y = fast_layer(r)
    z, u, Q = Y
    assert y[0] == pytest.approx(sc.h - r.delta, rel=1e-14) and y[-1] == pytest.approx(sc.h, rel=1e-14)
    T_E, u_E, Q_E = interface_conditions(sc, r.delta, r.S)
    # nu(h - delta) = nu_E, evaluated through (2)
    nu0, _ = closures.nu_from_pressure(_p_s(sc, y[0])[0], math.exp(z[0]), sc.material)
    assert float(nu0) == pytest.approx(sc.material.nu_E, rel=1e-6)
    assert math.exp(z[0]) == pytest.approx(T_E, rel=1e-6)
    assert u[0] == pytest.approx(u_E, rel=1e-6)                    # u(h - delta) = u_E, (19)/(29)
    assert Q[0] == pytest.approx(Q_E, rel=1e-6)                    # Q(h - delta) = Q_E, (13)/(25)
    u_B, Q_B = wall_conditions(sc, math.exp(z[-1]), r.S)
    assert u[-1] == pytest.approx(sc.V - u_B, rel=1e-6)           # u(h) = V - u_B, (11)
    assert Q[-1] == pytest.approx(-Q_B, rel=1e-6, abs=1e-6 * r.S * u_B)   # Q(h) = -Q_B, (12)
    assert r.u_slip == pytest.approx(u_B, rel=1e-6)


@pytest.mark.parametrize("name", FAST)
def test_profiles_over_the_gap(bvp_states, name):
    r = bvp_states[name]
    sc, m = r.scene, r.scene.material
    for a in (r.y, r.u, r.nu, r.T, r.Q):
        assert a.shape == r.y.shape and np.all(np.isfinite(a))
    assert r.y[0] == 0.0 and r.y[-1] == pytest.approx(sc.h, rel=1e-14)
    assert np.all(np.diff(r.y) > 0)
    assert r.u[0] == pytest.approx(0.0, abs=1e-12 * sc.V)
    assert np.all(np.diff(r.u) > 0)
    assert r.u_wall == pytest.approx(sc.V - r.u_slip, rel=1e-7)     # solve_bvp meets bcs to ~tol
    # deep in the bed nu rounds to nu_c; nu_c - nu itself, from p/T without cancellation, stays > 0
    assert np.all((r.nu > 0) & (r.nu <= m.nu_c))
    _, gap = closures.nu_from_pressure(_p_s(sc, r.y)[0], r.T, m)
    assert np.all(gap > 0)
    assert np.min(gap) < 1e-12          # the bed does get that close to nu_c (T falls by many decades)
    assert np.all(r.T > 0)
    assert r.S > 0 and 0 < r.delta < sc.h
    # nu crosses nu_E at h - delta: bed denser, fast flow looser
    yE = sc.h - r.delta
    assert np.all(r.nu[r.y < yE - 1e-9] >= m.nu_E * (1 - 1e-12))
    assert np.all(r.nu[r.y > yE + 1e-9] <= m.nu_E * (1 + 1e-12))
    # the bed part is the analytic bed of (17)-(19)/(27)-(29)
    bed = r.y < yE
    lam = closures.bed_decay_length(m)
    T_E = interface_conditions(sc, r.delta, r.S)[0]
    assert r.T[bed] == pytest.approx(T_E * np.exp(-(yE - r.y[bed]) / lam), rel=1e-12)


def test_summary_and_csv(bvp_states, tmp_path):
    r = bvp_states["planar"]
    s = r.summary()
    for k in ("success", "status", "message", "method", "delta", "S", "u_wall", "nu_wall", "T_wall",
              "seconds", "h", "V", "g"):
        assert k in s
    assert s["delta"] == r.delta and s["g"] == 0.05
    path = tmp_path / "p.csv"
    r.to_csv(path)
    data = np.loadtxt(path, delimiter=",", skiprows=2)
    assert data.shape == (r.y.size, 5)
    assert data[:, 1] == pytest.approx(r.u, rel=1e-15)
    assert bvp_states["annular"].summary()["g"] == 0.0


# -- independent checks of other cases to 1e-3 -----------------------------------------------------

@pytest.mark.parametrize("name", ["planar_V1.5", "planar_g0.02", "annular_V2", "annular_h200"])
def test_shooting_from_the_interface_meets_the_wall_conditions(bvp_states, name):
    """Integrate upward with solve_ivp from the interface state fixed by delta and S; the two wall
    conditions must then hold to 1e-3."""
    r = bvp_states[name]
    assert r.success
    sc = r.scene
    T_E, u_E, Q_E = interface_conditions(sc, r.delta, r.S)
    sol = solve_ivp(lambda yy, Y: rhs(sc, np.atleast_1d(yy), Y.reshape(3, -1), r.S).ravel(),
                    (sc.h - r.delta, sc.h), [math.log(T_E), u_E, Q_E], method="DOP853",
                    rtol=1e-12, atol=1e-14)
    assert sol.success
    z_h, u_h, Q_h = sol.y[:, -1]
    u_B, Q_B = wall_conditions(sc, math.exp(z_h), r.S)
    assert u_h + u_B == pytest.approx(sc.V, rel=1e-3)
    assert Q_h == pytest.approx(-Q_B, rel=1e-3, abs=1e-3 * r.S * u_B)
    assert u_h == pytest.approx(r.u_wall, rel=1e-3)


@pytest.mark.parametrize("name", ["planar_V3", "annular_V1"])
def test_tighter_tolerance_agrees(bvp_states, name):
    r = bvp_states[name]
    tight = granflow.solve(r.scene, tol=1e-10, max_nodes=100000)
    assert tight.success
    assert tight.delta == pytest.approx(r.delta, rel=1e-5)
    assert tight.S == pytest.approx(r.S, rel=1e-5)


# -- the trends the paper states ----------------------------------------------------------------------

def test_planar_delta_grows_with_V(bvp_states):
    d = [bvp_states[k].delta for k in ("planar_V1", "planar_V1.5", "planar", "planar_V3")]
    assert np.all(np.diff(d) > 0)


def test_planar_delta_falls_and_S_grows_with_g(bvp_states):
    rs = [bvp_states[k] for k in ("planar_g0.02", "planar", "planar_g0.5")]
    assert np.all(np.diff([r.delta for r in rs]) < 0)
    assert np.all(np.diff([r.S for r in rs]) > 0)


def test_planar_S_against_V_as_the_equations_give_it(bvp_states):
    """The paper says S always increases with V (Figs. 5). With the printed equations S
    increases with V for V >= 1, but has a shallow minimum near V = 0.8 above the onset."""
    S = [bvp_states[k].S for k in ("planar_V1", "planar_V1.5", "planar", "planar_V3")]
    assert np.all(np.diff(S) > 0)
    near_onset = [granflow.solve(Planar(V=v)).S for v in (0.55, 0.8)]
    assert near_onset[0] > near_onset[1] < S[0]


def test_annular_delta_grows_with_V_and_h(bvp_states):
    d_V = [bvp_states[k].delta for k in ("annular_V1", "annular_V2", "annular")]
    assert np.all(np.diff(d_V) > 0)
    d_h = [bvp_states[k].delta for k in ("annular", "annular_h100", "annular_h200")]
    assert np.all(np.diff(d_h) > 0)


# -- the state without fast flow ---------------------------------------------------------------------

@pytest.mark.parametrize("name", ["planar_V0.2", "annular_V0.2"])
def test_no_fast_flow_state_satisfies_wall_and_bed_conditions(bvp_states, name):
    r = bvp_states[name]
    sc, m = r.scene, r.scene.material
    assert r.success and r.delta == 0.0
    assert np.all(np.isfinite(r.u)) and np.all(np.diff(r.u) > 0) and r.u[0] == pytest.approx(0, abs=1e-15)
    T_h, u_h, Q_h = r.T[-1], r.u[-1], r.Q[-1]
    # the bed reaches the moving wall: nu(h) >= nu_E
    assert r.nu[-1] >= m.nu_E
    # L at the wall (default interface_L = "fast"): Eq. (7) with the bed shear rate of
    # (14), u' = C S T^1/2 at p = 1, so that this state is the delta -> 0 limit of the
    # fast-flow conditions (12) and (13), which use the same L.
    from granflow.physics.bed import bed_velocity_prefactor
    du_h = bed_velocity_prefactor(m) * r.S * np.sqrt(T_h)
    L_h = closures.correlation_length(r.nu[-1], T_h, du_h, m, sc.options)
    u_B = boundary.wall_slip(r.S, T_h, m)
    assert u_h == pytest.approx(sc.V - u_B, rel=1e-10)                        # (11)
    assert r.u_slip == pytest.approx(u_B, rel=1e-10)
    Q_E = boundary.bed_energy_flux(1.0, T_h, L_h, m, sc.options)              # (13)/(25), p = 1
    assert Q_h == pytest.approx(Q_E, rel=1e-10)
    Q_B = boundary.wall_energy_flux(r.S, u_B, T_h, L_h, m)                    # (12)
    assert Q_h == pytest.approx(-Q_B, rel=1e-10)
    # the bed velocity (18)/(28) with delta = 0
    lam = closures.bed_decay_length(m)
    if sc.kind == "planar":
        u_bed = planar_bed_velocity(r.y, r.S, T_h, 0.0, sc.h, sc.g, lam, m)
    else:
        u_bed = annular_bed_velocity(r.y, r.S, T_h, 0.0, sc.h, lam, m)
    assert r.u == pytest.approx(u_bed, rel=1e-12, abs=1e-15)
    assert granflow.onset_velocity(sc) > sc.V


def test_onset_velocity_is_where_the_wall_reaches_nu_E():
    sc = Planar()
    V_on = granflow.onset_velocity(sc)
    r = granflow.solve(sc.with_V(V_on * (1 - 1e-9)))
    assert r.delta == 0.0
    assert r.nu[-1] == pytest.approx(sc.material.nu_E, rel=1e-8)


# -- solver modes --------------------------------------------------------------------------------------

def test_warm_start_converges_to_the_cold_solution(bvp_states):
    r = bvp_states["planar"]
    sc = r.scene.with_V(2.1)
    warm = granflow.solve(sc, guess=r)
    cold = granflow.solve(sc)
    assert warm.success and cold.success
    assert warm.delta == pytest.approx(cold.delta, rel=1e-6)
    assert warm.S == pytest.approx(cold.S, rel=1e-6)
    assert warm.delta > r.delta
    a = bvp_states["annular"]
    warm_a = granflow.solve(a.scene.with_V(2.3), guess=a)
    assert warm_a.success and warm_a.delta < a.delta


@pytest.mark.parametrize("name,delta", [("planar", 5.0), ("annular", 10.0)])
def test_prescribed_delta_returns_the_V_that_reproduces_it(bvp_states, name, delta):
    sc = bvp_states[name].scene
    r = granflow.solve_bvp(sc, delta=delta)
    assert r.success
    V = r.info["V"]
    assert r.scene.V == pytest.approx(V, rel=1e-14) and V > 0
    assert r.delta == delta
    back = granflow.solve(sc.with_V(V))
    assert back.success
    assert back.delta == pytest.approx(delta, rel=1e-5)
    assert back.S == pytest.approx(r.S, rel=1e-5)
    # it is a solution of the full problem at that V
    y, Y = fast_layer(r)
    assert np.max(interval_defects(r.scene, y, Y, r.S)) < 1e-6
    u_B, Q_B = wall_conditions(r.scene, math.exp(Y[0, -1]), r.S)
    assert Y[1, -1] + u_B == pytest.approx(V, rel=1e-10)
    assert Y[2, -1] == pytest.approx(-Q_B, rel=1e-6)


def test_tiny_node_budget_fails_cleanly():
    r = granflow.solve(Planar(), max_nodes=50)
    assert r.success is False
    assert r.status in (1, 2) and r.message
    assert r.method == "bvp"


@pytest.mark.parametrize("scene", [Planar(h=2.0), Annular(h=2.0)], ids=["planar_h2", "annular_h2"])
def test_thin_layer_fast_flow_fills_the_gap(scene):
    # a 2-diameter gap at the paper's V: the fast flow fills it (the regime without bed)
    r = granflow.solve(scene)
    assert r.success, r.message
    assert r.info["regime"] == "no-bed" and r.delta == scene.h
    assert np.all(np.isfinite(r.u)) and np.all(np.diff(r.u) > 0)
    assert np.all(r.nu < scene.material.nu_E)
    assert r.u[0] > 0                                   # the grains slip on the fixed wall too


def test_bad_solver_options_raise():
    with pytest.raises(ValueError, match="tol"):
        granflow.solve(Planar(), tol=0.5)
    with pytest.raises(ValueError, match="max_nodes"):
        granflow.solve(Planar(), max_nodes=3)
    with pytest.raises(ValueError, match="no_such"):
        granflow.solve(Planar(), no_such=1)
    with pytest.raises(ValueError, match="^delta "):
        granflow.solve_bvp(Planar(), delta=80.0)
    with pytest.raises(ValueError, match="^delta "):
        granflow.solve_bvp(Planar(), delta=-1.0)
    with pytest.raises(ValueError, match="method"):
        granflow.solve(Planar(), method="magic")
    with pytest.raises(ValueError, match="scene"):
        granflow.solve_bvp("planar")


def test_successful_results_hold_no_nan(bvp_states):
    for name in bvp_states.names():
        r = bvp_states[name]
        assert r.success, (name, r.message)
        for a in (r.y, r.u, r.nu, r.T, r.Q):
            assert np.all(np.isfinite(a)), name
        assert all(math.isfinite(v) for v in (r.delta, r.S, r.u_slip, r.seconds)), name
        assert r.seconds > 0


@pytest.mark.parametrize("name", ["planar", "annular"])
def test_prescribed_delta_warm_started_along_a_branch(bvp_states, name):
    """What branch tracing does: step delta from a solution, warm-starting each step;
    V(delta) is then smooth, and increasing away from the onset."""
    prev = bvp_states[name]
    Vs = []
    for d in (2.0, 3.0, 5.0, 9.0, 12.0):
        r = granflow.solve_bvp(prev.scene, delta=d, guess=prev)
        assert r.success, (d, r.message)
        Vs.append(r.info["V"])
        prev = r
    assert np.all(np.diff(Vs) > 0)


@pytest.mark.parametrize("cls,delta", [(Planar, 2.0), (Planar, 12.0), (Annular, 3.0), (Annular, 9.0)])
def test_prescribed_delta_cold_start(cls, delta):
    # cases that once hit a singular Jacobian from a poor cold guess of S
    r = granflow.solve_bvp(cls(), delta=delta)
    assert r.success, r.message
    y, Y = fast_layer(r)
    assert np.max(interval_defects(r.scene, y, Y, r.S)) < 1e-6


def test_fast_branch_tends_to_the_no_fast_flow_state_as_delta_vanishes():
    sc = Planar()
    thin = granflow.solve_bvp(sc, delta=0.01)
    assert thin.success
    onset = granflow.onset_velocity(sc)
    bed_only = granflow.solve(sc.with_V(onset * (1 - 1e-9)))
    assert thin.S == pytest.approx(bed_only.S, rel=2e-2)
    assert thin.info["V"] == pytest.approx(onset, rel=2e-2)


# -- inputs the package accepts (issue 13) ----------------------------------------------------------

@pytest.mark.parametrize("g,delta", [(5.0, 1.637), (10.0, 1.161)])
def test_strong_gravity_converges(g, delta):
    # once a secant search that ran out of steps; the finite-volume method gives delta = 1.637 at g = 5
    r = granflow.solve(Planar(g=g))
    assert r.success, r.message
    assert r.delta == pytest.approx(delta, abs=2e-3)
    y, Y = fast_layer(r)
    assert np.max(interval_defects(r.scene, y, Y, r.S)) < 1e-6
    T_E, u_E, Q_E = interface_conditions(r.scene, r.delta, r.S)
    assert Y[1, 0] == pytest.approx(u_E, rel=1e-6) and Y[2, 0] == pytest.approx(Q_E, rel=1e-6)


def test_no_error_about_a_V_the_user_never_gave():
    r = granflow.solve(Planar(g=20.0))          # once: "V = 1649.98... is out of range"
    assert r.success or (r.status != 0 and "V = 1649" not in r.message)
    # a prescribed delta whose V lies outside the accepted range fails, saying so
    far = granflow.solve_bvp(Planar(g=20.0), delta=3.7)
    assert not far.success and far.status != 0
    assert "outside the accepted range" in far.message and far.info["V"] > 1e3


@pytest.mark.parametrize("eps", [0.01, 0.05, 0.1, 0.2])
@pytest.mark.parametrize("cls", [Planar, Annular])
def test_small_effective_restitution(cls, eps):
    # once a ZeroDivisionError in the bed-flux factor, where L of (7) vanishes in a dilute trial
    mat = (granflow.PLANAR_PAPER if cls is Planar else granflow.ANNULAR_PAPER).replace(eps=eps)
    r = granflow.solve(cls(material=mat))
    assert r.success, r.message
    assert 0 < r.delta < r.scene.h


@pytest.mark.parametrize("cls,h", [(Planar, 2000.0), (Annular, 2000.0), (Planar, 1e4)])
def test_deep_beds_keep_ln_T(cls, h):
    r = granflow.solve(cls(h=h))               # fp_raise: no divide-by-zero warnings either
    assert r.success
    assert np.all(np.isfinite(r.log_T)) and np.all(np.diff(r.log_T[r.y < h - r.delta]) > 0)
    assert np.all(np.isfinite(r.log_nu_gap))
    # T underflows to 0 deep in the bed (e^-1069 at h = 2000); the result says where
    assert np.any(r.T == 0.0) and r.info["T_underflow_below"] > 0
    assert np.all(r.T[r.y > r.info["T_underflow_below"]] > 0)
    lam = closures.bed_decay_length(r.scene.material)
    top = np.nonzero(r.y < h - r.delta)[0][-1]          # ln T of (17) is linear in y, slope 1/lambda
    assert r.log_T[0] == pytest.approx(r.log_T[top] - (r.y[top] - r.y[0]) / lam, rel=1e-12)


def test_fast_flow_filling_a_thin_gap_and_very_fast_walls():
    r = granflow.solve(Planar(h=10.0, V=8.0, g=0.0))
    assert r.success and r.info["regime"] == "no-bed"
    fast = granflow.solve(Annular(V=999.0))
    assert fast.success and fast.info["regime"] == "bed"


def test_guess_must_be_a_result():
    with pytest.raises(TypeError, match="^guess must be a SteadyState"):
        granflow.solve(Planar(), guess="x")


def test_below_the_onset_the_message_names_the_coexisting_fast_flow():
    """Between the fold and the onset the state at rest and a fast flow over a bed coexist."""
    sc = Annular(h=160.0, V=0.477, material=granflow.Material(e=0.914, eps=0.910, psi=0.280))
    rest = granflow.solve(sc)
    assert rest.success and rest.delta == 0.0 and "regime='bed'" in rest.message
    fast = granflow.solve(sc, regime="bed")
    assert fast.success and 0.0 < fast.delta < sc.h and fast.S < rest.S
    fv = granflow.solve(sc, method="transient")           # from rest it reaches the fast flow
    assert abs(fv.delta - fast.delta) <= max(1e-3 * fast.delta, 0.01)
    assert abs(fv.S / fast.S - 1.0) <= 1e-3
