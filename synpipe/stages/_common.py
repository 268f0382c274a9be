"""Loading and saving helpers shared by the stage modules."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from synpipe.engine.context import Failure


def read_json(path: Path) -> Any:
    return json.loads(Path(path).read_text())


def write_json(path: Path, obj: Any) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(obj, indent=1, sort_keys=True) + "\n")


def write_quarantine(path: Path, upstream: list[dict[str, str]], stage: str,
                     failures: list[Failure]) -> None:
    """Recordings left out so far: those of upstream stages, then this stage's own."""
    rows = list(upstream) + [{"stage": stage, "item": f.item, "message": f.message}
                             for f in failures]
    write_json(path, rows)
