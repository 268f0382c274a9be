"""figures: one dataset's own figures and tables, drawn as soon as its models are evaluated.

The latent-dimension sweep, the explained variance and reconstruction error, the decoded
postures, and what each of its models' kinds draws (their ``report`` hooks in
:mod:`synpipe.models`).  One instance per dataset, so a dataset's figures are drawn while other
datasets are still being retargeted or trained (they were most of the report's time), and a
change to one dataset redraws only its own.  The report copies the PNGs and reads
``figures.json``: the figures' captions, files and their hashes (so that a redrawn figure is a
changed input of the report), and the kinds' extra tables (each in ``table_<k>.parquet``
beside it).
"""

from __future__ import annotations

import dataclasses
import importlib
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from synpipe.engine.context import StageContext
from synpipe.engine.hashing import hash_file
from synpipe.joints import CYBERGLOVE_SENSORS
from synpipe.models import adapter, kind_spec
from synpipe.models._metrics import normalise_metrics
from synpipe.models._report import ReportContext, Table
from synpipe.report.figures import (
    alignment_figure,
    deferred_saves,
    error_figure,
    joint_map_frame_figure,
    render_figure,
    retarget_frame_figure,
    retarget_residual_figure,
    shown_note,
    trajectory_figure,
    variance_figure,
)
from synpipe.report.latent_figures import posture_grid_figure, sweep_figure
from synpipe.stages._common import read_aligned, read_json, write_json

__all__ = ["run"]


def run(ctx: StageContext) -> None:
    dataset = ctx.vars["dataset"]
    parts = [pd.read_parquet(p) for _, p in ctx.inputs["metrics"]]
    (ctx.out / "figures").mkdir()
    figs: list[tuple[str, str]] = []
    tables: list[Table] = []
    colors, dpi = list(ctx.param("report.colors")), int(ctx.param("report.dpi"))
    models = {inst.partition(":")[2]: read_json(p) for inst, p in ctx.inputs["models"]}
    arrays = dict(ctx.inputs["model_arrays"])
    examples = {inst.partition(":")[2]: p for inst, p in ctx.inputs["examples"]}
    metrics = pd.DataFrame()
    with deferred_saves() as pending:
        if parts:  # every model of the dataset dropped (on_error: skip): no model figures
            metrics = normalise_metrics(pd.concat(parts, ignore_index=True))
            item = DatasetFigures(dataset=dataset, out=ctx.out, metrics=metrics, models=models, arrays=arrays,
                                  examples=examples, sweeps=[read_json(p) for _, p in ctx.inputs["sweeps"]],
                                  colors=colors, dpi=dpi)
            figs, tables = dataset_figures(item)
        units = str(metrics.joint_units.iloc[0]) if len(metrics) else "rad"
        figs += upstream_figures(ctx, dataset, units, colors, dpi)
        generated_figures(ctx, ReportContext(out=ctx.out, metrics=metrics, arrays=arrays, examples=examples,
                                             models=models, colors=colors, dpi=dpi, figs=figs, tables=tables))
    # drawn here, one after another: the datasets' instances are what runs at once (a map would
    # pickle each figure to another worker: 0.07-0.27 CPU-s for a 2 x 3 panel figure that takes
    # about 1 CPU-s to draw)
    for k, drawn in enumerate(pending):
        ctx.report_progress(f"figures {k}/{len(pending)}")
        render_figure(drawn)
    listed = []
    for k, (title, text, df, download) in enumerate(tables):
        df.to_parquet(ctx.out / f"table_{k}.parquet")
        listed.append({"title": title, "text": text, "rows": f"table_{k}.parquet", "download": download,
                       "hash": hash_file(ctx.out / f"table_{k}.parquet")})
    # every file's hash in the JSON the report reads: a figure that changes (new colours) changes
    # the report's input, so the report publishes it
    write_json(ctx.out / "figures.json", {
        "dataset": dataset, "figures": [[c, f, hash_file(ctx.out / f)] for c, f in figs], "tables": listed})
    ctx.note(f"{len(figs)} figure(s), {len(tables)} table(s)")


