"""What every section of the report uses: number and table formatting, the page a
section writes to, the progress bar and the transient solves."""

from __future__ import annotations

import datetime as _dt
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np

import granflow

#: The validation directory (the report, its figures and the results files live there).
HERE = Path(__file__).resolve().parents[1]
RESULTS = HERE / "results"

REPRODUCED, PARTLY, NOT_REPRODUCED, NOT_CHECKED = ("reproduced", "partly", "not reproduced",
                                                   "not checkable")
MARKS = (REPRODUCED, PARTLY, NOT_REPRODUCED, NOT_CHECKED)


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


def fmt_list(xs, digits=4, sep=", ") -> str:
    """Numbers joined for a sentence."""
    return sep.join(fmt(x, digits) for x in xs)


class Rows(list):
    """Several table rows produced for one case."""


def md_table(header, rows) -> str:
    """A Markdown table; a :class:`Rows` entry contributes several rows."""
    flat = []
    for r in rows:
        flat.extend(r if isinstance(r, Rows) else [r])
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in flat:
        out.append("| " + " | ".join(str(c).replace("|", "/") for c in r) + " |")
    return "\n".join(out)


def ok(res) -> bool:
    """Whether a solver result exists and converged."""
    return res is not None and bool(res.success)


def written(p: Path) -> str:
    """When a results file was written, by what it records.

    The date the file states (``written_utc`` or ``written``); else, for a file
    as committed, the date of its last commit; else (written since) its
    modification time. A clone's file times are those of the clone, not of
    the results.
    """
    data = None
    try:
        data = json.loads(Path(p).read_text())
    except (OSError, ValueError):
        pass
    if isinstance(data, dict):
        for key in ("written_utc", "written"):
            if isinstance(data.get(key), str) and data[key]:
                return data[key]
    committed = _commit_date(Path(p))
    if committed is not None:
        return committed
    return _dt.datetime.fromtimestamp(Path(p).stat().st_mtime, _dt.UTC).strftime(
        "%Y-%m-%d %H:%M UTC")


def _git(*args: str) -> subprocess.CompletedProcess | None:
    try:
        return subprocess.run(["git", *args], cwd=HERE, capture_output=True, text=True,
                              timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None


def tracked(p: Path) -> bool:
    """Whether git tracks the file (False outside a clone)."""
    r = _git("ls-files", "--error-unmatch", "--", str(p))
    return r is not None and r.returncode == 0


def _commit_date(p: Path) -> str | None:
    """The date of the last commit of a tracked file that is as committed, else None."""
    if not tracked(p):
        return None
    same = _git("diff", "--quiet", "HEAD", "--", str(p))
    if same is None or same.returncode != 0:
        return None
    r = _git("log", "-1", "--format=%cI", "--", str(p))
    if r is None or r.returncode != 0 or not r.stdout.strip():
        return None
    when = _dt.datetime.fromisoformat(r.stdout.strip()).astimezone(_dt.UTC)
    return when.strftime("%Y-%m-%d %H:%M UTC") + " (commit date)"


class Page:
    """The Markdown of one section of the report and the figures it draws."""

    def __init__(self, fig_dir: Path):
        self.fig_dir = Path(fig_dir)
        self.parts: list[str] = []
        self.figures: list[str] = []

    def add(self, text: str) -> None:
        self.parts.append(text.rstrip() + "\n")

    def table(self, header, rows) -> None:
        self.add(md_table(header, rows) + "\n")

    def read_json(self, p: Path):
        """The JSON of a results file, or None (with a note on the page) if it cannot be read."""
        try:
            return json.loads(Path(p).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            self.add(f"`{Path(p).name}` could not be read ({exc}).\n")
            return None

    def image(self, name: str, caption: str, alt: str | None = None) -> None:
        """Reference a figure file of ``fig_dir``."""
        self.figures.append(name)
        self.add(f"![{caption if alt is None else alt}](figures/{name})\n\n*{caption}*\n")

    def save(self, fig, name: str, caption: str) -> None:
        fig.savefig(self.fig_dir / name, dpi=110, bbox_inches="tight")
        plt.close(fig)
        self.image(name, caption)


class TransientRuns:
    """Transient solves of the figure sections, and the time they took.

    In quick mode only the solves asked for with ``in_quick`` are run; a solve
    that raises is reported on stderr and counts as missing (the report must
    not die on one point).
    """

    def __init__(self, quick: bool):
        self.quick = quick
        self.seconds = 0.0
        self.count = 0

    def __call__(self, scene, in_quick: bool = False):
        if self.quick and not in_quick:
            return None
        t = time.perf_counter()
        try:
            r = granflow.solve(scene, method="transient")
        except Exception as exc:
            sys.stderr.write(f"\ntransient solve of {scene!r} raised {type(exc).__name__}: {exc}\n")
            return None
        self.count += 1
        self.seconds += time.perf_counter() - t
        return r


def label_convergence_axes(axes, left_ylabel, left_title, right_title):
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
