"""Known-answer and cross-check tests of the multivariate functional PCA (seed 004, 2.5)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from synpipe.core.mfpca import MFPCA, trapezoid_weights
from synpipe.errors import DataError, SynpipeError

N_REC, N_JOINTS, N_GRID = 40, 3, 60
VARIANCES = np.array([9.0, 3.0, 1.0])  # ratios 9/13, 12/13, 1: the 90 % point is K = 2
SIGNS = np.array([[1, 1, 1], [1, -1, 1], [-1, 1, 1]])


def known_functions(t: np.ndarray) -> np.ndarray:
    """Three multivariate functions, shape (3, N_JOINTS, N).

    Component k of joint j is sqrt(2/3) sin(f π t) with frequency f = (k + j) mod 3 + 1, so the
    frequencies within a joint differ and the functions are orthonormal in L2 (unit weights),
    each joint holding 1/3 of every function's norm.  On a uniform grid with the end points the
    trapezoid rule integrates these products exactly.
    """
    out = np.empty((3, N_JOINTS, t.shape[0]))
    for k in range(3):
        for j in range(N_JOINTS):
            out[k, j] = SIGNS[k, j] * np.sqrt(2 / 3) * np.sin(((k + j) % 3 + 1) * np.pi * t)
    return out


def make_curves(noise: float = 0.05, seed: int = 0, t: np.ndarray | None = None, n: int = N_REC):
    """Recordings mean + Σ_k ξ_k ψ_k (+ iid noise); the scores' sample covariance is exactly diag."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, N_GRID) if t is None else t
    psi = known_functions(t)
    S = rng.normal(size=(n, 3))
    S -= S.mean(axis=0)
    S, _ = np.linalg.qr(S)  # orthonormal zero-mean columns
    S *= np.sqrt(VARIANCES * (n - 1))
    mu = np.stack([0.4 * j + 0.5 * t**2 - 0.2 * np.cos(2 * t) for j in range(N_JOINTS)])
    X = mu + np.einsum("ik,kjl->ijl", S, psi) + noise * rng.normal(size=(n, N_JOINTS, t.shape[0]))
    return X, t, mu, psi


@pytest.fixture(scope="module")
def noisy():
    return make_curves()


@pytest.fixture(scope="module")
def clean():
    return make_curves(noise=0.0)


NONUNIFORM = np.linspace(0, 1, N_GRID) ** 1.7  # dense at the start, sparse at the end


# --------------------------------------------------------------- independent reference

def reference_quadrature(t: np.ndarray) -> np.ndarray:
    """Trapezoid weights written out point by point."""
    q = np.empty_like(t)
    q[0] = (t[1] - t[0]) / 2
    q[-1] = (t[-1] - t[-2]) / 2
    for i in range(1, len(t) - 1):
        q[i] = (t[i + 1] - t[i - 1]) / 2
    return q


def reference_weights(X: np.ndarray, q: np.ndarray, kind: str) -> np.ndarray:
    if kind == "unit":
        return np.ones(X.shape[1])
    var = np.var(X, axis=0, ddof=1)  # (p, N)
    return 1.0 / np.array([np.sum(q * v) for v in var])


def reference_mfpca(X: np.ndarray, t: np.ndarray, kind: str):
    """Eigen-decomposition of the discretised covariance operator C D, via D^{1/2} C D^{1/2}."""
    n, p, N = X.shape
    q = reference_quadrature(t)
    w = reference_weights(X, q, kind)
    d = np.concatenate([w[j] * q for j in range(p)])  # stacked joint-major like reshape
    C = np.cov(X.reshape(n, p * N), rowvar=False)
    M = np.sqrt(d)[:, None] * C * np.sqrt(d)[None, :]
    lam, U = np.linalg.eigh(M)
    order = np.argsort(lam)[::-1]
    lam, U = lam[order], U[:, order]
    phi = (U / np.sqrt(d)[:, None]).T.reshape(-1, p, N)
    return lam, phi, w, q


def weighted_gram(phi: np.ndarray, w: np.ndarray, q: np.ndarray) -> np.ndarray:
    return np.einsum("ajl,bjl,j,l->ab", phi, phi, w, q)


def assert_same_up_to_sign(a: np.ndarray, b: np.ndarray, atol: float) -> None:
    for k in range(a.shape[0]):
        s = np.sign(np.sum(a[k] * b[k]))
        np.testing.assert_allclose(a[k], s * b[k], atol=atol, err_msg=f"eigenfunction {k}")


