"""Master Motor Map (MMM) motions, the 2.0 layout with sensor plug-ins.

The layout of the KIT MMMCore library (``MotionReaderXML`` / ``MotionWriterXML``), as documented
on mmm.humanoids.kit.edu ("MMM Data Format" and "MMM Sensor Plug-ins")::

    <MMM version="2.0">
      <Motion name="subject_1">
        <Model path="mmm.xml">
          <ModelProcessorConfig type="Winter"><Height>1.7</Height><Mass>75</Mass>
          </ModelProcessorConfig>
        </Model>
        <Sensors>
          <Sensor type="ModelPose" version="1.0">
            <Configuration/>
            <Data>
              <Measurement timestep="0">                          (s)
                <RootPosition>x y z</RootPosition>                (mm)
                <RootRotation>r p y</RootRotation>                (rad)
              </Measurement> ...
            </Data>
          </Sensor>
          <Sensor type="Kinematic" version="1.0">
            <Configuration><Joint name="BLNx_joint"/> ...</Configuration>
            <Data>
              <Measurement timestep="0"><JointPosition>q_0 ... q_n-1</JointPosition>
              </Measurement> ...                                  (rad, Configuration order)
            </Data>
          </Sensor>
          <Sensor type="MoCapMarker"> ... (ignored, as are other sensor types)
        </Sensors>
      </Motion>
      <Motion name="cup"> ... only a ModelPose sensor: an object's trajectory ... </Motion>
    </MMM>

A motion may have several Kinematic sensors (body and each hand, say); their joints are joined
in file order and they must share their time steps.  A motion with no Kinematic sensor is an
object: its name goes to ``meta["object_motions"]`` of every subject recording (as the legacy
reader does) and its root trajectory to ``meta["object_trajectories"]``.  ``<Task>``,
``<Object>``, ``<Subject>``, ``<Repetition>`` and ``<Comment>`` children of ``<Motion>`` are read
as in the legacy layout (synpipe writes them; MMMCore does not).

:func:`synpipe.io.mmm.read_mmm` reads both layouts: it hands a file to
:func:`read_mmm_sensor_layout` when it meets a ``<Sensors>`` element.
"""

from __future__ import annotations

import dataclasses
import gc
import math
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np

from synpipe.errors import FormatError
from synpipe.fsutil import atomic_write
from synpipe.io._xml import quoteattr
from synpipe.io.mmm import (
    _at_line,
    _line_of,
    _parse_error,
    _root_array,
    _xml_text,
    is_mmm_joint,
)
from synpipe.recording import (
    Recording,
    Units,
    check_radians,
    check_recording,
    first_implausible,
)

__all__ = ["ObjectMotion", "read_mmm_sensor_layout", "write_mmm_sensor_layout"]

_BATCH = 4096
_WANT = {"Kinematic": ("JointPosition",), "ModelPose": ("RootPosition", "RootRotation")}
_HEADER_TAGS = ("Task", "Object", "Subject", "Repetition", "Comment", "Height", "Mass", "Text",
                "File")


@dataclasses.dataclass(frozen=True, eq=False)
class ObjectMotion:
    """The root trajectory of an object (a ``<Motion>`` with only a ModelPose sensor).

    Parameters
    ----------
    name : str
        The motion's name (``cup``, ``kitchen_sideboard``).
    time : ndarray, shape (n_frames,)
        Time steps in s, strictly increasing.
    root_position_mm : ndarray, shape (n_frames, 3)
        Root position in mm.
    root_rotation_rad : ndarray, shape (n_frames, 3)
        Root rotation (roll, pitch, yaw) in rad.
    model_file : str, optional
        The object's model (``<Model path=...>``).
    """

    name: str
    time: np.ndarray
    root_position_mm: np.ndarray
    root_rotation_rad: np.ndarray
    model_file: str | None = None

    def to_meta(self) -> dict[str, Any]:
        """JSON-serialisable form, as stored in ``meta["object_trajectories"]``."""
        return {"name": self.name, "model_file": self.model_file,
                "time_s": np.asarray(self.time, dtype=np.float64).tolist(),
                "root_position_mm": np.asarray(self.root_position_mm, np.float64).tolist(),
                "root_rotation_rad": np.asarray(self.root_rotation_rad, np.float64).tolist()}

    @classmethod
    def from_meta(cls, item: Mapping[str, Any]) -> ObjectMotion:
        return cls(name=str(item["name"]), time=np.asarray(item["time_s"], dtype=np.float64),
                   root_position_mm=np.asarray(item["root_position_mm"], dtype=np.float64),
                   root_rotation_rad=np.asarray(item["root_rotation_rad"], dtype=np.float64),
                   model_file=item.get("model_file"))


