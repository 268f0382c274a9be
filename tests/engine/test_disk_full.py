"""A full disk and a read-only workspace: one ``error:`` line, exit 1, nothing half-written.

Seen on main: a full disk gave SIGSEGV inside h5py during ingest (HDF5's metadata cache
fails to flush, h5py reports errors from destructors, then ``H5Fclose`` crashes) or a
traceback from the lock-file write, never an ``error:`` line.

The workspace is a small tmpfs (``mount -t tmpfs``), so these tests need the right to mount
(root, no container without CAP_SYS_ADMIN); they skip where it is missing.
"""

from __future__ import annotations

import errno
import os
import re
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
from small_runs import eight_recordings, leftovers, outputs, start_k

BIG = "64m"


def _mount(point: Path, options: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(point)],
                          capture_output=True, text=True)


def _resize(point: Path, size: str) -> None:
    r = _mount(point, f"remount,size={size}")
    assert r.returncode == 0, r.stderr


def _wipe(point: Path) -> None:
    _resize(point, BIG)
    for p in point.iterdir():
        shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()


@pytest.fixture(scope="module")
def disk(tmp_path_factory: pytest.TempPathFactory, small_demo_corpus: Path) -> Iterator[
        tuple[Path, Path, dict[str, bytes], dict[str, int]]]:
    """(workspace on a tmpfs, config outside it, outputs and object sizes of a clean run)."""
    if not hasattr(os, "geteuid") or os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root and mount(8) (not allowed here)")
    outside = tmp_path_factory.mktemp("disk_full")
    config = eight_recordings(outside, small_demo_corpus, raw=outside / "raw")
    point = outside / "ws"
    point.mkdir()
    r = _mount(point, f"size={BIG}")
    if r.returncode != 0:
        pytest.skip(f"mounting a tmpfs is not allowed here: {r.stderr.strip()}")
    try:
        clean = start_k(point, config=config)
        out, _ = clean.communicate(timeout=300)
        assert clean.returncode == 0, out
        sizes = {"processed": _used(point / "data/processed"), "reports": _used(point / "reports")}
        yield point, config, outputs(point), sizes
    finally:
        subprocess.run(["umount", "-l", str(point)], capture_output=True)


def _used(folder: Path) -> int:
    """Bytes the files under ``folder`` take on the tmpfs (whole pages; a file with several names,
    hard links of the cache's shared blobs, counted once)."""
    inodes = {p.stat().st_ino: p.stat().st_blocks * 512 for p in folder.rglob("*") if p.is_file()}
    return sum(inodes.values())


def _fill(point: Path, leave: int) -> None:
    """Fill the file system at ``point`` up to ``leave`` free bytes."""
    st = os.statvfs(point)
    free = st.f_bavail * st.f_frsize - leave
    with open(point / "filler", "wb") as fh:
        try:
            while free > 0:
                n = fh.write(b"\0" * min(free, 1 << 20))
                free -= n
            fh.flush()
        except OSError as exc:
            assert exc.errno == errno.ENOSPC


