"""Loading and saving helpers shared by the stage modules."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.engine.context import Failure
from synpipe.errors import StageError
from synpipe.models._report import Table


def read_json(path: Path) -> Any:
    return json.loads(Path(path).read_text())


def finite_or_none(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None (JSON has no inf or NaN)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_none(v) for v in obj]
    return obj


def write_json(path: Path, obj: Any) -> None:
    """Strict JSON (no Infinity/NaN: unbounded or unknown values are null)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(finite_or_none(obj), indent=1, sort_keys=True,
                                     allow_nan=False) + "\n")


def write_quarantine(path: Path, upstream: list[dict[str, str]], stage: str,
                     failures: list[Failure]) -> None:
    """Recordings left out so far: those of upstream stages, then this stage's own."""
    rows = list(upstream) + [{"stage": stage, "item": f.item, "message": f.message}
                             for f in failures]
    write_json(path, rows)


def section(params: dict[str, Any], prefix: str) -> dict[str, Any]:
    """The params under ``prefix`` (``"datasets.d.models.m."``), by their last key."""
    return {k.removeprefix(prefix): v for k, v in params.items() if k.startswith(prefix)}



def read_limits(path: Path, joint_names: Sequence[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``limits.json`` of ingest / retarget as (lower, upper) arrays; null is unbounded.

    With ``joint_names`` the limits of those joints, in that order (derive may have left out
    channels that never change, so the recordings can hold fewer joints than ingest saw).
    """
    lim = read_json(path)
    lo = np.array([-np.inf if v is None else v for v in lim["lo"]], dtype=np.float64)
    hi = np.array([np.inf if v is None else v for v in lim["hi"]], dtype=np.float64)
    if joint_names is None:
        return lo, hi
    index = {n: i for i, n in enumerate(lim["joint_names"])}
    missing = [n for n in joint_names if n not in index]
    if missing:
        raise StageError(f"{path}: expected limits for joint {missing[0]}, got limits for "
                         f"{', '.join(list(index)[:6])}{' ...' if len(index) > 6 else ''}")
    idx = [index[n] for n in joint_names]
    return lo[idx], hi[idx]


def available_memory() -> int:
    """Bytes of memory this process could still get (the kernel's MemAvailable), or 0 if unknown."""
    try:
        import psutil  # type: ignore[import-untyped]  # a dependency of dask.distributed

        return int(psutil.virtual_memory().available)
    except (ImportError, OSError):  # pragma: no cover - psutil comes with distributed
        return 0


def check_memory(ctx: Any, what: str, need: int, *, available: int | None = None) -> None:
    """Say how much memory a fit that needs all its frames at once will take, before it starts,
    and stop with a message naming the dataset when the machine does not have it.

    ``need`` is an estimate (the arrays the fit holds, a factor for its working copies); it is
    printed beside what is available so a user can judge it.
    """
    have = available_memory() if available is None else available
    mb = need / 1e6
    where = f"{ctx.vars.get('dataset', '')}/{ctx.vars.get('model', '')}".strip("/")
    if have and need > have:
        raise StageError(f"{where}: expected about {mb:,.0f} MB of memory for {what}, got "
                         f"{have / 1e6:,.0f} MB available on this machine; fit it on a machine "
                         "with more (--scheduler), or leave recordings out (.synpipeignore)")
    ctx.note(f"{what}: about {mb:,.0f} MB of memory"
             + (f" ({have / 1e6:,.0f} MB available)" if have else ""))



def show_model_warnings(ctx: Any, warnings: Sequence[str]) -> None:
    """A robot model's warnings (a palm link the rule could not confirm), one line each."""
    for line in warnings:
        ctx.note(f"warning: {line}")


def read_figures(path: Path) -> tuple[str, list[tuple[str, str]], list[Table]]:
    """``figures.json`` of a figures instance (:mod:`synpipe.stages.figures`): (dataset,
    [(caption, file)], tables)."""
    import pandas as pd

    got = read_json(path)
    tables = [(t["title"], t["text"], pd.read_parquet(Path(path).parent / t["rows"]), t["download"])
              for t in got["tables"]]
    return str(got["dataset"]), [(str(c), str(f)) for c, f, _ in got["figures"]], tables


def read_aligned(path: Path) -> dict[str, Any]:
    """``aligned.h5`` of the align stage as arrays (paths by recording id)."""
    import h5py

    with h5py.File(path, "r") as f:
        return {"X": f["X"][()], "X_time": f["X_time"][()], "cost": f["cost"][()],
                "ids": [str(i) for i in f.attrs["ids"]], "groups": [str(g) for g in f.attrs["groups"]],
                "joint_names": [str(j) for j in f.attrs["joint_names"]],
                "paths": {k: f["paths"][k][()] for k in f["paths"]}}
