"""Real processes: two runs at once on one workspace, and a run killed with SIGKILL."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest
import yaml
from small_runs import children, cluster, eight_recordings, leftovers, outputs, running, start_k, where

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def ws(tmp_path: Path, small_demo_corpus: Path) -> Path:
    """A workspace with the 8-recording PCA pipeline (tests/engine/small_runs.py)."""
    eight_recordings(tmp_path, small_demo_corpus)
    return tmp_path


def start(ws: Path, *extra: str) -> subprocess.Popen[str]:
    return start_k(ws, *extra)


def wait_for(cond, timeout: float = 60.0, what: str = "") -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise TimeoutError(what)
        time.sleep(0.05)


def holder(ws: Path) -> str:
    p = ws / "data/processed/.run.lock"
    return p.read_text() if p.exists() else ""


def committed(ws: Path) -> int:
    p = ws / "data/processed/locks/k.lock.yaml"
    try:
        return len(yaml.safe_load(p.read_text())["stages"])
    except (OSError, TypeError, KeyError, yaml.YAMLError):
        return 0


def test_second_run_waits_for_the_first(ws: Path) -> None:
    first = start(ws)
    wait_for(lambda: f"pid {first.pid}" in holder(ws))
    second = start(ws)
    out2, _ = second.communicate(timeout=180)
    out1, _ = first.communicate(timeout=180)
    assert first.returncode == 0 and second.returncode == 0, out1 + out2
    assert "waiting" in out2
    assert " started at " not in out2  # the first did all the work; the second found it cached
    refuse = start(ws, "--no-wait")
    assert refuse.wait(timeout=60) == 0  # nobody holds the workspace now


def test_second_run_can_refuse(ws: Path) -> None:
    first = start(ws)
    wait_for(lambda: f"pid {first.pid}" in holder(ws))
    second = start(ws, "--no-wait")
    out2, _ = second.communicate(timeout=60)
    first.communicate(timeout=180)
    assert second.returncode == 1
    assert "in use by synpipe" in out2


def test_kill_9_leaves_cache_consistent(ws: Path) -> None:
    proc = start(ws)
    wait_for(lambda: committed(ws) >= 4, timeout=120)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done_before = committed(ws)
    again = start(ws)
    out, _ = again.communicate(timeout=180)
    assert again.returncode == 0, out
    assert out.count("skipped") >= min(done_before, 4)
    assert (ws / "reports/k/index.html").is_file()
    final = start(ws)
    out, _ = final.communicate(timeout=180)
    assert final.returncode == 0 and " started at " not in out
    assert not any((ws / "data/processed/tmp").iterdir())


# -- kill -9 while the pool's workers are alive ------------------------------------------------

needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc (Linux)")


@pytest.fixture(scope="module")
def ref(tmp_path_factory: pytest.TempPathFactory, small_demo_corpus: Path) -> Path:
    """An undisturbed run of the 8-recording pipeline."""
    root = tmp_path_factory.mktemp("ref")
    eight_recordings(root, small_demo_corpus)
    clean = start_k(root)
    out, _ = clean.communicate(timeout=300)
    assert clean.returncode == 0, out
    return root


@needs_proc
@pytest.mark.slow
@pytest.mark.parametrize("victims", ["main", "group"])
def test_kill_9_with_workers_alive_then_next_run_is_identical(
        tmp_path: Path, small_demo_corpus: Path, ref: Path, victims: str) -> None:
    ws = tmp_path / "ws"
    eight_recordings(ws, small_demo_corpus)
    proc = start_k(ws)
    workers: list[int] = []
    try:
        t0 = time.monotonic()
        while len(workers) < 2 and proc.poll() is None and time.monotonic() - t0 < 120:
            workers = children(proc.pid)  # the pool's two workers
            time.sleep(0.005)
        assert len(workers) == 2, "the run ended before its pool had workers"
        if victims == "main":
            os.kill(proc.pid, signal.SIGKILL)
        else:
            os.killpg(proc.pid, signal.SIGKILL)
        # a worker that outlives the run holds its stdout: reading it to the end would hang
        proc.communicate(timeout=30)
        wait_for(lambda: not any(running(w) for w in workers), timeout=10)
        again = start_k(ws)
        out, _ = again.communicate(timeout=300)  # starts at once: nothing holds the lock
        assert again.returncode == 0, out
        assert "waiting" not in out, out
        assert f"took over the workspace lock of pid {proc.pid}, which is no longer running" in out
    finally:
        with contextlib.suppress(ProcessLookupError):  # survivors keep the run's process group
            os.killpg(proc.pid, signal.SIGKILL)
    assert outputs(ws) == outputs(ref)
    assert leftovers(ws) == []


# where a run is killed: just after a line matching so appears, plus seconds (inside the
# stage: ingest's and derive's pools, fit, evaluate, the report's figures, publishing it)
KILL_POINTS = [(r"\[\d+/\d+\] ingest:\S+ started", 0.2), (r"\[\d+/\d+\] derive:\S+ started", 0.15),
               (r"\[\d+/\d+\] fit:\S+ started", 1.0), (r"\[\d+/\d+\] evaluate:\S+ started", 2.0),
               (r"\[\d+/\d+\] report started", 3.0), (r"\[\d+/\d+\] report done", 0.0)]


@needs_proc
@pytest.mark.slow
def test_kill_9_at_any_moment(tmp_path: Path, small_demo_corpus: Path, ref: Path) -> None:
    """Killed again and again, inside every stage; every next run takes over and goes on,
    and the last one's outputs are those of an undisturbed run."""
    ws = tmp_path / "ws"
    eight_recordings(ws, small_demo_corpus)
    for prefix, delay in KILL_POINTS:
        proc = start_k(ws, "--force", "ingest")
        assert proc.stdout is not None
        try:
            seen = ""
            while not re.match(prefix, seen):
                seen = proc.stdout.readline()
                assert seen, f"the run ended before {prefix!r}"
            time.sleep(delay)
            os.kill(proc.pid, signal.SIGKILL)
            proc.communicate(timeout=30)  # no worker outlives it holding the pipe
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
    final = start_k(ws)
    out, _ = final.communicate(timeout=300)
    assert final.returncode == 0, out
    assert outputs(ws) == outputs(ref)
    assert leftovers(ws) == []


