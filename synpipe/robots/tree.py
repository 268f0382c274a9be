"""Kinematic trees of robot hands and arms: one type, batched forward kinematics and Jacobians.

Pure: arrays in, arrays out, no I/O.

Conventions
-----------
- Units inside are metres and radians.  Degrees and millimetres appear only at the edges
  (:meth:`DHLink.from_mm_deg`, :func:`synpipe.robots.models.graspit_hand`), and those say so.
- Every joint is revolute and is written ``T_joint = pre @ Rot(axis, q) @ post``:

  * a standard Denavit-Hartenberg link (theta offset, d, a, alpha) is
    ``Rz(theta_offset + q) Tz(d) Tx(a) Rx(alpha)``, i.e. ``pre = Rz(theta_offset)``,
    ``axis = z`` and ``post = Tz(d) Tx(a) Rx(alpha)`` (the convention of roboticstoolbox's
    ``RevoluteDH`` and of GraspIt's ``DHTransform``);
  * a URDF-style joint is ``pre = T(xyz) R(rpy)`` (``R = Rz(yaw) Ry(pitch) Rx(roll)``),
    ``axis`` as given and ``post = I``.

- A tree is a set of *chains* (one per finger, or one arm).  Each chain has a fixed base pose
  in the root frame (palm or robot base); a joint's parent is an earlier joint (any chain) or,
  for a chain's first joint, the chain base.  *Tips* (fingertips, flange) are fixed frames
  attached after a joint.
- Couplings are linear, ``q = S @ m + q0`` with ``S`` of shape (n_joints, n_motors): passive
  tendons, URDF mimic joints and under-actuation (seed 004, eq. 1).  Without a coupling,
  ``S = I`` and ``q0 = 0``, so motors are joints.
- Frames are 4x4 homogeneous transforms ``T`` with ``T @ [x, 1]`` mapping child coordinates
  into parent (root) coordinates.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from synpipe.errors import ConfigError

__all__ = [
    "Coupling",
    "DHChain",
    "DHLink",
    "KinematicTree",
    "OriginJoint",
    "RobotModelError",
    "Tip",
    "coupling_from_mimic",
    "rotation_from_rpy",
    "transform",
    "tree_from_dh",
    "tree_from_joint_origins",
]


class RobotModelError(ConfigError):
    """A robot model is inconsistent: a shape, a limit, a scale or a coupling is wrong.

    The message names the argument, what was expected and what was found.
    """


# ---------------------------------------------------------------------------------------------
# small transform helpers


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1]])


def rotation_from_rpy(rpy: ArrayLike) -> np.ndarray:
    """URDF rotation of roll, pitch, yaw (rad): ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``, shape (3, 3)."""
    r, p, y = (float(v) for v in np.asarray(rpy, dtype=np.float64).reshape(3))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1.0, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1.0, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1.0]])
    return rz @ ry @ rx


def transform(R: ArrayLike | None = None, p: ArrayLike | None = None) -> np.ndarray:
    """4x4 homogeneous transform of a rotation ``R`` (3, 3) and a translation ``p`` (3,) in m."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = np.asarray(R, dtype=np.float64)
    if p is not None:
        T[:3, 3] = np.asarray(p, dtype=np.float64).reshape(3)
    return T


