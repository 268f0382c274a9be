"""Kinect position logs: the Kinect v2 body CSV and the synpipe fingertip + panel CSV.

Kinect v2 body CSV (format ``kinect_body``)
-------------------------------------------
As written by the body-tracking capture of Microsoft's LabanotationSuite: no header, one line
per body frame::

    89810293609,0.0111604,-0.367822,2.69467,2,0.000256572,-0.0594427,2.68357,2,...,2,

a time stamp, then for each of the 25 :data:`KINECT_V2_JOINTS` (the Kinect SDK v2
``JointType`` order) ``x, y, z`` in metres (camera space) and the tracking state
(2 tracked, 1 inferred, 0 not tracked), and a trailing comma (accepted with or without).

**Time stamp unit: 100-ns ticks.**  The stamps are integers whose median step is
about 330,000 in all four real files, with occasional steps of twice that (a dropped frame).
Read as 100-ns ticks (the unit of the SDK's ``RelativeTime`` TimeSpan) that is a 33 ms step,
i.e. the 30 Hz of the Kinect v2 body stream, and 5-7 s per gesture.  Read as milliseconds (the
unit a comment in the recording software names) it would be a 330 s step, a 14-hour
recording of a hand wave sampled every five minutes.  So ``time`` is
``(stamp - stamp[0]) * 1e-7`` s and ``meta["first_timestamp"]`` keeps the raw first stamp.

Joints that are not tracked get NaN positions; inferred joints keep the position the SDK
estimated (``inferred="nan"`` drops them too).  ``meta["tracking_state"]`` holds the state of
every joint in every frame, shape (n_frames, 25), so nothing is used as measured silently.

synpipe Kinect hand CSV (format ``kinect_hand``, ``<name>.hand.csv``)
---------------------------------------------------------------------
The fingertip acquisition of seeds 003 (section 2.1) and 004 (section 2.1): the five
fingertips and the five reference points of a rigid panel worn on the back of the hand,
measured in 3-D by a Kinect in the camera frame.  No real file exists; synpipe defines it::

    # synpipe-kinect-hand 1
    # subject: s01
    # task: tripod
    # object: ball_40mm
    # hand: right
    # rate_hz: 30
    # panel_layout_m: 0.03 0.02 0.02; 0.03 -0.02 0.02; -0.03 -0.02 0.02; -0.03 0.02 0.02; 0 0 0.03
    time_s,thumb_x,thumb_y,thumb_z,index_x,...,little_z,panel1_x,panel1_y,panel1_z,...,panel5_z
    0.000000,0.012345,...

UTF-8, optional BOM, LF/CRLF/CR line endings.  Line 1 is the magic and version.  Header keys
``subject`` and ``task`` (the grasp type) are required; ``object``, ``hand``, ``rate_hz``,
``repetition`` and ``panel_layout_m`` are optional, and so are ``manipulation``,
``manipulation_start_s`` and ``grasp`` for an in-hand manipulation recording (seed 003); any
other key is an error.  Then the
column header (31 columns, exactly as above) and one row per frame: the time in s (strictly
increasing) and 30 finite positions in metres in the camera frame.  A frame in which a point
was not measured is not written.

The reader fits the palm frame to the five panel markers per frame
(:func:`synpipe.core.kinematics.palm_frame_from_markers`) against the panel layout
(``panel_layout_m`` from the header, else :data:`PANEL_LAYOUT_M`) and returns the fingertip
positions in the palm frame.
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.core.derive import nominal_rate
from synpipe.core.kinematics import (
    check_marker_layout,
    elbow_angle_from_directions,
    palm_frame_from_markers,
    points_in_frame,
)
from synpipe.errors import CalibrationError, ConfigError, FormatError
from synpipe.fsutil import atomic_write_text
from synpipe.io._tables import (
    check_columns,
    data_rows,
    near_magic,
    read_lines,
    read_magic_header,
    short,
)
from synpipe.io.registry import ReaderSpec, register
from synpipe.recording import Recording, Units, check_plausible, check_recording

__all__ = [
    "ELBOW_CHANNELS",
    "FINGERTIPS",
    "HAND_MAGIC",
    "KINECT_V2_JOINTS",
    "MAX_PANEL_RMS_M",
    "PANEL_LAYOUT_M",
    "PANEL_MARKERS",
    "TICKS_PER_SECOND",
    "read_kinect_body",
    "read_kinect_hand_csv",
    "sniff_kinect_body",
    "sniff_kinect_hand",
    "write_kinect_body_csv",
    "write_kinect_hand_csv",
]

#: The 25 Kinect v2 body joints in the order of the SDK's ``JointType`` enum and of the
#: LabanotationSuite CSV columns (there: spineB, spineM, neck, head, shoulderL, elbowL,
#: wristL, handL, shoulderR, elbowR, wristR, handR, hipL, kneeL, ankleL, footL, hipR, kneeR,
#: ankleR, footR, spineS, handTL, thumbL, handTR, thumbR).
KINECT_V2_JOINTS: tuple[str, ...] = (
    "SpineBase", "SpineMid", "Neck", "Head",
    "ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft",
    "ShoulderRight", "ElbowRight", "WristRight", "HandRight",
    "HipLeft", "KneeLeft", "AnkleLeft", "FootLeft",
    "HipRight", "KneeRight", "AnkleRight", "FootRight",
    "SpineShoulder", "HandTipLeft", "ThumbLeft", "HandTipRight", "ThumbRight",
)  # fmt: skip

TICKS_PER_SECOND = 10_000_000  # Kinect time stamps are 100-ns ticks (see the module docstring)
TRACKED, INFERRED, NOT_TRACKED = 2, 1, 0

#: Channels of the elbow angles added by ``derive_elbow=True`` (seed 004, eq. 9).
ELBOW_CHANNELS: tuple[str, ...] = ("ElbowLeft.angle", "ElbowRight.angle")
_ELBOW_JOINTS = (("ShoulderLeft", "ElbowLeft", "WristLeft"),
                 ("ShoulderRight", "ElbowRight", "WristRight"))

FINGERTIPS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")
PANEL_MARKERS: tuple[str, ...] = tuple(f"panel{k}" for k in range(1, 6))

#: Default layout of the five reference markers of the hand panel in the palm frame, metres,
#: rows panel1..panel5.  Palm frame (synpipe's convention; seed 004 gives no layout): origin at
#: the centre of the palm, x distal (towards the middle finger), z dorsal (out of the back of
#: the hand), y = z x x.  The panel is a 60 mm x 40 mm plate 20 mm above the origin with a
#: marker at each corner (distal-y+, distal-y-, proximal-y-, proximal-y+) and a fifth on a 10 mm
#: post at its centre, so that the layout is not planar and the fit is well conditioned.
PANEL_LAYOUT_M: tuple[tuple[float, float, float], ...] = (
    (0.030, 0.020, 0.020),
    (0.030, -0.020, 0.020),
    (-0.030, -0.020, 0.020),
    (-0.030, 0.020, 0.020),
    (0.000, 0.000, 0.030),
)

#: Largest accepted root-mean-square distance (m) between the fitted and the measured panel
#: markers of a frame: a few times the ~1.5 mm precision seed 003 (section 2.1) reports for its
#: Kinect; beyond it markers are swapped or the layout is not the panel's.
MAX_PANEL_RMS_M = 0.01

HAND_MAGIC = "# synpipe-kinect-hand"
HAND_VERSION = 1
_HAND_COLUMNS: tuple[str, ...] = ("time_s",) + tuple(
    f"{p}_{c}" for p in FINGERTIPS + PANEL_MARKERS for c in "xyz")
_HAND_REQUIRED = ("subject", "task")
_HAND_OPTIONAL = ("object", "hand", "rate_hz", "repetition", "panel_layout_m", "manipulation",
                  "manipulation_start_s", "grasp")
_HAND_ORDER = ("subject", "task", "object", "hand", "rate_hz", "repetition", "panel_layout_m",
               "manipulation", "manipulation_start_s", "grasp")

_N_JOINTS = len(KINECT_V2_JOINTS)
_BODY_FIELDS = 1 + 4 * _N_JOINTS  # time stamp + 25 x (x, y, z, state)


# --------------------------------------------------------------------------------------------
# helpers


def _number(s: str) -> float | None:
    """``s`` as a float (NaN allowed), None if it is not a number."""
    t = s.strip()
    if not t or "_" in t:
        return None
    try:
        return float(t)
    except ValueError:
        return None


def _recording_id(path: Path, suffixes: Sequence[str]) -> str:
    name = path.name
    for suffix in suffixes:
        if name.lower().endswith(suffix):
            return name[: -len(suffix)]
    return path.stem


def _rate(time: np.ndarray) -> float | None:
    return round(nominal_rate(time), 6) if time.size > 1 else None


def _bool_option(path: Path, name: str, value: Any) -> bool:
    if isinstance(value, bool):
        return value
    raise ConfigError(f"{path}: expected true or false for reader option {name!r}, "
                      f"got {value!r}")


# --------------------------------------------------------------------------------------------
# Kinect v2 body CSV

_BODY_SNIFF = re.compile(rb"\A(?:\xef\xbb\xbf)?\d+,")
_STAMP = re.compile(r"\s*\d+\s*,")
_NUMBER_FIELD = re.compile(r"\s*[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?\s*|\s*(?:nan|NaN)\s*")


def sniff_kinect_body(head: bytes, path: Path) -> bool:
    """True when the first line looks like a Kinect v2 body frame.

    An integer time stamp followed by about 100 comma-separated values (90 to 110 commas:
    a damaged frame is still claimed, so that the reader can say what is wrong with it).
    """
    if _BODY_SNIFF.match(head) is None:
        return False
    first = re.split(rb"\r\n|\r|\n", head, maxsplit=1)[0]
    return 90 <= first.count(b",") <= 110


def _body_row_error(path: Path, n: int, line: str, prev_t: float | None) -> FormatError | None:
    """What is wrong with data line ``n`` (1-based), or None; ``prev_t`` the previous stamp."""
    where = f"{path}:line {n}"
    fields = line.split(",")
    if line.rstrip().endswith(","):
        fields.pop()  # the trailing comma
    if len(fields) != _BODY_FIELDS:
        return FormatError(f"{where}: expected {_BODY_FIELDS} comma-separated values (time stamp "
                           f"+ {_N_JOINTS} joints x (x, y, z, tracking state)), got {len(fields)}")
    ts = fields[0].strip()
    if not re.fullmatch(r"\d+", ts):
        return FormatError(f"{where}: expected an integer time stamp (100-ns ticks), "
                           f"got {short(fields[0], 40)}")
    for j, name in enumerate(KINECT_V2_JOINTS):
        state = _number(fields[4 + 4 * j])
        if state not in (0.0, 1.0, 2.0):
            return FormatError(f"{where}: expected a tracking state 0, 1 or 2 for {name}, got "
                               f"{short(fields[4 + 4 * j], 40)}")
        for c in range(3):
            field = fields[1 + 4 * j + c]
            v = _number(field)
            if v is None:
                return FormatError(f"{where}: expected a number as {'xyz'[c]} of {name}, "
                                   f"got {short(field, 40)}")
            if state != NOT_TRACKED and not math.isfinite(v):
                what = "tracked" if state == TRACKED else "inferred"
                return FormatError(f"{where}: expected a finite {'xyz'[c]} for {name} "
                                   f"({what}), got {short(field, 40)}")
    t = int(ts)
    if prev_t is not None and t <= prev_t:
        return FormatError(f"{where}: expected increasing time stamps, got {t} after "
                           f"{int(prev_t)}")
    return None


def _locate_body_error(path: Path, lines: list[str], start: int = 0) -> FormatError:
    prev: float | None = None
    for i, line in enumerate(lines):
        if i >= start:
            err = _body_row_error(path, i + 1, line, prev)
            if err is not None:
                return err
        ts = line.split(",", 1)[0].strip()
        prev = float(ts) if ts.isdigit() else prev
    return FormatError(f"{path}: expected Kinect v2 body frames, got a block numpy cannot parse")


def read_kinect_body(path: Path | str, *, derive_elbow: bool = False,
                     inferred: str = "keep", origin: str = "spine_base") -> list[Recording]:
    """Read a Kinect v2 body CSV (the LabanotationSuite capture format).

    Parameters
    ----------
    path : path
        The CSV file (see the module docstring).
    derive_elbow : bool
        False (default): ``values`` are the 75 joint positions in m.  True: ``values`` are the
        left and right elbow angles in rad (:data:`ELBOW_CHANNELS`, seed 004 eq. 9 from the
        shoulder, elbow and wrist positions; NaN where one of them is not tracked), and the
        positions move to ``meta["joint_position"]``.  A recording has one unit, so the angles
        are not appended to the positions.
    inferred : {"keep", "nan"}
        What to do with the positions of inferred joints (state 1): keep the SDK's estimate
        (default; the state array marks them) or replace them by NaN like untracked joints.
    origin : {"spine_base", "camera"}
        The frame of the positions.  ``spine_base`` (default): relative to the SpineBase joint
        of the same frame (NaN where it is not tracked), so that where the person stands does
        not dominate a synergy analysis of the body's posture (in the camera frame the global
        position takes most of the variance); the SpineBase trajectory in the camera frame is
        kept in ``meta["spine_base_m"]``.  ``camera``: the sensor's frame, as recorded.

    Returns
    -------
    recordings : list of Recording, length 1
        Without ``derive_elbow``: ``units == Units.M``, ``joint_names`` ``<joint>.x``,
        ``<joint>.y``, ``<joint>.z`` for the 25 :data:`KINECT_V2_JOINTS`, ``values`` shape
        (n_frames, 75) with NaN where a joint is not tracked.  ``time`` in s from the first
        frame.  ``meta``: ``tracking_state`` (int8, shape (n_frames, 25)), ``kinect_joints``,
        ``tracked_fraction`` (share of joint samples in state 2), ``first_timestamp`` (ticks),
        ``timestamp_unit == "100ns"``,
        ``rate_hz`` (from the time stamps, :func:`~synpipe.core.derive.nominal_rate`),
        ``source_file``,
        ``source_format == "kinect_body"``.

    Raises
    ------
    FormatError
        ``<path>:line <n>: expected ..., got ...`` for the first line with a wrong value count,
        a non-integer time stamp, a value that is not a number, a tracking state other than
        0/1/2, a non-finite position of a tracked or inferred joint, a position beyond 100 m
        (millimetres?), or a time stamp that does not increase.
    ConfigError
        For a bad option value.
    """
    path = Path(path)
    derive_elbow = _bool_option(path, "derive_elbow", derive_elbow)
    if inferred not in ("keep", "nan"):
        raise ConfigError(f"{path}: expected 'keep' or 'nan' for reader option 'inferred', "
                          f"got {inferred!r}")
    if origin not in ("spine_base", "camera"):
        raise ConfigError(f"{path}: expected 'spine_base' or 'camera' for reader option 'origin', "
                          f"got {origin!r}")
    lines = read_lines(path)
    if not lines or all(not ln.strip() for ln in lines):
        raise FormatError(f"{path}:line 1: expected a Kinect v2 body frame, got an empty file")
    for i, line in enumerate(lines):
        if not line.strip():
            raise FormatError(f"{path}:line {i + 1}: expected a Kinect v2 body frame, "
                              "got an empty line")
    body = [ln.rstrip()[:-1] if ln.rstrip().endswith(",") else ln for ln in lines]
    if any("_" in ln for ln in body):  # numpy reads 1_0 as 10; CSV numbers have no "_"
        raise _locate_body_error(path, lines)
    # numpy reads a stamp "1e308" or "12.5" as a number; the stamps are integers of digits
    if any(_STAMP.match(ln) is None for ln in body):
        raise _locate_body_error(path, lines)
    try:
        table = np.loadtxt(io.StringIO("\n".join(body)), delimiter=",", dtype=np.float64,
                           comments=None, ndmin=2)
    except ValueError:
        raise _locate_body_error(path, lines) from None
    if table.shape != (len(lines), _BODY_FIELDS):
        raise _locate_body_error(path, lines)
    stamps = table[:, 0]
    block = table[:, 1:].reshape(len(lines), _N_JOINTS, 4)
    pos = block[:, :, :3].copy()
    state = block[:, :, 3]
    measured = state != NOT_TRACKED
    bad = ((stamps != np.floor(stamps)) | (stamps < 0)
           | ~np.isin(state, (0.0, 1.0, 2.0)).all(axis=1)
           | ~(np.isfinite(pos).all(axis=2) | ~measured).all(axis=1))
    bad[1:] |= np.diff(stamps) <= 0
    if bad.any():
        first = int(np.argmax(bad))
        raise _locate_body_error(path, lines, start=first)
    st = state.astype(np.int8)
    pos[st == NOT_TRACKED] = np.nan
    names = tuple(f"{j}.{c}" for j in KINECT_V2_JOINTS for c in "xyz")
    check_plausible(pos.reshape(len(lines), 3 * _N_JOINTS), names, Units.M, where=str(path),
                    place=lambda i: f"line {i + 1}", allow_nan=True)
    if inferred == "nan":
        pos[st == INFERRED] = np.nan
    time = (stamps - stamps[0]) / TICKS_PER_SECOND
    meta: dict[str, Any] = {
        "source_file": str(path),
        "source_format": "kinect_body",
        "rate_hz": _rate(time),
        "kinect_joints": list(KINECT_V2_JOINTS),
        "tracking_state": st,
        "tracked_fraction": float(np.mean(st == TRACKED)),
        "first_timestamp": int(stamps[0]),
        "timestamp_unit": "100ns",
        "inferred": inferred,
    }
    rid = _recording_id(path, (".csv",))
    if not derive_elbow:
        values = pos
        meta["origin"] = origin
        if origin == "spine_base":
            base = pos[:, KINECT_V2_JOINTS.index("SpineBase")]
            values = pos - base[:, None, :]
            meta["spine_base_m"] = base
        return [Recording(id=rid, joint_names=names, time=time,
                          values=values.reshape(len(lines), 3 * _N_JOINTS), units=Units.M,
                          meta=meta)]
    idx = {name: k for k, name in enumerate(KINECT_V2_JOINTS)}
    angles = np.column_stack([
        elbow_angle_from_directions(pos[:, idx[s]], pos[:, idx[e]], pos[:, idx[w]])
        for s, e, w in _ELBOW_JOINTS
    ])
    meta["joint_position"] = pos
    meta["elbow_angle"] = "seed 004 eq. 9: angle between shoulder->elbow and elbow->wrist"
    return [Recording(id=rid, joint_names=ELBOW_CHANNELS, time=time, values=angles,
                      units=Units.RAD, meta=meta)]


def write_kinect_body_csv(path: Path | str, time: np.ndarray, positions: np.ndarray,
                          tracking_state: np.ndarray | None = None, *,
                          first_timestamp: int = 0) -> None:
    """Write a Kinect v2 body CSV (LabanotationSuite layout), atomically.

    Parameters
    ----------
    path : path
        Destination.
    time : ndarray, shape (n_frames,)
        Time stamps in s, written as ``first_timestamp + round(time * 1e7)`` ticks.
    positions : ndarray, shape (n_frames, 25, 3)
        Joint positions in m, :data:`KINECT_V2_JOINTS` order; NaN allowed only where the
        joint is not tracked (written as 0).
    tracking_state : ndarray of int, shape (n_frames, 25), optional
        0, 1 or 2; default 2 (tracked) where the position is finite, 0 elsewhere.
    first_timestamp : int
        Tick count of time 0.

    Raises
    ------
    FormatError
        For wrong shapes, states other than 0/1/2, non-finite positions of tracked or
        inferred joints, or time stamps that do not increase once in ticks.
    """
    path = Path(path)
    t = np.asarray(time, dtype=np.float64)
    pos = np.asarray(positions, dtype=np.float64)
    n = t.shape[0] if t.ndim == 1 else -1
    if t.ndim != 1 or n == 0 or pos.shape != (n, _N_JOINTS, 3):
        raise FormatError(f"{path}: expected time (n_frames,) and positions (n_frames, "
                          f"{_N_JOINTS}, 3), got {t.shape} and {pos.shape}")
    finite = np.asarray(np.isfinite(pos).all(axis=2))
    st = (np.where(finite, TRACKED, NOT_TRACKED) if tracking_state is None
          else np.asarray(tracking_state))
    if st.shape != (n, _N_JOINTS) or not np.isin(st, (0, 1, 2)).all():
        raise FormatError(f"{path}: expected tracking states 0, 1 or 2 of shape "
                          f"({n}, {_N_JOINTS}), got shape {st.shape}")
    bad = (st != NOT_TRACKED) & ~finite
    if bad.any():
        i, j = (int(x) for x in np.argwhere(bad)[0])
        raise FormatError(f"{path}:frame {i}: expected a finite position for the tracked "
                          f"joint {KINECT_V2_JOINTS[j]}, got {pos[i, j].tolist()}")
    if not np.isfinite(t).all():
        raise FormatError(f"{path}: expected finite time stamps, got {t[~np.isfinite(t)][0]}")
    ticks = int(first_timestamp) + np.rint(t * TICKS_PER_SECOND).astype(np.int64)
    if (np.diff(ticks) <= 0).any() or ticks[0] < 0:
        i = int(np.argmax(np.diff(ticks) <= 0)) + 1 if (np.diff(ticks) <= 0).any() else 0
        raise FormatError(f"{path}:frame {i}: expected increasing non-negative time stamps, "
                          f"got {t[i]:g} s")
    out = np.where(finite[:, :, None], pos, 0.0)
    rows = []
    for i in range(n):
        parts = [str(int(ticks[i]))]
        for j in range(_N_JOINTS):
            x, y, z = out[i, j]
            parts.append(f"{x:.6g},{y:.6g},{z:.6g},{int(st[i, j])}")
        rows.append(",".join(parts) + ",\n")
    atomic_write_text(path, "".join(rows))


# --------------------------------------------------------------------------------------------
# synpipe Kinect hand CSV (fingertips + panel markers)


def sniff_kinect_hand(head: bytes, path: Path) -> bool:
    """True iff ``head`` starts with ``# synpipe-kinect-hand`` (after an optional UTF-8 BOM)."""
    if head.startswith(b"\xef\xbb\xbf"):
        head = head[3:]
    return head.startswith(HAND_MAGIC.encode("ascii"))


