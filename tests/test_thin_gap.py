"""Thin gaps: the fast flow reaches the fixed wall (the regime without bed, issue 12 item 5).

The state is checked against its own equations written out here ((3) solved
for u', (5) for T', (4) with (6) and (7)) and Richman's conditions (11)-(12)
evaluated by hand at both walls, with the sign of each wall's outward normal.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import granflow
from granflow import Annular, ModelOptions, Planar
from granflow.physics import closures as cl
from granflow.solvers.diagnostics import check_invariants, energy_budget

pytestmark = pytest.mark.usefixtures("fp_raise")

SQPI = math.sqrt(math.pi)


def _p_s(sc, y):
    if sc.kind == "planar":
        return 1 + 0.6 * sc.g * (sc.h - y), 1.0
    return 1.0, (sc.h / (2 * sc.h - y)) ** 2


def _rhs(sc, y, Y, S):
    z, u, Q = Y
    m = sc.material
    T = math.exp(z)
    p, shape = _p_s(sc, y)
    n2g = p / (2 * (1 + m.e) * T)                                       # (2)
    nu, _ = cl.nu_from_pressure(p, T, m)
    J = 0.5 * (1 + m.e) + math.pi * (1 + m.e) ** 2 * (3 * m.e - 1) / (
        96 - 24 * (1 - m.e) ** 2 - 20 * (1 - m.e ** 2))
    M = 0.5 * (1 + m.e) + 9 * math.pi * (1 + m.e) ** 2 * (2 * m.e - 1) / (128 - 56 * (1 - m.e))
    s = S * shape
    du = 5 * SQPI * s / (8 * J * n2g * math.sqrt(T))                     # (9)/(23)
    dT = -SQPI * Q / (4 * M * n2g * math.sqrt(T))                         # (5)
    L = math.sqrt(4 * J / (15 * (1 - m.eps ** 2))) * max(
        1 + 26 * (1 - m.eps) / 15 * (nu - 0.49) / (0.64 - nu), 0) ** 1.5 * du / math.sqrt(T)
    G = 12 * (1 - m.eps ** 2) * n2g * T ** 1.5 / (SQPI * L)               # (6)
    return [dT / T, du, s * du - G]                                       # (10)/(24)


def _richman(sc, y, s, T, p, L):
    """u_B of (11) and Q_B of (12) at a wall with the local stress, temperature and pressure."""
    m = sc.material
    c = granflow.physics.boundary.slip_coefficient(m)      # the factor of (11), checked elsewhere
    c_w = 2 ** 1.5 * (1 - math.cos(m.psi)) / math.sin(m.psi) ** 2 * (1 - m.eps) / SQPI
    u_B = c * s / p * math.sqrt(T)
    return u_B, s * u_B - c_w * p * math.sqrt(T) / L


@pytest.fixture(scope="module")
def thin():
    return {"planar": granflow.solve(Planar(h=5.0, V=3.0)), "annular": granflow.solve(Annular(h=3.0, V=5.0))}


@pytest.mark.parametrize("kind", ["planar", "annular"])
def test_state_without_bed_meets_richman_at_both_walls(thin, kind):
    r = thin[kind]
    sc, m = r.scene, r.scene.material
    assert r.success and r.info["regime"] == "no-bed" and r.delta == sc.h
    assert np.all(r.nu < m.nu_E) and check_invariants(r) == []
    # integrate the equations upward from the fixed wall's state: they reach the moving wall's
    z0, u0, Q0 = math.log(r.T[0]), r.u[0], r.Q[0]
    sol = solve_ivp(lambda y, Y: _rhs(sc, y, Y, r.S), (0.0, sc.h), [z0, u0, Q0], method="DOP853",
                    rtol=1e-11, atol=1e-14)
    assert sol.success
    z_h, u_h, Q_h = sol.y[:, -1]
    assert u_h == pytest.approx(r.u[-1], rel=1e-4) and Q_h == pytest.approx(r.Q[-1], rel=1e-3, abs=1e-6)
    for y, T, u, Q, n in ((0.0, r.T[0], r.u[0], r.Q[0], -1), (sc.h, r.T[-1], r.u[-1], r.Q[-1], 1)):
        p, shape = _p_s(sc, y)
        s = r.S * shape
        nu, _ = cl.nu_from_pressure(p, T, m)
        du = _rhs(sc, y, [math.log(T), u, Q], r.S)[1]
        L = float(cl.correlation_length(nu, T, du, m))
        u_B, Q_B = _richman(sc, y, s, T, p, L)
        V_w = 0.0 if n == -1 else sc.V
        assert u == pytest.approx(V_w - n * u_B, rel=1e-7)          # (11): u(0) = u_B, u(h) = V - u_B
        assert Q == pytest.approx(-n * Q_B, rel=1e-6, abs=1e-8)     # (12): Q(0) = +Q_B, Q(h) = -Q_B
    b = energy_budget(r)
    assert abs(b["fast_imbalance"]) < 1e-4 and b["flux_into_bed"] == 0.0


def test_regime_rule_at_h5_planar():
    """Below V_fill the state with a bed; above, the one without; both exist in the overlap."""
    opts = granflow.solvers.BVPOptions()
    from granflow.solvers.bvp.solve import _fill_velocity
    V_fill = _fill_velocity(Planar(h=5.0), opts)
    assert 0.5 < V_fill < 2.0
    below = granflow.solve(Planar(h=5.0, V=0.98 * V_fill))
    above = granflow.solve(Planar(h=5.0, V=1.02 * V_fill))
    assert below.info["regime"] == "bed" and below.delta > 0.95 * 5.0
    assert above.info["regime"] == "no-bed" and above.info["V_fill"] == pytest.approx(V_fill)
    # asked for, the state without bed exists below V_fill too (nu < nu_E everywhere)
    other = granflow.solve(Planar(h=5.0, V=0.98 * V_fill), regime="no-bed")
    assert other.success and other.info["regime"] == "no-bed" and np.all(other.nu < 0.58)
    assert check_invariants(other) == [] and check_invariants(below) == []
    # S is not continuous across the change of regime: the jump is measured, not zero
    assert abs(other.S / below.S - 1) > 0.01
    with pytest.raises(ValueError, match="^regime "):
        granflow.solve(Planar(h=5.0), regime="none")


@pytest.mark.parametrize("kind", ["planar", "annular"])
@pytest.mark.parametrize("h", [2.0, 3.5, 6.0, 10.0])
def test_thin_gaps_converge_up_to_V_10(kind, h):
    cls = Planar if kind == "planar" else Annular
    prev = None
    for V in (0.3, 1.0, 3.0, 10.0):
        sc = cls(h=h, V=V)
        r = granflow.solve(sc)
        assert r.success, (h, V, r.message)
        assert check_invariants(r) == [], (h, V)
        assert r.info["regime"] in ("no-fast-flow", "bed", "no-bed")
        if prev is not None and prev.info["regime"] == "no-bed":
            assert r.info["regime"] == "no-bed"     # a filled gap stays filled as V grows
        prev = r


def test_centrifugal_thin_gap_keeps_p_0_at_1():
    sc = Annular(h=3.0, V=5.0, options=ModelOptions(pressure="centrifugal"))
    r = granflow.solve(sc)
    assert r.success and r.info["regime"] == "no-bed"
    assert r.p[0] == pytest.approx(1.0, abs=1e-10) and r.p[-1] < 1.0
    assert check_invariants(r) == []


def test_fixed_wall_values_by_the_outward_normal():
    """FastLayer.bottom_values: u(0) = +u_B and Q(0) = +Q_B at the wall below (n = -1)."""
    from granflow.solvers.bvp.fast_layer import FastLayer
    sc = Planar(h=5.0, V=3.0)
    fl = FastLayer(sc)
    z, S = math.log(0.02), 0.4
    u0, Q0, u_B = fl.bottom_values(z, S)
    p0 = 1 + 0.6 * 0.05 * 5.0
    st = fl.state(0.0, z, S, p0)
    u_B_hand, Q_B_hand = _richman(sc, 0.0, S, 0.02, p0, float(st["L"]))
    assert u_B == pytest.approx(u_B_hand, rel=1e-13) and u0 == pytest.approx(u_B_hand, rel=1e-13)
    assert Q0 == pytest.approx(Q_B_hand, rel=1e-12)
    uh, Qh, u_Bh = fl.wall_values(z, S)
    assert uh == pytest.approx(3.0 - u_Bh, rel=1e-13) and Qh < Q0
