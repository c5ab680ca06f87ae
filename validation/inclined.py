"""Flow down an incline: both methods side by side, the deep-flow limit, the checks, the published facts.

Writes ``validation/results/inclined.json`` (read by the report section
``validation/reporting/inclined.py``):

* ``window``: theta_min, theta_max and nu_core(theta) in closed form against
  numerical roots of production = dissipation, for both parameter sets and
  the options of the incline;
* ``agreement``: BVP and transient for theta in {20, 22, 24, 26}, H in
  {10, 20, 40}, both parameter sets (e = 0.9, eps = 0.7 and e = 0.7,
  eps = 0.5): the outcomes, their relative differences, the node identities
  and the energy balances of each method, the time of each solve;
* ``mesh``: the transient's differences from the BVP as its spacing halves;
* ``deep``: H = 20, 40, 80, 160 (320 by the BVP): mid-depth nu against
  nu_core, u_s - u against Bagnold's profile, Froude against H/h*;
* ``thin``: branches in H from 20 down to 1 (the smallest depth a scene
  takes) at angles across the window: is there a minimum depth h_stop?
  (``thin_options``: the same with the floor L >= 1 and the 2J prefactor);
* ``edges``: continuation in theta at fixed H beyond the window's ends;
* ``radial``: each g0 of the material at theta = 22, H = 20, by both methods;
* ``flow_rule`` and ``profiles``: the data of the report's figures.

Run::

    python validation/inclined.py            # a few minutes on 2 cores
    python validation/inclined.py --quick    # one case of each part
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

import granflow
from granflow import ANNULAR_PAPER, PLANAR_PAPER, Inclined, ModelOptions
from granflow.physics import closures, incline
from granflow.solvers.bvp.incline import solve_incline
from granflow.solvers.incline_checks import energy_balance, node_checks

HERE = Path(__file__).resolve().parent
OUT = HERE / "results" / "inclined.json"

MATERIALS = {"planar set (e = 0.9, eps = 0.7)": PLANAR_PAPER,
             "annular set (e = 0.7, eps = 0.5)": ANNULAR_PAPER}
OPTIONS = {"printed": None, "floor L >= 1": ModelOptions(correlation_length="floor"),
           "2J prefactor": ModelOptions(correlation_prefactor="2J")}
THETAS = (20.0, 22.0, 24.0, 26.0)
DEPTHS = (10.0, 20.0, 40.0)
DEEP = (20.0, 40.0, 80.0, 160.0, 320.0)
TRANSIENT_DEEP = (20.0, 40.0, 80.0, 160.0)
SPACINGS = (0.2, 0.1, 0.05, 0.025)
THIN_ANGLES = (18.0, 20.0, 22.0, 24.0, 26.0, 28.0, 29.0)
EDGE_DEPTHS = (5.0, 10.0, 20.0, 40.0)
FLOW_RULE_ANGLES = (20.0, 23.0, 26.0)
KEYS = ("u_surface", "u_mean", "u_slip", "mass_flux", "hold_up", "froude")


def _balance(nu, theta, mat, opt):
    """s u' - Gamma of a uniform state at T = 1, from the closures alone."""
    p = closures.pressure(nu, 1.0, mat)
    s = p * math.tan(theta)
    du = s / closures.viscosity(p, 1.0, mat)
    L = closures.correlation_length(nu, 1.0, du, mat, opt)
    return s * du - closures.dissipation(closures.nu2g0(nu, mat), 1.0, L, mat)


def window_table() -> list[dict]:
    rows = []
    for mname, mat in MATERIALS.items():
        for oname, opt in OPTIONS.items():
            lo, hi = incline.angle_window(mat, opt)
            lo_n = brentq(lambda t: _balance(mat.nu_c * (1 - 1e-13), t, mat, opt), 0.1, 1.4, xtol=1e-14)  # noqa: B023
            if opt is not None and opt.correlation_length == "floor":
                hi_n = brentq(lambda t: float(incline.core_correlation_length(t, mat)) - 1.0,  # noqa: B023
                              0.1, 1.5, xtol=1e-14)
            else:
                hi_n = brentq(lambda t: _balance(1e-12, t, mat, opt), 0.1, 1.5, xtol=1e-14)  # noqa: B023
            cores = []
            for th in THETAS:
                t = math.radians(th)
                if not lo < t < hi:
                    cores.append(dict(theta=th, nu_core=None, root=None))
                    continue
                root = brentq(_balance, 1e-9, mat.nu_c - 1e-12, args=(t, mat, opt), xtol=1e-15)
                cores.append(dict(theta=th, nu_core=float(incline.core_volume_fraction(t, mat, opt)),
                                  root=root))
            rows.append(dict(material=mname, options=oname, theta_min=math.degrees(lo),
                             theta_max=math.degrees(hi), theta_min_root=math.degrees(lo_n),
                             theta_max_root=math.degrees(hi_n), cores=cores))
    return rows


