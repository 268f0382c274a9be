"""Legacy MMM XML: real KIT files, writer -> reader round trips, every error path."""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from synpipe.errors import FormatError
from synpipe.io.mmm import (
    MMM_ARM_JOINTS,
    MMM_ARM_LIMITS,
    MMM_JOINT_NAMES,
    is_mmm_joint,
    read_mmm,
    read_mmm_model_limits,
    sniff_mmm,
    write_mmm,
)
from synpipe.io.registry import READERS, SNIFF_BYTES
from synpipe.recording import Recording, Units

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
MOTION = REAL / "mmm" / "language2pose_00001_mmm.xml"
MODEL = REAL / "mmm" / "language2pose_skeleton_mmm_model.xml"
needs_real = pytest.mark.skipif(
    not (MOTION.is_file() and MODEL.is_file()),
    reason=f"real MMM files not found in {REAL / 'mmm'} (../shared/data is absent in a fresh "
    "clone)",
)

JOINTS = ("LSx_joint", "LEx_joint", "RSx_joint")


# --------------------------------------------------------------------------------------------
# helpers


def mmm_text(frames: list[str], *, joints: tuple[str, ...] | None = JOINTS,
             header: str = "", root: str = "MMM") -> str:
    """A legacy MMM file with one motion; ``frames`` are the insides of each MotionFrame."""
    order = ""
    if joints is not None:
        order = ("\t\t<JointOrder>\n"
                 + "".join(f"\t\t\t<Joint name='{j}'/>\n" for j in joints)
                 + "\t\t</JointOrder>\n")
    body = "".join(f"\t\t\t<MotionFrame>{f}</MotionFrame>\n" for f in frames)
    return (f"<?xml version='1.0'?>\n<{root}>\n\t<Motion name='subj'>\n{header}{order}"
            f"\t\t<MotionFrames>\n{body}\t\t</MotionFrames>\n\t</Motion>\n</{root}>\n")


def frame(t: float | str, q: str = "0.1 0.2 0.3", root: bool = True) -> str:
    r = ("<RootPosition>1 2 3</RootPosition><RootRotation>0 0 0.5</RootRotation>"
         if root else "")
    return f"<Timestep>{t}</Timestep>{r}<JointPosition>{q}</JointPosition>"


def good_frames(n: int = 4) -> list[str]:
    return [frame(i / 100) for i in range(n)]


def write(tmp_path: Path, text: str, name: str = "m.xml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def random_recording(rng: np.random.Generator, n: int = 50,
                     joints: tuple[str, ...] = MMM_ARM_JOINTS) -> Recording:
    values = rng.uniform(-1.5, 1.5, (n, len(joints)))
    meta = {
        "subject": "subject_7",
        "height_m": 1.75,
        "mass_kg": 68.5,
        "root_position_mm": rng.uniform(-1000, 1000, (n, 3)).tolist(),
        "root_rotation_rad": rng.uniform(-3, 3, (n, 3)).tolist(),
    }
    return Recording(id="r", joint_names=joints, time=np.arange(n) / 120.0, values=values,
                     meta=meta)


# --------------------------------------------------------------------------------------------
# real files


@needs_real
def test_real_motion_has_44_joints_378_frames_at_100_hz() -> None:
    (rec,) = read_mmm(MOTION)
    assert rec.id == "language2pose_00001_mmm"
    assert rec.n_joints == 44 and rec.n_frames == 378
    assert rec.units is Units.RAD and rec.velocities is None
    np.testing.assert_allclose(np.diff(rec.time), 0.01, atol=1e-9)
    assert rec.time[0] == 0.0 and rec.time[-1] == pytest.approx(3.77)
    assert rec.meta["rate_hz"] == pytest.approx(100.0)
    rex = rec.values[:, rec.joint_names.index("REx_joint")]
    assert rex.min() == pytest.approx(0.305, abs=1e-3)
    assert rex.max() == pytest.approx(0.548, abs=1e-3)
    assert set(MMM_ARM_JOINTS) <= set(rec.joint_names)
    assert not any("Finger" in j for j in rec.joint_names)
    meta = rec.meta
    assert meta["source_format"] == "mmm" and meta["source_file"] == str(MOTION)
    assert meta["motion_name"] == meta["subject"] == "subject_id_4"
    assert meta["model_file"] == "mmm.xml"
    assert meta["height_m"] == 1.82 and meta["mass_kg"] == 100.0
    assert np.shape(meta["root_position_mm"]) == (378, 3)
    assert np.shape(meta["root_rotation_rad"]) == (378, 3)
    assert "task" not in meta and "object" not in meta


