"""Real processes: two runs at once on one workspace, and a run killed with SIGKILL."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from conftest import two_dataset_config

from synpipe.demo.corpus import DemoSize, write_demo_corpus

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def ws(tmp_path: Path) -> Path:
    write_demo_corpus(tmp_path / "data" / "raw" / "demo", DemoSize.SMALL, seed=0)
    return tmp_path


def start(ws: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "synpipe", "run", "--config",
                             str(two_dataset_config(ws)),
                             "-C", str(ws), *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)


def wait_for(cond, timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise TimeoutError
        time.sleep(0.05)


def holder(ws: Path) -> str:
    p = ws / "data/processed/.run.lock"
    return p.read_text() if p.exists() else ""


def committed(ws: Path) -> int:
    p = ws / "data/processed/locks/demo.lock.yaml"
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
    assert "running" not in out2  # the first did all the work; the second found it cached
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
    wait_for(lambda: committed(ws) >= 5, timeout=120)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done_before = committed(ws)
    again = start(ws)
    out, _ = again.communicate(timeout=180)
    assert again.returncode == 0, out
    assert out.count("skipped") >= min(done_before, 5)
    assert (ws / "reports/demo/index.html").is_file()
    final = start(ws)
    out, _ = final.communicate(timeout=180)
    assert final.returncode == 0 and "running" not in out
    assert not any((ws / "data/processed/tmp").iterdir())
