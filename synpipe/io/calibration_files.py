"""CyberGlove calibration files: every format in ``../shared/data/real/cyberglove``.

:func:`read_calibration` sniffs the format and returns a calibration dict for
:func:`synpipe.core.calibration.joint_angles_from_raw` (the kinds and their equations
are documented there).  Each format is also registered as an auxiliary file
(``kind="calibration"``) so that ingest can say it was used and ``synpipe inspect``
can describe it.  Angles in the files are converted to rad here, at the edge.

Formats
-------
``two_point_cal``
    asr_cyberglove_lib ``*.cal``: one line per sensor, ``angle_rad:raw angle_rad:raw``
    (read by :func:`synpipe.io.glove.read_two_point_cal`).  Kind ``two_point``.
``shadow_cal_xml``
    Shadow Robot ``cyberglove.cal``: ``<Cyberglove_calibration>`` with one
    ``<Joint name="G_<sensor>">`` for each of the 22 sensors (any order) holding two or more
    ``<calib raw_value=".." calibrated_value=".."/>``; raw values normalised to 0..1
    (in the real file 43 of the 44 are multiples of 1/254, i.e. 8-bit counts / 254),
    calibrated values in degrees.  Kind ``piecewise_linear`` with ``raw_divisor`` 1,
    i.e. it expects normalised raw values, as the Shadow driver publishes them.
``shadow_cal_yaml``
    Shadow Robot ``right_cyberglove.yaml``: ``{"cyberglove_calibration": [["G_<sensor>",
    [[raw, deg], ...]], ...]}`` (JSON-like flow YAML; the trailing comma before the
    closing ``]`` that a strict JSON parser rejects is valid YAML and accepted).  Same
    units and kind as the XML.
``ltaquet_cal_mat``
    ltaquet ``*_cal.mat`` (MATLAB v5): ``gains`` and ``offsets``, 24 entries each, one
    per slot of the CyberGlove record (see :data:`synpipe.io.cyberglove.CYBERGLOVE_SLOTS`).
    Kind ``coupled``: base ``gain_offset`` with ``raw_divisor`` 16 (12-bit counts, 8-bit
    offsets) plus the abduction steps of
    :func:`synpipe.core.calibration.ltaquet_abduction_steps`; accepts raw logs holding
    the first 22 to 24 slots.

Sensors of the Shadow files are put in :data:`synpipe.io.glove.CYBERGLOVE_SENSORS`
order (``G_ThumbRotate`` -> ``ThumbRotate``) whatever their order in the file.

Errors are :class:`~synpipe.errors.FormatError` ``<path>:line <n>: expected ..., got
...`` for a malformed file and :class:`~synpipe.errors.CalibrationError` ``<path>: ...``
for a well-formed file that defines no usable map (two knots at one raw value).
"""

from __future__ import annotations

import math
import re
import xml.parsers.expat
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.core.calibration import (
    check_calibration,
    ltaquet_abduction_steps,
)
from synpipe.errors import CalibrationError, FormatError
from synpipe.io._tables import read_lines, short
from synpipe.io.glove import read_two_point_cal
from synpipe.io.registry import SNIFF_BYTES, AuxSpec, register_aux, xml_root
from synpipe.joints import CYBERGLOVE_SENSORS

MAT_MAGIC = b"MATLAB 5.0 MAT-file"
SHADOW_PREFIX = "G_"
LTAQUET_RAW_DIVISOR = 16
LTAQUET_MIN_SLOTS = 22

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_CAL_LINE_RE = re.compile(rf"^\s*{_NUM}:{_NUM}\s+{_NUM}:{_NUM}\s*$")

# the 24 slots of a CyberGlove record, as named by the ltaquet code's name map
# (namemapCyberglove.m, slots 0..22) with synpipe's names; slot 7 (absolute index
# abduction) has no sensor and slot 23 is unused
CYBERGLOVE_SLOTS: tuple[str, ...] = (
    "ThumbRotate", "ThumbMPJ", "ThumbIJ", "ThumbAb",
    "IndexMPJ", "IndexPIJ", "IndexDIJ", "IndexAb",
    "MiddleMPJ", "MiddlePIJ", "MiddleDIJ", "MiddleIndexAb",
    "RingMPJ", "RingPIJ", "RingDIJ", "RingMiddleAb",
    "PinkieMPJ", "PinkiePIJ", "PinkieDIJ", "PinkieRingAb",
    "PalmArch", "WristPitch", "WristYaw", "Unused23",
)  # fmt: skip
"""The 24 slots of a CyberGlove record: CYBERGLOVE_SENSORS with ``IndexAb`` at 7 and an
unused slot 23."""


