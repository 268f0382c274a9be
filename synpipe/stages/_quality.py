"""The report's quality verdicts: the stages' measurements judged by :mod:`synpipe.core.quality`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from synpipe.core.quality import QUALITY_COLUMNS, SEVERITY, Judge, Status


def assess(thresholds: Mapping[str, Mapping[str, float | None]], *, metrics: pd.DataFrame,
           retarget: Sequence[Mapping[str, Any]], derive: Sequence[Mapping[str, Any]],
           quarantine: Mapping[str, Sequence[Mapping[str, Any]]], generated: Sequence[Mapping[str, Any]],
           aligned: Sequence[tuple[str, Mapping[str, Any]]], dropped: Sequence[Mapping[str, str]],
           excluded: Mapping[str, Mapping[str, str]], grasps: pd.DataFrame | None = None,
           learning: pd.DataFrame | None = None) -> pd.DataFrame:
    """Every check of one pipeline run, one row each (:data:`QUALITY_COLUMNS`).

    ``quarantine`` and ``excluded`` are by dataset (its quarantine list; the recordings the split
    left out, with why); ``aligned`` pairs a dataset with its aligned motions (``X``, ``ids``,
    ``joint_names``); ``dropped`` are the instances ``on_error: skip`` left out, with their errors.
    """
    j = Judge(thresholds)
    for d in sorted(derive, key=lambda s: s["dataset"]):
        j.recordings(str(d["dataset"]), d)
    for ds, rows in sorted(quarantine.items()):
        j.inputs(ds, rows)
    for s in sorted(retarget, key=lambda s: s["dataset"]):
        j.retarget(s)
    for ds, data in sorted(aligned, key=lambda a: a[0]):
        j.aligned(ds, np.asarray(data["X"]), data["ids"], data["joint_names"])
    for (ds, model), df in metrics.groupby(["dataset", "model"], sort=True):
        j.model_metrics(str(ds), str(model), df)
    for s in sorted(generated, key=lambda s: (s["dataset"], s["model"])):
        j.generated(s)
    if grasps is not None and len(grasps):
        for (ds, src), df in grasps.groupby(["dataset", "source"], sort=True):
            j.grasps(str(ds), str(src), df)
    if learning is not None and len(learning):
        for ds, df in learning.groupby("dataset", sort=True):
            j.grasp_learning(str(ds), df)
    for ds, ex in sorted(excluded.items()):
        for rid, why in sorted(ex.items()):
            j.note(ds, "", "recordings_quarantined", 0, Status.OK, f"{rid}: {why}")
    by_root: dict[str, list[Mapping[str, str]]] = {}
    for d in dropped:
        by_root.setdefault(str(d["failed"]), []).append(d)
    for root, ds_rows in sorted(by_root.items()):
        d = ds_rows[0]
        after = sorted({str(x["instance"]) for x in ds_rows} - {root})
        msg = f"{root} failed: {d['message']}" + (f" (not run after it: {', '.join(after)})" if after else "")
        j.note(str(d.get("dataset", "")), str(d.get("model", "")), "dataset_dropped", 1, Status.FAIL, msg)
    out = j.frame()
    return out if len(out) else pd.DataFrame(columns=QUALITY_COLUMNS)


def status_by_model(quality: pd.DataFrame, pairs: Sequence[tuple[str, str]]) -> list[str]:
    """The worst status of each (dataset, model): its own checks and its dataset's (model "")."""
    out = []
    for ds, model in pairs:
        sel = quality[(quality.dataset == ds) & quality.model.isin(["", model])]
        out.append(max(sel.status, key=lambda s: SEVERITY[Status(s)], default=Status.OK.value))
    return [str(s) for s in out]
