"""The sharp-interface model: bed and fast flow as two domains joined at y_I(t).

The same time-dependent equations as the finite-volume model
(:mod:`granflow.solvers.transient.model`), rho_p = d = 1, nu from the
quasi-static normal balance (2) (``closures.nu_from_pressure``):

* momentum, everywhere: nu u_t = r^-2 (r^2 s)_y, s = eta(p, T) u_y;
* energy in the fast flow (y > y_I): (3/2) nu T phi_t = -Q_y + s u_y - Gamma,
  Q = -k T_y, k of Eq. (5), Gamma of (6) with L of (7);
* energy in the bed (y < y_I): (3/2) nu T phi_t = -Q_y - kappa_b T / lambda^2,
  Q = -kappa_b T_y, with kappa_b = -Q_E lambda / T_E uniform over the bed and
  recomputed from the state at every instant: Q_E of Eq. (13)/(25) at the
  interface state (T_E = T_switch(y_I), L_E of Eq. (7) at nu_E, T_E and the
  interface shear rate s(y_I)/eta(p_E, T_E), or L of (16) with
  ``interface_L="bed"``); with ``bed_response="frozen"`` it is held at its
  value in the state linearised about (:attr:`SharpModel.frozen_kappa`).
  With phi = ln T and kappa_b uniform the bed
  equation reads (3/2) nu phi_t = kappa_b (phi_yy + phi_y^2 - 1/lambda^2).

These are the masses of the isochoric frame (the default); the dilatant
frame's mass matrix and its extra unknown are added in :mod:`~granflow.solvers.sharp.frames`.

Here the switch is a sharp interface y_I(t), an unknown of the problem, where
T = T_switch(y_I) from both sides, and u, s and Q are continuous. The moving
wall: the slip (11), u(h) + u_B = V (``drive="velocity"``) or s(h) = S
(``drive="stress"``), and Q(h) = -Q_B of (12) with L_h of (7) at the wall. The
fixed wall: u = 0 and T' = T / lambda (``bottom="bed"``) or Q = 0
(``"adiabatic"``). Without fast flow (delta = 0) the bed reaches the moving
wall and T_E, L_E are taken at the wall, as in the finite-volume model.

Discretisation: Chebyshev collocation on the subdomains of a
:class:`~granflow.solvers.sharp.grid.Layout`; the equations hold at interior
nodes; the ends of each subdomain carry the boundary, junction and interface
conditions instead (algebraic rows, no mass). Energy rows are divided by T
(so their mass is (3/2) nu), which keeps rows O(1) where T spans fifteen
decades. :meth:`SharpModel.residual` takes a batch of states (columns) at
once, so that the Jacobian is two-sided fourth-order finite differences of
the residual evaluated in four batched calls, the unknowns that share no row
(:meth:`SharpModel.pattern`) stepped together.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ...physics import boundary, closures
from ...scenes.base import Scene
from ...scenes.boundaries import DRIVES, THERMAL_CONDITIONS, check_layout
from ..linalg.fd_jacobian import column_colours
from .grid import Layout

__all__ = ["SharpModel", "BOTTOM_CONDITIONS", "FREE"]

#: Conditions at the fixed wall y = 0 (those of the scene's fixed wall).
BOTTOM_CONDITIONS = THERMAL_CONDITIONS
#: What the extra unknown is: the interface position, or V with y_I held.
FREE = ("y_I", "V")

_L_MIN = 1e-12            # guard on L as in the finite-volume model
_FD_REL = 1e-3            # finite-difference step, relative to each unknown's scale


class SharpModel:
    """Collocation residual, masses and Jacobian of the sharp-interface model.

    Parameters
    ----------
    scene : Scene
        Planar or annular scene (its material and options enter through the
        physics functions).
    layout : Layout
        The subdomains (:func:`~granflow.solvers.sharp.grid.build_layout`).
    drive : {"velocity", "stress"}
        Wall held at ``V`` or at the shear stress ``S``.
    free : {"y_I", "V"}
        With fast flow: the extra unknown is y_I (the time-dependent problem)
        or V with y_I held at ``layout.yI0`` (a steady solve with delta
        prescribed, regular at a fold); ignored without fast flow.
    V, S : float
        Wall velocity (velocity drive) or wall stress (stress drive).
    bottom : {"bed", "adiabatic"}
        Condition at y = 0.
    scales : dict
        Positive scales u, S, Q that make the algebraic rows O(1).
    """

    def __init__(self, scene: Scene, layout: Layout, *, drive: str = "velocity", free: str = "y_I",
                 V: float | None = None, S: float | None = None, bottom: str = "bed",
                 scales: dict | None = None):
        if drive not in DRIVES:
            raise ValueError(f"drive = {drive!r} is not allowed: choose one of {DRIVES}")
        if free not in FREE:
            raise ValueError(f"free = {free!r} is not allowed: choose one of {FREE}")
        if bottom not in BOTTOM_CONDITIONS:
            raise ValueError(f"bottom = {bottom!r} is not allowed: choose one of {BOTTOM_CONDITIONS}")
        if free == "V" and drive != "velocity":
            raise ValueError("free = 'V' needs drive = 'velocity'")
        if drive == "stress" and S is None:
            raise ValueError("drive = 'stress' needs the wall stress S")
        check_layout(scene, "sharp")
        self.scene, self.layout = scene, layout
        self.mat, self.opt = scene.material, scene.options
        self.drive, self.free, self.bottom = drive, free, bottom
        self.V = float(scene.V if V is None else V)
        self.S = None if S is None else float(S)
        self.h = scene.h
        self.lam = scene.decay_length
        self.bed_L = scene.bed_L
        sc = dict(u=max(self.V, 1e-12), S=1.0, Q=1.0)
        sc.update(scales or {})
        self.sc = sc
        self.n = layout.size
        self.iff = layout.first_fast
        self._groups = _runs(layout)
        #: kappa_b held fixed (``bed_response="frozen"``,
        #: :func:`~granflow.solvers.sharp.frames.freeze_bed`); None: from the state
        self.frozen_kappa: float | None = None

    # ------------------------------------------------------------------ residual
    def _interface(self, X):
        """(y_I, V) per column."""
        m = X.shape[1]
        if not self.layout.has_interface:
            return np.full(m, self.layout.yI0), np.full(m, self.V)
        if self.free == "y_I":
            return X[-1], np.full(m, self.V)
        return np.full(m, self.layout.yI0), X[-1]

    def _group_fields(self, X, yI):
        """The fields of each run of like subdomains (same kind and degree), stacked: (g, N + 1, m).

        Every operation is that of one subdomain, applied to the run at once
        (the per-call overhead of a few dozen array operations, not of each
        subdomain, is what a residual of a few hundred unknowns costs).
        """
        sc, mat = self.scene, self.mat
        m = X.shape[1]
        out = []
        for g in self._groups:
            Xg = X[g.start:g.stop].reshape(g.count, 2, g.size, m)
            u, ph = Xg[:, 0], Xg[:, 1]
            a = g.a0[:, None] + g.a1[:, None] * yI[None, :]
            b = g.b0[:, None] + g.b1[:, None] * yI[None, :]
            Ld = (b - a)[:, None, :]
            y = g.alpha[:, :, None] + g.beta[:, :, None] * yI[None, None, :]
            T = np.exp(ph)
            p = sc.pressure(y)
            du = (g.Dxi @ u) / Ld
            dph = (g.Dxi @ ph) / Ld
            eta = closures.viscosity(p, T, mat)
            s = eta * du
            r2 = sc.radius(y) ** 2
            f = dict(u=u, ph=ph, T=T, p=p, du=du, dph=dph, s=s, y=y, r2=r2)
            f["Ru"] = (g.Dxi @ (r2 * s)) / Ld / r2
            if g.kind == "fast":
                n2g = closures.nu2g0_from_pressure(p, T, mat)
                k = closures.conductivity(n2g, T, mat)
                Q = -k * T * dph
                nu, _ = closures.nu_from_pressure(p, T, mat)
                Lc = np.maximum(closures.correlation_length(nu, T, du, mat, self.opt), _L_MIN)
                G = closures.dissipation(n2g, T, Lc, mat)
                f["Q"] = Q
                f["RE"] = (-(g.Dxi @ Q) / Ld + s * du - G) / T
            else:
                f["d2ph"] = (g.D2xi @ ph) / Ld ** 2
            out.append(f)
        return out

    def _domain_fields(self, X, yI, groups=None):
        """The fields of each subdomain (dicts of (N + 1, m) arrays, views of the stacked ones)."""
        groups = self._group_fields(X, yI) if groups is None else groups
        return [{k: v[j] for k, v in f.items()} for g, f in zip(self._groups, groups)
                for j in range(g.count)]

    def _wall(self, top):
        """Wall stress, slip, L_h, T_h, nu_h at y = h from the top node of the top domain."""
        mat = self.mat
        T_h = top["T"][-1]
        p_h = top["p"][-1]
        S_h = top["s"][-1]
        du_h = top["du"][-1]
        nu_h, _ = closures.nu_from_pressure(p_h, T_h, mat)
        L_h = np.maximum(closures.correlation_length(nu_h, T_h, du_h, mat, self.opt), _L_MIN)
        u_B = boundary.wall_slip(S_h, T_h, mat)
        return dict(T=T_h, p=p_h, S=S_h, L=L_h, u_B=u_B)

    def bed_conductivity(self, fields, yI):
        """kappa_b per column, with T_E and L_E (at the interface, or at the wall)."""
        sc, mat, opt = self.scene, self.mat, self.opt
        if self.layout.has_interface:
            T_E = sc.switch_temperature(yI)
            p_E = sc.pressure(yI)
            if opt.interface_L == "bed":
                L_E = np.full_like(T_E, self.bed_L)
            else:
                s_E = fields[self.iff]["s"][0]
                du_E = s_E / closures.viscosity(p_E, T_E, mat)
                L_E = np.maximum(closures.correlation_length(mat.nu_E, T_E, du_E, mat, opt), _L_MIN)
        else:
            w = self._wall(fields[-1])
            T_E, p_E = w["T"], w["p"]
            L_E = w["L"] if opt.interface_L == "fast" else np.full_like(T_E, self.bed_L)
        if self.frozen_kappa is not None:       # held at its value in the state perturbed
            return np.full_like(T_E, self.frozen_kappa), T_E, L_E
        Q_E = boundary.bed_energy_flux(p_E, T_E, L_E, mat, opt)
        return -Q_E * self.lam / T_E, T_E, L_E

    def residual(self, X) -> np.ndarray:
        """Residual of every row; ``X`` is one state (n,) or a batch (n, m) of columns."""
        X = np.asarray(X, dtype=float)
        single = X.ndim == 1
        X = X.reshape(self.n, -1)
        lay, lam, sc = self.layout, self.lam, self.sc
        yI, V = self._interface(X)
        G = self._group_fields(X, yI)
        F = self._domain_fields(X, yI, G)
        kappa, T_E, _ = self.bed_conductivity(F, yI)
        R = np.zeros_like(X)
        for g, f in zip(self._groups, G):
            Rg = R[g.start:g.stop].reshape(g.count, 2, g.size, -1)
            Rg[:, 0, 1:-1] = f["Ru"][:, 1:-1]
            if g.kind == "fast":
                Rg[:, 1, 1:-1] = f["RE"][:, 1:-1]
            else:
                Rg[:, 1, 1:-1] = kappa * (f["d2ph"][:, 1:-1] + f["dph"][:, 1:-1] ** 2
                                          - 1.0 / lam ** 2)
                Q = -kappa * f["T"] * f["dph"]
                for j in range(g.count):
                    F[g.first + j]["Q"] = Q[j]
        # fixed wall y = 0
        b0 = F[0]
        R[lay.u_slice(0)][0] = b0["u"][0] / sc["u"]
        slope0 = 1.0 / lam if self.bottom == "bed" else 0.0
        R[lay.phi_slice(0)][0] = (b0["dph"][0] - slope0) * lam
        # junctions and the interface
        for i in range(len(lay.domains) - 1):
            lo, hi = F[i], F[i + 1]
            ul, pl = lay.u_slice(i), lay.phi_slice(i)
            uh, ph = lay.u_slice(i + 1), lay.phi_slice(i + 1)
            R[ul][-1] = (lo["u"][-1] - hi["u"][0]) / sc["u"]
            R[uh][0] = (lo["s"][-1] - hi["s"][0]) / sc["S"]
            if lay.domains[i].kind == lay.domains[i + 1].kind:
                # same closures on both sides: T and Q continuous <=> T and T' continuous
                R[pl][-1] = lo["ph"][-1] - hi["ph"][0]
                R[ph][0] = (lo["dph"][-1] - hi["dph"][0]) * lam
            else:                         # bed below, fast above: nu = nu_E on both sides
                lnTE = np.log(T_E)
                R[pl][-1] = lo["ph"][-1] - lnTE
                R[-1] = hi["ph"][0] - lnTE
                R[ph][0] = (lo["Q"][-1] - hi["Q"][0]) / sc["Q"]
        # moving wall y = h
        top = F[-1]
        w = self._wall(top)
        ut, pt = lay.u_slice(len(lay.domains) - 1), lay.phi_slice(len(lay.domains) - 1)
        if self.drive == "velocity":
            R[ut][-1] = (top["u"][-1] + w["u_B"] - V) / sc["u"]
        else:
            R[ut][-1] = (w["S"] - self.S) / sc["S"]
        Q_B = boundary.wall_energy_flux(w["S"], w["u_B"], w["T"], w["L"], self.mat)
        R[pt][-1] = (top["Q"][-1] + Q_B) / sc["Q"]
        return R[:, 0] if single else R

    # ------------------------------------------------------------------ linearisation
    def _at(self, x):
        """A state as an array, the layout and the interface height y_I of the state."""
        x = np.asarray(x, dtype=float)
        yI, _ = self._interface(x.reshape(self.n, 1))
        return x, self.layout, yI

    def mass(self, x) -> np.ndarray:
        """Physical masses of the rows: nu (momentum), (3/2) nu (energy / T); 0 for conditions."""
        x, lay, yI = self._at(x)
        m = np.zeros(self.n)
        for i, d in enumerate(lay.domains):
            y = d.nodes(yI[0])
            T = np.exp(x[lay.phi_slice(i)])
            nu, _ = closures.nu_from_pressure(self.scene.pressure(y), T, self.mat)
            mu = np.zeros(d.size)
            mu[1:-1] = nu[1:-1]
            m[lay.u_slice(i)] = mu
            m[lay.phi_slice(i)] = 1.5 * mu
        return m

    def steps(self, x) -> np.ndarray:
        """Finite-difference step of each unknown."""
        x, lay, yI = self._at(x)
        h = np.full(self.n, _FD_REL)
        for i, d in enumerate(lay.domains):
            us = lay.u_slice(i)
            if d.kind == "fast" or (i == len(lay.domains) - 1 and not lay.has_interface):
                # u enters the fast closures and the wall through u' (L, Gamma, kappa_b, S): a
                # step of u_j may change u' at any node by at most _FD_REL of its smallest value
                a, b = d.ends(yI[0])
                du_min = float(np.min(np.abs(d.Dxi @ x[us]))) / (b - a)
                col = np.max(np.abs(d.Dxi), axis=0) / (b - a)
                h[us] = _FD_REL * np.maximum(du_min, 1e-8 * self.sc["u"] / (b - a)) / col
            else:                  # the bed equations below the top are linear in u
                h[us] = _FD_REL * np.maximum(np.abs(x[us]), 1e-8 * self.sc["u"])
        if lay.has_interface:
            if self.free == "y_I":
                h[-1] = _FD_REL * min(self.h - x[-1], self.lam)
            else:
                h[-1] = _FD_REL * max(abs(x[-1]), 1e-8)
        return h

    def pattern(self) -> np.ndarray:
        """Which rows depend on which unknowns (bool, n x n): the Jacobian's nonzero structure.

        A domain's rows depend on its own unknowns; its last two rows (the
        junction's continuity of u and of phi) on the next domain's, the
        first two of the next domain (continuity of s and Q, or phi') on its
        own. kappa_b couples every bed row to the state it is evaluated in:
        the lowest fast domain (T_E, L_E at the interface) or, without fast
        flow, the top domain (the wall). The extra unknown (y_I moves every
        node; V enters the wall's row) reaches every row; the extra row,
        T(y_I) = T_switch(y_I) from above, reads the lowest fast domain.
        """
        key = (tuple((d.kind, d.N) for d in self.layout.domains), self.layout.has_interface)
        return _pattern(key).copy()

    def jacobian(self, x, *, coloured: bool = True) -> np.ndarray:
        """dR/dx by fourth-order central differences, all columns in one batched call.

        With ``coloured`` (default) the unknowns that share no row
        (:meth:`pattern`, greedy colouring) are stepped together, so the
        batch has one column per colour (about a third of the unknowns)
        instead of one per unknown; the entries are the same differences of
        the same residuals (the rows see one stepped unknown each).
        ``coloured=False`` steps every unknown on its own (the check of the
        pattern).
        """
        x = np.asarray(x, dtype=float)
        h = self.steps(x)
        xc = x[:, None]
        if coloured:
            key = (tuple((d.kind, d.N) for d in self.layout.domains), self.layout.has_interface)
            colour = _colours(key)
            H = np.zeros((self.n, int(colour.max()) + 1))
            H[np.arange(self.n), colour] = h
        else:
            H = np.diag(h)
        with np.errstate(all="ignore"):
            R1 = self.residual(xc + H) - self.residual(xc - H)
            R2 = self.residual(xc + 2 * H) - self.residual(xc - 2 * H)
        D = (8.0 * R1 - R2) / 12.0
        if not coloured:
            return D / h[None, :]
        rows, cols = _nonzero(key)
        J = np.zeros((self.n, self.n))
        J[rows, cols] = D[rows, colour[cols]] / h[cols]
        return J

    def node_slopes(self, x) -> np.ndarray:
        """d(u, phi)/dy at every node (the base-state slopes, one-sided at subdomain ends)."""
        x, lay, yI = self._at(x)
        out = np.zeros(lay.n_nodes)
        for i, d in enumerate(lay.domains):
            a, b = d.ends(yI[0])
            for sl in (lay.u_slice(i), lay.phi_slice(i)):
                out[sl] = d.Dxi @ x[sl] / (b - a)
        return out

    def eulerian_jacobian(self, x) -> np.ndarray:
        """Jacobian with the y_I column taken at fixed height y instead of fixed xi.

        The nodes move with y_I (y = alpha + beta y_I), so at fixed xi
        du/dt = u_t + u_y beta dy_I/dt: the mass of the mapped system has a
        y_I column. With the change of unknowns x_xi = x_y + beta x_y' eta
        (eta the interface displacement) that column vanishes and the mass is
        the diagonal of :meth:`mass`; the eigenvalues are the same.
        """
        J = self.jacobian(x)
        if self.layout.has_interface and self.free == "y_I":
            c = self.layout.dy_dyI() * self.node_slopes(x)
            J[:, -1] += J[:, :self.layout.n_nodes] @ c
        return J


def _blocks(key):
    """The unknowns of each domain (u then phi) for a layout's (kinds, degrees), has_interface."""
    kinds, has_interface = key
    out, o = [], 0
    for _, N in kinds:
        out.append(np.arange(o, o + 2 * (N + 1)))
        o += 2 * (N + 1)
    return out, o + (1 if has_interface else 0)


@lru_cache(maxsize=64)
def _pattern(key) -> np.ndarray:
    """:meth:`SharpModel.pattern` of a layout given by its (kinds, degrees) and has_interface."""
    kinds, has_interface = key
    idx, n = _blocks(key)
    P = np.zeros((n, n), dtype=bool)
    for i, cols in enumerate(idx):
        P[np.ix_(cols, cols)] = True
        if i + 1 < len(idx):
            m = cols.size // 2
            last = cols[[m - 1, 2 * m - 1]]              # u and phi continuous: read the next domain
            first = idx[i + 1][[0, idx[i + 1].size // 2]]  # s and Q (or phi') continuous: read this one
            P[np.ix_(last, idx[i + 1])] = True
            P[np.ix_(first, cols)] = True
    fast = [i for i, (kind, _) in enumerate(kinds) if kind == "fast"]
    src = fast[0] if has_interface else len(idx) - 1   # where kappa_b is evaluated
    for i, (kind, _) in enumerate(kinds):
        if kind == "bed":
            P[np.ix_(idx[i], idx[src])] = True
    if has_interface:
        P[:, -1] = True
        P[-1, idx[src]] = True
    return P


@lru_cache(maxsize=64)
def _nonzero(key):
    """(rows, columns) of the entries of :func:`_pattern`."""
    return np.nonzero(_pattern(key))


@lru_cache(maxsize=64)
def _colours(key) -> np.ndarray:
    """Colour of each unknown: unknowns of one colour share no row of :func:`_pattern`."""
    return column_colours(_pattern(key))


@dataclass
class _Run:
    """Consecutive subdomains of one kind and degree: their unknowns and node maps, stacked."""

    kind: str
    first: int              # index of the first subdomain of the run
    count: int
    size: int               # N + 1
    start: int              # their unknowns are X[start:stop], domain by domain (u, then phi)
    stop: int
    a0: np.ndarray
    a1: np.ndarray
    b0: np.ndarray
    b1: np.ndarray
    alpha: np.ndarray       # (count, N + 1)
    beta: np.ndarray
    Dxi: np.ndarray
    D2xi: np.ndarray


def _runs(layout: Layout) -> list:
    """The layout's subdomains as runs of like ones (:class:`_Run`)."""
    runs, i = [], 0
    doms = layout.domains
    while i < len(doms):
        j = i
        while j + 1 < len(doms) and (doms[j + 1].kind, doms[j + 1].N) == (doms[i].kind, doms[i].N):
            j += 1
        ds = doms[i:j + 1]
        runs.append(_Run(kind=ds[0].kind, first=i, count=len(ds), size=ds[0].size,
                         start=layout.offsets[i], stop=layout.offsets[j] + 2 * ds[-1].size,
                         a0=np.array([d.a0 for d in ds]), a1=np.array([d.a1 for d in ds]),
                         b0=np.array([d.b0 for d in ds]), b1=np.array([d.b1 for d in ds]),
                         alpha=np.array([d.alpha for d in ds]), beta=np.array([d.beta for d in ds]),
                         Dxi=ds[0].Dxi, D2xi=ds[0].D2xi))
        i = j + 1
    return runs
