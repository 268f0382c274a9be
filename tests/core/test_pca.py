"""Known-answer tests of the PCA postural synergies."""

from __future__ import annotations

import numpy as np
import pytest

from synpipe.core.metrics import error_percent_of_max_angle, mse
from synpipe.core.pca import (
    PosturalSynergies,
    n_for_variance,
    reconstruction_curve,
    synergy_ranges,
)
from synpipe.errors import DataError


def random_synergy_data(rng: np.random.Generator, n: int = 400, d: int = 6,
                        variances=(4.0, 1.0, 0.25)):
    """Postures with exactly known synergies: mean + S Eᵀ, S with orthogonal columns."""
    k = len(variances)
    E, _ = np.linalg.qr(rng.normal(size=(d, k)))  # orthonormal columns
    S = rng.normal(size=(n, k))
    S -= S.mean(axis=0)
    S, _ = np.linalg.qr(S)  # orthonormal, zero-mean columns
    S *= np.sqrt(np.asarray(variances) * (n - 1))
    mean = rng.uniform(-0.5, 0.5, size=d)
    return mean + S @ E.T, mean, E.T, np.asarray(variances)


def test_recovers_known_synergies() -> None:
    X, mean, E, var = random_synergy_data(np.random.default_rng(1))
    m = PosturalSynergies().fit(X)
    np.testing.assert_allclose(m.mean_, mean, atol=1e-12)
    np.testing.assert_allclose(m.explained_variance_[:3], var, rtol=1e-10)
    np.testing.assert_allclose(m.explained_variance_ratio_[:3], var / var.sum(), rtol=1e-10)
    np.testing.assert_allclose(m.explained_variance_[3:], 0, atol=1e-10)
    for i in range(3):  # equal up to sign
        assert abs(abs(m.components_[i] @ E[i]) - 1) < 1e-10
        assert m.components_[i][np.argmax(np.abs(m.components_[i]))] > 0


def test_coefficients_are_pseudo_inverse_projection() -> None:
    X, *_ = random_synergy_data(np.random.default_rng(2))
    m = PosturalSynergies().fit(X)
    A = m.transform(X, 2)
    Ehat = m.components_[:2].T
    np.testing.assert_allclose(A, (X - m.mean_) @ np.linalg.pinv(Ehat).T, atol=1e-12)
    assert mse(X, m.reconstruct(X, 3)) < 1e-20  # three synergies hold all the variance
    # error of k synergies = the variance left out, per joint
    resid = mse(X, m.reconstruct(X, 1))
    assert resid == pytest.approx(1.25 * (X.shape[0] - 1) / X.shape[0] / X.shape[1], rel=1e-9)


def test_round_trip_with_all_components() -> None:
    X = np.random.default_rng(3).normal(size=(50, 5))
    for standardize in (False, True):
        m = PosturalSynergies(standardize=standardize).fit(X)
        np.testing.assert_allclose(m.inverse_transform(m.transform(X)), X, atol=1e-12)


def test_n_for_variance() -> None:
    r = np.array([0.6, 0.25, 0.1, 0.05])
    assert n_for_variance(r, 0.85) == 2
    assert n_for_variance(r, 0.9) == 3
    assert n_for_variance(r, 1.0) == 4


def test_synergy_ranges_stay_inside_limits() -> None:
    mean = np.array([0.5, 0.0])
    comps = np.array([[1.0, 0.5]])
    lo, hi = np.array([0.0, -1.0]), np.array([1.0, 0.2])
    (a_min, a_max), = synergy_ranges(mean, comps, lo, hi)
    assert a_min == pytest.approx(-0.5) and a_max == pytest.approx(0.4)
    for a in (a_min, a_max):
        c = mean + a * comps[0]
        assert np.all(c >= lo - 1e-12) and np.all(c <= hi + 1e-12)
    assert np.isnan(synergy_ranges(np.array([2.0, 0]), comps, lo, hi)).all()


def test_error_percent() -> None:
    x = np.array([[1.0, -2.0], [0.5, 0.0]])
    assert error_percent_of_max_angle(x, x + 0.2) == pytest.approx(10.0)


def test_too_few_samples() -> None:
    with pytest.raises(DataError, match=r"^expected at least 2 samples to fit PosturalSynergies, "
                                        r"got n_samples = 1$"):
        PosturalSynergies().fit(np.zeros((1, 3)))


