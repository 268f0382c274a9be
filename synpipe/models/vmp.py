"""fit / evaluate / generate for kinematic synergy primitives (``kind: vmp``, seed 002).

Seed 002 (Starke & Asfour, "Kinematic Synergy Primitives", III and IV-A) on our data:

fit
    One static PCA synergy space (:class:`~synpipe.core.pca.PosturalSynergies`) over all
    training posture frames regardless of their timing, ``n_synergies`` = k synergies (seed 002:
    6).  Every training recording becomes a *synergy trajectory*
    ``s(t) = components[:k] @ ((q(t) - mean) / scale)``, shape (n_frames, k), with its own
    duration, and one :class:`~synpipe.core.vmp.VMP` of ``n_kernels`` kernels is fitted per grasp
    type (``meta["task"]``) on the trajectories of that type.  A type with a single training
    demonstration still gets a primitive, but its weight covariance is zero and it cannot be
    sampled (``"sampling": false`` in the export).  Per type the export also holds the
    least-squares line of the demonstrations' final synergy points on ``object_size_m``
    (``goal_from_object_size``: ``goal = intercept + slope * size``, one column per synergy;
    null with fewer than two distinct sizes), which the generate stage uses to adapt the goal
    to an object size.

evaluate
    Representation errors, seed 002 IV-A: every recording of a split is reproduced by the
    primitive of its grasp type (fitted on the training split), parameterised by the recording
    itself -- its start and goal, and for ``via3`` also three via-points at 1/4, 1/2 and 3/4 of
    the progress (:meth:`VMP.reproduce`) -- and compared at every time step, without time
    shifting.  Three errors, all in joint space so that the percentage is one of joint angle:

    - ``pca_error_pct``: the PCA synergy representation alone, ``decode(s)`` against the
      recorded joints ``q``;
    - ``primitive_error_pct`` (``method`` vmp): the primitive alone, ``decode(VMP(s))`` against
      ``decode(s)`` (the primitive's error on the synergy trajectory it represents, mapped to the joints);
    - ``combined_error_pct`` (``method`` vmp): both in sequence, ``decode(VMP(s))`` against ``q``.

    Each is :func:`~synpipe.core.vmp.error_pct`, 100 RMSE / peak, pooled over all time steps and
    joints of the recordings of one grasp type (column ``task``) or of all of them (``task``
    empty); the conditioning (``start_goal``, ``via3``) is in the column ``condition``.
    ``peak`` is the largest absolute joint angle over all 22 joints and all frames of the
    evaluated split's recordings ("the maximum finger joint angle"; the wrist is included, as
    in every other error of the project).  ``train`` rows are in-sample ("reproduction error on
    learned demonstrations", as seed 002 measures it), ``val`` / ``test`` rows held out.

    The kernel sweep (seed 002, Fig. 2) refits the primitives with K = 1..40 kernels and gives
    the error of the primitive alone (``kernel_sweep_error_pct``, K in ``n_kernels``) with start and goal
    only and with three via-points, on the training split (in-sample, the seed's measure) and
    on the test split.

    Peers (seed 002 names them; the ProMP and DMP of ``movement_primitives``,
    :mod:`synpipe.core.primitive_peers`): one ProMP and one DMP per grasp type from the *same*
    training trajectories, conditioned the same way on every evaluated recording (DMP: start
    and goal only; it has no via-points) and scored with the same three-part error in joint
    space (``primitive_error_pct`` and ``combined_error_pct`` with ``method`` promp or dmp).  The
    time spent fitting the peers (ProMP: ``ProMP.imitate`` on the trajectories resampled to the
    VMP's 100 phase points; DMP: ``DMP.imitate``), summed over the grasp types, is a note of the
    stage, not a metric (a re-run would write another number); ``bench/`` measures speed.  The
    peer rows are left out when ``movement_primitives`` is absent.

    The headline error of the model (``error_pct`` / ``mse`` at k synergies, the
    report's main table) is the combined error with three via-points, the condition of seed
    002's "combined reproduction error ... 5.9 %".

generate
    Per grasp type, from its primitive: the mean motion; three novel grasps from weights sampled
    from the type's weight distribution; the goal adapted to a smaller and a larger object
    (``goal_from_object_size`` at 0.75 x the smallest and 1.25 x the largest demonstrated size);
    "open first" from a flexed start (the mean primitive's posture halfway through the motion,
    with a via-point at 65 % progress at the demonstrations' mean open start, more open than
    the flexed start: the hand opens before it closes, seed 002 III-C); "thumb first" and
    "fingers first" (a via-point at 50 % progress projected from a joint-space posture with the
    thumb joints already at the goal and the other joints still at the start, and the
    converse); a regrasp between two variants of the type (via-point at 70 % progress at one
    test demonstration's final posture, goal at another's); and, for every test recording of
    the type, the primitive adapted to its start, goal and duration, compared with it.  Every
    motion is decoded to the joints, clipped to the joint limits and written as an ordinary
    recording.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.core.features import most_closed
from synpipe.core.generate import clip_to_limits
from synpipe.core.pca import PosturalSynergies, n_for_variance, reconstruction_curve
from synpipe.core.vmp import VMP, error_pct, goal_from_size, trajectory_band, via_point_from_joints
from synpipe.engine.context import StageContext
from synpipe.errors import StageError
from synpipe.io.model_store import save_model
from synpipe.io.store import read_recordings, write_recordings
from synpipe.models._metrics import Row, metrics_frame
from synpipe.models._report import ReportContext
from synpipe.recording import Recording, Units, group_of
from synpipe.stages._common import read_json, read_limits, write_json

__all__ = ["EXPORT_FORMAT", "evaluate", "find_primitive_export", "fit", "generate",
           "load_primitive_export", "primitive_trajectory", "write_trajectory"]

#: ``format`` of the exported ``model.json``.
EXPORT_FORMAT = "synpipe-synergy-primitives/1"
#: The reproduction conditions of seed 002, IV-A: metric name part -> number of via-points.
CONDITIONS = {"start_goal": 0, "via3": 3}
#: Numbers of kernels of the sweep (seed 002, Fig. 2).
SWEEP_KERNELS = tuple(range(1, 41))
#: Kernels per dimension of the peer primitives (seed 002 uses 20 for the VMP).
PEER_WEIGHTS = 20
#: Progress of the via-points of the generated behaviours.
OPEN_FIRST_AT, THUMB_FIRST_AT, REGRASP_AT = 0.65, 0.5, 0.7
N_SAMPLES = 3

Generated = tuple[Recording, np.ndarray | None, int]  # (recording, demonstration or None, clipped frames)
Item = tuple[str, np.ndarray, np.ndarray]  # (split, synergy trajectory, joint angles) of one recording
ViaList = Sequence[tuple[float, np.ndarray]]


# ----------------------------------------------------------------------------- loading helpers


def _split_ids(ctx: StageContext) -> dict[str, list[str]]:
    assign = read_json(ctx.inputs["split"])["assignment"]
    return {s: sorted(k for k, v in assign.items() if v == s) for s in ("train", "val", "test")}


def _motion(rec: Recording) -> tuple[np.ndarray, np.ndarray]:
    """Time (s, evenly spaced) and joint angles of a recording's measured frames.

    The VMP takes frames evenly spaced in time; frames with an unmeasured value are left out and,
    if that (or the source) leaves the time stamps uneven, the angles are linearly interpolated
    onto as many evenly spaced frames between the first and last measured one.
    """
    v = np.asarray(rec.measured, dtype=np.float64)
    ok = np.all(np.isfinite(v), axis=1)
    if ok.sum() < 2:
        raise StageError(f"{rec.meta.get('source_file', rec.id)}: expected at least 2 measured frames "
                         f"for a synergy trajectory, got {int(ok.sum())}")
    t, q = np.asarray(rec.time, dtype=np.float64)[ok], v[ok]
    grid = np.linspace(t[0], t[-1], t.shape[0])
    if np.max(np.abs(grid - t)) > 1e-6 * max(t[-1] - t[0], 1e-9):
        q = np.column_stack([np.interp(grid, t, q[:, j]) for j in range(q.shape[1])])
    return grid - grid[0], q


def _grasp_type(rec: Recording) -> str:
    g = group_of(rec.meta)
    if not g:
        raise StageError(f"{rec.meta.get('source_file', rec.id)}: expected a grasp type (meta task) for "
                         "a synergy primitive, got none")
    return g


def _typical_object(info: Mapping[str, Any]) -> tuple[str | None, float | None]:
    """The object a grasp type's demonstrations grasped most often (ties: by name), and its size:
    the object a generated grasp of that type is executed on (the grasp stage)."""
    objs = [o for o in info.get("demonstration_objects", []) if o is not None]
    if not objs:
        return None, None
    counts: dict[str, int] = {}
    for o in objs:
        counts[o] = counts.get(o, 0) + 1
    best = sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))[0][0]
    sizes = [s for o, s in zip(info["demonstration_objects"], info["demonstration_object_size_m"],
                               strict=True) if o == best and s is not None]
    return best, (float(sizes[0]) if sizes else None)


def _by_type(recs: Sequence[Recording]) -> dict[str, list[Recording]]:
    out: dict[str, list[Recording]] = {}
    for r in recs:
        out.setdefault(_grasp_type(r), []).append(r)
    return dict(sorted(out.items()))


def _pca_from(data: Mapping[str, Any]) -> PosturalSynergies:
    return PosturalSynergies.from_arrays(
        mean=np.asarray(data["mean"], dtype=np.float64), scale=np.asarray(data["scale"], dtype=np.float64),
        components=np.asarray(data["components"], dtype=np.float64),
        explained_variance=np.asarray(data["explained_variance"], dtype=np.float64),
        explained_variance_ratio=np.asarray(data["explained_variance_ratio"], dtype=np.float64))


class _Space:
    """Encoding to and decoding from the first k synergies (the posture PCA)."""

    def __init__(self, pca: PosturalSynergies, k: int) -> None:
        self.pca, self.k = pca, k

    def encode(self, q: np.ndarray) -> np.ndarray:
        out: np.ndarray = self.pca.transform(q, self.k)
        return out

    def decode(self, s: np.ndarray) -> np.ndarray:
        out: np.ndarray = self.pca.inverse_transform(np.atleast_2d(s))
        return out

    def project(self, q: np.ndarray) -> np.ndarray:
        """Synergy point of joint-space postures, via :func:`via_point_from_joints` (scaled units)."""
        sc = self.pca.scale_
        out: np.ndarray = via_point_from_joints(np.asarray(q) / sc, self.pca.mean_ / sc,
                                                self.pca.components_[: self.k])
        return out


def _rate_hz(recs: Sequence[Recording]) -> float:
    steps = np.concatenate([np.diff(np.asarray(r.time, dtype=np.float64)) for r in recs if r.n_frames > 1])
    return float(1.0 / np.median(steps)) if steps.size else 100.0


# ----------------------------------------------------------------------------- fit


def fit(ctx: StageContext, mc: dict[str, Any]) -> None:
    """Fit the PCA synergy space and one VMP per grasp type on the training split (see module)."""
    ds, model_name = ctx.vars["dataset"], ctx.vars["model"]
    if mc.get("features", "posture") != "posture":
        raise StageError(f"{ds}/{model_name}: expected features: posture for a vmp (primitives on posture "
                         f"synergy trajectories), got {mc['features']}")
    ids = _split_ids(ctx)
    recs = read_recordings(ctx.inputs["recordings"], ids["train"]) if ids["train"] else []
    if not recs:
        raise StageError(f"{ds}/{model_name}: expected training recordings, got none")
    motions = {r.id: _motion(r) for r in recs}
    X = np.vstack([q for _, q in motions.values()])
    pca = PosturalSynergies(standardize=bool(mc.get("standardize", False))).fit(X)
    n_all = pca.components_.shape[0]
    if mc["n_synergies"] == "auto":
        k = n_for_variance(pca.explained_variance_ratio_, mc["variance_threshold"])
    else:
        k = min(int(mc["n_synergies"]), n_all)
        if k < int(mc["n_synergies"]):
            ctx.note(f"n_synergies {mc['n_synergies']} asked for, but there are only {k} joints: using all")
    space = _Space(pca, k)
    joints = list(recs[0].joint_names)
    units = recs[0].units.value
    lo, hi = read_limits(ctx.inputs["limits"], joints)
    primitives: dict[str, dict[str, Any]] = {}
    for gtype, group in _by_type(recs).items():
        demos = [space.encode(motions[r.id][1]) for r in group]
        durations = [float(motions[r.id][0][-1]) for r in group]
        vmp = VMP(n_kernels=int(mc["n_kernels"])).fit(demos, durations)
        sizes = [float(r.meta.get("object_size_m", math.nan)) for r in group]
        primitives[gtype] = {
            **vmp.to_json(),
            "sampling": len(group) >= 2,
            "demonstrations": [r.id for r in group],
            "demonstration_object_size_m": [None if not math.isfinite(s) else s for s in sizes],
            "demonstration_objects": [None if r.meta.get("object") is None else str(r.meta["object"])
                                      for r in group],
            "goal_from_object_size": goal_from_size(sizes, np.stack([d[-1] for d in demos])),
            # the most closed final posture of the type's demonstrations, as a goal (issue 7)
            "goal_most_closed": demos[most_closed(np.stack([motions[r.id][1][-1] for r in group]))][-1]
            .tolist(),
        }
        if len(group) < 2:
            ctx.note(f"{gtype}: a single training demonstration; its primitive cannot be sampled")
    ratio = pca.explained_variance_ratio_
    save_model(ctx.out / "model.npz", "vmp", mean=pca.mean_, scale=pca.scale_,
               components=pca.components_, explained_variance=pca.explained_variance_,
               explained_variance_ratio=ratio, n_synergies=k, n_joints=len(joints), features="posture",
               feature_names=np.array(joints), joint_names=np.array(joints), units=units,
               limits_lo=lo, limits_hi=hi, n_train_frames=X.shape[0], n_train_recordings=len(recs),
               n_kernels=int(mc["n_kernels"]), primitives_json=json.dumps(primitives, sort_keys=True))
    write_json(ctx.out / "model.json", {
        "format": EXPORT_FORMAT, "dataset": ds, "model": model_name, "kind": "vmp", "features": "posture",
        "joint_names": joints, "units": units, "n_synergies": k,
        "mean": pca.mean_.tolist(), "scale": pca.scale_.tolist(), "components": pca.components_[:k].tolist(),
        "explained_variance": pca.explained_variance_[:k].tolist(),
        "explained_variance_ratio": ratio[:k].tolist(),
        "cumulative_explained_variance": float(ratio[:k].sum()),
        "reconstruction": "q = mean + scale * (components^T @ s); s = components @ ((q - mean) / scale)",
        "phase": "progress p in [0, 1] (0 start, 1 goal); via-points are (p, s); time t = p * duration / tau",
        "primitive": "s(p) = h(p) + psi(1 - p)^T w: h piecewise linear through start, via-points and goal "
                     "(each less the shape there), psi the normalised Gaussian kernels (centers, widths: "
                     "exp(-widths * (x - centers)^2)), w of shape (n_kernels, n_synergies); weight_cov is "
                     "the covariance of the row-major flattened w (synpipe.core.vmp.VMP)",
        "limits": {"lo": lo.tolist(), "hi": hi.tolist()},
        "rate_hz": _rate_hz(recs),
        "n_train_recordings": len(recs), "n_train_frames": int(X.shape[0]),
        "primitives": primitives,
    })
    from synpipe.models.pca import write_coefficients  # the synergy trajectory of every recording

    assign = read_json(ctx.inputs["split"])["assignment"]
    write_coefficients(ctx.out / "coefficients.h5", pca, k, "posture", assign,
                       read_recordings(ctx.inputs["recordings"], list(assign)))
    counts = ", ".join(f"{t}: {len(v['demonstrations'])}" for t, v in primitives.items())
    ctx.note(f"{k} synergies explain {100 * ratio[:k].sum():.1f} % of the training variance; "
             f"{len(primitives)} primitives of {int(mc['n_kernels'])} kernels ({counts} demonstrations)")


# ----------------------------------------------------------------------------- evaluate


def _pool(parts: Sequence[tuple[np.ndarray, np.ndarray]], peak: float) -> float:
    """:func:`error_pct` over all (reproduced, reference) pairs pooled."""
    return error_pct(np.vstack([a for a, _ in parts]), np.vstack([b for _, b in parts]), peak)


_Key = tuple[str, str, tuple[tuple[str, str], ...]]  # (split, metric, sorted qualifiers)


def _key(split: str, metric: str, **quals: str) -> _Key:
    return split, metric, tuple(sorted(quals.items()))


class _Scores:
    """Error parts by (split, metric, qualifiers), turned into pooled percentages: every part
    counts for all the split's recordings and for its grasp type (qualifier ``task``)."""

    def __init__(self) -> None:
        self.parts: dict[_Key, list[tuple[np.ndarray, np.ndarray]]] = {}

    def add(self, split: str, metric: str, gtype: str, y_hat: np.ndarray, y: np.ndarray,
            **quals: str) -> None:
        for key in (_key(split, metric, **quals), _key(split, metric, **quals, task=gtype)):
            self.parts.setdefault(key, []).append((y_hat, y))

    def rows(self, peaks: Mapping[str, float], k: int) -> list[Row]:
        return [(split, name, _pool(parts, peaks[split]), k, dict(quals))
                for (split, name, quals), parts in self.parts.items()]


