"""The ``synpipe`` command line: parses arguments, loads the config once, calls the engine.

Every command is a thin wrapper around :func:`_run`; user errors
(:class:`~synpipe.errors.SynpipeError`) are caught in :func:`main` only and printed
as one ``error:`` line each, with exit status 1.
"""

from __future__ import annotations

import contextlib
import enum
import json
import logging
import math
import shlex
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from typer.core import TyperArgument, TyperCommand

from synpipe.errors import ConfigError, SynpipeError

if TYPE_CHECKING:  # the config module (pydantic) is imported by the commands that read a config
    from synpipe.config import PipelineConfig



class _Command(TyperCommand):
    """A command whose help names each argument by its metavar only: typer prints the annotation's
    type beside it (``FILE... <list[Path]>``) and braces around a required one in the usage line
    (``{FILE}...``), which say nothing to a user; here ``FILE...``, ``[FILE]``, as click writes them."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        for p in self.params:
            if isinstance(p, TyperArgument):
                p.display_type_rich = lambda ctx: None  # type: ignore[method-assign]

    def collect_usage_pieces(self, ctx: Any) -> list[str]:
        pieces = [self.options_metavar] if self.options_metavar else []
        for p in self.get_params(ctx):
            if isinstance(p, TyperArgument):
                name = p.display_name_raw + ("..." if p.nargs != 1 else "")
                pieces.append(name if p.required else f"[{name}]")
            else:
                pieces.extend(p.get_usage_pieces(ctx))
        return pieces


# plain click-style help (no type placeholders; the metavars below say what a value is)
app = typer.Typer(add_completion=True, no_args_is_help=True, pretty_exceptions_enable=False,
                  rich_markup_mode=None,
                  help="Raw hand and arm recordings to kinematic synergies, stage by stage, "
                       "each stage cached by the content hash of its inputs, params and code.")
# no mid-line wrapping in logs; no emoji codes (an instance id like "split:one:" is not ":one:").
# ``console`` carries progress (silenced by -q), ``summary`` the final lines a run always prints
console = Console(highlight=False, soft_wrap=True, emoji=False)
summary = Console(highlight=False, soft_wrap=True, emoji=False)
err_console = Console(stderr=True, highlight=False, emoji=False)
log = logging.getLogger("synpipe")

DEFAULT_CONFIG = Path("configs/demo.yaml")
#: the schema names of the ``--json`` documents (docs/cli.md describes their fields)
JSON_SCHEMAS = {"run": "synpipe-run/1", "status": "synpipe-status/1", "timeline": "synpipe-timeline/1",
                "inspect": "synpipe-inspect/1", "diff": "synpipe-diff/1",
                "reproduce": "synpipe-reproduce/1"}


class DemoSizeOpt(enum.StrEnum):
    small = "small"
    full = "full"


class BagStorage(enum.StrEnum):
    """The storage plugins of a ROS 2 bag that ``synpipe export`` writes (rosbags)."""

    sqlite3 = "sqlite3"
    mcap = "mcap"


class OnErrorChoice(enum.StrEnum):
    """The config's ``on_error`` (:class:`synpipe.config.OnError`), here without importing it."""

    fail = "fail"
    skip = "skip"


ConfigOpt = Annotated[Path, typer.Option("--config", "-c", metavar="FILE", help="pipeline YAML")]
WorkspaceOpt = Annotated[Path, typer.Option("--workspace", "-C", metavar="DIR",
                                            help="project folder holding data/ and reports/")]
RawOpt = Annotated[Path | None, typer.Option(
    "--raw", metavar="DIR", help="run the default pipeline on this folder of recordings instead of a "
                                 "config (each sub-folder with recordings is a dataset)")]
NameOpt = Annotated[str | None, typer.Option("--name", metavar="NAME", help="outputs go to reports/NAME/")]
ForceOpt = Annotated[list[str] | None, typer.Option(
    "--force", metavar="STAGE", help="recompute this stage (or instance, e.g. fit:grasps/pca_pos) and "
                                     "everything that depends on it; repeatable")]
DryOpt = Annotated[bool, typer.Option("--dry-run", help="show what would run, run nothing")]
OnErrorOpt = Annotated[OnErrorChoice | None, typer.Option(
    "--on-error", metavar="fail|skip",
    help="fail: stop at the first bad recording; skip: quarantine it and go on")]
JobsOpt = Annotated[int | None, typer.Option("--jobs", "-j", min=1, metavar="N",
                                             help="worker processes (default: config, else the CPUs)")]
WithoutOpt = Annotated[list[str] | None, typer.Option(
    "--without", metavar="DATASET",
    help="leave this dataset out (and the datasets retargeted from it); repeatable")]
SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", "-s", metavar="KEY=VALUE",
    help="override a config setting for this run, e.g. --set derive.window=11 or --set "
         "datasets.grasps.models.pca_pos.n_synergies=4 (values are YAML); repeatable")]
NoWaitOpt = Annotated[bool, typer.Option(
    "--no-wait", help="refuse instead of waiting when another run holds the workspace")]
ExecutorOpt = Annotated[str | None, typer.Option(
    "--executor", metavar="dask|serial",
    help="dask (default): stages at once on an embedded cluster (or --scheduler's); serial: one "
         "at a time in this process (debugging); env SYNPIPE_EXECUTOR")]
SchedulerOpt = Annotated[str | None, typer.Option(
    "--scheduler", metavar="ADDRESS",
    help="run on the dask scheduler at tcp://HOST:PORT (or tls://) instead of an embedded cluster; "
         "the workspace must be on a path every worker sees; env SYNPIPE_SCHEDULER")]
StrictOpt = Annotated[bool, typer.Option(
    "--strict", help="exit with status 3 when a quality check fails (the report marks it either way)")]
