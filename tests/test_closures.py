"""Constitutive relations, Eqs. (2)-(10) and (14)-(16), against values worked by hand.

Every expected value below is written out from the printed formula with the
numbers substituted (and, where useful, its decimal value worked by hand); none
comes from the function under test.
"""

import math

import numpy as np
import pytest

from granflow.physics import closures as cl
from granflow.physics.material import ANNULAR_PAPER, PLANAR_PAPER, Material, ModelOptions

pytestmark = pytest.mark.usefixtures("fp_raise")   # NumPy floating-point errors raise

SQPI = math.sqrt(math.pi)
PL = PLANAR_PAPER      # e = 0.9, eps = 0.7, nu_c = 0.587
AN = ANNULAR_PAPER     # e = 0.7, eps = 0.5, nu_c = 0.587

# J(e) = (1+e)/2 + pi (1+e)^2 (3e-1) / [96 - 24(1-e)^2 - 20(1-e^2)]
# e = 0.9: 0.95 + pi * 3.61 * 1.7 / (96 - 0.24 - 3.8)  = 0.95 + 19.279954/91.96 = 1.1596559
J09 = 0.95 + math.pi * 3.61 * 1.7 / 91.96
# e = 0.7: 0.85 + pi * 2.89 * 1.1 / (96 - 2.16 - 10.2) = 0.85 + 9.987123/83.64 = 0.9694061
J07 = 0.85 + math.pi * 2.89 * 1.1 / 83.64
# M(e) = (1+e)/2 + 9 pi (1+e)^2 (2e-1) / [128 - 56(1-e)]
# e = 0.9: 0.95 + 9 pi * 3.61 * 0.8 / (128 - 5.6)  = 0.95 + 81.656276/122.4 = 1.6171264
M09 = 0.95 + 9 * math.pi * 3.61 * 0.8 / 122.4
# e = 0.7: 0.85 + 9 pi * 2.89 * 0.4 / (128 - 16.8) = 0.85 + 32.685130/111.2 = 1.1439310
M07 = 0.85 + 9 * math.pi * 2.89 * 0.4 / 111.2


def test_J_and_M_by_hand():
    assert J09 == pytest.approx(1.1596559, rel=1e-7)
    assert J07 == pytest.approx(0.9694061, rel=1e-7)
    assert M09 == pytest.approx(1.6171264, rel=1e-7)
    assert M07 == pytest.approx(1.1439310, rel=1e-7)
    assert cl.J_coefficient(0.9) == pytest.approx(J09, rel=1e-14)
    assert cl.J_coefficient(0.7) == pytest.approx(J07, rel=1e-14)
    assert cl.M_coefficient(0.9) == pytest.approx(M09, rel=1e-14)
    assert cl.M_coefficient(0.7) == pytest.approx(M07, rel=1e-14)
    # vectorised
    assert cl.J_coefficient(np.array([0.7, 0.9])) == pytest.approx([J07, J09], rel=1e-14)


def test_radial_distribution_and_combination_by_hand():
    # g0 = 2/(nu_c - nu): nu = 0.55, nu_c = 0.587 -> 2/0.037 = 54.054054
    assert cl.radial_distribution(0.55, PL) == pytest.approx(54.054054054, rel=1e-10)
    # nu^2 g0 = 0.3025 * 54.054054 = 16.351351
    assert cl.nu2g0(0.55, PL) == pytest.approx(16.351351351, rel=1e-10)
    # (nu^2 g0)_nu = 2 nu (2 nu_c - nu)/(nu_c - nu)^2 = 1.1 * 0.624 / 0.001369 = 501.3879
    assert cl.d_nu2g0_dnu(0.55, PL) == pytest.approx(1.1 * 0.624 / 0.001369, rel=1e-12)
    # the dnu argument overrides nu_c - nu
    assert cl.radial_distribution(0.55, PL, dnu=1e-12) == pytest.approx(2e12, rel=1e-15)
    # the former signature (nu_c as a number) still takes the paper's g0, with a warning
    with pytest.warns(DeprecationWarning, match="pass the Material"):
        assert cl.nu2g0(0.55, 0.587) == cl.nu2g0(0.55, PL)


def test_d_nu2g0_is_the_derivative():
    nu = np.linspace(0.3, 0.58, 7)
    h = 1e-6
    fd = (cl.nu2g0(nu + h, PL) - cl.nu2g0(nu - h, PL)) / (2 * h)
    assert cl.d_nu2g0_dnu(nu, PL) == pytest.approx(fd, rel=1e-7)


# A fast-flow state used below: nu = 0.55, T = 0.01, u' = 0.3, T' = -0.002 (planar set)
NU, T, DU, DT = 0.55, 0.01, 0.3, -0.002
N2G = 0.55 ** 2 * 2 / 0.037           # 16.351351


