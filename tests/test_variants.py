"""The model variants of issue 12 (ModelOptions) against independent statements of their equations.

Formulas are written out here from their derivation (curvilinear shear rate
u' + u/r and divergence (1/r) d(rQ)/dr, centrifugal dp/dy = -nu u^2/r, the
kinetic bed (p w')' = p w / l^2, the 2J prefactor of (7)); the BVP's solutions
are checked against them, not against the solver's own right-hand side.
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.special import expn

import granflow
from granflow import Annular, ModelOptions, Planar
from granflow.physics import bed, boundary
from granflow.physics import closures as cl
from granflow.physics.material import ANNULAR_PAPER, PLANAR_PAPER
from granflow.solvers.diagnostics import check_invariants

SQPI = math.sqrt(math.pi)
PL, AN = PLANAR_PAPER, ANNULAR_PAPER
# M(e) of Eq. (5), J(e) of Eq. (3) and L of Eq. (16), written out (as in test_closures)
M09 = 0.95 + 9 * math.pi * 3.61 * 0.8 / 122.4
M07 = 0.85 + 9 * math.pi * 2.89 * 0.4 / 111.2
J09 = 0.95 + math.pi * 3.61 * 1.7 / 91.96
J07 = 0.85 + math.pi * 2.89 * 1.1 / 83.64
L16_PL = 1 + 26 * 0.3 / 15 * 0.097 / 0.053
L16_AN = 1 + 26 * 0.5 / 15 * 0.097 / 0.053
# decay length of T^1/2 in the kinetic bed, l^2 = 2 M L / (3 (1 - eps^2))
L_KIN_PL = math.sqrt(2 * M09 * L16_PL / (3 * 0.51))
L_KIN_AN = math.sqrt(2 * M07 * L16_AN / (3 * 0.75))

VARIANTS = {
    "curvilinear": dict(shear_rate="curvilinear"),
    "centrifugal": dict(pressure="centrifugal"),
    "curvilinear+centrifugal": dict(shear_rate="curvilinear", pressure="centrifugal"),
    "kinetic": dict(bed_energy="kinetic"),
    "2J": dict(correlation_prefactor="2J"),
}


# -- options -------------------------------------------------------------------------------------

def test_variant_options_default_to_the_printed_equations_and_are_validated():
    opt = ModelOptions()
    assert (opt.shear_rate, opt.pressure, opt.bed_energy, opt.correlation_prefactor) == (
        "planar", "uniform", "paper", "4J")
    for name in VARIANTS["curvilinear+centrifugal"]:
        with pytest.raises(ValueError, match=f"option {name} = 'x' is not allowed"):
            ModelOptions(**{name: "x"})
    # the kinetic bed has its own flux: the options of the paper's bed flux do not apply
    with pytest.raises(ValueError, match="bed_flux = 'continuous' applies to bed_energy = 'paper'"):
        ModelOptions(bed_energy="kinetic", bed_flux="continuous")
    with pytest.raises(ValueError, match="interface_L = 'bed' applies"):
        ModelOptions(bed_energy="kinetic", interface_L="bed")
    d = Annular(options=ModelOptions(**VARIANTS["curvilinear+centrifugal"])).describe()
    assert d["shear_rate"] == "curvilinear" and d["pressure"] == "centrifugal"


def test_finite_volume_methods_take_the_variants_they_solve():
    from granflow.scenes.boundaries import check_layout
    scene = Annular(options=ModelOptions(pressure="centrifugal", shear_rate="curvilinear"))
    check_layout(scene, "transient")                 # the transient method solves every variant
    with pytest.raises(ValueError, match="method 'sharp' does not solve the option "
                                         "shear_rate = 'curvilinear'"):
        check_layout(scene, "sharp")


def test_stability_methods_name_the_variant_they_cannot_take():
    curvilinear = granflow.solve(Annular(h=20.0, V=1.0, options=ModelOptions(shear_rate="curvilinear")))
    with pytest.raises(ValueError, match="shear_rate = 'curvilinear'.*so does method 'fv'"):
        granflow.state_stability(curvilinear)                       # sharp, the default
    assert granflow.state_stability(curvilinear, method="fv").success
    centrifugal = granflow.solve(Annular(h=20.0, V=1.0, options=ModelOptions(pressure="centrifugal")))
    for method in ("sharp", "fv"):
        with pytest.raises(ValueError, match=f"method '{method}' does not solve the option "
                                             "pressure = 'centrifugal'"):
            granflow.state_stability(centrifugal, method=method)


# -- closures by hand -------------------------------------------------------------------------------

def test_curvilinear_shear_rate_and_centrifugal_gradient_by_hand():
    curv, opt0 = ModelOptions(shear_rate="curvilinear"), ModelOptions()
    r, u, du, Q = 120.0, 2.0, 0.3, -0.05
    assert cl.shear_rate(du, u, 1 / r, curv) == pytest.approx(0.3 + 2 / 120, rel=1e-15)
    assert cl.shear_rate(du, u, 1 / r, opt0) == du
    assert cl.velocity_gradient(0.3 + 2 / 120, u, 1 / r, curv) == pytest.approx(du, rel=1e-14)
    assert cl.energy_flux_gradient(0.2, 0.15, Q, 1 / r, curv) == pytest.approx(
        0.05 - 0.05 / 120, rel=1e-14)
    assert cl.energy_flux_gradient(0.2, 0.15, Q, 1 / r, opt0) == pytest.approx(0.05, rel=1e-14)
    cen = ModelOptions(pressure="centrifugal")
    assert cl.centrifugal_pressure_gradient(0.58, u, 1 / r, cen) == pytest.approx(
        -0.58 * 4 / 120, rel=1e-15)
    assert cl.centrifugal_pressure_gradient(0.58, u, 1 / r, opt0) == 0.0


def test_curvilinear_energy_balance_is_the_cylindrical_divergence():
    # Q' = s gamma - Gamma + Q/r must mean (1/r) d(rQ)/dy = s gamma - Gamma, r = 2h - y
    h = 50.0
    y = np.linspace(40.0, 50.0, 2001)
    Q = -0.05 * np.exp((y - 50.0) / 3.0) + 0.02 * np.sin(y)
    r = 2 * h - y
    source = np.gradient(r * Q, y, edge_order=2) / r               # (1/r) (rQ)' by differences
    dQ = cl.energy_flux_gradient(source, 0.0, Q, 1 / r, ModelOptions(shear_rate="curvilinear"))
    assert dQ[5:-5] == pytest.approx(np.gradient(Q, y, edge_order=2)[5:-5], rel=1e-5, abs=1e-7)


def test_kinetic_bed_decay_length_conductivity_dissipation_and_flux_by_hand():
    assert cl.kinetic_bed_decay_length(PL) == pytest.approx(L_KIN_PL, rel=1e-14)
    assert cl.kinetic_bed_decay_length(AN) == pytest.approx(L_KIN_AN, rel=1e-14)
    p, T = 1.3, 3e-3
    # k of (5) with nu^2 g0 = p / (2 (1+e) T): 2 M p / ((1+e) pi^1/2 T^1/2)
    assert cl.kinetic_bed_conductivity(p, T, PL) == pytest.approx(
        2 * M09 * p / (1.9 * SQPI * math.sqrt(T)), rel=1e-14)
    # Gamma of (6) with L of (16): 6 (1 - eps^2) p T^1/2 / ((1+e) pi^1/2 L)
    assert cl.kinetic_bed_dissipation(p, T, PL) == pytest.approx(
        6 * 0.51 * p * math.sqrt(T) / (1.9 * SQPI * L16_PL), rel=1e-14)
    # (k T')' = Gamma with T = w^2, w = e^{y/l}: 4 M p / ((1+e) pi^1/2) w / l^2 = Gamma
    w = math.sqrt(T)
    assert 4 * M09 * p / (1.9 * SQPI) * w / L_KIN_PL ** 2 == pytest.approx(
        cl.kinetic_bed_dissipation(p, T, PL), rel=1e-13)
    # the interface flux -k T' = -4 M p_E T_E^1/2 / (pi^1/2 (1+e) l), and its ratio to (13)
    kin = ModelOptions(bed_energy="kinetic")
    Q = boundary.bed_energy_flux(p, T, None, PL, kin)
    assert Q == pytest.approx(-4 * M09 * p * w / (SQPI * 1.9 * L_KIN_PL), rel=1e-14)
    Q13 = boundary.bed_energy_flux(p, T, L16_PL, PL)
    assert Q / Q13 == pytest.approx(math.sqrt(2 * 1.7) / 1.9, rel=1e-13)       # about 0.97
    assert boundary.bed_energy_flux(p, T, None, PL, kin, slope=0.9) == pytest.approx(
        -4 * M09 * p * 0.9 * w / (SQPI * 1.9), rel=1e-14)


@pytest.mark.parametrize("nu", [0.5, 0.55, 0.58])
def test_2J_prefactor_reduces_eq7_to_its_bracket_in_simple_shearing(nu):
    f = 1 + 0.52 * (nu - 0.49) / (0.64 - nu)            # the bracket of (7), planar set
    du = 0.7

    def T_of(L):                                         # s u' = Gamma: T/u'^2 = 2 J L / (15(1 - eps^2))
        return 2 * J09 * L * du * du / (15 * 0.51)

    two = ModelOptions(correlation_prefactor="2J")
    assert cl.correlation_length(nu, T_of(f), du, PL, two) == pytest.approx(f, rel=1e-13)
    # that T is the simple-shearing balance of (3) and (6) at L = f
    n2g = cl.nu2g0(nu, PL)
    assert cl.shear_stress(nu, T_of(f), du, PL) * du == pytest.approx(
        cl.dissipation(n2g, T_of(f), f, PL), rel=1e-13)
    # with the printed 4J the self-consistent L is 2^(1/3) f
    L = f
    for _ in range(200):
        L = float(cl.correlation_length(nu, T_of(L), du, PL))
    assert L == pytest.approx(2 ** (1 / 3) * f, rel=1e-12)


# -- the beds ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("x", [0.0, 0.3, 5.0, 9.99, 10.0, 35.0, 700.0, 1e4, 1e8])
def test_scaled_exp3(x):
    if x < 700:
        ref = 0.5 if x == 0 else math.exp(x) * expn(3, x)
    else:  # e^x E3(x) = (1/x) sum_k (-1)^k (3)_k / x^k, (3)_k = 3 * 4 * ... * (k + 2)
        terms, t = [], 1.0 / x
        for k in range(12):
            terms.append(t)
            t *= -(k + 3) / x
        ref = math.fsum(terms)
    assert bed.scaled_exp3(x) == pytest.approx(ref, rel=2e-14)
    if 0 < x < 50:   # and against its integral, e^x int_1^inf e^{-x t} t^-3 dt
        val = quad(lambda t: math.exp(-x * (t - 1)) / t ** 3, 1, np.inf, epsrel=1e-13)[0]
        assert bed.scaled_exp3(x) == pytest.approx(val, rel=1e-11)


@pytest.mark.parametrize("h,delta", [(50.0, 7.6), (100.0, 8.8), (5.0, 2.0), (1000.0, 12.0)])
def test_curvilinear_annular_bed_against_an_integration_of_26(h, delta):
    """u' + u/r = C (s/p) T^1/2 with s = S h^2/r^2, p = 1, T of (17), u(0) = 0, integrated here."""
    mat = AN
    lam = cl.bed_decay_length(mat)
    C = 5 * SQPI * 1.7 / (4 * J07)
    yE = h - delta
    lo = max(0.0, yE - 80 * lam)         # below, u' and u are below e^-40 of their top values

    def f(y, u):
        r = 2 * h - y
        return [C * (h / r) ** 2 * math.exp(-(yE - y) / (2 * lam)) - u[0] / r]   # S = T_E = 1

    ys = np.linspace(lo, yE, 9)
    u0 = float(bed.annular_curvilinear_bed_shape(lo, delta, h, lam)) * C
    sol = solve_ivp(f, (lo, yE), [u0], t_eval=ys, method="DOP853", rtol=1e-12, atol=1e-16)
    shape = bed.annular_curvilinear_bed_shape(ys, delta, h, lam)
    assert C * shape == pytest.approx(sol.y[0], rel=1e-9, abs=1e-13 * C * shape[-1])
    assert bed.annular_curvilinear_bed_shape(0.0, delta, h, lam) == pytest.approx(0.0, abs=1e-15)
    # the printed (28) is the limit lambda/r -> 0: they differ by O(lambda / h)
    printed = bed.annular_bed_shape(yE, delta, h, lam)
    assert abs(shape[-1] / printed - 1) < 3 * lam / h


