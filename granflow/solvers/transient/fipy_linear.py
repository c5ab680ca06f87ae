"""The derivatives of the balances that their FiPy terms do not carry, written as FiPy terms.

The FiPy form of a term (:meth:`.terms.Term.fipy`) states its flux or its
source at the current coefficients: a ``DiffusionTerm`` carries the flux's
derivative in its own variable, an explicit source none. The rest of the
term's derivatives -- the stress flux's dependence on ln T, the energy
flux's on the face temperature, production's and dissipation's on u through
the stress, the walls' on both cells next to them, everything's on the
centrifugal pressure -- makes the coupled sweep a Newton step; a term
states them in :meth:`~.terms.Term.refresh` through the assembly
(:meth:`.fipy_terms.FipyAssembly.add_flux_derivatives`,
:meth:`~.fipy_terms.FipyAssembly.add_source_derivatives`), and this module
turns the sum of each balance's derivatives in each variable into FiPy terms.

How a derivative becomes FiPy terms
-----------------------------------
The derivatives of balance k in variable x (cell integrals, as FiPy's
residual is) form a tridiagonal block B, row i coupling x_{i-1}, x_i and
x_{i+1}. Every such block is the divergence of face fluxes plus a cell
source: on the interior face j between cells j-1 and j the flux
G_j = alpha_j x_{j-1} + beta_j x_j with alpha_j = -B[i=j, j-1] and
beta_j = B[i=j-1, j], and in cell i the rest of the diagonal. In FiPy::

    CentralDifferenceConvectionTerm(alpha + beta, x)      # (alpha + beta) (x_lo + x_hi) / 2
    + DiffusionTerm((beta - alpha) d / 2, x)              # (beta - alpha) (x_hi - x_lo) / 2
    + NewtonSourceTerm(rest of the diagonal / V, x)       # ImplicitSourceTerm, all in the matrix
    - (B x*) / V                                          # the lagged part, at the current x*

whose sum is B (x - x*): zero at the current state, so the residual is the
one of the terms themselves, and the sweep's matrix gains B. A face flux's
derivative in the two cells around its face (the stress flux in ln T, say)
is exactly such a convection and diffusion pair and needs no implicit
part. The diagonal's rest is a source term with ``ImplicitSourceTerm``'s
discretisation but wholly in the matrix (:func:`newton_source_term`):
``ImplicitSourceTerm`` itself moves a part whose sign would weaken the
diagonal to the right-hand side, a Picard step that turns the coupled
Newton step into a slow iteration (measured on the paper's planar case
from rest: no convergence in 300 steps, against 62 steps).

:class:`FaceJacobian` holds a face flux's derivatives in one variable;
:func:`source_band` chains a cell source that depends on the fluxes of its
two faces (production through the stress, say) with them.
"""

from __future__ import annotations

import numpy as np

from .fipy_shim import set_value
from .terms import Term

__all__ = ["FaceJacobian", "source_band", "divergence_band", "Linearisation", "partials",
           "newton_source_term", "chain_through_stress", "own_cell", "through_face_values",
           "exp_integral", "CellSource"]


_NEWTON_TERM = None


def newton_source_term(coeff, var):
    """A FiPy term for the cell integral c x V wholly in the matrix: the Newton part's diagonal.

    Its discretisation is ``ImplicitSourceTerm``'s, without that term's rule
    of moving a part whose sign would weaken the diagonal to the right-hand
    side at the current value (a Picard step, which would turn the coupled
    Newton step into a slowly converging iteration).
    """
    global _NEWTON_TERM
    if _NEWTON_TERM is None:
        from fipy.terms.sourceTerm import SourceTerm

        class NewtonSourceTerm(SourceTerm):
            r"""``ImplicitSourceTerm`` without its sign rule:
            :math:`\int_V \phi S\,dV \simeq \phi_P S_P V_P`."""

            #: the shim builds it as an implicit source wholly in the matrix
            wholly_implicit = True

            def _getWeight(self, var, transientGeomCoeff=None, diffusionGeomCoeff=None):
                return {"diagonal": 1, "old value": 0, "b vector": 0, "new value": 0}

        _NEWTON_TERM = NewtonSourceTerm
    return _NEWTON_TERM(coeff=coeff, var=var)


class FaceJacobian:
    """Derivatives of a face flux G (+y, faces 0..n) in the cells of one variable.

    ``lo[j]`` and ``hi[j]`` are dG_j/dx_{j-1} and dG_j/dx_j on the interior
    faces; on the wall faces ``hi[0]`` (dG_0/dx_0) and ``lo[n]``
    (dG_n/dx_{n-1}), and ``far0`` = dG_0/dx_1, ``farn`` = dG_n/dx_{n-2}
    for a wall flux that depends on the two cells next to it.
    """

    __slots__ = ("lo", "hi", "far0", "farn")

    def __init__(self, n: int, lo=None, hi=None, *, hi0=0.0, lon=0.0, far0=0.0, farn=0.0):
        """``lo``, ``hi``: the interior faces' derivatives (faces 1 .. n-1); the wall faces' by name."""
        self.lo = np.zeros(n + 1)
        self.hi = np.zeros(n + 1)
        if lo is not None:
            self.lo[1:-1] = lo
        if hi is not None:
            self.hi[1:-1] = hi
        self.hi[0], self.lo[-1] = hi0, lon
        self.far0 = far0
        self.farn = farn

    def add(self, lo=None, hi=None, far0=0.0, farn=0.0) -> None:
        if lo is not None:
            self.lo += lo
        if hi is not None:
            self.hi += hi
        self.far0 += far0
        self.farn += farn


