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
]
TOTAL: dict[str, int] = {}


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
    try:
        gen = getattr(importlib.import_module(module), func)
    except ModuleNotFoundError as exc:
        if exc.name == module:
            pytest.skip(f"{module} not written yet")
        raise
    cases = gen(tmp_path)
    assert cases, f"{module} produced no cases"
    problems = [p for p in (_run_case(*c) for c in cases) if p]
    TOTAL[module] = len(cases)
    assert not problems, f"{len(problems)} of {len(cases)} cases failed:\n" + "\n".join(
        problems[:15])
