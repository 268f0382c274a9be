"""The synpipe glove CSV format and asr-style two-point calibration files.

synpipe glove CSV (``<name>.glove.csv``)
----------------------------------------
A text file (UTF-8, optional BOM; LF, CRLF or bare CR line endings)::

    # synpipe-glove 1
    # subject: s01
    # task: large_diameter
    # object: can
    # hand: right
    # rate_hz: 100
    # calibration: s01_right.cal
    # object_size_m: 0.066
    # repetition: 1
    time_s,ThumbRotate,ThumbMPJ,...,WristYaw
    0.000,131,70,...,118
    0.010,131,71,...,118

The first line is the magic (and format version) used for sniffing.  Then
``# key: value`` header lines; ``subject``, ``task`` (the grasp type) and
``calibration`` are required, ``object``, ``hand``, ``rate_hz``, ``object_size_m``
and ``repetition`` optional, any other key is an error.  ``calibration`` names a
two-point calibration file relative to the recording's folder.  Then the column
header ``time_s`` + the 22 :data:`CYBERGLOVE_SENSORS`, then one row per frame: the
time in s (3 decimals, strictly increasing) and 22 integer raw counts (8-bit, 0..255).

Two-point calibration files (``*.cal``, the asr_cyberglove_lib format)
----------------------------------------------------------------------
One line per sensor, ``angle_rad:raw_count angle_rad:raw_count`` written with
``%f:%f %f:%f``: the two reference angles (rad) and the raw counts read at them.
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.core.calibration import check_two_point
from synpipe.core.derive import nominal_rate
from synpipe.errors import CalibrationError, FormatError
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
from synpipe.joints import CYBERGLOVE_SENSORS
from synpipe.recording import Recording, Units, check_recording

MAGIC = "# synpipe-glove"
VERSION = 1
COUNT_MAX = 255

_REQUIRED_KEYS = ("subject", "task", "calibration")
_OPTIONAL_KEYS = ("object", "hand", "rate_hz", "object_size_m", "repetition")
_HEADER_ORDER = ("subject", "task", "object", "hand", "rate_hz", "calibration",
                 "object_size_m", "repetition")
_CAL_RE = re.compile(r"^\s*(\S+?):(\S+)\s+(\S+?):(\S+)\s*$")


# --------------------------------------------------------------------------- helpers








def _recording_id(path: Path) -> str:
    name = path.name
    for suffix in (".glove.csv", ".csv"):
        if name.lower().endswith(suffix):
            return name[: -len(suffix)]
    return path.stem


# ------------------------------------------------------------- two-point calibration


def read_two_point_cal(path: Path | str) -> np.ndarray:
    """Read an asr_cyberglove_lib two-point calibration file.

    Parameters
    ----------
    path : path
        Text file, one line per sensor: ``angle1:raw1 angle2:raw2`` (rad, counts).

    Returns
    -------
    points : ndarray, shape (n_sensors, 4)
        Rows ``(angle1, raw1, angle2, raw2)``, float64.

    Raises
    ------
    FormatError
        ``<path>:line <n>: expected ..., got ...`` for a malformed line, a value that
        is not a finite number, or an empty file.
    """
    path = Path(path)
    lines = read_lines(path)
    while lines and not lines[-1].strip():
        lines.pop()  # trailing blank lines
    if not lines:
        raise FormatError(f"{path}:line 1: expected a calibration line "
                          "'angle:raw angle:raw', got an empty file")
    rows = []
    for n, line in enumerate(lines, start=1):
        m = _CAL_RE.match(line)
        if m is None:
            raise FormatError(f"{path}:line {n}: expected two calibration points "
                              f"'angle:raw angle:raw', got {short(line)}")
        row = []
        for field, what in zip(m.groups(), ("angle", "raw count", "angle", "raw count"),
                               strict=True):
            try:
                v = float(field)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                raise FormatError(f"{path}:line {n}: expected a finite number as {what}, "
                                  f"got {short(field)}")
            row.append(v)
        rows.append(row)
    return np.asarray(rows, dtype=np.float64)


def write_two_point_cal(path: Path | str, points: np.ndarray) -> None:
    """Write a two-point calibration in the asr text format (``%f:%f %f:%f`` per line).

    Parameters
    ----------
    path : path
        Destination; written atomically (temporary file, then rename).
    points : array_like, shape (n_sensors, 4)
        Rows ``(angle1, raw1, angle2, raw2)``; angles in rad, raw values in counts.

    Raises
    ------
    FormatError
        If ``points`` does not have shape (n_sensors, 4) or holds non-finite values.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 4 or p.shape[0] == 0:
        raise FormatError(f"{path}: expected calibration points of shape (n_sensors, 4), "
                          f"got {p.shape}")
    if not np.isfinite(p).all():
        k = int(np.argwhere(~np.isfinite(p))[0][0])
        raise FormatError(f"{path}: expected finite calibration values, got {p[k].tolist()} "
                          f"for sensor {k}")
    text = "".join(f"{a1:f}:{r1:f} {a2:f}:{r2:f}\n" for a1, r1, a2, r2 in p.tolist())
    atomic_write_text(Path(path), text)


