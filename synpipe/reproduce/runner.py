"""``synpipe reproduce``: run the seed configs through :func:`synpipe.api.run`, judge, write the page.

Reads ``paper_values.yaml`` (package data), reads each run's report tables, and writes
``reports/reproduction/{reproduction.parquet,index.html}`` (temporary files renamed into place).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from synpipe.errors import ConfigError
from synpipe.reproduce.judge import PaperValue, judge, paper_values_from_data

__all__ = ["CONFIGS", "load_paper_values", "load_sets_file", "reproduce", "run_tables"]

#: The seed configs, in order (configs/<name>.yaml in the workspace).
CONFIGS = ("seed000", "seed001", "seed002", "seed003", "seed004")
#: The report tables a paper value may select from (reports/<config>/<table>.parquet).
TABLE_FILES = ("metrics", "sweep", "grasp", "grasp_learning")


def load_paper_values(path: Path | None = None) -> list[PaperValue]:
    """The entries of ``path`` (default the package's ``paper_values.yaml``), validated."""
    if path is None:
        text = resources.files("synpipe.reproduce").joinpath("paper_values.yaml").read_text("utf-8")
    else:
        text = Path(path).read_text(encoding="utf-8")
    return paper_values_from_data(yaml.safe_load(text))


def load_sets_file(path: Path) -> dict[str, list[str]]:
    """``config name -> [KEY=VALUE, ...]`` (``tests/expected/reproduce/small.yaml``)."""
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"{path}: expected a YAML mapping of config -> list of KEY=VALUE, got an "
                          f"unreadable file ({exc})") from None
    if not isinstance(data, dict) or not all(isinstance(v, list) for v in data.values()):
        raise ConfigError(f"{path}: expected a mapping of config name -> list of KEY=VALUE, got "
                          f"{type(data).__name__}")
    unknown = sorted(set(data) - set(CONFIGS))
    if unknown:
        raise ConfigError(f"{path}: expected config names among {', '.join(CONFIGS)}, got "
                          f"{', '.join(unknown)}")
    return {str(k): [str(s) for s in v] for k, v in data.items()}


def run_tables(report_dir: Path) -> dict[str, pd.DataFrame]:
    """The tables of one run's report that paper values select from (absent ones left out)."""
    return {t: pd.read_parquet(report_dir / f"{t}.parquet") for t in TABLE_FILES
            if (report_dir / f"{t}.parquet").is_file()}


def reproduce(workspace: Path, *, only: Sequence[str] = (), sets: Sequence[str] = (),
              sets_by_config: Mapping[str, Sequence[str]] | None = None,
              executor: str | None = None, verbose: bool = False,
              progress: Callable[[str], Any] = lambda line: None) -> tuple[pd.DataFrame, Path]:
    """Run the seed configs (``only``: those, default all), judge every paper value of them and
    write ``reports/reproduction/``; returns the verdict rows and the page's path.

    ``sets`` apply to every config, ``sets_by_config`` to one each (before ``sets``).
    """
    from synpipe.api import run
    from synpipe.fsutil import atomic_write_text
    from synpipe.reproduce.page import render_page

    names = list(only) or list(CONFIGS)
    unknown = [n for n in names if n not in CONFIGS]
    if unknown:
        raise ConfigError(f"--only: expected one of {', '.join(CONFIGS)}, got {', '.join(unknown)}")
    entries = [e for e in load_paper_values() if e.config in names]
    runs: dict[str, dict[str, pd.DataFrame]] = {}
    how: dict[str, str] = {}
    for name in names:
        config = workspace / "configs" / f"{name}.yaml"
        items = [*(sets_by_config or {}).get(name, []), *sets]
        progress(f"{name}: running {config} ({len(items)} override(s))")
        t0 = time.perf_counter()
        result = run(config, workspace=workspace, sets=items, executor=executor, verbose=verbose)
        seconds = time.perf_counter() - t0
        runs[name] = run_tables(result.report_dir)
        how[name] = (f"ran in {seconds:.0f} s wall on this machine" +
                     (f" with --set {' --set '.join(items)}" if items else " at the paper's settings"))
        progress(f"{name}: {how[name]}")
    rows = judge(entries, runs)
    out = workspace / "reports" / "reproduction"
    out.mkdir(parents=True, exist_ok=True)
    table = rows.assign(values=[dict(v) for v in rows["values"]])
    tmp = out / ".reproduction.parquet.tmp"
    table.to_parquet(tmp, index=False)
    tmp.replace(out / "reproduction.parquet")
    page = out / "index.html"
    atomic_write_text(page, render_page(rows, runs=how))
    return rows, page
