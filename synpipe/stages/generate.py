"""generate: motions made in synergy space, written as ordinary recordings (seeds 003, 004).

Per fitted model with a ``generate`` section, for every test recording that has one:

- ``pca``: the grasp path mean posture -> open hand (first frame) -> grasp (last frame),
  piecewise linear in the synergy coefficients (seed 004, 2.3);
- ``manipulation``: the reference grasp -> each boundary configuration of the manipulation
  and back, linear in the extended basis (seed 003);
- ``mfpca``: the motion from the recording's first K scores, and new motions at +-2 SD of
  each score (seed 004, 2.5);
- ``ae`` / ``vae`` / ``gplvm``: reconstruction, straight latent lines and geodesics between the key
  configurations of segmented demonstrations (seed 000, V-C; :mod:`synpipe.stages._latent`);
- ``cvae``: postures for the grasp type and size of every test grasp (seed 001).

Generated postures are clipped to the joint limits (the frames that needed it are counted);
where a human demonstration exists the generated motion is compared with it (MSE, and the
error in % of the demonstration's largest absolute value, after resampling to its length).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from synpipe.core.align import resample
from synpipe.core.generate import clip_to_limits, piecewise_linear
from synpipe.core.manipulation import ManipulationSynergies
from synpipe.core.mfpca import MFPCA
from synpipe.engine.context import StageContext
from synpipe.errors import StageError
from synpipe.io.store import read_recordings, write_recordings
from synpipe.recording import Recording, Units
from synpipe.stages._common import read_json, read_limits, write_json
from synpipe.stages._functional import read_tensor
from synpipe.stages._manipulation import grasp_and_manipulation_sets
from synpipe.stages.evaluate import model_from_npz

Generated = tuple[Recording, np.ndarray | None, int]  # (recording, demonstration or None, clipped)


def _limits(ctx: StageContext, joints: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    return read_limits(ctx.inputs["limits"], joints)


def _rec(src: Recording, rid: str, values: np.ndarray, duration: float, kind: str) -> Recording:
    meta = {k: v for k, v in src.meta.items() if isinstance(v, (str, int, float, bool))}
    meta.update({"source_recording": src.id, "generated": kind})
    return Recording(id=rid, joint_names=src.joint_names, time=np.linspace(0.0, duration, values.shape[0]),
                     values=values, units=src.units, meta=meta)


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
        out.append((_rec(r, f"{r.id}_generated", x, 2 * dur, "grasp_path"), v, int(clipped.sum())))
    return out


def _manipulations(z: Any, recs: list[Recording], frames: int, lo: np.ndarray,
                   hi: np.ndarray) -> list[Generated]:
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
        out.append((_rec(r, f"{r.id}_generated", x, dur, "manipulation_path"), M, int(clipped.sum())))
    return out


def _arm(ctx: StageContext, z: Any, recs: list[Recording], lo: np.ndarray, hi: np.ndarray) -> list[Generated]:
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
        out.append((_rec(by_id[rid], f"{rid}_generated", x, dur, "mfpca_scores"), X[i].T, int(clipped.sum())))
    if recs:
        template = recs[0]
        sd = np.sqrt(model.eigenvalues_[:k])
        for c in range(k):
            for sign, name in ((2.0, "plus"), (-2.0, "minus")):
                scores = np.zeros((1, k))
                scores[0, c] = sign * sd[c]
                x, clipped = clip_to_limits(model.inverse_transform(scores)[0].T, lo, hi)
                g = _rec(template, f"score{c + 1}_{name}2sd", x, dur, "mfpca_new")
                out.append((g, None, int(clipped.sum())))
    return out


def run(ctx: StageContext) -> None:
    ds, model_name = ctx.vars["dataset"], ctx.vars["model"]
    gc = ctx.params[f"datasets.{ds}.models.{model_name}.generate"]
    assign = read_json(ctx.inputs["split"])["assignment"]
    test_ids = sorted(k for k, v in assign.items() if v == "test")
    recs = read_recordings(ctx.inputs["recordings"], test_ids)
    with np.load(ctx.inputs["model"]) as z:
        kind = str(z["kind"]) if "kind" in z.files else "pca"
        lo, hi = _limits(ctx, recs[0].joint_names) if recs else (np.zeros(0), np.zeros(0))
        if kind in ("ae", "vae", "cvae", "gplvm"):
            from synpipe.stages._latent import generate_conditional, generate_latent  # torch only here
            from synpipe.stages._neural import load_model

            model = load_model(z)
            if kind == "cvae":
                generate_conditional(ctx, model, recs, [str(x) for x in z["categories"]], lo, hi)
            else:
                generate_latent(ctx, model, recs, gc, lo, hi, str(z["features"]))
            return
        if kind == "pca":
            if str(z["features"]) not in ("posture", "posture_velocity"):
                raise StageError(f"{ds}/{model_name}: expected a posture model, got {z['features']}")
            made = _grasps(z, recs, gc["frames"], lo, hi)
        elif kind == "manipulation":
            made = _manipulations(z, recs, gc["frames"], lo, hi)
        elif kind == "vmp":
            from synpipe.stages._primitives import generate_vmp

            return generate_vmp(ctx, z, recs, gc, lo, hi)
        elif kind == "mfpca":
            made = _arm(ctx, z, recs, lo, hi)
        else:
            raise StageError(f"{ds}/{model_name}: expected a model that generates (pca, manipulation, "
                             f"mfpca, ae, vae, cvae, gplvm, vmp), got kind {kind}")
    if not made:
        raise StageError(f"{ds}/{model_name}: expected test recordings to generate from, got none")
    rows, example = [], None
    for g, demo, clipped in made:
        row: dict[str, Any] = {"id": g.id, "source": g.meta["source_recording"], "kind": g.meta["generated"],
                               "n_frames": g.n_frames, "clipped_frames": clipped}
        if demo is not None:
            if kind == "pca":  # the demonstration is the open hand -> grasp segment
                gen = resample(g.values[(g.n_frames - 1) // 2:], demo.shape[0])
            else:
                gen = resample(g.values, demo.shape[0])
            err = gen - demo
            m = float(np.mean(err ** 2))
            row.update({"mse": m, "error_pct": float(100 * np.sqrt(m) / np.max(np.abs(demo)))})
            if example is None:
                span = float(g.time[-1]) / (2.0 if kind == "pca" else 1.0)  # the demonstration's
                example = {"id": g.meta["source_recording"], "time": np.linspace(0.0, span, demo.shape[0]),
                           "recorded": demo, "reconstructed": gen, "joint_names": np.array(g.joint_names),
                           "n_synergies": -1, "units": g.units.value}
        rows.append(row)
    write_recordings(ctx.out / "generated.h5", [g for g, _, _ in made])
    with_demo = [r for r in rows if "mse" in r]
    n_frames = sum(r["n_frames"] for r in rows)
    write_json(ctx.out / "generate.json", {
        "dataset": ds, "model": model_name, "kind": kind, "n_generated": len(rows),
        "n_with_demonstration": len(with_demo),
        "mse_mean": float(np.mean([r["mse"] for r in with_demo])) if with_demo else None,
        "error_pct_mean": float(np.mean([r["error_pct"] for r in with_demo])) if with_demo else None,
        "clipped_frames_pct": 100.0 * sum(r["clipped_frames"] for r in rows) / max(n_frames, 1),
        "units": Units.RAD.value if not recs else recs[0].units.value,
        "generated": rows})
    arrays: dict[str, Any] = dict(example or {"id": "", "time": np.zeros(0), "recorded": np.zeros((0, 0)),
                                              "reconstructed": np.zeros((0, 0)), "joint_names": np.zeros(0),
                                              "n_synergies": -1, "units": "rad"})
    np.savez(ctx.out / "example.npz", **arrays)
    ctx.note(f"{len(rows)} motion(s) generated, {len(with_demo)} compared with a demonstration")
