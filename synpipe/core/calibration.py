"""Linear two-point calibration of glove sensors (pure, no I/O).

A two-point calibration gives, per sensor ``k``, two reference joint angles and the
raw counts the sensor read at them: ``points[k] = (angle1, raw1, angle2, raw2)``
(the row layout of the asr ``.cal`` files, see :func:`synpipe.io.glove.read_two_point_cal`).

Parametrisation
---------------
The map from raw counts to joint angles is affine per sensor::

    angle = gain * raw + offset          # gain in rad/count, offset in rad

``gain = (angle2 - angle1) / (raw2 - raw1)`` and ``offset = angle1 - gain * raw1``, i.e.
``offset`` is the angle the sensor would report at count 0.  This form (rather than
``gain * (raw - raw0)``) also covers an unused sensor whose two points share one angle:
its gain is 0 and it reports that constant angle whatever the count.

Two points with equal counts but different angles define no map; that is a
:class:`~synpipe.errors.CalibrationError`.
"""

from __future__ import annotations

import numpy as np

from synpipe.errors import CalibrationError


def check_two_point(points: np.ndarray) -> np.ndarray:
    """Validate a two-point calibration table.

    Parameters
    ----------
    points : array_like, shape (n_sensors, 4)
        Rows ``(angle1, raw1, angle2, raw2)``; angles in rad, raw values in counts.

    Returns
    -------
    points : ndarray, shape (n_sensors, 4), float64

    Raises
    ------
    CalibrationError
        If the shape is wrong, a value is not finite, or a sensor has two points with
        the same count but different angles.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 4:
        raise CalibrationError(
            f"expected calibration points of shape (n_sensors, 4), got {p.shape}"
        )
    bad = ~np.isfinite(p)
    if bad.any():
        k, j = (int(x) for x in np.argwhere(bad)[0])
        raise CalibrationError(f"sensor {k}: expected finite calibration values, got {p[k, j]}")
    degenerate = (p[:, 1] == p[:, 3]) & (p[:, 0] != p[:, 2])
    if degenerate.any():
        k = int(np.argmax(degenerate))
        raise CalibrationError(
            f"sensor {k}: expected two different raw counts for two different angles, got "
            f"raw {p[k, 1]:g} at both {p[k, 0]:g} rad and {p[k, 2]:g} rad"
        )
    return p


def linear_maps_from_two_point(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-sensor affine maps ``angle = gain * raw + offset`` from two-point calibrations.

    Parameters
    ----------
    points : array_like, shape (n_sensors, 4)
        Rows ``(angle1, raw1, angle2, raw2)``; angles in rad, raw values in counts.

    Returns
    -------
    gain : ndarray, shape (n_sensors,)
        rad per count; 0 for a sensor whose two reference angles are equal.
    offset : ndarray, shape (n_sensors,)
        rad, the angle at count 0.

    Raises
    ------
    CalibrationError
        Naming the sensor index whose two points have equal counts and different angles.
    """
    p = check_two_point(points)
    a1, r1, a2, r2 = p.T
    same_angle = a1 == a2
    dr = np.where(same_angle, 1.0, r2 - r1)
    gain = np.where(same_angle, 0.0, (a2 - a1) / dr)
    offset = a1 - gain * r1
    return gain, offset


def joint_angles_from_raw(raw: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Joint angles from raw glove counts with a linear two-point calibration.

    Parameters
    ----------
    raw : array_like, shape (n_frames, n_sensors)
        Raw sensor counts.
    points : array_like, shape (n_sensors, 4)
        Rows ``(angle1, raw1, angle2, raw2)``; angles in rad, raw values in counts.

    Returns
    -------
    angles : ndarray, shape (n_frames, n_sensors)
        Joint angles in rad.  At ``raw == raw1`` a sensor reads ``angle1`` and at
        ``raw == raw2`` it reads ``angle2`` (up to rounding of the last bit).

    Raises
    ------
    CalibrationError
        If the number of sensors of ``raw`` and ``points`` differ, or the calibration
        is degenerate (see :func:`linear_maps_from_two_point`).
    """
    r = np.asarray(raw, dtype=np.float64)
    gain, offset = linear_maps_from_two_point(points)
    if r.ndim != 2 or r.shape[1] != gain.shape[0]:
        raise CalibrationError(
            f"expected raw counts of shape (n_frames, {gain.shape[0]}) to match the "
            f"calibration's {gain.shape[0]} sensors, got {r.shape}"
        )
    return r * gain + offset
