"""The demo config ships in the package; `synpipe demo` writes it beside the corpus; `synpipe run`
without --config finds it, or says what to pass."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from conftest import REPO
from typer.testing import CliRunner

from synpipe.cli import app
from synpipe.config import load_config
from synpipe.demo.config import CONFIG_NAME, DEMO_CORPUS, default_config, demo_config_for, demo_config_text
from synpipe.errors import ConfigError


def test_the_repositorys_demo_config_is_the_packaged_one() -> None:
    assert (REPO / "configs" / "demo.yaml").read_text() == demo_config_text()
    assert (REPO / "configs" / "demo.yaml").resolve() == (REPO / "synpipe" / "demo" / "demo.yaml").resolve()
    import tomllib

    data = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    assert "demo/demo.yaml" in data["synpipe"]


def _paths(node: object) -> list[str]:
    if isinstance(node, dict):
        return [p for v in node.values() for p in _paths(v)]
    if isinstance(node, list):
        return [p for v in node for p in _paths(v)]
    return [node] if isinstance(node, str) and node.startswith(DEMO_CORPUS) else []


@pytest.mark.parametrize("out", ["data/raw/demo", "elsewhere/my corpus, v2", "/abs/demo"])
def test_the_written_config_is_the_demo_config_with_its_paths_in_out(tmp_path: Path, out: str) -> None:
    packaged = yaml.safe_load(demo_config_text())
    written = yaml.safe_load(demo_config_for(tmp_path / out, tmp_path))  # relative to the workspace
    corpus = out
    originals = _paths(packaged)
    assert len(originals) >= 10  # raw folders, subjects, objects, a calibration
    moved = [p for p in _paths_anywhere(written) if p.startswith(corpus + "/")]
    assert sorted(moved) == sorted(corpus + p[len(DEMO_CORPUS):] for p in originals)

    def strip(node: object) -> object:  # everything but the paths is the same
        if isinstance(node, dict):
            return {k: strip(v) for k, v in node.items()}
        if isinstance(node, list):
            return [strip(v) for v in node]
        if isinstance(node, str) and (node.startswith(DEMO_CORPUS) or node.startswith(corpus + "/")):
            return "<path>"
        return node

    assert strip(written) == strip(packaged)


def _paths_anywhere(node: object) -> list[str]:
    if isinstance(node, dict):
        return [p for v in node.values() for p in _paths_anywhere(v)]
    if isinstance(node, list):
        return [p for v in node for p in _paths_anywhere(v)]
    return [node] if isinstance(node, str) and "/" in node else []


def test_synpipe_demo_writes_a_config_that_runs_from_the_workspace(tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(app, ["demo", "--size", "small", "--out", "corpora/demo"])
    assert r.exit_code == 0, r.output
    written = tmp_path / "corpora" / "demo" / CONFIG_NAME
    # the command it prints works from any folder (the config's paths are relative to this one)
    printed = f"synpipe run -C {tmp_path} --config {written}"
    assert printed in r.output and printed in written.read_text()
    cfg = load_config(written).resolve_paths(tmp_path)
    for name, d in cfg.datasets.items():
        if d.raw is not None:
            assert d.raw.is_dir() and d.raw.parent == tmp_path / "corpora" / "demo", name
    assert cfg.datasets["kinect_ub"].retarget is not None
    assert cfg.datasets["kinect_ub"].retarget.subjects == tmp_path / "corpora" / "demo" / "subjects.yaml"
    urdf_hands = ("kinect_svh", "grasps_svh", "vmp_svh", "kinect_shadow", "kinect_allegro")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    r = CliRunner().invoke(app, ["status", *printed.split()[2:],
                                 *[a for ds in urdf_hands for a in ("--without", ds)]])
    assert r.exit_code == 0, r.output
    assert "missing" in r.output and "error" not in r.output


def test_run_without_a_config_finds_the_demos_or_says_what_to_pass(tmp_path: Path,
                                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path / "..")  # not a clone: no configs/demo.yaml here
    with pytest.raises(ConfigError, match=r"a config \(configs/demo.yaml or data/raw/demo/synpipe.yaml\)"):
        default_config(tmp_path)
    r = CliRunner().invoke(app, ["status", "-C", str(tmp_path)])
    assert r.exit_code == 1
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "--config FILE" in lines[0] and "synpipe demo" in lines[0], r.stderr
    (tmp_path / DEMO_CORPUS).mkdir(parents=True)
    (tmp_path / DEMO_CORPUS / CONFIG_NAME).write_text(demo_config_text())
    assert default_config(tmp_path) == tmp_path / DEMO_CORPUS / CONFIG_NAME
    (tmp_path / "configs").mkdir()
    (tmp_path / "configs" / "demo.yaml").write_text(demo_config_text())
    assert default_config(tmp_path) == tmp_path / "configs" / "demo.yaml"  # a clone's first
