"""The optional dependencies: a config that needs a missing extra is refused before anything runs,
with one error line naming the extra; a PCA-only run imports none of them."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import REPO, two_dataset_config

from synpipe import extras
from synpipe.config import load_config
from synpipe.engine.spec import expand, load_specs

#: a CLI run in a subprocess in which the named modules cannot be imported (as if not installed)
BLOCKED = """
import sys


class NotInstalled:  # first on the meta path: these modules cannot be found, as if not installed
    # (not sys.modules[name] = None: scipy's array-API helpers take a name in sys.modules as loaded)
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {blocked!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None


sys.meta_path.insert(0, NotInstalled())
from synpipe.cli import main
sys.argv = ["synpipe", *{args!r}]
try:
    main()
finally:
    loaded = sorted(m for m in sys.modules if m.split(".")[0] in {watch!r} and sys.modules[m] is not None)
    print("LOADED", loaded, file=sys.stderr)
"""
WATCH = ("torch", "gpytorch", "mujoco", "yourdfpy", "xacro", "lxml", "trimesh")


def cli_without(blocked: tuple[str, ...], *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    code = BLOCKED.format(blocked=blocked, args=list(args), watch=WATCH)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=cwd,
                          env={**os.environ, "PYTHONPATH": str(REPO)})


def errors(out: subprocess.CompletedProcess[str]) -> list[str]:
    return [ln for ln in out.stderr.splitlines() if ln.startswith("error:")]


def config(tmp_path: Path, datasets: dict) -> Path:
    cfg = yaml.safe_load((REPO / "configs" / "demo.yaml").read_text())
    cfg["datasets"] = {k: v for k, v in cfg["datasets"].items() if k in datasets}
    for k, models in datasets.items():
        if models is not None:
            cfg["datasets"][k]["models"] = models
        if k == "grasps" and models is not None:
            cfg["datasets"][k].pop("grasp")
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


@pytest.mark.parametrize("blocked,datasets,expected", [
    (("torch", "gpytorch"), {"grasps": {"vae_pos": {"kind": "vae", "n_synergies": 2}}},
     "grasps/vae_pos: model kind vae needs the neural extra: pip install 'synpipe[neural]' "
     "(torch, gpytorch are not installed)"),
    (("gpytorch",), {"grasps": {"g": {"kind": "gplvm", "n_synergies": 2}}},
     "grasps/g: model kind gplvm needs the neural extra: pip install 'synpipe[neural]' "
     "(gpytorch is not installed)"),
    (("mujoco",), {"grasps": None},  # the demo's grasps: a grasp section
     "grasps: the grasp section (the MuJoCo simulation) needs the sim extra: pip install 'synpipe[sim]' "
     "(mujoco is not installed)"),
    (("yourdfpy", "xacro", "lxml"), {"kinect": {"pca_pos": {"kind": "pca"}}, "kinect_shadow": None},
     "kinect_shadow: retarget target shadow_hand (a robot hand read from URDF) needs the urdf extra: "
     "pip install 'synpipe[urdf]' (yourdfpy, xacro, lxml are not installed)"),
])
def test_a_missing_extra_is_one_error_line_before_anything_runs(tmp_path: Path, blocked: tuple[str, ...],
                                                                datasets: dict, expected: str) -> None:
    cfg = config(tmp_path, datasets)
    for args in (["run", "--config", str(cfg)], ["run", "--config", str(cfg), "--dry-run"]):
        out = cli_without(blocked, *args, cwd=tmp_path)
        assert out.returncode == 1, out.stderr
        assert errors(out) == [f"error: {expected}"], out.stderr
        assert "Traceback" not in out.stderr
        assert "running" not in out.stdout and not (tmp_path / "reports").exists()  # nothing ran


def test_a_pca_only_run_imports_no_extra(demo_ws: Path) -> None:
    """With torch, gpytorch, mujoco and the URDF libraries not importable, the two-dataset PCA
    pipeline runs to its report."""
    cfg = two_dataset_config(demo_ws)
    out = cli_without(WATCH, "run", "--config", str(cfg), cwd=demo_ws)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "LOADED []" in out.stderr
    assert (demo_ws / "reports" / "demo" / "index.html").is_file()


def test_a_neural_model_without_torch_is_refused_by_load_model(tmp_path: Path) -> None:
    pt = tmp_path / "grasps.vae_pos.pt"
    pt.write_bytes(b"not read")
    (tmp_path / "grasps.vae_pos.json").write_text(json.dumps({"format": "synpipe-neural-synergies/1",
                                                              "kind": "vae"}))
    code = (BLOCKED.split("from synpipe.cli")[0].replace("{blocked!r}", "('torch',)") + "import synpipe\n"
            "from synpipe.extras import MissingExtraError\n"
            f"for p in {[str(pt), str(pt.with_suffix('.json'))]!r}:\n"
            "    try:\n        synpipe.load_model(p)\n    except MissingExtraError as e:\n        print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    lines = out.stdout.splitlines()
    assert len(lines) == 2 and all("needs the neural extra: pip install 'synpipe[neural]'" in ln
                                   for ln in lines), out.stdout + out.stderr


def test_check_plan_asks_only_for_what_the_plan_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = load_config(REPO / "configs" / "demo.yaml")
    insts = expand(load_specs(), cfg)
    monkeypatch.setattr(extras.importlib.util, "find_spec", lambda name: None)
    # the PCA fits and the recorded datasets' ingest need nothing
    light = [i for i in insts if i.id in ("ingest:grasps", "fit:grasps/pca_pos", "fit:bimanual/pca_pos")]
    assert len(light) == 3
    extras.check_plan(cfg, light)
    for inst_id, extra in (("fit:bimanual/vae_pos", "neural"), ("grasp:grasps", "sim"),
                           ("grasp_learning:grasps", "sim"), ("retarget:kinect_svh", "urdf"),
                           ("report", "neural")):
        with pytest.raises(extras.MissingExtraError, match=rf"needs the {extra} extra"):
            extras.check_plan(cfg, [i for i in insts if i.id == inst_id])


def test_the_extras_are_the_packages_optional_dependencies() -> None:
    import tomllib

    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    opt = project["optional-dependencies"]
    base = " ".join(project["dependencies"])
    assert set(extras.EXTRAS) <= set(opt)
    for dist in ("torch", "gpytorch", "mujoco", "yourdfpy", "xacro"):
        assert dist not in base, dist
    assert opt["neural"] == ["torch==2.13.0", "gpytorch==1.15.2"]
    assert set(opt["all"][0].partition("[")[2].rstrip("]").split(",")) == set(extras.EXTRAS)
    assert project["license"] == "MIT"
