"""The normal balance (2), nu^2 g0(nu) = X with X = p/(2(1+e)T), solved for nu.

Two solvers, for the radial distribution functions of :mod:`granflow.physics.radial`:

:func:`dense_root`, :func:`dense_root_log`
    g0 = C/(nu_c - nu) (the paper's, C = 2, and Torquato's dense branch): the
    root of the quadratic nu^2 = a (nu_c - nu), a = X/C, in a form free of
    cancellation, with nu_c - nu = nu^2/a.
:func:`solve_logit` (arrays), :func:`solve_scalar` (one float)
    Any g0 with nu^2 g0 strictly increasing from 0 at nu = 0 to infinity at
    nu = top (top = nu_c, or 1 for Carnahan-Starling): Newton's method on
    w = ln(nu/gap), gap = top - nu, a variable in which ln(nu^2 g0) is
    asymptotically linear at both ends, from a start interpolated in a table
    of ln(nu^2 g0)(w), keeping a bracket of the root (bisection when a step
    leaves it), bounded by _MAX_ITER steps; then one correction of the smaller
    of nu and gap, applied multiplicatively, so that both keep full relative
    accuracy (w itself is known only to ulp(w)). The caller gives
    ``residual(nu, gap, ln nu, ln gap, nu_c, xp)``: ln(nu^2 g0) and its
    derivative in w.

Everything works on ln X, so that T may underflow (deep in a bed) without
loss: ln(nu_c - nu) stays finite.
"""

from __future__ import annotations

import bisect
import math
from functools import lru_cache

import numpy as np

__all__ = ["dense_root", "dense_root_log", "solve_logit", "solve_scalar", "Math"]

#: Bounds of the Newton iteration of the inversion (each element converges in a handful).
_MAX_ITER, _MAX_STEP, _W_TOL = 100, 30.0, 1e-12
#: Corrections of the smaller of nu and gap after the iteration in w (one restores what
#: ulp(w) loses; the iteration has converged quadratically to |step| <= _W_TOL |w| before).
_POLISH = 1


def dense_root(a, nu_c):
    """The root of nu^2 = a (nu_c - nu): nu = 2 nu_c / (1 + sqrt(1 + 4 nu_c / a)), nu_c - nu = nu^2/a.

    The paper's g0 (a = p/(4(1+e)T)) and Torquato's dense branch.

    Both forms are free of cancellation; no a*a, so no overflow for a -> infinity.
    For a >> 1 the root can round one ulp above nu_c; nu_c - nu is unaffected.
    """
    with np.errstate(divide="ignore"):
        nu = 2.0 * nu_c / (1.0 + np.sqrt(1.0 + 4.0 * nu_c / a))
    dnu = nu * nu / a
    return np.minimum(nu, nu_c), dnu


def dense_root_log(log_a, nu_c):
    """:func:`dense_root` for ln a given (a may overflow): (nu, dnu, ln dnu)."""
    with np.errstate(over="ignore", under="ignore", divide="ignore"):
        inv_a = np.exp(-log_a)
        nu = 2.0 * nu_c / (1.0 + np.sqrt(1.0 + 4.0 * nu_c * inv_a))
        log_dnu = 2.0 * np.log(nu) - log_a
        dnu = np.exp(log_dnu)
    return np.minimum(nu, nu_c), dnu, log_dnu


class Math:
    """The functions the residuals need, on plain floats (the scalar path is ~30x faster)."""

    log, log1p, exp, tanh = math.log, math.log1p, math.exp, math.tanh

    @staticmethod
    def logaddexp(a, b):
        m = a if a > b else b
        return m + math.log1p(math.exp(-abs(a - b)))


def _split(w, log_top, xp=np):
    """ln nu and ln gap for w = ln(nu/gap) with nu + gap = top, without overflow."""
    return log_top - xp.logaddexp(0.0, -w), log_top - xp.logaddexp(0.0, w)


@lru_cache(maxsize=32)
def _start_table(residual, top: float, nu_c: float):
    """ln(nu^2 g0) on a grid of w in [-20, 70], for starting values by interpolation."""
    w = np.linspace(-20.0, 70.0, 2048)
    ln_nu, ln_gap = _split(w, math.log(top))
    F, _ = residual(np.exp(ln_nu), np.exp(ln_gap), ln_nu, ln_gap, nu_c)
    return F, w, F.tolist(), w.tolist()


