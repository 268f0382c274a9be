"""The reader registry and the `read_any` front door.

One registry keyed by format name, one front door :func:`read_any` that sniffs the
format from the file's content (first bytes), falling back on its suffix.  A reader
module registers itself with :func:`register` when imported; :mod:`synpipe.io.formats`
imports all built-in readers.

Also the sniffing helpers every reader shares: :func:`xml_root` (the root element of an XML
document, after any prolog) and :func:`why_unrecognised` (why no reader claims a file, in a
short phrase that ``synpipe inspect`` and ingest both print).
"""

from __future__ import annotations

import dataclasses
import os
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from synpipe.errors import ConfigError, FormatError
from synpipe.recording import Recording

SNIFF_BYTES = 4096


@dataclasses.dataclass(frozen=True)
class ReaderSpec:
    """A registered reader of recordings.

    Attributes
    ----------
    format : str
        Registry key, also stored as ``meta["source_format"]``.
    suffixes : tuple of str
        File name endings this format usually has (lower case, with dot).
    sniff : callable (head: bytes, path: Path) -> bool
        True when the first bytes of a file belong to this format.
    read : callable (path: Path, **options) -> list of Recording
        Reads every recording the file holds, validated; raises FormatError.
    options : tuple of str
        Keyword options ``read`` accepts (e.g. ``topic`` for bags); :func:`read_any`
        passes only these and rejects others.
    description : str
        One line for ``synpipe inspect`` and the README.
    resembles : callable (head: bytes, path: Path) -> bool, optional
        True when a file that ``sniff`` refused looks like this format with damage (a
        byte-flipped header, a misspelt root element): :func:`why_unrecognised` says so.
    """

    format: str
    suffixes: tuple[str, ...]
    sniff: Callable[[bytes, Path], bool]
    read: Callable[..., list[Recording]]
    options: tuple[str, ...] = ()
    description: str = ""
    resembles: Callable[[bytes, Path], bool] | None = None


@dataclasses.dataclass(frozen=True)
class AuxSpec:
    """A file that is not a recording but is used by readers or stages.

    Calibration files, annotation files, reference models and the storage files
    of a ROS 2 bag folder are sniffed too, so that ingest can say they were used
    (not ignored) and ``synpipe inspect`` can describe them.

    Attributes
    ----------
    format : str
        Registry key, e.g. ``"two_point_cal"``.
    kind : str
        ``"calibration"``, ``"annotation"``, ``"mapping"``, ``"model"``, ``"bag_part"`` or
        ``"documentation"`` (READMEs, licences, a ROS ``package.xml``: not data).
    sniff : callable (head: bytes, path: Path) -> bool
    describe : callable (path: Path) -> str
        One line saying what the file holds; raises FormatError if malformed.
    """

    format: str
    kind: str
    sniff: Callable[[bytes, Path], bool]
    describe: Callable[[Path], str]


READERS: dict[str, ReaderSpec] = {}
AUXILIARY: dict[str, AuxSpec] = {}


def register(spec: ReaderSpec) -> ReaderSpec:
    READERS[spec.format] = spec
    return spec


def register_aux(spec: AuxSpec) -> AuxSpec:
    AUXILIARY[spec.format] = spec
    return spec


def _head(path: Path) -> bytes:
    with open(path, "rb") as fh:
        return fh.read(SNIFF_BYTES)


def recording_suffixes() -> set[str]:
    """File name suffixes of the registered recording formats (lower case, with dot)."""
    _load_builtin()
    return {s for spec in READERS.values() for s in spec.suffixes}


def sniff_aux(path: Path) -> AuxSpec | None:
    """The auxiliary-file spec that claims ``path``, or None."""
    _load_builtin()
    head = _head(Path(path))
    for spec in AUXILIARY.values():
        if spec.sniff(head, Path(path)):
            return spec
    return None


def _load_builtin() -> None:
    import synpipe.io.formats  # noqa: F401  (registers the built-in readers)


def sniff_format(path: Path) -> str | None:
    """Name of the format of ``path``, or None if no reader claims it."""
    _load_builtin()
    path = Path(path)
    head = _head(path)
    for spec in READERS.values():
        if spec.sniff(head, path):
            return spec.format
    return None