JsonOpt = Annotated[bool, typer.Option(
    "--json", help="print one JSON document on stdout instead of text (schema: docs/cli.md); "
                   "progress and notes go to stderr")]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="errors and the final summary only")]
VerboseOpt = Annotated[int, typer.Option(
    "--verbose", "-v", count=True, show_default=False,
    help="debug detail on stderr (-vv: the libraries' too)")]


_log_handler: logging.Handler | None = None
_root_level = logging.getLogger().level


def _set_verbosity(quiet: bool, verbose: int, *, reset: bool = False) -> None:
    """-q: only errors and the final summary; -v: synpipe's debug log on stderr (-vv: every logger).

    The top-level options (``synpipe -q run``) reset both (``reset``: one process may run several
    commands, a test's CliRunner does); a command's own ``-q``/``-v`` only add to them."""
    global _log_handler
    root = logging.getLogger()
    if reset:
        console.quiet = False
        if _log_handler is not None:
            root.removeHandler(_log_handler)
            log.removeHandler(_log_handler)
            _log_handler = None
        root.setLevel(_root_level)
        log.setLevel(logging.NOTSET)
        log.propagate = True
    if quiet:
        console.quiet = True
    if not verbose:
        return
    if _log_handler is None:
        _log_handler = logging.StreamHandler(sys.stderr)
        _log_handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s: %(message)s"))
    log.setLevel(logging.DEBUG)
    if verbose > 1:  # every logger: the handler on the root, synpipe's records reach it there
        log.removeHandler(_log_handler)
        log.propagate = True
        root.addHandler(_log_handler)
        root.setLevel(logging.DEBUG)
    elif _log_handler not in root.handlers:
        log.addHandler(_log_handler)
        log.propagate = False  # once, even where the application has a root handler of its own


def _version(value: bool) -> None:
    if value:
        from synpipe import __version__

        summary.print(f"synpipe {__version__}", markup=False)
        raise typer.Exit()


@app.callback()
def _main(version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                                help="print the version and exit")] = False,
          quiet: QuietOpt = False, verbose: VerboseOpt = 0) -> None:
    """Raw hand and arm recordings to kinematic synergies, stage by stage, each stage cached by the
    content hash of its inputs, params and code."""
    _set_verbosity(quiet, verbose, reset=True)