# --------------------------------------------------------------------------------------------
# Finding lines (only on the way to an error)

_Want = Callable[[str, dict[str, str], int], bool]


def _in_sensor(motion: int, sensor: int, tag: str | None, depth: int, n: int) -> _Want:
    """Predicate: the ``n``-th ``tag`` at ``depth`` inside sensor ``sensor`` of ``motion``.

    ``tag=None`` asks for the ``<Sensor>`` element itself.
    """
    mi = si = k = -1
    section = ""

    def want(t: str, a: dict[str, str], d: int) -> bool:
        nonlocal mi, si, k, section
        if d == 2:
            if t == "Motion":
                mi += 1
                si = -1
            section = ""
        elif d == 3:
            section = t
        elif d == 4 and t == "Sensor" and section == "Sensors" and mi == motion:
            si += 1
            k = -1
            return tag is None and si == sensor
        elif tag is not None and d == depth and t == tag and mi == motion and si == sensor:
            k += 1
            return k == n
        return False

    return want


def _nth_motion(motion: int) -> _Want:
    mi = -1

    def want(t: str, a: dict[str, str], d: int) -> bool:
        nonlocal mi
        if d == 2 and t == "Motion":
            mi += 1
            return mi == motion
        return False

    return want


def _nth_anywhere(tag: str, n: int) -> _Want:
    k = -1

    def want(t: str, a: dict[str, str], d: int) -> bool:
        nonlocal k
        if t == tag:
            k += 1
            return k == n
        return False

    return want


# --------------------------------------------------------------------------------------------
# State of the stream


