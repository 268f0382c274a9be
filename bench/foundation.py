"""Foundation benchmark: ``make bench`` -> reports/bench/foundation.json and a table.

Measured, in one run on this machine:
- the full demo corpus (588 MMM arm motions + 911 glove grasps) through the whole
  default pipeline, cold (empty cache) and again with nothing changed (no-op);
- MMM ingest throughput of ``read_mmm`` against a bare ``xml.etree.ElementTree.iterparse``
  pass over the same files (the peer doing the least possible work), as a ratio;
- peak resident memory of the pipeline processes.
No timing is asserted anywhere: the numbers are reported as they come.
"""

from __future__ import annotations

import json
import os
import platform
import resource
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


def main() -> None:
    console = Console()
    if not (CORPUS / "bimanual").is_dir():
        console.print("writing the full demo corpus ...")
        t_gen = timed([*SYNPIPE, "demo", "--size", "full", "--out", str(CORPUS)])
    else:
        t_gen = float("nan")
    shutil.rmtree(WORKSPACE, ignore_errors=True)
    WORKSPACE.mkdir(parents=True)
    run = [*SYNPIPE, "run", "--raw", str(CORPUS), "--name", "full", "-C", str(WORKSPACE)]
    console.print("full pipeline, cold cache ...")
    t_cold = timed(run)
    console.print("full pipeline again, nothing changed ...")
    t_noop = timed(run)
    peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024

    from synpipe.io.mmm import read_mmm

    xml_files = sorted((CORPUS / "bimanual").glob("*.xml"))
    size_mb = sum(p.stat().st_size for p in xml_files) / 1e6
    console.print(f"MMM ingest throughput over {len(xml_files)} files, {size_mb:.0f} MB ...")
    t_bare = best_of(lambda: bare_iterparse(xml_files))
    t_ours = best_of(lambda: [read_mmm(p) for p in xml_files])
    result = {
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                    "platform": platform.platform()},
        "corpus": {"bimanual_files": len(xml_files), "bimanual_mb": round(size_mb, 1),
                   "grasp_files": len(list((CORPUS / "grasps").glob("*.csv")))},
        "demo_generate_full_s": round(t_gen, 2),
        "pipeline_full_cold_s": round(t_cold, 2),
        "pipeline_full_noop_s": round(t_noop, 2),
        "peak_rss_mb": round(peak_mb, 1),
        "mmm_read_mb_s": round(size_mb / t_ours, 1),
        "etree_iterparse_mb_s": round(size_mb / t_bare, 1),
        "mmm_read_vs_iterparse_time_ratio": round(t_ours / t_bare, 2),
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2) + "\n")
    table = Table(title="foundation benchmark")
    table.add_column("measure")
    table.add_column("value", justify="right")
    for k, v in result.items():
        if not isinstance(v, dict):
            table.add_row(k, str(v))
    console.print(table)
    console.print(f"written {OUT}")


if __name__ == "__main__":
    main()