# ------------------------------------------------------------------ helpers


def _text_head(head: bytes) -> str | None:
    """The sniffed head as text: UTF-8 (BOM dropped; a character cut by the sniff window is
    dropped too), None for anything else (NUL bytes, as in UTF-16, are not text)."""
    if b"\x00" in head:
        return None
    if head.startswith(b"\xef\xbb\xbf"):
        head = head[3:]
    try:
        return head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:  # not merely a character cut by the sniff limit
            return None
        return head[: exc.start].decode("utf-8")


def _finite(text: str) -> float | None:
    try:
        v = float(text)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def _sensor_from_shadow(name: str, err: Callable[[str], FormatError]) -> str:
    bare = name[len(SHADOW_PREFIX):] if name.startswith(SHADOW_PREFIX) else None
    if bare not in CYBERGLOVE_SENSORS:
        raise err(f"expected a joint name G_<sensor> with a CyberGlove sensor "
                  f"(G_ThumbRotate ... G_WristYaw), got {short(name)}")
    return str(bare)


def _shadow_calibration(path: Path, fmt: str, joints: dict[str, list[list[float]]],
                        lines: dict[str, int], end_line: int) -> dict[str, Any]:
    """piecewise_linear dict from joint -> [[raw, deg], ...], in CYBERGLOVE_SENSORS order."""
    missing = [s for s in CYBERGLOVE_SENSORS if s not in joints]
    if missing:
        raise FormatError(f"{path}:line {end_line}: expected all {len(CYBERGLOVE_SENSORS)} "
                          f"CyberGlove joints, got {len(joints)} (missing G_{missing[0]})")
    names = list(CYBERGLOVE_SENSORS)
    knots = [[[raw, math.radians(deg)] for raw, deg in joints[s]] for s in names]
    cal = {"kind": "piecewise_linear", "knots": knots, "raw_divisor": 1.0,
           "raw_units": "normalised 0..1", "joint_names": names, "n_sensors": len(names),
           "file": str(path), "source_format": fmt}
    try:
        return check_calibration(cal)
    except CalibrationError as exc:
        m = re.match(r"sensor (\d+): (.*)", str(exc))
        if m:
            joint = names[int(m.group(1))]
            raise CalibrationError(f"{path}:line {lines[joint]}: G_{joint}: {m.group(2)}") from None
        raise CalibrationError(f"{path}: {exc}") from None


# ------------------------------------------------------------------ two-point .cal


def read_two_point_calibration(path: Path | str) -> dict[str, Any]:
    """An asr two-point ``.cal`` file as a ``two_point`` calibration dict.

    Raises
    ------
    FormatError
        ``<path>:line <n>: ...`` for a malformed line.
    CalibrationError
        ``<path>:line <n>: ...`` for two points with one count and two angles.
    """
    path = Path(path)
    points = read_two_point_cal(path)
    cal = {"kind": "two_point", "points": points.tolist(), "n_sensors": int(points.shape[0]),
           "file": str(path), "source_format": "two_point_cal"}
    try:
        return check_calibration(cal)
    except CalibrationError as exc:
        m = re.match(r"sensor (\d+): (.*)", str(exc))
        if m:
            raise CalibrationError(f"{path}:line {int(m.group(1)) + 1}: {m.group(2)}") from None
        raise CalibrationError(f"{path}: {exc}") from None


def sniff_two_point_cal(head: bytes, path: Path) -> bool:
    """True iff the first non-blank line reads ``number:number number:number``."""
    text = _text_head(head)
    if text is None:
        return False
    for line in re.split(r"\r\n|\r|\n", text):
        if line.strip():
            return bool(_CAL_LINE_RE.match(line))
    return False


def describe_two_point_cal(path: Path) -> str:
    cal = read_two_point_calibration(path)
    return f"two-point calibration, {cal['n_sensors']} sensors"


# ----------------------------------------------------------------- Shadow XML


