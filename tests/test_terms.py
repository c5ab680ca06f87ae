"""The terms of the finite-volume balances, assembled by NumPy and by FiPy: the same equations.

The NumPy residual (the Newton engine's) and FiPy's ``justResidualVector`` of
the FiPy equations of the same terms are computed independently: face
values, face gradients, cell sizes and the divergence are NumPy arithmetic
in one and FiPy's in the other. They must agree to round-off on states away
from steady state (so every term is non-zero), and a deliberate change to one
term's NumPy assembly must break the agreement.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fipy import CentralDifferenceConvectionTerm, DiffusionTerm, ImplicitSourceTerm

from granflow.physics import closures
from granflow.scenes import Annular, Planar
from granflow.solvers.transient import (
    BedSink,
    Dissipation,
    EnergyFlux,
    StressFlux,
    Term,
    TransientModel,
    WallSlip,
    default_mesh,
    solve_transient,
)
from granflow.solvers.transient.discrete import log_mean_exp
from granflow.solvers.transient.fipy_terms import FipyAssembly

AGREE = 1e-11        # per cell, relative to the magnitude of the cell's terms


def mismatch(model, x) -> dict:
    """Largest differences between the NumPy and the FiPy assembly at state x."""
    ev = model.evaluate(x, full=True)
    f = FipyAssembly(model)
    f.set_state(x)
    fv = f.evaluation()

    def rel(a, b, scale):
        return float(np.max(np.abs(np.asarray(a) - np.asarray(b)) / (scale + 1e-300)))

    faces = np.maximum(np.abs(ev.F), 1e-300)
    return dict(R_u=rel(fv.R_u, ev.R_u, ev.scale_u), R_E=rel(fv.R_E, ev.R_E, ev.scale_E),
                F=rel(fv.F, ev.F, faces), Q=rel(fv.Q, ev.Q, np.abs(ev.Q)),
                sources=rel(fv.fast_frac * (fv.P - fv.G) - fv.sink,
                            ev.fast_frac * (ev.P - ev.G) - ev.sink, ev.scale_E),
                S=abs(fv.S / ev.S - 1.0), T_h=abs(fv.T_h / ev.T_h - 1.0))


def _perturbed(model, x, seed=3, du=0.05, dphi=0.05):
    rng = np.random.default_rng(seed)
    x = np.array(x, dtype=float)
    x[: model.n] *= 1.0 + du * rng.standard_normal(model.n)
    x[model.n:] += dphi * rng.standard_normal(model.n)
    return x


def _model_and_state(scene, dx_fine, drive="velocity", bottom=None):
    """A model on the mesh of a solved state, and that state (a stress drive holds its S)."""
    res = solve_transient(scene, dx_fine=dx_fine, bottom=bottom)
    assert res.success, res.message
    mesh = default_mesh(scene, fine_depth=res.info["fine_depth"], dx_fine=dx_fine)
    model = TransientModel(scene, mesh, bottom=bottom, drive=drive,
                           S=res.S if drive == "stress" else None)
    return model, res.info["state"]


@pytest.fixture(scope="module")
def planar():
    return _model_and_state(Planar(h=15.0, V=1.5, g=0.1), 0.2)


@pytest.fixture(scope="module")
def annular():
    return _model_and_state(Annular(h=8.0, V=1.2), 0.25)


def _agrees(d):
    assert max(d.values()) <= AGREE, d


def test_both_assemblies_agree_on_a_planar_state(planar):
    model, x = planar
    y = _perturbed(model, x)
    assert model.evaluate(y).crossings             # the switch, its series face and fractions
    _agrees(mismatch(model, y))
    _agrees(mismatch(model, x))                     # and at the steady state
    _agrees(mismatch(model, model.rest_state()))   # and at rest: all bed, bed reaching the wall


def test_both_assemblies_agree_on_an_annular_state(annular):
    model, x = annular
    _agrees(mismatch(model, _perturbed(model, x, seed=5)))


def test_both_assemblies_agree_with_a_fast_pocket_in_the_bed(planar):
    """An up and a down crossing below the main interface: the series face from both sides."""
    model, x = planar
    y = _perturbed(model, x, seed=7, du=0.01, dphi=0.01)
    n = model.n
    k = n // 3
    y[n + k - 1: n + k + 2] = model.phisw_n[k - 1: k + 2] + 0.3      # three hot bed cells
    ev = model.evaluate(y)
    assert sum(not c.up for c in ev.crossings) >= 1 and sum(c.up for c in ev.crossings) >= 2
    _agrees(mismatch(model, y))


def test_the_fipy_assembly_refuses_a_fast_flow_at_the_fixed_wall(planar):
    """The whole gap fast: the NumPy assembly takes Richman's conditions at y = 0 (the
    fixed wall's slip and flux), which the FiPy terms do not carry: a clear refusal."""
    from granflow.solvers.transient.momentum_terms import FixedWallRefusal
    model, x = planar
    y = _perturbed(model, x, seed=11, du=0.01, dphi=0.01)
    y[model.n:] = np.maximum(y[model.n:], model.phisw_n[:-1] + 0.5)
    ev = model.evaluate(y)
    assert ev.fast_frac[0] == 1.0 and ev.bottom == 1.0
    with pytest.raises(FixedWallRefusal, match="engine='numpy'"):
        mismatch(model, y)


