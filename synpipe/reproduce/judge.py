"""Our numbers beside the seeds' numbers: select them from a run's tables and judge each.

Pure: plain data in (the entries of ``paper_values.yaml`` as loaded by yaml, and the report
tables of each seed config as DataFrames), verdict rows out.  Nothing here reads a file.

An entry names what it compares in ``ours``: one selector (``{dataset, model, metric, split, ...}``)
or a mapping of names to selectors (``{a: {...}, b: {...}}``), and how to judge in ``rule``:

``relative: r``
    reproduced where every named number lies within ``r`` (relative) of the paper's;
``absolute: d``
    ... within ``d``;
``direction: "a < b"``
    the comparison the paper makes between its numbers (``<``, ``>``, ``<=``, ``>=``; each side a
    sum of names, numbers and ``NUMBER*NAME``: ``"c < a + b"``, ``"a < 0.62*b"``, ``"value > 0.85"``),
    evaluated on ours; a list of them must all hold.

With both a tolerance and a direction, the verdict is ``reproduced`` (every number within the
tolerance), ``same direction`` (the comparison holds, the numbers do not agree) or ``not
reproduced``; with a direction only (a qualitative claim), ``reproduced`` or ``not reproduced``.
An entry with ``not_produced: REASON`` (a robot experiment, a figure of postures) and a selector
matching no row of our run give ``not produced`` with the reason, never a dropped row.
"""

from __future__ import annotations

import math
import operator
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from synpipe.core.metric_names import COLUMNS, METRICS, QUALIFIERS, SWEEP_COLUMNS
from synpipe.errors import ConfigError

__all__ = ["VERDICTS", "PaperValue", "Selector", "judge", "paper_values_from_data", "select"]

VERDICTS = ("reproduced", "same direction", "not reproduced", "not produced")

#: The report tables a selector may read, and the columns each may filter on (None: any column).
TABLES: dict[str, frozenset[str] | None] = {
    "metrics": frozenset(COLUMNS) - {"value"},
    "sweep": frozenset(SWEEP_COLUMNS) - {"value"},
    "grasp": None,           # grasp.parquet: one row per executed grasp (epsilon, success, ...)
    "grasp_learning": None,  # grasp_learning.parquet: one row per object and PI² update
}
#: How a selector reduces the rows it matches to one number.
AGGREGATES = ("one", "mean", "argmin")
_OPS: dict[str, Callable[[float, float], bool]] = {
    "<=": operator.le, ">=": operator.ge, "<": operator.lt, ">": operator.gt}
_TOLERANCES = ("relative", "absolute")


class ReproduceError(ConfigError):
    """A paper-values entry that cannot be read (the message names the entry)."""


@dataclass(frozen=True)
class Selector:
    """One number of our run: the rows of ``table`` equal to ``where``, reduced by ``agg``.

    ``agg`` ``one``: exactly one row, its ``column``; ``mean``: the mean of ``column``; ``argmin``:
    the ``by`` value of the row with the smallest ``column`` (Fig. 2's best latent dimension).
    On ``metrics``, a qualifier column (method, condition, task, n_kernels) not in ``where`` must be
    empty, and without ``n_synergies`` only the headline row (the configured count) is taken.
    """

    table: str
    where: Mapping[str, Any]
    column: str = "value"
    agg: str = "one"
    by: str | None = None

    def describe(self) -> str:
        cond = ", ".join(f"{k}={v}" for k, v in self.where.items())
        red = f"{self.agg}({self.column}" + (f" by {self.by})" if self.by else ")")
        return f"{self.table}[{cond}] {red}"


@dataclass(frozen=True)
class PaperValue:
    """One quantity of a seed paper (an entry of ``paper_values.yaml``)."""

    id: str
    seed: str
    what: str
    source: str
    config: str
    unit: str
    paper: Any                      # a number, a mapping name -> number, or a claim (str)
    ours: Mapping[str, Selector]    # name -> selector (``value`` for a single number)
    rule: Mapping[str, Any]
    not_produced: str | None = None
    if_not: str = ""                # why we believe it is not reproduced, where it is not


