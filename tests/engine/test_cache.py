"""Cache semantics of the stage engine, on a two-stage toy pipeline in tmp_path.

The toy stages live in a throw-away package ``toystages`` so the tests can edit a
stage's helper module and see the key change.
"""

from __future__ import annotations

import importlib
import os
import shutil
import sys
from pathlib import Path

import pytest
from rich.console import Console

from synpipe.config import load_config
from synpipe.engine import codehash
from synpipe.engine.runner import Pipeline, Workspace
from synpipe.engine.spec import StageSpec
from synpipe.errors import LockError, StageError

STAGE_A = '''
from toystages.helper import double

def run(ctx):
    root, files = ctx.raw_files["raw"]
    total = sum(len(f.read_bytes()) for f in files)
    if ctx.params["derive.window"] == 99:
        (ctx.out / "a.txt").write_text("partial")
        raise RuntimeError("crash in the middle of a stage")
    (ctx.out / "a.txt").write_text(str(double(total) * ctx.params["derive.window"]))
'''
STAGE_B = '''
def run(ctx):
    a = int(ctx.inputs["a"].read_text())
    (ctx.out / "b.txt").write_text(str(a + ctx.params["split.seed"]))
'''
HELPER = "def double(x):\n    return 2 * x\n"


@pytest.fixture
def toy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    pkg = tmp_path / "code" / "toystages"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text(STAGE_A)
    (pkg / "b.py").write_text(STAGE_B)
    (pkg / "helper.py").write_text(HELPER)
    monkeypatch.syspath_prepend(str(tmp_path / "code"))
    raw = tmp_path / "ws" / "raw"
    raw.mkdir(parents=True)
    (raw / "x.dat").write_bytes(b"12345")
    (raw / "y.dat").write_bytes(b"abc")
    yield tmp_path
    for m in [m for m in sys.modules if m.startswith("toystages")]:
        del sys.modules[m]
    codehash.clear_caches()


SPECS = [
    StageSpec("a", "toystages.a", "", ("dataset",), {"raw": "raw:{dataset}"},
              ("derive.window",), ("a.txt",)),
    StageSpec("b", "toystages.b", "", ("dataset",), {"a": "a:{dataset}/a.txt"},
              ("split.seed",), ("b.txt",)),
]


def make(tmp: Path, **over) -> Pipeline:
    data = {"name": "toy", "datasets": {"d": {"raw": "raw"}}, "derive": {"window": 21},
            "split": {"seed": 0}, "report": {"title": "t"}}
    for k, v in over.items():
        data[k] = {**data[k], **v}
    codehash.clear_caches()
    for m in [m for m in sys.modules if m.startswith("toystages.")]:
        del sys.modules[m]
    importlib.invalidate_caches()
    cfg = load_config(data=data).resolve_paths(tmp / "ws")
    return Pipeline(cfg, Workspace(tmp / "ws", console=Console(file=open(os.devnull, "w"))),
                    specs=SPECS)


def states(outcomes) -> dict[str, str]:
    return {o.id: o.state for o in outcomes}


def test_first_run_then_hit(toy: Path) -> None:
    assert states(make(toy).run()) == {"a:d": "ran", "b:d": "ran"}
    assert states(make(toy).run()) == {"a:d": "skipped", "b:d": "skipped"}
    lock = (toy / "ws/data/processed/locks/toy.lock.yaml").read_text()
    assert "key:" in lock and "x.dat" in lock and "derive.window" in lock


def test_miss_on_input_bytes_but_not_on_touch(toy: Path) -> None:
    make(toy).run()
    f = toy / "ws/raw/x.dat"
    os.utime(f, ns=(f.stat().st_atime_ns, f.stat().st_mtime_ns + 10**9))
    assert states(make(toy).run()) == {"a:d": "skipped", "b:d": "skipped"}
    f.write_bytes(b"123456")
    out = make(toy).run()
    assert states(out) == {"a:d": "ran", "b:d": "ran"}
    assert "input raw changed (x.dat)" in out[0].reason


def test_memo_avoids_rehashing(toy: Path) -> None:
    make(toy).run()
    p = make(toy)
    p.run()
    assert p.memo.misses == 0 and p.memo.hits == 2


def test_miss_on_declared_param_only_downstream(toy: Path) -> None:
    make(toy).run()
    out = make(toy, split={"seed": 5}).run()
    assert states(out) == {"a:d": "skipped", "b:d": "ran"}
    assert "param split.seed changed to 5" in out[1].reason


