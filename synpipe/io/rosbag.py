"""ROS bags (ROS 1 ``.bag``, ROS 2 folders with SQLite ``.db3`` or MCAP storage), via ``rosbags``.

Every ``sensor_msgs/JointState`` topic of a bag becomes one :class:`Recording`: the joint names
come from the messages, the time from the header stamps, the values from ``position``.  A
CyberGlove driver publishes ``raw/joint_states`` (sensor counts) and ``calibrated/joint_states``
(rad); a topic whose name has a ``raw`` part (``/glove/raw/joint_states``,
``/cyberglove_raw``) is read as :attr:`Units.COUNTS`, any other as :attr:`Units.RAD`, unless the
``units`` option says otherwise.

Message types are taken from the bag itself: every message definition the bag embeds is parsed
and registered in a fresh type store, and only the types it refers to without defining them
come from the ``rosbags`` store of the bag's ROS version.  This reads bags written against
message definitions that differ from today's, such as old ROS 1 bags whose ``JointState``
definition says ``Header header`` but embeds ``MSG: roslib/Header`` (before ROS 1.0 a bare
``Header`` meant ``roslib/Header``; ``rosbags`` resolves it to ``std_msgs/Header``, which such a
bag does not define, so ``AnyReader`` fails on it).

A ROS 2 bag is a folder; the registry sniffs files, so the reader claims the folder's
``metadata.yaml`` and reads the whole folder.  The storage files of a bag folder are registered
as auxiliary ``bag_part`` files (they are used, not ignored); ``read_any(path_to_db3,
"rosbag2")`` reads their folder too.  A ``.mcap`` or ``.db3`` file with no ``metadata.yaml``
beside it is a bag of its own and is claimed by the reader.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import yaml

from synpipe.core.derive import nominal_rate
from synpipe.errors import ConfigError, FormatError
from synpipe.io.registry import AuxSpec, ReaderSpec, register, register_aux
from synpipe.recording import Recording, Units, check_plausible, check_recording

if TYPE_CHECKING:  # rosbags (and its ruamel.yaml) is imported by the functions that read or write a bag:
    # the reader registry imports this module for its sniffers, and `synpipe inspect` starts fast
    from rosbags.interfaces import Connection
    from rosbags.rosbag1 import Reader as Reader1
    from rosbags.rosbag2 import Reader as Reader2
    from rosbags.typesys import Stores
    from rosbags.typesys.store import Typestore

__all__ = [
    "JOINT_STATE",
    "META_TOPIC",
    "describe_bag",
    "read_rosbag1",
    "read_rosbag2",
    "sniff_bag_part",
    "sniff_rosbag1",
    "sniff_rosbag2",
    "units_from_topic",
    "write_jointstate_bag",
]

#: The message type read by default (ROS 2 spelling; ``sensor_msgs/JointState`` is the same).
JOINT_STATE = "sensor_msgs/msg/JointState"

#: A ``std_msgs/String`` topic holding a JSON object of recording metadata (``subject``,
#: ``task``, ...), written by :func:`write_jointstate_bag` and read back when present.
META_TOPIC = "/synpipe/meta"
_STRING = "std_msgs/msg/String"
_META_KEYS = ("subject", "task", "object", "hand", "repetition", "object_size_m")

# Corrupt length fields must fail fast, not allocate gigabytes: no JointState of a hand or
# body has a million joints.
_MAX_SEQUENCE = 1 << 20

_Typesdict = dict[str, Any]

# --------------------------------------------------------------------------------------------
# Sniffing

_ROSBAG1_MAGIC = b"#ROSBAG V2.0\n"
_SQLITE_MAGIC = b"SQLite format 3\x00"
_MCAP_MAGIC = b"\x89MCAP0\r\n"
_METADATA = re.compile(rb"\A(?:\xef\xbb\xbf)?(?:\s*#[^\n]*\n|\s*---[ \t]*\n)*\s*"
                       rb"rosbag2_bagfile_information[ \t]*:")


def sniff_rosbag1(head: bytes, path: Path) -> bool:
    """True when the first bytes open a ROS 1 bag (``#ROSBAG V2.0``)."""
    return head.startswith(_ROSBAG1_MAGIC)


def _is_storage(head: bytes) -> bool:
    if head.startswith(_MCAP_MAGIC):
        return True
    # rosbag2's SQLite schema sits in page 1, within the sniffed bytes
    return (head.startswith(_SQLITE_MAGIC) and b"CREATE TABLE messages" in head
            and b"CREATE TABLE topics" in head)


def _has_metadata(path: Path) -> bool:
    meta = path.parent / "metadata.yaml"
    try:
        with open(meta, "rb") as fh:
            return _METADATA.match(fh.read(4096)) is not None
    except OSError:
        return False


def sniff_rosbag2(head: bytes, path: Path) -> bool:
    """True for a ROS 2 bag's ``metadata.yaml``, or a storage file with no metadata beside it."""
    if _METADATA.match(head) is not None:
        return True
    return _is_storage(head) and not _has_metadata(Path(path))


def sniff_bag_part(head: bytes, path: Path) -> bool:
    """True for a storage file (``.db3``, ``.mcap``) of a ROS 2 bag folder."""
    return _is_storage(head) and _has_metadata(Path(path))


# --------------------------------------------------------------------------------------------
# Helpers


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split()) or "no details"
    if len(text) > 200:
        text = text[:197] + "..."
    return f"{type(err).__name__}: {text}"


