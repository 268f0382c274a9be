r"""Hands as MuJoCo models: the URDF robot hands with their collision meshes, and a human hand.

A :class:`SimHand` is everything the grasp simulation needs to know about a hand: its MuJoCo
model (as a spec it builds on demand, one per process), which trajectory columns drive which
position actuators, which bodies make up each finger, and where the human palm frame (x distal,
y thumb side, z dorsal) sits in the model.  Pure apart from reading the URDF and its meshes.

Robot hands (``schunk_svh``, ``shadow_hand``, ``allegro_hand``, ``target: urdf``)
---------------------------------------------------------------------------------
MuJoCo's own URDF compiler reads the file (``<mimic>`` joints become joint equality constraints
``q = q0 + ratio * q_actuated``, collision meshes become convex hulls, visual meshes are
dropped).  Every joint that is not a mimic gets a position actuator; the trajectory's columns
are the actuated joints by name (the motors of :func:`synpipe.robots.models.robot_hand`), a
joint the trajectory does not drive (the Shadow's wrist) is held at the middle of its range
clipped to 0.  The palm frame is the retarget target's (:func:`synpipe.robots.retarget.palm_axes_of`
in the tree's root link), its origin the mean of the long fingers' bases.

Human hand (``human``)
----------------------
The hand model of :mod:`synpipe.core.hand_model` (the demo's documented hand: Buchholz et al.
1992 segment lengths, the CyberGlove's 22 sensors) built as MuJoCo bodies, one hinge per glove
joint (``RingMiddleAb`` / ``PinkieRingAb`` / ``PalmArch`` enter the ring and little fingers as
the model combines them); its fingertip sites agree with
:func:`~synpipe.core.hand_model.fingertips_from_glove_angles` (a test checks 1e-9 m).  The
segments are capsules whose radii are half the finger breadths of Greiner (1991), *Hand
anthropometry of U.S. Army personnel*, NATICK/TR-92/011 (medians of men, rounded to a mm:
breadth at the PIP / DIP joint 21 / 18 mm for index and middle, 20 / 17 mm ring, 18 / 16 mm
little; thumb 22 / 20 mm); the palm is a box of the model's metacarpal span, 26 mm thick (the
same survey's hand thickness at the metacarpals, about 30 mm, less the skin the finger capsules
already cover).  ``WristPitch`` and ``WristYaw`` move nothing in the palm frame and are not
simulated.

Actuators and contact (documented defaults, :class:`SimParams`)
---------------------------------------------------------------
Position actuators with stiffness ``kp`` N·m/rad and joint damping ``damping`` N·m·s/rad;
every hinge gets an armature ``armature`` kg·m² (the reflected rotor inertia of a geared finger
joint, and what keeps a stiff servo stable at a 2 ms step with MuJoCo's implicit integrator).
Hand geoms collide only with the object (never with each other), with sliding friction
``hand_friction``; MuJoCo takes the larger of the two geoms' coefficients for the pair.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.core.hand_model import FINGER_SEGMENTS_M, HAND_LENGTH_M
from synpipe.errors import ConfigError
from synpipe.joints import CYBERGLOVE_LIMITS, CYBERGLOVE_SENSORS

__all__ = ["HUMAN_RADII_M", "SIM_HANDS", "SimHand", "human_hand", "package_root", "resolve_package_uris",
           "sim_hand", "urdf_sim_hand"]

#: The collision meshes of the built-in hands (their URDFs are :mod:`synpipe.robots.models`'):
#: read at run time from ``../shared``, so part of the code key of every stage that imports this
#: module (:mod:`synpipe.engine.codehash`; a folder: every file under it), as a user's URDF's
#: meshes are part of its grasp stage's inputs (:func:`urdf_model_files`).
__reference_files__ = (
    "robot_hands/schunk_svh/meshes/",
    "robot_hands/shadow/meshes/",
    "robot_hands/allegro/meshes/",
)

FINGERS = ("thumb", "index", "middle", "ring", "little")

#: Capsule radii per segment (proximal, middle, distal; thumb metacarpal, proximal, distal), m:
#: half the finger breadths of Greiner (1991) (see the module docstring).
HUMAN_RADII_M: dict[str, tuple[float, float, float]] = {
    "thumb": (0.012, 0.011, 0.010),
    "index": (0.0105, 0.0095, 0.009),
    "middle": (0.0105, 0.0095, 0.009),
    "ring": (0.010, 0.009, 0.0085),
    "little": (0.009, 0.0085, 0.008),
}
_PALM_HALF_THICKNESS_M = 0.013


@dataclass(frozen=True, eq=False)
class SimHand:
    """A hand the grasp simulation can run (see the module docstring).

    Attributes
    ----------
    name : str
    columns : tuple of str
        The trajectory columns the hand takes, in this order.
    xml : str
        The model: MJCF (``kind == "mjcf"``) or URDF text with a ``<mujoco>`` compiler element
        (``kind == "urdf"``); the object is added by the simulation.
    kind : {"mjcf", "urdf"}
    actuated : tuple of str
        The joints with a position actuator, in actuator order.
    ctrl_from_columns : ndarray, shape (n_actuated, n_columns)
        Actuator targets ``u = A x + b`` from a trajectory frame ``x``.
    ctrl_offset : ndarray, shape (n_actuated,)
    fingers : dict finger -> tuple of str
        The bodies of each finger (whose subtree holds that finger's tip and no other).
    tips : dict finger -> str
        The body at each fingertip.
    palm : ndarray, shape (4, 4)
        The human palm frame (x distal, y thumb side, z dorsal) in the model's world at the
        hand's rest (every joint at 0).
    source : str
    assumptions : tuple of str
    warnings : tuple of str
        What the caller should show the user (a palm link the rule could not confirm).
    """

    name: str
    columns: tuple[str, ...]
    xml: str
    kind: str
    actuated: tuple[str, ...]
    ctrl_from_columns: np.ndarray
    ctrl_offset: np.ndarray
    fingers: Mapping[str, tuple[str, ...]]
    tips: Mapping[str, str]
    palm: np.ndarray
    source: str = ""
    assumptions: tuple[str, ...] = field(default=())
    warnings: tuple[str, ...] = field(default=())

    def _key(self) -> tuple[str, str, tuple[str, ...]]:
        return (self.name, self.xml, self.actuated)

    def __hash__(self) -> int:  # by the model, so that a copy in another process finds its cache
        return hash(self._key())

    def __eq__(self, other: object) -> bool:
        return isinstance(other, SimHand) and self._key() == other._key() and \
            np.array_equal(self.ctrl_from_columns, other.ctrl_from_columns)

    def ctrl(self, x: np.ndarray) -> np.ndarray:
        """Actuator targets of trajectory frames, shape (n_frames, n_actuated)."""
        return np.atleast_2d(x) @ self.ctrl_from_columns.T + self.ctrl_offset


# ------------------------------------------------------------------------------ human hand

def _fmt(v: Sequence[float] | np.ndarray) -> str:
    return " ".join(f"{float(a):.12g}" for a in v)


def _quat_z(angle: float) -> list[float]:
    return [np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)]


def _quat_x(angle: float) -> list[float]:
    return [np.cos(angle / 2), np.sin(angle / 2), 0.0, 0.0]


def _range(lo: float, hi: float) -> str:
    return _fmt([min(lo, hi), max(lo, hi)])


def _segment(name: str, pos: Sequence[float] | np.ndarray, joint: str, axis: Sequence[float],
             rng: tuple[float, float], length: float, radius: float, inner: str, *,
             quat: Sequence[float] | None = None, extra_joints: str = "") -> str:
    q = f' quat="{_fmt(quat)}"' if quat is not None else ""
    return (f'<body name="{name}" pos="{_fmt(pos)}"{q}>{extra_joints}'
            f'<joint name="{joint}" axis="{_fmt(axis)}" range="{_range(*rng)}"/>'
            f'<geom type="capsule" fromto="0 0 0 {length - radius:.12g} 0 0" size="{radius:.12g}"/>'
            f'{inner}</body>')


def _lim(sensor: str, k: float = 1.0) -> tuple[float, float]:
    lo, hi = CYBERGLOVE_LIMITS[sensor]
    return (k * lo, k * hi)


@functools.cache
def human_hand(hand_length_m: float = HAND_LENGTH_M) -> SimHand:
    """The human hand of :mod:`synpipe.core.hand_model` as a MuJoCo model (module docstring)."""
    from synpipe.core.hand_model import _ARCH_AXIS_Y_M, _MCP_M, _THUMB_BETA0, _THUMB_CMC_M, _THUMB_RHO0

    if not (np.isfinite(hand_length_m) and hand_length_m > 0):
        raise ConfigError(f"expected a positive hand length, got {hand_length_m!r}")
    k = hand_length_m / HAND_LENGTH_M
    seg = {f: tuple(k * v for v in FINGER_SEGMENTS_M[f]) for f in FINGERS}
    rad = {f: tuple(k * v for v in HUMAN_RADII_M[f]) for f in FINGERS}
    y_axis = (0.0, 1.0, 0.0)
    joints: list[tuple[str, dict[str, float]]] = []  # MuJoCo joint -> {sensor: factor}

    def finger(f: str, glove: str, base: np.ndarray, spread: dict[str, float]) -> str:
        l1, l2, l3 = seg[f]
        r1, r2, r3 = rad[f]
        tip = f'<body name="{f}_tip" pos="{l3:.12g} 0 0"><site name="{f}_tip" size="0.002"/></body>'
        dist = _segment(f"{f}_distal", (l2, 0, 0), f"{f}_dip", y_axis, _lim(f"{glove}DIJ"), l3, r3, tip)
        joints.append((f"{f}_dip", {f"{glove}DIJ": 1.0}))
        mid = _segment(f"{f}_middle", (l1, 0, 0), f"{f}_pip", y_axis, _lim(f"{glove}PIJ"), l2, r2, dist)
        joints.append((f"{f}_pip", {f"{glove}PIJ": 1.0}))
        ab = ""
        if spread:
            lo = sum(min(c * a for a in CYBERGLOVE_LIMITS[s]) for s, c in spread.items())
            hi = sum(max(c * a for a in CYBERGLOVE_LIMITS[s]) for s, c in spread.items())
            ab = f'<joint name="{f}_ab" axis="0 0 1" range="{_range(lo, hi)}"/>'
            joints.append((f"{f}_ab", spread))
        joints.append((f"{f}_mcp", {f"{glove}MPJ": 1.0}))
        return _segment(f"{f}_proximal", base, f"{f}_mcp", y_axis, _lim(f"{glove}MPJ"), l1, r1, mid,
                        extra_joints=ab)

    def arched(f: str, share: float, inner_base: np.ndarray, glove: str, spread: dict[str, float]) -> str:
        pivot = np.array([0.0, k * _ARCH_AXIS_Y_M, 0.0])
        joints.append((f"{f}_arch", {"PalmArch": share}))
        inner = finger(f, glove, inner_base - pivot, spread)
        return (f'<body name="{f}_arch" pos="{_fmt(pivot)}">'
                f'<joint name="{f}_arch" axis="1 0 0" range="{_range(*_lim("PalmArch", share))}"/>'
                f'<inertial pos="0 0 0" mass="0.001" diaginertia="1e-8 1e-8 1e-8"/>{inner}</body>')

    mcp = k * _MCP_M
    bodies = [finger("index", "Index", mcp[0], {"MiddleIndexAb": 1.0}),
              finger("middle", "Middle", mcp[1], {}),
              arched("ring", 0.5, mcp[2], "Ring", {"RingMiddleAb": -1.0}),
              arched("little", 1.0, mcp[3], "Pinkie", {"RingMiddleAb": -1.0, "PinkieRingAb": -1.0})]
    lm, lp, ld = seg["thumb"]
    rm, rp, rd = rad["thumb"]
    t_tip = f'<body name="thumb_tip" pos="{ld:.12g} 0 0"><site name="thumb_tip" size="0.002"/></body>'
    t_dist = _segment("thumb_distal", (lp, 0, 0), "thumb_ip", (0, 0, -1), _lim("ThumbIJ"), ld, rd, t_tip)
    t_prox = _segment("thumb_proximal", (lm, 0, 0), "thumb_mcp", (0, 0, -1), _lim("ThumbMPJ"), lp, rp, t_dist)
    t_meta = _segment("thumb_metacarpal", (0, 0, 0), "thumb_rot", (-1, 0, 0), _lim("ThumbRotate"), lm, rm,
                      t_prox, quat=_quat_x(_THUMB_RHO0))
    thumb = (f'<body name="thumb_cmc" pos="{_fmt(k * _THUMB_CMC_M)}" quat="{_fmt(_quat_z(_THUMB_BETA0))}">'
             f'<joint name="thumb_ab" axis="0 1 0" range="{_range(*_lim("ThumbAb"))}"/>'
             f'<inertial pos="0 0 0" mass="0.001" diaginertia="1e-8 1e-8 1e-8"/>{t_meta}</body>')
    joints += [("thumb_ab", {"ThumbAb": 1.0}), ("thumb_rot", {"ThumbRotate": 1.0}),
               ("thumb_mcp", {"ThumbMPJ": 1.0}), ("thumb_ip", {"ThumbIJ": 1.0})]
    # the palm: from the wrist crease (the model's MCPs sit 0.57 hand lengths from it, Buchholz's
    # metacarpal ratio) to the metacarpal heads, across the index-to-little span
    x0, x1 = mcp[:, 0].max() - 0.57 * hand_length_m, mcp[:, 0].min()
    y0, y1 = mcp[:, 1].min() - rad["little"][0], mcp[:, 1].max() + rad["index"][0]
    half = [(x1 - x0) / 2, (y1 - y0) / 2, k * _PALM_HALF_THICKNESS_M]
    palm = (f'<geom name="palm" type="box" pos="{_fmt([(x0 + x1) / 2, (y0 + y1) / 2, 0])}" '
            f'size="{_fmt(half)}" mass="0.4"/>')
    xml = ('<mujoco model="human_hand"><compiler angle="radian"/><worldbody>'
           f'<body name="palm" pos="0 0 0">{palm}'
           f'{"".join(bodies)}{thumb}</body></worldbody></mujoco>')
    actuated = tuple(j for j, _ in joints)
    A = np.zeros((len(actuated), len(CYBERGLOVE_SENSORS)))
    col = {s: i for i, s in enumerate(CYBERGLOVE_SENSORS)}
    for r, (_, combo) in enumerate(joints):
        for s, c in combo.items():
            A[r, col[s]] = c
    fingers = {f: tuple(b for b in _body_names(xml) if b.startswith(f"{f}_")) for f in FINGERS}
    palm_frame = np.eye(4)  # the hand model's palm axes, at the mean of the long fingers' bases
    palm_frame[:3, 3] = mcp.mean(axis=0)
    return SimHand(name="human", columns=CYBERGLOVE_SENSORS, xml=xml, kind="mjcf", actuated=actuated,
                   ctrl_from_columns=A, ctrl_offset=np.zeros(len(actuated)), fingers=fingers,
                   tips={f: f"{f}_tip" for f in FINGERS}, palm=palm_frame,
                   source="synpipe.core.hand_model (Buchholz et al. 1992) with Greiner (1991) radii")


def compile_spec(spec: Any) -> Any:
    """``spec.compile()`` without MuJoCo's notes on mesh texture coordinates (collision meshes have
    none to use; the Shadow's OBJ files carry broken ones)."""
    import warnings

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="obj_decoder", category=UserWarning)
        return spec.compile()


