"""Glove calibrations: raw sensor values to joint angles (pure, no I/O).

A calibration is a JSON-serialisable dict with a ``"kind"`` key, stored in
``Recording.meta["calibration"]`` and applied by :func:`joint_angles_from_raw`.
Angles are in rad; raw values are in whatever unit the calibration says (8-bit or
12-bit counts, or counts normalised to 0..1).  Sensor ``k`` is column ``k`` of the raw
values: calibrations map by position, never by name.

Kinds and their equations (``r`` the raw value of one sensor, ``q`` its angle)
------------------------------------------------------------------------------
``two_point``: ``{"points": [[angle1, raw1, angle2, raw2], ...]}``, one row per sensor
(seed 002, III-A: two reference angles per sensor).  The map is affine::

    q = gain * r + offset,   gain = (angle2 - angle1) / (raw2 - raw1),
                             offset = angle1 - gain * raw1

``offset`` is the angle at count 0.  This form (rather than ``gain * (r - r0)``) also
covers an unused sensor whose two points share one angle: its gain is 0 and it
reports that angle whatever the count.  Two points with equal counts but different
angles define no map.  A dict with ``"points"`` and no ``"kind"``, or a bare
``(n_sensors, 4)`` array, is a two-point calibration too (the original API).

``piecewise_linear``: ``{"knots": [[[raw, angle], ...], ...], "raw_divisor": 1.0}``,
per sensor at least two knots with distinct raw values (any order; sorted by raw).
With ``x = r / raw_divisor``: linear interpolation between neighbouring knots, and
beyond the first or last knot the first or last segment extended (extrapolation).

``gain_offset``: ``{"gains": [...], "offsets": [...], "raw_divisor": 16}``, the form of
the ltaquet ``*_cal.mat`` files::

    q = -gain * (floor(r / raw_divisor) - offset)

computed as ``(floor(r / d) - offset) * -gain``, the order of the MATLAB original, so that
results agree to the last bit.  ``raw_divisor = 16`` turns the 12-bit counts of a
CyberGlove record into the 8-bit units of the offsets (MATLAB ``bitshift(raw, -4)``).

``coupled``: ``{"base": <per-sensor calibration>, "steps": [step, ...]}``.  The base
gives per-sensor angles ``q``; the steps then change them in order, each step reading
the ``q`` left by the one before:

* ``{"op": "linear", "rows": R, "cols": C, "matrix": M, "mode": "replace" | "add"}``,
  ``M`` of shape (len(R), len(C)): ``q[R] = M @ q[C]`` (replace) or
  ``q[R] = q[R] + M @ q[C]`` (add).  The thumb's cross-coupled MCP DoF
  (seed 002, III-A) are one ``replace`` step with R = C = the three thumb sensors and
  ``M`` 3x3; an abduction sensor corrected for the flexion of its neighbouring fingers
  is an ``add`` step: ``q_abd = q_abd + c1 * q_flex1 + c2 * q_flex2``.  Products are
  summed in column order, skipping zero entries (no BLAS, so results are reproducible
  to the bit).
* ``{"op": "clip", "rows": R, "lo": [...], "hi": [...]}``: ``q[R]`` limited to
  ``[lo, hi]``; ``null`` for no limit.
* ``{"op": "int16_gain_offset", "row": i, "col": j, "gain": g, "offset": o,
  "raw_divisor": d}``: ``q[i] = round(round(floor(r_j / d) - o) * g)`` with MATLAB's
  rounding (half away from zero).  This is the ltaquet "index abduction" term, which
  its MATLAB code computes in int16 arithmetic (see :func:`ltaquet_abduction_steps`).

Common optional keys: ``"file"`` (where it was read from), ``"source_format"``,
``"joint_names"`` (names of the sensors, informational), ``"n_sensors"`` (the number of
entries) and ``"min_sensors"`` (for ``gain_offset``: a raw log may hold only the first
``min_sensors..n_sensors`` entries, as CyberGlove records of 22 or 23 of the 24 slots do).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, cast

import numpy as np

from synpipe.errors import CalibrationError

KINDS = ("two_point", "piecewise_linear", "gain_offset", "coupled")
STEP_OPS = ("linear", "clip", "int16_gain_offset")


# ------------------------------------------------------------------ two-point maps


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


def joint_angles_from_two_point(raw: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Joint angles from raw counts with a linear two-point calibration.

    Parameters
    ----------
    raw : array_like, shape (n_frames, n_sensors)
    points : array_like, shape (n_sensors, 4)
        Rows ``(angle1, raw1, angle2, raw2)``; angles in rad.

    Returns
    -------
    angles : ndarray, shape (n_frames, n_sensors)
        rad; ``angle1`` at ``raw1`` and ``angle2`` at ``raw2`` (up to the last bit).
    """
    gain, offset = linear_maps_from_two_point(points)
    r = _check_raw(raw, gain.shape[0], gain.shape[0])
    return r * gain + offset


