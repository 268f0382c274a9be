"""The one in-memory type every stage exchanges: :class:`Recording`."""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from synpipe.errors import FormatError


class Units(enum.StrEnum):
    """What the values of a recording are."""

    RAD = "rad"  # calibrated joint angles
    COUNTS = "counts"  # raw sensor counts (uncalibrated glove)
    M = "m"  # positions in metres (Kinect joints and fingertips)


def _jsonable(obj: Any) -> Any:
    """``obj`` with arrays as (dtype, shape, hash of the bytes), for :meth:`Recording.digest`."""
    if isinstance(obj, np.ndarray):
        import xxhash

        arr = np.ascontiguousarray(obj)
        return ["ndarray", arr.dtype.str, list(arr.shape), xxhash.xxh3_128_hexdigest(arr.tobytes())]
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return repr(obj)
    return obj if isinstance(obj, str | int | float | bool) or obj is None else repr(obj)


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
        Joint angles in rad (``units == Units.RAD``), positions in m (``Units.M``) or raw
        sensor counts (``Units.COUNTS``); :func:`check_plausible` says what each may hold.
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

    def digest(self) -> str:
        """A hash of everything the recording holds (arrays by their bytes, dtype and shape;
        metadata as canonical JSON): the key of a per-recording result in the cache."""
        import json

        import xxhash

        h = xxhash.xxh3_128()
        h.update(json.dumps([self.id, list(self.joint_names), self.units.value], ensure_ascii=False).encode())
        for a in (self.time, self.values, self.velocities):
            if a is None:
                h.update(b"none")
                continue
            arr = np.ascontiguousarray(a)
            h.update(f"{arr.dtype.str}{arr.shape}".encode())
            h.update(arr.tobytes())
        h.update(json.dumps(_jsonable(self.meta), sort_keys=True, ensure_ascii=False).encode())
        return h.hexdigest()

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


#: Largest |angle| in rad taken for an angle: 2 pi plus a margin for a joint that winds a
#: little past a full turn.  Beyond it the value is in degrees (or not an angle at all).
RAD_LIMIT = 2.0 * math.pi + 0.5

#: Largest |position| in m.  A Kinect sees bodies up to 8 m away (4.5 m specified); optical
#: and inertial motion-capture halls are under 50 m across; fingertip and segment positions
#: are within a few metres of the origin.  100 m is beyond every capture volume, yet small
#: enough to catch 1e308, an overflow, or a file in millimetres read as metres (a body 2.5 m
#: away is 2500 "m").
POSITION_LIMIT_M = 100.0

#: Largest raw sensor count.  CyberGlove ADCs are 8-bit (0..255: CyberGlove II, the demo's
#: glove CSVs and bags, 51..222) or 12-bit (0..4095: ltaquet ``Brian_indiv.mat`` rawData,
#: 4..4081); 65535, the widest (16-bit) word a driver reports, leaves room for drivers that
#: shift the ADC value up.  Counts are never negative.  Drivers that normalise counts to
#: 0..1 (the Shadow glove driver) are within the range too.
COUNT_MAX = 65535.0

# When an implausible value is close enough to the plausible range in another unit, the
# message names that unit (a hint, not a conversion): degrees for radians (|angle| up to
# RAD_LIMIT in degrees, 389, with a margin), millimetres for metres.
_DEG_HINT = 400.0
_MM_HINT = POSITION_LIMIT_M * 1000.0
_FILE_UNITS = {(Units.RAD, "deg"): math.degrees(1.0), (Units.M, "mm"): 1000.0}


def first_implausible(values: np.ndarray, joint_names: Sequence[str], units: Units, *,
                      file_unit: str | None = None,
                      allow_nan: bool = False) -> tuple[int, str, str] | None:
    """The first value that is not finite or not plausible in ``units``, or None.

    See :func:`check_plausible`, which raises with it; readers that word their errors
    otherwise (a measurement of a sensor, a line) use this directly.

    Returns
    -------
    (frame, expected, got) or None
        The 0-based frame index and the two halves of the message: ``expected`` e.g.
        ``"joint angles in rad (|angle| <= 6.78)"``, ``got`` e.g. ``"57.3 for LSx_joint
        (degrees?)"``.
    """
    v = np.asarray(values, dtype=np.float64)
    scale = 1.0
    if file_unit is not None:
        if (units, file_unit) not in _FILE_UNITS:
            raise ValueError(f"file_unit {file_unit!r} does not go with units {units.value}")
        scale = _FILE_UNITS[(units, file_unit)]
    finite = np.isfinite(v)
    bad = ~(finite | np.isnan(v)) if allow_nan else ~finite
    if bad.any():
        i, j = (int(x) for x in np.argwhere(bad)[0])
        return i, f"a finite value for {joint_names[j]}", f"{v[i, j]}"
    with np.errstate(invalid="ignore"):  # NaN compares False: accepted where allowed
        if units is Units.COUNTS:
            over = (v < 0.0) | (v > COUNT_MAX)
        else:
            over = np.abs(v) > (RAD_LIMIT if units is Units.RAD else POSITION_LIMIT_M) * scale
    if not over.any():
        return None
    i, j = (int(x) for x in np.argwhere(over)[0])
    x = float(v[i, j])
    got = f"{x:g} for {joint_names[j]}"
    if units is Units.COUNTS:
        return i, f"raw counts in 0..{COUNT_MAX:.0f}", got
    if units is Units.RAD:
        if file_unit == "deg":
            hint = " (converted to degrees twice?)" if abs(x) <= _DEG_HINT * scale else ""
            return i, f"joint angles in degrees (|angle| <= {RAD_LIMIT * scale:.0f})", got + hint
        hint = " (degrees?)" if abs(x) <= _DEG_HINT else ""
        return i, f"joint angles in rad (|angle| <= {RAD_LIMIT:.2f})", got + hint
    if file_unit == "mm":
        return i, f"positions in mm (|x| <= {POSITION_LIMIT_M * scale:.0f})", got
    hint = " (millimetres?)" if abs(x) <= _MM_HINT else ""
    return i, f"positions in m (|x| <= {POSITION_LIMIT_M:.0f})", got + hint


