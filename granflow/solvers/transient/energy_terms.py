"""The terms of the fluctuation-energy balance, for phi = ln T.

    (3/2) nu dT/dt = -dQ/dy + s u' - Gamma   (fast flow),   -dQ/dy - kappa_b T / lambda^2   (bed)

with Q = -A dphi/dy, A = k T (k of Eq. (5) in the fast flow, the bed
conductivity kappa_b in the bed). Each term assembles itself for NumPy
(:meth:`numpy`) and for FiPy (:meth:`fipy`, :meth:`refresh`), see
:mod:`.terms`. In FiPy the sources are linearised in phi about the current
state, an explicit part plus an ``ImplicitSourceTerm`` (FiPy moves a
destabilising part to the right-hand side itself); at the current state the
two parts sum to the source, so the residual is the NumPy one times dx.
"""

from __future__ import annotations

import math

import numpy as np

from ...physics import closures
from .assembly import wall_correlation_length
from .discrete import log_mean_exp, steep_factor
from .interface import L_MIN
from .terms import Term

__all__ = ["EnergyFlux", "WallEnergySupply", "FixedWallTemperature", "FixedWallSupply", "Production",
           "Dissipation", "BedSink", "KineticBedSink", "CurvilinearDivergence"]


def _fast_conductance(p, T, mat):
    """A = k T with k of Eq. (5) at pressure p and temperature T (Q = -A dphi/dy)."""
    return closures.conductivity(closures.nu2g0_from_pressure(p, T, mat), T, mat) * T


