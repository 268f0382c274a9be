"""Mutations of issue 12: values that are finite but not data, encodings, garbage, damage.

:func:`mutations_readers` returns ``(path, regex, "recording")`` cases, each of which must make
``read_any`` raise one clean line matching ``regex`` (which names the place: a line, a frame, a
message or a byte).  Synthetic fixtures always; the real files of ``../shared/data/real`` too
when present (copies in ``tmp_path`` only).  Also the posture-table fixture writer the posture
tests use.
"""

from __future__ import annotations

import re
import shutil
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
from mutations_bag_mmm import Message, bag1, bag2, jointstate_messages
from mutations_cyberglove import (
    ltaquet_lines,
    ninapro_fields,
    raw_mat_fields,
    write_cal_mat,
    write_ninapro,
    write_raw_table,
)
from mutations_kinect_mvnx import (
    synthetic_kinect_body,
    synthetic_kinect_hand,
    synthetic_mvnx_v4,
)

from synpipe.io.angles import write_angles_csv
from synpipe.io.cyberglove import LTAQUET_TO_SYNPIPE
from synpipe.io.glove import write_glove_csv, write_two_point_cal
from synpipe.io.mmm import MMM_ARM_JOINTS, write_mmm
from synpipe.io.mmm_sensors import write_mmm_sensor_layout
from synpipe.io.registry import recording_suffixes
from synpipe.joints import CYBERGLOVE_SENSORS
from synpipe.recording import Recording, Units

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
REAL_KINECT = REAL / "kinect" / "labanotationsuite" / "Ges01_wavehand.csv"
REAL_MVNX = REAL / "mvnx" / "blender-mvnx-io_test_mocap.mvnx"
REAL_MMM = REAL / "mmm" / "language2pose_00001_mmm.xml"
REAL_LTAQUET = REAL / "cyberglove" / "ltaquet" / "01_ex01-rad-002-grasp-su01.txt"
REAL_RAW_MAT = REAL / "cyberglove" / "ltaquet" / "Brian_indiv.mat"

# --------------------------------------------------------------------------------------------
# posture tables (fixture)

POSTURE_GRASPS: tuple[str, ...] = (
    "large_diameter", "small_diameter", "power_sphere", "tripod", "lateral_pinch",
    "precision_disk", "palmar_pinch", "hook", "index_finger_extension", "writing_tripod",
    "parallel_extension", "adducted_thumb",
)


def posture_values(n: int | None = None, seed: int = 5) -> np.ndarray:
    """Posture angles in rad, shape (n, 22): within the hand's range, first row well flexed."""
    from synpipe.joints import CYBERGLOVE_LIMITS

    n = len(POSTURE_GRASPS) if n is None else n
    rng = np.random.default_rng(seed)
    lo = np.array([CYBERGLOVE_LIMITS[s][0] for s in CYBERGLOVE_SENSORS])
    hi = np.array([CYBERGLOVE_LIMITS[s][1] for s in CYBERGLOVE_SENSORS])
    v = lo + (hi - lo) * rng.uniform(0.15, 0.95, (n, len(CYBERGLOVE_SENSORS)))
    return np.round(v, 4)


def write_posture_table(path: Path, *, units: str = "rad", eol: str = "\n", bom: bool = False,
                        label: str = "grasp", names: Sequence[str] | None = None,
                        ltaquet: bool = False, label_first: bool = True, delim: str = ",",
                        labels: Sequence[str] | None = None,
                        extra: Mapping[str, str] | None = None) -> Path:
    """A posture table: one row per grasp, ``label`` column and the 22 sensor angles."""
    labels = list(POSTURE_GRASPS if labels is None else labels)
    if names is None:
        by_synpipe = {s: lt for lt, s in LTAQUET_TO_SYNPIPE.items()}
        names = [by_synpipe[s] if ltaquet else s for s in CYBERGLOVE_SENSORS]
    v = posture_values(len(labels))
    if units == "deg":
        v = np.round(np.rad2deg(v), 3)
    extra = dict(extra or {})
    header = ([label, *names] if label_first else [*names, label]) + list(extra)
    rows = []
    for lab, row in zip(labels, v.tolist(), strict=True):
        nums = [repr(x) for x in row]
        rows.append(([lab, *nums] if label_first else [*nums, lab]) + list(extra.values()))
    text = eol.join(delim.join(r) for r in [header, *rows]) + eol
    path.write_bytes(("\ufeff" if bom else "").encode() + text.encode())
    return path


