"""Every real recording in ../shared/data/real goes through the pipeline's ingest (and the
calibration files through calibrate), with the known answer of Brian_indiv.mat."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.io
import yaml
from conftest import SHARED_REAL, needs_real
from typer.testing import CliRunner

from synpipe.cli import app
from synpipe.io.store import read_recordings

pytestmark = needs_real


def ingest(ws: Path, folder: Path, name: str, *extra: str):
    return CliRunner().invoke(app, ["ingest", "--raw", str(folder), "--name", name,
                                    "-C", str(ws), "--on-error", "skip", *extra])


def entry(ws: Path, name: str, stage: str) -> Path:
    return entries(ws, name, stage)[0][1]


def entries(ws: Path, name: str, stage: str) -> list[tuple[str, Path]]:
    """(instance id, cache entry) of every instance of ``stage`` in the lock file, in order."""
    lock = yaml.safe_load((ws / f"data/processed/locks/{name}.lock.yaml").read_text())
    return [(k, ws / "data/processed/objects" / v["key"][:2] / v["key"])
            for k, v in lock["stages"].items() if k.startswith(stage + ":")]


@pytest.mark.parametrize(("folder", "datasets", "dropped"), [
    ("mmm", {"mmm": 1}, {}),
    ("kinect/labanotationsuite", {"labanotationsuite": 4}, {}),
    ("mvnx", {"mvnx": 1}, {}),
    # one dataset per format: the two ROS 2 test bags hold no JointState topic, so theirs is
    # dropped with that reason (--on-error skip) and the ROS 1 bag's goes on
    ("rosbag", {"rosbag_rosbag1": 1}, {"rosbag_rosbag2": "expected a sensor_msgs/msg/JointState topic"}),
    # Brian_indiv.mat is raw counts beside calibrated logs: a dataset of its own
    ("cyberglove/ltaquet", {"ltaquet_ltaquet_txt": 6, "ltaquet_ltaquet_raw_mat": 1}, {}),
])
def test_ingest_every_real_recording(tmp_path: Path, folder: str, datasets: dict[str, int],
                                     dropped: dict[str, str]) -> None:
    r = ingest(tmp_path, SHARED_REAL / folder, "real")
    assert r.exit_code == 0, r.output
    found = dict(entries(tmp_path, "real", "ingest"))
    assert set(found) == {f"ingest:{d}" for d in datasets}
    for d, n in datasets.items():
        e = found[f"ingest:{d}"]
        assert len(read_recordings(e / "recordings.h5")) == n
        rows = [q for q in json.loads((e / "quarantine.json").read_text()) if q.get("kind") != "ignored"]
        assert rows == [], rows  # every file is read or is documentation
    for d, msg in dropped.items():
        assert f"dropped ingest:{d}" in r.output and msg in r.output
    assert "Traceback" not in r.output


def test_brian_raw_counts_through_calibrate_reproduce_stored_angles(tmp_path: Path) -> None:
    raw = tmp_path / "brian"
    raw.mkdir()
    (raw / "Brian_indiv.mat").symlink_to(SHARED_REAL / "cyberglove/ltaquet/Brian_indiv.mat")
    cfg = {"name": "brian", "datasets": {"brian": {
        "raw": str(raw), "calibration": str(SHARED_REAL / "cyberglove/ltaquet/Brian_C_right_cal.mat"),
    }}}
    (tmp_path / "brian.yaml").write_text(yaml.safe_dump(cfg))
    r = CliRunner().invoke(app, ["calibrate", "--config", str(tmp_path / "brian.yaml"),
                                 "-C", str(tmp_path)])
    assert r.exit_code == 0, r.output
    (rec,) = read_recordings(entry(tmp_path, "brian", "calibrate") / "recordings.h5")
    stored = scipy.io.loadmat(SHARED_REAL / "cyberglove/ltaquet/Brian_indiv.mat")["angles"]
    assert rec.units.value == "rad" and rec.values.shape == stored.shape
    assert np.max(np.abs(rec.values - stored)) == 0.0


@pytest.mark.parametrize("cal", [
    "cyberglove/asr_cyberglove_lib/GloveCalibrationRight.cal",
    "cyberglove/asr_cyberglove_lib/GloveCalibrationLeft.cal",
])
def test_real_two_point_calibrations_calibrate_demo_counts(tmp_path: Path, cal: str) -> None:
    from synpipe.demo.corpus import DemoSize, write_demo_corpus

    write_demo_corpus(tmp_path / "demo", DemoSize.SMALL, seed=0)
    raw = tmp_path / "demo" / "grasps"
    for f in raw.glob("*.glove.csv"):
        f.write_text("\n".join(f"# calibration: {SHARED_REAL / cal}" if ln.startswith(
            "# calibration:") else ln for ln in f.read_text().splitlines()) + "\n")
    cfg = {"name": "asr", "datasets": {"g": {"raw": str(raw)}}}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    r = CliRunner().invoke(app, ["calibrate", "--config", str(tmp_path / "c.yaml"),
                                 "-C", str(tmp_path)])
    assert r.exit_code == 0, r.output
    recs = read_recordings(entry(tmp_path, "asr", "calibrate") / "recordings.h5")
    assert len(recs) == 32 and all(rec.units.value == "rad" for rec in recs)
    assert all(np.isfinite(rec.values).all() for rec in recs)


@pytest.mark.parametrize("cal", [
    "cyberglove/shadow_sr_cyberglove_config/cyberglove.cal",
    "cyberglove/shadow_sr_cyberglove_config/right_cyberglove.yaml",
])
def test_real_shadow_calibrations_used_as_dataset_calibration(tmp_path: Path, cal: str) -> None:
    from synpipe.joints import CYBERGLOVE_SENSORS

    raw = tmp_path / "raw"
    raw.mkdir()
    rng = np.random.default_rng(0)
    values = rng.uniform(0.2, 0.8, size=(40, 22))  # Shadow raw values are normalised to 0..1
    lines = ["time_s\t" + "\t".join(CYBERGLOVE_SENSORS)]
    lines += [f"{i / 100:.2f}\t" + "\t".join(f"{v:.4f}" for v in row) for i, row in enumerate(values)]
    (raw / "session.tsv").write_text("\n".join(lines) + "\n")
    cfg = {"name": "shadow", "datasets": {"s": {"raw": str(raw), "calibration": str(SHARED_REAL / cal)}}}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    r = CliRunner().invoke(app, ["calibrate", "--config", str(tmp_path / "c.yaml"),
                                 "-C", str(tmp_path)])
    assert r.exit_code == 0, r.output
    (rec,) = read_recordings(entry(tmp_path, "shadow", "calibrate") / "recordings.h5")
    assert rec.units.value == "rad" and rec.values.shape == (40, 22)
    assert np.isfinite(rec.values).all()
