"""Content hashes for cache keys.

xxh3-128 rather than sha256: the keys guard against accidental change, not an
adversary, and xxh3 hashes 1 GB in ~0.06 s here against ~0.8 s for sha256.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import xxhash

from synpipe.fsutil import atomic_write_text

CHUNK = 1 << 22


def hash_bytes(data: bytes) -> str:
    return xxhash.xxh3_128_hexdigest(data)


def hash_file(path: Path) -> str:
    """xxh3-128 of a file's bytes, streamed in 4 MiB chunks."""
    h = xxhash.xxh3_128()
    with open(path, "rb") as fh:
        while chunk := fh.read(CHUNK):
            h.update(chunk)
    return h.hexdigest()


def canonical_json(obj: Any) -> str:
    """JSON with sorted keys and no whitespace: equal values give equal text."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=_json_default)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if hasattr(obj, "value"):  # Enum
        return obj.value
    raise TypeError(f"cannot hash {type(obj).__name__}")


def hash_json(obj: Any) -> str:
    return hash_bytes(canonical_json(obj).encode())


class HashMemo:
    """A (path, size, mtime_ns, inode) -> hash memo, so unchanged big inputs are not re-hashed.

    A file whose size, modification time and inode are those recorded is taken to be
    unchanged.  ``touch`` changes the mtime, so the file is re-hashed once, found equal,
    and nothing downstream re-runs.  The memo is a plain JSON file, written atomically.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self._entries: dict[str, list[Any]] = {}
        self._dirty = False
        try:
            self._entries = json.loads(path.read_text())
            if not isinstance(self._entries, dict):
                self._entries = {}
        except (OSError, ValueError):
            self._entries = {}
        self.hits = 0
        self.misses = 0

    def file_hash(self, path: Path) -> str:
        path = Path(path).resolve()
        st = path.stat()
        sig = [st.st_size, st.st_mtime_ns, st.st_ino]
        rec = self._entries.get(str(path))
        if rec is not None and rec[:3] == sig:
            self.hits += 1
            return str(rec[3])
        self.misses += 1
        digest = hash_file(path)
        self._entries[str(path)] = [*sig, digest]
        self._dirty = True
        return digest

    def hash_tree(self, root: Path, files: Iterable[Path]) -> dict[str, str]:
        """Hashes of ``files`` keyed by their path relative to ``root`` (sorted)."""
        out = {str(p.relative_to(root)): self.file_hash(p) for p in files}
        return dict(sorted(out.items()))

    def save(self) -> None:
        if not self._dirty:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.path, json.dumps(self._entries, indent=0, sort_keys=True))
        self._dirty = False