def test_kinetic_bed_at_uniform_pressure_decays_over_l():
    """Annular kinetic bed: T^1/2 decays as e^{-x/l} below the interface, and the BVP's bed holds it."""
    sc = Annular(options=ModelOptions(bed_energy="kinetic"))
    r = granflow.solve(sc)
    assert r.success, r.message
    yE = sc.h - r.delta
    bed_part = r.y < yE
    yb, zb = r.y[bed_part], r.log_T[bed_part]
    slope = np.polyfit(yb, 0.5 * zb, 1)[0]               # d ln T^1/2 / dy
    assert slope == pytest.approx(1 / L_KIN_AN, rel=1e-10)
    # the bed velocity: u' = C S T^1/2 (h/r)^2 integrated from u(0) = 0 (here by quadrature)
    C = 5 * SQPI * 1.7 / (4 * J07)
    w_E = math.exp(0.5 * float(np.interp(yE, r.y, r.log_T)))
    u_E = quad(lambda y: C * r.S * w_E * math.exp(-(yE - y) / L_KIN_AN) * (sc.h / (2 * sc.h - y)) ** 2,
               max(0.0, yE - 60 * L_KIN_AN), yE, epsrel=1e-12)[0]
    assert np.interp(yE, r.y, r.u) == pytest.approx(u_E, rel=1e-6)
    # the flux the bed draws: -k T' with k of (5) at the interface
    k = 2 * M07 * 1.0 / (1.7 * SQPI * w_E)
    Q_fast = r.info["fast_layer"]["y"][2, 0]
    assert Q_fast == pytest.approx(-k * 2 * w_E * w_E / L_KIN_AN, rel=1e-8)


