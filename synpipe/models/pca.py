"""The ``pca`` kind: postural synergies (seeds 002-004), posture or posture + velocity.

Fitted out of core: each training recording's moments are a task, reduced in a tree (memory of
one recording plus d x d, equal to the PCA of the stacked frames); evaluated the same way on the
validation and test splits.  Generates the grasp path mean posture -> open hand -> grasp,
piecewise linear in the synergy coefficients (seed 004, 2.3).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.core.features import (
    POSTURE,
    POSTURE_VELOCITY,
    feature_names,
    feature_units,
    frames_from_recording,
    stack_frames,
)
from synpipe.core.generate import clip_to_limits, piecewise_linear
from synpipe.core.pca import (
    EXPORT_FORMAT,
    CurveSums,
    Moments,
    PosturalSynergies,
    n_for_variance,
    synergy_extremes,
    synergy_ranges,
)
from synpipe.engine.context import StageContext, raise_or_quarantine
from synpipe.errors import StageError
from synpipe.io.model_store import save_model
from synpipe.io.store import create_h5, iter_recordings, read_recordings
from synpipe.models._generated import Generated, generated_recording
from synpipe.models._metrics import Row, metrics_frame
from synpipe.models._report import ReportContext
from synpipe.models._smoothness import (
    decoded_grid,
    final_postures,
    is_grasp_dataset,
    neighbourhood,
    regrasp_rows,
    smoothness_rows,
)
from synpipe.recording import Recording
from synpipe.stages._common import read_json, read_limits, write_json


def write_coefficients(path: Path, model: PosturalSynergies, k: int, features: str,
                       assign: dict[str, str], recs: Iterable[Recording]) -> None:
    """Synergy coefficients α = Ê⁺(c − c̄) of every recording, for later stages.

    ``/recordings/<id>/alpha`` (n_frames, k) and ``time`` (n_frames,), with the
    recording's split as an attribute; frames with unmeasured values are NaN.
    """
    # model.transform, with the projection computed once instead of once per recording (and
    # without scikit-learn's input checks per recording: the frames come from our own store)
    proj = model.projection(k)
    with create_h5(path, track_order=True) as f:
        f.attrs["n_synergies"] = k
        grp = f.create_group("recordings", track_order=True)
        for rec in recs:
            g = grp.create_group(rec.id)
            g.attrs["split"] = assign[rec.id]
            g.create_dataset("time", data=rec.time, track_times=False)
            x = np.asarray(frames_from_recording(rec, features), dtype=np.float64)
            g.create_dataset("alpha", data=model.project(x, proj),
                             track_times=False)


def fit(ctx: StageContext, mc: dict[str, Any]) -> None:
    assign = read_json(ctx.inputs["split"])["assignment"]
    train_ids = [k for k, v in assign.items() if v == "train"]
    features = mc["features"]
    # out of core: the training recordings' moments as tasks (a few recordings each), reduced in
    # a tree; memory of a few recordings plus d x d however large the corpus (equal to the PCA of
    # the stacked frames)
    store = ctx.inputs["recordings"]
    chunks = _chunks(train_ids)
    parts, failures = ctx.map(recordings_moments, [(store, ids, features) for ids in chunks],
                              desc="moments", labels=[f"{c[0]} .. {c[-1]}" for c in chunks], light=True)
    raise_or_quarantine(failures, "fail")
    moments = Moments.reduce([m for ms in parts if ms is not None for m in ms])
    first = next(iter_recordings(store, train_ids[:1]))
    units = first.units.value
    model = PosturalSynergies(standardize=mc["standardize"]).fit_moments(moments)
    n_unmeasured, n_frames = moments.n_unmeasured, moments.n
    if mc["n_synergies"] == "auto":
        k = n_for_variance(model.explained_variance_ratio_, mc["variance_threshold"])
    else:
        k = min(int(mc["n_synergies"]), model.components_.shape[0])
        if k < int(mc["n_synergies"]):
            ctx.note(f"n_synergies {mc['n_synergies']} asked for, but there are only {k} "
                     "features: using all of them")
    joints = list(first.joint_names)
    nj = len(joints)
    lo, hi = read_limits(ctx.inputs["limits"], joints)
    # min / max configuration (seed 003, 3.2), on the posture part of each synergy
    post = model.posture_basis(k, nj)
    ranges = synergy_ranges(model.mean_[:nj], post, lo, hi)
    lo_conf, hi_conf = synergy_extremes(model.mean_[:nj], post, ranges)
    names = feature_names(joints, features)
    save_model(ctx.out / "model.npz", "pca", mean=model.mean_, scale=model.scale_,
               components=model.components_, explained_variance=model.explained_variance_,
               explained_variance_ratio=model.explained_variance_ratio_, n_synergies=k,
               n_joints=nj, features=features, feature_names=np.array(names),
               synergy_ranges=ranges, limits_lo=lo, limits_hi=hi,
               n_train_frames=n_frames, n_train_recordings=len(train_ids), units=units)
    minmax = [{"synergy": i + 1, "alpha_min": float(a), "alpha_max": float(b),
               "min_configuration": lo_conf[i].tolist(), "max_configuration": hi_conf[i].tolist()}
              for i, (a, b) in enumerate(ranges)]  # non-finite values are written as null
    write_json(ctx.out / "model.json", {
        "format": EXPORT_FORMAT,
        "dataset": ctx.vars["dataset"],
        "model": ctx.vars["model"],
        "kind": "pca",
        "features": features,
        "joint_names": names,
        "units": {"mean": feature_units(joints, features, units),
                  "scale": feature_units(joints, features, units),
                  "components": "dimensionless (orthonormal rows, in units of scale)"},
        "n_synergies": k,
        "mean": model.mean_.tolist(),
        "scale": model.scale_.tolist(),
        "components": model.components_[:k].tolist(),
        "explained_variance_ratio": model.explained_variance_ratio_.tolist(),
        "explained_variance": model.explained_variance_.tolist(),
        "reconstruction": "x = mean + scale * (components^T @ alpha); "
                          "alpha = components @ ((x - mean) / scale)  (rows orthonormal)",
        "synergy_ranges": minmax,
        "n_train_recordings": len(train_ids),
        "n_train_frames": int(n_frames),
        "velocity_included": features == POSTURE_VELOCITY,
    })
    if n_unmeasured:
        ctx.note(f"{n_unmeasured} training frame(s) with unmeasured values (NaN) left out")
    write_coefficients(ctx.out / "coefficients.h5", model, k, features, assign,
                       iter_recordings(ctx.inputs["recordings"], list(assign), meta=False))
    ctx.note(f"{k} synergies explain {100 * model.explained_variance_ratio_[:k].sum():.1f} % "
             f"of the training variance ({n_frames} frames)")


#: training recordings per moments task: one per task cost ~2.5 ms each to open the store and
#: find its rows (0.7 CPU-s of a fit on the 294 training recordings of the full bimanual corpus);
#: a run of neighbours is read at once (:func:`synpipe.io.store.iter_recordings`)
MOMENT_CHUNK = 16


def _chunks(ids: list[str]) -> list[tuple[str, ...]]:
    """``ids`` in runs of at most :data:`MOMENT_CHUNK`, in order (one task each)."""
    return [tuple(ids[i:i + MOMENT_CHUNK]) for i in range(0, len(ids), MOMENT_CHUNK)]


def recordings_moments(item: tuple[Path, tuple[str, ...], str]) -> list[Moments]:
    """The PCA moments of each named recording's feature frames (a task: reads only those
    recordings); one per recording, reduced by the caller as if each had been a task."""
    store, ids, features = item
    return [Moments.of(frames_from_recording(rec, features))
            for rec in iter_recordings(store, list(ids), meta=False)]


def model_from_npz(z: Any) -> PosturalSynergies:
    return PosturalSynergies.from_arrays(
        mean=z["mean"], scale=z["scale"], components=z["components"],
        explained_variance=z["explained_variance"],
        explained_variance_ratio=z["explained_variance_ratio"])


def error_rows(model: PosturalSynergies, curve: dict[str, np.ndarray],
               split: str) -> list[tuple[str, str, float, int]]:
    """(split, metric, value, k) for reconstructions with k = 1..n synergies (the curve's keys are
    the metrics' names)."""
    return [(split, key, float(values[k]), k + 1)
            for k in range(model.components_.shape[0]) for key, values in curve.items()]


def latent_rows(model: PosturalSynergies, k: int, nj: int, assign: dict[str, str],
                ctx: StageContext) -> tuple[list[Row], np.ndarray]:
    """Smoothness of the k-synergy space and regrasps through it (:mod:`synpipe.models._smoothness`)."""
    train = read_recordings(ctx.inputs["recordings"], sorted(i for i, v in assign.items() if v == "train"))
    X = stack_frames(train, POSTURE)
    Z = model.transform(X[np.all(np.isfinite(X), axis=1)], k)

    def decode(A: np.ndarray, c: np.ndarray | None) -> np.ndarray:
        return model.inverse_transform(A)

    def encode(Q: np.ndarray, c: np.ndarray | None) -> np.ndarray:
        return model.transform(Q, k)

    # the decoder is affine: S and V in closed form (V = 0), not by decoding a 4^10 grid at d = 10
    linear = model.components_[:k] * model.scale_
    rows = smoothness_rows(decode, Z, nj, neighbourhood=neighbourhood(ctx), note=ctx.note, linear=linear)
    test = read_recordings(ctx.inputs["recordings"], sorted(i for i, v in assign.items() if v == "test"))
    if is_grasp_dataset(test):
        rows += regrasp_rows(encode, decode, [(q, None) for _, _, q in final_postures(test)], nj, k)
    return rows, decoded_grid(decode, Z, nj)


def recordings_curve_sums(item: tuple[Any, tuple[str, ...], str, PosturalSynergies, int]) -> list[CurveSums]:
    """The reconstruction-error sums of each named recording's measured frames (a task of
    :data:`MOMENT_CHUNK` recordings at most); added up by the caller, one per recording."""
    store, ids, features, model, nj = item
    out = []
    for rec in iter_recordings(store, list(ids), meta=False):
        X = frames_from_recording(rec, features)
        out.append(CurveSums.of(model, X[np.isfinite(X).all(axis=1)], nj))
    return out


def evaluate(ctx: StageContext, z: Any) -> None:
    dataset, model_name = ctx.vars["dataset"], ctx.vars["model"]
    model = model_from_npz(z)
    k_head = int(z["n_synergies"])
    nj = int(z["n_joints"])
    features = str(z["features"])
    n_train = int(z["n_train_recordings"])
    units = str(z["units"])
    assign = read_json(ctx.inputs["split"])["assignment"]
    rows: list[Row] = []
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
        # streamed: the recordings' error sums as tasks of a few recordings, added up (memory of a
        # few recordings)
        store = ctx.inputs["recordings"]
        chunks = _chunks(ids)
        parts, failures = ctx.map(recordings_curve_sums, [(store, c, features, model, nj) for c in chunks],
                                  desc=f"{split} errors", labels=[f"{c[0]} .. {c[-1]}" for c in chunks],
                                  light=True)
        raise_or_quarantine(failures, "fail")
        sums = [p for ps in parts if ps is not None for p in ps]
        total = sums[0]
        for p in sums[1:]:
            total = total + p
        ev_rows = error_rows(model, total.curve(), split)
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
    err = test.loc[test.metric == "error_pct", "value"].iloc[0]
    m2 = test.loc[test.metric == "mse", "value"].iloc[0]
    ctx.note(f"test: {k_head} synergies, MSE {m2:.5g} {units}², {err:.2f} % of the largest "
             "absolute value")


def generate(ctx: StageContext, z: Any, recs: list[Recording], gc: dict[str, Any], lo: np.ndarray,
             hi: np.ndarray) -> list[Generated]:
    if str(z["features"]) not in ("posture", "posture_velocity"):
        raise StageError(f"{ctx.vars['dataset']}/{ctx.vars['model']}: expected a posture model, "
                         f"got {z['features']}")
    return _grasps(z, recs, gc["frames"], lo, hi)


def _grasps(z: Any, recs: list[Recording], frames: int, lo: np.ndarray, hi: np.ndarray) -> list[Generated]:
    model = model_from_npz(z)
    k, nj = int(z["n_synergies"]), int(z["n_joints"])
    mean, basis = model.mean_[:nj], model.posture_basis(k, nj)
    out: list[Generated] = []
    for r in recs:
        if "manipulation" in r.meta:  # not a grasp from the open hand
            continue
        v = r.values[np.all(np.isfinite(r.values), axis=1)]
        if v.shape[0] < 2:
            continue
        feats = np.zeros((2, model.mean_.shape[0]))
        feats[:, :nj] = v[[0, -1]]
        feats[:, nj:] = model.mean_[nj:]  # velocities at their mean: only the posture matters
        a_open, a_grasp = model.transform(feats, k)
        path = piecewise_linear(np.stack([np.zeros(k), a_open, a_grasp]), frames)
        x, clipped = clip_to_limits(mean + path @ basis, lo, hi)
        dur = float(r.time[-1] - r.time[0])
        g = generated_recording(r, f"{r.id}_generated", x, 2 * dur, "grasp_path")
        # compared with the demonstration (open hand -> grasp): the path's second half
        out.append(Generated(g, v, int(clipped.sum()), compare_from=(g.n_frames - 1) // 2,
                             span_s=float(g.time[-1]) / 2.0))
    return out


def sweep(mc: dict[str, Any], Xtr: np.ndarray, Xval: np.ndarray, dims: list[int],
          map_dims: Any = None) -> tuple[list[np.ndarray], int | None]:
    """The validation reconstructions with the first d components, for every d of ``dims`` (one fit:
    the first d components of a PCA are the d-dimensional PCA, so there is nothing to map over
    and ``map_dims`` is not used), and no training epochs."""
    pca = PosturalSynergies(standardize=mc["standardize"]).fit(Xtr)
    return [pca.reconstruct(Xval, d) for d in dims], None


def matlab(m: dict[str, Any], z: Any) -> dict[str, Any]:
    """The MAT-file of the report (SynGrasp's ``S``, ``qm``): :func:`synpipe.models._export.pca_fields`."""
    from synpipe.models._export import pca_fields

    return pca_fields(m, z)


def report(rc: ReportContext, dataset: str, models: list[dict[str, Any]]) -> None:
    """The report's figures of the dataset's first posture PCA model: a test recording recorded and
    reconstructed, and the first synergies as joint-angle changes."""
    from synpipe.report.figures import shown_note, synergy_bars_figure, trajectory_figure

    for m in [m for m in models if m["features"] == "posture"][:1]:
        ex = rc.example(f"{dataset}/{m['model']}")
        rel, path = rc.figure(f"{dataset}_trajectories.png")
        cap = (f"Test recording {ex['id']}: recorded and reconstructed from {int(ex['n_synergies'])} "
               f"synergies ({m['model']})")
        shown = trajectory_figure(ex, path, cap, rc.colors, rc.dpi)
        rc.add(cap + shown_note(shown, [str(n) for n in ex["joint_names"]]), rel)
        rel, path = rc.figure(f"{dataset}_synergies.png")
        synergy_bars_figure(m, path, rc.colors, rc.dpi)
        rc.add("The first synergies as joint-angle changes", rel)
