"""URDF robots: forward kinematics against pinocchio, mimic couplings, xacro, ``target: urdf``, bad files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from synpipe.robots.models import ROBOT_HANDS, default_reference_dir, robot_hand
from synpipe.robots.retarget import HandTarget, guess_finger_tips, robot_target
from synpipe.robots.urdf import UrdfError, read_urdf

HANDS_DIR = default_reference_dir() / "robot_hands"
needs_hands = pytest.mark.skipif(not HANDS_DIR.is_dir(),
                                 reason="shared/data/real/reference/robot_hands is absent")


@needs_hands
@pytest.mark.parametrize("which", sorted(ROBOT_HANDS))
def test_fk_agrees_with_pinocchio(which: str) -> None:
    """Issue 15: every joint frame and every tip of the URDF trees equals pinocchio's, to 1e-9 m, at
    1000 random configurations within the limits (mimic joints set by the coupling)."""
    pin = pytest.importorskip("pinocchio")
    model = robot_hand(which)
    tree = model.tree
    pm = pin.buildModelFromUrdf(str(model.path))
    data = pm.createData()
    rng = np.random.default_rng(0)
    motors = rng.uniform(tree.motor_lower, tree.motor_upper, (1000, tree.n_motors))
    q = tree.joints_from_motors(motors)
    frames = tree.joint_frames(q)
    tips = tree.fk_poses(q)
    root = pm.getFrameId(model.root_link)
    q_index = [pm.joints[pm.getJointId(n)].idx_q for n in tree.joint_names]
    tip_frames = [pm.getFrameId(model.tip_links[t]) for t in tree.tip_names]
    joint_ids = [pm.getJointId(n) for n in tree.joint_names]
    worst = 0.0
    for k in range(q.shape[0]):
        qp = pin.neutral(pm)
        qp[q_index] = q[k]
        pin.forwardKinematics(pm, data, qp)
        pin.updateFramePlacements(pm, data)
        to_root = data.oMf[root].inverse()
        for j, jid in enumerate(joint_ids):
            worst = max(worst, float(np.abs((to_root * data.oMi[jid]).homogeneous - frames[k, j]).max()))
        for t, fid in enumerate(tip_frames):
            worst = max(worst, float(np.abs((to_root * data.oMf[fid]).homogeneous - tips[k, t]).max()))
    assert worst < 1e-9, worst


@needs_hands
def test_built_in_hands_as_described() -> None:
    svh, shadow, allegro = (robot_hand(w) for w in ("schunk_svh", "shadow_hand", "allegro_hand"))
    assert (svh.tree.n_joints, svh.tree.n_motors) == (20, 9)  # 20 revolute, 11 of them mimic
    assert (shadow.tree.n_joints, shadow.tree.n_motors) == (22, 22)
    assert shadow.left_out == ("WRJ2", "WRJ1")  # above the palm: move no fingertip in its frame
    assert (allegro.tree.n_joints, allegro.tree.n_motors) == (16, 16)
    assert set(allegro.tree.tip_names) == {"thumb", "index", "middle", "ring"}
    # the fixed joints are folded in: the SVH fingers hang from one palm (f4 and the tip joints)
    assert len({round(float(p), 6) for p in svh.tree.pre[:, 0, 3]}) > 3


def _write(tmp_path: Path, body: str, name: str = "hand.urdf") -> Path:
    path = tmp_path / name
    path.write_text(f'<?xml version="1.0"?>\n<robot name="toy">\n{body}\n</robot>\n')
    return path


LINKS = "".join(f'<link name="{n}"/>' for n in ("palm", "a", "b", "tip", "c", "d", "tip2"))
CHAIN = """
<joint name="j1" type="revolute"><parent link="palm"/><child link="a"/>
  <origin xyz="0.01 0 0.02" rpy="0 0 0.3"/><axis xyz="0 1 0"/><limit lower="-1" upper="1"/></joint>
<joint name="j2" type="revolute"><parent link="a"/><child link="b"/>
  <origin xyz="0.04 0 0" rpy="0.1 0 0"/><axis xyz="0 1 0"/><limit lower="0" upper="1.5"/>
  <mimic joint="j1" multiplier="0.5" offset="0.1"/></joint>
