"""Human recordings onto robot kinematics, one recording at a time (pure).

Hands (seeds 003 and 004, 2.1)
------------------------------
Input: a Kinect fingertip recording, the five fingertips in the palm frame fitted to the
back-of-hand panel (:func:`synpipe.io.kinect.read_kinect_hand_csv`; x distal, y to the thumb
side, z dorsal; m).  Seed 004: "the DEXMART hand kinematics, properly scaled according to the
dimensions of the human hand", "multiplication of the D-H parameters for the ratio between the
lengths of human and robotic fingers", after each subject "has assumed an open-hand posture".
Two mappings onto the robot (:func:`hand_goals`), per recording:

- ``palm`` (default): the measured palm frame is put on the robot's palm (its axes ``A``,
  :attr:`HandTarget.palm_axes`, read off the geometry for the URDF hands,
  :func:`palm_axes_of`); each fingertip, relative to its finger's base, is scaled by
  ``L_robot / L_human`` and placed on the robot finger's base: ``goal = b_robot + (L_robot /
  L_human) A (x - b_human)``.  The robot keeps its size; the human bases are anthropometric
  (:func:`human_finger_bases`).  Needs the robot's palm-to-finger geometry (the URDFs have it;
  the UB Hand IV's is assumed, :data:`~synpipe.robots.models.UB_HAND_IV_ASSUMPTIONS`).
- ``displacement``: every robot finger is **scaled** by ``L_human / L_robot``
  (:meth:`KinematicTree.scaled`), and every fingertip moves by its displacement from the
  open-hand frame: ``x_robot(t) = tip_robot(reference) + A (x_human(t) - x_human(reference))``.
  The open hand is matched to the robot's open posture finger by finger, so it needs no
  palm-to-finger-base geometry.

``L_robot`` is the finger's length at the robot's open posture, from its base (thumb: its
chain's first joint; a long finger: its MCP flexion joint) through every joint to the tip;
``L_human`` the subject's (thumb from the CMC, the others from the MCP), from the subject table
or, from the hand length, by Buchholz et al. (1992) (:mod:`synpipe.core.anthropometry`).
Then all frames are **solved** at once with :func:`~synpipe.robots.clik.solve_fingertips`
(motor space, limits, fingertip weights, per-frame status), the redundant postures pulled
towards mid-range in the null space, and frames that jump re-solved from their predecessor
(:func:`continue_in_time`).  A hand with fewer fingers drives its tips with the fingers they
are named after (:attr:`HandTarget.fingers`).

Arm (seed 004, 2.4)
-------------------
Input: an MVNX recording (segment orientations and origins in ``meta``).  The human T-pose
(MVNX calibration pose ``tpose``, where MVN's segment frames are the world frame) is matched
to the robot's T-pose posture (:meth:`ArmTarget.tpose_joints`): each robot link turns in the
world as the human segment turns from the T-pose, ``R_link(t) = B R_seg(t) R_seg(T)^T B^T
R_link(q_T)`` with ``B`` the robot base in the world (:func:`arm_targets_from_quaternions`
with these offsets); the elbow angle comes from the segment origins (eq. 9); then
:func:`~synpipe.robots.clik.solve_arm` (two CLIKs, the elbow in the null space), frame after
frame from the previous frame's solution, the first from the N-pose; the twin branch of each
frame is chosen over the recording (:func:`~synpipe.robots.clik.arm_branches`) and the steps
over 0.2 rad that remain are flagged (:func:`~synpipe.robots.clik.arm_steps`; issue 15).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.core.anthropometry import FINGERS, finger_lengths
from synpipe.core.kinematics import angle_between, matrix_from_quaternion
from synpipe.errors import ConfigError
from synpipe.recording import Recording, Units
from synpipe.robots.clik import (
    ArmResult,
    ClikResult,
    ClikStatus,
    RetargetError,
    arm_branches,
    arm_steps,
    arm_targets_from_quaternions,
    solve_arm_trajectories,
    solve_fingertips,
    solve_from,
)
from synpipe.robots.models import (
    SVH_EQ1_TO_URDF,
    UB_HAND_IV_ASSUMPTIONS,
    allegro_hand,
    graspit_hand,
    kuka_lwr4p,
    schunk_svh,
    shadow_hand,
    ub_hand_iv,
)
from synpipe.robots.tree import KinematicTree
from synpipe.robots.urdf import choose_palm_link, read_urdf

__all__ = [
    "ArmTarget",
    "GLOVE_TO_SVH",
    "HandTarget",
    "JointMapTarget",
    "ROBOTS",
    "finger_scale_factors",
    "retarget_arm",
    "retarget_arms",
    "retarget_hand",
    "retarget_hands",
    "retarget_joint_map",
    "robot_finger_lengths",
    "robot_target",
    "summary_stats",
    "svh_glove_map",
]


@dataclass(frozen=True, eq=False)
class HandTarget:
    """A robot hand and how a human palm frame sits on it.

    Attributes
    ----------
    tree : KinematicTree
        Tips named by the human fingers that drive them (:data:`FINGERS`, any order): all five,
        or fewer for a hand with fewer fingers (the Allegro has no little finger), the thumb
        among them.
    palm_axes : ndarray, shape (3, 3)
        Columns: the human palm axes (x distal, y thumb side, z dorsal) in the robot's root
        frame.  Orthonormal; a determinant of -1 mirrors the hand.
    reference_motors : ndarray, shape (n_motors,)
        The robot's open-hand posture.
    why : str
        How ``palm_axes`` were found.
    assumptions : tuple of str
        What the model assumes where its sources print nothing, each with its source.
    root_link : str
        A URDF hand's palm link, the root of ``tree`` ("" for the other models).
    warnings : tuple of str
        What the caller should show the user (a palm link the rule could not confirm,
        :func:`~synpipe.robots.urdf.choose_palm_link`).
    """

    tree: KinematicTree
    palm_axes: np.ndarray
    reference_motors: np.ndarray
    why: str = ""
    #: what the model assumes where its sources print nothing (a result on it rests on these)
    assumptions: tuple[str, ...] = ()
    root_link: str = ""
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        A = np.asarray(self.palm_axes, dtype=np.float64)
        if A.shape != (3, 3) or not np.allclose(A.T @ A, np.eye(3), atol=1e-9):
            raise ConfigError(f"robot {self.tree.name!r}: expected orthonormal 3x3 palm axes, "
                              f"got {A.tolist()}")
        driven = [f for f in FINGERS if f in self.tree.tip_names]
        if "thumb" not in driven or len(driven) < 2:
            raise ConfigError(f"robot {self.tree.name!r}: expected tips named by the fingers that drive "
                              f"them, the thumb and at least one of {list(FINGERS[1:])}, got tips "
                              f"{list(self.tree.tip_names)}")
        m = np.asarray(self.reference_motors, dtype=np.float64)
        self.tree.check_motors(m[None])
        object.__setattr__(self, "palm_axes", A)
        object.__setattr__(self, "reference_motors", np.clip(m, self.tree.motor_lower, self.tree.motor_upper))

    @property
    def fingers(self) -> tuple[str, ...]:
        """The human fingers that drive a robot tip, in :data:`FINGERS` order."""
        return tuple(f for f in FINGERS if f in self.tree.tip_names)

    @property
    def tip_of_finger(self) -> np.ndarray:
        """Tree tip index of every finger of :attr:`fingers`."""
        return np.array([self.tree.tip_index(f) for f in self.fingers])


@dataclass(frozen=True, eq=False)
class ArmTarget:
    """A 7-DoF arm for the two-CLIK retargeting of seed 004, 2.4 (see :func:`solve_arm`).

    The human T-pose (arm straight out to the side, palm down) is matched to the robot
    stretched along its base z (all joints 0 but the upper-arm roll, turned so that the elbow
    axis is vertical like the human's): :meth:`tpose_joints`.  The CLIK starts from the N-pose,
    the T-pose turned down by 90 deg about the forward axis (:meth:`start_joints`).
    """

    tree: KinematicTree
    base_in_world: Mapping[str, np.ndarray]  # side -> rows: base axes in world coordinates
    elbow_joint: int = 3
    why: str = ""
    #: joint triples (roll, pitch, roll) with a twin solution (q1 + pi, -q2, q3 + pi) of the same
    #: link orientation: the KUKA's shoulder A1-A3 and wrist A5-A7
    twins: tuple[tuple[int, int, int], ...] = ((0, 1, 2), (4, 5, 6))

    def _elbow_axis_up(self, side: str, q: np.ndarray) -> float:
        frames = self.tree.joint_frames(q[None])[0]
        # the elbow joint turns about the z axis of the frame before it (DH)
        axis = frames[self.elbow_joint - 1, :3, 2]
        return float(axis @ (np.asarray(self.base_in_world[side]) @ np.array([0.0, 0.0, 1.0])))

    def tpose_joints(self, side: str) -> np.ndarray:
        """The robot posture matched to the human T-pose (rad)."""
        best = max((self._elbow_axis_up(side, self._roll(r)), r) for r in np.arange(4) * np.pi / 2)
        return self._roll(best[1])

    def _roll(self, r: float) -> np.ndarray:
        q = np.zeros(self.tree.n_joints)
        q[self.elbow_joint - 1] = r
        return q

    def start_joints(self, side: str) -> np.ndarray:
        """The N-pose: the T-pose turned down about world x (base y), where the CLIK starts."""
        q = self.tpose_joints(side)
        q[1] += -np.pi / 2 if side == "right" else np.pi / 2
        return q

    def elbow_sign(self, side: str) -> float:
        """+1 or -1: the sign of the elbow joint that bends the forearm forward (world +x) from
        the T-pose, as a human elbow bends."""
        q = np.array([self.tpose_joints(side)] * 2)
        q[1, self.elbow_joint] += 1e-3
        pts = self.tree.fk(q)[:, self.tree.tip_index("flange")]
        forward = np.asarray(self.base_in_world[side]) @ np.array([1.0, 0.0, 0.0])
        return 1.0 if float((pts[1] - pts[0]) @ forward) >= 0 else -1.0


@dataclass(frozen=True, eq=False)
class JointMapTarget:
    """A robot driven from glove joint angles by a fixed linear map (seed 002, IV-C).

    ``outputs = W @ q_glove`` per frame, then clipped to ``[lower, upper]``; ``W`` rows name the
    robot channels, columns the CyberGlove sensors.  No inverse kinematics: the residual is how
    far the clipping moved each channel.
    """

    name: str
    channels: tuple[str, ...]
    sensors: tuple[str, ...]
    W: np.ndarray  # (n_channels, n_sensors)
    lower: np.ndarray
    upper: np.ndarray
    source: str
    why: str = ""


def _axes(x: tuple[float, float, float], y: tuple[float, float, float],
          z: tuple[float, float, float]) -> np.ndarray:
    return np.array([x, y, z], dtype=np.float64).T


# Palm axes of the built-in hands, read off their geometry at the reference posture (fingertip
# positions, and which way each motor moves its tip; tests/robots/test_retarget.py checks them):
_UB_WHY = ("UB Hand IV, seed 003 Table 1: the fingers point along +x and positive flexion moves "
           "the tips to +z (palmar, so dorsal is -z), and the thumb sits on the +y side; x distal, "
           "+y thumb side, -z dorsal is a left-handed triple, so a right human hand is mapped "
           "through a reflection")
_HUMAN20_WHY = ("GraspIt HumanHand20DOF: the fingers point along -x and flex to -y, the thumb "
                "on the +z side")
_SHADOW_WHY = "GraspIt ShadowHand: the fingers point along +x and flex to +z, the thumb on the -y side"


def _hand(tree: KinematicTree, axes: np.ndarray, why: str,
          reference: Any = None) -> HandTarget:
    ref = np.zeros(tree.n_motors) if reference is None else np.asarray(reference, dtype=np.float64)
    return HandTarget(tree=tree, palm_axes=axes, reference_motors=ref, why=why)


def _ub(**opts: Any) -> HandTarget:
    ref = opts.pop("reference_motors", None)
    t = _hand(ub_hand_iv(**opts), _axes((1, 0, 0), (0, 1, 0), (0, 0, -1)), _UB_WHY, ref)
    return dataclasses.replace(t, assumptions=UB_HAND_IV_ASSUMPTIONS)


def _from_geometry(tree: KinematicTree, reference: Any = None) -> HandTarget:
    ref = np.zeros(tree.n_motors) if reference is None else np.asarray(reference, dtype=np.float64)
    ref = np.clip(ref, tree.motor_lower, tree.motor_upper)
    axes, why = palm_axes_of(tree, ref)
    return HandTarget(tree=tree, palm_axes=axes, reference_motors=ref, why=why)


def _svh(**opts: Any) -> HandTarget:
    ref = opts.pop("reference_motors", None)
    return _from_geometry(schunk_svh(**opts), ref)


def _shadow_hand(**opts: Any) -> HandTarget:
    ref = opts.pop("reference_motors", None)
    return _from_geometry(shadow_hand(**opts), ref)


def _allegro_hand(**opts: Any) -> HandTarget:
    ref = opts.pop("reference_motors", None)
    return _from_geometry(allegro_hand(**opts), ref)


_TIP_PATTERNS = {"thumb": r"th|thumb", "index": r"ff|index|first", "middle": r"mf|middle",
                 "ring": r"rf|ring", "little": r"lf|little|pinky|pinkie"}


def guess_finger_tips(links: Sequence[str]) -> dict[str, str]:
    """Human finger -> tip link, by the links' names (``thtip``, ``ff_tip``, ``index_tip``, ...).

    A finger is guessed only where exactly one link matches it (a word or ``_``-separated
    token starting with the finger's name or its Shadow-style abbreviation).
    """
    out: dict[str, str] = {}
    for f, pat in _TIP_PATTERNS.items():
        hits = [lk for lk in links if re.search(rf"(^|[^a-z])({pat})", lk.lower())]
        if len(hits) == 1:
            out[f] = hits[0]
    return out if len(set(out.values())) == len(out) else {}


def urdf_hand_target(urdf: Path | str, *, palm_link: str | None = None,
                     tips: Mapping[str, str] | None = None, reference_motors: Any = None) -> HandTarget:
    """A hand target from any URDF (or xacro): ``target: urdf`` of the retarget config.

    ``tips`` maps the human fingers to the robot's tip links; by default every leaf link a
    joint moves is a candidate and the fingers are guessed from their names
    (:func:`guess_finger_tips`).  ``palm_link`` is the root of the fingers; by default the link
    where the fingertips' chains meet (:func:`~synpipe.robots.urdf.choose_palm_link`: how it
    was chosen is then one of the target's ``assumptions``, and a choice the links' names do not
    confirm is in its ``warnings``).  The palm axes come from the geometry (:func:`palm_axes_of`).
    """
    path = Path(urdf)
    if tips is None:
        leaves = read_urdf(path, root_link=palm_link).tree.tip_names
        tips = guess_finger_tips(leaves)
        if "thumb" not in tips or len(tips) < 2:
            raise ConfigError(f"{path}: expected tip links named like a thumb and a finger (th/ff/mf/rf/"
                              f"lf, thumb/index/...), got leaf links {list(leaves)}; set retarget.tips "
                              f"{{thumb: <link>, index: <link>, ...}}")
    palm = choose_palm_link(path, list(tips.values()), palm_link)
    tree = read_urdf(path, root_link=palm.link, tips=dict(tips)).tree
    t = _from_geometry(tree, reference_motors)
    chosen = () if palm_link is not None else (palm.how,)  # by the rule: say so in the report
    return dataclasses.replace(t, assumptions=(*t.assumptions, *chosen), root_link=palm.link,
                               warnings=() if palm.warning is None else (palm.warning,))


def _human20(**opts: Any) -> HandTarget:
    ref = opts.pop("reference_motors", None)
    return _hand(graspit_hand("human20", **opts), _axes((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
                 _HUMAN20_WHY, ref)


def _shadow(**opts: Any) -> HandTarget:
    ref = opts.pop("reference_motors", None)
    return _hand(graspit_hand("shadow", **opts), _axes((1, 0, 0), (0, -1, 0), (0, 0, -1)),
                 _SHADOW_WHY, ref)


# The KUKA base in the human's world frame (MVN: x forward, y left, z up), per arm: base z
# points out of the shoulder to the side, base x down.  The arm's two awkward directions are
# then along base z (A2 = 0, where the A1 and A3 axes line up) and against it (beyond the
# +-120 deg of A2): the arm straight out to the side, which it reaches (the T-pose, only
# matched, never solved for), and straight into the body, where no human arm goes.
# Rows: base axes in world coordinates.
KUKA_BASE_IN_WORLD = {
    "right": np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]),
    "left": np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
}


def _kuka(**opts: Any) -> ArmTarget:
    if opts:
        raise ConfigError(f"robot kuka_lwr4p: expected no options, got {sorted(opts)}")
    return ArmTarget(tree=kuka_lwr4p(), base_in_world=KUKA_BASE_IN_WORLD, elbow_joint=3,
                     why="base z out of the shoulder to the side; the T-pose is the stretched arm "
                         "along base z with the elbow axis vertical")


def _kit_prosthesis(**opts: Any) -> JointMapTarget:
    """The 2-DoF KIT Prosthetic Hand of seed 002, IV-C.

    "The prosthesis thumb trajectory is calculated from the motion of the three thumb flexion
    joints.  The prosthesis finger trajectory is calculated based on the flexion joint
    trajectories of all four long fingers.  For both ... the mean over all considered joint
    angles is calculated and mapped to the motor position corresponding to the same joint
    angle in the prosthetic hand."  The three thumb flexion joints are read as ThumbRotate (the
    CMC flexion of the 22-sensor glove), ThumbMPJ and ThumbIJ; the long fingers' flexion joints
    as their MPJ, PIJ and DIJ.  The prosthesis' joint-angle-to-motor table is not published:
    the channels are the mean joint angles (rad), clipped to ``range_deg`` (default 0..90).
    """
    lo_deg, hi_deg = opts.pop("range_deg", (0.0, 90.0))
    if opts:
        raise ConfigError(f"robot kit_prosthesis: expected the option range_deg, got {sorted(opts)}")
    from synpipe.joints import CYBERGLOVE_SENSORS

    sensors = tuple(CYBERGLOVE_SENSORS)
    groups = {"thumb": ("ThumbRotate", "ThumbMPJ", "ThumbIJ"),
              "fingers": tuple(f"{f}{j}" for f in ("Index", "Middle", "Ring", "Pinkie")
                               for j in ("MPJ", "PIJ", "DIJ"))}
    W = np.zeros((2, len(sensors)))
    for r, names in enumerate(groups.values()):
        for n in names:
            W[r, sensors.index(n)] = 1.0 / len(names)
    lim = np.deg2rad([float(lo_deg), float(hi_deg)])
    return JointMapTarget(name="kit_prosthesis", channels=("thumb", "fingers"), sensors=sensors, W=W,
                          lower=np.full(2, lim[0]), upper=np.full(2, lim[1]),
                          source="seed 002 (Starke & Asfour), IV-C",
                          why="mean thumb flexion and mean long-finger flexion")


# CyberGlove sensor -> SVH joint (eq. (1) names; SVH_EQ1_TO_URDF gives the URDF's), by anatomy
# (the glove measures the spread between neighbouring fingers: the index spread is
# MiddleIndexAb, the ring's RingMiddleAb, the little finger's PinkieRingAb; the palm joint
# follows PalmArch)
GLOVE_TO_SVH = {
    "q_t_o": "ThumbRotate", "q_t_cm": "ThumbAb", "q_t_mcp": "ThumbMPJ", "q_t_dip": "ThumbIJ",
    "q_i_s": "MiddleIndexAb", "q_i_mcp": "IndexMPJ", "q_i_pip": "IndexPIJ", "q_i_dip": "IndexDIJ",
    "q_m_mcp": "MiddleMPJ", "q_m_pip": "MiddlePIJ", "q_m_dip": "MiddleDIJ", "q_p_o": "PalmArch",
    "q_r_s": "RingMiddleAb", "q_r_mcp": "RingMPJ", "q_r_pip": "RingPIJ", "q_r_dip": "RingDIJ",
    "q_l_s": "PinkieRingAb", "q_l_mcp": "PinkieMPJ", "q_l_pip": "PinkiePIJ", "q_l_dip": "PinkieDIJ",
}


def svh_glove_map(tree: KinematicTree) -> JointMapTarget:
    """Glove angles to the 9 SVH motors (seed 002 IV-C's mapping applied to the SVH of seed 004).

    Each SVH joint takes its glove sensor (:data:`GLOVE_TO_SVH`); the motors are the least-
    squares solution of ``S m + q0 = q`` (``m = S^+ (q - q0)``), clipped to the motor limits.
    """
    from synpipe.joints import CYBERGLOVE_SENSORS

    sensors = tuple(CYBERGLOVE_SENSORS)
    eq1_of = {v: k for k, v in SVH_EQ1_TO_URDF.items()}
    P = np.zeros((tree.n_joints, len(sensors)))
    for j, name in enumerate(tree.joint_names):
        P[j, sensors.index(GLOVE_TO_SVH[eq1_of[name]])] = 1.0
    Sp = np.linalg.pinv(tree.S)
    if np.any(tree.q0):
        raise ConfigError(f"robot {tree.name!r}: the glove map expects q0 = 0")
    return JointMapTarget(name=f"{tree.name}_glove", channels=tree.motor_names, sensors=sensors,
                          W=Sp @ P, lower=tree.motor_lower, upper=tree.motor_upper,
                          source=f"{tree.source}; glove map: sensor per joint, S^+",
                          why="each SVH joint from its glove sensor, motors by least squares")


def retarget_joint_map(rec: Recording, target: JointMapTarget
                       ) -> tuple[Recording, dict[str, Any], dict[str, np.ndarray]]:
    """Robot channels from one recording of glove joint angles (rad)."""
    src = str(rec.meta.get("source_file", rec.id))
    missing = [s for s in target.sensors if s not in rec.joint_names]
    if rec.units is not Units.RAD or missing:
        raise RetargetError(f"{src}: expected CyberGlove joint angles in rad ({len(target.sensors)} "
                            f"sensors), got {rec.units.value} without {missing[:4]}")
    q = np.asarray(rec.values[:, [rec.joint_names.index(s) for s in target.sensors]], dtype=np.float64)
    raw = q @ target.W.T
    out_v = np.clip(raw, target.lower, target.upper)
    clipped = np.abs(out_v - raw)
    meta = {**_scalar_meta(rec.meta), "source_recording": rec.id, "robot": target.name,
            "retarget_clip_rad": clipped}
    out = Recording(id=rec.id, joint_names=target.channels, time=rec.time, values=out_v, units=Units.RAD,
                    meta=meta)
    finite = np.all(np.isfinite(raw), axis=1)
    stats = {"n_frames": int(rec.n_frames), "n_converged": int(finite.sum()),
             "n_invalid": int((~finite).sum()), "n_limit_frames": int((clipped > 0).any(axis=1).sum()),
             "clip_deg": summary_stats(np.rad2deg(clipped)), "iterations_mean": 0.0}
    f = int(np.nanargmax(np.nansum(np.abs(out_v), axis=1))) if rec.n_frames else 0
    frame = {"values": out_v[f], "channels": np.array(target.channels), "frame": np.array(f),
             "recording": np.array(rec.id)}
    return out, stats, frame


#: Built-in targets by config name.
ROBOTS: dict[str, Callable[..., HandTarget | ArmTarget | JointMapTarget]] = {
    "ub_hand_iv": _ub, "schunk_svh": _svh, "shadow_hand": _shadow_hand, "allegro_hand": _allegro_hand,
    "graspit_human20": _human20, "graspit_shadow": _shadow, "kuka_lwr4p": _kuka,
    "kit_prosthesis": _kit_prosthesis, "urdf": urdf_hand_target}


def robot_target(name: str, options: Mapping[str, Any] | None = None
                 ) -> HandTarget | ArmTarget | JointMapTarget:
    """The built-in target ``name`` (:data:`ROBOTS`) built with ``options``.

    Raises
    ------
    ConfigError
        For an unknown robot or option (a missing GPL reference file is a
        :class:`~synpipe.robots.models.ReferenceDataMissing`).
    """
    if name not in ROBOTS:
        raise ConfigError(f"expected a robot among {sorted(ROBOTS)}, got {name!r}")
    try:
        return ROBOTS[name](**dict(options or {}))
    except TypeError as exc:  # an unknown keyword of the model function
        raise ConfigError(f"robot {name}: robot_options: {exc}") from None


# ------------------------------------------------------------------------------------ hands

def _finger_points(tree: KinematicTree, motors: np.ndarray, fingers: Sequence[str]
                   ) -> dict[str, np.ndarray]:
    """Per finger, the points from its base to its tip at ``motors``, m.

    The base of the thumb is the pivot of the first joint of its own chain (the CMC; a palm
    joint shared by fingers is not finger); the base of a long finger is the pivot of the first
    of its distal joints whose axes are parallel to the last one's (the MCP flexion joint: a
    metacarpal joint before it, like the Shadow's LFJ5, and the abduction joint are not part of
    the length the human finger length measures, MCP to tip).  Then the pivots of the joints
    after the base, then the tip.
    """
    q = tree.joints_from_motors(np.asarray(motors, dtype=np.float64)[None])
    frames = tree.joint_frames(q)[0]
    piv = tree.joint_pivots(q)[0]
    tips = tree.fk(q)[0]
    world_axes = np.einsum("jab,jb->ja", frames[:, :3, :3], tree.axes)  # Rot(axis) keeps its axis
    out = {}
    for f in fingers:
        t = tree.tip_index(f)
        path = tree.tip_path(t)
        path = path[tree.chain_of_joint[path] == tree.chain_of_joint[tree.tip_parents[t]]]
        if f != "thumb":
            last = world_axes[path[-1]]
            k = len(path) - 1
            while k > 0 and abs(float(world_axes[path[k - 1]] @ last)) > 1.0 - 1e-6:
                k -= 1
            path = path[k:]
        out[f] = np.vstack([piv[path], tips[t][None]])
    return out


def palm_axes_of(tree: KinematicTree, reference_motors: np.ndarray) -> tuple[np.ndarray, str]:
    """The human palm axes (x distal, y thumb side, z dorsal) in a robot hand's root frame.

    Read off the geometry at the open posture ``reference_motors``: distal is the mean
    direction from the long fingers' bases to their tips; palmar (-z) is the mean direction
    the long fingertips move, across that, when every motor goes from the open posture to
    the middle of its range (flexion dominates a finger's range); y is the side of the thumb's
    base.  A left robot hand comes out with determinant -1 (a right human hand mirrored).
    """
    fingers = [f for f in FINGERS if f in tree.tip_names]
    long = [f for f in fingers if f != "thumb"]
    ref = np.asarray(reference_motors, dtype=np.float64)
    open_pts = _finger_points(tree, ref, fingers)
    lo = np.where(np.isfinite(tree.motor_lower), tree.motor_lower, ref - 0.5)
    hi = np.where(np.isfinite(tree.motor_upper), tree.motor_upper, ref + 0.5)
    mid_pts = _finger_points(tree, 0.5 * (lo + hi), fingers)
    x = np.mean([open_pts[f][-1] - open_pts[f][0] for f in long], axis=0)
    x /= np.linalg.norm(x)
    flex = np.mean([mid_pts[f][-1] - open_pts[f][-1] for f in long], axis=0)
    flex -= (flex @ x) * x
    if np.linalg.norm(flex) < 1e-6:
        raise ConfigError(f"robot {tree.name!r}: expected the long fingers to flex when their motors "
                          f"move into their range, got no fingertip motion across the fingers")
    z = -flex / np.linalg.norm(flex)
    y = np.cross(z, x)
    base_long = np.mean([open_pts[f][0] for f in long], axis=0)
    side = float((open_pts["thumb"][0] - base_long) @ y)
    mirrored = side < 0
    if mirrored:
        y = -y
    why = (f"{tree.name}: from its geometry at the open posture: distal "
           f"{np.round(x, 3).tolist()} (long fingers' bases to tips), dorsal {np.round(z, 3).tolist()} "
           f"(against the flexion), thumb side {np.round(y, 3).tolist()}"
           + (" (a left hand: the right human hand is mirrored)" if mirrored else ""))
    return np.stack([x, y, z], axis=1), why


def robot_finger_bases(target: HandTarget) -> dict[str, np.ndarray]:
    """Where every driven finger starts (the pivot of its chain's first joint) at the open posture, m."""
    return {f: p[0] for f, p in _finger_points(target.tree, target.reference_motors, target.fingers).items()}


def robot_finger_lengths(target: HandTarget) -> dict[str, float]:
    """Length of every driven finger at the reference posture: first pivot -> ... -> tip, m."""
    pts = _finger_points(target.tree, target.reference_motors, target.fingers)
    return {f: float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) for f, p in pts.items()}


def human_finger_bases(human_lengths: Mapping[str, float] | None) -> np.ndarray:
    """The thumb CMC and the long fingers' MCP joints in the palm frame, (5, 3) m.

    The anthropometric positions of :data:`synpipe.core.hand_model.FINGER_BASES_M` (panel palm
    frame of :mod:`synpipe.io.kinect`, for a 0.19 m hand), scaled by the subject's hand size:
    the ratio of the subject's middle finger to the model's (1 without a size).  An estimate:
    the subject's joints were not measured.
    """
    from synpipe.core.hand_model import FINGER_BASES_M, FINGER_SEGMENTS_M

    if human_lengths is None:
        return np.array(FINGER_BASES_M, dtype=np.float64)
    ratio = float(human_lengths["middle"]) / float(sum(FINGER_SEGMENTS_M["middle"]))
    return np.array(FINGER_BASES_M, dtype=np.float64) * ratio


def finger_scale_factors(target: HandTarget, human: Mapping[str, float]) -> dict[str, float]:
    """``L_human / L_robot`` per finger chain (seed 004, 2.1)."""
    robot = robot_finger_lengths(target)
    out: dict[str, float] = {}
    for f in target.fingers:
        h = human.get(f)
        if h is None or not (np.isfinite(h) and h > 0):
            raise RetargetError(f"expected a finger length > 0 (m) for the {f}, got {h!r}")
        chain = target.tree.chain_names[target.tree.chain_of_joint[target.tree.tip_parents[
            target.tree.tip_index(f)]]]
        value = float(h) / robot[f]
        if chain in out and not np.isclose(out[chain], value):
            raise RetargetError(f"robot {target.tree.name!r}: fingers share chain {chain!r} but need "
                                f"different scale factors ({out[chain]:.4g} and {value:.4g} for the "
                                f"{f}); use mapping: palm, or scaling: none")
        out[chain] = value
    return out


def subject_finger_lengths(subjects: Mapping[str, Any], subject: str, where: str) -> dict[str, float]:
    """A subject's finger lengths from a subject table entry (``finger_lengths_m`` or ``hand_length_m``)."""
    entry = subjects.get(subject)
    if not isinstance(entry, Mapping):
        raise RetargetError(f"{where}: expected an entry for subject {subject!r} with hand_length_m "
                            f"or finger_lengths_m, got {'none' if entry is None else repr(entry)}")
    if "finger_lengths_m" in entry:
        fl = entry["finger_lengths_m"]
        if not isinstance(fl, Mapping) or sorted(fl) != sorted(FINGERS):
            raise RetargetError(f"{where}: subject {subject}: expected finger_lengths_m for "
                                f"{list(FINGERS)}, got {fl!r}")
        return {f: _positive(fl[f], f"{where}: subject {subject}: finger_lengths_m.{f}") for f in FINGERS}
    if "hand_length_m" in entry:
        return finger_lengths(_positive(entry["hand_length_m"], f"{where}: subject {subject}: hand_length_m"))
    raise RetargetError(f"{where}: subject {subject}: expected hand_length_m or finger_lengths_m, "
                        f"got keys {sorted(entry)}")


def _positive(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (np.isfinite(v) and v > 0):
        raise RetargetError(f"{where}: expected a length > 0 (m), got {v!r}")
    return float(v)


def fingertips_of(rec: Recording) -> np.ndarray:
    """The five fingertips (n_frames, 5, 3) of a Kinect fingertip recording, m."""
    src = rec.meta.get("source_file", rec.id)
    names = [f"{f}.{c}" for f in FINGERS for c in "xyz"]
    missing = [n for n in names if n not in rec.joint_names]
    if rec.units is not Units.M or missing:
        raise RetargetError(f"{src}: expected fingertip positions in m ({names[0]} ... {names[-1]}), "
                            f"got {rec.units.value} channels {list(rec.joint_names)[:6]}"
                            f"{' ...' if rec.n_joints > 6 else ''}")
    idx = [rec.joint_names.index(n) for n in names]
    return np.asarray(rec.values[:, idx], dtype=np.float64).reshape(rec.n_frames, 5, 3)


def _scalar_meta(meta: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in meta.items() if isinstance(v, (str, int, float, bool))}


def summary_stats(x: np.ndarray) -> dict[str, float | None]:
    """Mean, median, 95th percentile and maximum of the finite values (None without any)."""
    x = np.asarray(x, dtype=np.float64).ravel()
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"mean": None, "p50": None, "p95": None, "max": None}
    return {"mean": float(x.mean()), "p50": float(np.percentile(x, 50)),
            "p95": float(np.percentile(x, 95)), "max": float(x.max())}


def hand_goals(x: np.ndarray, target: HandTarget, *, mapping: str,
               human_lengths: Mapping[str, float] | None, reference: int = 0
               ) -> tuple[KinematicTree, np.ndarray, dict[str, float] | None]:
    """Robot fingertip targets of human fingertips in the palm frame, (n, n_driven, 3) m.

    ``mapping="palm"``: the measured palm frame is put on the robot's palm (its axes by
    :attr:`HandTarget.palm_axes`), and each fingertip, taken relative to its finger's base
    (:func:`human_finger_bases`), is scaled by ``L_robot / L_human`` and placed on the robot
    finger's base (:func:`robot_finger_bases`): ``goal_f = b_f^robot + (L_robot / L_human) A
    (x_f - b_f^human)``.  The robot keeps its own size.

    ``mapping="displacement"``: the robot is scaled to the subject (every finger by ``L_human /
    L_robot``, seed 004 2.1) and its open-hand tips move by the fingertips' displacement from
    the open-hand frame ``reference``: ``goal_f = tip_f^robot(open) + A (x_f - x_f(reference))``.

    Returns the tree to solve on (scaled for ``displacement``), the goals in the driven
    fingers' order (:attr:`HandTarget.fingers`) and the scale factors: ``L_robot / L_human``
    per finger (``palm``) or ``L_human / L_robot`` per chain (``displacement``).
    """
    rows = [FINGERS.index(f) for f in target.fingers]
    A = target.palm_axes
    if mapping == "palm":
        b_h = human_finger_bases(human_lengths)[rows]
        b_r = robot_finger_bases(target)
        L_r = robot_finger_lengths(target)
        s = np.array([1.0 if human_lengths is None else L_r[f] / float(human_lengths[f])
                      for f in target.fingers])
        base_r = np.stack([b_r[f] for f in target.fingers])
        goal = base_r[None] + s[None, :, None] * ((x[:, rows] - b_h[None]) @ A.T)
        factors = {f: round(float(v), 6) for f, v in zip(target.fingers, s, strict=True)}
        return target.tree, goal, factors
    if mapping != "displacement":
        raise ConfigError(f"expected retarget.mapping 'palm' or 'displacement', got {mapping!r}")
    scale = None if human_lengths is None else finger_scale_factors(target, human_lengths)
    tree = target.tree if scale is None else target.tree.scaled(scale)
    q_ref = tree.joints_from_motors(target.reference_motors[None])
    tip_ref = tree.fk(q_ref)[0][target.tip_of_finger]
    goal = tip_ref[None] + (x[:, rows] - x[reference][rows][None]) @ A.T
    return tree, goal, scale


def max_step(values: np.ndarray) -> tuple[float, np.ndarray]:
    """The largest change of any channel between consecutive frames, and per frame.

    Channels that are NaN in either frame are left out of that step.  Returns the maximum (0
    for fewer than two frames) and the per-step maxima, shape (n_frames - 1,) (NaN where no
    channel is finite in both frames).
    """
    v = np.asarray(values, dtype=np.float64)
    if v.shape[0] < 2:
        return 0.0, np.zeros(0)
    d = np.abs(np.diff(v, axis=0))
    # a channel missing in either frame (a finger without a target) does not count; the others do
    per = np.where(np.isnan(d).all(axis=1), np.nan, np.max(np.where(np.isnan(d), -np.inf, d), axis=1))
    return (float(np.nanmax(per)) if np.any(np.isfinite(per)) else 0.0), per


#: :func:`continue_in_time`: a step above this (rad, any motor) between frames is re-solved from
#: the previous frame
STEP_RAD = 0.2
#: ... and the continued solution is kept where no block's worst tip moves farther from its
#: target than this (m) beyond the batch solution's (or stays within the tolerance)
CONTINUITY_SLACK_M = 1e-3
_CONTINUE_ITER = 20  # LM iterations of a frame re-solved from its predecessor


def continue_in_time(tree: KinematicTree, goal: np.ndarray, res: ClikResult, *, tol_m: float,
                     max_iter: int, weights: np.ndarray, step_rad: float = STEP_RAD,
                     slack_m: float = CONTINUITY_SLACK_M, passes: int = 4,
                     segments: Sequence[int] | None = None) -> tuple[ClikResult, int]:
    """Frames that jump away from the previous frame, re-solved from it.

    The batched solve starts each frame from an earlier frame of a coarser level (or, where
    that does not converge, from random restarts); near the edge of a finger's workspace two
    branches of solutions can then alternate from frame to frame.  Here every frame whose
    largest motor step from the previous frame exceeds ``step_rad`` is solved again, started
    from the previous frame's motors, and the result is kept per block where it is nearer the
    previous frame and no tip of the block ends more than ``slack_m`` farther from its target
    than the batched solution's worst (or all stay within ``tol_m``).  All such frames of a
    pass at once; ``passes`` passes, since a replaced frame changes its successor's step.
    ``segments``: the frames are trajectories of these lengths one after another (as
    :func:`~synpipe.robots.clik.solve_fingertips`'s), and no step is taken across two of them.

    Returns the result and the number of frames changed.
    """
    out, changed = _continue_in_time(tree, goal, res, tol_m=tol_m, max_iter=max_iter, weights=weights,
                                     step_rad=step_rad, slack_m=slack_m, passes=passes, segments=segments)
    return out, int(changed.sum())


def _continue_in_time(tree: KinematicTree, goal: np.ndarray, res: ClikResult, *, tol_m: float,
                      max_iter: int, weights: np.ndarray, step_rad: float, slack_m: float, passes: int,
                      segments: Sequence[int] | None) -> tuple[ClikResult, np.ndarray]:
    """:func:`continue_in_time`, with the frames it changed (bool, n_frames)."""
    m = res.motors.copy()
    first = np.cumsum([0, *segments])[1:-1] if segments is not None else np.zeros(0, dtype=np.intp)
    first = first[(first > 0) & (first < m.shape[0])]  # the trajectories' first frames, but frame 0
    resid = res.residual.copy()
    blocks = [(t, k) for t, k in tree.motor_blocks() if t.size]
    changed = np.zeros(m.shape[0], dtype=bool)
    for _ in range(passes):
        _, per = max_step(m)  # over the motors finite in both frames
        per[first - 1] = 0.0  # a trajectory's first frame has no predecessor
        jump = np.nonzero(np.nan_to_num(per, nan=0.0) > step_rad)[0] + 1
        if jump.size == 0:
            break
        # where the previous frame has no value for a block (no target), start from this frame's
        init = np.where(np.isfinite(m[jump - 1]), m[jump - 1], m[jump])
        # a start next to the answer converges in a few iterations or not at all: a short cap
        one = solve_from(tree, goal[jump], init, tol=tol_m, max_iter=min(max_iter, _CONTINUE_ITER),
                         weights=weights)
        any_taken = False
        for tips, motors in blocks:
            old_worst = np.nanmax(resid[jump][:, tips], axis=1, initial=0.0)
            new_worst = np.nanmax(one.residual[:, tips], axis=1, initial=0.0)
            with np.errstate(invalid="ignore"):  # NaN (a block without a target) is never nearer
                nearer = (np.abs(one.motors[:, motors] - init[:, motors]).max(axis=1)
                          < np.abs(m[jump][:, motors] - init[:, motors]).max(axis=1))
            take = nearer & np.isfinite(one.motors[:, motors]).all(axis=1) & (
                new_worst <= np.maximum(tol_m, old_worst + slack_m))
            if take.any():
                rows = jump[take]
                m[np.ix_(rows, motors)] = one.motors[np.ix_(np.nonzero(take)[0], motors)]
                resid[np.ix_(rows, tips)] = one.residual[np.ix_(np.nonzero(take)[0], tips)]
                changed[rows] = True
                any_taken = True
        if not any_taken:
            break
    if not changed.any():
        return res, changed
    status = res.status.copy()
    ok = np.all(~np.isfinite(resid) | (resid < tol_m), axis=1)
    upd = changed & (status != ClikStatus.INVALID_TARGET)
    status[upd] = np.where(ok[upd], ClikStatus.CONVERGED, ClikStatus.NOT_CONVERGED)
    return ClikResult.of(tree, m, resid, status, res.iterations, res.tol), changed


def retarget_hand(rec: Recording, target: HandTarget, *, human_lengths: Mapping[str, float] | None,
                  reference: int = 0, tol_m: float = 1e-4, max_iter: int = 100,
                  space: str = "motors", mapping: str = "palm",
                  weights: Mapping[str, float] | None = None, null_iter: int = 30,
                  continuity: bool = True
                  ) -> tuple[Recording, dict[str, Any], dict[str, np.ndarray]]:
    """Robot trajectories of one Kinect fingertip recording (see the module docstring).

    Parameters
    ----------
    rec : Recording
        Fingertips in the palm frame (m).
    target : HandTarget
    human_lengths : mapping finger -> m, optional
        The subject's finger lengths; ``None``: no per-subject scaling.
    reference : int
        Frame of the open-hand posture (``mapping="displacement"``).
    tol_m, max_iter :
        CLIK tolerance on each fingertip (m) and iterations.
    space : {"motors", "joints"}
    mapping : {"palm", "displacement"}
        How human fingertips become robot targets (:func:`hand_goals`).
    weights : mapping finger -> weight, optional
        Fingertip weights in the CLIK (:func:`~synpipe.robots.clik.solve_fingertips`).
    null_iter : int
        Null-space steps towards the motors' mid-range after the solve (``solve_fingertips``'s
        ``rest``): a redundant finger then takes the same posture in neighbouring frames.
    continuity : bool
        Re-solve the frames that jump from their predecessor (:func:`continue_in_time`).

    Returns
    -------
    recording : Recording
        Robot motors (or joints), rad, the source's time and scalar metadata; ``meta``
        ``retarget_status`` (n_frames,) :class:`ClikStatus` and ``retarget_residual_m``
        (n_frames, 5) in finger order (NaN for a finger the robot does not have).
    stats : dict
        Frames, converged, invalid, frames with a motor on a limit, residual (mm) summary,
        the largest motor step between frames (rad).
    frame : dict of ndarray
        The most closed frame, for a figure: ``points`` (n_joints + n_tips, 3, robot root
        frame, m: joint pivots then tips), ``parents`` (per point, -1 for a chain start),
        ``targets`` and ``reached`` (n_driven, 3), ``fingers``.

    Raises
    ------
    RetargetError
        Not a fingertip recording, a reference frame outside it or with a NaN fingertip, a
        bad finger length.
    """
    out = retarget_hands([rec], target, human_lengths=[human_lengths], reference=reference, tol_m=tol_m,
                         max_iter=max_iter, space=space, mapping=mapping, weights=weights,
                         null_iter=null_iter, continuity=continuity)[0]
    if isinstance(out, RetargetError):
        raise out
    return out


@dataclass(frozen=True, eq=False)
class _HandProblem:
    """One recording's fingertips and its robot's targets (:func:`hand_goals`)."""

    index: int
    x: np.ndarray  # (n, 5, 3) human fingertips
    tree: KinematicTree
    goal: np.ndarray  # (n, n_driven, 3)
    factors: dict[str, float] | None


def _hand_problem(index: int, rec: Recording, target: HandTarget, mapping: str,
                  human_lengths: Mapping[str, float] | None, reference: int) -> _HandProblem:
    src = str(rec.meta.get("source_file", rec.id))
    x = fingertips_of(rec)
    n = x.shape[0]
    if not (isinstance(reference, int) and not isinstance(reference, bool)) or not 0 <= reference < n:
        raise RetargetError(f"{src}: expected the open-hand reference frame in [0, {n}), got {reference!r}")
    if mapping == "displacement" and not np.all(np.isfinite(x[reference])):
        bad = [FINGERS[k] for k in np.nonzero(~np.isfinite(x[reference]).all(axis=1))[0]]
        raise RetargetError(f"{src}: frame {reference}: expected every fingertip measured in the "
                            f"open-hand reference frame, got NaN for {bad}")
    tree, goal, factors = hand_goals(x, target, mapping=mapping, human_lengths=human_lengths,
                                     reference=reference)
    return _HandProblem(index, x, tree, goal, factors)


def retarget_hands(recs: Sequence[Recording], target: HandTarget, *,
                   human_lengths: Sequence[Mapping[str, float] | None], reference: int = 0,
                   tol_m: float = 1e-4, max_iter: int = 100, space: str = "motors", mapping: str = "palm",
                   weights: Mapping[str, float] | None = None, null_iter: int = 30,
                   continuity: bool = True
                   ) -> list[tuple[Recording, dict[str, Any], dict[str, np.ndarray]] | RetargetError]:
    """:func:`retarget_hand` of every recording (``human_lengths``: one entry each), their frames
    solved in shared batches: the recordings on one robot tree (all of them for the palm
    mapping; a subject's for the displacement mapping, which scales the robot to the subject)
    are one :func:`~synpipe.robots.clik.solve_fingertips` call with ``segments``, so that each
    warm start stays within its recording and each gets what it gets alone.  Each entry is that
    recording's result or the :class:`RetargetError` that stopped it (the others go on)."""
    if len(human_lengths) != len(recs):
        raise RetargetError(f"expected finger lengths for each of the {len(recs)} recordings, got "
                            f"{len(human_lengths)}")
    out: list[Any] = [None] * len(recs)
    groups: dict[Any, list[_HandProblem]] = {}
    for i, rec in enumerate(recs):
        try:
            p = _hand_problem(i, rec, target, mapping, human_lengths[i], reference)
        except RetargetError as exc:
            out[i] = exc
            continue
        # one tree per group: the target's (palm), or the target's scaled by these factors
        key = None if mapping == "palm" or p.factors is None else tuple(sorted(p.factors.items()))
        groups.setdefault(key, []).append(p)
    tips = target.tip_of_finger
    lo, hi = target.tree.motor_lower, target.tree.motor_upper
    # the redundant postures pulled to mid-range: away from the limits, and the same choice in
    # neighbouring frames (no jumps between equal solutions); few restarts: most frames that
    # miss the tolerance do so because the robot cannot reach the human fingertip (another
    # kinematics), and restarts do not change their residual
    rest = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), target.reference_motors)
    w = np.ones(target.tree.n_tips)  # a scaled tree has the target's tips
    for k, f in zip(tips, target.fingers, strict=True):
        w[k] = float((weights or {}).get(f, 1.0))
    for members in groups.values():
        tree = members[0].tree
        lengths = [p.x.shape[0] for p in members]
        tree_goal = np.full((sum(lengths), tree.n_tips, 3), np.nan)
        tree_goal[:, tips] = np.concatenate([p.goal for p in members])
        res = solve_fingertips(tree, tree_goal, tol=tol_m, max_iter=max_iter,
                               initial=target.reference_motors, n_restarts=2, weights=w, rest=rest,
                               null_iter=null_iter, segments=lengths)
        changed = np.zeros(tree_goal.shape[0], dtype=bool)
        if continuity:
            res, changed = _continue_in_time(tree, tree_goal, res, tol_m=tol_m, max_iter=max_iter, weights=w,
                                             step_rad=STEP_RAD, slack_m=CONTINUITY_SLACK_M, passes=4,
                                             segments=lengths)
        a = 0
        for p, n in zip(members, lengths, strict=True):
            rows = slice(a, a + n)
            a += n
            out[p.index] = _hand_result(recs[p.index], target, p, res.rows(rows), int(changed[rows].sum()),
                                        reference=reference, space=space, mapping=mapping)
    return out