@pytest.mark.parametrize("method", ["happ_greven", "stacked"])
@pytest.mark.parametrize("weights", ["unit", "inverse_variance"])
@pytest.mark.parametrize("grid", ["uniform", "nonuniform"])
def test_matches_direct_eigendecomposition(method: str, weights: str, grid: str) -> None:
    t = np.linspace(0, 1, N_GRID) if grid == "uniform" else NONUNIFORM
    X, *_ = make_curves(t=t)
    m = MFPCA(method=method, weights=weights, variance_threshold=1.0).fit(X, t)
    lam, phi, w, q = reference_mfpca(X, t, weights)
    np.testing.assert_allclose(m.weights_, w, rtol=1e-12)
    np.testing.assert_allclose(m.mean_, X.mean(axis=0), atol=1e-12)
    n_avail = int(np.sum(lam > 1e-10 * lam[0]))
    assert n_avail == N_REC - 1  # centred noisy data: rank n - 1
    assert m.n_components_ == n_avail
    np.testing.assert_allclose(m.eigenvalues_, lam[:n_avail], rtol=1e-6)
    np.testing.assert_allclose(m.explained_variance_ratio_, lam[:n_avail] / lam.sum(), rtol=1e-6)
    np.testing.assert_allclose(m.total_variance_, np.trace(np.cov(
        X.reshape(N_REC, -1), rowvar=False) * np.concatenate([w[j] * q for j in range(N_JOINTS)])),
        rtol=1e-10)
    assert_same_up_to_sign(m.eigenfunctions_, phi[:n_avail], atol=1e-6)


@pytest.mark.parametrize("weights", ["unit", "inverse_variance"])
@pytest.mark.parametrize("grid", ["uniform", "nonuniform"])
def test_happ_greven_with_all_univariate_components_equals_stacked(weights: str, grid: str) -> None:
    t = np.linspace(0, 1, N_GRID) if grid == "uniform" else NONUNIFORM
    X, *_ = make_curves(t=t, seed=5)
    hg = MFPCA(method="happ_greven", weights=weights, variance_threshold=1.0).fit(X, t)
    st = MFPCA(method="stacked", weights=weights, variance_threshold=1.0).fit(X, t)
    assert hg.n_components_ == st.n_components_ == N_REC - 1
    np.testing.assert_array_equal(hg.univariate_n_components_, [N_REC - 1] * N_JOINTS)
    np.testing.assert_allclose(hg.eigenvalues_, st.eigenvalues_, rtol=1e-6)
    np.testing.assert_allclose(hg.explained_variance_ratio_, st.explained_variance_ratio_, rtol=1e-6)
    assert_same_up_to_sign(hg.eigenfunctions_[:8], st.eigenfunctions_[:8], atol=1e-6)
    # scores agree with the same signs as the eigenfunctions
    s = np.sign(np.einsum("kjl,kjl->k", hg.eigenfunctions_[:8], st.eigenfunctions_[:8]))
    np.testing.assert_allclose(hg.scores_[:, :8], st.scores_[:, :8] * s, atol=1e-6)


# --------------------------------------------------------------- known structure

@pytest.mark.parametrize("method", ["happ_greven", "stacked"])
def test_recovers_known_functions_without_noise(clean, method: str) -> None:
    X, t, mu, psi = clean
    m = MFPCA(method=method, weights="unit").fit(X)
    np.testing.assert_allclose(m.mean_, mu, atol=1e-12)
    np.testing.assert_allclose(m.explained_variance_ratio_, VARIANCES / VARIANCES.sum(), rtol=1e-10)
    assert m.n_components_ == 2
    np.testing.assert_allclose(m.eigenvalues_, VARIANCES[:2], rtol=1e-10)
    assert_same_up_to_sign(m.eigenfunctions_, psi[:2], atol=1e-10)
    # inverse-variance weights: every joint holds 13/3, so w_j = 3/13, the eigenvalues scale
    # by 3/13 and the eigenfunctions by sqrt(13/3); the ratios are unchanged.
    m = MFPCA(method=method).fit(X)
    np.testing.assert_allclose(m.weights_, 3 / 13, rtol=1e-10)
    np.testing.assert_allclose(m.eigenvalues_, VARIANCES[:2] * 3 / 13, rtol=1e-10)
    assert_same_up_to_sign(m.eigenfunctions_, psi[:2] * np.sqrt(13 / 3), atol=1e-10)


