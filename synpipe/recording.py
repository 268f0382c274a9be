"""The one in-memory type every stage exchanges: :class:`Recording`."""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from synpipe.errors import FormatError


class Units(enum.StrEnum):
    """What the values of a recording are."""

    RAD = "rad"  # calibrated joint angles
    COUNTS = "counts"  # raw sensor counts (uncalibrated glove)
    M = "m"  # positions in metres (Kinect joints and fingertips)


@dataclasses.dataclass(frozen=True, eq=False)
class Recording:
    """One recording of one subject.

    Parameters
    ----------
    id : str
        Identifier unique within a corpus (derived from the source file name).
    joint_names : tuple of str, length n_joints
        Names of the columns of ``values``.
    time : ndarray, shape (n_frames,)
        Time stamps in seconds, strictly increasing.
    values : ndarray, shape (n_frames, n_joints)
        Joint angles in rad (``units == Units.RAD``) or raw sensor counts
        (``units == Units.COUNTS``).
    units : Units
        Units of ``values``.
    velocities : ndarray, shape (n_frames, n_joints), optional
        Joint velocities in rad/s (set by the ``derive`` stage).
    meta : mapping
        Metadata, JSON-serialisable values or numeric ndarrays: ``subject``, ``task`` (or grasp type),
        ``object``, ``source_file``, ``source_format``, ``rate_hz`` and any
        format-specific extras (calibration, root trajectory, ...).
    """

    id: str
    joint_names: tuple[str, ...]
    time: np.ndarray
    values: np.ndarray
    units: Units = Units.RAD
    velocities: np.ndarray | None = None
    meta: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(self.values.shape[0])

    @property
    def n_joints(self) -> int:
        return int(self.values.shape[1])

    @property
    def angles(self) -> np.ndarray:
        """Joint angles in rad, shape (n_frames, n_joints)."""
        if self.units is not Units.RAD:
            raise FormatError(
                f"{self.meta.get('source_file', self.id)}: expected calibrated joint angles, "
                f"got raw {self.units.value}; run the calibrate stage first"
            )
        return self.values

    @property
    def measured(self) -> np.ndarray:
        """Calibrated values (angles in rad or positions in m), shape (n_frames, n_joints)."""
        if self.units is Units.COUNTS:
            raise FormatError(
                f"{self.meta.get('source_file', self.id)}: expected calibrated values, got raw "
                "counts; run the calibrate stage first (and set datasets.<name>.calibration if "
                "the recording names no calibration)"
            )
        return self.values

    @property
    def group(self) -> str:
        """The task or grasp type, used for stratified splits and per-group figures."""
        return group_of(self.meta)

    def replace(self, **changes: Any) -> Recording:
        return dataclasses.replace(self, **changes)


def group_of(meta: Mapping[str, Any]) -> str:
    """The task or grasp type recorded in a recording's metadata ('' if none)."""
    return str(meta.get("task", "") or "")


def check_recording(rec: Recording, *, where: str | None = None) -> Recording:
    """Validate shapes, finiteness and time stamps of a recording.

    Raises
    ------
    FormatError
        Naming the source file and the first offending frame.
    """
    src = where or str(rec.meta.get("source_file", rec.id))
    t = np.asarray(rec.time, dtype=np.float64)
    v = np.asarray(rec.values)
    if t.ndim != 1:
        raise FormatError(f"{src}: expected 1-D time stamps, got shape {t.shape}")
    if v.ndim != 2 or v.shape[0] != t.shape[0] or v.shape[1] != len(rec.joint_names):
        raise FormatError(
            f"{src}: expected values of shape ({t.shape[0]}, {len(rec.joint_names)}), "
            f"got {v.shape}"
        )
    if len(set(rec.joint_names)) != len(rec.joint_names):
        dup = [n for n in rec.joint_names if rec.joint_names.count(n) > 1][0]
        raise FormatError(f"{src}: expected unique joint names, got {dup!r} twice")
    if t.shape[0] == 0:
        raise FormatError(f"{src}: expected at least one frame, got none")
    bad_t = ~np.isfinite(t)
    if bad_t.any():
        raise FormatError(f"{src}:frame {int(np.argmax(bad_t))}: expected a finite time stamp, "
                          f"got {t[bad_t][0]}")
    dt = np.diff(t)
    if (dt <= 0).any():
        i = int(np.argmax(dt <= 0)) + 1
        raise FormatError(
            f"{src}:frame {i}: expected increasing time stamps, got {t[i]:g} s after {t[i - 1]:g} s"
        )
    bad = ~np.isfinite(v)
    if bad.any():
        i, j = (int(x) for x in np.argwhere(bad)[0])
        raise FormatError(
            f"{src}:frame {i}: expected a finite value for {rec.joint_names[j]}, got {v[i, j]}"
        )
    if rec.velocities is not None and np.shape(rec.velocities) != v.shape:
        raise FormatError(f"{src}: expected velocities of shape {v.shape}, "
                          f"got {np.shape(rec.velocities)}")
    return rec


def check_radians(values: np.ndarray, joint_names: Sequence[str], *, where: str,
                  limit: float = 2.0 * np.pi + 0.5) -> None:
    """Reject angles that are obviously in degrees (any |value| beyond ~2π).

    Raises
    ------
    FormatError
        Naming the frame and joint of the first offending value.
    """
    over = np.abs(values) > limit
    if over.any():
        i, j = (int(x) for x in np.argwhere(over)[0])
        raise FormatError(
            f"{where}:frame {i}: expected joint angles in rad (|angle| <= {limit:.2f}), got "
            f"{values[i, j]:g} for {joint_names[j]} (degrees?)"
        )
