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
from .discrete import half_cell_mean, steep_factor
from .fipy_linear import CellSource, FaceJacobian, exp_integral, source_band
from .interface import L_MIN
from .terms import Term

__all__ = ["EnergyFlux", "WallEnergySupply", "FixedWallTemperature", "FixedWallSupply", "Production",
           "Dissipation", "BedSink", "KineticBedSink", "CurvilinearDivergence"]


def _fast_conductance(p, T, mat):
    """A = k T with k of Eq. (5) at pressure p and temperature T (Q = -A dphi/dy)."""
    return closures.conductivity(closures.nu2g0_from_pressure(p, T, mat), T, mat) * T


class EnergyFlux(Term):
    """The energy flux Q = -A dphi/dy through the faces.

    FiPy form: a ``DiffusionTerm`` with the face coefficients A; the
    dependence of A on the face values of phi (and on p) is the Newton part,
    a convection and a diffusion term in phi (:mod:`.fipy_linear`): Newton's
    step in the face temperature, which a lagged coefficient alone misses
    for the level of T in a deep bed (T'' = T / lambda^2 is invariant under
    T -> c T, so Picard sweeps would not contract that mode).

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
        res = EnergyFlux._series_resistance(m, c, phi[k], phi[k + 1], kappa_bed)
        return -(phi[k + 1] - phi[k]) / ((m.yc[k + 1] - m.yc[k]) * res)

    @staticmethod
    def _series_resistance(m, c, phin_k, phin_k1, kappa_bed: float) -> float:
        """th_b / A_bed + th_f / A_fast inside segment k (``m``: model or FiPy assembly)."""
        k = c.k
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
        return th_b / (kappa_bed * T_bed) + th_f / float(_fast_conductance(p_fast, T_fast, m.mat))

    # -- FiPy -------------------------------------------------------------------
    def fipy(self, f):
        from fipy import DiffusionTerm, FaceVariable
        self._coeff = FaceVariable(mesh=f.mesh, value=0.0)
        return DiffusionTerm(coeff=self._coeff, var=f.phi)

    def refresh(self, f) -> None:
        """The conductance A on every face, the fluxes Q, and A's derivatives in the face temperature.

        ``DiffusionTerm(A, phi)`` carries Q's derivative in phi at fixed A;
        the Newton part is G dlnA/dphi (G = -Q) on each face, from the
        closure's dependence on T (and on p) at the face, with the series
        face's by differences; the bed's kappa_b and the interface stay lagged.
        """
        n, sw, mat = f.n, f.switch, f.mat
        phi, pf = f.x_phi, f.phi_face
        dp = phi[1:] - phi[:-1]
        T_face = np.exp(pf[1:-1]) * steep_factor(dp)
        fast = np.ones(n - 1, dtype=bool) if f.kinetic else sw.fastn[:-2] & sw.fastn[1:-1]
        p_in = f.p_f[1:-1]

        def conductance(T, p):
            return _fast_conductance(p, T, mat)

        h = 1e-7
        A = sw.kappa[1:] * T_face                        # bed: the region of the upper cell
        dlnA_T = np.ones(n - 1)                          # kappa_b T
        dA_p = np.zeros(n - 1)
        if fast.any():
            Tf, pfast = T_face[fast], p_in[fast]
            A_f, (dT, dP) = f.partials(conductance, (Tf, pfast),
                                     (h * Tf, h * np.maximum(np.abs(pfast), 1.0) if f.centrifugal else None))
            A[fast] = A_f
            dlnA_T[fast] = dT * Tf / A_f
            dA_p[fast] = dP
        # T_face = exp((1 - w) phi_lo + w phi_hi) steep(phi_hi - phi_lo)
        s0 = steep_factor(dp)
        dsteep = (steep_factor(dp + h) - s0) / (h * s0)
        dln_lo = (1.0 - f.w_face) - dsteep
        dln_hi = f.w_face + dsteep
        Aint = np.zeros(n + 1)
        Aint[1:-1] = A
        series = []
        for c in (() if f.kinetic else sw.crossings):
            j = c.k + 1
            if j < n:
                kb = sw.kappa[c.k] if c.up else sw.kappa[c.k + 1]
                Aint[j] = self._series_conductance(f, c, phi[c.k], phi[c.k + 1], kb)
                series.append((j, c, kb))
        if f.grad_bottom is not None:
            T0 = math.exp(pf[0])
            fast0 = sw.wall0_fast or f.kinetic
            if fast0:
                A0, (dT0,) = f.partials(lambda T: float(conductance(T, f.p_f[0])), (T0,), (h * T0,))
                dlnA0 = dT0 * T0 / A0
            else:
                A0, dlnA0 = sw.kappa[0] * T0, 1.0
            Aint[0] = A0
        f.set(self._coeff, Aint)
        G = np.zeros(n + 1)                              # -Q on the faces this term supplies
        G[1:-1] = Aint[1:-1] * dp / f.dyc
        Jc = FaceJacobian(n, -Aint[1:-1] / f.dyc, Aint[1:-1] / f.dyc)      # carried: -A/d, A/d
        J = FaceJacobian(n, G[1:-1] * dlnA_T * dln_lo, G[1:-1] * dlnA_T * dln_hi)    # Newton
        for j, c, kb in (series if f.linearise else ()):
            a_, b_ = phi[c.k], phi[c.k + 1]
            d_a = (self._series_conductance(f, c, a_ + h, b_, kb) - Aint[j]) / h
            d_b = (self._series_conductance(f, c, a_, b_ + h, kb) - Aint[j]) / h
            J.lo[j] = G[j] * d_a / Aint[j]
            J.hi[j] = G[j] * d_b / Aint[j]
        if f.grad_bottom is not None:
            G[0] = Aint[0] * f.grad_bottom
            J.hi[0] = G[0] * dlnA0                       # T_0 = exp(phi_0 - d slope)
        f.Q[:-1] = -G[:-1]
        f.add_flux_derivatives("energy", "phi", Jc, carried=True)
        f.add_flux_derivatives("energy", "phi", J)
        if f.centrifugal:
            g_p = np.where(fast, dA_p * dp / f.dyc, 0.0)
            for j, _, _ in series:
                g_p[j - 1] = 0.0
            f.add_flux_derivatives("energy", "p", FaceJacobian(n, g_p * (1.0 - f.w_face), g_p * f.w_face))

    @staticmethod
    def _series_conductance(f, c, phi_k, phi_k1, kappa_bed: float) -> float:
        """1 / (th_b / A_bed + th_f / A_fast): the conductance of the series face."""
        return 1.0 / EnergyFlux._series_resistance(f, c, phi_k, phi_k1, kappa_bed)


class WallEnergySupply(Term):
    """The energy the moving bumpy wall supplies, Eq. (12): Q(h) = -Q_B.

    Q_B = S u_B - c_w p T_h^1/2 / L_h with the wall state of the slip term.
    In FiPy the flux through the wall face (a source in the wall cell), its
    derivatives in the two top cells' u, ln T (and p), from the slip term's
    differences of the wall state, the Newton part.
    """

    balance = "energy"
    name = "wall energy flux (12)"

    def numpy(self, a) -> None:
        m, w = a.m, a.wall
        w.Q_B = float(m.top.energy_supply(w.S, w.u_B, w.T_h, w.L_h, m.p_wall))
        a.Q[-1] = m.top.energy_flux(w.Q_B)

    def fipy(self, f):
        from fipy import CellVariable
        self._flux = CellVariable(mesh=f.mesh, value=0.0)      # the energy into the top cell
        return self._flux

    def refresh(self, f) -> None:
        """Q(h) from the wall state of :class:`.momentum_terms.WallSlip`, and its derivatives."""
        n, top = f.n, f.top
        Q = float(top.energy_flux(f.wall.Q_B))
        f.Q[-1] = Q
        inflow = np.zeros(n)
        inflow[-1] = -Q / f.vol[-1]
        f.set(self._flux, inflow)
        dQ = float(top.energy_flux(1.0)) - float(top.energy_flux(0.0))     # Q is linear in Q_B
        for key, (d1, d2) in f.wall_derivatives.items():      # G = -Q through the wall face
            f.add_flux_derivatives("energy", key, FaceJacobian(n, lon=-dQ * d1[1], farn=-dQ * d2[1]))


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
    FiPy: the change of the bottom face's flux as a source in the first cell,
    its derivatives (through the wall state and the weight) as the Newton part.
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

    def fipy(self, f):
        from fipy import CellVariable
        self._flux = CellVariable(mesh=f.mesh, value=0.0)      # the change of the bottom face's flux
        return self._flux

    def refresh(self, f) -> None:
        """(1 - w) Q_fixed + w Q(0) on the bottom face, at the wall state of
        :class:`.momentum_terms.FixedWallSlip`."""
        n = f.n
        d = f.bottom_derivatives
        if d is None:
            f.set(self._flux, np.zeros(n))
            return
        b, Q0 = f.bottom_wall, f.bottom_flux
        Q_fixed = f.Q[0]
        f.Q[0] = (1.0 - b.weight) * Q_fixed + b.weight * Q0
        flux = np.zeros(n)
        flux[0] = (f.Q[0] - Q_fixed) / f.vol[0]         # energy into the first cell through y = 0
        f.set(self._flux, flux)
        for key, (d0, d1) in d.items():                 # G = -Q
            f.add_flux_derivatives("energy", key, FaceJacobian(
                n, hi0=-(d0[2] - d0[0] * Q_fixed) - b.weight * f.dG[key].hi[0],
                far0=-(d1[2] - d1[0] * Q_fixed)))


class Production(CellSource):
    """Production s u' in the fast part of each cell (Eq. 4), u' = s / eta at the cell.

    The cell stress is the mean of the momentum fluxes on its two faces over
    r^2. FiPy: the source now, and its derivatives through the stress (in
    every variable the momentum fluxes depend on) and through eta at the
    cell; the fast fraction stays lagged.
    """

    name = "production s u'"

    def numpy(self, a) -> None:
        idx, s_i, du_i, _, _ = a.fast_cells()
        a.P = P = np.zeros(a.m.n)
        P[idx] = s_i * du_i
        a.add_source("energy", a.switch.fast_frac[idx] * P[idx], idx)

    def refresh(self, f) -> None:
        idx, s_i, du_i, _, _ = f.fast_cells()
        n, mat = f.n, f.mat
        f.P = P = np.zeros(n)
        P[idx] = s_i * du_i
        frac = f.switch.fast_frac
        value = frac * P
        self._set(f, value)
        # s u' = s^2 / eta: d/dF at each face 2 s / eta / (2 r^2), d/d eta -P / eta
        V = f.vol
        w = np.zeros(n)
        w[idx] = frac[idx] * du_i / f.r_c2[idx] * V[idx]
        self._chain(f, w)
        T, p = np.exp(f.x_phi[idx]), f.p_c[idx]
        eta, (dT, dp) = f.partials(lambda T, p: closures.viscosity(p, T, mat), (T, p),
                                 (1e-7 * T, 1e-7 * np.maximum(np.abs(p), 1.0) if f.centrifugal else None))
        d = np.zeros(n)
        d[idx] = -value[idx] * dT * T / eta * V[idx]
        self._diagonal(f, "phi", d)
        if f.centrifugal:
            d = np.zeros(n)
            d[idx] = -value[idx] * dp / eta * V[idx]
            self._diagonal(f, "p", d)


class Dissipation(CellSource):
    """Collisional dissipation Gamma of Eq. (6) in the fast part of each cell, L of Eq. (7).

    FiPy: the source now, and its derivatives in the cell's T (and p) and,
    through the shear rate in L, in the stress; the fast fraction stays lagged.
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
        idx, s_i, du_i, nu_i, n2g_i = f.fast_cells()
        n, mat, opt = f.n, f.mat, f.opt
        Ti = np.exp(f.x_phi[idx])
        L_i = np.maximum(closures.correlation_length(nu_i, Ti, du_i, mat, opt), L_MIN)
        f.G = G = np.zeros(n)
        G[idx] = closures.dissipation(n2g_i, Ti, L_i, mat)
        frac = f.switch.fast_frac
        value = -frac * G
        self._set(f, value)

        def gamma(phi, s, p):
            T = np.exp(phi)
            du = s / closures.viscosity(p, T, mat)
            nu, _ = closures.nu_from_pressure(p, T, mat)
            L = np.maximum(closures.correlation_length(nu, T, du, mat, opt), L_MIN)
            return closures.dissipation(closures.nu2g0_from_pressure(p, T, mat), T, L, mat)

        p = f.p_c[idx]
        _, (d_phi, d_s, d_p) = f.partials(gamma, (f.x_phi[idx], s_i, p),
                                        (1e-7, 1e-7 * np.maximum(np.abs(s_i), 1e-300),
                                         1e-7 * np.maximum(np.abs(p), 1.0) if f.centrifugal else None))
        V = f.vol
        c = np.zeros(n)
        c[idx] = -frac[idx] * V[idx]
        w = np.zeros(n)
        w[idx] = c[idx] * d_s / (2.0 * f.r_c2[idx])
        self._chain(f, w)
        d = np.zeros(n)
        d[idx] = c[idx] * d_phi
        self._diagonal(f, "phi", d)
        if f.centrifugal:
            d = np.zeros(n)
            d[idx] = c[idx] * d_p
            self._diagonal(f, "p", d)