def _peer_rows(train: dict[str, list[np.ndarray]], targets: dict[str, list[Item]], space: _Space,
               scores: _Scores) -> dict[str, float]:
    """ProMP / DMP reproductions of every target, scored into ``scores``; fit times by peer."""
    from synpipe.core import primitive_peers as peers  # movement_primitives only where it is used

    fit: dict[str, float] = {"promp": 0.0, "dmp": 0.0}
    for gtype, demos in train.items():
        tg = targets.get(gtype, [])
        if not tg:
            continue
        ys = [s for _, s, _ in tg]
        for cond, n_via in CONDITIONS.items():
            rep, t_fit = peers.promp_reproductions(demos, n_weights=PEER_WEIGHTS, n_via=n_via, targets=ys,
                                                   n_fit_steps=100)
            if n_via == 0:
                fit["promp"] += t_fit
            _score_reproductions("promp", cond, gtype, tg, rep, space, scores)
            got = peers.dmp_reproductions(demos, n_weights=PEER_WEIGHTS, n_via=n_via, targets=ys)
            if got is not None:
                fit["dmp"] += got[1]
                _score_reproductions("dmp", cond, gtype, tg, got[0], space, scores)
    return fit


def _score_reproductions(name: str, cond: str, gtype: str, targets: Sequence[Item],
                         reps: Sequence[np.ndarray], space: _Space, scores: _Scores) -> None:
    for (split, s, q), r in zip(targets, reps, strict=True):
        rd = space.decode(r)
        scores.add(split, "primitive_error_pct", gtype, rd, space.decode(s), method=name, condition=cond)
        scores.add(split, "combined_error_pct", gtype, rd, q, method=name, condition=cond)


