"""Grid convergence of the transient solver and work-precision of both methods, in this run."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from functools import partial

import matplotlib.pyplot as plt
import numpy as np

import granflow
from granflow import Annular, Planar

from .common import Page, Progress, fmt, label_convergence_axes, ok


@dataclass
class Study:
    """Errors of the transient solver at several dx and of the BVP at several tol, one scene."""

    name: str
    ref: object                 # the BVP at tol = 1e-11
    transient: list[dict]
    bvp: list[dict]
    orders: dict


def _errors(r, ref, sc) -> dict:
    """abs(delta - delta_ref), abs(S - S_ref)/S_ref and max abs(u - u_ref)/V at r's own points."""
    du = float(np.max(np.abs(r.u - np.interp(r.y, ref.y, ref.u)))) / sc.V
    return dict(e_delta=abs(r.delta - ref.delta), e_S=abs(r.S - ref.S) / ref.S, e_u=du)


def _timed(fn):
    t = time.perf_counter()
    r = fn()
    return r, time.perf_counter() - t


def study(name, sc, dxs, tols, prog) -> Study:
    ref = granflow.solve_bvp(sc, tol=1e-11, bed_points=20000)
    prog.step()
    lam = sc.decay_length
    rows = []
    for dx in dxs:
        try:
            r, wall = _timed(partial(granflow.solve, sc, method="transient", dx_fine=dx,
                                                    dx_max=lam * dx / 0.1))
        except Exception as exc:
            sys.stderr.write(f"\ntransient dx = {dx} raised {exc}\n")
            r, wall = None, 0.0
        if ok(r):
            rows.append(dict(method="transient", dx=dx, n=r.info.get("n_cells"), seconds=wall,
                             **_errors(r, ref, sc)))
        prog.step()
    bvp_rows = []
    for tol in tols:
        r, wall = _timed(partial(granflow.solve_bvp, sc, tol=tol))
        if ok(r):
            bvp_rows.append(dict(method="bvp", tol=tol, n=r.info.get("nodes"), seconds=wall,
                                 **_errors(r, ref, sc)))
        prog.step()
    orders = {}
    for k in ("e_delta", "e_S", "e_u"):
        pts = [(r["dx"], r[k]) for r in rows if r[k] > 0]
        if len(pts) >= 2:
            orders[k] = float(np.polyfit(np.log([p[0] for p in pts]),
                                         np.log([p[1] for p in pts]), 1)[0])
    return Study(name, ref, rows, bvp_rows, orders)


def _table(page: Page, s: Study) -> None:
    def errs(r):
        return [fmt(r["e_delta"], 3), fmt(r["e_S"], 3), fmt(r["e_u"], 3)]

    tab = [["transient", fmt(r["dx"], 3), fmt(r["n"]), fmt(r["seconds"], 3)] + errs(r)
           for r in s.transient]
    tab += [["bvp", f"tol {fmt(r['tol'], 1)}", fmt(r["n"]), fmt(r["seconds"], 3)] + errs(r)
            for r in s.bvp]
    tab.append(["transient: fitted order", "", "", "", fmt(s.orders.get("e_delta"), 3),
                fmt(s.orders.get("e_S"), 3), fmt(s.orders.get("e_u"), 3)])
    page.add(f"### {s.name} (delta_ref = {fmt(s.ref.delta, 6)}, S_ref = {fmt(s.ref.S, 6)})\n")
    page.table(["method", "dx / tol", "cells / nodes", "seconds", "error delta", "error S",
                "error u/V"], tab)


def _figure(page: Page, studies: list[Study]) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for s in studies:
        mk = "o" if s.name == "planar" else "s"
        dx = [r["dx"] for r in s.transient]
        for key, ls, sym in (("e_S", "-", "$S$"), ("e_delta", "--", "$\\delta$"),
                             ("e_u", ":", "$u/V$")):
            axes[0].loglog(dx, [r[key] for r in s.transient], mk + ls,
                           label=f"{s.name}: {sym} (order {fmt(s.orders.get(key), 2)})")
        axes[1].loglog([r["seconds"] for r in s.transient], [r["e_S"] for r in s.transient], mk + "-",
                       label=f"{s.name}, transient")
        axes[1].loglog([r["seconds"] for r in s.bvp], [max(r["e_S"], 1e-16) for r in s.bvp],
                       mk + "--", mfc="none", label=f"{s.name}, BVP")
    label_convergence_axes(axes, "error", "grid convergence of the transient solver",
                           "work-precision (one run)")
    page.save(fig, "convergence_work_precision.png",
              "Grid convergence (left) and work-precision (right): error of S against wall time, "
              "transient at several resolutions and BVP at several tolerances, same run")


def section(page: Page, quick: bool) -> list[Study]:
    """Errors against a tight BVP for both paper cases (annular only in quick mode)."""
    page.add("## Grid convergence and work-precision\n")
    dxs = [0.4, 0.2, 0.1, 0.05, 0.025] if not quick else [0.4, 0.2, 0.1]
    tols = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8] if not quick else [1e-4, 1e-6]
    scenes = [("planar", Planar(h=70.0, V=2.0, g=0.05)), ("annular", Annular(h=50.0, V=2.5))]
    if quick:
        scenes = scenes[1:]
    prog = Progress(len(scenes) * (len(dxs) + len(tols) + 1), "grid convergence")
    studies = [study(name, sc, dxs, tols, prog) for name, sc in scenes]
    prog.done()
    page.add("Computed in this run against the BVP at tol = 1e-11 (the reference) for the paper's "
             "cases. Transient: default options, the fine-zone spacing dx and the largest bed "
             "cell (lambda dx/0.1) refined together; errors abs(delta - delta_ref), "
             "abs(S - S_ref)/S_ref and max abs(u - u_ref)/V at the solver's own points (cell "
             "centres, BVP nodes), the reference interpolated from 20000 bed points; orders are "
             "least-squares slopes of log error against log dx. The times are wall times of cold "
             "solves on this shared machine (one run, BVP and transient side by side).\n")
    for s in studies:
        _table(page, s)
    _figure(page, studies)
    return studies
