"""The output file of :func:`granflow.branch`: each point written as found, and a resumable log.

While a branch is traced its ``out`` file receives, flushed and fsynced at
once, one CSV row per point found (the columns of :meth:`Branch.to_csv`, with
``segment`` and ``piece`` still empty: they are known when the trace ends) and
``# log`` comment lines: the outcome of every BVP solve and of every stability
verdict (those of the root-finder that locates the crossings of the leading
rate included), each with a CRC-32. When the trace ends
the file is rewritten (atomically) as :meth:`Branch.to_csv` writes it, with
the log lines kept after the table. CSV readers that skip ``#`` lines
(``pandas.read_csv(path, comment="#")``) read the points at any time.

A rerun with the same arguments reads the log first. The trace is
deterministic, so it takes the same steps again; each solve or verdict found
in the log is read instead of computed, and computing starts where the log
ends (that first solve from a cold start, as no profile is stored). Nothing
in the file is computed twice, with one exception: a stability verdict needs
the state's profiles, so when a verdict is missing for a point read back, that
state is solved once more. Work under way when the run stopped (the solves
since the last point written, under ``stability=True``) is done again. A file
written with other arguments is refused.

The file format has a version (:data:`FORMAT`, in the signature). A file of
format 1 (granflow before the crossings of the leading rate: no version in
its signature, the monotone-piece index in the ``segment`` column, keys such
as ``g=None`` and ``np.float64(...)``) written with the same arguments is
read: its BVP solves are read back (the keys normalised), its stability
verdicts are not (the verdict rule and the eigen-solver changed since: they
are computed again), and the file is rewritten at once in format 2 with its
log (its old point rows go; the trace writes them again as it replays them).
Any other format is refused.
"""

from __future__ import annotations

import collections
import json
import logging
import os
import re

from ..sweeps.io import crc, replace_file, write_error

log = logging.getLogger(__name__)

__all__ = ["Journal", "MISSING", "FORMAT", "log_number"]

_LOG = "# log "
_SIGNATURE = "signature"

#: The version of the branch file (the signature's ``format``); see the module docstring.
FORMAT = 2
#: Arguments that format 2 added to the signature.
_ADDED_IN_2 = ("format", "crossing_tol")

#: What :meth:`Journal.take` returns for an evaluation that is not in the log.
MISSING = object()
_NO_DEFAULT = object()


_HEADER = ("# granflow branch: the '# log' lines let a rerun with the same arguments resume; "
           "do not edit them\n")


def _format_1_key(key: str) -> str:
    """A log key of format 1 in the words of format 2 (no ``np.float64(...)``, no ``=None``)."""
    key = re.sub(r"np\.float64\(([^()]*)\)", r"\1", key)
    return re.sub(r" (g|delta)=None", "", key)


def log_number(x) -> str:
    """A number as it appears in a log key: the shortest repr of the float."""
    return repr(float(x))


def _log_line(key: str, value) -> str:
    body = json.dumps([key, value], sort_keys=True, allow_nan=True)
    return f"{_LOG}{crc(body)} {body}\n"


def _parse(line: str):
    """(key, value) of a log line, or None for any other or broken line."""
    if not (line.startswith(_LOG) and line.endswith("\n")):
        return None
    stored, _, body = line[len(_LOG):-1].partition(" ")
    if crc(body) != stored:
        return None
    try:
        key, value = json.loads(body)
    except (ValueError, TypeError):
        return None
    return key, value