def _bad_bag(path: Path, err: BaseException) -> FormatError:
    return FormatError(f"{path}: expected a readable bag, got {_one_line(err)}")


def _seconds(ns: int) -> str:
    """Exact decimal seconds of a stamp in ns (a float would print 0.07 as 0.070000172)."""
    sign, ns = ("-", -ns) if ns < 0 else ("", ns)
    return f"{sign}{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


_RAW = re.compile(r"(?:^|[/_\-.])raw(?:$|[/_\-.])", re.IGNORECASE)


def units_from_topic(topic: str) -> Units:
    """``Units.COUNTS`` when a part of the topic name is ``raw``, else ``Units.RAD``.

    The parts are split at ``/``, ``_``, ``-`` and ``.``: ``/glove/raw/joint_states`` and
    ``/cyberglove_raw`` are raw, ``/drawer/joint_states`` is not.
    """
    return Units.COUNTS if _RAW.search(topic) else Units.RAD


_BAG_UNITS = (Units.RAD, Units.COUNTS)  # what a JointState position of a hand or arm holds


def _check_units(value: Any) -> Units | None:
    if value is None:
        return None
    text = str(value).lower()
    for u in _BAG_UNITS:
        if text == u.value:
            return u
    allowed = ", ".join(u.value for u in _BAG_UNITS)
    raise ConfigError(f"option units: expected one of {allowed}, got {value!r}")


def _same_topic(a: str, b: str) -> bool:
    # ROS 1 bags often drop the leading slash ("joint_states")
    return a.strip("/") == b.strip("/")


def _refs(desc: Any, out: set[str]) -> None:
    from rosbags.interfaces import Nodetype

    kind, payload = desc
    if kind == Nodetype.NAME:
        out.add(payload)
    elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        _refs(payload[0], out)


# Type stores by (base, definitions): the bags of one corpus share their definitions, and a
# store generates its (de)serialisers once, on first use.
_STORES: dict[tuple[Any, ...], Typestore] = {}
_STORES_MAX = 32


def _typestore(path: Path, conns: Sequence[Connection], base: Stores) -> Typestore:
    """A type store made of the bag's own message definitions, completed from ``base``."""
    key = (base, *sorted({(c.msgtype, c.msgdef.format.value, c.msgdef.data) for c in conns}))
    store = _STORES.get(key)
    if store is None:
        store = _new_typestore(path, conns, base)
        if len(_STORES) >= _STORES_MAX:
            _STORES.pop(next(iter(_STORES)))
        _STORES[key] = store
    return store


