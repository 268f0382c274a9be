"""Broken CyberGlove logs and calibration files, made by mutating fixtures and real files.

Also the synthetic fixture writers the CyberGlove tests use (there is no real Ninapro
file, raw CSV or Shadow file one may edit).  Real files are read from
``../shared/data/real/cyberglove`` when present and only copied into ``tmp_path``.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.joints import CYBERGLOVE_SENSORS

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real" / "cyberglove"
N_SENSORS = len(CYBERGLOVE_SENSORS)


# ------------------------------------------------------------------ fixture writers


def ltaquet_lines(n: int = 40, seed: int = 0, start: dt.datetime | None = None) -> list[str]:
    """An ltaquet log: 23 angles in rad, 62.5 Hz-ish steps (15/16 ms), across a minute."""
    rng = np.random.default_rng(seed)
    t = start or dt.datetime(2014, 11, 28, 8, 59, 59, 500000)
    lines = []
    for i in range(n):
        stamp = t + dt.timedelta(milliseconds=16 * i - (i // 2))
        sec = stamp.second + stamp.microsecond / 1e6
        angles = " ".join(f"{a: .5f}" for a in rng.uniform(-1.5, 1.0, 23))
        lines.append(f"{stamp:%Y %m %d %H %M} {sec:08.5f} {int(i > 3)} {angles} ")
    return lines


def write_ltaquet(path: Path, n: int = 40, seed: int = 0, eol: str = "\n") -> Path:
    path.write_text(eol.join(ltaquet_lines(n, seed)) + eol, newline="")
    return path


def ninapro_fields(n: int = 60, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    stim = np.zeros((n, 1))
    stim[10:25] = 3
    stim[40:50] = 4
    re = stim.copy()
    re[10:12] = 0  # restimulus: refined a posteriori
    return {"glove": rng.uniform(0, 255, (n, N_SENSORS)), "emg": rng.normal(size=(n, 10)),
            "subject": np.array([[7]]), "exercise": np.array([[2]]), "stimulus": stim,
            "restimulus": re, "repetition": (stim > 0).astype(float),
            "rerepetition": (re > 0).astype(float)}


def write_ninapro(path: Path, fields: Mapping[str, Any] | None = None, **kw: int) -> Path:
    from scipy.io import savemat

    savemat(str(path), fields if fields is not None else ninapro_fields(**kw))
    return path


def write_raw_table(path: Path, n: int = 30, delim: str = ",", eol: str = "\n",
                    time: str | None = "time_s", names: list[str] | None = None,
                    seed: int = 0) -> Path:
    rng = np.random.default_rng(seed)
    names = list(CYBERGLOVE_SENSORS) if names is None else names
    header = ([time] if time else []) + names
    rows = []
    for i in range(n):
        vals = [str(int(v)) for v in rng.integers(0, 256, len(names))]
        rows.append(delim.join(([f"{i * 0.01:.3f}"] if time else []) + vals))
    path.write_text(eol.join([delim.join(header), *rows]) + eol, newline="")
    return path


def shadow_points(seed: int = 0) -> dict[str, list[list[float]]]:
    rng = np.random.default_rng(seed)
    out = {}
    for s in CYBERGLOVE_SENSORS:
        lo = float(np.round(rng.uniform(0.05, 0.4), 6))
        hi = float(np.round(rng.uniform(0.5, 0.95), 6))
        out[s] = [[lo, 0.0], [hi, 90.0]]
    out["WristPitch"] = [[0.6, -30.0], [0.66, 0.0], [0.75, 40.0]]
    return out


def shadow_xml(points: dict[str, list[list[float]]] | None = None) -> str:
    pts = shadow_points() if points is None else points
    parts = ['<?xml version="1.0" ?>', "<Cyberglove_calibration>"]
    for name, knots in pts.items():
        parts.append(f'<Joint name="G_{name}">')
        parts += [f'<calib raw_value="{r}" calibrated_value="{a}"/>' for r, a in knots]
        parts.append("</Joint>")
    parts.append("</Cyberglove_calibration>")
    return "\n".join(parts) + "\n"


def shadow_yaml(points: dict[str, list[list[float]]] | None = None) -> str:
    pts = shadow_points() if points is None else points
    body = [f'["G_{name}", [{",".join(f"[{r},{a}]" for r, a in knots)}]],'
            for name, knots in pts.items()]
    return '{"cyberglove_calibration":  [\n\n' + "\n\n".join(body) + "\n\n]}\n"


def gains_offsets(n: int = 24, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    g = rng.uniform(0.005, 0.02, (n, 1))
    o = np.round(rng.uniform(60, 160, (n, 1)) / 0.85) * 0.85
    return {"gains": g, "offsets": o}


def write_cal_mat(path: Path, fields: Mapping[str, Any] | None = None) -> Path:
    from scipy.io import savemat

    savemat(str(path), fields if fields is not None else gains_offsets())
    return path


def raw_mat_fields(n: int = 50, k: int = 22, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {"rawData": rng.integers(4, 4081, (n, k)).astype(np.int16),
            "angles": rng.uniform(-1, 1, (n, k))}


# ----------------------------------------------------------------- the mutations


def mutations_cyberglove(tmp_path: Path) -> list[tuple[Path, str, str]]:
    """(path, regex the one-line error must match, "recording" | "calibration")."""
    out: list[tuple[Path, str, str]] = []
    d = tmp_path / "cyberglove_mutations"
    d.mkdir(parents=True, exist_ok=True)

    def text(name: str, content: str, regex: str, kind: str = "recording") -> Path:
        p = d / name
        p.write_text(content, newline="")
        out.append((p, regex, kind))
        return p

    def mat(name: str, fields: Mapping[str, Any], regex: str, kind: str = "recording") -> None:
        from scipy.io import savemat

        p = d / name
        savemat(str(p), fields)
        out.append((p, regex, kind))

    def raw_bytes(name: str, data: bytes, regex: str, kind: str = "recording") -> None:
        p = d / name
        p.write_bytes(data)
        out.append((p, regex, kind))

    # --- ltaquet angle logs (synthetic) -------------------------------------------
    lines = ltaquet_lines(40)

    def log(ls: list[str], eol: str = "\n") -> str:
        return eol.join(ls) + eol

    def field(i: int, j: int, value: str) -> list[str]:
        new = list(lines)
        f = new[i].split()
        f[j] = value
        new[i] = " ".join(f)
        return new

    text("lt_truncated.txt", log(lines)[: -len(lines[-1]) // 2], r"line 40: expected 30 values")
    text("lt_drop_value.txt", log([*lines[:4], lines[4].rsplit(" ", 2)[0], *lines[5:]]),
         r"line 5: expected 30 values")
    text("lt_extra_value.txt", log([*lines[:2], lines[2] + " 0.1", *lines[3:]]),
         r"line 3: expected 30 values")
    text("lt_nan.txt", log(field(3, 12, "nan")), r"line 4: expected a finite number as angle")
    text("lt_inf.txt", log(field(6, 29, "-inf")), r"line 7: expected a finite number as angle W-AA")
    text("lt_word.txt", log(field(8, 9, "abc")), r"line 9: expected a finite number as angle")
    text("lt_float_month.txt", log(field(1, 1, "11.5")), r"line 2: expected an integer as month")
    text("lt_month_13.txt", log(field(2, 1, "13")), r"line 3: expected a valid date")
    text("lt_day_31_nov.txt", log(field(2, 2, "31")), r"line 3: expected a valid date")
    text("lt_seconds_75.txt", log(field(5, 5, "75.000")), r"line 6: expected seconds in 0\.\.61")
    text("lt_swapped.txt", log([*lines[:10], lines[11], lines[10], *lines[12:]]),
         r"line 12: expected increasing time")
    text("lt_duplicate_row.txt", log([*lines[:7], lines[6], *lines[7:]]),
         r"line 8: expected increasing time")
    text("lt_switch_2.txt", log(field(9, 6, "2")), r"line 10: expected switch 0 or 1, got 2")
    text("lt_switch_float.txt", log(field(9, 6, "0.5")), r"line 10: expected an integer as switch")
    text("lt_degrees.txt", log(field(11, 10, "57.29578")), r"line 12: expected joint angles in rad.*deg")
    text("lt_blank_line.txt", log([*lines[:15], "", *lines[15:]]),
         r"line 16: expected a sample, got an empty line")
    text("lt_crlf_drop.txt", log([*lines[:20], lines[20].rsplit(" ", 3)[0], *lines[21:]], "\r\n"),
         r"line 21: expected 30 values")
    text("lt_cr_nan.txt", log(field(30, 20, "NaN"), "\r"), r"line 31: expected a finite number")
    text("lt_tabs_word.txt", log(field(0, 7, "x")).replace(" ", "\t"),
         r"line 1: expected a finite number as angle T-TMCJ")
    text("lt_empty.txt", "", r"expected a recording in a format synpipe reads .*, got an "
                            r"empty file$")

    # interval annotations beside a valid log
    def annotated(name: str, annot: str, regex: str) -> None:
        p = d / f"{name}.txt"
        p.write_text(log(lines))
        (d / f"{name}_annot-.txt").write_text(annot)
        out.append((p, regex, "recording"))

    hdr = "# interval   annotation\n"
    annotated("ann_overlap", hdr + "   1 10 .rest\n  10 20 reach\n",
              r"_annot-\.txt:line 3: expected intervals in order without overlap")
    annotated("ann_beyond", hdr + "   1 10 .rest\n  11 45 reach\n",
              r"_annot-\.txt:line 3: expected frames within the 40 frames")
    annotated("ann_bad_line", hdr + "   1 10 .rest\n  x y z\n",
              r"_annot-\.txt:line 3: expected '<first frame> <last frame> <label>'")
    annotated("ann_no_label", hdr + "   1 10\n", r"_annot-\.txt:line 2: expected '<first frame>")
    annotated("ann_empty", hdr, r"_annot-\.txt:line 2: expected at least one interval")
    annotated("ann_reversed", hdr + "   9 3 .rest\n",
              r"_annot-\.txt:line 2: expected 1 <= first frame <= last frame")
    annotated("ann_zero", hdr + "   0 3 .rest\n", r"_annot-\.txt:line 2: expected 1 <= first")

    # --- Ninapro .mat (synthetic) --------------------------------------------------
    base = ninapro_fields(60)
    no_glove = {k: v for k, v in base.items() if k != "glove"}
    mat("nina_no_glove.mat", no_glove, r"expected a field 'glove', got fields")
    mat("nina_glove_18.mat", {**base, "glove": base["glove"][:, :18]},
        r"expected glove of shape \(n_frames, 22\).*\(60, 18\)")
    mat("nina_glove_1d.mat", {**base, "glove": base["glove"][:, 0]},
        r"expected glove of shape \(n_frames, 22\)")
    g = base["glove"].copy()
    g[7, 3] = np.nan
    mat("nina_glove_nan.mat", {**base, "glove": g},
        r"frame 7: expected a finite value in glove for ThumbAb, got nan")
    g = base["glove"].copy()
    g[59, 21] = np.inf
    mat("nina_glove_inf.mat", {**base, "glove": g}, r"frame 59: expected a finite value in glove")
    mat("nina_glove_text.mat", {**base, "glove": "not numbers"}, r"expected glove of shape")
    mat("nina_glove_empty.mat", {**base, "glove": np.zeros((0, 22))}, r"expected glove of shape")
    mat("nina_stimulus_short.mat", {**base, "stimulus": base["stimulus"][:50]},
        r"expected stimulus of shape \(60, 1\)")
    r = base["restimulus"].copy()
    r[5] = 1.5
    mat("nina_restimulus_float.mat", {**base, "restimulus": r},
        r"frame 5: expected an integer restimulus")
    mat("nina_subject_vector.mat", {**base, "subject": np.array([1, 2])},
        r"expected subject as one finite number")
    mat("nina_frequency_zero.mat", {**base, "frequency": np.array([[0.0]])},
        r"expected a positive frequency")
    mat("nina_only_emg.mat", {"emg": base["emg"]}, r"expected a field 'glove'")
    from scipy.io import savemat

    nina = d / "nina_ok.mat"
    savemat(str(nina), base, do_compression=True)
    data = nina.read_bytes()
    raw_bytes("nina_truncated.mat", data[: len(data) // 2], r"expected a readable MATLAB v5")
    raw_bytes("nina_header_only.mat", data[:100], r"expected a readable MATLAB v5|expected a field")
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0xFF  # inside the deflate stream of glove
    raw_bytes("nina_flipped.mat", bytes(flipped), r"expected a readable MATLAB v5")
    nina.unlink()

    # --- ltaquet raw .mat (synthetic) ----------------------------------------------
    rm = raw_mat_fields()
    mat("raw_21_cols.mat", {**rm, "rawData": rm["rawData"][:, :21], "angles": rm["angles"][:, :21]},
        r"expected rawData of shape \(n_frames, 22 to 24\)")
    frac = rm["rawData"].astype(float)
    frac[3, 2] += 0.5
    mat("raw_fraction.mat", {**rm, "rawData": frac},
        r"frame 3: expected an integer count in rawData for ThumbIJ")
    mat("raw_angles_shape.mat", {**rm, "angles": rm["angles"][:40]},
        r"expected angles of shape \(50, 22\) like rawData|expected angles of shape")
    nanraw = rm["rawData"].astype(float)
    nanraw[0, 0] = np.nan
    mat("raw_nan.mat", {**rm, "rawData": nanraw}, r"frame 0: expected a finite value in rawData")

    # --- raw glove CSV / TSV (synthetic) -------------------------------------------
    good = write_raw_table(d / "tab_ok.csv").read_text().splitlines()
    good_tsv = write_raw_table(d / "tab_ok.tsv", delim="\t").read_text().splitlines()
    (d / "tab_ok.csv").unlink()
    (d / "tab_ok.tsv").unlink()

    def row(ls: list[str], i: int, value: str, j: int = 3, delim: str = ",") -> list[str]:
        new = list(ls)
        f = new[i].split(delim)
        f[j] = value
        new[i] = delim.join(f)
        return new

    text("tab_drop.csv", log([*good[:5], good[5].rsplit(",", 1)[0], *good[6:]]),
         r"line 6: expected 23 values separated by ','")
    text("tab_extra.csv", log([*good[:2], good[2] + ",9", *good[3:]]), r"line 3: expected 23 values")
    text("tab_nan.csv", log(row(good, 4, "nan")), r"line 5: expected a finite number for ThumbIJ")
    text("tab_word.csv", log(row(good, 9, "x12")), r"line 10: expected a finite number for")
    text("tab_inf_cr.csv", log(row(good, 7, "inf"), "\r"), r"line 8: expected a finite number")
    text("tab_time_back.csv", log(row(good, 6, "0.001", j=0)), r"line 7: expected increasing time")
    text("tab_time_word.csv", log(row(good, 6, "t", j=0)), r"line 7: expected a finite number for "
         r"time_s")
    dup = good[0].replace("ThumbIJ", "ThumbMPJ")
    text("tab_dup_sensor.csv", log([dup, *good[1:]]), r"line 1: expected each sensor once")
    text("tab_header_only.csv", log(good[:1]), r"line 2: expected at least one data row")
    text("tab_blank.csv", log([*good[:8], "", *good[8:]]), r"line 9: expected a data row, got an "
         r"empty line")
    text("tab_unknown_sensor.csv", log([good[0].replace("PalmArch", "Elbow"), *good[1:]]),
         r"expected a recording in a format synpipe reads .*, got what looks like a damaged "
         r"raw_glove_table file, first line 'time_s,ThumbRotate,")
    no_time = [",".join(ln.split(",")[1:]) for ln in good]
    text("tab_no_time.csv", log(no_time), r"line 1: expected a time column .* or the reader "
         r"option rate_hz")
    text("tab_tsv_comma_row.tsv", log([*good_tsv[:3], good_tsv[3].replace("\t", ","),
                                       *good_tsv[4:]], "\r\n"),
         r"line 4: expected 23 values separated by '\\t'")

    # --- calibration files (synthetic) ---------------------------------------------
    xml = shadow_xml()
    xl = xml.splitlines()
    text("x_truncated.cal", xml[: len(xml) // 2], r"line \d+: expected well-formed XML", "calibration")
    text("x_root.cal", xml.replace("Cyberglove_calibration", "Glove_calibration"),
         r"line 2: expected the root element <Cyberglove_calibration>", "calibration")
    text("x_unknown_joint.cal", xml.replace("G_RingPIJ", "G_RingPIP"),
         r"line \d+: expected a joint name G_<sensor>", "calibration")
    text("x_duplicate.cal", xml.replace("G_RingPIJ", "G_RingDIJ"),
         r"line \d+: expected joint G_RingDIJ once", "calibration")
    text("x_no_raw.cal", xml.replace("raw_value=", "raw=", 1),
         r"line 4: expected a raw_value attribute", "calibration")
    text("x_word.cal", xml.replace('calibrated_value="90.0"', 'calibrated_value="ninety"', 1),
         r"line 5: expected a finite number as calibrated_value", "calibration")
    text("x_raw_over_1.cal", xml.replace(xl[3].split('"')[1], "1.5", 1),
         r"line 4: expected a normalised raw_value in 0\.\.1, got 1\.5", "calibration")
    one = "\n".join(ln for i, ln in enumerate(xl) if i != 4) + "\n"
    text("x_one_point.cal", one, r"line 3: G_ThumbRotate: expected at least two knots",
         "calibration")
    same = xml.replace(xl[4].split('"')[1], xl[3].split('"')[1], 1)
    text("x_same_raw.cal", same, r"G_ThumbRotate: expected knots at distinct raw values",
         "calibration")
    text("x_no_joints.cal", '<?xml version="1.0" ?>\n<Cyberglove_calibration>\n'
         "</Cyberglove_calibration>\n", r"expected at least one <Joint>", "calibration")
    missing = {k: v for k, v in shadow_points().items() if k != "WristYaw"}
    text("x_21_joints.cal", shadow_xml(missing),
         r"expected all 22 CyberGlove joints, got 21 \(missing G_WristYaw\)", "calibration")
    text("x_text_inside.cal", xml.replace("</Joint>", "oops</Joint>", 1),
         r"line \d+: expected only elements", "calibration")

    yml = shadow_yaml()
    text("y_unclosed.yaml", yml.replace("]}", "}"), r"line \d+: expected well-formed YAML",
         "calibration")
    text("y_wrong_key.yaml", yml.replace("cyberglove_calibration", "calibration"),
         r"line 1: expected the key cyberglove_calibration", "calibration")
    text("y_three_items.yaml", yml.replace('["G_ThumbMPJ", [', '["G_ThumbMPJ", 1, [', 1),
         r"line \d+: expected an entry \[joint, \[\[raw, deg\], \.\.\.\]\], got 3 items",
         "calibration")
    text("y_word.yaml", yml.replace("90.0]", "ninety]", 1),
         r"line 3: expected a finite number as calibrated value", "calibration")
    text("y_nan.yaml", yml.replace("0.0]", ".nan]", 1),
         r"line 3: expected a finite number as calibrated value", "calibration")
    first_raw = str(shadow_points()["ThumbRotate"][0][0])
    text("y_raw_over_1.yaml", yml.replace(first_raw, "3.5", 1),
         r"line 3: expected a normalised raw value in 0\.\.1", "calibration")
    text("y_duplicate.yaml", yml.replace("G_RingPIJ", "G_RingDIJ"),
         r"expected joint G_RingDIJ once", "calibration")
    text("y_short_point.yaml", yml.replace(f"[{first_raw},0.0]", "[0.1]", 1),
         r"line 3: expected a point \[raw, deg\] for G_ThumbRotate, got 1 value", "calibration")
    text("y_empty.yaml", "", r"line 1: expected a mapping with key cyberglove_calibration",
         "calibration")
    text("y_21_joints.yaml", shadow_yaml(missing), r"expected all 22 CyberGlove joints, got 21",
         "calibration")
    text("y_tab_indent.yaml", "cyberglove_calibration:\n\t- x\n", r"line 2: expected well-formed "
         "YAML", "calibration")

    go = gains_offsets()
    mat("m_no_offsets_cal.mat", {"gains": go["gains"]}, r"expected a field 'offsets'", "calibration")
    mat("m_lengths_cal.mat", {"gains": go["gains"], "offsets": go["offsets"][:23]},
        r"expected as many offsets as gains \(24\), got 23", "calibration")
    nan = go["gains"].copy()
    nan[5] = np.nan
    mat("m_nan_cal.mat", {**go, "gains": nan}, r"entry 5: expected a finite number in gains",
        "calibration")
    mat("m_18_cal.mat", {"gains": go["gains"][:18], "offsets": go["offsets"][:18]},
        r"expected 22 to 24 gains .*got 18", "calibration")
    mat("m_text_cal.mat", {**go, "offsets": "abc"}, r"expected offsets as a numeric vector",
        "calibration")
    mat("m_matrix_cal.mat", {**go, "gains": np.hstack([go["gains"], go["gains"]])},
        r"expected gains as a numeric vector", "calibration")
    cm = write_cal_mat(d / "m_ok_cal.mat").read_bytes()
    (d / "m_ok_cal.mat").unlink()
    raw_bytes("m_truncated_cal.mat", cm[: len(cm) * 2 // 3], r"expected a readable MATLAB v5",
              "calibration")
    raw_bytes("m_not_mat_cal.mat", b"gains = [1 2 3]\n", r"expected", "calibration")

    tp = "\n".join(f"0.0:{50 + k}.0 -1.0:{150 + k}.0" for k in range(22)) + "\n"
    tpl = tp.splitlines()
    text("tp_same_raw.cal", "\n".join([*tpl[:7], "0.0:100 0.5:100", *tpl[8:]]) + "\n",
         r"line 8: expected two different raw counts", "calibration")
    text("tp_word.cal", "\n".join([*tpl[:4], "a:b c:d", *tpl[5:]]) + "\n", r"line 5:",
         "calibration")
    text("tp_nan.cal", "\n".join([*tpl[:2], "nan:10 0.5:100", *tpl[3:]]) + "\n",
         r"line 3: expected a finite number", "calibration")
    text("tp_empty.cal", "", r"expected a calibration line", "calibration")
    text("unknown_calibration.json", "{}", r"expected a calibration file", "calibration")

    # --- mutations of the real files (when ../shared is present) -------------------
    if REAL.is_dir():
        lt = REAL / "ltaquet"
        real = (lt / "r_01_11_ex03-rad-004-grasp-su04.txt").read_text().splitlines()
        text("real_r_truncated.txt", "\n".join(real)[: -len(real[-1]) // 2],
             r"line 282: expected 30 values")
        f = real[100].split()
        f[20] = "nan"
        text("real_r_nan.txt", "\n".join([*real[:100], " ".join(f), *real[101:]]) + "\n",
             r"line 101: expected a finite number as angle")
        text("real_r_reordered.txt", "\n".join([*real[:50], real[60], *real[51:60], real[50],
                                                *real[61:]]) + "\n",
             r"line 52: expected increasing time")
        text("real_r_annot.txt", "\n".join(real[:200]) + "\n", r"expected")
        (d / "real_r_annot_annot-.txt").write_bytes(
            (lt / "01_11_ex03-rad-004-grasp-su04_annot-.txt").read_bytes())
        out[-1] = (out[-1][0], r"_annot-\.txt:line 5: expected frames within the 200 frames",
                   "recording")
        xml_real = (REAL / "shadow_sr_cyberglove_config" / "cyberglove.cal").read_text()
        text("real_xml_truncated.cal", xml_real[: len(xml_real) // 3],
             r"line \d+: expected well-formed XML", "calibration")
        yml_real = (REAL / "shadow_sr_cyberglove_config" / "right_cyberglove.yaml").read_text()
        text("real_yaml_short_point.yaml", yml_real.replace("[0.02,50.0]", "[0.02]", 1),
             r"line 3: expected a point \[raw, deg\]", "calibration")
        bm = (lt / "Brian_C_right_cal.mat").read_bytes()
        raw_bytes("real_brian_truncated_cal.mat", bm[: len(bm) // 2],
                  r"expected a readable MATLAB v5", "calibration")
        asr = (REAL / "asr_cyberglove_lib" / "GloveCalibrationRight.cal").read_text().splitlines()
        text("real_asr_swapped_fields.cal",
             "\n".join([*asr[:3], asr[3].replace(":", " ").replace(" ", ":", 1), *asr[4:]]) + "\n",
             r"line 4: expected two calibration points", "calibration")
        from scipy.io import loadmat

        brian = loadmat(str(lt / "Brian_indiv.mat"))
        mat("real_brian_raw_18.mat", {"rawData": brian["rawData"][:, :18]},
            r"expected rawData of shape \(n_frames, 22 to 24\).*\(625, 18\)")
    return out
