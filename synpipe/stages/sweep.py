"""sweep: reconstruction error against the latent dimension (seed 000, Fig. 2).

For a model with a ``sweep`` section, a model of the same kind and settings is fitted on the
training split for every latent dimension in ``sweep.dims`` (one task per dimension where it
trains) and its reconstruction error on the validation split measured over the posture joints:
the MSE (data units², e.g. rad²) and, as seed 000 plots it, the error in % of the maximum joint
angle (100·RMSE / max|q|, :func:`synpipe.core.metrics.error_percent_of_max_angle`). A PCA is
fitted once (its first k components are the k-dimensional PCA); an autoencoder or VAE is
trained once per dimension (``sweep.epochs`` epochs each, default the model's). Kind-agnostic:
the kind's adapter (:mod:`synpipe.models`) makes the reconstructions.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from synpipe.core.features import stack_frames
from synpipe.core.metrics import error_percent_of_max_angle, mse
from synpipe.engine.context import StageContext, raise_or_quarantine
from synpipe.errors import StageError
from synpipe.io.store import read_recordings
from synpipe.models import KINDS, adapter, kind_spec
from synpipe.recording import Recording
from synpipe.stages._common import read_json, section, write_json


def _split_frames(ctx: StageContext, assign: dict[str, str], split: str,
                  features: str) -> tuple[np.ndarray, Recording]:
    """The fully measured frames of a split, and its first recording."""
    ids = sorted(k for k, v in assign.items() if v == split)
    if not ids:
        raise StageError(f"{ctx.vars['dataset']}: expected {split} recordings for the sweep, got none")
    recs = read_recordings(ctx.inputs["recordings"], ids)
    X = stack_frames(recs, features)
    return X[np.all(np.isfinite(X), axis=1)], recs[0]


def run(ctx: StageContext) -> None:
    ds, model_name = ctx.vars["dataset"], ctx.vars["model"]
    mc = section(ctx.params, f"datasets.{ds}.models.{model_name}.")
    sc: dict[str, Any] = mc["sweep"]
    if not kind_spec(mc["kind"]).sweeps:
        raise StageError(f"{ds}/{model_name}: expected a sweep on a model of kind "
                         f"{', '.join(k for k, s in KINDS.items() if s.sweeps)}, got {mc['kind']}")
    assign = read_json(ctx.inputs["split"])["assignment"]
    features = mc["features"]
    Xtr, first = _split_frames(ctx, assign, "train", features)
    Xval, _ = _split_frames(ctx, assign, "val", features)
    nj = first.n_joints
    dims = [d for d in sc["dims"] if d <= Xtr.shape[1]]
    if len(dims) < len(sc["dims"]):
        ctx.note(f"latent dimensions above the {Xtr.shape[1]} features left out: "
                 + ", ".join(str(d) for d in sc["dims"] if d > Xtr.shape[1]))
    def map_dims(fn: Callable[[int], np.ndarray], ds: list[int]) -> list[np.ndarray]:
        # one task per dimension on the cluster (the full-settings seed 000 sweep: 14 trainings of
        # 300 epochs); off a cluster in this process (light), one after another: torch must not run
        # in children forked from a process that ran it (libgomp's fork hazard)
        out, failures = ctx.map(fn, ds, desc="latent dimensions",
                                labels=[f"latent dimension {d}" for d in ds], light=True)
        raise_or_quarantine(failures, "fail")
        return [r for r in out if r is not None]

    recon, epochs = adapter(mc["kind"]).sweep(mc, Xtr, Xval, dims, map_dims)
    errors = [mse(Xval[:, :nj], r[:, :nj]) for r in recon]
    error_pct = [error_percent_of_max_angle(Xval[:, :nj], r[:, :nj]) for r in recon]
    write_json(ctx.out / "sweep.json", {
        "dataset": ds, "model": model_name, "kind": mc["kind"], "features": features, "split": "val",
        "dims": dims, "mse": errors, "error_pct": error_pct, "n_train_frames": int(Xtr.shape[0]),
        "n_val_frames": int(Xval.shape[0]),
        "epochs": epochs,
        "units": f"{first.units.value}^2", "data_units": first.units.value})
    ctx.note(f"validation error (% of max |q|) at {len(dims)} latent dimension(s): "
             + ", ".join(f"{d}: {e:.3g}" for d, e in list(zip(dims, error_pct, strict=True))[:4])
             + (" ..." if len(dims) > 4 else ""))