# -- the Dask executor: a worker killed mid-task, the client killed with its workers ----------------

@needs_proc
@pytest.mark.slow
def test_scheduler_run_matches_embedded_and_survives_a_killed_worker(
        tmp_path: Path, small_demo_corpus: Path, ref: Path) -> None:
    """``--scheduler``: both workers run tasks; one is killed with SIGKILL in the middle of a
    dataset's figures (drawn, then rendered as tasks): the run finishes and its outputs are
    byte-identical to an undisturbed serial run's (and so to the embedded cluster's, the next test)."""
    from distributed import Client

    ws = tmp_path / "ws"
    eight_recordings(ws, small_demo_corpus)
    with cluster(tmp_path) as (address, _):
        killed: list[tuple[str, str]] = []  # (worker, instance)

        def kill_mid_figures() -> None:
            with Client(address, timeout="30s") as c:
                pids = c.run(os.getpid)
                t0 = time.monotonic()
                while time.monotonic() - t0 < 240:
                    for addr, keys in c.processing().items():
                        mine = [str(k) for k in keys if str(k).startswith("synpipe-figures:")]
                        if mine:
                            time.sleep(0.2)  # inside the stage (drawing its figures takes seconds)
                            os.kill(pids[addr], signal.SIGKILL)
                            killed.append((addr, mine[0][len("synpipe-"):].rsplit("-", 1)[0]))
                            return
                    time.sleep(0.05)

        killer = threading.Thread(target=kill_mid_figures, daemon=True)
        killer.start()
        proc = start_k(ws, "--scheduler", address)
        out, _ = proc.communicate(timeout=400)
        killer.join(timeout=10)
    assert proc.returncode == 0, out
    assert killed, "no figures instance ever ran on a worker"
    ran_on = where(ws)
    assert len(set(ran_on.values())) >= 2, ran_on  # both workers (and the restarted one) ran tasks
    worker, instance = killed[0]
    assert ran_on[instance] != worker  # the killed instance was run again elsewhere
    assert outputs(ws) == outputs(ref)
    # the killed task's temporary folder is the only leftover; the next run (a no-op: it starts
    # no executor, so the cluster being gone does not matter) removes it
    assert {p.parent.name for p in leftovers(ws)} <= {"tmp"}
    again = start_k(ws, "--scheduler", address)
    out, _ = again.communicate(timeout=120)
    assert again.returncode == 0 and " started at " not in out, out
    assert leftovers(ws) == []


@needs_proc
@pytest.mark.slow
def test_kill_9_of_the_client_takes_its_embedded_workers(
        tmp_path: Path, small_demo_corpus: Path, ref: Path) -> None:
    """kill -9 of ``synpipe run`` while its embedded cluster's workers compute: the workers end
    with it, the next run (on the embedded cluster too) starts at once and its outputs are those
    of an undisturbed serial run."""
    ws = tmp_path / "ws"
    eight_recordings(ws, small_demo_corpus)
    proc = start_k(ws, "--executor", "dask", "--jobs", "1")  # one worker: the suite shares 2 cores
    assert proc.stdout is not None
    try:
        seen = ""
        while not re.match(r"\[\d+/\d+\] evaluate:\S+ started", seen):
            seen = proc.stdout.readline()
            assert seen, "the run ended before evaluate"
        workers = children(proc.pid)
        assert len(workers) >= 1, workers
        os.kill(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=30)  # no worker outlives it holding the pipe
        wait_for(lambda: not any(running(w) for w in workers), timeout=15,
                 what="a worker outlived the killed run")
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    again = start_k(ws, "--executor", "dask", "--jobs", "1")
    out, _ = again.communicate(timeout=300)
    assert again.returncode == 0, out
    assert "waiting" not in out, out
    assert outputs(ws) == outputs(ref)
    assert leftovers(ws) == []