def _rotations(axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rodrigues: rotations about unit ``axes`` (J, 3) by ``angles`` (n, J) -> (n, J, 3, 3)."""
    c = np.cos(angles)[..., None, None]
    s = np.sin(angles)[..., None, None]
    outer = axes[:, :, None] * axes[:, None, :]
    x, y, z = axes[:, 0], axes[:, 1], axes[:, 2]
    zero = np.zeros_like(x)
    skew = np.stack([np.stack([zero, -z, y], -1), np.stack([z, zero, -x], -1),
                     np.stack([-y, x, zero], -1)], -2)
    return c * np.eye(3) + (1.0 - c) * outer + s * skew


# ---------------------------------------------------------------------------------------------
# specification records (the two front doors)


@dataclass(frozen=True)
class DHLink:
    """One revolute link of a standard DH table, in m and rad.

    ``T = Rz(theta_offset + q) Tz(d) Tx(a) Rx(alpha)``; ``lower``/``upper`` limit ``q`` (rad).
    """

    d: float
    theta_offset: float
    a: float
    alpha: float
    lower: float = -np.inf
    upper: float = np.inf
    name: str = ""

    @classmethod
    def from_mm_deg(cls, d_mm: float, theta_offset_deg: float, a_mm: float, alpha_deg: float,
                    lower_deg: float = -np.inf, upper_deg: float = np.inf,
                    name: str = "") -> DHLink:
        """The edge for printed tables: lengths in mm, angles in degrees, stored in m and rad."""
        return cls(d=d_mm * 1e-3, theta_offset=float(np.deg2rad(theta_offset_deg)), a=a_mm * 1e-3,
                   alpha=float(np.deg2rad(alpha_deg)), lower=float(np.deg2rad(lower_deg)),
                   upper=float(np.deg2rad(upper_deg)), name=name)


@dataclass(frozen=True)
class DHChain:
    """A serial DH chain (one finger or an arm).

    ``base`` (4, 4) places the chain's frame 0 in the root frame; ``tip`` (4, 4) places the tip
    (fingertip, flange) in the last link frame (identity: the tip is the last DH frame).
    """

    name: str
    links: tuple[DHLink, ...]
    base: np.ndarray = field(default_factory=lambda: np.eye(4))
    tip: np.ndarray = field(default_factory=lambda: np.eye(4))


@dataclass(frozen=True)
class OriginJoint:
    """A URDF-style revolute joint: origin ``xyz`` (m) and ``rpy`` (rad) in the parent frame.

    ``parent`` names the parent joint, or is ``None`` for the first joint of ``chain``.
    """

    name: str
    parent: str | None
    chain: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower: float = -np.inf
    upper: float = np.inf


@dataclass(frozen=True)
class Tip:
    """A tip frame fixed to the child frame of joint ``parent``: offset ``xyz`` (m), ``rpy`` (rad)."""

    name: str
    parent: str
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True, eq=False)
class Coupling:
    """Linear joint coupling ``q = S @ m + q0``.

    Attributes
    ----------
    S : ndarray, shape (n_joints, n_motors)
    q0 : ndarray, shape (n_joints,)
        Joint values (rad) at zero motor position.
    motor_names : tuple of str, length n_motors
    motor_lower, motor_upper : ndarray, shape (n_motors,) or None
        Motor limits; ``None`` derives them from the joint limits of the rows that depend on
        a single motor (see :meth:`KinematicTree.with_coupling`).
    """

    S: np.ndarray
    q0: np.ndarray | None = None
    motor_names: tuple[str, ...] | None = None
    motor_lower: np.ndarray | None = None
    motor_upper: np.ndarray | None = None


def coupling_from_mimic(joint_names: Sequence[str], actuated: Sequence[str],
                        mimic: Mapping[str, tuple[str, float, float]]) -> Coupling:
    """Coupling of URDF mimic joints: ``q_j = multiplier * q_master + offset``.

    Parameters
    ----------
    joint_names : sequence of str, length n_joints
        The tree's joints, in order.
    actuated : sequence of str, length n_motors
        The joints that are motors (their own value is the motor value).
    mimic : mapping joint name -> (master joint name, multiplier, offset in rad)

    Returns
    -------
    Coupling
        ``S`` has one 1 per actuated joint and the multiplier in the master's column for each
        mimic joint; a joint neither actuated nor mimic has a zero row (fixed at ``q0``).
    """
    index = {n: i for i, n in enumerate(actuated)}
    S = np.zeros((len(joint_names), len(actuated)))
    q0 = np.zeros(len(joint_names))
    for j, name in enumerate(joint_names):
        if name in index:
            S[j, index[name]] = 1.0
        elif name in mimic:
            master, mult, off = mimic[name]
            if master not in index:
                raise RobotModelError(f"mimic joint {name!r}: expected its master among the actuated "
                                      f"joints {list(actuated)}, got {master!r}")
            S[j, index[master]] = mult
            q0[j] = off
    return Coupling(S=S, q0=q0, motor_names=tuple(actuated))


# ---------------------------------------------------------------------------------------------
# the tree


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=a.dtype, copy=True)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class KinematicTree:
    """A robot as chains of revolute joints, with limits, a linear coupling and tip frames.

    Build it with :func:`tree_from_dh` or :func:`tree_from_joint_origins`; the fields are the
    arrays those compute, checked on construction and read-only.

    Attributes
    ----------
    name : str
    joint_names : tuple of str, length n_joints
    parents : ndarray of int, shape (n_joints,)
        Parent joint index (< own index), or -1 for a chain's first joint.
    chain_of_joint : ndarray of int, shape (n_joints,)
    chain_names : tuple of str, length n_chains
    bases : ndarray, shape (n_chains, 4, 4)
        Chain base poses in the root frame (m).  Not scaled by :meth:`scaled`.
    pre, post : ndarray, shape (n_joints, 4, 4)
    axes : ndarray, shape (n_joints, 3)
        Unit joint axes in the frame after ``pre``.
    lower, upper : ndarray, shape (n_joints,)
        Joint limits (rad); infinite where there is none.
    tip_names : tuple of str, length n_tips
    tip_parents : ndarray of int, shape (n_tips,)
    tip_offsets : ndarray, shape (n_tips, 4, 4)
    S : ndarray, shape (n_joints, n_motors)
    q0 : ndarray, shape (n_joints,)
    motor_names : tuple of str, length n_motors
    motor_lower, motor_upper : ndarray, shape (n_motors,)
    source : str
        Where the numbers come from (paper, table, file).
    """

    name: str
    joint_names: tuple[str, ...]
    parents: np.ndarray
    chain_of_joint: np.ndarray
    chain_names: tuple[str, ...]
    bases: np.ndarray
    pre: np.ndarray
    axes: np.ndarray
    post: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    tip_names: tuple[str, ...]
    tip_parents: np.ndarray
    tip_offsets: np.ndarray
    S: np.ndarray
    q0: np.ndarray
    motor_names: tuple[str, ...]
    motor_lower: np.ndarray
    motor_upper: np.ndarray
    source: str = ""

    def __post_init__(self) -> None:
        nj = len(self.joint_names)
        if nj == 0:
            raise RobotModelError(f"robot {self.name!r}: expected at least one joint, got none")
        if len(set(self.joint_names)) != nj:
            raise RobotModelError(f"robot {self.name!r}: joint names must be unique, got "
                                  f"{list(self.joint_names)}")
        nc = len(self.chain_names)
        shapes = {"parents": (nj,), "chain_of_joint": (nj,), "bases": (nc, 4, 4),
                  "pre": (nj, 4, 4), "axes": (nj, 3), "post": (nj, 4, 4), "lower": (nj,),
                  "upper": (nj,), "tip_parents": (len(self.tip_names),),
                  "tip_offsets": (len(self.tip_names), 4, 4), "q0": (nj,)}
        for key, shape in shapes.items():
            val = np.asarray(getattr(self, key))
            if val.shape != shape:
                raise RobotModelError(f"robot {self.name!r}: expected {key} of shape {shape}, "
                                      f"got {val.shape}")
        S = np.asarray(self.S, dtype=np.float64)
        if S.ndim != 2 or S.shape[0] != nj:
            raise RobotModelError(f"robot {self.name!r}: expected a coupling matrix S of shape "
                                  f"(n_joints={nj}, n_motors), got {S.shape}")
        nm = S.shape[1]
        if nm == 0:
            raise RobotModelError(f"robot {self.name!r}: expected at least one motor column in S, got 0")
        if len(self.motor_names) != nm:
            raise RobotModelError(f"robot {self.name!r}: expected {nm} motor names (columns of S), "
                                  f"got {len(self.motor_names)}")
        for key in ("motor_lower", "motor_upper"):
            if np.asarray(getattr(self, key)).shape != (nm,):
                raise RobotModelError(f"robot {self.name!r}: expected {key} of shape ({nm},), "
                                      f"got {np.asarray(getattr(self, key)).shape}")
        for key in ("S", "q0", "pre", "post", "bases", "axes", "tip_offsets"):
            if not np.all(np.isfinite(np.asarray(getattr(self, key), dtype=np.float64))):
                raise RobotModelError(f"robot {self.name!r}: expected finite values in {key}, got NaN/inf")
        parents = np.asarray(self.parents)
        if np.any(parents >= np.arange(nj)) or np.any(parents < -1):
            bad = int(np.nonzero((parents >= np.arange(nj)) | (parents < -1))[0][0])
            raise RobotModelError(f"robot {self.name!r}: joint {self.joint_names[bad]!r} must have an "
                                  f"earlier joint (or -1) as parent, got index {int(parents[bad])}")
        chains = np.asarray(self.chain_of_joint)
        if np.any((chains < 0) | (chains >= nc)):
            raise RobotModelError(f"robot {self.name!r}: chain_of_joint must index {nc} chains, "
                                  f"got {chains.tolist()}")
        tp = np.asarray(self.tip_parents)
        if np.any((tp < 0) | (tp >= nj)):
            raise RobotModelError(f"robot {self.name!r}: tip parents must index {nj} joints, "
                                  f"got {tp.tolist()}")
        for lo_key, hi_key, names in (("lower", "upper", self.joint_names),
                                      ("motor_lower", "motor_upper", self.motor_names)):
            lo = np.asarray(getattr(self, lo_key), dtype=np.float64)
            hi = np.asarray(getattr(self, hi_key), dtype=np.float64)
            bad_idx = np.nonzero(~(lo <= hi))[0]
            if bad_idx.size:
                k = int(bad_idx[0])
                raise RobotModelError(f"robot {self.name!r}: expected {lo_key} <= {hi_key} for "
                                      f"{names[k]!r}, got [{lo[k]}, {hi[k]}]")
        norms = np.linalg.norm(np.asarray(self.axes, dtype=np.float64), axis=1)
        if np.any(np.abs(norms - 1.0) > 1e-9):
            k = int(np.argmax(np.abs(norms - 1.0)))
            raise RobotModelError(f"robot {self.name!r}: expected a unit axis for "
                                  f"{self.joint_names[k]!r}, got norm {norms[k]}")
        for key in ("parents", "chain_of_joint", "tip_parents"):
            object.__setattr__(self, key, _readonly(np.asarray(getattr(self, key), dtype=np.intp)))
        for key in ("bases", "pre", "axes", "post", "lower", "upper", "tip_offsets", "S", "q0",
                    "motor_lower", "motor_upper"):
            object.__setattr__(self, key, _readonly(np.asarray(getattr(self, key), dtype=np.float64)))
        # derived, cached: depth levels (joints that can be composed at once) and ancestry
        depth = np.zeros(nj, dtype=np.intp)
        for j in range(nj):
            depth[j] = 0 if parents[j] < 0 else depth[parents[j]] + 1
        levels = tuple(_readonly(np.nonzero(depth == k)[0]) for k in range(int(depth.max()) + 1))
        ancestors = np.zeros((len(self.tip_names), nj), dtype=bool)
        for t, j in enumerate(self.tip_parents):
            k = int(j)
            while k >= 0:
                ancestors[t, k] = True
                k = int(parents[k])
        parent_ext = np.where(parents < 0, chains, nc + parents)
        object.__setattr__(self, "_levels", levels)
        object.__setattr__(self, "_tip_ancestors", _readonly(ancestors))
        object.__setattr__(self, "_parent_ext", _readonly(parent_ext))

    # ------------------------------------------------------------------ sizes
    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def n_motors(self) -> int:
        return int(self.S.shape[1])

    @property
    def n_tips(self) -> int:
        return len(self.tip_names)

    @property
    def n_chains(self) -> int:
        return len(self.chain_names)

    @property
    def tip_ancestors(self) -> np.ndarray:
        """bool, shape (n_tips, n_joints): joint j moves tip t."""
        out: np.ndarray = self._tip_ancestors  # type: ignore[attr-defined]
        return out

    def tip_path(self, tip: int) -> np.ndarray:
        """Joint indices from the chain root to tip ``tip``'s parent joint (the joints that move it)."""
        if not 0 <= tip < self.n_tips:
            raise RobotModelError(f"robot {self.name!r}: expected a tip index in [0, {self.n_tips}), "
                                  f"got {tip}")
        path: list[int] = []
        k = int(self.tip_parents[tip])
        while k >= 0:
            path.append(k)
            k = int(self.parents[k])
        return np.array(path[::-1], dtype=np.intp)

    def tip_index(self, name: str) -> int:
        """Index of the tip called ``name``."""
        if name not in self.tip_names:
            raise RobotModelError(f"robot {self.name!r}: expected a tip in {list(self.tip_names)}, "
                                  f"got {name!r}")
        return self.tip_names.index(name)

    # ------------------------------------------------------------------ input checks
    def check_joints(self, q: ArrayLike) -> np.ndarray:
        """Validate joint values: shape (n_frames, n_joints) (or (n_joints,) for one frame)."""
        return _check_2d(q, self.n_joints, "joint values q", "n_joints")

    def check_motors(self, m: ArrayLike) -> np.ndarray:
        """Validate motor values: shape (n_frames, n_motors) (or (n_motors,) for one frame)."""
        return _check_2d(m, self.n_motors, "motor values m", "n_motors")

    # ------------------------------------------------------------------ coupling
    def joints_from_motors(self, m: ArrayLike) -> np.ndarray:
        """``q = S m + q0``: motors (n_frames, n_motors) -> joints (n_frames, n_joints), rad."""
        mm = self.check_motors(m)
        return mm @ self.S.T + self.q0

    def motors_from_joints(self, q: ArrayLike) -> np.ndarray:
        """Least-squares motors of joints, ``m = S^+ (q - q0)``, shape (n_frames, n_motors).

        Exact when ``q`` lies in the coupling's range (e.g. it was made by
        :meth:`joints_from_motors`); see :meth:`coupling_residual` to check.
        """
        qq = self.check_joints(q)
        return (qq - self.q0) @ np.linalg.pinv(self.S).T

    def coupling_residual(self, q: ArrayLike) -> np.ndarray:
        """``|q - (S m + q0)|`` per frame for the least-squares ``m``: 0 when ``q`` obeys the coupling."""
        qq = self.check_joints(q)
        back = self.joints_from_motors(self.motors_from_joints(qq))
        out: np.ndarray = np.linalg.norm(qq - back, axis=1)
        return out

    def with_coupling(self, coupling: Coupling) -> KinematicTree:
        """The same geometry with another coupling ``q = S m + q0``.

        Motor limits not given are derived from the joint limits: for every row of ``S`` with a
        single non-zero entry ``s`` (the joint depends on one motor), the motor must keep the
        joint within its limits, ``(lower - q0) / s .. (upper - q0) / s`` (swapped for
        ``s < 0``), intersected over such rows.  Rows that mix several motors do not bound a
        motor; a motor in no such row is unbounded.
        """
        S = np.asarray(coupling.S, dtype=np.float64)
        if S.ndim != 2 or S.shape[0] != self.n_joints or S.shape[1] == 0:
            raise RobotModelError(f"robot {self.name!r}: expected a coupling matrix S of shape "
                                  f"(n_joints={self.n_joints}, n_motors), got {S.shape}")
        nm = S.shape[1]
        q0 = np.zeros(self.n_joints) if coupling.q0 is None else np.asarray(coupling.q0, dtype=np.float64)
        if q0.shape != (self.n_joints,):
            raise RobotModelError(f"robot {self.name!r}: expected q0 of shape ({self.n_joints},), "
                                  f"got {q0.shape}")
        names = coupling.motor_names or tuple(f"m{k}" for k in range(nm))
        lo, hi = _motor_limits_from_joint_limits(S, q0, self.lower, self.upper)
        if coupling.motor_lower is not None:
            lo = np.asarray(coupling.motor_lower, dtype=np.float64)
        if coupling.motor_upper is not None:
            hi = np.asarray(coupling.motor_upper, dtype=np.float64)
        return dataclasses.replace(self, S=S, q0=q0, motor_names=tuple(names), motor_lower=lo,
                                   motor_upper=hi)

    # ------------------------------------------------------------------ scaling
    def scaled(self, factors: float | Mapping[str, float]) -> KinematicTree:
        """Per-subject scaling: every DH length (d, a) of a chain times its factor (seed 004, 2.1).

        "The scaling of the robotic hand kinematics is obtained by multiplication of the D-H
        parameters for the ratio between the lengths of human and robotic fingers."  The
        translations of a chain's ``pre``/``post`` transforms and of its tips are multiplied;
        the chain bases (where the fingers sit on the palm) are not.

        Parameters
        ----------
        factors : float or mapping chain name -> float
            One factor for every chain, or one per named chain (others stay 1).  Must be > 0.
        """
        if isinstance(factors, Mapping):
            unknown = sorted(set(factors) - set(self.chain_names))
            if unknown:
                raise RobotModelError(f"robot {self.name!r}: expected scale factors for chains in "
                                      f"{list(self.chain_names)}, got unknown {unknown}")
            f = np.array([float(factors.get(c, 1.0)) for c in self.chain_names])
        else:
            f = np.full(self.n_chains, float(factors))
        bad = np.nonzero(~(np.isfinite(f) & (f > 0)))[0]
        if bad.size:
            k = int(bad[0])
            raise RobotModelError(f"robot {self.name!r}: expected a finite scale factor > 0 for chain "
                                  f"{self.chain_names[k]!r}, got {f[k]}")
        per_joint = f[self.chain_of_joint]
        pre = np.array(self.pre)
        post = np.array(self.post)
        # a chain's first joint (its parent the base or a joint of another chain) keeps where
        # it sits on the palm; only the finger's own links grow
        first = (self.parents < 0) | (self.chain_of_joint[np.maximum(self.parents, 0)] != self.chain_of_joint)
        pre[:, :3, 3] *= np.where(first, 1.0, per_joint)[:, None]
        post[:, :3, 3] *= per_joint[:, None]
        tips = np.array(self.tip_offsets)
        tips[:, :3, 3] *= f[self.chain_of_joint[self.tip_parents]][:, None]
        return dataclasses.replace(self, pre=pre, post=post, tip_offsets=tips)

    # ------------------------------------------------------------------ kinematics
    def _forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pivot frames (before each joint's rotation) and joint frames, both (n, J, 4, 4)."""
        n = q.shape[0]
        nc = self.n_chains
        rot = np.zeros((n, self.n_joints, 4, 4))
        rot[:, :, :3, :3] = _rotations(self.axes, q)
        rot[:, :, 3, 3] = 1.0
        moving = rot @ self.post
        ext = np.empty((n, nc + self.n_joints, 4, 4))
        ext[:, :nc] = self.bases
        pivots = np.empty((n, self.n_joints, 4, 4))
        parent_ext: np.ndarray = self._parent_ext  # type: ignore[attr-defined]
        for idx in self._levels:  # type: ignore[attr-defined]
            # one batched product per depth level: all fingers and frames at once
            piv = ext[:, parent_ext[idx]] @ self.pre[idx]
            pivots[:, idx] = piv
            ext[:, nc + idx] = piv @ moving[:, idx]
        return pivots, ext[:, nc:]

    def joint_frames(self, q: ArrayLike) -> np.ndarray:
        """Pose of every joint's child frame in the root frame.

        Parameters
        ----------
        q : ndarray, shape (n_frames, n_joints)
            Joint angles (rad).

        Returns
        -------
        ndarray, shape (n_frames, n_joints, 4, 4)
        """
        return self._forward(self.check_joints(q))[1]

    def joint_pivots(self, q: ArrayLike) -> np.ndarray:
        """Where every joint rotates (its frame before the rotation), root frame, m.

        Parameters
        ----------
        q : ndarray, shape (n_frames, n_joints)

        Returns
        -------
        ndarray, shape (n_frames, n_joints, 3)
            With :meth:`fk`, the points to draw each chain through (pivot of its first joint,
            ..., pivot of its last joint, tip).
        """
        out: np.ndarray = self._forward(self.check_joints(q))[0][:, :, :3, 3]
        return out

    def fk_poses(self, q: ArrayLike) -> np.ndarray:
        """Tip poses in the root frame.

        Parameters
        ----------
        q : ndarray, shape (n_frames, n_joints)
            Joint angles (rad).

        Returns
        -------
        ndarray, shape (n_frames, n_tips, 4, 4)
            Translations in m.
        """
        frames = self._forward(self.check_joints(q))[1]
        out: np.ndarray = frames[:, self.tip_parents] @ self.tip_offsets
        return out

    def fk(self, q: ArrayLike) -> np.ndarray:
        """Tip positions in the root frame.

        Parameters
        ----------
        q : ndarray, shape (n_frames, n_joints)
            Joint angles (rad).

        Returns
        -------
        ndarray, shape (n_frames, n_tips, 3)
            Metres.
        """
        return self.fk_poses(q)[:, :, :3, 3]

    def fk_and_jacobian(self, q: ArrayLike, *, angular: bool = False
                        ) -> tuple[np.ndarray, np.ndarray]:
        """Tip poses and their geometric Jacobians w.r.t. the joints (analytic).

        For a joint ``j`` that moves tip ``t``, with world axis ``w_j`` and pivot ``o_j``, the
        linear rows are ``w_j x (p_t - o_j)`` and the angular rows ``w_j``; other entries are
        exactly 0 (so that independent fingers give exactly block-diagonal systems).

        Parameters
        ----------
        q : ndarray, shape (n_frames, n_joints)
            Joint angles (rad).
        angular : bool
            Also return the angular rows.

        Returns
        -------
        poses : ndarray, shape (n_frames, n_tips, 4, 4)
        jac : ndarray, shape (n_frames, n_tips, 3, n_joints), or (n_frames, n_tips, 6, n_joints)
            with ``angular=True`` (linear rows first).  Linear rows in m/rad, angular in rad/rad.
        """
        qq = self.check_joints(q)
        pivots, frames = self._forward(qq)
        poses = frames[:, self.tip_parents] @ self.tip_offsets
        w = np.einsum("njab,jb->nja", pivots[:, :, :3, :3], self.axes)  # (n, J, 3)
        o = pivots[:, :, :3, 3]
        p = poses[:, :, :3, 3]  # (n, T, 3)
        lin = np.cross(w[:, None, :, :], p[:, :, None, :] - o[:, None, :, :])  # (n, T, J, 3)
        mask = self.tip_ancestors[None, :, :, None]
        lin = np.where(mask, lin, 0.0)
        if angular:
            ang = np.where(mask, np.broadcast_to(w[:, None], lin.shape), 0.0)
            jac = np.concatenate([lin, ang], axis=-1)
        else:
            jac = lin
        return poses, np.ascontiguousarray(np.swapaxes(jac, -1, -2))

    def jacobian(self, q: ArrayLike, *, angular: bool = False) -> np.ndarray:
        """Geometric Jacobian of the tips w.r.t. the joints; see :meth:`fk_and_jacobian`.

        Returns
        -------
        ndarray, shape (n_frames, n_tips, 3, n_joints) (or 6 rows with ``angular=True``)
        """
        return self.fk_and_jacobian(q, angular=angular)[1]

    def motor_jacobian(self, m: ArrayLike, *, angular: bool = False) -> np.ndarray:
        """Jacobian w.r.t. the motors, ``J_hs = J_h S`` (seed 004, eqs. 2-3).

        Parameters
        ----------
        m : ndarray, shape (n_frames, n_motors)

        Returns
        -------
        ndarray, shape (n_frames, n_tips, 3, n_motors) (or 6 rows with ``angular=True``)
        """
        jac = self.jacobian(self.joints_from_motors(m), angular=angular)
        out: np.ndarray = jac @ self.S
        return out

    def clip_motors(self, m: ArrayLike) -> np.ndarray:
        """Motors clamped into ``[motor_lower, motor_upper]``, shape (n_frames, n_motors)."""
        return np.clip(self.check_motors(m), self.motor_lower, self.motor_upper)

    def motor_blocks(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Independent sub-problems: groups of (tips, motors) that share no motor.

        Two tips are in one block when a motor moves both (the SVH finger spread couples
        index, ring and little finger).  Motors that move no tip form blocks without tips.

        Returns
        -------
        list of (tip indices, motor indices), ndarray of int each
        """
        dep = (self.tip_ancestors.astype(np.float64) @ (np.abs(self.S) > 0)) > 0  # (T, M)
        nt, nm = dep.shape
        parent = list(range(nt + nm))

        def find(i: int) -> int:
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        for t, k in zip(*np.nonzero(dep), strict=True):
            a, b = find(int(t)), find(nt + int(k))
            if a != b:
                parent[b] = a
        groups: dict[int, tuple[list[int], list[int]]] = {}
        for i in range(nt + nm):
            g = groups.setdefault(find(i), ([], []))
            (g[0] if i < nt else g[1]).append(i if i < nt else i - nt)
        return [(np.array(t, dtype=np.intp), np.array(m, dtype=np.intp))
                for t, m in groups.values()]


def _check_2d(x: ArrayLike, n: int, what: str, dim: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != n:
        raise RobotModelError(f"expected {what} of shape (n_frames, {dim}={n}), got {np.shape(x)}")
    return a


def _motor_limits_from_joint_limits(S: np.ndarray, q0: np.ndarray, lower: np.ndarray,
                                    upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    nm = S.shape[1]
    lo = np.full(nm, -np.inf)
    hi = np.full(nm, np.inf)
    nz = np.abs(S) > 0
    for j in np.nonzero(nz.sum(axis=1) == 1)[0]:
        k = int(np.nonzero(nz[j])[0][0])
        s = S[j, k]
        a, b = (lower[j] - q0[j]) / s, (upper[j] - q0[j]) / s
        if s < 0:
            a, b = b, a
        lo[k] = max(lo[k], a)
        hi[k] = min(hi[k], b)
    bad = np.nonzero(lo > hi)[0]
    if bad.size:
        k = int(bad[0])
        raise RobotModelError(f"coupling: the joint limits leave motor {k} no feasible range, got "
                              f"[{lo[k]}, {hi[k]}]")
    return lo, hi


def _finish(name: str, joint_names: list[str], parents: list[int], chain_of: list[int],
            chain_names: list[str], bases: list[np.ndarray], pre: list[np.ndarray],
            axes: list[np.ndarray], post: list[np.ndarray], lower: list[float],
            upper: list[float], tip_names: list[str], tip_parents: list[int],
            tip_offsets: list[np.ndarray], coupling: Coupling | None, source: str) -> KinematicTree:
    nj = len(joint_names)
    lo = np.asarray(lower, dtype=np.float64)
    hi = np.asarray(upper, dtype=np.float64)
    tree = KinematicTree(
        name=name, joint_names=tuple(joint_names), parents=np.asarray(parents, dtype=np.intp),
        chain_of_joint=np.asarray(chain_of, dtype=np.intp), chain_names=tuple(chain_names),
        bases=np.asarray(bases, dtype=np.float64).reshape(len(chain_names), 4, 4),
        pre=np.asarray(pre, dtype=np.float64).reshape(nj, 4, 4),
        axes=np.asarray(axes, dtype=np.float64).reshape(nj, 3),
        post=np.asarray(post, dtype=np.float64).reshape(nj, 4, 4), lower=lo, upper=hi,
        tip_names=tuple(tip_names), tip_parents=np.asarray(tip_parents, dtype=np.intp),
        tip_offsets=np.asarray(tip_offsets, dtype=np.float64).reshape(len(tip_names), 4, 4),
        S=np.eye(nj), q0=np.zeros(nj), motor_names=tuple(joint_names), motor_lower=lo,
        motor_upper=hi, source=source)
    return tree if coupling is None else tree.with_coupling(coupling)


def tree_from_dh(chains: Sequence[DHChain], *, name: str = "robot", coupling: Coupling | None = None,
                 source: str = "") -> KinematicTree:
    """A tree of independent serial DH chains, one tip at the end of each chain.

    Parameters
    ----------
    chains : sequence of DHChain
        Link lengths in m and angles in rad (use :meth:`DHLink.from_mm_deg` at the edge).
    coupling : Coupling, optional
        ``q = S m + q0`` over the joints in chain order; identity if omitted.

    Returns
    -------
    KinematicTree
        Joints named ``<chain>_<link name or 1-based index>``; tips named after the chains.
    """
    joint_names: list[str] = []
    parents: list[int] = []
    chain_of: list[int] = []
    pre: list[np.ndarray] = []
    post: list[np.ndarray] = []
    axes: list[np.ndarray] = []
    lower: list[float] = []
    upper: list[float] = []
    tips: list[int] = []
    tip_offsets: list[np.ndarray] = []
    bases: list[np.ndarray] = []
    if not chains:
        raise RobotModelError(f"robot {name!r}: expected at least one DH chain, got none")
    for c, chain in enumerate(chains):
        if not chain.links:
            raise RobotModelError(f"robot {name!r}: chain {chain.name!r} has no links")
        base = np.asarray(chain.base, dtype=np.float64)
        tip = np.asarray(chain.tip, dtype=np.float64)
        if base.shape != (4, 4) or tip.shape != (4, 4):
            raise RobotModelError(f"robot {name!r}: chain {chain.name!r}: expected 4x4 base and tip, got "
                                  f"{base.shape} and {tip.shape}")
        bases.append(base)
        for i, link in enumerate(chain.links):
            vals = (link.d, link.theta_offset, link.a, link.alpha)
            if not all(np.isfinite(v) for v in vals):
                raise RobotModelError(f"robot {name!r}: chain {chain.name!r} link {i + 1}: expected "
                                      f"finite d, theta, a, alpha, got {vals}")
            joint_names.append(f"{chain.name}_{link.name or i + 1}")
            parents.append(-1 if i == 0 else len(joint_names) - 2)
            chain_of.append(c)
            pre.append(_rz(link.theta_offset))
            axes.append(np.array([0.0, 0.0, 1.0]))
            tz = np.eye(4)
            tz[2, 3] = link.d
            tx = np.eye(4)
            tx[0, 3] = link.a
            post.append(tz @ tx @ _rx(link.alpha))
            lower.append(link.lower)
            upper.append(link.upper)
        tips.append(len(joint_names) - 1)
        tip_offsets.append(tip)
    return _finish(name, joint_names, parents, chain_of, [c.name for c in chains], bases, pre, axes,
                   post, lower, upper, [c.name for c in chains], tips, tip_offsets, coupling, source)


def tree_from_joint_origins(joints: Sequence[OriginJoint], tips: Sequence[Tip], *,
                            name: str = "robot", bases: Mapping[str, np.ndarray] | None = None,
                            coupling: Coupling | None = None, source: str = "") -> KinematicTree:
    """A tree from URDF-style joints (origin xyz/rpy in the parent joint's child frame, axis).

    Parameters
    ----------
    joints : sequence of OriginJoint
        Parents must come before their children.  Chains are named by the joints' ``chain``.
    tips : sequence of Tip
    bases : mapping chain name -> ndarray (4, 4), optional
        Chain base poses in the root frame (identity by default).
    coupling : Coupling, optional
    """
    names = [j.name for j in joints]
    index: dict[str, int] = {}
    chain_names: list[str] = []
    parents: list[int] = []
    chain_of: list[int] = []
    pre: list[np.ndarray] = []
    axes: list[np.ndarray] = []
    lower: list[float] = []
    upper: list[float] = []
    for j in joints:
        if j.parent is None:
            if j.chain not in chain_names:
                chain_names.append(j.chain)
            parents.append(-1)
        else:
            if j.parent not in index:
                raise RobotModelError(f"robot {name!r}: joint {j.name!r}: expected its parent among the "
                                      f"joints listed before it, got {j.parent!r}")
            parents.append(index[j.parent])
            if j.chain not in chain_names:
                chain_names.append(j.chain)
        chain_of.append(chain_names.index(j.chain))
        index[j.name] = len(index)
        axis = np.asarray(j.axis, dtype=np.float64)
        norm = float(np.linalg.norm(axis))
        if not np.isfinite(norm) or norm == 0.0:
            raise RobotModelError(f"robot {name!r}: joint {j.name!r}: expected a non-zero axis, got {j.axis}")
        axes.append(axis / norm)
        pre.append(transform(rotation_from_rpy(j.rpy), j.xyz))
        lower.append(j.lower)
        upper.append(j.upper)
    tip_parents: list[int] = []
    tip_offsets: list[np.ndarray] = []
    for t in tips:
        if t.parent not in index:
            raise RobotModelError(f"robot {name!r}: tip {t.name!r}: expected a parent joint in {names}, "
                                  f"got {t.parent!r}")
        tip_parents.append(index[t.parent])
        tip_offsets.append(transform(rotation_from_rpy(t.rpy), t.xyz))
    bases = dict(bases or {})
    unknown = sorted(set(bases) - set(chain_names))
    if unknown:
        raise RobotModelError(f"robot {name!r}: bases given for unknown chains {unknown}; chains are "
                              f"{chain_names}")
    base_list = [np.asarray(bases.get(c, np.eye(4)), dtype=np.float64) for c in chain_names]
    post = [np.eye(4) for _ in joints]
    return _finish(name, names, parents, chain_of, chain_names, base_list, pre, axes, post, lower,
                   upper, [t.name for t in tips], tip_parents, tip_offsets, coupling, source)
