"""grasp_learning: seed 004's network + PI² in synergy space, on the simulated hand (issue 16).

Per dataset whose ``grasp`` section has ``learning``: the final posture of every recording is
projected onto the first ``k`` synergies of the named PCA model; a network
(:class:`synpipe.grasp.learning.SynergyNet`) learns those coefficients from the object's features
on the recordings of every object but the held-out ones; for each held-out object (and grasp
type) the network's coefficients start PI² on the simulated hand.  Each (object, grasp type) is
one task.  Outputs: ``grasp_learning.parquet`` (a row per update: the mean's cost, ε and
success, the samples' success rate), ``learning.json`` (the network's training and held-out
coefficient errors, what was held out, the PI² settings).
"""

from __future__ import annotations

import functools
from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from synpipe.core.pca import PosturalSynergies
from synpipe.engine.context import StageContext, raise_or_quarantine
from synpipe.errors import StageError
from synpipe.grasp.jobs import HandSpec, build_hand, hand_spec, hand_trajectory, sim_params
from synpipe.grasp.learning import FAIL_COST, SynergyNet, object_features, pi2
from synpipe.grasp.objects import GraspObject, load_objects
from synpipe.grasp.simulate import SimParams, execute_grasp
from synpipe.io.model_store import load_model
from synpipe.io.store import read_recordings
from synpipe.recording import Recording
from synpipe.stages._common import read_limits, section, show_model_warnings, write_json


@dataclass(frozen=True)
class _Task:
    object: GraspObject
    grasp_type: str
    theta0: np.ndarray
    recorded_theta: np.ndarray      # the coefficients of the object's own recordings (mean)
    open_posture: np.ndarray        # the trajectory's first frame (the type's mean open hand)
    duration_s: float
    rate_hz: float
    joint_names: tuple[str, ...]


