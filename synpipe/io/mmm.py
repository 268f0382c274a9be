"""Master Motor Map (MMM) motions, legacy XML layout (and the dispatch to the 2.0 layout).

The legacy layout, as written by the KIT MMMTools before the 2.0 sensor format::

    <MMM>
      <Motion name='subject_id_4'>
        <Model><File>mmm.xml</File></Model>
        <ModelProcessorConfig type='Winter'><Height>1.82</Height><Mass>100</Mass>
        </ModelProcessorConfig>
        <JointOrder><Joint name='BLNx_joint'/> ...</JointOrder>
        <MotionFrames>
          <MotionFrame>
            <Timestep>0.01</Timestep>                 (s)
            <RootPosition>x y z</RootPosition>        (mm)
            <RootRotation>r p y</RootRotation>        (rad)
            <JointPosition>q_0 ... q_n-1</JointPosition>   (rad, JointOrder order)
            <JointVelocity>..</JointVelocity> <JointAcceleration>..</JointAcceleration>
          </MotionFrame> ...

:func:`read_mmm` streams the file (``iterparse`` with every finished frame cleared), collects
the texts of each frame and converts them to numbers in one numpy call per quantity, so memory
holds the numbers and not the element tree.  Files up to 64 MB written the regular way take a
faster path to the same texts (:func:`_regular_frames`); every other file, and every file with
an error, is streamed.  ``JointVelocity`` and ``JointAcceleration`` are
ignored: the files we have seen hold zeros there.
"""

from __future__ import annotations

import gc
import io
import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, cast
from xml.parsers import expat

import numpy as np

from synpipe.core.derive import nominal_rate
from synpipe.errors import FormatError
from synpipe.fsutil import atomic_write
from synpipe.io._xml import escape, quoteattr
from synpipe.io.registry import ReaderSpec, near_name, register, xml_root
from synpipe.recording import Recording, Units, check_plausible, check_radians, check_recording

__all__ = [
    "MMM_ARM_JOINTS",
    "MMM_ARM_LIMITS",
    "MMM_JOINT_NAMES",
    "is_mmm_joint",
    "read_mmm",
    "read_mmm_model_limits",
    "sniff_mmm",
    "write_mmm",
]

# --------------------------------------------------------------------------------------------
# Joint names and limits of the KIT MMM reference model (facts, not code).

_BODY_JOINTS = (
    "BLNx", "BLNy", "BLNz", "BPx", "BPy", "BPz", "BTx", "BTy", "BTz", "BUNx", "BUNy", "BUNz",
)
_SIDE_JOINTS = (
    "Ax", "Ay", "Az", "Ex", "Ez", "Hx", "Hy", "Hz", "Kx", "Sx", "Sy", "Sz", "Wx", "Wy", "Fx",
    "Mrot", "SCx", "SCy", "SCz",
)
_FINGER_JOINTS = (
    "11y", "11z", "12y", "13y", "21x", "21y", "22y", "23y", "31x", "31y", "32y", "33y",
    "40y", "41x", "41y", "42y", "43y", "50y", "51x", "51y", "52y", "53y",
)

#: The revolute joints of the MMM reference model that a motion's ``JointOrder`` may name:
#: 44 body joints, the clavicle joints ``LSC*``/``RSC*`` and 2 x 22 finger joints.
MMM_JOINT_NAMES: frozenset[str] = frozenset(
    [f"{j}_joint" for j in _BODY_JOINTS]
    + [f"{s}{j}_joint" for s in "LR" for j in _SIDE_JOINTS]
    + [f"{s}FingerJoint{j}_joint" for s in ("Left", "Right") for j in _FINGER_JOINTS]
)

# The model's fixed/prismatic segment nodes (BPSegment_joint, LSCsegment_joint,
# LeftEyeSegmentX_joint, ...) are accepted as well: some exporters list them.
_SEGMENT_JOINT = re.compile(r"\w*segment[xy]?_joint", re.IGNORECASE)

#: The 14 arm joints, left arm then right arm: shoulder x y z, elbow x z, wrist x y.
MMM_ARM_JOINTS: tuple[str, ...] = tuple(
    f"{s}{j}_joint" for s in "LR" for j in ("Sx", "Sy", "Sz", "Ex", "Ez", "Wx", "Wy")
)

#: Joint limits (lo, hi) in rad of the 14 arm joints.
#: Source: KIT MMM reference model, mmm.xml (``<limits lo hi units='radian'>``).
MMM_ARM_LIMITS: dict[str, tuple[float, float]] = {
    "LSx_joint": (-1.22173, 3.31613),
    "LSy_joint": (0.0, 2.79253),
    "LSz_joint": (-1.22173, 1.0472),
    "LEx_joint": (0.0, 2.79253),
    "LEz_joint": (-1.5708, 1.5708),
    "LWx_joint": (-0.523599, 0.349066),
    "LWy_joint": (-1.22173, 1.5708),
    "RSx_joint": (-1.22173, 3.31613),
    "RSy_joint": (-2.79253, 0.0),
    "RSz_joint": (-1.0472, 1.22173),
    "REx_joint": (0.0, 2.79253),
    "REz_joint": (-1.5708, 1.5708),
    "RWx_joint": (-0.523599, 0.349066),
    "RWy_joint": (-1.5708, 1.22173),
}