def _parse_layout(text: str) -> np.ndarray:
    """``x y z; x y z; ...`` as an array (ValueError when malformed)."""
    rows = [r.split() for r in text.split(";")]
    if any(len(r) != 3 for r in rows):
        raise ValueError("expected 'x y z' triples separated by ';'")
    out = np.array([[float(v) for v in r] for r in rows], dtype=np.float64)
    return out


def _format_layout(layout: np.ndarray) -> str:
    return "; ".join(" ".join(f"{v:.6g}" for v in row) for row in layout.tolist())


def _check_layout(layout: Any, err: Callable[[str], Exception]) -> np.ndarray:
    try:
        arr = np.asarray(layout, dtype=np.float64)
    except (ValueError, TypeError):
        raise err(f"expected a panel layout of 5 points x y z in m, got {short(repr(layout), 40)}"
                  ) from None
    if arr.shape != (len(PANEL_MARKERS), 3):
        raise err(f"expected a panel layout of shape ({len(PANEL_MARKERS)}, 3) in m, "
                  f"got {arr.shape}")
    try:
        return check_marker_layout(arr)
    except CalibrationError as exc:
        raise err(str(exc)) from None


def _hand_header_value(key: str, value: str, err: Callable[[str], FormatError]) -> Any:
    if key == "rate_hz":
        x = _number(value)
        if x is None or not math.isfinite(x) or x <= 0:
            raise err(f"expected a positive number for rate_hz, got {short(value, 40)}")
        return x
    if key == "manipulation_start_s":
        x = _number(value)
        if x is None or not math.isfinite(x) or x < 0:
            raise err(f"expected a time >= 0 (s) for manipulation_start_s, got {short(value, 40)}")
        return x
    if key == "repetition":
        if not re.fullmatch(r"[+-]?\d+", value):
            raise err(f"expected an integer for repetition, got {short(value, 40)}")
        return int(value)
    if key == "panel_layout_m":
        try:
            layout = _parse_layout(value)
        except ValueError:
            raise err("expected panel_layout_m as 5 'x y z' triples separated by ';', "
                      f"got {short(value, 40)}") from None
        return _check_layout(layout, err)
    if not value:
        raise err(f"expected a value for {key}, got an empty one")
    return value


