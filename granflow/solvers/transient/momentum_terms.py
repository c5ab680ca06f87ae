"""The terms of the momentum balance, nu du/dt = r^-2 d/dy (r^2 eta du/dy) + f.

Each term assembles itself for NumPy (:meth:`numpy`) and for FiPy
(:meth:`fipy`, :meth:`refresh`); see :mod:`.terms`. In FiPy the balance is
written times r^2 (``DiffusionTerm`` with the face coefficient r_f^2 eta_f,
sources times r_c^2), so its residual is the NumPy one times r_c^2 dx.
"""

from __future__ import annotations

import math

import numpy as np

from ...physics import closures
from .assembly import WallState, wall_correlation_length
from .discrete import log_mean_exp
from .fipy_linear import FaceJacobian
from .interface import bottom_fast_part
from .terms import Term

__all__ = ["StressFlux", "WallSlip", "FixedWallVelocity", "FixedWallSlip", "BottomWallState",
           "BodyForce"]


class StressFlux(Term):
    """The shear stress s = eta u' through the faces, Eq. (3) with (2) (= (14)/(26) in the bed).

    At each face between two nodes (cell centres, or the fixed wall and the
    first centre where u is constrained) eta is the viscosity
    :func:`~granflow.physics.closures.viscosity` at T_eff, with T_eff^1/2 the
    logarithmic mean of the two nodes' T^1/2: the exact harmonic mean of
    1/eta ~ T^1/2 for ln T linear between them, so the bed velocity,
    u' ~ T^1/2, is exact on coarse cells. The flux is r_f^2 eta (u_b - u_a)/d
    (r_f^2 eta gamma with the curvilinear shear rate gamma = u' + u/r).

    FiPy: ``DiffusionTerm(r_f^2 eta_f, u)`` (with the curvilinear u/r part a
    central convection and a diffusion term in u, the face value of u linear
    between the centres), and eta's dependence on ln T at the two nodes
    (and on p) as the Newton part.
    """

    balance = "momentum"
    name = "shear stress"

    def numpy(self, a) -> None:
        m = a.m
        u, phi = a.u, a.phi
        lo = np.empty(m.n)                   # ln T below each face 0 .. n-1
        lo[0] = a.phi_f[0]
        lo[1:] = phi[:-1]
        sqT = log_mean_exp(0.5 * lo, 0.5 * phi)
        eta = closures.viscosity(m.p_f[:-1], sqT * sqT, m.mat)
        ulo = np.empty(m.n)
        ulo[0] = 0.0 if m.u_bottom is None else m.u_bottom
        ulo[1:] = u[:-1]
        if m.curvilinear:            # s = eta gamma with gamma = u' + u/r at the face
            u_f = np.empty(m.n)
            u_f[0] = ulo[0]
            u_f[1:] = u[:-1] + m.w_face * (u[1:] - u[:-1])
            gamma = closures.shear_rate((u - ulo) / m.d_lo, u_f, m.kappa_f[:-1], m.opt)
            a.F[:-1] = m.r_f2[:-1] * eta * gamma
        else:
            a.F[:-1] = m.r_f2[:-1] * eta * (u - ulo) / m.d_lo
        if m.u_bottom is None:
            a.F[0] = 0.0                     # a boundary-flux term supplies it

    def fipy(self, f):
        from fipy import CellVariable, CentralDifferenceConvectionTerm, DiffusionTerm, FaceVariable
        self._coeff = FaceVariable(mesh=f.mesh, value=0.0)
        parts = (DiffusionTerm(coeff=self._coeff, var=f.u),)
        if f.curvilinear:
            # gamma = u' + u/r: the u/r part of r^2 eta gamma is r^2 eta kappa times the face
            # value of u, linear between the centres (a central convection and a diffusion)
            self._v = FaceVariable(mesh=f.mesh, rank=1, value=0.0)
            self._D = FaceVariable(mesh=f.mesh, value=0.0)
            self._wall = CellVariable(mesh=f.mesh, value=0.0)
            parts += (CentralDifferenceConvectionTerm(coeff=self._v, var=f.u),
                      DiffusionTerm(coeff=self._D, var=f.u), self._wall)
        return parts

    def refresh(self, f) -> None:
        n, mat = f.n, f.mat
        u = f.x_u
        below, above = f.face_neighbours(f.x_phi, f.phi_face)
        p_f = f.p_f

        def eta(below, above, p_f):
            sqT = log_mean_exp(0.5 * below, 0.5 * above)
            return closures.viscosity(p_f, sqT * sqT, mat)

        h = 1e-7
        hp = 1e-7 * np.maximum(np.abs(p_f), 1.0) if f.centrifugal else None
        e, (d_lo, d_hi, d_p) = f.partials(eta, (below, above, p_f), (h, h, hp))
        w = f.r_f2 * e                                  # r^2 eta on every face (n: unused)
        f.set(self._coeff, w)
        # gamma = c_du u' + c_u u (closures.shear_rate, linear in both)
        c_du = float(closures.shear_rate(1.0, 0.0, 1.0, f.opt))
        c_u = np.broadcast_to(np.asarray(closures.shear_rate(0.0, 1.0, f.kappa_f, f.opt), dtype=float),
                           (n + 1,))
        ulo = np.empty(n)
        ulo[0] = 0.0 if f.u_bottom is None else f.u_bottom
        ulo[1:] = u[:-1]
        u_f = np.empty(n)
        u_f[0] = ulo[0]
        u_f[1:] = u[:-1] + f.w_face * (u[1:] - u[:-1])
        gamma = closures.shear_rate((u - ulo) / f.d_lo, u_f, f.kappa_f[:-1], f.opt)
        F = w[:-1] * gamma
        f.F[:-1] = F
        wi = w[1:-1]
        Ju = FaceJacobian(n, -wi * c_du / f.dyc + wi * c_u[1:-1] * (1.0 - f.w_face),
                          wi * c_du / f.dyc + wi * c_u[1:-1] * f.w_face, hi0=w[0] * c_du / f.d_lo[0])
        if f.curvilinear:
            v = np.zeros((1, n + 1))
            D = np.zeros(n + 1)
            v[0, 1:-1] = wi * c_u[1:-1]
            D[1:-1] = wi * c_u[1:-1] * (f.w_face - 0.5) * f.dyc
            f.set(self._v, v)
            f.set(self._D, D)
            wall = np.zeros(n)
            wall[0] = -w[0] * c_u[0] * ulo[0] / f.vol[0]      # the fixed wall's u/r part
            f.set(self._wall, wall)
        f.add_flux_derivatives("momentum", "u", Ju, carried=True)
        # eta's dependence on ln T at both nodes (at the fixed wall both are phi_0's)
        f.add_flux_derivatives("momentum", "phi", FaceJacobian(
            n, F[1:] * d_lo[1:-1] / e[1:-1], F[1:] * d_hi[1:-1] / e[1:-1],
            hi0=F[0] * (d_lo[0] + d_hi[0]) / e[0]))
        if f.centrifugal:               # and on p, interpolated to the interior faces
            dlp = F[1:] * d_p[1:-1] / e[1:-1]
            f.add_flux_derivatives("momentum", "p", FaceJacobian(n, dlp * (1.0 - f.w_face),
                                                                  dlp * f.w_face))


