"""Pipeline configuration: YAML in ``configs/``, validated once into typed objects.

Precedence: command-line options > the YAML file > the defaults written here.
Keys are validated strictly (an unknown key is an error, usually a typo); every bad
field gives one line of the :class:`ConfigError` message.
"""

from __future__ import annotations

import enum
import glob
import math
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import (
    Field,
    PositiveFloat,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from synpipe.errors import ConfigError
from synpipe.models import KINDS
from synpipe.models.configs import Features, PCAConfig, model_config_type
from synpipe.models.configs import Strict as _Strict


class OnError(enum.StrEnum):
    FAIL = "fail"
    SKIP = "skip"


#: every model kind's config class, joined on ``kind`` (:mod:`synpipe.models.configs`); rebuilt
#: when a kind is registered (:func:`refresh_model_kinds`)
ModelConfig: Any = model_config_type({name: spec.config for name, spec in KINDS.items()})


def _default_models() -> dict[str, Any]:
    return {
        "pca_pos": PCAConfig(features=Features.POSTURE),
        "pca_posvel": PCAConfig(features=Features.POSTURE_VELOCITY, standardize=True),
    }


#: Built-in retargeting targets (:mod:`synpipe.robots.retarget`).
RobotName = Literal["ub_hand_iv", "schunk_svh", "shadow_hand", "allegro_hand", "graspit_human20",
                    "graspit_shadow", "kuka_lwr4p", "kit_prosthesis", "urdf"]
Finger = Literal["thumb", "index", "middle", "ring", "little"]
#: The CLIK's fingertip weights of a hand retargeting: thumb and index first (precision grasps).
DEFAULT_FINGER_WEIGHTS: dict[Finger, float] = {"thumb": 1.0, "index": 1.0, "middle": 0.5, "ring": 0.25,
                                               "little": 0.25}


class RetargetConfig(_Strict):
    """A dataset made by retargeting another dataset's recordings onto a robot (issue 4)."""

    source: str = Field(description="the dataset (with a raw folder) whose calibrated recordings "
                        "are retargeted: Kinect fingertips (CLIK) or glove angles (joint map) for "
                        "hands, MVNX for the arm")
    target: RobotName = Field(description="built-in robot model, or `urdf` for the hand in `urdf`")
    urdf: Path | None = Field(None, description="target urdf: the robot hand's URDF (or xacro) file")
    palm_link: str | None = Field(
        None, description="target urdf: the palm link, the root of the fingers (default: the top of "
        "the rigid body where the fingertips' chains meet, docs/retargeting.md)")
    tips: dict[Finger, str] | None = Field(
        None, description="target urdf: human finger -> the URDF link of the robot fingertip it drives "
        "(default: leaf links named like th/ff/mf/rf/lf or thumb/index/middle/ring/little)")
    mapping: Literal["palm", "displacement"] = Field(
        "palm", description="hands: `palm` puts the measured palm frame on the robot's palm and each "
        "fingertip, relative to its finger base, scaled by robot / subject finger length; "
        "`displacement` moves the robot's open-hand tips by the fingertips' displacement from the "
        "open-hand frame, on a robot scaled to the subject (seed 004, 2.1)")
    weights: dict[Finger, PositiveFloat] = Field(
        default_factory=lambda: dict(DEFAULT_FINGER_WEIGHTS),
        description="hands: weight of each fingertip in the CLIK where coupled fingers cannot all be "
        "reached (thumb and index first, for precision grasps); a finger not named keeps its default")

    @field_validator("weights")
    @classmethod
    def _weights_over_defaults(cls, v: dict[Finger, float]) -> dict[Finger, float]:
        return {**DEFAULT_FINGER_WEIGHTS, **v}  # a finger not named keeps its default weight

    @model_validator(mode="after")
    def _urdf_with_urdf(self) -> RetargetConfig:
        given = [k for k in ("urdf", "palm_link", "tips") if getattr(self, k) is not None]
        if self.target == "urdf" and self.urdf is None:
            raise ValueError("target urdf: expected the robot's URDF file in `urdf`, got none")
        if self.target != "urdf" and given:
            raise ValueError(f"expected {given} only with target: urdf, got target {self.target}")
        return self
    generated: str | None = Field(
        None, description="retarget the motions this model of the source dataset generates (its "
        "generate section) instead of the source's recordings, e.g. the synergy primitives' grasps")
    robot_options: dict[str, Any] = Field(
        default_factory=dict, description="keyword options of the robot model, e.g. {coupled: "
        "false} (UB Hand IV) or {coupling: eq1} (SVH)")
    space: Literal["motors", "joints"] = Field(
        "motors", description="write the independent motors (15 for the UB Hand IV, 9 for the "
        "SVH) or every joint")
    subjects: Path | None = Field(
        None, description="YAML table of subject sizes: {<subject>: {hand_length_m: 0.18}} or "
        "{<subject>: {finger_lengths_m: {thumb: .., index: .., ...}}}")
    scaling: Literal["subject", "none"] = Field(
        "subject", description="scale each robot finger to the subject's (seed 004, 2.1), or not")
    reference: int | str | None = Field(
        None, description="hands: the frame of the open-hand posture (default 0); arm: the MVNX "
        "calibration pose of the T-pose (default 'tpose'), or 'first_frame' when the motion "
        "starts in a T-pose")
    side: Literal["right", "left"] = Field("right", description="arm: which human arm")
    tol_mm: float = Field(0.1, gt=0, description="hands: fingertip tolerance of the CLIK, mm")
    tol_deg: float = Field(0.01, gt=0, description="arm: orientation and elbow tolerance, deg")
    max_iter: int = Field(100, ge=1)


class AlignConfig(_Strict):
    """DTW time alignment of whole motions (seed 004, 2.4): the ``align`` stage."""

    by: str = Field("task", description="metadata key whose groups share a reference (task / grasp type)")
    reference: Literal["medoid", "dba"] = Field(
        "medoid", description="the group's medoid, or its DTW barycentre (DBA)")
    band: float = Field(0.1, gt=0, le=1, description="Sakoe-Chiba band, fraction of the longer length")
    length: int = Field(100, ge=2, description="frames N of every aligned motion")


class GraspLearningConfig(_Strict):
    """Seed 004, section 3: a network from object features to synergy coefficients, refined by PI²."""

    model: str = Field(description="the dataset's PCA model whose synergy coefficients are learnt (seed "
                       "004: 3 hand synergies)")
    held_out: list[str] | None = Field(
        None, min_length=1, description="objects the network never sees (default: the last object by name of "
        "every grasp type that has two or more)")
    updates: int = Field(5, ge=1, description="PI² updates")
    samples: int = Field(8, ge=2, description="K: the grasps sampled around θ per update")
    sigma_init: float = Field(0.25, gt=0, description="Σ_init = (sigma_init × the training coefficients' "
                              "standard deviation)², diagonal (seed 004 prints no value)")
    decay: float = Field(0.8, gt=0, le=1, description="γ: Σ is multiplied by it after every update "
                         "(seed 004: 0 < γ ≤ 1, no value printed)")
    sensitivity: float = Field(10.0, gt=0, description="h of PI²'s weights exp(-h (S - min S) / "
                               "(max S - min S)) (Theodorou et al. 2010)")
    epochs: int = Field(600, ge=1, description="the network's training epochs (Adam)")
    hidden: int = Field(16, ge=1, description="hidden units of the network's one hidden layer")
    seed: int = 0


class GraspConfig(_Strict):
    """Execute the grasps in MuJoCo (issue 16; seed 002, IV-B): the ``grasp`` stage."""

    hand: Literal["human", "schunk_svh", "shadow_hand", "allegro_hand", "urdf"] | None = Field(
        None, description="the simulated hand (default: the retarget target's, else the human hand)")
    urdf: Path | None = Field(None, description="hand urdf: the URDF (with collision meshes)")
    palm_link: str | None = Field(None, description="hand urdf: the palm link (default: as for "
                                      "retarget.palm_link)")
    tips: dict[Finger, str] | None = Field(None, description="hand urdf: finger -> tip link")
    objects: Path = Field(description="the object catalogue: name -> shape, dimensions, mass_kg, friction "
                          "(synpipe.grasp.objects)")
    generated: str | None = Field(None, description="also grasp the motions this model of the dataset "
                                  "generates (its generate section), e.g. the synergy primitives")
    recordings: Literal["all", "test"] = Field("all", description="which recorded grasps to execute")
    hand_length_m: PositiveFloat = Field(0.19, description="human hand: its length (wrist crease to the "
                                         "middle fingertip)")
    shakes: int = Field(1, ge=0, description="times through the six shake directions ±x, ±y, ±z")
    shake_accel: float = Field(9.81, ge=0, description="m/s² of each shake")
    shake_s: PositiveFloat = Field(0.25, description="seconds per shake direction")
    closing_fraction: float = Field(0.9, gt=0, le=1, description="seed 002: the closing phase starts at this "
                                    "fraction of the final closing")
    kp: PositiveFloat = Field(1.0, description="position servo stiffness, N m / rad")
    max_torque: PositiveFloat = Field(0.3, description="servo torque limit, N m")
    squeeze: float = Field(0.1, ge=0, description="rad the servo holds past the touching posture")
    hand_friction: float = Field(0.5, ge=0, description="the hand geoms' friction (the pair takes the "
                                 "larger)")
    penetration_tol_mm: PositiveFloat = Field(3.0, description="interpenetration a grasp may have")
    hold_mm: PositiveFloat = Field(10.0, description="success: the object stays within this distance...")
    hold_deg: PositiveFloat = Field(10.0, description="... and this rotation of where it was held")
    cone_edges: int = Field(8, ge=3, description="edges of each linearised friction cone of ε")
    classes: dict[str, Literal["power", "precision", "lateral"]] = Field(
        default_factory=dict, description="grasp type -> where the object is held, for types the built-in "
        "table (synpipe.grasp.objects.GRASP_CLASSES) lacks")
    pictures: int = Field(1, ge=0, description="example pictures per grasp type and source")
    learning: GraspLearningConfig | None = Field(
        None, description="seed 004's network + PI² (the grasp_learning stage)")

    @model_validator(mode="after")
    def _urdf_with_urdf(self) -> GraspConfig:
        given = [k for k in ("urdf", "palm_link", "tips") if getattr(self, k) is not None]
        if self.hand == "urdf" and self.urdf is None:
            raise ValueError("hand urdf: expected the hand's URDF file in `urdf`, got none")
        if self.hand != "urdf" and given:
            raise ValueError(f"expected {given} only with hand: urdf, got hand {self.hand}")
        return self


class DatasetConfig(_Strict):
    raw: Path | None = Field(None, description="folder of raw recordings (searched recursively)")
    retarget: RetargetConfig | None = Field(
        None, description="instead of a raw folder: retarget another dataset onto a robot")
    format: str = Field("auto", description="reader name, or 'auto' to sniff every file")
    include: list[str] | None = Field(
        None, min_length=1, description="only the files (paths relative to `raw`, glob patterns) that "
        "match one of these belong to the dataset; all if unset.  `synpipe init` writes these when "
        "one folder holds several formats or joint sets")
    joints: list[str] | None = Field(None, min_length=1,
                                     description="joints to keep, in order; all if unset")
    channels: Literal["varying", "all"] = Field(
        "varying", description="varying: channels that never change or are never measured over the "
        "whole dataset are left out of fits and errors (listed in the report), so no error is "
        "averaged over channels that carry nothing; all: keep every channel.  The joints listed in "
        "`joints` are always kept (and flagged when constant)")
    calibration: Path | None = Field(
        None, description="calibration file for raw-count recordings that name none "
        "(two-point .cal, Shadow cyberglove.cal XML or YAML, gains/offsets .mat)")
    reader_options: dict[str, Any] = Field(
        default_factory=dict, description="options for the reader, e.g. {topic: /glove/raw} "
        "for ROS bags")
    limits_model: Path | None = Field(
        None, description="MMM reference model XML to read joint limits from; else built-in "
        "tables by joint name")
    align: AlignConfig | None = Field(None, description="DTW-align the motions (needed by mfpca models)")
    grasp: GraspConfig | None = Field(None, description="execute the grasps in MuJoCo (the grasp stage)")
    models: dict[str, ModelConfig] = Field(default_factory=_default_models)

    @model_validator(mode="after")
    def _one_source(self) -> DatasetConfig:
        if (self.raw is None) == (self.retarget is None):
            raise ValueError("expected either a raw folder or a retarget section, got "
                             + ("both" if self.raw is not None else "neither"))
        g = self.grasp
        if g is not None:
            learnt = g.learning.model if g.learning is not None else None
            for what, name in (("generated", g.generated), ("learning.model", learnt)):
                if name is not None and name not in self.models:
                    raise ValueError(f"grasp.{what}: expected a model of this dataset "
                                     f"({sorted(self.models)}), got {name!r}")
            if g.generated is not None and self.models[g.generated].generate is None:
                raise ValueError(f"grasp.generated: expected a model with a generate section, got "
                                 f"{g.generated!r}")
            if g.learning is not None and self.models[g.learning.model].kind != "pca":
                raise ValueError(f"grasp.learning.model: expected a pca model, got {g.learning.model!r} of "
                                 f"kind "
                                 f"{self.models[g.learning.model].kind}")
        functional = [(k, m.kind) for k, m in self.models.items() if "align" in KINDS[m.kind].needs]
        if functional and self.align is None:
            raise ValueError(f"models.{functional[0][0]}: expected an align section for a model of kind "
                             f"{functional[0][1]} (it works on the aligned motions), got none")
        return self

    @field_validator("joints")
    @classmethod
    def _unique_joints(cls, v: list[str] | None) -> list[str] | None:
        if v is not None and len(set(v)) != len(v):
            dup = next(j for j in v if v.count(j) > 1)
            raise ValueError(f"expected each joint once, got {dup!r} twice")
        return v

    @field_validator("models")
    @classmethod
    def _names(cls, v: dict[str, Any]) -> dict[str, Any]:
        for name in v:
            if not name.replace("_", "").isalnum():
                raise ValueError(f"expected model names of letters, digits and _, got {name!r}")
        if not v:
            raise ValueError("expected at least one model, got none")
        return v


class DeriveConfig(_Strict):
    window: int = Field(21, description="Savitzky-Golay window in frames (seed 000: 21)")
    polyorder: int = Field(3, description="Savitzky-Golay polynomial order (seed 000: 3)")
    max_gap_frames: int = Field(
        10, ge=0, description="dropped frames up to this many in a row are filled by linear "
        "interpolation onto the nominal frame grid; a longer gap is an error")

    @model_validator(mode="after")
    def _window(self) -> DeriveConfig:
        if self.window % 2 == 0 or self.window < 3:
            raise ValueError(f"window: expected an odd number >= 3, got {self.window}")
        if not 0 < self.polyorder < self.window:
            raise ValueError(
                f"polyorder: expected 1 <= polyorder < window ({self.window}), got {self.polyorder}")
        return self


class SplitConfig(_Strict):
    ratios: tuple[float, float, float] = Field((2.0, 1.0, 1.0),
                                               description="train:validation:test")
    seed: int = Field(0, ge=0)
    stratify: bool = Field(True, description="split each task / grasp type separately")
    exclude_tasks: list[str] = Field(
        default_factory=lambda: ["calib", "calib_*", "calibration*"],
        description="recordings whose task matches one of these globs (case-insensitive) are calibration "
        "sessions, not tasks: they are left out of every split (and listed in the report)")

    @field_validator("ratios")
    @classmethod
    def _ratios(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if any(r < 0 for r in v) or v[0] <= 0 or v[2] <= 0:
            raise ValueError(f"expected non-negative ratios with train and test > 0, got {v}")
        return v


class ReportConfig(_Strict):
    """How the report looks.  ``title`` is cosmetic: no stage declares it, so changing it
    invalidates nothing (``--force report`` publishes it); ``colors`` and ``dpi`` are parameters
    of the figures stage: a change redraws the figures, and so the report."""

    title: str = "synpipe report"
    colors: list[str] = Field(default_factory=lambda: ["#1f77b4", "#d62728", "#2ca02c",
                                                       "#ff7f0e", "#9467bd"], min_length=1)
    dpi: int = Field(110, gt=0, le=1200)

    @field_validator("colors")
    @classmethod
    def _colors(cls, v: list[str]) -> list[str]:
        from matplotlib.colors import is_color_like

        bad = [c for c in v if not is_color_like(c)]
        if bad:
            raise ValueError(f"expected matplotlib colours, got {bad[0]!r}")
        return v


class Limits(_Strict):
    """The thresholds of one quality check: ``warn`` and / or ``fail`` (null: never)."""

    warn: float | None = None
    fail: float | None = None


def _limits(warn: float | None, fail: float | None) -> Any:
    return Field(default_factory=lambda: Limits(warn=warn, fail=fail))


class QualityConfig(_Strict):
    """Thresholds of the quality verdicts (:mod:`synpipe.core.quality`): a value beyond ``warn``
    marks the number ``warn``, beyond ``fail`` marks it ``fail``.  Only the report stage reads
    them, so changing one re-judges the results without recomputing them."""

    # A retarget is a mapping, not only a solver: a fingertip that misses by more than a few mm
    # puts the robot in another grasp.  At 90 % of frames converged the trajectories are
    # usable; below half, the robot-space synergies describe the robot's limits, not the human.
    retarget_converged: Limits = _limits(90.0, 50.0)
    # 5 mm is about the width of a fingertip pad; 20 mm is a finger's width: another contact.
    retarget_residual_p95: Limits = _limits(5.0, 20.0)
    retarget_residual_mean: Limits = _limits(2.0, 10.0)
    # arm orientation errors: 5 deg is within mocap noise of a segment; 15 deg changes the motion
    retarget_arm_error_p95: Limits = _limits(5.0, 15.0)
    # a mapped glove joint clipped by more than 5 deg (20 deg) by the robot's range
    retarget_clip_p95: Limits = _limits(5.0, 20.0)
    # a joint on a limit in most frames means the robot saturates: its synergies are the limits'
    retarget_limit_frames: Limits = _limits(50.0, 90.0)
    # Human joints at the recording rates used here (>= 30 Hz) do not turn by a radian in one
    # frame (that would be > 30 rad/s sustained over a frame); branch flips and angle wraps jump
    # by about pi or 2 pi, so pi / 2 separates them from any motion.
    joint_step: Limits = _limits(1.0, math.pi / 2)
    # a hand or body point does not move 0.2 m in one frame at >= 30 Hz (6 m/s); a lost track or
    # a swapped marker does
    position_step: Limits = _limits(0.2, 0.5)
    aligned_step: Limits = _limits(1.0, math.pi / 2)
    # a channel that never changes carries no synergy and dilutes every averaged error
    constant_channels: Limits = _limits(0.0, None)
    # seed 002's prosthesis held 94 % of its generated grasps: past a fifth dropped the grasps are
    # not the hand's, past half they do not grasp
    grasp_dropped: Limits = _limits(20.0, 50.0)
    # a finger pad deforms by about 3 mm under a light grip; 10 mm is inside the object
    grasp_penetration_p95: Limits = _limits(3.0, 10.0)
    grasp_learning_dropped: Limits = _limits(20.0, 50.0)
    # interpolated frames are invented data: a few % is fine, a quarter is a different recording
    filled_frames: Limits = _limits(5.0, 25.0)
    # every file not used is listed; any is worth a look
    files_not_used: Limits = _limits(0.0, None)
    recordings_quarantined: Limits = _limits(0.0, None)
    # fewer than 5 test recordings: one recording moves the test numbers by 20 %; fewer than 2
    # is no test at all
    test_recordings: Limits = _limits(5.0, 2.0)
    # explained variance on the test split more than 10 (25) points below the training split:
    # the synergies describe the training recordings, not the task
    variance_gap: Limits = _limits(10.0, 25.0)
    # test MSE 2x (5x) the training MSE: overfitted
    test_error_ratio: Limits = _limits(2.0, 5.0)
    non_finite: Limits = _limits(None, 0.0)
    # generated frames clipped to the joint limits: the model asks for postures the joints
    # cannot take; a tenth (half) of the frames
    generated_clipped: Limits = _limits(10.0, 50.0)
    # a geodesic that did not converge is the best iterate, not a geodesic
    geodesics_not_converged: Limits = _limits(0.0, 50.0)

    @field_validator("*")
    @classmethod
    def _ordered(cls, lim: Limits, info: ValidationInfo) -> Limits:
        from synpipe.core.quality import CHECKS

        spec = CHECKS[str(info.field_name)]
        both = lim.warn is not None and lim.fail is not None
        if both and ((spec.bad == "above" and lim.warn > lim.fail)  # type: ignore[operator]
                     or (spec.bad == "below" and lim.warn < lim.fail)):  # type: ignore[operator]
            side = "at most" if spec.bad == "above" else "at least"
            raise ValueError(f"expected warn {side} fail (values {spec.bad} the threshold are bad), got "
                             f"warn {lim.warn:g}, fail {lim.fail:g}")
        return lim


#: the address forms of a dask scheduler
SCHEDULER_SCHEMES = ("tcp://", "tls://", "ucx://")


class TlsConfig(_Strict):
    """Certificates for a ``tls://`` scheduler (Dask's security settings, client side)."""

    ca_file: Path = Field(description="the certificate authority that signed the cluster's certificates")
    cert: Path = Field(description="this client's certificate")
    key: Path = Field(description="this client's private key")


class ExecutionConfig(_Strict):
    """Where the stages run; part of no cache key (how a result is computed does not change it)."""

    executor: Literal["dask", "serial"] | None = Field(
        None, description="dask (default): an embedded cluster, or --scheduler; serial: one "
                          "instance at a time in this process (debugging, benchmarks)")
    scheduler: str | None = Field(
        None, description="address of a running dask scheduler (tcp://HOST:PORT or tls://...); "
                          "the workspace must be on a path every worker sees")
    tls: TlsConfig | None = None

    @field_validator("scheduler")
    @classmethod
    def _scheduler(cls, v: str | None) -> str | None:
        if v is not None and not v.startswith(SCHEDULER_SCHEMES):
            raise ValueError(f"expected an address such as tcp://HOST:8786, got {v!r}")
        return v


def available_cpus() -> int:
    """The CPUs this process may run on (the affinity mask: a container's or taskset's share)."""
    import os

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


class PipelineConfig(_Strict):
    name: str = Field("demo", description="outputs go to reports/<name>/")
    datasets: dict[str, DatasetConfig]
    jobs: int = Field(default_factory=available_cpus, ge=1,
                      description="worker processes (default: the CPUs this machine lets us use)")
    execution: ExecutionConfig = ExecutionConfig()
    on_error: OnError = OnError.FAIL
    derive: DeriveConfig = DeriveConfig()
    split: SplitConfig = SplitConfig()
    report: ReportConfig = ReportConfig()
    quality: QualityConfig = QualityConfig()

    @field_validator("datasets")
    @classmethod
    def _datasets(cls, v: dict[str, DatasetConfig]) -> dict[str, DatasetConfig]:
        if not v:
            raise ValueError("expected at least one dataset, got none")
        for name in v:
            if not name.replace("_", "").replace("-", "").isalnum():
                raise ValueError(f"expected dataset names of letters, digits, - and _, got {name!r}")
        for name, d in v.items():
            if d.retarget is None:
                continue
            src = v.get(d.retarget.source)
            if src is None or src.raw is None:
                raise ValueError(f"{name}.retarget.source: expected a dataset with a raw folder "
                                 f"(one of {sorted(k for k, x in v.items() if x.raw is not None)}), "
                                 f"got {d.retarget.source!r}")
            gen = d.retarget.generated
            if gen is not None and (gen not in src.models or src.models[gen].generate is None):
                ok = sorted(k for k, m in src.models.items() if m.generate is not None)
                raise ValueError(f"{name}.retarget.generated: expected a model of {d.retarget.source} with a "
                                 f"generate section (one of {ok}), got {gen!r}")
        return v

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not v or not v.replace("_", "").replace("-", "").isalnum():
            raise ValueError(f"expected a name of letters, digits, - and _, got {v!r}")
        return v

    def resolve_paths(self, base: Path) -> PipelineConfig:
        """Make dataset paths absolute, relative to ``base`` (the workspace)."""
        def resolved(d: DatasetConfig) -> DatasetConfig:
            rt = d.retarget
            if rt is not None:
                rt = rt.model_copy(update={k: (base / getattr(rt, k)).resolve()
                                           for k in ("subjects", "urdf") if getattr(rt, k) is not None})
            gr = d.grasp
            if gr is not None:
                gr = gr.model_copy(update={k: (base / getattr(gr, k)).resolve()
                                           for k in ("objects", "urdf") if getattr(gr, k) is not None})
            return d.model_copy(update={"retarget": rt, "grasp": gr})

        ds = {
            k: resolved(d).model_copy(update={
                "raw": None if d.raw is None else (base / d.raw).resolve(),
                "limits_model": None if d.limits_model is None else (base / d.limits_model).resolve(),
                "calibration": None if d.calibration is None else (base / d.calibration).resolve(),
            })
            for k, d in self.datasets.items()
        }
        ex = self.execution
        if ex.tls is not None:
            ex = ex.model_copy(update={"tls": ex.tls.model_copy(update={
                k: (base / getattr(ex.tls, k)).resolve() for k in ("ca_file", "cert", "key")})})
        return self.model_copy(update={"datasets": ds, "execution": ex})


def _model_error(err: Any) -> tuple[list[Any], str | None, str | None]:
    """The location of an error inside a model section without the union's kind tag, for a key the
    kind does not have or a kind nobody registered the message (with a "did you mean"), and the kind."""
    import difflib

    loc = list(err["loc"])
    kind = None
    for i in range(len(loc) - 2):
        if loc[i] == "models" and isinstance(loc[i + 2], str) and loc[i + 2] in KINDS:
            kind = str(loc.pop(i + 2))
            break
    if err["type"] == "union_tag_invalid":
        tag = str(err.get("ctx", {}).get("tag", ""))
        from synpipe.models import BROKEN

        if tag in BROKEN:
            return loc + ["kind"], f"kind {tag!r}: its plugin did not load ({BROKEN[tag]})", None
        close = difflib.get_close_matches(tag, list(KINDS), n=1)
        return loc + ["kind"], (f"expected one of {', '.join(KINDS)}, got {tag!r}"
                                + (f" (did you mean {close[0]!r}?)" if close else "")), None
    if err["type"] == "extra_forbidden" and kind is not None and len(loc) >= 3 and loc[-3] == "models":
        key = str(loc[-1])  # a key right under the model (one in its generate / sweep is pydantic's)
        fields = list(KINDS[kind].config.model_fields)
        close = difflib.get_close_matches(key, fields, n=1)
        others = [k for k, spec in KINDS.items() if key in spec.config.model_fields]
        hint = (f" (a setting of kind {', '.join(others)})" if others else
                f" (did you mean {close[0]!r}?)" if close else "")
        return loc, f"expected a setting of a {kind} model ({', '.join(fields)}), got {key!r}{hint}", kind
    return loc, None, kind


def _unwrap(tp: Any) -> Any:
    """``X`` of ``X | None`` and of ``Annotated[X, ...]`` (the one config section a field holds)."""
    from typing import Annotated, get_args, get_origin

    from pydantic import BaseModel

    while True:
        origin = get_origin(tp)
        if origin is Annotated:
            tp = get_args(tp)[0]
            continue
        if origin is not None and type(None) in get_args(tp):
            args = [a for a in get_args(tp) if a is not type(None)]
            models = [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
            tp = models[0] if len(models) == 1 else args[0] if len(args) == 1 else tp
            if tp in args:
                continue
        return tp


def _annotation_at(loc: list[Any], kind: str | None = None) -> Any:
    """The type the config declares at key path ``loc``, a model section's by its ``kind`` (None
    where the path leaves the declared sections: an unknown key, a model of no known kind)."""
    from typing import get_args, get_origin

    from pydantic import BaseModel

    tp: Any = PipelineConfig
    for i, part in enumerate(loc):
        tp = _unwrap(tp)
        if i >= 2 and loc[i - 2] == "models" and kind in KINDS:  # the union of kinds: this one's
            tp = KINDS[str(kind)].config
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            field = tp.model_fields.get(str(part))
            if field is None:
                return None
            tp = field.annotation
        elif get_origin(tp) is dict:
            tp = get_args(tp)[1]
        elif get_origin(tp) in (list, tuple) and get_args(tp):
            tp = get_args(tp)[0]
        else:
            return None
    return _unwrap(tp)


#: pydantic's error types in plain words (the rest: its message with "Input should be" as "expected")
_PLAIN = {
    "int_parsing": "expected a whole number", "int_type": "expected a whole number",
    "int_from_float": "expected a whole number", "float_parsing": "expected a number",
    "float_type": "expected a number", "finite_number": "expected a finite number",
    "bool_parsing": "expected true or false", "bool_type": "expected true or false",
    "string_type": "expected text", "list_type": "expected a list", "tuple_type": "expected a list",
    "dict_type": "expected a mapping of settings", "model_type": "expected a mapping of settings",
    "model_attributes_type": "expected a mapping of settings",
    "greater_than": "expected a number greater than {gt}",
    "greater_than_equal": "expected a number of at least {ge}",
    "less_than": "expected a number less than {lt}", "less_than_equal": "expected a number of at most {le}",
    "too_short": "expected at least {min_length} item(s)",
    "too_long": "expected at most {max_length} item(s)",
    "literal_error": "expected {expected}", "enum": "expected {expected}",
    "path_type": "expected a path", "none_required": "expected nothing (null)",
}


def _plain_error(err: Any, loc: list[Any], kind: str | None) -> tuple[list[Any], str]:
    """One pydantic error in the config's own words: (key path, ``expected ..., got ...``)."""
    import difflib
    from typing import get_args, get_origin

    from pydantic import BaseModel

    etype, got = err["type"], err.get("input")
    if etype == "extra_forbidden":
        section = _annotation_at(loc[:-1], kind)
        key = str(loc[-1])
        if isinstance(section, type) and issubclass(section, BaseModel):
            fields = list(section.model_fields)
            close = difflib.get_close_matches(key, fields, n=1)
            where = ".".join(str(p) for p in loc[:-1]) or "the top level"
            return loc, (f"expected a setting of {where} ({', '.join(fields)}), got {key!r}"
                         + (f" (did you mean {close[0]!r}?)" if close else ""))
        return loc, f"expected no setting {key!r} here, got one"
    if etype == "missing":
        if loc and isinstance(loc[-1], int):  # a tuple one value short
            tp = _annotation_at(loc[:-1], kind)
            n = len(get_args(tp)) if get_origin(tp) is tuple else None
            have = err.get("input")
            count = f"{len(have)}: {have!r}" if isinstance(have, list | tuple) else repr(have)
            return loc[:-1], f"expected {n if n else 'more'} values, got {count}"
        return loc, "expected a value, got none"
    if etype == "value_error":
        msg = err["msg"].removeprefix("Value error, ")
    elif etype in _PLAIN:
        try:
            msg = _PLAIN[etype].format(**err.get("ctx", {}))
        except (KeyError, IndexError):
            msg = _PLAIN[etype].split(" {")[0]
    else:
        msg = err["msg"].replace("Input should be", "expected").replace("Value error, ", "")
    got_s = "" if isinstance(got, dict) or ", got " in msg else f", got {got!r}"
    return loc, msg + got_s


def _format_errors(source: str, exc: ValidationError, sets: dict[str, str] | None = None) -> str:
    """One line per error; an error at a key given with ``--set KEY=VALUE`` names that option."""
    lines = []
    for err in exc.errors():
        where, msg, kind = _model_error(err)
        if msg is None:
            where, msg = _plain_error(err, where, kind)
        loc = ".".join(str(p) for p in where) or "(top level)"
        # the --set whose key path the error lies on (or under: a misspelt section of its key)
        origin = next((f"--set {k}={v}" for k, v in (sets or {}).items()
                       if loc == k or loc.startswith(k + ".") or k.startswith(loc + ".")), source)
        lines.append(f"{origin}: {loc}: {msg}")
    return "\n".join(lines)


def apply_sets(data: dict[str, Any], sets: list[str]) -> tuple[dict[str, Any], dict[str, str]]:
    """``data`` with each ``KEY=VALUE`` of ``sets`` applied (dotted keys into nested sections,
    values parsed as YAML: ``11``, ``true``, ``[0.7, 0.15, 0.15]``, ``posture``); also the keys
    and their texts, so that validation errors can name the option they came from.

    Raises
    ------
    ConfigError
        A ``--set`` without ``=``, with an empty key, with a value that is not YAML, or whose
        key path runs through a setting that is not a section.
    """
    import copy

    out = copy.deepcopy(data)
    given: dict[str, str] = {}
    for item in sets:
        key, sep, text = item.partition("=")
        key = key.strip()
        parts = key.split(".")
        if not sep or not key or not all(parts):
            raise ConfigError(f"--set: expected KEY=VALUE with a dotted KEY (e.g. derive.window=11), "
                              f"got {item!r}")
        try:
            value = yaml.safe_load(text) if text.strip() else ""
        except yaml.YAMLError as exc:
            raise ConfigError(f"--set {item}: expected a YAML value after '=', got "
                              f"{getattr(exc, 'problem', None) or exc}") from None
        node = out
        for i, part in enumerate(parts[:-1]):
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(f"--set {item}: expected {'.'.join(parts[:i + 1])} to be a section of "
                                  f"settings, got the value {child!r}")
            node = child
        node[parts[-1]] = value
        given[key] = text
    return out, given


class DuplicateKeyError(yaml.constructor.ConstructorError):
    """A mapping in a YAML file names one key twice."""


class UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a key given twice in one mapping.

    PyYAML keeps the last value in silence, so a setting written twice in a config (an
    edit above an old line) would be ignored where it was meant.  Merge keys (``<<:
    *anchor``) may still be overridden: that is what they are for.
    """

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        if isinstance(node, yaml.MappingNode):
            first: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    seen = first.get(key)
                except TypeError:  # an unhashable key: the base class says so
                    break
                line = key_node.start_mark.line + 1
                if seen is not None:
                    raise DuplicateKeyError(
                        None, None, f"expected each key once, got {key} again (first at line {seen})",
                        key_node.start_mark)
                first[key] = line
        return super().construct_mapping(node, deep=deep)


def _utf8_text(raw: bytes, source: str) -> str:
    """``raw`` decoded as UTF-8, or a ConfigError naming the first bad byte and its line."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        bad = raw[exc.start]
        line = raw.count(b"\n", 0, exc.start) + 1
        hint = ""
        if raw[:2] in (b"\xff\xfe", b"\xfe\xff"):
            hint = " (a UTF-16 byte-order mark: save the file as UTF-8)"
        raise ConfigError(f"{source}: expected UTF-8 text, got byte 0x{bad:02x} at line {line}"
                          f"{hint}") from None


def load_config(path: Path | None = None, *, data: dict[str, Any] | None = None,
                overrides: dict[str, Any] | None = None, sets: list[str] | None = None) -> PipelineConfig:
    """Load and validate a pipeline config.

    Parameters
    ----------
    path : Path, optional
        YAML file; ``data`` is used instead when given.
    overrides : dict, optional
        Top-level values from the command line; they win over the file.
    sets : list of str, optional
        ``KEY=VALUE`` items (``--set``, :func:`apply_sets`), applied after ``overrides``.

    Raises
    ------
    ConfigError
        One line per bad field: ``<file>: <key path>: <problem>, got <value>``.
    """
    source = str(path) if path is not None else "<config>"
    if data is None:
        if path is None:
            raise ConfigError("expected a config file, got none")
        try:
            raw = Path(path).read_bytes()
        except OSError as exc:
            raise ConfigError(f"{source}: expected a readable YAML file, got {exc.strerror}") from None
        text = _utf8_text(raw, source)
        try:
            data = yaml.load(text, Loader=UniqueKeyLoader)  # noqa: S506 (a SafeLoader)
        except DuplicateKeyError as exc:
            line = exc.problem_mark.line + 1 if exc.problem_mark is not None else 0
            raise ConfigError(f"{source}:line {line}: {exc.problem}") from None
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f":line {mark.line + 1}" if mark is not None else ""
            raise ConfigError(f"{source}{where}: expected valid YAML, got "
                              f"{getattr(exc, 'problem', None) or exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping of settings, got {type(data).__name__}")
    data = {**data, **(overrides or {})}
    given: dict[str, str] = {}
    if sets:
        data, given = apply_sets(data, sets)
    try:
        return PipelineConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_format_errors(source, exc, given)) from None


def _dataset_name(folder: str) -> str:
    """A valid dataset name from a folder name (``2024.01.15`` -> ``2024_01_15``)."""
    name = "".join(c if c.isalnum() or c in "-_" else "_" for c in folder).strip("_")
    return name or "recordings"


#: formats whose recordings are single postures (one frame each): no posture + velocity models
STATIC_FORMATS = ("posture_table",)


def _is_bag(p: Path) -> bool:
    return (p / "metadata.yaml").is_file()


def dataset_folders(raw: Path) -> list[Path]:
    """The folders of ``raw`` that are datasets: every sub-folder holding files, or ``raw`` itself.

    A ROS 2 bag is a folder, but a recording: bag folders are recordings of the folder they are
    in, never datasets of their own.  Recordings beside the sub-folders make ``raw`` one dataset;
    notes and tables (a subject table, ground truth) do not.
    """
    from synpipe.engine.rawfiles import list_raw
    from synpipe.io.registry import recording_suffixes

    visible = [p for p in sorted(raw.iterdir()) if not p.name.startswith(".")]
    subs = [p for p in visible if p.is_dir() and not _is_bag(p) and list_raw(p).files]
    suffixes = recording_suffixes() - {".txt", ".json", ".yaml", ".yml"}
    top = [p for p in visible if (p.is_file() and any(p.name.lower().endswith(s) for s in suffixes))
           or (p.is_dir() and _is_bag(p))]
    return subs if subs and not top else [raw]


def default_config_for(raw: Path, name: str, workspace: Path) -> tuple[dict[str, Any], list[str]]:
    """The default pipeline for a folder, and what was decided about it (one line each).

    One dataset per sub-folder holding files (:func:`dataset_folders`); a folder whose
    recordings differ in format, joint set or units becomes one dataset per (format, joint
    set, units), each listing its files in ``include``, since one synergy model needs one
    kind of recording.
    """
    from synpipe.engine.rawfiles import group_files, list_raw

    raw = raw.resolve()  # a command-line path: relative to the current folder
    if not raw.is_dir():
        raise ConfigError(f"--raw {raw}: expected a folder of recordings, got "
                          f"{'a file' if raw.exists() else 'nothing there'}")
    datasets: dict[str, Any] = {}
    notes: list[str] = []
    for folder in dataset_folders(raw):
        base = _dataset_name(folder.name)
        listing = list_raw(folder)
        groups, rest = group_files(listing)
        entry = {"raw": str(folder), **_lone_aux(listing.files)}

        def own(fmt: str, entry: dict[str, Any] = entry) -> dict[str, Any]:
            # an MMM model gives limits to MMM motions only; static postures have no velocities
            out = {k: v for k, v in entry.items() if k != "limits_model" or fmt == "mmm"}
            if fmt in STATIC_FORMATS:
                out["models"] = {"pca_pos": {"kind": "pca", "features": "posture"}}
            return out

        if len(groups) <= 1:
            datasets[base] = own(groups[0].format if groups else "")
            continue
        counts: dict[str, int] = {}
        for g in groups:
            counts[g.format] = counts.get(g.format, 0) + 1
        names = []
        for i, g in enumerate(groups):
            ds = f"{base}_{_dataset_name(g.format)}"
            if counts[g.format] > 1:
                ds += f"_{len(g.joints)}{g.units}"
            while ds in datasets:
                ds += "_"
            # the files that are not recordings (and the folder's problems) are reported once, by the
            # first dataset
            files = g.files + (rest + [rel for rel, _, _ in listing.problems] if i == 0 else [])
            datasets[ds] = {**own(g.format), "include": [glob.escape(f) for f in sorted(files)]}
            names.append(f"{ds} ({g.describe()})")
        notes.append(f"{folder}: recordings of {len(groups)} formats or joint sets, one dataset each: "
                     + "; ".join(names))
    return {"name": name, "datasets": datasets}, notes


def _lone_aux(files: list[Path]) -> dict[str, str]:
    """``calibration`` and ``limits_model`` for a dataset whose folder holds exactly one of each.

    Raw-count recordings that name no calibration (ROS bags, Ninapro files) are then calibrated
    with the folder's calibration file (recordings that name their own keep theirs); an MMM
    reference model beside MMM motions gives their joint limits.
    """
    from synpipe.io.registry import sniff_aux

    kinds: dict[str, list[Path]] = {}
    for p in files:
        aux = sniff_aux(p)
        if aux is not None:
            kinds.setdefault(aux.format if aux.kind == "model" else aux.kind, []).append(p)
    out = {}
    if len(kinds.get("calibration", [])) == 1:
        out["calibration"] = str(kinds["calibration"][0])
    if len(kinds.get("mmm_model", [])) == 1:
        out["limits_model"] = str(kinds["mmm_model"][0])
    return out


def write_config(path: Path, data: dict[str, Any], notes: list[str], raw: Path) -> None:
    """Write ``data`` (a default config, :func:`default_config_for`) as an editable YAML file.

    Every setting is written out with its default (the models of each dataset, derive, split,
    quality), so the file shows what there is to edit; paths under the workspace are relative.
    """
    from synpipe.fsutil import atomic_write_text

    cfg = PipelineConfig.model_validate(data)
    full = cfg.model_dump(mode="json", exclude={"report"})
    base = path.parent.parent.resolve()
    for d in full["datasets"].values():
        for key in ("raw", "calibration", "limits_model"):
            if d.get(key):
                p = Path(d[key])
                d[key] = str(p.relative_to(base)) if p.is_relative_to(base) else str(p)
        for key in [k for k, v in d.items() if v is None or v == {}]:
            del d[key]  # unset options stay out of the way
        for m in d["models"].values():
            for key in [k for k, v in m.items() if v is None]:
                del m[key]
    header = [f"# synpipe pipeline written by `synpipe init --raw {raw} --name {cfg.name}`.",
              "# Every setting is shown with its default; see synpipe/config.py for what each one means.",
              *(f"# note: {line}" for line in notes), ""]
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, "\n".join(header) + yaml.safe_dump(full, sort_keys=False, width=100))


def refresh_model_kinds() -> None:
    """Rebuild the config's model union from the registered kinds (:func:`synpipe.models.register`
    calls it), so a kind registered after import is accepted."""
    global ModelConfig
    ModelConfig = model_config_type({name: spec.config for name, spec in KINDS.items()})
    # pydantic keeps the evaluated annotation: replace it, then rebuild the validators
    DatasetConfig.model_fields["models"].annotation = dict[str, ModelConfig]
    DatasetConfig.model_rebuild(force=True)
    PipelineConfig.model_rebuild(force=True)


def config_json_schema() -> dict[str, Any]:
    """The JSON schema (draft 2020-12) of a pipeline config, from the pydantic classes above: every
    section, setting, type, bound, default and description, and the model kinds registered now."""
    schema = PipelineConfig.model_json_schema()
    return {**schema, "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "synpipe pipeline config",
            "description": "A synpipe pipeline: datasets of recordings, their synergy models and the "
                           "stage settings (synpipe schema writes this file)."}
