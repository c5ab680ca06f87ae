"""The radial distribution functions g0 and eps from friction: formulas, inversion, validation.

References are computed here independently of granflow, in 50-digit decimal
arithmetic from the formulas as their sources write them; the derivatives are
checked against central differences of those formulas (not against derivative
formulas typed a second time).
"""

from decimal import Decimal, getcontext

import numpy as np
import pytest

import granflow
from granflow.physics import Material, closures, radial_distribution
from granflow.physics.coefficients import effective_restitution
from granflow.physics.radial import G0_MODELS

getcontext().prec = 50
NU_C = Decimal("0.587")
NU_F = Decimal("0.49")
POINTS = (0.3, 0.45, 0.5, 0.55, 0.58)
NAMES = ("paper", "carnahan-starling", "torquato", "chialvo-sundaresan")
MATS = {n: Material(g0=n) for n in NAMES}


def _cs(nu: Decimal) -> Decimal:
    return (2 - nu) / (2 * (1 - nu) ** 3)


def g0_ref(name: str, nu: Decimal, gap: Decimal | None = None) -> Decimal:
    """g0 as each source writes it (Torquato's with the material's nu_c); gap = nu_c - nu."""
    d = NU_C - nu if gap is None else gap
    if name == "paper":
        return 2 / d
    if name == "carnahan-starling":
        return _cs(nu)
    if name == "torquato":
        return _cs(nu) if nu < NU_F else _cs(NU_F) * (NU_C - NU_F) / d
    return _cs(nu) + Decimal("0.58") * nu ** 2 / d ** Decimal("1.5")


def derivative_ref(f, nu: Decimal) -> Decimal:
    """Central difference in 50 digits: error ~ h^2 = 1e-40 relative."""
    h = Decimal("1e-20")
    return (f(nu + h) - f(nu - h)) / (2 * h)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("nu", POINTS)
def test_g0_and_its_derivatives_against_the_sources(name, nu):
    m, x = MATS[name], Decimal(nu)

    def n2g(v):
        return v * v * g0_ref(name, v)

    cases = [(radial_distribution(nu, m), g0_ref(name, x)),
             (closures.radial_distribution_derivative(nu, m),
              derivative_ref(lambda v: g0_ref(name, v), x)),
             (closures.nu2g0(nu, m), n2g(x)),
             (closures.d_nu2g0_dnu(nu, m), derivative_ref(n2g, x))]
    for got, want in cases:
        assert float(got) == pytest.approx(float(want), rel=1e-12)


def test_torquato_is_continuous_at_freezing_and_the_paper_g0_is_untouched():
    m = MATS["torquato"]
    below, above = radial_distribution(np.nextafter(0.49, 0), m), radial_distribution(0.49, m)
    assert below == pytest.approx(above, rel=1e-14)
    # the default: bitwise the former closed form
    nu = np.linspace(0.2, 0.586, 50)
    assert np.array_equal(closures.nu2g0(nu, Material()), 2.0 * nu ** 2 / (0.587 - nu))


@pytest.mark.parametrize("name", NAMES)
def test_nu2g0_increases_on_the_whole_range(name):
    """nu^2 g0 strictly increasing on (0, nu_c): the normal balance (2) has one root."""
    m = MATS[name]
    gap = np.concatenate([0.587 - np.linspace(1e-6, 0.58, 20000), np.geomspace(6.9e-3, 1e-12, 300)])
    nu = 0.587 - gap
    assert np.all(closures.d_nu2g0_dnu(nu, m, dnu=gap) > 0)
    assert np.all(np.diff(closures.nu2g0(nu, m, dnu=gap)) > 0)


