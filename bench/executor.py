"""Executor benchmark: ``make bench`` -> reports/bench/executor.json and a table.

Measured in one run on this machine, each number beside the one it is compared with:
- the whole demo config on the small demo corpus (``--size full`` for the 588 + 911 recordings),
  cold, on the embedded Dask cluster and on ``--executor serial``: wall time and CPU seconds
  (this process's children: synpipe and its workers), and the critical path, the longest chain
  of instance times through the stage DAG (from the serial run's timeline in the lock file);
- a no-op run (nothing changed) against the cold run, both on the embedded cluster;
- scheduling cost per item of ``StageContext.map`` on the cluster (chunks of recordings as tasks
  of a task) against Dask's own no-op task (``client.map`` of a function that returns at once);
- peak memory of the PCA fit (``synpipe fit``, serial, one process, upstream cached) on the
  bimanual corpus and on a 10x copy of it made of symbolic links;
- ``data/processed`` against the raw data, each file counted once (hard links);
- the cost of the machinery: a cold PCA-only run (the two PCA models of the bimanual dataset)
  on the full bimanual corpus (588 MMM files), through ``fit`` and through ``report``, on each
  executor, against ``bench/bare_pca.py`` doing the bare work on the same bytes (a regex/numpy
  parse, gap filling, one Savitzky-Golay call per recording, the two PCA fits).  Both sides
  are whole processes timed by the same rule: user + system CPU seconds of the process and
  everything it waited for, interpreter start and imports included.
No timing is asserted anywhere: the numbers are reported as they come.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rich.console import Console
from rich.table import Table

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "reports" / "bench" / "executor.json"
BUILD = REPO / "build" / "bench_executor"
SYNPIPE = [sys.executable, "-m", "synpipe"]


def run_timed(cmd: list[str], env: dict[str, str] | None = None) -> dict[str, float]:
    """Wall seconds and the CPU seconds (user + system) of ``cmd`` and everything it waited for."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env={**os.environ, **(env or {})})
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu}


def peak_rss_mb(cmd: list[str], env: dict[str, str]) -> float:
    """Peak resident memory (MB) of the largest process of ``cmd`` (a fresh interpreter measures it)."""
    code = ("import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, "
            "stdout=subprocess.DEVNULL); print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    out = subprocess.run([sys.executable, "-c", code, *cmd], check=True, capture_output=True, text=True,
                         env={**os.environ, **env}).stdout
    return int(out.strip().splitlines()[-1]) / 1024


def workspace(name: str, corpus: Path) -> Path:
    ws = BUILD / name
    shutil.rmtree(ws, ignore_errors=True)
    (ws / "data" / "raw").mkdir(parents=True)
    shutil.copytree(REPO / "configs", ws / "configs")
    os.symlink(corpus, ws / "data" / "raw" / "demo")
    return ws


def critical_path(ws: Path, config: Path) -> tuple[float, list[str]]:
    """The longest chain of instance times (the lock file's timeline) through the stage DAG."""
    from synpipe.config import load_config
    from synpipe.engine.runner import Pipeline, Workspace

    cfg = load_config(config).resolve_paths(ws)
    pipe = Pipeline(cfg, Workspace(ws, console=Console(quiet=True)))
    secs = {k: float(v["ran"]["seconds"]) for k, v in pipe.lock.items() if "ran" in v}
    best: dict[str, tuple[float, list[str]]] = {}
    for inst in pipe.instances:  # upstream first
        ups = [best[u] for u in inst.upstream if u in best]
        t, chain = max(ups, default=(0.0, []))
        best[inst.id] = (t + secs.get(inst.id, 0.0), [*chain, inst.id])
    return max(best.values())


