"""Shared checks of the text table formats (header line, data rows)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from synpipe.errors import FormatError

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