class BedSink(CellSource):
    """The bed sink kappa_b T / lambda^2 in the bed part of each cell (steady form: Eq. 15).

    T is integrated over the cell with the exponential interpolant between
    the centre and the face values of phi, so a bed profile T_E
    exp(-(y_E - y)/lambda) is an exact discrete steady state on any mesh.
    FiPy: the sink now, and its derivatives in phi at the cell and at its
    two faces (kappa_b and the fast fraction stay lagged).
    """

    name = "bed sink (15)"

    def numpy(self, a) -> None:
        m = a.m
        Tint = half_cell_mean(m, a.phi_f, a.phi)
        a.sink = sink = (1.0 - a.switch.fast_frac) * a.switch.kappa * Tint / (m.lam ** 2 * m.dx)
        a.add_source("energy", -sink)

    def refresh(self, f) -> None:
        phi, pf = f.x_phi, f.phi_face
        Tint, d_lo, d_cell, d_hi = exp_integral(f, pf, phi)
        coef = -(1.0 - f.switch.fast_frac) * f.switch.kappa / f.lam ** 2
        f.sink = -coef * Tint / f.vol
        self._set(f, -f.sink)
        self._face_values(f, coef, d_lo, d_cell, d_hi)


class KineticBedSink(CellSource):
    """The kinetic bed's sink (``bed_energy="kinetic"``): Gamma of (6) with L of (16), no production.

    Gamma = 6 (1-eps^2) p T^1/2 / ((1+e) pi^1/2 L) at the local p and T
    (:func:`~granflow.physics.closures.kinetic_bed_dissipation`), with T^1/2
    integrated over the bed part of the cell with the exponential
    interpolant of phi/2 (exact for the bed's w = T^1/2 ~ e^{y/l}). The
    conductivity is (5) itself (:class:`EnergyFlux`). FiPy: the sink now and
    its derivatives in phi (cell and faces) and p; the fast fraction lagged.
    """

    name = "kinetic bed sink (6)"

    def numpy(self, a) -> None:
        m = a.m
        w_int = half_cell_mean(m, 0.5 * a.phi_f, 0.5 * a.phi)
        rate = closures.kinetic_bed_dissipation(m.p_c, 1.0, m.mat)        # Gamma / T^1/2
        a.sink = sink = (1.0 - a.switch.fast_frac) * rate * w_int / m.dx
        a.add_source("energy", -sink)

    def refresh(self, f) -> None:
        mat = f.mat
        w_int, d_lo, d_cell, d_hi = exp_integral(f, 0.5 * f.phi_face, 0.5 * f.x_phi)
        p = f.p_c
        rate, (d_p,) = f.partials(lambda p: closures.kinetic_bed_dissipation(p, 1.0, mat), (p,),
                                (1e-7 * np.maximum(np.abs(p), 1.0) if f.centrifugal else None,))
        coef = -(1.0 - f.switch.fast_frac) * rate
        f.sink = -coef * w_int / f.vol
        self._set(f, -f.sink)
        self._face_values(f, coef, d_lo, d_cell, d_hi, scale=0.5)      # d(phi/2)/d phi
        if f.centrifugal:
            self._diagonal(f, "p", -(1.0 - f.switch.fast_frac) * d_p * w_int)