# --------------------------------------------------------------------------------------------
# helpers

Edit = Callable[[list[str]], list[str]]


def _fields(line: str, sep: str) -> list[str]:
    return line.split() if sep == " " else line.split(sep)


def _set_field(text: str, n: int, j: int, value: str, sep: str = ",") -> str:
    """``text`` with field ``j`` of line ``n`` (1-based) set to ``value``."""
    lines = text.splitlines()
    f = _fields(lines[n - 1], sep)
    f[j] = value
    lines[n - 1] = sep.join(f)
    return "\n".join(lines) + "\n"


def _garbage(n: int, seed: int) -> bytes:
    return np.random.default_rng(seed).integers(0, 256, n, dtype=np.uint8).tobytes()


def _jointangle(text: str, k: int, edit: Edit) -> str:
    """``text`` with the ``k``-th normal frame's ``<jointAngle>`` values edited (k < 0: all)."""
    i = -1

    def one(m: re.Match[str]) -> str:
        nonlocal i
        i += 1
        if k >= 0 and i != k:
            return m.group(0)
        return f"<jointAngle>{' '.join(edit(m.group(1).split()))}</jointAngle>"

    return re.sub(r"<jointAngle>([^<]*)</jointAngle>", one, text)


def _normal_positions(text: str, k: int, edit: Edit) -> str:
    """``text`` with the ``<position>`` of the ``k``-th normal frame edited."""
    starts = [m.start() for m in re.finditer(r'<frame [^>]*type="normal"', text)]
    s = starts[k]
    m = re.compile(r"<position>([^<]*)</position>").search(text, s)
    assert m is not None
    return text[:m.start()] + f"<position>{' '.join(edit(m.group(1).split()))}</position>" + \
        text[m.end():]


# --------------------------------------------------------------------------------------------
# cases per format

Case = tuple[str, str | bytes, str]


def _kinect_body(text: str, tag: str) -> list[Case]:
    lines = text.splitlines()
    n = min(6, len(lines))
    state_sb = _fields(lines[n - 1], ",")[4]
    assert state_sb in ("1", "2"), state_sb  # SpineBase measured in that line
    return [
        (f"{tag}_1e308.csv", _set_field(text, n, 1, "1e308"),
         rf"line {n}: expected positions in m \(\|x\| <= 100\), got 1e\+308 for SpineBase\.x$"),
        (f"{tag}_neg1e308.csv", _set_field(text, 2, 7, "-1e308"),
         r"line 2: expected positions in m .*got -1e\+308 for SpineMid\.z$"),
        (f"{tag}_mm.csv", _set_field(text, n, 2, "-367.822"),
         rf"line {n}: expected positions in m .*got -367\.822 for SpineBase\.y \(millimetres\?\)"),
        (f"{tag}_inf.csv", _set_field(text, n, 3, "inf"),
         rf"line {n}: expected a finite z for SpineBase \((tracked|inferred)\), got 'inf'"),
        (f"{tag}_nan.csv", _set_field(text, n, 3, "NaN"),
         rf"line {n}: expected a finite z for SpineBase \((tracked|inferred)\), got 'NaN'"),
        (f"{tag}_stamp_1e308.csv", _set_field(text, n, 0, "1e308"),
         rf"line {n}: expected an integer time stamp \(100-ns ticks\), got '1e308'"),
    ]