def _new_typestore(path: Path, conns: Sequence[Connection], base: Stores) -> Typestore:
    from rosbags.interfaces import MessageDefinitionFormat
    from rosbags.typesys import get_types_from_idl, get_types_from_msg, get_typestore
    from rosbags.typesys.store import Typestore

    types: _Typesdict = {}
    without: list[str] = []
    for conn in conns:
        fmt, text = conn.msgdef.format, conn.msgdef.data
        try:
            if fmt == MessageDefinitionFormat.MSG and text.strip():
                types.update(get_types_from_msg(text, conn.msgtype))
            elif fmt == MessageDefinitionFormat.IDL and text.strip():
                types.update(get_types_from_idl(text))
            else:
                without.append(conn.msgtype)
        except Exception as err:  # the parser's errors on a corrupt definition
            raise FormatError(f"{path}: expected a parsable message definition of "
                              f"{conn.msgtype} on {conn.topic}, got {_one_line(err)}") from None
    # Before ROS 1.0 a bare `Header` meant roslib/Header; such bags embed only that one.
    if "roslib/msg/Header" in types and "std_msgs/msg/Header" not in types:
        types["std_msgs/msg/Header"] = types["roslib/msg/Header"]
    store_base = get_typestore(base)
    wanted = set(without)
    while True:
        refs: set[str] = set(wanted)
        for _, fields in types.values():
            for _, desc in fields:
                _refs(desc, refs)
        missing = sorted(refs - types.keys())
        if not missing:
            break
        unknown = [m for m in missing if m not in store_base.fielddefs]
        if unknown:
            raise FormatError(f"{path}: expected a definition of message type {unknown[0]} in "
                              f"the bag or the {base.value} type store, got none")
        for m in missing:
            types[m] = store_base.fielddefs[m]
        wanted = set()
    store = Typestore(max_sequence_length=_MAX_SEQUENCE)
    try:
        store.register(types)
    except Exception as err:  # code generation rejects a definition
        raise FormatError(f"{path}: expected usable message definitions, got "
                          f"{_one_line(err)}") from None
    return store


def _field_names(store: Typestore, msgtype: str) -> list[str]:
    return [name for name, _ in store.fielddefs[msgtype][1]]


# --------------------------------------------------------------------------------------------
# Opening bags


class _Bag:
    """An open bag of either ROS version, with the library's errors turned into FormatError."""

    def __init__(self, path: Path, version: Literal[1, 2]) -> None:
        from rosbags.rosbag1 import Reader as Reader1
        from rosbags.rosbag2 import Reader as Reader2

        self.path = path
        self.version = version
        target = path
        if version == 2:
            if path.is_dir():
                target = path
            elif path.name == "metadata.yaml" or _METADATA.match(_head(path)) is not None:
                target = path.parent
            elif _has_metadata(path):
                target = path.parent  # a storage file of a folder: read the whole bag
        self.target = target
        self.reader: Reader1 | Reader2
        try:
            self.reader = Reader1(target) if version == 1 else Reader2(target)
            self.reader.open()
        except FormatError:
            raise
        except Exception as err:  # ReaderError, sqlite/apsw, YAML, struct, zstd ... errors
            raise _bad_bag(path, err) from None
        self.storage = self._storage()
        self.base = self._base_store()

    def close(self) -> None:
        try:
            self.reader.close()
        except Exception:  # closing a half-broken bag must not hide the first error
            pass

    def __enter__(self) -> _Bag:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _storage(self) -> str:
        if self.version == 1:
            return "rosbag1"
        if self.target.is_dir():
            try:
                meta = yaml.safe_load((self.target / "metadata.yaml").read_text("utf-8"))
                return str(meta["rosbag2_bagfile_information"]["storage_identifier"])
            except Exception:  # the reader accepted it, so this is only cosmetic
                return "unknown"
        return "mcap" if self.target.suffix == ".mcap" else "sqlite3"

    def _base_store(self) -> Stores:
        from rosbags.typesys import Stores

        if self.version == 1:
            return Stores.ROS1_NOETIC
        distro = getattr(self.reader, "ros_distro", None)
        try:
            return Stores(f"ros2_{distro}") if distro else Stores.LATEST
        except ValueError:
            return Stores.LATEST

    @property
    def connections(self) -> list[Connection]:
        return list(self.reader.connections)

    def topics(self) -> list[tuple[str, str, int]]:
        """(topic, msgtype, message count), sorted by topic."""
        out = []
        for topic, info in sorted(self.reader.topics.items()):
            out.append((topic, info.msgtype or "(several types)", int(info.msgcount)))
        return out

    def messages(self, conns: Sequence[Connection],
                 where: str) -> Iterator[tuple[Connection, int, bytes | memoryview]]:
        """The messages on ``conns`` in bag order; errors name ``where`` and the index."""
        it = self.reader.messages(connections=conns)
        i = 0
        while True:
            try:
                item = next(it)
            except StopIteration:
                return
            except Exception as err:
                raise FormatError(f"{self.path}:message {i} on {where}: expected a readable "
                                  f"message, got {_one_line(err)}") from None
            yield item
            i += 1


def _head(path: Path) -> bytes:
    try:
        with open(path, "rb") as fh:
            return fh.read(4096)
    except OSError:
        return b""


