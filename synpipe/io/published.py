"""The report's data files: ``reports/<name>/data/<dataset>.h5`` (:func:`write_published`).

The pipeline's own stores (:mod:`synpipe.io.store`) are cache entries, named by hash, with the
metadata as JSON bytes.  This file is for people and other tools: one per dataset, every value a
plain HDF5 dataset or attribute (strings as variable-length UTF-8, numbers as numbers, lists of
strings as string arrays), so that MATLAB's ``h5read`` / ``h5readatt``, h5py and anything on
top of them read it without decoding anything.  Layout (``docs/exports.md``):

``/``
    attributes ``format`` (:data:`PUBLISHED_FORMAT`), ``dataset``, ``run`` (the pipeline's name),
    ``units`` (of the joint values), ``n_recordings``.
``/recordings/<id>/``
    the processed trajectory (after ``derive``): ``time`` (n_frames,) in s, ``q`` (n_frames,
    n_joints) in ``units``, ``qd`` (same shape, ``units``/s) where velocities were derived; each
    dataset has a ``units`` attribute.  The group's attributes: ``joint_names``, ``units``,
    ``split`` (train / val / test, or "" when the split left it out), and the recording's
    metadata, one attribute per key (nested keys joined by ``.``); numeric metadata of
    :data:`ARRAY_META_MIN` or more values (a root trajectory) is a dataset under ``meta/``.
``/synergies/<model>/``
    the synergy coefficients of one linear model: a dataset ``<id>`` per recording, shape
    (n_frames, n_synergies) on the recording's ``time`` (``per = "frame"``), or (1, n_synergies)
    for a whole motion (``per = "recording"``, MFPCA scores).  Attributes ``kind``,
    ``n_synergies``, ``per``, ``model_file`` (the MAT-file beside, relative to the report).
``/generated/<model>/<id>/``
    the motions the model generated: ``time``, ``q`` (and ``qd``), attributes as for recordings.

A value of ``None`` in the metadata is left out (HDF5 has no null); a bool is an int8 0 / 1.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from synpipe.errors import FormatError
from synpipe.io.store import ARRAY_META_MIN, create_h5
from synpipe.recording import Recording, Units

PUBLISHED_FORMAT = "synpipe-data/1"
_STR = h5py.string_dtype("utf-8")
_ATTR_MAX = 32_000  # bytes; HDF5 keeps attributes in the object header (64 kB in all)


def _strings(values: Sequence[Any]) -> np.ndarray:
    return np.array([str(v) for v in values], dtype=_STR)


def flat_meta(meta: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    """``(key, value)`` pairs of ``meta`` as HDF5 can hold them: nested mappings joined by ``.``
    (``a.b``), a list of mappings by index (``a.0.b``), ``None`` left out, every value a ``str``,
    a number or a numeric / string array."""
    for k, v in meta.items():
        key = f"{prefix}{k}"
        if v is None:
            continue
        if isinstance(v, Mapping):
            yield from flat_meta(v, f"{key}.")
        elif isinstance(v, (bool, np.bool_)):
            yield key, np.int8(bool(v))
        elif isinstance(v, str):
            yield key, v
        elif isinstance(v, (list, tuple)) and v and all(isinstance(x, str) for x in v):
            yield key, _strings(v)
        elif isinstance(v, (list, tuple)) and not _numeric(v):
            # mixed or ragged: element by element
            yield from flat_meta({str(i): x for i, x in enumerate(v)}, f"{key}.")
        else:
            arr = np.asarray(v)
            if arr.dtype.kind == "b":
                arr = arr.astype(np.int8)
            if arr.dtype.kind in "iuf":
                yield key, arr if arr.ndim else arr[()]
            elif arr.dtype.kind in "US":
                yield key, _strings(arr.ravel().tolist()) if arr.ndim else str(arr)
            else:
                raise FormatError(f"metadata {key!r}: expected numbers or strings, got {type(v).__name__}")


def _numeric(v: Sequence[Any]) -> bool:
    """Whether a (nested) list is a rectangular array of numbers."""
    try:
        return np.asarray(v).dtype.kind in "biuf"
    except ValueError:  # ragged
        return False


def _write_meta(g: h5py.Group, meta: Mapping[str, Any]) -> None:
    for key, v in flat_meta(meta):
        arr = np.asarray(v)
        big = (arr.dtype.kind in "iuf" and arr.size >= ARRAY_META_MIN) or \
            (arr.dtype == object and sum(len(str(x)) for x in arr.ravel()) > _ATTR_MAX) or \
            (isinstance(v, str) and len(v.encode()) > _ATTR_MAX)
        if big:  # too large for an attribute: a dataset
            g.create_dataset(f"meta/{key}", data=v, track_times=False)
        elif isinstance(v, str):
            g.attrs.create(key, v, dtype=_STR)
        else:
            g.attrs[key] = v


def _write_motion(g: h5py.Group, rec: Recording) -> None:
    units = rec.units.value
    for name, data, u in (("time", rec.time, "s"), ("q", rec.values, units),
                          ("qd", rec.velocities, f"{units}/s")):
        if data is None:
            continue
        ds = g.create_dataset(name, data=np.asarray(data, dtype=np.float64), track_times=False)
        ds.attrs.create("units", u, dtype=_STR)
    g.attrs["joint_names"] = _strings(rec.joint_names)
    g.attrs.create("units", units, dtype=_STR)
    _write_meta(g, {k: v for k, v in rec.meta.items() if k not in ("joint_names", "units", "split")})


def read_coefficients(path: Path | str) -> dict[str, np.ndarray] | None:
    """Recording id -> synergy coefficients of a fit stage's ``coefficients.h5``
    (``/recordings/<id>/alpha``); None for a model whose coefficients are not per recording
    (manipulation synergies: per grasp; neural models: the training frames' latent codes)."""
    with h5py.File(path, "r") as f:
        got = {rid: g["alpha"][()] for rid, g in f.get("recordings", {}).items() if "alpha" in g}
        return got or None


def write_published(path: Path | str, *, dataset: str, run: str, recordings: Iterable[Recording],
                    splits: Mapping[str, str],
                    synergies: Sequence[tuple[str, Mapping[str, Any], Mapping[str, np.ndarray]]] = (),
                    generated: Sequence[tuple[str, Iterable[Recording]]] = ()) -> int:
    """Write one dataset's data file (layout: the module's docstring), atomically.

    Parameters
    ----------
    recordings : iterable of Recording
        The processed recordings (one at a time is enough).
    splits : mapping
        Recording id -> its split.
    synergies : sequence of (model, attributes, coefficients)
        Per linear model: its group's attributes (``kind``, ``n_synergies``, ``per``,
        ``model_file``) and recording id -> coefficients, shape (n_frames or 1, n_synergies).
    generated : sequence of (model, recordings)
        The motions each generating model made.

    Returns the number of recordings written.
    """
    n = 0
    units: set[str] = set()
    with create_h5(Path(path), track_order=True) as f:
        f.attrs.create("format", PUBLISHED_FORMAT, dtype=_STR)
        f.attrs.create("dataset", dataset, dtype=_STR)
        f.attrs.create("run", run, dtype=_STR)
        grp = f.create_group("recordings", track_order=True)
        for rec in recordings:
            g = grp.create_group(rec.id)
            _write_motion(g, rec)
            g.attrs.create("split", splits.get(rec.id, ""), dtype=_STR)
            units.add(rec.units.value)
            n += 1
        f.attrs.create("units", ",".join(sorted(units)), dtype=_STR)
        f.attrs["n_recordings"] = n
        syn = f.create_group("synergies", track_order=True)
        for model, attrs, coefs in synergies:
            g = syn.create_group(model, track_order=True)
            # one row per recording (MFPCA's scores of a whole motion) or per frame
            per = "recording" if coefs and all(np.shape(a)[0] == 1 for a in coefs.values()) else "frame"
            for k, v in {"per": per, **attrs}.items():
                if isinstance(v, str):
                    g.attrs.create(k, v, dtype=_STR)
                else:
                    g.attrs[k] = v
            for rid, a in coefs.items():
                g.create_dataset(rid, data=np.asarray(a, dtype=np.float64), track_times=False)
        gen = f.create_group("generated", track_order=True)
        for model, recs in generated:
            g = gen.create_group(model, track_order=True)
            for rec in recs:
                _write_motion(g.create_group(rec.id), rec)
    return n


def _motion(g: h5py.Group, rid: str) -> Recording:
    attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in g.attrs.items()}
    names = tuple(str(x.decode() if isinstance(x, bytes) else x) for x in attrs.pop("joint_names"))
    units = Units(str(attrs.pop("units")))
    meta = {k: ([x.decode() if isinstance(x, bytes) else x for x in v.tolist()]
                if isinstance(v, np.ndarray) and v.dtype == object else v) for k, v in attrs.items()}
    return Recording(id=rid, joint_names=names, time=g["time"][()], values=g["q"][()], units=units,
                     velocities=g["qd"][()] if "qd" in g else None, meta=meta)


def read_published_generated(path: Path | str) -> dict[str, list[Recording]]:
    """Model -> its generated motions, from a data file :func:`write_published` wrote."""
    path = Path(path)
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise FormatError(f"{path}: expected a synpipe data file ({PUBLISHED_FORMAT}), got an unreadable "
                          f"file ({exc})") from None
    with f:
        fmt = f.attrs.get("format")
        fmt = fmt.decode() if isinstance(fmt, bytes) else fmt
        if fmt != PUBLISHED_FORMAT:
            raise FormatError(f"{path}: expected a synpipe data file ({PUBLISHED_FORMAT}), got format "
                              f"{fmt!r}")
        gen = f.get("generated", {})
        return {model: [_motion(g, rid) for rid, g in gen[model].items()] for model in gen}