class EnergyFlux(Term):
    """The energy flux Q = -A dphi/dy through the faces.

    FiPy form: a ``DiffusionTerm`` with the face coefficients A, and the
    dependence of A on the face value of phi linearised by a
    ``CentralDifferenceConvectionTerm`` (whose lagged part is subtracted):
    Newton's step in the face temperature, which a lagged coefficient alone
    misses for the level of T in a deep bed (T'' = T / lambda^2 is invariant
    under T -> c T, so Picard sweeps would not contract that mode).

    A = k T with k of Eq. (5) on a face between two fast nodes, kappa_b T on
    a face between two bed nodes (kappa_b of the bed region of the upper
    cell, the uniform conductivity that draws (13)/(25), see :mod:`~granflow.solvers.transient.model`),
    and on the face inside a segment that the interface crosses the series
    combination of its bed part and its fast part. T at a face is exp of phi
    interpolated linearly (exact for exponential profiles), boosted for a
    jump of phi beyond 3 (:func:`.discrete.steep_factor`). On the fixed
    wall's face the constrained gradient of phi carries the conductance of
    the first cell's side.
    """

    balance = "energy"
    name = "energy flux (5)"

    # -- NumPy ------------------------------------------------------------------
    def numpy(self, a) -> None:
        m, sw, phi, mat = a.m, a.switch, a.phi, a.m.mat
        dp = phi[1:] - phi[:-1]
        T_face = np.exp(a.phi_f[1:-1]) * steep_factor(dp)
        k_face = sw.kappa[1:].copy()                 # bed: the region of the upper cell
        if m.kinetic:                                # the kinetic bed: (5) on every face
            jf = np.arange(m.n - 1)
        else:
            jf = np.nonzero(sw.fastn[:-2] & sw.fastn[1:-1])[0]
        if jf.size:                                  # fast closures only on fast faces
            k_face[jf] = closures.conductivity(
                closures.nu2g0_from_pressure(m.p_f[1:-1][jf], T_face[jf], mat), T_face[jf], mat)
        a.Q[1:-1] = -k_face * T_face * dp / m.dyc
        for c in (() if m.kinetic else sw.crossings):
            if c.k + 1 < m.n:
                a.Q[c.k + 1] = self._series_numpy(m, c, phi, sw.kappa[c.k] if c.up else sw.kappa[c.k + 1])
        if m.grad_bottom is not None:
            T0 = math.exp(a.phi_f[0])
            k0 = (float(closures.conductivity(closures.nu2g0_from_pressure(m.p_f[0], T0, mat), T0, mat))
                  if sw.wall0_fast or m.kinetic else sw.kappa[0])
            a.Q[0] = -k0 * T0 * m.grad_bottom

    @staticmethod
    def _series_numpy(m, c, phi, kappa_bed: float) -> float:
        """Flux at the face inside the segment of crossing c: bed and fast parts in series."""
        k = c.k
        phin_k, phin_k1 = phi[k], phi[k + 1]
        yfk = m.yf[k + 1]
        ya, yb = m.yc[k], m.yc[k + 1]
        th_b = c.theta if c.up else 1.0 - c.theta
        th_f = 1.0 - th_b
        if c.up:
            y_bed = ya + th_b * (yfk - ya)
            y_fast = yb - th_f * (yb - yfk)
        else:
            y_fast = ya + th_f * (yfk - ya)
            y_bed = yb - th_b * (yb - yfk)
        wb = (y_bed - ya) / (yb - ya)
        wf = (y_fast - ya) / (yb - ya)
        boost = float(steep_factor(phin_k1 - phin_k))
        T_bed = math.exp(phin_k + wb * (phin_k1 - phin_k)) * boost
        T_fast = math.exp(phin_k + wf * (phin_k1 - phin_k)) * boost
        p_fast = m.p_c[k] + wf * (m.p_c[k + 1] - m.p_c[k])
        res = th_b / (kappa_bed * T_bed) + th_f / float(_fast_conductance(p_fast, T_fast, m.mat))
        return -(phin_k1 - phin_k) / ((yb - ya) * res)

    # -- FiPy -------------------------------------------------------------------
    def fipy(self, f):
        from fipy import (
            CellVariable,
            CentralDifferenceConvectionTerm,
            DiffusionTerm,
            FaceVariable,
            ImplicitSourceTerm,
        )
        self._coeff = FaceVariable(mesh=f.mesh, value=0.0)
        self._velocity = FaceVariable(mesh=f.mesh, rank=1, value=0.0)
        self._lagged = FaceVariable(mesh=f.mesh, rank=1, value=0.0)
        # the fixed wall's flux -A_0 T'/T is linear in T_0 (phi_f0 = phi_0 + d slope): its
        # Newton part in the first cell, without which the sweeps of phi in a bed that
        # reaches the wall cycle instead of settling
        self._bottom = CellVariable(mesh=f.mesh, value=0.0)
        self._bottom_lagged = CellVariable(mesh=f.mesh, value=0.0)
        # Newton in the face value:
        #   A(phi_f) grad(phi) ~ A* grad(phi) + (dA/dphi_f) grad(phi*) (phi_f - phi*_f)
        return (DiffusionTerm(coeff=self._coeff, var=f.phi),
                CentralDifferenceConvectionTerm(coeff=self._velocity, var=f.phi),
                -self._lagged.divergence,
                ImplicitSourceTerm(coeff=self._bottom, var=f.phi), self._bottom_lagged)

    def refresh(self, f) -> None:
        sw, mat = f.switch, f.mat
        grad = np.asarray(f.phi.faceGrad.value)[0]
        T_face = np.exp(f.phi_face) * steep_factor(grad * f.d_face)
        lower, upper = f.lower_cell, f.upper_cell
        interior = f.interior
        A = np.zeros(f.n + 1)
        fast = interior & sw.fastn[lower] & sw.fastn[upper]
        bed = interior & ~fast
        A[bed] = sw.kappa[upper[bed]] * T_face[bed]
        A[fast] = _fast_conductance(f.p_f[fast], T_face[fast], mat)
        # d ln A / d phi_f: 1 in the bed (kappa_b T), 1/2 in the fast flow (k T ~ T^1/2)
        dlnA = np.where(bed, 1.0, np.where(fast, 0.5, 0.0))
        for c in sw.crossings:
            j = c.k + 1                               # the face inside segment k
            if j < f.n:
                A[j] = self._series_conductance(f, c, j, sw.kappa[c.k] if c.up else sw.kappa[c.k + 1])
                dlnA[j] = 0.0                         # the series face stays lagged
        bottom = np.zeros(f.n)
        if f.grad_bottom is not None:
            A[0] = (_fast_conductance(f.p_f[0], T_face[0], mat) if sw.wall0_fast
                    else sw.kappa[0] * T_face[0])
            # the first cell gains Q_0 = -A_0 slope through the wall face; d ln A_0 / d phi_0
            # is 1/2 on a fast face, 1 on a bed face
            bottom[0] = (0.5 if sw.wall0_fast else 1.0) * (-A[0] * f.grad_bottom) / f.vol[0]
        self._bottom.setValue(bottom)
        self._bottom_lagged.setValue(-bottom * np.asarray(f.phi.value, dtype=float))
        self._coeff.setValue(A)
        velocity = dlnA * A * grad
        self._velocity.setValue(velocity[None, :])
        # FiPy's central difference takes the mean of the two cells; so does its lagged part
        phi = np.asarray(f.phi.value, dtype=float)
        self._lagged.setValue((velocity * 0.5 * (phi[lower] + phi[upper]))[None, :])

    @staticmethod
    def _series_conductance(f, c, j: int, kappa_bed: float) -> float:
        """1 / (th_b / A_bed + th_f / A_fast) on face j, phi and p taken along FiPy's face gradients."""
        ya, yb, yj = f.yc[c.k], f.yc[c.k + 1], f.yf[j]
        th_b = c.theta if c.up else 1.0 - c.theta
        th_f = 1.0 - th_b
        # the bed part lies on the side of the bed, at th_b of its half segment from the centre
        if c.up:
            y_bed, y_fast = ya + th_b * (yj - ya), yb + th_f * (yj - yb)
        else:
            y_fast, y_bed = ya + th_f * (yj - ya), yb + th_b * (yj - yb)
        g_phi = float(f.phi.faceGrad.value[0][j])
        phi_j = float(f.phi.faceValue.value[j])
        boost = float(steep_factor(g_phi * (yb - ya)))
        T_bed = math.exp(phi_j + (y_bed - yj) * g_phi) * boost
        T_fast = math.exp(phi_j + (y_fast - yj) * g_phi) * boost
        p_fast = float(f.p_var.faceValue.value[j] + (y_fast - yj) * f.p_var.faceGrad.value[0][j])
        return 1.0 / (th_b / (kappa_bed * T_bed) + th_f / float(_fast_conductance(p_fast, T_fast, f.mat)))

    def fipy_flux(self, f):
        """The face fluxes Q of the current FiPy state (zero on faces other terms supply)."""
        return -np.asarray(self._coeff.value) * np.asarray(f.phi.faceGrad.value)[0]


