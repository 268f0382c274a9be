"""Run, inspect and force stage instances against the content-addressed cache."""

from __future__ import annotations

import dataclasses
import importlib
import json
import os
import re
import shutil
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import yaml
from rich.console import Console
from rich.markup import escape

from synpipe.config import PipelineConfig
from synpipe.engine import codehash
from synpipe.engine.context import ITEMS
from synpipe.engine.executor import (
    ENV_EXECUTOR,
    ENV_SCHEDULER,
    ITEM_LIST,
    DaskExecutor,
    Executor,
    InstanceResult,
    InstanceTask,
    SerialExecutor,
    resolve_executor,
    security_from,
    timeline_record,
)
from synpipe.engine.hashing import HashMemo, hash_file, hash_json
from synpipe.engine.lock import WorkspaceLock
from synpipe.engine.progress import RunProgress
from synpipe.engine.rawfiles import RawListing, list_raw
from synpipe.engine.spec import InputRef, Instance, StageSpec, downstream_of, expand, load_specs
from synpipe.engine.store import Entry, Store
from synpipe.errors import ConfigError, LockError, StageError, SynpipeError
from synpipe.extras import check_plan
from synpipe.fsutil import STORAGE_ERRNOS, at_path, atomic_write_text, is_atomic_leftover

# libyaml when present: the lock file holds every raw file's hash
_Dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

PROCESSED = Path("data") / "processed"
#: the lock file is rewritten at most this often during a run (and at its end)
LOCK_WRITE_EVERY_S = 10.0
REPORTS = Path("reports")


@dataclasses.dataclass
class Outcome:
    """What happened (or would happen) to one stage instance."""

    id: str
    state: str  # "skipped" | "ran" | "would run" | "fresh" | "stale" | "missing" | "dropped"
    reason: str = ""
    seconds: float = 0.0
    vars: dict[str, str] = dataclasses.field(default_factory=dict)


def raw_files(root: Path) -> list[Path]:
    """The files of a raw folder that ingest reads (see :func:`synpipe.engine.rawfiles.list_raw`)."""
    return list_raw(root).files


class Workspace:
    """A project folder: ``data/processed/`` (cache, locks) and ``reports/``."""

    def __init__(self, root: Path, console: Console | None = None) -> None:
        self.root = Path(root).resolve()
        self.processed = self.root / PROCESSED
        self.store = Store(self.processed)
        self.console = console or Console()

    def lock_path(self, name: str) -> Path:
        return self.processed / "locks" / f"{name}.lock.yaml"

    @contextmanager
    def exclusive(self, *, wait: bool = True) -> Iterator[None]:
        """Hold the workspace lock; a second synpipe waits (saying so) or refuses.

        The lock dies with this process and is never inherited by its workers
        (:mod:`synpipe.engine.lock`); one left behind by a killed run is taken over.
        """
        with WorkspaceLock(self.processed / ".run.lock", self.console.print).hold(wait=wait):
            yield

    def clean_leftovers(self) -> int:
        """Remove what interrupted runs left behind; call only while holding the lock.

        The store's temporary folders, half-published report folders
        (``reports/.<name>.tmp.<pid>``, ``reports/.<name>.old.<pid>``) and the temporary
        files of atomic writes (lock files, the hash memo).  Nothing else writes there, and
        the lock says no other run is writing now.
        """
        n = self.store.clean_tmp()
        reports = self.root / REPORTS
        if reports.is_dir():
            for p in reports.iterdir():
                if p.is_dir() and p.name.startswith(".") and re.search(r"\.(tmp|old)\.\d+$", p.name):
                    shutil.rmtree(p, ignore_errors=True)
                    n += 1
        for folder in (self.processed, self.processed / "locks"):
            if folder.is_dir():
                for p in folder.iterdir():
                    if is_atomic_leftover(p):
                        p.unlink(missing_ok=True)
                        n += 1
        # per-recording results and shared blobs are written under a dot name and renamed
        for folder in (self.processed / ITEMS, self.store.blobs):
            for p in folder.glob("*/.*") if folder.is_dir() else ():
                p.unlink(missing_ok=True)
                n += 1
        return n


#: the parsed stage code of earlier runs (:func:`synpipe.engine.codehash.load_memo`)
CODE_MEMO = "codehash.json"


#: Dask priorities of instances stay below this: the items of a running instance's map
#: (:func:`synpipe.engine.executor.dask_map`, priority 100) go first
_MAX_INSTANCE_PRIORITY = 99


