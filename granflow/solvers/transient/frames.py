"""The time-dependent frames of the finite-volume model (``ModelOptions.frame``, ``bed_response``).

A frame changes the time derivatives, never a steady state
(:mod:`granflow.physics.dilatancy` has the equations). The model's diagonal
masses (:meth:`TransientModel.mass`) are the isochoric frame, the default.

Frozen bed conductivity (``bed_response="frozen"``)
    :func:`freeze_bed` holds kappa_b = -Q_E lambda / T_E at its value in a
    reference state (the steady state linearised about, or the initial state
    of a physical-time run): every bed region and every interface then uses
    that value (:func:`.interface.interface_conductivity`).

The dilatant frame (``frame="dilatant"``)
    In the frame of the moving wall the mesh stays where it is and the fixed
    wall at the bottom face moves with the grains there: its displacement b
    follows from the conserved mass m = sum_i nu_i V_i, V_i the integral of r
    over cell i (:func:`gap_mass`, :func:`bottom_for_mass`), and it changes the
    geometry of the first cell alone (:func:`set_bottom`). The normal mass
    flux through face i is the rate of change of the mass above it,
    Z_i / dt with Z_i = sum_{k >= i} V_k (nu_k - nu_k^old); at cell i the
    normal velocity is w_i = (Z_i + Z_{i+1}) / (2 dt r_i nu_i). A step of
    implicit Euler then solves, per unit volume,

        nu (u - u_old)/dt + nu A_u w = R_u,
        (3/2) nu T (phi - phi_old)/dt - (p/nu) (nu(phi) - nu_old)/dt + [(3/2) nu T_y - (p/nu) nu_y] w = R_E,

    with A_u = r^-1 (r u)_y, T_y = T phi_y and nu_y = nu_phi phi_y + nu_p p_y
    from the state at the start of the step (phi_y the cell's slope between
    its face values), and R the residual with the fixed wall at b(x): the mass
    is conserved by every step to round-off (:class:`DilatantStepper`).
    Linearised about a steady state (w = 0) the same terms are a mass matrix:
    :func:`linearised` appends the face sums Z (algebraic rows) and b (the
    mass held, algebraic: the neutral mode of the family of steady states of
    a plate under a fixed load is removed from the eigenproblem).

    Each term of the frame beyond the isochoric masses is a :class:`FrameTerm`
    (:data:`DILATANT_TERMS`: the dilatancy capacity and the advection by w in
    each balance) that gives its linearised mass, its value in a step and that
    value's derivative, so the linearisation and the steps share one
    statement of each term, its derivatives written out exactly.
"""

from __future__ import annotations

import abc
import math

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from ...physics import closures, dilatancy
from .assembly import NumpyAssembly
from .coloured_jacobian import jacobian
from .discrete import one_sided_weights

__all__ = ["check_frame", "freeze_bed", "set_bottom", "gap_mass", "bottom_for_mass",
           "coefficients", "FrameTerm", "DilatancyCapacity", "NormalAdvection", "DILATANT_TERMS",
           "linearised", "DilatantStepper", "stepper_for"]

_GEOMETRY = ("yf", "dx", "half_lo", "d_lo", "r_f2", "kappa_f", "p_f")
_MAX_BOTTOM_ITER = 12


def check_frame(model) -> None:
    """Raise a ValueError if the model's frame cannot describe its scene."""
    if model.opt.frame == "dilatant" and model.solved_pressure:
        raise ValueError("frame = 'dilatant' needs a pressure known in advance at each height below "
                         "the moving wall; this scene's pressure is an unknown of the model (not "
                         "implemented): use frame = 'isochoric'")


# -- the frozen bed conductivity ------------------------------------------------------------------

def freeze_bed(model, x) -> float | None:
    """Hold kappa_b at its value in state ``x``: the bed of the interface nearest the moving wall.

    Returns the value (None when ``x`` has no bed, or the bed is local: the kinetic bed).
    """
    model.frozen_kappa = None
    if model.kinetic:
        return None
    ev = model.evaluate(x)
    ups = [c for c in ev.crossings if c.up]
    if ups:
        kappa = max(ups, key=lambda c: c.yE).kappa
    else:
        kappa = ev.kappa_wall
    model.frozen_kappa = None if kappa is None else float(kappa)
    return model.frozen_kappa


