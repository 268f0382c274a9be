"""Per-recording caching, outputs stored once, and ``synpipe gc``."""

from __future__ import annotations

import pickle
import re
import shutil
from pathlib import Path

import pytest
import yaml
from small_runs import eight_recordings, outputs
from typer.testing import CliRunner

from synpipe.cli import app


def run(ws: Path, *extra: str) -> str:
    r = CliRunner().invoke(app, ["run", "--config", str(ws / "k.yaml"), "-C", str(ws), *extra])
    assert r.exit_code == 0, r.output
    return r.output


def done(out: str, instance: str) -> str:
    line = next(ln for ln in out.splitlines() if re.match(rf"\[\d+/\d+\] {re.escape(instance)} done", ln))
    m = re.search(r"\((\d+) computed, (\d+) reused\)", line)
    return m.group(0) if m else line


@pytest.fixture
def ws(tmp_path: Path, small_demo_corpus: Path) -> Path:
    eight_recordings(tmp_path / "ws", small_demo_corpus)
    return tmp_path / "ws"


def _add_ninth(ws: Path, corpus: Path) -> None:
    xml = sorted((corpus / "bimanual").glob("*.xml"))[8]
    for f in (xml, xml.with_name(f"{xml.stem}_annot.txt")):
        shutil.copy(f, ws / "data/raw/bimanual" / f.name)


def test_adding_one_recording_computes_only_that_recording(ws: Path, tmp_path: Path,
                                                           small_demo_corpus: Path) -> None:
    first = run(ws)
    assert done(first, "ingest:bimanual") == "(16 computed, 0 reused)"  # 8 motions, 8 annotations
    assert done(first, "derive:bimanual") == "(8 computed, 0 reused)"
    _add_ninth(ws, small_demo_corpus)
    again = run(ws)
    assert done(again, "ingest:bimanual") == "(2 computed, 16 reused)"  # the motion and its annotation
    assert done(again, "derive:bimanual") == "(1 computed, 8 reused)"
    # and the result is that of a cold run on the nine recordings
    cold = tmp_path / "cold"
    eight_recordings(cold, small_demo_corpus)
    _add_ninth(cold, small_demo_corpus)
    out = run(cold)
    assert done(out, "derive:bimanual") == "(9 computed, 0 reused)"
    assert outputs(ws) == outputs(cold)


def test_a_param_change_recomputes_every_recording(ws: Path) -> None:
    run(ws)
    cfg = yaml.safe_load((ws / "k.yaml").read_text())
    cfg["derive"] = {"window": 11}
    (ws / "k.yaml").write_text(yaml.safe_dump(cfg))
    out = run(ws)
    assert "ingest:bimanual" in out and "skipped ingest:bimanual" in out
    assert done(out, "derive:bimanual") == "(8 computed, 0 reused)"


def test_pass_through_and_equal_outputs_share_their_bytes(ws: Path) -> None:
    run(ws)
    lock = yaml.safe_load((ws / "data/processed/locks/k.lock.yaml").read_text())["stages"]
    store = ws / "data/processed/objects"

    def entry(inst: str) -> Path:
        key = lock[inst]["key"]
        return store / key[:2] / key

    ingested = entry("ingest:bimanual") / "recordings.h5"
    passed = entry("calibrate:bimanual") / "recordings.h5"  # already in rad: passed through
    assert ingested.stat().st_ino == passed.stat().st_ino
    assert ingested.stat().st_nlink == 3  # ingest's, calibrate's and the shared blob


