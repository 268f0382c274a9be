r"""Execute one grasp in MuJoCo and judge it: seed 002's soft-synergy closing, ε, a shake test.

:func:`execute_grasp` is a pure function of one trajectory (it builds, or reuses within the
process, the MuJoCo model of the hand and the object), so the grasp stage maps it as one task
per grasp.

The steps (seed 002, section IV-B; defaults in :class:`SimParams`)
------------------------------------------------------------------
1. **Place the object** in the hand's palm frame (:func:`place_object`) and hold it still in a
   vise (its free joint damped by ``_HOLD_DAMPING``, so that the fingers move it by microns, and
   put back every 10 ms tick: somebody holds it out to the hand).  The simulation's frame is the
   hand's: the hand does not move, and what a moving hand would feel is applied as a field on
   the object.
2. **Play the trajectory** (position targets at the recording's own rate) until the hand reaches
   ``closing_fraction`` (90 %) of its final closing: the first frame whose projection on the
   open-to-final motion, in actuator space, passes 0.9.
3. **Close onto the surface**: from there every joint of a finger moves on along its direction in
   the trajectory (the sign of final minus first frame), at ``closing_speed`` rad/s, until a link
   it moves touches the object (GraspIt's auto-grasp rule); its target is then held ``squeeze``
   rad further, so the servo presses (the soft-synergy closing of Bicchi et al. 2011 that seed
   002 cites).  A joint whose links touch earlier, during the recorded motion, stops there too;
   a joint that moves less than ``min_closing_rad`` in the trajectory just ends its trajectory.
   After every closing joint touched or reached its limit, or ``max_closing_s``, the grasp
   settles.  Contacts within ``TOUCH_M`` count as touching.
4. **Score the final grasp**: the contacts between hand and object (MuJoCo's positions, normals and
   the pair's friction) give ε (:mod:`synpipe.grasp.quality`); the deepest contact is the
   interpenetration, judged against ``penetration_tol_mm``.
5. **Shake**: the object is let go, gravity pulls it out of the palm (palm down: along the palm's
   palmar normal), and for ``shake_s`` each the hand accelerates along its ±x, ±y, ±z by
   ``shake_accel`` (an extra field on the object), ``shakes`` times over.  The grasp succeeds when
   the object stays within ``hold_mm`` and ``hold_deg`` of where it was held, all along.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from synpipe.errors import StageError
from synpipe.grasp.hands import SimHand, compile_spec
from synpipe.grasp.objects import GRASP_CLASSES, PRECISION_FINGERS, GraspObject
from synpipe.grasp.quality import DEFAULT_CONE_EDGES, epsilon_quality

__all__ = ["GraspResult", "SimParams", "execute_grasp", "grasp_class", "place_object"]

_G = 9.81
_HOLD_DAMPING = 1e4  # N s/m and N m s/rad on the held object's free joint
#: contacts within this distance count (a finger resting on the surface with no penetration is
#: touching it).  The object's margin and gap are both this, meant to make them push only once they
#: penetrate, but MuJoCo 4.2 includes them in the solver from the margin on (a contact's
#: ``includemargin`` comes out as the margin, not margin - gap): a finger rests up to 0.5 mm off
#: the surface (0.44-0.47 mm in the tests' gripper), and "penetration" is the geometric depth
TOUCH_M = 5e-4



@dataclass(frozen=True)
class SimParams:
    """The grasp simulation's parameters (module docstring; SI units, angles in rad)."""

    timestep: float = 0.002
    kp: float = 1.0              # position servo stiffness, N m / rad
    max_torque: float = 0.3      # N m: the servo's torque limit (a light human grip)
    damping: float = 0.2         # joint damping, N m s / rad
    armature: float = 0.005      # kg m^2
    hand_friction: float = 0.5   # the hand geoms' sliding friction (the pair takes the larger)
    closing_fraction: float = 0.9
    closing_speed: float = 1.0   # rad/s along each finger's closing direction
    squeeze: float = 0.1         # rad beyond the touching posture
    max_closing_s: float = 1.5
    settle_s: float = 0.2
    gravity_s: float = 0.3       # under gravity alone, before the shakes
    shake_accel: float = _G      # m/s^2
    shake_s: float = 0.25        # per direction
    shakes: int = 1              # times through the six directions
    hold_mm: float = 10.0
    hold_deg: float = 10.0
    penetration_tol_mm: float = 3.0
    palm_gap_mm: float = 2.0     # power grasps: how far from the hand the object starts
    min_closing_rad: float = 0.02  # a joint that moves less in the trajectory does not close on
    impratio: float = 10.0       # MuJoCo: friction constraints this much stiffer than normal ones
    noslip_iterations: int = 5   # MuJoCo's no-slip solver: static friction does not creep
    contact_timeconst: float = 0.004  # s: MuJoCo's contact solref time constant (2 steps: stiff)
    cone_edges: int = DEFAULT_CONE_EDGES