# ------------------------------------------------------------------ glove CSV: write


def _format_header_value(key: str, value: Any) -> str:
    s = str(value)
    if "\n" in s or "\r" in s:
        raise FormatError(f"expected a one-line value for header key {key!r}, got {s!r}")
    return s


def write_glove_csv(path: Path | str, rec: Recording, calibration_file: str) -> None:
    """Write a recording of raw glove counts as a synpipe glove CSV.

    Parameters
    ----------
    path : path
        Destination, conventionally ``<name>.glove.csv``; written atomically.
    rec : Recording
        ``units == Units.COUNTS``, ``joint_names == CYBERGLOVE_SENSORS``, integer
        values in 0..255.  ``meta`` must hold ``subject`` and ``task``; ``object``,
        ``hand``, ``rate_hz``, ``object_size_m`` and ``repetition`` are written when
        present.
    calibration_file : str
        Name of the two-point calibration file, relative to the folder of ``path``.

    Raises
    ------
    FormatError
        If the recording cannot be represented in the format.
    """
    path = Path(path)
    where = f"{path}"
    if rec.units is not Units.COUNTS:
        raise FormatError(f"{where}: expected a recording of raw counts, got {rec.units.value}")
    if tuple(rec.joint_names) != CYBERGLOVE_SENSORS:
        raise FormatError(f"{where}: expected the {len(CYBERGLOVE_SENSORS)} CyberGlove sensors "
                          f"in order, got {list(rec.joint_names)}")
    check_recording(rec, where=where)
    v = np.asarray(rec.values, dtype=np.float64)
    counts = np.rint(v)
    if (counts != v).any() or (counts < 0).any() or (counts > COUNT_MAX).any():
        bad = (counts != v) | (counts < 0) | (counts > COUNT_MAX)
        i, j = (int(x) for x in np.argwhere(bad)[0])
        raise FormatError(f"{where}:frame {i}: expected an integer count in 0..{COUNT_MAX} for "
                          f"{rec.joint_names[j]}, got {v[i, j]:g}")
    t = np.asarray(rec.time, dtype=np.float64)
    t_txt = [f"{x:.3f}" for x in t]
    t_round = np.array([float(x) for x in t_txt])
    if (np.diff(t_round) <= 0).any():
        i = int(np.argmax(np.diff(t_round) <= 0)) + 1
        raise FormatError(f"{where}:frame {i}: expected time stamps at least 1 ms apart, "
                          f"got {t[i]:g} s after {t[i - 1]:g} s")
    if not calibration_file or "\n" in calibration_file or "\r" in calibration_file:
        raise FormatError(f"{where}: expected a calibration file name, got {calibration_file!r}")
    meta = dict(rec.meta)
    missing = [k for k in ("subject", "task") if meta.get(k) in (None, "")]
    if missing:
        raise FormatError(f"{where}: expected meta key {missing[0]!r} to write the header, "
                          "got none")
    header = [f"{MAGIC} {VERSION}"]
    for key in _HEADER_ORDER:
        if key == "calibration":
            header.append(f"# calibration: {calibration_file}")
        elif meta.get(key) is not None:
            header.append(f"# {key}: {_format_header_value(key, meta[key])}")
    header.append(",".join(("time_s", *CYBERGLOVE_SENSORS)))
    ci = counts.astype(np.int64)
    body = [ts + "," + ",".join(map(str, row)) for ts, row in zip(t_txt, ci.tolist(),
                                                                  strict=True)]
    atomic_write_text(path, "\n".join(header + body) + "\n")


