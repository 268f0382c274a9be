"""Arm continuity (issue 15): the sequential solve, the branch choice over the trajectory and the
step flags, on synthetic KUKA motions made by the robot itself (targets = FK of a joint path)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from synpipe.robots.clik import (
    StepReason,
    arm_branch_candidates,
    arm_branches,
    arm_steps,
    solve_arm,
    solve_arm_trajectories,
)
from synpipe.robots.models import kuka_lwr4p
from synpipe.robots.tree import RobotModelError

TWINS = ((0, 1, 2), (4, 5, 6))
TOL = 1e-6
N = 120
S = np.linspace(0.0, 1.0, N)
BASE = np.array([0.4, 0.6, -0.3, 1.0, 0.5, 0.6, -0.4])  # away from both singularities


# The greedy frame-by-frame branch scan retarget_arm used before issue 15 (the old method the
# tests show flipping), kept here as the reference.
def continuous_branches(q: np.ndarray, twins: tuple[tuple[int, int, int], ...], lower: np.ndarray,
                        upper: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Joint trajectories with, frame by frame, the solution branch nearest the previous frame.

    Each frame is solved on its own, so where a roll-pitch-roll triple has two solutions of
    one orientation, ``(a, b, c)`` and ``(a + pi, -b, c + pi)``, neighbouring frames can land
    on different ones; and a joint with more than 2 pi of range has ``q +- 2 pi``.  Among the
    candidates inside the limits, each frame takes the one nearest the previous frame (the
    first frame: nearest ``start``).  The orientations, hence the residuals, are unchanged;
    only a choice between equal solutions is made, so this is a scan, not a solve.
    """
    out = np.array(q, dtype=np.float64)
    prev = np.asarray(start, dtype=np.float64)
    shifts = np.array([[0.0, 0.0], [-2 * np.pi, 0.0], [2 * np.pi, 0.0]])
    for f in range(out.shape[0]):
        row = out[f]
        if not np.all(np.isfinite(row)):
            continue
        for a, b, c in twins:
            base = np.array([row[a], row[b], row[c]])
            cands = [base, np.array([base[0] + np.pi, -base[1], base[2] + np.pi])]
            cands = [x + np.array([s1, 0.0, s3]) for x in cands for s1, _ in shifts for s3, _ in shifts]
            C = np.stack(cands)
            C[:, 0] = np.where(C[:, 0] > upper[a] + 1e-12, C[:, 0] - 2 * np.pi, C[:, 0])
            ok = ((C >= lower[[a, b, c]] - 1e-12) & (C <= upper[[a, b, c]] + 1e-12)).all(axis=1)
            if not ok.any():
                continue
            d = np.abs(C - prev[[a, b, c]]).sum(axis=1) + np.where(ok, 0.0, np.inf)
            row[[a, b, c]] = C[int(np.argmin(d))]
        prev = row
    return out


