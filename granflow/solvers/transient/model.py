"""The discretised physics: cell-centred finite volumes for u and phi = ln T.

Equations (rho_p = d = 1, so rho nu = nu)
-----------------------------------------
Momentum, everywhere (fast flow and bed; Eq. 3 with (2) equals (14)/(26))::

    nu du/dt = r^-2 d/dy (r^2 eta du/dy),   eta = closures.viscosity(p, T)

Energy, in the fast flow (nu < nu_E)::

    (3/2) nu dT/dt = -dQ/dy + s u' - Gamma,   Q = -k T',  k of Eq. (5),  Gamma of (6), L of (7)

Energy, in the bed (nu >= nu_E): a linear equation whose steady form is Eq. (15)::

    (3/2) nu dT/dt = -dQ/dy - kappa_b T / lambda^2,   Q = -kappa_b T',

with a conductivity kappa_b that is uniform over each bed region,
``kappa_b = -Q_E lambda / T_E``, Q_E = boundary.bed_energy_flux(p_E, T_E, L_E)
being the paper's interface flux (13)/(25) at the interface state (T_E the
switch temperature at the interface y_E, L_E per ``options.interface_L``).
In steady state T'' = T/lambda^2 holds in the bed whatever kappa_b is, the
bottom condition T' = T/lambda selects the decaying solution, so the bed
draws -kappa_b T_E / lambda = Q_E from the fast flow: **the energy flux Q is
the conserved quantity across the switch** (one flux per face, shared by the
two cells), it is continuous at y_E, and its value there is (13)/(25). When
the bed reaches the moving wall (no fast flow) T_E is the wall temperature
and L_E the wall's L (Eq. 7 with the wall shear rate, or (16) with
``interface_L="bed"``), the delta -> 0 limit used by the BVP's state without
fast flow; the wall flux (12) then uses the same L.
kappa_b is not lagged: it is recomputed from the state (interface position,
its temperature and shear rate) at every residual evaluation, so the residual
is a function of the state alone, and its dependence on the few cells around
the interface is part of the Jacobian (:func:`.stepping.jacobian`).
nu always follows from the quasi-static normal balance (2),
closures.nu_from_pressure(p(y), T), cancellation-free.

The bed equation is a model of the steady bed, not a physical transient: in
physical time the bed relaxes towards (15) with the physical mass (3/2) rho nu.

Discretisation
--------------
* Unknowns per cell: u_i and phi_i = ln T_i; the flat state vector is
  ``[u_0 .. u_{n-1}, phi_0 .. phi_{n-1}]``.
* Momentum face stress s_f = eta_eff (u_{i+1} - u_i)/(y_{i+1} - y_i): eta_eff
  is the viscosity at T_eff with T_eff^1/2 the logarithmic mean of
  T_i^1/2 and T_{i+1}^1/2, i.e. the exact harmonic average of 1/eta for ln T
  linear between centres; the bed velocity, u' ~ T^1/2, is then exact on coarse cells.
* Energy face flux Q_f = -k_f T_f (phi_{i+1} - phi_i)/(y_{i+1} - y_i) with
  T_f = exp(phi interpolated to the face): exact for exponential T. The bed
  sink integrates T over the cell with the exponential interpolant, so a bed
  profile T = T_E exp(-(y_E - y)/lambda) is an exact discrete steady state on any mesh.
* Switch: D = phi - ln T_switch(y) (D > 0: fast) is interpolated between
  centres; in a segment where it changes sign the crossing y_E is placed where
  the two one-sided slopes of phi carry the same flux (the conductivity jumps
  at nu_E), the face flux is the series combination of the bed part and the
  fast part, and each cell's sources are blended by its fast fraction. delta,
  S and the fluxes therefore vary continuously with the state.
* Moving wall: the slip (11) as a Robin condition, following FiPy's
  documented recipe (express the boundary value through the boundary
  gradient and eliminate it): u_h + l u'_h = V with l = c T_h^1/2 eta_h and a
  second-order one-sided u'_h; S = eta_h u'_h. The wall energy flux (12) with
  T_h extrapolated linearly in phi. Fixed wall: u = 0 and T' = T/lambda
  (``bottom="bed"``, default) or Q = 0 (``bottom="adiabatic"``).
* Only fast or partly fast cells (and faces) evaluate the fast closures (L,
  Gamma, k); p(y), r(y), ln T_switch(y) and all geometric weights are
  computed once per model (so no scene evaluates pressure or gravity terms
  inside a step, and the annular scene has none at all). Measured savings
  (validation/bench_transient.py, planar default case, 40 % fast cells): the
  residual costs about 0.30 ms instead of 0.37 ms with the fast closures
  everywhere; the coloured Jacobian about 5 ms instead of 140 ms column by
  column; reusing the Jacobian for up to three pseudo steps and a warm start
  from a neighbouring solution cut a solve further (numbers in the benchmark).
* A jump of ln T between neighbours beyond 3 (met only far from steady state)
  boosts the face temperature (see ``_steep_factor``), so that a cold cell
  next to a hot one is never cut off; every resolved profile is unaffected.
"""