# ---------------------------------------------------------- piecewise-linear maps


def check_knots(knots: Sequence[Any]) -> list[np.ndarray]:
    """Validate piecewise-linear knots; per sensor an array (n_knots, 2) sorted by raw.

    Raises
    ------
    CalibrationError
        Naming the sensor with fewer than two knots, a non-finite value, or two knots
        at the same raw value.
    """
    if isinstance(knots, (str, bytes, Mapping)) or not isinstance(knots, Sequence | np.ndarray):
        raise CalibrationError(f"expected knots as a list per sensor, got {type(knots).__name__}")
    out = []
    for k, sensor in enumerate(knots):
        try:
            kn = np.asarray(sensor, dtype=np.float64)
        except (TypeError, ValueError):
            raise CalibrationError(f"sensor {k}: expected knots [[raw, angle], ...], got "
                                   f"{str(sensor)[:60]}") from None
        if kn.ndim != 2 or kn.shape[1] != 2 or kn.shape[0] < 2:
            raise CalibrationError(f"sensor {k}: expected at least two knots [raw, angle], got "
                                   f"shape {kn.shape}")
        if not np.isfinite(kn).all():
            raise CalibrationError(f"sensor {k}: expected finite knots, got {kn.tolist()}")
        kn = kn[np.argsort(kn[:, 0], kind="stable")]
        same = np.diff(kn[:, 0]) == 0
        if same.any():
            raise CalibrationError(f"sensor {k}: expected knots at distinct raw values, got raw "
                                   f"{kn[int(np.argmax(same)), 0]:g} twice")
        out.append(kn)
    if not out:
        raise CalibrationError("expected knots for at least one sensor, got none")
    return out


def joint_angles_from_piecewise_linear(raw: np.ndarray, knots: Sequence[Any], *,
                                       raw_divisor: float = 1.0) -> np.ndarray:
    """Joint angles by piecewise-linear interpolation of per-sensor knots.

    Parameters
    ----------
    raw : array_like, shape (n_frames, n_sensors)
    knots : sequence, length n_sensors, of array_like (n_knots, 2)
        ``[raw, angle_rad]`` pairs, at least two per sensor at distinct raw values.
    raw_divisor : float
        The knots' raw values are ``raw / raw_divisor``.

    Returns
    -------
    angles : ndarray, shape (n_frames, n_sensors)
        rad; between knots interpolated, beyond the end knots extrapolated along the
        first or last segment.
    """
    kn = check_knots(knots)
    r = _check_raw(raw, len(kn), len(kn)) / float(raw_divisor)
    out = np.empty_like(r)
    for k, table in enumerate(kn):
        xk, yk = table[:, 0], table[:, 1]
        i = np.clip(np.searchsorted(xk, r[:, k], side="right") - 1, 0, len(xk) - 2)
        slope = (yk[i + 1] - yk[i]) / (xk[i + 1] - xk[i])
        out[:, k] = yk[i] + (r[:, k] - xk[i]) * slope
    return out


