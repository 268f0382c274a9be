"""Robot CLIK benchmark: ``make bench`` -> reports/bench/robots.json and a table.

Frames per second of synpipe's batched fingertip CLIK (:func:`synpipe.robots.clik.solve_fingertips`)
on the UB Hand IV and the Schunk SVH, beside roboticstoolbox-python's ``ikine_LM`` (Python) and
its C++ ``ik_LM`` solving the same frames one by one, in the same run, with the residuals of
each.  Issue 4, "Speed": target at least 10x the C++ per-pose solver's frame rate at an equal
or smaller residual.  No timing is asserted: the numbers are reported as they come.

What is compared, and how
-------------------------
- Peers: every fingertip of the synpipe tree is exported as an rtb ``ETS`` (chain base, then
  per joint ``pre``, the revolute joint, ``post``, and the tip offset; a joint whose axis is not
  +x/+y/+z is written ``R_a Rz(q) R_a^T`` with ``R_a`` taking z onto the axis).  The export is
  checked against synpipe's FK (to 1e-9 m) before anything is timed.  rtb has no joint coupling,
  so the peers always solve the *uncoupled* finger chains (all joints free, within the joint
  limits).  Four cases: each hand coupled (synpipe in motor space: UB Hand IV tendon, 15
  motors; SVH seed 004 eq. (1), 9 motors; peers on the uncoupled chains, i.e. an easier,
  redundant problem whose answers need not obey the coupling) and uncoupled (both solvers on
  the same 20 free joints, apples to apples).
- Frames: ``N_BATCH`` seeded random motor (coupled) or joint (uncoupled) vectors, uniform in
  the limits; targets are their fingertip positions by synpipe's FK, so every target is
  reachable.  synpipe solves all ``N_BATCH`` frames in one call, and again only the first
  ``N_PEER`` (the frames the peers solve).  The peers solve the first ``N_PEER`` frames, one
  frame at a time, one fingertip chain at a time (a frame = its five fingertip solves).
- Position only: rtb ``mask=[1, 1, 1, 0, 0, 0]`` and a target pose with identity rotation.
- Same tolerance: synpipe converges when every tip is within ``TOL`` (m).  rtb stops when
  ``E = 0.5 e^T W e < tol`` (its docs: the position error is then below ``sqrt(2 tol)``), so the
  peers get ``tol = 0.5 TOL^2``, the same bound on the tip distance.
- Initial guess: every solver starts from the mid-range of the limits (synpipe's cold start).
  synpipe then warm-starts frames from earlier frames' solutions (its default strided levels;
  here the frames are independent, so this is a start from another random solution) and
  retries failures from random starts; the peers run at most ``MAX_ITER`` iterations per
  search (synpipe's ``max_iter``), with rtb's default 100 random re-searches on failure
  (``joint_limits=True``: a solution outside the limits is rejected and searched again).
- Residuals: the tip distance to the target (mm) of every solver's answer, by synpipe's FK;
  p50/p99/max over all (frame, tip) and the share of frames whose five tips are all within
  ``TOL`` (and, separately, within the joint limits).
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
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
from synpipe.robots.models import ReferenceDataMissing, schunk_svh, ub_hand_iv  # noqa: E402
from synpipe.robots.tree import Coupling, KinematicTree  # noqa: E402

OUT = REPO / "reports" / "bench" / "robots.json"
TOL = 1e-6  # m, on every fingertip's distance
MAX_ITER = 100
N_BATCH = 2000
N_PEER = 200
SEED = 0
REPEATS = 3  # synpipe: best of
MASK = np.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])

try:
    import roboticstoolbox as rtb

    RTB_VERSION: str | None = getattr(rtb, "__version__", "?")
    RTB_ERROR = ""
except Exception as exc:  # noqa: BLE001 - any import failure means "peer missing"
    rtb = None
    RTB_VERSION = None
    RTB_ERROR = f"{type(exc).__name__}: {exc}"


@dataclass
class Case:
    hand: str
    model: str  # "coupled (...)" / "uncoupled"
    solve_tree: KinematicTree  # what synpipe solves (motor space)
    free_tree: KinematicTree  # the same geometry, S = I: what the peers solve, and the FK of residuals
    peer_note: str


def uncoupled(tree: KinematicTree) -> KinematicTree:
    return tree.with_coupling(Coupling(S=np.eye(tree.n_joints), motor_names=tree.joint_names))


def mid_range(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)


def cases() -> tuple[list[Case], list[str]]:
    notes: list[str] = []
    ub = ub_hand_iv()
    ub_free = ub_hand_iv(coupled=False)
    out = [
        Case("UB Hand IV", "coupled (tendon, 15 motors)", ub, ub_free,
             "peers solve the uncoupled 4-joint chains (rtb has no tendon coupling)"),
        Case("UB Hand IV", "uncoupled (20 joints)", ub_free, ub_free, "same problem for all"),
    ]
    try:
        svh = schunk_svh()
    except ReferenceDataMissing as exc:
        notes.append(f"SVH skipped: {exc}")
        return out, notes
    svh_free = uncoupled(svh)
    out += [
        Case("SVH", "coupled (eq. 1, 9 motors)", svh, svh_free,
             "peers solve the uncoupled joint chains (rtb has no mimic/eq. 1 coupling)"),
        Case("SVH", "uncoupled (20 joints)", svh_free, svh_free, "same problem for all"),
    ]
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


def tip_path(tree: KinematicTree, tip: int) -> list[int]:
    """Joints from the root to the tip's parent joint."""
    path = []
    k = int(tree.tip_parents[tip])
    while k >= 0:
        path.append(k)
        k = int(tree.parents[k])
    return path[::-1]


