"""MMM 2.0 (sensor plug-in) layout: writer -> reader round trips, files written by hand after
the MMMCore documentation, the dispatch from read_mmm, every error path."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from synpipe.errors import FormatError
from synpipe.io.mmm import MMM_ARM_JOINTS, read_mmm, write_mmm
from synpipe.io.mmm_sensors import ObjectMotion, read_mmm_sensor_layout, write_mmm_sensor_layout
from synpipe.io.registry import read_any, sniff_format
from synpipe.io.store import read_recordings, write_recordings
from synpipe.recording import Recording, Units

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
MOTION = REAL / "mmm" / "language2pose_00001_mmm.xml"
needs_real = pytest.mark.skipif(
    not MOTION.is_file(),
    reason=f"real MMM motion not found in {REAL / 'mmm'} (../shared/data is absent in a fresh "
    "clone)",
)
HAND = ("RightFingerJoint11y_joint", "RightFingerJoint12y_joint", "RightFingerJoint13y_joint")


def random_recording(rng: np.random.Generator, n: int = 40, joints: tuple[str, ...] = MMM_ARM_JOINTS,
                     subject: str = "subject_7", root: bool = True) -> Recording:
    meta: dict = {"subject": subject, "height_m": 1.75, "mass_kg": 68.5, "task": "pour",
                  "object": "cup", "repetition": 3, "model_file": "../Model/Winter/mmm.xml"}
    if root:
        meta["root_position_mm"] = rng.uniform(-1000, 1000, (n, 3))
        meta["root_rotation_rad"] = rng.uniform(-3, 3, (n, 3))
    return Recording(id="r", joint_names=joints, time=np.arange(n) / 120.0 + 0.5,
                     values=rng.uniform(-1.5, 1.5, (n, len(joints))), meta=meta)


def cup(n: int = 40, rng: np.random.Generator | None = None) -> ObjectMotion:
    rng = rng or np.random.default_rng(5)
    return ObjectMotion("cup", np.arange(n) / 120.0 + 0.5, rng.normal(0, 300, (n, 3)),
                        rng.normal(0, 1, (n, 3)), "objects/cup.xml")


def write(tmp_path: Path, text: str, name: str = "m.xml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


# A file written the way the MMMCore documentation shows it (mmm.humanoids.kit.edu,
# "MMM Data Format" and "MMM Sensor Plug-ins"): double quotes, no version attributes on the
# sensors, a MoCapMarker sensor, an object with markers only.
DOC_FILE = """<?xml version="1.0" encoding="UTF-8"?>
<MMM version="2.0">
  <Motion name="ExampleMotion">
    <Model path="../Model/Winter/mmm.xml">
      <ModelProcessorConfig type="Winter">
        <Height>1.7</Height>
        <Mass>75</Mass>
      </ModelProcessorConfig>
    </Model>
    <Sensors>
      <Sensor type="MoCapMarker">
        <Configuration/>
        <Data>
          <Measurement timestep="0">
            <MarkerPosition name="C7">-90.1671 305.29 1562.98</MarkerPosition>
            <MarkerPosition>-98.1 300.2 1500.5</MarkerPosition>
          </Measurement>
        </Data>
      </Sensor>
      <Sensor type="Kinematic">
        <Configuration>
          <Joint name="BLNx_joint"/>
          <Joint name="BLNy_joint"/>
          <Joint name="BLNz_joint"/>
          <Joint name="BPx_joint"/>
        </Configuration>
        <Data>
          <Measurement timestep="0">
            <JointPosition>-0.473327 -0.205552 0.129906 -0.269275</JointPosition>
          </Measurement>
          <Measurement timestep="0.01">
            <JointPosition>-0.479974 -0.169804 0.129084 -0.231622</JointPosition>
          </Measurement>
        </Data>
      </Sensor>
      <Sensor type="ModelPose">
        <Configuration/>
        <Data>
          <Measurement timestep="0">
            <RootPosition>-207.544 310.945 985.613</RootPosition>
            <RootRotation>0.142681 0.0206156 1.60173</RootRotation>
          </Measurement>
          <Measurement timestep="0.01">
            <RootPosition>-207.086 310.998 985.213</RootPosition>
            <RootRotation>0.126483 0.0202315 1.60235</RootRotation>
          </Measurement>
        </Data>
      </Sensor>
    </Sensors>
  </Motion>
  <Motion name="kitchen_sideboard" type="object" synchronized="true">
    <Model path="kitchen_sideboard.xml"/>
    <Sensors>
      <Sensor type="MoCapMarker" version="1.0"><Configuration/><Data>
        <Measurement timestep="0"><MarkerPosition name="ks1">1 2 3</MarkerPosition></Measurement>
      </Data></Sensor>
    </Sensors>
  </Motion>
