"""Grasp simulation benchmark (issue 16): ``make bench`` -> reports/bench/grasp.json and a table.

- **Grasps per second per core**: the 32 grasps of the small demo corpus (their ground-truth
  glove angles) executed one after another in this process with the default parameters of
  :class:`synpipe.grasp.simulate.SimParams`, on the human hand and, where ``../shared`` has its
  URDF, on the SVH (the glove angles mapped joint by joint, as the ``grasps_svh`` dataset does).
  CPU seconds of the whole loop (``time.process_time``); the hand's model is built and compiled
  before the clock starts (once per process in the pipeline too).
- **The share inside MuJoCo's ``mj_step``**: each grasp times its ``mj_step`` calls and itself on
  the wall clock of this single-threaded process (reading the CPU clock is a system call, too
  slow for every 10 ms tick); the share is weighted by the grasps' CPU seconds.  The rest is
  synpipe's set-up (placing the object), control (the closing rule, contact checks) and scoring
  (ε, the shake's pose checks).  Target of the issue: synpipe's part under 30 %.
- **ε per grasp against a plain scipy ConvexHull**: for every final grasp with contacts, the
  wrenches are built once; synpipe's ``epsilon_from_wrenches`` (a cheap certificate that the
  origin is outside, else a rank check, then qhull) and a bare ``scipy.spatial.ConvexHull(w)``
  with the smallest facet offset, on the same wrenches, each repeated ``REPEATS`` times, CPU
  seconds; ``epsilon_quality`` (wrenches + hull) beside them.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rich.console import Console
from rich.table import Table
from scipy.spatial import ConvexHull

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from synpipe.demo.corpus import DemoSize, generate_grasps, objects_yaml  # noqa: E402
from synpipe.grasp.hands import SimHand, human_hand, sim_hand  # noqa: E402
from synpipe.grasp.jobs import hand_trajectory  # noqa: E402
from synpipe.grasp.objects import objects_from_mapping  # noqa: E402
from synpipe.grasp.quality import contact_wrenches, epsilon_from_wrenches, epsilon_quality  # noqa: E402
from synpipe.grasp.simulate import GraspResult, SimParams, _compiled, execute_grasp  # noqa: E402
from synpipe.recording import Recording  # noqa: E402
from synpipe.robots.models import ReferenceDataMissing  # noqa: E402
from synpipe.robots.retarget import retarget_joint_map, robot_target, svh_glove_map  # noqa: E402

OUT = REPO / "reports" / "bench" / "grasp.json"
REPEATS = 20


def _grasps(hand: SimHand, recs: list[tuple[Recording, dict[str, Any]]], catalogue: dict[str, Any]
            ) -> tuple[dict[str, Any], list[tuple[GraspResult, Any]]]:
    params = SimParams()
    for _, a in recs:  # compile every (hand, object) model before the clock starts
        _compiled(hand, catalogue[a["object"]], params)
    results = []
    t0 = time.process_time()
    for rec, a in recs:
        x = hand_trajectory(hand, rec.joint_names, rec.values, rec.id)
        results.append((execute_grasp(hand, catalogue[a["object"]], x, rec.time, grasp_type=a["task"],
                                      params=params), catalogue[a["object"]]))
    cpu = time.process_time() - t0
    secs = np.array([r.seconds for r, _ in results])
    share = float(np.sum(secs * np.array([r.step_share for r, _ in results])) / secs.sum())
    return {"hand": hand.name, "grasps": len(results), "cpu_s": cpu,
            "grasps_per_s_per_core": len(results) / cpu,
            "mj_step_share": share, "synpipe_share": 1 - share,
            "held": int(sum(r.success for r, _ in results)),
            "epsilon_mean": float(np.mean([r.epsilon for r, _ in results]))}, results


def _epsilon_timing(results: list[tuple[GraspResult, Any]]) -> dict[str, Any]:
    touched = [(r, o) for r, o in results if len(r.contacts)]
    wrenches = [contact_wrenches(r.contacts[:, :3], r.contacts[:, 3:6], r.contacts[:, 6],
                                 center=r.object_pose[:3, 3], length=o.characteristic_length)
                for r, o in touched]

    def bare(w: np.ndarray) -> float:
        try:
            return float(max((-ConvexHull(w).equations[:, -1]).min(), 0.0))  # the nearest facet
        except Exception:  # noqa: BLE001 - qhull refuses a flat set: no ball
            return 0.0

    def clock(fn: Any) -> float:
        t0 = time.process_time()
        for _ in range(REPEATS):
            for w in wrenches:
                fn(w)
        return (time.process_time() - t0) / (REPEATS * max(len(wrenches), 1))

    t_syn = clock(epsilon_from_wrenches)
    t_bare = clock(bare)
    t0 = time.process_time()
    for _ in range(REPEATS):
        for r, o in touched:
            c = r.contacts
            epsilon_quality(c[:, :3], c[:, 3:6], c[:, 6], center=r.object_pose[:3, 3],
                            length=o.characteristic_length)
    t_full = (time.process_time() - t0) / (REPEATS * max(len(touched), 1))
    agree = max((abs(epsilon_from_wrenches(w) - bare(w)) for w in wrenches), default=0.0)
    return {"grasps_with_contacts": len(wrenches), "wrenches_mean": float(np.mean([len(w) for w in wrenches]))
            if wrenches else 0.0, "synpipe_hull_ms": 1e3 * t_syn, "scipy_hull_ms": 1e3 * t_bare,
            "ratio_synpipe_over_scipy": t_syn / t_bare if t_bare else None,
            "synpipe_with_wrenches_ms": 1e3 * t_full, "max_abs_difference": agree}


def main() -> None:
    console = Console(width=160)
    catalogue = objects_from_mapping(yaml.safe_load(objects_yaml()), "objects.yaml")
    recs = generate_grasps(DemoSize.SMALL)
    rows, eps, notes = [], [], []
    hands: list[tuple[SimHand, list[tuple[Recording, dict[str, Any]]]]] = [(human_hand(), recs)]
    try:
        svh = sim_hand("schunk_svh")
        jm = svh_glove_map(robot_target("schunk_svh").tree)  # type: ignore[union-attr]
        hands.append((svh, [(retarget_joint_map(r, jm)[0], a) for r, a in recs]))
    except ReferenceDataMissing as exc:
        notes.append(f"SVH left out: {exc}")
    for hand, rs in hands:
        console.print(f"[bold]{hand.name}[/bold]: {len(rs)} grasps ...")
        row, results = _grasps(hand, rs, catalogue)
        rows.append(row)
        eps.append({"hand": hand.name, **_epsilon_timing(results)})
    table = Table(title="Grasp simulation (CPU, one process)")
    for col in ("hand", "grasps", "CPU s", "grasps/s/core", "in mj_step", "synpipe", "held", "ε hull ms",
                "scipy hull ms", "ratio"):
        table.add_column(col)
    for r, e in zip(rows, eps, strict=True):
        table.add_row(r["hand"], str(r["grasps"]), f"{r['cpu_s']:.2f}",
                      f"{r['grasps_per_s_per_core']:.1f}",
                      f"{100 * r['mj_step_share']:.0f} %", f"{100 * r['synpipe_share']:.0f} %",
                      f"{r['held']}/{r['grasps']}", f"{e['synpipe_hull_ms']:.2f}",
                      f"{e['scipy_hull_ms']:.2f}",
                      f"{e['ratio_synpipe_over_scipy']:.2f}" if e["ratio_synpipe_over_scipy"] else "-")
    console.print(table)
    for n in notes:
        console.print(f"note: {n}")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"grasps": rows, "epsilon": eps, "notes": notes, "repeats": REPEATS}, indent=1))
    console.print(f"wrote {OUT.relative_to(REPO)}")


if __name__ == "__main__":
    main()
