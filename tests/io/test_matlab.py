"""MAT-files in SynGrasp's conventions: written by synpipe.io.matlab, read back with scipy.io."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.io import loadmat

from synpipe.core.manipulation import fit_manipulation_synergies
from synpipe.core.mfpca import MFPCA
from synpipe.core.pca import PosturalSynergies
from synpipe.errors import FormatError
from synpipe.io.matlab import MAT_FORMAT, read_mat, write_mat
from synpipe.io.model_store import load_model, save_model


def random_postures(rng: np.random.Generator, n: int = 200, nj: int = 6, k: int = 3) -> np.ndarray:
    """Postures of known rank-k structure plus a little noise."""
    return rng.normal(size=(n, k)) @ rng.normal(size=(k, nj)) + 0.01 * rng.normal(size=(n, nj)) + 0.5


def _pca_mat(tmp_path: Path, X: np.ndarray, k: int, features: str,
             standardize: bool) -> tuple[dict, PosturalSynergies]:
    from synpipe.models.pca import matlab

    model = PosturalSynergies(standardize=standardize).fit(X)
    nj = X.shape[1] // (2 if features == "posture_velocity" else 1)
    names = [f"j{i}" for i in range(nj)] + ([f"j{i}.vel" for i in range(nj)] if nj < X.shape[1] else [])
    save_model(tmp_path / "model.npz", "pca", mean=model.mean_, scale=model.scale_,
               components=model.components_, explained_variance=model.explained_variance_,
               explained_variance_ratio=model.explained_variance_ratio_, n_synergies=k, n_joints=nj,
               features=features, feature_names=np.array(names), units="rad")
    m = {"kind": "pca", "dataset": "hand", "model": "pca_pos", "n_synergies": k}
    write_mat(tmp_path / "m.mat", matlab(m, load_model(tmp_path / "model.npz")))
    return loadmat(tmp_path / "m.mat"), model


@pytest.mark.parametrize("standardize", [False, True])
def test_pca_mat_reconstructs_the_model_postures(tmp_path: Path, standardize: bool) -> None:
    rng = np.random.default_rng(1)
    X = random_postures(rng)
    mat, model = _pca_mat(tmp_path, X, 3, "posture", standardize)
    S, qm, P = mat["S"], mat["qm"], mat["P"]
    assert S.shape == (6, 3) and qm.shape == (6, 1) and P.shape == (3, 6)  # synergies as columns
    z = rng.normal(size=(5, 3))
    np.testing.assert_allclose((qm + S @ z.T).T, model.inverse_transform(z), rtol=0, atol=1e-12)
    # the encoder gives the coefficients the model gives
    np.testing.assert_allclose((P @ (X[:4].T - qm)).T, model.transform(X[:4], 3), rtol=0, atol=1e-10)
    assert [str(c[0]) for c in mat["joint_names"].ravel()] == [f"j{i}" for i in range(6)]
    assert str(mat["units"][0]) == "rad" and str(mat["format"][0]) == MAT_FORMAT
    np.testing.assert_allclose(mat["eigenvalues"].ravel(), model.explained_variance_)


def test_pca_posture_velocity_mat_says_how_to_encode(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    X = np.hstack([random_postures(rng), random_postures(rng)])
    mat, model = _pca_mat(tmp_path, X, 4, "posture_velocity", False)
    assert mat["S"].shape == (6, 4) and mat["S_features"].shape == (12, 4) and mat["P"].shape == (4, 12)
    z = model.transform(X[:3], 4)
    np.testing.assert_allclose((mat["P"] @ (X[:3].T - mat["xm"])).T, z, atol=1e-10)
    np.testing.assert_allclose((mat["qm"] + mat["S"] @ z.T).T, model.inverse_transform(z)[:, :6], atol=1e-12)
    assert "velocities" in str(mat["note"][0])


def test_manipulation_mat_is_e_then_w(tmp_path: Path) -> None:
    from synpipe.models.manipulation import matlab

    rng = np.random.default_rng(3)
    C = random_postures(rng, n=30)
    ref = rng.integers(0, 30, 60)
    M = C[ref] + 0.05 * rng.normal(size=(60, 6))
    syn = fit_manipulation_synergies(C, M, ref, n_grasp=2, n_manip=2)
    import json

    save_model(tmp_path / "model.npz", "manipulation", model_json=json.dumps(syn.to_json()), n_synergies=4,
               n_joints=6, joint_names=np.array([f"j{i}" for i in range(6)]), units="rad")
    m = {"kind": "manipulation", "dataset": "hand", "model": "manip", "n_synergies": 4,
         "explained_variance_ratio": [0.5, 0.2, 0.1, 0.05]}
    write_mat(tmp_path / "m.mat", matlab(m, load_model(tmp_path / "model.npz")))
    mat = loadmat(tmp_path / "m.mat")
    np.testing.assert_array_equal(mat["S"], np.hstack([syn.E, syn.W]))
    a = syn.alpha(C[:3])
    np.testing.assert_allclose((mat["qm"] + mat["E"] @ a.T).T, syn.mean + a @ syn.E.T, atol=1e-12)
    assert int(mat["n_grasp_synergies"][0, 0]) == 2


def test_mfpca_mat_has_no_posture_matrix_but_reconstructs_motions(tmp_path: Path) -> None:
    import json

    from synpipe.models.mfpca import matlab

    rng = np.random.default_rng(4)
    t = np.linspace(0, 1, 25)
    X = (rng.normal(size=(12, 2, 1)) * np.sin(np.pi * t) + rng.normal(size=(12, 2, 1)) * t)  # (n, J, T)
    X = np.repeat(X, 2, axis=1) + 0.01 * rng.normal(size=(12, 4, 25))
    model = MFPCA(method="stacked", variance_threshold=1.0).fit(X)
    save_model(tmp_path / "model.npz", "mfpca", mfpca_json=json.dumps(model.to_json()), n_synergies=2,
               n_joints=4, joint_names=np.array(list("abcd")), units="rad")
    m = {"kind": "mfpca", "dataset": "arm", "model": "mfpca", "n_synergies": 2}
    write_mat(tmp_path / "m.mat", matlab(m, load_model(tmp_path / "model.npz")))
    mat = loadmat(tmp_path / "m.mat")
    assert "S" not in mat and "qm" not in mat and "no posture synergy matrix" in str(mat["note"][0])
    score = model.transform(X[:1], 2)[0]
    x = mat["mean_motion"] + np.einsum("k,tjk->tj", score, mat["eigenfunctions"][:, :, :2])  # n_t x n_joints
    np.testing.assert_allclose(x, model.inverse_transform(score[None])[0].T, atol=1e-10)


def test_neural_mat_says_there_is_no_matrix(tmp_path: Path) -> None:
    from synpipe.models.neural import matlab

    m = {"kind": "vae", "dataset": "hand", "model": "vae", "n_synergies": 2, "joint_names": ["a", "b"],
         "normalisation": {"mean": [0.1, 0.2], "scale": [1.0, 2.0]}}
    z = {"n_joints": 2, "units": "rad", "features": "posture", "n_synergies": 2,
         "categories": np.array(["x"])}
    write_mat(tmp_path / "m.mat", matlab(m, z))
    got = read_mat(tmp_path / "m.mat")
    assert "S" not in got and "no S" in got["note"] and got["weights_file"] == "hand.vae.pt"
    np.testing.assert_array_equal(got["qm"].ravel(), [0.1, 0.2])
    assert "grasp_types" not in got  # only a CVAE's conditions


def test_write_mat_round_trip_and_refusals(tmp_path: Path) -> None:
    write_mat(tmp_path / "x.mat", {"a": np.arange(3.0), "names": ["x", "yy"], "s": {"n": 2, "t": "u"},
                                   "gone": None})
    got = read_mat(tmp_path / "x.mat")
    # equal content, equal bytes (no time of writing in the header)
    write_mat(tmp_path / "x2.mat", {"a": np.arange(3.0), "names": ["x", "yy"], "s": {"n": 2, "t": "u"}})
    assert (tmp_path / "x2.mat").read_bytes() == (tmp_path / "x.mat").read_bytes()
    assert (tmp_path / "x.mat").read_bytes().startswith(b"MATLAB 5.0 MAT-file, written by synpipe")
    assert got["names"] == ["x", "yy"] and got["s"]["t"] == "u" and "gone" not in got
    assert got["a"].shape == (3, 1)  # a vector is a column
    with pytest.raises(FormatError, match=r"expected MATLAB field names .* got '1bad'"):
        write_mat(tmp_path / "y.mat", {"1bad": 1.0})
    with pytest.raises(FormatError, match="field 'o': expected numbers"):
        write_mat(tmp_path / "y.mat", {"o": object()})
    assert not (tmp_path / "y.mat").exists()
    (tmp_path / "z.mat").write_bytes(b"not a mat file at all" * 10)
    with pytest.raises(FormatError, match="z.mat: expected a MAT-file"):
        read_mat(tmp_path / "z.mat")
