"""generate for the latent synergy spaces (seeds 000, 001).

:func:`generate_conditional` (a CVAE): postures for the grasp type and size of every test
grasp.  :func:`generate_latent` (an AE, VAE or GP-LVM): motions between key configurations
(seed 000, V-C), as follows.

For each example action (``generate.tasks``, default the first two tasks of the test split
whose recordings are segmented) the first segmented test recording of that task is the
demonstration.  Its key configurations are its postures at the segment boundaries (the
demo corpus's annotations, or a real log's interval annotation file).  Three motions are
made from it:

- ``reconstruction``: every frame through the encoder and the decoder mean (with the
  decoder's standard deviation, for the figure's band);
- ``euclidean``: straight latent lines between consecutive key configurations;
- ``riemannian``: geodesics of the pull-back metric M = J_μᵀJ_μ + J_σᵀJ_σ between them
  (:func:`synpipe.core.riemann.geodesic`, the fixed-point method);

the last two re-timed by the same minimum-jerk law over each demonstrated segment, so they
start and end every segment at rest and have the demonstration's frames.  Seed 000's
Table II is their joint-angle MSE (rad², posture joints) against the demonstration (the
ground truth) and against the reconstruction, over the frames from the first to the last key
configuration.  Every geodesic's energy is compared with its straight line's (it must not be
larger) and the solver's convergence is counted.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from synpipe.core.features import frames_from_recording
from synpipe.core.generate import clip_to_limits, key_frames, support_distance, timed_segments
from synpipe.core.gplvm import SynergyGPLVM, torch_threads
from synpipe.core.riemann import Decoder, GeodesicResult, curve_energy, geodesic, log_volume, straight_line
from synpipe.core.vae import SynergyAE, SynergyCVAE
from synpipe.engine.context import StageContext
from synpipe.errors import StageError
from synpipe.io.store import write_recordings
from synpipe.recording import Recording
from synpipe.stages._common import write_json

METHODS = ("reconstruction", "euclidean", "riemannian")
CVAE_SAMPLES = 10  # postures generated per requested (type, size)
# The fixed-point solver: relative residual 1e-6 (a geodesic to well within the curve's
# discretisation), at most 1000 iterations (most converge in 15 to 60; one iteration costs
# ~1 ms with the decoders' written-out derivatives); a pair that does not converge (a long path
# through a strongly curved region) is polished by minimising the discretised energy (L-BFGS)
# from the best iterate and the fixed point restarted from there; if that does not converge
# either, the polished curve counts as converged only where it is a critical point of the
# discrete energy (core.riemann.geodesic, stationary_tol).
GEODESIC_TOL = 1e-6
GEODESIC_ITERATIONS = 1000
GEODESIC_POLISH_STEPS = 20  # L-BFGS steps (each up to 20 energy evaluations) of that polish
_GRID = 60  # latent map resolution per axis (figure)
_VOLUME_CODES = 400  # test codes (evenly strided) whose metric volume is the data's reference


def _examples(recs: list[Recording], tasks: list[str] | None, where: str) -> list[Recording]:
    segmented = [r for r in recs if r.meta.get("segments")]
    if not segmented:
        raise StageError(f"{where}: expected segmented test recordings (meta 'segments', from an interval "
                         "annotation beside the raw file) to generate motions between key "
                         "configurations, got none")
    have = sorted({str(r.meta.get("task", "")) for r in segmented})
    chosen = tasks if tasks is not None else have[:2]
    missing = [t for t in chosen if t not in have]
    if missing:
        raise StageError(f"{where}: expected a segmented test recording of task {missing[0]!r} "
                         "(generate.tasks), "
                         f"got tasks {', '.join(have)}")
    return [next(r for r in segmented if str(r.meta.get("task", "")) == t) for t in chosen]


def _decoder(model: SynergyAE | SynergyGPLVM) -> Decoder:
    """The decoder for the geometry: the autoencoders' with its written-out derivatives
    (:meth:`SynergyAE.geometry`, ~10x faster geodesics), the GP-LVM's through torch.func."""
    return model.geometry() if isinstance(model, SynergyAE) else model.decoder_torch


def _log_volumes(model: SynergyAE | SynergyGPLVM, Z: np.ndarray) -> np.ndarray:
    """½ log det M at the latent points ``Z`` (n, d) (−inf where M is singular)."""
    with torch.no_grad():
        return log_volume(_decoder(model), torch.as_tensor(Z, dtype=torch.float64)).cpu().numpy()