# -- the moving fixed wall ------------------------------------------------------------------------

def set_bottom(model, b: float) -> None:
    """Move the fixed wall (the mesh's bottom face) by b: the first cell's geometry follows."""
    if not hasattr(model, "_base_geometry"):
        model._base_geometry = {k: np.array(getattr(model, k), dtype=float) for k in _GEOMETRY}
        model._base_geometry.update(beta=model.beta, phisw_0=model.phisw_0, p_wall0=model.p_wall0)
    g, sc = model._base_geometry, model.scene
    y0 = float(g["yf"][0] + b)
    if not y0 < model.yc[0]:
        raise ValueError(f"the fixed wall moved by b = {b:.6g} past the first cell centre "
                         f"(y = {model.yc[0]:.6g})")
    for k in _GEOMETRY:
        setattr(model, k, g[k].copy())
    model.yf[0] = y0
    model.dx[0] = g["yf"][1] - y0
    model.half_lo[0] = model.yc[0] - y0
    model.d_lo[0] = model.yc[0] - y0
    model.r_f2[0] = float(sc.radius(y0)) ** 2
    model.kappa_f[0] = float(sc.curvature(y0))
    model.p_f[0] = float(sc.pressure(y0))
    model.beta = one_sided_weights(y0, model.yc[0], model.yc[1]) if model.n > 1 else g["beta"]
    model.phisw_0 = float(np.log(sc.switch_temperature(y0)))
    model.p_wall0 = float(sc.pressure(model.wall0.position + b))
    model.bottom_shift = float(b)


def _volumes(model) -> np.ndarray:
    """V_i: the integral of r over each cell (exact for the linear r of the scenes)."""
    mid = 0.5 * (model.yf[1:] + model.yf[:-1])
    return model.dx * np.asarray(model.scene.radius(mid), dtype=float)


def gap_mass(model, x) -> float:
    """The mass in the gap, sum_i nu_i V_i (per unit area; per unit length / 2 pi when curved)."""
    nu, _ = closures.nu_from_pressure(model.p_c, np.exp(model.split(x)[1]), model.mat)
    return float(np.sum(nu * _volumes(model)))


def bottom_for_mass(model, x, m0: float) -> float:
    """The displacement b of the fixed wall at which the gap holds the mass m0 (Newton in b)."""
    nu, _ = closures.nu_from_pressure(model.p_c, np.exp(model.split(x)[1]), model.mat)
    V = _volumes(model)
    target = (m0 - float(np.sum(nu[1:] * V[1:]))) / nu[0]     # V_0 needed
    sc = model.scene
    yf1 = float(model.yf[1])
    y0 = float(model.yf[0])
    base0 = y0 - model.bottom_shift
    for _ in range(_MAX_BOTTOM_ITER):                # V_0(y0) = int_y0^yf1 r dy, dV_0/dy0 = -r(y0)
        V0 = (yf1 - y0) * float(sc.radius(0.5 * (yf1 + y0)))
        step = (V0 - target) / float(sc.radius(y0))
        y0 += step
        if abs(step) <= 1e-15 * max(abs(yf1), 1.0):
            break
    return y0 - base0


# -- the coefficients of the frame at a state -------------------------------------------------------