def is_mmm_joint(name: str) -> bool:
    """True when ``name`` is a joint or segment node of the MMM reference model."""
    return name in MMM_JOINT_NAMES or _SEGMENT_JOINT.fullmatch(name) is not None


# --------------------------------------------------------------------------------------------
# Sniffing

def sniff_mmm(head: bytes, path: Path) -> bool:
    """True when a file is an XML document whose root element is ``<MMM>``.

    Only the content counts, not the suffix: an MMM reference model (root ``<Robot>``) is not
    an MMM motion although both end in ``.xml``.  Any prolog (declaration, comments, DOCTYPE)
    may come first, however long (:func:`synpipe.io.registry.xml_root`).

    Parameters
    ----------
    head : bytes
        The first bytes of the file (:data:`synpipe.io.registry.SNIFF_BYTES`).
    path : Path
        The file, read on when a long prolog fills ``head``.
    """
    return xml_root(head, path) == "MMM"


def resembles_mmm(head: bytes, path: Path) -> bool:
    """An XML root element one letter off ``<MMM>`` (or ``<MMM...>``): a damaged motion."""
    return near_name(xml_root(head, path), "mmm")


# --------------------------------------------------------------------------------------------
# Error helpers


class _SensorLayout(Exception):
    """Raised by the legacy stream on meeting ``<Sensors>``: the file is in the 2.0 layout."""


class _Found(Exception):
    def __init__(self, line: int) -> None:
        self.line = line


def _line_of(path: Path, want: Callable[[str, dict[str, str], int], bool]) -> int | None:
    """Line of the first start tag for which ``want(tag, attrs, depth)`` holds.

    Only called on the way to an error: ``iterparse`` does not tell element lines, so the file
    is scanned a second time with expat, which does.
    """
    parser = expat.ParserCreate()
    depth = 0

    def start(tag: str, attrs: dict[str, str]) -> None:
        nonlocal depth
        depth += 1
        if want(tag, attrs, depth):
            raise _Found(parser.CurrentLineNumber)

    def end(tag: str) -> None:
        nonlocal depth
        depth -= 1

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        with open(path, "rb") as fh:
            parser.ParseFile(fh)
    except _Found as found:
        return found.line
    except (expat.ExpatError, OSError):
        return None
    return None


def _nth(tag: str, depth: int, n: int) -> Callable[[str, dict[str, str], int], bool]:
    """Predicate for :func:`_line_of`: the ``n``-th (0-based) ``tag`` at ``depth`` (root 1)."""
    seen = -1

    def want(t: str, attrs: dict[str, str], d: int) -> bool:
        nonlocal seen
        if t == tag and d == depth:
            seen += 1
            return seen == n
        return False

    return want


def _nth_in_motion(tag: str, motion: int) -> Callable[[str, dict[str, str], int], bool]:
    """Predicate for :func:`_line_of`: the first child ``tag`` of the ``motion``-th <Motion>."""
    seen = -1

    def want(t: str, attrs: dict[str, str], d: int) -> bool:
        nonlocal seen
        if d == 2:
            seen += 1
        return d == 3 and t == tag and seen == motion

    return want


def _at_line(path: Path, line: int | None) -> str:
    return f"{path}:line {line}" if line is not None else str(path)


def _parse_error(path: Path, err: ET.ParseError) -> FormatError:
    line, col = err.position
    what = re.sub(r":\s*line \d+, column \d+$", "", str(err))
    return FormatError(f"{path}:line {line}: expected well-formed XML, got {what} (column {col})")


def _floats(texts: list[str | None], ncols: int, what: str, where: str,
            first: int = 0) -> np.ndarray:
    """Numbers of ``texts`` (one per frame, frames ``first``...) as shape (len(texts), ncols).

    The fast path is one ``np.loadtxt`` call, which checks each frame's value count; on any
    trouble the slow path walks the frames to name the first bad one (or to accept values that
    loadtxt cannot take, such as one frame's values split over several lines).
    """
    n = len(texts)
    if n == 0:
        return np.empty((0, ncols))
    try:
        # a None (empty element) makes loadtxt raise TypeError: the slow path names it
        arr = np.loadtxt(cast("list[str]", texts), dtype=np.float64, comments=None, ndmin=2)
        if arr.shape == (n, ncols):
            return arr
    except (ValueError, TypeError):
        pass
    out = np.empty((n, ncols))
    for i, text in enumerate(texts, start=first):
        parts = text.split() if text else []
        if len(parts) != ncols:
            raise FormatError(
                f"{where}:frame {i}: expected {ncols} value{'s' * (ncols != 1)} in <{what}>, "
                f"got {len(parts)}"
            )
        for k, part in enumerate(parts):
            try:
                if "_" in part:  # Python's float() takes 1_000, XML number lists do not
                    raise ValueError(part)
                out[i - first, k] = float(part)
            except ValueError:
                raise FormatError(
                    f"{where}:frame {i}: expected a number as value {k + 1} of <{what}>, "
                    f"got {part!r}"
                ) from None
    return out


def _finite(arr: np.ndarray, what: str, where: str) -> None:
    bad = ~np.isfinite(arr)
    if bad.any():
        i, k = (int(x) for x in np.argwhere(bad)[0])
        raise FormatError(
            f"{where}:frame {i}: expected finite values in <{what}>, got {arr[i, k]} "
            f"as value {k + 1}"
        )


