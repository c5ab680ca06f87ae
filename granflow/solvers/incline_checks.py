"""Checks of a steady flow down an incline: the node identities and the global energy balances.

For a steady, fully developed flow the momentum balances make s = p tan(theta)
at every depth, and then (2) and (3) make u'/T^1/2 = 5 pi^1/2 (1 + e)
tan(theta) / (4 J) (:func:`node_checks`). Integrated over the layer, the
fluctuation energy balance (4) with Q(H) = 0 gives

    Q(0) + int (s u' - Gamma) dy = 0,          Q(0) = Q_B of the base, Eq. (12),

and the mean-flow energy, with s(0) u(0) the work of the base's stress on the
slip, gives the work of gravity

    int nu sin(theta) u dy = int Gamma dy + D_base,   D_base = s u_B - Q_B

(the collisional dissipation plus the base's, :func:`energy_balance`).

Both results are checked from what each method computes, not from the
profiles of the result alone: the BVP's collocation interpolant integrated by
Gauss-Legendre quadrature on each mesh interval, with production and
dissipation recomputed from the closures at the interpolated state and the
base flux from the base's formulas (closes to about the BVP's tolerance); the
finite-volume model's own cell sources and face fluxes (its discrete balance
closes to the solver's tolerance; the work of gravity, whose discrete form is
not a telescoping sum, to the discretisation error).
"""

from __future__ import annotations

import math

import numpy as np

from ..physics import closures
from ..physics.incline import shear_rate_ratio
from ..scenes.boundaries import has_free_surface
from .bvp.incline_problem import InclineProblem
from .result import SteadyState

__all__ = ["node_checks", "energy_balance"]

#: Gauss-Legendre points per collocation interval.
_GAUSS = 6


def _check(res: SteadyState) -> None:
    if not isinstance(res, SteadyState) or not has_free_surface(res.scene):
        raise ValueError("these checks take a SteadyState of a scene with a free surface (the incline)")
    if not res.success:
        raise ValueError(f"the result did not converge ({res.message}): nothing to check")


def _transient_model(res: SteadyState):
    from .transient import TransientModel, default_mesh
    info = res.info
    mesh = default_mesh(res.scene, fine_depth=info["fine_depth"], dx_fine=info["dx_fine"])
    model = TransientModel(res.scene, mesh)
    state = np.asarray(info["state"], dtype=float)
    return model, state, model.evaluate(state)


def node_checks(res: SteadyState) -> dict:
    """The largest relative deviations of s/p from tan(theta) and of u'/T^1/2 from its closed form.

    BVP: at every collocation node below the surface (where s = p = 0), s
    and p from (3) and (2) at the node's nu and T and its u' (the
    collocation's dy/dsigma and du/dsigma). Transient: on every face below
    the surface, s the momentum flux, p the solved pressure there, u' the
    face difference and T^1/2 the face value of the stress term (the
    logarithmic mean of the two nodes' T^1/2).

    Returns
    -------
    dict with ``stress_ratio`` and ``shear_rate`` (max relative deviations),
    ``n`` (nodes or faces checked) and the expected values ``tan_theta`` and ``ratio``.
    """
    _check(res)
    sc, mat = res.scene, res.scene.material
    ratio = float(shear_rate_ratio(math.radians(sc.theta), mat))
    if res.method == "bvp":
        sol = res.info["solution"]
        sigma, Y, yp, P = sol["sigma"], sol["Y"], sol["yp"], sol["P"]
        keep = sigma > 0
        p = P * sigma[keep] ** 2
        T = np.exp(Y[2, keep])
        du = yp[1, keep] / yp[0, keep]
        nu, dnu = closures.nu_from_pressure(p, T, mat)
        s = closures.shear_stress(nu, T, du, mat, dnu)
        p2 = closures.pressure(nu, T, mat, dnu)
        d_ratio = s / p2 / sc.slope - 1.0
        d_rate = du / np.sqrt(T) / ratio - 1.0
    else:
        from .transient.discrete import log_mean_exp
        model, state, ev = _transient_model(res)
        n = model.n
        u, phi = state[:n], state[n: 2 * n]
        s_f, p_f = ev.F[1:-1] / model.r_f2[1:-1], model.p_f[1:-1]
        du = (u[1:] - u[:-1]) / model.dyc
        sqT = log_mean_exp(0.5 * phi[:-1], 0.5 * phi[1:])
        d_ratio = np.append(s_f / p_f, ev.F[0] / (model.r_f2[0] * model.p_f[0])) / sc.slope - 1.0
        d_rate = du / sqT / ratio - 1.0
    return dict(stress_ratio=float(np.max(np.abs(d_ratio))), shear_rate=float(np.max(np.abs(d_rate))),
                n=int(d_rate.size), tan_theta=sc.slope, ratio=ratio)


def energy_balance(res: SteadyState) -> dict:
    """The global balances of fluctuation energy and of the work of gravity.

    Returns
    -------
    dict
        base_flux Q(0) (= Q_B, the energy the base supplies), production and
        dissipation (integrals of s u' and Gamma over the layer), imbalance =
        (Q(0) + production - dissipation) / dissipation; gravity_work (int nu
        sin(theta) u dy), base_dissipation (s u_B - Q_B) and work_imbalance =
        (gravity_work - dissipation - base_dissipation) / gravity_work.
    """
    _check(res)
    sc = res.scene
    sin = math.sin(math.radians(sc.theta))
    if res.method == "bvp":
        prob = InclineProblem(sc)
        sol = res.info["solution"]
        sigma, Y, yp, P = sol["sigma"], sol["Y"], sol["yp"], sol["P"]
        spl = prob.spline(sigma, Y, yp)
        xg, wg = np.polynomial.legendre.leggauss(_GAUSS)
        a, b = sigma[:-1, None], sigma[1:, None]
        pts = (0.5 * (a + b) + 0.5 * (b - a) * xg).ravel()
        wts = (0.5 * (b - a) * wg).ravel()
        Yg, dY = spl(pts), spl(pts, 1)
        st = prob.local(P, pts, Yg[2])
        dy = -dY[0]                                   # |dy/dsigma|: y falls as sigma grows
        prod = float(np.sum(wts * st["p"] * st["P1"] * dy))
        diss = float(np.sum(wts * st["p"] * st["G1"] * dy))
        work = float(np.sum(wts * st["nu"] * sin * Yg[1] * dy))
        _, Q0, u_B, _ = prob.base_values(float(Y[2, -1]), P)
        s0 = P * sc.slope
    else:
        model, state, ev = _transient_model(res)
        n, dx = model.n, model.dx
        prod, diss = float(np.sum(ev.P * dx)), float(np.sum(ev.G * dx))
        nu, _ = closures.nu_from_pressure(model.p_c, ev.T, sc.material)
        work = float(np.sum(nu * sin * state[:n] * dx))
        Q0, u_B, s0 = float(ev.Q[0]), float(ev.u_B0), float(ev.F[0] / model.r_f2[0])
    D_base = s0 * u_B - Q0
    return dict(base_flux=Q0, production=prod, dissipation=diss,
                imbalance=(Q0 + prod - diss) / diss, gravity_work=work, base_dissipation=D_base,
                work_imbalance=(work - diss - D_base) / work)
