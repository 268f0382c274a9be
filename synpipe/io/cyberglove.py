"""CyberGlove logs: ltaquet angle logs, Ninapro and ltaquet ``.mat`` files, raw CSV/TSV.

Every reader returns ``list[Recording]`` (one per file) and registers itself with
:func:`synpipe.io.registry.register`; formats are sniffed from the content.

``ltaquet_txt`` -- calibrated angle logs (GraspDB14, ``ltaquet/*.txt``)
------------------------------------------------------------------------
One sample per line, whitespace-separated::

    2014 11 28 08 33 09.90100 1 -0.90288 -0.11672 ... 0.15680

``YYYY MM DD hh mm ss.sss``, the glove's wrist ``switch`` (an integer, 0 or 1 in the real
files), then 23 angles in rad: the 23 slots of the CyberGlove record, named by the
producing code's ``namemapCyberglove.m``::

    T-TMCJ T-MCPJ T-IPJ TI-AA  I-MCPJ I-PIPJ I-DIPJ I-AA  M-MCPJ M-PIPJ M-DIPJ MI-AA
    R-MCPJ R-PIPJ R-DIPJ RM-AA  L-MCPJ L-PIPJ L-DIPJ LR-AA  P-Arch W-FE W-AA

Against the 22 CyberGlove sensors the extra column is ``I-AA`` (slot 7), the absolute
index abduction, for which the glove has no sensor: the producer estimates it (the
name map flags it inactive for both the 18- and the 22-sensor glove).  The last
column, ``W-AA``, is the wrist yaw.  :data:`LTAQUET_NAMES` maps the names to
synpipe's (T-TMCJ -> ThumbRotate, ..., W-AA -> WristYaw, I-AA -> ``IndexAb``); the
recording's joints are :data:`~synpipe.io.glove.CYBERGLOVE_SENSORS` followed by
``IndexAb``.  ``meta["source_columns"]`` gives the ltaquet name of each joint.
Observations on the real files (not relied on): the 2014 logs come from an 18-sensor
glove (their DIP and abduction columns are not quantised like sensor readings, i.e.
estimated); in ``01_11_ex03-rad-004-grasp-su04.txt`` (dated 2021) ``W-AA`` is 0
throughout and ``I-AA`` equals ``MI-AA``, the output of the ltaquet ``.mat``
calibration on a 22-slot raw record.  The abduction columns follow the producer's
convention (absolute finger abduction), not the relative spread their names suggest.

Time: seconds since the first sample, from the date/time fields.  ``meta``:
``rate_hz`` (from the time stamps, :func:`synpipe.core.derive.nominal_rate`),
``start_time`` (ISO 8601, no time zone),
``switch`` (int array), and ``subject`` / ``task`` / ``object`` from a file name
``<prefix>_ex<NN>-rad-<object>-grasp-su<NN>`` (``task`` is ``ex<NN>``; the calibration
session ``00_calib-rad-su01`` gets task ``calib``).

Interval annotations (``<stem>_annot-.txt`` beside the log; ``<stem>_annot.txt`` too)::

    # interval   annotation
       1   24    .rest
      25   81    reach-overopen-closing

1-based inclusive frame ranges and a label (kept verbatim, a leading ``.`` included).
They become ``meta["segments"] = [{"start": 0, "end": 24, "label": ".rest"}, ...]``
with ``start`` the 0-based first frame and ``end`` one past the last (``values[start:end]``).

``ninapro_mat`` -- Ninapro DB ``.mat`` files (MATLAB v5)
--------------------------------------------------------
``glove`` (n_frames, 22): uncalibrated CyberGlove 2 signal, assumed in
CYBERGLOVE_SENSORS order (the CyberGlove's own sensor order, which Ninapro keeps).
Used when present: ``subject`` and ``exercise`` (scalars -> ``meta["subject"] = "S<n>"``,
``meta["task"] = "E<n>"``), ``stimulus``, ``restimulus``, ``repetition``,
``rerepetition`` (one column, n_frames rows -> int arrays in ``meta``; ``segments``
from the runs of ``restimulus``, else ``stimulus``: label ``rest`` for 0, ``movement
<k>`` otherwise) and ``frequency`` (a scalar rate in Hz, if a file has one).  Other
fields (``emg``, ``acc``, ``inclin``, ``force`` ...) are ignored.  The rate is the
reader option ``rate_hz``, else ``frequency``, else 100 Hz -- DB1's rate; DB2, DB3 and
DB4 files are at 2 kHz and need ``rate_hz``.  ``meta["rate_hz_assumed"]`` says
whether the default was used.  No real Ninapro file was available: the tests use a
synthetic one.

``ltaquet_raw_mat`` -- ltaquet raw records (``Brian_indiv.mat``)
----------------------------------------------------------------
``rawData`` (n_frames, n) integer 12-bit counts of the first ``n`` (22..24) slots of
the CyberGlove record (:data:`~synpipe.io.calibration_files.CYBERGLOVE_SLOTS` order,
which the ltaquet ``.mat`` calibrations expect), optional ``angles`` (the producer's
calibrated angles, rad, same shape; kept as ``meta["producer_angles"]``).  The file
holds no time stamps: the rate is the option ``rate_hz``, else 100 Hz, the default of
the producer's ``calibrateCGdata.m`` (its stored ``angles_f`` are a 6 Hz Butterworth
low-pass of ``angles`` designed for 100 Hz, to 1e-13).

``raw_glove_table`` -- raw glove CSV/TSV with a header
------------------------------------------------------
A header row of sensor names, separated by tabs, commas or semicolons (the first of
these found in the header), then one row of numbers per frame; LF, CRLF or bare CR
line endings, optional UTF-8 BOM.  An optional first column ``time``, ``time_s``,
``t`` or ``timestamp`` (seconds) or ``time_ms`` (milliseconds) gives the time;
without it the option ``rate_hz`` is required.  It is claimed only when every other
header name is a glove sensor name: a CyberGlove sensor (``ThumbRotate``, any case,
optionally ``G_``-prefixed), an ltaquet name (``T-TMCJ`` ...) or a numbered sensor
(``sensor1``, ``glove_3``, ``raw 12``); known names become synpipe's.  A file starting
with ``# synpipe-glove`` is the synpipe glove CSV (:mod:`synpipe.io.glove`), not this.

Raw readers (``ninapro_mat``, ``ltaquet_raw_mat``, ``raw_glove_table``) give
``units=Units.COUNTS`` and no ``meta["calibration"]`` unless the option
``calibration`` names a calibration file (relative to the log's folder): then it is
read with :func:`~synpipe.io.calibration_files.read_calibration`, its sensor count
checked against the log's (:class:`~synpipe.errors.CalibrationError` naming both files
and both counts) and stored with ``"file"`` as given.
"""

