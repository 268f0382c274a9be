"""Retargeting one recording: the hand mapping (scaling, palm axes, open-hand reference) and the
arm mapping (T-pose offsets, elbow from the segment origins)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from synpipe.core.anthropometry import FINGERS, finger_lengths
from synpipe.core.hand_model import fingertips_from_glove_angles
from synpipe.core.kinematics import quaternion_from_matrix
from synpipe.joints import CYBERGLOVE_SENSORS
from synpipe.recording import Recording, Units
from synpipe.robots.clik import ClikStatus, RetargetError, solve_fingertips
from synpipe.robots.models import SVH_EQ1_TO_URDF
from synpipe.robots.retarget import (
    GLOVE_TO_SVH,
    STEP_RAD,
    ArmTarget,
    HandTarget,
    continue_in_time,
    finger_scale_factors,
    human_finger_bases,
    max_step,
    retarget_arm,
    retarget_arms,
    retarget_hand,
    retarget_hands,
    retarget_joint_map,
    robot_finger_bases,
    robot_finger_lengths,
    robot_target,
    subject_finger_lengths,
    svh_glove_map,
)

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
HAVE_SVH = (REAL / "reference" / "robot_hands" / "schunk_svh" / "schunk_svh_hand_right.urdf").is_file()
HAVE_GRASPIT = (REAL / "reference" / "graspit").is_dir()
_NO_SVH = pytest.mark.skipif(not HAVE_SVH, reason="shared/.../robot_hands is absent")
_NO_GRASPIT = pytest.mark.skipif(not HAVE_GRASPIT, reason="shared/.../graspit is absent")
URDF_HANDS = [pytest.param(n, marks=_NO_SVH) for n in ("schunk_svh", "shadow_hand", "allegro_hand")]
HANDS = [pytest.param("ub_hand_iv"), *URDF_HANDS, pytest.param("graspit_human20", marks=_NO_GRASPIT),
         pytest.param("graspit_shadow", marks=_NO_GRASPIT)]
NAMES = tuple(f"{f}.{c}" for f in FINGERS for c in "xyz")


def _tips_recording(x: np.ndarray, **meta: object) -> Recording:
    n = x.shape[0]
    return Recording(id="r", joint_names=NAMES, time=np.arange(n) / 30.0, values=x.reshape(n, 15),
                     units=Units.M, meta={"source_file": "r.hand.csv", **meta})


def _human_grasp(n: int = 40, seed: int = 0) -> np.ndarray:
    """Fingertips of the demo hand model closing from the flat hand into a power grasp."""
    rng = np.random.default_rng(seed)
    closed = np.zeros(len(CYBERGLOVE_SENSORS))
    for k, s in enumerate(CYBERGLOVE_SENSORS):
        if s.endswith(("MPJ", "PIJ", "DIJ", "IJ")) and not s.startswith("Thumb"):
            closed[k] = np.deg2rad(rng.uniform(40, 70))
        elif s in ("ThumbRotate", "ThumbAb"):
            closed[k] = np.deg2rad(rng.uniform(20, 40))
        elif s in ("ThumbMPJ", "ThumbIJ"):
            closed[k] = np.deg2rad(rng.uniform(10, 30))
    s = np.linspace(0.0, 1.0, n)[:, None]
    return fingertips_from_glove_angles(s * closed[None], hand_length_m=0.19)


# ------------------------------------------------------------------------- hands


def _robot_motion(t: HandTarget, seed: int, n: int) -> np.ndarray:
    """Motors from the open posture straight to a seeded random posture within the limits, (n, M)."""
    tree = t.tree
    rng = np.random.default_rng(seed)
    goal = np.clip(t.reference_motors + rng.uniform(-0.4, 0.4, tree.n_motors), tree.motor_lower,
                   tree.motor_upper)
    return t.reference_motors + np.linspace(0.0, 1.0, n)[:, None] * (goal - t.reference_motors)


def _palm_inverse(t: HandTarget, m: np.ndarray, lengths: dict[str, float]) -> np.ndarray:
    """Human palm-frame fingertips (n, 5, 3) that the palm mapping (scale 1) sends to the robot's
    fingertips at motors ``m``; a finger the robot lacks sits at its base."""
    tips = t.tree.fk(t.tree.joints_from_motors(m))[:, t.tip_of_finger]
    b_h, b_r = human_finger_bases(lengths), robot_finger_bases(t)
    rows = [FINGERS.index(f) for f in t.fingers]
    x = np.tile(b_h[None], (m.shape[0], 1, 1))
    x[:, rows] = b_h[None, rows] + (tips - np.stack([b_r[f] for f in t.fingers])[None]) @ t.palm_axes
    return x


@pytest.mark.parametrize("name", HANDS)
def test_robot_motion_is_recovered_through_the_mapping(name: str) -> None:
    """Fingertips made by the robot itself, expressed as a human palm-frame recording through
    the palm axes as displacements from an open hand, retarget back to the same fingertips
    (``mapping="displacement"``, unscaled)."""
    t = robot_target(name)
    assert isinstance(t, HandTarget)
    tree = t.tree
    m = _robot_motion(t, 1, 30)
    rows = [FINGERS.index(f) for f in t.fingers]
    tips = tree.fk(tree.joints_from_motors(m))[:, t.tip_of_finger]
    x_open = np.array([[-0.03, 0.05, -0.01], [0.1, 0.03, 0.0], [0.11, 0.01, 0.0], [0.1, -0.01, 0.0],
                       [0.09, -0.03, 0.0]])
    # x_human = x_open + A^-1 (tips - tips_ref): A is orthonormal, so A^-1 = A^T
    x = np.tile(x_open[None], (30, 1, 1))
    x[:, rows] = x_open[None, rows] + (tips - tips[:1]) @ t.palm_axes
    out, stats, frame = retarget_hand(_tips_recording(x), t, human_lengths=None, tol_m=1e-5,
                                      mapping="displacement")
    res = out.meta["retarget_residual_m"][:, rows]
    assert np.mean(np.all(res < 1e-4, axis=1)) >= 0.99, np.nanmax(res)
    assert stats["n_converged"] >= 0.99 * stats["n_frames"]
    assert out.joint_names == tree.motor_names and out.units is Units.RAD
    # the reached fingertips of the figure's frame are where the targets are
    np.testing.assert_allclose(frame["reached"], frame["targets"], atol=1e-4)


@pytest.mark.parametrize(("name", "mapping"), [
    *[pytest.param(p.values[0], "displacement", marks=p.marks) for p in HANDS],
    *[pytest.param(p.values[0], "palm", marks=p.marks) for p in URDF_HANDS]])
def test_declared_palm_axes_beat_their_flips(name: str, mapping: str) -> None:
    """Human grasps land closer to the robot's reach with the declared palm axes than with the
    thumb-side or the dorsal axis reversed (the axes are read off the geometry, not guessed).

    The palm mapping is checked on the URDF hands, whose fingers sit on one palm as built (the
    UB Hand IV's all start at its palm origin, the GraspIt models' placement is GraspIt's)."""
    t = robot_target(name)
    assert isinstance(t, HandTarget)
    fingers = [FINGERS.index(f) for f in t.fingers]
    x = np.concatenate([_human_grasp(seed=k) for k in range(3)])
    lengths = finger_lengths(0.19)

    def mean_residual(axes: np.ndarray) -> float:
        tt = HandTarget(tree=t.tree, palm_axes=axes, reference_motors=t.reference_motors)
        total = 0.0
        for k in range(3):
            # the axes decide where the targets land; the smoothing passes do not (left out)
            out, _, _ = retarget_hand(_tips_recording(x[40 * k:40 * (k + 1)]), tt, human_lengths=lengths,
                                      mapping=mapping, null_iter=0, continuity=False)
            total += float(np.nanmean(out.meta["retarget_residual_m"][:, fingers]))
        return total

    declared = mean_residual(t.palm_axes)
    flips = [np.diag([1.0, 1.0, -1.0]), np.diag([1.0, -1.0, 1.0])]
    for flip in flips:
        assert declared < mean_residual(t.palm_axes @ flip)


@pytest.mark.parametrize("name", HANDS)
def test_palm_mapping_recovers_robot_motion(name: str) -> None:
    """The palm mapping inverted: robot fingertips placed in the human palm frame relative to the
    human finger bases, with the robot's finger lengths as the subject's (scale 1), retarget back
    onto the same fingertips."""
    t = robot_target(name)
    assert isinstance(t, HandTarget)
    lengths = {**finger_lengths(0.19), **robot_finger_lengths(t)}
    x = _palm_inverse(t, _robot_motion(t, 4, 25), lengths)
    rows = [FINGERS.index(f) for f in t.fingers]
    out, stats, _ = retarget_hand(_tips_recording(x), t, human_lengths=lengths, tol_m=1e-5)
    res = out.meta["retarget_residual_m"][:, rows]
    assert np.mean(np.all(res < 1e-4, axis=1)) >= 0.96, np.nanmax(res)
    assert stats["mapping"] == "palm"
    assert all(v == pytest.approx(1.0) for v in stats["tip_scale_robot_over_human"].values())
    # the little finger of a four-fingered hand drives nothing
    assert np.all(np.isnan(out.meta["retarget_residual_m"][:, [FINGERS.index(f) for f in FINGERS
                                                             if f not in t.fingers]]))


@pytest.mark.parametrize("name", URDF_HANDS)
def test_urdf_palm_axes_from_the_geometry(name: str) -> None:
    """Distal along the long fingers, dorsal against their flexion, the thumb's base on +y."""
    t = robot_target(name)
    assert isinstance(t, HandTarget)
    A = t.palm_axes
    assert np.linalg.det(A) == pytest.approx(1.0)  # right robot hands: no mirror
    b = robot_finger_bases(t)
    long = [f for f in t.fingers if f != "thumb"]
    assert (b["thumb"] - np.mean([b[f] for f in long], axis=0)) @ A[:, 1] > 0
    q_open = t.tree.joints_from_motors(t.reference_motors[None])
    tips = t.tree.fk(q_open)[0]
    for f in long:
        assert (tips[t.tree.tip_index(f)] - b[f]) @ A[:, 0] > 0.05  # the fingers point distally


def test_continuity_pass_removes_a_branch_jump() -> None:
    """A frame solved on the other branch of a redundant finger (an equal solution far from its
    neighbours) is re-solved from the previous frame and lands next to it, at the same residual."""
    t = robot_target("ub_hand_iv", {"coupled": False})
    assert isinstance(t, HandTarget)
    tree = t.tree
    n = 20
    m = np.tile(np.clip(t.reference_motors + 0.3, tree.motor_lower, tree.motor_upper), (n, 1))
    m[:, 1] += np.linspace(0.0, 0.2, n)  # the thumb's second joint moves slowly
    goal = tree.fk(tree.joints_from_motors(m))
    res = solve_fingertips(tree, goal, tol=1e-5)
    jumped = res.motors.copy()
    jumped[10, :4] = m[10, :4] + np.array([0.0, 0.0, 0.6, -0.6])  # far, and off the target
    fake = dataclasses.replace(res, motors=jumped, joints=tree.joints_from_motors(jumped))
    fixed, n_changed = continue_in_time(tree, goal, fake, tol_m=1e-5, max_iter=100, weights=np.ones(5))
    assert n_changed >= 1
    around = np.abs(np.diff(fixed.motors[9:12], axis=0)).max()
    assert around < STEP_RAD, around
    assert np.abs(np.diff(jumped[9:12], axis=0)).max() > STEP_RAD  # the test's jump was there
    assert np.nanmax(fixed.residual[10]) < 1e-5


def test_continuity_pass_takes_no_step_across_two_trajectories() -> None:
    """With segments, a trajectory's first frame has no predecessor: the branch jump of the
    test above, put on the second trajectory's first frame, is left as it is."""
    t = robot_target("ub_hand_iv", {"coupled": False})
    assert isinstance(t, HandTarget)
    tree = t.tree
    n = 20
    m = np.tile(np.clip(t.reference_motors + 0.3, tree.motor_lower, tree.motor_upper), (n, 1))
    m[:, 1] += np.linspace(0.0, 0.2, n)
    goal = tree.fk(tree.joints_from_motors(m))
    res = solve_fingertips(tree, goal, tol=1e-5)
    jumped = res.motors.copy()
    jumped[10:, :4] = m[10:, :4] + np.array([0.0, 0.0, 0.6, -0.6])  # the whole second trajectory
    fake = dataclasses.replace(res, motors=jumped, joints=tree.joints_from_motors(jumped))
    kw = {"tol_m": 1e-5, "max_iter": 100, "weights": np.ones(5)}
    joined, n_joined = continue_in_time(tree, goal, fake, **kw)
    apart, n_apart = continue_in_time(tree, goal, fake, segments=[10, 10], **kw)
    assert n_joined >= 1 and not np.allclose(joined.motors[10], jumped[10])
    assert n_apart == 0 and apart is fake


def test_hand_recordings_retargeted_together_keep_their_own_results_and_errors() -> None:
    """retarget_hands (the stage's task of several recordings): each one's result is
    retarget_hand's alone, for both mappings (the displacement mapping groups the recordings by
    subject, each group on its own scaled robot), and a bad recording is its own error."""
    t = robot_target("ub_hand_iv")
    assert isinstance(t, HandTarget)
    recs = [dataclasses.replace(_tips_recording(_human_grasp(n=30 + 10 * k, seed=k)), id=f"g{k}")
            for k in range(3)]
    short = dataclasses.replace(_tips_recording(_human_grasp(n=3)), id="short")
    lengths = [finger_lengths(0.19), finger_lengths(0.17), finger_lengths(0.19), None]
    for mapping in ("palm", "displacement"):
        out = retarget_hands([*recs, short], t, human_lengths=lengths, mapping=mapping, reference=5)
        assert isinstance(out[3], RetargetError) and "reference frame in [0, 3), got 5" in str(out[3])
        for rec, lens, got in zip(recs, lengths, out, strict=False):
            assert not isinstance(got, RetargetError)
            alone, stats, frame = retarget_hand(rec, t, human_lengths=lens, mapping=mapping, reference=5)
            np.testing.assert_allclose(got[0].values, alone.values, rtol=0, atol=1e-8)
            for key in ("n_converged", "n_continued", "n_limit_frames"):
                assert got[1][key] == stats[key], key
            assert str(got[2]["recording"]) == rec.id
    with pytest.raises(RetargetError, match="finger lengths for each of the 3 recordings, got 1"):
        retarget_hands(recs, t, human_lengths=[None])


@_NO_SVH
def test_a_finger_without_a_target_leaves_the_others_smoothed() -> None:
    """Review of issue 15: a frame whose little fingertip is lost (NaN) still gets the null-space
    and continuity passes on its other fingers, and its steps count in max_step_rad."""
    t = robot_target("shadow_hand")
    assert isinstance(t, HandTarget)
    tree = t.tree
    lo, hi = tree.motor_lower, tree.motor_upper
    mid = 0.5 * (lo + hi)
    m = mid + np.linspace(0.0, 0.15, 30)[:, None] * (hi - mid)
    lengths = {**finger_lengths(0.19), **robot_finger_lengths(t)}
    x = _palm_inverse(t, m, lengths)
    x[15:18, FINGERS.index("little")] = np.nan
    out, stats, _ = retarget_hand(_tips_recording(x), t, human_lengths=lengths, tol_m=1e-5)
    thumb = [k for k, n in enumerate(out.joint_names) if n.startswith("TH")]
    steps = np.abs(np.diff(out.values[:, thumb], axis=0)).max(axis=1)
    assert steps[13:18].max() < 0.1, steps  # no jump into or out of the frames without the little tip
    assert np.isnan(out.values[15:18, [k for k, n in enumerate(out.joint_names) if n.startswith("LF")]]).all()
    assert stats["max_step_rad"] == pytest.approx(max_step(out.values)[0])
    assert np.isfinite(max_step(out.values)[1]).all()


def test_scale_factors_follow_the_subject() -> None:
    t = robot_target("ub_hand_iv")
    assert isinstance(t, HandTarget)
    robot = robot_finger_lengths(t)
    # index: 18 mm link-1 offset (with d = -2.91 mm) + 38 + 28 + 28.5 mm
    assert robot["index"] == pytest.approx(np.hypot(18.0, 2.91) * 1e-3 + 0.0945, rel=1e-9)
    np.testing.assert_allclose(list(finger_scale_factors(t, robot).values()), 1.0)
    half = {f: v / 2 for f, v in robot.items()}
    assert finger_scale_factors(t, half)["thumb"] == pytest.approx(0.5)
    with pytest.raises(RetargetError, match="finger length > 0"):
        finger_scale_factors(t, {**robot, "ring": 0.0})
    # the scaled robot's fingers have the subject's lengths
    scaled = HandTarget(tree=t.tree.scaled(finger_scale_factors(t, half)), palm_axes=t.palm_axes,
                        reference_motors=t.reference_motors)
    for f, v in robot_finger_lengths(scaled).items():
        assert v == pytest.approx(half[f], rel=1e-9)


def test_subject_table_entries() -> None:
    table = {"s1": {"hand_length_m": 0.18}, "s2": {"finger_lengths_m": dict.fromkeys(FINGERS, 0.08)},
             "s3": {"hand_length_m": 0}, "s4": {"height_m": 1.8}}
    assert subject_finger_lengths(table, "s1", "t.yaml") == finger_lengths(0.18)
    assert subject_finger_lengths(table, "s2", "t.yaml")["little"] == 0.08
    with pytest.raises(RetargetError, match=r"t.yaml: subject s3: hand_length_m: expected a length > 0"):
        subject_finger_lengths(table, "s3", "t.yaml")
    with pytest.raises(RetargetError, match="expected hand_length_m or finger_lengths_m, got keys"):
        subject_finger_lengths(table, "s4", "t.yaml")
    with pytest.raises(RetargetError, match="expected an entry for subject 'nobody'"):
        subject_finger_lengths(table, "nobody", "t.yaml")


def test_bad_hand_input_is_an_error_or_a_flagged_frame() -> None:
    t = robot_target("ub_hand_iv")
    assert isinstance(t, HandTarget)
    x = _human_grasp()
    x[7, 2] = np.nan  # the middle fingertip lost in one frame
    out, stats, _ = retarget_hand(_tips_recording(x), t, human_lengths=finger_lengths(0.19))
    assert out.meta["retarget_status"][7] == ClikStatus.INVALID_TARGET
    assert stats["n_invalid"] == 1
    middle = [k for k, n in enumerate(out.joint_names) if n.startswith("middle")]
    assert np.all(np.isnan(out.values[7, middle]))
    assert np.all(np.isfinite(np.delete(out.values, middle, axis=1)[7]))
    x[0, 1] = np.nan
    with pytest.raises(RetargetError, match=r"r.hand.csv: frame 0: expected every .* for \['index'\]"):
        retarget_hand(_tips_recording(x), t, human_lengths=None, mapping="displacement")
    # the palm mapping needs no open-hand frame: frame 0 is only flagged
    out, _, _ = retarget_hand(_tips_recording(x), t, human_lengths=None)
    assert out.meta["retarget_status"][0] == ClikStatus.INVALID_TARGET
    with pytest.raises(RetargetError, match=r"open-hand reference frame in \[0, 40\), got 40"):
        retarget_hand(_tips_recording(_human_grasp()), t, human_lengths=None, reference=40)
    joints = Recording(id="r", joint_names=("a", "b"), time=np.arange(3.0), values=np.zeros((3, 2)),
                       meta={"source_file": "g.csv"})
    with pytest.raises(RetargetError, match="g.csv: expected fingertip positions in m"):
        retarget_hand(joints, t, human_lengths=None)


def test_palm_axes_must_be_orthonormal() -> None:
    t = robot_target("ub_hand_iv")
    with pytest.raises(Exception, match="orthonormal"):
        HandTarget(tree=t.tree, palm_axes=np.eye(3) * 2, reference_motors=np.zeros(t.tree.n_motors))


def test_unknown_robot_and_option() -> None:
    with pytest.raises(Exception, match="expected a robot among"):
        robot_target("r2d2")
    with pytest.raises(Exception, match="robot ub_hand_iv: robot_options"):
        robot_target("ub_hand_iv", {"wheels": 4})


# --------------------------------------------------------------------------- arm


def _arm_recording(t: ArmTarget, q: np.ndarray, side: str) -> Recording:
    """MVNX-like segment orientations and origins produced by the robot's own motion: each
    segment turns in the world as the robot link does from the T-pose."""
    tree = t.tree
    B = t.base_in_world[side]
    poses = tree.fk_poses(q)
    piv = tree.joint_pivots(q)
    q_t = t.tpose_joints(side)
    ref = tree.fk_poses(q_t[None])[0]
    R_u = B.T @ poses[:, tree.tip_index("upper_arm"), :3, :3] @ ref[tree.tip_index("upper_arm"), :3, :3].T @ B
    R_h = B.T @ poses[:, tree.tip_index("flange"), :3, :3] @ ref[tree.tip_index("flange"), :3, :3].T @ B
    n = q.shape[0]
    side_c = side.capitalize()
    names = [f"{side_c}UpperArm", f"{side_c}ForeArm", f"{side_c}Hand"]
    q_u, q_h = quaternion_from_matrix(R_u), quaternion_from_matrix(R_h)
    quat = np.stack([q_u, q_u, q_h], axis=1)
    # origins: shoulder (joint 2 pivot), elbow (joint 4), wrist (joint 6), in the world
    pos = np.stack([piv[:, 1], piv[:, 3], piv[:, 5]], axis=1) @ B
    cal = np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (1, 3, 1))
    return Recording(id="arm", joint_names=("x",), time=np.arange(n) / 60.0, values=np.zeros((n, 1)),
                     meta={"source_file": "a.mvnx", "segment_names": names, "segment_orientation": quat,
                           "segment_position": pos, "calibration_frames": ["tpose"],
                           "calibration_orientation": cal})