def _check_failure(point: Path, config: Path, what: str) -> str:
    run = start_k(point, config=config)
    out, _ = run.communicate(timeout=300)
    assert run.returncode == 1, f"exit {run.returncode}\n{out}"
    assert "Traceback" not in out and "Segmentation" not in out, out
    errors = [ln for ln in out.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1, out
    m = re.fullmatch(r"error: (/\S+): " + what, errors[0])
    assert m is not None, errors[0]
    assert m.group(1).startswith(str(point)), errors[0]
    return m.group(1)


def _check_recovery(point: Path, config: Path, ref: dict[str, bytes]) -> None:
    """With space again, the next run serves nothing half-written: its outputs are those of
    an undisturbed run, and it leaves nothing behind."""
    (point / "filler").unlink(missing_ok=True)
    _resize(point, BIG)
    again = start_k(point, config=config)
    out, _ = again.communicate(timeout=300)
    assert again.returncode == 0, out
    assert "corrupt" not in out, out
    assert outputs(point) == ref
    assert leftovers(point) == []


@pytest.mark.slow
@pytest.mark.parametrize("where", ["lock file", "ingest", "later stages", "publish"])
def test_full_disk_is_one_error_line_and_nothing_half_written(
        disk: tuple[Path, Path, dict[str, bytes], dict[str, int]], where: str) -> None:
    point, config, ref, sizes = disk
    _wipe(point)
    if where == "lock file":  # not a byte free: the first write is the lock file's line
        (point / "data/processed").mkdir(parents=True)
        _fill(point, 0)
    elif where == "ingest":  # room for the lock file and the memo, not the recordings
        _fill(point, 64 << 10)
    elif where == "later stages":  # ingest fits, derive or a later stage does not
        _fill(point, sizes["processed"] // 3)
    else:  # the whole cache fits, the published copy of the report does not
        _fill(point, sizes["processed"] + sizes["reports"] // 2)
    _check_failure(point, config, "no space left on device")
    if where == "lock file":  # it wrote nothing: there is nothing to recover from
        assert leftovers(point) == []
    else:
        _check_recovery(point, config, ref)


@pytest.mark.slow
def test_read_only_workspace_is_one_error_line(
        disk: tuple[Path, Path, dict[str, bytes], dict[str, int]]) -> None:
    point, config, ref, _ = disk
    _wipe(point)
    _resize(point, f"{BIG},ro")
    try:
        path = _check_failure(point, config, "read-only file system")
    finally:
        _resize(point, f"{BIG},rw")
    assert path == str(point / "data")  # the first folder it had to make
    assert list(point.iterdir()) == []


def _direct_h5_writers() -> list[str]:
    """``h5py.File(..., "w" | "a" | "x")`` calls outside :func:`synpipe.io.store.create_h5`."""
    pkg = Path(__file__).resolve().parents[2] / "synpipe"
    found = []
    for src in sorted(pkg.rglob("*.py")):
        for i, line in enumerate(src.read_text().splitlines(), 1):
            code = line.split("#")[0].replace("``h5py.File(", "")  # not in comments, docs
            if re.search(r"h5py\.File\([^)]*[\"'](w|a|x|w-|r\+)[\"']", code) \
                    and 'driver="core"' not in code and "h5py.File(buf," not in code:  # create_h5
                found.append(f"{src.relative_to(pkg.parent)}:{i}")
    return found


def test_every_hdf5_file_is_written_through_create_h5() -> None:
    # HDF5 crashes (SIGSEGV in H5Fclose) when a write fails; create_h5 builds the file in
    # memory and writes it with one plain write, which fails cleanly
    assert _direct_h5_writers() == []


def _write(path: Path, n: int = 3) -> None:
    import numpy as np

    from synpipe.io.store import write_recordings
    from synpipe.recording import Recording

    recs = [Recording(f"r{i}", ("a", "b"), np.arange(50) / 100.0, np.full((50, 2), 0.1 * i),
                      meta={"root": np.arange(60.0)}) for i in range(n)]
    write_recordings(path, recs)


def test_create_h5_round_trip_and_equal_bytes(tmp_path: Path) -> None:
    from synpipe.io.store import read_recordings

    _write(tmp_path / "a.h5")
    _write(tmp_path / "b.h5")
    assert (tmp_path / "a.h5").read_bytes() == (tmp_path / "b.h5").read_bytes()
    recs = read_recordings(tmp_path / "a.h5")
    assert [r.id for r in recs] == ["r0", "r1", "r2"] and recs[2].values[0, 0] == pytest.approx(0.2)
    assert list(recs[0].meta["root"]) == list(range(60))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.h5", "b.h5"]  # no temporary left


def test_create_h5_writes_nothing_when_the_block_fails(tmp_path: Path) -> None:
    from synpipe.io.store import create_h5

    with pytest.raises(ValueError, match="half"):
        with create_h5(tmp_path / "x.h5") as f:
            f.create_dataset("a", data=[1.0, 2.0])
            raise ValueError("half-way")
    assert list(tmp_path.iterdir()) == []


def test_a_failed_write_is_an_oserror_naming_the_file(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    import synpipe.fsutil

    def full(fd: int) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")  # as write() and fsync() do: no name

    monkeypatch.setattr(synpipe.fsutil.os, "fsync", full)
    with pytest.raises(OSError) as exc:
        _write(tmp_path / "x.h5")
    assert (exc.value.errno, exc.value.filename) == (errno.ENOSPC, str(tmp_path / "x.h5"))
    assert list(tmp_path.iterdir()) == []
