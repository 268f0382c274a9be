"""The CLI's conventions: --version, completion, -q / -v, --json (status, inspect, run --dry-run),
--set, `synpipe diff`, `synpipe schema`, help without type placeholders, a light start."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import REPO, SHARED_REAL, needs_real, two_dataset_config
from typer.testing import CliRunner

from synpipe import __version__
from synpipe.cli import JSON_SCHEMAS, app


def invoke(*args: str):
    return CliRunner().invoke(app, list(args))


def grasps_config(folder: Path) -> Path:
    """The grasps dataset's PCA models alone: the smallest real pipeline of the demo."""
    path = two_dataset_config(folder)
    cfg = yaml.safe_load(path.read_text())
    cfg["datasets"] = {"grasps": cfg["datasets"]["grasps"]}
    cfg["datasets"]["grasps"]["models"] = {"pca_pos": cfg["datasets"]["grasps"]["models"]["pca_pos"]}
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory: pytest.TempPathFactory, small_demo_corpus: Path) -> tuple[Path, Path, object]:
    """One workspace, the grasps pipeline run as `a` (with -q) and again as `b` with another split
    (--set split.seed=1)."""
    import shutil

    ws = tmp_path_factory.mktemp("conventions")
    shutil.copytree(small_demo_corpus, ws / "data" / "raw" / "demo")
    cfg = grasps_config(ws)
    quiet = invoke("-q", "run", "-c", str(cfg), "--name", "a", "-C", str(ws))
    assert quiet.exit_code == 0, quiet.output
    b = invoke("run", "-c", str(cfg), "--name", "b", "--set", "split.seed=1", "-C", str(ws))
    assert b.exit_code == 0, b.output
    return ws, cfg, quiet


def test_version() -> None:
    r = invoke("--version")
    assert r.exit_code == 0 and r.stdout.strip() == f"synpipe {__version__}"


def test_shell_completion_script_and_completions() -> None:
    exe = Path(sys.executable).parent / "synpipe"
    # typer detects the user's shell from the process tree (a test worker has none): name it
    script = subprocess.run([str(exe), "--show-completion", "bash"], capture_output=True, text=True,
                            env={**os.environ, "_TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION": "1"})
    assert script.returncode == 0, script.stderr
    assert "complete -o default -F _synpipe_completion synpipe" in script.stdout, script.stdout
    # what bash asks the installed command for, after `synpipe ru<TAB>` and `synpipe run --dr<TAB>`
    for words, cword, want in (("synpipe ru", "1", "run"), ("synpipe run --dr", "2", "--dry-run")):
        got = subprocess.run([str(exe)], capture_output=True, text=True, env={
            "_SYNPIPE_COMPLETE": "complete_bash", "COMP_WORDS": words, "COMP_CWORD": cword,
            "PATH": str(exe.parent)})
        assert want in got.stdout.split(), (words, got.stdout, got.stderr)


def _commands() -> list[str]:
    import typer.main

    return sorted(typer.main.get_command(app).commands)  # type: ignore[attr-defined]


@pytest.mark.parametrize("command", [None, *_commands()])
def test_help_has_no_type_placeholders(command: str | None) -> None:
    r = invoke(*([command] if command else []), "--help")
    assert r.exit_code == 0, r.output
    # typer's placeholders: <bool>, <path>, <list[str]>, <int range>, <fail|skip> (not reports/<name>/)
    found = re.findall(r"<(?:bool|str|int|float|path|file|dir|Path|list\[[^>]*\]|\w+ range|\w+(?:\|\w+)+)>",
                       r.stdout)
    assert not found, f"{command}: {found}\n{r.stdout}"
    assert "Usage: " in r.stdout and "Options:" in r.stdout
    usage = r.stdout.split("Usage: ")[1].splitlines()[0]
    assert not re.search(r"[{}]|\[\[|\.\.\.\.", usage), usage  # typer's {ARG} and click's doubled marks


