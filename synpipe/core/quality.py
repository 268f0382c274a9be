"""Quality verdicts: every number that can be wrong is judged ``ok``, ``warn`` or ``fail``.

The stages measure (a retarget's convergence and residuals, a model's explained variance on
each split, a recording's largest step between frames, a geodesic's convergence ...); this
module judges the measurements against thresholds, one :class:`Check` per (dataset, model,
stage, check).  The thresholds are plain numbers (``{check: {"warn": w, "fail": f}}``, from
the pipeline config's ``quality`` section), so changing one re-judges without re-running a
stage.  Every check is listed in :data:`CHECKS` with the direction in which it goes bad.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np


class Status(enum.StrEnum):
    OK = "ok"
    WARN = "warn"
    FAIL = "fail"


SEVERITY = {Status.OK: 0, Status.WARN: 1, Status.FAIL: 2}


def worst(statuses: Iterable[Status | str]) -> Status:
    """The most severe of ``statuses`` (``ok`` for none)."""
    out = Status.OK
    for s in statuses:
        s = Status(s)
        if SEVERITY[s] > SEVERITY[out]:
            out = s
    return out


@dataclasses.dataclass(frozen=True)
class CheckSpec:
    """One kind of check: what it measures, its unit, and whether high or low values are bad."""

    name: str
    stage: str
    bad: str  # "above": values above the threshold are bad; "below": values below it
    unit: str
    what: str
    label: str = ""  # a few words for messages (``what`` is the glossary's sentence)


#: Every check synpipe makes, by name.  The default thresholds are in ``synpipe.config``
#: (``QualityConfig``), each justified there.
CHECKS: dict[str, CheckSpec] = {s.name: s for s in (
    CheckSpec("retarget_converged", "retarget", "below", "% of frames",
              "frames where the inverse kinematics reached the tolerance", "converged"),
    CheckSpec("retarget_residual_p95", "retarget", "above", "mm",
              "95th percentile of the fingertip distance the robot leaves to the human",
              "fingertip residual p95"),
    CheckSpec("retarget_residual_mean", "retarget", "above", "mm", "mean fingertip residual",
              "fingertip residual mean"),
    CheckSpec("retarget_arm_error_p95", "retarget", "above", "deg",
              "95th percentile of the arm's orientation / elbow error", "arm error p95"),
    CheckSpec("retarget_clip_p95", "retarget", "above", "deg",
              "95th percentile of how far the robot's limits clipped a mapped joint",
              "clipped by the limits, p95"),
    CheckSpec("retarget_limit_frames", "retarget", "above", "% of frames",
              "frames with a robot joint on a limit", "frames on a limit"),
    CheckSpec("joint_step", "derive", "above", "rad per frame",
              "largest change of a joint angle between consecutive frames (a branch flip or an "
              "angle wrap shows as a step near pi or 2 pi)", "largest step"),
    CheckSpec("position_step", "derive", "above", "m per frame",
              "largest change of a position between consecutive frames", "largest step"),
    CheckSpec("aligned_step", "align", "above", "rad per frame",
              "largest change between consecutive frames of the aligned, time-normalised motions",
              "largest step of the aligned motions"),
    CheckSpec("constant_channels", "derive", "above", "channels",
              "channels that never change (or are never measured) and were kept",
              "constant channels kept"),
    CheckSpec("filled_frames", "derive", "above", "% of frames",
              "frames inserted by interpolation where frames were dropped", "interpolated frames"),
    CheckSpec("files_not_used", "ingest", "above", "files",
              "files in the raw folder that were not read (unrecognised, broken links, stray folders, "
              "annotations of no recording)",
              "files not used"),
    CheckSpec("recordings_quarantined", "pipeline", "above", "recordings",
              "recordings a stage could not process and left out", "recordings left out"),
    CheckSpec("test_recordings", "split", "below", "recordings",
              "recordings in the test split (few: the test numbers are anecdotes)", "test recordings"),
    CheckSpec("variance_gap", "evaluate", "above", "percentage points",
              "training minus test explained variance at the configured synergies (large: the "
              "model does not generalise)", "explained variance train - test"),
    CheckSpec("test_error_ratio", "evaluate", "above", "ratio",
              "test over training reconstruction MSE (large: the model does not generalise)",
              "test / training MSE"),
    CheckSpec("non_finite", "evaluate", "above", "values",
              "metrics that came out NaN or infinite", "non-finite metrics"),
    CheckSpec("generated_clipped", "generate", "above", "% of frames",
              "generated frames that had to be clipped to the joint limits", "generated frames clipped"),
    CheckSpec("geodesics_not_converged", "generate", "above", "% of geodesics",
              "geodesics whose fixed-point iteration did not converge (polished or replaced)",
              "geodesics not converged"),
    CheckSpec("grasp_dropped", "grasp", "above", "% of grasps",
              "simulated grasps whose object did not stay within 1 cm and 10° through the shake test",
              "grasps that did not hold"),
    CheckSpec("grasp_penetration_p95", "grasp", "above", "mm",
              "95th percentile of the deepest hand-object interpenetration of the final grasps",
              "interpenetration p95"),
    CheckSpec("grasp_learning_dropped", "grasp_learning", "above", "% of objects",
              "held-out objects whose grasp still did not hold after the PI² updates",
              "held-out objects not held after PI²"),
    CheckSpec("dataset_dropped", "pipeline", "above", "datasets",
              "the dataset could not be processed and is missing from the report", "dropped"),
)}


@dataclasses.dataclass(frozen=True)
class Check:
    """One verdict: a row of ``quality.parquet``."""

    dataset: str
    model: str  # "" for a check of the whole dataset
    stage: str
    check: str
    value: float
    threshold: float
    status: Status
    message: str

    def row(self) -> dict[str, Any]:
        return {**dataclasses.asdict(self), "status": self.status.value}


QUALITY_COLUMNS = ["dataset", "model", "stage", "check", "value", "threshold", "status", "message"]


def judge(value: float, limits: Mapping[str, float | None], bad: str) -> tuple[Status, float]:
    """``(status, threshold)`` of ``value`` against ``{"warn": w, "fail": f}``.

    The threshold returned is the one crossed (fail before warn), else the warn threshold
    (or fail when there is none).  A non-finite value fails.
    """
    warn, fail = limits.get("warn"), limits.get("fail")
    shown = warn if warn is not None else fail
    if not math.isfinite(value):
        return Status.FAIL, math.nan if shown is None else float(shown)

    def crosses(t: float | None) -> bool:
        return t is not None and (value > t if bad == "above" else value < t)

    if crosses(fail):
        return Status.FAIL, float(fail)  # type: ignore[arg-type]
    if crosses(warn):
        return Status.WARN, float(warn)  # type: ignore[arg-type]
    return Status.OK, math.nan if shown is None else float(shown)


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return str(v)
    if v == int(v) and abs(v) < 1e9:
        return str(int(v))
    return f"{v:.3g}" if abs(v) < 10 else f"{v:.1f}"


class Judge:
    """Collects checks for one set of thresholds."""

    def __init__(self, thresholds: Mapping[str, Mapping[str, float | None]]) -> None:
        self.thresholds = thresholds
        self.checks: list[Check] = []

    def add(self, dataset: str, model: str, check: str, value: float, detail: str = "") -> Status:
        """Judge ``value`` for ``check`` and record it; ``detail`` says where (which joint, frame ...)."""
        spec = CHECKS[check]
        status, thr = judge(float(value), self.thresholds.get(check, {}), spec.bad)
        if status is Status.OK:
            verdict = f"{'limit' if spec.bad == 'above' else 'minimum'} {_fmt(thr)}"
        else:
            verdict = f"{'>' if spec.bad == 'above' else '<'} {status.value} threshold {_fmt(thr)}"
        msg = f"{spec.label}: {_fmt(float(value))} {spec.unit} ({verdict})"
        if detail:
            msg += f"; {detail}"
        self.checks.append(Check(dataset, model, spec.stage, check, float(value), thr, status, msg))
        return status

    def note(self, dataset: str, model: str, check: str, value: float, status: Status, message: str) -> None:
        """Record a verdict that is not a threshold comparison (a dropped dataset)."""
        spec = CHECKS[check]
        self.checks.append(Check(dataset, model, spec.stage, check, float(value), math.nan, status, message))

    # -- the stage results ---------------------------------------------------------------
    def retarget(self, s: Mapping[str, Any]) -> None:
        """Checks of one ``retarget.json`` summary (hand CLIK, arm CLIK or joint map)."""
        ds = str(s["dataset"])
        n = max(int(s["n_frames"]), 1)
        robot = str(s.get("robot", ""))
        if s["kind"] != "joint_map":  # a joint map is exact by construction: clipping is its error
            self.add(ds, "", "retarget_converged", 100.0 * int(s["n_converged"]) / n,
                     f"{s['n_converged']} of {s['n_frames']} frames onto {robot} within {s['tolerance']}")
        self.add(ds, "", "retarget_limit_frames", 100.0 * int(s["n_limit_frames"]) / n,
                 f"{s['n_limit_frames']} of {s['n_frames']} frames")
        if s["kind"] == "hand":
            r = s["residual_mm"]
            self.add(ds, "", "retarget_residual_mean", float(r["mean"]))
            self.add(ds, "", "retarget_residual_p95", float(r["p95"]), f"max {_fmt(float(r['max']))} mm")
        elif s["kind"] == "joint_map":
            self.add(ds, "", "retarget_clip_p95", float(s["clip_deg"]["p95"]),
                     f"max {_fmt(float(s['clip_deg']['max']))} deg")
        else:
            errs = {k: float(s[k]["p95"]) for k in ("upper_error_deg", "hand_error_deg", "elbow_error_deg")}
            k = max(errs, key=lambda x: errs[x])
            self.add(ds, "", "retarget_arm_error_p95", errs[k], f"largest: {k.removesuffix('_deg')}")

    def recordings(self, dataset: str, s: Mapping[str, Any]) -> None:
        """Checks of the derive stage's ``summary.json`` of one dataset (steps, channels, gaps)."""
        step = s.get("max_step")
        if step:
            check = "joint_step" if s["units"] == "rad" else "position_step"
            if s["units"] in ("rad", "m"):
                self.add(dataset, "", check, float(step["value"]),
                         f"{step['channel']} in {step['recording']} at frame {step['frame']}"
                         f" ({step['n_recordings_over']} recording(s) have a step over the warn threshold)"
                         if "n_recordings_over" in step else
                         f"{step['channel']} in {step['recording']} at frame {step['frame']}")
        const = s.get("constant_channels", [])
        dropped = s.get("dropped_channels", [])
        n_all = int(s.get("n_channels", 0)) + len(dropped)
        detail = [f"kept because datasets.{dataset}.joints lists them: {_names(const)}"] if const else []
        if dropped:
            detail.append(f"{len(dropped)} of {n_all} channels never change or are never measured and "
                          f"were left out of fits and errors: {_names(dropped)}")
        self.add(dataset, "", "constant_channels", len(const), "; ".join(detail))
        frames = max(int(s.get("n_frames", 0)), 1)
        self.add(dataset, "", "filled_frames", 100.0 * int(s.get("n_filled_frames", 0)) / frames,
                 f"{s.get('n_filled_frames', 0)} of {frames} frames")

    def inputs(self, dataset: str, quarantine: Sequence[Mapping[str, Any]]) -> None:
        """Files and recordings left out of one dataset, from its quarantine list."""
        files = [q for q in quarantine
                 if q.get("kind") in ("unrecognised", "broken_link", "stray_folder", "stray_annotation")]
        recs = [q for q in quarantine if q.get("kind") in (None, "", "quarantined")]
        self.add(dataset, "", "files_not_used", len(files),
                 "; ".join(f"{q['item']}: {q['message']}" for q in files[:3])
                 + (f" (+{len(files) - 3} more)" if len(files) > 3 else ""))
        self.add(dataset, "", "recordings_quarantined", len(recs),
                 "; ".join(f"{q['item']} ({q['stage']})" for q in recs[:3])
                 + (f" (+{len(recs) - 3} more)" if len(recs) > 3 else ""))

    def model_metrics(self, dataset: str, model: str, df: Any) -> None:
        """Checks of one model's rows of ``metrics.parquet`` (a pandas DataFrame)."""
        values = df["value"].to_numpy(dtype=np.float64)
        bad = ~np.isfinite(values)
        expected_undefined = df["metric"].str.match(r"n_synergies_for_\d+pct").to_numpy()
        n_bad = int((bad & ~expected_undefined).sum())
        names = sorted(set(df.loc[bad & ~expected_undefined, "metric"]))
        self.add(dataset, model, "non_finite", n_bad, ", ".join(names[:4]))
        n_test = _value(df, "test", "n_recordings", None)
        if math.isfinite(n_test):
            self.add(dataset, model, "test_recordings", n_test)
        head = df[df["headline"] & df["n_synergies"].notna()]
        if not len(head):
            return
        k = int(head["n_synergies"].iloc[0])
        tr = _value(df, "train", "cumulative_explained_variance", k)
        te = _value(df, "test", "cumulative_explained_variance", k)
        if math.isfinite(tr) and math.isfinite(te):
            self.add(dataset, model, "variance_gap", 100.0 * (tr - te),
                     f"{100 * tr:.1f} % on the training split, {100 * te:.1f} % on the test split, "
                     f"{k} synergies")
        if (df["metric"] == "mse").any():
            tr_m, te_m = _value(df, "train", "mse", k), _value(df, "test", "mse", k)
            if math.isfinite(tr_m) and math.isfinite(te_m) and tr_m > 0:
                self.add(dataset, model, "test_error_ratio", te_m / tr_m,
                         f"test MSE {te_m:.3g}, training MSE {tr_m:.3g}")

    def generated(self, s: Mapping[str, Any]) -> None:
        """Checks of one ``generate.json`` summary."""
        ds, model = str(s["dataset"]), str(s["model"])
        self.add(ds, model, "generated_clipped", float(s["clipped_frames_pct"]),
                 f"{s['n_generated']} motion(s)")
        geo = s.get("geodesics")
        if geo:
            n = len(geo)
            bad = n - int(s.get("geodesics_converged", 0))
            self.add(ds, model, "geodesics_not_converged", 100.0 * bad / n, f"{bad} of {n} geodesics")

    def grasps(self, dataset: str, source: str, df: Any) -> None:
        """Checks of one dataset's simulated grasps from one source (rows of ``grasp.parquet``)."""
        model = "" if source == "recorded" else source.partition(":")[2]
        n = len(df)
        held = int(df.success.sum())
        self.add(dataset, model, "grasp_dropped", 100.0 * (n - held) / max(n, 1),
                 f"{held} of {n} {source} grasps on the {df.hand.iloc[0]} held")
        self.add(dataset, model, "grasp_penetration_p95", float(np.percentile(df.max_penetration_mm, 95)),
                 f"max {_fmt(float(df.max_penetration_mm.max()))} mm")

    def grasp_learning(self, dataset: str, df: Any) -> None:
        """Checks of one dataset's PI² runs (rows of ``grasp_learning.parquet``)."""
        last = df[df["update"] == df["update"].max()]
        n = len(last)
        held = int(last.success.sum())
        self.add(dataset, "", "grasp_learning_dropped", 100.0 * (n - held) / max(n, 1),
                 f"{held} of {n} held-out object(s) held after {int(df['update'].max())} update(s)")

    def aligned(self, dataset: str, X: np.ndarray, ids: Sequence[str], joint_names: Sequence[str]) -> None:
        """The largest step between consecutive frames of the aligned motions ``X``, shape
        (n_recordings, n_joints, length)."""
        if X.ndim != 3 or X.shape[2] < 2:
            return
        steps = np.abs(np.diff(X, axis=2))
        i, j, t = (int(x) for x in np.unravel_index(int(np.argmax(steps)), steps.shape))
        self.add(dataset, "", "aligned_step", float(steps[i, j, t]),
                 f"{joint_names[j]} in {ids[i]} at frame {t + 1} of {X.shape[2]}")

    def frame(self) -> Any:
        """The checks as a DataFrame with :data:`QUALITY_COLUMNS`."""
        import pandas as pd

        return pd.DataFrame([c.row() for c in self.checks], columns=QUALITY_COLUMNS)


