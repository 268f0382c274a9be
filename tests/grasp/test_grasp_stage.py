"""The grasp stage through the CLI: an object the catalogue lacks is one error line naming the
recording; under --on-error skip the other grasps run and the report lists the one left out."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import yaml
from typer.testing import CliRunner

from synpipe.cli import app


def _config(ws: Path, on_error: str) -> Path:
    cfg = {"name": "g", "jobs": 1, "on_error": on_error, "datasets": {"grasps": {
        "raw": "data/raw/demo/grasps", "include": ["g01_power_sphere_*", "g01_large_diameter_can_*", "*.cal"],
        "grasp": {"objects": "objects.yaml", "shakes": 0},
        "models": {"pca_pos": {"kind": "pca", "features": "posture", "n_synergies": 2}}}}}
    path = ws / "g.yaml"
    path.write_text(yaml.safe_dump(cfg))
    objects = yaml.safe_load((ws / "data/raw/demo/objects.yaml").read_text())
    del objects["can"]  # the two can grasps name an object the catalogue lacks
    (ws / "objects.yaml").write_text(yaml.safe_dump(objects))
    return path


def test_unknown_object_fails_with_one_line_then_skip_lists_it(demo_ws: Path) -> None:
    runner = CliRunner()
    r = runner.invoke(app, ["run", "--config", str(_config(demo_ws, "fail")), "-C", str(demo_ws),
                            "--executor", "serial"])
    assert r.exit_code == 1
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "g01_large_diameter_can_0" in lines[0] and "got 'can'" in lines[0], r.stderr
    assert "Traceback" not in r.output
    r = runner.invoke(app, ["run", "--config", str(_config(demo_ws, "skip")), "-C", str(demo_ws),
                            "--executor", "serial"])
    assert r.exit_code == 0, r.output
    grasps = pd.read_parquet(demo_ws / "reports/g/grasp.parquet")
    assert set(grasps.grasp_type) == {"power_sphere"} and len(grasps) == 4
    summary = next(json.loads(p.read_text()) for p in (demo_ws / "data/processed").rglob("grasp.json"))
    assert sorted(f["item"].rsplit("/", 1)[-1] for f in summary["failed"]) == [
        "g01_large_diameter_can_01.glove.csv", "g01_large_diameter_can_02.glove.csv"]
    assert "Grasps not executed" in (demo_ws / "reports/g/index.html").read_text()
