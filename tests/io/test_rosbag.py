"""ROS bags: the real PR2 / rosbag2 test bags, synthetic JointState bags in all three storages,
topic selection, and every error path."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from mutations_bag_mmm import GLOVE, T0, bag1, bag2, jointstate_messages, record_time
from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Reader as Reader1
from rosbags.typesys import Stores, get_typestore

from synpipe.errors import ConfigError, FormatError
from synpipe.io.registry import READERS, SNIFF_BYTES, read_any, sniff_aux, sniff_format
from synpipe.io.rosbag import (
    JOINT_STATE,
    META_TOPIC,
    describe_bag,
    read_rosbag1,
    read_rosbag2,
    sniff_bag_part,
    sniff_rosbag1,
    sniff_rosbag2,
    units_from_topic,
    write_jointstate_bag,
)
from synpipe.recording import Recording, Units

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
PR2 = REAL / "rosbag" / "robot_state_publisher_joint_states_indexed.bag"
ROS2_SQLITE = REAL / "rosbag" / "rosbag2_sqlite3_cdr_test"
ROS2_MCAP = REAL / "rosbag" / "rosbag2_mcap_cdr_test"
needs_real = pytest.mark.skipif(
    not REAL.is_dir(),
    reason=f"real bags not found in {REAL} (../shared/data is absent in a fresh clone)",
)
NO_JS = (r"expected a sensor_msgs/msg/JointState topic, got /array_topic "
         r"\(test_msgs/msg/Arrays\), /test_topic \(test_msgs/msg/BasicTypes\)")
RAW = "/glove/raw/joint_states"
CAL = "/glove/calibrated/joint_states"
STORAGES = [(1, "sqlite3"), (2, "sqlite3"), (2, "mcap")]


def glove(n: int = 50, units: Units = Units.COUNTS, velocities: bool = False,
          seed: int = 0) -> Recording:
    rng = np.random.default_rng(seed)
    if units is Units.COUNTS:
        values = rng.integers(0, 256, (n, len(GLOVE))).astype(np.float64)
    else:
        values = rng.uniform(-1.5, 1.5, (n, len(GLOVE)))
    vel = rng.normal(size=(n, len(GLOVE))) if velocities else None
    return Recording(id="g", joint_names=GLOVE, time=np.arange(n) / 100.0, values=values,
                     units=units, velocities=vel,
                     meta={"subject": "s03", "task": "tripod", "object": "pen", "repetition": 2,
                           "object_size_m": 0.011})


def bag_path(tmp_path: Path, version: int, storage: str, name: str = "take") -> Path:
    return tmp_path / (f"{name}.bag" if version == 1 else f"{name}_{storage}")


def reader_target(path: Path) -> Path:
    """What read_any is given: the .bag, or the folder's metadata.yaml."""
    return path / "metadata.yaml" if path.is_dir() else path


def read(path: Path, **options: str) -> list[Recording]:
    if path.is_dir() or path.name == "metadata.yaml":
        return read_rosbag2(path, **options)  # type: ignore[arg-type]
    return read_rosbag1(path, **options)  # type: ignore[arg-type]


def make_bag(tmp_path: Path, version: int, storage: str, topics: dict, name: str = "b",
             **kw: object) -> Path:
    if version == 1:
        return bag1(tmp_path / f"{name}.bag", topics, **kw)  # type: ignore[arg-type]
    return bag2(tmp_path / f"{name}_{storage}", topics, storage=storage, **kw)  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------
# real bags


@needs_real
def test_pr2_bag_42_joints_1598_frames_100_hz() -> None:
    (rec,) = read_any(PR2)
    assert rec.id == "robot_state_publisher_joint_states_indexed"
    assert rec.n_joints == 42 and rec.n_frames == 1598
    assert rec.units is Units.RAD
    assert rec.meta["rate_hz"] == pytest.approx(100.0)
    assert rec.time[0] == 0.0 and rec.time[-1] == pytest.approx(15.97)
    arm = ("shoulder_pan", "shoulder_lift", "upper_arm_roll", "elbow_flex", "forearm_roll",
           "wrist_flex", "wrist_roll")
    assert {f"{s}_{j}_joint" for s in "rl" for j in arm} <= set(rec.joint_names)
    assert rec.meta["source_format"] == "rosbag1" and rec.meta["topic"] == "joint_states"
    assert rec.meta["msgtype"] == JOINT_STATE and rec.meta["time_source"] == "header"
    assert rec.velocities is not None and rec.velocities.shape == rec.values.shape