class WallSlip(Term):
    """The moving bumpy wall at y = h: Richman's slip (11) as a Robin condition.

    With the slip length l of the wall (u_B = l u'), u_h + l u'_h = V, and
    the second-order one-sided derivative u'_h = a0 u_h + a1 u_{n-1} +
    a2 u_{n-2}, eliminating u_h (FiPy's recipe for a Robin condition) gives
    the wall flux r_h^2 eta_h (a0 V + a1 u_{n-1} + a2 u_{n-2}) / (1 + l a0).
    T_h is phi extrapolated linearly to the wall. Under ``drive="stress"``
    the wall flux is r_h^2 S (a Neumann condition) and V = u_h + u_B is an
    outcome.

    In FiPy the wall flux enters the wall cell as the flux through its
    boundary face (a source there), and its derivatives in the two top
    cells' u, ln T (and p) -- by differences of the wall state -- are the
    Newton part: u_{n-1} on the diagonal, u_{n-2} through the face between
    them, as in FiPy's documented Robin condition but without lagging.
    """

    balance = "momentum"
    name = "wall slip (11)"

    def __init__(self, drive: str = "velocity", S: float | None = None):
        self.drive = drive
        self.S = S

    def _state(self, g, phi_h, u1, u2) -> WallState:
        """The wall state from phi_h and the two top cells' u (``g``: model or FiPy assembly)."""
        top, mat = g.top, g.mat
        T_h = math.exp(phi_h)
        eta_h = float(closures.viscosity(g.p_h, T_h, mat))
        a0, a1, a2 = g.alpha
        if getattr(g, "curvilinear", False):
            # gamma_h = u'_h + u_h/r_h: u_h + l gamma_h = V, or eta_h gamma_h = S
            kh = g.kappa_f[-1]
            if self.drive == "velocity":
                ell = float(top.slip_length(T_h, eta_h, g.p_wall))
                u_h = (top.velocity - ell * (a1 * u1 + a2 * u2)) / (1.0 + ell * (a0 + kh))
                du_h = a0 * u_h + a1 * u1 + a2 * u2
                gamma_h = float(closures.shear_rate(du_h, u_h, kh, g.opt))
                S = eta_h * gamma_h
            else:
                S = self.S
                gamma_h = S / eta_h
                u_h = (gamma_h - a1 * u1 - a2 * u2) / (a0 + kh)
                du_h = a0 * u_h + a1 * u1 + a2 * u2
        elif self.drive == "velocity":
            ell = float(top.slip_length(T_h, eta_h, g.p_wall))
            u_h = (top.velocity - ell * (a1 * u1 + a2 * u2)) / (1.0 + ell * a0)
            du_h = gamma_h = a0 * u_h + a1 * u1 + a2 * u2
            S = eta_h * du_h
        else:
            S = self.S
            du_h = gamma_h = S / eta_h
            u_h = (du_h - a1 * u1 - a2 * u2) / a0
        u_B = float(top.slip(S, T_h, g.p_wall))
        nu_h, _ = closures.nu_from_pressure(g.p_h, T_h, mat)
        L_h = wall_correlation_length(nu_h, T_h, gamma_h, mat, g.opt)
        return WallState(phi_h, T_h, eta_h, u_h, gamma_h, S, u_B, float(nu_h), L_h)

    def numpy(self, a) -> None:
        m = a.m
        a.wall = w = self._state(m, float(a.phi_f[-1]), a.u[-1], a.u[-2])
        a.F[-1] = m.r_f2[-1] * w.S

    def fipy(self, f):
        from fipy import CellVariable
        self._flux = CellVariable(mesh=f.mesh, value=0.0)     # the wall flux into the top cell
        return self._flux

    def refresh(self, f) -> None:
        """The wall flux r_h^2 S and its derivatives in the two top cells' u, ln T (and p).

        Also the wall's energy supply Q_B at each of those states, for
        :class:`~.energy_terms.WallEnergySupply` (``f.wall_derivatives``).
        """
        n, u, phi = f.n, f.x_u, f.x_phi
        c = f.dphi_h_dphi - 1.0                      # phi_h = phi_1 + c (phi_1 - phi_2)
        x0 = [phi[-1], phi[-2], u[-1], u[-2]]
        if f.centrifugal:
            x0 += [f.x_p[-1], f.x_p[-2]]
        p_h0, p_wall0 = f.p_h, f.p_wall

        def flux(x):
            if f.centrifugal:          # the wall's pressure, extrapolated from the two top cells
                f.p_h = f.p_wall = x[4] + (f.h - f.yc[-1]) * (x[4] - x[5]) / f.dyc[-1]
            w = self._state(f, x[0] + c * (x[0] - x[1]), x[2], x[3])
            Q_B = float(f.top.energy_supply(w.S, w.u_B, w.T_h, w.L_h, f.p_wall))
            return w, np.array([w.S, Q_B])

        f.wall, base = flux(x0)
        f.wall.Q_B = float(base[1])
        steps = [1e-7, 1e-7, 1e-7 * (abs(u[-1]) + 1e-6 * max(f.model.V, 1e-6)),
                 1e-7 * (abs(u[-2]) + 1e-6 * max(f.model.V, 1e-6))]
        if f.centrifugal:
            steps += [1e-7 * max(abs(x0[4]), 1.0), 1e-7 * max(abs(x0[5]), 1.0)]
        d = []
        for i, h in enumerate(steps):
            x = list(x0)
            x[i] += h
            d.append((flux(x)[1] - base) / h)
        f.p_h, f.p_wall = p_h0, p_wall0
        # per variable: d(S, Q_B)/d(x_{n-1}, x_{n-2})
        f.wall_derivatives = {"phi": (d[0], d[1]), "u": (d[2], d[3])}
        if f.centrifugal:
            f.wall_derivatives["p"] = (d[4], d[5])
        F = f.r_h2 * f.wall.S
        f.F[-1] = F
        wall = np.zeros(n)
        wall[-1] = F / f.vol[-1]
        f.set(self._flux, wall)
        for key, (d1, d2) in f.wall_derivatives.items():
            f.add_flux_derivatives("momentum", key, FaceJacobian(n, lon=f.r_h2 * d1[0],
                                                                  farn=f.r_h2 * d2[0]))


