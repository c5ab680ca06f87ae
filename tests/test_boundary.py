"""Boundary conditions (11), (12), (13)/(25) against values worked by hand."""

import math

import numpy as np
import pytest

from granflow.physics import boundary as bc
from granflow.physics import coefficients
from granflow.physics.material import (
    ANNULAR_PAPER,
    B_RICHMAN_LIKELY,
    B_RICHMAN_PRINTED,
    PLANAR_PAPER,
    Material,
    ModelOptions,
)

pytestmark = pytest.mark.usefixtures("fp_raise")   # NumPy floating-point errors raise

SQPI = math.sqrt(math.pi)
PL = PLANAR_PAPER
AN = ANNULAR_PAPER
M09 = 0.95 + 9 * math.pi * 3.61 * 0.8 / 122.4  # M(0.9) = 1.6171264
M07 = 0.85 + 9 * math.pi * 2.89 * 0.4 / 111.2  # M(0.7) = 1.1439310

# psi = pi/6: sin^2 = 1/4, csc^2 = 4, cos = 3^1/2/2 = 0.8660254, 1 - cos = 0.1339746
COS = math.sqrt(3) / 2
# denominator of (11): (2/3) * 4 * 0.1339746 - 0.8660254 = 0.3572656 - 0.8660254 = -0.5087598
DEN = (2 / 3) * 4 * (1 - COS) - COS


def test_slip_denominator_by_hand():
    # with csc^2 psi (1 - cos psi) = 1/(1 + cos psi): 2/(3(1 + cos)) - cos, worked to 40 digits
    assert DEN == pytest.approx(-0.5087598138762750, rel=1e-14)
    assert coefficients.slip_denominator(math.pi / 6) == pytest.approx(-0.5087598138762750, rel=1e-14)


@pytest.mark.parametrize("mat,B,value", [
    # Eq. (11) at psi = pi/6 (sin^2 = 1/4, denominator 2/(3(1 + 3^1/2/2)) - 3^1/2/2), with
    # 2^5/2 = 4 2^1/2 and 2^3/2 = 2 2^1/2, worked by hand in 40-digit decimal arithmetic.
    # B likely, planar: J(0.9) = 1.15965587336973...; num = 0.57093...
    (PL, B_RICHMAN_LIKELY, 2.223539574086165),
    (AN, B_RICHMAN_LIKELY, 2.553188715949633),
    # B printed (26.657): the numerator turns negative and the slip grows about twelvefold
    (PL, B_RICHMAN_PRINTED, 25.83355647164420),
    (AN, B_RICHMAN_PRINTED, 27.82375761296322),
])
def test_slip_coefficient_eq11_both_B(mat, B, value):
    m = mat.replace(B=B)
    assert bc.slip_coefficient(m) == pytest.approx(value, rel=1e-13)
    # u_B = c (S/p) T_h^1/2: S = 0.44, T_h = 0.04, at the moving wall (p = 1) and under p = 2
    assert bc.wall_slip(0.44, 0.04, m) == pytest.approx(value * 0.44 * 0.2, rel=1e-13)
    assert bc.wall_slip(0.44, 0.04, m, p=2.0) == pytest.approx(value * 0.22 * 0.2, rel=1e-13)


def test_printed_B_slips_an_order_of_magnitude_more():
    # the point of reading note 2: with the printed B the slip is ~12x larger
    ratio = bc.slip_coefficient(PL.replace(B=B_RICHMAN_PRINTED)) / bc.slip_coefficient(PL)
    assert ratio == pytest.approx(25.83355647164420 / 2.223539574086165, rel=1e-12)


def test_slip_is_singular_near_1_0957_rad():
    # the denominator of (11) changes sign at PSI_SINGULAR: the coefficient grows like
    # 1/(psi - PSI_SINGULAR) on either side of the excluded band, and changes sign
    from granflow.physics.material import PSI_SINGULAR
    near = bc.slip_coefficient(Material(psi=PSI_SINGULAR - 0.021))
    far = bc.slip_coefficient(Material(psi=PSI_SINGULAR - 0.3))
    above = coefficients.wall_slip_coefficient(PL.e, PSI_SINGULAR + 0.021, PL.B)
    assert near > 5 * far > 0
    assert above < 0
    # a bumpiness with a negative slip coefficient is rejected by Material
    with pytest.raises(ValueError, match="^psi "):
        Material(psi=PSI_SINGULAR + 0.021)


def test_slip_vectorised():
    T = np.array([1e-4, 1e-2, 1.0])
    assert bc.wall_slip(0.5, T, PL) == pytest.approx(2.223539574086165 * 0.5 * np.sqrt(T), rel=1e-13)