def _fail(entry_id: str, what: str) -> ReproduceError:
    return ReproduceError(f"paper_values.yaml: entry {entry_id}: {what}")


def _selector(entry_id: str, name: str, raw: Any) -> Selector:
    if not isinstance(raw, Mapping):
        raise _fail(entry_id, f"ours.{name}: expected a mapping of column: value, got {raw!r}")
    raw = dict(raw)
    table = str(raw.pop("table", "metrics"))
    column = str(raw.pop("column", "value"))
    agg = str(raw.pop("agg", "one"))
    by = raw.pop("by", None)
    if table not in TABLES:
        raise _fail(entry_id, f"ours.{name}.table: expected one of {sorted(TABLES)}, got {table!r}")
    allowed = TABLES[table]
    if allowed is not None:
        unknown = sorted(set(raw) - allowed)
        if unknown:
            raise _fail(entry_id, f"ours.{name}: expected columns of {table}.parquet "
                                  f"({', '.join(sorted(allowed))}), got {', '.join(unknown)}")
    if table in ("metrics", "sweep"):
        metric = raw.get("metric")
        if metric not in METRICS:
            raise _fail(entry_id, f"ours.{name}.metric: expected a metric of "
                                  f"synpipe.core.metric_names.METRICS, got {metric!r}")
    if agg not in AGGREGATES:
        raise _fail(entry_id, f"ours.{name}.agg: expected one of {', '.join(AGGREGATES)}, got {agg!r}")
    if (agg == "argmin") != (by is not None):
        raise _fail(entry_id, f"ours.{name}: expected `by` with agg argmin and only then, got "
                              f"agg {agg} and by {by!r}")
    return Selector(table=table, where=raw, column=column, agg=agg, by=None if by is None else str(by))


def _sides(entry_id: str, expr: str) -> tuple[list[str], str, list[str]]:
    m = re.fullmatch(r"\s*(.+?)\s*(<=|>=|<|>)\s*(.+?)\s*", expr)
    if m is None:
        raise _fail(entry_id, f"rule.direction: expected 'LHS < RHS' (or >, <=, >=), got {expr!r}")
    lhs, rhs = ([t.strip() for t in g.split("+")] for g in (m.group(1), m.group(3)))
    return lhs, m.group(2), rhs


def _term(entry_id: str, term: str, values: Mapping[str, float]) -> float:
    """A term of a direction: a number, a name of ``values``, or ``NUMBER*NAME``."""
    factor, _, name = term.rpartition("*")
    try:
        scale = float(factor) if factor else 1.0
        if name in values:
            return scale * float(values[name])
        return scale * float(name)
    except ValueError:
        raise _fail(entry_id, f"rule.direction: expected a name of ours ({', '.join(values)}), a "
                              f"number or NUMBER*NAME, got {term!r}") from None


def _directions(rule: Mapping[str, Any]) -> list[str]:
    d = rule.get("direction")
    return [] if d is None else [str(x) for x in (d if isinstance(d, list) else [d])]


def _holds(entry_id: str, exprs: Sequence[str], values: Mapping[str, float]) -> bool:
    """Every comparison of ``exprs`` holds for ``values``."""
    for expr in exprs:
        lhs, op, rhs = _sides(entry_id, expr)
        if not _OPS[op](sum(_term(entry_id, t, values) for t in lhs),
                        sum(_term(entry_id, t, values) for t in rhs)):
            return False
    return True