class Journal:
    """Reads the log of an earlier run of the same trace, and writes this run's as it goes.

    Parameters
    ----------
    path : str
        The output file.
    signature : dict
        The arguments of the trace (JSON values); a file whose log was
        written with others is refused.
    header : list of str
        The CSV columns of a point row.
    hold : bool
        Keep log lines back until :meth:`commit` (a point and its verdict go
        to the file together); otherwise each line is written at once.
    scene_defaults : dict, optional
        The description of the default scene of this kind: a file of format 1
        whose scene description lacks a key that was added since matches when
        the scene has that key's default value.
    """

    def __init__(self, path, signature: dict, header: list[str], *, hold: bool = False,
                 scene_defaults: dict | None = None):
        self.path = os.fspath(path)
        self.hold = hold
        self.replayed = 0
        self.upgraded = False          # a format-1 file was rewritten in this format
        self._header = list(header)
        self._scene_defaults = json.loads(json.dumps(scene_defaults or {}, allow_nan=True))
        self._signature = json.loads(json.dumps(signature, allow_nan=True))
        self._old: dict[str, collections.deque] = collections.defaultdict(collections.deque)
        self._lines: list[str] = []         # every valid log line, old and new
        self._pending: list[str] = []
        fresh = self._read()
        try:
            self._fh = open(self.path, "a", encoding="utf-8", newline="")
        except OSError as exc:
            raise write_error(self.path, "the branch file", exc, "nothing was changed") from exc
        if fresh:
            self._pending.append(_HEADER)
            self._add_log(_SIGNATURE, self._signature)
            self._pending.append(",".join(header) + "\n")
            self.commit()

    def _read(self) -> bool:
        """Load the log of an existing file; True when the file is new (or empty)."""
        if not os.path.exists(self.path) or os.path.getsize(self.path) == 0:
            return True
        with open(self.path, encoding="utf-8", newline="") as fh:
            entries = [e for e in (_parse(line) for line in fh) if e is not None]
        if not entries or entries[0][0] != _SIGNATURE:
            raise ValueError(f"out = {self.path!r} exists and is not the file of a granflow "
                             "branch: remove it or give another file")
        old_format = entries[0][1].get("format", 1)
        if old_format == 1 and self._signature.get("format") == FORMAT:
            entries = self._from_format_1(entries)
        elif old_format != self._signature.get("format"):
            raise ValueError(f"out = {self.path!r} holds a branch file of format {old_format}, "
                             f"which this granflow (format {FORMAT}) cannot read: remove it or "
                             "give another file")
        if entries[0][1] != self._signature:
            old = entries[0][1]
            diff = sorted(k for k in set(old) | set(self._signature)
                          if old.get(k) != self._signature.get(k))
            raise ValueError(f"out = {self.path!r} holds a branch traced with other arguments "
                             f"({', '.join(diff)} differ): remove it or give another file")
        for key, value in entries:
            self._lines.append(_log_line(key, value))
            if key != _SIGNATURE:
                self._old[key].append(value)
        n = sum(len(q) for q in self._old.values())
        log.info("branch file %s: %d evaluations read back", self.path, n)
        return False

    def _from_format_1(self, entries: list) -> list:
        """The log of a format-1 file with the same arguments, rewritten at once in format 2."""
        old = entries[0][1]
        mine = {k: v for k, v in self._signature.items() if k not in _ADDED_IN_2}
        diff = sorted(k for k in set(old) | set(mine)
                      if k != "scene" and old.get(k) != mine.get(k))
        if not self._same_scene(old.get("scene") or {}, mine.get("scene") or {}):
            diff = sorted(diff + ["scene"])
        if diff:
            raise ValueError(f"out = {self.path!r} holds a branch (file format 1) traced with "
                             f"other arguments ({', '.join(diff)} differ): remove it or give "
                             "another file")
        kept = [(_SIGNATURE, self._signature)]
        dropped = 0
        for key, value in entries[1:]:
            if key.startswith("verdict "):
                dropped += 1
                continue
            kept.append((_format_1_key(key), value))
        lines = [_HEADER, *(_log_line(k, v) for k, v in kept), ",".join(self._header) + "\n"]
        replace_file(self.path, lines)
        log.info("branch file %s: format 1 rewritten as format %d; %d solves kept, %d verdicts "
                 "to compute again", self.path, FORMAT, len(kept) - 1, dropped)
        self.upgraded = True
        return kept

    def _same_scene(self, old: dict, new: dict) -> bool:
        """An older description of the same scene: what it names agrees, and whatever was added
        to the description since has its default value (``scene_defaults``)."""
        if set(old) - set(new) or any(old[k] != new[k] for k in old):
            return False
        return all(new[k] == self._scene_defaults.get(k, _NO_DEFAULT) for k in set(new) - set(old))

    @property
    def resumed(self) -> bool:
        """Whether an earlier run's log was read."""
        return bool(self._lines)

    def take(self, key: str):
        """The next stored outcome of this evaluation (in the order stored), or MISSING."""
        q = self._old.get(key)
        if not q:
            return MISSING
        self.replayed += 1
        return q.popleft()

    def put(self, key: str, value) -> None:
        """Log an outcome (written at once, or at the next :meth:`commit` when holding)."""
        self._add_log(key, value)
        if not self.hold:
            self.commit()

    def _add_log(self, key, value) -> None:
        line = _log_line(key, value)
        self._lines.append(line)
        self._pending.append(line)

    def row(self, text: str) -> None:
        """A point row (CSV), written with the next commit."""
        self._pending.append(text)

    def commit(self) -> None:
        """Write what is pending, flushed and fsynced."""
        if not self._pending:
            return
        try:
            self._fh.write("".join(self._pending))
            self._fh.flush()
            os.fsync(self._fh.fileno())
        except OSError as exc:
            raise write_error(self.path, "the next points and log lines", exc,
                              "what was written before is intact: a rerun with the same "
                              "arguments resumes from it") from exc
        self._pending.clear()

    def finish(self, table: str) -> None:
        """Rewrite the file as the final table followed by the whole log."""
        self.commit()
        self._fh.close()
        try:
            replace_file(self.path, [table, *self._lines])
        except OSError as exc:
            raise write_error(self.path, "the final table", exc,
                              "the file as traced (every point and the log) is intact") from exc

    def close(self) -> None:
        """Close after an interruption: what is still held back is work under way, not written."""
        if not self._fh.closed:
            try:
                self._fh.close()
            except OSError:        # the write that failed already said what is intact
                pass
