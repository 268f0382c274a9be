"""The hyper-parameter search behind the VAE's default layer widths: ``make bench`` ->
reports/bench/vae_widths.json and a table.

Seed 000 (IV-A) chose its layer widths by a hyper-parameter search it does not report.  This
is ours, small and recorded: a posture VAE (latent 5) and a posture+velocity VAE (latent 10)
on the bimanual motions of the demo corpus (``--size``, default small), trained on the
training split for every candidate ``hidden`` pair (the encoder is D -> h1 -> h2 -> latent,
the decoder its mirror), scored by the reconstruction MSE of the posture joints on the
validation split (rad²).  The winner is what ``hidden`` defaults to in synpipe.config
(see docs/neural.md); the search is re-run here so that a change shows.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from synpipe.core.features import stack_frames  # noqa: E402
from synpipe.core.split import split_recordings  # noqa: E402
from synpipe.core.vae import SynergyVAE  # noqa: E402
from synpipe.demo.corpus import DemoSize, generate_bimanual  # noqa: E402
from synpipe.stages.derive import derive_recording  # noqa: E402

OUT = REPO / "reports" / "bench" / "vae_widths.json"
CANDIDATES = ((16, 8), (32, 16), (64, 32), (128, 64), (256, 128))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", choices=["small", "full"], default="small")
    ap.add_argument("--epochs", type=int, default=300)
    ap.add_argument("--quick", action="store_true", help="a smoke run: 20 epochs, 2 candidates")
    args = ap.parse_args()
    epochs = 20 if args.quick else args.epochs
    candidates = CANDIDATES[1:3] if args.quick else CANDIDATES
    recs = [derive_recording(r, window=21, polyorder=3, max_gap=10)
            for r, _ in generate_bimanual(DemoSize(args.size))]
    assign = split_recordings([r.id for r in recs], [str(r.meta["task"]) for r in recs], (2, 1, 1), 0)
    by = {s: [r for r in recs if assign[r.id] == s] for s in ("train", "val")}
    rows: list[dict[str, Any]] = []
    for features, latent in (("posture", 5), ("posture_velocity", 10)):
        Xtr, Xval = (stack_frames(by[s], features) for s in ("train", "val"))
        for hidden in candidates:
            t0 = time.perf_counter()
            model = SynergyVAE(n_latent=latent, hidden=hidden, epochs=epochs, seed=0).fit(Xtr)
            dt = time.perf_counter() - t0
            mse = float(np.mean((model.reconstruct(Xval)[:, :14] - Xval[:, :14]) ** 2))
            rows.append({"features": features, "latent": latent, "hidden": list(hidden), "val_mse": mse,
                         "train_s": dt, "epochs": epochs, "train_frames": int(Xtr.shape[0])})
            Console().print(f"{features} {hidden}: val MSE {mse:.5f} rad², {dt:.1f} s")
    best = {f: min((r for r in rows if r["features"] == f), key=lambda r: r["val_mse"])["hidden"]
            for f in ("posture", "posture_velocity")}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=OUT.parent, delete=False, suffix=".tmp") as fh:
        json.dump({"size": args.size, "epochs": epochs, "rows": rows, "best": best}, fh, indent=2)
    Path(fh.name).replace(OUT)
    t = Table(title=f"VAE layer widths, {args.size} corpus, {epochs} epochs (validation MSE, rad²)")
    for c in ("features", "latent", "hidden", "val MSE", "train s"):
        t.add_column(c)
    for r in rows:
        t.add_row(r["features"], str(r["latent"]), str(tuple(r["hidden"])), f"{r['val_mse']:.5f}",
                  f"{r['train_s']:.1f}")
    Console().print(t)
    Console().print(f"best: {best}; written {OUT.relative_to(REPO)}")


if __name__ == "__main__":
    main()