def dask_overheads(n: int = 2000) -> dict[str, float]:
    """ms per item: Dask's no-op task against synpipe's per-recording map of a no-op."""
    from distributed import Client, LocalCluster

    from synpipe.engine.executor import LOCALHOST, dask_map

    with LocalCluster(n_workers=2, threads_per_worker=1, host=LOCALHOST,
                      dashboard_address=f"{LOCALHOST}:0") as cluster, Client(cluster) as client:
        client.gather(client.map(_noop, range(10), pure=False))  # warm
        t0 = time.perf_counter()
        client.gather(client.map(_noop, range(n), pure=False))
        dask_ms = (time.perf_counter() - t0) / n * 1e3
        client.submit(dask_map, _noop, list(range(10)), pure=False).result()
        t0 = time.perf_counter()
        client.submit(dask_map, _noop, list(range(n)), pure=False).result()
        ours_ms = (time.perf_counter() - t0) / n * 1e3
    return {"dask_noop_task_ms": dask_ms, "synpipe_map_item_ms": ours_ms, "items": n}


def _noop(x: Any) -> Any:
    return x


def fit_memory(corpus: Path, copies: int) -> float:
    """Peak RSS (MB) of ``synpipe fit`` of a PCA on ``copies`` x the bimanual recordings (symlinks)."""
    ws = BUILD / f"fit_x{copies}"
    shutil.rmtree(ws, ignore_errors=True)
    raw = ws / "raw"
    raw.mkdir(parents=True)
    for c in range(copies):
        d = raw / f"copy{c:02d}"
        d.mkdir()
        for f in sorted((corpus / "bimanual").iterdir()):
            os.symlink(f, d / f.name)
    demo = yaml.safe_load((REPO / "configs" / "demo.yaml").read_text())
    bim = demo["datasets"]["bimanual"]
    cfg = {"name": "fitmem", "jobs": 1, "datasets": {"bimanual": {
        "raw": str(raw), "joints": bim.get("joints"),
        "models": {"pca_pos": {"kind": "pca", "features": "posture", "n_synergies": 5}}}}}
    cfg_path = ws / "fit.yaml"
    cfg_path.write_text(yaml.safe_dump(cfg))
    env = {"SYNPIPE_EXECUTOR": "serial"}
    subprocess.run([*SYNPIPE, "split", "-c", str(cfg_path), "-C", str(ws)], check=True,
                   stdout=subprocess.DEVNULL, env={**os.environ, **env})
    return peak_rss_mb([*SYNPIPE, "fit", "-c", str(cfg_path), "-C", str(ws), "--force", "fit"], env)


BIMANUAL_JOINTS = ["LSx_joint", "LSy_joint", "LSz_joint", "LEx_joint", "LEz_joint", "LWx_joint",
                   "LWy_joint", "RSx_joint", "RSy_joint", "RSz_joint", "REx_joint", "REz_joint",
                   "RWx_joint", "RWy_joint"]


def median_run(cmd: list[str], env: dict[str, str] | None = None, fresh: Path | None = None,
               repeats: int = 3) -> dict[str, float]:
    """:func:`run_timed` ``repeats`` times (``fresh`` emptied of its cache before each: cold
    runs), the median of each measure: on a shared machine one cold run of 20 CPU-seconds
    varied by +-20 % here."""
    runs = []
    for _ in range(repeats):
        if fresh is not None:
            shutil.rmtree(fresh / "data", ignore_errors=True)
            shutil.rmtree(fresh / "reports", ignore_errors=True)
        runs.append(run_timed(cmd, env))
    return {k: float(np.median([r[k] for r in runs])) for k in runs[0]} | {"repeats": repeats}


def pca_only_against_bare(bimanual: Path) -> dict[str, Any]:
    """CPU seconds of cold PCA-only runs against the bare work on the same files (medians of 3)."""
    out: dict[str, Any] = {"files": len(list(bimanual.glob("*.xml")))}
    bare = [sys.executable, str(REPO / "bench" / "bare_pca.py"), str(bimanual)]
    out["bare"] = median_run(bare)
    out["bare_xml"] = median_run([*bare, "--xml"])
    cfg = {"name": "pcaonly", "datasets": {"bimanual": {
        "raw": str(bimanual), "joints": BIMANUAL_JOINTS, "models": {
            "pca_pos": {"kind": "pca", "features": "posture", "n_synergies": 5},
            "pca_posvel": {"kind": "pca", "features": "posture_velocity", "n_synergies": 10,
                           "standardize": True}}}}}
    for executor in ("dask", "serial"):
        for target in ("fit", "run"):
            ws = BUILD / f"pcaonly_{executor}_{target}"
            shutil.rmtree(ws, ignore_errors=True)
            ws.mkdir(parents=True)
            (ws / "pca.yaml").write_text(yaml.safe_dump(cfg))
            out[f"{executor}_{target}"] = median_run(
                [*SYNPIPE, target, "-c", str(ws / "pca.yaml"), "-C", str(ws)],
                {"SYNPIPE_EXECUTOR": executor}, fresh=ws)
    out["one_recording"] = one_recording_read(BUILD / "pcaonly_serial_fit")
    return out