# ------------------------------------------------------------------- glove CSV: read


def _parse_header_value(key: str, value: str, err: Callable[[str], FormatError]) -> Any:
    if key == "rate_hz" or key == "object_size_m":
        try:
            x = float(value)
        except ValueError:
            x = math.nan
        if not math.isfinite(x) or x <= 0:
            raise err(f"expected a positive number for {key}, got {short(value)}")
        return x
    if key == "repetition":
        try:
            return int(value)
        except ValueError:
            raise err(f"expected an integer for repetition, got {short(value)}") from None
    if not value:
        raise err(f"expected a value for {key}, got an empty one")
    return value


def _locate_body_error(path: Path, body: list[str], first_line: int) -> FormatError:
    """Slow pass: the first bad data line, as a FormatError (called after a fast failure)."""
    n_cols = 1 + len(CYBERGLOVE_SENSORS)
    prev_t = -math.inf
    for i, line in enumerate(body):
        n = first_line + i
        fields = line.split(",")
        if len(fields) != n_cols:
            return FormatError(f"{path}:line {n}: expected {n_cols} comma-separated values "
                               f"(time_s + {n_cols - 1} sensors), got {len(fields)}")
        try:
            t = float(fields[0])
        except ValueError:
            t = math.nan
        if not math.isfinite(t):
            return FormatError(f"{path}:line {n}: expected a time in s, got {short(fields[0])}")
        if t <= prev_t:
            return FormatError(f"{path}:line {n}: expected increasing time stamps, got "
                               f"{t:g} s after {prev_t:g} s")
        prev_t = t
        for name, field in zip(CYBERGLOVE_SENSORS, fields[1:], strict=True):
            s = field.strip()
            if not re.fullmatch(r"[+-]?\d+", s):
                return FormatError(f"{path}:line {n}: expected an integer count for {name}, "
                                   f"got {short(field)}")
            if not 0 <= int(s) <= COUNT_MAX:
                return FormatError(f"{path}:line {n}: expected a count in 0..{COUNT_MAX} for "
                                   f"{name}, got {int(s)}")
    return FormatError(f"{path}: expected a well-formed data block, got one numpy cannot parse")


