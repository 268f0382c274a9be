"""The lines a run prints while it works (synpipe.engine.progress): one per instance start and
end with [k/N] and the elapsed times, a heartbeat of a long instance when the output is not a
terminal, nothing under ``console.quiet``; on a toy pipeline in tmp_path (serial executor) and,
for the progress a Dask worker sends, an 8-recording ``synpipe run`` through a pipe."""

from __future__ import annotations

import importlib
import io
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from rich.console import Console

from synpipe.config import load_config
from synpipe.engine import codehash
from synpipe.engine.progress import ENV_HEARTBEAT, RunProgress, clock, heartbeat_interval
from synpipe.engine.runner import Pipeline, Workspace
from synpipe.engine.spec import StageSpec
from synpipe.errors import ConfigError

# stage a: a map of slow items and a loop of slow steps, both reporting their progress
STAGE_A = '''
import time

def slow(x):
    time.sleep(SLEEP)
    return x

def run(ctx):
    root, files = ctx.raw_files["raw"]
    results, _ = ctx.map(slow, list(range(N)), desc="chewing", light=True)
    with ctx.progress("steps", N) as step:
        for _ in range(N):
            time.sleep(SLEEP)
            step("loss 0.5")
    (ctx.out / "a.txt").write_text(str(sum(results)) + str(ctx.params["derive.window"]))
'''
STAGE_B = '''
def run(ctx):
    (ctx.out / "b.txt").write_text(ctx.inputs["a"].read_text() + str(ctx.params["split.seed"]))
'''
SPECS = [
    StageSpec("a", "progstages.a", "", ("dataset",), {"raw": "raw:{dataset}"},
              ("derive.window",), ("a.txt",)),
    StageSpec("b", "progstages.b", "", ("dataset",), {"a": "a:{dataset}/a.txt"},
              ("split.seed",), ("b.txt",)),
]


@pytest.fixture
def toy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    pkg = tmp_path / "code" / "progstages"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "b.py").write_text(STAGE_B)
    monkeypatch.syspath_prepend(str(tmp_path / "code"))
    monkeypatch.setenv("SYNPIPE_EXECUTOR", "serial")
    (tmp_path / "ws" / "raw").mkdir(parents=True)
    (tmp_path / "ws" / "raw" / "x.dat").write_bytes(b"12345")
    yield tmp_path
    for m in [m for m in sys.modules if m.startswith("progstages")]:
        del sys.modules[m]
    codehash.clear_caches()


def run_toy(tmp: Path, *, sleep: float = 0.0, n: int = 3, window: int = 21, seed: int = 0,
            terminal: bool = False, quiet: bool = False) -> str:
    """Run the toy pipeline; what it printed (a console that is not a terminal, like a pipe)."""
    (tmp / "code" / "progstages" / "a.py").write_text(
        STAGE_A.replace("SLEEP", repr(sleep)).replace("N", str(n)))
    for m in [m for m in sys.modules if m.startswith("progstages.")]:
        del sys.modules[m]
    codehash.clear_caches()
    importlib.invalidate_caches()
    cfg = load_config(data={"name": "toy", "datasets": {"d": {"raw": "raw"}},
                            "derive": {"window": window}, "split": {"seed": seed}}
                      ).resolve_paths(tmp / "ws")
    out = io.StringIO()
    console = Console(file=out, width=200, force_terminal=terminal, no_color=True)
    console.quiet = quiet
    Pipeline(cfg, Workspace(tmp / "ws", console=console), specs=SPECS).run()
    return re.sub(r"\x1b\[[0-9;]*m", "", out.getvalue())  # a terminal's styles


def event_lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.startswith("[")]


def test_start_and_end_lines_count_what_runs(toy: Path) -> None:
    out = run_toy(toy)
    lines = event_lines(out)
    assert [re.sub(r" (in|at) [\d.:]+( s)?", "", ln) for ln in lines] == [
        "[1/2] a:d started (never run)", "[1/2] a:d done", "[2/2] b:d started (never run)",
        "[2/2] b:d done"], out
    assert re.fullmatch(r"\[1/2\] a:d started at 0:00 \(never run\)", lines[0])
    assert re.fullmatch(r"\[1/2\] a:d done in \d+\.\d s at 0:\d\d", lines[1])
    # cached: no instance to run, no [k/N] line; b's param changed: N is 1
    assert event_lines(run_toy(toy)) == []
    lines = event_lines(run_toy(toy, seed=1))
    assert [ln.split(" at ")[0].split(" in ")[0] for ln in lines] == ["[1/1] b:d started", "[1/1] b:d done"]
    assert re.fullmatch(r"\[1/1\] b:d done in \d+\.\d s at 0:\d\d", lines[1])


def test_an_instance_that_turns_out_cached_leaves_the_count(toy: Path) -> None:
    """a re-runs (its raw input changed) but writes the same a.txt: b is served from the cache
    (N, counted before the run as 2, is 1 from then on)."""
    run_toy(toy)
    (toy / "ws" / "raw" / "x.dat").write_bytes(b"123456")
    out = run_toy(toy)
    lines = event_lines(out)
    assert [ln.split(" at ")[0].split(" in ")[0] for ln in lines] == ["[1/2] a:d started", "[1/2] a:d done"]
    assert "skipped b:d" in out


