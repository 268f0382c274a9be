r"""The embedded demo corpus: synthetic recordings with a known nonlinear structure.

Everything is generated deterministically from one integer ``seed``; the same seed
gives byte-identical files.  Two datasets mimic the KIT datasets of the seed papers.

Bimanual arm motions (MMM, 14 joints, 100 Hz)
---------------------------------------------
Household tasks (pour, stir, wipe, cut, open_bottle, hand_over) by two subjects.  A
task is a smooth curve in a 3-D latent space, parametrised by the phase
:math:`\phi \in [0, 1]`; every task starts and ends in one shared rest posture
:math:`z_0`::

    z(phi) = z0 + s * sum_{h=1..3} c_{task,h} sin(pi h phi)
                + sin(pi phi) * rho_task * (cos(2 pi n_task phi) e1 + sin(2 pi n_task phi) e2)

``c_{task,h}`` (3-vectors) are drawn per task, ``s`` (3 scales ~ 1 +- 0.12) per
repetition; the second line is a cyclic component (stirring circles, wiping strokes,
cutting strokes: ``n_task`` cycles of radius ``rho_task`` in the latent plane spanned
by the orthonormal ``e1, e2``; zero for the other tasks).  A fixed, seeded
decoder (one tanh hidden layer of 8 units) maps the latent to joint angles inside
``MMM_ARM_LIMITS``::

    q = lo + (hi - lo) * sigmoid(g_subj * (A tanh(B z + b) + c) + d_subj)

``A`` and ``c`` are normalised so that the six task curves span about 10 % .. 90 % of
every joint's range; ``g_subj ~ U(0.9, 1.1)`` and ``d_subj ~ N(0, 0.15)`` per joint
are the subject's small scales and offsets.  Time: a recording of duration ``T``
(full: U(4, 10) s, small: U(2, 3.5) s) is sampled at 100 Hz, normalised time
``tau = t / T`` goes through a random smooth monotone warp
``phi = tau + sum_{k=1..3} w_k sin(pi k tau) / (pi k)`` with ``sum |w_k| <= 0.6``.
Then Gaussian sensor noise (sigma 0.003 rad) is added, angles are clipped to the
limits, and 0..3 interior frames are dropped (gaps in the time stamps).

Right-hand grasps (synpipe glove CSV, 22 CyberGlove sensors, 100 Hz, 8-bit counts)
-------------------------------------------------------------------------------------
Grasp types of the GRASP taxonomy on objects of known size.  The final posture is
decoded from a 3-D latent ``w = (closure, precision, lateral)``::

    w = mu_type + (-0.8 * log(size / size_ref_type), 0, 0) + w_subj + eps,
    p = lo' + (hi' - lo') * sigmoid(L w + A2 tanh(B2 w + b2) + c2)

``mu_type`` is a hand-set centroid per grasp type, ``size_ref_type`` the geometric
mean of that type's object sizes, ``w_subj ~ N(0, 0.1)``, ``eps ~ N(0, 0.08)``;
``L`` is a hand-written loading (closure flexes all fingers, precision opposes the
thumb and flexes index/middle at the base, lateral rotates the thumb to the side of
the index) and ``A2 tanh(B2 w + b2) + c2`` a seeded nonlinear part, normalised like
the bimanual decoder; ``[lo', hi']`` is ``CYBERGLOVE_LIMITS`` shrunk by 5 % at each end.
Each recording starts from the subject's flat open hand ``q_open`` (hand flat on the
table) and closes onto the object, sensor by sensor::

    q_j(tau) = q_open,j + S(kappa (tau - m - lag_j)) (p_j - q_open,j)

where ``S`` is the logistic rescaled to 0 at ``tau = 0`` and 1 at ``tau = 1``,
``kappa ~ U(9, 16)`` the closing speed, ``m ~ U(0.40, 0.50)`` the closing time and
``lag_j`` = thumb lag ``~ U(-0.08, 0.08)`` for thumb sensors, +0.03 for PIJ and
+0.06 for DIJ (proximal joints close first).  Durations U(1.5, 3.0) s (small:
U(1.5, 2.2) s); noise sigma 0.004 rad; 1..3 interior frames dropped.  Angles become
counts through each subject's linear calibration (gain -0.005 .. -0.02 rad/count,
offsets so that every angle within the limits maps into 0..255), written as a
two-point ``.cal`` file with the reference angles 0 and about 70 % of the upper limit.

Sensor views (:mod:`synpipe.demo.sensors`)
-------------------------------------------
The same ground truth as other sensors record it:

- Kinect fingertips + back-of-hand panel (``kinect/*.hand.csv``, 30 Hz): the grasp's glove
  angles, resampled, go through the hand model of :mod:`synpipe.core.hand_model` (fingertips
  in the palm frame, scaled by the subject's hand length); the palm follows a minimum-jerk
  reach of about 0.28 m in the camera frame while turning slowly; the five panel markers are
  the panel layout carried by the palm pose; every coordinate gets 1.5 mm Gaussian noise.
- Xsens MVNX upper body (``mvnx/*.mvnx``, 60 Hz): the 14 MMM arm angles, resampled, become
  the ZXY joint angles of jLeft/jRight Shoulder, Elbow and Wrist and, by forward kinematics
  of a fixed trunk and upper arm / forearm / hand of fixed lengths, the segment orientations
  and positions (so the elbow angle from the segment origins is the MMM elbow flexion).
- Glove ROS bags: subject g01's grasps as ROS 1 bags of raw counts
  (``glove_bag/*.bag`` + ``glove_bag/g01_right.cal``), subject g02's as ROS 2 MCAP bags of
  calibrated angles (``glove_ros2/<id>/``).

Sizes: ``small`` (3 tasks x 2 subjects x 3 reps = 18 bimanual, 4 grasp types x 2
objects x 2 subjects x 2 reps = 32 grasps; 32 Kinect, 18 MVNX, 16 + 16 bags) and
``full`` (6 x 2 x 49 = 588 bimanual; 15 subjects x 8 types x 2 objects x 4 reps = 960
grasps of which 49 seeded "failed takes" are left out: 911; 911 Kinect, the first 5
repetitions as MVNX: 60, and g01's and g02's grasps as bags).
"""

from __future__ import annotations

import enum
import json
import math
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.errors import SynpipeError
from synpipe.fsutil import atomic_write_text
from synpipe.io.glove import write_glove_csv, write_two_point_cal
from synpipe.io.mmm import MMM_ARM_JOINTS, MMM_ARM_LIMITS, write_mmm
from synpipe.joints import CYBERGLOVE_LIMITS, CYBERGLOVE_SENSORS
from synpipe.recording import Recording, Units

