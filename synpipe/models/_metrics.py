"""The long metrics table every evaluating stage writes (``metrics.parquet``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from synpipe.core.metric_names import COLUMNS, METRICS, QUALIFIERS, unregistered

#: The columns of ``metrics.parquet``, in order (their meanings: :data:`synpipe.core.metric_names.COLUMNS`).
METRIC_COLUMNS = list(COLUMNS)

#: A row: (split, metric, value, n_synergies) or the same with the qualifiers of the metric
#: (``{"method": "vmp", "condition": "via3", "task": "power"}``, ``{"n_kernels": 12}``).
Row = tuple[str, str, float, float] | tuple[str, str, float, float, Mapping[str, Any]]


def metrics_frame(rows: Sequence[Row], *, dataset: str, model: str, variant: str,
                  units: str, k_head: int) -> pd.DataFrame:
    """The long metrics table of one model from (split, metric, value, n_synergies[, qualifiers])
    rows, its ``units`` from the glossary (``units``: the dataset's joint units, ``rad`` or ``m``);
    ``headline`` marks the configured number of synergies and the rows without one.

    Raises ValueError for a metric the glossary (:mod:`synpipe.core.metric_names`) lacks or a
    qualifier the metric does not take: a bug in the producer, not bad input."""
    bad = unregistered(r[1] for r in rows)
    if bad:
        raise ValueError(f"metrics not in synpipe.core.metric_names.METRICS: {', '.join(bad)}")
    recs = []
    for r in rows:
        quals = dict(r[4]) if len(r) > 4 else {}
        extra = set(quals) - set(METRICS[r[1]].qualifiers)
        if extra:
            raise ValueError(f"metric {r[1]}: expected qualifiers among {METRICS[r[1]].qualifiers}, "
                             f"got {sorted(extra)}")
        recs.append({"split": r[0], "metric": r[1], "value": r[2], "n_synergies": r[3],
                     "units": METRICS[r[1]].units_for(units), **quals})
    df = pd.DataFrame(recs, columns=["split", "metric", "value", "n_synergies", "units", *QUALIFIERS])
    df["dataset"], df["model"], df["variant"], df["joint_units"] = dataset, model, variant, units
    df["headline"] = (df["n_synergies"] == k_head) | df["n_synergies"].isna()
    return normalise_metrics(df)


def normalise_metrics(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with the columns of ``metrics.parquet`` in order and their dtypes (the qualifiers as
    nullable strings and an Int64 ``n_kernels``), so that every part of the table concatenates
    and writes alike."""
    out = df.reindex(columns=METRIC_COLUMNS).copy()
    for c in ("dataset", "model", "variant", "joint_units", "split", "metric", "units",
              "method", "condition", "task"):
        out[c] = out[c].astype("string")
    out["value"] = out["value"].astype(np.float64)
    out["n_synergies"] = pd.to_numeric(out["n_synergies"]).astype("Int64")
    out["n_kernels"] = pd.to_numeric(out["n_kernels"]).astype("Int64")
    out["headline"] = out["headline"].astype(bool)
    return out
