"""split: train / validation / test by recording."""

from __future__ import annotations

from collections import Counter

from synpipe.core.split import SPLITS, split_recordings
from synpipe.engine.context import StageContext
from synpipe.errors import StageError
from synpipe.io.store import read_meta
from synpipe.recording import group_of
from synpipe.stages._common import write_json


def run(ctx: StageContext) -> None:
    meta = read_meta(ctx.inputs["recordings"])
    ids = list(meta)
    if len(ids) < 2:
        raise StageError(f"{ctx.instance}: expected at least 2 recordings to split into train and "
                         f"test, got {len(ids)}")
    groups = [group_of(m) for m in meta.values()] if ctx.param("split.stratify") else None
    assign = split_recordings(ids, groups, ctx.param("split.ratios"), ctx.param("split.seed"))
    counts = Counter(assign.values())
    for s in ("train", "test"):
        if counts[s] == 0:
            raise StageError(f"{ctx.vars['dataset']}: expected at least one {s} recording, got none "
                             f"from {len(ids)} recording(s); add recordings or change split.ratios")
    write_json(ctx.out / "split.json", {"assignment": assign,
                                        "counts": {s: counts[s] for s in SPLITS}})
    ctx.note(" / ".join(f"{counts[s]} {s}" for s in SPLITS))