def _interior_mean(lv: np.ndarray) -> float:
    """The mean of a path's log volumes between its end points (shared by the line and the geodesic)."""
    inner = lv[1:-1]
    return float(np.mean(inner)) if inner.size else float(np.mean(lv))


def _latent_map(model: SynergyAE | SynergyGPLVM, codes: list[np.ndarray]) -> dict[str, np.ndarray]:
    """log √det M over the first two latent axes (the others at the codes' mean), for the figure."""
    Z = np.vstack(codes)
    lo, hi = Z.min(axis=0), Z.max(axis=0)
    pad = 0.25 * (hi - lo)
    gx = np.linspace(lo[0] - pad[0], hi[0] + pad[0], _GRID)
    gy = np.linspace(lo[1] - pad[1], hi[1] + pad[1], _GRID) if Z.shape[1] > 1 else np.zeros(1)
    grid = np.tile(Z.mean(axis=0), (gx.size * gy.size, 1))
    xx, yy = np.meshgrid(gx, gy)
    grid[:, 0] = xx.ravel()
    if Z.shape[1] > 1:
        grid[:, 1] = yy.ravel()
    return {"map_x": gx, "map_y": gy, "map_log_volume": _log_volumes(model, grid).reshape(gy.size, gx.size)}


def generate_latent(ctx: StageContext, model: SynergyAE | SynergyGPLVM, recs: list[Recording],
                    gc: dict[str, Any], lo: np.ndarray, hi: np.ndarray, features: str) -> None:
    # one torch thread, as in training: the small batched Jacobians of the geodesic solver run
    # several times slower on two threads of a loaded machine (seen: 6x on 2 shared cores)
    with torch_threads(1):
        _generate_latent(ctx, model, recs, gc, lo, hi, features)