def test_pressure_eq2_by_hand():
    # p = 2 (1+e) nu^2 g0 T = 2 * 1.9 * 16.351351 * 0.01 = 0.6213514
    assert cl.pressure(NU, T, PL) == pytest.approx(2 * 1.9 * N2G * 0.01, rel=1e-14)
    assert cl.pressure(NU, T, PL) == pytest.approx(0.6213514, rel=1e-7)
    # annular set: 2 * 1.7 * 16.351351 * 0.01 = 0.5559459
    assert cl.pressure(NU, T, AN) == pytest.approx(0.5559459, rel=1e-7)


def test_shear_stress_eq3_by_hand():
    # s = 8 J nu^2 g0 T^1/2 u' / (5 pi^1/2) = 8 * 1.1596559 * 16.351351 * 0.1 * 0.3 / 8.8622693
    expected = 8 * J09 * N2G * 0.1 * 0.3 / (5 * SQPI)
    assert expected == pytest.approx(0.5135102, rel=1e-6)
    assert cl.shear_stress(NU, T, DU, PL) == pytest.approx(expected, rel=1e-14)


def test_viscosity_is_shear_stress_over_shear_rate():
    nu = np.array([0.5, 0.55, 0.58, 0.586])
    Tn = np.array([0.1, 0.01, 0.003, 1e-5])
    du = 0.37
    for mat in (PL, AN):
        p = cl.pressure(nu, Tn, mat)                   # Eq. (2)
        s = cl.shear_stress(nu, Tn, du, mat)           # Eq. (3)
        assert cl.viscosity(p, Tn, mat) * du == pytest.approx(s, rel=1e-13)
    # and by hand: eta = 4 J p / (5 pi^1/2 (1+e) T^1/2)
    assert cl.viscosity(1.0, 0.04, PL) == pytest.approx(4 * J09 / (5 * SQPI * 1.9 * 0.2), rel=1e-14)


def test_energy_flux_eq5_by_hand():
    # Q = -4 M nu^2 g0 T^1/2 T' / pi^1/2 = -4 * 1.6171264 * 16.351351 * 0.1 * (-0.002) / 1.7724539
    expected = -4 * M09 * N2G * 0.1 * (-0.002) / SQPI
    assert expected == pytest.approx(1.1934732e-2, rel=1e-6)
    assert cl.energy_flux(NU, T, DT, PL) == pytest.approx(expected, rel=1e-14)
    assert cl.conductivity(N2G, T, PL) * 0.002 == pytest.approx(expected, rel=1e-14)


def test_dissipation_eq6_by_hand():
    # Gamma = 12 (1 - eps^2) nu^2 g0 T^3/2 / (pi^1/2 L), L = 1.3:
    # 12 * 0.51 * 16.351351 * 0.001 / (1.7724539 * 1.3) = 0.1000703/2.3041900 = 4.342970e-2
    expected = 12 * 0.51 * N2G * 0.001 / (SQPI * 1.3)
    assert expected == pytest.approx(4.342970e-2, rel=1e-6)
    assert cl.dissipation(N2G, T, 1.3, PL) == pytest.approx(expected, rel=1e-14)
    # annular set (eps = 0.5): 1 - eps^2 = 0.75
    assert cl.dissipation(N2G, T, 1.3, AN) == pytest.approx(expected * 0.75 / 0.51, rel=1e-14)


def test_correlation_length_eq7_by_hand():
    # L = [4J/(15(1-eps^2))]^1/2 [1 + 26(1-eps)/15 (nu-0.49)/(0.64-nu)]^3/2 u'/T^1/2
    # planar, nu = 0.55: bracket = 1 + 0.52 * 0.06/0.09 = 1.3466667
    c = math.sqrt(4 * J09 / (15 * 0.51))        # sqrt(4.6386235/7.65) = 0.7786886
    assert c == pytest.approx(0.7786886, rel=1e-6)
    f = 1 + 0.52 * 0.06 / 0.09
    expected = c * f ** 1.5 * 0.3 / 0.1
    assert expected == pytest.approx(0.7786886 * 1.5627524 * 3, rel=1e-6)
    assert cl.correlation_length(NU, T, DU, PL) == pytest.approx(expected, rel=1e-14)
    assert cl.correlation_length_bracket(0.55, PL) == pytest.approx(f, rel=1e-14)
    # the shear rate enters by its magnitude
    assert cl.correlation_length(NU, T, -DU, PL) == pytest.approx(expected, rel=1e-14)


