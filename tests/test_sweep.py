"""Sweeps that lose nothing: immediate writes, resume, truncated lines, interrupts and kill -9."""

import json
import operator
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

import granflow
from granflow.studies import SerialExecutor, grid, read_sweep, sweep

FORMATS = ["csv", "jsonl"]


def _data_lines(path):
    lines = path.read_text().splitlines()
    return [ln for ln in lines if not ln.startswith("key,")] if path.suffix == ".csv" else lines


class Counter:
    """A sweep function that records its calls and what the file held at each call."""

    def __init__(self, path=None, fail=()):
        self.calls = []
        self.seen = []
        self.path = path
        self.fail = set(fail)

    def __call__(self, point):
        self.calls.append(point)
        if self.path is not None and self.path.exists():
            self.seen.append(len(_data_lines(self.path)))
        if point["a"] in self.fail:
            raise RuntimeError(f"no good: {point['a']}")
        return {"prod": point["a"] * point["b"], "label": f"a={point['a']}, b"}


@pytest.mark.parametrize("fmt", FORMATS)
def test_each_point_written_at_once(tmp_path, fmt):
    out = tmp_path / f"s.{fmt}"
    f = Counter(out)
    pts = grid(a=[1, 2, 3], b=[0.5, 2.0])
    res = sweep(f, pts, out, executor=SerialExecutor())
    assert res.computed == 6 and res.resumed == 0
    # at the k-th call, the k - 1 finished points were already in the file
    assert f.seen == list(range(0, 6))
    recs = {json.dumps(r["point"], sort_keys=True): r["result"] for r in read_sweep(out)}
    assert len(recs) == 6
    assert recs[json.dumps({"a": 3, "b": 2.0})]["prod"] == 6.0
    assert recs[json.dumps({"a": 2, "b": 0.5})]["label"] == "a=2, b"


