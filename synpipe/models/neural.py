"""The neural synergy models' adapter (``kind: ae | vae | cvae | gplvm``, seeds 000 and 001).

The model is trained on the frames of the training split (posture, or posture + velocity),
like PCA; its torch state travels inside ``model.npz`` (``torch_state``, the bytes of the
``.pt`` file of :func:`synpipe.io.torch_models.save_torch_model`) and the report exports it as
``models/<dataset>.<model>.pt``,
which :func:`synpipe.io.torch_models.load_torch_model` reloads in one call.

The conditional VAE (seed 001) is conditioned on the grasp type (the recording's ``task``)
and the grasp size (:func:`grasp_size`: the thumb–index fingertip distance of the hand model,
else ``object_size_m`` from the recording's metadata).
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from synpipe.core.anthropometry import HAND_LENGTH_M
from synpipe.core.features import POSTURE, frames_from_recording, grasp_posture
from synpipe.core.hand_model import fingertips_from_glove_angles
from synpipe.engine.context import StageContext
from synpipe.errors import StageError
from synpipe.io.model_store import save_model
from synpipe.io.store import create_h5, frame_counts, read_recordings
from synpipe.joints import CYBERGLOVE_SENSORS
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
from synpipe.recording import Recording, Units
from synpipe.stages._common import check_memory, read_json, write_json

#: How a sweep runs its per-dimension trainings: ``map_dims(fn, dims)`` -> ``[fn(d) for d in dims]``.
DimMap = Callable[[Callable[[int], np.ndarray], list[int]], list[np.ndarray]]

if TYPE_CHECKING:
    from synpipe.core.gplvm import SynergyGPLVM
    from synpipe.core.vae import SynergyAE

    LatentModel = SynergyAE | SynergyGPLVM

#: the kinds trained as networks (torch, :mod:`synpipe.core.vae`); torch and gpytorch are imported
#: by the functions that train or load them, so the report's hooks here import neither
NETWORK_KINDS = ("ae", "vae", "cvae")


def network_class(kind: str) -> type[SynergyAE]:
    from synpipe.core.vae import SynergyAE, SynergyCVAE, SynergyVAE

    return {"ae": SynergyAE, "vae": SynergyVAE, "cvae": SynergyCVAE}[kind]


def new_model(kind: str, k: int, mc: dict[str, Any], epochs: int | None = None,
              progress: Any = None) -> LatentModel:
    """An untrained model of ``kind`` with the model section's settings."""
    n = mc["epochs"] if epochs is None else epochs
    if kind == "gplvm":
        from synpipe.core.gplvm import SynergyGPLVM

        return SynergyGPLVM(n_latent=k, epochs=n, seed=mc["seed"], progress=progress)
    return network_class(kind)(n_latent=k, hidden=tuple(mc["hidden"]), epochs=n, seed=mc["seed"],
                               progress=progress)


def hand_grasp_size(q: np.ndarray, joint_names: tuple[str, ...], units: Units,
                    meta: Mapping[str, Any]) -> float | None:
    """The thumb–index fingertip distance (m) of one posture by forward kinematics of the glove hand
    model (:mod:`synpipe.core.hand_model`, scaled by ``hand_length_m`` when the metadata has it);
    the 22 CyberGlove joints are picked by name (an ltaquet log has a 23rd).  None when they are
    not all there in rad (no hand model)."""
    names = list(joint_names)
    if units is not Units.RAD or not set(CYBERGLOVE_SENSORS) <= set(names):
        return None
    glove = np.asarray(q, dtype=np.float64)[[names.index(j) for j in CYBERGLOVE_SENSORS]]
    length = float(meta.get("hand_length_m", HAND_LENGTH_M))
    tips = fingertips_from_glove_angles(glove[None], hand_length_m=length)[0]
    return float(np.linalg.norm(tips[0] - tips[1]))


def grasp_size(r: Recording) -> float:
    """The grasp size of a recording, m (seed 001): :func:`hand_grasp_size` of its grasp posture
    (:func:`~synpipe.core.features.grasp_posture`) where the joints have a hand model, else
    ``object_size_m`` from the metadata."""
    q = grasp_posture(r.time, r.values, r.meta.get("segments"))
    size = None if q is None else hand_grasp_size(q, r.joint_names, r.units, r.meta)
    if size is not None:
        return size
    if "object_size_m" not in r.meta:
        raise StageError(f"{r.meta.get('source_file', r.id)}: expected object_size_m (the grasp size) in "
                         "the recording's metadata for a cvae (no hand model for its joints), got none")
    return float(r.meta["object_size_m"])


