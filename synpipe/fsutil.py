"""Writing files so that a crash never leaves a half-written one that looks finished.

Also the errors of the storage itself (a full disk, an unwritable folder), which are the
user's to fix and not bugs: :func:`storage_error` recognises them, and the CLI prints them
as one line ``error: <path>: no space left on device``.
"""

from __future__ import annotations

import errno
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

# a full disk or quota, an unwritable or read-only folder: the user's to fix, not a bug
STORAGE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EACCES, errno.EPERM, errno.EROFS})


def storage_error(exc: BaseException) -> OSError | None:
    """``exc`` (or the error it was raised from) as a storage ``OSError``, else None.

    Libraries wrap the OS error (h5py keeps only its errno in a long HDF5 message); the
    one returned has the plain ``strerror`` of its errno.
    """
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        seen.add(id(cur))
        if isinstance(cur, OSError) and cur.errno in STORAGE_ERRNOS:
            return cur
        cur = cur.__cause__ or cur.__context__
    return None


def at_path(exc: OSError, path: Path | str) -> OSError:
    """``exc`` with ``path`` as its file name, where it has none (``write`` and ``fsync``
    errors name no file); its message reduced to the errno's ``strerror``."""
    if exc.errno is None:
        return exc
    where = exc.filename if exc.filename is not None else str(path)
    return OSError(exc.errno, os.strerror(exc.errno), where)  # the errno's subclass


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: Path | str, parts: Iterable[str | bytes | memoryview], *,
                 durable: bool = True) -> None:
    """Write ``parts`` to a temporary file beside ``path``, fsync, then rename into place.

    ``durable=False`` leaves out the fsync, for files whose reader checks them and treats a
    damaged one as absent (a cache entry that is recomputed): the rename still makes a
    killed run leave nothing half-written under ``path``, but a power cut may leave the
    renamed file empty or torn.  Text parts are UTF-8 with ``\\n`` line endings.  On any error
    (including Ctrl-C) the temporary file is removed and ``path`` is left as it was; a storage
    error (full disk, unwritable folder) is raised as an ``OSError`` naming ``path``.
    """
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise (OSError(exc.errno, os.strerror(exc.errno), str(path))
               if exc.errno in STORAGE_ERRNOS else exc) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            for part in parts:
                fh.write(part.encode() if isinstance(part, str) else part)
            fh.flush()
            if durable:
                os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the usual mode
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError) and exc.errno in STORAGE_ERRNOS:
            raise OSError(exc.errno, os.strerror(exc.errno), str(path)) from None
        raise


def atomic_write_text(path: Path | str, text: str) -> None:
    atomic_write(path, [text])


def is_atomic_leftover(p: Path) -> bool:
    """True for the temporary file of an :func:`atomic_write` that was killed mid-way."""
    return p.name.startswith(".") and p.name.endswith(".tmp") and p.is_file()


def link_or_copy(src: Path | str, dst: Path | str) -> bool:
    """Make ``dst`` the same bytes as ``src``: a hard link where the file system allows one (no
    bytes duplicated; both names are read-only by convention, as the cache's are), else a copy.
    Returns True when linked."""
    import shutil

    try:
        os.link(src, dst)
        return True
    except OSError as exc:
        if exc.errno not in (errno.EXDEV, errno.EPERM, errno.EMLINK, errno.ENOTSUP, errno.EACCES):
            raise
    shutil.copyfile(src, dst)
    return False


def reference_dir() -> Path:
    """``<checkout>/../shared/data/real/reference``: the reference files (robot models, tables)
    some models are built from, read at run time and never copied into the project."""
    return Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real" / "reference"
