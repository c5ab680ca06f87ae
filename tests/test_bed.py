"""The analytic bed, Eqs. (17)-(20) and (27)-(29), against numerical quadrature.

The reference integrates the bed shear rate of (14)/(26),
u' = 5 pi^1/2 (1+e)/(4J) s T^1/2 / p, with T of (17), from u(0) = 0, using
scipy.integrate.quad on pieces of length 2 lambda (the e-folding length of u').
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import exp1

from granflow import Annular, Planar
from granflow.physics import bed
from granflow.physics.closures import J_coefficient, bed_decay_length
from granflow.physics.material import ANNULAR_PAPER, PLANAR_PAPER, Material

pytestmark = pytest.mark.usefixtures("fp_raise")   # NumPy floating-point errors raise


def _quad_pieces(f, a, b, piece):
    if b <= a:
        return 0.0
    edges = np.linspace(a, b, max(2, int(math.ceil((b - a) / piece)) + 1))
    return math.fsum(quad(f, lo, hi, epsabs=0.0, epsrel=2e-14, limit=200)[0]
                     for lo, hi in zip(edges[:-1], edges[1:]))


def bed_u_by_quadrature(y, *, kind, h, delta, lam, mat, S, T_E, g=0.0):
    """u(y) = int_0^y u' dy' with u' from (14)/(26) and T from (17), written out here."""
    C = 5 * math.sqrt(math.pi) * (1 + mat.e) / (4 * J_coefficient(mat.e))
    yE = h - delta

    def du(yy):
        T = T_E * math.exp(-(yE - yy) / lam)                          # Eq. (17)
        if kind == "planar":
            p, s = 1 + 0.6 * g * (h - yy), S                          # Eq. (1), s = S
        else:
            p, s = 1.0, S * (h / (2 * h - yy)) ** 2                   # p = 1, Eq. (21)
        return C * s * math.sqrt(T) / p                               # Eq. (14)/(26) inverted

    return _quad_pieces(du, 0.0, y, 2 * lam)


PLANAR_CASES = [
    # (h, g, delta)
    (70.0, 0.05, 7.41),     # the paper's case
    (70.0, 0.5, 3.9),
    (70.0, 1e-6, 7.0),      # almost no gravity: arguments ~ 4e5
    (70.0, 2.0, 3.0),       # strong gravity
    (500.0, 0.05, 10.0),    # deep bed
    (2.0, 0.05, 0.5),       # thin layer
    (500.0, 1e-6, 10.0),
]


@pytest.mark.parametrize("h,g,delta", PLANAR_CASES)
def test_planar_bed_velocity_eq18_19_against_quadrature(h, g, delta):
    mat = PLANAR_PAPER
    lam = bed_decay_length(mat)
    S, T_E = 0.43, 2.7e-3
    yE = h - delta
    ys = np.unique(np.concatenate([yE - np.array([0.0, 0.3, 1.0, 3.0, 10.0, 30.0]), [min(1.0, yE)]]))
    ys = ys[ys > 0]
    with np.errstate(all="raise"):
        got = bed.planar_bed_velocity(ys, S, T_E, delta, h, g, lam, mat)
        uE = bed.planar_bed_velocity(yE, S, T_E, delta, h, g, lam, mat)           # Eq. (19)
        u0 = bed.planar_bed_velocity(0.0, S, T_E, delta, h, g, lam, mat)
    ref = np.array([bed_u_by_quadrature(y, kind="planar", h=h, delta=delta, lam=lam, mat=mat,
                                        S=S, T_E=T_E, g=g) for y in ys])
    # absolute floor: round-off of the difference of the two terms of (18), ~1e-16 of their size
    assert got == pytest.approx(ref, rel=1e-10, abs=1e-14 * abs(uE))
    assert float(uE) == pytest.approx(got[-1], rel=1e-15)
    assert abs(float(u0)) <= 1e-15 * abs(float(uE))
    assert np.all(np.diff(got) > 0)