def conditions(recs: list[Recording], counts: list[int], categories: list[str]) -> np.ndarray:
    """The CVAE condition of every frame (``counts[i]`` of recording i): one-hot grasp type and
    grasp size (:func:`grasp_size`, seed 001)."""
    types, sizes = [], []
    for r, n in zip(recs, counts, strict=True):
        types += [str(r.meta.get("task", ""))] * n
        sizes += [grasp_size(r)] * n
    from synpipe.core.vae import condition_matrix

    return condition_matrix(types, np.array(sizes), categories)


def latent_rows(model: LatentModel, kind: str, X_train: np.ndarray, c_train: np.ndarray | None,
                categories: list[str], test: list[Recording], nj: int,
                ctx: StageContext) -> tuple[list[Row], np.ndarray]:
    """Smoothness of the latent space and regrasps through it (:mod:`synpipe.models._smoothness`)."""
    Z = model.transform(X_train, c_train)
    conds: list[np.ndarray | None] | None = None
    if c_train is not None:  # one condition per grasp type: its one-hot and its mean size
        k = len(categories)
        conds = [np.concatenate([np.eye(k)[i], [c_train[c_train[:, i] == 1, k:].mean()]])
                 for i in range(k) if np.any(c_train[:, i] == 1)]
    rows = smoothness_rows(model.inverse_transform, Z, nj, conds, neighbourhood=neighbourhood(ctx),
                           note=ctx.note)
    if is_grasp_dataset(test):
        finals = [(q, None if kind != "cvae" else conditions([r], [1], categories)[0])
                  for _, r, q in final_postures(test)]
        rows += regrasp_rows(model.transform, model.inverse_transform, finals, nj, Z.shape[1])
    return rows, decoded_grid(model.inverse_transform, Z, nj, None if conds is None else conds[0])


def _frames(recs: list[Recording], features: str) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """All frames, which are fully measured (the model needs finite inputs), frames per recording."""
    parts = [frames_from_recording(r, features) for r in recs]
    X = np.vstack(parts)
    return X, np.all(np.isfinite(X), axis=1), [p.shape[0] for p in parts]


def fit(ctx: StageContext, mc: dict[str, Any]) -> None:
    ds, model_name = ctx.vars["dataset"], ctx.vars["model"]
    assign = read_json(ctx.inputs["split"])["assignment"]
    train = [k for k, v in assign.items() if v == "train"]
    features = mc["features"]
    # all training frames at once: say how much memory that takes before reading them
    shapes = frame_counts(ctx.inputs["recordings"], train).values()
    width = 2 if features == "posture_velocity" else 1
    # the float64 frames, their measured copy and float32 tensors of them (x 3), the encodings
    need = sum(n * j * width for n, j in shapes) * 8 * 3 + 300_000_000  # + torch's own
    check_memory(ctx, f"{mc['kind']} training on {sum(n for n, _ in shapes):,} frames", need)
    recs = read_recordings(ctx.inputs["recordings"], train)
    X, ok, counts = _frames(recs, features)
    if mc["n_synergies"] == "auto":
        raise StageError(f"{ds}/{model_name}: expected a latent dimension (n_synergies) for a "
                         f"{mc['kind']}, got auto")
    k = int(mc["n_synergies"])
    categories = sorted({str(r.meta.get("task", "")) for r in recs})
    c = conditions(recs, counts, categories)[ok] if mc["kind"] == "cvae" else None
    with ctx.progress("training", mc["epochs"]) as step:
        def show(row: dict[str, float]) -> None:
            step("  ".join(f"{key} {v:.4g}" for key, v in row.items() if key != "epoch"))

        model = new_model(mc["kind"], k, mc, progress=show).fit(X[ok], c)
    buf = io.BytesIO()
    import torch

    torch.save(model.to_state(), buf)
    joints = list(recs[0].joint_names)
    save_model(ctx.out / "model.npz", mc["kind"], torch_state=np.frombuffer(buf.getvalue(), np.uint8),
               n_synergies=k, n_joints=len(joints), features=features, units=recs[0].units.value,
               n_train_recordings=len(recs), categories=np.array(categories),
               history=json.dumps({key: [float(v) for v in vals] for key, vals in model.history_.items()}))
    write_json(ctx.out / "model.json", {
        "format": "synpipe-neural-synergies/1", "dataset": ds, "model": model_name, "kind": mc["kind"],
        "features": features, "joint_names": joints, "units": recs[0].units.value, "n_synergies": k,
        "n_train_recordings": len(recs), "n_train_frames": int(ok.sum()),
        **_description(mc, k, model),
        "conditions": {"grasp_types": categories, "size": "thumb-index fingertip distance of the hand "
                       "model (glove joints), else object_size_m"} if mc["kind"] == "cvae" else None,
        "normalisation": {"mean": model.mean_.tolist(), "scale": model.scale_.tolist()},
        "weights": f"models/{ds}.{model_name}.pt (synpipe.io.torch_models.load_torch_model)",
        "loss_final": {key: float(vals[-1]) for key, vals in model.history_.items()},
        # a single latent size: no per-component ratios; kept for the common export keys
        "mean": model.mean_.tolist(), "explained_variance_ratio": [],
    })
    with create_h5(ctx.out / "coefficients.h5") as h:
        h.attrs["n_synergies"] = k
        h.create_dataset("latent_train", data=model.transform(X[ok], c), track_times=False)
    ctx.note(f"{mc['kind']} with {k} latent dimensions trained on {int(ok.sum())} frames "
             f"({mc['epochs']} epochs, final loss {model.history_['total'][-1]:.4g})")


