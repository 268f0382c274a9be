"""Broken synpipe glove CSV and two-point .cal files, made by mutating demo files."""

from __future__ import annotations

from pathlib import Path

from synpipe.demo.corpus import DemoSize, write_demo_corpus


def _demo(tmp_path: Path) -> tuple[Path, Path]:
    out = tmp_path / "demo"
    if not (out / "grasps").is_dir():
        write_demo_corpus(out, DemoSize.SMALL, seed=0)
    csv = sorted((out / "grasps").glob("*.glove.csv"))[0]
    return csv, next((out / "grasps").glob(f"{csv.name.split('_')[0]}_right.cal"))


def mutations_glove_csv(tmp_path: Path) -> list[tuple[Path, str, str]]:
    csv, cal = _demo(tmp_path)
    text = csv.read_text()
    lines = text.splitlines()
    header_end = next(i for i, ln in enumerate(lines) if ln.startswith("time_s"))
    body = lines[header_end + 1:]
    cases: list[tuple[str, str, str]] = []

    def put(name: str, content: str, regex: str, kind: str = "recording") -> None:
        cases.append((name, content, regex))

    def with_row(i: int, row: str) -> str:
        new = lines[: header_end + 1 + i] + [row] + lines[header_end + 2 + i:]
        return "\n".join(new) + "\n"

    first = body[3].split(",")
    put("truncated_header.glove.csv", "\n".join(lines[:3]) + "\n", r"expected")
    put("empty_body.glove.csv", "\n".join(lines[: header_end + 1]) + "\n", r"expected")
    for i in (0, 5, len(body) - 1):
        row = body[i].split(",")
        put(f"drop_value_{i}.glove.csv", with_row(i, ",".join(row[:-1])),
            rf"line {header_end + 2 + i}: expected 23")
        put(f"extra_value_{i}.glove.csv", with_row(i, ",".join([*row, "7"])),
            rf"line {header_end + 2 + i}: expected 23")
        put(f"nan_{i}.glove.csv", with_row(i, ",".join([row[0], "nan", *row[2:]])),
            rf"line {header_end + 2 + i}:")
        put(f"float_count_{i}.glove.csv", with_row(i, ",".join([row[0], "12.5", *row[2:]])),
            rf"line {header_end + 2 + i}:")
        put(f"word_{i}.glove.csv", with_row(i, ",".join([row[0], "abc", *row[2:]])),
            rf"line {header_end + 2 + i}:")
        put(f"over_255_{i}.glove.csv", with_row(i, ",".join([row[0], "256", *row[2:]])),
            rf"line {header_end + 2 + i}:.*0\.\.255|line {header_end + 2 + i}:.*255")
        put(f"negative_{i}.glove.csv", with_row(i, ",".join([row[0], "-1", *row[2:]])),
            rf"line {header_end + 2 + i}:")
    put("time_backwards.glove.csv", with_row(4, ",".join(["0.000", *first[1:]])),
        r"line \d+: expected (increasing|strictly increasing)")
    swapped = body[:]
    swapped[5], swapped[6] = swapped[6], swapped[5]
    put("rows_swapped.glove.csv", "\n".join(lines[: header_end + 1] + swapped) + "\n",
        r"line \d+: expected (increasing|strictly increasing)")
    hdr = lines[header_end].split(",")
    hdr[2], hdr[3] = "Foo", "Bar"
    put("unknown_sensor.glove.csv",
        "\n".join(lines[:header_end] + [",".join(hdr)] + body) + "\n", r"expected")
    put("no_subject.glove.csv",
        "\n".join(ln for ln in lines if not ln.startswith("# subject")) + "\n", r"subject")
    put("no_calibration_key.glove.csv",
        "\n".join(ln for ln in lines if not ln.startswith("# calibration")) + "\n",
        r"calibration")
    put("missing_calibration_file.glove.csv",
        "\n".join(ln if not ln.startswith("# calibration") else "# calibration: nope.cal"
                  for ln in lines) + "\n", r"nope\.cal")
    put("truncated_mid_row.glove.csv", text[: len(text) - len(body[-1]) // 2 - 1],
        r"line \d+: expected 23")
    out = []
    for name, content, regex in cases:
        p = csv.parent / name
        p.write_text(content)
        out.append((p, regex, "recording"))
    # two-point calibrations referenced by a log
    cal_lines = cal.read_text().splitlines()
    cal_cases = [
        ("short.cal", "\n".join(cal_lines[:-1]) + "\n", r"22|sensor"),
        ("bad_sep.cal", "\n".join([cal_lines[0].replace(":", ";")] + cal_lines[1:]) + "\n",
         r"line 1"),
        ("word.cal", "\n".join(cal_lines[:4] + ["a:b c:d"] + cal_lines[5:]) + "\n", r"line 5"),
        ("nan.cal", "\n".join(cal_lines[:2] + ["nan:10 0.5:100"] + cal_lines[3:]) + "\n",
         r"line 3|sensor 2"),
        ("same_raw.cal", "\n".join(cal_lines[:7] + ["0.0:100 0.5:100"] + cal_lines[8:]) + "\n",
         r"sensor 7"),
        ("empty.cal", "", r"expected"),
    ]
    for name, content, regex in cal_cases:
        c = csv.parent / name
        c.write_text(content)
        p = csv.parent / f"uses_{name}.glove.csv"
        p.write_text("\n".join(ln if not ln.startswith("# calibration") else
                               f"# calibration: {name}" for ln in lines) + "\n")
        out.append((p, regex, "recording"))
    return out
