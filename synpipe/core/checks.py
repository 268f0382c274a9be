"""Input checks the estimators of :mod:`synpipe.core` share."""

from __future__ import annotations

from typing import Any

import numpy as np

from synpipe.errors import DataError


class NonNumericError(DataError, TypeError):
    """Values that are not numbers where numbers are expected (a TypeError, as numpy raises)."""


def checked_input(estimator: Any, X: Any, *, reset: bool, allow_nan: bool = False) -> np.ndarray:
    """``X`` as the finite (or NaN where ``allow_nan``: an unmeasured frame) float64 matrix an
    estimator works on, else a one-line :class:`DataError`; ``n_features_in_`` set on ``reset``
    (fit, which also needs 2 samples), checked against it otherwise.

    Our own one-line messages first, then scikit-learn's ``validate_data`` for its bookkeeping
    (``n_features_in_``, feature names); the phrases its estimator checks look for ("sparse",
    "Complex data not supported", "n_samples = 1", "0 feature(s)", "X has n features, but ...")
    are in them.
    """
    import scipy.sparse
    from sklearn.utils.validation import validate_data

    name = type(estimator).__name__
    if scipy.sparse.issparse(X):
        raise DataError(f"expected X as a dense array, got a sparse matrix ({name} does not support "
                        "sparse input)")
    try:
        A = np.asarray(X)
    except (TypeError, ValueError) as exc:
        raise NonNumericError(f"expected X as a numeric array, got {type(X).__name__} ({exc})") from None
    if np.iscomplexobj(A):
        raise DataError(f"expected real values in X, got complex ones (Complex data not supported by {name})")
    try:
        M = np.asarray(A, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise NonNumericError(f"expected X as a numeric array, got {A.dtype} values ({exc})") from None
    if M.ndim != 2:
        raise DataError(f"expected X as a 2-D array (n_samples, n_features), got shape {M.shape}; "
                        "Reshape your data: X.reshape(-1, 1) for one feature, X.reshape(1, -1) for "
                        "one sample")
    if M.shape[1] == 0:
        raise DataError(f"expected at least one feature column, got 0 feature(s) (shape={M.shape}) "
                        "while a minimum of 1 is required.")
    bad = np.argwhere(np.isinf(M) if allow_nan else ~np.isfinite(M))
    if bad.size:
        r, c = bad[0]
        raise DataError(f"expected finite values in X (no NaN or inf), got {M[r, c]} at row {r}, column {c}")
    if reset and M.shape[0] < 2:
        raise DataError(f"expected at least 2 samples to fit {name}, got n_samples = {M.shape[0]}")
    if not reset and M.shape[1] != getattr(estimator, "n_features_in_", M.shape[1]):
        raise DataError(f"X has {M.shape[1]} features, but {name} is expecting "
                        f"{estimator.n_features_in_} features as input")
    try:
        # no rows is fine after fit (a recording with no fully measured frame adds nothing)
        validate_data(estimator, M, reset=reset, ensure_all_finite="allow-nan" if allow_nan else True,
                      ensure_min_samples=2 if reset else 0)
    except ValueError as exc:
        raise DataError(" ".join(str(exc).split())) from None
    return M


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