def read_shadow_cal_xml(path: Path | str) -> dict[str, Any]:
    """A Shadow ``cyberglove.cal`` XML as a ``piecewise_linear`` calibration dict.

    Returns
    -------
    calibration : dict
        ``knots`` per sensor ``[[raw_normalised, angle_rad], ...]`` in
        CYBERGLOVE_SENSORS order, ``joint_names``, ``n_sensors``, ``file``.

    Raises
    ------
    FormatError
        ``<path>:line <n>: expected ..., got ...`` for XML that is not well formed
        (truncated), an unexpected element, a missing or non-numeric attribute, a
        raw value outside 0..1, an unknown or repeated joint, or no joint at all.
    CalibrationError
        For a joint with fewer than two points or two points at one raw value.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise FormatError(f"{path}: expected a readable file, got {exc.strerror}") from None
    parser = xml.parsers.expat.ParserCreate()
    stack: list[str] = []
    joints: dict[str, list[list[float]]] = {}
    lines: dict[str, int] = {}
    current: list[str] = []

    def err(msg: str) -> FormatError:
        return FormatError(f"{path}:line {parser.CurrentLineNumber}: {msg}")

    def start(tag: str, attrs: dict[str, str]) -> None:
        depth = len(stack)
        stack.append(tag)
        if depth == 0:
            if tag != "Cyberglove_calibration":
                raise err(f"expected the root element <Cyberglove_calibration>, got <{tag}>")
        elif depth == 1:
            if tag != "Joint":
                raise err(f"expected a <Joint> element, got <{tag}>")
            if "name" not in attrs:
                raise err("expected a name attribute on <Joint>, got none")
            sensor = _sensor_from_shadow(attrs["name"], err)
            if sensor in joints:
                raise err(f"expected joint {attrs['name']} once, got it again (first on line "
                          f"{lines[sensor]})")
            joints[sensor] = []
            lines[sensor] = parser.CurrentLineNumber
            current[:] = [sensor]
        elif depth == 2:
            if tag != "calib":
                raise err(f"expected a <calib> element, got <{tag}>")
            pt = []
            for key in ("raw_value", "calibrated_value"):
                if key not in attrs:
                    raise err(f"expected a {key} attribute on <calib>, got none")
                v = _finite(attrs[key])
                if v is None:
                    raise err(f"expected a finite number as {key}, got {short(attrs[key])}")
                pt.append(v)
            if not 0.0 <= pt[0] <= 1.0:
                raise err(f"expected a normalised raw_value in 0..1, got {pt[0]:g}")
            joints[current[0]].append(pt)
        else:
            raise err(f"expected no element inside <calib>, got <{tag}>")

    def end(tag: str) -> None:
        stack.pop()

    def chars(text: str) -> None:
        if text.strip() and len(stack) != 0:
            raise err(f"expected only elements, got text {short(text.strip())}")

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = chars
    try:
        parser.Parse(data, True)
    except xml.parsers.expat.ExpatError as exc:
        raise FormatError(f"{path}:line {exc.lineno}: expected well-formed XML, got "
                          f"{xml.parsers.expat.ErrorString(exc.code)}") from None
    if not joints:
        raise FormatError(f"{path}:line {parser.CurrentLineNumber}: expected at least one "
                          "<Joint> with <calib> points, got none")
    return _shadow_calibration(path, "shadow_cal_xml", joints, lines, parser.CurrentLineNumber)


def sniff_shadow_cal_xml(head: bytes, path: Path) -> bool:
    """An XML document whose root element is ``<Cyberglove_calibration>``, after any prolog."""
    return xml_root(head, path) == "Cyberglove_calibration"


def describe_shadow_cal_xml(path: Path) -> str:
    cal = read_shadow_cal_xml(path)
    return (f"Shadow CyberGlove calibration (XML, raw normalised 0..1 to degrees), "
            f"{cal['n_sensors']} joints")


# ---------------------------------------------------------------- Shadow YAML


def read_shadow_cal_yaml(path: Path | str) -> dict[str, Any]:
    """A Shadow ``*_cyberglove.yaml`` as a ``piecewise_linear`` calibration dict.

    A trailing comma before a closing ``]`` is accepted (it is valid YAML).

    Raises
    ------
    FormatError
        ``<path>:line <n>: expected ..., got ...`` for malformed YAML, a structure
        other than ``{cyberglove_calibration: [[name, [[raw, deg], ...]], ...]}``, a
        non-numeric or non-finite value, a raw value outside 0..1, an unknown or
        repeated joint.
    CalibrationError
        For a joint with fewer than two points or two points at one raw value.
    """
    import yaml

    path = Path(path)
    text = "\n".join(read_lines(path))
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else 1
        raise FormatError(f"{path}:line {line}: expected well-formed YAML, got "
                          f"{exc.problem or exc.context}") from None
    except yaml.YAMLError as exc:
        raise FormatError(f"{path}:line 1: expected well-formed YAML, got {exc}") from None

    def at(node: Any) -> Callable[[str], FormatError]:
        return lambda msg: FormatError(f"{path}:line {node.start_mark.line + 1}: {msg}")

    if root is None:
        raise FormatError(f"{path}:line 1: expected a mapping with key cyberglove_calibration, "
                          "got an empty file")
    if not isinstance(root, yaml.MappingNode):
        raise at(root)(f"expected a mapping with key cyberglove_calibration, got a {root.id}")
    entries = None
    for key, value in root.value:
        if isinstance(key, yaml.ScalarNode) and key.value == "cyberglove_calibration":
            entries = value
    if entries is None:
        raise at(root)("expected the key cyberglove_calibration, got keys "
                       + ", ".join(str(k.value) for k, _ in root.value))
    if not isinstance(entries, yaml.SequenceNode) or not entries.value:
        got = "an empty list" if isinstance(entries, yaml.SequenceNode) else f"a {entries.id}"
        raise at(entries)(f"expected a non-empty list of [joint, [[raw, deg], ...]], got {got}")

    def number(node: Any, what: str) -> float:
        v = _finite(node.value) if isinstance(node, yaml.ScalarNode) and node.tag in (
            "tag:yaml.org,2002:int", "tag:yaml.org,2002:float") else None
        if v is None:
            got = short(node.value) if isinstance(node, yaml.ScalarNode) else f"a {node.id}"
            raise at(node)(f"expected a finite number as {what}, got {got}")
        return v

    joints: dict[str, list[list[float]]] = {}
    lines: dict[str, int] = {}
    for entry in entries.value:
        if (not isinstance(entry, yaml.SequenceNode) or len(entry.value) != 2
                or not isinstance(entry.value[0], yaml.ScalarNode)):
            n = len(entry.value) if isinstance(entry, yaml.SequenceNode) else entry.id
            raise at(entry)(f"expected an entry [joint, [[raw, deg], ...]], got {n} "
                            f"{'items' if isinstance(n, int) else ''}".rstrip())
        name_node, pts_node = entry.value
        sensor = _sensor_from_shadow(name_node.value, at(name_node))
        if sensor in joints:
            raise at(name_node)(f"expected joint {name_node.value} once, got it again "
                                f"(first on line {lines[sensor]})")
        if not isinstance(pts_node, yaml.SequenceNode) or not pts_node.value:
            raise at(pts_node)(f"expected a list of [raw, deg] points for {name_node.value}, "
                               "got none")
        pts = []
        for p in pts_node.value:
            if not isinstance(p, yaml.SequenceNode) or len(p.value) != 2:
                got = (f"{len(p.value)} value{'' if len(p.value) == 1 else 's'}"
                       if isinstance(p, yaml.SequenceNode) else
                       short(str(getattr(p, "value", p.id))))
                raise at(p)(f"expected a point [raw, deg] for {name_node.value}, got {got}")
            raw = number(p.value[0], "raw value")
            deg = number(p.value[1], "calibrated value (deg)")
            if not 0.0 <= raw <= 1.0:
                raise at(p)(f"expected a normalised raw value in 0..1 for {name_node.value}, "
                            f"got {raw:g}")
            pts.append([raw, deg])
        joints[sensor] = pts
        lines[sensor] = name_node.start_mark.line + 1
    return _shadow_calibration(path, "shadow_cal_yaml", joints, lines,
                               entries.end_mark.line + 1)


def sniff_shadow_cal_yaml(head: bytes, path: Path) -> bool:
    text = _text_head(head)
    return (text is not None and "cyberglove_calibration" in text
            and not text.lstrip().startswith("<"))


def describe_shadow_cal_yaml(path: Path) -> str:
    cal = read_shadow_cal_yaml(path)
    return (f"Shadow CyberGlove calibration (YAML, piecewise linear, raw normalised 0..1 "
            f"to degrees), {cal['n_sensors']} joints")


# --------------------------------------------------------- ltaquet gains/offsets .mat


def mat_variables(path: Path) -> dict[str, tuple[int, ...]] | None:
    """Names and shapes of the variables of a MATLAB v5 file; None if unreadable."""
    from scipy.io import loadmat, whosmat

    try:
        return {name: tuple(shape) for name, shape, _ in whosmat(str(path))}
    except Exception:  # noqa: BLE001 - any failure means "not a readable MAT-file"
        pass
    try:  # whosmat fails on MATLAB objects (string arrays) that loadmat skips
        return {k: tuple(np.shape(v)) for k, v in loadmat(str(path)).items()
                if not k.startswith("__")}
    except Exception:  # noqa: BLE001
        return None


def load_mat(path: Path) -> dict[str, Any]:
    """``scipy.io.loadmat`` with every failure turned into one FormatError line.

    The line names where the file is damaged (:func:`synpipe.io._matfile.mat_damage`: the
    variable and byte of a truncation) when that can be found, else scipy's message.
    """
    from scipy.io import loadmat

    from synpipe.io._matfile import mat_damage

    try:
        return dict(loadmat(str(path)))
    except Exception as exc:  # noqa: BLE001 - scipy raises many types for a broken file
        damage = mat_damage(path)
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise FormatError(f"{path}: expected a readable MATLAB v5 MAT-file, got "
                          f"{damage or short(msg, 80)}") from None


def _mat_vector(path: Path, mat: dict[str, Any], key: str) -> np.ndarray:
    v = mat.get(key)
    if v is None:
        names = ", ".join(k for k in mat if not k.startswith("__")) or "none"
        raise FormatError(f"{path}: expected a field {key!r}, got fields {names}")
    a = np.asarray(v)
    if a.dtype.kind not in "fiu" or a.ndim > 2 or (a.ndim == 2 and min(a.shape) != 1) \
            or a.size == 0:
        raise FormatError(f"{path}: expected {key} as a numeric vector, got "
                          f"{a.dtype.name} of shape {a.shape}")
    a = a.astype(np.float64).ravel()
    bad = ~np.isfinite(a)
    if bad.any():
        k = int(np.argmax(bad))
        raise FormatError(f"{path}:entry {k}: expected a finite number in {key}, got {a[k]}")
    return a


def read_gain_offset_mat(path: Path | str) -> dict[str, Any]:
    """An ltaquet ``*_cal.mat`` (``gains``, ``offsets``) as a ``coupled`` calibration.

    Returns
    -------
    calibration : dict
        ``{"kind": "coupled", "base": {"kind": "gain_offset", "gains", "offsets",
        "raw_divisor": 16, "min_sensors": 22}, "steps": ltaquet_abduction_steps(...),
        "joint_names": CYBERGLOVE_SLOTS[:n], "n_sensors": n, "min_sensors": 22}`` with
        ``n`` the number of entries (24 in the real files).

    Raises
    ------
    FormatError
        ``<path>: expected ..., got ...`` for an unreadable file, a missing field, a
        non-numeric or non-vector field, gains and offsets of different lengths, fewer
        than 22 or more than 24 entries; ``<path>:entry <k>: ...`` for a non-finite entry.
    """
    path = Path(path)
    mat = load_mat(path)
    gains = _mat_vector(path, mat, "gains")
    offsets = _mat_vector(path, mat, "offsets")
    if gains.shape != offsets.shape:
        raise FormatError(f"{path}: expected as many offsets as gains ({gains.size}), got "
                          f"{offsets.size}")
    n = gains.size
    if not LTAQUET_MIN_SLOTS <= n <= len(CYBERGLOVE_SLOTS):
        raise FormatError(f"{path}: expected {LTAQUET_MIN_SLOTS} to {len(CYBERGLOVE_SLOTS)} "
                          f"gains (one per CyberGlove slot), got {n}")
    lo = min(LTAQUET_MIN_SLOTS, n)
    base = {"kind": "gain_offset", "gains": gains.tolist(), "offsets": offsets.tolist(),
            "raw_divisor": float(LTAQUET_RAW_DIVISOR), "n_sensors": n, "min_sensors": lo}
    cal = {"kind": "coupled", "base": base,
           "steps": ltaquet_abduction_steps(gains, offsets, raw_divisor=LTAQUET_RAW_DIVISOR),
           "joint_names": list(CYBERGLOVE_SLOTS[:n]), "n_sensors": n, "min_sensors": lo,
           "file": str(path), "source_format": "ltaquet_cal_mat"}
    try:
        return check_calibration(cal)
    except CalibrationError as exc:
        raise CalibrationError(f"{path}: {exc}") from None


def sniff_gain_offset_mat(head: bytes, path: Path) -> bool:
    if not head.startswith(MAT_MAGIC):
        return False
    names = mat_variables(path)
    return names is not None and "gains" in names and "offsets" in names


def describe_gain_offset_mat(path: Path) -> str:
    cal = read_gain_offset_mat(path)
    return (f"gain/offset calibration (ltaquet .mat, with abduction coupling), "
            f"{cal['n_sensors']} CyberGlove slots")


# ------------------------------------------------------------------- front door

_READERS: dict[str, Callable[[Path], dict[str, Any]]] = {
    "ltaquet_cal_mat": read_gain_offset_mat,
    "shadow_cal_xml": read_shadow_cal_xml,
    "shadow_cal_yaml": read_shadow_cal_yaml,
    "two_point_cal": read_two_point_calibration,
}
_SNIFFERS: dict[str, Callable[[bytes, Path], bool]] = {
    "ltaquet_cal_mat": sniff_gain_offset_mat,
    "shadow_cal_xml": sniff_shadow_cal_xml,
    "shadow_cal_yaml": sniff_shadow_cal_yaml,
    "two_point_cal": sniff_two_point_cal,
}
_BY_SUFFIX = {".mat": "ltaquet_cal_mat", ".yaml": "shadow_cal_yaml", ".yml": "shadow_cal_yaml",
              ".cal": "two_point_cal"}


def calibration_format(path: Path | str) -> str | None:
    """The calibration format of ``path`` by content, else by suffix; None if neither."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(SNIFF_BYTES)
    except OSError as exc:
        raise FormatError(f"{path}: expected a readable file, got {exc.strerror}") from None
    for fmt, sniff in _SNIFFERS.items():
        if sniff(head, path):
            return fmt
    if path.suffix.lower() == ".cal" and head.lstrip().startswith(b"<"):
        return "shadow_cal_xml"
    return _BY_SUFFIX.get(path.suffix.lower())


