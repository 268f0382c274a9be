"""Plausible values: every reader refuses what is finite but not data (issue 12).

One per-unit check (:func:`synpipe.recording.check_plausible`, called by
:func:`~synpipe.recording.check_recording`) and, per reader, the case that was read as data
before: 1e308 where a number was expected, angles that are degrees (or degrees converted to
degrees again), raw counts outside any ADC's range, and a relative time that starts below zero.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from mutations_bag_mmm import Message, bag1, bag2, jointstate_messages
from mutations_cyberglove import (
    raw_mat_fields,
    write_cal_mat,
    write_ltaquet,
    write_ninapro,
    write_raw_table,
)
from mutations_kinect_mvnx import synthetic_kinect_body, synthetic_kinect_hand, synthetic_mvnx_v4

from synpipe.errors import FormatError
from synpipe.io.angles import write_angles_csv
from synpipe.io.mmm import MMM_ARM_JOINTS, write_mmm
from synpipe.io.registry import read_any
from synpipe.recording import (
    COUNT_MAX,
    POSITION_LIMIT_M,
    RAD_LIMIT,
    Recording,
    Units,
    check_plausible,
    check_radians,
    check_recording,
)

NAMES = ("a", "b", "c")


# --------------------------------------------------------------------------------------------
# the one check


@pytest.mark.parametrize(("units", "value", "match"), [
    (Units.RAD, 57.3, r"x\.csv:frame 2: expected joint angles in rad \(\|angle\| <= 6\.78\), got "
                      r"57\.3 for b \(degrees\?\)$"),
    (Units.RAD, -1e308, r"x\.csv:frame 2: expected joint angles in rad \(\|angle\| <= 6\.78\), "
                        r"got -1e\+308 for b$"),
    (Units.M, 2500.0, r"x\.csv:frame 2: expected positions in m \(\|x\| <= 100\), got 2500 for b "
                      r"\(millimetres\?\)$"),
    (Units.M, 1e308, r"x\.csv:frame 2: expected positions in m \(\|x\| <= 100\), got 1e\+308 for "
                     r"b$"),
    (Units.COUNTS, -3.0, r"x\.csv:frame 2: expected raw counts in 0\.\.65535, got -3 for b$"),
    (Units.COUNTS, 1e308, r"x\.csv:frame 2: expected raw counts in 0\.\.65535, got 1e\+308 for "
                          r"b$"),
    (Units.RAD, np.nan, r"x\.csv:frame 2: expected a finite value for b, got nan$"),
    (Units.M, -np.inf, r"x\.csv:frame 2: expected a finite value for b, got -inf$"),
])
def test_check_plausible_names_frame_joint_and_unit(units: Units, value: float,
                                                    match: str) -> None:
    v = np.full((4, 3), 0.5)
    v[2, 1] = value
    v[3, 2] = value  # only the first offending value is named
    with pytest.raises(FormatError, match=match):
        check_plausible(v, NAMES, units, where="x.csv")


def test_check_plausible_bounds_are_inclusive_and_justified() -> None:
    assert RAD_LIMIT == pytest.approx(2 * np.pi + 0.5)
    assert POSITION_LIMIT_M == 100.0 and COUNT_MAX == 65535.0
    check_plausible(np.array([[RAD_LIMIT, -RAD_LIMIT, 0.0]]), NAMES, Units.RAD, where="x")
    check_plausible(np.array([[100.0, -100.0, 0.0]]), NAMES, Units.M, where="x")
    check_plausible(np.array([[0.0, 65535.0, 0.5]]), NAMES, Units.COUNTS, where="x")
    check_plausible(np.empty((0, 3)), NAMES, Units.RAD, where="x")


def test_check_plausible_place_file_units_and_nan() -> None:
    v = np.array([[0.1, np.nan, 0.2], [0.1, 0.2, 120.0]])
    with pytest.raises(FormatError, match=r"^x:line 9: expected positions in m .*got 120 for c"):
        check_plausible(v, NAMES, Units.M, where="x", place=lambda i: f"line {8 + i}",
                        allow_nan=True)
    with pytest.raises(FormatError, match=r"^x:frame 0: expected a finite value for b, got nan"):
        check_plausible(v, NAMES, Units.M, where="x")
    inf = np.array([[0.1, np.inf, 0.2]])
    with pytest.raises(FormatError, match=r"expected a finite value for b, got inf"):
        check_plausible(inf, NAMES, Units.M, where="x", allow_nan=True)  # NaN only
    deg = np.array([[10.0, -170.0, 9740.0]])  # 170 degrees converted to degrees again
    with pytest.raises(FormatError, match=r"^x:frame 0: expected joint angles in degrees "
                                          r"\(\|angle\| <= 389\), got 9740 for c \(converted to "
                                          r"degrees twice\?\)$"):
        check_plausible(deg, NAMES, Units.RAD, where="x", file_unit="deg")
    mm = np.array([[10.0, -1700.0, 2e5]])
    with pytest.raises(FormatError, match=r"expected positions in mm \(\|x\| <= 100000\), got "
                                          r"200000 for c$"):
        check_plausible(mm, NAMES, Units.M, where="x", file_unit="mm")


def test_check_radians_is_the_rad_check() -> None:
    with pytest.raises(FormatError, match=r"y:frame 0: expected joint angles in rad .* got 90 for a "
                                          r"\(degrees\?\)"):
        check_radians(np.array([[90.0, 0, 0]]), NAMES, where="y")


def _rec(units: Units, values: np.ndarray, time: np.ndarray | None = None) -> Recording:
    t = np.arange(values.shape[0], dtype=float) / 10 if time is None else time
    return Recording(id="r", joint_names=NAMES, time=t, values=values, units=units,
                     meta={"source_file": "r.dat"})


def test_check_recording_is_unit_aware_and_checks_relative_time() -> None:
    big = np.full((3, 3), 0.5)
    big[1, 0] = 1e308
    for units, what in ((Units.RAD, "joint angles in rad"), (Units.M, "positions in m"),
                        (Units.COUNTS, "raw counts")):
        with pytest.raises(FormatError, match=rf"r\.dat:frame 1: expected {what}"):
            check_recording(_rec(units, big))
    late = _rec(Units.RAD, np.zeros((3, 3)), np.array([-0.5, 0.0, 0.5]))
    check_recording(late)  # absolute times may be negative
    with pytest.raises(FormatError, match=r"r\.dat:frame 0: expected a time stamp >= 0 s \(times "
                                          r"are relative to the start\), got -0\.5 s"):
        check_recording(late, relative_time=True)


# --------------------------------------------------------------------------------------------
# each reader (each of these was read as data before the fix)


def _edit_line(path: Path, n: int, edit: Callable[[list[str]], list[str]],
               sep: str = ",") -> Path:
    lines = path.read_text().splitlines()
    parts = lines[n - 1].split() if sep == " " else lines[n - 1].split(sep)
    lines[n - 1] = sep.join(edit(parts))
    path.write_text("\n".join(lines) + "\n")
    return path


def test_kinect_body_1e308_and_stamp(tmp_path: Path) -> None:
    path = tmp_path / "body.csv"
    synthetic_kinect_body(path)
    _edit_line(path, 4, lambda f: [f[0], "1e308", *f[2:]])
    with pytest.raises(FormatError, match=r"body\.csv:line 4: expected positions in m "
                                          r"\(\|x\| <= 100\), got 1e\+308 for SpineBase\.x$"):
        read_any(path)
    synthetic_kinect_body(path)
    _edit_line(path, 3, lambda f: [f[0], f[1], "2694.67", *f[3:]])  # one value in mm
    with pytest.raises(FormatError, match=r"line 3: expected positions in m .*got 2694\.67 for "
                                          r"SpineBase\.y \(millimetres\?\)"):
        read_any(path)
    synthetic_kinect_body(path)
    _edit_line(path, 5, lambda f: ["1e308", *f[1:]])
    with pytest.raises(FormatError, match=r"body\.csv:line 5: expected an integer time stamp"):
        read_any(path)


def test_kinect_hand_fingertip_1e308(tmp_path: Path) -> None:
    path = tmp_path / "g.hand.csv"
    synthetic_kinect_hand(path)
    lines = path.read_text().splitlines()
    h = next(i for i, ln in enumerate(lines) if ln.startswith("time_s"))
    f = lines[h + 3].split(",")
    lines[h + 3] = ",".join([f[0], "1e308", *f[2:]])
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError, match=rf"g\.hand\.csv:line {h + 4}: expected positions in m "
                                          r".*got 1e\+308 for thumb_x$"):
        read_any(path)


def _mvnx_angles(text: str, edit: Callable[[int, list[str]], list[str]]) -> str:
    k = -1

    def one(m: re.Match[str]) -> str:
        nonlocal k
        k += 1
        return f"<jointAngle>{' '.join(edit(k, m.group(1).split()))}</jointAngle>"

    return re.sub(r"<jointAngle>([^<]*)</jointAngle>", one, text)


def test_mvnx_1e308_and_degrees_converted_twice(tmp_path: Path) -> None:
    src = tmp_path / "src.mvnx"
    synthetic_mvnx_v4(src)
    text = src.read_text()
    big = tmp_path / "big.mvnx"
    big.write_text(_mvnx_angles(text, lambda k, v: ["1e308", *v[1:]] if k == 3 else v))
    with pytest.raises(FormatError, match=r"big\.mvnx:frame 3: expected joint angles in degrees "
                                          r"\(\|angle\| <= 389\), got 1e\+308 for jT9T8\.x$"):
        read_any(big)
    twice = tmp_path / "twice.mvnx"
    twice.write_text(_mvnx_angles(text, lambda k, v: [f"{float(x) * 180 / np.pi:.6f}" for x in v]))
    with pytest.raises(FormatError, match=r"twice\.mvnx:frame 0: expected joint angles in degrees "
                                          r".*for \w+\.[xyz] \(converted to degrees twice\?\)$"):
        read_any(twice)
    pos = tmp_path / "pos.mvnx"
    pos.write_text(re.sub(r"<position>(\S+) ", r"<position>-1e308 ", text, count=6))
    with pytest.raises(FormatError, match=r"pos\.mvnx:frame 0: expected positions in m "
                                          r".*got -1e\+308 for segment Pelvis x"):
        read_any(pos)
    late = tmp_path / "late.mvnx"
    late.write_text(re.sub(r'(<frame time=")0(" index="0")', r"\g<1>-100\2", text, count=1))
    assert late.read_text() != text
    with pytest.raises(FormatError, match=r"late\.mvnx:frame 0: expected a time >= 0 ms \(MVNX "
                                          r"times count from the start\), got -100 ms"):
        read_any(late)


def _mmm(tmp_path: Path, time: np.ndarray, name: str = "m.xml") -> Path:
    n = time.size
    rec = Recording(id="m", joint_names=MMM_ARM_JOINTS, time=time,
                    values=np.full((n, len(MMM_ARM_JOINTS)), 0.2), meta={"subject": "s"})
    path = tmp_path / name
    write_mmm(path, rec)
    return path


def test_mmm_negative_first_time_stamp_named(tmp_path: Path) -> None:
    path = _mmm(tmp_path, np.arange(10) / 100 - 0.05)
    with pytest.raises(FormatError, match=r"m\.xml:frame 0: expected a time stamp >= 0 s \(times "
                                          r"are relative to the start\), got -0\.05 s"):
        read_any(path)
    text = path.read_text()
    root = tmp_path / "root.xml"
    root.write_text(_mmm(tmp_path, np.arange(4) / 100, "ok.xml").read_text().replace(
        "<RootPosition>0 0 0</RootPosition>", "<RootPosition>0 1e308 0</RootPosition>", 1))
    assert "1e308" in root.read_text() and text
    with pytest.raises(FormatError, match=r"root\.xml:frame 0: expected positions in mm "
                                          r"\(\|x\| <= 100000\), got 1e\+308 for RootPosition\.y"):
        read_any(root)


def test_mmm_sensor_layout_negative_first_time(tmp_path: Path) -> None:
    from synpipe.io.mmm_sensors import write_mmm_sensor_layout

    rec = Recording(id="m", joint_names=MMM_ARM_JOINTS, time=np.arange(6) / 100 - 0.02,
                    values=np.full((6, 14), 0.1), meta={"subject": "s"})
    path = tmp_path / "s.xml"
    write_mmm_sensor_layout(path, rec)
    with pytest.raises(FormatError, match=r"s\.xml:line \d+: expected a timestep >= 0 s .*got "
                                          r"-0\.02 s \(measurement 0\)"):
        read_any(path)


def test_ltaquet_1e308(tmp_path: Path) -> None:
    path = write_ltaquet(tmp_path / "log.txt", n=10)
    _edit_line(path, 6, lambda f: [*f[:9], "1e308", *f[10:]], sep=" ")
    with pytest.raises(FormatError, match=r"log\.txt:line 6: expected joint angles in rad .*got "
                                          r"1e\+308 for T-IPJ$"):
        read_any(path)


def test_angles_csv_positions_1e308(tmp_path: Path) -> None:
    rec = Recording(id="p", joint_names=("thumb.x", "thumb.y"), time=np.arange(5) / 10,
                    values=np.full((5, 2), 0.05), units=Units.M)
    path = tmp_path / "p.angles.csv"
    write_angles_csv(path, rec)
    lines = path.read_text().splitlines()
    lines[-2] = lines[-2].rsplit(",", 1)[0] + ",1e308"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError, match=rf"p\.angles\.csv:line {len(lines) - 1}: expected "
                                          r"positions in m .*got 1e\+308 for thumb\.y$"):
        read_any(path)


def test_rosbag_degrees_and_counts(tmp_path: Path) -> None:
    msgs = jointstate_messages(8)
    names = msgs[0][1]
    deg: list[Message] = [(t, n, [p * 57.3 + 20 for p in pos], vel) for t, n, pos, vel in msgs]
    b = bag1(tmp_path / "deg.bag", {"/hand/joint_states": deg})
    with pytest.raises(FormatError, match=rf"deg\.bag:message 0 on /hand/joint_states: expected "
                                          rf"joint angles in rad .*for {names[0]} \(degrees\?\)$"):
        read_any(b)
    neg: list[Message] = [(t, n, [-5.0] * len(pos), vel) for t, n, pos, vel in msgs]
    b2 = bag2(tmp_path / "neg", {"/glove/raw/joint_states": neg})
    with pytest.raises(FormatError, match=r"neg.*:message 0 on /glove/raw/joint_states: expected "
                                          r"raw counts in 0\.\.65535, got -5 for"):
        read_any(b2 / "metadata.yaml")


def test_raw_glove_readers_refuse_impossible_counts(tmp_path: Path) -> None:
    table = write_raw_table(tmp_path / "raw.csv", n=6)
    _edit_line(table, 4, lambda f: [*f[:2], "1e308", *f[3:]])
    with pytest.raises(FormatError, match=r"raw\.csv:line 4: expected raw counts in 0\.\.65535, "
                                          r"got 1e\+308 for ThumbMPJ$"):
        read_any(table)
    nina = write_ninapro(tmp_path / "n.mat")
    from scipy.io import loadmat, savemat

    fields = {k: v for k, v in loadmat(str(nina)).items() if not k.startswith("__")}
    fields["glove"][5, 3] = 1e308
    savemat(str(nina), fields)
    with pytest.raises(FormatError, match=r"n\.mat:frame 5: expected raw counts .*got 1e\+308 for "
                                          r"ThumbAb$"):
        read_any(nina)
    raw = raw_mat_fields(n=20)
    raw["rawData"] = raw["rawData"].astype(float)
    raw["rawData"][7, 0] = -40.0
    mat = write_cal_mat(tmp_path / "r.mat", raw)
    with pytest.raises(FormatError, match=r"r\.mat:frame 7: expected raw counts .*got -40 for "
                                          r"ThumbRotate$"):
        read_any(mat)
