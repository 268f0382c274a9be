"""report: metrics.parquet, figures, index.html and the model exports."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from synpipe.core.metric_names import SWEEP_COLUMNS, schema_metadata
from synpipe.engine.context import StageContext, raise_or_quarantine
from synpipe.errors import StageError
from synpipe.io.matlab import write_mat
from synpipe.io.model_store import load_model
from synpipe.io.published import read_coefficients, write_published
from synpipe.io.store import iter_recordings, read_recordings
from synpipe.models import adapter
from synpipe.models._export import common_fields
from synpipe.models._metrics import METRIC_COLUMNS, metrics_frame, normalise_metrics
from synpipe.models._report import Table
from synpipe.report.figures import (
    deferred_saves,
    render_figure,
)
from synpipe.report.grasp_figures import (
    GRASP_COLUMNS,
    LEARNING_COLUMNS,
    epsilon_figure,
    grasp_summary_table,
    learning_figure,
    learning_summary_table,
)
from synpipe.report.html import render_index
from synpipe.report.tables import (
    align_table,
    generate_table,
    geodesic_table,
    headline_table,
    motion_metric_rows,
    motion_table,
    retarget_table,
    smoothness_table,
    sweep_display_table,
    sweep_table,
)
from synpipe.stages._common import read_aligned, read_figures, read_json
from synpipe.stages._quality import assess, status_by_model

__all__ = ["DOWNLOADS", "METRIC_COLUMNS", "read_aligned", "run", "write_table"]

#: The report's tables in the order its downloads list them; each only where it has rows.
DOWNLOADS = ["metrics.parquet", "quality.parquet", "retarget.parquet", "align.parquet", "generate.parquet",
             "geodesics.parquet", "sweep.parquet", "grasp.parquet", "grasp_learning.parquet",
             "coupling.parquet"]


def write_table(df: pd.DataFrame, path: Path, downloads: list[str],
                metadata: dict[bytes, bytes] | None = None) -> None:
    """``df`` as Parquet at ``path`` and listed among the report's downloads, unless it has no rows
    (then neither: no empty tables); ``metadata`` joins the schema's (a glossary)."""
    if not len(df):
        return
    table = pa.Table.from_pandas(df, preserve_index=False)
    if metadata:
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), **metadata})
    pq.write_table(table, path)
    downloads.append(path.name)


def run(ctx: StageContext) -> None:
    with deferred_saves() as pending:
        _run(ctx, pending)


def _render_figures(ctx: StageContext, pending: list[tuple[Any, str, int]]) -> None:
    """Draw the collected figures at once, as a map over the executor's workers."""
    items = list(pending)
    pending.clear()
    _, failures = ctx.map(render_figure, items, desc="figures",
                          labels=[Path(p).name for _, p, _ in items])
    raise_or_quarantine(failures, "fail")


