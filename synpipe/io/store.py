"""Processed recordings on disk: one HDF5 file per stage output.

HDF5 rather than Parquet: a recording is a few dense float arrays whose shapes differ
between recordings, which HDF5 stores natively (one group per recording, partial
reads, no per-value overhead), while Parquet wants one long table.  Parquet is used
for the metrics tables, where long format is the point.

Layout: ``/recordings/<id>/{time, values, velocities?}`` with attributes
``joint_names`` and ``units``, the metadata as JSON bytes in a ``meta`` dataset and
its large numeric arrays (root trajectories) as datasets under ``meta_arrays/``; ``/`` carries
``synpipe_store = 1``.  Files are written without HDF5 time stamps, so equal content
gives equal bytes and therefore equal cache keys downstream.

Every HDF5 file synpipe writes is built in memory (:func:`create_h5`) and written to disk
in one piece: HDF5 does not survive a failed write (on a full disk its metadata cache fails
to flush, h5py reports errors from destructors, ``H5Fclose`` raises a RuntimeError and the
process dies of SIGSEGV on its way out), while a plain write of the finished bytes fails
with a clean ``OSError``.
"""

from __future__ import annotations

import contextlib
import io
import json
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from synpipe.errors import FormatError
from synpipe.fsutil import atomic_write
from synpipe.recording import Recording, Units

STORE_VERSION = 1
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
    """Write recordings to a new HDF5 file; returns how many were written.

    ``on_array(dataset_path, array)`` is called for each numeric dataset as it is written
    (:meth:`synpipe.engine.context.StageContext.array_sink`: the per-recording cache then refers
    to these arrays without reading the file back).
    """
    n = 0

    def put(g: Any, name: str, arr: np.ndarray) -> None:
        g.create_dataset(name, data=arr, track_times=False)
        if on_array is not None:
            on_array(f"{g.name.lstrip('/')}/{name}", arr)

    with create_h5(path, track_order=True) as f:
        f.attrs["synpipe_store"] = STORE_VERSION
        grp = f.create_group("recordings", track_order=True)
        for rec in recordings:
            g = grp.create_group(rec.id)
            put(g, "time", np.asarray(rec.time, dtype=np.float64))
            put(g, "values", np.asarray(rec.values, dtype=np.float64))
            if rec.velocities is not None:
                put(g, "velocities", np.asarray(rec.velocities, dtype=np.float64))
            g.attrs["joint_names"] = json.dumps(list(rec.joint_names))
            g.attrs["units"] = rec.units.value
            # numeric arrays in the metadata (a root trajectory) as datasets: parsing
            # them back from JSON costs more than the joint angles themselves
            plain, arrays = _split_meta(rec.meta)
            for k, arr in arrays.items():
                put(g, f"meta_arrays/{k}", np.asarray(arr))
            # a dataset, not an attribute: attributes are limited to 64 kB
            meta = json.dumps(plain, sort_keys=True).encode()
            g.create_dataset("meta", data=np.frombuffer(meta, dtype=np.uint8), track_times=False)
            n += 1
    return n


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


def _join_meta(g: h5py.Group) -> dict[str, Any]:
    meta: dict[str, Any] = json.loads(g["meta"][()].tobytes())
    if "meta_arrays" in g:
        for k, ds in g["meta_arrays"].items():
            meta[k] = ds[()]
    return meta


def read_recordings(path: Path, ids: Iterable[str] | None = None) -> list[Recording]:
    """Read all (or the named) recordings of a store file, in stored order."""
    return list(iter_recordings(path, ids))


def frame_counts(path: Path, ids: Iterable[str] | None = None) -> dict[str, tuple[int, int]]:
    """(n_frames, n_joints) of every (or the named) recording, from the shapes alone."""
    with h5py.File(path, "r") as f:
        grp = f["recordings"]
        names = list(grp.keys()) if ids is None else list(ids)
        return {n: tuple(int(x) for x in grp[n]["values"].shape) for n in names}  # type: ignore[misc]


def iter_recordings(path: Path, ids: Iterable[str] | None = None, *,
                    meta: bool = True) -> Iterator[Recording]:
    """The recordings of a store file one at a time (memory of one recording), in stored order.

    ``meta=False`` leaves the metadata out (``Recording.meta`` is empty): for work on the
    arrays alone (PCA moments, coefficients), where decoding it was a third of the read.  A
    recording still in raw counts keeps it: ``Recording.measured`` then refuses it naming its
    source file.
    """
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise FormatError(f"{path}: expected a synpipe HDF5 store, got unreadable file ({exc})") \
            from None
    with f:
        if f.attrs.get("synpipe_store") != STORE_VERSION:
            raise FormatError(f"{path}: expected synpipe store version {STORE_VERSION}, "
                              f"got {f.attrs.get('synpipe_store')}")
        grp = f["recordings"]
        names = list(grp.keys()) if ids is None else list(ids)
        for name in names:
            g = grp[name]
            vel = g["velocities"][()] if "velocities" in g else None
            units = Units(g.attrs["units"])
            yield Recording(
                id=name,
                joint_names=tuple(json.loads(g.attrs["joint_names"])),
                time=g["time"][()],
                values=g["values"][()],
                units=units,
                velocities=vel,
                meta=_join_meta(g) if meta or units is Units.COUNTS else {},
            )


def read_units(path: Path) -> dict[str, Units]:
    """Units of every recording of a store, without reading the arrays."""
    with h5py.File(path, "r") as f:
        return {k: Units(g.attrs["units"]) for k, g in f["recordings"].items()}


def read_meta(path: Path) -> dict[str, dict[str, Any]]:
    """id -> metadata of every recording of a store, without reading the arrays."""
    with h5py.File(path, "r") as f:
        return {k: json.loads(g["meta"][()].tobytes()) for k, g in f["recordings"].items()}