@needs_real
def test_real_motion_matches_plain_elementtree_exactly() -> None:
    (rec,) = read_mmm(MOTION)
    motion = ET.parse(MOTION).getroot().find("Motion")
    assert motion is not None
    names = tuple(j.get("name") for j in motion.iter("Joint"))
    frames = motion.findall("MotionFrames/MotionFrame")

    def column(tag: str) -> np.ndarray:
        return np.array([[float(x) for x in (f.findtext(tag) or "").split()] for f in frames])

    assert rec.joint_names == names
    assert np.array_equal(rec.time, column("Timestep")[:, 0])
    assert np.array_equal(rec.values, column("JointPosition"))
    assert np.array_equal(np.array(rec.meta["root_position_mm"]), column("RootPosition"))
    assert np.array_equal(np.array(rec.meta["root_rotation_rad"]), column("RootRotation"))


@needs_real
def test_real_model_limits() -> None:
    limits = read_mmm_model_limits(MODEL)
    assert len(limits) == 95
    for name in MMM_ARM_JOINTS:
        np.testing.assert_allclose(limits[name], MMM_ARM_LIMITS[name], atol=1e-6)
    # the embedded joint names are exactly the model's revolute joints (less its root)
    assert set(limits) - {"root_joint"} == MMM_JOINT_NAMES
    assert all(lo <= hi for lo, hi in limits.values())


@needs_real
def test_real_files_sniff() -> None:
    assert sniff_mmm(MOTION.read_bytes()[:SNIFF_BYTES], MOTION)
    assert not sniff_mmm(MODEL.read_bytes()[:SNIFF_BYTES], MODEL)


@needs_real
def test_real_model_is_not_a_motion() -> None:
    with pytest.raises(FormatError, match=r"mmm_model\.xml:line 3: expected root element <MMM>"
                                          r".*got <Robot>"):
        read_mmm(MODEL)


# --------------------------------------------------------------------------------------------
# constants, sniffing, registry


def test_constants() -> None:
    assert len(MMM_ARM_JOINTS) == 14 and len(set(MMM_ARM_JOINTS)) == 14
    assert MMM_ARM_JOINTS[:3] == ("LSx_joint", "LSy_joint", "LSz_joint")
    assert MMM_ARM_JOINTS[7:] == ("RSx_joint", "RSy_joint", "RSz_joint", "REx_joint",
                                  "REz_joint", "RWx_joint", "RWy_joint")
    assert set(MMM_ARM_LIMITS) == set(MMM_ARM_JOINTS)
    assert all(lo < hi for lo, hi in MMM_ARM_LIMITS.values())
    assert len(MMM_JOINT_NAMES) == 44 + 6 + 44
    assert is_mmm_joint("LSCx_joint") and is_mmm_joint("RightFingerJoint53y_joint")
    assert is_mmm_joint("BPSegment_joint") and is_mmm_joint("LSCsegment_joint")
    assert not is_mmm_joint("LSx") and not is_mmm_joint("LeftFingerJoint99y_joint")


@pytest.mark.parametrize(("head", "expected"), [
    (b"<MMM>", True),
    (b"<?xml version='1.0'?>\n<MMM>\n\t<Motion", True),
    (b"\xef\xbb\xbf<?xml version=\"1.0\" encoding=\"UTF-8\"?>\r\n<!-- by hand -->\n<MMM >", True),
    (b"<!-- a <MMM> in a comment --><Robot>", False),
    (b"<?xml version='1.0'?>\n<Robot Type='x' RootNode='root_joint'>", False),
    (b"<MMMX>", False),
    (b"x <MMM>", False),
    (b"", False),
])
def test_sniff_mmm(head: bytes, expected: bool) -> None:
    assert sniff_mmm(head, Path("whatever.txt")) is expected


def test_registered() -> None:
    spec = READERS["mmm"]
    assert spec.read is read_mmm and spec.sniff is sniff_mmm and spec.suffixes == (".xml",)


# --------------------------------------------------------------------------------------------
# writer -> reader


