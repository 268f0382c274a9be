"""Config loading: defaults, precedence, one error line per bad field."""

from __future__ import annotations

from pathlib import Path

import pytest

from synpipe.config import load_config
from synpipe.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]


def test_demo_config_loads_with_seed_defaults() -> None:
    cfg = load_config(REPO / "configs" / "demo.yaml")
    assert cfg.derive.window == 21 and cfg.derive.polyorder == 3  # seed 000, III-A
    assert cfg.split.ratios == (2, 1, 1)
    assert cfg.datasets["grasps"].models["pca_pos"].n_synergies == 6  # seed 002
    assert cfg.datasets["bimanual"].models["pca_pos"].n_synergies == 5  # seed 000


def test_overrides_win_over_file() -> None:
    cfg = load_config(REPO / "configs" / "demo.yaml", overrides={"jobs": 1, "on_error": "skip"})
    assert cfg.jobs == 1 and cfg.on_error == "skip"


def test_default_models_when_none_given() -> None:
    cfg = load_config(data={"datasets": {"d": {"raw": "x"}}})
    m = cfg.datasets["d"].models
    assert set(m) == {"pca_pos", "pca_posvel"} and m["pca_pos"].n_synergies == "auto"


@pytest.mark.parametrize(("data", "match"), [
    ({"datasets": {}}, "datasets: expected at least one dataset"),
    ({"datasets": {"d": {"raw": "x"}}, "derive": {"window": 4}}, "window: expected an odd number"),
    ({"datasets": {"d": {"raw": "x"}}, "derive": {"polyorder": 30}}, "polyorder: expected 1 <="),
    ({"datasets": {"d": {"raw": "x", "models": {"m": {"n_synergies": 0}}}}},
     "expected a positive number of synergies"),
    ({"datasets": {"d": {"raw": "x"}}, "split": {"ratios": [1, 1, 0]}}, "train and test > 0"),
    ({"datasets": {"d": {"raw": "x"}}, "titel": "x"},
     "titel: expected a setting of the top level .*got 'titel'"),
    ({"datasets": {"d": {"raw": "x"}}, "name": "a b"}, "name: expected a name of letters"),
    ({"datasets": {"d": {"raw": "x"}}, "on_error": "ignore"},
     "on_error: expected 'fail' or 'skip', got 'ignore'"),
])
def test_bad_fields(data: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        load_config(data=data)


def test_file_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="expected a readable YAML file"):
        load_config(tmp_path / "missing.yaml")
    p = tmp_path / "list.yaml"
    p.write_text("- a\n- b\n")
    with pytest.raises(ConfigError, match="expected a mapping of settings, got list"):
        load_config(p)


def test_retarget_dataset_validation() -> None:
    base = {"kinect": {"raw": "k"}}
    cfg = load_config(data={"datasets": {**base, "ub": {"retarget": {"source": "kinect",
                                                                     "target": "ub_hand_iv"}}}})
    assert cfg.datasets["ub"].raw is None and cfg.datasets["ub"].retarget is not None
    with pytest.raises(ConfigError, match=r"ub.retarget.source: expected a dataset with a raw folder "
                                          r"\(one of \['kinect'\]\), got 'kinekt'"):
        load_config(data={"datasets": {**base, "ub": {"retarget": {"source": "kinekt",
                                                                   "target": "ub_hand_iv"}}}})
    with pytest.raises(ConfigError, match="expected either a raw folder or a retarget section, got both"):
        load_config(data={"datasets": {**base, "ub": {"raw": "x", "retarget": {"source": "kinect",
                                                                               "target": "ub_hand_iv"}}}})
    with pytest.raises(ConfigError, match="got neither"):
        load_config(data={"datasets": {**base, "ub": {}}})
    with pytest.raises(ConfigError, match="target"):
        load_config(data={"datasets": {**base, "ub": {"retarget": {"source": "kinect", "target": "r2d2"}}}})


def test_retarget_stage_instances() -> None:
    """A retargeted dataset has no ingest/calibrate; derive and fit read the retarget outputs."""
    from synpipe.engine.spec import expand, load_specs

    cfg = load_config(data={"datasets": {"kinect": {"raw": "k"}, "ub": {"retarget": {
        "source": "kinect", "target": "ub_hand_iv"}}}})
    insts = {i.id: i for i in expand(load_specs(), cfg)}
    assert "ingest:ub" not in insts and "calibrate:ub" not in insts and "retarget:kinect" not in insts
    assert insts["retarget:ub"].upstream == {"calibrate:kinect"}
    assert insts["derive:ub"].upstream == {"retarget:ub"}
    assert insts["derive:kinect"].upstream == {"calibrate:kinect"}
    assert insts["fit:ub/pca_pos"].upstream == {"derive:ub", "split:ub", "retarget:ub"}
    assert "retarget:ub" in insts["report"].upstream


