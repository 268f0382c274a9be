"""fit: a synergy model on the training split of a dataset.

Kind-agnostic: the model's ``kind`` names its adapter (:mod:`synpipe.models`), which fits and
writes ``model.npz``, ``model.json`` and ``coefficients.h5``.  The instance's code key covers
this module and that adapter's import closure only.
"""

from __future__ import annotations

from synpipe.engine.context import StageContext
from synpipe.models import adapter
from synpipe.stages._common import section


def run(ctx: StageContext) -> None:
    mc = section(ctx.params, f"datasets.{ctx.vars['dataset']}.models.{ctx.vars['model']}.")
    adapter(mc["kind"]).fit(ctx, mc)
