"""The workspace lock and the lifetime of pool workers, with real processes and SIGKILL.

Seen on main: ``kill -9`` of ``synpipe run`` while its pool workers existed left a forked
worker alive (PPID 1) holding the inherited ``.run.lock`` (an ``flock``, which belongs to
the open file description that fork shares) and the dead parent's output pipes; every
later run waited forever.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from rich.console import Console

from synpipe.engine.runner import Workspace
from synpipe.errors import LockError

needs_fork = pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork (POSIX)")


def alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie, dead but not yet reaped by its new parent, is dead)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False
    except OSError:  # no /proc: ask the kernel
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        return True


def wait_until(cond, timeout: float, what: str) -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.02)


def spawn(script: str, *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(script), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def read_pids(proc: subprocess.Popen[str], n: int) -> list[int]:
    assert proc.stdout is not None
    pids = []
    while len(pids) < n:
        line = proc.stdout.readline()
        assert line, proc.stderr.read() if proc.stderr else "no output"
        pids.append(int(line))
    return pids


def quiet_workspace(root: Path) -> tuple[Workspace, list[str]]:
    lines: list[str] = []

    class Capture:
        def write(self, s: str) -> int:
            lines.append(s)
            return len(s)

        def flush(self) -> None:
            pass

    return Workspace(root, console=Console(file=Capture(), width=200)), lines  # type: ignore[arg-type]


HOLD_AND_FORK = """
import os, sys, time
from pathlib import Path
from rich.console import Console
from synpipe.engine.runner import Workspace
ws = Workspace(Path(sys.argv[1]), console=Console(file=open(os.devnull, "w")))
with ws.exclusive():
    child = os.fork()  # a fork without exec, as a process pool makes
    if child == 0:
        time.sleep(120)
        os._exit(0)
    print(os.getpid(), flush=True)
    print(child, flush=True)
    time.sleep(120)
"""


@needs_fork
def test_a_forked_child_does_not_keep_the_lock_of_a_killed_parent(tmp_path: Path) -> None:
    proc = spawn(HOLD_AND_FORK, str(tmp_path))
    parent, child = read_pids(proc, 2)
    try:
        ws, lines = quiet_workspace(tmp_path)
        with pytest.raises(LockError, match=f"in use by synpipe .*pid {parent}"):
            with ws.exclusive(wait=False):
                pass
        os.kill(parent, signal.SIGKILL)
        proc.wait(timeout=10)
        assert alive(child)  # a plain fork outlives its parent: the lock must not go with it
        with ws.exclusive(wait=False):
            text = "".join(lines)
            assert f"took over the workspace lock of pid {parent}, which is no longer running" \
                in text, text
    finally:
        for pid in (parent, child):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        proc.wait(timeout=10)


def test_a_clean_release_leaves_no_holder(tmp_path: Path) -> None:
    ws, lines = quiet_workspace(tmp_path)
    with ws.exclusive():
        assert f"pid {os.getpid()}" in (ws.processed / ".run.lock").read_text()
    assert (ws.processed / ".run.lock").read_text() == ""
    with ws.exclusive(wait=False):
        pass
    assert "took over" not in "".join(lines)


def test_a_dead_holder_recorded_in_the_file_is_taken_over(tmp_path: Path) -> None:
    # a run killed with SIGKILL leaves its line in the lock file; the kernel dropped its lock
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    dead = int(proc.stdout)
    ws, lines = quiet_workspace(tmp_path)
    ws.processed.mkdir(parents=True)
    (ws.processed / ".run.lock").write_text(f"pid {dead} on {os.uname().nodename}, since 12:00:00")
    with ws.exclusive(wait=False):
        pass
    assert f"took over the workspace lock of pid {dead}, which is no longer running" \
        in "".join(lines)


def test_a_second_lock_in_the_same_process_is_refused(tmp_path: Path) -> None:
    # POSIX record locks are per process: without a guard a second open + close of the lock
    # file in the holding process would succeed and then release the first holder's lock
    ws, _ = quiet_workspace(tmp_path)
    other, _ = quiet_workspace(tmp_path)

    def hung(*_: object) -> None:
        raise AssertionError("a second lock in the holding process waited for itself")

    old = signal.signal(signal.SIGALRM, hung)
    signal.alarm(20)
    try:
        with ws.exclusive():
            for wait in (False, True):
                with pytest.raises(LockError, match="in use by synpipe"):
                    with other.exclusive(wait=wait):
                        pass
            probe = spawn(PROBE, str(tmp_path))  # and another process still finds it held
            out, err = probe.communicate(timeout=15)
            assert out.strip() == "held", err
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


PROBE = """
import sys
from pathlib import Path
from synpipe.engine.runner import Workspace
from synpipe.errors import LockError
try:
    with Workspace(Path(sys.argv[1])).exclusive(wait=False):
        print("free")