def _posture(pca: PosturalSynergies, theta: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.clip(pca.inverse_transform(np.atleast_2d(theta))[0], lo, hi)


def _learn_one(task: _Task, *, pca: PosturalSynergies, lo: np.ndarray, hi: np.ndarray, hand: HandSpec,
               params: SimParams, lc: dict[str, Any], sigma0: np.ndarray, classes: dict[str, str]
               ) -> list[dict[str, Any]]:
    h = build_hand(hand)
    n = max(2, int(round(task.duration_s * task.rate_hz)) + 1)
    t = np.linspace(0.0, task.duration_s, n)
    s = 0.5 - 0.5 * np.cos(np.pi * t / task.duration_s)  # a smooth closing from the open hand

    def execute(theta: np.ndarray) -> tuple[float, bool]:
        q = task.open_posture + s[:, None] * (_posture(pca, theta, lo, hi) - task.open_posture)
        x = hand_trajectory(h, task.joint_names, q, f"{task.object.name}/{task.grasp_type}")
        r = execute_grasp(h, task.object, x, t, grasp_type=task.grasp_type, params=params, classes=classes)
        return r.epsilon, r.success

    first, steps = pi2(task.theta0, execute, sigma0=sigma0, samples=int(lc["samples"]),
                       updates=int(lc["updates"]), decay=float(lc["decay"]),
                       sensitivity=float(lc["sensitivity"]), seed=int(lc["seed"]))
    rows = [{"object": task.object.name, "grasp_type": task.grasp_type, "update": 0, "cost": first[0],
             "epsilon": first[1], "success": first[2], "sample_success_rate": np.nan,
             "theta": task.theta0.tolist(),
             "theta_error": float(np.linalg.norm(task.theta0 - task.recorded_theta))}]
    for st in steps:
        rows.append({"object": task.object.name, "grasp_type": task.grasp_type, "update": st.update,
                     "cost": st.cost, "epsilon": st.epsilon, "success": st.success,
                     "sample_success_rate": float(np.mean(st.costs < FAIL_COST / 2)),
                     "theta": st.new_theta.tolist(),
                     "theta_error": float(np.linalg.norm(st.new_theta - task.recorded_theta))})
    return rows


def _held_out(recs: list[Recording], asked: list[str] | None) -> list[str]:
    if asked is not None:
        return list(asked)
    by_type: dict[str, set[str]] = {}
    for r in recs:
        by_type.setdefault(str(r.meta.get("task")), set()).add(str(r.meta.get("object")))
    return sorted(sorted(objs)[-1] for objs in by_type.values() if len(objs) >= 2)


def run(ctx: StageContext) -> None:
    ds = ctx.vars["dataset"]
    gc = section(ctx.params, f"datasets.{ds}.grasp.")
    lc = dict(gc["learning"])
    catalogue = load_objects(ctx.inputs["objects"])
    recs = read_recordings(ctx.inputs["recordings"])
    with load_model(ctx.inputs["model"]) as z:
        if z.kind != "pca" or z["features"] != "posture":
            raise StageError(f"{ds}: grasp.learning.model: expected a pca model of postures, got kind "
                             f"{z.kind} on {z['features']}")
        k = int(z["n_synergies"])
        pca = PosturalSynergies.from_arrays(
            mean=np.asarray(z["mean"]), scale=np.asarray(z["scale"]), components=np.asarray(z["components"]),
            explained_variance=np.asarray(z["explained_variance"]),
            explained_variance_ratio=np.asarray(z["explained_variance_ratio"]))
    joints = recs[0].joint_names
    lo, hi = read_limits(ctx.inputs["limits"], joints)
    for r in recs:
        if r.meta.get("object") not in catalogue or not r.meta.get("task"):
            raise StageError(f"{r.meta.get('source_file', r.id)}: expected a grasp type and an object of the "
                             f"catalogue, got {r.meta.get('task')!r} on {r.meta.get('object')!r}")
    held = _held_out(recs, lc["held_out"])
    unknown = [o for o in held if o not in {str(r.meta["object"]) for r in recs}]
    if unknown:
        raise StageError(f"{ds}: grasp.learning.held_out: expected objects of the recordings, got {unknown}")
    types = sorted({str(r.meta["task"]) for r in recs})
    alpha = {r.id: pca.transform(r.values[-1:], k)[0] for r in recs}
    train = [r for r in recs if str(r.meta["object"]) not in held]
    test = [r for r in recs if str(r.meta["object"]) in held]
    if len(train) < 2 or not test:
        raise StageError(f"{ds}: grasp.learning: expected training recordings and held-out objects, got "
                         f"{len(train)} training and {len(test)} held-out recordings")
    X = np.stack([object_features(catalogue[str(r.meta["object"])], str(r.meta["task"]), types)
                  for r in train])
    Y = np.stack([alpha[r.id] for r in train])
    net = SynergyNet(hidden=int(lc["hidden"]), epochs=int(lc["epochs"]), seed=int(lc["seed"])).fit(X, Y)
    sigma0 = float(lc["sigma_init"]) * Y.std(axis=0)
    groups: dict[tuple[str, str], list[Recording]] = {}
    for r in test:
        groups.setdefault((str(r.meta["object"]), str(r.meta["task"])), []).append(r)
    tasks = []
    held_err = []
    for (obj, gtype), group in sorted(groups.items()):
        theta0 = net.predict(object_features(catalogue[obj], gtype, types)[None])[0]
        rec_theta = np.mean([alpha[r.id] for r in group], axis=0)
        held_err.append(float(np.linalg.norm(theta0 - rec_theta)))
        same_type = [r for r in recs if str(r.meta["task"]) == gtype]
        rate = Counter(round(float(np.median(np.diff(r.time))), 6) for r in same_type).most_common(1)[0][0]
        tasks.append(_Task(object=catalogue[obj], grasp_type=gtype, theta0=theta0, recorded_theta=rec_theta,
                           open_posture=np.mean([r.values[0] for r in same_type], axis=0),
                           duration_s=float(np.median([r.time[-1] - r.time[0] for r in same_type])),
                           rate_hz=1.0 / rate, joint_names=joints))
    spec = hand_spec(gc, ctx.params.get(f"datasets.{ds}.retarget"), ctx.inputs.get("urdf"))
    hand = build_hand(spec)
    show_model_warnings(ctx, hand.warnings)
    fn = functools.partial(_learn_one, pca=pca, lo=lo, hi=hi, hand=spec, params=sim_params(gc), lc=lc,
                           sigma0=sigma0, classes=dict(gc["classes"]))
    results, failures = ctx.map(fn, tasks, desc=f"PI² on {spec.name}",
                                labels=[f"{t.object.name}/{t.grasp_type}" for t in tasks])
    raise_or_quarantine(failures, ctx.param("on_error"))
    rows = [{"dataset": ds, "hand": spec.name, **row} for rs in results if rs is not None for row in rs]
    table = pd.DataFrame(rows)
    table.to_parquet(ctx.out / "grasp_learning.parquet", index=False)
    first = table[table["update"] == 0]
    last = table[table["update"] == table["update"].max()]
    write_json(ctx.out / "learning.json", {
        "dataset": ds, "hand": build_hand(spec).name, "model": lc["model"], "n_synergies": k,
        "held_out": held, "n_train_recordings": len(train), "grasp_types": types,
        "network": {"hidden": int(lc["hidden"]), "epochs": int(lc["epochs"]), "train_mse": net.train_mse_,
                    "held_out_theta_error": float(np.mean(held_err)),
                    "train_theta_spread": float(np.mean(np.linalg.norm(Y - Y.mean(axis=0), axis=1)))},
        "pi2": {k2: lc[k2] for k2 in ("updates", "samples", "sigma_init", "decay", "sensitivity", "seed")},
        "sigma0": sigma0.tolist(),
        "network_success_rate": float(first.success.mean()), "network_epsilon": float(first.epsilon.mean()),
        "pi2_success_rate": float(last.success.mean()), "pi2_epsilon": float(last.epsilon.mean()),
        "n_failed": len(failures), "failed": [{"item": f.item, "message": f.message} for f in failures]})
    ctx.note(f"{len(tasks)} held-out object/type pair(s) on {spec.name}: success "
             f"{100 * first.success.mean():.0f} % (network) -> {100 * last.success.mean():.0f} % after "
             f"{int(lc['updates'])} PI² updates")
