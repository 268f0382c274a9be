"""Kinect v2 body CSV (real LabanotationSuite captures) and the synpipe Kinect hand CSV."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from mutations_kinect_mvnx import (
    kinect_body_arrays,
    kinect_hand_arrays,
    mutations_kinect_mvnx,
    synthetic_kinect_body,
    synthetic_kinect_hand,
)

from synpipe.core.kinematics import points_from_frame
from synpipe.errors import ConfigError, FormatError
from synpipe.io.kinect import (
    ELBOW_CHANNELS,
    FINGERTIPS,
    KINECT_V2_JOINTS,
    PANEL_LAYOUT_M,
    read_kinect_body,
    read_kinect_hand_csv,
    sniff_kinect_body,
    sniff_kinect_hand,
    write_kinect_body_csv,
    write_kinect_hand_csv,
)
from synpipe.io.registry import READERS, SNIFF_BYTES, read_any, sniff_format
from synpipe.io.store import read_recordings, write_recordings
from synpipe.recording import Units

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
KINECT = REAL / "kinect" / "labanotationsuite"
needs_real = pytest.mark.skipif(
    not KINECT.is_dir(),
    reason=f"real Kinect captures not found in {KINECT} (../shared/data is absent in a fresh "
    "clone)",
)

# PROVENANCE.md section 4: frames and tracked fraction (share of joint samples in state 2)
REAL_FACTS = {
    "Ges01_wavehand.csv": (154, 0.997),
    "Ges02_balancinghands.csv": (161, 0.999),
    "Ges03_drawlines.csv": (213, 0.997),
    "Ges04_comehere.csv": (172, 0.998),
}


def plain_parse(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Independent parse of a body CSV with numpy alone: stamps, positions, states."""
    table = np.genfromtxt(path, delimiter=",")[:, :-1]  # the trailing comma's empty column
    stamps = np.array([int(line.split(",")[0]) for line in path.read_text().splitlines()])
    block = table[:, 1:].reshape(len(table), 25, 4)
    return stamps, block[:, :, :3], block[:, :, 3].astype(int)


# --------------------------------------------------------------------------------------------
# real files


@needs_real
@pytest.mark.parametrize("name", sorted(REAL_FACTS))
def test_real_body_files(name: str) -> None:
    path = KINECT / name
    assert sniff_format(path) == "kinect_body"
    (rec,) = read_any(path, options={"origin": "camera"})
    frames, tracked = REAL_FACTS[name]
    assert rec.n_frames == frames
    assert rec.meta["tracked_fraction"] == pytest.approx(tracked, abs=5e-4)
    assert rec.units is Units.M and rec.n_joints == 75
    assert rec.joint_names[:4] == ("SpineBase.x", "SpineBase.y", "SpineBase.z", "SpineMid.x")
    assert rec.meta["source_format"] == "kinect_body" and rec.meta["timestamp_unit"] == "100ns"

    stamps, pos, state = plain_parse(path)
    assert rec.meta["first_timestamp"] == stamps[0]
    np.testing.assert_array_equal(rec.meta["tracking_state"], state)
    np.testing.assert_allclose(rec.time, (stamps - stamps[0]) * 1e-7, rtol=0, atol=1e-12)
    measured = state > 0
    np.testing.assert_array_equal(rec.values.reshape(-1, 25, 3)[measured], pos[measured])
    assert np.isnan(rec.values.reshape(-1, 25, 3)[~measured]).all()
    # the unit decision: median step ~330,000 ticks = 33 ms, the 30 Hz Kinect v2 body stream
    assert np.median(np.diff(stamps)) == pytest.approx(330_000, rel=0.01)
    assert rec.meta["rate_hz"] == pytest.approx(30.0, abs=0.02)  # Kinect v2: 30 Hz
    assert 5.0 < rec.time[-1] < 7.5  # a gesture lasts seconds, not hours


