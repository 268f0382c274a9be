"""Savitzky-Golay velocities, dropped-frame filling and the split."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from synpipe.core.derive import fill_dropped_frames, nominal_rate, velocities_from_angles
from synpipe.core.split import split_recordings
from synpipe.errors import DataError


def test_velocity_of_cubic_is_exact() -> None:
    t = np.arange(200) / 100.0
    q = np.stack([t**3 - t, 0.5 * t**2], axis=1)
    qd = velocities_from_angles(q, rate_hz=100.0, window=21, polyorder=3)
    np.testing.assert_allclose(qd, np.stack([3 * t**2 - 1, t], axis=1), atol=1e-9)


def test_too_short_for_window() -> None:
    with pytest.raises(DataError, match="expected at least 21 frames .* got 20"):
        velocities_from_angles(np.zeros((20, 2)), rate_hz=100.0, where="r.xml")


def test_fill_dropped_frames() -> None:
    t = np.arange(10) / 100.0
    q = np.stack([t, 2 * t], axis=1)
    keep = np.array([0, 1, 2, 5, 6, 7, 8, 9])
    tu, qu, n = fill_dropped_frames(t[keep], q[keep], rate_hz=100.0, max_gap=3)
    assert n == 2
    np.testing.assert_allclose(tu, t, atol=1e-12)
    np.testing.assert_allclose(qu, q, atol=1e-12)
    with pytest.raises(DataError, match="expected at most 1 dropped frames in a row, got 2"):
        fill_dropped_frames(t[keep], q[keep], rate_hz=100.0, max_gap=1, where="r.xml")


def test_split_ratios_groups_and_determinism() -> None:
    ids = [f"r{i:03d}" for i in range(40)]
    groups = ["a" if i < 20 else "b" for i in range(40)]
    s1 = split_recordings(ids, groups, (2, 1, 1), seed=3)
    assert s1 == split_recordings(ids, groups, (2, 1, 1), seed=3)
    assert s1 != split_recordings(ids, groups, (2, 1, 1), seed=4)
    assert set(s1) == set(ids)  # every recording in exactly one split
    for g in "ab":
        c = Counter(s1[i] for i, gg in zip(ids, groups, strict=True) if gg == g)
        assert c == {"train": 10, "val": 5, "test": 5}


def test_split_small_groups_get_train_and_test() -> None:
    s = split_recordings(["a", "b", "c"], None, (2, 1, 1), seed=0)
    assert set(s.values()) >= {"train", "test"}
    with pytest.raises(DataError, match="at least 2 recordings"):
        split_recordings(["a"], None)


@pytest.mark.parametrize("group_size", [2, 3, 6, 7])
@pytest.mark.parametrize("n_groups", [1, 5, 13, 20, 84])
def test_split_overall_ratio_with_small_groups(group_size: int, n_groups: int) -> None:
    ids = [f"r{i:04d}" for i in range(group_size * n_groups)]
    groups = [f"g{i // group_size}" for i in range(len(ids))]
    s = split_recordings(ids, groups, (2, 1, 1), seed=1)
    c = Counter(s.values())
    n = len(ids)
    if group_size >= 3:  # a test recording in every group is guaranteed; check the ratio
        assert abs(c["train"] - n / 2) <= max(1, 0.1 * n)
        assert abs(c["test"] - n / 4) <= max(1, 0.1 * n)
    for g in set(groups):
        mine = Counter(s[i] for i, gg in zip(ids, groups, strict=True) if gg == g)
        assert mine["train"] >= 1
        if group_size >= 3:
            assert mine["test"] >= 1
    if group_size == 2 and n_groups >= 4:
        assert c["test"] >= n_groups // 4  # not all of a pair's second slot goes to val


def test_split_588_in_groups_of_7() -> None:
    ids = [f"r{i:03d}" for i in range(588)]
    groups = [f"g{i // 7}" for i in range(588)]
    c = Counter(split_recordings(ids, groups, (2, 1, 1), seed=0).values())
    assert c == {"train": 294, "val": 147, "test": 147}


@pytest.mark.parametrize("rate", [60.0, 62.5, 90.0, 100.0, 120.0])
def test_nominal_rate_from_ms_rounded_stamps_with_drops(rate: float) -> None:
    t = np.round(np.arange(400) / rate, 3)
    keep = np.ones(400, bool)
    keep[[50, 51, 200, 333]] = False
    est = nominal_rate(t[keep])
    assert est == pytest.approx(rate, rel=2e-4)
    q = np.zeros((keep.sum(), 1))
    tu, _, n = fill_dropped_frames(t[keep], q, rate_hz=est, max_gap=3)
    assert n == 4 and tu.shape[0] == 400