def test_kinetic_planar_bed_solves_its_equation():
    """Under gravity the kinetic bed is integrated: (p w')' = p w / l^2, w'/w = 1/l at y = 0."""
    sc = Planar(options=ModelOptions(bed_energy="kinetic"))
    prof = sc.bed.profile
    assert float(prof.log_slope(0.0)) == pytest.approx(1 / L_KIN_PL, rel=1e-12)
    yE = 62.0
    y = np.linspace(5.0, 60.0, 5501)
    dy = y[1] - y[0]
    w = np.exp(prof.log_w_rise(y, yE))
    p = 1 + 0.6 * 0.05 * (70 - y)                                  # Eq. (1)
    lhs = np.gradient(p * np.gradient(w, dy), dy)
    assert lhs[10:-10] == pytest.approx((p * w / L_KIN_PL ** 2)[10:-10], rel=1e-4)
    assert float(prof.log_slope(30.0)) > 1 / L_KIN_PL      # steeper than at uniform pressure
    # its velocity: shape' = (w / w_E) / p  (u' = C (s/p) T^1/2 with s = S)
    shape = prof.shape(y, yE)
    assert np.gradient(shape, dy)[10:-10] == pytest.approx((w / p)[10:-10], rel=1e-4)
    r = granflow.solve(sc)
    assert r.success and check_invariants(r) == []
    # the BVP's interface flux is -k T' of that bed: -4 M p_E rho_E w_E / (pi^1/2 (1+e))
    yE = sc.h - r.delta
    p_E = 1 + 0.6 * 0.05 * r.delta
    w_E = math.sqrt(float(sc.interface.temperature(p_E)))
    rho_E = float(prof.log_slope(yE))
    assert r.info["fast_layer"]["y"][2, 0] == pytest.approx(
        -4 * M09 * p_E * rho_E * w_E / (SQPI * 1.9), rel=1e-8)


