"""Report figures (matplotlib, Agg backend, PNG)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from synpipe.core.metrics import metric_names  # noqa: E402


def _save(fig: plt.Figure, path: Path, dpi: int) -> None:
    fig.tight_layout()
    # fixed metadata so equal figures give equal bytes
    fig.savefig(path, dpi=dpi, metadata={"Software": None})
    plt.close(fig)


def variance_figure(metrics: pd.DataFrame, dataset: str, path: Path, colors: Sequence[str],
                    dpi: int) -> None:
    """Explained variance per synergy (bars) and cumulatively (lines), per model."""
    df = metrics[(metrics.dataset == dataset) & (metrics.split == "train")]
    models = sorted(df.model.unique())
    fig, axes = plt.subplots(1, len(models), figsize=(5 * len(models), 3.4), squeeze=False)
    for ax, (i, model) in zip(axes[0], enumerate(models), strict=True):
        d = df[df.model == model]
        r = d[d.metric == "explained_variance_ratio"].sort_values("n_synergies")
        c = d[d.metric == "cumulative_explained_variance"].sort_values("n_synergies")
        col = colors[i % len(colors)]
        ax.bar(r.n_synergies, 100 * r.value, color=col, alpha=0.6, label="per synergy")
        ax.plot(c.n_synergies, 100 * c.value, "o-", color=col, ms=3, label="cumulative")
        for thr in (85, 90):
            ax.axhline(thr, color="0.5", lw=0.8, ls="--")
        ax.set_xlabel("synergy")
        ax.set_ylabel("explained variance (%)")
        ax.set_title(f"{dataset} / {model} ({d.variant.iloc[0]})", fontsize=9)
        ax.set_ylim(0, 102)
        ax.legend(fontsize=8, loc="center right")
    _save(fig, path, dpi)


def error_figure(metrics: pd.DataFrame, dataset: str, path: Path, colors: Sequence[str],
                 dpi: int) -> None:
    """Test reconstruction error against the number of synergies (seed 000, Fig. 2)."""
    df = metrics[(metrics.dataset == dataset) & (metrics.split == "test")]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for i, model in enumerate(sorted(df.model.unique())):
        d = df[df.model == model]
        units = str(d.units.iloc[0])
        names = metric_names(units)
        for ax, metric, label in ((axes[0], names["error_pct"], "error (% of max |value|)"),
                                  (axes[1], names["mse"], f"MSE ({units}²)")):
            s = d[d.metric == metric].sort_values("n_synergies")
            if metric == names["mse"]:  # all synergies reconstruct exactly: off a log axis
                s = s[s.value > 1e-12 * s.value.max()]
            ax.plot(s.n_synergies, s.value, "o-", ms=3, color=colors[i % len(colors)],
                    label=f"{model} ({d.variant.iloc[0]})")
            ax.set_xlabel("number of synergies")
            ax.set_ylabel(label)
    axes[1].set_yscale("log")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{dataset}: reconstruction error on the test split", fontsize=10)
    _save(fig, path, dpi)


def trajectory_figure(example: dict[str, np.ndarray], path: Path, title: str,
                      colors: Sequence[str], dpi: int) -> None:
    """Recorded against reconstructed joint trajectories of one test recording."""
    t = example["time"]
    q, qh = example["recorded"], example["reconstructed"]
    names = [str(n) for n in example["joint_names"]]
    n = len(names)
    cols = 4 if n > 8 else 2
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.0 * cols, 1.6 * rows), sharex=True,
                             squeeze=False)
    for j, ax in enumerate(axes.flat):
        if j >= n:
            ax.axis("off")
            continue
        ax.plot(t, q[:, j], color="k", lw=1.0, label="recorded")
        ax.plot(t, qh[:, j], color=colors[1 % len(colors)], lw=1.0, ls="--",
                label="reconstructed")
        ax.set_title(names[j], fontsize=8)
        ax.tick_params(labelsize=7)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.supxlabel("time (s)", fontsize=8)
    units = str(example["units"]) if "units" in example else "rad"
    fig.supylabel("angle (rad)" if units == "rad" else f"value ({units})", fontsize=8)
    _save(fig, path, dpi)


def synergy_bars_figure(model: dict, path: Path, colors: Sequence[str], dpi: int,
                        n_show: int = 3) -> None:
    """The first synergies drawn as joint-angle bars: one standard deviation of each."""
    names = model["joint_names"]
    comps = np.asarray(model["components"]) * np.asarray(model["scale"])
    sd = np.sqrt(np.asarray(model["explained_variance"]))[: comps.shape[0]]
    n_show = min(n_show, comps.shape[0])
    fig, axes = plt.subplots(n_show, 1, figsize=(max(6, 0.35 * len(names)), 1.9 * n_show),
                             sharex=True, squeeze=False)
    x = np.arange(len(names))
    for i in range(n_show):
        ax = axes[i, 0]
        ax.bar(x, comps[i] * sd[i], color=colors[i % len(colors)])
        ax.axhline(0, color="k", lw=0.6)
        ev = 100 * model["explained_variance_ratio"][i]
        ax.set_ylabel(f"synergy {i + 1}\n({ev:.0f} %)", fontsize=8)
    axes[-1, 0].set_xticks(x, names, rotation=70, fontsize=7)
    fig.suptitle(f"{model['dataset']} / {model['model']}: joint change for +1 SD of each "
                 f"synergy ({model['units']['mean'][0]})", fontsize=10)
    _save(fig, path, dpi)
