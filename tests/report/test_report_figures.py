"""Readable figures: units on every axis, distinct legend entries, few panels, honest log axes."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

import synpipe.report.figures as figures  # noqa: E402
import synpipe.report.latent_figures as latent_figures  # noqa: E402
from synpipe.report.figures import (  # noqa: E402
    LOG_FLOOR,
    MAX_PANELS,
    error_figure,
    log_floor,
    styles,
    top_channels,
    trajectory_figure,
    variance_figure,
)
from synpipe.report.latent_figures import loss_curves_figure, sweep_figure  # noqa: E402
from synpipe.report.tables import sweep_display_table, sweep_table  # noqa: E402

COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd"]


@pytest.fixture
def captured(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[plt.Figure]]:
    """The figures the report functions save, kept open for inspection (and still written)."""
    figs: list[plt.Figure] = []

    def keep(fig: plt.Figure, path: Path, dpi: int) -> None:
        figs.append(fig)
        fig.savefig(path, dpi=dpi)

    for mod in (figures, latent_figures):
        monkeypatch.setattr(mod, "save_figure", keep)
    yield figs
    for f in figs:
        plt.close(f)


def _drawn_axes(fig: plt.Figure) -> list[Any]:
    return [ax for ax in fig.axes if ax.axison and (ax.lines or ax.patches or ax.collections)]


def _has_unit(label: str) -> bool:
    """A unit in brackets, or a count (``number of ...``, ``epoch``)."""
    return "(" in label or label.startswith("number of") or label == "epoch"


def assert_axes_labelled(fig: plt.Figure) -> None:
    """Every drawn axis has an x and a y label with its unit, its own or the figure's."""
    sup_x = fig._supxlabel.get_text() if fig._supxlabel is not None else ""
    sup_y = fig._supylabel.get_text() if fig._supylabel is not None else ""
    for ax in _drawn_axes(fig):
        x, y = ax.get_xlabel() or sup_x, ax.get_ylabel() or sup_y
        assert _has_unit(x), f"x axis of {ax.get_title()!r} has no unit: {x!r}"
        assert _has_unit(y), f"y axis of {ax.get_title()!r} has no unit: {y!r}"


def assert_legends_distinct(fig: plt.Figure) -> None:
    for ax in fig.axes:
        leg = ax.get_legend()
        if leg is None:
            continue
        lines = [h for h in leg.legend_handles if hasattr(h, "get_linestyle") and hasattr(h, "get_color")]
        looks = [(str(h.get_color()), str(h.get_linestyle())) for h in lines]
        assert len(looks) == len(set(looks)), f"repeated legend entries: {looks}"


def _metrics(n_models: int = 7, n_joints: int = 14) -> pd.DataFrame:
    rows = []
    for i in range(n_models):
        for k in range(1, n_joints + 1):
            mse = 0.2 * 0.5 ** k if k < n_joints else 1e-31  # every synergy kept: a numerical zero
            for split, metric, value in (("test", "mse", mse * (1 + i / 10)),
                                         ("test", "error_pct", 20 * 0.7 ** k),
                                         ("train", "explained_variance_ratio", 0.5 ** k),
                                         ("train", "cumulative_explained_variance", 1 - 0.5 ** k)):
                rows.append({"dataset": "d", "model": f"m{i}", "variant": "posture", "joint_units": "rad",
                             "split": split, "metric": metric, "value": value, "n_synergies": k,
                             "headline": k == 3})
    return pd.DataFrame(rows)


def test_styles_never_repeat_within_a_legend() -> None:
    for n in (1, 5, 6, 12, 40):
        pairs = styles(COLORS, n)
        assert len(pairs) == n == len(set(pairs))
    assert [c for c, _ in styles(COLORS, 5)] == COLORS  # the configured colours first
    assert len({c for c, _ in styles(["k"], 8)}) == 8  # a short palette is extended


def test_top_channels_keeps_the_ones_that_matter() -> None:
    rng = np.random.default_rng(0)
    X = rng.normal(0, 0.01, (100, 75))
    X[:, [3, 40, 70]] *= 100
    assert top_channels(X, 3) == [3, 40, 70]
    assert top_channels(X[:, :5], 12) == [0, 1, 2, 3, 4]
    # a channel that does not move but is reconstructed badly counts too
    other = X.copy()
    other[:, 10] += 5.0
    assert 10 in top_channels(X, 4, other=other)
    X[:, 5] = np.nan  # never measured: not chosen, no warning
    assert 5 not in top_channels(X, 74)


def test_log_floor() -> None:
    assert log_floor([1e-31, 0.1, 0.01]) == pytest.approx(0.1 * LOG_FLOOR)
    assert log_floor([0.0, np.nan]) == LOG_FLOOR


def test_error_figure_log_axis_is_not_stretched_by_numerical_zeros(tmp_path: Path,
                                                                   captured: list[plt.Figure]) -> None:
    error_figure(_metrics(), "d", tmp_path / "e.png", COLORS, 50)
    (fig,) = captured
    pct, mse = fig.axes[:2]
    assert mse.get_yscale() == "log" and pct.get_yscale() == "linear"
    lo, hi = mse.get_ylim()
    assert lo >= LOG_FLOOR * 0.2 * 1.6 * 0.99 and hi / lo < 1e8
    assert all(np.min(line.get_ydata()) > 1e-20 for line in mse.lines)
    for ax in (pct, mse):
        loc = ax.xaxis.get_major_locator()
        assert isinstance(loc, MaxNLocator) and loc._integer
    assert_axes_labelled(fig)
    assert_legends_distinct(fig)  # 7 models, 5 colours


