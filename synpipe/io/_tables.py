"""Shared checks of the text table formats (header line, data rows)."""

from __future__ import annotations

import re
from collections.abc import Callable, Collection, Sequence
from pathlib import Path
from typing import Any

from synpipe.errors import FormatError

BOM = "\ufeff"
HEADER_RE = re.compile(r"#\s*([A-Za-z_][A-Za-z0-9_]*)\s*:\s*(.*?)\s*$")

ErrAt = Callable[[int], Callable[[str], FormatError]]


def check_columns(columns: Sequence[str], expected: Sequence[str], err_at: ErrAt, line: int,
                  what: str) -> None:
    """Raise naming ``line`` unless the header ``columns`` are exactly ``expected``.

    ``what`` describes the expected header in the count message (e.g.
    ``"time_s + 22 CyberGlove sensors"``).
    """
    if list(columns) == list(expected):
        return
    if len(columns) != len(expected):
        raise err_at(line)(f"expected {len(expected)} columns {what}, got {len(columns)}")
    j = next(i for i, (a, b) in enumerate(zip(columns, expected, strict=True)) if a != b)
    raise err_at(line)(f"expected column {j + 1} to be {expected[j]!r}, got {columns[j]!r}")


def data_rows(lines: Sequence[str], start: int, err_at: ErrAt) -> tuple[list[str], int]:
    """The data rows from index ``start`` on, and the 1-based line number of the first.

    Raises if there is none or one is empty.
    """
    body = list(lines[start:])
    first = start + 1
    if not body:
        raise err_at(first)("expected at least one data row, got end of file")
    for i, row in enumerate(body):
        if not row.strip():
            raise err_at(first + i)("expected a data row, got an empty line")
    return body, first


def read_lines(path: Path) -> list[str]:
    """Lines of a UTF-8 text file without their endings (LF, CRLF or a bare CR); BOM dropped.

    Raises
    ------
    FormatError
        If the file cannot be read or is not UTF-8 (naming the line of the bad byte).
    """
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise FormatError(f"{path}: expected a readable file, got {exc.strerror}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise FormatError(f"{path}:line {line}: expected UTF-8 text, got byte "
                          f"0x{data[exc.start]:02x}") from None
    text = text.removeprefix(BOM).replace("\r\n", "\n").replace("\r", "\n")
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()  # the final line ending
    return lines


def near_magic(head: bytes, magic: str) -> bool:
    """True when the first line of ``head`` is a letter or two off ``magic`` (a damaged magic
    line), but is not ``magic`` itself."""
    import difflib

    try:
        text = head.removeprefix(BOM.encode()).decode("utf-8")
    except UnicodeDecodeError:
        return False
    first = re.split(r"\r\n|\r|\n", text, maxsplit=1)[0]
    if first.startswith(magic):
        return False
    ratio = difflib.SequenceMatcher(None, first[: len(magic)].lower(), magic.lower()).ratio()
    return ratio >= 0.85


def short(s: str, n: int = 60) -> str:
    """``s`` quoted for a message, cut after ``n`` characters."""
    return repr(s if len(s) <= n else s[:n] + "...")


def read_magic_header(lines: Sequence[str], err_at: ErrAt, *, magic: str, version: int,
                      required: Collection[str], optional: Collection[str] | None,
                      order: Sequence[str], parse: Callable[[str, str, Callable[[str],
                                                                               FormatError]], Any],
                      clip: int = 60) -> tuple[dict[str, Any], dict[str, int], int]:
    """The ``# <magic> <version>`` line and the ``# key: value`` lines after it.

    Each key may appear once and must be in ``required`` or ``optional`` (any key when
    ``optional`` is None);
    ``parse(key, value, err)`` converts a value.  Returns the header, the 1-based line
    of each key, and the index of the first line after it (the column header).
    """
    if not lines or (len(lines) == 1 and not lines[0].strip()):
        raise err_at(1)(f"expected '{magic} {version}', got an empty file")
    if not lines[0].startswith(magic):
        raise err_at(1)(f"expected '{magic} {version}', got {short(lines[0], clip)}")
    got = lines[0][len(magic):].strip()
    if got != str(version):
        raise err_at(1)(f"expected format version {version}, got {short(got, clip)}")
    header: dict[str, Any] = {}
    key_line: dict[str, int] = {}
    n = 1
    while n < len(lines) and lines[n].startswith("#"):
        m = HEADER_RE.fullmatch(lines[n])
        if m is None:
            raise err_at(n + 1)(f"expected a header line '# key: value', got "
                                f"{short(lines[n], clip)}")
        key, value = m.group(1), m.group(2)
        if optional is not None and key not in required and key not in optional:
            raise err_at(n + 1)(f"expected a header key among {', '.join(order)}, got {key!r}")
        if key in header:
            raise err_at(n + 1)(f"expected header key {key!r} once, got it again "
                                f"(first on line {key_line[key]})")
        header[key] = parse(key, value, err_at(n + 1))
        key_line[key] = n + 1
        n += 1
    for key in required:
        if key not in header:
            raise err_at(n + 1)(f"expected a header line '# {key}: ...', got none before the "
                                "column header")
    return header, key_line, n
