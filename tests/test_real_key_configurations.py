"""Motions between key configurations (seed 000, V-C) from a real glove log and its annotation.

The ltaquet log ``01_11_ex03-rad-004-grasp-su04.txt`` in ../shared/data/real/cyberglove has an
interval annotation beside it (rest, reach-overopen-closing, grasp, retract-opening, rest): its
boundaries are the key configurations.  A small VAE trained on the log itself gives the latent
space; straight lines and geodesics between the key configurations, re-timed by the
minimum-jerk law, must follow the real grasp far better than holding the first posture, with
every geodesic's energy no larger than its straight line's.
"""

from __future__ import annotations

import numpy as np
import torch
from conftest import SHARED_REAL, needs_real

from synpipe.core.generate import key_frames, timed_segments
from synpipe.core.riemann import curve_energy, geodesic, straight_line
from synpipe.core.vae import SynergyVAE
from synpipe.stages.ingest import read_file

LOG = "01_11_ex03-rad-004-grasp-su04.txt"


@needs_real
def test_key_configurations_of_a_real_annotated_glove_log() -> None:
    root = SHARED_REAL / "cyberglove" / "ltaquet"
    recs, kind = read_file(root / LOG, root=root, fmt=None, joints=None, options={})
    assert kind == "recording"
    rec = recs[0]
    segs = rec.meta["segments"]
    assert [s["label"] for s in segs] == [".rest", "reach-overopen-closing", ".grasp", "retract-opening",
                                          ".rest"]
    keys = key_frames(rec.time, segs)
    assert keys.tolist() == [0, 24, 81, 164, 233, 281]  # the annotation's 1-based starts, and its end
    # the annotated part of the log (frames 1..282) with its measured frames
    X = rec.values[: keys[-1] + 1]
    assert np.isfinite(X).all()
    torch.manual_seed(0)
    model = SynergyVAE(n_latent=2, hidden=(32, 16), epochs=40, batch_size=64, rbf_units=20, seed=0).fit(X)
    Z = model.transform(X)[keys]
    f64 = torch.float64
    geos = [geodesic(model.decoder_torch, Z[i], Z[i + 1], 30, max_iter=300, tol=1e-6, fallback="minimise",
                     dtype=f64) for i in range(len(keys) - 1)]
    for i, g in enumerate(geos):
        line = curve_energy(model.decoder_torch, straight_line(Z[i], Z[i + 1], 30, dtype=f64))
        assert g.energy <= float(line) * (1 + 1e-6), (i, g.energy, float(line))
    hold = float(np.mean((X - X[0]) ** 2))  # the baseline: the hand kept at the first key posture
    for path in (lambda i, s: Z[i] + s[:, None] * (Z[i + 1] - Z[i]), lambda i, s: geos[i].evaluate(s)):
        latent = timed_segments(rec.time, keys, path)
        assert latent.shape == (keys[-1] + 1, 2)
        q = model.inverse_transform(latent)
        # motions through the real key configurations follow the real grasp: much closer to it than
        # holding still, and not far from the VAE's own reconstruction of it
        mse = float(np.mean((q - X) ** 2))
        recon = float(np.mean((model.reconstruct(X) - X) ** 2))
        assert mse < 0.5 * hold, (mse, hold)
        assert mse < recon + 0.5 * (hold - recon), (mse, recon, hold)
        speed = np.linalg.norm(np.diff(latent, axis=0), axis=1)
        assert speed[0] < 0.05 * speed.max()  # starts at rest
