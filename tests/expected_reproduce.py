"""The reproduction table CI re-checks: regenerate (``--write``) or compare with tests/expected/reproduce/.

Runs ``synpipe reproduce --sets-file tests/expected/reproduce/small.yaml`` (the seed configs on the
small demo corpus, fewer epochs) for the configs named in ``tolerances.yaml``'s ``configs`` and
compares our numbers, one row per (config, quantity), with ``small.csv`` by
:func:`expected_tables.compare` (the comparison of the golden tables: deterministic rows to
rounding, neural rows within a relative tolerance each).  ``make reproduce-check`` runs it.

Usage: ``python tests/expected_reproduce.py [--write] [--workspace DIR]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from expected_tables import REPO, compare  # noqa: E402

EXPECTED = REPO / "tests" / "expected" / "reproduce"


def numbers(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per number of the verdict rows: config, quantity (``id:name``), value."""
    out = [{"config": r.config, "quantity": f"{r.id}:{k}", "value": float(v)}
           for r in rows.itertuples(index=False) for k, v in sorted(dict(r.values).items())]
    return pd.DataFrame(out, columns=["config", "quantity", "value"])


def neural_tolerances(table: pd.DataFrame, rtol: float) -> dict[str, dict[str, float]]:
    """``"config/quantity" -> {"value": rtol}`` for the rows of trained models (``compare``'s form)."""
    from synpipe.reproduce.runner import load_paper_values

    neural = {e.id for e in load_paper_values()
              if any(str(s.where.get("model", "")).startswith(("ae", "vae", "cvae", "gplvm"))
                     or s.table in ("grasp_learning",) for s in e.ours.values())}
    return {f"{c}/{q}": {"value": rtol} for c, q in zip(table.config, table.quantity, strict=True)
            if q.partition(":")[0] in neural}


def run_small(workspace: Path, progress: Any = print) -> tuple[pd.DataFrame, pd.DataFrame, Path]:
    """The configs CI affords on the small corpus in ``workspace`` (its ``configs/`` and
    ``data/raw/demo``): the verdict rows, their numbers and the page."""
    from synpipe.reproduce.runner import load_sets_file, reproduce

    tol = yaml.safe_load((EXPECTED / "tolerances.yaml").read_text())
    rows, page = reproduce(workspace, only=tol["configs"],
                           sets_by_config=load_sets_file(EXPECTED / "small.yaml"), progress=progress)
    return rows, numbers(rows), page


def check(table: pd.DataFrame) -> list[str]:
    """The mismatches of ``table`` (:func:`numbers` of a small run) against ``small.csv``."""
    tol = yaml.safe_load((EXPECTED / "tolerances.yaml").read_text())
    expected = pd.read_csv(EXPECTED / "small.csv")
    expected = expected[expected.config.isin(tol["configs"])].reset_index(drop=True)
    section = {"default": tol["default"], "neural": neural_tolerances(expected, float(tol["neural_rtol"]))}
    return compare("reproduction", table, expected, section)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--write", action="store_true", help="overwrite tests/expected/reproduce/small.csv")
    ap.add_argument("--workspace", type=Path, default=REPO, help="where data/raw/demo is (default the repo)")
    args = ap.parse_args()
    _, table, page = run_small(args.workspace)
    if args.write:
        table.to_csv(EXPECTED / "small.csv", index=False, float_format="%.10g")
        print(f"wrote {EXPECTED / 'small.csv'} ({len(table)} rows); page {page}")
        return 0
    problems = check(table)
    for p in problems:
        print(p)
    print(f"{len(table)} numbers compared, {len(problems)} mismatches; page {page}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
