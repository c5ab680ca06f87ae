#!/usr/bin/env python
"""Regenerate the validation report: ``python validation/report.py [--all] [--quick]``.

Writes ``validation/report.md`` and its figures in ``validation/figures/``:
the paper's Figs. 2-11 reproduced (BVP curves, transient points), a table of
every claim of sections 2.3 and 3.3 checked against numbers computed in this
run, the transcription choices of the reading notes with their effect, and the
sections filled from the JSON files that the other validation scripts write to
``validation/results/`` (benchmarks, grid convergence, branches and stability,
stress test).

``--all`` first reruns the scripts that write those JSON files (the BVP,
transient and branch benchmarks, the stress test and the stability study), so
that ``python validation/report.py --all`` regenerates every number of the
report in one command; ``--quick`` computes coarser sweeps (used by the test
suite; it writes to ``validation/_cache/quick/`` unless ``--out-dir`` is
given, so the stored report stays as it is); ``--out-dir`` writes the report
and its figures somewhere else. No tracked figure is removed (one this run
cannot draw again, an example's in a clone, stays and is shown), and each
results file is dated by the date it records, else by its last commit, else
by its file time.
Progress goes to stderr. The sections live in the package ``reporting`` beside
this file.
"""

import sys
from pathlib import Path

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)

from reporting import MARKS, Built, Claim, Page, build, main, run_section  # noqa: E402

__all__ = ["build", "main", "run_section", "Built", "Claim", "MARKS", "Page"]

if __name__ == "__main__":
    sys.exit(main())
