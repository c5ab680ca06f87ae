"""Convergence of the sharp-interface growth rates, the finite-volume rates against them, the fold.

Run::

    python validation/sharp_convergence.py           # both paper scenes, writes the JSON
    python validation/sharp_convergence.py --quick   # fewer resolutions (a smoke run)

For planar h = 70, g = 0.05 and annular h = 50 it

1. traces the branch with ``solve_bvp(scene, delta=d)`` and locates the fold
   of V(delta) (the lower segment is delta below the fold's delta) and the
   minimum of S along the upper branch;
2. tabulates the leading sharp rate against the Chebyshev degree n at 4
   points per segment, under both drives;
3. at the acceptance points (planar V = 0.42249, 0.42774, 0.43689; annular
   V = 0.37803, 0.38101, lower segment) compares with the sharp rate the
   finite-volume rate at the default settings (``point_stability(...,
   method="fv")``: the mesh fitted to the interface), on fitted meshes 4 and
   16 times finer, and on the transient solver's own mesh at spacings 0.05 to
   0.003125 (the interface anywhere in its cell; with the solver's
   one-sided Jacobian and with central differences; above 2500 unknowns the
   sparse shift ladder with its Cayley cross-check); at the first point of
   each scene, the rate against where the interface sits in its cell
   (the sawtooth that the fitted mesh avoids);
4. checks the fold: under velocity driving a real eigenvalue crosses zero
   where V(delta) turns (located by bisection on the parity of the number of
   unstable eigenvalues), the leading rate there, and where the leading rate
   itself crosses zero on the upper branch; under stress driving the same
   at the minimum of S;
5. records the verdicts along the upper branch (fold to V = 6) under both drives.

Everything is written to validation/results/sharp_convergence.json. BLAS is
limited to one thread inside the eigen-solver.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import numpy as np
from scipy.optimize import brentq, minimize_scalar

import granflow
from granflow import solve_bvp
from granflow.scenes.boundaries import DRIVES
from granflow.solvers.linalg.eigen import rightmost_eigenvalues
from granflow.solvers.sharp import linearise, sharp_stability
from granflow.studies import point_stability

RESULTS = pathlib.Path(__file__).resolve().parent / "results" / "sharp_convergence.json"
BVP_TOL = 1e-10
ACCEPTANCE = {"planar": (0.42249, 0.42774, 0.43689), "annular": (0.37803, 0.38101)}
# the two other lower-segment points and the upper-segment points of the table (delta or V)
EXTRA_LOWER = {"planar": (0.35,), "annular": (0.08, 0.16)}
UPPER_V = {"planar": (0.5, 1.0, 2.0), "annular": (0.5, 1.0, 2.5)}
UPPER_DELTA = {"planar": 0.6, "annular": 0.36}


def scenes():
    return {"planar": granflow.Planar(h=70, g=0.05), "annular": granflow.Annular(h=50)}


class Branch:
    """BVP states at prescribed delta, cached, each warm-started from the nearest solved one."""

    def __init__(self, scene):
        self.scene = scene
        self.cache = {}

    def at(self, delta: float):
        key = round(float(delta), 12)
        if key not in self.cache:
            guess = None
            if self.cache:
                near = min(self.cache, key=lambda d: abs(d - key))
                guess = self.cache[near]
            st = solve_bvp(self.scene, delta=key, guess=guess, tol=BVP_TOL)
            if not st.success:
                st = solve_bvp(self.scene, delta=key, tol=BVP_TOL)
            if not st.success:
                raise RuntimeError(f"BVP failed at delta = {key}: {st.message}")
            self.cache[key] = st
        return self.cache[key]

    def V(self, delta):
        return self.at(delta).V

    def S(self, delta):
        return self.at(delta).S

    def delta_at_V(self, V, lo, hi=None):
        """delta with V(delta) = V in (lo, hi); without hi, bracketed upward from lo."""
        if hi is None:
            hi = lo
            for _ in range(60):
                hi *= 1.3
                if self.V(hi) > V:
                    break
            lo = hi / 1.3
        return brentq(lambda d: self.V(d) - V, lo, hi, xtol=1e-10)


def locate_extrema(br: Branch, kind: str):
    """The fold of V(delta) and the minimum of S(delta) on the upper branch."""
    d_f = minimize_scalar(br.V, bracket=(0.05, 0.3, 1.0) if kind == "planar" else (0.05, 0.2, 0.6),
                          method="brent", tol=1e-8).x
    d_S = minimize_scalar(br.S, bracket=(1.0, 3.0, 10.0), method="brent", tol=1e-8).x
    return dict(delta_fold=float(d_f), V_fold=float(br.V(d_f)), delta_S_min=float(d_S),
                S_min=float(br.S(d_S)), V_at_S_min=float(br.V(d_S)))


def unstable_count(st, drive, n=24):
    res = sharp_stability(st, drive=drive, n=n, k=8, vectors=False)
    return int(np.sum(res.eigenvalues.real > 0)), res


def parity_crossing(br: Branch, drive, lo, hi, n=24, tol=1e-7):
    """Bisection on the parity of the unstable count: where a real eigenvalue crosses zero."""
    c_lo, _ = unstable_count(br.at(lo), drive, n)
    c_hi, _ = unstable_count(br.at(hi), drive, n)
    if (c_lo - c_hi) % 2 == 0:
        return None
    for _ in range(60):
        if hi - lo < tol:
            break
        mid = 0.5 * (lo + hi)
        c, _ = unstable_count(br.at(mid), drive, n)
        if (c - c_lo) % 2 == 0:
            lo = mid
        else:
            hi = mid
    d = 0.5 * (lo + hi)
    return dict(delta=d, V=br.V(d), S=br.S(d), count_below=c_lo, count_above=c_hi)


def leading_crossing(br: Branch, drive, lo, hi, n=24):
    """Where the leading rate changes sign between delta = lo and hi (brentq), or None."""
    def f(d):
        return sharp_stability(br.at(d), drive=drive, n=n, k=2, vectors=False).growth_rate
    flo, fhi = f(lo), f(hi)
    if flo * fhi > 0:
        return dict(found=False, rate_lo=flo, rate_hi=fhi)
    d = brentq(f, lo, hi, xtol=1e-8)
    return dict(found=True, delta=d, V=br.V(d), S=br.S(d))


def convergence_table(st, ns):
    rows = {}
    for drive in DRIVES:
        rates = []
        for n in ns:
            lin = linearise(st, n, drive)
            if not lin["ok"]:
                rates.append(None)
                continue
            w = rightmost_eigenvalues(lin["J"], lin["M"], k=2, method="dense",
                                      vectors=False).eigenvalues
            rates.append(float(w[0].real))
        ref = rates[-1]
        rows[drive] = dict(n=list(ns), rate=rates,
                           diff_to_finest=[None if r is None else abs(r - ref) for r in rates])
    return rows


def _eig_rate(model, x, J):
    eig = rightmost_eigenvalues(J, model.mass(x), k=4, vectors=False)
    cc = eig.info.get("cross_check")
    return eig, None if cc is None else cc["agree"]


def fv_rates(st, sharp, dxs, factors=(1.0, 0.25, 1.0 / 16)):
    """FV leading rates: default settings, fitted meshes, and the transient solver's own mesh.

    * ``default``: ``point_stability(method="fv")`` (fitted mesh, central Jacobian);
    * ``fitted``: the fitted mesh with the spacing bound at ``factors`` times the default;
    * ``solver mesh``: ``solve_transient(dx_fine=dx)`` on its own fine zone
      (interface anywhere in its cell), linearised with the solver's one-sided
      Jacobian and with central differences; at 0.003125 it has more than 2500
      unknowns (the sparse eigen-solver).
    """
    from granflow.solvers.linalg.fd_jacobian import central_jacobian
    from granflow.solvers.transient import jacobian, solve_transient
    from granflow.studies.stability.fv_states import fitted_mesh
    from granflow.studies.stability.verdicts import model_of
    out = []
    dx0 = fitted_mesh(st.delta).dx_fine
    for f in factors:
        for drive in DRIVES:
            t0 = time.perf_counter()
            ps = point_stability(st, drive=drive, method="fv",
                                 dx_fine=None if f == 1.0 else f * dx0 * (1 + 1e-9))
            ref = sharp[drive]
            out.append(dict(drive=drive, mesh="default" if f == 1.0 else "fitted",
                            dx_fine=ps.get("dx_fine"), rate=ps.get("growth_rate"),
                            delta_fv=ps.get("delta_discrete"), unknowns=ps.get("n"),
                            eigen_method=ps.get("eigen_method"), seconds=time.perf_counter() - t0,
                            rel_diff=None if ps.get("growth_rate") is None
                            else (ps["growth_rate"] - ref) / abs(ref), message=ps.get("message")))
    for dx in dxs:
        t0 = time.perf_counter()
        tr = solve_transient(st.scene, initial=st, dx_fine=dx)
        for drive in DRIVES:
            row = dict(drive=drive, mesh="solver", dx_fine=dx,
                       delta_fv=float(tr.delta) if tr.success else None)
            if not tr.success:
                row.update(rate=None, message=tr.message)
                out.append(row)
                continue
            model, x = model_of(tr, drive)
            t1 = time.perf_counter()
            J1 = jacobian(model, x)
            eig, agree = _eig_rate(model, x, J1)
            eig_c, agree_c = _eig_rate(model, x, central_jacobian(model.residual, x, J1))
            rate, rate_c = eig.growth_rate, eig_c.growth_rate
            row.update(rate_one_sided=rate, rate=rate_c, unknowns=model.size,
                       eigen_method=eig_c.method, eigen_success=eig_c.success,
                       eigen_seconds=time.perf_counter() - t1, cross_check_agree=agree_c,
                       rel_diff_one_sided=None if rate is None
                       else (rate - sharp[drive]) / abs(sharp[drive]),
                       rel_diff=None if rate_c is None
                       else (rate_c - sharp[drive]) / abs(sharp[drive]),
                       seconds=time.perf_counter() - t0)
            out.append(row)
    return out


def sawtooth(st, sharp, k=8, fractions=tuple(0.1 * i for i in range(10))):
    """FV rate against where the interface sits in its cell: spacing delta / (k + f)."""
    from granflow.solvers.transient import solve_transient
    from granflow.studies.stability.fv_states import CELLS_BELOW
    from granflow.studies.stability.verdicts import state_stability
    rows = []
    for f in fractions:
        dx = st.delta / (k + f) if f > 0 else st.delta / k * (1 - 1e-9)
        tr = solve_transient(st.scene, initial=st, dx_fine=dx, fine_depth=st.delta + CELLS_BELOW * dx,
                             remesh=False, drive="stress", S=float(st.S), max_steps=60)
        row = dict(fraction=float(f), dx_fine=dx, delta_fv=float(tr.delta) if tr.success else None)
        for drive in DRIVES:
            r = state_stability(tr, drive=drive) if tr.success else None
            g = None if r is None else r.growth_rate
            row[drive] = g
            row[f"{drive}_rel_diff"] = None if g is None else (g - sharp[drive]) / abs(sharp[drive])
        rows.append(row)
    return rows


def upper_verdicts(br: Branch, d_lo, V_max, n=16, points=24):
    d_hi = br.delta_at_V(V_max, d_lo + 1e-3)
    ds = np.geomspace(d_lo, d_hi, points)
    rows = []
    for d in ds:
        st = br.at(d)
        row = dict(delta=float(d), V=float(st.V), S=float(st.S))
        for drive in DRIVES:
            r = sharp_stability(st, drive=drive, n=n, k=2, vectors=False)
            fv = point_stability(st, drive=drive, method="fv")
            row[drive] = dict(rate=r.growth_rate, verdict=r.verdict, converged=r.converged,
                              fv_rate=fv["growth_rate"], fv_verdict=fv["verdict"])
        rows.append(row)
    return rows


def run(quick=False):
    ns = (8, 12, 16, 24) if quick else (8, 12, 16, 24, 36, 48)
    dxs = (0.05, 0.025) if quick else (0.05, 0.025, 0.0125, 0.00625, 0.003125)
    out = dict(resolutions=list(ns), dx_fine=list(dxs), bvp_tol=BVP_TOL, scenes={})
    for kind, scene in scenes().items():
        t0 = time.perf_counter()
        br = Branch(scene)
        ext = locate_extrema(br, kind)
        d_f = ext["delta_fold"]
        print(f"{kind}: fold delta = {d_f:.6f}, V = {ext['V_fold']:.7f}; S min {ext['S_min']:.6f} "
              f"at delta = {ext['delta_S_min']:.4f} (V = {ext['V_at_S_min']:.5f})")
        res = dict(extrema=ext, acceptance=[], table=[], fold={}, upper=[])
        # acceptance points (lower segment) and the convergence table
        lower = [(V, br.delta_at_V(V, 1e-3, d_f)) for V in ACCEPTANCE[kind]]
        lower += [(br.V(d), d) for d in EXTRA_LOWER[kind]]
        upper = [(br.V(UPPER_DELTA[kind]), UPPER_DELTA[kind])]
        upper += [(V, br.delta_at_V(V, d_f + 1e-4)) for V in UPPER_V[kind]]
        for seg, pts in (("lower", lower), ("upper", upper)):
            for _V, d in pts:
                st = br.at(d)
                tab = convergence_table(st, ns)
                res["table"].append(dict(segment=seg, V=float(st.V), delta=float(d),
                                         S=float(st.S), **tab))
                print(f"  {seg:5s} V = {st.V:.5f} delta = {d:.4f}: " + ", ".join(
                    f"{dr} {tab[dr]['rate'][-1]:.7g} (n={ns[-2]}: diff {tab[dr]['diff_to_finest'][-2]:.1e})"
                    for dr in DRIVES))
        for i, (V, d) in enumerate(lower[:len(ACCEPTANCE[kind])]):
            st = br.at(d)
            sharp = {dr: sharp_stability(st, drive=dr).growth_rate for dr in DRIVES}
            fv = fv_rates(st, sharp, dxs)
            res["acceptance"].append(dict(V=V, delta=float(d), S=float(st.S), sharp=sharp, fv=fv))
            for r in fv:
                if r.get("rate") is not None:
                    print(f"    V = {V}: FV {r['drive']:8s} {r['mesh']:7s} dx {r['dx_fine']:.4g} "
                          f"n {r['unknowns']}: {r['rate']:.5g} (sharp {sharp[r['drive']]:.5g}, "
                          f"{100 * r['rel_diff']:+.2f} %)")
            if i == 0:
                res["sawtooth"] = dict(V=V, delta=float(d), k=8, sharp=sharp,
                                       rows=sawtooth(st, sharp))
        # the fold: a real eigenvalue through zero, the leading rate there and its own zero
        crossing = parity_crossing(br, "velocity", d_f - 0.01, d_f + 0.01)
        at_fold = sharp_stability(br.at(d_f), drive="velocity", k=4, vectors=False)
        lead = leading_crossing(br, "velocity", d_f + 1e-3, 2 * d_f)
        res["fold"]["velocity"] = dict(
            real_eigenvalue_zero=crossing,
            dV_crossing_fold=None if crossing is None else crossing["V"] - ext["V_fold"],
            ddelta_crossing_fold=None if crossing is None else crossing["delta"] - d_f,
            leading_rate_at_fold=at_fold.growth_rate,
            eigenvalues_at_fold=[[z.real, z.imag] for z in at_fold.eigenvalues],
            leading_rate_zero_upper=lead)
        d_S = ext["delta_S_min"]
        crossing_S = parity_crossing(br, "stress", 0.8 * d_S, 1.2 * d_S)
        lead_S = leading_crossing(br, "stress", br.delta_at_V(0.5, d_f + 1e-4),
                                  br.delta_at_V(1.0, d_f + 1e-4))
        res["fold"]["stress"] = dict(real_eigenvalue_zero=crossing_S,
                                     ddelta_crossing_S_min=None if crossing_S is None
                                     else crossing_S["delta"] - d_S, leading_rate_zero=lead_S)
        print(f"  velocity: real eigenvalue zero at delta = "
              f"{crossing['delta'] if crossing else float('nan'):.6f} (fold {d_f:.6f}); leading rate "
              f"at the fold {at_fold.growth_rate:.5g}; leading rate zero on the upper branch: {lead}")
        print(f"  stress: real eigenvalue zero at delta = "
              f"{crossing_S['delta'] if crossing_S else float('nan'):.5f} (S min {d_S:.5f}); "
              f"leading rate zero: {lead_S}")
        res["upper"] = upper_verdicts(br, d_f + 1e-4, 6.0, points=12 if quick else 30)
        res["seconds"] = time.perf_counter() - t0
        out["scenes"][kind] = res
    return out


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.bool_):
        return bool(o)
    raise TypeError(type(o).__name__)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer resolutions and spacings")
    ap.add_argument("--out", default=str(RESULTS), help="JSON file to write")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    out = run(quick=args.quick)
    out["seconds"] = time.perf_counter() - t0
    path = pathlib.Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1, default=_json_default))
    print(f"wrote {path} ({out['seconds']:.0f} s)")


if __name__ == "__main__":
    main()