@dataclass(frozen=True)
class GraspResult:
    """One executed grasp.

    ``verdict`` says in words what limits the numbers: ``ok``, or why the grasp failed or is not
    to be trusted (no contact, interpenetration over the tolerance, a finger that never touched).
    """

    epsilon: float
    success: bool
    n_contacts: int
    max_penetration_mm: float
    moved_mm: float
    turned_deg: float
    touching: tuple[str, ...]
    verdict: str
    seconds: float                 # CPU seconds of the whole grasp
    step_share: float              # the share of its (single-threaded, wall-clock) time inside mj_step
    closing_frame: int
    qpos: np.ndarray = field(repr=False)          # the final grasp, for pictures
    object_pose: np.ndarray = field(repr=False)   # 4x4, where it was held
    contacts: np.ndarray = field(repr=False)      # (n, 7): points, inward normals, friction


def grasp_class(grasp_type: str, overrides: Mapping[str, str] | None = None) -> str:
    """``power``, ``precision`` or ``lateral`` (:data:`~synpipe.grasp.objects.GRASP_CLASSES`)."""
    table = {**GRASP_CLASSES, **dict(overrides or {})}
    if grasp_type not in table:
        raise StageError(f"grasp type {grasp_type!r}: expected one of {sorted(table)} (or a class for it "
                         f"in grasp.classes), got an unknown type")
    return table[grasp_type]


# ------------------------------------------------------------------------------ the model

