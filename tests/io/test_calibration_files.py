"""CyberGlove calibration files: every real one, synthetic ones, and every error."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from mutations_cyberglove import (
    gains_offsets,
    shadow_points,
    shadow_xml,
    shadow_yaml,
    write_cal_mat,
)

from synpipe.core.calibration import joint_angles_from_raw, sensor_count_range
from synpipe.errors import CalibrationError, FormatError
from synpipe.io.calibration_files import (
    CYBERGLOVE_SLOTS,
    calibration_format,
    read_calibration,
    read_gain_offset_mat,
    read_shadow_cal_xml,
    read_shadow_cal_yaml,
    read_two_point_calibration,
)
from synpipe.io.glove import read_two_point_cal
from synpipe.io.registry import AUXILIARY, read_any, sniff_aux, sniff_format
from synpipe.joints import CYBERGLOVE_SENSORS

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
CG = REAL / "cyberglove"
needs_real = pytest.mark.skipif(
    not CG.is_dir(), reason=f"real CyberGlove files not present at {CG} (../shared is only "
                            "beside CI and developer checkouts)")

REAL_CALIBRATIONS = {
    "asr_cyberglove_lib/GloveCalibrationRight.cal": ("two_point_cal", "two_point", 22),
    "asr_cyberglove_lib/GloveCalibrationLeft.cal": ("two_point_cal", "two_point", 22),
    "shadow_sr_cyberglove_config/cyberglove.cal": ("shadow_cal_xml", "piecewise_linear", 22),
    "shadow_sr_cyberglove_config/right_cyberglove.yaml": ("shadow_cal_yaml", "piecewise_linear",
                                                          22),
    "ltaquet/Brian_C_right_cal.mat": ("ltaquet_cal_mat", "coupled", 24),
    "ltaquet/Brian_C_right_auto_cal.mat": ("ltaquet_cal_mat", "coupled", 24),
    "ltaquet/Leon_T_right_cal.mat": ("ltaquet_cal_mat", "coupled", 24),
    "ltaquet/Leon_T_right_auto_cal.mat": ("ltaquet_cal_mat", "coupled", 24),
}


# ------------------------------------------------------------------ real files


@needs_real
@pytest.mark.parametrize("rel", sorted(REAL_CALIBRATIONS))
def test_real_calibration_files(rel: str) -> None:
    fmt, kind, n = REAL_CALIBRATIONS[rel]
    path = CG / rel
    assert calibration_format(path) == fmt
    cal = read_calibration(path)
    assert cal["kind"] == kind and cal["n_sensors"] == n and cal["source_format"] == fmt
    assert json.loads(json.dumps(cal)) == cal  # JSON-serialisable as it is
    aux = sniff_aux(path)
    assert aux is not None and aux.format == fmt and aux.kind == "calibration"
    line = aux.describe(path)
    assert str(n) in line and "\n" not in line
    assert sniff_format(path) is None  # not a recording


@needs_real
def test_real_describe_lines() -> None:
    def describe(rel: str) -> str:
        aux = sniff_aux(CG / rel)
        assert aux is not None
        return aux.describe(CG / rel)

    assert describe("asr_cyberglove_lib/GloveCalibrationRight.cal") == \
        "two-point calibration, 22 sensors"
    assert describe("ltaquet/Brian_C_right_cal.mat") == \
        "gain/offset calibration (ltaquet .mat, with abduction coupling), 24 CyberGlove slots"
    assert describe("shadow_sr_cyberglove_config/cyberglove.cal").endswith("22 joints")


@needs_real
def test_real_two_point_matches_glove_reader() -> None:
    path = CG / "asr_cyberglove_lib" / "GloveCalibrationRight.cal"
    cal = read_calibration(path)
    np.testing.assert_array_equal(cal["points"], read_two_point_cal(path))
    raw = np.vstack([read_two_point_cal(path)[:, 1]])
    np.testing.assert_allclose(joint_angles_from_raw(raw, cal)[0], read_two_point_cal(path)[:, 0],
                               atol=1e-14)


@needs_real
def test_real_shadow_xml_values() -> None:
    cal = read_shadow_cal_xml(CG / "shadow_sr_cyberglove_config" / "cyberglove.cal")
    assert cal["joint_names"] == list(CYBERGLOVE_SENSORS)
    pinkie_ring = cal["knots"][CYBERGLOVE_SENSORS.index("PinkieRingAb")]
    assert pinkie_ring == [[0.208661422133, math.radians(50)], [0.515748023987, 0.0]]
    # 43 of the 44 raw values are 8-bit counts / 254 (documented in the module); the
    # odd one out is G_PalmArch's 0.356614176631 = 90.58 / 254
    raws = np.array([r for kn in cal["knots"] for r, _ in kn])
    assert (np.abs(raws * 254 - np.round(raws * 254)) < 1e-4).sum() == 43  # float32 in the file
    # at the knots the map gives the file's angles back
    for k, kn in enumerate(cal["knots"]):
        raw = np.zeros((len(kn), 22))
        raw[:, k] = [r for r, _ in kn]
        q = joint_angles_from_raw(raw, cal)
        np.testing.assert_allclose(q[:, k], [a for _, a in kn], atol=1e-12)


@needs_real
def test_real_shadow_yaml_trailing_comma_and_three_knots() -> None:
    path = CG / "shadow_sr_cyberglove_config" / "right_cyberglove.yaml"
    assert ",\n\n]}" in path.read_text()  # the trailing comma a strict parser rejects
    with pytest.raises(json.JSONDecodeError):
        json.loads(path.read_text())
    cal = read_shadow_cal_yaml(path)
    wrist = cal["knots"][CYBERGLOVE_SENSORS.index("WristPitch")]
    assert wrist == [[0.60, math.radians(-30)], [0.66, 0.0], [0.75, math.radians(40)]]
    # ThumbAb is written with decreasing raw values: the knots are sorted on use
    raw = np.zeros((3, 22))
    k = CYBERGLOVE_SENSORS.index("ThumbAb")
    raw[:, k] = [0.791338562965, 0.47, 0.63]
    q = joint_angles_from_raw(raw, cal)[:, k]
    mid = 50.0 * (0.791338562965 - 0.63) / (0.791338562965 - 0.47)
    np.testing.assert_allclose(q, np.radians([0.0, 50.0, mid]), atol=1e-12)


@needs_real
def test_real_ltaquet_cal_mat_structure() -> None:
    cal = read_gain_offset_mat(CG / "ltaquet" / "Brian_C_right_cal.mat")
    assert cal["joint_names"] == list(CYBERGLOVE_SLOTS)
    assert cal["base"]["raw_divisor"] == 16 and len(cal["base"]["gains"]) == 24
    assert sensor_count_range(cal) == (22, 24)
    assert [s["op"] for s in cal["steps"]] == ["int16_gain_offset", "linear", "linear", "linear",
                                               "clip"]
    assert cal["steps"][1]["matrix"] == [[-0.246399, -0.246399]]  # gains[11], a weight


@needs_real
def test_real_brian_known_answer_end_to_end() -> None:
    """read_calibration(Brian_C_right_cal.mat) on read_any(Brian_indiv.mat): the stored
    angles exactly, max abs error 0.0 on all 22 sensors (per-sensor linear map alone:
    0 on 18, 0.40/22.5/0.062/0.19 rad on sensors 7/11/15/19)."""
    (rec,) = read_any(CG / "ltaquet" / "Brian_indiv.mat",
                      options={"calibration": "Brian_C_right_cal.mat"})
    q = joint_angles_from_raw(rec.values, rec.meta["calibration"])
    assert np.abs(q - rec.meta["producer_angles"]).max() == 0.0
    assert rec.meta["calibration"]["file"] == "Brian_C_right_cal.mat"


@needs_real
def test_real_other_ltaquet_calibrations_are_not_brians() -> None:
    """The auto calibration of the same glove does not reproduce Brian's stored angles
    (PROVENANCE: "the *_auto_cal.mat files do not reproduce angles"): off by > 0.1 rad."""
    (rec,) = read_any(CG / "ltaquet" / "Brian_indiv.mat")
    for name in ("Brian_C_right_auto_cal.mat", "Leon_T_right_cal.mat"):
        q = joint_angles_from_raw(rec.values, read_calibration(CG / "ltaquet" / name))
        assert np.abs(q - rec.meta["producer_angles"]).max() > 0.1


# --------------------------------------------------------------- synthetic files


def test_synthetic_xml_and_yaml_agree(tmp_path: Path) -> None:
    (tmp_path / "g.cal").write_text(shadow_xml())
    (tmp_path / "g.yaml").write_text(shadow_yaml())
    a, b = read_calibration(tmp_path / "g.cal"), read_calibration(tmp_path / "g.yaml")
    assert a["knots"] == b["knots"] and a["joint_names"] == b["joint_names"]
    pts = shadow_points()
    assert a["knots"][0] == [[r, math.radians(d)] for r, d in pts["ThumbRotate"]]


def test_xml_joint_order_is_normalised(tmp_path: Path) -> None:
    pts = shadow_points()
    shuffled = dict(reversed(list(pts.items())))
    (tmp_path / "a.cal").write_text(shadow_xml(pts))
    (tmp_path / "b.cal").write_text(shadow_xml(shuffled))
    assert read_calibration(tmp_path / "a.cal")["knots"] == \
        read_calibration(tmp_path / "b.cal")["knots"]


def test_synthetic_mat_and_line_endings(tmp_path: Path) -> None:
    cal = read_calibration(write_cal_mat(tmp_path / "s_cal.mat"))
    assert cal["kind"] == "coupled" and cal["n_sensors"] == 24
    go = gains_offsets(22)
    cal22 = read_calibration(write_cal_mat(tmp_path / "s22_cal.mat", go))
    assert sensor_count_range(cal22) == (22, 22) and cal22["joint_names"] == list(
        CYBERGLOVE_SLOTS[:22])
    tp = "\r".join(f"0.0:{50 + k} -1.0:{150 + k}" for k in range(22)) + "\r"
    (tmp_path / "cr.cal").write_bytes(tp.encode())
    assert read_calibration(tmp_path / "cr.cal")["n_sensors"] == 22
    yml = shadow_yaml().replace("\n", "\r\n")
    (tmp_path / "crlf.yaml").write_bytes(yml.encode())
    assert read_calibration(tmp_path / "crlf.yaml")["n_sensors"] == 22


def test_aux_specs_registered() -> None:
    read_calibration  # noqa: B018 - the import registers them
    for fmt in ("two_point_cal", "shadow_cal_xml", "shadow_cal_yaml", "ltaquet_cal_mat"):
        assert AUXILIARY[fmt].kind == "calibration"


def test_sniff_by_content_not_suffix(tmp_path: Path) -> None:
    (tmp_path / "xml_named.txt").write_text(shadow_xml())
    (tmp_path / "yaml_named.cfg").write_text(shadow_yaml())
    assert calibration_format(tmp_path / "xml_named.txt") == "shadow_cal_xml"
    assert calibration_format(tmp_path / "yaml_named.cfg") == "shadow_cal_yaml"
    write_cal_mat(tmp_path / "gains.bin")
    assert calibration_format(tmp_path / "gains.bin") == "ltaquet_cal_mat"


# ------------------------------------------------------------------------ errors


def test_two_point_degenerate_names_line(tmp_path: Path) -> None:
    lines = [f"0.0:{50 + k} -1.0:{150 + k}" for k in range(22)]
    lines[6] = "0.0:100 0.5:100"
    (tmp_path / "deg.cal").write_text("\n".join(lines) + "\n")
    with pytest.raises(CalibrationError, match=r"deg\.cal:line 7: expected two different raw"):
        read_two_point_calibration(tmp_path / "deg.cal")


@pytest.mark.parametrize(("content", "match"), [
    (shadow_xml()[:300], r"x\.cal:line \d+: expected well-formed XML, got"),
    (shadow_xml().replace("<Joint ", "<Jiont ", 1), r"line 3: expected a <Joint> element, got "
                                                    r"<Jiont>"),
    (shadow_xml().replace("<calib ", "<point ", 1), r"line 4: expected a <calib> element"),
    (shadow_xml().replace('name="G_ThumbRotate"', "", 1), r"line 3: expected a name attribute"),
    (shadow_xml().replace("/>", "><x/></calib>", 1), r"line 4: expected no element inside"),
    (shadow_xml().replace('calibrated_value="0.0"', 'calibrated_value="inf"', 1),
     r"line 4: expected a finite number as calibrated_value, got 'inf'"),
    (shadow_xml().replace("G_ThumbRotate", "ThumbRotate", 1), r"expected a joint name G_<sensor>"),
])
def test_xml_errors(tmp_path: Path, content: str, match: str) -> None:
    (tmp_path / "x.cal").write_text(content)
    with pytest.raises(FormatError, match=match):
        read_calibration(tmp_path / "x.cal")


def test_xml_one_point_is_calibration_error(tmp_path: Path) -> None:
    pts = shadow_points()
    pts["RingDIJ"] = pts["RingDIJ"][:1]
    (tmp_path / "x.cal").write_text(shadow_xml(pts))
    with pytest.raises(CalibrationError, match=r"x\.cal:line \d+: G_RingDIJ: expected at least "
                                               r"two knots"):
        read_calibration(tmp_path / "x.cal")


@pytest.mark.parametrize(("content", "match"), [
    ("{]", r"y\.yaml:line 1: expected well-formed YAML"),
    ("- 1\n- 2\n", r"line 1: expected a mapping with key cyberglove_calibration, got a sequence"),
    ("cyberglove_calibration: []\n", r"line 1: expected a non-empty list .*got an empty list"),
    ("cyberglove_calibration: 3\n", r"line 1: expected a non-empty list .*got a scalar"),
    ('cyberglove_calibration:\n  - ["G_ThumbRotate", 5]\n',
     r"line 2: expected a list of \[raw, deg\] points for G_ThumbRotate"),
    ('cyberglove_calibration:\n  - ["G_ThumbRotate", [[0.1, "a"], [0.2, 3]]]\n',
     r"line 2: expected a finite number as calibrated value \(deg\), got 'a'"),
    ('cyberglove_calibration:\n  - ["G_ThumbRotate", [5, [0.2, 3]]]\n',
     r"line 2: expected a point \[raw, deg\] for G_ThumbRotate, got '5'"),
    ("cyberglove_calibration:\n  - 7\n", r"line 2: expected an entry \[joint"),
    ('cyberglove_calibration:\n  - ["G_ThumbRotate", [[0.1, 0], [0.2, 3]]]\n',
     r"expected all 22 CyberGlove joints, got 1 \(missing G_ThumbMPJ\)"),
])
def test_yaml_errors(tmp_path: Path, content: str, match: str) -> None:
    (tmp_path / "y.yaml").write_text(content)
    with pytest.raises(FormatError, match=match):
        read_calibration(tmp_path / "y.yaml")


def test_yaml_equal_raw_is_calibration_error(tmp_path: Path) -> None:
    pts = shadow_points()
    pts["PalmArch"] = [[0.3, 0.0], [0.3, 40.0]]
    (tmp_path / "y.yaml").write_text(shadow_yaml(pts))
    with pytest.raises(CalibrationError, match=r"y\.yaml:line \d+: G_PalmArch: expected knots at "
                                               r"distinct raw values, got raw 0\.3 twice"):
        read_calibration(tmp_path / "y.yaml")


@pytest.mark.parametrize(("fields", "match"), [
    ({"offsets": np.ones((24, 1))}, r"expected a field 'gains', got fields offsets"),
    ({"gains": np.ones((24, 1)), "offsets": np.ones((25, 1))},
     r"expected as many offsets as gains \(24\), got 25"),
    ({"gains": np.ones((25, 1)), "offsets": np.ones((25, 1))}, r"expected 22 to 24 gains"),
    ({"gains": np.zeros((0, 1)), "offsets": np.zeros((0, 1))}, r"expected gains as a numeric "
                                                               r"vector"),
    ({"gains": np.ones((24, 1)), "offsets": np.full((24, 1), np.inf)},
     r"entry 0: expected a finite number in offsets, got inf"),
])
def test_mat_errors(tmp_path: Path, fields: dict, match: str) -> None:
    path = write_cal_mat(tmp_path / "m.mat", fields)
    with pytest.raises(FormatError, match=match):
        read_calibration(path)


def test_unreadable_and_unknown(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match=r"nope\.cal: expected a readable calibration file, "
                                          r"got nothing there"):
        read_calibration(tmp_path / "nope.cal")
    (tmp_path / "notes.txt").write_text("hello\n")
    with pytest.raises(FormatError, match=r"notes\.txt: expected a calibration file .*got a file "
                                          r"no calibration reader recognises"):
        read_calibration(tmp_path / "notes.txt")
    (tmp_path / "bin.mat").write_bytes(b"MATLAB 5.0 MAT-file" + b"\x00" * 10)
    with pytest.raises(FormatError, match=r"bin\.mat: expected a readable MATLAB v5 MAT-file"):
        read_calibration(tmp_path / "bin.mat")