def coefficients(model, x) -> dict:
    """The frame's terms at state x: nu, nu_phi, C_d, the coefficients of w, V and r per cell."""
    mat = model.mat
    ev = model.evaluate(x)
    a = NumpyAssembly(model, x)
    u, phi = model.split(x)
    T = np.exp(phi)
    nu, dnu = closures.nu_from_pressure(model.p_c, T, mat)
    nu_phi = dilatancy.nu_log_temperature_derivative(nu, mat, dnu)
    dphi = (a.phi_f[1:] - a.phi_f[:-1]) / model.dx
    p_y = np.asarray(model.scene.pressure_gradient(model.yc), dtype=float)
    nu_y = nu_phi * dphi + dilatancy.nu_pressure_derivative(nu, model.p_c, mat, dnu) * p_y
    r_f = np.sqrt(model.r_f2)
    r_c = np.sqrt(model.r_c2)
    u_f = np.empty(model.n + 1)
    u_f[0] = ev.u0
    u_f[1:-1] = u[:-1] + model.w_face * (u[1:] - u[:-1])
    u_f[-1] = ev.u_h
    A_u = (r_f[1:] * u_f[1:] - r_f[:-1] * u_f[:-1]) / (model.dx * r_c)
    return dict(nu=nu, dnu=dnu, nu_phi=nu_phi, V=_volumes(model), r=r_c, T=T, p=model.p_c,
                capacity=dilatancy.dilatancy_capacity(nu, model.p_c, mat, dnu),
                adv_u=dilatancy.momentum_advection(nu, A_u),
                adv_E=dilatancy.energy_advection(nu, T * dphi, model.p_c, nu_y))


class FrameTerm(abc.ABC):
    """One term of the dilatant frame's time derivatives (left of M x_t = R), for one balance.

    From the coefficients of :func:`coefficients` at the state linearised
    about (or at the start of a step) a term gives

    * :meth:`mass`: its part of the linearised mass, ``("phi", c)`` for
      c delta phi_t on the rows of its balance, or ``("w", c)`` for
      c delta w with delta w = sigma (Z_i + Z_{i+1}) / (2 r nu) (the face sums Z);
    * :meth:`step`: its value in an implicit Euler step per unit volume, from
      the step's exact change of nu (``change`` = nu - nu_old) and normal velocity ``w``;
    * :meth:`step_jacobian`: the derivative of that value in phi, with
      ``W`` = dw/dphi (dense: w couples each cell to every cell above it).
    """

    balance = "energy"
    name = "frame term"

    @abc.abstractmethod
    def mass(self, co):
        """Its part of the linearised mass: ``("phi", c)`` or ``("w", c)``."""

    @abc.abstractmethod
    def step(self, co, change, w, dt):
        """Its value in an implicit Euler step, per unit volume."""

    @abc.abstractmethod
    def step_jacobian(self, co, nu_phi, W, dt):
        """The derivative of :meth:`step` in phi."""


class DilatancyCapacity(FrameTerm):
    """-(p/nu) nu_t = C_d phi_t: the compression work of grains that dilate at fixed p."""

    name = "dilatancy capacity"

    def mass(self, co):
        return "phi", co["capacity"]

    def step(self, co, change, w, dt):
        return -co["p"] * change / (co["nu"] * dt)

    def step_jacobian(self, co, nu_phi, W, dt):
        return np.diag(-co["p"] * nu_phi / (co["nu"] * dt))


class NormalAdvection(FrameTerm):
    """The terms in w: nu r^-1 (r u)_y w (momentum), [(3/2) nu T_y - (p/nu) nu_y] w (energy)."""

    def __init__(self, balance: str):
        self.balance = balance
        self.key = "adv_u" if balance == "momentum" else "adv_E"
        self.name = f"normal advection ({balance})"

    def mass(self, co):
        return "w", co[self.key]

    def step(self, co, change, w, dt):
        return co[self.key] * w

    def step_jacobian(self, co, nu_phi, W, dt):
        return co[self.key][:, None] * W


#: The dilatant frame's terms, added to the isochoric masses nu u_t and (3/2) nu T phi_t.
DILATANT_TERMS = (DilatancyCapacity(), NormalAdvection("momentum"), NormalAdvection("energy"))


def _bottom_column(model, x) -> np.ndarray:
    """dR/db at x by central differences in the wall's position (the first cells' rows)."""
    b0 = model.bottom_shift
    h = 1e-6 * float(model.half_lo[0])
    set_bottom(model, b0 + h)
    Rp = model.residual(x)
    set_bottom(model, b0 - h)
    Rm = model.residual(x)
    set_bottom(model, b0)
    return (Rp - Rm) / (2.0 * h)