@functools.lru_cache(maxsize=64)  # a (hand, object) model each: the demo's 16 objects on two hands
def _compiled(hand: SimHand, obj: GraspObject, params: SimParams) -> tuple[Any, dict[str, Any]]:
    import mujoco

    spec = (mujoco.MjSpec.from_string(hand.xml))
    spec.option.timestep = params.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = params.impratio
    spec.option.noslip_iterations = params.noslip_iterations
    for j in spec.joints:
        if j.type == mujoco.mjtJoint.mjJNT_HINGE:
            j.armature = params.armature
            j.damping = [params.damping, 0.0, 0.0] if np.ndim(j.damping) else params.damping
    spec.visual.headlight.ambient = [0.45, 0.45, 0.45]  # pictures only
    spec.visual.headlight.diffuse = [0.7, 0.7, 0.7]
    for g in spec.geoms:
        g.contype, g.conaffinity, g.condim = 1, 0, 3
        g.rgba = [0.72, 0.76, 0.82, 1.0]
        g.friction = [params.hand_friction, 0.005, 0.0001]
        # MuJoCo averages the solref of a contact's two geoms: with the default 0.02 s here the
        # object's 0.004 became 0.012 s, 9x softer, and the fingers sank 6-7 mm into the objects
        g.solref = [params.contact_timeconst, 1.0]
    body = spec.worldbody.add_body(name="object")
    body.add_freejoint(name="object")
    h = obj.half_extents
    geom_type, size = {
        "sphere": (mujoco.mjtGeom.mjGEOM_SPHERE, [h[0], 0, 0]),
        "box": (mujoco.mjtGeom.mjGEOM_BOX, list(h)),
        "cylinder": (mujoco.mjtGeom.mjGEOM_CYLINDER, [h[0], h[2], 0]),
        "disc": (mujoco.mjtGeom.mjGEOM_CYLINDER, [h[0], h[2], 0]),
    }[obj.shape]
    body.add_geom(name="object", type=geom_type, size=size, mass=obj.mass_kg, contype=0, conaffinity=1,
                  condim=3, friction=[obj.friction, 0.005, 0.0001], rgba=[0.85, 0.55, 0.2, 1],
                  solref=[params.contact_timeconst, 1.0], margin=TOUCH_M, gap=TOUCH_M)
    for jname in hand.actuated:
        j = spec.joint(jname)
        a = spec.add_actuator(name=jname, target=jname, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        a.set_to_position(kp=params.kp)
        a.forcerange = [-params.max_torque, params.max_torque]
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        if j.range[0] < j.range[1]:
            a.ctrlrange = list(j.range)
            a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    model = compile_spec(spec)
    body_of = {model.body(i).name: i for i in range(model.nbody)}
    finger_geoms = {f: np.flatnonzero(np.isin(model.geom_bodyid, [body_of[b] for b in bodies]))
                    for f, bodies in hand.fingers.items()}
    moves = np.array([np.isin(model.geom_bodyid, _subtree(model, int(model.jnt_bodyid[model.joint(j).id])))
                      for j in hand.actuated], dtype=bool).reshape(len(hand.actuated), model.ngeom)
    info: dict[str, Any] = {
        "object_geom": model.geom("object").id, "object_body": model.body("object").id,
        "object_qpos": int(model.jnt_qposadr[model.joint("object").id]),
        "object_dof": int(model.jnt_dofadr[model.joint("object").id]),
        "act_qpos": np.array([model.jnt_qposadr[model.joint(j).id] for j in hand.actuated]),
        "finger_geoms": finger_geoms,
        # per actuator, the geoms its joint moves (its body's subtree)
        "actuator_moves": moves,
        # per finger, the actuators of the joints on its bodies
        "finger_actuators": {f: np.flatnonzero([int(model.jnt_bodyid[model.joint(j).id]) in
                                                {body_of[b] for b in bodies} for j in hand.actuated])
                             for f, bodies in hand.fingers.items()},
        # per geom, the actuators whose joints move it, as the bits of one int: the control tick's
        # contact check is a few integer operations instead of NumPy calls on tiny arrays
        "geom_actuator_bits": [sum(1 << int(i) for i in np.flatnonzero(col)) for col in moves.T],
        # the one MjData each grasp resets and reuses (allocating it costs as much as 10 control
        # ticks; a worker process runs its grasps one after another, as it shares the model)
        "data": mujoco.MjData(model),
        "hand_geoms": np.flatnonzero(model.geom_bodyid != model.body("object").id),
        "ctrl_lo": np.where(model.actuator_ctrllimited.astype(bool), model.actuator_ctrlrange[:, 0], -np.inf),
        "ctrl_hi": np.where(model.actuator_ctrllimited.astype(bool), model.actuator_ctrlrange[:, 1], np.inf),
        "eq": [(int(model.jnt_qposadr[model.eq_obj1id[i]]), int(model.jnt_qposadr[model.eq_obj2id[i]]),
                model.eq_data[i, :2].copy()) for i in range(model.neq)
               if model.eq_type[i] == mujoco.mjtEq.mjEQ_JOINT],
    }
    return model, info


def _subtree(model: Any, root: int) -> list[int]:
    parent = np.asarray(model.body_parentid)
    out = [root]
    for b in range(root + 1, len(parent)):  # bodies are numbered depth first
        if parent[b] in out:
            out.append(b)
    return out


def _set_posture(model: Any, data: Any, info: Mapping[str, Any], ctrl: np.ndarray) -> None:
    data.qpos[np.asarray(info["act_qpos"])] = ctrl
    for a1, a2, poly in info["eq"]:  # the mimic joints where their equality puts them
        data.qpos[a1] = poly[0] + poly[1] * data.qpos[a2]


def _pose(pos: np.ndarray, R: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, pos
    return T


def _quat_from_matrix(R: np.ndarray) -> np.ndarray:
    import mujoco

    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).reshape(-1))
    return q