class _Sensor:
    def __init__(self, motion: _Motion, kind: str, index: int) -> None:
        self.motion = motion
        self.kind = kind
        self.index = index
        self.wanted = _WANT.get(kind, ())
        self.joints: list[str] = []
        self.has_config = False
        self.has_data = False
        self.n = 0  # measurements seen
        self.done = 0  # measurements converted
        self.stamps: list[str] = []
        self.texts: dict[str, list[str | None]] = {t: [] for t in self.wanted}
        self.arrays: dict[str, list[np.ndarray]] = {t: [] for t in self.wanted}
        self.time = np.empty(0)
        self.values: dict[str, np.ndarray] = {}

    @property
    def what(self) -> str:
        return f"the {self.kind} sensor of motion {self.motion.name!r}"

    def ncols(self, tag: str) -> int:
        return len(self.joints) if tag == "JointPosition" else 3

    def fail(self, measurement: int | None, msg: str) -> FormatError:
        """An error at a measurement (or the sensor element when None)."""
        m = self.motion
        if measurement is None:
            line = _line_of(m.path, _in_sensor(m.index, self.index, None, 4, 0))
            return FormatError(f"{_at_line(m.path, line)}: {msg}")
        line = _line_of(m.path, _in_sensor(m.index, self.index, "Measurement", 6, measurement))
        return FormatError(f"{_at_line(m.path, line)}: {msg} (measurement {measurement})")

    def add(self, elem: ET.Element) -> None:
        """A ``<Measurement>`` ended."""
        i = self.n
        stamp = elem.get("timestep")
        if stamp is None:
            raise self.fail(i, f"expected a timestep attribute in <Measurement> of {self.what}, "
                               "got none")
        self.stamps.append(stamp)
        if self.wanted:
            got = dict.fromkeys(self.wanted, 0)
            for child in elem:
                tag = child.tag
                if tag in got:
                    got[tag] += 1
                    self.texts[tag].append(child.text)
            for tag, k in got.items():
                if k != 1:
                    raise self.fail(i, f"expected one <{tag}> in <Measurement> of {self.what}, "
                                       f"got {'none' if k == 0 else k}")
        self.n += 1
        if self.n - self.done >= _BATCH and (self.has_config or self.kind != "Kinematic"):
            self.flush()

    def flush(self) -> None:
        for tag, texts in self.texts.items():
            if texts:
                self.arrays[tag].append(self._numbers(texts, self.ncols(tag), tag))
                texts.clear()
        self.done = self.n

    def _numbers(self, texts: list[str | None], ncols: int, tag: str) -> np.ndarray:
        n = len(texts)
        try:
            # a None (empty element) makes loadtxt raise TypeError: the slow path names it
            arr = np.loadtxt(cast("list[str]", texts), dtype=np.float64, comments=None, ndmin=2)
            if arr.shape == (n, ncols):
                return arr
        except (ValueError, TypeError):
            pass
        out = np.empty((n, ncols))
        for i, text in enumerate(texts):
            parts = text.split() if text else []
            if len(parts) != ncols:
                raise self.fail(self.done + i, f"expected {ncols} value{'s' * (ncols != 1)} in "
                                               f"<{tag}> of {self.what}, got {len(parts)}")
            for k, part in enumerate(parts):
                try:
                    if "_" in part:  # Python's float() takes 1_000, XML number lists do not
                        raise ValueError(part)
                    out[i, k] = float(part)
                except ValueError:
                    raise self.fail(self.done + i, f"expected a number as value {k + 1} of "
                                                   f"<{tag}> of {self.what}, got {part!r}") from None
        return out

    def finish(self) -> bool:
        """Convert and validate; False for an empty Kinematic sensor (no joints, no data)."""
        if self.kind == "Kinematic":
            if not self.has_config and not self.has_data:
                return False
            if not self.joints:
                raise self.fail(None, f"expected a <Configuration> with at least one <Joint> in "
                                      f"{self.what}, got none")
        if self.kind not in _WANT:
            return True
        if self.n == 0:
            raise self.fail(None, f"expected at least one <Measurement> in {self.what}, got none")
        self.flush()
        self.time = self._times()
        for tag in self.wanted:
            parts = self.arrays[tag]
            arr = parts[0] if len(parts) == 1 else np.concatenate(parts)
            bad = ~np.isfinite(arr)
            if bad.any():
                i, k = (int(x) for x in np.argwhere(bad)[0])
                raise self.fail(i, f"expected finite values in <{tag}> of {self.what}, got "
                                   f"{arr[i, k]} as value {k + 1}")
            self.values[tag] = arr
        self.arrays = {}
        checks = ((("JointPosition", self.joints, Units.RAD, None),) if self.kind == "Kinematic"
                  else (("RootPosition", [f"RootPosition.{c}" for c in "xyz"], Units.M, "mm"),
                        ("RootRotation", [f"RootRotation.{c}" for c in "xyz"], Units.RAD, None)))
        for tag, names, units, file_unit in checks:
            bad = first_implausible(self.values[tag], names, units, file_unit=file_unit)
            if bad is not None:
                raise self.fail(bad[0], f"expected {bad[1]} in {self.what}, got {bad[2]}")
        return True

    def _times(self) -> np.ndarray:
        stamps = self.stamps
        try:
            t = np.array([float(s) if "_" not in s else math.nan for s in stamps])
        except ValueError:
            t = None
        if t is None or not np.isfinite(t).all():
            for i, s in enumerate(stamps):
                try:
                    ok = "_" not in s and math.isfinite(float(s))
                except ValueError:
                    ok = False
                if not ok:
                    raise self.fail(i, f"expected a finite number as timestep of <Measurement> "
                                       f"in {self.what}, got {s!r}")
        if t is None:  # unreachable: a stamp float() refuses was named above
            raise self.fail(0, f"expected numbers as timesteps in {self.what}, got text")
        if t[0] < 0:
            raise self.fail(0, f"expected a timestep >= 0 s (times are relative to the start) "
                               f"in {self.what}, got {t[0]:g} s")
        dt = np.diff(t)
        if (dt <= 0).any():
            i = int(np.argmax(dt <= 0)) + 1
            raise self.fail(i, f"expected increasing time steps in {self.what}, got {t[i]:g} s "
                               f"after {t[i - 1]:g} s")
        self.stamps = []
        return t


