"""Report figures (matplotlib, Agg backend, PNG).

Conventions every figure follows: a unit on every axis; integer ticks where the axis counts
(synergies, kernels); colours that do not repeat within one legend (:func:`styles`); at most
:data:`MAX_PANELS` small panels, the channels that vary most where there are more (the figure
function returns the names it shows, for the caption); a log axis clipped to the meaningful range
(:func:`log_floor`); constrained layout, so titles and labels do not collide.
"""

from __future__ import annotations

import contextlib
import textwrap
import threading
import warnings
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.colors import to_hex  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

#: The most panels of one channel each that a figure draws; beyond, the channels that vary most.
MAX_PANELS = 16
#: A log axis shows values down to this fraction of its largest value: below are numerical
#: zeros (every synergy kept reconstructs exactly), which would stretch the axis over 30 decades.
LOG_FLOOR = 1e-6
LINE_STYLES = ("-", "--", ":", "-.")


#: per thread, the figures whose drawing is deferred (:func:`deferred_saves`): (figure, path, dpi).
#: Per thread because stage instances that wait on a map (seceded Dask tasks) share their
#: worker process with the next task: a module-wide list let one dataset's figures task collect
#: another's figures, which were then never drawn.
_STATE = threading.local()


@contextlib.contextmanager
def deferred_saves() -> Iterator[list[tuple[plt.Figure, str, int]]]:
    """Collect the figures saved inside the block instead of drawing them; yields the list.

    Drawing (constrained layout, rasterising, PNG encoding) is most of a figure's cost and
    each figure is independent, so the report hands the list to :func:`render_figure` as a
    map: drawn in this process when there are few (no copy at all), else pickled to the pool's
    or the cluster's workers (a figure pickles whole, so it draws the same bytes).
    """
    previous = getattr(_STATE, "deferred", None)
    mine: list[tuple[plt.Figure, str, int]] = []
    _STATE.deferred = mine
    try:
        yield mine
    finally:
        _STATE.deferred = previous


def render_figure(item: tuple[plt.Figure, str, int]) -> str:
    """Draw one figure collected by :func:`deferred_saves` to its PNG; returns the path."""
    fig, path, dpi = item
    _draw(fig, Path(path), dpi)
    return path


def _draw(fig: plt.Figure, path: Path, dpi: int) -> None:
    # fixed metadata so equal figures give equal bytes
    fig.savefig(path, dpi=dpi, metadata={"Software": None})
    plt.close(fig)


def save_figure(fig: plt.Figure, path: Path, dpi: int) -> None:
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    deferred = getattr(_STATE, "deferred", None)
    if deferred is not None:
        plt.close(fig)  # out of pyplot's registry (it warns past 20 open); it still draws
        deferred.append((fig, str(path), dpi))
        return
    _draw(fig, path, dpi)


def subplots(nrows: int = 1, ncols: int = 1, **kw: Any) -> tuple[plt.Figure, Any]:
    """``plt.subplots`` with constrained layout (titles, suptitles and labels do not collide)."""
    return plt.subplots(nrows, ncols, layout="constrained", **kw)