def read_any(path: Path | str, fmt: str | None = None,
             options: Mapping[str, Any] | None = None) -> list[Recording]:
    """Read every recording in ``path``, sniffing its format unless ``fmt`` is given.

    ``options`` go to the reader (e.g. ``{"topic": "/glove/raw"}``); an option the
    reader does not declare is an error.

    Raises
    ------
    FormatError
        If no reader claims the file, or the file is malformed.
    """
    _load_builtin()
    path = Path(path)
    if path.is_dir() and (path / "metadata.yaml").is_file():  # a ROS 2 bag folder
        path = path / "metadata.yaml"
    if not path.is_file():
        raise FormatError(f"{path}: expected a readable file, got nothing there")
    fmt = fmt or sniff_format(path)
    if fmt is None:
        known = ", ".join(sorted(READERS))
        raise FormatError(f"{path}: expected a recording in a format synpipe reads ({known}), "
                          f"got {why_unrecognised(path)}")
    if fmt not in READERS:
        raise FormatError(f"{path}: expected a known format name, got {fmt!r}")
    spec = READERS[fmt]
    unknown = sorted(set(options or {}) - set(spec.options))
    if unknown:
        allowed = ", ".join(spec.options) or "none"
        raise ConfigError(f"{path}: reader {fmt!r} takes the options {allowed}, got {unknown[0]!r}")
    return spec.read(path, **(options or {}))


# --------------------------------------------------------------------------------------------
# The root element of an XML document, after any prolog

_BOM = b"\xef\xbb\xbf"
_XML_WS = frozenset(b" \t\r\n")
_ROOT_TAG = re.compile(rb"<([A-Za-z_:\x80-\xff][-\w.:\x80-\xff]*)")
# an internal subset ([...]) may hold '>' (entity values, comments) but, here, no ']'
_DOCTYPE = re.compile(rb"<!DOCTYPE(?:[^\[>]|\[[^\]]*\])*>")
_OPENERS = (b"<!--", b"<?", b"<!DOCTYPE")
_STREAM_CHUNK = 1 << 16
_DOCTYPE_MAX = 1 << 20  # a DOCTYPE longer than this is not a recording's
_ROOT_CACHE: dict[tuple[str, int, int, int], str | None] = {}


def _scan_prolog(buf: bytes, pos: int, eof: bool) -> tuple[str | None, int, bool]:
    """Skip white space, comments, processing instructions and a DOCTYPE from ``pos``.

    Returns (root element name or None, where the scan stopped, whether it needs more bytes
    to decide).  Only simple byte searches: nothing is parsed beyond the root's name.
    """
    n = len(buf)
    while True:
        while pos < n and buf[pos] in _XML_WS:
            pos += 1
        if pos >= n:
            return None, pos, not eof
        if buf.startswith(b"<!--", pos):
            end = buf.find(b"-->", pos + 4)
            if end < 0:
                return None, pos, not eof
            pos = end + 3
        elif buf.startswith(b"<?", pos):
            end = buf.find(b"?>", pos + 2)
            if end < 0:
                return None, pos, not eof
            pos = end + 2
        elif buf.startswith(b"<!DOCTYPE", pos):
            m = _DOCTYPE.match(buf, pos)
            if m is None:
                return None, pos, not eof
            pos = m.end()
        else:
            m = _ROOT_TAG.match(buf, pos)
            if m is not None and (m.end() < n or eof):
                return m.group(1).decode("utf-8", "replace"), pos, False
            rest = buf[pos:]
            partial = m is not None or (len(rest) < 9 and any(o.startswith(rest)
                                                               for o in _OPENERS))
            return None, pos, partial and not eof


def _keep(buf: bytes) -> bytes:
    """What of an unfinished prolog item must be kept to resume the scan (memory bounded)."""
    if buf.startswith(b"<!--") and len(buf) > 64:
        return b"<!--" + buf[-2:]  # "--" may end the chunk, ">" begin the next
    if buf.startswith(b"<?") and len(buf) > 64:
        return b"<?" + buf[-1:]
    return buf


def near_name(found: str | None, name: str) -> bool:
    """True when the XML root element ``found`` is ``name`` damaged: it starts with ``name``
    (any case), or has its length and differs in one letter (for the readers' ``resembles``)."""
    if found is None:
        return False
    low = found.lower()
    return low.startswith(name) or (len(low) == len(name) and sum(
        a != b for a, b in zip(low, name, strict=True)) <= 1)


