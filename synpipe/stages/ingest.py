"""ingest: read every raw recording of a dataset into one validated store."""

from __future__ import annotations

from collections import Counter
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.core.calibration import check_sensor_count
from synpipe.engine.context import Failure, StageContext, raise_or_quarantine
from synpipe.errors import CalibrationError, FormatError, StageError
from synpipe.io.cyberglove import annotation_for, read_ltaquet_annotation
from synpipe.io.limits import joint_limits
from synpipe.io.registry import read_any, recording_suffixes, sniff_aux, sniff_format
from synpipe.io.store import write_recordings
from synpipe.recording import Recording, Units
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


def read_file(path: Path, *, root: Path, fmt: str | None, joints: list[str] | None,
              options: dict[str, Any]) -> tuple[list[Recording], str]:
    """All recordings of one raw file, ids made unique by their path.

    Returns the recordings and what the file is: ``"recording"``, the kind of an
    auxiliary file (``"calibration"``, ``"model"``, ``"bag_part"``, ...) or
    ``"unknown"``.  The storage files of a ROS 2 bag folder are read through its
    ``metadata.yaml``, not on their own.
    """
    aux = sniff_aux(path)
    if aux is not None and (aux.kind != "bag_part" or (path.parent / "metadata.yaml").exists()):
        return [], aux.kind
    if fmt is None and sniff_format(path) is None:
        if path.stat().st_size == 0 and path.suffix.lower() in recording_suffixes():
            raise FormatError(f"{path}: expected a recording, got an empty file")
        return [], "unknown"
    recs = read_any(path, fmt, options)
    stem = recording_stem(path.relative_to(root), root.name)
    annot = annotation_for(path) if len(recs) == 1 and "segments" not in recs[0].meta else None
    out = []
    for i, rec in enumerate(recs):
        meta = {**rec.meta, "source_file": str(path.relative_to(root.parent))}
        if annot is not None:
            meta["segments"] = read_ltaquet_annotation(annot, rec.n_frames, path.name)
            meta["annotation_file"] = annot.name
        if "segments" in meta:
            meta["segments"] = segment_times(meta["segments"], rec.time)
        part = rec.meta.get("posture_id") or rec.meta.get("motion_name") or rec.meta.get("topic") or i
        rid = stem if len(recs) == 1 else f"{stem}__{_safe(str(part))}"
        out.append(select_joints(rec.replace(id=rid, meta=meta), joints))
    return out, "recording"


def segment_times(segments: list[dict[str, Any]], time: np.ndarray) -> list[dict[str, Any]]:
    """Segments (``start``/``end`` frame indices, end exclusive) with their times, s.

    ``start_s`` is the time of the first frame and ``end_s`` that of the last, so that the
    segments survive stages that change the frame count (derive fills dropped frames).
    """
    return [{**s, "start_s": float(time[int(s["start"])]), "end_s": float(time[int(s["end"]) - 1])}
            for s in segments]


def _safe(name: str) -> str:
    """A recording id part: no '/' (HDF5 paths), nothing a file system dislikes."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name).strip("_") or "_"


def recording_stem(rel: Path, root_name: str) -> str:
    """Recording id from a path relative to the raw folder: folders joined by ``__``.

    Only the last suffix is dropped, and the double suffixes synpipe writes
    (``.glove.csv``, ``.hand.csv``, ``.angles.csv``), so ``take.1.xml`` and ``take.2.xml`` stay apart.
    A ROS 2 bag (``<folder>/metadata.yaml``) is named after its folder.
    """
    if rel.name == "metadata.yaml":
        parts = list(rel.parent.parts) or [root_name]
    else:
        name = rel.name
        for double in (".glove.csv", ".hand.csv", ".kinect.csv", ".angles.csv"):
            if name.lower().endswith(double):
                name = name[: -len(double)]
                break
        else:
            name = rel.stem
        parts = [*rel.parent.parts, name]
    return "__".join(_safe(p) for p in parts)


def calibration_paths(recs: list[Recording], root: Path) -> set[Path]:
    """Calibration files the recordings name (absolute; inside ``root`` or not)."""
    out = set()
    for rec in recs:
        cal = rec.meta.get("calibration")
        if isinstance(cal, dict) and cal.get("file"):
            out.add(((root.parent / rec.meta["source_file"]).parent / cal["file"]).resolve())
    return out


def attach_calibration(rec: Recording, calibration: dict[str, Any], cal_path: Path) -> Recording:
    """Give a raw-count recording that names no calibration the dataset's calibration."""
    if rec.units is not Units.COUNTS or rec.meta.get("calibration"):
        return rec
    cal = {**calibration, "file": str(cal_path)}
    check_sensor_count(cal, rec.n_joints, log=str(rec.meta.get("source_file", rec.id)))
    return rec.replace(meta={**rec.meta, "calibration": cal})


