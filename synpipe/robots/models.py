"""Built-in robot targets, each with its source beside it.

- :func:`ub_hand_iv`: seed 003 (Palli et al.), Table 1, exactly as printed, and the passive
  tendon of section 2.2 (20 joints, 15 independent angles).
- :func:`schunk_svh`, :func:`shadow_hand`, :func:`allegro_hand`: the whole URDFs of
  ``shared/data/real/reference/robot_hands`` (:data:`ROBOT_HANDS`, read at run time by
  :func:`synpipe.robots.urdf.read_urdf`, never copied here); the SVH's coupling either the
  URDF's mimic multipliers or seed 004 eq. (1) ``S_m`` (20 joints, 9 motors).
  :func:`svh_coupling_differences` reports where the two disagree.
- :func:`graspit_hand`: GraspIt! ``HumanHand20DOF.xml`` and ``ShadowHand.xml`` (GPL-3.0), read
  at run time; DH in mm and degrees there, m and rad here.
- :func:`kuka_lwr4p`: KUKA LWR 4+, standard DH as published (see the function).

Only the readers here touch files (the XML and URDF references); everything else is pure.
"""

from __future__ import annotations

import dataclasses
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from synpipe.errors import ConfigError, FormatError
from synpipe.fsutil import reference_dir
from synpipe.robots.tree import (
    Coupling,
    DHChain,
    DHLink,
    KinematicTree,
    tree_from_dh,
)
from synpipe.robots.urdf import UrdfModel, read_urdf

__all__ = [
    "CouplingDifference",
    "ROBOT_HANDS",
    "ReferenceDataMissing",
    "RobotHand",
    "SVH_EQ1_JOINTS",
    "SVH_EQ1_MOTORS",
    "SVH_EQ1_S",
    "SVH_EQ1_TO_URDF",
    "UB_HAND_IV_ASSUMPTIONS",
    "UB_HAND_IV_TABLE1",
    "allegro_hand",
    "default_reference_dir",
    "graspit_hand",
    "kuka_lwr4p",
    "robot_hand",
    "schunk_svh",
    "shadow_hand",
    "svh_coupling_differences",
    "ub_hand_iv",
]


#: The reference files the models here read at run time (relative to
#: :func:`default_reference_dir`): part of the code key of every stage that imports this
#: module (:mod:`synpipe.engine.codehash`), so a changed file reruns what was made from it.
__reference_files__ = (
    "robot_hands/schunk_svh/schunk_svh_hand_right.urdf",
    "robot_hands/shadow/shadow_hand_right.urdf",
    "robot_hands/allegro/allegro_hand_right.urdf",
    "graspit/HumanHand/HumanHand20DOF.xml",
    "graspit/ShadowHand/ShadowHand.xml",
)


class ReferenceDataMissing(ConfigError):
    """A model that is read from ``shared/data/real/reference`` cannot find its file."""


def default_reference_dir() -> Path:
    """``<checkout>/../shared/data/real/reference``: where the GPL reference files live."""
    return reference_dir()


def _reference_file(reference_dir: Path | str | None, relative: str) -> Path:
    root = Path(reference_dir) if reference_dir is not None else default_reference_dir()
    path = root / relative
    if not path.is_file():
        raise ReferenceDataMissing(f"{path}: expected the reference file {relative} under {root} "
                                   f"(shared/data/real/reference), got no such file")
    return path


# =============================================================================================
# UB Hand IV — seed 003, Palli, Ficuciello, Scarcia, Melchiorri, Siciliano, "Experimental
# Evaluation of Synergy-Based In-Hand Manipulation", Table 1 "Denavit-Hartenberg parameters
# of the UB Hand IV".  Columns as printed: d [mm], theta (offset, deg), a [mm], alpha [deg].