def test_a_datasets_figures_read_that_datasets_models_only() -> None:
    """``fit:{dataset}/*``: every model instance of the dataset, none of another dataset whose
    name starts the same; the report reads every dataset's figures."""
    from synpipe.engine.spec import expand, load_specs

    models = {"p": {"kind": "pca"}, "q": {"kind": "pca", "n_synergies": 2}}
    cfg = load_config(data={"datasets": {"a": {"raw": "x", "models": models},
                                         "a_b": {"raw": "y", "models": {"p": {"kind": "pca"}}}}})
    insts = {i.id: i for i in expand(load_specs(), cfg)}
    ref = {r.name: r for r in insts["figures:a"].inputs}
    assert ref["models"].many and ref["models"].upstream == ("fit:a/p", "fit:a/q")
    assert ref["metrics"].upstream == ("evaluate:a/p", "evaluate:a/q") and ref["sweeps"].upstream == ()
    assert insts["figures:a_b"].upstream == {"fit:a_b/p", "evaluate:a_b/p"}
    assert {"figures:a", "figures:a_b"} <= insts["report"].upstream


def test_mfpca_needs_an_align_section() -> None:
    with pytest.raises(ConfigError, match="models.f: expected an align section for a model of kind mfpca"):
        load_config(data={"datasets": {"a": {"raw": "x", "models": {"f": {"kind": "mfpca"}}}}})
    cfg = load_config(data={"datasets": {"a": {"raw": "x", "align": {"band": 0.2},
                                               "models": {"f": {"kind": "mfpca"}}}}})
    assert cfg.datasets["a"].align is not None and cfg.datasets["a"].align.length == 100


def test_neural_models_need_a_latent_dimension() -> None:
    with pytest.raises(ConfigError, match="n_synergies: expected the latent dimension .* vae, got auto"):
        load_config(data={"datasets": {"a": {"raw": "x", "models": {"v": {"kind": "vae"}}}}})
    vae = {"kind": "vae", "n_synergies": 5}
    cfg = load_config(data={"datasets": {"a": {"raw": "x", "models": {"v": vae}}}})
    m = cfg.datasets["a"].models["v"]
    assert (m.hidden, m.epochs) == ([128, 64], 300)  # bench/vae_widths.py; seed 000, Table I: 300 epochs


def test_retargeting_generated_motions_runs_after_their_generate() -> None:
    """retarget.generated: the motions a model of the source generates, scheduled after it."""
    from synpipe.engine.spec import expand, load_specs

    grasps = {"raw": "g", "models": {"vmp": {"kind": "vmp", "n_synergies": 6, "generate": {}},
                                     "pca_pos": {"kind": "pca"}}}
    cfg = load_config(data={"datasets": {"grasps": grasps, "pro": {"retarget": {
        "source": "grasps", "generated": "vmp", "target": "kit_prosthesis"}}}})
    order = [i.id for i in expand(load_specs(), cfg)]
    insts = {i.id: i for i in expand(load_specs(), cfg)}
    assert "generate:grasps/vmp" in insts["retarget:pro"].upstream
    assert order.index("generate:grasps/vmp") < order.index("retarget:pro") < order.index("derive:pro")
    for i, inst in enumerate(order):  # every instance after everything it reads
        assert insts[inst].upstream <= set(order[:i]), inst
    with pytest.raises(ConfigError, match=r"pro.retarget.generated: expected a model of grasps with a "
                                          r"generate section \(one of \['vmp'\]\), got 'pca_pos'"):
        load_config(data={"datasets": {"grasps": grasps, "pro": {"retarget": {
            "source": "grasps", "generated": "pca_pos", "target": "kit_prosthesis"}}}})


def test_sweep_dims_are_positive_and_sorted() -> None:
    m = {"kind": "ae", "n_synergies": 5, "sweep": {"dims": [3, 1, 2, 3]}}
    cfg = load_config(data={"datasets": {"a": {"raw": "x", "models": {"m": m}}}})
    assert cfg.datasets["a"].models["m"].sweep.dims == [1, 2, 3]
    m["sweep"] = {"dims": [0, 2]}
    with pytest.raises(ConfigError, match="expected latent dimensions >= 1"):
        load_config(data={"datasets": {"a": {"raw": "x", "models": {"m": m}}}})


