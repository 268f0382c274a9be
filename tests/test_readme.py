"""The README cannot drift: its shell examples run, its file names exist, its links (and those of
docs/*.md) point at files and headings that exist.

The README's ```sh / ```bash blocks run line by line, in order, through bash in a workspace holding
the small demo corpus (data/raw/demo, as `synpipe demo` writes it), with `synpipe` and `python` on
the PATH meaning this checkout.  A command in NOT_RUN is left out, for the reason given there (set-up,
or too slow for the suite: the whole demo pipeline); a synpipe command left out is still parsed by
the CLI, so a renamed option shows.  A command added to the README either runs here or goes into
NOT_RUN.  The README's ```python blocks run afterwards in the same workspace.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from conftest import REPO
from markdown_it import MarkdownIt
from markdown_it.token import Token

README = REPO / "README.md"
DOCS = sorted((REPO / "docs").glob("*.md"))

#: README commands that this test does not run, and why.  A key ending in "..." matches every
#: command it starts; the others match one command exactly (its words, comments left out).
NOT_RUN: dict[tuple[str, ...], str] = {
    ("make", "demo"): "the whole demo pipeline, minutes (tests/test_pipeline_e2e.py runs it)",
    ("make", "test"): "the whole test suite",
    ("pip", "install", "..."): "installs packages (the packaging tests build and install the wheel)",
    ("synpipe", "demo", "--out", "data/raw/demo"): "the workspace's corpus is this command's output "
                                                   "(the small_demo_corpus fixture; tests/demo/)",
    ("synpipe", "run"): "the whole demo pipeline, minutes (tests/test_pipeline_e2e.py runs it)",
    ("synpipe", "export", "rosbag2", "--name", "demo", "--out", "demo_motions"):
        "needs the demo's generated motions, from the whole demo pipeline",
}

#: words in backticks that look like paths but are not files of the repo or the workspace
NOT_FILES = {
    "trajectory_msgs/msg/JointTrajectory": "a ROS message type",
    ".venv/": "made by `make demo` (not run here)",
    "../shared/seeds/": "the seed papers beside the checkout, absent outside it",
    "reports/reproduction/index.html": "written by `make reproduce` (hours; not run here)",
}

#: what a file name under reports/demo/ is checked against: the demo run is not run here, and the
#: report stage writes the same names for every run, so the README's own PCA-only run `mine` stands in
DEMO_REPORT, OWN_REPORT = "reports/demo/", "reports/mine/"

FILE_SUFFIXES = (".csv", ".h5", ".html", ".json", ".mat", ".md", ".parquet", ".png", ".py", ".toml",
                 ".txt", ".xml", ".yaml")


def tokens(path: Path) -> list[Token]:
    return MarkdownIt("commonmark").parse(path.read_text(encoding="utf-8"))


def fences(path: Path, langs: tuple[str, ...]) -> list[str]:
    return [t.content for t in tokens(path) if t.type == "fence" and t.info.strip() in langs]


@dataclass(frozen=True)
class Command:
    line: str  # as written (continuations joined): bash runs it, comments and all
    words: tuple[str, ...]  # shell words without the comment: what NOT_RUN matches

    def __str__(self) -> str:
        return self.line


def readme_commands() -> list[Command]:
    out = []
    for block in fences(README, ("sh", "bash", "shell")):
        for line in block.replace("\\\n", " ").splitlines():
            words = tuple(shlex.split(line, comments=True))
            if words:
                out.append(Command(line.strip(), words))
    return out


def matches(key: tuple[str, ...], cmd: Command) -> bool:
    return cmd.words[:len(key) - 1] == key[:-1] if key[-1] == "..." else cmd.words == key


def not_run_reason(cmd: Command) -> str | None:
    return next((why for key, why in NOT_RUN.items() if matches(key, cmd)), None)


def shims(folder: Path) -> dict[str, str]:
    """An environment whose `synpipe` and `python` are this checkout's, on this interpreter."""
    folder.mkdir()
    for name, target in (("synpipe", f'"{sys.executable}" -m synpipe'), ("python", f'"{sys.executable}"')):
        (folder / name).write_text(f'#!/bin/sh\nexec {target} "$@"\n')
        (folder / name).chmod(0o755)
    env = dict(os.environ, PATH=f"{folder}{os.pathsep}{os.environ['PATH']}", PYTHONPATH=str(REPO),
               COLUMNS="200")
    env.setdefault("SYNPIPE_EXECUTOR", "serial")  # conftest sets it; the README's runs are tiny
    return env


@dataclass
class Walk:
    ws: Path
    env: dict[str, str]
    ran: list[tuple[Command, subprocess.CompletedProcess[str]]]
    skipped: list[tuple[Command, str]]


@pytest.fixture(scope="module")
def walk(tmp_path_factory: pytest.TempPathFactory, small_demo_corpus: Path) -> Walk:
    """Every README command that is not in NOT_RUN, run in order in one workspace."""
    root = tmp_path_factory.mktemp("readme")
    ws = root / "ws"
    shutil.copytree(small_demo_corpus, ws / "data" / "raw" / "demo")
    env = shims(root / "bin")
    w = Walk(ws, env, [], [])
    for cmd in readme_commands():
        why = not_run_reason(cmd)
        if why:
            w.skipped.append((cmd, why))
            continue
        r = subprocess.run(["bash", "-c", f"set -o pipefail; {cmd.line}"], cwd=ws, env=env,
                           capture_output=True, text=True, timeout=600)
        w.ran.append((cmd, r))
        if r.returncode:
            break  # the later commands may need this one's output
    return w