def linearised(model, x, J):
    """(J, M) of the dilatant frame about the steady state x, sparse, with Z and b appended.

    Unknowns [u (n), phi (n), Z (n faces, the lowest first), b]; the rows of
    Z (Z_i - Z_{i+1} - V_i nu_phi,i delta phi_i = 0) and of b (the mass held,
    Z_0 / (r nu)(0) - delta b = 0) carry no mass.
    """
    n = model.n
    co = coefficients(model, x)
    N = 3 * n + 1
    iu, ip, iz, ib = np.arange(n), n + np.arange(n), 2 * n + np.arange(n), 3 * n
    J0 = sp.csr_matrix(J).tocoo()
    rows, cols, vals = list(J0.row), list(J0.col), list(J0.data)
    dRdb = _bottom_column(model, x)
    nz = np.flatnonzero(dRdb)
    rows += nz.tolist()
    cols += [ib] * nz.size
    vals += dRdb[nz].tolist()
    # Z_i - Z_{i+1} - V_i nu_phi_i dphi_i = 0
    rows += iz.tolist() + iz[:-1].tolist() + iz.tolist()
    cols += iz.tolist() + iz[1:].tolist() + ip.tolist()
    vals += [1.0] * n + [-1.0] * (n - 1) + (-co["V"] * co["nu_phi"]).tolist()
    r0 = float(np.sqrt(model.r_f2[0]))
    rows += [ib, ib]
    cols += [iz[0], ib]
    vals += [1.0 / (r0 * co["nu"][0]), -1.0]
    J_aug = sp.csr_matrix((vals, (rows, cols)), shape=(N, N))
    # the isochoric masses, then each term of the frame
    mr = iu.tolist() + ip.tolist()
    mc = iu.tolist() + ip.tolist()
    mv = co["nu"].tolist() + (1.5 * co["nu"] * co["T"]).tolist()
    half = 0.5 / (co["r"] * co["nu"])
    for term in DILATANT_TERMS:
        base = iu if term.balance == "momentum" else ip
        kind, c = term.mass(co)
        if kind == "phi":
            mr += base.tolist()
            mc += ip.tolist()
            mv += c.tolist()
        else:                         # c delta w, delta w = sigma (Z_i + Z_{i+1}) / (2 r nu)
            mr += base.tolist() + base[:-1].tolist()
            mc += iz.tolist() + iz[1:].tolist()
            mv += (c * half).tolist() + (c * half)[:-1].tolist()
    M_aug = sp.csr_matrix((mv, (mr, mc)), shape=(N, N))
    return J_aug, M_aug


# -- physical time ----------------------------------------------------------------------------------