def test_reconstruction_curve_matches_direct_reconstruction() -> None:
    rng = np.random.default_rng(4)
    X = rng.normal(size=(300, 8)) @ rng.normal(size=(8, 8))
    for standardize in (False, True):
        m = PosturalSynergies(standardize=standardize).fit(X)
        curve = reconstruction_curve(m, X, n_joints=4)
        for k in range(1, 9):
            R = m.reconstruct(X, k)
            assert curve["mse"][k - 1] == pytest.approx(mse(X[:, :4], R[:, :4]), rel=1e-9,
                                                             abs=1e-20)
            assert curve["mse_velocity"][k - 1] == pytest.approx(
                mse(X[:, 4:], R[:, 4:]), rel=1e-9, abs=1e-20)
            assert curve["error_pct"][k - 1] == pytest.approx(
                error_percent_of_max_angle(X[:, :4], R[:, :4]), rel=1e-9, abs=1e-12)


def test_curve_explained_variance_on_training_data_equals_ratio() -> None:
    rng = np.random.default_rng(5)
    X = rng.normal(size=(500, 6)) @ rng.normal(size=(6, 6))
    for standardize in (False, True):
        m = PosturalSynergies(standardize=standardize).fit(X)
        curve = reconstruction_curve(m, X, n_joints=6)
        np.testing.assert_allclose(curve["cumulative_explained_variance"],
                                   np.cumsum(m.explained_variance_ratio_), rtol=1e-10)


# -- out of core: moments per recording, reduced ------------------------------------------------
def _recordings(seed: int = 3, n: int = 30, d: int = 12) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    mix = rng.normal(size=(d, d)) * np.linspace(2.0, 0.05, d)[:, None]  # well separated variances
    offset = rng.normal(size=d) * 5.0  # a large mean: raw sums of squares would cancel
    return [rng.normal(size=(int(rng.integers(2, 400)), d)) @ mix + offset for _ in range(n)]


@pytest.mark.parametrize("standardize", [False, True])
def test_moments_fit_equals_the_fit_of_the_stacked_frames(standardize: bool) -> None:
    from synpipe.core.pca import Moments

    parts = _recordings()
    ref = PosturalSynergies(standardize=standardize).fit(np.vstack(parts))
    moments = Moments.reduce([Moments.of(p) for p in parts])
    got = PosturalSynergies(standardize=standardize).fit_moments(moments)
    for name in ("mean_", "scale_", "components_", "explained_variance_", "explained_variance_ratio_"):
        np.testing.assert_allclose(getattr(got, name), getattr(ref, name), rtol=0, atol=1e-10, err_msg=name)


def test_moments_leave_out_unmeasured_frames_and_any_grouping_gives_the_same() -> None:
    from synpipe.core.pca import Moments

    parts = _recordings(n=9)
    parts[2] = parts[2].copy()
    parts[2][[0, 5], 3] = np.nan
    whole = Moments.of(np.vstack(parts))
    tree = Moments.reduce([Moments.of(p) for p in parts])
    chain = Moments.of(parts[0])
    for p in parts[1:]:
        chain = chain + Moments.of(p)
    assert tree.n == whole.n == sum(len(p) for p in parts) - 2
    assert tree.n_unmeasured == chain.n_unmeasured == 2
    for m in (tree, chain):
        np.testing.assert_allclose(m.mean, whole.mean, atol=1e-12)
        np.testing.assert_allclose(m.scatter, whole.scatter, rtol=1e-11, atol=1e-9)
    with pytest.raises(DataError, match="at least one recording"):
        Moments.reduce([])


def test_curve_sums_per_recording_add_up_to_the_curve_of_all_frames() -> None:
    from synpipe.core.pca import CurveSums, reconstruction_curve

    parts = _recordings(n=6)
    nj = 7  # the first 7 features are postures, the rest velocities
    model = PosturalSynergies(standardize=True).fit(np.vstack(parts[:3]))
    total = CurveSums.of(model, parts[3], nj)
    for p in parts[4:]:
        total = total + CurveSums.of(model, p, nj)
    ref = reconstruction_curve(model, np.vstack(parts[3:]), nj)
    got = total.curve()
    assert set(got) == set(ref) == {"mse", "error_pct", "cumulative_explained_variance", "mse_velocity"}
    for k in ref:  # with every synergy kept what is left is rounding (~1e-30): absolute there
        np.testing.assert_allclose(got[k][:-1], ref[k][:-1], rtol=1e-12, err_msg=k)
        np.testing.assert_allclose(got[k][-1], ref[k][-1], rtol=0, atol=1e-10, err_msg=k)