def _names(names: Sequence[str], n: int = 6) -> str:
    return ", ".join(names[:n]) + (f" (+{len(names) - n} more)" if len(names) > n else "")


def _value(df: Any, split: str, metric: str, k: int | None) -> float:
    sel = df[(df["split"] == split) & (df["metric"] == metric)]
    sel = sel[sel["n_synergies"].isna()] if k is None else sel[sel["n_synergies"] == k]
    return float(sel["value"].iloc[0]) if len(sel) else math.nan


def max_step(values: np.ndarray) -> tuple[float, int, int]:
    """Largest |x[t] - x[t-1]| over frames and channels, ignoring unmeasured (NaN) values.

    Returns ``(step, frame, channel)`` with ``frame`` the later of the two frames; (0, 0, 0)
    for fewer than two frames.
    """
    if values.shape[0] < 2:
        return 0.0, 0, 0
    d = np.abs(np.diff(values, axis=0))
    d = np.where(np.isfinite(d), d, -1.0)
    t, j = np.unravel_index(int(np.argmax(d)), d.shape)
    return max(float(d[t, j]), 0.0), int(t) + 1, int(j)


def constant_channels(blocks: Sequence[np.ndarray], atol: float = 0.0) -> np.ndarray:
    """Channels that never change over all of ``blocks`` (each (n_frames, n_channels)) or are
    never measured (NaN everywhere); a boolean mask of shape (n_channels,)."""
    if not blocks:
        return np.zeros(0, dtype=bool)
    X = np.vstack(blocks)
    finite = np.isfinite(X)
    never = ~finite.any(axis=0)
    with np.errstate(invalid="ignore"):
        lo = np.where(finite, X, np.inf).min(axis=0)
        hi = np.where(finite, X, -np.inf).max(axis=0)
    return never | (hi - lo <= atol)
