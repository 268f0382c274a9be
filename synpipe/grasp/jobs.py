"""Grasps as independent tasks: which object each trajectory grasps, and one grasp's table row.

:func:`grasp_jobs` turns recordings (recorded, retargeted or generated) into :class:`GraspJob`
items; :func:`run_grasp_job` executes one (a pure function of the job: the grasp stage maps it
over the executor).  The hand is named by a :class:`HandSpec` and built once per worker process.
"""

from __future__ import annotations

import functools
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from synpipe.errors import StageError
from synpipe.grasp.hands import SIM_HANDS, SimHand, sim_hand
from synpipe.grasp.objects import GraspObject
from synpipe.grasp.simulate import GraspResult, SimParams, execute_grasp, grasp_class
from synpipe.recording import Recording

__all__ = ["SIM_KEYS", "GraspJob", "HandSpec", "build_hand", "grasp_jobs", "hand_spec", "hand_trajectory",
           "run_grasp_job", "sim_params"]


@dataclass(frozen=True)
class HandSpec:
    """How to build a hand in any process (:func:`synpipe.grasp.hands.sim_hand`'s arguments)."""

    name: str
    urdf: str | None = None
    palm_link: str | None = None
    tips: tuple[tuple[str, str], ...] | None = None
    hand_length_m: float = 0.19
    reference_dir: str | None = None


#: grasp config keys that are simulation parameters (:class:`SimParams`)
SIM_KEYS = ("shakes", "shake_accel", "shake_s", "closing_fraction", "kp", "max_torque", "squeeze",
            "hand_friction", "penetration_tol_mm", "hold_mm", "hold_deg", "cone_edges")


def hand_spec(grasp: Mapping[str, Any], retarget: Mapping[str, Any] | None, urdf: Any = None) -> HandSpec:
    """The hand of a dataset's ``grasp`` section: ``hand``, else its retarget target where that is
    a simulated hand, else the human hand."""
    target = (retarget or {}).get("target")
    name = grasp["hand"] or (target if target in SIM_HANDS and target != "urdf" else "human")
    tips = tuple(sorted(grasp["tips"].items())) if grasp.get("tips") else None
    return HandSpec(name=name, urdf=None if urdf is None else str(urdf), palm_link=grasp.get("palm_link"),
                    tips=tips, hand_length_m=float(grasp["hand_length_m"]))


def sim_params(grasp: Mapping[str, Any]) -> SimParams:
    """The simulation parameters of a ``grasp`` section."""
    return SimParams(**{k: grasp[k] for k in SIM_KEYS})


@functools.lru_cache(maxsize=8)
def build_hand(spec: HandSpec) -> SimHand:
    """The hand of ``spec``, built once per process."""
    return sim_hand(spec.name, urdf=spec.urdf, palm_link=spec.palm_link,
                    tips=dict(spec.tips) if spec.tips else None, hand_length_m=spec.hand_length_m,
                    reference_dir=spec.reference_dir)


@dataclass(frozen=True)
class GraspJob:
    """One trajectory to execute on one object."""

    recording: str
    source: str                 # "recorded", or "generated:<model>"
    model: str                  # the model that generated it, "" for a recording
    grasp_type: str
    object: GraspObject
    object_scale: float
    joint_names: tuple[str, ...]
    values: np.ndarray
    time: np.ndarray
    where: str                  # names the trajectory in errors


def hand_trajectory(hand: SimHand, joint_names: Sequence[str], values: np.ndarray, where: str) -> np.ndarray:
    """The trajectory's columns in the hand's order; a column the hand reads must be there, one it
    ignores (the glove's wrist) is zero when missing."""
    col = {n: i for i, n in enumerate(joint_names)}
    used = np.any(hand.ctrl_from_columns != 0, axis=0)
    missing = [c for c, u in zip(hand.columns, used, strict=True) if u and c not in col]
    if missing:
        raise StageError(f"{where}: expected the joints of hand {hand.name} ({len(hand.columns)}: "
                         f"{', '.join(hand.columns[:4])}, ...), got a trajectory without {missing[:5]}"
                         + (f" and {len(missing) - 5} more" if len(missing) > 5 else ""))
    out = np.zeros((values.shape[0], len(hand.columns)))
    for k, c in enumerate(hand.columns):
        if c in col:
            out[:, k] = values[:, col[c]]
    return out


def _size(rec: Recording) -> float | None:
    v: Any = rec.meta.get("object_size_m")
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if np.isfinite(f) and f > 0 else None