def _description(mc: dict[str, Any], k: int, model: LatentModel) -> dict[str, Any]:
    """The architecture and training of the exported model, for its JSON description."""
    from synpipe.core.gplvm import SynergyGPLVM

    if isinstance(model, SynergyGPLVM):
        return {"architecture": {"model": "Bayesian GP-LVM (gpytorch)", "latent": k,
                                 "kernel": "scaled RBF, ARD", "inducing_points": model.n_inducing_,
                                 "likelihood": "Gaussian, a noise variance per feature"},
                "training": {"epochs": mc["epochs"], "seed": mc["seed"], "optimizer": f"Adam, lr {model.lr}",
                             "objective": "negative ELBO (variational latent points, SVI)",
                             "frames_kept": int(len(model.train_index_))}}
    return {"architecture": {"hidden": list(mc["hidden"]), "activation": "tanh", "latent": k,
                             "encoder": "Gaussian (mean, log std)" if mc["kind"] != "ae" else "deterministic",
                             "decoder": "Gaussian (mean; std from the RBF precision network, step 2)"},
            "training": {"epochs": mc["epochs"], "seed": mc["seed"], "optimizer": "Adam, lr 1e-3",
                         "kl_weight": "0 for the first half, then linearly to 1", "l1": 1e-7,
                         "grad_clip": 1.0}}


def latent_model(z: Any) -> LatentModel:
    """The trained model from ``model.npz`` (the bytes of its ``.pt`` file)."""
    import torch

    from synpipe.core.gplvm import STATE_FORMAT as GPLVM_FORMAT
    from synpipe.core.gplvm import SynergyGPLVM
    from synpipe.core.vae import SynergyAE

    state = torch.load(io.BytesIO(np.asarray(z["torch_state"]).tobytes()), weights_only=True)
    if state.get("format") == GPLVM_FORMAT:
        return SynergyGPLVM.from_state(state)
    return SynergyAE.from_state(state)


