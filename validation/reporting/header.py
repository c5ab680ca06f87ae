"""The head of the report: how to regenerate it, the machine and the versions, the defaults."""

from __future__ import annotations

import datetime as _dt
import importlib
import os
import platform
import subprocess

import granflow
from granflow import B_RICHMAN_LIKELY, B_RICHMAN_PRINTED

from .common import HERE, Page


def cpu_model() -> str:
    """The processor's model name where the OS reports it."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "processor model not reported"


def git_commit() -> str:
    """The short commit hash of the checkout, or "" outside a git checkout."""
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE,
                              capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""


def environment(quick: bool) -> list[tuple[str, str]]:
    """Rows of the environment table: date, mode, machine, load, versions."""
    vers = [(mod, importlib.import_module(mod).__version__)
            for mod in ("numpy", "scipy", "matplotlib", "fipy")]
    commit = git_commit()
    now = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    load = (", ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg")
            else "n/a")
    return [("date", now), ("mode", "quick" if quick else "full"),
            ("machine", f"{platform.system()} {platform.machine()}, {os.cpu_count()} CPU(s), "
                        f"{cpu_model()}"),
            ("load average at start", load),
            ("python", platform.python_version()),
            ("granflow", granflow.__version__ + (f" (git {commit})" if commit else ""))] + vers


def section(page: Page, quick: bool) -> None:
    """Title, environment table and the defaults used throughout."""
    page.add("# granflow validation report\n")
    page.add("Regenerate with `python validation/report.py` (add `--quick` for the coarse "
             "subset the tests run). Every number below was computed by the run that wrote "
             "this file, except the sections read from `validation/results/*.json`, which "
             "name their source file.\n")
    page.table(["", ""], environment(quick))
    page.add("Defaults throughout: Richman's constant B = pi/(12 sqrt 2) = "
             f"{B_RICHMAN_LIKELY:.4f} (the printed 12 pi/sqrt 2 = {B_RICHMAN_PRINTED:.2f} is a "
             "variant, see the transcription section), L of Eq. (7) as printed, interface L "
             "from the fast flow, bed flux (13)/(25) as printed. Planar set: e = 0.9, "
             "eps = 0.7; annular set: e = 0.7, eps = 0.5; nu_c = 0.587, nu_E = 0.58, "
             "psi = pi/6 for both.\n")
    page.add("Figs. 1 and 8 of the paper are sketches of the two geometries and are not "
             "reproduced. In the figures, lines are the BVP (the paper's method) and open symbols "
             "the transient finite-volume solver started from rest at the same parameters.\n")