def _mvnx(text: str, tag: str) -> list[Case]:
    def first(v: list[str]) -> list[str]:
        return ["1e308", *v[1:]]

    joint0 = re.search(r'<joint label="(\w+)"', text)
    seg0 = re.search(r'<segment label="(\w+)"', text)
    assert joint0 is not None and seg0 is not None
    j0, s0 = joint0.group(1), seg0.group(1)
    cases: list[Case] = [
        (f"{tag}_angle_1e308.mvnx", _jointangle(text, 2, first),
         rf"frame 2: expected joint angles in degrees \(\|angle\| <= 389\), got 1e\+308 for "
         rf"{j0}\.x$"),
        (f"{tag}_angle_neg_1e308.mvnx", _jointangle(text, 1, lambda v: [*v[:-1], "-1e308"]),
         r"frame 1: expected joint angles in degrees .*got -1e\+308 for \w+\.z$"),
        (f"{tag}_angle_nan.mvnx", _jointangle(text, 3, lambda v: [v[0], "NaN", *v[2:]]),
         rf"frame 3: expected finite values in <jointAngle>, got NaN as value 2 \({j0}\.y\)"),
        (f"{tag}_angle_inf.mvnx", _jointangle(text, 0, lambda v: [*v[:2], "-inf", *v[3:]]),
         rf"frame 0: expected finite values in <jointAngle>, got -inf as value 3 \({j0}\.z\)"),
        (f"{tag}_angles_57x.mvnx",
         _jointangle(text, -1, lambda v: [f"{float(x) * 180 / np.pi:.6f}" for x in v]),
         r"frame \d+: expected joint angles in degrees \(\|angle\| <= 389\), got [-\d.]+ for "
         r"\w+\.[xyz] \(converted to degrees twice\?\)$"),
        (f"{tag}_position_1e308.mvnx", _normal_positions(text, 4, first),
         rf"frame 4: expected positions in m \(\|x\| <= 100\), got 1e\+308 for segment {s0} x$"),
        (f"{tag}_position_mm.mvnx", _normal_positions(text, 1, lambda v: ["1500.2", *v[1:]]),
         rf"frame 1: expected positions in m .*got 1500\.2 for segment {s0} x \(millimetres\?\)$"),
    ]
    m = re.search(r'(<frame time=")(\d+)("[^>]*type="normal")', text)
    assert m is not None
    late = text[:m.start()] + m.group(1) + "-17" + m.group(3) + text[m.end():]
    cases.append((f"{tag}_negative_time.mvnx", late,
                  r"frame 0: expected a time >= 0 ms \(MVNX times count from the start\), got "
                  r"-17 ms"))
    return cases


def _ltaquet(text: str, tag: str) -> list[Case]:
    lines = text.splitlines()
    n = min(7, len(lines))
    flipped_first = chr(ord(text[0]) ^ 0x40) + text[1:]  # '2' -> 'r': still ASCII
    second = text.index("\n") + 1
    flipped_two = flipped_first[:second] + "r" + flipped_first[second + 1:]
    raw = text.encode()
    at = sum(len(ln) + 1 for ln in lines[: n - 1]) + 3
    high = raw[:at] + bytes([raw[at] ^ 0x80]) + raw[at + 1:]
    high_first = bytes([raw[0] ^ 0x80]) + raw[1:]
    return [
        (f"{tag}_angle_1e308.txt", _set_field(text, n, 9, "1e308", " "),
         rf"line {n}: expected joint angles in rad \(\|angle\| <= 6\.78\), got 1e\+308 for "
         r"T-IPJ$"),
        (f"{tag}_angle_nan.txt", _set_field(text, n, 10, "nan", " "),
         rf"line {n}: expected a finite number as angle TI-AA, got 'nan'"),
        (f"{tag}_angle_inf.txt", _set_field(text, n, 11, "-inf", " "),
         rf"line {n}: expected a finite number as angle I-MCPJ, got '-inf'"),
        (f"{tag}_seconds_1e308.txt", _set_field(text, n, 5, "1e308", " "),
         rf"line {n}: expected seconds in 0\.\.61, got 1e\+308"),
        # line 2 still opens with a date: sniffed, and the reader names line 1
        (f"{tag}_flipped_first_line.txt", flipped_first,
         r":line 1: expected an integer as year, got 'r0\d\d'$"),
        (f"{tag}_flipped_two_lines.txt", flipped_two,
         r": expected a recording in a format synpipe reads \(.*\), got what looks like a "
         r"damaged ltaquet_txt file, first line 'r0\d\d .*\.\.\.'$"),
        (f"{tag}_high_bit_flip.txt", high,
         rf"(:line {n}: expected UTF-8 text, got byte 0x[89a-f][0-9a-f]|got text that is not "
         rf"UTF-8: byte 0x[89a-f][0-9a-f] on line {n})"),
        (f"{tag}_high_bit_first.txt", high_first,
         r"got text that is not UTF-8: byte 0xb2 on line 1 \(latin-1\?\)"),
    ]