from __future__ import annotations

import datetime as dt
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.core.calibration import check_sensor_count
from synpipe.core.derive import nominal_rate
from synpipe.errors import ConfigError, FormatError
from synpipe.io._tables import read_lines, short
from synpipe.io.calibration_files import (
    CYBERGLOVE_SLOTS,
    MAT_MAGIC,
    _text_head,
    load_mat,
    mat_variables,
    read_calibration,
)
from synpipe.io.registry import AuxSpec, ReaderSpec, register, register_aux, xml_root
from synpipe.joints import CYBERGLOVE_SENSORS
from synpipe.recording import RAD_LIMIT as _RAD_LIMIT
from synpipe.recording import Recording, Units, check_plausible, check_recording

INDEX_ABDUCTION = "IndexAb"
"""synpipe's name of the ltaquet ``I-AA`` column (estimated absolute index abduction)."""

LTAQUET_NAMES: tuple[str, ...] = (
    "T-TMCJ", "T-MCPJ", "T-IPJ", "TI-AA",
    "I-MCPJ", "I-PIPJ", "I-DIPJ", "I-AA",
    "M-MCPJ", "M-PIPJ", "M-DIPJ", "MI-AA",
    "R-MCPJ", "R-PIPJ", "R-DIPJ", "RM-AA",
    "L-MCPJ", "L-PIPJ", "L-DIPJ", "LR-AA",
    "P-Arch", "W-FE", "W-AA",
)  # fmt: skip
"""The 23 angle columns of an ltaquet log, in file order (slots 0..22)."""

LTAQUET_TO_SYNPIPE: dict[str, str] = dict(zip(LTAQUET_NAMES, CYBERGLOVE_SLOTS[:23], strict=True))
"""ltaquet column name -> synpipe joint name (``I-AA`` -> ``IndexAb``)."""

LTAQUET_JOINTS: tuple[str, ...] = (*CYBERGLOVE_SENSORS, INDEX_ABDUCTION)
"""Joints of an ltaquet recording: the 22 CyberGlove sensors, then ``IndexAb``."""

NINAPRO_RATE_HZ = 100.0
LTAQUET_RAW_RATE_HZ = 100.0
RAD_LIMIT = _RAD_LIMIT

_N_LTAQUET = 7 + len(LTAQUET_NAMES)
_DATE_RE = re.compile(r"^\s*\d{4}\s+\d{1,2}\s+\d{1,2}\s+\d{1,2}\s+\d{1,2}\s+\d+(?:\.\d*)?\s")
_NAME_RE = re.compile(r"^(?:.*?_)?(ex\d+)-rad-([^-]+)-grasp-su(\d+)$")
_CALIB_NAME_RE = re.compile(r"^(?:.*?_)?calib-rad-su(\d+)$")
_TIME_COLUMNS = {"time": 1.0, "time_s": 1.0, "t": 1.0, "timestamp": 1.0, "time_ms": 1e-3}
_NUMBERED_RE = re.compile(r"^(?:sensor|glove|raw|s)[ _-]?\d+$", re.IGNORECASE)
_BY_LOWER = {n.lower(): n for n in CYBERGLOVE_SENSORS}
_LTAQUET_BY_LOWER = {n.lower(): s for n, s in LTAQUET_TO_SYNPIPE.items()}
_NINAPRO_LABELS = ("stimulus", "restimulus", "repetition", "rerepetition")
_NINAPRO_FIELDS = {"glove", "emg", "subject", "exercise", *_NINAPRO_LABELS}


# ------------------------------------------------------------------- helpers


