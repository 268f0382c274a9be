"""The ``synpipe`` command line: parses arguments, loads the config once, calls the engine.

Every command is a thin wrapper around :func:`_run`; user errors
(:class:`~synpipe.errors.SynpipeError`) are caught in :func:`main` only and printed
as one ``error:`` line each, with exit status 1.
"""

from __future__ import annotations

import contextlib
import enum
import math
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from synpipe.config import OnError, PipelineConfig, default_config_for, load_config
from synpipe.errors import ConfigError, SynpipeError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Raw hand and arm recordings to kinematic synergies, stage by stage, "
                       "each stage cached by the content hash of its inputs, params and code.")
# no mid-line wrapping in logs; no emoji codes (an instance id like "split:one:" is not ":one:")
console = Console(highlight=False, soft_wrap=True, emoji=False)
err_console = Console(stderr=True, highlight=False, emoji=False)

DEFAULT_CONFIG = Path("configs/demo.yaml")


class DemoSizeOpt(enum.StrEnum):
    small = "small"
    full = "full"


ConfigOpt = Annotated[Path, typer.Option("--config", "-c", help="pipeline YAML")]
WorkspaceOpt = Annotated[Path, typer.Option("--workspace", "-C",
                                            help="project folder holding data/ and reports/")]
RawOpt = Annotated[Path | None, typer.Option(
    "--raw", help="run the default pipeline on this folder of recordings instead of a config "
                  "(each sub-folder with recordings is a dataset)")]
NameOpt = Annotated[str | None, typer.Option("--name", help="outputs go to reports/NAME/")]
ForceOpt = Annotated[list[str] | None, typer.Option(
    "--force", help="recompute this stage (or instance, e.g. fit:grasps/pca_pos) and everything "
                    "that depends on it; repeatable")]
DryOpt = Annotated[bool, typer.Option("--dry-run", help="show what would run, run nothing")]
OnErrorOpt = Annotated[OnError | None, typer.Option(
    "--on-error", help="fail: stop at the first bad recording; skip: quarantine it and go on")]
JobsOpt = Annotated[int | None, typer.Option("--jobs", "-j", min=1,
                                             help="worker processes (default: config, 2)")]
WithoutOpt = Annotated[list[str] | None, typer.Option(
    "--without", help="leave this dataset out (and the datasets retargeted from it); repeatable")]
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
          on_error: OnError | None, jobs: int | None, without: list[str] | None = None) -> PipelineConfig:
    overrides: dict[str, Any] = {}
    if on_error is not None:
        overrides["on_error"] = on_error.value
    if jobs is not None:
        overrides["jobs"] = jobs
    if raw is not None:
        if not name:
            raise ConfigError("--raw: expected --name NAME for the outputs, got none")
        data, notes = default_config_for(raw, name, workspace)
        for line in notes:
            console.print(f"[yellow]note:[/] {escape(line)}")
        if notes:
            console.print(f"[dim]  (synpipe init --raw {escape(str(raw))} --name {name} writes this "
                          f"config to configs/{name}.yaml to edit)[/]")
        cfg = load_config(data=data, overrides=overrides)
    else:
        if name:
            overrides["name"] = name
        if config == DEFAULT_CONFIG and not config.exists():  # -C DIR: DIR's default config, else
            from synpipe.demo.config import default_config  # the one `synpipe demo` wrote

            config = default_config(workspace)
        cfg = load_config(config, overrides=overrides)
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