def _deserializer(bag: _Bag, store: Typestore) -> Any:
    return store.deserialize_ros1 if bag.version == 1 else store.deserialize_cdr


# --------------------------------------------------------------------------------------------
# Reader


def read_rosbag1(path: Path, *, topic: str | None = None, msgtype: str = JOINT_STATE,
                 units: str | None = None) -> list[Recording]:
    """Read the JointState topics of a ROS 1 bag (``.bag``, version 2.0, indexed).

    See :func:`read_rosbag2` for the options, the returned recordings and the errors.
    """
    return _read(Path(path), 1, topic=topic, msgtype=msgtype, units=units)


def read_rosbag2(path: Path, *, topic: str | None = None, msgtype: str = JOINT_STATE,
                 units: str | None = None) -> list[Recording]:
    """Read the JointState topics of a ROS 2 bag.

    Parameters
    ----------
    path : Path
        The bag folder, its ``metadata.yaml`` or one of its storage files (all read the
        folder), or a lone ``.mcap`` / ``.db3`` file.
    topic : str, optional
        Read only this topic (a leading ``/`` does not matter); its type must be ``msgtype``.
    msgtype : str
        Read the topics of this type (``sensor_msgs/JointState`` or ``sensor_msgs/msg/JointState``
        by default; any type with a ``name`` and a ``position`` array and a ``header`` works).
    units : {"rad", "counts"}, optional
        Units of ``position``; by default :func:`units_from_topic` decides by the topic name.

    Returns
    -------
    list of Recording
        One per selected topic, sorted by topic name.  ``id`` is the bag's stem (folder name
        for ROS 2), plus ``__<topic>`` when several topics are read.  ``joint_names`` are those of
        the first message (later messages may list the same names in another order; they are
        reordered); ``time``, shape (n_frames,), in s from the header stamp of the first
        message (from the bag's receive times when every header stamp is zero);
        ``values``, shape (n_frames, n_joints), from ``position``; ``velocities`` from
        ``velocity`` in rad/s when every message has one per joint and the topic is in rad,
        else None.  ``meta`` holds ``source_file``, ``source_format`` (``"rosbag1"`` or
        ``"rosbag2"``), ``storage`` (``"rosbag1"``, ``"sqlite3"``, ``"mcap"``), ``topic``,
        ``msgtype``, ``frame_id`` (of the first message), ``time_origin_ns`` (the first stamp,
        int ns), ``time_source`` (``"header"`` or ``"bag"``), ``rate_hz`` (estimated from the stamps,
        None for one message) and the scalar keys of a :data:`META_TOPIC` message if the bag
        has one (``subject``, ``task``, ...).

    Raises
    ------
    FormatError
        On one line naming the file and the topic or message index: no such topic, a topic of
        another type, no topic of ``msgtype`` (listing the topics found), no messages,
        changing joint name sets, duplicate names, a position count other than the name count,
        NaN or infinite positions, positions not plausible in their units (rad beyond
        2 pi + 0.5: degrees?; counts outside 0..65535), non-increasing stamps, unparsable
        message definitions, and truncated or corrupt bags.
    ConfigError
        For a ``units`` option other than ``rad`` or ``counts``.
    """
    return _read(Path(path), 2, topic=topic, msgtype=msgtype, units=units)


def _select(bag: _Bag, topic: str | None, msgtype: str) -> dict[str, list[Connection]]:
    from rosbags.typesys.msg import normalize_msgtype

    want = normalize_msgtype(msgtype)
    by_topic: dict[str, list[Connection]] = {}
    for conn in bag.connections:
        by_topic.setdefault(conn.topic, []).append(conn)
    if topic is not None:
        names = [t for t in by_topic if _same_topic(t, topic)]
        if not names:
            found = ", ".join(sorted(by_topic)) or "no topics"
            raise FormatError(f"{bag.path}: expected a topic {topic}, got {found}")
        conns = [c for t in names for c in by_topic[t]]
        bad = sorted({c.msgtype for c in conns} - {want})
        if bad:
            raise FormatError(f"{bag.path}: expected topic {names[0]} of type {want}, got {bad[0]}")
        return {names[0]: conns}
    chosen = {t: cs for t, cs in sorted(by_topic.items()) if all(c.msgtype == want for c in cs)}
    if not chosen:
        found = ", ".join(f"{t} ({'/'.join(sorted({c.msgtype for c in cs}))})"
                          for t, cs in sorted(by_topic.items())) or "no topics"
        raise FormatError(f"{bag.path}: expected a {want} topic, got {found}")
    return chosen