# ------------------------------------------------------------------ gain-offset maps


def joint_angles_from_gain_offset(raw: np.ndarray, gains: Sequence[float] | np.ndarray,
                                  offsets: Sequence[float] | np.ndarray, *, raw_divisor: float = 1.0,
                                  min_sensors: int | None = None) -> np.ndarray:
    """Joint angles ``-gain * (floor(raw / raw_divisor) - offset)`` per sensor.

    Parameters
    ----------
    raw : array_like, shape (n_frames, n)
        Raw counts of the first ``n`` sensors, ``min_sensors <= n <= len(gains)``.
    gains, offsets : sequence of float, length n_sensors
        rad per (divided) count, and the (divided) count at angle 0.
    raw_divisor : float
        16 for 12-bit CyberGlove counts with 8-bit offsets.
    min_sensors : int, optional
        Fewest leading sensors a raw log may hold (default: all of them).

    Returns
    -------
    angles : ndarray, shape (n_frames, n)
        rad.
    """
    g = _finite_vector(gains, "gains")
    o = _finite_vector(offsets, "offsets")
    if g.shape != o.shape:
        raise CalibrationError(f"expected as many offsets as gains ({g.shape[0]}), "
                               f"got {o.shape[0]}")
    if not (math.isfinite(raw_divisor) and raw_divisor > 0):
        raise CalibrationError(f"expected a positive raw_divisor, got {raw_divisor}")
    lo = g.shape[0] if min_sensors is None else int(min_sensors)
    r = _check_raw(raw, lo, g.shape[0])
    n = r.shape[1]
    return (np.floor(r / raw_divisor) - o[:n]) * -g[:n]


# ----------------------------------------------------------------- coupled maps


def coupling_step(rows: Sequence[int], cols: Sequence[int], matrix: Any,
                  mode: str = "replace") -> dict[str, Any]:
    """A ``linear`` coupling step (see the module docstring), validated.

    Examples
    --------
    The thumb's three cross-coupled DoF, sensors 0, 1 and 3, decoupled by ``C_inv``::

        coupling_step([0, 1, 3], [0, 1, 3], C_inv)

    Middle-index abduction (10) corrected by the index and middle MCP flexion (4, 7)::

        coupling_step([10], [4, 7], [[-0.2, 0.1]], mode="add")
    """
    step = {"op": "linear", "rows": [int(i) for i in rows], "cols": [int(j) for j in cols],
            "matrix": np.asarray(matrix, dtype=np.float64).tolist(), "mode": mode}
    _check_step(step, 0)
    return step


