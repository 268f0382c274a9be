"""Sniffing: the XML root after any prolog, why a file is not recognised, documentation files."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED_REAL, needs_real
from mutations_cyberglove import raw_mat_fields, write_cal_mat, write_ltaquet, write_ninapro
from mutations_kinect_mvnx import mvnx_v3_text, synthetic_kinect_body

from synpipe.errors import FormatError
from synpipe.io.mmm import MMM_ARM_JOINTS, write_mmm
from synpipe.io.registry import (
    SNIFF_BYTES,
    read_any,
    sniff_aux,
    sniff_format,
    why_unrecognised,
    xml_root,
)
from synpipe.recording import Recording

COMMENT = "<!--" + "long licence text, " * 560 + "-->\n"  # ~10 kB, beyond SNIFF_BYTES
assert len(COMMENT) > 2 * SNIFF_BYTES


# --------------------------------------------------------------------------------------------
# the root element, found after any prolog


@pytest.mark.parametrize(("head", "root"), [
    (b"<MMM>", "MMM"),
    (b"\xef\xbb\xbf<?xml version='1.0'?>\n<MMM><Motion/></MMM>", "MMM"),
    (b"  \n\t<?xml version='1.0'?>  <!-- a -->\n<?pi x?><!-- b --> <Robot RootNode='r'>", "Robot"),
    (b"<!DOCTYPE mvnx SYSTEM 'x.dtd'><mvnx:mvnx xmlns:mvnx='u'>", "mvnx:mvnx"),
    (b"<!DOCTYPE a [ <!ENTITY e 'x>y'> <!-- > --> ]>\n<a/>", "a"),
    (b"<!-- <MMM> inside a comment does not count -->\n<skeleton>", "skeleton"),
    (b"<?xml version='1.0'?>\n<!-- c -->", None),  # the prolog never ends: no root here
    (b"time_s,ThumbRotate\n0,1\n", None),
    (b"", None),
    (b"<", None),
    (b"< MMM>", None),
])
def test_xml_root_of_a_head(head: bytes, root: str | None) -> None:
    assert xml_root(head) == root


def test_xml_root_streams_past_a_long_prolog(tmp_path: Path) -> None:
    path = tmp_path / "long.xml"
    body = ("<?xml version='1.0'?>\n" + COMMENT + "<?pi " + "y" * 9000 + "?>\n" + COMMENT
            + "<!DOCTYPE MMM>\n" + "\n" * 5000 + "<MMM><Motion/></MMM>\n")
    path.write_text(body)
    head = path.read_bytes()[:SNIFF_BYTES]
    assert xml_root(head) is None  # not within the head ...
    assert xml_root(head, path) == "MMM"  # ... but found by streaming the file
    assert xml_root(head, tmp_path / "missing.xml") is None
    cut = tmp_path / "cut.xml"
    cut.write_text(body[: len(body) // 3])
    assert xml_root(cut.read_bytes()[:SNIFF_BYTES], cut) is None


def _mmm_text(tmp_path: Path) -> str:
    rec = Recording(id="m", joint_names=MMM_ARM_JOINTS, time=np.arange(5) / 100,
                    values=np.full((5, 14), 0.3), meta={"subject": "s"})
    write_mmm(tmp_path / "src.xml", rec)
    return (tmp_path / "src.xml").read_text()


def _after_declaration(text: str, insert: str) -> str:
    if text.startswith("<?xml"):
        end = text.index("?>") + 2
        return text[:end] + "\n" + insert + text[end:]
    return insert + text


def test_long_leading_comment_every_xml_format(tmp_path: Path) -> None:
    """MMM, MMM 2.0, MVNX (formats); MMM model, Shadow XML calibration, xmlskel (auxiliary)."""
    from synpipe.io.mmm_sensors import write_mmm_sensor_layout
    from synpipe.io.mvnx import MVNX_NAMESPACE

    sensors = tmp_path / "sensors.xml"
    write_mmm_sensor_layout(sensors, Recording(id="m", joint_names=MMM_ARM_JOINTS,
                                               time=np.arange(3) / 100,
                                               values=np.zeros((3, 14)), meta={}))
    formats = {"motion.xml": (_mmm_text(tmp_path), "mmm"),
               "sensors.xml": (sensors.read_text(), "mmm"),
               "capture.mvnx": (mvnx_v3_text(3), "mvnx")}
    for name, (text, fmt) in formats.items():
        p = tmp_path / f"long_{name}"
        p.write_text(_after_declaration(text, COMMENT))
        assert sniff_format(p) == fmt, name
        (a,) = read_any(p)
        q = tmp_path / f"plain_{name}"
        q.write_text(text)
        (b,) = read_any(q)
        np.testing.assert_array_equal(a.values, b.values)
        np.testing.assert_array_equal(a.time, b.time)
    aux = {"model.xml": ("<?xml version='1.0'?>\n<Robot RootNode='root'><RobotNode name='a'>"
                         "<Joint type='revolute'><limits lo='-1' hi='1'/></Joint></RobotNode>"
                         "</Robot>\n", "mmm_model"),
           "glove.cal": ("<?xml version='1.0' ?>\n<Cyberglove_calibration>\n"
                         "<Joint name='G_ThumbRotate'><calib raw_value='0.1' calibrated_value='0'/>"
                         "<calib raw_value='0.9' calibrated_value='50'/></Joint>\n"
                         "</Cyberglove_calibration>\n", "shadow_cal_xml"),
           "hand.xmlskel": ("<skeleton><units><length>mm</length></units><joint name='a'/>"
                            "</skeleton>\n", "xmlskel")}
    for name, (text, fmt) in aux.items():
        p = tmp_path / name
        p.write_text(_after_declaration(text, COMMENT))
        spec = sniff_aux(p)
        assert spec is not None and spec.format == fmt, name
        assert sniff_format(p) is None
    assert MVNX_NAMESPACE


def test_leading_whitespace_does_not_hang_the_sniffers(tmp_path: Path) -> None:
    """A licence text opens with 40 spaces: the old MMM/MVNX sniff regex backtracked
    exponentially on them (``synpipe inspect LICENSE`` ran for hours)."""
    p = tmp_path / "LICENSE_copy.txt"
    p.write_text("\n" + " " * 40 + "Apache License\n" + " " * 30 + "Version 2.0\n")
    code = ("from pathlib import Path; from synpipe.io.registry import sniff_format; "
            f"print(sniff_format(Path({str(p)!r})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)  # a hang guard, not a speed test: this takes ~1 s
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "None"


# --------------------------------------------------------------------------------------------
# why a file is not recognised


def _garbage(n: int = 3000, seed: int = 0) -> bytes:
    return np.random.default_rng(seed).integers(0, 256, n, dtype=np.uint8).tobytes()


def test_why_empty_and_whitespace(tmp_path: Path) -> None:
    (tmp_path / "a.csv").write_bytes(b"")
    (tmp_path / "b.csv").write_bytes(b"\n  \r\n\t")
    assert why_unrecognised(tmp_path / "a.csv") == "an empty file"
    assert why_unrecognised(tmp_path / "b.csv") == "a file holding only white space"
    with pytest.raises(FormatError, match=r"a\.csv: expected a recording in a format synpipe "
                                          r"reads \(.*mvnx.*\), got an empty file$"):
        read_any(tmp_path / "a.csv")


@pytest.mark.parametrize(("codec", "name"), [("utf-16", "UTF-16 LE"), ("utf-16-be", "UTF-16 BE"),
                                             ("utf-16-le", "UTF-16 LE"), ("utf-32", "UTF-32 LE")])
def test_why_utf16_and_utf32(tmp_path: Path, codec: str, name: str) -> None:
    src = write_ltaquet(tmp_path / "log.txt", n=5)
    p = tmp_path / f"{codec}.txt"
    p.write_bytes(src.read_text().encode(codec))
    why = why_unrecognised(p)
    assert why.startswith(f"{name} text, not UTF-8"), why
    assert "as UTF-8 it would be read as ltaquet_txt" in why
    with pytest.raises(FormatError, match=rf"{codec}\.txt: expected a recording .*got {name} "
                                          r"text, not UTF-8"):
        read_any(p)


def test_why_not_utf8(tmp_path: Path) -> None:
    p = tmp_path / "g.csv"
    p.write_bytes("# synpipe-glov\u00e9 1\n# subject: s\n".encode("latin-1"))
    why = why_unrecognised(p)
    assert why.startswith("text that is not UTF-8: byte 0xe9 on line 1 (latin-1?)"), why
    q = tmp_path / "names.csv"
    q.write_bytes(b"label,ThumbRotate\n" + "pin\u00e7a,0.1\n".encode("latin-1"))
    assert why_unrecognised(q).startswith("text that is not UTF-8: byte 0xe7 on line 2")


@pytest.mark.parametrize(("suffix", "hint"), [
    (".mvnx", "mvnx"), (".bag", "rosbag1"), (".xml", "mmm"), (".mat", "ltaquet_raw_mat"),
    (".csv", "kinect_body"), (".glove.csv", "glove_csv"), (".txt", "ltaquet_txt"),
    (".hand.csv", "kinect_hand"), (".angles.csv", "angles_csv"),
])
def test_why_binary_names_the_suggested_format(tmp_path: Path, suffix: str, hint: str) -> None:
    p = tmp_path / f"take{suffix}"
    p.write_bytes(_garbage())
    why = why_unrecognised(p)
    assert why.startswith("binary data (byte 0x"), why
    assert f"the name suggests {hint}" in why or (f"suggests a {suffix} recording (" in why
                                                  and hint in why), why
    with pytest.raises(FormatError, match=r"take.*: expected a recording .*, got binary data"):
        read_any(p)


def test_why_known_binary_kinds(tmp_path: Path) -> None:
    p = tmp_path / "x.dat"
    p.write_bytes(b"\x1f\x8b\x08\x00" + _garbage(200))
    assert why_unrecognised(p).startswith("a gzip archive")
    p.write_bytes(b"\x89HDF\r\n\x1a\n" + _garbage(200))
    assert why_unrecognised(p).startswith("an HDF5 file")


def test_why_truncated_mat(tmp_path: Path) -> None:
    raw = write_cal_mat(tmp_path / "raw.mat", raw_mat_fields(n=400))
    data = raw.read_bytes()
    cut = tmp_path / "cut_raw.mat"
    cut.write_bytes(data[: len(data) // 2])
    why = why_unrecognised(cut)
    assert re.fullmatch(rf"a truncated MATLAB file: variable 2 \('angles'\) at byte \d+ needs "
                        rf"\d+ bytes, the file ends at byte {len(data) // 2}", why), why
    nina = write_ninapro(tmp_path / "n.mat")
    cut.write_bytes(nina.read_bytes()[:200])
    with pytest.raises(FormatError, match=r"cut_raw\.mat: expected .*, got a truncated MATLAB "
                                          r"file: variable 1 \('\w+'\) at byte 128 needs \d+ "
                                          r"bytes, the file ends at byte 200$"):
        read_any(cut)
    other = write_cal_mat(tmp_path / "o.mat", {"foo": np.ones((3, 3)), "bar": np.zeros(2)})
    assert why_unrecognised(other) == ("a MATLAB file whose variables (bar, foo) no reader "
                                       "knows")
    junk = tmp_path / "junk.mat"
    junk.write_bytes(data[:128] + b"\x00" * 8 + _garbage(500))
    assert why_unrecognised(junk).startswith("a corrupt MATLAB file"), why_unrecognised(junk)


def test_why_damaged_header(tmp_path: Path) -> None:
    log = write_ltaquet(tmp_path / "log.txt", n=5)
    text = log.read_text()
    flipped = tmp_path / "flipped.txt"
    flipped.write_text(chr(ord(text[0]) ^ 0x40) + text[1:])  # '2' -> 'r'
    why = why_unrecognised(flipped)
    assert why.startswith("what looks like a damaged ltaquet_txt file, first line 'r014 11 28 "), why
    assert why.endswith("...'")  # clipped
    body = tmp_path / "body.csv"
    synthetic_kinect_body(body)
    b = body.read_text()
    body.write_text("x" + b[1:])
    assert why_unrecognised(body).startswith("what looks like a damaged kinect_body file, first "
                                             "line 'x98102")
    g = tmp_path / "g.glove.csv"
    g.write_text("# synpipe-glofe 1\n# subject: s\n")
    assert why_unrecognised(g).startswith("what looks like a damaged glove_csv file, first line "
                                          "'# synpipe-glofe 1'")
    x = tmp_path / "m.xml"
    x.write_text("<?xml version='1.0'?>\n<MMN><Motion/></MMN>\n")
    assert why_unrecognised(x) == "what looks like a damaged mmm file, root element <MMN>"


def test_why_unknown_header_and_xml_root(tmp_path: Path) -> None:
    p = tmp_path / "notes.csv"
    p.write_text("date,temperature,comment\n" + "2024-01-01,3.5,cold\n" * 3)
    assert why_unrecognised(p) == "an unknown header, first line 'date,temperature,comment'"
    long = tmp_path / "long.txt"
    long.write_text("word " * 100 + "\n")
    assert why_unrecognised(long).endswith("...'") and len(why_unrecognised(long)) < 110
    x = tmp_path / "plot.xml"
    x.write_text("<?xml version='1.0'?>\n<svg xmlns='http://www.w3.org/2000/svg'/>\n")
    assert why_unrecognised(x) == "XML whose root element <svg> no reader knows"


# --------------------------------------------------------------------------------------------
# documentation beside the data


@pytest.mark.parametrize("name", ["README", "README.md", "readme.txt", "LICENSE", "License.txt",
                                  "LICENCE.rst", "COPYING", "COPYING.LESSER", "notes.md",
                                  "index.rst", "asr-ros_asr_cyberglove_lib_License.txt",
                                  "ros2_rosbag2_LICENSE", "CHANGELOG.md"])
def test_documentation_is_auxiliary(tmp_path: Path, name: str) -> None:
    p = tmp_path / name
    p.write_text("Some words about the data.\n")
    spec = sniff_aux(p)
    assert spec is not None and spec.kind == "documentation" and spec.format == "documentation"
    assert "documentation" in spec.describe(p)


def test_ros_package_xml_is_documentation_but_not_any_xml(tmp_path: Path) -> None:
    p = tmp_path / "package.xml"
    p.write_text("<?xml version='1.0'?>\n<package format='2'><name>x</name></package>\n")
    spec = sniff_aux(p)
    assert spec is not None and spec.kind == "documentation"
    assert "ROS package manifest" in spec.describe(p)
    other = tmp_path / "package.xml.bak"
    other.write_text(p.read_text())
    assert sniff_aux(other) is None
    motion = tmp_path / "package.xml"
    motion.write_text(_mmm_text(tmp_path))
    assert sniff_aux(motion) is None and sniff_format(motion) == "mmm"
    data = tmp_path / "readme_glove.csv"  # a recording whose name merely holds 'readme'
    data.write_text("not a doc")
    assert sniff_aux(data) is None


# --------------------------------------------------------------------------------------------
# every real file


REAL_SNIFF = {
    "_licenses/LuisMiguelAlmeida_Syngrasp_GPL_header_excerpt.txt": "documentation",  # in _licenses/
    "_licenses/SCHUNK_schunk_svh_ros_driver_LICENSE": "documentation",
    "_licenses/andres-fr_blender-mvnx-io_LICENSE": "documentation",
    "_licenses/asr-ros_asr_cyberglove_lib_License.txt": "documentation",
    "_licenses/chahuja_language2pose_LICENSE": "documentation",
    "_licenses/graspit-simulator_graspit_LICENSE.txt": "documentation",
    "_licenses/microsoft_LabanotationSuite_LICENSE": "documentation",
    "_licenses/ros2_rosbag2_LICENSE": "documentation",
    "_licenses/ros_robot_state_publisher_LICENSE": "documentation",
    "PROVENANCE.md": "documentation",
    "cyberglove/asr_cyberglove_lib/GloveCalibrationLeft.cal": "two_point_cal",
    "cyberglove/asr_cyberglove_lib/GloveCalibrationRight.cal": "two_point_cal",
    "cyberglove/asr_cyberglove_lib/License.txt": "documentation",
    "cyberglove/asr_cyberglove_lib/README.md": "documentation",
    "cyberglove/ltaquet/00_calib-rad-su01.txt": "ltaquet_txt",
    "cyberglove/ltaquet/01_11_ex03-rad-004-grasp-su04.txt": "ltaquet_txt",
    "cyberglove/ltaquet/01_11_ex03-rad-004-grasp-su04_annot-.txt": "ltaquet_annotation",
    "cyberglove/ltaquet/01_ex01-rad-002-grasp-su01.txt": "ltaquet_txt",
    "cyberglove/ltaquet/02_i_r_ex02-rad-021-grasp-su01.txt": "ltaquet_txt",
    "cyberglove/ltaquet/10_ex01-rad-003-grasp-su04.txt": "ltaquet_txt",
    "cyberglove/ltaquet/Brian_C_right_auto_cal.mat": "ltaquet_cal_mat",
    "cyberglove/ltaquet/Brian_C_right_cal.mat": "ltaquet_cal_mat",
    "cyberglove/ltaquet/Brian_indiv.mat": "ltaquet_raw_mat",
    "cyberglove/ltaquet/Leon_T_right_auto_cal.mat": "ltaquet_cal_mat",
    "cyberglove/ltaquet/Leon_T_right_cal.mat": "ltaquet_cal_mat",
    "cyberglove/ltaquet/default.xmlskel": "xmlskel",
    "cyberglove/ltaquet/r_01_11_ex03-rad-004-grasp-su04.txt": "ltaquet_txt",
    "cyberglove/shadow_sr_cyberglove_config/GloveToHandMappings": "shadow_glove_mapping",
    "cyberglove/shadow_sr_cyberglove_config/GloveToHandMappings_generic": "shadow_glove_mapping",
    "cyberglove/shadow_sr_cyberglove_config/README.md": "documentation",
    "cyberglove/shadow_sr_cyberglove_config/cyberglove.cal": "shadow_cal_xml",
    "cyberglove/shadow_sr_cyberglove_config/package.xml": "documentation",
    "cyberglove/shadow_sr_cyberglove_config/right_cyberglove.yaml": "shadow_cal_yaml",
    "cyberglove/shadow_sr_cyberglove_config/shadowhandtocybergrasp.cal":
        "shadow_cybergrasp_mapping",
    "kinect/labanotationsuite/Ges01_wavehand.csv": "kinect_body",
    "kinect/labanotationsuite/Ges02_balancinghands.csv": "kinect_body",
    "kinect/labanotationsuite/Ges03_drawlines.csv": "kinect_body",
    "kinect/labanotationsuite/Ges04_comehere.csv": "kinect_body",
    "kinect/labanotationsuite/README.md": "documentation",
    "mmm/language2pose_00001_mmm.xml": "mmm",
    "mmm/language2pose_skeleton_mmm_model.xml": "mmm_model",
    "mvnx/blender-mvnx-io_test_mocap.mvnx": "mvnx",
    "rosbag/robot_state_publisher_joint_states_indexed.bag": "rosbag1",
    "rosbag/rosbag2_mcap_cdr_test/cdr_test_0.mcap": "rosbag2_storage",
    "rosbag/rosbag2_mcap_cdr_test/metadata.yaml": "rosbag2",
    "rosbag/rosbag2_sqlite3_cdr_test/cdr_test_0.db3": "rosbag2_storage",
    "rosbag/rosbag2_sqlite3_cdr_test/metadata.yaml": "rosbag2",
}


def real_sniff(path: Path) -> str:
    """What ingest would make of a file: its auxiliary format, else its reader, else unknown."""
    aux = sniff_aux(path)
    if aux is not None:
        return aux.format
    return sniff_format(path) or "unknown"


@needs_real
def test_every_real_file_sniffs_as_expected() -> None:
    files = sorted(str(p.relative_to(SHARED_REAL)) for p in SHARED_REAL.rglob("*")
                   if p.is_file() and p.relative_to(SHARED_REAL).parts[0] != "reference")
    got = {rel: real_sniff(SHARED_REAL / rel) for rel in files}
    assert got == {rel: REAL_SNIFF.get(rel, "?") for rel in files}
    unknown = [rel for rel, fmt in got.items() if fmt == "unknown"]
    for rel in unknown:
        assert why_unrecognised(SHARED_REAL / rel).startswith("an unknown header, first line ")
