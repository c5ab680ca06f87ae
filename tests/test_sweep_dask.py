"""A sweep on a real Dask cluster (two worker processes): a worker killed and the sweep
stopped mid-way, then resumed with nothing lost and nothing finished computed again."""

import json
import os
import signal
import time

import distributed  # in the test extra: this test runs, never skips
import pytest

from granflow.studies import grid, read_sweep, sweep

WAIT = 60          # seconds: the bound on every wait of this test
N = 16


def work(point):
    """A trivial point: sleeps a little (so that points are in flight), logs its completion."""
    time.sleep(0.1)
    with open(point["log"], "a") as fh:
        fh.write(json.dumps(point["a"]) + "\n")
    return {"sq": point["a"] ** 2}


def test_sweep_on_a_local_cluster_survives_a_killed_worker_and_resumes(tmp_path):
    out, log = tmp_path / "dask.csv", tmp_path / "calls.log"
    points = grid(a=list(range(N)), log=[str(log)])
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, timeout=WAIT) as cluster, \
            distributed.Client(cluster, timeout=WAIT) as client:
        pids = sorted(client.run(os.getpid, wait=True).values())
        assert len(pids) == 2 and os.getpid() not in pids        # two real worker processes
        killed = []

        def kill_then_stop(done, total):
            if done == 3 and not killed:                           # a worker dies mid-sweep
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])
            if done == 8:                                          # then the sweep is stopped
                raise KeyboardInterrupt

        with pytest.raises(KeyboardInterrupt):
            with client.get_executor(pure=False) as ex:
                sweep(work, points, out, executor=ex, progress=kill_then_stop, timeout=WAIT)
        assert killed
        on_disk = {r["point"]["a"] for r in read_sweep(out)}
        assert len(on_disk) == 8
        n_first = len(log.read_text().splitlines())
        # resume on the same cluster: only the points not on disk are computed
        with client.get_executor(pure=False) as ex:
            second = sweep(work, points, out, executor=ex, timeout=WAIT)
    missing = set(range(N)) - on_disk
    assert second.complete and second.lost == 0
    assert second.resumed == 8 and second.computed == len(missing)
    rerun_calls = {json.loads(x) for x in log.read_text().splitlines()[n_first:]}
    assert not rerun_calls & on_disk                             # nothing finished is redone
    assert rerun_calls >= missing
    recs = read_sweep(out)
    keys = [r["key"] for r in recs]
    assert len(keys) == len(set(keys)) == N                      # nothing lost, nothing twice
    assert all(r["error"] is None and r["result"]["sq"] == r["point"]["a"] ** 2 for r in recs)