</MMM>
"""


# --------------------------------------------------------------------------------------------
# round trips


def test_round_trip_exact(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    rec = random_recording(rng)
    written = cup(rng=rng)
    path = tmp_path / "take_01.xml"
    write_mmm_sensor_layout(path, rec, objects=[written])
    assert sniff_format(path) == "mmm"
    (back,) = read_any(path)
    assert back.id == "take_01" and back.joint_names == rec.joint_names
    assert back.units is Units.RAD and back.velocities is None
    assert np.array_equal(back.values, rec.values) and np.array_equal(back.time, rec.time)
    meta = back.meta
    for key in ("root_position_mm", "root_rotation_rad"):
        assert np.array_equal(meta[key], rec.meta[key])
    assert meta["source_format"] == "mmm" and meta["mmm_layout"] == "sensors"
    assert meta["motion_name"] == meta["subject"] == "subject_7"
    assert meta["model_file"] == "../Model/Winter/mmm.xml"
    assert (meta["height_m"], meta["mass_kg"]) == (1.75, 68.5)
    assert (meta["task"], meta["object"], meta["repetition"]) == ("pour", "cup", 3)
    assert meta["rate_hz"] == pytest.approx(120.0)
    assert meta["object_motions"] == ["cup"]
    (traj,) = meta["object_trajectories"]
    obj = ObjectMotion.from_meta(traj)
    assert obj.name == "cup" and obj.model_file == "objects/cup.xml"
    assert np.array_equal(obj.time, written.time)
    assert np.array_equal(obj.root_position_mm, written.root_position_mm)
    assert np.array_equal(obj.root_rotation_rad, written.root_rotation_rad)
    # read, written again (objects from the metadata): the same file
    again = tmp_path / "again.xml"
    write_mmm_sensor_layout(again, back)
    assert again.read_text() == path.read_text()


def test_round_trip_through_the_store(tmp_path: Path) -> None:
    rec = random_recording(np.random.default_rng(2))
    path = tmp_path / "s.xml"
    write_mmm_sensor_layout(path, rec, objects=[cup()])
    recs = read_mmm(path)
    write_recordings(tmp_path / "r.h5", recs)
    (back,) = read_recordings(tmp_path / "r.h5")
    assert np.array_equal(back.values, rec.values)
    assert back.meta["object_motions"] == ["cup"]
    assert np.array_equal(back.meta["root_position_mm"], rec.meta["root_position_mm"])
    out = tmp_path / "from_store.xml"
    write_mmm_sensor_layout(out, back)
    assert out.read_text() == path.read_text()


def test_several_subjects_and_objects(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    a = random_recording(rng, subject="left_person")
    b = random_recording(rng, n=25, joints=("LSx_joint", *HAND), subject="right_person",
                         root=False)
    still = ObjectMotion("table", np.empty(0), np.empty((0, 3)), np.empty((0, 3)))
    path = tmp_path / "pair.xml"
    write_mmm_sensor_layout(path, [a, b], objects=[cup(), still])
    recs = read_mmm(path)
    assert [r.id for r in recs] == ["pair__left_person", "pair__right_person"]
    assert recs[1].joint_names == ("LSx_joint", *HAND) and recs[1].n_frames == 25
    assert "root_position_mm" not in recs[1].meta
    for r in recs:
        assert r.meta["object_motions"] == ["cup", "table"]
        assert [o["name"] for o in r.meta["object_trajectories"]] == ["cup", "table"]
        assert r.meta["object_trajectories"][1]["time_s"] == []
    with pytest.raises(FormatError, match=r"expected one motion per subject name, got "
                                          r"'left_person' twice"):
        write_mmm_sensor_layout(tmp_path / "dup.xml", [a, a])


def test_hand_written_file_after_the_documentation(tmp_path: Path) -> None:
    (rec,) = read_mmm(write(tmp_path, DOC_FILE, "example.xml"))
    assert rec.joint_names == ("BLNx_joint", "BLNy_joint", "BLNz_joint", "BPx_joint")
    assert np.array_equal(rec.time, [0.0, 0.01])
    assert rec.values[1, 3] == -0.231622
    assert np.array_equal(rec.meta["root_position_mm"][0], [-207.544, 310.945, 985.613])
    assert rec.meta["motion_name"] == "ExampleMotion" and rec.meta["height_m"] == 1.7
    assert rec.meta["object_motions"] == ["kitchen_sideboard"]
    (obj,) = rec.meta["object_trajectories"]
    assert obj["model_file"] == "kitchen_sideboard.xml" and obj["time_s"] == []


def test_kinematic_sensors_of_body_and_hand_are_joined(tmp_path: Path) -> None:
    body = random_recording(np.random.default_rng(4), n=6, root=False)
    path = tmp_path / "body.xml"
    write_mmm_sensor_layout(path, body)
    hand = ("<Sensor type='Kinematic' name='right hand'><Configuration>"
            + "".join(f"<Joint name='{j}'/>" for j in HAND) + "</Configuration><Data>"
            + "".join(f"<Measurement timestep='{t!r}'><JointPosition>0.1 0.2 {i / 10}"
                      "</JointPosition><JointVelocity>0 0 0</JointVelocity></Measurement>"
                      for i, t in enumerate(body.time.tolist()))
            + "</Data></Sensor>")
    text = path.read_text().replace("</Sensors>", hand + "</Sensors>")
    (rec,) = read_mmm(write(tmp_path, text, "both.xml"))
    assert rec.joint_names == (*MMM_ARM_JOINTS, *HAND)
    assert np.array_equal(rec.values[:, :14], body.values)
    assert np.array_equal(rec.values[:, 16], np.arange(6) / 10)


def test_empty_kinematic_sensor_and_legacy_error_kept(tmp_path: Path) -> None:
    text = ("<MMM version='2.0'>\n<Motion name='s' synchronized='true'>\n<Sensors>\n"
            "<Sensor type='Kinematic'/>\n</Sensors>\n</Motion>\n</MMM>\n")
    with pytest.raises(FormatError, match=r":line 3: expected the legacy MMM layout .*got the "
                                          r"MMM 2\.0 <Sensors> layout with none in motion\(s\) "
                                          r"'s'"):
        read_mmm(write(tmp_path, text))
    with pytest.raises(FormatError, match=r":line 1: expected a <Motion> with a Kinematic sensor "
                                          r"in <MMM>, got 1 <Motion> without"):
        read_mmm_sensor_layout(write(tmp_path, "<MMM><Motion name='x'/></MMM>"))


def test_legacy_files_still_go_the_legacy_way(tmp_path: Path) -> None:
    rec = random_recording(np.random.default_rng(6), n=5)
    path = tmp_path / "legacy.xml"
    write_mmm(path, rec)
    (back,) = read_mmm(path)
    assert "mmm_layout" not in back.meta
    np.testing.assert_allclose(back.values, rec.values, atol=1e-5)


def test_large_file_streams(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    rec = random_recording(rng, n=10_000)  # more than one batch of measurements
    path = tmp_path / "long.xml"
    write_mmm_sensor_layout(path, rec, objects=[cup(10_000, rng)])
    (back,) = read_mmm(path)
    assert np.array_equal(back.values, rec.values)
    assert np.array_equal(back.meta["root_rotation_rad"], rec.meta["root_rotation_rad"])
    assert len(back.meta["object_trajectories"][0]["time_s"]) == 10_000


@needs_real
def test_real_motion_converted_reads_back_the_same(tmp_path: Path) -> None:
    (legacy,) = read_mmm(MOTION)
    path = tmp_path / "00001_sensors.xml"
    write_mmm_sensor_layout(path, legacy)
    assert sniff_format(path) == "mmm"
    (conv,) = read_mmm(path)
    assert conv.joint_names == legacy.joint_names and conv.n_frames == 378
    assert np.array_equal(conv.values, legacy.values) and np.array_equal(conv.time, legacy.time)
    assert np.array_equal(conv.meta["root_position_mm"], legacy.meta["root_position_mm"])
    for key in ("subject", "motion_name", "height_m", "mass_kg", "model_file", "rate_hz"):
        assert conv.meta[key] == legacy.meta[key]


# --------------------------------------------------------------------------------------------
# writer errors


def test_writer_errors(tmp_path: Path) -> None:
    rng = np.random.default_rng(8)
    rec = random_recording(rng, n=5)
    out = tmp_path / "x.xml"
    bad = rec.replace(joint_names=("LSx_joint", *MMM_ARM_JOINTS[1:-1], "wrist"))
    with pytest.raises(FormatError, match=r"expected MMM joint names \(e\.g\. LSx_joint\), got "
                                          r"'wrist'"):
        write_mmm_sensor_layout(out, bad)
    with pytest.raises(FormatError, match=r"expected calibrated joint angles, got raw counts"):
        write_mmm_sensor_layout(out, rec.replace(units=Units.COUNTS))
    with pytest.raises(FormatError, match=r"expected joint angles in rad"):
        write_mmm_sensor_layout(out, rec.replace(values=rec.values * 57.3))
    with pytest.raises(FormatError, match=r"expected meta\['root_position_mm'\] of shape \(5, 3\)"):
        write_mmm_sensor_layout(out, rec.replace(meta={**rec.meta, "root_position_mm": [[0, 0,
                                                                                          0]]}))
    with pytest.raises(FormatError, match=r"expected at least one recording to write, got none"):
        write_mmm_sensor_layout(out, [])
    broken = ObjectMotion("box", np.arange(3.0), np.zeros((2, 3)), np.zeros((3, 3)))
    with pytest.raises(FormatError, match=r"expected object 'box' with time \(n,\) and root "
                                          r"arrays \(n, 3\), got \(3,\), \(2, 3\), \(3, 3\)"):
        write_mmm_sensor_layout(out, rec, objects=[broken])
    back = ObjectMotion("box", np.array([0.0, 1.0, 0.5]), np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(FormatError, match=r"expected increasing time of object 'box'"):
        write_mmm_sensor_layout(out, rec, objects=[back])
    nan = ObjectMotion("box", np.arange(3.0), np.full((3, 3), np.nan), np.zeros((3, 3)))
    with pytest.raises(FormatError, match=r"expected finite trajectory of object 'box'"):
        write_mmm_sensor_layout(out, rec, objects=[nan])
    assert not out.exists()


# --------------------------------------------------------------------------------------------
# reader errors


@pytest.fixture(scope="module")
def good_text(tmp_path_factory: pytest.TempPathFactory) -> str:
    rng = np.random.default_rng(9)
    n = 8
    rec = Recording(id="m", joint_names=MMM_ARM_JOINTS, time=np.arange(n) / 100.0,
                    values=rng.uniform(-1.0, 1.0, (n, 14)),
                    meta={"subject": "s01", "root_position_mm": rng.uniform(-9, 9, (n, 3)),
                          "root_rotation_rad": rng.uniform(-3, 3, (n, 3))})
    path = tmp_path_factory.mktemp("mmm2") / "good.xml"
    write_mmm_sensor_layout(path, rec)
    return path.read_text()


def _kin(text: str) -> int:
    return text.index("type='Kinematic'")


def _nth_text(text: str, tag: str, nth: int, start: int = 0) -> tuple[int, int]:
    a = start
    for _ in range(nth + 1):
        a = text.index(f"<{tag}>", a) + len(tag) + 2
    return a, text.index(f"</{tag}>", a)


def _edit(text: str, tag: str, nth: int, new: str, start: int = 0) -> str:
    a, b = _nth_text(text, tag, nth, start)
    return text[:a] + new + text[b:]


def _kin_values(text: str, nth: int, edit: object) -> str:
    a, b = _nth_text(text, "JointPosition", nth)
    values = text[a:b].split()
    return text[:a] + " ".join(edit(values)) + text[b:]  # type: ignore[operator]


CASES: list[tuple[str, object, str]] = [
    ("truncated", lambda t: t[: len(t) // 2], r":line \d+: expected well-formed XML, got "),
    ("not well formed", lambda t: t.replace("</Data>", "</Dta>", 1),
     r":line 41: expected well-formed XML, got mismatched tag"),
    ("value missing", lambda t: _kin_values(t, 3, lambda v: v[:-1]),
     r":line \d+: expected 14 values in <JointPosition> of the Kinematic sensor of motion 's01', "
     r"got 13 \(measurement 3\)"),
    ("empty values", lambda t: _edit(t, "JointPosition", 0, ""),
     r"expected 14 values in <JointPosition> .*got 0 \(measurement 0\)"),
    ("word", lambda t: _kin_values(t, 2, lambda v: [*v[:5], "1_0", *v[6:]]),
     r"expected a number as value 6 of <JointPosition> .*got '1_0' \(measurement 2\)"),
    ("nan", lambda t: _kin_values(t, 6, lambda v: [*v[:13], "nan"]),
     r"expected finite values in <JointPosition> of the Kinematic sensor of motion 's01', got "
     r"nan as value 14 \(measurement 6\)"),
    ("inf root", lambda t: _edit(t, "RootRotation", 4, "0 -inf 0"),
     r"expected finite values in <RootRotation> of the ModelPose sensor .*got -inf as value 2 "
     r"\(measurement 4\)"),
    ("root short", lambda t: _edit(t, "RootPosition", 2, "1 2"),
     r"expected 3 values in <RootPosition> of the ModelPose sensor of motion 's01', got 2"),
    ("degrees", lambda t: _kin_values(t, 1, lambda v: ["-95", *v[1:]]),
     r"expected joint angles in rad \(\|angle\| <= 6\.78\) in the Kinematic sensor of motion "
     r"'s01', got -95 for LSx_joint \(degrees\?\) \(measurement 1\)"),
    ("time back", lambda t: t[:_kin(t)] + t[_kin(t):].replace("timestep='0.05'",
                                                              "timestep='0.01'", 1),
     r"expected increasing time steps in the Kinematic sensor of motion 's01', got 0\.01 s "
     r"after 0\.04 s \(measurement 5\)"),
    ("time twice", lambda t: t[:_kin(t)] + t[_kin(t):].replace("timestep='0.02'",
                                                               "timestep='0.01'", 1),
     r"got 0\.01 s after 0\.01 s \(measurement 2\)"),
    ("time word", lambda t: t.replace("timestep='0.03'", "timestep='soon'", 1),
     r"expected a finite number as timestep of <Measurement> in the ModelPose sensor .*got "
     r"'soon' \(measurement 3\)"),
    ("time nan", lambda t: t[:_kin(t)] + t[_kin(t):].replace("timestep='0.03'", "timestep='nan'",
                                                             1),
     r"expected a finite number as timestep .* got 'nan' \(measurement 3\)"),
    ("no timestep", lambda t: t.replace("<Measurement timestep='0.0'>", "<Measurement>", 1),
     r":line 9: expected a timestep attribute in <Measurement> of the ModelPose sensor of "
     r"motion 's01', got none \(measurement 0\)"),
    ("unknown joint", lambda t: t.replace('"LWy_joint"', '"LWrist_joint"'),
     r":line \d+: expected an MMM joint name \(e\.g\. LSx_joint\) in <Configuration> of the "
     r"Kinematic sensor of motion 's01', got 'LWrist_joint'"),
    ("nameless joint", lambda t: t.replace('name="LWy_joint"', 'id="LWy_joint"'),
     r"expected an MMM joint name .*got None"),
    ("joint twice", lambda t: t.replace('"LWy_joint"', '"LSx_joint"'),
     r":line \d+: expected unique joint names in motion 's01', got 'LSx_joint' twice"),
    ("no type", lambda t: t.replace("<Sensor type='Kinematic'", "<Sensor"),
     r":line \d+: expected a type attribute in <Sensor> of motion 's01', got none"),
    ("no joints", lambda t: re.sub(r"<Joint name=[^>]*/>\s*", "", t),
     r":line \d+: expected a <Configuration> with at least one <Joint> in the Kinematic sensor "
     r"of motion 's01', got none"),
    ("no data", lambda t: t[:_kin(t)] + re.sub(r"<Data>.*</Data>", "", t[_kin(t):],
                                               flags=re.DOTALL),
     r"expected at least one <Measurement> in the Kinematic sensor of motion 's01', got none"),
    ("no joint position", lambda t: t[:_kin(t)] + re.sub(r"<JointPosition>[^<]*</JointPosition>",
                                                         "", t[_kin(t):], count=1),
     r"expected one <JointPosition> in <Measurement> of the Kinematic sensor .*got none "
     r"\(measurement 0\)"),
    ("no root rotation", lambda t: re.sub(r"<RootRotation>[^<]*</RootRotation>", "", t, count=3),
     r"expected one <RootRotation> in <Measurement> of the ModelPose sensor .*got none "
     r"\(measurement 0\)"),
    ("pose other steps", lambda t: t.replace("timestep='0.07'", "timestep='0.08'", 1),
     r"expected the ModelPose sensor of motion 's01' at the 8 time steps of its first Kinematic "
     r"sensor, got 0\.08 s, not 0\.07 s \(measurement 7\)"),
    ("two poses", lambda t: t.replace("<Sensor type='Kinematic'", t[t.index(
        "<Sensor type='ModelPose'"):t.index("</Sensor>") + 9] + "<Sensor type='Kinematic'"),
     r":line \d+: expected one ModelPose sensor in motion 's01', got a second one"),
    ("legacy inside", lambda t: t.replace("</Sensors>", "</Sensors><JointOrder/>"),
     r":line 3: expected the MMM 2\.0 <Sensors> layout throughout, got a legacy <JointOrder> in "
     r"motion 's01'"),
    ("bad mass", lambda t: t.replace("<Sensors>", "<ModelProcessorConfig><Mass>heavy</Mass>"
                                                  "</ModelProcessorConfig><Sensors>"),
     r":line \d+: expected a finite number in <Mass>, got 'heavy'"),
    ("bad repetition", lambda t: t.replace("<Sensors>", "<Repetition>2.5</Repetition><Sensors>"),
     r":line \d+: expected an integer in <Repetition>, got '2\.5'"),
    ("root element", lambda t: t.replace("<MMM version='2.0'>", "<Motions>").replace("</MMM>",
                                                                                    "</Motions>"),
     r":line 2: expected root element <MMM> \(an MMM motion\), got <Motions>"),
]


@pytest.mark.parametrize(("name", "mutate", "regex"), CASES, ids=[c[0] for c in CASES])
def test_reader_errors(tmp_path: Path, good_text: str, name: str, mutate: object,
                       regex: str) -> None:
    text = mutate(good_text)  # type: ignore[operator]
    assert text != good_text, name
    path = write(tmp_path, text, "bad.xml")
    with pytest.raises(FormatError, match=r"bad\.xml" + ("" if regex.startswith(":") else ".*")
                       + regex):
        (read_mmm_sensor_layout if name == "root element" else read_mmm)(path)


def test_unreadable_file(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match=r"nothing\.xml: expected a readable file"):
        read_mmm_sensor_layout(tmp_path / "nothing.xml")
