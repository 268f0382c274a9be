"""The glossary of ``metrics.parquet``: every metric name, what it means, its units, its seed.

One registry (:data:`METRICS`) for every number the evaluating stages and the report write;
:func:`synpipe.models._metrics.metrics_frame` fills the ``units`` column from it and refuses a
name it does not hold, the report writes it into the Parquet file's schema metadata, and
``docs/metrics.md`` is rendered from it (:func:`glossary_markdown`; a test keeps the page equal
to the registry).

A name carries no units and no parameter: the units are in the ``units`` column (written from
:attr:`Metric.units`, where ``{q}`` stands for the dataset's joint units, ``rad`` or ``m``), and
what a family of rows varies over is in the columns of :data:`QUALIFIERS` (the primitive, the
conditioning, the grasp type, the number of kernels); the long table keeps one value per row.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass

#: The columns of ``metrics.parquet``, in order, and what each holds.
COLUMNS: dict[str, str] = {
    "dataset": "the dataset (a key of the config's `datasets`)",
    "model": "the model (a key of the dataset's `models`)",
    "variant": "what the model was fitted on (features, or the kind's own variant)",
    "joint_units": "the units of the dataset's joint values: `rad` (angles) or `m` (positions)",
    "split": "the split the number is measured on: `train`, `val` or `test`",
    "metric": "the metric's name (the glossary below)",
    "method": "the method or basis a family of rows compares (empty: the model itself)",
    "condition": "how the reproduction was conditioned, or what it is measured against (empty: none)",
    "task": "the grasp type or task the rows are restricted to (empty: all recordings of the split)",
    "n_kernels": "the number of kernels of the primitive (the kernel sweep only)",
    "n_synergies": "the number of synergies (latent dimensions) kept (empty: not per count)",
    "value": "the number (never NaN or inf: an undefined number has no row)",
    "units": "the units of `value` (`1`: a ratio or fraction; `count`; `%`)",
    "headline": "the row is at the model's configured number of synergies, or has none",
}

#: The columns of ``sweep.parquet`` (seed 000, Fig. 2: one model per latent dimension), in order.
SWEEP_COLUMNS: dict[str, str] = {
    "dataset": COLUMNS["dataset"], "model": COLUMNS["model"],
    "kind": "the model's kind (pca, ae, vae, ...)", "features": "what the models were fitted on",
    "split": "the split the error is measured on (`val`)", "dim": "the latent dimension of the model",
    "metric": "`mse` or `error_pct`, as in `metrics.parquet`", "value": COLUMNS["value"],
    "units": COLUMNS["units"],
}

#: The qualifier columns: the parameters a metric's rows vary over, out of the name.
QUALIFIERS = ("method", "condition", "task", "n_kernels")


@dataclass(frozen=True)
class Metric:
    """One metric of the glossary.

    ``units`` is a literal (``"%"``, ``"1"``, ``"count"``) or a template of the dataset's
    joint units ``{q}`` (``"{q}²"``: rad² for angles, m² for positions); ``qualifiers`` the
    columns of :data:`QUALIFIERS` its rows fill (the others are empty); ``seed`` the seed
    document (``../shared/seeds``) the metric comes from, ``"synpipe"`` for the project's own.
    """

    name: str
    meaning: str
    units: str
    seed: str
    qualifiers: tuple[str, ...] = ()

    def units_for(self, joint_units: str) -> str:
        """The units of this metric's values on a dataset in ``joint_units``."""
        return self.units.replace("{q}", joint_units)


_ERR = ("100·RMSE / max|q| over the split's evaluated frames and posture joints (max|q|: the largest "
        "absolute joint angle, or position for positional data)")