def check_plausible(values: np.ndarray, joint_names: Sequence[str], units: Units, *, where: str,
                    place: Callable[[int], str] | None = None, file_unit: str | None = None,
                    allow_nan: bool = False) -> None:
    """Reject values that are not finite or not plausible in ``units``.

    ``rad``: |angle| <= :data:`RAD_LIMIT` (beyond: degrees?).  ``m``: |position| <=
    :data:`POSITION_LIMIT_M` (beyond: millimetres?).  ``counts``: 0 <= count <=
    :data:`COUNT_MAX`.  One vectorised pass; only the first offending value is located.
    Every reader calls it (most through :func:`check_recording`), so that all formats refuse
    the same things with the same words.

    Parameters
    ----------
    values : ndarray, shape (n_frames, n_joints)
        The values as the reader is about to return them, or as the file holds them (see
        ``file_unit``).
    joint_names : sequence of str, length n_joints
        Names used in the message (the file's own column or joint names, preferably).
    units : Units
        What the values are.
    where : str
        The file, as the message starts.
    place : callable (frame index) -> str, optional
        The place of frame ``i`` in the message, e.g. ``lambda i: f"line {i + 2}"``; default
        ``frame i``.
    file_unit : {"deg", "mm"}, optional
        The values are still in the file's unit: degrees for ``rad``, millimetres for ``m``;
        the bound is converted and the message speaks in that unit.
    allow_nan : bool
        NaN marks an unmeasured value (Kinect joints that are not tracked) and is accepted;
        infinities never are.

    Raises
    ------
    FormatError
        ``<where>:<place>: expected <what>, got <value> for <joint>[ (<hint>)]``.
    """
    bad = first_implausible(values, joint_names, units, file_unit=file_unit, allow_nan=allow_nan)
    if bad is not None:
        i, expected, got = bad
        at = place(i) if place is not None else f"frame {i}"
        raise FormatError(f"{where}:{at}: expected {expected}, got {got}")


def check_recording(rec: Recording, *, where: str | None = None,
                    relative_time: bool = False) -> Recording:
    """Validate shapes, time stamps and values (finite and plausible in their units).

    Parameters
    ----------
    rec : Recording
    where : str, optional
        The file, as messages start; default ``meta["source_file"]``, else the id.
    relative_time : bool
        The format's times count from the start of the recording, so the first must not be
        negative (MMM ``Timestep``, MVNX ``time``).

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
    if relative_time and t[0] < 0:
        raise FormatError(f"{src}:frame 0: expected a time stamp >= 0 s (times are relative to "
                          f"the start), got {t[0]:g} s")
    dt = np.diff(t)
    if (dt <= 0).any():
        i = int(np.argmax(dt <= 0)) + 1
        raise FormatError(
            f"{src}:frame {i}: expected increasing time stamps, got {t[i]:g} s after {t[i - 1]:g} s"
        )
    check_plausible(v, rec.joint_names, rec.units, where=src)
    if rec.velocities is not None and np.shape(rec.velocities) != v.shape:
        raise FormatError(f"{src}: expected velocities of shape {v.shape}, "
                          f"got {np.shape(rec.velocities)}")
    return rec


def check_radians(values: np.ndarray, joint_names: Sequence[str], *, where: str,
                  limit: float = RAD_LIMIT) -> None:
    """Reject angles that are obviously in degrees (any |value| beyond ~2π).

    :func:`check_plausible` for rad without the finiteness check (NaN passes), kept for the
    callers that check finiteness themselves.

    Raises
    ------
    FormatError
        Naming the frame and joint of the first offending value.
    """
    v = np.asarray(values, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        over = np.abs(v) > limit
    if over.any():
        i, j = (int(x) for x in np.argwhere(over)[0])
        x = float(v[i, j])
        hint = " (degrees?)" if abs(x) <= _DEG_HINT else ""
        raise FormatError(
            f"{where}:frame {i}: expected joint angles in rad (|angle| <= {limit:.2f}), got "
            f"{x:g} for {joint_names[j]}{hint}"
        )
