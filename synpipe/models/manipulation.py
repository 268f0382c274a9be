"""fit / evaluate for manipulation synergies (``kind: manipulation``, seed 003 3.3, eqs. 5-10).

The grasp set and the manipulation set come from the dataset's recordings:

- a grasp recording (no ``manipulation`` in its metadata) gives its last frame, the grasp;
- an in-hand manipulation recording (``manipulation`` and ``manipulation_start_s``, see the
  Kinect hand CSV) gives the frame where the manipulation starts, its reference grasp
  ``c_i0``, and every later frame, the manipulation configurations ``c_ij``.

Fitted on the training split; the four curves of seed 003 Figs. 3 and 4 are computed on the
training sets, as the paper does (in-sample), and the extended basis is also evaluated on
the validation and test splits.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from synpipe.core.generate import clip_to_limits, piecewise_linear
from synpipe.core.manipulation import ManipulationSynergies, error_curves, fit_manipulation_synergies
from synpipe.core.pca import PosturalSynergies, n_for_variance
from synpipe.engine.context import StageContext
from synpipe.errors import StageError
from synpipe.io.model_store import save_model
from synpipe.io.store import create_h5, read_recordings
from synpipe.models._generated import Generated, generated_recording
from synpipe.models._metrics import Row, metrics_frame
from synpipe.models._report import ReportContext
from synpipe.recording import Recording
from synpipe.stages._common import read_json, write_json

#: The curves of seed 003 Figs. 3 and 4 (keys of :func:`error_curves`).
CURVES = ("grasp_on_grasps", "grasp_on_manipulation", "recomputed", "extended")


def grasp_and_manipulation_sets(recs: list[Recording]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(grasps (n_g, d), manipulations (n_m, d), reference (n_m,)) from recordings."""
    grasps: list[np.ndarray] = []
    manip: list[np.ndarray] = []
    ref: list[int] = []
    for r in recs:
        v = np.asarray(r.values, dtype=np.float64)
        ok = np.all(np.isfinite(v), axis=1)
        if "manipulation" not in r.meta:
            if ok.any():
                grasps.append(v[np.flatnonzero(ok)[-1]])
            continue
        start = float(r.meta.get("manipulation_start_s", np.nan))
        if not np.isfinite(start):
            raise StageError(f"{r.meta.get('source_file', r.id)}: expected manipulation_start_s with "
                             f"the manipulation {r.meta['manipulation']!r}, got none")
        k0 = int(np.searchsorted(r.time, start - 1e-9))
        if k0 >= r.n_frames - 1 or not ok[k0]:
            raise StageError(f"{r.meta.get('source_file', r.id)}: expected measured frames from "
                             f"manipulation_start_s = {start:g} s on, got none")
        grasps.append(v[k0])
        later = np.flatnonzero(ok[k0 + 1:]) + k0 + 1
        manip.extend(v[later])
        ref.extend([len(grasps) - 1] * later.size)
    if not grasps or not manip:
        raise StageError(f"expected grasp and in-hand manipulation recordings, got {len(grasps)} grasp "
                         f"posture(s) and {len(manip)} manipulation configuration(s)")
    return np.array(grasps), np.array(manip), np.array(ref, dtype=np.intp)


def _split_recordings(ctx: StageContext, split: str) -> list[Recording]:
    assign = read_json(ctx.inputs["split"])["assignment"]
    ids = sorted(k for k, v in assign.items() if v == split)
    return read_recordings(ctx.inputs["recordings"], ids) if ids else []


