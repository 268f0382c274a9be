"""Tests of the neural synergy models (AE, VAE with RBF decoder precision, CVAE)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from synpipe.core.riemann import geodesic, geodesic_acceleration, metric
from synpipe.core.vae import (
    SynergyAE,
    SynergyCVAE,
    SynergyVAE,
    condition_matrix,
    kl_schedule,
)
from synpipe.errors import DataError, FormatError
from synpipe.io.torch_models import load_torch_model, save_torch_model

TINY = {"n_latent": 2, "hidden": (16, 8), "epochs": 6, "batch_size": 64, "rbf_units": 20}
CATS = ["tripod", "pinch", "power"]


def random_manifold_postures(rng: np.random.Generator, n: int, d: int = 14,
                             noise: float = 0.01) -> np.ndarray:
    """Points on a fixed 2-D nonlinear manifold embedded in ``d`` dimensions, plus noise."""
    t = rng.uniform(-1.0, 1.0, size=(n, 2))
    F = np.column_stack([np.sin(np.pi * t[:, 0]), np.cos(np.pi * t[:, 0]) * t[:, 1],
                         t[:, 0] * t[:, 1], t[:, 1] ** 2, t[:, 0], t[:, 1]])
    A = np.random.default_rng(42).normal(size=(F.shape[1], d))  # same embedding for every call
    return 0.3 * F @ A + 0.2 + noise * rng.normal(size=(n, d))


def random_grasps(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Postures whose offset depends on the grasp type and which scale with the grasp size."""
    X = random_manifold_postures(rng, n, d=10)
    types = [CATS[i] for i in rng.integers(0, 3, size=n)]
    sizes = rng.uniform(0.02, 0.1, size=n)
    offsets = np.random.default_rng(7).normal(size=(3, 10))
    C = condition_matrix(types, sizes, CATS)
    return X + C[:, :3] @ offsets + 10.0 * sizes[:, None], C


@pytest.fixture(scope="module")
def data() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    return random_manifold_postures(rng, 400), random_manifold_postures(rng, 200)


@pytest.fixture(scope="module")
def vae(data: tuple[np.ndarray, np.ndarray]) -> SynergyVAE:
    return SynergyVAE(**{**TINY, "epochs": 30, "batch_size": 32}).fit(data[0])


@pytest.fixture(scope="module")
def cvae() -> tuple[SynergyCVAE, np.ndarray, np.ndarray]:
    X, C = random_grasps(np.random.default_rng(1), 300)
    return SynergyCVAE(**{**TINY, "epochs": 30, "batch_size": 32}).fit(X, C), X, C


# ---------------------------------------------------------------------------- contract


@pytest.mark.parametrize("cls", [SynergyAE, SynergyVAE])
def test_estimator_contract_and_shapes(cls: type[SynergyAE], data: tuple[np.ndarray, np.ndarray]) -> None:
    X, Xt = data
    m = cls(**TINY)
    for attr in ("mean_", "scale_", "network_", "rbf_weights_", "history_", "n_features_in_"):
        assert not hasattr(m, attr)
    assert m.get_params()["n_latent"] == 2 and m.get_params()["epochs"] == 6
    assert m.fit(X) is m
    assert m.n_features_in_ == 14 and m.n_conditions_in_ == 0
    np.testing.assert_allclose(m.mean_, X.mean(axis=0))
    np.testing.assert_allclose(m.scale_, X.std(axis=0))
    Z = m.transform(Xt)
    assert Z.shape == (200, 2) and Z.dtype == np.float64
    assert m.inverse_transform(Z).shape == (200, 14)
    np.testing.assert_array_equal(m.reconstruct(Xt), m.inverse_transform(Z))
    mu, sd = m.decode_mean_std(Z)
    assert mu.shape == sd.shape == (200, 14) and np.all(sd > 0)
    assert m.mse(Xt) == pytest.approx(float(np.mean((m.reconstruct(Xt) - Xt) ** 2)))
    assert set(m.history_) == {"total", "reconstruction", "kld", "l1", "alpha"}
    assert all(len(v) == 6 for v in m.history_.values())
    np.testing.assert_array_equal(m.fit_transform(X), m.transform(X))


