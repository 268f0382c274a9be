"""An 8-recording, PCA-only pipeline run as a real ``synpipe run`` subprocess (~10 s a run):
for the tests that kill runs, fill disks and compare outputs byte for byte."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import yaml

ARM_JOINTS = ["LSx_joint", "LSy_joint", "LSz_joint", "LEx_joint", "LEz_joint", "LWx_joint",
              "LWy_joint", "RSx_joint", "RSy_joint", "RSz_joint", "REx_joint", "REz_joint",
              "RWx_joint", "RWy_joint"]


def eight_recordings(root: Path, corpus: Path, raw: Path | None = None) -> Path:
    """A workspace with 8 bimanual recordings and a PCA-only config (quick: ~10 s a run).

    The recordings go to ``raw`` when given (outside the workspace), else into
    ``root/data/raw/bimanual``; the config is ``root/k.yaml``.
    """
    rel = raw is None
    raw = root / "data/raw/bimanual" if raw is None else raw
    raw.mkdir(parents=True)
    for xml in sorted((corpus / "bimanual").glob("*.xml"))[:8]:
        for f in (xml, xml.with_name(f"{xml.stem}_annot.txt")):
            if f.exists():
                (raw / f.name).write_bytes(f.read_bytes())
    cfg = {"name": "k", "jobs": 2, "datasets": {"bimanual": {
        "raw": "data/raw/bimanual" if rel else str(raw), "joints": ARM_JOINTS,
        "models": {"pca_pos": {"kind": "pca", "features": "posture", "n_synergies": 3}}}}}
    path = root / "k.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


def start_k(root: Path, *extra: str, config: Path | None = None) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "synpipe", "run", "--config",
                             str(config or root / "k.yaml"),
                             "-C", str(root), *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)


def children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            out.append(int(stat.parent.name))
    return out


def running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def outputs(root: Path) -> dict[str, bytes]:
    """Every published report file and every stage's output hashes (from the lock file)."""
    rep = root / "reports/k"
    files = {str(p.relative_to(rep)): p.read_bytes() for p in sorted(rep.rglob("*"))
             if p.is_file() and p.name != ".synpipe-report"}
    lock = yaml.safe_load((root / "data/processed/locks/k.lock.yaml").read_text())
    files.update({f"lock:{k}": repr(v["outputs"]).encode() for k, v in lock["stages"].items()})
    return files


def leftovers(root: Path) -> list[Path]:
    tmp = root / "data/processed/tmp"
    return ([*tmp.iterdir()] if tmp.exists() else []) + [
        p for p in root.rglob(".*") if p.name not in (".run.lock", ".synpipe-report")]


def where(root: Path) -> dict[str, str]:
    """Instance -> the worker that ran it in the last run (the lock file's timeline)."""
    lock = yaml.safe_load((root / "data/processed/locks/k.lock.yaml").read_text())
    return {k: v["ran"]["where"] for k, v in lock["stages"].items() if "ran" in v}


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
        _wait(sched_file.exists, 60, "the scheduler did not start")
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




def _wait(cond: Callable[[], bool], timeout: float, what: str) -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise TimeoutError(what)
        time.sleep(0.05)