def _angles_csv(tmp: Path) -> list[Case]:
    rng = np.random.default_rng(1)
    rad = Recording(id="a", joint_names=CYBERGLOVE_SENSORS, time=np.arange(8) / 50,
                    values=rng.uniform(-1, 1, (8, 22)), units=Units.RAD, meta={"task": "tripod"})
    m = Recording(id="p", joint_names=("thumb.x", "thumb.y", "thumb.z"), time=np.arange(8) / 50,
                  values=rng.uniform(-0.1, 0.1, (8, 3)), units=Units.M, meta={"task": "tripod"})
    write_angles_csv(tmp / "rad.angles.csv", rad)
    write_angles_csv(tmp / "m.angles.csv", m)
    t_rad = (tmp / "rad.angles.csv").read_text()
    t_m = (tmp / "m.angles.csv").read_text()
    h = next(i for i, ln in enumerate(t_rad.splitlines()) if ln.startswith("time_s")) + 1
    hm = next(i for i, ln in enumerate(t_m.splitlines()) if ln.startswith("time_s")) + 1
    return [
        ("rad_1e308.angles.csv", _set_field(t_rad, h + 3, 4, "1e308"),
         rf"line {h + 3}: expected joint angles in rad \(\|angle\| <= 6\.78\), got 1e\+308 for "
         r"ThumbAb$"),
        ("rad_degrees.angles.csv", _set_field(t_rad, h + 2, 5, "57.3"),
         rf"line {h + 2}: expected joint angles in rad .*got 57\.3 for IndexMPJ \(degrees\?\)$"),
        ("rad_nan.angles.csv", _set_field(t_rad, h + 1, 2, "nan"),
         rf"line {h + 1}: expected a finite number for ThumbMPJ, got 'nan'"),
        ("rad_inf.angles.csv", _set_field(t_rad, h + 4, 22, "inf"),
         rf"line {h + 4}: expected a finite number for WristYaw, got 'inf'"),
        ("m_1e308.angles.csv", _set_field(t_m, hm + 5, 2, "1e308"),
         rf"line {hm + 5}: expected positions in m \(\|x\| <= 100\), got 1e\+308 for thumb\.y$"),
        ("m_mm.angles.csv", _set_field(t_m, hm + 1, 3, "-250"),
         rf"line {hm + 1}: expected positions in m .*got -250 for thumb\.z \(millimetres\?\)$"),
        ("m_inf.angles.csv", _set_field(t_m, hm + 2, 1, "-inf"),
         rf"line {hm + 2}: expected a finite number for thumb\.x, got '-inf'"),
    ]


def _mmm(tmp: Path) -> list[Case]:
    rec = Recording(id="m", joint_names=MMM_ARM_JOINTS, time=np.arange(6) / 100 - 0.01,
                    values=np.full((6, 14), 0.25), meta={"subject": "s01"})
    write_mmm(tmp / "neg_src.xml", rec)
    write_mmm_sensor_layout(tmp / "neg_sensors_src.xml", rec)
    ok = rec.replace(time=np.arange(6) / 100)
    write_mmm(tmp / "ok_src.xml", ok)
    legacy = (tmp / "ok_src.xml").read_text()
    cases: list[Case] = [
        ("mmm_negative_first_time.xml", (tmp / "neg_src.xml").read_text(),
         r"frame 0: expected a time stamp >= 0 s \(times are relative to the start\), got "
         r"-0\.01 s$"),
        ("mmm_sensors_negative_first_time.xml", (tmp / "neg_sensors_src.xml").read_text(),
         r":line \d+: expected a timestep >= 0 s \(times are relative to the start\) in the "
         r"Kinematic sensor of motion 's01', got -0\.01 s \(measurement 0\)$"),
        ("mmm_root_1e308.xml", legacy.replace("<RootPosition>0 0 0</RootPosition>",
                                              "<RootPosition>0 0 1e308</RootPosition>", 3),
         r"frame 0: expected positions in mm \(\|x\| <= 100000\), got 1e\+308 for "
         r"RootPosition\.z$"),
        ("mmm_angle_1e308.xml", legacy.replace("<JointPosition>0.25", "<JointPosition>1e308", 2),
         r"frame 0: expected joint angles in rad \(\|angle\| <= 6\.78\), got 1e\+308 for "
         r"LSx_joint$"),
    ]
    if REAL_MMM.is_file():
        real = REAL_MMM.read_text()
        first = re.search(r"<Timestep>([^<]*)</Timestep>", real)
        assert first is not None
        shifted = real[:first.start()] + "<Timestep>-0.02</Timestep>" + real[first.end():]
        cases.append(("kit_negative_first_time.xml", shifted,
                      r"frame 0: expected a time stamp >= 0 s .*got -0\.02 s$"))
    return cases