def test_per_recording_results_refer_to_the_output_instead_of_copying_it(ws: Path) -> None:
    """The arrays of a cached recording are those of the stage's recordings.h5: the entry holds a
    reference, re-pointed to each run's output; one whose output is gone is recomputed."""
    run(ws)
    items = ws / "data/processed/items"
    lock = yaml.safe_load((ws / "data/processed/locks/k.lock.yaml").read_text())["stages"]
    store = ws / "data/processed/objects"
    derived = store / lock["derive:bimanual"]["key"][:2] / lock["derive:bimanual"]["key"] / "recordings.h5"
    entries = sum(f.stat().st_size for f in items.rglob("*.pkl"))
    assert entries < derived.stat().st_size / 4, (entries, derived.stat().st_size)
    # every recording's output gone (what gc does to an output no lock file refers to): the
    # entries read as absent, the next run computes them all again, and gets the same outputs
    before = outputs(ws)
    for inst in ("ingest:bimanual", "calibrate:bimanual", "derive:bimanual"):
        key = lock[inst]["key"]
        shutil.rmtree(store / key[:2] / key)
    out = run(ws, "--force", "ingest")
    # the 8 motions; their annotations' results hold no arrays of the output, so are reused
    assert done(out, "ingest:bimanual") == "(8 computed, 8 reused)"
    assert done(out, "derive:bimanual") == "(8 computed, 0 reused)"
    assert outputs(ws) == before
    # and now they refer to the new outputs: a forced run reuses every one
    out = run(ws, "--force", "ingest", "--force", "derive")
    assert done(out, "ingest:bimanual") == "(0 computed, 16 reused)"
    assert done(out, "derive:bimanual") == "(0 computed, 8 reused)"


def test_a_stage_that_fails_after_its_map_keeps_the_results_whole(tmp_path: Path) -> None:
    """Without a committed output to refer to, a result keeps its own arrays (for the re-run)."""
    import numpy as np

    from synpipe.engine.context import ItemCache, StageContext

    cache = ItemCache(tmp_path / "items", salt="s")
    ctx = StageContext(instance="x", vars={}, inputs={}, raw_files={}, params={}, cosmetic={},
                       out=tmp_path, item_cache=cache)
    arrays = [np.arange(100.0) * i for i in range(3)]
    got, failures = ctx.map(lambda a: a * 2, arrays, keys=["a", "b", "c"], light=True)
    assert not failures
    ctx.flush_items()  # no output: inline
    for k, a in zip("abc", arrays, strict=True):
        hit, value = cache.get(cache.key(k))
        assert hit and np.array_equal(value, a * 2)


def _keys(ws: Path) -> dict[str, str]:
    lock = yaml.safe_load((ws / "data/processed/locks/k.lock.yaml").read_text())["stages"]
    return {k: v["key"] for k, v in lock.items()}


def test_gc_frees_what_no_lock_file_refers_to(ws: Path) -> None:
    run(ws)
    before, old_keys = outputs(ws), _keys(ws)
    # another window: the instances from derive on get new entries; the old ones are garbage
    cfg = yaml.safe_load((ws / "k.yaml").read_text())
    cfg["derive"] = {"window": 11}
    (ws / "k.yaml").write_text(yaml.safe_dump(cfg))
    run(ws)
    gone = sum(old_keys[k] != v for k, v in _keys(ws).items())
    assert gone >= 4  # derive, fit, evaluate, report at least
    dry = CliRunner().invoke(app, ["gc", "--dry-run", "-C", str(ws)])
    assert dry.exit_code == 0, dry.output
    m = re.match(r"would remove (\d+) cache entries, (\d+) per-recording result", dry.output)
    assert m is not None and int(m.group(1)) == gone and int(m.group(2)) == 8, dry.output  # derive's 8
    r = CliRunner().invoke(app, ["gc", "-C", str(ws)])
    assert r.exit_code == 0, r.output
    m = re.match(rf"removed {gone} cache entries, 8 per-recording result\(s\), \d+ shared file\(s\): "
                 r"freed ([\d.]+) MB", r.output)
    assert m is not None and float(m.group(1)) > 0, r.output
    # what is left is the current pipeline's, whole: nothing re-runs, nothing is corrupt
    out = run(ws)
    assert " started at " not in out and "corrupt" not in out, out
    again = CliRunner().invoke(app, ["gc", "-C", str(ws)])
    assert again.output.startswith("removed 0 cache entries, 0 per-recording result(s), 0 shared"), \
        again.output
    assert outputs(ws) != before  # (the window changed the results; gc changed nothing else)