@pytest.mark.parametrize("mat,eps,cw", [
    # c_w = 2^3/2 (1 - cos psi) csc^2 psi (1 - eps)/pi^1/2 = 2.8284271*0.1339746*4*0.3/1.7724539 = 0.2565510
    (PL, 0.7, 0.2565510),
    (AN, 0.5, 0.4275850),
])
def test_wall_energy_flux_eq12_by_hand(mat, eps, cw):
    expected_cw = 2 ** 1.5 * (1 - COS) * 4 * (1 - eps) / SQPI
    assert expected_cw == pytest.approx(cw, rel=1e-6)
    assert bc.wall_dissipation_coefficient(mat) == pytest.approx(expected_cw, rel=1e-13)
    # Q_B = S u_B - c_w T_h^1/2 / L_h; S = 0.44, u_B = 0.2, T_h = 0.04, L_h = 2.5
    expected = 0.44 * 0.2 - expected_cw * 0.2 / 2.5
    assert bc.wall_energy_flux(0.44, 0.2, 0.04, 2.5, mat) == pytest.approx(expected, rel=1e-13)
    # under a pressure p the wall dissipation scales with p (p = 1 is the printed form)
    expected_p = 0.44 * 0.2 - expected_cw * 3.0 * 0.2 / 2.5
    assert bc.wall_energy_flux(0.44, 0.2, 0.04, 2.5, mat, p=3.0) == pytest.approx(expected_p, rel=1e-13)


@pytest.mark.parametrize("mat,value", [
    # 2 [3 M (1-eps) / (pi L)]^1/2 with L = 1.9516981, worked in 40-digit decimal arithmetic:
    # planar M(0.9) = 1.6171264399681855, eps = 0.7; annular M(0.7) = 1.1439310248916206, eps = 0.5
    (PL, 0.9744105631507852),
    (AN, 1.0580210018127139),
])
def test_bed_flux_coefficient_by_hand(mat, value):
    assert bc.bed_flux_coefficient(1.9516981, mat) == pytest.approx(value, rel=1e-13)


def test_bed_energy_flux_eq13_planar_by_hand():
    # Eq. (13): Q_E = -2 (1 + 0.6 g delta) [3M(1-eps)/(pi L)]^1/2 T^1/2
    # g = 0.05, delta = 7.4 -> p_E = 1 + 0.222 = 1.222; L = 1.9516981; T_E = 2.74e-3
    p_E = 1 + 0.6 * 0.05 * 7.4
    assert p_E == pytest.approx(1.222, rel=1e-15)
    expected = -2 * 1.222 * math.sqrt(3 * M09 * 0.3 / (math.pi * 1.9516981)) * math.sqrt(2.74e-3)
    assert expected == pytest.approx(-1.222 * 0.9744106 * 0.05234501, rel=1e-6)
    assert bc.bed_energy_flux(p_E, 2.74e-3, 1.9516981, PL) == pytest.approx(expected, rel=1e-13)
    assert (bc.bed_energy_flux(p_E, 2.74e-3, 1.9516981, PL, ModelOptions())
            == pytest.approx(expected, rel=1e-13))


def test_bed_energy_flux_eq25_annular_by_hand():
    # Eq. (25): the same without the pressure factor (p_E = 1)
    expected = -2 * math.sqrt(3 * M07 * 0.5 / (math.pi * 2.5861635)) * math.sqrt(0.003)
    assert expected == pytest.approx(-0.9191208 * 0.05477226, rel=1e-6)
    assert bc.bed_energy_flux(1.0, 0.003, 2.5861635, AN) == pytest.approx(expected, rel=1e-13)


def test_bed_energy_flux_continuous_option():
    # "continuous": the bed conductivity is that of Eq. (5) at nu_E, i.e. (13) divided by (1+e)
    opt = ModelOptions(bed_flux="continuous")
    for mat in (PL, AN):
        paper = bc.bed_energy_flux(1.3, 0.002, 2.0, mat)
        cont = bc.bed_energy_flux(1.3, 0.002, 2.0, mat, opt)
        assert cont == pytest.approx(paper / (1 + mat.e), rel=1e-14)
        assert cont < 0 and paper < 0


def test_bed_flux_is_minus_bed_conductivity_times_gradient():
    # (13) is -k T' with T' = T/lambda from (17) and k = bed_conductivity, lambda with L of (16)
    from granflow.physics import closures as cl
    for mat in (PL, AN):
        lam = cl.bed_decay_length(mat)
        L = cl.bed_correlation_length(mat)
        for opt in (ModelOptions(), ModelOptions(bed_flux="continuous")):
            k = cl.bed_conductivity(1.2, 3e-3, mat, opt)
            assert -k * 3e-3 / lam == pytest.approx(bc.bed_energy_flux(1.2, 3e-3, L, mat, opt), rel=1e-13)


