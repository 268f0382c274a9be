"""The long metrics table every evaluating stage writes (``metrics.parquet``)."""

from __future__ import annotations

import numpy as np
import pandas as pd


def metrics_frame(rows: list[tuple[str, str, float, float]], *, dataset: str, model: str, variant: str,
                  units: str, k_head: int) -> pd.DataFrame:
    """The long metrics table of one model from (split, metric, value, n_synergies) rows;
    ``headline`` marks the configured number of synergies and the rows without one."""
    df = pd.DataFrame(rows, columns=["split", "metric", "value", "n_synergies"])
    df.insert(0, "units", units)
    df.insert(0, "variant", variant)
    df.insert(0, "model", model)
    df.insert(0, "dataset", dataset)
    df["headline"] = (df["n_synergies"] == k_head) | df["n_synergies"].isna()
    df["value"] = df["value"].astype(np.float64)
    df["n_synergies"] = df["n_synergies"].astype("Int64")
    return df