UB_HAND_IV_TABLE1: dict[str, tuple[tuple[float, float, float, float], ...]] = {
    #            d [mm]  theta off [deg]  a [mm]  alpha [deg]
    "thumb": ((-42.5, 85.0, 18.0, -90.0),     # theta_1 + 85
              (-1.65, -80.0, 24.57, 70.32),   # theta_2 - 80
              (4.89, 10.62, 30.0, 0.0),       # theta_3 + 10.62
              (0.0, -3.61, 30.0, 0.0)),       # theta_4 - 3.61
    "index": ((-2.91, 0.0, 18.0, 90.0),
              (0.0, -20.0, 38.0, 0.0),        # theta_2 - 20
              (0.0, 0.0, 28.0, 0.0),
              (0.0, 0.0, 28.5, 0.0)),
    "middle": ((-4.91, 0.0, 18.0, 90.0),
               (0.0, 0.0, 40.0, 0.0),
               (0.0, 0.0, 28.0, 0.0),
               (0.0, 0.0, 28.5, 0.0)),
    "ring": ((-1.93, 0.0, 18.0, 90.0),
             (0.0, -5.0, 38.0, 0.0),          # theta_2 - 5
             (0.0, 0.0, 28.0, 0.0),
             (0.0, 0.0, 28.5, 0.0)),
    "little": ((4.24, 0.0, 18.0, 90.0),
               (0.0, 15.0, 35.0, 0.0),        # theta_2 + 15
               (0.0, 0.0, 28.0, 0.0),
               (0.0, 0.0, 28.5, 0.0)),
}

# Joint limits are NOT in seed 003.  These ranges (deg) are an assumption, wide enough for the
# grasps of the paper, so that CLIK has a box to stay in; pass ``limits_deg`` to override.
_UB_ASSUMED_LIMITS_DEG = {
    "thumb": ((-30.0, 60.0), (-45.0, 45.0), (-10.0, 90.0), (-10.0, 90.0)),
    "long": ((-20.0, 20.0), (-10.0, 90.0), (-10.0, 90.0), (-10.0, 90.0)),
}


#: What the UB Hand IV model assumes where seed 003 prints nothing, each with its source; a
#: result on this hand rests on these (the retarget stage reports them beside its numbers).
UB_HAND_IV_ASSUMPTIONS = (
    "joint limits: not printed in seed 003; assumed thumb (-30, 60) (-45, 45) (-10, 90) (-10, 90) deg, "
    "long fingers (-20, 20) (-10, 90) (-10, 90) (-10, 90) deg (wide enough for the grasps of its "
    "Table 2, whose zero offset and synergy ranges stay inside)",
    "palm-to-finger transforms: not printed in seed 003 and not found in the UB Hand IV publications "
    "available here; bases='anthropomorphic' (default) spreads the long fingers' bases across the palm "
    "like the MCP joints of synpipe's human hand model (core.hand_model, Buchholz et al. 1992 "
    "ratios), scaled by the UB Hand IV's middle finger over the model's and placed relative to the "
    "middle finger at the table's palm origin, without rotation; the thumb keeps the table's own "
    "placement (identity base); bases='identity': every chain at the palm origin",
    "passive tendon: distal = tendon_ratio x medial joint, ratio 1 (not printed)",
)


def _ub_anthropomorphic_bases() -> dict[str, np.ndarray]:
    """Long-finger bases of :data:`UB_HAND_IV_ASSUMPTIONS`: human MCPs, scaled, about the middle."""
    from synpipe.core.hand_model import FINGER_BASES_M, FINGER_SEGMENTS_M

    ub_middle = sum(row[2] for row in UB_HAND_IV_TABLE1["middle"][1:]) * 1e-3  # a of links 2-4
    scale = ub_middle / float(sum(FINGER_SEGMENTS_M["middle"]))
    # human palm frame (x distal, y thumb side, z dorsal) -> the table's frame (x distal, y
    # thumb side, z palmar): the reflection of the declared palm axes of the retarget target
    A = np.diag([1.0, 1.0, -1.0])
    order = ("thumb", "index", "middle", "ring", "little")
    b = {f: np.asarray(FINGER_BASES_M[k], dtype=np.float64) for k, f in enumerate(order)}
    out = {}
    for f in ("index", "ring", "little"):
        T = np.eye(4)
        T[:3, 3] = A @ ((b[f] - b["middle"]) * scale)
        out[f] = T
    return out