@pytest.mark.parametrize("side", ["right", "left"])
def test_arm_motion_made_by_the_robot_is_followed(side: str) -> None:
    t = robot_target("kuka_lwr4p")
    assert isinstance(t, ArmTarget)
    rng = np.random.default_rng(3)
    start = t.start_joints(side)
    goal = start + np.deg2rad(rng.uniform(-35, 35, 7))
    goal[3] = t.elbow_sign(side) * np.deg2rad(70.0)  # the elbow bends by 70 degrees
    s = np.linspace(0.0, 1.0, 50)[:, None]
    q = start + s * (goal - start)
    rec = _arm_recording(t, q, side)
    out, stats, _ = retarget_arm(rec, t, side=side)
    err = out.meta["retarget_error_rad"]
    assert stats["n_converged"] == stats["n_frames"], stats
    assert np.max(np.abs(err)) < 1e-4
    # the human elbow (eq. 9, from the origins) is the robot's elbow joint
    np.testing.assert_allclose(out.values[:, 3], q[:, 3], atol=1e-4)


def test_bad_arm_input() -> None:
    t = robot_target("kuka_lwr4p")
    assert isinstance(t, ArmTarget)
    rec = _arm_recording(t, t.start_joints("right")[None].repeat(3, axis=0), "right")
    with pytest.raises(RetargetError, match="expected segments .*LeftUpperArm"):
        retarget_arm(rec, t, side="left")
    with pytest.raises(RetargetError, match="a.mvnx: expected a calibration pose 'npose', got"):
        retarget_arm(rec, t, side="right", reference="npose")
    plain = Recording(id="x", joint_names=("a",), time=np.arange(2.0), values=np.zeros((2, 1)),
                      meta={"source_file": "k.csv"})
    with pytest.raises(RetargetError, match="k.csv: expected an MVNX recording with segment orientations"):
        retarget_arm(plain, t)


