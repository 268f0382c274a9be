"""The report page, ``index.html``: rendered from ``templates/index.html.j2`` (jinja2, autoescape on).

This module only arranges the report's tables, figures and verdicts into plain structures
(:class:`Table`, :class:`Figure`, :class:`DatasetSection`); the template lays them out.  The page
reads like a paper's supplement: what did not hold first (fail, then warn, by dataset), the
headline table with its status column, a table of contents, one section per dataset
(``#ds-<name>``: its headline rows, its other tables, its quality checks, its figures), every
input that was not used and why, a glossary of the checks, and the downloads.
"""

from __future__ import annotations

import dataclasses
import math
import re
import struct
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import jinja2
import pandas as pd

from synpipe.core.quality import CHECKS, SEVERITY, Status

#: the templates this module renders: part of the report stage's code (synpipe.engine.codehash),
#: so an edited template renders the report again
__package_files__ = ("templates/index.html.j2", "templates/base.css")

COLUMNS = {
    "dataset": "dataset", "model": "model", "variant": "features", "status": "status",
    "n_synergies": "synergies", "explained_variance_pct": "train variance explained (%)",
    "test_explained_variance_pct": "test variance explained (%)", "units": "units",
    "test_mse": "test MSE (units²)",
    "test_error_pct": "test error (% of max |value|)",
    "n_synergies_85pct": "n for 85 %", "n_synergies_90pct": "n for 90 %",
    "n_train": "train rec.", "n_test": "test rec.",
    "tolerance": "tolerance (mm or deg)", "recordings": "recordings", "frames": "frames",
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
    "dim": "latent dimension", "latent_dim": "latent dimension",
    "check": "check", "value": "value", "unit": "unit", "threshold": "threshold", "message": "reason",
    "key_configurations": "key configurations", "mse_ground_truth": "MSE vs demonstration (units²)",
    "mse_reconstruction": "MSE vs reconstruction (units²)",
    "error_pct_ground_truth": "error vs demonstration (% of max |value|)",
    "latent_smoothness_S": "smoothness S", "latent_smoothness_V": "smoothness V",
    "posture_variation": "posture variation, step 0.1", "regrasp_step_ratio": "regrasp step ratio",
    "regrasp_path_ratio": "regrasp path ratio", "grasp_type": "grasp type",
    "pca_pct": "PCA (% of max |q|)", "vmp_start_goal_pct": "primitive, start and goal (%)",
    "vmp_via3_pct": "primitive, 3 via-points (%)", "combined_start_goal_pct": "combined, start and goal (%)",
    "combined_via3_pct": "combined, 3 via-points (%)", "start_goal_pct": "primitive, start and goal (%)",
    "via3_pct": "primitive, 3 via-points (%)",
}

#: How each status is shown: a symbol and a word, so that a row reads without colour.
SYMBOLS = {"ok": "✓", "warn": "⚠", "fail": "✗"}

#: What each kind of unused input is called on the page (``kind`` of a quarantine row).
KINDS = {"unrecognised": "file no reader recognises", "broken_link": "broken link",
         "stray_folder": "stray folder", "stray_annotation": "annotation of no recording",
         "quarantined": "recording a stage could not process",
         "": "recording a stage could not process", "excluded": "recording left out of the fit",
         "ignored": "left out on purpose"}