def ub_hand_iv(*, coupled: bool = True, tendon_ratio: float = 1.0,
               limits_deg: dict[str, tuple[tuple[float, float], ...]] | None = None,
               bases: dict[str, np.ndarray] | str | None = "anthropomorphic") -> KinematicTree:
    """The UB Hand IV of seed 003, Table 1 (offsets included) and the section 2.2 tendon.

    Seed 003, 2.2: "an internal non-actuated (passive) tendon has been introduced to couple
    the movements of the last two joints of each finger, i.e. the medial and the distal
    joint.  Hence, only three angles are considered for [each long finger] ... About the
    thumb, the angles are: the base (proximal) angle, the adduction/abduction angle and the
    medial angle.  Therefore, a total amount of h = 15 joint angles".

    Ambiguities of the table, resolved as stated:

    - The coupling ratio of the passive tendon is not printed: ``q_distal = tendon_ratio *
      q_medial`` with ``tendon_ratio = 1`` by default.  "Each finger" is read as including
      the thumb (its links 3 and 4), which is what gives 15 = 5 x 3.
    - The theta column has no unit; the offsets are read as degrees like alpha.
    - No joint limits are printed: assumed ranges, see ``_UB_ASSUMED_LIMITS_DEG``.
    - No palm-to-finger base transforms are printed: ``bases="anthropomorphic"`` (default)
      places the long fingers as :data:`UB_HAND_IV_ASSUMPTIONS` says, ``"identity"`` starts
      every chain at the common palm origin (the fingers then differ only by link 1's d, along
      their own base z), or pass chain name -> 4x4 (m).
    - The fingertip is taken as the origin of the last DH frame (the end of link 4's a).

    Parameters
    ----------
    coupled : bool
        With the tendon (15 motors) or with all 20 joints independent.
    tendon_ratio : float
        Distal over medial joint angle.
    limits_deg : mapping chain -> 4 (lower, upper) pairs in degrees, optional
    bases : "anthropomorphic", "identity" or mapping chain -> ndarray (4, 4)

    Returns
    -------
    KinematicTree
        Chains and tips ``thumb, index, middle, ring, little``; joints ``<chain>_1 .. _4``.
    """
    limits = dict(limits_deg or {})
    if isinstance(bases, str):
        if bases not in ("anthropomorphic", "identity"):
            raise ConfigError(f"ub_hand_iv: expected bases 'anthropomorphic', 'identity' or a mapping, "
                              f"got {bases!r}")
        bases = _ub_anthropomorphic_bases() if bases == "anthropomorphic" else None
    chains = []
    for name, rows in UB_HAND_IV_TABLE1.items():
        lim = limits.get(name, _UB_ASSUMED_LIMITS_DEG["thumb" if name == "thumb" else "long"])
        links = tuple(DHLink.from_mm_deg(d, th, a, al, lo, hi)
                      for (d, th, a, al), (lo, hi) in zip(rows, lim, strict=True))
        base = np.eye(4) if bases is None or name not in bases else np.asarray(bases[name], dtype=np.float64)
        chains.append(DHChain(name=name, links=links, base=base))
    tree = tree_from_dh(chains, name="ub_hand_iv",
                        source="seed 003 (Palli et al.), Table 1 and section 2.2")
    if not coupled:
        return tree
    # columns: per finger 3 independent angles (joints 1, 2, 3); joint 4 = ratio * joint 3
    motors = []
    S = np.zeros((tree.n_joints, 15))
    for f, name in enumerate(UB_HAND_IV_TABLE1):
        for k in range(3):
            S[4 * f + k, 3 * f + k] = 1.0
            motors.append(f"{name}_{k + 1}")
        S[4 * f + 3, 3 * f + 2] = tendon_ratio
    return tree.with_coupling(Coupling(S=S, motor_names=tuple(motors)))


# =============================================================================================
# Schunk SVH (S5FH) — seed 004 (Ficuciello et al., "Human Cognition-Inspired Robotic
# Grasping"), section 2.1.1, eq. (1): q = S_m m + q0, the 20 joints in this order and 9
# motor columns (the printed motor vector lists m_0..m_9, ten names for nine columns).