def _orthonormal(axis: np.ndarray, hint: np.ndarray) -> np.ndarray:
    """A rotation whose z column is ``axis`` and whose x column is closest to ``hint``."""
    z = axis / np.linalg.norm(axis)
    x = hint - (hint @ z) * z
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _put(model: Any, data: Any, info: Mapping[str, Any], T: np.ndarray) -> None:
    import mujoco

    a = int(info["object_qpos"])
    data.qpos[a:a + 3] = T[:3, 3]
    data.qpos[a + 3:a + 7] = _quat_from_matrix(T[:3, :3])
    mujoco.mj_forward(model, data)


def _tip(model: Any, data: Any, body: str) -> np.ndarray:
    return np.asarray(data.xpos[model.body(body).id]).copy()


def _min_distance(model: Any, data: Any, info: Mapping[str, Any], geoms: np.ndarray) -> float:
    import mujoco

    g = int(info["object_geom"])
    return min((mujoco.mj_geomDistance(model, data, int(h), g, 0.5, None) for h in geoms), default=np.inf)


def place_object(hand: SimHand, obj: GraspObject, gclass: str, grasp_type: str, *, model: Any,
                 data: Any, info: Mapping[str, Any], open_ctrl: np.ndarray, final_ctrl: np.ndarray,
                 closing_sign: np.ndarray, params: SimParams) -> tuple[np.ndarray, np.ndarray]:
    """Where the object is held (4x4, the simulation's frame) and the hand's starting posture.

    - ``power``: a cylinder's axis across the palm (its y), centred (along the palm's x) halfway
      between the long fingers' bases and their tips with every closing joint at the end of its
      range, where the fingers can wrap it; a sphere or box there too; moved along the palm's
      palmar normal towards the hand (its palm and long fingers at the trajectory's first
      posture) until ``palm_gap_mm`` from it.
    - ``precision``: centred between the tips of the thumb and its opposing fingers at the
      trajectory's final posture; a cylinder's axis across the pinch line, in the palm plane.
    - ``lateral``: the same centre; a disc's axis (a box's thinnest side) along the pinch line.

    A finger that the object then overlaps at the first posture (a flat hand's thumb lies in
    front of the palm) starts opened instead: its closing joints at the other end of their range
    (the hand's pre-shape); where the object still overlaps the hand it backs away along the palm
    normal.  The returned posture is the actuator targets the simulation starts from.
    """
    import mujoco

    P = hand.palm
    R, o = P[:3, :3], P[:3, 3]
    x, y, z = R[:, 0], R[:, 1], R[:, 2]
    finger_geoms: Mapping[str, np.ndarray] = info["finger_geoms"]
    act_of: Mapping[str, np.ndarray] = info["finger_actuators"]
    hand_geoms = np.asarray(info["hand_geoms"])
    lo, hi = np.asarray(info["ctrl_lo"]), np.asarray(info["ctrl_hi"])
    start = open_ctrl.copy()
    if gclass == "power":
        _set_posture(model, data, info, start)
        mujoco.mj_forward(model, data)
        long = [f for f in hand.tips if f != "thumb"]
        # where the long fingers can wrap: halfway between their bases and their tips with every
        # closing joint at the end of its range (a human fist curls back under the knuckles, the
        # SVH's fingers, with 46° of proximal flexion, close in front of them)
        closed = np.where(closing_sign > 0, hi, np.where(closing_sign < 0, lo, final_ctrl))
        _set_posture(model, data, info, np.where(np.isfinite(closed), closed, final_ctrl))
        mujoco.mj_forward(model, data)
        tips_x = float(np.mean([(_tip(model, data, hand.tips[f]) - o) @ x for f in long]))
        _set_posture(model, data, info, start)
        mujoco.mj_forward(model, data)
        c = o + 0.5 * tips_x * x
        rot = _orthonormal(y, x) if obj.shape in ("cylinder", "disc") else R
        T = _pose(c - (0.3 + float(obj.characteristic_length)) * z, rot)
        against = np.setdiff1d(hand_geoms, finger_geoms.get("thumb", np.zeros(0, dtype=int)))
        for _ in range(60):  # slide towards the palm: each move is at most the distance, never into it
            _put(model, data, info, T)
            gap = _min_distance(model, data, info, against) - params.palm_gap_mm / 1000
            if gap < 1e-4:
                break
            T[:3, 3] += min(gap, 0.5) * z
    else:
        fingers = PRECISION_FINGERS.get(grasp_type, ("thumb", "index")) if gclass == "precision" \
            else ("thumb", "index")
        fingers = tuple(f for f in fingers if f in hand.tips)
        _set_posture(model, data, info, final_ctrl)
        mujoco.mj_forward(model, data)
        tips = {f: _tip(model, data, hand.tips[f]) for f in fingers}
        c = np.mean(list(tips.values()), axis=0)
        pinch = tips["thumb"] - np.mean([tips[f] for f in fingers if f != "thumb"], axis=0)
        if np.linalg.norm(pinch) < 1e-6:
            pinch = y.copy()
        pinch /= np.linalg.norm(pinch)
        if gclass == "lateral" and obj.shape == "box":
            order = np.argsort(obj.half_extents)  # thinnest side along the pinch
            frame = _orthonormal(pinch, x)
            cols = np.empty((3, 3))
            cols[:, order[0]], cols[:, order[1]], cols[:, order[2]] = frame[:, 2], frame[:, 1], frame[:, 0]
            if np.linalg.det(cols) < 0:
                cols[:, order[2]] *= -1
            T = _pose(c, cols)
        elif gclass == "lateral":
            T = _pose(c, _orthonormal(pinch, x))
        else:
            axis = np.cross(pinch, z)
            if np.linalg.norm(axis) < 1e-6:
                axis = x.copy()
            T = _pose(c, _orthonormal(axis, pinch) if obj.shape in ("cylinder", "disc") else R)
    # pre-shape: the fingers the object overlaps at the first posture open
    _set_posture(model, data, info, start)
    _put(model, data, info, T)
    for f, geoms in finger_geoms.items():
        if len(geoms) and _min_distance(model, data, info, geoms) < 0:
            idx = act_of[f]
            opened = np.where(closing_sign[idx] > 0, lo[idx],
                              np.where(closing_sign[idx] < 0, hi[idx], start[idx]))
            start[idx] = np.where(np.isfinite(opened), opened, start[idx])
    _set_posture(model, data, info, start)
    for _ in range(60):  # back away where the opened hand still overlaps
        _put(model, data, info, T)
        short = params.palm_gap_mm / 1000 - _min_distance(model, data, info, hand_geoms)
        if short <= 1e-4:
            break
        T[:3, 3] -= min(short, 0.05) * z
    return T, start


