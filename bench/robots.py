"""Robot CLIK benchmark: ``make bench`` -> reports/bench/robots.json and a table.

Issue 15, "CLIK speed, compared honestly": synpipe's batched fingertip CLIK
(:func:`synpipe.robots.clik.solve_fingertips`) against per-pose solvers written in C++, on the
same frames, the same count, the same tolerance, the same iteration caps and the same timing
rule.  Target (issue 4/15): at least 10x the C++ per-pose solvers' frame rate at an equal or
smaller residual, on 2000 frames, on the SVH and the Shadow hand.  No timing is asserted: the
numbers are reported as they come.

Solvers
-------
- **synpipe**: ``solve_fingertips(tree, targets, tol=TOL, max_iter=MAX_ITER)``, all ``N`` frames
  in one call (its design: batched), its defaults otherwise (warm start from earlier frames /
  the nearest of a seeded random pool, then ``n_restarts=6`` extra attempts from the mid-range
  start and seeded random starts).  A second row runs it with ``warm_start=False`` (every
  frame's first attempt from the mid-range of the limits, as the peers), and a third on the
  first ``N_SMALL`` frames only (continuity with the old bench).
- **pinocchio DLS** (peer 2, written here): the model from ``pinocchio.buildModelFromUrdf``
  (the URDF hands; joints outside synpipe's tree, the Shadow wrist, locked at 0 with
  ``buildReducedModel``; targets moved from synpipe's root frame, the palm, into the URDF's
  world frame by the palm frame's placement), or built joint by joint from the synpipe tree
  for the UB Hand IV (no URDF).  One frame at a time in a Python loop; every iteration
  ``computeJointJacobians`` + ``updateFramePlacements`` (C++) and ``getFrameJacobian`` per tip
  (LOCAL_WORLD_ALIGNED, position rows): all tips stacked in one ``3T x M`` system.  Unknowns
  are synpipe's motors: ``q = S m + q0`` and ``J_m = J S``, so the SVH is solved with its mimic
  coupling, the same problem as synpipe.  Step ``dm = J_m^T (J_m J_m^T + lambda^2 I)^-1 e``,
  the motors clamped to their limits after every step; the step is accepted only if the summed
  squared tip error drops, then ``lambda^2 *= 0.3``, else ``lambda^2 *= 10`` and retried
  (``lambda^2`` starts at ``LAMBDA2_0`` m^2).  An attempt ends converged (every tip within
  ``TOL``), at ``MAX_ITER`` iterations (accepted or rejected steps, i.e. FK evaluations), or
  stalled (``lambda^2 > 1e8`` or a step below 1e-15 rad).
- **rtb ik_LM (C++)** (peer 1): roboticstoolbox-python's compiled LM (Chan's damping), per frame
  and per fingertip chain.  Every tip's serial chain of the synpipe tree is exported as an rtb
  ``ETS`` (chain base, per joint ``pre``, the revolute joint, ``post``, the tip offset; an axis
  that is not +x/+y/+z written ``R_a Rz(q) R_a^T``), checked against synpipe's FK to 1e-9 m
  before anything is timed.  rtb has no coupling and no trees: in a coupled case it solves the
  uncoupled chains (a different, redundant problem whose answers need not obey the coupling,
  see ``obeys coupling``), and a joint shared by two chains (the SVH palm joint ``j5``, ring and
  little) gets one answer per chain (see ``one config``).  Its residual is each tip's distance
  with its own chain's answer.
- **rtb ikine_LM (Python)**: the same, in Python, on the first ``N_SMALL`` frames only (too slow
  for 2000); labelled, and compared with the synpipe row of the same ``N_SMALL`` frames.  It
  may return an answer outside the joint limits (``success=False``) that reaches the target:
  that frame counts as converged, not as solved.

Rules, the same for every solver
--------------------------------
- Frames: ``N`` seeded random motor vectors uniform in the motor limits; the targets are their
  fingertip positions by synpipe's FK (reachable).  Every solver solves the same frames.
- Tolerance: a frame converges when every fingertip is within ``TOL`` (m) of its target.  rtb
  stops when ``E = 0.5 e^T W e < tol`` with ``W = diag(1, 1, 1, 0, 0, 0)`` (position only;
  ``e`` the position error), so it gets ``tol = 0.5 TOL^2``: the same bound on the tip distance
  (per chain).
- Initial guess: the first attempt of every peer starts from the mid-range of the limits (which
  is synpipe's cold start); later attempts start from uniform random vectors in the limits
  (pinocchio: seeded numpy; rtb: its own generator).  synpipe's default row warm-starts (its
  design); its ``warm_start=False`` row starts cold like the peers.
- Iteration caps: ``MAX_ITER`` iterations per attempt and ``ATTEMPTS = 1 + 6`` attempts per
  problem (synpipe: ``max_iter`` per (frame, block) and attempt, ``n_restarts=6``; rtb:
  ``ilimit=MAX_ITER, slimit=ATTEMPTS`` per chain; pinocchio: as above per frame).  rtb rejects
  an answer outside the joint limits and searches again (``joint_limits=True``).
- Timing: one untimed warm-up call on ``N_WARMUP`` frames per solver (caches, imports), then
  ``REPEATS`` timed passes over the frames, for every solver; the minimum over the passes of
  ``time.process_time()`` (CPU of the whole process, all threads: numpy's BLAS threads count)
  and, separately, of ``time.perf_counter()`` (wall), both reported (every pass is in the JSON);
  accuracy is that of the first pass.  Frames/s = frames / seconds; the ratio synpipe / peer
  (synpipe's default row on the same frames) is from the same run, on CPU time (headline) and
  on wall time.
- Residuals: per (frame, tip) distance (mm) by synpipe's FK of each answer (joints);
  p50 / p99 / max over all of them; ``converged`` = share of frames whose tips are all within
  ``TOL``; ``in limits`` = share of frames whose joints (and motors) are within their limits;
  ``solved`` = both.
- One extra row, *not* under the equal caps: rtb ``ik_LM`` with its default ``slimit=100``
  searches, to show what the C++ peer needs to converge as often as the others.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.markup import escape
from rich.table import Table

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from synpipe.robots.clik import solve_fingertips  # noqa: E402
from synpipe.robots.models import (  # noqa: E402
    ROBOT_HANDS,
    ReferenceDataMissing,
    default_reference_dir,
    schunk_svh,
    shadow_hand,
    ub_hand_iv,
)
from synpipe.robots.tree import Coupling, KinematicTree  # noqa: E402

OUT = REPO / "reports" / "bench" / "robots.json"
TOL = 1e-4  # m (0.1 mm), on every fingertip's distance
MAX_ITER = 100  # iterations per attempt, every solver
N_RESTARTS = 6  # synpipe's default
ATTEMPTS = 1 + N_RESTARTS  # attempts per problem, every solver
N = 2000
N_SMALL = 200  # rtb Python ikine_LM, and synpipe on the same frames
N_WARMUP = 5
REPEATS = 3  # timed passes, every solver; the minimum CPU and wall time are reported
RTB_DEFAULT_SLIMIT = 100  # rtb's default number of searches (an extra row, not the equal cap)
SEED = 0
LAMBDA2_0 = 1e-6  # m^2, pinocchio DLS initial damping
MASK = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])
RTB_TOL = 0.5 * TOL * TOL
SPAN = 1e-9  # slack on limits and tolerance checks

try:
    import roboticstoolbox as rtb

    RTB_VERSION: str | None = getattr(rtb, "__version__", "?")
    RTB_ERROR = ""
except Exception as exc:  # noqa: BLE001 - any import failure means "peer missing"
    rtb = None
    RTB_VERSION = None
    RTB_ERROR = f"{type(exc).__name__}: {exc}"

try:
    import pinocchio as pin

    PIN_VERSION: str | None = getattr(pin, "__version__", "?")
    PIN_ERROR = ""
except Exception as exc:  # noqa: BLE001
    pin = None
    PIN_VERSION = None
    PIN_ERROR = f"{type(exc).__name__}: {exc}"


@dataclass
class Case:
    hand: str
    model: str
    tree: KinematicTree  # what synpipe and pinocchio solve (motor space)
    urdf: Path | None  # pinocchio: buildModelFromUrdf(urdf), else built from the tree
    root_link: str | None  # synpipe's root frame in the URDF (None: the URDF's root)
    tip_links: dict[str, str] | None  # tip name -> URDF link
    peer_note: str


def uncoupled(tree: KinematicTree) -> KinematicTree:
    return tree.with_coupling(Coupling(S=np.eye(tree.n_joints), motor_names=tree.joint_names))


def mid_range(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)


def finite_box(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)


def cases() -> tuple[list[Case], list[str]]:
    notes: list[str] = []
    out: list[Case] = []
    ref = default_reference_dir()
    try:
        svh = schunk_svh()
        spec = ROBOT_HANDS["schunk_svh"]
        svh_urdf = ref / spec.file
        out += [
            Case("SVH", "URDF mimic (20 joints, 9 motors)", svh, svh_urdf, spec.palm_link, spec.tips,
                 "rtb solves the uncoupled chains (no mimic coupling in rtb)"),
            Case("SVH", "uncoupled (20 joints)", uncoupled(svh), svh_urdf, spec.palm_link, spec.tips,
                 "same problem for all (rtb: j5 shared by the ring and little chains)"),
        ]
    except ReferenceDataMissing as exc:
        notes.append(f"SVH skipped: {exc}")
    try:
        shadow = shadow_hand()
        out.append(Case("Shadow", "uncoupled (22 joints, palm root)", shadow,
                        ref / ROBOT_HANDS["shadow_hand"].file, ROBOT_HANDS["shadow_hand"].palm_link,
                        ROBOT_HANDS["shadow_hand"].tips, "same problem for all"))
    except ReferenceDataMissing as exc:
        notes.append(f"Shadow skipped: {exc}")
    out.append(Case("UB Hand IV", "tendon (20 joints, 15 motors)", ub_hand_iv(), None, None, None,
                    "rtb solves the uncoupled chains (no tendon coupling in rtb); pinocchio model "
                    "built from the synpipe tree (no URDF)"))
    return out, notes


# ------------------------------------------------------------------------------------------
# export to roboticstoolbox


def _frame_onto(axis: np.ndarray) -> np.ndarray:
    """A rotation (4x4) whose z column is ``axis``."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    return T


