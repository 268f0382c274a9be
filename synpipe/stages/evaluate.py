"""evaluate: reconstruction error and explained variance of a fitted synergy model."""

from __future__ import annotations

from typing import Any

import numpy as np

from synpipe.core.features import POSTURE, frames_from_recording, stack_frames
from synpipe.core.metrics import metric_names
from synpipe.core.pca import CurveSums, PosturalSynergies, n_for_variance
from synpipe.engine.context import StageContext, raise_or_quarantine
from synpipe.errors import StageError
from synpipe.io.store import iter_recordings, read_recordings
from synpipe.stages._common import read_json
from synpipe.stages._functional import evaluate_mfpca
from synpipe.stages._manipulation import evaluate_manipulation
from synpipe.stages._metrics import metrics_frame
from synpipe.stages._smoothness import (
    decoded_grid,
    final_postures,
    is_grasp_dataset,
    regrasp_rows,
    smoothness_rows,
)


def model_from_npz(z: np.lib.npyio.NpzFile) -> PosturalSynergies:
    return PosturalSynergies.from_arrays(
        mean=z["mean"], scale=z["scale"], components=z["components"],
        explained_variance=z["explained_variance"],
        explained_variance_ratio=z["explained_variance_ratio"])


def error_rows(model: PosturalSynergies, curve: dict[str, np.ndarray], split: str,
               units: str) -> list[tuple[str, str, float, int]]:
    """(split, metric, value, k) for reconstructions with k = 1..n synergies."""
    names = metric_names(units)
    return [(split, names[key], float(values[k]), k + 1)
            for k in range(model.components_.shape[0]) for key, values in curve.items()]


def latent_rows(model: PosturalSynergies, k: int, nj: int, assign: dict[str, str],
                ctx: StageContext) -> tuple[list[tuple[str, str, float, float]], np.ndarray]:
    """Smoothness of the k-synergy space and regrasps through it (:mod:`synpipe.stages._smoothness`)."""
    train = read_recordings(ctx.inputs["recordings"], sorted(i for i, v in assign.items() if v == "train"))
    X = stack_frames(train, POSTURE)
    Z = model.transform(X[np.all(np.isfinite(X), axis=1)], k)

    def decode(A: np.ndarray, c: np.ndarray | None) -> np.ndarray:
        return model.inverse_transform(A)

    def encode(Q: np.ndarray, c: np.ndarray | None) -> np.ndarray:
        return model.transform(Q, k)

    rows = smoothness_rows(decode, Z, nj)
    test = read_recordings(ctx.inputs["recordings"], sorted(i for i, v in assign.items() if v == "test"))
    if is_grasp_dataset(test):
        rows += regrasp_rows(encode, decode, [(q, None) for _, _, q in final_postures(test)], nj, k)
    return rows, decoded_grid(decode, Z, nj)


def recording_curve_sums(item: tuple[Any, str, str, PosturalSynergies, int]) -> CurveSums:
    """The reconstruction-error sums of one recording's measured frames (a task)."""
    store, rid, features, model, nj = item
    X = frames_from_recording(next(iter_recordings(store, [rid], meta=False)), features)
    return CurveSums.of(model, X[np.isfinite(X).all(axis=1)], nj)


def run(ctx: StageContext) -> None:
    dataset, model_name = ctx.vars["dataset"], ctx.vars["model"]
    with np.load(ctx.inputs["model"]) as z:
        kind = str(z["kind"]) if "kind" in z.files else "pca"
        if kind == "mfpca":
            return evaluate_mfpca(ctx, z)
        if kind == "manipulation":
            return evaluate_manipulation(ctx, z)
        if kind == "vmp":
            from synpipe.stages._primitives import evaluate_vmp

            return evaluate_vmp(ctx, z)
        if kind in ("ae", "vae", "cvae", "gplvm"):
            from synpipe.stages._neural import evaluate_neural  # torch only where needed

            return evaluate_neural(ctx, z)
        model = model_from_npz(z)
        k_head = int(z["n_synergies"])
        nj = int(z["n_joints"])
        features = str(z["features"])
        n_train = int(z["n_train_recordings"])
        units = str(z["units"])
    assign = read_json(ctx.inputs["split"])["assignment"]
    rows: list[tuple[str, str, float, float]] = []
    ratio = model.explained_variance_ratio_
    cum = np.cumsum(ratio)
    for k in range(1, ratio.shape[0] + 1):
        rows.append(("train", "explained_variance_ratio", float(ratio[k - 1]), k))
        rows.append(("train", "cumulative_explained_variance", float(cum[k - 1]), k))
    for thr in (85, 90):
        rows.append(("train", f"n_synergies_for_{thr}pct", n_for_variance(ratio, thr / 100), np.nan))
    rows.append(("train", "n_recordings", n_train, np.nan))
    example = None
    for split in ("val", "test"):
        ids = sorted(k for k, v in assign.items() if v == split)
        if not ids:
            continue
        # streamed: each recording's error sums as a task, added up (memory of one recording)
        store = ctx.inputs["recordings"]
        parts, failures = ctx.map(recording_curve_sums, [(store, rid, features, model, nj) for rid in ids],
                                  desc=f"{split} errors", labels=ids, light=True)
        raise_or_quarantine(failures, "fail")
        sums = [p for p in parts if p is not None]
        total = sums[0]
        for p in sums[1:]:
            total = total + p
        ev_rows = error_rows(model, total.curve(), split, units)
        rows.extend(ev_rows)
        cum_split = np.array([v for s, m, v, _ in ev_rows if m == "cumulative_explained_variance"])
        per = np.diff(np.concatenate([[0.0], cum_split]))
        rows.extend((split, "explained_variance_ratio", float(v), k + 1) for k, v in enumerate(per))
        for thr in (85, 90):
            hit = np.flatnonzero(cum_split >= thr / 100 - 1e-12)
            rows.append((split, f"n_synergies_for_{thr}pct",
                         float(hit[0] + 1) if hit.size else np.nan, np.nan))
        rows.append((split, "n_recordings", len(ids), np.nan))
        rows.append((split, "n_frames", total.n, np.nan))
        if split == "test":
            rec = next(iter_recordings(store, ids[:1]))
            Xr = frames_from_recording(rec, features)  # unmeasured frames stay NaN (gaps)
            example = {"id": rec.id, "time": rec.time, "recorded": rec.measured, "units": units,
                       "reconstructed": model.reconstruct(Xr, k_head)[:, :nj],
                       "joint_names": np.array(rec.joint_names), "n_synergies": k_head}
    if example is None:
        raise StageError(f"{dataset}: expected test recordings to evaluate on, got none")
    if features == POSTURE:
        smooth, example["grid_postures"] = latent_rows(model, k_head, nj, assign, ctx)
        rows += smooth
    df = metrics_frame(rows, dataset=dataset, model=model_name, variant=features, units=units,
                       k_head=k_head)
    df.to_parquet(ctx.out / "metrics.parquet", index=False)
    np.savez(ctx.out / "example.npz", **example)  # type: ignore[arg-type]
    test = df[(df.split == "test") & (df.n_synergies == k_head)]
    names = metric_names(units)
    err = test.loc[test.metric == names["error_pct"], "value"].iloc[0]
    m2 = test.loc[test.metric == names["mse"], "value"].iloc[0]
    ctx.note(f"test: {k_head} synergies, MSE {m2:.5g} {units}², {err:.2f} % of the largest "
             "absolute value")
