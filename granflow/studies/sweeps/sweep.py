"""Sweeps over grids of independent points that lose nothing when interrupted.

:func:`sweep` runs ``func(point)`` for every point of a grid through any
:class:`concurrent.futures.Executor` (a process pool of two workers by
default) and appends each finished point to the output file at once, as one
line (``write`` + ``flush`` + ``os.fsync``). Rerunning the same sweep reads the
file first and computes only the points that are not in it, so a sweep stopped
by Ctrl-C, a crash or ``kill -9`` resumes where it stopped. A line that was
being written when the process died (no final newline, or a checksum that does
not match) is detected, dropped from the file and computed again; it is never
read as data. A point whose worker died, or that the executor could not run,
is not written: the sweep says so (``lost``, ``message``) and a rerun computes
it.

File formats, chosen by the extension of ``out``:

* ``.csv`` (default): a header row, then one row per point with the columns
  ``key``, the point's fields, the result's fields (those of the first result;
  fields that appear later go to the ``extra`` column as JSON), ``error`` and
  ``crc`` (CRC-32 of the rest of the row).
* ``.jsonl``: one JSON object per line with ``key``, ``point``, ``result``,
  ``error`` and ``crc``.

Points are dicts of JSON-serialisable values (numbers, strings, booleans), or
anything :func:`json.dumps` accepts. Two points are the same point when their
canonical JSON (sorted keys) agrees with integral floats written as integers
(``{"V": 1}`` and ``{"V": 1.0}``), unless ``key=`` gives another function.
``func`` returns a dict of results (or a single value, stored as ``value``); it
must be picklable for a process pool (a module-level function), which is
checked before the sweep starts.

Using a Dask cluster
--------------------
Any executor works, for instance that of a Dask distributed client (Dask is
not a dependency of granflow)::

    from dask.distributed import Client
    client = Client("scheduler-address:8786")        # or Client() for a local cluster
    with client.get_executor(pure=False) as ex:
        granflow.sweep(func, points, out="grid.csv", executor=ex)

The file is written by the process that calls :func:`sweep`, never by the
workers, so the workers need no shared file system. Dask reruns a task whose
worker died on another worker; a point it gives up on is not written.
``pure=False`` makes every submission a new task: with Dask's default a point
submitted again soon after a cancelled run (a resume on the same client)
would be taken for the cancelled task and cancelled too.
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import json
import logging
import math
import os
import pickle
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from ...physics.material import check_range
from .io import Writer, canonical, identity, keyed_by_point, load, open_format, plain

log = logging.getLogger(__name__)

__all__ = ["sweep", "read_sweep", "SweepResult", "SerialExecutor", "grid"]


# ---------------------------------------------------------------------------------------------
class SerialExecutor(cf.Executor):
    """An executor that runs each task at once in the calling process (debugging, tests)."""

    def submit(self, fn, /, *args, **kwargs):
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:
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
    lost : int
        Points submitted but not run to the end: their worker died
        (``BrokenProcessPool``), the executor failed or gave up on them, or
        ``timeout`` passed. They are not written; a rerun computes them.
    interrupted : bool
        True when the sweep was stopped (KeyboardInterrupt) before the end.
    message : str
        What happened.
    seconds : float
        Wall time.
    """

    path: str
    records: list[dict] = field(default_factory=list, repr=False)   # repr: counts, not records
    resumed: int = 0
    computed: int = 0
    failed: int = 0
    dropped: int = 0
    lost: int = 0
    interrupted: bool = False
    message: str = ""
    seconds: float = 0.0
    total: int = 0

    @property
    def complete(self) -> bool:
        """Every point of the grid has its line in the file."""
        return not self.interrupted and len(self.records) == self.total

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


def _call(func, point):
    """Run in the worker: (result dict, None) or (None, error message)."""
    try:
        value = func(point)
    except Exception as exc:
        return None, f"{type(exc).__name__}: {exc}"
    result = plain(dict(value) if isinstance(value, dict) else {"value": value})
    try:
        json.dumps(result, allow_nan=True)
    except (TypeError, ValueError) as exc:
        return None, f"func returned a result that cannot be stored as JSON: {exc}"
    return result, None


def read_sweep(path) -> list[dict]:
    """The valid records of a sweep file (``key``, ``point``, ``result``, ``error``).

    Broken lines are skipped (and removed from the file).
    """
    done, _ = load(open_format(str(path)), lambda rec: identity(rec["point"]))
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