def ltaquet_abduction_steps(gains: Sequence[float] | np.ndarray,
                            offsets: Sequence[float] | np.ndarray, *,
                            raw_divisor: float = 16.0) -> list[dict[str, Any]]:
    """The abduction couplings and limits of the ltaquet CyberGlove calibration.

    The ltaquet ``*_cal.mat`` files hold 24 gains and offsets, one per slot of the
    CyberGlove record (slot 7, absolute index abduction, has no sensor; slot 23 is
    unused).  Its MATLAB calibration turns the three relative abduction sensors
    (slots 11 middle-index, 15 ring-middle, 19 pinkie-ring) into absolute abduction
    angles of the index, middle, ring and pinkie, with ``L_k`` the per-sensor map of
    :func:`joint_angles_from_gain_offset` and ``w = gains[11]`` (a weight, not a gain)::

        a     = round(round(floor(r_11 / 16) - offsets[11]) * gains[7])   # int16 maths
        m     = -(L_15 + a) * w          # middle finger
        q_7   = a + m                    # index
        q_11  = m
        q_15  = L_15 + m                 # ring
        q_19  = L_19 + q_15              # pinkie
        q_0   = min(L_0, 0.5)            # thumb rotation limited to 0.5 rad

    The raw values of slots 7 and 11 and the maps ``L_7``, ``L_11`` are therefore not
    used.  ``a`` is computed in MATLAB int16 arithmetic (int16 minus double and int16
    times double both round to int16), so it is an integer number of rad, 0 unless
    ``|floor(r_11 / 16) - offsets[11]| * gains[7] >= 0.5``.  With these steps the
    stored ``angles`` of ``Brian_indiv.mat`` are reproduced exactly from its
    ``rawData`` and ``Brian_C_right_cal.mat``.

    Returns
    -------
    steps : list of dict
        The ``steps`` of a ``coupled`` calibration whose base is the ``gain_offset``
        map of ``gains`` and ``offsets``.
    """
    g = _finite_vector(gains, "gains")
    o = _finite_vector(offsets, "offsets")
    if g.shape[0] < 20 or o.shape != g.shape:
        raise CalibrationError(f"expected at least 20 gains and as many offsets, got "
                               f"{g.shape[0]} gains and {o.shape[0]} offsets")
    w = float(g[11])
    return [
        {"op": "int16_gain_offset", "row": 7, "col": 11, "gain": float(g[7]),
         "offset": float(o[11]), "raw_divisor": float(raw_divisor)},
        {"op": "linear", "rows": [11], "cols": [15, 7], "matrix": [[-w, -w]],
         "mode": "replace"},
        {"op": "linear", "rows": [7, 15], "cols": [11], "matrix": [[1.0], [1.0]],
         "mode": "add"},
        {"op": "linear", "rows": [19], "cols": [15], "matrix": [[1.0]], "mode": "add"},
        {"op": "clip", "rows": [0], "lo": [None], "hi": [0.5]},
    ]


def apply_steps(angles: np.ndarray, steps: Sequence[Mapping[str, Any]],
                raw: np.ndarray | None = None) -> np.ndarray:
    """Apply coupling steps in order to per-sensor angles (see the module docstring).

    Parameters
    ----------
    angles : array_like, shape (n_frames, n_sensors)
        rad, from the base calibration.
    steps : sequence of dict
    raw : array_like, shape (n_frames, n_sensors), optional
        The raw values, needed by ``int16_gain_offset`` steps.

    Returns
    -------
    angles : ndarray, shape (n_frames, n_sensors)
        A new array; ``angles`` is not modified.
    """
    q = np.array(angles, dtype=np.float64, copy=True)
    n = q.shape[1]
    for s, step in enumerate(steps):
        _check_step(step, s)
        used = _step_indices(step)
        if used and max(used) >= n:
            raise CalibrationError(f"step {s}: expected sensor indices below {n}, got "
                                   f"{max(used)}")
        op = step["op"]
        if op == "linear":
            m = np.asarray(step["matrix"], dtype=np.float64)
            cols = step["cols"]
            new = np.zeros((q.shape[0], len(step["rows"])))
            for a in range(m.shape[0]):
                acc: np.ndarray | None = None
                for b, j in enumerate(cols):
                    c = m[a, b]
                    if c == 0.0:
                        continue
                    term = q[:, j] if c == 1.0 else c * q[:, j]
                    acc = term.copy() if acc is None else acc + term
                if acc is not None:
                    new[:, a] = acc
            if step["mode"] == "add":
                q[:, step["rows"]] = q[:, step["rows"]] + new
            else:
                q[:, step["rows"]] = new
        elif op == "clip":
            for i, lo, hi in zip(step["rows"], step["lo"], step["hi"], strict=True):
                if lo is not None:
                    q[:, i] = np.maximum(q[:, i], lo)
                if hi is not None:
                    q[:, i] = np.minimum(q[:, i], hi)
        else:  # int16_gain_offset
            if raw is None:
                raise CalibrationError(f"step {s}: expected the raw values for an "
                                       "int16_gain_offset step, got none")
            r = np.asarray(raw, dtype=np.float64)[:, step["col"]]
            d = _round_half_away(np.floor(r / step["raw_divisor"]) - step["offset"])
            q[:, step["row"]] = _round_half_away(d * step["gain"])
    return q