def _read(path: Path, version: Literal[1, 2], *, topic: str | None, msgtype: str,
          units: str | None) -> list[Recording]:
    from rosbags.typesys.msg import normalize_msgtype

    forced = _check_units(units)
    with _Bag(path, version) as bag:
        chosen = _select(bag, topic, msgtype)
        want = normalize_msgtype(msgtype)
        meta_conns = [c for c in bag.connections
                      if _same_topic(c.topic, META_TOPIC) and c.msgtype == _STRING]
        store = _typestore(path, [c for cs in chosen.values() for c in cs] + meta_conns[:1],
                           bag.base)
        fields = _field_names(store, want)
        missing = [f for f in ("name", "position") if f not in fields]
        if missing:
            raise FormatError(f"{path}: expected a JointState-like {want} with fields name and "
                              f"position, got fields {', '.join(fields)}")
        extra = _read_meta(bag, store, meta_conns)
        stem = bag.target.name if bag.target.is_dir() else bag.target.stem
        recs = []
        for name, conns in chosen.items():
            u = forced or units_from_topic(name)
            rid = stem if len(chosen) == 1 else f"{stem}__{name.strip('/').replace('/', '_')}"
            recs.append(_topic_recording(bag, store, name, conns, want, u, rid, extra,
                                         has_header="header" in fields,
                                         has_velocity="velocity" in fields))
        return recs


def _read_meta(bag: _Bag, store: Typestore, conns: list[Connection]) -> dict[str, Any]:
    if not conns:
        return {}
    deser = _deserializer(bag, store)
    for _conn, _t, raw in bag.messages(conns[:1], META_TOPIC):
        try:
            text = deser(raw, _STRING).data
            data = json.loads(text)
        except Exception as err:
            raise FormatError(f"{bag.path}:message 0 on {META_TOPIC}: expected a JSON object of "
                              f"metadata, got {_one_line(err)}") from None
        if not isinstance(data, dict):
            raise FormatError(f"{bag.path}:message 0 on {META_TOPIC}: expected a JSON object of "
                              f"metadata, got {type(data).__name__}")
        return {k: v for k, v in data.items() if k in _META_KEYS
                and isinstance(v, str | int | float | bool) and v is not None}
    return {}


