"""Known answers of every calibration kind: two-point, piecewise-linear, gain/offset, coupled."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from synpipe.core.calibration import (
    apply_steps,
    calibration_kind,
    check_calibration,
    check_sensor_count,
    coupling_step,
    joint_angles_from_gain_offset,
    joint_angles_from_piecewise_linear,
    joint_angles_from_raw,
    ltaquet_abduction_steps,
    sensor_count_range,
)
from synpipe.errors import CalibrationError

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
LTAQUET = REAL / "cyberglove" / "ltaquet"
needs_ltaquet = pytest.mark.skipif(
    not (LTAQUET / "Brian_indiv.mat").is_file(),
    reason=f"real ltaquet CyberGlove files not present at {LTAQUET} (../shared is only beside "
           "CI and developer checkouts)")

ABDUCTION = [7, 11, 15, 19]
LINEAR = [k for k in range(22) if k not in ABDUCTION]


def random_two_point(rng: np.random.Generator, n: int = 22) -> np.ndarray:
    a1 = rng.uniform(-0.5, 0.5, n)
    a2 = a1 + rng.uniform(0.3, 1.5, n) * rng.choice([-1.0, 1.0], n)
    r1 = rng.integers(0, 120, n).astype(float)
    r2 = r1 + rng.integers(20, 130, n)
    return np.column_stack([a1, r1, a2, r2])


def brian() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    from scipy.io import loadmat

    cal = loadmat(str(LTAQUET / "Brian_C_right_cal.mat"))
    rec = loadmat(str(LTAQUET / "Brian_indiv.mat"))
    return (cal["gains"].ravel(), cal["offsets"].ravel(), rec["rawData"], rec["angles"])


def brian_calibration(gains: np.ndarray, offsets: np.ndarray) -> dict:
    base = {"kind": "gain_offset", "gains": gains.tolist(), "offsets": offsets.tolist(),
            "raw_divisor": 16, "min_sensors": 22}
    return {"kind": "coupled", "base": base, "steps": ltaquet_abduction_steps(gains, offsets)}


# ------------------------------------------------------- Brian known answer (headline)


@needs_ltaquet
def test_brian_per_sensor_linear_map_is_exact_on_18_sensors() -> None:
    """``angles[:,k] = -gains[k] * (floor(rawData[:,k]/16) - offsets[k])``: max error 0 on
    the 18 sensors other than 7, 11, 15, 19; on those four the per-sensor map is off by
    0.402756, 22.478388, 0.062100 and 0.189929 rad (measured), because they are coupled."""
    g, o, raw, angles = brian()
    q = joint_angles_from_gain_offset(raw, g, o, raw_divisor=16, min_sensors=22)
    err = np.abs(q - angles).max(axis=0)
    assert (err[LINEAR] == 0.0).all()
    np.testing.assert_allclose(err[ABDUCTION], [0.402756, 22.478388, 0.062100, 0.189929],
                               atol=5e-7)


@needs_ltaquet
def test_brian_coupled_model_reproduces_all_22_sensors_exactly() -> None:
    """Headline known answer: with ``Brian_C_right_cal.mat`` and ``ltaquet_abduction_steps``
    the raw counts of ``Brian_indiv.mat`` give its stored ``angles`` bit for bit: max abs
    error 0.0 on all 22 sensors, the four abduction sensors included.  The model
    (0-based slots, L_k the per-sensor map, w = gains[11]):
    a = round(round(floor(raw_11/16) - offsets[11]) * gains[7]) (int16, = 0 here),
    m = -(L_15 + a) * w, q_7 = a + m, q_11 = m, q_15 = L_15 + m, q_19 = L_19 + q_15,
    q_0 = min(L_0, 0.5).  Residuals: 0, 0, 0, 0 rad on sensors 7, 11, 15, 19."""
    g, o, raw, angles = brian()
    q = joint_angles_from_raw(raw, brian_calibration(g, o))
    assert q.shape == angles.shape
    assert np.abs(q - angles).max() == 0.0
    assert np.array_equal(q, angles)


@needs_ltaquet
def test_brian_index_term_must_be_int16_rounded() -> None:
    """Without MATLAB's int16 rounding the index term is not 0 and slots 7 and 11 are off
    by 0.322 and 0.105 rad: the rounding is what the data demand."""
    g, o, raw, angles = brian()
    steps = ltaquet_abduction_steps(g, o)
    r8 = np.floor(raw[:, 11] / 16.0)
    a = (r8 - o[11]) * g[7]  # what a double-precision implementation would compute
    base = joint_angles_from_gain_offset(raw, g, o, raw_divisor=16, min_sensors=22)
    base[:, 7] = a
    q = apply_steps(base, steps[1:], raw=raw)
    assert np.abs(q[:, 7] - angles[:, 7]).max() == pytest.approx(0.32211, abs=1e-4)
    assert np.abs(q[:, 11] - angles[:, 11]).max() == pytest.approx(0.10532, abs=1e-4)


@needs_ltaquet
def test_brian_abduction_is_not_a_flexion_coupling() -> None:
    """Least squares of each stored abduction angle on all 22 per-sensor maps plus a
    constant: only L_15 and L_19 enter (coefficients -w, -w, 1-w and (1-w, 1)), residual
    < 1e-14; no flexion sensor has a coefficient above 1e-12."""
    g, o, raw, angles = brian()
    lin = joint_angles_from_gain_offset(raw, g, o, raw_divisor=16, min_sensors=22)
    x = np.column_stack([lin, np.ones(len(lin))])
    w = g[11]
    want = {7: {15: -w}, 11: {15: -w}, 15: {15: 1 - w}, 19: {15: 1 - w, 19: 1.0}}
    for k, terms in want.items():
        coef, *_ = np.linalg.lstsq(x, angles[:, k], rcond=None)
        assert np.abs(x @ coef - angles[:, k]).max() < 1e-14
        expected = np.zeros(23)
        for j, c in terms.items():
            expected[j] = c
        # columns 6 (a constant raw sensor) and 16 (gain 0) are not identifiable
        keep = [j for j in range(23) if j not in (6, 16, 22)]
        np.testing.assert_allclose(coef[keep], expected[keep], atol=1e-12)


# ----------------------------------------------------------------- two-point


def test_two_point_three_spellings_agree() -> None:
    p = random_two_point(np.random.default_rng(0))
    raw = np.random.default_rng(1).uniform(0, 255, (7, 22))
    a = joint_angles_from_raw(raw, p)
    b = joint_angles_from_raw(raw, {"points": p.tolist()})
    c = joint_angles_from_raw(raw, {"kind": "two_point", "points": p.tolist()})
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    assert calibration_kind(p) == "two_point" and calibration_kind({"points": []}) == "two_point"


# ----------------------------------------------------------- piecewise linear


def test_piecewise_linear_knots_between_and_beyond() -> None:
    knots = [[[0.2, 0.0], [0.6, 1.0], [1.0, 1.2]], [[0.9, 0.0], [0.1, -0.8]]]  # second unsorted
    raw = np.array([[0.2, 0.9], [0.6, 0.1], [1.0, 0.5], [0.4, 1.3], [0.0, -0.3], [1.5, 0.5]])
    q = joint_angles_from_piecewise_linear(raw, knots)
    np.testing.assert_allclose(q[:, 0], [0.0, 1.0, 1.2, 0.5, -0.5, 1.45], atol=1e-15)
    np.testing.assert_allclose(q[:, 1], [0.0, -0.8, -0.4, 0.4, -1.2, -0.4], atol=1e-15)
    same = joint_angles_from_raw(raw * 254, {"kind": "piecewise_linear", "knots": knots,
                                             "raw_divisor": 254})
    np.testing.assert_allclose(same, q, atol=1e-15)


def test_two_knots_equal_two_point() -> None:
    p = random_two_point(np.random.default_rng(2))
    knots = [[[r1, a1], [r2, a2]] for a1, r1, a2, r2 in p.tolist()]
    raw = np.random.default_rng(3).uniform(-50, 300, (11, 22))
    np.testing.assert_allclose(joint_angles_from_raw(raw, {"kind": "piecewise_linear",
                                                           "knots": knots}),
                               joint_angles_from_raw(raw, p), atol=1e-12)


@pytest.mark.parametrize(("knots", "match"), [
    ([[[0.1, 0.0]]], r"sensor 0: expected at least two knots"),
    ([[[0.1, 0.0], [0.5, 1.0]], [[0.3, 0.0], [0.3, 1.0]]], r"sensor 1: expected knots at distinct"),
    ([[[0.1, 0.0], [0.5, float("nan")]]], r"sensor 0: expected finite knots"),
    ([[[0.1, 0.0, 3.0], [0.5, 1.0, 3.0]]], r"sensor 0: expected at least two knots"),
    ([[["a", 0.0], [0.5, 1.0]]], r"sensor 0: expected knots"),
    ([], r"expected knots for at least one sensor"),
    ("knots", r"expected knots as a list per sensor"),
])
def test_piecewise_errors(knots: object, match: str) -> None:
    with pytest.raises(CalibrationError, match=match):
        joint_angles_from_raw(np.zeros((2, 1)), {"kind": "piecewise_linear", "knots": knots})


def test_piecewise_bad_divisor() -> None:
    with pytest.raises(CalibrationError, match=r"expected a positive raw_divisor, got 0"):
        check_calibration({"kind": "piecewise_linear", "knots": [[[0, 0], [1, 1]]],
                           "raw_divisor": 0})


# ---------------------------------------------------------------- gain/offset


def test_gain_offset_formula_and_prefix() -> None:
    g = [0.01, 0.02, 0.03]
    o = [100.0, 50.5, 0.0]
    raw = np.array([[1600, 808, 15], [1615, 824, 16], [0, 0, 4095]])
    q = joint_angles_from_gain_offset(raw, g, o, raw_divisor=16)
    # floor(808/16) = 50, floor(824/16) = 51: the divided count is floored first
    np.testing.assert_allclose(q, [[0.0, 0.01, -0.0], [0.0, -0.01, -0.03],
                                   [1.0, 1.01, -7.65]], atol=1e-15)
    cal = {"kind": "gain_offset", "gains": g, "offsets": o, "raw_divisor": 16, "min_sensors": 2}
    assert sensor_count_range(cal) == (2, 3)
    np.testing.assert_array_equal(joint_angles_from_raw(raw[:, :2], cal), q[:, :2])
    with pytest.raises(CalibrationError, match=r"shape \(n_frames, 2\.\.3\).*got \(3, 1\)"):
        joint_angles_from_raw(raw[:, :1], cal)


@pytest.mark.parametrize(("cal", "match"), [
    ({"kind": "gain_offset", "gains": [1.0, 2.0], "offsets": [1.0]},
     r"expected as many offsets as gains \(2\), got 1"),
    ({"kind": "gain_offset", "gains": [1.0, float("inf")], "offsets": [1.0, 1.0]},
     r"sensor 1: expected finite gains"),
    ({"kind": "gain_offset", "gains": [1.0], "offsets": [1.0], "raw_divisor": -16},
     r"expected a positive raw_divisor"),
    ({"kind": "gain_offset", "gains": [1.0], "offsets": [1.0], "min_sensors": 3},
     r"expected min_sensors between 1 and 1, got 3"),
    ({"kind": "gain_offset", "gains": [], "offsets": []}, r"expected gains as a non-empty list"),
    ({"kind": "gain_offset", "gains": "x", "offsets": [1.0]}, r"expected gains as a list"),
    ({"kind": "gain_offset", "gains": [1.0]}, r"expected key 'offsets'"),
])
def test_gain_offset_errors(cal: dict, match: str) -> None:
    with pytest.raises(CalibrationError, match=match):
        check_calibration(cal)


# -------------------------------------------------------------------- coupled


def test_thumb_mcp_cross_coupling_3x3_known_answer() -> None:
    """Sensors 0, 1, 3 each read a mix of the thumb's three DoF, s = C q (seed 002,
    III-A); a coupled calibration with M = C^-1 recovers q; the other sensors are
    untouched."""
    rng = np.random.default_rng(4)
    p = random_two_point(rng)
    gain = (p[:, 2] - p[:, 0]) / (p[:, 3] - p[:, 1])
    offset = p[:, 0] - gain * p[:, 1]
    c = np.array([[1.0, 0.15, -0.1], [0.2, 1.0, 0.05], [-0.1, 0.3, 1.0]])
    q_true = rng.uniform(-0.5, 1.0, (40, 22))
    s = q_true.copy()
    thumb = [0, 1, 3]
    s[:, thumb] = q_true[:, thumb] @ c.T
    raw = (s - offset) / gain
    cal = {"kind": "coupled", "base": {"kind": "two_point", "points": p.tolist()},
           "steps": [coupling_step(thumb, thumb, np.linalg.inv(c))]}
    q = joint_angles_from_raw(raw, json.loads(json.dumps(cal)))
    np.testing.assert_allclose(q, q_true, atol=1e-12)


def test_abduction_on_neighbouring_flexion_add_step() -> None:
    rng = np.random.default_rng(5)
    q_true = rng.uniform(-0.3, 1.2, (25, 22))
    measured = q_true.copy()
    measured[:, 10] = q_true[:, 10] + 0.2 * q_true[:, 4] - 0.1 * q_true[:, 7]  # crosstalk
    points = np.column_stack([np.zeros(22), np.zeros(22), np.ones(22), np.ones(22)])
    cal = {"kind": "coupled", "base": {"points": points.tolist()},
           "steps": [coupling_step([10], [4, 7], [[-0.2, 0.1]], mode="add")]}
    np.testing.assert_allclose(joint_angles_from_raw(measured, cal), q_true, atol=1e-14)


def test_steps_are_sequential_and_rows_simultaneous() -> None:
    q = np.array([[1.0, 2.0, 3.0]])
    swap = {"op": "linear", "rows": [0, 1], "cols": [1, 0], "matrix": [[1, 0], [0, 1]],
            "mode": "replace"}
    np.testing.assert_array_equal(apply_steps(q, [swap]), [[2.0, 1.0, 3.0]])
    chain = [{"op": "linear", "rows": [1], "cols": [0], "matrix": [[1.0]], "mode": "add"},
             {"op": "linear", "rows": [2], "cols": [1], "matrix": [[1.0]], "mode": "add"}]
    np.testing.assert_array_equal(apply_steps(q, chain), [[1.0, 3.0, 6.0]])
    clip = {"op": "clip", "rows": [0, 2], "lo": [1.5, None], "hi": [None, 2.5]}
    np.testing.assert_array_equal(apply_steps(q, [clip]), [[1.5, 2.0, 2.5]])
    np.testing.assert_array_equal(q, [[1.0, 2.0, 3.0]])  # input untouched


def test_int16_step_rounds_half_away_from_zero() -> None:
    # floor(raw/16) - 10.5 is rounded first (0.5 -> 1, -0.5 -> -1), then times 0.5 rounded
    raw = np.array([[16 * 11.0], [16 * 10.0], [16 * 13.0], [16 * 9.0], [16 * 16.0]])
    step = {"op": "int16_gain_offset", "row": 0, "col": 0, "gain": 0.5, "offset": 10.5,
            "raw_divisor": 16}
    q = apply_steps(np.zeros((5, 1)), [step], raw=raw)
    # 0.5->1 *0.5 = 0.5 -> 1 ; -0.5->-1 -> -0.5 -> -1 ; 2.5->3 -> 1.5 -> 2 ; -1.5->-2 -> -1 ;
    # 5.5 -> 6 -> 3
    np.testing.assert_array_equal(q[:, 0], [1.0, -1.0, 2.0, -1.0, 3.0])
    with pytest.raises(CalibrationError, match=r"step 0: expected the raw values"):
        apply_steps(np.zeros((1, 1)), [step])


def test_ltaquet_steps_on_synthetic_counts() -> None:
    """The equations of ltaquet_abduction_steps evaluated by hand on random 12-bit counts."""
    rng = np.random.default_rng(6)
    g = rng.uniform(0.005, 0.02, 24)
    g[11] = 0.25
    g[7] = 0.004
    o = rng.uniform(60, 160, 24)
    raw = rng.integers(0, 4096, (200, 23))
    cal = {"kind": "coupled", "base": {"kind": "gain_offset", "gains": g.tolist(),
                                       "offsets": o.tolist(), "raw_divisor": 16,
                                       "min_sensors": 22},
           "steps": ltaquet_abduction_steps(g, o)}
    q = joint_angles_from_raw(raw, cal)
    r8 = np.floor(raw / 16.0)
    lin = (r8 - o[:23]) * -g[:23]
    d = r8[:, 11] - o[11]
    a = np.sign(d) * np.floor(np.abs(d) + 0.5) * g[7]
    a = np.sign(a) * np.floor(np.abs(a) + 0.5)
    m = -(lin[:, 15] + a) * g[11]
    want = lin.copy()
    want[:, 7] = a + m
    want[:, 11] = m
    want[:, 15] = lin[:, 15] + m
    want[:, 19] = lin[:, 19] + want[:, 15]
    want[:, 0] = np.minimum(lin[:, 0], 0.5)
    assert (a != 0).any()  # large counts reach the int16 term
    np.testing.assert_allclose(q, want, atol=1e-15)
    assert sensor_count_range(cal) == (22, 24)


@pytest.mark.parametrize(("step", "match"), [
    ({"op": "rotate"}, r"step 0: expected a step with op among linear, clip"),
    ("linear", r"step 0: expected a step with op"),
    ({"op": "linear", "rows": [0], "cols": [1], "matrix": [[1, 2]], "mode": "add"},
     r"step 0: expected a finite matrix of shape \(1, 1\)"),
    ({"op": "linear", "rows": [0], "cols": [1], "matrix": [[1]], "mode": "mul"},
     r"step 0: expected mode 'replace' or 'add', got 'mul'"),
    ({"op": "linear", "rows": [], "cols": [1], "matrix": [[1]], "mode": "add"},
     r"step 0: expected non-empty lists of sensor indices"),
    ({"op": "linear", "rows": [0, 0], "cols": [1], "matrix": [[1], [1]], "mode": "add"},
     r"step 0: expected distinct rows"),
    ({"op": "linear", "rows": [-1], "cols": [1], "matrix": [[1]], "mode": "add"},
     r"step 0: expected non-empty lists of sensor indices"),
    ({"op": "clip", "rows": [0], "lo": [None], "hi": [float("nan")]},
     r"step 0: expected hi as 1 finite numbers or nulls"),
    ({"op": "clip", "rows": "0", "lo": [None], "hi": [None]}, r"step 0: expected a non-empty list"),
    ({"op": "int16_gain_offset", "row": 0, "col": 1, "gain": "x", "offset": 1,
      "raw_divisor": 16}, r"step 0: expected a finite number as gain"),
    ({"op": "int16_gain_offset", "row": 0, "col": None, "gain": 1, "offset": 1,
      "raw_divisor": 16}, r"step 0: expected sensor indices row and col"),
    ({"op": "linear", "rows": [0], "cols": [5], "matrix": [[1]], "mode": "add"},
     r"expected coupling steps within the base's 3 sensors, got sensor index 5"),
])
def test_coupled_step_errors(step: object, match: str) -> None:
    cal = {"kind": "coupled", "base": {"kind": "gain_offset", "gains": [1, 1, 1],
                                       "offsets": [0, 0, 0]}, "steps": [step]}
    with pytest.raises(CalibrationError, match=match):
        joint_angles_from_raw(np.zeros((2, 3)), cal)


def test_apply_steps_index_beyond_raw() -> None:
    step = {"op": "linear", "rows": [0], "cols": [4], "matrix": [[1]], "mode": "add"}
    with pytest.raises(CalibrationError, match=r"step 0: expected sensor indices below 3, got 4"):
        apply_steps(np.zeros((1, 3)), [step])


@pytest.mark.parametrize(("cal", "match"), [
    ({"kind": "coupled", "base": [1, 2], "steps": []}, r"expected the base of a coupled"),
    ({"kind": "coupled", "base": {"kind": "coupled", "base": {}, "steps": []}, "steps": []},
     r"expected a per-sensor base calibration, got a coupled one"),
    ({"kind": "coupled", "base": {"points": [[0, 0, 1, 1]]}, "steps": {}},
     r"expected the steps of a coupled calibration as a list"),
    ({"kind": "coupled", "steps": []}, r"expected key 'base' in a coupled calibration"),
    ({"kind": "spline"}, r"expected a calibration kind among two_point, .*got 'spline'"),
    ({"gains": [1.0]}, r"expected a calibration with a 'kind'"),
    ({"kind": "two_point"}, r"expected key 'points' in a two_point calibration, got keys kind"),
    ({"kind": "gain_offset", "gains": [[1.0, 2.0], [3.0]], "offsets": [1.0]},
     r"expected gains as a list of numbers"),
])
def test_calibration_structure_errors(cal: dict, match: str) -> None:
    with pytest.raises(CalibrationError, match=match):
        joint_angles_from_raw(np.zeros((1, 1)), cal)


# --------------------------------------------------------------- sensor counts


def test_sensor_count_names_both_files_and_counts() -> None:
    cal = {"kind": "two_point", "points": random_two_point(np.random.default_rng(7)).tolist(),
           "file": "s01_right.cal"}
    check_sensor_count(cal, 22, log="a.csv")
    with pytest.raises(CalibrationError, match=r"^rec\.csv: expected 22 sensor columns to match "
                       r"calibration s01_right\.cal \(22 sensors\), got 18 in rec\.csv$"):
        check_sensor_count(cal, 18, log="rec.csv")
    go = {"kind": "gain_offset", "gains": [0.01] * 24, "offsets": [0.0] * 24, "min_sensors": 22,
          "file": "x_cal.mat"}
    check_sensor_count(go, 23, log="a")
    with pytest.raises(CalibrationError, match=r"expected 22 to 24 sensor columns to match "
                       r"calibration x_cal\.mat \(24 sensors\), got 25 in b\.txt"):
        check_sensor_count(go, 25, log="b.txt")


def test_check_calibration_fills_kind_and_is_json() -> None:
    p = random_two_point(np.random.default_rng(8))
    out = check_calibration(p)
    assert out["kind"] == "two_point" and json.loads(json.dumps(out)) == out
    assert check_calibration({"points": p.tolist()})["kind"] == "two_point"
