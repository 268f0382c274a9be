"""Xsens MVN ``.mvnx`` files (MVNX versions 3 and 4): reader and v4 writer.

The layout (MVN User Manual, "MVNX"; the ``mvnx/schema.xsd`` of Xsens), all elements in the
namespace ``http://www.xsens.com/mvn/mvnx`` in both versions::

    <mvnx version="4" xmlns="http://www.xsens.com/mvn/mvnx">
      <mvn version="2019.0.0" build="..."/>
      <comment/>
      <subject label=".." frameRate="60" segmentCount="23" recDate=".." originalFilename=".."
               configuration="UpperBody" userScenario=".." torsoColor="..">   (v4 attributes)
        <segments><segment label="Pelvis" id="1"><points><point label="jL5S1">
            <pos_b>x y z</pos_b>                          (v3: <pos_s>; v3 may add <segmentScale>)
        </point>...</points></segment>...</segments>
        <sensors><sensor label="Pelvis"/>...</sensors>
        <joints><joint label="jL5S1"><connector1>Pelvis/jL5S1</connector1>
                <connector2>L5/jL5S1</connector2></joint>...</joints>
        <frames segmentCount="23" sensorCount="11" jointCount="22">
          <frame time="0" tc=".." ms="0" type="identity">    (v3: index="-3"; also "tpose",
            <orientation>..</orientation><position>..</position>   "tpose-isb" (v4), "npose" (v3))
          </frame>
          <frame time="0" index="0" tc=".." ms="1542082631842" type="normal">
            <orientation>w x y z per segment</orientation>   (segmentCount x 4, unit quaternions)
            <position>x y z per segment</position>            (segmentCount x 3, m)
            <velocity/>, <acceleration/>, ...                 (ignored; v3 sensorAcceleration and
            <jointAngle>x y z per joint</jointAngle>          sensorAngularVelocity, v4
            ...                                               sensorFreeAcceleration)
          </frame>...
        </frames>
      </subject>
      <securityCode code=".."/>
    </mvnx>

``time`` is in ms since the start of the recording, ``ms`` the absolute (Unix) time in ms.
``jointAngle`` holds per joint the ZXY Euler angles (ISB) in **degrees**; they are converted to
rad here, at the edge, and become the recording's ``values``.  Versions 3 and 4 differ only in
what this reader does not use (segment point element names, sensor data, subject attributes,
calibration frame types and their ``index``), so one reader serves both; version 2 (root
``<mvnxInfo>``) and any other version are rejected.

:func:`read_mvnx` streams the file through expat: every finished frame's numbers are kept,
its text dropped, and every error names the line (or the normal frame) where it was found.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any
from xml.parsers import expat

import numpy as np

from synpipe.core.kinematics import (
    elbow_angle_from_directions,
    matrix_from_quaternion,
    points_in_frame,
    quaternion_norm_error,
)
from synpipe.errors import ConfigError, FormatError
from synpipe.fsutil import atomic_write
from synpipe.io._xml import escape, quoteattr
from synpipe.io.registry import ReaderSpec, near_name, register, xml_root
from synpipe.recording import Recording, Units, check_plausible, check_recording, first_implausible

__all__ = [
    "CALIBRATION_TYPES",
    "ELBOW_CHANNELS",
    "MVNX_NAMESPACE",
    "MVNX_VERSIONS",
    "QUATERNION_TOL",
    "XSENS_JOINT_SEGMENTS",
    "read_mvnx",
    "sniff_mvnx",
    "write_mvnx",
]

MVNX_NAMESPACE = "http://www.xsens.com/mvn/mvnx"
MVNX_VERSIONS = ("3", "4")
#: Frame types of the calibration poses: kept in meta, not as recording frames.
CALIBRATION_TYPES = ("identity", "tpose", "tpose-isb", "npose")
#: Largest accepted | ||q|| - 1 | of a segment orientation quaternion.
QUATERNION_TOL = 1e-3

#: Parent and child segment of the 22 joints of the Xsens 23-segment body model (the
#: ``<connector1>``/``<connector2>`` of an MVN export); :func:`write_mvnx` uses it when no
#: ``joint_segments`` are given.
XSENS_JOINT_SEGMENTS: dict[str, tuple[str, str]] = {
    "jL5S1": ("Pelvis", "L5"), "jL4L3": ("L5", "L3"), "jL1T12": ("L3", "T12"),
    "jT9T8": ("T12", "T8"), "jT1C7": ("T8", "Neck"), "jC1Head": ("Neck", "Head"),
    "jRightT4Shoulder": ("T8", "RightShoulder"),
    "jRightShoulder": ("RightShoulder", "RightUpperArm"),
    "jRightElbow": ("RightUpperArm", "RightForeArm"), "jRightWrist": ("RightForeArm", "RightHand"),
    "jLeftT4Shoulder": ("T8", "LeftShoulder"), "jLeftShoulder": ("LeftShoulder", "LeftUpperArm"),
    "jLeftElbow": ("LeftUpperArm", "LeftForeArm"), "jLeftWrist": ("LeftForeArm", "LeftHand"),
    "jRightHip": ("Pelvis", "RightUpperLeg"), "jRightKnee": ("RightUpperLeg", "RightLowerLeg"),
    "jRightAnkle": ("RightLowerLeg", "RightFoot"), "jRightBallFoot": ("RightFoot", "RightToe"),
    "jLeftHip": ("Pelvis", "LeftUpperLeg"), "jLeftKnee": ("LeftUpperLeg", "LeftLowerLeg"),
    "jLeftAnkle": ("LeftLowerLeg", "LeftFoot"), "jLeftBallFoot": ("LeftFoot", "LeftToe"),
}

#: Channels added by ``derive_elbow=True``: seed 004 eq. 9 from the segment origins (shoulder,
#: elbow and wrist joints are the origins of the UpperArm, ForeArm and Hand segments).
ELBOW_CHANNELS: tuple[str, ...] = ("jLeftElbow.angle", "jRightElbow.angle")
_ELBOW_SEGMENTS = (("LeftUpperArm", "LeftForeArm", "LeftHand"),
                   ("RightUpperArm", "RightForeArm", "RightHand"))

_NS_SEP = " "
_FRAME_DATA = ("orientation", "position", "jointAngle")


# --------------------------------------------------------------------------------------------
# Sniffing

def _root_local(head: bytes, path: Path) -> str | None:
    root = xml_root(head, path)
    return None if root is None else root.rpartition(":")[2]


def sniff_mvnx(head: bytes, path: Path) -> bool:
    """True when a file is an XML document whose root element is ``<mvnx>``.

    The root element decides, whatever its prefix, namespace or version (the reader says what
    is wrong with those), after any prolog however long
    (:func:`synpipe.io.registry.xml_root`).

    Parameters
    ----------
    head : bytes
        The first bytes of the file (:data:`synpipe.io.registry.SNIFF_BYTES`).
    path : Path
        The file, read on when a long prolog fills ``head``.
    """
    return _root_local(head, path) == "mvnx"


def resembles_mvnx(head: bytes, path: Path) -> bool:
    """An XML root element one letter off ``<mvnx>`` (or ``<mvnx...>``): a damaged capture."""
    return near_name(_root_local(head, path), "mvnx")


# --------------------------------------------------------------------------------------------
# Reader


class _Frame:
    """What one ``<frame>`` element has told so far."""

    __slots__ = ("attrs", "line", "texts")

    def __init__(self, attrs: dict[str, str], line: int) -> None:
        self.attrs = attrs
        self.line = line
        self.texts: dict[str, str] = {}


class _Parser:
    """The expat handlers and the state of one MVNX file."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.where = str(path)
        self.p = expat.ParserCreate(namespace_separator=_NS_SEP)
        self.p.buffer_text = True
        self.p.StartElementHandler = self.start
        self.p.EndElementHandler = self.end
        self.p.CharacterDataHandler = self.chars
        self.stack: list[str] = []
        self.text: list[str] | None = None
        self.version = ""
        self.mvn: dict[str, str] = {}
        self.comment: list[str] | None = None  # the file's top-level <comment>
        self.subject: dict[str, str] | None = None
        self.subject_line = 0
        self.segments: list[str] = []
        self.sensors: list[str] = []
        self.joints: list[str] = []
        self.connectors: list[list[str]] = []
        self.frames_seen = False
        self.frame: _Frame | None = None
        self.time_ms: list[float] = []
        self.stamp_ms: list[int | None] = []
        self.orient: list[np.ndarray] = []
        self.pos: list[np.ndarray] = []
        self.angles: list[np.ndarray] = []
        self.cal_types: list[str] = []
        self.cal_orient: list[np.ndarray] = []
        self.cal_pos: list[np.ndarray] = []

    # ---------------------------------------------------------------- errors

    def at_line(self, line: int | None = None) -> str:
        return f"{self.where}:line {self.p.CurrentLineNumber if line is None else line}"

    def fail(self, msg: str, line: int | None = None) -> FormatError:
        return FormatError(f"{self.at_line(line)}: {msg}")

    # ---------------------------------------------------------------- handlers

    def local(self, name: str) -> str:
        uri, sep, local = name.rpartition(_NS_SEP)
        if not sep:
            raise self.fail(f"expected elements in the MVNX namespace {MVNX_NAMESPACE}, got "
                            f"<{name}> in no namespace")
        if uri != MVNX_NAMESPACE:
            raise self.fail(f"expected elements in the MVNX namespace {MVNX_NAMESPACE}, got "
                            f"<{local}> in {uri}")
        return local

    def start(self, name: str, attrs: dict[str, str]) -> None:
        depth = len(self.stack)
        if depth == 0:
            self.root(name, attrs)
            self.stack.append("mvnx")
            return
        tag = self.local(name)
        self.stack.append(tag)
        parent = self.stack[-2]
        if depth == 1:
            if tag == "comment":
                self.comment = []
            elif tag == "mvn":
                self.mvn = dict(attrs)
            elif tag == "subject":
                if self.subject is not None:
                    raise self.fail("expected one <subject> per file, got a second")
                self.subject = dict(attrs)
                self.subject_line = self.p.CurrentLineNumber
        elif depth == 3 and parent in ("segments", "sensors", "joints"):
            self.definition(parent, tag, attrs)
        elif depth == 4 and self.stack[2] == "joints" and tag in ("connector1", "connector2"):
            self.text = []
        elif depth == 2 and parent == "subject" and tag == "frames":
            self.frames_start(attrs)
        elif depth == 3 and parent == "frames" and tag == "frame":
            self.frame = _Frame(dict(attrs), self.p.CurrentLineNumber)
        elif depth == 4 and parent == "frame" and tag in _FRAME_DATA and self.frame is not None:
            if tag in self.frame.texts:
                raise self.fail(f"expected one <{tag}> per frame, got a second")
            self.text = []

    def root(self, name: str, attrs: dict[str, str]) -> None:
        uri, sep, local = name.rpartition(_NS_SEP)
        if local != "mvnx":
            raise self.fail(f"expected root element <mvnx> (an Xsens MVNX file), got <{local}>")
        # the version first: an MVNX 2 file (no namespace, <mvnxInfo>) is told it is version 2
        version = attrs.get("version")
        if version not in MVNX_VERSIONS:
            raise self.fail(f"expected MVNX version {' or '.join(MVNX_VERSIONS)}, got "
                            f"{'none' if version is None else repr(version)}")
        if not sep:
            raise self.fail(f"expected the MVNX namespace {MVNX_NAMESPACE} on <mvnx>, got none")
        if uri != MVNX_NAMESPACE:
            raise self.fail(f"expected the MVNX namespace {MVNX_NAMESPACE} on <mvnx>, got {uri}")
        self.version = version

    def definition(self, section: str, tag: str, attrs: dict[str, str]) -> None:
        """A segment, sensor or joint definition inside <subject>."""
        if self.frames_seen:
            raise self.fail(f"expected <{section}> before <frames>, got it after")
        if section == "segments" and tag == "segment":
            label = attrs.get("label", "")
            if not label or label in self.segments:
                raise self.fail(f"expected a unique segment label, got {label!r}")
            self.segments.append(label)
        elif section == "sensors" and tag == "sensor":
            self.sensors.append(attrs.get("label", ""))
        elif section == "joints" and tag == "joint":
            label = attrs.get("label", "")
            if not label or label in self.joints:
                raise self.fail(f"expected a unique joint label, got {label!r}")
            self.joints.append(label)
            self.connectors.append(["", ""])

    def frames_start(self, attrs: dict[str, str]) -> None:
        self.frames_seen = True
        if not self.segments:
            raise self.fail("expected <segments> before <frames>, got no segment")
        if not self.joints:
            raise self.fail("expected <joints> before <frames> (their angles are the recording's "
                            "values), got no joint")
        # sensorCount is not checked: the sensor data are not read
        checks = (("frames", "segmentCount", attrs, len(self.segments), None),
                  ("frames", "jointCount", attrs, len(self.joints), None),
                  ("subject", "segmentCount", self.subject or {}, len(self.segments),
                   self.subject_line))
        for elem, key, a, have, line in checks:
            if key in a and a[key].strip() != str(have):
                raise self.fail(f"expected {key}=\"{have}\" in <{elem}> (the number defined), "
                                f"got {a[key]!r}", line)

    def chars(self, data: str) -> None:
        if self.text is not None:
            self.text.append(data)
        elif self.comment is not None and len(self.stack) == 2 and self.stack[-1] == "comment":
            self.comment.append(data)

    def end(self, name: str) -> None:
        tag = self.stack.pop()
        depth = len(self.stack)
        if self.text is not None and depth == 4:
            text = "".join(self.text)
            self.text = None
            if self.stack[-1] == "frame" and self.frame is not None:
                self.frame.texts[tag] = text
            elif self.stack[-1] == "joint":
                self.connectors[-1][0 if tag == "connector1" else 1] = text.strip()
        elif depth == 3 and tag == "frame" and self.frame is not None:
            self.frame_end(self.frame)
            self.frame = None
        elif depth == 1 and tag == "subject" and not self.frames_seen:
            raise self.fail("expected <frames> in <subject>, got none")

    # ---------------------------------------------------------------- frames

    def numbers(self, fr: _Frame, tag: str, count: int, detail: str, where: str,
                ctx: str) -> np.ndarray:
        text = fr.texts.get(tag)
        if text is None:
            raise FormatError(f"{where}: expected one <{tag}> in each {ctx}, got none")
        parts = text.split()
        if len(parts) != count:
            raise FormatError(f"{where}: expected {count} values in <{tag}> ({detail}), "
                              f"got {len(parts)}")
        try:
            if "_" in text:  # numpy takes 1_000, XML number lists do not
                raise ValueError
            arr = np.array(parts, dtype=np.float64)
        except ValueError:
            for k, part in enumerate(parts):
                try:
                    if "_" in part:
                        raise ValueError(part)
                    float(part)
                except ValueError:
                    raise FormatError(f"{where}: expected a number as value {k + 1} of <{tag}>, "
                                      f"got {part!r}") from None
            raise FormatError(f"{where}: expected numbers in <{tag}>, got text numpy cannot "
                              "read") from None
        bad = ~np.isfinite(arr)
        if bad.any():
            k = int(np.argmax(bad))
            raise FormatError(f"{where}: expected finite values in <{tag}>, got {parts[k]} as "
                              f"value {k + 1} ({self.item(tag, k)})")
        return arr

    def item(self, tag: str, k: int) -> str:
        if tag == "jointAngle":
            return f"{self.joints[k // 3]}.{'xyz'[k % 3]}"
        per = 4 if tag == "orientation" else 3
        comp = ("wxyz" if per == 4 else "xyz")[k % per]
        return f"segment {self.segments[k // per]} {comp}"

    def pose(self, fr: _Frame, where: str, ctx: str) -> tuple[np.ndarray, np.ndarray]:
        n_seg = len(self.segments)
        q = self.numbers(fr, "orientation", 4 * n_seg, f"{n_seg} segments x 4", where,
                         ctx).reshape(n_seg, 4)
        err = quaternion_norm_error(q)
        if (err > QUATERNION_TOL).any():
            s = int(np.argmax(err > QUATERNION_TOL))
            raise FormatError(f"{where}: expected a unit quaternion (| |q| - 1 | <= "
                              f"{QUATERNION_TOL:g}) for segment {self.segments[s]} in "
                              f"<orientation>, got norm {np.linalg.norm(q[s]):.6g}")
        x = self.numbers(fr, "position", 3 * n_seg, f"{n_seg} segments x 3", where,
                         ctx).reshape(n_seg, 3)
        return q, x

    def frame_end(self, fr: _Frame) -> None:
        kind = fr.attrs.get("type")
        if kind in CALIBRATION_TYPES:
            where = f"{self.where}:line {fr.line}"
            if kind in self.cal_types:
                raise FormatError(f"{where}: expected one calibration frame of type {kind!r}, "
                                  "got a second")
            q, x = self.pose(fr, where, f"{kind} frame")
            self.cal_types.append(kind)
            self.cal_orient.append(q)
            self.cal_pos.append(x)
            return
        if kind != "normal":
            known = ", ".join(("normal", *CALIBRATION_TYPES))
            raise FormatError(f"{self.where}:line {fr.line}: expected a frame type among "
                              f"{known}, got {'none' if kind is None else repr(kind)}")
        i = len(self.time_ms)
        where = f"{self.where}:frame {i}"
        raw_t = fr.attrs.get("time")
        t = _float(raw_t)
        if t is None or not math.isfinite(t):
            raise FormatError(f"{where}: expected a time in ms, got "
                              f"{'none' if raw_t is None else repr(raw_t)}")
        if self.time_ms and t <= self.time_ms[-1]:
            raise FormatError(f"{where}: expected increasing time stamps, got {t:g} ms after "
                              f"{self.time_ms[-1]:g} ms")
        raw_ms = fr.attrs.get("ms")
        stamp = None
        if raw_ms is not None:
            if not re.fullmatch(r"\s*-?\d+\s*", raw_ms):
                raise FormatError(f"{where}: expected an integer ms (absolute time), got "
                                  f"{raw_ms!r}")
            stamp = int(raw_ms)
        q, x = self.pose(fr, where, "normal frame")
        n_j = len(self.joints)
        a = self.numbers(fr, "jointAngle", 3 * n_j, f"{n_j} joints x 3", where, "normal frame")
        self.time_ms.append(t)
        self.stamp_ms.append(stamp)
        self.orient.append(q)
        self.pos.append(x)
        self.angles.append(a)

    # ---------------------------------------------------------------- run

    def run(self) -> None:
        try:
            with open(self.path, "rb") as fh:
                self.p.ParseFile(fh)
        except expat.ExpatError as err:
            what = expat.ErrorString(err.code)
            raise FormatError(f"{self.where}:line {err.lineno}: expected well-formed XML, got "
                              f"{what} (column {err.offset + 1})") from None
        except OSError as exc:
            raise FormatError(f"{self.where}: expected a readable file, got {exc.strerror}") \
                from None
        if self.subject is None:
            raise FormatError(f"{self.where}:line {self.p.CurrentLineNumber}: expected a "
                              "<subject> in <mvnx>, got none")
        if not self.time_ms:
            raise FormatError(f"{self.where}:line {self.p.CurrentLineNumber}: expected at least "
                              "one frame of type 'normal', got none")


