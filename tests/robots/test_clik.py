"""Batched CLIK: FK -> CLIK -> FK round trips on every built-in hand, the arm, bad input."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from synpipe.core.kinematics import quaternion_from_matrix
from synpipe.robots import (
    ClikStatus,
    Coupling,
    KinematicTree,
    RetargetError,
    RobotModelError,
    allegro_hand,
    arm_targets_from_quaternions,
    graspit_hand,
    kuka_lwr4p,
    schunk_svh,
    shadow_hand,
    solve_arm,
    solve_fingertips,
    ub_hand_iv,
)

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
HAVE_SVH = (REAL / "reference" / "robot_hands" / "schunk_svh" / "schunk_svh_hand_right.urdf").is_file()
HAVE_HANDS = (REAL / "reference" / "robot_hands").is_dir()
HAVE_GRASPIT = (REAL / "reference" / "graspit").is_dir()

HANDS: list[tuple[str, Callable[[], KinematicTree], bool, str]] = [
    ("ub_hand_iv", ub_hand_iv, True, ""),
    ("ub_hand_iv_uncoupled", lambda: ub_hand_iv(coupled=False), True, ""),
    ("svh_eq1", lambda: schunk_svh(coupling="eq1"), HAVE_SVH, "shared/.../robot_hands is absent"),
    ("svh_urdf", lambda: schunk_svh(coupling="urdf"), HAVE_SVH, "shared/.../robot_hands is absent"),
    ("shadow_hand", shadow_hand, HAVE_HANDS, "shared/.../robot_hands is absent"),
    ("allegro_hand", allegro_hand, HAVE_HANDS, "shared/.../robot_hands is absent"),
    ("graspit_human20", lambda: graspit_hand("human20"), HAVE_GRASPIT, "shared/.../graspit is absent"),
    ("graspit_shadow", lambda: graspit_hand("shadow"), HAVE_GRASPIT, "shared/.../graspit is absent"),
]


def random_motors(tree: KinematicTree, rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(tree.motor_lower, tree.motor_upper, (n, tree.n_motors))


@pytest.mark.parametrize(("name", "make", "available", "why"), HANDS, ids=[h[0] for h in HANDS])
def test_round_trip_fk_clik_fk(name: str, make: Callable[[], KinematicTree], available: bool,
                               why: str) -> None:
    if not available:
        pytest.skip(why)
    tree = make()
    rng = np.random.default_rng(0)
    m = random_motors(tree, rng, 1500)
    targets = tree.fk(tree.joints_from_motors(m))
    res = solve_fingertips(tree, targets)
    reached = tree.fk(res.joints)
    err = np.linalg.norm(reached - targets, axis=-1).max(axis=1)
    assert np.mean(err < 1e-4) >= 0.99, f"{name}: {np.mean(err < 1e-4):.4f} of frames within 0.1 mm"
    # the reported residual is the real one, and converged frames are really within tol
    np.testing.assert_allclose(res.residual.max(axis=1), err, atol=1e-12)
    assert np.all(err[res.converged] <= res.tol)
    # every answer obeys the coupling and the limits
    assert np.all(tree.coupling_residual(res.joints) < 1e-10)
    assert np.all(res.motors >= tree.motor_lower - 1e-12) and np.all(res.motors <= tree.motor_upper + 1e-12)


@pytest.mark.skipif(not HAVE_SVH, reason="shared/.../robot_hands is absent")
def test_svh_coupling_round_trip_in_motor_space() -> None:
    tree = schunk_svh()
    rng = np.random.default_rng(1)
    m = random_motors(tree, rng, 500)
    q = tree.joints_from_motors(m)  # a configuration produced through S_m
    res = solve_fingertips(tree, tree.fk(q), tol=1e-9)
    assert res.motors.shape == (500, 9)
    ok = np.all(np.abs(res.motors - m) < 1e-5, axis=1)
    assert ok.mean() >= 0.99


def test_warm_start_on_a_smooth_trajectory() -> None:
    tree = ub_hand_iv()
    t = np.linspace(0, 1, 600)[:, None]
    lo, hi = tree.motor_lower, tree.motor_upper
    m = lo + (hi - lo) * (0.5 + 0.3 * np.sin(2 * np.pi * t + np.arange(tree.n_motors)))
    targets = tree.fk(tree.joints_from_motors(m))
    warm = solve_fingertips(tree, targets)
    cold = solve_fingertips(tree, targets, warm_start=False)
    assert warm.converged.all()
    # away from singular poses (a finger folded onto its abduction axis) the motors come back
    assert np.mean(np.all(np.abs(warm.motors - m) < 1e-4, axis=1)) >= 0.95
    assert warm.iterations.mean() < cold.iterations.mean()


def test_trajectories_solved_as_segments_get_what_they_get_alone() -> None:
    """solve_fingertips(segments=...): the warm start stays within each trajectory, so each one's
    frames are those of solving it alone (to rounding: numpy's reductions may add in another
    order for another batch size), with unreachable targets (restarts) among them."""
    tree = ub_hand_iv()
    lo, hi = tree.motor_lower, tree.motor_upper
    parts = []
    for k, n in enumerate((70, 5, 130)):
        t = np.linspace(0, 1, n)[:, None]
        m = lo + (hi - lo) * (0.5 + 0.3 * np.sin(2 * np.pi * t + k + np.arange(tree.n_motors)))
        x = tree.fk(tree.joints_from_motors(m))
        x[n // 2:, 2] += 0.08  # the middle fingertip out of reach half of the time
        parts.append(x)
    kw = {"tol": 1e-6, "n_restarts": 2, "rest": 0.5 * (lo + hi), "null_iter": 5}
    together = solve_fingertips(tree, np.concatenate(parts), segments=[len(p) for p in parts], **kw)
    a = 0
    for x in parts:
        alone = solve_fingertips(tree, x, **kw)
        rows = slice(a, a + len(x))
        a += len(x)
        np.testing.assert_allclose(together.motors[rows], alone.motors, rtol=0, atol=1e-8)
        np.testing.assert_array_equal(together.status[rows], alone.status)
        assert (alone.status == ClikStatus.NOT_CONVERGED).any()
    # without the segments the second trajectory starts from the first one's frames
    joined = solve_fingertips(tree, np.concatenate(parts), **kw)
    assert not np.allclose(joined.iterations, together.iterations)
    with pytest.raises(RetargetError, match=r"lengths >= 0 that sum to the 205 frames, got \[70, 5\]"):
        solve_fingertips(tree, np.concatenate(parts), segments=[70, 5])


def test_scaled_hand_round_trip() -> None:
    tree = ub_hand_iv().scaled({"index": 1.2, "thumb": 0.9})
    rng = np.random.default_rng(2)
    targets = tree.fk(tree.joints_from_motors(random_motors(tree, rng, 300)))
    assert np.mean(solve_fingertips(tree, targets).converged) >= 0.99


def test_nan_target_flags_its_block_only() -> None:
    tree = ub_hand_iv()
    rng = np.random.default_rng(3)
    targets = tree.fk(tree.joints_from_motors(random_motors(tree, rng, 20)))
    targets[5, 1, 0] = np.nan  # index fingertip of frame 5
    targets[7] = np.inf
    res = solve_fingertips(tree, targets)
    assert res.status[5] == ClikStatus.INVALID_TARGET and res.status[7] == ClikStatus.INVALID_TARGET
    assert np.all(np.isnan(res.motors[5, 3:6])) and np.all(np.isfinite(res.motors[5, :3]))
    assert np.isnan(res.residual[5, 1]) and res.residual[5, 0] < 1e-5
    assert np.all(np.isnan(res.motors[7]))
    others = np.delete(np.arange(20), [5, 7])
    assert np.all(res.status[others] == ClikStatus.CONVERGED)
    with pytest.raises(RetargetError, match="frame 5: expected every fingertip within .* got INVALID_TARGET"):
        res.require_converged()


def test_unreachable_target_is_flagged_not_silent() -> None:
    tree = ub_hand_iv()
    targets = tree.fk(tree.joints_from_motors(np.tile(0.5 * (tree.motor_lower + tree.motor_upper), (4, 1))))
    targets[2, 4] += [0.5, 0.0, 0.0]  # little fingertip half a metre away
    res = solve_fingertips(tree, targets)
    assert res.status[2] == ClikStatus.NOT_CONVERGED
    assert res.residual[2, 4] > 0.3
    assert res.converged[[0, 1, 3]].all()
    with pytest.raises(RetargetError, match=r"frame 2: .* got NOT_CONVERGED \(max residual .* mm\); 1 of 4"):
        res.require_converged()


def test_limit_hits_are_reported() -> None:
    tree = ub_hand_iv()
    m = np.tile(0.5 * (tree.motor_lower + tree.motor_upper), (3, 1))
    free = tree.with_coupling(tree_coupling_without_limits(tree))
    m[1, 4] = tree.motor_upper[4] + 0.3  # index proximal beyond its upper limit
    res = solve_fingertips(tree, free.fk(free.joints_from_motors(m)))
    assert res.status[1] == ClikStatus.NOT_CONVERGED and res.converged[[0, 2]].all()
    assert res.at_limit[1, 4] and res.motors[1, 4] == tree.motor_upper[4]
    assert res.n_limit_hits[0] == 0


def tree_coupling_without_limits(tree: KinematicTree) -> Coupling:
    inf = np.full(tree.n_motors, np.inf)
    return Coupling(S=np.array(tree.S), q0=np.array(tree.q0), motor_names=tree.motor_names,
                    motor_lower=-inf, motor_upper=inf)


def test_bad_clik_inputs_are_errors() -> None:
    tree = ub_hand_iv()
    with pytest.raises(RetargetError, match=r"expected fingertip targets of shape \(n_frames, n_tips=5, 3\), "
                                            r"got \(10, 15\)"):
        solve_fingertips(tree, np.zeros((10, 15)))
    with pytest.raises(RetargetError, match="expected a tolerance > 0"):
        solve_fingertips(tree, np.zeros((1, 5, 3)), tol=0.0)
    with pytest.raises(RetargetError, match="expected max_iter >= 1"):
        solve_fingertips(tree, np.zeros((1, 5, 3)), max_iter=0)
    with pytest.raises(RetargetError, match=r"expected an initial motor vector of shape \(15,\)"):
        solve_fingertips(tree, np.zeros((1, 5, 3)), initial=np.zeros(20))
    with pytest.raises(RobotModelError, match="expected a finite scale factor > 0"):
        solve_fingertips(tree.scaled(0.0), np.zeros((1, 5, 3)))


def test_single_frame_target() -> None:
    tree = ub_hand_iv()
    m = 0.5 * (tree.motor_lower + tree.motor_upper) + 0.1
    res = solve_fingertips(tree, tree.fk(tree.joints_from_motors(m))[0])
    assert res.motors.shape == (1, 15) and res.converged.all()


# ------------------------------------------------------------------------------------- arm


def kuka_targets(n: int, seed: int) -> tuple[KinematicTree, np.ndarray, np.ndarray]:
    tree = kuka_lwr4p()
    rng = np.random.default_rng(seed)
    q = rng.uniform(0.8 * tree.lower, 0.8 * tree.upper, (n, 7))
    q[:, 3] = rng.uniform(0.3, 1.8, n)  # a bent elbow
    q[:, 1] = np.where(np.abs(q[:, 1]) < 0.2, 0.3, q[:, 1])  # away from the shoulder singularity
    q[:, 5] = np.where(np.abs(q[:, 5]) < 0.2, 0.3, q[:, 5])  # and from the wrist one
    return tree, q, tree.fk_poses(q)


def test_arm_two_cliks_with_elbow_in_null_space() -> None:
    tree, q, poses = kuka_targets(300, 4)
    res = solve_arm(tree, poses[:, 0, :3, :3], poses[:, 1, :3, :3], q[:, 3])
    assert np.mean(res.converged) >= 0.99
    ok = res.converged
    got = tree.fk_poses(res.joints[ok])
    np.testing.assert_allclose(got[:, 0, :3, :3], poses[ok, 0, :3, :3], atol=1e-6)
    np.testing.assert_allclose(got[:, 1, :3, :3], poses[ok, 1, :3, :3], atol=1e-6)
    np.testing.assert_allclose(res.joints[ok, 3], q[ok, 3], atol=1e-6)  # elbow follows eq. (9)


def test_arm_targets_from_quaternions_and_invalid_frames() -> None:
    tree, q, poses = kuka_targets(50, 5)
    R_upper, R_hand = poses[:, 0, :3, :3], poses[:, 1, :3, :3]
    # a forearm frame rotated about x by the elbow angle: eq. (9) gives that angle back
    c, s = np.cos(q[:, 3]), np.sin(q[:, 3])
    Rx = np.zeros((50, 3, 3))
    Rx[:, 0, 0] = 1
    Rx[:, 1, 1], Rx[:, 1, 2], Rx[:, 2, 1], Rx[:, 2, 2] = c, -s, s, c
    qa = quaternion_from_matrix(R_upper)
    qf = quaternion_from_matrix(R_upper @ Rx)
    qh = quaternion_from_matrix(R_hand)
    Ru, Rh, elbow = arm_targets_from_quaternions(qa, qf, qh)
    np.testing.assert_allclose(elbow, q[:, 3], atol=1e-9)
    np.testing.assert_allclose(Ru, R_upper, atol=1e-9)
    Rh = Rh.copy()
    Rh[3] = np.nan
    res = solve_arm(tree, Ru, Rh, elbow)
    assert res.status[3] == ClikStatus.INVALID_TARGET and np.all(np.isnan(res.joints[3]))
    assert res.converged[np.arange(50) != 3].mean() >= 0.95
    with pytest.raises(RetargetError, match=r"expected upper-arm quaternions of shape \(n_frames, 4\)"):
        arm_targets_from_quaternions(qa[:, :3], qf, qh)


def test_bad_arm_inputs_are_errors() -> None:
    tree = kuka_lwr4p()
    eye = np.tile(np.eye(3), (4, 1, 1))
    with pytest.raises(RetargetError, match=r"expected hand rotations of shape \(n_frames, 3, 3\)"):
        solve_arm(tree, eye, np.zeros((4, 3)), np.zeros(4))
    with pytest.raises(RetargetError, match="expected 4 frames of hand rotations and elbow angles"):
        solve_arm(tree, eye, eye, np.zeros(3))
    with pytest.raises(RobotModelError, match="expected the elbow joint 2 among the wrist-CLIK joints"):
        solve_arm(tree, eye, eye, np.zeros(4), elbow_joint=2)
    with pytest.raises(RobotModelError, match="solve_arm expects an uncoupled arm"):
        solve_arm(ub_hand_iv(), eye, eye, np.zeros(4))
