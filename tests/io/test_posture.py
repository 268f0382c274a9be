"""Static posture tables (Santello et al. 1998): one row per hand posture, no time column."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mutations_cyberglove import write_raw_table
from mutations_readers import POSTURE_GRASPS, posture_values, write_posture_table

from synpipe.errors import ConfigError, FormatError
from synpipe.io.angles import write_angles_csv
from synpipe.io.posture import read_posture_table, sniff_posture_table
from synpipe.io.registry import READERS, SNIFF_BYTES, read_any, sniff_format
from synpipe.joints import CYBERGLOVE_SENSORS
from synpipe.recording import Recording, Units


def test_each_row_is_a_single_frame_recording(tmp_path: Path) -> None:
    path = write_posture_table(tmp_path / "santello.csv")
    truth = posture_values()
    assert sniff_format(path) == "posture_table"
    recs = read_any(path)
    assert len(recs) == len(POSTURE_GRASPS)
    for k, (rec, label) in enumerate(zip(recs, POSTURE_GRASPS, strict=True)):
        assert rec.units is Units.RAD and rec.joint_names == CYBERGLOVE_SENSORS
        assert rec.n_frames == 1 and rec.time.tolist() == [0.0]
        np.testing.assert_array_equal(rec.values[0], truth[k])
        assert rec.meta["task"] == label and rec.group == label
        assert rec.id == f"santello__{k + 1:02d}_{label}"
        assert rec.meta["posture_id"] == f"{k + 1:02d}_{label}"
        assert rec.meta["row"] == k + 1 and rec.meta["line"] == k + 2
        assert rec.meta["source_file"] == str(path)
        assert rec.meta["source_format"] == "posture_table"
        assert rec.meta["units_from"] == "values" and rec.meta["rate_hz"] is None
    spec = READERS["posture_table"]
    assert spec.options == ("units",) and ".csv" in spec.suffixes and spec.description


@pytest.mark.parametrize("eol", ["\n", "\r\n", "\r"])
@pytest.mark.parametrize("bom", [False, True])
def test_any_line_ending_and_bom(tmp_path: Path, eol: str, bom: bool) -> None:
    path = write_posture_table(tmp_path / "p.csv", eol=eol, bom=bom)
    assert sniff_format(path) == "posture_table"
    recs = read_any(path)
    np.testing.assert_array_equal(np.vstack([r.values for r in recs]), posture_values())


def test_degrees_from_the_values_or_the_option(tmp_path: Path) -> None:
    deg = write_posture_table(tmp_path / "deg.csv", units="deg")
    recs = read_any(deg)
    np.testing.assert_allclose(np.vstack([r.values for r in recs]), posture_values(),
                               atol=np.deg2rad(0.0005))  # degrees written with 3 decimals
    assert recs[0].meta["units_from"] == "values" and recs[0].meta["file_units"] == "deg"
    (first, *_) = read_any(deg, options={"units": "deg"})
    assert first.meta["units_from"] == "option"
    with pytest.raises(FormatError, match=r"deg\.csv:line 2: expected joint angles in rad "
                                          r"\(\|angle\| <= 6\.78\), got .* for \w+ \(degrees\?\)"):
        read_any(deg, options={"units": "rad"})
    rad = write_posture_table(tmp_path / "rad.csv")
    small = read_any(rad, options={"units": "deg"})  # the user says so: tiny angles
    np.testing.assert_allclose(small[0].values[0], np.deg2rad(posture_values()[0]))
    with pytest.raises(ConfigError, match=r"rad\.csv: expected 'rad' or 'deg' for reader option "
                                          r"'units', got 'grad'"):
        read_any(rad, options={"units": "grad"})


def test_mixed_units_are_refused_not_guessed(tmp_path: Path) -> None:
    path = write_posture_table(tmp_path / "mixed.csv")
    lines = path.read_text().splitlines()
    f = lines[3].split(",")
    f[5] = "57.3"  # one value in degrees among radians
    lines[3] = ",".join(f)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(FormatError, match=r"mixed\.csv:line 4: expected angles all in rad or all "
                                          r"in degrees, got 57\.3 for IndexMPJ among values in rad; "
                                          r"set the reader option units"):
        read_any(path)


@pytest.mark.parametrize("spelling", [
    lambda n: n.lower(), lambda n: n.upper(), lambda n: f"G_{n}",
    lambda n: "".join("_" + c.lower() if c.isupper() else c for c in n).lstrip("_"),
    lambda n: f"{n} (rad)", lambda n: f"{n}_rad",
])
def test_header_spellings(tmp_path: Path, spelling: object) -> None:
    names = [spelling(n) for n in CYBERGLOVE_SENSORS]  # type: ignore[operator]
    path = write_posture_table(tmp_path / "s.csv", names=names, label="Grasp Type")
    assert sniff_format(path) == "posture_table", names[:2]
    recs = read_any(path)
    assert recs[0].joint_names == CYBERGLOVE_SENSORS


def test_common_clinical_spellings_and_label_last(tmp_path: Path) -> None:
    clinical = {"ThumbMPJ": "thumb_mcp", "ThumbIJ": "thumb_ip", "IndexMPJ": "index_mcp",
                "IndexPIJ": "index_pip", "IndexDIJ": "index_dip", "PinkieMPJ": "pinky_mcp",
                "PinkieRingAb": "pinky_ring_abd"}
    names = [clinical.get(n, n) for n in CYBERGLOVE_SENSORS]
    path = write_posture_table(tmp_path / "c.tsv", names=names, label="posture",
                               label_first=False, delim="\t")
    recs = read_any(path)
    assert recs[0].joint_names == CYBERGLOVE_SENSORS and recs[0].meta["task"] == POSTURE_GRASPS[0]
    ltaquet = write_posture_table(tmp_path / "l.csv", names=None, ltaquet=True)
    assert read_any(ltaquet)[0].joint_names[0] == "ThumbRotate"


def test_subject_and_object_columns(tmp_path: Path) -> None:
    path = write_posture_table(tmp_path / "so.csv", extra={"Subject": "s07", "object": "mug"})
    rec = read_any(path)[0]
    assert rec.meta["subject"] == "s07" and rec.meta["object"] == "mug"


def test_sniff_does_not_steal_and_is_not_stolen(tmp_path: Path) -> None:
    raw = write_raw_table(tmp_path / "raw.csv")  # sensor names + time, raw counts
    assert sniff_format(raw) == "raw_glove_table"
    untimed = write_raw_table(tmp_path / "untimed.csv", time=None)
    assert sniff_format(untimed) == "raw_glove_table"
    rec = Recording(id="a", joint_names=CYBERGLOVE_SENSORS, time=np.arange(3) / 10,
                    values=np.full((3, 22), 0.2), units=Units.RAD, meta={"task": "tripod"})
    write_angles_csv(tmp_path / "a.angles.csv", rec)
    assert sniff_format(tmp_path / "a.angles.csv") == "angles_csv"
    posture = write_posture_table(tmp_path / "p.csv")
    head = posture.read_bytes()[:SNIFF_BYTES]
    assert sniff_posture_table(head, posture)
    assert not READERS["raw_glove_table"].sniff(head, posture)
    with_time = write_posture_table(tmp_path / "t.csv", extra={"time_s": "0.5"})
    assert sniff_format(with_time) != "posture_table"  # a time column: not a posture table
    unknown = write_posture_table(tmp_path / "u.csv", extra={"weather": "fine"})
    assert sniff_format(unknown) == "posture_table"  # claimed, so that the reader names it
    with pytest.raises(FormatError, match=r"u\.csv:line 1: expected glove sensor names, a label, "
                                          r"subject or object in column 24, got 'weather'"):
        read_any(unknown)


def _field(j: int, value: str) -> object:
    """An edit of line 2: field ``j`` set to ``value``."""
    def edit(ls: list[str]) -> list[str]:
        f = ls[1].split(",")
        f[j] = value
        return [ls[0], ",".join(f), *ls[2:]]
    return edit


@pytest.mark.parametrize(("edit", "match"), [
    (lambda ls: ls[:1], r"p\.csv:line 2: expected at least one posture row, got end of file"),
    (lambda ls: [ls[0], *ls[1:3], "", *ls[3:]], r"p\.csv:line 4: expected a posture row, got an "
                                                r"empty line"),
    (lambda ls: [ls[0], ls[1].rsplit(",", 1)[0], *ls[2:]],
     r"p\.csv:line 2: expected 23 values separated by ',' \(label \+ 22 angles\), got 22"),
    (_field(0, ""), r"p\.csv:line 2: expected a grasp label in column 1, got an empty field"),
    (_field(1, "abc"), r"p\.csv:line 2: expected a number for ThumbRotate, got 'abc'"),
    (_field(2, "1_0"), r"p\.csv:line 2: expected a number for ThumbMPJ, got '1_0'"),
    (_field(3, "nan"), r"p\.csv:line 2: expected a finite value for ThumbIJ, got nan"),
    (_field(2, "1e308"), r"p\.csv:line 2: expected joint angles in degrees \(\|angle\| <= 389\), "
                         r"got 1e\+308 for ThumbMPJ"),
    (lambda ls: [ls[0].replace("ThumbIJ", "ThumbMPJ"), *ls[1:]],
     r"p\.csv:line 1: expected each sensor once, got 'ThumbMPJ' twice \(columns 3 and 4\)"),
    (lambda ls: [ls[0].replace("grasp", "grasp,label"), *[r.replace(",", ",x,", 1) for r in ls[1:]]],
     r"p\.csv:line 1: expected one label column, got 'grasp' and 'label'"),
    (lambda ls: [ls[0].replace("grasp", "time_s"), *ls[1:]],
     r"p\.csv:line 1: expected a label column \(.*\), got none among"),
])
def test_errors_name_file_and_line(tmp_path: Path, edit: object, match: str) -> None:
    path = write_posture_table(tmp_path / "p.csv")
    lines = path.read_text().splitlines()
    path.write_text("\n".join(edit(lines)) + "\n")  # type: ignore[operator]
    with pytest.raises(FormatError, match=match):
        read_posture_table(path)


def test_labels_become_safe_unique_ids(tmp_path: Path) -> None:
    path = write_posture_table(tmp_path / "p.csv", labels=["power grasp", "power grasp", "a/b"])
    ids = [r.id for r in read_any(path)]
    assert ids == ["p__1_power_grasp", "p__2_power_grasp", "p__3_a_b"]
    assert [r.meta["task"] for r in read_any(path)] == ["power grasp", "power grasp", "a/b"]