def _float(s: str | None) -> float | None:
    if s is None or "_" in s:
        return None
    try:
        return float(s)
    except ValueError:
        return None


# --------------------------------------------------------------------------------------------
# Fast path: ElementTree's C parser and bulk number conversion, for well-formed files only


class _Parsed:
    """What :func:`read_mvnx` builds the recording from (by either path)."""

    __slots__ = ("angles", "cal_orient", "cal_pos", "cal_types", "comment", "connectors",
                 "joints", "mvn", "orient", "pos", "rate", "segments", "sensors", "stamp_ms",
                 "subject", "time_ms", "version")

    def __init__(self, *, version: str, mvn: dict[str, str], comment: str,
                 subject: dict[str, str], rate: float, segments: list[str], sensors: list[str],
                 joints: list[str], connectors: list[list[str]], time_ms: np.ndarray,
                 stamp_ms: np.ndarray | None, orient: np.ndarray, pos: np.ndarray,
                 angles: np.ndarray, cal_types: list[str], cal_orient: list[np.ndarray],
                 cal_pos: list[np.ndarray]) -> None:
        self.version, self.mvn, self.comment, self.subject = version, mvn, comment, subject
        self.rate, self.segments, self.sensors, self.joints = rate, segments, sensors, joints
        self.connectors, self.time_ms, self.stamp_ms = connectors, time_ms, stamp_ms
        self.orient, self.pos, self.angles = orient, pos, angles
        self.cal_types, self.cal_orient, self.cal_pos = cal_types, cal_orient, cal_pos