SVH_EQ1_JOINTS: tuple[str, ...] = (
    "q_t_o", "q_t_cm", "q_t_mcp", "q_t_dip", "q_i_s", "q_i_mcp", "q_i_pip", "q_i_dip",
    "q_m_mcp", "q_m_pip", "q_m_dip", "q_p_o", "q_r_s", "q_r_mcp", "q_r_pip", "q_r_dip",
    "q_l_s", "q_l_mcp", "q_l_pip", "q_l_dip")
SVH_EQ1_MOTORS: tuple[str, ...] = tuple(f"m{k}" for k in range(9))
_EQ1_ENTRIES = {  # row -> (column, value), each row of eq. (1) has exactly one non-zero
    "q_t_o": (0, 0.5), "q_t_cm": (1, 0.29), "q_t_mcp": (1, 0.29), "q_t_dip": (1, 0.42),
    "q_i_s": (8, 0.25), "q_i_mcp": (2, 1.0), "q_i_pip": (3, 0.49), "q_i_dip": (3, 0.51),
    "q_m_mcp": (4, 1.0), "q_m_pip": (5, 0.49), "q_m_dip": (5, 0.51), "q_p_o": (0, 0.5),
    "q_r_s": (8, 0.25), "q_r_mcp": (6, 0.26), "q_r_pip": (6, 0.36), "q_r_dip": (6, 0.38),
    "q_l_s": (8, 0.5), "q_l_mcp": (7, 0.26), "q_l_pip": (7, 0.36), "q_l_dip": (7, 0.38),
}
SVH_EQ1_S = np.zeros((20, 9))
for _row, (_col, _val) in _EQ1_ENTRIES.items():
    SVH_EQ1_S[SVH_EQ1_JOINTS.index(_row), _col] = _val
SVH_EQ1_S.flags.writeable = False

#: eq. (1) row -> joint of the SVH URDF.  q_p_o, the palm joint
# that eq. (1) drives like the thumb opposition (0.5 m0 both), is the URDF's j5 (a mimic of
# Thumb_Opposition with multiplier 1).
SVH_EQ1_TO_URDF: dict[str, str] = {row: "right_hand_" + joint for row, joint in {
    "q_t_o": "Thumb_Opposition", "q_t_cm": "Thumb_Flexion", "q_t_mcp": "j3", "q_t_dip": "j4",
    "q_i_s": "index_spread", "q_i_mcp": "Index_Finger_Proximal", "q_i_pip": "Index_Finger_Distal",
    "q_i_dip": "j14", "q_m_mcp": "Middle_Finger_Proximal", "q_m_pip": "Middle_Finger_Distal",
    "q_m_dip": "j15", "q_p_o": "j5", "q_r_s": "ring_spread", "q_r_mcp": "Ring_Finger",
    "q_r_pip": "j12", "q_r_dip": "j16", "q_l_s": "Finger_Spread", "q_l_mcp": "Pinky",
    "q_l_pip": "j13", "q_l_dip": "j17",
}.items()}
# motor column of eq. (1) -> the URDF's actuated joint that drives it
_SVH_MOTOR_JOINT = ("Thumb_Opposition", "Thumb_Flexion", "Index_Finger_Proximal",
                    "Index_Finger_Distal", "Middle_Finger_Proximal", "Middle_Finger_Distal",
                    "Ring_Finger", "Pinky", "Finger_Spread")
_SVH_PREFIX = "right_hand_"


@dataclass(frozen=True)
class RobotHand:
    """A built-in robot hand read from its URDF in ``reference/robot_hands`` (PROVENANCE 6d).

    ``tips`` maps the human finger that drives a robot tip to the URDF link of that tip; a hand
    with fewer fingers than the human leaves the others out (the Allegro has no little finger).
    """

    file: str
    palm_link: str
    tips: dict[str, str]
    licence: str


