"""split: train / validation / test by recording; calibration sessions are left out."""

from __future__ import annotations

from collections import Counter
from fnmatch import fnmatch

from synpipe.core.split import SPLITS, split_recordings
from synpipe.engine.context import StageContext
from synpipe.errors import StageError
from synpipe.io.store import read_meta
from synpipe.recording import group_of
from synpipe.stages._common import write_json


def excluded_task(task: str, patterns: list[str]) -> str | None:
    """The pattern of ``patterns`` that ``task`` matches (case-insensitive glob), or None."""
    return next((p for p in patterns if fnmatch(task.lower(), p.lower())), None)


def run(ctx: StageContext) -> None:
    meta = read_meta(ctx.inputs["recordings"])
    patterns = list(ctx.param("split.exclude_tasks") or [])
    excluded = {}
    for rid, m in meta.items():
        hit = excluded_task(group_of(m), patterns) if group_of(m) else None
        if hit is not None:
            excluded[rid] = (f"task {group_of(m)!r} matches split.exclude_tasks {hit!r} (a calibration "
                             "session, not a task): left out of the fits and errors")
    ids = [i for i in meta if i not in excluded]
    if len(ids) < 2:
        raise StageError(f"{ctx.vars['dataset']}: expected at least 2 recordings to split into train and "
                         f"test, got {len(ids)}" + (f" ({len(excluded)} left out by split.exclude_tasks)"
                                                     if excluded else ""))
    groups = [group_of(meta[i]) for i in ids] if ctx.param("split.stratify") else None
    assign = split_recordings(ids, groups, ctx.param("split.ratios"), ctx.param("split.seed"))
    counts = Counter(assign.values())
    for s in ("train", "test"):
        if counts[s] == 0:
            raise StageError(f"{ctx.vars['dataset']}: expected at least one {s} recording, got none "
                             f"from {len(ids)} recording(s); add recordings or change split.ratios")
    write_json(ctx.out / "split.json", {"assignment": assign,
                                        "counts": {s: counts[s] for s in SPLITS},
                                        "excluded": excluded})
    ctx.note(" / ".join(f"{counts[s]} {s}" for s in SPLITS)
             + (f"; {len(excluded)} calibration recording(s) left out" if excluded else ""))
