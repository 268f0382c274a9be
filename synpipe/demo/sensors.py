r"""Other sensors' views of the demo corpus's ground truth: Kinect, Xsens MVNX, glove ROS bags.

Every file here is computed from the recordings :func:`~synpipe.demo.corpus.generate_grasps`
and :func:`~synpipe.demo.corpus.generate_bimanual` return (same size, seed and index), so it
shares their latent structure; the same seed gives byte-identical files.  Resampling is linear
interpolation of the ground-truth frames (dropped frames included as gaps) onto a uniform grid
``k / rate`` from 0 to the last ground-truth time.

Kinect fingertips + back-of-hand panel (``kinect/<grasp id>.hand.csv``, 30 Hz)
------------------------------------------------------------------------------
Seed 003 section 2.1 / seed 004 section 2.1: the five fingertips and the five markers of a
rigid panel on the back of the hand, in the camera frame (OpenCV: ``x`` right, ``y`` down,
``z`` away from the camera, hand about 0.5 m away).  For every grasp:

- the glove angles, resampled to 30 Hz, go through the hand model
  :func:`synpipe.core.hand_model.fingertips_from_glove_angles`, scaled by the subject's hand
  length (``U(0.17, 0.205)`` m per subject, drawn once per seed): fingertips in the palm frame;
- the palm moves along a minimum-jerk reach ``p(tau) = p_s + s(tau) (p_e - p_s) + sin(pi tau)
  h``, ``s = 10 tau^3 - 15 tau^4 + 6 tau^5``, from ``p_s ~ (0.15, 0.12, 0.62) + U(-0.04, 0.04)``
  to ``p_e ~ (-0.05, -0.02, 0.48) + U(-0.04, 0.04)`` m (about 0.28 m) with a bow
  ``h ~ U(-0.04, 0.04)`` m, and turns slowly: ``R(tau) = R_0 Rz(r_0 + s(tau) dr) Rx(s(tau)
  t)`` with the back of the hand facing the camera and the fingers pointing up in ``R_0``,
  ``r_0 ~ U(-15, 15) deg``, ``|dr| ~ U(20, 40) deg`` of random sign, ``t ~ U(-15, 15) deg``;
- the panel markers are ``points_from_frame(PANEL_LAYOUT_M, R, p)`` and the fingertips
  ``points_from_frame(tips, R, p)``; every coordinate of every point gets Gaussian noise of
  sigma 1.5 mm (the Kinect precision seed 003 reports).

The header has subject, task (grasp type), object, hand, rate_hz and repetition.

Xsens MVNX upper body (``mvnx/<bimanual id>.mvnx``, 60 Hz)
-----------------------------------------------------------
The 14 MMM arm angles, resampled to 60 Hz, drive a 15-segment upper-body chain
(:data:`UPPER_BODY_SEGMENTS`, configuration ``UpperBody``): Pelvis, L5, L3, T12, T8, Neck and
Head fixed upright (the trunk does not move), and per side Shoulder (fixed) -> UpperArm ->
ForeArm -> Hand.  The MMM frame (``x`` right, ``y`` forward, ``z`` up; as the MMM limits show:
``Sy`` and ``Wy`` mirror between the sides) and the nested MMM joint order ``Sx, Sy, Sz``,
``Ex, Ez``, ``Wx, Wy`` give, in the joint frame ``X`` anterior, ``Y`` superior, ``Z`` right,
exactly the ZXY Euler angles of MVNX::

    jXShoulder (x, y, z) = (Sy, Sz, Sx)
    jXElbow    (x, y, z) = (0,  Ez, Ex)
    jXWrist    (x, y, z) = (Wy, 0,  Wx)

(``z`` flexion, ``x`` abduction, ``y`` rotation).  Segment orientations (unit quaternions
``w x y z`` in the Xsens frame ``x`` forward, ``y`` left, ``z`` up) compose those rotations
down each arm from the fixed shoulder; at zero angles the arms hang with the palms facing the
body, all segments at the identity (the N-pose).  Segment origins sit at their proximal joint;
the forearm starts ``L_upper = 0.186 H`` below the shoulder along the upper arm's ``-z`` and the
hand ``L_fore = 0.146 H`` further along the forearm's ``-z`` (Winter, *Biomechanics and Motor
Control of Human Movement*, segment lengths as fractions of the height ``H``; b01 1.78 m, b02
1.65 m).  The elbow angle of seed 004 eq. 9 from these origins (``read_mvnx(...,
derive_elbow=True)``) is therefore exactly the MMM elbow flexion ``Ex``.  Two calibration frames
come first: ``identity`` (the N-pose) and ``tpose`` (arms horizontal to the sides).

Glove ROS bags
--------------
- ``glove_bag/<grasp id>.bag`` (ROS 1): the grasps of subject g01 as ``sensor_msgs/JointState``
  on ``/cyberglove/raw/joint_states``, raw counts (the counts of the glove CSV), header stamps
  the ground-truth times; ``glove_bag/g01_right.cal`` the subject's two-point calibration.
- ``glove_ros2/<grasp id>/`` (ROS 2, MCAP storage): the grasps of subject g02 on
  ``/cyberglove/calibrated/joint_states`` in rad, as a calibrated driver publishes them: the
  counts through the subject's two-point calibration.

Joint names are :data:`~synpipe.io.glove.CYBERGLOVE_SENSORS`; subject, task, object, hand,
repetition and object size go in the bag's ``/synpipe/meta`` message.

Sizes
-----
``small``: every grasp (32) as a Kinect file, every bimanual motion (18) as MVNX, the 16 grasps
of g01 as ROS 1 bags and the 16 of g02 as ROS 2 bags.  ``full``: every grasp (911) as a Kinect
file, the first :data:`MVNX_FULL_REPS` repetitions of every subject and task as MVNX (60; all
588 would add about 360 MB), and all grasps of g01 and of g02 as bags.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.core.calibration import joint_angles_from_two_point
from synpipe.core.hand_model import HAND_LENGTH_M, fingertips_from_glove_angles
from synpipe.core.kinematics import matrix_from_quaternion, points_from_frame
from synpipe.demo import corpus as _corpus
from synpipe.demo.corpus import DemoSize, counts_from_angles
from synpipe.io.glove import write_two_point_cal
from synpipe.io.kinect import PANEL_LAYOUT_M, write_kinect_hand_csv
from synpipe.io.mmm import MMM_ARM_JOINTS
from synpipe.io.mvnx import XSENS_JOINT_SEGMENTS, write_mvnx
from synpipe.io.rosbag import write_jointstate_bag
from synpipe.joints import CYBERGLOVE_SENSORS
from synpipe.recording import Units

__all__ = [
    "BAG_SUBJECT",
    "BODY_HEIGHT_M",
    "CALIBRATED_TOPIC",
    "KINECT_NOISE_M",
    "KINECT_RATE_HZ",
    "MVNX_FULL_REPS",
    "MVNX_RATE_HZ",
    "RAW_TOPIC",
    "ROS2_SUBJECT",
    "UPPER_BODY_JOINTS",
    "UPPER_BODY_SEGMENTS",
    "glove_bag_items",
    "glove_ros2_items",
    "hand_lengths",
    "MANIPULATIONS",
    "MANIPULATION_GRASPS",
    "kinect_items",
    "kinect_manipulation_one",
    "kinect_one",
    "manipulation_items",
    "model_json",
    "mvnx_items",
    "mvnx_one",
    "resample",
    "write_calibrations",
    "write_glove_bag_chunk",
    "write_glove_ros2_chunk",
    "write_kinect_chunk",
    "write_kinect_manipulation_chunk",
    "write_mvnx_chunk",
    "xsens_pose_from_arm_angles",
]

KINECT_RATE_HZ = 30.0
MVNX_RATE_HZ = 60.0
#: Gaussian noise of every Kinect coordinate, m (seed 003 section 2.1: "precision of about
#: 1.5 mm").
KINECT_NOISE_M = 0.0015
#: Repetitions per subject and task written as MVNX in the full corpus.
MVNX_FULL_REPS = 5
RAW_TOPIC = "/cyberglove/raw/joint_states"
CALIBRATED_TOPIC = "/cyberglove/calibrated/joint_states"
BAG_SUBJECT = "g01"
ROS2_SUBJECT = "g02"
#: Body height of the bimanual subjects, m (sets the segment lengths of the MVNX chain).
BODY_HEIGHT_M: dict[str, float] = {"b01": 1.78, "b02": 1.65}

# RNG streams; corpus.py uses 1..5.
_S_KINECT, _S_HAND, _S_MANIP = 6, 7, 8
_T0_NS = 1_700_000_000 * 10**9  # 14 November 2023, the bags' time origin
_T0_MS = 1_700_000_000 * 10**3
_TAKE_GAP_S = 600  # takes 10 minutes apart

UPPER_BODY_SEGMENTS: tuple[str, ...] = (
    "Pelvis", "L5", "L3", "T12", "T8", "Neck", "Head",
    "RightShoulder", "RightUpperArm", "RightForeArm", "RightHand",
    "LeftShoulder", "LeftUpperArm", "LeftForeArm", "LeftHand",
)  # fmt: skip
UPPER_BODY_JOINTS: tuple[str, ...] = (
    "jL5S1", "jL4L3", "jL1T12", "jT9T8", "jT1C7", "jC1Head",
    "jRightT4Shoulder", "jRightShoulder", "jRightElbow", "jRightWrist",
    "jLeftT4Shoulder", "jLeftShoulder", "jLeftElbow", "jLeftWrist",
)  # fmt: skip
_SEG = {s: k for k, s in enumerate(UPPER_BODY_SEGMENTS)}
_JNT = {j: k for k, j in enumerate(UPPER_BODY_JOINTS)}

# Fixed segment origins as fractions of the height H (x forward, y left, z up; the floor at
# z = 0): hip 0.530 H and shoulder 0.80 H as in Winter's segment-length figure, the spine
# spread evenly between them.
_FIXED_ORIGIN_H: dict[str, tuple[float, float, float]] = {
    "Pelvis": (0.0, 0.0, 0.530), "L5": (0.0, 0.0, 0.560), "L3": (0.0, 0.0, 0.610),
    "T12": (0.0, 0.0, 0.660), "T8": (0.0, 0.0, 0.720), "Neck": (0.0, 0.0, 0.830),
    "Head": (0.0, 0.0, 0.880),
    "RightShoulder": (0.0, -0.020, 0.800), "RightUpperArm": (0.0, -0.100, 0.800),
    "LeftShoulder": (0.0, 0.020, 0.800), "LeftUpperArm": (0.0, 0.100, 0.800),
}  # fmt: skip
_UPPER_ARM_H = 0.186
_FOREARM_H = 0.146

# Kinect scene: palm orientation R_0 (columns: palm x, y, z in the camera frame): fingers up
# (-y), the thumb side to the image left (-x), the back of the hand facing the camera (-z).
_R0 = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]).T
_REACH_START_M = np.array([0.15, 0.12, 0.62])
_REACH_END_M = np.array([-0.05, -0.02, 0.48])


# ---------------------------------------------------------------------------- helpers


def resample(time: np.ndarray, values: np.ndarray, rate_hz: float) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """Values on the uniform grid ``k / rate_hz``, ``0 <= k / rate_hz <= time[-1]``.

    Parameters
    ----------
    time : ndarray, shape (n_frames,)
        Strictly increasing, in s, starting at 0.
    values : ndarray, shape (n_frames, n_channels)
    rate_hz : float

    Returns
    -------
    t : ndarray, shape (n_out,)
    v : ndarray, shape (n_out, n_channels)
        Linear interpolation of every channel.
    """
    t_in = np.asarray(time, dtype=np.float64)
    v_in = np.asarray(values, dtype=np.float64)
    n = int(math.floor(t_in[-1] * rate_hz + 1e-9)) + 1
    t = np.arange(n) / rate_hz
    v = np.column_stack([np.interp(t, t_in, v_in[:, j]) for j in range(v_in.shape[1])])
    return t, v


def _min_jerk(tau: np.ndarray) -> np.ndarray:
    return tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau ** 2)


def _rot(axis: int, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    one, zero = np.ones_like(angle), np.zeros_like(angle)
    rows = ([[one, zero, zero], [zero, c, -s], [zero, s, c]] if axis == 0 else
            [[c, zero, s], [zero, one, zero], [-s, zero, c]] if axis == 1 else
            [[c, -s, zero], [s, c, zero], [zero, zero, one]])
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def _quat_axis(axis: Sequence[float], angle: np.ndarray) -> np.ndarray:
    """Quaternions (w, x, y, z) of rotations by ``angle`` (n,) about the unit ``axis``."""
    half = 0.5 * np.asarray(angle, dtype=np.float64)
    return np.column_stack([np.cos(half), np.outer(np.sin(half), np.asarray(axis, float))])


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products ``a b`` of quaternions (n, 4)."""
    aw, ax, ay, az = a.T
    bw, bx, by, bz = b.T
    return np.column_stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def _subjects_of(items: list[tuple[int, Any]], subject: str) -> list[tuple[int, Any]]:
    return [(i, spec) for i, spec in items if spec[0] == subject]


