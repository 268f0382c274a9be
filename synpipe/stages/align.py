"""align: DTW time alignment of a dataset's motions onto one reference per group (seed 004, 2.4).

Groups are the values of a metadata key (``align.by``, the task or grasp type by default);
each group is aligned independently (:func:`synpipe.core.align.align_group`, mapped over the
groups).  ``aligned.h5`` holds the tensor of seed 004 (recordings x joints x N), the
time-normalised tensor it came from, the warping paths and the costs; ``align.json`` the
per-group summary for the report.
"""

from __future__ import annotations

import functools
from collections import defaultdict

import numpy as np

from synpipe.core.align import AlignedGroup, align_group
from synpipe.engine.context import StageContext, raise_or_quarantine
from synpipe.errors import StageError
from synpipe.io.store import create_h5, read_recordings
from synpipe.recording import Recording
from synpipe.stages._common import write_json


def _align(group: tuple[str, list[Recording]], *, band: float, length: int, reference: str
           ) -> tuple[str, AlignedGroup]:
    name, recs = group
    return name, align_group([r.id for r in recs], [r.values for r in recs], band=band, length=length,
                             reference=reference)


def run(ctx: StageContext) -> None:
    ds = ctx.vars["dataset"]
    ac = ctx.params[f"datasets.{ds}.align"]
    recs = read_recordings(ctx.inputs["recordings"])
    if not recs:
        raise StageError(f"{ds}: expected recordings to align, got none")
    groups: dict[str, list[Recording]] = defaultdict(list)
    for r in sorted(recs, key=lambda r: r.id):
        groups[str(r.meta.get(ac["by"], "all"))].append(r)
    items = sorted(groups.items())
    fn = functools.partial(_align, band=ac["band"], length=ac["length"], reference=ac["reference"])
    results, failures = ctx.map(fn, items, desc="aligning", labels=[f"{ac['by']}={k}" for k, _ in items])
    raise_or_quarantine(failures, ctx.param("on_error"))
    done = [r for r in results if r is not None]
    joints = list(recs[0].joint_names)
    with create_h5(ctx.out / "aligned.h5", track_order=True) as f:
        f.attrs["joint_names"] = joints
        f.attrs["length"] = ac["length"]
        f.attrs["by"] = ac["by"]
        f.create_dataset("X", data=np.concatenate([g.X for _, g in done]), track_times=False)
        f.create_dataset("X_time", data=np.concatenate([g.X_time for _, g in done]), track_times=False)
        f.create_dataset("cost", data=np.concatenate([g.costs for _, g in done]), track_times=False)
        f.attrs["ids"] = [i for _, g in done for i in g.ids]
        f.attrs["groups"] = [name for name, g in done for _ in g.ids]
        paths = f.create_group("paths", track_order=True)
        for _, g in done:
            for i, p in zip(g.ids, g.paths, strict=True):
                paths.create_dataset(i, data=p, track_times=False)
        refs = f.create_group("references", track_order=True)
        for name, g in done:
            d = refs.create_dataset(name, data=g.reference_curve, track_times=False)
            d.attrs["reference"] = g.reference
    summary = {}
    for name, g in done:
        spread_before = float(np.mean(np.var(g.X_time, axis=0)))
        spread_after = float(np.mean(np.var(g.X, axis=0)))
        summary[name] = {"n": len(g.ids), "reference": g.reference, "cost_mean": float(g.costs.mean()),
                         "cost_max": float(g.costs.max()), "variance_time_normalised": spread_before,
                         "variance_aligned": spread_after}
    write_json(ctx.out / "align.json", {"dataset": ds, "by": ac["by"], "reference": ac["reference"],
                                        "band": ac["band"], "length": ac["length"], "joint_names": joints,
                                        "groups": summary, "failed": [f.item for f in failures]})
    n = sum(len(g.ids) for _, g in done)
    ctx.note(f"{n} recording(s) in {len(done)} group(s) aligned to {ac['length']} frames "
             f"({ac['reference']}, band {ac['band']:g})")