def upstream_figures(ctx: StageContext, dataset: str, units: str, colors: list[str],
                     dpi: int) -> list[tuple[str, str]]:
    """The dataset's retargeting figures (residual distributions, one retargeted frame) and its
    alignment figure, from those stages' outputs (optional inputs: a dataset without them has
    none).  Drawn here, not by the report: they were half of the report's figures, drawn at the
    end of the run while nothing else could run beside them."""
    figs: list[tuple[str, str]] = []
    summary_path = ctx.inputs.get("retarget")
    if summary_path is not None:
        summary = read_json(summary_path)
        if "residual_hist_mm" in summary:
            f = f"figures/{dataset}_retarget_residuals.png"
            figs.append((retarget_residual_figure(summary, ctx.out / f, colors, dpi), f))
    frame_path = ctx.inputs.get("frame")
    if frame_path is not None:
        with np.load(frame_path) as z:
            fr = {k: z[k] for k in z.files}
        f = f"figures/{dataset}_retargeted_frame.png"
        head = (f"{dataset}: recording {fr['recording']}, frame {int(fr['frame'])} retargeted onto "
                f"{fr['robot']}")
        if "points" not in fr:
            cap = head + " (the robot channels mapped from the glove angles)"
            joint_map_frame_figure(fr, ctx.out / f, cap, colors, dpi)
        else:
            tips = ", the measured fingertips mapped into its frame" if fr["targets"].size else ""
            cap = head + f" (the robot from its forward kinematics{tips})"
            retarget_frame_figure(fr, ctx.out / f, cap, colors, dpi)
        figs.append((cap, f))
    align_path, aligned_path = ctx.inputs.get("align"), ctx.inputs.get("aligned")
    if align_path is not None and aligned_path is not None:
        summary = read_json(align_path)
        data = read_aligned(aligned_path)
        group = sorted(summary["groups"])[0]
        f = f"figures/{dataset}_alignment.png"
        shown = alignment_figure(data, group, ctx.out / f, colors, dpi, units=units)
        figs.append((f"{dataset}, {summary['by']} {group}: time-normalised and DTW-aligned motions "
                     f"(reference {summary['groups'][group]['reference']}, band {summary['band']:g}), "
                     "warping paths and costs" + shown_note(shown, data["joint_names"], "joints",
                                                             "that vary most across the group"), f))
    return figs


def generated_figures(ctx: StageContext, rc: ReportContext) -> None:
    """Each generated motion's figures: its kind's own (the adapter's ``report_generated`` hook),
    then, unless the hook says there is none, the common one of the generated motion against the
    demonstration; added to ``rc``'s figures and tables."""
    for (_, sp), (_, ep) in zip(ctx.inputs["generated"], ctx.inputs["generated_examples"], strict=True):
        summary = read_json(sp)
        with np.load(ep) as z:
            ex = {k: z[k] for k in z.files}
        dataset, model = summary["dataset"], summary["model"]
        m = rc.models.get(f"{dataset}/{model}")
        hook = getattr(adapter(m["kind"]), "report_generated", None) if m else None
        # the kind's own figures of its motions, and what the common one says (None: no common one)
        common: dict[str, Any] | None = hook(rc, summary, ex) if hook is not None else {}
        if common is None or not ex["recorded"].size:
            continue
        rel, path = rc.figure(f"{dataset}_{model}_generated.png")
        cap = common.get("caption", f"{dataset}/{model}: a motion generated in synergy space "
                         f"({summary['kind']}; the dashed line) against the human demonstration of test "
                         f"recording {ex['id']}")
        shown = trajectory_figure(ex, path, cap, rc.colors, rc.dpi,
                                  labels=common.get("labels", ("demonstration", "generated")),
                                  xlabel=common.get("xlabel", "time (s)"))
        rc.add(cap + shown_note(shown, [str(n) for n in ex["joint_names"]]), rel)