except LockError:
    print("held")
"""


POOL = """
import os, sys, time
from pathlib import Path
from rich.console import Console
from synpipe.engine import context
if sys.argv[2] == "fallback":  # as on a system without prctl(PR_SET_PDEATHSIG)
    context._set_pdeathsig = lambda sig: False
out = Path(sys.argv[1])

def slow(i):
    if i == 0:  # map runs the first item in this process, before it forks the pool
        return i
    (out / f"{os.getpid()}.pid").touch()
    time.sleep(60)
    return i

ctx = context.StageContext(instance="t", vars={}, inputs={}, raw_files={}, params={},
                           cosmetic={}, out=out, jobs=2, console=Console(file=open(os.devnull, "w")))
print(os.getpid(), flush=True)
ctx.map(slow, list(range(8)))
"""


@needs_fork
@pytest.mark.parametrize("mode", ["prctl", "fallback"])
def test_pool_workers_die_with_their_parent(tmp_path: Path, mode: str) -> None:
    if mode == "prctl" and not sys.platform.startswith("linux"):
        pytest.skip("PR_SET_PDEATHSIG is Linux only")
    proc = spawn(POOL, str(tmp_path), mode)
    (parent,) = read_pids(proc, 1)
    wait_until(lambda: len(list(tmp_path.glob("*.pid"))) == 2, 60, "two busy workers")
    workers = [int(p.stem) for p in tmp_path.glob("*.pid")]
    try:
        os.kill(parent, signal.SIGKILL)
        # a worker that outlives its parent keeps the parent's stdout open: this would hang
        _, err = proc.communicate(timeout=20)
        wait_until(lambda: not any(alive(w) for w in workers), 10, "the workers to exit")
        assert "Traceback" not in err, err
    finally:
        for pid in workers:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


FIRST_HERE = """
import os, sys
from pathlib import Path
from rich.console import Console
from synpipe.engine import context

def where(i):
    before = "wave" in sys.modules  # imported by an earlier item in this process (or its parent)
    import wave  # noqa: F401 - the first call imports it
    return i, os.getpid(), before

ctx = context.StageContext(instance="t", vars={}, inputs={}, raw_files={}, params={},
                           cosmetic={}, out=Path(sys.argv[1]), jobs=2,
                           console=Console(file=open(os.devnull, "w")))
assert "wave" not in sys.modules
results, failures = ctx.map(where, list(range(8)))
print(os.getpid(), *[f"{i}:{pid}:{int(seen)}" for i, pid, seen in results], flush=True)
"""


@needs_fork
def test_a_pooled_map_runs_its_first_item_here_before_forking(tmp_path: Path) -> None:
    """What an item imports on first use is imported once, in the parent, and inherited by the
    forked workers; the other items run in the workers; results keep their order."""
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(FIRST_HERE), str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    parent, *items = out.stdout.split()
    rows = [tuple(int(x) for x in it.split(":")) for it in items]
    assert [r[0] for r in rows] == list(range(8))
    assert rows[0][1] == int(parent) and rows[0][2] == 0  # the parent imported it, for the first item
    assert all(r[1] != int(parent) for r in rows[1:])
    assert all(r[2] == 1 for r in rows[1:])  # every worker had it already, forked from the parent