def test_unstandardized_keeps_data_units(data: tuple[np.ndarray, np.ndarray]) -> None:
    m = SynergyAE(**TINY, standardize=False).fit(data[0])
    np.testing.assert_array_equal(m.mean_, np.zeros(14))
    np.testing.assert_array_equal(m.scale_, np.ones(14))


def test_progress_callback_gets_every_epoch(data: tuple[np.ndarray, np.ndarray]) -> None:
    seen: list[dict[str, float]] = []
    m = SynergyVAE(**TINY, progress=seen.append).fit(data[0])
    assert [r["epoch"] for r in seen] == list(range(6))
    assert [r["total"] for r in seen] == m.history_["total"]


# ---------------------------------------------------------------------------- training


def test_kl_schedule_zero_for_first_half_then_linear_to_one() -> None:
    np.testing.assert_allclose(kl_schedule(6), [0, 0, 0, 1 / 3, 2 / 3, 1])
    a = kl_schedule(300)
    assert np.all(a[:150] == 0.0) and a[150] > 0 and a[-1] == 1.0
    np.testing.assert_allclose(np.diff(a[150:]), 1 / 150)


@pytest.mark.parametrize("epochs", [6, 7])
def test_history_records_the_kl_schedule(epochs: int, data: tuple[np.ndarray, np.ndarray]) -> None:
    m = SynergyVAE(**{**TINY, "epochs": epochs}).fit(data[0])
    alpha = np.asarray(m.history_["alpha"])
    h = epochs // 2
    assert np.all(alpha[:h] == 0.0)
    assert np.all(np.diff(alpha[h - 1:]) > 0) and alpha[-1] == 1.0
    total = alpha * np.asarray(m.history_["kld"]) + np.asarray(m.history_["reconstruction"]) \
        + np.asarray(m.history_["l1"])
    np.testing.assert_allclose(m.history_["total"], total)
    assert np.all(np.asarray(m.history_["kld"]) > 0)


def test_autoencoder_has_no_kl_term(data: tuple[np.ndarray, np.ndarray]) -> None:
    m = SynergyAE(**TINY).fit(data[0])
    assert m.history_["alpha"] == [0.0] * 6 and m.history_["kld"] == [0.0] * 6
    assert m.network_.enc_logstd is None


@pytest.mark.parametrize("cls", [SynergyAE, SynergyVAE])
def test_reproducible_for_a_seed_and_different_across_seeds(
        cls: type[SynergyAE], data: tuple[np.ndarray, np.ndarray]) -> None:
    X = data[0]
    state_before = torch.random.get_rng_state()
    threads, det = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    a, b = cls(**TINY, seed=3).fit(X), cls(**TINY, seed=3).fit(X)
    assert torch.equal(torch.random.get_rng_state(), state_before)  # global RNG untouched
    assert (torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()) == (threads, det)
    sa, sb = a.network_.state_dict(), b.network_.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert a.history_ == b.history_
    np.testing.assert_array_equal(a.rbf_weights_, b.rbf_weights_)
    c = cls(**TINY, seed=4).fit(X)
    assert not torch.equal(sa["enc_mean.weight"], c.network_.state_dict()["enc_mean.weight"])
    assert a.history_["total"] != c.history_["total"]


@pytest.mark.parametrize("cls", [SynergyAE, SynergyVAE])
def test_beats_the_mean_predictor_on_held_out_data(
        cls: type[SynergyAE], data: tuple[np.ndarray, np.ndarray]) -> None:
    X, Xt = data
    m = cls(**{**TINY, "epochs": 30, "batch_size": 32}).fit(X)
    mean_predictor = float(np.mean((Xt - X.mean(axis=0)) ** 2))
    assert m.mse(Xt) < 0.5 * mean_predictor  # about 0.23 here
    assert m.history_["reconstruction"][-1] < m.history_["reconstruction"][0]


# ---------------------------------------------------------------------------- RBF precision