def xml_root(head: bytes, path: Path | None = None) -> str | None:
    """The (qualified) name of the root element of an XML document, or None.

    Skips a UTF-8 byte-order mark and any amount of white space, XML declaration, comments,
    processing instructions and DOCTYPE.  Cheap: byte searches, no parse.  When ``head`` ends
    inside the prolog (a comment longer than :data:`SNIFF_BYTES`), the rest of the file at
    ``path`` is streamed in chunks until the root element shows; the answer is cached per
    (path, size, modification time).

    Parameters
    ----------
    head : bytes
        The first bytes of the file.
    path : Path, optional
        The file, to read on from ``len(head)`` when the head does not decide.

    Returns
    -------
    str or None
        ``"MMM"``, ``"mvnx"``, ``"x:mvnx"``...; None when the document does not open like XML
        or its root element cannot be found.
    """
    buf = head[len(_BOM):] if head.startswith(_BOM) else head
    name, pos, more = _scan_prolog(buf, 0, eof=False)
    if not more or path is None:
        return name
    try:
        st = os.stat(path)
    except OSError:
        return None
    key = (str(path), st.st_size, st.st_mtime_ns, len(head))
    if key in _ROOT_CACHE:
        return _ROOT_CACHE[key]
    name = None
    try:
        with open(path, "rb") as fh:
            fh.seek(len(head))
            while True:
                chunk = fh.read(_STREAM_CHUNK)
                buf = _keep(buf[pos:]) + chunk
                name, pos, more = _scan_prolog(buf, 0, eof=not chunk)
                if not more or len(buf) > _DOCTYPE_MAX:
                    break
    except OSError:
        name = None
    if len(_ROOT_CACHE) > 256:
        _ROOT_CACHE.clear()
    _ROOT_CACHE[key] = name
    return name


# --------------------------------------------------------------------------------------------
# Why a file is not recognised

_UTF_BOMS = ((b"\xff\xfe\x00\x00", "UTF-32 LE", "utf-32-le"),
             (b"\x00\x00\xfe\xff", "UTF-32 BE", "utf-32-be"),
             (b"\xff\xfe", "UTF-16 LE", "utf-16-le"), (b"\xfe\xff", "UTF-16 BE", "utf-16-be"))
_BINARY_KINDS = (
    (b"\x1f\x8b", "a gzip archive (decompress it first)"),
    (b"PK\x03\x04", "a ZIP archive (unpack it first)"),
    (b"\xfd7zXZ\x00", "an xz archive (decompress it first)"),
    (b"BZh", "a bzip2 archive (decompress it first)"),
    (b"7z\xbc\xaf\x27\x1c", "a 7-Zip archive (unpack it first)"),
    (b"\x89PNG\r\n\x1a\n", "a PNG image"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"%PDF-", "a PDF document"),
    (b"\x89HDF\r\n\x1a\n", "an HDF5 file"),
    (b"MATLAB 7.3 MAT-file", "a MATLAB 7.3 (HDF5) MAT-file, which synpipe does not read (save "
                             "it with -v7)"),
    (b"SQLite format 3\x00", "an SQLite database that is not a ROS 2 bag"),
    (b"\x93NUMPY", "a NumPy .npy array"),
)
_MAT_V5 = b"MATLAB 5.0 MAT-file"
# bytes that no text holds (NUL and the C0 controls but tab, LF, VT, FF, CR, and ESC; DEL)
_CONTROL = frozenset([*range(0, 9), *range(14, 27), *range(28, 32), 127])


def _utf16_or_32(head: bytes) -> tuple[str, str, str] | None:
    """(name, codec, evidence) of UTF-16/32 text, by its byte-order mark or NUL pattern."""
    for bom, name, codec in _UTF_BOMS:
        if head.startswith(bom):
            return name, codec, f"byte-order mark {bom.hex(' ').upper()} at byte 0"
    even, odd = head[0::2], head[1::2]
    if len(head) < 8:
        return None
    z_even, z_odd = even.count(0) / len(even), odd.count(0) / len(odd)
    if z_odd > 0.7 and z_even < 0.1:  # ASCII letters with a NUL after each: little-endian
        return "UTF-16 LE", "utf-16-le", "a NUL byte after each letter from byte 1"
    if z_even > 0.7 and z_odd < 0.1:
        return "UTF-16 BE", "utf-16-be", "a NUL byte before each letter from byte 0"
    return None


def _claimed_by(head: bytes, path: Path) -> str | None:
    """The reader that would claim a file whose first bytes were ``head``."""
    for spec in READERS.values():
        try:
            if spec.sniff(head, path):
                return spec.format
        except Exception:  # noqa: BLE001 - a sniffer shown bytes of another file: not it
            continue
    return None


def _first_line(head: bytes) -> str:
    text = head.removeprefix(_BOM).decode("utf-8", "replace")
    for line in re.split(r"\r\n|\r|\n", text):
        if line.strip():
            return line.strip()
    return ""


def _clip(s: str, n: int = 60) -> str:
    return repr(s if len(s) <= n else s[:n] + "...")