def _run(target: str | None, *, config: Path, workspace: Path, raw: Path | None = None,
         name: str | None = None, force: list[str] | None = None, dry_run: bool = False,
         on_error: OnError | None = None, jobs: int | None = None, no_wait: bool = False,
         without: list[str] | None = None, strict: bool = False, executor: str | None = None,
         scheduler: str | None = None) -> None:
    from synpipe.config import SCHEDULER_SCHEMES
    from synpipe.engine.executor import resolve_executor
    from synpipe.engine.runner import Pipeline, Workspace

    with user_errors():
        cfg = _load(config, raw, name, workspace, on_error, jobs, without)
        ws = Workspace(workspace, console=console)
        if executor is not None:
            resolve_executor(executor)  # refused before anything is read
        if scheduler is not None and not scheduler.startswith(SCHEDULER_SCHEMES):
            raise ConfigError(f"--scheduler: expected an address such as tcp://HOST:8786, got {scheduler!r}")
        t0 = time.perf_counter()
        with ws.exclusive(wait=not no_wait):
            pipe = Pipeline(cfg, ws, executor=executor, scheduler=scheduler)
            outcomes = pipe.run(target=target, force=force or [], dry_run=dry_run)
    if dry_run:
        _table("dry run", outcomes)
        return
    ran = sum(o.state == "ran" for o in outcomes)
    dropped = [o for o in outcomes if o.state == "dropped"]
    console.print(f"[bold]{ran} stage(s) ran, {len(outcomes) - ran - len(dropped)} skipped"
                  + (f", {len(dropped)} dropped" if dropped else "") + f"[/] in "
                  f"{time.perf_counter() - t0:.1f} s; lock file {ws.lock_path(cfg.name)}")
    report = ws.root / "reports" / cfg.name
    failed = _quality_summary(report / "quality.parquet",
                              [o for o in dropped if not o.reason.startswith("not run:")],
                              published=any(o.id == "report" for o in outcomes))
    if strict and failed:
        err_console.print(f"--strict: {failed} quality check(s) failed; see {report / 'index.html'}",
                          markup=False)
        raise typer.Exit(code=EXIT_QUALITY)


def _quality_summary(path: Path, dropped: list[Any], *, published: bool) -> int:
    """Print every result that is not ``ok`` (and every dropped instance); return the failures."""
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
            console.print(f"quality: all {len(rows)} checks ok")
        return 0
    n_fail = sum(r["status"] == "fail" for r in bad)
    console.print(f"[bold]quality:[/] {n_fail} fail, {len(bad) - n_fail} warn"
                  + (f" of {len(rows)} checks" if rows else "") + " (thresholds: config `quality`)")
    colour = {"fail": "red", "warn": "yellow"}
    for r in sorted(bad, key=lambda r: (r["status"] != "fail", r["dataset"], r["model"], r["check"])):
        where = "/".join(x for x in (r["dataset"], r["model"]) if x)
        console.print(f"  [{colour[r['status']]}]{r['status']}[/] {escape(where)} {r['check']}: "
                      f"{escape(str(r['message']))}")
    return n_fail


def _table(title: str, outcomes: list[Any]) -> None:
    colours = {"fresh": "green", "skip": "green", "stale": "yellow", "missing": "red",
               "would run": "cyan"}
    t = Table(title=title, show_lines=False)
    t.add_column("stage")
    t.add_column("state")
    t.add_column("why")
    for o in outcomes:
        t.add_row(o.id, f"[{colours.get(o.state, 'white')}]{o.state}[/]", o.reason)
    console.print(t)


@app.command()
def demo(size: Annotated[DemoSizeOpt, typer.Option(help="small: seconds; full: the size of the "
                                                   "KIT datasets (588 + 911 recordings)")]
         = DemoSizeOpt.small,
         out: Annotated[Path, typer.Option(help="folder to write the corpus to")]
         = Path("data/raw/demo"),
         seed: Annotated[int, typer.Option(help="random seed")] = 0) -> None:
    """Write the embedded demo corpus (MMM XML arm motions, raw glove grasps + calibrations)."""
    from synpipe.demo.config import write_demo_config
    from synpipe.demo.corpus import DemoSize, write_demo_corpus

    t0 = time.perf_counter()
    with user_errors():
        summary = write_demo_corpus(out, DemoSize(size.value), seed=seed)
        config = write_demo_config(out, Path("."))
    console.print(f"demo corpus ({size.value}, seed {seed}) in {out}: "
                  f"{summary['n_bimanual']} bimanual MMM motions, {summary['n_grasps']} glove "
                  f"grasps, {summary['bytes'] / 1e6:.1f} MB, {time.perf_counter() - t0:.1f} s")
    console.print(f"its pipeline: {config} (synpipe run --config {config})", markup=False)


@app.command()
def run(config: ConfigOpt = DEFAULT_CONFIG, raw: RawOpt = None, name: NameOpt = None,
        dry_run: DryOpt = False, force: ForceOpt = None, on_error: OnErrorOpt = None,
        jobs: JobsOpt = None, no_wait: NoWaitOpt = False, without: WithoutOpt = None,
        strict: StrictOpt = False, executor: ExecutorOpt = None, scheduler: SchedulerOpt = None,
        workspace: WorkspaceOpt = Path(".")) -> None:
    """Run every stage (skipping those whose inputs, params and code are unchanged), then list every
    result whose quality check is not ok."""
    _run(None, config=config, workspace=workspace, raw=raw, name=name, force=force,
         dry_run=dry_run, on_error=on_error, jobs=jobs, no_wait=no_wait, without=without, strict=strict,
         executor=executor, scheduler=scheduler)


