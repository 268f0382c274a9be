"""Bad input through the CLI: one error line, non-zero exit, nothing cached; --on-error skip."""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import typer
import yaml
from conftest import two_dataset_config
from typer.testing import CliRunner

from synpipe.cli import app, user_errors
from synpipe.io.mmm import MMM_ARM_JOINTS, write_mmm
from synpipe.recording import Recording

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def ws(demo_ws: Path) -> Path:
    return demo_ws


def invoke(ws: Path, *args: str):
    return CliRunner().invoke(app, [*args, "-C", str(ws)])


def run_demo(ws: Path, *extra: str):
    return invoke(ws, "run", "--config", str(two_dataset_config(ws)), *extra)


def error_lines(result) -> list[str]:
    return [ln for ln in result.stderr.splitlines() if ln.startswith("error:")]


def one_xml(ws: Path) -> Path:
    return sorted((ws / "data/raw/demo/bimanual").glob("*.xml"))[0]


def assert_nothing_cached_for(ws: Path, stage: str) -> None:
    lock = ws / "data/processed/locks/demo.lock.yaml"
    if lock.exists():
        stages = yaml.safe_load(lock.read_text())["stages"]
        assert not any(k.startswith(stage) and k.endswith("bimanual") for k in stages)


def test_truncated_xml(ws: Path) -> None:
    f = one_xml(ws)
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    r = run_demo(ws)
    assert r.exit_code == 1
    (line,) = error_lines(r)
    assert f.name in line and "line" in line and "expected" in line
    assert "Traceback" not in r.output
    assert_nothing_cached_for(ws, "ingest")


def test_wrong_value_count(ws: Path) -> None:
    f = one_xml(ws)
    text = f.read_text()
    i = text.index("<JointPosition>", text.index("<MotionFrame>") + 1000)
    j = text.index(" ", i)
    f.write_text(text[:j] + text[text.index(" ", j + 1):])
    r = run_demo(ws)
    assert r.exit_code == 1
    (line,) = error_lines(r)
    assert f.name in line and "frame" in line and "expected 14 values" in line and "got 13" in line


def _replace_first_value(f: Path, value: str) -> None:
    text = f.read_text()
    i = text.index("<JointPosition>") + len("<JointPosition>")
    j = text.index(" ", i)
    f.write_text(text[:i] + value + text[j:])


@pytest.mark.parametrize(("value", "expected"), [("95.0", "degrees"), ("nan", "finite")])
def test_degrees_and_nan(ws: Path, value: str, expected: str) -> None:
    f = one_xml(ws)
    _replace_first_value(f, value)
    r = run_demo(ws)
    assert r.exit_code == 1
    (line,) = error_lines(r)
    assert f.name in line and "frame 0" in line and expected in line, line


def test_unknown_joint_in_config(ws: Path, tmp_path: Path) -> None:
    cfg = yaml.safe_load((REPO / "configs/demo.yaml").read_text())
    cfg["datasets"]["bimanual"]["joints"][0] = "LSq_joint"
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(cfg))
    r = invoke(ws, "run", "--config", str(p))
    assert r.exit_code == 1
    (line,) = error_lines(r)
    assert "expected joint LSq_joint" in line


def test_too_short_recording_fails_then_skip_quarantines(ws: Path) -> None:
    f = one_xml(ws)
    t = np.arange(10) / 100.0
    q = np.tile(np.linspace(0.1, 0.2, 14), (10, 1))
    write_mmm(f, Recording("short", MMM_ARM_JOINTS, t, q, meta={"subject": "b01"}),
              task="pour", obj="cup", repetition=1)
    annot = f.with_name(f"{f.stem}_annot.txt")  # its segment annotation no longer fits: one clear line
    r = run_demo(ws)
    assert r.exit_code == 1
    (line,) = error_lines(r)
    assert f"{annot}:line 2: expected frames within the 10 frames of {f.name}, got 1.." in line
    annot.unlink()  # without it, the recording itself is too short
    r = run_demo(ws)
    assert r.exit_code == 1
    (line,) = error_lines(r)
    assert f.name in line and "expected at least 21 frames" in line and "got 10" in line
    assert_nothing_cached_for(ws, "derive")
    r = run_demo(ws, "--on-error", "skip")
    assert r.exit_code == 0, r.output
    html = (ws / "reports/demo/index.html").read_text()
    assert f.name in html and "expected at least 21 frames" in html