def _run(ctx: StageContext, pending: list[tuple[Any, str, int]]) -> None:
    colors, dpi, title = ctx.cosmetic["colors"], ctx.cosmetic["dpi"], ctx.cosmetic["title"]
    parts = [pd.read_parquet(p) for _, p in ctx.inputs["metrics"]]
    if not parts and not ctx.inputs.get("dropped"):
        raise StageError("report: expected results of at least one model, got none")
    # every model dropped (on_error: skip): the report still says what was dropped, and why
    metrics = (normalise_metrics(pd.concat(parts, ignore_index=True)) if parts else
               metrics_frame([], dataset="", model="", variant="", units="rad", k_head=0))
    gen_summaries = [read_json(p) for _, p in ctx.inputs["generated"]]
    motions = motion_table(gen_summaries)
    units = {(m, n): u for m, n, u in metrics[["dataset", "model", "joint_units"]].drop_duplicates()
             .itertuples(index=False)}
    if len(motions):
        metrics = pd.concat([metrics, motion_metric_rows(motions, units)], ignore_index=True)
    downloads: list[str] = []
    # no NaN or inf in the published table: an undefined number (no count of synergies reaches 90 %)
    # is a missing row; one that came out non-finite fails its quality check (non_finite); the
    # glossary of its metrics in the schema metadata (synpipe.core.metric_names, docs/metrics.md)
    write_table(metrics[np.isfinite(metrics.value.to_numpy(dtype=np.float64))][METRIC_COLUMNS]
                .reset_index(drop=True), ctx.out / "metrics.parquet", downloads, schema_metadata())
    figdir = ctx.out / "figures"
    figdir.mkdir()
    (ctx.out / "models").mkdir()
    models = {}
    arrays = dict(ctx.inputs["model_arrays"])
    for inst, p in ctx.inputs["models"]:
        m = read_json(p)
        models[inst.partition(":")[2]] = m
        shutil.copyfile(p, ctx.out / "models" / f"{m['dataset']}.{m['model']}.json")
        hook = getattr(adapter(m["kind"]), "export", None)  # files beside the JSON (a .pt)
        if hook is not None:
            hook(ctx.out / "models", m, arrays[inst])
        write_mat(ctx.out / "models" / f"{m['dataset']}.{m['model']}.mat", _mat_fields(m, arrays[inst]))
    _publish_data(ctx, models)
    figures: dict[str, list[tuple[str, str]]] = {}
    sweeps = [read_json(p) for _, p in ctx.inputs["sweeps"]]
    prim_tables: list[Table] = []
    # each dataset's own figures and tables, drawn by its figures instance (synpipe.stages.figures)
    for _, p in sorted(ctx.inputs["figures"]):
        dataset, figs, tables = read_figures(p)
        if not figs:  # none of its models was evaluated
            continue
        figures[dataset] = figs
        prim_tables.extend(tables)
        for _, f in figs:
            shutil.copyfile(Path(p).parent / f, ctx.out / f)
    summaries = [read_json(p) for _, p in ctx.inputs["retarget"]]
    retarget = retarget_table(summaries)
    coupling = pd.DataFrame(
        [{"dataset": sm["dataset"], **d} for sm in summaries for d in sm.get("coupling_differences", [])],
        columns=["dataset", "joint", "urdf_joint", "motor", "kind", "eq1", "urdf", "relative"])
    write_table(retarget, ctx.out / "retarget.parquet", downloads)
    write_table(coupling, ctx.out / "coupling.parquet", downloads)
    if len(coupling):
        prim_tables.append((
            "SVH coupling: seed 004 eq. (1) against the URDF",
            "Where the multiples of each motor's reference joint in seed 004's eq. (1) differ (by more "
            "than 0.1 %) from the SVH URDF's mimic multipliers (eq1, urdf; relative = urdf / eq1 - 1). "
            "A dataset retargets with the URDF's unless robot_options sets coupling: eq1. Rows in",
            coupling, "coupling.parquet"))
    # the retargeting's and the alignment's figures are the dataset's figures instance's (above)
    align_summaries = [read_json(p) for _, p in ctx.inputs["align"]]
    aligned = align_table(align_summaries)
    write_table(aligned, ctx.out / "align.parquet", downloads)
    generated = generate_table(gen_summaries)
    write_table(generated, ctx.out / "generate.parquet", downloads)
    # each generated motion's figures are its dataset's figures instance's (synpipe.stages.figures)
    grasps, learning = _grasp_section(ctx, figures, prim_tables, colors, dpi, downloads)
    # every quarantine row with the dataset it belongs to (derive:<dataset>)
    rows = [{**q, "dataset": inst.partition(":")[2]}
            for inst, p in ctx.inputs["quarantine"] for q in read_json(p)]
    quarantine = [q for q in rows if q.get("kind") != "ignored"]
    ignored = [q for q in rows if q.get("kind") == "ignored"]
    excluded = {inst.partition(":")[2]: read_json(p).get("excluded", {}) for inst, p in ctx.inputs["splits"]}
    quality = assess(
        ctx.param("quality"), metrics=metrics, retarget=summaries,
        derive=[read_json(p) for _, p in ctx.inputs["derived"]],
        quarantine={inst.partition(":")[2]: read_json(p) for inst, p in ctx.inputs["quarantine"]},
        generated=gen_summaries,
        aligned=[(s["dataset"], read_aligned(p)) for (_, p), s in zip(ctx.inputs["aligned"], align_summaries,
                                                                      strict=True)],
        dropped=ctx.inputs.get("dropped", []), excluded=excluded, grasps=grasps, learning=learning)
    write_table(quality, ctx.out / "quality.parquet", downloads)
    head = headline_table(metrics)
    head.insert(2, "status", status_by_model(quality, list(zip(head.dataset, head.model, strict=True))))
    sweep = sweep_table(sweeps)
    # long: dataset, model, dim, metric, value, units
    write_table(sweep, ctx.out / "sweep.parquet", downloads, schema_metadata(SWEEP_COLUMNS))
    smooth = smoothness_table(metrics)
    geodesics = geodesic_table(gen_summaries)
    write_table(geodesics, ctx.out / "geodesics.parquet", downloads)
    extra = [
        ("Motions between key configurations (seed 000, Table II)",
         "Joint-angle MSE (rad², posture joints) of the reconstruction, of straight latent lines "
         "(Euclidean) and of geodesics (Riemannian) between the key configurations of a segmented test "
         "demonstration, both re-timed by the same minimum-jerk law, against the demonstration (ground "
         "truth) and against the reconstruction. Also in", motions, "metrics.parquet"),
        *([("Table II: where the latent paths go",
            "Per segment between two key configurations: whether the geodesic solver converged and how "
            "(method fixed_point: it solves the geodesic ODE; fixed_point+minimise: the fixed point did not, "
            "and the energy minimiser's curve counts as converged where it is a critical point of the "
            "discrete energy; stationarity: how far each curve is from one, 0 at a critical point, of order "
            "1 for a generic curve: a converged fixed point far from 0 says that the two discretisations "
            "differ there, the nodes being coarse for the metric), the "
            "geodesic's energy over the straight line's, how far each path leaves the data (the largest "
            "distance from a point of the path to the nearest test code, over the codes' RMS radius: 0 "
            "passes through codes, 0.3 is 30 % of the data's radius off it) and the mean metric "
            "volume ½ log det M between the end points of each path beside the codes' median. A path "
            "that leaves the codes, or crosses a volume far from the data's (a wall of the decoder's "
            "σ, high; a collapse, low), decodes postures where the decoder was never trained: where a "
            "Riemannian motion is worse than a straight one in Table II, these rows say which segment "
            "and how. Rows in",
            geodesics, "geodesics.parquet")] if len(geodesics) else []),
        *([("Latent dimension (seed 000, Fig. 2)", "Reconstruction error on the validation split of one "
            "model per latent dimension: in % of the maximum joint angle (100·RMSE / max|q|, as seed 000 "
            "plots it) and as MSE (posture joints, data units²). Long format (dataset, model, dim, metric, "
            "value, units) in",
            sweep_display_table(sweep), "sweep.parquet")] if len(sweep) else []),
        ("Latent smoothness and regrasps (seeds 000, 001)",
         "S and V: mean and variance over a grid of the training codes' bounding box of s_i, the mean "
         "joint-space distance between D(z_i) and its 3^d − 1 surrounding vertices (seed 001: "
         "neighbourhood full; a model with smoothness.neighbourhood: axis uses its 2·d axis neighbours, "
         "and says so in the neighbourhood column; a PCA's V is exactly 0); posture variation: mean "
         "distance between postures 0.1 apart in latent space; regrasps: straight latent lines between "
         "the final postures of two grasp types, decoded: largest over mean step (1 = uniform) and path "
         "length over the straight joint-space distance (1 = straight). Rows in", smooth, "metrics.parquet"),
        *prim_tables,
    ]
    _render_figures(ctx, pending)
    (ctx.out / "index.html").write_text(render_index(
        title=title, name=ctx.param("name"), headline=head, figures=figures, retarget=retarget,
        aligned=aligned, generated=generated, tables=extra,
        models=sorted(f"models/{m['dataset']}.{m['model']}.json" for m in models.values()),
        quarantine=quarantine, ignored=ignored, quality=quality, thresholds=ctx.param("quality"),
        dropped=ctx.inputs.get("dropped", []), excluded=excluded,
        downloads=[d for d in DOWNLOADS if d in downloads], root=ctx.out))
    ctx.note(f"{len(metrics)} metric rows, {sum(len(v) for v in figures.values())} figures")