@needs_real
def test_pr2_bag_matches_rosbags_low_level_parse() -> None:
    (rec,) = read_rosbag1(PR2)
    store = get_typestore(Stores.ROS1_NOETIC)
    names, pos, vel, stamps = None, [], [], []
    with Reader1(PR2) as reader:
        for conn, _t, raw in reader.messages():
            msg = store.deserialize_ros1(raw, conn.msgtype)
            names = tuple(msg.name)  # type: ignore[attr-defined]
            pos.append(msg.position)  # type: ignore[attr-defined]
            vel.append(msg.velocity)  # type: ignore[attr-defined]
            stamp = msg.header.stamp  # type: ignore[attr-defined]
            stamps.append(stamp.sec * 10**9 + stamp.nanosec)
    assert rec.joint_names == names
    assert np.array_equal(rec.values, np.array(pos))
    assert rec.velocities is not None and np.array_equal(rec.velocities, np.array(vel))
    st = np.array(stamps)
    assert rec.meta["time_origin_ns"] == stamps[0]
    assert np.array_equal(rec.time, (st - st[0]) / 1e9)


@needs_real
def test_pr2_bag_roslib_header_defeats_anyreader_not_us() -> None:
    with pytest.raises(Exception, match="std_msgs/msg/Header"), AnyReader([PR2]) as reader:
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
    (rec,) = read_rosbag1(PR2)
    assert rec.n_frames == 1598


@needs_real
def test_pr2_describe_and_sniff() -> None:
    d = describe_bag(PR2)
    assert d["format"] == "rosbag1" and d["storage"] == "rosbag1"
    assert d["message_count"] == 1598 and d["duration_s"] == pytest.approx(16.0, abs=0.01)
    assert d["topics"] == [{"topic": "joint_states", "msgtype": JOINT_STATE, "count": 1598}]
    assert d["joint_state_topics"] == ["joint_states"]
    assert sniff_format(PR2) == "rosbag1"


@needs_real
@pytest.mark.parametrize("folder", [ROS2_SQLITE, ROS2_MCAP], ids=["sqlite3", "mcap"])
def test_real_ros2_bags_have_no_joint_state(folder: Path) -> None:
    meta = folder / "metadata.yaml"
    part = next(p for p in folder.iterdir() if p.name != "metadata.yaml")
    with pytest.raises(FormatError, match=r"metadata\.yaml: " + NO_JS + "$"):
        read_any(meta)
    with pytest.raises(FormatError, match=NO_JS):
        read_rosbag2(folder)
    with pytest.raises(FormatError, match=rf"{part.name}: " + NO_JS):
        read_any(part, "rosbag2")  # a storage file reads its folder
    assert sniff_format(meta) == "rosbag2"
    assert sniff_format(part) is None  # not a second reader file of the same bag ...
    aux = sniff_aux(part)  # ... but a used part of it
    assert aux is not None and aux.kind == "bag_part"
    assert "2 topic(s), 7 message(s)" in aux.describe(part)


@needs_real
@pytest.mark.parametrize(("folder", "storage"), [(ROS2_SQLITE, "sqlite3"), (ROS2_MCAP, "mcap")])
def test_real_ros2_describe(folder: Path, storage: str) -> None:
    for target in (folder, folder / "metadata.yaml"):
        d = describe_bag(target)
        assert d["format"] == "rosbag2" and d["storage"] == storage
        assert d["message_count"] == 7
        assert d["start_ns"] == 1586406456763032325
        assert d["duration_s"] == pytest.approx(0.151137181)
        assert d["topics"] == [
            {"topic": "/array_topic", "msgtype": "test_msgs/msg/Arrays", "count": 4},
            {"topic": "/test_topic", "msgtype": "test_msgs/msg/BasicTypes", "count": 3},
        ]
        assert d["joint_state_topics"] == []


# --------------------------------------------------------------------------------------------
# synthetic round trips


