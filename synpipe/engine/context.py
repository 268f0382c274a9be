"""What a stage's ``run(ctx)`` receives: its inputs, params, output folder and a map."""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import hashlib
import itertools
import multiprocessing
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from synpipe.engine.hashing import hash_file, hash_json
from synpipe.errors import StageError, SynpipeError

T = TypeVar("T")
R = TypeVar("R")


@dataclasses.dataclass(frozen=True)
class Failure:
    """A recording a stage could not process (``on_error: skip`` quarantines it)."""

    item: str
    message: str


_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
_PARENT_POLL_S = 0.5


def _set_pdeathsig(sig: int) -> bool:
    """Ask the kernel to send ``sig`` to this process when its parent dies (Linux only)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(_PR_SET_PDEATHSIG, sig, 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(_PARENT_POLL_S)
        if os.getppid() != parent:  # re-parented: the run is gone
            os._exit(1)


def die_with_parent(parent: int) -> None:
    """Make this worker process end when process ``parent`` does, kill -9 included.

    The initializer of every worker process synpipe starts: a worker that outlives its
    run keeps the run's stdout and stderr pipes open (a wrapper reading them waits
    forever) and burns CPU for nobody.  Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)``;
    elsewhere (or if prctl fails) a daemon thread that notices the re-parenting within
    half a second.  Independent of the pool that starts the worker, so a Dask worker can
    run it too (a worker plugin's ``setup``).
    """
    # the signal comes when the thread that forked us ends: the pool is made and used by
    # the thread calling map(), which outlives it
    if not _set_pdeathsig(signal.SIGKILL):
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                         name="synpipe-parent-watch").start()
    if os.getppid() != parent:  # the parent died before the death signal was set
        os._exit(1)


#: the per-item cache's folder under ``data/processed``
ITEMS = "items"
#: bytes of the blake2b digest that heads every per-item cache entry
_DIGEST = 16
#: arrays at least this big are stored as a reference to an equal dataset of the stage's output
_REF_MIN_BYTES = 256


class _Stale(Exception):
    """A per-item entry refers to an output dataset that is gone or no longer holds its bytes."""


def array_key(arr: np.ndarray) -> tuple[str, tuple[int, ...], str]:
    """(dtype, shape, hash of the bytes): what makes two arrays equal for the per-item cache."""
    import xxhash

    a = np.ascontiguousarray(arr)
    return a.dtype.str, tuple(int(n) for n in a.shape), xxhash.xxh3_128_hexdigest(a.data)


ArrayIndex = dict[tuple[str, tuple[int, ...], str], tuple[str, str]]


def index_arrays(root: Path, files: Iterable[str], wanted: set[tuple[str, tuple[int, ...]]]) -> ArrayIndex:
    """array key -> (file relative to ``root``, where) for the arrays of the HDF5 files ``files``
    (relative to ``root``) whose dtype and shape are in ``wanted``: whole datasets, and the
    recordings' rows of a recording store (``data/<k>[start:stop]``, :mod:`synpipe.io.store`)."""
    import h5py

    from synpipe.io.store import store_arrays

    index: ArrayIndex = {}
    for rel in files:
        if not rel.endswith(".h5"):
            continue
        try:
            f = h5py.File(root / rel, "r")
        except OSError:
            continue
        with f:
            for where, arr in store_arrays(root / rel, f):
                if (arr.dtype.str, arr.shape) in wanted:
                    index.setdefault(array_key(arr), (rel, where))

            def visit(name: str, obj: Any, rel: str = rel) -> None:
                if isinstance(obj, h5py.Dataset) and (obj.dtype.str, obj.shape) in wanted:
                    index.setdefault(array_key(obj[()]), (rel, name))
            f.visititems(visit)
    return index


#: ``where`` of an array that is some rows of a dataset: ``name[start:stop]``
_ROWS = re.compile(r"^(.*)\[(\d+):(\d+)\]$")


@dataclasses.dataclass(frozen=True)
class ItemCache:
    """Results of a stage's per-recording function, keyed by the item's content.

    ``salt`` is the hash of the stage's name, code and params (the runner's); an item's key
    is that and the item's own content key (a raw file's hash, a recording's digest), so a
    cached result is reused exactly when recomputing it would run the same code on the same
    bytes with the same params.  Files an item's result was made from besides the item itself
    (a calibration a recording names, read by the reader) are stored with their hashes and
    checked on reuse.  Each result is a pickle written to a temporary file and renamed, so a
    killed run leaves none half-written; the file starts with the payload's digest, so one torn
    by a power cut reads as absent.  Only synpipe writes this folder (like the rest of
    the cache), so unpickling it trusts nothing the cache does not already trust.

    No bytes twice: an array of the result that the stage's committed output holds too (a
    recording's time, angles and velocities, written to its ``recordings.h5``) is pickled as a
    reference to them (file relative to the store, dataset path and rows, dtype, shape and hash
    of the bytes), checked when it is read back; an entry whose dataset is gone or changed
    (``synpipe gc`` removed the output) reads as absent and is recomputed.  The stage's runner
    re-points every entry a run used to the run's own output (:meth:`StageContext.flush_items`):
    an entry refers to the output of the last run that computed its stage, and costs a recompute
    (never a wrong result) once that output is gone.
    """

    root: Path
    salt: str
    _files: dict[str, Any] = dataclasses.field(default_factory=dict, compare=False, repr=False)

    def key(self, item_key: str) -> str:
        return hash_json([self.salt, item_key])

    def path(self, key: str) -> Path:
        return self.root / key[:2] / f"{key}.pkl"

    def get(self, key: str) -> tuple[bool, Any]:
        import io
        import pickle

        try:
            data = self.path(key).read_bytes()
        except OSError:
            return False, None
        digest, payload = data[:_DIGEST], memoryview(data)[_DIGEST:]  # no copy of the payload
        if digest != hashlib.blake2b(payload, digest_size=_DIGEST).digest():
            return False, None  # torn by a crash (entries are written without fsync)
        buf = io.BytesIO(data)
        buf.seek(_DIGEST)
        unpickler = pickle.Unpickler(buf)
        unpickler.persistent_load = self._dataset  # type: ignore[method-assign]
        try:
            value, deps = unpickler.load()
        except (EOFError, pickle.UnpicklingError, ValueError, TypeError, AttributeError,
                ImportError, _Stale):
            return False, None
        for dep, digest in deps.items():
            try:
                if hash_file(Path(dep)) != digest:
                    return False, None
            except OSError:
                return False, None
        return True, value

    def _dataset(self, ref: Any) -> np.ndarray:
        import h5py

        try:
            tag, rel, name, dtype, shape, digest = ref
            f = self._files.get(rel)
            if f is None:
                f = self._files[rel] = h5py.File(self.root.parent / rel, "r")
            rows = _ROWS.match(name)
            arr = f[rows.group(1)][int(rows.group(2)):int(rows.group(3))] if rows else f[name][()]
        except (OSError, KeyError, ValueError, TypeError) as exc:
            raise _Stale(str(ref)) from exc
        if tag != "h5" or array_key(arr) != (dtype, tuple(shape), digest):
            raise _Stale(str(ref))
        return arr

    def close(self) -> None:
        """Close the output files :meth:`get` opened to read referenced arrays."""
        for f in self._files.values():
            with contextlib.suppress(Exception):
                f.close()
        self._files.clear()

    def put(self, key: str, value: Any, deps: Iterable[Path] = (),
            arrays: ArrayIndex | None = None) -> None:
        """Store ``value``; its arrays found in ``arrays`` (:func:`index_arrays` of the stage's
        committed output) as references to them."""
        import io
        import pickle

        from synpipe.fsutil import atomic_write

        hashes = {}
        for d in sorted({Path(p).resolve() for p in deps}):
            with contextlib.suppress(OSError):
                hashes[str(d)] = hash_file(d)
        path = self.path(key)
        path.parent.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        pickler = pickle.Pickler(buf, protocol=pickle.HIGHEST_PROTOCOL)
        if arrays:
            def ref(obj: Any) -> Any:
                if type(obj) is np.ndarray and obj.nbytes >= _REF_MIN_BYTES:  # not a masked array
                    k = array_key(obj)
                    if k in arrays:
                        return ("h5", *arrays[k], *k)
                return None
            pickler.persistent_id = ref  # type: ignore[method-assign]
        pickler.dump((value, hashes))
        payload = buf.getbuffer()
        # not fsynced (a cache entry, checked by its digest on reading): an fsync per recording
        # cost ingest 0.5 ms of wall time per file
        atomic_write(path, [hashlib.blake2b(payload, digest_size=_DIGEST).digest(), payload],
                     durable=False)


def _arrays_in(value: Any, out: set[tuple[str, tuple[int, ...]]]) -> None:
    """Add (dtype, shape) of the arrays of ``value`` (recordings, containers of them) to ``out``."""
    if isinstance(value, np.ndarray):
        if value.nbytes >= _REF_MIN_BYTES:
            out.add((value.dtype.str, tuple(int(n) for n in value.shape)))
    elif isinstance(value, dict):
        for v in value.values():
            _arrays_in(v, out)
    elif isinstance(value, list | tuple):
        for v in value:
            _arrays_in(v, out)
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        for fld in dataclasses.fields(value):
            _arrays_in(getattr(value, fld.name), out)


def call_item(fn: Callable[[Any], Any], item: Any) -> tuple[bool, Any]:
    """``(True, fn(item))``, or ``(False, message)`` when ``fn`` raises a :class:`SynpipeError`."""
    try:
        return True, fn(item)
    except SynpipeError as exc:
        return False, str(exc)


#: The function and items of the map whose forked pool is running: a forked worker inherits them
#: and is sent only indices.  Pickling every item to the workers cost the parent as much CPU as
#: the work itself on cheap items (derive of 588 MMM recordings on 2 workers: 4.6 CPU-s in the
#: parent against 3.8 for the whole stage in one process).
_FORKED: tuple[Callable[[Any], Any], Sequence[Any]] | None = None


def _call_forked(i: int) -> tuple[bool, Any]:
    """:func:`call_item` on item ``i`` of the map this forked worker was started for."""
    assert _FORKED is not None, "a forked map worker without its map"
    fn, items = _FORKED
    return call_item(fn, items[i])


@dataclasses.dataclass
class StageContext:
    """Inputs and services of one stage instance.

    Attributes
    ----------
    instance : str
        e.g. ``"fit:grasps/pca_pos"``.
    vars : dict
        ``{"dataset": ..., "model": ...}`` as the stage is instantiated.
    inputs : dict
        Input name -> Path, or list of (instance id, Path) for ``*`` inputs.
    raw_files : dict
        For ``raw:`` inputs: name -> (root, sorted list of file paths).
    params : dict
        The declared config keys and their values (part of the cache key).
    cosmetic : dict
        Settings that are not part of the key (report title, colours).
    out : Path
        The temporary folder the stage writes its outputs into.
    """

    instance: str
    vars: dict[str, str]
    inputs: dict[str, Any]
    raw_files: dict[str, tuple[Path, list[Path]]]
    params: dict[str, Any]
    cosmetic: dict[str, Any]
    out: Path
    jobs: int = 1
    console: Console = dataclasses.field(default_factory=Console)
    notes: list[str] = dataclasses.field(default_factory=list)
    extra_inputs: set[Path] = dataclasses.field(default_factory=set)
    #: for ``raw:`` inputs: name -> the whole listing (files not read, with their reasons)
    raw_listings: dict[str, Any] = dataclasses.field(default_factory=dict)
    #: how :meth:`map` runs its items when not on the local process pool: a function
    #: ``(fn, items, progress=None) -> [(ok, value), ...]`` (the Dask executor sends them to its
    #: cluster), which calls ``progress(n_done)`` as items finish
    mapper: Callable[..., list[tuple[bool, Any]]] | None = None
    #: per-item results of earlier runs (None: every item is computed)
    item_cache: ItemCache | None = None
    #: the hashes of the declared inputs, as in the cache key (a raw folder: path -> file hash)
    input_hashes: dict[str, Any] = dataclasses.field(default_factory=dict)
    #: the item keys :meth:`map` used (written beside the outputs, for ``synpipe gc``)
    item_keys: list[str] = dataclasses.field(default_factory=list)
    #: "(n computed, m reused)" of the last cached map, for the runner's "done" line
    reuse_line: str = ""
    #: (item key, result, files it was made from) of the cached maps, for :meth:`flush_items`
    pending_items: list[tuple[str, Any, list[Path]]] = dataclasses.field(default_factory=list)
    #: output file name -> array key -> dataset path, of the arrays the stage wrote through
    #: :meth:`array_sink`: :meth:`flush_items` takes them from here instead of reading it back
    written_arrays: dict[str, dict[tuple[str, tuple[int, ...], str], str]] = dataclasses.field(
        default_factory=dict)
    #: where :meth:`report_progress` sends the instance's progress (the run's heartbeat,
    #: :mod:`synpipe.engine.progress`); None: nowhere
    on_progress: Callable[[str], None] | None = None

    def report_progress(self, info: str) -> None:
        """Tell the run how far this instance is (``"training 12/20"``), for its heartbeat.
        Cheap: the receiver keeps the latest (a worker sends it on once a second)."""
        if self.on_progress is not None:
            with contextlib.suppress(Exception):  # noqa: BLE001 - progress must not fail a stage
                self.on_progress(info)

    def flush_items(self, root: Path | None = None, files: Iterable[str] = ()) -> None:
        """Write the per-item results of this instance's cached maps.

        ``files``: the committed output's files, relative to the store ``root``: a result's
        arrays that they hold are written as references to them.  None of them (the stage
        failed after its map): every result keeps its own bytes, so a re-run after the fix
        still reuses them.
        """
        if self.item_cache is None or not self.pending_items:
            return
        index: ArrayIndex = {}
        if root is not None:
            files = list(files)
            # what the stage said it wrote (array_sink) is not read back: hashing the output's
            # arrays again cost ~1 CPU-s per 100 MB (ingest and derive of 588 MMM recordings)
            read = [rel for rel in files if Path(rel).name not in self.written_arrays]
            for rel in files:
                for akey, name in self.written_arrays.get(Path(rel).name, {}).items():
                    index.setdefault(akey, (rel, name))
            if read:
                wanted: set[tuple[str, tuple[int, ...]]] = set()
                for _, value, _ in self.pending_items:
                    _arrays_in(value, wanted)
                for akey, where in index_arrays(root, read, wanted).items():
                    index.setdefault(akey, where)
        for key, value, deps in self.pending_items:
            self.item_cache.put(key, value, deps, index)
        self.pending_items.clear()

    def array_sink(self, name: str) -> Callable[[str, np.ndarray], None]:
        """A callback for a writer of the output file ``name`` (``on_array`` of
        :func:`synpipe.io.store.write_recordings`): each array written, by its dataset path, for
        :meth:`flush_items`'s references."""
        arrays = self.written_arrays.setdefault(name, {})

        def wrote(dataset: str, arr: np.ndarray) -> None:
            arrays.setdefault(array_key(arr), dataset)
        return wrote

    def depends_on(self, path: Path) -> None:
        """Declare a file the stage read that is not one of its declared inputs.

        Its hash is stored with the result, which is only reused while the file
        is unchanged (a calibration file a recording names, outside the raw folder).
        """
        self.extra_inputs.add(Path(path).resolve())

    def param(self, dotted_suffix: str) -> Any:
        """The declared param whose key ends with ``dotted_suffix``."""
        for k, v in self.params.items():
            if k == dotted_suffix or k.endswith("." + dotted_suffix):
                return v
        raise KeyError(dotted_suffix)

    @contextlib.contextmanager
    def progress(self, desc: str, total: int) -> Iterator[Callable[[str], None]]:
        """A progress bar of ``total`` steps; yields ``step(info)``, which advances it by one and
        shows ``info`` (e.g. the current losses) beside it.  Silent when not on a terminal."""
        with Progress(TextColumn(f"  {self.instance} {desc}"), BarColumn(), MofNCompleteColumn(),
                      TimeElapsedColumn(), TextColumn("{task.fields[info]}"), console=self.console,
                      transient=True, disable=not self.console.is_terminal) as bar:
            task = bar.add_task(desc, total=total, info="")
            done = 0

            def step(info: str = "") -> None:
                nonlocal done
                done += 1
                bar.update(task, advance=1, info=info)
                self.report_progress(f"{desc} {done}/{total}" + (f": {info}" if info else ""))

            yield step

    def note(self, msg: str) -> None:
        self.notes.append(msg)
        self.console.print(f"  [dim]{self.instance}:[/] {msg}")

    def map(self, fn: Callable[[T], R], items: Sequence[T], *, desc: str = "",
            labels: Sequence[str] | None = None, keys: Sequence[str] | None = None,
            deps: Callable[[R], Iterable[Path]] | None = None,
            light: bool = False) -> tuple[list[R | None], list[Failure]]:
        """Apply the pure function ``fn`` to every item, on ``jobs`` worker processes (or as
        tasks of the Dask executor's cluster).

        Returns the results in order (None where an item failed) and the failures:
        each :class:`SynpipeError` raised by ``fn`` becomes a :class:`Failure`.  Any
        other exception is a bug and propagates.

        ``keys``: a content key per item (a raw file's hash, :meth:`Recording.digest`): an item
        whose result an earlier run cached is not computed again, and the stage's line says
        how many were computed and how many reused.  ``deps(result)``: the other files that
        result was made from (checked by hash before it is reused).  Failures are not cached.

        ``light``: off a cluster the items run in this process, one at a time: for items that are
        quick (milliseconds: a recording's moments or error sums), where a local pool's start
        would cost more than it saves, and for work that must not run in forked children (torch
        training after this process ran torch).  On a cluster they are tasks all the same.
        """
        if keys is None or self.item_cache is None:
            return self._map(fn, items, desc=desc, labels=labels, light=light)
        labels = list(labels) if labels is not None else [str(i) for i in range(len(items))]
        full = [self.item_cache.key(k) for k in keys]
        self.item_keys.extend(full)
        results: list[Any] = [None] * len(items)
        todo = []
        for i, key in enumerate(full):
            hit, value = self.item_cache.get(key)
            if hit:
                results[i] = value
            else:
                todo.append(i)
        self.item_cache.close()
        got, failures = self._map(fn, [items[i] for i in todo], desc=desc, labels=[labels[i] for i in todo],
                                  light=light)
        for i, value in zip(todo, got, strict=True):
            if value is not None:
                results[i] = value
        # written once the output is committed (flush_items), reused ones too: their arrays then
        # refer to this run's output, not to the one this run replaces
        self.pending_items += [(full[i], v, list(deps(v)) if deps is not None else [])
                               for i, v in enumerate(results) if v is not None]
        self.reuse_line = f"({len(todo)} computed, {len(items) - len(todo)} reused)"
        return results, failures

    def _map(self, fn: Callable[[T], R], items: Sequence[T], *, desc: str = "",
             labels: Sequence[str] | None = None,
             light: bool = False) -> tuple[list[R | None], list[Failure]]:
        labels = list(labels) if labels is not None else [str(i) for i in range(len(items))]
        results: list[R | None] = [None] * len(items)
        failures: list[Failure] = []
        n = len(items)

        def advanced(done: int) -> None:
            self.report_progress(f"{desc or 'items'} {done}/{n}")

        advanced(0)
        if self.mapper is not None:
            for i, (ok, val) in enumerate(self.mapper(fn, items, progress=advanced)):
                self._collect(i, ok, val, labels, results, failures)
            return results, failures
        global _FORKED
        jobs = 1 if light else min(self.jobs, max(1, len(items) // 4))
        pool = None
        forked = False
        outer = _FORKED  # a map inside a forked worker's item keeps that worker's map
        first: list[tuple[bool, Any]] = []
        if jobs > 1:
            # the first item here, before forking: what fn imports on its first call (scipy.signal
            # for derive's velocities, ...) is then inherited by every worker instead of imported
            # by each of them again (a --raw run of the small demo: 6 derive stages x 2 workers)
            first.append(call_item(fn, items[0]))
            # start the workers before the progress bar's refresh thread: forking a
            # process that runs threads can copy a held lock into the child
            ctx = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
            forked = ctx.get_start_method() == "fork"
            if forked:
                _FORKED = (fn, items)
            pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx,
                                       initializer=die_with_parent, initargs=(os.getpid(),))
            pool.submit(int).result()
        try:
            with Progress(TextColumn(f"  {self.instance} {desc}"), BarColumn(),
                          MofNCompleteColumn(), TimeElapsedColumn(), console=self.console,
                          transient=True, disable=not self.console.is_terminal) as progress:
                task = progress.add_task(desc, total=len(items))
                if pool is None:
                    outs: Iterable[tuple[bool, Any]] = (call_item(fn, it) for it in items)
                else:
                    chunk = max(1, (n - 1) // (jobs * 8))
                    rest = (pool.map(_call_forked, range(1, n), chunksize=chunk) if forked else
                            pool.map(call_item, [fn] * (n - 1), items[1:], chunksize=chunk))
                    outs = itertools.chain(first, rest)
                for i, (ok, val) in enumerate(outs):
                    self._collect(i, ok, val, labels, results, failures)
                    progress.advance(task)
                    advanced(i + 1)
        finally:
            if pool is not None:
                pool.shutdown(cancel_futures=True)
            if forked:
                _FORKED = outer
        return results, failures

    @staticmethod
    def _collect(i: int, ok: bool, val: Any, labels: Sequence[str], results: list[Any],
                 failures: list[Failure]) -> None:
        if ok:
            results[i] = val
        else:
            failures.append(Failure(labels[i], val))


def raise_or_quarantine(failures: list[Failure], on_error: str) -> None:
    """With ``on_error: fail`` the first failure stops the stage."""
    if failures and on_error == "fail":
        extra = f" (and {len(failures) - 1} more)" if len(failures) > 1 else ""
        raise StageError(failures[0].message + extra)
