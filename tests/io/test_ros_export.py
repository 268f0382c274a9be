"""Generated motions as ROS 2 bags of trajectory_msgs/msg/JointTrajectory, written and read back."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from synpipe.errors import ConfigError, FormatError
from synpipe.io.ros_export import (
    JOINT_TRAJECTORY,
    read_trajectory_bag,
    topic_name,
    write_trajectory_bag,
)
from synpipe.recording import Recording, Units


def random_motion(rng: np.random.Generator, rid: str, n: int = 25, *, velocities: bool = True,
                  units: Units = Units.RAD) -> Recording:
    t = np.cumsum(rng.uniform(0.01, 0.03, n)) + 3.0  # not starting at 0, not uniform
    return Recording(id=rid, joint_names=("j1", "j2", "j3"), time=t, values=rng.normal(size=(n, 3)),
                     units=units, velocities=rng.normal(size=(n, 3)) if velocities else None, meta={})


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_bag_round_trip(tmp_path: Path, storage: str) -> None:
    rng = np.random.default_rng(0)
    a, b, c = random_motion(rng, "a"), random_motion(rng, "b", velocities=False), random_motion(rng, "c", 7)
    got = write_trajectory_bag(tmp_path / "out", [("/x/joint_trajectory", a), ("/x/joint_trajectory", b),
                                                  ("/y/joint_trajectory", c)], storage=storage)  # type: ignore[arg-type]
    assert got["messages"] == 3 and got["points"] == 57 and got["topics"] == {"/x/joint_trajectory": 2,
                                                                             "/y/joint_trajectory": 1}
    back = read_trajectory_bag(tmp_path / "out")
    assert [(t, i) for t, i, _ in back] == [("/x/joint_trajectory", "a"), ("/x/joint_trajectory", "b"),
                                            ("/y/joint_trajectory", "c")]
    for (_, _, r), ref in zip(back, (a, b, c), strict=True):
        assert r.joint_names == ref.joint_names
        np.testing.assert_array_equal(r.values, ref.values)
        np.testing.assert_allclose(r.time, ref.time - ref.time[0], rtol=0, atol=1e-9)  # ns
        if ref.velocities is None:
            assert r.velocities is None
        else:
            np.testing.assert_array_equal(r.velocities, ref.velocities)
    # the motions follow one another on the bag's clock
    with AnyReader([tmp_path / "out"]) as reader:
        stamps = [ts for _, ts, _ in reader.messages()]
        assert all(c.msgtype == JOINT_TRAJECTORY for c in reader.connections)
    ends = [r.time[-1] - r.time[0] for r in (a, b)]
    assert stamps[1] - stamps[0] >= ends[0] * 1e9 and stamps[2] - stamps[1] >= ends[1] * 1e9


def test_unmeasured_frames_are_left_out(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    m = random_motion(rng, "m", velocities=False)
    values = m.values.copy()
    values[[3, 4]] = np.nan
    gappy = Recording(id="m", joint_names=m.joint_names, time=m.time, values=values, units=Units.RAD, meta={})
    got = write_trajectory_bag(tmp_path / "out", [("/t", gappy)])
    assert got["left_out"] == 2 and got["points"] == 23
    (_, _, r), = read_trajectory_bag(tmp_path / "out")
    np.testing.assert_array_equal(r.values, np.delete(values, [3, 4], axis=0))


def test_refusals_leave_nothing(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    (tmp_path / "there").mkdir()
    with pytest.raises(ConfigError, match="there: expected a new bag folder, got an existing one"):
        write_trajectory_bag(tmp_path / "there", [("/t", random_motion(rng, "a"))])
    with pytest.raises(FormatError, match="expected joint angles in rad for a JointTrajectory, got .* in m"):
        write_trajectory_bag(tmp_path / "new", [("/t", random_motion(rng, "a", units=Units.M))])
    with pytest.raises(ConfigError, match="--storage: expected sqlite3 or mcap, got 'zip'"):
        write_trajectory_bag(tmp_path / "new", [("/t", random_motion(rng, "a"))],
                             storage="zip")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="expected at least one motion"):
        write_trajectory_bag(tmp_path / "new", [])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["there"]


def test_topic_names_are_valid_ros_names() -> None:
    assert topic_name("synpipe", "1ds", "pca-pos.v2", "joint_trajectory") == \
        "/synpipe/_1ds/pca_pos_v2/joint_trajectory"
    assert topic_name("synpipe", "") == "/synpipe/_"
