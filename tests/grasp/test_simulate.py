"""Grasp execution: a tiny two-finger hand holds a cylinder it closes around, an open hand does not;
the human hand's model matches the documented hand model; bad input is one clear error."""

from __future__ import annotations

import numpy as np
import pytest

from synpipe.core.hand_model import fingertips_from_glove_angles
from synpipe.errors import ConfigError, StageError
from synpipe.grasp.hands import SimHand, compile_spec, human_hand
from synpipe.grasp.jobs import grasp_jobs, hand_trajectory
from synpipe.grasp.objects import load_objects, objects_from_mapping
from synpipe.grasp.simulate import SimParams, execute_grasp
from synpipe.joints import CYBERGLOVE_LIMITS, CYBERGLOVE_SENSORS
from synpipe.recording import Recording

CYLINDER = objects_from_mapping({"rod": {"shape": "cylinder", "radius_m": 0.02, "height_m": 0.1,
                                         "mass_kg": 0.1, "friction": 0.8}}, "test")["rod"]


FINGERS = ("thumb", "index", "middle")


def gripper() -> SimHand:
    """Palm (x distal, z dorsal) with a thumb hanging palmar at x = -40 mm and two fingers at
    x = +40 mm, y = ±30 mm, that swing towards each other about ±y: the smallest hand that can
    close around a cylinder under its palm with three contacts."""
    finger = ('<body name="{n}_base" pos="{x} {y} -0.012"><joint name="{n}" axis="0 {s} 0" range="-0.2 1.2"/>'
              '<geom type="capsule" fromto="0 0 0 0 0 -0.045" size="0.006"/>'
              '<body name="{n}_tip" pos="0 0 -0.051"/></body>')
    xml = ('<mujoco><compiler angle="radian"/><worldbody><body name="palm">'
           '<geom type="box" size="0.06 0.05 0.01" mass="0.3"/>'
           + finger.format(n="thumb", x=-0.04, y=0, s=-1) + finger.format(n="index", x=0.04, y=0.03, s=1)
           + finger.format(n="middle", x=0.04, y=-0.03, s=1) + '</body></worldbody></mujoco>')
    palm = np.eye(4)  # the palm frame: x distal (thumb at -x), z dorsal
    return SimHand(name="gripper", columns=FINGERS, xml=xml, kind="mjcf", actuated=FINGERS,
                   ctrl_from_columns=np.eye(3), ctrl_offset=np.zeros(3),
                   fingers={f: (f"{f}_base", f"{f}_tip") for f in FINGERS},
                   tips={f: f"{f}_tip" for f in FINGERS}, palm=palm)


def closing(q_final: float, n: int = 101, duration: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0, duration, n)
    return np.outer(t / duration, [q_final] * 3), t


def test_a_power_grasp_around_a_cylinder_holds() -> None:
    x, t = closing(1.0)
    r = execute_grasp(gripper(), CYLINDER, x, t, grasp_type="large_diameter")
    assert r.success, r.verdict
    assert r.epsilon > 0
    assert set(r.touching) == set(FINGERS)
    assert r.moved_mm < 10 and r.turned_deg < 10
    assert 0 < r.step_share < 1


def test_an_open_hand_drops_the_object() -> None:
    t = np.linspace(0, 1, 51)
    r = execute_grasp(gripper(), CYLINDER, np.zeros((51, 3)), t, grasp_type="large_diameter")
    assert not r.success
    assert r.epsilon == 0.0
    assert "no contact" in r.verdict


def test_a_grasp_that_closes_too_little_drops_it_and_says_so() -> None:
    # closing 0.05 rad of 1.2: the joints close on until a link touches, so this one still grasps;
    # a hand whose fingers cannot reach (range capped below the object) never touches
    x, t = closing(0.05)
    r = execute_grasp(gripper(), CYLINDER, x, t, grasp_type="large_diameter")
    assert r.success, r.verdict  # seed 002's closing onto the surface from 90 % of the final closing
    far = gripper()
    far = SimHand(**{**far.__dict__, "xml": far.xml.replace('range="-0.2 1.2"', 'range="-0.2 0.1"')})
    r = execute_grasp(far, CYLINDER, x, t, grasp_type="large_diameter")
    assert not r.success
    assert "never touched" in r.verdict


def test_human_hand_matches_the_documented_hand_model() -> None:
    import mujoco

    hand = human_hand()
    m = compile_spec(mujoco.MjSpec.from_string(hand.xml))
    d = mujoco.MjData(m)
    lo = np.array([CYBERGLOVE_LIMITS[s][0] for s in CYBERGLOVE_SENSORS])
    hi = np.array([CYBERGLOVE_LIMITS[s][1] for s in CYBERGLOVE_SENSORS])
    q = np.random.default_rng(0).uniform(lo, hi, (50, len(CYBERGLOVE_SENSORS)))
    worst = 0.0
    for qi, u in zip(q, hand.ctrl(q), strict=True):
        for j, v in zip(hand.actuated, u, strict=True):
            d.qpos[m.jnt_qposadr[m.joint(j).id]] = v
        mujoco.mj_kinematics(m, d)
        tips = np.array([d.site_xpos[m.site(f"{f}_tip").id]
                         for f in ("thumb", "index", "middle", "ring", "little")])
        worst = max(worst, float(np.abs(tips - fingertips_from_glove_angles(qi[None])[0]).max()))
    assert worst < 1e-9


