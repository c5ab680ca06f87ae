"""Scenes: stated distributions, defaults, bad input and the SI constructor."""

import math

import numpy as np
import pytest

from granflow import ANNULAR_PAPER, PLANAR_PAPER, Annular, Material, ModelOptions, Planar

pytestmark = pytest.mark.usefixtures("fp_raise")   # NumPy floating-point errors raise


def test_defaults_are_the_papers():
    p = Planar()
    assert (p.h, p.V, p.g) == (70.0, 2.0, 0.05)
    assert p.material == PLANAR_PAPER
    a = Annular()
    assert (a.h, a.V) == (50.0, 2.5)
    assert a.material == ANNULAR_PAPER
    assert p.options == ModelOptions() and a.options == ModelOptions()


def test_annular_scene_has_no_gravity():
    a = Annular()
    assert not hasattr(a, "g")
    assert not a.has_gravity
    assert "g" not in a.describe()
    with pytest.raises(TypeError):
        Annular(g=0.05)


def test_planar_pressure_eq1_by_hand():
    p = Planar(h=70, g=0.05)
    # p = 1 + 0.6 g (h - y): y = 0 -> 1 + 0.6*0.05*70 = 3.1; y = 20 -> 1 + 0.03*50 = 2.5; y = h -> 1.
    assert p.pressure(np.array([0.0, 20.0, 70.0])) == pytest.approx([3.1, 2.5, 1.0], rel=1e-15)
    assert p.pressure_gradient(np.array([3.0, 60.0])) == pytest.approx([-0.03, -0.03], rel=1e-15)
    assert p.stress_shape(np.array([0.0, 35.0, 70.0])) == pytest.approx([1, 1, 1])
    assert p.radius(np.array([0.0, 70.0])) == pytest.approx([1, 1])


def test_annular_distributions_eq21_by_hand():
    a = Annular(h=50)
    y = np.array([0.0, 25.0, 50.0])
    assert a.pressure(y) == pytest.approx([1, 1, 1])
    assert a.pressure_gradient(y) == pytest.approx([0, 0, 0])
    # r = 2h - y: 100, 75, 50; s/S = (h/r)^2: 0.25, (50/75)^2 = 4/9, 1.
    assert a.radius(y) == pytest.approx([100, 75, 50])
    assert a.stress_shape(y) == pytest.approx([0.25, 4 / 9, 1.0], rel=1e-15)


def test_switch_temperature_gives_nu_E():
    # T at which nu = nu_E: T = p / (2(1+e) 2 nu_E^2/(nu_c - nu_E)).
    # Planar set, y = h: 1 / (3.8 * 2 * 0.3364 / 0.007) = 1/365.2342857 = 2.737970e-3.
    p = Planar()
    assert p.switch_temperature(70.0) == pytest.approx(0.007 / (3.8 * 2 * 0.58 ** 2), rel=1e-12)
    assert p.switch_temperature(70.0) == pytest.approx(2.737970e-3, rel=1e-6)
    # at y = 0 the pressure is 3.1, so T scales by 3.1.
    assert p.switch_temperature(0.0) == pytest.approx(3.1 * 0.007 / (3.8 * 2 * 0.58 ** 2), rel=1e-12)


def test_decay_length_and_bed_L_by_hand():
    # Eq. (16), planar set: 1 + 26*0.3/15 * (0.097/0.053) = 1 + 0.52 * 1.830188679 = 1.951698113
    p = Planar()
    assert p.bed_L == pytest.approx(1 + 0.52 * 0.097 / 0.053, rel=1e-14)
    assert p.bed_L == pytest.approx(1.951698113, rel=1e-9)
    # Eq. (15): lambda^2 = L M / (3 (1 - eps)); M(0.9) = 0.95 + 9 pi 3.61 * 0.8 / (128 - 5.6)
    M = 0.95 + 9 * math.pi * 3.61 * 0.8 / 122.4
    assert p.decay_length == pytest.approx(math.sqrt(1.951698113 * M / 0.9), rel=1e-9)


BAD_SCENE = [
    (Planar, "h", 0.0), (Planar, "h", -5.0), (Planar, "h", 0.5), (Planar, "h", float("inf")),
    (Planar, "h", float("nan")), (Planar, "h", "seventy"), (Planar, "h", None),
    (Planar, "V", 0.0), (Planar, "V", -1.0), (Planar, "V", float("nan")), (Planar, "V", float("inf")),
    (Planar, "V", "fast"),
    (Planar, "g", -0.01), (Planar, "g", float("nan")), (Planar, "g", float("inf")), (Planar, "g", "x"),
    (Annular, "h", 0.0), (Annular, "h", -1.0), (Annular, "h", float("nan")), (Annular, "h", "x"),
    (Annular, "V", 0.0), (Annular, "V", -2.5), (Annular, "V", float("inf")), (Annular, "V", None),
]


