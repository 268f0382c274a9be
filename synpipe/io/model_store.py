"""One artifact format for every fitted model kind: ``model.npz`` as the fit stage writes it.

An ``.npz`` (numpy's zip of ``.npy`` arrays, readable from any language with a zip and an npy
reader) holding

- ``__format__``: :data:`FORMAT` (``synpipe-model/1``), so a reader knows what it opened;
- ``__kind__``: the model kind (:mod:`synpipe.models`), which names the adapter that reads it;
- ``__meta__``: the scalars and strings (counts, feature names as one string, the JSON of a
  model's own export) as one JSON document;
- every array of at least one dimension (means, bases, limits, a torch state's bytes) under
  its own name.

The language-neutral exports of the report (``model.json``: ``synpipe-synergies/1`` and its
siblings) are separate and unchanged; this is the pipeline's own format, written by every
adapter's ``fit`` through :func:`save_model` and read by evaluate, generate and the report
through :func:`load_model`.

The torch models' ``.pt`` files are :mod:`synpipe.io.torch_models` (apart, so that the code key of
a PCA fit, which writes through this module, does not cover the neural models).
"""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from synpipe.errors import FormatError
from synpipe.fsutil import atomic_write

FORMAT = "synpipe-model/1"
_RESERVED = ("__format__", "__kind__", "__meta__")


def _plain(v: Any) -> Any:
    if isinstance(v, np.ndarray):  # 0-d
        return v.item()
    if isinstance(v, np.generic):
        return v.item()
    return v


def save_model(path: Path | str, kind: str, **values: Any) -> None:
    """Write a fitted model of ``kind``: arrays of one or more dimensions as arrays, everything
    else (numbers, strings, 0-d arrays) in the JSON metadata."""
    arrays: dict[str, np.ndarray] = {}
    meta: dict[str, Any] = {}
    for k, v in values.items():
        if k in _RESERVED or k == "kind":
            raise ValueError(f"save_model: {k!r} is reserved")
        if isinstance(v, np.ndarray) and v.ndim >= 1:
            arrays[k] = v
        else:
            meta[k] = _plain(v)
    arrays.update({"__format__": np.array(FORMAT), "__kind__": np.array(kind),
                   "__meta__": np.array(json.dumps(meta, sort_keys=True))})
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # type: ignore[arg-type]  # numpy's stub types the keywords as bools
    atomic_write(Path(path), [buf.getbuffer()])


class ModelArtifact(Mapping[str, Any]):
    """A model read by :func:`load_model`: ``kind``, ``version``, ``arrays`` and ``meta``; indexing
    by name gives a metadata value or an array (``art["n_synergies"]``, ``art["mean"]``)."""

    def __init__(self, path: Path, kind: str, version: str, arrays: dict[str, np.ndarray],
                 meta: dict[str, Any]) -> None:
        self.path, self.kind, self.version, self.arrays, self.meta = path, kind, version, arrays, meta

    def __getitem__(self, key: str) -> Any:
        if key == "kind":
            return self.kind
        if key in self.meta:
            return self.meta[key]
        try:
            return self.arrays[key]
        except KeyError:
            raise KeyError(f"{self.path}: a {self.kind} model has no {key!r}") from None

    def __iter__(self) -> Iterator[str]:
        yield "kind"
        yield from self.meta
        yield from self.arrays

    def __len__(self) -> int:
        return 1 + len(self.meta) + len(self.arrays)

    @property
    def files(self) -> list[str]:
        """The names it holds (as ``np.load(...).files``)."""
        return list(self)

    def __enter__(self) -> ModelArtifact:
        return self

    def __exit__(self, *exc: object) -> None:
        return None


def load_model(path: Path | str) -> ModelArtifact:
    """Read a model written by :func:`save_model`; a FormatError naming ``path`` otherwise."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            names = set(z.files)
            if not {"__format__", "__kind__", "__meta__"} <= names:
                raise FormatError(f"{path}: expected a synpipe model ({FORMAT}), got an .npz without "
                                  "its __format__ / __kind__ / __meta__")
            version = str(z["__format__"])
            if version != FORMAT:
                raise FormatError(f"{path}: expected a synpipe model of format {FORMAT}, got {version!r}")
            meta = json.loads(str(z["__meta__"]))
            arrays = {k: z[k] for k in z.files if k not in _RESERVED}
            return ModelArtifact(path, str(z["__kind__"]), version, arrays, meta)
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise FormatError(f"{path}: expected a synpipe model ({FORMAT}), got an unreadable file "
                          f"({exc})") from None