def test_quiet_run_prints_errors_and_the_final_summary_only(two_runs) -> None:
    _, _, quiet = two_runs
    out = quiet.stdout.strip().splitlines()
    assert out, quiet.output
    assert any(" stage(s) ran" in ln for ln in out), out
    assert any(ln.startswith("quality:") for ln in out), out
    # nothing per stage: no instance id such as fit:grasps/pca_pos in a quiet run's output
    assert not any(re.search(r"\b(ingest|fit|evaluate):grasps", ln) for ln in out), out


def test_verbose_logs_debug_detail_on_stderr(two_runs) -> None:
    ws, cfg, _ = two_runs
    r = invoke("-v", "status", "-c", str(cfg), "--name", "a", "-C", str(ws))
    assert r.exit_code == 0, r.output
    assert re.search(r"synpipe DEBUG: config .*pipeline a", r.stderr), r.stderr
    assert re.search(r"synpipe.engine.store DEBUG: cache hit [0-9a-f]{16}", r.stderr), r.stderr
    plain = invoke("status", "-c", str(cfg), "--name", "a", "-C", str(ws))
    assert "DEBUG" not in plain.stderr  # -v of the invocation before does not stay on


def test_status_json(two_runs) -> None:
    ws, cfg, _ = two_runs
    r = invoke("status", "-c", str(cfg), "--name", "a", "--json", "-C", str(ws))
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["schema"] == JSON_SCHEMAS["status"] and doc["pipeline"] == "a"
    states = {i["id"]: i["state"] for i in doc["instances"]}
    assert states["fit:grasps/pca_pos"] == "fresh" and set(states.values()) == {"fresh"}
    assert all(i["stage"] == i["id"].partition(":")[0] for i in doc["instances"])
    # with the setting changed, the fit and everything after it is stale; ingest is not
    r = invoke("status", "-c", str(cfg), "--name", "a", "--json", "--set",
               "datasets.grasps.models.pca_pos.n_synergies=2", "-C", str(ws))
    states = {i["id"]: i["state"] for i in json.loads(r.stdout)["instances"]}
    assert states["fit:grasps/pca_pos"] == "stale" and states["ingest:grasps"] == "fresh", states


def test_timeline_json(two_runs) -> None:
    ws, cfg, _ = two_runs
    r = invoke("status", "-c", str(cfg), "--name", "b", "--timeline", "--json", "-C", str(ws))
    doc = json.loads(r.stdout)
    assert doc["schema"] == JSON_SCHEMAS["timeline"] and doc["run"]
    assert {"id", "started", "ended", "seconds", "where"} <= set(doc["instances"][0])


def test_dry_run_json_is_the_plan_and_stdout_holds_only_json(two_runs) -> None:
    ws, cfg, _ = two_runs
    r = invoke("run", "-c", str(cfg), "--name", "c", "--dry-run", "--json", "--set",
               "derive.window=11", "-C", str(ws))
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)  # the whole of stdout parses
    assert doc["schema"] == JSON_SCHEMAS["run"] and doc["dry_run"] is True
    states = {i["id"]: i["state"] for i in doc["instances"]}
    assert states["ingest:grasps"] == "skip" and states["derive:grasps"] == "would run", states


def test_set_errors_name_the_option(two_runs) -> None:
    ws, cfg, _ = two_runs
    r = invoke("run", "-c", str(cfg), "--dry-run", "--set", "derive.windw=11", "-C", str(ws))
    assert r.exit_code == 1
    assert r.stderr.strip() == (
        "error: --set derive.windw=11: derive.windw: expected a setting of derive (window, polyorder, "
        "max_gap_frames), got 'windw' (did you mean 'window'?)"), r.stderr
    r = invoke("run", "-c", str(cfg), "--dry-run", "--set", "window", "-C", str(ws))
    assert r.exit_code == 1 and "expected KEY=VALUE" in r.stderr
    r = invoke("run", "-c", str(cfg), "--dry-run", "--set", "name.x=1", "-C", str(ws))
    assert r.exit_code == 1 and "expected name to be a section of settings" in r.stderr, r.stderr


