"""Shared fixtures and paths."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

# The suite runs on the serial executor unless a test asks for Dask (tests/engine/test_dask.py,
# tests/engine/test_processes.py, and the end-to-end demo run of tests/test_pipeline_e2e.py,
# which runs the whole demo on a one-worker embedded cluster: tests/expected_tables.py): an
# embedded cluster costs ~3 s to start and ~2 s of imports per worker, paid by each of the
# suite's ~150 small runs; what a stage computes does not depend on the executor (test_dask
# compares the outputs byte for byte).  Subprocess runs inherit it.
os.environ.setdefault("SYNPIPE_EXECUTOR", "serial")

REPO = Path(__file__).resolve().parents[1]
SHARED_REAL = REPO.parent / "shared" / "data" / "real"

needs_real = pytest.mark.skipif(
    not SHARED_REAL.is_dir(),
    reason=f"real recordings not present at {SHARED_REAL} (../shared is only beside CI "
           "and developer checkouts)",
)


def two_dataset_config(folder: Path) -> Path:
    """configs/demo.yaml cut to its bimanual and grasps datasets and their PCA models, written
    into ``folder``.

    For tests of the engine and the CLI, which need a real pipeline but not all six
    demo datasets (the table check in test_pipeline_e2e runs them all).
    """
    import yaml

    cfg = yaml.safe_load((REPO / "configs" / "demo.yaml").read_text())
    cfg["datasets"] = {k: cfg["datasets"][k] for k in ("bimanual", "grasps")}
    for d in cfg["datasets"].values():  # PCA only: the neural models train for a minute
        d["models"] = {m: c for m, c in d["models"].items() if c.get("kind", "pca") == "pca"}
        d.pop("grasp", None)  # the grasp simulation has its own tests (tests/grasp, test_pipeline_e2e)
    path = folder / "demo2.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


@pytest.fixture(scope="session")
def small_demo_corpus(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The small demo corpus, written once per test session; copy it before changing it."""
    from synpipe.demo.corpus import DemoSize, write_demo_corpus

    out = tmp_path_factory.mktemp("small_demo") / "demo"
    write_demo_corpus(out, DemoSize.SMALL, seed=0)
    return out


@pytest.fixture
def demo_ws(tmp_path: Path, small_demo_corpus: Path) -> Path:
    """A workspace in tmp_path with a private copy of the small demo corpus in data/raw/demo."""
    import shutil

    shutil.copytree(small_demo_corpus, tmp_path / "data" / "raw" / "demo")
    return tmp_path


#: test files that take long on their own: collected first, so that with `pytest -n 2 --dist loadfile`
#: one worker starts on them at once while the other takes the rest (the demo run of the end-to-end
#: file alone is most of a `make test`)
LONG_FIRST = ("test_pipeline_e2e.py",)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    items.sort(key=lambda item: item.path.name not in LONG_FIRST)  # stable: the order otherwise kept
