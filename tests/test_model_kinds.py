"""Model kinds as registered adapters: narrow code keys, kind-agnostic stages, the registry."""

from __future__ import annotations

import ast
import shutil
from pathlib import Path

import pytest

from synpipe.engine import codehash
from synpipe.models import KINDS, adapter, code_modules, kind_spec

STAGES = Path(__file__).resolve().parents[1] / "synpipe" / "stages"
MODEL_STAGES = ("fit", "evaluate", "generate", "sweep")


def closure(stage: str, kind: str) -> dict[str, str]:
    return codehash.code_hash(f"synpipe.stages.{stage}", *code_modules(kind))[1]


@pytest.fixture(autouse=True)
def _fresh_parses():
    codehash.clear_caches()
    yield
    codehash.clear_caches()


@pytest.mark.parametrize("stage", MODEL_STAGES)
def test_a_pca_instance_covers_neither_the_readers_nor_the_neural_models(stage: str) -> None:
    code = closure(stage, "pca")
    assert "synpipe.stages.fit" not in code or stage == "fit"
    for module in ("synpipe.io.mvnx", "synpipe.io.registry", "synpipe.io.formats", "synpipe.core.vae",
                   "synpipe.core.gplvm", "synpipe.core.vmp", "synpipe.models.neural", "dist:torch",
                   "dist:rosbags"):
        assert module not in code, f"{stage}: {module}"
    assert "synpipe.core.pca" in code and "synpipe.models.pca" in code


def test_a_vae_fit_covers_the_vae_and_torch() -> None:
    code = closure("fit", "vae")
    assert {"synpipe.core.vae", "synpipe.models.neural", "dist:torch"} <= code.keys()
    assert "synpipe.io.mvnx" not in code and "dist:rosbags" not in code


def _edited(monkeypatch: pytest.MonkeyPatch, tmp_path: Path, module: str) -> None:
    """``module`` as if a harmless function had been appended to its source."""
    real = codehash._module_file
    src = real(module)
    assert src is not None
    copy = tmp_path / src.name
    shutil.copy(src, copy)
    copy.write_text(copy.read_text() + "\n\ndef _harmless() -> None:\n    return None\n")

    def patched(name: str) -> Path | None:
        return copy if name == module else real(name)

    codehash.clear_caches()
    monkeypatch.setattr(codehash, "_module_file", patched)


@pytest.mark.parametrize("module", ["synpipe.io.mvnx", "synpipe.core.vae"])
def test_editing_a_reader_or_the_vae_leaves_the_pca_keys_alone(module: str, monkeypatch: pytest.MonkeyPatch,
                                                                tmp_path: Path) -> None:
    before = {(s, k): codehash.code_hash(f"synpipe.stages.{s}", *code_modules(k))[0]
              for s in MODEL_STAGES for k in ("pca", "vae")}
    _edited(monkeypatch, tmp_path, module)
    after = {(s, k): codehash.code_hash(f"synpipe.stages.{s}", *code_modules(k))[0]
             for s in MODEL_STAGES for k in ("pca", "vae")}
    for s in MODEL_STAGES:
        assert after[(s, "pca")] == before[(s, "pca")], s
    if module == "synpipe.core.vae":  # ... and makes every VAE instance stale
        for s in MODEL_STAGES:
            assert after[(s, "vae")] != before[(s, "vae")], s


def test_the_plan_gives_each_model_instance_its_kind_adapter() -> None:
    from synpipe.config import load_config
    from synpipe.engine.spec import expand, load_specs

    cfg = load_config(data={"name": "k", "datasets": {"d": {"raw": "raw", "models": {
        "p": {"kind": "pca"}, "v": {"kind": "vae", "n_synergies": 2}}}}})
    plan = {i.id: i for i in expand(load_specs(), cfg)}
    assert plan["fit:d/p"].code_modules == ("synpipe.models.pca",)
    assert plan["evaluate:d/v"].code_modules == ("synpipe.models.neural",)
    assert plan["derive:d"].code_modules == ()
    # the report draws every kind's figures: its key covers the adapters of the kinds there are
    assert plan["report"].code_modules == ("synpipe.models.neural", "synpipe.models.pca")