class FixedWallVelocity(Term):
    """The fixed wall at y = 0 where the bed reaches it: u(0) = its velocity (no slip).

    A value constraint: the stress flux of the bottom face takes it (FiPy:
    ``u.constrain``).
    """

    balance = "momentum"
    name = "fixed wall velocity"

    def __init__(self, velocity: float = 0.0):
        self.velocity = float(velocity)
        self.constraint = ("value", "bottom", self.velocity)

    def numpy(self, a) -> None:
        """Nothing to add: :class:`StressFlux` applies the constraint on the bottom face."""

    def fipy(self, f):
        f.u.constrain(self.velocity, f.mesh.facesLeft)
        return None


class BottomWallState:
    """Richman's conditions at the fixed wall y = 0 at one state (a fast flow reaching it).

    Attributes
    ----------
    weight : float
        Fast fraction of the first cell's lower half (:func:`.interface.bottom_fast_part`),
        the weight of these conditions against the bed's.
    phi, T, eta : float
        ln T (continued linearly from the first two centres), T and the viscosity at the wall.
    u, du, s, u_B : float
        Grain velocity, shear rate, shear stress and slip (11) at the wall.
    """

    __slots__ = ("weight", "phi", "T", "eta", "u", "du", "s", "u_B")

    def __init__(self, weight, phi, T, eta, u, du, s, u_B):
        self.weight, self.phi, self.T, self.eta = weight, phi, T, eta
        self.u, self.du, self.s, self.u_B = u, du, s, u_B


