"""Material parameters and model options: the paper's sets and every bad input."""

import math

import pytest

import granflow
from granflow.physics.material import (
    ANNULAR_PAPER,
    B_RICHMAN_LIKELY,
    B_RICHMAN_PRINTED,
    PLANAR_PAPER,
    PSI_SINGULAR,
    Material,
    ModelOptions,
    check_range,
)

pytestmark = pytest.mark.usefixtures("fp_raise")   # NumPy floating-point errors raise


def test_paper_sets_are_those_of_sections_2_3_and_3_3():
    # Section 2.3: e = 0.9, eps = 0.7, nu_c = 0.587, nu_E = 0.58, psi = pi/6.
    assert (PLANAR_PAPER.e, PLANAR_PAPER.eps, PLANAR_PAPER.nu_c, PLANAR_PAPER.nu_E) == (0.9, 0.7, 0.587, 0.58)
    assert PLANAR_PAPER.psi == pytest.approx(math.pi / 6, rel=1e-15)
    # Section 3.3: e = 0.7, eps = 0.5, same nu_c, nu_E, psi.
    A = ANNULAR_PAPER
    assert (A.e, A.eps, A.nu_c, A.nu_E) == (0.7, 0.5, 0.587, 0.58)
    assert ANNULAR_PAPER.psi == pytest.approx(math.pi / 6, rel=1e-15)
    assert granflow.CITATION


def test_richman_constants():
    # Printed after Eq. (11): B = 12 pi / 2^1/2 = 37.699111843 / 1.414213562 = 26.6572976...
    assert B_RICHMAN_PRINTED == pytest.approx(26.657297629, rel=1e-9)
    # Likely intended: pi / (12 * 2^1/2) = 3.14159265 / 16.97056275 = 0.18512...
    assert B_RICHMAN_LIKELY == pytest.approx(0.1851201224, rel=1e-9)
    assert Material().B == B_RICHMAN_LIKELY


def test_singular_bumpiness_is_root_of_slip_denominator():
    # (2/3) csc^2 psi (1 - cos psi) - cos psi = 0  <=>  3c^2 + 3c - 2 = 0, c = cos psi.
    # c = (-3 + sqrt 33)/6 = (-3 + 5.744562647)/6 = 0.4574271078; acos -> 1.0956966 rad.
    assert PSI_SINGULAR == pytest.approx(1.0956966, abs=1e-7)
    c = math.cos(PSI_SINGULAR)
    assert (2 / 3) * (1 - c) / math.sin(PSI_SINGULAR) ** 2 - c == pytest.approx(0, abs=1e-14)


BAD_MATERIAL = [
    ("e", 0.0), ("e", 1.0), ("e", -0.2), ("e", 1.5),
    ("eps", 0.0), ("eps", 1.0), ("eps", 1.2),
    ("nu_c", 0.49), ("nu_c", 0.64), ("nu_c", 0.7),
    ("nu_E", 0.587),          # nu_E = nu_c
    ("nu_E", 0.6),            # nu_E > nu_c
    ("nu_E", 0.3),
    ("psi", 0.0), ("psi", -0.1), ("psi", math.pi / 2 + 1e-9), ("psi", 2.0),
    ("psi", 1.0957),          # at the singularity of Eq. (11)
    ("psi", PSI_SINGULAR + 0.005),
    ("B", 0.0), ("B", -1.0),
]


@pytest.mark.parametrize("name,value", BAD_MATERIAL)
def test_material_rejects_out_of_range(name, value):
    with pytest.raises(ValueError) as err:
        Material(**{name: value})
    msg = str(err.value)
    assert msg.startswith(name + " ")
    assert "allowed" in msg


@pytest.mark.parametrize("name", ["e", "eps", "nu_c", "nu_E", "psi", "B"])
@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf"), None, "abc", [0.5], object()])
def test_material_rejects_non_finite_and_non_numbers(name, value):
    with pytest.raises(ValueError) as err:
        Material(**{name: value})
    assert str(err.value).startswith(name + " ")


def test_material_message_names_value_and_range():
    with pytest.raises(ValueError) as err:
        Material(nu_E=0.6)
    msg = str(err.value)
    assert "0.6" in msg and "0.49" in msg and "0.587" in msg


def test_material_accepts_edges_of_valid_box():
    # The box of issue 6: e 0.5..0.99, eps 0.3..0.95, psi pi/12..pi/3 (and pi/2 itself).
    for kw in (dict(e=0.5), dict(e=0.99), dict(eps=0.3), dict(eps=0.95), dict(psi=math.pi / 12),
               dict(psi=math.pi / 3), dict(psi=math.pi / 2), dict(B=B_RICHMAN_PRINTED)):
        m = Material(**kw)
        for k, v in kw.items():
            assert getattr(m, k) == v


def test_material_replace_validates_again():
    m = PLANAR_PAPER.replace(e=0.8)
    assert m.e == 0.8 and m.eps == PLANAR_PAPER.eps
    with pytest.raises(ValueError, match="^eps "):
        PLANAR_PAPER.replace(eps=1.0)


def test_material_stores_floats():
    m = Material(e="0.5")
    assert isinstance(m.e, float)


@pytest.mark.parametrize("name", ["correlation_length", "interface_L", "bed_flux"])
def test_model_options_reject_unknown_choice(name):
    with pytest.raises(ValueError) as err:
        ModelOptions(**{name: "nonsense"})
    assert name in str(err.value) and "nonsense" in str(err.value)


def test_model_options_reject_unknown_option_name():
    with pytest.raises((TypeError, ValueError)):
        ModelOptions(no_such_option="printed")


def test_model_options_defaults_are_the_printed_equations():
    o = ModelOptions()
    assert (o.correlation_length, o.interface_L, o.bed_flux) == ("printed", "fast", "paper")
    ModelOptions(correlation_length="floor", interface_L="bed", bed_flux="continuous")


def test_check_range_ends():
    assert check_range("x", 1, 0, 1, high_open=False) == 1.0
    with pytest.raises(ValueError, match=r"^x = 1 is out of range: allowed \(0, 1\)"):
        check_range("x", 1, 0, 1)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        check_range("x", -1, 0, 1, low_open=False, high_open=False)
