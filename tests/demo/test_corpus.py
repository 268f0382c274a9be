"""The demo corpus: sizes, determinism, limits, read-back and its ground truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from synpipe.core.calibration import joint_angles_from_raw, linear_maps_from_two_point
from synpipe.demo.corpus import (
    DemoSize,
    counts_from_angles,
    generate_bimanual,
    generate_grasps,
    subject_calibration,
    write_demo_corpus,
)
from synpipe.errors import SynpipeError
from synpipe.io.glove import read_two_point_cal
from synpipe.io.mmm import MMM_ARM_JOINTS, MMM_ARM_LIMITS
from synpipe.io.registry import read_any
from synpipe.joints import CYBERGLOVE_LIMITS, CYBERGLOVE_SENSORS
from synpipe.recording import Units, check_recording


@pytest.fixture(scope="module")
def small_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("demo") / "demo"
    write_demo_corpus(out, DemoSize.SMALL, seed=0)
    return out


@pytest.fixture(scope="module")
def bimanual() -> list:
    return generate_bimanual(DemoSize.SMALL, 0)


@pytest.fixture(scope="module")
def grasps() -> list:
    return generate_grasps(DemoSize.SMALL, 0)


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def _limits(names: tuple[str, ...], table: dict) -> tuple[np.ndarray, np.ndarray]:
    return np.array([table[n][0] for n in names]), np.array([table[n][1] for n in names])


def _all_files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


# ----------------------------------------------------------------------------- sizes


def test_small_sizes(small_dir: Path, bimanual: list, grasps: list) -> None:
    assert len(bimanual) == 18 and len(grasps) == 32
    assert len(list((small_dir / "bimanual").glob("*.xml"))) == 18
    assert len(list((small_dir / "grasps").glob("*.glove.csv"))) == 32
    assert sorted(p.name for p in (small_dir / "grasps").glob("*.cal")) == [
        "g01_right.cal", "g02_right.cal"]
    assert len({a["task"] for _, a in bimanual}) == 3
    assert len({a["task"] for _, a in grasps}) == 4
    assert {a["subject"] for _, a in bimanual} == {"b01", "b02"}
    for _, a in bimanual:
        assert 2.0 <= a["duration_s"] <= 3.5
    for _, a in grasps:
        assert 1.5 <= a["duration_s"] <= 2.2


def test_full_sizes() -> None:
    bi = generate_bimanual(DemoSize.FULL, 0)
    gr = generate_grasps(DemoSize.FULL, 0)
    assert len(bi) == 588 and len(gr) == 911
    assert len({r.id for r, _ in bi}) == 588 and len({r.id for r, _ in gr}) == 911
    assert len({a["task"] for _, a in bi}) == 6 and len({a["task"] for _, a in gr}) == 8
    durations = np.array([a["duration_s"] for _, a in bi])
    assert durations.min() >= 4.0 and durations.max() <= 10.0
    assert durations.max() - durations.min() > 4.0
    gd = np.array([a["duration_s"] for _, a in gr])
    assert gd.min() >= 1.5 and gd.max() <= 3.0


def test_summary_counts_bytes(tmp_path: Path) -> None:
    summary = write_demo_corpus(tmp_path, DemoSize.SMALL, seed=3)
    assert summary["n_bimanual"] == 18 and summary["n_grasps"] == 32
    total = sum(len(b) for b in _all_files(tmp_path).values())
    assert summary["bytes"] == total


# ----------------------------------------------------------------------- determinism


def test_deterministic_bytes(tmp_path: Path, small_dir: Path) -> None:
    write_demo_corpus(tmp_path / "a", DemoSize.SMALL, seed=0)
    assert _all_files(tmp_path / "a") == _all_files(small_dir)


def test_workers_do_not_change_files(tmp_path: Path, small_dir: Path) -> None:
    write_demo_corpus(tmp_path / "p", DemoSize.SMALL, seed=0, workers=2)
    assert _all_files(tmp_path / "p") == _all_files(small_dir)


def test_other_seed_other_data(bimanual: list, grasps: list) -> None:
    other_b = generate_bimanual(DemoSize.SMALL, 1)
    other_g = generate_grasps(DemoSize.SMALL, 1)
    assert [r.id for r, _ in other_b] == [r.id for r, _ in bimanual]
    assert not np.allclose(other_b[0][0].values[:10], bimanual[0][0].values[:10])
    assert not np.allclose(other_g[0][0].values[-10:], grasps[0][0].values[-10:])


def test_generators_are_pure(bimanual: list) -> None:
    again = generate_bimanual(DemoSize.SMALL, 0)
    for (r1, a1), (r2, a2) in zip(bimanual, again, strict=True):
        np.testing.assert_array_equal(r1.values, r2.values)
        np.testing.assert_array_equal(r1.time, r2.time)
        assert a1["time_warp"] == a2["time_warp"]


def test_stale_files_of_an_earlier_corpus_removed(tmp_path: Path) -> None:
    write_demo_corpus(tmp_path, DemoSize.SMALL, seed=0)
    truth = json.loads((tmp_path / "ground_truth.json").read_text())
    truth["files"].append("bimanual/b09_old_01.xml")  # as if an earlier corpus wrote it
    (tmp_path / "ground_truth.json").write_text(json.dumps(truth))
    (tmp_path / "bimanual" / "b09_old_01.xml").write_text("<MMM/>")
    write_demo_corpus(tmp_path, DemoSize.SMALL, seed=0)
    assert not (tmp_path / "bimanual" / "b09_old_01.xml").exists()


def test_user_files_are_never_touched(tmp_path: Path) -> None:
    (tmp_path / "bimanual").mkdir()
    mine = tmp_path / "bimanual" / "my_session.xml"
    mine.write_text("<MMM/>")
    with pytest.raises(SynpipeError, match="expected an empty folder or an earlier demo corpus, "
                                           "got 1 other file"):
        write_demo_corpus(tmp_path, DemoSize.SMALL, seed=0)
    assert mine.read_text() == "<MMM/>"
    write_demo_corpus(tmp_path / "fresh", DemoSize.SMALL, seed=0)
    (tmp_path / "fresh" / "grasps" / "notes.txt").write_text("mine")
    write_demo_corpus(tmp_path / "fresh", DemoSize.SMALL, seed=1)  # a demo corpus: rewritten
    assert (tmp_path / "fresh" / "grasps" / "notes.txt").read_text() == "mine"


# -------------------------------------------------------------- limits and structure


def test_bimanual_inside_limits_and_fill_range(bimanual: list) -> None:
    lo, hi = _limits(MMM_ARM_JOINTS, MMM_ARM_LIMITS)
    allq = []
    for rec, _ in bimanual:
        check_recording(rec)
        assert rec.units is Units.RAD and rec.joint_names == MMM_ARM_JOINTS
        assert (rec.values >= lo).all() and (rec.values <= hi).all()
        allq.append(rec.values)
    q = np.vstack(allq)
    fill = (q.max(0) - q.min(0)) / (hi - lo)
    assert (fill > 0.4).all(), fill


def test_grasps_inside_limits_and_close(grasps: list) -> None:
    lo, hi = _limits(CYBERGLOVE_SENSORS, CYBERGLOVE_LIMITS)
    flex = np.array([n.endswith(("MPJ", "PIJ", "DIJ")) for n in CYBERGLOVE_SENSORS])
    for rec, _ in grasps:
        check_recording(rec)
        assert rec.joint_names == CYBERGLOVE_SENSORS
        assert (rec.values >= lo).all() and (rec.values <= hi).all()
        # starts from a flat open hand and closes: the fingers flex on average
        start, end = rec.values[:3, flex].mean(), rec.values[-3:, flex].mean()
        assert start < np.deg2rad(12.0)
        assert end > start + np.deg2rad(5.0)


def test_time_gaps_are_the_dropped_frames(bimanual: list, grasps: list) -> None:
    n_dropped = []
    for rec, a in bimanual + grasps:
        grid = np.rint(rec.time * 100.0).astype(int)
        full = np.arange(grid[-1] + 1)
        assert sorted(set(full) - set(grid)) == a["dropped_frames"]
        n_dropped.append(len(a["dropped_frames"]))
    assert max(n_dropped) >= 2
    assert all(1 <= len(a["dropped_frames"]) <= 3 for _, a in grasps)
    assert all(0 <= len(a["dropped_frames"]) <= 3 for _, a in bimanual)


def test_bimanual_is_nonlinear_in_three_latents(bimanual: list) -> None:
    # the latent is 3-D, but a linear 3-D subspace does not hold the motions
    x = np.vstack([r.values for r, _ in bimanual])
    s = np.linalg.svd(x - x.mean(0), compute_uv=False) ** 2
    assert np.cumsum(s)[2] / s.sum() < 0.97


def test_ground_truth_decodes_bimanual(small_dir: Path, bimanual: list) -> None:
    truth = json.loads((small_dir / "ground_truth.json").read_text())
    m = truth["model"]["bimanual"]
    assert m["latent_dim"] == 3 and m["joints"] == list(MMM_ARM_JOINTS)
    d = {k: np.array(v) for k, v in m["decoder"].items()}
    for rec, a in bimanual[::4]:
        z = a["latent"]
        assert z.shape == (rec.n_frames, 3) and a["phase"].shape == (rec.n_frames,)
        subj = m["subjects"][a["subject"]]
        u = np.tanh(z @ d["B"].T + d["b"]) @ d["A"].T + d["c"]
        u = np.array(subj["gain"]) * u + np.array(subj["offset"])
        q = d["lo"] + (d["hi"] - d["lo"]) * _sigmoid(u)
        assert np.abs(rec.values - q).max() < 6 * m["noise_rad"]
        assert np.std(rec.values - q) == pytest.approx(m["noise_rad"], rel=0.2)


def test_ground_truth_decodes_grasp_postures(small_dir: Path, grasps: list) -> None:
    truth = json.loads((small_dir / "ground_truth.json").read_text())
    m = truth["model"]["grasps"]
    assert m["latent_names"] == ["closure", "precision", "lateral"]
    d = {k: np.array(v) for k, v in m["decoder"].items()}
    for rec, a in grasps:
        w = np.array(a["latent"])
        p = d["lo"] + (d["hi"] - d["lo"]) * _sigmoid(w @ d["L"].T + np.tanh(w @ d["B"].T + d["b"])
                                                      @ d["A"].T + d["c"])
        np.testing.assert_allclose(p, a["final_posture"], atol=1e-12)
        # the recording ends near the final posture
        assert np.abs(rec.values[-1] - p).max() < np.deg2rad(12.0)
    # bigger objects of one grasp type: less closure
    by = {(a["task"], a["object"]): a["latent"][0] for _, a in grasps if a["subject"] == "g01"}
    assert by[("large_diameter", "jar")] < by[("large_diameter", "can")]


def test_ground_truth_lists_every_file(small_dir: Path) -> None:
    truth = json.loads((small_dir / "ground_truth.json").read_text())
    assert truth["size"] == "small" and truth["seed"] == 0
    files = {a["file"] for kind in ("bimanual", "grasps") for a in truth["recordings"][kind]}
    on_disk = {str(p.relative_to(small_dir)) for p in small_dir.rglob("*")
               if p.name.endswith((".xml", ".glove.csv"))}
    assert files == on_disk
    readme = (small_dir / "README.md").read_text()
    assert "Generative model" in readme and "sigmoid" in readme


# ----------------------------------------------------------------------- read-back


def test_every_file_reads_back(small_dir: Path, bimanual: list, grasps: list) -> None:
    truth = {r.id: (r, a) for r, a in bimanual + grasps}
    seen = set()
    for path in sorted(small_dir.rglob("*")):
        if not path.name.endswith((".xml", ".glove.csv")):
            continue
        (rec,) = read_any(path)
        gt, a = truth[rec.id]
        seen.add(rec.id)
        assert rec.meta["task"] == a["task"] and rec.meta["object"] == a["object"]
        assert rec.meta["subject"] == a["subject"]
        assert int(rec.meta["repetition"]) == a["repetition"]
        np.testing.assert_allclose(rec.time, gt.time, atol=5e-4)
        if path.suffix == ".xml":
            assert rec.meta["source_format"] == "mmm"
            assert rec.joint_names == MMM_ARM_JOINTS
            np.testing.assert_allclose(rec.values, gt.values, rtol=1e-5, atol=1e-6)
        else:
            assert rec.meta["source_format"] == "glove_csv"
            assert rec.units is Units.COUNTS
            assert rec.meta["object_size_m"] == a["object_size_m"]
            assert rec.meta["calibration"]["file"] == f"{a['subject']}_right.cal"
    assert seen == set(truth)


def test_counts_recover_angles_within_quantisation(small_dir: Path, grasps: list) -> None:
    for rec_gt, a in grasps:
        (rec,) = read_any(small_dir / a["file"])
        assert ((rec.values >= 0) & (rec.values <= 255)).all()
        assert (rec.values == np.rint(rec.values)).all()
        points = np.array(rec.meta["calibration"]["points"])
        gain, _ = linear_maps_from_two_point(points)
        angles = joint_angles_from_raw(rec.values, points)
        err = np.abs(angles - rec_gt.values)
        assert (err <= np.abs(gain) / 2 + 1e-9).all()


def test_calibration_files(small_dir: Path) -> None:
    for s in ("g01", "g02"):
        points = read_two_point_cal(small_dir / "grasps" / f"{s}_right.cal")
        np.testing.assert_array_equal(points, subject_calibration(s, 0))
        assert points.shape == (22, 4)
        assert (points[:, [1, 3]] == np.rint(points[:, [1, 3]])).all()
        gain, _ = linear_maps_from_two_point(points)
        assert (gain <= -0.005 + 1e-12).all() and (gain >= -0.02 - 1e-12).all()
        # every angle within the limits maps into 0..255
        lo, hi = _limits(CYBERGLOVE_SENSORS, CYBERGLOVE_LIMITS)
        counts = counts_from_angles(np.vstack([lo, hi]), points)
        raw = points[:, 1] + (np.vstack([lo, hi]) - points[:, 0]) * (
            (points[:, 3] - points[:, 1]) / (points[:, 2] - points[:, 0]))
        np.testing.assert_array_equal(counts, np.rint(raw))
        assert (raw >= 0).all() and (raw <= 255).all()
    assert not np.array_equal(subject_calibration("g01"), subject_calibration("g02"))


def test_demo_size_values() -> None:
    assert DemoSize("small") is DemoSize.SMALL and DemoSize("full") is DemoSize.FULL
    with pytest.raises(ValueError):
        DemoSize("huge")


def test_bimanual_segment_annotations_are_its_move_and_hold_runs(small_dir: Path, bimanual: list) -> None:
    from synpipe.stages.ingest import read_file

    root = small_dir / "bimanual"
    hold_speed, move_speed = [], []
    for rec, _ in bimanual:
        recs, kind = read_file(root / f"{rec.id}.xml", root=root, fmt=None, joints=None, options={})
        assert kind == "recording"
        segs = recs[0].meta["segments"]
        assert segs[0]["start"] == 0 and segs[-1]["end"] == rec.n_frames
        assert all(a["end"] == b["start"] for a, b in zip(segs, segs[1:], strict=False))
        labels = [s["label"] for s in segs]
        assert set(labels) <= {"move", ".hold"}
        assert all(a != b or a == "move" for a, b in zip(labels, labels[1:], strict=False))
        assert all(s["start_s"] == pytest.approx(rec.time[s["start"]]) for s in segs)
        speed = np.linalg.norm(np.gradient(rec.values, rec.time, axis=0), axis=1)
        for s in segs:
            (hold_speed if s["label"] == ".hold" else move_speed).append(speed[s["start"]:s["end"]].mean())
    assert len(hold_speed) >= len(bimanual)  # the motions do pause
    assert np.median(hold_speed) < 0.5 * np.median(move_speed)