def _short_repr(x: Any, n: int = 60) -> str:
    s = repr(x)
    return s if len(s) <= n else s[:n] + "..."


def _round_half_away(x: np.ndarray) -> np.ndarray:
    """MATLAB's rounding to integers: halves away from zero."""
    return np.sign(x) * np.floor(np.abs(x) + 0.5)


def _step_indices(step: Mapping[str, Any]) -> list[int]:
    if step["op"] == "linear":
        return [*step["rows"], *step["cols"]]
    if step["op"] == "clip":
        return list(step["rows"])
    return [step["row"], step["col"]]


def _is_index(x: Any) -> bool:
    return bool(isinstance(x, int | np.integer) and not isinstance(x, bool) and x >= 0)


def _check_step(step: Any, s: int) -> None:
    if not isinstance(step, Mapping) or step.get("op") not in STEP_OPS:
        got = step.get("op") if isinstance(step, Mapping) else type(step).__name__
        raise CalibrationError(f"step {s}: expected a step with op among {', '.join(STEP_OPS)}, "
                               f"got {got!r}")
    op = step["op"]
    if op == "linear":
        rows, cols = step.get("rows"), step.get("cols")
        if (not isinstance(rows, list) or not isinstance(cols, list) or not rows or not cols
                or not all(_is_index(i) for i in [*rows, *cols])):
            raise CalibrationError(f"step {s}: expected non-empty lists of sensor indices as "
                                   f"rows and cols, got rows {rows!r}, cols {cols!r}")
        if len(set(rows)) != len(rows):
            raise CalibrationError(f"step {s}: expected distinct rows, got {rows}")
        try:
            m = np.asarray(step.get("matrix"), dtype=np.float64)
        except (TypeError, ValueError):
            m = np.zeros((0,))
        if m.shape != (len(rows), len(cols)) or not np.isfinite(m).all():
            raise CalibrationError(f"step {s}: expected a finite matrix of shape "
                                   f"({len(rows)}, {len(cols)}), got {_short_repr(step.get('matrix'))}")
        if step.get("mode") not in ("replace", "add"):
            raise CalibrationError(f"step {s}: expected mode 'replace' or 'add', "
                                   f"got {step.get('mode')!r}")
    elif op == "clip":
        rows = step.get("rows")
        if not isinstance(rows, list) or not rows or not all(_is_index(i) for i in rows):
            raise CalibrationError(f"step {s}: expected a non-empty list of sensor indices as "
                                   f"rows, got {rows!r}")
        for key in ("lo", "hi"):
            lim = step.get(key)
            if (not isinstance(lim, list) or len(lim) != len(rows) or not all(
                    v is None or (isinstance(v, int | float) and math.isfinite(v)) for v in lim)):
                raise CalibrationError(f"step {s}: expected {key} as {len(rows)} finite numbers "
                                       f"or nulls, got {lim!r}")
    else:
        if not _is_index(step.get("row")) or not _is_index(step.get("col")):
            raise CalibrationError(f"step {s}: expected sensor indices row and col, got "
                                   f"{step.get('row')!r}, {step.get('col')!r}")
        for key in ("gain", "offset", "raw_divisor"):
            v = step.get(key)
            if not isinstance(v, int | float) or not math.isfinite(v) or (
                    key == "raw_divisor" and v <= 0):
                raise CalibrationError(f"step {s}: expected a finite number as {key}, got {v!r}")


# ------------------------------------------------------------------- dispatch