@pytest.mark.parametrize(("threshold", "k"), [(0.5, 1), (0.69, 1), (0.7, 2), (0.9, 2), (12 / 13, 2),
                                              (0.93, 3), (1.0, 3)])
def test_threshold_chooses_k_on_clean_data(clean, threshold: float, k: int) -> None:
    X, *_ = clean
    assert MFPCA(variance_threshold=threshold).fit(X).n_components_ == k


def test_default_threshold_chooses_two_on_noisy_data(noisy) -> None:
    X, *_ = noisy
    for method in ("happ_greven", "stacked"):
        m = MFPCA(method=method).fit(X)
        assert m.n_components_ == 2
        assert m.eigenfunctions_.shape == (2, N_JOINTS, N_GRID)
        assert m.eigenvalues_.shape == (2,) and m.scores_.shape == (N_REC, 2)
        cum = np.cumsum(m.explained_variance_ratio_)
        assert cum[0] < 0.9 <= cum[1]
        assert MFPCA(method=method, variance_threshold=0.95).fit(X).n_components_ == 3
        assert MFPCA(method=method, n_components=5).fit(X).n_components_ == 5


@pytest.mark.parametrize("method", ["happ_greven", "stacked"])
@pytest.mark.parametrize("weights", ["unit", "inverse_variance"])
@pytest.mark.parametrize("univariate_threshold", [None, 0.95])
@pytest.mark.parametrize("grid", ["uniform", "nonuniform"])
def test_eigenfunctions_orthonormal_in_weighted_inner_product(method: str, weights: str,
                                                              univariate_threshold: float | None,
                                                              grid: str) -> None:
    t = np.linspace(0, 1, N_GRID) if grid == "uniform" else NONUNIFORM
    X, *_ = make_curves(t=t, seed=2)
    m = MFPCA(method=method, weights=weights, variance_threshold=1.0,
              univariate_threshold=univariate_threshold).fit(X, t)
    G = weighted_gram(m.eigenfunctions_, m.weights_, reference_quadrature(t))
    np.testing.assert_allclose(G, np.eye(m.n_components_), atol=1e-10)
    # the score variances are the eigenvalues and the scores are uncorrelated
    np.testing.assert_allclose(np.cov(m.scores_, rowvar=False), np.diag(m.eigenvalues_),
                               atol=1e-10 * m.eigenvalues_[0])


# --------------------------------------------------------------- transforms

@pytest.mark.parametrize("method", ["happ_greven", "stacked"])
@pytest.mark.parametrize("grid", ["uniform", "nonuniform"])
def test_reconstruction_with_all_components_is_exact(method: str, grid: str) -> None:
    t = np.linspace(0, 1, N_GRID) if grid == "uniform" else NONUNIFORM
    X, *_ = make_curves(t=t, seed=3)
    m = MFPCA(method=method, variance_threshold=1.0).fit(X, t)
    assert m.n_components_ == N_REC - 1
    np.testing.assert_allclose(m.inverse_transform(m.transform(X)), X, atol=1e-10)
    np.testing.assert_allclose(m.explained_variance_ratio_.sum(), 1.0, rtol=1e-10)


@pytest.mark.parametrize("method", ["happ_greven", "stacked"])
def test_round_trip_and_truncation_error(noisy, method: str) -> None:
    X, t, *_ = noisy
    m = MFPCA(method=method).fit(X, t)
    np.testing.assert_allclose(m.transform(X), m.scores_, atol=1e-12)
    S = np.random.default_rng(7).normal(size=(6, m.n_components_))
    np.testing.assert_allclose(m.transform(m.inverse_transform(S)), S, atol=1e-10)
    np.testing.assert_allclose(m.transform(X, n_components=1), m.scores_[:, :1], atol=1e-12)
    # the weighted squared residual of K components is the variance left out
    R = X - m.inverse_transform(m.scores_)
    resid = np.einsum("ijl,j,l->", R**2, m.weights_, reference_quadrature(t)) / (N_REC - 1)
    left_out = m.total_variance_ * (1 - np.sum(m.explained_variance_ratio_[: m.n_components_]))
    np.testing.assert_allclose(resid, left_out, rtol=1e-8)