def test_correlation_length_below_0_49_printed_and_floor():
    # nu = 0.45 < 0.49: bracket = 1 + 0.52 * (-0.04)/0.19 = 0.8905263 < 1
    f = 1 + 0.52 * (-0.04) / 0.19
    assert f == pytest.approx(0.8905263, rel=1e-7)
    c = math.sqrt(4 * J09 / (15 * 0.51))
    # u' = 0.1, T = 0.01: u'/T^1/2 = 1, L printed = 0.7786886 * 0.8905263^1.5 = 0.6543860
    printed = c * f ** 1.5 * 1.0
    assert printed == pytest.approx(0.6543860, rel=1e-6)
    assert cl.correlation_length(0.45, 0.01, 0.1, PL) == pytest.approx(printed, rel=1e-14)
    assert cl.correlation_length(0.45, 0.01, 0.1, PL, ModelOptions(correlation_length="printed")) \
        == pytest.approx(printed, rel=1e-14)
    floor = ModelOptions(correlation_length="floor")
    assert cl.correlation_length(0.45, 0.01, 0.1, PL, floor) == 1.0
    # the floor leaves lengths above one diameter alone
    assert cl.correlation_length(0.45, 0.01, 1.0, PL, floor) == pytest.approx(10 * printed, rel=1e-14)


def test_correlation_length_very_dilute_is_finite():
    # bracket < 0 when 0.52 (0.49 - nu) > 0.64 - nu, i.e. nu < 0.3025...: clipped to L = 0, no NaN
    with np.errstate(all="raise"):
        L = cl.correlation_length(np.array([0.1, 0.2]), 0.01, 0.1, PL)
    assert np.all(np.isfinite(L)) and np.all(L >= 0)


def test_bed_correlation_length_eq16_and_decay_length_eq15_by_hand():
    # Eq. (16): L = 1 + 26 (1-eps)/15 (nu_c - 0.49)/(0.64 - nu_c)
    # planar: 1 + 0.52 * 0.097/0.053 = 1.9516981; annular (eps = 0.5): 1 + 26*0.5/15 * 1.8301887 = 2.5861635
    L_pl = 1 + 26 * 0.3 / 15 * 0.097 / 0.053
    L_an = 1 + 26 * 0.5 / 15 * 0.097 / 0.053
    assert L_pl == pytest.approx(1.9516981, rel=1e-7)
    assert L_an == pytest.approx(2.5861635, rel=1e-7)
    assert cl.bed_correlation_length(PL) == pytest.approx(L_pl, rel=1e-14)
    assert cl.bed_correlation_length(AN) == pytest.approx(L_an, rel=1e-14)
    # Eq. (15): lambda = [L M / (3 (1 - eps))]^1/2
    # planar: sqrt(1.9516981 * 1.6171264 / 0.9) = sqrt(3.5068251) = 1.8726519
    # annular: sqrt(2.5861635 * 1.1439310 / 1.5) = sqrt(1.9722618) = 1.4043724
    assert math.sqrt(L_pl * M09 / 0.9) == pytest.approx(1.8726519, rel=1e-7)
    assert math.sqrt(L_an * M07 / 1.5) == pytest.approx(1.4043724, rel=1e-7)
    assert cl.bed_decay_length(PL) == pytest.approx(math.sqrt(L_pl * M09 / 0.9), rel=1e-14)
    assert cl.bed_decay_length(AN) == pytest.approx(math.sqrt(L_an * M07 / 1.5), rel=1e-14)


def test_stress_ratio_eq14_by_hand():
    # s/p = 4 J u' / (5 pi^1/2 (1+e) T^1/2); planar, u' = 0.3, T = 0.01:
    # 4 * 1.1596559 * 0.3 / (8.8622693 * 1.9 * 0.1) = 1.3915870/1.6838312 = 0.8264410
    expected = 4 * J09 * 0.3 / (5 * SQPI * 1.9 * 0.1)
    assert expected == pytest.approx(0.8264410, rel=1e-7)
    assert cl.stress_ratio(0.3, 0.01, PL) == pytest.approx(expected, rel=1e-14)
    # consistent with (3)/(2) in the fast flow (the bed assumption of section 2.2)
    assert cl.stress_ratio(DU, T, PL) == pytest.approx(
        cl.shear_stress(NU, T, DU, PL) / cl.pressure(NU, T, PL), rel=1e-13)


def test_bed_conductivity_factor():
    # bed k = 2 M p / (pi^1/2 T^1/2) = (1+e) times Eq. (5) at the same p, T; "continuous" drops (1+e)
    p, Tb = 1.4, 2e-3
    k5 = cl.conductivity(cl.nu2g0_from_pressure(p, Tb, PL), Tb, PL)
    assert cl.bed_conductivity(p, Tb, PL) == pytest.approx(2 * M09 * 1.4 / (SQPI * math.sqrt(2e-3)),
                                                           rel=1e-14)
    assert cl.bed_conductivity(p, Tb, PL) == pytest.approx(1.9 * k5, rel=1e-13)
    assert cl.bed_conductivity(p, Tb, PL, ModelOptions(bed_flux="continuous")) == pytest.approx(k5, rel=1e-13)