def _topic_recording(bag: _Bag, store: Typestore, topic: str, conns: list[Connection],
                     msgtype: str, units: Units, rid: str, extra: Mapping[str, Any], *,
                     has_header: bool, has_velocity: bool) -> Recording:
    path = bag.path
    deser = _deserializer(bag, store)
    names0: tuple[str, ...] | None = None
    current: tuple[str, ...] = ()
    n = 0
    order: list[int] | None = None
    positions: list[np.ndarray] = []
    velocities: list[np.ndarray] | None = [] if has_velocity and units is Units.RAD else None
    stamps: list[int] = []
    bag_times: list[int] = []
    frame_id = ""
    i = -1
    for i, (conn, t_ns, raw) in enumerate(bag.messages(conns, topic)):
        where = f"{path}:message {i} on {topic}"
        try:
            msg: Any = deser(raw, conn.msgtype)
            names = tuple(msg.name)
            pos = np.asarray(msg.position, dtype=np.float64)
            vel = np.asarray(msg.velocity, dtype=np.float64) if velocities is not None else None
            if has_header:
                stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            else:
                stamp = int(t_ns)
        except Exception as err:  # the deserialiser on a corrupt message
            raise FormatError(f"{where}: expected a readable {msgtype}, got "
                              f"{_one_line(err)}") from None
        if names != names0:
            if names0 is None:
                if not names:
                    raise FormatError(f"{where}: expected joint names, got none")
                if len(set(names)) != len(names):
                    dup = next(x for x in names if names.count(x) > 1)
                    raise FormatError(f"{where}: expected unique joint names, got {dup!r} twice")
                names0, n, order = names, len(names), None
                current = names0
                if has_header:
                    frame_id = str(msg.header.frame_id)
            elif len(names) == n and set(names) == set(names0) and len(set(names)) == n:
                order = [names.index(x) for x in names0]  # same joints, another order
            else:
                new = sorted(set(names) - set(names0))
                gone = sorted(set(names0) - set(names))
                diff = (f"new {new[0]!r}" if new else f"no {gone[0]!r}" if gone
                        else f"{len(names)} names")
                raise FormatError(f"{where}: expected the {n} joint names of message 0, "
                                  f"got {diff}")
        else:
            order = None
        if pos.shape != (n,):
            raise FormatError(f"{where}: expected {n} positions for the {n} joint names, "
                              f"got {pos.size}")
        if order is not None:
            pos = pos[order]
        if not np.isfinite(pos).all():
            j = int(np.argmax(~np.isfinite(pos)))
            raise FormatError(f"{where}: expected a finite position for {current[j]!r}, "
                              f"got {pos[j]}")
        if velocities is not None and vel is not None:
            if vel.size == n and np.isfinite(vel).all():
                velocities.append(vel[order] if order is not None else vel)
            elif vel.size not in (0, n):
                raise FormatError(f"{where}: expected 0 or {n} velocities for the {n} joint names, "
                                  f"got {vel.size}")
            else:
                velocities = None  # a message without (finite) velocities: drop them all
        stamps.append(stamp)
        bag_times.append(int(t_ns))
        positions.append(pos)
    if i < 0 or names0 is None:
        raise FormatError(f"{path}: expected at least one message on {topic}, got none")
    st = np.asarray(stamps, dtype=np.int64)
    time_source, what = ("header", "header stamps") if has_header else ("bag", "bag times")
    if has_header and st.size > 1 and not st.any():
        # drivers that never fill the stamp: the recorder's receive times are all there is
        time_source, what = "bag", "bag times (the header stamps are all zero)"
        st = np.asarray(bag_times, dtype=np.int64)
    bad = np.flatnonzero(np.diff(st) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise FormatError(f"{path}:message {k} on {topic}: expected increasing {what}, got "
                          f"{_seconds(int(st[k]))} s after {_seconds(int(st[k - 1]))} s")
    time = (st - st[0]) / 1e9
    values = np.vstack(positions)
    check_plausible(values, names0, units, where=str(path),
                    place=lambda k: f"message {k} on {topic}")
    vel_arr = np.vstack(velocities) if velocities else None
    dt = np.diff(time)
    meta: dict[str, Any] = {
        "source_file": str(path),
        "source_format": f"rosbag{bag.version}",
        "storage": bag.storage,
        "topic": topic,
        "msgtype": msgtype,
        "frame_id": frame_id,
        "time_origin_ns": int(st[0]),
        "time_source": time_source,
        "rate_hz": round(nominal_rate(time), 6) if dt.size else None,
        **extra,
    }
    rec = Recording(id=rid, joint_names=names0, time=time, values=values, units=units,
                    velocities=vel_arr, meta=meta)
    return check_recording(rec, where=f"{path}: topic {topic}")


# --------------------------------------------------------------------------------------------
# describe


def _version_of(path: Path) -> Literal[1, 2]:
    if path.is_dir():
        return 2
    head = _head(path)
    if sniff_rosbag1(head, path):
        return 1
    if _METADATA.match(head) is not None or _is_storage(head):
        return 2
    raise FormatError(f"{path}: expected a ROS bag (a ROS 1 .bag, a ROS 2 bag folder, its "
                      "metadata.yaml or storage file), got a file of another kind")


def describe_bag(path: Path | str) -> dict[str, Any]:
    """What a bag holds, for ``synpipe inspect``; reads no messages.

    Parameters
    ----------
    path : Path
        A ROS 1 ``.bag``, a ROS 2 bag folder, its ``metadata.yaml`` or a storage file.

    Returns
    -------
    dict
        ``path`` (str), ``format`` (``"rosbag1"`` or ``"rosbag2"``), ``storage``
        (``"rosbag1"``, ``"sqlite3"``, ``"mcap"``), ``message_count`` (int), ``start_ns``
        (int, None when empty), ``duration_s`` (float, first to last message), ``topics``
        (list of dicts ``topic``, ``msgtype``, ``count``, sorted by topic) and
        ``joint_state_topics`` (the topics of type :data:`JOINT_STATE`).

    Raises
    ------
    FormatError
        When ``path`` is not a readable bag.
    """
    path = Path(path)
    version = _version_of(path)
    with _Bag(path, version) as bag:
        reader = bag.reader
        try:
            count = int(reader.message_count)
            start = int(reader.start_time) if count else None
            # rosbags' end time is one past the last message
            duration = max(int(reader.end_time) - 1 - int(reader.start_time), 0) / 1e9 if count \
                else 0.0
            topics = bag.topics()
        except Exception as err:
            raise _bad_bag(path, err) from None
    return {
        "path": str(path),
        "format": f"rosbag{version}",
        "storage": bag.storage,
        "message_count": count,
        "start_ns": start,
        "duration_s": duration,
        "topics": [{"topic": t, "msgtype": m, "count": c} for t, m, c in topics],
        "joint_state_topics": [t for t, m, _ in topics if m == JOINT_STATE],
    }


def _describe_part(path: Path) -> str:
    d = describe_bag(path)
    folder = Path(path).parent.name
    return (f"storage file of the ROS 2 bag {folder} ({d['storage']}): {len(d['topics'])} "
            f"topic(s), {d['message_count']} message(s), {d['duration_s']:.3f} s")


# --------------------------------------------------------------------------------------------
# Writer


def _replace_into(tmp: Path, path: Path) -> None:
    """Move the finished ``tmp`` (file or folder) to ``path``, replacing what is there."""
    if path.is_dir() and not path.is_symlink():
        old = tmp.parent / (path.name + ".old")
        os.rename(path, old)
        os.rename(tmp, path)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, path)