def _rosbags(tmp: Path) -> list[tuple[Path, str]]:
    msgs = jointstate_messages(6)
    deg: list[Message] = [(t, n, [57.3 * p + 10 for p in pos], v) for t, n, pos, v in msgs]
    big: list[Message] = [(t, n, [1e308 if i == 3 and j == 2 else p for j, p in enumerate(pos)], v)
           for i, (t, n, pos, v) in enumerate(msgs)]
    neg: list[Message] = [(t, n, [-2.0, *pos[1:]], v) for t, n, pos, v in msgs]
    out = [
        (bag1(tmp / "deg.bag", {"/hand/joint_states": deg}),
         r"deg\.bag:message 0 on /hand/joint_states: expected joint angles in rad .*for G_0 "
         r"\(degrees\?\)$"),
        (bag1(tmp / "big.bag", {"/hand/joint_states": big}),
         r"big\.bag:message 3 on /hand/joint_states: expected joint angles in rad .*got "
         r"1e\+308 for G_2$"),
        (bag2(tmp / "negcounts", {"/glove/raw/joint_states": neg}) / "metadata.yaml",
         r"negcounts.*:message 0 on /glove/raw/joint_states: expected raw counts in 0\.\.65535, "
         r"got -2 for G_0$"),
    ]
    return out


def _raw_glove(tmp: Path) -> list[tuple[Path, str]]:
    table = write_raw_table(tmp / "raw_src.csv", n=8)
    text = table.read_text()
    (tmp / "raw_1e308.csv").write_text(_set_field(text, 5, 3, "1e308"))
    (tmp / "raw_negative.csv").write_text(_set_field(text, 3, 22, "-7"))
    table.unlink()
    nina = ninapro_fields()
    nina["glove"][9, 0] = 1e308
    raw = raw_mat_fields(n=30)
    raw["rawData"] = raw["rawData"].astype(np.float64)
    raw["rawData"][4, 21] = 1e308
    return [
        (tmp / "raw_1e308.csv", r"raw_1e308\.csv:line 5: expected raw counts in 0\.\.65535, got "
                                r"1e\+308 for ThumbIJ$"),
        (tmp / "raw_negative.csv", r"raw_negative\.csv:line 3: expected raw counts .*got -7 for "
                                   r"WristYaw$"),
        (write_ninapro(tmp / "nina_1e308.mat", nina),
         r"nina_1e308\.mat:frame 9: expected raw counts .*got 1e\+308 for ThumbRotate$"),
        (write_cal_mat(tmp / "rawmat_1e308.mat", raw),
         r"rawmat_1e308\.mat:frame 4: expected raw counts .*got 1e\+308 for WristPitch$"),
    ]


def _truncated_mat(tmp: Path) -> list[tuple[Path, str]]:
    msg = (r": expected (a readable MATLAB v5 MAT-file|a recording in a format synpipe reads "
           r"\(.*\)), got a truncated MATLAB file: variable \d+ \('\w+'\) at byte \d+ needs \d+ "
           r"bytes, the file ends at byte {end}$")
    out = []
    sources = [("nina", write_ninapro(tmp / "nina_src.mat")),
               ("rawmat", write_cal_mat(tmp / "rawmat_src.mat", raw_mat_fields(n=200)))]
    if REAL_RAW_MAT.is_file():
        sources.append(("brian", REAL_RAW_MAT))
    for tag, src in sources:
        data = src.read_bytes()
        for frac in (0.2, 0.5, 0.95):
            end = int(len(data) * frac)
            p = tmp / f"{tag}_truncated_{int(frac * 100)}.mat"
            p.write_bytes(data[:end])
            out.append((p, msg.format(end=end)))
        if src.parent == tmp:
            src.unlink()
    return out