class _Motion:
    def __init__(self, path: Path, name: str, index: int) -> None:
        self.path = path
        self.name = name
        self.index = index
        self.model_file: str | None = None
        self.subject: str | None = None
        self.height: float | None = None
        self.mass: float | None = None
        self.task: str | None = None
        self.obj: str | None = None
        self.repetition: int | None = None
        self.comments: list[str] = []
        self.sensors: list[_Sensor] = []
        self.has_sensors = False

    def fail(self, msg: str) -> FormatError:
        return FormatError(f"{_at_line(self.path, _line_of(self.path, _nth_motion(self.index)))}: "
                           f"{msg}")


# --------------------------------------------------------------------------------------------
# Reader


def read_mmm_sensor_layout(path: Path) -> list[Recording]:
    """Read every subject motion of an MMM 2.0 (``<Sensors>``) file.

    Parameters
    ----------
    path : Path
        An ``.xml`` file whose root is ``<MMM>``, 2.0 layout (see the module docstring).

    Returns
    -------
    list of Recording
        One per ``<Motion>`` with a Kinematic sensor, in file order.  ``id`` is the file stem
        (plus ``__<motion name>`` when the file has several).  ``joint_names`` are the
        ``<Joint>`` names of the Kinematic sensors' ``<Configuration>`` (joined in file order);
        ``time``, shape (n_frames,), the ``timestep`` attributes in s; ``values``, shape
        (n_frames, n_joints), the ``JointPosition`` values in rad (``units == Units.RAD``);
        ``velocities`` is None.  ``meta`` holds ``source_file``, ``source_format`` (``"mmm"``),
        ``mmm_layout`` (``"sensors"``), ``motion_name``, ``subject`` (``<Subject>`` if given,
        else the motion name), ``model_file`` (``<Model path>``, None if absent), ``rate_hz``
        (None for one frame), ``root_position_mm`` and ``root_rotation_rad`` (ndarrays of
        shape (n_frames, 3), in mm and rad, from a ModelPose sensor if the motion has one),
        when given ``height_m``, ``mass_kg``, ``task``, ``object``, ``repetition`` and
        ``comment``, and when the file has object motions ``object_motions`` (their names)
        and ``object_trajectories`` (per object a dict ``name``, ``model_file``, ``time_s``,
        ``root_position_mm``, ``root_rotation_rad``, lists; ``time_s`` empty for an object
        without ModelPose sensor).

    Raises
    ------
    FormatError
        On one line naming the file and line (and the measurement index): malformed or
        truncated XML, a root other than ``<MMM>``, legacy ``<JointOrder>`` or
        ``<MotionFrames>`` in the file, a sensor without type, a Kinematic sensor without
        joints or measurements, a joint name that is not an MMM joint or appears twice, a
        measurement without ``timestep`` or without (or with two) ``JointPosition`` /
        ``RootPosition`` / ``RootRotation``, the wrong number of values, non-numeric, NaN or
        infinite values, non-increasing time steps, angles that are obviously in degrees,
        Kinematic or ModelPose sensors of one motion at different time steps, two ModelPose
        sensors in a motion, or no motion with joint angles at all.
    """
    path = Path(path)
    try:
        fh = open(path, "rb")
    except OSError as err:
        raise FormatError(f"{path}: expected a readable file, got {err.strerror}") from None
    gc_was_enabled = gc.isenabled()
    gc.disable()  # as in read_mmm: many short-lived objects, no cycles
    try:
        with fh:
            motions = _stream(path, fh)
    except ET.ParseError as err:
        raise _parse_error(path, err) from None
    finally:
        if gc_was_enabled:
            gc.enable()
    return _recordings(path, motions)


