"""The Dask executor's embedded cluster.  The pipeline runs on Dask (a real ``dask scheduler``
with two ``dask worker`` processes and a worker killed mid-task; the client killed with its
embedded workers alive) are in test_processes.py, beside the undisturbed serial run they are
compared with byte for byte; the rest of the suite runs serially (tests/conftest.py says why).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from synpipe.errors import ConfigError


def test_embedded_cluster_listens_on_localhost_only(tmp_path: Path) -> None:
    """Scheduler, nannies and workers bind 127.0.0.1 and no dashboard is served; a worker that
    cannot read the raw folder is named in the error."""
    import psutil
    from rich.console import Console

    from synpipe.engine.executor import DaskExecutor

    ex = DaskExecutor(Console(), jobs=2)
    try:
        pids = {os.getpid(), *(p.pid for p in psutil.Process().children(recursive=True))}
        listening = [c for c in psutil.net_connections(kind="inet")
                     if c.status == psutil.CONN_LISTEN and c.pid in pids]
        assert len(listening) >= 3  # the scheduler and two workers at least
        assert {c.laddr.ip for c in listening} == {"127.0.0.1"}, listening
        assert not [c for c in listening if c.laddr.port == 8787]  # no dashboard
        # the scheduler's HTTP server (Dask always starts one) answers nothing
        import urllib.error
        import urllib.request

        port = ex.cluster.scheduler.http_server.port
        for path in ("/", "/health", "/status", "/metrics", "/info/main/workers.html"):
            with pytest.raises(urllib.error.HTTPError, match="404"):
                urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=10)
        assert ex.workers == 2
        with pytest.raises(ConfigError, match=r"^worker tcp://127\.0\.0\.1:\d+: cannot read the raw "
                                              r"folder /nonexistent/raw \(and 1 more worker\(s\)\)"):
            ex._check([Path("/nonexistent/raw")], tmp_path / "cache")
        ex._check([tmp_path], tmp_path / "cache")  # both can
    finally:
        ex.close()


def _burn(seconds: float) -> None:
    import time

    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


def test_an_instance_is_charged_its_own_cpu_not_its_neighbours() -> None:
    """The timeline's ``cpu_s`` clock counts the instance's thread, its map chunks on the cluster
    and the pool processes it reaped; not another thread of the same worker (the process clock
    did: two retargets seceded on one worker each showed the other's work)."""
    import multiprocessing
    import threading

    from synpipe.engine import executor

    executor._MAP_CPU.total = 0.0
    c0 = executor._instance_cpu()
    neighbour = threading.Thread(target=_burn, args=(0.4,))
    neighbour.start()
    neighbour.join()
    assert executor._instance_cpu() - c0 < 0.1

    c0 = executor._instance_cpu()
    child = multiprocessing.get_context("fork").Process(target=_burn, args=(0.4,))
    child.start()
    child.join()
    assert executor._instance_cpu() - c0 >= 0.35

    c0 = executor._instance_cpu()
    _burn(0.2)
    executor._MAP_CPU.total += 1.5  # what dask_map adds as its chunks come back
    assert 1.65 <= executor._instance_cpu() - c0 < 1.9


def test_instances_waiting_for_a_worker_go_longest_chain_first() -> None:
    """runner.heights on the demo's plan: every instance ranks above what it feeds (so a chain that
    starts late, the primitives' vmp datasets, goes before figures only the report waits for),
    the report is 0, and the executor hands the rank to Dask as the task's priority, below the
    priority of a running instance's map items (100)."""
    from synpipe.config import load_config
    from synpipe.engine.executor import DaskExecutor, InstanceTask
    from synpipe.engine.runner import heights
    from synpipe.engine.spec import expand, load_specs

    repo = Path(__file__).resolve().parents[2]
    plan = expand(load_specs(), load_config(repo / "configs" / "demo.yaml"))
    h = heights(plan)
    assert set(h) == {i.id for i in plan} and h["report"] == 0
    for inst in plan:
        for u in inst.upstream:
            assert h[u] >= h[inst.id] + 1, (u, inst.id)
    assert h["retarget:vmp_svh"] > h["figures:grasps"] >= 1
    assert max(h.values()) < 100

    class Client:
        loop = None

        def submit(self, fn, task, **kw):  # type: ignore[no-untyped-def]
            self.kw = kw
            return object()

    ex = DaskExecutor.__new__(DaskExecutor)
    ex.client, ex.futures, ex._done = Client(), {}, set()
    task = InstanceTask(id="fit:x/y", module="m", outputs=(), vars={}, inputs={}, raw_listings={}, params={},
                        cosmetic={}, store_root=Path("."), key="k" * 32, jobs=1, priority=7)
    ex.submit(task)
    assert ex.client.kw["priority"] == 7 and ex.client.kw["pure"] is False
