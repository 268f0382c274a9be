"""Known answers of the linear two-point glove calibration."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from synpipe.core.calibration import (
    check_two_point,
    joint_angles_from_raw,
    linear_maps_from_two_point,
)
from synpipe.errors import CalibrationError

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
ASR = REAL / "cyberglove" / "asr_cyberglove_lib"


def random_two_point(rng: np.random.Generator, n: int = 22) -> np.ndarray:
    a1 = rng.uniform(-0.5, 0.5, n)
    a2 = a1 + rng.uniform(0.3, 1.5, n) * rng.choice([-1.0, 1.0], n)
    r1 = rng.integers(0, 120, n).astype(float)
    r2 = r1 + rng.integers(20, 130, n)
    return np.column_stack([a1, r1, a2, r2])


def test_known_answer_asr_first_sensor() -> None:
    # right glove sensor 1 of asr_cyberglove_lib: 0.3 rad at 46, -0.5 rad at 164
    gain, offset = linear_maps_from_two_point([[0.3, 46.0, -0.5, 164.0]])
    assert gain[0] == pytest.approx(-0.8 / 118.0, rel=1e-15)
    assert offset[0] == pytest.approx(0.3 + 46.0 * 0.8 / 118.0, rel=1e-15)
    angles = joint_angles_from_raw([[46.0], [164.0], [105.0]], [[0.3, 46.0, -0.5, 164.0]])
    np.testing.assert_allclose(angles[:, 0], [0.3, -0.5, -0.1], rtol=0, atol=1e-15)


def test_two_points_reproduce() -> None:
    p = random_two_point(np.random.default_rng(1))
    angles = joint_angles_from_raw(np.vstack([p[:, 1], p[:, 3]]), p)
    np.testing.assert_allclose(angles[0], p[:, 0], rtol=0, atol=1e-14)
    np.testing.assert_allclose(angles[1], p[:, 2], rtol=0, atol=1e-14)


def test_linear_between_points() -> None:
    p = random_two_point(np.random.default_rng(2))
    w = np.linspace(-0.5, 1.5, 9)[:, None]
    raw = p[:, 1] + w * (p[:, 3] - p[:, 1])
    expected = p[:, 0] + w * (p[:, 2] - p[:, 0])
    np.testing.assert_allclose(joint_angles_from_raw(raw, p), expected, rtol=0, atol=1e-12)


def test_equal_angles_give_zero_gain() -> None:
    p = np.array([[0.0, 60.0, 0.0, 144.0], [0.25, 10.0, 0.25, 99.0]])
    gain, offset = linear_maps_from_two_point(p)
    np.testing.assert_array_equal(gain, [0.0, 0.0])
    np.testing.assert_array_equal(offset, [0.0, 0.25])
    angles = joint_angles_from_raw([[0.0, 0.0], [255.0, 255.0]], p)
    np.testing.assert_array_equal(angles, [[0.0, 0.25], [0.0, 0.25]])


def test_equal_raw_different_angles_names_sensor() -> None:
    p = random_two_point(np.random.default_rng(3))
    p[7, 3] = p[7, 1]
    with pytest.raises(CalibrationError, match=r"sensor 7: expected two different raw counts"):
        linear_maps_from_two_point(p)


def test_equal_raw_equal_angles_is_fine() -> None:
    gain, offset = linear_maps_from_two_point([[0.1, 50.0, 0.1, 50.0]])
    assert gain[0] == 0.0 and offset[0] == 0.1


@pytest.mark.parametrize("shape", [(22,), (22, 3), (2, 22, 4)])
def test_bad_shape(shape: tuple[int, ...]) -> None:
    with pytest.raises(CalibrationError, match=r"expected calibration points of shape"):
        check_two_point(np.zeros(shape))


def test_non_finite_point() -> None:
    p = random_two_point(np.random.default_rng(4))
    p[3, 2] = np.nan
    with pytest.raises(CalibrationError, match=r"sensor 3: expected finite calibration values"):
        linear_maps_from_two_point(p)


def test_raw_width_mismatch() -> None:
    p = random_two_point(np.random.default_rng(5))
    with pytest.raises(CalibrationError, match=r"expected raw counts of shape \(n_frames, 22\)"):
        joint_angles_from_raw(np.zeros((10, 21)), p)
    with pytest.raises(CalibrationError, match=r"got \(22,\)"):
        joint_angles_from_raw(np.zeros(22), p)


@pytest.mark.skipif(not ASR.is_dir(), reason=f"real glove calibrations not found at {ASR}")
@pytest.mark.parametrize("name", ["GloveCalibrationRight.cal", "GloveCalibrationLeft.cal"])
def test_real_asr_calibration(name: str) -> None:
    from synpipe.io.glove import read_two_point_cal

    p = read_two_point_cal(ASR / name)
    gain, _ = linear_maps_from_two_point(p)
    assert gain.shape == (22,)
    assert gain[11] == 0.0  # line 12: same angle at both points, an unused sensor
    used = np.abs(gain) > 0
    # flexion sensors: a few hundredths of a rad per 8-bit count at most
    assert (np.abs(gain[used]) < 0.05).all() and (np.abs(gain[used]) > 0.001).all()
    angles = joint_angles_from_raw(np.vstack([p[:, 1], p[:, 3]]), p)
    np.testing.assert_allclose(angles, np.vstack([p[:, 0], p[:, 2]]), rtol=0, atol=1e-14)
