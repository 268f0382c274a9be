"""Time alignment of whole motions: multivariate DTW onto a group reference (seed 004, 2.4).

Pure, one group of recordings at a time.  Seed 004 aligns arm reaching motions of different
durations with dynamic time warping before the functional PCA; the aligned motions are then
resampled to one length N, giving the tensor (recordings x joints x N).

The dynamic programme is dtaidistance's C implementation (``dtw_ndim``, squared Euclidean
inner distance over the joints, Sakoe-Chiba band), and the barycentre its DBA
(Petitjean et al. 2011, ``dtw_barycenter.dba_loop``); only the bookkeeping around them is here.

- **Band.** ``window = max(1, ceil(band * max(n_ref, n)))`` frames on either side of the two
  diagonals (dtaidistance's convention, which lets sequences of different lengths meet at
  their ends).
- **Reference.** ``"medoid"``: the group member with the smallest sum of DTW distances to the
  others; ``"dba"``: the DTW barycentre started from the medoid.
- **Warping onto the reference.** Every reference frame i takes the mean of the frames of the
  recording the warping path pairs with it, so every aligned recording has the reference's
  length; then all are resampled linearly to ``length`` frames.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from synpipe.errors import DataError

__all__ = ["AlignedGroup", "align_group", "dtw_window", "resample", "warp_onto"]


def dtw_window(n_a: int, n_b: int, band: float) -> int:
    """Sakoe-Chiba half-width in frames for sequences of ``n_a`` and ``n_b`` frames."""
    if not 0 < band <= 1:
        raise DataError(f"expected a DTW band in (0, 1] (fraction of the length), got {band}")
    return max(1, math.ceil(band * max(n_a, n_b)))


def resample(x: np.ndarray, length: int) -> np.ndarray:
    """``x`` (n, J) linearly resampled onto ``length`` frames spanning the same normalised time."""
    n = x.shape[0]
    src = np.linspace(0.0, 1.0, n)
    dst = np.linspace(0.0, 1.0, length)
    return np.stack([np.interp(dst, src, x[:, j]) for j in range(x.shape[1])], axis=1)


def warp_onto(reference: np.ndarray, x: np.ndarray, band: float) -> tuple[np.ndarray, np.ndarray, float]:
    """``x`` warped onto the time axis of ``reference`` by DTW.

    Returns
    -------
    warped : ndarray, shape (n_reference, J)
    path : ndarray of int, shape (n_steps, 2)
        (reference frame, recording frame) pairs, monotone, from (0, 0) to the two ends.
    cost : float
        The DTW distance (square root of the summed squared Euclidean distances on the path).
    """
    from dtaidistance import dtw_ndim

    w = dtw_window(reference.shape[0], x.shape[0], band)
    ref = np.ascontiguousarray(reference, dtype=np.float64)
    xs = np.ascontiguousarray(x, dtype=np.float64)
    path = np.asarray(dtw_ndim.warping_path(ref, xs, window=w, use_c=True), dtype=np.intp)
    cost = float(dtw_ndim.distance(ref, xs, window=w, use_c=True))
    if path.size == 0 or not np.isfinite(cost):
        raise DataError(f"expected a DTW path within the band of {w} frames, got none "
                         f"({reference.shape[0]} and {x.shape[0]} frames)")
    sums = np.zeros_like(ref)
    counts = np.zeros(ref.shape[0])
    np.add.at(sums, path[:, 0], xs[path[:, 1]])
    np.add.at(counts, path[:, 0], 1.0)
    return sums / counts[:, None], path, cost


@dataclass(frozen=True, eq=False)
class AlignedGroup:
    """The recordings of one group, aligned.

    Attributes
    ----------
    ids : list of str
    X : ndarray, shape (n_recordings, n_joints, length)
        DTW-aligned and resampled.
    X_time : ndarray, shape (n_recordings, n_joints, length)
        Only linearly time-normalised (the "before" of the alignment).
    paths : list of ndarray (n_steps, 2)
    costs : ndarray, shape (n_recordings,)
        DTW distance of each recording to the reference.
    reference : str
        The medoid's id, or ``"dba"``.
    reference_curve : ndarray, shape (n_reference, n_joints)
    """

    ids: list[str]
    X: np.ndarray
    X_time: np.ndarray
    paths: list[np.ndarray]
    costs: np.ndarray
    reference: str
    reference_curve: np.ndarray


def align_group(ids: Sequence[str], series: Sequence[np.ndarray], *, band: float = 0.1, length: int = 100,
                reference: str = "medoid", dba_iterations: int = 10) -> AlignedGroup:
    """DTW-align one group of multivariate sequences (each (n_frames_i, n_joints)) to its reference."""
    from dtaidistance import dtw_barycenter, dtw_ndim

    if reference not in ("medoid", "dba"):
        raise DataError(f"expected reference 'medoid' or 'dba', got {reference!r}")
    if length < 2:
        raise DataError(f"expected an aligned length >= 2 frames, got {length}")
    if not series:
        raise DataError("expected at least one recording to align, got none")
    xs = [np.ascontiguousarray(s, dtype=np.float64) for s in series]
    for i, s in zip(ids, xs, strict=True):
        if s.ndim != 2 or s.shape[1] != xs[0].shape[1] or s.shape[0] < 2:
            raise DataError(f"{i}: expected (frames >= 2, {xs[0].shape[1]} joints), got {s.shape}")
        if not np.all(np.isfinite(s)):
            raise DataError(f"{i}: expected finite values to align, got NaN or inf "
                             f"in {int((~np.isfinite(s)).any(axis=1).sum())} frame(s)")
    if len(xs) == 1:
        medoid = 0
    else:
        w = dtw_window(max(s.shape[0] for s in xs), min(s.shape[0] for s in xs), band)
        D = np.asarray(dtw_ndim.distance_matrix_fast(xs, window=w, parallel=False))
        D = np.where(np.isfinite(D), D, 0.0)
        D = np.maximum(D, D.T)  # the C routine fills the upper triangle
        medoid = int(np.argmin(D.sum(axis=1)))
    if reference == "medoid" or len(xs) == 1:
        ref, ref_name = xs[medoid], str(ids[medoid])
    else:
        ref = np.asarray(dtw_barycenter.dba_loop(xs, xs[medoid], max_it=dba_iterations, use_c=True))
        ref_name = "dba"
    warped, paths, costs = [], [], []
    for s in xs:
        wv, p, c = warp_onto(ref, s, band)
        warped.append(resample(wv, length).T)
        paths.append(p)
        costs.append(c)
    timed = np.stack([resample(s, length).T for s in xs])
    return AlignedGroup(ids=list(ids), X=np.stack(warped), X_time=timed, paths=paths,
                        costs=np.asarray(costs), reference=ref_name, reference_curve=ref)