class WallEnergySupply(Term):
    """The energy the moving bumpy wall supplies, Eq. (12): Q(h) = -Q_B.

    Q_B = S u_B - c_w p T_h^1/2 / L_h with the wall state of the slip term.
    In FiPy a boundary flux (the divergence of a face vector on the wall
    face), the wall dissipation linearised in the wall cell's phi (it is
    proportional to T_h at a fixed shear rate, and phi_h is extrapolated
    from the two top cells) as an ``ImplicitSourceTerm``.
    """

    balance = "energy"
    name = "wall energy flux (12)"

    def numpy(self, a) -> None:
        m, w = a.m, a.wall
        w.Q_B = float(m.top.energy_supply(w.S, w.u_B, w.T_h, w.L_h, m.p_wall))
        a.Q[-1] = m.top.energy_flux(w.Q_B)

    def fipy(self, f):
        from fipy import FaceVariable, ImplicitSourceTerm
        self._g = FaceVariable(mesh=f.mesh, rank=1, value=0.0)
        self._c = FaceVariable(mesh=f.mesh, rank=1, value=0.0)
        return self._g.divergence, ImplicitSourceTerm(coeff=self._c.divergence, var=f.phi)

    def _supply(self, f) -> float:
        w = f.wall
        w.Q_B = float(f.top.energy_supply(w.S, w.u_B, w.T_h, w.L_h, f.p_wall))
        return w.Q_B

    def refresh(self, f) -> None:
        w = f.wall
        inflow = -float(f.top.energy_flux(self._supply(f)))   # energy into the wall cell
        dissipated = w.S * w.u_B - w.Q_B                        # c_w p T_h^1/2 / L_h
        slope = dissipated * f.dphi_h_dphi                      # d(dissipated)/d phi_{n-1}
        self._g.setValue(f.on_top_face(inflow + slope * float(f.phi.value[-1])))
        self._c.setValue(f.on_top_face(-slope))

    def fipy_flux(self, f):
        out = np.zeros(f.n + 1)
        out[-1] = float(f.top.energy_flux(self._supply(f)))
        return out


