"""The tables CI reproduces: regenerate (``make tables``) or compare with ``tests/expected/``.

The headline tables of the report are computed from ``metrics.parquet`` by
:mod:`synpipe.report.tables` (the retargeting table is the report's ``retarget.parquet``);
a run on the small demo corpus is compared with the committed copy within the tolerances in
``tests/expected/tolerances.yaml``: to rounding for the deterministic models, and for the rows
of the neural models (trained: their numbers move with a CPU's BLAS kernels) within a relative
tolerance per (dataset/model, column) derived from their spread over training seeds
(:func:`neural_tolerances_from_spread`), and for the CLIK-retargeted datasets from their spread
over CPU-kernel variants (:func:`clik_tolerances_from_spread`; ``tests/expected/README.md``).

Usage: ``python tests/expected_tables.py --write`` (what ``make tables`` runs).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

REPO = Path(__file__).resolve().parents[1]
EXPECTED = REPO / "tests" / "expected"
TOLERANCES = EXPECTED / "tolerances.yaml"


#: The demo datasets that need the robot hands' URDFs from ../shared (the SVH's is GPL, not in
#: the project).
HAND_DATASETS = ("kinect_svh", "grasps_svh", "vmp_svh", "kinect_shadow", "kinect_allegro")
HAND_URDF = (REPO.parent / "shared" / "data" / "real" / "reference" / "robot_hands" / "schunk_svh"
            / "schunk_svh_hand_right.urdf")


def left_out() -> tuple[str, ...]:
    """Demo datasets left out on this machine (as `make demo` does): the URDF hands' without ../shared."""
    return () if HAND_URDF.is_file() else HAND_DATASETS


def run_small_demo(workspace: Path) -> Path:
    """Write the small demo corpus into ``workspace`` and run the demo pipeline there."""
    from typer.testing import CliRunner

    from synpipe.cli import app

    runner = CliRunner()
    corpus = workspace / "data" / "raw" / "demo"
    r = runner.invoke(app, ["demo", "--size", "small", "--out", str(corpus)])
    if r.exit_code != 0:
        raise RuntimeError(r.output)
    without = [a for d in left_out() for a in ("--without", d)]
    # on the embedded Dask cluster, as `make demo` runs it (the suite's default is serial), with
    # one worker: under `make test` the other pytest worker has the second core.  Fresh-clone
    # `make test` in one loaded hour: 631 s this way, 652 s with two workers, 651 s serial
    r = runner.invoke(app, ["run", "--config", str(REPO / "configs" / "demo.yaml"),
                            "-C", str(workspace), "--executor", "dask", "--jobs", "1", *without])
    if r.exit_code != 0:
        raise RuntimeError(r.output)
    return workspace / "reports" / "demo"


def tables_from_metrics(metrics: pd.DataFrame) -> dict[str, pd.DataFrame]:
    from synpipe.report.tables import error_curve_table, headline_table

    return {"headline": headline_table(metrics), "error_curve": error_curve_table(metrics)}


def tables_from_report(report: Path) -> dict[str, pd.DataFrame]:
    """The headline and error-curve tables, and the retargeting table of the report."""
    tables = tables_from_metrics(pd.read_parquet(report / "metrics.parquet"))
    tables["retarget"] = pd.read_parquet(report / "retarget.parquet")
    return tables


#: Model kinds whose numbers come from training (compared within their measured seed spread).
NEURAL_KINDS = ("ae", "vae", "cvae", "gplvm")
#: Their columns that depend on training; the counts (n_*) do not and stay exact.
NEURAL_COLUMNS = ("explained_variance_pct", "test_explained_variance_pct", "test_mse",
                  "test_error_pct")
#: A neural tolerance is this many times the largest relative deviation from the seed mean.
NEURAL_FACTOR = 3.0


def neural_tolerances_from_spread(spread: pd.DataFrame,
                                  factor: float = NEURAL_FACTOR) -> dict[str, dict[str, float]]:
    """``"dataset/model"`` -> column -> relative tolerance, from the measured seed spread.

    Parameters
    ----------
    spread : DataFrame
        ``tests/expected/neural_spread.csv`` (``bench/neural_spread.py``): one row per
        (dataset, model, seed, variant) with the :data:`NEURAL_COLUMNS`.

    Returns
    -------
    tolerances : dict
        ``factor`` x the largest relative deviation from the mean over the seeds (variant
        ``default``), rounded up to two significant digits.  Two runs that each lie as far
        from the mean as the farthest seed differ by at most twice that deviation; the third
        share allows for the few seeds underestimating the spread.
    """
    seeds = spread[spread.variant == "default"]
    out: dict[str, dict[str, float]] = {}
    for (ds, m), g in seeds.groupby(["dataset", "model"], sort=True):
        out[f"{ds}/{m}"] = {}
        for c in NEURAL_COLUMNS:
            x = g[c].to_numpy(dtype=float)
            dev = float(np.max(np.abs(x - x.mean())) / abs(x.mean()))
            out[f"{ds}/{m}"][c] = _round_up(factor * dev)
    return out