@pytest.mark.parametrize("name", ["paper", "torquato", "chialvo-sundaresan"])
def test_inversion_keeps_nu_c_minus_nu_to_full_relative_accuracy(name):
    """p/T from an exact state nu = nu_c - dnu, dnu from 0.5 down to 1e-300, and back."""
    m = MATS[name]
    e = Decimal(m.e)
    for dnu in [0.5, 0.3, 0.097, 0.05, 1e-3, 1e-8, 1e-15, 1e-40, 1e-120, 1e-300]:
        d = Decimal(dnu)
        X = (NU_C - d) ** 2 * g0_ref(name, NU_C - d, d)     # nu^2 g0 of the exact state
        log_T = float(-(2 * (1 + e) * X).ln())               # p = 1: T = 1/(2(1+e)X)
        nu, gap, log_gap = closures.nu_from_log_temperature(1.0, log_T, m)
        assert float(log_gap) == pytest.approx(float(d.ln()), rel=1e-13, abs=1e-13)
        if dnu > 1e-300:
            assert gap == pytest.approx(dnu, rel=1e-13)
        assert nu == pytest.approx(float(NU_C - d), rel=1e-15)
        if dnu >= 1e-15:      # T itself representable: the other entry point agrees
            nu2, gap2 = closures.nu_from_pressure(1.0, np.exp(log_T), m)
            assert gap2 == pytest.approx(dnu, rel=1e-13) and nu2 == pytest.approx(nu, rel=1e-15)


def test_carnahan_starling_follows_g0_below_nu_c_and_jams_at_nu_c():
    m = MATS["carnahan-starling"]
    e = Decimal(m.e)
    nus = np.array([1e-6, 0.01, 0.2, 0.45, 0.55, 0.58, 0.5869])
    T = np.array([float(1 / (2 * (1 + e) * Decimal(v) ** 2 * _cs(Decimal(v)))) for v in nus])
    nu, gap = closures.nu_from_pressure(1.0, T, m)
    assert nu == pytest.approx(nus, rel=1e-14)
    # colder than T_c = p/(2(1+e) nu_c^2 CS(nu_c)): jammed, nu = nu_c exactly
    T_c = float(1 / (2 * (1 + e) * NU_C ** 2 * _cs(NU_C)))
    nu, gap, log_gap = closures.nu_from_log_temperature(1.0, np.log([0.99 * T_c, 1e-30, 1e-300]), m)
    assert np.all(nu == 0.587) and np.all(gap == 0) and np.all(log_gap == -np.inf)
    # the interface is above the jamming point: T_c / T_E = X_E / X_c = 0.933 at the paper's values
    assert G0_MODELS["carnahan-starling"].jamming_ratio(0.587, 0.58) == pytest.approx(
        float(Decimal("0.58") ** 2 * _cs(Decimal("0.58")) / (NU_C ** 2 * _cs(NU_C))), rel=1e-14)


@pytest.mark.parametrize("name", NAMES[1:])
def test_inversion_on_arrays_extremes_and_scalars(name):
    m = MATS[name]
    T = np.geomspace(1e-300, 1e6, 400)
    with np.errstate(all="raise"):
        nu, gap = closures.nu_from_pressure(1.0, T, m)
    assert np.all(np.isfinite(nu)) and np.all((nu > 0) & (nu <= 0.587)) and np.all(np.diff(nu) <= 0)
    assert np.all(np.diff(gap) >= 0) and np.all(np.diff(gap[gap > 1e-290]) > 0)
    back = closures.pressure(nu, T, m, dnu=gap)
    free = nu < 0.587          # not jammed (Carnahan-Starling only)
    assert back[free] == pytest.approx(np.ones(free.sum()), rel=1e-12)
    n0, g0 = closures.nu_from_pressure(1.0, 0.01, m)
    assert np.ndim(n0) == 0 and n0 == pytest.approx(closures.nu_from_pressure(1.0, [0.01], m)[0][0])
    assert closures.nu_from_pressure(1.0, 0.0, m)[0] == 0.587


