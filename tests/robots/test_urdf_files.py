"""Issue 15: the files a URDF hand is made of (a xacro's includes, its collision meshes) are part of
the stages' cache key, and the palm link is chosen by a stated rule."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from synpipe.cli import app
from synpipe.robots.models import ROBOT_HANDS, default_reference_dir
from synpipe.robots.retarget import HandTarget, robot_target
from synpipe.robots.urdf import UrdfError, choose_palm_link, read_urdf, urdf_files

HANDS_DIR = default_reference_dir() / "robot_hands"
needs_hands = pytest.mark.skipif(not HANDS_DIR.is_dir(),
                                 reason="shared/data/real/reference/robot_hands is absent")
XACRO_NS = 'xmlns:xacro="http://www.ros.org/wiki/xacro"'


def _finger(name: str, y: float, parent: str = "palm", n: int = 3, tip: str = "0.03") -> str:
    """A planar finger of ``n`` revolute joints from ``parent``, its tip link ``<name>tip``."""
    out, par = "", parent
    for k in range(n):
        child = f"{name}{k}"
        xyz = f"0.09 {y} 0" if k == 0 else "0.04 0 0"
        axis = "0 0 1" if (k == 0 and name == "th") else "0 1 0"
        out += (f'<link name="{child}"/><joint name="{name}_j{k}" type="revolute"><parent link="{par}"/>'
                f'<child link="{child}"/><origin xyz="{xyz}"/><axis xyz="{axis}"/>'
                f'<limit lower="-0.3" upper="1.6"/></joint>')
        par = child
    return out + (f'<link name="{name}tip"/><joint name="{name}_tipj" type="fixed"><parent link="{par}"/>'
                  f'<child link="{name}tip"/><origin xyz="{tip} 0 0"/></joint>')


#: a world link and a wrist joint above the palm (as the Shadow file has a forearm and two)
WRIST = ('<link name="world"/><link name="palm"/><joint name="wrist" type="revolute"><parent link="world"/>'
         '<child link="palm"/><axis xyz="0 1 0"/><limit lower="-1" upper="1"/></joint>')
TIPS = {"thumb": "thtip", "index": "fftip", "middle": "mftip"}


def _toy_xacro(folder: Path) -> Path:
    """hand.urdf.xacro: the thumb in the top file, index and middle in parts/fingers.xacro (which
    takes the tip length from parts/sizes.yaml)."""
    (folder / "parts").mkdir(parents=True)
    (folder / "parts" / "sizes.yaml").write_text("tip: 0.03\n")
    (folder / "parts" / "fingers.xacro").write_text(
        f'<?xml version="1.0"?>\n<robot {XACRO_NS}>'
        '<xacro:property name="sizes" value="${xacro.load_yaml(\'sizes.yaml\')}"/>'
        + _finger("ff", 0.0, tip="${sizes[\'tip\']}") + _finger("mf", -0.02, tip="${sizes[\'tip\']}")
        + "</robot>\n")
    top = folder / "hand.urdf.xacro"
    top.write_text(f'<?xml version="1.0"?>\n<robot name="toy" {XACRO_NS}>{WRIST}'
                   '<xacro:include filename="parts/fingers.xacro"/>' + _finger("th", 0.03, n=2)
                   + "</robot>\n")
    return top


def test_xacro_includes_are_the_files_it_reads(tmp_path: Path) -> None:
    pytest.importorskip("xacro")
    top = _toy_xacro(tmp_path)
    parts = tmp_path / "parts"
    assert urdf_files(top) == ((parts / "fingers.xacro").resolve(), (parts / "sizes.yaml").resolve())
    tree = read_urdf(top, root_link="palm", tips=TIPS).tree
    assert tree.tip_names == ("thumb", "index", "middle")
    plain = tmp_path / "plain.urdf"
    plain.write_text(f'<?xml version="1.0"?>\n<robot name="p">{WRIST}{_finger("th", 0.0)}</robot>\n')
    assert urdf_files(plain) == ()


def test_palm_link_by_the_rule(tmp_path: Path) -> None:
    """The palm is the top of the rigid body where the fingertips' chains meet; a name that does not
    confirm it is a warning naming the link used and palm_link."""
    def write(body: str) -> Path:
        path = tmp_path / f"h{len(list(tmp_path.iterdir()))}.urdf"
        path.write_text(f'<?xml version="1.0"?>\n<robot name="h">{body}</robot>\n')
        return path

    fingers = _finger("th", 0.03, n=2) + _finger("ff", 0.0) + _finger("mf", -0.02)
    path = write(WRIST + fingers)
    choice = choose_palm_link(path, list(TIPS.values()))
    assert (choice.link, choice.warning) == ("palm", None)
    target = robot_target("urdf", {"urdf": path, "palm_link": None, "tips": None})
    assert isinstance(target, HandTarget) and target.root_link == "palm"
    assert "wrist" not in target.tree.joint_names and target.warnings == ()
    assert any("palm link 'palm'" in a for a in target.assumptions)
    # the file's root, were it used, would put the wrist joint in every finger's chain
    assert "wrist" in read_urdf(path, tips=TIPS).tree.joint_names
    given = robot_target("urdf", {"urdf": path, "palm_link": "palm", "tips": None})
    assert not any("palm link" in a for a in given.assumptions)  # nothing chosen, nothing to report

    # no link named like a palm: the same link, and a warning that says how to set another
    hub = write((WRIST + fingers).replace('"palm"', '"hub"'))
    choice = choose_palm_link(hub, list(TIPS.values()))
    assert choice.link == "hub"
    assert choice.warning is not None and "'hub'" in choice.warning and "palm_link" in choice.warning
    assert robot_target("urdf", {"urdf": hub, "palm_link": None, "tips": None}).warnings == (choice.warning,)
    # a link named like a palm elsewhere (on the forearm side) is named in the warning
    pad = write(WRIST + fingers + '<link name="palm_pad"/><joint name="pad" type="fixed"><parent '
                'link="world"/><child link="palm_pad"/></joint>')
    choice = choose_palm_link(pad, list(TIPS.values()))
    assert choice.link == "palm" and choice.warning is not None and "palm_pad" in choice.warning
    # the fingers on a base link, "palm" a fixed child of it (the Allegro): the base, no warning
    on_base = fingers.replace('<parent link="palm"/>', '<parent link="base"/>')
    base = write('<link name="base"/><link name="palm"/><joint name="pj" type="fixed"><parent link="base"/>'
                 '<child link="palm"/></joint>' + on_base)
    choice = choose_palm_link(base, list(TIPS.values()))
    assert (choice.link, choice.warning) == ("base", None)
    # palm_link given: that link, whatever the rule would say
    assert choose_palm_link(path, list(TIPS.values()), "world").link == "world"
    with pytest.raises(UrdfError, match=r"h0.urdf: tip links: expected links of the file, got \['nope'\]"):
        choose_palm_link(path, ["thtip", "nope"])


@needs_hands
def test_the_shadow_file_without_palm_link_roots_at_its_palm() -> None:
    """The Shadow URDF's root is a world link above the forearm: without palm_link the rule roots the
    hand at ``palm`` (not the forearm), as the built-in shadow_hand; the rule gives every built-in
    hand's declared palm link."""
    path = HANDS_DIR / "shadow" / "shadow_hand_right.urdf"
    mine = robot_target("urdf", {"urdf": path, "palm_link": None, "tips": None})
    built = robot_target("shadow_hand")
    assert isinstance(mine, HandTarget) and isinstance(built, HandTarget)
    assert mine.root_link == "palm" and mine.warnings == ()
    assert mine.tree.joint_names == built.tree.joint_names
    np.testing.assert_allclose(mine.tree.pre, built.tree.pre)
    np.testing.assert_allclose(mine.palm_axes, built.palm_axes)
    for name, spec in ROBOT_HANDS.items():
        rule = choose_palm_link(HANDS_DIR.parent / spec.file, list(spec.tips.values()))
        assert rule.link == spec.palm_link, name