@pytest.mark.parametrize(("version", "storage"), STORAGES)
def test_round_trip_raw_counts(tmp_path: Path, version: int, storage: str) -> None:
    rec = glove()
    path = bag_path(tmp_path, version, storage)
    write_jointstate_bag(path, rec, topic=RAW, version=version, storage=storage)  # type: ignore[arg-type]
    (back,) = read_any(reader_target(path))
    assert back.id == ("take" if version == 1 else f"take_{storage}")
    assert back.units is Units.COUNTS and back.joint_names == GLOVE
    assert np.array_equal(back.values, rec.values)
    np.testing.assert_allclose(back.time, rec.time, atol=1e-12)
    assert back.velocities is None
    meta = back.meta
    assert meta["source_format"] == f"rosbag{version}"
    assert meta["storage"] == ("rosbag1" if version == 1 else storage)
    assert meta["topic"] == RAW and meta["rate_hz"] == pytest.approx(100.0)
    assert meta["time_origin_ns"] == 1_700_000_000 * 10**9
    assert {k: meta[k] for k in ("subject", "task", "object", "repetition", "object_size_m")} \
        == {"subject": "s03", "task": "tripod", "object": "pen", "repetition": 2,
            "object_size_m": 0.011}


@pytest.mark.parametrize(("version", "storage"), STORAGES)
def test_round_trip_calibrated_with_velocities(tmp_path: Path, version: int,
                                               storage: str) -> None:
    rec = glove(units=Units.RAD, velocities=True)
    rec = rec.replace(meta={**rec.meta, "time_origin_ns": 12_345_000_000})
    path = bag_path(tmp_path, version, storage)
    write_jointstate_bag(path, rec, topic=CAL, version=version, storage=storage,  # type: ignore[arg-type]
                         frame_id="glove_link")
    (back,) = read(path)
    assert back.units is Units.RAD
    assert np.array_equal(back.values, rec.values)
    assert back.velocities is not None and np.array_equal(back.velocities, rec.velocities)
    assert back.meta["time_origin_ns"] == 12_345_000_000
    assert back.meta["frame_id"] == "glove_link"
    # read, written again: the same stamps
    again = tmp_path / "again"
    write_jointstate_bag(again, back, topic=CAL, version=2)
    (third,) = read(again)
    assert np.array_equal(third.time, back.time) and np.array_equal(third.values, back.values)


def test_write_replaces_atomically_and_refuses_bad_input(tmp_path: Path) -> None:
    path = tmp_path / "b"
    write_jointstate_bag(path, glove(10), topic=RAW, version=2)
    write_jointstate_bag(path, glove(20), topic=RAW, version=2, storage="mcap")
    (rec,) = read(path)
    assert rec.n_frames == 20 and rec.meta["storage"] == "mcap"
    assert sorted(p.name for p in path.iterdir()) == ["b.mcap", "metadata.yaml"]
    one = tmp_path / "b.bag"
    write_jointstate_bag(one, glove(10), topic=RAW, version=1)
    write_jointstate_bag(one, glove(12), topic=RAW, version=1)
    assert read(one)[0].n_frames == 12
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b", "b.bag"]  # no temporaries left
    with pytest.raises(FormatError, match=r"expected a topic name with a 'raw' part for values "
                                          r"in counts, got '/glove/joint_states'"):
        write_jointstate_bag(tmp_path / "x.bag", glove(), topic="/glove/joint_states", version=1)
    with pytest.raises(FormatError, match=r"without a 'raw' part for values in rad"):
        write_jointstate_bag(tmp_path / "x.bag", glove(units=Units.RAD), topic=RAW, version=1)
    close = glove(3).replace(time=np.array([0.0, 1e-10, 1.0]))
    with pytest.raises(FormatError, match=r":frame 1: expected time stamps at least 1 ns apart"):
        write_jointstate_bag(tmp_path / "x.bag", close, topic=RAW, version=1)
    with pytest.raises(ConfigError, match=r"expected bag version 1 or 2, got 3"):
        write_jointstate_bag(tmp_path / "x.bag", glove(), topic=RAW, version=3)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"expected storage sqlite3 or mcap, got 'zip'"):
        write_jointstate_bag(tmp_path / "x", glove(), topic=RAW, version=2, storage="zip")  # type: ignore[arg-type]
    nan = glove(4)
    nan.values[2, 1] = np.nan
    with pytest.raises(FormatError, match=r"frame 2: expected a finite value for G_1"):
        write_jointstate_bag(tmp_path / "x.bag", nan, topic=RAW, version=1)
    assert not (tmp_path / "x.bag").exists() and not (tmp_path / "x").exists()


