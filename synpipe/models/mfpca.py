"""fit / evaluate for the multivariate functional PCA model (``kind: mfpca``, seed 004 2.5).

The model works on the aligned tensor of the ``align`` stage (recordings x joints x N); the
train / validation / test split is the dataset's split, by recording.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from synpipe.core.generate import clip_to_limits
from synpipe.core.mfpca import MFPCA, trapezoid_weights
from synpipe.core.pca import n_for_variance
from synpipe.engine.context import StageContext
from synpipe.errors import StageError
from synpipe.io.model_store import save_model
from synpipe.io.store import create_h5
from synpipe.models._generated import Generated, generated_recording
from synpipe.models._metrics import metrics_frame
from synpipe.models._report import ReportContext
from synpipe.recording import Recording
from synpipe.stages._common import check_memory, read_json, write_json


def read_tensor(path: Path | None, dataset: str) -> tuple[np.ndarray, list[str], list[str]]:
    """The aligned tensor, its recording ids and joint names."""
    if path is None:
        raise StageError(f"{dataset}: expected an align section for an mfpca model, got none")
    with h5py.File(path, "r") as f:
        return f["X"][()], [str(i) for i in f.attrs["ids"]], [str(j) for j in f.attrs["joint_names"]]


def _rows(X: np.ndarray, ids: list[str], assign: dict[str, str], split: str) -> tuple[np.ndarray, list[str]]:
    sel = [k for k, i in enumerate(ids) if assign.get(i) == split]
    return X[sel], [ids[k] for k in sel]


def fit(ctx: StageContext, mc: dict[str, Any]) -> None:
    ds, model_name = ctx.vars["dataset"], ctx.vars["model"]
    aligned = ctx.inputs.get("aligned")
    if aligned is not None:  # the whole aligned tensor at once: its size, and the covariance's
        with h5py.File(aligned, "r") as f:
            n, t, j = f["X"].shape
        check_memory(ctx, f"MFPCA of {n} aligned motions ({t} samples x {j} joints)",
                     n * t * j * 8 * 4 + (t * j) ** 2 * 8 * 3)
    X, ids, joints = read_tensor(aligned, ds)
    assign = read_json(ctx.inputs["split"])["assignment"]
    Xtr, train_ids = _rows(X, ids, assign, "train")
    # every component is kept (the error curves need them); the headline number is the
    # threshold's (seed 004: K = 2 above 90 %) or the configured one
    model = MFPCA(method=mc["method"], variance_threshold=1.0, weights=mc["weights"]).fit(Xtr)
    ratio = model.explained_variance_ratio_
    k = n_for_variance(ratio, mc["variance_threshold"]) if mc["n_synergies"] == "auto" \
        else min(int(mc["n_synergies"]), ratio.shape[0])
    doc = model.to_json()
    save_model(ctx.out / "model.npz", "mfpca", mfpca_json=json.dumps(doc), n_synergies=k,
               n_joints=len(joints), features="aligned_motion", joint_names=np.array(joints),
               n_train_recordings=len(train_ids), units="rad")
    write_json(ctx.out / "model.json", {
        "format": "synpipe-mfpca/1", "dataset": ds, "model": model_name, "kind": "mfpca",
        "features": "aligned_motion", "joint_names": joints, "units": "rad", "n_synergies": k,
        "n_train_recordings": len(train_ids),
        "reconstruction": "x_j(t) = mean[j](t) + sum_k score_k * eigenfunctions[k][j](t); "
                          "score_k = sum_j weights[j] * integral (x_j - mean_j) eigenfunctions[k][j] dt "
                          "(trapezoid rule on t)",
        **doc})
    with create_h5(ctx.out / "coefficients.h5", track_order=True) as f:
        f.attrs["n_synergies"] = k
        grp = f.create_group("recordings", track_order=True)
        scores = model.transform(X, k)
        for i, rid in enumerate(ids):
            g = grp.create_group(rid)
            g.attrs["split"] = assign.get(rid, "")
            g.create_dataset("time", data=np.zeros(1), track_times=False)
            g.create_dataset("alpha", data=scores[i:i + 1], track_times=False)
    ctx.note(f"{k} functional components explain {100 * ratio[:k].sum():.1f} % "
             f"of the training variance ({len(train_ids)} aligned motions, {model.method})")


def matlab(m: dict[str, Any], z: Any) -> dict[str, Any]:
    """The MAT-file of the report.  Functional synergies have no posture matrix: a synergy is a
    motion of every joint over normalised time, so there is no ``S`` (n_joints x k) and no ``qm``;
    the mean motion and the eigenfunctions are given as arrays over (time, joint[, synergy])."""
    from synpipe.models._export import common_fields

    model = MFPCA.from_json(json.loads(str(z["mfpca_json"])))
    return {**common_fields(m, joint_names=[str(j) for j in np.asarray(z["joint_names"]).tolist()],
                            units=str(z["units"])),
            "t": model.t_, "mean_motion": model.mean_.T,
            "eigenfunctions": np.transpose(model.eigenfunctions_, (2, 1, 0)),
            "eigenvalues": model.eigenvalues_, "explained_variance_ratio": model.explained_variance_ratio_,
            "joint_weights": model.weights_, "method": model.method,
            "note": "multivariate functional PCA: no posture synergy matrix S (a synergy is a whole motion); "
                    "x = mean_motion + sum_k score(k) * eigenfunctions(:, :, k) (n_t x n_joints), "
                    "score(k) = sum_j joint_weights(j) * trapz(t, (x(:, j) - mean_motion(:, j)) .* "
                    "eigenfunctions(:, j, k))"}


def _weighted_sq(model: MFPCA, R: np.ndarray) -> float:
    q = trapezoid_weights(model.t_)
    return float(np.einsum("nji,j,i->", R * R, model.weights_, q))


def evaluate(ctx: StageContext, z: Any) -> None:
    ds, model_name = ctx.vars["dataset"], ctx.vars["model"]
    model = MFPCA.from_json(json.loads(str(z["mfpca_json"])))
    k_head, units = int(z["n_synergies"]), "rad"
    X, ids, joints = read_tensor(ctx.inputs.get("aligned"), ds)
    assign = read_json(ctx.inputs["split"])["assignment"]
    ratio = model.explained_variance_ratio_
    k_all = ratio.shape[0]
    rows: list[tuple[str, str, float, float]] = []
    cum = np.cumsum(ratio)
    for k in range(1, k_all + 1):
        rows.append(("train", "explained_variance_ratio", float(ratio[k - 1]), k))
        rows.append(("train", "cumulative_explained_variance", float(cum[k - 1]), k))
    for thr in (85, 90):
        rows.append(("train", f"n_synergies_for_{thr}pct", n_for_variance(ratio, thr / 100), np.nan))
    rows.append(("train", "n_recordings", int(z["n_train_recordings"]), np.nan))
    k_eval = min(k_all, model.eigenfunctions_.shape[0])
    example = None
    for split in ("val", "test"):
        Xs, sids = _rows(X, ids, assign, split)
        if not sids:
            continue
        sst = _weighted_sq(model, Xs - model.mean_[None])
        peak = float(np.max(np.abs(Xs)))
        prev = 0.0
        for k in range(1, k_eval + 1):
            R = Xs - model.inverse_transform(model.transform(Xs, k))
            m = float(np.mean(R ** 2))
            cev = 1.0 - _weighted_sq(model, R) / sst if sst > 0 else np.nan
            rows += [(split, "mse", m, k), (split, "error_pct", 100 * np.sqrt(m) / peak, k),
                     (split, "cumulative_explained_variance", cev, k),
                     (split, "explained_variance_ratio", cev - prev, k)]
            prev = cev
        for thr in (85, 90):
            cums = np.array([r[2] for r in rows
                             if r[0] == split and r[1] == "cumulative_explained_variance"])
            hit = np.flatnonzero(cums >= thr / 100 - 1e-12)
            first = float(hit[0] + 1) if hit.size else np.nan
            rows.append((split, f"n_synergies_for_{thr}pct", first, np.nan))
        rows.append((split, "n_recordings", len(sids), np.nan))
        if split == "test":
            rec = Xs[0]
            example = {"id": sids[0], "time": model.t_, "recorded": rec.T, "units": units,
                       "reconstructed": model.inverse_transform(model.transform(Xs[:1], k_head))[0].T,
                       "joint_names": np.array(joints), "n_synergies": k_head}
    if example is None:
        raise StageError(f"{ds}: expected test recordings to evaluate on, got none")
    df = metrics_frame(rows, dataset=ds, model=model_name, variant="aligned_motion", units=units,
                       k_head=k_head)
    df.to_parquet(ctx.out / "metrics.parquet", index=False)
    np.savez(ctx.out / "example.npz", **example)
    test = df[(df.split == "test") & (df.n_synergies == k_head)]
    err = test.loc[test.metric == "error_pct", "value"].iloc[0]
    ctx.note(f"test: {k_head} functional components, {err:.2f} % of the largest absolute value")


def generate(ctx: StageContext, z: Any, recs: list[Recording], gc: dict[str, Any], lo: np.ndarray,
             hi: np.ndarray) -> list[Generated]:
    """The motion from each test recording's first K scores, and new motions at +-2 SD of each score
    (seed 004, 2.5)."""
    model = MFPCA.from_json(json.loads(str(z["mfpca_json"])))
    k = int(z["n_synergies"])
    X, ids, _ = read_tensor(ctx.inputs.get("aligned"), ctx.vars["dataset"])
    by_id = {r.id: r for r in recs}
    dur = float(np.mean([r.time[-1] - r.time[0] for r in recs])) if recs else 1.0
    out: list[Generated] = []
    for i, rid in enumerate(ids):
        if rid not in by_id:
            continue
        x = model.inverse_transform(model.transform(X[i:i + 1], k))[0].T
        x, clipped = clip_to_limits(x, lo, hi)
        g = generated_recording(by_id[rid], f"{rid}_generated", x, dur, "mfpca_scores")
        out.append(Generated(g, X[i].T, int(clipped.sum())))
    if recs:
        template = recs[0]
        sd = np.sqrt(model.eigenvalues_[:k])
        for c in range(k):
            for sign, name in ((2.0, "plus"), (-2.0, "minus")):
                scores = np.zeros((1, k))
                scores[0, c] = sign * sd[c]
                x, clipped = clip_to_limits(model.inverse_transform(scores)[0].T, lo, hi)
                g = generated_recording(template, f"score{c + 1}_{name}2sd", x, dur, "mfpca_new")
                out.append(Generated(g, None, int(clipped.sum())))
    return out


def report(rc: ReportContext, dataset: str, models: list[dict[str, Any]]) -> None:
    """The report's figure of each MFPCA model: mean functions, the first functional principal
    components and the motion at ±2 SD of each score (seed 004, Fig. 6)."""
    from synpipe.report.figures import mfpca_figure, shown_note

    for m in models:
        rel, path = rc.figure(f"{dataset}_{m['model']}_components.png")
        shown = mfpca_figure(m, path, rc.colors, rc.dpi)
        rc.add(f"{m['model']}: mean functions and the first functional principal components, and the "
               "motion at ±2 SD of each score (seed 004, Fig. 6)"
               + shown_note(shown, list(m["joint_names"]), "joints",
                            "with the most variance in these components"), rel)