class FixedWallTemperature(Term):
    """The fixed wall at y = 0 where the bed reaches it: a gradient of ln T.

    T' = T/lambda (the decay (17) continued to the wall, ``"bed"``) or
    T' = 0 (``"adiabatic"``); a gradient constraint that the energy-flux
    term applies on the bottom face (FiPy: ``phi.faceGrad.constrain``).
    """

    balance = "energy"
    name = "fixed wall temperature"

    def __init__(self, slope: float):
        self.slope = float(slope)
        self.constraint = ("gradient", "bottom", self.slope)

    def numpy(self, a) -> None:
        """Nothing to add: :class:`EnergyFlux` applies the constraint on the bottom face."""

    def fipy(self, f):
        f.phi.faceGrad.constrain([self.slope], f.mesh.facesLeft)
        return None


class FixedWallSupply(Term):
    """The fixed bumpy wall at y = 0 reached by the fast flow: its energy flux (12).

    Q(0) = -n Q_B = +Q_B with Q_B = s u_B - c_w p T^1/2 / L of the wall
    object (:meth:`~granflow.scenes.boundaries.BumpyWall.energy_supply`,
    :meth:`~granflow.scenes.boundaries.BumpyWall.energy_flux`) at the wall
    state of :class:`.momentum_terms.FixedWallSlip`, L of (7) there. The
    bottom face carries ``(1 - w) Q_fixed + w Q(0)`` with the same weight w.
    FiPy: not carried.
    """

    name = "fixed wall flux (12)"

    def __init__(self, wall):
        self.wall = wall

    def numpy(self, a) -> None:
        b = a.bottom_wall
        if b is None:
            return
        m, wall, p = a.m, self.wall, a.m.p_wall0
        nu, _ = closures.nu_from_pressure(p, b.T, m.mat)
        L = wall_correlation_length(nu, b.T, b.du, m.mat, m.opt)
        Q0 = float(wall.energy_flux(wall.energy_supply(b.s, b.u_B, b.T, L, p)))
        a.Q[0] = (1.0 - b.weight) * a.Q[0] + b.weight * Q0


class _LinearisedSource(Term):
    """A cell source with a FiPy form b - ImplicitSourceTerm(c), b - c phi = the source now."""

    def fipy(self, f):
        from fipy import CellVariable, ImplicitSourceTerm
        self._b = CellVariable(mesh=f.mesh, value=0.0)
        self._c = CellVariable(mesh=f.mesh, value=0.0)
        return self._b, ImplicitSourceTerm(coeff=-self._c, var=f.phi)

    def _set(self, f, value, dvalue) -> None:
        """The source ``value`` per unit volume and its derivative in phi (<= 0 for a sink)."""
        phi = f.phi.value
        self._b.setValue(f.w_E * (value - dvalue * phi))
        self._c.setValue(-f.w_E * dvalue)
        self.value = value


class Production(_LinearisedSource):
    """Production s u' in the fast part of each cell (Eq. 4), u' = s / eta at the cell.

    The cell stress is the mean of the momentum fluxes on its two faces over
    r^2. FiPy: linearised at a fixed shear rate, where s u' = eta u'^2 goes
    like T^-1/2.
    """

    name = "production s u'"

    def numpy(self, a) -> None:
        idx, s_i, du_i, _, _ = a.fast_cells()
        a.P = P = np.zeros(a.m.n)
        P[idx] = s_i * du_i
        a.add_source("energy", a.switch.fast_frac[idx] * P[idx], idx)

    def refresh(self, f) -> None:
        idx, s_i, du_i, _, _ = f.fast_cells()
        f.P = P = np.zeros(f.n)
        P[idx] = s_i * du_i
        value = f.switch.fast_frac * P
        self._set(f, value, -0.5 * value)