def evaluate(ctx: StageContext, z: Any) -> None:
    ds, model_name = ctx.vars["dataset"], ctx.vars["model"]
    model = latent_model(z)
    kind, k_head, nj = str(z["kind"]), int(z["n_synergies"]), int(z["n_joints"])
    features, units = str(z["features"]), str(z["units"])
    categories = [str(x) for x in z["categories"]]
    assign = read_json(ctx.inputs["split"])["assignment"]
    rows: list[Row] = []
    example: dict[str, Any] | None = None
    for split in ("train", "val", "test"):
        ids = sorted(k for k, v in assign.items() if v == split)
        if not ids:
            continue
        recs = read_recordings(ctx.inputs["recordings"], ids)
        X, ok, counts = _frames(recs, features)
        c = conditions(recs, counts, categories)[ok] if kind == "cvae" else None
        Xo = X[ok]
        Xh = model.reconstruct(Xo, c)
        Zs = (Xo - model.mean_) / model.scale_
        sse = float(np.sum(((Xh - Xo) / model.scale_) ** 2))
        sst = float(np.sum(Zs ** 2))  # about the model's (training) mean, as for PCA
        m = float(np.mean((Xh[:, :nj] - Xo[:, :nj]) ** 2))
        peak = float(np.max(np.abs(Xo[:, :nj])))
        rows += [(split, "cumulative_explained_variance", 1.0 - sse / sst if sst > 0 else np.nan, k_head),
                 (split, "n_recordings", len(ids), np.nan)]
        for thr in (85, 90):  # one latent size: not defined
            rows.append((split, f"n_synergies_for_{thr}pct", np.nan, np.nan))
        if split == "train":
            train_frames = (Xo, c)
        if split != "train":
            rows += [(split, "mse", m, k_head),
                     (split, "error_pct", 100 * np.sqrt(m) / peak, k_head),
                     (split, "n_frames", int(ok.sum()), np.nan)]
        if split == "test":
            rec = recs[0]
            Xr = frames_from_recording(rec, features)
            good = np.all(np.isfinite(Xr), axis=1)
            recon = np.full((Xr.shape[0], nj), np.nan)
            cr = conditions([rec], [Xr.shape[0]], categories)[good] if kind == "cvae" else None
            recon[good] = model.reconstruct(Xr[good], cr)[:, :nj]
            example = {"id": rec.id, "time": rec.time, "recorded": rec.measured, "units": units,
                       "reconstructed": recon, "joint_names": np.array(rec.joint_names),
                       "n_synergies": k_head}
    if example is None:
        raise StageError(f"{ds}: expected test recordings to evaluate on, got none")
    if features == POSTURE:
        test = read_recordings(ctx.inputs["recordings"], sorted(k for k, v in assign.items() if v == "test"))
        smooth, example["grid_postures"] = latent_rows(model, kind, *train_frames, categories, test, nj, ctx)
        rows += smooth
    df = metrics_frame(rows, dataset=ds, model=model_name, variant=features, units=units, k_head=k_head)
    df.to_parquet(ctx.out / "metrics.parquet", index=False)
    np.savez(ctx.out / "example.npz", **example)
    test = df[(df.split == "test") & (df.metric == "error_pct")]
    ctx.note(f"test: {kind} with {k_head} latent dimensions, {float(test.value.iloc[0]):.2f} % of the "
             "largest absolute value")



def generate(ctx: StageContext, z: Any, recs: list[Recording], gc: dict[str, Any], lo: np.ndarray,
             hi: np.ndarray) -> None:
    """ae / vae / gplvm: reconstruction, straight latent lines and geodesics between key
    configurations (seed 000, V-C); cvae: postures for the grasp type and size of every test grasp
    (seed 001).  Writes the stage's outputs itself (:mod:`synpipe.models._latent`)."""
    from synpipe.models._latent import generate_conditional, generate_latent

    model = latent_model(z)
    if str(z["kind"]) == "cvae":
        from synpipe.core.vae import SynergyCVAE

        assert isinstance(model, SynergyCVAE)
        generate_conditional(ctx, model, recs, [str(x) for x in z["categories"]], lo, hi)
    else:
        generate_latent(ctx, model, recs, gc, lo, hi, str(z["features"]))


def sweep_reconstruction(d: int, *, kind: str, hidden: tuple[int, ...], epochs: int, seed: int,
                         Xtr: np.ndarray, Xval: np.ndarray) -> np.ndarray:
    """The validation reconstruction of one model of the sweep, trained at latent dimension ``d``
    (a pure function: one task of the sweep's map)."""
    net = network_class(kind)(n_latent=d, hidden=hidden, epochs=epochs, seed=seed)
    out: np.ndarray = net.fit(Xtr).reconstruct(Xval)
    return out


def sweep(mc: dict[str, Any], Xtr: np.ndarray, Xval: np.ndarray, dims: list[int],
          map_dims: DimMap | None = None) -> tuple[list[np.ndarray], int | None]:
    """ae / vae: the validation reconstructions of a model trained per latent dimension of ``dims``
    (``sweep.epochs`` epochs each, default the model's), and those epochs.  The trainings are
    independent: ``map_dims(fn, dims)`` runs them (the stage's map: tasks on the cluster), else
    one after another here."""
    from functools import partial

    epochs = int(mc["sweep"]["epochs"] or mc["epochs"])
    fn = partial(sweep_reconstruction, kind=mc["kind"], hidden=tuple(mc["hidden"]), epochs=epochs,
                 seed=int(mc["seed"]), Xtr=Xtr, Xval=Xval)
    return (map_dims(fn, dims) if map_dims is not None else [fn(d) for d in dims]), epochs

def export(folder: Path, m: dict[str, Any], model_npz: Path) -> None:
    """The report's ``models/<dataset>.<model>.pt`` beside the JSON: the torch state, which
    :func:`synpipe.io.torch_models.load_torch_model` reloads."""
    from synpipe.io.model_store import load_model

    (folder / f"{m['dataset']}.{m['model']}.pt").write_bytes(
        np.asarray(load_model(model_npz)["torch_state"]).tobytes())