def _parsed_slow(path: Path) -> _Parsed:
    """The expat reader: every check in document order, each error with its line or frame."""
    ps = _Parser(path)
    ps.run()
    subject = ps.subject or {}
    rate = _float(subject.get("frameRate"))
    if rate is None or not math.isfinite(rate) or rate <= 0:
        raise FormatError(f"{path}:line {ps.subject_line}: expected a positive frameRate in "
                          f"<subject>, got {subject.get('frameRate')!r}")
    stamps = (np.asarray(ps.stamp_ms, dtype=np.int64)
              if all(s is not None for s in ps.stamp_ms) else None)
    return _Parsed(version=ps.version, mvn=ps.mvn, comment="".join(ps.comment or []),
                   subject=subject, rate=rate, segments=ps.segments, sensors=ps.sensors,
                   joints=ps.joints, connectors=ps.connectors,
                   time_ms=np.asarray(ps.time_ms, dtype=np.float64), stamp_ms=stamps,
                   orient=np.stack(ps.orient), pos=np.stack(ps.pos), angles=np.stack(ps.angles),
                   cal_types=ps.cal_types, cal_orient=ps.cal_orient, cal_pos=ps.cal_pos)


class _Unsure(Exception):
    """The fast path cannot vouch for the file: the expat reader decides (and says why)."""


