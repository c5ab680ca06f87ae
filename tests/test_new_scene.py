"""A scene written here alone runs through both methods: adding a scene changes no solver.

``GravityFreeShear`` is planar shear without gravity above a fixed bumpy wall:
uniform pressure and stress, and an analytic bed integrated here by hand
(not taken from granflow's planar bed).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import pytest

import granflow
from granflow.physics.material import PLANAR_PAPER
from granflow.scenes.base import Scene
from granflow.scenes.boundaries import ErodibleBed, FixedBumpyWall, MovingBumpyWall
from granflow.solvers.diagnostics import check_invariants
from granflow.solvers.transient import TransientModel, default_mesh


class GravityFreeShear(Scene):
    """Planar shear without gravity: p = 1, s = S, a fixed bumpy wall below the bed."""

    kind = "gravity-free shear"
    summary = "planar shear without gravity"

    def __init__(self, h: float = 20.0, V: float = 1.0, material=PLANAR_PAPER, options=None,
                 thermal: str = "bed"):
        self.thermal = thermal
        super().__init__(h, V, material, options)

    def _args(self) -> dict:
        return dict(h=self.h, V=self.V, material=self.material, options=self.options,
                    thermal=self.thermal)

    def pressure(self, y):
        return np.ones_like(self._as_array(y))

    def pressure_gradient(self, y):
        return np.zeros_like(self._as_array(y))

    def radius(self, y):
        return np.ones_like(self._as_array(y))

    def bed_shape(self, y, delta):
        # (14) with p = 1 and s = S: u' = C S T^1/2, T = T_E exp(-(y_E - y)/lambda) by (17);
        # integrated from u(0) = 0: u / (C S T_E^1/2) = 2 lambda [e^{-(y_E-y)/2lambda} - e^{-y_E/2lambda}]
        lam = self.decay_length
        yE = self.h - delta
        y = self._as_array(y)
        return 2.0 * lam * (np.exp(-(yE - y) / (2.0 * lam)) - np.exp(-yE / (2.0 * lam)))

    # its boundaries, stated explicitly
    @cached_property
    def top(self):
        return MovingBumpyWall(self.h, self.V, self.material, self.options)

    @cached_property
    def bottom(self):
        return FixedBumpyWall(self.material, self.options, thermal=self.thermal)

    @cached_property
    def interface(self):
        return ErodibleBed(self.material, self.options)


class PushedShear(GravityFreeShear):
    """The same gap with a uniform body force f0 along the flow."""

    f0 = 2e-3

    def body_force(self, y):
        return np.full_like(self._as_array(y), self.f0)


@pytest.fixture(scope="module")
def both():
    sc = GravityFreeShear()
    return granflow.solve(sc, method="bvp"), granflow.solve(sc, method="transient")


def test_both_methods_agree_like_the_paper_scenes(both):
    ref, res = both
    assert ref.success and res.success, (ref.message, res.message)
    assert 0.0 < ref.delta < ref.scene.h
    # the criteria of the paper scenes (tests/test_transient.py)
    assert abs(res.delta - ref.delta) <= max(1e-3 * ref.delta, 0.01)
    assert abs(res.S / ref.S - 1.0) <= 1e-3
    V = ref.scene.V
    u_ref = np.interp(res.y, ref.y, ref.u)
    fast = res.y >= res.scene.h - ref.delta
    assert np.max(np.abs(res.u[fast] - u_ref[fast])) / V <= 1e-3
    bed = ~fast & (u_ref > 1e-6 * V)
    assert np.max(np.abs(res.u[bed] / u_ref[bed] - 1.0)) <= 1e-2
    for r in both:
        assert check_invariants(r) == [], r.method


def test_the_bvp_matches_the_planar_scene_at_zero_gravity(both):
    """Independent bed formula, same physics: the planar scene at g = 0 gives the same state."""
    ref, _ = both
    planar = granflow.solve(granflow.Planar(h=20.0, V=1.0, g=0.0), method="bvp")
    assert ref.delta == pytest.approx(planar.delta, rel=1e-9)
    assert ref.S == pytest.approx(planar.S, rel=1e-9)
    assert ref.u_slip == pytest.approx(planar.u_slip, rel=1e-9)


def test_the_scene_is_a_full_scene():
    sc = GravityFreeShear(V=0.5)
    assert sc.with_V(0.7).V == 0.7 and sc.with_V(0.7).thermal == "bed"
    d = sc.describe()
    assert d["scene"] == "gravity-free shear" and d["e"] == PLANAR_PAPER.e and d["bed_flux"] == "paper"
    assert sc.stress_shape(np.array([0.0, 10.0, 20.0])) == pytest.approx([1.0, 1.0, 1.0])
    assert not sc.has_body_force and PushedShear().has_body_force
    # a stress-driven wall: the V reached is an outcome, and the state is the velocity-driven one
    ref = granflow.solve(GravityFreeShear(), method="bvp")
    by_S = granflow.solve_bvp(GravityFreeShear(), S=ref.S)
    assert by_S.success and by_S.scene.V == pytest.approx(1.0, rel=1e-6)


def test_the_fixed_wall_states_its_thermal_condition():
    """The transient solver takes the bottom condition from the scene's fixed wall."""
    stated = granflow.solve(GravityFreeShear(h=10.0, thermal="adiabatic"), method="transient",
                            dx_fine=0.2)
    asked = granflow.solve(GravityFreeShear(h=10.0), method="transient", dx_fine=0.2,
                           bottom="adiabatic")
    assert stated.success and asked.success
    assert stated.info["bottom"] == asked.info["bottom"] == "adiabatic"
    np.testing.assert_array_equal(stated.T, asked.T)
    assert stated.T[1] == pytest.approx(stated.T[0], rel=1e-9)        # no flux at y = 0


def test_body_force_enters_the_finite_volume_momentum_balance():
    sc = PushedShear()
    with pytest.raises(ValueError, match="body force"):
        granflow.solve(sc, method="bvp")
    res = granflow.solve(sc, method="transient")
    assert res.success, res.message
    m = TransientModel(sc, default_mesh(sc, fine_depth=res.info["fine_depth"]))
    ev = m.evaluate(res.info["state"])
    # steady r^-2 (r^2 s)' + f = 0 with r = 1: s(h) - s(0) = -f0 h
    assert ev.F[-1] - ev.F[0] == pytest.approx(-sc.f0 * sc.h, rel=1e-6)
    plain = granflow.solve(GravityFreeShear(), method="transient")
    assert res.S != pytest.approx(plain.S, rel=1e-3)