def _hand_row_error(path: Path, n: int, line: str, prev_t: float) -> FormatError | None:
    where = f"{path}:line {n}"
    fields = line.split(",")
    if len(fields) != len(_HAND_COLUMNS):
        return FormatError(f"{where}: expected {len(_HAND_COLUMNS)} comma-separated values "
                           f"(time_s + 5 fingertips + 5 panel markers x 3), got {len(fields)}")
    for col, field in zip(_HAND_COLUMNS, fields, strict=True):
        v = _number(field)
        if v is None or not math.isfinite(v):
            what = "a time in s" if col == "time_s" else f"a finite position in m for {col}"
            return FormatError(f"{where}: expected {what}, got {short(field, 40)}")
    t = float(fields[0])
    if t <= prev_t:
        return FormatError(f"{where}: expected increasing time stamps, got {t:g} s after "
                           f"{prev_t:g} s")
    return None


def read_kinect_hand_csv(path: Path | str, *, layout: Any = None,
                         max_residual_m: float = MAX_PANEL_RMS_M) -> list[Recording]:
    """Read a synpipe Kinect hand CSV: fingertips in the palm frame.

    Parameters
    ----------
    path : path
        A ``<name>.hand.csv`` file (see the module docstring).
    layout : array_like, shape (5, 3), optional
        Panel marker layout in the palm frame (m); overrides the header's ``panel_layout_m``,
        which overrides :data:`PANEL_LAYOUT_M`.
    max_residual_m : float
        Largest accepted rms distance between fitted and measured panel markers in a frame.

    Returns
    -------
    recordings : list of Recording, length 1
        ``units == Units.M``; ``joint_names`` ``thumb.x`` ... ``little.z`` (15); ``values`` the
        fingertip positions in the palm frame, shape (n_frames, 15).  ``meta`` holds the header
        keys, ``palm_rotation`` (n_frames, 3, 3; palm -> camera), ``palm_origin_m``
        (n_frames, 3; camera frame), ``panel_rms_m`` (n_frames,), ``fingertips_camera_m`` and
        ``panel_camera_m`` (n_frames, 5, 3) as measured, ``panel_layout_m`` (the layout used),
        ``rate_hz``, ``source_file``, ``source_format == "kinect_hand"``.

    Raises
    ------
    FormatError
        ``<path>:line <n>: expected ..., got ...`` for any departure from the format, and for
        a frame whose panel markers do not fit the layout within ``max_residual_m``.
    ConfigError
        For a bad ``layout`` or ``max_residual_m`` option.
    """
    path = Path(path)
    opt_layout = None
    if layout is not None:
        opt_layout = _check_layout(layout, lambda m: ConfigError(f"{path}: reader option "
                                                                 f"'layout': {m}"))
    limit = _number(str(max_residual_m)) if not isinstance(max_residual_m, bool) else None
    if limit is None or not math.isfinite(limit) or limit <= 0:
        raise ConfigError(f"{path}: expected a positive number of metres for reader option "
                          f"'max_residual_m', got {max_residual_m!r}")
    lines = read_lines(path)

    def err(n: int) -> Callable[[str], FormatError]:
        return lambda msg: FormatError(f"{path}:line {n}: {msg}")

    header, _, n = read_magic_header(lines, err, magic=HAND_MAGIC, version=HAND_VERSION,
                                  required=_HAND_REQUIRED, optional=_HAND_OPTIONAL,
                                  order=_HAND_ORDER, parse=_hand_header_value, clip=40)
    if n >= len(lines):
        raise err(n + 1)("expected the column header 'time_s,thumb_x,...,panel5_z', "
                         "got end of file")
    columns = [c.strip() for c in lines[n].split(",")]
    check_columns(columns, _HAND_COLUMNS, err, n + 1, "time_s,thumb_x,...,panel5_z")
    body, first_line = data_rows(lines, n + 1, err)

    def locate(start: int = 0) -> FormatError:
        prev = -math.inf
        for i, line in enumerate(body):
            if i >= start:
                e = _hand_row_error(path, first_line + i, line, prev)
                if e is not None:
                    return e
            t = _number(line.split(",", 1)[0])
            prev = t if t is not None else prev
        return FormatError(f"{path}: expected a well-formed data block, got one numpy "
                           "cannot parse")

    if any("_" in ln for ln in body):  # numpy reads 1_0 as 10; CSV numbers have no "_"
        raise locate()
    try:
        table = np.loadtxt(io.StringIO("\n".join(body)), delimiter=",", dtype=np.float64,
                           comments=None, ndmin=2)
    except ValueError:
        raise locate() from None
    if table.shape != (len(body), len(_HAND_COLUMNS)):
        raise locate()
    bad = np.asarray(~np.isfinite(table).all(axis=1))
    bad[1:] |= np.diff(table[:, 0]) <= 0
    if bad.any():
        raise locate(int(np.argmax(bad)))

    check_plausible(table[:, 1:], _HAND_COLUMNS[1:], Units.M, where=str(path),
                    place=lambda i: f"line {first_line + i}")
    time = np.ascontiguousarray(table[:, 0])
    pts = table[:, 1:].reshape(len(body), 10, 3)
    tips, panel = pts[:, :5], pts[:, 5:]
    used = (opt_layout if opt_layout is not None
            else header.get("panel_layout_m", np.asarray(PANEL_LAYOUT_M)))
    R, p, rms = palm_frame_from_markers(panel, used)
    over = rms > limit
    if over.any():
        i = int(np.argmax(over))
        raise err(first_line + i)(
            f"expected the 5 panel markers to fit the panel layout (rms <= "
            f"{limit * 1000:g} mm), got {rms[i] * 1000:.3g} mm; are markers swapped or is the "
            "layout not the panel's?")
    local = points_in_frame(tips, R, p)
    meta: dict[str, Any] = {k: v for k, v in header.items() if k != "panel_layout_m"}
    meta.update({
        "source_file": str(path),
        "source_format": "kinect_hand",
        "palm_rotation": R,
        "palm_origin_m": p,
        "panel_rms_m": rms,
        "fingertips_camera_m": tips.copy(),
        "panel_camera_m": panel.copy(),
        "panel_layout_m": np.asarray(used, dtype=np.float64).tolist(),
    })
    if "rate_hz" not in meta:
        meta["rate_hz"] = _rate(time)
    names = tuple(f"{f}.{c}" for f in FINGERTIPS for c in "xyz")
    rec = Recording(id=_recording_id(path, (".hand.csv", ".csv")), joint_names=names, time=time,
                    values=local.reshape(len(body), 15), units=Units.M, meta=meta)
    return [check_recording(rec, where=str(path))]