def export_tip(tree: KinematicTree, tip: int) -> tuple[Any, list[int]]:
    """The serial chain of one tip as an rtb ETS (joint limits included), and its joints."""
    assert rtb is not None
    path = [int(j) for j in tree.tip_path(tip)]
    items: list[tuple[str, Any]] = []  # ("const", 4x4) or ("joint", (axis name, lo, hi))
    const = np.array(tree.bases[tree.chain_of_joint[path[0]]])
    for j in path:
        a = tree.axes[j]
        named = {0: "x", 1: "y", 2: "z"}.get(int(np.argmax(a))) if np.isclose(a.max(), 1.0) else None
        R = np.eye(4) if named else _frame_onto(a)
        const = const @ tree.pre[j] @ R
        items.append(("const", const))
        items.append(("joint", (named or "z", float(tree.lower[j]), float(tree.upper[j]))))
        const = R.T @ tree.post[j]
    items.append(("const", const @ tree.tip_offsets[tip]))
    ets = rtb.ETS()
    for kind, val in items:
        if kind == "const":
            if not np.allclose(val, np.eye(4), atol=1e-15):
                ets = ets * rtb.ET.SE3(np.array(val))
        else:
            axis, lo, hi = val
            make = {"x": rtb.ET.Rx, "y": rtb.ET.Ry, "z": rtb.ET.Rz}[axis]
            ets = ets * make(qlim=[lo, hi])
    return ets, path