# --------------------------------------------------------------------------------------------
# registry, sniffing, paths


def test_registered_and_sniffed(tmp_path: Path) -> None:
    assert READERS["rosbag1"].read is read_rosbag1 and READERS["rosbag2"].read is read_rosbag2
    assert READERS["rosbag1"].options == READERS["rosbag2"].options == ("topic", "msgtype",
                                                                         "units")
    b1 = tmp_path / "a.bag"
    write_jointstate_bag(b1, glove(), topic=RAW, version=1)
    b2 = tmp_path / "f"
    write_jointstate_bag(b2, glove(), topic=RAW, version=2)
    assert sniff_format(b1) == "rosbag1" and sniff_format(b2 / "metadata.yaml") == "rosbag2"
    db3 = b2 / "f.db3"
    assert sniff_format(db3) is None
    assert sniff_bag_part(db3.read_bytes()[:SNIFF_BYTES], db3)
    aux = sniff_aux(db3)
    assert aux is not None and aux.kind == "bag_part"
    assert aux.describe(db3).startswith("storage file of the ROS 2 bag f (sqlite3): 2 topic(s), "
                                        "51 message(s)")
    (rec,) = read_any(db3, "rosbag2")  # the folder
    assert rec.id == "f" and rec.n_frames == 50
    assert read_rosbag2(b2)[0].id == "f"
    # a lone storage file is a bag of its own and is claimed by the reader
    lone = tmp_path / "lone.mcap"
    write_jointstate_bag(tmp_path / "m", glove(), topic=RAW, version=2, storage="mcap")
    shutil.copy(tmp_path / "m" / "m.mcap", lone)
    assert sniff_format(lone) == "rosbag2" and sniff_aux(lone) is None
    (rec,) = read_any(lone)
    assert rec.id == "lone" and rec.n_frames == 50


@pytest.mark.parametrize(("head", "one", "two"), [
    (b"#ROSBAG V2.0\nE\x00\x00", True, False),
    (b"#ROSBAG V1.2\n", False, False),
    (b"rosbag2_bagfile_information:\n  version: 5\n", False, True),
    (b"# recorded by hand\n---\nrosbag2_bagfile_information:\n", False, True),
    (b"rosbag2_bagfile_information_extra: 1\n", False, False),
    (b"other: 1\nrosbag2_bagfile_information:\n", False, False),
    (b"SQLite format 3\x00 just a database", False, False),
    (b"", False, False),
])
def test_sniffers(tmp_path: Path, head: bytes, one: bool, two: bool) -> None:
    p = tmp_path / "x"
    assert sniff_rosbag1(head, p) is one
    assert sniff_rosbag2(head, p) is two


@pytest.mark.parametrize(("topic", "units"), [
    ("/glove/raw/joint_states", Units.COUNTS), ("raw/joint_states", Units.COUNTS),
    ("/cyberglove_raw", Units.COUNTS), ("/hand/RAW-data", Units.COUNTS),
    ("/glove/calibrated/joint_states", Units.RAD), ("/drawer/joint_states", Units.RAD),
    ("/joint_states", Units.RAD), ("/rawhide", Units.RAD),
])
def test_units_from_topic(topic: str, units: Units) -> None:
    assert units_from_topic(topic) is units


# --------------------------------------------------------------------------------------------
# topic selection and options


@pytest.fixture(params=STORAGES, ids=["ros1", "sqlite3", "mcap"])
def two_topics(request: pytest.FixtureRequest, tmp_path: Path) -> Path:
    version, storage = request.param
    msgs = jointstate_messages(30)
    cal = [(t, n, [v / 100 for v in p], [0.5] * len(n)) for t, n, p, _ in msgs]
    return make_bag(tmp_path, version, storage, {RAW: msgs, CAL: cal},
                    strings={"/chatter": "hello"})