def _check_picklable(func) -> None:
    try:
        pickle.dumps(func)
    except Exception as exc:
        raise ValueError(
            f"func = {func!r} cannot be sent to worker processes ({type(exc).__name__}: "
            f"{exc}): define it at module level of an importable module, or pass "
            "executor=SerialExecutor() to run in this process") from None


def _stop_pool(ex: cf.ProcessPoolExecutor) -> None:
    """Shut a pool down without waiting, ending workers that still run a point."""
    procs = list((getattr(ex, "_processes", None) or {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()


class _Run:
    """Submits the points in turn, a bounded number in flight, and writes each as it ends."""

    def __init__(self, ex, func, todo, cap, writer, done, res, prog, timeout):
        self.ex, self.func, self.it, self.cap = ex, func, iter(todo), cap
        self.writer, self.done, self.res, self.prog = writer, done, res, prog
        self.timeout = timeout
        self.pending: dict[cf.Future, tuple[str, str, Any]] = {}
        self.problem: str | None = None       # why the executor stopped taking points

    def fill(self) -> None:
        if self.problem is not None:
            return
        for ident, k, p in self.it:
            try:
                fut = self.ex.submit(_call, self.func, p)
            except (cf.BrokenExecutor, RuntimeError) as exc:   # broken or shut down
                self.problem = f"the executor refused new points ({type(exc).__name__}: {exc})"
                return
            self.pending[fut] = (ident, k, p)
            if len(self.pending) >= self.cap or fut.done():
                return              # an inline executor: write this one first

    def loop(self) -> None:
        self.fill()
        while self.pending:
            finished, _ = cf.wait(list(self.pending), timeout=self.timeout,
                                  return_when=cf.FIRST_COMPLETED)
            if not finished:
                self.problem = f"no point finished within timeout = {self.timeout:g} s"
                for fut in self.pending:
                    fut.cancel()
                self.res.lost += len(self.pending)
                self.pending.clear()
                return
            for fut in finished:
                self._finish(fut)
            self.fill()

    def _finish(self, fut) -> None:
        ident, k, p = self.pending.pop(fut)
        try:
            result, error = fut.result()
        except Exception as exc:
            self.res.lost += 1
            log.warning("sweep: point %s not run to the end (%s: %s); not written", k,
                        type(exc).__name__, exc)
            if isinstance(exc, cf.BrokenExecutor):
                self.problem = (f"a worker died ({type(exc).__name__}); the points in "
                                "flight were not written")
            elif self.problem is None:
                self.problem = f"the executor failed on a point ({type(exc).__name__}: {exc})"
            return
        rec = dict(key=k, point=p, result=result, error=error)
        self.writer.write(ident, rec)
        self.done[ident] = rec
        self.res.computed += 1
        self.res.failed += error is not None
        self.prog(len(self.done))


def sweep(func: Callable, grid_points: Iterable, out: str = "sweep.csv", *,
          executor: cf.Executor | None = None, max_workers: int = 2,
          key: Callable | None = None, progress: bool | Callable | None = None,
          retry_failed: bool = False, max_inflight: int | None = None,
          timeout: float | None = None) -> SweepResult:
    """Run ``func(point)`` for every point not yet in ``out``, writing each result at once.

    Parameters
    ----------
    func : callable
        ``func(point) -> dict`` (or a value, stored as ``value``). Exceptions
        are caught per point and recorded in the ``error`` field. For a
        process pool (the default) it must be picklable; a ValueError naming
        ``func`` is raised before anything runs if it is not.
    grid_points : iterable
        The points (dicts of JSON-serialisable values, e.g. from :func:`grid`).
        The same point given twice (also as ``{"V": 1}`` and ``{"V": 1.0}``)
        is run once.
    out : str or path
        Output file, ``.csv`` or ``.jsonl``; created if missing, resumed if present.
    executor : concurrent.futures.Executor, optional
        Where to run the points; default a ``ProcessPoolExecutor(max_workers)``
        created and shut down here. An executor passed in is not shut down
        (e.g. ``client.get_executor()`` of Dask, :class:`SerialExecutor`).
    max_workers : int
        Workers of the default pool, in [1, 256] (default 2).
    key : callable, optional
        ``key(point) -> str``, what makes two points the same; default the
        canonical JSON of the point (which the CSV format also needs to
        recover the point, so a custom key is supported by the ``.jsonl``
        format only).
    progress : bool or callable, optional
        ``True``: a progress bar on stderr; ``False``: none; ``None`` (default):
        a bar only when stderr is a terminal. A callable is called as
        ``progress(done, total)`` after each point.
    retry_failed : bool
        Recompute points whose earlier run raised (default False: an error
        line counts as finished).
    max_inflight : int, optional
        Bound on the points submitted but not finished (default 4 x workers).
    timeout : float, optional
        Give up when no point finishes for this many seconds (default: wait
        as long as points keep running); the points in flight are then lost
        (not written) and the result says so.

    Returns
    -------
    SweepResult
        ``complete`` when every point has its line. When a worker dies the
        points in flight are not written (``lost``) and the sweep stops, with
        the reason in ``message``; a rerun computes them. On KeyboardInterrupt
        the pending points are cancelled (on any executor), every finished
        point is already on disk, and the interrupt is raised again.
    """
    t0 = time.perf_counter()
    if not callable(func):
        raise ValueError(f"func must be callable, got {type(func).__name__}")
    if not (isinstance(max_workers, int) and not isinstance(max_workers, bool)
            and 1 <= max_workers <= 256):
        raise ValueError(f"max_workers must be an integer in [1, 256], got {max_workers!r}")
    if timeout is not None:
        timeout = check_range("timeout", timeout, 0.0, math.inf)
    if max_inflight is not None:
        max_inflight = int(check_range("max_inflight", max_inflight, 1, 1e6, False, False))
    path = os.fspath(out)
    fmt = open_format(path)
    if key is not None and keyed_by_point(fmt):
        raise ValueError("key: a custom key needs the .jsonl format (the CSV key is the point's JSON)")
    own = executor is None
    if own or isinstance(executor, cf.ProcessPoolExecutor):
        _check_picklable(func)
    identf = key or identity
    points: dict[str, tuple[str, Any]] = {}
    for p in grid_points:
        points.setdefault(identf(p), ((key or canonical)(p), p))
    loaded, dropped = load(fmt, (lambda rec: rec["key"]) if key else
                           (lambda rec: identity(rec["point"])))
    done = {k: r for k, r in loaded.items() if not (retry_failed and r["error"] is not None)}
    todo = [(i, k, p) for i, (k, p) in points.items() if i not in done]
    res = SweepResult(path=path, resumed=sum(1 for i in points if i in done), dropped=dropped,
                      total=len(points))
    enabled = progress is True or (progress is None and sys.stderr.isatty())
    prog = _Progress(len(points), enabled, progress if callable(progress) else None)
    done = {i: done[i] for i in points if i in done}    # progress counts points of this grid
    if done:
        prog(len(done))
    ex = cf.ProcessPoolExecutor(max_workers=max_workers) if own else executor
    cap = max_inflight or 4 * (max_workers if own else max(getattr(ex, "_max_workers", 2), 1))
    writer = run = None
    try:
        writer = Writer(fmt, loaded, open_now=bool(todo))
        run = _Run(ex, func, todo, cap, writer, done, res, prog, timeout)
        run.loop()
    except KeyboardInterrupt:
        res.interrupted = True
        res.message = f"interrupted: {len(done)} of {len(points)} points on disk"
        log.warning("sweep interrupted: %d of %d points on disk in %s", len(done), len(points), path)
        for fut in (run.pending if run is not None else ()):
            fut.cancel()                  # also on an executor passed in (a cluster)
        if own:
            _stop_pool(ex)
        raise
    finally:
        if writer is not None:
            writer.close()
        if own and not res.interrupted:
            if run is not None and run.problem is not None:
                _stop_pool(ex)
            else:
                ex.shutdown(wait=True)
        res.records = [done[i] for i in points if i in done]
        res.seconds = time.perf_counter() - t0
        if not res.interrupted:
            res.message = _message(res, run.problem if run is not None else None)
            if run is not None and run.problem is not None:
                log.warning("sweep %s: %s", path, res.message)
    return res


def _message(res: SweepResult, problem: str | None) -> str:
    left = res.total - len(res.records)
    text = (f"{len(res.records)} of {res.total} points in the file ({res.resumed} resumed, "
            f"{res.computed} computed, {res.failed} raised)")
    if problem is None:
        return text
    return (f"stopped: {problem}; {text}; {res.lost} lost, {left} not in the file: "
            "run the sweep again to compute them")
