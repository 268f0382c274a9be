"""grasp: execute a dataset's grasps in MuJoCo and judge them (issue 16; seed 002, IV-B).

Per dataset with a ``grasp`` section: every recording (recorded, or retargeted onto a robot hand)
and, with ``grasp.generated``, every motion that model generated, is executed on the simulated
hand and its object (:mod:`synpipe.grasp.simulate`), one task per grasp.  Outputs:

- ``grasp.parquet``: a row per grasp (ε, success, contacts, interpenetration, the verdict, CPU
  seconds and the share inside ``mj_step``);
- ``grasp.json``: the hand, the parameters, success rates and ε per source and grasp type;
- ``pictures/``: the best grasp of every grasp type and source, drawn.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import pandas as pd

from synpipe.engine.context import Failure, StageContext, raise_or_quarantine
from synpipe.errors import StageError
from synpipe.grasp.draw import grasp_picture
from synpipe.grasp.jobs import (
    SIM_KEYS,
    GraspJob,
    HandSpec,
    build_hand,
    grasp_jobs,
    hand_spec,
    run_grasp_job,
    sim_params,
)
from synpipe.grasp.objects import load_objects
from synpipe.grasp.simulate import GraspResult, SimParams
from synpipe.io.store import read_recordings
from synpipe.stages._common import read_json, section, show_model_warnings, write_json


def run(ctx: StageContext) -> None:
    ds = ctx.vars["dataset"]
    gc = section(ctx.params, f"datasets.{ds}.grasp.")
    catalogue = load_objects(ctx.inputs["objects"])
    ids = None
    if gc["recordings"] == "test":
        ids = sorted(k for k, v in read_json(ctx.inputs["split"])["assignment"].items() if v == "test")
    recs = read_recordings(ctx.inputs["recordings"], ids)
    gen_path = ctx.inputs.get("generated")
    generated = read_recordings(gen_path) if gen_path is not None else []
    made_by = (ctx.params.get(f"datasets.{ds}.retarget") or {}).get("generated")
    spec = hand_spec(gc, ctx.params.get(f"datasets.{ds}.retarget"), ctx.inputs.get("urdf"))
    hand = build_hand(spec)
    show_model_warnings(ctx, hand.warnings)
    params = sim_params(gc)
    classes = dict(gc["classes"])
    if made_by:  # a retargeted dataset of generated motions: its recordings are the generated ones
        jobs, bad = grasp_jobs([], recs, catalogue, model=str(made_by), classes=classes)
    else:
        jobs, bad = grasp_jobs(recs, generated, catalogue, model=gc["generated"], classes=classes)
    unusable = [Failure(item, msg) for item, msg in bad]
    raise_or_quarantine(unusable, ctx.param("on_error"))
    if not jobs:
        raise StageError(f"{ds}: expected grasps to execute, got no recordings")
    fn = functools.partial(run_grasp_job, hand=spec, params=params, classes=classes)
    results, failures = ctx.map(fn, jobs, desc=f"grasping on {spec.name}", labels=[j.where for j in jobs])
    raise_or_quarantine(failures, ctx.param("on_error"))
    failures = unusable + failures
    done = [(j, r) for j, r in zip(jobs, results, strict=True) if r is not None]
    if not done:
        raise StageError(f"{ds}: every grasp failed to run")
    table = pd.DataFrame([{"dataset": ds, **row} for _, (row, _) in done])
    table.to_parquet(ctx.out / "grasp.parquet", index=False)
    pictures = _pictures(ctx.out / "pictures", done, spec, params, int(gc["pictures"]))
    summary: dict[str, Any] = {"dataset": ds, "hand": spec.name, "hand_source": build_hand(spec).source,
                               "assumptions": list(build_hand(spec).assumptions),
                               "params": {k: gc[k] for k in SIM_KEYS}, "n_grasps": len(table),
                               "n_failed": len(failures),
                               "failed": [{"item": f.item, "message": f.message} for f in failures],
                               "by_source": {}, "pictures": pictures}
    for src, g in table.groupby("source"):
        summary["by_source"][str(src)] = {
            "n": len(g), "success_rate": float(g.success.mean()), "epsilon_mean": float(g.epsilon.mean()),
            "epsilon_by_type": {str(t): float(v) for t, v in g.groupby("grasp_type").epsilon.mean().items()}}
    # time-weighted over the grasps: the share of all grasp time spent inside mj_step
    weights = table.seconds / max(float(table.seconds.sum()), 1e-12)
    summary["mj_step_share"] = float((table.step_share * weights).sum())
    write_json(ctx.out / "grasp.json", summary)
    ok = float(table.success.mean())
    ctx.note(f"{len(table)} grasp(s) on {spec.name}: {100 * ok:.0f} % held the shake test, "
             f"mean ε {table.epsilon.mean():.3f}")


def _pictures(folder: Path, done: list[tuple[GraspJob, tuple[dict[str, Any], GraspResult]]], spec: HandSpec,
              params: SimParams, per_group: int) -> list[dict[str, Any]]:
    """The ``per_group`` best grasps (held first, then by ε) of every source and grasp type, drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    out: list[dict[str, Any]] = []
    if per_group == 0:
        return out
    hand = build_hand(spec)
    groups: dict[tuple[str, str], list[tuple[GraspJob, dict[str, Any], GraspResult]]] = {}
    for job, (row, res) in done:
        groups.setdefault((row["source"], row["grasp_type"]), []).append((job, row, res))
    for (src, gtype), items in sorted(groups.items()):
        items.sort(key=lambda it: (not it[1]["success"], -it[1]["epsilon"], it[1]["recording"]))
        for job, row, res in items[:per_group]:
            img, how = grasp_picture(hand, job.object, res, params)
            name = f"{src.replace(':', '_')}__{gtype}__{row['recording']}.png"
            plt.imsave(folder / name, img)
            out.append({"file": name, "source": src, "grasp_type": gtype, "recording": row["recording"],
                        "object": row["object"], "epsilon": row["epsilon"], "success": bool(row["success"]),
                        "verdict": row["verdict"], "drawn_with": how})
    return out
