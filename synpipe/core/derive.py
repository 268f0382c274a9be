"""Resampling onto the nominal frame grid and Savitzky-Golay velocities."""

from __future__ import annotations

import numpy as np
from scipy.signal import savgol_filter

from synpipe.errors import StageError


def nominal_rate(time: np.ndarray, where: str = "") -> float:
    """Sampling rate in Hz of a recording that may have dropped frames.

    The median interval is only a first guess: time stamps rounded to ms make it
    wrong by several percent at 90 or 120 Hz.  The rate is refined as (number of
    frame steps) / (span), where each interval counts as the whole number of
    nominal steps it covers, and that count is re-derived from the refined step
    until it no longer changes.
    """
    if time.shape[0] < 2:
        raise StageError(f"{where}: expected at least 2 frames to find a sampling rate, "
                         f"got {time.shape[0]}")
    dt = np.diff(time)
    span = float(time[-1] - time[0])
    step = float(np.median(dt))
    if step <= 0:
        raise StageError(f"{where}: expected increasing time stamps to find a sampling rate")
    for _ in range(10):
        n_steps = int(np.maximum(np.rint(dt / step), 1).sum())
        new = span / n_steps
        if abs(new - step) <= 1e-12 * step:
            break
        step = new
    return float(1.0 / step)


def fill_dropped_frames(time: np.ndarray, q: np.ndarray, *, rate_hz: float, max_gap: int,
                        where: str = "") -> tuple[np.ndarray, np.ndarray, int]:
    """Put a recording with dropped frames back onto its uniform frame grid.

    Parameters
    ----------
    time : ndarray, shape (n_frames,)
        Time stamps in s, increasing, possibly with gaps.
    q : ndarray, shape (n_frames, n_joints)
        Joint angles in rad.
    rate_hz : float
        Nominal sampling rate.
    max_gap : int
        Longest run of consecutive missing frames that is filled (linear
        interpolation); a longer gap raises.

    Returns
    -------
    time_u : ndarray, shape (n_uniform,)
    q_u : ndarray, shape (n_uniform, n_joints)
    n_filled : int
        Frames that were added.
    """
    dt = 1.0 / rate_hz
    steps = np.rint((time - time[0]) / dt).astype(np.int64)
    if np.any(np.diff(steps) < 1):
        i = int(np.argmax(np.diff(steps) < 1)) + 1
        raise StageError(f"{where}:frame {i}: expected frames on a {rate_hz:g} Hz grid, got two "
                         f"within one frame interval ({time[i - 1]:.4f} s, {time[i]:.4f} s)")
    gaps = np.diff(steps) - 1
    if gaps.size and gaps.max() > max_gap:
        i = int(np.argmax(gaps)) + 1
        raise StageError(f"{where}:frame {i}: expected at most {max_gap} dropped frames in a row, "
                         f"got {int(gaps.max())} missing before {time[i]:.3f} s")
    n = int(steps[-1]) + 1
    if n == time.shape[0]:
        return time, q, 0
    t_u = time[0] + np.arange(n) * dt
    q_u = np.empty((n, q.shape[1]), dtype=np.float64)
    for j in range(q.shape[1]):
        q_u[:, j] = np.interp(t_u, time, q[:, j])
    return t_u, q_u, n - time.shape[0]


def velocities_from_angles(q: np.ndarray, *, rate_hz: float, window: int = 21,
                           polyorder: int = 3, where: str = "") -> np.ndarray:
    """Joint velocities by Savitzky-Golay differentiation (seed 000, III-A: order 3, window 21).

    Parameters
    ----------
    q : ndarray, shape (n_frames, n_joints)
        Joint angles in rad on a uniform grid.
    rate_hz : float
        Sampling rate in Hz.

    Returns
    -------
    qd : ndarray, shape (n_frames, n_joints)
        rad/s.  The edges use scipy's ``interp`` mode (polynomial fit to the first
        and last window), not padding.

    Raises
    ------
    StageError
        If the recording is shorter than the window.
    """
    if q.shape[0] < window:
        raise StageError(f"{where}: expected at least {window} frames for the Savitzky-Golay "
                         f"window, got {q.shape[0]}")
    return savgol_filter(q, window_length=window, polyorder=polyorder, deriv=1,
                         delta=1.0 / rate_hz, axis=0, mode="interp")