def calibration_kind(calibration: Mapping[str, Any] | np.ndarray | Sequence[Any]) -> str:
    """The kind of a calibration: a dict's ``"kind"``, else ``two_point``.

    Raises
    ------
    CalibrationError
        For a dict with an unknown kind, or with neither ``kind`` nor ``points``.
    """
    if not isinstance(calibration, Mapping):
        return "two_point"
    kind = calibration.get("kind")
    if kind is None:
        if "points" in calibration:
            return "two_point"
        raise CalibrationError(f"expected a calibration with a 'kind' ({', '.join(KINDS)}) or "
                               f"'points', got keys {', '.join(sorted(map(str, calibration)))}")
    if kind not in KINDS:
        raise CalibrationError(f"expected a calibration kind among {', '.join(KINDS)}, "
                               f"got {kind!r}")
    return str(kind)


def sensor_count_range(calibration: Mapping[str, Any] | np.ndarray) -> tuple[int, int]:
    """Fewest and most raw sensor columns the calibration accepts.

    Equal for every kind except ``gain_offset`` with ``min_sensors`` (and a
    ``coupled`` calibration over it, at least one more than the largest sensor index
    its steps use).
    """
    kind = calibration_kind(calibration)
    if kind == "two_point":
        pts = _require(calibration, "points") if isinstance(calibration, Mapping) else calibration
        n = check_two_point(pts).shape[0]
        return n, n
    calibration = cast(Mapping[str, Any], calibration)  # calibration_kind said so
    if kind == "piecewise_linear":
        n = len(check_knots(_require(calibration, "knots")))
        return n, n
    if kind == "gain_offset":
        n = _finite_vector(_require(calibration, "gains"), "gains").shape[0]
        lo = calibration.get("min_sensors")
        lo = n if lo is None else lo
        if not _is_index(lo) or not 1 <= lo <= n:
            raise CalibrationError(f"expected min_sensors between 1 and {n}, got {lo!r}")
        return int(lo), n
    base = _require(calibration, "base")
    if not isinstance(base, Mapping):
        raise CalibrationError(f"expected the base of a coupled calibration as a dict, got "
                               f"{type(base).__name__}")
    if calibration_kind(base) == "coupled":
        raise CalibrationError("expected a per-sensor base calibration, got a coupled one")
    lo, hi = sensor_count_range(base)
    steps = _require(calibration, "steps")
    if not isinstance(steps, list):
        raise CalibrationError(f"expected the steps of a coupled calibration as a list, got "
                               f"{type(steps).__name__}")
    for s, step in enumerate(steps):
        _check_step(step, s)
        lo = max(lo, max(_step_indices(step)) + 1)
    if lo > hi:
        raise CalibrationError(f"expected coupling steps within the base's {hi} sensors, got "
                               f"sensor index {lo - 1}")
    return lo, hi


def check_calibration(calibration: Mapping[str, Any] | np.ndarray) -> dict[str, Any]:
    """Validate a calibration; a copy of the dict with its ``kind`` filled in.

    A bare points array becomes ``{"kind": "two_point", "points": [...]}``.

    Raises
    ------
    CalibrationError
        Naming the first thing that is wrong.
    """
    kind = calibration_kind(calibration)
    if not isinstance(calibration, Mapping):
        calibration = {"points": check_two_point(np.asarray(calibration)).tolist()}
    sensor_count_range(calibration)  # validates every part
    out = dict(calibration)
    out["kind"] = kind
    if kind == "piecewise_linear":
        rd = out.get("raw_divisor", 1.0)
        if not isinstance(rd, int | float) or not math.isfinite(rd) or rd <= 0:
            raise CalibrationError(f"expected a positive raw_divisor, got {rd!r}")
    if kind == "gain_offset":
        joint_angles_from_gain_offset(np.zeros((0, len(out["gains"]))), out["gains"],
                                      _require(out, "offsets"),
                                      raw_divisor=out.get("raw_divisor", 1.0))
    if kind == "coupled":
        check_calibration(out["base"])
    return out


