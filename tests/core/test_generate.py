"""Paths in synergy space: piecewise-linear segments, clipping to the limits, resampling."""

from __future__ import annotations

import numpy as np
import pytest

from synpipe.core.align import resample
from synpipe.core.generate import (
    clip_to_limits,
    key_frames,
    minimum_jerk,
    piecewise_linear,
    support_distance,
    timed_segments,
)


def test_piecewise_linear_passes_through_every_point() -> None:
    P = np.array([[0.0, 0.0], [1.0, 2.0], [3.0, -1.0]])
    path = piecewise_linear(P, 4)
    assert path.shape == (9, 2)
    np.testing.assert_allclose(path[[0, 4, 8]], P)
    np.testing.assert_allclose(path[2], [0.5, 1.0])  # halfway along the first segment
    np.testing.assert_allclose(np.diff(path[:5], axis=0), np.tile([[0.25, 0.5]], (4, 1)))
    with pytest.raises(ValueError, match="expected at least 2 points"):
        piecewise_linear(P[:1], 4)


def test_clip_reports_the_frames_it_changed() -> None:
    x = np.array([[0.0, 0.5], [2.0, 0.5], [0.0, -3.0]])
    out, hit = clip_to_limits(x, np.array([-1.0, -np.inf]), np.array([1.0, np.inf]))
    np.testing.assert_allclose(out, [[0.0, 0.5], [1.0, 0.5], [0.0, -3.0]])
    assert hit.tolist() == [False, True, False]


def test_resample_keeps_the_ends() -> None:
    x = np.stack([np.linspace(0, 1, 11), np.linspace(5, 3, 11)], axis=1)
    y = resample(x, 21)
    np.testing.assert_allclose(y[[0, -1]], x[[0, -1]])
    np.testing.assert_allclose(y[::2], x, atol=1e-12)


def test_minimum_jerk_starts_and_ends_at_rest() -> None:
    s = np.linspace(0.0, 1.0, 1001)
    y = minimum_jerk(s)
    assert y[0] == 0.0 and y[-1] == 1.0
    v = np.gradient(y, s)
    assert abs(v[0]) < 1e-5 and abs(v[-1]) < 1e-5
    assert np.all(np.diff(y) >= 0) and y[500] == pytest.approx(0.5)


def test_key_frames_are_segment_starts_and_the_last_end() -> None:
    t = np.arange(0.0, 1.01, 0.01)
    segs = [{"start_s": 0.0, "end_s": 0.3}, {"start_s": 0.31, "end_s": 0.7}, {"start_s": 0.71, "end_s": 1.0}]
    assert key_frames(t, segs).tolist() == [0, 31, 71, 100]
    with pytest.raises(ValueError, match="at least one segment"):
        key_frames(t, [])


def test_timed_segments_pass_the_keys_at_rest_with_one_point_per_frame() -> None:
    t = np.linspace(0.0, 2.0, 201)
    keys = np.array([0, 80, 200])
    pts = np.array([[0.0, 0.0], [1.0, 2.0], [-1.0, 0.5]])
    out = timed_segments(t, keys, lambda i, s: pts[i] + s[:, None] * (pts[i + 1] - pts[i]))
    assert out.shape == (201, 2)
    np.testing.assert_allclose(out[keys], pts, atol=1e-12)
    speed = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert speed[0] < 1e-3 * speed.max() and speed[79] < 1e-2 * speed.max()  # at rest at a key


def test_support_distance_is_in_units_of_the_codes_radius() -> None:
    """Codes on a 5 x 5 unit grid (RMS radius 2): a path through the codes is 0 away (0.5 / 2 with
    the midpoints), one through the cells' centres √0.5 / 2, one that leaves the grid by 5 along an
    axis 5 / 2; scaling everything leaves it unchanged."""
    g = np.arange(5.0)
    codes = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)
    assert np.sqrt(np.mean(np.sum((codes - codes.mean(0)) ** 2, axis=1))) == pytest.approx(2.0)
    along = np.stack([np.linspace(0, 4, 9), np.zeros(9)], axis=1)  # codes and the midpoints between
    assert support_distance(along[::2], codes) == pytest.approx(0.0)
    assert support_distance(along, codes) == pytest.approx(0.25)
    centres = np.stack([np.linspace(0.5, 3.5, 4), np.full(4, 0.5)], axis=1)
    assert support_distance(centres, codes) == pytest.approx(np.sqrt(0.5) / 2)
    out = np.stack([np.linspace(2, 9, 8), np.full(8, 2.0)], axis=1)
    assert support_distance(out, codes) == pytest.approx(2.5)
    assert support_distance(out * 3, codes * 3) == pytest.approx(2.5)
    with pytest.raises(ValueError, match="two distinct codes"):
        support_distance(along, np.zeros((4, 2)))
    with pytest.raises(ValueError, match="expected a path"):
        support_distance(along[:, :1], codes)
