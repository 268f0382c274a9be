"""Where stage instances run: in this process (``serial``) or as tasks on a Dask cluster.

The runner (:mod:`synpipe.engine.runner`) keeps the cache logic: it computes every
instance's key on the client, serves what the store has, and hands each instance that
must be computed to an executor as one :class:`InstanceTask`.  The task runs the stage
module, commits its outputs to the content-addressed store (write to tmp, manifest last,
rename: :meth:`synpipe.engine.store.Store.commit`) and returns an :class:`InstanceResult`.
Instances whose upstream results are known run at the same time; the per-recording
``StageContext.map`` of a task running on Dask becomes tasks of the same cluster
(``worker_client``), so one slow dataset does not hold up the others.

Why a client-side loop and not one ``dask.delayed`` graph of the whole pipeline: an
instance's cache key contains the hashes of its upstream outputs, which exist only once
they ran; a cached instance must not be sent anywhere; and ``on_error: skip`` drops an
instance and its downstream while the rest go on.  The loop submits an instance as soon
as its key can be computed, so the cluster sees the same parallelism as a static graph.

This module is not imported by any stage, so it is not part of any cache key: how a
result was computed does not change what it is.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import functools
import importlib
import io
import json
import os
import shutil
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from rich.console import Console

from synpipe.errors import ConfigError, SynpipeError

#: environment variables naming the executor and an existing scheduler
ENV_EXECUTOR = "SYNPIPE_EXECUTOR"
ENV_SCHEDULER = "SYNPIPE_SCHEDULER"
EXECUTORS = ("dask", "serial")
#: the file of a cache entry that lists the per-item results it was made of
ITEM_LIST = "_items.json"
#: the embedded cluster listens here only: a Dask scheduler runs whatever its clients send
LOCALHOST = "127.0.0.1"
#: a task on a worker sends its stage's latest progress to the client this often (at most)
PROGRESS_EVERY_S = 1.0


@dataclasses.dataclass(frozen=True)
class InstanceTask:
    """Everything a worker needs to compute one stage instance (picklable)."""

    id: str
    module: str
    outputs: tuple[str, ...]
    vars: dict[str, str]
    inputs: dict[str, Any]
    raw_listings: dict[str, Any]
    params: dict[str, Any]
    cosmetic: dict[str, Any]
    store_root: Path
    key: str
    jobs: int
    #: hash of the stage's name, code and params: the per-item cache's salt
    item_salt: str = ""
    #: the hashes of the declared inputs, as in the cache key
    input_hashes: dict[str, Any] = dataclasses.field(default_factory=dict)
    #: the Dask scheduler's priority among the instances waiting for a worker (higher first):
    #: the longest chain of instances downstream of this one (:func:`synpipe.engine.runner.heights`)
    priority: int = 0


@dataclasses.dataclass(frozen=True)
class InstanceResult:
    """What a task hands back: the committed entry and where and when it ran."""

    id: str
    key: str
    files: dict[str, dict[str, object]]
    extra_inputs: dict[str, str]
    where: str
    started: float  # epoch seconds
    ended: float
    output: str = ""  # what the stage printed, when it ran away from the terminal
    cpu_s: float = 0.0
    reuse: str = ""  # "(n computed, m reused)" of a stage with a per-item cache

    @property
    def seconds(self) -> float:
        return self.ended - self.started


def _stamp(t: float) -> str:
    return _dt.datetime.fromtimestamp(t, _dt.UTC).isoformat(timespec="milliseconds")


def timeline_record(res: InstanceResult, run_started: float) -> dict[str, Any]:
    """The lock file's record of where and when an instance ran (``synpipe status --timeline``).

    ``cpu_s``: CPU seconds of the instance: its own thread, its per-recording tasks wherever
    they ran, and the local pool processes it started (:func:`_instance_cpu`).
    """
    return {"run": _stamp(run_started), "where": res.where, "started": _stamp(res.started),
            "ended": _stamp(res.ended), "seconds": round(res.seconds, 3), "cpu_s": round(res.cpu_s, 3)}


#: CPU seconds the per-recording tasks of the instance running in this thread took on the
#: cluster (added up by :func:`dask_map`).
_MAP_CPU = threading.local()


def _instance_cpu() -> float:
    """A CPU clock for the instance that runs in this thread: the thread's own CPU time, its map
    chunks' on the cluster and that of this process's reaped children (the local pool a serial
    run forks).  The process's clock counted every instance and map chunk that shared the
    worker at the time: two retargets seceded on one worker each showed the other's work."""
    import resource

    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.thread_time() + getattr(_MAP_CPU, "total", 0.0) + kids.ru_utime + kids.ru_stime


