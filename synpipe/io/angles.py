"""The synpipe angles CSV: joint-angle (or position) trajectories that synpipe writes.

synpipe angles CSV (``<name>.angles.csv``)
------------------------------------------
A text file (UTF-8, optional BOM; LF, CRLF or bare CR line endings) holding one
recording of calibrated values, e.g. a motion made by ``synpipe generate --primitive``::

    # synpipe-angles 1
    # units: rad
    # task: tripod
    # rate_hz: 100.0
    # generated: vmp_cli
    # tau: 2.0
    # via_progress: [0.5]
    time_s,ThumbRotate,ThumbMPJ,...,WristYaw
    0.0,0.21350943457436035,0.1180338,...,0.05
    0.01,0.2139,0.11812,...,0.0501

The first line is the magic (and format version) used for sniffing; a file without it
is never read as this format.  Then ``# key: value`` header lines, each key once
(``[A-Za-z_][A-Za-z0-9_]*``):

- ``units`` (required): ``rad`` (joint angles) or ``m`` (positions); raw counts are not
  allowed, they belong in the glove CSV.  With ``rad``, a value beyond ``2 pi + 0.5`` is
  taken for degrees and rejected, as everywhere in synpipe.
- ``task``, ``subject``, ``object``, ``source_recording``, ``generated`` (optional): text,
  always read as a string.
- ``rate_hz``, ``object_size_m`` (optional): positive finite numbers.  Without
  ``rate_hz`` the rate is estimated from the time stamps.
- any other key is kept in the recording's metadata (not an error): a value that parses
  as JSON (a number, ``true``/``false``/``null``, a ``[list]``, an ``{object}`` or a
  ``"quoted string"``) is that value, anything else is the text as written.  The writer
  quotes a string that would otherwise read back as something else, so every
  JSON-representable value round-trips (a tuple comes back as a list).

Then the column header ``time_s,<joint names>`` (at least one joint; names non-empty and
unique), then one row per frame: the time in s (finite, strictly increasing) and one
finite value per joint.  The writer prints every number with Python's shortest
round-trip ``repr``, so reading a written file gives back the exact float64 values.
Velocities are not stored (the derive stage computes them), nor the reader-set
``source_file`` / ``source_format`` metadata.
"""

from __future__ import annotations

import io
import json
import math
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.core.derive import nominal_rate
from synpipe.errors import FormatError
from synpipe.fsutil import atomic_write_text
from synpipe.io._tables import data_rows, near_magic, read_lines, read_magic_header, short
from synpipe.io.registry import ReaderSpec, register
from synpipe.recording import RAD_LIMIT as _RAD_LIMIT
from synpipe.recording import Recording, Units, check_plausible, check_recording

MAGIC = "# synpipe-angles"
VERSION = 1
SUFFIX = ".angles.csv"
UNITS: tuple[Units, ...] = (Units.RAD, Units.M)
RAD_LIMIT = _RAD_LIMIT
"""Largest |angle| in rad accepted (beyond: degrees), :data:`synpipe.recording.RAD_LIMIT`."""

_NUMBER_KEYS = ("object_size_m", "rate_hz")
_HEADER_ORDER = ("units", "task", "subject", "object", "object_size_m", "rate_hz",
                 "source_recording", "generated")
_READER_KEYS = ("source_file", "source_format")  # set by the reader, never written
_KEY_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_NUMBER_RE = re.compile(r"\s*[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?\s*")

ErrAt = Callable[[int], Callable[[str], FormatError]]


def _recording_id(path: Path) -> str:
    name = path.name
    for suffix in (SUFFIX, ".csv"):
        if name.lower().endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)]
    return path.stem


# ----------------------------------------------------------------------- header values


def _reject_constant(name: str) -> Any:
    raise ValueError(name)  # NaN / Infinity are not JSON: the text stays a string


def _parse_extra(value: str) -> Any:
    """A header value of a key outside the known ones: its JSON value, else the text."""
    try:
        return json.loads(value, parse_constant=_reject_constant)
    except ValueError:
        return value


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    raise TypeError(type(value).__name__)


def _format_extra(key: str, value: Any, where: str) -> str:
    """The header text of a metadata value; :func:`_parse_extra` reads it back equal."""
    if (isinstance(value, str) and value and value == value.strip() and "\n" not in value
            and "\r" not in value and _parse_extra(value) == value):
        return value  # bare text that reads back as itself
    try:  # JSON escapes line breaks: always one line
        return json.dumps(value, allow_nan=False, default=_json_default, ensure_ascii=False)
    except (TypeError, ValueError) as exc:
        raise FormatError(f"{where}: expected a JSON-representable value for meta key {key!r}, "
                          f"got {short(repr(value))} ({exc})") from None


def _format_known(key: str, value: Any, where: str) -> str:
    if key in _NUMBER_KEYS:
        ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
        x = float(value) if ok else math.nan
        if not math.isfinite(x) or x <= 0:
            raise FormatError(f"{where}: expected a positive number for meta key {key!r}, "
                              f"got {short(repr(value))}")
        return repr(x)
    s = str(value)
    if not s or s != s.strip() or "\n" in s or "\r" in s:
        raise FormatError(f"{where}: expected a non-empty one-line value without surrounding "
                          f"spaces for meta key {key!r}, got {s!r}")
    return s