def read_glove_csv(path: Path | str) -> list[Recording]:
    """Read a synpipe glove CSV and the calibration file it references.

    Parameters
    ----------
    path : path
        A ``<name>.glove.csv`` file.

    Returns
    -------
    recordings : list of Recording, length 1
        ``units == Units.COUNTS``; ``values`` float64 counts, shape (n_frames, 22);
        ``joint_names == CYBERGLOVE_SENSORS``; ``meta`` holds the header keys,
        ``source_file``, ``source_format == "glove_csv"``, ``rate_hz`` (from the header,
        else estimated from the time stamps) and ``calibration == {"file": <name as in the
        header>, "points": [[angle1, raw1, angle2, raw2], ...]}`` with 22 rows.

    Raises
    ------
    FormatError
        ``<path>:line <n>: expected ..., got ...`` for any departure from the format,
        including a missing or malformed calibration file.
    """
    path = Path(path)
    lines = read_lines(path)

    def err(n: int) -> Callable[[str], FormatError]:
        return lambda msg: FormatError(f"{path}:line {n}: {msg}")

    header, key_line, n = read_magic_header(lines, err, magic=MAGIC, version=VERSION,
                                            required=_REQUIRED_KEYS, optional=_OPTIONAL_KEYS,
                                            order=_HEADER_ORDER, parse=_parse_header_value)

    if n >= len(lines):
        raise err(n + 1)("expected the column header 'time_s,<22 sensor names>', got end of file")
    columns = [c.strip() for c in lines[n].split(",")]
    check_columns(columns, ["time_s", *CYBERGLOVE_SENSORS], err, n + 1,
                  f"time_s + {len(CYBERGLOVE_SENSORS)} CyberGlove sensors")
    body, first_data_line = data_rows(lines, n + 1, err)

    n_sensors = len(CYBERGLOVE_SENSORS)
    dtype = np.dtype([("t", np.float64), ("c", np.int64, (n_sensors,))])
    try:
        table = np.loadtxt(io.StringIO("\n".join(body)), delimiter=",", dtype=dtype,
                           comments=None, ndmin=1)
    except ValueError:
        raise _locate_body_error(path, body, first_data_line) from None
    time = np.ascontiguousarray(table["t"])
    counts = np.ascontiguousarray(table["c"])
    if (not np.isfinite(time).all() or (np.diff(time) <= 0).any()
            or (counts < 0).any() or (counts > COUNT_MAX).any()):
        raise _locate_body_error(path, body, first_data_line)

    cal_name = str(header["calibration"])
    cal_path = path.parent / cal_name
    cal_line = key_line["calibration"]
    if not cal_path.is_file():
        raise err(cal_line)(f"expected the calibration file {cal_name!r} in {path.parent}, "
                            "got no such file")
    points = read_two_point_cal(cal_path)
    if points.shape[0] != n_sensors:
        raise err(cal_line)(f"expected {n_sensors} sensor lines in calibration {cal_name!r}, "
                            f"got {points.shape[0]}")
    try:
        check_two_point(points)  # a degenerate sensor fails here, not in the calibrate stage
    except CalibrationError as exc:
        raise CalibrationError(f"{path}:line {cal_line}: calibration {cal_name!r}: {exc}") from None

    if "rate_hz" not in header:
        header["rate_hz"] = nominal_rate(time, where=str(path)) if len(time) > 1 else 0.0
    meta = dict(header)
    meta["calibration"] = {"file": cal_name, "points": points.tolist()}
    meta["source_file"] = str(path)
    meta["source_format"] = "glove_csv"
    rec = Recording(
        id=_recording_id(path),
        joint_names=CYBERGLOVE_SENSORS,
        time=time,
        values=counts.astype(np.float64),
        units=Units.COUNTS,
        meta=meta,
    )
    return [check_recording(rec, where=str(path))]


def sniff_glove_csv(head: bytes, path: Path) -> bool:
    """True iff ``head`` starts with ``# synpipe-glove`` (after an optional UTF-8 BOM)."""
    if head.startswith(b"\xef\xbb\xbf"):
        head = head[3:]
    return head.startswith(MAGIC.encode("ascii"))


def resembles_glove_csv(head: bytes, path: Path) -> bool:
    """A first line one or two letters off ``# synpipe-glove``."""
    return near_magic(head, MAGIC)


register(ReaderSpec(format="glove_csv", suffixes=(".glove.csv", ".csv"), sniff=sniff_glove_csv,
                    read=read_glove_csv, resembles=resembles_glove_csv,
                    description="synpipe glove CSV: raw 8-bit CyberGlove counts over time, with "
                                "the two-point calibration it names"))
