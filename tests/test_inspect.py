"""synpipe inspect: what a file holds, without running the pipeline."""

from __future__ import annotations

from pathlib import Path

import pytest
from conftest import SHARED_REAL, needs_real
from typer.testing import CliRunner

from synpipe.cli import app


@pytest.fixture
def demo(small_demo_corpus: Path) -> Path:
    return small_demo_corpus


def inspect(*paths: Path):
    return CliRunner().invoke(app, ["inspect", *map(str, paths)])


def test_inspect_demo_files(demo: Path) -> None:
    xml = sorted((demo / "bimanual").glob("*.xml"))[0]
    csv = sorted((demo / "grasps").glob("*.glove.csv"))[0]
    r = inspect(xml, csv)
    assert r.exit_code == 0, r.output
    assert "mmm" in r.output and "14 channels" in r.output and "100 Hz" in r.output
    assert "gap(s)" in r.output  # the demo drops frames on purpose
    assert "glove_csv" in r.output and "22 channels" in r.output and "values in counts" in r.output


def test_inspect_bad_file_is_one_line(demo: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.xml"
    xml = sorted((demo / "bimanual").glob("*.xml"))[0]
    bad.write_bytes(xml.read_bytes()[:3000])
    r = inspect(bad)
    assert r.exit_code == 1
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("error: ") and "bad.xml" in r.stderr
    r = inspect(tmp_path / "missing.xml")
    assert r.exit_code == 1 and "expected a readable file" in r.stderr


@needs_real
def test_inspect_real_mmm_and_model() -> None:
    r = inspect(SHARED_REAL / "mmm" / "language2pose_00001_mmm.xml",
                SHARED_REAL / "mmm" / "language2pose_skeleton_mmm_model.xml")
    assert r.exit_code == 0, r.output
    assert "44 channels" in r.output and "378 frames" in r.output and "3.770 s" in r.output
    assert "MMM reference model, 95 revolute joints" in r.output
