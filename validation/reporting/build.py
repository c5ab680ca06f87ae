"""Run the sections in turn, assemble ``report.md``, and the command line.

Each section is a function that writes to its own :class:`Page` and returns
what later sections need; the claims are computed from the returns of the
figure sections and placed right after the header.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import (
    annular,
    claims,
    convergence,
    crossings,
    external,
    frames,
    header,
    inclined,
    planar,
    profiles,
    siavoshi,
    thin_gap,
    variants,
)
from .common import HERE, RESULTS, Page, TransientRuns, tracked

#: The scripts whose results the report reads, run first by ``--all`` (each
#: writes its JSON into validation/results/).
PRODUCERS = [
    ["validation/bench_bvp.py"],
    ["validation/bench_transient.py"],
    ["validation/bench_branch.py"],
    ["validation/stress_test.py", "--n", "80", "--fresh", "--methods", "bvp,transient"],
    ["examples/stability_decreasing_branch.py"],
    ["validation/hopf_points.py"],
    ["validation/frames_study.py"],
    ["validation/inclined.py"],
]


@dataclass
class Built:
    """What :func:`build` wrote: the report's path, the sections that failed, the time taken."""

    path: Path
    failures: list[str] = field(default_factory=list)
    seconds: float = 0.0


def run_section(page: Page, name: str, fn, *args, failures: list[str] | None = None):
    """``fn(page, *args)``; a failure is written on the page instead of stopping the build.

    Returns ``(True, result)``, or ``(False, None)`` after a failure (whose name
    is appended to ``failures`` when given).
    """
    try:
        return True, fn(page, *args)
    except Exception as exc:
        sys.stderr.write(f"\nsection '{name}' failed:\n{traceback.format_exc()}\n")
        if failures is not None:
            failures.append(name)
        page.add(f"## {name}\n\nThis section failed while the report was built: "
                 f"{type(exc).__name__}: {exc}\n")
        return False, None


def build(out_dir: Path | str = HERE, quick: bool = False, results: Path = RESULTS) -> Built:
    """Compute everything and write ``report.md`` and ``figures/`` under ``out_dir``.

    A section that raises is replaced by a note naming the error, and its name
    is listed in ``Built.failures``; the other sections are still built.
    """
    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    failures: list[str] = []
    transient = TransientRuns(quick)

    def run(name, fn, *args):
        page = Page(fig_dir)
        done, result = run_section(page, name, fn, *args, failures=failures)
        return page, done, result

    head, _, _ = run("Header", header.section, quick)
    # the variants first: the delta(V), S(V) figures draw them and the claims read them
    var_page, _, var = run("Transcription choices and model variants", variants.section, quick,
                           transient)
    figure_sections = [run("Figs. 2 and 9", profiles.section, quick, transient),
                       run("Figs. 3-6", planar.section, quick, transient, var),
                       run("Fig. 7", siavoshi.section, quick, transient),
                       run("Figs. 10 and 11", annular.section, quick, transient, var)]
    if all(done for _, done, _ in figure_sections):
        found = claims.all_claims(*(result for _, _, result in figure_sections),
                                  claims.stability_note(results / "stability_study.json"),
                                  var)
        claims_page, _, _ = run("Claims of sections 2.3 and 3.3", claims.section, found)
    else:
        claims_page = Page(fig_dir)
        claims_page.add("## Claims of sections 2.3 and 3.3\n\nNot evaluated: a figure section "
                        "failed.\n")
    rest = [(var_page, None, None), run("Thin gaps", thin_gap.section, quick, transient),
            run("Grid convergence and work-precision", convergence.section, quick),
            run("Flow down an incline", inclined.section, results),
            run("Sections from validation/results", external.section, results),
            run("Hopf points and marginal verdicts", crossings.section, results),
            run("Time-dependent frames", frames.section, results)]
    pages = [head, claims_page] + [p for p, _, _ in figure_sections] + [p for p, _, _ in rest]
    remove_stale(fig_dir, {name for page in pages for name in page.figures})
    text = "\n".join(part for page in pages for part in page.parts).replace("\u00a0", " ")
    total = time.perf_counter() - t0
    text += (f"\n---\nBuilt in {total:.1f} s"
             + (f" (transient solves: {transient.seconds:.1f} s)" if transient.count else "")
             + ".\n")
    path = out_dir / "report.md"
    path.write_text(text)
    sys.stderr.write(f"report written to {path} in {total:.1f} s"
                     + (f"; failed sections: {', '.join(failures)}" if failures else "") + "\n")
    return Built(path, failures, total)


def remove_stale(fig_dir: Path, drawn: set[str]) -> list[str]:
    """Remove the figures of ``fig_dir`` that no section drew, except those git tracks.

    No stale figure survives a rebuild, and a figure stored with the report
    that this run could not draw again (an example's, in a clone) stays.
    Returns the names removed.
    """
    removed = []
    for old in sorted(Path(fig_dir).glob("*.png")):
        if old.name not in drawn and not tracked(old):
            old.unlink()
            removed.append(old.name)
    return removed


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
                         "results the report reads (a few minutes on 2 cores)")
    ap.add_argument("--out-dir", default=None,
                    help="where report.md and figures/ go (default validation/; with --quick "
                         "validation/_cache/quick/, so that the stored report stays as it is)")
    args = ap.parse_args(argv)
    out_dir = args.out_dir or str(HERE / "_cache" / "quick" if args.quick else HERE)
    failed = run_producers() if args.all else []
    with np.errstate(all="ignore"):
        built = build(out_dir, args.quick)
    for f in failed:
        print(f"[report --all] {f} failed: its section shows the previous results", file=sys.stderr)
    return 1 if (built.failures or failed) else 0
