"""Resampling onto the nominal frame grid and Savitzky-Golay velocities.

Two kinds of time stamps are told apart, because a dropped frame means different things
on them:

- **Fine stamps** (exact, or rounded to a resolution well below the frame interval: ms at
  90 or 120 Hz, float jitter): an interval of about two frame intervals is a dropped frame.
- **A coarse clock** (the 15.6 ms Windows timer under 60 Hz CyberGlove logs): frames arrive
  at a uniform rate but are stamped with a clock whose tick is close to the frame interval,
  so each interval reads as ``m`` or ``m + 1`` ticks (15.6 or 31.2 ms at 60 Hz) and the
  longer ones recur in a regular pattern.  The mean interval is the true period; a frame
  is missing only where an interval is longer than the clock can show between consecutive
  frames (``(m + 1)`` ticks plus the stamps' rounding).  Frames merely jittered by the tick
  are put back on the uniform grid with their measured values; only real gaps are filled.

:func:`clock_from_time` recognises the second kind; :func:`nominal_rate`,
:func:`frame_index_from_time` and :func:`fill_dropped_frames` follow it and keep their
behaviour on fine stamps.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from synpipe.errors import DataError

#: Sorted frame intervals more than this fraction apart belong to different tick multiples.
#: The rounding of written stamps (1 ms on 15.6 ms) stays well inside it; two adjacent
#: multiples of a coarse tick (m = 1..3) are at least 33 % apart.
_CLUSTER_JUMP = 0.25

#: A coarse clock is recognised only from at least this many long (m + 1 tick) intervals:
#: a few long intervals cannot tell a clock's regular pattern from dropped frames (the demo
#: corpus drops 0..3 frames per recording), so they are taken as dropped frames, as before.
_MIN_LONG = 4

#: Tick multiples a frame interval may span on a coarse clock (1..3 ticks per interval); a
#: finer clock is fine stamps (its quantisation is below a quarter of the frame interval).
_MAX_MULTIPLE = 3


class FrameClock(NamedTuple):
    """A coarse clock under a recording's time stamps (see the module docstring).

    Attributes
    ----------
    tick : float
        The clock's tick in s (15.6 ms for the Windows timer of the ltaquet logs).
    resolution : float
        The rounding of the written stamps on top of the tick, in s (1 ms for stamps
        written in ms); 0 when the stamps are whole ticks.
    multiple : int
        ``m``: an interval between consecutive frames spans ``m`` or ``m + 1`` ticks.
    period : float
        The frame period in s the stamps imply: the uniform grid that every stamp lies
        within one tick (plus ``resolution``) of, real gaps counted as whole periods.
    """

    tick: float
    resolution: float
    multiple: int
    period: float

    @property
    def gap_threshold(self) -> float:
        """Longest interval (s) the clock shows between consecutive frames; longer is a gap."""
        return (self.multiple + 1) * self.tick + self.resolution + 1e-6 * self.tick

    @property
    def band(self) -> float:
        """Widest spread (s) of the stamps about the uniform grid the clock allows."""
        return self.tick + self.resolution + 1e-6 * self.tick


def _run_starts(dt: np.ndarray, threshold: float) -> np.ndarray:
    """First frame of each run of frames with no interval longer than ``threshold``."""
    return np.concatenate([[0], np.flatnonzero(dt > threshold) + 1]).astype(np.int64)


def _local_index(n: int, starts: np.ndarray) -> np.ndarray:
    """Frame index counted from the start of its run."""
    lengths = np.diff(np.append(starts, n))
    return np.arange(n, dtype=np.int64) - np.repeat(starts, lengths)


def _band_width(t: np.ndarray, starts: np.ndarray, index: np.ndarray, period: float) -> float:
    """Widest spread, over the runs, of the stamps about a grid of ``period`` (run-wise origin)."""
    r = t - period * index
    return float((np.maximum.reduceat(r, starts) - np.minimum.reduceat(r, starts)).max())


def _narrowest_band(t: np.ndarray, starts: np.ndarray, index: np.ndarray, lo: float,
                    hi: float) -> tuple[float, float]:
    """The period in ``[lo, hi]`` whose grid holds the stamps in the narrowest band, and the band.

    The band width is a convex function of the period (a maximum of linear functions), so a
    golden-section search finds its minimum; 80 steps shrink the bracket by 1e-17.
    """
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = _band_width(t, starts, index, c), _band_width(t, starts, index, d)
    for _ in range(80):
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = _band_width(t, starts, index, c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = _band_width(t, starts, index, d)
    p = 0.5 * (a + b)
    return p, _band_width(t, starts, index, p)


def _index_on_clock(t: np.ndarray, clock: FrameClock, period: float) -> np.ndarray:
    """Grid index of every frame of a coarse-clock recording with frame period ``period``.

    Within a run (no interval beyond the clock's longest) frames are consecutive.  The frames
    missing in a real gap are the whole number of periods that puts the run after it back in
    the band of the stamps before it (the gap's own length is off by up to a tick, close to a
    period, so rounding it alone could miscount by one).
    """
    n = t.shape[0]
    starts = _run_starts(np.diff(t), clock.gap_threshold)
    local = _local_index(n, starts)
    if starts.size == 1:
        return local
    r = t - period * local
    run_hi, run_lo = np.maximum.reduceat(r, starts), np.minimum.reduceat(r, starts)
    ends = np.append(starts[1:], n) - 1
    offset = np.zeros(starts.size, dtype=np.int64)
    lo, hi = float(run_lo[0]), float(run_hi[0])
    for j in range(1, starts.size):
        last = int(offset[j - 1] + ends[j - 1] - starts[j - 1])
        gap = float(t[starts[j]] - t[ends[j - 1]]) / period
        steps = np.arange(max(2, math.floor(gap) - 1), math.ceil(gap) + 2)
        shift = period * (last + steps)
        width = np.maximum(hi, run_hi[j] - shift) - np.minimum(lo, run_lo[j] - shift)
        # narrowest band first; among equally narrow ones (a short run before the gap does not
        # yet fill the band) the step count closest to the gap's length
        order = np.lexsort((np.abs(steps - gap), np.round(width / clock.band, 9)))
        offset[j] = last + int(steps[order[0]])
        lo = min(lo, float(run_lo[j]) - period * offset[j])
        hi = max(hi, float(run_hi[j]) - period * offset[j])
    return offset[np.repeat(np.arange(starts.size), np.diff(np.append(starts, n)))] + local


def clock_from_time(time: np.ndarray) -> FrameClock | None:
    """The coarse clock under ``time``, or None for fine stamps (see the module docstring).

    Parameters
    ----------
    time : ndarray, shape (n_frames,)
        Time stamps in s, increasing.

    Returns
    -------
    clock : FrameClock or None
        Recognised when (1) the frame intervals fall into groups at two adjacent multiples
        ``m`` and ``m + 1`` (m = 1..3) of one tick, each group at least 4 intervals, plus
        real gaps beyond them, and (2) every stamp lies within one tick (plus the stamps'
        rounding) of one uniform frame grid: a clock's regular pattern, which frames dropped
        at random do not follow.  Otherwise None: the stamps are treated as fine.
    """
    time = np.asarray(time, dtype=np.float64)
    if time.ndim != 1 or time.shape[0] < 2 * _MIN_LONG + 1:
        return None
    t = time - time[0]
    dt = np.diff(t)
    if not (np.isfinite(dt).all() and (dt > 0).all()):
        return None
    s = np.sort(dt)
    cut = np.flatnonzero(s[1:] > s[:-1] * (1.0 + _CLUSTER_JUMP)) + 1
    if cut.size == 0:
        return None
    short, long_ = s[:cut[0]], s[cut[0]:cut[1] if cut.size > 1 else None]
    if min(short.size, long_.size) < _MIN_LONG:
        return None
    v1, v2 = float(short.mean()), float(long_.mean())
    ratio = v1 / (v2 - v1)
    m = round(ratio)
    if not 1 <= m <= _MAX_MULTIPLE or abs(ratio - m) > 0.25:  # the means carry the rounding
        return None
    # the cluster means are off by up to the stamps' rounding; the span over the number of
    # ticks it holds is not (the rounding of only the two end stamps enters)
    ticks = np.rint(dt / ((v1 + v2) / (2 * m + 1)))
    tick = float(t[-1]) / float(ticks.sum())
    resolution = float(max(short[-1] - short[0], long_[-1] - long_[0]))
    if resolution > 0.25 * tick:
        return None
    clock = FrameClock(tick, resolution, m, period=math.nan)
    starts = _run_starts(dt, clock.gap_threshold)
    local = _local_index(t.shape[0], starts)
    ends = np.append(starts[1:], t.shape[0]) - 1
    n_steps = int((ends - starts).sum())
    if n_steps < 2 * _MIN_LONG:
        return None
    first = float((t[ends] - t[starts]).sum()) / n_steps
    # each run's span is off its true length by less than a band: the period is within
    # (number of runs) * band / steps of the first guess
    slack = 2.0 * starts.size * clock.band / n_steps
    lo, hi = max(m * tick, first - slack), min((m + 1) * tick, first + slack)
    if not lo < hi:
        return None
    period, width = _narrowest_band(t, starts, local, lo, hi)
    if width > clock.band:
        return None
    if starts.size > 1:  # real gaps: count the missing frames, then fit the period to all frames
        index = _index_on_clock(t, clock._replace(period=period), period)
        whole = np.zeros(1, dtype=np.int64)
        slack = 2.0 * clock.band / int(index[-1])
        period, _ = _narrowest_band(t, whole, index, period - slack, period + slack)
    return clock._replace(period=period)


def nominal_rate(time: np.ndarray, where: str = "") -> float:
    """Sampling rate in Hz of a recording that may have dropped frames.

    On a coarse clock (:func:`clock_from_time`) the rate is that of the uniform grid the
    stamps lie closest to (span over steps, real gaps counted in whole periods; 60 Hz for a
    60 Hz glove stamped by the 15.6 ms Windows timer, not 64 Hz with dropped frames).

    Otherwise the median interval is only a first guess: time stamps rounded to ms make it
    wrong by several percent at 90 or 120 Hz.  The rate is refined as (number of
    frame steps) / (span), where each interval counts as the whole number of
    nominal steps it covers, and that count is re-derived from the refined step
    until it no longer changes.
    """
    if time.shape[0] < 2:
        raise DataError(f"{where}: expected at least 2 frames to find a sampling rate, "
                         f"got {time.shape[0]}")
    dt = np.diff(time)
    span = float(time[-1] - time[0])
    step = float(np.median(dt))
    if step <= 0:
        raise DataError(f"{where}: expected increasing time stamps to find a sampling rate")
    clock = clock_from_time(time)
    if clock is not None:
        return float(1.0 / clock.period)
    for _ in range(10):
        n_steps = int(np.maximum(np.rint(dt / step), 1).sum())
        new = span / n_steps
        if abs(new - step) <= 1e-12 * step:
            break
        step = new
    return float(1.0 / step)


def frame_index_from_time(time: np.ndarray, rate_hz: float, where: str = "") -> np.ndarray:
    """Index of every frame on the uniform grid of ``rate_hz`` that starts at ``time[0]``.

    Parameters
    ----------
    time : ndarray, shape (n_frames,)
        Time stamps in s, increasing.
    rate_hz : float
        Nominal sampling rate.

    Returns
    -------
    index : ndarray of int64, shape (n_frames,)
        ``index[0] == 0``; a step of more than 1 between neighbours is a gap of dropped
        frames.  Fine stamps: the nearest grid point.  A coarse clock
        (:func:`clock_from_time`): consecutive within runs, real gaps counted in whole
        periods; two frames never share a grid point.

    Raises
    ------
    DataError
        On a coarse clock, if the stamps drift more than half a period off the grid of
        ``rate_hz`` (a rate that does not fit the recording).
    """
    return _frame_index(time, rate_hz, clock_from_time(time), where)


def _frame_index(time: np.ndarray, rate_hz: float, clock: FrameClock | None,
                 where: str) -> np.ndarray:
    if clock is None:
        return np.rint((time - time[0]) / (1.0 / rate_hz)).astype(np.int64)
    period = 1.0 / rate_hz
    t = np.asarray(time, dtype=np.float64) - time[0]
    index = _index_on_clock(t, clock, period)
    width = _band_width(t, np.zeros(1, dtype=np.int64), index, period)
    if width > clock.band + 0.5 * period:
        raise DataError(f"{where}: expected time stamps within a {1e3 * clock.tick:.3f} ms clock "
                         f"tick of a {rate_hz:g} Hz grid, got stamps spread "
                         f"{1e3 * width:.1f} ms about it (the clock's time stamps imply "
                         f"{1.0 / clock.period:.6g} Hz)")
    return index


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
        ``time[0] + k / rate_hz``.  Fine stamps without a gap are returned as they are;
        with gaps every frame is interpolated onto the grid.  On a coarse clock
        (:func:`clock_from_time`) every frame is put on its grid point with its measured
        values (the stamp, not the frame, was off), and only the frames missing in real
        gaps are interpolated, from their grid neighbours.
    q_u : ndarray, shape (n_uniform, n_joints)
    n_filled : int
        Frames that were added.
    """
    dt = 1.0 / rate_hz
    clock = clock_from_time(time)
    steps = _frame_index(time, rate_hz, clock, where)
    if np.any(np.diff(steps) < 1):
        i = int(np.argmax(np.diff(steps) < 1)) + 1
        raise DataError(f"{where}:frame {i}: expected frames on a {rate_hz:g} Hz grid, got two "
                         f"within one frame interval ({time[i - 1]:.4f} s, {time[i]:.4f} s)")
    gaps = np.diff(steps) - 1
    if gaps.size and gaps.max() > max_gap:
        i = int(np.argmax(gaps)) + 1
        raise DataError(f"{where}:frame {i}: expected at most {max_gap} dropped frames in a row, "
                         f"got {int(gaps.max())} missing before {time[i]:.3f} s")
    n = int(steps[-1]) + 1
    if clock is not None:
        t_u = time[0] + np.arange(n) * dt
        if n == time.shape[0]:
            return t_u, q, 0
        grid = np.arange(n, dtype=np.float64)
        q_u = np.empty((n, q.shape[1]), dtype=np.float64)
        for j in range(q.shape[1]):
            q_u[:, j] = np.interp(grid, steps.astype(np.float64), q[:, j])
        return t_u, q_u, n - time.shape[0]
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
    DataError
        If the recording is shorter than the window.
    """
    if q.shape[0] < window:
        raise DataError(f"{where}: expected at least {window} frames for the Savitzky-Golay "
                         f"window, got {q.shape[0]}")
    # imported here: scipy.signal costs 0.8 s of CPU, and every reader imports this module
    # (for the time-base helpers) in processes that never differentiate
    from scipy.signal import savgol_filter

    return savgol_filter(q, window_length=window, polyorder=polyorder, deriv=1,
                         delta=1.0 / rate_hz, axis=0, mode="interp")
