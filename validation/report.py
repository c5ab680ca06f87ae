#!/usr/bin/env python
"""Regenerate the validation report: ``python validation/report.py [--quick]``.

Writes ``validation/report.md`` and its figures in ``validation/figures/``:
the paper's Figs. 2-11 reproduced (BVP curves, transient points where the
transient solver is installed), a table of every claim of sections 2.3 and
3.3 checked against numbers computed in this run, the transcription choices of
the reading notes with their effect, and the sections filled from the JSON
files that the other validation scripts write to ``validation/results/``
(benchmarks, grid convergence, branches and stability, stress test).

``--all`` first reruns the scripts that write those JSON files (the BVP,
transient and branch benchmarks, the stress test and the stability study), so
that ``python validation/report.py --all`` regenerates every number of the
report in one command; ``--quick`` computes coarser sweeps (used by the test
suite); ``--out-dir`` writes the report and its figures somewhere else.
Progress goes to stderr.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import importlib
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

import granflow  # noqa: E402
from granflow import (ANNULAR_PAPER, B_RICHMAN_LIKELY, B_RICHMAN_PRINTED, PLANAR_PAPER,  # noqa: E402
                      Annular, ModelOptions, Planar, onset_velocity)
from granflow.physics.bed import planar_scaled_bed_profile  # noqa: E402
from granflow.solvers.bed_profiles import no_fast_flow_state  # noqa: E402
from granflow.solvers.fast_layer import FastLayer  # noqa: E402

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"

REPRODUCED, PARTLY, NOT_REPRODUCED, NOT_CHECKED = ("reproduced", "partly", "not reproduced",
                                                   "not checkable")
MARKS = (REPRODUCED, PARTLY, NOT_REPRODUCED, NOT_CHECKED)

#: Cases of the profile figures (paper captions of Figs. 2 and 9).
FIG2_CASES = [dict(V=2.0, g=0.05, ls="-"), dict(V=2.0, g=0.5, ls="--"), dict(V=1.0, g=0.05, ls="-.")]
FIG9_CASES = [dict(h=50.0, V=2.5, ls="-"), dict(h=100.0, V=2.5, ls="--"),
              dict(h=200.0, V=2.5, ls="-."), dict(h=50.0, V=1.0, ls=":")]
SIAVOSHI = dict(V=0.0015, g=0.24, hs=(4.0, 7.0, 10.0))


# ----------------------------------------------------------------------------------
# small utilities
# ----------------------------------------------------------------------------------
class Progress:
    """A one-line text progress bar on stderr."""

    def __init__(self, total: int, label: str):
        self.total, self.label, self.n, self.t0 = max(int(total), 1), label, 0, time.perf_counter()

    def step(self, k: int = 1) -> None:
        self.n = min(self.n + k, self.total)
        frac = self.n / self.total
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r{self.label:<28s} [{bar:<30s}] {self.n}/{self.total} "
                         f"{time.perf_counter() - self.t0:6.1f} s")
        if self.n == self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()

    def done(self) -> None:
        if self.n < self.total:
            self.n = self.total - 1
            self.step()


def fmt(x, digits=4) -> str:
    """A number for a table ("n/a" when missing or not finite)."""
    if x is None:
        return "n/a"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    try:
        x = float(x)
    except (TypeError, ValueError):
        return str(x)
    if not math.isfinite(x):
        return "n/a"
    if x != 0 and (abs(x) < 1e-3 or abs(x) >= 1e5):
        return f"{x:.{max(digits - 1, 1)}e}"
    return f"{x:.{digits}g}"


class _Multi(list):
    """Several table rows produced for one case."""


def md_table(header, rows) -> str:
    """A Markdown table; a :class:`_Multi` entry contributes several rows."""
    flat = []
    for r in rows:
        flat.extend(r if isinstance(r, _Multi) else [r])
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in flat:
        out.append("| " + " | ".join(str(c).replace("|", "/") for c in r) + " |")
    return "\n".join(out)


def _cpu_model() -> str:
    """The processor's model name where the OS reports it."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "processor model not reported"


def transient_available() -> tuple[bool, str]:
    """Whether granflow.solvers.transient imports (the solver of issue 3)."""
    try:
        getattr(importlib.import_module("granflow.solvers.transient"), "solve_transient")
    except Exception as exc:  # noqa: BLE001 - any import failure means "not available"
        return False, f"{type(exc).__name__}: {exc}"
    return True, "granflow.solvers.transient"


def solve(scene, method="bvp", **kw):
    """granflow.solve, returning None instead of raising for a missing method."""
    try:
        return granflow.solve(scene, method=method, **kw)
    except ImportError:
        return None


def ok(res) -> bool:
    return res is not None and bool(res.success)


# ----------------------------------------------------------------------------------
# sweeps
# ----------------------------------------------------------------------------------
def trace_delta(scene, deltas, V_stop=math.inf, max_halvings=4):
    """The fast-flow branch by prescribed delta (passes folds): rows (delta, V, S, u_slip).

    Warm starts from the previous point; a failed step is retried from the
    midpoint (at most ``max_halvings`` times), and the trace stops at the first
    step that cannot be passed or once V exceeds ``V_stop``.
    """
    rows, prev = [], None
    for d in deltas:
        targets, res, tries = [d], None, 0
        while targets and tries <= 3 * max_halvings:
            tries += 1
            t = targets[0]
            r = granflow.solve_bvp(scene, delta=t, guess=prev)
            if ok(r):
                rows.append((t, r.scene.V, r.S, r.u_slip))
                prev = r
                targets.pop(0)
                res = r
            else:
                r0 = granflow.solve_bvp(scene, delta=t)  # cold start
                if ok(r0):
                    rows.append((t, r0.scene.V, r0.S, r0.u_slip))
                    prev = r0
                    targets.pop(0)
                    res = r0
                    continue
                last = rows[-1][0] if rows else 0.0
                if len(targets) > 6:
                    break
                targets.insert(0, 0.5 * (last + t))
        if targets or res is None:
            break
        if rows and rows[-1][1] > V_stop:
            break
    rows.sort(key=lambda r: r[0])
    return rows


def continue_V(scene, Vs):
    """Natural continuation in V with warm starts (cold solve as fallback)."""
    out, prev = [], None
    for V in Vs:
        sc = scene.with_V(V)
        r = granflow.solve_bvp(sc, guess=prev) if prev is not None else granflow.solve_bvp(sc)
        if not ok(r) or r.delta <= 0:
            r = granflow.solve_bvp(sc)
        out.append(r)
        prev = r if ok(r) and r.delta > 0 else None
    return out


def continue_g(scene, gs):
    out, prev = [], None
    for g in gs:
        sc = scene.replace(g=g)
        r = granflow.solve_bvp(sc, guess=prev) if prev is not None else None
        if not ok(r):
            r = granflow.solve_bvp(sc)
        out.append(r)
        prev = r if ok(r) and r.delta > 0 else None
    return out


def fold_minimum(rows, scene=None, xtol=1e-4):
    """Smallest V on a traced branch and the delta where it occurs (the lower fold).

    With ``scene`` the minimum of V(delta) is refined by a bounded scalar
    minimisation between the neighbours of the sampled minimum.
    """
    if not rows:
        return math.nan, math.nan
    k = int(np.argmin([r[1] for r in rows]))
    V_min, d_min = rows[k][1], rows[k][0]
    if scene is None or k == 0 or k == len(rows) - 1:
        return V_min, d_min
    from scipy.optimize import minimize_scalar

    def V_of(d):
        r = granflow.solve_bvp(scene, delta=float(d))
        return r.scene.V if ok(r) else math.inf

    res = minimize_scalar(V_of, bounds=(rows[k - 1][0], rows[k + 1][0]), method="bounded",
                          options=dict(xatol=xtol, maxiter=40))
    if math.isfinite(res.fun) and res.fun <= V_min:
        return float(res.fun), float(res.x)
    return V_min, d_min


def no_fast_flow_curve(scene, V_on, n=25):
    """V and S of the delta = 0 state from V = V_on/100 up to its end V_on."""
    if not (math.isfinite(V_on) and V_on > 0):
        return np.array([]), np.array([])
    Vs = np.linspace(0.01 * V_on, V_on, n)
    S = np.array([no_fast_flow_state(scene.with_V(V), np.array([scene.h]))["S"] for V in Vs])
    return Vs, S


def _stability_note() -> str:
    """The annular verdicts of the stability study, if its results file is present."""
    p = RESULTS / "stability_study.json"
    try:
        lines = [v.strip() for v in json.loads(p.read_text()).get("verdict", [])
                 if v.startswith("annular")]
    except (OSError, ValueError, AttributeError):
        lines = []
    if not lines:
        return "stability verdicts: not yet available"
    return (f"the only states with delta falling as V grows are on the lower branch between the "
            f"fold and the onset, not the paper's falling branch; from {p.name}: " + "; ".join(lines))


def _join_text(first, S0, V_on, rtol=0.02):
    """Whether the fast branch, at its smallest delta, meets the end of the delta = 0 state."""
    d, V, S = first[0], first[1], first[2]
    dS, dV = abs(S - S0) / S0, abs(V - V_on) / V_on
    where = f"at delta = {fmt(d)} the fast branch differs from the end of the delta = 0 state by " \
            f"{fmt(100 * dV, 2)} % in V and {fmt(100 * dS, 2)} % in S"
    if dS < rtol and dV < rtol:
        return where + ": the two branches join."
    if dV < rtol:
        return where + ": they meet in V but not in S (S jumps where the fast flow vanishes)."
    return where + ": the two branches do not join."


# ----------------------------------------------------------------------------------
# profile diagnostics
# ----------------------------------------------------------------------------------
def fast_layer_derivatives(res):
    """y, u, u' and (ln u)'' ... on the fast-layer nodes of a BVP result."""
    fl = res.info.get("fast_layer")
    if not fl or res.delta <= 0:
        return None
    sc = res.scene
    x, Y = fl["x"], fl["y"]
    y = sc.h - res.delta * (1.0 - x)
    st = FastLayer(sc).state(y, Y[0], res.S)
    u, du = Y[1], st["du"]
    d2u = np.gradient(du, y)
    dlnu = du / u
    d2lnu = np.gradient(dlnu, y)
    return dict(y=y, u=u, du=du, d2u=d2u, d2lnu=d2lnu)