def export_tip(tree: KinematicTree, tip: int) -> Any:
    """The serial chain of one tip as an rtb ETS (joint limits included)."""
    assert rtb is not None
    path = tip_path(tree, tip)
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


def check_export(tree: KinematicTree, chains: list[tuple[Any, list[int]]], rng: np.random.Generator) -> float:
    lo, hi = tree.lower, tree.upper
    q = rng.uniform(np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi),
                    (10, tree.n_joints))
    want = tree.fk(q)
    worst = 0.0
    for f in range(q.shape[0]):
        for t, (ets, path) in enumerate(chains):
            got = np.asarray(ets.fkine(q[f, path]).A)[:3, 3]
            worst = max(worst, float(np.abs(got - want[f, t]).max()))
    return worst


# ------------------------------------------------------------------------------------------
# measures


def summary(free_tree: KinematicTree, q: np.ndarray, targets: np.ndarray, seconds: float,
            reported_ok: np.ndarray) -> dict[str, Any]:
    res = np.linalg.norm(free_tree.fk(q) - targets, axis=-1)  # (n, T), m
    mm = res.ravel() * 1e3
    n = q.shape[0]
    span = 1e-9
    inside = np.all((q >= free_tree.lower - span) & (q <= free_tree.upper + span), axis=1)
    return {
        "frames": n,
        "seconds": seconds,
        "frames_per_s": n / seconds if seconds > 0 else float("inf"),
        "success_rate": float(np.mean(np.all(res <= TOL * (1 + 1e-9), axis=1))),
        "reported_success_rate": float(np.mean(reported_ok)),
        "within_limits_rate": float(np.mean(inside)),
        "residual_mm": {"p50": float(np.percentile(mm, 50)), "p99": float(np.percentile(mm, 99)),
                        "max": float(mm.max())},
    }


def run_synpipe(case: Case, targets: np.ndarray) -> dict[str, Any]:
    best = float("inf")
    result = None
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        result = solve_fingertips(case.solve_tree, targets, tol=TOL, max_iter=MAX_ITER)
        best = min(best, time.perf_counter() - t0)
    assert result is not None
    out = summary(case.free_tree, result.joints, targets, best, result.converged)
    out["timing"] = f"best of {REPEATS}, all frames in one call"
    return out


def run_peer(case: Case, chains: list[tuple[Any, list[int]]], targets: np.ndarray,
             method: str) -> dict[str, Any]:
    tree = case.free_tree
    n = targets.shape[0]
    q = np.tile(mid_range(tree.lower, tree.upper), (n, 1))
    ok = np.ones(n, dtype=bool)
    rtb_tol = 0.5 * TOL * TOL
    starts = [np.ascontiguousarray(q[0, path]) for _, path in chains]
    poses = np.tile(np.eye(4), (n, len(chains), 1, 1))
    poses[:, :, :3, 3] = targets
    sols: list[list[Any]] = []
    t0 = time.perf_counter()
    if method == "ik_LM":
        for f in range(n):
            sols.append([ets.ik_LM(poses[f, t], q0=starts[t], ilimit=MAX_ITER, tol=rtb_tol, mask=MASK,
                                   joint_limits=True) for t, (ets, _) in enumerate(chains)])
    else:
        for f in range(n):
            sols.append([ets.ikine_LM(poses[f, t], q0=starts[t], ilimit=MAX_ITER, tol=rtb_tol, mask=MASK,
                                      joint_limits=True, seed=SEED + f)
                         for t, (ets, _) in enumerate(chains)])
    seconds = time.perf_counter() - t0
    for f in range(n):
        for (_, path), sol in zip(chains, sols[f], strict=True):
            q[f, path] = np.asarray(sol.q, dtype=np.float64)
            ok[f] &= bool(sol.success)
    out = summary(tree, q, targets, seconds, ok)
    out["timing"] = "one pass, per frame and per fingertip chain"
    out["rtb_tol"] = rtb_tol
    return out