def evaluate(ctx: StageContext, z: Any) -> None:
    """Representation errors, kernel sweep and peers (see the module docstring).

    Run on one BLAS thread: every matrix here is small (the ProMP's EM inverts 120 x 120 ones
    hundreds of times), where more threads only contend -- ten times slower on a busy machine
    -- and the fit times of the three primitives are measured under the same conditions.
    """
    from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]  # scikit-learn's

    with threadpool_limits(limits=1):
        _evaluate_vmp(ctx, z)


def _evaluate_vmp(ctx: StageContext, z: Any) -> None:
    ds, model_name = ctx.vars["dataset"], ctx.vars["model"]
    pca = _pca_from(z)
    k, units = int(z["n_synergies"]), str(z["units"])
    n_kernels = int(z["n_kernels"])
    prims = {t: VMP.from_json(v) for t, v in json.loads(str(z["primitives_json"])).items()}
    space = _Space(pca, k)
    ids = _split_ids(ctx)
    data: dict[str, dict[str, list[tuple[Recording, np.ndarray, np.ndarray]]]] = {}
    peaks: dict[str, float] = {}
    for split in ("train", "val", "test"):
        recs = read_recordings(ctx.inputs["recordings"], ids[split]) if ids[split] else []
        if not recs:
            continue
        per: dict[str, list[tuple[Recording, np.ndarray, np.ndarray]]] = {}
        for gtype, group in _by_type(recs).items():
            if gtype not in prims:
                ctx.note(f"{split}: grasp type {gtype} has no training demonstration: "
                         f"{len(group)} recording(s) not evaluated")
                continue
            per[gtype] = [(r, *_motion(r)) for r in group]
        if per:
            data[split] = per
            peaks[split] = float(max(np.max(np.abs(q)) for g in per.values() for _, _, q in g))
    if "test" not in data:
        raise StageError(f"{ds}: expected test recordings of a grasp type with a primitive, got none")

    rows: list[Row] = []
    ratio = pca.explained_variance_ratio_
    cum = np.cumsum(ratio)
    for kk in range(1, ratio.shape[0] + 1):
        rows += [("train", "explained_variance_ratio", float(ratio[kk - 1]), kk),
                 ("train", "cumulative_explained_variance", float(cum[kk - 1]), kk)]
    for thr in (85, 90):
        rows.append(("train", f"n_synergies_for_{thr}pct", n_for_variance(ratio, thr / 100), np.nan))

    scores = _Scores()
    traj: dict[str, dict[str, list[Item]]] = {}  # split -> grasp type -> items
    example: dict[str, Any] | None = None
    for split, per in data.items():
        n_rec = sum(len(g) for g in per.values())
        rows += [(split, "n_recordings", n_rec, np.nan), (split, "n_grasp_types", len(per), np.nan),
                 (split, "peak_joint_angle", peaks[split], np.nan)]
        if split != "train":
            Q = np.vstack([q for g in per.values() for _, _, q in g])
            curve = reconstruction_curve(pca, Q, Q.shape[1])
            rows += [(split, "cumulative_explained_variance", float(v), kk + 1)
                     for kk, v in enumerate(curve["cumulative_explained_variance"])]
        for gtype, motions in per.items():
            vmp = prims[gtype]
            for rec, _, q in motions:
                s = space.encode(q)
                sd = space.decode(s)
                traj.setdefault(split, {}).setdefault(gtype, []).append((split, s, q))
                scores.add(split, "pca_error_pct", gtype, sd, q)
                for cond, n_via in CONDITIONS.items():
                    rd = space.decode(vmp.reproduce(s, n_via=n_via))
                    scores.add(split, "primitive_error_pct", gtype, rd, sd, method="vmp", condition=cond)
                    scores.add(split, "combined_error_pct", gtype, rd, q, method="vmp", condition=cond)
                    if split == "test" and n_via == 3 and example is None:
                        example = {"id": rec.id, "time": _motion(rec)[0], "recorded": q, "reconstructed": rd,
                                   "joint_names": np.array(rec.joint_names), "n_synergies": k, "units": units}
    rows += scores.rows(peaks, k)
    # the headline: both representations in sequence, conditioned like seed 002 (three via-points)
    for split in data:
        if split == "train":
            continue
        parts = scores.parts[_key(split, "combined_error_pct", method="vmp", condition="via3")]
        m = float(np.mean(np.vstack([(a - b) ** 2 for a, b in parts])))
        rows += [(split, "mse", m, k), (split, "error_pct", 100 * np.sqrt(m) / peaks[split], k)]

    # the kernel sweep, from the training trajectories
    train = {g: [s for _, s, _ in v] for g, v in traj["train"].items()} if "train" in traj else {}
    durations = {g: [float(_motion(r)[0][-1]) for r, _, _ in data["train"][g]] for g in train}
    sweep: dict[str, np.ndarray] = {f"sweep_{split}_{cond}": np.empty(len(SWEEP_KERNELS))
                                    for split in ("train", "test") if split in traj for cond in CONDITIONS}
    for i, K in enumerate(SWEEP_KERNELS):
        fitted = {g: VMP(n_kernels=K).fit(demos, durations[g]) for g, demos in train.items()}
        for key, errs in sweep.items():
            split, cond = key.split("_", 2)[1:]
            parts = [(space.decode(vm.reproduce(s, n_via=CONDITIONS[cond])), space.decode(s))
                     for g, vm in fitted.items() for _, s, _ in traj[split].get(g, [])]
            errs[i] = _pool(parts, peaks[split])
            rows.append((split, "kernel_sweep_error_pct", float(errs[i]), k,
                         {"method": "vmp", "condition": cond, "n_kernels": K}))

    from synpipe.core.primitive_peers import peers_available

    if train and peers_available():
        targets: dict[str, list[Item]] = {}
        for of_split in traj.values():
            for g, items in of_split.items():
                targets.setdefault(g, []).extend(items)
        peer_scores = _Scores()
        fit = _peer_rows(train, targets, space, peer_scores)
        rows += peer_scores.rows(peaks, k)
        # wall-clock times are no metrics (a re-run would differ byte for byte): said, not written
        ctx.note("peer fit times (summed over the grasp types): "
                 + ", ".join(f"{name} {t:.2f} s" for name, t in fit.items()))
    else:
        ctx.note("movement_primitives not installed: no ProMP / DMP peer rows (pip install 'synpipe[bench]')")

    df = metrics_frame(rows, dataset=ds, model=model_name, variant=f"vmp_{n_kernels}_kernels", units=units,
                       k_head=k)
    df.to_parquet(ctx.out / "metrics.parquet", index=False)
    if example is None:  # not reached: data["test"] holds at least one recording
        raise StageError(f"{ds}: expected test recordings to evaluate on, got none")
    example.update(_band_arrays(prims, traj.get("train", {})))
    example.update({"sweep_kernels": np.array(SWEEP_KERNELS), **sweep})
    np.savez(ctx.out / "example.npz", **example)
    test = df[df.split == "test"]
    test = test[test.task.isna() & (test.method.isna() | (test.method == "vmp"))]
    v = {(m, c if isinstance(c, str) else ""): x for m, c, x in zip(test.metric, test.condition, test.value,
                                                                      strict=True)}
    ctx.note(f"test: PCA {v['pca_error_pct', '']:.2f} %, VMP {v['primitive_error_pct', 'start_goal']:.2f} % "
             f"(start/goal) / {v['primitive_error_pct', 'via3']:.2f} % (3 via-points), combined "
             f"{v['combined_error_pct', 'start_goal']:.2f} / {v['combined_error_pct', 'via3']:.2f} % of the "
             "largest joint angle")


