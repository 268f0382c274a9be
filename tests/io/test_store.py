"""The recording store (``synpipe.io.store``): what goes in comes out, whole or one recording at
a time, and the per-recording cache's references into it hold."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

import synpipe.io.store as store
from synpipe.engine.context import ItemCache, array_key, index_arrays
from synpipe.errors import FormatError
from synpipe.io.store import (
    frame_counts,
    iter_recordings,
    read_meta,
    read_recordings,
    read_units,
    store_arrays,
    write_recordings,
)
from synpipe.recording import Recording, Units


def recordings() -> list[Recording]:
    rng = np.random.default_rng(3)
    out = []
    for i in range(7):
        n = 40 + 3 * i
        joints = ("a", "b", "c") if i != 4 else ("x", "y")  # one with another joint set
        meta: dict[str, object] = {"source_file": f"raw/r{i}.xml", "subject": f"s{i % 2}",
                                   "segments": [[0, 2], [2, n - 1]], "nothing": None}
        if i % 2 == 0:  # large numeric metadata: stored as arrays, of several dtypes and shapes
            meta["root_position_mm"] = rng.normal(size=(n, 3))
            meta["frame_numbers"] = np.arange(n * 8, dtype=np.int32)
        if i == 6:
            meta["segment_orientation"] = rng.normal(size=(n, 4, 4))
        out.append(Recording(
            id=f"r{i}", joint_names=joints, time=np.arange(n) / 100.0,
            values=rng.normal(size=(n, len(joints))),
            units=Units.COUNTS if i == 3 else Units.RAD,
            velocities=None if i == 1 else rng.normal(size=(n, len(joints))), meta=meta))
    return out


def same(a: Recording, b: Recording, meta: bool = True) -> None:
    assert (a.id, a.joint_names, a.units) == (b.id, b.joint_names, b.units)
    for x, y in ((a.time, b.time), (a.values, b.values)):
        assert x.dtype == y.dtype and np.array_equal(x, y)
    assert (a.velocities is None) == (b.velocities is None)
    if a.velocities is not None:
        assert np.array_equal(a.velocities, b.velocities)
    if meta:
        assert set(a.meta) == set(b.meta)
        for k, v in a.meta.items():
            if isinstance(v, np.ndarray) and v.size >= store.ARRAY_META_MIN:  # as an array
                assert b.meta[k].dtype == v.dtype and np.array_equal(b.meta[k], v)
            elif isinstance(v, np.ndarray):  # a small one as JSON
                assert b.meta[k] == v.tolist()
            else:
                assert b.meta[k] == v


def test_recordings_come_back_as_they_went_in_whole_in_part_and_in_any_order(tmp_path: Path) -> None:
    recs = recordings()
    assert write_recordings(tmp_path / "s.h5", recs) == 7
    back = read_recordings(tmp_path / "s.h5")
    assert [r.id for r in back] == [r.id for r in recs]
    for a, b in zip(recs, back, strict=True):
        same(a, b)
    # a subset, out of stored order and with gaps; each recording's arrays its own (not views)
    ids = ["r5", "r0", "r1", "r2", "r6"]
    part = read_recordings(tmp_path / "s.h5", ids)
    assert [r.id for r in part] == ids
    for b in part:
        same(next(r for r in recs if r.id == b.id), b)
        assert b.values.base is None and b.time.base is None
    # without metadata: arrays only, except a recording still in raw counts (r3)
    for b in iter_recordings(tmp_path / "s.h5", meta=False):
        same(next(r for r in recs if r.id == b.id), b, meta=False)
        assert (b.meta != {}) == (b.id == "r3")
    assert frame_counts(tmp_path / "s.h5") == {r.id: r.values.shape for r in recs}
    assert frame_counts(tmp_path / "s.h5", ["r4"]) == {"r4": (52, 2)}
    assert read_units(tmp_path / "s.h5") == {r.id: r.units for r in recs}
    metas = read_meta(tmp_path / "s.h5")
    assert metas["r1"] == {"source_file": "raw/r1.xml", "subject": "s1", "segments": [[0, 2], [2, 42]],
                           "nothing": None}
    assert "root_position_mm" not in metas["r0"]  # the arrays are not in the JSON part
    with pytest.raises(KeyError, match="r9"):
        read_recordings(tmp_path / "s.h5", ["r9"])
    write_recordings(tmp_path / "empty.h5", [])
    assert read_recordings(tmp_path / "empty.h5") == [] and frame_counts(tmp_path / "empty.h5") == {}


def test_equal_recordings_give_equal_bytes(tmp_path: Path) -> None:
    write_recordings(tmp_path / "a.h5", recordings())
    write_recordings(tmp_path / "b.h5", recordings())
    assert (tmp_path / "a.h5").read_bytes() == (tmp_path / "b.h5").read_bytes()


def test_runs_read_in_small_pieces_give_the_same_recordings(tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch) -> None:
    recs = recordings()
    write_recordings(tmp_path / "s.h5", recs)
    whole = read_recordings(tmp_path / "s.h5")
    monkeypatch.setattr(store, "_READ_BYTES", 1)  # one recording per read
    for a, b in zip(whole, read_recordings(tmp_path / "s.h5"), strict=True):
        same(a, b)


def test_a_store_of_another_version_or_no_store_is_refused_by_name(tmp_path: Path) -> None:
    with h5py.File(tmp_path / "old.h5", "w") as f:
        f.attrs["synpipe_store"] = 1
        f.create_group("recordings/r0")
    with pytest.raises(FormatError, match=rf"^{tmp_path}/old\.h5: expected synpipe store version 2, got 1$"):
        read_recordings(tmp_path / "old.h5")
    (tmp_path / "junk.h5").write_bytes(b"not hdf5")
    with pytest.raises(FormatError, match=r"junk\.h5: expected a synpipe HDF5 store, got unreadable file"):
        read_units(tmp_path / "junk.h5")


def test_the_arrays_reported_while_writing_are_the_rows_the_store_holds(tmp_path: Path) -> None:
    """``on_array``'s names (what the per-recording cache refers to) and :func:`store_arrays`
    name the same rows, and those rows hold the arrays reported."""
    recs = recordings()
    reported: list[tuple[str, np.ndarray]] = []
    write_recordings(tmp_path / "s.h5", recs,
                     on_array=lambda where, arr: reported.append((where, arr.copy())))
    with h5py.File(tmp_path / "s.h5", "r") as f:
        listed = list(store_arrays(tmp_path / "s.h5", f))
    assert {w: array_key(a) for w, a in listed} == {w: array_key(a) for w, a in reported}
    big_meta = [v for r in recs for v in r.meta.values()
                if isinstance(v, np.ndarray) and v.size >= store.ARRAY_META_MIN]
    n_arrays = sum(3 - (r.velocities is None) for r in recs) + len(big_meta)
    assert len(reported) == n_arrays


def test_a_cached_item_refers_to_the_store_s_rows_and_goes_stale_with_them(tmp_path: Path) -> None:
    """No bytes twice: an item's arrays that the stage's store holds are pickled as references to
    their rows; once the store holds other bytes there, the item reads as absent."""
    recs = recordings()
    root = tmp_path / "processed"
    (root / "objects").mkdir(parents=True)
    write_recordings(root / "objects" / "s.h5", recs)
    arrays = [a for r in recs for a in (r.time, r.values, r.velocities, *r.meta.values())
              if isinstance(a, np.ndarray)]
    index = index_arrays(root, ["objects/s.h5"], {(a.dtype.str, a.shape) for a in arrays})
    assert index and all(where.startswith("data/") and where.endswith("]") for _, where in index.values())
    cache = ItemCache(root / "items", salt="s")
    key = cache.key("r2")
    cache.put(key, recs[2], arrays=index)
    big = sum(a.nbytes for a in (recs[2].values, recs[2].velocities, recs[2].meta["root_position_mm"]))
    assert cache.path(key).stat().st_size < big / 2  # references, not the bytes
    hit, value = cache.get(key)
    cache.close()
    assert hit
    same(recs[2], value)
    # the same rows now hold other values: stale, recomputed rather than trusted
    changed = [r.replace(values=r.values + 1.0) for r in recs]
    write_recordings(root / "objects" / "s.h5", changed)
    assert cache.get(key) == (False, None)
    cache.close()