def _start(log_X, top, log_c, k, residual=None, nu_c=None):
    """w from a table of ln(nu^2 g0) (``residual`` given) within its range; outside it, or
    without a table, the dense asymptote ln(nu^2 g0) ~ ln c - k ln gap or the dilute one
    nu^2 g0 ~ nu^2."""
    if residual is not None:
        F, w, Fl, wl = _start_table(residual, top, nu_c)
        if np.ndim(log_X) == 0:
            if Fl[0] < log_X < Fl[-1]:
                i = bisect.bisect_right(Fl, log_X)
                t = (log_X - Fl[i - 1]) / (Fl[i] - Fl[i - 1])
                return wl[i - 1] + t * (wl[i] - wl[i - 1])
            return _start(log_X, top, log_c, k)
        inside = (log_X > F[0]) & (log_X < F[-1])
        if np.all(inside):
            return np.interp(log_X, F, w)
        return np.where(inside, np.interp(log_X, F, w), _start(log_X, top, log_c, k))
    ln_gap0, ln_nu0, half = (log_c - log_X) / k, 0.5 * log_X, math.log(0.5 * top)
    if np.ndim(log_X):
        with np.errstate(over="ignore", invalid="ignore"):
            dense = np.log(top - np.exp(np.minimum(ln_gap0, half))) - ln_gap0
            dilute = ln_nu0 - np.log(top - np.exp(np.minimum(ln_nu0, half)))
        return np.where(ln_gap0 < half, dense, np.where(ln_nu0 < half, dilute, 0.0))
    if ln_gap0 < half:
        return math.log(top - math.exp(ln_gap0)) - ln_gap0
    if ln_nu0 < half:
        return ln_nu0 - math.log(top - math.exp(ln_nu0))
    return 0.0


def solve_scalar(log_X, top, residual, log_c, k, nu_c):
    """:func:`solve_logit` for one float, in plain Python (about 30 times faster than arrays)."""
    log_X = float(log_X)
    log_top = math.log(top)
    if not math.isfinite(log_X):
        if log_X > 0:
            return top, 0.0, -math.inf
        return (0.0, top, log_top) if log_X < 0 else (math.nan,) * 3
    w = _start(log_X, top, log_c, k, residual, nu_c)
    lo, hi = -math.inf, math.inf
    for _ in range(_MAX_ITER):
        ln_nu, ln_gap = _split(w, log_top, Math)
        F, dF = residual(math.exp(ln_nu), math.exp(ln_gap), ln_nu, ln_gap, nu_c, Math)
        F -= log_X
        if F < 0:
            lo = w
        elif F > 0:
            hi = w
        newton = min(max(F / dF, -_MAX_STEP), _MAX_STEP)
        if abs(newton) <= _W_TOL * max(1.0, abs(w)):
            w -= newton
            break
        w -= newton
        if (w < lo or w > hi) and math.isfinite(lo) and math.isfinite(hi):
            w = 0.5 * (lo + hi)
    else:                             # not seen: the bracket halves at the latest every step
        return (math.nan,) * 3
    ln_nu, ln_gap = _split(w, log_top, Math)
    nu, gap = math.exp(ln_nu), math.exp(ln_gap)
    for _ in range(_POLISH):
        F, dF = residual(nu, gap, ln_nu, ln_gap, nu_c, Math)
        dw = -(F - log_X) / dF
        f_gap, f_nu = -dw * nu / top, dw * gap / top
        if gap <= nu:
            gap, nu = gap * (1.0 + f_gap), top - gap * (1.0 + f_gap)
            ln_gap, ln_nu = ln_gap + math.log1p(f_gap), math.log(nu)
        else:
            nu, gap = nu * (1.0 + f_nu), top - nu * (1.0 + f_nu)
            ln_nu, ln_gap = ln_nu + math.log1p(f_nu), math.log(gap)
    return nu, gap, ln_gap


#: Below this many values the inversion loops over them in plain Python.
_SCALAR_LOOP = 16