def test_rbf_precision_falls_to_the_floor_away_from_the_data(vae: SynergyVAE,
                                                            data: tuple[np.ndarray, np.ndarray]) -> None:
    Z = vae.transform(data[0])
    assert vae.rbf_centers_.shape == (20, 2) and np.all(vae.rbf_weights_ >= 0)
    rng = np.random.default_rng(5)
    direction = rng.normal(size=(50, 2))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    spread = float(np.max(np.linalg.norm(Z - Z.mean(axis=0), axis=1)))
    beta_in, beta_far = vae.precision(Z), vae.precision(Z.mean(axis=0) + 20 * spread * direction)
    assert np.median(beta_far) < 1e-2 * np.median(beta_in)
    # known answer: every kernel has vanished, β = floor in standardised units
    np.testing.assert_allclose(beta_far, np.broadcast_to(vae.rbf_floor / vae.scale_ ** 2, beta_far.shape),
                               rtol=1e-9)
    _, sd_in = vae.decode_mean_std(Z)
    _, sd_far = vae.decode_mean_std(Z.mean(axis=0) + 20 * spread * direction)
    assert np.all(sd_far.min(axis=0) > sd_in.max(axis=0))
    # β decreases monotonically along a ray leaving the data
    ray = Z.mean(axis=0) + np.linspace(2, 20, 10)[:, None] * spread * direction[:1]
    assert np.all(np.diff(vae.precision(ray).sum(axis=1)) <= 0)


def test_rbf_std_follows_the_reconstruction_error(vae: SynergyVAE,
                                                  data: tuple[np.ndarray, np.ndarray]) -> None:
    X = data[0]
    _, sd = vae.decode_mean_std(vae.transform(X))
    rms = np.sqrt(np.mean((vae.reconstruct(X) - X) ** 2, axis=0))
    rms_sd = np.sqrt(np.mean(sd ** 2, axis=0))
    assert np.all(rms_sd > 0.3 * rms) and np.all(rms_sd < 3.0 * rms)