def test_heartbeat_off_a_terminal_shows_the_stage_progress(toy: Path,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(ENV_HEARTBEAT, "0.1")
    out = run_toy(toy, sleep=0.25, n=4)
    lines = out.splitlines()
    beats = [ln for ln in lines if ln.startswith("  still running: a:d, ")]
    start = lines.index(next(ln for ln in lines if ln.startswith("[1/2] a:d started")))
    end = lines.index(next(ln for ln in lines if ln.startswith("[1/2] a:d done")))
    assert beats and all(start < lines.index(b) < end for b in beats), out
    # what the stage said: its map's items done, then its loop's steps with their info
    assert any(re.search(r"\(chewing [0-3]/4\)$", b) for b in beats), out
    assert any(re.search(r"\(steps [0-3]/4: loss 0\.5\)$", b) for b in beats), out
    # at most one interval apart (plus a generous scheduling margin on a busy machine): 2 s of
    # work at 0.1 s -> many beats, each with the seconds since the start
    secs = [int(re.search(r", (\d+) s", b).group(1)) for b in beats]
    assert len(beats) >= 5 and secs == sorted(secs), out
    assert not [ln for ln in lines if "still running: b:d" in ln]  # b is quick


def test_no_heartbeat_in_a_terminal_and_nothing_when_quiet(toy: Path,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(ENV_HEARTBEAT, "0.05")
    out = run_toy(toy, sleep=0.1, n=3, terminal=True)
    assert "still running" not in out
    assert "a:d started" in out and "b:d done in" in out  # the start and end lines all the same
    assert run_toy(toy, sleep=0.1, n=3, window=5, quiet=True) == ""


@pytest.mark.parametrize("raw", ["x", "-1", "inf", "nan"])
def test_heartbeat_interval_from_the_environment(monkeypatch: pytest.MonkeyPatch, raw: str) -> None:
    monkeypatch.setenv(ENV_HEARTBEAT, raw)
    with pytest.raises(ConfigError, match=rf"^{ENV_HEARTBEAT}: expected a number of seconds >= 0, "
                                          rf"got '{re.escape(raw)}'$"):
        heartbeat_interval()
    monkeypatch.setenv(ENV_HEARTBEAT, "2.5")
    assert heartbeat_interval() == 2.5
    monkeypatch.delenv(ENV_HEARTBEAT)
    assert heartbeat_interval() == 15.0


def test_run_progress_counts_and_clock() -> None:
    out = io.StringIO()
    p = RunProgress(Console(file=out, width=200, no_color=True), ["x", "y", "z"], heartbeat_s=0)
    p.started("x")
    p.not_run("z")  # cached after all
    p.started("w", "forced")  # not planned: N grows
    p.done("w", 1.25, " on here")
    p.failed("x")
    p.queued("y", "never run")  # handed to the executor: no line until a worker starts it
    p.queued("v", "forced")
    p.update("y", "")  # its first report: it started
    p.update("y", "reading 1/2")
    p.done("v", 0.5)  # its result came before its start event: the start line first
    p.update("v", "late")  # ... which is then a no-op
    p.close()
    assert [ln.split(" at ")[0] for ln in out.getvalue().splitlines()] == [
        "[1/3] x started", "[2/3] w started", "[1/3] w done in 1.2 s", "[2/3] x failed",
        "[3/3] y started", "[4/4] v started", "[3/4] v done in 0.5 s"]
    lines = out.getvalue().splitlines()
    assert lines[2].endswith(" on here") and lines[4].endswith(" (never run)") and \
        lines[5].endswith(" (forced)")
    assert [clock(s) for s in (0, 59.9, 61, 3600 + 62)] == ["0:00", "0:59", "1:01", "1:01:02"]


def test_dask_workers_send_their_progress_through_a_pipe(tmp_path: Path, small_demo_corpus: Path) -> None:
    """A real ``synpipe run`` on the embedded cluster with stdout a pipe: every instance has its
    start and end line, in order, and the map of a running instance reaches the heartbeat."""
    sys.path.insert(0, str(Path(__file__).parent))
    from small_runs import eight_recordings

    cfg = eight_recordings(tmp_path, small_demo_corpus)
    env = {**os.environ, "SYNPIPE_EXECUTOR": "dask", ENV_HEARTBEAT: "0.05"}
    proc = subprocess.run([sys.executable, "-m", "synpipe", "run", "--config", str(cfg), "-C", str(tmp_path)],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, timeout=600)
    out = proc.stdout
    assert proc.returncode == 0, out
    lines = event_lines(out)
    started = [ln.split()[1] for ln in lines if " started at " in ln]
    done = [ln.split()[1] for ln in lines if " done in " in ln]
    assert sorted(started) == sorted(done) and len(started) >= 6, out
    n = len(started)
    assert [int(re.match(r"\[(\d+)/", ln).group(1)) for ln in lines if " started at " in ln] == \
        list(range(1, n + 1))
    assert all(f"/{n}]" in ln for ln in lines), out
    for inst in started:  # each ends after it starts
        assert out.index(f"] {inst} started") < out.index(f"] {inst} done in"), inst
    # what a worker's map reported (throttled to one message a second per instance)
    assert re.search(r"still running: \S+, \d+ s \([a-z ]+ \d+/\d+\)", out), out