from __future__ import annotations

import math

import numpy as np

from ...physics import boundary, closures
from ...physics.material import check_range
from ...scenes.base import Scene
from .mesh import DEFAULT_DX_FINE, DEFAULT_GROWTH, TransientMesh, build_mesh

__all__ = ["TransientModel", "BOTTOM_CONDITIONS", "MODES", "DRIVES", "default_mesh"]

#: Names of the conditions at the fixed wall y = 0.
BOTTOM_CONDITIONS = ("bed", "adiabatic")
#: Time-stepping modes.
MODES = ("pseudo", "physical")
#: Ways of driving the moving wall.
DRIVES = ("velocity", "stress")

_L_MIN = 1e-12          # guard: L = 0 (no shear) would make Gamma infinite
_TINY = 1e-300
_STEEP = 3.0            # |jump of ln T| between neighbours beyond which fluxes are boosted


def _sinhc(x):
    """sinh(x)/x, accurate near 0."""
    x = np.asarray(x, dtype=float)
    small = np.abs(x) < 1e-4
    xs = np.where(small, 1.0, x)
    return np.where(small, 1.0 + x * x / 6.0, np.sinh(xs) / xs)


def _log_mean_exp(a, b):
    """Logarithmic mean of e^a and e^b: (e^b - e^a)/(b - a)."""
    return np.exp(0.5 * (a + b)) * _sinhc(0.5 * (b - a))


def _steep_factor(dphi):
    """1 for |dphi| <= _STEEP (exact exponential fluxes), growing like e^(|dphi|/2) beyond.

    For a jump of ln T far larger than any resolved profile has (a cold cell
    next to a hot one, met only on the way to steady state) the face value
    exp(phi_face) of an exponential interpolant would carry almost no flux and
    the cold cell could never warm up; this factor (C^1, and exactly 1 on
    every resolved profile) restores a flux of the order of the hot side's.
    """
    z = np.maximum(np.abs(dphi) - _STEEP, 0.0)
    return np.cosh(0.5 * z) ** 2


def default_fine_depth(scene: Scene) -> float:
    """Depth of the fine zone when no estimate of delta is known (covers the paper's ranges)."""
    return float(min(scene.h, max(8.0, 4.0 * scene.V + 6.0)))


def default_mesh(scene: Scene, n_cells: int | None = None, fine_depth: float | None = None,
                 dx_fine: float | None = None, growth: float = DEFAULT_GROWTH,
                 dx_max: float | None = None) -> TransientMesh:
    """The default mesh of a scene.

    ``n_cells`` (if given) sets ``dx_fine`` so that the fine zone alone holds
    about ``n_cells`` cells (the coarse bed adds a few dozen).
    """
    depth = default_fine_depth(scene) if fine_depth is None else float(fine_depth)
    depth = min(depth, scene.h)
    if dx_fine is None:
        if n_cells is not None:
            n = int(check_range("n_cells", n_cells, 4, 1e6, low_open=False, high_open=False))
            dx_fine = min(depth / n, 1.0)
        else:
            dx_fine = DEFAULT_DX_FINE
    return build_mesh(scene.h, depth, dx_fine=dx_fine, growth=growth,
                      dx_max=scene.decay_length if dx_max is None else dx_max)


