"""Content-addressed cache entries under ``data/processed/``.

An entry is a directory ``objects/<key[:2]>/<key>/`` holding a stage's output files
and ``_manifest.json`` (size and hash of every file).  A stage writes into a
temporary directory ``tmp/<key>.<pid>.<random>/``; the manifest is written last
and the directory renamed into place, so an entry either exists complete or not at
all (a crash, Ctrl-C or kill -9 leaves only a ``tmp/`` directory, removed by the
next run).  Every read re-validates the manifest; an entry that fails is moved
aside, reported, and recomputed.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import shutil
import uuid
import warnings
from pathlib import Path

from synpipe.engine.hashing import hash_file
from synpipe.fsutil import at_path

log = logging.getLogger(__name__)

MANIFEST = "_manifest.json"


class CorruptEntryWarning(UserWarning):
    """A cache entry failed validation and was discarded."""


@dataclasses.dataclass(frozen=True)
class Entry:
    key: str
    path: Path
    files: dict[str, dict[str, object]]  # relative name -> {"size", "hash"}
    # files the stage found it needed while running (a calibration a recording names):
    # absolute path -> hash; the entry is only valid while they are unchanged
    extra_inputs: dict[str, str] = dataclasses.field(default_factory=dict)

    def file(self, name: str) -> Path:
        return self.path / name

    @property
    def output_hashes(self) -> dict[str, str]:
        return {n: str(f["hash"]) for n, f in sorted(self.files.items())}


class Store:
    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.objects = self.root / "objects"
        self.tmp = self.root / "tmp"
        self.blobs = self.root / "blobs"

    def entry_path(self, key: str) -> Path:
        return self.objects / key[:2] / key

    def get(self, key: str, *, discard: bool = True) -> Entry | None:
        """The valid entry for ``key``, or None.

        A corrupt entry is reported with a warning and, unless ``discard`` is False
        (read-only callers such as ``status``), removed.
        """
        path = self.entry_path(key)
        if not path.exists():
            log.debug("cache miss %s", key[:16])
            return None
        problem = None
        files: dict[str, dict[str, object]] = {}
        try:
            manifest = json.loads((path / MANIFEST).read_text())
            files = manifest["files"]
            extra = dict(manifest.get("extra_inputs", {}))
            if manifest.get("key") != key:
                problem = f"manifest key {manifest.get('key')!r}"
            for name, info in files.items():
                f = path / name
                if not f.is_file():
                    problem = f"{name} is missing"
                    break
                if f.stat().st_size != info["size"]:
                    problem = f"{name} has {f.stat().st_size} bytes, expected {info['size']}"
                    break
                if hash_file(f) != info["hash"]:
                    problem = f"{name} does not match its hash"
                    break
        except (OSError, ValueError, KeyError, TypeError) as exc:
            problem = f"unreadable manifest ({exc.__class__.__name__})"
        if problem is not None:
            warnings.warn(
                f"cache entry {key[:12]} is corrupt ({problem}); "
                + ("discarding it and recomputing" if discard else "it will be recomputed"),
                CorruptEntryWarning,
                stacklevel=2,
            )
            if discard:
                self.discard(key)
            return None
        log.debug("cache hit %s: %d file(s), hashes checked", key[:16], len(files))
        return Entry(key=key, path=path, files=files, extra_inputs=extra)

    def discard(self, key: str) -> None:
        path = self.entry_path(key)
        if path.exists():
            trash = self.tmp / f"discard.{key}.{uuid.uuid4().hex[:8]}"
            self.tmp.mkdir(parents=True, exist_ok=True)
            os.replace(path, trash)
            shutil.rmtree(trash, ignore_errors=True)

    def new_tmp(self, key: str) -> Path:
        path = self.tmp / f"{key}.{os.getpid()}.{uuid.uuid4().hex[:8]}"
        path.mkdir(parents=True)
        return path

    def commit(self, key: str, tmp: Path, extra_inputs: dict[str, str] | None = None) -> Entry:
        """Hash every file of ``tmp``, write the manifest, rename it into place."""
        files: dict[str, dict[str, object]] = {}
        for f in sorted(tmp.rglob("*")):
            if f.is_file():
                with open(f, "rb") as fh:
                    os.fsync(fh.fileno())
                files[str(f.relative_to(tmp))] = {"size": f.stat().st_size, "hash": hash_file(f)}
        self._share(tmp, files)
        manifest = tmp / MANIFEST
        try:
            with open(manifest, "w") as fh:
                json.dump({"key": key, "files": files, "extra_inputs": extra_inputs or {}}, fh,
                          indent=1, sort_keys=True)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:  # a full disk: name the file (write and fsync errors do not)
            raise at_path(exc, manifest) from None
        final = self.entry_path(key)
        final.parent.mkdir(parents=True, exist_ok=True)
        if final.exists():  # an identical result committed meanwhile
            self.discard(key)
        os.replace(tmp, final)
        log.debug("committed %s: %d file(s), %d bytes", key[:16], len(files),
                  sum(int(str(f["size"])) for f in files.values()))
        return Entry(key=key, path=final, files=files, extra_inputs=dict(extra_inputs or {}))

    def _share(self, tmp: Path, files: dict[str, dict[str, object]]) -> None:
        """Store equal outputs once: every file of a new entry becomes a hard link of the blob of
        its hash (``blobs/<hash[:2]>/<hash>``), made from the first file with those bytes.

        Where the file system has no hard links the entry keeps its own copy.  ``synpipe gc``
        removes a blob no entry links to any more (its link count is 1).
        """
        from synpipe.fsutil import link_or_copy

        for name, info in files.items():
            digest = str(info["hash"])
            blob = self.blobs / digest[:2] / digest
            f = tmp / name
            try:
                # a blob edited in place (every name of it changes) is checked, never trusted
                if blob.is_file() and blob.stat().st_size == info["size"] and hash_file(blob) == digest:
                    if blob.stat().st_ino == f.stat().st_ino:
                        continue
                    alias = f.with_name(f".{f.name}.share")
                    if link_or_copy(blob, alias):
                        os.replace(alias, f)
                    else:
                        alias.unlink(missing_ok=True)
                else:
                    blob.parent.mkdir(parents=True, exist_ok=True)
                    staged = blob.with_name(f".{digest}.{uuid.uuid4().hex[:8]}")
                    if link_or_copy(f, staged):
                        os.replace(staged, blob)
                    else:  # no hard links here: keep the entry's own copy, share nothing
                        staged.unlink(missing_ok=True)
                        return
            except OSError:
                continue  # sharing saves space; an entry is complete without it

    def clean_tmp(self) -> int:
        """Remove leftovers of interrupted runs; call only while holding the workspace lock."""
        if not self.tmp.exists():
            return 0
        n = 0
        for p in self.tmp.iterdir():
            shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)
            n += 1
        return n