# -- every variant by the BVP -------------------------------------------------------------------------

CASES = {
    "planar paper": lambda o: Planar(options=o),
    "annular h50 V2.5": lambda o: Annular(options=o),          # the four cases of Fig. 9
    "annular h100 V2.5": lambda o: Annular(h=100.0, options=o),
    "annular h200 V2.5": lambda o: Annular(h=200.0, options=o),
    "annular h50 V1": lambda o: Annular(V=1.0, options=o),
}


@pytest.fixture(scope="module")
def printed():
    return {case: granflow.solve(make(None)) for case, make in CASES.items()}


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_every_variant_converges_at_the_paper_cases(variant, case, printed):
    sc = CASES[case](ModelOptions(**VARIANTS[variant]))
    r = granflow.solve(sc)
    assert r.success, r.message
    assert r.info["regime"] == "bed" and 0 < r.delta < sc.h
    assert check_invariants(r) == []
    ref = printed[case]
    planar_noop = sc.kind == "planar" and variant != "2J" and variant != "kinetic"
    if planar_noop:     # no radius, no centrifugal force: the printed planar model
        assert r.delta == pytest.approx(ref.delta, rel=1e-6) and r.S == pytest.approx(ref.S, rel=1e-6)
    else:               # the variant changes the state
        assert abs(r.delta / ref.delta - 1) > 1e-3 or abs(r.S / ref.S - 1) > 1e-3


