"""The files of :func:`granflow.sweep`: keys of points, the CSV and JSON-lines formats, writing.

Every line carries a CRC-32 of its content, so that a line cut short or
changed is recognised and computed again, never read as data. A point's
identity is its canonical JSON with integral floats written as integers, so
that V = 1 and V = 1.0 are one point; the key stored in the file is the
canonical JSON of the point as first given.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import math
import os
import zlib
from collections.abc import Callable
from typing import Any

log = logging.getLogger(__name__)

__all__ = ["plain", "canonical", "identity", "crc", "open_format", "keyed_by_point", "load",
           "replace_file", "write_error",
           "Writer", "CSV_COLUMNS"]

_KEY, _EXTRA, _ERROR, _CRC = "key", "extra", "error", "crc"
#: The bookkeeping columns of the CSV format.
CSV_COLUMNS = (_KEY, _EXTRA, _ERROR, _CRC)


def plain(value: Any) -> Any:
    """JSON-ready Python values: NumPy scalars and arrays to numbers and lists, tuples to lists."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if hasattr(value, "tolist") and type(value) not in (bool, int, float, str):
        return plain(value.tolist())
    return value


def _integral(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _integral(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_integral(v) for v in value]
    if isinstance(value, float) and math.isfinite(value) and value == int(value):
        return int(value)
    return value


def canonical(point) -> str:
    """The canonical JSON of a point (sorted keys, no blanks): the key stored in the file."""
    return json.dumps(plain(point), sort_keys=True, separators=(",", ":"), allow_nan=True)


def identity(point) -> str:
    """What makes two points the same point: the canonical JSON with 1.0 written as 1."""
    return json.dumps(_integral(plain(point)), sort_keys=True, separators=(",", ":"),
                      allow_nan=True)


def crc(text: str) -> str:
    """CRC-32 of a text, as 8 hex digits."""
    return format(zlib.crc32(text.encode("utf-8")) & 0xFFFFFFFF, "08x")


def replace_file(path: str, lines: list[str]) -> None:
    """Replace the file by these lines, atomically (a temporary file, fsync, rename).

    If that fails (a full disk, a file-size limit, a read-only directory) the
    temporary file is removed, the file is as it was, and the OSError is raised.
    """
    tmp = f"{path}.tmp{os.getpid()}"
    try:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            fh.writelines(lines)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError:
        try:
            os.remove(tmp)
        except OSError:
            pass
        raise



# the two line formats
class _JsonLines:
    header = None

    def __init__(self, path):
        self.path = path

    def encode(self, key, point, result, error) -> str:
        body = json.dumps(dict(key=key, point=point, result=result, error=error),
                          sort_keys=True, allow_nan=True)
        return json.dumps(dict(key=key, point=point, result=result, error=error, crc=crc(body)),
                          sort_keys=True, allow_nan=True) + "\n"

    def decode(self, line: str):
        d = json.loads(line)
        stored = d.pop("crc")
        if crc(json.dumps(d, sort_keys=True, allow_nan=True)) != stored:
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
        return self._row(cells + [crc(body)])

    def decode(self, line: str):
        cells = next(csv.reader([line]))
        if self.header is None or len(cells) != len(self.header):
            raise ValueError("wrong number of fields")
        if crc(self._row(cells[:-1])[:-1]) != cells[-1]:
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


def open_format(path: str):
    """The line format of a sweep file, chosen by its extension (.jsonl/.ndjson, else CSV)."""
    return _JsonLines(path) if str(path).endswith((".jsonl", ".ndjson")) else _Csv(path)


def keyed_by_point(fmt) -> bool:
    """Whether the format recovers each point from its key (CSV), so the key must be the default."""
    return isinstance(fmt, _Csv)


class Writer:
    """Appends records to a sweep file, one line each, flushed and fsynced at once.

    A CSV file gets its header with the first record. When that header has no
    result columns (the first points all raised) and a result arrives, the
    file is rewritten with the full header, so that later results get their
    own columns rather than the ``extra`` column.
    """

    def __init__(self, fmt, records: dict[str, dict], open_now: bool = True):
        self.fmt = fmt
        self.records = records          # every record of the file, by identity
        self.fh = None                  # a complete file (open_now False) is not touched
        if open_now:
            try:
                self._open()
            except OSError as exc:
                raise write_error(fmt.path, "the sweep file", exc,
                                  f"the {len(records)} records in it are intact") from exc

    def _open(self) -> None:
        os.makedirs(os.path.dirname(os.path.abspath(self.fmt.path)), exist_ok=True)
        self.fh = open(self.fmt.path, "a", encoding="utf-8", newline="")

    def write(self, ident: str, rec: dict) -> None:
        """Append one record (OSError naming the file and what is intact if it cannot be written)."""
        try:
            self._write(ident, rec)
        except OSError as exc:
            raise write_error(self.fmt.path, f"point {rec['key']}", exc,
                              f"the {len(self.records)} records before it are intact "
                              "(a line cut short is dropped and redone by the next run)") from exc

    def _write(self, ident: str, rec: dict) -> None:
        fmt = self.fmt
        if self.fh is None:
            self._open()
        point, result = rec["point"], rec["result"]
        if isinstance(fmt, _Csv):
            if fmt.header is None:
                self.fh.write(fmt.header_line(point, result or {}))
            elif result and not fmt.result_fields:
                self._full_header(point, result)
        self.fh.write(fmt.encode(rec["key"], point, result, rec["error"]))
        self.fh.flush()
        os.fsync(self.fh.fileno())
        self.records.pop(ident, None)
        self.records[ident] = rec

    def _full_header(self, point, result) -> None:
        fmt = self.fmt
        lines = [fmt.header_line(point, result)]
        lines += [fmt.encode(r["key"], r["point"], r["result"], r["error"])
                  for r in self.records.values()]
        self.fh.close()
        replace_file(fmt.path, lines)
        log.info("sweep file %s: header rewritten with the result columns", fmt.path)
        self.fh = open(fmt.path, "a", encoding="utf-8", newline="")

    def close(self) -> None:
        if self.fh is not None:
            try:
                self.fh.close()
            except OSError:        # the write that failed already said what is intact
                pass


def write_error(path: str, what: str, exc: OSError, intact: str) -> OSError:
    """An OSError saying in one line what could not be written to ``path``, why, and what is intact."""
    why = exc.strerror or type(exc).__name__
    return OSError(exc.errno, f"could not write {what} to {path} ({why}); {intact}")


def load(fmt, ident: Callable[[dict], str]) -> tuple[dict[str, dict], int]:
    """Valid records of an existing file, keyed by ``ident(record)``; broken lines are dropped.

    The file is rewritten without them, so that they are computed again. A
    file that is not a sweep file (a CSV whose first line is not a sweep
    header, a JSON-lines file without one valid record) is refused with a
    ValueError and left as it is.
    """
    path = fmt.path
    if not os.path.exists(path):
        return {}, 0
    with open(path, encoding="utf-8", newline="") as fh:
        try:
            raw = fh.read()
        except UnicodeDecodeError:
            raise _not_a_sweep_file(path, "it is not UTF-8 text") from None
    lines = raw.splitlines(keepends=True)
    _check_sweep_file(fmt, lines)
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
        except Exception:
            dropped += 1
            log.warning("sweep file %s: dropping unreadable line %d", path, i + 1)
            continue
        k = ident(rec)
        done.pop(k, None)                   # a later line (a retried point) wins
        done[k] = rec
        good.append(line)
    try:
        if dropped:
            replace_file(path, good)
        if isinstance(fmt, _Csv) and not done:
            # a header without rows (or nothing readable): start the file afresh
            fmt.header = None
            if good:
                with open(path, "w", encoding="utf-8", newline="") as fh:
                    fh.flush()
                    os.fsync(fh.fileno())
    except OSError as exc:
        raise write_error(path, f"the file without its {dropped} broken lines", exc,
                          "the file is as it was") from exc
    return done, dropped


def _not_a_sweep_file(path: str, why: str) -> ValueError:
    return ValueError(f"out = {path!r} is not a sweep file ({why}): a sweep reads, extends and "
                      "rewrites only a file it wrote; the file is left as it is: give another out, "
                      "or move the file away")


def _check_sweep_file(fmt, lines: list[str]) -> None:
    """Refuse (ValueError) a non-empty file this module did not write, before anything changes it.

    A CSV sweep file starts with its header line; a JSON-lines one has at
    least one valid record. A lone line cut short (the first write of a run
    that was killed) is the sweep's own.
    """
    complete = [line[:-1] for line in lines if line.endswith("\n")]
    if not complete:
        if not lines or lines[0].startswith(("key,", "{")):
            return
        raise _not_a_sweep_file(fmt.path, "it does not start with a sweep header or record")
    if isinstance(fmt, _Csv):
        probe = _Csv(fmt.path)
        if not probe.read_header(complete[0]):
            raise _not_a_sweep_file(fmt.path, "its first line is not a sweep header "
                                    "(key, ..., extra, error, crc)")
        return
    for body in complete:
        try:
            fmt.decode(body)
            return
        except Exception:
            continue
    raise _not_a_sweep_file(fmt.path, "no line is a sweep record with its checksum")
