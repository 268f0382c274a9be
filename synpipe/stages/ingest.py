"""ingest: read every raw recording of a dataset into one validated store."""

from __future__ import annotations

from functools import partial
from pathlib import Path

import numpy as np

from synpipe.engine.context import Failure, StageContext, raise_or_quarantine
from synpipe.errors import FormatError, StageError
from synpipe.io.limits import joint_limits
from synpipe.io.registry import read_any, sniff_format
from synpipe.io.store import write_recordings
from synpipe.recording import Recording
from synpipe.stages._common import write_json, write_quarantine


def select_joints(rec: Recording, joints: list[str] | None) -> Recording:
    """Keep ``joints`` (in that order); error naming the file if one is missing."""
    if joints is None:
        return rec
    missing = [j for j in joints if j not in rec.joint_names]
    if missing:
        raise FormatError(f"{rec.meta.get('source_file', rec.id)}: expected joint {missing[0]} "
                          f"(config datasets.*.joints), got joints {', '.join(rec.joint_names[:6])}"
                          f"{' ...' if rec.n_joints > 6 else ''}")
    idx = [rec.joint_names.index(j) for j in joints]
    vel = None if rec.velocities is None else rec.velocities[:, idx]
    return rec.replace(joint_names=tuple(joints), values=np.ascontiguousarray(rec.values[:, idx]),
                       velocities=vel)


def read_file(path: Path, *, root: Path, fmt: str | None,
              joints: list[str] | None) -> list[Recording]:
    """All recordings of one raw file, ids made unique by their path; [] if not a recording."""
    if fmt is None and sniff_format(path) is None:
        return []
    recs = read_any(path, fmt)
    rel = path.relative_to(root)
    stem = rel.as_posix().split(".")[0].replace("/", "__")
    out = []
    for i, rec in enumerate(recs):
        meta = {**rec.meta, "source_file": str(path.relative_to(root.parent))}
        rid = stem if len(recs) == 1 else f"{stem}__{rec.meta.get('motion_name', i)}"
        out.append(select_joints(rec.replace(id=rid, meta=meta), joints))
    return out


def calibration_files(recs: list[Recording], root: Path) -> set[str]:
    """Files under ``root`` that recordings use as their calibration (not 'ignored')."""
    out = set()
    for rec in recs:
        cal = rec.meta.get("calibration")
        if not isinstance(cal, dict) or not cal.get("file"):
            continue
        p = ((root.parent / rec.meta["source_file"]).parent / cal["file"]).resolve()
        if p.is_relative_to(root.resolve()):
            out.add(str(p.relative_to(root.resolve())))
    return out


def run(ctx: StageContext) -> None:
    root, files = ctx.raw_files["raw"]
    fmt = ctx.param("format")
    joints = ctx.param("joints")
    on_error = ctx.param("on_error")
    reader = partial(read_file, root=root, fmt=None if fmt == "auto" else fmt, joints=joints)
    labels = [str(f.relative_to(root)) for f in files]
    results, failures = ctx.map(reader, files, desc="reading", labels=labels)
    raise_or_quarantine(failures, on_error)
    failed = {f.item for f in failures}
    recs = [rec for r in results if r for rec in r]
    used = calibration_files(recs, root)
    ignored = [lab for lab, r in zip(labels, results, strict=True)
               if not r and lab not in failed and lab not in used]
    if ignored:
        ctx.note(f"{len(ignored)} file(s) no reader recognises were ignored "
                 f"({', '.join(ignored[:3])}{' ...' if len(ignored) > 3 else ''})")
    if not recs:
        raise StageError(f"{root}: expected recordings in a supported format, got none "
                         f"among {len(files)} file(s)")
    # one dataset = one joint set and one kind of values, or synergies make no sense
    ref = recs[0]
    kept = []
    for rec in recs:
        if rec.joint_names != ref.joint_names or rec.units != ref.units:
            msg = (f"{rec.meta['source_file']}: expected the joints and units of "
                   f"{ref.meta['source_file']} ({ref.n_joints} joints, {ref.units.value}), got "
                   f"{rec.n_joints} joints, {rec.units.value}; set datasets.*.joints or split the "
                   "folder into datasets")
            if on_error == "fail":
                raise StageError(msg)
            failures.append(Failure(rec.meta["source_file"], msg))
            continue
        kept.append(rec)
    write_recordings(ctx.out / "recordings.h5", kept)
    write_quarantine(ctx.out / "quarantine.json", [], ctx.instance, failures)
    limits_model = ctx.param("limits_model")
    lo, hi = joint_limits(ref.joint_names, model=None if limits_model is None else Path(limits_model))
    write_json(ctx.out / "limits.json", {
        "joint_names": list(ref.joint_names),
        "lo": [None if not np.isfinite(v) else float(v) for v in lo],
        "hi": [None if not np.isfinite(v) else float(v) for v in hi],
        "units": "rad",
    })
    ctx.note(f"{len(kept)} recording(s) from {len(files)} file(s)"
             + (f" ({len(used)} calibration file(s))" if used else "")
             + (f", {len(failures)} quarantined" if failures else ""))