def grasp_jobs(recorded: Sequence[Recording], generated: Sequence[Recording],
               catalogue: Mapping[str, GraspObject], *, model: str | None,
               classes: Mapping[str, str] | None = None,
               source_of_recorded: str = "recorded") -> tuple[list[GraspJob], list[tuple[str, str]]]:
    """The grasps to execute: every recording on its own object, every generated motion on the object
    its metadata names (the synergy primitives name their demonstrations' most frequent one), else
    on its grasp type's most frequent recorded object (scaled to the motion's ``object_size_m`` where
    it has one, as the primitives' size-adapted goals do).

    Returns the jobs and, for every trajectory that cannot be one (no grasp type, an object the
    catalogue lacks, an unknown grasp type), its label and the one-line reason (the stage fails
    on the first, or quarantines them with ``on_error: skip``).
    """
    jobs: list[GraspJob] = []
    bad: list[tuple[str, str]] = []
    by_type: dict[str, Counter[str]] = {}
    size_of: dict[str, float] = {}
    for r in recorded:
        where = str(r.meta.get("source_file", r.id))
        try:
            gtype, obj = _grasp_of(r, where, catalogue, classes)
        except StageError as exc:
            bad.append((where, str(exc)))
            continue
        by_type.setdefault(gtype, Counter())[obj] += 1
        s = _size(r)
        if s is not None:
            size_of.setdefault(obj, s)
        jobs.append(GraspJob(recording=r.id, source=source_of_recorded, model="", grasp_type=gtype,
                             object=catalogue[obj], object_scale=1.0, joint_names=r.joint_names,
                             values=r.values, time=r.time, where=where))
    for g in generated:
        where = f"generated:{model}/{g.id}"
        try:
            jobs.append(_generated_job(g, where, str(model), catalogue, by_type, size_of, classes))
        except StageError as exc:
            bad.append((where, str(exc)))
    return jobs, bad


def _grasp_of(r: Recording, where: str, catalogue: Mapping[str, GraspObject],
              classes: Mapping[str, str] | None) -> tuple[str, str]:
    gtype, obj = _checked_type(r, where, "recording", classes), r.meta.get("object")
    if obj is None or str(obj) not in catalogue:
        raise StageError(f"{where}: expected an object of the catalogue "
                         f"({', '.join(sorted(catalogue))}), got {obj!r}: add it with its shape, "
                         f"dimensions, mass_kg and friction")
    return gtype, str(obj)


def _checked_type(r: Recording, where: str, what: str, classes: Mapping[str, str] | None) -> str:
    """The trajectory's grasp type (``task``), one the placement knows."""
    gtype = r.meta.get("task")
    if not gtype:
        raise StageError(f"{where}: expected a grasp type (task) in the {what}'s metadata, got none")
    try:
        grasp_class(str(gtype), classes)
    except StageError as exc:
        raise StageError(f"{where}: {exc}") from None
    return str(gtype)


def _generated_job(g: Recording, where: str, model: str, catalogue: Mapping[str, GraspObject],
                   by_type: Mapping[str, Counter[str]], size_of: Mapping[str, float],
                   classes: Mapping[str, str] | None) -> GraspJob:
    """A generated motion on the object its metadata names (the synergy primitives name their
    demonstrations' most frequent one), else on its grasp type's most frequent recorded object;
    scaled by ``object_scale`` (or ``object_size_m`` against that object's recorded size)."""
    gtype = _checked_type(g, where, "motion", classes)
    named = g.meta.get("object")
    if named is not None and str(named) in catalogue:
        obj_name = str(named)
    elif gtype in by_type:
        obj_name = sorted(by_type[gtype].items(), key=lambda kv: (-kv[1], kv[0]))[0][0]
    else:
        raise StageError(f"{where}: expected an object of the catalogue ({', '.join(sorted(catalogue))}) "
                         f"in the motion's metadata or a recording of grasp type {gtype!r}, got object "
                         f"{named!r}")
    scale = g.meta.get("object_scale")
    if scale is None:
        s, ref = _size(g), size_of.get(obj_name)
        scale = s / ref if s is not None and ref is not None else 1.0
    scale = float(scale)
    if not (np.isfinite(scale) and scale > 0):
        raise StageError(f"{where}: expected a positive object_scale, got {scale!r}")
    obj = catalogue[obj_name] if scale == 1.0 else catalogue[obj_name].scaled(scale)
    return GraspJob(recording=g.id, source=f"generated:{model}", model=model, grasp_type=gtype,
                    object=obj, object_scale=scale, joint_names=g.joint_names, values=g.values, time=g.time,
                    where=where)


def run_grasp_job(job: GraspJob, *, hand: HandSpec, params: SimParams,
                  classes: Mapping[str, str] | None = None) -> tuple[dict[str, Any], GraspResult]:
    """Execute one grasp: its table row and the result (for pictures)."""
    h = build_hand(hand)
    x = hand_trajectory(h, job.joint_names, np.asarray(job.values, dtype=np.float64), job.where)
    res = execute_grasp(h, job.object, x, np.asarray(job.time, dtype=np.float64), grasp_type=job.grasp_type,
                        params=params, classes=classes, where=job.where)
    row = {"model": job.model, "source": job.source, "recording": job.recording, "grasp_type": job.grasp_type,
           "grasp_class": grasp_class(job.grasp_type, classes), "object": job.object.name,
           "object_scale": job.object_scale, "hand": h.name, "epsilon": res.epsilon, "success": res.success,
           "n_contacts": res.n_contacts, "max_penetration_mm": res.max_penetration_mm,
           "moved_mm": res.moved_mm, "turned_deg": res.turned_deg, "touching": ",".join(res.touching),
           "verdict": res.verdict, "seconds": res.seconds, "step_share": res.step_share}
    return row, res