def test_wrong_joint_set_is_one_clear_error() -> None:
    with pytest.raises(StageError, match="expected the joints of hand human .*without"):
        hand_trajectory(human_hand(), ("a", "b"), np.zeros((3, 2)), "g01.csv")


def test_trajectory_errors_name_the_recording() -> None:
    x, t = closing(1.0)
    with pytest.raises(StageError, match="rec7: expected a trajectory of at least 2 frames"):
        execute_grasp(gripper(), CYLINDER, x[:, :1], t, grasp_type="large_diameter", where="rec7")
    x[3, 0] = np.nan
    with pytest.raises(StageError, match="rec7: frame 3: expected finite"):
        execute_grasp(gripper(), CYLINDER, x, t, grasp_type="large_diameter", where="rec7")
    with pytest.raises(StageError, match="grasp type 'juggle'"):
        execute_grasp(gripper(), CYLINDER, *closing(1.0), grasp_type="juggle")


def test_objects_without_dimensions_or_unknown_are_refused(tmp_path) -> None:
    with pytest.raises(ConfigError, match="object 'can'.*a cylinder needs"):
        objects_from_mapping({"can": {"shape": "cylinder", "radius_m": 0.03, "mass_kg": 0.3}}, "objects.yaml")
    f = tmp_path / "objects.yaml"
    f.write_text("can: {shape: cylinder, radius_m: 0.03, height_m: 0.1, mass_kg: [1\n")
    with pytest.raises(ConfigError, match=r"objects.yaml:\d+: expected YAML"):
        load_objects(f)
    rec = Recording(id="g01_x", joint_names=("a",), time=np.arange(3.0), values=np.zeros((3, 1)),
                    meta={"task": "large_diameter", "object": "teapot", "source_file": "grasps/g01_x.csv"})
    jobs, bad = grasp_jobs([rec], [], {"rod": CYLINDER}, model=None)
    assert jobs == [] and len(bad) == 1
    assert bad[0][0] == "grasps/g01_x.csv"
    assert "g01_x.csv: expected an object of the catalogue (rod), got 'teapot'" in bad[0][1]


def test_the_simulation_is_deterministic() -> None:
    x, t = closing(1.0)
    a = execute_grasp(gripper(), CYLINDER, x, t, grasp_type="large_diameter", params=SimParams(shakes=0))
    b = execute_grasp(gripper(), CYLINDER, x, t, grasp_type="large_diameter", params=SimParams(shakes=0))
    assert a.epsilon == b.epsilon and np.array_equal(a.qpos, b.qpos)


def test_a_grasp_repeated_gives_the_same_result() -> None:
    # the model's MjData is reused from grasp to grasp: a grasp must not see the one before it
    x, t = closing(1.0)
    first = execute_grasp(gripper(), CYLINDER, x, t, grasp_type="large_diameter")
    execute_grasp(gripper(), CYLINDER, np.zeros_like(x), t, grasp_type="tip_pinch")
    again = execute_grasp(gripper(), CYLINDER, x, t, grasp_type="large_diameter")
    for name in ("epsilon", "success", "n_contacts", "max_penetration_mm", "moved_mm", "turned_deg",
                 "touching", "verdict", "closing_frame"):
        assert getattr(first, name) == getattr(again, name), name
    np.testing.assert_array_equal(first.qpos, again.qpos)
    np.testing.assert_array_equal(first.contacts, again.contacts)


def test_every_hand_object_contact_has_the_configured_stiffness() -> None:
    """MuJoCo mixes the ``solref`` of a contact's two geoms: the hand's geoms carry the object's
    time constant, so every hand-object contact has ``contact_timeconst`` (with MuJoCo's default
    0.02 s on the hand the contacts had 0.012 s, and fingers sank 6-7 mm into the objects)."""
    from synpipe.grasp.simulate import _compiled

    params = SimParams(contact_timeconst=0.005)
    x, t = closing(1.0)
    r = execute_grasp(gripper(), CYLINDER, x, t, grasp_type="large_diameter", params=params)
    assert r.success, r.verdict
    _, info = _compiled(gripper(), CYLINDER, params)  # the cached model and its data, held
    data, og = info["data"], int(info["object_geom"])
    pairs = [c for c in (data.contact[i] for i in range(data.ncon)) if og in (c.geom1, c.geom2)]
    assert pairs
    for c in pairs:
        np.testing.assert_allclose(c.solref, [0.005, 1.0], rtol=0, atol=1e-12)
