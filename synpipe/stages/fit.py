"""fit: a synergy model on the training split of a dataset."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from synpipe.core.features import (
    POSTURE_VELOCITY,
    feature_names,
    feature_units,
    frames_from_recording,
)
from synpipe.core.pca import Moments, PosturalSynergies, n_for_variance, synergy_extremes, synergy_ranges
from synpipe.engine.context import StageContext, raise_or_quarantine
from synpipe.io.store import create_h5, iter_recordings
from synpipe.recording import Recording
from synpipe.stages._common import read_json, read_limits, section, write_json
from synpipe.stages._functional import fit_mfpca
from synpipe.stages._manipulation import fit_manipulation


def write_coefficients(path: Path, model: PosturalSynergies, k: int, features: str,
                       assign: dict[str, str], recs: Iterable[Recording]) -> None:
    """Synergy coefficients α = Ê⁺(c − c̄) of every recording, for later stages.

    ``/recordings/<id>/alpha`` (n_frames, k) and ``time`` (n_frames,), with the
    recording's split as an attribute; frames with unmeasured values are NaN.
    """
    with create_h5(path, track_order=True) as f:
        f.attrs["n_synergies"] = k
        grp = f.create_group("recordings", track_order=True)
        for rec in recs:
            g = grp.create_group(rec.id)
            g.attrs["split"] = assign[rec.id]
            g.create_dataset("time", data=rec.time, track_times=False)
            g.create_dataset("alpha", data=model.transform(frames_from_recording(rec, features), k),
                             track_times=False)


def run(ctx: StageContext) -> None:
    mc = section(ctx.params, f"datasets.{ctx.vars['dataset']}.models.{ctx.vars['model']}.")
    if mc["kind"] == "mfpca":
        return fit_mfpca(ctx, mc)
    if mc["kind"] == "manipulation":
        return fit_manipulation(ctx, mc)
    if mc["kind"] == "vmp":
        from synpipe.stages._primitives import fit_vmp

        return fit_vmp(ctx, mc)
    if mc["kind"] in ("ae", "vae", "cvae", "gplvm"):
        from synpipe.stages._neural import fit_neural  # torch only where a model needs it

        return fit_neural(ctx, mc)
    assign = read_json(ctx.inputs["split"])["assignment"]
    train_ids = [k for k, v in assign.items() if v == "train"]
    features = mc["features"]
    # out of core: each training recording's moments as a task, reduced in a tree; memory of one
    # recording plus d x d however large the corpus (equal to the PCA of the stacked frames)
    store = ctx.inputs["recordings"]
    parts, failures = ctx.map(recording_moments, [(store, rid, features) for rid in train_ids],
                              desc="moments", labels=train_ids, light=True)
    raise_or_quarantine(failures, "fail")
    moments = Moments.reduce([m for m in parts if m is not None])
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
    np.savez(ctx.out / "model.npz", mean=model.mean_, scale=model.scale_,
             components=model.components_, explained_variance=model.explained_variance_,
             explained_variance_ratio=model.explained_variance_ratio_, n_synergies=k,
             n_joints=nj, features=features, feature_names=np.array(names),
             synergy_ranges=ranges, limits_lo=lo, limits_hi=hi,
             n_train_frames=n_frames, n_train_recordings=len(train_ids), units=units)
    minmax = [{"synergy": i + 1, "alpha_min": float(a), "alpha_max": float(b),
               "min_configuration": lo_conf[i].tolist(), "max_configuration": hi_conf[i].tolist()}
              for i, (a, b) in enumerate(ranges)]  # non-finite values are written as null
    write_json(ctx.out / "model.json", {
        "format": "synpipe-synergies/1",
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


def recording_moments(item: tuple[Path, str, str]) -> Moments:
    """The PCA moments of one recording's feature frames (a task: reads only that recording)."""
    store, rid, features = item
    rec = next(iter_recordings(store, [rid], meta=False))
    return Moments.of(frames_from_recording(rec, features))