_PRIM_QUAL = ("method", "condition", "task")
_METRICS = [
    # reconstruction, every synergy model (seeds 000, 001, 002)
    Metric("mse", "reconstruction mean squared error over all evaluated frames and posture joints",
           "{q}²", "000"),
    Metric("mse_velocity", "reconstruction mean squared error of the velocity features "
           "(posture_velocity models)", "{q}²/s²", "000"),
    Metric("error_pct", f"reconstruction error, {_ERR}", "%", "002"),
    Metric("explained_variance_ratio", "variance explained by the n-th synergy alone (on val/test: "
           "the increase of the cumulative share)", "1", "001"),
    Metric("cumulative_explained_variance", "share of the variance (about the training mean) explained "
           "by the first n synergies", "1", "001"),
    Metric("n_synergies_for_85pct", "fewest synergies whose cumulative explained variance reaches 85 % "
           "(no row where none does)", "count", "001"),
    Metric("n_synergies_for_90pct", "fewest synergies whose cumulative explained variance reaches 90 % "
           "(no row where none does)", "count", "001"),
    Metric("n_recordings", "recordings in the split", "count", "synpipe"),
    Metric("n_frames", "frames evaluated (measured frames of the split's recordings)", "count", "synpipe"),
    # latent smoothness and regrasps (seeds 000, 001)
    Metric("latent_smoothness_S", "seed 001's S: mean over a grid of the training codes' bounding box "
           "of the mean joint-space distance between a decoded vertex and its 3^d − 1 surrounding "
           "vertices (the model's smoothness.neighbourhood, in the method column: full; axis: its "
           "2·d axis neighbours)", "{q}", "001", ("method",)),
    Metric("latent_smoothness_V", "seed 001's V: variance over the grid of that per-vertex distance",
           "{q}²", "001", ("method",)),
    Metric("posture_variation", "mean joint-space distance between postures decoded 0.1 latent "
           "units apart (10 000 random points of the training codes' box)", "{q}", "000"),
    Metric("regrasp_step_ratio", "straight latent lines between the final postures of two grasp types, "
           "decoded: largest step over mean step (1: uniform)", "1", "001"),
    Metric("regrasp_path_ratio", "the same regrasps: joint-space path length over the straight "
           "joint-space distance (1: straight)", "1", "001"),
    Metric("regrasp_pairs", "pairs of grasp types joined by a regrasp", "count", "001"),
    # motions between key configurations (seed 000, Table II)
    Metric("motion_mse", "mean squared error of a motion between the key configurations of a test "
           "demonstration; method: reconstruction, euclidean (straight latent line) or riemannian "
           "(geodesic); condition: against the ground_truth (the demonstration) or the reconstruction; "
           "task: the example action", "{q}²", "000", ("method", "condition", "task")),
    # manipulation synergies (seed 003, Figs. 3 and 4)
    Metric("sq_error", "square error of the training sets reconstructed from the first n synergies, per "
           "configuration; method: grasp_on_grasps, grasp_on_manipulation, recomputed, extended (the "
           "curves of seed 003's Figs. 3-4)", "{q}²", "003", ("method",)),
    Metric("sq_error_normalised", "sq_error over the total square deviation of the set about its mean",
           "1", "003", ("method",)),
    # kinematic synergy primitives (seed 002, IV-A)
    Metric("pca_error_pct", f"the PCA synergy representation alone, decode(s) against q: {_ERR}; task: "
           "one grasp type (empty: all)", "%", "002", ("task",)),
    Metric("primitive_error_pct", f"the primitive alone, decode(primitive(s)) against decode(s): {_ERR}; "
           "method: vmp, promp or dmp; condition: start_goal or via3 (three via-points)", "%", "002",
           _PRIM_QUAL),
    Metric("combined_error_pct", f"the synergies and the primitive in sequence, decode(primitive(s)) "
           f"against q: {_ERR}; method, condition and task as for primitive_error_pct", "%", "002",
           _PRIM_QUAL),
    Metric("kernel_sweep_error_pct", "primitive_error_pct of the VMP refitted with n_kernels kernels (all "
           "grasp types; train: in-sample)", "%", "002", ("method", "condition", "n_kernels")),
    Metric("n_grasp_types", "grasp types of the split with a primitive", "count", "002"),
    Metric("peak_joint_angle", "max|q|, the normaliser of the split's error percentages", "{q}", "002"),
]

