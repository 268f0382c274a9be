"""Where a MATLAB v5 MAT-file is damaged: a walk over its top-level data elements.

scipy reports a truncated file as "could not read bytes" (or lists only the variables before
the cut, silently); :func:`mat_damage` names the variable and the byte instead.  The layout
(MathWorks, "MAT-File Format", version 5): a 128-byte header whose last two bytes are the
endian indicator ``IM`` (little-endian) or ``MI``, then data elements, each an 8-byte tag
(data type, number of bytes) and its data; a variable is a ``miMATRIX`` element (type 14,
padded to 8 bytes) or a ``miCOMPRESSED`` one (type 15, zlib, not padded).  Inside a matrix:
array flags, dimensions, then the name.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

_HEADER = 128
_MI_MATRIX = 14
_MI_COMPRESSED = 15


def _pad8(n: int) -> int:
    return (n + 7) // 8 * 8


def _subelement(data: bytes, at: int, end: str) -> tuple[int, bytes] | None:
    """(offset after it, payload) of the sub-element at ``at`` (normal or small format)."""
    if at + 8 > len(data):
        return None
    first, second = struct.unpack_from(end + "II", data, at)
    if first >> 16:  # small data element: size in the upper, type in the lower 16 bits
        size = first >> 16
        return at + 8, data[at + 4:at + 4 + min(size, 4)]
    return at + 8 + _pad8(second), data[at + 8:at + 8 + second]


def _matrix_name(data: bytes, end: str) -> str | None:
    """Name of the matrix whose data (after its tag) starts ``data``."""
    at = 0
    for _ in range(2):  # array flags, dimensions
        nxt = _subelement(data, at, end)
        if nxt is None:
            return None
        at = nxt[0]
    got = _subelement(data, at, end)
    if got is None:
        return None
    try:
        return got[1].decode("ascii") or None
    except UnicodeDecodeError:
        return None


def _name(data: bytes, dtype: int, end: str) -> str | None:
    if dtype == _MI_MATRIX:
        return _matrix_name(data, end)
    try:
        inner = zlib.decompressobj().decompress(data, 4096)
    except zlib.error:
        return None
    if len(inner) < 8 or struct.unpack_from(end + "I", inner, 0)[0] != _MI_MATRIX:
        return None
    return _matrix_name(inner[8:], end)


def mat_damage(path: Path | str) -> str | None:
    """How a MATLAB v5 MAT-file is damaged, as a phrase; None if its elements are whole.

    Returns
    -------
    str or None
        ``"a truncated MATLAB file: variable 2 ('angles') at byte 17864 needs 70456 bytes,
        the file ends at byte 44000"``, ``"a corrupt MATLAB file: variable 1 at byte 128 has
        data type 0, not a matrix"``, ...; None when every element is complete (the data in
        them may still be bad).
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as exc:
        return f"an unreadable MATLAB file ({exc.strerror})"
    size = len(data)
    if size < _HEADER:
        return (f"a truncated MATLAB file: the {_HEADER}-byte header is cut, the file ends at "
                f"byte {size}")
    indicator = data[126:128]
    if indicator not in (b"IM", b"MI"):
        return (f"a corrupt MATLAB file: expected the endian indicator IM or MI at byte 126, "
                f"got {indicator!r}")
    end = "<" if indicator == b"IM" else ">"
    at, k = _HEADER, 0
    while at < size:
        k += 1
        if at + 8 > size:
            return (f"a truncated MATLAB file: variable {k} at byte {at} is cut in its tag, the "
                    f"file ends at byte {size}")
        dtype, nbytes = struct.unpack_from(end + "II", data, at)
        if dtype not in (_MI_MATRIX, _MI_COMPRESSED):
            return (f"a corrupt MATLAB file: variable {k} at byte {at} has data type {dtype}, "
                    "not a matrix")
        total = 8 + (_pad8(nbytes) if dtype == _MI_MATRIX else nbytes)
        if at + total > size:
            name = _name(data[at + 8:min(size, at + 8 + 4096)], dtype, end)
            what = f"variable {k}" + (f" ({name!r})" if name else "")
            return (f"a truncated MATLAB file: {what} at byte {at} needs {total} bytes, the file "
                    f"ends at byte {size}")
        at += total
    return None