# --------------------------------------------------------------------------------------------
# Reader

# Frames whose texts are held before they are converted to numbers; bounds the memory spent
# on text to a few MB whatever the file size.
_BATCH = 4096
_FRAME_TAGS = ("Timestep", "JointPosition", "RootPosition", "RootRotation")


class _Motion:
    """What one ``<Motion>`` element has told so far."""

    def __init__(self, name: str, index: int) -> None:
        self.name = name
        self.index = index
        self.joints: list[str] = []
        self.joint_order_seen = False
        self.model_file: str | None = None
        self.subject: str | None = None
        self.height: float | None = None
        self.mass: float | None = None
        self.task: str | None = None
        self.obj: str | None = None
        self.repetition: int | None = None
        self.comments: list[str] = []
        self.has_frames = False
        self.skip = False  # MotionFrames without JointOrder: an object's root trajectory
        self.n_frames = 0
        # texts of the frames not yet converted, one list per frame element
        self.texts: dict[str, list[str | None]] = {t: [] for t in _FRAME_TAGS}
        self.done = 0  # frames already converted into self.arrays
        self.arrays: dict[str, list[np.ndarray]] = {t: [] for t in _FRAME_TAGS}
        self.per_frame: dict[str, int] = {}  # 1 if frame 0 had the element, else 0

    def ncols(self, tag: str) -> int:
        return len(self.joints) if tag == "JointPosition" else 1 if tag == "Timestep" else 3

    def flush(self, where: str) -> None:
        """Convert the held texts to numbers."""
        for tag, texts in self.texts.items():
            if texts:
                self.arrays[tag].append(_floats(texts, self.ncols(tag), tag, where, self.done))
                texts.clear()
        self.done = self.n_frames

    def numbers(self, tag: str) -> np.ndarray | None:
        parts = self.arrays[tag]
        if not parts:
            return None
        return parts[0] if len(parts) == 1 else np.concatenate(parts)


_Built = tuple[_Motion, tuple[str, ...], np.ndarray, np.ndarray, dict[str, Any]]
#: one ``<MotionFrames>`` of the fast path: its frame count and its frame elements' texts by tag
_Frames = tuple[int, dict[str, list[str | None]]]


def read_mmm(path: Path) -> list[Recording]:
    """Read every joint motion of an MMM XML file, legacy or 2.0 (``<Sensors>``) layout.

    A file in which a ``<Motion>`` has a ``<Sensors>`` child is read by
    :func:`synpipe.io.mmm_sensors.read_mmm_sensor_layout` (which documents what it returns and
    raises); what follows is the legacy layout.

    Parameters
    ----------
    path : Path
        An ``.xml`` file whose root is ``<MMM>``, legacy layout (see the module docstring).

    Returns
    -------
    list of Recording
        One per ``<Motion>`` with a ``<JointOrder>`` and ``<MotionFrames>``, in file order.
        ``id`` is the file stem (plus ``__<motion name>`` when the file has several).
        ``joint_names`` come from ``JointOrder``; ``time``, shape (n_frames,), from
        ``Timestep`` in s; ``values``, shape (n_frames, n_joints), from ``JointPosition``
        in rad (``units == Units.RAD``); ``velocities`` is None (the files' JointVelocity
        is ignored).  ``meta`` holds ``source_file``, ``source_format`` (``"mmm"``),
        ``motion_name``, ``subject`` (``<Subject>`` if given, else the motion name),
        ``rate_hz`` (estimated from the time stamps, None for a single frame), ``model_file``
        (None if absent), ``root_position_mm`` and ``root_rotation_rad`` (ndarrays of shape
        (n_frames, 3), in mm and rad, when the frames have them), and when the file has them
        ``height_m``, ``mass_kg``, ``task``, ``object``, ``repetition`` (int) and
        ``comment``.

        Motions that have frames but neither ``JointOrder`` nor ``JointPosition`` (the root
        trajectories of objects in KIT files) are skipped; their names are listed in
        ``meta["object_motions"]`` of every returned recording.

    Raises
    ------
    FormatError
        On one line naming the file and the line or 0-based frame: malformed or truncated
        XML, a root other than ``<MMM>``, no ``<JointOrder>``, a joint name that is not an
        MMM joint, a frame without ``Timestep`` or ``JointPosition`` or with the wrong
        number of values, non-numeric, NaN or infinite values, a first time stamp below 0
        (MMM times count from the start), non-increasing time stamps, angles that are
        obviously in degrees, root positions beyond 100 m
        (:func:`synpipe.recording.check_plausible`).
    """
    path = Path(path)
    try:
        fh = open(path, "rb")
    except OSError as err:
        raise FormatError(f"{path}: expected a readable file, got {err.strerror}") from None
    # The pass allocates millions of short-lived objects and keeps hundreds of thousands of
    # texts alive; the cyclic GC would rescan them again and again (about a quarter of the
    # run time) for no garbage: nothing here makes cycles.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        with fh:
            fast = _regular_frames(fh)
            if fast is not None:
                try:
                    skeleton, frames = fast
                    motions, built = _stream(path, io.BytesIO(skeleton), frames)
                    return _recordings(path, motions, built)
                except (FormatError, ET.ParseError, _Irregular):
                    # the stream below names the problem, with the line of the file
                    fh.seek(0)
            motions, built = _stream(path, fh)
        return _recordings(path, motions, built)
    except _SensorLayout:
        pass
    except ET.ParseError as err:
        raise _parse_error(path, err) from None
    finally:
        if gc_was_enabled:
            gc.enable()
    from synpipe.io.mmm_sensors import read_mmm_sensor_layout  # imports this module

    return read_mmm_sensor_layout(path)