def test_a_set_with_a_misspelt_section_is_blamed_on_the_option(two_runs) -> None:
    ws, cfg, _ = two_runs
    r = invoke("run", "-c", str(cfg), "--dry-run", "--set", "derivee.window=11", "-C", str(ws))
    assert r.exit_code == 1
    assert r.stderr.startswith("error: --set derivee.window=11: derivee: expected a setting of the top "
                               "level"), r.stderr
    assert "(did you mean 'derive'?)" in r.stderr


def test_quiet_and_verbose_do_not_carry_into_the_next_command(two_runs) -> None:
    ws, cfg, _ = two_runs
    args = ("status", "-c", str(cfg), "--name", "a", "-C", str(ws))
    assert invoke("-q", "-vv", *args).exit_code == 0
    r = invoke(*args)
    assert "fit:grasps/pca_pos" in r.stdout and "DEBUG" not in r.stderr, (r.stdout, r.stderr)
    r = invoke("-v", "run", "-vv", "--dry-run", *args[1:])  # -v before the command and -vv after it
    assert r.exit_code == 0, r.output
    debug = [ln for ln in r.stderr.splitlines() if "cache hit" in ln]
    assert debug and len(debug) == len(set(debug)), "each log line once"


def test_a_real_run_json_is_one_document_with_the_quality_rows(two_runs) -> None:
    ws, cfg, _ = two_runs
    r = invoke("run", "-c", str(cfg), "--name", "a", "--json", "-C", str(ws))
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["dry_run"] is False and {i["state"] for i in doc["instances"]} == {"skipped"}
    assert doc["report"].endswith("index.html") and doc["quality_failed"] == sum(
        q["status"] == "fail" for q in doc["quality"])


def test_json_has_no_nan() -> None:
    """A quality row without a threshold (a dropped dataset's) carries NaN: null in JSON."""
    import numpy as np

    from synpipe.cli import _json_ready

    row = {"threshold": float("nan"), "value": np.float64("inf"), "n": np.int64(3), "p": Path("x"),
           "xs": np.array([1.0, np.nan])}
    assert json.loads(json.dumps(_json_ready(row), allow_nan=False)) == {
        "threshold": None, "value": None, "n": 3, "p": "x", "xs": [1.0, None]}


def test_an_output_into_a_missing_folder_is_one_error_line(tmp_path: Path) -> None:
    r = invoke("schema", "--out", str(tmp_path / "nosuch" / "s.json"))
    assert r.exit_code == 1 and r.stderr.startswith("error: --out "), r.output
    assert "expected an existing folder to write into" in r.stderr and "Traceback" not in r.output


def test_set_does_not_touch_the_yaml(two_runs) -> None:
    _, cfg, _ = two_runs
    assert "n_synergies: 6" in Path(cfg).read_text()


def test_diff_of_two_runs(two_runs) -> None:
    ws, _, _ = two_runs
    r = invoke("diff", "a", "b", "--json", "-C", str(ws))
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["schema"] == JSON_SCHEMAS["diff"] and not doc["identical"]
    changed = {(c["split"], c["metric"]) for c in doc["changed"]}
    assert ("test", "mse") in changed and ("train", "explained_variance_ratio") in changed, changed
    assert all(c["b"] - c["a"] == pytest.approx(c["delta"]) for c in doc["changed"])
    assert "metric" in doc["keys"] and "value" not in doc["keys"] and "headline" not in doc["keys"]
    text = invoke("diff", "a", "b", "-C", str(ws)).stdout
    assert re.match(r"\S+ -> \S+: \d+ metric\(s\) changed", text), text
    same = json.loads(invoke("diff", "a", "a", "--json", "-C", str(ws)).stdout)
    assert same["identical"] and same["n_same"] > 0 and not same["changed"]


def test_diff_of_a_missing_run_is_one_error_line(two_runs) -> None:
    ws, _, _ = two_runs
    r = invoke("diff", "a", "nosuch", "-C", str(ws))
    assert r.exit_code == 1
    (line,) = r.stderr.strip().splitlines()
    assert line.startswith("error: ") and "nosuch" in line and "metrics.parquet" in line