#: Every metric ``metrics.parquet`` may hold, by name.
METRICS: dict[str, Metric] = {m.name: m for m in _METRICS}


def unregistered(names: Iterable[object]) -> list[str]:
    """The names of ``names`` that the glossary does not hold, sorted."""
    return sorted({str(n) for n in names} - set(METRICS))


def units_of(name: str, joint_units: str) -> str:
    """The units of metric ``name`` on a dataset in ``joint_units``; KeyError for an unknown name."""
    return METRICS[name].units_for(joint_units)


def glossary_rows() -> list[dict[str, str]]:
    """The glossary as rows (name, meaning, units, seed, qualifiers), in registry order."""
    return [{"metric": m.name, "meaning": m.meaning, "units": m.units.replace("{q}", "q"),
             "seed": m.seed, "qualifiers": ", ".join(m.qualifiers)} for m in _METRICS]


def schema_metadata(columns: dict[str, str] | None = None) -> dict[bytes, bytes]:
    """Parquet schema metadata, as JSON: the meanings of ``columns`` (those of ``metrics.parquet``
    by default) and the glossary of the metrics."""
    return {b"synpipe.columns": json.dumps(COLUMNS if columns is None else columns,
                                           ensure_ascii=False).encode(),
            b"synpipe.glossary": json.dumps(glossary_rows(), ensure_ascii=False).encode()}


def glossary_markdown() -> str:
    """``docs/metrics.md``: the columns of ``metrics.parquet`` and the glossary of its metrics."""
    def cell(s: str) -> str:
        return s.replace("|", "\\|")

    lines = [
        "# The metrics of `metrics.parquet`",
        "",
        "Generated from `synpipe/core/metric_names.py` (`python -m synpipe.core.metric_names > "
        "docs/metrics.md`); a test keeps this page equal to the registry. The same glossary is in the "
        "file's Parquet schema metadata (`synpipe.glossary` and `synpipe.columns`, JSON):",
        "",
        "```python",
        "import json, pyarrow.parquet as pq",
        "meta = pq.read_schema(\"reports/demo/metrics.parquet\").metadata",
        "glossary = json.loads(meta[b\"synpipe.glossary\"])",
        "```",
        "",
        "The table is long: one number per row. A name holds no units and no parameter: the units",
        "are in `units` (`q` below: the dataset's joint units, `joint_units`, so `q²` is rad² for",
        "joint angles and m² for positions), and what a family of rows varies over is in the columns",
        f"{', '.join(f'`{q}`' for q in QUALIFIERS)} (empty where they do not apply).",
        "Wall-clock times are not metrics: they are in the lock file (`synpipe status --timeline`),",
        "so a re-run writes the same file byte for byte.",
        "",
        "## Columns",
        "",
        "| column | meaning |",
        "|---|---|",
        *(f"| `{c}` | {cell(v)} |" for c, v in COLUMNS.items()),
        "",
        "`sweep.parquet` (one model per latent dimension, seed 000 Fig. 2) is long too, its metrics",
        "named as here; its columns are in its metadata as well:",
        "",
        "| column | meaning |",
        "|---|---|",
        *(f"| `{c}` | {cell(v)} |" for c, v in SWEEP_COLUMNS.items()),
        "",
        "## Metrics",
        "",
        "Seeds: the documents in `../shared/seeds/` (000 bimanual VAE, 001 conditional postural",
        "synergies, 002 kinematic synergy primitives, 003 in-hand manipulation synergies); `synpipe`:",
        "the project's own bookkeeping.",
        "",
        "| metric | meaning | units | seed | qualifiers |",
        "|---|---|---|---|---|",
        *(f"| `{r['metric']}` | {cell(r['meaning'])} | {r['units']} | {r['seed']} | {r['qualifiers']} |"
          for r in glossary_rows()),
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    print(glossary_markdown(), end="")
