"""Built-in robot targets, each with its source beside it.

- :func:`ub_hand_iv`: seed 003 (Palli et al.), Table 1, exactly as printed, and the passive
  tendon of section 2.2 (20 joints, 15 independent angles).
- :func:`schunk_svh`: geometry, limits and mimic couplings read at run time from
  ``shared/data/real/reference/schunk_svh/svh_joints_derived.json`` (GPL-derived data, never
  copied here); coupling either seed 004 eq. (1) ``S_m`` (20 joints, 9 motors) or the JSON's
  mimic multipliers.  :func:`svh_coupling_differences` reports where the two disagree.
- :func:`graspit_hand`: GraspIt! ``HumanHand20DOF.xml`` and ``ShadowHand.xml`` (GPL-3.0), read
  at run time; DH in mm and degrees there, m and rad here.
- :func:`kuka_lwr4p`: KUKA LWR 4+, standard DH as published (see the function).

Only the readers here touch files (the XML/JSON references); everything else is pure.
"""

from __future__ import annotations

import dataclasses
import json
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.errors import ConfigError, FormatError
from synpipe.robots.tree import (
    Coupling,
    DHChain,
    DHLink,
    KinematicTree,
    OriginJoint,
    Tip,
    coupling_from_mimic,
    tree_from_dh,
    tree_from_joint_origins,
)

__all__ = [
    "CouplingDifference",
    "ReferenceDataMissing",
    "SVH_EQ1_JOINTS",
    "SVH_EQ1_MOTORS",
    "SVH_EQ1_S",
    "UB_HAND_IV_TABLE1",
    "default_reference_dir",
    "graspit_hand",
    "kuka_lwr4p",
    "schunk_svh",
    "svh_coupling_differences",
    "ub_hand_iv",
]


class ReferenceDataMissing(ConfigError):
    """A model that is read from ``shared/data/real/reference`` cannot find its file."""


def default_reference_dir() -> Path:
    """``<checkout>/../shared/data/real/reference``: where the GPL reference files live."""
    return Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real" / "reference"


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


