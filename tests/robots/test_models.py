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
    svh_coupling_differences,
    ub_hand_iv,
)
from synpipe.robots.models import SVH_EQ1_JOINTS, SVH_EQ1_S, UB_HAND_IV_TABLE1

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
REFERENCE = REAL / "reference"
needs_svh = pytest.mark.skipif(not (REFERENCE / "schunk_svh" / "svh_joints_derived.json").is_file(),
                               reason="shared/data/real/reference/schunk_svh is absent")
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
    for coupling in ("eq1", "json"):
        tree = schunk_svh(coupling=coupling)
        assert (tree.n_joints, tree.n_motors, tree.n_tips) == (20, 9, 5)
        assert set(tree.joint_names) == set(SVH_EQ1_JOINTS)
        # the spread motor ties index, ring and little finger into one block
        blocks = sorted(sorted(t.tolist()) for t, _ in tree.motor_blocks() if t.size)
        assert blocks == [[0], [1, 3, 4], [2]]
        assert np.all(np.isfinite(tree.motor_lower)) and np.all(np.isfinite(tree.motor_upper))
    eq1 = schunk_svh()
    rows = [eq1.joint_names.index(n) for n in SVH_EQ1_JOINTS]
    np.testing.assert_allclose(eq1.S[rows], SVH_EQ1_S)
    left = schunk_svh(side=-1.0)
    q = np.zeros((1, 20))
    # mirrored hand: the thumb opposition origin's x changes sign
    assert not np.allclose(left.fk(q), eq1.fk(q))


@needs_svh
def test_svh_coupling_differences_are_reported() -> None:
    diffs = svh_coupling_differences()
    kinds = {(d.joint, d.kind) for d in diffs}
    assert ("q_p_o", "missing_joint") in kinds  # the palm joint of eq. (1) is not in the JSON
    by_joint = {d.joint: d for d in diffs}
    # eq. (1) drives thumb CM and MCP equally (0.29, 0.29); the JSON's j3 is not exactly 1x
    assert by_joint["q_t_mcp"].kind == "ratio" and by_joint["q_t_mcp"].eq1 == pytest.approx(1.0)
    assert abs(by_joint["q_t_mcp"].relative) > 1e-3
    # ring PIP: eq. (1) 0.36 / 0.26
    assert by_joint["q_r_pip"].eq1 == pytest.approx(0.36 / 0.26)
    # the spread ratios agree (0.25 : 0.25 : 0.5 and 0.5 : 0.5 : 1)
    assert "q_i_s" not in by_joint and "q_r_s" not in by_joint
    for d in diffs:
        assert d.kind in ("missing_joint", "ratio", "unactuated")
    loose = svh_coupling_differences(rtol=1.0)
    assert [(d.joint, d.kind) for d in loose] == [(d.joint, d.kind) for d in diffs if d.kind != "ratio"]


def test_missing_reference_data_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ReferenceDataMissing, match="svh_joints_derived.json.*got no such file"):
        schunk_svh(reference_dir=tmp_path)
    with pytest.raises(ReferenceDataMissing, match="HumanHand20DOF.xml.*got no such file"):
        graspit_hand("human20", reference_dir=tmp_path)
    with pytest.raises(ReferenceDataMissing, match="ShadowHand.xml"):
        graspit_hand("shadow", reference_dir=tmp_path)
    with pytest.raises(ReferenceDataMissing, match="svh_joints_derived.json"):
        svh_coupling_differences(reference_dir=tmp_path)


def test_malformed_reference_files_are_format_errors(tmp_path: Path) -> None:
    (tmp_path / "schunk_svh").mkdir()
    (tmp_path / "schunk_svh" / "svh_joints_derived.json").write_text("{not json")
    with pytest.raises(FormatError, match="expected JSON with a 'joints' list"):
        schunk_svh(reference_dir=tmp_path)
    (tmp_path / "schunk_svh" / "svh_joints_derived.json").write_text('{"joints": []}')
    with pytest.raises(FormatError, match="expected SVH joints"):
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
    tree = ub_hand_iv(coupled=False)
    q = np.random.default_rng(2).uniform(-1, 1, (10, 20))
    for c, (name, rows) in enumerate(UB_HAND_IV_TABLE1.items()):
        robot = rtb.DHRobot([rtb.RevoluteDH(d=d * 1e-3, a=a * 1e-3, alpha=np.deg2rad(al),
                                            offset=np.deg2rad(th)) for d, th, a, al in rows])
        for f in range(10):
            np.testing.assert_allclose(tree.fk_poses(q[f])[0, c],
                                       np.asarray(robot.fkine(q[f, 4 * c:4 * c + 4]).A), atol=1e-9)
        assert tree.tip_names[c] == name