def test_every_registered_kind_has_an_adapter_with_what_it_declares() -> None:
    for name, spec in KINDS.items():
        mod = adapter(name)
        assert callable(mod.fit) and callable(mod.evaluate), name
        assert callable(getattr(mod, "generate", None)) == spec.generates, name
        assert callable(getattr(mod, "sweep", None)) or not spec.sweeps, name


def test_an_unknown_kind_is_named_with_the_closest_one() -> None:
    from synpipe.errors import ConfigError

    with pytest.raises(ConfigError, match=r"got 'pcaa' \(did you mean 'pca'\?\)"):
        kind_spec("pcaa")


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
    return names


def test_no_stage_imports_another_stage() -> None:
    stages = {p.stem for p in STAGES.glob("*.py") if not p.stem.startswith("_")}
    for p in STAGES.glob("*.py"):
        others = {m for m in _imports(p) if m.startswith("synpipe.stages.")
                  and m.rpartition(".")[2] in stages - {p.stem}}
        assert not others, f"{p.name} imports {others}"


@pytest.mark.parametrize("stage", [*MODEL_STAGES, "report"])
def test_the_model_stages_hold_no_kind_switch(stage: str) -> None:
    tree = ast.parse((STAGES / f"{stage}.py").read_text())
    strings = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    assert not strings & set(KINDS), f"{stage}.py names kinds {strings & set(KINDS)}"
    adapters = {spec.module for spec in KINDS.values()}
    assert not _imports(STAGES / f"{stage}.py") & adapters  # looked up by kind, never imported


def test_a_fit_key_covers_the_model_section_but_what_only_other_stages_read() -> None:
    """Checked against the config class: every field of a model's section is a param of its fit,
    but ``generate``, ``sweep`` and ``smoothness``, which the generate, sweep and evaluate stages
    declare instead."""
    from synpipe.config import load_config
    from synpipe.engine.spec import expand, load_specs
    from synpipe.models.configs import PCAConfig

    cfg = load_config(data={"name": "k", "datasets": {"d": {"raw": "raw", "models": {
        "p": {"kind": "pca", "generate": {}, "sweep": {}}}}}})
    plan = {i.id: i for i in expand(load_specs(), cfg)}
    prefix = "datasets.d.models.p."
    fit_keys = {k.removeprefix(prefix) for k in plan["fit:d/p"].params}
    assert fit_keys == set(PCAConfig.model_fields) - {"generate", "sweep", "smoothness"}
    assert "n_kernels" not in fit_keys and "epochs" not in fit_keys  # other kinds' settings
    assert f"{prefix}generate" in plan["generate:d/p"].params
    assert f"{prefix}sweep" in plan["sweep:d/p"].params
    assert f"{prefix}smoothness" not in plan["sweep:d/p"].params
    assert plan["evaluate:d/p"].params[f"{prefix}smoothness"] == {"neighbourhood": "full"}


TOY_CORE = '''
import numpy as np


def mean_posture(frames):
    """The toy synergy model: every posture is its mean (zero synergies)."""
    return np.nanmean(frames, axis=0)
'''

TOY_ADAPTER = '''
import json

import numpy as np

from synpipe.io.model_store import save_model
from synpipe.io.store import create_h5, iter_recordings
from synpipe.models._metrics import metrics_frame
from synpipe.models.configs import ModelBase
from typing import Literal

from toykind.core import mean_posture


class ToyConfig(ModelBase):
    kind: Literal["toy"] = "toy"
    shrink: float = 1.0


def _ids(ctx, split):
    assign = json.loads(ctx.inputs["split"].read_text())["assignment"]
    return sorted(k for k, v in assign.items() if v == split)


def fit(ctx, mc):
    recs = list(iter_recordings(ctx.inputs["recordings"], _ids(ctx, "train")))
    mean = mc["shrink"] * mean_posture(np.vstack([r.values for r in recs]))
    save_model(ctx.out / "model.npz", "toy", mean=mean, units=recs[0].units.value)
    (ctx.out / "model.json").write_text(json.dumps({"kind": "toy", "mean": mean.tolist()}))
    with create_h5(ctx.out / "coefficients.h5"):
        pass


def evaluate(ctx, z):
    recs = list(iter_recordings(ctx.inputs["recordings"], _ids(ctx, "test")))
    X = np.vstack([r.values for r in recs])
    mse = float(np.nanmean((X - z["mean"]) ** 2))
    df = metrics_frame([("test", "mse", mse, 0)], dataset=ctx.vars["dataset"], model=ctx.vars["model"],
                       variant="posture", units=str(z["units"]), k_head=0)
    df.to_parquet(ctx.out / "metrics.parquet", index=False)
    np.savez(ctx.out / "example.npz", id=recs[0].id)
'''