def _hand_result(rec: Recording, target: HandTarget, p: _HandProblem, res: ClikResult, n_cont: int, *,
                 reference: int, space: str, mapping: str
                 ) -> tuple[Recording, dict[str, Any], dict[str, np.ndarray]]:
    """One recording's retargeted recording, stats and figure frame from its rows of the solve."""
    tree, x, goal, factors = p.tree, p.x, p.goal, p.factors
    n = x.shape[0]
    tips = target.tip_of_finger
    values = res.motors if space == "motors" else res.joints
    names = tree.motor_names if space == "motors" else tree.joint_names
    residual = np.full((n, len(FINGERS)), np.nan)
    residual[:, [FINGERS.index(f) for f in target.fingers]] = res.residual[:, tips]
    meta = {**_scalar_meta(rec.meta), "source_recording": rec.id, "robot": tree.name,
            "retarget_status": res.status.astype(np.int8), "retarget_residual_m": residual}
    # palm: fingertips scaled robot / human per finger; displacement: links human / robot per chain
    scale_key = "tip_scale_robot_over_human" if mapping == "palm" else "link_scale_human_over_robot"
    if factors is not None:
        meta[scale_key] = {k: round(v, 6) for k, v in factors.items()}
    out = Recording(id=rec.id, joint_names=tuple(names), time=rec.time, values=values,
                    units=Units.RAD, meta=meta)
    step, _ = max_step(res.motors)
    stats = {
        "n_frames": int(n), "n_converged": int(res.converged.sum()),
        "n_invalid": int((res.status == ClikStatus.INVALID_TARGET).sum()),
        "n_limit_frames": int((res.n_limit_hits > 0).sum()),
        # per motor: frames on a bound (which joints the limit frames come from)
        "limit_frames_by_motor": {name: int(c) for name, c in
                                  zip(tree.motor_names, res.at_limit.sum(axis=0), strict=True)},
        "residual_mm": summary_stats(residual.ravel() * 1e3),
        "max_step_rad": step, "n_continued": n_cont,
        "iterations_mean": float(res.iterations.mean()) if n else 0.0,
        scale_key: factors, "mapping": mapping,
    }
    open_x = x[reference] if np.all(np.isfinite(x[reference])) else np.nanmedian(x, axis=0)
    disp = np.nansum(np.linalg.norm(x - open_x[None], axis=2), axis=1)
    fr = int(np.nanargmax(disp)) if np.any(np.isfinite(disp)) else reference
    q_ref = tree.joints_from_motors(target.reference_motors[None])
    q_f = np.where(np.isfinite(res.joints[fr]), res.joints[fr], q_ref[0])[None]
    frame = {"points": np.vstack([tree.joint_pivots(q_f)[0], tree.fk(q_f)[0]]),
             "parents": _draw_parents(tree), "targets": goal[fr], "reached": tree.fk(q_f)[0][tips],
             "fingers": np.array(target.fingers), "frame": np.array(fr), "recording": np.array(rec.id)}
    return out, stats, frame