def paper_values_from_data(data: Any) -> list[PaperValue]:
    """The entries of ``paper_values.yaml`` (as yaml loads it), validated.

    Raises
    ------
    ReproduceError
        One line naming the entry and what was expected (a missing source, an unknown metric or
        column, a rule without a tolerance or a direction, paper numbers breaking their own rule).
    """
    if not isinstance(data, Mapping) or not isinstance(data.get("values"), list):
        raise ReproduceError("paper_values.yaml: expected a mapping with a list `values`, got "
                             f"{type(data).__name__}")
    out: list[PaperValue] = []
    seen: set[str] = set()
    for i, raw in enumerate(data["values"]):
        eid = str(raw.get("id", f"#{i + 1}")) if isinstance(raw, Mapping) else f"#{i + 1}"
        if not isinstance(raw, Mapping):
            raise _fail(eid, f"expected a mapping, got {raw!r}")
        if eid in seen:
            raise _fail(eid, "expected a unique id, got a second entry with it")
        seen.add(eid)
        for key in ("seed", "what", "source", "config"):
            if not str(raw.get(key) or "").strip():
                raise _fail(eid, f"expected a non-empty `{key}`, got {raw.get(key)!r}")
        not_produced = raw.get("not_produced")
        ours_raw = raw.get("ours")
        rule = dict(raw.get("rule") or {})
        if not_produced:
            ours: dict[str, Selector] = {}
        else:
            if isinstance(ours_raw, Mapping) and ours_raw and all(isinstance(v, Mapping)
                                                                  for v in ours_raw.values()):
                named = dict(ours_raw)
            else:
                named = {"value": ours_raw}
            ours = {str(k): _selector(eid, str(k), v) for k, v in named.items()}
            if not any(k in rule for k in (*_TOLERANCES, "direction")):
                raise _fail(eid, "rule: expected relative, absolute or direction, got "
                                 f"{sorted(rule) or 'none'}")
            paper = raw.get("paper")
            if any(k in rule for k in _TOLERANCES):
                nums = paper if isinstance(paper, Mapping) else {"value": paper}
                if set(nums) != set(ours) or not all(isinstance(v, int | float) for v in nums.values()):
                    raise _fail(eid, f"paper: expected a number for each of ours ({', '.join(ours)}) "
                                     f"under a tolerance rule, got {paper!r}")
            if "direction" in rule:
                for expr in _directions(rule):
                    _sides(eid, expr)
                if isinstance(paper, Mapping) and not _holds(eid, _directions(rule), paper):
                    raise _fail(eid, f"rule.direction {rule['direction']!r} does not hold for the paper's "
                                     f"own numbers {dict(paper)}")
        out.append(PaperValue(id=eid, seed=str(raw["seed"]), what=str(raw["what"]),
                              source=str(raw["source"]), config=str(raw["config"]),
                              unit=str(raw.get("unit", "")), paper=raw.get("paper"), ours=ours,
                              rule=rule, not_produced=str(not_produced) if not_produced else None,
                              if_not=str(raw.get("if_not", ""))))
    return out


def _empty(col: pd.Series) -> pd.Series:
    return col.isna() | (col.astype(str).isin(["", "nan", "None", "<NA>"]))


def select(tables: Mapping[str, pd.DataFrame], sel: Selector) -> float | None:
    """The number ``sel`` names in one run's ``tables`` (table name -> DataFrame); None where the
    run holds no such row (a ``ValueError`` where it holds several for ``agg: one``)."""
    df = tables.get(sel.table)
    if df is None or df.empty:
        return None
    keep = np.ones(len(df), dtype=bool)
    for key, want in sel.where.items():
        if key not in df.columns:
            return None
        col = df[key]
        if pd.api.types.is_numeric_dtype(col) and isinstance(want, int | float):
            keep &= np.isclose(pd.to_numeric(col, errors="coerce").to_numpy(float, na_value=np.nan), want)
        else:
            keep &= (col.astype(str) == str(want)).to_numpy()
    if sel.table == "metrics":
        for q in QUALIFIERS:
            if q not in sel.where and q in df.columns:
                keep &= _empty(df[q]).to_numpy()
        if "n_synergies" not in sel.where and "headline" in df.columns:
            # a row with no count (a motion's error) is a headline row (reports before this one
            # marked Table II's rows otherwise: those are taken too)
            per_count = ~_empty(df["n_synergies"]).to_numpy() if "n_synergies" in df.columns else True
            keep &= df["headline"].fillna(False).astype(bool).to_numpy() | ~per_count
    rows = df[keep]
    if rows.empty or sel.column not in rows.columns:
        return None
    vals = pd.to_numeric(rows[sel.column], errors="coerce").to_numpy(float, na_value=np.nan)
    if sel.agg == "mean":
        return float(np.nanmean(vals)) if np.isfinite(vals).any() else None
    if sel.agg == "argmin":
        assert sel.by is not None  # _selector guarantees it
        return float(rows[sel.by].to_numpy()[int(np.nanargmin(vals))])
    if len(rows) != 1:
        raise ValueError(f"{sel.describe()}: expected one row, got {len(rows)}")
    return float(vals[0])


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def _show(values: Mapping[str, float] | float | None) -> str:
    if values is None:
        return ""
    if isinstance(values, Mapping):
        if set(values) == {"value"}:
            return _fmt(float(values["value"]))
        return ", ".join(f"{k} = {_fmt(float(v))}" for k, v in values.items())
    return _fmt(float(values))