def test_non_uniform_grid_uses_the_quadrature() -> None:
    """Curves sampled densely at the start: the eigenvalues still converge to the true ones."""
    t = np.linspace(0, 1, 400) ** 2
    X, *_ = make_curves(noise=0.0, t=t)
    m = MFPCA(weights="unit", variance_threshold=1.0).fit(X, t)
    np.testing.assert_allclose(m.eigenvalues_, VARIANCES, rtol=1e-5)
    # ignoring the grid (equal weights per sample) weights the start of the motion too much
    ignored = MFPCA(weights="unit", variance_threshold=1.0).fit(X)
    assert np.max(np.abs(ignored.eigenvalues_ / VARIANCES - 1)) > 0.05


def test_univariate_truncation(noisy) -> None:
    X, *_ = noisy
    full = MFPCA(method="stacked", variance_threshold=1.0).fit(X)
    m = MFPCA(univariate_threshold=0.99, variance_threshold=1.0).fit(X)
    np.testing.assert_array_equal(m.univariate_n_components_, [3, 3, 3])  # signal is 99.9 %
    assert m.n_components_ == 9  # at most the 9 univariate components, all non-zero with noise
    assert 0.999 < m.explained_variance_ratio_.sum() < 1.0
    np.testing.assert_allclose(m.eigenvalues_[:3], full.eigenvalues_[:3], rtol=1e-3)
    assert_same_up_to_sign(m.eigenfunctions_[:3], full.eigenfunctions_[:3], atol=0.05)
    # the truncated basis cannot hold the noise: it reconstructs worse than the full one
    R = m.inverse_transform(m.scores_) - X
    assert np.abs(R).max() > 1e-3


def test_inverse_variance_weights_make_units_irrelevant(noisy) -> None:
    X, *_ = noisy
    Xs = X.copy()
    Xs[:, 1] *= 100.0  # joint 1 in other units
    a = MFPCA(variance_threshold=1.0).fit(X)
    b = MFPCA(variance_threshold=1.0).fit(Xs)
    np.testing.assert_allclose(b.explained_variance_ratio_, a.explained_variance_ratio_, rtol=1e-8)
    expected = a.eigenfunctions_[:5].copy()
    expected[:, 1] *= 100.0
    assert_same_up_to_sign(b.eigenfunctions_[:5], expected, atol=1e-6 * np.abs(expected).max())
    # with unit weights the large joint takes over the first synergy
    u = MFPCA(weights="unit").fit(Xs)
    share = np.sum(u.eigenfunctions_[0] ** 2, axis=1)
    assert share[1] / share.sum() > 0.999
    # explicit weights equal to the inverse variances reproduce the default
    e = MFPCA(weights=b.weights_, variance_threshold=1.0).fit(Xs)
    np.testing.assert_allclose(e.eigenvalues_, b.eigenvalues_, rtol=1e-12)


def test_signs_are_deterministic(noisy) -> None:
    X, *_ = noisy
    a = MFPCA(variance_threshold=1.0).fit(X)
    flat = a.eigenfunctions_.reshape(a.n_components_, -1)
    assert np.all(flat[np.arange(flat.shape[0]), np.argmax(np.abs(flat), axis=1)] > 0)
    # mirrored recordings (every score negated) give the same eigenfunctions, negated scores
    b = MFPCA(variance_threshold=1.0).fit(2 * X.mean(axis=0) - X)
    np.testing.assert_allclose(b.eigenfunctions_[:8], a.eigenfunctions_[:8], atol=1e-8)
    np.testing.assert_allclose(b.scores_[:, :8], -a.scores_[:, :8], atol=1e-8)


def test_json_round_trip(noisy) -> None:
    X, *_ = noisy
    t = np.linspace(0, 2.5, N_GRID)
    m = MFPCA(univariate_threshold=0.99).fit(X, t)
    d = json.loads(json.dumps(m.to_json()))
    assert d["method"] == "happ_greven" and d["n_components"] == 2
    assert np.asarray(d["eigenfunctions"]).shape == (2, N_JOINTS, N_GRID)
    r = MFPCA.from_json(d)
    np.testing.assert_allclose(r.transform(X), m.scores_, atol=1e-12)
    np.testing.assert_allclose(r.inverse_transform(m.scores_), m.inverse_transform(m.scores_),
                               atol=1e-12)