RATE_HZ = 100.0
LATENT_DIM = 3
_HIDDEN = 8
_BIMANUAL_NOISE_RAD = 0.003
_GRASP_NOISE_RAD = 0.004
_SPAN = 2.2  # normalised pre-activations: sigmoid(+-2.2) = 10 % .. 90 % of the range

# RNG streams: np.random.default_rng([seed, stream, ...]) keeps parts independent.
_S_BI_MODEL, _S_BI_REC, _S_GR_MODEL, _S_GR_REC, _S_GR_DROP = 1, 2, 3, 4, 5


class DemoSize(enum.StrEnum):
    """How big a demo corpus to write."""

    SMALL = "small"
    FULL = "full"


# ------------------------------------------------------------------------- tables

BIMANUAL_TASKS: dict[str, str] = {  # task -> object
    "pour": "jug",
    "stir": "bowl",
    "wipe": "sponge",
    "cut": "cucumber",
    "open_bottle": "bottle",
    "hand_over": "cup",
}
# cycles and latent radius of the cyclic component
_CYCLIC: dict[str, tuple[int, float]] = {"stir": (4, 0.6), "wipe": (3, 0.7), "cut": (5, 0.35)}

GRASP_TYPES: dict[str, tuple[float, float, float]] = {  # (closure, precision, lateral)
    "large_diameter": (0.2, -1.0, -0.4),
    "small_diameter": (1.4, -1.0, -0.4),
    "power_sphere": (0.4, -0.5, 0.3),
    "precision_sphere": (-0.2, 1.0, 0.3),
    "tripod": (0.4, 1.2, 0.0),
    "lateral_pinch": (1.2, 0.0, 1.5),
    "prismatic_2_finger": (0.2, 1.4, -0.8),
    "writing_tripod": (0.9, 1.0, 0.8),
}
GRASP_OBJECTS: dict[str, tuple[tuple[str, float], ...]] = {  # type -> (object, size in m)
    "large_diameter": (("can", 0.066), ("jar", 0.085)),
    "small_diameter": (("rod", 0.022), ("marker", 0.016)),
    "power_sphere": (("apple", 0.075), ("ball", 0.065)),
    "precision_sphere": (("lime", 0.05), ("egg", 0.043)),
    "tripod": (("cap", 0.03), ("dice", 0.02)),
    "lateral_pinch": (("key", 0.003), ("card", 0.001)),
    "prismatic_2_finger": (("screw", 0.006), ("pen", 0.01)),
    "writing_tripod": (("pencil", 0.007), ("brush", 0.012)),
}

#: The demo objects' shapes for the grasp simulation (``objects.yaml``; issue 16): dimensions in m
#: that agree with ``GRASP_OBJECTS``' sizes (a cylinder's or sphere's diameter, a die's edge, the
#: thickness of the key and the card), everyday masses in kg, and Coulomb friction coefficients
#: against the skin in the 0.4-1.0 range measured for finger pads on plastics, metal, glass and
#: paper (Seo & Armstrong 2009, "Friction coefficients in a longitudinal direction between the
#: finger pad and selected materials", Ergonomics 52(5)).  The key is a thin disc: the lateral
#: pinch's object held by its faces.
GRASP_OBJECT_SHAPES: dict[str, dict[str, Any]] = {
    "can": {"shape": "cylinder", "radius_m": 0.033, "height_m": 0.12, "mass_kg": 0.35, "friction": 0.6},
    "jar": {"shape": "cylinder", "radius_m": 0.0425, "height_m": 0.11, "mass_kg": 0.40, "friction": 0.6},
    "rod": {"shape": "cylinder", "radius_m": 0.011, "height_m": 0.25, "mass_kg": 0.10, "friction": 0.5},
    "marker": {"shape": "cylinder", "radius_m": 0.008, "height_m": 0.13, "mass_kg": 0.015, "friction": 0.6},
    "apple": {"shape": "sphere", "radius_m": 0.0375, "mass_kg": 0.20, "friction": 0.7},
    "ball": {"shape": "sphere", "radius_m": 0.0325, "mass_kg": 0.06, "friction": 0.8},
    "lime": {"shape": "sphere", "radius_m": 0.025, "mass_kg": 0.065, "friction": 0.7},
    "egg": {"shape": "sphere", "radius_m": 0.0215, "mass_kg": 0.06, "friction": 0.5},
    "cap": {"shape": "cylinder", "radius_m": 0.015, "height_m": 0.012, "mass_kg": 0.005, "friction": 0.6},
    "dice": {"shape": "box", "size_m": [0.02, 0.02, 0.02], "mass_kg": 0.008, "friction": 0.6},
    "key": {"shape": "disc", "radius_m": 0.012, "height_m": 0.003, "mass_kg": 0.006, "friction": 0.4},
    "card": {"shape": "box", "size_m": [0.085, 0.054, 0.001], "mass_kg": 0.005, "friction": 0.5},
    "screw": {"shape": "cylinder", "radius_m": 0.003, "height_m": 0.05, "mass_kg": 0.01, "friction": 0.4},
    "pen": {"shape": "cylinder", "radius_m": 0.005, "height_m": 0.14, "mass_kg": 0.012, "friction": 0.5},
    "pencil": {"shape": "cylinder", "radius_m": 0.0035, "height_m": 0.175, "mass_kg": 0.006, "friction": 0.5},
    "brush": {"shape": "cylinder", "radius_m": 0.006, "height_m": 0.2, "mass_kg": 0.02, "friction": 0.5},
}


def objects_yaml() -> str:
    """``objects.yaml`` of the demo corpus: the catalogue :mod:`synpipe.grasp.objects` reads."""
    lines = ["# The demo objects for the grasp simulation: shape, dimensions (m), mass (kg), friction.",
             "# Written by `synpipe demo` (synpipe.demo.corpus.GRASP_OBJECT_SHAPES has the sources)."]
    for name, spec in GRASP_OBJECT_SHAPES.items():
        fields = ", ".join(f"{k}: {v}" for k, v in spec.items())
        lines.append(f"{name}: {{{fields}}}")
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class _Layout:
    tasks: tuple[str, ...]
    bi_subjects: tuple[str, ...]
    bi_reps: int
    bi_duration: tuple[float, float]
    grasp_types: tuple[str, ...]
    objects_per_type: int
    gr_subjects: tuple[str, ...]
    gr_reps: int
    gr_duration: tuple[float, float]
    n_grasps: int