def _band_arrays(prims: Mapping[str, VMP], train: Mapping[str, list[Item]],
                 n: int = 100) -> dict[str, np.ndarray]:
    """Per grasp type the training trajectories on a common progress grid, mean and SD of the primitive."""
    types = sorted(prims)
    p = np.linspace(0.0, 1.0, n)
    d = next(iter(prims.values())).n_dims_
    n_max = max([len(train.get(t, [])) for t in types] + [1])
    demos = np.full((len(types), n_max, n, d), np.nan)
    mean = np.empty((len(types), n, d))
    sd = np.empty((len(types), n, d))
    for i, t in enumerate(types):
        for j, (_, s, _) in enumerate(train.get(t, [])):
            src = np.linspace(0.0, 1.0, s.shape[0])
            demos[i, j] = np.column_stack([np.interp(p, src, s[:, c]) for c in range(d)])
        mean[i], sd[i] = trajectory_band(prims[t], p)
    return {"band_types": np.array(types), "band_progress": p, "band_demos": demos, "band_mean": mean,
            "band_sd": sd, "band_duration": np.array([prims[t].duration_ for t in types])}


# ----------------------------------------------------------------------------- generate


def _gen_rec(rid: str, joints: Sequence[str], units: Units, t: np.ndarray, q: np.ndarray,
             meta: Mapping[str, Any]) -> Recording:
    plain = {k: v for k, v in meta.items() if isinstance(v, (str, int, float, bool, list))}
    return Recording(id=rid, joint_names=tuple(joints), time=t, values=q, units=units, meta=plain)