def test_curvilinear_difference_from_the_printed_model_falls_as_one_over_h():
    """At fixed delta the curvature terms u/r and Q/r are O(delta/h, lambda/h)."""
    delta = 5.0
    hs = [50.0, 200.0, 1000.0, 1e4]
    dV, dS = [], []
    for h in hs:
        a = granflow.solve_bvp(Annular(h=h), delta=delta)
        b = granflow.solve_bvp(Annular(h=h, options=ModelOptions(shear_rate="curvilinear")),
                               delta=delta)
        assert a.success and b.success
        dV.append(abs(b.info["V"] / a.info["V"] - 1))
        dS.append(abs(b.S / a.S - 1))
    for d in (dV, dS):
        slopes = np.diff(np.log(d)) / np.diff(np.log(hs))
        assert np.all(np.abs(slopes + 1) < 0.25), slopes
        assert abs(slopes[-1] + 1) < 0.02, slopes          # 1/h once h >> delta, lambda
    assert dV[0] > 1e-2 and dS[0] > 1e-3                   # a measurable difference to start from


def test_centrifugal_pressure_and_the_conditions_at_the_local_pressure():
    sc = Annular(options=ModelOptions(pressure="centrifugal"))
    r = granflow.solve(sc)
    assert r.success, r.message
    m = sc.material
    assert r.p[0] == pytest.approx(1.0, abs=1e-9)                # the outer cylinder: p(0) = 1
    assert np.all(np.diff(r.p) <= 1e-12) and r.p[-1] < 0.95      # falls toward the inner one
    # dp/dy = -nu u^2 / r along the whole gap (trapezoid on the profiles)
    nu, _ = cl.nu_from_pressure(r.p, r.T, m)
    g = -nu * r.u ** 2 / (2 * sc.h - r.y)
    drop = np.concatenate(([0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(r.y))))
    assert r.p - 1.0 == pytest.approx(drop, abs=2e-4 * abs(drop[-1]))
    # nu = nu_E at the interface, under the local pressure there
    yE = sc.h - r.delta
    assert float(np.interp(yE, r.y, nu)) == pytest.approx(m.nu_E, rel=1e-6)
    # Richman at the inner wall with p_h: u_B = c (S/p_h) T_h^1/2, Q(h) = -(S u_B - c_w p_h T_h^1/2 / L_h)
    p_h, T_h = r.p[-1], r.T[-1]
    c = boundary.slip_coefficient(m)
    assert r.u_slip == pytest.approx(c * r.S / p_h * math.sqrt(T_h), rel=1e-8)
    nu_h, _ = cl.nu_from_pressure(p_h, T_h, m)
    gamma_h = r.S / cl.viscosity(p_h, T_h, m)
    L_h = cl.correlation_length(nu_h, T_h, gamma_h, m)
    c_w = 2 ** 1.5 * (1 - math.cos(m.psi)) / math.sin(m.psi) ** 2 * (1 - m.eps) / SQPI
    assert r.Q[-1] == pytest.approx(-(r.S * r.u_slip - c_w * p_h * math.sqrt(T_h) / L_h), rel=1e-6)