# --------------------------------------------------------------------------- the grasp

def _contacts(model: Any, data: Any, info: Mapping[str, Any]
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Hand-object contacts: points, inward normals, friction, depth (m, > 0 inside), hand geom."""
    n = int(data.ncon)
    keep, first, other = _object_pairs(data, int(info["object_geom"]))
    c = data.contact
    normal = np.asarray(c.frame).reshape(n, 9)[keep, :3].copy()  # from geom 1 to geom 2
    normal[first] *= -1.0  # inward: from the hand into the object
    return (np.asarray(c.pos).reshape(n, 3)[keep].copy(), normal,
            np.asarray(c.friction).reshape(n, 5)[keep, 0].copy(), -np.asarray(c.dist).reshape(n)[keep],
            other)


def _object_pairs(data: Any, g: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which contacts involve object geom ``g`` (mask over ``data.contact``), whether the object is
    their first geom, and the hand geom of each."""
    n = int(data.ncon)
    geom = np.asarray(data.contact.geom).reshape(n, 2)
    keep = (geom == g).any(axis=1)
    first = geom[keep, 0] == g
    return keep, first, np.where(first, geom[keep, 1], geom[keep, 0]).astype(int)


def _bits(mask: np.ndarray) -> int:
    """The True entries of a boolean vector as the bits of one int."""
    return sum(1 << int(i) for i in np.flatnonzero(mask))


def _rotation_deg(R: np.ndarray) -> float:
    c = (R.trace() - 1) / 2  # clipped as np.clip does, without its Python wrapper (run every shake tick)
    return float(np.degrees(np.arccos(min(max(c, -1.0), 1.0))))


def execute_grasp(hand: SimHand, obj: GraspObject, values: np.ndarray, time_s: np.ndarray, *, grasp_type: str,
                  params: SimParams = SimParams(), classes: Mapping[str, str] | None = None,
                  where: str = "grasp") -> GraspResult:
    """Execute and judge one grasp (module docstring).

    Parameters
    ----------
    hand : SimHand
    obj : GraspObject
    values : ndarray, shape (n_frames, len(hand.columns))
        The trajectory, columns :attr:`SimHand.columns`.
    time_s : ndarray, shape (n_frames,)
    grasp_type : str
        Sets where the object is held (:func:`grasp_class`).
    where : str
        Names the recording in errors.
    """
    import mujoco

    t_start, w_start = time.process_time(), time.perf_counter()
    x = np.asarray(values, dtype=np.float64)
    t = np.asarray(time_s, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != len(hand.columns) or x.shape[0] < 2 or t.shape != (x.shape[0],):
        raise StageError(f"{where}: expected a trajectory of at least 2 frames of the {len(hand.columns)} "
                         f"joints of hand {hand.name}, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise StageError(f"{where}: frame {int(np.flatnonzero(~np.isfinite(x).all(axis=1))[0])}: expected "
                         f"finite joint values, got NaN or inf")
    gclass = grasp_class(grasp_type, classes)
    model, info = _compiled(hand, obj, params)
    data = info["data"]
    mujoco.mj_resetData(model, data)  # as a new MjData (which mj_makeData resets the same way)
    lo, hi = np.asarray(info["ctrl_lo"]), np.asarray(info["ctrl_hi"])
    ctrl = np.clip(hand.ctrl(x), lo, hi)
    step_s = 0.0
    # the per-tick work below runs some 300 times a grasp: MuJoCo's function and arrays are bound
    # once (the arrays are views into ``data``), not looked up again every tick
    mj_step, clock = mujoco.mj_step, time.perf_counter  # the CPU clock is a system call: too slow per tick

    # 1. place and hold the object
    span = ctrl[-1] - ctrl[0]
    act_of: Mapping[str, np.ndarray] = info["finger_actuators"]
    in_finger = np.zeros(len(hand.actuated), dtype=bool)
    for idx in act_of.values():
        in_finger[idx] = True
    sign = np.where(np.abs(span) >= params.min_closing_rad, np.sign(span), 0.0) * in_finger
    held, start = place_object(hand, obj, gclass, grasp_type, model=model, data=data, info=info,
                               open_ctrl=ctrl[0], final_ctrl=ctrl[-1], closing_sign=sign, params=params)
    a = int(info["object_qpos"])
    dof = int(info["object_dof"])
    held_qpos = np.r_[held[:3, 3], _quat_from_matrix(held[:3, :3])]
    mujoco.mj_resetData(model, data)
    _set_posture(model, data, info, start)
    data.qpos[a:a + 7] = held_qpos
    mujoco.mj_forward(model, data)

    tick = max(1, int(round(0.01 / params.timestep)))  # control and contact checks every 10 ms
    object_geom = int(info["object_geom"])
    qpos, data_ctrl = data.qpos, data.ctrl
    obj_qpos, obj_qvel = data.qpos[a:a + 7], data.qvel[dof:dof + 6]

    # held: the object's six degrees of freedom are damped so hard (implicitly, by the integrator)
    # that the fingers' pushes move it by microns a tick, as in a vise; it is put back every tick
    model.dof_damping[dof:dof + 6] = _HOLD_DAMPING

    def run_held(n: int) -> None:  # n steps, in ticks, the object put back after each tick
        nonlocal step_s
        left = n
        while left > 0:
            k = min(tick, left)
            t0 = clock()
            mj_step(model, data, nstep=k)
            step_s += clock() - t0
            obj_qpos[:] = held_qpos
            obj_qvel[:] = 0.0
            left -= k

    # 2. play until 90 % of the final closing, 3. then every joint closes on until a link it moves
    # touches (GraspIt's auto-grasp rule); a joint whose links touch earlier, in the recorded
    # motion, stops there too (a trajectory that passes through the object does not push into it)
    denom = float(span @ span)
    progress = ((ctrl - ctrl[0]) @ span) / denom if denom > 1e-12 else np.ones(len(ctrl))
    k90 = int(np.argmax(progress >= params.closing_fraction)) if np.any(progress >= params.closing_fraction) \
        else len(ctrl) - 1
    geom_bits: list[int] = info["geom_actuator_bits"]  # per geom: the actuators that move it
    act_qpos = np.asarray(info["act_qpos"])
    n_act = len(hand.actuated)
    closes = sign != 0
    # a joint stops once and for all; kept three ways, updated together: ``moving`` (not stopped),
    # ``free`` (a closing joint that has not stopped) and ``free_bits`` (``free`` as the bits of an int)
    moving = np.ones(n_act, dtype=bool)
    free = closes.copy()
    free_bits = _bits(free)
    target = start.copy()

    def stop(now: np.ndarray) -> None:
        nonlocal free_bits
        moving[now] = False
        free[now] = False
        free_bits = _bits(free)

    def touched_bits() -> int:
        """The actuators whose links touch the object now (bits), from MuJoCo's contact list."""
        bits = 0
        for g1, g2 in data.contact.geom.tolist():
            if g1 == object_geom:
                bits |= geom_bits[g2]
            elif g2 == object_geom:
                bits |= geom_bits[g1]
        return bits

    def step_and_stop(new_target: np.ndarray, n_steps: int) -> None:
        """Move the joints that have not touched to ``new_target``, step, and stop the ones whose
        links now touch: the servo then holds ``squeeze`` past the touching posture.  The contacts
        are read only where they can stop a joint: there are some, and a closing joint still moves."""
        np.copyto(target, new_target, where=moving)
        data_ctrl[:] = target
        run_held(n_steps)
        if not (free_bits and data.ncon):
            return
        now_bits = touched_bits() & free_bits
        if now_bits:
            now = np.array([(now_bits >> i) & 1 for i in range(n_act)], dtype=bool)
            stop(now)
            target[now] = np.clip(qpos[act_qpos[now]] + params.squeeze * sign[now], lo[now], hi[now])

    # steps per recorded frame (Python's round and NumPy's rint both round half to even)
    frame_steps = np.maximum(np.rint(np.diff(t[:k90 + 1]) / params.timestep).astype(int), 1)
    for k in range(1, k90 + 1):
        step_and_stop(ctrl[k], int(frame_steps[k - 1]))
    closing = target.copy()
    closing[~closes] = ctrl[-1][~closes]  # joints that do not close end their trajectory
    # every closing target of the phase at once: a free joint's target moves on by one increment a
    # tick, clipped to its range; a running sum (np.add.accumulate is sequential: the same floats
    # as one addition a tick) then np.clip's arithmetic (maximum, then minimum).  Once clipped, a
    # target stays at its end (the increments point beyond it), as when clipped tick by tick.
    n_close = int(np.ceil(params.max_closing_s / (tick * params.timestep)))
    targets = np.empty((n_close + 1, n_act))
    targets[0], targets[1:] = closing, params.closing_speed * tick * params.timestep * sign
    np.add.accumulate(targets, axis=0, out=targets)
    np.minimum(np.maximum(targets, lo, out=targets), hi, out=targets)
    at_end = ((targets <= lo) | (targets >= hi)) & closes
    ends = at_end.any(axis=1).tolist()  # ticks at which some closing joint is at an end of its range
    for i in range(1, n_close + 1):
        if not free_bits:
            break
        np.copyto(closing, targets[i], where=free)
        if ends[i]:  # a joint at the end of its range stops once it is there
            ended = free & at_end[i] & (np.abs(qpos[act_qpos] - closing) < 1e-3)
            if np.count_nonzero(ended):
                stop(ended)
        step_and_stop(closing, tick)
    data_ctrl[:] = target
    run_held(int(round(params.settle_s / params.timestep)))

    # 4. the final grasp
    pts, nrm, mu, depth, geoms = _contacts(model, data, info)
    com = np.asarray(data.xipos[int(info["object_body"])]).copy()
    eps = epsilon_quality(pts, nrm, mu, center=com, length=obj.characteristic_length,
                          n_edges=params.cone_edges) if len(pts) else 0.0
    pen_mm = float(max(depth.max(), 0.0) * 1000) if len(depth) else 0.0
    finger_geoms: Mapping[str, np.ndarray] = info["finger_geoms"]
    touching = tuple(f for f in hand.fingers if np.isin(geoms, finger_geoms[f]).any())
    qpos_final = data.qpos.copy()

    # 5. let go, gravity out of the palm, shake
    model.dof_damping[dof:dof + 6] = 0.0
    R_palm = hand.palm[:3, :3]
    g = -_G * R_palm[:, 2]
    R_held = held[:3, :3]
    moved, turned = 0.0, 0.0
    held_pos, R_held_T = held[:3, 3], R_held.T
    obj_pos, obj_quat = obj_qpos[:3], obj_qpos[3:]
    R_now = np.empty(9)
    R_now_3 = R_now.reshape(3, 3)

    def watch(n: int, field_: np.ndarray) -> bool:
        """Step ``n`` steps under ``field_``; False once the object is clearly lost (3x the limits:
        the verdict cannot change, the rest is not simulated)."""
        nonlocal moved, turned, step_s
        model.opt.gravity[:] = field_
        for _ in range(max(1, n // tick)):
            t0 = clock()
            mj_step(model, data, nstep=tick)
            step_s += clock() - t0
            d = obj_pos - held_pos
            moved = max(moved, math.sqrt(d.dot(d)) * 1000)  # np.linalg.norm's own sum, without its checks
            mujoco.mju_quat2Mat(R_now, obj_quat)
            turned = max(turned, _rotation_deg(R_held_T @ R_now_3))
            if moved > 3 * params.hold_mm or turned > 3 * params.hold_deg:
                return False
        return True

    fields = [g] + [g + way * params.shake_accel * R_palm[:, axis] for _ in range(params.shakes)
                    for axis in range(3) for way in (1.0, -1.0)]
    durations = [params.gravity_s] + [params.shake_s] * (len(fields) - 1)
    try:
        for field_, seconds in zip(fields, durations, strict=True):
            if not watch(int(round(seconds / params.timestep)), field_):
                break
    finally:
        model.opt.gravity[:] = 0.0
        model.dof_damping[dof:dof + 6] = 0.0
    success = bool(moved <= params.hold_mm and turned <= params.hold_deg and len(pts) > 0)
    problems = []
    if not len(pts):
        problems.append("no contact with the object")
    if pen_mm > params.penetration_tol_mm:
        problems.append(f"interpenetration {pen_mm:.1f} mm > {params.penetration_tol_mm:g} mm")
    never = [f for f, idx in act_of.items() if np.any(sign[idx] != 0) and f not in touching]
    if never:
        problems.append(f"{', '.join(never)} never touched")
    if not success and len(pts):
        problems.append(f"dropped (moved {moved:.0f} mm, turned {turned:.0f}° before the simulation stopped)"
                        if moved > 3 * params.hold_mm or turned > 3 * params.hold_deg
                        else f"moved {moved:.0f} mm, turned {turned:.0f}° (limits {params.hold_mm:g} mm, "
                        f"{params.hold_deg:g}°)")
    return GraspResult(epsilon=eps, success=success, n_contacts=len(pts), max_penetration_mm=pen_mm,
                       moved_mm=moved, turned_deg=turned, touching=touching,
                       verdict="ok" if not problems else "; ".join(problems),
                       seconds=time.process_time() - t_start,
                       step_share=step_s / max(time.perf_counter() - w_start, 1e-12), closing_frame=k90,
                       qpos=qpos_final, object_pose=held, contacts=np.hstack([pts, nrm, mu[:, None]]))
