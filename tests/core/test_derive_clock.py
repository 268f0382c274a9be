"""The time base on a coarse clock: ltaquet CyberGlove logs (60 Hz stamped by the 15.6 ms
Windows timer) and synthetic clocks of known true rate, against fine stamps with real drops."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from synpipe.cli import app
from synpipe.core.derive import (
    clock_from_time,
    fill_dropped_frames,
    frame_index_from_time,
    nominal_rate,
)
from synpipe.errors import DataError

LT = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real" / "cyberglove" / "ltaquet"
LTAQUET_LOGS = sorted(p.name for p in LT.glob("*.txt") if "_annot" not in p.name) \
    if LT.is_dir() else []
needs_ltaquet = pytest.mark.skipif(not LTAQUET_LOGS, reason=f"real ltaquet logs not present at "
                                   f"{LT} (../shared is only beside CI and developer checkouts)")
WINDOWS_TICK = 1.0 / 64.0


def random_clock_stamps(rng: np.random.Generator, rate: float, tick: float, n: int, *,
                        rounding: float = 1e-3, mode: str = "floor") -> np.ndarray:
    """Frames at exactly ``rate`` stamped by a clock of ``tick`` (floor or round, random
    phase), the stamps then written rounded to ``rounding``; time since the first stamp."""
    true = rng.uniform(0, 1000 * tick) + np.arange(n) / rate
    stamps = (np.floor if mode == "floor" else np.round)(true / tick) * tick
    if rounding:
        stamps = np.round(stamps / rounding) * rounding
    return stamps - stamps[0]


def random_angles(rng: np.random.Generator, n: int, n_joints: int = 3) -> np.ndarray:
    return np.cumsum(rng.normal(0, 0.01, (n, n_joints)), axis=0)


CLOCKS = [  # true rate, tick, stamp rounding, quantisation: P / tick from 1.07 to 2.2
    (60.0, WINDOWS_TICK, 1e-3, "floor"),   # the ltaquet logs: 15/16 and 31/32 ms intervals
    (60.0, WINDOWS_TICK, 0.0, "floor"),
    (60.0, WINDOWS_TICK, 1e-3, "round"),
    (50.0, WINDOWS_TICK, 1e-3, "floor"),   # 1.28 ticks per frame
    (40.0, WINDOWS_TICK, 1e-3, "floor"),   # 1.6 ticks
    (30.0, WINDOWS_TICK, 1e-3, "floor"),   # 2.13 ticks: 2 or 3 ticks per interval
    (120.0, 0.005, 0.0, "floor"),          # a 5 ms clock under 120 Hz
    (45.0, 0.01, 1e-3, "round"),           # 2.22 ticks
]


@pytest.mark.parametrize(("rate", "tick", "rounding", "mode"), CLOCKS)
def test_coarse_clock_rate_and_no_filled_frames(rate: float, tick: float, rounding: float,
                                                mode: str) -> None:
    rng = np.random.default_rng(int(rate))
    t = random_clock_stamps(rng, rate, tick, 800, rounding=rounding, mode=mode)
    clock = clock_from_time(t)
    assert clock is not None and clock.tick == pytest.approx(tick, rel=2e-3)
    assert clock.multiple == int((1.0 / rate) // tick)
    est = nominal_rate(t)
    assert est == pytest.approx(rate, rel=1e-4)
    q = random_angles(rng, t.shape[0])
    tu, qu, n = fill_dropped_frames(t, q, rate_hz=est, max_gap=3)
    assert n == 0
    # jittered frames are re-timed onto the uniform grid, their values kept as measured
    np.testing.assert_allclose(tu, np.arange(t.shape[0]) / est, rtol=0, atol=1e-12)
    assert qu is q


@pytest.mark.parametrize(("rate", "tick", "rounding", "mode"), CLOCKS)
def test_coarse_clock_fills_only_real_gaps(rate: float, tick: float, rounding: float,
                                           mode: str) -> None:
    rng = np.random.default_rng(7)
    t_all = random_clock_stamps(rng, rate, tick, 900, rounding=rounding, mode=mode)
    q_all = random_angles(rng, t_all.shape[0])
    drop = np.zeros(900, bool)
    drop[[200, 201]] = True                 # 2, 3 and 5 frames missing in a row
    drop[400:403] = True
    drop[650:655] = True
    keep = np.flatnonzero(~drop)
    t, q = t_all[keep], q_all[keep]
    est = nominal_rate(t)
    assert est == pytest.approx(rate, rel=1e-4)
    np.testing.assert_array_equal(frame_index_from_time(t, est), keep)
    tu, qu, n = fill_dropped_frames(t, q, rate_hz=est, max_gap=5)
    assert n == 10 and tu.shape[0] == 900
    np.testing.assert_allclose(tu, np.arange(900) / est, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(qu[keep], q)  # measured frames untouched
    # a missing frame lies on the line between its grid neighbours
    np.testing.assert_allclose(qu[402], q_all[399] + (q_all[403] - q_all[399]) * 3 / 4)
    with pytest.raises(DataError, match="expected at most 4 dropped frames in a row, got 5"):
        fill_dropped_frames(t, q, rate_hz=est, max_gap=4, where="g.txt")


def test_fine_stamps_with_random_drops_are_not_a_clock() -> None:
    # 64 Hz with 12 single frames dropped at random: the long intervals have no regular
    # pattern, so they stay dropped frames and are filled, exactly as before
    rng = np.random.default_rng(3)
    t_all = np.arange(1200) / 64.0
    drop = np.sort(rng.choice(np.arange(10, 1190), 12, replace=False))
    drop = drop[np.diff(drop, prepend=-5) > 2]
    keep = np.setdiff1d(np.arange(1200), drop)
    t = t_all[keep]
    assert clock_from_time(t) is None
    assert nominal_rate(t) == pytest.approx(64.0, rel=1e-9)
    _, _, n = fill_dropped_frames(t, np.zeros((keep.size, 1)), rate_hz=64.0, max_gap=3)
    assert n == drop.size


@pytest.mark.parametrize("rate", [60.0, 90.0, 100.0, 120.0])
@pytest.mark.parametrize("n_drops", [0, 1, 3])
def test_ms_rounded_stamps_and_few_drops_are_not_a_clock(rate: float, n_drops: int) -> None:
    t = np.round(np.arange(300) / rate, 3)
    keep = np.setdiff1d(np.arange(300), [40, 150, 260][:n_drops])
    assert clock_from_time(t[keep]) is None


def test_rate_that_does_not_fit_the_clock() -> None:
    t = random_clock_stamps(np.random.default_rng(0), 60.0, WINDOWS_TICK, 2000)
    with pytest.raises(DataError, match=r"g.txt: expected time stamps within a 15\.6.. ms clock "
                                         r"tick of a 59\.5 Hz grid, got stamps spread .* ms "
                                         r"about it \(the clock's time stamps imply 60\.?\d* Hz\)"):
        fill_dropped_frames(t, np.zeros((2000, 1)), rate_hz=59.5, max_gap=3, where="g.txt")


# ------------------------------------------------------------- the real ltaquet logs


@needs_ltaquet
@pytest.mark.parametrize("name", LTAQUET_LOGS)
def test_real_ltaquet_log_through_derive(name: str) -> None:
    from synpipe.io.registry import read_any
    from synpipe.stages.derive import derive_recording

    (rec,) = read_any(LT / name)
    assert rec.meta["rate_hz"] == pytest.approx(60.0, rel=1e-3)
    out = derive_recording(rec, window=21, polyorder=3, max_gap=10)
    assert out.meta["n_filled_frames"] == 0
    assert out.n_frames == rec.n_frames
    np.testing.assert_array_equal(out.values, rec.values)
    np.testing.assert_allclose(np.diff(out.time), 1.0 / out.meta["rate_hz"], rtol=1e-6)


@needs_ltaquet
@pytest.mark.parametrize("name", LTAQUET_LOGS)
def test_real_ltaquet_log_through_inspect(name: str) -> None:
    r = CliRunner().invoke(app, ["inspect", str(LT / name)])
    assert r.exit_code == 0, r.output
    line = next(ln for ln in r.output.splitlines() if " frames, " in ln)
    rate = float(re.search(r"frames, ([\d.]+) Hz", line).group(1))  # type: ignore[union-attr]
    assert rate == pytest.approx(60.0, rel=1e-3)
    assert "no gaps" in line