@pytest.mark.parametrize("variant", ["curvilinear+centrifugal", "kinetic", "2J"])
def test_variant_prescribed_delta_S_and_onset(variant):
    sc = Annular(options=ModelOptions(**VARIANTS[variant]))
    rd = granflow.solve_bvp(sc, delta=5.0)
    assert rd.success, rd.message
    back = granflow.solve(sc.with_V(rd.info["V"]))
    assert back.delta == pytest.approx(5.0, rel=1e-5) and back.S == pytest.approx(rd.S, rel=1e-5)
    rs = granflow.solve_bvp(sc, S=1.02 * back.S, guess=back)
    assert rs.success, rs.message
    again = granflow.solve(sc.with_V(rs.scene.V), guess=rs)
    assert again.S == pytest.approx(1.02 * back.S, rel=1e-5)
    # the onset: the state without fast flow reaches nu(h) = nu_E there
    V_on = granflow.onset_velocity(sc)
    r0 = granflow.solve(sc.with_V(V_on * (1 - 1e-9)))
    assert r0.success and r0.delta == 0.0 and r0.info["regime"] == "no-fast-flow"
    nu_h = cl.nu_from_pressure(r0.p[-1], r0.T[-1], sc.material)[0]
    assert float(nu_h) == pytest.approx(sc.material.nu_E, rel=1e-7)
    assert check_invariants(r0) == []


def test_branch_traces_a_variant_through_its_onset():
    sc = Annular(options=ModelOptions(shear_rate="curvilinear"))
    br = granflow.branch(sc, 0.3, 1.5)
    assert br.onset is not None and br.onset.connected
    assert br.onset.no_fast_end == pytest.approx(granflow.onset_velocity(sc), rel=1e-9)
    fast = np.asarray(br.delta) > 0
    assert np.asarray(br.V)[fast].max() > 1.4


@pytest.mark.parametrize("opts", [dict(pressure="centrifugal"),
                                  dict(pressure="centrifugal", shear_rate="curvilinear")])
def test_centrifugal_fast_wall_cold_bvp_continues_from_a_lower_V(opts):
    """At V = 10 the uniform-pressure start is too far: the cold BVP continues from V/2."""
    sc = Annular(h=50.0, V=10.0, options=ModelOptions(**opts))
    ref, fv = granflow.solve(sc), granflow.solve(sc, method="transient")
    assert ref.success and fv.success, (ref.message, fv.message)
    assert abs(fv.delta - ref.delta) <= max(1e-3 * ref.delta, 0.01)
    assert abs(fv.S / ref.S - 1.0) <= 1e-3