def test_arm_recordings_retargeted_together_keep_their_own_results_and_errors() -> None:
    """retarget_arms (the stage's task of several recordings): each result is retarget_arm's,
    and a bad recording is its own error without stopping the others."""
    t = robot_target("kuka_lwr4p")
    assert isinstance(t, ArmTarget)
    start = t.start_joints("right")
    recs = []
    for i, n in enumerate((30, 45)):
        goal = start + np.deg2rad(np.random.default_rng(i).uniform(-30, 30, 7))
        q = start + np.linspace(0, 1, n)[:, None] * (goal - start)
        recs.append(dataclasses.replace(_arm_recording(t, q, "right"), id=f"arm{i}"))
    plain = Recording(id="x", joint_names=("a",), time=np.arange(2.0), values=np.zeros((2, 1)),
                      meta={"source_file": "k.csv"})
    out = retarget_arms([recs[0], plain, recs[1]], t)
    assert isinstance(out[1], RetargetError) and "k.csv: expected an MVNX recording" in str(out[1])
    for rec, got in zip(recs, (out[0], out[2]), strict=True):
        assert not isinstance(got, RetargetError)
        alone, stats, _ = retarget_arm(rec, t)
        assert got[0].id == rec.id and got[1] == stats
        np.testing.assert_allclose(got[0].values, alone.values, rtol=0, atol=1e-12)


