"""The Dask executor: the embedded cluster, a real ``dask scheduler`` with two ``dask worker``
processes, a worker killed mid-task, and the client killed with its embedded workers alive.

The rest of the suite runs on the serial executor (tests/conftest.py says why); these tests
and the end-to-end demo run (tests/test_pipeline_e2e.py) run on Dask.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from small_runs import children, eight_recordings, leftovers, outputs, running, start_k

from synpipe.errors import ConfigError

needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc (Linux)")


def wait_for(cond, timeout: float = 60.0, what: str = "") -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise TimeoutError(what)
        time.sleep(0.05)


def where(root: Path) -> dict[str, str]:
    """Instance -> the worker that ran it in the last run (the lock file's timeline)."""
    lock = yaml.safe_load((root / "data/processed/locks/k.lock.yaml").read_text())
    return {k: v["ran"]["where"] for k, v in lock["stages"].items() if "ran" in v}


@pytest.fixture(scope="module")
def embedded_ref(tmp_path_factory: pytest.TempPathFactory, small_demo_corpus: Path) -> Path:
    """The 8-recording pipeline run on the embedded cluster (the default executor)."""
    root = tmp_path_factory.mktemp("embedded")
    eight_recordings(root, small_demo_corpus)
    proc = start_k(root, "--executor", "dask")
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, out
    assert "dask: 2 worker(s), embedded cluster" in out, out
    return root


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
        assert ex.workers == 2
        with pytest.raises(ConfigError, match=r"^worker tcp://127\.0\.0\.1:\d+: cannot read the raw "
                                              r"folder /nonexistent/raw \(and 1 more worker\(s\)\)"):
            ex._check([Path("/nonexistent/raw")], tmp_path / "cache")
        ex._check([tmp_path], tmp_path / "cache")  # both can
    finally:
        ex.close()


# -- an existing cluster: a real scheduler and two workers ---------------------------------------
@contextlib.contextmanager
def cluster(tmp: Path) -> Iterator[tuple[str, list[subprocess.Popen[bytes]]]]:
    """``dask scheduler`` and two ``dask worker`` processes on localhost, from the project's venv,
    each worker in its own working directory; yields (address, worker processes)."""
    sched_file = tmp / "scheduler.json"
    common = ["--host", "127.0.0.1", "--no-dashboard"]
    procs: list[subprocess.Popen[bytes]] = []
    log = open(tmp / "cluster.log", "wb")  # noqa: SIM115 - closed below
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                                       "--port", "0", "--scheduler-file", str(sched_file), *common],
                                      stdout=log, stderr=subprocess.STDOUT, start_new_session=True))
        wait_for(sched_file.exists, 60, "the scheduler did not start")
        workers = []
        for i in range(2):
            cwd = tmp / f"worker{i}"
            cwd.mkdir()
            w = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", "--scheduler-file",
                                  str(sched_file), "--nthreads", "1", "--nworkers", "1", *common],
                                 cwd=cwd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
            procs.append(w)
            workers.append(w)
        from distributed import Client

        with Client(scheduler_file=str(sched_file), timeout="60s") as c:
            c.wait_for_workers(2, timeout=60)
            address = c.scheduler.address
        yield address, workers
    finally:
        for p in procs:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)
            p.wait()
        log.close()


@needs_proc
@pytest.mark.slow
def test_scheduler_run_matches_embedded_and_survives_a_killed_worker(
        tmp_path: Path, small_demo_corpus: Path, embedded_ref: Path) -> None:
    """``--scheduler``: both workers run tasks; one is killed with SIGKILL in the middle of the
    report (figures as tasks): the run finishes and its outputs are byte-identical to the
    embedded default's."""
    from distributed import Client

    ws = tmp_path / "ws"
    eight_recordings(ws, small_demo_corpus)
    with cluster(tmp_path) as (address, _):
        killed: list[str] = []

        def kill_mid_report() -> None:
            with Client(address, timeout="30s") as c:
                pids = c.run(os.getpid)
                t0 = time.monotonic()
                while time.monotonic() - t0 < 240:
                    for addr, keys in c.processing().items():
                        if any(str(k).startswith("synpipe-report-") for k in keys):
                            time.sleep(1.0)  # inside the stage: its figure tasks are out
                            os.kill(pids[addr], signal.SIGKILL)
                            killed.append(addr)
                            return
                    time.sleep(0.05)

        killer = threading.Thread(target=kill_mid_report, daemon=True)
        killer.start()
        proc = start_k(ws, "--scheduler", address)
        out, _ = proc.communicate(timeout=400)
        killer.join(timeout=10)
    assert proc.returncode == 0, out
    assert killed, "the report never ran on a worker"
    ran_on = where(ws)
    assert len(set(ran_on.values())) >= 2, ran_on  # both workers (and the restarted one) ran tasks
    assert killed[0] not in {ran_on["report"]}  # the report was run again elsewhere
    assert outputs(ws) == outputs(embedded_ref)
    # the killed task's temporary folder is the only leftover; the next run (a no-op: it starts
    # no executor, so the cluster being gone does not matter) removes it
    assert {p.parent.name for p in leftovers(ws)} <= {"tmp"}
    again = start_k(ws, "--scheduler", address)
    out, _ = again.communicate(timeout=120)
    assert again.returncode == 0 and "running" not in out, out
    assert leftovers(ws) == []


@needs_proc
@pytest.mark.slow
def test_kill_9_of_the_client_takes_its_embedded_workers(
        tmp_path: Path, small_demo_corpus: Path, embedded_ref: Path) -> None:
    """kill -9 of ``synpipe run`` while its embedded cluster's workers compute: the workers end
    with it, the next run starts at once and its outputs are those of an undisturbed run."""
    ws = tmp_path / "ws"
    eight_recordings(ws, small_demo_corpus)
    proc = start_k(ws, "--executor", "dask")
    assert proc.stdout is not None
    try:
        seen = ""
        while not seen.startswith("running evaluate"):
            seen = proc.stdout.readline()
            assert seen, "the run ended before evaluate"
        workers = children(proc.pid)
        assert len(workers) >= 2, workers
        os.kill(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=30)  # no worker outlives it holding the pipe
        wait_for(lambda: not any(running(w) for w in workers), timeout=15,
                 what="a worker outlived the killed run")
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    again = start_k(ws, "--executor", "dask")
    out, _ = again.communicate(timeout=300)
    assert again.returncode == 0, out
    assert "waiting" not in out, out
    assert outputs(ws) == outputs(embedded_ref)
    assert leftovers(ws) == []