<joint name="tipj" type="fixed"><parent link="b"/><child link="tip"/><origin xyz="0.03 0 0"/></joint>
<joint name="k1" type="continuous"><parent link="palm"/><child link="c"/>
  <origin xyz="0 0.02 0"/><axis xyz="0 0 1"/></joint>
<joint name="k2" type="revolute"><parent link="c"/><child link="d"/>
  <origin xyz="0.05 0 0"/><axis xyz="0 1 0"/><limit lower="-0.5" upper="0.5"/>
  <mimic joint="j2" multiplier="2"/></joint>
<joint name="tip2j" type="fixed"><parent link="d"/><child link="tip2"/><origin xyz="0.02 0 0"/></joint>
"""


def test_a_small_urdf_becomes_a_tree(tmp_path: Path) -> None:
    model = read_urdf(_write(tmp_path, LINKS + CHAIN))
    tree = model.tree
    assert tree.joint_names == ("j1", "j2", "k1", "k2")
    assert tree.motor_names == ("j1", "k1") and tree.tip_names == ("tip", "tip2")
    # mimic of a mimic: k2 = 2 (0.5 j1 + 0.1) = j1 + 0.2
    np.testing.assert_allclose(tree.S[3], [1.0, 0.0])
    assert tree.q0[3] == pytest.approx(0.2)
    assert np.isinf(tree.lower[2]) and np.isinf(tree.upper[2])  # continuous
    # the tip is the fixed tip link's frame: at q = 0 the first chain is 0.04 + 0.03 m long
    q = tree.joints_from_motors(np.zeros((1, 2)))
    R = np.array([[np.cos(0.3), -np.sin(0.3), 0], [np.sin(0.3), np.cos(0.3), 0], [0, 0, 1]])
    j2 = 0.1
    Ry = np.array([[np.cos(j2), 0, np.sin(j2)], [0, 1, 0], [-np.sin(j2), 0, np.cos(j2)]])
    Rx = np.array([[1, 0, 0], [0, np.cos(0.1), -np.sin(0.1)], [0, np.sin(0.1), np.cos(0.1)]])
    want = np.array([0.01, 0, 0.02]) + R @ (np.array([0.04, 0, 0]) + Rx @ Ry @ np.array([0.03, 0, 0]))
    np.testing.assert_allclose(tree.fk(q)[0, 0], want, atol=1e-12)
    named = read_urdf(model.path, tips={"thumb": "tip", "index": "tip2"}).tree
    assert named.tip_names == ("thumb", "index")
    # the palm mimic limits: j2 in [0, 1.5] with j2 = 0.5 j1 + 0.1 keeps j1 >= -0.2
    assert tree.motor_lower[0] == pytest.approx(-0.2)


def test_xacro_files_are_expanded(tmp_path: Path) -> None:
    pytest.importorskip("xacro")
    body = ('<xacro:property name="len" value="0.04"/>' + LINKS
            + CHAIN.replace('xyz="0.04 0 0"', 'xyz="${len} 0 0"'))
    path = tmp_path / "hand.urdf.xacro"
    path.write_text('<?xml version="1.0"?>\n<robot name="toy" xmlns:xacro="http://www.ros.org/wiki/xacro">\n'
                    f"{body}\n</robot>\n")
    plain = read_urdf(_write(tmp_path, LINKS + CHAIN)).tree
    expanded = read_urdf(path).tree
    np.testing.assert_allclose(expanded.pre, plain.pre)


@pytest.mark.parametrize(("edit", "message"), [
    (lambda b: b.replace('<parent link="a"/>', '<parent link="nowhere"/>'),
     r"hand.urdf:\d+: joint 'j2': expected its parent link 'nowhere' among the file's links"),
    (lambda b: b + '<joint name="back" type="fixed"><parent link="b"/><child link="palm"/></joint>',
     r"hand.urdf:\d+: link '\w+': expected a tree of links, got a joint loop"),
    (lambda b: b.replace('<mimic joint="j1"', '<mimic joint="ghost"'),
     r"hand.urdf:\d+: joint 'j2': expected <mimic joint> to name a joint of the file, got 'ghost'"),
    (lambda b: b.replace('<mimic joint="j1"', '<mimic joint="tipj"'),
     r"joint 'j2': expected <mimic joint> to name a moving joint, got the fixed joint 'tipj'"),
    (lambda b: b.replace('xyz="0.01 0 0.02"', 'xyz="nan 0 0.02"'),
     r"hand.urdf:\d+: joint 'j1': expected a finite <origin>, got \[nan"),
    (lambda b: b.replace('type="continuous"', 'type="prismatic"'),
     r"joint 'k1': expected a revolute, continuous or fixed joint, got type 'prismatic'"),
    (lambda b: b.replace('<limit lower="-1" upper="1"/>', ""),
     r"joint 'j1': expected <limit lower upper> on a revolute joint, got none"),
])
def test_bad_urdf_is_one_line_naming_file_and_element(tmp_path: Path, edit, message: str) -> None:
    with pytest.raises(UrdfError, match=message) as info:
        read_urdf(_write(tmp_path, edit(LINKS + CHAIN)))
    assert "\n" not in str(info.value)


def test_mesh_only_tip_and_other_tip_errors(tmp_path: Path) -> None:
    # a distal link that ends in its mesh: no fixed tip link beyond the last joint
    body = LINKS + CHAIN.replace('<joint name="tipj" type="fixed"><parent link="b"/><child link="tip"/>'
                                 '<origin xyz="0.03 0 0"/></joint>', "")
    path = _write(tmp_path, body.replace('<link name="tip"/>', ""))
    with pytest.raises(UrdfError, match=r"link 'b': tip 'b': expected a tip frame beyond joint 'j2'.*mesh"):
        read_urdf(path)
    good = _write(tmp_path, LINKS + CHAIN, "good.urdf")
    with pytest.raises(UrdfError, match="tip 'thumb': expected a link named 'nope'"):
        read_urdf(good, tips={"thumb": "nope"})
    with pytest.raises(UrdfError, match="tip 'palm': expected a link that a joint moves"):
        read_urdf(good, tips=["palm"])
    with pytest.raises(UrdfError, match=r"expected the root \(palm\) link 'wrist' among the links"):
        read_urdf(good, root_link="wrist")
    (tmp_path / "broken.urdf").write_text("<robot><link name='a'>")
    with pytest.raises(UrdfError, match=r"broken.urdf:1: expected XML"):
        read_urdf(tmp_path / "broken.urdf")
    with pytest.raises(UrdfError, match="expected a URDF or xacro file, got no such file"):
        read_urdf(tmp_path / "missing.urdf")


def test_finger_names_are_guessed_from_the_tip_links() -> None:
    assert guess_finger_tips(["thtip", "fftip", "mftip", "rftip", "lftip"]) == {
        "thumb": "thtip", "index": "fftip", "middle": "mftip", "ring": "rftip", "little": "lftip"}
    assert guess_finger_tips(["thumb_tip", "index_tip", "imu"]) == {"thumb": "thumb_tip",
                                                                    "index": "index_tip"}
    assert guess_finger_tips(["link_3.0_tip", "link_7.0_tip"]) == {}


@needs_hands
def test_target_urdf_is_the_built_in_hand(tmp_path: Path) -> None:
    """``target: urdf`` on the Shadow file (tips guessed, palm named) is the built-in shadow_hand."""
    path = HANDS_DIR / "shadow" / "shadow_hand_right.urdf"
    mine = robot_target("urdf", {"urdf": path, "palm_link": "palm", "tips": None})
    built = robot_target("shadow_hand")
    assert isinstance(mine, HandTarget) and isinstance(built, HandTarget)
    np.testing.assert_allclose(mine.palm_axes, built.palm_axes)
    np.testing.assert_allclose(mine.tree.pre, built.tree.pre)
    allegro = HANDS_DIR / "allegro" / "allegro_hand_right.urdf"
    with pytest.raises(Exception, match=r"allegro_hand_right.urdf: expected tip links named like a thumb.*"
                                        r"set retarget.tips"):
        robot_target("urdf", {"urdf": allegro})
