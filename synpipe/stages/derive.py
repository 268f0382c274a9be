"""derive: fill dropped frames, joint velocities by Savitzky-Golay differentiation, and the
dataset's channels: those that never change or are never measured are left out (``channels:
varying``), and what was measured along the way (steps between frames, filled frames) goes to
``summary.json`` for the report's quality checks."""

from __future__ import annotations

from functools import partial
from typing import Any

import numpy as np

from synpipe.core.derive import fill_dropped_frames, nominal_rate, velocities_from_angles
from synpipe.core.quality import constant_channels, max_step
from synpipe.engine.context import Failure, StageContext, raise_or_quarantine
from synpipe.errors import StageError
from synpipe.io.store import read_recordings, write_recordings
from synpipe.recording import Recording
from synpipe.stages._common import read_json, write_json, write_quarantine


def derive_recording(rec: Recording, *, window: int, polyorder: int, max_gap: int) -> Recording:
    """Uniformly sampled values (rad or m) and their velocities for one recording.

    A single-frame recording (a static posture of a posture table) has no time base and no
    velocity: it passes through with ``velocities`` None.
    """
    src = str(rec.meta.get("source_file", rec.id))
    if rec.n_frames == 1:
        return rec.replace(values=rec.measured, velocities=None,
                           meta={**rec.meta, "n_filled_frames": 0, "static": True})
    rate = float(rec.meta.get("rate_hz") or nominal_rate(rec.time, where=src))
    t, q, n_filled = fill_dropped_frames(rec.time, rec.measured, rate_hz=rate, max_gap=max_gap,
                                         where=src)
    qd = velocities_from_angles(q, rate_hz=rate, window=window, polyorder=polyorder, where=src)
    meta = {**rec.meta, "rate_hz": rate, "n_filled_frames": n_filled}
    return rec.replace(time=t, values=q, velocities=qd, meta=meta)


def select_channels(recs: list[Recording], keep: np.ndarray) -> list[Recording]:
    """``recs`` with only the channels where ``keep`` is True."""
    idx = np.flatnonzero(keep)
    return [r.replace(joint_names=tuple(r.joint_names[i] for i in idx),
                      values=np.ascontiguousarray(r.values[:, idx]),
                      velocities=None if r.velocities is None else np.ascontiguousarray(r.velocities[:, idx]))
            for r in recs]


def summarize(recs: list[Recording], names: tuple[str, ...], constant: np.ndarray,
              dropped: bool) -> dict[str, Any]:
    """What the report judges: the largest step between frames, the constant channels, filled frames."""
    best: dict[str, Any] | None = None
    for r in recs:
        step, frame, j = max_step(r.values)
        if best is None or step > best["value"]:
            best = {"value": step, "recording": r.id, "frame": frame, "channel": r.joint_names[j]}
    const = [n for n, c in zip(names, constant, strict=True) if c]
    return {
        "units": recs[0].units.value, "n_recordings": len(recs), "n_frames": sum(r.n_frames for r in recs),
        "n_filled_frames": sum(int(r.meta.get("n_filled_frames", 0)) for r in recs),
        "n_static": sum(bool(r.meta.get("static")) for r in recs),
        "n_channels": len(names) - (len(const) if dropped else 0),
        "max_step": best if best is not None and not all(r.meta.get("static") for r in recs) else None,
        "constant_channels": [] if dropped else const, "dropped_channels": const if dropped else [],
    }


def run(ctx: StageContext) -> None:
    recs = read_recordings(ctx.inputs["recordings"])
    fn = partial(derive_recording, window=ctx.param("derive.window"),
                 polyorder=ctx.param("derive.polyorder"), max_gap=ctx.param("max_gap_frames"))
    results, failures = ctx.map(fn, recs, desc="velocities",
                                labels=[r.meta.get("source_file", r.id) for r in recs],
                                keys=[r.digest() for r in recs])
    raise_or_quarantine(failures, ctx.param("on_error"))
    out = [r for r in results if r is not None]
    if not out:
        raise StageError(f"{ctx.vars['dataset']}: expected recordings to derive, got none "
                         f"({len(failures)} quarantined)")
    static = [r for r in out if r.meta.get("static")]
    if static and len(static) != len(out):  # postures among motions: the postures are the odd ones
        for r in static:
            failures.append(Failure(str(r.meta.get("source_file", r.id)), (
                f"{r.meta.get('source_file', r.id)}: expected a recording of a motion like the other "
                f"{len(out) - len(static)} of the dataset, got a static posture (one frame); put posture "
                "tables in a dataset of their own")))
        raise_or_quarantine(failures, ctx.param("on_error"))
        out = [r for r in out if not r.meta.get("static")]
    names = out[0].joint_names
    constant = constant_channels([r.values for r in out])
    explicit = ctx.param("joints") is not None  # the user named these channels: keep them, flag them
    drop = ctx.param("channels") == "varying" and not explicit and constant.any()
    if drop and constant.all():
        raise StageError(f"{ctx.vars['dataset']}: expected channels that vary, got {len(names)} channel(s) "
                         f"that never change over {len(out)} recording(s)")
    summary = summarize(out, names, constant, bool(drop))
    if drop:
        out = select_channels(out, ~constant)
    write_recordings(ctx.out / "recordings.h5", out, on_array=ctx.array_sink("recordings.h5"))
    write_quarantine(ctx.out / "quarantine.json", read_json(ctx.inputs["quarantine"]),
                     ctx.instance, failures)
    write_json(ctx.out / "summary.json", {"dataset": ctx.vars["dataset"], **summary})
    filled = summary["n_filled_frames"]
    ctx.note(f"{len(out)} recording(s), {filled} dropped frame(s) filled"
             + (f", {len(summary['dropped_channels'])} constant or unmeasured channel(s) left out"
                if drop else "")
             + (f", {len(failures)} quarantined" if failures else ""))