@pytest.mark.skipif(not (REAL / "mvnx").is_dir(), reason="shared/data/real/mvnx is absent")
def test_real_mvnx_onto_the_kuka() -> None:
    from synpipe.io.mvnx import read_mvnx

    rec = read_mvnx(REAL / "mvnx" / "blender-mvnx-io_test_mocap.mvnx")[0]
    t = robot_target("kuka_lwr4p")
    assert isinstance(t, ArmTarget)
    for side in ("right", "left"):
        out, stats, _ = retarget_arm(rec, t, side=side)
        assert stats["n_frames"] == 112
        assert stats["n_converged"] >= 0.95 * stats["n_frames"], (side, stats)
        assert np.all(np.isfinite(out.values))


# ---------------------------------------------------------------------- joint maps


def _glove_recording(q: np.ndarray) -> Recording:
    return Recording(id="g", joint_names=tuple(CYBERGLOVE_SENSORS), time=np.arange(q.shape[0]) / 100.0,
                     values=q, meta={"source_file": "g.glove.csv"})


def test_kit_prosthesis_is_the_mean_thumb_and_finger_flexion() -> None:
    t = robot_target("kit_prosthesis")
    rng = np.random.default_rng(5)
    q = rng.uniform(0.0, 1.2, (20, len(CYBERGLOVE_SENSORS)))
    out, stats, _ = retarget_joint_map(_glove_recording(q), t)
    idx = {s: k for k, s in enumerate(CYBERGLOVE_SENSORS)}
    thumb = q[:, [idx["ThumbRotate"], idx["ThumbMPJ"], idx["ThumbIJ"]]].mean(axis=1)
    fingers = q[:, [idx[f"{f}{j}"] for f in ("Index", "Middle", "Ring", "Pinkie")
                    for j in ("MPJ", "PIJ", "DIJ")]].mean(axis=1)
    np.testing.assert_allclose(out.values, np.stack([thumb, fingers], axis=1), atol=1e-12)
    assert out.joint_names == ("thumb", "fingers") and stats["n_limit_frames"] == 0
    # beyond 90 degrees the channel is clipped, and the frame says so
    q[3, :] = 2.0
    out, stats, _ = retarget_joint_map(_glove_recording(q), t)
    assert out.values[3] == pytest.approx(np.deg2rad([90.0, 90.0]))
    assert stats["n_limit_frames"] == 1 and out.meta["retarget_clip_rad"][3] == pytest.approx(2.0 - np.pi / 2)