def _status(ws: Path, config: Path) -> dict[str, dict[str, str]]:
    r = CliRunner().invoke(app, ["status", "--config", str(config), "--json", "-C", str(ws)])
    assert r.exit_code == 0, r.output
    return {i["id"]: i for i in json.loads(r.stdout)["instances"]}


def test_an_edited_xacro_include_reruns_retarget(tmp_path: Path, small_demo_corpus: Path) -> None:
    """Editing a file the xacro includes makes retarget stale, naming that file; the run reruns it;
    editing it back finds the first result again."""
    pytest.importorskip("xacro")
    raw = tmp_path / "raw"
    raw.mkdir()
    for f in sorted((small_demo_corpus / "kinect").glob("*.hand.csv"))[:2]:
        shutil.copy(f, raw / f.name)
    shutil.copy(small_demo_corpus / "subjects.yaml", tmp_path / "subjects.yaml")
    top = _toy_xacro(tmp_path / "hand")
    config = tmp_path / "t.yaml"
    config.write_text(yaml.safe_dump({"name": "t", "datasets": {
        "kinect": {"raw": "raw"},
        "kinect_toy": {"retarget": {"source": "kinect", "target": "urdf", "urdf": str(top),
                                    "subjects": "subjects.yaml", "tips": TIPS, "max_iter": 20}}}}))

    def run_retarget() -> str:
        r = CliRunner().invoke(app, ["retarget", "--config", str(config), "-C", str(tmp_path)])
        assert r.exit_code == 0, r.output
        return r.output

    run_retarget()
    assert _status(tmp_path, config)["retarget:kinect_toy"]["state"] == "fresh"
    sizes = tmp_path / "hand" / "parts" / "sizes.yaml"
    sizes.write_text("tip: 0.035\n")
    st = _status(tmp_path, config)["retarget:kinect_toy"]
    assert st["state"] == "stale"
    assert st["reason"] == "input urdf changed (parts/sizes.yaml)"
    assert "retarget:kinect_toy started" in run_retarget()
    assert _status(tmp_path, config)["retarget:kinect_toy"]["state"] == "fresh"
    sizes.write_text("tip: 0.03\n")  # back: the first run's result is still in the cache
    assert _status(tmp_path, config)["retarget:kinect_toy"]["state"] == "fresh"
    (tmp_path / "hand" / "parts" / "fingers.xacro").write_text(
        (tmp_path / "hand" / "parts" / "fingers.xacro").read_text().replace('0.09 -0.02 0', '0.09 -0.025 0'))
    # named against the last run's inputs (sizes.yaml at 0.035): both differ from them
    assert _status(tmp_path, config)["retarget:kinect_toy"]["reason"] == \
        "input urdf changed (parts/fingers.xacro, parts/sizes.yaml)"
    # an include that does not expand: status still answers; the run is one error line
    (tmp_path / "hand" / "parts" / "fingers.xacro").write_text("<robot><link")
    assert _status(tmp_path, config)["retarget:kinect_toy"]["state"] == "stale"
    r = CliRunner().invoke(app, ["retarget", "--config", str(config), "-C", str(tmp_path)])
    assert r.exit_code == 1
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and "hand.urdf.xacro: expected a xacro file that expands" in errors[0], r.output
    assert "Traceback" not in r.output


def test_grasp_hand_files_include_its_collision_meshes(tmp_path: Path) -> None:
    """The grasp stages' key covers the includes and the collision meshes MuJoCo reads."""
    pytest.importorskip("mujoco")
    pytest.importorskip("xacro")
    from synpipe.grasp.hands import urdf_model_files

    top = _toy_xacro(tmp_path)
    (tmp_path / "meshes").mkdir()
    mesh = tmp_path / "meshes" / "tip.stl"
    mesh.write_text("solid t\nendsolid t\n")
    fingers = tmp_path / "parts" / "fingers.xacro"
    fingers.write_text(fingers.read_text().replace(
        '<link name="fftip"/>', '<link name="fftip"><collision><geometry><mesh filename="meshes/tip.stl"/>'
        '</geometry></collision><visual><geometry><mesh filename="meshes/visual.stl"/></geometry></visual>'
        '</link>'))
    files = urdf_model_files(top)
    assert files == (fingers.resolve(), (tmp_path / "parts" / "sizes.yaml").resolve(), mesh.resolve())