def _json_ready(v: Any) -> Any:
    """``v`` as plain JSON: numpy scalars and arrays as numbers and lists, a non-finite number (a
    quality row without a threshold, a metric that came out NaN) as ``null``, anything else
    (a path) as its text."""
    if isinstance(v, dict):
        return {str(k): _json_ready(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_json_ready(x) for x in v]
    if hasattr(v, "tolist"):  # numpy scalar or array
        return _json_ready(v.tolist())
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if v is None or isinstance(v, bool | int | str):
        return v
    return str(v)


def _json_out(doc: dict[str, Any]) -> None:
    """``doc`` on stdout as JSON (:func:`_json_ready`)."""
    sys.stdout.write(json.dumps(_json_ready(doc), indent=2, allow_nan=False) + "\n")
    sys.stdout.flush()


@contextlib.contextmanager
def _json_mode(on: bool) -> Iterator[None]:
    """With ``--json``, stdout holds the JSON document only: the consoles write to stderr."""
    if not on:
        yield
        return
    console.stderr = summary.stderr = True
    try:
        yield
    finally:
        console.stderr = summary.stderr = False


#: exit status of a run whose results include a failed quality check, with --strict
EXIT_QUALITY = 3


def _without(cfg: PipelineConfig, names: list[str]) -> PipelineConfig:
    """``cfg`` without the datasets ``names`` and those retargeted from them."""
    unknown = sorted(set(names) - set(cfg.datasets))
    if unknown:
        raise ConfigError(f"--without: expected datasets among {sorted(cfg.datasets)}, got {unknown}")
    drop = set(names)
    drop |= {k for k, d in cfg.datasets.items() if d.retarget is not None and d.retarget.source in drop}
    kept = {k: d for k, d in cfg.datasets.items() if k not in drop}
    if not kept:
        raise ConfigError("--without: expected at least one dataset left, got none")
    return cfg.model_copy(update={"datasets": kept})


def _load(config: Path, raw: Path | None, name: str | None, workspace: Path,
          on_error: OnErrorChoice | None, jobs: int | None, without: list[str] | None = None,
          sets: list[str] | None = None) -> PipelineConfig:
    from synpipe.api import pipeline_config

    overrides: dict[str, Any] = {}
    if on_error is not None:
        overrides["on_error"] = on_error.value
    if jobs is not None:
        overrides["jobs"] = jobs
    if raw is not None and not name:
        raise ConfigError("--raw: expected --name NAME for the outputs, got none")
    # the default --config where it is not here (-C DIR): DIR's, else the one `synpipe demo` wrote
    given = None if raw is not None or (config == DEFAULT_CONFIG and not config.exists()) else config
    cfg, notes = pipeline_config(given, raw, name, workspace, overrides, sets or [])
    for line in notes:
        console.print(f"[yellow]note:[/] {escape(line)}")
    if notes:
        console.print(f"[dim]  (synpipe init --raw {escape(str(raw))} --name {name} writes this "
                      f"config to configs/{name}.yaml to edit)[/]")
    log.debug("config %s: pipeline %s, datasets %s, %d job(s)", raw or config, cfg.name,
              ", ".join(cfg.datasets), cfg.jobs)
    if without:
        cfg = _without(cfg, without)
    return cfg.resolve_paths(workspace)


@contextlib.contextmanager
def user_errors() -> Iterator[None]:
    """The one place user errors are caught: one ``error:`` line each, exit status 1."""
    try:
        yield
    except SynpipeError as exc:
        for line in str(exc).splitlines() or [type(exc).__name__]:
            err_console.print(f"error: {line}", markup=False, soft_wrap=True)
        raise typer.Exit(code=1) from None
    except KeyboardInterrupt:
        err_console.print("interrupted; finished stages are cached and the next run goes on",
                          markup=False)
        raise typer.Exit(code=130) from None
    except Exception as exc:
        # a full disk, a quota, an unwritable or read-only workspace is the user's to fix:
        # ``error: <path>: no space left on device``; any other exception is a bug
        import os

        from synpipe.fsutil import storage_error

        err = storage_error(exc)
        if err is None or err.errno is None:
            raise
        where = f"{err.filename}: " if err.filename is not None else ""
        err_console.print(f"error: {where}{os.strerror(err.errno).lower()}", markup=False,
                          soft_wrap=True)
        raise typer.Exit(code=1) from None


def _outcome_rows(outcomes: list[Any]) -> list[dict[str, Any]]:
    return [{"id": o.id, "stage": o.id.partition(":")[0], "state": o.state, "reason": o.reason,
             "seconds": round(float(o.seconds), 3), "vars": dict(o.vars)} for o in outcomes]


def _run(target: str | None, *, config: Path, workspace: Path, raw: Path | None = None,
         name: str | None = None, force: list[str] | None = None, dry_run: bool = False,
         on_error: OnErrorChoice | None = None, jobs: int | None = None, no_wait: bool = False,
         without: list[str] | None = None, strict: bool = False, executor: str | None = None,
         scheduler: str | None = None, sets: list[str] | None = None, as_json: bool = False) -> None:
    with _json_mode(as_json):
        _run_text(target, config=config, workspace=workspace, raw=raw, name=name, force=force,
                  dry_run=dry_run, on_error=on_error, jobs=jobs, no_wait=no_wait, without=without,
                  strict=strict, executor=executor, scheduler=scheduler, sets=sets, as_json=as_json)


def _run_text(target: str | None, *, config: Path, workspace: Path, raw: Path | None,
              name: str | None, force: list[str] | None, dry_run: bool, on_error: OnErrorChoice | None,
              jobs: int | None, no_wait: bool, without: list[str] | None, strict: bool,
              executor: str | None, scheduler: str | None, sets: list[str] | None, as_json: bool) -> None:
    from synpipe.config import SCHEDULER_SCHEMES
    from synpipe.engine.executor import resolve_executor
    from synpipe.engine.runner import Pipeline, Workspace

    with user_errors():
        cfg = _load(config, raw, name, workspace, on_error, jobs, without, sets)
        ws = Workspace(workspace, console=console)
        if executor is not None:
            resolve_executor(executor)  # refused before anything is read
        if scheduler is not None and not scheduler.startswith(SCHEDULER_SCHEMES):
            raise ConfigError(f"--scheduler: expected an address such as tcp://HOST:8786, got {scheduler!r}")
        t0 = time.perf_counter()
        with ws.exclusive(wait=not no_wait):
            pipe = Pipeline(cfg, ws, executor=executor, scheduler=scheduler)
            outcomes = pipe.run(target=target, force=force or [], dry_run=dry_run)
    report = ws.root / "reports" / cfg.name
    doc: dict[str, Any] = {"schema": JSON_SCHEMAS["run"], "pipeline": cfg.name, "dry_run": dry_run,
                           "instances": _outcome_rows(outcomes)}
    if dry_run:
        if as_json:
            _json_out(doc)
        else:
            _table("dry run", outcomes, summary)
        return
    ran = sum(o.state == "ran" for o in outcomes)
    dropped = [o for o in outcomes if o.state == "dropped"]
    seconds = time.perf_counter() - t0
    summary.print(f"[bold]{ran} stage(s) ran, {len(outcomes) - ran - len(dropped)} skipped"
                  + (f", {len(dropped)} dropped" if dropped else "") + f"[/] in "
                  f"{seconds:.1f} s; lock file {ws.lock_path(cfg.name)}")
    failed, checks = _quality_summary(report / "quality.parquet",
                                      [o for o in dropped if not o.reason.startswith("not run:")],
                                      published=any(o.id == "report" for o in outcomes))
    if as_json:
        doc.update({"seconds": round(seconds, 3), "lock_file": str(ws.lock_path(cfg.name)),
                    "report": str(report / "index.html") if report.is_dir() else None,
                    "quality": checks, "quality_failed": failed})
        _json_out(doc)
    if strict and failed:
        err_console.print(f"--strict: {failed} quality check(s) failed; see {report / 'index.html'}",
                          markup=False)
        raise typer.Exit(code=EXIT_QUALITY)


def _quality_summary(path: Path, dropped: list[Any], *,
                     published: bool) -> tuple[int, list[dict[str, Any]]]:
    """Print every result that is not ``ok`` (and every dropped instance); return the number of
    failures and those rows."""
    rows: list[dict[str, Any]] = []
    if published and path.is_file():
        import pandas as pd

        rows = pd.read_parquet(path).to_dict("records")
    bad = [r for r in rows if r["status"] != "ok"]
    if not published:  # the run stopped before the report: only what was dropped is known
        bad = [{"dataset": o.vars.get("dataset", ""), "model": o.vars.get("model", ""), "status": "fail",
                "check": "dropped", "message": f"{o.id}: {o.reason}"} for o in dropped]
    if not bad:
        if published:
            summary.print(f"quality: all {len(rows)} checks ok")
        return 0, bad
    n_fail = sum(r["status"] == "fail" for r in bad)
    summary.print(f"[bold]quality:[/] {n_fail} fail, {len(bad) - n_fail} warn"
                  + (f" of {len(rows)} checks" if rows else "") + " (thresholds: config `quality`)")
    colour = {"fail": "red", "warn": "yellow"}
    for r in sorted(bad, key=lambda r: (r["status"] != "fail", r["dataset"], r["model"], r["check"])):
        where = "/".join(x for x in (r["dataset"], r["model"]) if x)
        summary.print(f"  [{colour[r['status']]}]{r['status']}[/] {escape(where)} {r['check']}: "
                      f"{escape(str(r['message']))}")
    return n_fail, bad


def _table(title: str, outcomes: list[Any], out: Console) -> None:
    """The instances as aligned plain-text columns (stage, state, why)."""
    from rich.table import Table

    colours = {"fresh": "green", "skip": "green", "stale": "yellow", "missing": "red",
               "would run": "cyan"}
    t = Table(title=title, show_lines=False)
    t.add_column("stage")
    t.add_column("state")
    t.add_column("why")
    for o in outcomes:
        t.add_row(o.id, f"[{colours.get(o.state, 'white')}]{o.state}[/]", o.reason)
    out.print(t)


@app.command(cls=_Command)
def demo(size: Annotated[DemoSizeOpt, typer.Option(metavar="small|full", help="small: seconds; full: "
                                                   "the size of the KIT datasets (588 + 911 recordings)")]
         = DemoSizeOpt.small,
         out: Annotated[Path, typer.Option(metavar="DIR", help="folder to write the corpus to")]
         = Path("data/raw/demo"),
         seed: Annotated[int, typer.Option(metavar="N", help="random seed")] = 0,
         quiet: QuietOpt = False, verbose: VerboseOpt = 0) -> None:
    """Write the embedded demo corpus (MMM XML arm motions, raw glove grasps + calibrations)."""
    _set_verbosity(quiet, verbose)
    from synpipe.demo.config import write_demo_config
    from synpipe.demo.corpus import DemoSize, write_demo_corpus

    t0 = time.perf_counter()
    with user_errors():
        written = write_demo_corpus(out, DemoSize(size.value), seed=seed)
        config = write_demo_config(out, Path("."))
    summary.print(f"demo corpus ({size.value}, seed {seed}) in {out}: "
                  f"{written['n_bimanual']} bimanual MMM motions, {written['n_grasps']} glove "
                  f"grasps, {written['bytes'] / 1e6:.1f} MB, {time.perf_counter() - t0:.1f} s")
    # the config's paths are relative to this folder: the command works from anywhere
    summary.print(f"its pipeline: {config} (synpipe run -C {shlex.quote(str(Path.cwd()))} "
                  f"--config {shlex.quote(str(config.resolve()))})", markup=False)


@app.command(cls=_Command)
def run(config: ConfigOpt = DEFAULT_CONFIG, raw: RawOpt = None, name: NameOpt = None,
        dry_run: DryOpt = False, force: ForceOpt = None, on_error: OnErrorOpt = None,
        jobs: JobsOpt = None, no_wait: NoWaitOpt = False, without: WithoutOpt = None,
        sets: SetOpt = None, strict: StrictOpt = False, executor: ExecutorOpt = None,
        scheduler: SchedulerOpt = None, as_json: JsonOpt = False, quiet: QuietOpt = False,
        verbose: VerboseOpt = 0, workspace: WorkspaceOpt = Path(".")) -> None:
    """Run every stage (skipping those whose inputs, params and code are unchanged), then list every
    result whose quality check is not ok."""
    _set_verbosity(quiet, verbose)
    _run(None, config=config, workspace=workspace, raw=raw, name=name, force=force,
         dry_run=dry_run, on_error=on_error, jobs=jobs, no_wait=no_wait, without=without, strict=strict,
         executor=executor, scheduler=scheduler, sets=sets, as_json=as_json)


@app.command(cls=_Command)
def init(raw: Annotated[Path, typer.Option("--raw", metavar="DIR", help="the folder of recordings")],
         name: Annotated[str, typer.Option("--name", metavar="NAME", help="the pipeline's name: "
                                           "configs/NAME.yaml, reports/NAME/")],
         force: Annotated[bool, typer.Option("--force", help="overwrite an existing configs/NAME.yaml")]
         = False,
         workspace: WorkspaceOpt = Path("."),
         quiet: QuietOpt = False, verbose: VerboseOpt = 0) -> None:
    """Write the config that `run --raw DIR --name NAME` would use to configs/NAME.yaml, to edit."""
    _set_verbosity(quiet, verbose)
    from synpipe.config import default_config_for, load_config, write_config

    with user_errors():
        data, notes = default_config_for(raw, name, workspace)
        load_config(data=data)  # what is written must load
        path = workspace / "configs" / f"{name}.yaml"
        if path.exists() and not force:
            raise ConfigError(f"{path}: expected a new file, got an existing one; pass --force to "
                              "overwrite it")
        write_config(path, data, notes, raw)
    for line in notes:
        summary.print(f"[yellow]note:[/] {escape(line)}")
    summary.print(f"wrote {path}: {len(data['datasets'])} dataset(s); run it with "
                  f"synpipe run --config {path}")


def _stage_command(stage: str, doc: str) -> None:
    def cmd(config: ConfigOpt = DEFAULT_CONFIG, raw: RawOpt = None, name: NameOpt = None,
            dry_run: DryOpt = False, force: ForceOpt = None, on_error: OnErrorOpt = None,
            jobs: JobsOpt = None, no_wait: NoWaitOpt = False, sets: SetOpt = None,
            executor: ExecutorOpt = None, scheduler: SchedulerOpt = None, as_json: JsonOpt = False,
            quiet: QuietOpt = False, verbose: VerboseOpt = 0, workspace: WorkspaceOpt = Path(".")) -> None:
        _set_verbosity(quiet, verbose)
        _run(stage, config=config, workspace=workspace, raw=raw, name=name, force=force,
             dry_run=dry_run, on_error=on_error, jobs=jobs, no_wait=no_wait, executor=executor,
             scheduler=scheduler, sets=sets, as_json=as_json)

    cmd.__doc__ = f"{doc} (runs the stages before it as needed)."
    app.command(name=stage, cls=_Command)(cmd)


def _numbers(text: str, option: str) -> list[float]:
    """``v1,v2,...`` as floats; a ConfigError naming ``option`` otherwise."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ConfigError(f"{option}: expected comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise ConfigError(f"{option}: expected finite numbers, got {text!r}")
    return values


def _via_point(text: str) -> tuple[float, list[float]]:
    """``PHASE:v1,v2,...`` as (phase, values)."""
    phase, sep, values = text.partition(":")
    if not sep or not values:
        raise ConfigError(f"--via: expected PHASE:v1,v2,... (e.g. 0.5:1.2,0,0.3), got {text!r}")
    try:
        p = float(phase)
    except ValueError:
        raise ConfigError(f"--via: expected a number for the phase before ':', got {phase!r}") from None
    return p, _numbers(values, f"--via {phase}")


def _generate_command(doc: str) -> None:
    """The generate stage command, with the primitive mode (``--primitive TYPE``)."""
    def cmd(config: ConfigOpt = DEFAULT_CONFIG, raw: RawOpt = None, name: NameOpt = None,
            dry_run: DryOpt = False, force: ForceOpt = None, on_error: OnErrorOpt = None,
            jobs: JobsOpt = None, no_wait: NoWaitOpt = False, sets: SetOpt = None,
            executor: ExecutorOpt = None, scheduler: SchedulerOpt = None, as_json: JsonOpt = False,
            quiet: QuietOpt = False, verbose: VerboseOpt = 0, workspace: WorkspaceOpt = Path("."),
            primitive: Annotated[str | None, typer.Option(
                "--primitive", metavar="TYPE",
                help="instead of running the stage: write one grasp of this grasp type's "
                                    "exported synergy primitive (kind: vmp)")] = None,
            model: Annotated[Path | None, typer.Option(
                "--model", metavar="FILE",
                help="--primitive: the exported primitive JSON (default: the one vmp model "
                                "in reports/NAME/models/)")] = None,
            start: Annotated[str | None, typer.Option(
                "--start", metavar="V1,V2,...",
                help="--primitive: start posture, v1,v2,... (k synergy values, or the joint "
                                "angles in rad with --joints); default the demonstrations' mean")] = None,
            goal: Annotated[str | None, typer.Option(
                "--goal", metavar="V1,V2,...|closed",
                help="--primitive: goal posture, like --start, or 'closed' for the most "
                               "closed posture seen for this type")] = None,
            via: Annotated[list[str] | None, typer.Option(
                "--via", metavar="PHASE:V1,V2,...",
                help="--primitive: via-point PHASE:v1,v2,... (PHASE in [0, 1]: 0 start, 1 goal; "
                              "values like --start); repeatable")] = None,
            tau: Annotated[float, typer.Option(
                "--tau", metavar="X", help="--primitive: temporal scaling (2: twice as fast)")] = 1.0,
            joints: Annotated[bool, typer.Option(
                "--joints", help="--primitive: --start, --goal and --via are joint angles (rad)")] = False,
            out: Annotated[Path | None, typer.Option(
                "--out", metavar="FILE",
                help="--primitive: file to write, .csv (a synpipe angles CSV) or .h5 (a synpipe "
                              "store); default generated/TYPE.angles.csv in the workspace (-C), outside "
                              "reports/, which is replaced when the report is republished")] = None) -> None:
        if primitive is None:
            given = [o for o, v in (("--model", model), ("--start", start), ("--goal", goal), ("--via", via),
                                    ("--joints", joints or None), ("--out", out),
                                    ("--tau", None if tau == 1.0 else tau)) if v]
            if given:
                with user_errors():
                    raise ConfigError(f"{given[0]}: expected --primitive TYPE with it, got none")
            _set_verbosity(quiet, verbose)
            _run("generate", config=config, workspace=workspace, raw=raw, name=name, force=force,
                 dry_run=dry_run, on_error=on_error, jobs=jobs, no_wait=no_wait, executor=executor,
                 scheduler=scheduler, sets=sets, as_json=as_json)
            return
        stage_opts = [o for o, v in (("--force", force), ("--dry-run", dry_run), ("--set", sets),
                                     ("--json", as_json)) if v]
        if stage_opts:
            with user_errors():
                raise ConfigError(f"{stage_opts[0]}: expected no stage options with --primitive (it runs "
                                  "no stage), got one")
        from synpipe.models.vmp import (
            find_primitive_export,
            load_primitive_export,
            primitive_trajectory,
            write_trajectory,
        )

        with user_errors():
            vias = [_via_point(v) for v in via or []]
            s0 = None if start is None else _numbers(start, "--start")
            s1: list[float] | str | None = (goal if goal in (None, "closed")
                                              else _numbers(str(goal), "--goal"))
            if model is None:  # the one export in the report folder of the config's name
                report_dir = workspace / "reports" / _load(config, raw, name, workspace, None, None).name
                model = find_primitive_export(report_dir / "models")
            rec = primitive_trajectory(load_primitive_export(model), primitive, start=s0, goal=s1, via=vias,
                                       tau=tau, joint_space=joints)
            path = out or workspace / "generated" / f"{primitive}.angles.csv"
            fmt = write_trajectory(path, rec)
        summary.print(f"wrote {path}: {primitive} grasp, {rec.n_frames} frames over {rec.time[-1]:.3f} s "
                      f"(tau {tau:g}, {len(vias)} via-point(s), {rec.meta['clipped_frames']} frame(s) "
                      f"clipped to the joint limits), {fmt}")

    cmd.__doc__ = (f"{doc} (runs the stages before it as needed); with --primitive TYPE, writes one grasp "
                   "of an exported synergy primitive instead.")
    app.command(name="generate", cls=_Command)(cmd)


def _register_stage_commands() -> None:
    from synpipe.engine.spec import load_specs

    for spec in load_specs():
        if spec.name == "generate":
            _generate_command(spec.help)
        else:
            _stage_command(spec.name, spec.help)


_register_stage_commands()


@app.command(cls=_Command)
def status(config: ConfigOpt = DEFAULT_CONFIG, raw: RawOpt = None, name: NameOpt = None,
           without: WithoutOpt = None, sets: SetOpt = None,
           timeline: Annotated[bool, typer.Option(
               "--timeline", help="where and when each stage instance of the last run ran, and what "
                                  "overlapped")] = False,
           as_json: JsonOpt = False, workspace: WorkspaceOpt = Path("."),
           quiet: QuietOpt = False, verbose: VerboseOpt = 0) -> None:
    """Every stage: fresh, stale (and why) or missing."""
    _set_verbosity(quiet, verbose)
    from synpipe.engine.runner import Pipeline, Workspace

    with _json_mode(as_json), user_errors():
        cfg = _load(config, raw, name, workspace, None, None, without, sets)
        ws = Workspace(workspace, console=console)
        if timeline:
            run, rows = Pipeline(cfg, ws).timeline()
            if as_json:
                _json_out({"schema": JSON_SCHEMAS["timeline"], "pipeline": cfg.name, "run": run,
                           "instances": rows})
            else:
                _timeline(cfg.name, run, rows)
            return
        outcomes = Pipeline(cfg, ws).status()
        if as_json:
            _json_out({"schema": JSON_SCHEMAS["status"], "pipeline": cfg.name,
                       "instances": _outcome_rows(outcomes)})
        else:
            _table(f"pipeline {cfg.name}", outcomes, summary)


@app.command(cls=_Command)
def reproduce(only: Annotated[list[str] | None, typer.Option(
                  "--only", metavar="CONFIG", help="run this seed config only (seed000 .. seed004); "
                                                   "repeatable")] = None,
              sets_file: Annotated[Path | None, typer.Option(
                  "--sets-file", metavar="FILE", help="YAML: config name -> list of KEY=VALUE overrides "
                  "(tests/expected/reproduce/small.yaml: the small corpus, fewer epochs)")] = None,
              sets: SetOpt = None, executor: ExecutorOpt = None, as_json: JsonOpt = False,
              workspace: WorkspaceOpt = Path("."),
              quiet: QuietOpt = False, verbose: VerboseOpt = 0) -> None:
    """Run configs/seed00N.yaml, set our numbers beside the seed papers' and write
    reports/reproduction/ (index.html, reproduction.parquet)."""
    _set_verbosity(quiet, verbose)
    from synpipe.reproduce.runner import load_sets_file
    from synpipe.reproduce.runner import reproduce as reproduce_seeds

    with _json_mode(as_json), user_errors():
        per_config = load_sets_file(sets_file) if sets_file is not None else {}
        rows, page = reproduce_seeds(workspace, only=only or [], sets=sets or [],
                                     sets_by_config=per_config, executor=executor,
                                     progress=lambda line: console.print(line, markup=False))
        counts = rows["verdict"].value_counts().to_dict()
        if as_json:
            _json_out({"schema": JSON_SCHEMAS["reproduce"], "page": str(page),
                       "counts": {str(k): int(v) for k, v in counts.items()},
                       "rows": rows.drop(columns=["values"]).to_dict(orient="records")})
            return
    summary.print(f"wrote {page}: " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())),
                  markup=False)


@app.command(cls=_Command)
def schema(out: Annotated[Path | None, typer.Option(
               "--out", "-o", metavar="FILE", help="write it here (default: stdout)")] = None,
           quiet: QuietOpt = False, verbose: VerboseOpt = 0) -> None:
    """The config's JSON schema (every setting, its type, default and meaning), for editors: in VS Code,
    `# yaml-language-server: $schema=FILE` on a config's first line."""
    _set_verbosity(quiet, verbose)
    from synpipe.config import config_json_schema
    from synpipe.fsutil import atomic_write_text

    text = json.dumps(config_json_schema(), indent=2) + "\n"
    if out is None:
        sys.stdout.write(text)
        return
    with user_errors():
        _output_path(out, "--out")
        atomic_write_text(out, text)
    summary.print(f"wrote {out}: the JSON schema of synpipe's pipeline config", markup=False)


def _output_path(path: Path, option: str) -> None:
    """A ConfigError unless the folder ``path`` is to be written into exists."""
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise ConfigError(f"{option} {path}: expected an existing folder to write into, got "
                          f"{'a file' if parent.exists() else 'no folder'} {parent}")


@app.command(cls=_Command)
def diff(name_a: Annotated[str, typer.Argument(metavar="NAME_A", help="a run's name (reports/NAME_A/) or "
                                               "its report folder")],
         name_b: Annotated[str, typer.Argument(metavar="NAME_B", help="the run to compare it with")],
         rtol: Annotated[float, typer.Option("--rtol", metavar="X", min=0.0,
                                             help="relative difference below which a metric counts as "
                                                  "unchanged")] = 0.0,
         limit: Annotated[int, typer.Option("--limit", metavar="N", min=0,
                                            help="changed metrics to list (0: all)")] = 40,
         as_json: JsonOpt = False, workspace: WorkspaceOpt = Path("."),
         quiet: QuietOpt = False, verbose: VerboseOpt = 0) -> None:
    """How the metrics and quality verdicts of two runs differ (reports/NAME_A/ against NAME_B/)."""
    _set_verbosity(quiet, verbose)
    from synpipe.report.diff import diff_reports

    with user_errors():
        d = diff_reports(_report_dir(workspace, name_a), _report_dir(workspace, name_b), rtol=rtol)
    if as_json:
        _json_out({"schema": JSON_SCHEMAS["diff"], **d.as_dict()})
        return
    for line in d.lines(limit=limit):
        summary.print(line, markup=False, soft_wrap=True)


def _report_dir(workspace: Path, name: str) -> Path:
    """reports/NAME/ in the workspace, or NAME itself when it is a report folder."""
    given = Path(name)
    if (given / "metrics.parquet").is_file():
        return given
    return workspace / "reports" / name


def _timeline(name: str, run: str | None, rows: list[dict[str, Any]], width: int = 32) -> None:
    """One line per instance: start offset, seconds, a bar on the run's time axis, where."""
    from datetime import datetime

    if run is None:
        summary.print(f"pipeline {name}: no stage has run in this workspace yet")
        return
    t = [(datetime.fromisoformat(r["started"]), datetime.fromisoformat(r["ended"])) for r in rows]
    t0 = min(a for a, _ in t)
    span = max((b - t0).total_seconds() for _, b in t) or 1.0
    busy = sum(float(r["seconds"]) for r in rows)
    summary.print(f"pipeline {name}: the run of {run}; {len(rows)} instance(s) ran (the others came "
                  "from the cache)", markup=False, soft_wrap=True)
    w = max(len(r["id"]) for r in rows)
    summary.print(f"{'instance':<{w}}  {'start':>7}  {'s':>7}  {'cpu s':>6}  {'':<{width}}  where",
                  markup=False, soft_wrap=True)
    for r, (a, b) in zip(rows, t, strict=True):
        lo = int((a - t0).total_seconds() / span * width)
        hi = min(width, max(lo + 1, int(round((b - t0).total_seconds() / span * width))))
        bar = (" " * lo + "#" * (hi - lo)).ljust(width)
        summary.print(f"{r['id']:<{w}}  {(a - t0).total_seconds():7.1f}  {float(r['seconds']):7.1f}  "
                      f"{float(r.get('cpu_s', 0.0)):6.1f}  {bar}  {r['where']}", markup=False, soft_wrap=True)
    summary.print(f"wall {span:.1f} s, sum of instance times {busy:.1f} s: {busy / span:.2f} instances "
                  "at once on average", markup=False, soft_wrap=True)


@app.command(cls=_Command)
def gc(dry_run: Annotated[bool, typer.Option("--dry-run", help="count what would go, remove nothing")]
       = False,
       no_wait: NoWaitOpt = False, workspace: WorkspaceOpt = Path("."),
       quiet: QuietOpt = False, verbose: VerboseOpt = 0) -> None:
    """Remove the cache entries no pipeline's lock file refers to (and the per-recording results
    and shared files only they used); say how many bytes that freed."""
    _set_verbosity(quiet, verbose)
    from synpipe.engine.gc import collect
    from synpipe.engine.runner import Workspace

    with user_errors():
        ws = Workspace(workspace, console=console)
        with ws.exclusive(wait=not no_wait):
            if not dry_run:
                ws.clean_leftovers()
            got = collect(ws.processed, dry_run=dry_run)
    verb = "would remove" if dry_run else "removed"
    summary.print(f"{verb} {got.entries} cache entr{'y' if got.entries == 1 else 'ies'}, {got.items} "
                  f"per-recording result(s), {got.blobs} shared file(s)"
                  + ("" if dry_run else f": freed {got.freed / 1e6:.1f} MB, {got.bytes_after / 1e6:.1f} MB "
                     f"left in {ws.processed}"), markup=False)


@app.command(cls=_Command)
def inspect(files: Annotated[list[Path], typer.Argument(metavar="FILE", help="recordings, calibration "
                                                       "or model files, or ROS 2 bag folders")],
            fmt: Annotated[str | None, typer.Option("--format", metavar="FORMAT", help="reader to use "
                                                    "instead of sniffing")] = None,
            as_json: JsonOpt = False,
            quiet: QuietOpt = False, verbose: VerboseOpt = 0) -> None:
    """Print what a file holds (format, joints, frames, rate, duration, gaps); runs no stage."""
    _set_verbosity(quiet, verbose)
    failed = 0
    docs = []
    for path in files:
        try:
            doc = _inspect_one(path, fmt)
        except SynpipeError as exc:
            failed += 1
            for line in str(exc).splitlines():
                err_console.print(f"error: {line}", markup=False, soft_wrap=True)
            doc = {"path": str(path), "kind": "unreadable", "error": str(exc)}
        if not as_json:
            _print_inspected(doc)
        docs.append(doc)
    if as_json:
        _json_out({"schema": JSON_SCHEMAS["inspect"], "files": docs})
    if failed:
        raise typer.Exit(code=1)


#: the metadata keys ``inspect`` shows beside a recording's numbers
_INSPECT_META = ("subject", "task", "object", "repetition", "motion_name")


def _inspect_one(path: Path, fmt: str | None) -> dict[str, Any]:
    """What one file holds, as the ``inspect`` JSON's entry; raises SynpipeError if it cannot be read."""
    from synpipe.core.summary import summarize
    from synpipe.io.registry import READERS, read_any, sniff_aux, sniff_format

    target = path / "metadata.yaml" if path.is_dir() else path
    aux = sniff_aux(target) if fmt is None and target.is_file() else None
    if aux is not None:
        return {"path": str(path), "kind": aux.kind, "format": aux.format,
                "description": aux.describe(target), "error": None}
    name = fmt or (sniff_format(target) if target.is_file() else None)
    doc: dict[str, Any] = {"path": str(path), "kind": "recordings", "error": None}
    if name in ("rosbag1", "rosbag2"):
        from synpipe.io.rosbag import describe_bag

        doc["bag"] = bag = describe_bag(target)
        if not bag["joint_state_topics"]:
            doc.update(kind="bag", format=bag["format"], recordings=[])
            return doc
    recs = read_any(target, name)
    spec = READERS[str(recs[0].meta.get("source_format") or name) if recs else str(name)]
    doc.update(format=spec.format, description=spec.description or spec.format, recordings=[
        {**summarize(rec), "meta": {k: rec.meta[k] for k in _INSPECT_META
                                    if rec.meta.get(k) not in (None, "")}} for rec in recs])
    return doc


def _print_inspected(doc: dict[str, Any]) -> None:
    """The text form of one ``inspect`` entry."""
    path = escape(doc["path"])
    if doc["kind"] == "unreadable":
        return
    if doc["kind"] not in ("recordings", "bag"):
        summary.print(f"[bold]{path}[/]: {doc['kind']} file ({doc['format']}): {doc['description']}")
        return
    bag = doc.get("bag")
    if bag is not None:
        topics = ", ".join(f"{t['topic']} ({t['msgtype']}, {t['count']})" for t in bag["topics"])
        summary.print(f"[bold]{path}[/]: {bag['format']} ({bag['storage']}), "
                      f"{bag['message_count']} messages over {bag['duration_s']:.3f} s; "
                      f"topics: {topics or 'none'}")
        if doc["kind"] == "bag":
            summary.print("  no sensor_msgs/JointState topic: nothing synpipe reads")
            return
    summary.print(f"[bold]{path}[/]: {doc['format']} ({doc['description']}), "
                  f"{len(doc['recordings'])} recording(s)")
    for s in doc["recordings"]:
        names = ", ".join(s["joint_names"][:8]) + (" ..." if s["n_joints"] > 8 else "")
        rate = f"{s['rate_hz']:.4g} Hz" if s["rate_hz"] else "rate unknown"
        gaps = ("no gaps" if not s["n_gaps"] else
                f"{s['n_gaps']} gap(s), {s['missing_frames']} frame(s) missing, "
                f"longest {s['longest_gap']}, first after frame {s['first_gaps'][0][0]}")
        summary.print(f"  {s['id']}: {s['n_joints']} channels ({names}); {s['n_frames']} "
                      f"frames, {rate}, {s['duration_s']:.3f} s, {gaps}")
        lo, hi = s["value_min"], s["value_max"]
        rng = f"{lo:.4g} .. {hi:.4g}" if lo is not None else "no finite values"
        nonfin = f", {s['non_finite_values']} not measured (NaN)" if s["non_finite_values"] else ""
        summary.print(f"    values in {s['units']}: {rng}{nonfin}"
                      + ("; velocities included" if s["has_velocities"] else ""))
        if s["meta"]:
            summary.print("    " + ", ".join(f"{k}: {v}" for k, v in s["meta"].items()))


class ExportFormat(enum.StrEnum):
    rosbag2 = "rosbag2"


@app.command(cls=_Command)
def export(fmt: Annotated[ExportFormat, typer.Argument(
               metavar="FORMAT", help="rosbag2: generated motions as trajectory_msgs/msg/JointTrajectory")],
           file: Annotated[Path | None, typer.Argument(
               metavar="FILE", help="one trajectory file (generate --primitive's .angles.csv or .h5) "
                                      "instead of a report's generated motions")] = None,
           out: Annotated[Path | None, typer.Option(
               "--out", metavar="DIR", help="the bag folder to write (must not exist)")] = None,
           dataset: Annotated[str | None, typer.Option("--dataset", metavar="DATASET",
                                                                  help="only this dataset's motions")]
           = None,
           model: Annotated[str | None, typer.Option("--model", metavar="MODEL",
                                                                help="only this model's motions")] = None,
           storage: Annotated[BagStorage, typer.Option("--storage", metavar="sqlite3|mcap",
                                                       help="the bag's storage")] = BagStorage.sqlite3,
           config: ConfigOpt = DEFAULT_CONFIG, name: NameOpt = None,
           workspace: WorkspaceOpt = Path("."),
           quiet: QuietOpt = False, verbose: VerboseOpt = 0) -> None:
    """Write the generated motions of reports/NAME/data/ (or one trajectory FILE) to a ROS 2 bag;
    runs no stage (docs/exports.md)."""
    _set_verbosity(quiet, verbose)
    from synpipe.io.ros_export import motions_from_file, motions_from_report, write_trajectory_bag

    with user_errors():
        notes: list[str] = []
        if out is None:
            raise ConfigError("--out: expected the bag folder to write, got none")
        if file is not None:
            if dataset or model:
                raise ConfigError(f"{'--dataset' if dataset else '--model'}: expected no FILE with it, got "
                                  f"{file}")
            motions = motions_from_file(file)
        else:
            run_name = name or _load(config, None, None, workspace, None, None).name
            motions, notes = motions_from_report(workspace / "reports" / run_name, dataset=dataset,
                                                 model=model)
        got = write_trajectory_bag(out, motions, storage="mcap" if storage is BagStorage.mcap else "sqlite3")
    for line in notes:
        summary.print(f"[yellow]note:[/] {escape(line)}")
    lost = f", {got['left_out']} unmeasured frame(s) left out" if got["left_out"] else ""
    summary.print(f"wrote {out}: {got['messages']} JointTrajectory message(s), {got['points']} points on "
                  f"{len(got['topics'])} topic(s) ({storage.value}){lost}", markup=False)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
