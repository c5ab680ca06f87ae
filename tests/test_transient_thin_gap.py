"""Thin gaps without a bed in the finite-volume model: Richman's conditions at the fixed wall.

Where the fast flow reaches y = 0 the fixed bumpy wall takes the slip (11)
and the wall flux (12) with the sign of a lower wall (outward normal -1),
weighted by the fast fraction of the first cell's lower half; the BVP's
state without bed (regime="no-bed") is the independent reference.
"""

from __future__ import annotations

import numpy as np
import pytest

import granflow
from granflow.physics import boundary, closures
from granflow.scenes import Annular, Planar
from granflow.solvers.bvp.fast_layer import FastLayer
from granflow.solvers.diagnostics import check_invariants
from granflow.solvers.transient import TransientModel, solve_transient
from granflow.solvers.transient.mesh import default_mesh


@pytest.mark.parametrize("scene", [Planar(h=3.0, V=5.0), Annular(h=3.0, V=5.0)],
                         ids=["planar", "annular"])
def test_thin_gap_agrees_with_the_bvp_without_bed(scene):
    res = solve_transient(scene)
    ref = granflow.solve_bvp(scene, regime="no-bed")
    assert res.success and ref.success, (res.message, ref.message)
    assert res.info["regime"] == "no-bed" and res.info["bottom_weight"] == 1.0
    assert res.delta == scene.h and "outside the paper's model" not in res.message
    assert abs(res.S - ref.S) < 2e-3
    assert res.u[0] > 0.0                                      # the grains slip on the fixed wall
    assert check_invariants(res) == []


def test_the_bottom_conditions_carry_the_sign_of_a_lower_wall():
    """At a steady thin-gap state the bottom face carries u(0) = +u_B and Q(0) = +Q_B
    (normal -1), equal to the fast layer's bottom values at the same T(0) and stress."""
    scene = Annular(h=3.0, V=5.0)
    res = solve_transient(scene)
    model = TransientModel(scene, default_mesh(scene, fine_depth=res.info["fine_depth"],
                                               dx_fine=res.info["dx_fine"]))
    x = res.info["state"]
    ev = model.evaluate(x)
    assert ev.bottom == 1.0 and ev.u_B0 > 0
    assert ev.u0 == pytest.approx(ev.u_B0, rel=1e-12)          # V_w - n u_B with V_w = 0, n = -1
    u_0, Q_0, u_B = FastLayer(scene).bottom_values(np.log(ev.T0), ev.S)
    assert ev.u0 == pytest.approx(u_0, rel=2e-3)
    assert ev.Q[0] == pytest.approx(Q_0, rel=5e-3)
    # Q(0) = +Q_B(0), Eq. (12) written out independently of the wall objects
    mat = scene.material
    s0 = ev.S * scene.stress_shape(0.0)
    L0 = float(closures.correlation_length(closures.nu_from_pressure(1.0, ev.T0, mat)[0], ev.T0,
                                           s0 / float(closures.viscosity(1.0, ev.T0, mat)), mat))
    Q_B0 = float(boundary.wall_energy_flux(s0, ev.u_B0, ev.T0, L0, mat))
    assert ev.Q[0] == pytest.approx(Q_B0, rel=5e-3)
    # and the upper wall has the opposite sign: Q(h) = -Q_B(h)
    assert ev.Q[-1] == pytest.approx(-ev.Q_B, rel=1e-12)


def test_the_change_of_bottom_condition_is_continuous():
    """Lowering the interface through the first cell's lower half moves the residual
    continuously: the weight of Richman's conditions goes from 0 to 1, and ten times
    finer steps of the state give ten times smaller changes of the residual (no jump)."""
    scene = Planar(h=4.0, V=2.0)
    model = TransientModel(scene, 64)
    n = model.n
    u = np.linspace(0.05, 1.5, n)
    slope = 1.0 / model.lam

    def sweep(step):
        weights, res = [], []
        for shift in np.arange(-0.01, 0.03, step):
            phi = model.phisw_n[:-1] + shift + slope * (model.yc - model.yc[0])
            ev = model.evaluate(np.concatenate((u, phi)))
            weights.append(ev.bottom)
            res.append(ev.residual[[0, n]])
        return np.array(weights), np.abs(np.diff(np.array(res), axis=0)).max(axis=0)

    w1, jump1 = sweep(1e-3)
    w2, jump2 = sweep(1e-4)
    assert w1[0] == 0.0 and w1[-1] == 1.0 and np.count_nonzero((w1 > 0) & (w1 < 1)) > 5
    assert np.all(jump2 < 0.2 * jump1), (jump1, jump2)
