"""DTW alignment of one group (dtaidistance underneath): reference choice, warping, resampling."""

from __future__ import annotations

import numpy as np
import pytest

from synpipe.core.align import align_group, dtw_window, resample, warp_onto
from synpipe.errors import DataError


def _warped_copies(n: int = 6, seed: int = 0) -> tuple[np.ndarray, list[np.ndarray]]:
    """One smooth 2-joint motion, time-warped and stretched differently per copy."""
    rng = np.random.default_rng(seed)
    base = lambda u: np.stack([np.sin(2 * np.pi * u), np.tanh(4 * (u - 0.5))], axis=1)  # noqa: E731
    out = []
    for _ in range(n):
        m = int(rng.integers(60, 140))
        u = np.linspace(0.0, 1.0, m)
        warp = u ** float(np.exp(rng.normal(0.0, 0.25)))
        out.append(base(warp))
    return base(np.linspace(0.0, 1.0, 100)), out


def test_alignment_removes_the_time_warp() -> None:
    truth, xs = _warped_copies()
    g = align_group([f"r{i}" for i in range(len(xs))], xs, band=0.2, length=100)
    assert g.X.shape == (len(xs), 2, 100) and g.X_time.shape == g.X.shape
    spread_time = np.mean(np.var(g.X_time, axis=0))
    spread_aligned = np.mean(np.var(g.X, axis=0))
    assert spread_aligned < 0.1 * spread_time
    assert g.reference in g.ids
    # every aligned copy is the reference's motion (up to the warp's discretisation), and
    # the shapes agree with the unwarped motion's values
    ref = g.X[g.ids.index(g.reference)]
    assert np.max(np.abs(g.X - ref[None])) < 0.1
    np.testing.assert_allclose([g.X.min(), g.X.max()], [truth.min(), truth.max()], atol=0.05)


def test_medoid_is_the_smallest_sum_of_distances() -> None:
    from dtaidistance import dtw_ndim

    _, xs = _warped_copies(5, seed=3)
    g = align_group([f"r{i}" for i in range(5)], xs, band=1.0, length=50)
    D = np.array([[dtw_ndim.distance(a, b) for b in xs] for a in xs])
    assert g.reference == f"r{int(np.argmin(D.sum(axis=1)))}"
    np.testing.assert_allclose(g.costs, D[int(g.reference[1:])], rtol=1e-9)


def test_dba_reference_and_paths() -> None:
    _, xs = _warped_copies(4, seed=1)
    g = align_group(["a", "b", "c", "d"], xs, reference="dba", length=40)
    assert g.reference == "dba"
    for p, x in zip(g.paths, xs, strict=True):
        assert tuple(p[0]) == (0, 0) and tuple(p[-1]) == (g.reference_curve.shape[0] - 1, x.shape[0] - 1)
        assert np.all(np.diff(p, axis=0) >= 0)  # monotone


def test_warp_onto_identity_and_band() -> None:
    x = np.stack([np.linspace(0, 1, 30), np.linspace(1, 0, 30)], axis=1)
    w, p, c = warp_onto(x, x, 0.1)
    np.testing.assert_allclose(w, x)
    assert c == pytest.approx(0.0) and np.array_equal(p[:, 0], p[:, 1])
    assert dtw_window(100, 80, 0.1) == 10 and dtw_window(3, 3, 0.01) == 1
    np.testing.assert_allclose(resample(x, 59)[::2], resample(x, 30), atol=1e-12)


def test_bad_input() -> None:
    with pytest.raises(DataError, match="expected a DTW band in \\(0, 1\\]"):
        dtw_window(10, 10, 0.0)
    with pytest.raises(DataError, match="expected reference 'medoid' or 'dba', got 'mean'"):
        align_group(["a"], [np.zeros((5, 2))], reference="mean")
    bad = np.zeros((5, 2))
    bad[2, 1] = np.nan
    with pytest.raises(DataError, match="b: expected finite values to align, got NaN or inf in 1 frame"):
        align_group(["a", "b"], [np.zeros((5, 2)), bad])
    with pytest.raises(DataError, match=r"b: expected \(frames >= 2, 2 joints\), got \(5, 3\)"):
        align_group(["a", "b"], [np.zeros((5, 2)), np.zeros((5, 3))])
