"""Frame matrices that the synergy models are fitted on."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from synpipe.errors import StageError
from synpipe.recording import Recording

POSTURE = "posture"
POSTURE_VELOCITY = "posture_velocity"


def feature_names(joint_names: Sequence[str], features: str) -> list[str]:
    names = list(joint_names)
    if features == POSTURE_VELOCITY:
        names += [f"{n}.vel" for n in joint_names]
    return names


def feature_units(joint_names: Sequence[str], features: str) -> list[str]:
    return ["rad"] * len(joint_names) + (["rad/s"] * len(joint_names)
                                         if features == POSTURE_VELOCITY else [])


def frames_from_recording(rec: Recording, features: str) -> np.ndarray:
    """Feature rows of one recording, shape (n_frames, n_joints) or (n_frames, 2 n_joints)."""
    if features == POSTURE:
        return rec.angles
    if rec.velocities is None:
        raise StageError(f"{rec.id}: expected velocities (derive stage), got none")
    return np.hstack([rec.angles, rec.velocities])


def stack_frames(recs: Sequence[Recording], features: str) -> np.ndarray:
    """All frames of ``recs`` pooled, written into one preallocated array."""
    if not recs:
        raise StageError("expected at least one recording, got none")
    n = sum(r.n_frames for r in recs)
    width = recs[0].n_joints * (2 if features == POSTURE_VELOCITY else 1)
    out = np.empty((n, width), dtype=np.float64)
    i = 0
    for r in recs:
        out[i: i + r.n_frames] = frames_from_recording(r, features)
        i += r.n_frames
    return out