def test_every_joint_state_topic_by_default(two_topics: Path) -> None:
    recs = read(two_topics)
    stem = two_topics.stem if two_topics.suffix == ".bag" else two_topics.name
    assert [r.id for r in recs] == [f"{stem}__glove_calibrated_joint_states",
                                    f"{stem}__glove_raw_joint_states"]
    assert [r.units for r in recs] == [Units.RAD, Units.COUNTS]
    assert recs[0].velocities is not None and recs[1].velocities is None
    np.testing.assert_allclose(recs[0].values * 100, recs[1].values)


def test_topic_by_name(two_topics: Path) -> None:
    (raw,) = read(two_topics, topic=RAW)
    assert raw.units is Units.COUNTS and raw.meta["topic"] == RAW
    assert raw.id == (two_topics.stem if two_topics.suffix == ".bag" else two_topics.name)
    (cal,) = read(two_topics, topic=CAL.lstrip("/"))  # the leading slash does not matter
    assert cal.units is Units.RAD
    (forced,) = read(two_topics, topic=RAW, units="RAD")
    assert forced.units is Units.RAD and forced.velocities is None
    (rec,) = read_any(reader_target(two_topics), options={"topic": CAL, "units": "counts"})
    assert rec.units is Units.COUNTS and rec.velocities is None  # counts have no rad/s


def test_topic_by_type(two_topics: Path) -> None:
    a = read(two_topics, msgtype="sensor_msgs/JointState")
    b = read(two_topics, msgtype="sensor_msgs/msg/JointState")
    assert [r.id for r in a] == [r.id for r in b] and len(a) == 2
    with pytest.raises(FormatError, match=r"expected a std_msgs/msg/Int32 topic, got "
                                          r"/chatter \(std_msgs/msg/String\), "
                                          r"/glove/calibrated/joint_states "
                                          r"\(sensor_msgs/msg/JointState\)"):
        read(two_topics, msgtype="std_msgs/Int32")
    with pytest.raises(FormatError, match=r"expected a JointState-like std_msgs/msg/String with "
                                          r"fields name and position, got fields data"):
        read(two_topics, msgtype="std_msgs/msg/String")


def test_option_errors(two_topics: Path) -> None:
    with pytest.raises(FormatError, match=r"expected a topic /glove/left, got /chatter, "
                                          r"/glove/calibrated/joint_states, "
                                          r"/glove/raw/joint_states"):
        read(two_topics, topic="/glove/left")
    with pytest.raises(FormatError, match=r"expected topic /chatter of type "
                                          r"sensor_msgs/msg/JointState, got std_msgs/msg/String"):
        read(two_topics, topic="chatter")
    with pytest.raises(ConfigError, match=r"option units: expected one of rad, counts, got 'deg'"):
        read(two_topics, units="deg")
    with pytest.raises(ConfigError, match=r"reader 'rosbag\d' takes the options topic, msgtype, "
                                          r"units, got 'rate'"):
        read_any(reader_target(two_topics), options={"rate": "100"})


# --------------------------------------------------------------------------------------------
# valid variants


@pytest.mark.parametrize(("version", "storage"), STORAGES)
def test_reordered_joint_names_are_realigned(tmp_path: Path, version: int, storage: str) -> None:
    msgs = jointstate_messages(5)
    t, n, p, _ = msgs[3]
    msgs[3] = (t, list(reversed(n)), list(reversed(p)), [])
    (rec,) = read(make_bag(tmp_path, version, storage, {"/joint_states": msgs}))
    assert rec.joint_names == GLOVE
    assert np.array_equal(rec.values, np.array([m[2] for m in jointstate_messages(5)]))


@pytest.mark.parametrize(("version", "storage"), STORAGES)
def test_zero_header_stamps_fall_back_on_bag_time(tmp_path: Path, version: int,
                                                  storage: str) -> None:
    msgs = [(0, n, p, v) for _, n, p, v in jointstate_messages(6)]
    (rec,) = read(make_bag(tmp_path, version, storage, {"/joint_states": msgs}))
    assert rec.meta["time_source"] == "bag"
    assert rec.meta["time_origin_ns"] == record_time(0)
    np.testing.assert_allclose(rec.time, np.arange(6) * 0.01, atol=1e-12)