def write_jointstate_bag(path: Path | str, rec: Recording, *, topic: str,
                         version: Literal[1, 2], storage: Literal["sqlite3", "mcap"] = "sqlite3",
                         frame_id: str = "") -> None:
    """Write one recording as a ``sensor_msgs/JointState`` topic of a new bag, atomically.

    Parameters
    ----------
    path : Path
        A ``.bag`` file (``version=1``) or a bag folder (``version=2``); it is written beside
        under a temporary name and renamed into place when complete.
    rec : Recording
        ``values``, shape (n_frames, n_joints), become ``position`` (rad, or raw counts for
        ``Units.COUNTS``), ``velocities`` if set become ``velocity``.  Header stamps are
        ``meta["time_origin_ns"]`` (default 1.7e18 ns, November 2023) plus ``time - time[0]``
        rounded to ns; a reader gives ``time - time[0]`` back.  ``meta`` keys ``subject``,
        ``task``, ``object``, ``hand``, ``repetition``, ``object_size_m`` go in one
        :data:`META_TOPIC` message.
    topic : str
        Topic name; its name decides the units a reader assumes (:func:`units_from_topic`), so
        it must have a ``raw`` part exactly when ``rec.units`` is ``Units.COUNTS``.
    version : {1, 2}
        ROS 1 bag or ROS 2 bag folder.
    storage : {"sqlite3", "mcap"}
        Storage of a ROS 2 bag.
    frame_id : str
        ``header.frame_id`` of every message.

    Raises
    ------
    FormatError
        If the recording fails :func:`check_recording`, is in units other than rad or counts,
        the topic's units disagree with ``rec.units``, or two stamps round to the same ns;
        nothing is written then.
    ConfigError
        For a ``version`` or ``storage`` not listed above.
    """
    path = Path(path)
    check_recording(rec)
    if version not in (1, 2):
        raise ConfigError(f"{path}: expected bag version 1 or 2, got {version!r}")
    if storage not in ("sqlite3", "mcap"):
        raise ConfigError(f"{path}: expected storage sqlite3 or mcap, got {storage!r}")
    if rec.units not in _BAG_UNITS:
        raise FormatError(f"{path}: expected joint angles in rad or raw counts, got values in "
                          f"{rec.units.value}")
    if units_from_topic(topic) is not rec.units:
        which = "with" if rec.units is Units.COUNTS else "without"
        raise FormatError(f"{path}: expected a topic name {which} a 'raw' part for values in "
                          f"{rec.units.value}, got {topic!r}")
    time = np.asarray(rec.time, dtype=np.float64)
    origin = int(rec.meta.get("time_origin_ns", 1_700_000_000 * 10**9))
    stamps = origin + np.round((time - time[0]) * 1e9).astype(np.int64)
    if (np.diff(stamps) <= 0).any():
        k = int(np.argmax(np.diff(stamps) <= 0)) + 1
        raise FormatError(f"{path}:frame {k}: expected time stamps at least 1 ns apart, got "
                          f"{time[k]!r} s after {time[k - 1]!r} s")
    meta = {k: rec.meta[k] for k in _META_KEYS if rec.meta.get(k) not in (None, "")}
    values = np.asarray(rec.values, dtype=np.float64)
    vel = None if rec.velocities is None else np.asarray(rec.velocities, dtype=np.float64)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmpdir = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}."))
    try:
        tmp = tmpdir / path.name
        if version == 1:
            _write1(tmp, rec, topic, stamps, values, vel, meta, frame_id)
        else:
            _write2(tmp, rec, topic, stamps, values, vel, meta, frame_id, storage)
        _replace_into(tmp, path)
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