def _posture(tmp: Path) -> list[tuple[Path, str]]:
    src = write_posture_table(tmp / "posture_src.csv")
    text = src.read_text()
    src.unlink()
    lines = text.splitlines()
    cases = {
        "nan": (_set_field(text, 3, 4, "nan"), r"line 3: expected a finite value for ThumbAb, "
                                               r"got nan$"),
        "inf": (_set_field(text, 5, 22, "-inf"), r"line 5: expected a finite value for WristYaw, "
                                                 r"got -inf$"),
        "1e308": (_set_field(text, 4, 1, "1e308"),
                  r"line 4: expected joint angles in degrees \(\|angle\| <= 389\), got 1e\+308 "
                  r"for ThumbRotate$"),
        "mixed_units": (_set_field(text, 6, 7, "75.0"),
                        r"line 6: expected angles all in rad or all in degrees, got 75 for "
                        r"IndexDIJ among values in rad; set the reader option units"),
        "word": (_set_field(text, 2, 10, "flexed"),
                 r"line 2: expected a number for MiddleDIJ, got 'flexed'$"),
        "empty_label": (_set_field(text, 7, 0, " "),
                        r"line 7: expected a grasp label in column 1, got an empty field$"),
        "short_row": ("\n".join([*lines[:3], lines[3].rsplit(",", 2)[0], *lines[4:]]) + "\n",
                      r"line 4: expected 23 values separated by ',' \(label \+ 22 angles\), got "
                      r"21$"),
        "blank_line": ("\n".join([*lines[:5], "", *lines[5:]]) + "\n",
                       r"line 6: expected a posture row, got an empty line$"),
        "header_only": (lines[0] + "\n", r"line 2: expected at least one posture row, got end "
                                         r"of file$"),
        "sensor_twice": (text.replace("RingPIJ", "RingMPJ", 1),
                         r"line 1: expected each sensor once, got 'RingMPJ' twice \(columns 13 "
                         r"and 14\)$"),
    }
    out = []
    for name, (content, regex) in cases.items():
        p = tmp / f"posture_{name}.csv"
        p.write_text(content)
        out.append((p, regex))
    return out


def _encodings(tmp: Path, sources: dict[str, tuple[Path, str | None]]) -> list[tuple[Path, str]]:
    """UTF-16 (with and without BOM) and latin-1 re-encodings of each text format.

    ``sources`` maps a tag to (a valid file, a string in it to replace by one with a non-ASCII
    letter, or None for formats that hold only ASCII: for them latin-1 is the same bytes).
    """
    out = []
    for tag, (src, ascii_text) in sources.items():
        text = src.read_text()
        suffix = "".join(src.suffixes[-2:]) if src.name.endswith((".glove.csv", ".hand.csv",
                                                                   ".angles.csv")) else src.suffix
        for codec, name in (("utf-16", "UTF-16 LE"), ("utf-16-be", "UTF-16 BE")):
            folder = tmp / f"{tag}_{codec}"
            folder.mkdir()
            p = folder / f"{tag}_{codec}{suffix}" if src.name != "metadata.yaml" else \
                folder / "metadata.yaml"
            p.write_bytes(text.encode(codec))
            out.append((p, rf"got {name} text, not UTF-8"))
        if ascii_text is not None:
            assert ascii_text in text, (tag, ascii_text)
            p = tmp / f"{tag}_latin1{suffix}"
            p.write_bytes(text.replace(ascii_text, ascii_text + "\u00fc\u00e9", 1)
                          .encode("latin-1"))
            line = text[: text.index(ascii_text)].count("\n") + 1
            out.append((p, rf"(:line {line}: expected (UTF-8 text, got byte 0xfc|well-formed XML, "
                           rf"got not well-formed \(invalid token\))|text that is not UTF-8: "
                           rf"byte 0xfc on line {line})"))
    return out