def styles(colors: Sequence[str], n: int) -> list[tuple[str, str]]:
    """``n`` distinct (colour, line style) pairs for the lines of one legend.

    The configured ``colors`` first, then the tab10 colours not among them; past those the
    same colours again with the next line style, so no two entries look the same.
    """
    base: list[str] = []
    tab10 = [to_hex(c) for c in plt.get_cmap("tab10").colors]  # type: ignore[attr-defined]
    for c in [*colors, *tab10]:
        h = to_hex(c)
        if h not in base:
            base.append(h)
    return [(base[i % len(base)], LINE_STYLES[(i // len(base)) % len(LINE_STYLES)]) for i in range(n)]


def integer_ticks(ax: Axes, axis: str = "x") -> None:
    """Integer ticks on a counting axis (synergies, kernels, recordings)."""
    (ax.xaxis if axis == "x" else ax.yaxis).set_major_locator(MaxNLocator(integer=True))


def log_floor(values: Any, floor: float = LOG_FLOOR) -> float:
    """The lowest value a log axis of ``values`` shows: ``floor`` times the largest positive one."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v) & (v > 0)]
    return float(v.max() * floor) if v.size else floor


def top_channels(values: np.ndarray, n: int = MAX_PANELS, other: np.ndarray | None = None) -> list[int]:
    """Indices of the ``n`` channels of ``values`` (n_frames, n_channels) that matter most, in
    channel order; every channel where there are at most ``n``.

    A channel's weight is its variance, plus, with ``other`` (the reconstruction or the generated
    motion, same shape), its mean squared difference to it: a channel that does not move but is
    reconstructed badly matters too.
    """
    values = np.asarray(values, dtype=np.float64)
    k = values.shape[1]
    if k <= n:
        return list(range(k))
    x = np.where(np.isfinite(values), values, np.nan)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a channel never measured: weight -1
        weight = np.nanvar(x, axis=0)
        if other is not None:
            weight = weight + np.nanmean((x - np.asarray(other, dtype=np.float64)) ** 2, axis=0)
    weight = np.nan_to_num(weight, nan=-1.0)
    return sorted(int(i) for i in np.argsort(-weight, kind="stable")[:n])


def wrap(title: str, fig_width_in: float, fontsize: float = 10) -> str:
    """``title`` wrapped to the width of its figure."""
    return textwrap.fill(title, max(30, int(fig_width_in * 115 / fontsize)), break_on_hyphens=False)


def value_label(units: str) -> str:
    """The axis label of a recorded value in ``units``."""
    return {"rad": "angle (rad)", "m": "position (m)", "deg": "angle (deg)"}.get(units, f"value ({units})")


def variance_figure(metrics: pd.DataFrame, dataset: str, path: Path, colors: Sequence[str],
                    dpi: int) -> None:
    """Explained variance per synergy (bars) and cumulatively (lines), per model."""
    df = metrics[(metrics.dataset == dataset) & (metrics.split == "train")]
    # models with a variance per component (not the neural ones: one latent size each)
    models = sorted(df[df.metric == "explained_variance_ratio"].model.unique())
    cols = min(2, len(models))  # two panels a row: four in one would shrink to unreadable on the page
    rows = -(-len(models) // cols)
    fig, axes = subplots(rows, cols, figsize=(5 * cols, 3.2 * rows + 0.4), squeeze=False)
    for ax in axes.flat[len(models):]:
        ax.axis("off")
    pairs = styles(colors, len(models))
    for ax, (i, model) in zip(axes.flat, enumerate(models), strict=False):
        d = df[df.model == model]
        r = d[d.metric == "explained_variance_ratio"].sort_values("n_synergies")
        c = d[d.metric == "cumulative_explained_variance"].sort_values("n_synergies")
        col = pairs[i][0]
        ax.bar(r.n_synergies, 100 * r.value, color=col, alpha=0.6, label="per synergy")
        ax.plot(c.n_synergies, 100 * c.value, "o-", color=col, ms=3, label="cumulative")
        for thr in (85, 90):
            ax.axhline(thr, color="0.5", lw=0.8, ls="--")
        ax.set_xlabel("synergy (index)")
        ax.set_ylabel("explained variance (%)")
        integer_ticks(ax)
        ax.set_title(f"{model} ({d.variant.iloc[0]})", fontsize=9)
        ax.set_ylim(0, 102)
        ax.legend(fontsize=8, loc="center right")
    fig.suptitle(f"{dataset}: explained variance (training split)", fontsize=10)
    save_figure(fig, path, dpi)


def error_figure(metrics: pd.DataFrame, dataset: str, path: Path, colors: Sequence[str],
                 dpi: int) -> None:
    """Test reconstruction error against the number of synergies (seed 000, Fig. 2)."""
    df = metrics[(metrics.dataset == dataset) & (metrics.split == "test")]
    models = sorted(df.model.unique())
    fig, axes = subplots(1, 2, figsize=(10, 3.6))
    all_units = sorted({str(u) for u in df.joint_units})
    floor = log_floor(df[df.metric == "mse"].value)
    pct = "error (% of max |q|)" if all_units == ["rad"] else "error (% of max |value|)"
    lowest = np.inf
    for (col, ls), model in zip(styles(colors, len(models)), models, strict=True):
        d = df[df.model == model]
        for ax, metric in ((axes[0], "error_pct"), (axes[1], "mse")):
            s = d[d.metric == metric].sort_values("n_synergies")
            if metric == "mse":  # every synergy kept reconstructs exactly: off the log axis
                s = s[s.value >= floor]
                lowest = min(lowest, float(s.value.min())) if len(s) else lowest
            ax.plot(s.n_synergies, s.value, marker="o", ls=ls, ms=3, color=col,
                    label=f"{model} ({d.variant.iloc[0]})")
    for ax, label in ((axes[0], pct), (axes[1], "MSE (" + ", ".join(f"{u}²" for u in all_units) + ")")):
        ax.set_xlabel("number of synergies")
        ax.set_ylabel(label)
        integer_ticks(ax)
    axes[0].set_ylim(bottom=0)
    axes[1].set_yscale("log")
    axes[1].set_ylim(bottom=max(floor, 0.5 * lowest) if np.isfinite(lowest) else floor)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{dataset}: reconstruction error on the test split", fontsize=10)
    save_figure(fig, path, dpi)


def trajectory_figure(example: dict[str, np.ndarray], path: Path, title: str,
                      colors: Sequence[str], dpi: int,
                      labels: tuple[str, str] = ("recorded", "reconstructed"),
                      xlabel: str = "time (s)") -> list[str]:
    """Recorded against reconstructed (or generated) joint trajectories of one test recording,
    one panel per channel: every channel up to :data:`MAX_PANELS`, else the ones that move most
    in the recording or differ most from it (:func:`top_channels`).

    Returns
    -------
    list of str
        The channels drawn, in channel order.
    """
    t = example["time"]
    q, qh = example["recorded"], example["reconstructed"]
    names = [str(n) for n in example["joint_names"]]
    shown = top_channels(q, other=qh)
    n = len(shown)
    cols = 4 if n > 8 else 2
    rows = int(np.ceil(n / cols))
    fig, axes = subplots(rows, cols, figsize=(3.0 * cols, 1.5 * rows + 0.9), sharex=True, squeeze=False)
    for k, ax in enumerate(axes.flat):
        if k >= n:
            ax.axis("off")
            continue
        j = shown[k]
        ax.plot(t, q[:, j], color="k", lw=1.0, label=labels[0])
        ax.plot(t, qh[:, j], color=colors[1 % len(colors)], lw=1.0, ls="--", label=labels[1])
        ax.set_title(names[j], fontsize=8)
        ax.tick_params(labelsize=7)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle(wrap(title, 3.0 * cols), fontsize=10)
    fig.supxlabel(xlabel, fontsize=8)
    units = str(example["units"]) if "units" in example else "rad"
    fig.supylabel(value_label(units), fontsize=8)
    save_figure(fig, path, dpi)
    return [names[j] for j in shown]


def synergy_bars_figure(model: dict, path: Path, colors: Sequence[str], dpi: int,
                        n_show: int = 3) -> None:
    """The first synergies drawn as joint-angle bars: one standard deviation of each."""
    names = model["joint_names"]
    comps = np.asarray(model["components"]) * np.asarray(model["scale"])
    sd = np.sqrt(np.asarray(model["explained_variance"]))[: comps.shape[0]]
    n_show = min(n_show, comps.shape[0])
    width = min(16.0, max(6.0, 0.35 * len(names)))
    fig, axes = subplots(n_show, 1, figsize=(width, 1.9 * n_show + 1.0), sharex=True, squeeze=False)
    x = np.arange(len(names))
    unit = model["units"]["mean"][0]
    for i, col in zip(range(n_show), styles(colors, n_show), strict=True):
        ax = axes[i, 0]
        ax.bar(x, comps[i] * sd[i], color=col[0])
        ax.axhline(0, color="k", lw=0.6)
        ev = 100 * model["explained_variance_ratio"][i]
        ax.set_ylabel(f"synergy {i + 1}\n({ev:.0f} %)\n{unit}", fontsize=8)
    axes[-1, 0].set_xticks(x, names, rotation=70, ha="right", rotation_mode="anchor",
                           fontsize=7 if len(names) <= 40 else 5)
    fig.suptitle(f"{model['dataset']} / {model['model']}: change of each channel for +1 SD of each "
                 f"synergy ({unit})", fontsize=10)
    save_figure(fig, path, dpi)


def retarget_frame_figure(frame: dict[str, np.ndarray], path: Path, caption: str,
                          colors: Sequence[str], dpi: int) -> None:
    """One retargeted frame: the robot drawn from its forward kinematics (joint pivots and
    tips, in its root frame) beside the measured targets (fingertips, for a hand)."""
    pts, par = frame["points"] * 1e3, frame["parents"]
    n_joints = pts.shape[0] - frame["reached"].shape[0] if frame["targets"].size else pts.shape[0]
    fig = plt.figure(figsize=(9, 4.2))
    views = ((25, -60), (85, -90))
    for k, (elev, azim) in enumerate(views):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        for i, p in enumerate(par):
            if p >= 0:
                seg = np.stack([pts[p], pts[i]])
                ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], "-", color=colors[0], lw=2)
        ax.scatter(pts[:n_joints, 0], pts[:n_joints, 1], pts[:n_joints, 2], s=8, color=colors[0],
                   label="robot joints (FK)")
        reached, targets = frame["reached"] * 1e3, frame["targets"] * 1e3
        if targets.size:
            ax.scatter(reached[:, 0], reached[:, 1], reached[:, 2], s=30, color=colors[0], marker="o",
                       label="reached fingertips")
            ax.scatter(targets[:, 0], targets[:, 1], targets[:, 2], s=40, color=colors[1 % len(colors)],
                       marker="x", label="measured fingertips (mapped)")
            for a, b in zip(reached, targets, strict=True):
                ax.plot(*np.stack([a, b]).T, ":", color=colors[1 % len(colors)], lw=1)
        allp = np.vstack([pts, targets]) if targets.size else pts
        c, r = allp.mean(axis=0), max(float(np.ptp(allp, axis=0).max()) / 2, 1.0)
        ax.set_xlim(c[0] - r, c[0] + r)
        ax.set_ylim(c[1] - r, c[1] + r)
        ax.set_zlim(c[2] - r, c[2] + r)
        ax.view_init(elev=elev, azim=azim)
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(5))
        ax.tick_params(labelsize=7)
        ax.set_xlabel("x (mm)", fontsize=8)
        ax.set_ylabel("y (mm)", fontsize=8)
        if k == 0:
            ax.set_zlabel("z (mm)", fontsize=8)
            ax.legend(fontsize=7, loc="upper left")
        else:  # seen from above: the z ticks would pile up on one edge
            ax.set_zticks([])
            ax.set_title("seen from above (+z)", fontsize=8)
    fig.suptitle(wrap(caption, 9, 9), fontsize=9)
    save_figure(fig, path, dpi)


def retarget_residual_figure(summary: Mapping[str, Any], path: Path, colors: Sequence[str],
                             dpi: int) -> str:
    """The fingertip residuals of a hand retargeting (all frames and fingers), as a distribution
    on a log axis, for the mapping used and the other one (solved for comparison).

    Returns the caption, which states the medians and the tolerance.
    """
    fig, ax = subplots(figsize=(6.4, 3.2))
    lines = []
    runs = [(summary.get("mapping", "palm"), summary["residual_hist_mm"], summary["residual_mm"], "-")]
    alt = summary.get("alternative")
    if alt and "residual_hist_mm" in alt:
        runs.append((alt["mapping"], alt["residual_hist_mm"], alt["residual_mm"], "--"))
    for k, (name, hist, stats, ls) in enumerate(runs):
        edges = np.asarray(hist["edges"], dtype=np.float64)
        counts = np.asarray(hist["counts"], dtype=np.float64)
        share = 100.0 * counts / max(counts.sum(), 1.0)
        left = np.maximum(edges[:-1], edges[1] / 2)  # the first bin [0, 0.1) drawn from 0.05 mm
        ax.stairs(share, np.concatenate([left[:1], edges[1:]]), color=colors[k % len(colors)],
                  linestyle=ls, lw=1.6, label=f"{name}{' (used)' if k == 0 else ''}")
        p50 = stats.get("p50")
        lines.append(f"{name} median {p50:.2f} mm" if p50 is not None else f"{name}: none")
    ax.set_xscale("log")
    ax.set_xlabel("fingertip residual (mm, log)")
    ax.set_ylabel("share of fingertips (%)")
    tol = str(summary.get("tolerance", ""))  # "0.1 mm"
    with contextlib.suppress(ValueError, IndexError):
        ax.axvline(float(tol.split()[0]), color="k", lw=0.6, ls=":")
    ax.legend(fontsize=8)
    if alt and int(alt.get("n_recordings", 0)) < int(summary["n_recordings"]):
        # the comparison on fewer recordings says on how many, and why not the others
        why = "; ".join(alt.get("errors", [])) or "not solved"
        lines.append(f"{alt['mapping']} on {alt.get('n_recordings', 0)} of {summary['n_recordings']} "
                     f"recordings: {why}")
    cap = (f"{summary['dataset']}: fingertip residuals onto {summary['robot']} over "
           f"{summary['n_frames']} frames ({'; '.join(lines)}; tolerance {tol}, dotted)")
    ax.set_title(wrap(cap, 6.4, 8), fontsize=8)
    save_figure(fig, path, dpi)
    return cap


def joint_map_frame_figure(frame: dict[str, np.ndarray], path: Path, caption: str,
                           colors: Sequence[str], dpi: int) -> None:
    """One frame of a joint-map retargeting: the robot channels (deg)."""
    names = [str(c) for c in frame["channels"]]
    width = max(5.0, 0.6 * len(names) + 2)
    fig, ax = subplots(figsize=(width, 3.4))
    ax.bar(range(len(names)), np.rad2deg(frame["values"]), color=colors[0])
    ax.set_xticks(range(len(names)), names, rotation=45 if len(names) > 4 else 0,
                  ha="right" if len(names) > 4 else "center")
    ax.set_xlabel("robot channel")
    ax.set_ylabel("joint angle (deg)")
    ax.set_title(wrap(caption, width, 9), fontsize=9)
    save_figure(fig, path, dpi)


def alignment_figure(aligned: dict[str, np.ndarray], group: str, path: Path, colors: Sequence[str],
                     dpi: int, max_joints: int = 4, units: str = "rad") -> list[str]:
    """One group before (time-normalised) and after DTW alignment, the joints that vary most
    across the group, and its warping paths (recording frame against reference frame).

    Returns
    -------
    list of str
        The joints drawn, in joint order.
    """
    sel = [i for i, g in enumerate(aligned["groups"]) if g == group]
    names = [str(j) for j in aligned["joint_names"]]
    X = np.asarray(aligned["X_time"])[sel]  # (n, J, T)
    shown = top_channels(X.transpose(0, 2, 1).reshape(-1, X.shape[1]), max_joints)
    fig, axes = subplots(2, len(shown) + 1, figsize=(3.2 * (len(shown) + 1), 5.4), squeeze=False)
    t = np.linspace(0.0, 1.0, aligned["X"].shape[2])
    for c, j in enumerate(shown):
        for row, (key, label) in enumerate((("X_time", "time-normalised"), ("X", "DTW-aligned"))):
            ax = axes[row, c]
            for i in sel:
                ax.plot(t, aligned[key][i, j], color=colors[row % len(colors)], lw=0.8, alpha=0.7)
            ax.set_title(f"{names[j]}: {label}", fontsize=8)
            ax.set_xlabel("normalised time (0-1)", fontsize=8)
            if c == 0:
                ax.set_ylabel(value_label(units), fontsize=8)
    ax = axes[0, -1]
    for i, (col, ls) in zip(sel, styles(colors, len(sel)), strict=True):
        p = aligned["paths"][aligned["ids"][i]]
        ax.plot(p[:, 0], p[:, 1], lw=0.8, color=col, ls=ls)
    ax.set_title("warping paths", fontsize=8)
    ax.set_xlabel("reference frame (index)", fontsize=8)
    ax.set_ylabel("recording frame (index)", fontsize=8)
    ax = axes[1, -1]
    ax.bar(range(len(sel)), aligned["cost"][sel], color=colors[0])
    ax.set_title("DTW cost to the reference", fontsize=8)
    ax.set_xlabel("recording (index in the group)", fontsize=8)
    ax.set_ylabel(f"DTW distance ({units})", fontsize=8)
    integer_ticks(ax)
    fig.suptitle(f"group {group}", fontsize=9)
    save_figure(fig, path, dpi)
    return [names[j] for j in shown]


def mfpca_figure(model: dict, path: Path, colors: Sequence[str], dpi: int, n_show: int = 2,
                 max_joints: int = 7) -> list[str]:
    """Seed 004 Fig. 6: the mean function and first FPCs of each joint, and the effect of
    +-2 standard deviations of each score on the whole motion; the ``max_joints`` joints with
    the most variance in the first ``n_show`` components where there are more.

    Returns
    -------
    list of str
        The joints drawn, in joint order.
    """
    t = np.asarray(model["t"])
    mean = np.asarray(model["mean"])  # (J, N)
    phi = np.asarray(model["eigenfunctions"])  # (K, J, N)
    sd = np.sqrt(np.asarray(model["eigenvalues"]))
    names = model["joint_names"]
    k = min(n_show, phi.shape[0])
    J = mean.shape[0]
    # the variance each joint carries in the components drawn: sum_k lambda_k * |phi_kj|^2
    energy = ((sd[:k, None, None] * phi[:k]) ** 2).sum(axis=(0, 2))
    shown = list(range(J)) if J <= max_joints else sorted(
        int(i) for i in np.argsort(-energy, kind="stable")[:max_joints])
    units = str(model.get("units", "rad"))
    fig, axes = subplots(k + 1, len(shown), figsize=(2.3 * len(shown), 2.0 * (k + 1) + 0.6), squeeze=False)
    for c, j in enumerate(shown):
        ax = axes[0, c]
        ax.plot(t, mean[j], color="k", lw=1.2, label="mean")
        for i in range(k):
            ax.plot(t, phi[i, j], color=colors[(i + 1) % len(colors)], lw=1, label=f"FPC {i + 1}")
        ax.set_title(names[j], fontsize=8)
        ax.tick_params(labelsize=7)
        if c == 0:
            ax.set_ylabel(f"mean, FPCs\n({units})", fontsize=8)
            ax.legend(fontsize=6)
        for i in range(k):
            ax = axes[i + 1, c]
            ax.plot(t, mean[j], color="k", lw=1)
            ax.plot(t, mean[j] + 2 * sd[i] * phi[i, j], color=colors[0], lw=1, label="+2 SD")
            ax.plot(t, mean[j] - 2 * sd[i] * phi[i, j], color=colors[1 % len(colors)], lw=1, ls="--",
                    label="-2 SD")
            ax.tick_params(labelsize=7)
            if c == 0:
                ax.set_ylabel(f"score {i + 1} ± 2 SD\n({units})", fontsize=8)
                ax.legend(fontsize=6)
    for ax in axes[-1]:
        ax.set_xlabel("normalised time (0-1)", fontsize=8)
    fig.suptitle(wrap(f"mean function and first functional components (row 1, {units}); the motion at "
                      "the mean ±2 SD of each score (rows 2-)", 2.3 * len(shown), 9), fontsize=9)
    save_figure(fig, path, dpi)
    return [str(names[j]) for j in shown]


def manipulation_figure(metrics: pd.DataFrame, dataset: str, model: str, path: Path,
                        colors: Sequence[str], dpi: int) -> None:
    """Seed 003 Figs. 3 and 4: absolute and normalised square error against the number of
    synergies, for the grasp synergies on the grasps and on the manipulation set, the
    synergies recomputed on both, and the extended basis."""
    df = metrics[(metrics.dataset == dataset) & (metrics.model == model) & (metrics.split == "train")]
    labels = {"grasp_on_grasps": "grasp synergies, grasp set",
              "grasp_on_manipulation": "grasp synergies, manipulation set",
              "recomputed": "synergies recomputed on both sets", "extended": "extended basis [E W]"}
    units = str(df.joint_units.iloc[0]) if len(df) else "rad"
    fig, axes = subplots(1, 2, figsize=(10, 3.8))
    floor = 1e-4  # normalised error: below, numerical zeros once the basis spans the set
    for ax, suffix, ylab in ((axes[0], "", f"square error ({units}²)"),
                             (axes[1], "_normalised", "normalised square error (ratio)")):
        for i, (key, lab) in enumerate(labels.items()):
            d = df[(df.metric == f"sq_error{suffix}") & (df.method == key)].sort_values("n_synergies")
            if suffix:  # a log axis: the numerical zeros off it, not a line diving out of the box
                d = d[d.value >= floor]
            ax.plot(d.n_synergies, d.value, "o-" if key != "extended" else "s-", ms=3,
                    color=["#1f77b4", "#d62728", "#2ca02c", "k"][i], label=lab)
        ax.set_xlabel("number of synergies")
        ax.set_ylabel(ylab)
        integer_ticks(ax)
    axes[0].set_ylim(bottom=0)
    axes[1].set_yscale("log")
    axes[1].set_ylim(bottom=floor)
    axes[1].legend(fontsize=7)
    fig.suptitle(f"{dataset}: manipulation synergies (seed 003, Figs. 3-4; training sets)", fontsize=9)
    save_figure(fig, path, dpi)


def shown_note(shown: list[str], names: list[str], what: str = "channels",
               why: str = "that move most or differ most from it") -> str:
    """The caption's note of which channels a figure draws, where it does not draw them all."""
    if len(shown) >= len(names):
        return ""
    return f"; drawn: the {len(shown)} of {len(names)} {what} {why}: " + ", ".join(shown)
