"""The energy balance's derivatives through the switch at nu_E, for the FiPy engine's Newton part.

The energy terms take the switch (:mod:`.interface`) as given: each
crossing's position theta inside its segment (the fast fractions of the two
cells around it, the series face) and its bed conductivity kappa_b (the bed
region's conductivity and sink). Both follow from the state -- D = phi -
ln T_switch at the two nodes of the segment, and the shear stress at y_E
(interpolated between the momentum fluxes F of the faces around it) -- so
the energy balance depends on them too, and without these derivatives the
coupled steps converge only linearly near steady state (the residual falls
by about 0.57 per step on the paper's planar case).

:func:`add_interface_derivatives` adds, for each crossing,

    dR_E/dx = dR_E/dtheta  dtheta/dx + dR_E/dkappa  dkappa/dx

to the Newton part of the energy balance: dR_E/dtheta and dR_E/dkappa by
re-running the energy terms with the crossing moved (a perturbed switch),
dtheta/dx and dkappa/dx by differences of :func:`.interface.locate_crossing`
in D at the segment's two nodes (ln T there, through phi_h at the wall).
Only the entries within the tridiagonal band are kept (the FiPy terms
couple neighbouring cells); the bed region's rows beyond it carry kappa_b
times a residual that vanishes at steady state.

The crossing depends on the shear stress at y_E too, but that part is left
out: interpolated between two faces, it reaches u two cells away from the
rows it changes, outside the band, and with the in-band part alone the
coupled steps converged more slowly than without it (the paper's planar
case from rest: 155 steps with it, 38 without; the annular 55 and 36).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .interface import bed_regions, fast_fractions, locate_crossing

__all__ = ["add_interface_derivatives"]

_H = 1e-7


def _with_crossing(f, sw, i, c):
    """The switch sw with crossing i replaced by c (fast fractions and bed conductivities follow)."""
    crossings = list(sw.crossings)
    crossings[i] = c
    kappa = sw.kappa.copy()
    kappa[bed_regions(f.yf[:-1], crossings) == i] = c.kappa       # the bed region of this crossing
    frac = fast_fractions(f, sw.fastn, crossings, sw.bottom)
    return dataclasses.replace(sw, crossings=crossings, kappa=kappa, fast_frac=frac)


def add_interface_derivatives(f) -> None:
    """Add the energy balance's derivatives through each crossing to the Newton part of ``f``."""
    sw = f.switch
    if not sw.crossings:
        return
    n = f.n
    phi, phi_h = f.x_phi, float(f.phi_face[-1])
    Dn = np.empty(n + 1)
    Dn[:-1] = phi - f.phisw_n[:-1]
    Dn[-1] = phi_h - f.phisw_n[-1]
    F = f.F
    R0 = f.energy_rows(sw)
    c_h = f.dphi_h_dphi - 1.0                         # phi_h = phi_{n-1} + c_h (phi_{n-1} - phi_{n-2})
    for i, c in enumerate(sw.crossings):
        k = c.k
        # the crossing's response to D at its two nodes
        grads = {key: (np.zeros(n), np.zeros(n)) for key in f.keys}

        def respond(Dm, step, c=c, k=k):
            m = locate_crossing(f, k, Dm, F, c.up)
            return (m.theta - c.theta) / step, (m.kappa - c.kappa) / step

        for node in (k, k + 1):
            Dm = Dn.copy()
            Dm[node] += _H
            dth, dka = respond(Dm, _H)
            th, ka = grads["phi"]
            if node < n:
                th[node] += dth
                ka[node] += dka
            else:                                      # the wall node: phi_h extrapolated
                th[n - 1] += dth * (1.0 + c_h)
                ka[n - 1] += dka * (1.0 + c_h)
                th[n - 2] -= dth * c_h
                ka[n - 2] -= dka * c_h
        # the energy balance's response to theta and to kappa
        moved = dataclasses.replace(c, theta=min(max(c.theta + _H, 0.0), 1.0),
                                    yE=c.yE + _H * f.dyn[k])
        dR_th = (f.energy_rows(_with_crossing(f, sw, i, moved)) - R0) / (moved.theta - c.theta) \
            if moved.theta != c.theta else np.zeros(n)
        dk = _H * abs(c.kappa)
        dR_ka = (f.energy_rows(_with_crossing(f, sw, i, dataclasses.replace(c, kappa=c.kappa + dk)))
                 - R0) / dk
        for key in f.keys:
            th, ka = grads[key]
            B = np.zeros((3, n))
            B[1] = dR_th * th + dR_ka * ka
            B[0, 1:] = dR_th[1:] * th[:-1] + dR_ka[1:] * ka[:-1]
            B[2, :-1] = dR_th[:-1] * th[1:] + dR_ka[:-1] * ka[1:]
            f.add_source_derivatives("energy", key, B)
