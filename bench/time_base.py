"""Time base of every recording: nominal rate, frames filled by derive, clock tick.

Reads every recording under the given files or folders (default: the real recordings in
``../shared/data/real`` and a freshly written small demo corpus) and, for each, does what
the ``derive`` stage does to its time stamps: the rate (the reader's ``rate_hz``, else
:func:`synpipe.core.derive.nominal_rate`) and :func:`~synpipe.core.derive.fill_dropped_frames`
with the demo's ``max_gap_frames``.  Prints one row per recording and writes them as JSON
(``--out``, default ``reports/bench/time_base.json``), with a digest of the uniform time
stamps and values, so two versions of derive can be compared recording by recording::

    git show HEAD:synpipe/core/derive.py > /tmp/derive_old.py
    python bench/time_base.py --derive /tmp/derive_old.py --out before.json
    python bench/time_base.py --out after.json
    python bench/time_base.py --compare before.json after.json

Files no reader recognises are listed as such; licence texts, READMEs and the reference
models under ``reference/`` are not read.  Nothing is timed.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "data" / "real"
OUT = REPO / "reports" / "bench" / "time_base.json"
MAX_GAP = 10  # configs/demo.yaml derive.max_gap_frames


_NOT_RECORDINGS = ("_licenses", "reference")


def _is_documentation(p: Path) -> bool:
    name = p.name.lower()
    return p.suffix == ".md" or "license" in name or "readme" in name or name == "package.xml"


def _files(root: Path) -> list[Path]:
    if root.is_file():
        return [root]
    out = []
    for p in sorted(root.rglob("*")):
        if _is_documentation(p) or any(part in _NOT_RECORDINGS for part in p.relative_to(root).parts):
            continue
        if p.is_dir() and (p / "metadata.yaml").is_file():
            out.append(p)  # a ROS 2 bag folder is one recording file
        elif p.is_file() and not any((q / "metadata.yaml").is_file() for q in p.parents
                                     if q != root and root in q.parents):
            out.append(p)
    return out


def _digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


def _message(exc: Exception, root: Path, label: str) -> str:
    """The first line of an error, the (temporary) root folder written as its label."""
    return str(exc).splitlines()[0].replace(str(root), label)[:120]


def time_base_rows(root: Path, label: str) -> list[dict[str, Any]]:
    from synpipe.core import derive
    from synpipe.errors import SynpipeError
    from synpipe.io.registry import read_any, sniff_aux

    rows: list[dict[str, Any]] = []
    for path in _files(root):
        name = f"{label}/{path.relative_to(root) if path != root else path.name}"
        try:
            if path.is_file() and sniff_aux(path) is not None:
                continue  # calibration, annotation, model files: no time base
            recs = read_any(path)
        except SynpipeError as exc:
            rows.append({"file": name, "error": _message(exc, root, label)})
            continue
        for rec in recs:
            row: dict[str, Any] = {"file": name, "recording": rec.id,
                                   "format": rec.meta.get("source_format"),
                                   "frames": int(rec.n_frames)}
            clock = getattr(derive, "clock_from_time", None)
            tick = clock(rec.time) if clock is not None and rec.n_frames > 1 else None
            row["tick_ms"] = None if tick is None else round(1e3 * tick.tick, 4)
            try:
                rate = float(rec.meta.get("rate_hz") or derive.nominal_rate(rec.time))
                row["rate_hz"] = rate
                t, q, n = derive.fill_dropped_frames(rec.time, rec.values, rate_hz=rate,
                                                     max_gap=MAX_GAP)
                row.update(filled=int(n), filled_pct=round(100.0 * n / t.shape[0], 3),
                           digest=_digest(t, q))
            except SynpipeError as exc:
                row["error"] = _message(exc, root, label)
            rows.append(row)
    return rows


def _print(rows: list[dict[str, Any]]) -> None:
    print(f"{'file':58s} {'frames':>7s} {'rate Hz':>10s} {'tick ms':>8s} {'filled':>7s} "
          f"{'%':>6s}")
    for r in rows:
        if "rate_hz" not in r:
            print(f"{r['file'][:58]:58s} {r.get('error', '')}")
            continue
        tick = "" if r.get("tick_ms") is None else f"{r['tick_ms']:.3f}"
        filled = r.get("filled", "err")
        pct = f"{r['filled_pct']:.2f}" if "filled_pct" in r else r.get("error", "")[:40]
        print(f"{r['file'][:58]:58s} {r['frames']:7d} {r['rate_hz']:10.4f} {tick:>8s} "
              f"{filled!s:>7s} {pct:>6s}")


def compare(before: Path, after: Path) -> int:
    """Print the recordings whose rate, filled frames or uniform data changed."""
    def key(r: dict[str, Any]) -> tuple[str, str | None]:
        return r["file"], r.get("recording")

    b = {key(r): r for r in json.loads(before.read_text())}
    a = {key(r): r for r in json.loads(after.read_text())}
    changed = 0
    for k in sorted(set(a) | set(b), key=str):
        rb, ra = b.get(k, {}), a.get(k, {})
        fields = ("rate_hz", "filled", "digest", "error")
        if any(rb.get(f) != ra.get(f) for f in fields):
            changed += 1
            print(f"{k[0]} ({k[1]}):")
            for f in fields:
                if rb.get(f) != ra.get(f):
                    print(f"    {f}: {rb.get(f)} -> {ra.get(f)}")
    print(f"{changed} of {len(set(a) | set(b))} recording(s) changed")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("paths", nargs="*", type=Path, help="files or folders (default: the real "
                    "recordings and the small demo corpus)")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--compare", nargs=2, type=Path, metavar=("BEFORE", "AFTER"))
    ap.add_argument("--derive", type=Path, help="another version of synpipe/core/derive.py to "
                    "use (readers and derive both call it)")
    args = ap.parse_args()
    if args.compare:
        return compare(*args.compare)
    if args.derive:
        import importlib.util

        spec = importlib.util.spec_from_file_location("synpipe.core.derive", args.derive)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules["synpipe.core.derive"] = module  # before any reader imports it
        spec.loader.exec_module(module)
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        roots: list[tuple[Path, str]] = [(p, p.name) for p in args.paths]
        if not roots:
            from typer.testing import CliRunner

            from synpipe.cli import app

            demo = Path(tmp) / "demo"
            r = CliRunner().invoke(app, ["demo", "--size", "small", "--out", str(demo)])
            if r.exit_code != 0:
                print(r.output, file=sys.stderr)
                return 1
            roots = ([(REAL, "real")] if REAL.is_dir() else []) + [(demo, "demo")]
        for root, label in roots:
            rows += time_base_rows(root, label)
    _print(rows)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=1))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
