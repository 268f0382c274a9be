"""synpipe glove CSV and asr two-point calibration files: round trips and every error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from synpipe.errors import FormatError
from synpipe.io.glove import (
    read_glove_csv,
    read_two_point_cal,
    sniff_glove_csv,
    write_glove_csv,
    write_two_point_cal,
)
from synpipe.io.registry import READERS, read_any, sniff_format
from synpipe.joints import CYBERGLOVE_LIMITS, CYBERGLOVE_SENSORS
from synpipe.recording import Recording, Units

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
ASR = REAL / "cyberglove" / "asr_cyberglove_lib"

N = len(CYBERGLOVE_SENSORS)


def random_points(rng: np.random.Generator) -> np.ndarray:
    r1 = rng.integers(100, 200, N).astype(float)
    r2 = r1 - rng.integers(40, 90, N)
    a2 = np.round(rng.uniform(0.5, 1.5, N), 2)
    return np.column_stack([np.zeros(N), r1, a2, r2])


def random_counts_recording(rng: np.random.Generator, n_frames: int = 50) -> Recording:
    t = np.arange(n_frames) / 100.0
    t = np.delete(t, [7, 20])
    values = rng.integers(0, 256, (t.size, N)).astype(np.float64)
    meta = {"subject": "s01", "task": "tripod", "object": "ball", "hand": "right",
            "rate_hz": 100.0, "object_size_m": 0.04, "repetition": 3}
    return Recording(id="s01_tripod_ball_03", joint_names=CYBERGLOVE_SENSORS, time=t,
                     values=values, units=Units.COUNTS, meta=meta)


@pytest.fixture
def pair(tmp_path: Path) -> tuple[Path, Recording, np.ndarray]:
    rng = np.random.default_rng(0)
    points = random_points(rng)
    write_two_point_cal(tmp_path / "s01_right.cal", points)
    rec = random_counts_recording(rng)
    path = tmp_path / "s01_tripod_ball_03.glove.csv"
    write_glove_csv(path, rec, "s01_right.cal")
    return path, rec, points


def edit(path: Path, old: str, new: str, count: int = 1) -> Path:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, count))
    return path


def data_line(path: Path, k: int) -> tuple[int, str]:
    """(1-based line number, text) of the k-th data row."""
    lines = path.read_text().split("\n")
    first = next(i for i, line in enumerate(lines) if line.startswith("time_s,"))
    return first + 2 + k, lines[first + 1 + k]


# ------------------------------------------------------------------------- constants


def test_sensor_names_and_limits() -> None:
    assert N == 22
    assert CYBERGLOVE_SENSORS[0] == "ThumbRotate" and CYBERGLOVE_SENSORS[-1] == "WristYaw"
    assert set(CYBERGLOVE_LIMITS) == set(CYBERGLOVE_SENSORS)
    for name, (lo, hi) in CYBERGLOVE_LIMITS.items():
        assert -np.pi / 2 <= lo < hi <= np.deg2rad(100.0), name
    # flexion positive: every finger joint flexes by far more than it hyperextends
    for name in CYBERGLOVE_SENSORS:
        if name.endswith(("MPJ", "PIJ", "DIJ")):
            lo, hi = CYBERGLOVE_LIMITS[name]
            assert hi > 2 * abs(lo), name


# ------------------------------------------------------------------------ round trips


def test_round_trip(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, rec, points = pair
    (back,) = read_glove_csv(path)
    assert back.id == "s01_tripod_ball_03"
    assert back.units is Units.COUNTS
    assert back.joint_names == CYBERGLOVE_SENSORS
    assert back.values.dtype == np.float64
    np.testing.assert_array_equal(back.values, rec.values)
    np.testing.assert_allclose(back.time, rec.time, atol=5e-4)
    m = back.meta
    assert m["subject"] == "s01" and m["task"] == "tripod" and m["object"] == "ball"
    assert m["hand"] == "right" and m["rate_hz"] == 100.0 and m["repetition"] == 3
    assert m["object_size_m"] == 0.04
    assert m["source_format"] == "glove_csv" and m["source_file"] == str(path)
    assert m["calibration"]["file"] == "s01_right.cal"
    np.testing.assert_allclose(np.array(m["calibration"]["points"]), points, atol=1e-6)


def test_read_any_sniffs(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, rec, _ = pair
    assert "glove_csv" in READERS
    assert sniff_format(path) == "glove_csv"
    (back,) = read_any(path)
    np.testing.assert_array_equal(back.values, rec.values)


def test_sniff() -> None:
    assert sniff_glove_csv(b"# synpipe-glove 1\n# subject: a", Path("x.csv"))
    assert sniff_glove_csv(b"\xef\xbb\xbf# synpipe-glove 1\n", Path("x.csv"))
    assert not sniff_glove_csv(b"time_s,ThumbRotate\n", Path("x.glove.csv"))
    assert not sniff_glove_csv(b"", Path("x.csv"))
    assert not sniff_glove_csv(b"<?xml", Path("x.csv"))


@pytest.mark.parametrize("eol", ["\r\n", "\r"])
def test_line_endings_and_bom(pair: tuple[Path, Recording, np.ndarray], eol: str) -> None:
    path, rec, _ = pair
    text = path.read_text()
    path.write_bytes(b"\xef\xbb\xbf" + text.replace("\n", eol).encode())
    (back,) = read_glove_csv(path)
    np.testing.assert_array_equal(back.values, rec.values)
    assert back.meta["subject"] == "s01"


def test_optional_keys_and_rate_from_time(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, _, _ = pair
    for line in ("# object: ball\n", "# hand: right\n", "# rate_hz: 100.0\n",
                 "# object_size_m: 0.04\n", "# repetition: 3\n"):
        edit(path, line, "")
    (back,) = read_glove_csv(path)
    assert back.meta["rate_hz"] == pytest.approx(100.0)
    assert "object" not in back.meta


def test_write_is_atomic_and_leaves_no_temp(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, rec, _ = pair
    bad = rec.replace(values=rec.values + 0.5)
    before = path.read_bytes()
    with pytest.raises(FormatError):
        write_glove_csv(path, bad, "s01_right.cal")
    assert path.read_bytes() == before
    assert sorted(p.name for p in path.parent.iterdir()) == sorted(
        ["s01_right.cal", path.name])


# ----------------------------------------------------------------------- read errors


def test_empty_file(tmp_path: Path) -> None:
    path = tmp_path / "e.glove.csv"
    path.write_text("")
    with pytest.raises(FormatError, match=r"e\.glove\.csv:line 1: expected '# synpipe-glove "
                                          r"1', got an empty file"):
        read_glove_csv(path)


def test_wrong_magic(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, _, _ = pair
    edit(path, "# synpipe-glove 1", "# other 1")
    with pytest.raises(FormatError, match=r":line 1: expected '# synpipe-glove 1', got"):
        read_glove_csv(path)


def test_wrong_version(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, _, _ = pair
    edit(path, "# synpipe-glove 1", "# synpipe-glove 2")
    with pytest.raises(FormatError, match=r":line 1: expected format version 1, got '2'"):
        read_glove_csv(path)


@pytest.mark.parametrize("key", ["subject", "task", "calibration"])
def test_missing_required_key(pair: tuple[Path, Recording, np.ndarray], key: str) -> None:
    path, _, _ = pair
    lines = [ln for ln in path.read_text().split("\n") if not ln.startswith(f"# {key}:")]
    path.write_text("\n".join(lines))
    with pytest.raises(FormatError, match=rf":line \d+: expected a header line '# {key}: \.\.\.'"
                                          r", got none"):
        read_glove_csv(path)


def test_unknown_key(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, _, _ = pair
    edit(path, "# hand: right\n", "# hand: right\n# colour: blue\n")
    with pytest.raises(FormatError, match=r":line 6: expected a header key among .*, "
                                          r"got 'colour'"):
        read_glove_csv(path)


def test_duplicate_key(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, _, _ = pair
    edit(path, "# hand: right\n", "# hand: right\n# subject: s02\n")
    with pytest.raises(FormatError, match=r":line 6: expected header key 'subject' once, got it "
                                          r"again \(first on line 2\)"):
        read_glove_csv(path)


def test_malformed_header_line(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, _, _ = pair
    edit(path, "# hand: right\n", "# just a comment\n")
    with pytest.raises(FormatError, match=r":line 5: expected a header line '# key: value', got"):
        read_glove_csv(path)


@pytest.mark.parametrize(("line", "msg"), [
    ("# rate_hz: fast", r"expected a positive number for rate_hz, got 'fast'"),
    ("# rate_hz: -100", r"expected a positive number for rate_hz, got '-100'"),
    ("# object_size_m: nan", r"expected a positive number for object_size_m, got 'nan'"),
    ("# repetition: first", r"expected an integer for repetition, got 'first'"),
    ("# subject:", r"expected a value for subject, got an empty one"),
])
def test_bad_header_value(pair: tuple[Path, Recording, np.ndarray], line: str, msg: str) -> None:
    path, _, _ = pair
    key = line.split(":")[0]
    lines = [line if ln.startswith(key + ":") else ln for ln in path.read_text().split("\n")]
    path.write_text("\n".join(lines))
    with pytest.raises(FormatError, match=r":line \d+: " + msg):
        read_glove_csv(path)


def test_sensor_names_wrong(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, _, _ = pair
    edit(path, ",IndexPIJ,", ",IndexPIP,")
    with pytest.raises(FormatError, match=r":line 10: expected column 7 to be 'IndexPIJ', "
                                          r"got 'IndexPIP'"):
        read_glove_csv(path)


def test_sensor_count_wrong(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, _, _ = pair
    edit(path, ",WristYaw\n", "\n")
    with pytest.raises(FormatError, match=r":line 10: expected 23 columns time_s \+ 22 "
                                          r"CyberGlove sensors, got 22"):
        read_glove_csv(path)


def test_no_column_header(tmp_path: Path) -> None:
    path = tmp_path / "h.glove.csv"
    path.write_text("# synpipe-glove 1\n# subject: a\n# task: b\n# calibration: c.cal\n")
    with pytest.raises(FormatError, match=r":line 5: expected the column header .*, got end "
                                          r"of file"):
        read_glove_csv(path)


def test_no_rows(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, _, _ = pair
    lines = path.read_text().split("\n")
    path.write_text("\n".join(lines[:10]) + "\n")
    with pytest.raises(FormatError, match=r":line 11: expected at least one data row, got end"):
        read_glove_csv(path)


def test_empty_line_in_body(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, _, _ = pair
    n, line = data_line(path, 4)
    edit(path, line + "\n", line + "\n\n")
    with pytest.raises(FormatError, match=rf":line {n + 1}: expected a data row, got an empty"):
        read_glove_csv(path)


def test_wrong_number_of_columns(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, _, _ = pair
    n, line = data_line(path, 12)
    edit(path, line + "\n", line.rsplit(",", 1)[0] + "\n")
    with pytest.raises(FormatError, match=rf":line {n}: expected 23 comma-separated values "
                                          r"\(time_s \+ 22 sensors\), got 22"):
        read_glove_csv(path)


@pytest.mark.parametrize(("token", "msg"), [
    ("12.5", r"expected an integer count for WristYaw, got '12.5'"),
    ("12.0", r"expected an integer count for WristYaw, got '12.0'"),
    ("x", r"expected an integer count for WristYaw, got 'x'"),
    ("", r"expected an integer count for WristYaw, got ''"),
    ("256", r"expected a count in 0\.\.255 for WristYaw, got 256"),
    ("-1", r"expected a count in 0\.\.255 for WristYaw, got -1"),
    ("99999999999999999999999", r"expected a count in 0\.\.255 for WristYaw, got 9999"),
])
def test_bad_count(pair: tuple[Path, Recording, np.ndarray], token: str, msg: str) -> None:
    path, _, _ = pair
    n, line = data_line(path, 30)
    edit(path, line + "\n", line.rsplit(",", 1)[0] + "," + token + "\n")
    with pytest.raises(FormatError, match=rf":line {n}: " + msg):
        read_glove_csv(path)


def test_bad_time(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, _, _ = pair
    n, line = data_line(path, 3)
    edit(path, line + "\n", "soon," + line.split(",", 1)[1] + "\n")
    with pytest.raises(FormatError, match=rf":line {n}: expected a time in s, got 'soon'"):
        read_glove_csv(path)


@pytest.mark.parametrize("new_time", ["0.040", "0.010"])
def test_non_increasing_time(pair: tuple[Path, Recording, np.ndarray], new_time: str) -> None:
    path, _, _ = pair
    n, line = data_line(path, 5)
    _, prev = data_line(path, 4)
    assert prev.startswith("0.040,") and line.startswith("0.050,")
    edit(path, line + "\n", new_time + "," + line.split(",", 1)[1] + "\n")
    with pytest.raises(FormatError, match=rf":line {n}: expected increasing time stamps, got "
                                          rf"{float(new_time):g} s after 0\.04 s"):
        read_glove_csv(path)


def test_missing_calibration_file(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, _, _ = pair
    (path.parent / "s01_right.cal").unlink()
    with pytest.raises(FormatError, match=r":line 7: expected the calibration file "
                                          r"'s01_right\.cal' in .*, got no such file"):
        read_glove_csv(path)


def test_calibration_wrong_sensor_count(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, _, points = pair
    write_two_point_cal(path.parent / "s01_right.cal", points[:21])
    with pytest.raises(FormatError, match=r":line 7: expected 22 sensor lines in calibration "
                                          r"'s01_right\.cal', got 21"):
        read_glove_csv(path)


def test_calibration_file_malformed(pair: tuple[Path, Recording, np.ndarray]) -> None:
    path, _, _ = pair
    cal = path.parent / "s01_right.cal"
    lines = cal.read_text().split("\n")
    lines[4] = "0.0:12"
    cal.write_text("\n".join(lines))
    with pytest.raises(FormatError, match=r"s01_right\.cal:line 5: expected two calibration "
                                          r"points 'angle:raw angle:raw', got '0\.0:12'"):
        read_glove_csv(path)


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "b.glove.csv"
    path.write_bytes(b"# synpipe-glove 1\n# subject: \xff\n")
    with pytest.raises(FormatError, match=r":line 2: expected UTF-8 text, got byte 0xff"):
        read_glove_csv(path)


# ---------------------------------------------------------------------- write errors


def test_write_rejects_bad_recordings(tmp_path: Path) -> None:
    rec = random_counts_recording(np.random.default_rng(1))
    path = tmp_path / "w.glove.csv"
    with pytest.raises(FormatError, match=r"expected a recording of raw counts, got rad"):
        write_glove_csv(path, rec.replace(units=Units.RAD), "c.cal")
    with pytest.raises(FormatError, match=r"expected the 22 CyberGlove sensors in order"):
        write_glove_csv(path, rec.replace(joint_names=CYBERGLOVE_SENSORS[::-1]), "c.cal")
    big = rec.values.copy()
    big[3, 2] = 256
    with pytest.raises(FormatError, match=r"frame 3: expected an integer count in 0\.\.255 for "
                                          r"ThumbIJ, got 256"):
        write_glove_csv(path, rec.replace(values=big), "c.cal")
    close = rec.time.copy()
    close[1] = close[0] + 1e-4
    with pytest.raises(FormatError, match=r"frame 1: expected time stamps at least 1 ms apart"):
        write_glove_csv(path, rec.replace(time=close), "c.cal")
    with pytest.raises(FormatError, match=r"expected meta key 'task' to write the header"):
        write_glove_csv(path, rec.replace(meta={"subject": "s"}), "c.cal")
    with pytest.raises(FormatError, match=r"expected a calibration file name, got ''"):
        write_glove_csv(path, rec, "")
    with pytest.raises(FormatError, match=r"expected a one-line value for header key 'object'"):
        write_glove_csv(path, rec.replace(meta={**rec.meta, "object": "a\nb"}), "c.cal")
    assert not path.exists()


# ---------------------------------------------------------------- calibration files


def test_cal_round_trip_exact_text(tmp_path: Path) -> None:
    points = np.array([[0.3, 46, -0.5, 164], [0.0, 60, 0.0, 144]], dtype=float)
    path = tmp_path / "x.cal"
    write_two_point_cal(path, points)
    assert path.read_text() == ("0.300000:46.000000 -0.500000:164.000000\n"
                                "0.000000:60.000000 0.000000:144.000000\n")
    np.testing.assert_array_equal(read_two_point_cal(path), points)


def test_cal_tolerates_crlf_and_trailing_blank(tmp_path: Path) -> None:
    path = tmp_path / "x.cal"
    path.write_bytes(b"0.1:10 0.2:20\r\n-0.5:5 1:30\r\n\r\n")
    np.testing.assert_array_equal(read_two_point_cal(path),
                                  [[0.1, 10, 0.2, 20], [-0.5, 5, 1, 30]])


@pytest.mark.parametrize(("text", "msg"), [
    ("", r"x\.cal:line 1: expected a calibration line 'angle:raw angle:raw', got an empty file"),
    ("\n\n", r"x\.cal:line 1: expected a calibration line .*, got an empty file"),
    ("0.1:10 0.2:20\n0.1:10\n", r"x\.cal:line 2: expected two calibration points .*, "
                                r"got '0\.1:10'"),
    ("0.1:10 0.2:20\n\n0.1:10 0.2:20\n", r"x\.cal:line 2: expected two calibration points"),
    ("0.1:10 0.2:20 0.3:30\n", r"x\.cal:line 1: expected two calibration points"),
    ("0.1:ten 0.2:20\n", r"x\.cal:line 1: expected a finite number as raw count, got 'ten'"),
    ("a:10 0.2:20\n", r"x\.cal:line 1: expected a finite number as angle, got 'a'"),
    ("0.1:10 nan:20\n", r"x\.cal:line 1: expected a finite number as angle, got 'nan'"),
])
def test_cal_errors(tmp_path: Path, text: str, msg: str) -> None:
    path = tmp_path / "x.cal"
    path.write_text(text)
    with pytest.raises(FormatError, match=msg):
        read_two_point_cal(path)


def test_cal_missing_file(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match=r"nope\.cal: expected a readable file"):
        read_two_point_cal(tmp_path / "nope.cal")


def test_cal_write_errors(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match=r"expected calibration points of shape"):
        write_two_point_cal(tmp_path / "x.cal", np.zeros((3, 3)))
    with pytest.raises(FormatError, match=r"expected finite calibration values"):
        write_two_point_cal(tmp_path / "x.cal", np.full((2, 4), np.inf))
    assert not (tmp_path / "x.cal").exists()


@pytest.mark.skipif(not ASR.is_dir(), reason=f"real glove calibrations not found at {ASR}")
@pytest.mark.parametrize("name", ["GloveCalibrationRight.cal", "GloveCalibrationLeft.cal"])
def test_real_asr_files(tmp_path: Path, name: str) -> None:
    p = read_two_point_cal(ASR / name)
    assert p.shape == (22, 4)
    if name.endswith("Right.cal"):
        np.testing.assert_array_equal(p[0], [0.3, 46.0, -0.5, 164.0])
        np.testing.assert_array_equal(p[11], [0.0, 60.0, 0.0, 144.0])
    assert ((p[:, [1, 3]] >= 0) & (p[:, [1, 3]] <= 255)).all()
    # writing reproduces the asr file byte for byte
    write_two_point_cal(tmp_path / name, p)
    assert (tmp_path / name).read_bytes() == (ASR / name).read_bytes()