@needs_real
def test_real_body_derive_elbow_against_plain_computation() -> None:
    path = KINECT / "Ges01_wavehand.csv"
    (rec,) = read_kinect_body(path, derive_elbow=True)
    assert rec.units is Units.RAD and rec.joint_names == ELBOW_CHANNELS
    _, pos, _ = plain_parse(path)
    j = {n: k for k, n in enumerate(KINECT_V2_JOINTS)}
    for col, side in enumerate(("Left", "Right")):
        va = pos[:, j[f"Elbow{side}"]] - pos[:, j[f"Shoulder{side}"]]
        vf = pos[:, j[f"Wrist{side}"]] - pos[:, j[f"Elbow{side}"]]
        eq9 = np.arccos(np.sum(va * vf, axis=1)
                        / (np.linalg.norm(va, axis=1) * np.linalg.norm(vf, axis=1)))
        np.testing.assert_allclose(rec.values[:, col], eq9, atol=1e-7)
    assert rec.meta["joint_position"].shape == (154, 25, 3)


@needs_real
def test_real_body_in_the_store(tmp_path: Path) -> None:
    (rec,) = read_any(KINECT / "Ges02_balancinghands.csv")
    write_recordings(tmp_path / "r.h5", [rec])
    (back,) = read_recordings(tmp_path / "r.h5")
    assert back.units is Units.M
    np.testing.assert_array_equal(back.values, rec.values)
    np.testing.assert_array_equal(back.meta["tracking_state"], rec.meta["tracking_state"])


# --------------------------------------------------------------------------------------------
# synthetic body files


def test_body_round_trip_marks_untracked_and_inferred(tmp_path: Path) -> None:
    path = tmp_path / "body.csv"
    a = synthetic_kinect_body(path)
    (rec,) = read_kinect_body(path, origin="camera")
    j = {n: k for k, n in enumerate(KINECT_V2_JOINTS)}
    state = rec.meta["tracking_state"]
    assert state.dtype == np.int8
    np.testing.assert_array_equal(state, a["state"])
    v = rec.values.reshape(-1, 25, 3)
    assert np.isnan(v[6, j["HandTipLeft"]]).all() and np.isnan(v[7, j["WristLeft"]]).all()
    assert state[5, j["Head"]] == 1 and np.isfinite(v[5, j["Head"]]).all()  # inferred: kept
    ok = a["state"] > 0
    np.testing.assert_allclose(v[ok], a["positions"][ok], atol=5e-6)
    np.testing.assert_allclose(rec.time, a["time"], atol=1e-7)
    assert rec.meta["tracked_fraction"] == pytest.approx(np.mean(a["state"] == 2))
    (drop,) = read_kinect_body(path, inferred="nan")
    assert np.isnan(drop.values.reshape(-1, 25, 3)[5, j["Head"]]).all()


def test_body_positions_are_relative_to_the_spine_base_by_default(tmp_path: Path) -> None:
    """Issue 12: in the camera frame where the person stands dominates a PCA of the body."""
    path = tmp_path / "body.csv"
    a = synthetic_kinect_body(path)
    (rec,) = read_kinect_body(path)
    (cam,) = read_kinect_body(path, origin="camera")
    j = KINECT_V2_JOINTS.index("SpineBase")
    v, c = rec.values.reshape(-1, 25, 3), cam.values.reshape(-1, 25, 3)
    np.testing.assert_allclose(v, c - c[:, j:j + 1], atol=1e-12)
    assert rec.meta["origin"] == "spine_base" and np.allclose(rec.meta["spine_base_m"], c[:, j])
    assert np.all(v[:, j][a["state"][:, j] > 0] == 0.0)
    with pytest.raises(ConfigError, match="'spine_base' or 'camera' for reader option 'origin'"):
        read_kinect_body(path, origin="world")