@pytest.mark.parametrize("kw", [dict(drive="stress"), dict(bottom="adiabatic")])
def test_both_assemblies_agree_under_other_wall_conditions(kw):
    model, x = _model_and_state(Planar(h=12.0, V=1.0, g=0.05), 0.25, **kw)
    _agrees(mismatch(model, _perturbed(model, x, seed=13)))


def test_both_assemblies_agree_with_a_body_force(planar):
    class Pushed(Planar):
        def body_force(self, y):
            return np.full_like(np.asarray(y, dtype=float), 3e-3)

    model0, x = planar
    sc = Pushed(h=15.0, V=1.5, g=0.1)
    model = TransientModel(sc, model0.mesh)
    assert [t.name for t in model.momentum][-1] == "body force"
    _agrees(mismatch(model, _perturbed(model, x, seed=17)))


def test_the_fipy_forms_are_fipy_terms(planar):
    model, _ = planar
    f = FipyAssembly(model)
    assert isinstance(StressFlux().fipy(f), DiffusionTerm)
    diffusion, convection, lagged, wall, wall_lagged = EnergyFlux().fipy(f)
    assert isinstance(diffusion, DiffusionTerm) and isinstance(convection, CentralDifferenceConvectionTerm)
    assert isinstance(wall, ImplicitSourceTerm) and wall.var is f.phi     # the fixed wall's Newton part
    source, implicit = Dissipation().fipy(f)
    assert isinstance(implicit, ImplicitSourceTerm) and implicit.var is f.phi
    assert [t.name for t in model.energy] == ["energy flux (5)", "wall energy flux (12)",
                                              "fixed wall temperature", "fixed wall flux (12)",
                                              "production s u'", "dissipation (6)", "bed sink (15)"]
    assert all(t.has_numpy for t in model.momentum + model.energy)


# ---------------------------------------------------------------- the check can fail
class ArithmeticFaceStress(StressFlux):
    """Face interpolation changed: the arithmetic mean of T instead of the log mean of T^1/2."""

    def numpy(self, a):
        m = a.m
        lo = np.concatenate(([a.phi_f[0]], a.phi[:-1]))
        T_eff = 0.5 * (np.exp(lo) + np.exp(a.phi))
        ulo = np.concatenate(([m.u_bottom], a.u[:-1]))
        a.F[:-1] = m.r_f2[:-1] * closures.viscosity(m.p_f[:-1], T_eff, m.mat) * (a.u - ulo) / m.d_lo