def write_kinect_hand_csv(path: Path | str, time: np.ndarray, fingertips: np.ndarray,
                          panel: np.ndarray, *, subject: str, task: str,
                          layout: np.ndarray | None = None,
                          extra: Mapping[str, Any] | None = None) -> None:
    """Write a synpipe Kinect hand CSV, atomically.

    Parameters
    ----------
    path : path
        Destination, conventionally ``<name>.hand.csv``.
    time : ndarray, shape (n_frames,)
        Time stamps in s (written with 6 decimals; must stay strictly increasing).
    fingertips : ndarray, shape (n_frames, 5, 3)
        Thumb, index, middle, ring, little fingertip positions in the camera frame, m.
    panel : ndarray, shape (n_frames, 5, 3)
        The five panel markers in the camera frame, m (e.g.
        ``points_from_frame(layout, R, p)`` for a simulated palm pose ``R, p``).
    subject, task : str
        Required header values (task is the grasp type).
    layout : ndarray, shape (5, 3), optional
        Written as ``panel_layout_m`` when given (the reader then uses it).
    extra : mapping, optional
        Optional header keys ``object``, ``hand``, ``rate_hz``, ``repetition``; for an in-hand
        manipulation recording ``manipulation`` (which), ``manipulation_start_s`` (where it
        begins) and ``grasp`` (the grasp recording it starts from).

    Raises
    ------
    FormatError
        For wrong shapes, non-finite values, time stamps that do not increase at 1 us, a
        header value that is empty or spans lines, or an unknown header key.
    """
    path = Path(path)
    t = np.asarray(time, dtype=np.float64)
    tips = np.asarray(fingertips, dtype=np.float64)
    pan = np.asarray(panel, dtype=np.float64)
    n = t.shape[0] if t.ndim == 1 else -1
    if t.ndim != 1 or n == 0 or tips.shape != (n, 5, 3) or pan.shape != (n, 5, 3):
        raise FormatError(f"{path}: expected time (n_frames,), fingertips and panel "
                          f"(n_frames, 5, 3), got {t.shape}, {tips.shape}, {pan.shape}")
    table = np.column_stack([t, tips.reshape(n, 15), pan.reshape(n, 15)])
    bad = ~np.isfinite(table)
    if bad.any():
        i, j = (int(x) for x in np.argwhere(bad)[0])
        raise FormatError(f"{path}:frame {i}: expected a finite value for {_HAND_COLUMNS[j]}, "
                          f"got {table[i, j]}")
    t_txt = [f"{x:.6f}" for x in t]
    t_round = np.array([float(x) for x in t_txt])
    if (np.diff(t_round) <= 0).any():
        i = int(np.argmax(np.diff(t_round) <= 0)) + 1
        raise FormatError(f"{path}:frame {i}: expected time stamps at least 1 us apart, got "
                          f"{t[i]:g} s after {t[i - 1]:g} s")
    extra = dict(extra or {})
    allowed = ("object", "hand", "rate_hz", "repetition", "manipulation", "manipulation_start_s",
               "grasp")
    unknown = sorted(set(extra) - set(allowed))
    if unknown:
        raise FormatError(f"{path}: expected extra header keys among {', '.join(allowed)}, "
                          f"got {unknown[0]!r}")
    values: dict[str, Any] = {"subject": subject, "task": task, **extra}
    if layout is not None:
        values["panel_layout_m"] = _format_layout(
            _check_layout(layout, lambda m: FormatError(f"{path}: {m}")))
    header = [f"{HAND_MAGIC} {HAND_VERSION}"]
    for key in _HAND_ORDER:
        if values.get(key) is None:
            continue
        s = str(values[key])
        if not s or "\n" in s or "\r" in s:
            raise FormatError(f"{path}: expected a one-line value for header key {key!r}, "
                              f"got {s!r}")
        header.append(f"# {key}: {s}")
    header.append(",".join(_HAND_COLUMNS))
    rows = [ts + "," + ",".join(f"{v:.6f}" for v in row)
            for ts, row in zip(t_txt, table[:, 1:].tolist(), strict=True)]
    atomic_write_text(path, "\n".join(header + rows) + "\n")


