"""What a recording holds, in numbers (for ``synpipe inspect``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from synpipe.core.derive import clock_from_time, frame_index_from_time
from synpipe.recording import Recording


def gaps_from_time(time: np.ndarray, rate_hz: float | None = None,
                   tol: float = 0.5) -> list[tuple[int, int]]:
    """Dropped-frame gaps: (frame index after the gap, frames missing), in frame order.

    A gap is an interval longer than ``1 + tol`` nominal frame intervals; the nominal
    interval is ``1 / rate_hz`` or the median interval.  On a coarse clock
    (:func:`synpipe.core.derive.clock_from_time`) the gaps are those derive fills: an
    interval of one tick more is the clock's jitter, not a dropped frame.
    """
    if time.shape[0] < 2:
        return []
    if rate_hz and clock_from_time(time) is not None:
        steps = np.diff(frame_index_from_time(time, rate_hz))
        return [(int(i) + 1, int(steps[i]) - 1) for i in np.flatnonzero(steps > 1)]
    dt = np.diff(time)
    step = 1.0 / rate_hz if rate_hz else float(np.median(dt))
    missing = np.rint(dt / step).astype(np.int64) - 1
    idx = np.flatnonzero(dt > (1 + tol) * step)
    return [(int(i) + 1, int(max(missing[i], 1))) for i in idx]


def summarize(rec: Recording) -> dict[str, Any]:
    """Frames, rate, duration, gaps and value range of one recording."""
    t = rec.time
    rate = rec.meta.get("rate_hz")
    if not rate and t.shape[0] > 1:
        rate = float(1.0 / np.median(np.diff(t)))
    gaps = gaps_from_time(t, rate)
    finite = rec.values[np.isfinite(rec.values)]
    return {
        "id": rec.id,
        "units": rec.units.value,
        "n_joints": rec.n_joints,
        "joint_names": list(rec.joint_names),
        "n_frames": rec.n_frames,
        "rate_hz": float(rate) if rate else None,
        "duration_s": float(t[-1] - t[0]) if t.shape[0] else 0.0,
        "n_gaps": len(gaps),
        "missing_frames": int(sum(m for _, m in gaps)),
        "longest_gap": int(max((m for _, m in gaps), default=0)),
        "first_gaps": gaps[:5],
        "value_min": float(finite.min()) if finite.size else None,
        "value_max": float(finite.max()) if finite.size else None,
        "non_finite_values": int(rec.values.size - finite.size),
        "has_velocities": rec.velocities is not None,
    }
