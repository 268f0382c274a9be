"""generate: motions made in synergy space, written as ordinary recordings (seeds 003, 004).

Per fitted model with a ``generate`` section, for every test recording that has one:

Kind-agnostic: the ``kind`` stored in ``model.npz`` names the adapter (:mod:`synpipe.models`)
whose ``generate`` makes the motions; what each kind makes:

- ``pca``: the grasp path mean posture -> open hand (first frame) -> grasp (last frame),
  piecewise linear in the synergy coefficients (seed 004, 2.3);
- ``manipulation``: the reference grasp -> each boundary configuration of the manipulation
  and back, linear in the extended basis (seed 003);
- ``mfpca``: the motion from the recording's first K scores, and new motions at +-2 SD of
  each score (seed 004, 2.5);
- ``ae`` / ``vae`` / ``gplvm``: reconstruction, straight latent lines and geodesics between the key
  configurations of segmented demonstrations (seed 000, V-C; :mod:`synpipe.models._latent`);
- ``cvae``: postures for the grasp type and size of every test grasp (seed 001).

Generated postures are clipped to the joint limits (the frames that needed it are counted);
where a human demonstration exists the generated motion is compared with it (MSE, and the
error in % of the demonstration's largest absolute value, after resampling to its length).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from synpipe.core.align import resample
from synpipe.engine.context import StageContext
from synpipe.errors import StageError
from synpipe.io.model_store import load_model
from synpipe.io.store import read_recordings, write_recordings
from synpipe.models import KINDS, adapter, kind_spec
from synpipe.recording import Units
from synpipe.stages._common import read_json, read_limits, write_json


def run(ctx: StageContext) -> None:
    ds, model_name = ctx.vars["dataset"], ctx.vars["model"]
    gc = ctx.params[f"datasets.{ds}.models.{model_name}.generate"]
    assign = read_json(ctx.inputs["split"])["assignment"]
    test_ids = sorted(k for k, v in assign.items() if v == "test")
    recs = read_recordings(ctx.inputs["recordings"], test_ids)
    with load_model(ctx.inputs["model"]) as z:
        kind = z.kind
        spec = kind_spec(kind)
        if not spec.generates:
            raise StageError(f"{ds}/{model_name}: expected a model that generates ("
                             + ", ".join(k for k, s in KINDS.items() if s.generates) + f"), got kind {kind}")
        lo, hi = (read_limits(ctx.inputs["limits"], recs[0].joint_names) if recs
                  else (np.zeros(0), np.zeros(0)))
        made = adapter(kind).generate(ctx, z, recs, gc, lo, hi)
    if made is None:  # the adapter wrote the outputs itself
        return
    if not made:
        raise StageError(f"{ds}/{model_name}: expected test recordings to generate from, got none")
    rows, example = [], None
    for one in made:
        g, demo, clipped = one.rec, one.demo, one.clipped
        row: dict[str, Any] = {"id": g.id, "source": g.meta["source_recording"], "kind": g.meta["generated"],
                               "n_frames": g.n_frames, "clipped_frames": clipped}
        if demo is not None:
            gen = resample(g.values[one.compare_from:], demo.shape[0])
            err = gen - demo
            m = float(np.mean(err ** 2))
            row.update({"mse": m, "error_pct": float(100 * np.sqrt(m) / np.max(np.abs(demo)))})
            if example is None:
                span = float(g.time[-1]) if one.span_s is None else one.span_s  # the demonstration's
                example = {"id": g.meta["source_recording"], "time": np.linspace(0.0, span, demo.shape[0]),
                           "recorded": demo, "reconstructed": gen, "joint_names": np.array(g.joint_names),
                           "n_synergies": -1, "units": g.units.value}
        rows.append(row)
    write_recordings(ctx.out / "generated.h5", [one.rec for one in made])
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