@dataclasses.dataclass(frozen=True)
class DatasetFigures:
    """What one dataset's own figures are drawn from."""

    dataset: str
    out: Path
    metrics: pd.DataFrame
    models: dict[str, dict[str, Any]]
    arrays: dict[str, Path]
    examples: dict[str, Path]
    sweeps: list[dict[str, Any]]
    colors: list[str]
    dpi: int


def dataset_figures(item: DatasetFigures) -> tuple[list[tuple[str, str]], list[Table]]:
    """One dataset's figures (latent dimension, variance, error, and its models' kinds' own) and
    tables: (caption, file) pairs and tables; the figures are saved through :func:`deferred_saves`
    where the caller collects them."""
    figs: list[tuple[str, str]] = []
    tables: list[Table] = []
    dataset, metrics, colors, dpi = item.dataset, item.metrics, item.colors, item.dpi
    _latent_figures(item.out, dataset, item.models, item.examples, item.sweeps, figs, colors, dpi)
    if ((metrics.dataset == dataset) & (metrics.metric == "explained_variance_ratio")
            & (metrics.split == "train")).any():  # a neural model alone has no variance per component
        f = f"figures/{dataset}_variance.png"
        variance_figure(metrics, dataset, item.out / f, colors, dpi)
        figs.append(("Explained variance per synergy and cumulative (training split)", f))
    f = f"figures/{dataset}_error.png"
    error_figure(metrics, dataset, item.out / f, colors, dpi)
    figs.append(("Reconstruction error against the number of synergies (test split): in % of the "
                 "maximum joint angle (left) and as MSE on a log axis (right) down to 1e-6 of its "
                 "largest value (below it: numerical zeros once every synergy is kept, left off the "
                 "axis)", f))
    rc = ReportContext(out=item.out, metrics=metrics, arrays=item.arrays, examples=item.examples,
                       models=item.models, colors=colors, dpi=dpi, figs=figs, tables=tables)
    by_adapter: dict[str, list[dict[str, Any]]] = {}  # the dataset's models, per adapter, in order
    for _, m in sorted(item.models.items()):
        if m["dataset"] == dataset:
            by_adapter.setdefault(kind_spec(m["kind"]).module, []).append(m)
    for module, ms in by_adapter.items():
        hook = getattr(importlib.import_module(module), "report", None)
        if hook is not None:
            hook(rc, dataset, ms)
    return figs, tables


def _latent_figures(out: Path, dataset: str, models: dict[str, Any], examples: dict[str, Path],
                    sweeps: list[dict[str, Any]], figs: list[tuple[str, str]], colors: list[str],
                    dpi: int) -> None:
    """Fig. 2 (latent dimension), the training curves and the 5×5 decoded grids of one dataset."""
    mine = [s for s in sweeps if s["dataset"] == dataset]
    if mine:
        f = f"figures/{dataset}_latent_dimension.png"
        sweep_figure(mine, out / f, colors, dpi)
        figs.append(("Validation error in % of the maximum joint angle (100·RMSE / max|q|) against the "
                     "latent dimension, one model per dimension (seed 000, Fig. 2; the MSE is in "
                     "sweep.parquet)", f))
    grids = {}
    for inst, m in sorted(models.items()):
        if m["dataset"] != dataset or inst not in examples or \
                tuple(m.get("joint_names", ())) != tuple(CYBERGLOVE_SENSORS):
            continue
        with np.load(examples[inst]) as z:
            if "grid_postures" in z.files and z["grid_postures"].shape[-1] == 22:
                grids[f"{m['model']} ({m['kind']})"] = z["grid_postures"]
    if grids:
        f = f"figures/{dataset}_decoded_grid.png"
        posture_grid_figure(grids, out / f, f"{dataset}: postures decoded from a 5×5 grid over the "
                            "first two latent axes (seed 001, Fig. 3)", dpi)
        figs.append(("Postures decoded from a 5×5 grid over the first two latent axes of each model, drawn "
                     "from the hand model's forward kinematics (fingertips, back of the hand view; "
                     "seed 001, Fig. 3)", f))
