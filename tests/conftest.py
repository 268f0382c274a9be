"""Shared fixtures and paths."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_REAL = REPO.parent / "shared" / "data" / "real"

needs_real = pytest.mark.skipif(
    not SHARED_REAL.is_dir(),
    reason=f"real recordings not present at {SHARED_REAL} (../shared is only beside CI "
           "and developer checkouts)",
)


def two_dataset_config(folder: Path) -> Path:
    """configs/demo.yaml cut to its bimanual and grasps datasets, written into ``folder``.

    For tests of the engine and the CLI, which need a real pipeline but not all six
    demo datasets (the table check in test_pipeline_e2e runs them all).
    """
    import yaml

    cfg = yaml.safe_load((REPO / "configs" / "demo.yaml").read_text())
    cfg["datasets"] = {k: cfg["datasets"][k] for k in ("bimanual", "grasps")}
    path = folder / "demo2.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path
