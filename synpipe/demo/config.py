"""The demo pipeline's config, shipped in the package, and the config ``synpipe run`` uses when
given none.

``synpipe/demo/demo.yaml`` is the one source (the repository's ``configs/demo.yaml`` is a link to
it).  Its paths are relative to the workspace and expect the corpus at :data:`DEMO_CORPUS`;
:func:`write_demo_config` writes a copy beside a corpus written elsewhere (``synpipe demo --out
DIR`` -> ``DIR/synpipe.yaml``) with its paths pointing into ``DIR``.
"""

from __future__ import annotations

import re
import shlex
from importlib import resources
from pathlib import Path

import yaml

from synpipe.errors import ConfigError
from synpipe.fsutil import atomic_write_text

#: where the packaged demo config expects the corpus, relative to the workspace
DEMO_CORPUS = "data/raw/demo"
#: the file ``synpipe demo --out DIR`` writes into DIR
CONFIG_NAME = "synpipe.yaml"
#: the configs ``synpipe run`` without ``--config`` looks for in the workspace, in this order
DEFAULT_CONFIGS = ("configs/demo.yaml", f"{DEMO_CORPUS}/{CONFIG_NAME}")

_PATH = re.compile(re.escape(DEMO_CORPUS) + r"(/[^\s,}\]#]*)")


def demo_config_text() -> str:
    """The packaged demo config (YAML text, comments and all)."""
    return resources.files("synpipe.demo").joinpath("demo.yaml").read_text(encoding="utf-8")


def _walk(node: object, fix: dict[str, str]) -> object:
    if isinstance(node, dict):
        return {k: _walk(v, fix) for k, v in node.items()}
    if isinstance(node, list):
        return [_walk(v, fix) for v in node]
    if isinstance(node, str) and _PATH.fullmatch(node):
        return fix[node]
    return node


def demo_config_for(out: Path, workspace: Path) -> str:
    """The demo config with its corpus paths in ``out`` instead of :data:`DEMO_CORPUS`: relative to
    ``workspace`` (the folder ``synpipe run`` resolves them against) where ``out`` is inside it,
    else absolute."""
    out_abs, ws = Path(out).resolve(), Path(workspace).resolve()
    try:
        corpus = out_abs.relative_to(ws).as_posix()
    except ValueError:
        corpus = out_abs.as_posix()
    text = demo_config_text()
    fix = {m.group(0): corpus + m.group(1) for m in _PATH.finditer(text)}
    # quoted: a folder name with spaces, commas or colons stays one YAML string
    new = _PATH.sub(lambda m: '"' + fix[m.group(0)].replace("\\", "\\\\").replace('"', '\\"') + '"', text)
    if yaml.safe_load(new) != _walk(yaml.safe_load(text), fix):  # a path in a comment, say
        raise AssertionError("demo config: rewriting the corpus paths changed more than the paths")
    cmd = shlex.quote(str(out_abs / CONFIG_NAME))
    header = "".join(f"# {line}\n" for line in (
        f"Written by `synpipe demo --out {shlex.quote(str(out))}`: the demo pipeline on this corpus.",
        f"Its paths are relative to the workspace {shlex.quote(str(ws))} (where `synpipe run` runs, or -C);",
        f"run it with: synpipe run -C {shlex.quote(str(ws))} --config {cmd}"))
    return header + new


def write_demo_config(out: Path, workspace: Path) -> Path:
    """Write :func:`demo_config_for` to ``out / CONFIG_NAME`` (atomically); return its path."""
    path = Path(out) / CONFIG_NAME
    atomic_write_text(path, demo_config_for(out, workspace))
    return path


def default_config(workspace: Path) -> Path:
    """The config ``synpipe run`` uses without ``--config``: the first of :data:`DEFAULT_CONFIGS`
    in ``workspace`` (a clone's ``configs/demo.yaml``, else the one ``synpipe demo`` wrote beside
    the corpus); a ConfigError saying what to pass otherwise."""
    for rel in DEFAULT_CONFIGS:
        if (Path(workspace) / rel).is_file():
            return Path(workspace) / rel
    raise ConfigError(f"{Path(workspace).resolve()}: expected a config ({' or '.join(DEFAULT_CONFIGS)}), got "
                      "neither; pass --config FILE, or --raw FOLDER --name NAME for a folder of "
                      f"recordings, or write the demo first (synpipe demo, which writes {DEMO_CORPUS} and "
                      f"{DEMO_CORPUS}/{CONFIG_NAME})")