def _stream(path: Path, fh: Any) -> list[_Motion]:
    motions: list[_Motion] = []
    stack: list[str] = []
    counts: dict[str, int] = {}
    m: _Motion | None = None
    s: _Sensor | None = None
    data: ET.Element | None = None
    root: ET.Element | None = None
    for event, elem in ET.iterparse(fh, events=("start", "end")):
        tag = elem.tag
        if event == "start":
            stack.append(tag)
            depth = len(stack)
            if tag in _HEADER_TAGS:
                counts[tag] = counts.get(tag, -1) + 1
            if depth >= 6:
                continue
            if depth == 5 and s is not None:
                if tag == "Data":
                    s.has_data = True
                    data = elem
                elif tag == "Configuration":
                    s.has_config = True
            elif depth == 4 and m is not None and stack[2] == "Sensors" and tag == "Sensor":
                kind = elem.get("type")
                if not kind:
                    line = _line_of(path, _in_sensor(m.index, len(m.sensors), None, 4, 0))
                    raise FormatError(f"{_at_line(path, line)}: expected a type attribute in "
                                      f"<Sensor> of motion {m.name!r}, got none")
                s = _Sensor(m, kind, len(m.sensors))
                m.sensors.append(s)
            elif depth == 3 and m is not None:
                if tag == "Model":
                    m.model_file = elem.get("path") or None
                elif tag == "Sensors":
                    m.has_sensors = True
                elif tag in ("JointOrder", "MotionFrames"):
                    raise m.fail(f"expected the MMM 2.0 <Sensors> layout throughout, got a legacy "
                                 f"<{tag}> in motion {m.name!r}")
            elif depth == 2:
                m = _Motion(path, elem.get("name", ""), len(motions)) if tag == "Motion" else None
                if m is not None:
                    motions.append(m)
            elif depth == 1:
                root = elem
                if tag != "MMM":
                    raise FormatError(f"{_at_line(path, _line_of(path, lambda t, a, d: d == 1))}: "
                                      f"expected root element <MMM> (an MMM motion), got <{tag}>")
            continue

        # event == "end"
        depth = len(stack)
        stack.pop()
        if m is None:
            pass
        elif depth == 6 and s is not None:
            parent = stack[-1]
            if parent == "Data" and tag == "Measurement":
                s.add(elem)
                if data is not None:
                    data.clear()  # keep memory flat: drop the finished measurement
            elif parent == "Configuration" and tag == "Joint":
                _joint(path, s, elem)
        elif depth == 4 and tag == "Sensor" and s is not None:
            s = None
            data = None
        elif depth == 5 and s is not None and tag == "Data":
            data = None
        elif tag in _HEADER_TAGS and depth in (3, 4, 5):
            _header(path, m, stack, elem, counts)
        elif depth == 2:
            _finish_motion(m)
            m = None
            if root is not None:
                root.clear()
    return motions


def _joint(path: Path, s: _Sensor, elem: ET.Element) -> None:
    if s.kind != "Kinematic":
        return  # other sensor plug-ins may name joints too; only Kinematic ones are read
    name = elem.get("name")
    m = s.motion
    if not name or not is_mmm_joint(name):
        line = _line_of(path, _in_sensor(m.index, s.index, "Joint", 6, len(s.joints)))
        raise FormatError(f"{_at_line(path, line)}: expected an MMM joint name (e.g. LSx_joint) "
                          f"in <Configuration> of {s.what}, got {name!r}")
    taken = [j for o in m.sensors if o.kind == "Kinematic" for j in o.joints]
    if name in taken:
        line = _line_of(path, _in_sensor(m.index, s.index, "Joint", 6, len(s.joints)))
        raise FormatError(f"{_at_line(path, line)}: expected unique joint names in motion "
                          f"{m.name!r}, got {name!r} twice")
    s.joints.append(name)


def _header(path: Path, m: _Motion, stack: list[str], elem: ET.Element,
            counts: dict[str, int]) -> None:
    """A metadata element (``<Task>``, ``<Height>``, ...) ended; ``stack`` holds its parents."""
    tag, parent = elem.tag, stack[-1]
    text = (elem.text or "").strip()
    if parent == "Motion" and tag in ("Task", "Object", "Subject", "Comment"):
        if text:
            if tag == "Task":
                m.task = text
            elif tag == "Object":
                m.obj = text
            elif tag == "Subject":
                m.subject = text
            else:
                m.comments.append(text)
    elif parent == "Motion" and tag == "Repetition":
        try:
            m.repetition = int(text)
        except ValueError:
            line = _line_of(path, _nth_anywhere(tag, counts[tag]))
            raise FormatError(f"{_at_line(path, line)}: expected an integer in <Repetition>, "
                              f"got {text!r}") from None
    elif parent == "ModelProcessorConfig" and tag in ("Height", "Mass"):
        try:
            value = float(text) if "_" not in text else math.nan
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            line = _line_of(path, _nth_anywhere(tag, counts[tag]))
            raise FormatError(f"{_at_line(path, line)}: expected a finite number in <{tag}>, "
                              f"got {text!r}")
        if tag == "Height":
            m.height = value
        else:
            m.mass = value
    elif parent == "ModelProcessorConfig" and tag == "Subject" and text:
        m.subject = text
    elif parent == "Model" and tag == "File" and text and m.model_file is None:
        m.model_file = text
    elif parent in ("Comments",) and tag == "Text" and text:
        m.comments.append(text)


