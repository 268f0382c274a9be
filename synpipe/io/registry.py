"""The reader registry and the `read_any` front door.

One registry keyed by format name, one front door :func:`read_any` that sniffs the
format from the file's content (first bytes), falling back on its suffix.  A reader
module registers itself with :func:`register` when imported; :mod:`synpipe.io.formats`
imports all built-in readers.
"""

from __future__ import annotations

import dataclasses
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
    """

    format: str
    suffixes: tuple[str, ...]
    sniff: Callable[[bytes, Path], bool]
    read: Callable[..., list[Recording]]
    options: tuple[str, ...] = ()
    description: str = ""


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
        ``"calibration"``, ``"annotation"``, ``"model"`` or ``"bag_part"``.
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
        raise FormatError(f"{path}: expected a recording in one of the formats {known}, "
                          "got a file no reader recognises")
    if fmt not in READERS:
        raise FormatError(f"{path}: expected a known format name, got {fmt!r}")
    spec = READERS[fmt]
    unknown = sorted(set(options or {}) - set(spec.options))
    if unknown:
        allowed = ", ".join(spec.options) or "none"
        raise ConfigError(f"{path}: reader {fmt!r} takes the options {allowed}, got {unknown[0]!r}")
    return spec.read(path, **(options or {}))