def random_joints(tree: KinematicTree, rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(*finite_box(tree.lower, tree.upper), (n, tree.n_joints))


def check_rtb_export(tree: KinematicTree, chains: list[tuple[Any, list[int]]], q: np.ndarray) -> float:
    want = tree.fk(q)
    worst = 0.0
    for f in range(q.shape[0]):
        for t, (ets, path) in enumerate(chains):
            got = np.asarray(ets.fkine(q[f, path]).A)[:3, 3]
            worst = max(worst, float(np.abs(got - want[f, t]).max()))
    return worst


# ------------------------------------------------------------------------------------------
# pinocchio


@dataclass
class PinHand:
    model: Any
    data: Any
    tip_frames: list[int]
    perm: np.ndarray  # synpipe joint j -> pinocchio q index
    R: np.ndarray  # synpipe root frame in pinocchio's world
    p: np.ndarray
    how: str

    def q_pin(self, q_syn: np.ndarray) -> np.ndarray:
        out = np.zeros(self.model.nq)
        out[self.perm] = q_syn
        return out

    def tips_world(self, q_syn: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, self.q_pin(q_syn))
        return np.stack([self.data.oMf[f].translation for f in self.tip_frames])

    def to_world(self, x: np.ndarray) -> np.ndarray:
        return x @ self.R.T + self.p


def pin_from_urdf(tree: KinematicTree, path: Path, root_link: str | None,
                  tip_links: dict[str, str]) -> PinHand:
    assert pin is not None
    full = pin.buildModelFromUrdf(str(path))
    keep = set(tree.joint_names)
    lock = [full.getJointId(name) for name in full.names[1:] if name not in keep]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    if model.nq != model.nv or model.nq != tree.n_joints:
        raise SystemExit(f"{path.name}: expected pinocchio nq = nv = {tree.n_joints} (revolute joints), got "
                         f"nq {model.nq}, nv {model.nv}")
    data = model.createData()
    perm = np.array([model.idx_qs[model.getJointId(name)] for name in tree.joint_names], dtype=np.intp)
    tip_frames = [model.getFrameId(tip_links[name]) for name in tree.tip_names]
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    if root_link is None:
        R, p = np.eye(3), np.zeros(3)
    else:
        M = data.oMf[model.getFrameId(root_link)]
        R, p = np.array(M.rotation), np.array(M.translation)
    how = f"buildModelFromUrdf({path.name})"
    if lock:
        how += f", locked {[full.names[j] for j in lock]} at 0"
    return PinHand(model, data, tip_frames, perm, R, p, how)


def pin_from_tree(tree: KinematicTree) -> PinHand:
    """The synpipe tree joint by joint as a pinocchio model (revolute joints about their axes)."""
    assert pin is not None
    model = pin.Model()
    ids: list[int] = []
    for j in range(tree.n_joints):
        par = int(tree.parents[j])
        place = (tree.bases[tree.chain_of_joint[j]] if par < 0 else tree.post[par]) @ tree.pre[j]
        ids.append(model.addJoint(0 if par < 0 else ids[par], pin.JointModelRevoluteUnaligned(tree.axes[j]),
                                  pin.SE3(place[:3, :3], place[:3, 3]), tree.joint_names[j]))
    tip_frames = []
    for t, name in enumerate(tree.tip_names):
        k = int(tree.tip_parents[t])
        place = tree.post[k] @ tree.tip_offsets[t]
        frame = pin.Frame(f"tip_{name}", ids[k], pin.SE3(place[:3, :3], place[:3, 3]), pin.FrameType.OP_FRAME)
        tip_frames.append(model.addFrame(frame))
    data = model.createData()
    perm = np.array([model.idx_qs[i] for i in ids], dtype=np.intp)
    return PinHand(model, data, tip_frames, perm, np.eye(3), np.zeros(3), "built from the synpipe tree")


def check_pin(tree: KinematicTree, hand: PinHand, q: np.ndarray) -> float:
    want = hand.to_world(tree.fk(q))
    return float(max(np.abs(hand.tips_world(q[f]) - want[f]).max() for f in range(q.shape[0])))


def pin_solve(tree: KinematicTree, hand: PinHand, targets: np.ndarray, seed: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-frame damped least squares (see the module doc).  Returns joints, converged, iterations."""
    assert pin is not None
    model, data = hand.model, hand.data
    frames = hand.tip_frames
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    S, q0, perm = tree.S, tree.q0, hand.perm
    lo, hi = tree.motor_lower, tree.motor_upper
    blo, bhi = finite_box(lo, hi)
    mid = np.clip(mid_range(lo, hi), lo, hi)
    n, T = targets.shape[:2]
    rows = 3 * T
    eye = np.eye(rows)
    tol2 = TOL * TOL
    rng = np.random.default_rng(seed)
    q_out = np.empty((n, tree.n_joints))
    ok = np.zeros(n, dtype=bool)
    iters = np.zeros(n, dtype=np.intp)
    qp = np.zeros(model.nq)
    tip_pos = np.empty((T, 3))

    def evaluate(m: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        qp[perm] = S @ m + q0
        pin.computeJointJacobians(model, data, qp)  # FK and joint Jacobians
        pin.updateFramePlacements(model, data)
        for t, f in enumerate(frames):
            tip_pos[t] = data.oMf[f].translation
        e = x - tip_pos
        return e, np.einsum("tk,tk->t", e, e)

    def jacobian() -> np.ndarray:
        J = np.concatenate([pin.getFrameJacobian(model, data, f, lwa)[:3] for f in frames])
        out: np.ndarray = J[:, perm] @ S
        return out

    for i in range(n):
        x = hand.to_world(targets[i])
        best_m, best_sq = mid, np.inf
        used = 0
        for attempt in range(ATTEMPTS):
            m = mid.copy() if attempt == 0 else rng.uniform(blo, bhi)
            e, sq = evaluate(m, x)
            lam2 = LAMBDA2_0
            k = 0
            stalled = False
            while sq.max() >= tol2 and k < MAX_ITER and not stalled:
                Jm = jacobian()
                g = np.linalg.solve(Jm @ Jm.T + lam2 * eye, e.ravel())
                while k < MAX_ITER:
                    k += 1
                    m_new = np.clip(m + Jm.T @ g, lo, hi)
                    step = np.abs(m_new - m).max()
                    e_new, sq_new = evaluate(m_new, x)
                    if sq_new.sum() < sq.sum():
                        m, e, sq = m_new, e_new, sq_new
                        lam2 = max(lam2 * 0.3, 1e-12)
                        break
                    lam2 *= 10.0
                    if lam2 > 1e8 or step < 1e-15:
                        stalled = True
                        break
                    g = np.linalg.solve(Jm @ Jm.T + lam2 * eye, e.ravel())
            used += k
            if sq.max() < best_sq:
                best_m, best_sq = m, float(sq.max())
            if sq.max() < tol2:
                break
        q_out[i] = S @ best_m + q0
        ok[i] = best_sq < tol2
        iters[i] = used
    return q_out, ok, iters


# ------------------------------------------------------------------------------------------
# measures


def timed(fn: Callable[[], Any]) -> tuple[Any, float, float, list[list[float]]]:
    """``REPEATS`` timed passes of ``fn``: the first pass's result, min CPU s, min wall s, all (cpu, wall)."""
    out = None
    passes: list[list[float]] = []
    for k in range(REPEATS):
        c0, w0 = time.process_time(), time.perf_counter()
        got = fn()
        passes.append([time.process_time() - c0, time.perf_counter() - w0])
        if k == 0:
            out = got
    return out, min(p[0] for p in passes), min(p[1] for p in passes), passes


def residual_stats(res_m: np.ndarray) -> dict[str, Any]:
    mm = res_m.ravel() * 1e3
    return {"p50": float(np.percentile(mm, 50)), "p99": float(np.percentile(mm, 99)), "max": float(mm.max())}


def summary(tree: KinematicTree, q: np.ndarray, res: np.ndarray, cpu: float, wall: float,
            reported_ok: np.ndarray) -> dict[str, Any]:
    """``res`` (n, T) in m; ``q`` the joints (limits and coupling checks)."""
    n = q.shape[0]
    inside = np.all((q >= tree.lower - SPAN) & (q <= tree.upper + SPAN), axis=1)
    return {
        "frames": n,
        "cpu_s": cpu,
        "wall_s": wall,
        "frames_per_cpu_s": n / cpu if cpu > 0 else float("inf"),
        "frames_per_wall_s": n / wall if wall > 0 else float("inf"),
        "converged_rate": float(np.mean(np.all(res <= TOL * (1 + SPAN), axis=1))),
        "solved_rate": float(np.mean(np.all(res <= TOL * (1 + SPAN), axis=1) & inside)),
        "reported_converged_rate": float(np.mean(reported_ok)),
        "within_limits_rate": float(np.mean(inside)),
        "obeys_coupling_rate": float(np.mean(tree.coupling_residual(q) < 1e-9)),
        "residual_mm": residual_stats(res),
    }


def tip_residual(tree: KinematicTree, q: np.ndarray, targets: np.ndarray) -> np.ndarray:
    out: np.ndarray = np.linalg.norm(tree.fk(q) - targets, axis=-1)
    return out


def run_synpipe(tree: KinematicTree, targets: np.ndarray, **kw: Any) -> dict[str, Any]:
    solve_fingertips(tree, targets[:N_WARMUP], tol=TOL, max_iter=MAX_ITER, n_restarts=N_RESTARTS, **kw)
    r, cpu, wall, passes = timed(lambda: solve_fingertips(tree, targets, tol=TOL, max_iter=MAX_ITER,
                                                          n_restarts=N_RESTARTS, **kw))
    out = summary(tree, r.joints, tip_residual(tree, r.joints, targets), cpu, wall, r.converged)
    out["passes_cpu_wall_s"] = passes
    out["iterations_mean"] = float(np.mean(r.iterations))
    return out


def run_pin(tree: KinematicTree, hand: PinHand, targets: np.ndarray) -> dict[str, Any]:
    pin_solve(tree, hand, targets[:N_WARMUP], SEED + 1)
    (q, ok, iters), cpu, wall, passes = timed(lambda: pin_solve(tree, hand, targets, SEED))
    out = summary(tree, q, tip_residual(tree, q, targets), cpu, wall, ok)
    out["passes_cpu_wall_s"] = passes
    out["iterations_mean"] = float(np.mean(iters))
    return out


def run_rtb(case: Case, chains: list[tuple[Any, list[int]]], targets: np.ndarray, method: str,
            slimit: int = ATTEMPTS) -> dict[str, Any]:
    free = uncoupled(case.tree) if case.tree.n_motors != case.tree.n_joints else case.tree
    n = targets.shape[0]
    mid = mid_range(free.lower, free.upper)
    starts = [np.ascontiguousarray(mid[path]) for _, path in chains]
    poses = np.tile(np.eye(4), (n, len(chains), 1, 1))
    poses[:, :, :3, 3] = targets

    def solve(lo: int, hi: int) -> list[list[Any]]:
        kw = {"ilimit": MAX_ITER, "slimit": slimit, "tol": RTB_TOL, "mask": MASK, "joint_limits": True}
        if method == "ik_LM":
            return [[ets.ik_LM(poses[f, t], q0=starts[t], **kw) for t, (ets, _) in enumerate(chains)]
                    for f in range(lo, hi)]
        return [[ets.ikine_LM(poses[f, t], q0=starts[t], seed=SEED + f, **kw)
                 for t, (ets, _) in enumerate(chains)] for f in range(lo, hi)]

    solve(0, min(N_WARMUP, n))
    sols, cpu, wall, passes = timed(lambda: solve(0, n))
    T = len(chains)
    per_chain = np.tile(mid, (T, n, 1))  # (T, n, J): each chain's own answer, other joints mid-range
    assembled = np.tile(mid, (n, 1))
    ok = np.ones(n, dtype=bool)
    consistent = np.ones(n, dtype=bool)
    written = np.full((n, free.n_joints), np.nan)
    iters = np.zeros(n)
    for f in range(n):
        for t, ((_, path), sol) in enumerate(zip(chains, sols[f], strict=True)):
            qs = np.asarray(sol.q, dtype=np.float64)
            per_chain[t, f, path] = qs
            prev = written[f, path]
            consistent[f] &= bool(np.all(np.isnan(prev) | (np.abs(prev - qs) < 1e-9)))
            written[f, path] = qs
            assembled[f, path] = qs
            ok[f] &= bool(sol.success)
            iters[f] += sol.iterations
    res = np.stack([np.linalg.norm(free.fk(per_chain[t])[:, t] - targets[:, t], axis=-1) for t in range(T)],
                   axis=1)
    out = summary(free, assembled, res, cpu, wall, ok)
    out["passes_cpu_wall_s"] = passes
    out["slimit"] = slimit
    lo_j, hi_j = free.lower - SPAN, free.upper + SPAN
    within = [np.all((per_chain[t][:, p] >= lo_j[p]) & (per_chain[t][:, p] <= hi_j[p]), axis=1)
              for t, (_, p) in enumerate(chains)]
    out["within_limits_rate"] = float(np.mean(np.all(within, axis=0)))
    out["solved_rate"] = float(np.mean(np.all(res <= TOL * (1 + SPAN), axis=1) & np.all(within, axis=0)))
    out["obeys_coupling_rate"] = float(np.mean(case.tree.coupling_residual(assembled) < 1e-9))
    out["one_configuration_rate"] = float(np.mean(consistent))
    out["assembled_residual_mm"] = residual_stats(tip_residual(free, assembled, targets))
    out["iterations_mean"] = float(np.mean(iters))
    out["residual_rule"] = "each tip with its own chain's answer (other joints irrelevant), synpipe FK"
    return out


def main() -> None:
    console = Console(width=200)
    all_cases, notes = cases()
    if rtb is None:
        notes.append(f"peer missing: roboticstoolbox-python cannot be imported ({RTB_ERROR}); "
                     f"pip install -e '.[bench]'.")
    if pin is None:
        notes.append(f"peer missing: pinocchio cannot be imported ({PIN_ERROR}); pip install -e '.[bench]'.")
    rows: list[dict[str, Any]] = []
    checks: list[dict[str, Any]] = []
    for c, case in enumerate(all_cases):
        tree = case.tree
        rng = np.random.default_rng(SEED + 1000 * c)
        m = rng.uniform(*finite_box(tree.motor_lower, tree.motor_upper), (N, tree.n_motors))
        targets = tree.fk(tree.joints_from_motors(m))
        base = {"hand": case.hand, "model": case.model, "n_motors": tree.n_motors, "n_joints": tree.n_joints,
                "n_tips": tree.n_tips}
        q_check = random_joints(tree, rng, 10)

        def add(solver: str, frames: str, stats: dict[str, Any], base: dict[str, Any] = base,
                **extra: Any) -> None:
            rows.append({**base, "solver": solver, "frame_set": frames, **extra, **stats})
            r = rows[-1]
            console.print(f"  {solver:38s} {r['frames']:5d} frames  cpu {r['cpu_s']:8.3f} s  "
                          f"wall {r['wall_s']:8.3f} s  conv {100 * r['converged_rate']:5.1f}%  "
                          f"max {r['residual_mm']['max']:.3g} mm")

        console.print(f"[bold]{case.hand}[/bold], {case.model} ...")
        add("synpipe batched", "all", run_synpipe(tree, targets))
        add("synpipe batched, cold start", "all", run_synpipe(tree, targets, warm_start=False))
        add("synpipe batched", "first", run_synpipe(tree, targets[:N_SMALL]))
        if pin is not None:
            hand = (pin_from_urdf(tree, case.urdf, case.root_link, case.tip_links)
                    if case.urdf is not None and case.tip_links is not None else pin_from_tree(tree))
            err = check_pin(tree, hand, q_check)
            checks.append({"hand": case.hand, "model": case.model, "peer": "pinocchio", "fk_max_err_m": err,
                           "how": hand.how})
            if err > 1e-9:
                raise SystemExit(f"{case.hand}: expected pinocchio's FK to match synpipe's to 1e-9 m, "
                                 f"got {err:.3g} m")
            add("pinocchio DLS (C++ FK/J, Py loop)", "all", run_pin(tree, hand, targets), peer_note=hand.how)
        if rtb is not None:
            free = uncoupled(tree) if tree.n_motors != tree.n_joints else tree
            chains = [export_tip(free, t) for t in range(free.n_tips)]
            err = check_rtb_export(free, chains, q_check)
            checks.append({"hand": case.hand, "model": case.model, "peer": "rtb ETS", "fk_max_err_m": err})
            if err > 1e-9:
                raise SystemExit(f"{case.hand}: expected the rtb export to match synpipe's FK to 1e-9 m, "
                                 f"got {err:.3g} m")
            add("rtb ik_LM (C++), per chain", "all", run_rtb(case, chains, targets, "ik_LM"),
                peer_note=case.peer_note)
            add(f"rtb ik_LM (C++), slimit {RTB_DEFAULT_SLIMIT} (rtb dflt)", "all",
                run_rtb(case, chains, targets, "ik_LM", RTB_DEFAULT_SLIMIT),
                peer_note=f"{case.peer_note}; NOT the equal cap: rtb's default {RTB_DEFAULT_SLIMIT} searches")
            add("rtb ikine_LM (Python), per chain", "first",
                run_rtb(case, chains, targets[:N_SMALL], "ikine_LM"), peer_note=case.peer_note)
    # synpipe (default, same frames) over each row, from the same run
    for row in rows:
        ref = next(r for r in rows if r["hand"] == row["hand"] and r["model"] == row["model"]
                   and r["solver"] == "synpipe batched" and r["frame_set"] == row["frame_set"])
        row["synpipe_over_this_cpu"] = ref["frames_per_cpu_s"] / row["frames_per_cpu_s"]
        row["synpipe_over_this_wall"] = ref["frames_per_wall_s"] / row["frames_per_wall_s"]

    try:
        load = os.getloadavg()
    except OSError:
        load = (float("nan"),) * 3
    cpu_model = ""
    try:
        cpu_model = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                          if ln.startswith("model name")), "")
    except OSError:
        pass
    result = {
        "issue": "15, CLIK speed, compared honestly",
        "rules": {
            "tol_m": TOL, "rtb_tol": RTB_TOL, "rtb_mask": MASK.tolist(),
            "max_iter_per_attempt": MAX_ITER, "attempts": ATTEMPTS, "n_frames": N, "n_small": N_SMALL,
            "seed": SEED, "pinocchio_lambda2_0_m2": LAMBDA2_0, "warmup_frames": N_WARMUP,
            "frames": "seeded uniform random motors in the motor limits; targets = their fingertips by "
                      "synpipe FK",
            "initial_guess": "first attempt from the mid-range of the limits for every peer and for synpipe "
                             "cold start; later attempts uniform random in the limits; synpipe's default row "
                             "warm-starts (earlier frames / nearest of a seeded pool)",
            "timing": f"one untimed warm-up call on the first {N_WARMUP} frames, then {REPEATS} timed "
                      "passes; min over the passes of process CPU time (time.process_time, all threads) and, "
                      "separately, of wall time (time.perf_counter); accuracy from the first pass",
            "ratio": "synpipe (default, same frame set) frames/s over the row's frames/s, same run",
            "residual": "per (frame, tip) distance by synpipe FK, mm; rtb: each tip with its own chain's "
                        "answer",
            "converged": "share of frames with every tip within tol (by synpipe FK)",
            "solved": "converged and every joint (motor) within its limits",
            "frame_set": f"'all' = the {N} frames, 'first' = the first {N_SMALL}",
        },
        "versions": {"roboticstoolbox": RTB_VERSION, "pinocchio": PIN_VERSION, "numpy": np.__version__,
                     "python": platform.python_version()},
        "machine": {"cpus": os.cpu_count(), "cpu_model": cpu_model, "platform": platform.platform(),
                    "loadavg_at_end": list(load),
                    "threads_env": {k: os.environ.get(k) for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                                                                   "MKL_NUM_THREADS")}},
        "fk_checks": checks,
        "notes": notes,
        "rows": rows,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2) + "\n")

    table = Table(title=f"fingertip CLIK, position only, tol {TOL * 1e3:g} mm on every tip, "
                        f"{MAX_ITER} it x {ATTEMPTS} attempts, best of {REPEATS} passes")
    for col, just in (("hand", "left"), ("model", "left"), ("solver", "left"), ("frames", "right"),
                      ("CPU s", "right"), ("wall s", "right"), ("frames/CPU-s", "right"),
                      ("frames/wall-s", "right"), ("synpipe x (CPU)", "right"), ("synpipe x (wall)", "right"),
                      ("converged", "right"), ("in limits", "right"), ("solved", "right"),
                      ("p50 mm", "right"), ("p99 mm", "right"), ("max mm", "right")):
        table.add_column(col, justify=just)  # type: ignore[arg-type]
    for r in rows:
        table.add_row(r["hand"], r["model"], r["solver"], str(r["frames"]), f"{r['cpu_s']:.3f}",
                      f"{r['wall_s']:.3f}",
                      f"{r['frames_per_cpu_s']:,.0f}", f"{r['frames_per_wall_s']:,.0f}",
                      f"{r['synpipe_over_this_cpu']:.2f}", f"{r['synpipe_over_this_wall']:.2f}",
                      f"{100 * r['converged_rate']:.1f}%", f"{100 * r['within_limits_rate']:.1f}%",
                      f"{100 * r['solved_rate']:.1f}%",
                      f"{r['residual_mm']['p50']:.2e}", f"{r['residual_mm']['p99']:.2e}",
                      f"{r['residual_mm']['max']:.2e}")
    console.print(table)
    for r in rows:
        if "one_configuration_rate" in r:
            console.print(f"{r['hand']}, {r['model']}, {r['solver']}: one configuration in "
                          f"{100 * r['one_configuration_rate']:.1f}% of frames, obeys the coupling in "
                          f"{100 * r['obeys_coupling_rate']:.1f}%; assembled-q residual max "
                          f"{r['assembled_residual_mm']['max']:.3g} mm")
    for note in notes:
        console.print(f"[yellow]{escape(note)}[/yellow]")
    console.print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
