"""The headline tables of the report, computed from the long metrics table.

The same function feeds ``index.html`` and the CI check against
``tests/expected/``, so what the report shows is what CI compares.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from synpipe.core.metric_names import units_of
from synpipe.models._metrics import normalise_metrics


def _pick(df: pd.DataFrame, split: str, metric: str, k: int | None) -> float:
    sel = df[(df.split == split) & (df.metric == metric)]
    sel = sel[sel.n_synergies.isna()] if k is None else sel[sel.n_synergies == k]
    return float(sel["value"].iloc[0]) if len(sel) else float("nan")


def headline_table(metrics: pd.DataFrame) -> pd.DataFrame:
    """One row per (dataset, model): the numbers the report's main table shows."""
    rows = []
    for (dataset, model), df in metrics.groupby(["dataset", "model"], sort=True):
        head = df[df.headline & df.n_synergies.notna()]
        k = int(head.n_synergies.iloc[0])
        units = str(df.joint_units.iloc[0])
        rows.append({
            "dataset": dataset,
            "model": model,
            "variant": df.variant.iloc[0],
            "n_synergies": k,
            "explained_variance_pct": 100 * _pick(df, "train", "cumulative_explained_variance", k),
            "test_explained_variance_pct":
                100 * _pick(df, "test", "cumulative_explained_variance", k),
            "units": units,
            "test_mse": _pick(df, "test", "mse", k),
            "test_error_pct": _pick(df, "test", "error_pct", k),
            # NaN where undefined (a neural model has one latent size): written empty
            "n_synergies_85pct": _pick(df, "train", "n_synergies_for_85pct", None),
            "n_synergies_90pct": _pick(df, "train", "n_synergies_for_90pct", None),
            "n_train": int(_pick(df, "train", "n_recordings", None)),
            "n_test": int(_pick(df, "test", "n_recordings", None)),
        })
    out = pd.DataFrame(rows, columns=HEADLINE_COLUMNS)
    for col in ("n_synergies_85pct", "n_synergies_90pct"):
        out[col] = out[col].astype("Int64")
    return out


#: The columns of :func:`headline_table`, in order.
HEADLINE_COLUMNS = ["dataset", "model", "variant", "n_synergies", "explained_variance_pct",
                    "test_explained_variance_pct", "units", "test_mse", "test_error_pct", "n_synergies_85pct",
                    "n_synergies_90pct", "n_train", "n_test"]


def error_curve_table(metrics: pd.DataFrame) -> pd.DataFrame:
    """Test error against the number of synergies (the data of the error figure)."""
    sel = metrics[(metrics.split == "test") & metrics.metric.isin(["mse", "error_pct"])].copy()
    sel["metric"] = "test_" + sel.metric.astype(str)
    return (sel.pivot_table(index=["dataset", "model", "n_synergies"], columns="metric",
                            values="value").reset_index())


def retarget_table(summaries: list[dict[str, Any]]) -> pd.DataFrame:
    """One row per retargeted dataset: robot, frames, convergence, residuals, limit hits, steps.

    ``summaries`` are the ``retarget.json`` of the retarget stage.  Hands report fingertip
    residuals in mm (median, mean, p95, max), the mapping used and the other mapping's
    residuals (``alt_*``, solved for the comparison); arms orientation errors in degrees; joint
    maps (glove angles onto a prosthesis or the SVH motors) how far the robot's limits clipped
    a channel, in degrees.  ``max_step_rad``: the largest motor change between consecutive
    frames of any recording.  ``assumptions``: what the robot model assumes where its sources
    print nothing (the UB Hand IV's limits, palm-to-finger transforms and tendon ratio), the
    full text in ``retarget.json``: its numbers rest on them.  ``limit_motor_frames_pct``: the
    share of (frame, motor) pairs on a bound, and ``limit_motor_top`` the motor most often on
    one (hands): which joints the limit frames come from.
    """
    rows = []
    for s in sorted(summaries, key=lambda d: d["dataset"]):
        n = max(int(s["n_frames"]), 1)
        row: dict[str, Any] = {
            "dataset": s["dataset"], "source": s["source"], "robot": s["robot"],
            "recordings": int(s["n_recordings"]), "frames": int(s["n_frames"]),
            "tolerance": s["tolerance"],
            "converged_pct": 100.0 * s["n_converged"] / n,
            "limit_frames_pct": 100.0 * s["n_limit_frames"] / n,
            "invalid_frames": int(s["n_invalid"]),
            "max_step_rad": s.get("max_step_rad"),
            "assumptions": "; ".join(a.split(":")[0] for a in s.get("assumptions", [])) or None,
        }
        if s["kind"] == "hand":
            r = s["residual_mm"]
            row.update({"residual_mean_mm": r["mean"], "residual_p95_mm": r["p95"],
                        "residual_max_mm": r["max"], "residual_p50_mm": r["p50"],
                        "mapping": s.get("mapping")})
            by_motor = s.get("limit_frames_by_motor") or {}
            if by_motor:
                n_motors = len(by_motor)
                row["limit_motor_frames_pct"] = 100.0 * sum(by_motor.values()) / (n * n_motors)
                top = max(by_motor, key=lambda k: by_motor[k])
                row["limit_motor_top"] = f"{top} ({100.0 * by_motor[top] / n:.0f} %)"
            alt = s.get("alternative")
            if alt:
                row.update({"alt_mapping": alt["mapping"], "alt_residual_p50_mm": alt["residual_mm"]["p50"],
                            "alt_residual_p95_mm": alt["residual_mm"]["p95"],
                            "alt_limit_frames_pct": 100.0 * alt["n_limit_frames"] / n})
        elif s["kind"] == "joint_map":
            row.update({"clip_p95_deg": s["clip_deg"]["p95"], "clip_max_deg": s["clip_deg"]["max"]})
        else:
            for k in ("upper_error_deg", "hand_error_deg", "elbow_error_deg"):
                row[f"{k.removesuffix('_deg')}_p95_deg"] = s[k]["p95"]
            row["step_flagged_frames"] = s.get("n_step_flagged")
        rows.append(row)
    return pd.DataFrame(rows, columns=RETARGET_COLUMNS)