def test_planar_bed_eq18_printed_form_where_it_does_not_overflow():
    # Eq. (18) as printed: C S T_E^1/2/(0.6 g) exp(a_E) [-Ei(-a(y)) + Ei(-a(0))], a = p/(1.2 g lambda)
    mat = PLANAR_PAPER
    lam = bed_decay_length(mat)
    h, g, delta, S, T_E = 70.0, 0.5, 3.9, 0.58, 2.7e-3
    C = 5 * math.sqrt(math.pi) * 1.9 / (4 * J_coefficient(0.9))
    def a(y):
        return (1 + 0.6 * g * (h - y)) / (1.2 * g * lam)
    aE = (1 + 0.6 * g * delta) / (1.2 * g * lam)
    y = np.array([20.0, 50.0, 60.0, h - delta])
    printed = C * S * math.sqrt(T_E) / (0.6 * g) * np.exp(aE) * (exp1(a(y)) - exp1(a(0.0)))
    assert bed.planar_bed_velocity(y, S, T_E, delta, h, g, lam, mat) == pytest.approx(printed, rel=1e-11)


def test_planar_scaled_profile_eq20():
    lam = bed_decay_length(PLANAR_PAPER)
    h, g, delta = 10.0, 0.24, 1e-9        # the Fig. 7 regime (V = 0.0015, g = 0.24, h = 4..10)
    y = np.linspace(0, h - delta, 11)
    with np.errstate(all="raise"):
        r = bed.planar_scaled_bed_profile(y, delta, h, g, lam)
    assert r[0] == pytest.approx(0.0, abs=1e-15) and r[-1] == pytest.approx(1.0, rel=1e-14)
    assert np.all(np.diff(r) > 0)
    ref = [bed_u_by_quadrature(yy, kind="planar", h=h, delta=delta, lam=lam, mat=PLANAR_PAPER,
                               S=1.0, T_E=1.0, g=g) for yy in y]
    assert r == pytest.approx(np.array(ref) / ref[-1], rel=1e-10, abs=1e-15)


def test_planar_bed_zero_gravity_is_the_limit():
    lam = bed_decay_length(PLANAR_PAPER)
    y = np.array([10.0, 50.0, 62.0])
    a = bed.planar_bed_shape(y, 7.0, 70.0, 0.0, lam)
    b = bed.planar_bed_shape(y, 7.0, 70.0, 1e-9, lam)
    assert a == pytest.approx(b, rel=1e-7)
    # g = 0: u' ~ e^{-(yE - y)/(2 lambda)}, shape = 2 lambda (e^{-(yE-y)/(2 lambda)} - e^{-yE/(2 lambda)})
    assert a == pytest.approx(2 * lam * (np.exp(-(63 - y) / (2 * lam)) - math.exp(-63 / (2 * lam))),
                              rel=1e-13)


ANNULAR_CASES = [(50.0, 7.56), (100.0, 8.8), (200.0, 9.8), (500.0, 10.0), (2.0, 0.5), (50.0, 1e-8)]


@pytest.mark.parametrize("h,delta", ANNULAR_CASES)
def test_annular_bed_velocity_eq28_29_against_quadrature(h, delta):
    mat = ANNULAR_PAPER
    lam = bed_decay_length(mat)
    S, T_E = 0.52, 3.1e-3
    yE = h - delta
    ys = np.unique(np.concatenate([yE - np.array([0.0, 0.3, 1.0, 3.0, 10.0, 30.0]), [min(1.0, yE)]]))
    ys = ys[ys > 0]
    with np.errstate(all="raise"):
        got = bed.annular_bed_velocity(ys, S, T_E, delta, h, lam, mat)
        uE = bed.annular_bed_velocity(yE, S, T_E, delta, h, lam, mat)
        u0 = bed.annular_bed_velocity(0.0, S, T_E, delta, h, lam, mat)
    ref = np.array([bed_u_by_quadrature(y, kind="annular", h=h, delta=delta, lam=lam, mat=mat,
                                        S=S, T_E=T_E) for y in ys])
    assert got == pytest.approx(ref, rel=1e-10, abs=1e-14 * abs(uE))
    assert abs(float(u0)) <= 1e-15 * abs(float(uE))
    assert np.all(np.diff(got) > 0)