#: The retargeted datasets whose joints come from CLIK (their retargeting row has a tolerance in
#: mm or deg; a joint map's says ``exact``): Kinect fingertips onto robot hands, MVNX arms onto the
#: KUKA.  Most Kinect fingertips are out of the hands' reach, so the CLIK stops in flat valleys
#: where the last bits of a CPU's kernels move the stopping point (bench/clik_spread.py).
CLIK_FACTOR = 3.0
#: the columns that name a table's row (its first two; compare() keys the tolerances by them)
_KEY = ("dataset", "model")
_KEYS = {"retarget": ("dataset", "source")}


def clik_datasets(config: dict[str, Any]) -> list[str]:
    """The datasets of ``config`` (a parsed pipeline YAML) retargeted by CLIK, sorted: those
    whose row of the committed retargeting table has a numeric tolerance."""
    rt = pd.read_csv(EXPECTED / "demo_small_retarget.csv")
    clik = set(rt.dataset[rt.tolerance.astype(str) != "exact"])
    return sorted(d for d in config["datasets"] if d in clik)


def clik_tolerances_from_spread(spread: pd.DataFrame, tolerances: dict[str, Any] | None = None,
                                factor: float = CLIK_FACTOR) -> dict[str, dict[str, dict[str, float]]]:
    """table -> ``"key/key"`` -> column -> relative tolerance, from the CPU-kernel spread.

    Parameters
    ----------
    spread : DataFrame
        ``tests/expected/clik_spread.csv`` (``bench/clik_spread.py``): the CLIK rows of each
        table (``table``), once per CPU-kernel variant (``cpu_variant``; ``row``: the row's
        place among its table's CLIK rows).
    tolerances : dict, optional
        ``tolerances.yaml`` (default: the committed one): its exact columns (rtol 0, the counts)
        get no tolerance here, and none is given where the table's default already covers the
        spread.

    Returns
    -------
    tolerances : dict
        For every numeric column: ``factor`` x the largest relative deviation of a variant from
        the variants' mean over the rows of one table key (a dataset/model, or dataset/source),
        rounded up to two significant digits; none for a row whose variants agree within the
        table's default tolerance (a full-rank reconstruction error of 1e-14 is rounding noise).
        A value whose variants' mean is 0 uses the largest absolute value instead.
    """
    tol = tolerances if tolerances is not None else yaml.safe_load(TOLERANCES.read_text())
    out: dict[str, dict[str, dict[str, float]]] = {}
    for table, g in spread.groupby("table", sort=True):
        g = g.dropna(axis=1, how="all")
        default, atol = (tol[table].get("default", {"rtol": 1e-6, "atol": 1e-9})[k] for k in ("rtol", "atol"))
        cols = [c for c in g.columns if c not in ("table", "cpu_variant", "row", *_KEYS.get(table, _KEY))
                and pd.api.types.is_numeric_dtype(g[c])
                and tol[table].get(c, {}).get("rtol", default) != 0]
        k0, k1 = _KEYS.get(table, _KEY)
        keys = g[k0].astype(str) + "/" + g[k1].astype(str)
        per_key: dict[str, dict[str, float]] = {}
        for _row, r in g.groupby("row", sort=True):
            key = keys[r.index[0]]
            for c in cols:
                x = r[c].to_numpy(dtype=float)
                x = x[~np.isnan(x)]
                if not x.size or np.allclose(x, x.mean(), rtol=default, atol=atol):
                    continue  # within the table's default (at full rank an error is rounding noise)
                scale = abs(x.mean()) or float(np.max(np.abs(x)))
                dev = float(np.max(np.abs(x - x.mean())) / scale) if scale else 0.0
                per_key.setdefault(key, {})
                per_key[key][c] = max(per_key[key].get(c, 0.0), dev)
        rounded = {k: {c: _round_up(factor * d) for c, d in sorted(cs.items()) if factor * d > default}
                   for k, cs in sorted(per_key.items())}
        out[str(table)] = {k: cs for k, cs in rounded.items() if cs}
    return out


