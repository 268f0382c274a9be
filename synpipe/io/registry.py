"""The reader registry and the `read_any` front door.

One registry keyed by format name, one front door :func:`read_any` that sniffs the
format from the file's content (first bytes), falling back on its suffix.  A reader
module registers itself with :func:`register` when imported; :mod:`synpipe.io.formats`
imports all built-in readers.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

from synpipe.errors import FormatError
from synpipe.recording import Recording

SNIFF_BYTES = 4096


@dataclasses.dataclass(frozen=True)
class ReaderSpec:
    """A registered reader.

    Attributes
    ----------
    format : str
        Registry key, also stored as ``meta["source_format"]``.
    suffixes : tuple of str
        File name endings this format usually has (lower case, with dot).
    sniff : callable (head: bytes, path: Path) -> bool
        True when the first bytes of a file belong to this format.
    read : callable (path: Path) -> list of Recording
        Reads every recording the file holds, validated; raises FormatError.
    """

    format: str
    suffixes: tuple[str, ...]
    sniff: Callable[[bytes, Path], bool]
    read: Callable[[Path], list[Recording]]


READERS: dict[str, ReaderSpec] = {}


def register(spec: ReaderSpec) -> ReaderSpec:
    READERS[spec.format] = spec
    return spec


def _load_builtin() -> None:
    import synpipe.io.formats  # noqa: F401  (registers the built-in readers)


def sniff_format(path: Path) -> str | None:
    """Name of the format of ``path``, or None if no reader claims it."""
    _load_builtin()
    path = Path(path)
    with open(path, "rb") as fh:
        head = fh.read(SNIFF_BYTES)
    for spec in READERS.values():
        if spec.sniff(head, path):
            return spec.format
    return None


def read_any(path: Path | str, fmt: str | None = None) -> list[Recording]:
    """Read every recording in ``path``, sniffing its format unless ``fmt`` is given.

    Raises
    ------
    FormatError
        If no reader claims the file, or the file is malformed.
    """
    _load_builtin()
    path = Path(path)
    if not path.is_file():
        raise FormatError(f"{path}: expected a readable file, got nothing there")
    fmt = fmt or sniff_format(path)
    if fmt is None:
        known = ", ".join(sorted(READERS))
        raise FormatError(f"{path}: expected a recording in one of the formats {known}, "
                          "got a file no reader recognises")
    if fmt not in READERS:
        raise FormatError(f"{path}: expected a known format name, got {fmt!r}")
    return READERS[fmt].read(path)
