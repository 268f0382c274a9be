"""Built-in robots: seed tables as printed, reference files read at run time, their errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from synpipe.errors import FormatError
from synpipe.robots import (
    ReferenceDataMissing,
    graspit_hand,
    kuka_lwr4p,
    schunk_svh,
    shadow_hand,
    svh_coupling_differences,
    ub_hand_iv,
)
from synpipe.robots.models import SVH_EQ1_JOINTS, SVH_EQ1_S, SVH_EQ1_TO_URDF, UB_HAND_IV_TABLE1

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
REFERENCE = REAL / "reference"
needs_svh = pytest.mark.skipif(
    not (REFERENCE / "robot_hands" / "schunk_svh" / "schunk_svh_hand_right.urdf").is_file(),
    reason="shared/data/real/reference/robot_hands is absent")
needs_graspit = pytest.mark.skipif(not (REFERENCE / "graspit").is_dir(),
                                   reason="shared/data/real/reference/graspit is absent")


def test_ub_hand_iv_is_table1_as_printed() -> None:
    tree = ub_hand_iv(coupled=False)
    assert tree.n_joints == 20 and tree.tip_names == ("thumb", "index", "middle", "ring", "little")
    # thumb link 1: d = -42.5 mm, theta_1 + 85 deg, a = 18 mm, alpha = -90 deg
    assert UB_HAND_IV_TABLE1["thumb"][0] == (-42.5, 85.0, 18.0, -90.0)
    assert UB_HAND_IV_TABLE1["thumb"][1] == (-1.65, -80.0, 24.57, 70.32)
    assert UB_HAND_IV_TABLE1["little"][1] == (0.0, 15.0, 35.0, 0.0)
    k = tree.joint_names.index("thumb_1")
    np.testing.assert_allclose(tree.pre[k][:2, :2], [[np.cos(np.deg2rad(85)), -np.sin(np.deg2rad(85))],
                                                      [np.sin(np.deg2rad(85)), np.cos(np.deg2rad(85))]])
    np.testing.assert_allclose(tree.post[k][:3, 3], [0.018, 0.0, -0.0425])
    # zero configuration of the middle finger: abduction frame, then 40 + 28 + 28.5 mm straight
    tip = tree.fk(np.zeros(20))[0, 2]
    np.testing.assert_allclose(np.linalg.norm(tip - [0, 0, -0.00491]), 0.018 + 0.040 + 0.028 + 0.0285)


def test_ub_hand_iv_tendon_gives_15_angles() -> None:
    tree = ub_hand_iv()
    assert (tree.n_joints, tree.n_motors) == (20, 15)
    rng = np.random.default_rng(0)
    m = rng.uniform(-1, 1, (10, 15))
    q = tree.joints_from_motors(m)
    for f in range(5):
        np.testing.assert_allclose(q[:, 4 * f + 3], q[:, 4 * f + 2])  # distal = medial
    assert len(tree.motor_blocks()) == 5
    half = ub_hand_iv(tendon_ratio=0.5)
    np.testing.assert_allclose(half.joints_from_motors(m)[:, 7], 0.5 * m[:, 5])


def test_svh_eq1_matrix() -> None:
    assert SVH_EQ1_S.shape == (20, 9)
    assert np.all((SVH_EQ1_S != 0).sum(axis=1) == 1)
    # seed 004 eq. (1): the spread motor m8 drives index 0.25, ring 0.25, little 0.5
    col = SVH_EQ1_S[:, 8]
    assert {SVH_EQ1_JOINTS[i]: col[i] for i in np.nonzero(col)[0]} == {"q_i_s": 0.25, "q_r_s": 0.25,
                                                                       "q_l_s": 0.5}
    np.testing.assert_allclose(SVH_EQ1_S.sum(axis=0), [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0])


@needs_svh
def test_svh_models() -> None:
    """The whole URDF: 20 revolute joints (8 fixed ones folded), 9 motors; eq. (1) on the same joints."""
    for coupling in ("urdf", "eq1"):
        tree = schunk_svh(coupling=coupling)
        assert (tree.n_joints, tree.n_motors, tree.n_tips) == (20, 9, 5)
        assert set(tree.joint_names) == set(SVH_EQ1_TO_URDF.values())
        assert set(tree.tip_names) == {"thumb", "index", "middle", "ring", "little"}
        # the spread motor ties index, ring and little; the opposition moves the palm joint j5,
        # which carries ring and little: one block of four tips, and the middle on its own
        blocks = sorted(sorted(tree.tip_names[k] for k in t) for t, _ in tree.motor_blocks() if t.size)
        assert blocks == [["index", "little", "ring", "thumb"], ["middle"]]
        assert np.all(np.isfinite(tree.motor_lower)) and np.all(np.isfinite(tree.motor_upper))
    eq1 = schunk_svh(coupling="eq1")
    rows = [eq1.joint_names.index(SVH_EQ1_TO_URDF[n]) for n in SVH_EQ1_JOINTS]
    np.testing.assert_allclose(eq1.S[rows], SVH_EQ1_S)
    urdf = schunk_svh()
    assert "right_hand_Finger_Spread" in urdf.motor_names
    spread = urdf.motor_names.index("right_hand_Finger_Spread")
    # index_spread = ring_spread = 0.5 Finger_Spread (the URDF's mimic)
    assert urdf.S[urdf.joint_names.index("right_hand_index_spread"), spread] == 0.5
    # both couplings give the same hand at zero motors, and the fingers share one palm frame
    np.testing.assert_allclose(eq1.fk(eq1.joints_from_motors(np.zeros(9))),
                               urdf.fk(urdf.joints_from_motors(np.zeros(9))), atol=1e-12)


@needs_svh
def test_svh_coupling_differences_are_reported() -> None:
    diffs = svh_coupling_differences()
    by_joint = {d.joint: d for d in diffs}
    # eq. (1) drives thumb CM and MCP equally (0.29, 0.29); the URDF's j3 is 1.01511 x
    assert by_joint["q_t_mcp"].kind == "ratio" and by_joint["q_t_mcp"].eq1 == pytest.approx(1.0)
    assert by_joint["q_t_mcp"].urdf == pytest.approx(1.01511)
    # ring PIP: eq. (1) 0.36 / 0.26 against the URDF's 1.3588
    assert by_joint["q_r_pip"].eq1 == pytest.approx(0.36 / 0.26)
    assert by_joint["q_r_pip"].relative == pytest.approx(1.3588 / (0.36 / 0.26) - 1.0)
    # the spread ratios agree (0.25 : 0.25 : 0.5 and 0.5 : 0.5 : 1), and the palm joint j5
    # follows the opposition 1 : 1 in both
    assert not {"q_i_s", "q_r_s", "q_p_o"} & set(by_joint)
    assert {d.kind for d in diffs} == {"ratio"}
    assert svh_coupling_differences(rtol=1.0) == []


def test_missing_reference_data_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ReferenceDataMissing, match="schunk_svh_hand_right.urdf.*got no such file"):
        schunk_svh(reference_dir=tmp_path)
    with pytest.raises(ReferenceDataMissing, match="shadow_hand_right.urdf"):
        shadow_hand(reference_dir=tmp_path)
    with pytest.raises(ReferenceDataMissing, match="HumanHand20DOF.xml.*got no such file"):
        graspit_hand("human20", reference_dir=tmp_path)
    with pytest.raises(ReferenceDataMissing, match="ShadowHand.xml"):
        graspit_hand("shadow", reference_dir=tmp_path)
    with pytest.raises(ReferenceDataMissing, match="schunk_svh_hand_right.urdf"):
        svh_coupling_differences(reference_dir=tmp_path)


def test_malformed_reference_files_are_format_errors(tmp_path: Path) -> None:
    (tmp_path / "robot_hands" / "schunk_svh").mkdir(parents=True)
    bad = tmp_path / "robot_hands" / "schunk_svh" / "schunk_svh_hand_right.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(FormatError, match=r"schunk_svh_hand_right.urdf:1: expected XML"):
        schunk_svh(reference_dir=tmp_path)
    hand = tmp_path / "graspit" / "HumanHand"
    hand.mkdir(parents=True)
    (hand / "HumanHand20DOF.xml").write_text("<robot><dof/><chain><joint><theta>q0</theta></joint>"
                                             "</chain></robot>")
    with pytest.raises(FormatError, match="expected 5 <chain> elements, got 1"):
        graspit_hand("human20", reference_dir=tmp_path)
    chain = ("<chain><transform><translation>0 0 0</translation></transform><joint type='Revolute'>"
             "<theta>{}</theta><d>0</d><a>10</a><alpha>0</alpha><minValue>0</minValue>"
             "<maxValue>90</maxValue></joint></chain>")
    (hand / "HumanHand20DOF.xml").write_text("<robot><dof/>" + chain.format("q0") * 5 + "</robot>")
    with pytest.raises(FormatError, match="expected theta 'dK'"):
        graspit_hand("human20", reference_dir=tmp_path)
    (hand / "HumanHand20DOF.xml").write_text("<robot><dof/>" + chain.format("d3") * 5 + "</robot>")
    with pytest.raises(FormatError, match="expected a DOF index below 1, got d3"):
        graspit_hand("human20", reference_dir=tmp_path)
    (hand / "HumanHand20DOF.xml").write_text("<robot><dof/>" + chain.format("d0*0.5") * 5 + "</robot>")
    tree = graspit_hand("human20", reference_dir=tmp_path)
    np.testing.assert_allclose(tree.S[:, 0], 0.5)
    np.testing.assert_allclose(tree.post[0][:3, 3], [0.010, 0.0, 0.0])  # mm -> m
    (hand / "HumanHand20DOF.xml").write_text("<robot")
    with pytest.raises(FormatError, match="expected GraspIt robot XML"):
        graspit_hand("human20", reference_dir=tmp_path)


@needs_graspit
def test_graspit_hands_read_at_run_time() -> None:
    human = graspit_hand("human20")
    assert (human.n_joints, human.n_motors, human.n_tips) == (20, 20, 5)
    assert np.allclose(human.S, np.eye(20))
    shadow = graspit_hand("shadow")
    assert (shadow.n_joints, shadow.n_motors) == (24, 20)
    # four coupled distal joints follow another joint's DOF with a multiplier below 1
    coupled_rows = [j for j in range(24) if 0 < np.abs(shadow.S[j]).max() < 1]
    assert len(coupled_rows) == 4
    assert all((np.abs(shadow.S[:, k]) > 0).sum() == 2 for k in np.nonzero(shadow.S[coupled_rows].any(0))[0])
    # lengths are metres: a hand is a few centimetres to a few decimetres across
    reach = np.linalg.norm(human.fk(np.zeros(20)), axis=-1)
    assert np.all((reach > 0.02) & (reach < 0.4))


def test_kuka_lwr4p() -> None:
    tree = kuka_lwr4p()
    assert (tree.n_joints, tree.tip_names) == (7, ("upper_arm", "flange"))
    x = tree.fk(np.zeros(7))[0]
    np.testing.assert_allclose(x[1], [0.0, 0.0, 0.3105 + 0.4 + 0.39 + 0.078], atol=1e-12)
    np.testing.assert_allclose(x[0], [0.0, 0.0, 0.3105 + 0.4], atol=1e-12)
    np.testing.assert_allclose(np.rad2deg(tree.upper), [170, 120, 170, 120, 170, 120, 170])


def test_kuka_matches_roboticstoolbox() -> None:
    rtb = pytest.importorskip("roboticstoolbox", reason="roboticstoolbox-python is an optional test extra")
    tree = kuka_lwr4p()
    d = (0.3105, 0.0, 0.4, 0.0, 0.39, 0.0, 0.078)
    alpha = (np.pi / 2, -np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, 0.0)
    robot = rtb.DHRobot([rtb.RevoluteDH(d=d[i], a=0.0, alpha=alpha[i]) for i in range(7)])
    q = np.random.default_rng(1).uniform(-2, 2, (20, 7))
    for f in range(20):
        np.testing.assert_allclose(tree.fk_poses(q[f])[0, 1], np.asarray(robot.fkine(q[f]).A), atol=1e-9)


def test_ub_hand_matches_roboticstoolbox() -> None:
    rtb = pytest.importorskip("roboticstoolbox", reason="roboticstoolbox-python is an optional test extra")
    tree = ub_hand_iv(coupled=False)  # the assumed finger bases as the DH robot's base
    q = np.random.default_rng(2).uniform(-1, 1, (10, 20))
    for c, (name, rows) in enumerate(UB_HAND_IV_TABLE1.items()):
        robot = rtb.DHRobot([rtb.RevoluteDH(d=d * 1e-3, a=a * 1e-3, alpha=np.deg2rad(al),
                                            offset=np.deg2rad(th)) for d, th, a, al in rows],
                            base=tree.bases[c])
        for f in range(10):
            np.testing.assert_allclose(tree.fk_poses(q[f])[0, c],
                                       np.asarray(robot.fkine(q[f, 4 * c:4 * c + 4]).A), atol=1e-9)
        assert tree.tip_names[c] == name