def _generate_latent(ctx: StageContext, model: SynergyAE | SynergyGPLVM, recs: list[Recording],
                     gc: dict[str, Any], lo: np.ndarray, hi: np.ndarray, features: str) -> None:
    ds, model_name = ctx.vars["dataset"], ctx.vars["model"]
    nj = len(recs[0].joint_names)
    n_points = int(gc["geodesic_points"])
    table: list[dict[str, Any]] = []
    made: list[Recording] = []
    energies: list[dict[str, Any]] = []
    example: dict[str, Any] = {}
    codes = []
    for r in recs:  # every test trajectory, for the latent map
        X = frames_from_recording(r, features)
        codes.append(model.transform(X[np.all(np.isfinite(X), axis=1)]))
    n_clipped = 0
    # Table II's "why": where each path goes against the test codes (the data's support) and the
    # metric's volume there against the codes' (docs/reproduction.md: on the demo the geodesics of
    # the posture + velocity VAE run through larger volumes than their lines, off the codes)
    support = np.vstack(codes)
    data_lv = _log_volumes(model, support[:: max(1, support.shape[0] // _VOLUME_CODES)])
    lv_data = float(np.median(data_lv[np.isfinite(data_lv)])) if np.isfinite(data_lv).any() else float("nan")
    for r in _examples(recs, gc.get("tasks"), f"{ds}/{model_name}"):
        X = frames_from_recording(r, features)
        if not np.all(np.isfinite(X)):
            raise StageError(f"{r.id}: expected every frame measured (derive fills gaps), got NaN")
        keys = key_frames(r.time, r.meta["segments"])
        Z = model.transform(X)
        mean, std = model.decode_mean_std(Z)
        Zk = Z[keys]
        f64 = torch.float64  # the models' dtype: numpy input would otherwise become float32
        dec = _decoder(model)
        geos = [geodesic(dec, Zk[i], Zk[i + 1], n_points, max_iter=GEODESIC_ITERATIONS,
                         tol=GEODESIC_TOL, fallback="minimise", polish_steps=GEODESIC_POLISH_STEPS,
                         dtype=f64) for i in range(len(keys) - 1)]
        for i, g in enumerate(geos):
            pts = straight_line(Zk[i], Zk[i + 1], n_points, dtype=f64)
            line = curve_energy(dec, pts)
            lv_line, lv_geo = _log_volumes(model, pts.numpy()), _log_volumes(model, g.curve)
            energies.append({"recording": r.id, "task": str(r.meta.get("task", "")), "segment": i,
                             "energy_line": float(line), "energy_geodesic": g.energy,
                             "converged": g.converged, "method": g.method, "iterations": g.n_iter,
                             "stationarity": g.stationarity,
                             "support_line": support_distance(pts.numpy(), support),
                             "support_geodesic": support_distance(g.curve, support),
                             "log_volume_data": lv_data, "log_volume_line_mean": _interior_mean(lv_line),
                             "log_volume_geodesic_mean": _interior_mean(lv_geo)})
        def straight(i: int, s: np.ndarray, Zk: np.ndarray = Zk) -> np.ndarray:
            return Zk[i] + s[:, None] * (Zk[i + 1] - Zk[i])

        def curve(i: int, s: np.ndarray, geos: list[GeodesicResult] = geos) -> np.ndarray:
            return geos[i].evaluate(s)

        paths = {"euclidean": timed_segments(r.time, keys, straight),
                 "riemannian": timed_segments(r.time, keys, curve)}
        span = slice(int(keys[0]), int(keys[-1]) + 1)
        truth, recon = r.values[span], mean[span, :nj]
        motions = {"reconstruction": recon}
        for name, Zp in paths.items():
            q, clipped = clip_to_limits(model.inverse_transform(Zp)[:, :nj], lo, hi)
            n_clipped += int(clipped.sum())
            motions[name] = q
            meta = {k: v for k, v in r.meta.items() if isinstance(v, (str, int, float, bool))}
            meta.update({"source_recording": r.id, "generated": f"{name}_key_configurations"})
            made.append(Recording(id=f"{r.id}_{name}", joint_names=r.joint_names,
                                  time=r.time[span] - r.time[span][0], values=q, units=r.units, meta=meta))
        task = str(r.meta.get("task", ""))
        for name in METHODS:
            mse = float(np.mean((motions[name] - truth) ** 2))
            row = {"task": task, "recording": r.id, "method": name, "features": features,
                   "key_configurations": int(len(keys)), "mse_ground_truth": mse,
                   "error_pct_ground_truth": float(100 * np.sqrt(mse) / np.max(np.abs(truth))),
                   "mse_reconstruction": (None if name == "reconstruction"
                                          else float(np.mean((motions[name] - recon) ** 2)))}
            table.append(row)
        if not example:
            example = {"id": r.id, "task": task, "time": r.time[span] - r.time[span][0], "recorded": truth,
                       "reconstructed": recon, "reconstructed_std": std[span, :nj],
                       "euclidean": motions["euclidean"], "riemannian": motions["riemannian"],
                       "key_frames": keys - keys[0], "joint_names": np.array(r.joint_names),
                       "units": r.units.value, "n_synergies": Z.shape[1],
                       "latent_euclidean": paths["euclidean"], "latent_riemannian": paths["riemannian"],
                       "latent_keys": Zk}
    example.update(_latent_map(model, codes))
    offsets = np.cumsum([0] + [c.shape[0] for c in codes])
    example.update({"latent_test": np.vstack(codes), "latent_test_offsets": offsets})
    write_recordings(ctx.out / "generated.h5", made)
    n_frames = sum(m.n_frames for m in made)
    riem = [t for t in table if t["method"] == "riemannian"]
    write_json(ctx.out / "generate.json", {
        "dataset": ds, "model": model_name, "kind": "latent_paths", "features": features,
        "n_generated": len(made), "n_with_demonstration": len(made),
        # the generated (Riemannian) motions against their demonstrations
        "mse_mean": float(np.mean([t["mse_ground_truth"] for t in riem])),
        "error_pct_mean": float(np.mean([t["error_pct_ground_truth"] for t in riem])),
        "clipped_frames_pct": 100.0 * n_clipped / max(n_frames, 1),
        "units": recs[0].units.value, "table2": table, "geodesics": energies,
        "geodesics_not_longer": int(sum(e["energy_geodesic"] <= e["energy_line"] * (1 + 1e-9)
                                        for e in energies)),
        "geodesics_converged": int(sum(e["converged"] for e in energies)),
        "generated": [{"id": m.id, "source": m.meta["source_recording"], "kind": m.meta["generated"],
                       "n_frames": m.n_frames} for m in made]})
    np.savez(ctx.out / "example.npz", **example)
    worse = [e for e in energies if e["energy_geodesic"] > e["energy_line"] * (1 + 1e-9)]
    ctx.note(f"{len(made)} motion(s) between key configurations; {len(energies)} geodesic(s), "
             f"{sum(e['converged'] for e in energies)} converged, {len(worse)} with more energy than "
             "the line")


def generate_conditional(ctx: StageContext, model: SynergyCVAE, recs: list[Recording], categories: list[str],
                         lo: np.ndarray, hi: np.ndarray, n: int = CVAE_SAMPLES) -> None:
    """Postures of a requested grasp type and size from a conditional VAE (seed 001).

    For every test grasp of a type the model knows, its own type and grasp size
    (:func:`~synpipe.models.neural.grasp_size`) are requested, ``n`` postures decoded from
    latent draws z ~ N(0, I) (:meth:`SynergyCVAE.generate`, seeded by the grasp's index) and
    compared with the grasp's final posture: the MSE of their mean and their spread, and, where
    the joints have a hand model, the grasp size the generated postures have against the size
    requested.  The postures are written as one recording per grasp (frame i = sample i).
    """
    from synpipe.models.neural import conditions, hand_grasp_size  # the CVAE's own conditioning

    ds, model_name = ctx.vars["dataset"], ctx.vars["model"]
    rows: list[dict[str, Any]] = []
    made: list[Recording] = []
    finals: list[np.ndarray] = []
    n_clipped = 0
    grasps = [r for r in recs if str(r.meta.get("task", "")) in categories and "manipulation" not in r.meta]
    for i, r in enumerate(grasps):
        ok = np.flatnonzero(np.all(np.isfinite(r.values), axis=1))
        if not ok.size:
            continue
        final = r.values[ok[-1]]
        c = conditions([r], [1], categories)[0]
        Q, clipped = clip_to_limits(model.generate(c, n, seed=i), lo, hi)
        n_clipped += int(clipped.sum())
        meta = {k: v for k, v in r.meta.items() if isinstance(v, (str, int, float, bool))}
        meta.update({"source_recording": r.id, "generated": "cvae_postures", "requested_size": float(c[-1])})
        made.append(Recording(id=f"{r.id}_cvae", joint_names=r.joint_names,
                              time=np.arange(n, dtype=np.float64), values=Q, units=r.units, meta=meta))
        finals.append(final)
        mse = float(np.mean((Q.mean(axis=0) - final) ** 2))
        sizes = [s for q in Q if (s := hand_grasp_size(q, r.joint_names, r.units, r.meta)) is not None]
        rows.append({"id": made[-1].id, "source": r.id, "kind": "cvae_postures",
                     "task": str(r.meta.get("task", "")), "n_frames": n, "clipped_frames": int(clipped.sum()),
                     "mse": mse, "error_pct": float(100 * np.sqrt(mse) / np.max(np.abs(final))),
                     "spread_rad": float(np.sqrt(np.mean(Q.var(axis=0)))), "requested_size": float(c[-1]),
                     "achieved_size": float(np.mean(sizes)) if sizes else None})
    if not rows:
        raise StageError(f"{ds}/{model_name}: expected test grasps of the model's types "
                         f"({', '.join(categories)}), got none")
    write_recordings(ctx.out / "generated.h5", made)
    size_err = [abs(r["achieved_size"] - r["requested_size"]) for r in rows if r["achieved_size"] is not None]
    write_json(ctx.out / "generate.json", {
        "dataset": ds, "model": model_name, "kind": "cvae_postures", "n_generated": len(made),
        "n_with_demonstration": len(rows), "mse_mean": float(np.mean([r["mse"] for r in rows])),
        "error_pct_mean": float(np.mean([r["error_pct"] for r in rows])),
        "clipped_frames_pct": 100.0 * n_clipped / max(n * len(made), 1), "units": recs[0].units.value,
        "size_error_mean_m": float(np.mean(size_err)) if size_err else None, "generated": rows})
    np.savez(ctx.out / "example.npz", id=made[0].meta["source_recording"], time=made[0].time,
             recorded=np.tile(finals[0], (n, 1)), reconstructed=made[0].values,
             joint_names=np.array(made[0].joint_names), n_synergies=-1, units=made[0].units.value)
    ctx.note(f"{len(made)} test grasp(s): {n} postures each for their type and size"
             + (f"; mean grasp-size error {1000 * np.mean(size_err):.1f} mm" if size_err else ""))