def _body_names(xml: str) -> list[str]:
    return re.findall(r'<body name="([^"]+)"', xml)


# ------------------------------------------------------------------------------ URDF hands

_PACKAGE_URI = re.compile(r"""(["'])package://([^/"']+)/([^"']*)\1""")


def package_root(name: str, urdf: Path) -> Path | None:
    """The folder of the ROS package ``name`` for a URDF at ``urdf``: the nearest folder above
    the URDF named ``name`` (a package checked out or copied as a whole: ``hand/urdf/hand.urdf``
    beside ``hand/meshes/``), else ``NAME`` under a root of ``ROS_PACKAGE_PATH`` (ROS 1, searched
    below each root for a ``package.xml``), else ``share/NAME`` of an ``AMENT_PREFIX_PATH`` prefix
    (ROS 2); None where none is found."""
    import os

    for folder in Path(urdf).resolve().parents:
        if folder.name == name:
            return folder
    for root in filter(None, os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep)):
        for xml in sorted(Path(root).rglob("package.xml")):
            if xml.parent.name == name:
                return xml.parent
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        share = Path(prefix) / "share" / name
        if share.is_dir():
            return share
    return None


def resolve_package_uris(text: str, urdf: Path) -> str:
    """``text`` (a URDF) with every ``package://NAME/rest`` file name replaced by its absolute path
    (:func:`package_root`), as ROS resolves it; MuJoCo's URDF compiler knows no ``package://``.

    Raises
    ------
    ConfigError
        A package that none of the places :func:`package_root` searches holds (the message names
        the file, the URI and where it looked).
    """
    roots: dict[str, Path] = {}

    def repl(m: re.Match[str]) -> str:
        quote, name, rest = m.group(1), m.group(2), m.group(3)
        if name not in roots:
            root = package_root(name, urdf)
            if root is None:
                raise ConfigError(f"{urdf}: mesh package://{name}/{rest}: expected the package {name!r} "
                                  "in a folder of that name above the URDF, on ROS_PACKAGE_PATH or under "
                                  "AMENT_PREFIX_PATH/share, got none")
            roots[name] = root
        return f"{quote}{roots[name] / rest}{quote}"

    return _PACKAGE_URI.sub(repl, text)


