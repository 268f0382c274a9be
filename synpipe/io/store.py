"""Processed recordings on disk: one HDF5 file per stage output.

HDF5 rather than Parquet: a recording is a few dense float arrays whose lengths differ
between recordings, which HDF5 stores natively (n-dimensional datasets, partial reads, no
per-value overhead), while Parquet wants one long table.  Parquet is used for the metrics
tables, where long format is the point.

Layout (version 2): each kind of array is one dataset for all the recordings, their rows
one after another: ``/data/<k>`` for every (field, dtype, shape after the first axis), fields
``time``, ``values``, ``velocities`` and the large numeric arrays of the metadata (root
trajectories, segment orientations) as ``meta:<key>``.  ``/index`` (JSON bytes) lists the blocks
and, per recording in stored order, its id, units, joint set and the rows of each of its fields;
``/meta`` the rest of each recording's metadata, one JSON text after another (the index
holds each one's bytes).  ``/`` carries ``synpipe_store = 2``.  Files are written without HDF5
time stamps, so equal content gives equal bytes and therefore equal cache keys downstream.

Why not one group per recording (version 1): h5py costs about 0.2 ms per dataset created or
read, so reading a store of the 588 recordings of the full bimanual corpus (5 arrays and the
metadata each) took 1222 ms, against 72 ms as blocks (``bench/executor.py``,
``docs/dask.md``), and every recording passes through four such stores on its way to a PCA
fit.  One recording is still read without the rest: the index, then a slice of each of its
blocks (a hyperslab read of the contiguous dataset).

Every HDF5 file synpipe writes is built in memory (:func:`create_h5`) and written to disk
in one piece: HDF5 does not survive a failed write (on a full disk its metadata cache fails
to flush, h5py reports errors from destructors, ``H5Fclose`` raises a RuntimeError and the
process dies of SIGSEGV on its way out), while a plain write of the finished bytes fails
with a clean ``OSError``.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import io
import json
import os
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from synpipe.errors import FormatError
from synpipe.fsutil import atomic_write
from synpipe.recording import Recording, Units

STORE_VERSION = 2
ARRAY_META_MIN = 32  # numeric metadata with at least this many values is stored as an array


@contextlib.contextmanager
def create_h5(path: Path | str, **kwargs: Any) -> Iterator[h5py.File]:
    """A new HDF5 file at ``path``, written when the block ends without an exception.

    Use it instead of ``h5py.File(path, "w")`` for every file synpipe writes.  HDF5 writes
    into an in-memory buffer (h5py's file-object driver on a ``BytesIO``) and the finished
    file goes to disk in one :func:`synpipe.fsutil.atomic_write`: a full disk or an
    unwritable folder is then a clean ``OSError`` naming ``path`` (HDF5 itself crashes when
    one of its writes fails), and nothing is left at ``path`` unless the file is complete.
    Equal content gives equal bytes, as before (they differ from a file HDF5 writes to
    disk itself: its drivers lay out the end of the file differently).

    Memory: the file once (and the buffer's growth slack, measured 1.3x the file size), on
    top of the arrays being written; HDF5's core driver would need twice that (its image
    is copied out).  That is fine for the per-dataset files written today and for the
    per-recording files planned for distributed runs; a file bigger than memory would need
    a disk-backed writer with its space reserved up front instead.
    """
    buf = io.BytesIO()
    f = h5py.File(buf, "w", **kwargs)
    try:
        yield f
    finally:
        f.close()
    atomic_write(path, [buf.getbuffer()])


def write_recordings(path: Path, recordings: Iterable[Recording],
                     on_array: Callable[[str, np.ndarray], None] | None = None) -> int:
    """Write recordings to a new HDF5 store (the module's layout); returns how many were written.

    ``on_array(where, array)`` is called for each numeric array as it is written, ``where``
    naming its rows, ``data/<k>[start:stop]``
    (:meth:`synpipe.engine.context.StageContext.array_sink`: the per-recording cache then refers
    to these arrays without reading the file back).
    """
    recs = list(recordings)
    blocks: dict[tuple[str, str, tuple[int, ...]], int] = {}  # (field, dtype, tail) -> block
    rows: list[int] = []  # rows of each block so far
    # per recording: (its field's block, start row, stop row, array) of each field
    layout: list[list[tuple[int, int, int, np.ndarray]]] = []
    joint_sets: dict[tuple[str, ...], int] = {}
    entries: list[dict[str, Any]] = []
    metas: list[bytes] = []
    meta_at = 0
    for rec in recs:
        plain, arrays = _split_meta(rec.meta)
        named = [("time", np.asarray(rec.time, dtype=np.float64)),
                 ("values", np.asarray(rec.values, dtype=np.float64))]
        if rec.velocities is not None:
            named.append(("velocities", np.asarray(rec.velocities, dtype=np.float64)))
        # numeric arrays in the metadata (a root trajectory) as arrays: parsing them back from
        # JSON costs more than the joint angles themselves
        named += [(f"meta:{k}", np.asarray(arr)) for k, arr in arrays.items()]
        mine = []
        for field, arr in named:
            key = (field, arr.dtype.str, tuple(int(n) for n in arr.shape[1:]))
            b = blocks.setdefault(key, len(blocks))
            if b == len(rows):
                rows.append(0)
            mine.append((b, rows[b], rows[b] + arr.shape[0], arr))
            rows[b] += arr.shape[0]
        layout.append(mine)
        js = joint_sets.setdefault(tuple(rec.joint_names), len(joint_sets))
        metas.append(json.dumps(plain, sort_keys=True).encode())
        entries.append({"id": rec.id, "units": rec.units.value, "joints": js,
                        "arrays": {f: [b, a, e] for (f, _), (b, a, e, _) in zip(named, mine, strict=True)},
                        "meta": [meta_at, meta_at + len(metas[-1])]})
        meta_at += len(metas[-1])
    index = {"blocks": [{"field": f, "dtype": d, "tail": list(t)} for f, d, t in blocks],
             "joint_sets": [list(j) for j in joint_sets], "recordings": entries}
    with create_h5(path) as f:
        f.attrs["synpipe_store"] = STORE_VERSION
        data = f.create_group("data")
        # each block in one write: h5py costs as much per slice written as per dataset created
        parts: list[list[np.ndarray]] = [[] for _ in blocks]
        for mine in layout:
            for b, a, e, arr in mine:
                parts[b].append(arr)
                if on_array is not None:
                    on_array(f"data/{b}[{a}:{e}]", arr)
        for (_, dt, tail), b in blocks.items():
            block = np.concatenate(parts[b]) if parts[b] else np.empty((0, *tail), dtype=np.dtype(dt))
            parts[b] = []
            data.create_dataset(str(b), data=block.astype(np.dtype(dt), copy=False), track_times=False)
        # datasets, not attributes: attributes are limited to 64 kB
        f.create_dataset("index", data=np.frombuffer(json.dumps(index, sort_keys=True).encode(),
                                                     dtype=np.uint8), track_times=False)
        f.create_dataset("meta", data=np.frombuffer(b"".join(metas), dtype=np.uint8), track_times=False)
    return len(recs)


def _split_meta(meta: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    plain: dict[str, Any] = {}
    arrays: dict[str, np.ndarray] = {}
    for k, v in meta.items():
        if isinstance(v, np.ndarray) or (isinstance(v, list) and len(v) >= ARRAY_META_MIN):
            arr = np.asarray(v)
            if arr.dtype.kind in "fiu" and arr.ndim >= 1 and arr.size >= ARRAY_META_MIN:
                arrays[k] = arr
                continue
            if isinstance(v, np.ndarray):
                v = v.tolist()
        plain[k] = v
    return plain, arrays


@dataclasses.dataclass(frozen=True)
class _Index:
    """A store's ``/index``, decoded: per recording id, its entry; and the blocks' fields."""

    entries: dict[str, dict[str, Any]]
    order: list[str]
    joint_sets: list[tuple[str, ...]]
    row_bytes: dict[str, int]  # block dataset -> bytes per row


#: decoded indexes by (path, inode, size, mtime): a per-recording task opens the store once
#: per recording (the fit's moments), and decoding a 588-recording index each time would cost
#: more than the read.  Stores are written once and never changed in place.
_INDEXES: collections.OrderedDict[tuple[str, int, int, int], _Index] = collections.OrderedDict()
_INDEXES_MAX = 16


def _index(path: Path, f: h5py.File) -> _Index:
    try:
        st = os.stat(path)
        key: tuple[str, int, int, int] | None = (str(path), st.st_ino, st.st_size, st.st_mtime_ns)
    except (OSError, TypeError):
        key = None
    if key is not None and key in _INDEXES:
        _INDEXES.move_to_end(key)
        return _INDEXES[key]
    value = _decode_index(f)
    if key is not None:
        _INDEXES[key] = value
        while len(_INDEXES) > _INDEXES_MAX:
            _INDEXES.popitem(last=False)
    return value


def _decode_index(f: h5py.File) -> _Index:
    doc = json.loads(f["index"][()].tobytes())
    fields = [b["field"] for b in doc["blocks"]]
    entries = {}
    for e in doc["recordings"]:
        e["fields"] = {fields[b]: (f"data/{b}", a, z) for b, a, z in e["arrays"].values()}
        entries[e["id"]] = e
    row_bytes = {f"data/{b}": np.dtype(blk["dtype"]).itemsize * int(np.prod(blk["tail"], dtype=np.int64))
                 for b, blk in enumerate(doc["blocks"])}
    return _Index(entries, [e["id"] for e in doc["recordings"]], [tuple(j) for j in doc["joint_sets"]],
                  row_bytes)


@contextlib.contextmanager
def _open_store(path: Path) -> Iterator[tuple[h5py.File, _Index]]:
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise FormatError(f"{path}: expected a synpipe HDF5 store, got unreadable file ({exc})") \
            from None
    with f:
        if f.attrs.get("synpipe_store") != STORE_VERSION:
            raise FormatError(f"{path}: expected synpipe store version {STORE_VERSION}, "
                              f"got {f.attrs.get('synpipe_store')}")
        yield f, _index(path, f)


def _names(index: _Index, ids: Iterable[str] | None, path: Path) -> list[str]:
    names = index.order if ids is None else list(ids)
    for n in names:
        if n not in index.entries:
            raise KeyError(f"{path}: no recording {n!r}")
    return names


#: :func:`iter_recordings` reads neighbouring recordings' rows in one read per block, up to this
#: many bytes at a time (h5py costs ~0.1 ms per read, as much as a recording's arrays take)
_READ_BYTES = 32 << 20


def _read_arrays(f: h5py.File, index: _Index, names: list[str], meta: Callable[[str], bool]
                 ) -> Iterator[tuple[str, dict[str, np.ndarray]]]:
    """Each named recording's arrays by field, in the order of ``names``, and its metadata's
    JSON bytes as field ``meta`` where ``meta(name)``: runs of recordings stored one after another
    are read together (one read per block, at most :data:`_READ_BYTES`), and each recording's
    rows copied out of them."""
    position = {n: i for i, n in enumerate(index.order)}
    i = 0
    while i < len(names):
        run = [names[i]]
        size = _nbytes(index, index.entries[names[i]])
        while (i + len(run) < len(names) and position[names[i + len(run)]] == position[run[-1]] + 1
               and size < _READ_BYTES):
            run.append(names[i + len(run)])
            size += _nbytes(index, index.entries[run[-1]])
        i += len(run)
        wanted = {n: {**index.entries[n]["fields"], **({"meta": ("meta", *index.entries[n]["meta"])}
                                                        if meta(n) else {})} for n in run}
        spans: dict[str, tuple[int, int]] = {}  # block -> rows of the run
        for fields in wanted.values():
            for ds, a, z in fields.values():
                lo, hi = spans.get(ds, (a, z))
                spans[ds] = (min(lo, a), max(hi, z))
        got = {ds: f[ds][lo:hi] for ds, (lo, hi) in spans.items()}
        for n in run:
            yield n, {field: got[ds][a - spans[ds][0]:z - spans[ds][0]].copy()
                      for field, (ds, a, z) in wanted[n].items()}


def _nbytes(index: _Index, entry: dict[str, Any]) -> int:
    return sum((z - a) * index.row_bytes[ds] for ds, a, z in entry["fields"].values())


def read_recordings(path: Path, ids: Iterable[str] | None = None) -> list[Recording]:
    """Read all (or the named) recordings of a store file, in stored order."""
    return list(iter_recordings(path, ids))


def frame_counts(path: Path, ids: Iterable[str] | None = None) -> dict[str, tuple[int, int]]:
    """(n_frames, n_joints) of every (or the named) recording, from the index alone."""
    with _open_store(path) as (_, index):
        out = {}
        for n in _names(index, ids, path):
            e = index.entries[n]
            _, a, z = e["fields"]["values"]
            out[n] = (z - a, len(index.joint_sets[e["joints"]]))
        return out


def iter_recordings(path: Path, ids: Iterable[str] | None = None, *,
                    meta: bool = True) -> Iterator[Recording]:
    """The recordings of a store file one at a time, in stored order (or in the order of
    ``ids``); memory of a few MB of them at a time whatever the store's size (neighbours are
    read together, :data:`_READ_BYTES`).

    ``meta=False`` leaves the metadata out (``Recording.meta`` is empty): for work on the
    arrays alone (PCA moments, coefficients), where decoding it was a third of the read.  A
    recording still in raw counts keeps it: ``Recording.measured`` then refuses it naming its
    source file.
    """
    with _open_store(path) as (f, index):
        def with_meta(name: str) -> bool:
            return meta or index.entries[name]["units"] == Units.COUNTS.value

        for name, arrays in _read_arrays(f, index, _names(index, ids, path), with_meta):
            e = index.entries[name]
            units = Units(e["units"])
            rec_meta: dict[str, Any] = {}
            if "meta" in arrays:
                rec_meta = json.loads(arrays.pop("meta").tobytes())
                rec_meta.update({k[5:]: v for k, v in arrays.items() if k.startswith("meta:")})
            yield Recording(
                id=name,
                joint_names=index.joint_sets[e["joints"]],
                time=arrays["time"],
                values=arrays["values"],
                units=units,
                velocities=arrays.get("velocities"),
                meta=rec_meta,
            )


def store_arrays(path: Path, f: h5py.File) -> Iterator[tuple[str, np.ndarray]]:
    """(``data/<k>[start:stop]``, array) of every recording's arrays in the open file ``f`` if it is
    a recording store (nothing otherwise): what :func:`write_recordings` reports to ``on_array``."""
    if f.attrs.get("synpipe_store") != STORE_VERSION or "index" not in f:
        return
    index = _index(path, f)
    for name, arrays in _read_arrays(f, index, index.order, lambda _: False):
        for field, (ds, a, z) in index.entries[name]["fields"].items():
            yield f"{ds}[{a}:{z}]", arrays[field]


def read_units(path: Path) -> dict[str, Units]:
    """Units of every recording of a store, without reading the arrays."""
    with _open_store(path) as (_, index):
        return {n: Units(index.entries[n]["units"]) for n in index.order}


def read_meta(path: Path) -> dict[str, dict[str, Any]]:
    """id -> metadata of every recording of a store (its JSON part), without reading the arrays."""
    with _open_store(path) as (f, index):
        blob = f["meta"][()]
        return {n: json.loads(blob[slice(*index.entries[n]["meta"])].tobytes()) for n in index.order}