def generate(ctx: StageContext, z: Any, recs: list[Recording], gc: dict[str, Any], lo: np.ndarray,
                 hi: np.ndarray) -> None:
    """Grasps generated per grasp type (see the module) -> generated.h5, generate.json, example.npz."""
    ds, model_name = ctx.vars["dataset"], ctx.vars["model"]
    pca = _pca_from(z)
    k, units = int(z["n_synergies"]), str(z["units"])
    space = _Space(pca, k)
    exported = json.loads(str(z["primitives_json"]))
    prims = {t: VMP.from_json(v) for t, v in exported.items()}
    joints = [str(j) for j in z["joint_names"]]
    thumb = np.array(["thumb" in j.lower() for j in joints])
    by_type = _by_type(recs)
    rate = _rate_hz(recs) if recs else 100.0
    made: list[Generated] = []
    adapt: list[tuple[str, np.ndarray, np.ndarray, list[tuple[float, np.ndarray]]]] = []
    notes: list[str] = []

    def emit(rid: str, gtype: str, kind: str, *, start: np.ndarray | None = None,
             goal: np.ndarray | None = None, via: ViaList = (), tau: float = 1.0, w: np.ndarray | None = None,
             n_steps: int | None = None, demo: np.ndarray | None = None,
             meta: Mapping[str, Any] | None = None, label: str | None = None) -> None:
        vmp = prims[gtype]
        n = n_steps or max(2, int(round(vmp.duration_ / tau * rate)) + 1)
        t, s = vmp.trajectory(start=start, goal=goal, via=via, tau=tau, n_steps=n, w=w)
        q, clipped = clip_to_limits(space.decode(s), lo, hi)
        info = {"task": gtype, **(meta or {}), "generated": kind, "primitive": gtype, "tau": float(tau),
                "via_progress": [float(p) for p, _ in via], "rate_hz": float((n - 1) / t[-1])}
        info.setdefault("source_recording", f"primitive:{gtype}")
        made.append((_gen_rec(rid, joints, Units(units), t, q, info), demo, int(clipped.sum())))
        if label is not None and gtype == next(iter(prims)):
            tt, ss = vmp.trajectory(start=start, goal=goal, via=via, tau=tau, w=w)  # n_phase steps each
            adapt.append((label, tt, ss, [(p * vmp.duration_ / tau, np.asarray(v)) for p, v in via]))

    for gtype, vmp in prims.items():
        info = exported[gtype]
        s0, s1 = vmp.start_mean_, vmp.goal_mean_
        obj, obj_size = _typical_object(info)
        on = {"object": obj} if obj is not None else {}
        emit(f"{gtype}_mean", gtype, "vmp_mean", label="mean (τ = 1)", meta=on)
        emit(f"{gtype}_tau2", gtype, "vmp_tau", tau=2.0, label="τ = 2 (twice as fast)", meta=on)
        if info["sampling"]:
            for i, w in enumerate(vmp.sample(N_SAMPLES, seed=0)):
                emit(f"{gtype}_sample{i + 1}", gtype, "vmp_sample", w=w,
                     label="sampled weights" if i == 0 else None, meta=on)
        else:
            notes.append(f"{gtype}: one demonstration, no sampled grasps")
        line = info.get("goal_from_object_size")
        if line is not None:
            sizes = line["object_size_m"]
            for tag, size in (("smaller", 0.75 * min(sizes)), ("larger", 1.25 * max(sizes))):
                g = np.asarray(line["intercept"]) + np.asarray(line["slope"]) * size
                scale = {"object_scale": float(size) / obj_size} if obj_size else {}
                emit(f"{gtype}_goal_{tag}_object", gtype, "vmp_goal_object_size", goal=g,
                     meta={"object_size_m": float(size), **on, **scale},
                     label=f"goal: {tag} object ({1000 * size:.0f} mm)")
        else:
            notes.append(f"{gtype}: fewer than two object sizes, no size-adapted goals")
        emit(f"{gtype}_goal_most_closed", gtype, "vmp_goal_most_closed",
             goal=np.asarray(info["goal_most_closed"]), meta=on)
        flexed = vmp.at([0.5])[0]  # halfway through the mean closing: a partly flexed hand
        emit(f"{gtype}_open_first", gtype, "vmp_open_first", start=flexed, via=[(OPEN_FIRST_AT, s0)], meta=on,
             label=f"flexed start, open first (via at {OPEN_FIRST_AT:.0%})")
        if thumb.any() and not thumb.all():
            q0, q1 = space.decode(s0)[0], space.decode(s1)[0]
            for kind, q_mid in (("thumb_first", np.where(thumb, q1, q0)),
                                ("fingers_first", np.where(thumb, q0, q1))):
                emit(f"{gtype}_{kind}", gtype, f"vmp_{kind}", meta=on,
                     via=[(THUMB_FIRST_AT, space.project(q_mid))],
                     label=f"{kind.replace('_', ' ')} (via at {THUMB_FIRST_AT:.0%})" if kind == "thumb_first"
                     else None)
        else:
            notes.append(f"{gtype}: no thumb joints by name, no thumb / fingers first grasps")
        demos = [(r, *_motion(r)) for r in by_type.get(gtype, [])]
        finals = [space.encode(q[-1:])[0] for _, _, q in demos]
        if len(finals) >= 2:
            dist = np.array([[np.linalg.norm(a - b) for b in finals] for a in finals])
            i, j = (int(x) for x in np.unravel_index(np.argmax(dist), dist.shape))
            emit(f"{gtype}_regrasp", gtype, "vmp_regrasp", via=[(REGRASP_AT, finals[i])], goal=finals[j],
                 meta={**on, **({"object": str(demos[j][0].meta["object"])} if demos[j][0].meta.get("object")
                                 else {}), "regrasp_from": demos[i][0].id, "regrasp_to": demos[j][0].id},
                 label=f"regrasp (via at {REGRASP_AT:.0%})")
        else:
            notes.append(f"{gtype}: fewer than two test demonstrations, no regrasp")
        for r, t, q in demos:  # the primitive at each demonstration's start, goal and duration
            s = space.encode(q)
            meta = {kk: v for kk, v in r.meta.items() if isinstance(v, (str, int, float, bool))}
            emit(f"{r.id}_generated", gtype, "vmp_start_goal", start=s[0], goal=s[-1],
                 tau=vmp.duration_ / t[-1], n_steps=q.shape[0], demo=q,
                 meta={**meta, "source_recording": r.id})
    missing = sorted(set(by_type) - set(prims))
    if missing:
        notes.append(f"test grasp types without a primitive: {', '.join(missing)}")
    if not made:
        raise StageError(f"{ds}/{model_name}: expected primitives to generate from, got none")

    rows, example = [], None
    for g, demo, clipped in made:
        row: dict[str, Any] = {"id": g.id, "source": g.meta["source_recording"], "kind": g.meta["generated"],
                               "grasp_type": g.meta["primitive"], "n_frames": g.n_frames,
                               "duration_s": float(g.time[-1]), "clipped_frames": clipped}
        if demo is not None:
            m = float(np.mean((g.values - demo) ** 2))
            row.update({"mse": m, "error_pct": float(100 * np.sqrt(m) / np.max(np.abs(demo)))})
            if example is None:
                example = {"id": g.meta["source_recording"], "time": g.time, "recorded": demo,
                           "reconstructed": g.values, "joint_names": np.array(joints), "n_synergies": k,
                           "units": units}
        rows.append(row)
    write_recordings(ctx.out / "generated.h5", [g for g, _, _ in made])
    with_demo = [r for r in rows if "mse" in r]
    n_frames = sum(r["n_frames"] for r in rows)
    write_json(ctx.out / "generate.json", {
        "dataset": ds, "model": model_name, "kind": "vmp", "n_generated": len(rows),
        "n_with_demonstration": len(with_demo),
        "mse_mean": float(np.mean([r["mse"] for r in with_demo])) if with_demo else None,
        "error_pct_mean": float(np.mean([r["error_pct"] for r in with_demo])) if with_demo else None,
        "clipped_frames_pct": 100.0 * sum(r["clipped_frames"] for r in rows) / max(n_frames, 1),
        "units": units, "generated": rows, "notes": notes})
    arrays: dict[str, Any] = dict(example or {"id": "", "time": np.zeros(0), "recorded": np.zeros((0, 0)),
                                              "reconstructed": np.zeros((0, 0)), "joint_names": np.zeros(0),
                                              "n_synergies": k, "units": units})
    n_via = max([len(v) for *_, v in adapt] + [1])
    via_t = np.full((len(adapt), n_via), np.nan)
    via_y = np.full((len(adapt), n_via, k), np.nan)
    for i, (*_, via) in enumerate(adapt):
        for j, (tv, yv) in enumerate(via):
            via_t[i, j], via_y[i, j] = tv, yv
    arrays.update({"adapt_type": next(iter(prims)), "adapt_labels": np.array([a[0] for a in adapt]),
                   "adapt_time": np.array([a[1] for a in adapt]), "adapt_y": np.array([a[2] for a in adapt]),
                   "adapt_via_time": via_t, "adapt_via_y": via_y})
    np.savez(ctx.out / "example.npz", **arrays)
    for msg in notes:
        ctx.note(msg)
    ctx.note(f"{len(rows)} grasp(s) generated from {len(prims)} primitives, {len(with_demo)} compared with a "
             "demonstration")


