"""The Python API: synpipe.read / read_all / load_model / run -> Result (docs/python-api.md)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from conftest import REPO

import synpipe
from synpipe.errors import ConfigError, FormatError, SynpipeError

DOC = REPO / "docs" / "python-api.md"


# ----------------------------------------------------------------------------- import cost


def test_import_synpipe_is_cheap_and_the_api_loads_on_first_use() -> None:
    code = ("import sys, synpipe; heavy = [m for m in ('numpy', 'pandas', 'synpipe.api', 'synpipe.engine') "
            "if m in sys.modules]; assert not heavy, heavy; synpipe.run; "
            "assert 'synpipe.api' in sys.modules; "
            "print(sorted(n for n in synpipe.__all__ if not n.startswith('_')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert out.returncode == 0, out.stderr
    assert "load_model" in out.stdout and "read" in out.stdout and "run" in out.stdout
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        synpipe.nope  # noqa: B018


def test_no_stage_covers_the_api() -> None:
    """The package's __init__ is code of every stage (its imports run first): it must not import
    the API, or every cache key would cover the readers, the models and the runner."""
    from synpipe.engine import codehash

    codehash.clear_caches()
    code = codehash.code_hash("synpipe.stages.fit", "synpipe.models.pca")[1]
    assert "synpipe" in code and "synpipe.api" not in code and "synpipe.extras" not in code


# ----------------------------------------------------------------------------- read


def test_read_gives_the_recording_and_read_all_every_one(small_demo_corpus: Path) -> None:
    path = sorted((small_demo_corpus / "bimanual").glob("*.xml"))[0]
    rec = synpipe.read(path)
    assert rec.values.shape == (rec.n_frames, len(rec.joint_names)) and rec.n_frames > 10
    assert [r.id for r in synpipe.read_all(path)] == [rec.id]
    bag = sorted((small_demo_corpus / "glove_bag").glob("*.bag"))[0]
    rec = synpipe.read(bag, topic="/cyberglove/raw/joint_states")
    assert rec.n_frames > 0


def test_read_errors_are_synpipe_errors(tmp_path: Path) -> None:
    bad = tmp_path / "notes.xyz"
    bad.write_text("hello\n")
    with pytest.raises(FormatError, match="notes.xyz"):
        synpipe.read(bad)
    with pytest.raises(FormatError, match="nothing there"):
        synpipe.read(tmp_path / "missing.csv")


# ----------------------------------------------------------------------------- run


@pytest.fixture(scope="module")
def pca_run(tmp_path_factory: pytest.TempPathFactory, small_demo_corpus: Path) -> tuple[synpipe.Result, Path]:
    """A PCA-only run of the default pipeline (--raw) on the demo's glove grasps."""
    ws = tmp_path_factory.mktemp("api_ws")
    shutil.copytree(small_demo_corpus / "grasps", ws / "gloves")
    return synpipe.run(raw=ws / "gloves", name="gloves", workspace=ws), ws


def test_run_raw_returns_the_metrics_quality_and_every_file_written(
        pca_run: tuple[synpipe.Result, Path], capsys: pytest.CaptureFixture[str]) -> None:
    res, ws = pca_run
    assert res.name == "gloves" and res.report_dir == ws / "reports" / "gloves"
    on_disk = pd.read_parquet(res.report_dir / "metrics.parquet")
    pd.testing.assert_frame_equal(res.metrics, on_disk)
    assert {"dataset", "model", "split", "metric", "value"} <= set(res.metrics.columns)
    assert set(res.metrics["model"]) == {m for d in res.config.datasets.values() for m in d.models}
    assert set(res.quality["status"]) <= {"ok", "warn", "fail"} and len(res.quality) > 0
    assert res.paths == sorted(p for p in res.report_dir.rglob("*") if p.is_file())
    assert res.report_dir / "index.html" in res.paths
    assert res.lock_file.is_file()
    assert {o.state for o in res.outcomes} == {"ran"} and any(o.id == "report" for o in res.outcomes)
    assert all(d.models[m].kind == "pca" for d in res.config.datasets.values() for m in d.models)
    assert list(res.config.datasets) == ["gloves"]  # one dataset: the folder of recordings
    # a second run is served from the cache, silently
    again = synpipe.run(raw=ws / "gloves", name="gloves", workspace=ws)
    assert {o.state for o in again.outcomes} == {"skipped"}
    pd.testing.assert_frame_equal(again.metrics, res.metrics)
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""


