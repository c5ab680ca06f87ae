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


def test_dask_local_cluster_executor(tmp_path):
    """The documented Dask use: client.get_executor() (skipped when Dask is not installed)."""
    distributed = pytest.importorskip("dask.distributed")
    out = tmp_path / "d.csv"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        with client.get_executor() as ex:
            res = sweep(operator.itemgetter("a"), grid(a=[1, 2, 3]), out, executor=ex)
    assert sorted(r["result"]["value"] for r in res.records) == [1, 2, 3]
    again = sweep(operator.itemgetter("a"), grid(a=[1, 2, 3, 4]), out, executor=SerialExecutor())
    assert again.resumed == 3 and again.computed == 1