# ----------------------------------------------------------------------------- the CLI's primitive mode


def load_primitive_export(path: Path) -> dict[str, Any]:
    """An exported primitive model (``model.json`` of a ``vmp`` fit, or its copy in the report)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise StageError(f"--model: expected an exported primitive JSON file, got no file {path}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise StageError(f"--model: expected an exported primitive JSON file, got {path} ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != EXPORT_FORMAT:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise StageError(f"--model: expected an exported primitive ({EXPORT_FORMAT}) in {path}, "
                         f"got format {got!r}")
    needed = ("joint_names", "n_synergies", "mean", "scale", "components", "explained_variance",
              "explained_variance_ratio", "primitives")
    missing = [k for k in needed if k not in data]
    if missing or not isinstance(data["primitives"], dict) or not data["primitives"]:
        raise StageError(f"--model: expected the keys {', '.join(needed)} (with at least one primitive) in "
                         f"{path}, got {'no ' + missing[0] if missing else 'no primitives'}")
    return data


def find_primitive_export(models_dir: Path) -> Path:
    """The single ``kind: vmp`` export in a report's ``models/`` folder."""
    found = []
    for p in sorted(Path(models_dir).glob("*.json")):
        try:
            kind = json.loads(p.read_text()).get("kind")
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError):
            continue
        if kind == "vmp":
            found.append(p)
    if len(found) != 1:
        got = "none" if not found else f"{len(found)} ({', '.join(p.name for p in found)})"
        raise StageError(f"--model: expected one exported vmp primitive in {models_dir}, got {got}; run the "
                         "pipeline first or name the file with --model")
    return found[0]