def main() -> None:
    console = Console(width=180)
    rng = np.random.default_rng(SEED)
    all_cases, notes = cases()
    if rtb is None:
        notes.append(f"peer missing: roboticstoolbox-python cannot be imported ({RTB_ERROR}); "
                     f"install it with pip install -e '.[bench]'. Only synpipe is measured.")
    rows: list[dict[str, Any]] = []
    for case in all_cases:
        console.print(f"[bold]{case.hand}[/bold], {case.model} ...")
        tree = case.solve_tree
        lo, hi = tree.motor_lower, tree.motor_upper
        m = rng.uniform(np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi),
                        (N_BATCH, tree.n_motors))
        targets = tree.fk(tree.joints_from_motors(m))
        base = {"hand": case.hand, "model": case.model, "n_motors": tree.n_motors,
                "n_joints": tree.n_joints}
        rows.append({**base, "solver": f"synpipe batched ({N_BATCH})",
                     **run_synpipe(case, targets)})
        rows.append({**base, "solver": f"synpipe batched ({N_PEER}, peers' frames)",
                     **run_synpipe(case, targets[:N_PEER])})
        if rtb is None:
            continue
        chains = [export_tip(case.free_tree, t) for t in range(case.free_tree.n_tips)]
        err = check_export(case.free_tree, chains, rng)
        if err > 1e-9:
            raise SystemExit(f"{case.hand}: expected the rtb export to match synpipe's FK to 1e-9 m, "
                             f"got {err:.3g} m")
        peer = {**base, "fk_export_max_err_m": err, "peer_note": case.peer_note}
        rows.append({**peer, "solver": "rtb ikine_LM (Python)",
                     **run_peer(case, chains, targets[:N_PEER], "ikine_LM")})
        rows.append({**peer, "solver": "rtb ik_LM (C++)",
                     **run_peer(case, chains, targets[:N_PEER], "ik_LM")})
    # speed-up over the C++ per-pose solver of the same case
    for row in rows:
        cpp = next((r for r in rows if r["hand"] == row["hand"] and r["model"] == row["model"]
                    and r["solver"].startswith("rtb ik_LM")), None)
        row["x_cpp_ik_LM"] = row["frames_per_s"] / cpp["frames_per_s"] if cpp else None

    result = {
        "config": {"tol_m": TOL, "max_iter": MAX_ITER, "n_batch": N_BATCH, "n_peer": N_PEER,
                   "seed": SEED, "mask": MASK.tolist(), "rtb_tol": 0.5 * TOL * TOL,
                   "initial_guess": "mid-range of the limits for every solver; synpipe then warm-starts "
                                    "from earlier frames (default strided levels) and restarts failures",
                   "targets": "FK fingertip positions of seeded uniform random motors/joints in the limits",
                   "residual": "tip distance by synpipe FK, mm, over all (frame, tip)"},
        "roboticstoolbox": RTB_VERSION,
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "numpy": np.__version__, "platform": platform.platform()},
        "notes": notes,
        "rows": rows,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2) + "\n")

    table = Table(title=f"fingertip CLIK, position only, tol {TOL * 1e3:g} mm (rtb tol = 0.5 tol^2)")
    for col, just in (("hand", "left"), ("model", "left"), ("solver", "left"), ("frames", "right"),
                      ("frames/s", "right"), ("x C++ ik_LM", "right"), ("success", "right"),
                      ("in limits", "right"), ("p50 mm", "right"), ("p99 mm", "right"),
                      ("max mm", "right")):
        table.add_column(col, justify=just)  # type: ignore[arg-type]
    for r in rows:
        x = r["x_cpp_ik_LM"]
        table.add_row(r["hand"], r["model"], r["solver"], str(r["frames"]), f"{r['frames_per_s']:,.0f}",
                      "-" if x is None else f"{x:.1f}", f"{100 * r['success_rate']:.1f}%",
                      f"{100 * r['within_limits_rate']:.1f}%", f"{r['residual_mm']['p50']:.2e}",
                      f"{r['residual_mm']['p99']:.2e}", f"{r['residual_mm']['max']:.2e}")
    console.print(table)
    if rtb is not None:
        console.print("peers (rtb) always solve the uncoupled finger chains; in the 'coupled' rows their "
                      "answers need not obey the coupling (a redundant, easier problem).")
    for note in notes:
        console.print(f"[yellow]{escape(note)}[/yellow]")
    console.print(f"wrote {OUT.relative_to(REPO)}")


if __name__ == "__main__":
    main()