def _stream(path: Path, fh: Any, frames: list[_Frames] | None = None
            ) -> tuple[list[_Motion], list[_Built]]:
    """One iterparse pass: numbers of every frame, metadata of every motion.

    ``frames``: the skeleton of :func:`_regular_frames` is streamed instead of the file, and the
    texts of the n-th ``<MotionFrames>`` (its frame elements' texts, by tag) come from here.
    """
    where = str(path)
    bodies = iter(frames) if frames is not None else None
    motions: list[_Motion] = []
    built: list[_Built] = []
    # start tags seen per (tag, depth) outside the frames, to find an element's line on error
    counts: dict[tuple[str, int], int] = {}
    m: _Motion | None = None
    section = ""  # tag of the current child of <Motion>
    in_frames = False
    frames_elem: ET.Element | None = None
    root: ET.Element | None = None
    # The frame loop works on locals: the lists of texts and the count of frames held.
    ts: list[str | None] = []
    jp: list[str | None] = []
    rp: list[str | None] = []
    rr: list[str | None] = []
    held = 0
    want_jp = want_rp = want_rr = 0
    depth = 0
    for event, elem in ET.iterparse(fh, events=("start", "end")):
        if event == "start":
            depth += 1
            if depth >= 5 or (depth == 4 and in_frames):
                continue  # frame elements need nothing at their start
            tag = elem.tag
            key = (tag, depth)
            counts[key] = counts.get(key, -1) + 1
            if depth == 3 and m is not None:
                section = tag
                if tag == "MotionFrames":
                    in_frames = True
                    m.has_frames = True
                    m.skip = not m.joint_order_seen
                    frames_elem = elem
                    ts, jp = m.texts["Timestep"], m.texts["JointPosition"]
                    rp, rr = m.texts["RootPosition"], m.texts["RootRotation"]
                    held = len(ts)
                    want_jp = 0 if m.skip else 1
                    want_rp, want_rr = m.per_frame.get("RootPosition", 0), m.per_frame.get(
                        "RootRotation", 0)
                    if bodies is not None:
                        _inject(m, next(bodies), where)
                        held = 0
                elif tag == "JointOrder" and m.joint_order_seen:
                    line = _line_of(path, _nth(tag, 3, counts[key]))
                    raise FormatError(f"{_at_line(path, line)}: expected one <JointOrder> in "
                                      f"motion {m.name!r}, got a second one")
                elif tag == "Sensors":
                    raise _SensorLayout  # the MMM 2.0 layout: read_mmm hands the file over
            elif depth == 2:
                m = None
                if tag == "Motion":
                    m = _Motion(elem.get("name", ""), len(motions))
                    motions.append(m)
            elif depth == 1:
                root = elem
                if tag != "MMM":
                    line = _line_of(path, _nth(tag, 1, 0))
                    raise FormatError(f"{_at_line(path, line)}: expected root element <MMM> "
                                      f"(an MMM motion), got <{tag}>")
            continue

        # event == "end"
        if depth == 5:
            depth = 4
            if in_frames:
                tag = elem.tag
                if tag == "JointPosition":
                    jp.append(elem.text)
                elif tag == "Timestep":
                    ts.append(elem.text)
                elif tag == "RootPosition":
                    rp.append(elem.text)
                elif tag == "RootRotation":
                    rr.append(elem.text)
            continue
        depth -= 1
        if m is None or depth > 3:
            pass
        elif depth == 3:  # a grandchild of <Motion> ended
            if in_frames:
                if elem.tag == "MotionFrame":
                    if m.n_frames == 0:  # frame 0 decides whether root elements follow
                        want_rp, want_rr = min(len(rp), 1), min(len(rr), 1)
                        m.per_frame = {"RootPosition": want_rp, "RootRotation": want_rr}
                    held += 1
                    if (len(ts) != held or len(jp) != held * want_jp
                            or len(rp) != held * want_rp or len(rr) != held * want_rr):
                        _frame_error(where, m, held)
                    m.n_frames += 1
                    if frames_elem is not None:
                        frames_elem.clear()  # keep memory flat: drop the finished frame
                    if held == _BATCH:
                        m.flush(where)
                        held = 0
            else:
                _header_grandchild(path, m, section, elem, counts)
        elif depth == 2:  # a child of <Motion> ended
            _header_child(path, m, elem, counts)
            section = ""
            in_frames = False
        elif depth == 1:  # the <Motion> ended
            rec = _build(path, m)
            if rec is not None:
                built.append(rec)
            m = None
        if depth == 1 and root is not None:
            root.clear()
    return motions, built


class _Irregular(Exception):
    """The fast path met frames it does not take (the stream reads them, or names the problem)."""