#: The URDF hands of ``shared/data/real/reference/robot_hands`` (dexsuite/dex-urdf; PROVENANCE
#: section 6d), read at run time, never copied (the SVH's is GPL-3.0).
ROBOT_HANDS: dict[str, RobotHand] = {
    # rooted at the file's root link: the fingers hang from its fixed children (no link is named
    # palm)
    "schunk_svh": RobotHand("robot_hands/schunk_svh/schunk_svh_hand_right.urdf", "base_link",
                            {"thumb": "thtip", "index": "fftip", "middle": "mftip", "ring": "rftip",
                             "little": "lftip"}, "GPL-3.0"),
    # rooted at the palm: WRJ2/WRJ1 (the wrist) move no fingertip in the palm frame
    "shadow_hand": RobotHand("robot_hands/shadow/shadow_hand_right.urdf", "palm",
                             {"thumb": "thtip", "index": "fftip", "middle": "mftip", "ring": "rftip",
                              "little": "lftip"}, "Apache-2.0"),
    # four fingers: 0-3 index, 4-7 middle, 8-11 ring, 12-15 thumb (SimLab's numbering); they
    # attach to base_link (its link "palm" is a fixed child of it, carrying no finger)
    "allegro_hand": RobotHand("robot_hands/allegro/allegro_hand_right.urdf", "base_link",
                              {"thumb": "link_15.0_tip", "index": "link_3.0_tip",
                               "middle": "link_7.0_tip", "ring": "link_11.0_tip"}, "BSD-style"),
}


def robot_hand(which: str, *, reference_dir: Path | str | None = None) -> UrdfModel:
    """The built-in hand ``which`` (:data:`ROBOT_HANDS`) read from its URDF, tips named by finger."""
    spec = ROBOT_HANDS[which]
    path = _reference_file(reference_dir, spec.file)
    return read_urdf(path, root_link=spec.palm_link, tips=spec.tips, name=which)


def schunk_svh(*, coupling: str = "urdf", reference_dir: Path | str | None = None) -> KinematicTree:
    """Schunk SVH (S5FH) from its whole URDF: 20 revolute joints, 9 motors, tips named by finger.

    Geometry, axes, limits and the palm-to-finger fixed transforms come from
    ``robot_hands/schunk_svh/schunk_svh_hand_right.urdf`` (GPL-3.0, read at run time).

    Parameters
    ----------
    coupling : {"urdf", "eq1"}
        ``"urdf"``: the URDF's ``<mimic>`` multipliers; the motors are its 9 actuated joints
        (rad).  ``"eq1"``: ``S_m`` of seed 004 eq. (1) over the same 20 joints (motor units
        of the paper; motor limits from the joint limits);
        :func:`svh_coupling_differences` lists where the two disagree.
    reference_dir : path, optional
        Defaults to :func:`default_reference_dir`.
    """
    if coupling not in ("urdf", "eq1"):
        raise ConfigError(f"schunk_svh: expected coupling 'urdf' or 'eq1', got {coupling!r}")
    tree = robot_hand("schunk_svh", reference_dir=reference_dir).tree
    if coupling == "urdf":
        return tree
    order = list(tree.joint_names)
    S = np.zeros((tree.n_joints, 9))
    for r, eq_name in enumerate(SVH_EQ1_JOINTS):
        S[order.index(SVH_EQ1_TO_URDF[eq_name])] = SVH_EQ1_S[r]
    # the URDF's own motor limits are in joint units; eq. (1)'s motors get theirs from the joints
    plain = dataclasses.replace(tree, S=np.eye(tree.n_joints), q0=np.zeros(tree.n_joints),
                                motor_names=tree.joint_names, motor_lower=tree.lower,
                                motor_upper=tree.upper)
    out = plain.with_coupling(Coupling(S=S, motor_names=SVH_EQ1_MOTORS))
    return dataclasses.replace(out, name="schunk_svh_eq1", source=f"{tree.source}; coupling seed 004 eq. (1)")