def _targets(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    poses = kuka_lwr4p().fk_poses(q)
    return poses[:, 0, :3, :3], poses[:, 1, :3, :3], q[:, 3]


def _new(q: np.ndarray):  # type: ignore[no-untyped-def]
    tree = kuka_lwr4p()
    Ru, Rh, el = _targets(q)
    res = solve_arm(tree, Ru, Rh, el, initial=q[0], warm_start=True, twins=TWINS, tol=TOL)
    joints = arm_branches(res.joints, TWINS, tree.lower, tree.upper, start=q[0])
    return res, joints, arm_steps(joints, Ru, Rh, el, twins=TWINS, lower=tree.lower, upper=tree.upper)


def _old_max_step(q: np.ndarray) -> float:
    """The level-based solve with the greedy branch scan (before issue 15)."""
    tree = kuka_lwr4p()
    Ru, Rh, el = _targets(q)
    res = solve_arm(tree, Ru, Rh, el, initial=q[0], warm_start="levels", tol=TOL)
    joints = continuous_branches(res.joints, TWINS, tree.lower, tree.upper, q[0])
    return float(np.max(np.abs(np.diff(joints, axis=0))))


def _accurate(res, joints: np.ndarray, q: np.ndarray) -> None:  # type: ignore[no-untyped-def]
    assert res.converged.all()
    got = kuka_lwr4p().fk_poses(joints)
    want = kuka_lwr4p().fk_poses(q)
    np.testing.assert_allclose(got[:, :, :3, :3], want[:, :, :3, :3], atol=1e-5)
    np.testing.assert_allclose(joints[:, 3], q[:, 3], atol=1e-5)  # the elbow (eq. 9)


@pytest.mark.parametrize("joint", [0, 4])
def test_branch_that_runs_into_a_limit_is_left_before_it(joint: int) -> None:
    # A1 (or A5) from 100 to 175 deg: the path's own branch leaves the +-170 deg limit, its twin
    # (A1 - 180 deg, -A2, A3 + 180 deg) stays inside; the greedy frame-by-frame choice followed
    # the first branch and flipped by pi at the limit
    q = np.tile(BASE, (N, 1))
    q[:, joint] = np.deg2rad(100 + 75 * S)
    assert _old_max_step(q) > 3.0  # the flip this issue is about
    res, joints, steps = _new(q)
    _accurate(res, joints, q)
    assert steps.largest < 0.05 and not steps.flag.any()
    assert np.all((joints >= kuka_lwr4p().lower) & (joints <= kuka_lwr4p().upper))


def test_a_flip_that_the_limits_require_is_flagged_once() -> None:
    # A1 from 0 to 178 deg: near 0 only its own branch is inside the limits, beyond 170 only the
    # twin: every exact trajectory changes branch once, a step of about pi
    q = np.tile(BASE, (N, 1))
    q[:, 0] = np.deg2rad(178 * S)
    res, joints, steps = _new(q)
    _accurate(res, joints, q)
    flagged = np.nonzero(steps.flag)[0]
    assert flagged.size == 1 and steps.reason[flagged[0]] == StepReason.LIMIT
    assert steps.step[flagged[0]] == pytest.approx(np.pi, abs=0.1)
    others = np.delete(steps.step[1:], flagged[0] - 1)
    assert others.max() < 0.05
    assert steps.counts() == {"target": 0, "singularity": 0, "limit": 1}


@pytest.mark.parametrize("a6", [lambda s: 0.5 - s, lambda s: 0.003 + np.abs(0.5 - s)],
                         ids=["through", "near"])
def test_slow_motion_through_or_near_the_straight_wrist(a6) -> None:  # type: ignore[no-untyped-def]
    # A6 crosses 0 (A5 and A7 aligned) or passes 0.003 rad from it while A5 and A7 turn slowly
    q = np.tile(BASE, (N, 1))
    q[:, 5] = a6(S)
    q[:, 4] = 0.5 + 0.6 * S
    q[:, 6] = -0.4 - 0.5 * S
    res, joints, steps = _new(q)
    _accurate(res, joints, q)
    assert steps.largest < 0.2 and not steps.flag.any()


def test_a_pass_close_to_the_singularity_needs_fast_rolls_and_is_flagged() -> None:
    # the hand's axis sweeps along a great circle 0.01 rad from the A5 axis: the targets turn by
    # less than 0.01 rad per frame, the exact solution's A5 and A7 by up to 0.8 rad
    x = np.linspace(-0.5, 0.5, N)
    q = np.tile(BASE, (N, 1))
    q[:, 4] = np.arctan2(0.01, x) - np.pi / 2
    q[:, 5] = np.arctan(np.hypot(x, 0.01))
    q[:, 6] = -q[:, 4]
    need = np.concatenate([[0.0], np.max(np.abs(np.diff(q, axis=0)), axis=1)]) > 0.2
    assert 3 <= need.sum() <= 10
    res, joints, steps = _new(q)
    _accurate(res, joints, q)
    np.testing.assert_array_equal(steps.flag, need)
    assert np.all(steps.reason[need] == StepReason.SINGULARITY)
    assert np.nanmax(steps.target_step) < 0.02
    assert np.nanmax(steps.step[~need]) < 0.2


def test_fast_human_motion_is_flagged_as_such() -> None:
    # A7 turns by 0.35 rad per frame for six frames: the hand itself turns that fast
    q = np.tile(BASE, (N, 1))
    v = np.zeros(N)
    v[50:56] = 0.35
    q[:, 6] = -1.0 + np.cumsum(v)
    res, joints, steps = _new(q)
    _accurate(res, joints, q)
    assert np.nonzero(steps.flag)[0].tolist() == list(range(50, 56))
    assert np.all(steps.reason[50:56] == StepReason.TARGET)
    assert np.all(steps.target_step[50:56] > 0.3)


def test_roll_at_the_straight_wrist_is_shared_by_a5_and_a7() -> None:
    # at A6 = 0 exactly, A5 and A7 turn the hand about one axis: a fast hand roll (0.35 rad per
    # frame made by A7 alone) is split between them, and neither moves more than 0.2 rad
    q = np.tile(BASE, (N, 1))
    q[:, 5] = 0.0
    v = np.zeros(N)
    v[50:56] = 0.35
    q[:, 6] = -1.0 + np.cumsum(v)
    res, joints, steps = _new(q)
    _accurate(res, joints, q)
    assert steps.largest < 0.2
    np.testing.assert_allclose(joints[:, 4] + joints[:, 6], q[:, 4] + q[:, 6], atol=1e-5)


def test_invalid_frames_break_the_step_check() -> None:
    q = np.tile(BASE, (30, 1))
    q[:, 0] = np.linspace(0.0, 0.3, 30)
    tree = kuka_lwr4p()
    Ru, Rh, el = _targets(q)
    Rh = Rh.copy()
    Rh[10] = np.nan
    res = solve_arm(tree, Ru, Rh, el, initial=q[0], warm_start=True, twins=TWINS, tol=TOL)
    assert np.all(np.isnan(res.joints[10])) and res.converged[np.arange(30) != 10].all()
    joints = arm_branches(res.joints, TWINS, tree.lower, tree.upper, start=q[0])
    steps = arm_steps(joints, Ru, Rh, el, twins=TWINS, lower=tree.lower, upper=tree.upper)
    assert np.isnan(steps.step[[0, 10, 11]]).all() and not steps.flag.any()
    assert steps.largest < 0.02


def test_branch_candidates_and_twin_check() -> None:
    tree = kuka_lwr4p()
    q = np.array([[2.9, 0.5, 0.2, 1.0, -0.3, 0.4, 2.0]])
    C, ok = arm_branch_candidates(q, TWINS, tree.lower, tree.upper)
    assert C.shape == (1, 4, 7)
    # the shoulder twin puts A1 at 2.9 - pi (inside), the wrist twin A7 at 2.0 + pi -> 2.0 - pi
    np.testing.assert_allclose(C[0, 1, :3], [2.9 - np.pi, -0.5, 0.2 + np.pi - 2 * np.pi])
    np.testing.assert_allclose(C[0, 2, 4:], [-0.3 + np.pi, -0.4, 2.0 - np.pi])
    assert ok.tolist() == [[True, True, True, True]]
    poses = tree.fk_poses(C[0])
    np.testing.assert_allclose(poses, np.broadcast_to(poses[:1], poses.shape), atol=1e-12)
    with pytest.raises(RobotModelError, match=r"twin \(q1 \+ pi, -q2, q3 \+ pi\) of joints \[\(1, 2, 3\)\]"):
        solve_arm(tree, np.tile(np.eye(3), (2, 1, 1)), np.tile(np.eye(3), (2, 1, 1)), np.zeros(2),
                  warm_start=True, twins=((1, 2, 3),))


def _out_of_reach_motion(n: int, seed: int) -> np.ndarray:
    """A joint path whose elbow angle goes past the KUKA's A4 limit half way (so its frames
    cannot converge and the restarts run), from a seeded start."""
    rng = np.random.default_rng(seed)
    tree = kuka_lwr4p()
    start = BASE + rng.uniform(-0.2, 0.2, 7)
    goal = start + rng.uniform(-0.6, 0.6, 7)
    q = start + np.linspace(0.0, 1.0, n)[:, None] * (goal - start)
    return np.clip(q, tree.lower, tree.upper)


def test_trajectories_solved_together_are_solved_as_alone() -> None:
    """Batched across trajectories of different lengths (issue 15: across recordings, not across
    the frames of one), with unreachable elbows, restarts and invalid frames: each result is
    the one solve_arm gives that trajectory alone."""
    tree = kuka_lwr4p()
    problems = []
    for i, n in enumerate((40, 25, 60)):
        q = _out_of_reach_motion(n, i)
        Ru, Rh, el = _targets(q)
        el = el.copy()
        el[n // 2:] = tree.upper[3] + 0.3  # the human elbow bends beyond the robot's
        if i == 1:
            Ru = Ru.copy()
            Ru[5] = np.nan  # an invalid frame
        problems.append((Ru, Rh, el))
    kw = {"twins": TWINS, "tol": TOL, "max_iter": 60, "n_restarts": 2}
    together = solve_arm_trajectories(tree, problems, initial=BASE, **kw)
    for (Ru, Rh, el), res in zip(problems, together, strict=True):
        alone = solve_arm(tree, Ru, Rh, el, initial=BASE, warm_start=True, **kw)
        for name in ("joints", "upper_error", "hand_error", "elbow_error", "status", "iterations"):
            np.testing.assert_allclose(getattr(res, name), getattr(alone, name), rtol=0, atol=1e-12,
                                       err_msg=name)
        assert np.any(res.status == 1)  # some frames did not converge (the elbow beyond its limit)
    assert together[1].status[5] == 2  # ClikStatus.INVALID_TARGET
    with pytest.raises(Exception, match=r"initial joint vector of shape \(7,\) or \(3, 7\)"):
        solve_arm_trajectories(tree, problems, initial=np.zeros(3))


def test_a_clik_stops_once_stalled_short_of_its_target(monkeypatch: pytest.MonkeyPatch) -> None:
    """A hand orientation that needs A6 beyond its limit (and its twin, -A6, is beyond the other):
    the clamped iteration reaches its fixed point and stops there instead of running to
    max_iter; the joints are where the full run ends, to 1e-9 rad."""
    import synpipe.robots.clik as clik

    tree = kuka_lwr4p()
    q = _out_of_reach_motion(10, 7)
    Ru, _, el = _targets(q)
    beyond = q.copy()
    beyond[:, 5] = tree.upper[5] + np.linspace(0.2, 0.4, 10)
    unlimited = dataclasses.replace(tree, lower=np.full(7, -np.inf), upper=np.full(7, np.inf))
    Rh = unlimited.fk_poses(beyond)[:, 1, :3, :3]
    kw = {"tol": TOL, "max_iter": 200, "n_restarts": 0, "initial": q[0]}
    stopped = solve_arm(tree, Ru, Rh, el, **kw)
    monkeypatch.setattr(clik, "ARM_STALL_RAD", -1.0)
    full = solve_arm(tree, Ru, Rh, el, **kw)
    assert np.all(full.status == 1) and np.all(stopped.status == 1)
    assert np.all(full.iterations > 200) and np.all(stopped.iterations < 120), stopped.iterations
    np.testing.assert_allclose(stopped.joints, full.joints, rtol=0, atol=1e-9)
    np.testing.assert_allclose(stopped.elbow_error, full.elbow_error, rtol=0, atol=1e-9)
