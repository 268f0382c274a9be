"""The glossary of metrics.parquet (synpipe/core/metric_names.py): complete, documented, enforced."""

from __future__ import annotations

import json
import re

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from conftest import REPO

from synpipe.core.metric_names import (
    COLUMNS,
    METRICS,
    QUALIFIERS,
    SWEEP_COLUMNS,
    glossary_markdown,
    schema_metadata,
)
from synpipe.models._metrics import METRIC_COLUMNS, metrics_frame

SEEDS = {p.name[:3] for p in (REPO.parent / "shared" / "seeds").glob("00?_*.txt")} or {
    "000", "001", "002", "003", "004"}


def test_docs_page_is_the_registry() -> None:
    """docs/metrics.md is generated: `python -m synpipe.core.metric_names > docs/metrics.md`."""
    assert (REPO / "docs" / "metrics.md").read_text() == glossary_markdown()


def test_every_metric_has_a_meaning_units_and_a_seed() -> None:
    for name, m in METRICS.items():
        assert m.name == name and len(m.meaning) > 20, name
        assert m.seed in SEEDS | {"synpipe"}, (name, m.seed)
        assert set(m.qualifiers) <= set(QUALIFIERS), name
        assert m.units_for("rad") and ("{q}" not in m.units or m.units_for("m") != m.units_for("rad"))
    assert list(COLUMNS) == METRIC_COLUMNS and set(QUALIFIERS) <= set(COLUMNS)
    from synpipe.report.tables import SWEEP_COLUMNS as SWEEP

    assert list(SWEEP_COLUMNS) == SWEEP


def test_names_carry_no_units_or_parameters() -> None:
    """Units and what a family of rows varies over (a kernel count, a grasp type, a condition) are
    columns, not parts of the name."""
    for name in METRICS:
        assert not re.search(r"_(rad|deg|mm|m|s|rad2|m2|s2)(_|$)|\.|time", name), name


def test_metrics_frame_fills_units_and_refuses_unregistered_names() -> None:
    rows = [("test", "mse", 0.01, 3), ("test", "error_pct", 4.0, 3), ("train", "n_recordings", 7, np.nan),
            ("test", "primitive_error_pct", 2.0, 3, {"method": "vmp", "condition": "via3", "task": "tripod"}),
            ("train", "kernel_sweep_error_pct", 3.0, 3,
             {"method": "vmp", "condition": "via3", "n_kernels": 5})]
    df = metrics_frame(rows, dataset="d", model="m", variant="posture", units="m", k_head=3)
    assert list(df.columns) == METRIC_COLUMNS
    assert df.units.tolist() == ["m²", "%", "count", "%", "%"] and set(df.joint_units) == {"m"}
    assert df.task.isna().tolist() == [True, True, True, False, True]
    assert df.n_kernels.tolist()[-1] == 5 and df.headline.tolist() == [True] * 5
    with pytest.raises(ValueError, match="not in synpipe.core.metric_names.METRICS: mse_rad2"):
        metrics_frame([("test", "mse_rad2", 0.1, 1)], dataset="d", model="m", variant="v", units="rad",
                      k_head=1)
    with pytest.raises(ValueError, match=r"metric mse: expected qualifiers among \(\), got \['task'\]"):
        metrics_frame([("test", "mse", 0.1, 1, {"task": "x"})], dataset="d", model="m", variant="v",
                      units="rad", k_head=1)


def test_schema_metadata_holds_the_glossary(tmp_path) -> None:
    df = metrics_frame([("test", "mse", 0.01, 3)], dataset="d", model="m", variant="v", units="rad", k_head=3)
    table = pa.Table.from_pandas(df, preserve_index=False)
    pq.write_table(table.replace_schema_metadata({**table.schema.metadata, **schema_metadata()}),
                   tmp_path / "m.parquet")
    meta = pq.read_schema(tmp_path / "m.parquet").metadata
    glossary = {g["metric"]: g for g in json.loads(meta[b"synpipe.glossary"])}
    assert set(glossary) == set(METRICS) and glossary["mse"]["units"] == "q²"
    assert json.loads(meta[b"synpipe.columns"]) == COLUMNS
    assert b"pandas" in meta  # pandas' own metadata kept beside ours