def check_sensor_count(calibration: Mapping[str, Any] | np.ndarray, n_sensors: int, *,
                       log: str) -> None:
    """Raise unless a log with ``n_sensors`` columns fits the calibration.

    Parameters
    ----------
    calibration : dict or ndarray
    n_sensors : int
        Sensor columns of the raw log.
    log : str
        The log's file name, for the message.

    Raises
    ------
    CalibrationError
        ``<log>: expected 22 sensor columns to match calibration <file> (22 sensors),
        got 18 in <log>``: naming both files and both counts.
    """
    lo, hi = sensor_count_range(calibration)
    if lo <= n_sensors <= hi:
        return
    cal_file = calibration.get("file", "the calibration") if isinstance(
        calibration, Mapping) else "the calibration"
    want = str(hi) if lo == hi else f"{lo} to {hi}"
    raise CalibrationError(f"{log}: expected {want} sensor columns to match calibration "
                           f"{cal_file} ({hi} sensors), got {n_sensors} in {log}")


def joint_angles_from_raw(raw: np.ndarray,
                          calibration: Mapping[str, Any] | np.ndarray) -> np.ndarray:
    """Joint angles from raw glove values with any calibration.

    Parameters
    ----------
    raw : array_like, shape (n_frames, n_sensors)
        Raw sensor values, column ``k`` for sensor ``k`` of the calibration.
    calibration : dict or array_like
        A calibration dict (see the module docstring for the kinds), or a two-point
        ``points`` array of shape (n_sensors, 4) (the original API).

    Returns
    -------
    angles : ndarray, shape (n_frames, n_sensors)
        Joint angles in rad.

    Raises
    ------
    CalibrationError
        If the number of sensors of ``raw`` does not fit the calibration, or the
        calibration is malformed or degenerate.
    """
    kind = calibration_kind(calibration)
    if kind == "two_point":
        pts = _require(calibration, "points") if isinstance(calibration, Mapping) else calibration
        return joint_angles_from_two_point(raw, pts)
    calibration = cast(Mapping[str, Any], calibration)  # calibration_kind said so
    if kind == "piecewise_linear":
        return joint_angles_from_piecewise_linear(
            raw, _require(calibration, "knots"), raw_divisor=calibration.get("raw_divisor", 1.0))
    if kind == "gain_offset":
        return joint_angles_from_gain_offset(
            raw, _require(calibration, "gains"), _require(calibration, "offsets"),
            raw_divisor=calibration.get("raw_divisor", 1.0),
            min_sensors=calibration.get("min_sensors"))
    lo, hi = sensor_count_range(calibration)
    r = _check_raw(raw, lo, hi)
    q = joint_angles_from_raw(r, calibration["base"])
    return apply_steps(q, calibration["steps"], raw=r)


# -------------------------------------------------------------------- helpers


def _require(calibration: Mapping[str, Any], key: str) -> Any:
    if key not in calibration:
        raise CalibrationError(f"expected key {key!r} in a {calibration.get('kind', 'two_point')} "
                               f"calibration, got keys {', '.join(sorted(map(str, calibration)))}")
    return calibration[key]


def _finite_vector(values: Any, what: str) -> np.ndarray:
    try:
        v = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise CalibrationError(f"expected {what} as a list of numbers, got "
                               f"{str(values)[:60]}") from None
    if v.ndim != 1 or v.shape[0] == 0:
        raise CalibrationError(f"expected {what} as a non-empty list of numbers, got shape "
                               f"{v.shape}")
    bad = ~np.isfinite(v)
    if bad.any():
        k = int(np.argmax(bad))
        raise CalibrationError(f"sensor {k}: expected finite {what}, got {v[k]}")
    return v


def _check_raw(raw: Any, lo: int, hi: int) -> np.ndarray:
    r = np.asarray(raw, dtype=np.float64)
    if r.ndim != 2 or not lo <= r.shape[1] <= hi:
        want = str(hi) if lo == hi else f"{lo}..{hi}"
        raise CalibrationError(
            f"expected raw counts of shape (n_frames, {want}) to match the "
            f"calibration's {hi} sensors, got {r.shape}"
        )
    return r