def test_sim_time_from_zero_and_single_message(tmp_path: Path) -> None:
    msgs = jointstate_messages(4, t0=0)
    (rec,) = read(bag1(tmp_path / "sim.bag", {"/joint_states": msgs}))
    assert rec.meta["time_source"] == "header" and rec.meta["time_origin_ns"] == 0
    (one,) = read(bag1(tmp_path / "one.bag", {"/joint_states": msgs[:1]}))
    assert one.n_frames == 1 and one.meta["rate_hz"] is None


def test_old_roslib_header_definition(tmp_path: Path) -> None:
    """A bag like the PR2 one: `Header header` with only `MSG: roslib/Header` embedded."""
    msgdef = ("Header header\n\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
              "float64[] effort\n\n" + "=" * 80 + "\nMSG: roslib/Header\nuint32 seq\n"
              "time stamp\nstring frame_id\n")
    path = bag1(tmp_path / "old.bag", {"joint_states": jointstate_messages(8)},
                msgdef=(msgdef, "3066dcd76a6cfaef579bd0f34173e9fd"))
    with pytest.raises(Exception, match="std_msgs/msg/Header"), AnyReader([path]) as reader:
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
    (rec,) = read_rosbag1(path)
    assert rec.n_frames == 8 and rec.joint_names == GLOVE
    np.testing.assert_allclose(rec.time, np.arange(8) * 0.01, atol=1e-12)


def test_describe_synthetic_and_not_a_bag(tmp_path: Path) -> None:
    path = make_bag(tmp_path, 2, "mcap", {RAW: jointstate_messages(5)},
                    strings={META_TOPIC: '{"subject": "s1"}'})
    d = describe_bag(path / "metadata.yaml")
    assert d["storage"] == "mcap" and d["message_count"] == 6
    assert d["topics"] == [{"topic": "/glove/raw/joint_states", "msgtype": JOINT_STATE,
                            "count": 5}, {"topic": META_TOPIC, "msgtype": "std_msgs/msg/String",
                                          "count": 1}]
    assert d["joint_state_topics"] == [RAW]
    assert read(path)[0].meta["subject"] == "s1"
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    with pytest.raises(FormatError, match=r"notes\.txt: expected a ROS bag"):
        describe_bag(text)
    empty = bag1(tmp_path / "empty.bag", {})
    assert describe_bag(empty)["message_count"] == 0 and describe_bag(empty)["start_ns"] is None


# --------------------------------------------------------------------------------------------
# error paths


def _messages_with(i: int, **change: object) -> list:
    msgs = jointstate_messages(12)
    t, n, p, v = msgs[i]
    msgs[i] = (change.get("t", t), change.get("n", n), change.get("p", p), change.get("v", v))
    return msgs


@pytest.mark.parametrize(("version", "storage"), STORAGES)
@pytest.mark.parametrize(("msgs", "regex"), [
    (_messages_with(4, p=[0.0] * 21),
     r"message 4 on /js: expected 22 positions for the 22 joint names, got 21"),
    (_messages_with(6, n=[*GLOVE[:-1], "thumb"]),
     r"message 6 on /js: expected the 22 joint names of message 0, got new 'thumb'"),
    (_messages_with(2, n=list(GLOVE[:5]), p=[0.0] * 5),
     r"message 2 on /js: expected the 22 joint names of message 0, got no 'G_10'"),
    (_messages_with(0, n=[*GLOVE[:-1], "G_0"]),
     r"message 0 on /js: expected unique joint names, got 'G_0' twice"),
    (_messages_with(0, n=[], p=[]), r"message 0 on /js: expected joint names, got none"),
    (_messages_with(3, p=[np.inf] + [0.0] * 21),
     r"message 3 on /js: expected a finite position for 'G_0', got inf"),
    (_messages_with(7, p=[0.0] * 20 + [np.nan, 0.0]),
     r"message 7 on /js: expected a finite position for 'G_20', got nan"),
    (_messages_with(5, t=T0), r"message 5 on /js: expected increasing header stamps, got "
                              r"1700000000\.000000000 s after 1700000000\.040000000 s"),
    (_messages_with(1, t=T0), r"message 1 on /js: expected increasing header stamps"),
    (_messages_with(0, v=[1.0, 2.0]),
     r"message 0 on /js: expected 0 or 22 velocities for the 22 joint names, got 2"),
    ([], r": expected at least one message on /js, got none"),
])
def test_message_errors(tmp_path: Path, version: int, storage: str, msgs: list,
                        regex: str) -> None:
    path = make_bag(tmp_path, version, storage, {"/js": msgs})
    with pytest.raises(FormatError, match=regex):
        read(path)