def test_bad_config_one_line_per_field(ws: Path, tmp_path: Path) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text("name: demo\njobs: 0\nderive: {window: 20}\ndatasets:\n  a: {raw: x, colour: red}\n")
    r = invoke(ws, "run", "--config", str(p))
    assert r.exit_code == 1
    lines = error_lines(r)
    assert len(lines) == 3, lines
    assert any("jobs" in ln and "expected a number of at least 1, got 0" in ln for ln in lines)
    assert any("derive" in ln and "window: expected an odd number" in ln for ln in lines)
    assert any("datasets.a.colour" in ln for ln in lines)


def test_yaml_syntax_error(ws: Path, tmp_path: Path) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text("name: demo\ndatasets: [\n")
    r = invoke(ws, "run", "--config", str(p))
    assert r.exit_code == 1
    (line,) = error_lines(r)
    assert "bad.yaml:line" in line and "expected valid YAML" in line


def test_missing_raw_folder(ws: Path) -> None:
    r = invoke(ws, "run", "--raw", "no/such/folder", "--name", "x")
    assert r.exit_code == 1
    (line,) = error_lines(r)
    assert "expected a folder of recordings, got nothing there" in line
    r = invoke(ws, "run", "--raw", "data/raw/demo")
    assert r.exit_code == 1 and "expected --name" in error_lines(r)[0]


def test_raw_folder_runs_default_pipeline(ws: Path) -> None:
    r = invoke(ws, "run", "--raw", str(ws / "data/raw/demo"), "--name", "mine")
    assert r.exit_code == 0, r.output
    assert (ws / "reports/mine/index.html").is_file()
    # one dataset per sub-folder, two default models each; the bag folder's lone
    # calibration file is taken as its calibration
    folders = {p.name for p in (ws / "data/raw/demo").iterdir() if p.is_dir()}
    assert {p.name for p in (ws / "reports/mine/models").iterdir()} == {
        f"{d}.{m}.{ext}" for d in folders for m in ("pca_pos", "pca_posvel") for ext in ("json", "mat")}


def test_user_files_are_not_modified(ws: Path) -> None:
    raw = ws / "data/raw/demo"
    before = {p: p.read_bytes() for p in raw.rglob("*") if p.is_file()}
    assert run_demo(ws).exit_code == 0
    after = {p: p.read_bytes() for p in raw.rglob("*") if p.is_file()}
    assert before == after


def test_unknown_force_target(ws: Path) -> None:
    r = run_demo(ws, "--force", "fitt")
    assert r.exit_code == 1
    assert "expected a stage" in error_lines(r)[0]


def test_recording_ids_keep_dotted_names_apart_and_refuse_duplicates(ws: Path) -> None:
    f = one_xml(ws)
    shutil.copy(f, f.with_name("take.1.xml"))
    shutil.copy(f, f.with_name("take.2.xml"))
    r = invoke(ws, "ingest", "--config", str(REPO / "configs" / "demo.yaml"))
    assert r.exit_code == 0, r.output
    shutil.copy(f, f.with_name("take.1.XML"))
    r = invoke(ws, "ingest", "--config", str(REPO / "configs" / "demo.yaml"))
    assert r.exit_code == 1
    (line,) = error_lines(r)
    assert "expected a recording id of its own, got 'take.1'" in line


def test_without_leaves_out_a_dataset_and_its_retargets(ws: Path) -> None:
    r = invoke(ws, "status", "--config", str(REPO / "configs" / "demo.yaml"), "--without", "kinect")
    assert r.exit_code == 0, r.output
    assert "ingest:kinect" not in r.output and "retarget:kinect_ub" not in r.output
    assert "ingest:grasps" in r.output and "retarget:grasps_svh" in r.output
    r = invoke(ws, "status", "--config", str(REPO / "configs" / "demo.yaml"), "--without", "kinnect")
    assert r.exit_code == 1
    (line,) = error_lines(r)
    assert line.startswith("error: --without: expected datasets among") and "['kinnect']" in line


