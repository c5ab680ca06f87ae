"""The sections read from ``validation/results/``: benchmarks, branches and stability, stress test.

The stability results have their own module (:mod:`.stability`).

Files of a known layout get their own tables and figures; any other JSON file
found there is shown generically (scalars as a table, lists of records as
tables, with a figure where the records look like a convergence study or a branch).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import matplotlib.pyplot as plt

from . import benchmarks, stability
from .common import HERE, RESULTS, Page, fmt, written

_BENCHMARKS = ("transient_benchmark.json", "bvp_benchmark.json", "convergence.json",
               "grid_convergence.json", "work_precision.json")
_RENDERERS = {"transient_benchmark.json": benchmarks.transient_benchmark,
              "bvp_benchmark.json": benchmarks.bvp_benchmark}


def section(page: Page, results: Path = RESULTS) -> None:
    """Benchmarks, branches and stability, and the stress test, from the results files."""
    found = [results / n for n in _BENCHMARKS if (results / n).exists()]
    for p in found:
        render = _RENDERERS.get(p.name)
        if render is None or not render(page, p):
            generic(page, p)
    if not found:
        page.add("Benchmarks from `validation/results/`: not yet available (no "
                 "`transient_benchmark.json` or `bvp_benchmark.json` found).\n")
    page.add("## Branches and stability\n")
    shown = stability.section(page, results)
    files = sorted(set(results.glob("*branch*.json")) | set(results.glob("*stabil*.json")))
    for p in files:
        if p not in shown and p.name not in stability.FILES:
            generic(page, p)
    copy_pngs(page, ("branch", "stabil"), (results, HERE.parent / "examples" / "output"))
    page.add("## Numerical stress test\n")
    p = results / "stress_test.json"
    if p.exists():
        stress(page, p)
    else:
        page.add("Not yet available: `validation/results/stress_test.json` not found.\n")
    p = results / "stress_cases.json"
    if p.exists():
        stress_cases(page, p)


def copy_pngs(page: Page, keys, dirs) -> None:
    """Copy the figures whose names contain one of ``keys`` into the report's figures.

    A figure of an example (``examples/NAME.py`` draws ``NAME.png`` into
    ``examples/output/``, which a clone lacks) that is not found there is the
    one stored with the report (``validation/figures/``), kept as it is.
    """
    found: dict[str, Path] = {}
    for d in dirs:
        if d.exists():
            for png in sorted(d.glob("*.png")):
                found.setdefault(png.name, png)
    stored = HERE / "figures"
    for png in sorted(stored.glob("*.png")) if stored.exists() else ():
        if png.name not in found and (HERE.parent / "examples" / f"{png.stem}.py").exists():
            found[png.name] = png
    for name, png in sorted(found.items()):
        if not any(k in name for k in keys):
            continue
        target = page.fig_dir / name
        if png.resolve() != target.resolve():
            shutil.copy(png, target)
        where = ("as stored with the report; examples/" f"{png.stem}.py draws it anew"
                 if png.parent == stored else
                 f"copied from {png.parent.parent.name}/{png.parent.name}/")
        page.image(name, f"{name} ({where})", alt=png.stem)


def stress_cases(page: Page, p: Path) -> None:
    """The crash cases of issue 22 and their neighbours (validation/stress_test.py --cases)."""
    data = page.read_json(p)
    if data is None:
        return
    load = data.get("load_average") or []
    page.add(f"### Crash cases and their neighbours\n\nFrom `validation/results/{p.name}` (written "
             f"{written(p)}; {data.get('cases', '?')} cases by each of "
             f"{', '.join(data.get('methods', []))}; {fmt(data.get('seconds'), 3)} s at load "
             f"{fmt(load[0] if load else None, 2)}): the accepted inputs that crashed or that the "
             "BVP missed, each with a box of neighbouring cases. Counts per outcome: 'failed' "
             "ended with success=False and the solver's reason, 'crash' raised.\n")
    counts = data.get("counts") or {}
    page.table(["method", "cases", "converged", "failed", "invalid", "crash", "max s"],
               [[method, group, c.get("converged"), c.get("failed"), c.get("invalid"),
                 c.get("crash"), fmt(c.get("max_seconds"), 3)]
                for method, by in counts.items() for group, c in by.items()])


def stress(page: Page, p: Path) -> None:
    """The stress test (validation/stress_test.py)."""
    data = page.read_json(p)
    if data is None:
        return
    page.add(f"From `validation/results/{p.name}` (written {written(p)}; {data.get('n', '?')} random "
             f"points, seed {data.get('seed', '?')}, methods {', '.join(data.get('methods', []))}). "
             "'converged' is the fraction solved, 'failed' the fraction that ended with "
             "success=False and a reason, 'invalid' the fraction of successful results that "
             "broke an invariant.\n")
    summ = data.get("summary")
    if isinstance(summ, dict):
        page.table(["method", "region", "n", "converged", "failed", "invalid", "max s"],
                   [[method, region, fmt(v.get("n")), fmt(v.get("converged"), 3),
                     fmt(v.get("failed"), 3), fmt(v.get("invalid"), 3), fmt(v.get("max_seconds"), 3)]
                    for method, by in summ.items() for region, v in by.items()])
    else:
        generic(page, p)
    fails = data.get("failures") or []
    if fails:
        keys = [k for k in fails[0] if k != "violations"]
        page.add(f"First {min(len(fails), 10)} failures:\n")
        page.table(keys, [[fmt(f.get(k), 3) for k in keys] for f in fails[:10]])


def generic(page: Page, p: Path) -> None:
    """Scalar entries as a table, lists of records as tables (with a figure where they fit)."""
    data = page.read_json(p)
    if data is None:
        return
    page.add(f"### From `validation/results/{p.name}` (written {written(p)})\n")

    def walk(obj, prefix, depth):
        if isinstance(obj, dict):
            scal = [(k, v) for k, v in obj.items() if not isinstance(v, (dict, list))]
            if scal:
                page.table(["key", "value"], [[prefix + str(k), fmt(v)] for k, v in scal])
            for k, v in obj.items():
                if isinstance(v, (dict, list)) and depth < 3:
                    walk(v, f"{prefix}{k}.", depth + 1)
        elif isinstance(obj, list) and obj and all(isinstance(x, dict) for x in obj):
            keys = []
            for x in obj:
                keys += [k for k, v in x.items() if not isinstance(v, (dict, list)) and k not in keys]
            page.add(f"`{prefix.rstrip('.')}` ({len(obj)} rows{', first 40' if len(obj) > 40 else ''}):\n")
            page.table(keys, [[fmt(x.get(k)) for k in keys] for x in obj[:40]])
            _plot_records(page, obj, keys, p.stem + "_" + prefix.strip(".").replace(".", "_"))
        elif isinstance(obj, list) and obj and len(obj) <= 40:
            page.add(f"`{prefix.rstrip('.')}` = {', '.join(fmt(x) for x in obj)}\n")
    walk(data, "", 0)


def _plot_records(page: Page, recs, keys, stem) -> None:
    """Error against time (work-precision) or against resolution (convergence), if present."""
    err = [k for k in keys if "err" in k.lower()]
    tkey = next((k for k in keys if k.lower() in ("seconds", "time", "wall_time", "t")), None)
    nkey = next((k for k in keys if k.lower() in ("n", "cells", "n_cells", "resolution", "nodes",
                                                   "ncells", "nx")), None)
    mkey = next((k for k in keys if k.lower() == "method"), None)
    xkey = tkey or nkey
    if "V" in keys and "delta" in keys and not err and len(recs) >= 5:
        _plot_branch(page, recs, keys, stem)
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
            pts = [(float(x), float(y)) for x, y in ((r.get(xkey), r.get(e)) for r in rs)
                   if isinstance(x, (int, float)) and isinstance(y, (int, float)) and x > 0 and y > 0]
            if len(pts) >= 2:
                ax.loglog(*zip(*sorted(pts)), "o-", label=f"{gname} {e}".strip())
                drew = True
    if not drew:
        plt.close(fig)
        return
    ax.set_xlabel("run time [s]" if tkey else "resolution")
    ax.set_ylabel("error")
    ax.legend(fontsize=7)
    page.save(fig, f"{stem}.png", f"{stem}: error against {'run time' if tkey else 'resolution'}")


def _plot_branch(page: Page, recs, keys, stem) -> None:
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
            ax.plot(*zip(*pts), {"stable": "o", "unstable": "x"}.get(lab, "."), ms=4, label=lab)
        ax.set_xlabel(r"$V$")
        ax.set_ylabel(r"$\delta$" if k == "delta" else r"$S$")
        ax.legend(fontsize=8)
    page.save(fig, f"{stem}.png", f"{stem}: delta and S against V (from the results file)")
