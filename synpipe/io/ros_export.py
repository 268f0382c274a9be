"""Generated motions as a ROS 2 bag of ``trajectory_msgs/msg/JointTrajectory`` (via ``rosbags``).

A motion is one message: ``joint_names``, and one point per frame with ``positions`` (rad),
``velocities`` where the motion has them (rad/s; empty otherwise) and ``time_from_start`` (the
frame's time less the first).  Motions go to the topics they are given, one after another on
the bag's clock: motion i is stamped (header and bag time) at :data:`TIME_ORIGIN_NS` plus the
durations of the motions before it and :data:`GAP_S` after each, so that ``ros2 bag play``
sends each trajectory once the one before has been executed.  Which motion each message is
(its id) is in the bag's ``custom_data`` (``metadata.yaml``): key ``synpipe.<topic>``, the ids
in message order, comma-separated.  Layout and a reading recipe: ``docs/exports.md``.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np

from synpipe.errors import ConfigError, FormatError
from synpipe.recording import Recording, Units

JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
TIME_ORIGIN_NS = 1_700_000_000 * 10**9  # as synpipe's JointState bags (November 2023)
GAP_S = 1.0  # between two motions on the bag's clock
_TOKEN = re.compile(r"[^A-Za-z0-9_]")


def topic_name(*parts: str) -> str:
    """A valid ROS 2 topic from name parts (``/synpipe/<dataset>/<model>/joint_trajectory``): every
    character outside ``[A-Za-z0-9_]`` becomes ``_``, a part starting with a digit gets a ``_``
    in front, no part is empty."""
    tokens = []
    for p in parts:
        t = _TOKEN.sub("_", str(p)) or "_"
        tokens.append(f"_{t}" if t[0].isdigit() else t)
    return "/" + "/".join(tokens)


def _checked(rec: Recording, where: str) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, int]:
    """(time from start, positions, velocities or None, frames left out) of the measured frames."""
    if rec.units is not Units.RAD:
        raise FormatError(f"{where}: expected joint angles in rad for a JointTrajectory, got values in "
                          f"{rec.units.value}")
    t = np.asarray(rec.time, dtype=np.float64)
    q = np.asarray(rec.values, dtype=np.float64)
    qd = None if rec.velocities is None else np.asarray(rec.velocities, dtype=np.float64)
    ok = np.isfinite(q).all(axis=1) & np.isfinite(t)
    if qd is not None and not np.isfinite(qd[ok]).all():  # a point's velocities are all or nothing
        qd = None
    if not ok.any():
        raise FormatError(f"{where}: expected measured frames, got none")
    t, q = t[ok], q[ok]
    if (np.diff(t) <= 0).any():
        k = int(np.argmax(np.diff(t) <= 0)) + 1
        raise FormatError(f"{where}:frame {k}: expected increasing times, got {t[k]!r} s after "
                          f"{t[k - 1]!r} s")
    return t - t[0], q, None if qd is None else qd[ok], int((~ok).sum())


def write_trajectory_bag(path: Path | str, motions: Sequence[tuple[str, Recording]], *,
                         storage: Literal["sqlite3", "mcap"] = "sqlite3") -> dict[str, Any]:
    """Write ``(topic, motion)`` pairs as a new ROS 2 bag folder ``path``, atomically.

    The bag is written under a temporary name beside ``path`` and renamed into place when
    complete; an existing ``path`` is never replaced.  Frames with an unmeasured (NaN) value
    are left out (a JointTrajectory's points need not be uniform in time).

    Returns
    -------
    dict
        ``messages``, ``topics`` (topic -> number of motions), ``points``, ``left_out``
        (frames left out), ``duration_s`` (of the bag's clock).

    Raises
    ------
    ConfigError
        If ``path`` exists, no motion is given, or ``storage`` is not sqlite3 or mcap.
    FormatError
        For a motion not in rad, without measured frames or with times that do not increase.
    """
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    if storage not in ("sqlite3", "mcap"):
        raise ConfigError(f"--storage: expected sqlite3 or mcap, got {storage!r}")
    if path.exists() or path.is_symlink():
        raise ConfigError(f"{path}: expected a new bag folder, got an existing one; remove it or name "
                          "another")
    if not motions:
        raise ConfigError(f"{path}: expected at least one motion to write, got none")
    prepared = [(topic, rec, *_checked(rec, str(rec.meta.get("source_file", rec.id))))
                for topic, rec in motions]
    ts = get_typestore(Stores.LATEST)
    Traj, Point, Header, Time, Duration = (ts.types[t] for t in (  # noqa: N806 (message classes)
        JOINT_TRAJECTORY, "trajectory_msgs/msg/JointTrajectoryPoint", "std_msgs/msg/Header",
        "builtin_interfaces/msg/Time", "builtin_interfaces/msg/Duration"))
    empty = np.empty(0, dtype=np.float64)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    path.parent.mkdir(parents=True, exist_ok=True)
    tmpdir = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}."))
    ids: dict[str, list[str]] = {}
    stamp = TIME_ORIGIN_NS
    points = left_out = 0
    try:
        tmp = tmpdir / path.name
        with Writer2(tmp, version=Writer2.VERSION_LATEST, storage_plugin=plugin) as w:
            conns: dict[str, Any] = {}
            for topic, rec, t, q, qd, lost in prepared:
                if topic not in conns:
                    conns[topic] = w.add_connection(topic, JOINT_TRAJECTORY, typestore=ts)
                ns = np.round(t * 1e9).astype(np.int64)
                pts = [Point(positions=q[i], velocities=qd[i] if qd is not None else empty,
                             accelerations=empty, effort=empty,
                             time_from_start=Duration(sec=int(n // 1_000_000_000),
                                                      nanosec=int(n % 1_000_000_000)))
                       for i, n in enumerate(ns.tolist())]
                sec, nsec = divmod(stamp, 1_000_000_000)
                msg = Traj(header=Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=""),
                           joint_names=list(rec.joint_names), points=pts)
                w.write(conns[topic], stamp, ts.serialize_cdr(msg, JOINT_TRAJECTORY))
                ids.setdefault(topic, []).append(rec.id)
                points += len(pts)
                left_out += lost
                stamp += int(ns[-1]) + int(GAP_S * 1e9)
            for topic, names in ids.items():
                w.set_custom_data(f"synpipe.{topic}", json.dumps(names))  # ids may hold commas
        if path.exists():  # appeared while writing: still not replaced
            raise ConfigError(f"{path}: expected a new bag folder, got one written meanwhile")
        os.rename(tmp, path)
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)
    return {"messages": len(prepared), "topics": {k: len(v) for k, v in ids.items()}, "points": points,
            "left_out": left_out, "duration_s": (stamp - TIME_ORIGIN_NS) / 1e9 - GAP_S}


def _custom_data(path: Path) -> dict[str, str]:
    """The ``custom_data`` of a ROS 2 bag folder's ``metadata.yaml`` (empty if none)."""
    import yaml

    meta = path / "metadata.yaml"
    if not meta.is_file():
        return {}
    doc = yaml.safe_load(meta.read_text()) or {}
    info = doc.get("rosbag2_bagfile_information", {}) if isinstance(doc, dict) else {}
    return {str(k): str(v) for k, v in (info.get("custom_data") or {}).items()}


def read_trajectory_bag(path: Path | str) -> list[tuple[str, str, Recording]]:
    """``(topic, id, motion)`` of every JointTrajectory message of a bag (the inverse of
    :func:`write_trajectory_bag`; the id from ``custom_data``, else ``<topic>#<n>``)."""
    from rosbags.highlevel import AnyReader, AnyReaderError

    path = Path(path)
    out: list[tuple[str, str, Recording]] = []
    try:
        with AnyReader([path]) as reader:
            custom = _custom_data(path)
            conns = [c for c in reader.connections if c.msgtype == JOINT_TRAJECTORY]
            seen: dict[str, int] = {}
            for conn, _, raw in reader.messages(connections=conns):
                msg: Any = reader.deserialize(raw, conn.msgtype)
                n = seen.get(conn.topic, 0)
                seen[conn.topic] = n + 1
                names = _ids(custom.get(f"synpipe.{conn.topic}"))
                rid = names[n] if n < len(names) and names[n] else f"{conn.topic}#{n}"
                pts = msg.points
                t = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in pts])
                q = np.array([p.positions for p in pts], dtype=np.float64).reshape(len(pts), -1)
                vel = [np.asarray(p.velocities) for p in pts]
                qd = np.array(vel, dtype=np.float64) if all(v.size == q.shape[1] for v in vel) else None
                out.append((conn.topic, rid, Recording(id=rid, joint_names=tuple(msg.joint_names), time=t,
                                                       values=q, units=Units.RAD, velocities=qd, meta={})))
    except (AnyReaderError, OSError, ValueError, KeyError) as exc:
        raise FormatError(f"{path}: expected a ROS 2 bag of {JOINT_TRAJECTORY}, got an unreadable one "
                          f"({exc})") from None
    return out