def shadow_hand(*, reference_dir: Path | str | None = None) -> KinematicTree:
    """Shadow Dexterous Hand (E3M5) from its URDF (Apache-2.0), rooted at the palm: 22 joints.

    The file has 24 actuated joints; the two wrist joints sit above the palm and do not move
    the fingertips in the palm frame.  The URDF has no ``<mimic>``: the real hand's coupled
    distal joints (J1 follows J2) are independent here, as in the file.
    """
    return robot_hand("shadow_hand", reference_dir=reference_dir).tree


def allegro_hand(*, reference_dir: Path | str | None = None) -> KinematicTree:
    """Allegro Hand (right, SimLab) from its URDF: 16 joints, four fingers (no little finger)."""
    return robot_hand("allegro_hand", reference_dir=reference_dir).tree


@dataclass(frozen=True)
class CouplingDifference:
    """One disagreement between seed 004 eq. (1) and the SVH URDF's mimic multipliers.

    Ratios are normalised so that each motor's reference joint (the URDF's actuated joint for
    that motor) is 1; eq. (1)'s motor units and the URDF's (rad of that joint) then agree.
    ``kind`` is ``"ratio"`` (the joint's multiple of its motor's reference joint differs) or
    ``"other_motor"`` (the URDF couples the joint to another actuated joint, or to none).
    """

    joint: str
    urdf_joint: str
    motor: str
    kind: str
    eq1: float
    urdf: float

    @property
    def relative(self) -> float:
        """``urdf / eq1 - 1`` (NaN where undefined)."""
        return self.urdf / self.eq1 - 1.0 if self.eq1 else float("nan")


def svh_coupling_differences(*, rtol: float = 1e-3, reference_dir: Path | str | None = None
                             ) -> list[CouplingDifference]:
    """Where seed 004 eq. (1) and the SVH URDF's ``<mimic>`` couplings disagree, as data.

    Each eq. (1) entry ``S[j, k]`` is divided by the entry of motor ``k``'s reference joint,
    giving the joint's multiple of the reference joint; the URDF gives the same as its mimic
    multiplier (1 for the actuated joint itself).  A difference above ``rtol`` (relative) is
    reported.
    """
    tree = schunk_svh(coupling="urdf", reference_dir=reference_dir)
    order = list(tree.joint_names)
    motors = list(tree.motor_names)
    out: list[CouplingDifference] = []
    for k, ref_joint in enumerate(_SVH_MOTOR_JOINT):
        ref_row = next(r for r, n in enumerate(SVH_EQ1_JOINTS)
                       if SVH_EQ1_TO_URDF[n] == _SVH_PREFIX + ref_joint)
        ref = SVH_EQ1_S[ref_row, k]
        col = motors.index(_SVH_PREFIX + ref_joint)
        for r, eq_name in enumerate(SVH_EQ1_JOINTS):
            s = SVH_EQ1_S[r, k]
            if s == 0:
                continue
            js = SVH_EQ1_TO_URDF[eq_name]
            ratio = float(s / ref)
            row = tree.S[order.index(js)]
            if row[col] == 0 or np.count_nonzero(row) != 1:
                out.append(CouplingDifference(eq_name, js, SVH_EQ1_MOTORS[k], "other_motor", ratio,
                                              float("nan")))
                continue
            jr = float(row[col])
            if abs(jr / ratio - 1.0) > rtol:
                out.append(CouplingDifference(eq_name, js, SVH_EQ1_MOTORS[k], "ratio", ratio, jr))
    return out


# =============================================================================================
# GraspIt! hands — graspit-simulator/graspit models/robots (GPL-3.0), read at run time.
# Conventions taken from GraspIt's sources (read, not copied): DH is Rz(theta) Tz(d) Tx(a)
# Rx(alpha) (``DHTransform``); a chain's <transform> composes its children in document
# order, T = E1 E2 ... En in column-vector form (``getTransform``: ``total = new * total``
# with row vectors); <rotationMatrix> lists the 9 numbers that GraspIt transposes from
# column-major storage, i.e. the columns of the column-vector rotation one after another.

_THETA = re.compile(r"^\s*d(\d+)\s*(?:([*+-])\s*([-+]?[0-9.eE+-]+))?\s*$")