def _timed(scene, method, **kw):
    t = time.perf_counter()
    r = granflow.solve(scene, method=method, **kw)
    return r, time.perf_counter() - t


def _checks(res) -> dict:
    if not res.success:
        return {}
    n, e = node_checks(res), energy_balance(res)
    return dict(stress_ratio=n["stress_ratio"], shear_rate=n["shear_rate"], imbalance=e["imbalance"],
                work_imbalance=e["work_imbalance"], base_flux=e["base_flux"])


def agreement(quick: bool) -> list[dict]:
    rows = []
    cases = [(m, th, H) for m in MATERIALS for th in THETAS for H in DEPTHS]
    if quick:
        cases = cases[:1]
    for mname, th, H in cases:
        sc = Inclined(theta=th, H=H, material=MATERIALS[mname])
        ref, t_ref = _timed(sc, "bvp")
        res, t_res = _timed(sc, "transient")
        a, b = ref.summary(), res.summary()
        diff = {k: (b[k] - a[k]) / a[k] for k in KEYS} if ref.success and res.success else {}
        rows.append(dict(material=mname, theta=th, H=H, bvp=a if ref.success else None,
                         transient=b if res.success else None, rel_diff=diff,
                         max_diff=max(abs(v) for v in diff.values()) if diff else None,
                         bvp_seconds=t_ref, transient_seconds=t_res,
                         steps=res.info.get("steps"), n_cells=res.info.get("n_cells"),
                         bvp_route=ref.info.get("route"), bvp_checks=_checks(ref),
                         transient_checks=_checks(res), messages=[ref.message, res.message]))
        print(f"agreement {mname[:7]} theta {th:g} H {H:g}: max diff "
              f"{rows[-1]['max_diff']}", file=sys.stderr)
    return rows


def mesh(quick: bool) -> list[dict]:
    sc = Inclined(theta=22.0, H=10.0)
    ref = granflow.solve(sc, tol=1e-9)
    out = []
    for dx in SPACINGS[:2] if quick else SPACINGS:
        r, t = _timed(sc, "transient", dx_fine=dx, initial=ref)
        out.append(dict(dx=dx, seconds=t, n_cells=r.info.get("n_cells"),
                        rel_diff={k: r.summary()[k] / ref.summary()[k] - 1 for k in KEYS}))
    return out


def deep(quick: bool) -> list[dict]:
    out = []
    for th in THETAS[:1] if quick else THETAS:
        for H in DEEP[:2] if quick else DEEP:
            sc = Inclined(theta=th, H=H)
            row = dict(theta=th, H=H, nu_core=sc.nu_core, A=sc.bagnold_coefficient,
                       h_star=sc.flow_rule_length)
            for method in ("bvp", "transient"):
                if method == "transient" and (H not in TRANSIENT_DEEP or th != 22.0):
                    continue
                r, t = _timed(sc, method)
                if not r.success:
                    row[method] = dict(message=r.message)
                    continue
                y, u, nu = r.y, r.u, r.nu
                depth = H - y
                core = (y > 0.25 * H) & (y < 0.75 * H)
                bag = (u[-1] - u[core]) / (sc.bagnold_coefficient * depth[core] ** 1.5)
                row[method] = dict(nu_mid=float(np.interp(0.5 * H, y, nu)),
                                   nu_mid_minus_core=float(np.interp(0.5 * H, y, nu)) - sc.nu_core,
                                   bagnold_mid=float(np.interp(0.5 * H, y[core], bag)),
                                   bagnold_min=float(bag.min()), bagnold_max=float(bag.max()),
                                   froude_over_bagnold=r.summary()["froude"] * sc.flow_rule_length / H,
                                   seconds=t)
            out.append(row)
            print(f"deep theta {th:g} H {H:g}", file=sys.stderr)
    return out


def thin(quick: bool, options: str = "printed", angles=THIN_ANGLES) -> list[dict]:
    out = []
    for th in angles[2:3] if quick else angles:
        sc = Inclined(theta=th, H=20.0, options=OPTIONS[options])
        if not sc.in_window:
            continue
        b = granflow.branch(sc, 1.0, 20.0, parameter="H")
        i = 0
        if not len(b):
            out.append(dict(theta=th, options=options, success=False, message=b.message))
            continue
        out.append(dict(theta=th, options=options, success=b.success, message=b.message,
                        H_lowest=float(b.value[i]),
                        hold_up_per_H=float(b.hold_up[i] / b.value[i]), froude=float(b.froude[i]),
                        u_slip_over_u_mean=float(b.u_slip[i] / b.u_mean[i]),
                        points=len(b), H=b.value.tolist(), froude_all=b.froude.tolist(),
                        hold_up=b.hold_up.tolist()))
        print(f"thin theta {th:g}: lowest H {b.value[0]:.4g}", file=sys.stderr)
    return out


