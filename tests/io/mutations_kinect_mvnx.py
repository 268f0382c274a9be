"""Synthetic Kinect and MVNX fixtures, and broken files made by mutating them and the real ones.

:func:`mutations_kinect_mvnx` returns ``(path, regex, "recording")`` cases: each file must make
``read_any`` raise one clean line matching ``regex``.  The real Kinect and MVNX files of
``../shared/data/real`` are mutated when present; the synthetic fixtures always, so the list
is never empty.  The fixture builders are also used by ``test_kinect.py`` and ``test_mvnx.py``.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from synpipe.core.kinematics import matrix_from_quaternion, points_from_frame
from synpipe.io.kinect import (
    KINECT_V2_JOINTS,
    PANEL_LAYOUT_M,
    write_kinect_body_csv,
    write_kinect_hand_csv,
)
from synpipe.io.mvnx import MVNX_NAMESPACE, write_mvnx

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
REAL_KINECT = sorted((REAL / "kinect" / "labanotationsuite").glob("*.csv"))
REAL_MVNX = REAL / "mvnx" / "blender-mvnx-io_test_mocap.mvnx"

# --------------------------------------------------------------------------------------------
# Kinect fixtures


def kinect_body_arrays(n: int = 40, seed: int = 0) -> dict[str, np.ndarray]:
    """A standing body swinging its right forearm: time (s), positions (n, 25, 3), states."""
    rng = np.random.default_rng(seed)
    time = np.arange(n) / 30.0
    base = np.zeros((25, 3))
    idx = {j: k for k, j in enumerate(KINECT_V2_JOINTS)}
    # a coarse skeleton 2.5 m in front of the camera (x right, y up, z away), metres
    for name, xyz in {
        "SpineBase": (0, -0.35, 2.5), "SpineMid": (0, -0.05, 2.5), "Neck": (0, 0.25, 2.5),
        "Head": (0, 0.38, 2.5), "SpineShoulder": (0, 0.17, 2.5),
        "ShoulderLeft": (-0.18, 0.13, 2.5), "ElbowLeft": (-0.18, -0.15, 2.5),
        "WristLeft": (-0.18, -0.40, 2.5), "HandLeft": (-0.18, -0.47, 2.5),
        "HandTipLeft": (-0.18, -0.55, 2.5), "ThumbLeft": (-0.14, -0.50, 2.5),
        "ShoulderRight": (0.18, 0.13, 2.5), "ElbowRight": (0.18, -0.15, 2.5),
        "HipLeft": (-0.08, -0.36, 2.5), "KneeLeft": (-0.08, -0.70, 2.5),
        "AnkleLeft": (-0.08, -1.05, 2.5), "FootLeft": (-0.08, -1.10, 2.4),
        "HipRight": (0.08, -0.36, 2.5), "KneeRight": (0.08, -0.70, 2.5),
        "AnkleRight": (0.08, -1.05, 2.5), "FootRight": (0.08, -1.10, 2.4),
    }.items():
        base[idx[name]] = xyz
    pos = np.repeat(base[None], n, axis=0) + rng.normal(scale=0.002, size=(n, 25, 3))
    # right forearm: flexion angle theta(t) in the sagittal plane, 0.25 m forearm
    theta = np.linspace(0.2, 1.6, n)
    elbow = pos[:, idx["ElbowRight"]] = np.array([0.18, -0.15, 2.5])
    wrist = elbow + 0.25 * np.column_stack([np.zeros(n), -np.cos(theta), -np.sin(theta)])
    pos[:, idx["WristRight"]] = wrist
    pos[:, idx["ShoulderRight"]] = np.array([0.18, 0.13, 2.5])
    for name, off in (("HandRight", 0.07), ("HandTipRight", 0.15), ("ThumbRight", 0.10)):
        pos[:, idx[name]] = elbow + (0.25 + off) * np.column_stack(
            [np.zeros(n), -np.cos(theta), -np.sin(theta)])
    state = np.full((n, 25), 2, dtype=np.int8)
    state[5, idx["Head"]] = 1
    state[6, idx["HandTipLeft"]] = 0
    state[7, idx["WristLeft"]] = 0
    pos[6, idx["HandTipLeft"]] = np.nan
    pos[7, idx["WristLeft"]] = np.nan
    pos = np.round(pos, 5)
    return {"time": time, "positions": pos, "state": state, "theta_right": theta}


def synthetic_kinect_body(path: Path, n: int = 40, seed: int = 0) -> dict[str, np.ndarray]:
    """Write :func:`kinect_body_arrays` as a Kinect v2 body CSV at ``path``."""
    a = kinect_body_arrays(n, seed)
    write_kinect_body_csv(path, a["time"], a["positions"], a["state"],
                          first_timestamp=89810293609)
    return a


def random_rotation(rng: np.random.Generator, n: int) -> np.ndarray:
    """Uniformly random rotation matrices, shape (n, 3, 3)."""
    q = rng.normal(size=(n, 4))
    return matrix_from_quaternion(q / np.linalg.norm(q, axis=1, keepdims=True))


def kinect_hand_arrays(n: int = 30, seed: int = 0, noise: float = 0.0005
                       ) -> dict[str, np.ndarray]:
    """Palm poses, fingertips in the palm frame, and the camera-frame measurements."""
    rng = np.random.default_rng(seed)
    time = np.arange(n) / 30.0
    R = random_rotation(rng, n)
    p = rng.uniform([-0.2, -0.2, 0.4], [0.2, 0.2, 0.7], size=(n, 3))
    tips_palm = (np.array([[0.03, 0.07, -0.01], [0.09, 0.03, -0.01], [0.10, 0.0, -0.01],
                           [0.095, -0.02, -0.01], [0.08, -0.04, -0.01]])
                 + rng.normal(scale=0.01, size=(n, 5, 3)))
    layout = np.asarray(PANEL_LAYOUT_M)
    tips = points_from_frame(tips_palm, R, p)
    panel = points_from_frame(np.broadcast_to(layout, (n, 5, 3)), R, p)
    panel = panel + rng.normal(scale=noise, size=panel.shape)
    return {"time": time, "R": R, "p": p, "tips_palm": tips_palm, "tips": tips, "panel": panel}


def synthetic_kinect_hand(path: Path, n: int = 30, seed: int = 0) -> dict[str, np.ndarray]:
    """Write :func:`kinect_hand_arrays` as a synpipe Kinect hand CSV at ``path``."""
    a = kinect_hand_arrays(n, seed)
    write_kinect_hand_csv(path, a["time"], a["tips"], a["panel"], subject="s01", task="tripod",
                          extra={"object": "ball_40mm", "hand": "right", "rate_hz": 30})
    return a


# --------------------------------------------------------------------------------------------
# MVNX fixtures

SYN_SEGMENTS = ("Pelvis", "T8", "RightUpperArm", "RightForeArm", "RightHand", "LeftUpperArm",
                "LeftForeArm", "LeftHand")
SYN_JOINTS = ("jT9T8", "jRightShoulder", "jRightElbow", "jRightWrist", "jLeftShoulder",
              "jLeftElbow", "jLeftWrist")
SYN_JOINT_SEGMENTS = {"jT9T8": ("Pelvis", "T8"), "jRightShoulder": ("T8", "RightUpperArm"),
                      "jRightElbow": ("RightUpperArm", "RightForeArm"),
                      "jRightWrist": ("RightForeArm", "RightHand"),
                      "jLeftShoulder": ("T8", "LeftUpperArm"),
                      "jLeftElbow": ("LeftUpperArm", "LeftForeArm"),
                      "jLeftWrist": ("LeftForeArm", "LeftHand")}


def mvnx_arrays(n: int = 8, seed: int = 0) -> dict[str, np.ndarray]:
    """Frames of the 8-segment synthetic subject, rounded to the 6 decimals MVNX writes.

    ``angles_deg`` (n, 7, 3) joint angles in degrees; ``orientation`` (n, 8, 4) unit
    quaternions; ``position`` (n, 8, 3) with both arms flexed by ``elbow`` (n, 2) rad (left,
    right) between upper arm and forearm; ``time_ms`` at 60 Hz.
    """
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 8, 4))
    q /= np.linalg.norm(q, axis=2, keepdims=True)
    q[q[..., 0] < 0] *= -1
    pos = np.zeros((n, 8, 3))
    pos[:, 1] = (0, 0, 0.3)
    elbow = np.column_stack([np.linspace(0.1, 1.2, n), np.linspace(1.5, 0.3, n)])
    for side, k0, y in ((0, 5, 0.2), (1, 2, -0.2)):
        pos[:, k0] = (0, y, 0.45)  # shoulder
        pos[:, k0 + 1] = (0, y, 0.15)  # elbow: upper arm straight down
        th = elbow[:, side]
        pos[:, k0 + 2] = pos[:, k0 + 1] + 0.25 * np.column_stack(
            [np.sin(th), np.zeros(n), -np.cos(th)])
    angles = rng.uniform(-90, 90, size=(n, 7, 3))
    time_ms = np.rint(np.arange(n) * 1000 / 60).astype(int)
    return {"orientation": np.round(q, 6), "position": np.round(pos, 6),
            "angles_deg": np.round(angles, 6), "time_ms": time_ms, "elbow": elbow}


def synthetic_mvnx_v4(path: Path, n: int = 8, seed: int = 0) -> dict[str, np.ndarray]:
    """The synthetic subject written by :func:`synpipe.io.mvnx.write_mvnx` (version 4)."""
    a = mvnx_arrays(n, seed)
    ident = np.tile([1.0, 0, 0, 0], (8, 1))
    write_mvnx(path, time=a["time_ms"] / 1000.0, joint_angles=np.deg2rad(a["angles_deg"]),
               segment_orientation=a["orientation"], segment_position=a["position"],
               segment_names=SYN_SEGMENTS, joint_labels=SYN_JOINTS, rate_hz=60,
               joint_segments=SYN_JOINT_SEGMENTS,
               calibration={"identity": (ident, a["position"][0]),
                            "tpose": (a["orientation"][0], a["position"][0]),
                            "tpose-isb": (a["orientation"][0], a["position"][0])},
               start_ms=1542082631842, subject="synthetic")
    return a


def _f(x: np.ndarray) -> str:
    return " ".join(f"{v:.6f}" for v in np.ravel(x))


def mvnx_v3_text(n: int = 8, seed: int = 0) -> str:
    """The synthetic subject as an MVNX version 3 file, per the MVN User Manual (MV0319P).

    What differs from version 4: ``version="3"``; ``<subject>`` without ``configuration``,
    ``userScenario`` and ``torsoColor``; ``<segmentScale>`` and ``<pos_s>`` in the segments;
    calibration frames ``identity``/``tpose``/``npose`` with negative ``index``; sensor data as
    ``sensorAcceleration`` and ``sensorAngularVelocity``.  Same namespace.
    """
    a = mvnx_arrays(n, seed)
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>\n',
        '<!DOCTYPE mvnx SYSTEM "http://www.xsens.com/mvn/mvnx/schema.dtd">\n',
        f'<mvnx xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xmlns="{MVNX_NAMESPACE}" '
        f'xsi:schemaLocation="{MVNX_NAMESPACE} {MVNX_NAMESPACE}/schema.xsd" version="3">\n',
        '<mvn version="3.5.3" build="Version 3.5.3. Build 1234."/>\n<comment></comment>\n',
        '<subject label="Suit 00130268" frameRate="60" segmentCount="8" recDate="13 November '
        '2012" originalFilename="C:\\data\\session-001.mvn">\n<comment></comment>\n<segments>\n',
    ]
    for k, s in enumerate(SYN_SEGMENTS):
        out.append(f'<segment label="{s}" id="{k + 1}">\n<segmentScale>\n'
                   '<offset>0 0 0</offset>\n<rotation>1 0 0 0 1 0 0 0 1</rotation>\n'
                   '</segmentScale>\n<points>\n'
                   f'<point label="p{s}Origin">\n<pos_s>0.000000 0.000000 0.000000</pos_s>\n'
                   '</point>\n</points>\n</segment>\n')
    out.append("</segments>\n<sensors>\n")
    out.extend(f'<sensor label="{s}"/>\n' for s in SYN_SEGMENTS)
    out.append("</sensors>\n<joints>\n")
    for j in SYN_JOINTS:
        par, chi = SYN_JOINT_SEGMENTS[j]
        out.append(f'<joint label="{j}">\n<connector1>{par}/{j}</connector1>\n'
                   f"<connector2>{chi}/{j}</connector2>\n</joint>\n")
    out.append('</joints>\n<frames segmentCount="8" sensorCount="8" jointCount="7">\n')
    ident = np.tile([1.0, 0, 0, 0], (8, 1))
    for kind, idx, q in (("identity", -3, ident), ("tpose", -2, a["orientation"][0]),
                         ("npose", -1, a["orientation"][0])):
        out.append(f'<frame time="0" index="{idx}" tc="00:00:00:00" ms="0" type="{kind}">\n'
                   f"<orientation>{_f(q)}</orientation>\n"
                   f"<position>{_f(a['position'][0])}</position>\n</frame>\n")
    for i in range(n):
        out.append(
            f'<frame time="{a["time_ms"][i]}" index="{i}" tc="10:00:00:{i:02d}" '
            f'ms="{1352800000000 + a["time_ms"][i]}" type="normal">\n'
            f"<orientation>{_f(a['orientation'][i])}</orientation>\n"
            f"<position>{_f(a['position'][i])}</position>\n"
            f"<velocity>{_f(np.zeros(24))}</velocity>\n"
            f"<sensorAcceleration>{_f(np.zeros(24))}</sensorAcceleration>\n"
            f"<sensorAngularVelocity>{_f(np.zeros(24))}</sensorAngularVelocity>\n"
            f"<jointAngle>{_f(a['angles_deg'][i])}</jointAngle>\n"
            f"<jointAngleXZY>{_f(a['angles_deg'][i][:, ::-1])}</jointAngleXZY>\n"
            "</frame>\n")
    out.append('</frames>\n</subject>\n<securityCode code="12345678"/>\n</mvnx>\n')
    return "".join(out)


def synthetic_mvnx_v3(path: Path, n: int = 8, seed: int = 0) -> dict[str, np.ndarray]:
    path.write_text(mvnx_v3_text(n, seed))
    return mvnx_arrays(n, seed)


# --------------------------------------------------------------------------------------------
# Mutations

Case = tuple[str, str | bytes, str]


def _kinect_body_cases(src: Path, tag: str) -> list[Case]:
    text = src.read_text()
    lines = text.splitlines()
    cases: list[Case] = []

    def with_line(k: int, line: str) -> str:  # k 0-based
        return "\n".join(lines[:k] + [line] + lines[k + 1:]) + "\n"

    def fields(k: int) -> list[str]:
        return lines[k].rstrip(",").split(",")

    def join(f: list[str]) -> str:
        return ",".join(f) + ","

    last = len(lines) - 1
    for k in (0, 9, last):
        f = fields(k)
        n = k + 1
        cases += [
            (f"drop_value_{k}", with_line(k, join(f[:-1])), rf"line {n}: expected 101 "),
            (f"extra_value_{k}", with_line(k, join([*f, "1.0"])), rf"line {n}: expected 101 "),
            (f"nan_tracked_{k}", with_line(k, join([f[0], "nan", *f[2:]])),
             rf"line {n}: expected a finite x for SpineBase \((tracked|inferred)\)"),
            (f"word_value_{k}", with_line(k, join([*f[:6], "abc", *f[7:]])),
             rf"line {n}: expected a number as y of SpineMid"),
            (f"state_3_{k}", with_line(k, join([*f[:12], "3", *f[13:]])),
             rf"line {n}: expected a tracking state 0, 1 or 2 for Neck"),
        ]
    f = fields(4)
    cases += [
        ("float_stamp", with_line(4, join([f[0] + ".5", *f[1:]])),
         r"line 5: expected an integer time stamp"),
        ("word_stamp", with_line(4, join(["t0", *f[1:]])), r"line 5: expected an integer"),
        ("underscore_value", with_line(4, join([*f[:2], "1_0", *f[3:]])),
         r"line 5: expected a number as y of SpineBase, got '1_0'"),
        ("empty_value", with_line(4, join([*f[:3], "", *f[4:]])),
         r"line 5: expected a number as z of SpineBase"),
        ("swap_x_state", with_line(4, join([f[0], f[4], f[2], f[3], f[1], *f[5:]])),
         r"line 5: expected a tracking state"),
        ("inf_state", with_line(4, join([*f[:4], "inf", *f[5:]])),
         r"line 5: expected a tracking state"),
        ("time_backwards", with_line(4, join([fields(2)[0], *f[1:]])),
         r"line 5: expected increasing time stamps"),
        ("duplicate_line", "\n".join(lines[:5] + lines[4:]) + "\n",
         r"line 6: expected increasing time stamps"),
        ("swapped_lines", "\n".join(lines[:3] + [lines[4], lines[3]] + lines[5:]) + "\n",
         r"line 5: expected increasing time stamps"),
        ("empty_line", "\n".join(lines[:6] + [""] + lines[6:]) + "\n",
         r"line 7: expected a Kinect v2 body frame, got an empty line"),
        ("truncated", text[: len(text) - len(lines[-1]) // 2 - 1],
         rf"line {last + 1}: expected 101 "),
        ("header_line_only", text[: len(lines[0]) // 3],
         r"expected a recording in a format synpipe reads \(.*\), got what looks like a damaged "
         r"kinect_body file, first line '\d+,.*\.\.\.'$"),
    ]
    raw = text.encode()
    cut = raw.index(b"\n", 2000) + 5
    line = raw[:cut].count(b"\n") + 1
    cases.append(("latin1", raw[:cut] + b"\xe9" + raw[cut:], rf"line {line}: expected UTF-8"))
    return [(f"{tag}_{name}.csv", content, regex) for name, content, regex in cases]


def _kinect_hand_cases(src: Path) -> list[Case]:
    text = src.read_text()
    lines = text.splitlines()
    h = next(i for i, ln in enumerate(lines) if ln.startswith("time_s"))
    body = lines[h + 1:]
    cases: list[Case] = []

    def with_row(i: int, row: str) -> str:
        return "\n".join(lines[: h + 1 + i] + [row] + lines[h + 2 + i:]) + "\n"

    def without(prefix: str) -> str:
        return "\n".join(ln for ln in lines if not ln.startswith(prefix)) + "\n"

    def header(extra: str) -> str:
        return "\n".join(lines[:h] + [extra] + lines[h:]) + "\n"

    r = body[3].split(",")
    ln = h + 5  # 1-based line of body[3]
    swapped = [*r[:16], *r[19:22], *r[16:19], *r[22:]]
    far = [*r[:16]] + [f"{float(v) + 0.05:.6f}" for v in r[16:19]] + r[19:]
    cases += [
        ("version_2", "\n".join(["# synpipe-kinect-hand 2"] + lines[1:]) + "\n",
         r"line 1: expected format version 1"),
        ("no_subject", without("# subject"), r"expected a header line '# subject: \.\.\.'"),
        ("no_task", without("# task"), r"expected a header line '# task: \.\.\.'"),
        ("unknown_key", header("# colour: red"), r"expected a header key among"),
        ("duplicate_key", header("# subject: s02"), r"expected header key 'subject' once"),
        ("bad_header_line", header("# just a comment"), r"expected a header line '# key: value'"),
        ("bad_rate", "\n".join(ln if not ln.startswith("# rate_hz") else "# rate_hz: fast"
                               for ln in lines) + "\n", r"expected a positive number for rate_hz"),
        ("bad_repetition", header("# repetition: 1.5"), r"expected an integer for repetition"),
        ("layout_4_points", header("# panel_layout_m: 0 0 0; 1 0 0; 0 1 0; 0 0 1"),
         r"expected a panel layout of shape \(5, 3\)"),
        ("layout_collinear", header("# panel_layout_m: 0 0 0; 0.01 0 0; 0.02 0 0; 0.03 0 0; "
                                    "0.04 0 0"), r"not all on one line"),
        ("layout_words", header("# panel_layout_m: a b c; 1 2"), r"expected panel_layout_m"),
        ("bad_column", "\n".join(lines[:h] + [lines[h].replace("thumb_x", "thumb_q")] + body)
         + "\n", r"expected column 2 to be 'thumb_x', got 'thumb_q'"),
        ("missing_column", "\n".join(lines[:h] + [lines[h].rsplit(",", 1)[0]] + body) + "\n",
         r"expected 31 columns"),
        ("no_rows", "\n".join(lines[: h + 1]) + "\n", r"expected at least one data row"),
        ("no_column_header", "\n".join(lines[:h]) + "\n", r"expected the column header"),
        ("drop_value", with_row(3, ",".join(r[:-1])), rf"line {ln}: expected 31 comma"),
        ("nan_value", with_row(3, ",".join([*r[:5], "nan", *r[6:]])),
         rf"line {ln}: expected a finite position in m for index_y"),
        ("word_time", with_row(3, ",".join(["soon", *r[1:]])), rf"line {ln}: expected a time"),
        ("underscore", with_row(3, ",".join([*r[:2], "1_0", *r[3:]])),
         rf"line {ln}: expected a finite position in m for thumb_y, got '1_0'"),
        ("time_backwards", with_row(3, ",".join([body[1].split(",")[0], *r[1:]])),
         rf"line {ln}: expected increasing time stamps"),
        ("swapped_markers", with_row(3, ",".join(swapped)),
         rf"line {ln}: expected the 5 panel markers to fit"),
        ("moved_marker", with_row(3, ",".join(far)),
         rf"line {ln}: expected the 5 panel markers to fit"),
        ("empty_row", "\n".join(lines[: h + 3] + [""] + lines[h + 3:]) + "\n",
         rf"line {h + 4}: expected a data row, got an empty line"),
        ("truncated", text[: len(text) - len(body[-1]) // 2 - 1],
         rf"line {len(lines)}: expected 31 comma"),
    ]
    return [(f"hand_{name}.hand.csv", content, regex) for name, content, regex in cases]


def _frame_spans(text: str, kind: str = "normal") -> list[tuple[int, int]]:
    """(start, end) of each ``<frame ... type="kind">...</frame>`` in ``text``."""
    spans = []
    for m in re.finditer(r'<frame [^>]*type="([^"]*)"[^>]*>', text):
        if m.group(1) == kind:
            spans.append((m.start(), text.index("</frame>", m.end()) + len("</frame>")))
    return spans


def _in_frame(text: str, k: int, old: str, new: str, kind: str = "normal") -> str:
    s, e = _frame_spans(text, kind)[k]
    frame = text[s:e]
    if old not in frame:
        raise ValueError(f"{old!r} not in frame {k}")
    return text[:s] + frame.replace(old, new, 1) + text[e:]


def _element(text: str, k: int, tag: str, kind: str = "normal") -> str:
    s, e = _frame_spans(text, kind)[k]
    m = re.search(rf"<{tag}>([^<]*)</{tag}>", text[s:e])
    if m is None:
        raise ValueError(f"no <{tag}> in frame {k}")
    return m.group(1)


def _with_values(text: str, k: int, tag: str, values: list[str], kind: str = "normal") -> str:
    old = f"<{tag}>{_element(text, k, tag, kind)}</{tag}>"
    return _in_frame(text, k, old, f"<{tag}>{' '.join(values)}</{tag}>", kind)


def _mvnx_cases(src: Path, tag: str) -> list[Case]:
    text = src.read_text()
    normal = _frame_spans(text)
    n = len(normal)
    cal_kind = "tpose"
    cal_line = text[: _frame_spans(text, cal_kind)[0][0]].count("\n") + 1
    cases: list[Case] = []
    for k in (0, n // 2, n - 1):
        o = _element(text, k, "orientation").split()
        p = _element(text, k, "position").split()
        a = _element(text, k, "jointAngle").split()
        n_seg, n_j = len(o) // 4, len(a) // 3
        q_big = [f"{float(v) * 1.1:.6f}" for v in o[:4]] + o[4:]
        cases += [
            (f"orient_short_{k}", _with_values(text, k, "orientation", o[:-1]),
             rf"frame {k}: expected {4 * n_seg} values in <orientation> \({n_seg} segments x 4\)"
             rf", got {4 * n_seg - 1}"),
            (f"angle_short_{k}", _with_values(text, k, "jointAngle", a[:-1]),
             rf"frame {k}: expected {3 * n_j} values in <jointAngle>"),
            (f"position_long_{k}", _with_values(text, k, "position", [*p, "0.1"]),
             rf"frame {k}: expected {3 * n_seg} values in <position>"),
            (f"angle_nan_{k}", _with_values(text, k, "jointAngle", ["nan", *a[1:]]),
             rf"frame {k}: expected finite values in <jointAngle>, got nan as value 1 \(\w+\.x\)"),
            (f"position_word_{k}", _with_values(text, k, "position", [*p[:4], "x1", *p[5:]]),
             rf"frame {k}: expected a number as value 5 of <position>, got 'x1'"),
            (f"quat_norm_{k}", _with_values(text, k, "orientation", q_big),
             rf"frame {k}: expected a unit quaternion .* for segment Pelvis in <orientation>, "
             r"got norm 1\.1"),
        ]
    o = _element(text, 2, "orientation").split()
    last_seg = "LeftToe" if tag == "real" else "LeftHand"
    cases += [
        ("quat_last_segment", _with_values(text, 2, "orientation",
                                           [*o[:-4], "0.5", "0.5", "0.5", "0.6"]),
         rf"frame 2: expected a unit quaternion .* for segment {last_seg} in <orientation>"),
        ("quat_zero", _with_values(text, 2, "orientation", ["0", "0", "0", "0", *o[4:]]),
         r"frame 2: expected a unit quaternion .* got norm 0"),
        ("quat_underscore", _with_values(text, 2, "orientation", ["1_0", *o[1:]]),
         r"frame 2: expected a number as value 1 of <orientation>, got '1_0'"),
        ("cal_quat_norm", _with_values(text, 0, "orientation", ["2", *o[1:]], cal_kind),
         rf"line {cal_line}: expected a unit quaternion"),
        ("cal_position_inf", _with_values(text, 0, "position",
                                          ["inf", *_element(text, 0, "position", cal_kind)
                                           .split()[1:]], cal_kind),
         rf"line {cal_line}: expected finite values in <position>"),
        ("cal_duplicate", text.replace(f'type="{cal_kind}"', 'type="identity"', 1),
         r"line \d+: expected one calibration frame of type 'identity', got a second"),
    ]
    # time order
    t1 = re.search(r'time="(\d+)"', text[normal[1][0]:]).group(1)  # type: ignore[union-attr]
    t3 = re.search(r'time="(\d+)"', text[normal[3][0]:]).group(1)  # type: ignore[union-attr]
    s3, e3 = normal[3]
    s4, e4 = normal[4]
    cases += [
        ("time_repeated", _in_frame(text, 3, f'time="{t3}"', f'time="{t1}"'),
         r"frame 3: expected increasing time stamps"),
        ("frames_swapped", text[:s3] + text[s4:e4] + text[e3:s4] + text[s3:e3] + text[e4:],
         r"frame 4: expected increasing time stamps"),
        ("time_word", _in_frame(text, 3, f'time="{t3}"', 'time="soon"'),
         r"frame 3: expected a time in ms, got 'soon'"),
        ("time_missing", _in_frame(text, 3, f'time="{t3}"', ""),
         r"frame 3: expected a time in ms, got none"),
        ("ms_word", re.sub(r'(<frame [^>]*?)ms="(\d+)"([^>]*type="normal")', r'\1ms="x\2"\3',
                           text, count=1), r"frame 0: expected an integer ms"),
        ("type_unknown", _in_frame(text, 5, 'type="normal"', 'type="weird"'),
         r"line \d+: expected a frame type among normal, identity, tpose, tpose-isb, npose, "
         r"got 'weird'"),
        ("no_joint_angle", _drop_element(text, 5, "jointAngle"),
         r"frame 5: expected one <jointAngle> in each normal frame, got none"),
        ("no_orientation", _drop_element(text, 1, "orientation"),
         r"frame 1: expected one <orientation> in each normal frame, got none"),
        ("two_positions", _in_frame(text, 2, "<position>", "<position>0 0 0</position><position>"),
         r"line \d+: expected one <position> per frame, got a second"),
    ]
    # header and structure
    first = text.index("<frame ")
    frames_end = text.index("</frames>")
    seg_count = re.search(r'<frames segmentCount="(\d+)"', text).group(1)  # type: ignore[union-attr]
    cases += [
        ("truncated_half", text[: len(text) // 2], r"line \d+: expected well-formed XML"),
        ("truncated_end", text[: len(text) - 20], r"line \d+: expected well-formed XML"),
        ("truncated_mid_number", text[: normal[-1][0] + 300],
         r"line \d+: expected well-formed XML"),
        ("unclosed_tag", text.replace("</position>", "</positio>", 1),
         r"line \d+: expected well-formed XML, got mismatched tag"),
        ("namespace_v3_typo", text.replace(MVNX_NAMESPACE, MVNX_NAMESPACE + "3"),
         r"line \d+: expected the MVNX namespace http://www\.xsens\.com/mvn/mvnx on <mvnx>, "
         r"got http://www\.xsens\.com/mvn/mvnx3"),
        ("no_namespace", re.sub(r'\sxmlns="[^"]*"', "", text, count=1),
         r"line \d+: expected the MVNX namespace .* got none"),
        ("version_2", re.sub(r'(<mvnx [^>]*)version="\d"', r'\1version="2"', text, count=1),
         r"line \d+: expected MVNX version 3 or 4, got '2'"),
        ("version_5", re.sub(r'(<mvnx [^>]*)version="\d"', r'\1version="5"', text, count=1),
         r"expected MVNX version 3 or 4, got '5'"),
        ("version_missing", re.sub(r'(<mvnx [^>]*)version="\d"', r"\1", text, count=1),
         r"expected MVNX version 3 or 4, got none"),
        ("segment_count", text.replace(f'<frames segmentCount="{seg_count}"',
                                       f'<frames segmentCount="{int(seg_count) + 1}"'),
         rf'expected segmentCount="{seg_count}" in <frames>'),
        ("joint_count", re.sub(r'jointCount="(\d+)"', 'jointCount="3"', text, count=1),
         r'expected jointCount="\d+" in <frames>'),
        ("subject_segment_count", re.sub(r'(<subject [^>]*)segmentCount="\d+"',
                                         r'\1segmentCount="99"', text, count=1),
         r'line \d+: expected segmentCount="\d+" in <subject>'),
        ("no_normal_frames", text[:first] + "".join(
            text[s:e] + "\n" for kind in CAL_KINDS for s, e in _frame_spans(text, kind))
         + text[frames_end:], r"expected at least one frame of type 'normal', got none"),
        ("two_subjects", text.replace("</subject>", "</subject><subject label='b' "
                                      "frameRate='60'></subject>"),
         r"line \d+: expected one <subject> per file, got a second"),
        ("frame_rate_word", re.sub(r'frameRate="\d+"', 'frameRate="fast"', text, count=1),
         r"line \d+: expected a positive frameRate in <subject>, got 'fast'"),
        ("duplicate_segment", re.sub(r'<segment label="(\w+)" id="2"', r'<segment label="Pelvis" '
                                     r'id="2"', text, count=1),
         r"line \d+: expected a unique segment label, got 'Pelvis'"),
        ("foreign_element", text.replace("<jointAngle>", '<x:extra xmlns:x="urn:other"/>'
                                         "<jointAngle>", 1),
         r"line \d+: expected elements in the MVNX namespace .* got <extra> in urn:other"),
        ("no_joints", re.sub(r"<joints>.*</joints>", "", text, count=1, flags=re.DOTALL),
         r"line \d+: expected <joints> before <frames>"),
        ("empty", "", r"expected a recording in a format synpipe reads \(.*\), got an empty file$"),
    ]
    return [(f"{tag}_{name}.mvnx", content, regex) for name, content, regex in cases]


CAL_KINDS = ("identity", "tpose", "tpose-isb", "npose")


def _drop_element(text: str, k: int, tag: str) -> str:
    s, e = _frame_spans(text)[k]
    frame = re.sub(rf"<{tag}>[^<]*</{tag}>\s*", "", text[s:e], count=1)
    return text[:s] + frame + text[e:]


def mutations_kinect_mvnx(tmp_path: Path) -> list[tuple[Path, str, str]]:
    """Broken Kinect body, Kinect hand and MVNX files: (path, regex of the error, "recording")."""
    src = tmp_path / "sources"
    src.mkdir(parents=True, exist_ok=True)
    synthetic_kinect_body(src / "body.csv")
    synthetic_kinect_hand(src / "hand.hand.csv")
    synthetic_mvnx_v3(src / "v3.mvnx", n=8)
    synthetic_mvnx_v4(src / "v4.mvnx", n=8)
    cases = _kinect_body_cases(src / "body.csv", "body")
    cases += _kinect_hand_cases(src / "hand.hand.csv")
    cases += _mvnx_cases(src / "v3.mvnx", "v3")
    cases += _mvnx_cases(src / "v4.mvnx", "v4")
    if REAL_KINECT:
        cases += _kinect_body_cases(REAL_KINECT[0], "real_kinect")
    if REAL_MVNX.is_file():
        cases += _mvnx_cases(REAL_MVNX, "real")
    out_dir = tmp_path / "mutations_kinect_mvnx"
    out_dir.mkdir(parents=True, exist_ok=True)
    out = []
    for name, content, regex in cases:
        p = out_dir / name
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content)
        out.append((p, regex, "recording"))
    return out
