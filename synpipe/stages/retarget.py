"""retarget: a source dataset's recordings onto a robot, as recordings of robot joints.

Kinect fingertip recordings go onto a hand (UB Hand IV, SVH, GraspIt human / Shadow), MVNX
recordings onto the KUKA LWR 4+ (:mod:`synpipe.robots.retarget`).  The outputs are ordinary
recordings, so derive / split / fit / evaluate treat the dataset like any other; the CLIK's
per-frame status and residuals go to ``retarget.json`` for the report, with one retargeted
frame (``frame.npz``) for its figure.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from synpipe.core.anthropometry import FINGERS
from synpipe.engine.context import Failure, StageContext, raise_or_quarantine
from synpipe.errors import SynpipeError
from synpipe.io.store import read_recordings, write_recordings
from synpipe.recording import Recording, Units
from synpipe.robots.clik import RetargetError
from synpipe.robots.models import svh_coupling_differences
from synpipe.robots.retarget import (
    ArmTarget,
    HandTarget,
    JointMapTarget,
    load_subjects,
    retarget_arms,
    retarget_hands,
    retarget_joint_map,
    robot_target,
    subject_finger_lengths,
    summary_stats,
    svh_glove_map,
)
from synpipe.robots.tree import KinematicTree
from synpipe.stages._common import read_json, section, show_model_warnings, write_json, write_quarantine

Result = tuple[Recording, dict[str, Any], dict[str, np.ndarray]]


def human_lengths_for(rec: Recording, subjects: Mapping[str, Any], subjects_file: str | None,
                      scaling: str) -> dict[str, float] | None:
    """The subject's finger lengths: the subject table first, then ``hand_length_m`` in the recording."""
    if scaling == "none":
        return None
    src = str(rec.meta.get("source_file", rec.id))
    subject = str(rec.meta.get("subject", ""))
    if subject and subject in subjects:
        return subject_finger_lengths(subjects, subject, subjects_file or "retarget.subjects")
    if "hand_length_m" in rec.meta:
        return subject_finger_lengths({subject: {"hand_length_m": rec.meta["hand_length_m"]}},
                                      subject, src)
    where = f"in {subjects_file}" if subjects_file else "(no retarget.subjects table is set)"
    raise RetargetError(f"{src}: expected the size of subject {subject or '(unnamed)'} {where} or "
                        f"hand_length_m in the recording, got neither; set retarget.scaling: none "
                        f"to retarget onto the unscaled robot")


#: Bin edges (mm) of the residual histograms in ``retarget.json`` (the report's distributions):
#: 0.1 mm (the default tolerance) up to 200 mm, log-spaced, with everything above in the last bin.
RESIDUAL_BINS_MM = np.concatenate([[0.0], np.logspace(-1, np.log10(200.0), 25)])


def residual_histogram(values_mm: np.ndarray) -> dict[str, list[float]]:
    """Counts of the finite residuals (mm) in :data:`RESIDUAL_BINS_MM` (the last bin open above)."""
    v = np.asarray(values_mm, dtype=np.float64)
    v = np.minimum(v[np.isfinite(v)], RESIDUAL_BINS_MM[-1])
    counts, _ = np.histogram(v, bins=RESIDUAL_BINS_MM)
    return {"edges": [float(e) for e in RESIDUAL_BINS_MM], "counts": [int(c) for c in counts]}


def _is_fingertips(rec: Recording) -> bool:
    return rec.units is Units.M and "thumb.x" in rec.joint_names


def retarget_recording(rec: Recording, *, target: HandTarget | ArmTarget | JointMapTarget,
                       rc: Mapping[str, Any], subjects: Mapping[str, Any], subjects_file: str | None,
                       glove_map: JointMapTarget | None = None) -> Result:
    """One recording onto the target (pure): :func:`retarget_batch` of one."""
    out = retarget_batch([rec], target=target, rc=rc, subjects=subjects, subjects_file=subjects_file,
                         glove_map=glove_map)[0]
    if isinstance(out, SynpipeError):
        raise out
    return out


