"""CyberGlove logs: ltaquet angle logs + annotations, Ninapro and ltaquet .mat, raw CSV/TSV."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from mutations_cyberglove import (
    ltaquet_lines,
    ninapro_fields,
    raw_mat_fields,
    shadow_xml,
    write_cal_mat,
    write_ltaquet,
    write_ninapro,
    write_raw_table,
)

from synpipe.core.derive import nominal_rate
from synpipe.errors import CalibrationError, ConfigError, FormatError
from synpipe.io.calibration_files import CYBERGLOVE_SLOTS
from synpipe.io.cyberglove import (
    INDEX_ABDUCTION,
    LTAQUET_JOINTS,
    LTAQUET_NAMES,
    LTAQUET_TO_SYNPIPE,
    read_ltaquet_annotation,
    read_ltaquet_txt,
    read_ninapro_mat,
    read_raw_glove_table,
    sensor_name,
    sniff_ltaquet_txt,
    sniff_raw_glove_table,
)
from synpipe.io.glove import sniff_glove_csv
from synpipe.io.registry import READERS, read_any, sniff_aux, sniff_format
from synpipe.joints import CYBERGLOVE_SENSORS
from synpipe.recording import Units

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
CG = REAL / "cyberglove"
LT = CG / "ltaquet"
needs_real = pytest.mark.skipif(
    not CG.is_dir(), reason=f"real CyberGlove files not present at {CG} (../shared is only "
                            "beside CI and developer checkouts)")

# PROVENANCE section 2a: rows, median rate, duration
REAL_LOGS = {
    "00_calib-rad-su01.txt": (6674, 62.5, 111.2),
    "01_ex01-rad-002-grasp-su01.txt": (231, 62.5, 3.8),
    "02_i_r_ex02-rad-021-grasp-su01.txt": (2131, 62.5, 35.5),
    "10_ex01-rad-003-grasp-su04.txt": (1145, 62.5, 19.1),
    "r_01_11_ex03-rad-004-grasp-su04.txt": (282, 62.5, 4.7),
    "01_11_ex03-rad-004-grasp-su04.txt": (1485, 60.0, 24.7),
}
# what every file under cyberglove/ is: a recording format, or an auxiliary file
EXPECTED = {
    **{f"ltaquet/{n}": "ltaquet_txt" for n in REAL_LOGS},
    "ltaquet/Brian_indiv.mat": "ltaquet_raw_mat",
    "ltaquet/01_11_ex03-rad-004-grasp-su04_annot-.txt": "aux:ltaquet_annotation",
    "ltaquet/Brian_C_right_cal.mat": "aux:ltaquet_cal_mat",
    "ltaquet/Brian_C_right_auto_cal.mat": "aux:ltaquet_cal_mat",
    "ltaquet/Leon_T_right_cal.mat": "aux:ltaquet_cal_mat",
    "ltaquet/Leon_T_right_auto_cal.mat": "aux:ltaquet_cal_mat",
    "ltaquet/default.xmlskel": "aux:xmlskel",
    "asr_cyberglove_lib/GloveCalibrationRight.cal": "aux:two_point_cal",
    "asr_cyberglove_lib/GloveCalibrationLeft.cal": "aux:two_point_cal",
    "shadow_sr_cyberglove_config/cyberglove.cal": "aux:shadow_cal_xml",
    "shadow_sr_cyberglove_config/right_cyberglove.yaml": "aux:shadow_cal_yaml",
    "shadow_sr_cyberglove_config/GloveToHandMappings": "aux:shadow_glove_mapping",
    "shadow_sr_cyberglove_config/GloveToHandMappings_generic": "aux:shadow_glove_mapping",
    "shadow_sr_cyberglove_config/shadowhandtocybergrasp.cal": "aux:shadow_cybergrasp_mapping",
}
# documentation beside the data: an auxiliary kind of its own (not data), no recording
DOCUMENTATION = {"asr_cyberglove_lib/License.txt", "asr_cyberglove_lib/README.md",
                 "shadow_sr_cyberglove_config/README.md", "shadow_sr_cyberglove_config/package.xml"}


# ------------------------------------------------------------------- real files


@needs_real
def test_every_real_cyberglove_file_is_claimed() -> None:
    files = {p.relative_to(CG).as_posix() for p in CG.rglob("*") if p.is_file()}
    assert files == set(EXPECTED) | DOCUMENTATION, "a new file needs a reader or a description"
    for rel, want in sorted(EXPECTED.items()):
        path = CG / rel
        aux = sniff_aux(path)
        if want.startswith("aux:"):
            assert aux is not None and aux.format == want[4:], rel
            line = aux.describe(path)
            assert line and "\n" not in line, rel
        else:
            assert aux is None, rel
            assert sniff_format(path) == want, rel
            recs = read_any(path)
            assert len(recs) == 1 and recs[0].meta["source_format"] == want
    for rel in DOCUMENTATION:  # documentation: listed as not data, never read as a recording
        aux = sniff_aux(CG / rel)
        assert aux is not None and aux.kind == "documentation", rel
        assert sniff_format(CG / rel) is None, rel


@needs_real
@pytest.mark.parametrize("name", sorted(REAL_LOGS))
def test_real_ltaquet_logs(name: str) -> None:
    rows, rate, duration = REAL_LOGS[name]
    (rec,) = read_any(LT / name)
    assert rec.units is Units.RAD and rec.joint_names == LTAQUET_JOINTS
    assert rec.n_frames == rows
    # PROVENANCE's rate is 1 / the median of ms-rounded steps (62.5 Hz); the reader reports
    # the nominal rate of synpipe.core.derive (which knows the 1/64 s clock under these
    # stamps: about 60 Hz, issue 12), whatever that estimate is
    dt = np.diff(rec.time)
    assert rec.meta["rate_hz"] == pytest.approx(nominal_rate(rec.time), rel=1e-6)
    assert 55.0 < rec.meta["rate_hz"] < 66.0
    assert 1 / np.median(dt) == pytest.approx(rate, rel=1e-3)
    assert rec.time[0] == 0.0 and rec.time[-1] == pytest.approx(duration, abs=0.06)
    assert np.all(np.diff(rec.time) > 0)
    assert rec.meta["source_columns"][:22] == [
        next(k for k, v in LTAQUET_TO_SYNPIPE.items() if v == s) for s in CYBERGLOVE_SENSORS]
    assert rec.meta["source_columns"][22] == "I-AA"
    assert set(np.unique(rec.meta["switch"])) <= {0, 1}


@needs_real
def test_real_ltaquet_values_time_and_names() -> None:
    (rec,) = read_any(LT / "00_calib-rad-su01.txt")
    first = (LT / "00_calib-rad-su01.txt").read_text().splitlines()[0].split()
    file_order = [float(v) for v in first[7:]]
    for j in range(rec.n_joints):
        assert rec.values[0, j] == file_order[LTAQUET_NAMES.index(rec.meta["source_columns"][j])]
    assert rec.meta["start_time"] == "2014-11-28T08:33:09.901000"
    assert rec.meta["subject"] == "su01" and rec.meta["task"] == "calib"
    assert rec.time[1] == pytest.approx(0.015, abs=1e-12)
    (grasp,) = read_any(LT / "02_i_r_ex02-rad-021-grasp-su01.txt")
    assert (grasp.meta["task"], grasp.meta["object"], grasp.meta["subject"]) == (
        "ex02", "021", "su01")


@needs_real
def test_real_23rd_column_and_index_abduction() -> None:
    """In the 2021 log (computed with the ltaquet .mat calibration from a 22-slot raw
    record) the last column W-AA is 0 throughout and I-AA equals MI-AA; in the 2014
    logs W-AA varies like a sensor (8-bit steps of 0.00392 rad)."""
    (rec,) = read_any(LT / "01_11_ex03-rad-004-grasp-su04.txt")
    j = rec.joint_names.index
    assert np.all(rec.values[:, j("WristYaw")] == 0.0)
    np.testing.assert_array_equal(rec.values[:, j(INDEX_ABDUCTION)],
                                  rec.values[:, j("MiddleIndexAb")])
    (old,) = read_any(LT / "00_calib-rad-su01.txt")
    yaw = np.unique(np.round(old.values[:, j("WristYaw")], 5))
    assert len(yaw) > 20 and np.diff(yaw).min() == pytest.approx(0.00392, abs=1e-5)


@needs_real
def test_real_annotation_attached_by_stem() -> None:
    (rec,) = read_any(LT / "01_11_ex03-rad-004-grasp-su04.txt")
    assert rec.meta["annotation_file"] == "01_11_ex03-rad-004-grasp-su04_annot-.txt"
    assert rec.meta["segments"] == [
        {"start": 0, "end": 24, "label": ".rest"},
        {"start": 24, "end": 81, "label": "reach-overopen-closing"},
        {"start": 81, "end": 164, "label": ".grasp"},
        {"start": 164, "end": 233, "label": "retract-opening"},
        {"start": 233, "end": 282, "label": ".rest"},
    ]
    # the r_ log (282 frames, exactly what the annotation covers) has no annotation by stem
    (r,) = read_any(LT / "r_01_11_ex03-rad-004-grasp-su04.txt")
    assert "segments" not in r.meta and r.n_frames == rec.meta["segments"][-1]["end"]


@needs_real
def test_real_brian_raw_record() -> None:
    (rec,) = read_any(LT / "Brian_indiv.mat")
    assert rec.units is Units.COUNTS and rec.joint_names == CYBERGLOVE_SLOTS[:22]
    assert rec.n_frames == 625 and rec.meta["rate_hz"] == 100.0 and rec.meta["rate_hz_assumed"]
    assert rec.values.min() == 4 and rec.values.max() == 4081  # 12-bit counts
    assert rec.meta["producer_angles"].shape == (625, 22)
    assert "calibration" not in rec.meta


@needs_real
def test_real_brian_filtered_angles_confirm_100_hz() -> None:
    """angles_f of Brian_indiv.mat is a 4th-order 6 Hz Butterworth filtfilt of angles
    designed for 100 Hz (MATLAB padding, 3 * (order) samples): max error < 1e-12."""
    from scipy.io import loadmat
    from scipy.signal import butter, filtfilt

    m = loadmat(str(LT / "Brian_indiv.mat"))
    b, a = butter(4, 6.0 / 100.0 * 2.0)
    y = filtfilt(b, a, m["angles"], axis=0, padlen=3 * (max(len(a), len(b)) - 1))
    assert np.abs(y - m["angles_f"]).max() < 1e-12


@needs_real
def test_real_calibration_option_count_mismatch(tmp_path: Path) -> None:
    (tmp_path / "c24.cal").write_text("0.0:10 1.0:200\n" * 24)
    with pytest.raises(CalibrationError, match=r"Brian_indiv\.mat: expected 24 sensor columns "
                       r"to match calibration .*c24\.cal \(24 sensors\), got 22 in "
                       r".*Brian_indiv\.mat$"):
        read_any(LT / "Brian_indiv.mat", options={"calibration": str(tmp_path / "c24.cal")})


# ------------------------------------------------------------- ltaquet synthetic


@pytest.mark.parametrize("eol", ["\n", "\r\n", "\r"])
def test_ltaquet_synthetic_any_line_ending(tmp_path: Path, eol: str) -> None:
    path = write_ltaquet(tmp_path / "05_ex07-rad-012-grasp-su09.txt", n=40, eol=eol)
    assert sniff_format(path) == "ltaquet_txt"
    (rec,) = read_ltaquet_txt(path)
    lines = ltaquet_lines(40)
    first = [float(v) for v in lines[0].split()[7:]]
    assert rec.values[0, LTAQUET_JOINTS.index("IndexAb")] == first[7]
    assert rec.values[0, LTAQUET_JOINTS.index("WristYaw")] == first[22]
    # 08:59:59.5 -> 09:00:00.x: the minute and the hour roll over
    steps = np.diff(rec.time)
    np.testing.assert_allclose(steps, [0.016 if i % 2 == 0 else 0.015 for i in range(39)],
                               atol=1e-9)
    assert rec.meta["start_time"] == "2014-11-28T08:59:59.500000"
    assert (rec.meta["task"], rec.meta["object"], rec.meta["subject"]) == ("ex07", "012", "su09")
    assert list(rec.meta["switch"][:6]) == [0, 0, 0, 0, 1, 1]


def test_ltaquet_midnight_and_new_year(tmp_path: Path) -> None:
    import datetime as dt

    from mutations_cyberglove import ltaquet_lines as lines_at

    ls = lines_at(10, start=dt.datetime(2014, 12, 31, 23, 59, 59, 950000))
    (tmp_path / "ny.txt").write_text("\n".join(ls) + "\n")
    (rec,) = read_any(tmp_path / "ny.txt")
    assert rec.time[-1] == pytest.approx(0.016 * 9 - 4 * 0.001, abs=1e-9)


def test_ltaquet_not_confused(tmp_path: Path) -> None:
    lt = write_ltaquet(tmp_path / "a.txt").read_bytes()[:4096]
    assert sniff_ltaquet_txt(lt, Path("a.txt"))
    assert not sniff_raw_glove_table(lt, Path("a.txt")) and not sniff_glove_csv(lt, Path("a"))
    table = write_raw_table(tmp_path / "b.csv").read_bytes()
    assert not sniff_ltaquet_txt(table, Path("b.csv"))
    annot = b"# interval   annotation\n   1   24    .rest\n"
    assert not sniff_ltaquet_txt(annot, Path("x")) and not sniff_raw_glove_table(annot, Path("x"))


def test_annotation_reader(tmp_path: Path) -> None:
    p = tmp_path / "x_annot-.txt"
    p.write_text("# interval annotation\n\n 1 5 .rest\n 6 9 reach closing\n")
    assert read_ltaquet_annotation(p, 9) == [
        {"start": 0, "end": 5, "label": ".rest"}, {"start": 5, "end": 9, "label": "reach closing"}]
    assert read_ltaquet_annotation(p)[-1]["end"] == 9
    with pytest.raises(FormatError, match=r"x_annot-\.txt:line 4: expected frames within the 8 "
                                          r"frames of log\.txt, got 6\.\.9"):
        read_ltaquet_annotation(p, 8, "log.txt")
    aux = sniff_aux(p)
    assert aux is not None and aux.format == "ltaquet_annotation"


def test_annotation_without_dash_suffix(tmp_path: Path) -> None:
    log = write_ltaquet(tmp_path / "s.txt", n=12)
    (tmp_path / "s_annot.txt").write_text("# interval annotation\n1 12 .rest\n")
    (rec,) = read_any(log)
    assert rec.meta["segments"] == [{"start": 0, "end": 12, "label": ".rest"}]


@pytest.mark.parametrize(("mutate", "match"), [
    (lambda ls: ls[:3] + [" ".join(ls[3].split()[:-1])] + ls[4:], r"line 4: expected 30 values"),
    (lambda ls: [*ls[:3], " ".join([*ls[3].split()[:8], "NaN", *ls[3].split()[9:]]), *ls[4:]],
     r"line 4: expected a finite number as angle T-MCPJ, got 'NaN'"),
    (lambda ls: [*ls[:5], ls[4], *ls[6:]], r"line 6: expected increasing time stamps"),
    (lambda ls: [" ".join(["2014", "02", "30", *ls[0].split()[3:]]), *ls[1:]],
     r"line 1: expected a valid date and time, got 2014 02 30"),
    (lambda ls: [*ls[:2], " ".join([*ls[2].split()[:7], "180.0", *ls[2].split()[8:]]), *ls[3:]],
     r"line 3: expected joint angles in rad \(\|angle\| <= 6\.78\), got 180 for T-TMCJ \(degrees\?\)"),
    (lambda ls: [*ls[:2], "", *ls[2:]], r"line 3: expected a sample, got an empty line"),
    (lambda ls: [" ".join([*ls[0].split()[:6], "3", *ls[0].split()[7:]]), *ls[1:]],
     r"line 1: expected switch 0 or 1, got 3"),
])
def test_ltaquet_errors(tmp_path: Path, mutate, match: str) -> None:
    p = tmp_path / "bad.txt"
    p.write_text("\n".join(mutate(ltaquet_lines(12))) + "\n")
    with pytest.raises(FormatError, match=match):
        read_ltaquet_txt(p)


def test_ltaquet_empty_file(tmp_path: Path) -> None:
    (tmp_path / "e.txt").write_text("\n\n")
    with pytest.raises(FormatError, match=r"e\.txt:line 1: expected a sample .*got an empty file"):
        read_ltaquet_txt(tmp_path / "e.txt")


def test_ltaquet_bad_annotation_names_annotation_file(tmp_path: Path) -> None:
    log = write_ltaquet(tmp_path / "g.txt", n=10)
    (tmp_path / "g_annot-.txt").write_text("# interval annotation\n1 5 a\n4 8 b\n")
    with pytest.raises(FormatError, match=r"g_annot-\.txt:line 3: expected intervals in order"):
        read_any(log)


# ------------------------------------------------------------------ Ninapro .mat


def test_ninapro_synthetic(tmp_path: Path) -> None:
    fields = ninapro_fields(60)
    path = write_ninapro(tmp_path / "S7_A1_E2.mat", fields)
    assert sniff_format(path) == "ninapro_mat" and sniff_aux(path) is None
    (rec,) = read_any(path)
    assert rec.units is Units.COUNTS and rec.joint_names == CYBERGLOVE_SENSORS
    np.testing.assert_array_equal(rec.values, fields["glove"])
    assert rec.meta["subject"] == "S7" and rec.meta["task"] == "E2"
    assert rec.meta["rate_hz"] == 100.0 and rec.meta["rate_hz_assumed"] is True
    np.testing.assert_allclose(rec.time[:3], [0.0, 0.01, 0.02])
    assert rec.meta["segments"] == [
        {"start": 0, "end": 12, "label": "rest"}, {"start": 12, "end": 25, "label": "movement 3"},
        {"start": 25, "end": 40, "label": "rest"}, {"start": 40, "end": 50, "label": "movement 4"},
        {"start": 50, "end": 60, "label": "rest"}]
    assert rec.meta["stimulus"].dtype == np.int64 and rec.meta["stimulus"][12] == 3
    assert "calibration" not in rec.meta


def test_ninapro_rates_and_minimal_file(tmp_path: Path) -> None:
    fields = ninapro_fields(20)
    p = write_ninapro(tmp_path / "db2.mat", {**fields, "frequency": np.array([[2000.0]])})
    (rec,) = read_any(p)
    assert rec.meta["rate_hz"] == 2000.0 and not rec.meta["rate_hz_assumed"]
    (rec,) = read_any(p, options={"rate_hz": 200})
    assert rec.meta["rate_hz"] == 200.0 and rec.time[1] == pytest.approx(0.005)
    minimal = write_ninapro(tmp_path / "min.mat", {"glove": fields["glove"]})
    (rec,) = read_ninapro_mat(minimal)
    assert "segments" not in rec.meta and "subject" not in rec.meta
    segs = read_ninapro_mat(write_ninapro(tmp_path / "stim.mat", {
        "glove": fields["glove"], "stimulus": fields["stimulus"][:20]}))[0].meta["segments"]
    assert segs == [{"start": 0, "end": 10, "label": "rest"},
                    {"start": 10, "end": 20, "label": "movement 3"}]


def test_ninapro_calibration_option(tmp_path: Path) -> None:
    path = write_ninapro(tmp_path / "n.mat")
    (tmp_path / "glove.cal").write_text(shadow_xml())
    (rec,) = read_any(path, options={"calibration": "glove.cal"})
    assert rec.meta["calibration"]["kind"] == "piecewise_linear"
    assert rec.meta["calibration"]["file"] == "glove.cal"
    write_cal_mat(tmp_path / "slots_cal.mat", {"gains": np.ones((24, 1)), "offsets": np.ones((24, 1))})
    (rec,) = read_any(path, options={"calibration": "slots_cal.mat"})  # 22 of 24 slots: fits
    (tmp_path / "short.cal").write_text("0:1 1:2\n" * 21)
    with pytest.raises(CalibrationError, match=r"n\.mat: expected 21 sensor columns to match "
                                               r"calibration .*short\.cal \(21 sensors\), got 22 "
                                               r"in .*n\.mat"):
        read_any(path, options={"calibration": "short.cal"})
    with pytest.raises(FormatError, match=r"missing\.cal: expected a readable calibration file"):
        read_any(path, options={"calibration": "missing.cal"})


@pytest.mark.parametrize(("options", "error", "match"), [
    ({"rate_hz": 0}, ConfigError, r"expected a positive number as reader option rate_hz, got 0"),
    ({"rate_hz": "fast"}, ConfigError, r"rate_hz, got 'fast'"),
    ({"calibration": 3}, ConfigError, r"expected a file name as reader option calibration"),
    ({"topic": "/glove"}, ConfigError, r"reader 'ninapro_mat' takes the options rate_hz, "
                                       r"calibration, got 'topic'"),
])
def test_ninapro_option_errors(tmp_path: Path, options: dict, error: type, match: str) -> None:
    path = write_ninapro(tmp_path / "n.mat")
    with pytest.raises(error, match=match):
        read_any(path, options=options)


@pytest.mark.parametrize(("change", "match"), [
    ({"glove": None}, r"expected a field 'glove', got fields emg"),
    ({"glove": np.ones((5, 23))}, r"expected glove of shape \(n_frames, 22\) with numbers, got "
                                  r"float64 of shape \(5, 23\)"),
    ({"glove": np.ones((5, 22, 2))}, r"expected glove of shape \(n_frames, 22\)"),
    ({"stimulus": np.zeros((4, 2))}, r"expected stimulus of shape \(60, 1\) like glove"),
    ({"repetition": np.full((60, 1), np.nan)}, r"frame 0: expected an integer repetition"),
    ({"exercise": np.array([[np.inf]])}, r"expected exercise as one finite number"),
    ({"subject": "me"}, r"expected subject as one finite number"),
])
def test_ninapro_errors(tmp_path: Path, change: dict, match: str) -> None:
    fields = {**ninapro_fields(60), **change}
    fields = {k: v for k, v in fields.items() if v is not None}
    path = write_ninapro(tmp_path / "bad.mat", fields)
    with pytest.raises(FormatError, match=r"bad\.mat.*" + match):
        read_any(path)


def test_mat_that_is_not_ninapro_is_left_alone(tmp_path: Path) -> None:
    path = write_ninapro(tmp_path / "other.mat", {"position": np.ones((3, 3))})
    assert sniff_format(path) is None
    with pytest.raises(FormatError, match=r"other\.mat: expected a recording in a format synpipe "
                                          r"reads \(.*\), got a MATLAB file whose variables "
                                          r"\(.*\) no reader knows"):
        read_any(path)


# ------------------------------------------------------------- ltaquet raw .mat


def test_ltaquet_raw_mat_synthetic(tmp_path: Path) -> None:
    fields = raw_mat_fields(30, k=23)
    path = write_ninapro(tmp_path / "rec.mat", fields)
    assert sniff_format(path) == "ltaquet_raw_mat"
    (rec,) = read_any(path, options={"rate_hz": 50})
    assert rec.joint_names == CYBERGLOVE_SLOTS[:23] and rec.time[1] == 0.02
    np.testing.assert_array_equal(rec.meta["producer_angles"], fields["angles"])
    no_angles = write_ninapro(tmp_path / "bare.mat", {"rawData": fields["rawData"]})
    assert "producer_angles" not in read_any(no_angles)[0].meta
    with pytest.raises(FormatError, match=r"bad\.mat: expected angles of shape \(n_frames, 23\) "
                                          r"with numbers, got float64 of shape \(30, 5\)"):
        read_any(write_ninapro(tmp_path / "bad.mat", {**fields, "angles": np.ones((30, 5))}))


# ------------------------------------------------------------- raw CSV / TSV


@pytest.mark.parametrize(("delim", "eol", "suffix"), [
    (",", "\n", ".csv"), ("\t", "\r\n", ".tsv"), (";", "\r", ".csv"), ("\t", "\n", ".txt")])
def test_raw_table_delimiters_and_line_endings(tmp_path: Path, delim: str, eol: str,
                                               suffix: str) -> None:
    path = write_raw_table(tmp_path / f"r{suffix}", n=30, delim=delim, eol=eol)
    assert sniff_format(path) == "raw_glove_table"
    (rec,) = read_any(path)
    assert rec.units is Units.COUNTS and rec.joint_names == CYBERGLOVE_SENSORS
    assert rec.n_frames == 30 and rec.meta["rate_hz"] == pytest.approx(100.0)
    assert np.all(rec.values == np.round(rec.values)) and "calibration" not in rec.meta


def test_raw_table_names_time_units_and_rate(tmp_path: Path) -> None:
    names = ["G_ThumbRotate", "thumbmpj", "t-ipj", "sensor6", "glove_7", "Raw 8"]
    p = write_raw_table(tmp_path / "n.csv", n=5, time="time_ms", names=names)
    (rec,) = read_any(p)
    assert rec.joint_names == ("ThumbRotate", "ThumbMPJ", "ThumbIJ", "sensor6", "glove_7", "Raw 8")
    np.testing.assert_allclose(rec.time, [0.0, 1e-5, 2e-5, 3e-5, 4e-5])
    q = write_raw_table(tmp_path / "q.tsv", n=4, delim="\t", time=None)
    (rec,) = read_any(q, options={"rate_hz": 50})
    np.testing.assert_allclose(rec.time, [0.0, 0.02, 0.04, 0.06])
    assert sensor_name("thumbrotate") == "ThumbRotate" and sensor_name("Elbow") is None
    assert sensor_name("I-AA") == INDEX_ABDUCTION


def test_raw_table_bom_and_calibration(tmp_path: Path) -> None:
    p = write_raw_table(tmp_path / "b.csv", n=6)
    p.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())
    lines = ["0.0:0 -1.0:255"] * 22
    (tmp_path / "c.cal").write_text("\n".join(lines) + "\n")
    (rec,) = read_any(p, options={"calibration": "c.cal"})
    assert rec.meta["calibration"]["kind"] == "two_point"


def test_raw_table_not_confused_with_synpipe_glove_csv(tmp_path: Path) -> None:
    p = write_raw_table(tmp_path / "x.glove.csv", n=3)
    p.write_text("# synpipe-glove 1\n" + p.read_text())
    assert sniff_format(p) == "glove_csv"
    assert not sniff_raw_glove_table(p.read_bytes(), p)


@pytest.mark.parametrize(("mutate", "match"), [
    (lambda ls: ["time_s,ThumbRotate,Knee", *ls[1:]],
     r"line 1: expected a glove sensor name .*got 'Knee'"),
    (lambda ls: [ls[0], ls[1] + ",1", *ls[2:]], r"line 2: expected 23 values separated by ','"),
    (lambda ls: [ls[0], ls[1].replace(",", ",-inf,", 1).rsplit(",", 1)[0], *ls[2:]],
     r"line 2: expected a finite number for ThumbRotate, got '-inf'"),
    (lambda ls: [ls[0], ls[2], ls[1], *ls[3:]], r"line 3: expected increasing time stamps, got 0 "
                                                r"after 0\.01"),
    (lambda ls: ["time_s", *ls[1:]], r"line 1: expected at least one sensor column, got none"),
])
def test_raw_table_errors(tmp_path: Path, mutate, match: str) -> None:
    p = write_raw_table(tmp_path / "t.csv", n=5)
    p.write_text("\n".join(mutate(p.read_text().splitlines())) + "\n")
    with pytest.raises(FormatError, match=r"t\.csv:" + match):
        read_raw_glove_table(p)


def test_raw_table_empty_and_no_rate(tmp_path: Path) -> None:
    (tmp_path / "e.csv").write_text("")
    with pytest.raises(FormatError, match=r"e\.csv:line 1: expected a header row .*empty file"):
        read_raw_glove_table(tmp_path / "e.csv")
    p = write_raw_table(tmp_path / "nt.csv", n=3, time=None)
    with pytest.raises(FormatError, match=r"nt\.csv:line 1: expected a time column"):
        read_any(p)


# ------------------------------------------------------- the calibrate stage


@needs_real
def test_calibrate_stage_with_ltaquet_calibration() -> None:
    from synpipe.stages.calibrate import calibrate_recording

    (rec,) = read_any(LT / "Brian_indiv.mat", options={"calibration": "Brian_C_right_cal.mat"})
    out = calibrate_recording(rec)
    assert out.units is Units.RAD
    np.testing.assert_array_equal(out.values, rec.meta["producer_angles"])


def test_calibrate_stage_count_mismatch_names_both(tmp_path: Path) -> None:
    from synpipe.stages.calibrate import calibrate_recording

    (rec,) = read_any(write_raw_table(tmp_path / "log.csv", n=4))
    cal = {"kind": "two_point", "points": [[0.0, 0.0, 1.0, 255.0]] * 20, "file": "s01.cal"}
    with pytest.raises(CalibrationError, match=r"log\.csv: expected 20 sensor columns to match "
                                               r"calibration s01\.cal \(20 sensors\), got 22"):
        calibrate_recording(rec.replace(meta={**rec.meta, "calibration": cal}))
    legacy = {"file": "s01.cal", "points": [[0.0, 0.0, 1.0, 255.0]] * 22}  # no "kind"
    out = calibrate_recording(rec.replace(meta={**rec.meta, "calibration": legacy}))
    np.testing.assert_allclose(out.values, rec.values / 255.0, atol=1e-15)
    with pytest.raises(CalibrationError, match=r"log\.csv: expected a calibration with the raw"):
        calibrate_recording(rec)
    bad = {"kind": "spline", "file": "s.json"}
    with pytest.raises(CalibrationError, match=r"log\.csv: calibration s\.json: expected a "
                                               r"calibration kind"):
        calibrate_recording(rec.replace(meta={**rec.meta, "calibration": bad}))


def test_registered_specs() -> None:
    for fmt in ("ltaquet_txt", "ninapro_mat", "ltaquet_raw_mat", "raw_glove_table"):
        spec = READERS[fmt]
        assert spec.description and spec.suffixes
    assert READERS["raw_glove_table"].options == ("rate_hz", "calibration")
    assert READERS["ltaquet_txt"].options == ()


def test_units_of_calibrated_ltaquet_are_rad(tmp_path: Path) -> None:
    (rec,) = read_any(write_ltaquet(tmp_path / "u.txt", n=5))
    assert rec.angles.shape == (5, 23) and np.all(np.abs(rec.angles) <= math.pi)