#: The report's tables, each with its heading and what its columns mean (shown once, in "How to
#: read the tables", and linked from every dataset's copy).
TABLE_NOTES = {
    "headline": ("Headline numbers", "One row per (dataset, model): errors are on the test split, with "
                 "the number of synergies each model is configured for; explained variance on the "
                 "training and the test split; the error in % of the maximum joint angle is "
                 "100·RMSE / max|q| (seeds 000, 002); status is the worst verdict of the model's "
                 "checks and of its dataset's."),
    "retarget": ("Retargeting", "Closed-loop inverse kinematics per frame: converged = every fingertip "
                 "(hands) or orientation and the elbow (arm) within the tolerance; the residual is what "
                 "remains where the robot cannot follow the human (p50 the median over all frames and "
                 "fingertips). mapping: palm (the palm frame on the robot's palm, fingertips from "
                 "their finger bases scaled robot/subject) or displacement (from the open hand, robot "
                 "scaled to the subject); alt_*: the other mapping on the same frames, for comparison. "
                 "max_step_rad: the largest joint change between consecutive frames; "
                 "limit_motor_frames_pct: the share of (frame, motor) pairs on a bound, "
                 "limit_motor_top: the motor most often on one. "
                 "step_flagged_frames (arm): steps over 0.2 rad, each forced by the human motion, a "
                 "singularity or a joint limit. assumptions: what the robot model assumes where its "
                 "sources print nothing (its numbers rest on them). Joint maps (glove angles onto a "
                 "prosthesis or motors) report how far the robot's limits clipped a channel."),
    "align": ("Time alignment", "Multivariate DTW of each recording onto its group's reference (seed 004, "
              "2.4): the DTW cost to the reference, and the mean per-frame variance across the group "
              "before (time-normalised only) and after alignment."),
    "generate": ("Generated motions", "Motions generated in synergy space (grasp paths through the open "
                 "hand, manipulations between boundary configurations, arm motions from MFPCA scores), "
                 "clipped to the joint limits and compared with the human demonstration where there is "
                 "one."),
    "quality": ("Quality checks", "Every check of the dataset and of its models: the value measured, the "
                "threshold it is judged against (the one crossed; else the warn threshold) and the "
                "verdict. The glossary says what each check measures."),
}


@dataclasses.dataclass(frozen=True)
class Cell:
    text: str
    cls: str = ""
    href: str = ""


@dataclasses.dataclass(frozen=True)
class Row:
    cells: tuple[Cell, ...]
    cls: str = ""


@dataclasses.dataclass(frozen=True)
class Table:
    head: tuple[Cell, ...]
    rows: tuple[Row, ...]


@dataclasses.dataclass(frozen=True)
class Block:
    """A table with its heading, the anchor of its column notes and its download."""

    title: str
    table: Table
    about: str = ""
    file: str = ""
    note: str = ""


@dataclasses.dataclass(frozen=True)
class Figure:
    number: int
    src: str
    caption: str
    width: int
    height: int
    id: str


@dataclasses.dataclass(frozen=True)
class Problem:
    status: str
    symbol: str
    model: str
    message: str


@dataclasses.dataclass(frozen=True)
class DatasetSection:
    name: str
    anchor: str
    status: str
    symbol: str
    n_fail: int
    n_warn: int
    problems: tuple[Problem, ...]
    blocks: tuple[Block, ...]
    checks: Table | None
    figures: tuple[Figure, ...]
    models: tuple[str, ...]


def anchor(dataset: str) -> str:
    """The id of a dataset's section: ``ds-<name>``, with anything but letters, digits, ``_`` and
    ``-`` replaced."""
    return "ds-" + (re.sub(r"[^A-Za-z0-9_-]", "-", dataset) or "-")


def format_value(v: Any) -> str:
    """A table cell's text: a dash where the value is undefined (missing, NaN)."""
    if v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v)):
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isinf(v):
            return "∞" if v > 0 else "−∞"
        return f"{v:.4g}" if abs(v) < 1 else f"{v:.2f}"
    return str(v)


def status_cell(status: str) -> Cell:
    s = str(status)
    return Cell(f"{SYMBOLS.get(s, '')} {s}".strip(), f"st st-{s}")