def test_trapezoid_weights() -> None:
    t = NONUNIFORM
    np.testing.assert_allclose(trapezoid_weights(t), reference_quadrature(t), rtol=1e-12)
    assert trapezoid_weights(t) @ t**2 == pytest.approx(1 / 3, rel=1e-3)


# --------------------------------------------------------------- errors

def _nan_curves() -> np.ndarray:
    X = make_curves(noise=0.0, n=5)[0]
    X[2, 1, 7] = np.nan
    return X


def _flat_joint() -> np.ndarray:
    X = make_curves(n=5)[0]
    X[:, 2] = 1.0
    return X


GOOD = make_curves(n=5)[0]


@pytest.mark.parametrize(("X", "t", "match"), [
    (GOOD[0], None, r"expected curves of shape \(n_recordings, n_joints, N\), got ndim 2"),
    (GOOD[:1], None, r"expected at least 2 recordings, got 1"),
    (_nan_curves(), None, r"expected finite curve values, got NaN"),
    (GOOD, np.linspace(1, 0, N_GRID), r"expected a strictly increasing time grid"),
    (GOOD, np.r_[0.0, 0.5, 0.5, np.linspace(0.6, 1, N_GRID - 3)], r"expected a strictly increasing"),
    (GOOD, np.linspace(0, 1, N_GRID - 1), rf"expected a grid of shape \({N_GRID},\)"),
    (GOOD, np.r_[np.linspace(0, 1, N_GRID - 1), np.nan], r"expected a finite time grid"),
    (_flat_joint(), None, r"expected every joint to vary .* zero variance in joint 2"),
    (np.zeros((4, 2, 10)), None, r"expected every joint to vary"),
])
def test_bad_fit_input(X, t, match: str) -> None:
    with pytest.raises(DataError, match=match):
        MFPCA().fit(X, t)


def test_zero_variance_with_unit_weights() -> None:
    with pytest.raises(DataError, match=r"expected curves that vary across recordings"):
        MFPCA(weights="unit").fit(np.ones((4, 2, 10)))


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"variance_threshold": 0.0}, r"expected variance_threshold in \(0, 1\], got 0.0"),
    ({"variance_threshold": 1.5}, r"expected variance_threshold in \(0, 1\], got 1.5"),
    ({"variance_threshold": -0.2}, r"expected variance_threshold in \(0, 1\]"),
    ({"univariate_threshold": 0.0}, r"expected univariate_threshold in \(0, 1\] or None"),
    ({"method": "pca"}, r"expected method in .*, got 'pca'"),
    ({"weights": "std"}, r"expected weights in .*, got 'std'"),
    ({"weights": [1.0, -1.0, 1.0]}, r"expected weights to be positive"),
    ({"n_components": 0}, r"expected n_components >= 1 or None, got 0"),
])
def test_bad_parameters(kwargs: dict, match: str) -> None:
    m = MFPCA(**kwargs)  # stored as given (get_params / set_params), checked by fit
    assert m.get_params()[next(iter(kwargs))] is next(iter(kwargs.values()))
    with pytest.raises(DataError, match=match):
        m.fit(np.random.default_rng(0).standard_normal((5, 3, 10)))


def test_bad_use_after_fit(noisy) -> None:
    X, *_ = noisy
    with pytest.raises(DataError, match=r"expected n_components <= 39 available components, got 50"):
        MFPCA(n_components=50).fit(X)
    with pytest.raises(DataError, match=r"expected 3 joint weights, got 2"):
        MFPCA(weights=[1.0, 2.0]).fit(X)
    m = MFPCA().fit(X)
    with pytest.raises(DataError, match=rf"expected curves of shape \(n, 3, {N_GRID}\), got \(2, 3, 10\)"):
        m.transform(np.zeros((2, 3, 10)))
    with pytest.raises(DataError, match=r"expected 1 <= n_components <= 2, got 3"):
        m.transform(X, n_components=3)
    with pytest.raises(DataError, match=r"expected scores of shape \(n, k\) with 1 <= k <= 2, got \(4, 3\)"):
        m.inverse_transform(np.zeros((4, 3)))
    with pytest.raises(RuntimeError, match="not fitted"):
        MFPCA().transform(X)
    assert issubclass(DataError, SynpipeError)
