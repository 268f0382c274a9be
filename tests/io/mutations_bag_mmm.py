"""Mutation corpus for ROS bags and MMM motions (legacy and 2.0 sensor layout).

:func:`mutations_bag_mmm` writes programmatically broken files under ``tmp_path`` and returns
``(path, regex, "recording")`` triples: ``read_any(path)`` must raise a one-line
:class:`SynpipeError` matching ``regex`` and naming the file.  Synthetic fixtures make the list
non-empty without ``../shared``; when the real files are there, they are mutated too (the copies
live in ``tmp_path`` only).
"""

from __future__ import annotations

import re
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from synpipe.io.mmm import MMM_ARM_JOINTS, write_mmm
from synpipe.io.mmm_sensors import ObjectMotion, write_mmm_sensor_layout
from synpipe.io.rosbag import JOINT_STATE, write_jointstate_bag
from synpipe.recording import Recording, Units

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
PR2_BAG = REAL / "rosbag" / "robot_state_publisher_joint_states_indexed.bag"
ROS2_BAGS = [REAL / "rosbag" / "rosbag2_sqlite3_cdr_test", REAL / "rosbag" / "rosbag2_mcap_cdr_test"]
MMM_MOTION = REAL / "mmm" / "language2pose_00001_mmm.xml"

Case = tuple[Path, str, str]
#: (stamp ns, names, positions, velocities) of one JointState message
Message = tuple[int, Sequence[str], Sequence[float], Sequence[float]]

GLOVE = tuple(f"G_{k}" for k in range(22))
T0 = 1_700_000_000 * 10**9
RECORD_T0 = T0 + 5_000_000
READABLE = r"expected a readable (bag|message|sensor_msgs/msg/JointState)"
NO_JOINT_STATE = r"expected a sensor_msgs/msg/JointState topic, got "


# --------------------------------------------------------------------------------------------
# Bag builders with arbitrary (also invalid) messages


def jointstate_messages(n: int = 40, names: Sequence[str] = GLOVE, t0: int = T0) -> list[Message]:
    rng = np.random.default_rng(n)
    return [(t0 + i * 10_000_000, list(names), rng.uniform(0.0, 1.0, len(names)).tolist(), [])
            for i in range(n)]


def _js(ts: Any, version: int, i: int, msg: Message) -> Any:
    stamp, names, pos, vel = msg
    sec, nsec = divmod(stamp, 1_000_000_000)
    time = ts.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
    hdr_cls = ts.types["std_msgs/msg/Header"]
    header = (hdr_cls(seq=i, stamp=time, frame_id="") if version == 1
              else hdr_cls(stamp=time, frame_id=""))
    return ts.types[JOINT_STATE](header=header, name=list(names),
                                 position=np.asarray(pos, dtype=np.float64),
                                 velocity=np.asarray(vel, dtype=np.float64),
                                 effort=np.empty(0, dtype=np.float64))


def record_time(i: int) -> int:
    """The recorder's receive time of message ``i``: 5 ms after its nominal stamp."""
    return RECORD_T0 + i * 10_000_000


def bag1(path: Path, topics: dict[str, list[Message]], *, strings: dict[str, str] | None = None,
         msgdef: tuple[str, str] | None = None) -> Path:
    """A ROS 1 bag with JointState ``topics`` and ``std_msgs/String`` topics ``strings``.

    ``msgdef`` = (definition, md5) replaces the JointState definition embedded in the bag.
    """
    ts = get_typestore(Stores.ROS1_NOETIC)
    with Writer1(path) as w:
        for topic, text in (strings or {}).items():
            c = w.add_connection(topic, "std_msgs/msg/String", typestore=ts)
            w.write(c, 1_700_000_000 * 10**9,
                    ts.serialize_ros1(ts.types["std_msgs/msg/String"](data=text),
                                      "std_msgs/msg/String"))
        for topic, msgs in topics.items():
            if msgdef is None:
                c = w.add_connection(topic, JOINT_STATE, typestore=ts)
            else:
                c = w.add_connection(topic, JOINT_STATE, msgdef=msgdef[0], md5sum=msgdef[1])
            for i, msg in enumerate(msgs):
                w.write(c, record_time(i), ts.serialize_ros1(_js(ts, 1, i, msg), JOINT_STATE))
    return path