def test_round_trip(tmp_path: Path) -> None:
    rec = random_recording(np.random.default_rng(1))
    path = tmp_path / "take_01.xml"
    write_mmm(path, rec, task="pour", obj="cup", repetition=3)
    assert sniff_mmm(path.read_bytes()[:SNIFF_BYTES], path)
    (back,) = read_mmm(path)
    assert back.id == "take_01"
    assert back.joint_names == rec.joint_names
    assert np.array_equal(back.time, rec.time)  # time stamps are written in full
    np.testing.assert_allclose(back.values, rec.values, rtol=1e-5, atol=1e-6)
    for key in ("root_position_mm", "root_rotation_rad"):
        np.testing.assert_allclose(back.meta[key], rec.meta[key], rtol=1e-5, atol=1e-6)
    assert back.meta["task"] == "pour" and back.meta["object"] == "cup"
    assert back.meta["repetition"] == 3
    assert back.meta["subject"] == back.meta["motion_name"] == "subject_7"
    assert back.meta["height_m"] == 1.75 and back.meta["mass_kg"] == 68.5
    assert back.meta["rate_hz"] == pytest.approx(120.0)
    assert back.group == "pour"
    assert [p.name for p in tmp_path.iterdir()] == ["take_01.xml"]  # no temporary left


