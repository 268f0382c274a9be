"""The bare work of a PCA-only pipeline on MMM files, with nothing around it.

``bench/executor.py`` times this script as a whole process (interpreter start and imports
included, user + system CPU seconds of the process) beside a cold ``synpipe`` run of the
same recordings with the same timing rule, so the ratio is the cost of the machinery:
validation, the cache, the stores, the executor, the quality checks.

The work, per file: one regex pass for the ``<Timestep>`` and ``<JointPosition>`` texts,
``numpy`` for the numbers, dropped frames filled by linear interpolation on the nominal
grid, one ``scipy.signal.savgol_filter`` call for the velocities (window 21, order 3, the
defaults); then, over the training half of the recordings, the two PCA fits of the PCA-only
config: posture (5 synergies) and standardised posture + velocity (10).  No checks, no
metadata, no files written.

``--xml`` parses with ``xml.etree.ElementTree.iterparse`` instead of the regex (the C parser
synpipe's MMM reader streams through, which checks that the file is well-formed XML; the
regex does not), as a second reference.

Usage: ``python bench/bare_pca.py [--xml] FOLDER [FOLDER ...]``; prints one JSON line.
"""

from __future__ import annotations

import json
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from scipy.signal import savgol_filter

_TIME = re.compile(rb"<Timestep>([^<]*)</Timestep>")
_JOINTS = re.compile(rb"<JointPosition>([^<]*)</JointPosition>")


def parse(path: Path) -> tuple[np.ndarray, np.ndarray]:
    text = path.read_bytes()
    t = np.array(_TIME.findall(text), dtype=float)
    rows = _JOINTS.findall(text)
    q = np.array(b" ".join(rows).split(), dtype=float).reshape(len(rows), -1)
    return t, q


def parse_xml(path: Path) -> tuple[np.ndarray, np.ndarray]:
    t: list[str] = []
    rows: list[str] = []
    for _event, elem in ET.iterparse(path, events=("end",)):
        if elem.tag == "Timestep":
            t.append(elem.text or "")
        elif elem.tag == "JointPosition":
            rows.append(elem.text or "")
        elif elem.tag == "MotionFrame":
            elem.clear()
    q = np.array(" ".join(rows).split(), dtype=float).reshape(len(rows), -1)
    return np.array(t, dtype=float), q


def fill(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, float]:
    dt = float(np.median(np.diff(t)))
    idx = np.rint((t - t[0]) / dt).astype(int)
    grid = np.arange(idx[-1] + 1)
    if len(grid) == len(idx):
        return q, 1.0 / dt
    out = np.empty((len(grid), q.shape[1]))
    for j in range(q.shape[1]):
        out[:, j] = np.interp(grid, idx, q[:, j])
    return out, 1.0 / dt


def pca(x: np.ndarray, k: int, standardize: bool) -> np.ndarray:
    x = x - x.mean(axis=0)
    if standardize:
        x = x / x.std(axis=0)
    _, s, vt = np.linalg.svd(x, full_matrices=False)
    return vt[:k]


def main(args: list[str]) -> None:
    read = parse_xml if "--xml" in args else parse
    files = sorted(p for f in args if f != "--xml" for p in Path(f).glob("*.xml"))
    pos, posvel = [], []
    for i, path in enumerate(files):
        t, q = read(path)
        q, rate = fill(t, q)
        v = savgol_filter(q, 21, 3, deriv=1, delta=1.0 / rate, axis=0)
        if i % 2 == 0:  # the training half
            pos.append(q)
            posvel.append(np.hstack([q, v]))
    frames = sum(len(q) for q in pos)
    pca(np.vstack(pos), 5, standardize=False)
    pca(np.vstack(posvel), 10, standardize=True)
    print(json.dumps({"files": len(files), "train_frames": frames}))


if __name__ == "__main__":
    main(sys.argv[1:])
