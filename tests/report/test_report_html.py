"""The report page: what did not hold first, a section per dataset, every unused input, a glossary."""

from __future__ import annotations

import math
import re
from pathlib import Path

import markupsafe
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from synpipe.core.quality import CHECKS, QUALITY_COLUMNS  # noqa: E402
from synpipe.report.html import anchor, format_value, png_size, render_index, table  # noqa: E402


def _png(path: Path, w_in: float = 2.0, h_in: float = 1.0, dpi: int = 50) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(w_in, h_in))
    ax.plot([0, 1], [0, 1])
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def _quality() -> pd.DataFrame:
    rows = [
        ("arm", "", "retarget", "retarget_converged", 1.4, 50.0, "fail",
         "converged: 1.4 % of frames <b>x</b>"),
        ("arm", "pca", "evaluate", "variance_gap", 12.0, 10.0, "warn", "explained variance train - test: 12"),
        ("arm", "pca", "evaluate", "non_finite", 0.0, 0.0, "ok", "non-finite metrics: 0 values"),
        ("hand", "pca", "split", "test_recordings", 4.0, 5.0, "warn", "test recordings: 4 recordings"),
        ("hand", "", "derive", "joint_step", 0.2, 1.0, "ok", "largest step: 0.2 rad per frame"),
        ("calm", "pca", "evaluate", "non_finite", 0.0, 0.0, "ok", "non-finite metrics: 0 values"),
        ("gone", "", "pipeline", "dataset_dropped", 1.0, math.nan, "fail",
         "split:gone could not run and is not in this report: expected at least 2 recordings"),
    ]
    return pd.DataFrame(rows, columns=QUALITY_COLUMNS)


def _headline() -> pd.DataFrame:
    return pd.DataFrame({
        "dataset": ["arm", "calm", "hand"], "model": ["pca", "pca", "pca"], "status": ["fail", "ok", "warn"],
        "variant": ["posture"] * 3, "n_synergies": [3, 2, 4], "test_mse": [0.1, float("nan"), 0.003],
        "n_synergies_90pct": pd.array([3, pd.NA, 2], dtype="Int64")})


@pytest.fixture
def page(tmp_path: Path) -> str:
    for name in ("arm_error", "hand_error"):
        _png(tmp_path / "figures" / f"{name}.png")
    quarantine = [
        {"dataset": ds, "stage": stage, "item": item, "message": why, **({"kind": kind} if kind else {})}
        for ds, stage, item, why, kind in (
            ("arm", "derive", "s03_pour", "expected at least 21 frames, got 10", ""),
            ("arm", "ingest", "junk.xml", "binary data", "unrecognised"),
            ("hand", "ingest", "dead.csv", "points to nothing", "broken_link"),
            ("hand", "ingest", "take.xml", "a folder named like a recording", "stray_folder"))]
    ignored = [{"dataset": "hand", "stage": "ingest", "item": "notes.bin", "message": ".synpipeignore: *.bin",
                "kind": "ignored"}]
    retarget = pd.DataFrame({"dataset": ["arm"], "robot": ["kuka"], "converged_pct": [1.4]})
    return render_index(
        title="A <report>", name="t", headline=_headline(),
        figures={"arm": [("arm error <i>", "figures/arm_error.png")],
                 "hand": [("hand error", "figures/hand_error.png")]},
        models=["models/arm.pca.json", "models/hand.pca.json"], quarantine=quarantine, ignored=ignored,
        retarget=retarget, quality=_quality(),
        tables=[("Extra table", "What the extra columns mean.",
                 pd.DataFrame({"dataset": ["hand"], "x": [1.5]}), "metrics.parquet")],
        thresholds={"retarget_converged": {"warn": 90.0, "fail": 50.0}},
        dropped=[{"instance": "split:gone", "dataset": "gone", "message": "expected at least 2 recordings"}],
        excluded={"hand": {"00_calib": "its task says calibration"}}, downloads=["metrics.parquet"],
        root=tmp_path)


def _section(html: str, ident: str) -> str:
    start = html.index(f'<section id="{ident}"')
    depth, i = 0, start
    for m in re.finditer(r"<section\b|</section>", html[start:]):
        depth += 1 if m.group(0) != "</section>" else -1
        if depth == 0:
            i = start + m.end()
            break
    return html[start:i]