def test_run_verbose_prints_the_progress(pca_run: tuple[synpipe.Result, Path],
                                         capsys: pytest.CaptureFixture[str]) -> None:
    _, ws = pca_run
    synpipe.run(raw=ws / "gloves", name="gloves", workspace=ws, verbose=True)
    assert "skipped" in capsys.readouterr().out


def test_the_exported_pca_models_load_as_fitted_transformers(pca_run: tuple[synpipe.Result, Path]) -> None:
    res, _ = pca_run
    paths = res.model_paths()
    assert paths
    recs = synpipe.read_all(sorted((res.config.datasets["gloves"].raw).glob("*.glove.csv"))[0])
    assert recs
    for path in paths:
        model = synpipe.load_model(path)
        doc = yaml.safe_load(path.read_text())
        k = int(doc["n_synergies"])
        X = np.random.default_rng(0).normal(size=(4, len(doc["mean"])))
        A = model.transform(X)
        assert A.shape == (4, k)
        assert model.inverse_transform(A).shape == X.shape
        np.testing.assert_allclose(model.components_, np.asarray(doc["components"])[:k])


def test_run_errors_are_synpipe_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="name="):
        synpipe.run(raw=tmp_path)
    with pytest.raises(ConfigError, match="both"):
        synpipe.run(tmp_path / "x.yaml", raw=tmp_path, name="x")
    with pytest.raises(ConfigError, match="synpipe demo"):  # no config in an empty workspace
        synpipe.run(workspace=tmp_path)
    with pytest.raises(SynpipeError, match="datasets"):
        synpipe.run({"name": "x", "datasets": {}}, workspace=tmp_path)


# ----------------------------------------------------------------------------- load_model


def test_load_model_refuses_what_is_not_a_model(tmp_path: Path) -> None:
    p = tmp_path / "m.json"
    p.write_text('{"format": "something/1"}')
    with pytest.raises(FormatError, match="something/1"):
        synpipe.load_model(p)
    p.write_text('{"format": "synpipe-synergies/1", "n_synergies": 2}')
    with pytest.raises(FormatError, match="m.json"):
        synpipe.load_model(p)
    p.write_text("[1, 2]")
    with pytest.raises(FormatError, match="JSON object"):
        synpipe.load_model(p)
    with pytest.raises(FormatError, match="nothing there"):
        synpipe.load_model(tmp_path / "none.json")


#: one model of every kind, sized to train in seconds, on recorded datasets (retargeting a dataset
#: for the manipulation synergies costs a minute: kinect_ub's are loaded from the demo's report in
#: tests/test_pipeline_e2e.py, with every other export)
EVERY_KIND = {
    "grasps": {"pca_pos": {"kind": "pca", "features": "posture", "n_synergies": 3},
               "vmp": {"kind": "vmp", "n_synergies": 3, "n_kernels": 8},
               "vae_pos": {"kind": "vae", "features": "posture", "n_synergies": 2, "epochs": 4},
               "cvae_pos": {"kind": "cvae", "features": "posture", "n_synergies": 2, "epochs": 4},
               "gplvm_pos": {"kind": "gplvm", "features": "posture", "n_synergies": 2, "epochs": 4}},
    "mvnx": {"mfpca": {"kind": "mfpca", "n_synergies": "auto", "variance_threshold": 0.9}},
}


@pytest.fixture(scope="module")
def every_kind(tmp_path_factory: pytest.TempPathFactory, small_demo_corpus: Path) -> synpipe.Result:
    ws = tmp_path_factory.mktemp("kinds_ws")
    shutil.copytree(small_demo_corpus, ws / "data" / "raw" / "demo")
    cfg = yaml.safe_load((REPO / "configs" / "demo.yaml").read_text())
    cfg["datasets"] = {k: cfg["datasets"][k] for k in EVERY_KIND}
    cfg["datasets"]["grasps"].pop("grasp")
    cfg["datasets"]["mvnx"]["align"] = {"by": "task", "reference": "medoid", "band": 0.1, "length": 50}
    for ds, models in EVERY_KIND.items():
        cfg["datasets"][ds]["models"] = models
    cfg["name"] = "kinds"
    cfg["report"]["dpi"] = 40  # cosmetic: smaller figures draw faster
    return synpipe.run(cfg, workspace=ws)


@pytest.mark.parametrize("ds,model,cls", [
    ("grasps", "pca_pos", "PosturalSynergies"), ("grasps", "vmp", "SynergyPrimitives"),
    ("grasps", "vae_pos", "SynergyVAE"), ("grasps", "cvae_pos", "SynergyCVAE"),
    ("grasps", "gplvm_pos", "SynergyGPLVM"), ("mvnx", "mfpca", "MFPCA")])