def test_body_derive_elbow_known_answer(tmp_path: Path) -> None:
    # the synthetic right forearm is flexed by theta from a straight-down upper arm: eq. 9
    # gives theta; the left wrist is untracked in frame 7, so the left angle is NaN there
    path = tmp_path / "body.csv"
    a = synthetic_kinect_body(path)
    (rec,) = read_any(path, options={"derive_elbow": True})
    assert rec.joint_names == ("ElbowLeft.angle", "ElbowRight.angle")
    np.testing.assert_allclose(rec.values[:, 1], a["theta_right"], atol=1e-4)
    assert np.isnan(rec.values[7, 0]) and np.isfinite(np.delete(rec.values[:, 0], 7)).all()
    assert rec.values[0, 0] == pytest.approx(0.0, abs=0.05)  # left arm hangs straight


def test_body_without_trailing_comma_and_crlf(tmp_path: Path) -> None:
    path = tmp_path / "body.csv"
    synthetic_kinect_body(path)
    (ref,) = read_kinect_body(path)
    alt = tmp_path / "alt.csv"
    alt.write_bytes(b"\r\n".join(ln.rstrip(b",") for ln in path.read_bytes().splitlines())
                    + b"\r\n")
    (rec,) = read_kinect_body(alt)
    np.testing.assert_array_equal(rec.values, ref.values)


def test_body_sniff() -> None:
    line = b"89810293609," + b",".join([b"0.1,0.2,2.5,2"] * 25) + b",\n"
    assert sniff_kinect_body(line * 3, Path("x.csv"))
    assert sniff_kinect_body(b"\xef\xbb\xbf" + line, Path("x.csv"))
    assert not sniff_kinect_body(b"time_s,a,b\n0,1,2\n", Path("x.csv"))
    assert not sniff_kinect_body(b"# synpipe-glove 1\n", Path("x.csv"))
    assert not sniff_kinect_body(b"12,1,2,3\n", Path("x.csv"))
    assert SNIFF_BYTES > len(line)  # a whole first line fits the sniffed head
    assert READERS["kinect_body"].options == ("derive_elbow", "inferred", "origin")
    assert READERS["kinect_body"].description


def test_body_option_errors(tmp_path: Path) -> None:
    path = tmp_path / "body.csv"
    synthetic_kinect_body(path, n=8)
    with pytest.raises(ConfigError, match=r"expected true or false for reader option "
                                          r"'derive_elbow', got 'yes'"):
        read_any(path, options={"derive_elbow": "yes"})
    with pytest.raises(ConfigError, match=r"expected 'keep' or 'nan' for reader option "
                                          r"'inferred', got 'drop'"):
        read_any(path, options={"inferred": "drop"})
    with pytest.raises(ConfigError, match=r"takes the options derive_elbow, inferred, origin, got 'x'"):
        read_any(path, options={"x": 1})


def test_body_empty_and_unreadable(tmp_path: Path) -> None:
    empty = tmp_path / "empty.csv"
    empty.write_text("\n")
    with pytest.raises(FormatError, match=r"empty\.csv:line 1: expected a Kinect v2 body frame, "
                                          r"got an empty file"):
        read_kinect_body(empty)
    with pytest.raises(FormatError, match=r"nope\.csv: expected a readable file"):
        read_kinect_body(tmp_path / "nope.csv")


def test_body_writer_errors(tmp_path: Path) -> None:
    a = kinect_body_arrays(8)
    out = tmp_path / "w.csv"
    with pytest.raises(FormatError, match=r"expected time \(n_frames,\) and positions"):
        write_kinect_body_csv(out, a["time"], a["positions"][:, :24])
    bad = a["state"].copy()
    bad[0, 0] = 3
    with pytest.raises(FormatError, match=r"expected tracking states 0, 1 or 2"):
        write_kinect_body_csv(out, a["time"], a["positions"], bad)
    pos = a["positions"].copy()
    pos[2, 3] = np.nan
    with pytest.raises(FormatError, match=r"w\.csv:frame 2: expected a finite position for the "
                                          r"tracked joint Head"):
        write_kinect_body_csv(out, a["time"], pos, np.full((8, 25), 2))
    with pytest.raises(FormatError, match=r"frame 1: expected increasing"):
        write_kinect_body_csv(out, np.array([0, 0, 1, 2, 3, 4, 5, 6.0]) * 1e-8, a["positions"])
    assert not out.exists()