GRASPIT_FILES = {"human20": "graspit/HumanHand/HumanHand20DOF.xml",
                 "shadow": "graspit/ShadowHand/ShadowHand.xml"}
_GRASPIT_TIPS = {"human20": ("index", "middle", "ring", "little", "thumb"),
                 "shadow": ("little", "ring", "middle", "index", "thumb")}


def _graspit_transform(el: ET.Element | None, where: str) -> np.ndarray:
    T = np.eye(4)
    if el is None:
        return T
    for child in el:
        vals = (child.text or "").split()
        try:
            nums = [float(v) for v in vals[:-1]] if child.tag == "rotation" else [float(v) for v in vals]
        except ValueError:
            raise FormatError(f"{where}: <{child.tag}>: expected numbers, got {child.text!r}") from None
        E = np.eye(4)
        if child.tag == "translation" and len(nums) == 3:
            E[:3, 3] = np.asarray(nums) * 1e-3  # mm -> m
        elif child.tag == "rotation" and len(vals) == 2 and vals[1] in ("x", "y", "z"):
            a = np.deg2rad(nums[0])
            c, s = np.cos(a), np.sin(a)
            i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[vals[1]]
            E[i, i], E[i, j], E[j, i], E[j, j] = c, -s, s, c
        elif child.tag == "rotationMatrix" and len(nums) == 9:
            E[:3, :3] = np.asarray(nums).reshape(3, 3).T
        else:
            raise FormatError(f"{where}: <{child.tag}>: expected translation (3 numbers), rotation "
                              f"(angle and x/y/z) or rotationMatrix (9 numbers), got {child.text!r}")
        T = T @ E
    return T


def _text(el: ET.Element, tag: str, where: str) -> str:
    sub = el.find(tag)
    if sub is None or sub.text is None:
        raise FormatError(f"{where}: expected a <{tag}> element, got none")
    return sub.text.strip()


def _num(el: ET.Element, tag: str, where: str) -> float:
    text = _text(el, tag, where)
    try:
        return float(text)
    except ValueError:
        raise FormatError(f"{where}: <{tag}>: expected a number, got {text!r}") from None


def graspit_hand(which: str = "human20", *, reference_dir: Path | str | None = None) -> KinematicTree:
    """A GraspIt! hand read from its robot XML at run time (GPL-3.0 data, never copied here).

    ``which="human20"``: ``HumanHand/HumanHand20DOF.xml`` (5 chains x 4 joints, 20 DOFs).
    ``which="shadow"``: ``ShadowHand/ShadowHand.xml`` (chains of 5, 5, 4, 4, 6 joints, 20 DOFs;
    the distal joints are coupled, e.g. ``theta = d3*0.8``).

    The file's DH lengths are mm and angles degrees (converted here).  A joint's
    ``<theta>dK</theta>`` makes it follow DOF ``K``; ``dK+c`` / ``dK-c`` add a constant
    theta offset ``c`` (deg); ``dK*c`` couples it, ``q = c * dof_K``.  The DOFs are the motors,
    so ``S`` is (n_joints, 20).  ``minValue``/``maxValue`` (deg) limit the joint value ``q``
    (offset excluded); motor limits follow (see :meth:`KinematicTree.with_coupling`).  The
    tip of each chain is its last DH frame (GraspIt puts fingertip geometry in link files,
    which are not read).

    Raises
    ------
    ReferenceDataMissing
        When the file (``shared/data/real/reference``) is absent.
    """
    if which not in GRASPIT_FILES:
        raise ConfigError(f"graspit_hand: expected one of {sorted(GRASPIT_FILES)}, got {which!r}")
    path = _reference_file(reference_dir, GRASPIT_FILES[which])
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise FormatError(f"{path}: expected GraspIt robot XML, got {exc}") from None
    n_dof = len(root.findall("dof"))
    chain_els = root.findall("chain")
    names = _GRASPIT_TIPS[which]
    if len(chain_els) != len(names):
        raise FormatError(f"{path}: expected {len(names)} <chain> elements, got {len(chain_els)}")
    chains: list[DHChain] = []
    entries: list[tuple[int, float]] = []
    for c, (cel, cname) in enumerate(zip(chain_els, names, strict=True)):
        where = f"{path}: chain {c}"
        base = _graspit_transform(cel.find("transform"), where)
        links = []
        for i, jel in enumerate(cel.findall("joint")):
            jw = f"{where} joint {i}"
            if jel.get("type", "Revolute") != "Revolute":
                raise FormatError(f"{jw}: expected a Revolute joint, got {jel.get('type')!r}")
            theta = _text(jel, "theta", jw)
            mo = _THETA.match(theta)
            if mo is None:
                raise FormatError(f"{jw}: expected theta 'dK', 'dK+c', 'dK-c' or 'dK*c', got {theta!r}")
            dof = int(mo.group(1))
            if dof >= n_dof:
                raise FormatError(f"{jw}: expected a DOF index below {n_dof}, got d{dof}")
            op, val = mo.group(2), float(mo.group(3)) if mo.group(3) else 0.0
            offset = val if op == "+" else -val if op == "-" else 0.0
            mult = val if op == "*" else 1.0
            links.append(DHLink.from_mm_deg(_num(jel, "d", jw), offset, _num(jel, "a", jw),
                                            _num(jel, "alpha", jw), _num(jel, "minValue", jw),
                                            _num(jel, "maxValue", jw), name=str(i + 1)))
            entries.append((dof, mult))
        chains.append(DHChain(name=cname, links=tuple(links), base=base))
    tree = tree_from_dh(chains, name=f"graspit_{which}", source=f"{path.name} (GraspIt!, GPL-3.0)")
    S = np.zeros((tree.n_joints, n_dof))
    for j, (dof, mult) in enumerate(entries):
        S[j, dof] = mult
    return tree.with_coupling(Coupling(S=S, motor_names=tuple(f"d{k}" for k in range(n_dof))))


