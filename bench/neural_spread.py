"""Spread of the neural rows of the golden tables over training seeds and CPU kernels.

Writes ``tests/expected/neural_spread.csv`` (``--out``): for every neural model of
``configs/demo.yaml`` (kind ae, vae, cvae, gplvm), the numbers the golden tables compare
(:data:`COLUMNS`), trained with every seed in ``--seeds`` and, for seed 0, once more under
every CPU-kernel variant in :data:`VARIANTS` (this machine made to take other CPUs' code paths:
MKL's, ATen's, numpy's and OpenBLAS's other kernels; the kind of change that made ``make test``
fail on a second machine).

How: the small demo corpus is written into a workspace and the demo pipeline is run up to
``split`` for the datasets that have neural models (so the derived recordings and the split are
the demo's own), then each model is trained and evaluated by the ``fit`` / ``evaluate`` stage
functions (:func:`synpipe.models.neural.fit`, :func:`~synpipe.models.neural.evaluate`)
with only ``seed`` changed, and its row of :func:`synpipe.report.tables.headline_table` kept.
It prints how many seed-0 rows reproduce the committed ``tests/expected/`` ones: all of them on
the CPU that wrote the tables (the stage functions are the pipeline's), fewer elsewhere.

The tolerances in ``tests/expected/tolerances.yaml`` are derived from this file by
``neural_tolerances_from_spread`` in ``tests/expected_tables.py`` (``--tolerances`` prints them);
``tests/expected/README.md`` states the rule and why.  Each variant runs in a subprocess (the
kernel choice is made when torch is loaded).  Run it with ``nice``: it trains (seeds + variants)
x 7 models, about 10 s each on one core (the GP-LVM about 60 s).

Usage: ``python bench/neural_spread.py [--seeds 0 1 ... 9] [--workspace DIR]``;
``python bench/neural_spread.py --tolerances`` prints the tolerances from the committed CSV.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

REPO = Path(__file__).resolve().parents[1]
for p in (REPO, REPO / "tests"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

from expected_tables import NEURAL_COLUMNS as COLUMNS  # noqa: E402
from expected_tables import NEURAL_KINDS, neural_tolerances_from_spread  # noqa: E402

CONFIG = REPO / "configs" / "demo.yaml"
EXPECTED = REPO / "tests" / "expected"
OUT = EXPECTED / "neural_spread.csv"
#: CPU-kernel variants: name -> environment, for both numerical stacks a neural row goes through:
#: the AE / VAE / CVAE training runs in NumPy on OpenBLAS (synpipe.core._mlp), the GP-LVM and
#: every decoder evaluation in torch on MKL.  MKL's conditional numerical reproducibility
#: (``MKL_CBWR``) makes its kernels compute as on another CPU, ``ATEN_CPU_CAPABILITY`` picks
#: ATen's vector kernels, ``NPY_DISABLE_CPU_FEATURES`` numpy's dispatch and ``OPENBLAS_CORETYPE``
#: OpenBLAS's kernels (as bench/clik_spread.py): ``avx2`` a CPU without AVX-512 (all four on
#: AVX2 / Haswell); ``compatible`` MKL's generic paths, ATen's unvectorised kernels and numpy's
#: x86-64-v2 baseline with OpenBLAS's Nehalem kernels (an old CPU); ``sse4`` MKL limited to
#: SSE4.2 with OpenBLAS's AMD Zen kernels.  (``MKL_ENABLE_INSTRUCTIONS=AVX2`` alone gives the
#: default bits here.)
_NO_AVX512 = "X86_V4 AVX512_ICL AVX512_SPR"
VARIANTS: dict[str, dict[str, str]] = {
    "default": {},
    "avx2": {"MKL_CBWR": "AVX2", "ATEN_CPU_CAPABILITY": "avx2", "NPY_DISABLE_CPU_FEATURES": _NO_AVX512,
             "OPENBLAS_CORETYPE": "Haswell"},
    "compatible": {"MKL_CBWR": "COMPATIBLE", "ATEN_CPU_CAPABILITY": "default",
                   "NPY_DISABLE_CPU_FEATURES": f"X86_V3 {_NO_AVX512}", "OPENBLAS_CORETYPE": "Nehalem"},
    "sse4": {"MKL_ENABLE_INSTRUCTIONS": "SSE4_2", "ATEN_CPU_CAPABILITY": "default",
             "OPENBLAS_CORETYPE": "Zen"},
}
NAME = "neural_spread"


def neural_models(config: Path = CONFIG) -> list[tuple[str, str]]:
    """(dataset, model) of every neural model of a pipeline config, sorted."""
    cfg = yaml.safe_load(config.read_text())
    return sorted((ds, m) for ds, d in cfg["datasets"].items()
                  for m, mc in (d.get("models") or {}).items() if mc.get("kind") in NEURAL_KINDS)


def cut_config(config: Path = CONFIG) -> dict[str, Any]:
    """``config`` cut to the datasets with neural models, and to those models (no sweep,
    generate or grasp simulation: they do not enter the tables)."""
    cfg = yaml.safe_load(config.read_text())
    keep = {ds for ds, _ in neural_models(config)}
    cfg["name"] = NAME
    cfg["datasets"] = {ds: d for ds, d in cfg["datasets"].items() if ds in keep}
    for d in cfg["datasets"].values():
        d.pop("grasp", None)
        d["models"] = {m: {k: v for k, v in mc.items() if k not in ("sweep", "generate")}
                       for m, mc in d["models"].items() if mc.get("kind") in NEURAL_KINDS}
    return cfg


def prepare(workspace: Path) -> Path:
    """Write the small demo corpus into ``workspace`` and run the cut demo up to ``split``."""
    from typer.testing import CliRunner

    from synpipe.cli import app

    runner = CliRunner()
    corpus = workspace / "data" / "raw" / "demo"
    if not corpus.is_dir():
        r = runner.invoke(app, ["demo", "--size", "small", "--out", str(corpus)])
        if r.exit_code != 0:
            raise RuntimeError(r.output)
    path = workspace / f"{NAME}.yaml"
    path.write_text(yaml.safe_dump(cut_config(), sort_keys=False))
    r = runner.invoke(app, ["split", "--config", str(path), "-C", str(workspace)])
    if r.exit_code != 0:
        raise RuntimeError(r.output)
    return path


def stage_output(workspace: Path, instance: str, name: str) -> Path:
    """The cached output file ``name`` of stage ``instance`` (from the workspace's lock file)."""
    processed = workspace / "data" / "processed"
    lock = yaml.safe_load((processed / "locks" / f"{NAME}.lock.yaml").read_text())
    key = lock["stages"][instance]["key"]
    return processed / "objects" / key[:2] / key / name


def train_row(workspace: Path, config: Path, dataset: str, model: str, seed: int) -> dict[str, Any]:
    """Train and evaluate one neural model with ``seed``; its headline row (COLUMNS and counts)."""
    from rich.console import Console

    from synpipe.config import load_config
    from synpipe.engine.context import StageContext
    from synpipe.io.model_store import load_model
    from synpipe.models.neural import evaluate as evaluate_neural
    from synpipe.models.neural import fit as fit_neural
    from synpipe.report.tables import headline_table

    mc = load_config(config).datasets[dataset].models[model].model_dump(mode="json")
    mc["seed"] = seed
    inputs = {"recordings": stage_output(workspace, f"derive:{dataset}", "recordings.h5"),
              "split": stage_output(workspace, f"split:{dataset}", "split.json")}
    quiet = Console(file=open(os.devnull, "w"))  # closed with the process
    with tempfile.TemporaryDirectory() as tmp:
        fit_out, eval_out = Path(tmp) / "fit", Path(tmp) / "evaluate"
        fit_out.mkdir()
        eval_out.mkdir()
        ctx = StageContext(instance=f"fit:{dataset}/{model}", vars={"dataset": dataset, "model": model},
                           inputs=inputs, raw_files={}, params={}, cosmetic={}, out=fit_out,
                           console=quiet)
        fit_neural(ctx, mc)
        ctx = StageContext(instance=f"evaluate:{dataset}/{model}",
                           vars={"dataset": dataset, "model": model},
                           inputs={**inputs, "model": fit_out / "model.npz"}, raw_files={},
                           params={}, cosmetic={}, out=eval_out, console=quiet)
        evaluate_neural(ctx, load_model(fit_out / "model.npz"))
        row = headline_table(pd.read_parquet(eval_out / "metrics.parquet")).iloc[0]
    return {"dataset": dataset, "model": model, "seed": seed,
            **{c: float(row[c]) for c in COLUMNS},
            "n_synergies": int(row["n_synergies"]), "n_train": int(row["n_train"]),
            "n_test": int(row["n_test"])}


def _worker(args: argparse.Namespace) -> int:
    """Train every neural model for ``--seeds``; JSON rows on stdout."""
    import torch

    rows = []
    for ds, m in neural_models():
        for seed in args.seeds:
            rows.append({**train_row(args.workspace, args.config, ds, m, seed),
                         "variant": args.variant,
                         "cpu_capability": torch.backends.cpu.get_cpu_capability()})
            print(f"  {args.variant} {ds}/{m} seed {seed}: test_mse {rows[-1]['test_mse']:.6g}",
                  file=sys.stderr, flush=True)
    print(json.dumps(rows))
    return 0


def summary(spread: pd.DataFrame) -> pd.DataFrame:
    """Per (model, column): seed mean, largest relative deviation from it, the tolerance, and the
    relative change of seed 0 under each CPU variant."""
    tol = neural_tolerances_from_spread(spread)
    rows = []
    seeds = spread[spread.variant == "default"]
    for (ds, m), g in seeds.groupby(["dataset", "model"], sort=True):
        base = g[g.seed == 0].iloc[0]
        for c in COLUMNS:
            x = g[c].to_numpy(float)
            row = {"model": f"{ds}/{m}", "column": c, "seed_mean": x.mean(),
                   "seed_min": x.min(), "seed_max": x.max(),
                   "max_rel_dev": float(np.max(np.abs(x - x.mean())) / abs(x.mean())),
                   "rtol": tol[f"{ds}/{m}"][c]}
            for v in spread.variant.unique():
                if v == "default":
                    continue
                other = spread[(spread.variant == v) & (spread.dataset == ds) & (spread.model == m)
                               & (spread.seed == 0)]
                if len(other):
                    row[f"{v}_rel_change"] = float(other[c].iloc[0] / base[c] - 1.0)
            rows.append(row)
    return pd.DataFrame(rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--workspace", type=Path, help="keep the workspace here (default: temporary)")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--append", action="store_true", help="keep the rows of other variants "
                    "already in --out (e.g. to add a CPU variant without retraining the seeds)")
    ap.add_argument("--tolerances", action="store_true",
                    help="print the tolerances and the summary from --out, train nothing")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--variant", default="default", help=argparse.SUPPRESS)
    ap.add_argument("--config", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        return _worker(args)
    if not args.tolerances:
        with tempfile.TemporaryDirectory() as tmp:
            ws = args.workspace or Path(tmp)
            ws.mkdir(parents=True, exist_ok=True)
            config = prepare(ws)
            rows: list[dict[str, Any]] = []
            for v in args.variants:
                seeds = args.seeds if v == "default" else [s for s in args.seeds if s == 0]
                if not seeds:
                    continue
                cmd = [sys.executable, __file__, "--worker", "--variant", v, "--workspace", str(ws),
                       "--config", str(config), "--seeds", *map(str, seeds)]
                out = subprocess.run(cmd, env={**os.environ, **VARIANTS[v]}, check=True,
                                     stdout=subprocess.PIPE, text=True).stdout
                rows += json.loads(out.strip().splitlines()[-1])
                # kept in the workspace too: an hour of training is not lost to a later error
                (ws / f"{NAME}_{v}_{'_'.join(map(str, seeds))}.json").write_text(json.dumps(rows))
        spread = pd.DataFrame(rows)
        if args.append and args.out.is_file():  # keep the other rows of defined variants
            old = pd.read_csv(args.out)
            done = set(zip(spread.variant, spread.seed, strict=True))
            keep = old.variant.isin(list(VARIANTS)) & np.array(
                [(v, s) not in done for v, s in zip(old.variant, old.seed, strict=True)], dtype=bool)
            spread = pd.concat([old[keep], spread], ignore_index=True)
            spread = spread.sort_values(["variant", "dataset", "model", "seed"], key=lambda c: (
                c.map(list(VARIANTS).index) if c.name == "variant" else c), kind="stable")
        args.out.parent.mkdir(parents=True, exist_ok=True)
        spread.to_csv(args.out, index=False, float_format="%.10g")
        print(f"wrote {args.out} ({len(spread)} rows)")
        expected = pd.read_csv(EXPECTED / "demo_small_headline.csv")
        base = spread[(spread.variant == "default") & (spread.seed == 0)]
        if not len(base):
            base = spread[spread.seed == 0].drop_duplicates(["dataset", "model"])
        merged = base.merge(expected, on=["dataset", "model"], suffixes=("", "_expected"))
        for c in COLUMNS:
            same = np.isclose(merged[c], merged[f"{c}_expected"], rtol=1e-9, atol=0)
            print(f"seed 0 reproduces tests/expected/ {c}: {int(same.sum())} of {len(merged)} rows")
    spread = pd.read_csv(args.out)
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(summary(spread).to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    print(yaml.safe_dump({"neural": neural_tolerances_from_spread(spread)}, sort_keys=True,
                         default_flow_style=None, width=200))
    return 0


if __name__ == "__main__":
    sys.exit(main())