def _urdf_with_compiler(path: Path) -> str:
    """The URDF of ``path`` (a xacro expanded, ``package://`` meshes resolved) with MuJoCo's
    compiler options: meshes relative to the file's folder, visual geometry left out."""
    from synpipe.robots.urdf import urdf_text

    text = resolve_package_uris(urdf_text(path), path)
    m = re.search(r"<robot\b[^>]*>", text)
    if m is None:
        raise ConfigError(f"{path}: expected a <robot> element")
    ext = (f'<mujoco><compiler meshdir="{path.parent}" discardvisual="true" balanceinertia="true" '
           f'strippath="false" fusestatic="false"/></mujoco>')
    return text[:m.end()] + ext + text[m.end():]


def urdf_model_files(path: Path | str) -> tuple[Path, ...]:
    """The files a URDF hand's model is made of besides ``path``: the files a xacro includes
    (:func:`~synpipe.robots.urdf.urdf_files`) and the collision meshes MuJoCo's URDF compiler
    reads (as it resolves them: relative to the file's folder, ``package://`` by
    :func:`package_root`), absolute, each once.  The grasp stages' key covers them
    (``input_files`` in ``stages/pipeline.yaml``)."""
    import mujoco

    from synpipe.robots.urdf import urdf_files

    path = Path(path)
    try:
        spec = mujoco.MjSpec.from_string(_urdf_with_compiler(path))
    except ValueError as exc:  # MuJoCo's parse error: the stage's own run names it
        raise ConfigError(f"{path}: expected a URDF MuJoCo reads, got {exc}") from None
    meshes = [(Path(spec.meshdir) / m.file).resolve() for m in spec.meshes if m.file]
    return tuple(dict.fromkeys([*urdf_files(path), *meshes]))