def _mat_fields(m: dict[str, Any], model_npz: Path) -> dict[str, Any]:
    """The MAT-file of one model: its kind's ``matlab`` hook, else what every model has and a note."""
    hook = getattr(adapter(m["kind"]), "matlab", None)
    if hook is not None:
        fields: dict[str, Any] = hook(m, load_model(model_npz))
        return fields
    return {**common_fields(m, joint_names=list(m.get("joint_names", [])), units=str(m.get("units", ""))),
            "note": f"kind {m['kind']} has no MATLAB export of its synergies; see the model's JSON export"}


def _publish_data(ctx: StageContext, models: dict[str, dict[str, Any]]) -> None:
    """``data/<dataset>.h5``: every dataset's processed recordings, the per-recording coefficients of
    its linear models and its generated motions (:mod:`synpipe.io.published`)."""
    (ctx.out / "data").mkdir()
    splits = {inst.partition(":")[2]: read_json(p)["assignment"] for inst, p in ctx.inputs["splits"]}
    coefs = dict((inst.partition(":")[2], p) for inst, p in ctx.inputs.get("coefficients", []))
    gen = sorted((inst.partition(":")[2].partition("/"), p)
                 for inst, p in ctx.inputs.get("generated_motions", []))
    for inst, p in ctx.inputs.get("processed", []):
        ds = inst.partition(":")[2]
        synergies = []
        for key, m in sorted(models.items()):
            c = read_coefficients(coefs[key]) if m["dataset"] == ds and key in coefs else None
            if c is not None:
                attrs = {"kind": str(m["kind"]), "n_synergies": int(next(iter(c.values())).shape[1]),
                         "model_file": f"models/{ds}.{m['model']}.mat"}
                synergies.append((str(m["model"]), attrs, c))
        write_published(ctx.out / "data" / f"{ds}.h5", dataset=ds, run=str(ctx.param("name")),
                        recordings=iter_recordings(p), splits=splits.get(ds, {}), synergies=synergies,
                        generated=[(model, read_recordings(g)) for (d, _, model), g in gen if d == ds])