class CurvilinearDivergence(CellSource):
    """The cylindrical divergence of the fast flow's energy flux: (1/r)(rQ)' = Q' - Q/r.

    With ``shear_rate="curvilinear"`` the fast flow's balance is
    Q' = s gamma - Gamma + Q/r (:func:`~granflow.physics.closures.energy_flux_gradient`):
    the source curvature * Q in the fast part of each cell, Q the mean of its
    two face fluxes. The bed keeps the planar divergence of (15), as the BVP's
    bed does. FiPy: the source now, its derivatives through the two face
    fluxes (in every variable they depend on); the fast fraction lagged.
    """

    name = "curvilinear divergence Q/r"

    def numpy(self, a) -> None:
        m = a.m
        Qc = 0.5 * (a.Q[1:] + a.Q[:-1])
        extra = closures.energy_flux_gradient(0.0, 0.0, Qc, m.kappa_c, m.opt)
        a.add_source("energy", a.switch.fast_frac * extra)

    def refresh(self, f) -> None:
        Qc = 0.5 * (f.Q[1:] + f.Q[:-1])
        kc, opt = f.kappa_c, f.opt
        h = 1e-7 * np.maximum(np.abs(Qc), 1e-300)
        extra, (dQ,) = f.partials(lambda Q: closures.energy_flux_gradient(0.0, 0.0, Q, kc, opt), (Qc,), (h,))
        frac = f.switch.fast_frac
        self._set(f, frac * extra)
        w = -0.5 * frac * dQ * f.vol                 # Q = -G on both faces
        for key in f.keys:
            f.add_source_derivatives("energy", key, source_band(f.dG[key], w, w))
