"""Reconstruction errors as the seeds report them."""

from __future__ import annotations

import numpy as np


def mse(x: np.ndarray, x_hat: np.ndarray) -> float:
    """Mean squared error over all frames and joints (rad² for angles; seed 000, IV)."""
    return float(np.mean((np.asarray(x) - np.asarray(x_hat)) ** 2))


def error_percent_of_max_angle(x: np.ndarray, x_hat: np.ndarray) -> float:
    """Root-mean-square error as a percentage of the maximum absolute joint angle.

    Seeds 000 (Fig. 2) and 002 report the representation error "in percent of the
    maximum joint angle" without a formula; the RMSE keeps the units of an angle,
    so 100·RMSE / max|q| over the evaluated data is the dimensionless reading used
    here.
    """
    peak = float(np.max(np.abs(x)))
    return float(100.0 * np.sqrt(mse(x, x_hat)) / peak) if peak > 0 else float("nan")