def _values(v: Any, name: str, space: _Space, nj: int, joint_space: bool) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64).ravel()
    want, what = (nj, "joint angles (rad, --joints)") if joint_space else (space.k, "synergy values")
    if a.shape[0] != want:
        raise StageError(f"{name}: expected {want} {what}, got {a.shape[0]}")
    if not np.all(np.isfinite(a)):
        raise StageError(f"{name}: expected finite values, got {a.tolist()}")
    return space.project(a) if joint_space else a


def primitive_trajectory(export: Mapping[str, Any], grasp_type: str, *,
                         start: Sequence[float] | None = None, goal: Sequence[float] | str | None = None,
                         via: Sequence[tuple[float, Sequence[float]]] = (), tau: float = 1.0,
                         n_steps: int | None = None, joint_space: bool = False) -> Recording:
    """A grasp of one primitive of an export, adapted and decoded to the joints.

    Parameters
    ----------
    export : dict
        :func:`load_primitive_export` output.
    grasp_type : str
        One of ``export["primitives"]``.
    start, goal : sequence of float, optional
        k synergy values (or, with ``joint_space``, one angle in rad per joint); default the
        demonstrations' mean start / goal.
    via : sequence of (float, sequence of float)
        Via-points (progress in [0, 1]: 0 the start, 1 the goal; values as for ``goal``).
    tau : float
        Temporal scaling > 0: the duration is the demonstrations' mean over ``tau``.
    n_steps : int, optional
        Frames; default one per sample of the training recordings' rate over the duration.
    joint_space : bool
        Start, goal and via-points are joint angles, projected into the synergy space.

    Returns
    -------
    Recording
        Joint angles clipped to the export's joint limits (``meta["clipped_frames"]`` counts the
        frames that needed it).

    Raises
    ------
    StageError
        Naming the CLI option: an unknown type (listing the known ones), values of the wrong
        number, a progress outside [0, 1], tau <= 0.
    """
    prims = export["primitives"]
    if grasp_type not in prims:
        raise StageError(f"--primitive: expected one of {', '.join(sorted(prims))}, got {grasp_type!r}")
    if not (isinstance(tau, (int, float)) and math.isfinite(tau) and tau > 0):
        raise StageError(f"--tau: expected a number > 0, got {tau!r}")
    pca = PosturalSynergies.from_arrays(mean=np.asarray(export["mean"]), scale=np.asarray(export["scale"]),
                                        components=np.asarray(export["components"]),
                                        explained_variance=np.asarray(export["explained_variance"]),
                                        explained_variance_ratio=np.asarray(export["explained_variance_ratio"]))
    joints = [str(j) for j in export["joint_names"]]
    space = _Space(pca, int(export["n_synergies"]))
    vmp = VMP.from_json(prims[grasp_type])
    s0 = None if start is None else _values(start, "--start", space, len(joints), joint_space)
    s1: np.ndarray | None
    if isinstance(goal, str):  # "closed": the most closed posture seen for this type
        if goal != "closed":
            raise StageError(f"--goal: expected v1,v2,... or 'closed', got {goal!r}")
        s1 = np.asarray(prims[grasp_type]["goal_most_closed"], dtype=np.float64)
    else:
        s1 = None if goal is None else _values(goal, "--goal", space, len(joints), joint_space)
    vias: list[tuple[float, np.ndarray]] = []
    for p, v in via:
        if not (isinstance(p, (int, float)) and 0.0 <= p <= 1.0):
            raise StageError(f"--via: expected a phase in [0, 1] (0 start, 1 goal), got {p!r}")
        if (p == 0.0 and start is not None) or (p == 1.0 and goal is not None):
            which = "--start" if p == 0.0 else "--goal"
            raise StageError(f"--via: expected no via-point at phase {p:g} beside {which} (it is the "
                             f"{which[2:]}), got both")
        if any(p == q for q, _ in vias):
            raise StageError(f"--via: expected via-points at distinct phases, got two at {p:g}")
        vias.append((float(p), _values(v, f"--via {p:g}", space, len(joints), joint_space)))
    rate = float(export.get("rate_hz") or 100.0)
    n = n_steps if n_steps is not None else max(2, int(round(vmp.duration_ / tau * rate)) + 1)
    t, s = vmp.trajectory(start=s0, goal=s1, via=vias, tau=tau, n_steps=n)
    lim = export.get("limits") or {}
    none = [None] * len(joints)
    lo = np.array([-np.inf if x is None else x for x in lim.get("lo", none)], dtype=np.float64)
    hi = np.array([np.inf if x is None else x for x in lim.get("hi", none)], dtype=np.float64)
    q, clipped = clip_to_limits(space.decode(s), lo, hi)
    meta = {"task": grasp_type, "generated": "vmp_cli", "primitive": grasp_type, "tau": float(tau),
            "via_progress": [p for p, _ in vias], "rate_hz": float((n - 1) / t[-1]),
            "source_model": f"{export.get('dataset')}.{export.get('model')}",
            "clipped_frames": int(clipped.sum())}
    return Recording(id=f"{grasp_type}_primitive", joint_names=tuple(joints), time=t, values=q,
                     units=Units(str(export.get("units", "rad"))), meta=meta)


