"""Input checks the estimators of :mod:`synpipe.core` share."""

from __future__ import annotations

from typing import Any

import numpy as np

from synpipe.errors import DataError


def check_matrix(A: Any, name: str, what: str, width: int | None = None,
                 rows: int | None = None) -> np.ndarray:
    """``A`` as a finite float64 matrix, else a one-line DataError."""
    try:
        M = np.asarray(A, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(f"expected {name} as a numeric array, got {type(A).__name__}") from None
    if M.ndim != 2:
        raise DataError(f"expected {name} as a 2-D array with {what} columns, got shape {M.shape}")
    if width is not None and M.shape[1] != width:
        raise DataError(f"expected {name} with {width} {what} columns, got {M.shape[1]}")
    if rows is not None and M.shape[0] != rows:
        raise DataError(f"expected {name} with one row per sample ({rows}), got {M.shape[0]}")
    bad = np.argwhere(~np.isfinite(M))
    if bad.size:
        r, c = bad[0]
        raise DataError(f"expected finite values in {name}, got {M[r, c]} at row {r}, column {c}")
    return M