def _round_up(x: float) -> float:
    """``x`` rounded up to two significant digits."""
    if x <= 0:
        return 0.0
    e = int(np.floor(np.log10(x))) - 1
    return float(np.round(np.ceil(x / 10.0 ** e - 1e-9) * 10.0 ** e, 12))


def compare(name: str, actual: pd.DataFrame, expected: pd.DataFrame,
            tol: dict[str, Any]) -> list[str]:
    """Mismatches between two tables, one readable line each (empty when they agree).

    ``tol`` is the table's section of ``tolerances.yaml``: per column ``{rtol, atol}``
    (``default`` for numeric columns not listed) and, under ``neural`` and ``clik`` (disjoint
    rows: trained models, CLIK-retargeted datasets), relative tolerances per ``"dataset/model"``
    (``"dataset/source"`` in the retargeting table) and column that replace the rtol for that
    row's listed columns (a neural one with atol 0, a CLIK one with the column's atol).
    """
    problems = []
    if left_out():  # compare what this machine can run
        expected = expected[~expected.iloc[:, 0].isin(left_out())].reset_index(drop=True)
    if list(actual.columns) != list(expected.columns):
        return [f"{name}: expected columns {list(expected.columns)}, got {list(actual.columns)}"]
    if len(actual) != len(expected):
        return [f"{name}: expected {len(expected)} rows, got {len(actual)}"]
    default = tol.get("default", {"rtol": 1e-6, "atol": 1e-9})
    neural: dict[str, dict[str, float]] = tol.get("neural") or {}
    clik: dict[str, dict[str, float]] = tol.get("clik") or {}
    spread = {**neural, **clik}  # per row and column: a relative tolerance
    rows = [f"{d}/{m}" for d, m in zip(expected.iloc[:, 0], expected.iloc[:, 1], strict=True)]
    for col in expected.columns:
        a, e = actual[col].to_numpy(), expected[col].to_numpy()
        if pd.api.types.is_numeric_dtype(expected[col]):
            # nullable integer columns (a count that is undefined for a model) hold <NA>
            a = pd.to_numeric(actual[col], errors="coerce").astype("Float64").to_numpy(
                float, na_value=np.nan)
            t = tol.get(col, default)
            rtol = np.array([spread.get(r, {}).get(col, t["rtol"]) for r in rows], dtype=float)
            # a neural tolerance is relative only; a CLIK one keeps the table's atol, under which
            # a full-rank reconstruction error (1e-14, rounding noise) passes as before
            atol = np.array([0.0 if col in neural.get(r, {}) else t["atol"] for r in rows])
            bad = ~np.isclose(a.astype(float), e.astype(float), rtol=rtol, atol=atol,
                             equal_nan=True)  # NaN: a column that does not apply to the row
        else:
            bad = a.astype(str) != e.astype(str)
        for i in np.flatnonzero(bad):
            line = (f"{name} row {i} ({actual.iloc[i, 0]}, {actual.iloc[i, 1]}) {col}: "
                    f"expected {e[i]}, got {a[i]}")
            if col in spread.get(rows[i], {}):
                off = abs(float(a[i]) / float(e[i]) - 1.0) if e[i] else float("inf")
                what = ("a neural row", "the seed spread") if col in neural.get(rows[i], {}) else \
                    ("a CLIK row", "the CPU-kernel spread")
                line += (f" (off by {100 * off:.3g} %; {what[0]}, tolerance "
                         f"{100 * spread[rows[i]][col]:.3g} % from {what[1]})")
            problems.append(line)
    return problems


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--write", action="store_true", help="overwrite tests/expected/")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        if args.write and left_out():
            print(f"{HAND_URDF} is absent: cannot write the complete tables", file=sys.stderr)
            return 2
        tables = tables_from_report(run_small_demo(Path(tmp)))
    tol = yaml.safe_load(TOLERANCES.read_text())
    problems = []
    for name, df in tables.items():
        path = EXPECTED / f"demo_small_{name}.csv"
        if args.write:
            df.to_csv(path, index=False, float_format="%.10g")
            print(f"wrote {path.relative_to(REPO)} ({len(df)} rows)")
        elif path.exists():
            problems += compare(name, df, pd.read_csv(path), tol.get(name, {}))
    for p in problems:
        print(p)
    return 1 if problems else 0


if __name__ == "__main__":
    os.chdir(REPO)
    sys.exit(main())
