"""The judge on hand-made tables, paper_values.yaml and the seed configs, the page (issue 18)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd
import pytest
import yaml

from synpipe.config import load_config
from synpipe.core.metric_names import METRICS
from synpipe.reproduce.judge import ReproduceError, judge, paper_values_from_data
from synpipe.reproduce.page import render_page
from synpipe.reproduce.runner import CONFIGS, load_paper_values, load_sets_file

REPO = Path(__file__).resolve().parents[2]


def _metrics(rows: list[tuple[str, str, str, str, float]], **extra: Any) -> pd.DataFrame:
    """A metrics.parquet of headline rows (dataset, model, split, metric, value)."""
    df = pd.DataFrame(rows, columns=["dataset", "model", "split", "metric", "value"])
    for q in ("method", "condition", "task"):
        df[q] = ""
    df["n_kernels"] = pd.array([pd.NA] * len(df), dtype="Int64")
    df["n_synergies"] = 5
    df["headline"] = True
    return df.assign(**extra)


def _entry(**kw: Any) -> dict[str, Any]:
    base = {"id": "e1", "seed": "000", "what": "a number", "source": "seed 000, Sect. V-A",
            "config": "c", "unit": "rad²"}
    return {**base, **kw}


def _one(entry: dict[str, Any], tables: dict[str, pd.DataFrame] | None) -> pd.Series:
    rows = judge(paper_values_from_data({"values": [entry]}), {} if tables is None else {"c": tables})
    assert len(rows) == 1
    return rows.iloc[0]


MSE = {"dataset": "d", "model": "vae", "split": "test", "metric": "mse"}
PCA = {**MSE, "model": "pca"}


def test_relative_rule_reproduced_and_not() -> None:
    tables = {"metrics": _metrics([("d", "vae", "test", "mse", 0.0021)])}
    r = _one(_entry(paper=0.0022, ours=MSE, rule={"relative": 0.1}), tables)
    assert r.verdict == "reproduced" and r.ours == "0.0021" and "-5 %" in r.difference
    r = _one(_entry(paper=0.0022, ours=MSE, rule={"relative": 0.01}, if_not="synthetic data"), tables)
    assert (r.verdict, r.reason) == ("not reproduced", "synthetic data")


def test_direction_with_numbers_gives_same_direction() -> None:
    tables = {"metrics": _metrics([("d", "vae", "test", "mse", 0.001), ("d", "pca", "test", "mse", 0.002)])}
    entry = _entry(paper={"a": 0.0022, "b": 0.0067}, ours={"a": MSE, "b": PCA},
                   rule={"relative": 0.2, "direction": "a < b"})
    assert _one(entry, tables).verdict == "same direction"
    flipped = {"metrics": _metrics([("d", "vae", "test", "mse", 0.003), ("d", "pca", "test", "mse", 0.002)])}
    assert _one(entry, flipped).verdict == "not reproduced"
    close = {"metrics": _metrics([("d", "vae", "test", "mse", 0.0022), ("d", "pca", "test", "mse", 0.0066)])}
    assert _one(entry, close).verdict == "reproduced"


def test_claim_with_coefficients_and_lists() -> None:
    tables = {"metrics": _metrics([("d", "vae", "test", "mse", 0.001), ("d", "pca", "test", "mse", 0.002)])}
    entry = _entry(paper="at least 38 % lower", ours={"a": MSE, "b": PCA},
                   rule={"direction": ["a < 0.62*b", "a + 0.0005 < b"]})
    assert _one(entry, tables).verdict == "reproduced"
    entry["rule"] = {"direction": "a < 0.4*b"}
    assert _one(entry, tables).verdict == "not reproduced"


def test_missing_quantity_and_config_are_not_produced() -> None:
    tables = {"metrics": _metrics([("d", "pca", "test", "mse", 0.002)])}
    r = _one(_entry(paper=0.0022, ours=MSE, rule={"relative": 0.1}), tables)
    assert r.verdict == "not produced" and "model=vae" in r.reason
    r = _one(_entry(paper=0.0022, ours=MSE, rule={"relative": 0.1}), None)
    assert (r.verdict, r.reason) == ("not produced", "config c was not run")
    r = _one(_entry(paper="robot", not_produced="a physical robot"), tables)
    assert (r.verdict, r.reason) == ("not produced", "a physical robot")


def test_qualifiers_and_headline_select_one_row() -> None:
    df = pd.concat([_metrics([("d", "vae", "test", "motion_mse", 0.01)], method="euclidean", task="pour"),
                    _metrics([("d", "vae", "test", "motion_mse", 0.02)], method="riemannian", task="pour"),
                    _metrics([("d", "vae", "test", "mse", 0.5)], n_synergies=3, headline=False),
                    _metrics([("d", "vae", "test", "mse", 0.1)])])
    df.loc[df.metric == "motion_mse", ["n_synergies", "headline"]] = [pd.NA, False]  # earlier reports
    sel = {**MSE, "metric": "motion_mse", "method": "riemannian", "task": "pour"}
    assert _one(_entry(paper=0.02, ours=sel, rule={"relative": 0.01}), {"metrics": df}).ours == "0.02"
    assert _one(_entry(paper=0.1, ours=MSE, rule={"relative": 0.01}), {"metrics": df}).ours == "0.1"
    at3 = {**MSE, "n_synergies": 3}
    assert _one(_entry(paper=0.5, ours=at3, rule={"relative": 0.01}), {"metrics": df}).ours == "0.5"


def test_sweep_argmin_and_grasp_mean() -> None:
    sweep = pd.DataFrame({"dataset": "d", "model": "ae", "split": "val", "metric": "error_pct",
                          "dim": [1, 3, 5, 7], "value": [9.0, 4.0, 2.0, 2.5]})
    sel = {"table": "sweep", "dataset": "d", "model": "ae", "split": "val", "metric": "error_pct",
           "agg": "argmin", "by": "dim"}
    assert _one(_entry(paper=5, ours=sel, rule={"absolute": 0}), {"sweep": sweep}).verdict == "reproduced"
    grasp = pd.DataFrame({"dataset": "g", "source": ["vmp", "vmp", "recorded"], "epsilon": [0.1, 0.2, 0.9]})
    sel = {"table": "grasp", "dataset": "g", "source": "vmp", "column": "epsilon", "agg": "mean"}
    assert _one(_entry(paper=0.15, ours=sel, rule={"relative": 0.01}), {"grasp": grasp}).ours == "0.15"


@pytest.mark.parametrize(("change", "match"), [
    ({"ours": {**MSE, "metric": "msee"}}, r"entry e1: ours.value.metric: expected a metric .* got 'msee'"),
    ({"ours": {**MSE, "colour": "red"}}, r"entry e1: ours.value: expected columns of .* got colour"),
    ({"source": ""}, r"entry e1: expected a non-empty `source`"),
    ({"rule": {}}, r"entry e1: rule: expected relative, absolute or direction"),
    ({"rule": {"direction": "a ~ b"}}, r"entry e1: rule.direction: expected 'LHS < RHS'"),
    ({"ours": {"a": MSE, "b": PCA}, "paper": {"a": 2, "b": 1}, "rule": {"direction": "a < b"}},
     r"entry e1: rule.direction 'a < b' does not hold for the paper's own numbers"),
    ({"ours": {**MSE, "table": "nope"}}, r"entry e1: ours.value.table: expected one of"),
])
def test_bad_entry_is_one_clear_error(change: dict[str, Any], match: str) -> None:
    entry = {**_entry(paper=0.1, ours=MSE, rule={"relative": 0.1}), **change}
    with pytest.raises(ReproduceError, match=match) as err:
        paper_values_from_data({"values": [entry]})
    assert "\n" not in str(err.value)


def test_several_rows_for_one_selector_names_the_entry() -> None:
    df = pd.concat([_metrics([("d", "vae", "test", "mse", 0.1)])] * 2)
    with pytest.raises(ReproduceError, match=r"entry e1: .* expected one row, got 2"):
        judge(paper_values_from_data({"values": [_entry(paper=0.1, ours=MSE, rule={"relative": 0.1})]}),
              {"c": {"metrics": df}})


def test_paper_values_yaml_validates() -> None:
    entries = load_paper_values()
    assert {e.seed for e in entries} == {"000", "001", "002", "003", "004"}
    assert {e.config for e in entries} <= set(CONFIGS)
    for e in entries:
        assert e.source.startswith(f"seed {e.seed}"), e.id
        for sel in e.ours.values():
            if sel.table in ("metrics", "sweep"):
                assert sel.where["metric"] in METRICS, e.id


@pytest.mark.parametrize("name", CONFIGS)
def test_seed_configs_validate_with_and_without_the_small_sets(name: str) -> None:
    cfg = load_config(REPO / "configs" / f"{name}.yaml")
    assert cfg.name == name
    small = load_sets_file(REPO / "tests" / "expected" / "reproduce" / "small.yaml")
    load_config(REPO / "configs" / f"{name}.yaml", sets=small[name])


def test_seed000_has_the_papers_settings() -> None:
    cfg = yaml.safe_load((REPO / "configs" / "seed000.yaml").read_text())
    models = cfg["datasets"]["bimanual"]["models"]
    assert models["ae_pos"]["sweep"] == {"epochs": 300} and models["vae_posvel"]["epochs"] == 300
    assert (models["vae_pos"]["n_synergies"], models["vae_posvel"]["n_synergies"]) == (5, 10)
    assert cfg["derive"]["window"] == 21 and cfg["split"]["ratios"] == [2, 1, 1]


def test_page_renders_every_row() -> None:
    entries = paper_values_from_data({"values": [
        _entry(paper=0.0022, ours=MSE, rule={"relative": 0.1}),
        _entry(id="e2", seed="003", what="a <robot>", paper="robot", not_produced="physical")]})
    rows = judge(entries, {"c": {"metrics": _metrics([("d", "vae", "test", "mse", 0.0021)])}})
    html = render_page(rows, runs={"c": "ran in 3 s"})
    assert html.count("<tr id=") == 2 and "a &lt;robot&gt;" in html
    assert "Seed 000" in html and "Seed 003" in html and "ran in 3 s" in html
    assert "1 reproduced" in html and "1 not produced" in html


@pytest.mark.parametrize(("args", "match"), [
    (["--only", "seed9"], "error: --only: expected one of seed000, seed001, seed002, seed003, seed004, "
                          "got seed9"),
    (["--sets-file", "/nonexistent.yaml"], "error: /nonexistent.yaml: expected a YAML mapping"),
])
def test_cli_bad_input_is_one_error_line(args: list[str], match: str, tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from synpipe.cli import app

    r = CliRunner().invoke(app, ["reproduce", "-C", str(tmp_path), *args])
    assert r.exit_code == 1
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(match)