def run_instance(task: InstanceTask, *, console: Console | None = None,
                 mapper: Callable[..., Any] | None = None, where: str = "local",
                 report: Callable[[str], None] | None = None) -> InstanceResult:
    """Compute one instance and commit it to the store; runs on a worker or in this process.

    ``console``: where the stage prints (None: recorded and returned in the result, as on a
    worker, whose output nobody reads).  ``mapper``: how ``ctx.map`` runs its items (None:
    the context's own process pool).  ``report``: where the stage's progress goes (the run's
    heartbeat, :mod:`synpipe.engine.progress`).
    """
    from synpipe.engine.context import ITEMS, ItemCache, StageContext
    from synpipe.engine.hashing import hash_file
    from synpipe.engine.store import Store
    from synpipe.fsutil import STORAGE_ERRNOS, at_path

    store = Store(task.store_root)
    buffer = None
    if console is None:
        buffer = io.StringIO()
        console = Console(file=buffer, width=120, force_terminal=False, no_color=True)
    _MAP_CPU.total = 0.0
    started, cpu0 = time.time(), _instance_cpu()
    tmp = store.new_tmp(task.key)
    ctx = None
    committed = False
    try:
        ctx = StageContext(instance=task.id, vars=task.vars, inputs=task.inputs,
                           raw_files={n: (li.root, li.files) for n, li in task.raw_listings.items()},
                           raw_listings=task.raw_listings, params=task.params,
                           cosmetic=task.cosmetic, out=tmp, jobs=task.jobs, console=console,
                           mapper=mapper, input_hashes=task.input_hashes, on_progress=report,
                           item_cache=ItemCache(task.store_root / ITEMS, task.item_salt)
                           if task.item_salt else None)
        module = importlib.import_module(task.module)
        module.run(ctx)
        if ctx.item_keys:  # which per-item results this entry was made of (synpipe gc keeps them)
            (tmp / ITEM_LIST).write_text(json.dumps(sorted(set(ctx.item_keys)), indent=0) + "\n")
        for name in task.outputs:
            p = tmp / name.rstrip("/")
            if not (p.is_dir() if name.endswith("/") else p.is_file()):
                raise RuntimeError(f"stage {task.id} did not write its output {name}")
        extra = {str(p): hash_file(p) for p in sorted(ctx.extra_inputs) if p.is_file()}
        entry = store.commit(task.key, tmp, extra)
        committed = True
        # per-recording results, their arrays as references into the committed output; the
        # entry is complete without them (a full disk here costs the next run its reuse only)
        with contextlib.suppress(Exception):  # noqa: BLE001 - a cache of a complete entry
            ctx.flush_items(store.root, [str(entry.path.relative_to(store.root) / n) for n in entry.files])
    except OSError as exc:
        # a full disk or an unwritable cache inside a stage: the user's to fix, named by
        # the cache folder when the writer did not say which file (write, fsync, h5py)
        if exc.errno in STORAGE_ERRNOS:
            raise at_path(exc, task.store_root) from None
        raise
    finally:
        if ctx is not None and not committed:
            # the stage failed after its maps: keep what they computed, whole, for the re-run
            with contextlib.suppress(Exception):  # noqa: BLE001 - the stage's own error comes first
                ctx.flush_items()
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return InstanceResult(id=task.id, key=task.key, files=entry.files,
                          extra_inputs=entry.extra_inputs, where=where, started=started,
                          ended=time.time(), output=buffer.getvalue() if buffer else "",
                          cpu_s=_instance_cpu() - cpu0, reuse=ctx.reuse_line)


# -- executors --------------------------------------------------------------------------------
class Executor:
    """Runs :class:`InstanceTask` s; :meth:`wait` returns finished ones as (task id, result or error)."""

    name = "?"
    workers = 1

    def submit(self, task: InstanceTask) -> None:
        raise NotImplementedError

    def wait(self) -> list[tuple[str, InstanceResult | BaseException]]:
        raise NotImplementedError

    @property
    def busy(self) -> bool:
        raise NotImplementedError

    def close(self) -> None:
        """Release the cluster (a no-op for the serial executor)."""


