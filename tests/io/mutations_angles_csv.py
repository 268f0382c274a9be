"""Broken synpipe angles CSV files, made by mutating a written one."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from synpipe.io.angles import write_angles_csv
from synpipe.joints import CYBERGLOVE_SENSORS
from synpipe.recording import Recording, Units


def _source(tmp_path: Path) -> Path:
    rng = np.random.default_rng(0)
    n = 30
    t = np.arange(n) / 100.0
    rec = Recording(id="tripod", joint_names=CYBERGLOVE_SENSORS, time=t,
                    values=rng.uniform(-1.0, 1.5, (n, len(CYBERGLOVE_SENSORS))), units=Units.RAD,
                    meta={"task": "tripod", "rate_hz": 100.0, "generated": "vmp_cli", "tau": 2.0,
                          "via_progress": [0.5]})
    path = tmp_path / "source.angles.csv"
    write_angles_csv(path, rec)
    return path


def mutations_angles_csv(tmp_path: Path) -> list[tuple[Path, str, str]]:
    src = _source(tmp_path)
    text = src.read_text()
    lines = text.splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("time_s"))
    body = lines[k + 1:]
    n_cols = len(CYBERGLOVE_SENSORS) + 1
    cases: list[tuple[str, str, str]] = []

    def put(name: str, content: str, regex: str) -> None:
        cases.append((name, content, regex))

    def with_row(i: int, row: str) -> str:
        return "\n".join(lines[: k + 1 + i] + [row] + lines[k + 2 + i:]) + "\n"

    def with_header(extra: str) -> str:
        return "\n".join(lines[:2] + [extra] + lines[2:]) + "\n"

    put("empty_body.angles.csv", "\n".join(lines[: k + 1]) + "\n",
        rf"line {k + 2}: expected at least one data row")
    put("no_columns.angles.csv", "\n".join(lines[:k]) + "\n",
        rf"line {k + 1}: expected the column header")
    put("no_units.angles.csv", "\n".join(ln for ln in lines if not ln.startswith("# units")) + "\n",
        r"expected a header line '# units: rad'")
    put("wrong_version.angles.csv", text.replace("# synpipe-angles 1", "# synpipe-angles 9", 1),
        r"line 1: expected format version 1")
    for units in ("counts", "deg"):
        put(f"units_{units}.angles.csv", text.replace("# units: rad", f"# units: {units}", 1),
            rf"line 2: expected units rad or m, got '{units}'")
    put("bad_header_line.angles.csv", with_header("# just a comment"), r"line 3: expected a header line")
    put("repeated_key.angles.csv", with_header("# task: other"),
        r"expected header key 'task' once")
    put("bad_rate.angles.csv", with_header("# rate_hz: zero"), r"line 3: expected a positive number")
    hdr = lines[k].split(",")
    for name, cols, regex in [
        ("first_column", ["t", *hdr[1:]], r"expected column 1 to be 'time_s'"),
        ("empty_name", [*hdr[:4], "", *hdr[5:]], r"expected a joint name in column 5"),
        ("duplicate_name", [*hdr[:4], hdr[2], *hdr[5:]], r"expected unique column names"),
        ("only_time", ["time_s"], r"expected at least one joint column"),
    ]:
        put(f"{name}.angles.csv", "\n".join(lines[:k] + [",".join(cols)] + body) + "\n",
            rf"line {k + 1}: {regex}")
    for i in (0, 7, len(body) - 1):
        row = body[i].split(",")
        at = rf"line {k + 2 + i}: "
        put(f"drop_value_{i}.angles.csv", with_row(i, ",".join(row[:-1])), at + rf"expected {n_cols}")
        put(f"extra_value_{i}.angles.csv", with_row(i, ",".join([*row, "0.1"])), at + rf"expected {n_cols}")
        for tag, token in (("nan", "nan"), ("inf", "inf"), ("word", "abc"), ("empty", ""), ("deg", "90")):
            put(f"{tag}_{i}.angles.csv", with_row(i, ",".join([row[0], token, *row[2:]])),
                at + r"expected (a finite number|joint angles in rad)")
        put(f"time_word_{i}.angles.csv", with_row(i, ",".join(["t0", *row[1:]])),
            at + r"expected a finite time in s")
    put("time_backwards.angles.csv", with_row(4, ",".join([body[1].split(",")[0], *body[4].split(",")[1:]])),
        rf"line {k + 6}: expected increasing time stamps")
    put("blank_line.angles.csv", with_row(3, ""), rf"line {k + 5}: expected a data row, got an empty line")
    put("truncated_mid_row.angles.csv", text[: len(text) - len(body[-1]) // 2 - 1],
        rf"line {k + 1 + len(body)}: expected {n_cols}")
    out = []
    for name, content, regex in cases:
        p = src.parent / name
        p.write_text(content)
        out.append((p, regex, "recording"))
    return out