#: Recordings per task of the retargeting, at most: a task solves its recordings' frames in
#: shared batches (:func:`~synpipe.robots.retarget.retarget_hands`, ``retarget_arms``: numpy's
#: per-call overhead is then paid once per batch, not once per recording; the arm's sequential
#: solve alone is a batch of one frame: the demo's 18 MVNX motions took 23 CPU-s one by one)
BATCH = 16


def retarget_batch(recs: Sequence[Recording], *, target: HandTarget | ArmTarget | JointMapTarget,
                   rc: Mapping[str, Any], subjects: Mapping[str, Any], subjects_file: str | None,
                   glove_map: JointMapTarget | None = None) -> list[Result | SynpipeError]:
    """Recordings onto the target (pure; one task): each one's result, or the error that stopped
    it (the others go on).

    Kinect fingertips go through CLIK, glove joint angles through the target's joint map
    (``glove_map`` for a hand that has one), MVNX recordings through the arm CLIKs.
    """
    if isinstance(target, ArmTarget):
        ref = "tpose" if rc["reference"] is None else rc["reference"]
        return list(retarget_arms(recs, target, side=rc["side"], reference=str(ref),
                                  tol_rad=float(np.deg2rad(rc["tol_deg"])),
                                  max_iter=max(rc["max_iter"], 200)))
    out: list[Any] = [None] * len(recs)
    tips: list[int] = []
    lengths: list[dict[str, float] | None] = []
    for i, rec in enumerate(recs):
        try:
            if isinstance(target, JointMapTarget):
                out[i] = retarget_joint_map(rec, target)
            elif not _is_fingertips(rec):
                if glove_map is None:
                    raise RetargetError(f"{rec.meta.get('source_file', rec.id)}: expected Kinect fingertip "
                                        f"positions for {target.tree.name} (it has no glove map), got "
                                        f"{rec.units.value} channels {list(rec.joint_names)[:3]} ...")
                out[i] = retarget_joint_map(rec, glove_map)
            else:
                ref = 0 if rc["reference"] is None else rc["reference"]
                if not isinstance(ref, int):
                    raise RetargetError(f"{rec.meta.get('source_file', rec.id)}: expected retarget.reference "
                                        f"to be the open-hand frame number for a hand, got {ref!r}")
                lengths.append(human_lengths_for(rec, subjects, subjects_file, rc["scaling"]))
                tips.append(i)
        except SynpipeError as exc:
            out[i] = exc
    if not tips:
        return out
    assert isinstance(target, HandTarget)
    kw = {"reference": 0 if rc["reference"] is None else rc["reference"], "tol_m": rc["tol_mm"] * 1e-3,
          "max_iter": rc["max_iter"], "space": rc["space"], "weights": rc["weights"]}
    hands = [recs[i] for i in tips]
    main = retarget_hands(hands, target, human_lengths=lengths, mapping=rc["mapping"], **kw)
    # the other mapping too, for the report's comparison of the residuals (its trajectories
    # are not kept, so neither is their smoothing: no null-space or continuity pass)
    other = "displacement" if rc["mapping"] == "palm" else "palm"
    alts = retarget_hands(hands, target, human_lengths=lengths, mapping=other, null_iter=0,
                          continuity=False, **kw)
    for i, got, alt in zip(tips, main, alts, strict=True):
        if not isinstance(got, RetargetError):
            got[1]["alternative"] = (
                {"mapping": other, "error": str(alt)} if isinstance(alt, RetargetError) else
                {"mapping": other, "residual_m": alt[0].meta["retarget_residual_m"],
                 **{k: alt[1][k] for k in ("n_converged", "n_limit_frames", "max_step_rad")}})
        out[i] = got
    return out


