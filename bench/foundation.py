"""Foundation benchmark: ``make bench`` -> reports/bench/foundation.json and a table.

Measured, in one run on this machine:
- the full demo corpus (588 MMM arm motions + 911 glove grasps) through the whole
  default pipeline, cold (empty cache) and again with nothing changed (no-op);
- MMM ingest throughput of ``read_mmm`` against a bare ``xml.etree.ElementTree.iterparse``
  pass over the same files (the peer doing the least possible work), as a ratio;
- peak resident memory of the largest pipeline process (main or worker) in the cold run;
- per-recording Savitzky-Golay velocities against one scipy call over the stacked
  corpus, and our PCA fit against scikit-learn's full-SVD PCA on the same frames.
No timing is asserted anywhere: the numbers are reported as they come.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

from rich.console import Console
from rich.table import Table

REPO = Path(__file__).resolve().parents[1]
CORPUS = REPO / "data" / "raw" / "bench_full"
WORKSPACE = REPO / "build" / "bench_ws"
OUT = REPO / "reports" / "bench" / "foundation.json"
SYNPIPE = [sys.executable, "-m", "synpipe"]


def timed(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


_PEAK = ("import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, "
         "stdout=subprocess.DEVNULL); "
         "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")


def timed_with_peak(cmd: list[str]) -> tuple[float, float]:
    """Wall time and the peak RSS (MB) of the largest process of ``cmd`` and its workers."""
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", _PEAK, *cmd], check=True,
                         capture_output=True, text=True).stdout
    return time.perf_counter() - t0, int(out.strip().splitlines()[-1]) / 1024


def bare_iterparse(paths: list[Path]) -> int:
    n = 0
    for p in paths:
        for _event, elem in ET.iterparse(p, events=("end",)):
            if elem.tag == "MotionFrame":
                n += 1
                elem.clear()
    return n


def best_of(fn, repeats: int = 3) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def derive_and_pca(recs) -> tuple[float, float, float, float]:
    """Our per-recording Savitzky-Golay and PCA against one call of the peer on the same data.

    The peer for velocities is a single ``scipy.signal.savgol_filter`` over all
    recordings stacked along a new axis (zero-padded to the longest); for PCA it is
    scikit-learn's ``PCA(svd_solver="full")`` on the same frames.
    """
    import numpy as np
    from scipy.signal import savgol_filter
    from sklearn.decomposition import PCA

    from synpipe.core.derive import velocities_from_angles
    from synpipe.core.features import stack_frames
    from synpipe.core.pca import PosturalSynergies

    n = max(r.n_frames for r in recs)
    padded = np.zeros((len(recs), n, recs[0].n_joints))
    for i, r in enumerate(recs):
        padded[i, : r.n_frames] = r.values
    ours = best_of(lambda: [velocities_from_angles(r.values, rate_hz=100.0) for r in recs])
    peer = best_of(lambda: savgol_filter(padded, 21, 3, deriv=1, delta=0.01, axis=1))
    X = stack_frames(recs, "posture")
    pca_ours = best_of(lambda: PosturalSynergies().fit(X))
    pca_peer = best_of(lambda: PCA(svd_solver="full").fit(X))
    return ours, peer, pca_ours, pca_peer


def bare_csv(paths: list[Path]) -> int:
    """pandas' C parser over the same bytes (comment lines skipped), the CSV peer."""
    import pandas as pd

    n = 0
    for p in paths:
        n += len(pd.read_csv(p, comment="#", header=0, engine="c"))
    return n


def bare_bag(paths: list[Path]) -> int:
    """rosbags' raw message iteration (no deserialisation), the bag peer."""
    from rosbags.highlevel import AnyReader

    n = 0
    for p in paths:
        with AnyReader([p.parent if p.name == "metadata.yaml" else p]) as reader:
            for _ in reader.messages():
                n += 1
    return n


def reader_table(corpus: Path) -> list[dict[str, object]]:
    """MB/s and frames/s of every reader on the demo corpus, beside the bare parse."""
    from synpipe.io.registry import read_any, sniff_format

    by_fmt: dict[str, list[Path]] = {}
    for p in sorted(corpus.rglob("*")):
        if p.is_file() and (fmt := sniff_format(p)) is not None:
            by_fmt.setdefault(fmt, []).append(p)
    rows = []
    for fmt, paths in sorted(by_fmt.items()):
        size = sum(_bytes_of(p) for p in paths) / 1e6
        frames = sum(r.n_frames for p in paths for r in read_any(p))
        t_ours = best_of(lambda paths=paths: [read_any(p) for p in paths])
        family = _family(paths[0])
        bare = {"xml": bare_iterparse_any, "csv": bare_csv, "bag": bare_bag}.get(family)
        t_bare = best_of(lambda bare=bare, paths=paths: bare(paths)) if bare else float("nan")
        rows.append({"format": fmt, "files": len(paths), "mb": round(size, 1),
                     "frames": frames, "mb_s": round(size / t_ours, 1),
                     "frames_s": round(frames / t_ours),
                     "bare_parse": {"xml": "ElementTree.iterparse", "csv": "pandas.read_csv",
                                    "bag": "rosbags AnyReader.messages"}.get(family, "none"),
                     "bare_mb_s": round(size / t_bare, 1) if bare else None,
                     "rate_vs_bare": round(t_bare / t_ours, 2) if bare else None})
    return rows