def _grasp_section(ctx: StageContext, figures: dict[str, list[tuple[str, str]]],
                   tables: list[Table], colors: list[str], dpi: int,
                   downloads: list[str]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """grasp.parquet and grasp_learning.parquet (every dataset's rows), the ε and learning figures,
    the example pictures and the two summary tables (issue 16); returns the two tables."""
    grasps = pd.concat([pd.read_parquet(p) for _, p in ctx.inputs.get("grasps", [])] or
                       [pd.DataFrame(columns=GRASP_COLUMNS)], ignore_index=True)
    write_table(grasps, ctx.out / "grasp.parquet", downloads)
    learning = pd.concat([pd.read_parquet(p) for _, p in ctx.inputs.get("learning", [])] or
                         [pd.DataFrame(columns=LEARNING_COLUMNS)], ignore_index=True)
    write_table(learning, ctx.out / "grasp_learning.parquet", downloads)
    if len(grasps):
        tables.append((
            "Grasps in simulation (seed 002, IV-B and Fig. 4)",
            "Every grasp executed in MuJoCo: played to 90 % of its closing, then each joint closed on until "
            "its links touch the object; ε (Ferrari–Canny L1, 8-edge friction cones, torques over the "
            "object's largest radius) of the final grasp; held: the object stayed within 1 cm and 10° of "
            "where it was held under gravity out of the palm and ±1 g shakes along the palm's axes; not ok: "
            "the grasp's verdict names a problem (no contact, interpenetration over the tolerance, a "
            "finger that never touched, dropped). Seed 002's ε beside ours. Rows per grasp in",
            grasp_summary_table(grasps), "grasp.parquet"))
        _per_dataset(epsilon_figure, grasps, "grasp_epsilon", ctx.out, figures, colors, dpi)
    not_run = []
    for _, p in ctx.inputs.get("grasp_summaries", []):
        summary = read_json(p)
        ds = summary["dataset"]
        not_run += [{"dataset": ds, "grasp": f["item"], "why": f["message"]}
                    for f in summary.get("failed", [])]
        folder = Path(p).parent / "pictures"
        for pic in summary.get("pictures", []):
            rel = f"figures/{ds}_grasp_{pic['file']}"
            shutil.copyfile(folder / pic["file"], ctx.out / rel)
            held = "held" if pic["success"] else "did not hold"
            figures.setdefault(ds, []).append((
                f"{ds}: {pic['source']} {pic['grasp_type'].replace('_', ' ')} grasp {pic['recording']} on "
                f"the {pic['object']}, simulated on the {summary['hand']} hand: ε = {pic['epsilon']:.3f}, "
                f"{held} "
                f"({pic['verdict']}; drawn with {pic['drawn_with']}; the best of its type and source)", rel))
    if not_run:
        tables.append(("Grasps not executed", "Trajectories the grasp stage left out under on_error: skip, "
                       "each with its reason; also in", pd.DataFrame(not_run), "grasp.json"))
    if len(learning):
        tables.append((
            "Learning in synergy space (seed 004, section 3 and Fig. 7)",
            "For every held-out object: the synergy coefficients a network predicts from the object's "
            "features (shape, extents, grasp type), executed (network), and after PI² updates (K samples, "
            "probability-weighted mean, Σ decayed by γ; cost -ε + 10³ on failure). Rows per update in",
            learning_summary_table(learning), "grasp_learning.parquet"))
        _per_dataset(learning_figure, learning, "grasp_learning", ctx.out, figures, colors, dpi)
    return grasps, learning


def _per_dataset(draw: Any, table: pd.DataFrame, name: str, out: Path,
                 figures: dict[str, list[tuple[str, str]]], colors: list[str], dpi: int) -> None:
    """``draw(table, dataset, path, colors, dpi) -> caption`` for every dataset of ``table``, as
    ``figures/<dataset>_<name>.png``."""
    for ds in sorted(table.dataset.unique()):
        f = f"figures/{ds}_{name}.png"
        figures.setdefault(ds, []).append((draw(table, ds, out / f, colors, dpi), f))