def _map_batches(ctx: StageContext, fn: Callable[[Sequence[Recording]], list[Result | SynpipeError]],
                 recs: list[Recording], desc: str, labels: list[str]
                 ) -> tuple[list[Result | None], list[Failure]]:
    """``fn`` (:func:`retarget_batch`) over runs of at most :data:`BATCH` recordings (as even as
    can be) as tasks, unpacked to one result or failure per recording, as a per-recording map
    gives them (a task that fails as a whole fails each of its recordings)."""
    n_tasks = max(1, -(-len(recs) // BATCH))
    cuts = [round(k * len(recs) / n_tasks) for k in range(n_tasks + 1)]
    runs = [(a, b) for a, b in itertools.pairwise(cuts) if b > a]
    run_labels = [f"{labels[a]} .. {labels[b - 1]}" for a, b in runs]
    parts, run_failures = ctx.map(fn, [recs[a:b] for a, b in runs], desc=desc, labels=run_labels)
    why = {f.item: f.message for f in run_failures}
    results: list[Result | None] = []
    failures: list[Failure] = []
    for (a, b), label, part in zip(runs, run_labels, parts, strict=True):
        for k in range(b - a):
            r = None if part is None else part[k]
            if part is None or isinstance(r, SynpipeError):
                failures.append(Failure(labels[a + k], why[label] if part is None else str(r)))
                r = None
            results.append(r)
    return results, failures


def run(ctx: StageContext) -> None:
    ds = ctx.vars["dataset"]
    rc = section(ctx.params, f"datasets.{ds}.retarget.")
    options = dict(rc["robot_options"])
    if rc["target"] == "urdf":
        options.update(urdf=ctx.inputs["urdf"], palm_link=rc["palm_link"], tips=rc["tips"])
    target = robot_target(rc["target"], options)
    show_model_warnings(ctx, getattr(target, "warnings", ()))
    subjects_path = ctx.inputs.get("subjects")
    subjects = load_subjects(subjects_path)
    recs = read_recordings(ctx.inputs["recordings"])
    glove_map = None
    if isinstance(target, HandTarget) and rc["target"] == "schunk_svh" \
            and not any(_is_fingertips(r) for r in recs):
        glove_map = svh_glove_map(target.tree)
    fn = functools.partial(retarget_batch, target=target, rc=rc, subjects=subjects,
                           subjects_file=None if subjects_path is None else str(subjects_path),
                           glove_map=glove_map)
    results, failures = _map_batches(ctx, fn, recs, f"retargeting onto {rc['target']}",
                                     [str(r.meta.get("source_file", r.id)) for r in recs])
    raise_or_quarantine(failures, ctx.param("on_error"))
    done = [r for r in results if r is not None]
    if not done:
        raise RetargetError(f"{ds}: expected recordings of {rc['source']} to retarget, got none")
    out = [r[0] for r in done]
    write_recordings(ctx.out / "recordings.h5", out)
    write_quarantine(ctx.out / "quarantine.json", read_json(ctx.inputs["quarantine"]), ctx.instance, failures)
    kind, (names, lo, hi, source) = _kind_and_limits(target, glove_map, rc["space"])
    write_json(ctx.out / "limits.json", {"joint_names": list(out[0].joint_names),
                                         "lo": [float(v) for v in lo], "hi": [float(v) for v in hi],
                                         "source": source})
    n_frames = sum(s["n_frames"] for _, s, _ in done)
    steps = [float(s.get("max_step_rad", 0.0)) for _, s, _ in done]
    err: dict[str, Any] = {"max_step_rad": max(steps) if steps else 0.0}
    if kind == "hand":
        res = np.concatenate([r.meta["retarget_residual_m"] for r in out]) * 1e3  # (frames, 5)
        err["residual_mm"] = summary_stats(res.ravel())
        err["residual_finger_p50_mm"] = {f: summary_stats(res[:, k])["p50"] for k, f in enumerate(FINGERS)}
        err["residual_hist_mm"] = residual_histogram(res.ravel())
        err["mapping"] = rc["mapping"]
        by_motor: dict[str, int] = {}
        for _, st, _ in done:
            for name, c in st.get("limit_frames_by_motor", {}).items():
                by_motor[name] = by_motor.get(name, 0) + int(c)
        err["limit_frames_by_motor"] = by_motor
        alts = [s["alternative"] for _, s, _ in done if "alternative" in s]
        ok = [a for a in alts if "residual_m" in a]
        if alts:
            alt_res = np.concatenate([a["residual_m"] for a in ok]) * 1e3 if ok else np.zeros((0, 5))
            err["alternative"] = {
                "mapping": alts[0]["mapping"], "n_recordings": len(ok),
                "errors": sorted({a["error"] for a in alts if "error" in a})[:3],
                "residual_mm": summary_stats(alt_res.ravel()),
                "residual_hist_mm": residual_histogram(alt_res.ravel()),
                "n_converged": sum(int(a["n_converged"]) for a in ok),
                "n_limit_frames": sum(int(a["n_limit_frames"]) for a in ok),
                "max_step_rad": max((float(a["max_step_rad"]) for a in ok), default=0.0)}
            for _, s, _ in done:
                s.pop("alternative", None)
    elif kind == "joint_map":
        err["clip_deg"] = summary_stats(np.rad2deg(np.concatenate(
            [r.meta["retarget_clip_rad"].ravel() for r in out])))
    else:
        e = np.concatenate([r.meta["retarget_error_rad"] for r in out])
        reasons: dict[str, int] = {}
        for _, st, _ in done:
            for k, v in st.get("step_flag_reasons", {}).items():
                reasons[k] = reasons.get(k, 0) + int(v)
        err.update({"n_step_flagged": sum(int(st.get("n_step_flagged", 0)) for _, st, _ in done),
                    "step_flag_reasons": reasons})
        err.update({"upper_error_deg": summary_stats(np.rad2deg(e[:, 0])),
                    "hand_error_deg": summary_stats(np.rad2deg(e[:, 1])),
                    "elbow_error_deg": summary_stats(np.rad2deg(np.abs(e[:, 2])))})
    write_json(ctx.out / "retarget.json", {
        "dataset": ds, "source": rc["source"], "target": rc["target"], "robot": names,
        "robot_source": source, "kind": kind, "space": rc["space"],
        "how": (glove_map or target).why,
        "tolerance": {"hand": f"{rc['tol_mm']} mm", "arm": f"{rc['tol_deg']} deg"}.get(kind, "exact"),
        "assumptions": list(getattr(target, "assumptions", ())),
        "n_recordings": len(out), "n_failed": len(failures), "n_frames": n_frames,
        "n_converged": sum(s["n_converged"] for _, s, _ in done),
        "n_invalid": sum(s["n_invalid"] for _, s, _ in done),
        "n_limit_frames": sum(s["n_limit_frames"] for _, s, _ in done),
        **err,
        "recordings": {r.id: s for r, s, _ in done},
        **(_svh_coupling() if rc["target"] == "schunk_svh" else {}),
    })
    first = min(done, key=lambda d: d[0].id)
    arrays: dict[str, Any] = {"dataset": np.array(ds), "robot": np.array(names), **first[2]}
    np.savez(ctx.out / "frame.npz", **arrays)
    conv = sum(s["n_converged"] for _, s, _ in done) / max(n_frames, 1)
    ctx.note(f"{len(out)} recording(s), {n_frames} frames onto {names}: {100 * conv:.1f} % converged")


def _svh_coupling() -> dict[str, Any]:
    """For the SVH: where seed 004 eq. (1) and the URDF's mimic multipliers disagree (the report's table)."""
    diffs = svh_coupling_differences()
    return {"coupling_differences": [{**dataclasses.asdict(d), "relative": d.relative} for d in diffs]}


def _kind_and_limits(target: HandTarget | ArmTarget | JointMapTarget, glove_map: JointMapTarget | None,
                     space: str) -> tuple[str, tuple[str, np.ndarray, np.ndarray, str]]:
    """``hand`` / ``arm`` / ``joint_map``, and the robot's name, output limits and source."""
    jm = target if isinstance(target, JointMapTarget) else glove_map
    if jm is not None:
        return "joint_map", (jm.name, jm.lower, jm.upper, jm.source)
    tree: KinematicTree = target.tree  # type: ignore[union-attr]
    motors = space == "motors"
    lo = tree.motor_lower if motors else tree.lower
    hi = tree.motor_upper if motors else tree.upper
    return ("hand" if isinstance(target, HandTarget) else "arm"), (tree.name, lo, hi,
                                                                     f"{tree.name}: {tree.source}")