class SerialExecutor(Executor):
    """One instance at a time, in this process; ``ctx.map`` on a local process pool (whose
    workers parallelise what BLAS threads would).

    For debugging (a breakpoint in a stage works) and as the baseline of ``make bench``.
    """

    name = "serial"

    def __init__(self, console: Console, report: Callable[[str, str], None] | None = None) -> None:
        self.console = console
        self.queue: list[InstanceTask] = []
        #: (instance id, progress) of the instance running, for the run's heartbeat
        self.report = report

    def submit(self, task: InstanceTask) -> None:
        self.queue.append(task)

    @property
    def busy(self) -> bool:
        return bool(self.queue)

    def wait(self) -> list[tuple[str, InstanceResult | BaseException]]:
        task = self.queue.pop(0)
        try:
            # BLAS keeps its threads here (one process: they are the parallelism the pool does not
            # give); so its rounding differs from a worker's, by 1e-15 .. 5e-12 relative on the
            # demo's PCA and geodesics; with one thread the suite's demo run took 416 s against 307
            report = None if self.report is None else functools.partial(self.report, task.id)
            if report is not None:
                report("")  # it starts now (the run's "started" line)
            return [(task.id, run_instance(task, console=self.console, report=report,
                                           where=f"{socket.gethostname()} pid {os.getpid()}"))]
        except SynpipeError as exc:
            return [(task.id, exc)]


def _map_chunk(fn: Callable[[Any], Any], items: Sequence[Any]) -> tuple[float, list[tuple[bool, Any]]]:
    """The chunk's results and the CPU seconds its thread spent on them."""
    from synpipe.engine.context import call_item

    cpu0 = time.thread_time()
    with _one_thread():
        out = [call_item(fn, it) for it in items]
    return time.thread_time() - cpu0, out


@contextlib.contextmanager
def _one_thread() -> Iterator[None]:
    """One BLAS / OpenMP / torch thread in this task (a worker process runs one task at a time:
    two processes of two OpenBLAS threads each made the standardised PCA 8x slower)."""
    from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]

    with threadpool_limits(limits=1):
        yield


_SECEDED = threading.local()


