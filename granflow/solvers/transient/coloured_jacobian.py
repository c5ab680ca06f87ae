"""The Jacobian of the finite-volume residual: finite differences with coloured columns.

The residual of a cell depends only on its own and its two neighbours'
unknowns, apart from the bed conductivity, which depends on the few cells
around each interface: the columns are coloured, the interface cells with the
rest (:func:`jacobian`, eight residual evaluations with an interface, six
without), and a column that no colour can take is differenced on its own.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .interface import WALL_REGION, bed_regions

__all__ = ["jacobian", "kappa_windows", "kappa_linear_rows"]

_FD_REL = 1e-7


def _fd_steps(model, x):
    n = model.n
    u, phi = x[:n], x[n: 2 * n]
    hu = _FD_REL * (np.abs(u) + 1e-6 * max(model.V, 1e-6))
    hphi = np.full(n, _FD_REL) * np.maximum(1.0, np.abs(phi) * 0.1)
    if model.nv == 3:                         # the centrifugal pressure
        return np.concatenate((hu, hphi, _FD_REL * np.maximum(1.0, np.abs(x[2 * n:]))))
    return np.concatenate((hu, hphi))


def jacobian(model, x, R0=None, ev0=None):
    """Sparse Jacobian dR/dx of ``model.residual`` at x (finite differences, coloured).

    The residual of a cell depends on its own and its neighbours' unknowns,
    and, through the bed conductivity kappa, on the few cells of each
    interface (:func:`kappa_windows`). The columns are
    perturbed in colour groups, cells i = g mod P (P = 3, or 4 when there is
    an interface, so that each interface has one cell in each group): a
    group's residual change gives the local band of each of its columns, and
    the rest comes from the group's interface cell. Where the two overlap --
    bed rows R = kappa G(phi) in the band of another column of the group --
    the kappa part is exact: with kappa0 -> kappa and R0 = kappa0 G0, the
    column's own part is (dR - (kappa - kappa0) G0) kappa0 / kappa (and 0 for a
    u column, as G depends on phi alone). So the
    Jacobian takes 2P residuals (8 with an interface, against 6 plus two per
    interface cell column by column). Where an interface's influence cannot
    be told apart this way (two windows overlapping in a group) its columns
    are differenced one by one.
    """
    n = model.n
    nv = model.nv
    N = nv * n
    x = np.asarray(x, dtype=float)
    if ev0 is None:
        ev0 = model.evaluate(x)
    if R0 is None:
        R0 = ev0.residual
    hstep = _fd_steps(model, x)
    windows = kappa_windows(model, ev0)
    P = 4 if windows else 3
    region = bed_regions(model.yf[:-1], ev0.crossings)
    linear = kappa_linear_rows(model, ev0)
    G0 = np.where(linear, R0[n: 2 * n] / ev0.kappa, 0.0)
    # the energy rows outside the bands that each window's cells move: the crossing's
    # own rows (its fast fractions and series face), the top row for the wall's kappa,
    # and the series rows of a down-crossing whose bed above takes the window's kappa
    moves = []
    for (w, r), c in zip(windows, list(ev0.crossings) + [None]):
        rws = set(range(c.k, min(c.k + 2, n))) if c is not None else {n - 1}
        if r is not None:
            for d in ev0.crossings:
                if not d.up and d.k + 1 < n and region[d.k + 1] == r:
                    rws.update((d.k, d.k + 1))
        moves.append((w, r, sorted(rws)))
    cells = np.arange(n)
    alone = set()                              # interface cells differenced one by one
    groups = []
    for g in range(P):
        sel = cells[cells % P == g]
        owner_of_row = np.full(n, -1)
        for di in (-1, 0, 1):
            ci = sel + di
            ok = (ci >= 0) & (ci < n)
            owner_of_row[ci[ok]] = sel[ok]
        owner = np.full(len(ev0.crossings) + 2, -1)   # region -> the group's cell that sets its kappa
        claims = {}                                    # energy row outside the bands -> cells
        for w, r, rws in moves:
            mine = w[w % P == g]                       # at most one cell of each window per group
            if mine.size == 0:
                continue
            m_w = int(mine[0])
            if r is not None:
                owner[r] = m_w
            for row in rws:
                o = int(owner_of_row[row])
                if o < 0:
                    claims.setdefault(row, set()).add(m_w)
                elif o != m_w:                          # moved by two cells of this group
                    alone.update((m_w, o))
        far = []
        for row, cs in claims.items():
            if len(cs) > 1:
                alone.update(cs)
            else:
                far.append((row, cs.pop()))
        # the band of the group's columns: rows of the cells next to each, every variable
        ci = sel[None, :] + np.array([-1, 0, 1])[:, None]
        ok = (ci >= 0) & (ci < n)
        rc, cc = ci[ok], np.broadcast_to(sel, ci.shape)[ok]
        band_rows = np.concatenate([rc + rvar * n for rvar in range(nv)])
        groups.append((sel, owner, far, band_rows, np.tile(cc, nv)))
    rows, cols, vals = [], [], []
    for var in range(nv):
        for sel, owner, far, band_rows, band_cells in groups:
            j = sel + var * n
            xp = x.copy()
            xp[j] += hstep[j]
            evp = model.evaluate(xp)
            dR = evp.residual - R0
            e = np.nonzero(linear & (evp.kappa != ev0.kappa))[0]
            if e.size:
                change = (evp.kappa[e] - ev0.kappa[e]) * G0[e]
                # the column's own part of a row R = kappa G(phi): G does not depend on u
                # (no production in the bed), so a u column's part is exactly 0, where the
                # difference would be round-off over a tiny step of a deep-bed u
                dR[n + e] = 0.0 if var != 1 else (dR[n + e] - change) * ev0.kappa[e] / evp.kappa[e]
                c = owner[region[e]]
                if np.any(c < 0):
                    alone.update(int(v) for w, _ in windows for v in w[w % P == sel[0] % P])
                found = c >= 0
                c = c[found] + var * n
                rows.append(n + e[found])
                cols.append(c)
                vals.append(change[found] / hstep[c])
            for row, c in far:
                rows.append(np.array([n + row]))
                cols.append(np.array([c + var * n]))
                vals.append(np.array([dR[n + row] / hstep[c + var * n]]))
            bc = band_cells + var * n
            rows.append(band_rows)
            cols.append(bc)
            vals.append(dR[band_rows] / hstep[bc])
    J = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(N, N))
    if alone:
        J = _columns_one_by_one(model, x, R0, hstep, J, sorted(alone))
    return J


def _columns_one_by_one(model, x, R0, hstep, J, special):
    """Replace the columns of the cells ``special`` by one-sided differences, one column each.

    The new columns keep their nonzero entries only; every other stored entry
    (explicit zeros included) stays.
    """
    n = model.n
    J = sp.csc_matrix(J)
    J.sum_duplicates()
    cols = np.array([c + var * n for c in special for var in range(model.nv)], dtype=int)
    col_of = np.repeat(np.arange(J.shape[1]), np.diff(J.indptr))
    keep = ~np.isin(col_of, cols)
    rows, cc, vals = [J.indices[keep]], [col_of[keep]], [J.data[keep]]
    for j in cols:
        xp = x.copy()
        xp[j] += hstep[j]
        col = (model.residual(xp) - R0) / hstep[j]
        nz = np.flatnonzero(col)
        rows.append(nz)
        cc.append(np.full(nz.size, j))
        vals.append(col[nz])
    return sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cc))),
                         shape=J.shape)


def kappa_windows(model, ev) -> list[tuple[np.ndarray, int | None]]:
    """The cells each interface depends on, with the bed region whose kappa it sets.

    A crossing in segment k depends on cells k - 1 .. k + 2 (its switch
    values and the stresses interpolated at y_E); an up-crossing sets the
    kappa of its region (the index of the crossing), a down-crossing none.
    A bed reaching the moving wall takes its kappa from the two top cells
    (region :data:`.interface.WALL_REGION`).
    """
    out = []
    if model.kinetic:             # the kinetic bed's conductivity is local: no window
        return out
    for i, c in enumerate(ev.crossings):
        out.append((np.arange(max(c.k - 1, 0), min(c.k + 3, model.n)), i if c.up else None))
    if ev.kappa_wall is not None:
        out.append((np.array([model.n - 2, model.n - 1]), WALL_REGION))
    return out


def kappa_linear_rows(model, ev) -> np.ndarray:
    """Energy rows exactly proportional to their region's kappa (bed cells below the top cell).

    A cell without a fast part and without a crossing in its two segments
    has bed nodes on both sides, so its two face fluxes and its sink all
    carry the kappa of its region, and nothing else does.
    """
    rows = ev.fast_frac == 0.0
    if model.kinetic:             # no row is proportional to a region's kappa
        return rows & False
    for c in ev.crossings:                 # the series face of segment k: cells k, k + 1
        rows[c.k: c.k + 2] = False
    rows[-1] = False                       # the wall flux (12) of the top cell
    return rows