def test_config_not_utf8_is_one_line(ws: Path, tmp_path: Path) -> None:
    p = tmp_path / "latin1.yaml"
    p.write_bytes((REPO / "configs/demo.yaml").read_bytes().replace(b"name: demo", b"name: d\xe9mo"))
    r = invoke(ws, "run", "--config", str(p))
    assert r.exit_code == 1
    assert isinstance(r.exception, SystemExit), r.exception  # not a traceback
    (line,) = error_lines(r)
    assert line.startswith(f"error: {p}: expected UTF-8 text, got byte 0xe9 at line ")


def test_config_duplicate_key_is_one_line(ws: Path, tmp_path: Path) -> None:
    p = tmp_path / "dup.yaml"
    p.write_text((REPO / "configs/demo.yaml").read_text() + "jobs: 1\n")
    r = invoke(ws, "status", "--config", str(p))
    assert r.exit_code == 1
    (line,) = error_lines(r)
    assert "dup.yaml:line " in line and "expected each key once, got jobs again (first at line" in line


@pytest.mark.parametrize("source", ["config", "raw"])
def test_jobs_zero_refused_from_the_command_line(ws: Path, source: str) -> None:
    args = (["--config", str(two_dataset_config(ws))] if source == "config"
            else ["--raw", str(ws / "data/raw/demo"), "--name", "x"])
    r = invoke(ws, "run", *args, "--jobs", "0")
    assert r.exit_code == 2  # a usage error, like every bad option value
    text = " ".join(r.output.replace("│", " ").split())
    assert "Invalid value for '--jobs'" in text and "greater than or equal to 1" in text, text


@pytest.mark.parametrize(("exc", "line"), [
    (OSError(errno.ENOSPC, "Can't synchronously write data (file write failed: ...)", "/ws/x.h5"),
     "error: /ws/x.h5: no space left on device"),
    (PermissionError(errno.EACCES, "Permission denied", "/ws/data"), "error: /ws/data: permission denied"),
    (OSError(errno.EROFS, "Read-only file system", "/ws/data"), "error: /ws/data: read-only file system"),
    (OSError(errno.EDQUOT, "Disk quota exceeded", "/ws/data/processed/hashmemo.json"),
     "error: /ws/data/processed/hashmemo.json: disk quota exceeded"),
])
def test_storage_errors_are_one_line(capsys: pytest.CaptureFixture[str], exc: OSError, line: str) -> None:
    with pytest.raises(typer.Exit) as ex:
        with user_errors():
            raise exc
    assert ex.value.exit_code == 1
    assert capsys.readouterr().err.strip() == line


def test_storage_error_under_a_library_error_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(typer.Exit):
        with user_errors():
            try:
                raise OSError(errno.ENOSPC, "No space left on device", "/ws/f.parquet")
            except OSError as cause:
                raise RuntimeError("writing failed") from cause
    assert capsys.readouterr().err.strip() == "error: /ws/f.parquet: no space left on device"


def test_other_os_errors_keep_their_traceback() -> None:
    with pytest.raises(FileNotFoundError):  # a bug in synpipe, not the user's storage
        with user_errors():
            raise FileNotFoundError(errno.ENOENT, "No such file or directory", "/x")


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0,
                    reason="root writes into any folder: an unwritable workspace needs a normal user "
                           "(tests/engine/test_disk_full.py checks a read-only one as root)")
def test_unwritable_workspace_is_one_line(ws: Path, tmp_path: Path) -> None:
    cfg = two_dataset_config(tmp_path)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        r = CliRunner().invoke(app, ["run", "--config", str(cfg), "-C", str(ro)])
    finally:
        ro.chmod(0o755)
    assert r.exit_code == 1, r.output
    (line,) = error_lines(r)
    assert line == f"error: {ro / 'data'}: permission denied"


@pytest.mark.parametrize(("option", "expected"), [
    (["--executor", "threads"], "error: --executor: expected one of dask, serial, got 'threads'"),
    (["--scheduler", "head-node:8786"],
     "error: --scheduler: expected an address such as tcp://HOST:8786, got 'head-node:8786'"),
])
def test_bad_executor_options_are_one_line(tmp_path: Path, option: list[str], expected: str) -> None:
    r = CliRunner().invoke(app, ["run", "--config", str(REPO / "configs/demo.yaml"), "-C", str(tmp_path),
                                 *option])
    assert r.exit_code == 1, r.output
    assert error_lines(r) == [expected]
    assert not (tmp_path / "data").exists()  # refused before anything was read or written
