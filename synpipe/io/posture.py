"""Static hand posture tables: one row per posture, CyberGlove angles, a grasp label.

The classic input of postural synergy analysis (Santello, Flanders and Soechting 1998:
subjects shaped the hand to grasp imagined objects, one static posture each, and the PCA of
those postures gave the synergies).  Format ``posture_table``::

    grasp,ThumbRotate,ThumbMPJ,ThumbIJ,ThumbAb,IndexMPJ,...,WristYaw
    large_diameter,0.41,0.52,0.33,0.61,1.12,...,0.05
    tripod,0.35,0.21,0.40,0.52,0.71,...,-0.02

A header row, then one row per posture; columns separated by commas, semicolons or tabs (the
first of these found in the header); LF, CRLF or bare CR line endings; optional UTF-8 BOM.
No time column: a posture is one instant.

- One **label** column, the grasp type: ``label``, ``grasp``, ``grasp_type``, ``task``,
  ``posture``, ``class`` or ``category`` (any case, spaces or underscores).
- **Angle** columns: CyberGlove sensors (:data:`~synpipe.io.glove.CYBERGLOVE_SENSORS`, 22; any
  subset, each once), in any order and in the common spellings, compared case-insensitively
  and without spaces, ``_``, ``-`` or brackets: ``ThumbRotate``, ``thumb_rotate``,
  ``G_ThumbRotate`` (Shadow), ``T-TMCJ`` (ltaquet), clinical joint names (``index_mcp``,
  ``index_pip``, ``index_dip``, ``thumb_ip``, ``pinky`` for ``Pinkie``, ``abd`` for ``Ab``),
  optionally followed by a unit (``ThumbRotate (deg)``, ``ThumbRotate_rad``).
- Optional ``subject`` and ``object`` columns (kept in meta); any other column is an error.

**Units.**  The reader option ``units`` (``rad`` or ``deg``) decides; else units written in
every angle header; else the values: all within ``2 pi + 0.5`` are rad; at least a tenth of
them beyond it are degrees (a table of grasps in degrees has most of its flexions beyond 7);
a few beyond it among radians is refused (corrupt or mixed, the user must say).  Angles are
rad in the recordings; degrees are converted here, at the edge.

Each row becomes one single-frame :class:`~synpipe.recording.Recording`: ``time == [0.0]``,
``values`` shape (1, n_angles), joints in CYBERGLOVE_SENSORS order, ``meta["task"]`` the
label (the grasp type), ``id`` ``<file stem>__<row>_<label>``.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.errors import ConfigError, FormatError
from synpipe.io._tables import read_lines, short
from synpipe.io.calibration_files import _text_head
from synpipe.io.cyberglove import LTAQUET_TO_SYNPIPE
from synpipe.io.registry import ReaderSpec, register
from synpipe.joints import CYBERGLOVE_SENSORS
from synpipe.recording import RAD_LIMIT, Recording, Units, check_plausible

__all__ = ["LABEL_COLUMNS", "posture_column", "read_posture_table", "sniff_posture_table"]

#: Header names (normalised: lower case, letters and digits only) of the label column.
LABEL_COLUMNS = frozenset({"label", "grasp", "grasptype", "task", "posture", "posturename",
                           "class", "category"})
_META_COLUMNS = {"subject": "subject", "object": "object"}
_DEGREE_SHARE = 0.1  # share of values beyond RAD_LIMIT from which a table is in degrees


def _norm(field: str) -> str:
    return re.sub(r"[^a-z0-9]", "", field.strip().lower())


def _sensor_key(name: str) -> str:
    """A sensor name in the canonical spelling of the lookup table below."""
    key = _norm(name).replace("pinky", "pinkie").replace("little", "pinkie")
    for old, new in (("mcp", "mpj"), ("pip", "pij"), ("dip", "dij"), ("abd", "ab")):
        if key.endswith(old):
            key = key[: -len(old)] + new
    if key.startswith("thumb") and key.endswith("ip") and not key.endswith("pij"):
        key = key[:-2] + "ij"  # thumb interphalangeal: ThumbIJ
    return key


_SENSORS: dict[str, str] = {}
for _s in CYBERGLOVE_SENSORS:
    _SENSORS[_sensor_key(_s)] = _s
    _SENSORS[_sensor_key("g_" + _s)] = _s
for _lt, _s in LTAQUET_TO_SYNPIPE.items():
    if _s in CYBERGLOVE_SENSORS:
        _SENSORS[_norm(_lt)] = _s
_UNIT_SUFFIX = re.compile(r"(?:rad|radians?|deg|degrees?)$")


def posture_column(field: str) -> tuple[str, str | None] | None:
    """What a header field of a posture table is, or None if it is none of the known kinds.

    Returns
    -------
    (kind, name) or None
        ``("label", None)``, ``("meta", "subject" | "object")``, ``("sensor", <synpipe
        sensor name>)`` or ``("time", None)`` (a time column, which a posture table does not
        have).
    """
    key = _norm(field)
    if key in LABEL_COLUMNS:
        return "label", None
    if key in _META_COLUMNS:
        return "meta", _META_COLUMNS[key]
    if key in ("time", "times", "timems", "timestamp", "t"):
        return "time", None
    for k in (_sensor_key(field), _UNIT_SUFFIX.sub("", key)):
        s = _SENSORS.get(k) or _SENSORS.get(_sensor_key(k))
        if s is not None:
            return "sensor", s
    return None


def _unit_of(field: str) -> str | None:
    m = _UNIT_SUFFIX.search(_norm(field))
    if m is None:
        return None
    return "deg" if m.group(0).startswith("deg") else "rad"


def _delimiter(header: str) -> str:
    for d in ("\t", ",", ";"):
        if d in header:
            return d
    return ","


def _header(line: str) -> tuple[str, list[str], list[tuple[str, str | None] | None]]:
    d = _delimiter(line)
    fields = [f.strip() for f in line.split(d)]
    return d, fields, [posture_column(f) for f in fields]


def sniff_posture_table(head: bytes, path: Path) -> bool:
    """A header with exactly one label column, no time column, and glove sensor names in at
    least half of its columns.

    Not a ``#`` line: the synpipe CSVs (``# synpipe-...``) are never claimed; the raw glove
    table (sensor names, optionally a time column first, never a label) neither, nor does its
    sniff claim a posture table.  Other columns are claimed so that the reader names them.
    """
    text = _text_head(head)
    if text is None:
        return False
    first = re.split(r"\r\n|\r|\n", text, maxsplit=1)[0]
    if not first.strip() or first.lstrip().startswith("#"):
        return False
    _, fields, kinds = _header(first)
    if any(k is not None and k[0] == "time" for k in kinds):
        return False
    sensors = sum(1 for k in kinds if k is not None and k[0] == "sensor")
    labels = sum(1 for k in kinds if k is not None and k[0] == "label")
    return labels == 1 and sensors >= max(1, len(fields) // 2)


def resembles_posture_table(head: bytes, path: Path) -> bool:
    """A label column and sensor names, but refused by the sniff (two labels, a time column,
    few sensors): a damaged or unusual posture table."""
    text = _text_head(head)
    if text is None:
        return False
    first = re.split(r"\r\n|\r|\n", text, maxsplit=1)[0]
    if first.lstrip().startswith("#"):
        return False
    _, _, kinds = _header(first)
    sensors = sum(1 for k in kinds if k is not None and k[0] == "sensor")
    return any(k is not None and k[0] == "label" for k in kinds) and sensors >= 2


def _units_option(path: Path, units: Any) -> str | None:
    if units is None or units in ("rad", "deg"):
        return units
    raise ConfigError(f"{path}: expected 'rad' or 'deg' for reader option 'units', got {units!r}")


def _safe(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9.-]+", "_", label).strip("_") or "posture"


def read_posture_table(path: Path | str, units: str | None = None) -> list[Recording]:
    """Read a static posture table: one single-frame recording per row.

    Parameters
    ----------
    path : path
        The table (see the module docstring).
    units : {"rad", "deg"}, optional
        Units of the angles; by default from the header, else from the values.

    Returns
    -------
    recordings : list of Recording, one per posture row, in file order
        ``units == Units.RAD``; ``joint_names`` the table's sensors in CYBERGLOVE_SENSORS
        order; ``time == [0.0]``; ``values`` shape (1, n_angles) in rad.  ``id``
        ``<stem>__<row>_<label>`` (row 1-based, zero-padded to the row count's width; the
        label made safe for ids).  ``meta``: ``task`` (the label, verbatim), ``posture_id``
        (the id's part after ``__``), ``row`` (1-based data row), ``line`` (1-based line),
        ``subject`` / ``object`` when the table has those columns, ``rate_hz`` None,
        ``file_units`` (``rad`` or ``deg``), ``units_from`` (``option``, ``header`` or
        ``values``), ``source_columns`` (the header's names of the joints),
        ``source_file``, ``source_format == "posture_table"``.

    Raises
    ------
    FormatError
        ``<path>:line <n>: expected ..., got ...`` for an empty file, a header without one
        label column or with an unknown column, a sensor twice, no posture row, an empty
        line, a row with another number of fields, an empty label, a value that is not a
        finite number, an angle not plausible in its units, values partly in rad and partly
        in degrees (without the ``units`` option).
    ConfigError
        For a ``units`` option other than ``rad`` or ``deg``.
    """
    path = Path(path)
    opt = _units_option(path, units)
    lines = read_lines(path)
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise FormatError(f"{path}:line 1: expected a header row (a label column and glove "
                          "sensor names), got an empty file")
    delim, fields, kinds = _header(lines[0])

    def err(n: int) -> Callable[[str], FormatError]:
        return lambda msg: FormatError(f"{path}:line {n}: {msg}")

    labels = [j for j, k in enumerate(kinds) if k and k[0] == "label"]
    if len(labels) != 1:
        if labels:
            raise err(1)(f"expected one label column, got {fields[labels[0]]!r} and "
                         f"{fields[labels[1]]!r}")
        raise err(1)(f"expected a label column ({', '.join(sorted(LABEL_COLUMNS))}), got "
                     f"none among {short(lines[0])}")
    sensor_col: dict[str, int] = {}
    meta_col: dict[str, int] = {}
    for j, (f, k) in enumerate(zip(fields, kinds, strict=True)):
        if k is None or k[0] == "time":
            what = "a time column" if k else short(f)
            raise err(1)(f"expected glove sensor names, a label, subject or object in column "
                         f"{j + 1}, got {what}")
        if k[0] == "sensor":
            name = str(k[1])
            if name in sensor_col:
                raise err(1)(f"expected each sensor once, got {name!r} twice (columns "
                             f"{sensor_col[name] + 1} and {j + 1})")
            sensor_col[name] = j
        elif k[0] == "meta":
            meta_col[str(k[1])] = j
    if not sensor_col:
        raise err(1)("expected at least one glove sensor column, got none")
    names = tuple(s for s in CYBERGLOVE_SENSORS if s in sensor_col)
    cols = [sensor_col[s] for s in names]
    label_col = labels[0]
    body = lines[1:]
    if not body:
        raise err(2)("expected at least one posture row, got end of file")
    n_fields = len(fields)
    rows: list[list[str]] = []
    for i, line in enumerate(body):
        parts = line.split(delim)
        if len(parts) != n_fields:
            if not line.strip():
                raise err(i + 2)("expected a posture row, got an empty line")
            raise err(i + 2)(f"expected {n_fields} values separated by {delim!r} (label + "
                             f"{len(names)} angles{' + ' + str(len(meta_col)) if meta_col else ''}"
                             f"), got {len(parts)}")
        if not parts[label_col].strip():
            raise err(i + 2)(f"expected a grasp label in column {label_col + 1}, got an empty "
                             "field")
        rows.append(parts)
    source = [fields[j] for j in cols]
    try:
        table = np.array([[r[j].strip() for j in cols] for r in rows], dtype=np.float64)
        if any("_" in r[j] for r in rows for j in cols):  # float() takes 1_0, a table does not
            raise ValueError
    except ValueError:
        for i, r in enumerate(rows):
            for s, j in zip(source, cols, strict=True):
                try:
                    if "_" in r[j]:
                        raise ValueError
                    float(r[j])
                except ValueError:
                    raise err(i + 2)(f"expected a number for {s}, got {short(r[j].strip())}"
                                     ) from None
        raise err(2)("expected a table of numbers, got one numpy cannot parse") from None

    def at(i: int) -> str:
        return f"line {i + 2}"

    header_units = {_unit_of(f) for f in source}
    if opt is not None:
        file_units, units_from = opt, "option"
    elif len(header_units) == 1 and None not in header_units:
        file_units, units_from = str(next(iter(header_units))), "header"
    else:
        # finite, and plausible in the widest unit, before the units are guessed from values
        check_plausible(table, source, Units.RAD, where=str(path), place=at, file_unit="deg")
        beyond = np.abs(table) > RAD_LIMIT
        share = float(beyond.mean())
        if share >= _DEGREE_SHARE:
            file_units = "deg"
        elif share > 0:
            i, j = (int(x) for x in np.argwhere(beyond)[0])
            raise err(i + 2)(f"expected angles all in rad or all in degrees, got "
                             f"{table[i, j]:g} for {source[j]} among values in rad; set the "
                             "reader option units (rad or deg)")
        else:
            file_units = "rad"
        units_from = "values"
    if file_units == "deg":
        check_plausible(table, source, Units.RAD, where=str(path), place=at, file_unit="deg")
        values = np.deg2rad(table)
    else:
        check_plausible(table, source, Units.RAD, where=str(path), place=at)
        values = table
    width = len(str(len(rows)))
    out = []
    for i, r in enumerate(rows):
        label = r[label_col].strip()
        part = f"{i + 1:0{width}d}_{_safe(label)}"
        meta: dict[str, Any] = {
            "task": label,
            "posture_id": part,
            "row": i + 1,
            "line": i + 2,
            "rate_hz": None,
            "file_units": file_units,
            "units_from": units_from,
            "source_columns": source,
            "source_file": str(path),
            "source_format": "posture_table",
        }
        for key, j in meta_col.items():
            if r[j].strip():
                meta[key] = r[j].strip()
        out.append(Recording(id=f"{path.stem}__{part}", joint_names=names,
                             time=np.zeros(1), values=values[i:i + 1].copy(), units=Units.RAD,
                             meta=meta))
    return out


register(ReaderSpec(
    format="posture_table", suffixes=(".csv", ".tsv"), sniff=sniff_posture_table,
    read=read_posture_table, options=("units",), resembles=resembles_posture_table,
    description="static hand posture table (one row per grasp: a label and CyberGlove angles "
                "in rad or degrees; each row a single-frame recording)",
))