def _parse_known(key: str, value: str, err: Callable[[str], FormatError]) -> Any:
    if key == "units":
        if value not in {u.value for u in UNITS}:
            raise err(f"expected units {' or '.join(u.value for u in UNITS)}, got {short(value)}")
        return Units(value)
    if not value:
        raise err(f"expected a value for {key}, got an empty one")
    if key in _NUMBER_KEYS:
        x = float(value) if _NUMBER_RE.fullmatch(value) else math.nan
        if not math.isfinite(x) or x <= 0:
            raise err(f"expected a positive number for {key}, got {short(value)}")
        return x
    return value


# ------------------------------------------------------------------------------ write


def write_angles_csv(path: Path | str, rec: Recording) -> None:
    """Write a recording of joint angles (rad) or positions (m) as a synpipe angles CSV.

    Parameters
    ----------
    path : path
        Destination, conventionally ``<name>.angles.csv`` (any name is written as given);
        written atomically (temporary file beside it, then rename).
    rec : Recording
        ``units`` rad or m, joint names non-empty, without commas, line breaks or
        surrounding spaces.  ``meta`` is written as header lines except ``source_file``
        and ``source_format``: the known keys (``task``, ``subject``, ``object``,
        ``object_size_m``, ``rate_hz``, ``source_recording``, ``generated``) in that order,
        then the others as in ``meta``, each as text or JSON (see the module docstring).
        A ``None`` value of a known key is left out.  Velocities are not written.

    Raises
    ------
    FormatError
        If the recording cannot be represented (raw counts, an invalid recording, an angle
        beyond ``2 pi + 0.5`` rad, a bad joint name, a meta key that is not an identifier
        or a value that is not JSON-representable).
    """
    path = Path(path)
    where = str(path)
    if rec.units not in UNITS:
        raise FormatError(f"{where}: expected a recording of joint angles in rad or positions in m, "
                          f"got {rec.units.value}")
    check_recording(rec, where=where)
    for j, name in enumerate(rec.joint_names):
        if (not isinstance(name, str) or not name or name != name.strip() or name == "time_s"
                or any(c in name for c in ",\n\r")):
            raise FormatError(f"{where}: expected joint names without commas, line breaks or "
                              f"surrounding spaces (and not 'time_s'), got {name!r} for joint {j}")
    v = np.asarray(rec.values, dtype=np.float64)  # plausible in its units: check_recording
    meta: Mapping[str, Any] = rec.meta
    if "units" in meta and str(meta["units"]) != rec.units.value:
        raise FormatError(f"{where}: expected meta key 'units' to agree with the recording's "
                          f"{rec.units.value}, got {short(str(meta['units']))}")
    header = [f"{MAGIC} {VERSION}", f"# units: {rec.units.value}"]
    for key in _HEADER_ORDER[1:]:
        if meta.get(key) is not None:
            header.append(f"# {key}: {_format_known(key, meta[key], where)}")
    for key, value in meta.items():
        if key in _HEADER_ORDER or key in _READER_KEYS:
            continue
        if not isinstance(key, str) or not _KEY_RE.fullmatch(key):
            raise FormatError(f"{where}: expected meta keys made of letters, digits and '_' "
                              f"(not starting with a digit), got {key!r}")
        header.append(f"# {key}: {_format_extra(key, value, where)}")
    header.append(",".join(("time_s", *rec.joint_names)))
    t = np.asarray(rec.time, dtype=np.float64).tolist()
    body = [",".join(map(repr, (ts, *row))) for ts, row in zip(t, v.tolist(), strict=True)]
    atomic_write_text(path, "\n".join(header + body) + "\n")


# ------------------------------------------------------------------------------- read


def _read_header(lines: list[str], err: ErrAt) -> tuple[dict[str, Any], int]:
    """The magic line and the ``# key: value`` lines (any key: unknown ones are kept); the
    header and the next line's index."""
    header, _, n = read_magic_header(
        lines, err, magic=MAGIC, version=VERSION, required=(), optional=None, order=_HEADER_ORDER,
        parse=lambda key, value, e: _parse_known(key, value, e) if key in _HEADER_ORDER
        else _parse_extra(value))
    if "units" not in header:
        raise err(n + 1)("expected a header line '# units: rad' (or m), got none before the "
                         "column header")
    return header, n


def _read_columns(lines: list[str], n: int, err: ErrAt) -> list[str]:
    """The joint names of the column header at index ``n``."""
    if n >= len(lines):
        raise err(n + 1)("expected the column header 'time_s,<joint names>', got end of file")
    columns = [c.strip() for c in lines[n].split(",")]
    if columns[0] != "time_s":
        raise err(n + 1)(f"expected column 1 to be 'time_s', got {short(columns[0])}")
    if len(columns) < 2:
        raise err(n + 1)("expected at least one joint column after 'time_s', got none")
    seen: dict[str, int] = {}
    for j, name in enumerate(columns, start=1):
        if not name:
            raise err(n + 1)(f"expected a joint name in column {j}, got an empty one")
        if name in seen:
            raise err(n + 1)(f"expected unique column names, got {name!r} in columns "
                             f"{seen[name]} and {j}")
        seen[name] = j
    return columns[1:]