#: Files up to this size go through :func:`_regular_frames` (the file and its frame texts are
#: held in memory, about 3x the file); larger ones are streamed with flat memory.
_REGULAR_MAX_BYTES = 64 << 20
_FRAMES_OPEN, _FRAMES_CLOSE = b"<MotionFrames>", b"</MotionFrames>"
_NAME = r"[A-Za-z_][\w.-]*"
_FRAME0 = re.compile(rf"\s*<MotionFrame>((?:\s*<{_NAME}>[^<]*</{_NAME}>)*)\s*</MotionFrame>")
_CHILD = re.compile(rf"<({_NAME})>[^<]*</\1>")
_ENCODING = re.compile(rb"""encoding\s*=\s*["']([^"']*)["']""")


def _regular_frames(fh: Any) -> tuple[bytes, list[_Frames]] | None:
    """The fast path: the file without its frames, and the frames' texts, for files written the
    regular way; None for any other file (the caller streams it).

    Why: the stream spends its time in Python on iterparse's events (12 per frame); read_mmm of
    the 588 files of the full bimanual demo corpus (123 MB) took 4.1-5.5 CPU-s streamed and 3.6
    this way, both with the 1.0 s of number conversion (docs/dask.md).  A file that expat
    parses as well-formed, that has no comment, CDATA section, DOCTYPE, processing instruction
    or entity reference, and whose frames all have one child sequence of plain text elements
    (frame 0's, checked over each ``<MotionFrames>`` by one ``fullmatch``) has, in each frame
    element, exactly the text the regular expressions take.  The
    skeleton (the document with each ``<MotionFrames>`` emptied) goes through the stream as
    any file would, so every header check applies; the frame texts through the same number
    conversion and checks.  Any doubt, any error: the caller streams the whole file, which
    reads what this cannot and names every problem with its line.
    """
    fh.seek(0, 2)
    size = fh.tell()
    fh.seek(0)
    if size > _REGULAR_MAX_BYTES:
        return None
    data = fh.read()
    fh.seek(0)
    body = data[3:] if data.startswith(b"\xef\xbb\xbf") else data
    if b"<!" in body or b"&" in body or body.count(b"<?") > body.startswith(b"<?xml"):
        return None  # comments, CDATA, DOCTYPE, entities, processing instructions
    if body.startswith(b"<?xml"):
        enc = _ENCODING.search(body[:body.find(b"?>")])
        if enc is not None and enc.group(1).lower() not in (b"utf-8", b"utf8", b"us-ascii", b"ascii"):
            return None
    n = body.count(b"<MotionFrames")
    if n != body.count(_FRAMES_OPEN) or n != body.count(_FRAMES_CLOSE):
        return None  # attributes, a space or a self-closing tag
    try:
        expat.ParserCreate().Parse(data, True)  # well-formed (C, no handlers: 0.6 s for 123 MB)
    except expat.ExpatError:
        return None
    pieces: list[bytes] = []
    frames: list[_Frames] = []
    pos = 0
    for _ in range(n):
        i = body.index(_FRAMES_OPEN, pos) + len(_FRAMES_OPEN)
        j = body.index(_FRAMES_CLOSE, i)
        texts = _frame_texts(body[i:j].decode("utf-8"))
        if texts is None:
            return None
        pieces.append(body[pos:i])
        frames.append(texts)
        pos = j
    pieces.append(body[pos:])
    return b"".join(pieces), frames


def _frame_texts(body: str) -> tuple[int, dict[str, list[str | None]]] | None:
    """The frame count of one ``<MotionFrames>`` body and its frame elements' texts by tag (None
    for an empty element, as ElementTree gives); None unless every frame has frame 0's children."""
    out: dict[str, list[str | None]] = {t: [] for t in _FRAME_TAGS}
    if not body.strip():
        return 0, out
    first = _FRAME0.match(body)
    if first is None:
        return None
    tags = _CHILD.findall(first.group(1))
    if len(set(tags)) != len(tags) or first.group(1).count("<") != 2 * len(tags):
        return None  # a child twice, or open and close tags that differ
    kept = [t for t in tags if t in _FRAME_TAGS]

    def frame(capture: bool) -> str:
        kids = "".join(rf"\s*<{t}>({'' if capture and t in kept else '?:'}[^<]*)</{t}>"
                       for t in map(re.escape, tags))
        return rf"\s*<MotionFrame>{kids}\s*</MotionFrame>"

    if re.fullmatch(rf"(?:{frame(False)})*\s*", body) is None:
        return None
    n = body.count("<MotionFrame>")
    if kept:
        rows = re.findall(frame(True), body)
        for k, t in enumerate(kept):
            out[t] = [(r if len(kept) == 1 else r[k]) or None for r in rows]
    return n, out


def _inject(m: _Motion, frames: _Frames, where: str) -> None:
    """The frame texts of one ``<MotionFrames>`` into ``m``, with the stream's per-frame checks
    (failing any: :class:`_Irregular`, and the stream names the frame)."""
    n, texts = frames
    if len(texts["Timestep"]) != n or len(texts["JointPosition"]) != (0 if m.skip else n):
        raise _Irregular
    per = {t: min(len(texts[t]), 1) for t in ("RootPosition", "RootRotation")}
    if m.n_frames and n and per != m.per_frame:
        raise _Irregular
    if n and not m.n_frames:
        m.per_frame = per
    for t in _FRAME_TAGS:
        m.texts[t].extend(texts[t])
    m.n_frames += n
    m.flush(where)