def table(df: pd.DataFrame, *, drop: Sequence[str] = (), link_dataset: bool = False,
          labels: Mapping[str, str] | None = None, right: Sequence[str] = ()) -> Table:
    """A DataFrame as a :class:`Table`: text columns left-aligned, numbers (and the columns
    ``right``) right-aligned, a ``status`` column as symbol and word, rows marked by their status."""
    cols = [c for c in df.columns if c not in drop]
    names = {**COLUMNS, **(labels or {})}
    text = {c: not pd.api.types.is_numeric_dtype(df[c]) or pd.api.types.is_bool_dtype(df[c]) for c in cols}
    text.update({c: False for c in right})
    head = tuple(Cell(names.get(c, c), "l" if text[c] else "") for c in cols)
    rows = []
    for rec in df[cols].itertuples(index=False):
        cells = []
        status = ""
        for c, v in zip(cols, rec, strict=True):
            if c == "status":
                status = str(v)
                cells.append(status_cell(status))
            elif c == "dataset" and link_dataset:
                cells.append(Cell(format_value(v), "l", "#" + anchor(str(v))))
            else:
                cells.append(Cell(format_value(v), "l" if text[c] else ""))
        rows.append(Row(tuple(cells), f"row-{status}" if status in ("warn", "fail") else ""))
    return Table(head, tuple(rows))


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) in pixels of a PNG, from its header; (0, 0) where it is not one."""
    try:
        with open(path, "rb") as f:
            head = f.read(24)
    except OSError:
        return 0, 0
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n":
        return 0, 0
    w, h = struct.unpack(">II", head[16:24])
    return int(w), int(h)


def _severity(status: str) -> int:
    return SEVERITY.get(Status(status), 0) if status in ("ok", "warn", "fail") else 0


def _label(check: str) -> str:
    spec = CHECKS.get(check)
    return (spec.label or spec.name) if spec else check


def _problems(rows: pd.DataFrame) -> tuple[Problem, ...]:
    bad = rows[rows.status.isin(["warn", "fail"])]
    bad = bad.assign(_sev=[-_severity(s) for s in bad.status]).sort_values("_sev", kind="stable")
    return tuple(Problem(r.status, SYMBOLS[r.status], str(r.model), str(r.message)) for r in bad.itertuples())


def _checks_table(rows: pd.DataFrame) -> Table:
    df = rows.assign(_sev=[-_severity(s) for s in rows.status]).sort_values("_sev", kind="stable")
    show = pd.DataFrame({
        "model": [m or "(dataset)" for m in df.model],
        "check": [f"{_label(c)} ({c})" for c in df.check],
        "value": [_number(v) for v in df.value],
        "unit": [CHECKS[c].unit if c in CHECKS else "" for c in df.check],
        "threshold": [_number(v) for v in df.threshold],
        "status": df.status,
        "message": df.message,
    })
    return table(show, right=["value", "threshold"])


def _number(v: Any) -> str:
    """A measured value or threshold, to 4 significant digits (a count stays an integer)."""
    v = math.nan if v is None else float(v)
    return format_value(v) if not math.isfinite(v) else f"{v:.4g}"


def _split(df: pd.DataFrame | None, dataset: str, compact: bool = True) -> pd.DataFrame | None:
    """The rows of ``dataset``; ``compact``: without the columns that do not apply to any of them
    (all undefined: an arm's fingertip residuals), which the full parquet file still has."""
    if df is None or not len(df) or "dataset" not in df:
        return None
    sel = df[df.dataset == dataset].reset_index(drop=True)
    if not len(sel):
        return None
    return sel.loc[:, sel.notna().any(axis=0)] if compact else sel


def _glossary(thresholds: Mapping[str, Mapping[str, float | None]] | None,
              quality: pd.DataFrame | None) -> list[dict[str, str]]:
    """One entry per check: what it measures, its unit, when it goes bad, its thresholds."""
    seen = set(quality.check) if quality is not None and len(quality) else set()
    out = []
    for name, spec in CHECKS.items():
        lim = dict((thresholds or {}).get(name, {}) or {})
        if not lim and quality is not None and name in seen:  # no config: the thresholds judged against
            rows = quality[(quality.check == name)]
            for st in ("warn", "fail"):
                t = rows[rows.status == st].threshold
                if len(t) and math.isfinite(float(t.iloc[0])):
                    lim[st] = float(t.iloc[0])
        word = "above" if spec.bad == "above" else "below"
        out.append({"name": name, "label": spec.label or name, "stage": spec.stage, "what": spec.what,
                    "unit": spec.unit, "bad": f"{word} the threshold",
                    "warn": _number(lim.get("warn")), "fail": _number(lim.get("fail")),
                    "used": "yes" if name in seen else "no"})
    return out


def _unused(quarantine: Iterable[Mapping[str, Any]], excluded: Mapping[str, Mapping[str, str]]
            ) -> tuple[Table | None, Table | None]:
    """(files and recordings not used, files left out on purpose) as tables."""
    not_used: list[dict[str, str]] = []
    ignored: list[dict[str, str]] = []
    for q in quarantine:
        kind = str(q.get("kind") or "")
        row = {"dataset": str(q.get("dataset", "")), "what": KINDS.get(kind, kind),
               "stage": str(q.get("stage", "")), "item": str(q.get("item", "")),
               "reason": str(q.get("message", ""))}
        (ignored if kind == "ignored" else not_used).append(row)
    for ds, ex in sorted(excluded.items()):
        for rid, why in sorted(ex.items()):
            not_used.append({"dataset": ds, "what": KINDS["excluded"], "stage": "split", "item": rid,
                             "reason": why})
    order = {v: i for i, v in enumerate(KINDS.values())}
    not_used.sort(key=lambda r: (r["dataset"], order.get(r["what"], 99), r["item"]))
    ignored.sort(key=lambda r: (r["dataset"], r["item"]))
    cols = ["dataset", "what", "stage", "item", "reason"]
    labels = {"what": "what", "item": "file or recording", "reason": "why"}
    def make(rows: list[dict[str, str]]) -> Table | None:
        return table(pd.DataFrame(rows, columns=cols), link_dataset=True, labels=labels) if rows else None

    return make(not_used), make(ignored)


def _environment() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.PackageLoader("synpipe.report", "templates"),
                              autoescape=True, undefined=jinja2.StrictUndefined,
                              trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True)


