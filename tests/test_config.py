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
    ({"datasets": {"d": {"raw": "x"}}, "titel": "x"}, "titel: Extra inputs are not permitted"),
    ({"datasets": {"d": {"raw": "x"}}, "name": "a b"}, "name: expected a name of letters"),
    ({"datasets": {"d": {"raw": "x"}}, "on_error": "ignore"}, "on_error: Input should be"),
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