# =============================================================================================
# KUKA LWR 4+

def kuka_lwr4p() -> KinematicTree:
    """KUKA LWR 4+ (7 DoF), standard DH, in m and rad.

    Source: the standard DH table of the LWR 4 in A. De Luca, "Robotics 1 - DH frames
    assignment for the KUKA LWR 4" (exercise, Sapienza Universita di Roma, DIAG,
    http://www.diag.uniroma1.it/~deluca/rob1_en/09_Exercise_DH_KukaLWR4.pdf; also cited by
    roboticstoolbox-python's ``models.DH.LWR4``): alpha = (pi/2, -pi/2, -pi/2, pi/2, pi/2,
    -pi/2, 0), a = 0, d3 = 0.4 m, d5 = 0.39 m, theta offsets 0.  The base-to-shoulder height
    d1 = 0.3105 m and the flange d7 = 0.078 m are the LWR 4+ dimensions of the KUKA
    specification (310.5 mm, 78 mm; KDL's ``KukaLWR_DHnew`` uses 0.31 m for the base).
    Joint limits: +-170 deg (A1, A3, A5, A7) and +-120 deg (A2, A4, A6), KUKA LWR 4+ spec.

    Two tips: ``upper_arm`` (frame 3, the elbow, for the first CLIK of seed 004 2.4) and
    ``flange`` (frame 7).
    """
    d = (0.3105, 0.0, 0.4, 0.0, 0.39, 0.0, 0.078)
    alpha = (np.pi / 2, -np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, 0.0)
    lim = np.deg2rad((170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 170.0))
    links = tuple(DHLink(d=d[i], theta_offset=0.0, a=0.0, alpha=alpha[i], lower=-lim[i], upper=lim[i],
                         name=f"a{i + 1}") for i in range(7))
    tree = tree_from_dh([DHChain(name="arm", links=links)], name="kuka_lwr4p",
                        source="De Luca, DH exercise KUKA LWR 4; KUKA LWR 4+ specification")
    # add the upper-arm tip at frame 3 (an extra tip on the same chain)
    return dataclasses.replace(
        tree, tip_names=("upper_arm", "flange"), tip_parents=np.array([2, 6]),
        tip_offsets=np.stack([np.eye(4), np.eye(4)]))