def _load_calibration(path: Path) -> dict[str, Any]:
    from synpipe.io.calibration_files import read_calibration

    return dict(read_calibration(path))


#: what ingest tells the user to do with a file it cannot read
_ADVICE = "list it in the folder's .synpipeignore to leave it out on purpose, or run with --on-error skip"


def unused_files(listing: Any, labels: list[str], results: list[Any], used: set[str],
                 annotations: set[str] | None = None) -> tuple[list[dict[str, str]], list[dict[str, str]]]:
    """The files of a raw folder ingest did not read: ``(not data, problems)``.

    *Not data* are left out on purpose (``.synpipeignore``) or are documentation; *problems*
    are files no reader recognises (with the likely reason), symbolic links to nothing, stray
    folders and annotation files that annotate no recording (``annotations`` are those that
    were attached).  Each row is ``{"item", "kind", "message"}``.
    """
    root = listing.root
    ignored = [{"item": rel, "kind": "ignored", "message": "left out by .synpipeignore"}
               for rel in listing.ignored]
    problems = []
    for lab, r in zip(labels, results, strict=True):
        if not r:
            continue
        if r[1] == "documentation":
            ignored.append({"item": lab, "kind": "ignored", "message": "documentation, not data"})
        elif r[1] == "annotation" and lab not in (annotations or set()):
            problems.append({"item": lab, "kind": "stray_annotation",
                             "message": "an annotation file beside no recording it could belong to (a "
                                        "recording <name>.<ext> for <name>_annot.txt), or beside one that "
                                        "could not be read"})
        elif r[1] == "unknown" and lab not in used:
            from synpipe.io.registry import why_unrecognised

            problems.append({"item": lab, "kind": "unrecognised", "message": why_unrecognised(root / lab)})
    problems += [{"item": rel, "kind": kind, "message": msg} for rel, kind, msg in listing.problems]
    return ignored, sorted(problems, key=lambda q: q["item"])


def item_keys(root_name: str, labels: list[str], tree: dict[str, str] | None) -> list[str] | None:
    """A content key per raw file, for the per-file cache: its path (the recording id comes from
    it), its bytes and those of the files beside it that its reader may read too (an annotation
    ``<stem>_annot.txt``: every file of the folder whose name starts like it; a ROS 2 bag: every
    file of its folder).  None when the hashes are not known (the cache is then not used)."""
    if tree is None:
        return None
    import bisect
    import json

    by_dir: dict[str, list[str]] = {}
    for rel in tree:
        d, _, name = rel.rpartition("/")
        by_dir.setdefault(d, []).append(name)
    for names in by_dir.values():
        names.sort()
    keys = []
    for rel in labels:
        d, _, name = rel.rpartition("/")
        names = by_dir.get(d, [])
        prefix = "" if name == "metadata.yaml" else name.split(".")[0]
        lo = bisect.bisect_left(names, prefix)
        hi = bisect.bisect_left(names, prefix + "\U0010ffff")
        near = {n: tree[f"{d}/{n}" if d else n] for n in names[lo:hi]}
        keys.append(json.dumps([root_name, rel, tree.get(rel), near], sort_keys=True))
    return keys


def files_read(result: tuple[list[Recording], str], root: Path) -> set[Path]:
    """The files outside the raw file itself that its recordings were made from: the calibrations
    they name and their annotation files (checked by hash before a cached result is reused)."""
    recs, _ = result
    out = calibration_paths(recs, root)
    for rec in recs:
        if rec.meta.get("annotation_file"):
            out.add((root.parent / rec.meta["source_file"]).parent / rec.meta["annotation_file"])
    return out