def test_a_toy_kind_is_two_files_and_a_registry_line(tmp_path: Path, small_demo_corpus: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """docs/architecture.md's "adding a model kind": its core module, its adapter, one
    register(...) line; the stages and the config take it as it is (in-process: the serial executor)."""
    import sys

    import pandas as pd
    import yaml
    from engine.small_runs import eight_recordings
    from typer.testing import CliRunner

    from synpipe.cli import app
    from synpipe.models import KindSpec, register, unregister

    pkg = tmp_path / "code" / "toykind"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "core.py").write_text(TOY_CORE)
    (pkg / "adapter.py").write_text(TOY_ADAPTER)
    monkeypatch.syspath_prepend(str(tmp_path / "code"))
    from toykind.adapter import ToyConfig  # type: ignore[import-not-found]

    register(KindSpec("toy", "toykind.adapter", ToyConfig, description="the mean posture"))
    try:
        ws = tmp_path / "ws"
        cfg_path = eight_recordings(ws, small_demo_corpus)
        cfg = yaml.safe_load(cfg_path.read_text())
        cfg["datasets"]["bimanual"]["models"] = {"toy": {"kind": "toy", "shrink": 0.5}}
        cfg_path.write_text(yaml.safe_dump(cfg))
        r = CliRunner().invoke(app, ["evaluate", "--config", str(cfg_path), "-C", str(ws),
                                     "--executor", "serial"])
        assert r.exit_code == 0, r.output
        assert "evaluate:bimanual/toy done" in r.output, r.output
        lock = yaml.safe_load((ws / "data/processed/locks/k.lock.yaml").read_text())["stages"]
        code = lock["fit:bimanual/toy"]["code"]
        assert {"toykind.adapter", "toykind.core", "synpipe.stages.fit"} <= code.keys()
        assert "synpipe.models.pca" not in code
        assert lock["fit:bimanual/toy"]["params"]["datasets.bimanual.models.toy.shrink"] == 0.5
        key = lock["evaluate:bimanual/toy"]["key"]
        df = pd.read_parquet(ws / "data/processed/objects" / key[:2] / key / "metrics.parquet")
        assert list(df.metric) == ["mse"] and df.value.iloc[0] > 0
        # a setting the toy kind does not have is refused, naming the kind
        cfg["datasets"]["bimanual"]["models"]["toy"]["n_kernels"] = 3
        cfg_path.write_text(yaml.safe_dump(cfg))
        r = CliRunner().invoke(app, ["evaluate", "--config", str(cfg_path), "-C", str(ws)])
        assert r.exit_code != 0 and "expected a setting of a toy model" in r.output, r.output
    finally:
        unregister("toy")
        for m in [m for m in sys.modules if m.startswith("toykind")]:
            del sys.modules[m]


def test_kinds_from_installed_packages_load_by_entry_point(monkeypatch: pytest.MonkeyPatch) -> None:
    """A package's kind registers itself through the synpipe.model_kinds entry point (so Dask
    workers see it too); one that fails to load is named, with why, where a config uses it."""
    import importlib.metadata

    import synpipe.models as registry
    from synpipe.config import load_config
    from synpipe.errors import ConfigError
    from synpipe.models.configs import PCAConfig

    good = registry.KindSpec("pca2", "synpipe.models.pca", PCAConfig)

    class EP:
        def __init__(self, name: str, value: object) -> None:
            self.name, self.value, self._v = name, f"plugin:{name}", value

        def load(self) -> object:
            if isinstance(self._v, Exception):
                raise self._v
            return self._v

    eps = [EP("pca2", good), EP("broken", ImportError("no module named plugin"))]
    monkeypatch.setattr(importlib.metadata, "entry_points",
                        lambda group: eps if group == registry.ENTRY_POINTS else [])
    try:
        registry._load_entry_points()
        assert registry.KINDS["pca2"] is good
        assert "no module named plugin" in registry.BROKEN["broken"]
        with pytest.raises(ConfigError, match=r"kind 'broken': its plugin did not load \(entry point "
                                              r"plugin:broken: ImportError: no module named plugin\)"):
            load_config(data={"name": "k", "datasets": {"d": {"raw": "raw", "models": {
                "m": {"kind": "broken"}}}}})
    finally:
        registry.unregister("pca2")
        registry.BROKEN.pop("broken", None)


