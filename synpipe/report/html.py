"""The report page: headline table, figures, quarantined recordings, downloads."""

from __future__ import annotations

import html
from collections.abc import Mapping, Sequence

import pandas as pd

CSS = """
body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;font-size:0.9em;margin:1em 0}
th,td{border:1px solid #ccc;padding:4px 8px;text-align:right}
th{background:#f2f2f2}td.l,th.l{text-align:left}
img{max-width:100%;border:1px solid #eee;margin:0.5em 0}
.note{color:#666;font-size:0.9em}
"""

COLUMNS = {
    "dataset": "dataset", "model": "model", "variant": "features",
    "n_synergies": "synergies", "explained_variance_pct": "train variance explained (%)",
    "test_explained_variance_pct": "test variance explained (%)", "units": "units",
    "test_mse": "test MSE (units²)",
    "test_error_pct": "test error (% of max |value|)",
    "n_synergies_85pct": "n for 85 %", "n_synergies_90pct": "n for 90 %",
    "n_train": "train rec.", "n_test": "test rec.",
    "converged_pct": "converged (%)", "limit_frames_pct": "frames with a joint on a limit (%)",
    "invalid_frames": "invalid frames", "residual_mean_mm": "fingertip residual mean (mm)",
    "residual_p95_mm": "residual p95 (mm)", "residual_max_mm": "residual max (mm)",
    "upper_error_p95_deg": "upper-arm error p95 (deg)", "hand_error_p95_deg": "hand error p95 (deg)",
    "elbow_error_p95_deg": "elbow error p95 (deg)",
    "clip_p95_deg": "clipped by the limits p95 (deg)", "clip_max_deg": "clipped max (deg)",
    "cost_mean": "DTW cost mean", "cost_max": "DTW cost max",
    "with_demonstration": "with a demonstration", "gen_mse": "MSE vs demonstration (units²)",
    "gen_error_pct": "error vs demonstration (% of max |value|)",
    "clipped_frames_pct": "frames clipped to the limits (%)",
    "variance_time_normalised": "variance, time-normalised", "variance_aligned": "variance, aligned",
}


def _table(df: pd.DataFrame) -> str:
    head = "".join(f"<th class='l'>{html.escape(COLUMNS.get(c, c))}</th>" if i < 3 else
                   f"<th>{html.escape(COLUMNS.get(c, c))}</th>" for i, c in enumerate(df.columns))
    body = []
    for _, row in df.iterrows():
        cells = []
        for i, c in enumerate(df.columns):
            v = row[c]
            if v is pd.NA or (isinstance(v, float) and v != v):  # the column does not apply
                s = "–"
            elif isinstance(v, float):
                s = f"{v:.4g}" if abs(v) < 1 else f"{v:.2f}"
            else:
                s = str(v)
            cells.append(f"<td class='l'>{html.escape(s)}</td>" if i < 3 else f"<td>{html.escape(s)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def render_index(*, title: str, name: str, headline: pd.DataFrame,
                 figures: Mapping[str, Sequence[tuple[str, str]]], models: Sequence[str],
                 quarantine: Sequence[dict[str, str]],
                 ignored: Sequence[dict[str, str]] = (), retarget: pd.DataFrame | None = None,
                 aligned: pd.DataFrame | None = None, generated: pd.DataFrame | None = None,
                 tables: Sequence[tuple[str, str, pd.DataFrame, str]] = ()) -> str:
    """The HTML text of ``index.html``; figure and model paths are relative."""
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
             f"</title><style>{CSS}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>",
             f"<p class='note'>pipeline <b>{html.escape(name)}</b>. Errors are on the test split, "
             "with the number of synergies each model is configured for. Error in % of the maximum "
             "joint angle = 100·RMSE / max|q|.</p>",
             "<h2>Headline numbers</h2>", _table(headline),
             "<p>All numbers, in long format: <a href='metrics.parquet'>metrics.parquet</a>. "
             "Models for robot controllers: "
             + ", ".join(f"<a href='{html.escape(m)}'>{html.escape(m)}</a>" for m in models)
             + ".</p>"]
    for title, note, table, file in (
            ("Retargeting", "Closed-loop inverse kinematics per frame: converged = every fingertip "
             "(hands) or orientation and the elbow (arm) within the tolerance; the residual is what "
             "remains where the robot cannot follow the human.", retarget, "retarget.parquet"),
            ("Time alignment", "Multivariate DTW of each recording onto its group's reference (seed "
             "004, 2.4): the DTW cost to the reference, and the mean per-frame variance across the "
             "group before (time-normalised only) and after alignment.", aligned, "align.parquet"),
            ("Generated motions", "Motions generated in synergy space (grasp paths through the open "
             "hand, manipulations between boundary configurations, arm motions from MFPCA scores), "
             "clipped to the joint limits and compared with the human demonstration where there is "
             "one.", generated, "generate.parquet"), *tables):
        if table is not None and len(table):
            parts += [f"<h2>{title}</h2>",
                      f"<p class='note'>{html.escape(note)} <a href='{file}'>{file}</a>.</p>", _table(table)]
    for dataset, figs in figures.items():
        parts.append(f"<h2>{html.escape(dataset)}</h2>")
        for caption, src in figs:
            parts.append(f"<figure><img src='{html.escape(src)}' alt='{html.escape(caption)}'>"
                         f"<figcaption class='note'>{html.escape(caption)}</figcaption></figure>")
    parts.append("<h2>Quarantined recordings</h2>")
    if quarantine:
        rows = "".join(f"<tr><td class='l'>{html.escape(q['stage'])}</td><td class='l'>"
                       f"{html.escape(q['item'])}</td><td class='l'>{html.escape(q['message'])}"
                       "</td></tr>" for q in quarantine)
        parts.append("<table><tr><th class='l'>stage</th><th class='l'>recording</th>"
                     f"<th class='l'>reason</th></tr>{rows}</table>")
    else:
        parts.append("<p>None: every recording went through every stage.</p>")
    if ignored:
        parts.append("<h2>Ignored files</h2><p class='note'>No reader recognises these files; "
                     "they were not read.</p><ul>"
                     + "".join(f"<li>{html.escape(q['stage'])}: {html.escape(q['item'])}</li>"
                               for q in ignored) + "</ul>")
    parts.append("</body></html>\n")
    return "\n".join(parts)