def _split_lines(text: str) -> list[str]:
    return re.split(r"\r\n|\r|\n", text)


def _rate_option(path: Path, rate_hz: Any) -> float | None:
    if rate_hz is None:
        return None
    try:
        r = float(rate_hz)
    except (TypeError, ValueError):
        r = math.nan
    if not math.isfinite(r) or r <= 0:
        raise ConfigError(f"{path}: expected a positive number as reader option rate_hz, "
                          f"got {rate_hz!r}")
    return r


def _with_calibration(path: Path, meta: dict[str, Any], n_sensors: int,
                      calibration: Any) -> dict[str, Any]:
    """``meta`` plus the calibration named by the reader option, counts checked."""
    if calibration is None:
        return meta
    if not isinstance(calibration, str | Path) or not str(calibration):
        raise ConfigError(f"{path}: expected a file name as reader option calibration, "
                          f"got {calibration!r}")
    cal_path = path.parent / calibration
    cal = read_calibration(cal_path)
    check_sensor_count({**cal, "file": str(cal_path)}, n_sensors, log=str(path))
    return {**meta, "calibration": {**cal, "file": str(calibration)}}


def _rate_from_time(time: np.ndarray) -> float | None:
    return round(nominal_rate(time), 6) if time.size > 1 else None


def _segments_from_labels(labels: np.ndarray) -> list[dict[str, Any]]:
    """Runs of equal labels as segments; 0 is ``rest``, k is ``movement k``."""
    if labels.size == 0:
        return []
    change = np.flatnonzero(np.diff(labels)) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [labels.size]])
    return [{"start": int(s), "end": int(e),
             "label": "rest" if labels[s] == 0 else f"movement {int(labels[s])}"}
            for s, e in zip(starts, ends, strict=True)]


# -------------------------------------------------------------- ltaquet txt logs


def sniff_ltaquet_txt(head: bytes, path: Path) -> bool:
    """True iff one of the first two lines starts with ``YYYY MM DD hh mm ss``."""
    text = _text_head(head)
    if text is None:
        return False
    lines = [ln for ln in _split_lines(text)[:3] if ln.strip()]
    return any(_DATE_RE.match(ln + " ") for ln in lines[:2])


def _ltaquet_line_error(path: Path, lines: list[str]) -> FormatError:
    """Slow pass: the first malformed line of an ltaquet log."""
    for n, line in enumerate(lines, start=1):
        fields = line.split()
        if len(fields) != _N_LTAQUET:
            return FormatError(f"{path}:line {n}: expected {_N_LTAQUET} values (YYYY MM DD hh mm "
                               f"ss.sss switch + {len(LTAQUET_NAMES)} angles), got {len(fields)}")
        for j, field in enumerate(fields):
            what = ("year", "month", "day", "hour", "minute", "seconds", "switch")[j] if j < 7 \
                else f"angle {LTAQUET_NAMES[j - 7]}"
            if j < 5 or j == 6:
                if not re.fullmatch(r"[+-]?\d+", field):
                    return FormatError(f"{path}:line {n}: expected an integer as {what}, got "
                                       f"{short(field)}")
            else:
                try:
                    v = float(field)
                except ValueError:
                    v = math.nan
                if not math.isfinite(v):
                    return FormatError(f"{path}:line {n}: expected a finite number as {what}, "
                                       f"got {short(field)}")
    return FormatError(f"{path}: expected a well-formed log, got one numpy cannot parse")