def test_every_exported_kind_loads_as_its_fitted_estimator(every_kind: synpipe.Result, ds: str, model: str,
                                                          cls: str) -> None:
    path = every_kind.report_dir / "models" / f"{ds}.{model}.json"
    assert path in every_kind.model_paths()
    est = synpipe.load_model(path)
    assert type(est).__name__ == cls
    doc = yaml.safe_load(path.read_text())
    nj = len(doc["joint_names"])
    if cls == "MFPCA":
        X = np.asarray(est.mean_)[None]
        assert est.inverse_transform(est.transform(X)).shape == X.shape
    else:
        X = np.tile(np.asarray(doc["mean"], dtype=np.float64)[:nj], (3, 1))
        c = np.zeros((3, est.n_conditions_in_)) if cls == "SynergyCVAE" else None  # grasp type, size
        A = est.transform(X) if c is None else est.transform(X, c)
        assert A.shape == (3, int(doc["n_synergies"]))
        back = est.inverse_transform(A) if c is None else est.inverse_transform(A, c)
        assert np.asarray(back).shape == X.shape
    if cls == "SynergyPrimitives":
        grasp_type = sorted(est.primitives)[0]
        rec = est.trajectory(grasp_type)
        assert rec.values.shape[1] == nj and rec.meta["primitive"] == grasp_type


def test_a_fits_own_model_npz_loads_too(every_kind: synpipe.Result) -> None:
    from synpipe.engine.store import Store

    lock = yaml.safe_load(every_kind.lock_file.read_text())
    store = Store(every_kind.report_dir.parents[1] / "data" / "processed")
    for inst, cls in (("fit:grasps/pca_pos", "PosturalSynergies"), ("fit:grasps/vae_pos", "SynergyVAE"),
                      ("fit:mvnx/mfpca", "MFPCA"), ("fit:grasps/vmp", "SynergyPrimitives")):
        entry = store.entry_path(lock["stages"][inst]["key"])
        assert type(synpipe.load_model(entry / "model.npz")).__name__ == cls
        assert type(synpipe.load_model(entry / "model.json")).__name__ == cls


# ----------------------------------------------------------------------------- the worked example


def test_the_worked_example_of_the_docs_runs(tmp_path: Path, small_demo_corpus: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    """docs/python-api.md's ```python blocks, run in order in a fresh folder holding the corpus
    the page names, so that the page cannot drift from the API."""
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert blocks, f"{DOC}: no python block"
    shutil.copytree(small_demo_corpus / "grasps", tmp_path / "my_gloves")
    monkeypatch.chdir(tmp_path)
    scope: dict[str, object] = {"__name__": "__docs__"}
    for block in blocks:
        exec(compile(block, str(DOC), "exec"), scope)  # noqa: S102 - our own documentation
    assert (tmp_path / "reports" / "my_gloves" / "index.html").is_file()


def test_run_with_sets_overrides_one_setting(pca_run: tuple[synpipe.Result, Path]) -> None:
    res, ws = pca_run
    other = synpipe.run(raw=ws / "gloves", name="gloves_seed1", workspace=ws, sets=["split.seed=1"])
    assert other.config.split.seed == 1 and res.config.split.seed == 0
    states = {o.id.partition(":")[0]: o.state for o in other.outcomes}
    assert states["ingest"] == "skipped" and states["split"] == "ran", states
    with pytest.raises(synpipe.errors.ConfigError, match="--set split.sede=1: split.sede: .*'seed'"):
        synpipe.run(raw=ws / "gloves", name="x", workspace=ws, sets=["split.sede=1"])


def test_a_script_without_a_main_guard_fails_with_the_fix_instead_of_hanging(
        tmp_path: Path, small_demo_corpus: Path) -> None:
    """The embedded cluster's spawned workers run the script again: synpipe.run there says what to
    do (and the parent's error too) instead of waiting forever for the parent's workspace lock."""
    shutil.copytree(small_demo_corpus / "grasps", tmp_path / "gloves")
    script = tmp_path / "analysis.py"
    script.write_text("import synpipe\n"
                      "synpipe.run(raw='gloves', name='g', executor='dask', jobs=1)\n")
    r = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True,
                       timeout=120, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert r.returncode == 1
    assert "synpipe.run was called while a Dask worker process was starting" in r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("synpipe.errors.ConfigError: the embedded Dask cluster did not start")
    assert 'if analysis.py calls synpipe.run outside if __name__ == "__main__":' in last