def _draw_parents(tree: KinematicTree) -> np.ndarray:
    """For the points (pivots, then tips) of :func:`retarget_hand`'s frame: the point each links to."""
    par = np.array(tree.parents, dtype=np.intp)
    tips = np.array(tree.tip_parents, dtype=np.intp)
    return np.concatenate([par, tips])


# -------------------------------------------------------------------------------------- arm

_SIDES = {"right": "Right", "left": "Left"}


def _reference_orientation(rec: Recording, reference: str, names: list[str], src: str) -> np.ndarray:
    """Segment quaternions (n_segments, 4) of the reference pose."""
    if reference == "first_frame":
        return np.asarray(rec.meta["segment_orientation"][0], dtype=np.float64)
    kinds = [str(k) for k in rec.meta.get("calibration_frames", [])]
    if reference not in kinds:
        raise RetargetError(f"{src}: expected a calibration pose {reference!r}, got "
                            f"{kinds or 'none'}; set retarget.reference to one of them or 'first_frame'")
    return np.asarray(rec.meta["calibration_orientation"][kinds.index(reference)], dtype=np.float64)


def _elbow_angle(rec: Recording, segs: tuple[int, int, int], src: str) -> np.ndarray:
    """Seed 004 eq. (9) from the segment origins: shoulder -> elbow and elbow -> wrist."""
    pos = rec.meta.get("segment_position")
    if pos is None:
        raise RetargetError(f"{src}: expected segment positions for the elbow angle (eq. 9), got none")
    p = np.asarray(pos, dtype=np.float64)
    u, f, h = segs
    return angle_between(p[:, f] - p[:, u], p[:, h] - p[:, f])


