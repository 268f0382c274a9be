"""Batched closed-loop inverse kinematics (CLIK): fingertips for hands, orientations for arms.

Pure: arrays in, arrays out.  Everything is vectorised over frames; Python loops run only
over iterations, warm-start levels and (for the arm) the two sub-problems.

Hands (seeds 003 and 004, 2.1)
------------------------------
Position-only targets, one 3-vector per tip.  The unknowns are the *motors* ``m``; the
coupling is in the Jacobian, ``J_hs = J_h S`` (seed 004, eqs. 2-3), so an under-actuated
hand (SVH: 20 joints, 9 motors) is solved in motor space and every answer obeys the coupling.

Method: damped least squares with Levenberg-Marquardt step control,
``dm = (J^T J + lambda (diag(J^T J) + eps I))^-1 J^T e``, accepted only if it lowers the
squared error, else ``lambda`` grows (x10) and the step is retried; accepted steps shrink it
(x0.3).  Joint limits: every step is *clamped* to the motor box (a projected LM step); motor
bounds come from the model (see :meth:`KinematicTree.with_coupling`).  A motor that ends on
a bound is reported in ``at_limit``.

Independent fingers: the tips and motors split into blocks that share no motor
(:meth:`KinematicTree.motor_blocks`; for the SVH the spread motor ties index, ring and little
finger into one block).  The Jacobian is exactly block diagonal, so one batched solve per
iteration solves every block independently; damping, acceptance, convergence and freezing are
per (frame, block).

Warm start, all frames at once: frames are solved in strided levels, ``0, 64, 128, ...``
first, then ``16, 32, 48, 80, ...``, then multiples of 4, then the rest; each level is one
vectorised solve.  Each (frame, block) of a level starts from the solution of the nearest
earlier frame of a coarser level (at most ``stride`` frames back) when that block converged
there and its tips are nearer the targets than the cold start's; where that warm start is
not much nearer than the cold start (all of the first level), the start is the nearest (by
tip distance) of the cold start and a seeded pool of random motor vectors inside the limits
(inset from the bounds), shared by all frames.  This warm-starts every frame from a frame
before it without a sequential sweep.  Blocks that fail to converge are retried from the cold
start and from seeded random starts inside the limits, all attempts in one batch, keeping the
best (converged first, then the smaller error).

Kinematics per chain: the joints after the last non-parallel axis of a chain (a finger's
flexion joints) are evaluated as a planar chain (running angle sums, in-plane suffix sums for
the Jacobian), the joints before it with 3x4 frame products; the problems of a batch lie on
the last, contiguous array axis (see :class:`_Planar`).

Never a silent wrong answer: every frame carries a :class:`ClikStatus`, the per-tip residual
(m), the iteration count and the limit hits.  A frame with a NaN or infinite target in a
block gets NaN motors for that block and ``INVALID_TARGET``; a target the hand cannot reach
ends ``NOT_CONVERGED`` with its residual.  :meth:`ClikResult.require_converged` turns any
such frame into a :class:`RetargetError`.

Arm (seed 004, 2.4)
-------------------
Two CLIKs on orientation targets: the first three joints from the upper-arm orientation,
then the last four from the hand orientation, the elbow redundancy resolved in the null
space of the second Jacobian so that the robot's elbow joint follows the human elbow angle
(eq. 9), with the task-priority form of the null-space projection (Siciliano and Slotine
1991): ``dq = J^+ e + (J_2 N)^+ (k (q_elbow* - q_elbow) - J_2 J^+ e)``, ``N = I - J^+ J``,
``J_2 = e_elbow^T``.

Continuity (issue 15): a recording is one trajectory, solved in time order, each frame from
the previous frame's solution and with a lowest-priority null-space task that keeps the
redundant roll (A1/A3 at A2 = 0, A5/A7 at A6 = 0, the only places where the solutions are a
continuum) near the previous frame and away from the limits (:func:`solve_arm`,
``warm_start="sequential"``).  Apart from that, every frame's exact solutions are finite: the
twins ``(q1 + pi, -q2, q3 + pi)`` of the spherical shoulder and wrist (and 2 pi shifts);
:func:`arm_branches` picks the twin of every frame over the whole trajectory (dynamic
programming: least excess of the steps over 0.2 rad), and :func:`arm_steps` flags each step
that is still larger, with what forces it: the targets themselves, a singularity, a limit.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import ArrayLike

from synpipe.core.kinematics import angle_between, matrix_from_quaternion
from synpipe.errors import StageError
from synpipe.robots.tree import KinematicTree, RobotModelError

__all__ = [
    "ArmResult",
    "ArmSteps",
    "ClikResult",
    "ClikStatus",
    "RetargetError",
    "StepReason",
    "arm_branch_candidates",
    "arm_branches",
    "arm_steps",
    "arm_targets_from_quaternions",
    "solve_arm",
    "solve_arm_trajectories",
    "solve_fingertips",
    "solve_from",
]


class RetargetError(StageError):
    """Targets cannot be retargeted (bad shape, or frames that did not converge when required)."""


class ClikStatus(IntEnum):
    """Per-frame outcome of a CLIK solve."""

    CONVERGED = 0
    NOT_CONVERGED = 1  # residual above tolerance after max_iter or a stall (unreachable, limits)
    INVALID_TARGET = 2  # NaN / inf in a target of the frame


@dataclass(frozen=True, eq=False)
class ClikResult:
    """Per-frame result of :func:`solve_fingertips`.

    Attributes
    ----------
    motors : ndarray, shape (n_frames, n_motors)
        NaN for the motors of a block whose target was invalid.
    joints : ndarray, shape (n_frames, n_joints)
        ``S motors + q0`` (rad).
    residual : ndarray, shape (n_frames, n_tips)
        Distance between reached and target tip (m); NaN where the target was invalid.
    status : ndarray of int8, shape (n_frames,)
        :class:`ClikStatus` values, the worst over the frame's blocks.
    iterations : ndarray of int, shape (n_frames,)
        LM iterations of the frame's slowest block (restarts included).
    at_limit : ndarray of bool, shape (n_frames, n_motors)
        Motor on its lower or upper bound at the solution.
    tol : float
        Convergence tolerance on every tip's distance (m).
    """

    motors: np.ndarray
    joints: np.ndarray
    residual: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    at_limit: np.ndarray
    tol: float

    @classmethod
    def of(cls, tree: KinematicTree, motors: np.ndarray, residual: np.ndarray, status: np.ndarray,
           iterations: np.ndarray, tol: float) -> ClikResult:
        """The result of ``motors`` on ``tree``: joints by the coupling, limit hits from the motor
        bounds (a motor with lower == upper is fixed by design, GraspIt's locked DOFs, not a hit;
        NaN motors hit nothing)."""
        m = motors
        lo, hi = tree.motor_lower, tree.motor_upper
        span = np.maximum(np.abs(m), 1.0) * 1e-12
        at_limit = ((np.isfinite(lo) & (m - lo <= span)) | (np.isfinite(hi) & (hi - m <= span))) & (lo < hi)
        return cls(motors=m, joints=m @ tree.S.T + tree.q0, residual=residual, status=status,
                   iterations=iterations, at_limit=at_limit & np.isfinite(m), tol=float(tol))

    @property
    def converged(self) -> np.ndarray:
        """bool, shape (n_frames,)."""
        out: np.ndarray = self.status == ClikStatus.CONVERGED
        return out

    def rows(self, frames: slice) -> ClikResult:
        """The result of these frames only."""
        return ClikResult(motors=self.motors[frames], joints=self.joints[frames],
                          residual=self.residual[frames], status=self.status[frames],
                          iterations=self.iterations[frames], at_limit=self.at_limit[frames], tol=self.tol)

    @property
    def n_limit_hits(self) -> np.ndarray:
        """Number of motors on a bound, shape (n_frames,)."""
        out: np.ndarray = self.at_limit.sum(axis=1)
        return out

    def require_converged(self) -> ClikResult:
        """Return self, or raise :class:`RetargetError` naming the first frames that failed."""
        bad = np.nonzero(self.status != ClikStatus.CONVERGED)[0]
        if bad.size:
            f = int(bad[0])
            res = self.residual[f]
            worst = float(np.nanmax(res)) * 1e3 if np.any(np.isfinite(res)) else float("nan")
            raise RetargetError(
                f"frame {f}: expected every fingertip within {self.tol * 1e3:.3g} mm of its target, got "
                f"{ClikStatus(int(self.status[f])).name} (max residual {worst:.3g} mm); "
                f"{bad.size} of {self.status.size} frames failed, first {bad[:10].tolist()}")
        return self


def _check_targets(targets: ArrayLike, n_tips: int) -> np.ndarray:
    x = np.asarray(targets, dtype=np.float64)
    if x.ndim == 2 and x.shape == (n_tips, 3):
        x = x[None]
    if x.ndim != 3 or x.shape[1:] != (n_tips, 3):
        raise RetargetError(f"expected fingertip targets of shape (n_frames, n_tips={n_tips}, 3), "
                            f"got {np.shape(targets)}")
    return x


def _cold_start(tree: KinematicTree, initial: ArrayLike | None) -> np.ndarray:
    if initial is not None:
        m0 = np.asarray(initial, dtype=np.float64)
        if m0.shape != (tree.n_motors,):
            raise RetargetError(f"expected an initial motor vector of shape ({tree.n_motors},), "
                                f"got {m0.shape}")
        if not np.all(np.isfinite(m0)):
            raise RetargetError("expected a finite initial motor vector, got NaN/inf")
        return np.clip(m0, tree.motor_lower, tree.motor_upper)
    lo, hi = tree.motor_lower, tree.motor_upper
    mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
    return np.clip(mid, lo, hi)


class _Blocks:
    """Index maps of the independent (tips, motors) blocks."""

    def __init__(self, tree: KinematicTree) -> None:
        blocks = tree.motor_blocks()
        self.n = len(blocks)
        self.tip_block = np.zeros(tree.n_tips, dtype=np.intp)
        self.motor_block = np.zeros(tree.n_motors, dtype=np.intp)
        self.tip_onehot = np.zeros((tree.n_tips, self.n))
        for b, (tips, motors) in enumerate(blocks):
            self.tip_block[tips] = b
            self.motor_block[motors] = b
            self.tip_onehot[tips, b] = 1.0
        self.has_tips = self.tip_onehot.sum(axis=0) > 0

    def validity(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Targets (n, T, 3) -> tips with a finite target (n, T), blocks whose tips all have one (n, B)."""
        finite_tip = np.all(np.isfinite(x), axis=2)
        return finite_tip, (~finite_tip).astype(np.float64) @ self.tip_onehot == 0

    def max_per_block(self, tip_values: np.ndarray) -> np.ndarray:
        """(r, T) -> (r, B): max over the block's tips (0 for blocks without tips)."""
        masked = np.where(self.tip_onehot[None].astype(bool), tip_values[:, :, None], -np.inf)
        out = masked.max(axis=1)
        out = np.where(self.has_tips[None], out, 0.0)
        return out


