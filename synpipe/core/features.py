"""Frame matrices that the synergy models are fitted on."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from synpipe.errors import DataError
from synpipe.recording import Recording

POSTURE = "posture"
POSTURE_VELOCITY = "posture_velocity"


def feature_names(joint_names: Sequence[str], features: str) -> list[str]:
    names = list(joint_names)
    if features == POSTURE_VELOCITY:
        names += [f"{n}.vel" for n in joint_names]
    return names


def feature_units(joint_names: Sequence[str], features: str, units: str = "rad") -> list[str]:
    return [units] * len(joint_names) + ([f"{units}/s"] * len(joint_names)
                                         if features == POSTURE_VELOCITY else [])


def frames_from_recording(rec: Recording, features: str) -> np.ndarray:
    """Feature rows of one recording, shape (n_frames, n_joints) or (n_frames, 2 n_joints)."""
    if features == POSTURE:
        return rec.measured
    if rec.velocities is None:
        if rec.n_frames == 1:
            raise DataError(f"{rec.id}: expected a motion for posture_velocity features, got a static "
                             "posture (one frame, no velocity); use features: posture")
        raise DataError(f"{rec.id}: expected velocities (derive stage), got none")
    return np.hstack([rec.measured, rec.velocities])


def stack_frames(recs: Sequence[Recording], features: str) -> np.ndarray:
    """All frames of ``recs`` pooled, written into one preallocated array.

    Frames with a value that was not measured (NaN: an untracked Kinect joint, and
    the Savitzky-Golay window around it for velocities) are left out; use
    :func:`count_unmeasured` to report how many.
    """
    if not recs:
        raise DataError("expected at least one recording, got none")
    n = sum(r.n_frames for r in recs)
    width = recs[0].n_joints * (2 if features == POSTURE_VELOCITY else 1)
    out = np.empty((n, width), dtype=np.float64)
    i = 0
    for r in recs:
        out[i: i + r.n_frames] = frames_from_recording(r, features)
        i += r.n_frames
    ok = np.isfinite(out).all(axis=1)
    return out if ok.all() else out[ok]


def count_unmeasured(recs: Sequence[Recording], features: str) -> int:
    """Frames :func:`stack_frames` leaves out because a value was not measured."""
    return sum(int((~np.isfinite(frames_from_recording(r, features)).all(axis=1)).sum())
               for r in recs)


def grasp_posture(time: np.ndarray, values: np.ndarray,
                  segments: Sequence[Mapping[str, Any]] | None = None) -> np.ndarray | None:
    """The grasp posture of a grasp recording, shape (n_joints,): the last fully measured frame of
    its first segment labelled as a grasp (a label containing ``grasp``, e.g. an ltaquet log's
    ``.grasp``, whose later frames open the hand again), else its last fully measured frame (a
    recording that ends in the grasp, as the demo corpus's do).  None without a measured frame.
    """
    v = np.asarray(values, dtype=np.float64)
    ok = np.all(np.isfinite(v), axis=1)
    t = np.asarray(time, dtype=np.float64)
    for s in segments or ():
        if "grasp" in str(s.get("label", "")).lower() and "start_s" in s and "end_s" in s:
            inside = ok & (t >= float(s["start_s"]) - 1e-9) & (t <= float(s["end_s"]) + 1e-9)
            if inside.any():
                return v[np.flatnonzero(inside)[-1]]
    return v[np.flatnonzero(ok)[-1]] if ok.any() else None


def most_closed(postures: np.ndarray) -> int:
    """Index of the most closed of ``postures`` (n, n_joints): the one with the largest mean joint
    angle (flexion is positive on a glove, and its flexion sensors outnumber the abduction ones)."""
    P = np.asarray(postures, dtype=np.float64)
    if P.ndim != 2 or P.shape[0] < 1:
        raise DataError(f"expected postures of shape (n, n_joints) with n >= 1, got {P.shape}")
    return int(np.argmax(P.mean(axis=1)))