def motions_from_report(report_dir: Path | str, *, dataset: str | None = None,
                        model: str | None = None) -> tuple[list[tuple[str, Recording]], list[str]]:
    """The generated motions a report published (``data/<dataset>.h5``, :mod:`synpipe.io.published`)
    as ``(topic, motion)`` pairs, topic ``/synpipe/<dataset>/<model>/joint_trajectory``, and notes
    on the models left out (not in rad).

    Raises
    ------
    ConfigError
        If the report has no data files, ``dataset`` or ``model`` is not among them, or nothing
        generated motions in rad.
    """
    from synpipe.io.published import read_published_generated

    data = Path(report_dir) / "data"
    files = sorted(data.glob("*.h5")) if data.is_dir() else []
    if not files:
        raise ConfigError(f"{data}: expected the report's data files (<dataset>.h5), got none; run the "
                          "pipeline first (synpipe run)")
    by_ds = {f.stem: f for f in files}
    if dataset is not None and dataset not in by_ds:
        raise ConfigError(f"--dataset: expected one of {', '.join(by_ds)}, got {dataset!r}")
    out: list[tuple[str, Recording]] = []
    notes: list[str] = []
    models_seen: set[str] = set()
    for ds, f in by_ds.items():
        if dataset is not None and ds != dataset:
            continue
        for m, recs in read_published_generated(f).items():
            models_seen.add(m)
            if model is not None and m != model:
                continue
            if recs and recs[0].units is not Units.RAD:
                notes.append(f"{ds}/{m}: left out, its motions are in {recs[0].units.value}, not joint "
                             "angles")
                continue
            out += [(topic_name("synpipe", ds, m, "joint_trajectory"), r) for r in recs]
    if model is not None and model not in models_seen:
        where = f"dataset {dataset}" if dataset else "any dataset"
        raise ConfigError(f"--model: expected a model that generated motions in {where} "
                          f"({', '.join(sorted(models_seen)) or 'none did'}), got {model!r}")
    if not out:
        raise ConfigError(f"{data}: expected generated motions in rad, got none"
                          + (f" ({'; '.join(notes)})" if notes else ""))
    return out, notes


def motions_from_file(path: Path | str) -> list[tuple[str, Recording]]:
    """The motions of one trajectory file (``synpipe generate --primitive``'s ``.angles.csv`` or
    ``.h5``, or any recording synpipe reads) as ``(topic, motion)`` pairs on
    ``/synpipe/joint_trajectory``."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"{path}: expected a trajectory file, got no such file")
    if path.suffix.lower() == ".h5":
        from synpipe.io.store import read_recordings

        recs = read_recordings(path)
    else:
        from synpipe.io.registry import read_any

        recs = read_any(path)
    if not recs:
        raise FormatError(f"{path}: expected at least one trajectory, got none")
    return [(topic_name("synpipe", "joint_trajectory"), r) for r in recs]


def _ids(text: object) -> list[str]:
    """The motion ids a bag's ``custom_data`` entry lists (a JSON list; none for a bag not ours)."""
    try:
        ids = json.loads(str(text)) if text is not None else []
    except ValueError:
        return []
    return [str(i) for i in ids] if isinstance(ids, list) else []
