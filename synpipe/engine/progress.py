"""What a run says while it works: one line when a stage instance starts and when it ends, and
a heartbeat of every long-running instance.

Every output mode gets the same lines (a terminal, a pipe, ``nohup``, CI)::

    [3/41] fit:grasps/pca_pos started at 0:12 (never run)
      still running: fit:bimanual/ae_pos, 45 s (training 12/20)
    [5/41] fit:grasps/pca_pos done in 12.3 s at 0:24 on tcp://127.0.0.1:40313

``[k/N]``: N is the number of instances this run computes (what ``--dry-run`` would run; an
instance that turns out to be cached after all, because an upstream result came out byte for
byte the same, leaves the count), k counts the instances started (a ``started`` line) or
finished (a ``done`` line).  ``at m:ss`` is the time since the run started.

The heartbeat is for output that is not a terminal (a terminal has the stages' own progress
bars): at least every :data:`HEARTBEAT_S` seconds (``SYNPIPE_HEARTBEAT_S``) per running
instance, with the latest progress its stage reported (a map's items done, a network's epochs;
:meth:`synpipe.engine.context.StageContext.report_progress`), from whichever process or worker
runs it.  An instance's ``started`` line comes when a worker starts it (its first report), not
when it is handed to the executor, where it may wait for a free worker.

Everything goes through the run's rich console, so ``console.quiet`` silences it.
"""

from __future__ import annotations

import dataclasses
import os
import threading
import time

from rich.console import Console
from rich.markup import escape

from synpipe.errors import ConfigError

#: seconds between two heartbeat lines of one running instance (when output is not a terminal)
HEARTBEAT_S = 15.0
#: the environment variable that sets it (0: no heartbeat)
ENV_HEARTBEAT = "SYNPIPE_HEARTBEAT_S"
#: the Dask topic on which workers send their instances' progress to the client
TOPIC = "synpipe-progress"
#: the longest progress text a heartbeat shows
_MAX_INFO = 100


def heartbeat_interval() -> float:
    """:data:`HEARTBEAT_S`, or the seconds ``SYNPIPE_HEARTBEAT_S`` names (0 switches it off)."""
    raw = os.environ.get(ENV_HEARTBEAT, "").strip()
    if not raw:
        return HEARTBEAT_S
    try:
        value = float(raw)
    except ValueError:
        value = -1.0
    if not value >= 0 or value == float("inf"):
        raise ConfigError(f"{ENV_HEARTBEAT}: expected a number of seconds >= 0, got {raw!r}")
    return value


def clock(seconds: float) -> str:
    """``m:ss`` (``h:mm:ss`` from an hour on)."""
    s = int(seconds)
    h, m = divmod(s // 60, 60)
    return f"{h}:{m:02d}:{s % 60:02d}" if h else f"{m}:{s % 60:02d}"


@dataclasses.dataclass
class _Running:
    started: float  # monotonic
    due: float  # monotonic time of its next heartbeat
    info: str = ""


class RunProgress:
    """The start, end and heartbeat lines of one run.

    ``planned``: the instances the run is expected to compute (N of ``[k/N]``).
    ``heartbeat_s``: None takes :func:`heartbeat_interval`; 0 or a terminal console: none.
    Thread-safe: :meth:`update` is called from the threads that receive progress (a Dask
    client's event loop, a stage running in this process), the heartbeat from its own thread.
    """

    def __init__(self, console: Console, planned: list[str] | set[str], *,
                 heartbeat_s: float | None = None) -> None:
        self.console = console
        self.planned = set(planned)
        self.n_started = 0
        self.n_done = 0
        self.t0 = time.monotonic()
        self.interval = heartbeat_interval() if heartbeat_s is None else heartbeat_s
        self.beats = self.interval > 0 and not console.is_terminal
        self._running: dict[str, _Running] = {}
        self._why: dict[str, str] = {}  # queued, not started: why it runs
        self._seen: set[str] = set()  # started
        self._cond = threading.Condition()
        self._thread: threading.Thread | None = None
        self._closed = False

    @property
    def total(self) -> int:
        """N: the instances started so far and those planned that have not started."""
        return self.n_started + len(self.planned)

    def _at(self) -> str:
        return clock(time.monotonic() - self.t0)

    # -- the runner's events --------------------------------------------------------------
    def queued(self, inst: str, why: str = "") -> None:
        """``inst`` went to the executor, ``why`` (its ``started`` line comes when a worker
        starts it: :meth:`started`)."""
        with self._cond:
            self._why[inst] = why

    def started(self, inst: str, why: str | None = None) -> None:
        """A worker (or this process) started ``inst``; a second call is a no-op."""
        with self._cond:
            if inst in self._seen:
                return
            self._seen.add(inst)
            why = self._why.pop(inst, "") if why is None else why
            self.planned.discard(inst)
            self.n_started += 1
            now = time.monotonic()
            self._running[inst] = _Running(started=now, due=now + self.interval)
            line = f"[{self.n_started}/{self.total}] {inst} started at {self._at()}"
            self._cond.notify_all()
        self.console.print(f"[cyan]{escape(line)}[/]" + (f" [dim]({escape(why)})[/]" if why else ""))
        self._start_heartbeat()

    def not_run(self, inst: str) -> None:
        """``inst`` was planned but is not computed (cached after all, or dropped)."""
        with self._cond:
            self.planned.discard(inst)

    def done(self, inst: str, seconds: float, detail: str = "") -> None:
        self._end(inst, f"done in {seconds:.1f} s", detail, "green")

    def failed(self, inst: str, seconds: float | None = None) -> None:
        took = "" if seconds is None else f" after {seconds:.1f} s"
        self._end(inst, f"failed{took}", "", "red")

    def _end(self, inst: str, what: str, detail: str, colour: str) -> None:
        self.started(inst)  # its start event may come after its result (or never: a failed start)
        with self._cond:
            self.planned.discard(inst)
            self._running.pop(inst, None)
            self.n_done += 1
            line = f"[{self.n_done}/{self.total}] {inst} {what} at {self._at()}"
        self.console.print(f"[{colour}]{escape(line)}[/]" + (f"[dim]{escape(detail)}[/]" if detail else ""))

    def update(self, inst: str, info: str) -> None:
        """The latest progress of a running instance (shown by its next heartbeat); the first
        report of a queued instance starts it."""
        self.started(inst)
        with self._cond:
            run = self._running.get(inst)
            if run is not None:
                run.info = " ".join(str(info).split())[:_MAX_INFO]

    # -- heartbeat --------------------------------------------------------------------------
    def _start_heartbeat(self) -> None:
        if self.beats and self._thread is None and not self._closed:
            self._thread = threading.Thread(target=self._beat, name="synpipe-heartbeat", daemon=True)
            self._thread.start()

    def _beat(self) -> None:
        with self._cond:
            while not self._closed:
                now = time.monotonic()
                lines = []
                for inst, run in sorted(self._running.items(), key=lambda kv: kv[1].started):
                    if run.due <= now:
                        info = f" ({run.info})" if run.info else ""
                        lines.append(f"  still running: {inst}, {now - run.started:.0f} s{info}")
                        run.due = now + self.interval
                for line in lines:  # the console has its own lock; update() waits meanwhile
                    self.console.print(f"[dim]{escape(line)}[/]")
                nxt = min((r.due for r in self._running.values()), default=None)
                self._cond.wait(None if nxt is None else max(0.01, nxt - time.monotonic()))

    def close(self) -> None:
        """Stop the heartbeat (the end of the run)."""
        with self._cond:
            self._closed = True
            self._running.clear()
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None