def _frame_error(where: str, m: _Motion, held: int) -> None:
    """Name what the frame that just ended lacked or had twice."""
    i = m.n_frames
    k = held - 1  # texts the previous frames left in each list
    if m.skip and m.texts["JointPosition"]:
        raise FormatError(f"{where}:frame {i}: expected a <JointOrder> before the "
                          f"<MotionFrames> of motion {m.name!r}, got none")
    for tag in _FRAME_TAGS:
        want = 1 if tag in ("Timestep", "JointPosition") else m.per_frame.get(tag, 0)
        have = len(m.texts[tag]) - k * want
        if have != want:
            got = "none" if have == 0 else "one" if have == 1 else str(have)
            expected = "one" if want else "no"
            why = "" if tag in ("Timestep", "JointPosition") else " as in frame 0"
            raise FormatError(f"{where}:frame {i}: expected {expected} <{tag}>{why}, got {got}")
    raise FormatError(f"{where}:frame {i}: expected one of each of {', '.join(_FRAME_TAGS)}, "
                      "got a different set")


def _recordings(path: Path, motions: list[_Motion], built: list[_Built]) -> list[Recording]:
    """Recordings of the built motions, with ids; errors for files with none."""
    if not built:
        joint_less = [mo for mo in motions if mo.has_frames and mo.skip]
        if joint_less:
            mo = joint_less[0]
            line = _line_of(path, _nth_in_motion("MotionFrames", mo.index))
            raise FormatError(f"{_at_line(path, line)}: expected a <JointOrder> before the "
                              f"<MotionFrames> of motion {mo.name!r}, got none")
        line = _line_of(path, _nth("MMM", 1, 0))
        raise FormatError(f"{_at_line(path, line)}: expected a <Motion> with <JointOrder> and "
                          f"<MotionFrames> in <MMM>, got {len(motions)} <Motion> without")

    objects = [mo.name for mo in motions if mo.has_frames and mo.skip]
    several = len(built) > 1
    ids: set[str] = set()
    out: list[Recording] = []
    for mo, names, time, values, meta in built:
        rid = f"{path.stem}__{mo.name}" if several else path.stem
        if rid in ids:
            rid = f"{rid}_{mo.index}"
        ids.add(rid)
        if objects:
            meta["object_motions"] = objects
        out.append(Recording(id=rid, joint_names=names, time=time, values=values,
                             units=Units.RAD, velocities=None, meta=meta))
    return out


def _joint(path: Path, m: _Motion, elem: ET.Element) -> None:
    name = elem.get("name")
    if not name or not is_mmm_joint(name):
        def want(t: str, a: dict[str, str], d: int) -> bool:
            return t == "Joint" and d == 4 and a.get("name") == name

        line = _line_of(path, want)
        raise FormatError(f"{_at_line(path, line)}: expected an MMM joint name (e.g. LSx_joint) "
                          f"in <JointOrder>, got {name!r}")
    m.joints.append(name)


def _header_grandchild(path: Path, m: _Motion, section: str, elem: ET.Element,
                       counts: dict[tuple[str, int], int]) -> None:
    """An element two levels below <Motion>, outside the frames, ended."""
    tag = elem.tag
    if section == "JointOrder":
        if tag == "Joint":
            _joint(path, m, elem)
    elif section == "Model":
        if tag == "File":
            m.model_file = _text(elem) or None
    elif section == "ModelProcessorConfig":
        if tag == "Height":
            m.height = _number(path, elem, counts[(tag, 4)])
        elif tag == "Mass":
            m.mass = _number(path, elem, counts[(tag, 4)])
        elif tag == "Subject" and _text(elem):
            m.subject = _text(elem)
    elif section in ("Comments", "Comment") and tag == "Text" and _text(elem):
        m.comments.append(_text(elem))


def _header_child(path: Path, m: _Motion, elem: ET.Element,
                  counts: dict[tuple[str, int], int]) -> None:
    """A direct child of <Motion> ended."""
    tag = elem.tag
    if tag == "JointOrder":
        m.joint_order_seen = True
        if not m.joints or len(set(m.joints)) != len(m.joints):
            line = _line_of(path, _nth(tag, 3, counts[(tag, 3)]))
            if not m.joints:
                raise FormatError(f"{_at_line(path, line)}: expected at least one <Joint> in "
                                  f"<JointOrder> of motion {m.name!r}, got none")
            dup = next(n for n in m.joints if m.joints.count(n) > 1)
            raise FormatError(f"{_at_line(path, line)}: expected unique joint names in "
                              f"<JointOrder>, got {dup!r} twice")
    elif tag in ("Task", "Object", "Subject", "Comment"):
        text = _text(elem)
        if text:
            if tag == "Task":
                m.task = text
            elif tag == "Object":
                m.obj = text
            elif tag == "Subject":
                m.subject = text
            else:
                m.comments.append(text)
    elif tag == "Repetition":
        text = _text(elem)
        try:
            m.repetition = int(text)
        except ValueError:
            line = _line_of(path, _nth(tag, 3, counts[(tag, 3)]))
            raise FormatError(f"{_at_line(path, line)}: expected an integer in <Repetition>, "
                              f"got {text!r}") from None


def _text(elem: ET.Element) -> str:
    return (elem.text or "").strip()