def edge_below(H: float, step: float = 0.05, max_solves: int = 200) -> dict:
    """How far below theta_min a layer of depth H flows: continuation in theta (window=False)."""
    sc = Inclined(theta=18.0, H=H)
    lo = sc.window[0]
    res = granflow.solve(sc)
    th = 18.0
    solves = 1
    while solves < max_solves and step > 1e-4:
        new = solve_incline(sc.replace(theta=th - step), guess=res, warm_only=True, window=False,
                            max_nodes=5000)
        solves += 1
        if new.success:
            th, res = th - step, new
        else:
            step /= 2
    return dict(H=H, theta_min=lo, theta_lowest=th, below_by=lo - th, solves=solves,
                T_base=float(res.T[0]), u_surface=float(res.u[-1]))


def edges(quick: bool) -> dict:
    below = [edge_below(H) for H in (EDGE_DEPTHS[2:3] if quick else EDGE_DEPTHS)]
    above = []
    for H in EDGE_DEPTHS[2:3] if quick else EDGE_DEPTHS:
        sc = Inclined(theta=24.0, H=H)
        b = granflow.branch(sc, 24.0, sc.window[1])
        above.append(dict(H=H, theta_max=sc.window[1], theta_highest=float(b.value[-1]),
                          hold_up_per_H=float(b.hold_up[-1] / H), message=b.message))
        print(f"edges H {H:g}: highest theta {b.value[-1]:.4g}", file=sys.stderr)
    return dict(below=below, above=above)


def radial(quick: bool) -> list[dict]:
    """Each g0 of the material (granflow.physics.radial) at theta = 22, H = 20, by both methods."""
    from granflow.physics.radial import G0_NAMES
    out = []
    for g0 in G0_NAMES[:1] if quick else G0_NAMES:
        sc = Inclined(theta=22.0, H=20.0, material=PLANAR_PAPER.replace(g0=g0))
        a, b = (granflow.solve(sc, method=m).summary() for m in ("bvp", "transient"))
        ok = a["success"] and b["success"]
        out.append(dict(g0=g0, nu_core=sc.nu_core, A=sc.bagnold_coefficient,
                        bvp=a if a["success"] else None,
                        max_diff=max(abs(b[k] / a[k] - 1) for k in KEYS) if ok else None))
    return out


def flow_rule(quick: bool) -> list[dict]:
    out = []
    for th in FLOW_RULE_ANGLES[1:2] if quick else FLOW_RULE_ANGLES:
        sc = Inclined(theta=th, H=20.0)
        b = granflow.branch(sc, 1.0 if not quick else 5.0, 160.0 if not quick else 40.0, parameter="H")
        out.append(dict(theta=th, h_star=sc.flow_rule_length, H=b.value.tolist(),
                        froude=b.froude.tolist(), message=b.message))
    return out


def profiles() -> list[dict]:
    out = []
    for th in FLOW_RULE_ANGLES:
        sc = Inclined(theta=th, H=20.0)
        for method in ("bvp", "transient"):
            r = granflow.solve(sc, method=method)
            pick = np.linspace(0, r.y.size - 1, min(r.y.size, 120)).round().astype(int)
            out.append(dict(theta=th, method=method, nu_core=sc.nu_core,
                            y=r.y[pick].tolist(), u=r.u[pick].tolist(), nu=r.nu[pick].tolist(),
                            T=r.T[pick].tolist()))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one case of each part")
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    with np.errstate(all="ignore"):
        data = dict(written=dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
                    quick=args.quick, load_average_start=load, machine=platform.platform(),
                    versions=dict(granflow=granflow.__version__, numpy=np.__version__,
                                  python=platform.python_version()),
                    window=window_table(), agreement=agreement(args.quick), mesh=mesh(args.quick),
                    deep=deep(args.quick), thin=thin(args.quick),
                    thin_options=[r for o in ("floor L >= 1", "2J prefactor")
                                  for r in thin(args.quick, o, (20.0, 22.0, 24.0, 26.0))],
                    edges=edges(args.quick),
                    radial=radial(args.quick), flow_rule=flow_rule(args.quick),
                    profiles=profiles())
    data["seconds"] = time.perf_counter() - t0
    data["load_average_end"] = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(data, indent=1, allow_nan=False, default=_plain))
    print(f"written {args.out} in {data['seconds']:.0f} s", file=sys.stderr)
    return 0


def _plain(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    raise TypeError(type(x).__name__)


if __name__ == "__main__":
    sys.exit(main())