def test_round_trip_across_batches_and_defaults(tmp_path: Path) -> None:
    # more frames than one conversion batch; no root, no task: zeros and meta fallbacks
    rng = np.random.default_rng(2)
    n = 10_007
    rec = Recording(id="long", joint_names=("LSCx_joint", "LeftFingerJoint11y_joint"),
                    time=np.arange(n) / 100.0, values=rng.uniform(-1, 1, (n, 2)),
                    meta={"task": "grasp", "object": "ball & <bat>"})
    path = tmp_path / "long.xml"
    write_mmm(path, rec)
    (back,) = read_mmm(path)
    assert back.n_frames == n
    np.testing.assert_allclose(back.values, rec.values, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(back.time, rec.time, rtol=1e-9)
    assert np.array_equal(np.array(back.meta["root_position_mm"]), np.zeros((n, 3)))
    assert back.meta["subject"] == "long"
    assert back.meta["task"] == "grasp" and back.meta["object"] == "ball & <bat>"
    assert "repetition" not in back.meta and "height_m" not in back.meta


def test_error_frame_index_after_a_batch(tmp_path: Path) -> None:
    frames = good_frames(5000)
    frames[4500] = frame(45.0, "0.1 oops 0.3")
    with pytest.raises(FormatError, match=r":frame 4500: expected a number as value 2 of "
                                          r"<JointPosition>, got 'oops'"):
        read_mmm(write(tmp_path, mmm_text(frames)))


def test_write_replaces_existing_file(tmp_path: Path) -> None:
    path = write(tmp_path, "old contents")
    write_mmm(path, random_recording(np.random.default_rng(3), n=5))
    assert read_mmm(path)[0].n_frames == 5
    assert len(list(tmp_path.iterdir())) == 1


def test_write_rejects_bad_recordings(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    path = tmp_path / "out.xml"
    degrees = Recording(id="d", joint_names=("LSx_joint",), time=np.arange(3.0),
                        values=np.array([[10.0], [90.0], [45.0]]))
    with pytest.raises(FormatError, match=r"^d:frame 0: expected joint angles in rad"):
        write_mmm(path, degrees)
    other = random_recording(rng, joints=("index_mcp",))
    with pytest.raises(FormatError, match=r"expected MMM joint names .*got 'index_mcp'"):
        write_mmm(path, other)
    raw = Recording(id="c", joint_names=("LSx_joint",), time=np.arange(2.0),
                    values=np.ones((2, 1)), units=Units.COUNTS)
    with pytest.raises(FormatError, match=r"expected calibrated joint angles, got raw counts"):
        write_mmm(path, raw)
    short_root = random_recording(rng, n=4).replace(meta={"root_position_mm": [[0, 0, 0]]})
    with pytest.raises(FormatError, match=r"expected meta\['root_position_mm'\] of shape "
                                          r"\(4, 3\), got \(1, 3\)"):
        write_mmm(path, short_root)
    assert list(tmp_path.iterdir()) == []  # nothing written, no temporary left


# --------------------------------------------------------------------------------------------
# reader, valid variants


def test_several_motions_and_object_motion(tmp_path: Path) -> None:
    obj = ("\t<Motion name='cup'>\n\t\t<MotionFrames>\n"
           + "".join(f"\t\t\t<MotionFrame><Timestep>{i}</Timestep><RootPosition>0 0 {i}"
                     "</RootPosition></MotionFrame>\n" for i in range(3))
           + "\t\t</MotionFrames>\n\t</Motion>\n")
    one = mmm_text(good_frames(3))
    motion = one[one.index("\t<Motion"):one.index("</MMM>")]
    text = ("<MMM>\n" + motion + motion.replace("'subj'", "'other'") + obj
            + motion.replace("'subj'", "'other'") + "</MMM>\n")
    recs = read_mmm(write(tmp_path, text, "two.xml"))
    assert [r.id for r in recs] == ["two__subj", "two__other", "two__other_3"]
    assert all(r.meta["object_motions"] == ["cup"] for r in recs)


def test_header_elements_into_meta(tmp_path: Path) -> None:
    header = ("\t\t<Task>screw</Task>\n\t\t<Object>screwdriver</Object>\n"
              "\t\t<Repetition> 2 </Repetition>\n\t\t<Subject>p03</Subject>\n"
              "\t\t<Comments><Text>first try</Text></Comments>\n")
    (rec,) = read_mmm(write(tmp_path, mmm_text(good_frames(), header=header)))
    assert rec.meta["task"] == "screw" and rec.meta["object"] == "screwdriver"
    assert rec.meta["repetition"] == 2 and rec.meta["subject"] == "p03"
    assert rec.meta["motion_name"] == "subj" and rec.meta["comment"] == "first try"
    assert rec.meta["model_file"] is None


def test_values_over_several_lines_and_no_root(tmp_path: Path) -> None:
    frames = [frame(0, "0.1\n 0.2\n\t0.3", root=False), frame(0.5, " 1 2 3 ", root=False)]
    (rec,) = read_mmm(write(tmp_path, mmm_text(frames)))
    assert np.array_equal(rec.values, np.array([[0.1, 0.2, 0.3], [1.0, 2.0, 3.0]]))
    assert "root_position_mm" not in rec.meta
    assert rec.meta["rate_hz"] == 2.0


def test_single_frame(tmp_path: Path) -> None:
    (rec,) = read_mmm(write(tmp_path, mmm_text([frame(0)])))
    assert rec.n_frames == 1 and rec.meta["rate_hz"] is None


# --------------------------------------------------------------------------------------------
# reader, error paths


def test_truncated_xml(tmp_path: Path) -> None:
    text = mmm_text(good_frames(4))
    path = write(tmp_path, text[: text.index("<MotionFrame>", 200) + 40])
    with pytest.raises(FormatError, match=rf"^{re.escape(str(path))}:line \d+: expected "
                                          r"well-formed XML, got (no element found|unclosed "
                                          r"token)"):
        read_mmm(path)


def test_malformed_xml_reports_line(tmp_path: Path) -> None:
    text = mmm_text(good_frames(2)).replace("</Timestep>", "</Timstep>", 1)
    with pytest.raises(FormatError, match=r":line 10: expected well-formed XML, got mismatched "
                                          r"tag"):
        read_mmm(write(tmp_path, text))


def test_empty_file(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match=r":line 1: expected well-formed XML"):
        read_mmm(write(tmp_path, ""))


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match=r"nope\.xml: expected a readable file"):
        read_mmm(tmp_path / "nope.xml")


def test_wrong_value_count_names_the_frame(tmp_path: Path) -> None:
    frames = good_frames(4)
    frames[2] = frame(0.02, "0.1 0.2")
    with pytest.raises(FormatError, match=r":frame 2: expected 3 values in <JointPosition>, "
                                          r"got 2$"):
        read_mmm(write(tmp_path, mmm_text(frames)))


def test_wrong_value_count_in_frame_0(tmp_path: Path) -> None:
    frames = good_frames(4)
    frames[0] = frame(0, "0.1 0.2 0.3 0.4")
    with pytest.raises(FormatError, match=r":frame 0: expected 3 values in <JointPosition>, "
                                          r"got 4$"):
        read_mmm(write(tmp_path, mmm_text(frames)))


def test_wrong_root_value_count(tmp_path: Path) -> None:
    frames = good_frames(3)
    frames[1] = frames[1].replace("<RootPosition>1 2 3<", "<RootPosition>1 2<")
    with pytest.raises(FormatError, match=r":frame 1: expected 3 values in <RootPosition>, "
                                          r"got 2"):
        read_mmm(write(tmp_path, mmm_text(frames)))


def test_non_numeric(tmp_path: Path) -> None:
    frames = good_frames(3)
    frames[1] = frame(0.01, "0.1 abc 0.3")
    with pytest.raises(FormatError, match=r":frame 1: expected a number as value 2 of "
                                          r"<JointPosition>, got 'abc'"):
        read_mmm(write(tmp_path, mmm_text(frames)))


def test_non_numeric_timestep(tmp_path: Path) -> None:
    frames = good_frames(3)
    frames[2] = frame("0,02")
    with pytest.raises(FormatError, match=r":frame 2: expected a number as value 1 of "
                                          r"<Timestep>, got '0,02'"):
        read_mmm(write(tmp_path, mmm_text(frames)))


@pytest.mark.parametrize("bad", ["nan", "NaN", "inf", "-inf", "1e999"])
def test_nan_and_inf(tmp_path: Path, bad: str) -> None:
    frames = good_frames(3)
    frames[1] = frame(0.01, f"0.1 0.2 {bad}")
    with pytest.raises(FormatError, match=r":frame 1: expected a finite value for RSx_joint, "
                                          r"got (nan|-?inf)"):
        read_mmm(write(tmp_path, mmm_text(frames)))


def test_nan_root_position(tmp_path: Path) -> None:
    frames = good_frames(3)
    frames[2] = frames[2].replace("<RootPosition>1 2 3<", "<RootPosition>1 nan 3<")
    with pytest.raises(FormatError, match=r":frame 2: expected finite values in <RootPosition>, "
                                          r"got nan as value 2"):
        read_mmm(write(tmp_path, mmm_text(frames)))


def test_missing_timestep(tmp_path: Path) -> None:
    frames = good_frames(3)
    frames[1] = "<JointPosition>0 0 0</JointPosition>"
    with pytest.raises(FormatError, match=r":frame 1: expected one <Timestep>, got none"):
        read_mmm(write(tmp_path, mmm_text(frames)))


def test_empty_timestep(tmp_path: Path) -> None:
    frames = good_frames(3)
    frames[1] = frame("")
    with pytest.raises(FormatError, match=r":frame 1: expected 1 value in <Timestep>, got 0"):
        read_mmm(write(tmp_path, mmm_text(frames)))


def test_missing_and_doubled_joint_position(tmp_path: Path) -> None:
    frames = good_frames(3)
    frames[2] = "<Timestep>0.02</Timestep>"
    with pytest.raises(FormatError, match=r":frame 2: expected one <JointPosition>, got none"):
        read_mmm(write(tmp_path, mmm_text(frames, joints=JOINTS)))
    frames[2] = frame(0.02) + "<JointPosition>0 0 0</JointPosition>"
    with pytest.raises(FormatError, match=r":frame 2: expected one <JointPosition>, got 2"):
        read_mmm(write(tmp_path, mmm_text(frames)))


def test_root_elements_must_be_in_every_frame(tmp_path: Path) -> None:
    frames = good_frames(3)
    frames[1] = frame(0.01, root=False)
    with pytest.raises(FormatError, match=r":frame 1: expected one <RootPosition> as in frame 0, "
                                          r"got none"):
        read_mmm(write(tmp_path, mmm_text(frames)))
    frames = [frame(0, root=False), frame(0.01)]
    with pytest.raises(FormatError, match=r":frame 1: expected no <RootPosition> as in frame 0, "
                                          r"got one"):
        read_mmm(write(tmp_path, mmm_text(frames)))


@pytest.mark.parametrize(("times", "frame_no"), [((0, 0.01, 0.01, 0.03), 2),
                                                 ((0, 0.02, 0.01, 0.03), 2),
                                                 ((0.5, 0.1, 0.2, 0.3), 1)])
def test_non_increasing_time(tmp_path: Path, times: tuple[float, ...], frame_no: int) -> None:
    frames = [frame(t) for t in times]
    with pytest.raises(FormatError, match=rf":frame {frame_no}: expected increasing time "
                                          r"stamps, got"):
        read_mmm(write(tmp_path, mmm_text(frames)))


def test_unknown_joint(tmp_path: Path) -> None:
    path = write(tmp_path, mmm_text(good_frames(), joints=("LSx_joint", "Foo_joint", "RSx_joint")))
    with pytest.raises(FormatError, match=rf"^{re.escape(str(path))}:line 6: expected an MMM "
                                          r"joint name .*got 'Foo_joint'$"):
        read_mmm(path)


def test_joint_without_name(tmp_path: Path) -> None:
    text = mmm_text(good_frames()).replace("<Joint name='LEx_joint'/>", "<Joint/>")
    with pytest.raises(FormatError, match=r":line 6: expected an MMM joint name .*got None"):
        read_mmm(write(tmp_path, text))


def test_duplicate_and_empty_joint_order(tmp_path: Path) -> None:
    path = write(tmp_path, mmm_text(good_frames(), joints=("LSx_joint", "LSx_joint", "REx_joint")))
    with pytest.raises(FormatError, match=r":line 4: expected unique joint names in "
                                          r"<JointOrder>, got 'LSx_joint' twice"):
        read_mmm(path)
    with pytest.raises(FormatError, match=r":line 4: expected at least one <Joint> in "
                                          r"<JointOrder> of motion 'subj', got none"):
        read_mmm(write(tmp_path, mmm_text(good_frames(), joints=())))


def test_degrees(tmp_path: Path) -> None:
    frames = [frame(0, "10 45 90"), frame(0.01, "11 46 91")]
    with pytest.raises(FormatError, match=r":frame 0: expected joint angles in rad "
                                          r"\(\|angle\| <= 6\.78\), got 10 for LSx_joint "
                                          r"\(degrees\?\)"):
        read_mmm(write(tmp_path, mmm_text(frames)))


def test_missing_joint_order(tmp_path: Path) -> None:
    frames = [f"<Timestep>{i}</Timestep><RootPosition>0 0 0</RootPosition>" for i in range(3)]
    with pytest.raises(FormatError, match=r":line 4: expected a <JointOrder> before the "
                                          r"<MotionFrames> of motion 'subj', got none"):
        read_mmm(write(tmp_path, mmm_text(frames, joints=None)))


def test_joint_positions_without_joint_order(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match=r":frame 0: expected a <JointOrder> before the "
                                          r"<MotionFrames> of motion 'subj', got none"):
        read_mmm(write(tmp_path, mmm_text(good_frames(), joints=None)))


def test_second_joint_order(tmp_path: Path) -> None:
    text = mmm_text(good_frames())
    order = text[text.index("\t\t<JointOrder>"):text.index("\t\t<MotionFrames>")]
    text = text.replace(order, order + order)
    with pytest.raises(FormatError, match=r":line 9: expected one <JointOrder> in motion "
                                          r"'subj', got a second one"):
        read_mmm(write(tmp_path, text))


def test_non_mmm_root(tmp_path: Path) -> None:
    path = write(tmp_path, mmm_text(good_frames(), root="Robot"))
    with pytest.raises(FormatError, match=r":line 2: expected root element <MMM> \(an MMM "
                                          r"motion\), got <Robot>$"):
        read_mmm(path)


def test_no_motion(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match=r":line 1: expected a <Motion> with <JointOrder> and "
                                          r"<MotionFrames> in <MMM>, got 0 <Motion> without"):
        read_mmm(write(tmp_path, "<MMM>\n</MMM>\n"))


def test_mmm2_sensor_layout(tmp_path: Path) -> None:
    text = ("<MMM version='2.0'>\n<Motion name='s' synchronized='true'>\n<Sensors>\n"
            "<Sensor type='Kinematic'/>\n</Sensors>\n</Motion>\n</MMM>\n")
    with pytest.raises(FormatError, match=r":line 3: expected the legacy MMM layout .*got the "
                                          r"MMM 2\.0 <Sensors> layout"):
        read_mmm(write(tmp_path, text))


def test_bad_header_numbers(tmp_path: Path) -> None:
    header = ("\t\t<ModelProcessorConfig type='Winter'>\n\t\t\t<Height>tall</Height>\n"
              "\t\t</ModelProcessorConfig>\n")
    with pytest.raises(FormatError, match=r":line 5: expected a finite number in <Height>, "
                                          r"got 'tall'"):
        read_mmm(write(tmp_path, mmm_text(good_frames(), header=header)))
    with pytest.raises(FormatError, match=r":line 4: expected an integer in <Repetition>, "
                                          r"got 'two'"):
        read_mmm(write(tmp_path, mmm_text(good_frames(),
                                          header="\t\t<Repetition>two</Repetition>\n")))


# --------------------------------------------------------------------------------------------
# reference model


def model_text(nodes: str, root: str = "Robot") -> str:
    return f"<?xml version='1.0'?>\n<{root} RootNode='root_joint'>\n{nodes}</{root}>\n"


def node(name: str, lo: str, hi: str, units: str = "radian", kind: str = "revolute") -> str:
    return (f"\t<RobotNode name='{name}'>\n\t\t<Joint type='{kind}'>\n"
            f"\t\t\t<limits lo='{lo}' hi='{hi}' units='{units}'/>\n\t\t</Joint>\n"
            "\t</RobotNode>\n")


def test_model_limits_units_and_kinds(tmp_path: Path) -> None:
    nodes = (node("LSx_joint", "-70", "190", units="degree")
             + node("LEx_joint", "0", "2.5")
             + node("BPSegment_joint", "0", "40", units="mm", kind="prismatic")
             + "\t<RobotNode name='free_joint'><Joint type='revolute'/></RobotNode>\n")
    limits = read_mmm_model_limits(write(tmp_path, model_text(nodes)))
    assert list(limits) == ["LSx_joint", "LEx_joint", "free_joint"]
    assert limits["LSx_joint"] == pytest.approx((math.radians(-70), math.radians(190)))
    assert limits["LEx_joint"] == (0.0, 2.5)
    assert limits["free_joint"] == (-math.inf, math.inf)


def test_model_limits_errors(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match=r":line 2: expected root element <Robot> \(an MMM "
                                          r"model\), got <MMM>"):
        read_mmm_model_limits(write(tmp_path, mmm_text(good_frames())))
    with pytest.raises(FormatError, match=r":line 3: expected numeric limits lo, hi, got 'x', "
                                          r"'1' \(joint 'LEx_joint'\)"):
        read_mmm_model_limits(write(tmp_path, model_text(node("LEx_joint", "x", "1"))))
    with pytest.raises(FormatError, match=r":line 3: expected limits in radian or degree, got "
                                          r"units='grad'"):
        read_mmm_model_limits(write(tmp_path, model_text(node("LEx_joint", "0", "1", "grad"))))
    with pytest.raises(FormatError, match=r":line 3: expected lo <= hi, got lo=2, hi=1"):
        read_mmm_model_limits(write(tmp_path, model_text(node("LEx_joint", "2", "1"))))
    with pytest.raises(FormatError, match=r":line \d+: expected well-formed XML"):
        read_mmm_model_limits(write(tmp_path, model_text(node("LEx_joint", "0", "1"))[:-12]))


# --------------------------------------------------------------------------------------------
# the fast path for regular files (_regular_frames) against the stream


def _stream_only(path: Path, monkeypatch: pytest.MonkeyPatch) -> list[Recording] | str:
    """read_mmm with the fast path off: what the stream alone reads (or the error it raises)."""
    import synpipe.io.mmm as mmm

    with monkeypatch.context() as m:
        m.setattr(mmm, "_regular_frames", lambda fh: None)
        try:
            return read_mmm(path)
        except FormatError as err:
            return str(err)


def _took_fast_path(path: Path) -> bool:
    import synpipe.io.mmm as mmm

    with open(path, "rb") as fh:
        return mmm._regular_frames(fh) is not None


def _same(a: list[Recording] | str, b: list[Recording] | str) -> None:
    if isinstance(a, str) or isinstance(b, str):
        assert a == b
        return
    assert [r.id for r in a] == [r.id for r in b]
    for x, y in zip(a, b, strict=True):
        assert x.joint_names == y.joint_names
        assert np.array_equal(x.time, y.time) and np.array_equal(x.values, y.values)
        assert x.meta.keys() == y.meta.keys()
        for k, v in x.meta.items():
            assert np.array_equal(v, y.meta[k]) if isinstance(v, np.ndarray) else v == y.meta[k], k


def _read(path: Path) -> list[Recording] | str:
    try:
        return read_mmm(path)
    except FormatError as err:
        return str(err)


@needs_real
def test_real_motion_takes_the_fast_path_and_reads_as_the_stream(monkeypatch: pytest.MonkeyPatch) -> None:
    assert _took_fast_path(MOTION)
    _same(_read(MOTION), _stream_only(MOTION, monkeypatch))


def test_demo_motions_take_the_fast_path_and_read_as_the_stream(small_demo_corpus: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    files = sorted((small_demo_corpus / "bimanual").glob("*.xml"))
    assert files
    for path in files:
        assert _took_fast_path(path), path
        _same(_read(path), _stream_only(path, monkeypatch))


@pytest.mark.parametrize("case", [
    "comment", "cdata", "entity", "attribute", "later_frame_reordered", "extra_child_later",
    "self_closing_frames", "second_motion_objects", "processing_instruction", "latin1"])
def test_irregular_files_read_as_the_stream(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            case: str) -> None:
    """Files the fast path must not take, or must take exactly as the stream: the same
    recordings, or the same error line."""
    frames = good_frames()
    text = mmm_text(frames)
    fast = False
    if case == "comment":
        text = text.replace("<MotionFrame><Timestep>0.01", "<MotionFrame><!-- x --><Timestep>0.01")
    elif case == "cdata":
        text = text.replace("<JointPosition>0.1 0.2 0.3</JointPosition>",
                            "<JointPosition><![CDATA[0.1 0.2 0.3]]></JointPosition>", 1)
    elif case == "entity":
        text = text.replace("<Timestep>0.01", "<Timestep>&#48;.01", 1)
    elif case == "attribute":
        text = text.replace("<JointPosition>", "<JointPosition unit='rad'>", 1)
    elif case == "later_frame_reordered":
        frames[2] = "<JointPosition>0.1 0.2 0.3</JointPosition><Timestep>0.03</Timestep>"
        text = mmm_text(frames)
    elif case == "extra_child_later":
        frames[2] = frames[2] + "<JointVelocity>0 0 0</JointVelocity>"
        text = mmm_text(frames)
    elif case == "self_closing_frames":
        text = re.sub(r"<MotionFrames>.*</MotionFrames>", "<MotionFrames/>", text, flags=re.S)
    elif case == "second_motion_objects":  # an object's root trajectory: no JointOrder, no angles
        obj = ("\t<Motion name='cup'>\n\t\t<MotionFrames>\n" + "".join(
            f"\t\t\t<MotionFrame><Timestep>{0.01 * i}</Timestep><RootPosition>1 2 3</RootPosition>"
            "</MotionFrame>\n" for i in range(3)) + "\t\t</MotionFrames>\n\t</Motion>\n")
        text = text.replace("</MMM>", obj + "</MMM>")
        fast = True
    elif case == "processing_instruction":
        text = text.replace("<MMM>", "<?render fast?>\n<MMM>")
    elif case == "latin1":
        text = text.replace("<?xml version='1.0'?>", "<?xml version='1.0' encoding='ISO-8859-1'?>")
    path = write(tmp_path, text)
    assert _took_fast_path(path) is fast, case
    _same(_read(path), _stream_only(path, monkeypatch))


@pytest.mark.parametrize("bad", ["nan_value", "short_row", "missing_timestep", "angles_in_object",
                                 "bad_joint", "truncated"])
def test_bad_files_name_the_stream_s_line_and_frame(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                    bad: str) -> None:
    """A regular-looking file with a problem: the fast path hands it to the stream, whose
    message (line, frame) the user gets."""
    frames = good_frames()
    text = mmm_text(frames)
    if bad == "nan_value":
        frames[2] = frame(0.03, "0.1 nan 0.3")
    elif bad == "short_row":
        frames[1] = frame(0.02, "0.1 0.2")
    elif bad == "missing_timestep":
        frames = [f.replace("<Timestep>0.01</Timestep>", "") for f in frames]
    elif bad == "angles_in_object":
        text = mmm_text(frames, joints=None)
    elif bad == "bad_joint":
        text = mmm_text(frames).replace("RSx_joint", "RSq_joint")
    if bad not in ("angles_in_object", "bad_joint"):
        text = mmm_text(frames)
    if bad == "truncated":
        text = text[: len(text) // 2]
    path = write(tmp_path, text)
    got = _read(path)
    assert isinstance(got, str) and got.startswith(str(path)), got
    assert got == _stream_only(path, monkeypatch)