def test_the_readme_has_shell_examples_and_runs_most_of_them(walk: Walk) -> None:
    for cmd, r in walk.ran:
        assert r.returncode == 0, f"README command failed (exit {r.returncode}): {cmd}\n{r.stdout}{r.stderr}"
    ran = {c.words for c, _ in walk.ran}
    assert len(walk.ran) + len(walk.skipped) == len(readme_commands())  # none left unrun
    # the newcomer's path really ran: a run of their own folder, a second one, and their diff
    assert any(w[:3] == ("synpipe", "run", "--raw") and "--dry-run" not in w for w in ran), ran
    assert any(w[:2] == ("synpipe", "diff") for w in ran), ran


def test_every_not_run_entry_is_a_readme_command() -> None:
    """A stale entry would hide nothing today, and something tomorrow."""
    cmds = readme_commands()
    for key in NOT_RUN:
        assert any(matches(key, c) for c in cmds), \
            f"NOT_RUN names a command the README no longer has: {' '.join(key)}"


NOT_RUN_SYNPIPE = [c for c in readme_commands() if c.words[0] == "synpipe" and not_run_reason(c)]


@pytest.mark.parametrize("cmd", NOT_RUN_SYNPIPE, ids=lambda c: " ".join(c.words))
def test_a_synpipe_command_not_run_still_parses(cmd: Command, monkeypatch: pytest.MonkeyPatch) -> None:
    """Its subcommand exists and takes these options and values (parsed by click, not run)."""
    from typer.main import get_command

    from synpipe.cli import app

    monkeypatch.chdir(REPO)  # where the README's relative defaults (configs/demo.yaml) are
    group = get_command(app)  # typer's own click Group
    with group.make_context(
        "synpipe", [], resilient_parsing=True) as parent:  # the group: no args is no help here
        sub = group.get_command(parent, cmd.words[1])  # type: ignore[attr-defined]
        assert sub is not None, f"no such command: {cmd}"
        sub.make_context(cmd.words[1], list(cmd.words[2:]), parent=parent)  # raises on a bad option


def test_the_readme_python_example_runs(walk: Walk) -> None:
    blocks = fences(README, ("python",))
    assert blocks
    for code in blocks:
        r = subprocess.run([sys.executable, "-c", code], cwd=walk.ws, env=walk.env, capture_output=True,
                           text=True, timeout=600)
        assert r.returncode == 0, f"README python block failed:\n{code}\n{r.stdout}\n{r.stderr}"


def inline_code(path: Path) -> list[str]:
    out = []
    for t in tokens(path):
        out += [c.content for c in t.children or [] if c.type == "code_inline"]
    return out


def looks_like_a_path(word: str) -> bool:
    if any(ch.isspace() for ch in word) or word.startswith(("-", "synpipe", "$")) or "=" in word:
        return False
    return "/" in word or word.endswith(FILE_SUFFIXES)


def test_every_file_the_readme_names_exists(walk: Walk) -> None:
    """In the repo, or in the workspace after the README's commands (a bare name: in its report)."""
    missing = []
    for word in inline_code(README):
        if not looks_like_a_path(word) or word in NOT_FILES:
            continue
        rel = OWN_REPORT + word[len(DEMO_REPORT):] if word.startswith(DEMO_REPORT) else word
        pattern = re.sub(r"<[^>]+>", "*", rel.rstrip("/"))
        roots = [REPO, walk.ws] + ([walk.ws / OWN_REPORT] if "/" not in word else [])
        if not any(any(root.glob(pattern)) for root in roots):
            missing.append(word)
    assert not missing, f"the README names files that neither the repo nor its commands have: {missing}"
    assert any(looks_like_a_path(w) for w in inline_code(README))


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    toks = tokens(path)
    return {slug(toks[i + 1].content) for i, t in enumerate(toks) if t.type == "heading_open"}


def links(path: Path) -> list[str]:
    out = []
    for t in tokens(path):
        for c in t.children or []:
            if c.type == "link_open":
                out.append(str(c.attrs["href"]))
            elif c.type == "image":
                out.append(str(c.attrs["src"]))
    return out


@pytest.mark.parametrize("page", [README, *DOCS], ids=lambda p: str(p.relative_to(REPO)))
def test_every_relative_link_points_at_a_file_and_heading_that_exist(page: Path) -> None:
    bad = []
    for href in links(page):
        if re.match(r"[a-z][a-z0-9+.-]*:", href):  # https:, mailto:
            continue
        target, _, anchor = href.partition("#")
        dest = (page.parent / target).resolve() if target else page
        rel = dest.relative_to(REPO).as_posix() if dest.is_relative_to(REPO) else str(dest)
        if not dest.exists():
            bad.append(f"{href}: no file {rel}")
            continue
        if anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            bad.append(f"{href}: no heading #{anchor} in {rel}")
    assert not bad, f"{page.relative_to(REPO)}: " + "; ".join(bad)


def test_the_readme_is_short_and_starts_with_the_two_commands() -> None:
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 120, "the README is the newcomer's path: method notes go to docs/"
    first = readme_commands()[:2]
    assert [c.words for c in first] == [("make", "demo"), ("make", "test")], first


def test_docs_index_lists_every_page() -> None:
    listed = {h for h in links(REPO / "docs" / "index.md") if not h.startswith(("#", ".."))}
    pages = {p.name for p in DOCS} - {"index.md"}
    assert pages <= listed, f"docs/index.md does not list {sorted(pages - listed)}"