@app.command()
def init(raw: Annotated[Path, typer.Option("--raw", help="the folder of recordings")],
         name: Annotated[str, typer.Option("--name", help="the pipeline's name: configs/NAME.yaml, "
                                           "reports/NAME/")],
         force: Annotated[bool, typer.Option("--force", help="overwrite an existing configs/NAME.yaml")]
         = False,
         workspace: WorkspaceOpt = Path(".")) -> None:
    """Write the config that `run --raw DIR --name NAME` would use to configs/NAME.yaml, to edit."""
    from synpipe.config import write_config

    with user_errors():
        data, notes = default_config_for(raw, name, workspace)
        load_config(data=data)  # what is written must load
        path = workspace / "configs" / f"{name}.yaml"
        if path.exists() and not force:
            raise ConfigError(f"{path}: expected a new file, got an existing one; pass --force to "
                              "overwrite it")
        write_config(path, data, notes, raw)
    for line in notes:
        console.print(f"[yellow]note:[/] {escape(line)}")
    console.print(f"wrote {path}: {len(data['datasets'])} dataset(s); run it with "
                  f"synpipe run --config {path}")


def _stage_command(stage: str, doc: str) -> None:
    def cmd(config: ConfigOpt = DEFAULT_CONFIG, raw: RawOpt = None, name: NameOpt = None,
            dry_run: DryOpt = False, force: ForceOpt = None, on_error: OnErrorOpt = None,
            jobs: JobsOpt = None, no_wait: NoWaitOpt = False, executor: ExecutorOpt = None,
            scheduler: SchedulerOpt = None, workspace: WorkspaceOpt = Path(".")) -> None:
        _run(stage, config=config, workspace=workspace, raw=raw, name=name, force=force,
             dry_run=dry_run, on_error=on_error, jobs=jobs, no_wait=no_wait, executor=executor,
             scheduler=scheduler)

    cmd.__doc__ = f"{doc} (runs the stages before it as needed)."
    app.command(name=stage)(cmd)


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
            jobs: JobsOpt = None, no_wait: NoWaitOpt = False, executor: ExecutorOpt = None,
            scheduler: SchedulerOpt = None, workspace: WorkspaceOpt = Path("."),
            primitive: Annotated[str | None, typer.Option(
                "--primitive", help="instead of running the stage: write one grasp of this grasp type's "
                                    "exported synergy primitive (kind: vmp)")] = None,
            model: Annotated[Path | None, typer.Option(
                "--model", help="--primitive: the exported primitive JSON (default: the one vmp model "
                                "in reports/NAME/models/)")] = None,
            start: Annotated[str | None, typer.Option(
                "--start", help="--primitive: start posture, v1,v2,... (k synergy values, or the joint "
                                "angles in rad with --joints); default the demonstrations' mean")] = None,
            goal: Annotated[str | None, typer.Option(
                "--goal", help="--primitive: goal posture, like --start, or 'closed' for the most "
                               "closed posture seen for this type")] = None,
            via: Annotated[list[str] | None, typer.Option(
                "--via", help="--primitive: via-point PHASE:v1,v2,... (PHASE in [0, 1]: 0 start, 1 goal; "
                              "values like --start); repeatable")] = None,
            tau: Annotated[float, typer.Option(
                "--tau", help="--primitive: temporal scaling (2: twice as fast)")] = 1.0,
            joints: Annotated[bool, typer.Option(
                "--joints", help="--primitive: --start, --goal and --via are joint angles (rad)")] = False,
            out: Annotated[Path | None, typer.Option(
                "--out", help="--primitive: file to write, .csv (a synpipe angles CSV) or .h5 (a synpipe "
                              "store); default generated/TYPE.angles.csv in the workspace (-C), outside "
                              "reports/, which is replaced when the report is republished")] = None) -> None:
        if primitive is None:
            given = [o for o, v in (("--model", model), ("--start", start), ("--goal", goal), ("--via", via),
                                    ("--joints", joints or None), ("--out", out),
                                    ("--tau", None if tau == 1.0 else tau)) if v]
            if given:
                with user_errors():
                    raise ConfigError(f"{given[0]}: expected --primitive TYPE with it, got none")
            _run("generate", config=config, workspace=workspace, raw=raw, name=name, force=force,
                 dry_run=dry_run, on_error=on_error, jobs=jobs, no_wait=no_wait, executor=executor,
                 scheduler=scheduler)
            return
        if force or dry_run:
            with user_errors():
                raise ConfigError(f"{'--force' if force else '--dry-run'}: expected no stage options with "
                                  "--primitive (it runs no stage), got one")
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
        console.print(f"wrote {path}: {primitive} grasp, {rec.n_frames} frames over {rec.time[-1]:.3f} s "
                      f"(tau {tau:g}, {len(vias)} via-point(s), {rec.meta['clipped_frames']} frame(s) "
                      f"clipped to the joint limits), {fmt}")

    cmd.__doc__ = (f"{doc} (runs the stages before it as needed); with --primitive TYPE, writes one grasp "
                   "of an exported synergy primitive instead.")
    app.command(name="generate")(cmd)


