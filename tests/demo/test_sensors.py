"""The sensor views of the demo corpus: Kinect, MVNX, glove ROS bags, and the hand model."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from synpipe.core.calibration import joint_angles_from_two_point, linear_maps_from_two_point
from synpipe.core.hand_model import HAND_LENGTH_M, fingertips_from_glove_angles
from synpipe.core.kinematics import points_in_frame, quaternion_norm_error
from synpipe.demo import sensors
from synpipe.demo.corpus import (
    DemoSize,
    counts_from_angles,
    generate_bimanual,
    generate_grasps,
    subject_calibration,
    write_demo_corpus,
)
from synpipe.io.glove import read_two_point_cal
from synpipe.io.kinect import FINGERTIPS
from synpipe.io.mmm import MMM_ARM_JOINTS, MMM_ARM_LIMITS
from synpipe.io.mvnx import ELBOW_CHANNELS
from synpipe.io.registry import read_any
from synpipe.joints import CYBERGLOVE_SENSORS
from synpipe.recording import Units

KINDS = ("kinect", "mvnx", "glove_bag", "glove_ros2")


@pytest.fixture(scope="module")
def small_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("demo_sensors") / "demo"
    write_demo_corpus(out, DemoSize.SMALL, seed=0)
    return out


@pytest.fixture(scope="module")
def truth(small_dir: Path) -> dict:
    return json.loads((small_dir / "ground_truth.json").read_text())


@pytest.fixture(scope="module")
def grasps() -> dict:
    return {r.id: (r, a) for r, a in generate_grasps(DemoSize.SMALL, 0)}


@pytest.fixture(scope="module")
def bimanual() -> dict:
    return {r.id: (r, a) for r, a in generate_bimanual(DemoSize.SMALL, 0)}


def _files(root: Path, *folders: str) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for f in folders
            for p in sorted((root / f).rglob("*")) if p.is_file()}


def _resampled(rec, rate: float) -> tuple[np.ndarray, np.ndarray]:
    n = int(np.floor(rec.time[-1] * rate + 1e-9)) + 1
    t = np.arange(n) / rate
    return t, np.column_stack([np.interp(t, rec.time, rec.values[:, j])
                               for j in range(rec.n_joints)])


# ------------------------------------------------------------------------- hand model


def test_flat_hand_straight_fingers_along_x() -> None:
    tips = fingertips_from_glove_angles(np.zeros((1, 22)))[0]
    assert tips.shape == (5, 3)
    assert np.all(np.diff(tips[1:, 1]) < 0)  # index on the thumb side (+y) .. little (-y)
    assert tips[0, 1] > tips[1, 1]  # the thumb is radial of the index
    for f, mcp in ((1, "IndexMPJ"), (2, "MiddleMPJ"), (3, "RingMPJ"), (4, "PinkieMPJ")):
        # flexing the MCP by 90 deg swings a straight finger of length L from MCP + L x to
        # MCP - L z: so the flat finger points along +x from its MCP, in the palm plane
        q = np.zeros((1, 22))
        q[0, CYBERGLOVE_SENSORS.index(mcp)] = np.pi / 2
        bent = fingertips_from_glove_angles(q)[0, f]
        assert tips[f, 2] == pytest.approx(0.0, abs=1e-12)
        assert bent[1] == pytest.approx(tips[f, 1], abs=1e-12)
        length = tips[f, 0] - bent[0]
        assert length == pytest.approx(tips[f, 2] - bent[2], abs=1e-12)
        assert 0.07 < length < 0.11
    # a straight thumb in the plane of its CMC joint
    q = np.zeros((1, 22))
    q[0, CYBERGLOVE_SENSORS.index("ThumbRotate")] = 0.7  # rolls a straight thumb: no effect
    np.testing.assert_allclose(fingertips_from_glove_angles(q)[0, 0], tips[0], atol=1e-12)


@pytest.mark.parametrize("finger,sensors_", [
    (1, ("IndexMPJ", "IndexPIJ", "IndexDIJ")),
    (2, ("MiddleMPJ", "MiddlePIJ", "MiddleDIJ")),
    (3, ("RingMPJ", "RingPIJ", "RingDIJ")),
    (4, ("PinkieMPJ", "PinkiePIJ", "PinkieDIJ")),
    (0, ("ThumbMPJ", "ThumbIJ", "ThumbAb")),
])
def test_flexion_moves_tips_towards_minus_z(finger: int, sensors_: tuple[str, ...]) -> None:
    flat = fingertips_from_glove_angles(np.zeros((1, 22)))[0, finger]
    for name in sensors_:
        for deg in (10.0, 30.0, 60.0):
            q = np.zeros((1, 22))
            q[0, CYBERGLOVE_SENSORS.index(name)] = np.deg2rad(deg)
            tip = fingertips_from_glove_angles(q)[0, finger]
            assert tip[2] < flat[2] - 1e-3, (name, deg)
            others = [f for f in range(5) if f != finger]
            np.testing.assert_allclose(fingertips_from_glove_angles(q)[0, others],
                                       fingertips_from_glove_angles(np.zeros((1, 22)))[0, others])
    # flexing every joint of a finger curls it: the tip comes closer to the MCP
    q = np.zeros((1, 22))
    for name in sensors_[:2]:
        q[0, CYBERGLOVE_SENSORS.index(name)] = np.deg2rad(60.0)
    assert np.linalg.norm(fingertips_from_glove_angles(q)[0, finger]) < np.linalg.norm(flat)


def test_abduction_palm_arch_and_wrist() -> None:
    zero = fingertips_from_glove_angles(np.zeros((1, 22)))[0]
    q = np.zeros((1, 22))
    q[0, CYBERGLOVE_SENSORS.index("MiddleIndexAb")] = np.deg2rad(15.0)
    assert fingertips_from_glove_angles(q)[0, 1, 1] > zero[1, 1]  # index spreads to the thumb
    q = np.zeros((1, 22))
    q[0, CYBERGLOVE_SENSORS.index("PinkieRingAb")] = np.deg2rad(15.0)
    assert fingertips_from_glove_angles(q)[0, 4, 1] < zero[4, 1]
    q = np.zeros((1, 22))
    q[0, CYBERGLOVE_SENSORS.index("PalmArch")] = np.deg2rad(30.0)
    arched = fingertips_from_glove_angles(q)[0]
    assert arched[4, 2] < arched[3, 2] < 0.0  # cupping: the ulnar side goes palmar
    np.testing.assert_allclose(arched[:3], zero[:3])
    q = np.zeros((1, 22))
    q[0, [CYBERGLOVE_SENSORS.index("WristPitch"), CYBERGLOVE_SENSORS.index("WristYaw")]] = 0.5
    np.testing.assert_allclose(fingertips_from_glove_angles(q)[0], zero)


def test_hand_length_scales_and_shape_errors() -> None:
    q = np.random.default_rng(0).uniform(0.0, 1.0, (4, 22))
    np.testing.assert_allclose(fingertips_from_glove_angles(q, hand_length_m=2 * HAND_LENGTH_M),
                               2 * fingertips_from_glove_angles(q))
    with pytest.raises(ValueError, match=r"expected glove angles of shape \(n_frames, 22\), "
                                         r"got \(3, 18\)"):
        fingertips_from_glove_angles(np.zeros((3, 18)))
    with pytest.raises(ValueError, match="expected a positive hand_length_m, got -1"):
        fingertips_from_glove_angles(q, hand_length_m=-1.0)


# ------------------------------------------------------------------------ arm chain


def test_xsens_pose_zero_is_n_pose_and_elbow_exact() -> None:
    orient, pos, ang = sensors.xsens_pose_from_arm_angles(np.zeros((1, 14)), 1.75)
    np.testing.assert_allclose(orient[0], np.tile([1.0, 0, 0, 0], (15, 1)))
    assert not ang.any()
    seg = {s: k for k, s in enumerate(sensors.UPPER_BODY_SEGMENTS)}
    hang = pos[0, seg["RightHand"]] - pos[0, seg["RightUpperArm"]]
    np.testing.assert_allclose(hang, [0, 0, -(0.186 + 0.146) * 1.75], atol=1e-12)
    rng = np.random.default_rng(1)
    lo = np.array([MMM_ARM_LIMITS[j][0] for j in MMM_ARM_JOINTS])
    hi = np.array([MMM_ARM_LIMITS[j][1] for j in MMM_ARM_JOINTS])
    q = rng.uniform(lo, hi, (200, 14))
    orient, pos, ang = sensors.xsens_pose_from_arm_angles(q, 1.7)
    assert quaternion_norm_error(orient).max() < 1e-12
    for side, m in (("Right", "R"), ("Left", "L")):
        a, f, h = (pos[:, seg[f"{side}{s}"]] for s in ("UpperArm", "ForeArm", "Hand"))
        u, v = f - a, h - f
        elbow = np.arctan2(np.linalg.norm(np.cross(u, v), axis=1), np.sum(u * v, axis=1))
        np.testing.assert_allclose(elbow, q[:, MMM_ARM_JOINTS.index(f"{m}Ex_joint")], atol=1e-12)
        j = sensors.UPPER_BODY_JOINTS.index(f"j{side}Elbow")
        np.testing.assert_array_equal(ang[:, j, 2], q[:, MMM_ARM_JOINTS.index(f"{m}Ex_joint")])
    # right shoulder abduction (RSy < 0) lifts the right arm to the right (-y in Xsens)
    q = np.zeros((1, 14))
    q[0, MMM_ARM_JOINTS.index("RSy_joint")] = -np.pi / 2
    q[0, MMM_ARM_JOINTS.index("LSx_joint")] = np.pi / 2  # left arm forward
    _, pos, _ = sensors.xsens_pose_from_arm_angles(q, 1.75)
    r = pos[0, seg["RightForeArm"]] - pos[0, seg["RightUpperArm"]]
    left = pos[0, seg["LeftForeArm"]] - pos[0, seg["LeftUpperArm"]]
    np.testing.assert_allclose(r / np.linalg.norm(r), [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(left / np.linalg.norm(left), [1, 0, 0], atol=1e-12)
    with pytest.raises(ValueError, match=r"expected MMM arm angles of shape \(n_frames, 14\)"):
        sensors.xsens_pose_from_arm_angles(np.zeros((3, 7)), 1.7)


# ---------------------------------------------------------------------- the corpus


def test_small_corpus_writes_every_new_kind(small_dir: Path, truth: dict) -> None:
    kinect = sorted((small_dir / "kinect").glob("*.hand.csv"))
    manip = [f for f in kinect if "_manip_" in f.name]
    assert len(kinect) - len(manip) == 32  # every grasp, and in-hand manipulations of some
    assert len(manip) == 4 * len(sensors.manipulation_items(sensors.DemoSize.SMALL, 0)) > 0
    assert len(list((small_dir / "mvnx").glob("*.mvnx"))) == 18
    bags = sorted((small_dir / "glove_bag").glob("*.bag"))
    assert len(bags) == 16 and all(p.name.startswith("g01_") for p in bags)
    assert (small_dir / "glove_bag" / "g01_right.cal").is_file()
    folders = sorted(p for p in (small_dir / "glove_ros2").iterdir())
    assert len(folders) == 16 and all(p.name.startswith("g02_") for p in folders)
    for f in folders:
        assert sorted(p.name for p in f.iterdir()) == [f"{f.name}.mcap", "metadata.yaml"]
    # the file list holds every file on disk (README and the ground truth aside)
    on_disk = {str(p.relative_to(small_dir)) for p in small_dir.rglob("*") if p.is_file()}
    assert set(truth["files"]) == on_disk - {"README.md", "ground_truth.json"}
    for kind in KINDS:
        for a in truth["recordings"][kind]:
            assert set(a["files"]) <= set(truth["files"])
    assert {"kinect", "mvnx", "glove_bags"} <= set(truth["model"]["sensors"])
    readme = (small_dir / "README.md").read_text()
    assert "kinect/" in readme and "mvnx/" in readme and "glove_ros2/" in readme


def test_summary_counts(tmp_path: Path) -> None:
    s = write_demo_corpus(tmp_path, DemoSize.SMALL, seed=2)
    assert {k: s[k] for k in ("n_bimanual", "n_grasps", "n_kinect", "n_mvnx", "n_glove_bag",
                              "n_glove_ros2")} == {
        "n_bimanual": 18, "n_grasps": 32,
        "n_kinect": 32 + 4 * len(sensors.manipulation_items(DemoSize.SMALL, 2)), "n_mvnx": 18,
        "n_glove_bag": 16, "n_glove_ros2": 16}
    assert s["bytes"] == sum(p.stat().st_size for p in tmp_path.rglob("*") if p.is_file())


def test_full_selection() -> None:
    full = DemoSize.FULL
    assert len(sensors.kinect_items(full, 0)) == 911
    mv = sensors.mvnx_items(full)
    assert len(mv) == 6 * 2 * sensors.MVNX_FULL_REPS
    assert {spec[2] for _, spec in mv} == set(range(1, sensors.MVNX_FULL_REPS + 1))
    bag = sensors.glove_bag_items(full, 0)
    ros2 = sensors.glove_ros2_items(full, 0)
    specs = [spec for _, spec in sensors.kinect_items(full, 0)]
    assert [s for _, s in bag] == [s for s in specs if s[0] == "g01"]
    assert [s for _, s in ros2] == [s for s in specs if s[0] == "g02"]
    assert 50 < len(bag) <= 64 and 50 < len(ros2) <= 64


def test_new_files_deterministic_and_independent_of_workers(tmp_path: Path,
                                                             small_dir: Path) -> None:
    write_demo_corpus(tmp_path / "p", DemoSize.SMALL, seed=0, workers=2)
    assert _files(tmp_path / "p", *KINDS) == _files(small_dir, *KINDS)
    write_demo_corpus(tmp_path / "o", DemoSize.SMALL, seed=1)
    a, b = _files(tmp_path / "o", *KINDS), _files(small_dir, *KINDS)
    assert a.keys() == b.keys()  # the same recordings ...
    assert all(a[k] != b[k] for k in a if k.endswith((".hand.csv", ".mvnx", ".bag", ".mcap")))


def test_stale_bag_folder_removed_user_files_kept(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    write_demo_corpus(out, DemoSize.SMALL, seed=0)
    truth = json.loads((out / "ground_truth.json").read_text())
    old = out / "glove_ros2" / "g09_old_01"
    kept = out / "glove_ros2" / "g09_old_02"
    for folder in (old, kept):
        folder.mkdir()
        for name in ("metadata.yaml", f"{folder.name}.mcap"):
            (folder / name).write_text("x")
            truth["files"].append(f"glove_ros2/{folder.name}/{name}")
    (kept / "notes.txt").write_text("mine")
    truth["files"] += ["../outside.txt", "kinect/g09_old_01.hand.csv"]
    (out / "kinect" / "g09_old_01.hand.csv").write_text("x")
    (tmp_path / "outside.txt").write_text("not the corpus's")
    (out / "ground_truth.json").write_text(json.dumps(truth))
    write_demo_corpus(out, DemoSize.SMALL, seed=0)
    assert not old.exists()
    assert sorted(p.name for p in kept.iterdir()) == ["notes.txt"]
    assert not (out / "kinect" / "g09_old_01.hand.csv").exists()
    assert (tmp_path / "outside.txt").read_text() == "not the corpus's"
    assert len(list((out / "glove_ros2").iterdir())) == 17


# ----------------------------------------------------------------------- read-back


def test_kinect_reads_back_and_matches_the_hand_model(small_dir: Path, truth: dict,
                                                      grasps: dict) -> None:
    hand = truth["model"]["sensors"]["kinect"]["hand_length_m"]
    sigma = sensors.KINECT_NOISE_M
    names = tuple(f"{f}.{c}" for f in FINGERTIPS for c in "xyz")
    palm_err, cam_err, noise_err = [], [], []
    items = dict(sensors.kinect_items(DemoSize.SMALL, 0))
    index = {spec: i for i, spec in items.items()}
    for a in truth["recordings"]["kinect"]:
        if "manipulation" in a:  # tested on their own below
            continue
        (rec,) = read_any(small_dir / a["file"])
        gt, g = grasps[a["id"]]
        assert rec.id == a["id"] and rec.units is Units.M and rec.joint_names == names
        assert rec.meta["source_format"] == "kinect_hand"
        assert rec.meta["rate_hz"] == 30.0
        assert (rec.meta["subject"], rec.meta["task"], rec.meta["object"]) == (
            g["subject"], g["task"], g["object"])
        assert rec.meta["repetition"] == g["repetition"] and rec.meta["hand"] == "right"
        t, q = _resampled(gt, 30.0)
        assert rec.n_frames == t.size == a["n_frames"]
        np.testing.assert_allclose(rec.time, t, atol=1e-6)
        expected = fingertips_from_glove_angles(q, hand_length_m=hand[g["subject"]])
        palm_err.append((rec.values.reshape(-1, 5, 3) - expected).reshape(-1, 3))
        # with the true palm pose the error is the Kinect noise alone
        spec = (g["subject"], g["task"], g["object"], g["object_size_m"], g["repetition"])
        _, attrs = sensors.kinect_one(0, DemoSize.SMALL, index[spec], spec)
        true_cam = np.einsum("nij,nkj->nki", attrs["palm_rotation"], expected) \
            + attrs["palm_origin_m"][:, None]
        cam_err.append((rec.meta["fingertips_camera_m"] - true_cam).reshape(-1, 3))
        local = points_in_frame(rec.meta["fingertips_camera_m"], attrs["palm_rotation"],
                                attrs["palm_origin_m"])
        noise_err.append((local - expected).reshape(-1, 3))
        assert rec.meta["panel_rms_m"].max() < 4 * sigma
        travel = np.linalg.norm(rec.meta["palm_origin_m"][-1] - rec.meta["palm_origin_m"][0])
        assert 0.15 < travel < 0.45
    cam, noise, palm = np.vstack(cam_err), np.vstack(noise_err), np.vstack(palm_err)
    np.testing.assert_allclose(cam.std(axis=0), sigma, rtol=0.1)
    np.testing.assert_allclose(noise.std(axis=0), sigma, rtol=0.1)
    assert np.abs(cam.mean(axis=0)).max() < 0.2 * sigma
    # through the panel fit: the noise of the ten points, levered by the fitted rotation
    assert np.sqrt(np.mean(palm ** 2)) < 3 * sigma
    assert np.abs(palm).max() < 15 * sigma
    assert np.abs(palm.mean(axis=0)).max() < 0.5 * sigma


def test_mvnx_reads_back_with_the_mmm_elbow(small_dir: Path, truth: dict,
                                            bimanual: dict) -> None:
    joints = sensors.UPPER_BODY_JOINTS
    names = tuple(f"{j}.{c}" for j in joints for c in "xyz") + ELBOW_CHANNELS
    for a in truth["recordings"]["mvnx"]:
        (rec,) = read_any(small_dir / a["file"], options={"derive_elbow": True})
        gt, b = bimanual[a["id"]]
        assert rec.id == a["id"] and rec.units is Units.RAD and rec.joint_names == names
        assert rec.meta["rate_hz"] == 60.0 and rec.meta["configuration"] == "UpperBody"
        assert rec.meta["subject"] == b["subject"]
        assert rec.meta["segment_names"] == list(sensors.UPPER_BODY_SEGMENTS)
        assert rec.meta["calibration_frames"] == ["identity", "tpose"]
        t, q = _resampled(gt, 60.0)
        assert rec.n_frames == t.size == a["n_frames"]
        np.testing.assert_allclose(rec.time, np.rint(t * 1000) / 1000, atol=1e-9)
        col = {n: k for k, n in enumerate(rec.joint_names)}
        for side, m in (("Right", "R"), ("Left", "L")):
            ex = q[:, MMM_ARM_JOINTS.index(f"{m}Ex_joint")]
            elbow = rec.values[:, col[f"j{side}Elbow.angle"]]
            # exact relation: the derived elbow angle is the MMM elbow flexion
            np.testing.assert_allclose(elbow, ex, atol=1e-4)
            assert np.corrcoef(elbow, ex)[0, 1] > 0.99
            np.testing.assert_allclose(rec.values[:, col[f"j{side}Elbow.z"]], ex, atol=1e-7)
            for comp, mmm in (("z", "Sx"), ("x", "Sy"), ("y", "Sz")):
                np.testing.assert_allclose(rec.values[:, col[f"j{side}Shoulder.{comp}"]],
                                           q[:, MMM_ARM_JOINTS.index(f"{m}{mmm}_joint")],
                                           atol=1e-7)
        trunk = [col[f"{j}.{c}"] for j in joints[:6] for c in "xyz"]
        assert not rec.values[:, trunk].any()
        assert quaternion_norm_error(rec.meta["segment_orientation"]).max() < 1e-5


def test_ros1_bags_carry_the_glove_csv_counts(small_dir: Path, truth: dict,
                                              grasps: dict) -> None:
    points = subject_calibration("g01", 0)
    np.testing.assert_array_equal(read_two_point_cal(small_dir / "glove_bag" / "g01_right.cal"),
                                  points)
    for a in truth["recordings"]["glove_bag"]:
        (rec,) = read_any(small_dir / a["file"], options={"topic": sensors.RAW_TOPIC})
        gt, g = grasps[a["id"]]
        assert rec.id == a["id"] and rec.joint_names == CYBERGLOVE_SENSORS
        assert rec.units is Units.COUNTS and rec.meta["source_format"] == "rosbag1"
        assert rec.meta["topic"] == sensors.RAW_TOPIC and rec.meta["rate_hz"] == 100.0
        assert rec.n_frames == gt.n_frames == a["n_frames"]
        assert (rec.meta["subject"], rec.meta["task"], rec.meta["object"]) == (
            "g01", g["task"], g["object"])
        assert rec.meta["repetition"] == g["repetition"]
        np.testing.assert_allclose(rec.time, gt.time, atol=1e-9)
        np.testing.assert_array_equal(rec.values, counts_from_angles(gt.values, points))
        (csv,) = read_any(small_dir / g["file"])
        np.testing.assert_array_equal(rec.values, csv.values)


def test_ros2_bags_carry_calibrated_angles(small_dir: Path, truth: dict,
                                           grasps: dict) -> None:
    points = subject_calibration("g02", 0)
    gain, _ = linear_maps_from_two_point(points)
    for a in truth["recordings"]["glove_ros2"]:
        folder = small_dir / a["file"]
        (rec,) = read_any(folder / "metadata.yaml")
        gt, g = grasps[a["id"]]
        assert rec.id == a["id"] and rec.joint_names == CYBERGLOVE_SENSORS
        assert rec.units is Units.RAD and rec.meta["source_format"] == "rosbag2"
        assert rec.meta["storage"] == "mcap" and rec.meta["topic"] == sensors.CALIBRATED_TOPIC
        assert rec.meta["rate_hz"] == 100.0 and rec.n_frames == gt.n_frames
        assert (rec.meta["subject"], rec.meta["task"]) == ("g02", g["task"])
        np.testing.assert_allclose(rec.time, gt.time, atol=1e-9)
        expected = joint_angles_from_two_point(counts_from_angles(gt.values, points), points)
        np.testing.assert_allclose(rec.values, expected, atol=1e-12)
        assert (np.abs(rec.values - gt.values) <= np.abs(gain) / 2 + 1e-9).all()
        (again,) = read_any(folder / f"{folder.name}.mcap", "rosbag2")  # the storage file
        np.testing.assert_array_equal(again.values, rec.values)


def test_manipulation_recordings_start_with_their_grasp_and_move_along_one_direction(small_dir: Path,
                                                                                     truth: dict) -> None:
    from synpipe.io.kinect import read_kinect_hand_csv

    attrs = [a for a in truth["recordings"]["kinect"] if "manipulation" in a]
    assert {a["manipulation"] for a in attrs} == set(sensors.MANIPULATIONS)
    assert {a["task"] for a in attrs} <= set(sensors.MANIPULATION_GRASPS)
    a = attrs[0]
    rec = read_kinect_hand_csv(small_dir / a["file"])[0]
    grasp = read_kinect_hand_csv(small_dir / "kinect" / f"{a['grasp']}.hand.csv")[0]
    assert rec.meta["manipulation"] == a["manipulation"] and rec.meta["grasp"] == a["grasp"]
    start = rec.meta["manipulation_start_s"]
    assert start == pytest.approx(grasp.time[-1], abs=1e-6)
    n0 = grasp.n_frames
    np.testing.assert_allclose(rec.values[:n0], grasp.values, atol=1e-6)  # the same grasp first
    assert rec.n_frames > n0
    # the glove angles of the manipulation phase move along its direction only
    data, full = sensors.kinect_manipulation_one(0, sensors.DemoSize.SMALL, *next(
        (i, s) for i, s in sensors.manipulation_items(sensors.DemoSize.SMALL, 0)
        if f"{s[0]}_{s[1]}_{s[2]}_{s[4]:02d}" == a["grasp"]), a["manipulation"])
    q = full["glove_angles"]
    d = (q[n0:] - q[n0 - 1]).T
    u = np.asarray(truth["model"]["sensors"]["kinect"]["manipulation_directions"][a["manipulation"]])
    resid = d - np.outer(u, u @ d)
    assert np.abs(resid).max() < 1e-9 and np.abs(u @ d).max() > 0.2