def _number(field: str) -> float | None:
    """The finite number ``field`` holds, else None."""
    if _NUMBER_RE.fullmatch(field):
        x = float(field)
        return x if math.isfinite(x) else None
    return None


def _locate_body_error(path: Path, body: list[str], first_line: int, joints: list[str],
                       units: Units) -> FormatError:
    """Slow pass: the first bad data line, as a FormatError (called after a fast failure)."""
    n_cols = 1 + len(joints)
    prev_t = -math.inf
    for i, line in enumerate(body):
        n = first_line + i
        fields = line.split(",")
        if len(fields) != n_cols:
            return FormatError(f"{path}:line {n}: expected {n_cols} comma-separated values "
                               f"(time_s + {n_cols - 1} joints), got {len(fields)}")
        t = _number(fields[0])
        if t is None:
            return FormatError(f"{path}:line {n}: expected a finite time in s, got {short(fields[0])}")
        if t <= prev_t:
            return FormatError(f"{path}:line {n}: expected increasing time stamps, got "
                               f"{t!r} s after {prev_t!r} s")
        prev_t = t
        for name, field in zip(joints, fields[1:], strict=True):
            x = _number(field)
            if x is None:
                return FormatError(f"{path}:line {n}: expected a finite number for {name}, "
                                   f"got {short(field)}")
    return FormatError(f"{path}: expected a well-formed data block, got one numpy cannot parse")


def read_angles_csv(path: Path | str) -> list[Recording]:
    """Read a synpipe angles CSV.

    Parameters
    ----------
    path : path
        A ``<name>.angles.csv`` file (or any name: the magic line decides).

    Returns
    -------
    recordings : list of Recording, length 1
        ``id`` the file name without ``.angles.csv`` (or ``.csv``); ``units`` from the
        header (rad or m); ``values`` float64, shape (n_frames, n_joints); ``joint_names``
        the column header's; ``meta`` every header key but ``units`` (values as described
        in the module docstring), ``rate_hz`` (from the header, else estimated from the
        time stamps; 0.0 for a single frame), ``source_file`` and
        ``source_format == "angles_csv"``.

    Raises
    ------
    FormatError
        ``<path>:line <n>: expected ..., got ...`` for any departure from the format: an
        empty file, no magic line or another version, a malformed or repeated header line,
        no or bad ``units``, a bad ``rate_hz`` / ``object_size_m``, no column header, a
        first column other than ``time_s``, no joint column, an empty or repeated column
        name, no data row, an empty line, a row with another number of values, a value
        that is not a finite number, an angle beyond ``2 pi + 0.5`` rad, a position beyond
        100 m, time stamps not strictly increasing.
    """
    path = Path(path)
    lines = read_lines(path)

    def err(n: int) -> Callable[[str], FormatError]:
        return lambda msg: FormatError(f"{path}:line {n}: {msg}")

    header, n = _read_header(lines, err)
    joints = _read_columns(lines, n, err)
    body, first_data_line = data_rows(lines, n + 1, err)
    units: Units = header.pop("units")
    try:
        table = np.loadtxt(io.StringIO("\n".join(body)), delimiter=",", dtype=np.float64,
                           comments=None, ndmin=2)
    except ValueError:
        raise _locate_body_error(path, body, first_data_line, joints, units) from None
    if (table.shape[1] != 1 + len(joints) or not np.isfinite(table).all()
            or (np.diff(table[:, 0]) <= 0).any()):
        raise _locate_body_error(path, body, first_data_line, joints, units)
    time = np.ascontiguousarray(table[:, 0])
    values = np.ascontiguousarray(table[:, 1:])
    check_plausible(values, joints, units, where=str(path),
                    place=lambda i: f"line {first_data_line + i}")
    if "rate_hz" not in header:
        header["rate_hz"] = nominal_rate(time, where=str(path)) if len(time) > 1 else 0.0
    meta = {**header, "source_file": str(path), "source_format": "angles_csv"}
    rec = Recording(id=_recording_id(path), joint_names=tuple(joints), time=time, values=values,
                    units=units, meta=meta)
    return [check_recording(rec, where=str(path))]


def sniff_angles_csv(head: bytes, path: Path) -> bool:
    """True iff ``head`` starts with ``# synpipe-angles`` (after an optional UTF-8 BOM)."""
    if head.startswith(b"\xef\xbb\xbf"):
        head = head[3:]
    return head.startswith(MAGIC.encode("ascii"))


def resembles_angles_csv(head: bytes, path: Path) -> bool:
    """A first line one or two letters off ``# synpipe-angles``."""
    return near_magic(head, MAGIC)


register(ReaderSpec(format="angles_csv", suffixes=(SUFFIX, ".csv"), sniff=sniff_angles_csv,
                    read=read_angles_csv, resembles=resembles_angles_csv,
                    description="synpipe angles CSV: joint angles (rad) or positions (m) over time, "
                                "e.g. a generated motion"))