class TransientModel:
    """Discretised momentum and energy equations of one scene on a FiPy mesh.

    Parameters
    ----------
    scene : Scene
        Planar or annular scene.
    mesh_or_n_cells : TransientMesh, fipy.Grid1D, int or None
        A mesh, or the number of fine cells of the default mesh (None: default).
    mode : {"pseudo", "physical"}
        Which mass :meth:`time_mass` returns: the physical one (rho nu,
        (3/2) rho nu dT/dphi) or the pseudo-time one (each equation scaled by
        its own flux magnitude, i.e. local time steps).
    bottom : {"bed", "adiabatic"}
        Condition at y = 0: T' = T/lambda (consistent with the semi-infinite
        bed, default) or zero energy flux.
    fine_depth : float, optional
        Depth of the fine zone of the default mesh.
    drive : {"velocity", "stress"}
        How the moving wall is driven: at the scene's velocity V with the slip
        (11) (the paper's case, default), or by a prescribed wall shear stress
        ``S`` (a slider pulled by a given force): then eta u'(h) = S and the
        wall velocity V = u(h) + u_B is an outcome (``profiles(...)["V"]``).
    S : float
        The wall stress for ``drive="stress"``, in (0, 10).
    """

    def __init__(self, scene: Scene, mesh_or_n_cells=None, mode: str = "pseudo",
                 bottom: str = "bed", fine_depth: float | None = None,
                 drive: str = "velocity", S: float | None = None):
        if not isinstance(scene, Scene):
            raise ValueError(f"scene must be a granflow Scene, got {type(scene).__name__}")
        if mode not in MODES:
            raise ValueError(f"mode = {mode!r} is not allowed: choose one of {MODES}")
        if bottom not in BOTTOM_CONDITIONS:
            raise ValueError(f"bottom = {bottom!r} is not allowed: choose one of {BOTTOM_CONDITIONS}")
        if drive not in DRIVES:
            raise ValueError(f"drive = {drive!r} is not allowed: choose one of {DRIVES}")
        if drive == "stress":
            if S is None:
                raise ValueError("drive = 'stress' needs the wall stress S")
            S = check_range("S", S, 0.0, 10.0)
        self.scene = scene
        self.mode = mode
        self.bottom = bottom
        self.drive = drive
        self.S_drive = S
        m = mesh_or_n_cells
        if isinstance(m, TransientMesh):
            mesh = m
        elif m is None or isinstance(m, (int, np.integer)):
            mesh = default_mesh(scene, n_cells=m, fine_depth=fine_depth)
        elif hasattr(m, "cellVolumes"):           # a FiPy Grid1D
            mesh = TransientMesh(np.asarray(m.cellVolumes, dtype=float), scene.h, DEFAULT_DX_FINE)
        else:
            raise ValueError("mesh_or_n_cells must be a TransientMesh, a fipy Grid1D, an int or None, "
                             f"got {type(m).__name__}")
        if abs(mesh.h - scene.h) > 1e-9 * scene.h:
            raise ValueError(f"mesh length {mesh.h:g} differs from the gap h = {scene.h:g}")
        self.mesh = mesh
        self._setup()

    # ------------------------------------------------------------------ set-up
    def _setup(self) -> None:
        sc, mat, me = self.scene, self.scene.material, self.mesh
        self.mat = mat
        self.opt = sc.options
        self.n = me.n_cells
        self.h = sc.h
        self.V = sc.V
        self.lam = sc.decay_length
        self.bed_L = sc.bed_L
        yc, yf, dx = me.yc, me.yf, me.dx
        self.yc, self.yf, self.dx = yc, yf, dx
        self.yn = np.append(yc, sc.h)                    # nodes: centres and the wall
        self.dyn = np.diff(self.yn)                      # segment lengths (n)
        # scene fields, computed once
        self.p_c = np.asarray(sc.pressure(yc), dtype=float)
        self.p_f = np.asarray(sc.pressure(yf), dtype=float)
        self.p_h = float(self.p_f[-1])
        self.r_c2 = np.asarray(sc.radius(yc), dtype=float) ** 2
        self.r_f2 = np.asarray(sc.radius(yf), dtype=float) ** 2
        self.phisw_n = np.log(np.asarray(sc.switch_temperature(self.yn), dtype=float))
        # slope of ln T_switch per segment (zero in the annular scene)
        self.sigma_n = np.diff(self.phisw_n) / self.dyn
        # interpolation weight of each interior face between its two centres
        self.w_face = (yf[1:-1] - yc[:-1]) / (yc[1:] - yc[:-1])
        self.dyc = yc[1:] - yc[:-1]
        # second-order one-sided derivative at y = h from (h, y_{n-1}, y_{n-2})
        self.alpha = _one_sided_weights(sc.h, yc[-1], yc[-2])
        self.c_slip = boundary.slip_coefficient(mat)
        self.nu_E = mat.nu_E
        self.dnu_E = mat.nu_c - mat.nu_E
        self.n2g_E = float(closures.nu2g0(self.nu_E, mat.nu_c, self.dnu_E))
        self.counters = dict(residual_calls=0, fast_cells=0, cells=0)
        # benchmark switch: evaluate the fast closures in every cell (the skip it measures)
        self._fast_everywhere = False

    @property
    def size(self) -> int:
        """Length of the state vector (2 n)."""
        return 2 * self.n

    def split(self, state):
        x = np.asarray(state, dtype=float)
        return x[: self.n], x[self.n:]

    # ------------------------------------------------------------------ states
    def rest_state(self, T_scale: float = 0.5) -> np.ndarray:
        """Grains at rest, T a bed profile just below the switch temperature at the wall."""
        phi = (math.log(T_scale) + self.phisw_n[-1] - (self.h - self.yc) / self.lam)
        return np.concatenate((np.zeros(self.n), phi))

    def state_from_profiles(self, y, u, T) -> np.ndarray:
        """Interpolate profiles (u linearly, ln T linearly) onto the cell centres."""
        y = np.asarray(y, dtype=float)
        order = np.argsort(y, kind="stable")
        y, u, T = y[order], np.asarray(u, float)[order], np.asarray(T, float)[order]
        uc = np.interp(self.yc, y, u)
        phic = np.interp(self.yc, y, np.log(T))
        return np.concatenate((uc, phic))

    # ------------------------------------------------------------------ core
    def evaluate(self, state, full: bool = False) -> dict:
        """All discrete quantities at a state (fluxes, sources, residual, interface...)."""
        n = self.n
        mat, opt = self.mat, self.opt
        u, phi = self.split(state)
        self.counters["residual_calls"] += 1
        T = np.exp(phi)
        # ---- wall values (y = h)
        phi_h = phi[-1] + (self.h - self.yc[-1]) * (phi[-1] - phi[-2]) / self.dyc[-1]
        T_h = math.exp(phi_h)
        eta_h = float(closures.viscosity(self.p_h, T_h, mat))
        ell = self.c_slip * math.sqrt(T_h) * eta_h
        a0, a1, a2 = self.alpha
        if self.drive == "velocity":
            # slip (11) as a Robin condition: u_h + ell u'_h = V
            u_h = (self.V - ell * (a1 * u[-1] + a2 * u[-2])) / (1.0 + ell * a0)
            du_h = a0 * u_h + a1 * u[-1] + a2 * u[-2]
            S = eta_h * du_h
        else:
            # prescribed stress: eta_h u'_h = S (Neumann); V = u_h + u_B is an outcome
            S = self.S_drive
            du_h = S / eta_h
            u_h = (du_h - a1 * u[-1] - a2 * u[-2]) / a0
        u_B = float(boundary.wall_slip(S, T_h, mat))
        nu_h, _ = closures.nu_from_pressure(self.p_h, T_h, mat)
        D = phi - self.phisw_n[:-1]
        D_h = phi_h - self.phisw_n[-1]
        # Eq. (7) at the wall, also when the bed reaches it: the delta -> 0 limit of the
        # fast-flow wall condition (as in the BVP's state without fast flow)
        L_h = max(float(closures.correlation_length(nu_h, T_h, du_h, mat, opt)), _L_MIN)
        Q_B = float(boundary.wall_energy_flux(S, u_B, T_h, L_h, mat))
        # ---- bottom values (y = 0)
        slope0 = 1.0 / self.lam if self.bottom == "bed" else 0.0
        phi_0 = phi[0] - self.yc[0] * slope0
        # ---- momentum fluxes F = r^2 s at faces
        phi_face = phi[:-1] + self.w_face * (phi[1:] - phi[:-1])
        sqT_eff = _log_mean_exp(0.5 * phi[:-1], 0.5 * phi[1:])
        eta_f = closures.viscosity(self.p_f[1:-1], sqT_eff ** 2, mat)
        s_f = eta_f * (u[1:] - u[:-1]) / self.dyc
        sqT0_eff = float(_log_mean_exp(0.5 * phi_0, 0.5 * phi[0]))
        s_0 = float(closures.viscosity(self.p_f[0], sqT0_eff ** 2, mat)) * u[0] / self.yc[0]
        F = np.empty(n + 1)
        F[0] = self.r_f2[0] * s_0
        F[1:-1] = self.r_f2[1:-1] * s_f
        F[-1] = self.r_f2[-1] * S
        R_u = (F[1:] - F[:-1]) / (self.r_c2 * self.dx)
        # ---- switch: crossings between nodes (centres + wall)
        Dn = np.append(D, D_h)
        fastn = Dn > 0
        seg_cross = np.nonzero(fastn[:-1] != fastn[1:])[0]      # segment k: nodes k, k+1
        # centre stress and shear rate (used by sources and the interface)
        s_c = 0.5 * (F[:-1] + F[1:]) / self.r_c2
        # ---- interfaces and bed conductivity
        crossings = []
        for k in seg_cross:
            crossings.append(self._crossing(int(k), Dn, phi, phi_h, F, up=bool(fastn[k + 1])))
        kappa_wall = None
        kappa_c = np.empty(n)
        # bed region of cell i: the nearest up-crossing above its lower face, else the wall
        ups = [c for c in crossings if c["up"]]
        kappa_c[:] = np.nan
        for c in sorted(ups, key=lambda c: c["yE"]):         # from the bottom up
            sel = (self.yf[:-1] < c["yE"]) & np.isnan(kappa_c)
            kappa_c[sel] = c["kappa"]
        if np.any(np.isnan(kappa_c)):
            # cells above every up-crossing: a bed that reaches the moving wall
            L_w = L_h if opt.interface_L == "fast" else self.bed_L
            Q_w = float(boundary.bed_energy_flux(self.p_h, T_h, L_w, mat, opt))
            kappa_wall = -Q_w * self.lam / T_h
            kappa_c[np.isnan(kappa_c)] = kappa_wall
        # ---- fast fraction of each cell (two half cells)
        # lower half of cell i lies in segment i-1 (cell 0: its own side), upper half in
        # segment i; a half in a segment without a crossing is all fast or all bed
        frac_lo = np.where(fastn[:-1], 1.0, 0.0)
        frac_lo[1:] = np.where(fastn[:-2] & fastn[1:-1], 1.0, 0.0)
        frac_hi = np.where(fastn[:-1] & fastn[1:], 1.0, 0.0)
        for c in crossings:
            k, yE, up = c["k"], c["yE"], c["up"]
            # upper half of cell k: [yc_k, yf_{k+1}]
            a, b = self.yc[k], self.yf[k + 1]
            frac_hi[k] = _fast_part(a, b, yE, up)
            if k + 1 < n:       # lower half of cell k+1: [yf_{k+1}, yc_{k+1}]
                a, b = self.yf[k + 1], self.yc[k + 1]
                frac_lo[k + 1] = _fast_part(a, b, yE, up)
        half_lo = self.yc - self.yf[:-1]
        half_hi = self.yf[1:] - self.yc
        fast_frac = (frac_lo * half_lo + frac_hi * half_hi) / self.dx
        # ---- energy fluxes at faces
        Q = np.empty(n + 1)
        Q[-1] = -Q_B
        T_face = np.exp(phi_face) * _steep_factor(phi[1:] - phi[:-1])
        dphi = (phi[1:] - phi[:-1]) / self.dyc
        fast_face = fastn[:-2] & fastn[1:-1]
        k_face = kappa_c[1:].copy()             # bed on both sides: the region of the upper cell
        jf = np.nonzero(fast_face)[0]           # fast closures only on fast faces
        if jf.size:
            k_face[jf] = closures.conductivity(
                closures.nu2g0_from_pressure(self.p_f[1:-1][jf], T_face[jf], mat), T_face[jf], mat)
        Q[1:-1] = -k_face * T_face * dphi
        for c in crossings:
            k = c["k"]
            if k + 1 < n:
                Q[k + 1] = c["Q_face"](kappa_c[k] if c["up"] else kappa_c[k + 1])
        T0 = math.exp(phi_0)
        if fastn[0]:
            k0 = float(closures.conductivity(closures.nu2g0_from_pressure(self.p_f[0], T0, mat), T0, mat))
        else:
            k0 = kappa_c[0]
        Q[0] = -k0 * T0 * slope0
        # ---- sources
        idx = np.nonzero(fast_frac > 0)[0] if not self._fast_everywhere else np.arange(n)
        P = np.zeros(n)
        G = np.zeros(n)
        self.counters["fast_cells"] += idx.size
        self.counters["cells"] += n
        if idx.size:
            Ti, pi = T[idx], self.p_c[idx]
            eta_i = closures.viscosity(pi, Ti, mat)
            du_i = s_c[idx] / eta_i
            nu_i, _ = closures.nu_from_pressure(pi, Ti, mat)
            L_i = np.maximum(closures.correlation_length(nu_i, Ti, du_i, mat, opt), _L_MIN)
            n2g_i = closures.nu2g0_from_pressure(pi, Ti, mat)
            P[idx] = s_c[idx] * du_i
            G[idx] = closures.dissipation(n2g_i, Ti, L_i, mat)
        # bed sink: integral of T over the cell with the exponential interpolant
        phi_lo = np.empty(n)
        phi_lo[0] = phi_0
        phi_lo[1:] = phi_face
        phi_hi = np.empty(n)
        phi_hi[:-1] = phi_face
        phi_hi[-1] = phi_h
        Tint = half_lo * _log_mean_exp(phi_lo, phi) + half_hi * _log_mean_exp(phi, phi_hi)
        sink = (1.0 - fast_frac) * kappa_c * Tint / (self.lam ** 2 * self.dx)
        src = fast_frac * (P - G) - sink
        R_E = -(Q[1:] - Q[:-1]) / self.dx + src
        out = dict(R_u=R_u, R_E=R_E, F=F, Q=Q, S=S, u_h=u_h, u_B=u_B, T_h=T_h, phi_h=phi_h,
                   nu_h=float(nu_h), Q_B=Q_B, L_h=L_h, crossings=crossings, kappa=kappa_c,
                   kappa_wall=kappa_wall, fast_frac=fast_frac, T=T, P=P, G=G, sink=sink, T0=T0)
        if full:
            out["scale_u"] = (np.abs(F[1:]) + np.abs(F[:-1])) / (self.r_c2 * self.dx)
            out["scale_E"] = ((np.abs(Q[1:]) + np.abs(Q[:-1])) / self.dx
                              + fast_frac * (P + G) + sink)
        return out

    def _crossing(self, k, Dn, phi, phi_h, F, up):
        """Interface in segment k (between node k and k+1): y_E, kappa and the face flux."""
        mat = self.mat
        phin_k = phi[k]
        phin_k1 = phi[k + 1] if k + 1 < self.n else phi_h
        dy = self.dyn[k]
        y0 = self.yn[k]
        sig = self.sigma_n[k]
        Glo = -Dn[k] / dy
        Ghi = Dn[k + 1] / dy
        sgn = 1.0 if up else -1.0
        B, Fh = sgn * Glo, sgn * Ghi           # both >= 0
        theta = B / (B + Fh) if B + Fh > 0 else 0.5
        kappa = None
        ratio = 1.0
        for _ in range(2):                      # fixed count: a smooth function of the state
            yE = y0 + theta * dy
            kappa, k_fast = self._interface_kappa(yE, F)
            ratio = kappa / k_fast               # conductivity jump bed / fast at nu_E
            w_lo, w_hi = (ratio, 1.0) if up else (1.0, ratio)
            aB, wF = w_lo * B, w_hi * Fh
            c = sgn * (w_hi - w_lo) * sig
            bq = aB + wF + c
            disc = max(bq * bq - 4.0 * c * aB, 0.0)
            den = bq + math.sqrt(disc)
            theta = 2.0 * aB / den if den > 0 else 0.5
            theta = min(max(theta, 0.0), 1.0)
        yE = y0 + theta * dy
        kappa_here = kappa

        def Q_face(kappa_bed, k=k, theta=theta, up=up):
            # series combination of the bed part and the fast part of the segment
            if k + 1 >= self.n:
                return math.nan
            yfk = self.yf[k + 1]
            ya, yb = self.yc[k], self.yc[k + 1]
            th_b = theta if up else 1.0 - theta
            th_f = 1.0 - th_b
            if up:
                y_bed = ya + th_b * (yfk - ya)
                y_fast = yb - th_f * (yb - yfk)
            else:
                y_fast = ya + th_f * (yfk - ya)
                y_bed = yb - th_b * (yb - yfk)
            wb = (y_bed - ya) / (yb - ya)
            wf = (y_fast - ya) / (yb - ya)
            boost = float(_steep_factor(phin_k1 - phin_k))
            T_bed = math.exp(phin_k + wb * (phin_k1 - phin_k)) * boost
            T_fast = math.exp(phin_k + wf * (phin_k1 - phin_k)) * boost
            p_fast = self.p_c[k] + wf * (self.p_c[k + 1] - self.p_c[k])
            A_b = kappa_bed * T_bed
            A_f = float(closures.conductivity(closures.nu2g0_from_pressure(p_fast, T_fast, mat),
                                              T_fast, mat)) * T_fast
            res = th_b / A_b + th_f / A_f
            return -(phin_k1 - phin_k) / ((yb - ya) * res)

        return dict(k=k, yE=float(yE), theta=theta, up=up, kappa=kappa_here, ratio=ratio, Q_face=Q_face)

    def _interface_kappa(self, yE, F):
        """Bed conductivity -Q_E lambda / T_E and the fast conductivity (5) at the interface."""
        sc, mat, opt = self.scene, self.mat, self.opt
        T_E = float(sc.switch_temperature(yE))
        p_E = float(sc.pressure(yE))
        if opt.interface_L == "bed":
            L_E = self.bed_L
        else:
            r2 = float(sc.radius(yE)) ** 2
            s_E = float(np.interp(yE, self.yf, F)) / r2
            du_E = s_E / float(closures.viscosity(p_E, T_E, mat))
            L_E = max(float(closures.correlation_length(self.nu_E, T_E, du_E, mat, opt)), _L_MIN)
        Q_E = float(boundary.bed_energy_flux(p_E, T_E, L_E, mat, opt))
        kappa = -Q_E * self.lam / T_E
        k_fast = float(closures.conductivity(closures.nu2g0_from_pressure(p_E, T_E, mat), T_E, mat))
        return kappa, k_fast

    # ------------------------------------------------------------------ public API
    def residual(self, state) -> np.ndarray:
        """Steady residual [R_u, R_E] of the discrete equations (per unit volume).

        ``d(state)/dt = residual(state) / mass(state)`` in physical time.
        """
        ev = self.evaluate(state)
        return np.concatenate((ev["R_u"], ev["R_E"]))

    def mass(self, state) -> np.ndarray:
        """Diagonal of the physical mass matrix: rho nu for u, (3/2) rho nu T for phi = ln T."""
        u, phi = self.split(state)
        T = np.exp(phi)
        nu, _ = closures.nu_from_pressure(self.p_c, T, self.mat)
        return np.concatenate((nu, 1.5 * nu * T))

    def residual_scale(self, state, ev=None) -> np.ndarray:
        """Magnitude of the terms of each cell balance (the unit of the relative residual)."""
        ev = self.evaluate(state, full=True) if ev is None or "scale_u" not in ev else ev
        su, sE = ev["scale_u"], ev["scale_E"]
        su = su + 1e-14 * np.max(su) + _TINY
        sE = sE + 1e-200 * np.max(sE) + _TINY
        return np.concatenate((su, sE))

    def relative_residual(self, state) -> np.ndarray:
        """Residual of each cell balance divided by the magnitude of its terms."""
        ev = self.evaluate(state, full=True)
        R = np.concatenate((ev["R_u"], ev["R_E"]))
        return R / self.residual_scale(state, ev)

    def time_mass(self, state, ev=None) -> np.ndarray:
        """Mass used by the time stepper: physical (mode "physical") or pseudo."""
        if self.mode == "physical":
            return self.mass(state)
        return self.pseudo_mass(state, ev)

    def pseudo_mass(self, state, ev=None) -> np.ndarray:
        """Local-time-step mass: each balance divided by its scale, u measured in V."""
        sc = self.residual_scale(state, ev)
        vs = np.concatenate((np.full(self.n, max(self.V, 1e-6)), np.ones(self.n)))
        return sc / vs

    def interface_height(self, state) -> float:
        """y_E of the crossing nearest the moving wall (h when the wall is in the bed)."""
        ev = self.evaluate(state)
        return _top_interface(ev, self.h)

    def kappa_columns(self, ev) -> np.ndarray:
        """Cells on which the bed conductivities depend (non-local Jacobian columns)."""
        cells = set()
        for c in ev["crossings"]:
            k = c["k"]
            cells.update(range(max(k - 1, 0), min(k + 3, self.n)))
        if ev["kappa_wall"] is not None:
            cells.update((self.n - 2, self.n - 1))
        return np.array(sorted(cells), dtype=int)

    def profiles(self, state, ev=None) -> dict:
        """Profiles on [0, h] (the two walls and the cell centres) and the scalars."""
        ev = self.evaluate(state) if ev is None else ev
        u, phi = self.split(state)
        T = ev["T"]
        y = np.concatenate(([0.0], self.yc, [self.h]))
        uu = np.concatenate(([0.0], u, [ev["u_h"]]))
        TT = np.concatenate(([ev["T0"]], T, [ev["T_h"]]))
        p = np.concatenate(([self.p_f[0]], self.p_c, [self.p_h]))
        nu, _ = closures.nu_from_pressure(p, TT, self.mat)
        Qc = 0.5 * (ev["Q"][1:] + ev["Q"][:-1])
        Q = np.concatenate(([ev["Q"][0]], Qc, [ev["Q"][-1]]))
        yE = _top_interface(ev, self.h)
        return dict(y=y, u=uu, T=TT, nu=nu, Q=Q, delta=self.h - yE, S=ev["S"], u_slip=ev["u_B"],
                    y_E=yE, V=float(ev["u_h"] + ev["u_B"]))

    def interface_flux(self, state) -> dict:
        """Energy flux at the interface nearest the moving wall, both sides, and (13)/(25).

        The flux has a kink at y_E (the conductivity jumps there), so it is
        extrapolated to y_E from each side: from the last bed face with the
        exact bed profile Q ~ exp(y/lambda), and linearly from the first two
        fast faces. ``Q_paper`` is Eq. (13)/(25) at the interface state,
        -kappa_b T_E / lambda.

        Returns
        -------
        dict with y_E, Q_bed, Q_fast, Q_paper, kappa (NaN without an interface).
        """
        ev = self.evaluate(state)
        ups = [c for c in ev["crossings"] if c["up"]]
        if not ups:
            return dict(y_E=self.h, Q_bed=math.nan, Q_fast=math.nan, Q_paper=math.nan, kappa=math.nan)
        c = max(ups, key=lambda c: c["yE"])
        k, yE, Q = c["k"], c["yE"], ev["Q"]
        Q_bed = float(Q[k] * math.exp((yE - self.yf[k]) / self.lam))
        if k + 3 <= self.n:
            y1, y2 = self.yf[k + 2], self.yf[k + 3]
            Q_fast = float(Q[k + 2] + (yE - y1) * (Q[k + 3] - Q[k + 2]) / (y2 - y1))
        else:
            Q_fast = float(Q[-1])
        T_E = float(self.scene.switch_temperature(yE))
        return dict(y_E=yE, Q_bed=Q_bed, Q_fast=Q_fast, Q_paper=-c["kappa"] * T_E / self.lam,
                    kappa=c["kappa"])

    # ------------------------------------------------------------------ time stepping
    def run(self, t_end: float, state0, dt0: float = 1e-3, **kw):
        """Physical-time evolution from ``state0`` to ``t_end`` (implicit, adaptive, bounded).

        See :func:`granflow.solvers.transient.stepping.integrate` for the keywords
        (rtol, max_steps, dt_max, t_eval, callback). Returns ``(times, states, info)``.
        """
        from .stepping import integrate
        return integrate(self, t_end, state0, dt0=dt0, **kw)


def _top_interface(ev, h) -> float:
    ups = [c["yE"] for c in ev["crossings"] if c["up"]]
    if ups:
        return float(max(ups))
    if ev["crossings"]:            # only down crossings: the bed is above a fast zone
        return float(h)
    # no crossing: all bed (delta = 0) or all fast (delta = h)
    return float(h) if ev["fast_frac"][-1] == 0 else 0.0


def _fast_part(a, b, yE, up):
    """Fraction of [a, b] that is fast when the crossing is at yE (fast above it if up)."""
    if b <= a:
        return 0.0
    if up:
        return min(max((b - max(a, yE)) / (b - a), 0.0), 1.0)
    return min(max((min(b, yE) - a) / (b - a), 0.0), 1.0)


def _one_sided_weights(x0, x1, x2):
    """Weights (a0, a1, a2) with f'(x0) = a0 f(x0) + a1 f(x1) + a2 f(x2) (quadratic fit)."""
    d1, d2 = x1 - x0, x2 - x0
    a1 = d2 / (d1 * (d2 - d1))
    a2 = -d1 / (d2 * (d2 - d1))
    a0 = -(a1 + a2)
    return float(a0), float(a1), float(a2)
