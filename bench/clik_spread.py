"""Spread of the CLIK-retargeted rows of the golden tables under other CPUs' kernels.

Writes ``tests/expected/clik_spread.csv`` (``--out``): the demo's datasets that are retargeted by
closed-loop inverse kinematics (Kinect fingertips onto the robot hands, MVNX arms onto the KUKA)
run through ``report`` once per CPU-kernel variant in :data:`VARIANTS`, and their rows of the
three golden tables (headline, error curve, retargeting), one CSV row per table row and variant.

Why: on most Kinect frames the fingertips are out of the robot's reach, so the CLIK stops at a
local minimum of a flat valley (a stall, not a convergence); where exactly it stops, and which
restart wins, moves with the last bits of numpy's SIMD ``sin``/``cos`` and OpenBLAS's kernels.
A machine with AVX-512 and one without it gave the same demo an Allegro PCA explained variance
of 80.456 % and 80.480 %.  The golden tables compare these rows within the spread measured here
(``clik_tolerances_from_spread`` in ``tests/expected_tables.py``; ``tests/expected/README.md``).

The variants make this machine take other CPUs' code paths: numpy's dispatch
(``NPY_DISABLE_CPU_FEATURES``) and OpenBLAS's kernel (``OPENBLAS_CORETYPE``).  Each runs the cut
demo cold in its own workspace and subprocess (both are read when numpy loads), on the
embedded cluster with one worker as the test suite runs it.  A run takes about a minute.

Usage: ``python bench/clik_spread.py [--variants ...] [--workspace DIR]``;
``python bench/clik_spread.py --tolerances`` prints the tolerances from the committed CSV.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

REPO = Path(__file__).resolve().parents[1]
for p in (REPO, REPO / "tests"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

from expected_tables import (  # noqa: E402
    EXPECTED,
    clik_datasets,
    clik_tolerances_from_spread,
    left_out,
    tables_from_report,
)

CONFIG = REPO / "configs" / "demo.yaml"
OUT = EXPECTED / "clik_spread.csv"
_NO_AVX512 = "X86_V4 AVX512_ICL AVX512_SPR"
#: CPU-kernel variants: name -> environment.  ``avx2``: a CPU without AVX-512 (numpy's AVX2
#: dispatch, OpenBLAS's Haswell kernels); ``sse42``: an x86-64-v2 CPU (numpy's baseline code,
#: OpenBLAS's Nehalem kernels); ``zen``: OpenBLAS's AMD Zen kernels with numpy's default dispatch.
VARIANTS: dict[str, dict[str, str]] = {
    "default": {},
    "avx2": {"NPY_DISABLE_CPU_FEATURES": _NO_AVX512, "OPENBLAS_CORETYPE": "Haswell"},
    "sse42": {"NPY_DISABLE_CPU_FEATURES": f"X86_V3 {_NO_AVX512}", "OPENBLAS_CORETYPE": "Nehalem"},
    "zen": {"OPENBLAS_CORETYPE": "Zen"},
}
NAME = "clik_spread"


def cut_config(corpus: Path, config: Path = CONFIG) -> dict[str, Any]:
    """The demo config cut to the CLIK-retargeted datasets and their sources, paths into
    ``corpus``, without ``sweep`` and ``generate`` (they do not enter the tables)."""
    cfg = yaml.safe_load(config.read_text())
    clik = clik_datasets(cfg)
    keep = set(clik) | {cfg["datasets"][d]["retarget"]["source"] for d in clik}
    cfg["name"] = NAME
    cfg["datasets"] = {ds: d for ds, d in cfg["datasets"].items() if ds in keep}
    for d in cfg["datasets"].values():
        if "raw" in d:
            d["raw"] = str(corpus / Path(d["raw"]).relative_to("data/raw/demo"))
        if "retarget" in d and "subjects" in d["retarget"]:
            d["retarget"]["subjects"] = str(corpus / "subjects.yaml")
        d["models"] = {m: {k: v for k, v in mc.items() if k not in ("sweep", "generate")}
                       for m, mc in d["models"].items()}
    return cfg


def run_variant(workspace: Path, config: Path, variant: str) -> pd.DataFrame:
    """The cut demo, cold, under ``variant``; its CLIK rows of the three tables."""
    ws = workspace / variant
    ws.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "synpipe", "run", "-c", str(config), "-C", str(ws), "-q",
           "--executor", "dask", "--jobs", "1"]
    subprocess.run(cmd, env={**os.environ, **VARIANTS[variant]}, check=True)
    clik = clik_datasets(yaml.safe_load(config.read_text()))
    parts = []
    for table, df in tables_from_report(ws / "reports" / NAME).items():
        df = df[df.iloc[:, 0].isin(clik)].reset_index(drop=True)
        parts.append(df.assign(table=table, cpu_variant=variant, row=range(len(df))))
    return pd.concat(parts, ignore_index=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--workspace", type=Path, help="keep the workspaces here (default: temporary)")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--tolerances", action="store_true",
                    help="print the tolerances from --out, run nothing")
    args = ap.parse_args()
    if left_out():
        print("the robot hands' URDFs (../shared) are absent: the spread needs them", file=sys.stderr)
        return 2
    if not args.tolerances:
        from typer.testing import CliRunner

        from synpipe.cli import app

        with tempfile.TemporaryDirectory() as tmp:
            ws = args.workspace or Path(tmp)
            corpus = ws / "corpus"
            if not corpus.is_dir():
                r = CliRunner().invoke(app, ["demo", "--size", "small", "--out", str(corpus)])
                if r.exit_code != 0:
                    raise RuntimeError(r.output)
            config = ws / f"{NAME}.yaml"
            config.write_text(yaml.safe_dump(cut_config(corpus), sort_keys=False))
            frames = []
            for v in args.variants:
                print(f"variant {v} ...", file=sys.stderr, flush=True)
                frames.append(run_variant(ws, config, v))
        spread = pd.concat(frames, ignore_index=True)
        first = ["table", "cpu_variant", "row"]
        spread = spread[first + [c for c in spread.columns if c not in first]]
        args.out.parent.mkdir(parents=True, exist_ok=True)
        spread.to_csv(args.out, index=False, float_format="%.10g")
        print(f"wrote {args.out} ({len(spread)} rows)")
    spread = pd.read_csv(args.out)
    print(yaml.safe_dump({t: {"clik": tol} for t, tol in clik_tolerances_from_spread(spread).items()},
                         sort_keys=True, default_flow_style=None, width=200))
    return 0


if __name__ == "__main__":
    sys.exit(main())