def test_page_opens_with_what_did_not_hold_fail_first(page: str) -> None:
    summary = _section(page, "summary")
    assert page.index('id="summary"') < page.index('id="headline"') < page.index('id="datasets"')
    # grouped by dataset, datasets with a fail first, each linking to its section
    order = [m.group(1) for m in re.finditer(r'<a href="#ds-([^"]+)"><b>', summary)]
    assert order == ["arm", "gone", "hand"]
    arm = summary[summary.index("#ds-arm"):summary.index("#ds-gone")]
    assert arm.index("✗ fail") < arm.index("⚠ warn")
    assert "non-finite" not in summary and "largest step" not in summary  # ok checks are not listed
    assert "test recordings: 4 recordings" in summary


def test_headline_rows_are_marked_without_colour_too(page: str) -> None:
    head = _section(page, "headline")
    rows = re.findall(r"<tr(?: class=\"([^\"]*)\")?><td class=\"l\"><a href=\"#ds-(\w+)\">", head)
    assert rows == [("row-fail", "arm"), ("", "calm"), ("row-warn", "hand")]
    assert "✗ fail" in head and "⚠ warn" in head and "✓ ok" in head
    assert "<NA>" not in page and ">nan<" not in page and "<td>–</td>" in head  # undefined: a dash


def test_every_dataset_has_a_section_with_its_rows_checks_and_figures(page: str) -> None:
    toc = _section(page, "datasets")
    for ds in ("arm", "calm", "gone", "hand"):
        assert f'<a href="#ds-{ds}">' in page and f'<section id="ds-{ds}"' in toc
    arm = _section(page, "ds-arm")
    assert "Headline numbers" in arm and "Retargeting" in arm and "kuka" in arm
    assert "Quality checks" in arm and "non_finite" in arm and "✓ ok" in arm  # ok checks listed too
    assert "arm_error.png" in arm and "hand_error.png" not in arm
    assert 'href="models/arm.pca.json"' in arm and "hand.pca.json" not in arm
    hand = _section(page, "ds-hand")
    assert "Extra table" in hand and "Retargeting" not in hand
    # the contents list every section
    contents = page[page.index('<nav class="toc"'):page.index("</nav>")]
    for ident in ("summary", "headline", "ds-arm", "ds-hand", "not-used", "glossary", "downloads"):
        assert f'href="#{ident}"' in contents


def test_figures_are_lazy_with_their_size_and_numbered(page: str, tmp_path: Path) -> None:
    imgs = re.findall(r"<img ([^>]*)>", page)
    assert len(imgs) == 2
    w, h = png_size(tmp_path / "figures" / "arm_error.png")
    assert (w, h) == (100, 50)
    assert all('loading="lazy"' in i for i in imgs)
    assert f'width="{w}" height="{h}"' in imgs[0]
    assert "<b>Figure 1.</b> arm error &lt;i&gt;" in page and "<b>Figure 2.</b>" in page


def test_values_are_escaped(page: str) -> None:
    assert "<title>A &lt;report&gt;</title>" in page
    assert "<b>x</b>" not in page and "&lt;b&gt;x&lt;/b&gt;" in page


def test_every_input_not_used_is_listed_with_its_reason(page: str) -> None:
    unused = _section(page, "not-used")
    for item, why in (("s03_pour", "expected at least 21 frames, got 10"), ("junk.xml", "binary data"),
                      ("dead.csv", "points to nothing"), ("take.xml", "a folder named like a recording"),
                      ("00_calib", "its task says calibration"), ("notes.bin", ".synpipeignore: *.bin"),
                      ("split:gone", "expected at least 2 recordings")):
        assert item in unused and why in unused, item
    for kind in ("recording a stage could not process", "file no reader recognises", "broken link",
                 "stray folder", "recording left out of the fit"):
        assert kind in unused
    # left out on purpose is a table of its own, after the others
    assert unused.index("Left out on purpose") < unused.index("notes.bin")


def test_glossary_names_every_check_with_its_thresholds(page: str) -> None:
    glossary = _section(page, "glossary")
    for name, spec in CHECKS.items():
        what = str(markupsafe.escape(spec.what.split(" (")[0]))
        assert f"<code>{name}</code>" in glossary and what in glossary
    row = glossary[glossary.index("<code>retarget_converged</code>"):].split("</tr>")[0]
    assert "<td>90</td><td>50</td>" in row and "below the threshold" in row
    assert "✓ ok" in glossary and "⚠ warn" in glossary and "✗ fail" in glossary


def test_tables_scroll_inside_their_box(page: str) -> None:
    assert page.count("<table>") == page.count('<div class="tbl"><table>')
    assert ".tbl{overflow-x:auto" in page


