"""Report figures of the latent synergy spaces (seeds 000 and 001; matplotlib, Agg, PNG)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.report.figures import (
    integer_ticks,
    plt,
    save_figure,
    styles,
    subplots,
    top_channels,
    value_label,
    wrap,
)

#: The training losses' axis labels (the ``history`` keys of a neural model).
LOSS_LABELS = {"alpha": "α, the KLD weight (0-1)", "kld": "KL divergence (nats per frame)",
               "l1": "l1 · Σ|w| (nats per frame)", "reconstruction": "−log-likelihood (nats per frame)",
               "total": "α·KLD + NLL + L1 (nats per frame)", "kl_inducing": "KL, inducing points (nats)",
               "kl_latent": "KL, latent points (nats)"}
#: The fraction of the first epochs left out of a loss axis's range (the first epochs' loss is
#: orders of magnitude above the rest and would flatten every curve).
LOSS_BURN_IN = 0.05


def sweep_figure(sweeps: Sequence[Mapping[str, Any]], path: Path, colors: Sequence[str], dpi: int) -> None:
    """Seed 000, Fig. 2: the validation error in % of the maximum joint angle (100·RMSE / max|q|)
    against the latent dimension, one line per model, on a linear axis as the paper plots it."""
    fig, ax = subplots(figsize=(6.0, 3.8))
    ordered = sorted(sweeps, key=lambda s: s["model"])
    for (col, ls), s in zip(styles(colors, len(ordered)), ordered, strict=True):
        ax.plot(s["dims"], s["error_pct"], marker="o", ls=ls, ms=3, color=col,
                label=f"{s['model']} ({s['kind']}, {s['features']})")
    units = str(sweeps[0].get("data_units", str(sweeps[0]["units"]).removesuffix("^2")))
    ax.set_xlabel("latent dimension (number of synergies)")
    ax.set_ylabel("validation error (% of max |q|)" if units == "rad"
                  else "validation error (% of max |value|)")
    ax.set_ylim(bottom=0)
    integer_ticks(ax)
    ax.legend(fontsize=7)
    ax.set_title(f"{sweeps[0]['dataset']}: error against the latent dimension (seed 000, Fig. 2)", fontsize=9)
    save_figure(fig, path, dpi)


def loss_curves_figure(histories: Mapping[str, Mapping[str, Sequence[float]]], path: Path,
                       colors: Sequence[str], dpi: int) -> None:
    """Training losses per epoch of every neural model of a dataset (first training step); each
    axis spans the values after the first :data:`LOSS_BURN_IN` of the epochs."""
    keys = sorted({k for h in histories.values() for k in h})
    cols = min(3, len(keys))
    rows = -(-len(keys) // cols)
    fig, axes = subplots(rows, cols, figsize=(4.0 * cols, 2.8 * rows), squeeze=False)
    models = sorted(histories.items())
    pairs = styles(colors, len(models))
    for n, ax in enumerate(axes.flat):
        if n >= len(keys):
            ax.axis("off")
            continue
        key = keys[n]
        lo, hi = np.inf, -np.inf
        for (col, ls), (model, h) in zip(pairs, models, strict=True):
            if key in h and len(h[key]):
                y = np.asarray(h[key], dtype=np.float64)
                ax.plot(np.arange(1, len(y) + 1), y, lw=1.0, color=col, ls=ls, label=model)
                tail = y[int(len(y) * LOSS_BURN_IN):]
                tail = tail[np.isfinite(tail)]
                if tail.size:
                    lo, hi = min(lo, float(tail.min())), max(hi, float(tail.max()))
        if np.isfinite(lo) and hi > lo:
            pad = 0.05 * (hi - lo)
            ax.set_ylim(lo - pad, hi + pad)
        ax.set_xlabel("epoch")
        ax.set_ylabel(LOSS_LABELS.get(key, key), fontsize=8)
        integer_ticks(ax)
        ax.set_title(key, fontsize=9)
        ax.tick_params(labelsize=7)
    axes.flat[0].legend(fontsize=7)
    save_figure(fig, path, dpi)


def latent_map_figure(ex: Mapping[str, np.ndarray], path: Path, title: str, colors: Sequence[str],
                      dpi: int) -> None:
    """log √det M over the first two latent axes with the test trajectories and the example's
    Euclidean and Riemannian paths between its key configurations (seed 000, Figs. 5-6)."""
    fig, ax = subplots(figsize=(6.0, 4.8))
    x, y, lv = ex["map_x"], ex["map_y"], ex["map_log_volume"]
    if y.size > 1:
        im = ax.pcolormesh(x, y, lv, shading="auto", cmap="viridis")
        fig.colorbar(im, ax=ax, label="log volume  log √det M(z)")
    Z, off = ex["latent_test"], ex["latent_test_offsets"]
    for a, b in zip(off[:-1], off[1:], strict=True):
        ax.plot(Z[a:b, 0], Z[a:b, 1] if Z.shape[1] > 1 else np.zeros(b - a), color="w", lw=0.6, alpha=0.7)
    for key, col, lab in (("latent_euclidean", colors[1 % len(colors)], "Euclidean"),
                          ("latent_riemannian", colors[3 % len(colors)], "Riemannian")):
        P = ex[key]
        ax.plot(P[:, 0], P[:, 1] if P.shape[1] > 1 else np.zeros(len(P)), color=col, lw=1.6, label=lab)
    K = ex["latent_keys"]
    ax.plot(K[:, 0], K[:, 1] if K.shape[1] > 1 else np.zeros(len(K)), "o", color="r", ms=4,
            label="key configurations")
    ax.set_xlabel("z1 (latent units)")
    ax.set_ylabel("z2 (latent units; other axes at the test codes' mean)", fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(title, fontsize=9)
    save_figure(fig, path, dpi)


def sigma_band_figure(ex: Mapping[str, np.ndarray], path: Path, title: str, colors: Sequence[str],
                      dpi: int, n_joints: int = 8) -> list[str]:
    """Demonstration, reconstruction ± 2σ of the decoder, Euclidean and Riemannian paths between the
    key configurations, for the ``n_joints`` joints that vary most in the demonstration (seed 000,
    Fig. 3 b-c).

    Returns
    -------
    list of str
        The joints drawn, in joint order.
    """
    t = ex["time"]
    all_names = [str(n) for n in ex["joint_names"]]
    shown = top_channels(np.asarray(ex["recorded"]), n_joints)
    names = [all_names[j] for j in shown]
    cols = 4 if len(names) > 6 else 2
    rows = int(np.ceil(len(names) / cols))
    fig, axes = subplots(rows, cols, figsize=(3.2 * cols, 1.7 * rows + 1.0), sharex=True, squeeze=False)
    keys = ex["key_frames"]
    for k, ax in enumerate(axes.flat):
        if k >= len(names):
            ax.axis("off")
            continue
        j = shown[k]
        r, s = ex["reconstructed"][:, j], ex["reconstructed_std"][:, j]
        ax.fill_between(t, r - 2 * s, r + 2 * s, color=colors[0], alpha=0.2, lw=0)
        ax.plot(t, ex["recorded"][:, j], color="k", lw=1.0, label="demonstration")
        ax.plot(t, r, color=colors[0], lw=1.0, label="reconstruction ± 2σ")
        ax.plot(t, ex["euclidean"][:, j], color=colors[1 % len(colors)], lw=1.0, ls="--", label="Euclidean")
        ax.plot(t, ex["riemannian"][:, j], color=colors[3 % len(colors)], lw=1.0, ls=":", label="Riemannian")
        ax.plot(t[keys], ex["recorded"][keys, j], "o", color="r", ms=2.5, label="key configurations")
        ax.set_title(names[k], fontsize=8)
        ax.tick_params(labelsize=7)
    axes.flat[0].legend(fontsize=6)
    fig.suptitle(wrap(title, 3.2 * cols, 9), fontsize=9)
    fig.supxlabel("time (s)", fontsize=8)
    fig.supylabel(value_label(str(ex["units"]) if "units" in ex else "rad"), fontsize=8)
    save_figure(fig, path, dpi)
    return names


def _hand_side(ax: Any, q: np.ndarray) -> None:
    """One glove posture drawn from the hand model's forward kinematics (palm frame, x-z view)."""
    from synpipe.core.hand_model import FINGER_BASES_M, fingertips_from_glove_angles

    tips = fingertips_from_glove_angles(q[None])[0]
    for f in range(5):
        b, e = FINGER_BASES_M[f], tips[f]
        ax.plot([b[0], e[0]], [b[1], e[1]], "-", lw=1.2, color="C0" if f == 0 else "C1")
        ax.plot(e[0], e[1], "o", ms=2, color="k")
    ax.plot(FINGER_BASES_M[:, 0], FINGER_BASES_M[:, 1], "-", lw=0.8, color="0.5")


def posture_grid_figure(grids: Mapping[str, np.ndarray], path: Path, title: str, dpi: int) -> None:
    """A 5×5 grid of decoded glove postures per model over its first two latent axes, each drawn
    from the hand model (fingertips in the palm frame, seen from the back of the hand; seed 001,
    Fig. 3)."""
    models = sorted(grids)
    n = grids[models[0]].shape[0]
    fig = plt.figure(figsize=(3.3 * len(models), 3.9))
    sub = fig.subfigures(1, len(models), squeeze=False)[0]
    for sf, model in zip(sub, models, strict=True):
        axes = sf.subplots(n, n)
        for i in range(n):
            for j in range(n):
                ax = axes[n - 1 - i, j]
                _hand_side(ax, grids[model][i, j])
                ax.set_aspect("equal")
                ax.set_xlim(-0.06, 0.13)
                ax.set_ylim(-0.07, 0.10)
                ax.axis("off")
        sf.suptitle(model, fontsize=9, y=0.94)
    fig.suptitle(title, fontsize=10, y=1.04)
    fig.savefig(path, dpi=dpi, metadata={"Software": None}, bbox_inches="tight")
    plt.close(fig)