def _text_sources(tmp: Path) -> dict[str, tuple[Path, str | None]]:
    """One valid file of each text recording format (their calibration files beside)."""
    d = tmp / "text_sources"
    d.mkdir()
    rng = np.random.default_rng(2)
    mrec = Recording(id="m", joint_names=MMM_ARM_JOINTS, time=np.arange(5) / 100,
                     values=rng.uniform(-1, 1, (5, 14)), meta={"subject": "s01", "task": "pour"})
    write_mmm(d / "legacy.xml", mrec)
    write_mmm_sensor_layout(d / "sensors.xml", mrec)
    synthetic_mvnx_v4(d / "capture.mvnx")
    synthetic_kinect_body(d / "body.csv")
    synthetic_kinect_hand(d / "g.hand.csv")
    g = Recording(id="g", joint_names=CYBERGLOVE_SENSORS, time=np.arange(5) / 100,
                  values=rng.integers(0, 255, (5, 22)).astype(float), units=Units.COUNTS,
                  meta={"subject": "s01", "task": "tripod"})
    write_two_point_cal(d / "s01.cal", np.tile([0.0, 50.0, 1.5, 200.0], (22, 1)))
    write_glove_csv(d / "g.glove.csv", g, "s01.cal")
    a = Recording(id="a", joint_names=CYBERGLOVE_SENSORS, time=np.arange(5) / 100,
                  values=rng.uniform(-1, 1, (5, 22)), meta={"subject": "s01", "task": "tripod"})
    write_angles_csv(d / "a.angles.csv", a)
    (d / "log.txt").write_text("\n".join(ltaquet_lines(8)) + "\n")
    write_raw_table(d / "raw.csv", n=6)
    write_posture_table(d / "posture.csv")
    bag = bag2(d / "bag", {"/glove/raw/joint_states": jointstate_messages(4)})
    return {
        "mmm": (d / "legacy.xml", 'name="s01'),
        "mmm_sensors": (d / "sensors.xml", "<Task>pour"),
        "mvnx": (d / "capture.mvnx", 'label="synthetic'),
        "kinect_body": (d / "body.csv", None),
        "kinect_hand": (d / "g.hand.csv", "# subject: s01"),
        "glove_csv": (d / "g.glove.csv", "# subject: s01"),
        "angles_csv": (d / "a.angles.csv", "# subject: s01"),
        "ltaquet_txt": (d / "log.txt", None),
        "raw_glove_table": (d / "raw.csv", None),
        "posture_table": (d / "posture.csv", "tripod"),
        "rosbag2_metadata": (bag / "metadata.yaml", None),
    }


def _garbage_cases(tmp: Path) -> list[tuple[Path, str]]:
    suffixes = sorted(recording_suffixes() | {".glove.csv", ".hand.csv", ".angles.csv"})
    out = []
    for k, suffix in enumerate(suffixes):
        p = tmp / f"garbage_{k}{suffix}"
        p.write_bytes(_garbage(2048 + 97 * k, k))
        out.append((p, r"got binary data \(byte 0x[0-9a-f]{2} at offset \d+\)"))
    return out


def mutations_readers(tmp_path: Path) -> list[tuple[Path, str, str]]:
    """Every case of this module: (path, regex, "recording")."""
    tmp = tmp_path / "readers"
    tmp.mkdir(parents=True, exist_ok=True)
    src = tmp / "sources"
    src.mkdir()
    synthetic_kinect_body(src / "body.csv")
    synthetic_mvnx_v4(src / "v4.mvnx")
    (src / "log.txt").write_text("\n".join(ltaquet_lines(12)) + "\n")
    named: list[Case] = []
    named += _kinect_body((src / "body.csv").read_text(), "body")
    named += _mvnx((src / "v4.mvnx").read_text(), "v4")
    named += _ltaquet((src / "log.txt").read_text(), "log")
    if REAL_KINECT.is_file():
        named += _kinect_body(REAL_KINECT.read_text(), "real_kinect")
    if REAL_MVNX.is_file():
        named += _mvnx(REAL_MVNX.read_text(), "real_mvnx")
    if REAL_LTAQUET.is_file():
        named += _ltaquet(REAL_LTAQUET.read_text(), "real_ltaquet")
    named += _angles_csv(src)
    named += _mmm(src)
    shutil.rmtree(src)
    out: list[tuple[Path, str, str]] = []
    for name, content, regex in named:
        p = tmp / name
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content)
        out.append((p, regex, "recording"))
    for sub, make in (("bags", _rosbags), ("raw", _raw_glove), ("mat", _truncated_mat),
                      ("posture", _posture), ("garbage", _garbage_cases)):
        d = tmp / sub
        d.mkdir()
        out += [(p, regex, "recording") for p, regex in make(d)]
    enc = tmp / "encodings"
    enc.mkdir()
    out += [(p, regex, "recording") for p, regex in _encodings(enc, _text_sources(enc))]
    return out
