"""synpipe angles CSV: round trips, sniffing among the other CSV readers, and every error."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from mutations_cyberglove import write_raw_table
from mutations_kinect_mvnx import synthetic_kinect_body, synthetic_kinect_hand
from typer.testing import CliRunner

from synpipe.errors import FormatError
from synpipe.io.angles import read_angles_csv, sniff_angles_csv, write_angles_csv
from synpipe.io.glove import write_glove_csv, write_two_point_cal
from synpipe.io.registry import READERS, read_any, sniff_format
from synpipe.joints import CYBERGLOVE_SENSORS
from synpipe.recording import Recording, Units

N = len(CYBERGLOVE_SENSORS)

META = {"task": "tripod", "subject": "s01", "object": "ball", "object_size_m": 0.04,
        "rate_hz": 100.0, "source_recording": "data/raw/demo/grasps/s01_tripod.glove.csv",
        "generated": "vmp_cli", "primitive": "tripod", "tau": 2.0, "via_progress": [0.5, 0.7],
        "clipped_frames": 3, "source_model": "demo.grasps.vmp", "sampling": True,
        "code": "007", "padded": " x ", "looks_like_a_number": "1.5", "empty": "", "nothing": None,
        "two_lines": "a\nb", "nested": {"a": [1, 2.5], "b": "c"}, "text": "NaN, not a number"}


def angles_recording(n_frames: int = 40, seed: int = 0) -> Recording:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.001, 0.02, n_frames)) - 0.003
    values = rng.uniform(-2.5, 2.5, (n_frames, N)) * rng.uniform(1e-9, 1.0, N)
    return Recording(id="tripod_primitive", joint_names=CYBERGLOVE_SENSORS, time=t, values=values,
                     units=Units.RAD, meta=dict(META))


@pytest.fixture
def written(tmp_path: Path) -> tuple[Path, Recording]:
    rec = angles_recording()
    path = tmp_path / "tripod.angles.csv"
    write_angles_csv(path, rec)
    return path, rec


def lines_of(path: Path) -> list[str]:
    return path.read_text().split("\n")[:-1]


def column_line(path: Path) -> int:
    """0-based index of the column header."""
    return next(i for i, ln in enumerate(lines_of(path)) if ln.startswith("time_s"))


def put(path: Path, lines: list[str]) -> Path:
    path.write_text("\n".join(lines) + "\n")
    return path


def set_line(path: Path, i: int, text: str) -> Path:
    lines = lines_of(path)
    lines[i] = text
    return put(path, lines)


def expect(path: Path, line: int, msg: str) -> None:
    with pytest.raises(FormatError, match=rf"^{re.escape(str(path))}:line {line}: {msg}"):
        read_any(path)


# ------------------------------------------------------------------------- round trip


def test_round_trip_exact(written: tuple[Path, Recording]) -> None:
    path, rec = written
    assert path.read_text().startswith("# synpipe-angles 1\n# units: rad\n# task: tripod\n")
    (back,) = read_any(path)
    assert back.id == "tripod" and back.units is Units.RAD
    assert back.joint_names == CYBERGLOVE_SENSORS
    np.testing.assert_array_equal(back.time, rec.time)  # bit-exact, not approximately
    np.testing.assert_array_equal(back.values, rec.values)
    meta = dict(back.meta)
    assert meta.pop("source_file") == str(path) and meta.pop("source_format") == "angles_csv"
    assert meta == META
    assert isinstance(meta["code"], str) and isinstance(meta["clipped_frames"], int)
    assert read_angles_csv(path)[0].meta == back.meta


def test_positions_in_m_and_any_joint_names(tmp_path: Path) -> None:
    rec = Recording(id="x", joint_names=("wrist x", "Wrist_y", "ü"), time=np.array([0.0, 0.5, 1.0, 2.0]),
                    values=np.array([[0.1, -40.0, 1e-300], [0.2, 50.0, 3.0], [0.3, 60.0, 7.0],
                                     [0.4, 61.0, -8.0]]),
                    units=Units.M, meta={})
    path = tmp_path / "reach.csv"  # any .csv name: the magic decides, not the suffix
    write_angles_csv(path, rec)
    (back,) = read_any(path)
    assert back.id == "reach" and back.units is Units.M and back.joint_names == rec.joint_names
    np.testing.assert_array_equal(back.values, rec.values)
    assert back.meta["rate_hz"] == pytest.approx(2.0)  # estimated from the time stamps (one gap)
    (one,) = read_any(put(tmp_path / "one.angles.csv", ["# synpipe-angles 1", "# units: rad",
                                                        "time_s,a", "0.5,1"]))
    assert one.n_frames == 1 and one.meta["rate_hz"] == 0.0


@pytest.mark.parametrize("eol", ["\r\n", "\r"])
def test_line_endings_and_bom(written: tuple[Path, Recording], eol: str) -> None:
    path, rec = written
    path.write_bytes(b"\xef\xbb\xbf" + path.read_text().replace("\n", eol).encode())
    assert sniff_format(path) == "angles_csv"
    np.testing.assert_array_equal(read_any(path)[0].values, rec.values)


def test_write_is_atomic_and_leaves_no_temp(written: tuple[Path, Recording]) -> None:
    path, rec = written
    before = path.read_bytes()
    bad = rec.replace(meta={**rec.meta, "obj": object()})
    with pytest.raises(FormatError, match="JSON-representable value for meta key 'obj'"):
        write_angles_csv(path, bad)
    assert path.read_bytes() == before
    write_angles_csv(path, rec.replace(values=rec.values * 0.5))
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]  # no temporary file left


def test_write_rejects_what_it_cannot_represent(tmp_path: Path) -> None:
    rec = angles_recording(5)
    path = tmp_path / "x.angles.csv"
    with pytest.raises(FormatError, match="expected a recording of joint angles in rad or positions "
                                          "in m, got counts"):
        write_angles_csv(path, rec.replace(units=Units.COUNTS))
    with pytest.raises(FormatError, match="expected joint names without commas"):
        write_angles_csv(path, rec.replace(joint_names=("a,b", *CYBERGLOVE_SENSORS[1:])))
    with pytest.raises(FormatError, match="expected joint names without commas"):
        write_angles_csv(path, rec.replace(joint_names=("time_s", *CYBERGLOVE_SENSORS[1:])))
    big = rec.values.copy()
    big[2, 4] = 45.0
    with pytest.raises(FormatError, match=r"frame 2: expected joint angles in rad .* IndexMPJ \(degrees"):
        write_angles_csv(path, rec.replace(values=big))
    with pytest.raises(FormatError, match="expected increasing time stamps"):
        write_angles_csv(path, rec.replace(time=rec.time[::-1].copy()))
    with pytest.raises(FormatError, match="positive number for meta key 'rate_hz'"):
        write_angles_csv(path, rec.replace(meta={"rate_hz": "fast"}))
    with pytest.raises(FormatError, match="one-line value without surrounding spaces for meta key 'task'"):
        write_angles_csv(path, rec.replace(meta={"task": "a\nb"}))
    with pytest.raises(FormatError, match="meta keys made of letters"):
        write_angles_csv(path, rec.replace(meta={"bad key": 1}))
    with pytest.raises(FormatError, match="JSON-representable value for meta key 'x'"):
        write_angles_csv(path, rec.replace(meta={"x": float("nan")}))
    with pytest.raises(FormatError, match="meta key 'units' to agree"):
        write_angles_csv(path, rec.replace(meta={"units": "m"}))
    assert not path.exists()


# ------------------------------------------------------------------------- sniffing


def test_sniff_requires_the_magic(tmp_path: Path) -> None:
    assert sniff_angles_csv(b"# synpipe-angles 1\n", Path("x"))
    assert sniff_angles_csv(b"\xef\xbb\xbf# synpipe-angles 1\n", Path("x"))
    assert not sniff_angles_csv(b"time_s,ThumbRotate\n0,1\n", Path("x.angles.csv"))
    assert not sniff_angles_csv(b"# synpipe-glove 1\n", Path("x.csv"))
    assert not sniff_angles_csv(b"# synpipe-kinect-hand 1\n", Path("x.csv"))
    assert not sniff_angles_csv(b"", Path("x.angles.csv"))
    spec = READERS["angles_csv"]
    assert spec.suffixes == (".angles.csv", ".csv") and spec.description


def test_no_other_reader_claims_an_angles_file(written: tuple[Path, Recording]) -> None:
    path, _ = written
    head = path.read_bytes()[:4096]
    assert [f for f, spec in READERS.items() if spec.sniff(head, path)] == ["angles_csv"]


def test_other_csv_formats_are_not_taken(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    pts = np.column_stack([np.zeros(N), rng.integers(100, 200, N), np.full(N, 1.0),
                           rng.integers(10, 90, N)]).astype(float)
    write_two_point_cal(tmp_path / "s01_right.cal", pts)
    counts = Recording(id="g", joint_names=CYBERGLOVE_SENSORS, time=np.arange(5) / 100.0,
                       values=rng.integers(0, 256, (5, N)).astype(float), units=Units.COUNTS,
                       meta={"subject": "s01", "task": "tripod"})
    write_glove_csv(tmp_path / "g.glove.csv", counts, "s01_right.cal")
    write_raw_table(tmp_path / "raw.csv")
    # the layout synpipe generate used to write: a header of sensor names, angles as floats
    old = ["time_s," + ",".join(CYBERGLOVE_SENSORS)] + [f"{i / 100!r}," + ",".join(["0.25"] * N)
                                                         for i in range(3)]
    put(tmp_path / "old.csv", old)
    synthetic_kinect_body(tmp_path / "body.csv")
    synthetic_kinect_hand(tmp_path / "h.hand.csv")
    expected = {"g.glove.csv": "glove_csv", "raw.csv": "raw_glove_table", "old.csv": "raw_glove_table",
                "body.csv": "kinect_body", "h.hand.csv": "kinect_hand"}
    for name, fmt in expected.items():
        head = (tmp_path / name).read_bytes()[:4096]
        assert not sniff_angles_csv(head, tmp_path / name), name
        assert sniff_format(tmp_path / name) == fmt, name


# ------------------------------------------------------------------------- inspect


def test_inspect_prints_joints_and_units(written: tuple[Path, Recording]) -> None:
    from synpipe.cli import app

    path, rec = written
    r = CliRunner().invoke(app, ["inspect", str(path)])
    assert r.exit_code == 0, r.output
    out = " ".join(r.output.split())  # rich may wrap long lines
    assert "angles_csv" in out and "synpipe angles CSV" in out
    assert f"{N} channels (ThumbRotate, ThumbMPJ" in out and f"{rec.n_frames} frames" in out
    assert "values in rad" in out and "subject: s01" in out and "task: tripod" in out


# ------------------------------------------------------------------------- header errors


def test_empty_file(tmp_path: Path) -> None:
    path = tmp_path / "e.angles.csv"
    path.write_text("")
    with pytest.raises(FormatError, match=r"e\.angles\.csv:line 1: expected '# synpipe-angles 1', "
                                          "got an empty file"):
        read_angles_csv(path)


def test_missing_magic(written: tuple[Path, Recording]) -> None:
    path, _ = written
    set_line(path, 0, "# synpipe-glove 1")
    with pytest.raises(FormatError, match=r"line 1: expected '# synpipe-angles 1', got "
                                          r"'# synpipe-glove 1'"):
        read_angles_csv(path)  # read_any would not even pick this reader
    set_line(path, 0, "# synpipe-angles 2")
    expect(path, 1, "expected format version 1, got '2'")


def test_missing_units(written: tuple[Path, Recording]) -> None:
    path, _ = written
    lines = [ln for ln in lines_of(path) if not ln.startswith("# units")]
    put(path, lines)
    expect(path, column_line(path) + 1, r"expected a header line '# units: rad' \(or m\), got none")


@pytest.mark.parametrize("units", ["counts", "deg", "RAD", ""])
def test_bad_units(written: tuple[Path, Recording], units: str) -> None:
    path, _ = written
    set_line(path, 1, f"# units: {units}")
    expect(path, 2, f"expected units rad or m, got '{units}'")


@pytest.mark.parametrize(("line", "msg"), [
    ("# no colon here", r"expected a header line '# key: value', got '# no colon here'"),
    ("# 1st: x", r"expected a header line '# key: value', got '# 1st: x'"),
    ("# rate_hz: -3", "expected a positive number for rate_hz, got '-3'"),
    ("# object_size_m: nan", "expected a positive number for object_size_m, got 'nan'"),
    ("# task:", "expected a value for task, got an empty one"),
    ("# units: m", r"expected header key 'units' once, got it again \(first on line 2\)"),
])
def test_bad_header_line(written: tuple[Path, Recording], line: str, msg: str) -> None:
    path, _ = written
    lines = lines_of(path)
    lines.insert(2, line)
    put(path, lines)
    expect(path, 3, msg)


def test_unknown_keys_are_kept(written: tuple[Path, Recording]) -> None:
    path, _ = written
    lines = lines_of(path)
    lines[2:2] = ["# operator: Ada Lovelace", "# trial: 12", "# gain: 1e-3", "# ids: [1, 2]",
                  "# quoted: \"12\""]
    (rec,) = read_any(put(path, lines))
    assert rec.meta["operator"] == "Ada Lovelace" and rec.meta["trial"] == 12
    assert rec.meta["gain"] == 1e-3 and rec.meta["ids"] == [1, 2] and rec.meta["quoted"] == "12"


# ------------------------------------------------------------------------- columns


def test_no_column_header(tmp_path: Path) -> None:
    path = put(tmp_path / "h.angles.csv", ["# synpipe-angles 1", "# units: rad"])
    expect(path, 3, r"expected the column header 'time_s,<joint names>', got end of file")


@pytest.mark.parametrize(("header", "msg"), [
    ("t,a,b", "expected column 1 to be 'time_s', got 't'"),
    ("time_s", "expected at least one joint column after 'time_s', got none"),
    ("time_s,a,,b", "expected a joint name in column 3, got an empty one"),
    ("time_s,a,b,a", "expected unique column names, got 'a' in columns 2 and 4"),
    ("time_s,a,time_s", "expected unique column names, got 'time_s' in columns 1 and 3"),
])
def test_bad_columns(tmp_path: Path, header: str, msg: str) -> None:
    path = put(tmp_path / "c.angles.csv", ["# synpipe-angles 1", "# units: rad", header, "0,1,2"])
    expect(path, 3, msg)


# ------------------------------------------------------------------------- rows


def test_no_rows(written: tuple[Path, Recording]) -> None:
    path, _ = written
    k = column_line(path)
    put(path, lines_of(path)[: k + 1])
    expect(path, k + 2, "expected at least one data row, got end of file")


def test_empty_line_in_body(written: tuple[Path, Recording]) -> None:
    path, _ = written
    k = column_line(path)
    set_line(path, k + 4, "")
    expect(path, k + 5, "expected a data row, got an empty line")


@pytest.mark.parametrize("delta", [-1, 1])
def test_wrong_field_count(written: tuple[Path, Recording], delta: int) -> None:
    path, _ = written
    k = column_line(path)
    fields = lines_of(path)[k + 3].split(",")
    fields = fields[:-1] if delta < 0 else [*fields, "0.5"]
    set_line(path, k + 3, ",".join(fields))
    expect(path, k + 4, rf"expected {N + 1} comma-separated values \(time_s \+ {N} joints\), "
                        f"got {N + 1 + delta}")


@pytest.mark.parametrize(("token", "msg"), [
    ("abc", "expected a finite number for ThumbMPJ, got 'abc'"),
    ("nan", "expected a finite number for ThumbMPJ, got 'nan'"),
    ("-inf", "expected a finite number for ThumbMPJ, got '-inf'"),
    ("1_0", "expected a finite number for ThumbMPJ, got '1_0'"),
    ("", "expected a finite number for ThumbMPJ, got ''"),
    ("57.3", r"expected joint angles in rad \(\|angle\| <= 6.78\), got 57.3 for ThumbMPJ \(degrees\?\)"),
])
def test_bad_value(written: tuple[Path, Recording], token: str, msg: str) -> None:
    path, _ = written
    k = column_line(path)
    fields = lines_of(path)[k + 6].split(",")
    fields[2] = token
    set_line(path, k + 6, ",".join(fields))
    expect(path, k + 7, msg)


def test_large_values_are_fine_in_m(tmp_path: Path) -> None:
    path = put(tmp_path / "m.angles.csv", ["# synpipe-angles 1", "# units: m", "time_s,x", "0,57.3"])
    assert read_any(path)[0].values[0, 0] == 57.3


@pytest.mark.parametrize("token", ["x", "inf", "nan"])
def test_bad_time(written: tuple[Path, Recording], token: str) -> None:
    path, _ = written
    k = column_line(path)
    fields = lines_of(path)[k + 2].split(",")
    fields[0] = token
    set_line(path, k + 2, ",".join(fields))
    expect(path, k + 3, f"expected a finite time in s, got '{token}'")


@pytest.mark.parametrize("same", [True, False])
def test_non_increasing_time(written: tuple[Path, Recording], same: bool) -> None:
    path, rec = written
    k = column_line(path)
    fields = lines_of(path)[k + 5].split(",")
    fields[0] = repr(float(rec.time[3] if same else rec.time[2]))
    set_line(path, k + 5, ",".join(fields))
    expect(path, k + 5 + 1, r"expected increasing time stamps, got \S+ s after \S+ s")


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "u.angles.csv"
    path.write_bytes(b"# synpipe-angles 1\n# task: \xff\n")
    expect(path, 2, "expected UTF-8 text, got byte 0xff")