class ScaledFastConductivity(EnergyFlux):
    """A closure scaled: k of Eq. (5) times 5/4 on the fast faces."""

    def numpy(self, a):
        super().numpy(a)
        sw = a.switch
        fast = np.nonzero(sw.fastn[:-2] & sw.fastn[1:-1])[0] + 1
        a.Q[fast] *= 1.25


class NeighbourCellBedSink(BedSink):
    """A cell-size factor changed: the bed sink divided by the lower neighbour's size."""

    def numpy(self, a):
        m = a.m
        Tint = (m.half_lo * log_mean_exp(a.phi_f[:-1], a.phi)
                + m.half_hi * log_mean_exp(a.phi, a.phi_f[1:]))
        dx = np.concatenate(([m.dx[0]], m.dx[:-1]))
        a.sink = (1.0 - a.switch.fast_frac) * a.switch.kappa * Tint / (m.lam ** 2 * dx)
        a.add_source("energy", -a.sink)


class ScaledDissipation(Dissipation):
    """A closure scaled: Gamma of Eq. (6) times 13/12."""

    def numpy(self, a):
        before = a.src_E.copy()
        super().numpy(a)
        a.src_E += (a.src_E - before) / 12.0


class FirstOrderWallSlip(WallSlip):
    """The wall gradient of the Robin condition taken first-order, from the top cell alone."""

    def numpy(self, a):
        super().numpy(a)
        m, w = a.m, a.wall
        d = m.h - m.yc[-1]
        ell = float(m.top.slip_length(w.T_h, w.eta_h, m.p_wall))
        w.S = w.eta_h * (m.V - a.u[-1]) / (ell + d)
        a.F[-1] = m.r_f2[-1] * w.S


def _swap(model, changed):
    """Put a ``changed`` copy in place of the model's term of its parent class; returns an undo."""
    parent = changed.__mro__[1]
    for balance in ("momentum", "energy"):
        terms = getattr(model, balance)
        for t in terms:
            if type(t) is parent:
                new = object.__new__(changed)
                new.__dict__.update(t.__dict__)
                setattr(model, balance, tuple(new if u is t else u for u in terms))
                return lambda: setattr(model, balance, terms)
    raise AssertionError(f"no {parent.__name__} in the model")


@pytest.mark.parametrize("changed", [ArithmeticFaceStress, ScaledFastConductivity,
                                     NeighbourCellBedSink, ScaledDissipation, FirstOrderWallSlip])
def test_a_changed_numpy_assembly_breaks_the_agreement(planar, changed):
    model, x = planar
    y = _perturbed(model, x)
    undo = _swap(model, changed)
    try:
        d = mismatch(model, y)
    finally:
        undo()
    assert max(d["R_u"], d["R_E"]) > 1e3 * AGREE, d
    _agrees(mismatch(model, y))                          # restored


def test_a_term_without_numpy_assembly_is_refused_by_the_numpy_engine():
    class FipyOnly(Term):
        balance = "energy"
        name = "fipy-only sink"

        def fipy(self, f):
            return ImplicitSourceTerm(coeff=-1e-3, var=f.phi)

    assert not FipyOnly().has_numpy
    with pytest.raises(ValueError, match="fipy-only sink.*engine='fipy'"):
        solve_transient(Planar(h=10.0, V=0.1), terms=[FipyOnly()])
    with pytest.raises(ValueError, match="terms must be granflow Term"):
        TransientModel(Planar(h=10.0, V=0.1), terms=[object()])
    assert math.isfinite(TransientModel(Planar(h=10.0, V=0.1), terms=[FipyOnly()]).h)
    # the FiPy engine refuses a fast flow at the fixed wall before assembling a state: a
    # failed result with its reason, not the NumPy assembly's refusal of the added term
    res = solve_transient(Planar(h=3.0), engine="fipy", terms=[FipyOnly()])
    assert not res.success and "fixed wall" in res.message and res.info["engine"] == "fipy"