def retarget_arm(rec: Recording, target: ArmTarget, *, side: str = "right", reference: str = "tpose",
                 tol_rad: float = 1e-4, max_iter: int = 200, max_step_rad: float = 0.2
                 ) -> tuple[Recording, dict[str, Any], dict[str, np.ndarray]]:
    """Robot arm joints from one MVNX recording (seed 004, 2.4; see the module docstring).

    The frames are solved in time order, each from the previous frame's solution
    (:func:`solve_arm` with the sequential warm start); the twin branch of every frame is
    then chosen over the whole recording for the least total excess of the steps over
    ``max_step_rad`` (:func:`~synpipe.robots.clik.arm_branches`), and every step that still
    does is flagged with what forces it (:func:`~synpipe.robots.clik.arm_steps`: the human
    motion itself, a singularity, a joint limit).  :func:`retarget_arms` does the same for
    several recordings in shared batches.

    Returns
    -------
    recording, stats, frame
        As :func:`retarget_hand`: joints (rad) with ``meta`` ``retarget_status``,
        ``retarget_error_rad`` (n_frames, 3: upper arm, hand, elbow), ``retarget_step_rad``
        (n_frames: the largest joint change from the previous frame, NaN for the first),
        ``retarget_step_flag`` (int8 0/1, n_frames: that step exceeds ``max_step_rad``) and
        ``retarget_step_reason`` (int8, n_frames: :class:`~synpipe.robots.clik.StepReason`);
        stats with the orientation and elbow errors in degrees, ``max_step_rad`` (the largest
        joint change between consecutive frames, over joints and frames), ``n_step_flagged``
        and ``step_flag_reasons`` (flagged steps per reason); the frame of the largest elbow
        angle.
    """
    out = retarget_arms([rec], target, side=side, reference=reference, tol_rad=tol_rad,
                        max_iter=max_iter, max_step_rad=max_step_rad)[0]
    if isinstance(out, RetargetError):
        raise out
    return out


