"""evaluate: reconstruction error and explained variance of a fitted synergy model.

Kind-agnostic: the ``kind`` stored in ``model.npz`` names the adapter (:mod:`synpipe.models`)
that measures it and writes ``metrics.parquet`` and ``example.npz``.
"""

from __future__ import annotations

import numpy as np

from synpipe.engine.context import StageContext
from synpipe.models import adapter


def run(ctx: StageContext) -> None:
    with np.load(ctx.inputs["model"]) as z:
        adapter(str(z["kind"])).evaluate(ctx, z)