def render_index(*, title: str, name: str, headline: pd.DataFrame,
                 figures: Mapping[str, Sequence[tuple[str, str]]], models: Sequence[str],
                 quarantine: Sequence[Mapping[str, Any]],
                 ignored: Sequence[Mapping[str, Any]] = (), retarget: pd.DataFrame | None = None,
                 aligned: pd.DataFrame | None = None, generated: pd.DataFrame | None = None,
                 tables: Sequence[tuple[str, str, pd.DataFrame, str]] = (),
                 quality: pd.DataFrame | None = None,
                 thresholds: Mapping[str, Mapping[str, float | None]] | None = None,
                 dropped: Sequence[Mapping[str, str]] = (),
                 excluded: Mapping[str, Mapping[str, str]] | None = None,
                 downloads: Sequence[str] = (), root: Path | None = None) -> str:
    """The HTML text of ``index.html``; figure, model and download paths are relative to ``root``
    (the report folder, where the figures' pixel sizes are read).

    ``quarantine`` and ``ignored`` are quarantine rows (``stage, item, message, kind`` and the
    ``dataset`` they belong to); ``tables`` are further ``(title, note, table, file)``: a table with a
    ``dataset`` column is shown in each dataset's section, one without it once, after them;
    ``dropped`` the instances ``on_error: skip`` left out (``instance, dataset?, model?, message``);
    ``excluded`` by dataset the recordings the split left out of the fit, with why.
    """
    quality = quality if quality is not None else pd.DataFrame(
        columns=["dataset", "model", "stage", "check", "value", "threshold", "status", "message"])
    excluded = excluded or {}
    datasets = sorted({*map(str, headline.dataset), *figures, *(str(d) for d in quality.dataset if d),
                       *(str(q.get("dataset", "")) for q in (*quarantine, *ignored) if q.get("dataset")),
                       *excluded})
    notes = {k: (t, note, "") for k, (t, note) in TABLE_NOTES.items()}
    extra_notes = {}
    for i, (t_title, note, _, file) in enumerate(tables):  # a note ends "... in" its file
        extra_notes[t_title] = f"t{i}"
        notes[f"t{i}"] = (t_title, note, file)
    number = 0
    sections = []
    for ds in datasets:
        q = quality[quality.dataset == ds]
        problems = _problems(q)
        status = max((str(s) for s in q.status), key=_severity, default="ok")
        blocks = []
        head = _split(headline, ds, compact=False)
        if head is not None:
            blocks.append(Block("Headline numbers", table(head, drop=["dataset"]), "about-headline",
                                "metrics.parquet"))
        for key, df, file in (("retarget", retarget, "retarget.parquet"), ("align", aligned, "align.parquet"),
                              ("generate", generated, "generate.parquet")):
            part = _split(df, ds)
            if part is not None:
                blocks.append(Block(TABLE_NOTES[key][0], table(part, drop=["dataset"]), f"about-{key}", file))
        for t_title, _, df, file in tables:
            part = _split(df, ds)
            if part is not None:
                blocks.append(Block(t_title, table(part, drop=["dataset"]), f"about-{extra_notes[t_title]}",
                                    file))
        figs = []
        for caption, src in figures.get(ds, ()):
            number += 1
            w, h = png_size(root / src) if root is not None else (0, 0)
            figs.append(Figure(number, src, caption, w, h, "fig-" + Path(src).stem))
        sections.append(DatasetSection(
            name=ds, anchor=anchor(ds), status=status, symbol=SYMBOLS.get(status, ""),
            n_fail=int((q.status == "fail").sum()), n_warn=int((q.status == "warn").sum()),
            problems=problems, blocks=tuple(blocks), checks=_checks_table(q) if len(q) else None,
            figures=tuple(figs), models=tuple(m for m in models if Path(m).name.startswith(f"{ds}."))))
    # the page opens with what did not hold: datasets with a fail first, then those with a warn
    summary = sorted((s for s in sections if s.problems), key=lambda s: (-_severity(s.status), s.name))
    pipeline_problems = _problems(quality[quality.dataset == ""]) if len(quality) else ()
    shared = [Block(t_title, table(df, link_dataset=True), f"about-{extra_notes[t_title]}", file)
              for t_title, _, df, file in tables if df is not None and len(df) and "dataset" not in df]
    not_used, ignored_table = _unused([*quarantine, *ignored], excluded)
    dropped_rows = pd.DataFrame([{"instance": d.get("instance", ""), "dataset": d.get("dataset", ""),
                                  "model": d.get("model", ""), "reason": d.get("message", "")}
                                 for d in dropped], columns=["instance", "dataset", "model", "reason"])
    dropped_table = (table(dropped_rows, link_dataset=True, labels={"reason": "why"})
                     if len(dropped_rows) else None)
    n = {st: int((quality.status == st).sum()) for st in ("ok", "warn", "fail")}
    template = _environment().get_template("index.html.j2")
    return template.render(
        title=title, name=name, counts=n, n_checks=len(quality), summary=summary,
        pipeline_problems=pipeline_problems,
        headline=table(headline, link_dataset=True) if len(headline) else None,
        sections=sections, shared=shared, not_used=not_used, ignored=ignored_table,
        dropped=dropped_table, glossary=_glossary(thresholds, quality),
        notes=[(f"about-{k}", t, note, file) for k, (t, note, file) in notes.items()],
        models=list(models), downloads=list(downloads), symbols=SYMBOLS)
