"""Tests of the Bayesian GP-LVM synergy baseline (gpytorch)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from test_vae import random_manifold_postures as vae_manifold_postures

from synpipe.core.gplvm import STATE_FORMAT, SynergyGPLVM, pca_scores
from synpipe.core.riemann import metric
from synpipe.errors import DataError, FormatError
from synpipe.io.torch_models import load_torch_model, save_torch_model

# full-batch steps converge fastest on 300 frames: about 1.5 s a fit
TINY: dict[str, Any] = {"n_latent": 2, "n_inducing": 16, "epochs": 300, "batch_size": None, "lr": 0.05,
                        "encode_steps": 20}


def random_manifold_postures(rng: np.random.Generator, n: int, d: int = 6) -> np.ndarray:
    """The 2-D manifold of the VAE tests, embedded in 6 dimensions (small GPs)."""
    return vae_manifold_postures(rng, n, d)


def mean_predictor_mse(X: np.ndarray, mean: np.ndarray) -> float:
    return float(np.mean((X - mean) ** 2))


@pytest.fixture(autouse=True)
def one_torch_thread() -> Iterator[None]:
    was = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(was)


@pytest.fixture(scope="module")
def data() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    return random_manifold_postures(rng, 300), random_manifold_postures(rng, 100)


@pytest.fixture(scope="module")
def gplvm(data: tuple[np.ndarray, np.ndarray]) -> SynergyGPLVM:
    was = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return SynergyGPLVM(**TINY).fit(data[0])
    finally:
        torch.set_num_threads(was)


# ---------------------------------------------------------------------------- contract


def test_estimator_contract_and_shapes(gplvm: SynergyGPLVM, data: tuple[np.ndarray, np.ndarray]) -> None:
    X, Xt = data
    m = SynergyGPLVM(**TINY)
    for attr in ("mean_", "scale_", "gp_", "latent_mean_", "history_", "n_features_in_"):
        assert not hasattr(m, attr)
    assert m.get_params()["n_latent"] == 2 and m.get_params()["n_inducing"] == 16
    c = clone(m)
    assert c.get_params() == m.get_params() and c is not m
    with pytest.raises(NotFittedError):
        m.transform(Xt)
    with pytest.raises(NotFittedError):
        m.inverse_transform(np.zeros((1, 2)))

    assert gplvm.n_features_in_ == 6 and gplvm.n_inducing_ == 16
    np.testing.assert_allclose(gplvm.mean_, X.mean(axis=0))
    np.testing.assert_allclose(gplvm.scale_, X.std(axis=0))
    np.testing.assert_array_equal(gplvm.train_index_, np.arange(300))
    assert gplvm.latent_mean_.shape == gplvm.latent_std_.shape == (300, 2)
    assert set(gplvm.history_) == {"total", "reconstruction", "kl_inducing", "kl_latent"}
    assert all(len(v) == 300 for v in gplvm.history_.values())
    assert gplvm.history_["total"][-1] < gplvm.history_["total"][0]  # the ELBO went up
    Z = gplvm.transform(Xt)
    assert Z.shape == (100, 2) and Z.dtype == np.float64
    assert gplvm.inverse_transform(Z).shape == (100, 6)
    np.testing.assert_array_equal(gplvm.reconstruct(Xt), gplvm.inverse_transform(Z))
    mu, sd = gplvm.decode_mean_std(Z)
    assert mu.shape == sd.shape == (100, 6)
    assert clone(gplvm).get_params() == gplvm.get_params() and not hasattr(clone(gplvm), "gp_")


def test_reconstructs_the_manifold_better_than_the_mean(gplvm: SynergyGPLVM,
                                                        data: tuple[np.ndarray, np.ndarray]) -> None:
    X, _ = data
    assert gplvm.mse(X) < 0.1 * mean_predictor_mse(X, X.mean(axis=0))


def test_training_rows_get_their_variational_means(gplvm: SynergyGPLVM,
                                                   data: tuple[np.ndarray, np.ndarray]) -> None:
    X, _ = data
    np.testing.assert_array_equal(gplvm.transform(X[::7]), gplvm.latent_mean_[::7])


def test_new_points_are_encoded_by_map(gplvm: SynergyGPLVM, data: tuple[np.ndarray, np.ndarray]) -> None:
    X, Xt = data
    Z = gplvm.transform(Xt)
    assert np.all(np.isfinite(Z))
    mse = gplvm.mse(Xt)
    assert mse < 0.1 * mean_predictor_mse(Xt, X.mean(axis=0))
    # the optimisation improves on its start, the nearest training frame's latent mean
    nearest = clone(gplvm).set_params(encode_steps=0)
    start = SynergyGPLVM.from_state({**gplvm.to_state(), "params": nearest.get_params()})
    assert mse < start.mse(Xt)


def test_closed_form_predictive_matches_gpytorch(gplvm: SynergyGPLVM) -> None:
    Z = np.vstack([gplvm.latent_mean_[:20], [[4.0, -3.0]]])
    with torch.no_grad():
        f = gplvm.gp_(torch.as_tensor(Z))
        mean, var = f.mean.T.numpy(), f.variance.T.numpy()
    mu, sd = gplvm.decode_mean_std(Z)
    np.testing.assert_allclose(mu, mean * gplvm.scale_ + gplvm.mean_, rtol=0, atol=1e-9)
    np.testing.assert_allclose((sd / gplvm.scale_) ** 2, var + gplvm.noise_, rtol=1e-7, atol=1e-10)


def test_std_positive_and_grows_away_from_the_data(gplvm: SynergyGPLVM) -> None:
    _, sd_in = gplvm.decode_mean_std(gplvm.latent_mean_)
    far = np.array([[10.0, 10.0], [-10.0, 5.0], [0.0, -12.0]])
    _, sd_far = gplvm.decode_mean_std(far)
    assert np.all(sd_in > 0)
    assert np.all(sd_far.min(axis=0) > 2 * np.median(sd_in, axis=0))


def test_decoder_torch_works_with_torch_func(gplvm: SynergyGPLVM) -> None:
    z = torch.as_tensor(gplvm.latent_mean_[:5])
    mu, sigma = gplvm.decoder_torch(z)
    np.testing.assert_allclose(mu.numpy(), gplvm.inverse_transform(gplvm.latent_mean_[:5]),
                               rtol=0, atol=1e-12)
    M = metric(gplvm.decoder_torch, z)  # vmap of jacfwd
    assert M.shape == (5, 2, 2) and torch.all(torch.isfinite(M))
    J = torch.func.jacrev(lambda p: gplvm.decoder_torch(p)[0])(z[0])
    assert J.shape == (6, 2) and torch.all(torch.isfinite(J))


# ---------------------------------------------------------------------------- determinism and state


def test_reproducible_for_a_seed_and_global_rng_untouched(gplvm: SynergyGPLVM,
                                                          data: tuple[np.ndarray, np.ndarray]) -> None:
    X, Xt = data
    state_before = torch.random.get_rng_state()
    threads, det = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    again = SynergyGPLVM(**TINY).fit(X)
    assert torch.equal(torch.random.get_rng_state(), state_before)
    assert (torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()) == (threads, det)
    assert again.history_ == gplvm.history_
    np.testing.assert_array_equal(again.transform(Xt), gplvm.transform(Xt))
    np.testing.assert_array_equal(again.inverse_transform(gplvm.latent_mean_), gplvm.reconstruct(X))
    other = SynergyGPLVM(**{**TINY, "epochs": 2, "seed": 1}).fit(X)
    assert other.history_["total"][:2] != gplvm.history_["total"][:2]


def test_subsamples_to_max_points(data: tuple[np.ndarray, np.ndarray]) -> None:
    X, _ = data
    rows: list[dict[str, float]] = []
    small = {**TINY, "epochs": 2, "max_points": 50, "n_inducing": 80}
    m = SynergyGPLVM(**small, progress=rows.append).fit(X)
    assert [r["epoch"] for r in rows] == [0, 1] and rows[-1]["total"] == m.history_["total"][-1]
    idx = m.train_index_
    assert idx.shape == (50,) and np.all(np.diff(idx) > 0) and idx.max() < 300
    assert m.latent_mean_.shape == (50, 2) and m.n_inducing_ == 50  # capped at the frames kept
    np.testing.assert_allclose(m.mean_, X.mean(axis=0))  # standardised with all frames
    np.testing.assert_array_equal(m.transform(X[idx]), m.latent_mean_)
    same = SynergyGPLVM(**small).fit(X)
    np.testing.assert_array_equal(same.train_index_, idx)


def test_state_round_trip(gplvm: SynergyGPLVM, data: tuple[np.ndarray, np.ndarray], tmp_path: Path) -> None:
    X, Xt = data
    path = tmp_path / "gplvm.pt"
    save_torch_model(gplvm, path)
    state = torch.load(path, weights_only=True)  # only safe types inside
    assert state["format"] == STATE_FORMAT and state["class"] == "SynergyGPLVM"
    m = load_torch_model(path)
    assert isinstance(m, SynergyGPLVM)
    assert m.get_params() == {**gplvm.get_params()}
    assert m.history_ == gplvm.history_
    np.testing.assert_array_equal(m.train_index_, gplvm.train_index_)
    np.testing.assert_array_equal(m.transform(Xt), gplvm.transform(Xt))
    np.testing.assert_array_equal(m.transform(X), gplvm.transform(X))
    Z = np.random.default_rng(3).normal(size=(20, 2))
    for a, b in zip(m.decode_mean_std(Z), gplvm.decode_mean_std(Z), strict=True):
        np.testing.assert_array_equal(a, b)


def test_pca_scores_are_unit_variance_and_sign_fixed() -> None:
    X = random_manifold_postures(np.random.default_rng(5), 200)
    Z = pca_scores(X, 2)
    np.testing.assert_allclose(Z.std(axis=0), 1.0)
    np.testing.assert_allclose(Z.mean(axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.abs(pca_scores(-X, 2)), np.abs(Z), atol=1e-10)


# ---------------------------------------------------------------------------- errors


@pytest.mark.parametrize(("bad", "match"), [
    (np.zeros((5, 4)), r"X has 4 features, but SynergyGPLVM is expecting 6 features as input"),
    (np.full((2, 6), np.nan), r"expected finite values in X \(no NaN or inf\), got nan at row 0, column 0"),
    (np.zeros(6), r"expected X as a 2-D array \(n_samples, n_features\), got shape \(6,\)"),
    ("abc", r"expected X as a numeric array, got <U3 values"),
])
def test_bad_x_raises(gplvm: SynergyGPLVM, bad: object, match: str) -> None:
    with pytest.raises(DataError, match=match):
        gplvm.transform(bad)  # type: ignore[arg-type]
    with pytest.raises(DataError, match=match):
        gplvm.mse(bad)  # type: ignore[arg-type]


def test_bad_z_and_condition_raise(gplvm: SynergyGPLVM, data: tuple[np.ndarray, np.ndarray]) -> None:
    with pytest.raises(DataError, match=r"expected Z with 2 latent columns, got 3"):
        gplvm.inverse_transform(np.zeros((4, 3)))
    with pytest.raises(DataError, match=r"expected finite values in Z, got inf at row 1, column 0"):
        gplvm.decode_mean_std(np.array([[0.0, 0.0], [np.inf, 0.0]]))
    with pytest.raises(DataError,
                       match=r"expected no condition for SynergyGPLVM, got c of shape \(100, 2\)"):
        gplvm.transform(data[1], np.zeros((100, 2)))
    with pytest.raises(DataError, match=r"expected no condition"):
        gplvm.decoder_torch(torch.zeros(1, 2), torch.zeros(1, 2))


@pytest.mark.parametrize(("params", "X", "match"), [
    ({"epochs": 0}, None, r"expected epochs a positive integer, got 0"),
    ({"n_inducing": 2.5}, None, r"expected n_inducing a positive integer, got 2.5"),
    ({"batch_size": 0}, None, r"expected batch_size a positive integer or None, got 0"),
    ({"max_points": 1}, None, r"expected max_points an integer >= 2 or None, got 1"),
    ({"lr": -1.0}, None, r"expected lr a positive number, got -1.0"),
    ({"dtype": "float16"}, None, r"expected dtype one of \['float32', 'float64'\], got 'float16'"),
    ({"n_latent": 7}, None, r"expected n_latent at most n_features = 6, got 7"),
    ({}, np.zeros((1, 6)), r"expected at least 2 samples to fit SynergyGPLVM, got n_samples = 1"),
    ({}, np.array([[0.0, np.nan]]),
        r"expected finite values in X \(no NaN or inf\), got nan at row 0, column 1"),
])
def test_bad_fit_inputs_raise(params: dict[str, Any], X: np.ndarray | None, match: str,
                              data: tuple[np.ndarray, np.ndarray]) -> None:
    with pytest.raises(DataError, match=match):
        SynergyGPLVM(**{**TINY, "epochs": 1, **params}).fit(data[0] if X is None else X)


def test_bad_state_raises(gplvm: SynergyGPLVM, tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"expected a GP-LVM model state of format .*, got 'other/1'"):
        SynergyGPLVM.from_state({**gplvm.to_state(), "format": "other/1"})
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a torch file")
    with pytest.raises(FormatError, match=r"junk\.pt: expected a synpipe torch model \(\.pt\), got"):
        load_torch_model(junk)