# -- nu from p/T, cancellation-free --------------------------------------------------------------

@pytest.mark.parametrize("mat", [PL, AN, Material(e=0.5, nu_c=0.62, nu_E=0.6)])
def test_nu_from_pressure_round_trip(mat):
    nu = np.array([0.05, 0.3, 0.49, 0.55, 0.58, 0.586])
    nu = nu[nu < mat.nu_c]
    Tn = np.array([10.0, 1.0, 0.1, 1e-3, 1e-6, 1e-9])[:nu.size]
    p = cl.pressure(nu, Tn, mat)
    nu2, dnu2 = cl.nu_from_pressure(p, Tn, mat)
    assert nu2 == pytest.approx(nu, rel=1e-14)
    assert dnu2 == pytest.approx(mat.nu_c - nu, rel=1e-12)
    assert cl.pressure(nu2, Tn, mat, dnu=dnu2) == pytest.approx(p, rel=1e-14)
    assert cl.nu2g0_from_pressure(p, Tn, mat) == pytest.approx(cl.nu2g0(nu, mat), rel=1e-13)
    assert cl.temperature_at(nu2, p, mat, dnu=dnu2) == pytest.approx(Tn, rel=1e-14)


@pytest.mark.parametrize("dnu", [1e-15, 1e-18, 3.7e-25])
def test_nu_from_pressure_keeps_tiny_gap_accurate(dnu):
    # Prescribe nu_c - nu = dnu exactly: nu^2 = a (nu_c - nu) with a = p/(4(1+e)T), so
    # a = (nu_c - dnu)^2 / dnu = (nu_c^2 - 2 nu_c dnu + dnu^2) / dnu. Take p = 1, T = 1/(4(1+e)a).
    nc = PL.nu_c
    a = (nc * nc - 2 * nc * dnu + dnu * dnu) / dnu
    Tn = 1.0 / (4 * (1 + PL.e) * a)
    with np.errstate(all="raise"):
        nu, d = cl.nu_from_pressure(1.0, Tn, PL)
    assert d == pytest.approx(dnu, rel=3e-15)
    assert nu <= nc
    # naive subtraction would give 0 or a multiple of the ulp of nu_c (1.1e-16)
    assert abs(d - dnu) < 1e-3 * dnu


def test_nu_from_pressure_extremes_without_fp_errors():
    p = np.array([1.0, 1.0, 3.1, 1.0])
    Tn = np.array([1e-150, 1e-30, 1e3, 1e8])
    with np.errstate(all="raise"):
        nu, d = cl.nu_from_pressure(p, Tn, PL)
    assert np.all((nu > 0) & (nu <= PL.nu_c) & (d > 0))   # nu rounds to nu_c; d does not
    assert np.all(np.isfinite(nu) & np.isfinite(d))
    # deep-bed limit: nu_c - nu = nu^2/a -> nu_c^2 * 4(1+e)T/p
    assert d[0] == pytest.approx(0.587 ** 2 * 4 * 1.9 * 1e-150, rel=1e-14)


def test_nu_from_pressure_no_overflow_when_T_is_tiny():
    with np.errstate(all="raise"):
        nu, d = cl.nu_from_pressure(1.0, 1e-300, PL)
    assert d == pytest.approx(0.587 ** 2 * 4 * 1.9 * 1e-300, rel=1e-14)


# -- Eq. (8) against the derivative of nu(p(y), T(y)) --------------------------------------------

@pytest.mark.parametrize("mat,g", [(PL, 0.05), (PL, 0.5), (AN, 0.0)])
def test_nu_gradient_eq8_matches_finite_differences(mat, g):
    h = 70.0

    def p_of(y):
        return 1 + 0.6 * g * (h - y)                  # Eq. (1); g = 0 is the annular p = 1

    def T_of(y):
        return 2e-3 * np.exp(0.35 * (y - 60.0)) * (1 + 0.1 * np.sin(y))

    def dT_of(y):
        return 2e-3 * np.exp(0.35 * (y - 60.0)) * (0.35 * (1 + 0.1 * np.sin(y)) + 0.1 * np.cos(y))

    y = np.linspace(60.0, 69.0, 10)
    nu, dnu = cl.nu_from_pressure(p_of(y), T_of(y), mat)
    Q = cl.energy_flux(nu, T_of(y), dT_of(y), mat, dnu=dnu)            # Eq. (5)
    got = cl.nu_gradient(nu, T_of(y), Q, -0.6 * g, mat, dnu=dnu)       # Eq. (8)/(22)
    step = 1e-5
    fd = (cl.nu_from_pressure(p_of(y + step), T_of(y + step), mat)[0]
          - cl.nu_from_pressure(p_of(y - step), T_of(y - step), mat)[0]) / (2 * step)
    assert got == pytest.approx(fd, rel=1e-6, abs=1e-12)
