"""Neural-synergy benchmark: ``make bench`` -> reports/bench/neural.json and a table.

Measured, in one run on this machine's CPU, on the bimanual MMM motions (14 arm joints, 100 Hz)
of the full demo corpus, prepared as the pipeline prepares them (dropped frames filled and
Savitzky-Golay velocities, window 21, order 3, as the derive stage; the training recordings of
the stratified 2:1:1 split, seed 0, as the split stage):

- **Training.**  :class:`SynergyVAE` (class defaults: hidden :data:`HIDDEN`, batch 128, float64,
  ``n_threads=1``) with 5 latent dimensions on posture (14) and 10 on posture + velocity (28),
  ``--epochs`` epochs.  Time per epoch = training time / epochs, frames/s = frames x epochs /
  training time, CPU-ms per step = the process's CPU time of the training / its steps (batches
  of 128); both ratios (wall and CPU) are reported; the training time runs from the ``fit``
  call to the last epoch's progress callback, the RBF precision step (k-means + NNLS) that
  ``fit`` runs afterwards is reported apart.  Ours trains on the CPU in NumPy
  (:mod:`synpipe.core._mlp`: forward, backward and Adam written out on one flat parameter
  vector, one BLAS thread).  The peer is a plain PyTorch loop
  written here: the same layer sizes, tanh, Adam lr 1e-3, batch, dtype and torch thread count,
  the same loss (Gaussian NLL with the decoder std fixed at 0.1, the KL weighted by the same
  schedule, the L1 penalty 1e-7) and gradient-norm clipping at 1, i.e. the same arithmetic per
  step through torch's autograd; ratio = ours' time / peer's time.  A minimal peer (no L1, no
  clipping) is timed on the posture model too.
- **Smoothness decoding.**  Decoded points per second in :func:`grid_smoothness` (seed 001's S
  and V, 10 vertices per axis: 10^5 grid vertices decoded) and :func:`mean_posture_variation`
  (seed 000, step 0.1, random sampling: 2 x 5 x 10000 points decoded) of the 5-D VAE's training
  codes, through :func:`mean_decoder` of ``decoder_torch``; the peers decode the same points,
  prepared as tensors beforehand, in the same batches (65536): ``decoder_torch`` itself (mean and
  RBF std) and the bare mean network (two tanh layers and the affine head, then un-standardised).
  Ratio = ours' points/s / peer's points/s; best of ``--repeats``, interleaved.
- **Geodesics.**  ``--pairs`` pairs of training codes of the 5-D VAE (seeded; latent distance
  between the 40th and 60th percentile of random pairs): :func:`geodesic` (fixed point, default
  settings but ``fallback="minimise"``, the pipeline's fallback, on
  :meth:`SynergyVAE.geometry`, the decoder with its derivatives written out; and again on
  ``decoder_torch``, differentiated by ``torch.func``) against :func:`minimise_energy` (the Adam
  curve-energy baseline, default settings), all with 50 points; and, when it is installed,
  stochman's ``connecting_geodesic`` (its default: a cubic spline, Adam, energy on 20 points) on
  an ``EmbeddedManifold`` that embeds z -> [mu(z); sigma(z)] through ``decoder_torch``.  Every
  curve's energy is our
  :func:`curve_energy` on 50 points.  One untimed warm-up solve each first; order alternates.

torch runs on ``--threads`` intra-op threads (default 1, the class default) everywhere.
No timing is asserted anywhere: the numbers are reported as they come.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from rich.console import Console
from rich.table import Table
from torch import nn

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from synpipe.core.features import POSTURE, POSTURE_VELOCITY, stack_frames  # noqa: E402
from synpipe.core.riemann import (  # noqa: E402
    curve_energy,
    geodesic,
    mean_decoder,
    minimise_energy,
)
from synpipe.core.smoothness import grid_smoothness, mean_posture_variation  # noqa: E402
from synpipe.core.vae import SynergyVAE, kl_schedule  # noqa: E402

HIDDEN: tuple[int, ...] = tuple(SynergyVAE().hidden)  # ours and the peer: the class default
CORPUS = REPO / "data" / "raw" / "bench_full"  # shared with bench/foundation.py
OUT = REPO / "reports" / "bench" / "neural.json"
OUT_QUICK = REPO / "reports" / "bench" / "neural_quick.json"
SYNPIPE = [sys.executable, "-m", "synpipe"]
DERIVE = {"window": 21, "polyorder": 3, "max_gap": 10}  # configs/demo.yaml, derive
SPLIT = {"ratios": (2, 1, 1), "seed": 0}  # configs/demo.yaml, split (stratified by task)
MODELS = ((POSTURE, 5), (POSTURE_VELOCITY, 10))  # seed 000
N_POINTS = 50  # geodesic / minimise_energy default
DECODE_BATCH = 65536  # grid_smoothness / mean_posture_variation default
GRID_PER_AXIS = 10  # grid_smoothness default
MPV = {"step": 0.1, "n_samples": 10_000, "seed": 0}  # mean_posture_variation defaults


def version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def clock(fn: Any) -> tuple[float, Any]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def ensure_corpus(corpus: Path, console: Console) -> float | None:
    if len(list((corpus / "bimanual").glob("*.xml"))) > 0:
        return None
    console.print(f"writing the full demo corpus to {corpus} ...")
    t0 = time.perf_counter()
    subprocess.run([*SYNPIPE, "demo", "--size", "full", "--out", str(corpus)], check=True,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def training_recordings(corpus: Path, every: int) -> tuple[list[Any], dict[str, Any]]:
    """The derived training recordings (ingest -> derive -> split as the stages do them)."""
    from synpipe.core.split import split_recordings
    from synpipe.io.registry import read_any
    from synpipe.recording import group_of
    from synpipe.stages.derive import derive_recording

    paths = sorted((corpus / "bimanual").glob("*.xml"))[::every]
    t_read, recs = clock(lambda: [r for p in paths for r in read_any(p)])
    t_derive, recs = clock(lambda: [derive_recording(r, **DERIVE) for r in recs])
    assign = split_recordings([r.id for r in recs], [group_of(r.meta) for r in recs], **SPLIT)
    train = [r for r in recs if assign[r.id] == "train"]
    return train, {"path": str(corpus), "dataset": "bimanual (MMM XML)", "files": len(paths),
                   "recordings": len(recs), "train_recordings": len(train),
                   "n_joints": int(recs[0].n_joints), "filled_frames": int(sum(
                       r.meta.get("n_filled_frames", 0) for r in recs)),
                   "read_s": round(t_read, 2), "derive_s": round(t_derive, 2)}


# ----------------------------------------------------------------------------- training


def ours_fit(X: np.ndarray, n_latent: int, epochs: int, rbf_units: int) -> dict[str, Any]:
    stamps: list[float] = []
    cpu: list[float] = []

    def tick(row: dict[str, float]) -> None:
        stamps.append(time.perf_counter())
        cpu.append(time.process_time())

    model = SynergyVAE(n_latent=n_latent, epochs=epochs, rbf_units=rbf_units, progress=tick)
    c0, t0 = time.process_time(), time.perf_counter()
    model.fit(X)
    t_end = time.perf_counter()
    train_s = stamps[-1] - t0
    return {"model": model, "train_s": train_s, "train_cpu_s": cpu[-1] - c0,
            "rbf_step_s": t_end - stamps[-1], "fit_s": t_end - t0,
            "epoch_s": [b - a for a, b in zip([t0, *stamps[:-1]], stamps, strict=True)],
            "final_loss": float(model.history_["total"][-1]),
            "final_reconstruction": float(model.history_["reconstruction"][-1])}


def peer_train(X: np.ndarray, n_latent: int, epochs: int, *, hidden: tuple[int, ...] = HIDDEN,
               batch_size: int = 128, lr: float = 1e-3, decoder_std: float = 0.1, l1: float = 1e-7,
               grad_clip: float | None = 1.0, seed: int = 0, threads: int = 1) -> dict[str, Any]:
    """A plain PyTorch VAE loop, float64: the same layers, loss, optimiser and batches as ours."""
    dt = torch.float64
    was_threads = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        c0, t0 = time.process_time(), time.perf_counter()
        mean, sd = X.mean(axis=0), X.std(axis=0)
        Xs = torch.as_tensor((X - mean) / np.where(sd > 0, sd, 1.0), dtype=dt)
        n, d = Xs.shape
        h1, h2 = hidden
        torch.manual_seed(seed)
        enc = nn.Sequential(nn.Linear(d, h1), nn.Tanh(), nn.Linear(h1, h2), nn.Tanh()).to(dt)
        head_mu, head_ls = nn.Linear(h2, n_latent).to(dt), nn.Linear(h2, n_latent).to(dt)
        dec = nn.Sequential(nn.Linear(n_latent, h2), nn.Tanh(), nn.Linear(h2, h1), nn.Tanh(),
                            nn.Linear(h1, d)).to(dt)
        mods = [enc, head_mu, head_ls, dec]
        params = [p for m in mods for p in m.parameters()]
        weights = [m.weight for mod in mods for m in mod.modules() if isinstance(m, nn.Linear)]
        opt = torch.optim.Adam(params, lr=lr)
        gen = torch.Generator().manual_seed(seed)
        inv_var = 1.0 / decoder_std ** 2
        const = d * (math.log(decoder_std) + 0.5 * math.log(2.0 * math.pi))
        stamps, losses = [], []
        for alpha in kl_schedule(epochs):
            perm = torch.randperm(n, generator=gen)
            total = torch.zeros((), dtype=dt)
            for start in range(0, n, batch_size):
                xb = Xs[perm[start:start + batch_size]]
                h = enc(xb)
                mu, logstd = head_mu(h), head_ls(h).clamp(-12.0, 4.0)
                std = logstd.exp()
                z = mu + std * torch.randn(mu.shape, dtype=dt)
                kld = 0.5 * (mu ** 2 + std ** 2 - 1.0 - 2.0 * logstd).sum(-1).mean()
                nll = 0.5 * inv_var * ((xb - dec(z)) ** 2).sum(-1).mean() + const
                loss = float(alpha) * kld + nll
                if l1:
                    loss = loss + l1 * sum(w.abs().sum() for w in weights)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                if grad_clip is not None:
                    nn.utils.clip_grad_norm_(params, grad_clip)
                opt.step()
                total += loss.detach() * xb.shape[0]
            stamps.append(time.perf_counter())
            losses.append(float(total) / n)
        cpu_s = time.process_time() - c0
    finally:
        torch.set_num_threads(was_threads)
    return {"train_s": stamps[-1] - t0, "train_cpu_s": cpu_s,
            "epoch_s": [b - a for a, b in zip([t0, *stamps[:-1]], stamps, strict=True)],
            "final_loss": losses[-1]}


def bench_training(frames: dict[str, np.ndarray], epochs: int, threads: int, rbf_units: int,
                   console: Console) -> tuple[dict[str, Any], SynergyVAE]:
    out: dict[str, Any] = {}
    model5: SynergyVAE | None = None
    for k, (features, n_latent) in enumerate(MODELS):
        X = frames[features]
        name = f"vae{n_latent}_{features}"
        console.print(f"training {name}: {X.shape[0]} frames x {X.shape[1]} features, {epochs} epoch(s), "
                      "ours and the plain PyTorch loop ...")
        ours_fit(X[:1024], n_latent, 1, 10)  # untimed warm-up of both (first torch calls)
        peer_train(X[:1024], n_latent, 1, threads=threads)
        runs: dict[str, Any] = {}
        order = ("ours", "peer") if k % 2 == 0 else ("peer", "ours")
        for who in order:
            if who == "ours":
                runs["ours"] = ours_fit(X, n_latent, epochs, rbf_units)
            else:
                runs["peer"] = peer_train(X, n_latent, epochs, threads=threads)
        if features == POSTURE:
            runs["minimal"] = peer_train(X, n_latent, epochs, l1=0.0, grad_clip=None, threads=threads)
        ours, peer = runs["ours"], runs["peer"]
        n_frames = int(X.shape[0])
        row: dict[str, Any] = {
            "features": features, "n_latent": n_latent, "frames": n_frames, "n_features": int(X.shape[1]),
            "epochs": epochs, "order": list(order),
            "ours_train_s": round(ours["train_s"], 3),
            "ours_time_per_epoch_s": round(ours["train_s"] / epochs, 3),
            "ours_frames_per_s": round(n_frames * epochs / ours["train_s"]),
            "ours_epoch_s": [round(t, 3) for t in ours["epoch_s"]],
            "ours_rbf_step_s": round(ours["rbf_step_s"], 3),
            "ours_fit_total_s": round(ours["fit_s"], 3),
            "ours_final_loss": ours["final_loss"],
            "peer_train_s": round(peer["train_s"], 3),
            "peer_time_per_epoch_s": round(peer["train_s"] / epochs, 3),
            "peer_frames_per_s": round(n_frames * epochs / peer["train_s"]),
            "peer_epoch_s": [round(t, 3) for t in peer["epoch_s"]],
            "peer_final_loss": peer["final_loss"],
            "ratio_ours_vs_peer": round(ours["train_s"] / peer["train_s"], 3),
            "ours_train_cpu_s": round(ours["train_cpu_s"], 3),
            "peer_train_cpu_s": round(peer["train_cpu_s"], 3),
            "ours_cpu_ms_per_step": round(1e3 * ours["train_cpu_s"] / (epochs * -(-n_frames // 128)), 3),
            "peer_cpu_ms_per_step": round(1e3 * peer["train_cpu_s"] / (epochs * -(-n_frames // 128)), 3),
            "cpu_ratio_ours_vs_peer": round(ours["train_cpu_s"] / peer["train_cpu_s"], 3),
        }
        if "minimal" in runs:
            mn = runs["minimal"]
            row |= {"minimal_peer_train_s": round(mn["train_s"], 3),
                    "minimal_peer_frames_per_s": round(n_frames * epochs / mn["train_s"]),
                    "minimal_peer_final_loss": mn["final_loss"],
                    "ratio_ours_vs_minimal_peer": round(ours["train_s"] / mn["train_s"], 3),
                    "cpu_ratio_ours_vs_minimal_peer": round(ours["train_cpu_s"] / mn["train_cpu_s"], 3)}
            model5 = ours["model"]
        console.print(f"  ours {row['ours_time_per_epoch_s']:.2f} s/epoch ({row['ours_frames_per_s']} "
                      f"frames/s) + RBF step {row['ours_rbf_step_s']:.1f} s; peer "
                      f"{row['peer_time_per_epoch_s']:.2f} s/epoch; ratio {row['ratio_ours_vs_peer']:.3f}")
        out[name] = row
    assert model5 is not None
    return out, model5


# ----------------------------------------------------------------------------- smoothness


def mpv_points(Z: np.ndarray) -> np.ndarray:
    """The points :func:`mean_posture_variation` decodes (random sampling), same construction."""
    lo, hi = Z.min(axis=0), Z.max(axis=0)
    d = lo.size
    u = lo + np.random.default_rng(MPV["seed"]).random((MPV["n_samples"], d)) * (hi - lo)
    half = 0.5 * MPV["step"] * np.eye(d)
    return np.concatenate([(u[:, None, :] - half[None]).reshape(-1, d),
                           (u[:, None, :] + half[None]).reshape(-1, d)])


def grid_points(axes: list[np.ndarray]) -> np.ndarray:
    return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)


def peer_decoders(model: SynergyVAE) -> dict[str, Any]:
    net = model.network_
    mean = torch.as_tensor(model.mean_, dtype=torch.float64)
    scale = torch.as_tensor(model.scale_, dtype=torch.float64)

    def bare_mean(z: torch.Tensor) -> torch.Tensor:
        return net.dec_mean(net.decoder(z)) * scale + mean

    return {"decoder_torch": lambda z: model.decoder_torch(z)[0], "bare_mean_network": bare_mean}


def peer_decode(fn: Any, batches: list[torch.Tensor]) -> int:
    n = 0
    with torch.no_grad():
        for zb in batches:
            n += int(fn(zb).shape[0])
    return n


def bench_smoothness(model: SynergyVAE, Z: np.ndarray, repeats: int,
                     console: Console) -> dict[str, Any]:
    decoders = {"mean_decoder": mean_decoder(model.decoder_torch, dtype=torch.float64),
                "inverse_transform": model.inverse_transform}
    peers = peer_decoders(model)
    grid = grid_smoothness(decoders["mean_decoder"], Z, GRID_PER_AXIS)  # warm-up, and its grid's axes
    pts = {"grid_smoothness": grid_points(grid.axes), "mean_posture_variation": mpv_points(Z)}

    def ours(name: str, decode: Any) -> Any:
        if name == "grid_smoothness":
            return grid_smoothness(decode, Z, GRID_PER_AXIS)
        return mean_posture_variation(decode, Z, **MPV)

    out: dict[str, Any] = {
        "ours": {"mean_decoder": "mean_decoder(model.decoder_torch, dtype=float64), the documented "
                                 "torch path",
                 "inverse_transform": "model.inverse_transform, the evaluate stage's decode "
                                      "(synpipe/models/_smoothness.py)"},
        "peers": {"decoder_torch": "model.decoder_torch on prepared float64 tensors, no_grad (mean "
                                   "and RBF std)",
                  "bare_mean_network": "dec_mean(decoder(z)) * scale + mean on prepared tensors, no_grad"},
        "batch_size": DECODE_BATCH, "repeats": repeats, "timer": "best of repeats, interleaved"}
    for name, P in pts.items():
        console.print(f"smoothness: {name}, {P.shape[0]} decoded points, ours and the bare decoders ...")
        batches = [torch.as_tensor(P[s:s + DECODE_BATCH]) for s in range(0, P.shape[0], DECODE_BATCH)]
        times: dict[str, list[float]] = {k: [] for k in (*decoders, *peers)}
        values: dict[str, Any] = {}
        for r in range(repeats):
            seq = list(times) if r % 2 == 0 else list(reversed(times))
            for who in seq:
                if who in decoders:
                    t, values[who] = clock(lambda who=who, nm=name: ours(nm, decoders[who]))
                else:
                    t = clock(lambda who=who, bs=batches: peer_decode(peers[who], bs))[0]
                times[who].append(t)
        n = int(P.shape[0])
        best = {k: min(v) for k, v in times.items()}
        row: dict[str, Any] = {
            "decoded_points": n,
            "counted_as": ("grid vertices, " + " x ".join(str(a.size) for a in grid.axes)
                           if name == "grid_smoothness"
                           else f"2 x d x n_samples = 2 x {Z.shape[1]} x {MPV['n_samples']}"),
        }
        v = values["mean_decoder"]
        if name == "grid_smoothness":
            row |= {"S": v.S, "V": v.V, "scored_vertices": int(v.s.size), "n_neighbours": v.n_neighbours,
                    "same_S_both_ours": bool(v.S == values["inverse_transform"].S)}
        else:
            row |= {"value": v, "step": MPV["step"], "sampling": "random",
                    "same_value_both_ours": bool(v == values["inverse_transform"])}
        for who, t in best.items():
            row[who] = {"s": round(t, 4), "points_per_s": round(n / t)}
        for who in decoders:
            for peer in peers:  # points/s ours / points/s peer
                row[who][f"ratio_vs_{peer}"] = round(best[peer] / best[who], 3)
        out[name] = row
    return out


# ----------------------------------------------------------------------------- geodesics


def pick_pairs(Z: np.ndarray, n_pairs: int, seed: int = 0) -> tuple[np.ndarray, list[float]]:
    """Seeded pairs of training codes whose distance lies between the 40th and 60th percentile."""
    rng = np.random.default_rng(seed)
    cand = rng.integers(0, Z.shape[0], size=(max(4000, 40 * n_pairs), 2))
    cand = cand[cand[:, 0] != cand[:, 1]]
    dist = np.linalg.norm(Z[cand[:, 0]] - Z[cand[:, 1]], axis=1)
    lo, hi = np.percentile(dist, [40, 60])
    keep = cand[(dist >= lo) & (dist <= hi)][:n_pairs]
    return keep, [float(lo), float(hi)]


def stochman_solver(model: SynergyVAE) -> tuple[Any, str | None]:
    try:
        from stochman.manifold import EmbeddedManifold
    except Exception as exc:  # not installed, or failing to import
        return None, f"{type(exc).__name__}: {exc}"

    class DecoderManifold(EmbeddedManifold):
        """z -> [mu(z); sigma(z)]: the metric J_mu'J_mu + J_sigma'J_sigma, as ours."""

        def embed(self, points: torch.Tensor, jacobian: bool = False) -> torch.Tensor:
            if jacobian:
                raise NotImplementedError("connecting_geodesic needs no Jacobian")
            mu, sigma = model.decoder_torch(points)
            return torch.cat([mu, sigma], dim=-1)

    manifold = DecoderManifold()
    t = torch.linspace(0.0, 1.0, N_POINTS, dtype=torch.float64)

    def solve(z0: torch.Tensor, z1: torch.Tensor) -> tuple[torch.Tensor, bool]:
        curve, ok = manifold.connecting_geodesic(z0[None], z1[None])
        with torch.no_grad():
            return curve(t).reshape(N_POINTS, -1).detach(), bool(ok)

    return solve, None


def bench_geodesics(model: SynergyVAE, Z: np.ndarray, n_pairs: int, console: Console) -> dict[str, Any]:
    dec = model.decoder_torch
    jet = model.geometry()  # the same decoder with its derivatives written out
    pairs, band = pick_pairs(Z, n_pairs)
    sm_solve, sm_why = stochman_solver(model)
    solvers: dict[str, Any] = {
        "fixed_point": lambda a, b: geodesic(jet, a, b, N_POINTS, fallback="minimise"),
        "fixed_point_torch_func": lambda a, b: geodesic(dec, a, b, N_POINTS, fallback="minimise"),
        "minimise_energy": lambda a, b: minimise_energy(dec, a, b, N_POINTS),
    }
    if sm_solve is not None:
        solvers["stochman"] = sm_solve
    console.print(f"geodesics: {len(pairs)} pairs, {', '.join(solvers)} ...")
    w0, w1 = torch.as_tensor(Z[pairs[0, 0]]), torch.as_tensor(Z[pairs[0, 0]] + 0.05)
    for name, fn in list(solvers.items()):  # untimed warm-up (vmap tracing, first calls)
        try:
            fn(w0, w1)
        except Exception as exc:
            if name != "stochman":
                raise
            sm_why = f"{type(exc).__name__}: {exc}"
            del solvers["stochman"]
    rows = []
    for i, (a, b) in enumerate(pairs):
        z0, z1 = torch.as_tensor(Z[a]), torch.as_tensor(Z[b])
        row: dict[str, Any] = {"pair": [int(a), int(b)],
                               "latent_distance": round(float(torch.linalg.vector_norm(z1 - z0)), 4)}
        names = list(solvers) if i % 2 == 0 else list(reversed(solvers))
        for name in names:
            try:
                t, res = clock(lambda name=name, z0=z0, z1=z1: solvers[name](z0, z1))
            except Exception as exc:
                if name != "stochman":
                    raise
                sm_why = f"{type(exc).__name__}: {exc}"
                del solvers["stochman"]
                continue
            if name == "stochman":
                curve, ok = res
                with torch.no_grad():
                    e = float(curve_energy(dec, curve))
                row[name] = {"s": round(t, 4), "energy": e, "converged": ok}
            else:
                row[name] = {"s": round(t, 4), "energy": res.energy, "converged": bool(res.converged),
                             "n_iter": int(res.n_iter), "method": res.method}
        fp, mn = row["fixed_point"], row["minimise_energy"]
        row["fixed_point_le_baseline"] = bool(fp["energy"] <= mn["energy"])
        row["energy_rel_diff_fixed_vs_baseline"] = (fp["energy"] - mn["energy"]) / mn["energy"]
        console.print(f"  pair {i + 1}: |dz| {row['latent_distance']:.2f}, fixed point {fp['s']:.2f} s "
                      f"({fp['n_iter']} it, {fp['method']}) E {fp['energy']:.4f}; baseline {mn['s']:.2f} s "
                      f"E {mn['energy']:.4f}"
                      + (f"; stochman {row['stochman']['s']:.2f} s E {row['stochman']['energy']:.4f}"
                         if "stochman" in row else ""))
        rows.append(row)
    summary: dict[str, Any] = {}
    for name in ("fixed_point", "fixed_point_torch_func", "minimise_energy", "stochman"):
        got = [r[name] for r in rows if name in r]
        if not got:
            continue
        summary[name] = {"median_s": round(statistics.median(g["s"] for g in got), 4),
                         "total_s": round(sum(g["s"] for g in got), 3),
                         "median_energy": statistics.median(g["energy"] for g in got),
                         "converged": sum(bool(g["converged"]) for g in got), "pairs": len(got)}
    base = summary["minimise_energy"]["median_s"]
    for name in summary:
        summary[name]["median_time_ratio_vs_minimise_energy"] = round(summary[name]["median_s"] / base, 3)
    summary["fixed_point"]["median_paired_time_ratio"] = round(statistics.median(
        r["fixed_point"]["s"] / r["minimise_energy"]["s"] for r in rows), 3)
    if "stochman" in summary:
        summary["stochman"]["energy_le_fixed_point"] = sum(
            r["stochman"]["energy"] <= r["fixed_point"]["energy"] for r in rows if "stochman" in r)
        # the yardstick: time against stochman's on the same pairs, at an energy no higher
        both = [r for r in rows if "stochman" in r]
        for name in ("fixed_point", "fixed_point_torch_func"):
            summary[name]["median_paired_time_ratio_vs_stochman"] = round(statistics.median(
                r[name]["s"] / r["stochman"]["s"] for r in both), 3)
            summary[name]["energy_le_stochman"] = sum(
                r[name]["energy"] <= r["stochman"]["energy"] for r in both)
    return {
        "n_points": N_POINTS, "pairs": len(rows), "pair_selection": "training codes of the 5-D VAE, "
        "random (seed 0), latent distance between the 40th and 60th percentile of random pairs",
        "distance_band": band,
        "settings": {"fixed_point": "geodesic() defaults (max_iter 1000, tol 1e-8, damping 0.5, "
                                    "Anderson depth 5) with fallback minimise (L-BFGS polish, "
                                    "100 steps, then the fixed point restarted from it), on "
                                    "model.geometry(): the derivatives written out for the "
                                    "architecture",
                     "fixed_point_torch_func": "the same on decoder_torch: derivatives by torch.func "
                                               "(vmap of jacfwd, jvp of jvp)",
                     "minimise_energy": "defaults: Adam, 500 steps, lr 0.01, straight-line start",
                     "stochman": "connecting_geodesic defaults: CubicSpline(p0, p1), Adam lr 0.1, "
                                 "max 150 iterations, energy on 20 points; its curve evaluated on "
                                 f"{N_POINTS} points for our curve_energy"},
        "energy": "curve_energy (difference form) on the returned curve",
        "fixed_point_le_baseline": sum(r["fixed_point_le_baseline"] for r in rows),
        "fixed_point_gt_baseline_pairs": [i for i, r in enumerate(rows) if not r["fixed_point_le_baseline"]],
        "max_energy_rel_diff_fixed_vs_baseline": max(r["energy_rel_diff_fixed_vs_baseline"] for r in rows),
        "summary": summary,
        "stochman": {"available": "stochman" in summary, "version": version("stochman"),
                     "reason": None if "stochman" in summary else sm_why},
        "per_pair": rows,
    }


# ----------------------------------------------------------------------------- report


def print_tables(result: dict[str, Any], console: Console) -> None:
    tr = result["training"]
    t = Table(title=f"neural synergies: training on the CPU, {result['threads']['torch_threads_used']} torch "
                    "thread(s) (ratio = ours time / peer time)")
    for col in ("model", "frames", "epochs", "ours s/epoch", "ours frames/s", "ours CPU-ms/step",
                "RBF step s", "peer s/epoch", "peer frames/s", "peer CPU-ms/step", "ratio", "CPU ratio"):
        t.add_column(col, justify="left" if col == "model" else "right")
    for name, r in tr.items():
        t.add_row(name, str(r["frames"]), str(r["epochs"]), f"{r['ours_time_per_epoch_s']:.3f}",
                  str(r["ours_frames_per_s"]), f"{r['ours_cpu_ms_per_step']:.2f}",
                  f"{r['ours_rbf_step_s']:.1f}",
                  f"{r['peer_time_per_epoch_s']:.3f}", str(r["peer_frames_per_s"]),
                  f"{r['peer_cpu_ms_per_step']:.2f}", f"{r['ratio_ours_vs_peer']:.3f}",
                  f"{r['cpu_ratio_ours_vs_peer']:.3f}")
        if "minimal_peer_train_s" in r:
            t.add_row("  vs minimal peer (no L1, no clip)", "", "", "", "", "", "",
                      f"{r['minimal_peer_train_s'] / r['epochs']:.3f}", str(r["minimal_peer_frames_per_s"]),
                      "", f"{r['ratio_ours_vs_minimal_peer']:.3f}",
                      f"{r['cpu_ratio_ours_vs_minimal_peer']:.3f}")
    console.print(t)
    sm = result["smoothness"]
    t = Table(title="smoothness decoding, 5-D VAE (ratio = ours points/s / peer points/s)")
    for col in ("measure", "ours decode", "points", "ours pts/s", "ratio vs decoder_torch",
                "ratio vs bare mean net", "value"):
        t.add_column(col, justify="left" if col in ("measure", "ours decode") else "right")
    for name in ("grid_smoothness", "mean_posture_variation"):
        r = sm[name]
        val = f"S {r['S']:.4g}, V {r['V']:.3g}" if name == "grid_smoothness" else f"{r['value']:.4g}"
        for who in sm["ours"]:
            t.add_row(name, who, str(r["decoded_points"]), str(r[who]["points_per_s"]),
                      f"{r[who]['ratio_vs_decoder_torch']:.3f}",
                      f"{r[who]['ratio_vs_bare_mean_network']:.3f}", val)
        for peer in sm["peers"]:
            t.add_row("", f"peer: {peer}", str(r["decoded_points"]), str(r[peer]["points_per_s"]), "", "", "")
    console.print(t)
    g = result["geodesics"]
    t = Table(title=f"geodesics, 5-D VAE, {g['pairs']} pairs, {g['n_points']} points "
                    "(ratio = median s / minimise_energy median s)", min_width=100)
    for col in ("solver", "median s", "total s", "ratio", "paired ratio vs stochman", "energy <= stochman's",
                "median energy", "converged"):
        t.add_column(col, justify="left" if col == "solver" else "right")
    for name, s in g["summary"].items():
        vs = s.get("median_paired_time_ratio_vs_stochman")
        le = s.get("energy_le_stochman")
        t.add_row(name, f"{s['median_s']:.3f}", f"{s['total_s']:.2f}",
                  f"{s['median_time_ratio_vs_minimise_energy']:.3f}", "" if vs is None else f"{vs:.2f}",
                  "" if le is None else f"{le}/{s['pairs']}", f"{s['median_energy']:.5g}",
                  f"{s['converged']}/{s['pairs']}")
    console.print(t)
    console.print(f"fixed-point energy <= baseline energy on {g['fixed_point_le_baseline']}/{g['pairs']} "
                  "pairs "
                  f"(largest relative excess {g['max_energy_rel_diff_fixed_vs_baseline']:+.2e})"
                  + ("" if g["stochman"]["available"] else f"; stochman: {g['stochman']['reason']}"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--epochs", type=int, default=5, help="training epochs of each model (ours and peers)")
    ap.add_argument("--pairs", type=int, default=10, help="latent point pairs for the geodesics")
    ap.add_argument("--repeats", type=int, default=3, help="interleaved repeats of the decoding timings")
    ap.add_argument("--threads", type=int, default=1, help="torch intra-op threads (class default: 1)")
    ap.add_argument("--corpus", type=Path, default=CORPUS,
                    help="demo corpus root holding bimanual/ "
                         "(written with synpipe demo --size full if empty)")
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: 1/24 of the recordings, 1 epoch, 2 pairs, 20 RBF units, 1 repeat; "
                         f"written to {OUT_QUICK.relative_to(REPO)}")
    ap.add_argument("--out", type=Path, default=None, help="JSON report path")
    args = ap.parse_args()
    if args.quick:
        args.epochs, args.pairs, args.repeats = 1, 2, 1
    every, rbf_units = (24, 20) if args.quick else (1, 100)
    out_path = args.out or (OUT_QUICK if args.quick else OUT)
    console = Console(width=150)
    default_threads = torch.get_num_threads()
    torch.set_num_threads(args.threads)

    t_gen = ensure_corpus(args.corpus, console)
    train, corpus = training_recordings(args.corpus, every)
    corpus["generated_s"] = None if t_gen is None else round(t_gen, 2)
    frames = {f: stack_frames(train, f) for f, _ in MODELS}
    console.print(f"{corpus['recordings']} recordings, {len(train)} for training: "
                  f"{frames[POSTURE].shape[0]} frames (read {corpus['read_s']} s, "
                  f"derive {corpus['derive_s']} s)")

    training, model5 = bench_training(frames, args.epochs, args.threads, rbf_units, console)
    Z = model5.transform(frames[POSTURE])
    smooth = bench_smoothness(model5, Z, args.repeats, console)
    geo = bench_geodesics(model5, Z, args.pairs, console)

    result: dict[str, Any] = {
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "platform": platform.platform(), "load_average": list(os.getloadavg())},
        "versions": {"synpipe": version("synpipe"), "torch": torch.__version__, "numpy": np.__version__,
                     "scipy": version("scipy"), "scikit-learn": version("scikit-learn"),
                     "stochman": version("stochman")},
        "quick": bool(args.quick),
        "threads": {"torch_default_threads": default_threads, "torch_threads_used": torch.get_num_threads(),
                    "synergy_vae_n_threads": SynergyVAE().n_threads,
                    "note": "ours' fit sets n_threads (class default 1) during training; the peers, the "
                            "decoding and the geodesics run on torch_threads_used"},
        "corpus": corpus,
        "settings": {"epochs": args.epochs, "pairs": args.pairs, "repeats": args.repeats,
                     "rbf_units": rbf_units, "recordings_every": every,
                     "vae": {"hidden": list(HIDDEN), "batch_size": 128, "dtype": "float64", "lr": 1e-3,
                             "decoder_std": 0.1, "l1": 1e-7, "grad_clip": 1.0},
                     "peer": "plain PyTorch loop: same layers, tanh, Adam 1e-3, batch 128, float64, same "
                             "threads; Gaussian NLL (fixed std 0.1) + KL schedule + L1 1e-7, clip 1; "
                             "minimal peer: no L1, no clipping",
                     "timer": "time.perf_counter"},
        "training": training,
        "smoothness": smooth,
        "geodesics": geo,
    }
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(result, indent=2) + "\n")
    print_tables(result, console)
    console.print(f"written {out_path}")


if __name__ == "__main__":
    main()
