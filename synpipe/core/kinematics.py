"""Rigid frames from markers, points in frames, quaternions and the elbow angle (pure, no I/O).

Conventions
-----------
- A frame is given by its pose in the measuring (camera, world) frame: ``R`` rotates frame
  coordinates into camera coordinates and ``p`` is the frame origin in camera coordinates, so
  a point with frame coordinates ``x_f`` is at ``R @ x_f + p`` in the camera frame.
- Quaternions are scalar first, ``(w, x, y, z)``, the order of Xsens MVNX.
- Lengths keep the unit of the input (metres in synpipe); angles are radians.

Seed 004 (Ficuciello et al., "Human Cognition-Inspired Robotic Grasping"), section 2.1: the
fingertips are measured with respect to the palm frame, found from "a set of five reference
points on a rigid panel fixed to the back of the hand" (:func:`palm_frame_from_markers`,
:func:`points_in_frame`); section 2.4, eq. (9): the elbow angle is the angle between the arm
and forearm directions (:func:`elbow_angle_from_directions`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from synpipe.errors import CalibrationError

__all__ = [
    "angle_between",
    "check_marker_layout",
    "elbow_angle_from_directions",
    "matrix_from_quaternion",
    "palm_frame_from_markers",
    "points_from_frame",
    "points_in_frame",
    "quaternion_from_matrix",
    "quaternion_norm_error",
]


def check_marker_layout(layout: ArrayLike, *, tol: float = 1e-6) -> np.ndarray:
    """Validate a rigid marker layout (marker positions in the frame they define).

    Parameters
    ----------
    layout : array_like, shape (n_markers, 3)
        Marker positions in the body (palm) frame, at least 3 and not all on one line.
    tol : float
        Smallest accepted second singular value of the centred layout (same unit as
        ``layout``); below it the markers are (nearly) collinear and leave the rotation about
        their line undetermined.

    Returns
    -------
    layout : ndarray, shape (n_markers, 3), float64

    Raises
    ------
    CalibrationError
        For a wrong shape, a non-finite value, or collinear markers.
    """
    a = np.asarray(layout, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] < 3:
        raise CalibrationError(f"expected a marker layout of shape (n_markers >= 3, 3), "
                               f"got {a.shape}")
    if not np.isfinite(a).all():
        k = int(np.argwhere(~np.isfinite(a))[0][0])
        raise CalibrationError(f"expected finite marker layout positions, got {a[k].tolist()} "
                               f"for marker {k + 1}")
    s = np.linalg.svd(a - a.mean(axis=0), compute_uv=False)
    if s[1] <= tol:
        raise CalibrationError("expected a marker layout with markers not all on one line, "
                               f"got second singular value {s[1]:.3g}")
    return a


def palm_frame_from_markers(markers: ArrayLike, layout: ArrayLike
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pose of a rigid body from measured markers with a known layout (Kabsch / Umeyama).

    Finds, per frame, the rotation ``R`` and translation ``p`` minimising
    ``sum_k || R @ layout[k] + p - markers[:, k] ||^2`` (rigid: no scaling), by the SVD of the
    cross-covariance of the centred point sets with the determinant correction that rules
    out reflections (Umeyama 1991, eq. 39-40 with c = 1).

    Parameters
    ----------
    markers : ndarray, shape (n_frames, n_markers, 3)
        Measured marker positions in the camera frame (seed 004 section 2.1: the five
        reference points of the panel on the back of the hand).
    layout : ndarray, shape (n_markers, 3)
        The same markers in the palm frame (see :func:`check_marker_layout`).

    Returns
    -------
    R : ndarray, shape (n_frames, 3, 3)
        Palm frame orientation in the camera frame (palm -> camera coordinates).
    p : ndarray, shape (n_frames, 3)
        Palm frame origin in the camera frame.
    rms : ndarray, shape (n_frames,)
        Root mean square distance between the fitted and measured markers.

    Frames with a non-finite marker get NaN in all three outputs.
    """
    layout = check_marker_layout(layout)
    m = np.asarray(markers, dtype=np.float64)
    if m.ndim == 2:
        m = m[None]
    if m.ndim != 3 or m.shape[1:] != layout.shape:
        raise ValueError(f"expected markers of shape (n_frames, {layout.shape[0]}, 3), "
                         f"got {np.shape(markers)}")
    n = m.shape[0]
    R = np.full((n, 3, 3), np.nan)
    p = np.full((n, 3), np.nan)
    rms = np.full(n, np.nan)
    ok = np.isfinite(m).all(axis=(1, 2))
    if not ok.any():
        return R, p, rms
    mk = m[ok]
    lc = layout.mean(axis=0)
    mc = mk.mean(axis=1)
    a = layout - lc  # (k, 3)
    b = mk - mc[:, None, :]  # (n, k, 3)
    h = np.einsum("ki,nkj->nij", a, b)  # cross-covariance sum_k a_k b_k^T
    u, _, vt = np.linalg.svd(h)
    v = np.swapaxes(vt, 1, 2)
    d = np.sign(np.linalg.det(v @ np.swapaxes(u, 1, 2)))
    d[d == 0] = 1.0
    fix = np.ones((mk.shape[0], 3))
    fix[:, 2] = d
    rot = (v * fix[:, None, :]) @ np.swapaxes(u, 1, 2)
    trans = mc - np.einsum("nij,j->ni", rot, lc)
    fitted = np.einsum("nij,kj->nki", rot, layout) + trans[:, None, :]
    R[ok] = rot
    p[ok] = trans
    rms[ok] = np.sqrt(np.mean(np.sum((fitted - mk) ** 2, axis=2), axis=1))
    return R, p, rms