def fit(ctx: StageContext, mc: dict[str, Any]) -> None:
    ds, model_name = ctx.vars["dataset"], ctx.vars["model"]
    recs = _split_recordings(ctx, "train")
    C, M, ref = grasp_and_manipulation_sets(recs)
    joints = list(recs[0].joint_names)
    if mc["n_synergies"] == "auto":
        ratio = PosturalSynergies().fit(C).explained_variance_ratio_
        n_grasp = n_for_variance(ratio, mc["variance_threshold"])
    else:
        n_grasp = int(mc["n_synergies"])
    model = fit_manipulation_synergies(C, M, ref, n_grasp=n_grasp, n_manip=mc["n_manipulation"])
    curves = error_curves(C, M, ref, n_grasp=n_grasp)
    doc = model.to_json()
    k = n_grasp + mc["n_manipulation"]
    save_model(ctx.out / "model.npz", "manipulation", model_json=json.dumps(doc), n_synergies=k,
               n_grasp=n_grasp, n_joints=len(joints), joint_names=np.array(joints),
               curves_json=json.dumps({key: np.asarray(v).tolist() for key, v in curves.items()}),
               n_train_recordings=len(recs), n_grasps=C.shape[0], n_manipulations=M.shape[0],
               units=recs[0].units.value)
    write_json(ctx.out / "model.json", {
        "format": "synpipe-manipulation-synergies/1", "dataset": ds, "model": model_name,
        "kind": "manipulation", "features": "grasp_manipulation", "joint_names": joints,
        "units": recs[0].units.value, "n_synergies": k, "n_grasp_synergies": n_grasp,
        "n_manipulation_synergies": mc["n_manipulation"], "n_train_recordings": len(recs),
        "n_grasps": int(C.shape[0]), "n_manipulation_configurations": int(M.shape[0]),
        # of the grasp and manipulation sets about the grasp mean, per column of E_ext (eq. 8)
        "explained_variance_ratio": np.diff(np.concatenate(
            [[0.0], 1.0 - np.asarray(curves["extended_normalised"])[:k]])).tolist(),
        "reconstruction": "c = mean + E alpha (grasps, eq. 4); c_ij = mean + E alpha_i0 + W beta "
                          "(eq. 9), beta = W^+ (c_ij - c_hat_i0) (eq. 10); E_ext = [E W] (eq. 8)",
        **doc})
    with create_h5(ctx.out / "coefficients.h5", track_order=True) as f:
        # the grasp coefficients alpha (eq. 5) and manipulation coefficients beta (eq. 10)
        f.attrs["n_synergies"] = k
        f.create_dataset("alpha", data=model.alpha(C), track_times=False)
        f.create_dataset("beta", data=model.beta(M, C[ref]), track_times=False)
        f.create_dataset("reference", data=ref, track_times=False)
    ctx.note(f"{n_grasp} grasp + {mc['n_manipulation']} manipulation synergies from {C.shape[0]} grasps "
             f"and {M.shape[0]} manipulation configurations")


def matlab(m: dict[str, Any], z: Any) -> dict[str, Any]:
    """The MAT-file of the report: ``S = [E W]`` (seed 003 eq. 8, grasp synergies then
    manipulation synergies, as columns) about the grasp mean ``qm``, and ``E`` and ``W`` apart."""
    from synpipe.models._export import common_fields

    model = ManipulationSynergies.from_json(json.loads(str(z["model_json"])))
    return {**common_fields(m, joint_names=[str(j) for j in np.asarray(z["joint_names"]).tolist()],
                            units=str(z["units"])),
            "S": np.hstack([model.E, model.W]), "qm": model.mean, "E": model.E, "W": model.W,
            "n_grasp_synergies": int(model.E.shape[1]), "n_manipulation_synergies": int(model.W.shape[1]),
            "grasp_variance_ratio": model.grasp_variance_ratio,
            "manipulation_variance_ratio": model.manip_variance_ratio,
            "explained_variance_ratio": np.asarray(m.get("explained_variance_ratio", []), dtype=np.float64),
            "reconstruction": "grasp: q = qm + E * a (eq. 4); manipulation: q = qm + E * a0 + W * b "
                              "(eq. 9), b = pinv(W) * (q - qm - E * a0) (eq. 10); S = [E W]"}


