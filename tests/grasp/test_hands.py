"""The URDF hands in MuJoCo (mimic joints as equality constraints, actuators on the actuated joints,
the palm frame) and the demo corpus's objects."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from synpipe.demo.corpus import GRASP_OBJECT_SHAPES, GRASP_OBJECTS, objects_yaml
from synpipe.errors import ConfigError
from synpipe.grasp.hands import compile_spec, sim_hand
from synpipe.grasp.objects import objects_from_mapping
from synpipe.grasp.simulate import SimParams, execute_grasp
from synpipe.robots.models import ROBOT_HANDS, default_reference_dir, robot_hand

needs_hands = pytest.mark.skipif(not (default_reference_dir() / "robot_hands").is_dir(),
                                 reason="shared/data/real/reference/robot_hands is absent")


@needs_hands
@pytest.mark.parametrize("which", sorted(ROBOT_HANDS))
def test_urdf_hands_drive_their_actuated_joints_and_couple_the_mimics(which: str) -> None:
    import mujoco

    hand = sim_hand(which)
    tree = robot_hand(which).tree
    assert hand.columns == tree.motor_names
    spec = mujoco.MjSpec.from_string(hand.xml)
    m = compile_spec(spec)
    n_mimic = len(spec.equalities)
    hinges = sum(int(m.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE) for i in range(m.njnt))
    assert len(hand.actuated) == hinges - n_mimic
    if which == "schunk_svh":
        assert n_mimic == 11  # 20 joints, 9 motors
    R = hand.palm[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-9)
    assert set(hand.fingers) == set(tree.tip_names)
    assert all(hand.fingers[f] for f in hand.fingers)


@needs_hands
def test_a_grasp_runs_on_the_svh_and_its_mimic_joints_follow() -> None:
    import mujoco

    from synpipe.grasp.simulate import _compiled

    hand = sim_hand("schunk_svh")
    obj = objects_from_mapping({"ball": {"shape": "sphere", "radius_m": 0.035, "mass_kg": 0.1}}, "x")["ball"]
    lo = np.array([-0.1] * len(hand.columns))
    t = np.linspace(0, 1.2, 61)
    x = np.outer(t / 1.2, np.full(len(hand.columns), 0.5)) + 0 * lo
    r = execute_grasp(hand, obj, x, t, grasp_type="power_sphere", params=SimParams(shakes=0))
    assert np.isfinite(r.epsilon) and r.n_contacts >= 0 and r.verdict
    model, info = _compiled(hand, obj, SimParams(shakes=0))
    for a1, a2, poly in info["eq"]:  # every mimic joint at q0 + ratio * its motor, within 0.05 rad
        assert abs(r.qpos[a1] - (poly[0] + poly[1] * r.qpos[a2])) < 0.05
    assert isinstance(model, mujoco.MjModel)


def test_unknown_hand_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="expected a hand among .*got 'ub_hand_iv'"):
        sim_hand("ub_hand_iv")
    with pytest.raises(ConfigError, match="urdf: PATH"):
        sim_hand("urdf")


def test_demo_objects_agree_with_the_corpus_sizes() -> None:
    catalogue = objects_from_mapping(yaml.safe_load(objects_yaml()), "objects.yaml")
    named = {o for objs in GRASP_OBJECTS.values() for o, _ in objs}
    assert set(catalogue) == named == set(GRASP_OBJECT_SHAPES)
    for objs in GRASP_OBJECTS.values():
        for name, size in objs:
            ext = 2 * catalogue[name].half_extents
            # the corpus's size is a diameter, an edge or (thin objects) the thickness
            assert any(np.isclose(size, e) for e in (ext.max(), ext.min(), ext[0])), name


def _tetrahedron_stl(path: Path) -> None:
    """A binary STL of a small tetrahedron (MuJoCo needs a mesh of positive volume)."""
    import struct

    v = np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.01]], dtype=np.float32)
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    data = bytearray(b"\0" * 80 + struct.pack("<I", len(faces)))
    for f in faces:
        data += struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *v[i]) for i in f) + b"\0\0"
    path.write_bytes(bytes(data))


PACKAGE_URDF = """<?xml version="1.0"?>
<robot name="tiny">
  <link name="palm">
    <inertial><mass value="0.1"/>
      <inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><mesh filename="package://tiny_hand/meshes/palm.stl"/></geometry></collision>
  </link>
  <link name="finger">
    <inertial><mass value="0.01"/>
      <inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><mesh filename='package://tiny_hand/meshes/finger.stl'/></geometry></collision>
  </link>
  <joint name="j1" type="revolute"><parent link="palm"/><child link="finger"/>
    <origin xyz="0 0 0.02"/><axis xyz="1 0 0"/><limit lower="0" upper="1.5" effort="1" velocity="1"/></joint>
</robot>
"""


def test_package_uris_resolve_like_ros_and_their_meshes_are_model_files(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """package://NAME/... is the folder NAME above the URDF, else on ROS_PACKAGE_PATH; MuJoCo then
    loads the meshes and the grasp key lists them (beside the URDF); an unknown package is one error
    naming it."""
    pytest.importorskip("mujoco")
    from synpipe.grasp.hands import package_root, resolve_package_uris, urdf_model_files

    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    pkg = tmp_path / "src" / "tiny_hand"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    for name in ("palm", "finger"):
        _tetrahedron_stl(pkg / "meshes" / f"{name}.stl")
    urdf = pkg / "urdf" / "tiny.urdf"
    urdf.write_text(PACKAGE_URDF)
    assert package_root("tiny_hand", urdf) == pkg.resolve()
    text = resolve_package_uris(PACKAGE_URDF, urdf)
    assert "package://" not in text and f'"{pkg.resolve()}/meshes/palm.stl"' in text
    assert f"'{pkg.resolve()}/meshes/finger.stl'" in text
    files = urdf_model_files(urdf)
    assert {f.name for f in files} == {"palm.stl", "finger.stl"}
    # a URDF moved out of its package: found through ROS_PACKAGE_PATH (a package.xml marks it)
    moved = tmp_path / "elsewhere" / "tiny.urdf"
    moved.parent.mkdir()
    moved.write_text(PACKAGE_URDF)
    with pytest.raises(ConfigError, match=r"tiny\.urdf: mesh package://tiny_hand/meshes/palm\.stl: "
                                          r"expected the package 'tiny_hand'"):
        urdf_model_files(moved)
    (pkg / "package.xml").write_text("<package><name>tiny_hand</name></package>")
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "src"))
    assert package_root("tiny_hand", moved) == pkg
    assert {f.name for f in urdf_model_files(moved)} == {"palm.stl", "finger.stl"}