def test_cosmetic_param_does_not_invalidate(toy: Path) -> None:
    make(toy).run()
    assert states(make(toy, report={"title": "another title"}).run()) == {
        "a:d": "skipped", "b:d": "skipped"}


def test_miss_on_helper_code_change(toy: Path) -> None:
    make(toy).run()
    helper = toy / "code/toystages/helper.py"
    helper.write_text("# a comment does not change the code\n" + HELPER)
    assert states(make(toy).run())["a:d"] == "skipped"
    helper.write_text("def double(x):\n    return 2 * x + 1\n")
    out = make(toy).run()
    assert states(out) == {"a:d": "ran", "b:d": "ran"}
    assert "code changed (toystages.helper)" in out[0].reason


def test_miss_on_reference_data_change(toy: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A module's ``__reference_files__`` (read at run time from ../shared) are part of its code:
    a changed file reruns the stages that import it; a file that appears or goes too."""
    import synpipe.fsutil

    ref = toy / "reference"
    (ref / "hands").mkdir(parents=True)
    monkeypatch.setattr(synpipe.fsutil, "reference_dir", lambda: ref)
    helper = toy / "code/toystages/helper.py"
    helper.write_text('__reference_files__ = ("hands/h.urdf",)\n' + HELPER)
    (ref / "hands" / "h.urdf").write_text("<robot/>")
    make(toy).run()
    assert states(make(toy).run())["a:d"] == "skipped"
    (ref / "hands" / "h.urdf").write_text("<robot name='v2'/>")
    out = make(toy).run()
    # a reruns; b does not import the helper, and a's output did not change
    assert states(out) == {"a:d": "ran", "b:d": "skipped"}
    assert "code changed (data:hands/h.urdf)" in out[0].reason
    (ref / "hands" / "h.urdf").unlink()
    assert states(make(toy).run())["a:d"] == "ran"
    assert codehash.code_closure("toystages.a")["data:hands/h.urdf"] == "absent"


def test_miss_on_a_package_file_change(toy: Path) -> None:
    """A module's ``__package_files__`` (files beside it that it reads, like the report's
    templates) are part of its code."""
    helper = toy / "code/toystages/helper.py"
    helper.write_text('__package_files__ = ("tpl/page.txt",)\n' + HELPER)
    (toy / "code/toystages/tpl").mkdir()
    page = toy / "code/toystages/tpl/page.txt"
    page.write_text("<p>{{ x }}</p>")
    make(toy).run()
    assert states(make(toy).run())["a:d"] == "skipped"
    page.write_text("<p>{{ x }} units</p>")
    out = make(toy).run()
    assert states(out) == {"a:d": "ran", "b:d": "skipped"}
    assert "code changed (toystages.helper:tpl/page.txt)" in out[0].reason
    page.unlink()
    codehash.clear_caches()  # a process reads each module and its files once
    assert codehash.code_closure("toystages.a")["toystages.helper:tpl/page.txt"] == "absent"


def test_the_report_declares_every_template() -> None:
    """Every file of synpipe/report/templates is in synpipe.report.html's ``__package_files__``,
    so the report stage's key covers it."""
    from synpipe.report import html

    folder = Path(html.__file__).parent
    shipped = {p.relative_to(folder).as_posix() for p in (folder / "templates").rglob("*") if p.is_file()}
    assert shipped == set(html.__package_files__)
    closure = codehash.code_closure("synpipe.stages.report")
    assert all(closure[f"synpipe.report.html:{rel}"] not in ("", "absent") for rel in shipped)