def test_variance_figure_has_at_most_two_panels_a_row(tmp_path: Path, captured: list[plt.Figure]) -> None:
    variance_figure(_metrics(n_models=4), "d", tmp_path / "v.png", COLORS, 50)
    (fig,) = captured
    assert fig.get_size_inches()[0] <= 10.01
    assert_axes_labelled(fig)


def test_trajectory_figure_draws_at_most_twelve_panels(tmp_path: Path, captured: list[plt.Figure]) -> None:
    rng = np.random.default_rng(1)
    t = np.linspace(0, 2, 50)
    q = rng.normal(0, 0.01, (50, 75))
    q[:, 7] += np.sin(t)
    ex = {"time": t, "recorded": q, "reconstructed": q * 0.9, "units": np.array("m"),
          "joint_names": np.array([f"j{i}.{a}" for i in range(25) for a in "xyz"])}
    shown = trajectory_figure(ex, tmp_path / "t.png", "a long title " * 20, COLORS, 50)
    (fig,) = captured
    assert len(shown) == MAX_PANELS and "j2.y" in shown  # channel 7: the one that moves
    assert len(_drawn_axes(fig)) == MAX_PANELS
    assert fig._supylabel.get_text() == "position (m)"
    assert_axes_labelled(fig)
    fig.canvas.draw()
    title = fig._suptitle.get_window_extent()
    assert title.x0 >= 0 and title.x1 <= fig.bbox.width  # wrapped to the figure's width


def test_sweep_figure_plots_percent_of_the_max_angle_on_a_linear_axis(tmp_path: Path,
                                                                      captured: list[plt.Figure]) -> None:
    dims = list(range(1, 15))
    sweeps = [{"dataset": "d", "model": f"m{i}", "kind": "pca", "features": "posture", "dims": dims,
               "mse": [0.1 * 0.5 ** d for d in dims[:-1]] + [1e-31],
               "error_pct": [15 * 0.8 ** d for d in dims],
               "units": "rad^2", "data_units": "rad"} for i in range(6)]
    sweep_figure(sweeps, tmp_path / "s.png", COLORS, 50)
    (fig,) = captured
    (ax,) = fig.axes
    assert ax.get_yscale() == "linear" and "% of max |q|" in ax.get_ylabel()
    assert np.allclose(ax.lines[0].get_ydata(), sweeps[0]["error_pct"])
    assert ax.get_ylim()[0] == 0
    loc = ax.xaxis.get_major_locator()
    assert isinstance(loc, MaxNLocator) and loc._integer
    assert_axes_labelled(fig)
    assert_legends_distinct(fig)


def test_loss_curves_span_the_epochs_after_the_first(tmp_path: Path, captured: list[plt.Figure]) -> None:
    epochs = 100
    h = {"total": [1000.0] + [float(-20 + 0.01 * e) for e in range(epochs - 1)], "kld": [1.0] * epochs}
    loss_curves_figure({f"m{i}": h for i in range(6)}, tmp_path / "l.png", COLORS, 50)
    (fig,) = captured
    total = next(ax for ax in fig.axes if ax.get_title() == "total")
    assert total.get_ylim()[1] < 0  # the 1000 of the first epoch does not flatten the curve
    assert_axes_labelled(fig)
    assert_legends_distinct(fig)


def test_sweep_table_is_long_and_keeps_the_mse() -> None:
    sweeps = [{"dataset": "d", "model": model, "kind": model, "features": "posture", "dims": [1, 2],
               "mse": mse, "error_pct": pct, "units": "rad^2", "data_units": "rad", "split": "val"}
              for model, mse, pct in (("pca", [0.2, 0.1], [9.0, 4.0]), ("ae", [0.3, 0.2], [10.0, 8.0]))]
    long = sweep_table(sweeps)
    assert list(long.columns) == ["dataset", "model", "kind", "features", "split", "dim", "metric", "value",
                                  "units"]
    assert len(long) == 8 and set(long.metric) == {"mse", "error_pct"}
    assert set(zip(long.metric, long.units, strict=True)) == {("mse", "rad²"), ("error_pct", "%")}
    pca = long[(long.model == "pca") & (long.metric == "error_pct")]
    assert pca.dim.tolist() == [1, 2] and pca.value.tolist() == [9.0, 4.0]
    wide = sweep_display_table(long)
    assert list(wide.columns) == ["dataset", "dim", "ae: error %", "ae: MSE (rad²)", "pca: error %",
                                  "pca: MSE (rad²)"]
    assert wide["pca: MSE (rad²)"].tolist() == [0.2, 0.1]
    assert sweep_table([]).empty


def test_residual_figure_says_when_the_other_mapping_covers_fewer_recordings(tmp_path: Path) -> None:
    from synpipe.report.figures import retarget_residual_figure

    hist = {"edges": [0.0, 0.1, 1.0, 10.0], "counts": [5, 3, 1]}
    summary = {"dataset": "d", "robot": "r", "n_frames": 9, "n_recordings": 3, "tolerance": "0.1 mm",
               "mapping": "palm", "residual_hist_mm": hist, "residual_mm": {"p50": 0.05},
               "alternative": {"mapping": "displacement", "n_recordings": 2, "residual_hist_mm": hist,
                               "residual_mm": {"p50": 0.2}, "errors": ["x.csv: frame 0: no open hand"]}}
    cap = retarget_residual_figure(summary, tmp_path / "f.png", ["C0", "C1"], 60)
    assert "palm median 0.05 mm" in cap and "displacement on 2 of 3 recordings: x.csv" in cap
    assert (tmp_path / "f.png").stat().st_size > 0
    summary["alternative"]["n_recordings"] = 3
    assert "of 3 recordings" not in retarget_residual_figure(summary, tmp_path / "g.png", ["C0"], 60)
