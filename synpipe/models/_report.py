"""What the report stage hands an adapter's report hooks (:mod:`synpipe.models`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pandas as pd

#: An extra table of the report: title, text, rows, the download that holds them.
Table = tuple[str, str, pd.DataFrame, str]


@dataclasses.dataclass
class ReportContext:
    """The report being written: where, its metrics, each model's inputs, and what it shows.

    Attributes
    ----------
    out : Path
        The report folder (figures go to ``out / "figures"``, exports to ``out / "models"``).
    metrics : DataFrame
        Every model's metrics (long format).
    arrays : dict
        Fit instance (``fit:<dataset>/<model>``) -> its ``model.npz``.
    examples : dict
        ``<dataset>/<model>`` -> evaluate's ``example.npz``.
    models : dict
        ``<dataset>/<model>`` -> the model's ``model.json``.
    colors, dpi
        The report's cosmetic settings.
    figs : list of (caption, file)
        The figures of the dataset being reported (an adapter appends to it).
    tables : list of (title, text, DataFrame, download)
        Extra tables of the report (an adapter appends to it).
    """

    out: Path
    metrics: pd.DataFrame
    arrays: dict[str, Path]
    examples: dict[str, Path]
    models: dict[str, dict[str, Any]]
    colors: list[str]
    dpi: int
    figs: list[tuple[str, str]] = dataclasses.field(default_factory=list)
    tables: list[Table] = dataclasses.field(default_factory=list)

    def add(self, caption: str, file: str) -> None:
        self.figs.append((caption, file))

    def figure(self, name: str) -> tuple[str, Path]:
        """``figures/<name>`` relative to the report, and its path."""
        rel = f"figures/{name}"
        return rel, self.out / rel

    def example(self, key: str) -> dict[str, Any]:
        import numpy as np

        with np.load(self.examples[key]) as z:
            return {k: z[k] for k in z.files}