# ------------------------------------------------------------------------- selection


def kinect_items(size: DemoSize, seed: int) -> list[tuple[int, tuple[str, str, str, float, int]]]:
    """(index, spec) of the grasps written as Kinect files: all of them, in both sizes."""
    return list(enumerate(_corpus._grasp_specs(DemoSize(size), seed)))


def mvnx_items(size: DemoSize) -> list[tuple[int, tuple[str, str, int]]]:
    """(index, spec) of the bimanual motions written as MVNX (full: reps 1..MVNX_FULL_REPS)."""
    items = list(enumerate(_corpus._bimanual_specs(DemoSize(size))))
    if DemoSize(size) is DemoSize.FULL:
        items = [(i, spec) for i, spec in items if spec[2] <= MVNX_FULL_REPS]
    return items


def glove_bag_items(size: DemoSize, seed: int) -> list[tuple[int, tuple[str, str, str, float,
                                                                        int]]]:
    """(index, spec) of the grasps written as ROS 1 bags: every grasp of :data:`BAG_SUBJECT`."""
    return _subjects_of(kinect_items(size, seed), BAG_SUBJECT)


def glove_ros2_items(size: DemoSize, seed: int) -> list[tuple[int, tuple[str, str, str, float,
                                                                         int]]]:
    """(index, spec) of the grasps written as ROS 2 bags: every grasp of :data:`ROS2_SUBJECT`."""
    return _subjects_of(kinect_items(size, seed), ROS2_SUBJECT)