def test_decoder_torch_is_differentiable_with_torch_func(vae: SynergyVAE) -> None:
    z0 = torch.tensor([0.1, -0.2], dtype=torch.float64)
    J_mu, J_sigma = torch.func.jacrev(vae.decoder_torch)(z0)
    assert J_mu.shape == J_sigma.shape == (14, 2)
    h = 1e-6
    for j in range(2):
        e = np.zeros((2, 2))
        e[:, j] = [h, -h]
        mu, sd = vae.decode_mean_std(z0.numpy() + e)
        np.testing.assert_allclose(J_mu[:, j].numpy(), (mu[0] - mu[1]) / (2 * h), rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(J_sigma[:, j].numpy(), (sd[0] - sd[1]) / (2 * h), rtol=1e-5, atol=1e-7)
    zs = torch.zeros(4, 2, dtype=torch.float64)
    mus = torch.func.vmap(lambda z: vae.decoder_torch(z)[0])(zs)
    np.testing.assert_allclose(mus.numpy(), vae.inverse_transform(zs.numpy()), rtol=1e-12)


def _reference_jet(decoder, z: torch.Tensor, v: torch.Tensor):
    """f, J_f and f''[v, v] of ``decoder`` by torch.func (the generic path of core.riemann)."""
    def f1(x: torch.Tensor) -> torch.Tensor:
        mu, sd = decoder(x[None])
        return torch.cat([mu[0], sd[0]])

    def second(x: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
        return torch.func.jvp(lambda y: torch.func.jvp(f1, (y,), (w,))[1], (x,), (w,))[1]

    return (torch.func.vmap(f1)(z), torch.func.vmap(torch.func.jacfwd(f1))(z),
            torch.func.vmap(second)(z, v))


@pytest.mark.parametrize("conditional", [False, True])
def test_decoder_jet_equals_torch_func(conditional: bool, vae: SynergyVAE,
                                       cvae: tuple[SynergyCVAE, np.ndarray, np.ndarray]) -> None:
    """The written-out derivatives (decoder_jet, the geodesic solver's fast path) against
    automatic differentiation, at codes near the data and far off it (saturated tanh, σ at
    the RBF floor)."""
    m = cvae[0] if conditional else vae
    c = condition_matrix(["power"], [0.07], CATS) if conditional else None
    rng = np.random.default_rng(3)
    z = torch.as_tensor(np.vstack([rng.normal(size=(20, 2)), 8.0 * rng.normal(size=(5, 2))]))
    v = torch.as_tensor(rng.normal(size=(25, 2)))
    geo = m.geometry(c)
    f, J, h = geo.jet(z, v)
    f_ref, J_ref, h_ref = _reference_jet(m.geometry(c).__call__, z, v)
    D2 = 2 * m.mean_.shape[0]
    assert f.shape == (25, D2) and J.shape == (25, D2, 2) and h.shape == (25, D2)
    for got, ref in ((f, f_ref), (J, J_ref), (h, h_ref)):
        scale = float(ref.abs().max())
        np.testing.assert_allclose(got.numpy(), ref.numpy(), rtol=0, atol=1e-11 * scale)
    # the metric and the geodesic ODE take them; a plain callable goes through torch.func
    def plain(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return geo(x)

    np.testing.assert_allclose(metric(geo, z).numpy(), metric(plain, z).numpy(), rtol=1e-10, atol=1e-12)
    a = geodesic_acceleration(geo, z[:20], v[:20])
    np.testing.assert_allclose(a.numpy(), geodesic_acceleration(plain, z[:20], v[:20]).numpy(),
                               rtol=1e-8, atol=1e-10 * float(a.abs().max()))
    # the same geodesic either way (the iteration count may differ by one where the residual
    # crosses the tolerance within rounding of the two derivative paths)
    g_fast, g_ref = (geodesic(d, z[2], z[3], 20, max_iter=200, tol=1e-9) for d in (geo, plain))
    assert g_fast.converged and g_ref.converged and abs(g_fast.n_iter - g_ref.n_iter) <= 2
    np.testing.assert_allclose(g_fast.curve, g_ref.curve, rtol=0, atol=1e-7)


def test_decoder_jet_bad_input(vae: SynergyVAE, cvae: tuple[SynergyCVAE, np.ndarray, np.ndarray]) -> None:
    z = torch.zeros(3, 2, dtype=torch.float64)
    with pytest.raises(DataError,
                       match=r"^expected z and v of equal shape \(n, 2\), got \(3, 2\) and \(3, 3\)$"):
        vae.decoder_jet(z, torch.zeros(3, 3, dtype=torch.float64))
    with pytest.raises(DataError, match=r"^expected a condition tensor c for SynergyCVAE$"):
        cvae[0].decoder_jet(z, z)
    with pytest.raises(DataError, match=r"^expected a condition matrix c with one row"):
        cvae[0].geometry()


# ---------------------------------------------------------------------------- CVAE


def test_condition_matrix_is_one_hot_plus_size() -> None:
    C = condition_matrix(["pinch", "tripod", "pinch", "power"], [0.05, 0.02, 0.07, 0.1], CATS)
    np.testing.assert_array_equal(C, [[0, 1, 0, 0.05], [1, 0, 0, 0.02], [0, 1, 0, 0.07], [0, 0, 1, 0.1]])


@pytest.mark.parametrize(("types", "sizes", "cats", "match"), [
    (["pinch", "hook"], [0.1, 0.2], CATS,
     r"^expected grasp type one of \['tripod', 'pinch', 'power'\], got 'hook' at row 1$"),
    (["pinch"], [0.1, 0.2], CATS, r"^expected one grasp size per grasp type \(1\), got shape \(2,\)$"),
    (["pinch", "power"], [0.1, np.nan], CATS, r"^expected finite grasp sizes, got nan at row 1$"),
    (["pinch"], [0.1], ["pinch", "pinch"], r"^expected distinct, non-empty grasp categories"),
])
def test_condition_matrix_errors(types: list[str], sizes: list[float], cats: list[str], match: str) -> None:
    with pytest.raises(DataError, match=match):
        condition_matrix(types, sizes, cats)


def test_cvae_generates_for_a_condition(cvae: tuple[SynergyCVAE, np.ndarray, np.ndarray]) -> None:
    m, X, C = cvae
    assert m.n_conditions_in_ == 4 and m.c_mean_.shape == m.c_scale_.shape == (4,)
    assert m.transform(X, C).shape == (300, 2)
    assert m.rbf_centers_.shape == (20, 6)  # [z, c]
    c_tripod = condition_matrix(["tripod"], [0.05], CATS)[0]
    c_power = condition_matrix(["power"], [0.05], CATS)[0]
    G = m.generate(c_tripod, 50, seed=1)
    assert G.shape == (50, 10)
    np.testing.assert_array_equal(G, m.generate(c_tripod, 50, seed=1))
    assert not np.array_equal(G, m.generate(c_tripod, 50, seed=2))
    # the condition moves the generated postures the way it moves the data
    offsets = np.random.default_rng(7).normal(size=(3, 10))
    shift = m.generate(c_power, 200, seed=1).mean(0) - m.generate(c_tripod, 200, seed=1).mean(0)
    true = offsets[2] - offsets[0]
    assert np.linalg.norm(shift - true) < 0.5 * np.linalg.norm(true)
    mean_predictor = float(np.mean((X - X.mean(axis=0)) ** 2))
    assert m.mse(X, C) < 0.3 * mean_predictor


def test_cvae_decoder_torch_takes_the_condition(cvae: tuple[SynergyCVAE, np.ndarray, np.ndarray]) -> None:
    m, _, C = cvae
    z = torch.zeros(3, 2, dtype=torch.float64)
    mu, sigma = m.decoder_torch(z, torch.from_numpy(C[:3]))
    np.testing.assert_allclose(mu.numpy(), m.inverse_transform(z.numpy(), C[:3]), rtol=1e-12)
    with pytest.raises(DataError, match=r"^expected a condition tensor c for SynergyCVAE, got None$"):
        m.decoder_torch(z)


# ---------------------------------------------------------------------------- bad input


def test_bad_inputs_raise_one_line_stage_errors(vae: SynergyVAE,
                                                cvae: tuple[SynergyCVAE, np.ndarray, np.ndarray],
                                                data: tuple[np.ndarray, np.ndarray]) -> None:
    X = data[0]
    with pytest.raises(DataError, match=r"^X has 13 features, but SynergyVAE is expecting 14 "
                                        r"features as input$"):
        vae.transform(X[:, :13])
    with pytest.raises(DataError, match=r"^expected Z with 2 latent columns, got 3$"):
        vae.inverse_transform(np.zeros((4, 3)))
    with pytest.raises(DataError,
                       match=r"^expected X as a 2-D array \(n_samples, n_features\), got shape "
                             r"\(14,\); Reshape"):
        vae.transform(X[0])
    bad = X.copy()
    bad[5, 3] = np.nan
    with pytest.raises(DataError, match=r"^expected finite values in X \(no NaN or inf\), got nan "
                                        r"at row 5, column 3$"):
        SynergyVAE(**TINY).fit(bad)
    with pytest.raises(DataError, match=r"^expected at least 2 samples to fit SynergyAE, got n_samples = 1$"):
        SynergyAE(**TINY).fit(X[:1])
    with pytest.raises(DataError, match=r"^expected no condition for SynergyVAE \(use SynergyCVAE\), "
                                         r"got c of shape \(400, 4\)$"):
        vae.transform(X, np.zeros((400, 4)))  # fit ignores y, as a scikit-learn transformer does
    m, Xc, C = cvae
    with pytest.raises(DataError, match=r"^expected c with 4 condition columns, got 3$"):
        m.transform(Xc, C[:, :3])
    with pytest.raises(DataError, match=r"^expected c with one row per sample \(300\), got 299$"):
        m.transform(Xc, C[:-1])
    with pytest.raises(DataError, match=r"^expected a condition matrix c with one row per sample for "
                                         r"SynergyCVAE, got None$"):
        SynergyCVAE(**TINY).fit(Xc)
    with pytest.raises(DataError, match=r"^expected c with 4 condition columns, got 5$"):
        m.generate(np.zeros(5), 3)


@pytest.mark.parametrize(("param", "value", "match"), [
    ("n_latent", 0, r"^expected n_latent a positive integer, got 0$"),
    ("hidden", (), r"^expected hidden a non-empty tuple of positive integers, got \(\)$"),
    ("lr", -1.0, r"^expected lr a positive number, got -1.0$"),
    ("dtype", "float16", r"^expected dtype one of \['float32', 'float64'\], got 'float16'$"),
    ("device", "tpu", r"^expected device 'cpu', 'cuda\[:n\]' or 'auto', got 'tpu'$"),
])
def test_bad_parameters(param: str, value: object, match: str, data: tuple[np.ndarray, np.ndarray]) -> None:
    with pytest.raises(DataError, match=match):
        SynergyAE(**{**TINY, param: value}).fit(data[0])


@pytest.mark.skipif(torch.cuda.is_available(), reason="tests the CPU-only message")
def test_cuda_requested_without_cuda(data: tuple[np.ndarray, np.ndarray]) -> None:
    with pytest.raises(DataError, match=r"^expected device 'cpu' or 'auto' \(CUDA is not available\), "
                                         r"got 'cuda'$"):
        SynergyAE(**TINY, device="cuda").fit(data[0])
    assert SynergyAE(**TINY, device="auto").fit(data[0]).device_ == "cpu"


def test_float32_fits(data: tuple[np.ndarray, np.ndarray]) -> None:
    m = SynergyVAE(**TINY, dtype="float32").fit(data[0])
    assert m.network_.enc_mean.weight.dtype == torch.float32
    assert np.isfinite(m.mse(data[1]))


# ---------------------------------------------------------------------------- export


def test_save_load_round_trip_is_exact(vae: SynergyVAE, data: tuple[np.ndarray, np.ndarray],
                                       tmp_path: Path) -> None:
    path = tmp_path / "vae.pt"
    save_torch_model(vae, path)
    state = torch.load(path, weights_only=True)  # only safe types inside
    assert state["class"] == "SynergyVAE" and state["inputs"] == {"n_features": 14, "n_conditions": 0}
    back = load_torch_model(path)
    assert type(back) is SynergyVAE and back.get_params() == {**vae.get_params()}
    Xt = data[1]
    np.testing.assert_array_equal(back.transform(Xt), vae.transform(Xt))
    Z = vae.transform(Xt)
    np.testing.assert_array_equal(back.inverse_transform(Z), vae.inverse_transform(Z))
    for a, b in zip(back.decode_mean_std(Z), vae.decode_mean_std(Z), strict=True):
        np.testing.assert_array_equal(a, b)
    assert back.history_ == vae.history_
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind


def test_cvae_state_round_trip(cvae: tuple[SynergyCVAE, np.ndarray, np.ndarray], tmp_path: Path) -> None:
    m, X, C = cvae
    save_torch_model(m, tmp_path / "cvae.pt")
    back = load_torch_model(tmp_path / "cvae.pt")
    np.testing.assert_array_equal(back.transform(X, C), m.transform(X, C))
    np.testing.assert_array_equal(back.generate(C[0], 5, seed=3), m.generate(C[0], 5, seed=3))


def test_load_rejects_wrong_files(vae: SynergyVAE, tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"^expected a SynergyCVAE state, got class 'SynergyVAE'$"):
        SynergyCVAE.from_state(vae.to_state())
    with pytest.raises(DataError, match=r"^expected a synergy model state of format 'synpipe.synergy_ae/1', "
                                         r"got 'other/2'$"):
        SynergyAE.from_state({"format": "other/2"})
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a torch file")
    with pytest.raises(FormatError, match=r"^.*junk\.pt: expected a synpipe torch model \(\.pt\), got an "
                                           r"unreadable file \(UnpicklingError\)$"):
        load_torch_model(junk)