def run(ctx: StageContext) -> None:
    listing = ctx.raw_listings["raw"]
    root, files = listing.root, listing.files
    fmt = ctx.param("format")
    on_error = ctx.param("on_error")
    reader = partial(read_file, root=root, fmt=None if fmt == "auto" else fmt,
                     joints=ctx.param("joints"), options=ctx.param("reader_options"))
    labels = [str(f.relative_to(root)) for f in files]
    results, failures = ctx.map(reader, files, desc="reading", labels=labels,
                                keys=item_keys(root.name, labels, ctx.input_hashes.get("raw")),
                                deps=lambda r: files_read(r, root))
    raise_or_quarantine(failures, on_error)
    recs = [rec for r in results if r for rec in r[0]]
    cal_files = calibration_paths(recs, root)  # those the recordings name themselves
    used = {str(p.relative_to(root.resolve())) for p in cal_files
            if p.is_relative_to(root.resolve())}
    annotations = {str(Path(r.meta["source_file"]).parent.relative_to(root.name) / r.meta["annotation_file"])
                   for r in recs if r.meta.get("annotation_file")}
    not_data, problems = unused_files(listing, labels, results, used, annotations)
    lost = [q for q in problems if q["kind"] not in ("stray_folder", "stray_annotation")]
    if lost and on_error == "fail":
        extra = f" (and {len(lost) - 1} more)" if len(lost) > 1 else ""
        raise FormatError(f"{root / lost[0]['item']}: expected a recording or a file synpipe uses "
                          f"(calibration, annotation, model), got {lost[0]['message']}{extra}; {_ADVICE}")
    cal_path = ctx.inputs["calibration"]
    if cal_path is not None:
        calibration = _load_calibration(cal_path)
        attached = []
        for rec in recs:
            try:
                attached.append(attach_calibration(rec, calibration, cal_path))
            except CalibrationError as exc:
                if on_error == "fail":
                    raise
                failures.append(Failure(str(rec.meta.get("source_file", rec.id)), str(exc)))
        recs = attached
    for p in cal_files:  # a calibration outside the raw folder is an input all the same
        ctx.depends_on(p)
    kinds = Counter("calibration" if lab in used and kind == "unknown" else kind
                    for lab, r in zip(labels, results, strict=True) if r for kind in (r[1],))
    if not recs:
        raise StageError(f"{root}: expected recordings in a supported format, got none among "
                         f"{len(files)} file(s)"
                         + (f" ({len(failures)} unreadable, first: {failures[0].message})"
                            if failures else "")
                         + (f" ({len(lost)} not recognised, first: {lost[0]['item']}: {lost[0]['message']})"
                            if lost else ""))
    # one dataset = one joint set and one kind of values, or synergies make no sense: the most
    # common one is the dataset's (the first of equals), the others are quarantined
    kinds_of = Counter((r.joint_names, r.units) for r in recs)
    top = max(kinds_of.values())
    ref = next(r for r in recs if kinds_of[(r.joint_names, r.units)] == top)
    kept = []
    seen: dict[str, str] = {}
    for rec in recs:
        if rec.id in seen:
            msg = (f"{rec.meta['source_file']}: expected a recording id of its own, got "
                   f"{rec.id!r}, the id of {seen[rec.id]}; rename one of them")
            if on_error == "fail":
                raise FormatError(msg)
            failures.append(Failure(rec.meta["source_file"], msg))
            continue
        seen[rec.id] = rec.meta["source_file"]
        if rec.joint_names != ref.joint_names or rec.units != ref.units:
            msg = (f"{rec.meta['source_file']}: expected the joints and units of "
                   f"{ref.meta['source_file']} ({ref.n_joints} joints, {ref.units.value}), got "
                   f"{rec.n_joints} joints, {rec.units.value}; set datasets.*.joints, or split the "
                   "folder into datasets (synpipe init --raw DIR --name NAME writes a config that "
                   "does, one dataset per format and joint set)")
            if on_error == "fail":
                raise StageError(msg)
            failures.append(Failure(rec.meta["source_file"], msg))
            continue
        kept.append(rec)
    write_recordings(ctx.out / "recordings.h5", kept, on_array=ctx.array_sink("recordings.h5"))
    write_quarantine(ctx.out / "quarantine.json",
                     [{"stage": ctx.instance, **q} for q in not_data + problems], ctx.instance, failures)
    limits_model = ctx.inputs["limits_model"]
    lo, hi = joint_limits(ref.joint_names, model=limits_model)
    write_json(ctx.out / "limits.json", {
        "joint_names": list(ref.joint_names),
        "lo": [None if not np.isfinite(v) else float(v) for v in lo],
        "hi": [None if not np.isfinite(v) else float(v) for v in hi],
        "units": "rad",
    })
    aux = ", ".join(f"{n} {k}" for k, n in sorted(kinds.items())
                    if k not in ("recording", "unknown", "documentation"))
    ctx.note(f"{len(kept)} recording(s) from {kinds['recording']} file(s)"
             + (f"; other files: {aux}" if aux else "")
             + (f"; {len(cal_files)} calibration file(s) named by the recordings" if cal_files
                else "")
             + (f"; dataset calibration {cal_path.name}" if cal_path is not None else "")
             + (f"; {len(not_data)} file(s) not data (ignored)" if not_data else "")
             + (f"; {len(problems)} file(s) or folder(s) not used: {problems[0]['item']} "
                f"({problems[0]['message']}){' ...' if len(problems) > 1 else ''}" if problems else "")
             + (f", {len(failures)} quarantined" if failures else ""))
