"""The workspace lock: one synpipe run at a time per ``data/processed/``.

A POSIX record lock (``fcntl.lockf``, ``F_SETLK``) on ``data/processed/.run.lock``, not an
``flock``.  An ``flock`` belongs to the open file description, which a ``fork`` shares:
a pool worker forked while the run held it kept it after the run was killed (its PPID 1),
and every later run waited forever.  Close-on-exec does not help a fork without exec, and
closing the descriptor in the worker only covers the forks synpipe makes itself.  A record
lock belongs to the process: no child inherits it, whatever the start method (fork,
forkserver, spawn, a Dask nanny), and the kernel drops it the moment its holder dies,
kill -9 included.  It also works on NFS, where a shared workspace lives.

Two consequences of per-process locks are handled here: a second lock of the same
workspace in the holding process would succeed (and closing its descriptor would release
the first one), so a process-wide registry refuses it; and the file's text (``pid N on
HOST, since HH:MM:SS``, emptied on a clean release) names the holder, so a run that finds
the lock free but a line left behind knows its previous holder was killed and says that it
took the lock over.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import re
import socket
import struct
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from synpipe.errors import LockError
from synpipe.fsutil import STORAGE_ERRNOS, at_path

_HELD: set[str] = set()  # lock files this process holds
_HELD_GUARD = threading.Lock()
os.register_at_fork(after_in_child=_HELD.clear)  # a child holds nothing (record locks)

_BUSY = (errno.EAGAIN, errno.EACCES)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def _kernel_holder(fd: int) -> int | None:
    """The pid holding a write lock on ``fd`` (Linux ``F_GETLK``), or None."""
    if not sys.platform.startswith("linux") or sys.maxsize <= 2**32:
        return None  # struct flock differs between systems (and 32-bit builds)
    # struct flock { short l_type, l_whence; off_t l_start, l_len; pid_t l_pid; }
    fmt = "hhqqi"
    try:
        res = fcntl.fcntl(fd, fcntl.F_GETLK, struct.pack(fmt, fcntl.F_WRLCK, os.SEEK_SET, 0, 0, 0)
                          + b"\0" * 8)
        l_type, _, _, _, pid = struct.unpack_from(fmt, res)
    except (OSError, struct.error):
        return None
    return pid if l_type != fcntl.F_UNLCK and pid > 0 else None


class WorkspaceLock:
    """``with WorkspaceLock(path, say).hold(wait=True): ...`` holds the lock."""

    def __init__(self, path: Path, say: Callable[[str], None]) -> None:
        self.path = Path(path)
        self.say = say
        self.host = socket.gethostname()

    def _recorded(self, fd: int) -> tuple[int | None, str, str]:
        """(pid, host, text) of the line the holder wrote."""
        try:
            text = os.pread(fd, 200, 0).decode(errors="replace").strip()
        except OSError:
            text = ""
        m = re.match(r"pid (\d+)(?: on (\S+?))?,", text)
        if m is None:
            return None, "", text
        return int(m.group(1)), m.group(2) or self.host, text

    def _describe_holder(self, fd: int) -> str:
        pid, host, text = self._recorded(fd)
        real = _kernel_holder(fd)
        if real is not None and real != pid:
            return f"pid {real}"  # it has not written its line yet
        return text or "another process"

    @contextlib.contextmanager
    def hold(self, *, wait: bool = True) -> Iterator[None]:
        key = str(self.path.resolve())
        with _HELD_GUARD:
            mine = key in _HELD
            if not mine:
                _HELD.add(key)
        if mine:
            raise LockError(f"{self.path.parent}: expected a free workspace, got one in use by "
                            f"synpipe (pid {os.getpid()}, this process)")
        try:
            fd = self._open()
            try:
                self._acquire(fd, wait)
                try:
                    yield
                finally:
                    self._release(fd)
            finally:
                os.close(fd)
        finally:
            with _HELD_GUARD:
                _HELD.discard(key)

    def _open(self) -> int:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            # O_CLOEXEC (Python's default): an exec'd child does not even get the descriptor
            return os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
        except OSError as exc:
            raise at_path(exc, self.path) if exc.errno in STORAGE_ERRNOS else exc from None

    def _acquire(self, fd: int, wait: bool) -> None:
        try:
            fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in _BUSY:
                raise
            holder = self._describe_holder(fd)
            if not wait:
                raise LockError(f"{self.path.parent}: expected a free workspace, got one in use "
                                f"by synpipe ({holder}); retry later or drop --no-wait") from None
            self.say(f"[yellow]waiting[/] for the synpipe run holding this workspace ({holder}) "
                     "to finish ...")
            fcntl.lockf(fd, fcntl.LOCK_EX)  # the kernel wakes us when its holder exits
        pid, host, _ = self._recorded(fd)
        if pid is not None and pid != os.getpid():
            # a clean release empties the file: a line left in it is a run that was killed
            where = "" if host == self.host else f" on {host}"
            state = ("which is no longer running" if host == self.host and not _pid_alive(pid)
                     else "which no longer holds it")
            self.say(f"[yellow]took over[/] the workspace lock of pid {pid}{where}, {state}")
        line = f"pid {os.getpid()} on {self.host}, since {time.strftime('%H:%M:%S')}\n"
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, line.encode(), 0)
        except OSError as exc:
            fcntl.lockf(fd, fcntl.LOCK_UN)
            raise at_path(exc, self.path) if exc.errno in STORAGE_ERRNOS else exc from None

    @staticmethod
    def _release(fd: int) -> None:
        with contextlib.suppress(OSError):
            os.ftruncate(fd, 0)  # the run ended cleanly: nobody to take over from
        with contextlib.suppress(OSError):
            fcntl.lockf(fd, fcntl.LOCK_UN)
