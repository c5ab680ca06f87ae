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
    u' ~ T^1/2, is exact on coarse cells. The flux is r_f^2 eta (u_b - u_a)/d.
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
        from fipy import DiffusionTerm, FaceVariable
        self._coeff = FaceVariable(mesh=f.mesh, value=0.0)
        return DiffusionTerm(coeff=self._coeff, var=f.u)

    def refresh(self, f) -> None:
        below, above = f.face_neighbours(f.phi.value, f.phi_face)
        sqT = log_mean_exp(0.5 * below, 0.5 * above)
        self._coeff.setValue(f.r_f2 * closures.viscosity(f.p_f, sqT * sqT, f.mat))

    def fipy_flux(self, f):
        """The face fluxes r^2 s of the current FiPy state (zero where the face is not assembled)."""
        return np.asarray(self._coeff.value) * np.asarray(f.u.faceGrad.value)[0]


class WallSlip(Term):
    """The moving bumpy wall at y = h: Richman's slip (11) as a Robin condition.

    With the slip length l of the wall (u_B = l u'), u_h + l u'_h = V, and
    the second-order one-sided derivative u'_h = a0 u_h + a1 u_{n-1} +
    a2 u_{n-2}, eliminating u_h (FiPy's recipe for a Robin condition) gives
    the wall flux r_h^2 eta_h (a0 V + a1 u_{n-1} + a2 u_{n-2}) / (1 + l a0).
    T_h is phi extrapolated linearly to the wall. Under ``drive="stress"``
    the wall flux is r_h^2 S (a Neumann condition) and V = u_h + u_B is an
    outcome.

    In FiPy the part in u_{n-1} is an ``ImplicitSourceTerm`` on the wall
    cell and the rest an explicit boundary flux (the divergence of a face
    vector on the wall face), as in FiPy's documented Robin condition; the
    u_{n-2} part is lagged by one sweep.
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
        from fipy import FaceVariable, ImplicitSourceTerm
        self._g = FaceVariable(mesh=f.mesh, rank=1, value=0.0)     # explicit wall flux
        self._c = FaceVariable(mesh=f.mesh, rank=1, value=0.0)     # its coefficient of u_{n-1}
        return self._g.divergence, ImplicitSourceTerm(coeff=self._c.divergence, var=f.u)

    def refresh(self, f) -> None:
        u = f.u.value
        T_h = math.exp(f.phi_face[-1])
        eta_h = float(closures.viscosity(f.p_h, T_h, f.mat))
        a0, a1, a2 = f.alpha
        if self.drive == "velocity":
            ell = float(f.top.slip_length(T_h, eta_h, f.p_wall))
            w = f.r_h2 * eta_h / (1.0 + ell * a0)
            g, c = w * (a0 * f.top.velocity + a2 * u[-2]), w * a1
        else:
            g, c = f.r_h2 * self.S, 0.0
        self._g.setValue(f.on_top_face(g))
        self._c.setValue(f.on_top_face(c))

    def fipy_flux(self, f):
        """The wall flux r_h^2 S of the current FiPy state; sets the wall state ``f.wall``."""
        u = f.u.value
        f.wall = w = self._state(f, float(f.phi_face[-1]), float(u[-1]), float(u[-2]))
        out = np.zeros(f.n + 1)
        out[-1] = f.r_h2 * w.S
        return out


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

    FiPy: not carried (:meth:`refresh` refuses a state with w > 0).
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

    def refresh(self, f) -> None:
        w, _ = bottom_fast_part(f, np.asarray(f.phi.value, dtype=float))
        if w > 0.0:
            raise FixedWallRefusal()


class FixedWallRefusal(ValueError):
    """The FiPy engine does not carry Richman's conditions at the fixed wall."""

    def __init__(self):
        super().__init__("the fast flow reaches the fixed wall (no bed): engine='fipy' does not "
                         "carry Richman's conditions there; solve with engine='numpy'")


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
        force = np.asarray(self.scene.body_force(f.yc), dtype=float)
        return CellVariable(mesh=f.mesh, value=f.w_u * force)
