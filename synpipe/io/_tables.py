"""Shared checks of the text table formats (header line, data rows)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from synpipe.errors import FormatError

BOM = "\ufeff"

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
