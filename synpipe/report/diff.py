"""``synpipe diff``: how the metrics and quality verdicts of two runs' reports differ.

Two published report folders (``reports/<name>/``) are compared table by table: every row of
``metrics.parquet`` is keyed by all its columns except ``value`` and ``headline`` (dataset, model,
variant, split, metric, ...), so the comparison follows whatever structure the table has;
``quality.parquet`` by (dataset, model, check). A metric counts as changed when
``|b - a| > rtol * max(|a|, |b|)`` (with ``rtol`` 0: any difference at all).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import pandas as pd

from synpipe.errors import ConfigError

_QUALITY_KEY = ["dataset", "model", "check"]
#: columns of metrics.parquet that are not part of a row's identity: the value, and the flag of the
#: headline row (which moves with the model's number of synergies)
_NOT_KEYS = ("value", "headline")


@dataclasses.dataclass(frozen=True)
class RunDiff:
    """The differences between report ``a`` and report ``b``.

    Attributes
    ----------
    changed : DataFrame
        Metrics in both with different values: the key columns, ``a``, ``b``, ``delta`` (b - a) and
        ``rel`` (delta / max(|a|, |b|)), largest ``|rel|`` first.
    only_a, only_b : DataFrame
        Metric rows present in one report only (key columns and ``value``).
    n_same : int
        Metrics present in both with equal values (within ``rtol``).
    verdicts : DataFrame
        Quality checks whose status differs or that one report lacks: dataset, model, check,
        ``a`` and ``b`` (``None`` where missing) and both messages.
    """

    a: Path
    b: Path
    keys: list[str]
    changed: pd.DataFrame
    only_a: pd.DataFrame
    only_b: pd.DataFrame
    n_same: int
    verdicts: pd.DataFrame

    @property
    def identical(self) -> bool:
        return not (len(self.changed) or len(self.only_a) or len(self.only_b) or len(self.verdicts))

    def as_dict(self) -> dict[str, Any]:
        """The ``--json`` document (schema ``synpipe-diff/1``, docs/cli.md)."""
        def records(df: pd.DataFrame) -> list[dict[str, Any]]:
            return [{k: _plain(v) for k, v in r.items()} for r in df.to_dict("records")]

        return {"a": str(self.a), "b": str(self.b), "keys": self.keys, "identical": self.identical,
                "n_same": self.n_same, "changed": records(self.changed), "only_a": records(self.only_a),
                "only_b": records(self.only_b), "verdicts": records(self.verdicts)}

    def lines(self, *, limit: int = 40) -> list[str]:
        """The text form: a summary line, the verdict changes, then the largest metric changes."""
        out = [f"{self.a} -> {self.b}: {len(self.changed)} metric(s) changed, {self.n_same} unchanged, "
               f"{len(self.only_a)} only in the first, {len(self.only_b)} only in the second; "
               f"{len(self.verdicts)} quality verdict(s) differ"]
        for r in self.verdicts.to_dict("records"):
            where = "/".join(str(x) for x in (r["dataset"], r["model"]) if x)
            out.append(f"  verdict {where} {r['check']}: {r['a'] or 'absent'} -> {r['b'] or 'absent'}"
                       + (f" ({r['message_b']})" if r["b"] else ""))
        shown = self.changed if not limit else self.changed.head(limit)
        for r in shown.to_dict("records"):
            out.append(f"  {self._key(r)}: {r['a']:.6g} -> {r['b']:.6g} ({r['rel']:+.2%})")
        if limit and len(self.changed) > limit:
            out.append(f"  ... {len(self.changed) - limit} more (--limit 0 lists all, --json gives them all)")
        for label, df in (("only in the first", self.only_a), ("only in the second", self.only_b)):
            for r in (df if not limit else df.head(limit)).to_dict("records"):
                out.append(f"  {label}: {self._key(r)} = {r['value']:.6g}")
        return out

    def _key(self, row: dict[str, Any]) -> str:
        return " ".join(f"{k}={row[k]}" for k in self.keys if row[k] not in ("", None) and not _isnan(row[k]))


def _isnan(v: Any) -> bool:
    return isinstance(v, float) and math.isnan(v)


def _plain(v: Any) -> Any:
    if hasattr(v, "item"):
        v = v.item()
    return None if _isnan(v) else v


def _table(folder: Path, name: str) -> pd.DataFrame:
    path = folder / name
    if not path.is_file():
        raise ConfigError(f"{folder}: expected a published report with {name} (run `synpipe run` for it "
                          "first), got none")
    return pd.read_parquet(path)


def diff_reports(a: Path, b: Path, *, rtol: float = 0.0) -> RunDiff:
    """Compare the metrics and quality verdicts of report folders ``a`` and ``b``.

    Raises
    ------
    ConfigError
        A folder without ``metrics.parquet``, or metric tables whose columns differ.
    """
    ma, mb = _table(a, "metrics.parquet"), _table(b, "metrics.parquet")
    if set(ma.columns) != set(mb.columns):
        raise ConfigError(f"{b}/metrics.parquet: expected the columns of {a}/metrics.parquet "
                          f"({', '.join(ma.columns)}), got {', '.join(mb.columns)}")
    keys = [c for c in ma.columns if c not in _NOT_KEYS]
    # a key column's NaN (no n_synergies for a neural model) must match NaN: compare as text
    ka, kb = ma.assign(_k=_key(ma, keys)), mb.assign(_k=_key(mb, keys))
    both = ka.merge(kb[["_k", "value"]], on="_k", how="outer", suffixes=("_a", "_b"), indicator=True)
    only_a = both[both._merge == "left_only"][keys + ["value_a"]].rename(columns={"value_a": "value"})
    only_b_keys = set(both[both._merge == "right_only"]._k)
    only_b = kb[kb._k.isin(only_b_keys)][keys + ["value"]]
    common = both[both._merge == "both"]
    va, vb = common.value_a.to_numpy(dtype=float), common.value_b.to_numpy(dtype=float)
    scale = pd.Series(abs(va)).combine(pd.Series(abs(vb)), max).to_numpy()
    delta = vb - va
    same = (va == vb) | (abs(delta) <= rtol * scale) | (pd.isna(va) & pd.isna(vb))
    ch = common[~same]
    changed = ch[keys].assign(a=va[~same], b=vb[~same], delta=delta[~same])
    changed = changed.assign(rel=changed.delta / scale[~same].clip(min=1e-300))
    changed = changed.reindex(changed.rel.abs().sort_values(ascending=False).index).reset_index(drop=True)
    return RunDiff(a=a, b=b, keys=keys, changed=changed, only_a=only_a.reset_index(drop=True),
                   only_b=only_b.reset_index(drop=True), n_same=int(same.sum()),
                   verdicts=_verdicts(a, b))


def _key(df: pd.DataFrame, keys: list[str]) -> list[str]:
    """Each row's key columns as one text (NaN as "nan", so that a missing key matches itself)."""
    return ["\x1f".join(map(str, row)) for row in df[keys].itertuples(index=False, name=None)]


def _verdicts(a: Path, b: Path) -> pd.DataFrame:
    """Quality checks whose status differs between the reports (or that one of them lacks)."""
    cols = [*_QUALITY_KEY, "a", "b", "message_a", "message_b"]
    qa, qb = (f / "quality.parquet" for f in (a, b))
    if not (qa.is_file() and qb.is_file()):
        return pd.DataFrame(columns=cols)
    ta, tb = pd.read_parquet(qa), pd.read_parquet(qb)
    m = ta[[*_QUALITY_KEY, "status", "message"]].merge(
        tb[[*_QUALITY_KEY, "status", "message"]], on=_QUALITY_KEY, how="outer", suffixes=("_a", "_b"))
    m = m[m.status_a.fillna("") != m.status_b.fillna("")]
    m = m.rename(columns={"status_a": "a", "status_b": "b"})
    return m.astype(object).where(m.notna(), None)[cols].reset_index(drop=True)