def test_schema_validates_the_repo_configs_and_refuses_a_typo(tmp_path: Path) -> None:
    import jsonschema

    out = tmp_path / "synpipe.schema.json"
    r = invoke("schema", "--out", str(out))
    assert r.exit_code == 0, r.output
    schema = json.loads(out.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    for path in sorted((REPO / "configs").glob("*.yaml")):
        jsonschema.validate(yaml.safe_load(path.read_text()), schema)
    bad = yaml.safe_load((REPO / "configs" / "demo.yaml").read_text())
    bad["derive"]["windw"] = 11
    with pytest.raises(jsonschema.ValidationError, match="windw"):
        jsonschema.validate(bad, schema)
    assert json.loads(invoke("schema").stdout) == schema  # stdout: the same document
    assert schema["title"] == "synpipe pipeline config"


@needs_real
def test_inspect_json_of_a_real_file() -> None:
    f = SHARED_REAL / "mvnx" / "blender-mvnx-io_test_mocap.mvnx"
    r = invoke("inspect", str(f), "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["schema"] == JSON_SCHEMAS["inspect"]
    (entry,) = doc["files"]
    assert entry["format"] == "mvnx" and entry["error"] is None
    (rec,) = entry["recordings"]
    assert rec["n_frames"] == 112 and rec["n_joints"] == 66 and rec["rate_hz"] == 60


def test_inspect_json_lists_an_unreadable_file_with_its_error(tmp_path: Path) -> None:
    bad = tmp_path / "x.csv"
    bad.write_text("not,a,recording\n")
    r = invoke("inspect", str(bad), "--json")
    assert r.exit_code == 1
    (entry,) = json.loads(r.stdout)["files"]
    assert entry["kind"] == "unreadable" and entry["error"] and r.stderr.startswith("error: ")


#: modules the CLI's start must not import: each is imported by the command that uses it
HEAVY = ("numpy", "scipy", "torch", "matplotlib", "h5py", "rosbags", "pandas", "pyarrow", "sklearn",
         "distributed", "dask", "mujoco", "gpytorch", "yourdfpy", "pydantic")


def test_the_cli_module_imports_no_heavy_module() -> None:
    code = ("import sys, synpipe.cli; "
            f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))")
    got = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert got.stdout.strip() == "", f"synpipe.cli imports {got.stdout.strip()} at start"


@needs_real
def test_inspect_of_a_small_file_imports_no_model_or_plotting_module() -> None:
    f = SHARED_REAL / "mvnx" / "blender-mvnx-io_test_mocap.mvnx"
    code = ("import sys; from synpipe.cli import main; sys.argv = ['synpipe', 'inspect', sys.argv[1]]\n"
            "try:\n    main()\nexcept SystemExit:\n    pass\n"
            "print('loaded:', ','.join(m for m in ('scipy', 'torch', 'matplotlib', 'h5py', 'pandas', "
            "'pyarrow', 'sklearn') if m in sys.modules))")
    got = subprocess.run([sys.executable, "-c", code, str(f)], capture_output=True, text=True, check=True)
    assert got.stdout.strip().splitlines()[-1] == "loaded:", got.stdout


def test_every_command_takes_quiet_and_verbose_after_its_name() -> None:
    """``synpipe demo -q`` as well as ``synpipe -q demo``: each command lists -q and -v in its own
    help (the usual place; the top-level ones still work)."""
    import typer.main

    group = typer.main.get_command(app)
    names = sorted(group.commands)  # type: ignore[attr-defined]
    assert {"demo", "run", "inspect", "status", "export", "gc", "schema", "diff", "reproduce"} <= set(names)
    for name in names:
        opts = {o for p in group.commands[name].params for o in p.opts}  # type: ignore[attr-defined]
        assert {"-q", "--quiet", "-v", "--verbose"} <= opts, name


def test_quiet_demo_prints_its_summary_only(tmp_path: Path) -> None:
    r = invoke("demo", "--out", str(tmp_path / "demo"), "-q")
    assert r.exit_code == 0, r.output
    assert r.output.startswith("demo corpus (small, seed 0)"), r.output
