"""Sweeps over grids of independent points that lose nothing when interrupted.

:func:`sweep` runs ``func(point)`` for every point of a grid through any
:class:`concurrent.futures.Executor` (a process pool of two workers by
default) and appends each finished point to the output file at once, as one
line (``write`` + ``flush`` + ``os.fsync``). Rerunning the same sweep reads the
file first and computes only the points that are not in it, so a sweep stopped
by Ctrl-C, a crash or ``kill -9`` resumes where it stopped. A line that was
being written when the process died (no final newline, or a checksum that does
not match) is detected, dropped from the file and computed again; it is never
read as data.

File formats, chosen by the extension of ``out``:

* ``.csv`` (default): a header row, then one row per point with the columns
  ``key``, the point's fields, the result's fields (those of the first result;
  fields that appear later go to the ``extra`` column as JSON), ``error`` and
  ``crc`` (CRC-32 of the rest of the row).
* ``.jsonl``: one JSON object per line with ``key``, ``point``, ``result``,
  ``error`` and ``crc``.

Points are dicts of JSON-serialisable values (numbers, strings, booleans), or
anything :func:`json.dumps` accepts; the key of a point is its canonical JSON
(sorted keys) unless ``key=`` gives another function. ``func`` returns a dict
of results (or a single value, stored as ``value``); it must be picklable for
a process pool (a module-level function).

Using a Dask cluster
--------------------
Any executor works, for instance that of a Dask distributed client (Dask is
not a dependency of granflow)::

    from dask.distributed import Client
    client = Client("scheduler-address:8786")        # or Client() for a local cluster
    with client.get_executor() as ex:
        granflow.studies.sweep(func, points, out="grid.csv", executor=ex)

The file is written by the process that calls :func:`sweep`, never by the
workers, so the workers need no shared file system.
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import io
import itertools
import json
import logging
import os
import sys
import time
import zlib
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

log = logging.getLogger(__name__)

__all__ = ["sweep", "read_sweep", "SweepResult", "SerialExecutor", "grid"]

_KEY, _EXTRA, _ERROR, _CRC = "key", "extra", "error", "crc"


# ---------------------------------------------------------------------------------------------
class SerialExecutor(cf.Executor):
    """An executor that runs each task at once in the calling process (debugging, tests)."""

    def submit(self, fn, /, *args, **kwargs):
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:        # noqa: BLE001 - delivered through the future
            if isinstance(exc, KeyboardInterrupt):
                raise
            fut.set_exception(exc)
        return fut


def grid(**axes: Iterable) -> list[dict]:
    """The Cartesian product of named axes as a list of point dicts.

    Example: ``grid(V=[0.5, 1, 2], g=[0.01, 0.05])`` gives six points.
    """
    names = list(axes)
    return [dict(zip(names, values)) for values in itertools.product(*(list(axes[n]) for n in names))]


@dataclass
class SweepResult:
    """What a sweep produced.

    Attributes
    ----------
    path : str
        The output file.
    records : list of dict
        One per point of the grid that has a line in the file, in grid order:
        ``{"key", "point", "result", "error"}``.
    resumed : int
        Points found in the file (not recomputed).
    computed : int
        Points computed by this call.
    failed : int
        Points whose function raised (their ``error`` holds the message).
    dropped : int
        Broken lines (truncated or corrupt) dropped from the file and redone.
    interrupted : bool
        True when the sweep was stopped (KeyboardInterrupt) before the end.
    seconds : float
        Wall time.
    """

    path: str
    records: list[dict] = field(default_factory=list)
    resumed: int = 0
    computed: int = 0
    failed: int = 0
    dropped: int = 0
    interrupted: bool = False
    seconds: float = 0.0

    @property
    def complete(self) -> bool:
        return not self.interrupted

    def results(self) -> list[dict]:
        """Point and result fields merged, one dict per record (error as ``error``)."""
        out = []
        for r in self.records:
            d = dict(r["point"]) if isinstance(r["point"], dict) else {"point": r["point"]}
            if isinstance(r["result"], dict):
                d.update(r["result"])
            d["error"] = r["error"]
            out.append(d)
        return out


def _canonical(point) -> str:
    return json.dumps(point, sort_keys=True, separators=(",", ":"), allow_nan=True)


def _crc(text: str) -> str:
    return format(zlib.crc32(text.encode("utf-8")) & 0xFFFFFFFF, "08x")


def _as_result(value) -> dict:
    return dict(value) if isinstance(value, dict) else {"value": value}


def _call(func, point):
    """Run in the worker: (result dict, None) or (None, error message)."""
    try:
        return _as_result(func(point)), None
    except Exception as exc:                  # noqa: BLE001 - reported per point
        return None, f"{type(exc).__name__}: {exc}"


# ---------------------------------------------------------------------------------------------
# the two line formats
# ---------------------------------------------------------------------------------------------
class _JsonLines:
    header = None

    def __init__(self, path):
        self.path = path

    def encode(self, key, point, result, error) -> str:
        body = json.dumps(dict(key=key, point=point, result=result, error=error),
                          sort_keys=True, allow_nan=True)
        return json.dumps(dict(key=key, point=point, result=result, error=error, crc=_crc(body)),
                          sort_keys=True, allow_nan=True) + "\n"

    def decode(self, line: str):
        d = json.loads(line)
        crc = d.pop("crc")
        if _crc(json.dumps(d, sort_keys=True, allow_nan=True)) != crc:
            raise ValueError("checksum mismatch")
        return d

    def header_line(self, point, result) -> str | None:
        return None

    def read_header(self, line) -> bool:
        return False


class _Csv:
    def __init__(self, path):
        self.path = path
        self.header: list[str] | None = None
        self.point_fields: list[str] = []
        self.result_fields: list[str] = []

    @staticmethod
    def _cell(v) -> str:
        if v is None:
            return ""
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return repr(v)
        if isinstance(v, (int, str)):
            return str(v)
        return json.dumps(v)

    @staticmethod
    def _parse(s: str):
        if s == "":
            return None
        if s in ("true", "false"):
            return s == "true"
        for conv in (int, float):
            try:
                return conv(s)
            except ValueError:
                pass
        if s[:1] in "[{\"":
            try:
                return json.loads(s)
            except ValueError:
                pass
        return s

    @staticmethod
    def _row(cells) -> str:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(cells)
        return buf.getvalue()

    def header_line(self, point, result) -> str:
        self.point_fields = sorted(point) if isinstance(point, dict) else ["point"]
        self.result_fields = sorted(result) if isinstance(result, dict) else []
        self.header = [_KEY] + [f"point.{k}" if k in self.result_fields or k in
                                (_KEY, _EXTRA, _ERROR, _CRC) else k for k in self.point_fields] \
            + self.result_fields + [_EXTRA, _ERROR, _CRC]
        return self._row(self.header)

    def read_header(self, line: str) -> bool:
        cells = next(csv.reader([line]))
        if not cells or cells[0] != _KEY or cells[-1] != _CRC:
            return False
        self.header = cells
        return True

    def encode(self, key, point, result, error) -> str:
        pvals = [point.get(k) for k in self.point_fields] if isinstance(point, dict) else [point]
        res = result or {}
        rvals = [res.get(k) for k in self.result_fields]
        extra = {k: v for k, v in res.items() if k not in self.result_fields}
        cells = [key] + [self._cell(v) for v in pvals] + [self._cell(v) for v in rvals] + \
            [json.dumps(extra) if extra else "", error or ""]
        body = self._row(cells)[:-1]
        return self._row(cells + [_crc(body)])

    def decode(self, line: str):
        cells = next(csv.reader([line]))
        if self.header is None or len(cells) != len(self.header):
            raise ValueError("wrong number of fields")
        if _crc(self._row(cells[:-1])[:-1]) != cells[-1]:
            raise ValueError("checksum mismatch")
        key = cells[0]
        point = json.loads(key)
        n_p = len(point) if isinstance(point, dict) else 1
        names = self.header[1:-3]
        vals = cells[1:-3]
        result = {n: self._parse(v) for n, v in zip(names[n_p:], vals[n_p:])}
        if cells[-3]:
            result.update(json.loads(cells[-3]))
        if isinstance(point, dict):
            self.point_fields = sorted(point)
        self.result_fields = list(names[n_p:])
        return dict(key=key, point=point, result=None if cells[-2] else result,
                    error=cells[-2] or None)


def _format(path: str):
    return _JsonLines(path) if str(path).endswith((".jsonl", ".ndjson")) else _Csv(path)


def _load(fmt) -> tuple[dict[str, dict], int]:
    """Valid records of an existing file, keyed; drop broken lines by rewriting the file."""
    path = fmt.path
    if not os.path.exists(path):
        return {}, 0
    with open(path, "r", encoding="utf-8", newline="") as fh:
        raw = fh.read()
    lines = raw.splitlines(keepends=True)
    done: dict[str, dict] = {}
    good: list[str] = []
    dropped = 0
    have_header = fmt.header is not None
    for i, line in enumerate(lines):
        if not line.endswith("\n"):
            dropped += 1
            log.warning("sweep file %s: dropping a truncated last line (%d characters)", path,
                        len(line))
            continue
        body = line[:-1]
        if isinstance(fmt, _Csv) and not have_header:
            if fmt.read_header(body):
                have_header = True
                good.append(line)
                continue
            dropped += 1
            continue
        try:
            rec = fmt.decode(body)
        except Exception:                       # noqa: BLE001 - any broken line is redone
            dropped += 1
            log.warning("sweep file %s: dropping unreadable line %d", path, i + 1)
            continue
        done.pop(rec["key"], None)          # a later line (a retried point) wins
        done[rec["key"]] = rec
        good.append(line)
    if dropped:
        tmp = f"{path}.tmp{os.getpid()}"
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            fh.writelines(good)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    if isinstance(fmt, _Csv) and not done:
        # a header without rows (or nothing readable): start the file afresh
        fmt.header = None
        if good:
            with open(path, "w", encoding="utf-8", newline="") as fh:
                fh.flush()
                os.fsync(fh.fileno())
    return done, dropped


def read_sweep(path) -> list[dict]:
    """The valid records of a sweep file (``key``, ``point``, ``result``, ``error``).

    Broken lines are skipped (and removed from the file).
    """
    done, _ = _load(_format(str(path)))
    return list(done.values())


class _Progress:
    def __init__(self, total: int, enabled: bool, callback: Callable | None):
        self.total = total
        self.enabled = enabled
        self.callback = callback
        self.t0 = time.perf_counter()

    def __call__(self, done: int):
        if self.callback is not None:
            self.callback(done, self.total)
        if self.enabled:
            frac = done / self.total if self.total else 1.0
            n = int(30 * frac)
            el = time.perf_counter() - self.t0
            sys.stderr.write(f"\r[{'#' * n}{'.' * (30 - n)}] {done}/{self.total} {el:6.1f} s")
            if done >= self.total:
                sys.stderr.write("\n")
            sys.stderr.flush()


def sweep(func: Callable, grid_points: Iterable, out: str = "sweep.csv", *,
          executor: cf.Executor | None = None, max_workers: int = 2,
          key: Callable | None = None, progress: bool | Callable | None = None,
          retry_failed: bool = False, max_inflight: int | None = None) -> SweepResult:
    """Run ``func(point)`` for every point not yet in ``out``, writing each result at once.

    Parameters
    ----------
    func : callable
        ``func(point) -> dict`` (or a value, stored as ``value``). Exceptions
        are caught per point and recorded in the ``error`` field.
    grid_points : iterable
        The points (dicts of JSON-serialisable values, e.g. from :func:`grid`).
        Duplicates (same key) are run once.
    out : str or path
        Output file, ``.csv`` or ``.jsonl``; created if missing, resumed if present.
    executor : concurrent.futures.Executor, optional
        Where to run the points; default a ``ProcessPoolExecutor(max_workers)``
        created and shut down here. An executor passed in is not shut down
        (e.g. ``client.get_executor()`` of Dask, :class:`SerialExecutor`).
    max_workers : int
        Workers of the default pool, in [1, 256] (default 2).
    key : callable, optional
        ``key(point) -> str``; default the canonical JSON of the point (which
        the CSV format also needs to recover the point, so a custom key is
        supported by the ``.jsonl`` format only).
    progress : bool or callable, optional
        ``True``: a progress bar on stderr; ``False``: none; ``None`` (default):
        a bar only when stderr is a terminal. A callable is called as
        ``progress(done, total)`` after each point.
    retry_failed : bool
        Recompute points whose earlier run raised (default False: an error
        line counts as finished).
    max_inflight : int, optional
        Bound on the points submitted but not finished (default 4 x workers).

    Returns
    -------
    SweepResult
        On KeyboardInterrupt the pending points are cancelled, every finished
        point is already on disk, and the interrupt is raised again.
    """
    t0 = time.perf_counter()
    if not callable(func):
        raise ValueError(f"func must be callable, got {type(func).__name__}")
    if not (isinstance(max_workers, int) and 1 <= max_workers <= 256):
        raise ValueError(f"max_workers must be an integer in [1, 256], got {max_workers!r}")
    path = os.fspath(out)
    fmt = _format(path)
    if key is not None and isinstance(fmt, _Csv):
        raise ValueError("key: a custom key needs the .jsonl format (the CSV key is the point's JSON)")
    keyf = key or _canonical
    points: dict[str, Any] = {}
    for p in grid_points:
        points.setdefault(keyf(p), p)
    done, dropped = _load(fmt)
    if retry_failed:
        done = {k: r for k, r in done.items() if r["error"] is None}
    todo = [(k, p) for k, p in points.items() if k not in done]
    res = SweepResult(path=path, resumed=sum(1 for k in points if k in done), dropped=dropped)
    enabled = progress is True or (progress is None and sys.stderr.isatty())
    prog = _Progress(len(points), enabled, progress if callable(progress) else None)
    n_done = res.resumed
    if n_done:
        prog(n_done)
    own = executor is None
    ex = cf.ProcessPoolExecutor(max_workers=max_workers) if own else executor
    inflight_cap = max_inflight or 4 * (max_workers if own else max(getattr(ex, "_max_workers", 2), 1))
    try:
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        with open(path, "a", encoding="utf-8", newline="") as fh:
            pending: dict[cf.Future, tuple[str, Any]] = {}
            it = iter(todo)

            def fill():
                for k, p in it:
                    fut = ex.submit(_call, func, p)
                    pending[fut] = (k, p)
                    if len(pending) >= inflight_cap or fut.done():
                        break              # an inline executor: write this one first

            fill()
            while pending:
                finished, _ = cf.wait(list(pending), return_when=cf.FIRST_COMPLETED)
                for fut in finished:
                    k, p = pending.pop(fut)
                    try:
                        result, error = fut.result()
                    except Exception as exc:          # noqa: BLE001 - worker died, pickling...
                        result, error = None, f"{type(exc).__name__}: {exc}"
                    if isinstance(fmt, _Csv) and fmt.header is None:
                        fh.write(fmt.header_line(p, result or {}))
                    line = fmt.encode(k, p, result, error)
                    fh.write(line)
                    fh.flush()
                    os.fsync(fh.fileno())
                    done[k] = dict(key=k, point=p, result=result, error=error)
                    res.computed += 1
                    res.failed += error is not None
                    n_done += 1
                    prog(n_done)
                fill()
    except KeyboardInterrupt:
        res.interrupted = True
        log.warning("sweep interrupted: %d of %d points on disk in %s", len(done), len(points), path)
        if own:
            ex.shutdown(wait=False, cancel_futures=True)
        raise
    finally:
        if own and not res.interrupted:
            ex.shutdown(wait=True)
        res.records = [done[k] for k in points if k in done]
        res.seconds = time.perf_counter() - t0
    return res
