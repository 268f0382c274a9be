"""Cache behaviour seen from the CLI: publishing the report, extra inputs, the lock file."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml
from conftest import two_dataset_config
from typer.testing import CliRunner

from synpipe.cli import app

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def ws(demo_ws: Path) -> Path:
    return demo_ws


def run(ws: Path, *extra: str, config: Path | None = None):
    r = CliRunner().invoke(app, ["run", "--config", str(config or two_dataset_config(ws)),
                                 "-C", str(ws), *extra])
    assert r.exit_code == 0, r.output
    return r


def ran(result) -> list[str]:
    return [ln.split()[1] for ln in result.output.splitlines()
            if ln.startswith("[") and " started at " in ln]


def test_force_report_publishes_cosmetic_change(ws: Path, tmp_path: Path) -> None:
    run(ws)
    cfg = yaml.safe_load(two_dataset_config(ws).read_text())
    cfg["report"]["title"] = "A new title"
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(cfg))
    assert ran(run(ws, config=p)) == []  # cosmetic: nothing re-runs
    assert ran(run(ws, "--force", "report", config=p)) == ["report"]
    assert "A new title" in (ws / "reports/demo/index.html").read_text()


def test_a_new_colour_redraws_the_figures_and_nothing_else(ws: Path, tmp_path: Path) -> None:
    run(ws)
    cfg = yaml.safe_load(two_dataset_config(ws).read_text())
    cfg["report"]["colors"] = ["#000000", "#888888"]
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(cfg))
    before = {f.name: f.read_bytes() for f in (ws / "reports/demo/figures").glob("*_error.png")}
    assert sorted(ran(run(ws, config=p))) == sorted([*(f"figures:{d}" for d in cfg["datasets"]), "report"])
    after = {f.name: f.read_bytes() for f in (ws / "reports/demo/figures").glob("*_error.png")}
    assert before.keys() == after.keys() and len(before) == len(cfg["datasets"])
    assert all(before[k] != after[k] for k in before)  # drawn in the new colours


def test_damaged_published_report_is_repaired(ws: Path) -> None:
    run(ws)
    # no empty tables: the config simulates no grasps, so neither grasp table is written or listed
    import pandas as pd

    rep = ws / "reports/demo"
    tables = sorted(p.name for p in rep.glob("*.parquet"))
    assert "metrics.parquet" in tables and "grasp.parquet" not in tables
    assert "grasp_learning.parquet" not in tables
    assert all(len(pd.read_parquet(rep / t)) for t in tables)
    html = (rep / "index.html").read_text()
    assert 'href="grasp.parquet"' not in html and all(f'href="{t}"' in html for t in tables)
    fig = next((ws / "reports/demo/figures").glob("*.png"))
    good = fig.read_bytes()
    fig.unlink()
    (ws / "reports/demo/metrics.parquet").write_bytes(b"junk")
    assert ran(run(ws)) == []  # the cache is fine; only the copy is rewritten
    assert fig.read_bytes() == good
    assert (ws / "reports/demo/metrics.parquet").read_bytes()[:4] == b"PAR1"


def test_calibration_outside_raw_folder_is_an_input(ws: Path) -> None:
    grasps = ws / "data/raw/demo/grasps"
    cal_dir = ws / "calibrations"
    cal_dir.mkdir()
    for cal in grasps.glob("*.cal"):
        shutil.move(cal, cal_dir / cal.name)
    for f in grasps.glob("*.glove.csv"):
        f.write_text(f.read_text().replace("# calibration: ", "# calibration: ../../../../calibrations/"))
    run(ws)
    assert ran(run(ws)) == []
    cal = sorted(cal_dir.glob("*.cal"))[0]
    lines = cal.read_text().splitlines()
    lines[4] = lines[4].replace("0.000000:", "0.010000:", 1)
    cal.write_text("\n".join(lines) + "\n")
    out = run(ws)
    assert "ingest:grasps" in ran(out) and f"input {cal.name} changed" in out.output
    assert "ingest:bimanual" not in ran(out)


def test_bad_lock_file_is_ignored_with_a_warning(ws: Path) -> None:
    run(ws)
    lock = ws / "data/processed/locks/demo.lock.yaml"
    lock.write_text("stages: [1, 2]\n")
    out = run(ws)
    assert "is not a synpipe lock file" in out.output
    assert ran(out) == []  # the cache is content-addressed: nothing is lost


def test_status_with_workspace_option_finds_its_config(ws: Path, monkeypatch) -> None:
    (ws / "configs").mkdir()
    shutil.copy(REPO / "configs/demo.yaml", ws / "configs/demo.yaml")
    monkeypatch.chdir(ws.parent)
    r = CliRunner().invoke(app, ["status", "-C", str(ws)])
    assert r.exit_code == 0, r.output
    assert "missing" in r.output