def heights(plan: list[Instance]) -> dict[str, int]:
    """Per instance of the plan, the number of instances on the longest chain downstream of it
    within the plan (0 for one that nothing in the plan needs), at most 99.

    The executor submits an instance once its upstream results are known, and the cluster then
    runs the waiting ones highest first: a chain that starts late (the demo's primitives:
    ``retarget:vmp_*`` after the grasps' VMP, then derive, split, fit, grasp, evaluate,
    figures, report) goes before figures that only the report waits for.  Dask's default, the
    order of submission, left the demo's ``derive:vmp_*`` 16 s behind them at the end of a run.
    """
    ids = {i.id for i in plan}
    down: dict[str, list[str]] = {i.id: [] for i in plan}
    for inst in plan:
        for u in inst.upstream:
            if u in ids:
                down[u].append(inst.id)
    out: dict[str, int] = {}

    def height(i: str) -> int:
        if i not in out:
            out[i] = min(_MAX_INSTANCE_PRIORITY, max((height(d) + 1 for d in down[i]), default=0))
        return out[i]

    for inst in plan:
        height(inst.id)
    return out


class Pipeline:
    """A config's stage instances bound to a workspace."""

    def __init__(self, cfg: PipelineConfig, workspace: Workspace,
                 specs: list[StageSpec] | None = None, *, executor: str | None = None,
                 scheduler: str | None = None) -> None:
        self.cfg = cfg
        #: the executor and scheduler asked for on the command line (else env, then config)
        self.executor = executor
        self.scheduler = scheduler
        self._exec: Executor | None = None
        self._run_started = time.time()
        self.ws = workspace
        self.console = workspace.console
        self.specs = specs or load_specs()
        self.instances = expand(self.specs, cfg)
        self.by_id = {i.id: i for i in self.instances}
        self.memo = HashMemo(self.ws.processed / "hashmemo.json")
        codehash.load_memo(self.ws.processed / CODE_MEMO)
        self.lock: dict[str, Any] = self._read_lock()
        self._listings: dict[str, RawListing] = {}
        self._trees: dict[str, dict[str, str]] = {}
        self._lock_dirty = False
        self._lock_written = time.monotonic()
        #: instance id -> (the instance that failed, its error) for every instance not run under
        #: on_error: skip: the one that failed and everything downstream of it
        self.dropped: dict[str, tuple[str, str]] = {}
        #: the start / end / heartbeat lines of the run in progress
        self.progress: RunProgress | None = None
        #: instance id -> its :func:`heights` in the plan being run (the executor's priorities)
        self.heights: dict[str, int] = {}

    # -- lock file --------------------------------------------------------------------
    def _read_lock(self) -> dict[str, Any]:
        path = self.ws.lock_path(self.cfg.name)
        try:
            data = yaml.load(path.read_text(), Loader=_Loader)
        except OSError:
            return {}
        except yaml.YAMLError:
            data = None
        stages = data.get("stages") if isinstance(data, dict) else None
        if not isinstance(stages, dict) or not all(isinstance(v, dict) for v in stages.values()):
            # the lock only explains; the cache is keyed by content, so this loses nothing
            self.console.print(f"[yellow]warning:[/] {path} is not a synpipe lock file; "
                               "ignoring it (it is rewritten by this run)")
            return {}
        return dict(stages)

    def _write_lock(self) -> None:
        path = self.ws.lock_path(self.cfg.name)
        path.parent.mkdir(parents=True, exist_ok=True)
        order = [i.id for i in self.instances]
        stages = {k: self.lock[k] for k in order if k in self.lock}
        text = "# synpipe lock file: per stage its cache key, inputs, params and outputs\n"
        text += yaml.dump({"pipeline": self.cfg.name, "stages": stages}, Dumper=_Dumper,
                          sort_keys=False, width=100)
        atomic_write_text(path, text)

    # -- selection --------------------------------------------------------------------
    def select(self, target: str | None) -> list[Instance]:
        """Instances up to and including stage ``target`` and those they need (all when None)."""
        if target is None:
            return list(self.instances)
        names = [s.name for s in self.specs]
        if target not in names:
            raise ConfigError(f"expected a stage name ({', '.join(names)}), got {target!r}")
        last = names.index(target)
        keep = set(names[: last + 1])
        wanted = {i.id for i in self.instances if i.stage.name in keep}
        # and what they need from later stages (a retarget of generated motions needs generate)
        todo = list(wanted)
        while todo:
            for up in self.by_id[todo.pop()].upstream:
                if up not in wanted and up in self.by_id:
                    wanted.add(up)
                    todo.append(up)
        return [i for i in self.instances if i.id in wanted]

    def match(self, pattern: str) -> set[str]:
        """Instance ids named by ``pattern``: a stage name or an instance id."""
        ids = {i.id for i in self.instances if i.id == pattern or i.stage.name == pattern}
        if not ids:
            known = ", ".join(dict.fromkeys(i.stage.name for i in self.instances))
            raise ConfigError(f"--force: expected a stage ({known}) or an instance id "
                              f"such as {self.instances[-2].id}, got {pattern!r}")
        return ids

    # -- keys -------------------------------------------------------------------------
    def _input_hashes(self, inst: Instance, entries: dict[str, Entry]) -> dict[str, Any] | None:
        """Hashes of every input, or None when an upstream result is not known."""
        out: dict[str, Any] = {}
        for ref in inst.inputs:
            if ref.raw_dataset is not None:
                out[ref.name] = self._raw_tree(ref.raw_dataset)
                continue
            if ref.file_key is not None:
                out[ref.name] = {} if ref.file_path is None else {
                    Path(ref.file_path).name: self.memo.file_hash(self._config_file(ref)),
                    **self._file_deps(ref)}
                continue
            hashes = {}
            for up in ref.upstream:
                if ref.many and up in self.dropped:
                    continue  # on_error: skip left it out; the report lists it
                if up not in entries:
                    return None
                entry = entries[up]
                if ref.file not in entry.files:
                    raise StageError(f"{up}: expected output {ref.file}, it produced "
                                     f"{', '.join(sorted(entry.files))}")
                hashes[up] = entry.files[ref.file]["hash"]
            out[ref.name] = hashes
        dropped = self._dropped_upstream(inst)
        if dropped:
            out["dropped"] = dropped
        return out

    def _raw_tree(self, dataset: str) -> dict[str, str]:
        """The hashes of a raw folder's files (and of what it does not read), once per run like its
        listing (the run's count of what it computes has hashed them before its first instance)."""
        if dataset not in self._trees:
            listing = self.listing(dataset)
            tree = self.memo.hash_tree(listing.root, listing.files)
            # what is not read is part of the key too: a new broken link is reported by a re-run
            if listing.ignore_file is not None:
                tree[listing.ignore_file.name] = self.memo.file_hash(listing.ignore_file)
            tree.update({rel: "ignored" for rel in listing.ignored})
            tree.update({rel: kind for rel, kind, _ in listing.problems})
            self._trees[dataset] = dict(sorted(tree.items()))
        return dict(self._trees[dataset])

    def _dropped_upstream(self, inst: Instance) -> dict[str, list[str]]:
        """The dropped instances whose outputs ``inst`` would have taken (its ``*`` inputs), each
        with ``[the instance that failed, its error]``."""
        ups = {u for ref in inst.inputs if ref.many for u in ref.upstream}
        return {u: list(self.dropped[u]) for u in sorted(ups) if u in self.dropped}

    def listing(self, dataset: str) -> RawListing:
        """The raw folder of ``dataset``, listed once per run."""
        if dataset not in self._listings:
            from synpipe.io.registry import recording_suffixes

            d = self.cfg.datasets[dataset]
            self._listings[dataset] = list_raw(self._raw_root(dataset), include=d.include,
                                               suffixes=sorted(recording_suffixes()))
        return self._listings[dataset]

    def _raw_root(self, dataset: str) -> Path:
        root = self.cfg.datasets[dataset].raw
        if root is None:  # the spec gives raw inputs only to stages "when" raw is set
            raise ConfigError(f"datasets.{dataset}: expected a raw folder, got none")
        return root

    def _file_deps(self, ref: InputRef) -> dict[str, str]:
        """The hashes of the files a ``file:`` input is made of (``input_files`` of its stage: a
        xacro's includes, a URDF's meshes), each named by its path relative to the input's folder.
        A file its function cannot read lists nothing: the stage's own error names it."""
        if ref.file_deps is None or ref.file_path is None:
            return {}
        module, _, func = ref.file_deps.partition(":")
        top = Path(ref.file_path).resolve()
        try:
            files = getattr(importlib.import_module(module), func)(top)
        except (SynpipeError, ImportError):  # the stage's run says why (an extra not installed)
            return {}
        out = {}
        for f in files:
            f = Path(f)
            name = os.path.relpath(f, top.parent)
            out[name] = self.memo.file_hash(f) if f.is_file() else "absent"
        return out

    @staticmethod
    def _config_file(ref: InputRef) -> Path:
        path = Path(str(ref.file_path))
        if not path.is_file():
            raise ConfigError(f"{ref.file_key}: expected a readable file, got "
                              f"{'a folder' if path.is_dir() else 'nothing'} at {path}")
        return path

    def _key(self, inst: Instance, inputs: dict[str, Any]) -> tuple[str, dict[str, str]]:
        digest, closure = codehash.code_hash(inst.stage.module, *inst.code_modules)
        key = hash_json({"stage": inst.id, "code": digest, "inputs": inputs,
                         "params": inst.params})
        return key, closure

    @staticmethod
    def _item_salt(inst: Instance, closure: dict[str, str]) -> str:
        """What a per-recording result depends on besides the recording: the stage's code (its
        ``closure`` from :meth:`_key`) and params (not the instance or its other inputs: a
        recording moved to another dataset of the same settings is the same work)."""
        return hash_json({"stage": inst.stage.name, "code": hash_json(closure), "params": inst.params})

    def _why(self, inst: Instance, inputs: dict[str, Any], closure: dict[str, str]) -> str:
        prev = self.lock.get(inst.id)
        if prev is None:
            return "never run"
        reasons = []
        for name, hashes in inputs.items():
            old = prev.get("inputs", {}).get(name, {})
            if old != hashes:
                changed = sorted(k for k in set(old) | set(hashes) if old.get(k) != hashes.get(k))
                shown = ", ".join(changed[:3]) + (f" +{len(changed) - 3}" if len(changed) > 3 else "")
                reasons.append(f"input {name} changed ({shown})")
        for k, v in inst.params.items():
            if prev.get("params", {}).get(k, object()) != v:
                reasons.append(f"param {k} changed to {v!r}")
        old_code = prev.get("code", {})
        mods = sorted(m for m in set(old_code) | set(closure) if old_code.get(m) != closure.get(m))
        if mods:
            reasons.append("code changed (" + ", ".join(mods[:4]) + ")")
        if not reasons:
            return "cache entry missing"
        return "; ".join(reasons)

    # -- running ----------------------------------------------------------------------
    def run(self, *, target: str | None = None, force: list[str] | None = None,
            dry_run: bool = False) -> list[Outcome]:
        plan = self.select(target)
        check_plan(self.cfg, plan)  # a missing extra (torch, mujoco): one error line, before anything runs
        forced = downstream_of(self.instances, set().union(*(self.match(f) for f in force or [])))
        entries: dict[str, Entry] = {}
        outcomes: list[Outcome] = []
        if dry_run:
            return self._inspect(plan, forced, dry=True)
        self._run_started = time.time()
        n_clean = self.ws.clean_leftovers()
        if n_clean:
            self.console.print(f"[dim]removed {n_clean} leftover(s) of an interrupted run[/]")
        # N of the [k/N] lines: what a dry run would compute
        todo = [o.id for o in self._inspect(plan, forced, dry=True) if o.state == "would run"]
        self.progress = RunProgress(self.console, todo)
        try:
            self._run_plan(plan, forced, entries, outcomes)
        finally:  # the lock file explains the cache: written whatever happened (not after each stage:
            self.progress.close()
            self._flush_lock(force=True)  # it holds every raw file's hash, a large file to rewrite)
            codehash.save_memo(self.ws.processed / CODE_MEMO)
        if "report" in entries:
            self._publish(entries["report"])
        return outcomes

    def _flush_lock(self, *, force: bool = False) -> None:
        """Write the lock file if it changed, at most every :data:`LOCK_WRITE_EVERY_S` unless ``force``."""
        if self._lock_dirty and (force or time.monotonic() - self._lock_written >= LOCK_WRITE_EVERY_S):
            self._write_lock()
            self._lock_dirty = False
            self._lock_written = time.monotonic()

    def _run_plan(self, plan: list[Instance], forced: set[str], entries: dict[str, Entry],
                  outcomes: list[Outcome]) -> None:
        """Submit every instance whose upstream results are known; collect as they finish.

        Cached instances are served on the spot; the others go to the executor, which runs
        as many at once as it has workers.  ``on_error: skip`` drops a failing instance and
        everything downstream of it while the rest go on.
        """
        pending = list(plan)
        self.heights = heights(plan)
        running: dict[str, tuple[Instance, str, dict[str, Any], dict[str, str], str]] = {}
        by_id: dict[str, Outcome] = {}
        try:
            while pending or running:
                ready = self._ready(pending, running)
                while ready is not None:  # a cached instance frees its downstream at once
                    pending.remove(ready)
                    out = self._start(ready, forced, entries, running)
                    if out is not None:
                        by_id[ready.id] = out
                    ready = self._ready(pending, running)
                if not running:
                    if pending:  # pragma: no cover - the plan is upstream-first
                        raise StageError(f"{pending[0].id}: upstream results missing")
                    break
                for tid, res in self._executor().wait():
                    inst, key, inputs, closure, why = running.pop(tid)
                    by_id[tid] = self._finish(inst, key, inputs, closure, why, res, entries)
        finally:
            if self._exec is not None:
                self._exec.close()
                self._exec = None
        order = {i.id: n for n, i in enumerate(plan)}
        outcomes.extend(sorted(by_id.values(), key=lambda o: order[o.id]))

    @staticmethod
    def _ready(pending: list[Instance], running: dict[str, Any]) -> Instance | None:
        """The first pending instance whose upstream instances have all finished."""
        blocked = {i.id for i in pending} | set(running)
        return next((i for i in pending if not (i.upstream & blocked)), None)

    def _start(self, inst: Instance, forced: set[str], entries: dict[str, Entry],
               running: dict[str, Any]) -> Outcome | None:
        """Serve ``inst`` from the cache, drop it, or submit it (then None: it is running)."""
        progress = self._progress()
        lost = sorted(u for u in inst.upstream if u in self.dropped)
        if lost and not all(r.many for r in inst.inputs if r.upstream):
            root, msg = self.dropped[lost[0]]
            self.dropped[inst.id] = (root, msg)
            progress.not_run(inst.id)
            return Outcome(inst.id, "dropped", f"not run: {root} failed", vars=dict(inst.vars))
        try:
            inputs = self._input_hashes(inst, entries)
            if inputs is None:  # pragma: no cover - upstream failed before
                raise StageError(f"{inst.id}: upstream results missing")
            key, closure = self._key(inst, inputs)
            entry, stale_extra = (None, "") if inst.id in forced else self._get(key)
            if entry is not None:
                progress.not_run(inst.id)
                self.console.print(f"[green]skipped[/] {inst.id} [dim](unchanged, {key[:10]})[/]")
                self._record(inst, key, inputs, closure, entry, entries)
                return Outcome(inst.id, "skipped", vars=dict(inst.vars))
            why = "forced" if inst.id in forced else (stale_extra or self._why(inst, inputs, closure))
            task = self._task(inst, key, entries, inputs, closure)
            executor = self._executor()
            progress.queued(inst.id, why)
            executor.submit(task)
        except SynpipeError as exc:
            return self._drop(inst, exc)
        running[inst.id] = (inst, key, inputs, closure, why)
        return None

    def _finish(self, inst: Instance, key: str, inputs: dict[str, Any], closure: dict[str, str],
                why: str, res: InstanceResult | BaseException, entries: dict[str, Entry]) -> Outcome:
        if isinstance(res, BaseException):
            self._progress().failed(inst.id)
        if isinstance(res, OSError):
            raise res
        if isinstance(res, SynpipeError):
            return self._drop(inst, res)
        if isinstance(res, BaseException):  # pragma: no cover - the executors return only these
            raise res
        for line in res.output.splitlines():
            self.console.print(f"  {escape(line)}")
        entry = Entry(key=res.key, path=self.ws.store.entry_path(res.key), files=res.files,
                      extra_inputs=res.extra_inputs)
        where = "" if self._exec is None or self._exec.name == "serial" else f" on {res.where}"
        reuse = f" {res.reuse}" if res.reuse else ""
        self._progress().done(inst.id, res.seconds, where + reuse)
        self._record(inst, key, inputs, closure, entry, entries,
                     ran=timeline_record(res, self._run_started))
        return Outcome(inst.id, "ran", why, res.seconds, vars=dict(inst.vars))

    def _drop(self, inst: Instance, exc: SynpipeError) -> Outcome:
        """``on_error: skip``: leave ``inst`` and everything that needs it out, with the reason;
        the report covers the rest.  The report itself cannot be skipped."""
        skip = self.cfg.on_error.value == "skip"
        if not skip or inst.stage.name == "report" or isinstance(exc, (ConfigError, LockError)):
            raise exc
        msg = " ".join(str(exc).split("\n"))
        self.dropped[inst.id] = (inst.id, msg)
        self.console.print(f"[red]dropped[/] {inst.id}: {escape(msg)}")
        return Outcome(inst.id, "dropped", msg, vars=dict(inst.vars))

    def _record(self, inst: Instance, key: str, inputs: dict[str, Any], closure: dict[str, str],
                entry: Entry, entries: dict[str, Entry], ran: dict[str, Any] | None = None) -> None:
        entries[inst.id] = entry
        record: dict[str, Any] = {
            "key": key,
            "inputs": inputs,
            "params": inst.params,
            "code": closure,
            "outputs": entry.output_hashes,
        }
        if ITEM_LIST in entry.files:  # the per-recording results it was made of
            try:
                record["items"] = json.loads(entry.file(ITEM_LIST).read_text())
            except (OSError, ValueError):
                pass
        prev = self.lock.get(inst.id) or {}
        if ran is not None:  # where and when it ran (synpipe status --timeline)
            record["ran"] = ran
        elif prev.get("key") == key and "ran" in prev:
            record["ran"] = prev["ran"]
        if prev != record:
            self.lock[inst.id] = record
            self._lock_dirty = True
            self._flush_lock()
        self.memo.save()

    def _executor(self) -> Executor:
        """The executor, started when the first instance must be computed (a no-op run starts none)."""
        if self._exec is None:
            ex = self.cfg.execution
            # the command line first (--scheduler means dask), then the environment, then the config
            name = resolve_executor(self.executor or ("dask" if self.scheduler else None)
                                    or os.environ.get(ENV_EXECUTOR) or ex.executor)
            report = self._progress().update
            if name == "serial":
                self._exec = SerialExecutor(self.console, report=report)
            else:
                scheduler = self.scheduler or os.environ.get(ENV_SCHEDULER) or ex.scheduler
                raw = sorted({d.raw for d in self.cfg.datasets.values() if d.raw is not None})
                t0 = time.perf_counter()
                self._exec = DaskExecutor(self.console, jobs=self.cfg.jobs, scheduler=scheduler,
                                          security=security_from(ex.tls), check=(raw, self.ws.processed),
                                          report=report)
                self.console.print(f"[dim]dask: {self._exec.workers} worker(s), {self._exec.where} "
                                   f"({time.perf_counter() - t0:.1f} s to start)[/]")
        return self._exec

    def _progress(self) -> RunProgress:
        """The lines of the run in progress (a plan run without :meth:`run` gets its own)."""
        if self.progress is None:
            self.progress = RunProgress(self.console, [])
        return self.progress

    def _get(self, key: str, *, discard: bool = True) -> tuple[Entry | None, str]:
        """The valid entry for ``key`` (or None) and, if it is stale, why."""
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            entry = self.ws.store.get(key, discard=discard)
        for w in caught:
            self.console.print(f"[yellow]warning:[/] {w.message}")
        if entry is None:
            return None, ""
        for path, digest in entry.extra_inputs.items():
            p = Path(path)
            if not p.is_file() or self.memo.file_hash(p) != digest:
                return None, f"input {p.name} changed"
        return entry, ""

    def _task(self, inst: Instance, key: str, entries: dict[str, Entry],
              input_hashes: dict[str, Any], closure: dict[str, str]) -> InstanceTask:
        listings = {r.name: self.listing(r.raw_dataset) for r in inst.inputs if r.raw_dataset is not None}
        inputs = self._input_paths(inst, entries)
        dropped = self._dropped_upstream(inst)
        if dropped:
            inputs["dropped"] = [{"instance": u, "failed": root, "message": msg,
                                  **self.by_id[root].vars}
                                 for u, (root, msg) in dropped.items()]
        return InstanceTask(id=inst.id, module=inst.stage.module, outputs=tuple(inst.stage.outputs),
                            vars=dict(inst.vars), inputs=inputs, raw_listings=listings,
                            params=inst.params, cosmetic=self.cfg.report.model_dump(mode="json"),
                            store_root=self.ws.processed, key=key, jobs=self.cfg.jobs,
                            item_salt=self._item_salt(inst, closure), input_hashes=input_hashes,
                            priority=self.heights.get(inst.id, 0))

    def _input_paths(self, inst: Instance, entries: dict[str, Entry]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for ref in inst.inputs:
            if ref.file_key is not None:
                out[ref.name] = None if ref.file_path is None else Path(ref.file_path)
            elif ref.raw_dataset is not None:
                out[ref.name] = self._raw_root(ref.raw_dataset)
            elif ref.many:
                out[ref.name] = [(u, entries[u].file(ref.file)) for u in ref.upstream
                                 if u not in self.dropped]
            else:
                out[ref.name] = entries[ref.upstream[0]].file(ref.file)
        return out

    @staticmethod
    def _published(dest: Path, entry: Entry) -> bool:
        """True when ``dest`` holds exactly the files of ``entry`` (checked by hash)."""
        try:
            stamp = json.loads((dest / ".synpipe-report").read_text())
        except (OSError, ValueError):
            return False
        if stamp.get("outputs") != entry.output_hashes:
            return False
        return all((dest / name).is_file() and hash_file(dest / name) == digest
                   for name, digest in entry.output_hashes.items())

    def _publish(self, entry: Entry) -> None:
        """Copy the report entry to ``reports/<name>/``, swapping the folder atomically."""
        dest = self.ws.root / REPORTS / self.cfg.name
        if self._published(dest, entry):
            return
        tmp = dest.with_name(f".{dest.name}.tmp.{os.getpid()}")
        target = dest.parent
        try:
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.rmtree(tmp, ignore_errors=True)
            # not copytree: it gathers a full disk's errors into one shutil.Error without errno
            tmp.mkdir()
            target = tmp
            for src in sorted(entry.path.rglob("*")):
                target = tmp / src.relative_to(entry.path)
                if src.is_dir():
                    target.mkdir()
                elif src.name != "_manifest.json":
                    shutil.copy2(src, target)
            target = tmp / ".synpipe-report"
            target.write_text(json.dumps(
                {"key": entry.key, "outputs": entry.output_hashes}, indent=1) + "\n")
        except OSError as exc:
            shutil.rmtree(tmp, ignore_errors=True)  # free the space; the next run copies again
            if exc.errno in STORAGE_ERRNOS:
                raise at_path(exc, target) from None
            raise
        old = dest.with_name(f".{dest.name}.old.{os.getpid()}")
        if dest.exists():
            os.replace(dest, old)
        os.replace(tmp, dest)
        shutil.rmtree(old, ignore_errors=True)
        self.console.print(f"report: {dest / 'index.html'}")

    # -- status / dry run ---------------------------------------------------------------
    def timeline(self) -> tuple[str | None, list[dict[str, Any]]]:
        """Where and when each instance of the latest run ran: (that run's start, rows by start).

        Instances the latest run served from the cache are not in it (they ran before)."""
        runs = [(k, r["ran"]) for k, r in self.lock.items() if isinstance(r.get("ran"), dict)]
        if not runs:
            return None, []
        latest = max(str(r.get("run", "")) for _, r in runs)
        rows = [{"id": k, **r} for k, r in runs if str(r.get("run", "")) == latest]
        return latest, sorted(rows, key=lambda r: (str(r["started"]), r["id"]))

    def status(self) -> list[Outcome]:
        return self._inspect(list(self.instances), set(), dry=False)

    def _inspect(self, plan: list[Instance], forced: set[str], *, dry: bool) -> list[Outcome]:
        entries: dict[str, Entry] = {}
        pending: set[str] = set()
        outcomes = []
        for inst in plan:
            inputs = self._input_hashes(inst, entries)
            if inputs is None or inst.id in forced:
                ups = sorted(inst.upstream & pending)
                why = "forced" if inst.id in forced else f"after {', '.join(ups)}"
                state = "would run" if dry else ("stale" if inst.id in self.lock else "missing")
                outcomes.append(Outcome(inst.id, state, why))
                pending.add(inst.id)
                continue
            key, closure = self._key(inst, inputs)
            entry, stale_extra = self._get(key, discard=False)
            if entry is not None:
                entries[inst.id] = entry
                outcomes.append(Outcome(inst.id, "skip" if dry else "fresh"))
            else:
                why = stale_extra or self._why(inst, inputs, closure)
                state = "would run" if dry else ("stale" if inst.id in self.lock else "missing")
                outcomes.append(Outcome(inst.id, state, why))
                pending.add(inst.id)
        return outcomes
