"""The sharp model's coloured finite-difference Jacobian equals the one column at a time."""

import numpy as np
import pytest

import granflow
from granflow import solve_bvp
from granflow.physics.material import ModelOptions
from granflow.solvers.sharp import SharpModel, build_layout, initial_state
from granflow.solvers.sharp import model as sharp_model
from granflow.solvers.sharp.frames import freeze_bed

CASES = [("planar", {}, 0.15), ("annular", {}, 0.2), ("planar", {}, 0.0),
         ("planar", dict(interface_L="bed"), 0.15), ("planar", dict(correlation_length="floor"), 2.0),
         ("annular", dict(frame="dilatant"), 0.2), ("planar", dict(bed_response="frozen"), 0.15),
         ("planar", dict(bed_response="frozen"), 0.0), ("planar", {}, 8.0)]


def _model(kind, options, delta, drive, free, n=8):
    cls = granflow.Planar if kind == "planar" else granflow.Annular
    sc = cls(options=ModelOptions(**options))
    st = solve_bvp(sc.with_V(0.05)) if delta == 0 else solve_bvp(sc, delta=delta, tol=1e-10)
    lay = build_layout(sc.h, float(st.delta), sc.decay_length, n)
    model = SharpModel(sc, lay, drive=drive, free=free, V=st.V, S=st.S,
                       scales=dict(u=st.V, S=st.S, Q=0.01))
    x = initial_state(st, lay)
    if lay.has_interface and free == "y_I":
        x[-1] = lay.yI0
    if sc.options.bed_response == "frozen":
        freeze_bed(model, x)
    # a perturbed state: every term away from its steady balance
    return model, x * (1 + 1e-3 * np.sin(np.arange(x.size)))


def _mismatch(model, x):
    Jd = model.jacobian(x, coloured=False)
    Jc = model.jacobian(x)
    scale = np.maximum(np.max(np.abs(Jd), axis=0), 1e-300)
    return float(np.max(np.abs(Jc - Jd) / scale[None, :])), Jd


@pytest.mark.parametrize("kind, options, delta", CASES)
@pytest.mark.parametrize("drive, free", [("velocity", "y_I"), ("stress", "y_I"), ("velocity", "V")])
def test_coloured_jacobian_equals_column_by_column(kind, options, delta, drive, free):
    model, x = _model(kind, options, delta, drive, free)
    err, Jd = _mismatch(model, x)
    assert err < 1e-10
    # the pattern holds every dependence: nothing outside it
    assert np.all(Jd[~model.pattern()] == 0)


def test_a_missing_dependence_is_caught(monkeypatch):
    """Drop the bed rows' dependence on the interface state (kappa_b) from the pattern: the
    coloured Jacobian is then wrong, and the comparison sees it."""
    model, x = _model("planar", {}, 0.15, "velocity", "y_I")
    key = (tuple((d.kind, d.N) for d in model.layout.domains), model.layout.has_interface)
    P = sharp_model._pattern(key).copy()
    lay = model.layout
    fast = np.r_[lay.u_slice(lay.first_fast), lay.phi_slice(lay.first_fast)]
    bed = np.r_[lay.u_slice(0), lay.phi_slice(0)]
    P[np.ix_(bed, fast)] = False
    monkeypatch.setattr(sharp_model, "_pattern", lambda k: P)
    monkeypatch.setattr(sharp_model, "_colours",
                        lambda k: sharp_model.column_colours(P))
    monkeypatch.setattr(sharp_model, "_nonzero", lambda k: np.nonzero(P))
    err, _ = _mismatch(model, x)
    assert err > 1e-6