class FixedWallSlip(Term):
    """The fixed bumpy wall at y = 0 reached by the fast flow: the slip (11) as a Robin condition.

    With the wall's slip length l and outward normal n = -1 (the wall
    object's :meth:`~granflow.scenes.boundaries.BumpyWall.slip_length` and
    :meth:`~granflow.scenes.boundaries.BumpyWall.grain_velocity`), u_0 + n l
    u'_0 = V_w with the second-order one-sided u'_0 = b0 u_0 + b1 u_c0 + b2
    u_c1; eliminating u_0 gives the wall stress s_0 = eta_0 u'_0, with T_0
    and eta_0 at the wall (ln T continued linearly) and the local pressure.
    The bottom face carries ``(1 - w) F_fixed + w r_0^2 s_0``, w the fast
    fraction of the first cell's lower half: the no-slip bed condition while
    the bed covers the wall (w = 0, nothing changes), Richman's once the fast
    flow reaches it (w = 1), continuously in between, so that the Newton
    iteration does not chatter between the two.

    FiPy: the same change of the bottom face's flux, w (r_0^2 s_0 - F_fixed),
    as a source in the first cell (the divergence of a boundary flux), its
    derivatives in the first two cells' u and ln T (the weight's too) as
    the Newton part; the no-slip constraint stays on the face.
    """

    balance = "momentum"
    name = "fixed wall slip (11)"

    def __init__(self, wall):
        self.wall = wall

    def state(self, g, phi, u) -> BottomWallState | None:
        """The wall state from the cell values (None while the bed covers the wall)."""
        w, _ = bottom_fast_part(g, phi)
        if w <= 0.0:
            return None
        wall, p = self.wall, g.p_wall0
        phi_w = float(phi[0] - (phi[1] - phi[0]) * g.half_lo[0] / (g.yc[1] - g.yc[0]))
        T_w = math.exp(phi_w)
        eta = float(closures.viscosity(p, T_w, g.mat))
        ell = float(wall.slip_length(T_w, eta, p))
        b0, b1, b2 = g.beta
        n = wall.normal
        k0 = float(g.kappa_f[0]) if getattr(g, "curvilinear", False) else 0.0
        # u_0 + n l gamma_0 = V_w, gamma_0 = u'_0 (+ u_0/r_0 with the curvilinear shear rate)
        u_w = (wall.velocity - n * ell * (b1 * u[0] + b2 * u[1])) / (1.0 + n * ell * (b0 + k0))
        du = b0 * u_w + b1 * u[0] + b2 * u[1]
        if k0:
            du = float(closures.shear_rate(du, u_w, k0, g.opt))
        s = eta * du
        return BottomWallState(w, phi_w, T_w, eta, u_w, du, s, float(wall.slip(s, T_w, p)))

    def numpy(self, a) -> None:
        m = a.m
        a.bottom_wall = b = self.state(m, a.phi, a.u)
        if b is not None:
            a.F[0] = (1.0 - b.weight) * a.F[0] + b.weight * m.r_f2[0] * b.s

    def fipy(self, f):
        from fipy import CellVariable
        self._flux = CellVariable(mesh=f.mesh, value=0.0)     # the change of the bottom face's flux
        return self._flux

    def refresh(self, f) -> None:
        """The bottom face's change w (r_0^2 s_0 - F_fixed) and its derivatives in the first two cells.

        Also the fixed wall's energy flux at each of those states, for
        :class:`~.energy_terms.FixedWallSupply` (``f.bottom_derivatives``).
        """
        from .assembly import wall_correlation_length
        n = f.n
        f.bottom_wall = None
        f.bottom_derivatives = None
        if bottom_fast_part(f, f.x_phi)[0] <= 0.0:
            f.set(self._flux, np.zeros(n))
            return
        wall, p, mat = self.wall, f.p_wall0, f.mat

        def values(phi, u):
            b = self.state(f, phi, u)
            if b is None:
                return None, np.zeros(3)
            nu, _ = closures.nu_from_pressure(p, b.T, mat)
            L = wall_correlation_length(nu, b.T, b.du, mat, f.opt)
            Q0 = float(wall.energy_flux(wall.energy_supply(b.s, b.u_B, b.T, L, p)))
            return b, np.array([b.weight, b.weight * f.r_f2[0] * b.s, b.weight * Q0])

        phi, u = f.x_phi, f.x_u
        f.bottom_wall, base = values(phi, u)
        d = {"phi": [], "u": []}
        for key, x in (("phi", phi), ("u", u)):
            for i in (0, 1):
                h = 1e-7 if key == "phi" else 1e-7 * (abs(u[i]) + 1e-6 * max(f.model.V, 1e-6))
                moved = x.copy()
                moved[i] += h
                d[key].append((values(moved, u)[1] if key == "phi" else values(phi, moved)[1]) - base)
                d[key][-1] = d[key][-1] / h
        f.bottom_derivatives = d
        w = base[0]
        f.bottom_flux = base[2] / w                   # Q(0) of (12), for FixedWallSupply
        F_fixed = f.F[0]
        f.F[0] = (1.0 - w) * F_fixed + base[1]
        flux = np.zeros(n)
        flux[0] = -(f.F[0] - F_fixed) / f.vol[0]      # the first cell's lower face
        f.set(self._flux, flux)
        dF = f.dF
        for key, (d0, d1) in d.items():
            f.add_flux_derivatives("momentum", key, FaceJacobian(
                n, hi0=d0[1] - d0[0] * F_fixed - w * dF[key].hi[0], far0=d1[1] - d1[0] * F_fixed))


class BodyForce(Term):
    """A body force f(y) along the flow per unit volume (the scene's :meth:`~Scene.body_force`)."""

    balance = "momentum"
    name = "body force"

    def __init__(self, scene):
        self.scene = scene

    def numpy(self, a) -> None:
        a.add_source("momentum", a.m.f_c)

    def fipy(self, f):
        from fipy import CellVariable
        self._force = np.asarray(self.scene.body_force(f.yc), dtype=float)
        return CellVariable(mesh=f.mesh, value=f.w_u * self._force)

    def refresh(self, f) -> None:
        f.add_magnitude("momentum", self._force)
