"""Report figures and tables of the kinematic synergy primitives (``kind: vmp``, seed 002).

Inputs are what the ``vmp`` stages write (:mod:`synpipe.models.vmp`):

- ``evaluate:<dataset>/<model>/example.npz``: ``band_*`` (per grasp type the training synergy
  trajectories on a common progress grid, the primitive's mean and standard deviation) and
  ``sweep_*`` (error against the number of kernels);
- ``evaluate:<dataset>/<model>/metrics.parquet`` (or the report's concatenated table): the
  ``pca_error_pct``, ``primitive_error_pct`` and ``combined_error_pct`` rows (``method`` vmp, promp
  or dmp; ``condition`` start_goal or via3; ``task`` a grasp type, empty for all of them);
- ``generate:<dataset>/<model>/example.npz``: ``adapt_*`` (one grasp type's primitive under
  start, goal, via-point and tau adaptations).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from synpipe.report.figures import integer_ticks, save_figure, styles, subplots, wrap  # noqa: E402

__all__ = ["adaptation_figure", "coordinate_unit", "kernel_sweep_figure", "primitive_band_figure",
           "primitive_error_figure", "primitive_tables"]

#: Seed 002's numbers on its own data (IV-A), for the error table.
SEED_002 = {"pca_pct": 3.9, "vmp_start_goal_pct": 7.0, "vmp_via3_pct": 3.9, "combined_via3_pct": 5.9}
CONDITION_LABELS = {"start_goal": "start and goal", "via3": "start, goal and 3 via-points"}


def coordinate_unit(model: Mapping[str, Any]) -> str:
    """The unit of a synergy coordinate of ``model`` (a vmp or pca model description): the data
    unit where the synergies were fitted on unscaled joints, else standard deviations."""
    scale = np.asarray(model.get("scale", [1.0]), dtype=np.float64)
    units = model.get("units", "rad")
    units = units if isinstance(units, str) else str(units.get("mean", ["rad"])[0])
    return units if np.allclose(scale, 1.0) else "SD"


def primitive_band_figure(example: Mapping[str, Any], path: Path, colors: Sequence[str], dpi: int,
                          title: str = "", n_show: int = 3, unit: str = "rad") -> None:
    """Per grasp type (rows) and synergy (columns): the training demonstrations, the primitive's
    mean and its ±2σ band (weights' Gaussian, at the mean start and goal).

    Parameters
    ----------
    example : mapping
        The evaluate stage's ``example.npz`` of a vmp model (``band_types``, ``band_progress``,
        ``band_demos`` (n_types, n_demos_max, n, k; NaN padded), ``band_mean``, ``band_sd``).
    """
    types = [str(t) for t in example["band_types"]]
    p = np.asarray(example["band_progress"])
    demos, mean, sd = (np.asarray(example[k]) for k in ("band_demos", "band_mean", "band_sd"))
    k = min(n_show, mean.shape[2])
    fig, axes = subplots(len(types), k, figsize=(3.2 * k, 2.2 * len(types) + 0.8), sharex=True, squeeze=False)
    for i, t in enumerate(types):
        for j in range(k):
            ax = axes[i, j]
            for d in demos[i]:
                if np.all(np.isfinite(d[:, j])):
                    ax.plot(p, d[:, j], color="0.55", lw=0.7)
            col = colors[0]
            ax.fill_between(p, mean[i, :, j] - 2 * sd[i, :, j], mean[i, :, j] + 2 * sd[i, :, j], color=col,
                            alpha=0.25, lw=0, label="±2σ")
            ax.plot(p, mean[i, :, j], color=col, lw=1.5, label="primitive mean")
            ax.tick_params(labelsize=7)
            if i == 0:
                ax.set_title(f"synergy {j + 1}", fontsize=9)
            if j == 0:
                ax.set_ylabel(t, fontsize=8)
    axes[0, 0].plot([], [], color="0.55", lw=0.7, label="demonstrations (train)")
    axes[0, 0].legend(fontsize=6)
    fig.supxlabel("progress (0 start, 1 goal)", fontsize=8)
    fig.supylabel(f"synergy coordinate ({unit}), per grasp type", fontsize=8)
    fig.suptitle(wrap(title or "synergy primitives per grasp type", 3.2 * k, 9), fontsize=9)
    save_figure(fig, path, dpi)


def adaptation_figure(example: Mapping[str, Any], path: Path, colors: Sequence[str], dpi: int,
                      title: str = "", n_show: int = 2, unit: str = "rad") -> None:
    """One grasp type's primitive adapted by start, goal, via-points and τ, in the first synergies:
    the variants without via-points (τ, goal, sampled weights) in the top row, those with
    via-points in the bottom row, the mean primitive (first variant) in both.

    Parameters
    ----------
    example : mapping
        The generate stage's ``example.npz`` of a vmp model (``adapt_type``, ``adapt_labels``,
        ``adapt_time`` (n_variants, n), ``adapt_y`` (n_variants, n, k), ``adapt_via_time``
        (n_variants, m; NaN padded), ``adapt_via_y`` (n_variants, m, k)).
    """
    labels = [str(s) for s in example["adapt_labels"]]
    t, y = np.asarray(example["adapt_time"]), np.asarray(example["adapt_y"])
    vt, vy = np.asarray(example["adapt_via_time"]), np.asarray(example["adapt_via_y"])
    k = min(n_show, y.shape[2]) if y.ndim == 3 else 0
    has_via = [bool(np.isfinite(vt[i]).any()) for i in range(len(labels))]
    groups = [[0] + [i for i in range(1, len(labels)) if not has_via[i]],
              [0] + [i for i in range(1, len(labels)) if has_via[i]]]
    fig, axes = subplots(2, max(k, 1), figsize=(5.0 * max(k, 1), 6.6), sharex=True, squeeze=False)
    for row, members in enumerate(groups):
        pairs = styles(colors, len(members))
        for j in range(k):
            ax = axes[row, j]
            for n, i in enumerate(members):
                col = "k" if i == 0 else pairs[n - 1][0]
                ax.plot(t[i], y[i, :, j], color=col, lw=1.6 if i == 0 else 1.0, ls="-" if i == 0 else "--",
                        label=labels[i])
                ok = np.isfinite(vt[i])
                if ok.any():
                    ax.plot(vt[i, ok], vy[i, ok, j], "o", color=col, ms=6, mfc="none")
                ax.plot(t[i, [0, -1]], y[i, [0, -1], j], "s", color=col, ms=3)
            ax.set_ylabel(f"synergy {j + 1} ({unit})", fontsize=8)
            ax.tick_params(labelsize=7)
        axes[row, -1].legend(fontsize=6, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("time (s)", fontsize=8)
    head = title or f"{example['adapt_type']}: adaptation of the primitive"
    fig.suptitle(wrap(f"{head}: start, goal and speed (top), via-points (bottom); squares: "
                      "start and goal, circles: via-points", 5.0 * max(k, 1), 9), fontsize=9)
    save_figure(fig, path, dpi)


def kernel_sweep_figure(example: Mapping[str, Any], path: Path, colors: Sequence[str], dpi: int,
                        n_kernels: int | None = None, title: str = "") -> None:
    """Seed 002, Fig. 2: error of the primitive alone against the number of kernels.

    Parameters
    ----------
    example : mapping
        The evaluate stage's ``example.npz`` of a vmp model (``sweep_kernels`` and
        ``sweep_<split>_<cond>`` for split train / test, cond start_goal / via3).
    n_kernels : int, optional
        The configured number of kernels, marked by a vertical line.
    """
    ks = np.asarray(example["sweep_kernels"])
    fig, ax = subplots(figsize=(6.4, 3.8))
    i = 0
    for split, ls in (("train", "-"), ("test", "--")):
        for cond, lab in CONDITION_LABELS.items():
            key = f"sweep_{split}_{cond}"
            if key in example:
                ax.plot(ks, np.asarray(example[key]), ls, marker="o", ms=2.5, color=colors[i % len(colors)],
                        label=f"{lab}, {split}" + (" (in-sample)" if split == "train" else ""))
            i += 1
    if n_kernels is not None:
        ax.axvline(n_kernels, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel("number of kernels K")
    ax.set_ylabel("error of the primitive (% of max |q|)")
    ax.set_ylim(bottom=0)
    integer_ticks(ax)
    ax.legend(fontsize=7)
    ax.set_title(wrap(title or "representation error against the number of kernels", 6.4, 9), fontsize=9)
    save_figure(fig, path, dpi)


def _value(df: pd.DataFrame, metric: str, task: str | None = None, **quals: str) -> float:
    """The value of ``metric`` with these qualifiers (``task`` None: all grasp types), NaN if absent."""
    sel = df[df.metric == metric]
    sel = sel[sel.task.isna()] if task is None else sel[sel.task == task]
    for col in ("method", "condition"):
        sel = sel[sel[col] == quals[col]] if col in quals else sel[sel[col].isna()]
    return float(sel.value.iloc[0]) if len(sel) else math.nan


def _select(metrics: pd.DataFrame, dataset: str, model: str, split: str) -> pd.DataFrame:
    return metrics[(metrics.dataset == dataset) & (metrics.model == model) & (metrics.split == split)]


def _types(df: pd.DataFrame) -> list[str]:
    return sorted(str(t) for t in df[df.metric == "pca_error_pct"].task.dropna().unique())


def primitive_error_figure(metrics: pd.DataFrame, dataset: str, model: str, path: Path,
                           colors: Sequence[str], dpi: int, split: str = "test") -> None:
    """Seed 002, Fig. 3: per grasp type the error of the PCA representation, of the primitive and
    of both combined, with start and goal only (left) and with three via-points (right)."""
    df = _select(metrics, dataset, model, split)
    types: list[str | None] = [*_types(df), None]
    x = np.arange(len(types))
    fig, axes = subplots(1, 2, figsize=(11, 3.8), sharey=True)
    for ax, (cond, lab) in zip(axes, CONDITION_LABELS.items(), strict=True):
        vmp = {"method": "vmp", "condition": cond}
        for i, (metric, quals, name) in enumerate((("pca_error_pct", {}, "PCA synergies"),
                                                   ("primitive_error_pct", vmp, "primitive (VMP)"),
                                                   ("combined_error_pct", vmp, "combined"))):
            v = [_value(df, metric, t, **quals) for t in types]
            ax.bar(x + (i - 1) * 0.27, v, width=0.27, color=colors[i % len(colors)], label=name)
        ax.set_xticks(x, [t or "all" for t in types], rotation=30, ha="right", fontsize=8)
        ax.set_xlabel("grasp type")
        ax.set_title(lab, fontsize=9)
    axes[0].set_ylabel("error (% of max |q|)")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{dataset}/{model}: representation error per grasp type ({split} split)", fontsize=10)
    save_figure(fig, path, dpi)


def primitive_tables(metrics: pd.DataFrame, dataset: str, model: str,
                     split: str = "test") -> dict[str, pd.DataFrame]:
    """The report's tables of one vmp model.

    Returns
    -------
    dict
        ``"errors"``: one row per grasp type, then ``all`` and seed 002's own numbers: the error of
        the PCA representation, of the primitive (start and goal; three via-points) and of both
        combined, % of the largest joint angle.  ``"peers"``: VMP, ProMP and DMP on the same
        demonstrations and conditioning: the primitive's error and the combined error (NaN where it
        does not apply: a DMP has no via-points; no peer rows without movement_primitives).  Their
        fit times are not metrics (a note of the evaluate stage).
    """
    df = _select(metrics, dataset, model, split)
    rows: list[dict[str, Any]] = []
    for t in [*_types(df), None]:
        row = {"dataset": dataset, "model": model, "grasp_type": t or "all",
               "pca_pct": _value(df, "pca_error_pct", t)}
        for c in CONDITION_LABELS:
            row[f"vmp_{c}_pct"] = _value(df, "primitive_error_pct", t, method="vmp", condition=c)
            row[f"combined_{c}_pct"] = _value(df, "combined_error_pct", t, method="vmp", condition=c)
        rows.append(row)
    rows.append({"dataset": dataset, "model": model, "grasp_type": "seed 002 (its own data)",
                 "combined_start_goal_pct": math.nan, **SEED_002})
    errors = pd.DataFrame(rows, columns=["dataset", "model", "grasp_type", "pca_pct", "vmp_start_goal_pct",
                                         "vmp_via3_pct", "combined_start_goal_pct", "combined_via3_pct"])
    peer_rows = []
    for name, label in (("vmp", "VMP"), ("promp", "ProMP"), ("dmp", "DMP")):
        if name != "vmp" and not (df.method == name).any():
            continue
        prow: dict[str, Any] = {"dataset": dataset, "model": model, "primitive": label}
        for c in CONDITION_LABELS:
            prow[f"{c}_pct"] = _value(df, "primitive_error_pct", method=name, condition=c)
            prow[f"combined_{c}_pct"] = _value(df, "combined_error_pct", method=name, condition=c)
        peer_rows.append(prow)
    peers = pd.DataFrame(peer_rows, columns=["dataset", "model", "primitive", "start_goal_pct", "via3_pct",
                                             "combined_start_goal_pct", "combined_via3_pct"])
    return {"errors": errors, "peers": peers}