def test_a_reference_folder_is_every_file_under_it(toy: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``__reference_files__`` entries ending in "/" (a hand's meshes): a changed, added or removed
    file under the folder reruns what imports the module."""
    import synpipe.fsutil

    ref = toy / "reference"
    (ref / "hands" / "meshes" / "collision").mkdir(parents=True)
    monkeypatch.setattr(synpipe.fsutil, "reference_dir", lambda: ref)
    (toy / "code/toystages/helper.py").write_text('__reference_files__ = ("hands/meshes/",)\n' + HELPER)
    mesh = ref / "hands" / "meshes" / "collision" / "palm.stl"
    mesh.write_bytes(b"solid palm")
    make(toy).run()
    assert states(make(toy).run())["a:d"] == "skipped"
    mesh.write_bytes(b"solid palm, finer")
    out = make(toy).run()
    assert states(out) == {"a:d": "ran", "b:d": "skipped"}
    assert "code changed (data:hands/meshes/)" in out[0].reason
    (mesh.parent / "finger.stl").write_bytes(b"solid finger")
    assert states(make(toy).run())["a:d"] == "ran"
    (mesh.parent / "finger.stl").unlink()  # back to an earlier folder: that run's outputs serve
    assert states(make(toy).run())["a:d"] == "skipped"
    shutil.rmtree(ref / "hands" / "meshes")
    assert codehash.code_closure("toystages.a")["data:hands/meshes/"] == "absent"


def test_the_grasp_hands_declare_their_meshes() -> None:
    """Every file the built-in hands' MuJoCo models read besides their URDF lies in a folder of
    synpipe.grasp.hands' __reference_files__, so the grasp stages' key covers it."""
    pytest.importorskip("mujoco")
    from synpipe.fsutil import reference_dir
    from synpipe.grasp import hands
    from synpipe.robots import models

    root = reference_dir()
    if not (root / models.ROBOT_HANDS["schunk_svh"].file).is_file():
        pytest.skip(f"{root} has no robot hands (../shared absent)")
    for hand in models.ROBOT_HANDS.values():
        urdf = root / hand.file
        for f in hands.urdf_model_files(urdf):
            if f.resolve() == urdf.resolve():
                continue
            rel = f.resolve().relative_to(root.resolve()).as_posix()
            assert any(rel.startswith(d) for d in hands.__reference_files__), rel
    closure = codehash.code_closure("synpipe.stages.grasp")
    assert {f"data:{d}" for d in hands.__reference_files__} <= set(closure)
    assert all(closure[f"data:{d}"] != "absent" for d in hands.__reference_files__)


def test_the_robot_models_declare_what_they_read() -> None:
    from synpipe.robots import models

    used = {h.file for h in models.ROBOT_HANDS.values()} | set(models.GRASPIT_FILES.values())
    assert set(models.__reference_files__) == used
    closure = codehash.code_closure("synpipe.stages.retarget")
    assert {f"data:{f}" for f in used} <= set(closure)


def test_corrupt_entry_is_recomputed(toy: Path) -> None:
    p = make(toy)
    p.run()
    key = p.lock["a:d"]["key"]
    f = p.ws.store.entry_path(key) / "a.txt"
    f.write_text("9" * len(f.read_text()))  # same size, other bytes
    p2 = make(toy)
    with pytest.warns(UserWarning, match="corrupt"):
        entry = p2.ws.store.get(key)
    assert entry is None
    p.run()
    assert states(make(toy).run()) == {"a:d": "skipped", "b:d": "skipped"}


def test_truncated_manifest_is_recomputed(toy: Path) -> None:
    p = make(toy)
    p.run()
    manifest = p.ws.store.entry_path(p.lock["b:d"]["key"]) / "_manifest.json"
    manifest.write_text(manifest.read_text()[:20])
    assert states(make(toy).run()) == {"a:d": "skipped", "b:d": "ran"}


def test_interrupted_stage_leaves_nothing_served(toy: Path) -> None:
    with pytest.raises(RuntimeError, match="crash"):
        make(toy, derive={"window": 99}).run()
    p = make(toy, derive={"window": 99})
    assert not list(p.ws.store.objects.rglob("a.txt"))
    st = states(p.status())
    assert st["a:d"] == "missing"
    # an abandoned temporary folder (kill -9) is cleaned by the next run
    (p.ws.store.tmp / "deadbeef.1.x").mkdir(parents=True)
    assert states(make(toy).run()) == {"a:d": "ran", "b:d": "ran"}
    assert not any(p.ws.store.tmp.iterdir())


def test_status_and_dry_run_explain(toy: Path) -> None:
    assert states(make(toy).status()) == {"a:d": "missing", "b:d": "missing"}
    make(toy).run()
    assert states(make(toy).status()) == {"a:d": "fresh", "b:d": "fresh"}
    (toy / "ws/raw/y.dat").write_bytes(b"changed")
    st = make(toy).status()
    assert states(st) == {"a:d": "stale", "b:d": "stale"}
    assert "y.dat" in st[0].reason and "after a:d" in st[1].reason
    dry = make(toy).run(dry_run=True)
    assert states(dry) == {"a:d": "would run", "b:d": "would run"}
    assert states(make(toy).status())["a:d"] == "stale"  # the dry run ran nothing


def test_force_reruns_stage_and_dependents(toy: Path) -> None:
    make(toy).run()
    assert states(make(toy).run(force=["a"])) == {"a:d": "ran", "b:d": "ran"}
    assert states(make(toy).run(force=["b:d"])) == {"a:d": "skipped", "b:d": "ran"}
    with pytest.raises(Exception, match="expected a stage"):
        make(toy).run(force=["nope"])


def test_missing_output_is_a_bug(toy: Path) -> None:
    (toy / "code/toystages/b.py").write_text("def run(ctx):\n    pass\n")
    with pytest.raises(RuntimeError, match="did not write its output b.txt"):
        make(toy).run()


def test_second_run_refuses_with_no_wait(toy: Path) -> None:
    ws = make(toy).ws
    with ws.exclusive():
        other = Workspace(ws.root, console=ws.console)
        with pytest.raises(LockError, match="in use by synpipe"):
            with other.exclusive(wait=False):
                pass


def test_stage_error_propagates(toy: Path) -> None:
    (toy / "code/toystages/b.py").write_text(
        "from synpipe.errors import StageError\n"
        "def run(ctx):\n    raise StageError('b: expected something, got nothing')\n")
    with pytest.raises(StageError, match="expected something"):
        make(toy).run()


def test_leftovers_of_a_killed_run_are_cleared(toy: Path) -> None:
    """What kill -9 can leave at any moment: store tmp folders, half-published report
    folders, the temporary files of atomic writes (lock file, hash memo)."""
    p = make(toy)
    p.run()
    ws = p.ws
    planted = [ws.store.tmp / "0123abcd.4242.deadbeef" / "recordings.h5",
               ws.store.tmp / "discard.0123abcd.cafe0001" / "x",
               ws.root / "reports" / ".toy.tmp.4242" / "index.html",
               ws.root / "reports" / ".other.old.4243" / "index.html",
               ws.processed / ".hashmemo.json.k2j3h4.tmp",
               ws.processed / "locks" / ".toy.lock.yaml.a1b2c3.tmp"]
    for f in planted:
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text("half")
    keep = [ws.root / "reports" / "toy.notes.txt", ws.root / "reports" / ".tmp.notes",
            ws.processed / "locks" / "toy.lock.yaml"]
    keep[0].write_text("mine")
    keep[1].write_text("mine")
    assert states(make(toy).run()) == {"a:d": "skipped", "b:d": "skipped"}
    gone = [f.parent if f.parent.name.startswith((".toy", ".other", "0123", "discard")) else f
            for f in planted]
    assert [f for f in gone if f.exists()] == []
    assert all(f.exists() for f in keep)


def test_stage_code_parsed_by_an_earlier_run_is_not_parsed_again(toy: Path,
                                                                monkeypatch: pytest.MonkeyPatch) -> None:
    parsed: list[str] = []
    real = codehash.ast.parse
    monkeypatch.setattr(codehash.ast, "parse", lambda src, filename="<unknown>", **kw:
                        parsed.append(Path(filename).name) or real(src, filename=filename, **kw))
    make(toy).run()
    assert "helper.py" in parsed
    parsed.clear()
    assert states(make(toy).run()) == {"a:d": "skipped", "b:d": "skipped"}  # memo from disk
    assert parsed == []
    (toy / "code/toystages/helper.py").write_text("def double(x):\n    return 2 * x + 1\n")
    assert states(make(toy).run()) == {"a:d": "ran", "b:d": "ran"}
    assert parsed == ["helper.py"]  # only the edited module, by its new bytes


def test_the_distributions_of_import_names_are_the_standard_library_s() -> None:
    """The code hash's import name -> distributions map (read from the RECORD files as text)
    agrees with ``importlib.metadata.packages_distributions()`` wherever that names an
    importable module."""
    import importlib.metadata

    ours = {k: sorted(set(v)) for k, v in codehash._distributions().items()}
    theirs = {k: sorted(set(v)) for k, v in importlib.metadata.packages_distributions().items()
              if "." not in k and k != "__pycache__"}
    assert {k: ours.get(k) for k in theirs} == theirs
    assert ours["yaml"] == ["PyYAML"] and ours["sklearn"] == ["scikit-learn"]
    assert "__pycache__" not in ours
    closure = codehash.code_closure("synpipe.stages.fit")
    assert closure["dist:numpy"] == f"numpy=={importlib.metadata.version('numpy')}"