_NSB = "{" + MVNX_NAMESPACE + "}"
_T = {t: _NSB + t for t in ("mvnx", "mvn", "comment", "subject", "segments", "segment",
                            "sensors", "sensor", "joints", "joint", "connector1", "connector2",
                            "frames", "frame", *_FRAME_DATA)}
_T_FRAME, _T_ORIENT, _T_POS, _T_ANGLE = (_T[t] for t in ("frame", *_FRAME_DATA))
_CHUNK = 4096  # normal frames whose texts are converted together
_READ = 16 << 10  # bytes fed to the parser at a time
_MS = re.compile(r"\s*-?\d+\s*")
_MS_ALL = re.compile(r"(?:\s*-?\d+\s*,)*")


def _bulk_numbers(texts: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """All numbers of ``texts`` and how many each text holds, as ``str.split`` + ``float`` would.

    Arrow splits on ASCII whitespace and casts each token with a correctly rounded parser
    (the value ``float`` gives); a token that holds anything else (an underscore, other
    whitespace, a word, an empty token) fails the cast, and the expat reader takes over.
    """
    import pyarrow as pa
    import pyarrow.compute as pc

    arr = pa.array(texts, type=pa.string())
    toks = pc.ascii_split_whitespace(arr)
    try:
        flat = pc.cast(toks.flatten(), pa.float64())
    except pa.ArrowInvalid:  # leading or trailing whitespace (empty tokens): trim and retry
        toks = pc.ascii_split_whitespace(pc.ascii_trim_whitespace(arr))
        try:
            flat = pc.cast(toks.flatten(), pa.float64())
        except pa.ArrowInvalid:
            raise _Unsure from None
    if flat.null_count:
        raise _Unsure
    counts = pc.list_value_length(toks).to_numpy(zero_copy_only=False)
    return np.asarray(flat.to_numpy(zero_copy_only=False), dtype=np.float64), counts


#: files below this size go to the expat reader unless pyarrow is loaded already: importing it costs
#: ~0.5 s of CPU, what the expat reader spends on ~20 MB (it reads 0.8 MB in 19 ms), and makes
#: ``synpipe inspect`` on a small file slow to start
_ARROW_MIN_BYTES = 16 << 20


def _worth_arrow(path: Path) -> bool:
    import sys

    try:
        return "pyarrow.compute" in sys.modules or path.stat().st_size >= _ARROW_MIN_BYTES
    except OSError:
        return False  # the expat reader says what is wrong with the file


def _parsed_fast(path: Path) -> _Parsed:
    """:func:`_parsed_fast_or_unsure`, with any surprise (an exception) left to the expat reader."""
    try:
        return _parsed_fast_or_unsure(path)
    except _Unsure:
        raise
    except Exception:  # noqa: BLE001 - malformed, unreadable, ...: the expat reader says what
        raise _Unsure from None


def _parsed_fast_or_unsure(path: Path) -> _Parsed:
    """Read a file whose structure and numbers pass every check, or raise :class:`_Unsure`.

    Strict where the expat reader is lenient (a second ``<frames>``, nested elements in a
    number element, ...): anything unusual goes to the expat reader, which gives the same
    result or the error with its line or frame.
    """
    import xml.etree.ElementTree as ET

    o_t: list[str] = []
    p_t: list[str] = []
    a_t: list[str] = []
    done: list[tuple[np.ndarray, np.ndarray, int]] = []
    times: list[str | None] = []
    stamps: list[str | None] = []
    cal: list[tuple[str | None, _Frame]] = []
    n_frame_elems = 0
    ok_tags = {_T_FRAME}
    sig: list[str] = []
    ix = (0, 0, 0)
    nsb, nsl = _NSB, len(_NSB)

    def flush() -> None:
        n = len(o_t)
        if n:
            done.append((*_bulk_numbers(o_t + p_t + a_t), n))
            o_t.clear()
            p_t.clear()
            a_t.clear()

    try:
        pull: ET.XMLPullParser[Any] = ET.XMLPullParser(events=("end",))
        el: Any = None
        with open(path, "rb") as fh:
            while chunk := fh.read(_READ):
                pull.feed(chunk)
                for _event, el in pull.read_events():  # type: ignore[misc]
                    tag = el.tag
                    if tag == _T_FRAME:
                        n_frame_elems += 1
                        get = el.get
                        kind = get("type")
                        tags = [c.tag for c in el]
                        if kind == "normal":
                            if tags != sig:
                                if any(tags.count(t) != 1 for t in (_T_ORIENT, _T_POS, _T_ANGLE)):
                                    raise _Unsure
                                sig = tags
                                ix = (tags.index(_T_ORIENT), tags.index(_T_POS),
                                      tags.index(_T_ANGLE))
                            eo, ep, ea = el[ix[0]], el[ix[1]], el[ix[2]]
                            if len(eo) or len(ep) or len(ea):
                                raise _Unsure
                            o_t.append(eo.text or "")
                            p_t.append(ep.text or "")
                            a_t.append(ea.text or "")
                            times.append(get("time"))
                            stamps.append(get("ms"))
                            if len(o_t) >= _CHUNK:
                                flush()
                        else:
                            fr = _Frame({}, 0)
                            for c in el:
                                local = c.tag[nsl:]
                                if local in _FRAME_DATA:
                                    if local in fr.texts or len(c):
                                        raise _Unsure
                                    fr.texts[local] = c.text or ""
                            cal.append((kind, fr))
                        el.clear()
                    elif tag not in ok_tags:
                        if tag[:nsl] != nsb:
                            raise _Unsure
                        ok_tags.add(tag)
            pull.close()  # a truncated file fails here
        flush()
        if next(pull.read_events(), None) is not None or el is None:
            raise _Unsure
        root = el  # the last element to end
    except _Unsure:
        raise
    except Exception:  # noqa: BLE001 - malformed, unreadable, ...: the expat reader says what
        raise _Unsure from None

    # the header, checked as the expat reader does
    version = root.get("version")
    if root.tag != _T["mvnx"] or version not in MVNX_VERSIONS:
        raise _Unsure
    mvn: dict[str, str] = {}
    comment = ""
    subject_el = None
    for child in root:
        tag = child.tag
        if tag == _T["subject"]:
            if subject_el is not None:
                raise _Unsure
            subject_el = child
            continue
        if len(child):
            raise _Unsure
        if tag == _T["comment"]:
            comment = child.text or ""
        elif tag == _T["mvn"]:
            mvn = dict(child.attrib)
    if subject_el is None:
        raise _Unsure
    subject = dict(subject_el.attrib)
    segments: list[str] = []
    sensors: list[str] = []
    joints: list[str] = []
    connectors: list[list[str]] = []
    frames_el = None
    for sec in subject_el:
        tag = sec.tag
        if tag == _T["frames"]:
            if frames_el is not None:
                raise _Unsure
            frames_el = sec
        elif tag in (_T["segments"], _T["sensors"], _T["joints"]):
            if frames_el is not None and len(sec):
                raise _Unsure
            for d in sec:
                label = d.get("label", "")
                if tag == _T["segments"] and d.tag == _T["segment"]:
                    if not label or label in segments:
                        raise _Unsure
                    segments.append(label)
                elif tag == _T["sensors"] and d.tag == _T["sensor"]:
                    sensors.append(label)
                elif tag == _T["joints"]:
                    if d.tag == _T["joint"]:
                        if not label or label in joints:
                            raise _Unsure
                        joints.append(label)
                        connectors.append(["", ""])
                    for c in d:
                        if c.tag in (_T["connector1"], _T["connector2"]):
                            if len(c):
                                raise _Unsure
                            if d.tag == _T["joint"]:
                                connectors[-1][0 if c.tag == _T["connector1"] else 1] = \
                                    (c.text or "").strip()
    if frames_el is None or not segments or not joints:
        raise _Unsure
    if sum(1 for f in frames_el if f.tag == _T_FRAME) != n_frame_elems:
        raise _Unsure  # a <frame> somewhere else
    n_seg, n_j = len(segments), len(joints)
    for a, key, have in ((frames_el.attrib, "segmentCount", n_seg),
                         (frames_el.attrib, "jointCount", n_j),
                         (subject, "segmentCount", n_seg)):
        if key in a and a[key].strip() != str(have):
            raise _Unsure
    rate = _float(subject.get("frameRate"))
    if rate is None or not math.isfinite(rate) or rate <= 0:
        raise _Unsure

    # calibration frames, one by one (the expat reader's checks)
    ps = _Parser(path)
    ps.segments, ps.joints = segments, joints
    cal_types: list[str] = []
    cal_orient: list[np.ndarray] = []
    cal_pos: list[np.ndarray] = []
    for kind, fr in cal:
        if kind not in CALIBRATION_TYPES or kind in cal_types:
            raise _Unsure
        try:
            q, x = ps.pose(fr, "", "")
        except FormatError:
            raise _Unsure from None
        cal_types.append(kind)
        cal_orient.append(q)
        cal_pos.append(x)

    # time stamps
    n = len(times)
    if not n or None in times:
        raise _Unsure
    t_str: list[str] = times  # type: ignore[assignment]
    if "_" in "".join(t_str):
        raise _Unsure
    try:
        time_ms = np.array(list(map(float, t_str)), dtype=np.float64)
    except ValueError:
        raise _Unsure from None
    if not np.isfinite(time_ms).all() or (np.diff(time_ms) <= 0).any():
        raise _Unsure
    stamp_ms = None
    if None not in stamps:
        s_str: list[str] = stamps  # type: ignore[assignment]
        joined = ",".join(s_str) + ","
        if joined.count(",") != n or _MS_ALL.fullmatch(joined) is None:
            raise _Unsure
        stamp_ms = np.asarray(list(map(int, s_str)), dtype=np.int64)
    elif any(s is not None and not _MS.fullmatch(s) for s in stamps):
        raise _Unsure

    # the numbers: counts, finiteness, unit quaternions
    per = (4 * n_seg, 3 * n_seg, 3 * n_j)
    parts: list[list[np.ndarray]] = [[], [], []]
    for vals, counts, m in done:
        for k in range(3):
            if (counts[k * m:(k + 1) * m] != per[k]).any():
                raise _Unsure
        start = 0
        for k in range(3):
            parts[k].append(vals[start:start + m * per[k]])
            start += m * per[k]
    orient, pos, angles = (np.concatenate(p).reshape(n, -1) for p in parts)
    if not (np.isfinite(orient).all() and np.isfinite(pos).all() and np.isfinite(angles).all()):
        raise _Unsure
    if (quaternion_norm_error(orient.reshape(n, n_seg, 4)) > QUATERNION_TOL).any():
        raise _Unsure
    return _Parsed(version=version, mvn=mvn, comment=comment, subject=subject, rate=rate,
                   segments=segments, sensors=sensors, joints=joints, connectors=connectors,
                   time_ms=time_ms, stamp_ms=stamp_ms, orient=orient.reshape(n, n_seg, 4),
                   pos=pos.reshape(n, n_seg, 3), angles=angles, cal_types=cal_types,
                   cal_orient=cal_orient, cal_pos=cal_pos)


def read_mvnx(path: Path | str, *, derive_elbow: bool = False) -> list[Recording]:
    """Read an Xsens MVNX file (version 3 or 4) as one recording of joint angles.

    Parameters
    ----------
    path : path
        The ``.mvnx`` file.
    derive_elbow : bool
        Add the channels :data:`ELBOW_CHANNELS`, the elbow angles of seed 004 eq. 9 from the
        origins of the UpperArm, ForeArm and Hand segments (rad; 0 for a straight arm).

    Returns
    -------
    recordings : list of Recording, length 1
        ``units == Units.RAD``; ``joint_names`` ``<jointLabel>.x``, ``.y``, ``.z`` for every
        joint of ``<joints>`` in file order; ``values`` the ``<jointAngle>`` of the normal frames
        converted from degrees to rad, shape (n_frames, 3 n_joints); ``time`` the frames' ``time``
        in s.  ``meta``: ``segment_orientation`` (n_frames, n_segments, 4; w x y z),
        ``segment_position`` (n_frames, n_segments, 3; m), ``segment_names``,
        ``joint_labels``, ``joint_connectors``, ``sensor_names``, ``rate_hz`` (the subject's
        ``frameRate``), ``calibration_frames`` (their types, e.g. identity, tpose, tpose-isb),
        ``calibration_orientation`` / ``calibration_position`` (n_calibration, n_segments,
        4 / 3), ``timestamp_ms`` (absolute times, when every frame has ``ms``),
        ``mvnx_version``, ``mvn_version``, ``subject``, ``configuration``, ``rec_date``,
        ``original_filename``, ``source_file``, ``source_format == "mvnx"``.

    Raises
    ------
    FormatError
        ``<path>:line <n>: ...`` for malformed or truncated XML, an unknown namespace or
        version, inconsistent counts or definitions, or a bad calibration frame;
        ``<path>:frame <i>: ...`` (i counts the normal frames from 0) for a missing element,
        a wrong value count, a value that is not a finite number, a quaternion with
        ``| |q| - 1 | > 1e-3`` (naming the segment), a first time below 0 or a time that does
        not increase, a joint angle beyond 389 degrees (2 pi + 0.5 rad: degrees converted to
        degrees twice?) or a segment position beyond 100 m
        (:func:`synpipe.recording.check_plausible`).
    ConfigError
        For a bad ``derive_elbow`` value.
    """
    path = Path(path)
    if not isinstance(derive_elbow, bool):
        raise ConfigError(f"{path}: expected true or false for reader option 'derive_elbow', "
                          f"got {derive_elbow!r}")
    try:
        if not _worth_arrow(path):
            raise _Unsure
        ps = _parsed_fast(path)
    except _Unsure:
        ps = _parsed_slow(path)
    subject = ps.subject
    rate = ps.rate
    n_seg = len(ps.segments)
    _check_plausible(path, ps)
    time = ps.time_ms / 1000.0
    values = np.deg2rad(ps.angles)
    names = tuple(f"{j}.{c}" for j in ps.joints for c in "xyz")
    orient = ps.orient
    pos = ps.pos
    meta: dict[str, Any] = {
        "source_file": str(path),
        "source_format": "mvnx",
        "mvnx_version": int(ps.version),
        "mvn_version": ps.mvn.get("version"),
        "subject": subject.get("label") or path.stem,
        "rate_hz": rate,
        "segment_names": list(ps.segments),
        "joint_labels": list(ps.joints),
        "joint_connectors": ps.connectors,
        "sensor_names": list(ps.sensors),
        "segment_orientation": orient,
        "segment_position": pos,
        "calibration_frames": list(ps.cal_types),
        "calibration_orientation": (np.stack(ps.cal_orient) if ps.cal_orient
                                    else np.empty((0, n_seg, 4))),
        "calibration_position": (np.stack(ps.cal_pos) if ps.cal_pos
                                 else np.empty((0, n_seg, 3))),
        "joint_angle_convention": "MVNX jointAngle (ZXY Euler, ISB), degrees in the file, rad here",
    }
    comment = ps.comment.strip()
    if comment:
        meta["comment"] = comment
        meta.update(labels_from_comment(comment))
    if ps.stamp_ms is not None:
        meta["timestamp_ms"] = ps.stamp_ms
    for key, attr in (("configuration", "configuration"), ("rec_date", "recDate"),
                      ("original_filename", "originalFilename")):
        if subject.get(attr):
            meta[key] = subject[attr]
    if derive_elbow:
        missing = [s for tri in _ELBOW_SEGMENTS for s in tri if s not in ps.segments]
        if missing:
            raise FormatError(f"{path}: expected segment {missing[0]} to derive the elbow "
                              f"angles, got segments {', '.join(ps.segments[:6])}"
                              f"{' ...' if n_seg > 6 else ''}")
        idx = {s: k for k, s in enumerate(ps.segments)}
        elbow = np.column_stack([
            elbow_angle_from_directions(pos[:, idx[a]], pos[:, idx[f]], pos[:, idx[h]])
            for a, f, h in _ELBOW_SEGMENTS
        ])
        values = np.column_stack([values, elbow])
        names = names + ELBOW_CHANNELS
        meta["elbow_angle"] = "seed 004 eq. 9 from the UpperArm, ForeArm and Hand origins"
    rec = Recording(id=path.stem, joint_names=names, time=time, values=values, units=Units.RAD,
                    meta=meta)
    return [check_recording(rec, where=str(path), relative_time=True)]


def _check_plausible(path: Path, ps: _Parsed) -> None:
    """Time from 0, joint angles plausible in degrees (the file's unit), positions in m.

    Vectorised over the whole file (the numbers are already arrays): no cost per value.
    """
    where = str(path)
    if ps.time_ms[0] < 0:
        raise FormatError(f"{where}:frame 0: expected a time >= 0 ms (MVNX times count from the "
                          f"start), got {ps.time_ms[0]:g} ms")
    names = [f"{j}.{c}" for j in ps.joints for c in "xyz"]
    check_plausible(ps.angles, names, Units.RAD, where=where, file_unit="deg")
    seg = [f"segment {s} {c}" for s in ps.segments for c in "xyz"]
    n = ps.pos.shape[0]
    check_plausible(ps.pos.reshape(n, -1), seg, Units.M, where=where)
    for kind, x in zip(ps.cal_types, ps.cal_pos, strict=True):
        bad = first_implausible(x.reshape(1, -1), seg, Units.M)
        if bad is not None:
            raise FormatError(f"{where}: expected {bad[1]} in the {kind} calibration frame, got "
                              f"{bad[2]}")


# --------------------------------------------------------------------------------------------
# Writer

_LABEL = re.compile(r"[A-Za-z0-9]+")  # the schema's notEmptyStringNoSpecialChars


def _array(x: Any, shape: tuple[int, ...], what: str, path: Path) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.shape != shape:
        raise FormatError(f"{path}: expected {what} of shape {shape}, got {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.argwhere(bad)[0][0])
        raise FormatError(f"{path}:frame {i}: expected finite {what}, got a non-finite value")
    return arr


def _check_quaternions(q: np.ndarray, segments: Sequence[str], path: Path, what: str) -> None:
    err = quaternion_norm_error(q)
    if (err > QUATERNION_TOL).any():
        i, s = (int(v) for v in np.argwhere(err > QUATERNION_TOL)[0])
        raise FormatError(f"{path}:frame {i}: expected unit quaternions in {what}, got norm "
                          f"{np.linalg.norm(q[i, s]):.6g} for segment {segments[s]}")


def _fmt(values: Iterable[float]) -> str:
    return " ".join(f"{v:.6f}" for v in values)


_COMMENT_LABEL = re.compile(r"\b(task|object|repetition)\s*=\s*([^;,\s]+)")


def labels_from_comment(comment: str) -> dict[str, Any]:
    """``task``, ``object`` and ``repetition`` written as ``key=value`` in the file comment.

    MVNX has no field for them; synpipe's writer puts ``task=pour; object=jug;
    repetition=1`` in ``<comment>`` and the reader takes them back from there.
    """
    out: dict[str, Any] = {}
    for key, value in _COMMENT_LABEL.findall(comment):
        out[key] = int(value) if key == "repetition" and value.isdigit() else value
    return out


def write_mvnx(path: Path | str, *, time: np.ndarray, joint_angles: np.ndarray,
               segment_orientation: np.ndarray, segment_position: np.ndarray,
               segment_names: Sequence[str], joint_labels: Sequence[str], rate_hz: float,
               joint_segments: Mapping[str, tuple[str, str]] | None = None,
               calibration: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
               subject: str = "synpipe", start_ms: int = 0, comment: str = "",
               configuration: str = "FullBody") -> None:
    """Write an MVNX version 4 file, atomically.

    Parameters
    ----------
    path : path
        Destination (``.mvnx``); written to a temporary file beside it, then renamed.
    time : ndarray, shape (n_frames,)
        Time in s from the start; written as integer ms, which must increase strictly.
    joint_angles : ndarray, shape (n_frames, n_joints, 3) or (n_frames, 3 n_joints)
        ZXY Euler joint angles in **rad**, written in degrees (MVNX's unit).
    segment_orientation : ndarray, shape (n_frames, n_segments, 4)
        Unit quaternions ``w x y z`` (| |q| - 1 | <= 1e-3).
    segment_position : ndarray, shape (n_frames, n_segments, 3)
        Segment origins in m.
    segment_names : sequence of str, length n_segments
        Letters and digits only (the schema's label pattern).
    joint_labels : sequence of str, length n_joints
    rate_hz : float
        The subject's ``frameRate`` (an integer in MVNX: rounded).
    joint_segments : mapping of joint label to (parent, child) segment, optional
        For ``<connector1>``/``<connector2>``; default :data:`XSENS_JOINT_SEGMENTS`.
    calibration : mapping of frame type to (orientation (n_segments, 4), position
        (n_segments, 3)), optional
        Calibration frames (types ``identity``, ``tpose``, ``tpose-isb``), written first.
    subject, start_ms, comment, configuration
        The subject label, the absolute time (Unix ms) of time 0, the comment and the
        subject's ``configuration``.

    Raises
    ------
    FormatError
        For inconsistent shapes, non-finite values, non-unit quaternions, labels the schema
        does not allow, joints without segments, or time stamps that do not increase in ms.

    Notes
    -----
    Each segment's ``<points>`` hold the joints it connects: at the origin of the child
    segment and, on the parent, at the child origin expressed in the parent's frame in the
    first calibration frame (else the first frame).  Numbers are written with 6 decimals,
    like MVN does.
    """
    path = Path(path)
    t = np.asarray(time, dtype=np.float64)
    if t.ndim != 1 or t.shape[0] == 0:
        raise FormatError(f"{path}: expected time of shape (n_frames,), got {t.shape}")
    n, n_seg, n_j = t.shape[0], len(segment_names), len(joint_labels)
    t = _array(t, (n,), "time", path)
    ja = np.asarray(joint_angles, dtype=np.float64)
    if ja.ndim == 2 and ja.shape == (n, 3 * n_j):
        ja = ja.reshape(n, n_j, 3)
    ja = _array(ja, (n, n_j, 3), "joint angles", path)
    q = _array(segment_orientation, (n, n_seg, 4), "segment orientations", path)
    x = _array(segment_position, (n, n_seg, 3), "segment positions", path)
    _check_quaternions(q, segment_names, path, "segment_orientation")
    bad = [s for s in segment_names if not _LABEL.fullmatch(s)]
    if bad or len(set(segment_names)) != n_seg or n_seg == 0:
        raise FormatError(f"{path}: expected unique segment labels of letters and digits, got "
                          f"{(bad or list(segment_names) or [''])[0]!r}")
    if n_j == 0 or len(set(joint_labels)) != n_j or any(not j for j in joint_labels):
        raise FormatError(f"{path}: expected unique non-empty joint labels, got "
                          f"{list(joint_labels)[:4]}")
    segs = dict(XSENS_JOINT_SEGMENTS if joint_segments is None else joint_segments)
    for j in joint_labels:
        if j not in segs or any(s not in segment_names for s in segs[j]):
            raise FormatError(f"{path}: expected a parent and child segment among the segments "
                              f"for joint {j!r}, got {segs.get(j)}")
    if not math.isfinite(rate_hz) or rate_hz <= 0:
        raise FormatError(f"{path}: expected a positive rate_hz, got {rate_hz!r}")
    ms = np.rint(t * 1000.0).astype(np.int64)
    if (np.diff(ms) <= 0).any() or ms[0] < 0:
        i = int(np.argmax(np.diff(ms) <= 0)) + 1 if (np.diff(ms) <= 0).any() else 0
        raise FormatError(f"{path}:frame {i}: expected non-negative time stamps at least 1 ms "
                          f"apart, got {t[i]:g} s")
    cal: list[tuple[str, np.ndarray, np.ndarray]] = []
    for kind, (cq, cx) in (calibration or {}).items():
        if kind not in ("identity", "tpose", "tpose-isb"):
            raise FormatError(f"{path}: expected calibration types identity, tpose, tpose-isb, "
                              f"got {kind!r}")
        cq = _array(cq, (n_seg, 4), f"{kind} orientations", path)
        cx = _array(cx, (n_seg, 3), f"{kind} positions", path)
        _check_quaternions(cq[None], segment_names, path, f"the {kind} frame")
        cal.append((kind, cq, cx))

    # joint points of each segment (see Notes)
    ref_q, ref_x = (cal[0][1], cal[0][2]) if cal else (q[0], x[0])
    rot = matrix_from_quaternion(ref_q)
    idx = {s: k for k, s in enumerate(segment_names)}
    points: dict[str, list[tuple[str, np.ndarray]]] = {s: [] for s in segment_names}
    connectors = []
    for j in joint_labels:
        parent, child = segs[j]
        pp, pc = idx[parent], idx[child]
        points[child].append((j, np.zeros(3)))
        points[parent].append((j, points_in_frame(ref_x[pc], rot[pp], ref_x[pp])))
        connectors.append((f"{parent}/{j}", f"{child}/{j}"))

    head = [
        '<?xml version="1.0" encoding="UTF-8"?>\n',
        f'<mvnx xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xmlns="{MVNX_NAMESPACE}" '
        f'xsi:schemaLocation="{MVNX_NAMESPACE} {MVNX_NAMESPACE}/schema.xsd" version="4">\n',
        '\t<mvn version="synpipe" build="synpipe write_mvnx"/>\n',
        f"\t<comment>{escape(comment)}</comment>\n",
        f"\t<subject label={quoteattr(subject)} torsoColor=\"#ea6852\" "
        f'frameRate="{int(round(rate_hz))}" segmentCount="{n_seg}" recDate="" '
        f'originalFilename={quoteattr(path.name)} configuration={quoteattr(configuration)} '
        'userScenario="noLevel">\n',
        "\t\t<comment></comment>\n\t\t<segments>\n",
    ]
    for k, s in enumerate(segment_names):
        head.append(f'\t\t\t<segment label="{s}" id="{k + 1}">\n\t\t\t\t<points>\n')
        for label, xyz in points[s] or [("pOrigin", np.zeros(3))]:
            head.append(f"\t\t\t\t\t<point label={quoteattr(label)}>\n"
                        f"\t\t\t\t\t\t<pos_b>{_fmt(xyz)}</pos_b>\n\t\t\t\t\t</point>\n")
        head.append("\t\t\t\t</points>\n\t\t\t</segment>\n")
    head.append("\t\t</segments>\n\t\t<sensors>\n\t\t</sensors>\n\t\t<joints>\n")
    for j, (c1, c2) in zip(joint_labels, connectors, strict=True):
        head.append(f"\t\t\t<joint label={quoteattr(j)}>\n"
                    f"\t\t\t\t<connector1>{escape(c1)}</connector1>\n"
                    f"\t\t\t\t<connector2>{escape(c2)}</connector2>\n\t\t\t</joint>\n")
    head.append(f'\t\t</joints>\n\t\t<frames segmentCount="{n_seg}" sensorCount="0" '
                f'jointCount="{n_j}">\n')
    for kind, cq, cx in cal:
        head.append(f'\t\t\t<frame time="0" tc="00:00:00:00" ms="0" type="{kind}">\n'
                    f"\t\t\t\t<orientation>{_fmt(cq.ravel())}</orientation>\n"
                    f"\t\t\t\t<position>{_fmt(cx.ravel())}</position>\n\t\t\t</frame>\n")

    frame_fmt = (
        '\t\t\t<frame time="%d" index="%d" ms="%d" type="normal">\n'
        "\t\t\t\t<orientation>" + " ".join(["%.6f"] * (4 * n_seg)) + "</orientation>\n"
        "\t\t\t\t<position>" + " ".join(["%.6f"] * (3 * n_seg)) + "</position>\n"
        "\t\t\t\t<jointAngle>" + " ".join(["%.6f"] * (3 * n_j)) + "</jointAngle>\n"
        "\t\t\t</frame>\n"
    )
    deg = np.rad2deg(ja).reshape(n, 3 * n_j)
    table = np.column_stack([q.reshape(n, 4 * n_seg), x.reshape(n, 3 * n_seg), deg])

    def chunks() -> Iterable[str]:
        yield "".join(head)
        for start in range(0, n, 2048):
            rows = table[start:start + 2048].tolist()
            yield "".join(
                frame_fmt % (int(ms[start + r]), start + r, int(start_ms) + int(ms[start + r]),
                             *row)
                for r, row in enumerate(rows))
        yield '\t\t</frames>\n\t</subject>\n\t<securityCode code="synpipe"/>\n</mvnx>\n'

    atomic_write(path, chunks())


register(ReaderSpec(
    format="mvnx", suffixes=(".mvnx",), sniff=sniff_mvnx, read=read_mvnx,
    options=("derive_elbow",),
    description="Xsens MVN MVNX XML v3/v4 (joint angles deg -> rad; segment quaternions, "
                "positions and calibration poses in meta)",
    resembles=resembles_mvnx,
))