def _model_error(model: dict) -> str:
    from synpipe.config import load_config
    from synpipe.errors import ConfigError

    with pytest.raises(ConfigError) as exc:
        load_config(data={"name": "k", "datasets": {"d": {"raw": "raw", "models": {"m": model}}}})
    return str(exc.value)


def test_a_key_of_another_kind_is_named_and_a_typo_gets_a_did_you_mean() -> None:
    assert "got 'n_kernels' (a setting of kind vmp)" in _model_error({"kind": "pca", "n_kernels": 7})
    assert "got 'seed' (a setting of kind ae, vae, cvae, gplvm)" in _model_error({"kind": "pca", "seed": 1})
    assert "(did you mean 'standardize'?)" in _model_error({"kind": "pca", "standardise": True})
    assert "(did you mean 'pca'?)" in _model_error({"kind": "pcaa"})
    assert "'full' or 'axis'" in _model_error({"kind": "vae", "n_synergies": 2,
                                               "smoothness": {"neighbourhood": "moore"}})
    assert "got 'smoothness' (a setting of kind" in _model_error({"kind": "vmp", "smoothness": {}})
    # a typo inside a section of the model is that section's, not the model's
    msg = _model_error({"kind": "vae", "n_synergies": 2, "sweep": {"epoch": 3}})
    assert ("datasets.d.models.m.sweep.epoch: expected a setting of datasets.d.models.m.sweep (dims, "
            "epochs), got 'epoch' (did you mean 'epochs'?)") in msg, msg


def test_a_model_section_written_with_every_old_default_still_loads() -> None:
    """``synpipe init`` used to write every key of the one flat model section with its default;
    those files load (another kind's key at exactly its old default is dropped)."""
    from synpipe.config import load_config

    old = {"kind": "pca", "features": "posture", "n_synergies": "auto", "variance_threshold": 0.9,
           "standardize": False, "method": "happ_greven", "weights": "inverse_variance",
           "n_manipulation": 4, "hidden": [128, 64], "epochs": 300, "seed": 0, "n_kernels": 20}
    cfg = load_config(data={"name": "k", "datasets": {"d": {"raw": "raw", "models": {"m": old}}}})
    assert cfg.datasets["d"].models["m"].model_dump(mode="json") == {
        "kind": "pca", "generate": None, "n_synergies": "auto", "variance_threshold": 0.9,
        "features": "posture", "standardize": False, "sweep": None,
        "smoothness": {"neighbourhood": "full"}}
    assert "got 'n_kernels'" in _model_error({**old, "n_kernels": 7})  # a value somebody set


def test_smoothness_rows_follow_the_neighbourhood_and_name_what_they_leave_out() -> None:
    """evaluate's S and V (seed 001): the full neighbourhood by default, the axis one as an option;
    above MAX_GRID_DIM latent dimensions S and V are left out with a note, never measured another way."""
    import numpy as np

    from synpipe.core.smoothness import grid_smoothness
    from synpipe.models import _smoothness as sm

    rng = np.random.default_rng(0)
    A = rng.normal(size=(6, 3))

    def decode(Z: np.ndarray, c: np.ndarray | None) -> np.ndarray:
        return np.tanh(Z @ A.T)

    Z = rng.normal(size=(50, 3))
    out = sm.smoothness_rows(decode, Z, 6)
    rows = {r[1]: r[2] for r in out}
    full = grid_smoothness(lambda z: decode(z, None), Z, sm._per_axis(3))
    assert full.n_neighbours == 26
    assert rows["latent_smoothness_S"] == full.S and rows["latent_smoothness_V"] == full.V
    # S and V say which neighbourhood measured them (the method qualifier of metrics.parquet)
    assert {r[1]: dict(r[4]) for r in out if len(r) > 4} == {
        "latent_smoothness_S": {"method": "full"}, "latent_smoothness_V": {"method": "full"}}
    axis_rows = sm.smoothness_rows(decode, Z, 6, neighbourhood="axis")
    assert all(dict(r[4]) == {"method": "axis"} for r in axis_rows if r[1].startswith("latent_"))
    axis = {r[1]: r[2] for r in axis_rows}
    assert axis["latent_smoothness_S"] == grid_smoothness(lambda z: decode(z, None), Z, sm._per_axis(3),
                                                          neighbourhood="axis").S
    assert axis["latent_smoothness_S"] < rows["latent_smoothness_S"]
    assert sm._per_axis(9) == sm._per_axis(10) == sm.MIN_PER_AXIS  # 2^d interior vertices: V over > 1
    d = sm.MAX_GRID_DIM + 1
    notes: list[str] = []
    wide = sm.smoothness_rows(lambda Z, c: Z[:, :2], rng.normal(size=(30, d)), 2, note=notes.append)
    assert [r[1] for r in wide] == ["posture_variation"]
    assert notes == [f"latent_smoothness_S/V left out: latent dimension {d} > {sm.MAX_GRID_DIM} (a grid "
                     f"of {sm.MIN_PER_AXIS}^{d} vertices is too large to decode)"]


