"""derive: fill dropped frames, then joint velocities by Savitzky-Golay differentiation."""

from __future__ import annotations

from functools import partial

from synpipe.core.derive import fill_dropped_frames, nominal_rate, velocities_from_angles
from synpipe.engine.context import StageContext, raise_or_quarantine
from synpipe.io.store import read_recordings, write_recordings
from synpipe.recording import Recording
from synpipe.stages._common import read_json, write_quarantine


def derive_recording(rec: Recording, *, window: int, polyorder: int, max_gap: int) -> Recording:
    """Uniformly sampled values (rad or m) and their velocities for one recording."""
    src = str(rec.meta.get("source_file", rec.id))
    rate = float(rec.meta.get("rate_hz") or nominal_rate(rec.time, where=src))
    t, q, n_filled = fill_dropped_frames(rec.time, rec.measured, rate_hz=rate, max_gap=max_gap,
                                         where=src)
    qd = velocities_from_angles(q, rate_hz=rate, window=window, polyorder=polyorder, where=src)
    meta = {**rec.meta, "rate_hz": rate, "n_filled_frames": n_filled}
    return rec.replace(time=t, values=q, velocities=qd, meta=meta)


def run(ctx: StageContext) -> None:
    recs = read_recordings(ctx.inputs["recordings"])
    fn = partial(derive_recording, window=ctx.param("derive.window"),
                 polyorder=ctx.param("derive.polyorder"), max_gap=ctx.param("max_gap_frames"))
    results, failures = ctx.map(fn, recs, desc="velocities",
                                labels=[r.meta.get("source_file", r.id) for r in recs])
    raise_or_quarantine(failures, ctx.param("on_error"))
    out = [r for r in results if r is not None]
    write_recordings(ctx.out / "recordings.h5", out)
    write_quarantine(ctx.out / "quarantine.json", read_json(ctx.inputs["quarantine"]),
                     ctx.instance, failures)
    filled = sum(int(r.meta["n_filled_frames"]) for r in out)
    ctx.note(f"{len(out)} recording(s), {filled} dropped frame(s) filled"
             + (f", {len(failures)} quarantined" if failures else ""))