def evaluate(ctx: StageContext, z: Any) -> None:
    ds, model_name = ctx.vars["dataset"], ctx.vars["model"]
    model = ManipulationSynergies.from_json(json.loads(str(z["model_json"])))
    curves = {k: np.asarray(v) for k, v in json.loads(str(z["curves_json"])).items()}
    k_head, n_grasp, units = int(z["n_synergies"]), int(z["n_grasp"]), str(z["units"])
    rows: list[Row] = []
    ks = curves["n_synergies"].astype(int)
    for key in CURVES:
        for k, a, nrm in zip(ks, curves[key], curves[f"{key}_normalised"], strict=True):
            rows.append(("train", "sq_error", float(a), int(k), {"method": key}))
            rows.append(("train", "sq_error_normalised", float(nrm), int(k), {"method": key}))
    # the extended basis as the model's synergies: explained variance of the training sets
    ext = 1.0 - curves["extended_normalised"]
    for k, v in zip(ks, ext, strict=True):
        rows.append(("train", "cumulative_explained_variance", float(v), int(k)))
    for thr in (85, 90):
        hit = np.flatnonzero(ext >= thr / 100 - 1e-12)
        rows.append(("train", f"n_synergies_for_{thr}pct", float(ks[hit[0]]) if hit.size else np.nan, np.nan))
    rows.append(("train", "n_recordings", int(z["n_train_recordings"]), np.nan))
    example = None
    for split in ("val", "test"):
        recs = _split_recordings(ctx, split)
        if not recs:
            continue
        C, M, _ = grasp_and_manipulation_sets(recs)
        X = np.vstack([C, M])
        sst = float(np.sum((X - model.mean) ** 2))
        peak = float(np.max(np.abs(X)))
        for k in range(1, model.E_ext.shape[1] + 1):
            R = X - model.project(X, k)
            m = float(np.mean(R ** 2))
            rows += [(split, "mse", m, k), (split, "error_pct", 100 * np.sqrt(m) / peak, k),
                     (split, "cumulative_explained_variance", 1.0 - float(np.sum(R ** 2)) / sst, k)]
        rows.append((split, "n_recordings", len(recs), np.nan))
        if split == "test":
            rec = next((r for r in recs if "manipulation" in r.meta), recs[0])
            v = np.where(np.isfinite(rec.values), rec.values, np.nan)
            good = np.all(np.isfinite(v), axis=1)
            recon = np.full_like(v, np.nan)
            recon[good] = model.project(v[good], k_head)
            example = {"id": rec.id, "time": rec.time, "recorded": v, "units": units,
                       "reconstructed": recon, "joint_names": np.array(rec.joint_names),
                       "n_synergies": k_head}
    if example is None:
        raise StageError(f"{ds}: expected test recordings to evaluate on, got none")
    df = metrics_frame(rows, dataset=ds, model=model_name, variant=f"{n_grasp}_grasp_synergies", units=units,
                       k_head=k_head)
    df.to_parquet(ctx.out / "metrics.parquet", index=False)
    np.savez(ctx.out / "example.npz", **example)  # type: ignore[arg-type]
    test = df[(df.split == "test") & (df.n_synergies == k_head) & (df.metric == "error_pct")]
    ctx.note(f"test: extended basis of {k_head} synergies, {float(test.value.iloc[0]):.2f} % of the "
             "largest absolute value")


def generate(ctx: StageContext, z: Any, recs: list[Recording], gc: dict[str, Any], lo: np.ndarray,
             hi: np.ndarray) -> list[Generated]:
    """The reference grasp -> each boundary configuration of the manipulation and back, linear in
    the extended basis (seed 003)."""
    frames = gc["frames"]
    model = ManipulationSynergies.from_json(json.loads(str(z["model_json"])))
    out: list[Generated] = []
    for r in recs:
        if "manipulation" not in r.meta:
            continue
        C, M, _ = grasp_and_manipulation_sets([r])
        c0 = C[0]
        beta = model.beta(M, c0)
        d = int(np.argmax(beta.var(axis=0)))
        j_hi, j_lo = int(np.argmax(beta[:, d])), int(np.argmin(beta[:, d]))
        order = (j_hi, j_lo) if j_hi < j_lo else (j_lo, j_hi)
        zero = np.zeros(beta.shape[1])
        path = piecewise_linear(np.stack([zero, beta[order[0]], zero, beta[order[1]], zero]), frames)
        alpha0 = model.alpha(c0[None])[0]
        x, clipped = clip_to_limits(model.mean + model.E @ alpha0 + path @ model.W.T, lo, hi)
        start = float(r.meta["manipulation_start_s"])
        dur = float(r.time[-1] - start)
        out.append(Generated(generated_recording(r, f"{r.id}_generated", x, dur, "manipulation_path"), M,
                             int(clipped.sum())))
    return out


def report(rc: ReportContext, dataset: str, models: list[dict[str, Any]]) -> None:
    """The report's figure of each manipulation model: square error against the number of synergies
    (seed 003, Figs. 3 and 4)."""
    from synpipe.report.figures import manipulation_figure

    for m in models:
        rel, path = rc.figure(f"{dataset}_{m['model']}_curves.png")
        manipulation_figure(rc.metrics, dataset, m["model"], path, rc.colors, rc.dpi)
        rc.add(f"{m['model']}: square error against the number of synergies (seed 003, Figs. 3 and 4)", rel)