def ub_hand_iv(*, coupled: bool = True, tendon_ratio: float = 1.0,
               limits_deg: dict[str, tuple[tuple[float, float], ...]] | None = None,
               bases: dict[str, np.ndarray] | None = None) -> KinematicTree:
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
    - No palm-to-finger base transforms are printed: every chain starts at the common palm
      origin (identity) and the fingers differ only by link 1's d (along their own base z).
      Pass ``bases`` (chain name -> 4x4, m) to place them.
    - The fingertip is taken as the origin of the last DH frame (the end of link 4's a).

    Parameters
    ----------
    coupled : bool
        With the tendon (15 motors) or with all 20 joints independent.
    tendon_ratio : float
        Distal over medial joint angle.
    limits_deg : mapping chain -> 4 (lower, upper) pairs in degrees, optional
    bases : mapping chain -> ndarray (4, 4), optional

    Returns
    -------
    KinematicTree
        Chains and tips ``thumb, index, middle, ring, little``; joints ``<chain>_1 .. _4``.
    """
    limits = dict(limits_deg or {})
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

# eq. (1) row -> joint of the SVH URDF as named in svh_joints_derived.json.  q_p_o (the palm
# "opposition" joint, driven like the thumb opposition) has no joint in the JSON.
_SVH_JSON_NAME = {
    "q_t_o": "Thumb_Opposition", "q_t_cm": "Thumb_Flexion", "q_t_mcp": "j3", "q_t_dip": "j4",
    "q_i_s": "index_spread", "q_i_mcp": "Index_Finger_Proximal", "q_i_pip": "Index_Finger_Distal",
    "q_i_dip": "j14", "q_m_mcp": "Middle_Finger_Proximal", "q_m_pip": "Middle_Finger_Distal",
    "q_m_dip": "j15", "q_p_o": None, "q_r_s": "ring_spread", "q_r_mcp": "Ring_Finger",
    "q_r_pip": "j12", "q_r_dip": "j16", "q_l_s": "Finger_Spread", "q_l_mcp": "Pinky",
    "q_l_pip": "j13", "q_l_dip": "j17",
}
# motor column of eq. (1) -> the JSON's actuated joint that drives it
_SVH_MOTOR_JOINT = ("Thumb_Opposition", "Thumb_Flexion", "Index_Finger_Proximal",
                    "Index_Finger_Distal", "Middle_Finger_Proximal", "Middle_Finger_Distal",
                    "Ring_Finger", "Pinky", "Finger_Spread")
_SVH_CHAIN = {"t": "thumb", "i": "index", "m": "middle", "p": "palm", "r": "ring", "l": "little"}
# the URDF's fixed joints are not in the JSON: the link each chain hangs from, where a fixed
# joint would connect it to a moving link (thumb: z -> virtual_a), is bridged with identity
_SVH_FIXED_BRIDGES = {"virtual_a": "z"}
_SIDE = re.compile(r"\$\{side\*\(([^)]*)\)\}")


def _svh_floats(text: str, side: float, where: str) -> tuple[float, float, float]:
    vals = _SIDE.sub(lambda mo: repr(side * float(mo.group(1))), text).split()
    try:
        out = tuple(float(v) for v in vals)
    except ValueError:
        raise FormatError(f"{where}: expected three numbers, got {text!r}") from None
    if len(out) != 3:
        raise FormatError(f"{where}: expected three numbers, got {text!r}")
    return out[0], out[1], out[2]


def _read_svh_json(path: Path) -> list[dict[str, Any]]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        joints = doc["joints"]
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise FormatError(f"{path}: expected JSON with a 'joints' list, got {exc}") from None
    if not isinstance(joints, list):
        raise FormatError(f"{path}: expected 'joints' to be a list, got {type(joints).__name__}")
    return joints


def schunk_svh(*, coupling: str = "eq1", side: float = 1.0, tip_offset_m: float = 0.02,
               reference_dir: Path | str | None = None) -> KinematicTree:
    """Schunk SVH (S5FH): 20 joints in the order of seed 004 eq. (1), 9 motors.

    Geometry, joint axes and limits come from ``schunk_svh/svh_joints_derived.json`` (parsed
    from ``schunk_svh_description/urdf/svh.urdf.xacro``), read at run time.  What the JSON
    lacks, and what is assumed instead:

    - the URDF's fixed joints (palm to finger roots, thumb ``z -> virtual_a``): identity, so
      each finger chain starts at the palm origin with only its first joint's origin;
    - fingertip frames: a tip ``tip_offset_m`` (m) along the distal link's x axis (the
      direction the link origins advance along), an assumption, not a source value;
    - the palm joint ``q_p_o`` of eq. (1): a placeholder joint that moves no tip, limits
      those of ``Thumb_Opposition`` (eq. 1 drives both with ``0.5 m0``).

    Consequence, to keep in mind: with the thumb's fixed ``z -> virtual_a`` rotation missing,
    the Thumb_Opposition axis comes out parallel to the thumb flexion axes, so this thumb
    moves in a plane.  The model is consistent (FK, Jacobians, CLIK, couplings) but its
    geometry is not the real SVH until the fixed joints are added to the reference data.

    Parameters
    ----------
    coupling : {"eq1", "json"}
        ``"eq1"``: ``S_m`` of seed 004 eq. (1) (motor units of the paper; motor limits from
        the JSON joint limits).  ``"json"``: the JSON mimic multipliers, motors = the 9
        actuated joints (rad), ``q_p_o`` unactuated (zero row).
    side : float
        +1 right hand, -1 left (the xacro's ``${side}``).
    tip_offset_m : float
    reference_dir : path, optional
        Defaults to :func:`default_reference_dir`.
    """
    if coupling not in ("eq1", "json"):
        raise ConfigError(f"schunk_svh: expected coupling 'eq1' or 'json', got {coupling!r}")
    path = _reference_file(reference_dir, "schunk_svh/svh_joints_derived.json")
    raw: dict[str, dict[str, Any]] = {str(j.get("name")): j for j in _read_svh_json(path)
                                      if isinstance(j, dict)}
    missing = [n for n in _SVH_JSON_NAME.values() if n is not None and n not in raw]
    if missing:
        raise FormatError(f"{path}: expected SVH joints {missing}, got none of that name")
    child_to_joint = {str(j["child"]): name for name, j in raw.items()}
    joints: list[OriginJoint] = []
    by_name: dict[str, str] = {}  # JSON name -> eq. 1 name
    for eq_name in SVH_EQ1_JOINTS:
        js = _SVH_JSON_NAME[eq_name]
        chain = _SVH_CHAIN[eq_name.split("_")[1]]
        if js is None:  # placeholder palm joint
            lo, hi = float(raw["Thumb_Opposition"]["lower"]), float(raw["Thumb_Opposition"]["upper"])
            joints.append(OriginJoint(eq_name, None, chain, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                      (0.0, 0.0, 1.0), lo, hi))
            continue
        j = raw[js]
        where = f"{path}: joint {js}"
        parent_link = str(j["parent"])
        parent_link = _SVH_FIXED_BRIDGES.get(parent_link, parent_link)
        parent_json = child_to_joint.get(parent_link)
        parent = None if parent_json is None else next(
            k for k, v in _SVH_JSON_NAME.items() if v == parent_json)
        joints.append(OriginJoint(
            eq_name, parent, chain, _svh_floats(str(j["origin_xyz"]), side, where + " origin_xyz"),
            _svh_floats(str(j["origin_rpy"]), side, where + " origin_rpy"),
            _svh_floats(str(j["axis"]), side, where + " axis"), float(j["lower"]), float(j["upper"])))
        by_name[js] = eq_name
    # parents must precede children: order topologically, keeping eq. (1) order otherwise
    ordered: list[OriginJoint] = []
    placed: set[str] = set()
    pending = list(joints)
    while pending:
        nxt = [oj for oj in pending if oj.parent is None or oj.parent in placed]
        if not nxt:
            raise FormatError(f"{path}: the SVH joints do not form a tree (cycle among "
                              f"{[oj.name for oj in pending]})")
        for oj in nxt:
            ordered.append(oj)
            placed.add(oj.name)
        pending = [oj for oj in pending if oj.name not in placed]
    tips = [Tip(c, d, (tip_offset_m, 0.0, 0.0)) for c, d in
            (("thumb", "q_t_dip"), ("index", "q_i_dip"), ("middle", "q_m_dip"),
             ("ring", "q_r_dip"), ("little", "q_l_dip"))]
    tree = tree_from_joint_origins(ordered, tips, name=f"schunk_svh_{coupling}",
                                   source=f"{path.name} (geometry, limits); coupling: "
                                          + ("seed 004 eq. (1)" if coupling == "eq1" else "JSON mimic"))
    order = list(tree.joint_names)
    if coupling == "eq1":
        S = np.zeros((tree.n_joints, 9))
        for r, eq_name in enumerate(SVH_EQ1_JOINTS):
            S[order.index(eq_name)] = SVH_EQ1_S[r]
        return tree.with_coupling(Coupling(S=S, motor_names=SVH_EQ1_MOTORS))
    mimic = {}
    for js, j in raw.items():
        if j.get("mimic_of") and js in by_name:
            mimic[by_name[js]] = (by_name[str(j["mimic_of"])], float(j["mimic_multiplier"]),
                                  float(j.get("mimic_offset") or 0.0))
    actuated = [by_name[n] for n in _SVH_MOTOR_JOINT]
    cp = coupling_from_mimic(order, actuated, mimic)
    return tree.with_coupling(Coupling(S=cp.S, q0=cp.q0, motor_names=tuple(_SVH_MOTOR_JOINT)))


@dataclass(frozen=True)
class CouplingDifference:
    """One disagreement between seed 004 eq. (1) and the SVH JSON.

    ``kind`` is ``"missing_joint"`` (a row of eq. 1 with no JSON joint), ``"ratio"`` (the
    joint's multiple of its motor, relative to the motor's reference joint, differs) or
    ``"unactuated"``.  Ratios are normalised so that each motor's reference joint (the JSON's
    actuated joint) is 1; eq. (1)'s motor units and the JSON's (rad of that joint) then agree.
    """

    joint: str
    json_joint: str | None
    motor: str
    kind: str
    eq1: float
    json: float

    @property
    def relative(self) -> float:
        """``json / eq1 - 1`` (NaN where undefined)."""
        return self.json / self.eq1 - 1.0 if self.eq1 else float("nan")


def svh_coupling_differences(*, rtol: float = 1e-3, reference_dir: Path | str | None = None
                             ) -> list[CouplingDifference]:
    """Where seed 004 eq. (1) and ``svh_joints_derived.json`` disagree, as data.

    Each eq. (1) entry ``S[j, k]`` is divided by the entry of motor ``k``'s reference joint
    (the JSON's actuated joint for that motor), giving the joint's multiple of the reference
    joint; the JSON gives the same as its mimic multiplier (1 for the actuated joint itself).
    A difference above ``rtol`` (relative) is reported; so is every eq. (1) joint the JSON
    lacks.
    """
    path = _reference_file(reference_dir, "schunk_svh/svh_joints_derived.json")
    raw: dict[str, dict[str, Any]] = {str(j.get("name")): j for j in _read_svh_json(path)
                                      if isinstance(j, dict)}
    out: list[CouplingDifference] = []
    for k, ref_joint in enumerate(_SVH_MOTOR_JOINT):
        ref_row = next(r for r, n in enumerate(SVH_EQ1_JOINTS) if _SVH_JSON_NAME[n] == ref_joint)
        ref = SVH_EQ1_S[ref_row, k]
        for r, eq_name in enumerate(SVH_EQ1_JOINTS):
            s = SVH_EQ1_S[r, k]
            if s == 0:
                continue
            js = _SVH_JSON_NAME[eq_name]
            ratio = float(s / ref)
            if js is None or js not in raw:
                out.append(CouplingDifference(eq_name, js, SVH_EQ1_MOTORS[k], "missing_joint", ratio,
                                              float("nan")))
                continue
            j = raw[js]
            if js == ref_joint:
                jr = 1.0
            elif j.get("mimic_of") == ref_joint:
                jr = float(j["mimic_multiplier"])
            else:
                out.append(CouplingDifference(eq_name, js, SVH_EQ1_MOTORS[k], "unactuated", ratio,
                                              float("nan")))
                continue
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