@pytest.mark.parametrize("mu", [0.0, 0.1, 0.25, 0.5, 1.0, 2.0])
def test_eps_from_friction_against_the_formula(mu):
    """Chialvo & Sundaresan (2013): eps = e - (3/2) mu exp(-3 mu)."""
    want = Decimal("0.9") - Decimal("1.5") * Decimal(mu) * (-3 * Decimal(mu)).exp()
    assert effective_restitution(0.9, mu) == pytest.approx(float(want), rel=1e-12)
    m = Material.from_friction(e=0.9, mu=mu)
    assert m.eps == pytest.approx(float(want), rel=1e-12) and m.eps_rule == "chialvo-sundaresan"


def test_material_rules_and_their_errors():
    m = Material.from_friction(e=0.9, mu=0.5, g0="torquato")
    # eps follows e and mu under the rule; switching it off keeps the last value
    assert m.replace(e=0.7).eps == pytest.approx(0.7 - 0.75 * np.exp(-1.5), rel=1e-15)
    fixed = m.replace(eps_rule="given")
    assert fixed.eps == m.eps and fixed.mu is None and fixed.g0 == "torquato"
    assert Material().eps == 0.7 and Material() == granflow.PLANAR_PAPER
    with pytest.raises(ValueError, match="g0 = 'cs' is not allowed: choose one of 'paper'"):
        Material(g0="cs")
    with pytest.raises(ValueError, match="eps_rule = 'x' is not allowed"):
        Material(mu=0.5, eps_rule="x")
    with pytest.raises(ValueError, match=r"eps_rule = 'chialvo-sundaresan' needs the friction "
                                         r"coefficient mu, in \[0, inf\)"):
        Material(eps_rule="chialvo-sundaresan")
    with pytest.raises(ValueError, match="mu = 0.5 is used only by a rule for eps"):
        Material(mu=0.5)
    with pytest.raises(ValueError, match=r"mu = -0.1 is out of range: allowed \[0, inf\)"):
        Material.from_friction(e=0.9, mu=-0.1)
    with pytest.raises(ValueError, match="eps = 0.3 contradicts eps_rule"):
        Material(eps=0.3, mu=0.5, eps_rule="chialvo-sundaresan")
    with pytest.raises(ValueError, match=r"gives eps = e - \(3/2\) mu exp\(-3 mu\) = -0.0829"):
        Material.from_friction(e=0.1, mu=0.3)
    with pytest.raises(ValueError, match="from_friction derives eps"):
        Material.from_friction(e=0.9, mu=0.5, eps=0.7)
    with pytest.raises(TypeError, match="material must be a granflow Material"):
        radial_distribution(0.5, "paper")


def test_describe_and_the_command_line_name_the_sources():
    d = granflow.Annular(material=Material.from_friction(e=0.7, mu=0.5, g0="chialvo-sundaresan"))
    d = d.describe()
    assert d["g0"] == "chialvo-sundaresan" and d["mu"] == 0.5
    assert "Chialvo and S. Sundaresan (2013)" in d["g0_source"] and "Phys. Fluids 25, 070603" in d[
        "eps_source"]
    assert "section 2.1" in granflow.Planar().describe()["g0_source"]
    from granflow.cli.common import ArgumentParser, UsageError, add_scene_arguments, scene_from_args
    ap = ArgumentParser()
    add_scene_arguments(ap)
    sc = scene_from_args(ap.parse_args(["planar", "--g0", "carnahan-starling", "--mu", "0.5"]))
    assert sc.material.g0 == "carnahan-starling"
    assert sc.material.eps == pytest.approx(0.9 - 0.75 * np.exp(-1.5), rel=1e-15)
    for argv, match in ((["--mu", "0.5", "--eps", "0.7"], "--eps and --mu are exclusive"),
                        (["--eps-rule", "chialvo-sundaresan"], "needs --mu"),
                        (["--mu", "0.5", "--eps-rule", "given"], "--mu needs a rule")):
        with pytest.raises(UsageError, match=match):
            scene_from_args(ap.parse_args(["planar", *argv]))