def _eval(tree: KinematicTree, m: np.ndarray, targets: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Error (r, T, 3), squared tip error (r, T) and motor Jacobian (r, T, 3, M)."""
    poses, jac = tree.fk_and_jacobian(m @ tree.S.T + tree.q0)
    err = targets - poses[:, :, :3, 3]
    jm = jac @ tree.S
    return err, np.sum(err * err, axis=-1), jm


def _lm_dense(tree: KinematicTree, blocks: _Blocks, targets: np.ndarray, m_init: np.ndarray,
              valid: np.ndarray, tol: float, max_iter: int, weights: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Projected LM on all given frames at once, on the whole-hand Jacobian (reference solver).

    Same method and per-block semantics as :func:`_lm_blocks`, which is what
    :func:`solve_fingertips` uses; kept to check it against.

    Returns motors (n, M), squared tip errors (n, T), iterations (n, B), converged (n, B).
    """
    n = targets.shape[0]
    lo, hi = tree.motor_lower, tree.motor_upper
    safe_targets = np.where(np.isfinite(targets), targets, 0.0)
    m = np.clip(m_init, lo, hi)
    err, sq, jm = _eval(tree, m, safe_targets)
    lam = np.full((n, blocks.n), 1e-3)
    iters = np.zeros((n, blocks.n), dtype=np.intp)
    conv = blocks.max_per_block(sq) < tol * tol
    stalled = np.zeros_like(conv)
    mb = blocks.motor_block
    tb = blocks.tip_block
    w = np.ones(tree.n_tips) if weights is None else weights
    sw = np.sqrt(w)
    for _ in range(max_iter):
        active = valid & ~conv & ~stalled
        rows = np.nonzero(active.any(axis=1))[0]
        if rows.size == 0:
            break
        act = active[rows]
        J = (jm[rows] * sw[None, :, None, None]).reshape(rows.size, 3 * tree.n_tips, tree.n_motors)
        e = (err[rows] * sw[None, :, None]).reshape(rows.size, 3 * tree.n_tips)
        JtJ = np.einsum("rki,rkj->rij", J, J)
        g = np.einsum("rki,rk->ri", J, e)
        # active set: a motor on a bound that the gradient pushes further out is held there,
        # so that the step slides along the bound instead of being clamped back to it
        mr = m[rows]
        held = ((mr <= lo) & (g < 0)) | ((mr >= hi) & (g > 0))
        keep = ~held
        JtJ = JtJ * (keep[:, :, None] & keep[:, None, :])
        g = np.where(keep, g, 0.0)
        diag = np.diagonal(JtJ, axis1=1, axis2=2)
        damp = lam[rows][:, mb] * (diag + 1e-9) + held
        A = JtJ + damp[:, :, None] * np.eye(tree.n_motors)
        dm = np.linalg.solve(A, g[:, :, None])[:, :, 0]
        dm = np.where(act[:, mb], dm, 0.0)
        m_c = np.clip(m[rows] + dm, lo, hi)
        err_c, sq_c, jm_c = _eval(tree, m_c, safe_targets[rows])
        old = (sq[rows] * w) @ blocks.tip_onehot
        new = (sq_c * w) @ blocks.tip_onehot
        accept = act & (new < old)
        # a step that no longer moves anything (clamped at a bound, or converged to a
        # non-zero residual): the block is stalled, further iterations cannot help
        moved = np.abs(m_c - m[rows])
        step = np.zeros((rows.size, blocks.n))
        np.maximum.at(step.T, mb, moved.T)
        acc_m = accept[:, mb]
        acc_t = accept[:, tb]
        m[rows] = np.where(acc_m, m_c, m[rows])
        err[rows] = np.where(acc_t[:, :, None], err_c, err[rows])
        sq[rows] = np.where(acc_t, sq_c, sq[rows])
        jm[rows] = np.where(acc_t[:, :, None, None], jm_c, jm[rows])
        lam_r = lam[rows]
        lam[rows] = np.where(act, np.where(accept, np.maximum(lam_r * 0.3, 1e-12),
                                           lam_r * 10.0), lam_r)
        iters[rows] += act
        conv[rows] = blocks.max_per_block(sq[rows]) < tol * tol
        stalled[rows] |= act & ((lam[rows] > 1e8) | (step < 1e-15) | (accept & (old - new <= _FTOL * old)))
    return m, sq, iters, conv


class _Group:
    """Blocks of one shape (``T`` tips, ``K`` motors), padded to one chain length ``L``.

    Every tip is solved along its own serial chain (root to tip), written with the joint
    rotations about z: ``P_0 = C_0``, ``P_{l+1} = P_l Rz(q_l) C_{l+1}``, tip ``= P_L`` (3x4 top
    rows), where ``C_0 = base pre_0 R_0``, ``C_l = R_{l-1}^T post_{l-1} pre_l R_l``,
    ``C_L = R_{L-1}^T post_{L-1} tip`` and ``R_l`` turns z onto joint ``l``'s axis
    (``Rot(a, q) = R_a Rz(q) R_a^T``).  Chains shorter than ``L`` are padded at the root with
    fixed identity joints (zero coupling rows), so the padding moves nothing.
    """

    def __init__(self, tree: KinematicTree, ids: list[int],
                 blocks: list[tuple[np.ndarray, np.ndarray]]) -> None:
        self.ids = np.array(ids, dtype=np.intp)  # global block indices
        self.tips = np.stack([blocks[b][0] for b in ids])  # (G, T)
        self.motors = np.stack([blocks[b][1] for b in ids])  # (G, K)
        G, T = self.tips.shape
        K = self.motors.shape[1]
        paths = [[tree.tip_path(int(t)) for t in self.tips[g]] for g in range(G)]
        L = max(len(p) for row in paths for p in row)
        self.G, self.T, self.K, self.L = G, T, K, L
        C = np.zeros((G, L + 1, T, 4, 4))
        Sb = np.zeros((G, T, L, K))
        q0 = np.zeros((G, T, L))
        for g in range(G):
            col = {int(k): i for i, k in enumerate(self.motors[g])}
            for t in range(T):
                path = paths[g][t]
                pad = L - len(path)
                M = np.array(tree.bases[tree.chain_of_joint[path[0]]])
                for lv in range(L):
                    if lv < pad:
                        C[g, lv, t] = M
                        M = np.eye(4)
                        continue
                    j = int(path[lv - pad])
                    R = _frame_onto(tree.axes[j])
                    C[g, lv, t] = M @ tree.pre[j] @ R
                    M = R.T @ tree.post[j]
                    q0[g, t, lv] = tree.q0[j]
                    for k in np.nonzero(tree.S[j])[0]:
                        Sb[g, t, lv, col[int(k)]] = tree.S[j, k]
                C[g, L, t] = M @ tree.tip_offsets[int(self.tips[g, t])]
        self.C = C[..., :3, :]  # (G, L+1, T, 3, 4): the constant bottom row is dropped
        self.C4 = np.ascontiguousarray(C)
        self.Sb = Sb
        # (G, L*T, K) and (G, L*T): joint values in (lv, t) order from the motors
        self.Sflat = np.ascontiguousarray(Sb.transpose(0, 2, 1, 3).reshape(G, L * T, K))
        self.q0flat = np.ascontiguousarray(q0.transpose(0, 2, 1).reshape(G, L * T))
        self.identity = L == K and T == 1 and bool(np.all(Sb == np.eye(K)))
        self.lo = tree.motor_lower[self.motors]  # (G, K)
        self.hi = tree.motor_upper[self.motors]


_POOL = 4  # the warm-start pool holds _POOL * n_candidates random motor vectors
_NULL_STEP = 0.1  # largest self-motion step (rad per motor) of the null-space pass
_RESTART_GAIN = 0.64  # a restart that does not converge replaces a frame below this x its sq. error
#: A problem whose accepted LM step lowers its (weighted) squared tip error by no more than this
#: fraction has stalled at a local minimum (MINPACK's relative-reduction test, ``ftol``): on a
#: target out of the robot's reach (most Kinect frames on a real hand) the iterations after it
#: still crawl at ~1e-12 relative gains until lambda or the step underflow, 2.6x the iterations
#: on the demo's SVH frames for the same residuals (mean 10.5110 against 10.5112 mm).
_FTOL = 1e-10
_SMALL = 48  # below this many problems, fewer numpy calls beat cheaper ones


def _frame_onto(axis: np.ndarray) -> np.ndarray:
    """A rotation (4x4) whose z column is the unit ``axis``; the identity for +z."""
    z = np.asarray(axis, dtype=np.float64)
    if z[0] == 0.0 and z[1] == 0.0 and z[2] > 0:
        return np.eye(4)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    return T


_GROUPS: weakref.WeakKeyDictionary[KinematicTree, list[_Group]] = weakref.WeakKeyDictionary()


def _groups(tree: KinematicTree) -> list[_Group]:
    """The tree's blocks with tips, grouped by shape (cached per tree)."""
    out = _GROUPS.get(tree)
    if out is None:
        blocks = tree.motor_blocks()
        shapes: dict[tuple[int, int], list[int]] = {}
        for b, (tips, motors) in enumerate(blocks):
            if tips.size:
                shapes.setdefault((tips.size, motors.size), []).append(b)
        out = [_Group(tree, ids, blocks) for ids in shapes.values()]
        _GROUPS[tree] = out
    return out


def _segments(blk: np.ndarray, G: int) -> list[tuple[int, int, int]]:
    """(block, start, stop) of the runs of a sorted block-id array."""
    if G == 1:
        return [(0, 0, blk.size)]
    cuts = np.searchsorted(blk, np.arange(G + 1)).tolist()
    return [(g, cuts[g], cuts[g + 1]) for g in range(G) if cuts[g + 1] > cuts[g]]


def _group_eval(grp: _Group, m: np.ndarray, blk: np.ndarray, x: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Error (T, n, 3), squared tip error (T, n) and motor Jacobian (T, n, 3, K) of n problems.

    ``blk`` (sorted) is each problem's block within the group, ``x`` (T, n, 3) its targets.
    """
    n = m.shape[0]
    T, L, K = grp.T, grp.L, grp.K
    small = n < _SMALL and grp.G > 1
    segs = [(0, 0, n)] if small else _segments(blk, grp.G)
    if small:  # few problems: per-problem constants in one batched product, not per block
        q = (np.matmul(grp.Sflat[blk], m[:, :, None])[:, :, 0] + grp.q0flat[blk]).T
    else:
        q = np.empty((L * T, n))
        for g, a, b in segs:
            np.matmul(grp.Sflat[g], m[a:b].T, out=q[:, a:b])
            q[:, a:b] += grp.q0flat[g][:, None]
    c = np.cos(q).reshape(L, T, n, 1)
    s = np.sin(q).reshape(L, T, n, 1)
    P = np.empty((T, n, 3, 4))
    Y = np.empty((T, n, 3, 4))
    W = np.empty((T, n, 3, L))  # world joint axes
    Org = np.empty((T, n, 3, L))  # world joint origins
    if small:
        P[:] = grp.C[blk, 0].transpose(1, 0, 2, 3)
    else:
        for g, a, b in segs:
            P[:, a:b] = grp.C[g, 0][:, None]
    for lv in range(L):
        W[..., lv] = P[..., 2]
        Org[..., lv] = P[..., 3]
        cl, sl = c[lv], s[lv]
        np.multiply(cl, P[..., 0], out=Y[..., 0])
        Y[..., 0] += sl * P[..., 1]
        np.multiply(cl, P[..., 1], out=Y[..., 1])
        Y[..., 1] -= sl * P[..., 0]
        Y[..., 2:] = P[..., 2:]
        C4 = grp.C4[:, lv + 1]
        if small:
            np.matmul(Y, C4[blk].transpose(1, 0, 2, 3), out=P)
            continue
        for g, a, b in segs:
            for t in range(T):
                np.matmul(Y[t, a:b].reshape(-1, 4), C4[g, t], out=P[t, a:b].reshape(-1, 4))
    p = P[..., 3]  # (T, n, 3)
    e = x - p
    sq = np.einsum("tnr,tnr->tn", e, e)
    d = p[..., None] - Org  # (T, n, 3, L)
    Jq = np.empty((T, n, 3, L))
    Jq[:, :, 0] = W[:, :, 1] * d[:, :, 2] - W[:, :, 2] * d[:, :, 1]
    Jq[:, :, 1] = W[:, :, 2] * d[:, :, 0] - W[:, :, 0] * d[:, :, 2]
    Jq[:, :, 2] = W[:, :, 0] * d[:, :, 1] - W[:, :, 1] * d[:, :, 0]
    if grp.identity:
        return e, sq, Jq
    if small:
        return e, sq, np.matmul(Jq, grp.Sb[blk].transpose(1, 0, 2, 3))
    J = np.empty((T, n, 3, K))
    for g, a, b in segs:
        for t in range(T):
            np.matmul(Jq[t, a:b].reshape(-1, L), grp.Sb[g, t], out=J[t, a:b].reshape(-1, K))
    return e, sq, J


def _spd_solve(A: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Solve the symmetric positive definite systems ``A x = g``: A (K, K, n), g (K, n).

    Closed-form Cholesky unrolled over the (small) size K and vectorised over n problems.
    A pivot that rounding makes non-positive is floored (the damped systems are SPD).
    """
    K = A.shape[0]
    Lm: list[list[np.ndarray]] = [[A[0, 0]] * K for _ in range(K)]
    inv: list[np.ndarray] = []
    for j in range(K):
        d = A[j, j].copy()
        for k in range(j):
            d -= Lm[j][k] * Lm[j][k]
        ij = 1.0 / np.sqrt(np.maximum(d, 1e-300))
        inv.append(ij)
        for i in range(j + 1, K):
            v = A[i, j].copy()
            for k in range(j):
                v -= Lm[i][k] * Lm[j][k]
            v *= ij
            Lm[i][j] = v
    y: list[np.ndarray] = []
    for i in range(K):
        v = g[i].copy()
        for k in range(i):
            v -= Lm[i][k] * y[k]
        v *= inv[i]
        y.append(v)
    out = np.empty_like(g)
    for i in range(K - 1, -1, -1):
        v = y[i].copy()
        for k in range(i + 1, K):
            v -= Lm[k][i] * out[k]
        v *= inv[i]
        out[i] = v
    return out


def _is_zrot(C: np.ndarray) -> bool:
    """True if the 4x4 ``C`` rotates about z only (its z axis and its z row are z)."""
    return bool(np.allclose(C[:3, 2], (0.0, 0.0, 1.0), atol=1e-12)
                and np.allclose(C[2, :3], (0.0, 0.0, 1.0), atol=1e-12))


class _Planar:
    """A group's chains as a general prefix and a planar suffix, for :func:`_planar_eval`.

    Split at joint ``a``: ``C_{a+1} .. C_{L-1}`` of every chain rotate about z only, so joints
    ``a .. L-1`` have parallel axes (the flexion joints of a finger).  The prefix frames are
    products of 3x4 matrices (``P_1 = c_0 U + s_0 V + W`` from the constant ``P_0``); in the
    frame ``P_a`` the suffix is planar: with ``Theta_k = sum_{i=a..k} (q_i + phi_i)`` (``phi_i``
    the z-rotation of ``C_i``) the tip is ``sum_k Rz(Theta_k) d_{k+1}`` (``d`` the translations
    of ``C_{a+1} .. C_L``) and joint ``l``'s Jacobian column is ``z x`` the suffix sum from
    ``l``.  Constants are per block (leading axis ``G``), gathered per problem by the solver.
    """

    def __init__(self, grp: _Group) -> None:
        G, T, L = grp.G, grp.T, grp.L
        C4 = grp.C4  # (G, L+1, T, 4, 4)
        a = L - 1
        while a > 0 and all(_is_zrot(C4[g, a, t]) for g in range(G) for t in range(T)):
            a -= 1
        self.a, self.Ls = a, L - a
        Ez = np.diag([1.0, 1.0, 0.0, 0.0])
        Fz = np.zeros((4, 4))
        Fz[0, 1], Fz[1, 0] = -1.0, 1.0
        Gz = np.diag([0.0, 0.0, 1.0, 1.0])
        top = C4[:, :, :, :3, :]  # (G, L+1, T, 3, 4)
        # per block constants, the trailing axis is the tip: (G, ..., T)
        if a == 0:
            self.P0 = np.moveaxis(top[:, 0], 1, -1)  # (G, 3, 4, T): P_a itself
        else:
            C0, C1 = C4[:, 0], C4[:, 1]  # (G, T, 4, 4)
            # P_1 = C_0 Rz(q_0) C_1 = c_0 U + s_0 V + W: (G, 3, 4, 3, T)
            UVW = np.stack([C0 @ Ez @ C1, C0 @ Fz @ C1, C0 @ Gz @ C1], axis=-1)[:, :, :3]  # (G,T,3,4,3)
            self.UVW = np.moveaxis(UVW, 1, -1)
            self.w0 = np.moveaxis(C0[..., :3, 2], 1, -1)  # (G, 3, T): joint 0's axis and origin
            self.o0 = np.moveaxis(C0[..., :3, 3], 1, -1)
        self.Cmid = np.moveaxis(C4[:, 2:a + 1], 2, -1) if a >= 2 else None  # (G, a-1, 4, 4, T)
        phi = np.zeros((G, T, self.Ls))
        d = np.zeros((G, T, self.Ls, 3))
        for lv in range(a + 1, L + 1):
            if lv < L:
                phi[:, :, lv - a] = np.arctan2(C4[:, lv, :, 1, 0], C4[:, lv, :, 0, 0])
            d[:, :, lv - a - 1] = C4[:, lv, :, :3, 3]
        q0 = grp.q0flat.reshape(G, L, T).transpose(0, 2, 1).copy()  # (G, T, L)
        q0[:, :, a:] += phi
        self.q0 = q0  # (G, T, L): joint offsets, plus phi on the planar joints
        self.dx, self.dy = d[..., 0], d[..., 1]  # (G, T, Ls)
        self.dz = d[..., 2].sum(axis=-1)  # (G, T)
        # coupling: the union over blocks of the non-zero (t, l, k), weights per block
        nz = np.argwhere(np.any(grp.Sb != 0.0, axis=0))  # (nnz, 3): t, l, k
        self.nnz = [(int(t), int(lv), int(k)) for t, lv, k in nz]
        Sw = grp.Sb[:, nz[:, 0], nz[:, 1], nz[:, 2]] if nz.size else np.zeros((G, 0))  # (G, nnz)
        # a weight that is the same in every block is a float (None for 1), else per problem
        self.Sw = Sw
        self.w_const: list[float | None] = [
            (None if Sw[0, i] == 1.0 else float(Sw[0, i])) if np.all(Sw[:, i] == Sw[0, i]) else np.nan
            for i in range(len(self.nnz))]
        self.identity = grp.identity

    def gather(self, blk: np.ndarray) -> dict[str, np.ndarray]:
        """Per-problem constants (problems on the last axis) of the problems' blocks ``blk``."""
        out: dict[str, np.ndarray] = {}
        names = ["q0", "dx", "dy", "dz", "Sw"] + (["P0"] if self.a == 0 else ["UVW", "w0", "o0"])
        if self.Cmid is not None:
            names.append("Cmid")
        for name in names:
            v = getattr(self, name)[blk]
            out[name] = np.ascontiguousarray(np.moveaxis(v, 0, -1))
        return out


def _planar_eval(pl: _Planar, K: int, m: np.ndarray, x: np.ndarray, c: dict[str, np.ndarray]
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Error (3, T, n), squared tip error (T, n) and motor Jacobian (3, T, K, n) of n problems.

    ``m`` (K, n) motors, ``x`` (3, T, n) targets, ``c`` the problems' constants
    (:meth:`_Planar.gather`).  Problems are on the last, contiguous axis.
    """
    a, Ls = pl.a, pl.Ls
    q = c["q0"].copy()  # (T, L, n)
    Sw = c["Sw"]
    for i, (t, lv, k) in enumerate(pl.nnz):
        w = pl.w_const[i]
        if w is None:
            q[t, lv] += m[k]
        else:
            q[t, lv] += (Sw[i] if w != w else w) * m[k]
    T, L, n = q.shape
    Jq = np.empty((3, T, L, n))
    if a == 0:
        P = c["P0"]
    else:
        f = np.empty((3, T, n))
        np.cos(q[:, 0], out=f[0])
        np.sin(q[:, 0], out=f[1])
        f[2] = 1.0
        P = np.einsum("rjmtn,mtn->rjtn", c["UVW"], f)  # (3, 4, T, n): P_1
        axes, origins = [c["w0"]], [c["o0"]]
        for lv in range(1, a):
            axes.append(P[:, 2])
            origins.append(P[:, 3])
            cl, sl = np.cos(q[:, lv]), np.sin(q[:, lv])
            Y = np.empty((3, 4, T, n))  # P_l Rz(q_l)
            np.multiply(cl, P[:, 0], out=Y[:, 0])
            Y[:, 0] += sl * P[:, 1]
            np.multiply(cl, P[:, 1], out=Y[:, 1])
            Y[:, 1] -= sl * P[:, 0]
            Y[:, 2:] = P[:, 2:]
            P = np.einsum("rktn,kjtn->rjtn", Y, c["Cmid"][lv - 1])
    th = q[:, a:]  # (T, Ls, n): Theta_k, the running sums
    for k in range(1, Ls):
        th[:, k] += th[:, k - 1]
    ct, st = np.cos(th), np.sin(th)
    dx, dy = c["dx"], c["dy"]
    S2 = np.empty((2, T, Ls, n))  # (y, x) of the in-plane vectors from joint l to the tip
    np.multiply(st, dx, out=S2[0])
    S2[0] += ct * dy
    np.multiply(ct, dx, out=S2[1])
    S2[1] -= st * dy
    for k in range(Ls - 2, -1, -1):  # suffix sums
        S2[:, :, k] += S2[:, :, k + 1]
    v = np.empty((4, T, n))
    v[0] = S2[1, :, 0]
    v[1] = S2[0, :, 0]
    v[2] = c["dz"]
    v[3] = 1.0
    p = np.einsum("rjtn,jtn->rtn", P, v)
    S2[0] *= -1.0  # Jacobian columns z x (x, y) = (-y, x)
    Jq[:, :, a:] = np.einsum("rmtn,mtln->rtln", P[:, :2], S2)
    for lv in range(a):
        ax = axes[lv]
        dd = p - origins[lv]
        Jq[0, :, lv] = ax[1] * dd[2] - ax[2] * dd[1]
        Jq[1, :, lv] = ax[2] * dd[0] - ax[0] * dd[2]
        Jq[2, :, lv] = ax[0] * dd[1] - ax[1] * dd[0]
    e = x - p
    sq = np.einsum("rtn,rtn->tn", e, e)
    if pl.identity:
        return e, sq, Jq
    J = np.zeros((3, T, K, n))
    for i, (t, lv, k) in enumerate(pl.nnz):
        w = pl.w_const[i]
        if w is None:
            J[:, t, k] += Jq[:, t, lv]
        else:
            J[:, t, k] += (Sw[i] if w != w else w) * Jq[:, t, lv]
    return e, sq, J


_PLANAR: weakref.WeakKeyDictionary[_Group, _Planar] = weakref.WeakKeyDictionary()


def _planar(grp: _Group) -> _Planar:
    out = _PLANAR.get(grp)
    if out is None:
        out = _PLANAR[grp] = _Planar(grp)
    return out


def _lm_group(grp: _Group, x: np.ndarray, m0: np.ndarray, valid: np.ndarray, tol: float,
              max_iter: int, weights: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Projected LM on a flat batch of (frame, block) problems of one group.

    ``x`` (T, N, 3) targets, ``m0`` (N, K) starts (inside the limits), ``valid`` (N,); problems
    are block-major (``N = G n``).  Internally problems lie on the last, contiguous axis and the
    kinematics are :func:`_planar_eval`'s.  Converged and stalled problems are written out as
    soon as they are done and then only masked; the batch is compacted once a quarter of it is
    done.  ``weights`` (T, N), optional: the tips' weights in the least squares (rows of the error
    and the Jacobian times their square roots); equal weights by default.  Returns motors
    (N, K), squared tip errors (T, N), iterations (N,) and converged (N,).
    """
    N, K = m0.shape
    T = grp.T
    tol2 = tol * tol
    pl = _planar(grp)
    blk = np.repeat(np.arange(grp.G), N // grp.G)
    cst = pl.gather(blk)
    m = np.ascontiguousarray(m0.T)  # (K, N)
    xa = np.ascontiguousarray(x.transpose(2, 0, 1))  # (3, T, N)
    e, out_sq, J = _planar_eval(pl, K, m, xa, cst)
    out_m = m0.copy()
    out_sq = out_sq.copy()
    out_it = np.zeros(N, dtype=np.intp)
    out_conv = out_sq.max(axis=0) < tol2
    idx = np.nonzero(valid & ~out_conv)[0]
    if idx.size == 0:
        return out_m, out_sq, out_it, out_conv
    w = None if weights is None or np.all(weights == weights.flat[0]) else weights[:, idx]
    if idx.size < N:
        m, e, sq, J, xa = m[:, idx], e[..., idx], out_sq[:, idx], J[..., idx], xa[..., idx]
        cst = {k: v[..., idx] for k, v in cst.items()}
        blk = blk[idx]
    else:
        sq = out_sq.copy()
    sw = None if w is None else np.sqrt(w)
    lo = np.ascontiguousarray(grp.lo[blk].T)  # (K, n)
    hi = np.ascontiguousarray(grp.hi[blk].T)
    lam = np.full(idx.size, 1e-3)
    it = np.zeros(idx.size, dtype=np.intp)
    active = np.ones(idx.size, dtype=bool)
    n_off = 0  # done problems still in the batch
    eyeK = np.eye(K, dtype=bool)
    for _ in range(max_iter):
        r = idx.size
        if sw is None:
            J3 = J.reshape(3 * T, K, r)
            e3 = e.reshape(3 * T, r)
        else:
            J3 = (J * sw[None, :, None, :]).reshape(3 * T, K, r)
            e3 = (e * sw[None]).reshape(3 * T, r)
        A = np.einsum("zin,zjn->ijn", J3, J3)  # (K, K, r)
        gv = np.einsum("zin,zn->in", J3, e3)  # (K, r)
        # active set: a motor on a bound that the gradient pushes further out is held there
        held = ((m <= lo) & (gv < 0)) | ((m >= hi) & (gv > 0))  # (K, r)
        if held.any():
            keep = ~held
            A *= keep[:, None] & keep[None, :]
            gv[held] = 0.0
        diag = A[eyeK]  # (K, r)
        A[eyeK] = diag + lam * (diag + 1e-9) + held
        # one solver whatever the batch's size (LAPACK's solve was quicker for a few dozen
        # problems, but rounds otherwise): a problem's result must not depend on which others
        # share its batch (solve_fingertips' segments, the retarget stage's tasks)
        dm = _spd_solve(A, gv)
        m_c = np.clip(m + dm, lo, hi)
        e_c, sq_c, J_c = _planar_eval(pl, K, m_c, xa, cst)
        if w is None:
            f_c, f_o = sq_c.sum(axis=0), sq.sum(axis=0)
        else:
            f_c, f_o = (w * sq_c).sum(axis=0), (w * sq).sum(axis=0)
        accept = f_c < f_o
        if n_off:
            accept &= active
        # a step that no longer moves anything: the problem is stalled
        step = np.abs(m_c - m).max(axis=0)
        tiny = accept & (f_o - f_c <= _FTOL * f_o)
        np.copyto(m, m_c, where=accept)
        np.copyto(e, e_c, where=accept)
        np.copyto(sq, sq_c, where=accept)
        np.copyto(J, J_c, where=accept)
        lam = np.where(accept, np.maximum(lam * 0.3, 1e-12), lam * 10.0)
        it += 1
        conv = sq.max(axis=0) < tol2
        done = conv | (lam > 1e8) | (step < 1e-15) | tiny
        if n_off:
            done &= active
        if not done.any():
            continue
        f = idx[done]
        out_m[f], out_sq[:, f], out_it[f], out_conv[f] = m[:, done].T, sq[:, done], it[done], conv[done]
        active &= ~done
        n_off += int(np.count_nonzero(done))
        if n_off == r:
            return out_m, out_sq, out_it, out_conv
        if 4 * n_off >= r:  # compact
            k = active
            idx, m, e, sq, J, xa = idx[k], m[:, k], e[..., k], sq[:, k], J[..., k], xa[..., k]
            cst = {name: v[..., k] for name, v in cst.items()}
            if w is not None and sw is not None:
                w, sw = w[:, k], sw[:, k]
            lo, hi, lam, it = lo[:, k], hi[:, k], lam[k], it[k]
            active = np.ones(idx.size, dtype=bool)
            n_off = 0
    k = active
    f = idx[k]
    out_m[f], out_sq[:, f], out_it[f] = m[:, k].T, sq[:, k], it[k]
    out_conv[f] = sq[:, k].max(axis=0) < tol2
    return out_m, out_sq, out_it, out_conv


def _lm_blocks(tree: KinematicTree, blocks: _Blocks, targets: np.ndarray, m_init: np.ndarray,
               valid: np.ndarray, tol: float, max_iter: int, weights: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Projected LM on all given frames at once, block by block as flat (frame, block) batches.

    The same method as :func:`_lm_dense` (the Jacobian is exactly block diagonal, so the
    solutions agree), on small per-block systems: per-chain FK and Jacobians, closed-form
    Cholesky solves, and converged problems dropped from the batch.

    Returns motors (n, M), squared tip errors (n, T), iterations (n, B), converged (n, B).
    """
    n = targets.shape[0]
    m_out = np.clip(m_init, tree.motor_lower, tree.motor_upper)
    safe = np.where(np.isfinite(targets), targets, 0.0)
    sq_out = np.zeros((n, tree.n_tips))
    iters = np.zeros((n, blocks.n), dtype=np.intp)
    conv = np.ones((n, blocks.n), dtype=bool)  # a block without tips has nothing to reach
    for grp in _groups(tree):
        G, T, K = grp.G, grp.T, grp.K
        m0 = m_out[:, grp.motors].transpose(1, 0, 2).reshape(G * n, K)
        x = safe[:, grp.tips].transpose(2, 1, 0, 3).reshape(T, G * n, 3)
        val = valid[:, grp.ids].T.reshape(G * n)
        wg = None if weights is None else np.repeat(weights[grp.tips].T, n, axis=1)  # (T, G n)
        mg, sqg, itg, cg = _lm_group(grp, np.ascontiguousarray(x), m0, val, tol, max_iter, wg)
        m_out[:, grp.motors] = mg.reshape(G, n, K).transpose(1, 0, 2)
        sq_out[:, grp.tips] = sqg.reshape(T, G, n).transpose(2, 1, 0)
        iters[:, grp.ids] = itg.reshape(G, n).T
        conv[:, grp.ids] = cg.reshape(G, n).T
    return m_out, sq_out, iters, conv


_LM = Callable[[KinematicTree, _Blocks, np.ndarray, np.ndarray, np.ndarray, float, int,
                np.ndarray | None], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]


def _levels(n: int, stride: int) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """Frames per warm-start level and, for each, the earlier frame it starts from."""
    strides = []
    s = max(1, stride)
    while s > 1:
        strides.append(s)
        s = max(1, s // 4)
    strides.append(1)
    frames = np.arange(n)
    out: list[tuple[np.ndarray, np.ndarray | None]] = [(frames[frames % strides[0] == 0], None)]
    for prev, s in zip(strides[:-1], strides[1:], strict=True):
        f = frames[(frames % s == 0) & (frames % prev != 0)]
        out.append((f, (f // prev) * prev))
    return out


def _segment_lengths(segments: Sequence[int] | None, n: int) -> list[int]:
    """The trajectories' lengths (``[n]`` without segments), checked to cover the ``n`` frames."""
    if segments is None:
        return [n]
    lengths = [int(s) for s in segments]
    if any(s < 0 for s in lengths) or sum(lengths) != n:
        raise RetargetError(f"expected segment lengths >= 0 that sum to the {n} frames, got {lengths}")
    return lengths


def _segment_levels(lengths: Sequence[int], stride: int) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """:func:`_levels` of each trajectory (lengths one after another), merged level by level:
    the frames of a level and their sources, all within the frame's own trajectory."""
    per = [_levels(n, stride) for n in lengths]
    starts = np.cumsum([0, *lengths[:-1]])
    out: list[tuple[np.ndarray, np.ndarray | None]] = []
    for k in range(len(per[0]) if per else 0):
        frames = np.concatenate([lv[k][0] + s for lv, s in zip(per, starts, strict=True)])
        sources = [lv[k][1] for lv in per]
        out.append((frames, None if k == 0 else np.concatenate(
            [src + s for src, s in zip(sources, starts, strict=True) if src is not None])))
    return out


def solve_fingertips(tree: KinematicTree, targets: ArrayLike, *, tol: float = 1e-6,
                     max_iter: int = 100, initial: ArrayLike | None = None, warm_start: bool = True,
                     stride: int = 64, n_restarts: int = 6, n_candidates: int = 32,
                     seed: int = 0, weights: ArrayLike | None = None, rest: ArrayLike | None = None,
                     null_iter: int = 0, segments: Sequence[int] | None = None) -> ClikResult:
    """Motor (and joint) trajectories whose tips reach the targets, all frames at once.

    Parameters
    ----------
    tree : KinematicTree
        Tips in the order of ``targets``' second axis (a hand: five fingertips).
    targets : ndarray, shape (n_frames, n_tips, 3)
        Tip positions in the tree's root frame (m).
    tol : float
        A tip has converged when it is within ``tol`` (m) of its target.
    max_iter : int
        LM iterations per (frame, block) and per attempt.
    initial : ndarray, shape (n_motors,), optional
        Cold-start motors; mid-range of the motor limits (0 where unbounded) by default.
    warm_start : bool
        Start each frame from an earlier frame's solution or the nearest of the cold start and
        a seeded random pool (strided levels, see module doc); otherwise every frame starts
        cold.
    stride : int
        Coarsest warm-start stride.
    n_restarts : int
        Extra attempts for blocks that did not converge: the cold start, then seeded random
        starts in the motor limits, solved together.  The best attempt per block is kept.
    n_candidates : int
        Random candidates per random restart (shared by the frames; each block starts from
        the candidate whose tips are nearest its targets); the warm-start pool holds
        ``4 n_candidates``.
    seed : int
        Seed of the random restarts (the result is deterministic).
    weights : array_like, shape (n_tips,), optional
        Weights > 0 of the tips in the least squares of a block: where the tips of a block
        cannot all be reached (coupled fingers), the heavier ones are reached first.  Each
        tip still converges on its own tolerance.  Equal by default.
    rest, null_iter :
        A redundant hand (more motors than its tips' coordinates, the Shadow's 5-joint thumb)
        reaches a target with a whole family of postures, and which one the LM lands on depends
        on where it started, so neighbouring frames can land far apart.  With ``rest`` (motors,
        shape (n_motors,)) and ``null_iter > 0``, every frame then takes ``null_iter`` steps
        ``dm = J^+ e + k (I - J^+ J)(rest - m)`` (``J`` the weighted motor Jacobian of the
        frame's tips; the self-motion term at most 0.1 rad per motor, ``k`` halved for a block
        after a rejected step), each kept only where it leaves every block's tips no
        farther than before (or within ``tol``): the self-motion is pulled towards ``rest``
        (pick ``rest`` away from the limits, e.g. mid-range), so that every frame ends near
        the same point of its family, whatever its start (Liegeois 1977: gradient projection).
    segments : sequence of int, optional
        The frames are several trajectories one after another, of these lengths (summing to
        ``n_frames``): the warm start stays within each (a frame starts only from earlier
        frames of its own trajectory), so each trajectory's frames get what solving it alone
        gives them (to rounding: numpy's reductions may add in another order for another
        batch size),
        while the LM runs once for all of them (a hand's recordings of the demo: 70 frames
        each, too few for numpy's per-call overhead to be paid once per batch).

    Returns
    -------
    ClikResult
    """
    res = _solve_fingertips(tree, targets, _lm_blocks, tol=tol, max_iter=max_iter, initial=initial,
                            warm_start=warm_start, stride=stride, n_restarts=n_restarts,
                            n_candidates=n_candidates, seed=seed, weights=weights, segments=segments)
    if rest is None or null_iter <= 0:
        return res
    r = np.asarray(rest, dtype=np.float64)
    if r.shape != (tree.n_motors,) or not np.all(np.isfinite(r)):
        raise RetargetError(f"expected a finite rest posture of {tree.n_motors} motors, got shape {r.shape}")
    w = np.ones(tree.n_tips) if weights is None else np.asarray(weights, dtype=np.float64)
    return _towards_rest(tree, _check_targets(targets, tree.n_tips), res, r, w, null_iter)


def solve_from(tree: KinematicTree, targets: ArrayLike, starts: ArrayLike, *, tol: float = 1e-6,
               max_iter: int = 100, weights: ArrayLike | None = None) -> ClikResult:
    """Every frame solved by the LM of :func:`solve_fingertips` from its own start motors.

    No warm start across frames and no restarts: a local solve, e.g. to continue a trajectory
    from the previous frame's solution.  ``starts`` has shape (n_frames, n_motors).
    """
    x = _check_targets(targets, tree.n_tips)
    m0 = tree.clip_motors(starts)
    if m0.shape[0] != x.shape[0]:
        raise RetargetError(f"expected a start for each of the {x.shape[0]} frames, got {m0.shape[0]}")
    w = None if weights is None else np.asarray(weights, dtype=np.float64)
    blocks = _Blocks(tree)
    finite_tip, valid = blocks.validity(x)
    m, sq, iters, conv = _lm_blocks(tree, blocks, x, m0, valid, tol, max_iter, w)
    return _block_result(tree, blocks, m, sq, conv, valid, finite_tip, iters.max(axis=1), tol)


def _towards_rest(tree: KinematicTree, x: np.ndarray, res: ClikResult, rest: np.ndarray, w: np.ndarray,
                  n_iter: int, gain: float = 1.0) -> ClikResult:
    """The null-space pass of :func:`solve_fingertips` (``rest``, ``null_iter``), all frames at once."""
    blocks = _Blocks(tree)
    m = res.motors.copy()
    # a block without a target (NaN motors) stands at rest here and moves nothing: its tips have
    # no target, so zero rows; the other blocks of its frame are pulled as in any frame
    finite_m = np.isfinite(m)
    ok = finite_m.any(axis=1)
    if not ok.any():
        return res
    rows = np.nonzero(ok)[0]
    xs = np.where(np.isfinite(x[rows]), x[rows], 0.0)
    tip_ok = np.all(np.isfinite(x[rows]), axis=2)  # (r, T): tips without a target weigh nothing
    sw = np.sqrt(w)[None, :] * tip_ok
    lo, hi = tree.motor_lower, tree.motor_upper
    mr = np.where(finite_m[rows], m[rows], rest[None])
    err, sq, jm = _eval(tree, mr, xs)
    sq = np.where(tip_ok, sq, 0.0)
    tol2 = res.tol * res.tol
    eye = np.eye(tree.n_motors)
    k = np.full((rows.size, blocks.n), gain)  # per (frame, block): halved on a rejected step
    for _ in range(n_iter):
        J = (jm * sw[:, :, None, None]).reshape(rows.size, 3 * tree.n_tips, tree.n_motors)
        e = (err * sw[:, :, None]).reshape(rows.size, 3 * tree.n_tips)
        Jp = np.linalg.pinv(J, rcond=1e-6)
        pull = np.einsum("rij,rj->ri", eye - Jp @ J, rest[None] - mr)
        # at most _NULL_STEP rad per motor: the first-order self-motion drifts off the target
        # in second order, and the task term can correct only a small drift per step
        scale = np.minimum(1.0, _NULL_STEP / np.maximum(np.abs(pull).max(axis=1, keepdims=True), 1e-12))
        dm = np.einsum("rmk,rk->rm", Jp, e) + k[:, blocks.motor_block] * scale * pull
        m_c = np.clip(mr + dm, lo, hi)
        err_c, sq_c, jm_c = _eval(tree, m_c, xs)
        sq_c = np.where(tip_ok, sq_c, 0.0)
        # per block: no tip farther than before, or all within the tolerance
        worse = (sq_c > np.maximum(sq, tol2) * (1.0 + 1e-9)).astype(np.float64) @ blocks.tip_onehot > 0
        keep = ~worse[:, blocks.motor_block]
        mr = np.where(keep, m_c, mr)
        k = np.where(worse, 0.5 * k, np.minimum(2.0 * k, gain))
        kt = ~worse[:, blocks.tip_block]
        err = np.where(kt[:, :, None], err_c, err)
        sq = np.where(kt, sq_c, sq)
        jm = np.where(kt[:, :, None, None], jm_c, jm)
    m[rows] = np.where(finite_m[rows], mr, np.nan)
    residual = res.residual.copy()
    residual[rows] = np.where(np.isfinite(res.residual[rows]), np.sqrt(sq), np.nan)
    status = res.status.copy()
    conv_now = np.all(~np.isfinite(residual[rows]) | (residual[rows] < res.tol), axis=1)
    upgraded = rows[conv_now & (status[rows] == ClikStatus.NOT_CONVERGED)]
    status[upgraded] = ClikStatus.CONVERGED
    return ClikResult.of(tree, m, residual, status, res.iterations + n_iter, res.tol)


def _block_result(tree: KinematicTree, blocks: _Blocks, m: np.ndarray, sq: np.ndarray, conv: np.ndarray,
                  valid: np.ndarray, finite_tip: np.ndarray, iterations: np.ndarray, tol: float
                  ) -> ClikResult:
    """A :class:`ClikResult` from per-(frame, block) LM outcomes: NaN motors and
    ``INVALID_TARGET`` for blocks with an invalid target, ``NOT_CONVERGED`` for the others that
    missed ``tol``."""
    invalid_m = ~valid[:, blocks.motor_block]
    m = np.where(invalid_m, np.nan, m)
    residual = np.where(finite_tip & valid[:, blocks.tip_block], np.sqrt(sq), np.nan)
    status = np.full(m.shape[0], ClikStatus.CONVERGED, dtype=np.int8)
    status[(~conv & valid).any(axis=1)] = ClikStatus.NOT_CONVERGED
    status[(~valid).any(axis=1)] = ClikStatus.INVALID_TARGET
    return ClikResult.of(tree, m, residual, status, iterations, tol)


def _nearest_start(blocks: _Blocks, x: np.ndarray, cand: np.ndarray, tips: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Per (frame, block) the candidate motors (P, M) whose tips (P, T, 3) are nearest the
    targets x (n, T, 3).

    Returns the starts (n, M) and their squared tip distances per block (n, B) (0 for a
    block without tips).
    """
    n = x.shape[0]
    start = np.empty((n, cand.shape[1]))
    d2_best = np.zeros((n, blocks.n))
    for b in range(blocks.n):
        motors = blocks.motor_block == b
        tb = blocks.tip_block == b
        if not tb.any():
            start[:, motors] = cand[0, motors]
            continue
        xb = x[:, tb].reshape(n, -1)
        cb = tips[:, tb].reshape(cand.shape[0], -1)
        d2 = (cb * cb).sum(axis=1) - 2.0 * (xb @ cb.T)  # (n, P), without the constant |x|^2
        best = np.argmin(d2, axis=1)
        d2_best[:, b] = np.maximum(d2[np.arange(n), best] + (xb * xb).sum(axis=1), 0.0)
        start[:, motors] = cand[best][:, motors]
    return start, d2_best


def _solve_fingertips(tree: KinematicTree, targets: ArrayLike, lm: _LM, *, tol: float, max_iter: int,
                      initial: ArrayLike | None, warm_start: bool, stride: int, n_restarts: int,
                      n_candidates: int, seed: int, weights: ArrayLike | None = None,
                      segments: Sequence[int] | None = None) -> ClikResult:
    """:func:`solve_fingertips` with the LM solver ``lm`` (:func:`_lm_blocks` or :func:`_lm_dense`)."""
    x = _check_targets(targets, tree.n_tips)
    lengths = _segment_lengths(segments, x.shape[0])
    w = None if weights is None else np.asarray(weights, dtype=np.float64)
    if w is not None and (w.shape != (tree.n_tips,) or not np.all(np.isfinite(w) & (w > 0))):
        raise RetargetError(f"expected {tree.n_tips} tip weights > 0, got {np.asarray(weights).tolist()}")
    w_tips = np.ones(tree.n_tips) if w is None else w
    if not (np.isfinite(tol) and tol > 0):
        raise RetargetError(f"expected a tolerance > 0 (m), got {tol}")
    if max_iter < 1:
        raise RetargetError(f"expected max_iter >= 1, got {max_iter}")
    n = x.shape[0]
    blocks = _Blocks(tree)
    cold = _cold_start(tree, initial)
    finite_tip, valid = blocks.validity(x)  # (n, T), (n, B)
    safe = np.where(finite_tip[:, :, None], x, 0.0)
    rng = np.random.default_rng(seed)
    lo, hi = tree.motor_lower, tree.motor_upper
    span_lo = np.where(np.isfinite(lo), lo, cold - np.pi / 2)
    span_hi = np.where(np.isfinite(hi), hi, cold + np.pi / 2)
    m = np.tile(cold, (n, 1))
    sq = np.full((n, tree.n_tips), np.inf)
    iters = np.zeros((n, blocks.n), dtype=np.intp)
    conv = np.zeros((n, blocks.n), dtype=bool)
    cold_tips = tree.fk(cold[None] @ tree.S.T + tree.q0)
    if warm_start:
        levels = _segment_levels(lengths, stride)
        # multi-start seeding: a seeded pool of random motor vectors (inset from the bounds),
        # shared by all frames, for the (frame, block)s whose warm start is not much nearer the
        # target than the cold start (all of them at the first level)
        inset = 0.1 * (span_hi - span_lo)  # starts on a bound stall more often
        pool = rng.uniform(span_lo + inset, span_hi - inset, (_POOL * n_candidates, tree.n_motors))
        pool_tips = tree.fk(pool @ tree.S.T + tree.q0)
    else:
        levels = [(np.arange(n), None)]
    for frames, source in levels:
        if frames.size == 0:
            continue
        xf = safe[frames]
        init, d2c = _nearest_start(blocks, xf, cold[None], cold_tips)
        d2 = d2c
        if source is not None:
            ok = conv[source] & valid[source]  # (f, B)
            dw = np.sum((xf - safe[source]) ** 2, axis=-1) @ blocks.tip_onehot
            use = ok & (dw <= d2c)
            init = np.where(use[:, blocks.motor_block], m[source], init)
            d2 = np.where(use, dw, d2c)
        if warm_start:
            far = np.nonzero((d2 > 0.25 * d2c).any(axis=1))[0]
            if far.size:
                sp, d2p = _nearest_start(blocks, xf[far], pool, pool_tips)
                nearer = d2p < d2[far]
                init[far] = np.where(nearer[:, blocks.motor_block], sp, init[far])
        mf, sqf, itf, cf = lm(tree, blocks, x[frames], init, valid[frames], tol, max_iter, w)
        m[frames], sq[frames], iters[frames], conv[frames] = mf, sqf, itf, cf
    retry = valid & ~conv
    rows = np.nonzero(retry.any(axis=1))[0]
    if rows.size and n_restarts > 0:
        # all restarts at once, one batch of (attempt, frame): the cold start, then starts
        # nearest the targets among n_candidates seeded random motor vectors each
        starts = [np.tile(cold, (rows.size, 1))]
        for _ in range(n_restarts - 1):
            cand = rng.uniform(span_lo, span_hi, (n_candidates, tree.n_motors))
            cand_tips = tree.fk(cand @ tree.S.T + tree.q0)
            starts.append(_nearest_start(blocks, safe[rows], cand, cand_tips)[0])
        na = len(starts)
        redo = retry[rows][:, blocks.motor_block]
        init = np.concatenate([np.where(redo, s, m[rows]) for s in starts])
        val = np.tile(valid[rows] & retry[rows], (na, 1))
        mf, sqf, itf, cf = lm(tree, blocks, np.tile(x[rows], (na, 1, 1)), init, val, tol, max_iter, w)
        mf = mf.reshape(na, rows.size, tree.n_motors)
        sqf = sqf.reshape(na, rows.size, tree.n_tips)
        cf = cf.reshape(na, rows.size, blocks.n)
        # the best attempt per (frame, block): converged first, then the smaller squared error
        key = (sqf * w_tips) @ blocks.tip_onehot + np.where(cf, 0.0, np.inf)
        key = np.where(np.isnan(key), np.inf, key)
        best = np.argmin(key, axis=0)  # (rows, B)
        k_best = np.take_along_axis(key, best[None], axis=0)[0]
        sq_best = np.take_along_axis((sqf * w_tips) @ blocks.tip_onehot, best[None], axis=0)[0]
        cf_best = np.take_along_axis(cf, best[None], axis=0)[0]
        old_sq = (sq[rows] * w_tips) @ blocks.tip_onehot
        old = np.where(conv[rows], 0.0, np.inf) + old_sq
        # a restart that converges is taken; one that does not must lower the squared error by
        # more than a third (the residual by a fifth): a restart lands on another branch of the
        # solutions, and a marginal gain is not worth a jump away from the warm-started frames
        better = retry[rows] & ((k_best < old) | (np.isinf(k_best) & np.isinf(old)
                                                  & (sq_best < _RESTART_GAIN * old_sq)))
        bm = np.take_along_axis(mf, best[:, blocks.motor_block][None], axis=0)[0]
        bs = np.take_along_axis(sqf, best[:, blocks.tip_block][None], axis=0)[0]
        m[rows] = np.where(better[:, blocks.motor_block], bm, m[rows])
        sq[rows] = np.where(better[:, blocks.tip_block], bs, sq[rows])
        conv[rows] = np.where(better, cf_best, conv[rows])
        iters[rows] += itf.reshape(na, rows.size, blocks.n).sum(axis=0) * retry[rows]
    return _block_result(tree, blocks, m, sq, conv, valid, finite_tip, iters.max(axis=1), tol)


# ---------------------------------------------------------------------------------------------
# arm


def _solve_arm_levels(tree: KinematicTree, Ru: np.ndarray, Rh: np.ndarray, el: np.ndarray,
                      q_init: np.ndarray, stride: int, kw: dict[str, object]) -> ArmResult:
    """:func:`solve_arm` level by level, each frame started from an earlier converged frame."""
    n, J = q_init.shape
    fields: dict[str, np.ndarray] = {
        "joints": np.full((n, J), np.nan), "upper_error": np.full(n, np.nan),
        "hand_error": np.full(n, np.nan), "elbow_error": np.full(n, np.nan),
        "status": np.full(n, ClikStatus.INVALID_TARGET, dtype=np.int8),
        "iterations": np.zeros(n, dtype=np.intp), "at_limit": np.zeros((n, J), dtype=bool)}
    for frames, source in _levels(n, stride):
        if frames.size == 0:
            continue
        init = np.array(q_init[frames])
        if source is not None:
            good = fields["status"][source] == ClikStatus.CONVERGED
            init[good] = fields["joints"][source[good]]
        r = solve_arm(tree, Ru[frames], Rh[frames], el[frames], initial=init, warm_start=False,
                      **kw)  # type: ignore[arg-type]
        for name, arr in fields.items():
            arr[frames] = getattr(r, name)
    return ArmResult(**fields)


def arm_branch_candidates(joints: ArrayLike, twins: tuple[tuple[int, int, int], ...], lower: ArrayLike,
                          upper: ArrayLike, ref: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Every joint vector with the same link poses as ``joints``: the twin branches and 2 pi shifts.

    A (roll, pitch, roll) triple of intersecting axes (the KUKA's spherical shoulder A1-A3 and
    wrist A5-A7) reaches every orientation twice, ``(a, b, c)`` and ``(a + pi, -b, c + pi)``;
    a revolute joint also reaches ``q + 2 pi k``.  Candidate ``s`` flips the triples of the bits
    of ``s`` (candidate 0 is ``joints``); each joint is then shifted by the multiple of 2 pi,
    within ``[lower, upper]``, nearest ``ref`` (the joint's own value by default, so only a
    value outside the limits moves).  Infinite limits give the unconstrained candidates.

    Parameters
    ----------
    joints : ndarray, shape (n, n_joints)
    twins : tuple of (roll, pitch, roll) joint indices
    lower, upper : ndarray, shape (n_joints,)
    ref : ndarray, shape (n, n_joints), optional

    Returns
    -------
    candidates : ndarray, shape (n, 2 ** len(twins), n_joints)
    feasible : ndarray of bool, shape (n, 2 ** len(twins))
        Every joint of the candidate inside its limits (False for a NaN row).
    """
    q = np.asarray(joints, dtype=np.float64)
    cands = [q]
    for a, b, c in twins:
        flipped = []
        for x in cands:
            y = x.copy()
            y[:, a] += np.pi
            y[:, b] = -y[:, b]
            y[:, c] += np.pi
            flipped.append(y)
        cands += flipped
    C = np.stack(cands, axis=1)  # (n, S, J)
    r = C if ref is None else np.asarray(ref, dtype=np.float64)[:, None, :]
    lo = np.asarray(lower, dtype=np.float64)[:, None]
    hi = np.asarray(upper, dtype=np.float64)[:, None]
    V = C[..., None] + 2 * np.pi * np.arange(-2, 3)  # (n, S, J, 5)
    with np.errstate(invalid="ignore"):
        d = np.where((V >= lo - 1e-12) & (V <= hi + 1e-12), np.abs(V - r[..., None]), np.inf)
    d = np.where(np.isnan(d), np.inf, d)
    k = np.argmin(d, axis=-1)
    out = np.take_along_axis(V, k[..., None], axis=-1)[..., 0]
    feasible = np.all(np.isfinite(np.take_along_axis(d, k[..., None], axis=-1)[..., 0]), axis=-1)
    return out, feasible


def _check_twins(tree: KinematicTree, twins: tuple[tuple[int, int, int], ...]) -> None:
    """Raise unless every twin flip leaves every tip pose unchanged (checked at seeded joints)."""
    if not twins:
        return
    for t in twins:
        if len(t) != 3 or not all(0 <= j < tree.n_joints for j in t):
            raise RobotModelError(f"robot {tree.name!r}: expected twin triples of joint indices in "
                                  f"[0, {tree.n_joints}), got {t}")
    lo = np.where(np.isfinite(tree.lower), tree.lower, -np.pi)
    hi = np.where(np.isfinite(tree.upper), tree.upper, np.pi)
    q = np.random.default_rng(0).uniform(0.8 * lo, 0.8 * hi, (4, tree.n_joints))
    inf = np.full(tree.n_joints, np.inf)
    C, _ = arm_branch_candidates(q, twins, -inf, inf)
    poses = tree.fk_poses(C.reshape(-1, tree.n_joints)).reshape(4, C.shape[1], tree.n_tips, 4, 4)
    worst = np.max(np.abs(poses - poses[:, :1]), axis=(0, 2, 3, 4))
    if np.any(worst > 1e-9):
        s = int(np.argmax(worst > 1e-9))
        bad = [t for i, t in enumerate(twins) if s >> i & 1]
        raise RobotModelError(f"robot {tree.name!r}: expected the twin (q1 + pi, -q2, q3 + pi) of joints "
                              f"{bad} to keep every tip pose, got a change of {worst[s]:.3g}")


def _nearest_branch(q: np.ndarray, prev: np.ndarray, twins: tuple[tuple[int, int, int], ...],
                    lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Rows of ``q`` moved to their exact twin / 2 pi shift inside the limits nearest ``prev``
    (squared joint distance: separable, so a flip of one triple does not hide a change of the
    other, as the largest change would)."""
    C, feasible = arm_branch_candidates(q, twins, lower, upper, ref=prev)
    D = C - prev[:, None, :]
    key = np.sum(D * D, axis=-1)
    key = np.where(feasible, key, np.inf)
    s = np.argmin(np.where(np.isnan(key), np.inf, key), axis=1)
    best = C[np.arange(q.shape[0]), s]
    return np.where(np.isfinite(key[np.arange(q.shape[0]), s])[:, None], best, q)


def _check_arm(tree: KinematicTree, shoulder_joints: tuple[int, ...], wrist_joints: tuple[int, ...],
               elbow_joint: int) -> None:
    if tree.n_motors != tree.n_joints or not np.allclose(tree.S, np.eye(tree.n_joints)):
        raise RobotModelError(f"robot {tree.name!r}: solve_arm expects an uncoupled arm (S = I), got S "
                              f"of shape {tree.S.shape}")
    for j in (*shoulder_joints, *wrist_joints, elbow_joint):
        if not 0 <= j < tree.n_joints:
            raise RobotModelError(f"robot {tree.name!r}: expected joint indices in "
                                  f"[0, {tree.n_joints}), got {j}")
    if elbow_joint not in wrist_joints:
        raise RobotModelError(f"robot {tree.name!r}: expected the elbow joint {elbow_joint} among the "
                              f"wrist-CLIK joints {wrist_joints}")


def _arm_problem(R_upper: ArrayLike, R_hand: ArrayLike, elbow: ArrayLike
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    Ru = _check_rotations(R_upper, "upper-arm")
    Rh = _check_rotations(R_hand, "hand")
    el = np.asarray(elbow, dtype=np.float64)
    n = Ru.shape[0]
    if Rh.shape[0] != n or el.shape != (n,):
        raise RetargetError(f"expected {n} frames of hand rotations and elbow angles, got "
                            f"{Rh.shape[0]} and {el.shape}")
    return Ru, Rh, el


def solve_arm_trajectories(tree: KinematicTree,
                           trajectories: Sequence[tuple[ArrayLike, ArrayLike, ArrayLike]], *,
                           initial: Sequence[ArrayLike] | ArrayLike | None = None,
                           upper_tip: str = "upper_arm", hand_tip: str = "flange",
                           shoulder_joints: tuple[int, ...] = (0, 1, 2),
                           wrist_joints: tuple[int, ...] = (3, 4, 5, 6), elbow_joint: int = 3,
                           elbow_sign: float = 1.0, tol: float = 1e-8, max_iter: int = 200,
                           null_gain: float = 1.0, n_restarts: int = 6, seed: int = 0,
                           twins: tuple[tuple[int, int, int], ...] = ()) -> list[ArmResult]:
    """:func:`solve_arm` with the sequential warm start on several trajectories at once.

    ``trajectories``: one ``(R_upper, R_hand, elbow)`` per trajectory (the shapes of
    :func:`solve_arm`, any number of frames each); ``initial``: the first frame's start, one
    joint vector for all or one per trajectory (mid-range of the limits by default).  The
    frames of one trajectory are solved in time order as by :func:`solve_arm`; the
    trajectories share each time step's batch (issue 15: batched across recordings, not across
    the frames of one).  Each result is the one :func:`solve_arm` gives that trajectory alone.
    """
    _check_arm(tree, shoulder_joints, wrist_joints, elbow_joint)
    _check_twins(tree, twins)
    problems = [_arm_problem(*t) for t in trajectories]
    lo, hi = tree.lower, tree.upper
    mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
    q0 = mid if initial is None else np.asarray(initial, dtype=np.float64)
    if q0.shape not in ((tree.n_joints,), (len(problems), tree.n_joints)):
        raise RetargetError(f"expected an initial joint vector of shape ({tree.n_joints},) or "
                            f"({len(problems)}, {tree.n_joints}), got {q0.shape}")
    starts = np.broadcast_to(q0, (len(problems), tree.n_joints))
    for tip in (upper_tip, hand_tip):
        tree.tip_index(tip)  # an unknown tip raises here, not at the first time step
    kw: dict[str, object] = {
        "upper_tip": upper_tip, "hand_tip": hand_tip, "shoulder_joints": shoulder_joints,
        "wrist_joints": wrist_joints, "elbow_joint": elbow_joint, "elbow_sign": elbow_sign, "tol": tol,
        "max_iter": max_iter, "null_gain": null_gain, "n_restarts": n_restarts, "seed": seed}
    return _solve_arm_sequential(tree, [p[0] for p in problems], [p[1] for p in problems],
                                 [p[2] for p in problems], list(starts), twins, kw)


def _solve_arm_sequential(tree: KinematicTree, Ru: Sequence[np.ndarray], Rh: Sequence[np.ndarray],
                          el: Sequence[np.ndarray], q_start: Sequence[np.ndarray],
                          twins: tuple[tuple[int, int, int], ...], kw: dict[str, object]) -> list[ArmResult]:
    """:func:`solve_arm` in time order, each frame from (and drawn to) the previous frame's
    solution, for several trajectories at once (one :class:`ArmResult` each).

    A frame is one 7-joint problem (two CLIKs of 3 and 4 joints).  The loop is over time: step
    ``f`` solves frame ``f`` of every trajectory that has one as one batch, and the restarts of
    the frames that did not converge from their previous one as a second batch.  Every row of
    the CLIKs is independent and each trajectory draws its restarts from its own generator
    (seeded with ``seed``), so a trajectory's result does not depend on which others share its
    batches: one by one, the batches would be one row each and Python's loop overhead per
    numpy call (tens of them per iteration) would be all of the cost.
    """
    T, J = len(Ru), tree.n_joints
    lengths = [r.shape[0] for r in Ru]
    out: list[dict[str, np.ndarray]] = [{
        "joints": np.full((n, J), np.nan), "upper_error": np.full(n, np.nan),
        "hand_error": np.full(n, np.nan), "elbow_error": np.full(n, np.nan),
        "status": np.full(n, ClikStatus.INVALID_TARGET, dtype=np.int8),
        "iterations": np.zeros(n, dtype=np.intp), "at_limit": np.zeros((n, J), dtype=bool)}
        for n in lengths]
    tol = float(kw["tol"])  # type: ignore[arg-type]
    ej = int(kw["elbow_joint"])  # type: ignore[call-overload]
    sign = float(kw["elbow_sign"])  # type: ignore[arg-type]
    n_restarts = int(kw["n_restarts"])  # type: ignore[call-overload]
    one = {**kw, "n_restarts": 0}
    rngs = [np.random.default_rng(int(kw["seed"])) for _ in range(T)]  # type: ignore[call-overload]
    lo = np.where(np.isfinite(tree.lower), tree.lower, -np.pi)
    hi = np.where(np.isfinite(tree.upper), tree.upper, np.pi)
    prev = np.array([np.clip(np.asarray(q, dtype=np.float64), tree.lower, tree.upper) for q in q_start])
    prev = prev.reshape(T, J)
    names = tuple(out[0]) if out else ()

    def task(res: ArmResult, goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # the CLIKs' own tasks: the elbow target inside its limits (a human elbow beyond them
        # is a NOT_CONVERGED frame, but no restart can do better)
        de = np.abs(res.joints[:, ej] - goal)
        done = (res.upper_error < tol) & (res.hand_error < tol) & (de < max(tol, 1e-9))
        return done, res.upper_error + res.hand_error + de

    for f in range(max(lengths, default=0)):
        act = np.array([i for i in range(T) if lengths[i] > f], dtype=np.intp)
        ru = np.stack([Ru[i][f] for i in act])
        rh = np.stack([Rh[i][f] for i in act])
        e_f = np.array([el[i][f] for i in act])
        p = prev[act]
        r = solve_arm(tree, ru, rh, e_f, initial=p, rest=p, **one)  # type: ignore[arg-type]
        goal = np.clip(sign * e_f, tree.lower[ej], tree.upper[ej])
        done, cost = task(r, goal)
        valid = r.status != ClikStatus.INVALID_TARGET
        iters = r.iterations.copy()
        # the continuation from the previous frame is stuck (a limit, a singularity): start
        # again from the previous frame's twin branches and from random joints
        stuck = np.nonzero(valid & ~done)[0]
        rr = None
        m = 0
        if stuck.size:
            twin_starts = np.clip(arm_branch_candidates(p[stuck], twins, tree.lower, tree.upper)[0][:, 1:],
                                  tree.lower, tree.upper)  # (stuck, 2^twins - 1, J)
            starts = np.concatenate([twin_starts, np.stack([rngs[act[b]].uniform(lo, hi, (n_restarts, J))
                                                            for b in stuck])], axis=1)
            m = starts.shape[1]
            if m:
                rr = solve_arm(tree, np.repeat(ru[stuck], m, axis=0), np.repeat(rh[stuck], m, axis=0),
                               np.repeat(e_f[stuck], m), initial=starts.reshape(-1, J),
                               rest=np.repeat(p[stuck], m, axis=0), **one)  # type: ignore[arg-type]
                iters[stuck] += rr.iterations.reshape(stuck.size, m).sum(axis=1)
        q_near = _nearest_branch(r.joints, p, twins, tree.lower, tree.upper)
        pick: dict[int, tuple[ArmResult, int, np.ndarray]] = {
            int(b): (r, int(b), q_near[b]) for b in np.nonzero(valid)[0]}
        if rr is not None:
            for s, b in enumerate(stuck.tolist()):
                cand = ArmResult(**{name: np.concatenate([getattr(r, name)[b:b + 1],
                                                          getattr(rr, name)[s * m:(s + 1) * m]])
                                    for name in names})
                d, c = task(cand, np.full(m + 1, goal[b]))
                q_all = _nearest_branch(cand.joints, np.broadcast_to(p[b], cand.joints.shape), twins,
                                        tree.lower, tree.upper)
                if d.any():
                    k = int(np.argmin(np.where(d, np.sum((q_all - p[b]) ** 2, axis=1), np.inf)))
                else:
                    k = int(np.argmin(np.where(np.isnan(c), np.inf, c)))
                pick[b] = (cand, k, q_all[k])
        for b in range(act.size):
            i, fields = act[b], out[act[b]]
            if b not in pick:
                fields["status"][f] = r.status[b]
                continue
            res, row, q_k = pick[b]
            for name, arr in fields.items():
                arr[f] = getattr(res, name)[row]
            fields["joints"][f] = q_k
            fields["at_limit"][f] = (q_k - tree.lower <= 1e-12) | (tree.upper - q_k <= 1e-12)
            fields["iterations"][f] = iters[b]
            prev[i] = q_k
    return [ArmResult(**fields) for fields in out]


def _rotvec_of(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) of rotation matrices (..., 3, 3), robust near pi."""
    tr = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(tr)
    v = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                  R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    s = np.sin(angle)
    small = s < 1e-6
    with np.errstate(invalid="ignore", divide="ignore"):
        generic = v * (angle / (2.0 * np.where(small, 1.0, s)))[..., None]
    out = np.where((small & (angle < 1.0))[..., None], 0.5 * v, generic)
    near_pi = small & (angle >= 1.0)
    if np.any(near_pi):
        # R = 2 a a^T - I at pi: the axis is the column of R + I with the largest norm
        M = R[near_pi] + np.eye(3)
        k = np.argmax(np.linalg.norm(M, axis=-2), axis=-1)
        a = M[np.arange(M.shape[0]), :, k]
        a = a / np.linalg.norm(a, axis=-1, keepdims=True)
        out[near_pi] = a * angle[near_pi][:, None]
    return out


def _check_rotations(R: ArrayLike, what: str) -> np.ndarray:
    r = np.asarray(R, dtype=np.float64)
    if r.ndim != 3 or r.shape[1:] != (3, 3):
        raise RetargetError(f"expected {what} rotations of shape (n_frames, 3, 3), got {np.shape(R)}")
    return r


def arm_targets_from_quaternions(q_upper_arm: ArrayLike, q_forearm: ArrayLike, q_hand: ArrayLike, *,
                                 base: ArrayLike | None = None, upper_offset: ArrayLike | None = None,
                                 hand_offset: ArrayLike | None = None,
                                 long_axis: ArrayLike = (0.0, 0.0, 1.0)
                                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Orientation targets and the human elbow angle from segment quaternions (seed 004, 2.4).

    Parameters
    ----------
    q_upper_arm, q_forearm, q_hand : ndarray, shape (n_frames, 4)
        Segment orientations ``(w, x, y, z)`` in the world frame (Xsens MVNX ``orientation``).
    base : ndarray, shape (3, 3), optional
        World to robot-base rotation (calibration; identity by default).
    upper_offset, hand_offset : ndarray, shape (3, 3), optional
        Constant segment-to-robot-frame rotations (calibration; identity by default):
        ``R_target = base @ R_segment @ offset``.
    long_axis : ndarray, shape (3,)
        Segment axis along the bone, in segment coordinates.  MVN segment frames coincide
        with the global frame (z up) in the N-pose, where the arm hangs: the default is z.

    Returns
    -------
    R_upper, R_hand : ndarray, shape (n_frames, 3, 3)
    elbow : ndarray, shape (n_frames,)
        ``arccos(v_a . v_f / (|v_a| |v_f|))`` (eq. 9), rad; 0 with the arm straight.
    """
    qa, qf, qh = (np.asarray(q, dtype=np.float64) for q in (q_upper_arm, q_forearm, q_hand))
    for name, q in (("upper-arm", qa), ("forearm", qf), ("hand", qh)):
        if q.ndim != 2 or q.shape[1] != 4:
            raise RetargetError(f"expected {name} quaternions of shape (n_frames, 4), got {q.shape}")
    if not (qa.shape == qf.shape == qh.shape):
        raise RetargetError(f"expected quaternions of one shape, got {qa.shape}, {qf.shape}, {qh.shape}")
    B = np.eye(3) if base is None else np.asarray(base, dtype=np.float64)
    Ou = np.eye(3) if upper_offset is None else np.asarray(upper_offset, dtype=np.float64)
    Oh = np.eye(3) if hand_offset is None else np.asarray(hand_offset, dtype=np.float64)
    Ra, Rf, Rh = matrix_from_quaternion(qa), matrix_from_quaternion(qf), matrix_from_quaternion(qh)
    axis = np.asarray(long_axis, dtype=np.float64)
    elbow = angle_between(Ra @ axis, Rf @ axis)
    return B @ Ra @ Ou, B @ Rh @ Oh, elbow


@dataclass(frozen=True, eq=False)
class ArmResult:
    """Per-frame result of :func:`solve_arm`.

    Attributes
    ----------
    joints : ndarray, shape (n_frames, n_joints)
        Rad; NaN for frames with invalid targets.
    upper_error, hand_error : ndarray, shape (n_frames,)
        Remaining orientation error of the two CLIKs (rad).
    elbow_error : ndarray, shape (n_frames,)
        ``q_elbow - elbow_sign * elbow`` at the solution (rad).
    status : ndarray of int8, shape (n_frames,)
        :class:`ClikStatus`.
    iterations : ndarray of int, shape (n_frames,)
    at_limit : ndarray of bool, shape (n_frames, n_joints)
    """

    joints: np.ndarray
    upper_error: np.ndarray
    hand_error: np.ndarray
    elbow_error: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    at_limit: np.ndarray

    @property
    def converged(self) -> np.ndarray:
        out: np.ndarray = self.status == ClikStatus.CONVERGED
        return out


#: An arm CLIK's row stops when an iteration moves none of its joints by more than this (rad):
#: its fixed point, short of the tolerance (:func:`_orientation_clik`).
ARM_STALL_RAD = 1e-10


def _orientation_clik(tree: KinematicTree, tip: int, R_target: np.ndarray, q: np.ndarray,
                      free: np.ndarray, tol: float, max_iter: int, rows_ok: np.ndarray,
                      null_joint: int | None = None, null_target: np.ndarray | None = None,
                      null_gain: float = 0.5, rest: np.ndarray | None = None, rest_gain: float = 0.5,
                      limit_gain: float = 0.01) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """DLS on the orientation of one tip over the ``free`` joints; others stay as in ``q``.

    ``rest`` (n, n_joints), optional: a lowest-priority task in the null space of the
    orientation task and the elbow task together, ``dq += N_a z`` with ``N_a = I - J_a^T (J_a
    J_a^T + 1e-12 I)^-1 J_a`` (``J_a`` the two stacked), ``z = rest_gain (rest - q) -
    limit_gain grad H`` (each joint clipped to +-0.1 rad), ``H = sum range^2 / (4 (q - lo) (hi
    - q))`` (Liegeois's joint-range criterion).  The two CLIKs have as many task rows as free
    joints, so the solution is locally unique and ``N_a`` vanishes, except at the
    straight-wrist (A6 = 0) or stretched-shoulder (A2 = 0) singularity where the solutions
    are a continuum, the counter-roll of the two aligned axes: there this keeps the roll
    split near ``rest`` (the previous frame) and away from the limits.  The projector is
    undamped on purpose: a damped one (the tasks' 1e-6) also moves the nearly singular
    direction near the singularity and holds the orientation error off zero by about
    ``lambda z / sigma`` (sigma the smallest singular value), where the solution is unique
    anyway; with 1e-12 that bias is below 5e-8 rad.

    A row also stops once an iteration has moved none of its joints by more than
    :data:`ARM_STALL_RAD`: a target out of reach (a joint clamped on its limit, an elbow the
    limits do not allow) reaches its fixed point in 20 to 80 iterations and then sat out the rest
    of ``max_iter`` changing by 1e-15 (the demo's MVNX motions: 13 % of the frames, and nine
    tenths of the arm's time).
    """
    n = q.shape[0]
    q = q.copy()
    lo, hi = tree.lower[free], tree.upper[free]
    iters = np.zeros(n, dtype=np.intp)
    err = np.full(n, np.inf)
    done = ~rows_ok
    stalled = np.zeros(n, dtype=bool)
    lam = 1e-6
    for _ in range(max_iter + 1):
        rows = np.nonzero(~done)[0]
        if rows.size == 0:
            break
        poses, jac = tree.fk_and_jacobian(q[rows], angular=True)
        Rc = poses[:, tip, :3, :3]
        e = _rotvec_of(R_target[rows] @ np.swapaxes(Rc, -1, -2))  # world frame
        err[rows] = np.linalg.norm(e, axis=-1)
        J = jac[:, tip, 3:, :][:, :, free]  # (r, 3, k)
        null_ok = np.ones(rows.size, dtype=bool)
        if null_joint is not None and null_target is not None:
            k = int(np.nonzero(free == null_joint)[0][0])
            null_ok = np.abs(q[rows, null_joint] - null_target[rows]) < tol
        finished = ((err[rows] < tol) & null_ok) | stalled[rows]
        done[rows[finished]] = True
        if np.all(finished):
            break
        keep = ~finished
        rows, J, e = rows[keep], J[keep], e[keep]
        JJt = J @ np.swapaxes(J, -1, -2) + lam * np.eye(3)
        Jpinv = np.swapaxes(J, -1, -2) @ np.linalg.inv(JJt)  # (r, k, 3)
        dq = (Jpinv @ e[:, :, None])[:, :, 0]
        if null_joint is not None and null_target is not None:
            # task priority (Siciliano & Slotine 1991): the elbow task J2 = e_k acts only in
            # the null space N of the orientation task,
            # dq = J^+ e + (J2 N)^+ (k (q_elbow* - q_elbow) - J2 J^+ e)
            N = np.eye(free.size) - Jpinv @ J
            J2N = N[:, k, :]  # (r, n_free): row k of N = e_k^T N (N is symmetric)
            e2 = null_gain * (null_target[rows] - q[rows, null_joint]) - dq[:, k]
            denom = np.sum(J2N * J2N, axis=1) + lam
            dq += J2N * (e2 / denom)[:, None]
        if rest is not None:
            Ja = J
            if null_joint is not None and null_target is not None:
                row = np.zeros((rows.size, 1, free.size))
                row[:, 0, k] = 1.0
                Ja = np.concatenate([J, row], axis=1)
            m = Ja.shape[1]
            Na = np.eye(free.size) - np.swapaxes(Ja, -1, -2) @ np.linalg.solve(
                Ja @ np.swapaxes(Ja, -1, -2) + 1e-12 * np.eye(m), Ja)
            qf = q[np.ix_(rows, free)]
            fin = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
            lo_f, hi_f = np.where(fin, lo, -1.0), np.where(fin, hi, 1.0)
            gap_lo = np.maximum(qf - lo_f, 1e-6)
            gap_hi = np.maximum(hi_f - qf, 1e-6)
            grad = fin * (hi_f - lo_f) ** 2 * (2 * qf - lo_f - hi_f) / (4 * gap_lo ** 2 * gap_hi ** 2)
            # bounded: the criterion's gradient grows without bound at a (clamped) limit
            z = np.clip(rest_gain * (rest[np.ix_(rows, free)] - qf) - limit_gain * grad, -0.1, 0.1)
            dq += (Na @ z[:, :, None])[:, :, 0]
        q_old = q[np.ix_(rows, free)]
        q_new = np.clip(q_old + dq, lo, hi)
        q[np.ix_(rows, free)] = q_new
        stalled[rows] = np.max(np.abs(q_new - q_old), axis=1) <= ARM_STALL_RAD
        iters[rows] += 1
    return q, err, iters


def solve_arm(tree: KinematicTree, R_upper: ArrayLike, R_hand: ArrayLike, elbow: ArrayLike, *,
              upper_tip: str = "upper_arm", hand_tip: str = "flange",
              shoulder_joints: tuple[int, ...] = (0, 1, 2), wrist_joints: tuple[int, ...] = (3, 4, 5, 6),
              elbow_joint: int = 3, elbow_sign: float = 1.0, tol: float = 1e-8, max_iter: int = 200,
              initial: ArrayLike | None = None, null_gain: float = 1.0, n_restarts: int = 6,
              seed: int = 0, warm_start: bool | str = False, stride: int = 64,
              twins: tuple[tuple[int, int, int], ...] = (), rest: ArrayLike | None = None) -> ArmResult:
    """Arm joints from upper-arm and hand orientations with the elbow in the null space.

    The first CLIK moves ``shoulder_joints`` so that tip ``upper_tip`` has orientation
    ``R_upper``; the second moves ``wrist_joints`` (shoulder fixed) so that ``hand_tip`` has
    ``R_hand``, with the null-space task ``q[elbow_joint] -> elbow_sign * elbow`` (seed 004,
    2.4 and eq. 9).  Without a warm start both are solved for all frames at once; with the
    sequential warm start (the default for a trajectory, see ``warm_start``) frame by frame.

    Parameters
    ----------
    tree : KinematicTree
        Without coupling (motors are joints), e.g. :func:`synpipe.robots.models.kuka_lwr4p`.
    R_upper, R_hand : ndarray, shape (n_frames, 3, 3)
        Target orientations in the robot base frame (see :func:`arm_targets_from_quaternions`).
    elbow : ndarray, shape (n_frames,)
        Human elbow angle (rad).
    tol : float
        On the orientation errors (rad) and on the elbow null-space task (rad).
    initial : ndarray, shape (n_joints,) or (n_frames, n_joints), optional
        Start for every frame (or per frame); mid-range of the limits by default.
    warm_start : bool or {"sequential", "levels"}
        ``True`` or ``"sequential"``: the frames are one trajectory, solved in time order, each
        from the previous frame's solution (``initial`` for the first), with the previous
        frame as ``rest`` (below); a frame that does not converge from there is retried, in
        one batch, from the twin branches of the previous frame (``twins``) and from seeded
        random joints, keeping the converged attempt nearest (squared distance) the previous
        frame; the kept
        solution is moved to its exact twin or 2 pi shift (:func:`arm_branch_candidates`)
        nearest the previous frame, inside the limits.  Each frame then continues the
        previous one on its branch: the two CLIKs have as many task rows as free joints, so
        an exact solution near the previous one is the continuation, and a jump is left
        only where the targets, a singularity or a limit force one (see :func:`arm_steps`).
        ``"levels"``: the strided levels of :func:`solve_fingertips` (all frames of a level
        at once, each started from a converged frame of a coarser level, up to ``stride``
        frames back); kept for comparison, it can land neighbouring frames on different
        branches (issue 15).  ``False``: every frame from ``initial``, all at once.
    twins : tuple of (roll, pitch, roll) joint index triples
        Joint triples with the exact twin solution ``(q1 + pi, -q2, q3 + pi)`` (spherical
        shoulder and wrist; for the KUKA ``((0, 1, 2), (4, 5, 6))``); used by the sequential
        warm start, checked on the model (:class:`RobotModelError` when a twin moves a tip).
    rest : ndarray, shape (n_joints,) or (n_frames, n_joints), optional
        Lowest-priority null-space task of both CLIKs: joints drawn towards ``rest`` and away
        from the limits in the directions that move neither the orientation nor the elbow
        (the counter-roll of A1/A3 at A2 = 0 and of A5/A7 at A6 = 0; nothing elsewhere).
    null_gain : float
        Gain of the elbow task in the null space (1: the full correction per iteration).
    n_restarts, seed : int
        Frames whose CLIK did not converge (a solution branch beyond the joint limits) are
        retried from seeded random joints; the better attempt is kept.

    Returns
    -------
    ArmResult
    """
    _check_arm(tree, shoulder_joints, wrist_joints, elbow_joint)
    Ru, Rh, el = _arm_problem(R_upper, R_hand, elbow)
    n = Ru.shape[0]
    ut, ht = tree.tip_index(upper_tip), tree.tip_index(hand_tip)
    ok = (np.all(np.isfinite(Ru), axis=(1, 2)) & np.all(np.isfinite(Rh), axis=(1, 2))
          & np.isfinite(el))
    if initial is None:
        lo, hi = tree.lower, tree.upper
        q_init = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
    else:
        q_init = np.asarray(initial, dtype=np.float64)
        if q_init.shape not in ((tree.n_joints,), (n, tree.n_joints)):
            raise RetargetError(f"expected an initial joint vector of shape ({tree.n_joints},) or "
                                f"({n}, {tree.n_joints}), got {q_init.shape}")
    if warm_start not in (False, True, "sequential", "levels"):
        raise RetargetError(f"expected warm_start False, True, 'sequential' or 'levels', got {warm_start!r}")
    if warm_start:
        kw = {"upper_tip": upper_tip, "hand_tip": hand_tip, "shoulder_joints": shoulder_joints,
              "wrist_joints": wrist_joints, "elbow_joint": elbow_joint, "elbow_sign": elbow_sign,
              "tol": tol, "max_iter": max_iter, "null_gain": null_gain, "n_restarts": n_restarts,
              "seed": seed}
        if warm_start == "levels":
            return _solve_arm_levels(tree, Ru, Rh, el, np.broadcast_to(q_init, (n, tree.n_joints)),
                                     stride, kw)
        _check_twins(tree, twins)
        q_first = q_init if q_init.ndim == 1 else q_init[0]
        return _solve_arm_sequential(tree, [Ru], [Rh], [el], [q_first], twins, kw)[0]
    q_rest = None
    if rest is not None:
        q_rest = np.array(np.broadcast_to(np.asarray(rest, dtype=np.float64), (n, tree.n_joints)))
    q = np.array(np.broadcast_to(q_init, (n, tree.n_joints)))
    Ru_s = np.where(ok[:, None, None], Ru, np.eye(3))
    Rh_s = np.where(ok[:, None, None], Rh, np.eye(3))
    target_elbow = np.clip(elbow_sign * np.where(ok, el, 0.0), tree.lower[elbow_joint],
                           tree.upper[elbow_joint])
    rng = np.random.default_rng(seed)

    def clik(tip: int, R: np.ndarray, q: np.ndarray, free: np.ndarray,
             null_joint: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q, e, it = _orientation_clik(tree, tip, R, q, free, tol, max_iter, ok, null_joint=null_joint,
                                     null_target=target_elbow, null_gain=null_gain, rest=q_rest)
        lo = np.where(np.isfinite(tree.lower[free]), tree.lower[free], -np.pi)
        hi = np.where(np.isfinite(tree.upper[free]), tree.upper[free], np.pi)
        for _ in range(n_restarts):
            # a wrist or shoulder solution beyond the joint limits traps the clamped iteration;
            # the frames that did not converge start again from seeded random joints
            bad = ok & ~(e < tol)
            if null_joint is not None:
                bad |= ok & ~(np.abs(q[:, null_joint] - target_elbow) < max(tol, 1e-9))
            rows = np.nonzero(bad)[0]
            if rows.size == 0:
                break
            q_try = q[rows].copy()
            q_try[:, free] = rng.uniform(lo, hi, (rows.size, free.size))
            sub_ok = np.ones(rows.size, dtype=bool)
            q_new, e_new, it_new = _orientation_clik(
                tree, tip, R[rows], q_try, free, tol, max_iter, sub_ok, null_joint=null_joint,
                null_target=target_elbow[rows], null_gain=null_gain,
                rest=None if q_rest is None else q_rest[rows])
            cost_new, cost_old = e_new, e[rows]
            if null_joint is not None:
                cost_new = cost_new + np.abs(q_new[:, null_joint] - target_elbow[rows])
                cost_old = cost_old + np.abs(q[rows, null_joint] - target_elbow[rows])
            better = cost_new < cost_old
            q[rows[better]] = q_new[better]
            e[rows[better]] = e_new[better]
            it[rows] += it_new
        return q, e, it

    q, e1, it1 = clik(ut, Ru_s, q, np.asarray(shoulder_joints), None)
    q, e2, it2 = clik(ht, Rh_s, q, np.asarray(wrist_joints), elbow_joint)
    elbow_err = q[:, elbow_joint] - elbow_sign * el
    status = np.full(n, ClikStatus.CONVERGED, dtype=np.int8)
    status[(e1 >= tol) | (e2 >= tol) | (np.abs(elbow_err) >= max(tol, 1e-6))] = ClikStatus.NOT_CONVERGED
    status[~ok] = ClikStatus.INVALID_TARGET
    q = np.where(ok[:, None], q, np.nan)
    span = 1e-12
    at_limit = ((q - tree.lower <= span) | (tree.upper - q <= span)) & ok[:, None]
    return ArmResult(joints=q, upper_error=np.where(ok, e1, np.nan), hand_error=np.where(ok, e2, np.nan),
                     elbow_error=np.where(ok, elbow_err, np.nan), status=status,
                     iterations=it1 + it2, at_limit=at_limit)


def arm_branches(joints: ArrayLike, twins: tuple[tuple[int, int, int], ...], lower: ArrayLike,
                 upper: ArrayLike, *, start: ArrayLike | None = None, max_step: float = 0.2) -> np.ndarray:
    """The twin branch of every frame chosen over the whole trajectory (dynamic programming).

    Every frame's solution has its exact twins (:func:`arm_branch_candidates`, the same link
    poses, so the same errors).  Picking, frame by frame, the twin nearest the previous frame
    is greedy: a branch whose continuation later runs into a joint limit (A1 at +-170 deg) must
    then jump by ~pi, where the other branch would not have had to.  Here the branch sequence
    is the Viterbi path over the feasible candidates (inside the limits) that minimises first
    the total excess of the steps over ``max_step`` (``sum max(0, step - max_step)``, ``step``
    the largest joint change between consecutive frames), then the sum of squared joint
    changes (the first frame's from ``start``).  A branch change costs about pi of excess
    wherever it is made, so the path changes branch only where staying on one would cost
    more (a limit ahead), and never hides a change inside a step that is large anyway (a count
    of the large steps would).  Steps across an invalid (NaN) frame add no excess.  Joints with more than
    2 pi of range are then unwrapped, each frame to the ``q + 2 pi k`` inside the limits nearest
    the previous frame.

    Parameters
    ----------
    joints : ndarray, shape (n_frames, n_joints)
    twins : tuple of (roll, pitch, roll) joint indices
    lower, upper : ndarray, shape (n_joints,)
    start : ndarray, shape (n_joints,), optional
    max_step : float
        rad.

    Returns
    -------
    ndarray, shape (n_frames, n_joints)
    """
    q = np.array(joints, dtype=np.float64)
    lo, hi = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    valid = np.all(np.isfinite(q), axis=1)
    idx = np.nonzero(valid)[0]
    if idx.size == 0:
        return q
    if twins:
        C, feasible = arm_branch_candidates(q[idx], twins, lo, hi)
        feasible[:, 0] = True  # the solution itself (inside the limits up to the solver's clipping)
        S = C.shape[1]
        d0 = C[0] - (C[0, 0] if start is None else np.asarray(start, dtype=np.float64))
        cnt = np.where(feasible[0], 0.0, np.inf)
        ss = np.where(feasible[0], np.sum(d0 * d0, axis=-1), np.inf)
        back = np.zeros((idx.size, S), dtype=np.intp)
        cols = np.arange(S)
        for i in range(1, idx.size):
            D = C[i][None, :, :] - C[i - 1][:, None, :]  # (previous state, state, joint)
            excess = np.maximum(np.max(np.abs(D), axis=-1) - max_step, 0.0) * (idx[i] == idx[i - 1] + 1)
            tot_c = cnt[:, None] + excess
            tot_s = ss[:, None] + np.sum(D * D, axis=-1)
            m = tot_c.min(axis=0)
            s_m = np.where(tot_c <= m[None] + 1e-9, tot_s, np.inf)
            arg = np.argmin(s_m, axis=0)
            back[i] = arg
            cnt = np.where(feasible[i], m, np.inf)
            ss = np.where(feasible[i], s_m[arg, cols], np.inf)
        best_c = cnt.min()
        s = int(np.argmin(np.where(cnt <= best_c + 1e-9, ss, np.inf)))
        for i in range(idx.size - 1, -1, -1):
            q[idx[i]] = C[i, s]
            s = int(back[i, s])
    wide = np.nonzero(hi - lo > 2 * np.pi)[0]
    if wide.size:
        shifts = 2 * np.pi * np.arange(-3, 4)
        for i in range(1, idx.size):
            v = q[idx[i], wide][:, None] + shifts
            ok = (v >= lo[wide, None] - 1e-12) & (v <= hi[wide, None] + 1e-12)
            d = np.where(ok, np.abs(v - q[idx[i - 1], wide][:, None]), np.inf)
            q[idx[i], wide] = v[np.arange(wide.size), np.argmin(d, axis=1)]
    return q


class StepReason(IntEnum):
    """Why a step between consecutive frames is larger than the allowed one (:func:`arm_steps`)."""

    NONE = 0  # not flagged (at most max_step, or not measured)
    TARGET = 1  # the human segment orientations / elbow angle themselves turned that fast
    SINGULARITY = 2  # near a singularity: the joints turn more than amplification x the targets
    LIMIT = 3  # a branch change: the continuous solution branch leaves the joint limits


@dataclass(frozen=True, eq=False)
class ArmSteps:
    """Per-frame step check of an arm trajectory (:func:`arm_steps`); frame ``f`` is the step
    from ``f - 1`` to ``f`` (frame 0 and frames next to an invalid one: NaN, not flagged).

    Attributes
    ----------
    step : ndarray, shape (n_frames,)
        Largest joint change (rad).
    target_step : ndarray, shape (n_frames,)
        Largest change of the targets: the upper-arm and hand rotation angles and the elbow
        angle (rad).
    flag : ndarray of bool, shape (n_frames,)
        ``step > max_step``.
    reason : ndarray of int8, shape (n_frames,)
        :class:`StepReason`.
    max_step : float
        The threshold (rad).
    """

    step: np.ndarray
    target_step: np.ndarray
    flag: np.ndarray
    reason: np.ndarray
    max_step: float

    @property
    def largest(self) -> float:
        """The largest step over joints and frames (0 without any)."""
        s = self.step[np.isfinite(self.step)]
        return float(s.max()) if s.size else 0.0

    def counts(self) -> dict[str, int]:
        """Flagged steps per reason (lower-case :class:`StepReason` names)."""
        return {r.name.lower(): int(np.sum(self.reason == r)) for r in StepReason if r is not StepReason.NONE}


def arm_steps(joints: ArrayLike, R_upper: ArrayLike, R_hand: ArrayLike, elbow: ArrayLike, *,
              twins: tuple[tuple[int, int, int], ...], lower: ArrayLike, upper: ArrayLike,
              max_step: float = 0.2, amplification: float = 2.0) -> ArmSteps:
    """Flag the steps larger than ``max_step`` and say what forces each (issue 15).

    With the sequential solve and :func:`arm_branches` every frame is an exact solution of its
    targets on the branch chosen over the trajectory; the two CLIKs have as many task rows
    (orientation, elbow) as joints, so apart from the twins there is no other solution to
    step to: a step larger than ``max_step`` is what the targets require.  Each is
    attributed, in this order, to

    - ``LIMIT``: a branch change: among the exact solutions of the frame (the twins and 2 pi
      shifts, without the joint limits) one is nearer the previous frame than the step taken,
      so it is the limits that force the step (the continuation of the branch leaves them,
      here or later, and :func:`arm_branches` found no cheaper place to change; the other
      branch is about pi away in two joints);
    - ``SINGULARITY``: the joints turn more than ``amplification`` times the targets do
      (``step > amplification * target_step``): the minimum-norm joint step for the target's
      rotation is large because the Jacobian is near-singular (roll-pitch-roll with the pitch
      A2 or A6 near 0: the rolls turn as ``1 / sin(pitch)``; ``amplification = 2`` is a pitch
      within about 30 deg of 0);
    - ``TARGET``: else: the human segment orientation or elbow angle itself turned by more
      than ``max_step / amplification`` between these frames.

    Parameters
    ----------
    joints : ndarray, shape (n_frames, n_joints)
    R_upper, R_hand : ndarray, shape (n_frames, 3, 3)
        The targets (:func:`solve_arm`).
    elbow : ndarray, shape (n_frames,)
        The human elbow angle (rad).
    twins, lower, upper :
        As :func:`arm_branch_candidates`.
    max_step, amplification : float

    Returns
    -------
    ArmSteps
    """
    q = np.asarray(joints, dtype=np.float64)
    Ru = _check_rotations(R_upper, "upper-arm")
    Rh = _check_rotations(R_hand, "hand")
    el = np.asarray(elbow, dtype=np.float64)
    n = q.shape[0]
    step = np.full(n, np.nan)
    target = np.full(n, np.nan)
    reason = np.zeros(n, dtype=np.int8)
    if n >= 2:
        with np.errstate(invalid="ignore"):
            step[1:] = np.max(np.abs(np.diff(q, axis=0)), axis=1)
            tu = np.linalg.norm(_rotvec_of(np.swapaxes(Ru[:-1], -1, -2) @ Ru[1:]), axis=-1)
            th = np.linalg.norm(_rotvec_of(np.swapaxes(Rh[:-1], -1, -2) @ Rh[1:]), axis=-1)
            target[1:] = np.max(np.stack([tu, th, np.abs(np.diff(el))]), axis=0)
        inf = np.full(q.shape[1], np.inf)
        C, _ = arm_branch_candidates(q[1:], twins, -inf, inf, ref=q[:-1])
        free = np.min(np.max(np.abs(C - q[:-1, None, :]), axis=-1), axis=-1)
        with np.errstate(invalid="ignore"):
            flag = step[1:] > max_step
            r = np.where(free < step[1:] - 1e-9, StepReason.LIMIT,
                         np.where(step[1:] > amplification * target[1:], StepReason.SINGULARITY,
                                  StepReason.TARGET))
        reason[1:] = np.where(flag, r, StepReason.NONE)
    flag_all = reason != StepReason.NONE
    return ArmSteps(step=step, target_step=target, flag=flag_all, reason=reason, max_step=float(max_step))