#: The columns of :func:`retarget_table`, in order; a column that does not apply to a row
#: (a residual for the arm) is NaN.
RETARGET_COLUMNS = ["dataset", "source", "robot", "recordings", "frames", "tolerance", "converged_pct",
                    "limit_frames_pct", "invalid_frames", "residual_mean_mm", "residual_p95_mm",
                    "residual_max_mm", "upper_error_p95_deg", "hand_error_p95_deg",
                    "elbow_error_p95_deg", "clip_p95_deg", "clip_max_deg", "residual_p50_mm",
                    "max_step_rad", "mapping", "alt_mapping", "alt_residual_p50_mm", "alt_residual_p95_mm",
                    "alt_limit_frames_pct", "step_flagged_frames", "assumptions", "limit_motor_frames_pct",
                    "limit_motor_top"]


def align_table(summaries: list[dict[str, Any]]) -> pd.DataFrame:
    """One row per aligned group: recordings, reference, DTW cost, spread before and after."""
    rows = [{"dataset": s["dataset"], "group": g, "recordings": v["n"], "reference": v["reference"],
             "cost_mean": v["cost_mean"], "cost_max": v["cost_max"],
             "variance_time_normalised": v["variance_time_normalised"],
             "variance_aligned": v["variance_aligned"]}
            for s in sorted(summaries, key=lambda d: d["dataset"]) for g, v in sorted(s["groups"].items())]
    return pd.DataFrame(rows, columns=["dataset", "group", "recordings", "reference", "cost_mean",
                                       "cost_max", "variance_time_normalised", "variance_aligned"])


def generate_table(summaries: list[dict[str, Any]]) -> pd.DataFrame:
    """One row per generating model: motions generated, compared with a demonstration, errors."""
    rows = [{"dataset": s["dataset"], "model": s["model"], "kind": s["kind"], "generated": s["n_generated"],
             "with_demonstration": s["n_with_demonstration"], "gen_mse": s["mse_mean"],
             "gen_error_pct": s["error_pct_mean"], "clipped_frames_pct": s["clipped_frames_pct"],
             "units": s["units"]}
            for s in sorted(summaries, key=lambda d: (d["dataset"], d["model"]))]
    return pd.DataFrame(rows, columns=["dataset", "model", "kind", "generated", "with_demonstration",
                                       "gen_mse", "gen_error_pct", "clipped_frames_pct", "units"])


def motion_table(summaries: list[dict[str, Any]]) -> pd.DataFrame:
    """Seed 000's Table II: MSE of the reconstructed, Euclidean and Riemannian motions against the
    demonstration (ground truth) and against the reconstruction, per example action and model."""
    rows = [{"dataset": s["dataset"], "model": s["model"], "features": s["features"], **t}
            for s in sorted(summaries, key=lambda d: (d["dataset"], d["model"]))
            if s["kind"] == "latent_paths" for t in s["table2"]]
    cols = ["dataset", "model", "features", "task", "recording", "method", "key_configurations",
            "mse_ground_truth", "mse_reconstruction", "error_pct_ground_truth"]
    return pd.DataFrame(rows, columns=cols)


GEODESIC_COLUMNS = ["dataset", "model", "task", "recording", "segment", "converged", "method",
                    "stationarity", "energy_ratio", "support_line", "support_geodesic", "log_volume_data",
                    "log_volume_line_mean", "log_volume_geodesic_mean"]


def geodesic_table(summaries: list[dict[str, Any]]) -> pd.DataFrame:
    """Table II's "why": per geodesic segment of the latent motions, whether the solver converged
    and how (``method``; ``stationarity``: how far the curve is from a critical point of the
    discrete energy, :func:`synpipe.core.riemann.energy_stationarity`), its energy over the straight
    line's, how far each path leaves the test codes (over their RMS
    radius: :func:`~synpipe.core.generate.support_distance`) and the mean metric volume
    (½ log det M) between its end points against the codes' median."""
    rows = []
    for s in sorted(summaries, key=lambda d: (d["dataset"], d["model"])):
        if s["kind"] != "latent_paths":
            continue
        for g in s.get("geodesics", []):
            ratio = g["energy_geodesic"] / g["energy_line"] if g["energy_line"] > 0 else np.nan
            rows.append({"dataset": s["dataset"], "model": s["model"], "energy_ratio": ratio,
                         **{k: g[k] for k in GEODESIC_COLUMNS if k in g}})
    return pd.DataFrame(rows, columns=GEODESIC_COLUMNS)