def matlab(m: dict[str, Any], z: Any) -> dict[str, Any]:
    """The MAT-file of the report.  The decoder is a network (or a GP), not a matrix: there is no
    ``S``; what is linear is the input normalisation, whose mean is the mean posture ``qm``."""
    from synpipe.models._export import common_fields

    nj = int(z["n_joints"])
    norm = m["normalisation"]
    mean, scale = (np.asarray(norm[k], dtype=np.float64) for k in ("mean", "scale"))
    names = [str(j) for j in m["joint_names"]]
    return {**common_fields(m, joint_names=names, units=str(z["units"])),
            "qm": mean[:nj], "features": str(z["features"]), "feature_mean": mean, "feature_scale": scale,
            "latent_dimension": int(z["n_synergies"]),
            # the CVAE's conditions (one-hot over these, then the size)
            "grasp_types": ([str(c) for c in np.asarray(z["categories"]).tolist()] or None)
            if m["kind"] == "cvae" else None,
            "weights_file": f"{m['dataset']}.{m['model']}.pt",
            "note": f"nonlinear synergies ({m['kind']}): the decoder from the {int(z['n_synergies'])} latent "
                    "coordinates to the joints is not a matrix, so there is no S; the trained model is "
                    f"{m['dataset']}.{m['model']}.pt (synpipe.load_model / "
                    "synpipe.io.torch_models.load_torch_model); inputs are normalised as "
                    "(x - feature_mean) ./ feature_scale"}


def report(rc: ReportContext, dataset: str, models: list[dict[str, Any]]) -> None:
    """The training losses per epoch of the dataset's AE / VAE / CVAE models, in one figure."""
    from synpipe.io.model_store import load_model
    from synpipe.report.latent_figures import loss_curves_figure

    histories = {m["model"]: json.loads(str(load_model(rc.arrays[f"fit:{dataset}/{m['model']}"])["history"]))
                 for m in models if m["kind"] in NETWORK_KINDS}
    if histories:
        rel, path = rc.figure(f"{dataset}_training.png")
        loss_curves_figure(histories, path, rc.colors, rc.dpi)
        rc.add("Training losses per epoch (first step; total = α·KLD + NLL + L1, α = 0 for the first half); "
               "each axis spans the epochs after the first 5 %, whose losses are orders of magnitude larger",
               rel)


def report_generated(rc: ReportContext, summary: dict[str, Any], ex: dict[str, Any]) -> dict[str, Any] | None:
    """``latent_paths``: the latent map with the paths and the σ-band motions (no common figure);
    ``cvae_postures``: the common figure, of generated postures against the final posture."""
    if summary["kind"] == "latent_paths":
        _motion_figures(rc, summary, ex)
        return None
    return {"caption": f"{summary['dataset']}/{summary['model']}: postures the CVAE generates for the grasp "
                       f"type and size of test grasp {ex['id']} (dashed, one per sample on the x axis) "
                       "against its final posture",
            "labels": ("final posture", "generated"), "xlabel": "sample (index)"}


def _motion_figures(rc: ReportContext, summary: dict[str, Any], ex: dict[str, Any]) -> None:
    """The latent map with the paths (seed 000, Figs. 5-6) and the σ-band trajectories (Fig. 3)."""
    from synpipe.report.figures import shown_note
    from synpipe.report.latent_figures import latent_map_figure, sigma_band_figure

    dataset, model = summary["dataset"], summary["model"]
    f = f"figures/{dataset}_{model}_latent_map.png"
    latent_map_figure(ex, rc.out / f, f"{dataset}/{model}: log volume of the Riemannian metric", rc.colors,
                      rc.dpi)
    rc.figs.append((f"{dataset}/{model}: log √det M(z) over the first two latent axes, the test trajectories "
                 f"(white), and the Euclidean and Riemannian paths between the key configurations of "
                 f"{ex['id']} (seed 000, Figs. 5-6)", f))
    f = f"figures/{dataset}_{model}_motions.png"
    cap = (f"{dataset}/{model}: test recording {ex['id']} ({ex['task']}), its reconstruction with ±2σ of "
           "the decoder, and the Euclidean and Riemannian motions between its key configurations "
           "(seed 000, Fig. 3)")
    shown = sigma_band_figure(ex, rc.out / f, f"{dataset}/{model}: test recording {ex['id']} ({ex['task']})",
                              rc.colors, rc.dpi)
    rc.figs.append((cap + shown_note(shown, [str(n) for n in ex["joint_names"]], "joints",
                                  "that move most in the demonstration"), f))