def _register_stage_commands() -> None:
    from synpipe.engine.spec import load_specs

    for spec in load_specs():
        if spec.name == "generate":
            _generate_command(spec.help)
        else:
            _stage_command(spec.name, spec.help)


_register_stage_commands()


@app.command()
def status(config: ConfigOpt = DEFAULT_CONFIG, raw: RawOpt = None, name: NameOpt = None,
           without: WithoutOpt = None,
           timeline: Annotated[bool, typer.Option(
               "--timeline", help="where and when each stage instance of the last run ran, and what "
                                  "overlapped")] = False,
           workspace: WorkspaceOpt = Path(".")) -> None:
    """Every stage: fresh, stale (and why) or missing."""
    from synpipe.engine.runner import Pipeline, Workspace

    with user_errors():
        cfg = _load(config, raw, name, workspace, None, None, without)
        ws = Workspace(workspace, console=console)
        if timeline:
            _timeline(cfg.name, *Pipeline(cfg, ws).timeline())
            return
        _table(f"pipeline {cfg.name}", Pipeline(cfg, ws).status())


def _timeline(name: str, run: str | None, rows: list[dict[str, Any]], width: int = 32) -> None:
    """One line per instance: start offset, seconds, a bar on the run's time axis, where."""
    from datetime import datetime

    if run is None:
        console.print(f"pipeline {name}: no stage has run in this workspace yet")
        return
    t = [(datetime.fromisoformat(r["started"]), datetime.fromisoformat(r["ended"])) for r in rows]
    t0 = min(a for a, _ in t)
    span = max((b - t0).total_seconds() for _, b in t) or 1.0
    busy = sum(float(r["seconds"]) for r in rows)
    console.print(f"pipeline {name}: the run of {run}; {len(rows)} instance(s) ran (the others came "
                  "from the cache)", markup=False, soft_wrap=True)
    w = max(len(r["id"]) for r in rows)
    console.print(f"{'instance':<{w}}  {'start':>7}  {'s':>7}  {'cpu s':>6}  {'':<{width}}  where",
                  markup=False, soft_wrap=True)
    for r, (a, b) in zip(rows, t, strict=True):
        lo = int((a - t0).total_seconds() / span * width)
        hi = min(width, max(lo + 1, int(round((b - t0).total_seconds() / span * width))))
        bar = (" " * lo + "#" * (hi - lo)).ljust(width)
        console.print(f"{r['id']:<{w}}  {(a - t0).total_seconds():7.1f}  {float(r['seconds']):7.1f}  "
                      f"{float(r.get('cpu_s', 0.0)):6.1f}  {bar}  {r['where']}", markup=False, soft_wrap=True)
    console.print(f"wall {span:.1f} s, sum of instance times {busy:.1f} s: {busy / span:.2f} instances "
                  "at once on average", markup=False, soft_wrap=True)