def _bytes_of(p: Path) -> int:
    if p.name == "metadata.yaml":
        return sum(f.stat().st_size for f in p.parent.iterdir() if f.is_file())
    return p.stat().st_size


def _family(p: Path) -> str:
    head = p.read_bytes()[:64]
    if head.lstrip().startswith(b"<"):
        return "xml"
    if p.name == "metadata.yaml" or head.startswith(b"#ROSBAG") or head.startswith(b"SQLite") \
            or head.startswith(b"\x89MCAP"):
        return "bag"
    return "csv"


def bare_iterparse_any(paths: list[Path]) -> int:
    n = 0
    for p in paths:
        for _event, elem in ET.iterparse(p, events=("end",)):
            n += 1
            elem.clear()
    return n


def main() -> None:
    console = Console(width=150)
    console.print("writing the full demo corpus ...")
    t_gen = timed([*SYNPIPE, "demo", "--size", "full", "--out", str(CORPUS)])
    shutil.rmtree(WORKSPACE, ignore_errors=True)
    WORKSPACE.mkdir(parents=True)
    run = [*SYNPIPE, "run", "--raw", str(CORPUS), "--name", "full", "-C", str(WORKSPACE)]
    console.print("full pipeline, cold cache ...")
    t_cold, peak_mb = timed_with_peak(run)
    console.print("full pipeline again, nothing changed ...")
    t_noop = timed(run)

    from synpipe.io.mmm import read_mmm

    xml_files = sorted((CORPUS / "bimanual").glob("*.xml"))
    size_mb = sum(p.stat().st_size for p in xml_files) / 1e6
    console.print(f"MMM ingest throughput over {len(xml_files)} files, {size_mb:.0f} MB ...")
    t_bare = best_of(lambda: bare_iterparse(xml_files))
    t_ours = best_of(lambda: [read_mmm(p) for p in xml_files])
    recs = [r for p in xml_files for r in read_mmm(p)]
    t_sg_ours, t_sg_scipy, t_pca_ours, t_pca_sk = derive_and_pca(recs)
    result = {
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "platform": platform.platform()},
        "corpus": {"bimanual_files": len(xml_files), "bimanual_mb": round(size_mb, 1),
                   "grasp_files": len(list((CORPUS / "grasps").glob("*.csv")))},
        "demo_generate_full_s": round(t_gen, 2),
        "pipeline_full_cold_s": round(t_cold, 2),
        "pipeline_full_noop_s": round(t_noop, 2),
        "peak_rss_largest_pipeline_process_mb": round(peak_mb, 1),
        "mmm_read_mb_s": round(size_mb / t_ours, 1),
        "etree_iterparse_mb_s": round(size_mb / t_bare, 1),
        "mmm_read_vs_iterparse_time_ratio": round(t_ours / t_bare, 2),
        "savgol_per_recording_s": round(t_sg_ours, 3),
        "savgol_one_scipy_call_s": round(t_sg_scipy, 3),
        "savgol_time_ratio": round(t_sg_ours / t_sg_scipy, 2),
        "pca_fit_s": round(t_pca_ours, 3),
        "sklearn_pca_full_svd_s": round(t_pca_sk, 3),
        "pca_time_ratio": round(t_pca_ours / t_pca_sk, 2),
    }
    console.print("reader table over the whole corpus ...")
    readers = reader_table(CORPUS)
    result["readers"] = readers
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2) + "\n")
    table = Table(title="foundation benchmark")
    table.add_column("measure")
    table.add_column("value", justify="right")
    for k, v in result.items():
        if not isinstance(v, (dict, list)):
            table.add_row(k, str(v))
    console.print(table)
    rt = Table(title="readers on the full demo corpus (rate_vs_bare = our MB/s / bare MB/s)")
    for col in ("format", "files", "mb", "frames", "mb_s", "frames_s", "bare_parse", "bare_mb_s",
                "rate_vs_bare"):
        rt.add_column(col, justify="left" if col in ("format", "bare_parse") else "right")
    for row in readers:
        rt.add_row(*(str(row[c]) for c in ("format", "files", "mb", "frames", "mb_s", "frames_s",
                                           "bare_parse", "bare_mb_s", "rate_vs_bare")))
    console.print(rt)
    console.print(f"written {OUT}")


if __name__ == "__main__":
    main()