class DilatantStepper:
    """Implicit Euler steps of the dilatant frame with the mass held (see the module docstring).

    :func:`granflow.solvers.transient.stepping.integrate` calls :meth:`start`
    once, :meth:`step` for each trial step and :meth:`accept` for each step
    kept; ``positions`` and ``masses`` record b and the gap's mass at each
    accepted step.
    """

    def __init__(self, model):
        check_frame(model)
        self.model = model
        self.m0 = math.nan
        self.times, self.positions, self.masses = [], [], []

    def start(self, x0, t: float = 0.0) -> None:
        if not hasattr(self.model, "_base_geometry"):
            set_bottom(self.model, self.model.bottom_shift)
        self.m0 = gap_mass(self.model, x0)
        self._record(x0, t)

    def _record(self, x, t) -> None:
        self.times.append(float(t))
        self.positions.append(float(self.model.bottom_shift))
        self.masses.append(gap_mass(self.model, x))

    def accept(self, x, t: float) -> None:
        set_bottom(self.model, bottom_for_mass(self.model, x, self.m0))
        self._record(x, t)

    def _residual(self, x, x_old, dt, co):
        m = self.model
        n = m.n
        set_bottom(m, bottom_for_mass(m, x, self.m0))
        R = m.residual(x)
        _, dnu = closures.nu_from_pressure(m.p_c, np.exp(x[n:2 * n]), m.mat)
        change = co["dnu"] - dnu          # nu - nu_old without cancellation (nu ~ nu_c in the bed)
        Z = np.append(np.cumsum((co["V"] * change)[::-1])[::-1], 0.0)
        w = 0.5 * (Z[:-1] + Z[1:]) / (dt * co["r"] * co["nu"])
        D = np.concatenate((co["nu"] * (x[:n] - x_old[:n]) / dt,
                            1.5 * co["nu"] * co["T"] * (x[n:2 * n] - x_old[n:2 * n]) / dt))
        for term in DILATANT_TERMS:
            block = slice(0, n) if term.balance == "momentum" else slice(n, 2 * n)
            D[block] += term.step(co, change, w, dt)
        return R - D

    def _matrix(self, x, dt, co, J):
        """The dense Newton matrix -dG/dx of a step, equilibrated and factorised."""
        m = self.model
        n = m.n
        nu, dnu = closures.nu_from_pressure(m.p_c, np.exp(x[n:2 * n]), m.mat)
        nu_phi = dilatancy.nu_log_temperature_derivative(nu, m.mat, dnu)
        set_bottom(m, bottom_for_mass(m, x, self.m0))
        A = -J.toarray()
        db = np.zeros(2 * n)                 # db/dphi: the mass held
        db[n:] = co["V"] * nu_phi / (float(np.sqrt(m.r_f2[0])) * nu[0])
        A -= np.outer(_bottom_column(m, x), db)
        W = np.triu(np.ones((n, n)), 1) + 0.5 * np.eye(n)
        W *= (co["V"] * nu_phi)[None, :] / (dt * co["r"] * co["nu"])[:, None]
        A[:n, :n] += np.diag(co["nu"] / dt)
        A[n:, n:] += np.diag(1.5 * co["nu"] * co["T"] / dt)
        for term in DILATANT_TERMS:
            block = slice(0, n) if term.balance == "momentum" else slice(n, 2 * n)
            A[block, n:] += term.step_jacobian(co, nu_phi, W, dt)
        rs = 1.0 / np.maximum(np.max(np.abs(A), axis=1), 1e-300)
        A *= rs[:, None]
        cs = 1.0 / np.maximum(np.max(np.abs(A), axis=0), 1e-300)
        A *= cs[None, :]
        return scipy.linalg.lu_factor(A, check_finite=False), rs, cs

    def step(self, x_old, dt, guess, tol, max_iter, J=None, limit=None):
        """Solve one implicit Euler step by chord Newton; returns (x, converged, iterations, J)."""
        m = self.model
        n = m.n
        b_old = m.bottom_shift
        co = coefficients(m, x_old)
        x = np.asarray(guess, dtype=float).copy()
        try:
            set_bottom(m, bottom_for_mass(m, x, self.m0))
            if J is None:
                J = jacobian(m, x)
            lu, rs, cs = self._matrix(x, dt, co, J)
            last, refreshed = math.inf, False
            for it in range(1, max_iter + 1):
                G = self._residual(x, x_old, dt, co)
                dx = cs * scipy.linalg.lu_solve(lu, rs * G, check_finite=False)
                if not np.all(np.isfinite(dx)):
                    return x, False, it, J
                if limit is not None:
                    dx = limit(m, dx)
                x = x + dx
                scale_u = np.maximum(np.abs(x[:n]), 1e-6 * max(m.V, 1e-6))
                err = max(float(np.max(np.abs(dx[:n]) / scale_u)), float(np.max(np.abs(dx[n:]))))
                if err < tol:
                    return x, True, it, J
                if err > 0.5 * last:
                    if refreshed:
                        return x, False, it, J
                    set_bottom(m, bottom_for_mass(m, x, self.m0))
                    J = jacobian(m, x)
                    lu, rs, cs = self._matrix(x, dt, co, J)
                    refreshed = True
                last = err
            return x, False, max_iter, J
        except (ValueError, np.linalg.LinAlgError, scipy.linalg.LinAlgError):
            return x, False, max_iter, None
        finally:
            set_bottom(m, b_old)


def stepper_for(model):
    """The stepper of the model's frame in physical time (None: the isochoric frame)."""
    if model.mode == "physical" and model.opt.frame == "dilatant":
        return DilatantStepper(model)
    return None
