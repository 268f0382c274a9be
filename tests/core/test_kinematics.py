"""Rigid palm-frame fit, points in frames, quaternions, and the elbow angle of seed 004 eq. 9."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from synpipe.core.kinematics import (
    angle_between,
    check_marker_layout,
    elbow_angle_from_directions,
    matrix_from_quaternion,
    palm_frame_from_markers,
    points_from_frame,
    points_in_frame,
    quaternion_from_matrix,
    quaternion_norm_error,
)
from synpipe.errors import CalibrationError

LAYOUT = np.array([[0.03, 0.02, 0.02], [0.03, -0.02, 0.02], [-0.03, -0.02, 0.02],
                   [-0.03, 0.02, 0.02], [0.0, 0.0, 0.03]])


def random_pose(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    R = Rotation.random(n, random_state=int(rng.integers(1 << 31))).as_matrix()
    return R, rng.uniform(-1.0, 1.0, size=(n, 3))


def assert_rotation(R: np.ndarray) -> None:
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


# --------------------------------------------------------------------------------------------
# rigid fit


def test_rigid_fit_exact_without_noise() -> None:
    rng = np.random.default_rng(0)
    R, p = random_pose(rng, 200)
    markers = points_from_frame(np.broadcast_to(LAYOUT, (200, 5, 3)), R, p)
    R_hat, p_hat, rms = palm_frame_from_markers(markers, LAYOUT)
    np.testing.assert_allclose(R_hat, R, atol=1e-12)
    np.testing.assert_allclose(p_hat, p, atol=1e-12)
    np.testing.assert_allclose(rms, 0.0, atol=1e-12)
    assert_rotation(R_hat)


@pytest.mark.parametrize("noise", [1e-4, 1.5e-3])
def test_rigid_fit_round_trip_with_noise(noise: float) -> None:
    # random rotation + translation + Gaussian marker noise (1.5 mm: the Kinect precision seed
    # 003 section 2.1 reports) are recovered; fingertips come back in the palm frame
    rng = np.random.default_rng(1)
    n = 500
    R, p = random_pose(rng, n)
    markers = (points_from_frame(np.broadcast_to(LAYOUT, (n, 5, 3)), R, p)
               + rng.normal(scale=noise, size=(n, 5, 3)))
    tips_palm = rng.uniform(-0.1, 0.1, size=(n, 5, 3))
    tips = points_from_frame(tips_palm, R, p)
    R_hat, p_hat, rms = palm_frame_from_markers(markers, LAYOUT)
    assert_rotation(R_hat)
    ang = np.linalg.norm(Rotation.from_matrix(R_hat @ np.swapaxes(R, 1, 2)).as_rotvec(), axis=1)
    # rotation error ~ noise / panel radius (~0.03 m); translation ~ noise / sqrt(5)
    assert np.median(ang) < 2 * noise / 0.03
    assert np.median(np.linalg.norm(p_hat - p, axis=1)) < 2 * noise
    # 15 coordinates, 6 pose parameters: E[rms^2] = (15 - 6) / 5 noise^2 (rms over 5 markers of
    # the 3-D distance)
    assert np.mean(rms**2) == pytest.approx(9 / 5 * noise**2, rel=0.1)
    err = np.linalg.norm(points_in_frame(tips, R_hat, p_hat) - tips_palm, axis=2)
    assert np.median(err) < 10 * noise


def test_rigid_fit_never_returns_a_reflection() -> None:
    # markers mirrored through a plane: the best proper rotation, det +1, with a large residual
    rng = np.random.default_rng(2)
    R, p = random_pose(rng, 50)
    mirrored = LAYOUT * np.array([1.0, -1.0, 1.0])
    markers = points_from_frame(np.broadcast_to(mirrored, (50, 5, 3)), R, p)
    R_hat, _, rms = palm_frame_from_markers(markers, LAYOUT)
    assert_rotation(R_hat)
    assert (rms > 0.005).all()


def test_rigid_fit_marks_frames_with_missing_markers() -> None:
    rng = np.random.default_rng(3)
    R, p = random_pose(rng, 4)
    markers = points_from_frame(np.broadcast_to(LAYOUT, (4, 5, 3)), R, p)
    markers[1, 2, 0] = np.nan
    R_hat, p_hat, rms = palm_frame_from_markers(markers, LAYOUT)
    assert np.isnan(R_hat[1]).all() and np.isnan(p_hat[1]).all() and np.isnan(rms[1])
    np.testing.assert_allclose(R_hat[[0, 2, 3]], R[[0, 2, 3]], atol=1e-12)
    all_missing = palm_frame_from_markers(np.full((2, 5, 3), np.nan), LAYOUT)
    assert all(np.isnan(a).all() for a in all_missing)


def test_rigid_fit_single_frame_and_other_marker_counts() -> None:
    rng = np.random.default_rng(4)
    R, p = random_pose(rng, 1)
    layout = rng.normal(size=(7, 3))
    R_hat, p_hat, _ = palm_frame_from_markers(points_from_frame(layout, R[0], p[0]), layout)
    np.testing.assert_allclose(R_hat[0], R[0], atol=1e-12)
    np.testing.assert_allclose(p_hat[0], p[0], atol=1e-12)


def test_rigid_fit_shape_errors() -> None:
    with pytest.raises(ValueError, match=r"expected markers of shape \(n_frames, 5, 3\)"):
        palm_frame_from_markers(np.zeros((3, 4, 3)), LAYOUT)


@pytest.mark.parametrize(("layout", "match"), [
    (np.zeros((2, 3)), r"expected a marker layout of shape \(n_markers >= 3, 3\), got \(2, 3\)"),
    (np.zeros((5, 2)), r"expected a marker layout of shape .* got \(5, 2\)"),
    (np.array([[0, 0, 0], [1, 0, 0], [np.nan, 0, 0]]), r"expected finite .* marker 3"),
    (np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2], [3, 3, 3.0]]), r"not all on one line"),
    (np.ones((5, 3)), r"not all on one line"),
])
def test_check_marker_layout_errors(layout: np.ndarray, match: str) -> None:
    with pytest.raises(CalibrationError, match=match):
        check_marker_layout(layout)


# --------------------------------------------------------------------------------------------
# points in frames


def test_points_in_and_from_frame_are_inverse() -> None:
    rng = np.random.default_rng(5)
    R, p = random_pose(rng, 10)
    x = rng.normal(size=(10, 5, 3))
    np.testing.assert_allclose(points_from_frame(points_in_frame(x, R, p), R, p), x, atol=1e-12)
    # one point per frame, shape (n, 3)
    np.testing.assert_allclose(points_in_frame(x[:, 0], R, p), points_in_frame(x, R, p)[:, 0])
    # one pose for all points
    np.testing.assert_allclose(points_in_frame(x[0], R[0], p[0]),
                               points_in_frame(x[:1], R[:1], p[:1])[0])
    np.testing.assert_allclose(points_in_frame(x[0, 0], R[0], p[0]), R[0].T @ (x[0, 0] - p[0]))


def test_points_in_frame_known_answer() -> None:
    # palm frame rotated 90 degrees about z and moved to (1, 0, 0): camera point (1, 2, 0) is
    # 2 along the palm's x axis (which points along camera y)
    Rz = np.array([[[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]])
    out = points_in_frame(np.array([[[1.0, 2.0, 0.0]]]), Rz, np.array([[1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(out, [[[2.0, 0.0, 0.0]]], atol=1e-15)


def test_points_in_frame_shape_errors() -> None:
    with pytest.raises(ValueError, match=r"expected R of shape"):
        points_in_frame(np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"expected points of shape"):
        points_in_frame(np.zeros((2, 4)), np.zeros((2, 3, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"expected points for"):
        points_in_frame(np.zeros((3, 5, 3)), np.zeros((2, 3, 3)), np.zeros((2, 3)))


# --------------------------------------------------------------------------------------------
# elbow angle, seed 004 eq. (9): theta = arccos(v_a . v_f / (|v_a| |v_f|)), v_a the arm and
# v_f the forearm direction


def test_elbow_straight_arm_is_zero() -> None:
    # arm and forearm point the same way: v_a . v_f = |v_a| |v_f|, arccos(1) = 0
    s, e, w = np.array([0.0, 0, 0]), np.array([0.0, 0, -0.3]), np.array([0.0, 0, -0.55])
    assert elbow_angle_from_directions(s, e, w) == 0.0


@pytest.mark.parametrize(("wrist", "expected"), [
    ([0.25, 0.0, -0.3], np.pi / 2),  # forearm at a right angle
    ([0.0, 0.0, -0.05], np.pi),  # folded back onto the upper arm
    ([0.25, 0.0, -0.3 - 0.25], np.pi / 4),  # 45 degrees
    ([0.25 * np.sin(2.0), 0.0, -0.3 - 0.25 * np.cos(2.0)], 2.0),
])
def test_elbow_known_answers(wrist: list[float], expected: float) -> None:
    got = elbow_angle_from_directions(np.zeros(3), np.array([0.0, 0, -0.3]), np.array(wrist))
    assert got == pytest.approx(expected, abs=1e-12)


def test_elbow_matches_eq9_literally_and_is_invariant() -> None:
    rng = np.random.default_rng(6)
    s, e, w = (rng.normal(size=(1000, 3)) for _ in range(3))
    va, vf = e - s, w - e
    eq9 = np.arccos(np.sum(va * vf, axis=1)
                    / (np.linalg.norm(va, axis=1) * np.linalg.norm(vf, axis=1)))
    got = elbow_angle_from_directions(s, e, w)
    np.testing.assert_allclose(got, eq9, atol=1e-7)
    R, p = random_pose(rng, 1)
    moved = [x @ R[0].T * 3.0 + p[0] for x in (s, e, w)]
    np.testing.assert_allclose(elbow_angle_from_directions(*moved), got, atol=1e-9)


def test_elbow_missing_or_degenerate_is_nan() -> None:
    s, e = np.zeros((3, 3)), np.tile([0.0, 0, -0.3], (3, 1))
    w = np.array([[0.0, 0, -0.5], [np.nan, 0, 0], [0.0, 0, -0.3]])  # ok, missing, w == e
    got = elbow_angle_from_directions(s, e, w)
    assert got[0] == 0.0 and np.isnan(got[1]) and np.isnan(got[2])


def test_angle_between_is_precise_near_zero_and_pi() -> None:
    # arccos loses half the digits near 0; arctan2(|u x v|, u.v) does not
    for true in (1e-9, np.pi - 1e-9):
        u = np.array([1.0, 0, 0])
        v = np.array([np.cos(true), np.sin(true), 0])
        assert angle_between(u, v) == pytest.approx(true, rel=1e-6, abs=1e-15)
    with pytest.raises(ValueError, match=r"expected directions of shape"):
        angle_between(np.zeros(2), np.zeros(3))


# --------------------------------------------------------------------------------------------
# quaternions (w, x, y, z)


def test_quaternion_known_answer() -> None:
    c = np.sqrt(0.5)
    np.testing.assert_allclose(matrix_from_quaternion([c, 0, 0, c]),
                               [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(matrix_from_quaternion([1, 0, 0, 0]), np.eye(3))


def test_quaternions_agree_with_scipy_and_round_trip() -> None:
    rots = Rotation.random(300, random_state=7)
    q = rots.as_quat(scalar_first=True)
    np.testing.assert_allclose(matrix_from_quaternion(q), rots.as_matrix(), atol=1e-12)
    back = quaternion_from_matrix(rots.as_matrix())
    q_pos = np.where(q[:, :1] < 0, -q, q)
    np.testing.assert_allclose(back, q_pos, atol=1e-12)
    # 180 degree turns, where the trace method fails
    half = Rotation.from_rotvec(np.pi * np.eye(3)).as_matrix()
    np.testing.assert_allclose(matrix_from_quaternion(quaternion_from_matrix(half)), half,
                               atol=1e-12)


def test_quaternion_norm_error_and_shape_errors() -> None:
    q = np.array([[1, 0, 0, 0], [1.1, 0, 0, 0], [0, 0, 0, 0]])
    np.testing.assert_allclose(quaternion_norm_error(q), np.array([0.0, 0.1, 1.0]), atol=1e-15)
    with pytest.raises(ValueError, match=r"expected quaternions of shape"):
        matrix_from_quaternion(np.zeros(3))
    with pytest.raises(ValueError, match=r"expected rotation matrices of shape"):
        quaternion_from_matrix(np.zeros((2, 3)))