def test_pca_smoothness_above_the_grid_limit_in_closed_form() -> None:
    """A PCA (affine decoder) gets S and V above MAX_GRID_DIM from the closed form: the chunked
    offsets give what the one-array computation gives, and d > MAX_AFFINE_DIM is left out."""
    import numpy as np

    from synpipe.core import smoothness as core
    from synpipe.models import _smoothness as sm

    rng = np.random.default_rng(1)
    d = sm.MAX_GRID_DIM + 2
    W = rng.normal(size=(d, 6))
    Z = rng.normal(size=(40, d))
    notes: list[str] = []
    rows = sm.smoothness_rows(lambda z, c: z @ W, Z, 6, note=notes.append, linear=W)
    got = {r[1]: r[2] for r in rows}
    assert not notes and got["latent_smoothness_V"] == 0.0
    g = core.affine_grid_smoothness(W, Z, n_per_axis=sm._per_axis(d))
    assert got["latent_smoothness_S"] == g.S and g.n_neighbours == 3**d - 1
    # the chunked moments against the dense ones, at a dimension both can do
    d8 = 8
    W8, Z8 = W[:d8], Z[:, :d8]
    dense = core.affine_grid_smoothness(W8, Z8, n_per_axis=4)
    h = np.array([a[1] - a[0] for a in dense.axes])
    mean, var = core._offset_moments(W8, h)
    assert mean == pytest.approx(dense.S, rel=1e-12) and var == pytest.approx(float(dense.v[0]), rel=1e-9)
    wide = sm.MAX_AFFINE_DIM + 1
    Ww = rng.normal(size=(wide, 3))
    notes.clear()
    left = sm.smoothness_rows(lambda z, c: z @ Ww, rng.normal(size=(30, wide)), 3, note=notes.append,
                              linear=Ww)
    assert [r[1] for r in left] == ["posture_variation"]
    assert notes == [f"latent_smoothness_S/V left out: latent dimension {wide} > {sm.MAX_AFFINE_DIM} "
                     f"(3^{wide} - 1 neighbour offsets are too many)"]


def test_a_neural_sweep_trains_each_dimension_as_one_item_of_the_stage_s_map() -> None:
    """The sweep's trainings go through ``map_dims`` (the stage's map: one task per latent
    dimension on the cluster), with the results of training them one after another here."""
    import numpy as np

    rng = np.random.default_rng(0)
    Xtr, Xval = rng.standard_normal((64, 6)), rng.standard_normal((16, 6))
    mc = {"kind": "ae", "hidden": [8], "epochs": 2, "seed": 0, "sweep": {"epochs": 2}}
    calls: list[list[int]] = []

    def spy(fn, dims):  # type: ignore[no-untyped-def]
        calls.append(list(dims))
        return [fn(d) for d in reversed(dims)][::-1]  # another order: each item stands alone

    mapped, epochs = adapter("ae").sweep(mc, Xtr, Xval, [1, 2, 3], spy)
    here, _ = adapter("ae").sweep(mc, Xtr, Xval, [1, 2, 3])
    assert calls == [[1, 2, 3]] and epochs == 2
    for a, b in zip(mapped, here, strict=True):
        assert a.tobytes() == b.tobytes()