@app.command()
def gc(dry_run: Annotated[bool, typer.Option("--dry-run", help="count what would go, remove nothing")]
       = False,
       no_wait: NoWaitOpt = False, workspace: WorkspaceOpt = Path(".")) -> None:
    """Remove the cache entries no pipeline's lock file refers to (and the per-recording results
    and shared files only they used); say how many bytes that freed."""
    from synpipe.engine.gc import collect
    from synpipe.engine.runner import Workspace

    with user_errors():
        ws = Workspace(workspace, console=console)
        with ws.exclusive(wait=not no_wait):
            if not dry_run:
                ws.clean_leftovers()
            got = collect(ws.processed, dry_run=dry_run)
    verb = "would remove" if dry_run else "removed"
    console.print(f"{verb} {got.entries} cache entr{'y' if got.entries == 1 else 'ies'}, {got.items} "
                  f"per-recording result(s), {got.blobs} shared file(s)"
                  + ("" if dry_run else f": freed {got.freed / 1e6:.1f} MB, {got.bytes_after / 1e6:.1f} MB "
                     f"left in {ws.processed}"), markup=False)


@app.command()
def inspect(files: Annotated[list[Path], typer.Argument(help="recordings, calibration or "
                                                       "model files, or ROS 2 bag folders")],
            fmt: Annotated[str | None, typer.Option("--format", help="reader to use instead "
                                                    "of sniffing")] = None) -> None:
    """Print what a file holds (format, joints, frames, rate, duration, gaps); runs no stage."""
    failed = 0
    for path in files:
        try:
            _inspect_one(path, fmt)
        except SynpipeError as exc:
            failed += 1
            for line in str(exc).splitlines():
                err_console.print(f"error: {line}", markup=False, soft_wrap=True)
    if failed:
        raise typer.Exit(code=1)


def _inspect_one(path: Path, fmt: str | None) -> None:
    """Print what one file holds; raises SynpipeError if it cannot be read."""
    from synpipe.core.summary import summarize
    from synpipe.io.registry import READERS, read_any, sniff_aux, sniff_format

    target = path / "metadata.yaml" if path.is_dir() else path
    aux = sniff_aux(target) if fmt is None and target.is_file() else None
    if aux is not None:
        console.print(f"[bold]{path}[/]: {aux.kind} file ({aux.format}): "
                      f"{aux.describe(target)}")
        return
    name = fmt or (sniff_format(target) if target.is_file() else None)
    if name in ("rosbag1", "rosbag2"):
        from synpipe.io.rosbag import describe_bag

        bag = describe_bag(target)
        topics = ", ".join(f"{t['topic']} ({t['msgtype']}, {t['count']})"
                           for t in bag["topics"])
        console.print(f"[bold]{path}[/]: {bag['format']} ({bag['storage']}), "
                      f"{bag['message_count']} messages over {bag['duration_s']:.3f} s; "
                      f"topics: {topics or 'none'}")
        if not bag["joint_state_topics"]:
            console.print("  no sensor_msgs/JointState topic: nothing synpipe reads")
            return
    recs = read_any(target, name)
    spec = READERS[str(recs[0].meta.get("source_format") or name) if recs else str(name)]
    console.print(f"[bold]{path}[/]: {spec.format} ({spec.description or spec.format}), "
                  f"{len(recs)} recording(s)")
    for rec in recs:
        s = summarize(rec)
        names = ", ".join(s["joint_names"][:8]) + (" ..." if s["n_joints"] > 8 else "")
        rate = f"{s['rate_hz']:.4g} Hz" if s["rate_hz"] else "rate unknown"
        gaps = ("no gaps" if not s["n_gaps"] else
                f"{s['n_gaps']} gap(s), {s['missing_frames']} frame(s) missing, "
                f"longest {s['longest_gap']}, first after frame {s['first_gaps'][0][0]}")
        console.print(f"  {s['id']}: {s['n_joints']} channels ({names}); {s['n_frames']} "
                      f"frames, {rate}, {s['duration_s']:.3f} s, {gaps}")
        lo, hi = s["value_min"], s["value_max"]
        rng = f"{lo:.4g} .. {hi:.4g}" if lo is not None else "no finite values"
        nonfin = f", {s['non_finite_values']} not measured (NaN)" \
            if s["non_finite_values"] else ""
        console.print(f"    values in {s['units']}: {rng}{nonfin}"
                      + ("; velocities included" if s["has_velocities"] else ""))
        keys = [k for k in ("subject", "task", "object", "repetition", "motion_name")
                if rec.meta.get(k) not in (None, "")]
        if keys:
            console.print("    " + ", ".join(f"{k}: {rec.meta[k]}" for k in keys))


def main() -> None:
    app()


if __name__ == "__main__":
    main()