def _write1(tmp: Path, rec: Recording, topic: str, stamps: np.ndarray, values: np.ndarray,
            vel: np.ndarray | None, meta: dict[str, Any], frame_id: str) -> None:
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    JointState, Header, Time = (ts.types[t] for t in (  # noqa: N806 (message classes)
        JOINT_STATE, "std_msgs/msg/Header", "builtin_interfaces/msg/Time"))
    empty = np.empty(0, dtype=np.float64)
    names = list(rec.joint_names)
    with Writer1(tmp) as w:
        if meta:
            mc = w.add_connection(META_TOPIC, _STRING, typestore=ts)
            w.write(mc, int(stamps[0]),
                    ts.serialize_ros1(ts.types[_STRING](data=json.dumps(meta)), _STRING))
        conn = w.add_connection(topic, JOINT_STATE, typestore=ts)
        for i, stamp in enumerate(stamps.tolist()):
            sec, nsec = divmod(stamp, 1_000_000_000)
            msg = JointState(header=Header(seq=i, stamp=Time(sec=sec, nanosec=nsec),
                                           frame_id=frame_id),
                             name=names, position=values[i],
                             velocity=vel[i] if vel is not None else empty, effort=empty)
            w.write(conn, stamp, ts.serialize_ros1(msg, JOINT_STATE))


def _write2(tmp: Path, rec: Recording, topic: str, stamps: np.ndarray, values: np.ndarray,
            vel: np.ndarray | None, meta: dict[str, Any], frame_id: str, storage: str) -> None:
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.LATEST)
    JointState, Header, Time = (ts.types[t] for t in (  # noqa: N806 (message classes)
        JOINT_STATE, "std_msgs/msg/Header", "builtin_interfaces/msg/Time"))
    empty = np.empty(0, dtype=np.float64)
    names = list(rec.joint_names)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer2(tmp, version=Writer2.VERSION_LATEST, storage_plugin=plugin) as w:
        if meta:
            mc = w.add_connection(META_TOPIC, _STRING, typestore=ts)
            w.write(mc, int(stamps[0]),
                    ts.serialize_cdr(ts.types[_STRING](data=json.dumps(meta)), _STRING))
        conn = w.add_connection(topic, JOINT_STATE, typestore=ts)
        for i, stamp in enumerate(stamps.tolist()):
            sec, nsec = divmod(stamp, 1_000_000_000)
            msg = JointState(header=Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=frame_id),
                             name=names, position=values[i],
                             velocity=vel[i] if vel is not None else empty, effort=empty)
            w.write(conn, stamp, ts.serialize_cdr(msg, JOINT_STATE))


# --------------------------------------------------------------------------------------------
# Registry

_OPTIONS = ("topic", "msgtype", "units")

def resembles_rosbag1(head: bytes, path: Path) -> bool:
    """A ROS bag header of another version or with damage (``#ROSBAG V1.2``, ``#ROSBAG V2.1``)."""
    return head.startswith(b"#ROSBAG") and not sniff_rosbag1(head, path)


def resembles_rosbag2(head: bytes, path: Path) -> bool:
    """A YAML file that names ``rosbag2_bagfile_information`` but not at its top."""
    return b"rosbag2_bagfile_information" in head and _METADATA.match(head) is None


register(ReaderSpec(
    format="rosbag1", suffixes=(".bag",), sniff=sniff_rosbag1, read=read_rosbag1,
    resembles=resembles_rosbag1,
    options=_OPTIONS,
    description="ROS 1 bag, sensor_msgs/JointState topics (rad, or raw counts on 'raw' topics)",
))
register(ReaderSpec(
    format="rosbag2", suffixes=(".yaml", ".db3", ".mcap"), sniff=sniff_rosbag2, read=read_rosbag2,
    options=_OPTIONS,
    description="ROS 2 bag (folder: metadata.yaml + sqlite3 or mcap), sensor_msgs/JointState "
                "topics",
    resembles=resembles_rosbag2,
))
register_aux(AuxSpec(format="rosbag2_storage", kind="bag_part", sniff=sniff_bag_part,
                     describe=_describe_part))