def test_annular_shear_rate_eq27():
    # (27): u' = 5 pi^1/2 (1+e)/(4J) S h^2 T_E^1/2 exp(-(h - delta - y)/(2 lambda)) / (2h - y)^2
    mat = ANNULAR_PAPER
    lam = bed_decay_length(mat)
    h, delta, S, T_E = 50.0, 7.56, 0.52, 3.1e-3
    C = 5 * math.sqrt(math.pi) * 1.7 / (4 * J_coefficient(0.7))
    y = np.array([5.0, 30.0, 40.0, 42.0])
    step = 1e-4
    fd = (bed.annular_bed_velocity(y + step, S, T_E, delta, h, lam, mat)
          - bed.annular_bed_velocity(y - step, S, T_E, delta, h, lam, mat)) / (2 * step)
    eq27 = C * S * h * h * math.sqrt(T_E) * np.exp(-(h - delta - y) / (2 * lam)) / (2 * h - y) ** 2
    assert fd == pytest.approx(eq27, rel=1e-7)


def test_annular_bed_eq29_printed_form():
    # Eq. (29) as printed, evaluated where e^{(h+delta)/(2 lambda)} does not overflow
    mat = ANNULAR_PAPER
    lam = bed_decay_length(mat)
    h, delta, S, T_E = 50.0, 7.56, 0.52, 3.1e-3
    C = 5 * math.sqrt(math.pi) * 1.7 / (4 * J_coefficient(0.7))
    def Ei(x):
        return -exp1(-x)           # Ei(x) for x < 0
    E = math.exp((h + delta) / (2 * lam))
    bracket = (E * Ei(-(h + delta) / (2 * lam)) / (2 * lam) + 1 / (h + delta)
               - E * Ei(-h / lam) / (2 * lam) - math.exp(-(h - delta) / (2 * lam)) / (2 * h))
    printed = C * S * h * h * math.sqrt(T_E) * bracket
    got = bed.annular_bed_velocity(h - delta, S, T_E, delta, h, lam, mat)
    # the printed bracket loses ~6 digits to cancellation; granflow's form does not
    assert float(got) == pytest.approx(printed, rel=1e-8)


def test_scene_bed_shape_uses_the_scene():
    p = Planar(h=70, g=0.05)
    assert p.bed_shape(60.0, 7.0) == pytest.approx(
        bed.planar_bed_shape(60.0, 7.0, 70.0, 0.05, p.decay_length), rel=1e-15)
    a = Annular(h=50)
    assert a.bed_shape(40.0, 7.0) == pytest.approx(
        bed.annular_bed_shape(40.0, 7.0, 50.0, a.decay_length), rel=1e-15)


def test_bed_temperature_eq17_by_hand():
    # T = T_E exp(-(h - delta - y)/lambda): T_E = 3e-3, y_E = 60, lambda = 2, y = 56 -> 3e-3 e^-2
    assert bed.bed_temperature(56.0, 3e-3, 60.0, 2.0) == pytest.approx(3e-3 * math.exp(-2.0), rel=1e-15)
    assert bed.bed_temperature(60.0, 3e-3, 60.0, 2.0) == pytest.approx(3e-3, rel=1e-15)
    # satisfies (15): T'' = T/lambda^2
    y, hstep = 50.0, 1e-3
    def T(yy):
        return bed.bed_temperature(yy, 3e-3, 60.0, 2.0)
    assert (T(y + hstep) - 2 * T(y) + T(y - hstep)) / hstep ** 2 == pytest.approx(T(y) / 4.0, rel=1e-6)


def test_bed_velocity_prefactor_by_hand():
    # C = 5 pi^1/2 (1+e)/(4J); e = 0.9: 5 * 1.7724539 * 1.9 / (4 * 1.1596559) = 16.838312/4.6386235 = 3.6300
    J = 0.95 + math.pi * 3.61 * 1.7 / 91.96
    assert bed.bed_velocity_prefactor(PLANAR_PAPER) == pytest.approx(5 * math.sqrt(math.pi) * 1.9 / (4 * J),
                                                                     rel=1e-14)
    assert bed.bed_velocity_prefactor(PLANAR_PAPER) == pytest.approx(16.838312 / 4.6386235, rel=1e-7)