@pytest.mark.parametrize("fmt", FORMATS)
def test_resume_without_recomputing(tmp_path, fmt):
    out = tmp_path / f"s.{fmt}"
    pts = grid(a=[1, 2, 3, 4], b=[1.0])
    first = Counter()
    sweep(first, pts[:2], out, executor=SerialExecutor())
    again = Counter()
    res = sweep(again, pts, out, executor=SerialExecutor())
    assert [p["a"] for p in again.calls] == [3, 4]
    assert res.resumed == 2 and res.computed == 2
    assert [r["point"]["a"] for r in res.records] == [1, 2, 3, 4]
    third = Counter()
    res = sweep(third, pts, out, executor=SerialExecutor())
    assert third.calls == [] and res.resumed == 4
    assert len(_data_lines(out)) == 4


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("damage", ["truncated", "corrupt"])
def test_broken_last_line_is_redone(tmp_path, fmt, damage):
    out = tmp_path / f"s.{fmt}"
    pts = grid(a=[1, 2, 3], b=[1.0])
    sweep(Counter(), pts, out, executor=SerialExecutor())
    text = out.read_text()
    lines = text.splitlines(keepends=True)
    last = lines[-1]
    victim = json.loads(last)["point"]["a"] if fmt == "jsonl" else \
        json.loads(next(iter(__import__("csv").reader([last])))[0])["a"]
    if damage == "truncated":     # died mid-write: no newline
        out.write_text("".join(lines[:-1]) + last[: len(last) // 2])
    else:                         # a full line whose content changed (checksum no longer matches)
        out.write_text("".join(lines[:-1]) + last.replace("1.0", "7.0", 1).replace("1,", "7,", 1))
    assert len(read_sweep(out)) == 2           # never read as data
    f = Counter()
    res = sweep(f, pts, out, executor=SerialExecutor())
    assert [p["a"] for p in f.calls] == [victim]
    assert res.dropped == 0 or res.dropped == 1
    recs = read_sweep(out)
    assert sorted(r["point"]["a"] for r in recs) == [1, 2, 3]
    assert all(r["result"]["prod"] == r["point"]["a"] for r in recs)


def test_errors_recorded_and_retried_on_request(tmp_path):
    out = tmp_path / "s.csv"
    pts = grid(a=[1, 2, 3], b=[1.0])
    res = sweep(Counter(fail={2}), pts, out, executor=SerialExecutor())
    assert res.failed == 1
    err = [r for r in res.records if r["error"]]
    assert len(err) == 1 and "no good: 2" in err[0]["error"]
    f = Counter()
    sweep(f, pts, out, executor=SerialExecutor())
    assert f.calls == []
    f = Counter()
    res = sweep(f, pts, out, executor=SerialExecutor(), retry_failed=True)
    assert [p["a"] for p in f.calls] == [2]
    assert sorted(r["point"]["a"] for r in read_sweep(out) if r["error"] is None) == [1, 2, 3]


def test_keyboard_interrupt_keeps_finished_points(tmp_path):
    out = tmp_path / "s.jsonl"
    pts = grid(a=[1, 2, 3, 4, 5], b=[1.0])

    def f(p):
        if p["a"] == 3:
            raise KeyboardInterrupt
        return {"x": p["a"]}

    with pytest.raises(KeyboardInterrupt):
        sweep(f, pts, out, executor=SerialExecutor())
    assert sorted(r["point"]["a"] for r in read_sweep(out)) == [1, 2]
    g = Counter()
    sweep(g, pts, out, executor=SerialExecutor())
    assert [p["a"] for p in g.calls] == [3, 4, 5]


def test_process_pool_and_progress(tmp_path):
    out = tmp_path / "s.csv"
    seen = []
    res = sweep(operator.itemgetter("a"), grid(a=[1, 2, 3, 4]), out, max_workers=2,
                progress=lambda done, total: seen.append((done, total)))
    assert sorted(r["result"]["value"] for r in res.records) == [1, 2, 3, 4]
    assert seen[-1] == (4, 4) and [d for d, _ in seen] == [1, 2, 3, 4]


def test_bad_input(tmp_path):
    with pytest.raises(ValueError, match="max_workers"):
        sweep(abs, [1], tmp_path / "a.csv", max_workers=0)
    with pytest.raises(ValueError, match="timeout"):
        sweep(abs, [1], tmp_path / "a.csv", timeout=-1)
    with pytest.raises(ValueError, match="key"):
        sweep(abs, [1], tmp_path / "a.csv", key=str)
    with pytest.raises(ValueError, match="func"):
        sweep(None, [1], tmp_path / "a.csv")


SCRIPT = textwrap.dedent("""
    import json, os, sys, time
    from granflow.studies import grid, sweep

    LOG = sys.argv[2]

    def work(p):
        time.sleep(0.15)
        with open(LOG, "a") as fh:          # one line per completed call
            fh.write(json.dumps(p, sort_keys=True) + "\\n")
        return {"sq": p["a"] ** 2}

    if __name__ == "__main__":
        sweep(work, grid(a=list(range(16))), sys.argv[1], max_workers=2, progress=False)
""")


def test_killed_sweep_resumes_without_recomputing(tmp_path):
    script = tmp_path / "run_sweep.py"
    script.write_text(SCRIPT)
    out, log1, log2 = tmp_path / "k.csv", tmp_path / "calls1.log", tmp_path / "calls2.log"
    env = dict(os.environ)
    root = os.path.dirname(os.path.dirname(os.path.abspath(granflow.__file__)))
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    proc = subprocess.Popen([sys.executable, str(script), str(out), str(log1)],
                            start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=env)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if out.exists() and len(_data_lines(out)) >= 4:
                break
            time.sleep(0.02)
        else:
            pytest.fail("the sweep did not write 4 points in 30 s")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)      # the sweep and its pool workers, at once
        proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    first = {json.dumps(r["point"], sort_keys=True) for r in read_sweep(out)}
    assert 4 <= len(first) < 16
    rerun = subprocess.run([sys.executable, str(script), str(out), str(log2)], timeout=60, env=env)
    assert rerun.returncode == 0
    second = log2.read_text().splitlines()
    assert len(second) == len(set(second))
    assert not first & set(second)               # no finished point computed twice
    recs = read_sweep(out)
    keys = [json.dumps(r["point"], sort_keys=True) for r in recs]
    assert len(keys) == len(set(keys)) == 16
    assert first | set(second) == set(keys)
    assert all(r["result"]["sq"] == r["point"]["a"] ** 2 for r in recs)


# -- a worker killed under the default process pool; functions that cannot be sent -------------

def _square(point):
    return {"sq": point["a"] ** 2}


def _square_or_die(point):
    """Kills its own worker process at a = 3 (as the OOM killer or kill -9 would)."""
    if point["a"] == 3:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.02)
    return {"sq": point["a"] ** 2}