def sign_changes(f, trim=3):
    """Positions (indices) where a sampled function changes sign, ends trimmed."""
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


# ----------------------------------------------------------------------------------
# the report
# ----------------------------------------------------------------------------------
class Report:
    def __init__(self, out_dir: Path, quick: bool):
        self.out = out_dir
        self.fig_dir = out_dir / "figures"
        self.fig_dir.mkdir(parents=True, exist_ok=True)
        for old in self.fig_dir.glob("*.png"):   # no stale figure survives a rebuild
            old.unlink()
        self.quick = quick
        self.tr_ok, self.tr_msg = transient_available()
        self.parts: list[str] = []
        self.claims: list[tuple] = []
        self.figures: list[str] = []
        self.t0 = time.perf_counter()
        self.timings: dict[str, float] = {}
        self.failures: list[str] = []

    # -- utilities ---------------------------------------------------------------------
    def add(self, text: str) -> None:
        self.parts.append(text.rstrip() + "\n")

    def save(self, fig, name: str, caption: str) -> None:
        path = self.fig_dir / name
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        self.figures.append(name)
        self.add(f"![{caption}](figures/{name})\n\n*{caption}*\n")

    def claim(self, section, text, mark, numbers):
        assert mark in MARKS
        self.claims.append((section, text, mark, numbers))

    def transient(self, scene, in_quick=False):
        """Transient solve (None if unavailable; in quick mode only where ``in_quick``)."""
        if not self.tr_ok or (self.quick and not in_quick):
            return None
        t = time.perf_counter()
        try:
            r = granflow.solve(scene, method="transient")
        except Exception as exc:  # noqa: BLE001 - the report must not die on one point
            sys.stderr.write(f"\ntransient solve of {scene!r} raised {type(exc).__name__}: {exc}\n")
            return None
        self.timings.setdefault("transient solves", 0.0)
        self.timings["transient solves"] += time.perf_counter() - t
        return r

    # -- sections --------------------------------------------------------------------
    def header(self):
        vers = {}
        for mod in ("numpy", "scipy", "matplotlib", "fipy"):
            try:
                vers[mod] = importlib.import_module(mod).__version__
            except Exception:  # noqa: BLE001
                vers[mod] = "not installed"
        try:
            commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE,
                                    capture_output=True, text=True, timeout=10).stdout.strip()
        except Exception:  # noqa: BLE001
            commit = ""
        now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        self.add("# granflow validation report\n")
        self.add("Regenerate with `python validation/report.py` (add `--quick` for the coarse "
                 "subset the tests run). Every number below was computed by the run that wrote "
                 "this file, except the sections read from `validation/results/*.json`, which "
                 "name their source file.\n")
        rows = [("date", now), ("mode", "quick" if self.quick else "full"),
                ("machine", f"{platform.system()} {platform.machine()}, {os.cpu_count()} CPU(s), "
                            f"{_cpu_model()}"),
                ("load average at start", ", ".join(f"{x:.2f}" for x in os.getloadavg())
                 if hasattr(os, "getloadavg") else "n/a"),
                ("python", platform.python_version()), ("granflow", granflow.__version__
                                                         + (f" (git {commit})" if commit else "")),
                ] + [(k, v) for k, v in vers.items()] + [
                ("transient solver", "available" if self.tr_ok else f"not available ({self.tr_msg})")]
        self.add(md_table(["", ""], rows) + "\n")
        self.add("Defaults throughout: Richman's constant B = pi/(12 sqrt 2) = "
                 f"{B_RICHMAN_LIKELY:.4f} (the printed 12 pi/sqrt 2 = {B_RICHMAN_PRINTED:.2f} is a "
                 "variant, see the transcription section), L of Eq. (7) as printed, interface L "
                 "from the fast flow, bed flux (13)/(25) as printed. Planar set: e = 0.9, "
                 "eps = 0.7; annular set: e = 0.7, eps = 0.5; nu_c = 0.587, nu_E = 0.58, "
                 "psi = pi/6 for both.\n")
        self.add("Figs. 1 and 8 of the paper are sketches of the two geometries and are not "
                 "reproduced. In the figures, lines are the BVP (the paper's method) and open symbols "
                 "the transient finite-volume solver started from rest at the same parameters.\n")
        if not self.tr_ok:
            self.add("> The transient (finite-volume) solver is not installed in this build, so "
                     "the figures show the BVP only; rerun this script once it is.\n")

    # Fig. 2 and Fig. 9 --------------------------------------------------------------
    def profiles(self):
        prog = Progress(len(FIG2_CASES) + len(FIG9_CASES), "profiles (Figs. 2, 9)")
        self.fig2 = []
        for k, c in enumerate(FIG2_CASES):
            sc = Planar(h=70.0, V=c["V"], g=c["g"])
            self.fig2.append((c, solve(sc), self.transient(sc, in_quick=k == 0)))
            prog.step()
        self.fig9 = []
        cases9 = FIG9_CASES if not self.quick else FIG9_CASES[:1] + FIG9_CASES[3:]
        for k, c in enumerate(cases9):
            sc = Annular(h=c["h"], V=c["V"])
            self.fig9.append((c, solve(sc), self.transient(sc, in_quick=k == 0)))
            prog.step()
        prog.done()

        self.add("## Fig. 2 — planar velocity profiles\n")
        fig, ax = plt.subplots(figsize=(6, 4.2))
        rows = []
        for c, rb, rt in self.fig2:
            lab = f"$V={c['V']:g}$, $g={c['g']:g}$"
            if ok(rb):
                ax.semilogy(rb.scene.h - rb.y, rb.u, "k" + c["ls"], label=lab)
                ax.axvline(rb.delta, color="0.7", lw=0.6, ls=c["ls"])
            if ok(rt):
                ax.semilogy(*sampled(rt, 70.0, 36), "o", ms=3, mfc="none", color="C0",
                            label="transient (symbols)" if c is FIG2_CASES[0] else None)
            rows.append(self._profile_row(c, rb, rt, f"V={c['V']:g}, g={c['g']:g}"))
        ax.set_xlabel(r"distance from the moving plane, $h-y$")
        ax.set_ylabel(r"$u$")
        ax.set_xlim(0, 70)
        ax.set_ylim(1e-8, 3)
        ax.legend(fontsize=8)
        ax.set_title(r"Fig. 2: planar, $h=70$")
        self.save(fig, "fig2_planar_profiles.png",
                  "Fig. 2: u against the distance from the moving plane, h = 70 "
                  "(grey lines: delta)")
        self.add(md_table(["case", "method", "delta", "S", "u_B/V", "seconds", "vs BVP"], rows) + "\n")

        self.add("## Fig. 9 — annular velocity profiles\n")
        fig, ax = plt.subplots(figsize=(6, 4.2))
        rows = []
        for c, rb, rt in self.fig9:
            lab = f"$h={c['h']:g}$, $V={c['V']:g}$"
            if ok(rb):
                ax.semilogy(rb.scene.h - rb.y, rb.u / rb.scene.V, "k" + c["ls"], label=lab + " (BVP)")
            if ok(rt):
                ax.semilogy(*sampled(rt, 50.0, 26, rt.scene.V), "o", ms=3, mfc="none", color="C0",
                            label="transient (symbols)" if c is FIG9_CASES[0] else None)
            rows.append(self._profile_row(c, rb, rt, f"h={c['h']:g}, V={c['V']:g}"))
        ax.set_xlabel(r"distance from the inner cylinder, $h-y$")
        ax.set_ylabel(r"$u/V$")
        ax.set_xlim(0, 60)
        ax.set_ylim(1e-6, 1.2)
        ax.legend(fontsize=8)
        ax.set_title("Fig. 9: annular")
        self.save(fig, "fig9_annular_profiles.png",
                  "Fig. 9: u/V against the distance from the inner cylinder")
        self.add(md_table(["case", "method", "delta", "S", "u_B/V", "seconds", "vs BVP"], rows) + "\n")

    def _profile_row(self, c, rb, rt, label):
        rows = []
        if ok(rb):
            rows.append([label, "bvp", fmt(rb.delta), fmt(rb.S), fmt(rb.u_slip / rb.scene.V),
                         fmt(rb.seconds, 2), ""])
        else:
            rows.append([label, "bvp", "failed", "", "", "", rb.message if rb is not None else ""])
        if rt is not None:
            if ok(rt) and ok(rb):
                du, rel = profile_difference(rt, rb)
                rows.append([label, "transient", fmt(rt.delta), fmt(rt.S), fmt(rt.u_slip / rt.scene.V),
                             fmt(rt.seconds, 2),
                             f"d delta = {fmt(rt.delta - rb.delta, 2)}, dS/S = "
                             f"{fmt((rt.S - rb.S) / rb.S, 2)}, max du/V = {fmt(du, 2)}"])
            else:
                rows.append([label, "transient", "failed", "", "", fmt(rt.seconds, 2), rt.message])
        # flatten: return a single row per method by joining
        return rows[0] if len(rows) == 1 else _Multi(rows)

    # Figs. 3-6 ---------------------------------------------------------------------------
    def planar_sweeps(self):
        q = self.quick
        sc = Planar(h=70.0, V=2.0, g=0.05)
        deltas = np.concatenate((np.geomspace(0.02 if q else 1e-4, 1.0, 6 if q else 20),
                                 np.linspace(1.25, 16.0, 12 if q else 45)))
        prog = Progress(3, "planar sweeps (Figs. 3-6)")
        self.pl_branch = trace_delta(sc, deltas, V_stop=6.0)
        prog.step()
        gs = np.geomspace(0.005, 1.0, 10 if q else 30)
        self.pl_g = [(g, r) for g, r in zip(gs, continue_g(sc, gs))]
        prog.step()
        Vs = np.linspace(0.6, 6.0, 8 if q else 28)
        self.pl_V = [(V, r) for V, r in zip(Vs, continue_V(sc, Vs))]
        prog.step()
        self.pl_onset = onset_velocity(sc)
        self.pl_V0, self.pl_S0c = no_fast_flow_curve(sc, self.pl_onset)
        self.pl_S0 = self.pl_S0c[-1]
        # transient points
        self.pl_tr_V, self.pl_tr_g = [], []
        if self.tr_ok:
            Vt = [0.3, 0.5, 0.8, 1.2, 2.0, 3.0, 4.0, 5.0] if not q else [2.0]
            gt = [0.01, 0.02, 0.1, 0.2, 0.5, 1.0] if not q else []
            p2 = Progress(len(Vt) + len(gt), "planar transient points")
            for V in Vt:
                self.pl_tr_V.append((V, self.transient(sc.with_V(V))))
                p2.step()
            for g in gt:
                self.pl_tr_g.append((g, self.transient(sc.replace(g=g))))
                p2.step()
            p2.done()

        V_fold, d_fold = fold_minimum(self.pl_branch, sc)
        self.pl_fold = (V_fold, d_fold)
        br = np.array(self.pl_branch)
        # Fig. 3
        self.add("## Figs. 3 and 5 — planar delta(V) and S(V), h = 70, g = 0.05\n")
        self.add("Curves: the BVP with delta prescribed (V is the outcome), so the whole branch is "
                 "drawn through the fold near the onset; dots: natural continuation in V; thick "
                 "grey line: the state without fast flow (delta = 0), which exists for "
                 f"V <= {fmt(self.pl_onset)}. The fast-flow branch turns back at V = {fmt(V_fold)} "
                 f"(delta = {fmt(d_fold)}): between the two values both states exist. At the "
                 f"smallest delta traced ({fmt(self.pl_branch[0][0])}) the fast branch has V = "
                 f"{fmt(self.pl_branch[0][1])} and S = {fmt(self.pl_branch[0][2])}; the delta = 0 "
                 f"state ends at V = {fmt(self.pl_onset)} with S = {fmt(self.pl_S0)}: "
                 + _join_text(self.pl_branch[0], self.pl_S0, self.pl_onset) + "\n")
        self._branch_figures(br, self.pl_V, self.pl_V0, self.pl_S0c, self.pl_tr_V,
                             v_paper=(0.25, "paper's onset $V=0.25$"), V_max=6, numbers=(3, 5),
                             scene="planar", title="planar, $h=70$, $g=0.05$",
                             caption="planar, h = 70, g = 0.05")
        # Figs. 4 and 6
        self.add("## Figs. 4 and 6 — planar delta(g) and S(g), h = 70, V = 2\n")
        for kind in ("delta", "S"):
            fig, ax = plt.subplots(figsize=(5.6, 4))
            good = [(g, r) for g, r in self.pl_g if ok(r)]
            ax.semilogx([g for g, _ in good], [getattr(r, kind) for _, r in good], "k.-",
                        label="BVP")
            trs = [(g, r) for g, r in self.pl_tr_g + [(0.05, r) for V, r in self.pl_tr_V if V == 2.0]
                   if ok(r)]
            if trs:
                ax.semilogx([g for g, _ in trs], [getattr(r, kind) for _, r in trs], "s", color="C0",
                            mfc="none", label="transient")
            ax.set_xlabel(r"$g$")
            ax.set_ylabel(r"$\delta$" if kind == "delta" else r"$S$")
            ax.legend(fontsize=8)
            n = 4 if kind == "delta" else 6
            ax.set_title(f"Fig. {n}: planar, $h=70$, $V=2$")
            self.save(fig, f"fig{n}_planar_{kind}_g.png",
                      f"Fig. {n}: {'thickness of the fast flow' if kind == 'delta' else 'shear stress'}"
                      " against g, planar, h = 70, V = 2")
        fails = [g for g, r in self.pl_g if not ok(r)]
        if fails:
            self.add(f"BVP failures in the g sweep at g = {', '.join(fmt(g, 3) for g in fails)}.\n")

    # Fig. 7 ---------------------------------------------------------------------------
    def siavoshi(self):
        V, g = SIAVOSHI["V"], SIAVOSHI["g"]
        self.add("## Fig. 7 — scaled bed profiles of the Siavoshi et al. experiments\n")
        self.add("The experimental points of Siavoshi et al. are not available to this project, so "
                 "the figure shows the prediction only: Eq. (20) (lines) and the full solution of "
                 "each method (symbols), scaled by its velocity at the moving plane (for delta = 0 "
                 "that is u_E).\n")
        fig, ax = plt.subplots(figsize=(5.6, 4))
        rows, self.fig7 = [], []
        styles = {4.0: "-.", 7.0: "--", 10.0: "-"}
        for h in SIAVOSHI["hs"]:
            sc = Planar(h=h, V=V, g=g)
            rb, rt = solve(sc), self.transient(sc)
            lam = sc.decay_length
            yy = np.linspace(0, h, 200)
            u20 = planar_scaled_bed_profile(yy, 0.0, h, g, lam)
            ax.semilogy(h - yy, u20, "k" + styles[h], label=f"$h={h:g}$, Eq. (20)")
            dev = math.nan
            if ok(rb):
                uE = rb.u[-1]
                ax.semilogy(*sampled(rb, h, 12, uE), "^", ms=4, mfc="none", color="k",
                            label="BVP" if h == SIAVOSHI["hs"][0] else None)
                dev = float(np.max(np.abs(rb.u / uE - planar_scaled_bed_profile(rb.y, rb.delta, h, g, lam))))
            dt = math.nan
            if ok(rt):
                ax.semilogy(*sampled(rt, h, 12, rt.u[-1]), "o", ms=4, mfc="none", color="C0",
                            label="transient" if h == SIAVOSHI["hs"][0] else None)
                dt = float(np.max(np.abs(rt.u / rt.u[-1] - planar_scaled_bed_profile(rt.y, 0.0, h, g, lam))))
            self.fig7.append((h, rb, rt, dev, dt))
            rows.append([fmt(h), fmt(rb.delta) if ok(rb) else "failed", fmt(rb.S) if ok(rb) else "",
                         fmt(dev, 2), fmt(rt.delta) if ok(rt) else ("failed" if rt else "n/a"),
                         fmt(dt, 2), fmt(float(planar_scaled_bed_profile(0.5 * h, 0.0, h, g, lam)))])
        ax.set_xlabel(r"distance from the moving plane, $h-y$")
        ax.set_ylabel(r"$u/u_E$")
        ax.legend(fontsize=7)
        ax.set_title(r"Fig. 7: $V=0.0015$, $g=0.24$")
        self.save(fig, "fig7_siavoshi.png",
                  "Fig. 7: scaled bed velocity u/u_E, V = 0.0015, g = 0.24, h = 4, 7, 10 "
                  "(experimental points not available)")
        self.add(md_table(["h", "BVP delta", "BVP S", "max abs(BVP u/u_E - (20))", "transient delta",
                           "max abs(transient u/u_E - (20))", "(20) at y = h/2"], rows) + "\n")

    # Figs. 10-11 -----------------------------------------------------------------------
    def annular_sweeps(self):
        q = self.quick
        sc = Annular(h=50.0, V=2.5)
        deltas = np.concatenate((np.geomspace(0.02 if q else 1e-4, 1.0, 6 if q else 20),
                                 np.linspace(1.25, 40.0, 14 if q else 60)))
        prog = Progress(2, "annular sweeps (Figs. 10-11)")
        self.an_branch = trace_delta(sc, deltas, V_stop=12.0)
        prog.step()
        Vs = np.concatenate((np.linspace(0.5, 2.5, 5 if q else 17), np.linspace(2.75, 10.0, 5 if q else 30)))
        self.an_V = [(V, r) for V, r in zip(Vs, continue_V(sc, Vs))]
        prog.step()
        self.an_onset = onset_velocity(sc)
        self.an_V0, self.an_S0c = no_fast_flow_curve(sc, self.an_onset)
        self.an_S0 = self.an_S0c[-1]
        self.an_tr = []
        if self.tr_ok:
            Vt = [0.3, 0.5, 1.0, 1.5, 2.5, 4.0, 6.0, 8.0, 10.0] if not q else [2.5]
            p2 = Progress(len(Vt), "annular transient points")
            for V in Vt:
                self.an_tr.append((V, self.transient(sc.with_V(V))))
                p2.step()
            p2.done()
        V_fold, d_fold = fold_minimum(self.an_branch, sc)
        self.an_fold = (V_fold, d_fold)
        br = np.array(self.an_branch)
        self.add("## Figs. 10 and 11 — annular delta(V) and S(V), h = 50\n")
        self.add("As for Figs. 3 and 5: the curve is traced with delta prescribed, dots are natural "
                 f"continuation in V, the thick grey line is the delta = 0 state (exists for V <= "
                 f"{fmt(self.an_onset)}); the fast-flow branch turns back at V = {fmt(V_fold)} "
                 f"(delta = {fmt(d_fold)}). At the smallest delta traced ({fmt(self.an_branch[0][0])}) "
                 f"V = {fmt(self.an_branch[0][1])} and S = {fmt(self.an_branch[0][2])}; the delta = 0 "
                 f"state ends at V = {fmt(self.an_onset)} with S = {fmt(self.an_S0)}: "
                 + _join_text(self.an_branch[0], self.an_S0, self.an_onset) + "\n")
        self._branch_figures(br, self.an_V, self.an_V0, self.an_S0c, self.an_tr,
                             v_paper=(2.5, "paper's maximum, $V\\approx2.5$"), V_max=10,
                             numbers=(10, 11), scene="annular", title="annular, $h=50$",
                             caption="annular, h = 50")

    def _branch_figures(self, br, cont, V0, S0c, transient, *, v_paper, V_max, numbers, scene,
                        title, caption):
        """The delta(V) and S(V) figures of a scene: traced branch, continuation points,
        the delta = 0 state and the transient points."""
        for kind, n in zip(("delta", "S"), numbers):
            fig, ax = plt.subplots(figsize=(5.6, 4))
            col = 0 if kind == "delta" else 2
            m = br[:, 1] <= 1.05 * V_max
            ax.plot(br[m, 1], br[m, col], "k-", label="BVP, fast-flow branch")
            good = [(V, r) for V, r in cont if ok(r)]
            ax.plot([V for V, _ in good], [getattr(r, kind) for _, r in good], "k.", ms=4,
                    label="BVP, continuation in $V$")
            ax.plot(V0, np.zeros_like(V0) if kind == "delta" else S0c,
                    "k-", lw=3, alpha=0.5, label=r"$\delta=0$ state")
            trs = [(V, r) for V, r in transient if ok(r)]
            if trs:
                ax.plot([V for V, _ in trs], [getattr(r, kind) for _, r in trs], "s", color="C0",
                        mfc="none", label="transient")
            ax.axvline(v_paper[0], color="C3", lw=0.8, ls=":", label=v_paper[1])
            ax.set_xlabel(r"$V$")
            ax.set_ylabel(r"$\delta$" if kind == "delta" else r"$S$")
            ax.set_xlim(0, V_max)
            ax.legend(fontsize=8)
            ax.set_title(f"Fig. {n}: {title}")
            self.save(fig, f"fig{n}_{scene}_{kind}_V.png",
                      f"Fig. {n}: {'thickness of the fast flow' if kind == 'delta' else 'shear stress'}"
                      f" against V, {caption}")

    # Claims ---------------------------------------------------------------------------
    def evaluate_claims(self):
        # -- planar sec. 2.3
        Vf, df = self.pl_fold
        on = self.pl_onset
        rel = abs(Vf - 0.25) / 0.25
        self.claim("2.3 / Fig. 3", "For g = 0.05 the fast flow disappears when V < 0.25",
                   REPRODUCED if rel < 0.2 else PARTLY,
                   f"a threshold exists, but the lowest V with fast flow is {fmt(Vf)} (fold, delta = "
                   f"{fmt(df)}) and the delta = 0 state exists up to V = {fmt(on)}; paper 0.25 "
                   f"(factor {fmt(Vf / 0.25, 3)})")
        br = [r for r in self.pl_branch if r[1] >= Vf and r[0] >= df]
        dV = np.diff([r[1] for r in br])
        self.claim("2.3 / Figs. 2, 3", "delta increases with V (h = 70, g = 0.05)",
                   REPRODUCED if len(dV) and np.all(dV > 0) else PARTLY,
                   f"on the branch above the fold V rises monotonically with delta from V = {fmt(Vf)} "
                   f"(delta = {fmt(df)}) to V = {fmt(br[-1][1])} (delta = {fmt(br[-1][0])})"
                   + ("" if np.all(dV > 0) else "; not monotone"))
        good = [(g, r) for g, r in self.pl_g if ok(r)]
        dg = np.array([r.delta for _, r in good])
        mono = bool(np.all(np.diff(dg) < 0))
        self.claim("2.3 / Figs. 2, 4", "delta decreases with g (h = 70, V = 2)",
                   REPRODUCED if mono else PARTLY,
                   f"delta = {fmt(dg[0])} at g = {fmt(good[0][0], 3)} down to {fmt(dg[-1])} at g = "
                   f"{fmt(good[-1][0], 3)}, {'monotone' if mono else 'not monotone'} over "
                   f"{len(good)} points")
        Sb = np.array([r[2] for r in self.pl_branch])
        Vb = np.array([r[1] for r in self.pl_branch])
        k = int(np.argmin(Sb))
        above = np.diff(Sb[k:]) > 0
        mono_above = bool(np.all(above)) if above.size else False
        self.claim("2.3 / Fig. 5", "S always increases with V (h = 70, g = 0.05)",
                   PARTLY if mono_above else NOT_REPRODUCED,
                   f"S increases with V only above V = {fmt(Vb[k])} (minimum S = {fmt(Sb[k])} at "
                   f"delta = {fmt(self.pl_branch[k][0])}; {'monotone' if mono_above else 'not monotone'}"
                   f" from there to V = {fmt(Vb[-1])}, S = {fmt(Sb[-1])}); on the upper branch "
                   f"between the fold (V = {fmt(Vf)}) and V = {fmt(Vb[k])} S decreases as V grows "
                   f"(along the branch S falls from {fmt(Sb[0])} at delta = "
                   f"{fmt(self.pl_branch[0][0])} to the minimum); the delta = 0 state has "
                   f"S from {fmt(self.pl_S0c[0])} (V = {fmt(self.pl_V0[0], 3)}) to {fmt(self.pl_S0)} at its "
                   f"end, V = {fmt(self.pl_onset)}")
        Sg = np.array([r.S for _, r in good])
        mono_g = bool(np.all(np.diff(Sg) > 0))
        self.claim("2.3 / Fig. 6", "S always increases with g (h = 70, V = 2)",
                   REPRODUCED if mono_g else PARTLY,
                   f"S = {fmt(Sg[0])} at g = {fmt(good[0][0], 3)} to {fmt(Sg[-1])} at g = "
                   f"{fmt(good[-1][0], 3)}, {'monotone' if mono_g else 'not monotone'}")
        fits = [bed_exponential_fit(rb) for c, rb, rt in self.fig2 if ok(rb)]
        self.claim("2.3 / Fig. 2", "Exponential behaviour of (18) in the slow flow (semi-log plot)",
                   REPRODUCED if all(f["r2"] > 0.99 for f in fits) else PARTLY,
                   "ln u linear in y for 1e-6 < u/u_E < 0.1: R^2 = " + ", ".join(fmt(f["r2"], 6) for f in fits)
                   + "; decay length of u = " + ", ".join(fmt(f["length"]) for f in fits)
                   + f" (2 lambda = {fmt(2 * Planar().decay_length)})")
        nofast = [h for h, rb, rt, dev, dt in self.fig7 if ok(rb) and rb.delta == 0]
        devs = [dev for h, rb, rt, dev, dt in self.fig7]
        self.claim("2.3 / Fig. 7", "No fast flow at V = 0.0015, g = 0.24 (Siavoshi cases)",
                   REPRODUCED if len(nofast) == len(self.fig7) else NOT_REPRODUCED,
                   f"delta = 0 for h = {', '.join(fmt(h) for h in nofast)}; the full solution equals "
                   f"(20) to max abs(u/u_E - (20)) = {fmt(max(devs), 2)}")
        self.claim("2.3 / Fig. 7", "Good agreement with the experiments of Siavoshi et al.",
                   NOT_CHECKED, "the experimental points are not available to this project; only "
                   "the prediction (20) is drawn")
        # -- annular sec. 3.3
        slips = [(c, rb.u_slip / rb.scene.V) for c, rb, rt in self.fig9 if ok(rb)]
        self.claim("3.3 / Fig. 9", "A slip velocity at the inner cylinder (y = h)",
                   REPRODUCED if all(s > 0.01 for _, s in slips) else PARTLY,
                   "u_B/V = " + ", ".join(f"{fmt(s, 3)} (h={c['h']:g}, V={c['V']:g})" for c, s in slips))
        fits = [(c, bed_exponential_fit(rb)) for c, rb, rt in self.fig9 if ok(rb)]
        self.claim("3.3 / Fig. 9", "Exponential behaviour in the slow flow",
                   REPRODUCED if all(f["r2"] > 0.99 for _, f in fits) else PARTLY,
                   "fit of ln u in y for 1e-6 < u/u_E < 0.1: R^2 = "
                   + ", ".join(f"{fmt(f['r2'], 6)} (h={c['h']:g})" for c, f in fits)
                   + f"; decay lengths {', '.join(fmt(f['length']) for _, f in fits)} "
                     f"(2 lambda = {fmt(2 * Annular().decay_length)})")
        conc = {(c["h"], c["V"]): concavity(rb) for c, rb, rt in self.fig9 if ok(rb)}
        c50 = conc.get((50.0, 2.5), dict(n_u=0, n_lnu=0, where_lnu=[]))
        others = {k: v for k, v in conc.items() if k != (50.0, 2.5)}
        self.claim("3.3 / Fig. 9", "A change of concavity of the velocity profile in the fast flow "
                   "at h = 50, V = 2.5",
                   REPRODUCED if c50["n_lnu"] > 0 else NOT_REPRODUCED,
                   f"in the semi-log plot (ln u against y) the fast-flow profile of h = 50, V = 2.5 has "
                   f"{c50['n_lnu']} inflection point(s), at h - y = "
                   + (", ".join(fmt(w, 3) for w in c50["where_lnu"]) or "none")
                   + "; other cases: "
                   + "; ".join(f"h = {k[0]:g}, V = {k[1]:g}: {v['n_lnu']} at h - y = "
                               + (", ".join(fmt(w, 3) for w in v["where_lnu"]) or "none")
                               for k, v in others.items())
                   + f". In linear axes u is convex throughout the fast flow ({c50['n_u']} sign "
                     "changes of d2u/dy2)")
        d9 = {(c["h"], c["V"]): rb.delta for c, rb, rt in self.fig9 if ok(rb)}
        hs = sorted(h for h, V in d9 if V == 2.5)
        inc_h = all(d9[(hs[i], 2.5)] < d9[(hs[i + 1], 2.5)] for i in range(len(hs) - 1))
        inc_V = d9.get((50.0, 1.0), math.inf) < d9.get((50.0, 2.5), -math.inf)
        self.claim("3.3 / Fig. 9", "delta increases with h and with V",
                   REPRODUCED if inc_h and inc_V and len(hs) > 1 else (PARTLY if inc_V else NOT_REPRODUCED),
                   "delta = " + ", ".join(f"{fmt(v)} (h={h:g}, V={V:g})" for (h, V), v in sorted(d9.items())))
        Vf, df = self.an_fold
        self.claim("3.3 / Fig. 10", "delta = 0 when V < 0.1 (h = 50)",
                   REPRODUCED if abs(Vf - 0.1) < 0.02 else PARTLY,
                   f"delta = 0 is indeed the only state below V = {fmt(Vf)} (fold of the fast branch at "
                   f"delta = {fmt(df)}; the delta = 0 state exists up to V = {fmt(self.an_onset)}), so "
                   f"the threshold is {fmt(Vf / 0.1, 3)} times the paper's 0.1")
        good = [(V, r) for V, r in self.an_V if ok(r) and r.delta > 0]
        Vv = np.array([V for V, _ in good])
        dv = np.array([r.delta for _, r in good])
        Sv = np.array([r.S for _, r in good])
        kd, ks = int(np.argmax(dv)), int(np.argmax(Sv))
        br = np.array(self.an_branch)
        dVb = np.diff(br[:, 1])
        mono_branch = bool(np.all(dVb[br[:-1, 0] >= df] > 0))
        interior_d = 0 < kd < len(dv) - 1
        self.claim("3.3 / Fig. 10", "delta has a maximum near V = 2.5, then decreases slightly and "
                   "saturates",
                   REPRODUCED if interior_d and abs(Vv[kd] - 2.5) < 1.0 else NOT_REPRODUCED,
                   f"over V in [{fmt(Vv[0])}, {fmt(Vv[-1])}] the largest delta is {fmt(dv[kd])} at V = "
                   f"{fmt(Vv[kd])}{' (end of the range: no maximum)' if not interior_d else ''}; "
                   f"delta = {fmt(np.interp(2.5, Vv, dv))} at V = 2.5, {fmt(np.interp(5.0, Vv, dv))} at "
                   f"V = 5, {fmt(dv[-1])} at V = {fmt(Vv[-1])}; the delta-parametrised branch is "
                   f"{'monotone' if mono_branch else 'not monotone'} in V above the fold (up to delta = "
                   f"{fmt(br[-1, 0])}, V = {fmt(br[-1, 1])})")
        interior_s = 0 < ks < len(Sv) - 1
        self.claim("3.3 / Fig. 11", "S has a maximum (near V = 2.5), then decreases markedly",
                   REPRODUCED if interior_s and Sv[-1] < 0.9 * Sv[ks] else NOT_REPRODUCED,
                   f"largest S = {fmt(Sv[ks])} at V = {fmt(Vv[ks])}"
                   f"{' (end of the range: no maximum)' if not interior_s else ''}; S = "
                   f"{fmt(np.interp(2.5, Vv, Sv))} at V = 2.5, {fmt(Sv[-1])} at V = {fmt(Vv[-1])}")
        dec_d = [V2 for (V, r), (V2, r2) in zip(good[:-1], good[1:]) if r2.delta < r.delta]
        dec_S = [V2 for (V, r), (V2, r2) in zip(good[:-1], good[1:]) if r2.S < r.S]
        txt = (f"delta decreases with V at V = {', '.join(fmt(v) for v in dec_d)}" if dec_d else
               f"delta increases with V at all {len(good)} continuation points in [{fmt(Vv[0])}, "
               f"{fmt(Vv[-1])}]")
        txt += (f"; S decreases with V only up to V = {fmt(max(dec_S))}, below its minimum near the "
                f"onset, never after a maximum" if dec_S and not interior_s else
                "; S increases with V at every point" if not dec_S else
                f"; S decreases with V at V = {', '.join(fmt(v) for v in dec_S)}")
        self.claim("3.3 / Figs. 10, 11", "The states on which delta and S decrease with V (after "
                   "their maximum) may be unstable", NOT_CHECKED,
                   txt + (": the falling branch of the paper does not exist with the default model, "
                          "so its stability cannot be checked here" if not dec_d and not interior_d
                          else "") + "; " + _stability_note())
        self.add("## Claims of sections 2.3 and 3.3\n")
        self.add("Each claim is checked with the default model (printed equations, B = pi/(12 sqrt 2)) "
                 "by the BVP, with numbers from this run. Marks: reproduced / partly / not reproduced "
                 "/ not checkable.\n")
        self.add(md_table(["section / figure", "claim of the paper", "mark", "numbers behind the mark"],
                          [list(c) for c in self.claims]) + "\n")
        counts = {m: sum(c[2] == m for c in self.claims) for m in MARKS}
        self.add("Summary: " + ", ".join(f"{n} {m}" for m, n in counts.items()) + ".\n")

    # Transcription variants ----------------------------------------------------------------
    def variants(self):
        variants = [
            ("default (B = pi/(12 sqrt 2), L printed, interface L fast, bed flux paper)", {}, {}),
            ("B = 12 pi / sqrt 2 (as printed)", dict(B=B_RICHMAN_PRINTED), {}),
            ("L of Eq. (7) floored at 1 below nu = 0.49", {}, dict(correlation_length="floor")),
            ("interface L from Eq. (16) (bed)", {}, dict(interface_L="bed")),
            ("bed flux continuous with (5)", {}, dict(bed_flux="continuous")),
        ]
        if self.quick:
            variants = variants[:2]
        prog = Progress(2 * len(variants), "transcription variants")
        rows, vals = [], []
        small = np.geomspace(0.02, 3.0, 6 if self.quick else 12)
        Vlist = np.linspace(0.75, 10.0, 6 if self.quick else 20)
        for name, mkw, okw in variants:
            for kind in ("planar", "annular"):
                t_row = time.perf_counter()
                base = PLANAR_PAPER if kind == "planar" else ANNULAR_PAPER
                mat = base.replace(**mkw) if mkw else base
                opts = ModelOptions(**okw)
                sc = (Planar(h=70.0, V=2.0, g=0.05, material=mat, options=opts) if kind == "planar"
                      else Annular(h=50.0, V=2.5, material=mat, options=opts))
                r = granflow.solve_bvp(sc)
                fold, _ = fold_minimum(trace_delta(sc, small), sc)
                nu_min = float(np.min(r.nu)) if ok(r) else math.nan
                dmax, interior = "", None
                if kind == "annular":
                    cv = [(V, x) for V, x in zip(Vlist, continue_V(sc, Vlist)) if ok(x) and x.delta > 0]
                    if cv:
                        d = [x.delta for _, x in cv]
                        k = int(np.argmax(d))
                        interior = 0 < k < len(d) - 1
                        dmax = (f"max {fmt(d[k])} at V = {fmt(cv[k][0])}"
                                + (" (interior)" if interior else " (end of range)"))
                vals.append((name, kind, r.delta if ok(r) else math.nan, r.S if ok(r) else math.nan,
                             r.u_slip / sc.V if ok(r) else math.nan, onset_velocity(sc), fold, interior))
                rows.append([name, kind, fmt(r.delta) if ok(r) else "failed", fmt(r.S) if ok(r) else "",
                             fmt(r.u_slip / sc.V) if ok(r) else "", fmt(onset_velocity(sc)), fmt(fold),
                             fmt(nu_min), dmax, fmt(time.perf_counter() - t_row, 2)])
                prog.step()
        prog.done()
        self.add("## Transcription choices of the reading notes and what each changes\n")
        self.add("Computed by the BVP for the paper's cases (planar h = 70, V = 2, g = 0.05; annular "
                 "h = 50, V = 2.5). 'onset V' is the largest V of the delta = 0 state, 'lowest fast V' "
                 "the smallest V on the fast-flow branch traced by prescribed delta from delta = 0.02 "
                 "(a fold when it lies inside that trace, refined by a scalar minimisation); the paper's thresholds are 0.25 (planar) and 0.1 "
                 "(annular). 'min nu' is the smallest volume fraction anywhere: where it stays above "
                 "0.49 the floor of L below nu = 0.49 cannot act. The last column is the largest "
                 "delta found by continuation in V over [0.75, 10] (annular), the paper reporting an "
                 "interior maximum near V = 2.5.\n")
        self.add(md_table(["variant", "scene", "delta", "S", "u_B/V", "onset V", "lowest fast V", "min nu",
                           "delta(V) maximum", "seconds"], rows) + "\n")
        base = {v[1]: v for v in vals if v[0] == variants[0][0]}
        lines = []
        for v in vals:
            if v[0] == variants[0][0]:
                continue
            b = base[v[1]]
            lines.append(f"- {v[0]}, {v[1]}: delta {fmt(b[2])} -> {fmt(v[2])} "
                         f"({fmt(100 * (v[2] - b[2]) / b[2], 3)} %), S {fmt(b[3])} -> {fmt(v[3])} "
                         f"({fmt(100 * (v[3] - b[3]) / b[3], 3)} %), u_B/V {fmt(b[4], 3)} -> {fmt(v[4], 3)}, "
                         f"onset V {fmt(b[5])} -> {fmt(v[5])}, lowest fast V {fmt(b[6])} -> {fmt(v[6])}")
        self.add("Change of each variant against the default:\n\n" + "\n".join(lines) + "\n")
        paper_on = dict(planar=0.25, annular=0.1)
        near = [f"{v[0]} ({v[1]})" for v in vals
                if min(abs(v[5] - paper_on[v[1]]), abs(v[6] - paper_on[v[1]])) < 0.2 * paper_on[v[1]]]
        maxima = [v[0] for v in vals if v[7]]
        self.add("Variants whose onset or lowest fast V lies within 20 % of the paper's threshold: "
                 + (", ".join(near) if near else "none") + ". Variants with an interior maximum of "
                 "delta(V) (annular, V in [0.75, 10]): " + (", ".join(maxima) if maxima else "none")
                 + ".\n")

    # Grid convergence and work-precision, computed here ------------------------------------
    def convergence(self):
        self.add("## Grid convergence and work-precision\n")
        if not self.tr_ok:
            self.add("Grid convergence of the transient solver: not yet available (the transient "
                     "solver is not installed in this build).\n")
            return
        dxs = [0.4, 0.2, 0.1, 0.05, 0.025] if not self.quick else [0.4, 0.2, 0.1]
        tols = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8] if not self.quick else [1e-4, 1e-6]
        scenes = [("planar", Planar(h=70.0, V=2.0, g=0.05)), ("annular", Annular(h=50.0, V=2.5))]
        if self.quick:
            scenes = scenes[1:]
        prog = Progress(len(scenes) * (len(dxs) + len(tols) + 1), "grid convergence")
        self.conv = {}
        for name, sc in scenes:
            ref = granflow.solve_bvp(sc, tol=1e-11, bed_points=20000)
            prog.step()
            lam = sc.decay_length
            rows = []
            for dx in dxs:
                t = time.perf_counter()
                try:
                    r = granflow.solve(sc, method="transient", dx_fine=dx, dx_max=lam * dx / 0.1)
                except Exception as exc:  # noqa: BLE001
                    sys.stderr.write(f"\ntransient dx = {dx} raised {exc}\n")
                    r = None
                wall = time.perf_counter() - t
                if ok(r):
                    du = float(np.max(np.abs(r.u - np.interp(r.y, ref.y, ref.u)))) / sc.V
                    rows.append(dict(method="transient", dx=dx, n=r.info.get("n_cells"), seconds=wall,
                                     e_delta=abs(r.delta - ref.delta), e_S=abs(r.S - ref.S) / ref.S,
                                     e_u=du))
                prog.step()
            bvp_rows = []
            for tol in tols:
                t = time.perf_counter()
                r = granflow.solve_bvp(sc, tol=tol)
                wall = time.perf_counter() - t
                if ok(r):
                    du = float(np.max(np.abs(r.u - np.interp(r.y, ref.y, ref.u)))) / sc.V
                    bvp_rows.append(dict(method="bvp", tol=tol, n=r.info.get("nodes"), seconds=wall,
                                         e_delta=abs(r.delta - ref.delta),
                                         e_S=abs(r.S - ref.S) / ref.S, e_u=du))
                prog.step()
            self.conv[name] = (rows, bvp_rows, ref)
        prog.done()
        self.add("Computed in this run against the BVP at tol = 1e-11 (the reference) for the paper's "
                 "cases. Transient: default options, the fine-zone spacing dx and the largest bed "
                 "cell (lambda dx/0.1) refined together; errors abs(delta - delta_ref), "
                 "abs(S - S_ref)/S_ref and max abs(u - u_ref)/V at the solver's own points (cell "
                 "centres, BVP nodes), the reference interpolated from 20000 bed points; orders are least-squares "
                 "slopes of log error against log dx. The times are wall times of cold solves on "
                 "this shared machine (one run, BVP and transient side by side).\n")
        for name, (rows, bvp_rows, ref) in self.conv.items():
            orders = {}
            for k in ("e_delta", "e_S", "e_u"):
                pts = [(r["dx"], r[k]) for r in rows if r[k] > 0]
                if len(pts) >= 2:
                    orders[k] = float(np.polyfit(np.log([p[0] for p in pts]),
                                                 np.log([p[1] for p in pts]), 1)[0])
            tab = [["transient", fmt(r["dx"], 3), fmt(r["n"]), fmt(r["seconds"], 3), fmt(r["e_delta"], 3),
                    fmt(r["e_S"], 3), fmt(r["e_u"], 3)] for r in rows]
            tab += [["bvp", f"tol {fmt(r['tol'], 1)}", fmt(r["n"]), fmt(r["seconds"], 3),
                     fmt(r["e_delta"], 3), fmt(r["e_S"], 3), fmt(r["e_u"], 3)] for r in bvp_rows]
            tab.append(["transient: fitted order", "", "", "", fmt(orders.get("e_delta"), 3),
                        fmt(orders.get("e_S"), 3), fmt(orders.get("e_u"), 3)])
            self.add(f"### {name} (delta_ref = {fmt(ref.delta, 6)}, S_ref = {fmt(ref.S, 6)})\n")
            self.add(md_table(["method", "dx / tol", "cells / nodes", "seconds", "error delta",
                               "error S", "error u/V"], tab) + "\n")
            self.conv[name] = (rows, bvp_rows, ref, orders)
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        for name, (rows, bvp_rows, ref, orders) in self.conv.items():
            mk = "o" if name == "planar" else "s"
            axes[0].loglog([r["dx"] for r in rows], [r["e_S"] for r in rows], mk + "-",
                           label=f"{name}: $S$ (order {fmt(orders.get('e_S'), 2)})")
            axes[0].loglog([r["dx"] for r in rows], [r["e_delta"] for r in rows], mk + "--",
                           label=f"{name}: $\\delta$ (order {fmt(orders.get('e_delta'), 2)})")
            axes[0].loglog([r["dx"] for r in rows], [r["e_u"] for r in rows], mk + ":",
                           label=f"{name}: $u/V$ (order {fmt(orders.get('e_u'), 2)})")
            axes[1].loglog([r["seconds"] for r in rows], [r["e_S"] for r in rows], mk + "-",
                           label=f"{name}, transient")
            axes[1].loglog([r["seconds"] for r in bvp_rows], [max(r["e_S"], 1e-16) for r in bvp_rows],
                           mk + "--", mfc="none", label=f"{name}, BVP")
        _label_convergence_axes(axes, "error", "grid convergence of the transient solver",
                                "work-precision (one run)")
        self.save(fig, "convergence_work_precision.png",
                  "Grid convergence (left) and work-precision (right): error of S against wall time, "
                  "transient at several resolutions and BVP at several tolerances, same run")

    # Sections from other scripts -----------------------------------------------------------
    def external(self):
        found = False
        for name in ("transient_benchmark.json", "bvp_benchmark.json", "convergence.json",
                     "grid_convergence.json", "work_precision.json"):
            p = RESULTS / name
            if p.exists():
                found = True
                if name == "bvp_benchmark.json" and self._render_bvp_benchmark(p):
                    continue
                if name == "transient_benchmark.json" and self._render_transient_benchmark(p):
                    continue
                self._render_json(p, "benchmark")
        if not found:
            self.add("Benchmarks from `validation/results/`: not yet available (no "
                     "`transient_benchmark.json` or `bvp_benchmark.json` found).\n")
        self.add("## Branches and stability (issue 4)\n")
        files = sorted(list(RESULTS.glob("*branch*.json")) + list(RESULTS.glob("*stabil*.json")))
        if files:
            for p in files:
                if p.name == "stability_study.json" and self._render_stability(p):
                    continue
                self._render_json(p, "stability")
        else:
            self.add("Not yet available: no branch or stability results in `validation/results/`.\n")
        self._copy_pngs(("branch", "stabil"))
        self.add("## Numerical stress test (issue 6)\n")
        p = RESULTS / "stress_test.json"
        if p.exists():
            self._render_stress(p)
        else:
            self.add("Not yet available: `validation/results/stress_test.json` not found.\n")

    def _copy_pngs(self, keys):
        pngs = []
        for d in (RESULTS, HERE.parent / "examples" / "output"):
            if d.exists():
                pngs += sorted(d.glob("*.png"))
        for png in pngs:
            if any(k in png.name for k in keys):
                shutil.copy(png, self.fig_dir / png.name)
                self.figures.append(png.name)
                self.add(f"![{png.stem}](figures/{png.name})\n\n*{png.name} (copied from "
                         f"{png.parent.parent.name}/{png.parent.name}/)*\n")

    def _render_stability(self, p: Path) -> bool:
        """The study of examples/stability_decreasing_branch.py; False if the layout is unknown."""
        try:
            data = json.loads(p.read_text())
            scenes = data["scenes"]
        except (OSError, KeyError, json.JSONDecodeError):
            return False
        mtime = _dt.datetime.fromtimestamp(p.stat().st_mtime, _dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        self.add(f"### Stability study (from `validation/results/{p.name}`, written {mtime}; "
                 f"{fmt(data.get('seconds'), 3)} s; V in {data.get('V_range')})\n")
        try:
            verdict = data.get("verdict") or []
            if verdict:
                self.add("Verdict of the study:\n\n" + "\n".join(
                    ("    - " if v.startswith(" ") else "- ") + v.strip() for v in verdict) + "\n")
            rows, nl = [], []
            for name, d in scenes.items():
                on = d.get("onset", {})
                rows.append([name, "; ".join(f"V = {fmt(f['V'])}, delta = {fmt(f['delta'])}"
                                             for f in d.get("folds", [])),
                             "; ".join(f"[{fmt(a)}, {fmt(b)}]" for a, b in d.get("decreasing_segments", [])),
                             fmt(on.get("no_fast_end")), fmt(on.get("fast_end")), fmt(on.get("connected")),
                             fmt(d.get("delta_max_in_range"))])
                for c in d.get("nonlinear_checks", []):
                    lin, non = c.get("growth_rate"), c.get("nonlinear_rate")
                    rel = abs(non - lin) / abs(lin) if lin and non is not None else None
                    nl.append([name, c.get("drive"), fmt(c.get("V")), fmt(c.get("delta")), fmt(lin),
                               fmt(non), fmt(rel, 2), c.get("verdict")])
            self.add(md_table(["scene", "folds", "delta decreasing with V on", "delta = 0 state ends at V",
                               "fast branch ends at V", "connected", "largest delta in range"], rows) + "\n")
            if nl:
                self.add("Linear growth rate against the rate measured in a nonlinear (physical-time) "
                         "run perturbed along the leading mode:\n")
                self.add(md_table(["scene", "drive", "V", "delta", "linear rate", "nonlinear rate",
                                   "relative difference", "verdict"], nl) + "\n")
            var = data.get("variants") or {}
            if var:
                self.add("Does any variant produce the paper's maximum of delta(V) (annular, h = 50)?\n")
                self.add(md_table(["variant", "largest delta", "at V", "largest S", "at V",
                                   "interior maximum", "decreasing segments above V = 1"],
                                  [[k, fmt(v.get("delta_max")), fmt(v.get("V_of_delta_max")),
                                    fmt(v.get("S_max")), fmt(v.get("V_of_S_max")),
                                    fmt(v.get("interior_maximum")),
                                    fmt(len(v.get("decreasing_segments_above_V1") or []))]
                                   for k, v in var.items()]) + "\n")
            fig, axes = plt.subplots(len(scenes), 2, figsize=(10, 3.6 * len(scenes)), squeeze=False)
            for row, (name, d) in zip(axes, scenes.items()):
                for drive, mk in (("velocity", "o"), ("stress", "^")):
                    b = d.get(drive)
                    if not b:
                        continue
                    V = np.asarray(b["V"], float)
                    de = np.asarray(b["delta"], float)
                    st = np.asarray(b["stable"], float)
                    gr = np.asarray(b["growth_rate"], float)
                    if drive == "velocity":
                        row[0].plot(V, de, "k-", lw=0.8)
                        row[0].plot(V[st == 1], de[st == 1], "o", color="C0", ms=4, label="stable (V driven)")
                        row[0].plot(V[st == 0], de[st == 0], "x", color="C3", ms=5, label="unstable (V driven)")
                    row[1].plot(V, gr, mk, ms=3, label=f"{drive}-driven wall")
                row[0].set_xlabel(r"$V$")
                row[0].set_ylabel(r"$\delta$")
                row[0].set_title(f"{name}: branch and verdicts")
                row[0].legend(fontsize=7)
                row[1].axhline(0, color="0.5", lw=0.6)
                row[1].set_yscale("symlog", linthresh=1.0)
                row[1].set_xlabel(r"$V$")
                row[1].set_ylabel("growth rate")
                row[1].set_title(f"{name}: leading growth rate")
                row[1].legend(fontsize=7)
            fig.tight_layout()
            self.save(fig, "stability_study.png", f"From {p.name}: the traced branches with their "
                      "stability verdicts (left) and the leading growth rate under velocity and stress "
                      "driving (right)")
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            self.add(f"(part of `{p.name}` has an unexpected layout: {type(exc).__name__}: {exc})\n")
        return True

    def _render_transient_benchmark(self, p: Path) -> bool:
        """The transient benchmark (validation/bench_transient.py); False if the layout is unknown."""
        try:
            data = json.loads(p.read_text())
            sweep, conv, wp = data["sweep"], data["convergence"], data["work_precision"]
        except (OSError, KeyError, json.JSONDecodeError):
            return False
        mtime = _dt.datetime.fromtimestamp(p.stat().st_mtime, _dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        self.add(f"### Transient benchmark (from `validation/results/{p.name}`, written {mtime}"
                 f"{', quick run' if data.get('quick') else ''}; "
                 f"{fmt(data.get('total_seconds'), 3)} s)\n")
        try:
            rows = [[r.get("set"), r.get("scene"), fmt(r.get("h")), fmt(r.get("V")), fmt(r.get("g")),
                     fmt(r.get("delta_bvp")), fmt(r.get("delta")),
                     fmt(abs(r["delta"] - r["delta_bvp"]) if r.get("success") else None, 2),
                     fmt(abs(r["S"] - r["S_bvp"]) / r["S_bvp"] if r.get("success") else None, 2),
                     fmt(r.get("t_transient"), 3), fmt(r.get("t_bvp"), 3), fmt(r.get("passed"))]
                    for r in sweep]
            self.add("Accuracy against the BVP at the default resolution (tolerance on delta: "
                     "max(1e-3 delta, 0.01); on S: 1e-3 relative):\n")
            self.add(md_table(["set", "scene", "h", "V", "g", "delta BVP", "delta transient",
                               "|d delta|", "|dS|/S", "transient [s]", "BVP [s]", "passed"], rows) + "\n")
            self.add(f"{sum(bool(r.get('passed')) for r in sweep)} of {len(sweep)} cases pass.\n")
            for c in conv:
                keys = [k for k in c["points"][0] if k.startswith("err_")]
                tab = [[fmt(q.get("dx_fine"), 3), fmt(q.get("n_cells")), fmt(q.get("seconds"), 3)]
                       + [fmt(q.get(k), 3) for k in keys] for q in c["points"]]
                tab.append(["fitted order", "", ""] + [fmt(c.get("orders", {}).get(k[4:]), 3) for k in keys])
                self.add(f"Grid convergence, {c['scene']} (h = {fmt(c.get('h'))}, V = {fmt(c.get('V'))}; "
                         f"reference delta = {fmt(c.get('delta_ref'), 6)}, S = {fmt(c.get('S_ref'), 6)}):\n")
                self.add(md_table(["dx fine", "cells", "seconds"] + keys, tab) + "\n")
            fig, axes = plt.subplots(1, 2, figsize=(10, 4))
            for c in conv:
                mk = "o" if c["scene"] == "planar" else "s"
                for k, ls in (("err_S", "-"), ("err_delta", "--"), ("err_u_fast", ":")):
                    pts = [(q["dx_fine"], q[k]) for q in c["points"] if q.get(k)]
                    if pts:
                        axes[0].loglog(*zip(*pts), mk + ls, label=f"{c['scene']}: {k[4:]} (order "
                                       f"{fmt(c.get('orders', {}).get(k[4:]), 2)})")
            ratios = []
            for w in wp:
                mk = "o" if w["scene"] == "planar" else "s"
                tr = [(q["seconds"], q["err_S"]) for q in w.get("transient", []) if q.get("err_S")]
                bv = [(q["seconds"], max(q["err_S"], 1e-16)) for q in w.get("bvp", [])
                      if q.get("success", True) and q.get("err_S") is not None]
                if tr:
                    axes[1].loglog(*zip(*sorted(tr)), mk + "-", label=f"{w['scene']}, transient")
                if bv:
                    axes[1].loglog(*zip(*sorted(bv)), mk + "--", mfc="none", label=f"{w['scene']}, BVP")
                for err, ratio in (w.get("time_ratio_at_err_S") or {}).items():
                    ratios.append([w["scene"], err, fmt(ratio, 3)])
            _label_convergence_axes(axes, "error against the BVP", "transient grid convergence",
                                    "work-precision")
            self.save(fig, "transient_benchmark_convergence.png",
                      f"From {p.name}: grid convergence of the transient solver (left) and "
                      "work-precision of both methods (right)")
            if ratios:
                self.add("Transient/BVP time ratio at equal error of S:\n")
                self.add(md_table(["scene", "error of S", "time ratio"], ratios) + "\n")
            speed = data.get("speed") or []
            if speed:
                keys = [k for k in speed[0] if not isinstance(speed[0][k], (dict, list))]
                self.add("Speed (seconds):\n")
                self.add(md_table(keys, [[fmt(r.get(k), 3) for k in keys] for r in speed]) + "\n")
            skips = data.get("skips") or {}
            if skips:
                self.add("What the skips save:\n")
                self.add(md_table(["measure", "value"], [[k, fmt(v, 3)] for k, v in skips.items()]) + "\n")
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            self.add(f"(part of `{p.name}` has an unexpected layout: {type(exc).__name__}: {exc})\n")
        return True

    def _render_bvp_benchmark(self, p: Path) -> bool:
        """The BVP benchmark (validation/bench_bvp.py); False if its layout is not the known one."""
        try:
            data = json.loads(p.read_text())
            scenes = data["scenes"]
            env = data.get("environment", {})
            mtime = _dt.datetime.fromtimestamp(p.stat().st_mtime, _dt.timezone.utc).strftime(
                "%Y-%m-%d %H:%M UTC")
            rows, tol_rows = [], []
            for name, d in scenes.items():
                rows.append([name, fmt(d["cold"]["ms"], 3), fmt(d["cold"].get("nodes")),
                             fmt(d["warm"]["ms"], 3), fmt(d["sweep"]["ms_per_point"], 3),
                             f"{d['sweep'].get('converged')}/{data.get('sweep_points', '?')}",
                             fmt(d["sweep"].get("max_nodes"))])
                for r in d["tolerance"]["rows"]:
                    tol_rows.append([name, fmt(r["tol"], 2), fmt(r["warm_ms"], 3), fmt(r.get("nodes")),
                                     fmt(r["delta_rel_error"], 2), fmt(r["S_rel_error"], 2)])
        except (OSError, KeyError, TypeError, json.JSONDecodeError):
            return False
        self.add(f"### BVP timings (from `validation/results/{p.name}`, written {mtime})\n")
        self.add(f"Medians over {data.get('repeats', '?')} repeats; machine {env.get('machine', '?')}, "
                 f"{env.get('cpu_count', '?')} CPU(s), load average before "
                 f"{', '.join(fmt(x, 3) for x in env.get('load_average_before') or [])}.\n")
        self.add(md_table(["scene", "cold solve [ms]", "nodes", "warm solve [ms]",
                           "sweep [ms/point]", "sweep converged", "max nodes"], rows) + "\n")
        self.add("Work-precision of the BVP (warm solve, error against tol = 1e-10):\n")
        self.add(md_table(["scene", "tol", "warm solve [ms]", "nodes", "delta rel. error",
                           "S rel. error"], tol_rows) + "\n")
        fig, ax = plt.subplots(figsize=(5.6, 4))
        for name in scenes:
            pts = [(float(r[2]), float(r[4]), float(r[5])) for r in tol_rows if r[0] == name]
            ax.loglog([x[0] for x in pts], [max(x[1], 1e-16) for x in pts], "o-",
                      label=f"{name}: $\\delta$")
            ax.loglog([x[0] for x in pts], [max(x[2], 1e-16) for x in pts], "s--",
                      label=f"{name}: $S$")
        ax.set_xlabel("warm solve time [ms]")
        ax.set_ylabel("relative error")
        ax.legend(fontsize=8)
        ax.set_title("BVP work-precision (tolerance scan)")
        self.save(fig, "bvp_work_precision.png", "BVP work-precision: relative error of delta and S "
                  "against solve time over the tolerance scan")
        return True

    def _render_stress(self, p: Path):
        try:
            data = json.loads(p.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            self.add(f"`{p.name}` could not be read ({exc}).\n")
            return
        mtime = _dt.datetime.fromtimestamp(p.stat().st_mtime, _dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        self.add(f"From `validation/results/{p.name}` (written {mtime}; {data.get('n', '?')} random "
                 f"points, seed {data.get('seed', '?')}, methods {', '.join(data.get('methods', []))}). "
                 "'converged' is the fraction solved, 'failed' the fraction that ended with "
                 "success=False and a reason, 'invalid' the fraction of successful results that "
                 "broke an invariant.\n")
        summ = data.get("summary")
        if isinstance(summ, dict):
            rows = []
            for method, by in summ.items():
                for region, v in by.items():
                    rows.append([method, region, fmt(v.get("n")), fmt(v.get("converged"), 3),
                                 fmt(v.get("failed"), 3), fmt(v.get("invalid"), 3),
                                 fmt(v.get("max_seconds"), 3)])
            self.add(md_table(["method", "region", "n", "converged", "failed", "invalid", "max s"],
                              rows) + "\n")
        else:
            self._render_json(p, "stress")
        fails = data.get("failures") or []
        if fails:
            keys = [k for k in fails[0] if k != "violations"]
            self.add(f"First {min(len(fails), 10)} failures:\n")
            self.add(md_table(keys, [[fmt(f.get(k), 3) for k in keys] for f in fails[:10]]) + "\n")

    def _render_json(self, p: Path, kind: str):
        """A generic rendering: scalar entries as a table, lists of records as tables."""
        try:
            data = json.loads(p.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            self.add(f"`{p.name}` could not be read ({exc}).\n")
            return
        mtime = _dt.datetime.fromtimestamp(p.stat().st_mtime, _dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        self.add(f"### From `validation/results/{p.name}` (written {mtime})\n")

        def walk(obj, prefix, depth):
            if isinstance(obj, dict):
                scal = [(k, v) for k, v in obj.items() if not isinstance(v, (dict, list))]
                if scal:
                    self.add(md_table(["key", "value"], [[prefix + str(k), fmt(v)] for k, v in scal]) + "\n")
                for k, v in obj.items():
                    if isinstance(v, (dict, list)) and depth < 3:
                        walk(v, f"{prefix}{k}.", depth + 1)
            elif isinstance(obj, list) and obj and all(isinstance(x, dict) for x in obj):
                keys = []
                for x in obj:
                    keys += [k for k, v in x.items() if not isinstance(v, (dict, list)) and k not in keys]
                self.add(f"`{prefix.rstrip('.')}` ({len(obj)} rows{', first 40' if len(obj) > 40 else ''}):\n")
                self.add(md_table(keys, [[fmt(x.get(k)) for k in keys] for x in obj[:40]]) + "\n")
                self._maybe_plot(obj, keys, p.stem + "_" + prefix.strip(".").replace(".", "_"))
            elif isinstance(obj, list) and obj and len(obj) <= 40:
                self.add(f"`{prefix.rstrip('.')}` = {', '.join(fmt(x) for x in obj)}\n")
        walk(data, "", 0)

    def _maybe_plot(self, recs, keys, stem):
        """Error against time (work-precision) or against resolution (convergence), if present."""
        err = [k for k in keys if "err" in k.lower()]
        tkey = next((k for k in keys if k.lower() in ("seconds", "time", "wall_time", "t")), None)
        nkey = next((k for k in keys if k.lower() in ("n", "cells", "n_cells", "resolution", "nodes",
                                                       "ncells", "nx")), None)
        mkey = next((k for k in keys if k.lower() == "method"), None)
        xkey = tkey or nkey
        if "V" in keys and "delta" in keys and not err and len(recs) >= 5:
            self._plot_branch(recs, keys, stem)
            return
        if not err or xkey is None:
            return
        fig, ax = plt.subplots(figsize=(5.6, 4))
        groups = {}
        for r in recs:
            groups.setdefault(r.get(mkey, "") if mkey else "", []).append(r)
        drew = False
        for gname, rs in groups.items():
            for e in err:
                pts = [(r.get(xkey), r.get(e)) for r in rs]
                pts = [(float(x), float(y)) for x, y in pts if isinstance(x, (int, float))
                       and isinstance(y, (int, float)) and x > 0 and y > 0]
                if len(pts) >= 2:
                    pts.sort()
                    ax.loglog(*zip(*pts), "o-", label=f"{gname} {e}".strip())
                    drew = True
        if not drew:
            plt.close(fig)
            return
        ax.set_xlabel("run time [s]" if tkey else "resolution")
        ax.set_ylabel("error")
        ax.legend(fontsize=7)
        self.save(fig, f"{stem}.png", f"{stem}: error against {'run time' if tkey else 'resolution'}")

    def _plot_branch(self, recs, keys, stem):
        """delta(V) and S(V) of branch records, stable and unstable points marked if known."""
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        for ax, k in zip(axes, ("delta", "S")):
            if k not in keys:
                continue
            groups = {}
            for r in recs:
                st = r.get("stable")
                lab = "stable" if st is True else "unstable" if st is False else "verdict n/a"
                try:
                    groups.setdefault(lab, []).append((float(r["V"]), float(r[k])))
                except (TypeError, ValueError, KeyError):
                    continue
            for lab, pts in groups.items():
                mk = {"stable": "o", "unstable": "x"}.get(lab, ".")
                ax.plot(*zip(*pts), mk, ms=4, label=lab)
            ax.set_xlabel(r"$V$")
            ax.set_ylabel(r"$\delta$" if k == "delta" else r"$S$")
            ax.legend(fontsize=8)
        self.save(fig, f"{stem}.png", f"{stem}: delta and S against V (from the results file)")

    # Assemble ---------------------------------------------------------------------------
    def write(self):
        body = []
        for part in self.parts:
            body.append(part)
        text = "\n".join(body)
        text = text.replace("\u00a0", " ")
        total = time.perf_counter() - self.t0
        text += (f"\n---\nBuilt in {total:.1f} s"
                 + (f" (transient solves: {self.timings['transient solves']:.1f} s)"
                    if "transient solves" in self.timings else "") + ".\n")
        (self.out / "report.md").write_text(text)
        return total


def _stage(rep, fn, name) -> bool:
    """Run one section; a failure is written into the report instead of stopping the build."""
    try:
        fn()
        return True
    except Exception as exc:  # noqa: BLE001 - the report states what failed and carries on
        import traceback
        sys.stderr.write(f"\nsection '{name}' failed:\n{traceback.format_exc()}\n")
        rep.failures.append(name)
        rep.add(f"## {name}\n\nThis section failed while the report was built: "
                f"{type(exc).__name__}: {exc}\n")
        return False


def build(out_dir: Path | str = HERE, quick: bool = False) -> Path:
    """Compute everything and write ``report.md`` and ``figures/`` under ``out_dir``.

    A section that raises is replaced by a note naming the error, and its name
    is listed in ``build.failures``; the other sections are still built.
    """
    out_dir = Path(out_dir)
    rep = Report(out_dir, quick)
    rep.header()
    n_head = len(rep.parts)
    figs_ok = all([_stage(rep, rep.profiles, "Figs. 2 and 9"),
                   _stage(rep, rep.planar_sweeps, "Figs. 3-6"),
                   _stage(rep, rep.siavoshi, "Fig. 7"),
                   _stage(rep, rep.annular_sweeps, "Figs. 10 and 11")])
    # the claims table goes near the top, right after the header
    n_fig = len(rep.parts)
    if figs_ok:
        _stage(rep, rep.evaluate_claims, "Claims of sections 2.3 and 3.3")
    else:
        rep.add("## Claims of sections 2.3 and 3.3\n\nNot evaluated: a figure section failed.\n")
    claims = rep.parts[n_fig:]
    del rep.parts[n_fig:]
    rep.parts[n_head:n_head] = claims
    _stage(rep, rep.variants, "Transcription choices of the reading notes")
    _stage(rep, rep.convergence, "Grid convergence and work-precision")
    _stage(rep, rep.external, "Sections from validation/results")
    total = rep.write()
    build.failures = list(rep.failures)
    sys.stderr.write(f"report written to {out_dir / 'report.md'} in {total:.1f} s"
                     + (f"; failed sections: {', '.join(rep.failures)}" if rep.failures else "") + "\n")
    return out_dir / "report.md"


def _label_convergence_axes(axes, left_ylabel, left_title, right_title):
    """Labels of a (grid convergence, work-precision) pair of axes."""
    axes[0].set_xlabel(r"fine-zone spacing $\Delta y$")
    axes[0].xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    axes[0].set_ylabel(left_ylabel)
    axes[0].set_title(left_title)
    axes[0].legend(fontsize=7)
    axes[1].set_xlabel("wall time [s]")
    axes[1].set_ylabel(r"relative error of $S$")
    axes[1].set_title(right_title)
    axes[1].legend(fontsize=7)


#: The scripts whose results the report reads, run first by ``--all`` (each
#: writes its JSON into validation/results/).
PRODUCERS = [
    ["validation/bench_bvp.py"],
    ["validation/bench_transient.py"],
    ["validation/bench_branch.py"],
    ["validation/stress_test.py", "--n", "80", "--fresh", "--methods", "bvp,transient"],
    ["examples/stability_decreasing_branch.py"],
]


def run_producers() -> list[str]:
    """Run every script of :data:`PRODUCERS` in turn; returns the ones that failed."""
    root = HERE.parent
    failed = []
    for cmd in PRODUCERS:
        t0 = time.perf_counter()
        print(f"[report --all] running {' '.join(cmd)}", file=sys.stderr, flush=True)
        proc = subprocess.run([sys.executable, *cmd], cwd=root, stdout=subprocess.DEVNULL)
        print(f"[report --all]   exit {proc.returncode} after {time.perf_counter() - t0:.0f} s",
              file=sys.stderr, flush=True)
        if proc.returncode != 0:
            failed.append(cmd[0])
    return failed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Regenerate validation/report.md and its figures.")
    ap.add_argument("--quick", action="store_true", help="coarse sweeps (the test subset)")
    ap.add_argument("--all", action="store_true",
                    help="first rerun the benchmark, stress-test and stability scripts whose "
                         "results the report reads (about 6-8 minutes on 2 cores)")
    ap.add_argument("--out-dir", default=str(HERE), help="where report.md and figures/ go")
    args = ap.parse_args(argv)
    failed = run_producers() if args.all else []
    with np.errstate(all="ignore"):
        build(args.out_dir, args.quick)
    for f in failed:
        print(f"[report --all] {f} failed: its section shows the previous results", file=sys.stderr)
    return 1 if (build.failures or failed) else 0


if __name__ == "__main__":
    sys.exit(main())