def _layout(size: DemoSize) -> _Layout:
    size = DemoSize(size)
    if size is DemoSize.SMALL:
        return _Layout(tasks=("pour", "stir", "wipe"), bi_subjects=("b01", "b02"), bi_reps=3,
                       bi_duration=(2.0, 3.5),
                       grasp_types=("large_diameter", "power_sphere", "tripod", "lateral_pinch"),
                       objects_per_type=2, gr_subjects=("g01", "g02"), gr_reps=2,
                       gr_duration=(1.5, 2.2), n_grasps=32)
    return _Layout(tasks=tuple(BIMANUAL_TASKS), bi_subjects=("b01", "b02"), bi_reps=49,
                   bi_duration=(4.0, 10.0), grasp_types=tuple(GRASP_TYPES), objects_per_type=2,
                   gr_subjects=tuple(f"g{i:02d}" for i in range(1, 16)), gr_reps=4,
                   gr_duration=(1.5, 3.0), n_grasps=911)


# ---------------------------------------------------------------------- helpers


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def _normalise(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-column (scale, shift) mapping the 2nd..98th percentile of u onto -+_SPAN."""
    lo, hi = np.percentile(u, [2.0, 98.0], axis=0)
    scale = 2.0 * _SPAN / np.maximum(hi - lo, 1e-9)
    return scale, -0.5 * (hi + lo) * scale


def _time_warp(rng: np.random.Generator, tau: np.ndarray) -> tuple[np.ndarray, list[float]]:
    w = rng.uniform(-1.0, 1.0, 3)
    w *= rng.uniform(0.0, 0.6) / np.abs(w).sum()
    k = np.arange(1, 4)
    phi = tau + (np.sin(np.pi * np.outer(tau, k)) / (np.pi * k)) @ w
    return phi, w.tolist()


def _drop(rng: np.random.Generator, n: int, lo: int, hi: int) -> np.ndarray:
    k = int(rng.integers(lo, hi + 1))
    return np.sort(rng.choice(np.arange(1, n - 1), size=k, replace=False))


def _jsonable(attrs: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in attrs.items() if not isinstance(v, np.ndarray)}


def _limits(names: Sequence[str], table: dict[str, tuple[float, float]]) -> tuple[np.ndarray,
                                                                                  np.ndarray]:
    lo = np.array([table[n][0] for n in names], dtype=np.float64)
    hi = np.array([table[n][1] for n in names], dtype=np.float64)
    return lo, hi


# ---------------------------------------------------------------- bimanual model


@dataclass(frozen=True)
class _BimanualModel:
    z0: np.ndarray  # (3,)
    harmonics: dict[str, np.ndarray]  # task -> (3 harmonics, 3 latent dims)
    plane: np.ndarray  # (2, 3) orthonormal e1, e2 of the cyclic component
    B: np.ndarray  # (8, 3)
    b: np.ndarray  # (8,)
    A: np.ndarray  # (14, 8)
    c: np.ndarray  # (14,)
    subjects: dict[str, tuple[np.ndarray, np.ndarray]]  # subject -> (gain, offset), (14,)
    lo: np.ndarray
    hi: np.ndarray

    def latent(self, task: str, phi: np.ndarray, scale: np.ndarray) -> np.ndarray:
        h = np.arange(1, 4)
        z = self.z0 + (np.sin(np.pi * np.outer(phi, h)) @ self.harmonics[task]) * scale
        if task in _CYCLIC:
            n, rho = _CYCLIC[task]
            env = rho * np.sin(np.pi * phi)
            z = z + np.outer(env * np.cos(2 * np.pi * n * phi), self.plane[0]) \
                + np.outer(env * np.sin(2 * np.pi * n * phi), self.plane[1])
        return z

    def decode(self, z: np.ndarray, subject: str | None = None) -> np.ndarray:
        u = np.tanh(z @ self.B.T + self.b) @ self.A.T + self.c
        if subject is not None:
            g, d = self.subjects[subject]
            u = g * u + d
        return self.lo + (self.hi - self.lo) * _sigmoid(u)


@lru_cache(maxsize=8)
def _bimanual_model(seed: int) -> _BimanualModel:
    rng = np.random.default_rng([seed, _S_BI_MODEL])
    z0 = rng.normal(0.0, 0.3, LATENT_DIM)
    harmonics = {t: rng.normal(0.0, 1.0, (3, LATENT_DIM)) / np.arange(1, 4)[:, None] * 0.9
                 for t in BIMANUAL_TASKS}
    q, _ = np.linalg.qr(rng.normal(size=(LATENT_DIM, 2)))
    plane = q.T
    B = rng.normal(0.0, 1.2, (_HIDDEN, LATENT_DIM))
    b = rng.normal(0.0, 0.3, _HIDDEN)
    A = rng.normal(0.0, 1.0, (len(MMM_ARM_JOINTS), _HIDDEN))
    subjects = {s: (rng.uniform(0.9, 1.1, len(MMM_ARM_JOINTS)),
                    rng.normal(0.0, 0.15, len(MMM_ARM_JOINTS))) for s in ("b01", "b02")}
    lo, hi = _limits(MMM_ARM_JOINTS, MMM_ARM_LIMITS)
    model = _BimanualModel(z0=z0, harmonics=harmonics, plane=plane, B=B, b=b, A=A,
                           c=np.zeros(len(MMM_ARM_JOINTS)), subjects=subjects, lo=lo, hi=hi)
    phi = np.linspace(0.0, 1.0, 201)
    z = np.vstack([model.latent(t, phi, np.ones(LATENT_DIM)) for t in BIMANUAL_TASKS])
    scale, shift = _normalise(np.tanh(z @ B.T + b) @ A.T)
    return _BimanualModel(z0=z0, harmonics=harmonics, plane=plane, B=B, b=b,
                          A=A * scale[:, None], c=shift, subjects=subjects, lo=lo, hi=hi)


def _bimanual_specs(size: DemoSize) -> list[tuple[str, str, int]]:
    lay = _layout(size)
    return [(s, t, r) for s in lay.bi_subjects for t in lay.tasks
            for r in range(1, lay.bi_reps + 1)]


def _bimanual_one(seed: int, size: DemoSize, index: int,
                  spec: tuple[str, str, int]) -> tuple[Recording, dict[str, Any]]:
    subject, task, rep = spec
    model = _bimanual_model(seed)
    lay = _layout(size)
    rng = np.random.default_rng([seed, _S_BI_REC, index])
    duration = float(rng.uniform(*lay.bi_duration))
    n = int(round(duration * RATE_HZ)) + 1
    tau = np.linspace(0.0, 1.0, n)
    phi, warp = _time_warp(rng, tau)
    scale = 1.0 + rng.normal(0.0, 0.12, LATENT_DIM)
    z = model.latent(task, phi, scale)
    clean = model.decode(z, subject)
    q = clean + rng.normal(0.0, _BIMANUAL_NOISE_RAD, (n, model.lo.size))
    q = np.clip(q, model.lo, model.hi)
    dropped = _drop(rng, n, 0, 3)
    keep = np.setdiff1d(np.arange(n), dropped)
    rid = f"{subject}_{task}_{rep:02d}"
    obj = BIMANUAL_TASKS[task]
    rec = Recording(id=rid, joint_names=tuple(MMM_ARM_JOINTS), time=keep / RATE_HZ,
                    values=q[keep], units=Units.RAD,
                    meta={"subject": subject, "task": task, "object": obj, "repetition": rep,
                          "rate_hz": RATE_HZ})
    attrs = {"id": rid, "file": f"bimanual/{rid}.xml", "annotation_file": f"bimanual/{rid}_annot.txt",
             "subject": subject, "task": task,
             "object": obj, "repetition": rep, "duration_s": (n - 1) / RATE_HZ,
             "n_frames": int(keep.size), "dropped_frames": dropped.tolist(),
             "latent_scale": scale.tolist(), "time_warp": warp,
             "phase": phi[keep], "latent": z[keep],
             "annotation": segment_annotation(keep / RATE_HZ, np.clip(clean, model.lo, model.hi)[keep])}
    return rec, attrs


def generate_bimanual(size: DemoSize, seed: int = 0) -> list[tuple[Recording, dict[str, Any]]]:
    """Ground-truth bimanual arm recordings of the demo corpus.

    Parameters
    ----------
    size : DemoSize
    seed : int

    Returns
    -------
    list of (Recording, dict)
        Recordings in rad with ``joint_names == MMM_ARM_JOINTS``, and their attributes:
        ``id``, ``file``, ``subject``, ``task``, ``object``, ``repetition``,
        ``duration_s``, ``n_frames``, ``dropped_frames`` (indices of the uniform
        100 Hz grid left out), ``latent_scale``, ``time_warp`` (``w_1..3``), and the
        arrays ``phase`` (n_frames,) and ``latent`` (n_frames, 3) of the kept frames.
    """
    return [_bimanual_one(seed, size, i, spec) for i, spec in enumerate(_bimanual_specs(size))]


# ------------------------------------------------------------------- grasp model

_THUMB = np.array([n.startswith("Thumb") for n in CYBERGLOVE_SENSORS])
_PIJ = np.array([n.endswith("PIJ") for n in CYBERGLOVE_SENSORS])
_DIJ = np.array([n.endswith("DIJ") or n == "ThumbIJ" for n in CYBERGLOVE_SENSORS])

# Flat open hand on the table, in DEGREES (edge; converted below).
_OPEN_DEG = {
    "ThumbRotate": 5.0, "ThumbMPJ": 5.0, "ThumbIJ": 5.0, "ThumbAb": 20.0,
    "IndexMPJ": 0.0, "IndexPIJ": 5.0, "IndexDIJ": 3.0,
    "MiddleMPJ": 0.0, "MiddlePIJ": 5.0, "MiddleDIJ": 3.0, "MiddleIndexAb": 8.0,
    "RingMPJ": 0.0, "RingPIJ": 5.0, "RingDIJ": 3.0, "RingMiddleAb": 8.0,
    "PinkieMPJ": 0.0, "PinkiePIJ": 5.0, "PinkieDIJ": 3.0, "PinkieRingAb": 10.0,
    "PalmArch": 5.0, "WristPitch": -10.0, "WristYaw": 0.0,
}  # fmt: skip


def _structural_loading() -> np.ndarray:
    """L, shape (22, 3): how closure, precision and lateral move each sensor."""
    L = np.zeros((len(CYBERGLOVE_SENSORS), LATENT_DIM))
    for j, name in enumerate(CYBERGLOVE_SENSORS):
        finger = next((f for f in ("Index", "Middle", "Ring", "Pinkie") if name.startswith(f)),
                      None)
        if name.endswith("Ab"):
            # fingers close together when closing or pinching laterally
            L[j] = (-0.8, 0.3, -0.6)
            continue
        if name.endswith(("MPJ", "PIJ", "DIJ", "IJ")):
            L[j, 0] = 1.5  # closure flexes every joint
        if finger in ("Index", "Middle"):
            # precision: index/middle flex at the base, stay extended distally (fingertips)
            L[j, 1] = 0.8 if name.endswith("MPJ") else -0.7
        if finger in ("Ring", "Pinkie"):
            L[j, 1] = -0.5  # precision: ring and pinkie take less part
        if finger == "Index":
            L[j, 2] = 1.0  # lateral: the index curls as the thumb's counterpart
    L[CYBERGLOVE_SENSORS.index("ThumbRotate")] = (0.5, 1.2, -1.2)
    L[CYBERGLOVE_SENSORS.index("ThumbAb")] = (0.3, 1.0, -1.0)
    L[CYBERGLOVE_SENSORS.index("PalmArch")] = (1.0, 0.6, -0.3)
    L[CYBERGLOVE_SENSORS.index("WristPitch")] = (0.3, -0.3, 0.3)
    L[CYBERGLOVE_SENSORS.index("WristYaw")] = (0.0, 0.2, 0.4)
    return L


@dataclass(frozen=True)
class _GraspModel:
    L: np.ndarray  # (22, 3)
    B: np.ndarray  # (8, 3)
    b: np.ndarray  # (8,)
    A: np.ndarray  # (22, 8)
    c: np.ndarray  # (22,)
    lo: np.ndarray  # shrunk limits lo', hi' (22,)
    hi: np.ndarray
    subjects: dict[str, dict[str, np.ndarray]]  # latent offset, open hand, calibration points

    def decode(self, w: np.ndarray) -> np.ndarray:
        u = w @ self.L.T + np.tanh(w @ self.B.T + self.b) @ self.A.T + self.c
        return self.lo + (self.hi - self.lo) * _sigmoid(u)


def _size_ref(gtype: str) -> float:
    return float(np.exp(np.mean([np.log(s) for _, s in GRASP_OBJECTS[gtype]])))


def _grasp_latent_mean(gtype: str, size_m: float) -> np.ndarray:
    w = np.array(GRASP_TYPES[gtype], dtype=np.float64)
    w[0] += -0.8 * math.log(size_m / _size_ref(gtype))
    return w


def _subject_calibration(rng: np.random.Generator) -> np.ndarray:
    """Two-point calibration (22, 4) with integer counts, consistent with a linear map."""
    lo_lim, hi_lim = _limits(CYBERGLOVE_SENSORS, CYBERGLOVE_LIMITS)
    rows = []
    for lo, hi in zip(lo_lim, hi_lim, strict=True):
        span = hi - lo
        a2 = round(0.7 * hi, 2)
        # counts between the two points: |gain| = a2 / |dr| in 0.005..0.02 rad/count, and
        # the whole range (span / |gain| counts) fits in 245 of the 256 counts
        dr_min = math.ceil(a2 / 0.02)
        dr_max = math.floor(min(a2 / 0.005, 245.0 * a2 / span))
        dr = -int(rng.integers(dr_min, dr_max + 1))
        g = a2 / dr
        r_min, r_max = 3.0 - hi / g, 252.0 - lo / g
        r1 = int(rng.integers(math.ceil(r_min), math.floor(r_max) + 1))
        rows.append((0.0, float(r1), a2, float(r1 + dr)))
    return np.array(rows)


@lru_cache(maxsize=8)
def _grasp_model(seed: int) -> _GraspModel:
    rng = np.random.default_rng([seed, _S_GR_MODEL])
    n = len(CYBERGLOVE_SENSORS)
    L = _structural_loading()
    B = rng.normal(0.0, 1.0, (_HIDDEN, LATENT_DIM))
    b = rng.normal(0.0, 0.3, _HIDDEN)
    A = rng.normal(0.0, 0.5, (n, _HIDDEN))
    lo_lim, hi_lim = _limits(CYBERGLOVE_SENSORS, CYBERGLOVE_LIMITS)
    margin = 0.05 * (hi_lim - lo_lim)
    open_deg = np.array([_OPEN_DEG[s] for s in CYBERGLOVE_SENSORS])
    subjects = {}
    for s in (f"g{i:02d}" for i in range(1, 16)):
        subjects[s] = {
            "latent_offset": rng.normal(0.0, 0.1, LATENT_DIM),
            "open_hand": np.deg2rad(open_deg + rng.uniform(-3.0, 3.0, n)),
            "calibration": _subject_calibration(rng),
        }
    # normalise the pre-activations over the grasp types and objects of the full corpus
    w = np.array([_grasp_latent_mean(t, sz) + d for t in GRASP_TYPES
                  for _, sz in GRASP_OBJECTS[t] for d in rng.normal(0.0, 0.15, (20, 3))])
    scale, shift = _normalise(w @ L.T + np.tanh(w @ B.T + b) @ A.T)
    return _GraspModel(L=L * scale[:, None], B=B, b=b, A=A * scale[:, None], c=shift,
                       lo=lo_lim + margin, hi=hi_lim - margin, subjects=subjects)


def counts_from_angles(angles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Raw 8-bit counts a glove with two-point calibration ``points`` reads at ``angles``.

    Parameters
    ----------
    angles : ndarray, shape (n_frames, n_sensors)
        Joint angles in rad.
    points : ndarray, shape (n_sensors, 4)
        ``(angle1, raw1, angle2, raw2)`` rows, ``angle1 != angle2``.

    Returns
    -------
    counts : ndarray, shape (n_frames, n_sensors)
        Rounded to integers and clipped to 0..255 (float64).
    """
    a1, r1, a2, r2 = np.asarray(points, dtype=np.float64).T
    raw = r1 + (angles - a1) * (r2 - r1) / (a2 - a1)
    return np.clip(np.rint(raw), 0.0, 255.0)


def _grasp_specs(size: DemoSize, seed: int) -> list[tuple[str, str, str, float, int]]:
    lay = _layout(size)
    specs = [(s, t, obj, sz, r) for s in lay.gr_subjects for t in lay.grasp_types
             for obj, sz in GRASP_OBJECTS[t][: lay.objects_per_type]
             for r in range(1, lay.gr_reps + 1)]
    if len(specs) > lay.n_grasps:  # seeded "failed takes"
        rng = np.random.default_rng([seed, _S_GR_DROP])
        keep = np.sort(rng.choice(len(specs), size=lay.n_grasps, replace=False))
        specs = [specs[i] for i in keep]
    return specs


def _closing_profile(tau: np.ndarray, kappa: float, mid: np.ndarray) -> np.ndarray:
    """Logistic closing profile per sensor, rescaled to 0 at tau=0 and 1 at tau=1."""
    s = _sigmoid(kappa * (tau[:, None] - mid))
    s0 = _sigmoid(kappa * (0.0 - mid))
    s1 = _sigmoid(kappa * (1.0 - mid))
    return (s - s0) / (s1 - s0)


def _grasp_one(seed: int, size: DemoSize, index: int,
               spec: tuple[str, str, str, float, int]) -> tuple[Recording, dict[str, Any]]:
    subject, gtype, obj, size_m, rep = spec
    model = _grasp_model(seed)
    lay = _layout(size)
    subj = model.subjects[subject]
    rng = np.random.default_rng([seed, _S_GR_REC, index])
    w = _grasp_latent_mean(gtype, size_m) + subj["latent_offset"] \
        + rng.normal(0.0, 0.08, LATENT_DIM)
    final = model.decode(w)
    duration = float(rng.uniform(*lay.gr_duration))
    n = int(round(duration * RATE_HZ)) + 1
    tau = np.linspace(0.0, 1.0, n)
    kappa = float(rng.uniform(9.0, 16.0))
    mid = float(rng.uniform(0.40, 0.50))
    thumb_lag = float(rng.uniform(-0.08, 0.08))
    lag = np.where(_THUMB, thumb_lag, 0.0) + np.where(_PIJ, 0.03, 0.0) \
        + np.where(_DIJ, 0.06, 0.0)
    profile = _closing_profile(tau, kappa, mid + lag)
    q = subj["open_hand"] + profile * (final - subj["open_hand"])
    q = q + rng.normal(0.0, _GRASP_NOISE_RAD, q.shape)
    lo, hi = _limits(CYBERGLOVE_SENSORS, CYBERGLOVE_LIMITS)
    q = np.clip(q, lo, hi)
    dropped = _drop(rng, n, 1, 3)
    keep = np.setdiff1d(np.arange(n), dropped)
    rid = f"{subject}_{gtype}_{obj}_{rep:02d}"
    cal = f"{subject}_right.cal"
    meta = {"subject": subject, "task": gtype, "object": obj, "hand": "right",
            "rate_hz": RATE_HZ, "object_size_m": size_m, "repetition": rep}
    rec = Recording(id=rid, joint_names=CYBERGLOVE_SENSORS, time=keep / RATE_HZ,
                    values=q[keep], units=Units.RAD, meta=meta)
    attrs = {"id": rid, "file": f"grasps/{rid}.glove.csv", "calibration": f"grasps/{cal}",
             "subject": subject, "task": gtype, "object": obj, "object_size_m": size_m,
             "repetition": rep, "duration_s": (n - 1) / RATE_HZ, "n_frames": int(keep.size),
             "dropped_frames": dropped.tolist(), "latent": w.tolist(),
             "closing_speed": kappa, "closing_time": mid, "thumb_lag": thumb_lag,
             "final_posture": final.tolist()}
    return rec, attrs


def generate_grasps(size: DemoSize, seed: int = 0) -> list[tuple[Recording, dict[str, Any]]]:
    """Ground-truth right-hand grasp recordings of the demo corpus.

    Parameters
    ----------
    size : DemoSize
    seed : int

    Returns
    -------
    list of (Recording, dict)
        Recordings in rad (the angles the glove saw, noise included, before
        quantisation) with ``joint_names == CYBERGLOVE_SENSORS``, and attributes
        ``id``, ``file``, ``calibration``, ``subject``, ``task`` (grasp type),
        ``object``, ``object_size_m``, ``repetition``, ``duration_s``, ``n_frames``,
        ``dropped_frames``, ``latent`` (closure, precision, lateral), ``closing_speed``,
        ``closing_time``, ``thumb_lag`` and ``final_posture`` (22 angles in rad).
    """
    specs = _grasp_specs(size, seed)
    return [_grasp_one(seed, size, i, spec) for i, spec in enumerate(specs)]


def subject_calibration(subject: str, seed: int = 0) -> np.ndarray:
    """The two-point calibration, shape (22, 4), of grasp subject ``subject``."""
    return _grasp_model(seed).subjects[subject]["calibration"].copy()


# ---------------------------------------------------------------------- writing


def segment_annotation(time: np.ndarray, posture: np.ndarray) -> str:
    """The interval annotation (ltaquet format, 1-based inclusive frames) of a bimanual motion.

    The known segmentation, like the real glove logs' (``.rest``, ``reach``, ``.grasp``, ...):
    the noise-free joint angles of the ground truth (``posture``, shape (n_frames, n_joints),
    before sensor noise) are cut into ``move`` runs and ``.hold`` runs, a frame holding where
    the joint speed ‖dq/dt‖ is below 15 % of its peak; runs shorter than 5 % of the recording
    join the run before them.  A move is cut again where it reverses (a wiping or stirring
    stroke): at the local minima of the speed whose prominence is at least 20 % of the peak,
    4 % of the recording apart and from the move's ends.  The key configurations of seed 000,
    V-C are the postures at the cuts.
    """
    from scipy.signal import find_peaks

    speed = np.linalg.norm(np.gradient(posture, time, axis=0), axis=1)
    n = speed.size
    holding = speed < 0.15 * speed.max()
    cuts = [0] + [i for i in range(1, n) if holding[i] != holding[i - 1]] + [n]
    runs = [(a, b, bool(holding[a])) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    merged: list[list[Any]] = []
    for a, b, hold in runs:
        if merged and (b - a < 0.05 * n or merged[-1][2] == hold):
            merged[-1][1] = b
        else:
            merged.append([a, b, hold])
    gap = max(1, int(0.04 * n))
    reversals, _ = find_peaks(-speed, prominence=0.2 * speed.max(), distance=gap)
    pieces: list[tuple[int, int, bool]] = []
    for a, b, hold in merged:
        inner = [] if hold else [int(c) for c in reversals if a + gap <= c <= b - gap]
        bounds = [a, *inner, b]
        pieces += [(x, y, hold) for x, y in zip(bounds[:-1], bounds[1:], strict=True)]
    lines = ["# interval   annotation"]
    for a, b, hold in pieces:
        lines.append(f"{a + 1:4d} {b:4d}    {'.hold' if hold else 'move'}")
    return "\n".join(lines) + "\n"


def _write_bimanual_chunk(out_dir: Path, size: DemoSize, seed: int,
                          items: list[tuple[int, tuple[str, str, int]]]) -> list[dict[str, Any]]:
    done = []
    for index, spec in items:
        rec, attrs = _bimanual_one(seed, size, index, spec)
        write_mmm(out_dir / attrs["file"], rec, task=attrs["task"], obj=attrs["object"],
                  repetition=attrs["repetition"])
        atomic_write_text(out_dir / attrs["annotation_file"], attrs["annotation"])
        done.append(_jsonable(attrs))
    return done


def _write_grasp_chunk(out_dir: Path, size: DemoSize, seed: int,
                       items: list[tuple[int, tuple[str, str, str, float, int]]]
                       ) -> list[dict[str, Any]]:
    model = _grasp_model(seed)
    done = []
    for index, spec in items:
        rec, attrs = _grasp_one(seed, size, index, spec)
        points = model.subjects[attrs["subject"]]["calibration"]
        counts = rec.replace(values=counts_from_angles(rec.values, points), units=Units.COUNTS)
        write_glove_csv(out_dir / attrs["file"], counts, Path(attrs["calibration"]).name)
        done.append(_jsonable(attrs))
    return done


def _chunks(items: list[Any], n: int) -> list[list[Any]]:
    size = max(1, math.ceil(len(items) / n))
    return [items[i:i + size] for i in range(0, len(items), size)]


def _run(pool: ProcessPoolExecutor | None, fn: Any, out_dir: Path, size: DemoSize, seed: int,
         items: list[Any], n_chunks: int) -> list[dict[str, Any]]:
    if pool is None:
        return fn(out_dir, size, seed, items)
    futures = [pool.submit(fn, out_dir, size, seed, chunk) for chunk in _chunks(items, n_chunks)]
    return [a for f in futures for a in f.result()]


def _previous_files(out: Path) -> set[str] | None:
    """Files an earlier demo corpus in ``out`` wrote (None: ``out`` holds no demo corpus).

    Raises
    ------
    SynpipeError
        If ``out`` is a non-empty folder that holds no demo corpus: its files are the
        user's.  (Files a user adds to a demo corpus are kept: only files the earlier
        corpus wrote are ever removed.)
    """
    if not out.exists() or not any(out.iterdir()):
        return None
    try:
        truth = json.loads((out / "ground_truth.json").read_text())
        if truth.get("synpipe_demo") != 1:
            files = None
        elif "files" in truth:
            files = set(truth["files"])
        else:  # written before the file list was kept
            files = {a[k] for attrs in truth["recordings"].values() for a in attrs
                     for k in ("file", "calibration") if k in a}
    except (OSError, ValueError, KeyError, TypeError):
        files = None
    if files is None:
        foreign = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
        raise SynpipeError(
            f"{out}: expected an empty folder or an earlier demo corpus, got "
            f"{len(foreign)} other file(s) ({', '.join(foreign[:3])}); choose another --out")
    return files


def _remove_stale(out: Path, previous: set[str] | None, written: set[str]) -> None:
    """Remove files of an earlier demo corpus (other size/seed) that this one lacks.

    Folders inside ``out`` that this leaves empty (a ROS 2 bag folder) are removed too; a
    folder that still holds a file (the user's) is kept.  Listed paths that leave ``out``
    (absolute, ``..``) are ignored.
    """
    folders: set[Path] = set()
    for rel in sorted((previous or set()) - written):
        parts = Path(rel).parts
        if not parts or Path(rel).is_absolute() or ".." in parts:
            continue
        path = out / rel
        if path.is_file() or path.is_symlink():
            path.unlink()
        folders.update(out.joinpath(*parts[:k]) for k in range(1, len(parts)))
    for folder in sorted(folders, key=lambda f: len(f.parts), reverse=True):
        try:
            folder.rmdir()  # only when empty
        except OSError:
            pass


def _model_json(seed: int) -> dict[str, Any]:
    bm, gm = _bimanual_model(seed), _grasp_model(seed)
    return {
        "bimanual": {
            "latent_dim": LATENT_DIM, "joints": list(MMM_ARM_JOINTS),
            "z0": bm.z0.tolist(), "cyclic_plane": bm.plane.tolist(),
            "tasks": {t: {"object": o, "harmonics": bm.harmonics[t].tolist(),
                          "cycles": _CYCLIC.get(t, (0, 0.0))[0],
                          "cycle_radius": _CYCLIC.get(t, (0, 0.0))[1]}
                      for t, o in BIMANUAL_TASKS.items()},
            "decoder": {"B": bm.B.tolist(), "b": bm.b.tolist(), "A": bm.A.tolist(),
                        "c": bm.c.tolist(), "lo": bm.lo.tolist(), "hi": bm.hi.tolist()},
            "subjects": {s: {"gain": g.tolist(), "offset": d.tolist()}
                         for s, (g, d) in bm.subjects.items()},
            "noise_rad": _BIMANUAL_NOISE_RAD,
        },
        "grasps": {
            "latent_dim": LATENT_DIM, "latent_names": ["closure", "precision", "lateral"],
            "sensors": list(CYBERGLOVE_SENSORS),
            "types": {t: {"centroid": list(mu), "size_ref_m": _size_ref(t),
                          "objects": {o: s for o, s in GRASP_OBJECTS[t]}}
                      for t, mu in GRASP_TYPES.items()},
            "object_shapes": GRASP_OBJECT_SHAPES,
            "decoder": {"L": gm.L.tolist(), "B": gm.B.tolist(), "b": gm.b.tolist(),
                        "A": gm.A.tolist(), "c": gm.c.tolist(), "lo": gm.lo.tolist(),
                        "hi": gm.hi.tolist()},
            "subjects": {s: {k: v.tolist() for k, v in d.items()}
                         for s, d in gm.subjects.items()},
            "noise_rad": _GRASP_NOISE_RAD,
        },
    }


def _readme(size: DemoSize, seed: int, n_bi: int, n_gr: int,
            n_views: dict[str, int] | None = None) -> str:
    lay = _layout(size)
    nv = n_views or {}
    return f"""# synpipe demo corpus ({size.value}, seed {seed})

Synthetic recordings written by `synpipe.demo.corpus.write_demo_corpus`; regenerate them
with the same size and seed to get byte-identical files.  They come from a known,
low-dimensional, nonlinear model (below; all parameters in `ground_truth.json`), so
synergy models, DTW alignment and movement primitives have real structure to recover.

## Layout

- `bimanual/<subject>_<task>_<rep>.xml`: {n_bi} bimanual arm motions, legacy MMM XML,
  14 arm joints ({", ".join(MMM_ARM_JOINTS)}), rad, 100 Hz; beside each, its segment
  annotation `<subject>_<task>_<rep>_annot.txt` (`move` and `.hold` runs of the noise-free
  joint angles; the real glove logs' interval format).
  Tasks: {", ".join(f"{t} ({BIMANUAL_TASKS[t]})" for t in lay.tasks)};
  subjects {", ".join(lay.bi_subjects)}; {lay.bi_reps} repetitions each;
  durations {lay.bi_duration[0]:g}..{lay.bi_duration[1]:g} s.
- `grasps/<subject>_<grasp type>_<object>_<rep>.glove.csv`: {n_gr} right-hand grasps,
  synpipe glove CSV, 22 CyberGlove sensors, raw 8-bit counts, 100 Hz; durations
  {lay.gr_duration[0]:g}..{lay.gr_duration[1]:g} s.  Grasp types:
  {", ".join(lay.grasp_types)}; {len(lay.gr_subjects)} subjects.
- `grasps/<subject>_right.cal`: each subject's two-point glove calibration
  (`angle_rad:raw angle_rad:raw` per sensor, asr_cyberglove_lib format).
- `kinect/<grasp id>.hand.csv`: grasps as a Kinect sees them,
  synpipe Kinect hand CSV: the five fingertips and the five markers of the panel on the
  back of the hand in the camera frame, m, 30 Hz; and `kinect/<grasp id>_manip_<dof>.hand.csv`,
  the precision grasps followed by an in-hand manipulation (rotation about the palm normal,
  translation along x, y, z; seed 003), from `manipulation_start_s` on.
  {nv.get("n_kinect", 0)} files in all.
- `mvnx/<bimanual id>.mvnx`: {nv.get("n_mvnx", 0)} bimanual motions as Xsens MVNX 4
  (configuration UpperBody, 15 segments, 14 joints), 60 Hz, with identity and T-pose
  calibration frames.
- `glove_bag/<grasp id>.bag`: {nv.get("n_glove_bag", 0)} grasps of subject g01 as ROS 1 bags,
  `sensor_msgs/JointState` on `/cyberglove/raw/joint_states` (raw counts); the calibration is
  `glove_bag/g01_right.cal` (a bag cannot name it: give it to the pipeline as
  `datasets.<name>.calibration`).
- `glove_ros2/<grasp id>/`: {nv.get("n_glove_ros2", 0)} grasps of subject g02 as ROS 2 bag
  folders (MCAP), `sensor_msgs/JointState` on `/cyberglove/calibrated/joint_states` (rad).
- `subjects.yaml`: the hand length of every grasp subject, m; the `retarget` stage scales
  the robot hands to it (seed 004, 2.1).
- `objects.yaml`: every grasped object's shape, dimensions, mass and friction, for the
  `grasp` stage's simulation (issue 16).
- `ground_truth.json`: the model parameters and every recording's attributes
  (latent values, time warp, speeds, dropped frames).  The pipeline does not read it.

## Generative model

Bimanual: each task is a smooth curve z(phase) in a 3-D latent space (three
half-sine harmonics from a shared rest posture, plus a cyclic component for stir,
wipe and cut), scaled per repetition; a fixed tanh/sigmoid decoder
q = lo + (hi - lo) * sigmoid(g_subj * (A tanh(B z + b) + c) + d_subj) maps it into the
MMM joint limits; each recording has its own duration, a smooth monotone time warp,
Gaussian noise (0.003 rad) and 0..3 dropped frames.

Grasps: a 3-D latent (closure, precision, lateral) set by grasp type and log object
size is decoded nonlinearly into the final hand posture; the hand closes from a flat
open posture with a logistic profile of random speed, with thumb lead/lag and
proximal-to-distal delays, noise 0.004 rad and 1..3 dropped frames; angles become counts
through the subject's linear calibration (gain -0.005..-0.02 rad/count).

Kinect: the grasp's glove angles (resampled to 30 Hz) give the fingertips in the palm frame
by forward kinematics of a simple hand model (`synpipe/core/hand_model.py`: three phalanges
per finger from anthropometric length ratios, flexion towards the palm, spread from the
abduction sensors; a thumb from ThumbRotate/ThumbMPJ/ThumbIJ/ThumbAb), scaled by the
subject's hand length; the palm follows a minimum-jerk reach of about 0.28 m in front of the
camera, turning slowly; fingertips and panel markers get 1.5 mm noise per coordinate.

MVNX: the MMM arm angles (resampled to 60 Hz) are the ZXY joint angles of the Xsens shoulder,
elbow and wrist joints; forward kinematics of a fixed trunk and an upper arm, forearm and
hand of fixed lengths (fractions of the subject's height) give the segment orientations and
positions, so the elbow angle between upper arm and forearm equals the MMM elbow flexion.

Bags: the same glove data, g01 as raw counts (the glove CSV's counts), g02 as the angles a
calibrated driver publishes (counts through the subject's calibration).

The full description is the docstrings of `synpipe/demo/corpus.py` and
`synpipe/demo/sensors.py`.
"""


def write_demo_corpus(out_dir: Path | str, size: DemoSize, seed: int = 0, *,
                      workers: int | None = None) -> dict[str, int]:
    """Write the demo corpus under ``out_dir``.

    Writes ``bimanual/*.xml``, ``grasps/*.glove.csv``, ``grasps/*_right.cal``, the sensor
    views of :mod:`synpipe.demo.sensors` (``kinect/*.hand.csv``, ``mvnx/*.mvnx``,
    ``glove_bag/*.bag`` + ``glove_bag/g01_right.cal``, ``glove_ros2/<id>/``), ``subjects.yaml``
    (hand lengths), ``README.md`` and ``ground_truth.json``.  Demo files of an earlier corpus
    in those folders that this one does not contain are removed (and bag folders left
    empty).  Every file is written atomically.

    Parameters
    ----------
    out_dir : path
        Usually ``data/raw/demo``.
    size : DemoSize
    seed : int
    workers : int, optional
        Processes to write with; default: the CPU count for ``full``, 1 for ``small``.
        The files do not depend on it.

    Returns
    -------
    dict
        ``{"n_bimanual": int, "n_grasps": int, "n_kinect": int, "n_mvnx": int,
        "n_glove_bag": int, "n_glove_ros2": int, "bytes": int}`` (bytes of all files).
    """
    from synpipe.demo import sensors  # builds on this module's generators: import it late

    size = DemoSize(size)
    out = Path(out_dir)
    previous = _previous_files(out)
    (out / "bimanual").mkdir(parents=True, exist_ok=True)
    (out / "grasps").mkdir(parents=True, exist_ok=True)
    for folder in ("kinect", "mvnx", "glove_bag", "glove_ros2"):
        (out / folder).mkdir(parents=True, exist_ok=True)
    bi_items = list(enumerate(_bimanual_specs(size)))
    gr_items = list(enumerate(_grasp_specs(size, seed)))
    model = _grasp_model(seed)
    subjects = sorted({spec[0] for _, spec in gr_items})
    for s in subjects:
        write_two_point_cal(out / "grasps" / f"{s}_right.cal", model.subjects[s]["calibration"])
    if workers is None:
        workers = (os.cpu_count() or 1) if size is DemoSize.FULL else 1
    pool = ProcessPoolExecutor(max_workers=workers) if workers > 1 else None
    try:
        n_chunks = 4 * workers
        bi_attrs = _run(pool, _write_bimanual_chunk, out, size, seed, bi_items, n_chunks)
        gr_attrs = _run(pool, _write_grasp_chunk, out, size, seed, gr_items, n_chunks)
        views = {
            "kinect": _run(pool, sensors.write_kinect_chunk, out, size, seed,
                           sensors.kinect_items(size, seed), n_chunks)
            + _run(pool, sensors.write_kinect_manipulation_chunk, out, size, seed,
                   sensors.manipulation_items(size, seed), n_chunks),
            "mvnx": _run(pool, sensors.write_mvnx_chunk, out, size, seed,
                         sensors.mvnx_items(size), n_chunks),
            "glove_bag": _run(pool, sensors.write_glove_bag_chunk, out, size, seed,
                              sensors.glove_bag_items(size, seed), n_chunks),
            "glove_ros2": _run(pool, sensors.write_glove_ros2_chunk, out, size, seed,
                               sensors.glove_ros2_items(size, seed), n_chunks),
        }
    finally:
        if pool is not None:
            pool.shutdown()
    view_cals = sensors.write_calibrations(out, seed)
    # the subject table the retarget stage scales robot hands with (seed 004, 2.1)
    sizes = "".join(f"{s}: {{hand_length_m: {v:.4f}}}\n"
                    for s, v in sorted(sensors.hand_lengths(seed).items()))
    atomic_write_text(out / "subjects.yaml", "# Hand length (wrist crease to middle fingertip) of every "
                      "grasp subject, m\n" + sizes)
    atomic_write_text(out / "objects.yaml", objects_yaml())
    written = sorted({a["file"] for a in bi_attrs} | {a["annotation_file"] for a in bi_attrs}
                     | {a["file"] for a in gr_attrs}
                     | {f"grasps/{s}_right.cal" for s in subjects} | {"subjects.yaml", "objects.yaml"}
                     | {f for attrs in views.values() for a in attrs for f in a["files"]}
                     | set(view_cals))
    _remove_stale(out, previous, set(written))
    counts = {f"n_{kind}": len(attrs) for kind, attrs in views.items()}
    truth = {"synpipe_demo": 1, "size": size.value, "seed": seed, "rate_hz": RATE_HZ,
             "files": written,
             "model": {**_model_json(seed), "sensors": sensors.model_json(seed)},
             "recordings": {"bimanual": bi_attrs, "grasps": gr_attrs, **views}}
    atomic_write_text(out / "ground_truth.json", json.dumps(truth, indent=1) + "\n")
    atomic_write_text(out / "README.md",
                      _readme(size, seed, len(bi_attrs), len(gr_attrs), counts))
    files = [out / rel for rel in written] + [out / "ground_truth.json", out / "README.md"]
    return {"n_bimanual": len(bi_attrs), "n_grasps": len(gr_attrs), **counts,
            "bytes": int(sum(p.stat().st_size for p in files))}