def _finish_motion(m: _Motion) -> None:
    m.sensors = [s for s in m.sensors if s.finish()]
    kin = [s for s in m.sensors if s.kind == "Kinematic"]
    poses = [s for s in m.sensors if s.kind == "ModelPose"]
    if len(poses) > 1:
        raise poses[1].fail(None, f"expected one ModelPose sensor in motion {m.name!r}, got a "
                                  "second one")
    ref = kin[0] if kin else None
    for s in kin[1:] + poses:
        if ref is None or s is ref:
            continue
        if s.time.shape != ref.time.shape or not np.array_equal(s.time, ref.time):
            if s.time.shape != ref.time.shape:
                got = f"{s.time.size} measurements"
                at: int | None = None
            else:
                at = int(np.argmax(s.time != ref.time))
                got = f"{s.time[at]:g} s, not {ref.time[at]:g} s"
            raise s.fail(at, f"expected {s.what} at the {ref.time.size} time steps of its "
                             f"first Kinematic sensor, got {got}")


def _recordings(path: Path, motions: list[_Motion]) -> list[Recording]:
    subjects = [m for m in motions if any(s.kind == "Kinematic" for s in m.sensors)]
    objects = [m for m in motions if m not in subjects]
    if not subjects:
        first = next((m for m in motions if m.has_sensors), None)
        if first is not None:
            def want(t: str, a: dict[str, str], d: int) -> bool:
                return t == "Sensors" and d == 3

            where = _at_line(path, _line_of(path, want))
            listed = ", ".join(repr(m.name) for m in motions)
            raise FormatError(f"{where}: expected the legacy MMM layout (<JointOrder>, "
                              "<MotionFrames>) or a Kinematic sensor with joints and measurements, "
                              f"got the MMM 2.0 <Sensors> layout with none in motion(s) {listed}")
        line = _line_of(path, lambda t, a, d: d == 1)
        raise FormatError(f"{_at_line(path, line)}: expected a <Motion> with a Kinematic sensor "
                          f"in <MMM>, got {len(motions)} <Motion> without")
    trajectories = []
    for o in objects:
        pose = next((s for s in o.sensors if s.kind == "ModelPose"), None)
        if pose is None:
            empty = np.empty((0, 3))
            item = ObjectMotion(o.name, np.empty(0), empty, empty, o.model_file)
        else:
            item = ObjectMotion(o.name, pose.time, pose.values["RootPosition"],
                                pose.values["RootRotation"], o.model_file)
        trajectories.append(item.to_meta())
    several = len(subjects) > 1
    ids: set[str] = set()
    out = []
    for m in subjects:
        kin = [s for s in m.sensors if s.kind == "Kinematic"]
        names = tuple(j for s in kin for j in s.joints)
        time = kin[0].time
        values = (kin[0].values["JointPosition"] if len(kin) == 1
                  else np.hstack([s.values["JointPosition"] for s in kin]))
        rid = f"{path.stem}__{m.name}" if several else path.stem
        if rid in ids:
            rid = f"{rid}_{m.index}"
        ids.add(rid)
        dt = np.diff(time)
        meta: dict[str, Any] = {
            "source_file": str(path),
            "source_format": "mmm",
            "mmm_layout": "sensors",
            "motion_name": m.name,
            "subject": m.subject or m.name,
            "model_file": m.model_file,
            "rate_hz": round(float(1.0 / np.median(dt)), 6) if dt.size else None,
        }
        pose = next((s for s in m.sensors if s.kind == "ModelPose"), None)
        if pose is not None:
            meta["root_position_mm"] = pose.values["RootPosition"]
            meta["root_rotation_rad"] = pose.values["RootRotation"]
        extras = {"height_m": m.height, "mass_kg": m.mass, "task": m.task, "object": m.obj,
                  "repetition": m.repetition, "comment": "\n".join(m.comments) or None}
        meta.update({k: v for k, v in extras.items() if v is not None})
        if objects:
            meta["object_motions"] = [o.name for o in objects]
            meta["object_trajectories"] = trajectories
        rec = Recording(id=rid, joint_names=names, time=time, values=values, units=Units.RAD,
                        velocities=None, meta=meta)
        out.append(check_recording(rec, where=str(path)))
    return out