def _number(path: Path, elem: ET.Element, nth: int) -> float:
    text = _text(elem)
    try:
        value = float(text) if "_" not in text else math.nan
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        line = _line_of(path, _nth(elem.tag, 4, nth))
        raise FormatError(
            f"{_at_line(path, line)}: expected a finite number in <{elem.tag}>, got {text!r}"
        )
    return value


def _build(path: Path, m: _Motion) -> _Built | None:
    """Numbers and metadata of a finished motion, validated; None for object motions."""
    if not m.has_frames or m.skip:
        return None
    where = str(path)
    m.flush(where)
    names = tuple(m.joints)
    ts, jp = m.numbers("Timestep"), m.numbers("JointPosition")
    time = ts[:, 0] if ts is not None else np.empty(0)
    values = jp if jp is not None else np.empty((0, len(names)))
    meta: dict[str, Any] = {
        "source_file": where,
        "source_format": "mmm",
        "motion_name": m.name,
        "subject": m.subject or m.name,
        "model_file": m.model_file,
    }
    rec = Recording(id=path.stem, joint_names=names, time=time, values=values, units=Units.RAD,
                    meta=meta)
    check_recording(rec, where=where, relative_time=True)
    for tag, key in (("RootPosition", "root_position_mm"), ("RootRotation", "root_rotation_rad")):
        arr = m.numbers(tag)
        if arr is not None:
            _finite(arr, tag, where)
            axes = [f"{tag}.{c}" for c in "xyz"]
            if tag == "RootPosition":
                check_plausible(arr, axes, Units.M, where=where, file_unit="mm")
            else:
                check_plausible(arr, axes, Units.RAD, where=where)
            meta[key] = arr  # (n_frames, 3); the store keeps it as an HDF5 dataset
    m.arrays = {}
    meta["rate_hz"] = round(nominal_rate(time, where=where), 6) if time.size > 1 else None
    extras = {"height_m": m.height, "mass_kg": m.mass, "task": m.task, "object": m.obj,
              "repetition": m.repetition, "comment": "\n".join(m.comments) or None}
    meta.update({k: v for k, v in extras.items() if v is not None})
    return m, names, time, values, meta


# --------------------------------------------------------------------------------------------
# Reference model


_DEGREE_UNITS = {"degree", "degrees", "deg"}
_RADIAN_UNITS = {"radian", "radians", "rad"}


def read_mmm_model_limits(path: Path) -> dict[str, tuple[float, float]]:
    """Joint limits of every revolute joint of an MMM reference model.

    Parameters
    ----------
    path : Path
        An MMM model XML (root ``<Robot>``, ``<RobotNode name=..><Joint type='revolute'>
        <limits lo=.. hi=.. units='radian'/>``), such as the KIT ``mmm.xml``.

    Returns
    -------
    dict of str to (float, float)
        Joint name to (lo, hi) in rad, in file order; converted from degrees where
        ``units='degree'``; (-inf, inf) for a revolute joint without ``<limits>``.

    Raises
    ------
    FormatError
        Malformed XML, a root other than ``<Robot>``, non-numeric limits, unknown units, or
        lo > hi.
    """
    path = Path(path)
    try:
        tree = ET.parse(path)
    except ET.ParseError as err:
        raise _parse_error(path, err) from None
    except OSError as err:
        raise FormatError(f"{path}: expected a readable file, got {err.strerror}") from None
    root = tree.getroot()
    if root.tag != "Robot":
        raise FormatError(f"{_at_line(path, _line_of(path, lambda t, a, d: d == 1))}: "
                          f"expected root element <Robot> (an MMM model), got <{root.tag}>")
    limits: dict[str, tuple[float, float]] = {}
    for node in root.iter("RobotNode"):
        joint = node.find("Joint")
        if joint is None or joint.get("type") != "revolute":
            continue
        name = node.get("name", "")

        def fail(what: str, name: str = name) -> FormatError:
            line = _line_of(path, lambda t, a, d: t == "RobotNode" and a.get("name") == name)
            return FormatError(f"{_at_line(path, line)}: {what} (joint {name!r})")

        lim = joint.find("limits")
        if lim is None:
            limits[name] = (-math.inf, math.inf)
            continue
        units = (lim.get("units") or "radian").lower()
        if units not in _DEGREE_UNITS | _RADIAN_UNITS:
            raise fail(f"expected limits in radian or degree, got units={units!r}")
        try:
            lo, hi = float(lim.get("lo", "")), float(lim.get("hi", ""))
        except ValueError:
            raise fail(f"expected numeric limits lo, hi, got {lim.get('lo')!r}, "
                       f"{lim.get('hi')!r}") from None
        if units in _DEGREE_UNITS:
            lo, hi = math.radians(lo), math.radians(hi)
        if not lo <= hi:
            raise fail(f"expected lo <= hi, got lo={lo:g}, hi={hi:g}")
        limits[name] = (lo, hi)
    return limits


# --------------------------------------------------------------------------------------------
# Writer

_FRAMES_PER_CHUNK = 4096


def _root_array(meta: Mapping[str, Any], key: str, n: int, path: Path) -> np.ndarray:
    raw = meta.get(key)
    if raw is None:
        return np.zeros((n, 3))
    arr = np.asarray(raw, dtype=np.float64)
    if arr.shape != (n, 3):
        raise FormatError(f"{path}: expected meta[{key!r}] of shape ({n}, 3), got {arr.shape}")
    if not np.isfinite(arr).all():
        i = int(np.argmax(~np.isfinite(arr).all(axis=1)))
        raise FormatError(f"{path}:frame {i}: expected finite meta[{key!r}], got {arr[i]}")
    return arr


