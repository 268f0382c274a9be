"""evaluate: reconstruction error and explained variance of a fitted synergy model.

Kind-agnostic: the ``kind`` of ``model.npz`` (:mod:`synpipe.io.model_store`) names the adapter
(:mod:`synpipe.models`) that measures it and writes ``metrics.parquet`` and ``example.npz``.
"""

from __future__ import annotations

from synpipe.engine.context import StageContext
from synpipe.io.model_store import load_model
from synpipe.models import adapter


def run(ctx: StageContext) -> None:
    z = load_model(ctx.inputs["model"])
    adapter(z.kind).evaluate(ctx, z)