def dask_map(fn: Callable[[Any], Any], items: Sequence[Any],
             progress: Callable[[int], None] | None = None) -> list[tuple[bool, Any]]:
    """``ctx.map`` inside a task on a Dask worker: the items as tasks of the same cluster.

    The items go in chunks (a few per worker) because a task costs the scheduler about a
    millisecond and a recording's work is often less; they have a higher priority than any
    instance still waiting for a worker, so what has started finishes first.  The calling task
    secedes from its worker's pool for good (Dask's pattern for a task that waits on others):
    it frees its slot for the chunks, and it does not ``rejoin``, which would wait for the next
    task of that worker to end (a two-minute network fit made a PCA fit wait 40 s).  The
    worker runs one thread more than its slots until the task ends.  ``progress(n)``: called
    with the number of items done as chunks finish.
    """
    from distributed import as_completed, get_client, secede

    if not items:
        return []
    client = get_client()
    n_workers = max(1, sum(client.nthreads().values()))
    size = max(1, -(-len(items) // (n_workers * 4)))
    chunks = [list(items[i:i + size]) for i in range(0, len(items), size)]
    # the items (recordings, pickled figures: megabytes) go to the workers directly, not
    # through the scheduler inside the task graph
    data = client.scatter(chunks, hash=False)
    futures = client.map(_map_chunk, [fn] * len(chunks), data, pure=False, priority=100)
    if not getattr(_SECEDED, "done", False):
        secede()
        _SECEDED.done = True
    parts: dict[Any, list[tuple[bool, Any]]] = {}
    done = 0
    for fut, (cpu, part) in as_completed(futures, with_results=True):
        parts[fut] = part
        _MAP_CPU.total = getattr(_MAP_CPU, "total", 0.0) + cpu
        done += len(part)
        if progress is not None:
            progress(done)
    return [r for fut in futures for r in parts[fut]]


def _dask_task(task: InstanceTask) -> InstanceResult:
    """The function a Dask worker runs for one instance."""
    from distributed import get_worker

    from synpipe.engine.progress import TOPIC

    _SECEDED.done = False  # a thread of the worker's pool (a seceded one never runs another task)
    worker = get_worker()
    latest = [""]  # what the stage last reported (a list: set from the task's thread)
    stop = threading.Event()

    def keep(info: str) -> None:
        latest[0] = info

    def send() -> None:  # the latest progress to the client's heartbeat, as the scheduler's events
        sent = ""
        while not stop.wait(PROGRESS_EVERY_S):
            if latest[0] != sent:
                sent = latest[0]
                worker.log_event(TOPIC, {"id": task.id, "info": sent})

    worker.log_event(TOPIC, {"id": task.id, "info": ""})  # it starts now (the run's "started" line)
    sender = threading.Thread(target=send, name=f"synpipe-progress-{task.id}", daemon=True)
    sender.start()
    try:
        with _one_thread():
            return run_instance(task, console=None, mapper=dask_map, where=worker.address,
                                report=keep)
    finally:
        stop.set()


def _check_worker(paths: list[str], cache: str) -> str | None:
    """On a worker: None when it can read every raw folder and write the cache, else why not."""
    for p in paths:
        if not os.path.isdir(p) or not os.access(p, os.R_OK | os.X_OK):
            return f"cannot read the raw folder {p}"
    probe = Path(cache) / "tmp"
    try:
        probe.mkdir(parents=True, exist_ok=True)
        f = probe / f".probe.{socket.gethostname()}.{os.getpid()}"
        f.write_bytes(b"synpipe")
        f.unlink()
    except OSError as exc:
        return f"cannot write the cache {cache} ({os.strerror(exc.errno or 0).lower()})"
    return None


def _die_with_parent() -> None:
    """On an embedded worker: end with the process that started it (the fork server, which
    ends with the client; or the client itself where workers are spawned)."""
    from synpipe.engine.context import die_with_parent

    die_with_parent(os.getppid())


#: Dask settings of the embedded cluster: the workers' statistical profiler (a thread sampling
#: every task's stack every 10 ms) off; the event-loop tick that only feeds "event loop was
#: unresponsive" warnings every 1 s instead of 20 ms; the system monitor (dashboard plots)
#: every 2 s instead of 0.5 s; the nanny's memory check every 1 s instead of 0.1 s.  And glibc
#: keeps its own heap-trimming policy: Dask's nanny sets ``MALLOC_TRIM_THRESHOLD_=65536`` for its
#: workers, which hands freed memory back to the OS at once and maps it again on the next array
#: (a cold PCA-only run on one worker: 964 000 page faults with it, 254 000 without, 169 000 on
#: the serial executor; 5.7 s of system time with it, about 4 s without)
_QUIET = {
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
}


def refuse_in_a_starting_worker() -> None:
    """A spawned worker re-runs the main script: one that calls ``synpipe.run`` without an
    ``if __name__ == "__main__":`` guard ran it again inside each starting worker, which waited
    for the workspace lock its parent holds, and the run hung without a word.  multiprocessing
    marks a process that is still starting as inheriting; there this is one error instead."""
    import multiprocessing

    if getattr(multiprocessing.current_process(), "_inheriting", False):
        raise ConfigError('synpipe.run was called while a Dask worker process was starting: each worker '
                          'runs the script again, so put the call under if __name__ == "__main__": '
                          "(docs/python-api.md)")


def _script_hint() -> str:
    """Where the run comes from a script of the user's (not the synpipe command): the likely
    reason its workers did not start (:func:`refuse_in_a_starting_worker`, which
    :func:`synpipe.api.run` calls first, stops them)."""
    main = getattr(sys.modules.get("__main__"), "__file__", None)
    if main is None or Path(main).name in ("synpipe", "__main__.py", "cli.py"):
        return ""
    return (f'; if {Path(main).name} calls synpipe.run outside if __name__ == "__main__":, put it '
            "there (each worker runs the script again)")


class DaskExecutor(Executor):
    """Instances as tasks on a ``distributed.Client``: an embedded ``LocalCluster`` or a scheduler."""

    name = "dask"

    def __init__(self, console: Console, *, jobs: int, scheduler: str | None = None,
                 security: Any = None, check: tuple[list[Path], Path] | None = None,
                 report: Callable[[str, str], None] | None = None) -> None:
        import logging

        from distributed import Client, LocalCluster

        self.console = console
        self.futures: dict[Any, str] = {}
        self._done: Any = None  # distributed.as_completed over the submitted futures
        self.cluster = None
        if scheduler is None:
            # processes, one thread each (torch and BLAS are not thread-safe to share, and the
            # GIL); scheduler, nannies, workers on 127.0.0.1 only; no dashboard.  Workers are
            # spawned (Dask's default): a fork server that imports numpy, scipy, h5py, pandas and
            # matplotlib once took 8.3 s to start against 3.4 s, on 2 cores (the spawned workers
            # import in parallel, and only what their tasks need)
            # (the scheduler always runs an HTTP server: on a free port of 127.0.0.1, serving nothing).
            # The housekeeping that serves a dashboard (which we do not run) is off or slowed
            # (_QUIET): measured on an idle 2-worker cluster, it cost 2.3 CPU-seconds per 20 s
            # (12 % of a core: at that rate 35 CPU-s over a 300 s demo run), 0.4 without
            import dask

            try:
                with dask.config.set({"distributed.scheduler.http.routes": [], **_QUIET}):
                    self.cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                                                host=LOCALHOST, dashboard_address=f"{LOCALHOST}:0",
                                                scheduler_kwargs={"dashboard": False},
                                                silence_logs=logging.ERROR)
            except (OSError, RuntimeError, TimeoutError) as exc:  # no free port, no processes, ...
                raise ConfigError(f"the embedded Dask cluster did not start ({exc}); run with "
                                  f"--executor serial{_script_hint()}") from None
            self.client = Client(self.cluster, set_as_default=False)
            # a worker of a killed run must not live on (the nanny's pipe covers most cases;
            # this covers a nanny that is killed with the client)
            self.client.run(_die_with_parent)
            self.where = "embedded cluster"
        else:
            try:
                self.client = Client(scheduler, security=security, timeout="20s",
                                     set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise ConfigError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
            self.where = scheduler
        self.workers = max(1, sum(self.client.nthreads().values()))
        if check is not None and scheduler is not None:
            self._check(*check)
        if report is not None:  # the instances' progress, sent by their workers (_dask_task)
            from synpipe.engine.progress import TOPIC

            def received(event: tuple[float, Any]) -> None:
                msg = event[1]
                if isinstance(msg, dict):
                    report(str(msg.get("id", "")), str(msg.get("info", "")))

            self.client.subscribe_topic(TOPIC, received)

    def _check(self, raw: list[Path], cache: Path) -> None:
        if not self.client.nthreads():
            raise ConfigError(f"{self.where}: the scheduler has no workers")
        answers = self.client.run(_check_worker, [str(p) for p in raw], str(cache))
        bad = {addr: why for addr, why in answers.items() if why}
        if bad:
            addr, why = sorted(bad.items())[0]
            more = f" (and {len(bad) - 1} more worker(s))" if len(bad) > 1 else ""
            raise ConfigError(f"worker {addr}: {why}{more}; the workspace must be on a path "
                              "every worker sees (say NFS)")

    def submit(self, task: InstanceTask) -> None:
        # pure=False: the cache decides what is reused, not Dask's key of the arguments
        fut = self.client.submit(_dask_task, task, pure=False, key=f"synpipe-{task.id}-{task.key[:12]}",
                                 priority=task.priority)
        self.futures[fut] = task.id
        if self._done is None:
            from distributed import as_completed

            self._done = as_completed([fut], loop=self.client.loop)
        else:
            self._done.add(fut)

    @property
    def busy(self) -> bool:
        return bool(self.futures)

    def wait(self) -> list[tuple[str, InstanceResult | BaseException]]:
        assert self._done is not None
        done = [next(self._done)]
        done += self._done.next_batch(block=False) if self._done.has_ready() else []
        out: list[tuple[str, InstanceResult | BaseException]] = []
        for fut in done:
            tid = self.futures.pop(fut)
            try:
                out.append((tid, fut.result()))
            except SynpipeError as exc:
                out.append((tid, exc))
            except OSError as exc:
                out.append((tid, exc))
        return out

    def close(self) -> None:
        for fut in self.futures:
            fut.cancel()
        self.futures.clear()
        with contextlib.suppress(Exception):
            self.client.close()
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close()


def resolve_executor(name: str | None) -> str:
    """``name`` checked; None is the default, dask."""
    name = name or "dask"
    if name not in EXECUTORS:
        raise ConfigError(f"--executor: expected one of {', '.join(EXECUTORS)}, got {name!r}")
    return name


def security_from(tls: Any) -> Any:
    """Dask's security settings for a ``tls://`` scheduler (None without certificates)."""
    if tls is None:
        return None
    from distributed.security import Security

    return Security(tls_ca_file=str(tls.ca_file), tls_client_cert=str(tls.cert),
                    tls_client_key=str(tls.key), require_encryption=True)
