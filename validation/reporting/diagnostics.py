"""Measurements on computed profiles: concavity, the exponential bed, differences."""

from __future__ import annotations

import math

import numpy as np

from granflow.solvers.bvp.fast_layer import FastLayer


def fast_layer_derivatives(res):
    """y, u, u', u'' and (ln u)'' on the fast-layer nodes of a BVP result (None without one)."""
    fl = res.info.get("fast_layer")
    if not fl or res.delta <= 0:
        return None
    sc = res.scene
    x, Y = fl["x"], fl["y"]
    y = sc.h - res.delta * (1.0 - x)
    st = FastLayer(sc).state(y, Y[0], res.S)
    u, du = Y[1], st["du"]
    d2u = np.gradient(du, y)
    d2lnu = np.gradient(du / u, y)
    return dict(y=y, u=u, du=du, d2u=d2u, d2lnu=d2lnu)


def sign_changes(f, trim=3):
    """How often a sampled function changes sign, ends trimmed."""
    f = np.asarray(f)[trim:len(f) - trim]
    s = np.sign(f)
    s = s[s != 0]
    return int(np.sum(s[1:] != s[:-1]))


def concavity(res):
    """Sign changes of u'' and (ln u)'' in the fast flow, and where (distance h - y)."""
    d = fast_layer_derivatives(res)
    if d is None:
        return dict(n_u=0, n_lnu=0, where_lnu=[])
    h = res.scene.h
    f = d["d2lnu"]
    idx = [i for i in range(3, len(f) - 4) if np.sign(f[i]) != np.sign(f[i + 1]) and f[i] != 0]
    return dict(n_u=sign_changes(d["d2u"]), n_lnu=sign_changes(d["d2lnu"]),
                where_lnu=[float(h - 0.5 * (d["y"][i] + d["y"][i + 1])) for i in idx])


def bed_exponential_fit(res, lo=1e-6, hi=1e-1):
    """Fit ln u against y in the bed where lo < u/u_E < hi: decay length and R^2."""
    yE = res.scene.h - res.delta
    y, u = res.y, res.u
    bed = y <= yE
    if not np.any(bed):
        return dict(length=math.nan, r2=math.nan, n=0)
    uE = np.interp(yE, y, u)
    m = bed & (u > lo * uE) & (u < hi * uE)
    if m.sum() < 5:
        return dict(length=math.nan, r2=math.nan, n=int(m.sum()))
    A = np.vstack((y[m], np.ones(m.sum()))).T
    coef, *_ = np.linalg.lstsq(A, np.log(u[m]), rcond=None)
    fit = A @ coef
    lnu = np.log(u[m])
    r2 = 1.0 - np.sum((lnu - fit) ** 2) / np.sum((lnu - lnu.mean()) ** 2)
    return dict(length=1.0 / coef[0], r2=float(r2), n=int(m.sum()))


def sampled(res, dist_max, n, scale=1.0):
    """(h - y, u/scale) of a result at n uniformly spaced distances from the moving wall."""
    dist = np.linspace(0.0, min(dist_max, res.scene.h), n)
    return dist, np.interp(res.scene.h - dist, res.y, res.u) / scale


def profile_difference(a, b):
    """max |u_a - u_b| / V over the gap and the relative difference in the bed down to u/V = 1e-6."""
    y = np.linspace(0.0, a.scene.h, 2001)
    ua, ub = np.interp(y, a.y, a.u), np.interp(y, b.y, b.u)
    V = a.scene.V
    m = ub > 1e-6 * V
    rel = np.max(np.abs(ua[m] - ub[m]) / ub[m]) if m.any() else math.nan
    return float(np.max(np.abs(ua - ub)) / V), float(rel)

