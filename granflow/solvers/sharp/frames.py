"""The time-dependent frames of the sharp-interface model (``ModelOptions.frame``, ``bed_response``).

A frame changes the time derivatives, never a steady state
(:mod:`granflow.physics.dilatancy`). :class:`~.model.SharpModel` and its
diagonal masses are the isochoric frame (the default). Here:

* :func:`freeze_bed` holds the bed conductivity kappa_b at its value in the
  state linearised about (``bed_response="frozen"``): the Jacobian then
  lacks kappa_b's dependence on the interface state, the steady state is the same.
* :func:`dilatant_operators` turns the Eulerian Jacobian and the diagonal
  masses into those of the dilatant frame. About a steady state (w = 0) every
  term of the frame is linear in the perturbation's rate, so the frame is a
  mass matrix: on the interior rows, with Z(y) = the integral from y to h of
  r (d nu / d ln T)_p delta phi (Clenshaw-Curtis on the base subdomains; nu is
  continuous at the interface, so its displacement adds nothing) and the
  normal velocity delta w = sigma Z / (r nu),

      momentum:      nu sigma delta u + nu r^-1 (r u)_y delta w
      energy / T:    ((3/2) nu + C_d / T) sigma delta phi + [(3/2) nu T_y - (p/nu) nu_y] delta w / T

  (C_d of :func:`~granflow.physics.dilatancy.dilatancy_capacity`). The fixed
  wall's position b is one more unknown, an algebraic one: the mass
  constraint delta m = Z(0) - r(0) nu(0) delta b = 0 fixes it, and its
  column moves the fixed wall's conditions with it (delta u(0) + u_y(0) delta b = 0,
  delta phi_y(0) + phi_yy(0) delta b = 0). With the mass held, the family of
  steady states that a plate under a fixed load has (any mass, each with its
  gap) is cut to the one state: its neutral mode (sigma = 0, a translation of
  the layer with the plate) is **removed** from the eigenproblem, and every
  other eigenvalue is unchanged (for sigma != 0 the constraint is what
  db/dt = w(b) implies).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ...physics import closures, dilatancy
from .grid import chebyshev_integral

__all__ = ["freeze_bed", "dilatant_operators"]


@lru_cache(maxsize=32)
def _integral(N: int) -> np.ndarray:
    return chebyshev_integral(N)


def freeze_bed(model, x) -> float:
    """Hold the model's kappa_b at its value in the state ``x`` (returns it)."""
    X = np.asarray(x, dtype=float).reshape(model.n, 1)
    model.frozen_kappa = None
    yI, _ = model._interface(X)
    kappa, _, _ = model.bed_conductivity(model._domain_fields(X, yI), yI)
    model.frozen_kappa = float(kappa[0])
    return model.frozen_kappa


def dilatant_operators(model, x, J):
    """(J, M) of the dilatant frame about the steady state ``x``, with the unknown b appended.

    Parameters
    ----------
    model : SharpModel
        The linearised model (interface free), its state ``x`` steady.
    x : ndarray (model.n,)
        The steady state.
    J : ndarray (model.n, model.n)
        Its Eulerian Jacobian (:meth:`SharpModel.eulerian_jacobian`).

    Returns
    -------
    J_aug, M_aug : ndarray (model.n + 1, model.n + 1)
        The last unknown is the fixed wall's displacement b; its row (the
        mass constraint) and the rows of the conditions carry no mass.
    """
    sc, mat, lay = model.scene, model.mat, model.layout
    n = model.n
    X = np.asarray(x, dtype=float).reshape(n, 1)
    yI, _ = model._interface(X)
    fields = model._domain_fields(X, yI)
    M = np.diag(model.mass(x))
    above = np.zeros(n)                       # d(mass above the domain's top) / d phi
    z_bottom = None
    for i in reversed(range(len(lay.domains))):
        d, f = lay.domains[i], fields[i]
        a, b = d.ends(yI[0])
        L = b - a
        y, T, p, u = f["y"][:, 0], f["T"][:, 0], f["p"][:, 0], f["u"][:, 0]
        dph = f["dph"][:, 0]
        r = np.sqrt(f["r2"][:, 0])
        nu, dnu = closures.nu_from_pressure(p, T, mat)
        nu_phi = dilatancy.nu_log_temperature_derivative(nu, mat, dnu)
        nu_y = nu_phi * dph + dilatancy.nu_pressure_derivative(nu, p, mat, dnu) * \
            np.asarray(sc.pressure_gradient(y), dtype=float)
        g = r * nu_phi                       # d(r nu)/d phi at each node
        C = _integral(d.N)
        Z = np.tile(above, (d.size, 1))      # Z at the nodes as a map of delta phi
        ps = lay.phi_slice(i)
        Z[:, ps] += L * C * g[None, :]
        above = above.copy()
        above[ps] += L * C[0] * g
        if i == 0:
            z_bottom = Z[0] / (r[0] * nu[0])
        to_w = Z / (r * nu)[:, None]         # delta w / sigma at the nodes
        adv_u = dilatancy.momentum_advection(nu, (d.Dxi @ (r * u)) / L / r)
        adv_E = dilatancy.energy_advection(nu, T * dph, p, nu_y) / T
        us = np.r_[lay.u_slice(i)][1:-1]
        pr = np.r_[ps][1:-1]
        M[us] += adv_u[1:-1, None] * to_w[1:-1]
        M[pr] += adv_E[1:-1, None] * to_w[1:-1]
        M[pr, pr] += dilatancy.dilatancy_capacity(nu, p, mat, dnu)[1:-1] / T[1:-1]
    # the fixed wall moves with b: its conditions are taken at y = b (the base state's slopes)
    Jb = np.zeros(n)
    b0 = fields[0]
    Jb[lay.u_slice(0).start] = b0["du"][0, 0] / model.sc["u"]
    d0 = lay.domains[0]
    a0, b0e = d0.ends(yI[0])
    d2ph = (d0.D2xi @ X[lay.phi_slice(0), 0]) / (b0e - a0) ** 2
    Jb[lay.phi_slice(0).start] = d2ph[0] * model.lam
    J_aug = np.zeros((n + 1, n + 1))
    J_aug[:n, :n] = J
    J_aug[:n, n] = Jb
    J_aug[n, :n] = z_bottom                  # delta b = Z(0) / (r nu)(0): the mass held
    J_aug[n, n] = -1.0
    M_aug = np.zeros((n + 1, n + 1))
    M_aug[:n, :n] = M
    return J_aug, M_aug