def read_ltaquet_annotation(path: Path | str, n_frames: int | None = None,
                            log: str | None = None) -> list[dict[str, Any]]:
    """Read an ltaquet interval annotation file.

    Parameters
    ----------
    path : path
        ``# comment`` lines, then ``<first> <last> <label>`` per line: 1-based
        inclusive frame numbers, increasing and non-overlapping.
    n_frames : int, optional
        Frames of the annotated log; intervals must lie within them.
    log : str, optional
        The log's name, for the message.

    Returns
    -------
    segments : list of dict
        ``{"start": first - 1, "end": last, "label": label}``.

    Raises
    ------
    FormatError
        ``<path>:line <n>: expected ..., got ...``.
    """
    path = Path(path)
    lines = read_lines(path)
    out: list[dict[str, Any]] = []
    prev_end = 0
    for n, line in enumerate(lines, start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split(None, 2)
        if len(parts) != 3 or not all(re.fullmatch(r"\d+", p) for p in parts[:2]):
            raise FormatError(f"{path}:line {n}: expected '<first frame> <last frame> <label>', "
                              f"got {short(s)}")
        first, last, label = int(parts[0]), int(parts[1]), parts[2].strip()
        if first < 1 or last < first:
            raise FormatError(f"{path}:line {n}: expected 1 <= first frame <= last frame, got "
                              f"{first}..{last}")
        if first <= prev_end:
            raise FormatError(f"{path}:line {n}: expected intervals in order without overlap, "
                              f"got {first}..{last} after one ending at frame {prev_end}")
        if n_frames is not None and last > n_frames:
            raise FormatError(f"{path}:line {n}: expected frames within the {n_frames} frames "
                              f"of {log or 'the log'}, got {first}..{last}")
        prev_end = last
        out.append({"start": first - 1, "end": last, "label": label})
    if not out:
        raise FormatError(f"{path}:line {len(lines) + 1}: expected at least one interval "
                          "'<first frame> <last frame> <label>', got none")
    return out


def annotation_for(path: Path) -> Path | None:
    """The interval annotation file beside an ltaquet log, if any."""
    for suffix in ("_annot-.txt", "_annot.txt"):
        p = path.with_name(path.stem + suffix)
        if p.is_file():
            return p
    return None


def _name_meta(stem: str) -> dict[str, Any]:
    m = _NAME_RE.match(stem)
    if m:
        return {"task": m.group(1), "object": m.group(2), "subject": f"su{m.group(3)}"}
    m = _CALIB_NAME_RE.match(stem)
    if m:
        return {"task": "calib", "subject": f"su{m.group(1)}"}
    return {}


def read_ltaquet_txt(path: Path | str) -> list[Recording]:
    """Read an ltaquet calibrated angle log (and its interval annotation, if beside it).

    Returns
    -------
    recordings : list of Recording, length 1
        ``units == Units.RAD``; joints :data:`LTAQUET_JOINTS`; time in s since the
        first sample; ``meta`` as in the module docstring.

    Raises
    ------
    FormatError
        ``<path>:line <n>: expected ..., got ...`` for an empty file, a blank line, a
        wrong number of fields, a non-numeric or non-finite value, an invalid date,
        time stamps not strictly increasing, an angle beyond 2 pi + 0.5 (degrees?), or
        a malformed annotation file (naming that file).
    """
    path = Path(path)
    lines = read_lines(path)
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise FormatError(f"{path}:line 1: expected a sample 'YYYY MM DD hh mm ss.sss switch "
                          f"<{len(LTAQUET_NAMES)} angles>', got an empty file")
    rows = []
    for n, line in enumerate(lines, start=1):
        fields = line.split()
        if len(fields) != _N_LTAQUET:
            if not fields:
                raise FormatError(f"{path}:line {n}: expected a sample, got an empty line")
            raise _ltaquet_line_error(path, lines)
        rows.append(fields)
    try:
        table = np.array(rows, dtype=np.float64)
    except ValueError:
        raise _ltaquet_line_error(path, lines) from None
    if not np.isfinite(table).all():
        raise _ltaquet_line_error(path, lines)
    ints = table[:, [0, 1, 2, 3, 4, 6]]
    if (ints != np.round(ints)).any():
        raise _ltaquet_line_error(path, lines)

    # time: whole minutes by the calendar, plus the seconds as read
    stamps = []
    for i, (y, mo, d, h, mi) in enumerate(table[:, :5].astype(np.int64).tolist()):
        sec = table[i, 5]
        try:
            stamps.append(dt.datetime(y, mo, d, h, mi))
        except ValueError as exc:
            raise FormatError(f"{path}:line {i + 1}: expected a valid date and time, got "
                              f"{y:04d} {mo:02d} {d:02d} {h:02d} {mi:02d} ({exc})") from None
        if not 0.0 <= sec < 61.0:
            raise FormatError(f"{path}:line {i + 1}: expected seconds in 0..61, got {sec:g}")
    t0 = stamps[0]
    minutes = np.array([int((s - t0).total_seconds()) // 60 for s in stamps], dtype=np.int64)
    time = minutes * 60.0 + (table[:, 5] - table[0, 5])
    step = np.diff(time)
    if (step <= 0).any():
        i = int(np.argmax(step <= 0)) + 1
        raise FormatError(f"{path}:line {i + 1}: expected increasing time stamps, got "
                          f"{time[i]:.5f} s after {time[i - 1]:.5f} s")
    switch = table[:, 6].astype(np.int64)
    bad_sw = (switch != 0) & (switch != 1)
    if bad_sw.any():
        i = int(np.argmax(bad_sw))
        raise FormatError(f"{path}:line {i + 1}: expected switch 0 or 1, got {switch[i]}")
    angles = table[:, 7:]
    check_plausible(angles, LTAQUET_NAMES, Units.RAD, where=str(path),
                    place=lambda i: f"line {i + 1}")
    order = [CYBERGLOVE_SLOTS.index(name) for name in LTAQUET_JOINTS]
    values = np.ascontiguousarray(angles[:, order])

    meta: dict[str, Any] = {
        **_name_meta(path.stem),
        "source_file": str(path),
        "source_format": "ltaquet_txt",
        "rate_hz": _rate_from_time(time),
        "start_time": (t0 + dt.timedelta(seconds=float(table[0, 5]))).isoformat(),
        "switch": switch,
        "source_columns": [LTAQUET_NAMES[k] for k in order],
    }
    annot = annotation_for(path)
    if annot is not None:
        meta["segments"] = read_ltaquet_annotation(annot, len(rows), path.name)
        meta["annotation_file"] = annot.name
    rec = Recording(id=path.stem, joint_names=LTAQUET_JOINTS, time=time, values=values,
                    units=Units.RAD, meta=meta)
    return [check_recording(rec, where=str(path))]


def sniff_ltaquet_annotation(head: bytes, path: Path) -> bool:
    text = _text_head(head)
    return text is not None and bool(re.match(r"\s*#\s*interval\s+annotation", text))


def describe_ltaquet_annotation(path: Path) -> str:
    segs = read_ltaquet_annotation(path)
    labels = list(dict.fromkeys(s["label"] for s in segs))
    return (f"interval annotation, {len(segs)} segments over frames 1..{segs[-1]['end']} "
            f"({', '.join(labels[:4])}{', ...' if len(labels) > 4 else ''})")


# ----------------------------------------------------------------- .mat files


def _mat_head_names(head: bytes, path: Path) -> set[str] | None:
    if not head.startswith(MAT_MAGIC):
        return None
    names = mat_variables(path)
    return set(names) if names is not None else set()


def sniff_ninapro_mat(head: bytes, path: Path) -> bool:
    """A MATLAB v5 file with Ninapro fields, or one scipy cannot even list (it then
    gets a clear error rather than "no reader recognises")."""
    names = _mat_head_names(head, path)
    if names is None:
        return False
    if not names:
        return True
    if {"gains", "offsets"} <= names or "rawData" in names:
        return False
    return bool(names & _NINAPRO_FIELDS)


def _mat_matrix(path: Path, mat: dict[str, Any], key: str, n_cols: Sequence[int],
                names: Sequence[str]) -> np.ndarray:
    if key not in mat:
        fields = ", ".join(k for k in mat if not k.startswith("__")) or "none"
        raise FormatError(f"{path}: expected a field {key!r}, got fields {fields}")
    a = np.asarray(mat[key])
    want = str(n_cols[0]) if len(n_cols) == 1 else f"{n_cols[0]} to {n_cols[-1]}"
    if a.dtype.kind not in "fiu" or a.ndim != 2 or a.shape[1] not in n_cols or a.shape[0] == 0:
        raise FormatError(f"{path}: expected {key} of shape (n_frames, {want}) with numbers, "
                          f"got {a.dtype.name} of shape {a.shape}")
    v = a.astype(np.float64)
    bad = ~np.isfinite(v)
    if bad.any():
        i, j = (int(x) for x in np.argwhere(bad)[0])
        raise FormatError(f"{path}:frame {i}: expected a finite value in {key} for {names[j]}, "
                          f"got {v[i, j]}")
    return v


def _mat_scalar(path: Path, mat: dict[str, Any], key: str) -> float | None:
    if key not in mat:
        return None
    a = np.asarray(mat[key])
    if a.dtype.kind not in "fiu" or a.size != 1 or not np.isfinite(a.astype(float)).all():
        raise FormatError(f"{path}: expected {key} as one finite number, got "
                          f"{a.dtype.name} of shape {a.shape}")
    return float(a.ravel()[0])


def read_ninapro_mat(path: Path | str, rate_hz: float | None = None,
                     calibration: str | None = None) -> list[Recording]:
    """Read a Ninapro ``.mat`` file's raw glove signal.

    Parameters
    ----------
    path : path
    rate_hz : float, optional
        Sampling rate; default the file's ``frequency``, else 100 Hz (DB1).
    calibration : str, optional
        A calibration file (relative to the file's folder) to attach.

    Returns
    -------
    recordings : list of Recording, length 1
        ``units == Units.COUNTS``, joints CYBERGLOVE_SENSORS, ``meta`` as in the module
        docstring.

    Raises
    ------
    FormatError
        ``<path>: expected ..., got ...`` for an unreadable file, a missing ``glove``,
        a glove not of shape (n_frames, 22), a label field of another length, a
        non-scalar ``subject``/``exercise``/``frequency``; ``<path>:frame <i>: ...`` for
        a non-finite value or a count outside 0..65535.
    CalibrationError
        If the calibration's sensor count does not fit.
    """
    path = Path(path)
    rate = _rate_option(path, rate_hz)
    mat = load_mat(path)
    glove = _mat_matrix(path, mat, "glove", (len(CYBERGLOVE_SENSORS),), CYBERGLOVE_SENSORS)
    n = glove.shape[0]
    meta: dict[str, Any] = {"source_file": str(path), "source_format": "ninapro_mat"}
    subject = _mat_scalar(path, mat, "subject")
    exercise = _mat_scalar(path, mat, "exercise")
    freq = _mat_scalar(path, mat, "frequency")
    if subject is not None:
        meta["subject"] = f"S{subject:g}"
    if exercise is not None:
        meta["task"] = f"E{exercise:g}"
    labels: dict[str, np.ndarray] = {}
    for key in _NINAPRO_LABELS:
        if key not in mat:
            continue
        a = np.asarray(mat[key])
        if a.dtype.kind not in "fiu" or a.ndim != 2 or a.shape != (n, 1):
            raise FormatError(f"{path}: expected {key} of shape ({n}, 1) like glove, got "
                              f"{a.dtype.name} of shape {a.shape}")
        v = a[:, 0].astype(np.float64)
        bad = ~np.isfinite(v) | (v != np.round(v))
        if bad.any():
            i = int(np.argmax(bad))
            raise FormatError(f"{path}:frame {i}: expected an integer {key}, got {v[i]}")
        labels[key] = v.astype(np.int64)
        meta[key] = labels[key]
    if freq is not None and not freq > 0:
        raise FormatError(f"{path}: expected a positive frequency, got {freq:g}")
    rate_used = rate or freq or NINAPRO_RATE_HZ
    meta["rate_hz"] = float(rate_used)
    meta["rate_hz_assumed"] = rate is None and freq is None
    source = labels.get("restimulus", labels.get("stimulus"))
    if source is not None:
        meta["segments"] = _segments_from_labels(source)
    meta = _with_calibration(path, meta, len(CYBERGLOVE_SENSORS), calibration)
    rec = Recording(id=path.stem, joint_names=CYBERGLOVE_SENSORS,
                    time=np.arange(n, dtype=np.float64) / rate_used, values=glove,
                    units=Units.COUNTS, meta=meta)
    return [check_recording(rec, where=str(path))]


def sniff_ltaquet_raw_mat(head: bytes, path: Path) -> bool:
    names = _mat_head_names(head, path)
    return bool(names) and "rawData" in (names or set())


def read_ltaquet_raw_mat(path: Path | str, rate_hz: float | None = None,
                         calibration: str | None = None) -> list[Recording]:
    """Read an ltaquet raw CyberGlove record (``rawData``, e.g. ``Brian_indiv.mat``).

    Returns
    -------
    recordings : list of Recording, length 1
        ``units == Units.COUNTS`` (12-bit), joints the first n CYBERGLOVE_SLOTS,
        ``meta["producer_angles"]`` the stored ``angles`` (rad) when present.

    Raises
    ------
    FormatError
        For a missing ``rawData``, one not of shape (n_frames, 22..24), non-integer or
        non-finite counts or counts outside 0..65535, ``angles`` of another shape.
    CalibrationError
        If the calibration's sensor count does not fit.
    """
    path = Path(path)
    rate = _rate_option(path, rate_hz)
    mat = load_mat(path)
    widths = tuple(range(22, len(CYBERGLOVE_SLOTS) + 1))
    raw = _mat_matrix(path, mat, "rawData", widths, CYBERGLOVE_SLOTS)
    frac = raw != np.round(raw)
    if frac.any():
        i, j = (int(x) for x in np.argwhere(frac)[0])
        raise FormatError(f"{path}:frame {i}: expected an integer count in rawData for "
                          f"{CYBERGLOVE_SLOTS[j]}, got {raw[i, j]}")
    n, k = raw.shape
    names = CYBERGLOVE_SLOTS[:k]
    meta: dict[str, Any] = {"source_file": str(path), "source_format": "ltaquet_raw_mat",
                            "rate_hz": float(rate or LTAQUET_RAW_RATE_HZ),
                            "rate_hz_assumed": rate is None}
    if "angles" in mat:
        angles = _mat_matrix(path, mat, "angles", (k,), names)
        if angles.shape != raw.shape:
            raise FormatError(f"{path}: expected angles of shape {raw.shape} like rawData, got "
                              f"{angles.shape}")
        meta["producer_angles"] = angles
    meta = _with_calibration(path, meta, k, calibration)
    rec = Recording(id=path.stem, joint_names=names,
                    time=np.arange(n, dtype=np.float64) / meta["rate_hz"], values=raw,
                    units=Units.COUNTS, meta=meta)
    return [check_recording(rec, where=str(path))]


# ------------------------------------------------------------- raw CSV / TSV


def _delimiter(header: str) -> str:
    for d in ("\t", ",", ";"):
        if d in header:
            return d
    return ","


def sensor_name(field: str) -> str | None:
    """synpipe's name for a glove sensor header field, or None if it is not one."""
    f = field.strip()
    low = f.lower()
    if low.startswith("g_") and low[2:] in _BY_LOWER:
        return _BY_LOWER[low[2:]]
    if low in _BY_LOWER:
        return _BY_LOWER[low]
    if low in _LTAQUET_BY_LOWER:
        return _LTAQUET_BY_LOWER[low]
    if _NUMBERED_RE.match(f):
        return f
    return None


def _header_fields(header: str) -> tuple[str, list[str]]:
    d = _delimiter(header)
    return d, [f.strip() for f in header.split(d)]


def resembles_ltaquet_txt(head: bytes, path: Path) -> bool:
    """A first line of about 30 whitespace-separated fields, mostly numbers: a sample line
    with a damaged field (its date, say)."""
    text = _text_head(head)
    if text is None:
        return False
    lines = [ln for ln in _split_lines(text)[:3] if ln.strip()]
    if not lines:
        return False
    fields = lines[0].split()
    if not _N_LTAQUET - 5 <= len(fields) <= _N_LTAQUET + 5:
        return False
    numbers = sum(1 for f in fields if re.fullmatch(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?", f))
    return numbers >= 0.8 * len(fields)


def _table_header(head: bytes) -> list[str] | None:
    """The fields of a plain table's header row (not ``#``-prefixed), or None."""
    text = _text_head(head)
    if text is None:
        return None
    header = _split_lines(text)[0]
    if not header.strip() or header.lstrip().startswith("#"):
        return None
    return _header_fields(header)[1]


def _without_time(fields: list[str]) -> list[str]:
    return fields[1:] if fields and fields[0].lower() in _TIME_COLUMNS else fields


def resembles_raw_glove_table(head: bytes, path: Path) -> bool:
    """A header row mostly of glove sensor names (no label column) that the sniff refused: a
    misspelt or damaged sensor name."""
    from synpipe.io.posture import posture_column

    fields = _table_header(head)
    if fields is None or any((k := posture_column(f)) is not None and k[0] == "label" for f in fields):
        return False
    fields = _without_time(fields)
    known = sum(1 for f in fields if sensor_name(f) is not None)
    return len(fields) >= 2 and known >= len(fields) / 2


def sniff_raw_glove_table(head: bytes, path: Path) -> bool:
    """A header row of sensor names (optional time column first), not ``#``-prefixed."""
    fields = _table_header(head)
    if fields is None:
        return False
    fields = _without_time(fields)
    return bool(fields) and all(sensor_name(f) is not None for f in fields)


def read_raw_glove_table(path: Path | str, rate_hz: float | None = None,
                         calibration: str | None = None) -> list[Recording]:
    """Read a raw glove CSV/TSV with a header row of sensor names.

    Parameters
    ----------
    path : path
    rate_hz : float, optional
        Required when there is no time column; ignored for the time otherwise (the
        rate is then estimated from the time stamps).
    calibration : str, optional
        A calibration file (relative to the file's folder) to attach.

    Returns
    -------
    recordings : list of Recording, length 1
        ``units == Units.COUNTS``, joints the header's sensor names (known ones as
        synpipe's), values float64.

    Raises
    ------
    FormatError
        ``<path>:line <n>: expected ..., got ...`` for an empty file, a header field
        that is not a sensor name, a repeated sensor, no data row, a blank line, a row
        with another number of values, a non-numeric or non-finite value, a count outside
        0..65535, time stamps not strictly increasing, no time column and no ``rate_hz``.
    CalibrationError
        If the calibration's sensor count does not fit.
    """
    path = Path(path)
    rate = _rate_option(path, rate_hz)
    lines = read_lines(path)
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise FormatError(f"{path}:line 1: expected a header row of sensor names, got an "
                          "empty file")
    delim, fields = _header_fields(lines[0])
    time_scale = _TIME_COLUMNS.get(fields[0].lower()) if fields else None
    sensor_fields = fields[1:] if time_scale is not None else fields
    if not sensor_fields:
        raise FormatError(f"{path}:line 1: expected at least one sensor column, got none")
    names: list[str] = []
    for f in sensor_fields:
        s = sensor_name(f)
        if s is None:
            raise FormatError(f"{path}:line 1: expected a glove sensor name (ThumbRotate, "
                              f"G_ThumbRotate, T-TMCJ, sensor1 ...), got {short(f)}")
        if s in names:
            raise FormatError(f"{path}:line 1: expected each sensor once, got {s!r} twice")
        names.append(s)
    if time_scale is None and rate is None:
        raise FormatError(f"{path}:line 1: expected a time column ({', '.join(_TIME_COLUMNS)}) "
                          "or the reader option rate_hz, got neither")
    body = lines[1:]
    if not body:
        raise FormatError(f"{path}:line 2: expected at least one data row, got end of file")
    n_cols = len(fields)
    rows = []
    for i, line in enumerate(body):
        n = i + 2
        parts = line.split(delim)
        if len(parts) != n_cols:
            if not line.strip():
                raise FormatError(f"{path}:line {n}: expected a data row, got an empty line")
            raise FormatError(f"{path}:line {n}: expected {n_cols} values separated by "
                              f"{delim!r}, got {len(parts)}")
        rows.append(parts)
    try:
        table = np.array([[p.strip() for p in r] for r in rows], dtype=np.float64)
    except ValueError:
        table = None
    if table is None or not np.isfinite(table).all():
        for i, r in enumerate(rows):
            for j, p in enumerate(r):
                try:
                    v = float(p)
                except ValueError:
                    v = math.nan
                if not math.isfinite(v):
                    col = fields[j]
                    raise FormatError(f"{path}:line {i + 2}: expected a finite number for "
                                      f"{col}, got {short(p.strip())}")
    if table is None:  # every field parses on its own, but not as a table
        raise FormatError(f"{path}: expected a table of numbers, got one numpy cannot parse")
    check_plausible(table[:, 1:] if time_scale is not None else table, sensor_fields,
                    Units.COUNTS, where=str(path), place=lambda i: f"line {i + 2}")
    if time_scale is not None:
        time = table[:, 0] * time_scale
        values = np.ascontiguousarray(table[:, 1:])
        step = np.diff(time)
        if (step <= 0).any():
            i = int(np.argmax(step <= 0)) + 1
            raise FormatError(f"{path}:line {i + 2}: expected increasing time stamps, got "
                              f"{table[i, 0]:g} after {table[i - 1, 0]:g}")
        rate_used = _rate_from_time(time) if rate is None else rate
    else:
        rate_used = float(rate or 0.0)  # not None: checked with the header
        values = table
        time = np.arange(table.shape[0], dtype=np.float64) / rate_used
    meta: dict[str, Any] = {"source_file": str(path), "source_format": "raw_glove_table",
                            "rate_hz": rate_used}
    meta = _with_calibration(path, meta, len(names), calibration)
    rec = Recording(id=path.stem, joint_names=tuple(names), time=time, values=values,
                    units=Units.COUNTS, meta=meta)
    return [check_recording(rec, where=str(path))]


# ---------------------------------------------- other CyberGlove auxiliary files


def _numeric_rows(path: Path, comment: str | None = None) -> list[list[float]]:
    rows: list[list[float]] = []
    for n, line in enumerate(read_lines(path), start=1):
        s = line.strip()
        if not s or (comment is not None and s.startswith(comment)):
            continue
        row = []
        for f in s.split():
            try:
                v = float(f)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                raise FormatError(f"{path}:line {n}: expected a finite number, got {short(f)}")
            row.append(v)
        if rows and len(row) != len(rows[0]):
            raise FormatError(f"{path}:line {n}: expected {len(rows[0])} values like the first "
                              f"row, got {len(row)}")
        rows.append(row)
    if not rows:
        raise FormatError(f"{path}:line 1: expected rows of numbers, got none")
    return rows


def sniff_shadow_glove_mapping(head: bytes, path: Path) -> bool:
    """Shadow ``GloveToHandMappings*``: no magic, so the name and a numeric first line."""
    text = _text_head(head)
    if text is None or not path.name.startswith("GloveToHandMappings"):
        return False
    first = _split_lines(text)[0].split()
    return bool(first) and all(re.fullmatch(r"[-+]?\d+(\.\d*)?([eE][-+]?\d+)?", f) for f in first)


def describe_shadow_glove_mapping(path: Path) -> str:
    rows = _numeric_rows(path)
    return (f"Shadow glove-to-hand joint mapping, {len(rows)} glove sensors x {len(rows[0])} "
            "hand joints")


def sniff_shadow_cybergrasp(head: bytes, path: Path) -> bool:
    text = _text_head(head)
    return (text is not None and "cybergrasp" in path.name.lower()
            and bool(re.match(r"#.*cybergrasp", text, re.IGNORECASE)))


def describe_shadow_cybergrasp(path: Path) -> str:
    rows = _numeric_rows(path, comment="#")
    return (f"Shadow hand-to-CyberGrasp mapping matrix, {len(rows)} hand joints x "
            f"{len(rows[0])} CyberGrasp fingers")


def sniff_xmlskel(head: bytes, path: Path) -> bool:
    """A ``.xmlskel`` file whose XML root element is ``<skeleton>``, after any prolog."""
    return path.suffix.lower() == ".xmlskel" and xml_root(head, path) == "skeleton"


def describe_xmlskel(path: Path) -> str:
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise FormatError(f"{path}:line {exc.position[0]}: expected well-formed XML, got "
                          f"{exc.msg if hasattr(exc, 'msg') else exc}") from None
    if root.tag != "skeleton":
        raise FormatError(f"{path}:line 1: expected the root element <skeleton>, got <{root.tag}>")
    joints = root.findall(".//joint")
    units = {u.tag: (u.text or "").strip() for u in root.findall("./units/*")}
    unit_txt = ", ".join(f"{k} in {v}" for k, v in units.items())
    return f"hand skeleton (xmlskel), {len(joints)} joints" + (f", {unit_txt}" if unit_txt else "")


# -------------------------------------------------------------- registration

_RAW_OPTIONS = ("rate_hz", "calibration")

register(ReaderSpec(format="ltaquet_txt", suffixes=(".txt",), sniff=sniff_ltaquet_txt,
                    read=read_ltaquet_txt, resembles=resembles_ltaquet_txt,
                    description="ltaquet/GraspDB14 CyberGlove angle log (rad), with interval "
                                "annotations"))
register(ReaderSpec(format="ninapro_mat", suffixes=(".mat",), sniff=sniff_ninapro_mat,
                    read=read_ninapro_mat, options=_RAW_OPTIONS,
                    description="Ninapro .mat file, raw CyberGlove signal (glove field)"))
register(ReaderSpec(format="ltaquet_raw_mat", suffixes=(".mat",), sniff=sniff_ltaquet_raw_mat,
                    read=read_ltaquet_raw_mat, options=_RAW_OPTIONS,
                    description="ltaquet raw CyberGlove record .mat (rawData, 12-bit counts)"))
register(ReaderSpec(format="raw_glove_table", suffixes=(".csv", ".tsv", ".txt"),
                    sniff=sniff_raw_glove_table, read=read_raw_glove_table, options=_RAW_OPTIONS,
                    resembles=resembles_raw_glove_table,
                    description="raw glove CSV/TSV with a header row of sensor names"))

register_aux(AuxSpec(format="ltaquet_annotation", kind="annotation",
                     sniff=sniff_ltaquet_annotation, describe=describe_ltaquet_annotation))
register_aux(AuxSpec(format="shadow_glove_mapping", kind="mapping",
                     sniff=sniff_shadow_glove_mapping, describe=describe_shadow_glove_mapping))
register_aux(AuxSpec(format="shadow_cybergrasp_mapping", kind="mapping",
                     sniff=sniff_shadow_cybergrasp, describe=describe_shadow_cybergrasp))
register_aux(AuxSpec(format="xmlskel", kind="model", sniff=sniff_xmlskel,
                     describe=describe_xmlskel))