def source_band(J: FaceJacobian, w_lo, w_hi) -> np.ndarray:
    """Band (sub, diag, sup) of S_i = w_lo_i G_i + w_hi_i G_{i+1} in the variable of J."""
    n = J.lo.size - 1
    B = np.zeros((3, n))
    B[0, 1:] = w_lo[1:] * J.lo[1:n]
    B[1] = w_lo * J.hi[:n] + w_hi * J.lo[1:]
    B[2, :-1] = w_hi[:-1] * J.hi[1:n]
    B[2, 0] += w_lo[0] * J.far0
    B[0, -1] += w_hi[-1] * J.farn
    return B


def divergence_band(J: FaceJacobian, sign: float = 1.0) -> np.ndarray:
    """Band of the cell integral sign (G_{i+1} - G_i) in the variable of J."""
    n = J.lo.size - 1
    return source_band(J, np.full(n, -sign), np.full(n, sign))


def partials(fn, args, steps):
    """Forward differences of ``fn(*args)`` in each argument (arrays are perturbed elementwise).

    Returns the value and one derivative per argument; ``steps`` are the
    perturbations (None: that argument is not differentiated, derivative 0).
    """
    f0 = fn(*args)
    out = []
    for i, h in enumerate(steps):
        if h is None:
            out.append(0.0)
            continue
        moved = list(args)
        moved[i] = args[i] + h
        out.append((fn(*moved) - f0) / h)
    return f0, out


def chain_through_stress(f, w) -> None:
    """An energy source w_i (F_i + F_{i+1}) + ...: its derivatives through the momentum fluxes F."""
    for key in f.keys:
        f.add_source_derivatives("energy", key, source_band(f.dF[key], w, w))


def own_cell(f, key, d, balance="energy") -> None:
    """A source's derivative d in its own cell's ``key`` (cell integrals)."""
    B = np.zeros((3, f.n))
    B[1] = d
    f.add_source_derivatives(balance, key, B)


def through_face_values(f, coef, d_lo, d_cell, d_hi, key="phi", scale=1.0) -> None:
    """An energy source coef g(phi_lower face, phi_cell, phi_upper face): its derivatives in phi."""
    B = source_band(f.J_phi_face, coef * d_lo * scale, coef * d_hi * scale)
    B[1] += coef * d_cell * scale
    f.add_source_derivatives("energy", key, B)


def exp_integral(f, faces, cells):
    """The cell integral of exp of a profile, exponential between the centre and each face value,
    and its derivatives in the lower face's, the cell's and the upper face's value."""
    from .discrete import log_mean_exp
    lo, hi = faces[:-1], faces[1:]
    a = log_mean_exp(lo, cells)
    b = log_mean_exp(cells, hi)
    total = f.half_lo * a + f.half_hi * b
    if not f.linearise:
        zero = np.zeros_like(total)
        return total, zero, zero, zero
    h = 1e-7
    d_lo = f.half_lo * (log_mean_exp(lo + h, cells) - a) / h
    d_cell = (f.half_lo * (log_mean_exp(lo, cells + h) - a)
              + f.half_hi * (log_mean_exp(cells + h, hi) - b)) / h
    d_hi = f.half_hi * (log_mean_exp(cells, hi + h) - b) / h
    return total, d_lo, d_cell, d_hi


class CellSource(Term):
    """A cell source whose FiPy form is its value now (a cell variable), its derivatives the Newton part."""

    def fipy(self, f):
        from fipy import CellVariable
        self._b = CellVariable(mesh=f.mesh, value=0.0)
        return self._b

    def _set(self, f, value) -> None:
        """The source ``value`` per unit volume (and its magnitude, for the relative residual)."""
        f.set(self._b, f.w_E * value)
        f.add_magnitude("energy", value)
        self.value = value

    _chain = staticmethod(chain_through_stress)
    _diagonal = staticmethod(own_cell)
    _face_values = staticmethod(through_face_values)


class Linearisation:
    """A balance's derivatives in one variable, not carried by its terms, as FiPy terms."""

    def __init__(self, f, var):
        from fipy import CellVariable, CentralDifferenceConvectionTerm, DiffusionTerm, FaceVariable
        self.f = f
        self.var = var
        mesh = f.mesh
        self._v = FaceVariable(mesh=mesh, rank=1, value=0.0)
        self._D = FaceVariable(mesh=mesh, value=0.0)
        self._c = CellVariable(mesh=mesh, value=0.0)
        self._lag = CellVariable(mesh=mesh, value=0.0)
        self.terms = (CentralDifferenceConvectionTerm(coeff=self._v, var=var),
                      DiffusionTerm(coeff=self._D, var=var),
                      newton_source_term(self._c, var), self._lag)
        n = f.n
        self._faces = np.arange(1, n)            # interior faces of the Grid1D, between j-1 and j
        self.band = np.zeros((3, n))

    def set(self, B, x) -> None:
        """Set the FiPy coefficients from the band B (cell integrals) at the current x*."""
        f = self.f
        n = f.n
        alpha = -B[0, 1:]                         # faces 1..n-1: dG/dx_lo
        beta = B[2, :-1]                          # dG/dx_hi
        rest = B[1].copy()
        rest[:-1] -= alpha                        # row i gains alpha_{i+1} from its upper face
        rest[1:] += beta                          # and -beta_i from its lower face
        v = np.zeros((1, n + 1))
        D = np.zeros(n + 1)
        v[0, 1:n] = alpha + beta
        D[1:n] = 0.5 * (beta - alpha) * f.dyc
        Bx = B[1] * x
        Bx[1:] += B[0, 1:] * x[:-1]
        Bx[:-1] += B[2, :-1] * x[1:]
        set_value(self._v, v)
        set_value(self._D, D)
        set_value(self._c, rest / f.vol)
        set_value(self._lag, -Bx / f.vol)
        self.band = B