# -- scaled exponential integrals ----------------------------------------------------------------

def F_quad(x):
    """F(x) = e^x E1(x) = int_0^inf e^-s / (x + s) ds (no cancellation, no overflow)."""
    return quad(lambda s: math.exp(-s) / (x + s), 0, np.inf, epsabs=0, epsrel=2e-14, limit=200)[0]


def H_quad(x):
    """H(x) = 1 - x F(x) = int_0^inf e^-s s / (x + s) ds."""
    return quad(lambda s: math.exp(-s) * s / (x + s), 0, np.inf, epsabs=0, epsrel=2e-14, limit=200)[0]


X_GRID = [1e-3, 0.1, 0.5, 1.0, 1.99, 2.0, 2.01, 5.0, 9.99, 10.0, 10.01, 30.0, 100.0, 700.0,
          1e3, 1e5, 1e8]


@pytest.mark.parametrize("x", X_GRID)
def test_scaled_exp1_against_integral(x):
    with np.errstate(all="raise"):
        F = bed.scaled_exp1(x)
        H = bed.scaled_exp1_complement(x)
    assert F == pytest.approx(F_quad(x), rel=5e-13)
    assert H == pytest.approx(H_quad(x), rel=5e-12)


def test_scaled_exp1_against_scipy_where_it_does_not_overflow():
    x = np.concatenate([np.logspace(-8, 2.8, 60), [1.5, 2.5, 9.5, 10.5]])
    with np.errstate(all="raise"):
        F = bed.scaled_exp1(x)
    assert F == pytest.approx(np.exp(x) * exp1(x), rel=1e-12)
    small = x < 0.5     # where 1 - x e^x E1(x) loses at most a digit
    expected = 1 - x[small] * np.exp(x[small]) * exp1(x[small])
    assert bed.scaled_exp1_complement(x[small]) == pytest.approx(expected, rel=1e-13)


def test_scaled_exp1_against_asymptotics_up_to_1e8():
    # F(x) ~ (1/x)(1 - 1/x + 2/x^2 - 6/x^3 + 24/x^4), H(x) = 1 - xF ~ 1/x - 2/x^2 + 6/x^3 - 24/x^4
    x = np.logspace(3, 8, 21)
    with np.errstate(all="raise"):
        F = bed.scaled_exp1(x)
        H = bed.scaled_exp1_complement(x)
    assert F == pytest.approx((1 - 1 / x + 2 / x ** 2 - 6 / x ** 3 + 24 / x ** 4) / x, rel=1e-13)
    assert H == pytest.approx(1 / x - 2 / x ** 2 + 6 / x ** 3 - 24 / x ** 4, rel=1e-12)


def test_scaled_exp1_shapes_and_continuity():
    assert isinstance(bed.scaled_exp1(3.0), float)
    assert bed.scaled_exp1(np.array([[1.0, 20.0]])).shape == (1, 2)
    for x0 in (2.0, 10.0):   # no jump where the method switches
        lo, hi = x0 * (1 - 1e-12), x0 * (1 + 1e-12)
        assert bed.scaled_exp1(lo) == pytest.approx(bed.scaled_exp1(hi), rel=1e-12)
        assert bed.scaled_exp1_complement(lo) == pytest.approx(bed.scaled_exp1_complement(hi), rel=1e-11)
    assert bed.scaled_exp1_complement(1e-300) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("mat", [PLANAR_PAPER, ANNULAR_PAPER,
                                 Material(e=0.5, eps=0.3), Material(e=0.99, eps=0.95)])
def test_bed_functions_fp_clean_over_the_extreme_box(mat):
    lam = bed_decay_length(mat)
    with np.errstate(all="raise"):
        for h in (2.0, 70.0, 500.0):
            y = np.linspace(0, h - 0.5, 50)
            for g in (1e-6, 0.05, 2.0):
                u = bed.planar_bed_shape(y, 0.5, h, g, lam)
                assert np.all(np.isfinite(u)) and np.all(np.diff(u) > 0)
            u = bed.annular_bed_shape(y, 0.5, h, lam)
            assert np.all(np.isfinite(u)) and np.all(np.diff(u) > 0)
