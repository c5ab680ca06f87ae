"""The terms of the finite-volume balances, assembled by NumPy and by FiPy: the same equations.

The NumPy residual (the Newton engine's) and the residual of the FiPy
equations of the same terms are computed independently: face values, face
gradients, cell sizes and the divergence are NumPy arithmetic in one and the
FiPy terms' in the other (their face fluxes and sources, checked against
FiPy's own ``justResidualVector``). They must agree to round-off on states
away from steady state (so every term is non-zero), for every term of every
model variant and of a thin gap, and a deliberate change to one term's NumPy
assembly must break the agreement. The FiPy equations' derivatives (the
Newton part of the FiPy engine's coupled sweeps) must be the NumPy
residual's, as its finite-difference Jacobian gives them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fipy import CentralDifferenceConvectionTerm, DiffusionTerm, ImplicitSourceTerm

from granflow import ModelOptions
from granflow.physics import closures
from granflow.scenes import Annular, Planar
from granflow.solvers.transient import (
    BedSink,
    CurvilinearDivergence,
    Dissipation,
    EnergyFlux,
    FixedWallSlip,
    FixedWallSupply,
    KineticBedSink,
    StressFlux,
    Term,
    TransientModel,
    WallSlip,
    centrifugal,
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
    out = dict(R_u=rel(fv.R_u, ev.R_u, ev.scale_u), R_E=rel(fv.R_E, ev.R_E, ev.scale_E),
               F=rel(fv.F, ev.F, faces), Q=rel(fv.Q, ev.Q, np.abs(ev.Q)),
               sources=rel(fv.fast_frac * (fv.P - fv.G) - fv.sink,
                           ev.fast_frac * (ev.P - ev.G) - ev.sink, ev.scale_E),
               scale=rel(fv.scale_E, ev.scale_E, ev.scale_E),
               S=abs(fv.S / ev.S - 1.0), T_h=abs(fv.T_h / ev.T_h - 1.0),
               u0=abs(fv.u0 - ev.u0) / max(abs(ev.u0), 1e-300 + model.V * 1e-12),
               bottom=abs(fv.bottom - ev.bottom))
    if model.centrifugal:
        out["R_p"] = rel(fv.R_p, ev.R_p, ev.scale_p)
    # the terms' face-flux residual is FiPy's justResidualVector of the same equations
    own, fipys = f.residuals(), f.fipy_residuals()
    unit = model.residual_scale(x, ev)
    n = model.n
    scales = [unit[:n] * model.r_c2 * model.dx, unit[n: 2 * n] * model.dx] + (
        [unit[2 * n:] * f.d_lo] if model.centrifugal else [])
    # (FiPy forms L x - b, whose round-off is that of the balance's largest terms)
    out["justResidualVector"] = max(rel(a, b, np.max(c)) for a, b, c in zip(own, fipys, scales))
    return out


def _perturbed(model, x, seed=3, du=0.05, dphi=0.05):
    rng = np.random.default_rng(seed)
    x = np.array(x, dtype=float)
    x[: model.n] *= 1.0 + du * rng.standard_normal(model.n)
    x[model.n: 2 * model.n] += dphi * rng.standard_normal(model.n)
    return x


def _model_and_state(scene, dx_fine=None, drive="velocity", bottom=None):
    """A model on the mesh of a solved state, and that state (a stress drive holds its S)."""
    res = solve_transient(scene, dx_fine=dx_fine, bottom=bottom)
    assert res.success, res.message
    mesh = default_mesh(scene, fine_depth=res.info["fine_depth"], dx_fine=res.info["dx_fine"])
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


@pytest.mark.parametrize("name", ["curvilinear+centrifugal", "thin gap, annular"])
def test_the_fipy_values_do_not_depend_on_the_derivatives(name):
    """The terms' values alone (no Newton part, as the switch's derivatives evaluate them)."""
    model, x = _case(name)
    y = _perturbed(model, x, seed=31, du=0.01, dphi=0.01)
    full = FipyAssembly(model)
    full.set_state(y)
    a = full.evaluation()
    bare = FipyAssembly(model)
    bare.linearise = False
    bare.set_state(y)
    b = bare.evaluation()
    scale = model.residual_scale(y, model.evaluate(y, full=True))
    assert np.max(np.abs(a.residual - b.residual) / scale) <= AGREE      # the Newton part is zero there
    assert a.S == b.S and np.array_equal(a.Q, b.Q) and np.array_equal(a.F, b.F)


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


VARIANTS = {
    "curvilinear": Annular(h=8.0, V=1.2, options=ModelOptions(shear_rate="curvilinear")),
    "centrifugal": Annular(h=8.0, V=1.2, options=ModelOptions(pressure="centrifugal")),
    "curvilinear+centrifugal": Annular(h=8.0, V=1.2, options=ModelOptions(
        pressure="centrifugal", shear_rate="curvilinear")),
    "kinetic bed": Annular(h=8.0, V=1.2, options=ModelOptions(bed_energy="kinetic")),
    "kinetic bed, gravity": Planar(h=15.0, V=1.5, g=0.1, options=ModelOptions(bed_energy="kinetic")),
    "2J": Annular(h=8.0, V=1.2, options=ModelOptions(correlation_prefactor="2J")),
    "Carnahan-Starling g0": Planar(h=15.0, V=1.5, g=0.1,
                                   material=Planar().material.replace(g0="carnahan-starling")),
    "thin gap, planar": Planar(h=5.0, V=5.0),
    "thin gap, annular": Annular(h=3.0, V=2.5),
}
_CASES = {}


def _case(name):
    if name not in _CASES:
        sc = VARIANTS[name]
        _CASES[name] = _model_and_state(sc, 0.25 if sc.h > 6 else None)
    return _CASES[name]


@pytest.mark.parametrize("name", list(VARIANTS))
def test_both_assemblies_agree_for_every_variant_and_a_thin_gap(name):
    model, x = _case(name)
    _agrees(mismatch(model, _perturbed(model, x, seed=19)))
    _agrees(mismatch(model, x))
    if name.startswith("thin gap"):             # Richman's conditions at the fixed wall carry it
        assert model.evaluate(x).bottom == 1.0


@pytest.mark.parametrize("D0, slope", [(0.05, 0.5), (0.1, 0.6), (-0.05, -0.5)])
def test_both_assemblies_agree_where_the_fast_flow_reaches_into_the_first_cell(D0, slope):
    """The bottom weight between 0 and 1 (the switch inside the first cell's lower half):
    the change of condition at the fixed wall, weighted continuously, the same in both."""
    model, x = _case("thin gap, annular")
    n = model.n
    y = x.copy()
    y[n] = model.phisw_n[0] + D0
    y[n + 1] = model.phisw_n[1] + D0 + slope
    w = model.evaluate(y).bottom
    assert 0.0 < w < 1.0, w
    _agrees(mismatch(model, y))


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
    (stress,) = StressFlux().fipy(f)
    assert isinstance(stress, DiffusionTerm) and stress.var is f.u
    diffusion = EnergyFlux().fipy(f)
    assert isinstance(diffusion, DiffusionTerm) and diffusion.var is f.phi
    # the derivatives the terms leave: convection, diffusion and an implicit source per variable
    convection, cross, newton, lagged = f.linear[("momentum", "phi")].terms
    assert isinstance(convection, CentralDifferenceConvectionTerm) and convection.var is f.phi
    assert isinstance(cross, DiffusionTerm) and cross.var is f.phi
    assert isinstance(newton, ImplicitSourceTerm.__mro__[1]) and newton.var is f.phi
    curvilinear = FipyAssembly(_case("curvilinear")[0])
    _, convection, diffusion, wall = StressFlux().fipy(curvilinear)     # gamma = u' + u/r
    assert isinstance(convection, CentralDifferenceConvectionTerm) and convection.var is curvilinear.u
    assert [t.name for t in model.energy] == ["energy flux (5)", "wall energy flux (12)",
                                              "fixed wall temperature", "fixed wall flux (12)",
                                              "production s u'", "dissipation (6)", "bed sink (15)"]
    assert all(t.has_numpy for t in model.momentum + model.energy)


def test_the_fipy_derivatives_are_the_numpy_residuals():
    """The coupled FiPy system's matrix is the finite-difference Jacobian of the NumPy residual.

    At a steady state (where the bed rows' dependence on the interface's
    conductivity vanishes) every entry agrees, except in the two rows of
    each crossing: the crossing's dependence on the shear stress at y_E is
    left out of the FiPy engine's Newton part (:mod:`.fipy_interface`).
    """
    from granflow.solvers.transient.coloured_jacobian import jacobian
    for name in ("curvilinear+centrifugal", "thin gap, planar"):
        model, x = _case(name)
        J = jacobian(model, x).toarray()
        f = FipyAssembly(model)
        f.set_state(x)
        f.refresh()
        weights = [model.r_c2 * model.dx, model.dx] + ([f.d_lo] if model.centrifugal else [])
        Jn = J * np.concatenate(weights)[:, None]
        D = np.abs(f.system.jacobian().toarray() - Jn) / np.abs(Jn).max(axis=1)[:, None]
        rows = np.ones(model.size, dtype=bool)
        for c in model.evaluate(x).crossings:
            rows[[model.n + c.k, model.n + c.k + 1]] = False
        assert D[rows].max() < 1e-5, (name, D[rows].max())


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


class ScaledKineticBedSink(KineticBedSink):
    """A closure scaled: the kinetic bed's Gamma times 11/10."""

    def numpy(self, a):
        before = a.src_E.copy()
        super().numpy(a)
        a.src_E += (a.src_E - before) / 10.0


class PlanarShearRate(StressFlux):
    """The curvilinear shear rate dropped from the face stress (u' alone)."""

    def numpy(self, a):
        m = a.m
        m.curvilinear = False
        try:
            super().numpy(a)
        finally:
            m.curvilinear = True


class ScaledCurvilinearDivergence(CurvilinearDivergence):
    """The cylindrical divergence's Q/r counted at 6/5."""

    def numpy(self, a):
        before = a.src_E.copy()
        super().numpy(a)
        a.src_E += (a.src_E - before) / 5.0


class FirstOrderFixedWallSlip(FixedWallSlip):
    """The fixed wall's stress from a first-order slope (the first cell alone)."""

    def numpy(self, a):
        super().numpy(a)
        b = a.bottom_wall
        if b is not None:
            m = a.m
            s = b.eta * (a.u[0] - b.u) / (m.yc[0] - m.yf[0])
            a.F[0] += b.weight * m.r_f2[0] * (s - b.s)


class DoubledLFixedWallSupply(FixedWallSupply):
    """The fixed wall's flux (12) with L doubled."""

    def numpy(self, a):
        b = a.bottom_wall
        if b is None:
            return
        m, wall, p = a.m, self.wall, a.m.p_wall0
        nu, _ = closures.nu_from_pressure(p, b.T, m.mat)
        L = 2.0 * float(closures.correlation_length(nu, b.T, b.du, m.mat, m.opt))
        Q0 = float(wall.energy_flux(wall.energy_supply(b.s, b.u_B, b.T, L, p)))
        a.Q[0] = (1.0 - b.weight) * a.Q[0] + b.weight * Q0


MUTATIONS = [(ArithmeticFaceStress, None), (ScaledFastConductivity, None), (NeighbourCellBedSink, None),
             (ScaledDissipation, None), (FirstOrderWallSlip, None),
             (ScaledKineticBedSink, "kinetic bed"), (PlanarShearRate, "curvilinear"),
             (ScaledCurvilinearDivergence, "curvilinear"), (FirstOrderFixedWallSlip, "thin gap, annular"),
             (DoubledLFixedWallSupply, "thin gap, annular")]


@pytest.mark.parametrize("changed, variant", MUTATIONS, ids=[m.__name__ for m, _ in MUTATIONS])
def test_a_changed_numpy_assembly_breaks_the_agreement(planar, changed, variant):
    model, x = planar if variant is None else _case(variant)
    y = _perturbed(model, x, seed=23, du=0.02, dphi=0.02)
    undo = _swap(model, changed)
    try:
        d = mismatch(model, y)
    finally:
        undo()
    assert max(d["R_u"], d["R_E"]) > 1e3 * AGREE, d
    _agrees(mismatch(model, y))                          # restored


def test_a_changed_centrifugal_row_breaks_the_agreement(monkeypatch):
    """The pressure rows with the gradient at the upper node alone instead of the mean of two."""
    model, x = _case("centrifugal")
    y = _perturbed(model, x, seed=29, du=0.02, dphi=0.02)
    real = centrifugal.pressure_residual

    def upper_node(m, u, T):
        R = real(m, u, T)
        nu, _ = closures.nu_from_pressure(m.p_c, T, m.mat)
        g = closures.centrifugal_pressure_gradient(nu, u, m.kappa_c, m.opt)
        R[1:] += 0.5 * (g[:-1] - g[1:])
        return R

    monkeypatch.setattr(centrifugal, "pressure_residual", upper_node)
    assert mismatch(model, y)["R_p"] > 1e3 * AGREE
    monkeypatch.setattr(centrifugal, "pressure_residual", real)
    _agrees(mismatch(model, y))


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
    # the FiPy engine carries it, in a thin gap too (Richman's conditions at the fixed wall)
    res = solve_transient(Planar(h=3.0), engine="fipy", terms=[FipyOnly()])
    assert res.success and res.info["engine"] == "fipy" and res.info["regime"] == "no-bed"