@pytest.mark.skipif(not HAVE_SVH, reason="shared/.../robot_hands is absent")
def test_svh_glove_map_recovers_motors() -> None:
    """Glove angles that are exactly an SVH posture (each sensor = its joint) give its motors."""
    t = robot_target("schunk_svh")
    assert isinstance(t, HandTarget)
    tree = t.tree
    jm = svh_glove_map(tree)
    rng = np.random.default_rng(2)
    m = rng.uniform(tree.motor_lower, tree.motor_upper, (15, tree.n_motors))
    qj = tree.joints_from_motors(m)
    q = np.zeros((15, len(CYBERGLOVE_SENSORS)))
    eq1_of = {v: k for k, v in SVH_EQ1_TO_URDF.items()}
    for j, name in enumerate(tree.joint_names):
        q[:, CYBERGLOVE_SENSORS.index(GLOVE_TO_SVH[eq1_of[name]])] = qj[:, j]
    # every glove sensor drives one SVH joint at most
    assert len(set(GLOVE_TO_SVH.values())) == len(GLOVE_TO_SVH)
    out, _, _ = retarget_joint_map(_glove_recording(q), jm)
    np.testing.assert_allclose(out.values, m, atol=1e-9)
    with pytest.raises(RetargetError, match="r.hand.csv: expected CyberGlove joint angles in rad"):
        retarget_joint_map(_tips_recording(_human_grasp()), jm)