@pytest.mark.parametrize("cls,name,value", BAD_SCENE)
def test_scene_rejects_bad_input(cls, name, value):
    with pytest.raises(ValueError) as err:
        cls(**{name: value})
    assert str(err.value).startswith(name + " ")


@pytest.mark.parametrize("cls", [Planar, Annular])
def test_scene_rejects_wrong_types(cls):
    with pytest.raises(ValueError, match="material"):
        cls(material="glass")
    with pytest.raises(ValueError, match="options"):
        cls(options={"bed_flux": "paper"})


def test_planar_accepts_zero_gravity_and_extreme_box():
    for kw in (dict(g=0.0), dict(g=1e-6), dict(g=2.0), dict(h=2.0), dict(h=500.0), dict(V=1e-4),
               dict(V=30.0)):
        s = Planar(**kw)
        for k, v in kw.items():
            assert getattr(s, k) == v


def test_replace_and_with_V_validate():
    p = Planar()
    q = p.with_V(1.5)
    assert q.V == 1.5 and q.h == p.h and q.g == p.g and q.material is p.material
    assert p.V == 2.0
    with pytest.raises(ValueError, match="^V "):
        p.with_V(-1.0)
    with pytest.raises(ValueError, match="^g "):
        p.replace(g=-1.0)


def test_planar_from_si_by_hand():
    # d = 1 mm, rho_p = 2500 kg/m^3, P = 1000 Pa, V = 1 m/s, h = 7 cm, g = 9.81 m/s^2.
    s = Planar.from_si(d=1e-3, rho_p=2500.0, P=1000.0, V=1.0, h=0.07, g=9.81)
    assert s.h == pytest.approx(70.0, rel=1e-12)                 # h/d
    assert s.V == pytest.approx(1.0 * math.sqrt(2.5), rel=1e-12)  # V (rho_p/P)^1/2 = 1.5811388
    assert s.V == pytest.approx(1.5811388, rel=1e-7)
    assert s.g == pytest.approx(9.81 * 2500 * 1e-3 / 1000, rel=1e-12)  # g rho_p d / P = 0.024525
    assert s.g == pytest.approx(0.024525, rel=1e-12)
    assert s.units.velocity == pytest.approx(math.sqrt(1000 / 2500), rel=1e-14)
    assert s.units.time == pytest.approx(1e-3 / math.sqrt(0.4), rel=1e-14)
    assert s.units.acceleration == pytest.approx(1000 / 2.5, rel=1e-14)
    assert s.units.energy_flux == pytest.approx(math.sqrt(1e9 / 2500), rel=1e-14)
    # the scales survive a change of V
    assert s.with_V(2.0).units == s.units


def test_annular_from_si_by_hand():
    # d = 2 mm, rho_p = 1000, P = 250 Pa: velocity scale (250/1000)^1/2 = 0.5 m/s.
    s = Annular.from_si(d=2e-3, rho_p=1000.0, P=250.0, V=1.25, h=0.1)
    assert s.h == pytest.approx(50.0, rel=1e-12)
    assert s.V == pytest.approx(2.5, rel=1e-12)
    assert not hasattr(s, "g")


@pytest.mark.parametrize("name,value", [("d", 0.0), ("rho_p", -1.0), ("P", float("nan")),
                                        ("d", "x"), ("P", 0.0)])
def test_from_si_rejects_bad_scales(name, value):
    kw = dict(d=1e-3, rho_p=2500.0, P=1000.0, V=1.0, h=0.07)
    kw[name] = value
    with pytest.raises(ValueError) as err:
        Planar.from_si(**kw)
    assert str(err.value).startswith(name + " ")
    with pytest.raises(ValueError):
        Annular.from_si(**kw)


def test_from_si_rejects_dimensionless_results_out_of_range():
    # h = 0.5 mm with d = 1 mm is half a grain: h/d = 0.5 < 1.
    with pytest.raises(ValueError, match="^h "):
        Planar.from_si(d=1e-3, rho_p=2500.0, P=1000.0, V=1.0, h=5e-4)
    with pytest.raises(ValueError, match="^V "):
        Planar.from_si(d=1e-3, rho_p=2500.0, P=1000.0, V=-1.0, h=0.07)


def test_describe_is_plain():
    d = Planar(V=1.0).describe()
    assert d["scene"] == "planar" and d["V"] == 1.0 and d["g"] == 0.05 and d["e"] == 0.9
    assert Annular().describe()["scene"] == "annular"
    m = Material(e=0.8)
    assert Planar(material=m).describe()["e"] == 0.8


@pytest.mark.parametrize("name", ["h", "V", "g"])
def test_booleans_are_not_numbers(name):
    with pytest.raises(ValueError, match=f"^{name} must be a number, got True"):
        Planar(**{name: True})
