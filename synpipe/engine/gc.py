"""``synpipe gc``: remove what no lock file refers to.

A cache entry (``objects/``) lives while a pipeline's lock file names its key (the lock file
is each pipeline's latest run); a per-recording result (``items/``) lives while a live entry
lists it in its ``_items.json``; a shared blob (``blobs/``) lives while an entry links to it
(its hard-link count is above 1).  Everything else goes, with the leftovers of interrupted
writes.  Sizes count every file once however many names (hard links) it has.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
from pathlib import Path

import yaml

from synpipe.engine.context import ITEMS
from synpipe.engine.executor import ITEM_LIST
from synpipe.engine.store import Store


@dataclasses.dataclass
class Collected:
    entries: int = 0
    items: int = 0
    blobs: int = 0
    bytes_before: int = 0
    bytes_after: int = 0

    @property
    def freed(self) -> int:
        return self.bytes_before - self.bytes_after


def disk_bytes(root: Path) -> int:
    """The bytes of every file under ``root``, each inode counted once."""
    seen: set[tuple[int, int]] = set()
    total = 0
    for dirpath, _, names in os.walk(root):
        for n in names:
            try:
                st = os.lstat(os.path.join(dirpath, n))
            except OSError:
                continue
            if (st.st_dev, st.st_ino) not in seen:
                seen.add((st.st_dev, st.st_ino))
                total += st.st_size
    return total


def live_keys(processed: Path) -> set[str]:
    """Every cache key a lock file of this workspace names."""
    keys: set[str] = set()
    for lock in sorted((processed / "locks").glob("*.lock.yaml")):
        try:
            data = yaml.safe_load(lock.read_text())
        except (OSError, yaml.YAMLError):
            continue
        stages = data.get("stages") if isinstance(data, dict) else None
        for rec in (stages or {}).values():
            if isinstance(rec, dict) and isinstance(rec.get("key"), str):
                keys.add(rec["key"])
    return keys


def collect(processed: Path, *, dry_run: bool = False) -> Collected:
    """Remove (or with ``dry_run`` only count) what nothing refers to; call holding the lock."""
    store = Store(processed)
    out = Collected(bytes_before=disk_bytes(processed) if processed.exists() else 0)
    keep = live_keys(processed)
    items_kept: set[str] = set()
    if store.objects.is_dir():
        for shard in sorted(store.objects.iterdir()):
            for entry in sorted(shard.iterdir()) if shard.is_dir() else []:
                if entry.name in keep:
                    try:
                        items_kept.update(json.loads((entry / ITEM_LIST).read_text()))
                    except (OSError, ValueError):
                        pass
                    continue
                out.entries += 1
                if not dry_run:
                    shutil.rmtree(entry, ignore_errors=True)
    items = processed / ITEMS
    if items.is_dir():
        for shard in sorted(items.iterdir()):
            for f in sorted(shard.iterdir()) if shard.is_dir() else []:
                if f.name.startswith(".") or f.name.removesuffix(".pkl") not in items_kept:
                    out.items += 1
                    if not dry_run:
                        f.unlink(missing_ok=True)
    if store.blobs.is_dir():
        for shard in sorted(store.blobs.iterdir()):
            for f in sorted(shard.iterdir()) if shard.is_dir() else []:
                # a blob of an entry removed above still has that link in a dry run
                orphan = f.name.startswith(".") or f.stat().st_nlink <= 1
                if orphan:
                    out.blobs += 1
                    if not dry_run:
                        f.unlink(missing_ok=True)
    out.bytes_after = disk_bytes(processed) if not dry_run else out.bytes_before
    return out