# --------------------------------------------------------------------------------------------
# Kinect hand CSV (fingertips + back-of-hand panel)


def test_hand_round_trip_recovers_palm_frame(tmp_path: Path) -> None:
    path = tmp_path / "s01_tripod.hand.csv"
    a = synthetic_kinect_hand(path)
    assert sniff_format(path) == "kinect_hand"
    (rec,) = read_any(path)
    assert rec.id == "s01_tripod" and rec.units is Units.M
    assert rec.joint_names == tuple(f"{f}.{c}" for f in FINGERTIPS for c in "xyz")
    m = rec.meta
    assert (m["subject"], m["task"], m["object"], m["hand"], m["rate_hz"]) == (
        "s01", "tripod", "ball_40mm", "right", 30.0)
    assert m["source_format"] == "kinect_hand"
    np.testing.assert_allclose(m["panel_layout_m"], PANEL_LAYOUT_M)
    # 0.5 mm marker noise: the palm pose and the fingertips in it come back to ~ 1 mm
    np.testing.assert_allclose(m["palm_origin_m"], a["p"], atol=2e-3)
    assert np.abs(m["palm_rotation"] - a["R"]).max() < 0.05
    err = np.linalg.norm(rec.values.reshape(-1, 5, 3) - a["tips_palm"], axis=2)
    assert np.median(err) < 2e-3 and err.max() < 8e-3
    assert (m["panel_rms_m"] < 2e-3).all()
    np.testing.assert_allclose(m["fingertips_camera_m"], a["tips"], atol=1e-6)
    np.testing.assert_allclose(rec.time, a["time"], atol=1e-6)


def test_hand_noise_free_is_exact_and_layout_sources(tmp_path: Path) -> None:
    a = kinect_hand_arrays(6, seed=3, noise=0.0)
    layout = np.array(PANEL_LAYOUT_M) * 1.5
    R, p = a["R"], a["p"]
    panel = points_from_frame(np.broadcast_to(layout, (6, 5, 3)), R, p)
    path = tmp_path / "big_panel.hand.csv"
    write_kinect_hand_csv(path, a["time"], a["tips"], panel, subject="s", task="t",
                          layout=layout)
    assert "# panel_layout_m: 0.045 0.03 0.03;" in path.read_text()
    (rec,) = read_kinect_hand_csv(path)
    np.testing.assert_allclose(rec.values.reshape(-1, 5, 3), a["tips_palm"], atol=2e-6)
    np.testing.assert_allclose(rec.meta["panel_layout_m"], layout)
    # the option beats the header: the default layout does not fit this panel
    with pytest.raises(FormatError, match=r"line 6: expected the 5 panel markers to fit"):
        read_kinect_hand_csv(path, layout=PANEL_LAYOUT_M)
    # unless the tolerance is opened up
    (loose,) = read_kinect_hand_csv(path, layout=PANEL_LAYOUT_M, max_residual_m=1.0)
    assert loose.n_frames == 6


def test_hand_option_errors(tmp_path: Path) -> None:
    path = tmp_path / "h.hand.csv"
    synthetic_kinect_hand(path, n=3)
    with pytest.raises(ConfigError, match=r"reader option 'layout': expected a panel layout of "
                                          r"shape \(5, 3\) in m, got \(2,\)"):
        read_any(path, options={"layout": [1, 2]})
    with pytest.raises(ConfigError, match=r"reader option 'layout': .*not all on one line"):
        read_any(path, options={"layout": [[0, 0, 0]] * 5})
    with pytest.raises(ConfigError, match=r"reader option 'layout': expected a panel layout"):
        read_any(path, options={"layout": "abc"})
    for bad in (0, -1, "x", True, math.nan):
        with pytest.raises(ConfigError, match=r"expected a positive number of metres for reader "
                                              r"option 'max_residual_m'"):
            read_any(path, options={"max_residual_m": bad})


