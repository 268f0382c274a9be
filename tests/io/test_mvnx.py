"""Xsens MVNX: the real v4 export, a v3 fixture built from the manual, the v4 writer, errors."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mutations_kinect_mvnx import (
    SYN_JOINT_SEGMENTS,
    SYN_JOINTS,
    SYN_SEGMENTS,
    mutations_kinect_mvnx,
    mvnx_arrays,
    mvnx_v3_text,
    synthetic_mvnx_v3,
    synthetic_mvnx_v4,
)

from synpipe.errors import ConfigError, FormatError
from synpipe.io.mvnx import (
    ELBOW_CHANNELS,
    MVNX_NAMESPACE,
    XSENS_JOINT_SEGMENTS,
    read_mvnx,
    sniff_mvnx,
    write_mvnx,
)
from synpipe.io.registry import READERS, SNIFF_BYTES, read_any, sniff_format
from synpipe.io.store import read_recordings, write_recordings
from synpipe.recording import Units

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
MVNX = REAL / "mvnx" / "blender-mvnx-io_test_mocap.mvnx"
needs_real = pytest.mark.skipif(
    not MVNX.is_file(),
    reason=f"real MVNX file not found at {MVNX} (../shared/data is absent in a fresh clone)",
)
NS = {"m": MVNX_NAMESPACE}


def plain_parse(path: Path) -> dict[str, Any]:
    """Independent parse with ElementTree and numpy."""
    root = ET.parse(path).getroot()
    frames = root.findall("m:subject/m:frames/m:frame", NS)
    normal = [f for f in frames if f.get("type") == "normal"]

    def arr(tag: str) -> np.ndarray:
        return np.array([[float(v) for v in (f.findtext(f"m:{tag}", namespaces=NS) or "").split()]
                         for f in normal])

    return {
        "version": root.get("version"),
        "segments": [s.get("label") for s in root.findall(".//m:segments/m:segment", NS)],
        "joints": [j.get("label") for j in root.findall(".//m:joints/m:joint", NS)],
        "types": [f.get("type") for f in frames],
        "time_ms": np.array([float(f.get("time", "nan")) for f in normal]),
        "orientation": arr("orientation"),
        "position": arr("position"),
        "jointAngle": arr("jointAngle"),
        "frameRate": float(root.findall("m:subject", NS)[0].get("frameRate", "nan")),
    }


# --------------------------------------------------------------------------------------------
# the real file (PROVENANCE.md section 3)


@needs_real
def test_real_mvnx_facts() -> None:
    assert sniff_format(MVNX) == "mvnx"
    (rec,) = read_any(MVNX)
    m = rec.meta
    assert rec.units is Units.RAD
    assert rec.n_frames == 112  # 112 normal frames; identity, tpose, tpose-isb kept apart
    assert m["calibration_frames"] == ["identity", "tpose", "tpose-isb"]
    assert len(m["segment_names"]) == 23 and m["segment_names"][0] == "Pelvis"
    assert m["segment_names"][-1] == "LeftToe"
    assert len(m["joint_labels"]) == 22 and rec.n_joints == 66
    assert (m["joint_labels"][0], m["joint_labels"][-1]) == ("jL5S1", "jLeftBallFoot")
    assert rec.joint_names[:3] == ("jL5S1.x", "jL5S1.y", "jL5S1.z")
    assert m["rate_hz"] == 60.0 and m["mvnx_version"] == 4 and m["mvn_version"] == "2019.0.0"
    assert m["configuration"] == "UpperBody" and len(m["sensor_names"]) == 11
    assert m["original_filename"].endswith(".mvn")
    assert m["segment_orientation"].shape == (112, 23, 4)
    assert m["segment_position"].shape == (112, 23, 3)
    assert m["calibration_orientation"].shape == (3, 23, 4)
    np.testing.assert_allclose(np.linalg.norm(m["segment_orientation"], axis=2), 1.0, atol=2e-6)
    assert rec.time[0] == 0.0 and rec.time[-1] == pytest.approx(1.85)
    assert np.median(np.diff(rec.time)) == pytest.approx(0.017)
    assert m["timestamp_ms"][0] == 1542082631842
    assert m["joint_connectors"][0] == ["Pelvis/jL5S1", "L5/jL5S1"]


@needs_real
def test_real_mvnx_against_elementtree() -> None:
    (rec,) = read_mvnx(MVNX)
    ref = plain_parse(MVNX)
    assert ref["version"] == "4"
    assert rec.meta["segment_names"] == ref["segments"]
    assert rec.meta["joint_labels"] == ref["joints"]
    assert ref["types"][:3] == ["identity", "tpose", "tpose-isb"]
    np.testing.assert_array_equal(rec.time, np.asarray(ref["time_ms"]) / 1000)
    np.testing.assert_array_equal(rec.values, np.deg2rad(ref["jointAngle"]))
    np.testing.assert_array_equal(rec.meta["segment_orientation"].reshape(112, -1),
                                  ref["orientation"])
    np.testing.assert_array_equal(rec.meta["segment_position"].reshape(112, -1),
                                  ref["position"])


@needs_real
def test_real_mvnx_derive_elbow_and_store(tmp_path: Path) -> None:
    (rec,) = read_any(MVNX, options={"derive_elbow": True})
    assert rec.joint_names[-2:] == ELBOW_CHANNELS and rec.n_joints == 68
    el = rec.values[:, -2:]
    assert ((el > 0) & (el < np.pi)).all()
    # eq. 9 and MVN's own elbow flexion (jointAngle z) move together
    for col, side in enumerate(("Left", "Right")):
        z = rec.values[:, rec.joint_names.index(f"j{side}Elbow.z")]
        assert np.corrcoef(z, el[:, col])[0, 1] > 0.9
    write_recordings(tmp_path / "r.h5", [rec])
    (back,) = read_recordings(tmp_path / "r.h5")
    np.testing.assert_array_equal(back.meta["segment_orientation"],
                                  rec.meta["segment_orientation"])
    assert back.meta["calibration_frames"] == ["identity", "tpose", "tpose-isb"]


@needs_real
def test_real_mvnx_sniffed_from_content(tmp_path: Path) -> None:
    # the head of the real file opens with a 200-byte comment that itself holds a DOCTYPE
    head = MVNX.read_bytes()[:SNIFF_BYTES]
    assert sniff_mvnx(head, MVNX)
    renamed = tmp_path / "capture.xml"
    renamed.write_bytes(MVNX.read_bytes())
    assert sniff_format(renamed) == "mvnx"


# --------------------------------------------------------------------------------------------
# version 3 fixture and the version 4 writer


def test_v3_fixture_reads_like_the_manual_says(tmp_path: Path) -> None:
    path = tmp_path / "v3.mvnx"
    a = synthetic_mvnx_v3(path, n=8)
    (rec,) = read_any(path)
    m = rec.meta
    assert m["mvnx_version"] == 3 and m["mvn_version"] == "3.5.3"
    assert m["calibration_frames"] == ["identity", "tpose", "npose"]
    assert "configuration" not in m  # a v3 subject has no configuration attribute
    assert tuple(m["segment_names"]) == SYN_SEGMENTS
    assert rec.joint_names == tuple(f"{j}.{c}" for j in SYN_JOINTS for c in "xyz")
    np.testing.assert_allclose(rec.values, np.deg2rad(a["angles_deg"].reshape(8, -1)), atol=1e-12)
    np.testing.assert_allclose(m["segment_orientation"], a["orientation"], atol=1e-12)
    np.testing.assert_allclose(m["segment_position"], a["position"], atol=1e-12)
    np.testing.assert_allclose(rec.time, a["time_ms"] / 1000)
    ref = plain_parse(path)
    np.testing.assert_array_equal(rec.values, np.deg2rad(ref["jointAngle"]))


def test_v3_and_v4_of_the_same_motion_agree(tmp_path: Path) -> None:
    a3 = synthetic_mvnx_v3(tmp_path / "a.mvnx")
    synthetic_mvnx_v4(tmp_path / "b.mvnx")
    (r3,) = read_mvnx(tmp_path / "a.mvnx")
    (r4,) = read_mvnx(tmp_path / "b.mvnx")
    assert r3.joint_names == r4.joint_names
    np.testing.assert_allclose(r4.values, r3.values, atol=1e-9)
    np.testing.assert_array_equal(r4.time, r3.time)
    for key in ("segment_orientation", "segment_position"):
        np.testing.assert_allclose(r4.meta[key], r3.meta[key], atol=1e-12)
    assert r4.meta["calibration_frames"] == ["identity", "tpose", "tpose-isb"]
    np.testing.assert_allclose(r4.meta["calibration_orientation"][1], a3["orientation"][0])


def test_derive_elbow_known_answer(tmp_path: Path) -> None:
    # the synthetic arms hang straight down and the forearms are flexed by a known angle
    a = synthetic_mvnx_v4(tmp_path / "b.mvnx")
    (rec,) = read_mvnx(tmp_path / "b.mvnx", derive_elbow=True)
    np.testing.assert_allclose(rec.values[:, -2:], a["elbow"], atol=1e-5)
    with pytest.raises(ConfigError, match=r"expected true or false for reader option "
                                          r"'derive_elbow', got 1"):
        read_mvnx(tmp_path / "b.mvnx", derive_elbow=1)  # type: ignore[arg-type]


def test_writer_output_is_a_valid_v4_file(tmp_path: Path) -> None:
    path = tmp_path / "b.mvnx"
    synthetic_mvnx_v4(path)
    root = ET.parse(path).getroot()
    assert root.tag == f"{{{MVNX_NAMESPACE}}}mvnx" and root.get("version") == "4"
    children = [c.tag.split("}")[1] for c in root]
    assert children == ["mvn", "comment", "subject", "securityCode"]  # the schema's sequence
    subject = root.find("m:subject", NS)
    assert subject is not None
    for attr in ("label", "torsoColor", "frameRate", "segmentCount", "recDate",
                 "originalFilename", "configuration", "userScenario"):
        assert subject.get(attr) is not None, attr
    assert [c.tag.split("}")[1] for c in subject] == ["comment", "segments", "sensors",
                                                      "joints", "frames"]
    for seg in subject.findall("m:segments/m:segment", NS):
        assert seg.findall("m:points/m:point/m:pos_b", NS)
    joint = subject.find("m:joints/m:joint", NS)
    assert joint is not None and joint.findtext("m:connector1", namespaces=NS) == "Pelvis/jT9T8"
    frames = subject.find("m:frames", NS)
    assert frames is not None and frames.get("segmentCount") == "8"
    assert [f.get("type") for f in frames][:4] == ["identity", "tpose", "tpose-isb", "normal"]
    assert sniff_mvnx(path.read_bytes()[:SNIFF_BYTES], path)
    # the elbow point on the upper arm sits 0.3 m below the shoulder (frame-0 geometry)
    pts = {(s.get("label"), p.get("label")): p.findtext("m:pos_b", namespaces=NS)
           for s in subject.findall("m:segments/m:segment", NS)
           for p in s.findall("m:points/m:point", NS)}
    assert pts[("RightForeArm", "jRightElbow")] == "0.000000 0.000000 0.000000"


def test_writer_round_trip_default_joint_segments(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    segs = sorted({s for pc in XSENS_JOINT_SEGMENTS.values() for s in pc})
    joints = list(XSENS_JOINT_SEGMENTS)
    n = 30
    q = rng.normal(size=(n, len(segs), 4))
    q /= np.linalg.norm(q, axis=2, keepdims=True)
    x = rng.normal(size=(n, len(segs), 3))
    ang = rng.uniform(-np.pi, np.pi, size=(n, len(joints) * 3))
    t = np.arange(n) / 240.0
    path = tmp_path / "full.mvnx"
    write_mvnx(path, time=t, joint_angles=ang, segment_orientation=q, segment_position=x,
               segment_names=segs, joint_labels=joints, rate_hz=240)
    (rec,) = read_mvnx(path)
    np.testing.assert_allclose(rec.values, ang, atol=np.deg2rad(1e-6))
    np.testing.assert_allclose(rec.meta["segment_orientation"], q, atol=1e-6)
    np.testing.assert_allclose(rec.meta["segment_position"], x, atol=1e-6)
    np.testing.assert_allclose(rec.time, np.rint(t * 1000) / 1000)
    assert rec.meta["rate_hz"] == 240.0 and rec.meta["calibration_frames"] == []
    assert rec.meta["calibration_orientation"].shape == (0, 23, 4)


def _args(n: int = 4) -> dict[str, object]:
    a = mvnx_arrays(n)
    return {"time": a["time_ms"] / 1000, "joint_angles": np.deg2rad(a["angles_deg"]),
            "segment_orientation": a["orientation"], "segment_position": a["position"],
            "segment_names": SYN_SEGMENTS, "joint_labels": SYN_JOINTS, "rate_hz": 60,
            "joint_segments": SYN_JOINT_SEGMENTS}


@pytest.mark.parametrize(("change", "match"), [
    ({"time": np.zeros((2, 2))}, r"expected time of shape \(n_frames,\)"),
    ({"joint_angles": np.zeros((4, 6, 3))}, r"expected joint angles of shape \(4, 7, 3\)"),
    ({"segment_position": np.full((4, 8, 3), np.nan)},
     r"frame 0: expected finite segment positions"),
    ({"segment_orientation": np.ones((4, 8, 4))},
     r"frame 0: expected unit quaternions in segment_orientation, got norm 2 for segment Pelvis"),
    ({"segment_names": ("Pelvis", "T 8", *SYN_SEGMENTS[2:])},
     r"expected unique segment labels of letters and digits, got 'T 8'"),
    ({"joint_labels": ("jT9T8",) * 7}, r"expected unique non-empty joint labels"),
    ({"joint_segments": {}}, r"expected a parent and child segment among the segments for "
                             r"joint 'jT9T8', got None"),
    ({"rate_hz": 0}, r"expected a positive rate_hz"),
    ({"time": np.array([0, 0.0004, 0.01, 0.02])}, r"frame 1: expected non-negative time stamps "
                                                   r"at least 1 ms apart"),
    ({"calibration": {"npose": (np.ones((8, 4)) / 2, np.zeros((8, 3)))}},
     r"expected calibration types identity, tpose, tpose-isb, got 'npose'"),
    ({"calibration": {"tpose": (np.ones((8, 4)), np.zeros((8, 3)))}},
     r"expected unit quaternions in the tpose frame"),
])
def test_writer_errors(tmp_path: Path, change: dict[str, object], match: str) -> None:
    out = tmp_path / "bad.mvnx"
    with pytest.raises(FormatError, match=match):
        write_mvnx(out, **{**_args(), **change})  # type: ignore[arg-type]
    assert not out.exists() and not list(tmp_path.iterdir())


def test_sniff_from_content_not_suffix(tmp_path: Path) -> None:
    text = mvnx_v3_text(3)
    assert sniff_mvnx(text.encode(), Path("x.txt"))
    assert sniff_mvnx(b"\xef\xbb\xbf" + text.encode(), Path("x"))
    assert sniff_mvnx(b"<?xml version='1.0'?>\n<mvnx:mvnx xmlns:mvnx='u'>", Path("x"))
    long_comment = "<?xml version='1.0'?><!--" + "x" * 5000 + f"--><mvnx xmlns='{MVNX_NAMESPACE}'"
    # a head cut inside a long comment and no file to read on: undecided, so not claimed
    # (with the file, the root is found: tests/io/test_sniff.py)
    assert not sniff_mvnx(long_comment.encode()[:SNIFF_BYTES], Path("x.mvnx"))
    assert not sniff_mvnx(b"<?xml version='1.0'?>\n<MMM><Motion/></MMM>", Path("a.mvnx"))
    assert not sniff_mvnx(b"<mvnxInfo/>", Path("a.mvnx"))
    other = tmp_path / "motion.dat"
    other.write_text(text)
    assert sniff_format(other) == "mvnx"
    assert READERS["mvnx"].options == ("derive_elbow",) and READERS["mvnx"].description


def test_prefixed_namespace_and_unreadable(tmp_path: Path) -> None:
    # the namespace decides, not the prefix
    text = mvnx_v3_text(3)
    prefixed = text.replace(f'xmlns="{MVNX_NAMESPACE}"', f'xmlns:x="{MVNX_NAMESPACE}"')
    prefixed = prefixed.replace("<", "<x:").replace("<x:/", "</x:").replace("<x:?", "<?")
    prefixed = prefixed.replace("<x:!", "<!")
    path = tmp_path / "p.mvnx"
    path.write_text(prefixed)
    (rec,) = read_mvnx(path)
    assert rec.n_frames == 3
    with pytest.raises(FormatError, match=r"nope\.mvnx: expected a readable file"):
        read_mvnx(tmp_path / "nope.mvnx")
    wrong_root = tmp_path / "r.mvnx"
    wrong_root.write_text(f"<mvnxFile xmlns='{MVNX_NAMESPACE}' version='4'/>")
    with pytest.raises(FormatError, match=r"r\.mvnx:line 1: expected root element <mvnx>"):
        read_mvnx(wrong_root)
    v2 = tmp_path / "v2.mvnx"
    v2.write_text('<?xml version="1.0"?>\n<mvnx version="2">\n<mvnxInfo frameCount="1" '
                  'frameRate="100"/>\n</mvnx>\n')
    assert sniff_format(v2) == "mvnx"
    with pytest.raises(FormatError, match=r"v2\.mvnx:line 2: expected MVNX version 3 or 4, got "
                                          r"'2'"):
        read_any(v2)
    no_subject = tmp_path / "s.mvnx"
    no_subject.write_text(f"<mvnx xmlns='{MVNX_NAMESPACE}' version='4'><mvn/></mvnx>")
    with pytest.raises(FormatError, match=r"s\.mvnx:line 1: expected a <subject> in <mvnx>"):
        read_mvnx(no_subject)
    no_frames = tmp_path / "f.mvnx"
    no_frames.write_text(f"<mvnx xmlns='{MVNX_NAMESPACE}' version='3'>\n<subject "
                         "frameRate='60'>\n</subject></mvnx>")
    with pytest.raises(FormatError, match=r"f\.mvnx:line 3: expected <frames> in <subject>"):
        read_mvnx(no_frames)
    no_segments = tmp_path / "g.mvnx"
    no_segments.write_text(f"<mvnx xmlns='{MVNX_NAMESPACE}' version='3'><subject frameRate='60'>"
                           "<frames/></subject></mvnx>")
    with pytest.raises(FormatError, match=r"expected <segments> before <frames>"):
        read_mvnx(no_segments)
    after = tmp_path / "late.mvnx"
    j0 = text.index("<joints>")
    j1 = text.index("</joints>") + len("</joints>")
    f1 = text.index("</frames>") + len("</frames>")
    after.write_text(text[:j0] + text[j1:f1] + "<joints><joint label='jX'/></joints>" + text[f1:])
    with pytest.raises(FormatError, match=r"expected <joints> before <frames>"):
        read_mvnx(after)


# --------------------------------------------------------------------------------------------
# every error path (the shared mutation corpus, read through read_any)


def test_mutations_mvnx(tmp_path: Path) -> None:
    cases = [c for c in mutations_kinect_mvnx(tmp_path) if c[0].suffix == ".mvnx"]
    assert len(cases) >= 100  # v3 and v4 fixtures (and the real file when present)
    for path, regex, kind in cases:
        assert kind == "recording"
        with pytest.raises(FormatError, match=regex) as info:
            read_any(path)
        assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_mutation_corpus_size(tmp_path: Path) -> None:
    cases = mutations_kinect_mvnx(tmp_path)
    assert len(cases) >= 60
    assert len({p.name for p, _, _ in cases}) == len(cases)


def test_task_labels_come_back_from_the_comment() -> None:
    from synpipe.io.mvnx import labels_from_comment

    assert labels_from_comment("synpipe demo: task=pour; object=jug; repetition=3; from x") == {
        "task": "pour", "object": "jug", "repetition": 3}
    assert labels_from_comment("recorded in the lab, 2018") == {}


@pytest.mark.parametrize("chunk", [3, 4096])
def test_fast_path_agrees_with_the_expat_reader(tmp_path: Path, chunk: int,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    # the bulk reader (ElementTree + Arrow) must give what the expat reader gives, bit for bit
    import synpipe.io.mvnx as mod

    monkeypatch.setattr(mod, "_CHUNK", chunk)
    monkeypatch.setattr(mod, "_READ", 512)
    synthetic_mvnx_v3(tmp_path / "a.mvnx", n=10)
    synthetic_mvnx_v4(tmp_path / "b.mvnx", n=10)
    pretty = tmp_path / "c.mvnx"  # numbers on their own lines: trimmed, still the fast path
    pretty.write_text(mvnx_v3_text(5).replace("<position>", "<position>\n  ")
                      .replace("</position>", " \n</position>"))
    for path in [tmp_path / "a.mvnx", tmp_path / "b.mvnx", pretty] + ([MVNX] if MVNX.is_file()
                                                                      else []):
        fast = mod._parsed_fast(path)
        slow = mod._parsed_slow(path)
        for key in mod._Parsed.__slots__:
            a, b = getattr(fast, key), getattr(slow, key)
            if isinstance(a, np.ndarray):
                assert a.dtype == b.dtype and np.array_equal(a, b), (path, key)
            elif key in ("cal_orient", "cal_pos"):
                assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True)), (path, key)
            else:
                assert a == b, (path, key)