def test_bad_metadata_message(tmp_path: Path) -> None:
    path = bag1(tmp_path / "m.bag", {"/js": jointstate_messages(3)},
                strings={META_TOPIC: "[1, 2]"})
    with pytest.raises(FormatError, match=r"m\.bag:message 0 on /synpipe/meta: expected a JSON "
                                          r"object of metadata, got list"):
        read(path)
    path = bag1(tmp_path / "n.bag", {"/js": jointstate_messages(3)},
                strings={META_TOPIC: '{"subject": "s9", "calibration": {"x": 1}, "task": null}'})
    meta = read(path)[0].meta
    assert meta["subject"] == "s9" and "calibration" not in meta and "task" not in meta


def test_unparsable_or_incomplete_definitions(tmp_path: Path) -> None:
    unknown = ("Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n"
               "float64[] effort\nacme_msgs/Gizmo gizmo\n")
    path = bag1(tmp_path / "u.bag", {"/js": jointstate_messages(3)}, msgdef=(unknown, "0" * 32))
    with pytest.raises(FormatError, match=r"u\.bag: expected a definition of message type "
                                          r"acme_msgs/msg/Gizmo in the bag or the ros1_noetic "
                                          r"type store, got none"):
        read(path)
    broken = "Header header\nstring[] name\nflo@t64[] position\n"
    path = bag1(tmp_path / "p.bag", {"/js": jointstate_messages(3)}, msgdef=(broken, "0" * 32))
    with pytest.raises(FormatError, match=r"p\.bag: expected a parsable message definition of "
                                          r"sensor_msgs/msg/JointState on /js, got TypesysError"):
        read(path)


@pytest.mark.parametrize(("version", "storage"), STORAGES)
def test_truncated_and_corrupt_bags(tmp_path: Path, version: int, storage: str) -> None:
    src = bag_path(tmp_path, version, storage, "src")
    write_jointstate_bag(src, glove(200), topic=RAW, version=version, storage=storage)  # type: ignore[arg-type]
    if version == 1:
        data = src.read_bytes()
        for k, frac in enumerate((0.02, 0.5, 0.99)):
            p = tmp_path / f"t{k}.bag"
            p.write_bytes(data[: int(len(data) * frac)])
            with pytest.raises(FormatError, match=rf"t{k}\.bag: expected a readable bag, got "
                                                  r"ReaderError: "):
                read(p)
        return
    part = next(p for p in src.iterdir() if p.name != "metadata.yaml")
    data = part.read_bytes()
    for k, content in enumerate((data[: len(data) // 2], b"x" * len(data))):
        d = tmp_path / f"t{k}"
        shutil.copytree(src, d)
        (d / part.name).write_bytes(content)
        with pytest.raises(FormatError, match=rf"t{k}/metadata\.yaml: expected a readable bag, "
                                              r"got ReaderError: "):
            read(d / "metadata.yaml")
    (src / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: [\n")
    with pytest.raises(FormatError, match=r"metadata\.yaml: expected a readable bag, got "
                                          r"ReaderError: Could not load YAML"):
        read(src / "metadata.yaml")
    with pytest.raises(FormatError, match=r"expected a readable bag, got FileNotFoundError"):
        read(tmp_path / "nothing_here")


def test_corrupt_message_in_the_middle(tmp_path: Path) -> None:
    path = tmp_path / "c.bag"
    write_jointstate_bag(path, glove(30), topic=RAW, version=1)
    data = bytearray(path.read_bytes())
    # the 10th message's name-array length (first uint32 after its header fields) is garbage
    at = [i for i in range(len(data)) if data.startswith(b"\x16\x00\x00\x00\x03\x00\x00\x00G_0",
                                                         i)][10]
    data[at:at + 4] = b"\xff\xff\xff\x7f"
    path.write_bytes(bytes(data))
    with pytest.raises(FormatError, match=r"c\.bag:message 10 on /glove/raw/joint_states: "
                                          r"expected a readable sensor_msgs/msg/JointState, got "):
        read(path)
