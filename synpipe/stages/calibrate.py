"""calibrate: raw glove counts to joint angles; recordings already in rad pass through."""

from __future__ import annotations

from pathlib import Path

from synpipe.core.calibration import check_sensor_count, joint_angles_from_raw
from synpipe.engine.context import StageContext, raise_or_quarantine
from synpipe.errors import CalibrationError
from synpipe.fsutil import link_or_copy
from synpipe.io.store import read_recordings, read_units, write_recordings
from synpipe.recording import Recording, Units, check_radians
from synpipe.stages._common import read_json, write_quarantine


def calibrate_recording(rec: Recording) -> Recording:
    """Joint angles of one recording (seed 002, III-A), with the calibration of its meta.

    Any kind of :mod:`synpipe.core.calibration` (two-point, piecewise-linear,
    gain/offset, coupled); a sensor count that does not fit names both files.
    """
    if rec.units is not Units.COUNTS:  # angles in rad, positions in m: nothing to calibrate
        return rec
    src = rec.meta.get("source_file", rec.id)
    cal = rec.meta.get("calibration")
    if not cal or not isinstance(cal, dict):
        raise CalibrationError(f"{src}: expected a calibration with the raw counts, got none")
    try:
        check_sensor_count(cal, rec.n_joints, log=str(src))
        q = joint_angles_from_raw(rec.values, cal)
    except CalibrationError as exc:
        msg = str(exc)
        raise CalibrationError(msg if msg.startswith(str(src)) else
                               f"{src}: calibration {cal.get('file', '')}: {msg}") from None
    check_radians(q, rec.joint_names, where=str(src))
    return rec.replace(values=q, units=Units.RAD)


def needs_calibration(store: Path) -> bool:
    return any(u is Units.COUNTS for u in read_units(store).values())


def run(ctx: StageContext) -> None:
    if not needs_calibration(ctx.inputs["recordings"]):
        # nothing to map: the output is the input, byte for byte (a hard link, not a copy)
        link_or_copy(ctx.inputs["recordings"], ctx.out / "recordings.h5")
        link_or_copy(ctx.inputs["quarantine"], ctx.out / "quarantine.json")
        ctx.note("all recordings already in rad, passed through")
        return
    recs = read_recordings(ctx.inputs["recordings"])
    results, failures = ctx.map(calibrate_recording, recs, desc="calibrating",
                                labels=[r.meta.get("source_file", r.id) for r in recs],
                                keys=[r.digest() for r in recs])
    raise_or_quarantine(failures, ctx.param("on_error"))
    out = [r for r in results if r is not None]
    n_cal = sum(1 for r in recs if r.units is Units.COUNTS)
    write_recordings(ctx.out / "recordings.h5", out, on_array=ctx.array_sink("recordings.h5"))
    write_quarantine(ctx.out / "quarantine.json", read_json(ctx.inputs["quarantine"]),
                     ctx.instance, failures)
    ctx.note(f"{n_cal} recording(s) calibrated, {len(recs) - n_cal} already in rad")