def write_trajectory(path: Path, rec: Recording) -> str:
    """Write a generated trajectory atomically; the format by suffix; returns its name.

    ``.csv`` (conventionally ``<name>.angles.csv``; any ``.csv`` name is written as given): a
    synpipe angles CSV (:func:`synpipe.io.angles.write_angles_csv`) -- units, joint names, exact
    values and the generation metadata, read back by every synpipe reader front door.  ``.h5``: a
    synpipe recording store (:func:`synpipe.io.store.write_recordings`), units and metadata kept.
    """
    from synpipe.io.angles import write_angles_csv

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".h5"):
        raise StageError(f"--out: expected a .csv or .h5 file, got {path.name!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".csv":
        write_angles_csv(path, rec)
        return f"synpipe angles CSV (time_s + {rec.n_joints} joint values in {rec.units.value})"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write_recordings(Path(tmp), [rec])
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return "synpipe store (h5)"

def matlab(m: dict[str, Any], z: Any) -> dict[str, Any]:
    """The MAT-file of the report: the synergy space (SynGrasp's ``S``, ``qm``) and the primitives
    in it, as the JSON the model export holds (``jsondecode`` in MATLAB): their weights act on the
    coefficients ``z``, not on joints."""
    from synpipe.models._export import pca_fields

    prims = json.loads(str(z["primitives_json"]))
    return {**pca_fields(m, z), "grasp_types": sorted(prims), "n_kernels": int(z["n_kernels"]),
            "primitives_json": json.dumps(prims, sort_keys=True),
            "note": "via-point movement primitives in synergy space: q(t) = qm + S * z(t), z(t) from the "
                    "primitive of its grasp type (primitives_json: s(p) = h(p) + psi(1 - p)' * w, see "
                    "the model's JSON export)"}


def report(rc: ReportContext, dataset: str, models: list[dict[str, Any]]) -> None:
    """Synergy primitives (seed 002): band, kernel sweep and error figures; the error and peer tables."""
    for m in models:
        _report_one(rc, m)


def _report_one(rc: ReportContext, m: dict[str, Any]) -> None:
    from synpipe.report.primitive_figures import (
        coordinate_unit,
        kernel_sweep_figure,
        primitive_band_figure,
        primitive_error_figure,
        primitive_tables,
    )

    dataset, model = m["dataset"], m["model"]
    ev = rc.example(f"{dataset}/{model}")
    f = f"figures/{dataset}_{model}_primitives.png"
    primitive_band_figure(ev, rc.out / f, rc.colors, rc.dpi, title=f"{dataset}/{model}: synergy primitives",
                          unit=coordinate_unit(m))
    rc.figs.append((f"{model}: per grasp type the training demonstrations in the first synergies, the "
                 "primitive's mean and its ±2σ band (seed 002, III-B)", f))
    f = f"figures/{dataset}_{model}_kernels.png"
    n_kernels = next(iter(m["primitives"].values()))["n_kernels"]
    kernel_sweep_figure(ev, rc.out / f, rc.colors, rc.dpi, n_kernels=n_kernels)
    rc.figs.append((f"{model}: representation error of the primitive against the number of kernels "
                 "(seed 002, Fig. 2)", f))
    f = f"figures/{dataset}_{model}_errors.png"
    primitive_error_figure(rc.metrics, dataset, model, rc.out / f, rc.colors, rc.dpi)
    rc.figs.append((f"{model}: representation error per grasp type of the PCA synergies, the primitive and "
                 "both in sequence, test split (seed 002, Fig. 3)", f))
    prim = primitive_tables(rc.metrics, dataset, model)
    rc.tables += [(f"Synergy primitives: representation error ({dataset}/{model}, seed 002 IV-A)",
             "Test split; 100·RMSE / max joint angle over every time step, no time shifting; the primitive "
             "conditioned on each demonstration's start and goal, and on three via-points at 1/4, 1/2, 3/4 "
             "of it. Rows in", prim["errors"], "metrics.parquet"),
            (f"Synergy primitives against ProMP and DMP ({dataset}/{model})",
             "The same training demonstrations and the same conditioning, scored the same way on the test "
             "split (DMPs have no via-points); the peers' fit times are a note of the evaluate stage. "
             "Rows in",
             prim["peers"],
             "metrics.parquet")]


def report_generated(rc: ReportContext, summary: dict[str, Any], ex: dict[str, Any]) -> dict[str, Any]:
    """One primitive adapted by τ, goal, sampled weights and via-points; then the common figure."""
    from synpipe.report.primitive_figures import adaptation_figure, coordinate_unit

    dataset, model = summary["dataset"], summary["model"]
    rel, path = rc.figure(f"{dataset}_{model}_adaptation.png")
    adaptation_figure(ex, path, rc.colors, rc.dpi, title=f"{dataset}/{model}: adapting a primitive",
                      unit=coordinate_unit(rc.models.get(f"{dataset}/{model}", {})))
    rc.add(f"{dataset}/{model}: one primitive adapted by τ, goal, sampled weights (top) and via-points "
           "(bottom: open first, thumb or fingers first, regrasp; seed 002, III-B)", rel)
    return {}