def test_a_report_with_nothing_wrong_says_so(tmp_path: Path) -> None:
    q = _quality()
    q = q[q.status == "ok"]
    html = render_index(title="t", name="t", headline=_headline().assign(status="ok"), figures={}, models=[],
                        quarantine=[], quality=q)
    assert "Nothing: all 3 checks are ok." in html
    assert "None: every file in the raw folders was read" in html and "None: every stage ran." in html


def test_table_formats_and_aligns() -> None:
    t = table(pd.DataFrame({"name": ["a"], "x": [0.0123456], "y": [12.345], "n": [3], "z": [np.nan]}))
    assert [c.text for c in t.rows[0].cells] == ["a", "0.01235", "12.35", "3", "–"]
    assert [c.cls for c in t.head] == ["l", "", "", "", ""]
    assert format_value(float("inf")) == "∞" and format_value(pd.NA) == "–"


def test_anchor_is_a_valid_id() -> None:
    assert anchor("kinect_svh") == "ds-kinect_svh"
    assert anchor("my data/2") == "ds-my-data-2"


def test_smoothness_table_names_the_neighbourhood_of_each_model() -> None:
    """S and V carry the neighbourhood they were measured with (metrics' method qualifier): a row per
    model says it; a model without S (latent dimension above the grid limit) has none."""
    from synpipe.models._metrics import metrics_frame
    from synpipe.report.tables import smoothness_table

    full, axis = {"method": "full"}, {"method": "axis"}
    parts = [
        metrics_frame([("train", "latent_smoothness_S", 0.5, 3, full),
                       ("train", "latent_smoothness_V", 0.0, 3, full),
                       ("train", "posture_variation", 0.1, 3)],
                      dataset="g", model="pca3", variant="posture", units="rad", k_head=3),
        metrics_frame([("train", "latent_smoothness_S", 0.3, 2, axis),
                       ("train", "latent_smoothness_V", 0.01, 2, axis),
                       ("train", "posture_variation", 0.2, 2)],
                      dataset="g", model="vae2", variant="posture", units="rad", k_head=2),
        metrics_frame([("train", "posture_variation", 0.3, 12)],
                      dataset="g", model="pca12", variant="posture", units="rad", k_head=12)]
    table = smoothness_table(pd.concat(parts, ignore_index=True)).set_index("model")
    assert table.loc["pca3", "neighbourhood"] == "full" and table.loc["vae2", "neighbourhood"] == "axis"
    assert pd.isna(table.loc["pca12", "neighbourhood"]) and pd.isna(table.loc["pca12", "latent_smoothness_S"])
    assert table.loc["vae2", "latent_smoothness_S"] == 0.3
    assert list(table.columns[:3]) == ["dataset", "latent_dim", "neighbourhood"]


def test_geodesic_table_has_a_row_per_segment_of_the_latent_motions() -> None:
    from synpipe.report.tables import GEODESIC_COLUMNS, geodesic_table

    seg = {"recording": "r1", "task": "pour", "segment": 0, "energy_line": 2.0, "energy_geodesic": 1.5,
           "converged": False, "method": "minimise", "iterations": 200, "support_line": 1.2,
           "support_geodesic": 4.0, "log_volume_data": -1.0, "log_volume_line_mean": -1.5,
           "log_volume_geodesic_mean": -6.0}
    summaries = [{"dataset": "b", "model": "vae", "kind": "latent_paths",
                  "geodesics": [seg, {**seg, "segment": 1, "energy_line": 0.0}]},
                 {"dataset": "b", "model": "pca", "kind": "pca"}]
    t = geodesic_table(summaries)
    assert list(t.columns) == GEODESIC_COLUMNS and len(t) == 2
    assert t.energy_ratio.iloc[0] == 0.75 and np.isnan(t.energy_ratio.iloc[1])
    assert (t.support_geodesic > t.support_line).all() and not t.converged.any()


def test_table_ii_rows_are_headline_rows_of_metrics() -> None:
    """A motion's error has no count of synergies: a headline row, as the glossary defines it."""
    from synpipe.report.tables import motion_metric_rows

    table = pd.DataFrame([{"dataset": "b", "model": "vae", "features": "posture", "task": "pour",
                           "method": "riemannian", "mse_ground_truth": 0.03, "mse_reconstruction": 0.02}])
    rows = motion_metric_rows(table, {("b", "vae"): "rad"})
    assert len(rows) == 2 and rows.headline.all() and rows.n_synergies.isna().all()
    assert set(rows.condition) == {"ground_truth", "reconstruction"} and set(rows.units) == {"rad²"}