def test_generate_tasks_are_distinct_and_sweeps_only_on_pca_ae_vae() -> None:
    m = {"kind": "vae", "n_synergies": 5, "generate": {"tasks": ["pour", "pour"]}}
    with pytest.raises(ConfigError, match=r"expected distinct tasks, got \['pour', 'pour'\]"):
        load_config(data={"datasets": {"a": {"raw": "x", "models": {"m": m}}}})
    m = {"kind": "cvae", "n_synergies": 3, "sweep": {}}
    with pytest.raises(ConfigError, match="sweep: expected a model of kind pca, ae or vae, got cvae"):
        load_config(data={"datasets": {"a": {"raw": "x", "models": {"m": m}}}})


# -- the YAML file itself: encoding, duplicate keys, jobs --------------------------------------

def test_non_utf8_file_names_the_byte_and_line(tmp_path: Path) -> None:
    p = tmp_path / "latin1.yaml"
    p.write_bytes(b"name: demo\njobs: 2\nreport: {title: caf\xe9}\n")
    with pytest.raises(ConfigError) as exc:
        load_config(p)
    assert str(exc.value) == f"{p}: expected UTF-8 text, got byte 0xe9 at line 3"
    p.write_bytes("name: demo\n".encode("utf-16"))
    with pytest.raises(ConfigError, match=r"expected UTF-8 text, got byte 0xff at line 1 "
                                          r"\(a UTF-16 byte-order mark"):
        load_config(p)


def test_utf8_with_byte_order_mark_is_read(tmp_path: Path) -> None:
    p = tmp_path / "bom.yaml"
    p.write_bytes("\ufeffreport: {title: caf\u00e9}\ndatasets: {d: {raw: x}}\n".encode())
    assert load_config(p).report.title == "caf\u00e9"


def test_duplicate_keys_are_refused_naming_both_lines(tmp_path: Path) -> None:
    p = tmp_path / "dup.yaml"
    p.write_text("name: a\njobs: 1\ndatasets:\n  d: {raw: x}\njobs: 4\n")
    with pytest.raises(ConfigError) as exc:
        load_config(p)
    assert str(exc.value) == f"{p}:line 5: expected each key once, got jobs again (first at line 2)"
    p.write_text("datasets:\n  d:\n    raw: x\n    models: {}\n    raw: y\n")
    with pytest.raises(ConfigError, match=r"dup.yaml:line 5: expected each key once, got raw again "
                                          r"\(first at line 3\)"):
        load_config(p)


def test_merge_keys_may_be_overridden(tmp_path: Path) -> None:
    p = tmp_path / "merge.yaml"
    p.write_text("datasets:\n  a: &common {raw: x, joints: [j1]}\n  b: {<<: *common, raw: y}\n")
    cfg = load_config(p)
    assert str(cfg.datasets["b"].raw) == "y" and cfg.datasets["b"].joints == ["j1"]


@pytest.mark.parametrize("jobs", [0, -1])
def test_jobs_below_one_refused_in_the_file(tmp_path: Path, jobs: int) -> None:
    p = tmp_path / "jobs.yaml"
    p.write_text(f"jobs: {jobs}\ndatasets: {{d: {{raw: x}}}}\n")
    with pytest.raises(ConfigError, match=f"jobs: expected a number of at least 1, got {jobs}"):
        load_config(p)


def test_retarget_paths_resolve_against_the_workspace_and_weights_keep_defaults(tmp_path: Path) -> None:
    """Review of issue 15: `urdf` resolves against the workspace like `subjects`; a partial
    `weights` keeps the other fingers' defaults."""
    from synpipe.config import DEFAULT_FINGER_WEIGHTS, RetargetConfig

    cfg = load_config(data={"datasets": {"k": {"raw": "raw/k"}, "h": {"retarget": {
        "source": "k", "target": "urdf", "urdf": "robots/h.urdf", "subjects": "s.yaml",
        "weights": {"thumb": 2.0}}}}})
    rt = cfg.resolve_paths(tmp_path).datasets["h"].retarget
    assert rt is not None
    assert rt.urdf == (tmp_path / "robots" / "h.urdf").resolve()
    assert rt.subjects == (tmp_path / "s.yaml").resolve()
    assert rt.weights == {**DEFAULT_FINGER_WEIGHTS, "thumb": 2.0}
    assert RetargetConfig(source="k", target="shadow_hand").weights == DEFAULT_FINGER_WEIGHTS
