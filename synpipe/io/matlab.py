"""MATLAB MAT-files of synergy models, in SynGrasp's conventions (:func:`write_mat`).

SynGrasp (Malvezzi et al., ``SGdefineSynergies``) holds a hand's postural synergies as the
matrix ``S`` (n_joints x n_synergies, one synergy per column) about the mean posture ``qm`` (a
column): ``q = qm + S * z``.  The fields of each kind are the adapters' own
(``matlab`` in :mod:`synpipe.models`); this module knows the format only: how Python values
become MATLAB ones, and writing the file atomically.

Values: a float or int array as a double/int matrix (1-D arrays as columns, MATLAB's habit for
a vector of joints), a ``str`` as a char row, a list of ``str`` as a cell column of char (the
joint names), a ``dict`` as a struct, ``bool`` as a logical.  ``None`` is left out (MATLAB has
no null): an absent field is an absent value.
"""

from __future__ import annotations

import io
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.errors import FormatError
from synpipe.fsutil import atomic_write

#: the ``format`` field of every MAT-file synpipe writes
MAT_FORMAT = "synpipe-syngrasp/1"
_HEADER_TEXT = 116  # bytes of descriptive text that open a v5 MAT-file (MathWorks, "MAT-File Format")
_HEADER = f"MATLAB 5.0 MAT-file, written by synpipe ({MAT_FORMAT})"
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,62}$")  # a MATLAB variable / struct field name


def cellstr(names: Any) -> np.ndarray:
    """A list of strings as a MATLAB cell column of char (``{'a'; 'b'}``)."""
    out = np.empty((len(names), 1), dtype=object)
    for i, n in enumerate(names):
        out[i, 0] = str(n)
    return out


def _matlab(key: str, v: Any) -> Any:
    if isinstance(v, Mapping):
        return {k: _matlab(f"{key}.{k}", x) for k, x in _checked(v, key).items() if x is not None}
    if isinstance(v, (bool, np.bool_)):
        return np.bool_(v)
    if isinstance(v, str):
        return v
    if isinstance(v, (list, tuple)) and v and all(isinstance(x, str) for x in v):
        return cellstr(v)
    arr = np.asarray(v)
    if arr.dtype == object and arr.ndim == 2 and arr.shape[1] == 1:  # already a cell column
        return arr
    if arr.dtype.kind not in "biuf":
        raise FormatError(f"MAT-file field {key!r}: expected numbers, strings or a struct, got "
                          f"{arr.dtype} values")
    if arr.ndim == 1:
        return arr.reshape(-1, 1)
    return arr


def _checked(fields: Mapping[str, Any], where: str) -> Mapping[str, Any]:
    bad = [k for k in fields if not _NAME.match(str(k))]
    if bad:
        raise FormatError(f"{where}: expected MATLAB field names (a letter, then letters, digits or _; "
                          f"at most 63), got {bad[0]!r}")
    return fields


def write_mat(path: Path | str, fields: Mapping[str, Any]) -> None:
    """Write ``fields`` as the variables of a MATLAB v5 MAT-file (compressed), atomically.

    ``load(path)`` in MATLAB (or ``m = load(path)``) gives one variable per field; Python reads
    it back with ``scipy.io.loadmat(path)``.  Written to memory, then to a temporary file renamed
    into place: nothing is left at ``path`` unless the file is complete.

    Raises
    ------
    FormatError
        For a field name MATLAB cannot hold or a value that is neither numbers, strings nor a
        mapping of them.
    """
    from scipy.io import savemat

    path = Path(path)
    values = {k: _matlab(k, v) for k, v in _checked(fields, str(path)).items() if v is not None}
    buf = io.BytesIO()
    savemat(buf, values, do_compression=True, oned_as="column")
    data = buf.getbuffer()
    # scipy's header text holds the time of writing; a fixed one makes equal models equal bytes
    data[:_HEADER_TEXT] = _HEADER.ljust(_HEADER_TEXT).encode("ascii")
    atomic_write(path, [data])


def read_mat(path: Path | str) -> dict[str, Any]:
    """The variables of a MAT-file written by :func:`write_mat`, as plain Python: strings as
    ``str``, cell columns of char as lists of ``str``, structs as dicts, matrices as arrays
    (a column stays a column: shape (n, 1))."""
    from scipy.io import loadmat

    try:
        raw = loadmat(path, simplify_cells=False, chars_as_strings=True, squeeze_me=False)
    except (OSError, ValueError) as exc:
        raise FormatError(f"{path}: expected a MAT-file, got an unreadable file ({exc})") from None
    return {k: _python(v) for k, v in raw.items() if not k.startswith("__")}


def _python(v: Any) -> Any:
    if isinstance(v, np.ndarray) and v.dtype.names:  # a struct: a 1x1 record array
        return {n: _python(v[n][0, 0]) for n in v.dtype.names}
    if isinstance(v, np.ndarray) and v.dtype == object:  # a cell array of char
        return [str(np.asarray(x).ravel()[0]) if np.asarray(x).size else "" for x in v.ravel()]
    if isinstance(v, np.ndarray) and v.dtype.kind == "U":
        return str(v.ravel()[0]) if v.size else ""
    return v