def urdf_sim_hand(path: Path | str, *, name: str, palm_link: str | None = None,
                  tips: Mapping[str, str] | None = None) -> SimHand:
    """A URDF hand (with its collision meshes) as a :class:`SimHand` (module docstring)."""
    import mujoco

    from synpipe.robots.retarget import (
        guess_finger_tips,
        palm_axes_of,
        robot_finger_bases,
        urdf_hand_target,
    )
    from synpipe.robots.urdf import read_urdf

    path = Path(path)
    if tips is None:  # guessed from the leaf links' names, as the retarget target guesses them
        tips = guess_finger_tips(read_urdf(path, root_link=palm_link).tree.tip_names)
    target = urdf_hand_target(path, palm_link=palm_link, tips=tips or None)
    model = read_urdf(path, root_link=target.root_link, tips=dict(tips) if tips else None, name=name)
    xml = _urdf_with_compiler(path)
    spec = mujoco.MjSpec.from_string(xml)
    m = compile_spec(spec)
    mimics = {e.name1 for e in spec.equalities}
    hinges = [m.joint(i).name for i in range(m.njnt) if m.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
    actuated = tuple(j for j in hinges if j not in mimics)
    columns = tuple(target.tree.motor_names)
    missing = [c for c in columns if c not in actuated]
    if missing:  # the tree's coupling is not the file's mimic (the SVH's eq. (1) variant)
        raise ConfigError(f"{path}: expected the trajectory's joints {missing} to be actuated joints of "
                          f"the URDF, got a coupling the file does not have")
    A = np.zeros((len(actuated), len(columns)))
    b = np.zeros(len(actuated))
    for r, j in enumerate(actuated):
        if j in columns:
            A[r, columns.index(j)] = 1.0
        else:
            lo, hi = m.jnt_range[m.joint(j).id] if m.jnt_limited[m.joint(j).id] else (-np.inf, np.inf)
            b[r] = float(np.clip(0.0, lo, hi))
    tip_body = {f: model.tip_links[f] for f in target.fingers}
    fingers = _finger_bodies(m, tip_body)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    root = m.body(model.root_link).id
    root_pose = np.eye(4)
    root_pose[:3, :3] = d.xmat[root].reshape(3, 3)
    root_pose[:3, 3] = d.xpos[root]
    axes, _ = palm_axes_of(target.tree, target.reference_motors)
    bases = robot_finger_bases(target)
    origin = np.mean([bases[f] for f in target.fingers if f != "thumb"], axis=0)
    palm_in_root = np.eye(4)
    palm_in_root[:3, :3] = axes
    palm_in_root[:3, 3] = origin
    return SimHand(name=name, columns=columns, xml=xml, kind="urdf", actuated=actuated, ctrl_from_columns=A,
                   ctrl_offset=b, fingers=fingers, tips=tip_body, palm=root_pose @ palm_in_root,
                   source=str(path), assumptions=target.assumptions, warnings=target.warnings)


def _finger_bodies(m: Any, tip_body: Mapping[str, str]) -> dict[str, tuple[str, ...]]:
    """Per finger, the bodies whose subtree holds that finger's tip body and no other tip."""
    import mujoco

    assert isinstance(m, mujoco.MjModel)
    holds: dict[int, set[str]] = {i: set() for i in range(m.nbody)}
    for f, b in tip_body.items():
        i = m.body(b).id
        while i > 0:
            holds[i].add(f)
            i = int(m.body_parentid[i])
    return {f: tuple(m.body(i).name for i in range(1, m.nbody) if holds[i] == {f}) for f in tip_body}


#: The hands ``grasp.hand`` names (``urdf``: a file of the user's, ``grasp.urdf``).
SIM_HANDS = ("human", "schunk_svh", "shadow_hand", "allegro_hand", "urdf")


def sim_hand(name: str, *, urdf: Path | str | None = None, palm_link: str | None = None,
             tips: Mapping[str, str] | None = None, hand_length_m: float = HAND_LENGTH_M,
             reference_dir: Path | str | None = None) -> SimHand:
    """The hand ``name`` of :data:`SIM_HANDS`."""
    from synpipe.robots.models import ROBOT_HANDS, _reference_file

    if name == "human":
        return human_hand(float(hand_length_m))
    if name == "urdf":
        if urdf is None:
            raise ConfigError("grasp: hand 'urdf' needs urdf: PATH")
        return urdf_sim_hand(urdf, name=Path(urdf).stem, palm_link=palm_link, tips=tips)
    if name in ROBOT_HANDS:
        spec = ROBOT_HANDS[name]
        return urdf_sim_hand(_reference_file(reference_dir, spec.file), name=name, palm_link=spec.palm_link,
                             tips=spec.tips)
    raise ConfigError(f"grasp: expected a hand among {list(SIM_HANDS)}, got {name!r} (a hand needs collision "
                      f"geometry: the UB Hand IV and the prosthesis have none)")
