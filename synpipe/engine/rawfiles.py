"""What a dataset's raw folder holds: the files to read, and everything else, each with its reason.

Nothing in a raw folder is passed over in silence.  Besides the files ingest reads, a listing
names the files a ``.synpipeignore`` leaves out on purpose (gitignore syntax, through
``pathspec``: a ``.synpipeignore`` in the raw folder applies below it), symbolic links that
point nowhere, and folders that are not recordings (a folder named like a recording file, an
empty folder).  A ROS 2 bag is a folder: its files are listed like any other, and ingest
reads them through the bag's ``metadata.yaml``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from fnmatch import fnmatch
from pathlib import Path

import pathspec

from synpipe.errors import ConfigError

IGNORE_FILE = ".synpipeignore"


@dataclasses.dataclass(frozen=True)
class RawListing:
    """The contents of one raw folder.

    Attributes
    ----------
    root : Path
    files : list of Path
        The files ingest reads (absolute, sorted): not hidden, not ignored.
    ignored : list of str
        Paths relative to ``root`` that ``.synpipeignore`` leaves out.
    problems : list of (str, str, str)
        ``(relative path, kind, message)`` for what cannot be a recording: kind
        ``broken_link`` or ``stray_folder``.
    ignore_file : Path or None
        The ``.synpipeignore`` in force (its content is part of ingest's cache key).
    """

    root: Path
    files: list[Path]
    ignored: list[str]
    problems: list[tuple[str, str, str]]
    ignore_file: Path | None


def _hidden(rel: Path) -> bool:
    return any(part.startswith(".") for part in rel.parts)


def _walk(root: Path) -> list[Path]:
    """Every path under ``root``, following links to folders (a linked bag folder is read like a
    real one) but never into a folder twice (a link to a parent would loop)."""
    out: list[Path] = []
    seen: set[tuple[int, int]] = set()

    def visit(folder: Path) -> None:
        try:
            st = folder.stat()
        except OSError:
            return
        if (st.st_dev, st.st_ino) in seen:
            return
        seen.add((st.st_dev, st.st_ino))
        try:
            entries = sorted(folder.iterdir())
        except OSError:
            return
        for p in entries:
            out.append(p)
            if p.is_dir():
                visit(p)

    visit(root)
    return sorted(out)


def _ignore_spec(root: Path) -> tuple[pathspec.GitIgnoreSpec | None, Path | None]:
    path = root / IGNORE_FILE
    if not path.is_file():
        return None, None
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: expected UTF-8 text (glob lines like .gitignore), got byte "
                          f"0x{exc.object[exc.start]:02x} at offset {exc.start}") from None
    except OSError as exc:
        raise ConfigError(f"{path}: expected a readable file, got {exc.strerror}") from None
    try:
        return pathspec.GitIgnoreSpec.from_lines(lines), path
    except (ValueError, TypeError) as exc:  # a malformed pattern
        raise ConfigError(f"{path}: expected gitignore-style patterns, got {exc}") from None


def list_raw(root: Path, *, include: Sequence[str] | None = None,
             suffixes: Sequence[str] = ()) -> RawListing:
    """Everything under ``root`` (recursively), sorted into files to read and the rest.

    Parameters
    ----------
    include : sequence of str, optional
        Glob patterns (relative paths, ``fnmatch``): only matching files are read; the others
        are not part of this dataset and are not listed (another dataset of the same folder
        reads them).
    suffixes : sequence of str
        File name endings of the recording formats: a folder whose name ends in one of them is
        reported as a stray folder (a recording that is not a file).

    Raises
    ------
    ConfigError
        If ``root`` is not a folder, or its ``.synpipeignore`` cannot be read.
    """
    root = Path(root)
    if not root.is_dir():
        raise ConfigError(f"raw folder {root}: expected a folder of recordings, got "
                          f"{'a file' if root.exists() else 'nothing there'}")
    spec, ignore_file = _ignore_spec(root)
    files: list[Path] = []
    ignored: list[str] = []
    problems: list[tuple[str, str, str]] = []
    for p in _walk(root):
        rel = p.relative_to(root)
        if _hidden(rel):
            continue
        rel_s = rel.as_posix()
        if include is not None and not any(fnmatch(rel_s, g) for g in include):
            continue
        is_dir = p.is_dir()
        if spec is not None and spec.match_file(rel_s + ("/" if is_dir else "")):
            if not is_dir:
                ignored.append(rel_s)
            continue
        if p.is_symlink() and not p.exists():  # (before is_dir: a link to nothing is neither)
            problems.append((rel_s, "broken_link",
                             f"a symbolic link to {p.readlink()}, which does not exist"))
        elif is_dir:
            if (p / "metadata.yaml").is_file():
                continue  # a ROS 2 bag folder: read through its metadata.yaml
            name = p.name.lower()
            if not any(True for _ in p.iterdir()):
                problems.append((rel_s, "stray_folder", "an empty folder"))
            elif any(name.endswith(s) for s in suffixes):
                problems.append((rel_s, "stray_folder", "a folder named like a recording file, not a "
                                 "recording (nothing in it is read as one; its files are listed on "
                                 "their own)"))
        elif p.is_file():
            files.append(p)
        else:  # a socket, a fifo, a device
            problems.append((rel_s, "stray_folder", "not a regular file"))
    return RawListing(root, files, ignored, problems, ignore_file)


@dataclasses.dataclass
class FileGroup:
    """Recording files of one format, joint set and units (one dataset of ``--raw``)."""

    format: str
    joints: tuple[str, ...]
    units: str
    files: list[str]  # relative to the raw folder

    def describe(self) -> str:
        if not self.joints:
            return f"{self.format}, {len(self.files)} file(s) that could not be read"
        return f"{self.format}, {len(self.joints)} {self.units} channels, {len(self.files)} file(s)"


def group_files(listing: RawListing) -> tuple[list[FileGroup], list[str]]:
    """The recording files of a raw folder grouped by (format, joint set, units), largest group first.

    Every recording file is read once to learn its channels.  Returns the groups and the files no
    reader recognises (ingest reports them).  Auxiliary files (calibrations, annotations, models,
    bag storage) are part of no group: readers and stages open them by their paths.
    """
    from synpipe.errors import SynpipeError
    from synpipe.io.registry import read_any, sniff_aux, sniff_format

    groups: dict[tuple[str, tuple[str, ...], str], FileGroup] = {}
    rest: list[str] = []
    failed: list[tuple[str, str]] = []
    for p in listing.files:
        rel = p.relative_to(listing.root).as_posix()
        aux = sniff_aux(p)
        if aux is not None and (aux.kind != "bag_part" or (p.parent / "metadata.yaml").is_file()):
            continue
        fmt = sniff_format(p)
        if fmt is None:
            rest.append(rel)
            continue
        try:
            recs = read_any(p, fmt)
        except SynpipeError:
            failed.append((rel, fmt))
            continue
        if not recs:
            failed.append((rel, fmt))
            continue
        r = recs[0]
        key = (str(r.meta.get("source_format") or fmt), tuple(r.joint_names), r.units.value)
        groups.setdefault(key, FileGroup(key[0], key[1], key[2], [])).files.append(rel)
    out = sorted(groups.values(), key=lambda g: (-len(g.files), g.format, len(g.joints)))
    for rel, fmt in failed:  # an unreadable file goes with its format, where ingest reports it
        home = next((g for g in out if g.format == fmt), None)
        if home is None:  # none of its format could be read: a dataset that ingest will explain
            home = FileGroup(fmt, (), "unreadable", [])
            out.append(home)
        home.files.append(rel)
    return out, sorted(rest)