def _suggested(path: Path) -> str:
    """``; the name suggests <format>`` from the file name's ending, or ''."""
    name = path.name.lower()
    endings = sorted({s for spec in READERS.values() for s in spec.suffixes}, key=len,
                     reverse=True)
    ending = next((s for s in endings if name.endswith(s) and len(name) > len(s)), None)
    if ending is None:
        return ""
    fmts = sorted(spec.format for spec in READERS.values() if ending in spec.suffixes)
    if len(fmts) == 1:
        return f"; the name suggests {fmts[0]}"
    shown = ", ".join(fmts[:4]) + (", ..." if len(fmts) > 4 else "")
    return f"; the name suggests a {ending} recording ({shown})"


def _mat_reason(path: Path) -> str:
    from synpipe.io._matfile import mat_damage
    from synpipe.io.calibration_files import mat_variables

    damage = mat_damage(path)
    if damage is not None:
        return damage
    names = mat_variables(path)
    if names is None:
        return "a corrupt MATLAB file (its variables cannot be listed)"
    listed = ", ".join(sorted(names)) or "none"
    return f"a MATLAB file whose variables ({_clip(listed, 80)[1:-1]}) no reader knows"


def why_unrecognised(path: Path | str) -> str:
    """Why no reader claims ``path``: the likely reason, as a short phrase.

    :func:`read_any` ends its error with it (``...got <reason>``) and ingest lists it for
    the files it leaves out, so both say the same thing.  The checks, in order: an empty
    file; UTF-16 or UTF-32 text (byte-order mark or NUL pattern; with the format it would be
    read as in UTF-8); a MATLAB file that is truncated or corrupt (naming the variable and
    byte) or holds no variable a reader knows; a known format with damage (a reader's
    ``resembles``: a byte-flipped first line, a misspelt root element); a known binary kind
    (gzip, ZIP, HDF5, ...); other binary data (the first byte no text holds, and the format
    the file name suggests); text that is not UTF-8 (the first bad byte and its line); XML
    with a root element no reader knows; else an unknown header (its first line, clipped).

    Parameters
    ----------
    path : path
        A file that no reader's ``sniff`` claims.

    Returns
    -------
    str
        E.g. ``"an empty file"``; ``"UTF-16 LE text, not UTF-8 (byte-order mark FF FE at byte
        0; as UTF-8 it would be read as mmm)"``; ``"binary data (byte 0x00 at offset 12); the
        name suggests mvnx"``; ``"text that is not UTF-8: byte 0xe9 on line 3 (latin-1?)"``;
        ``"a truncated MATLAB file: variable 2 ('angles') at byte 17864 needs 70456 bytes, the
        file ends at byte 44000"``; ``"what looks like a damaged ltaquet_txt file, first line
        '...'"``; ``"an unknown header, first line 'date,temperature'"``.
    """
    _load_builtin()
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(SNIFF_BYTES)
    except OSError as exc:
        return f"a file that cannot be read ({exc.strerror})"
    if not head:
        return "an empty file"
    if not head.strip():
        return "a file holding only white space"
    wide = _utf16_or_32(head)
    if wide is not None:
        name, codec, evidence = wide
        unit = 4 if "32" in name else 2
        text = head[: len(head) // unit * unit].decode(codec, "replace").removeprefix("\ufeff")
        fmt = _claimed_by(text.encode("utf-8"), path)
        return (f"{name} text, not UTF-8 ({evidence}"
                + (f"; as UTF-8 it would be read as {fmt})" if fmt else ")"))
    if head.startswith(_MAT_V5):
        return _mat_reason(path)
    for spec in READERS.values():
        if spec.resembles is not None and spec.resembles(head, path):
            root = xml_root(head, path)
            seen = f"root element <{root}>" if root else f"first line {_clip(_first_line(head))}"
            return f"what looks like a damaged {spec.format} file, {seen}"
    for magic, kind in _BINARY_KINDS:
        if head.startswith(magic):
            return kind
    control = [i for i, b in enumerate(head) if b in _CONTROL]
    if control and (0 in head or len(control) > len(head) // 100):
        i = control[0]
        return f"binary data (byte 0x{head[i]:02x} at offset {i}){_suggested(path)}"
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:  # not merely a character cut by the sniff window
            line = head[: exc.start].count(b"\n") + 1
            fmt = _claimed_by(head.decode("latin-1").encode("utf-8"), path)
            return (f"text that is not UTF-8: byte 0x{head[exc.start]:02x} on line {line} "
                    "(latin-1?)" + (f"; as UTF-8 it would be read as {fmt}" if fmt else ""))
    root = xml_root(head, path)
    if root is not None:
        return f"XML whose root element <{root}> no reader knows"
    return f"an unknown header, first line {_clip(_first_line(head))}"
