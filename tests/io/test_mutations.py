"""The mutation corpus: hundreds of broken files, each must give one clean error line.

Every generator returns (path, regex, kind); kind "recording" goes through
``read_any``, "calibration" through ``read_calibration``.  A case passes when a
:class:`SynpipeError` is raised whose message is one line matching the regex;
any other exception is a traceback a user would see, and fails the case.
"""

from __future__ import annotations

import importlib
import re
import traceback
from pathlib import Path

import pytest

from synpipe.errors import SynpipeError
from synpipe.io.registry import read_any

GENERATORS = [
    ("mutations_glove_csv", "mutations_glove_csv"),
    ("mutations_cyberglove", "mutations_cyberglove"),
    ("mutations_kinect_mvnx", "mutations_kinect_mvnx"),
    ("mutations_bag_mmm", "mutations_bag_mmm"),
    ("mutations_angles_csv", "mutations_angles_csv"),
    ("mutations_readers", "mutations_readers"),
]
MIN_CASES = 200  # the issue asks for at least 200 across the formats


def _run_case(path: Path, regex: str, kind: str) -> str | None:
    """None if the case gives a clean matching error, else what went wrong."""
    try:
        if kind == "calibration":
            from synpipe.io.calibration_files import read_calibration

            read_calibration(path)
        else:
            read_any(path)
    except SynpipeError as exc:
        msg = str(exc)
        if "\n" in msg:
            return f"{path.name}: multi-line message {msg!r}"
        if not re.search(regex, msg):
            return f"{path.name}: message {msg!r} does not match {regex!r}"
        if path.name not in msg and str(path.parent.name) not in msg:
            return f"{path.name}: message {msg!r} does not name the file"
        return None
    except Exception:  # noqa: BLE001 - a traceback is the failure being tested for
        return f"{path.name}: traceback\n{traceback.format_exc(limit=3)}"
    return f"{path.name}: read without error (expected {regex!r})"


@pytest.mark.parametrize(("module", "func"), GENERATORS)
def test_mutation_corpus(module: str, func: str, tmp_path: Path) -> None:
    gen = getattr(importlib.import_module(module), func)
    cases = gen(tmp_path)
    assert cases, f"{module} produced no cases"
    problems = [p for p in (_run_case(*c) for c in cases) if p]
    assert not problems, f"{len(problems)} of {len(cases)} cases failed:\n" + "\n".join(
        problems[:15])


def test_corpus_size_and_the_cli_path(tmp_path: Path) -> None:
    """At least 200 cases in all; a sample of them also through ``synpipe inspect``."""
    from typer.testing import CliRunner

    from synpipe.cli import app

    cases = []
    for module, func in GENERATORS:
        gen = getattr(importlib.import_module(module), func)
        sub = tmp_path / module
        sub.mkdir()
        cases += gen(sub)
    assert len(cases) >= MIN_CASES, len(cases)
    sample = [c for c in cases if c[2] == "recording"][::25]
    for path, _regex, _kind in sample:
        r = CliRunner().invoke(app, ["inspect", str(path)])
        assert r.exit_code == 1, (path, r.output)
        assert r.stderr.count("\n") == 1 and r.stderr.startswith("error: "), r.stderr
        assert "Traceback" not in r.output


# --------------------------------------------------------------------------------------------
# positive cases: what must still be read, and read the same


def _with_leading_comment(text: str, size: int = 10_000) -> str:
    """``text`` with a ``size``-byte comment after its XML declaration (before the root)."""
    comment = "<!--" + ("x" * 79 + "\n") * (size // 80) + "-->\n"
    if text.startswith("<?xml"):
        end = text.index("?>") + 2
        return text[:end] + "\n" + comment + text[end:]
    return comment + text


@pytest.mark.parametrize("rel", ["mmm/language2pose_00001_mmm.xml",
                                 "mvnx/blender-mvnx-io_test_mocap.mvnx"])
def test_real_xml_with_a_10kb_leading_comment_reads_the_same(rel: str, tmp_path: Path) -> None:
    import numpy as np
    from conftest import SHARED_REAL

    src = SHARED_REAL / rel
    if not src.is_file():
        pytest.skip(f"real recordings not present at {SHARED_REAL} (../shared is only beside CI "
                    "and developer checkouts)")
    long = tmp_path / f"commented_{src.name}"
    long.write_text(_with_leading_comment(src.read_text()))
    (a,) = read_any(long)
    (b,) = read_any(src)
    assert a.joint_names == b.joint_names and a.units == b.units
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.time, b.time)
    assert {k: v for k, v in a.meta.items() if k != "source_file" and not hasattr(v, "shape")} \
        == {k: v for k, v in b.meta.items() if k != "source_file" and not hasattr(v, "shape")}


# --------------------------------------------------------------------------------------------
# the whole corpus through a run


def test_every_case_is_listed_by_a_run_under_skip(tmp_path: Path) -> None:
    """Issue 12: under --on-error skip a run over a folder holding every broken recording (beside
    good ones) exits 0, and its report lists every case with its reason; in fail mode the run
    stops with one error line."""
    import json
    import shutil

    import numpy as np
    import pandas as pd
    import yaml
    from test_trust import motions
    from typer.testing import CliRunner

    from synpipe.cli import app

    raw = tmp_path / "raw" / "mixed"
    motions(raw / "good", 12)  # the good recordings the dataset is made of (its most common kind)
    made = tmp_path / "made"
    cases = []
    for module, func in GENERATORS:
        sub = made / module
        sub.mkdir(parents=True)
        cases += [(module, p) for p, _regex, kind in getattr(importlib.import_module(module), func)(sub)
                  if kind == "recording"]
    for module, _ in GENERATORS:  # with the files beside the cases (annotations, calibrations)
        shutil.copytree(made / module, raw / module, symlinks=True)
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(yaml.safe_dump({"name": "m", "datasets": {"mixed": {
        "raw": "raw/mixed", "models": {"pca": {"kind": "pca", "features": "posture", "n_synergies": 3}}}}}))
    r = CliRunner().invoke(app, ["run", "--config", str(cfg), "-C", str(tmp_path)])
    assert r.exit_code == 1 and "Traceback" not in r.output
    assert len([ln for ln in r.stderr.splitlines() if ln.startswith("error:")]) == 1, r.stderr
    r = CliRunner().invoke(app, ["run", "--config", str(cfg), "-C", str(tmp_path), "--on-error", "skip"])
    assert r.exit_code == 0, r.output
    assert "Traceback" not in r.output
    rep = tmp_path / "reports" / "m"
    lock = yaml.safe_load((tmp_path / "data/processed/locks/m.lock.yaml").read_text())
    key = lock["stages"]["derive:mixed"]["key"]
    rows = json.loads((tmp_path / "data/processed/objects" / key[:2] / key / "quarantine.json").read_text())
    listed = {q["item"] for q in rows}
    html = (rep / "index.html").read_text()
    missing = []
    for module, p in cases:
        rel = str((raw / module / p.relative_to(made / module)).relative_to(raw))
        hit = [q for q in listed if q == rel or q.startswith(rel + "/") or q.endswith("/" + rel)
               or q.endswith(rel)]
        if not hit or p.name not in html:
            missing.append(rel)
    assert not missing, f"{len(missing)} of {len(cases)} cases not listed: {missing[:10]}"
    assert all(q["message"] for q in rows)  # each with its reason
    m = pd.read_parquet(rep / "metrics.parquet")
    assert np.isfinite(m.value.to_numpy(dtype=float)).all()