def retarget_arms(recs: Sequence[Recording], target: ArmTarget, *, side: str = "right",
                  reference: str = "tpose", tol_rad: float = 1e-4, max_iter: int = 200,
                  max_step_rad: float = 0.2
                  ) -> list[tuple[Recording, dict[str, Any], dict[str, np.ndarray]] | RetargetError]:
    """:func:`retarget_arm` of every recording, their frames solved in shared batches
    (:func:`~synpipe.robots.clik.solve_arm_trajectories`: time step by time step across the
    recordings).  Each entry is that recording's result, the same as it gets alone, or the
    :class:`RetargetError` that stopped it (the others go on)."""
    tree = target.tree
    q0 = target.start_joints(side)
    out: list[Any] = [None] * len(recs)
    problems: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = []
    for i, rec in enumerate(recs):
        try:
            problems.append((i, *_arm_targets(rec, target, side, reference)))
        except RetargetError as exc:
            out[i] = exc
    results = solve_arm_trajectories(
        tree, [p[1:] for p in problems], initial=q0, elbow_joint=target.elbow_joint,
        elbow_sign=target.elbow_sign(side), tol=tol_rad, max_iter=max_iter, twins=target.twins)
    for (i, R_u, R_h, elbow), res in zip(problems, results, strict=True):
        out[i] = _arm_result(recs[i], target, res, R_u, R_h, elbow, side=side, max_step_rad=max_step_rad)
    return out