class Dissipation(_LinearisedSource):
    """Collisional dissipation Gamma of Eq. (6) in the fast part of each cell, L of Eq. (7).

    FiPy: linearised at a fixed shear rate, where Gamma goes like T.
    """

    name = "dissipation (6)"

    def numpy(self, a) -> None:
        m = a.m
        idx, _, du_i, nu_i, n2g_i = a.fast_cells()
        Ti = a.T[idx]
        L_i = np.maximum(closures.correlation_length(nu_i, Ti, du_i, m.mat, m.opt), L_MIN)
        a.G = G = np.zeros(m.n)
        G[idx] = closures.dissipation(n2g_i, Ti, L_i, m.mat)
        a.add_source("energy", -a.switch.fast_frac[idx] * G[idx], idx)

    def refresh(self, f) -> None:
        idx, _, du_i, nu_i, n2g_i = f.fast_cells()
        Ti = np.exp(f.phi.value[idx])
        L_i = np.maximum(closures.correlation_length(nu_i, Ti, du_i, f.mat, f.opt), L_MIN)
        f.G = G = np.zeros(f.n)
        G[idx] = closures.dissipation(n2g_i, Ti, L_i, f.mat)
        value = -f.switch.fast_frac * G
        self._set(f, value, value)


class BedSink(_LinearisedSource):
    """The bed sink kappa_b T / lambda^2 in the bed part of each cell (steady form: Eq. 15).

    T is integrated over the cell with the exponential interpolant between
    the centre and the face values of phi, so a bed profile T_E
    exp(-(y_E - y)/lambda) is an exact discrete steady state on any mesh.
    FiPy: linear in T, so linearised as T.
    """

    name = "bed sink (15)"

    def numpy(self, a) -> None:
        m = a.m
        phi, pf = a.phi, a.phi_f
        Tint = m.half_lo * log_mean_exp(pf[:-1], phi) + m.half_hi * log_mean_exp(phi, pf[1:])
        a.sink = sink = (1.0 - a.switch.fast_frac) * a.switch.kappa * Tint / (m.lam ** 2 * m.dx)
        a.add_source("energy", -sink)

    def refresh(self, f) -> None:
        phi = f.phi.value
        faces = f.phi_face[f.cell_faces]                    # (2, n): lower and upper face
        halves = f.cell_halves                              # centre-to-face distances
        Tint = halves[0] * log_mean_exp(faces[0], phi) + halves[1] * log_mean_exp(phi, faces[1])
        f.sink = (1.0 - f.switch.fast_frac) * f.switch.kappa * Tint / (f.lam ** 2 * f.vol)
        self._set(f, -f.sink, -f.sink)


class KineticBedSink(_LinearisedSource):
    """The kinetic bed's sink (``bed_energy="kinetic"``): Gamma of (6) with L of (16), no production.

    Gamma = 6 (1-eps^2) p T^1/2 / ((1+e) pi^1/2 L) at the local p and T
    (:func:`~granflow.physics.closures.kinetic_bed_dissipation`), with T^1/2
    integrated over the bed part of the cell with the exponential
    interpolant of phi/2 (exact for the bed's w = T^1/2 ~ e^{y/l}). The
    conductivity is (5) itself (:class:`EnergyFlux`). FiPy: not carried.
    """

    name = "kinetic bed sink (6)"

    def numpy(self, a) -> None:
        m = a.m
        half, hf = 0.5 * a.phi, 0.5 * a.phi_f
        w_int = m.half_lo * log_mean_exp(hf[:-1], half) + m.half_hi * log_mean_exp(half, hf[1:])
        rate = closures.kinetic_bed_dissipation(m.p_c, 1.0, m.mat)        # Gamma / T^1/2
        a.sink = sink = (1.0 - a.switch.fast_frac) * rate * w_int / m.dx
        a.add_source("energy", -sink)


class CurvilinearDivergence(Term):
    """The cylindrical divergence of the fast flow's energy flux: (1/r)(rQ)' = Q' - Q/r.

    With ``shear_rate="curvilinear"`` the fast flow's balance is
    Q' = s gamma - Gamma + Q/r (:func:`~granflow.physics.closures.energy_flux_gradient`):
    the source curvature * Q in the fast part of each cell, Q the mean of its
    two face fluxes. The bed keeps the planar divergence of (15), as the BVP's
    bed does. FiPy: not carried.
    """

    name = "curvilinear divergence Q/r"

    def numpy(self, a) -> None:
        m = a.m
        Qc = 0.5 * (a.Q[1:] + a.Q[:-1])
        extra = closures.energy_flux_gradient(0.0, 0.0, Qc, m.kappa_c, m.opt)
        a.add_source("energy", a.switch.fast_frac * extra)