def test_boundary_functions_are_fp_clean():
    with np.errstate(all="raise"):
        T = np.logspace(-30, 1, 9)
        bc.wall_slip(0.5, T, PL)
        bc.wall_energy_flux(0.5, 0.1, T, 1.5, PL)
        bc.bed_energy_flux(1.0, T, 1.9, PL)


# --------------------------------------------------------------------------- boundary objects
def test_bumpy_walls_act_by_their_outward_normal():
    from granflow.scenes.boundaries import BumpyWall, FixedBumpyWall, MovingBumpyWall
    c = 2.223539574086165                      # slip coefficient of the planar set (above)
    top = MovingBumpyWall(70.0, 2.0, PL)
    bottom = BumpyWall(0.0, -1, 0.0, PL)       # a bumpy wall below a fast flow
    s, T, p = 0.44, 0.04, 1.0
    u_B = top.slip(s, T, p)
    assert u_B == pytest.approx(c * 0.44 * 0.2, rel=1e-13)
    # top: u(h) = V - u_B, Q(h) = -Q_B; bottom: u(0) = u_B, Q(0) = +Q_B
    assert top.grain_velocity(u_B) == pytest.approx(2.0 - c * 0.088, rel=1e-13)
    assert bottom.grain_velocity(bottom.slip(s, T, p)) == pytest.approx(c * 0.088, rel=1e-13)
    assert top.energy_flux(0.3) == -0.3 and bottom.energy_flux(0.3) == 0.3
    assert top.velocity_for(top.grain_velocity(u_B), u_B) == pytest.approx(2.0, rel=1e-15)
    # the Robin form u + n l u' = V_w of the slip, with s = eta u'
    eta, du = 1.7, 0.25
    for wall in (top, bottom):
        ell = wall.slip_length(T, eta, p=2.0)
        u_w = wall.grain_velocity(wall.slip(eta * du, T, p=2.0))
        assert u_w + wall.normal * ell * du == pytest.approx(wall.velocity, abs=1e-15)
    # a fixed wall that the bed reaches: T'(0) = T(0)/lambda, or no flux
    fixed = FixedBumpyWall(PL)
    assert (fixed.position, fixed.normal, fixed.velocity, fixed.thermal) == (0.0, -1, 0.0, "bed")
    assert fixed.log_temperature_slope(2.5) == 0.4
    assert fixed.log_temperature_slope(2.5, "adiabatic") == 0.0
    with pytest.raises(ValueError, match="^bottom "):
        fixed.log_temperature_slope(2.5, "warm")
    with pytest.raises(ValueError, match="^normal "):
        BumpyWall(0.0, 0, 0.0, PL)


def test_erodible_bed_by_its_normal():
    from granflow.physics import closures as cl
    from granflow.scenes.boundaries import ErodibleBed
    below, above = ErodibleBed(PL), ErodibleBed(PL, normal=1)
    Q13 = bc.bed_energy_flux(1.222, 2.74e-3, 1.9516981, PL)
    assert Q13 < 0
    assert below.energy_flux(1.222, 2.74e-3, 1.9516981) == Q13      # into a bed below: downward
    assert above.energy_flux(1.222, 2.74e-3, 1.9516981) == -Q13     # into a bed above: upward
    # nu = nu_E at T_E: the switch temperature of the scenes' tests, 0.007/(3.8 * 2 * 0.58^2)
    assert below.temperature(1.0) == pytest.approx(0.007 / (3.8 * 2 * 0.58 ** 2), rel=1e-12)
    # the interface L: Eq. (7) at the interface state, or (16) with interface_L = "bed"
    assert below.correlation_length(0.58, 2.74e-3, 3.0) == pytest.approx(
        cl.correlation_length(0.58, 2.74e-3, 3.0, PL), rel=1e-15)
    bed_L = ErodibleBed(PL, ModelOptions(interface_L="bed")).correlation_length(0.58, 2.74e-3, 3.0)
    assert bed_L == pytest.approx(1 + 0.52 * 0.097 / 0.053, rel=1e-14)
    # the conductivity that draws Q_E under (17): -kappa T_E / lambda = Q_E
    kappa = below.conductivity(Q13, 2.74e-3, 1.38)
    assert -kappa * 2.74e-3 / 1.38 == pytest.approx(Q13, rel=1e-15)