def motion_metric_rows(table: pd.DataFrame, units: dict[tuple[str, str], str]) -> pd.DataFrame:
    """Table II as rows of metrics.parquet: metric ``motion_mse``, the motion's method (reconstruction,
    euclidean, riemannian) in ``method``, its reference (ground_truth, reconstruction) in
    ``condition``, the example action in ``task``; ``units``: the datasets' joint units by
    (dataset, model)."""
    rows = []
    for r in table.itertuples():
        for ref in ("ground_truth", "reconstruction"):
            value = getattr(r, f"mse_{ref}")
            if value is None or pd.isna(value):
                continue
            ju = units.get((r.dataset, r.model), "rad")
            rows.append({"dataset": r.dataset, "model": r.model, "variant": r.features, "joint_units": ju,
                         "split": "test", "metric": "motion_mse", "method": r.method, "condition": ref,
                         "task": r.task, "value": float(value), "units": units_of("motion_mse", ju),
                         "headline": True})  # no count of synergies: a headline row (docs/metrics.md)
    return normalise_metrics(pd.DataFrame(rows))


SWEEP_COLUMNS = ["dataset", "model", "kind", "features", "split", "dim", "metric", "value", "units"]


def sweep_table(sweeps: list[dict[str, Any]]) -> pd.DataFrame:
    """The latent-dimension sweeps in long form (seed 000, Fig. 2): one row per (dataset, model,
    latent dimension, metric), the metrics named and their units written as in ``metrics.parquet``:
    the validation MSE (``mse``, data units²) and the error in % of the maximum joint angle
    (``error_pct``; of the largest absolute value for positions)."""
    rows = []
    for s in sorted(sweeps, key=lambda d: (d["dataset"], d["model"])):
        ju = str(s.get("data_units", str(s["units"]).removesuffix("^2")))
        series = [("mse", s["mse"])]
        if "error_pct" in s:
            series.append(("error_pct", s["error_pct"]))
        for metric, values in series:
            for d, v in zip(s["dims"], values, strict=True):
                rows.append({"dataset": s["dataset"], "model": s["model"], "kind": s["kind"],
                             "features": s["features"], "split": s.get("split", "val"), "dim": int(d),
                             "metric": metric, "value": float(v), "units": units_of(metric, ju)})
    out = pd.DataFrame(rows, columns=SWEEP_COLUMNS)
    return out.astype({"dim": "int64", "value": "float64"}) if len(out) else out


def sweep_display_table(sweep: pd.DataFrame) -> pd.DataFrame:
    """:func:`sweep_table` for reading: one row per (dataset, latent dimension), per model the
    error in % of the maximum joint angle and the MSE (columns ``<model>: error %``,
    ``<model>: MSE``)."""
    if not len(sweep):
        return pd.DataFrame(columns=["dataset", "dim"])
    column = [": error %" if m == "error_pct" else f": MSE ({u})"
              for m, u in zip(sweep.metric, sweep.units, strict=True)]
    short = sweep.assign(column=sweep.model + pd.Series(column, index=sweep.index))
    wide = short.pivot_table(index=["dataset", "dim"], columns="column", values="value", aggfunc="first")
    order = sorted(wide.columns, key=lambda c: (c.split(": ")[0], not c.endswith("error %")))
    return wide[order].reset_index().rename_axis(columns=None)


SMOOTHNESS_METRICS = ("latent_smoothness_S", "latent_smoothness_V", "posture_variation",
                      "regrasp_step_ratio", "regrasp_path_ratio")


def smoothness_table(metrics: pd.DataFrame) -> pd.DataFrame:
    """Latent smoothness (seed 001 S, V; seed 000's posture variation) and regrasp scores per model."""
    df = metrics[metrics.metric.isin(SMOOTHNESS_METRICS)]
    cols = ["dataset", "model", "latent_dim", "neighbourhood", *SMOOTHNESS_METRICS]
    if df.empty:
        return pd.DataFrame(columns=cols)
    wide = df.pivot_table(index=["dataset", "model"], columns="metric", values="value", aggfunc="first")
    dims = df.groupby(["dataset", "model"]).n_synergies.max()
    wide.insert(0, "latent_dim", dims.reindex(wide.index).astype("Int64"))
    # the neighbourhood S and V were measured with (their method qualifier; none without S)
    how = df[df.metric == "latent_smoothness_S"].groupby(["dataset", "model"]).method.first()
    wide.insert(1, "neighbourhood", how.reindex(wide.index).astype("string"))
    out = wide.reset_index()
    for m in SMOOTHNESS_METRICS:
        if m not in out:
            out[m] = np.nan
    return out[cols]