def resembles_kinect_body(head: bytes, path: Path) -> bool:
    """A first line of 25 to 110 comma-separated fields, nine in ten of them numbers: a body
    frame with a damaged field (or cut short)."""
    try:
        text = head.removeprefix(b"\xef\xbb\xbf").decode("utf-8")
    except UnicodeDecodeError:
        return False
    first = re.split(r"\r\n|\r|\n", text, maxsplit=1)[0].rstrip().rstrip(",")
    fields = first.split(",")
    if not 25 <= len(fields) <= 110:
        return False
    numbers = sum(1 for f in fields if _NUMBER_FIELD.fullmatch(f))
    return numbers >= 0.9 * len(fields)


def resembles_kinect_hand(head: bytes, path: Path) -> bool:
    """A first line one or two letters off ``# synpipe-kinect-hand``."""
    return near_magic(head, HAND_MAGIC)


register(ReaderSpec(
    format="kinect_body", suffixes=(".csv",), sniff=sniff_kinect_body, read=read_kinect_body,
    options=("derive_elbow", "inferred", "origin"), resembles=resembles_kinect_body,
    description="Kinect v2 body CSV (25 joints x, y, z in m + tracking state; 100-ns ticks)",
))
register(ReaderSpec(
    format="kinect_hand", suffixes=(".hand.csv", ".csv"), sniff=sniff_kinect_hand,
    read=read_kinect_hand_csv, options=("layout", "max_residual_m"), resembles=resembles_kinect_hand,
    description="synpipe Kinect hand CSV (5 fingertips + 5 back-of-hand panel markers, m)",
))
