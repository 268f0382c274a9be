"""The report's exports on a small pipeline: a MAT-file per model, data/<dataset>.h5, and
`synpipe export rosbag2` of the generated motions (and of one trajectory file)."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from conftest import two_dataset_config
from scipy.io import loadmat
from typer.testing import CliRunner

from synpipe.cli import app
from synpipe.io.angles import write_angles_csv
from synpipe.io.published import read_published_generated
from synpipe.io.ros_export import read_trajectory_bag
from synpipe.recording import Recording, Units


def invoke(ws: Path, *args: str):
    return CliRunner().invoke(app, [*args, "-C", str(ws)])


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory, small_demo_corpus: Path) -> Path:
    import shutil

    ws = tmp_path_factory.mktemp("exports_ws")
    shutil.copytree(small_demo_corpus, ws / "data" / "raw" / "demo")
    cfg_path = two_dataset_config(ws)
    cfg = yaml.safe_load(cfg_path.read_text())
    cfg["datasets"]["grasps"]["models"]["pca_pos"]["generate"] = {}  # grasp paths to export
    cfg_path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    r = invoke(ws, "run", "--config", str(cfg_path))
    assert r.exit_code == 0, r.output
    return ws


def test_every_model_has_a_mat_file_that_reconstructs_its_json(exported: Path) -> None:
    import json

    models = exported / "reports" / "demo" / "models"
    jsons = sorted(models.glob("*.json"))
    assert jsons and sorted(p.stem for p in models.glob("*.mat")) == [p.stem for p in jsons]
    for p in jsons:
        m = json.loads(p.read_text())
        mat = loadmat(p.with_suffix(".mat"))
        nj, k = mat["S"].shape
        assert k == m["n_synergies"] and mat["qm"].shape == (nj, 1)
        comp, scale, mean = (np.asarray(m[key]) for key in ("components", "scale", "mean"))
        z = np.linspace(-1, 1, k)
        q_json = (mean + scale * (comp.T @ z))[:nj]  # the JSON's reconstruction rule
        np.testing.assert_allclose(mat["qm"][:, 0] + mat["S"] @ z, q_json, rtol=0, atol=1e-12)
        assert [str(c[0]) for c in mat["joint_names"].ravel()] == m["joint_names"][:nj]


def test_data_files_hold_the_recordings_coefficients_and_motions(exported: Path) -> None:
    data = exported / "reports" / "demo" / "data"
    assert sorted(p.name for p in data.glob("*.h5")) == ["bimanual.h5", "grasps.h5"]
    with h5py.File(data / "grasps.h5", "r") as f:
        recs = f["recordings"]
        rid = next(iter(recs))
        g = recs[rid]
        assert g["q"].shape[0] == g["time"].shape[0] and g.attrs["split"] in ("train", "val", "test")
        assert {"pca_pos", "pca_pos3", "pca_posvel"} <= set(f["synergies"])
        alpha = f["synergies/pca_pos"][rid][()]
        mat = loadmat(data.parent / f["synergies/pca_pos"].attrs["model_file"])
        # the published coefficients are the MAT-file's encoder applied to the published postures
        np.testing.assert_allclose(alpha, (mat["P"] @ (g["q"][()].T - mat["qm"])).T, atol=1e-9)
    gen = read_published_generated(data / "grasps.h5")
    assert list(gen) == ["pca_pos"] and gen["pca_pos"]


def test_export_rosbag2_of_the_report(exported: Path) -> None:
    out = exported / "bags" / "grasps"
    r = invoke(exported, "export", "rosbag2", "--name", "demo", "--dataset", "grasps", "--out", str(out))
    assert r.exit_code == 0, r.output
    assert "JointTrajectory message(s)" in r.output
    gen = read_published_generated(exported / "reports" / "demo" / "data" / "grasps.h5")["pca_pos"]
    back = read_trajectory_bag(out)
    assert [i for _, i, _ in back] == [g.id for g in gen]
    assert {t for t, _, _ in back} == {"/synpipe/grasps/pca_pos/joint_trajectory"}
    for (_, _, b), g in zip(back, gen, strict=True):
        np.testing.assert_array_equal(b.values, g.values)
        np.testing.assert_allclose(b.time, g.time - g.time[0], rtol=0, atol=1e-9)
    again = invoke(exported, "export", "rosbag2", "--name", "demo", "--out", str(out))
    assert again.exit_code == 1 and "expected a new bag folder, got an existing one" in again.output
    for args, message in (
            (["--name", "demo", "--dataset", "nope"],
             "--dataset: expected one of bimanual, grasps, got 'nope'"),
            (["--name", "demo", "--model", "pca_pos3"], "--model: expected a model that generated motions"),
            (["--name", "absent"], "expected the report's data files"),
            (["--name", "demo"], "--out: expected the bag folder to write, got none")):
        extra = [] if "--out" in message else ["--out", str(exported / "bags" / "x")]
        r = invoke(exported, "export", "rosbag2", *args, *extra)
        assert r.exit_code == 1 and message in r.output, (args, r.output)
        assert "Traceback" not in r.output
    # a storage nobody writes is a usage error (exit 2), like every bad option value, before any reading
    r = invoke(exported, "export", "rosbag2", "--name", "absent", "--storage", "zip", "--out",
               str(exported / "bags" / "x"))
    assert r.exit_code == 2 and "Invalid value for '--storage'" in r.output, r.output


def test_export_rosbag2_of_a_trajectory_file(tmp_path: Path) -> None:
    t = np.linspace(0, 1, 11)
    rec = Recording(id="tripod", joint_names=("a", "b"), time=t, values=np.c_[t, 2 * t], units=Units.RAD,
                    meta={})
    write_angles_csv(tmp_path / "tripod.angles.csv", rec)
    r = invoke(tmp_path, "export", "rosbag2", str(tmp_path / "tripod.angles.csv"),
               "--out", str(tmp_path / "b"), "--storage", "mcap")
    assert r.exit_code == 0, r.output
    (topic, _, back), = read_trajectory_bag(tmp_path / "b")
    assert topic == "/synpipe/joint_trajectory"
    np.testing.assert_allclose(back.values, rec.values, rtol=0, atol=1e-12)
    r = invoke(tmp_path, "export", "rosbag2", str(tmp_path / "missing.csv"), "--out", str(tmp_path / "c"))
    assert r.exit_code == 1 and "missing.csv: expected a trajectory file, got no such file" in r.output
    r = invoke(tmp_path, "export", "rosbag2", str(tmp_path / "tripod.angles.csv"), "--model", "x",
               "--out", str(tmp_path / "c"))
    assert r.exit_code == 1 and "--model: expected no FILE with it" in r.output
    assert not (tmp_path / "c").exists()