def read_calibration(path: Path | str) -> dict[str, Any]:
    """Read a CyberGlove calibration file of any supported format.

    The format is sniffed from the content (first 4096 bytes), falling back on the
    suffix (``.mat``, ``.yaml``/``.yml``, ``.cal``) so that a damaged file gets the
    specific error of its format.

    Returns
    -------
    calibration : dict
        JSON-serialisable, with ``kind``, ``file``, ``source_format`` and
        ``n_sensors``; see :mod:`synpipe.core.calibration` for the kinds.

    Raises
    ------
    FormatError
        If no format claims the file, or the file is malformed.
    CalibrationError
        If it is well formed but defines no usable map.
    """
    path = Path(path)
    if not path.is_file():
        raise FormatError(f"{path}: expected a readable calibration file, got nothing there")
    fmt = calibration_format(path)
    if fmt is None:
        raise FormatError(f"{path}: expected a calibration file ({', '.join(sorted(_READERS))}), "
                          "got a file no calibration reader recognises")
    return _READERS[fmt](path)


register_aux(AuxSpec(format="two_point_cal", kind="calibration", sniff=sniff_two_point_cal,
                     describe=describe_two_point_cal))
register_aux(AuxSpec(format="shadow_cal_xml", kind="calibration", sniff=sniff_shadow_cal_xml,
                     describe=describe_shadow_cal_xml))
register_aux(AuxSpec(format="shadow_cal_yaml", kind="calibration", sniff=sniff_shadow_cal_yaml,
                     describe=describe_shadow_cal_yaml))
register_aux(AuxSpec(format="ltaquet_cal_mat", kind="calibration", sniff=sniff_gain_offset_mat,
                     describe=describe_gain_offset_mat))