def test_killed_pool_worker_stores_no_point_that_did_not_run(tmp_path):
    out = tmp_path / "k.csv"
    pts = grid(a=list(range(12)))
    res = sweep(_square_or_die, pts, out, max_workers=2, max_inflight=4, timeout=60)
    assert res.lost >= 1 and not res.complete
    assert "worker died" in res.message and "again" in res.message
    stored = read_sweep(out)
    assert all(r["error"] is None for r in stored)        # no in-flight point stored as failed
    assert 3 not in {r["point"]["a"] for r in stored}
    assert len(stored) + res.lost <= 12
    # a rerun computes exactly the missing points, without retry_failed
    again = sweep(_square, pts, out, max_workers=2, timeout=60)
    assert again.complete and again.resumed == len(stored) and again.computed == 12 - len(stored)
    recs = read_sweep(out)
    assert sorted(r["point"]["a"] for r in recs) == list(range(12))
    assert all(r["result"]["sq"] == r["point"]["a"] ** 2 for r in recs)


def test_unpicklable_function_refused_before_the_sweep_starts(tmp_path):
    out = tmp_path / "u.csv"
    with pytest.raises(ValueError, match="func.*cannot be sent to worker processes"):
        sweep(lambda p: p, grid(a=[1, 2, 3]), out)
    assert not out.exists()
    # the same function runs in this process with the serial executor
    res = sweep(lambda p: p["a"], grid(a=[1, 2, 3]), out, executor=SerialExecutor())
    assert res.complete and [r["result"]["value"] for r in res.records] == [1, 2, 3]


def test_first_point_raising_still_gives_the_full_csv_header(tmp_path):
    out = tmp_path / "h.csv"
    pts = grid(a=[1, 2, 3], b=[1.0])
    res = sweep(Counter(fail={1}), pts, out, executor=SerialExecutor())
    assert res.failed == 1 and res.complete
    header = out.read_text().splitlines()[0].split(",")
    assert {"prod", "label"} <= set(header)
    for line in _data_lines(out):
        cells = next(iter(__import__("csv").reader([line])))
        assert cells[header.index("extra")] == ""             # nothing pushed into extra
    recs = {r["point"]["a"]: r for r in read_sweep(out)}
    assert recs[1]["error"] and recs[1]["result"] is None
    assert recs[2]["result"]["prod"] == 2.0 and recs[3]["result"]["label"] == "a=3, b"
    # resumed from a file whose first rows are errors: the header is kept, nothing is redone
    f = Counter()
    sweep(f, pts, out, executor=SerialExecutor())
    assert f.calls == []


def test_header_completed_on_resume_after_only_errors(tmp_path):
    out = tmp_path / "e.csv"
    sweep(Counter(fail={1, 2}), grid(a=[1, 2], b=[1.0]), out, executor=SerialExecutor())
    sweep(Counter(), grid(a=[1, 2, 3], b=[1.0]), out, executor=SerialExecutor())
    header = out.read_text().splitlines()[0].split(",")
    assert "prod" in header
    recs = {r["point"]["a"]: r for r in read_sweep(out)}
    assert recs[3]["result"] == {"prod": 3.0, "label": "a=3, b"}
    assert recs[1]["error"] and recs[2]["error"]


@pytest.mark.parametrize("fmt", FORMATS)
def test_integral_float_and_int_are_the_same_point(tmp_path, fmt):
    out = tmp_path / f"n.{fmt}"
    f = Counter()
    res = sweep(f, [{"a": 1, "b": 2}, {"a": 1.0, "b": 2.0}, {"a": 2, "b": 0.5}], out,
                executor=SerialExecutor())
    assert len(f.calls) == 2 and res.computed == 2 and len(res.records) == 2
    g = Counter()
    res = sweep(g, [{"a": 1.0, "b": 2}, {"a": 2.0, "b": 0.5}, {"a": 1.5, "b": 2}], out,
                executor=SerialExecutor())
    assert [p["a"] for p in g.calls] == [1.5]
    assert res.resumed == 2
    assert len(_data_lines(out)) == 3


def test_numpy_results_are_stored_as_numbers(tmp_path):
    import numpy as np
    out = tmp_path / "np.csv"
    sweep(lambda p: {"x": np.float64(p["a"]) / 4, "n": np.int64(p["a"])}, grid(a=[1, 2]), out,
          executor=SerialExecutor())
    recs = read_sweep(out)
    assert [r["result"] for r in recs] == [{"n": 1, "x": 0.25}, {"n": 2, "x": 0.5}]
