"""Issue 12: no input lost in silence, skip means skip, every number with its verdict.

Each test runs a small pipeline through the CLI (PCA models only) on a copy of part of the small
demo corpus, or on synthetic MMM motions written here.
"""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from synpipe.cli import app
from synpipe.config import dataset_folders, default_config_for, load_config
from synpipe.io.mmm import MMM_ARM_JOINTS, write_mmm
from synpipe.recording import Recording

PCA = {"pca_pos": {"kind": "pca", "features": "posture", "n_synergies": 3}}


def invoke(ws: Path, *args: str):
    return CliRunner().invoke(app, [*args, "-C", str(ws)])


def error_lines(result) -> list[str]:
    return [ln for ln in result.stderr.splitlines() if ln.startswith("error:")]


def write_config(ws: Path, datasets: dict[str, dict], **top) -> Path:
    path = ws / "cfg.yaml"
    path.write_text(yaml.safe_dump({"name": "t", "datasets": datasets, **top}, sort_keys=False))
    return path


def motions(folder: Path, n: int, *, extra: dict[str, float] | None = None, seed: int = 0,
            tasks: tuple[str, ...] = ("pour", "wipe")) -> list[Path]:
    """``n`` smooth synthetic MMM arm motions (100 Hz, 60 frames) in ``folder``, made of three
    synergies shared by all of them (so PCA generalises); ``extra`` adds joints held at a
    constant angle."""
    folder.mkdir(parents=True, exist_ok=True)
    basis = np.random.default_rng(42).normal(0, 0.3, (3, len(MMM_ARM_JOINTS)))
    rng = np.random.default_rng(seed)
    t = np.arange(60) / 100.0
    names = tuple(MMM_ARM_JOINTS) + tuple(extra or {})
    out = []
    for i in range(n):
        phase, freq = rng.uniform(0, 2 * np.pi, 3), rng.uniform(0.8, 1.6, 3)
        q = 0.6 + np.sin(2 * np.pi * freq * t[:, None] + phase) @ basis
        q += rng.normal(0, 0.002, q.shape)
        if extra:
            q = np.hstack([q, np.tile(list(extra.values()), (t.shape[0], 1))])
        task = tasks[i % len(tasks)]
        p = folder / f"s{i:02d}_{task}.xml"
        write_mmm(p, Recording(f"s{i:02d}", names, t, q, meta={"subject": f"s{i:02d}"}), task=task,
                  obj="cup", repetition=1 + i // len(tasks))
        out.append(p)
    return out


@pytest.fixture
def arm_ws(tmp_path: Path) -> Path:
    motions(tmp_path / "raw" / "arm", 12)
    return tmp_path


def arm_config(ws: Path, **top) -> Path:
    return write_config(ws, {"arm": {"raw": "raw/arm", "models": PCA}}, **top)


def quality(ws: Path, name: str = "t") -> pd.DataFrame:
    return pd.read_parquet(ws / "reports" / name / "quality.parquet")


# -- one run of many broken datasets under --on-error skip ---------------------------------------

@pytest.fixture(scope="module")
def skipped(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object, object]:
    """A workspace whose datasets each hold one way of going wrong, run once in fail mode (it stops
    at the first) and once under ``--on-error skip`` (it goes on); returns (ws, fail, skip)."""
    ws = tmp_path_factory.mktemp("skipped")
    raw = ws / "raw"
    motions(raw / "junk", 12)  # garbage under a recording's name, a link to nothing, stray folders
    (raw / "junk/s99_pour.xml").write_bytes(bytes(range(256)) * 8)
    (raw / "junk/s50_pour.xml").symlink_to(ws / "elsewhere" / "gone.xml")
    (raw / "junk/take.xml").mkdir()
    (raw / "junk/empty").mkdir()
    motions(raw / "ignore", 12, seed=2)  # files left out on purpose
    (raw / "ignore/notes.bin").write_bytes(b"\x00\x01\x02 not data")
    (raw / "ignore/scratch").mkdir()
    (raw / "ignore/scratch/old.xml").write_text("<broken")
    (raw / "ignore/.synpipeignore").write_text("# not recordings\n*.bin\nscratch/\n")
    motions(raw / "one", 1, seed=1)  # one recording: no train / test split
    (raw / "none").mkdir()
    (raw / "none/a.xml").write_text("<MMM><Motion>")  # no readable recording at all
    motions(raw / "calib", 12, seed=4)
    motions(raw / "calib", 2, tasks=("calib",), seed=5)  # two calibration sessions besides
    motions(raw / "const", 12, extra={"BTx_joint": 0.1, "BTy_joint": -0.2, "BTz_joint": 0.0}, seed=6)
    ds = {name: {"raw": f"raw/{name}", "models": PCA} for name in ("junk", "ignore", "one", "none", "calib",
                                                                   "const")}
    ds["listed"] = {"raw": "raw/const", "joints": [*MMM_ARM_JOINTS, "BTx_joint"], "models": PCA}
    cfg = str(write_config(ws, ds))
    fail = invoke(ws, "run", "--config", cfg)
    skip = invoke(ws, "run", "--config", cfg, "--on-error", "skip")
    return ws, fail, skip


def test_fail_mode_stops_at_the_first_unusable_input_with_one_line(skipped) -> None:
    ws, fail, _ = skipped
    assert fail.exit_code == 1 and "Traceback" not in fail.output
    (line,) = error_lines(fail)
    assert "junk/s50_pour.xml" in line and "does not exist" in line and "(and 1 more)" in line
    assert "--on-error skip" in line


def test_unrecognised_and_broken_files_are_listed_under_skip(skipped) -> None:
    ws, _, skip = skipped
    assert skip.exit_code == 0, skip.output
    assert "s99_pour.xml" in skip.output  # the terminal list names them
    q = quality(ws)
    row = q[(q.dataset == "junk") & (q.check == "files_not_used")].iloc[0]
    assert row.status == "warn" and row.value == 4
    assert "s99_pour.xml: binary data" in row.message and "s50_pour.xml" in row.message
    html = (ws / "reports/t/index.html").read_text()
    for name in ("s99_pour.xml", "s50_pour.xml", "take.xml", "empty"):
        assert name in html


def test_synpipeignore_leaves_files_out_on_purpose_and_lists_them(skipped) -> None:
    ws, _, _ = skipped
    q = quality(ws)
    assert q[(q.dataset == "ignore") & (q.check == "files_not_used")].value.iloc[0] == 0
    html = (ws / "reports/t/index.html").read_text()
    assert "notes.bin" in html and "scratch/old.xml" in html and "left out by .synpipeignore" in html


def test_skip_drops_a_dataset_that_cannot_be_processed_and_reports_the_rest(skipped) -> None:
    ws, _, skip = skipped
    assert "dropped split:one" in skip.output and "dropped ingest:none" in skip.output
    m = pd.read_parquet(ws / "reports/t/metrics.parquet")
    assert set(m.dataset) == {"junk", "ignore", "calib", "const", "listed"}
    assert np.isfinite(m.value.to_numpy(dtype=float)).all()  # never NaN or inf
    q = quality(ws)
    dropped = q[q.check == "dataset_dropped"]
    assert sorted(dropped.dataset) == ["none", "one"] and (dropped.status == "fail").all()
    assert "expected at least 2 recordings" in dropped[dropped.dataset == "one"].message.iloc[0]
    html = (ws / "reports/t/index.html").read_text()
    assert "split:one" in html and "ingest:none" in html
    # --strict: a failed check is exit status 3; the report is there all the same
    r = invoke(ws, "run", "--config", str(ws / "cfg.yaml"), "--on-error", "skip", "--strict")
    assert r.exit_code == 3 and "--strict" in r.stderr
    # what ran is cached; only what failed is tried again
    assert not re.search(r"\] fit:\S+ started", r.output)


def test_calibration_sessions_are_left_out_of_the_split(skipped) -> None:
    ws, _, _ = skipped
    lock = yaml.safe_load((ws / "data/processed/locks/t.lock.yaml").read_text())
    key = lock["stages"]["split:calib"]["key"]
    split = json.loads((ws / f"data/processed/objects/{key[:2]}/{key}/split.json").read_text())
    assert sorted(split["excluded"]) == ["s00_calib", "s01_calib"]
    assert not set(split["assignment"]) & {"s00_calib", "s01_calib"} and len(split["assignment"]) == 12
    assert quality(ws).message.str.contains("s00_calib: task 'calib'").any()


def test_constant_channels_are_left_out_unless_listed_and_say_so(skipped) -> None:
    ws, _, _ = skipped
    q = quality(ws)
    row = q[(q.dataset == "const") & (q.check == "constant_channels")].iloc[0]
    assert row.status == "ok" and "3 of 17 channels" in row.message
    model = json.loads((ws / "reports/t/models/const.pca_pos.json").read_text())
    assert len(model["joint_names"]) == 14 and "BTx_joint" not in model["joint_names"]
    # listed in `joints`, a constant channel is kept, and flagged
    row = q[(q.dataset == "listed") & (q.check == "constant_channels")].iloc[0]
    assert row.status == "warn" and "BTx_joint" in row.message
    assert "BTx_joint" in json.loads((ws / "reports/t/models/listed.pca_pos.json").read_text())["joint_names"]


def test_every_model_row_has_a_status_and_quality_has_the_issue_columns(skipped) -> None:
    ws, _, _ = skipped
    q = quality(ws)
    assert list(q.columns) == ["dataset", "model", "stage", "check", "value", "threshold", "status",
                               "message"]
    assert set(q.status) <= {"ok", "warn", "fail"}
    assert {"joint_step", "variance_gap", "test_recordings", "non_finite"} <= set(q.check)


# -- a clean dataset ---------------------------------------------------------------------------

def test_strict_passes_when_nothing_fails_and_thresholds_rejudge_without_recomputing(arm_ws: Path) -> None:
    r = invoke(arm_ws, "run", "--config", str(arm_config(arm_ws)), "--strict")
    assert r.exit_code == 0, r.output
    assert not (quality(arm_ws).status == "fail").any()
    cfg = arm_config(arm_ws, quality={"test_recordings": {"warn": 50, "fail": 40}})
    r = invoke(arm_ws, "run", "--config", str(cfg), "--strict")
    assert r.exit_code == 3 and "] report started" in r.output and "] fit:" not in r.output
    assert (quality(arm_ws).query("check == 'test_recordings'").status == "fail").all()
    # and a change of .synpipeignore re-runs ingest
    (arm_ws / "raw/arm/.synpipeignore").write_text("s00_*\n")
    r = invoke(arm_ws, "ingest", "--config", str(cfg))
    assert r.exit_code == 0 and "] ingest:arm started" in r.output and ".synpipeignore" in r.output


def test_a_dataset_of_neural_models_only_reports(arm_ws: Path) -> None:
    cfg = write_config(arm_ws, {"arm": {"raw": "raw/arm", "models": {
        "ae": {"kind": "ae", "features": "posture", "n_synergies": 2, "epochs": 2, "hidden": [8]}}}})
    r = invoke(arm_ws, "run", "--config", str(cfg))
    assert r.exit_code == 0, r.output
    q = quality(arm_ws)
    assert {"variance_gap", "non_finite"} <= set(q[q.model == "ae"].check)


def test_thresholds_in_the_wrong_order_are_a_config_error(arm_ws: Path) -> None:
    cfg = arm_config(arm_ws, quality={"variance_gap": {"warn": 30, "fail": 10}})
    r = invoke(arm_ws, "run", "--config", str(cfg))
    assert r.exit_code == 1
    (line,) = error_lines(r)
    assert "quality.variance_gap" in line and "expected warn at most fail" in line


@pytest.mark.skipif(os.geteuid() == 0, reason="root can read a file without permission")
def test_unreadable_file_is_not_silently_skipped(arm_ws: Path) -> None:
    f = arm_ws / "raw/arm/s03_wipe.xml"
    f.chmod(0)
    try:
        r = invoke(arm_ws, "ingest", "--config", str(arm_config(arm_ws)))
        assert r.exit_code == 1 and "s03_wipe.xml" in r.stderr
    finally:
        f.chmod(0o644)


# -- --raw ------------------------------------------------------------------------------------

def test_ros2_bag_folders_are_recordings_of_their_folder(small_demo_corpus: Path) -> None:
    bags = small_demo_corpus / "glove_ros2"
    assert all((p / "metadata.yaml").is_file() for p in bags.iterdir())
    assert dataset_folders(bags) == [bags]
    assert dataset_folders(small_demo_corpus)[0].name == "bimanual"
    data, notes = default_config_for(bags, "bags", bags)
    assert list(data["datasets"]) == ["glove_ros2"] and not notes


def test_raw_groups_a_mixed_folder_by_format_and_joint_set(tmp_path: Path, small_demo_corpus: Path) -> None:
    mixed = tmp_path / "mixed"
    motions(mixed, 6)
    motions(mixed / "wide", 6, extra={"BTx_joint": 0.1}, seed=3)  # another joint set
    for f in [*sorted((small_demo_corpus / "grasps").glob("g01_*.csv"))[:8],
              small_demo_corpus / "grasps" / "g01_right.cal"]:
        shutil.copy(f, mixed / f.name)
    data, notes = default_config_for(mixed, "mixed", tmp_path)
    ds = data["datasets"]
    assert sorted(ds) == ["mixed_glove_csv", "mixed_mmm_14rad", "mixed_mmm_15rad"], ds
    assert len(notes) == 1 and "3 formats or joint sets" in notes[0]
    assert all(len(d["include"]) >= 6 for d in ds.values())
    # init writes the same pipeline as an editable file, which loads
    r = invoke(tmp_path, "init", "--raw", str(mixed), "--name", "mixed")
    assert r.exit_code == 0, r.output
    cfg = load_config(tmp_path / "configs" / "mixed.yaml")
    assert sorted(cfg.datasets) == sorted(ds)
    assert cfg.datasets["mixed_glove_csv"].include == ds["mixed_glove_csv"]["include"]
    r = invoke(tmp_path, "init", "--raw", str(mixed), "--name", "mixed")
    assert r.exit_code == 1 and "--force" in r.stderr
    # and the grouped datasets run
    r = invoke(tmp_path, "ingest", "--raw", str(mixed), "--name", "mixed")
    assert r.exit_code == 0, r.output


def test_a_posture_table_runs_as_single_frame_recordings(tmp_path: Path) -> None:
    """Santello-style static postures: one row per posture, no time column; each a recording."""
    from synpipe.joints import CYBERGLOVE_SENSORS

    rng = np.random.default_rng(0)
    basis = rng.normal(0, 0.3, (3, 22))
    rows = ["grasp," + ",".join(CYBERGLOVE_SENSORS)]
    for i in range(40):
        q = 0.5 + rng.normal(0, 1, 3) @ basis + rng.normal(0, 0.01, 22)
        rows.append(("power", "precision")[i % 2] + "," + ",".join(f"{v:.5f}" for v in q))
    (tmp_path / "raw").mkdir()
    (tmp_path / "raw" / "postures.csv").write_text("\r\n".join(rows) + "\r\n")
    r = invoke(tmp_path, "run", "--raw", str(tmp_path / "raw"), "--name", "p")
    assert r.exit_code == 0, r.output
    assert "20 train / 10 val / 10 test" in r.output
    model = json.loads((tmp_path / "reports/p/models/raw.pca_pos.json").read_text())
    assert model["n_train_recordings"] == 20 and model["n_train_frames"] == 20
    assert sum(model["explained_variance_ratio"][:3]) > 0.99  # the three synergies it was made of
    assert not (tmp_path / "reports/p/models/raw.pca_posvel.json").exists()