def test_hand_header_variants(tmp_path: Path) -> None:
    path = tmp_path / "h.hand.csv"
    synthetic_kinect_hand(path, n=4)
    text = path.read_text()
    bom = tmp_path / "bom.hand.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + text.replace("\n", "\r").encode())
    assert sniff_kinect_hand(bom.read_bytes()[:SNIFF_BYTES], bom)
    (rec,) = read_kinect_hand_csv(bom)
    assert rec.n_frames == 4 and "repetition" not in rec.meta
    rep = tmp_path / "rep.hand.csv"
    rep.write_text(text.replace("# hand: right\n", "# hand: right\n# repetition: 2\n"))
    assert read_kinect_hand_csv(rep)[0].meta["repetition"] == 2
    no_rate = tmp_path / "norate.hand.csv"
    no_rate.write_text(text.replace("# rate_hz: 30\n", ""))
    assert read_kinect_hand_csv(no_rate)[0].meta["rate_hz"] == pytest.approx(30.0, rel=1e-4)
    empty = tmp_path / "empty.hand.csv"
    empty.write_text("")
    with pytest.raises(FormatError, match=r"empty\.hand\.csv:line 1: expected '# synpipe-kinect"
                                          r"-hand 1', got an empty file"):
        read_kinect_hand_csv(empty)
    other = tmp_path / "other.hand.csv"
    other.write_text("# synpipe-glove 1\n")
    with pytest.raises(FormatError, match=r"line 1: expected '# synpipe-kinect-hand 1', got "
                                          r"'# synpipe-glove 1'"):
        read_kinect_hand_csv(other)
    empty_value = tmp_path / "ev.hand.csv"
    empty_value.write_text(text.replace("# object: ball_40mm", "# object:"))
    with pytest.raises(FormatError, match=r"line 4: expected a value for object, got an empty"):
        read_kinect_hand_csv(empty_value)


def test_hand_writer_errors(tmp_path: Path) -> None:
    a = kinect_hand_arrays(4)
    out = tmp_path / "w.hand.csv"
    args = (a["time"], a["tips"], a["panel"])
    with pytest.raises(FormatError, match=r"expected time \(n_frames,\), fingertips and panel"):
        write_kinect_hand_csv(out, a["time"], a["tips"][:, :4], a["panel"], subject="s",
                              task="t")
    tips = a["tips"].copy()
    tips[1, 2, 1] = np.inf
    with pytest.raises(FormatError, match=r"frame 1: expected a finite value for middle_y"):
        write_kinect_hand_csv(out, a["time"], tips, a["panel"], subject="s", task="t")
    with pytest.raises(FormatError, match=r"frame 1: expected time stamps at least 1 us apart"):
        write_kinect_hand_csv(out, a["time"] * 1e-7, a["tips"], a["panel"], subject="s",
                              task="t")
    with pytest.raises(FormatError, match=r"expected extra header keys among object, hand, "
                                          r"rate_hz, repetition, manipulation, manipulation_start_s, "
                                          r"grasp, got 'colour'"):
        write_kinect_hand_csv(out, *args, subject="s", task="t", extra={"colour": "red"})
    with pytest.raises(FormatError, match=r"expected a one-line value for header key 'task'"):
        write_kinect_hand_csv(out, *args, subject="s", task="a\nb")
    with pytest.raises(FormatError, match=r"expected a panel layout of shape \(5, 3\)"):
        write_kinect_hand_csv(out, *args, subject="s", task="t", layout=np.zeros((4, 3)))
    assert not out.exists()


# --------------------------------------------------------------------------------------------
# every error path of the two formats (the shared mutation corpus, read through read_any)


def test_mutations_kinect(tmp_path: Path) -> None:
    cases = [c for c in mutations_kinect_mvnx(tmp_path) if c[0].suffix == ".csv"]
    assert len(cases) >= 40
    for path, regex, kind in cases:
        assert kind == "recording"
        with pytest.raises(FormatError, match=regex) as info:
            read_any(path)
        assert "\n" not in str(info.value) and str(path) in str(info.value)