def one_recording_read(ws: Path) -> dict[str, float]:
    """Reading one recording of derive's store (what a per-recording task does) against
    reading all of them (with and without their metadata), and writing them all to a store
    again, in ms (best of 5, wall), and the store's size."""
    from foundation import best_of  # bench/ is this script's folder

    from synpipe.io.store import iter_recordings, read_recordings, write_recordings

    lock = yaml.safe_load((ws / "data/processed/locks/pcaonly.lock.yaml").read_text())
    key = lock["stages"]["derive:bimanual"]["key"]
    store = ws / "data/processed/objects" / key[:2] / key / "recordings.h5"
    recs = read_recordings(store)
    ids = [r.id for r in recs]
    one = best_of(lambda: next(iter_recordings(store, [ids[len(ids) // 2]])), repeats=5)
    every = best_of(lambda: read_recordings(store), repeats=5)
    bare = best_of(lambda: list(iter_recordings(store, meta=False)), repeats=5)
    copy = BUILD / "store_copy.h5"
    write = best_of(lambda: write_recordings(copy, recs), repeats=5)
    copy.unlink()
    return {"recordings": len(ids), "store_mb": store.stat().st_size / 1e6,
            "one_ms": one * 1e3, "all_ms": every * 1e3, "all_without_meta_ms": bare * 1e3,
            "write_all_ms": write * 1e3}



def main() -> None:
    from synpipe.engine.gc import disk_bytes  # each file once (hard links)

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", choices=["small", "full"], default="small")
    ap.add_argument("--skip-memory", action="store_true", help="leave out the 10x fit (minutes)")
    ap.add_argument("--only-machinery", action="store_true",
                    help="only the PCA-only runs against the bare work (a minute); the other "
                         "numbers of reports/bench/executor.json are kept")
    args = ap.parse_args()
    BUILD.mkdir(parents=True, exist_ok=True)
    full = BUILD / "corpus_full"
    if not full.exists():
        subprocess.run([*SYNPIPE, "demo", "--size", "full", "--out", str(full)], check=True,
                       stdout=subprocess.DEVNULL)
    machinery = pca_only_against_bare(full / "bimanual")
    if args.only_machinery:
        result = json.loads(OUT.read_text()) if OUT.exists() else {}
        result["machinery"] = machinery
        OUT.parent.mkdir(parents=True, exist_ok=True)
        OUT.write_text(json.dumps(result, indent=1) + "\n")
        machinery_table(machinery)
        print(f"written {OUT}")
        return
    corpus = BUILD / f"corpus_{args.size}"
    if not corpus.exists():
        subprocess.run([*SYNPIPE, "demo", "--size", args.size, "--out", str(corpus)], check=True,
                       stdout=subprocess.DEVNULL)
    result: dict[str, Any] = {"machine": platform.platform(), "cpus": os.cpu_count(), "size": args.size}
    runs = {}
    for name, env in (("dask", {"SYNPIPE_EXECUTOR": "dask"}), ("serial", {"SYNPIPE_EXECUTOR": "serial"})):
        ws = workspace(name, corpus)
        runs[name] = run_timed([*SYNPIPE, "run", "-c", str(ws / "configs/demo.yaml"), "-C", str(ws)], env)
        if name == "dask":
            runs["dask_noop"] = run_timed([*SYNPIPE, "run", "-c", str(ws / "configs/demo.yaml"), "-C",
                                           str(ws)], env)
            raw_bytes = disk_bytes(corpus)
            result["processed_mb"] = disk_bytes(ws / "data" / "processed") / 1e6
            result["raw_mb"] = raw_bytes / 1e6
        if name == "serial":
            path, chain = critical_path(ws, ws / "configs/demo.yaml")
            result["critical_path_s"], result["critical_chain"] = path, chain
    result["runs"] = runs
    result["machinery"] = machinery
    result["overheads"] = dask_overheads()
    if not args.skip_memory:
        result["fit_peak_mb"] = {"x1": fit_memory(corpus, 1), "x10": fit_memory(corpus, 10)}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=1) + "\n")

    t = Table(title=f"executor, demo config on the {args.size} corpus ({os.cpu_count()} CPUs)")
    for col in ("measure", "synpipe", "compared with", "ratio"):
        t.add_column(col)
    d, s, n = runs["dask"], runs["serial"], runs["dask_noop"]
    cp = result["critical_path_s"]
    t.add_row("cold run, embedded cluster: wall", f"{d['wall_s']:.1f} s", f"serial {s['wall_s']:.1f} s",
              f"{d['wall_s'] / s['wall_s']:.2f}")
    t.add_row("cold run, embedded cluster: CPU", f"{d['cpu_s']:.1f} s", f"serial {s['cpu_s']:.1f} s",
              f"{d['cpu_s'] / s['cpu_s']:.2f}")
    t.add_row("cold run, embedded cluster: wall", f"{d['wall_s']:.1f} s", f"critical path {cp:.1f} s",
              f"{d['wall_s'] / cp:.2f}")
    t.add_row("no-op run: wall", f"{n['wall_s']:.1f} s", f"cold {d['wall_s']:.1f} s",
              f"{n['wall_s'] / d['wall_s']:.3f}")
    o = result["overheads"]
    t.add_row("per-recording map, per item", f"{o['synpipe_map_item_ms']:.2f} ms",
              f"Dask no-op task {o['dask_noop_task_ms']:.2f} ms",
              f"{o['synpipe_map_item_ms'] / o['dask_noop_task_ms']:.2f}")
    t.add_row("data/processed vs raw", f"{result['processed_mb']:.1f} MB", f"raw {result['raw_mb']:.1f} MB",
              f"{result['processed_mb'] / result['raw_mb']:.2f}")
    if "fit_peak_mb" in result:
        m = result["fit_peak_mb"]
        t.add_row("PCA fit peak memory, 10x corpus", f"{m['x10']:.0f} MB", f"1x {m['x1']:.0f} MB",
                  f"{m['x10'] / m['x1']:.2f}")
    Console().print(t)
    machinery_table(machinery)
    print(f"written {OUT}")


def machinery_table(m: dict[str, Any]) -> None:
    t = Table(title=f"cost of the machinery: cold PCA-only runs on {m['files']} MMM files, CPU s "
                    "(user + system, whole processes, medians of 3)")
    bare, bare_xml = m["bare"]["cpu_s"], m["bare_xml"]["cpu_s"]
    for col in ("run", "synpipe", f"bare work {bare:.1f} (regex)", f"bare {bare_xml:.1f} (XML parser)"):
        t.add_column(col)
    for executor in ("dask", "serial"):
        for target, what in (("fit", "ingest .. fit"), ("run", "ingest .. report")):
            cpu = m[f"{executor}_{target}"]["cpu_s"]
            t.add_row(f"{what}, {'embedded cluster' if executor == 'dask' else 'serial'}",
                      f"{cpu:.1f}", f"{cpu / bare:.1f}x", f"{cpu / bare_xml:.1f}x")
    Console().print(t)
    o = m["one_recording"]
    print(f"one recording of derive's store ({o['recordings']} recordings, {o['store_mb']:.0f} MB): "
          f"{o['one_ms']:.2f} ms against {o['all_ms']:.0f} ms for all of them "
          f"({o['all_without_meta_ms']:.0f} ms without their metadata); writing them all "
          f"{o['write_all_ms']:.0f} ms")


if __name__ == "__main__":
    main()