def hand_lengths(seed: int) -> dict[str, float]:
    """Hand length in m of every grasp subject (g01..g15), ``U(0.17, 0.205)``."""
    rng = np.random.default_rng([seed, _S_HAND])
    return {f"g{i:02d}": round(float(rng.uniform(0.17, 0.205)), 4) for i in range(1, 16)}


# ---------------------------------------------------------------------------- Kinect


def kinect_one(seed: int, size: DemoSize, index: int, spec: tuple[str, str, str, float, int]
               ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The Kinect view of grasp ``index``.

    Returns
    -------
    data : dict of ndarray
        ``time`` (n,), ``fingertips`` and ``panel`` (n, 5, 3): what the file holds (camera
        frame, m, noise included).
    attrs : dict
        JSON-able attributes (``id``, ``file``, ``files``, ``source``, ``subject``, ``task``,
        ``object``, ``repetition``, ``rate_hz``, ``n_frames``, ``hand_length_m``,
        ``noise_m``, reach parameters) and the noise-free arrays ``glove_angles`` (n, 22; the
        resampled ground truth), ``fingertips_palm_m`` (n, 5, 3), ``palm_rotation``
        (n, 3, 3; palm -> camera) and ``palm_origin_m`` (n, 3).
    """
    rec, g = _corpus._grasp_one(seed, size, index, spec)
    t, q = resample(rec.time, rec.values, KINECT_RATE_HZ)
    n = t.size
    hand = hand_lengths(seed)[g["subject"]]
    tips_palm = fingertips_from_glove_angles(q, hand_length_m=hand)
    rng = np.random.default_rng([seed, _S_KINECT, index])
    start = _REACH_START_M + rng.uniform(-0.04, 0.04, 3)
    end = _REACH_END_M + rng.uniform(-0.04, 0.04, 3)
    bow = rng.uniform(-0.04, 0.04, 3)
    roll0 = math.radians(rng.uniform(-15.0, 15.0))
    droll = math.radians(rng.uniform(20.0, 40.0)) * (1.0 if rng.random() < 0.5 else -1.0)
    tilt = math.radians(rng.uniform(-15.0, 15.0))
    tau = t / t[-1]
    s = _min_jerk(tau)
    p = start + np.outer(s, end - start) + np.outer(np.sin(np.pi * tau), bow)
    R = _R0 @ _rot(2, roll0 + s * droll) @ _rot(0, s * tilt)
    layout = np.broadcast_to(np.asarray(PANEL_LAYOUT_M), (n, 5, 3))
    tips = points_from_frame(tips_palm, R, p) + rng.normal(0.0, KINECT_NOISE_M, (n, 5, 3))
    panel = points_from_frame(layout, R, p) + rng.normal(0.0, KINECT_NOISE_M, (n, 5, 3))
    rid = g["id"]
    attrs: dict[str, Any] = {
        "id": rid, "file": f"kinect/{rid}.hand.csv", "files": [f"kinect/{rid}.hand.csv"],
        "source": g["file"], "subject": g["subject"], "task": g["task"], "object": g["object"],
        "repetition": g["repetition"], "rate_hz": KINECT_RATE_HZ, "n_frames": n,
        "hand_length_m": hand, "noise_m": KINECT_NOISE_M,
        "reach_start_m": start.tolist(), "reach_end_m": end.tolist(), "reach_bow_m": bow.tolist(),
        "roll_start_deg": math.degrees(roll0), "roll_change_deg": math.degrees(droll),
        "tilt_deg": math.degrees(tilt),
        "glove_angles": q, "fingertips_palm_m": tips_palm, "palm_rotation": R,
        "palm_origin_m": p,
    }
    return {"time": t, "fingertips": tips, "panel": panel}, attrs


def write_kinect_chunk(out_dir: Path, size: DemoSize, seed: int,
                       items: list[tuple[int, tuple[str, str, str, float, int]]]
                       ) -> list[dict[str, Any]]:
    """Write the Kinect files of ``items``; their JSON-able attributes."""
    done = []
    for index, spec in items:
        data, attrs = kinect_one(seed, size, index, spec)
        write_kinect_hand_csv(out_dir / attrs["file"], data["time"], data["fingertips"],
                              data["panel"], subject=attrs["subject"], task=attrs["task"],
                              extra={"object": attrs["object"], "hand": "right",
                                     "rate_hz": int(KINECT_RATE_HZ),
                                     "repetition": attrs["repetition"]})
        done.append(_corpus._jsonable(attrs))
    return done


# ----------------------------------------------------------- in-hand manipulation

#: Precision grasps that admit in-hand manipulation (seed 003, 3.3: "mainly the precision grasps").
MANIPULATION_GRASPS = ("precision_sphere", "tripod", "prismatic_2_finger", "writing_tripod")

#: The four object DoF of seed 003 (rotation about the palm normal, translation along three
#: axes) as directions in the 22 glove angles: the demo's ground truth of the manipulation
#: synergies.  Each is a hand-written pattern (normalised below); the fingertips follow from
#: the hand model, so in fingertip or robot space they are what the kinematics make of them.
MANIPULATIONS: dict[str, dict[str, float]] = {
    "rotate_z": {"ThumbRotate": 0.6, "ThumbAb": -0.3, "IndexMPJ": 0.4, "MiddleMPJ": -0.4,
                 "MiddleIndexAb": 0.5, "RingMiddleAb": -0.3},
    "translate_x": {"IndexMPJ": 0.5, "IndexPIJ": -0.5, "IndexDIJ": -0.3, "MiddleMPJ": 0.5,
                    "MiddlePIJ": -0.5, "MiddleDIJ": -0.3, "ThumbMPJ": -0.4, "ThumbIJ": -0.3},
    "translate_y": {"MiddleIndexAb": -0.6, "RingMiddleAb": -0.4, "ThumbAb": 0.5,
                    "ThumbRotate": -0.3, "PinkieRingAb": -0.3},
    "translate_z": {"IndexMPJ": -0.5, "MiddleMPJ": -0.5, "RingMPJ": -0.3, "ThumbMPJ": 0.5,
                    "IndexDIJ": 0.3, "MiddleDIJ": 0.3, "ThumbIJ": 0.4},
}
#: Amplitude of each manipulation (rad along the unit direction), and its duration, s.
_MANIP_AMPLITUDE = 0.3
_MANIP_DURATION_S = (2.0, 3.0)


def _manipulation_direction(name: str) -> np.ndarray:
    d = np.zeros(len(CYBERGLOVE_SENSORS))
    for sensor, v in MANIPULATIONS[name].items():
        d[CYBERGLOVE_SENSORS.index(sensor)] = v
    return d / np.linalg.norm(d)


def manipulation_items(size: DemoSize, seed: int) -> list[tuple[int, tuple[str, str, str, float, int]]]:
    """(index, spec) of the grasps with manipulation recordings: the first object and repetition
    of every precision grasp type, per subject."""
    first_obj = {t: objs[0][0] for t, objs in _corpus.GRASP_OBJECTS.items()}
    return [(i, spec) for i, spec in kinect_items(size, seed)
            if spec[1] in MANIPULATION_GRASPS and spec[2] == first_obj[spec[1]] and spec[4] == 1]


def kinect_manipulation_one(seed: int, size: DemoSize, index: int, spec: tuple[str, str, str, float, int],
                            manipulation: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Grasp ``index`` as the Kinect sees it, then one in-hand manipulation from its final posture.

    The glove angles move from the grasp's final posture ``c_i0`` along the manipulation's
    direction to ``+A``, back through ``c_i0`` to ``-A`` and back (the boundary configurations
    of seed 003, Fig. 1), ``c(t) = c_i0 + A sin(2 pi t / T) d``, with the palm held where the
    grasp ended.  ``manipulation_start_s`` in the header marks where the manipulation begins.
    """
    data, attrs = kinect_one(seed, size, index, spec)
    rng = np.random.default_rng([seed, _S_MANIP, index, list(MANIPULATIONS).index(manipulation)])
    q, R, p = attrs["glove_angles"], attrs["palm_rotation"], attrs["palm_origin_m"]
    T = float(rng.uniform(*_MANIP_DURATION_S))
    n = int(round(T * KINECT_RATE_HZ))
    tau = np.arange(1, n + 1) / n
    amp = _MANIP_AMPLITUDE * float(rng.uniform(0.8, 1.2))
    lo, hi = _corpus._limits(CYBERGLOVE_SENSORS, _corpus.CYBERGLOVE_LIMITS)
    qm = np.clip(q[-1] + np.outer(amp * np.sin(2 * np.pi * tau), _manipulation_direction(manipulation)),
                 lo, hi)
    hand = attrs["hand_length_m"]
    tips_palm = fingertips_from_glove_angles(qm, hand_length_m=hand)
    Rm = np.broadcast_to(R[-1], (n, 3, 3))
    pm = np.broadcast_to(p[-1], (n, 3))
    layout = np.broadcast_to(np.asarray(PANEL_LAYOUT_M), (n, 5, 3))
    tips = points_from_frame(tips_palm, Rm, pm) + rng.normal(0.0, KINECT_NOISE_M, (n, 5, 3))
    panel = points_from_frame(layout, Rm, pm) + rng.normal(0.0, KINECT_NOISE_M, (n, 5, 3))
    t0 = float(data["time"][-1])
    rid = f"{attrs['id']}_manip_{manipulation}"
    out = {"time": np.concatenate([data["time"], t0 + tau * T]),
           "fingertips": np.concatenate([data["fingertips"], tips]),
           "panel": np.concatenate([data["panel"], panel])}
    new = {**attrs, "id": rid, "file": f"kinect/{rid}.hand.csv", "files": [f"kinect/{rid}.hand.csv"],
           "grasp": attrs["id"], "manipulation": manipulation, "manipulation_start_s": t0,
           "manipulation_amplitude_rad": amp, "manipulation_duration_s": T,
           "n_frames": int(out["time"].size),
           "glove_angles": np.concatenate([q, qm]),
           "fingertips_palm_m": np.concatenate([attrs["fingertips_palm_m"], tips_palm]),
           "palm_rotation": np.concatenate([R, Rm]), "palm_origin_m": np.concatenate([p, pm])}
    return out, new


def write_kinect_manipulation_chunk(out_dir: Path, size: DemoSize, seed: int,
                                    items: list[tuple[int, tuple[str, str, str, float, int]]]
                                    ) -> list[dict[str, Any]]:
    """Write the manipulation Kinect files of ``items`` (every manipulation of each grasp)."""
    done = []
    for index, spec in items:
        for manipulation in MANIPULATIONS:
            data, attrs = kinect_manipulation_one(seed, size, index, spec, manipulation)
            write_kinect_hand_csv(out_dir / attrs["file"], data["time"], data["fingertips"],
                                  data["panel"], subject=attrs["subject"], task=attrs["task"],
                                  extra={"object": attrs["object"], "hand": "right",
                                         "rate_hz": int(KINECT_RATE_HZ),
                                         "repetition": attrs["repetition"],
                                         "manipulation": manipulation,
                                         "manipulation_start_s": f"{attrs['manipulation_start_s']:.6f}",
                                         "grasp": attrs["grasp"]})
            done.append(_corpus._jsonable(attrs))
    return done


# ------------------------------------------------------------------------------ MVNX


def xsens_pose_from_arm_angles(q: np.ndarray, height_m: float
                               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Upper-body segment poses and MVNX joint angles from the 14 MMM arm angles.

    Parameters
    ----------
    q : ndarray, shape (n_frames, 14)
        MMM arm angles in rad, columns :data:`~synpipe.io.mmm.MMM_ARM_JOINTS`.
    height_m : float
        Body height; sets the segment lengths (see the module docstring).

    Returns
    -------
    orientation : ndarray, shape (n_frames, 15, 4)
        Unit quaternions ``w x y z`` of :data:`UPPER_BODY_SEGMENTS` in the Xsens frame.
    position : ndarray, shape (n_frames, 15, 3)
        Segment origins, m.
    joint_angles : ndarray, shape (n_frames, 14, 3)
        ZXY Euler angles ``x, y, z`` in rad of :data:`UPPER_BODY_JOINTS` (0 for the trunk).
    """
    a = np.asarray(q, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != len(MMM_ARM_JOINTS):
        raise ValueError(f"expected MMM arm angles of shape (n_frames, {len(MMM_ARM_JOINTS)}), "
                         f"got {a.shape}")
    n = a.shape[0]
    col = {name: a[:, j] for j, name in enumerate(MMM_ARM_JOINTS)}
    orient = np.zeros((n, len(UPPER_BODY_SEGMENTS), 4))
    orient[..., 0] = 1.0
    pos = np.zeros((n, len(UPPER_BODY_SEGMENTS), 3))
    for seg, xyz in _FIXED_ORIGIN_H.items():
        pos[:, _SEG[seg]] = np.asarray(xyz) * height_m
    angles = np.zeros((n, len(UPPER_BODY_JOINTS), 3))
    # MMM axes in the Xsens frame: x (right) = -y, y (forward) = +x, z (up) = +z
    ax_x, ax_y, ax_z = (0.0, -1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)
    down = np.array([0.0, 0.0, -1.0])
    for side, mmm in (("Right", "R"), ("Left", "L")):
        sx, sy, sz = (col[f"{mmm}S{c}_joint"] for c in "xyz")
        ex, ez = col[f"{mmm}Ex_joint"], col[f"{mmm}Ez_joint"]
        wx, wy = col[f"{mmm}Wx_joint"], col[f"{mmm}Wy_joint"]
        q_ua = _quat_mul(_quat_mul(_quat_axis(ax_x, sx), _quat_axis(ax_y, sy)),
                         _quat_axis(ax_z, sz))
        q_fa = _quat_mul(q_ua, _quat_mul(_quat_axis(ax_x, ex), _quat_axis(ax_z, ez)))
        q_h = _quat_mul(q_fa, _quat_mul(_quat_axis(ax_x, wx), _quat_axis(ax_y, wy)))
        ua, fa, hd = (_SEG[f"{side}{s}"] for s in ("UpperArm", "ForeArm", "Hand"))
        orient[:, ua], orient[:, fa], orient[:, hd] = q_ua, q_fa, q_h
        pos[:, fa] = pos[:, ua] + matrix_from_quaternion(q_ua) @ down * _UPPER_ARM_H * height_m
        pos[:, hd] = pos[:, fa] + matrix_from_quaternion(q_fa) @ down * _FOREARM_H * height_m
        angles[:, _JNT[f"j{side}Shoulder"]] = np.column_stack([sy, sz, sx])
        angles[:, _JNT[f"j{side}Elbow"]] = np.column_stack([np.zeros(n), ez, ex])
        angles[:, _JNT[f"j{side}Wrist"]] = np.column_stack([wy, np.zeros(n), wx])
    return orient, pos, angles


def _calibration_poses(height_m: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The identity (N-pose) and T-pose frames, (orientation (15, 4), position (15, 3))."""
    zero = np.zeros((1, len(MMM_ARM_JOINTS)))
    qi, xi = xsens_pose_from_arm_angles(zero, height_m)[:2]
    t = zero.copy()  # T-pose: both arms abducted 90 deg (MMM Sy mirrors between the sides)
    t[0, MMM_ARM_JOINTS.index("RSy_joint")] = -math.pi / 2
    t[0, MMM_ARM_JOINTS.index("LSy_joint")] = math.pi / 2
    qt, xt = xsens_pose_from_arm_angles(t, height_m)[:2]
    return {"identity": (qi[0], xi[0]), "tpose": (qt[0], xt[0])}


def mvnx_one(seed: int, size: DemoSize, index: int, spec: tuple[str, str, int]
             ) -> tuple[dict[str, Any], dict[str, Any]]:
    """The MVNX view of bimanual motion ``index``.

    Returns
    -------
    data : dict
        Keyword arguments of :func:`~synpipe.io.mvnx.write_mvnx` (but ``path``).
    attrs : dict
        JSON-able attributes (``id``, ``file``, ``files``, ``source``, ``subject``, ``task``,
        ``object``, ``repetition``, ``rate_hz``, ``n_frames``, ``height_m``, segment
        lengths) and the array ``arm_angles`` (n, 14): the resampled MMM angles.
    """
    rec, b = _corpus._bimanual_one(seed, size, index, spec)
    t, q = resample(rec.time, rec.values, MVNX_RATE_HZ)
    height = BODY_HEIGHT_M[b["subject"]]
    orient, pos, angles = xsens_pose_from_arm_angles(q, height)
    rid = b["id"]
    data: dict[str, Any] = {
        "time": t, "joint_angles": angles, "segment_orientation": orient,
        "segment_position": pos, "segment_names": UPPER_BODY_SEGMENTS,
        "joint_labels": UPPER_BODY_JOINTS, "rate_hz": MVNX_RATE_HZ,
        "joint_segments": {j: XSENS_JOINT_SEGMENTS[j] for j in UPPER_BODY_JOINTS},
        "calibration": _calibration_poses(height), "subject": b["subject"],
        "start_ms": _T0_MS + index * _TAKE_GAP_S * 1000,
        "comment": f"synpipe demo: task={b['task']}; object={b['object']}; "
                   f"repetition={b['repetition']}; from {b['file']}",
        "configuration": "UpperBody",
    }
    attrs: dict[str, Any] = {
        "id": rid, "file": f"mvnx/{rid}.mvnx", "files": [f"mvnx/{rid}.mvnx"],
        "source": b["file"], "subject": b["subject"], "task": b["task"], "object": b["object"],
        "repetition": b["repetition"], "rate_hz": MVNX_RATE_HZ, "n_frames": int(t.size),
        "height_m": height, "upper_arm_m": _UPPER_ARM_H * height,
        "forearm_m": _FOREARM_H * height, "arm_angles": q,
    }
    return data, attrs


def write_mvnx_chunk(out_dir: Path, size: DemoSize, seed: int,
                     items: list[tuple[int, tuple[str, str, int]]]) -> list[dict[str, Any]]:
    """Write the MVNX files of ``items``; their JSON-able attributes."""
    done = []
    for index, spec in items:
        data, attrs = mvnx_one(seed, size, index, spec)
        write_mvnx(out_dir / attrs["file"], **data)
        done.append(_corpus._jsonable(attrs))
    return done


# -------------------------------------------------------------------------- ROS bags


def _bag_attrs(g: dict[str, Any], rel: str, files: list[str], topic: str, units: Units,
               calibration: str | None) -> dict[str, Any]:
    attrs = {"id": g["id"], "file": rel, "files": files, "source": g["file"],
             "subject": g["subject"], "task": g["task"], "object": g["object"],
             "repetition": g["repetition"], "topic": topic, "units": units.value,
             "n_frames": g["n_frames"], "rate_hz": _corpus.RATE_HZ}
    if calibration is not None:
        attrs["calibration"] = calibration
    return attrs


def write_glove_bag_chunk(out_dir: Path, size: DemoSize, seed: int,
                          items: list[tuple[int, tuple[str, str, str, float, int]]]
                          ) -> list[dict[str, Any]]:
    """Write ROS 1 bags of raw counts for ``items``; their JSON-able attributes."""
    model = _corpus._grasp_model(seed)
    done = []
    for index, spec in items:
        rec, g = _corpus._grasp_one(seed, size, index, spec)
        points = model.subjects[g["subject"]]["calibration"]
        counts = rec.replace(values=counts_from_angles(rec.values, points), units=Units.COUNTS,
                             meta={**rec.meta, "time_origin_ns": _T0_NS + index * _TAKE_GAP_S
                                   * 10**9})
        rel = f"glove_bag/{g['id']}.bag"
        write_jointstate_bag(out_dir / rel, counts, topic=RAW_TOPIC, version=1,
                             frame_id="cyberglove_right")
        done.append(_bag_attrs(g, rel, [rel], RAW_TOPIC, Units.COUNTS,
                               f"glove_bag/{g['subject']}_right.cal"))
    return done


def write_glove_ros2_chunk(out_dir: Path, size: DemoSize, seed: int,
                           items: list[tuple[int, tuple[str, str, str, float, int]]]
                           ) -> list[dict[str, Any]]:
    """Write ROS 2 (MCAP) bag folders of calibrated angles for ``items``; their attributes."""
    model = _corpus._grasp_model(seed)
    done = []
    for index, spec in items:
        rec, g = _corpus._grasp_one(seed, size, index, spec)
        points = model.subjects[g["subject"]]["calibration"]
        angles = joint_angles_from_two_point(counts_from_angles(rec.values, points), points)
        cal = rec.replace(values=angles, units=Units.RAD,
                          meta={**rec.meta, "time_origin_ns": _T0_NS + index * _TAKE_GAP_S
                                * 10**9})
        rel = f"glove_ros2/{g['id']}"
        write_jointstate_bag(out_dir / rel, cal, topic=CALIBRATED_TOPIC, version=2,
                             storage="mcap", frame_id="cyberglove_right")
        files = sorted(str(p.relative_to(out_dir)) for p in (out_dir / rel).rglob("*")
                       if p.is_file())
        done.append(_bag_attrs(g, rel, files, CALIBRATED_TOPIC, Units.RAD, None))
    return done


def write_calibrations(out_dir: Path, seed: int) -> list[str]:
    """Write ``glove_bag/<BAG_SUBJECT>_right.cal``; the paths written, relative to ``out_dir``."""
    rel = f"glove_bag/{BAG_SUBJECT}_right.cal"
    write_two_point_cal(out_dir / rel, _corpus.subject_calibration(BAG_SUBJECT, seed))
    return [rel]


# ----------------------------------------------------------------------- ground truth


def model_json(seed: int) -> dict[str, Any]:
    """The parameters of the sensor views, for ``ground_truth.json``."""
    return {
        "kinect": {"rate_hz": KINECT_RATE_HZ, "noise_m": KINECT_NOISE_M,
                   "camera_frame": "OpenCV: x right, y down, z away from the camera",
                   "palm_rotation_0": _R0.tolist(), "reach_start_m": _REACH_START_M.tolist(),
                   "reach_end_m": _REACH_END_M.tolist(), "panel_layout_m":
                   [list(r) for r in PANEL_LAYOUT_M],
                   "hand_model": "synpipe.core.hand_model.fingertips_from_glove_angles",
                   "reference_hand_length_m": HAND_LENGTH_M,
                   "hand_length_m": hand_lengths(seed),
                   "manipulation_grasps": list(MANIPULATION_GRASPS),
                   "manipulation_directions": {k: _manipulation_direction(k).tolist()
                                               for k in MANIPULATIONS},
                   "manipulation_amplitude_rad": _MANIP_AMPLITUDE},
        "mvnx": {"rate_hz": MVNX_RATE_HZ, "segments": list(UPPER_BODY_SEGMENTS),
                 "joints": list(UPPER_BODY_JOINTS), "height_m": BODY_HEIGHT_M,
                 "upper_arm_h": _UPPER_ARM_H, "forearm_h": _FOREARM_H,
                 "fixed_origin_h": {k: list(v) for k, v in _FIXED_ORIGIN_H.items()},
                 "joint_angles_xyz": {"Shoulder": ["Sy", "Sz", "Sx"], "Elbow": ["0", "Ez", "Ex"],
                                      "Wrist": ["Wy", "0", "Wx"]}},
        "glove_bags": {"ros1_subject": BAG_SUBJECT, "ros1_topic": RAW_TOPIC,
                       "ros2_subject": ROS2_SUBJECT, "ros2_topic": CALIBRATED_TOPIC,
                       "ros2_storage": "mcap", "joint_names": list(CYBERGLOVE_SENSORS)},
    }