def solve_logit(log_X, top, residual, log_c, k, nu_c):
    """Solve ln(nu^2 g0(nu)) = ln X on (0, top); returns (nu, gap, ln gap) of the shape of ln X.

    ``residual(nu, gap, ln nu, ln gap, nu_c)`` gives ln(nu^2 g0) and its slope in
    w = ln(nu/gap) (positive). The start is the dense asymptote ln(nu^2 g0) ~ ln c - k ln gap
    or the dilute one nu^2 g0 ~ nu^2 outside a table of ln(nu^2 g0) in w from which it is
    interpolated; the iteration keeps a bracket of the root (bisection when a step leaves
    it) and is bounded by _MAX_ITER steps. A final correction of the smaller of nu and
    gap, applied multiplicatively, gives both full relative accuracy (the iterate w
    itself is known only to ulp(w)).
    """
    log_X = np.asarray(log_X, dtype=float)
    if log_X.size < _SCALAR_LOOP:
        out = np.array([solve_scalar(x, top, residual, log_c, k, nu_c) for x in log_X.ravel()],
                       dtype=float).reshape(log_X.shape + (3,))
        return out[..., 0], out[..., 1], out[..., 2]
    log_top = math.log(top)
    finite = np.isfinite(log_X)
    w = np.where(finite, _start(np.where(finite, log_X, 0.0), top, log_c, k, residual, nu_c), 0.0)
    converged = ~finite
    # iterate on the elements not yet converged only: (index, w, bracket, ln X) of each
    idx = np.flatnonzero(finite)
    wa, lX = w.ravel()[idx], log_X.ravel()[idx]
    lo, hi = np.full_like(wa, -np.inf), np.full_like(wa, np.inf)
    for _ in range(_MAX_ITER):
        ln_nu, ln_gap = _split(wa, log_top)
        F, dF = residual(np.exp(ln_nu), np.exp(ln_gap), ln_nu, ln_gap, nu_c)
        F = F - lX
        lo = np.where(F < 0, wa, lo)
        hi = np.where(F > 0, wa, hi)
        newton = np.clip(F / dF, -_MAX_STEP, _MAX_STEP)
        w_new = wa - newton
        small = np.abs(newton) <= _W_TOL * np.maximum(1.0, np.abs(wa))
        outside = (w_new < lo) | (w_new > hi)
        with np.errstate(invalid="ignore"):
            wa = np.where(outside & ~small & np.isfinite(lo) & np.isfinite(hi),
                          0.5 * (lo + hi), w_new)
        w.ravel()[idx] = wa
        converged.ravel()[idx[small]] = True
        if np.all(small):
            break
        keep = ~small
        idx, wa, lX, lo, hi = idx[keep], wa[keep], lX[keep], lo[keep], hi[keep]
    ln_nu, ln_gap = _split(w, log_top)
    nu, gap = np.exp(ln_nu), np.exp(ln_gap)
    for _ in range(_POLISH):
        F, dF = residual(nu, gap, ln_nu, ln_gap, nu_c)
        dw = np.where(finite, -(F - log_X) / dF, 0.0)
        # dw = d nu / nu - d gap / gap with d nu = -d gap: the relative change of each
        f_gap, f_nu = -dw * nu / top, dw * gap / top
        small_gap = gap <= nu
        with np.errstate(divide="ignore", invalid="ignore"):
            gap_new = np.where(small_gap, gap * (1.0 + f_gap), top - nu * (1.0 + f_nu))
            nu_new = np.where(small_gap, top - gap * (1.0 + f_gap), nu * (1.0 + f_nu))
            ln_gap = np.where(small_gap, ln_gap + np.log1p(f_gap), np.log(gap_new))
            ln_nu = np.where(small_gap, np.log(nu_new), ln_nu + np.log1p(f_nu))
        nu, gap = nu_new, gap_new
    # the limits X -> infinity (T -> 0) and X -> 0, and NaN passed through
    nu = np.where(finite, nu, np.where(log_X > 0, top, np.where(log_X < 0, 0.0, np.nan)))
    gap = np.where(finite, gap, np.where(log_X > 0, 0.0, np.where(log_X < 0, top, np.nan)))
    ln_gap = np.where(finite, ln_gap, np.where(log_X > 0, -np.inf,
                                               np.where(log_X < 0, log_top, np.nan)))
    if not np.all(converged):         # not seen: the bracket halves at the latest every step
        bad = ~converged
        nu, gap, ln_gap = (np.where(bad, np.nan, a) for a in (nu, gap, ln_gap))
    return nu, gap, ln_gap
