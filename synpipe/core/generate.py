"""Motions generated in synergy space (pure; seeds 003 and 004).

- **Grasps** (seed 004, 2.3): a piecewise-linear path of synergy coefficients from the mean
  posture (α = 0) through the open hand α(c₀) to the grasp α(cᵢ), decoded to joint space.
- **In-hand manipulation** (seed 003, 3.3): linear interpolation, in the extended basis
  [Ê Ŵ], between the reference grasp and the boundary configurations of a manipulation
  (there and back to each bound: c_i0 -> c_max -> c_i0 -> c_min -> c_i0).
- **Arm motions** (seed 004, 2.5): a motion from chosen MFPCA scores.
- **Latent paths between key configurations** (seed 000, V-C): a curve in the latent space
  per segment of a demonstration (a straight line or a geodesic), each traversed with the
  minimum-jerk time law over the segment's demonstrated duration, so that the motion starts
  and ends every segment at rest (:func:`key_frames`, :func:`timed_segments`).

Every generated posture is clipped to the joint limits, and how often is reported.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["clip_to_limits", "key_frames", "minimum_jerk", "piecewise_linear", "support_distance",
           "timed_segments"]


def piecewise_linear(points: np.ndarray, frames_per_segment: int) -> np.ndarray:
    """Straight segments through ``points`` (m, k), ``frames_per_segment`` frames each.

    Returns (1 + (m - 1) * frames_per_segment, k): the first point, then every segment's
    frames up to and including its end.
    """
    P = np.asarray(points, dtype=np.float64)
    if P.ndim != 2 or P.shape[0] < 2 or frames_per_segment < 1:
        raise ValueError(f"expected at least 2 points (m, k) and >= 1 frame per segment, got "
                         f"{P.shape} and {frames_per_segment}")
    s = np.arange(1, frames_per_segment + 1) / frames_per_segment
    segs = [P[i] + np.outer(s, P[i + 1] - P[i]) for i in range(P.shape[0] - 1)]
    return np.vstack([P[:1], *segs])


def clip_to_limits(x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``x`` (n, d) clipped to the limits (NaN: none), and which frames needed it (n,)."""
    lo = np.where(np.isfinite(lower), lower, -np.inf)
    hi = np.where(np.isfinite(upper), upper, np.inf)
    out = np.clip(x, lo, hi)
    return out, np.any(out != x, axis=1)



def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """The minimum-jerk time law 10 s³ − 15 s⁴ + 6 s⁵ on [0, 1]: zero velocity and acceleration
    at both ends (Flash and Hogan 1985)."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return s ** 3 * (10.0 - 15.0 * s + 6.0 * s ** 2)


def key_frames(time: np.ndarray, segments: Sequence[dict[str, Any]]) -> np.ndarray:
    """Frames of the key configurations of a segmented demonstration: the frame nearest to each
    segment's start (``start_s``) and the one nearest to the last segment's end (``end_s``).

    Returns increasing frame indices (duplicates removed), at least two.
    """
    t = np.asarray(time, dtype=np.float64)
    if not segments:
        raise ValueError("expected at least one segment, got none")
    stamps = [float(s["start_s"]) for s in segments] + [float(segments[-1]["end_s"])]
    idx = np.unique([int(np.argmin(np.abs(t - ts))) for ts in stamps])
    if idx.size < 2:
        raise ValueError(f"expected segments spanning at least two frames, got key frame(s) {idx.tolist()}")
    return idx


def timed_segments(time: np.ndarray, keys: np.ndarray,
                   path: Callable[[int, np.ndarray], np.ndarray]) -> np.ndarray:
    """Points of a motion made of one curve per segment between consecutive key frames.

    Parameters
    ----------
    time : ndarray, shape (n_frames,)
        Time stamps of the demonstration, s.
    keys : ndarray of int, shape (m,)
        Increasing key frames, ``keys[0] = 0`` and ``keys[-1] = n_frames - 1`` for a motion
        covering the whole demonstration.
    path : callable
        ``path(i, s)``: the points, shape (len(s), k), of segment i (from key i to key i + 1)
        at curve parameters ``s`` in [0, 1] (s = 0 and 1 at the keys).

    Returns
    -------
    points : ndarray, shape (keys[-1] - keys[0] + 1, k)
        One point per frame from ``keys[0]`` to ``keys[-1]``: frame f of segment i is at
        ``minimum_jerk((t_f − t_i) / (t_{i+1} − t_i))``, the same time law for every curve.
    """
    t = np.asarray(time, dtype=np.float64)
    parts = []
    for i in range(len(keys) - 1):
        a, b = int(keys[i]), int(keys[i + 1])
        frames = t[a:b + 1] if i == 0 else t[a + 1:b + 1]
        parts.append(path(i, minimum_jerk((frames - t[a]) / (t[b] - t[a]))))
    return np.vstack(parts)


def support_distance(path: np.ndarray, codes: np.ndarray) -> float:
    """How far a latent path leaves the data: the largest distance from a point of ``path``
    (n, d) to its nearest code of ``codes`` (m, d), over the codes' RMS radius (the root mean
    squared distance of the codes from their mean).

    0 for a path through codes; 0.3 means that some point of it is 30 % of the data's radius away
    from every code, where the decoder was never trained (seed 000's Table II: a geodesic that
    shortcuts through such a region decodes postures no demonstration had).  The radius, not the
    codes' nearest-neighbour spacing, is the unit because codes come as trajectories: dense
    along each, far apart across, so their spacing measures the frame rate.

    Raises
    ------
    ValueError
        Fewer than two distinct codes (no radius), or shapes that do not match.
    """
    from scipy.spatial import cKDTree

    P = np.asarray(path, dtype=np.float64)
    C = np.unique(np.asarray(codes, dtype=np.float64), axis=0)
    if P.ndim != 2 or C.ndim != 2 or P.shape[1] != C.shape[1]:
        raise ValueError(f"expected a path (n, d) and codes (m, d), got {P.shape} and {C.shape}")
    if C.shape[0] < 2:
        raise ValueError(f"expected at least two distinct codes, got {C.shape[0]}")
    radius = float(np.sqrt(np.mean(np.sum((C - C.mean(axis=0)) ** 2, axis=1))))
    return float(cKDTree(C).query(P)[0].max() / radius)