def bag2(path: Path, topics: dict[str, list[Message]], *, storage: str = "sqlite3",
         strings: dict[str, str] | None = None) -> Path:
    """A ROS 2 bag folder with JointState ``topics`` and ``std_msgs/String`` topics."""
    ts = get_typestore(Stores.LATEST)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer2(path, version=9, storage_plugin=plugin) as w:
        for topic, text in (strings or {}).items():
            c = w.add_connection(topic, "std_msgs/msg/String", typestore=ts)
            w.write(c, 1_700_000_000 * 10**9,
                    ts.serialize_cdr(ts.types["std_msgs/msg/String"](data=text),
                                     "std_msgs/msg/String"))
        for topic, msgs in topics.items():
            c = w.add_connection(topic, JOINT_STATE, typestore=ts)
            for i, msg in enumerate(msgs):
                w.write(c, record_time(i), ts.serialize_cdr(_js(ts, 2, i, msg), JOINT_STATE))
    return path


def glove_recording(n: int = 60, units: Units = Units.COUNTS) -> Recording:
    rng = np.random.default_rng(7)
    values = rng.integers(0, 255, (n, len(GLOVE))).astype(np.float64)
    if units is Units.RAD:
        values = values / 255.0
    return Recording(id="glove", joint_names=GLOVE, time=np.arange(n) / 100.0, values=values,
                     units=units, meta={"subject": "s01", "task": "power"})


# --------------------------------------------------------------------------------------------
# Byte-level mutations


def _flip(data: bytes, at: int, n: int = 4) -> bytes:
    out = bytearray(data)
    for k in range(at, min(at + n, len(out))):
        out[k] ^= 0xFF
    return bytes(out)


def _after(data: bytes, marker: bytes, nth: int = 0) -> int:
    pos = -1
    for _ in range(nth + 1):
        pos = data.index(marker, pos + 1)
    return pos + len(marker)


# --------------------------------------------------------------------------------------------
# Bags


