"""A branch as a CSV table: its columns, and the ``#`` lines of its folds, crossings and onset.

The file :func:`granflow.branch` writes with ``out=`` ends as this table
followed by its log (:mod:`granflow.studies.branches.journal`). One row per
point, with the columns of :func:`csv_columns`:

* the parameter (only for ``g`` or ``h``), ``V``, ``delta``, ``S``;
* ``branch`` (0: no fast flow, 1, 2...: fast-flow branches);
* ``segment``: where the point lies, ``bed``, ``lower`` or ``upper`` (the
  name used in the JSON and by ``granflow stability``);
* ``piece``: the index of the monotone piece between folds (0, 1...);
* ``kind``: ``point``, ``end`` (the state at an end of the range) or the
  turn the point is (``fold``, ``S_min``...);
* ``stable`` (1, 0, or empty without a definite verdict), ``growth_rate``
  and ``verdict`` (``stable``, ``unstable``, ``marginal``, ``not converged``
  or empty).

Above the table, ``#`` lines: the scene without the parameter that varies,
the outcome, each fold and extremum, each crossing of zero by the leading
rate (``# hopf:``, ``# real crossing:``) and the onset; each names a number
once (``# fold: V=0.41970424, delta=..., S=..., accuracy=...``).
"""

from __future__ import annotations

import csv
import io
import math

import numpy as np

from .journal import FORMAT

__all__ = ["csv_columns", "csv_text"]



def csv_columns(parameter: str) -> list[str]:
    """The columns of a branch table for a trace in ``parameter``."""
    return ([parameter] if parameter != "V" else []) + \
        ["V", "delta", "S", "branch", "segment", "piece", "kind", "stable", "growth_rate", "verdict"]


def _fmt(x) -> str:
    if isinstance(x, (bool, np.bool_)):
        return str(bool(x))
    if isinstance(x, (float, np.floating)):
        return repr(float(x)) if math.isfinite(x) else "nan"
    return str(x)


def _named(parameter: str, obj, fields: list[str]) -> str:
    keys = ([parameter] if parameter != "V" else []) + fields
    vals = [getattr(obj, "value" if k == parameter else k) for k in keys]
    return ", ".join(f"{k}={_fmt(v)}" for k, v in zip(keys, vals))


def _scene_line(b) -> str:
    described = {k: v for k, v in b.scene.describe().items() if k != b.parameter}
    return (f"# granflow branch (file format {FORMAT}): "
            + ", ".join(f"{k}={_fmt(v)}" for k, v in described.items())
            + f"; {b.parameter} varies\n")


def csv_text(b) -> str:
    """What :meth:`Branch.to_csv` writes."""
    p = b.parameter
    labels = b.segment_labels()
    verdicts = b.verdicts()
    with io.StringIO(newline="") as fh:
        fh.write(_scene_line(b))
        fh.write(f"# parameter={p}, status={b.status}, message={b.message}\n")
        for f in b.folds:
            fh.write(f"# {f.kind}: " + _named(p, f, ["V", "delta", "S", "accuracy",
                                                     "location_accuracy", "converged"]) + "\n")
        for c in b.hopf_points:
            tag = "hopf" if c.kind == "hopf" else "real crossing"
            fh.write(f"# {tag}: " + _named(p, c, ["V", "delta", "S", "frequency", "branch",
                                                  "segment", "accuracy", "delta_accuracy",
                                                  "converged"]) + "\n")
        if b.onset:
            fh.write("# onset: " + ", ".join(f"{k}={_fmt(v)}" for k, v in b.onset.to_dict().items()
                                              if k != "parameter") + "\n")
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(csv_columns(p))
        for i in range(len(b)):
            st, g = b.stable[i], b.growth_rate[i]
            row = ([repr(float(b.value[i]))] if p != "V" else []) + \
                [repr(float(b.V[i])), repr(float(b.delta[i])), repr(float(b.S[i])),
                 int(b.branch[i]), labels[i], int(b.piece[i]), b.kinds[i],
                 "" if not np.isfinite(st) else int(bool(st)),
                 "" if not np.isfinite(g) else repr(float(g)), verdicts[i] or ""]
            w.writerow(row)
        return fh.getvalue()