_UMASK: list[int] = []





def _xml_text(value: Any) -> str:
    return escape(str(value))


def write_mmm(path: Path, rec: Recording, *, task: str | None = None, obj: str | None = None,
              repetition: int | None = None) -> None:
    """Write one recording as a legacy MMM motion file, atomically.

    Parameters
    ----------
    path : Path
        Destination; written to a temporary file in the same folder, then renamed.
    rec : Recording
        Joint angles in rad, ``values`` of shape (n_frames, n_joints) with MMM joint names.
        ``meta["subject"]`` (else ``rec.id``) names the ``<Motion>``;
        ``meta["root_position_mm"]`` and ``meta["root_rotation_rad"]``, shape (n_frames, 3),
        give the root trajectory (zeros when absent); ``meta["model_file"]``,
        ``meta["height_m"]`` and ``meta["mass_kg"]`` are written when present.
    task, obj, repetition : optional
        Written as ``<Task>``, ``<Object>``, ``<Repetition>`` children of ``<Motion>``;
        when None, ``meta["task"]``, ``meta["object"]``, ``meta["repetition"]`` are used if
        present.

    Raises
    ------
    FormatError
        If the recording is not in rad, fails :func:`check_recording` or
        :func:`check_radians`, names a joint that is not an MMM joint, or has root
        trajectories of the wrong shape; nothing is written then.

    Notes
    -----
    Angles and root values are written with 6 significant digits, like the KIT files; time
    stamps in full (the shortest text that reads back to the same float), so that close
    stamps never print alike.
    """
    path = Path(path)
    values = np.asarray(rec.angles, dtype=np.float64)  # rad, not counts: said before the values
    check_recording(rec)
    n, n_joints = values.shape
    bad = [j for j in rec.joint_names if not is_mmm_joint(j)]
    if bad:
        raise FormatError(f"{path}: expected MMM joint names (e.g. LSx_joint), got {bad[0]!r}")
    check_radians(values, rec.joint_names, where=str(rec.meta.get("source_file", rec.id)))
    meta = rec.meta
    time = np.asarray(rec.time, dtype=np.float64)
    rp = _root_array(meta, "root_position_mm", n, path)
    rr = _root_array(meta, "root_rotation_rad", n, path)
    task = task if task is not None else meta.get("task")
    obj = obj if obj is not None else meta.get("object")
    repetition = repetition if repetition is not None else meta.get("repetition")
    subject = str(meta.get("subject") or rec.id)

    head = ["<?xml version='1.0'?>\n<MMM>\n", f"\t<Motion name={quoteattr(subject)}>\n"]
    for tag, value in (("Task", task), ("Object", obj)):
        if value is not None and str(value) != "":
            head.append(f"\t\t<{tag}>{_xml_text(value)}</{tag}>\n")
    if repetition is not None:
        head.append(f"\t\t<Repetition>{int(repetition)}</Repetition>\n")
    head.append(f"\t\t<Model>\n\t\t\t<File>{_xml_text(meta.get('model_file') or 'mmm.xml')}"
                "</File>\n\t\t</Model>\n")
    height, mass = meta.get("height_m"), meta.get("mass_kg")
    if height is not None or mass is not None:
        head.append("\t\t<ModelProcessorConfig type='Winter'>\n")
        if height is not None:
            head.append(f"\t\t\t<Height>{float(height):.6g}</Height>\n")
        if mass is not None:
            head.append(f"\t\t\t<Mass>{float(mass):.6g}</Mass>\n")
        head.append("\t\t</ModelProcessorConfig>\n")
    head.append("\t\t<JointOrder>\n")
    head.extend(f"\t\t\t<Joint name={quoteattr(j)}/>\n" for j in rec.joint_names)
    head.append("\t\t</JointOrder>\n\t\t<MotionFrames>\n")

    # One %-format per frame: all numbers of a frame in one C-level call.
    frame_fmt = (
        "\t\t\t<MotionFrame>\n"
        "\t\t\t\t<Timestep>%r</Timestep>\n"
        "\t\t\t\t<RootPosition>%.6g %.6g %.6g</RootPosition>\n"
        "\t\t\t\t<RootRotation>%.6g %.6g %.6g</RootRotation>\n"
        "\t\t\t\t<JointPosition>" + " ".join(["%.6g"] * n_joints) + "</JointPosition>\n"
        "\t\t\t</MotionFrame>\n"
    )
    table = np.column_stack([time, rp, rr, values])

    def chunks() -> Iterable[str]:
        yield "".join(head)
        for start in range(0, n, _FRAMES_PER_CHUNK):
            rows = table[start:start + _FRAMES_PER_CHUNK].tolist()
            yield "".join([frame_fmt % tuple(row) for row in rows])
        yield "\t\t</MotionFrames>\n\t</Motion>\n</MMM>\n"

    atomic_write(path, chunks())





register(ReaderSpec(format="mmm", suffixes=(".xml",), sniff=sniff_mmm, read=read_mmm,
                    description="MMM motion XML (legacy JointOrder/MotionFrames or 2.0 "
                                "Sensor layout), joint angles in rad", resembles=resembles_mmm))