# --------------------------------------------------------------------------------------------
# Writer

_FRAMES_PER_CHUNK = 4096


def _check_object(path: Path, obj: ObjectMotion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.asarray(obj.time, dtype=np.float64)
    rp = np.asarray(obj.root_position_mm, dtype=np.float64)
    rr = np.asarray(obj.root_rotation_rad, dtype=np.float64)
    n = t.shape[0] if t.ndim == 1 else -1
    if n < 0 or rp.shape != (n, 3) or rr.shape != (n, 3):
        raise FormatError(f"{path}: expected object {obj.name!r} with time (n,) and root arrays "
                          f"(n, 3), got {t.shape}, {rp.shape}, {rr.shape}")
    if not (np.isfinite(t).all() and np.isfinite(rp).all() and np.isfinite(rr).all()):
        raise FormatError(f"{path}: expected finite trajectory of object {obj.name!r}, got NaN "
                          "or infinite values")
    if (np.diff(t) <= 0).any():
        raise FormatError(f"{path}: expected increasing time of object {obj.name!r}, got a "
                          "step back")
    return t, rp, rr


def _model(path_attr: str | None, meta: Mapping[str, Any] | None, ind: str) -> list[str]:
    attr = f" path={quoteattr(path_attr)}" if path_attr else ""
    height = meta.get("height_m") if meta else None
    mass = meta.get("mass_kg") if meta else None
    if height is None and mass is None:
        return [f"{ind}<Model{attr}/>\n"]
    out = [f"{ind}<Model{attr}>\n", f"{ind}\t<ModelProcessorConfig type='Winter'>\n"]
    if height is not None:
        out.append(f"{ind}\t\t<Height>{float(height)!r}</Height>\n")
    if mass is not None:
        out.append(f"{ind}\t\t<Mass>{float(mass)!r}</Mass>\n")
    out.append(f"{ind}\t</ModelProcessorConfig>\n{ind}</Model>\n")
    return out


def _pose_sensor(time: np.ndarray, rp: np.ndarray, rr: np.ndarray) -> Iterable[str]:
    yield ("\t\t\t<Sensor type='ModelPose' version='1.0'>\n\t\t\t\t<Configuration/>\n"
           "\t\t\t\t<Data>\n")
    fmt = ("\t\t\t\t\t<Measurement timestep='%r'>\n"
           "\t\t\t\t\t\t<RootPosition>%r %r %r</RootPosition>\n"
           "\t\t\t\t\t\t<RootRotation>%r %r %r</RootRotation>\n"
           "\t\t\t\t\t</Measurement>\n")
    table = np.column_stack([time, rp, rr])
    for start in range(0, len(table), _FRAMES_PER_CHUNK):
        yield "".join([fmt % tuple(row) for row in table[start:start + _FRAMES_PER_CHUNK].tolist()])
    yield "\t\t\t\t</Data>\n\t\t\t</Sensor>\n"


def _kinematic_sensor(names: Sequence[str], time: np.ndarray, q: np.ndarray) -> Iterable[str]:
    yield ("\t\t\t<Sensor type='Kinematic' version='1.0'>\n\t\t\t\t<Configuration>\n"
           + "".join(f"\t\t\t\t\t<Joint name={quoteattr(j)}/>\n" for j in names)
           + "\t\t\t\t</Configuration>\n\t\t\t\t<Data>\n")
    fmt = ("\t\t\t\t\t<Measurement timestep='%r'>\n\t\t\t\t\t\t<JointPosition>"
           + " ".join(["%r"] * len(names)) + "</JointPosition>\n\t\t\t\t\t</Measurement>\n")
    table = np.column_stack([time, q])
    for start in range(0, len(table), _FRAMES_PER_CHUNK):
        yield "".join([fmt % tuple(row) for row in table[start:start + _FRAMES_PER_CHUNK].tolist()])
    yield "\t\t\t\t</Data>\n\t\t\t</Sensor>\n"


def write_mmm_sensor_layout(path: Path | str, recordings: Recording | Sequence[Recording], *,
                            objects: Sequence[ObjectMotion] | None = None) -> None:
    """Write recordings (and object trajectories) as one MMM 2.0 file, atomically.

    Parameters
    ----------
    path : Path
        Destination; written to a temporary file in the same folder, then renamed.
    recordings : Recording or sequence of Recording
        One ``<Motion>`` each, with a Kinematic sensor: joint angles in rad, ``values`` of
        shape (n_frames, n_joints) with MMM joint names.  ``meta["subject"]`` (else ``rec.id``)
        names the motion; ``meta["root_position_mm"]`` / ``meta["root_rotation_rad"]``, shape
        (n_frames, 3), give a ModelPose sensor (zeros for the one missing; no ModelPose sensor
        when both are); ``model_file``, ``height_m``, ``mass_kg``, ``task``, ``object`` and
        ``repetition`` are written when present.
    objects : sequence of ObjectMotion, optional
        Object motions (a ModelPose sensor each) written after the subjects.  By default those
        of the first recording's ``meta["object_trajectories"]`` (as read), so that a file
        read and written again keeps its objects.

    Raises
    ------
    FormatError
        If a recording is not in rad, fails :func:`check_recording` or
        :func:`check_radians`, names a non-MMM joint, has root arrays of the wrong shape, two
        recordings share a motion name, or an object trajectory is malformed; nothing is
        written then.

    Notes
    -----
    Every number is written in full (the shortest text that reads back to the same float), so
    a round trip gives the same arrays exactly.
    """
    path = Path(path)
    recs = [recordings] if isinstance(recordings, Recording) else list(recordings)
    if not recs:
        raise FormatError(f"{path}: expected at least one recording to write, got none")
    if objects is None:
        objects = [ObjectMotion.from_meta(o) for o in recs[0].meta.get("object_trajectories", [])]
    parts: list[Iterable[str]] = [["<?xml version='1.0'?>\n<MMM version='2.0'>\n"]]
    seen: set[str] = set()
    for rec in recs:
        q = np.asarray(rec.angles, dtype=np.float64)  # rad, not counts: said before the values
        check_recording(rec)
        n = q.shape[0]
        bad = [j for j in rec.joint_names if not is_mmm_joint(j)]
        if bad:
            raise FormatError(f"{path}: expected MMM joint names (e.g. LSx_joint), got {bad[0]!r}")
        check_radians(q, rec.joint_names, where=str(rec.meta.get("source_file", rec.id)))
        meta = rec.meta
        name = str(meta.get("subject") or rec.id)
        if name in seen:
            raise FormatError(f"{path}: expected one motion per subject name, got {name!r} twice")
        seen.add(name)
        time = np.asarray(rec.time, dtype=np.float64)
        head = [f"\t<Motion name={quoteattr(name)}>\n"]
        for tag, key in (("Task", "task"), ("Object", "object")):
            if meta.get(key) not in (None, ""):
                head.append(f"\t\t<{tag}>{_xml_text(meta[key])}</{tag}>\n")
        if meta.get("repetition") is not None:
            head.append(f"\t\t<Repetition>{int(meta['repetition'])}</Repetition>\n")
        head += _model(str(meta.get("model_file") or "mmm.xml"), meta, "\t\t")
        head.append("\t\t<Sensors>\n")
        parts.append(head)
        if meta.get("root_position_mm") is not None or meta.get("root_rotation_rad") is not None:
            rp = _root_array(meta, "root_position_mm", n, path)
            rr = _root_array(meta, "root_rotation_rad", n, path)
            parts.append(_pose_sensor(time, rp, rr))
        parts.append(_kinematic_sensor(rec.joint_names, time, q))
        parts.append(["\t\t</Sensors>\n\t</Motion>\n"])
    for obj in objects:
        t, rp, rr = _check_object(path, obj)
        body: list[Iterable[str]] = [[f"\t<Motion name={quoteattr(obj.name)}>\n"],
                                     _model(obj.model_file, None, "\t\t"), ["\t\t<Sensors>\n"]]
        if t.size:
            body.append(_pose_sensor(t, rp, rr))
        body.append(["\t\t</Sensors>\n\t</Motion>\n"])
        parts.extend(body)
    parts.append(["</MMM>\n"])

    def chunks() -> Iterable[str]:
        for part in parts:
            yield from part

    atomic_write(path, chunks())