def _frame_args(points: ArrayLike, R: ArrayLike, p: ArrayLike
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    x = np.asarray(points, dtype=np.float64)
    r = np.asarray(R, dtype=np.float64)
    t = np.asarray(p, dtype=np.float64)
    if r.shape[-2:] != (3, 3) or t.shape[-1:] != (3,) or r.shape[:-2] != t.shape[:-1]:
        raise ValueError(f"expected R of shape (..., 3, 3) and p of shape (..., 3), got "
                         f"{r.shape} and {t.shape}")
    if x.shape[-1:] != (3,):
        raise ValueError(f"expected points of shape (..., 3), got {x.shape}")
    if r.ndim == 2:  # one pose for all points
        return (x[None] if x.ndim == 1 else x), r, t, x.ndim == 1
    # points (n, k, 3) with one pose per frame (n, 3, 3), or points (n, 3) with poses (n, 3, 3)
    single = x.ndim == r.ndim - 1
    if single:
        x = x[..., None, :]
    if x.shape[:-2] != r.shape[:-2]:
        raise ValueError(f"expected points for {r.shape[:-2]} poses, got shape {np.shape(points)}")
    return x, r, t, single


def points_in_frame(points: ArrayLike, R: ArrayLike, p: ArrayLike) -> np.ndarray:
    """Camera-frame points expressed in a moving frame: ``R^T (x - p)``.

    Parameters
    ----------
    points : ndarray, shape (n_frames, n_points, 3) or (n_frames, 3)
        Positions in the camera frame (e.g. the five fingertips).
    R : ndarray, shape (n_frames, 3, 3)
    p : ndarray, shape (n_frames, 3)
        Pose of the frame, as returned by :func:`palm_frame_from_markers`.

    Returns
    -------
    ndarray, same shape as ``points``
        Coordinates in the frame (seed 004 section 2.1: fingertips with respect to the palm).
    """
    x, r, t, single = _frame_args(points, R, p)
    out = np.einsum("...ji,...kj->...ki", r, x - t[..., None, :])
    return out[..., 0, :] if single else out


def points_from_frame(points: ArrayLike, R: ArrayLike, p: ArrayLike) -> np.ndarray:
    """Frame coordinates back in the camera frame: ``R x + p`` (inverse of :func:`points_in_frame`).

    Parameters
    ----------
    points : ndarray, shape (n_frames, n_points, 3) or (n_frames, 3)
        Coordinates in the frame.
    R : ndarray, shape (n_frames, 3, 3)
    p : ndarray, shape (n_frames, 3)

    Returns
    -------
    ndarray, same shape as ``points``
    """
    x, r, t, single = _frame_args(points, R, p)
    out = np.einsum("...ij,...kj->...ki", r, x) + t[..., None, :]
    return out[..., 0, :] if single else out


def angle_between(u: ArrayLike, v: ArrayLike) -> np.ndarray:
    """Angle in rad between two directions, ``arccos(u.v / (|u| |v|))``, in [0, pi].

    Evaluated as ``arctan2(|u x v|, u.v)``, the same value without the loss of precision of
    ``arccos`` near 0 and pi.  NaN where either vector is zero or not finite.

    Parameters
    ----------
    u, v : ndarray, shape (..., 3)

    Returns
    -------
    ndarray, shape (...)
    """
    a = np.asarray(u, dtype=np.float64)
    b = np.asarray(v, dtype=np.float64)
    if a.shape[-1:] != (3,) or b.shape[-1:] != (3,):
        raise ValueError(f"expected directions of shape (..., 3), got {a.shape} and {b.shape}")
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    dot = np.sum(a * b, axis=-1)
    ang = np.arctan2(cross, dot)
    degenerate = (np.linalg.norm(a, axis=-1) == 0) | (np.linalg.norm(b, axis=-1) == 0)
    return np.where(degenerate, np.nan, ang)


def elbow_angle_from_directions(shoulder: ArrayLike, elbow: ArrayLike,
                                wrist: ArrayLike) -> np.ndarray:
    """Elbow angle in rad from the arm and forearm directions (seed 004, eq. 9).

    ``theta_elbow = arccos(v_a . v_f / (|v_a| |v_f|))`` with the arm direction
    ``v_a = elbow - shoulder`` and the forearm direction ``v_f = wrist - elbow``.  Both point
    away from the trunk, so a straight (fully extended) arm gives 0 and the angle grows with
    flexion: pi / 2 with the forearm at a right angle to the upper arm.

    Parameters
    ----------
    shoulder, elbow, wrist : ndarray, shape (..., 3)
        Joint positions (any common unit), e.g. Kinect v2 ShoulderLeft/ElbowLeft/WristLeft or
        the origins of the Xsens UpperArm/ForeArm/Hand segments.

    Returns
    -------
    ndarray, shape (...)
        In [0, pi]; NaN where a position is missing (NaN) or two coincide.
    """
    s = np.asarray(shoulder, dtype=np.float64)
    e = np.asarray(elbow, dtype=np.float64)
    w = np.asarray(wrist, dtype=np.float64)
    return angle_between(e - s, w - e)


def quaternion_norm_error(q: ArrayLike) -> np.ndarray:
    """``| ||q|| - 1 |`` of quaternions, shape (..., 4) -> (...)."""
    return np.abs(np.linalg.norm(np.asarray(q, dtype=np.float64), axis=-1) - 1.0)


def matrix_from_quaternion(q: ArrayLike) -> np.ndarray:
    """Rotation matrices of unit quaternions ``(w, x, y, z)``.

    Parameters
    ----------
    q : ndarray, shape (..., 4)
        Normalised on the way (the matrix of ``q / |q|``).

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``R`` such that ``R @ v`` rotates ``v`` by ``q`` (``q v q*``).
    """
    a = np.asarray(q, dtype=np.float64)
    if a.shape[-1:] != (4,):
        raise ValueError(f"expected quaternions of shape (..., 4), got {a.shape}")
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    w, x, y, z = (a[..., i] for i in range(4))
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def quaternion_from_matrix(R: ArrayLike) -> np.ndarray:
    """Unit quaternions ``(w, x, y, z)`` with ``w >= 0`` of rotation matrices (..., 3, 3)."""
    m = np.asarray(R, dtype=np.float64)
    if m.shape[-2:] != (3, 3):
        raise ValueError(f"expected rotation matrices of shape (..., 3, 3), got {m.shape}")
    # the symmetric 4x4 matrix whose top eigenvector is q (Bar-Itzhack 2000): robust for
    # every rotation, including 180 degrees
    m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
    m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
    m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
    k = np.stack([
        np.stack([m00 + m11 + m22, m21 - m12, m02 - m20, m10 - m01], axis=-1),
        np.stack([m21 - m12, m00 - m11 - m22, m01 + m10, m02 + m20], axis=-1),
        np.stack([m02 - m20, m01 + m10, m11 - m00 - m22, m12 + m21], axis=-1),
        np.stack([m10 - m01, m02 + m20, m12 + m21, m22 - m00 - m11], axis=-1),
    ], axis=-2) / 3.0
    _, vecs = np.linalg.eigh(k)
    q = vecs[..., :, -1]
    return np.where(q[..., :1] < 0, -q, q)