def test_a_fit_that_needs_more_memory_than_the_machine_has_says_so_first() -> None:
    from types import SimpleNamespace

    from synpipe.errors import StageError
    from synpipe.stages._common import check_memory

    notes: list[str] = []
    ctx = SimpleNamespace(vars={"dataset": "kit", "model": "vae_pos"}, note=notes.append)
    check_memory(ctx, "vae training on 1,000 frames", 50_000_000, available=8_000_000_000)
    assert notes == ["vae training on 1,000 frames: about 50 MB of memory (8,000 MB available)"]
    with pytest.raises(StageError, match=r"^kit/vae_pos: expected about 20,000 MB of memory for vae "
                                         r"training on 1,000 frames, got 8,000 MB available"):
        check_memory(ctx, "vae training on 1,000 frames", 20_000_000_000, available=8_000_000_000)


def test_status_timeline_shows_where_and_when_each_instance_ran(ws: Path) -> None:
    empty = CliRunner().invoke(app, ["status", "--config", str(ws / "k.yaml"), "-C", str(ws), "--timeline"])
    assert "no stage has run in this workspace yet" in empty.output
    run(ws)
    r = CliRunner().invoke(app, ["status", "--config", str(ws / "k.yaml"), "-C", str(ws), "--timeline"])
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    assert "8 instance(s) ran" in lines[0]  # ingest ... evaluate, figures, report
    rows = [ln for ln in lines if ln.split()[0] in ("ingest:bimanual", "fit:bimanual/pca_pos", "report")]
    assert len(rows) == 3 and all("#" in ln and " pid " in ln for ln in rows), r.output
    assert re.search(r"instances at once on average$", lines[-1])
    # a re-run computes nothing: the timeline still shows the run that did
    run(ws)
    again = CliRunner().invoke(app, ["status", "--config", str(ws / "k.yaml"), "-C", str(ws), "--timeline"])
    assert again.output.splitlines()[0] == lines[0]


def test_a_torn_per_recording_entry_reads_as_absent(tmp_path: Path) -> None:
    """Entries are written without fsync: one a power cut left torn must be recomputed, not used."""
    from synpipe.engine.context import ItemCache

    cache = ItemCache(tmp_path / "items", salt="s")
    key = cache.key("rec-1")
    cache.put(key, {"values": list(range(100))})
    assert cache.get(key) == (True, {"values": list(range(100))})
    path = cache.path(key)
    whole = path.read_bytes()
    # a valid pickle of other data under the old digest: only the digest tells
    other = whole[:16] + pickle.dumps(({"values": [0]}, {}), protocol=pickle.HIGHEST_PROTOCOL)
    for torn in (whole[: len(whole) // 2], b"\0" * len(whole), other, b""):
        path.write_bytes(torn)
        assert cache.get(key) == (False, None)


def test_a_store_read_without_metadata_still_names_the_file_of_raw_counts(tmp_path: Path) -> None:
    """Fit and evaluate read arrays without the metadata; a recording still in counts must be
    refused naming its source file, as with the metadata."""
    import numpy as np

    from synpipe.errors import FormatError
    from synpipe.io.store import iter_recordings, write_recordings
    from synpipe.recording import Recording, Units

    rec = Recording(id="g1", joint_names=("a", "b"), time=np.arange(3) / 60.0,
                    values=np.ones((3, 2)), units=Units.COUNTS,
                    meta={"source_file": "/raw/g1.csv"})
    write_recordings(tmp_path / "r.h5", [rec])
    got = next(iter_recordings(tmp_path / "r.h5", meta=False))
    with pytest.raises(FormatError, match=r"^/raw/g1\.csv: expected calibrated values"):
        _ = got.measured
