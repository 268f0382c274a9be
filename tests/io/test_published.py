"""The report's data files (synpipe.io.published): plain HDF5, no JSON, read back with h5py."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest

from synpipe.errors import FormatError
from synpipe.io.published import PUBLISHED_FORMAT, flat_meta, read_published_generated, write_published
from synpipe.recording import Recording, Units


def random_recording(rng: np.random.Generator, rid: str, n: int = 20, *, velocities: bool = True,
                     meta: dict | None = None) -> Recording:
    q = rng.normal(size=(n, 3))
    return Recording(id=rid, joint_names=("a", "b", "c"), time=np.arange(n) / 50.0, values=q, units=Units.RAD,
                     velocities=rng.normal(size=(n, 3)) if velocities else None, meta=meta or {})


META = {"subject": "s01", "repetition": 2, "object_size_m": 0.05, "ok": True, "none": None,
        "calibration": {"file": "c.cal", "points": [[0, 1.5], [2, 3.5]]}, "tags": ["x", "y"],
        "root": np.arange(40, dtype=np.float64), "ragged": [[1.0], [2.0, 3.0]]}


def test_flat_meta_gives_plain_values() -> None:
    flat = dict(flat_meta(META))
    assert flat["subject"] == "s01" and flat["ok"] == 1 and "none" not in flat
    np.testing.assert_array_equal(flat["calibration.points"], [[0, 1.5], [2, 3.5]])
    assert flat["calibration.file"] == "c.cal" and list(flat["tags"]) == ["x", "y"]
    np.testing.assert_array_equal(flat["ragged.1"], [2.0, 3.0])


def test_data_file_layout_is_plain_hdf5(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    recs = [random_recording(rng, "r1", meta=META), random_recording(rng, "r2", velocities=False)]
    alpha = {"r1": rng.normal(size=(20, 2)), "r2": rng.normal(size=(20, 2))}
    gen = random_recording(rng, "r1_generated", 30, velocities=False, meta={"generated": "grasp_path"})
    path = tmp_path / "hand.h5"
    pca = {"kind": "pca", "n_synergies": 2, "model_file": "models/hand.pca.mat"}
    n = write_published(path, dataset="hand", run="demo", recordings=iter(recs), splits={"r1": "train"},
                        synergies=[("pca", pca, alpha),
                                   ("mfpca", {"kind": "mfpca", "n_synergies": 2}, {"r1": np.ones((1, 2))})],
                        generated=[("pca", [gen])])
    assert n == 2
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == PUBLISHED_FORMAT and f.attrs["dataset"] == "hand"
        g = f["recordings/r1"]
        # strings are variable-length UTF-8 (MATLAB's h5readatt gives char), never bytes of JSON
        assert h5py.check_string_dtype(g.attrs.get_id("subject").dtype).encoding == "utf-8"
        assert g.attrs["subject"] == "s01" and g.attrs["split"] == "train" and g.attrs["units"] == "rad"
        assert list(g.attrs["joint_names"]) == ["a", "b", "c"] and g.attrs["repetition"] == 2
        assert g["q"].attrs["units"] == "rad" and g["qd"].attrs["units"] == "rad/s"
        assert g["time"].attrs["units"] == "s"
        np.testing.assert_array_equal(g["q"][()], recs[0].values)
        np.testing.assert_array_equal(g["meta/root"][()], META["root"])  # a long array: a dataset
        assert "qd" not in f["recordings/r2"] and f["recordings/r2"].attrs["split"] == ""
        assert not any(ds.dtype == np.uint8 for ds in _datasets(f))  # no JSON in a byte array
        s = f["synergies/pca"]
        assert s.attrs["per"] == "frame" and s.attrs["n_synergies"] == 2
        np.testing.assert_array_equal(s["r2"][()], alpha["r2"])
        assert f["synergies/mfpca"].attrs["per"] == "recording"
        # the pandas recipe of docs/exports.md
        df = pd.DataFrame(g["q"][()], columns=list(g.attrs["joint_names"]), index=pd.Index(g["time"][()],
                                                                                               name="time_s"))
        assert df.shape == (20, 3) and df.columns[0] == "a"
    got = read_published_generated(path)
    assert list(got) == ["pca"] and got["pca"][0].id == "r1_generated"
    np.testing.assert_array_equal(got["pca"][0].values, gen.values)
    assert got["pca"][0].meta["generated"] == "grasp_path"


def _datasets(f: h5py.File) -> list[h5py.Dataset]:
    out: list[h5py.Dataset] = []
    f.visititems(lambda _, obj: out.append(obj) if isinstance(obj, h5py.Dataset) else None)
    return out


def test_reading_another_file_is_a_clear_error(tmp_path: Path) -> None:
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f.attrs["format"] = "something/2"
    with pytest.raises(FormatError, match=r"other.h5: expected a synpipe data file .* got format 'some"):
        read_published_generated(tmp_path / "other.h5")
    (tmp_path / "junk.h5").write_bytes(b"junk")
    with pytest.raises(FormatError, match="junk.h5: expected a synpipe data file"):
        read_published_generated(tmp_path / "junk.h5")