def _arm_targets(rec: Recording, target: ArmTarget, side: str, reference: str
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The upper-arm and hand orientation targets and the elbow angle of one MVNX recording."""
    src = str(rec.meta.get("source_file", rec.id))
    if side not in _SIDES:
        raise RetargetError(f"{src}: expected side 'right' or 'left', got {side!r}")
    if "segment_orientation" not in rec.meta or "segment_names" not in rec.meta:
        raise RetargetError(f"{src}: expected an MVNX recording with segment orientations, got "
                            f"{rec.meta.get('source_format', 'a recording')} without them")
    names = [str(s) for s in rec.meta["segment_names"]]
    segs = [f"{_SIDES[side]}{s}" for s in ("UpperArm", "ForeArm", "Hand")]
    missing = [s for s in segs if s not in names]
    if missing:
        raise RetargetError(f"{src}: expected segments {segs}, got no {missing}")
    quat = np.asarray(rec.meta["segment_orientation"], dtype=np.float64)
    k_u, k_f, k_h = (names.index(s) for s in segs)
    ref = _reference_orientation(rec, reference, names, src)
    tree = target.tree
    q_t = target.tpose_joints(side)
    poses = tree.fk_poses(q_t[None])[0]
    B = np.asarray(target.base_in_world[side], dtype=np.float64)
    R_ref = matrix_from_quaternion(ref[[k_u, k_h]])
    # offsets that put each link at its T-pose orientation in the human T-pose:
    # B R_seg(T) O = R_link(q_T)
    up_off = R_ref[0].T @ B.T @ poses[tree.tip_index("upper_arm"), :3, :3]
    hand_off = R_ref[1].T @ B.T @ poses[tree.tip_index("flange"), :3, :3]
    R_u, R_h, _ = arm_targets_from_quaternions(quat[:, k_u], quat[:, k_f], quat[:, k_h], base=B,
                                               upper_offset=up_off, hand_offset=hand_off)
    return R_u, R_h, _elbow_angle(rec, (k_u, k_f, k_h), src)


def _arm_result(rec: Recording, target: ArmTarget, res: ArmResult, R_u: np.ndarray, R_h: np.ndarray,
                elbow: np.ndarray, *, side: str, max_step_rad: float
                ) -> tuple[Recording, dict[str, Any], dict[str, np.ndarray]]:
    """The branch choice over the recording, the step check, the recording and its stats."""
    tree = target.tree
    q0 = target.start_joints(side)
    joints = arm_branches(res.joints, target.twins, tree.lower, tree.upper, start=q0, max_step=max_step_rad)
    steps = arm_steps(joints, R_u, R_h, elbow, twins=target.twins, lower=tree.lower, upper=tree.upper,
                      max_step=max_step_rad)
    err = np.stack([res.upper_error, res.hand_error, res.elbow_error], axis=1)
    meta = {**_scalar_meta(rec.meta), "source_recording": rec.id, "robot": tree.name, "side": side,
            "retarget_status": res.status.astype(np.int8), "retarget_error_rad": err,
            "retarget_step_rad": steps.step, "retarget_step_flag": steps.flag.astype(np.int8),
            "retarget_step_reason": steps.reason}
    out = Recording(id=rec.id, joint_names=tuple(tree.joint_names), time=rec.time, values=joints,
                    units=Units.RAD, meta=meta)
    n = rec.n_frames
    stats = {
        "n_frames": int(n), "n_converged": int(res.converged.sum()),
        "n_invalid": int((res.status == ClikStatus.INVALID_TARGET).sum()),
        "n_limit_frames": int(res.at_limit.any(axis=1).sum()),
        "upper_error_deg": summary_stats(np.rad2deg(res.upper_error)),
        "hand_error_deg": summary_stats(np.rad2deg(res.hand_error)),
        "elbow_error_deg": summary_stats(np.rad2deg(np.abs(res.elbow_error))),
        "iterations_mean": float(res.iterations.mean()) if n else 0.0,
        "max_step_rad": steps.largest, "n_step_flagged": int(steps.flag.sum()),
        "step_flag_reasons": steps.counts(),
    }
    f = int(np.nanargmax(elbow)) if np.any(np.isfinite(elbow)) else 0
    q_f = np.where(np.isfinite(joints[f]), joints[f], q0)[None]
    frame = {"points": np.vstack([tree.joint_pivots(q_f)[0], tree.fk(q_f)[0]]),
             "parents": _draw_parents(tree), "targets": np.zeros((0, 3)), "reached": tree.fk(q_f)[0],
             "frame": np.array(f), "recording": np.array(rec.id)}
    return out, stats, frame


def load_subjects(path: Path | None) -> dict[str, Any]:
    """The subject table (YAML mapping subject -> sizes), ``{}`` without one."""
    if path is None:
        return {}
    import yaml

    try:
        data = yaml.safe_load(Path(path).read_text())
    except OSError as exc:
        raise ConfigError(f"{path}: expected a readable subject table, got {exc.strerror}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f":line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or exc
        raise ConfigError(f"{path}{where}: expected YAML, got {problem}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping subject -> sizes, got {type(data).__name__}")
    return {str(k): v for k, v in data.items()}
