"""The centrifugal pressure's rows in FiPy form (``pressure="centrifugal"``).

The model's rows (:func:`.centrifugal.pressure_residual`) are
dp/dy = -nu u^2/r between neighbouring centres, from p = 1 at the fixed wall::

    (p_i - p_{i-1}) / dy_i - (g_i + g_{i-1}) / 2 = 0,   (p_0 - 1) / dy_0 - g_0 = 0,

g = :func:`~granflow.physics.closures.centrifugal_pressure_gradient`, dy_i
the distance between the two nodes. FiPy's operator for a first derivative
is a convection term, whose cell integral is the difference of the face
values of p: with unit velocity and the face value taken upwind (from the
cell below), the integral over cell i is p_i - p_{i-1}, the model's row
times dy_i. The upwinded convection is written as FiPy terms in p: a
``CentralDifferenceConvectionTerm`` with unit velocity on the interior faces
and a ``DiffusionTerm`` with coefficient -d/2 (the classical form of upwind
differencing: central plus a diffusion of half the cell distance), the
outflow at the moving wall (face value p_{n-1}) as an implicit source
(:func:`.fipy_linear.newton_source_term`),
the inflow p = 1 at the fixed wall as a source; the right-hand side
-dy_i (g_i + g_{i-1})/2 per cell as a source. So the FiPy row is the model's
row times dy_i, the same equation (:meth:`.fipy_terms.FipyAssembly.evaluation`
divides it out), and its derivatives in u, ln T and p (through nu and u^2)
are the term's Newton part.
"""

from __future__ import annotations

import numpy as np

from ...physics import closures
from .terms import Term

__all__ = ["CentrifugalPressure"]


class CentrifugalPressure(Term):
    """dp/dy = -nu u^2/r from p = 1 at the fixed wall: the algebraic rows of the third unknown."""

    balance = "pressure"
    name = "centrifugal pressure"

    def fipy(self, f):
        from fipy import CellVariable, CentralDifferenceConvectionTerm, DiffusionTerm, FaceVariable

        from .fipy_linear import newton_source_term
        n = f.n
        v = np.zeros((1, n + 1))
        v[0, 1:n] = 1.0
        D = np.zeros(n + 1)
        D[1:n] = -0.5 * f.dyc
        out = np.zeros(n)
        out[-1] = 1.0 / f.vol[-1]
        self._source = CellVariable(mesh=f.mesh, value=0.0)
        return (CentralDifferenceConvectionTerm(coeff=FaceVariable(mesh=f.mesh, rank=1, value=v), var=f.p),
                DiffusionTerm(coeff=FaceVariable(mesh=f.mesh, value=D), var=f.p),
                newton_source_term(CellVariable(mesh=f.mesh, value=out), f.p), self._source)

    def refresh(self, f) -> None:
        mat, opt, kc = f.mat, f.opt, f.kappa_c
        u, phi, p = f.x_u, f.x_phi, f.x_p

        def gradient(u, phi, p):
            nu, _ = closures.nu_from_pressure(p, np.exp(phi), mat)
            return closures.centrifugal_pressure_gradient(nu, u, kc, opt)

        hu = 1e-7 * (np.abs(u) + 1e-6 * max(f.model.V, 1e-6))
        g, (du, dphi, dp) = f.partials(gradient, (u, phi, p), (hu, np.full(f.n, 1e-7),
                                                             1e-7 * np.maximum(np.abs(p), 1.0)))
        dy = f.d_lo
        w_own = np.full(f.n, 0.5)
        w_own[0] = 1.0
        source = -dy * w_own * g
        source[1:] -= dy[1:] * 0.5 * g[:-1]
        source[0] -= f.p_wall0                 # the inflow p = 1 through the fixed wall's face
        f.set(self._source, source / f.vol)
        for key, d in (("u", du), ("phi", dphi), ("p", dp)):
            B = np.zeros((3, f.n))
            B[1] = -dy * w_own * d
            B[0, 1:] = -dy[1:] * 0.5 * d[:-1]
            f.add_source_derivatives("pressure", key, B)