def _bag_cases(tmp: Path) -> list[Case]:
    cases: list[Case] = []
    good = jointstate_messages()

    def add(path: Path, regex: str) -> None:
        cases.append((path, regex, "recording"))

    # --- semantic errors, every storage
    def semantic(make: Callable[[Path, dict[str, list[Message]]], Path], tag: str,
                 target: Callable[[Path], Path]) -> None:
        topic = "/glove/raw/joint_states"
        nan = [m if i != 5 else (m[0], m[1], [*m[2][:3], float("nan"), *m[2][4:]], m[3])
               for i, m in enumerate(good)]
        add(target(make(tmp / f"{tag}_nan", {topic: nan})),
            r"message 5 on /glove/raw/joint_states: expected a finite position for 'G_3', got nan")
        stamps = [m[0] for m in good]
        stamps[7], stamps[8] = stamps[8], stamps[7]
        reordered = [(stamps[i], *m[1:]) for i, m in enumerate(good)]
        add(target(make(tmp / f"{tag}_reordered", {topic: reordered})),  # type: ignore[dict-item]
            r"message 8 on /glove/raw/joint_states: expected increasing header stamps, got ")
        dup = [(good[10][0] if i == 11 else m[0], *m[1:]) for i, m in enumerate(good)]
        add(target(make(tmp / f"{tag}_duplicate_stamp", {topic: dup})),  # type: ignore[dict-item]
            r"message 11 on /glove/raw/joint_states: expected increasing header stamps")
        short = [m if i != 3 else (m[0], m[1], m[2][:-1], m[3]) for i, m in enumerate(good)]
        add(target(make(tmp / f"{tag}_short_position", {topic: short})),
            r"message 3 on /glove/raw/joint_states: expected 22 positions for the 22 joint "
            r"names, got 21")
        renamed = [m if i != 9 else (m[0], [*m[1][:-1], "G_extra"], m[2], m[3])
                   for i, m in enumerate(good)]
        add(target(make(tmp / f"{tag}_names_change", {topic: renamed})),
            r"message 9 on /glove/raw/joint_states: expected the 22 joint names of message 0, "
            r"got new 'G_extra'")
        fewer = [m if i != 2 else (m[0], m[1][:-1], m[2][:-1], m[3]) for i, m in enumerate(good)]
        add(target(make(tmp / f"{tag}_names_fewer", {topic: fewer})),
            r"message 2 on /glove/raw/joint_states: expected the 22 joint names of message 0, "
            r"got no 'G_21'")
        twice = [(m[0], [*m[1][:-1], m[1][0]], m[2], m[3]) for m in good]
        add(target(make(tmp / f"{tag}_names_twice", {topic: twice})),
            r"message 0 on /glove/raw/joint_states: expected unique joint names, got 'G_0' twice")
        nameless = [(m[0], [], [], []) for m in good]
        add(target(make(tmp / f"{tag}_no_names", {topic: nameless})),
            r"message 0 on /glove/raw/joint_states: expected joint names, got none")
        badvel = [(m[0], m[1], m[2], [0.0, 1.0]) for m in good]
        add(target(make(tmp / f"{tag}_bad_velocity", {"/glove/calibrated/joint_states": badvel})),
            r"message 0 on /glove/calibrated/joint_states: expected 0 or 22 velocities")
        add(target(make(tmp / f"{tag}_empty_topic", {topic: []})),
            r"expected at least one message on /glove/raw/joint_states, got none")

    def target1(p: Path) -> Path:
        return p

    def target2(p: Path) -> Path:
        return p / "metadata.yaml"

    semantic(lambda p, t: bag1(p.with_suffix(".bag"), t), "ros1", target1)
    semantic(lambda p, t: bag2(p, t, storage="sqlite3"), "db3", target2)
    semantic(lambda p, t: bag2(p, t, storage="mcap"), "mcap", target2)

    # --- wrong topic: a bag without JointState
    add(bag1(tmp / "strings_only.bag", {}, strings={"/chatter": "hi"}),
        NO_JOINT_STATE + r"/chatter \(std_msgs/msg/String\)")
    add(bag2(tmp / "strings_only_db3", {}, strings={"/chatter": "hi"}) / "metadata.yaml",
        NO_JOINT_STATE + r"/chatter \(std_msgs/msg/String\)")
    add(bag2(tmp / "strings_only_mcap", {}, storage="mcap", strings={"/chatter": "hi"})
        / "metadata.yaml", NO_JOINT_STATE + r"/chatter \(std_msgs/msg/String\)")
    add(bag1(tmp / "empty.bag", {}), NO_JOINT_STATE + "no topics")
    add(bag1(tmp / "bad_meta.bag", {"/glove/raw/joint_states": good},
             strings={"/synpipe/meta": "{not json"}),
        r"message 0 on /synpipe/meta: expected a JSON object of metadata")

    # --- a definition the bag embeds that names a type nobody defines
    bad_def = ("Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
               "float64[] effort\nacme_msgs/Gizmo gizmo\n")
    add(bag1(tmp / "unknown_type.bag", {"/joint_states": good[:3]},
             msgdef=(bad_def, "0" * 32)),
        r"expected a definition of message type acme_msgs/msg/Gizmo in the bag or the "
        r"ros1_noetic type store")
    broken_def = "Header header\nstring[] name\nflo@t64[] position\n"
    add(bag1(tmp / "broken_def.bag", {"/joint_states": good[:3]}, msgdef=(broken_def, "0" * 32)),
        r"expected a parsable message definition of sensor_msgs/msg/JointState on /joint_states")

    # --- byte-level damage to a ROS 1 bag
    rec = glove_recording()
    src1 = tmp / "glove_src.bag"
    write_jointstate_bag(src1, rec, topic="/glove/raw/joint_states", version=1)
    data = src1.read_bytes()
    for frac in (0.05, 0.5, 0.95):
        p = tmp / f"ros1_truncated_{int(frac * 100)}.bag"
        p.write_bytes(data[: int(len(data) * frac)])
        add(p, READABLE)
    p = tmp / "ros1_magic_only.bag"
    p.write_bytes(data[:13])
    add(p, READABLE)
    for k, (marker, nth) in enumerate(((b"index_pos=", 0), (b"chunk_pos=", 0), (b"compression=", 0),
                                       (b"op=\x05", 0), (b"op=\x02", 0))):
        p = tmp / f"ros1_flipped_{k}.bag"
        p.write_bytes(_flip(data, _after(data, marker, nth) - 1, 4))
        add(p, READABLE)
    p = tmp / "ros1_unindexed.bag"
    at = _after(data, b"index_pos=")
    p.write_bytes(data[:at] + b"\0" * 8 + data[at + 8:])
    add(p, r"expected a readable bag, got ReaderError: Bag is not indexed")
    p = tmp / "ros1_v12.bag"
    p.write_bytes(b"#ROSBAG V1.2\n" + data[13:])
    # not sniffed as a bag at all: a clean registry error saying what it resembles
    add(p, r"expected a recording in a format synpipe reads \(.*\), got what looks like a "
           r"damaged rosbag1 file, first line '#ROSBAG V1\.2'$")

    # --- byte-level damage to ROS 2 bags (read through metadata.yaml)
    for storage, suffix in (("sqlite3", ".db3"), ("mcap", ".mcap")):
        src = tmp / f"glove_src_{storage}"
        write_jointstate_bag(src, rec, topic="/glove/raw/joint_states", version=2,
                             storage=storage)  # type: ignore[arg-type]
        part = next(src.glob(f"*{suffix}"))
        blob = part.read_bytes()

        def variant(name: str, content: bytes | None, meta: str | None = None,
                    src: Path = src, part: Path = part) -> Path:
            d = tmp / name
            shutil.copytree(src, d)
            if content is None:
                (d / part.name).unlink()
            else:
                (d / part.name).write_bytes(content)
            if meta is not None:
                (d / "metadata.yaml").write_text(meta)
            return d / "metadata.yaml"

        for frac in (0.1, 0.6):
            add(variant(f"{storage}_truncated_{int(frac * 100)}", blob[: int(len(blob) * frac)]),
                READABLE)
        add(variant(f"{storage}_garbage", b"\0" * 64 + blob[64:]), READABLE)
        add(variant(f"{storage}_missing_part", None),
            r"expected a readable bag, got ReaderError: Some database files are missing")
        meta = (src / "metadata.yaml").read_text()
        add(variant(f"{storage}_bad_storage_id", blob,
                    meta.replace(f"storage_identifier: {storage}", "storage_identifier: floppy")),
            r"expected a readable bag, got ReaderError: Storage plugin 'floppy' not supported")
        add(variant(f"{storage}_bad_version", blob, re.sub(r"version: \d+", "version: 99", meta,
                                                          count=1)),
            r"expected a readable bag, got ReaderError: Rosbag2 version 99 not supported")
        add(variant(f"{storage}_truncated_yaml", blob, meta[: len(meta) // 3]), READABLE)
        if storage == "mcap":
            # the summary at the end points into the data: damage the footer's offset
            add(variant("mcap_bad_footer", _flip(blob, len(blob) - 28, 4)), READABLE)
            p = tmp / "lone_truncated.mcap"  # no metadata.yaml: the file is the bag
            p.write_bytes(blob[: len(blob) // 2])
            add(p, READABLE)

    # --- the real bags, damaged
    if PR2_BAG.is_file():
        pr2 = PR2_BAG.read_bytes()
        p = tmp / "pr2_truncated.bag"
        p.write_bytes(pr2[: len(pr2) // 2])
        add(p, READABLE)
        p = tmp / "pr2_index_flipped.bag"
        p.write_bytes(_flip(pr2, _after(pr2, b"index_pos=") - 1, 4))
        add(p, READABLE)
        p = tmp / "pr2_msgdef_damaged.bag"
        at = pr2.index(b"float64[] position")
        p.write_bytes(pr2[:at] + b"flo@t64[] position" + pr2[at + 18:])
        add(p, r"expected a parsable message definition of sensor_msgs/msg/JointState")
    for real in ROS2_BAGS:
        if real.is_dir():
            d = tmp / f"real_{real.name}"
            shutil.copytree(real, d)
            add(d / "metadata.yaml", NO_JOINT_STATE + r"/array_topic \(test_msgs/msg/Arrays\), "
                r"/test_topic \(test_msgs/msg/BasicTypes\)")
            d2 = tmp / f"real_{real.name}_truncated"
            shutil.copytree(real, d2)
            for part in d2.iterdir():
                part.chmod(0o644)
                if part.name != "metadata.yaml":
                    part.write_bytes(part.read_bytes()[:1000])
            add(d2 / "metadata.yaml", READABLE)
    return cases


# --------------------------------------------------------------------------------------------
# MMM


def _mmm_recording(n: int = 8) -> Recording:
    rng = np.random.default_rng(3)
    return Recording(id="m", joint_names=MMM_ARM_JOINTS, time=np.arange(n) / 100.0,
                     values=rng.uniform(-1.0, 1.0, (n, len(MMM_ARM_JOINTS))),
                     meta={"subject": "s01", "task": "pour",
                           "root_position_mm": rng.uniform(-900, 900, (n, 3)),
                           "root_rotation_rad": rng.uniform(-3, 3, (n, 3))})


def _sub(text: str, old: str, new: str, nth: int = 0) -> str:
    """Replace the ``nth`` occurrence of ``old``."""
    at = -1
    for _ in range(nth + 1):
        at = text.index(old, at + 1)
    return text[:at] + new + text[at + len(old):]


def _numbers_in(text: str, tag: str, nth: int) -> tuple[int, int]:
    """Span of the text of the ``nth`` ``<tag>`` element."""
    start = _after(text.encode(), f"<{tag}>".encode(), nth)
    end = text.index(f"</{tag}>", start)
    return start, end


def _with_numbers(text: str, tag: str, nth: int, edit: Callable[[list[str]], list[str]]) -> str:
    a, b = _numbers_in(text, tag, nth)
    return text[:a] + " ".join(edit(text[a:b].split())) + text[b:]


def _mmm_text_mutations(text: str, time_of: Callable[[str, int], tuple[int, int]],
                        ) -> list[tuple[str, str, str]]:
    """(name, text, regex) for the mutations common to both layouts."""
    out: list[tuple[str, str, str]] = []
    line = r":line \d+: "
    out.append(("truncated", text[: len(text) * 2 // 3], r":line \d+: expected well-formed XML"))
    out.append(("truncated_tail", text[:-20], r":line \d+: expected well-formed XML"))
    dropped = _with_numbers(text, "JointPosition", 3, lambda v: v[:-1])
    out.append(("drop_value", dropped, r"expected 14 values in <JointPosition>.*got 13"))
    nan = _with_numbers(text, "JointPosition", 2, lambda v: [v[0], "nan", *v[2:]])
    out.append(("nan", nan, r"expected (finite values in <JointPosition>|a finite value for "
                            r"LSy_joint).*got nan"))
    inf = _with_numbers(text, "RootPosition", 1, lambda v: [v[0], "inf", v[2]])
    out.append(("inf_root", inf, r"expected finite values in <RootPosition>.*got inf"))
    word = _with_numbers(text, "JointPosition", 4, lambda v: ["elbow", *v[1:]])
    out.append(("word", word, r"expected a number as value 1 of <JointPosition>.*got 'elbow'"))
    deg = _with_numbers(text, "JointPosition", 5, lambda v: [v[0], "57.3", *v[2:]])
    out.append(("degrees", deg, r"expected joint angles in rad .*got 57\.3 for LSy_joint "
                                r"\(degrees\?\)"))
    unknown = text.replace("'LEx_joint'", "'LElbow_joint'").replace('"LEx_joint"',
                                                                    '"LElbow_joint"')
    out.append(("unknown_joint", unknown, line + r"expected an MMM joint name \(e\.g\. LSx_joint\)"
                                          r".*got 'LElbow_joint'"))
    twice = text.replace("'LEx_joint'", "'LSx_joint'").replace('"LEx_joint"', '"LSx_joint"')
    out.append(("joint_twice", twice, line + r"expected unique joint names.*'LSx_joint' twice"))
    a3, b3 = time_of(text, 3)
    a4, b4 = time_of(text, 4)
    t3, t4 = text[a3:b3], text[a4:b4]
    reordered = text[:a3] + t4 + text[b3:a4] + t3 + text[b4:]
    out.append(("reorder_time", reordered, r"expected increasing time"))
    # swap the two root fields' tags in one frame: RootRotation first is fine, so swap
    # JointPosition with RootPosition: 14 numbers where 3 are expected
    a, b = _numbers_in(text, "JointPosition", 1)
    c, d = _numbers_in(text, "RootPosition", 1)
    jp, rp = text[a:b], text[c:d]
    if c < a:
        swapped = text[:c] + jp + text[d:a] + rp + text[b:]
    else:
        swapped = text[:a] + rp + text[b:c] + jp + text[d:]
    out.append(("swap_fields", swapped, r"expected (14|3) values in <(JointPosition|RootPosition)>"))
    out.append(("not_mmm", text.replace("<MMM", "<MMMX", 1).replace("</MMM>", "</MMMX>"),
                r"expected a recording in a format synpipe reads \(.*\), got what looks like a "
                r"damaged mmm file, root element <MMMX>$"))
    return out


def _mmm_cases(tmp: Path) -> list[Case]:
    cases: list[Case] = []
    rec = _mmm_recording()

    # --- 2.0 sensor layout, synthetic
    s_path = tmp / "sensor_src.xml"
    obj = ObjectMotion("cup", rec.time, np.zeros((rec.n_frames, 3)), np.zeros((rec.n_frames, 3)))
    write_mmm_sensor_layout(s_path, rec, objects=[obj])
    stext = s_path.read_text()

    def stime(text: str, i: int) -> tuple[int, int]:
        # the i-th Kinematic measurement: after the ModelPose sensor's measurements
        kin = text.index("type='Kinematic'")
        start = kin
        for _ in range(i + 1):
            start = text.index("timestep='", start) + len("timestep='")
        return start, text.index("'", start)

    for name, text, regex in _mmm_text_mutations(stext, stime):
        p = tmp / f"sensors_{name}.xml"
        p.write_text(text)
        cases.append((p, regex, "recording"))
    line = r":line \d+: "
    kin = stext.index("type='Kinematic'")
    specials = [
        ("no_timestep", stext[:kin] + stext[kin:].replace("timestep='0.02'", "at='0.02'", 1),
         line + r"expected a timestep attribute in <Measurement> of the Kinematic sensor "
                r"of motion 's01', got none \(measurement 2\)"),
        ("bad_timestep", stext[:kin] + stext[kin:].replace("timestep='0.02'", "timestep='2e'", 1),
         line + r"expected a finite number as timestep .*got '2e' \(measurement 2\)"),
        ("no_sensor_type", stext.replace("<Sensor type='ModelPose'", "<Sensor kind='ModelPose'"),
         line + r"expected a type attribute in <Sensor> of motion 's01', got none"),
        ("no_configuration", re.sub(r"<Configuration>.*?</Configuration>", "", stext,
                                    flags=re.DOTALL),
         line + r"expected a <Configuration> with at least one <Joint> in the Kinematic sensor"),
        ("no_measurements", stext[:kin] + re.sub(r"<Data>.*?</Data>", "<Data/>", stext[kin:],
                                                 count=1, flags=re.DOTALL),
         line + r"expected at least one <Measurement> in the Kinematic sensor of motion 's01'"),
        ("two_joint_positions", _sub(stext, "</JointPosition>",
                                     "</JointPosition><JointPosition>0</JointPosition>", 2),
         line + r"expected one <JointPosition> in <Measurement> .*got 2 \(measurement 2\)"),
        ("no_root_rotation", re.sub(r"<RootRotation>[^<]*</RootRotation>", "", stext, count=1),
         line + r"expected one <RootRotation> in <Measurement> of the ModelPose sensor .*got none"),
        ("pose_fewer_steps", re.sub(r"<Measurement timestep='0.07'>\s*<RootPosition>.*?"
                                    r"</Measurement>", "", stext, count=1, flags=re.DOTALL),
         line + r"expected the ModelPose sensor of motion 's01' at the 8 time steps of its "
                r"first Kinematic sensor, got 7 measurements"),
        ("pose_other_step", stext.replace("timestep='0.03'", "timestep='0.031'", 1),
         line + r"expected the ModelPose sensor .*got 0\.031 s, not 0\.03 s"),
        ("two_poses", stext.replace("<Sensor type='Kinematic'", stext[
            stext.index("<Sensor type='ModelPose'"):stext.index("</Sensor>") + 9]
            + "<Sensor type='Kinematic'", 1),
         line + r"expected one ModelPose sensor in motion 's01', got a second one"),
        ("legacy_inside", stext.replace("</Sensors>", "</Sensors><MotionFrames/>", 1),
         line + r"expected the MMM 2\.0 <Sensors> layout throughout, got a legacy <MotionFrames>"),
        ("only_objects", re.sub(r"<Sensor type='Kinematic'.*?</Sensor>", "", stext,
                                flags=re.DOTALL),
         line + r"expected the legacy MMM layout .*got the MMM 2\.0 <Sensors> layout with none"),
        ("bad_height", stext.replace(
            "<Model path=\"mmm.xml\"/>", "<Model path=\"mmm.xml\"><ModelProcessorConfig "
            "type='Winter'><Height>tall</Height></ModelProcessorConfig></Model>", 1),
         line + r"expected a finite number in <Height>, got 'tall'"),
        ("bad_repetition", stext.replace("<Task>", "<Repetition>two</Repetition><Task>", 1),
         line + r"expected an integer in <Repetition>, got 'two'"),
        ("root_five_values", stext.replace("<RootPosition>", "<RootPosition>1 2 ", 1),
         line + r"expected 3 values in <RootPosition> of the ModelPose sensor .*got 5"),
    ]
    for name, text, regex in specials:
        assert text != stext, name
        p = tmp / f"sensors_{name}.xml"
        p.write_text(text)
        cases.append((p, regex, "recording"))
    # a second Kinematic sensor (a hand) at other time steps
    hand = ("<Sensor type='Kinematic' version='1.0'><Configuration><Joint name="
            "'RightFingerJoint11y_joint'/></Configuration><Data>"
            + "".join(f"<Measurement timestep='{i / 50!r}'><JointPosition>0.1</JointPosition>"
                      "</Measurement>" for i in range(8)) + "</Data></Sensor>")
    p = tmp / "sensors_hand_other_rate.xml"
    p.write_text(stext.replace("</Sensors>", hand + "</Sensors>", 1))
    cases.append((p, line + r"expected the Kinematic sensor of motion 's01' at the 8 time steps "
                            r"of its first Kinematic sensor, got 0\.02 s, not 0\.01 s "
                            r"\(measurement 1\)", "recording"))

    # --- legacy layout, synthetic
    l_path = tmp / "legacy_src.xml"
    write_mmm(l_path, rec)
    ltext = l_path.read_text()

    def ltime(text: str, i: int) -> tuple[int, int]:
        return _numbers_in(text, "Timestep", i)

    for name, text, regex in _mmm_text_mutations(ltext, ltime):
        p = tmp / f"legacy_{name}.xml"
        p.write_text(text)
        cases.append((p, regex, "recording"))

    # --- the real KIT motion (legacy, 44 joints), damaged
    if MMM_MOTION.is_file():
        real = MMM_MOTION.read_text()
        real_cases = [
            ("truncated", real[: len(real) // 2], r":line \d+: expected well-formed XML"),
            ("drop_value", _with_numbers(real, "JointPosition", 100, lambda v: v[:-1]),
             r":frame 100: expected 44 values in <JointPosition>, got 43"),
            ("nan", _with_numbers(real, "JointPosition", 50, lambda v: ["nan", *v[1:]]),
             r":frame 50: expected a finite value for BLNx_joint, got nan"),
            ("degrees", _with_numbers(real, "JointPosition", 7, lambda v: ["-27.5", *v[1:]]),
             r":frame 7: expected joint angles in rad .*got -27\.5 for BLNx_joint"),
            ("unknown_joint", real.replace("'REx_joint'", "'RElbow_joint'"),
             r":line \d+: expected an MMM joint name .*got 'RElbow_joint'"),
            ("reorder_time", _sub(real, "<Timestep>0.1</Timestep>", "<Timestep>0.3</Timestep>"),
             r":frame 11: expected increasing time stamps"),
        ]
        for name, text, regex in real_cases:
            assert text != real, name
            p = tmp / f"kit_{name}.xml"
            p.write_text(text)
            cases.append((p, regex, "recording"))
        # the real motion converted to the 2.0 layout, then damaged
        from synpipe.io.mmm import read_mmm

        (krec,) = read_mmm(MMM_MOTION)
        conv = tmp / "kit_sensors_src.xml"
        write_mmm_sensor_layout(conv, krec.replace(meta={**krec.meta,
                                                         "source_file": str(conv)}))
        ctext = conv.read_text()
        for name, text, regex in (
            ("truncated", ctext[: len(ctext) // 3], r":line \d+: expected well-formed XML"),
            ("drop_value", _with_numbers(ctext, "JointPosition", 200, lambda v: v[:-1]),
             r":line \d+: expected 44 values in <JointPosition> of the Kinematic sensor of "
             r"motion 'subject_id_4', got 43 \(measurement 200\)"),
            ("nan", _with_numbers(ctext, "JointPosition", 9, lambda v: [*v[:-1], "NaN"]),
             r"expected finite values in <JointPosition>.*got nan as value 44 \(measurement 9\)"),
        ):
            p = tmp / f"kit_sensors_{name}.xml"
            p.write_text(text)
            cases.append((p, regex, "recording"))
    return cases


def mutations_bag_mmm(tmp_path: Path) -> list[Case]:
    """All broken bags and MMM files, as (path, regex, "recording")."""
    bags = tmp_path / "bags"
    mmm = tmp_path / "mmm"
    bags.mkdir(parents=True, exist_ok=True)
    mmm.mkdir(parents=True, exist_ok=True)
    cases = _bag_cases(bags) + _mmm_cases(mmm)
    return cases