def test_the_stage_maps_recordings_in_even_runs_and_unpacks_each_failure(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """stages.retarget._map_batches: runs of at most BATCH recordings as tasks, one result or
    Failure (with that recording's label) per recording, in order; a task that fails as a whole
    fails each of its recordings."""
    import functools

    from synpipe.engine.context import Failure, call_item
    from synpipe.errors import StageError
    from synpipe.stages import retarget as stage

    t = robot_target("kuka_lwr4p")
    assert isinstance(t, ArmTarget)
    start = t.start_joints("right")
    good = _arm_recording(t, np.repeat(start[None], 4, axis=0), "right")
    plain = Recording(id="x", joint_names=("a",), time=np.arange(2.0), values=np.zeros((2, 1)),
                      meta={"source_file": "k.csv"})
    recs = [dataclasses.replace(good, id=f"r{i}") if i != 3 else plain for i in range(5)]
    labels = [f"file{i}" for i in range(5)]
    tasks: list[int] = []

    class Ctx:
        def map(self, fn, items, *, desc, labels):  # type: ignore[no-untyped-def]
            tasks.extend(len(it) for it in items)
            outs = [call_item(fn, it) for it in items]
            return ([v if ok else None for ok, v in outs],
                    [Failure(lab, v) for (ok, v), lab in zip(outs, labels, strict=True) if not ok])

    monkeypatch.setattr(stage, "BATCH", 2)
    rc = {"reference": None, "side": "right", "tol_deg": 0.01, "max_iter": 200, "target": "kuka_lwr4p"}
    fn = functools.partial(stage.retarget_batch, target=t, rc=rc, subjects={}, subjects_file=None)
    results, failures = stage._map_batches(Ctx(), fn, recs, "arm", labels)  # type: ignore[arg-type]
    assert tasks == [2, 1, 2]
    assert [None if r is None else r[0].id for r in results] == ["r0", "r1", "r2", None, "r4"]
    assert [f.item for f in failures] == ["file3"] and "expected an MVNX recording" in failures[0].message

    def broken(batch):  # type: ignore[no-untyped-def]
        if any(r.id == "r4" for r in batch):
            raise StageError("the whole task failed")
        return fn(batch)

    tasks.clear()
    results, failures = stage._map_batches(Ctx(), broken, recs, "arm", labels)  # type: ignore[arg-type]
    assert [None if r is None else r[0].id for r in results] == ["r0", "r1", "r2", None, None]
    assert [(f.item, f.message) for f in failures] == [
        ("file3", "the whole task failed"), ("file4", "the whole task failed")]
