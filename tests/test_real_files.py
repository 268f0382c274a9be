"""The pipeline's ingest on the real MMM recording in ../shared/data/real/mmm."""

from __future__ import annotations

from pathlib import Path

from conftest import SHARED_REAL, needs_real
from typer.testing import CliRunner

from synpipe.cli import app
from synpipe.io.store import read_recordings


@needs_real
def test_ingest_real_mmm_folder(tmp_path: Path) -> None:
    r = CliRunner().invoke(app, ["ingest", "--raw", str(SHARED_REAL / "mmm"), "--name", "kit",
                                 "-C", str(tmp_path)])
    assert r.exit_code == 0, r.output
    # the reference model (root <Robot>) is not a motion: ignored, not an error
    assert "1 recording(s) from 1 file(s); other files: 1 model" in r.output
    (store,) = tmp_path.glob("data/processed/objects/*/*/recordings.h5")
    (rec,) = read_recordings(store)
    assert rec.n_joints == 44 and rec.n_frames == 378
    assert rec.meta["source_format"] == "mmm" and rec.meta["rate_hz"] == 100.0
    # one recording cannot be split: a clear error, no traceback
    r = CliRunner().invoke(app, ["run", "--raw", str(SHARED_REAL / "mmm"), "--name", "kit",
                                 "-C", str(tmp_path)])
    assert r.exit_code == 1
    assert "expected at least 2 recordings to split" in r.stderr
