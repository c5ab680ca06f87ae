"""The same discrete equations written with FiPy terms (assembly check and reference).

:class:`~.model.TransientModel` evaluates its residual with vectorised NumPy
on the geometry of the FiPy ``Grid1D``. This module writes the same two
balances as FiPy equations on that mesh::

    momentum:  DiffusionTerm(coeff=r_f^2 eta_eff, var=u) + (wall stress).divergence
    energy:    DiffusionTerm(coeff=A_f, var=phi) + (boundary fluxes).divergence + source

with u = 0 imposed by ``u.constrain(0, mesh.facesLeft)``, the moving-wall
stress r_h^2 S (the Robin slip condition eliminated as in the model) and the
energy fluxes -Q_B, Q(0) as fixed boundary fluxes, A_f the face conductances
of the model (k T, kappa_b T or their series combination at the switch) and
the cell sources s u' - Gamma, -kappa_b T / lambda^2 as an explicit source.
``justResidualVector`` of these equations equals the model's residual times
r^2 dx (momentum) and dx (energy), which the tests check; FiPy thereby fixes
the finite-volume assembly.

Why the Newton solve does not go through FiPy sweeps: building and evaluating
these FiPy terms costs far more per residual than the NumPy residual (both
are measured in validation/bench_transient.py), and a coloured finite-difference Jacobian
needs some fifteen residuals per step; FiPy sweeps would also lag the strongly
nonlinear coefficients (T falls by fifteen decades into the bed) instead of
converging quadratically.
"""

from __future__ import annotations

import numpy as np

from .mesh import Grid1D  # noqa: F401  (FiPy configured by .mesh)
from fipy import CellVariable, DiffusionTerm, FaceVariable

__all__ = ["fipy_residuals"]


def fipy_residuals(model, state):
    """FiPy's residual vectors of the momentum and energy balances at a state.

    Returns
    -------
    res_u, res_E : ndarray
        ``justResidualVector`` of the FiPy equations (cell-integrated balances).
    """
    n = model.n
    x = np.asarray(state, dtype=float)
    u_val, phi_val = x[:n], x[n:]
    ev = model.evaluate(x)
    mesh = model.mesh.fipy_mesh
    dyc = model.dyc
    # ---- momentum: face coefficients r^2 eta_eff from the model's face stresses
    du = np.diff(u_val)
    F = ev.F
    coef_u = np.zeros(n + 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        coef_u[1:-1] = np.where(du != 0, F[1:-1] * dyc / du, 0.0)
        coef_u[0] = F[0] * model.yc[0] / u_val[0] if u_val[0] != 0 else 0.0
    u = CellVariable(mesh=mesh, value=u_val)
    u.constrain(0.0, mesh.facesLeft)
    wall_u = FaceVariable(mesh=mesh, value=0.0, rank=1)
    wall_u.setValue(F[-1], where=mesh.facesRight)
    eq_u = DiffusionTerm(coeff=FaceVariable(mesh=mesh, value=coef_u)) + wall_u.divergence
    res_u = np.asarray(eq_u.justResidualVector(var=u), dtype=float)
    # ---- energy: conductances A_f with Q_f = -A_f dphi/dy, boundary fluxes, sources
    Q = ev.Q
    dphi = np.diff(phi_val)
    coef_E = np.zeros(n + 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        coef_E[1:-1] = np.where(dphi != 0, -Q[1:-1] * dyc / dphi, 0.0)
    phi = CellVariable(mesh=mesh, value=phi_val)
    bnd = FaceVariable(mesh=mesh, value=0.0, rank=1)   # the vector -Q on the two walls
    bnd.setValue(-Q[-1], where=mesh.facesRight)
    bnd.setValue(-Q[0], where=mesh.facesLeft)
    source = CellVariable(mesh=mesh, value=ev.fast_frac * (ev.P - ev.G) - ev.sink)
    eq_E = (DiffusionTerm(coeff=FaceVariable(mesh=mesh, value=coef_E)) + bnd.divergence
            + source)
    res_E = np.asarray(eq_E.justResidualVector(var=phi), dtype=float)
    return res_u, res_E