def _difference(paper: Any, ours: Mapping[str, float]) -> str:
    nums = paper if isinstance(paper, Mapping) else {"value": paper}
    parts = []
    for k, o in ours.items():
        p = nums.get(k)
        if isinstance(p, int | float) and not isinstance(p, bool):
            rel = f" ({100 * (o - p) / abs(p):+.0f} %)" if p else ""
            parts.append(("" if k == "value" else f"{k}: ") + f"{o - p:+.3g}{rel}")
    return "; ".join(parts)


def _verdict(pv: PaperValue, ours: Mapping[str, float]) -> tuple[str, str]:
    rule = pv.rule
    holds = _holds(pv.id, _directions(rule), ours) if "direction" in rule else None
    within = None
    if any(k in rule for k in _TOLERANCES):
        nums = pv.paper if isinstance(pv.paper, Mapping) else {"value": pv.paper}
        within = all(
            math.isclose(ours[k], float(nums[k]), rel_tol=float(rule.get("relative", 0.0)),
                         abs_tol=float(rule.get("absolute", 0.0))) for k in ours)
    if within and holds in (None, True):
        return "reproduced", ""
    if holds and within is None:
        return "reproduced", ""
    if holds:
        return "same direction", pv.if_not
    return "not reproduced", pv.if_not


def judge(entries: Sequence[PaperValue], runs: Mapping[str, Mapping[str, pd.DataFrame]]) -> pd.DataFrame:
    """One verdict row per entry: ``runs`` maps a config name to its tables (``metrics``, ``sweep``,
    ``grasp``); an entry whose config did not run, or whose selector matches nothing, is ``not
    produced`` with why.

    Returns
    -------
    DataFrame
        Columns id, seed, config, what, source, unit, paper, ours, difference, verdict, reason, and
        ``values``: our numbers as a dict name -> number (empty where not produced).
    """
    rows = []
    for pv in entries:
        base = {"id": pv.id, "seed": pv.seed, "config": pv.config, "what": pv.what, "source": pv.source,
                "unit": pv.unit, "paper": _show(pv.paper) if not isinstance(pv.paper, str) else pv.paper}
        ours: dict[str, float] = {}
        missing = ""
        if pv.not_produced:
            missing = pv.not_produced
        elif pv.config not in runs:
            missing = f"config {pv.config} was not run"
        else:
            for name, sel in pv.ours.items():
                try:
                    v = select(runs[pv.config], sel)
                except ValueError as exc:
                    raise _fail(pv.id, str(exc)) from None
                if v is None:
                    missing = f"our run has no {sel.describe()}"
                    break
                ours[name] = v
        if missing:
            rows.append({**base, "ours": "", "difference": "", "verdict": "not produced",
                         "reason": missing, "values": {}})
            continue
        verdict, reason = _verdict(pv, ours)
        rows.append({**base, "ours": _show(ours), "difference": _difference(pv.paper, ours),
                     "verdict": verdict, "reason": reason, "values": ours})
    return pd.DataFrame(rows, columns=["id", "seed", "config", "what", "source", "unit", "paper", "ours",
                                       "difference", "verdict", "reason", "values"])
