"""The synergy models as scikit-learn estimators: the estimator checks, model selection on their
``score``, a transform -> inverse_transform round trip per kind, and reloading the exports."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from sklearn.model_selection import GridSearchCV, cross_val_score
from sklearn.utils.estimator_checks import parametrize_with_checks

from synpipe.core.gplvm import SynergyGPLVM
from synpipe.core.manipulation import ManipulationSynergies, fit_manipulation_synergies
from synpipe.core.mfpca import MFPCA
from synpipe.core.pca import EXPORT_FORMAT, PosturalSynergies
from synpipe.core.vae import SynergyAE, SynergyCVAE, SynergyVAE
from synpipe.errors import DataError

TINY = {"n_latent": 2, "epochs": 3, "hidden": (8,), "rbf_units": 4}

#: a CVAE encodes a posture *given its condition*: scikit-learn's checks call ``transform(X)``
#: without one, which it refuses (the conditions go in as ``y`` to ``fit``, as ``c`` after)
_NEEDS_CONDITIONS = "transform(X) without the condition c is undefined for a conditional VAE"
CVAE_EXPECTED = {name: _NEEDS_CONDITIONS for name in (
    "check_estimators_dtypes", "check_dtype_object", "check_estimators_pickle",
    "check_f_contiguous_array_estimator", "check_transformer_data_not_an_array",
    "check_transformer_general", "check_transformer_preserve_dtypes",
    "check_methods_sample_order_invariance", "check_methods_subset_invariance",
    "check_dict_unchanged", "check_fit_idempotent")}


def _expected(estimator: object) -> dict[str, str]:
    return CVAE_EXPECTED if isinstance(estimator, SynergyCVAE) else {}


@parametrize_with_checks([PosturalSynergies(), PosturalSynergies(n_components=2, standardize=True),
                          SynergyAE(**TINY), SynergyVAE(**TINY), SynergyCVAE(**TINY),
                          SynergyGPLVM(n_latent=1, epochs=3)],
                         expected_failed_checks=_expected)
def test_scikit_learn_estimator_checks(estimator, check) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check(estimator)


def _postures(n: int = 120, d: int = 6, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    latent = rng.standard_normal((n, 2))
    return latent @ rng.standard_normal((2, d)) + 0.05 * rng.standard_normal((n, d))


def test_grid_search_and_cross_validation_use_the_reconstruction_score() -> None:
    X = _postures()
    search = GridSearchCV(PosturalSynergies(), {"n_components": [1, 2, 4]}, cv=3).fit(X)
    # more synergies reconstruct better: the score (negative MSE) picks the most
    assert search.best_params_ == {"n_components": 4}
    scores = cross_val_score(SynergyAE(n_latent=2, epochs=20, hidden=(16,), rbf_units=8), X, cv=3)
    assert scores.shape == (3,) and np.all(scores < 0) and np.all(np.isfinite(scores))
    assert PosturalSynergies(n_components=2).fit(X).score(X) == pytest.approx(
        -np.mean((PosturalSynergies().fit(X).reconstruct(X, 2) - X) ** 2))


@pytest.mark.parametrize("model", [PosturalSynergies(n_components=2), SynergyAE(n_latent=2, epochs=300,
                                                                               hidden=(16,), rbf_units=8),
                                   SynergyVAE(n_latent=2, epochs=300, hidden=(16,), rbf_units=8),
                                   SynergyGPLVM(n_latent=2, epochs=40)])
def test_transform_then_inverse_transform_reconstructs(model) -> None:
    X = _postures()
    Z = model.fit(X).transform(X)
    assert Z.shape == (X.shape[0], 2)
    err = np.mean((model.inverse_transform(Z) - X) ** 2)
    # two latent dimensions hold nearly all the variance of these postures: far better than the
    # mean posture (whose error is the variance), even for a briefly trained VAE
    assert err < 0.5 * np.var(X, axis=0).mean(), err


def test_cvae_round_trip_with_conditions_as_y() -> None:
    X = _postures()
    y = np.repeat(np.eye(2), X.shape[0] // 2, axis=0)  # two grasp types
    m = SynergyCVAE(n_latent=2, epochs=300, hidden=(16,), rbf_units=8).fit(X, y)
    assert m.n_conditions_in_ == 2
    err = np.mean((m.inverse_transform(m.transform(X, y), y) - X) ** 2)
    assert err < 0.5 * np.var(X, axis=0).mean(), err
    assert m.score(X, y) == pytest.approx(-m.mse(X, y))


def test_mfpca_is_an_estimator_and_round_trips_its_curves() -> None:
    rng = np.random.default_rng(1)
    t = np.linspace(0, 1, 25)
    X = (rng.standard_normal((12, 1, 1)) * np.sin(np.pi * t) + rng.standard_normal((12, 1, 1))
         * np.cos(np.pi * t)) * np.ones((1, 3, 1))
    m = MFPCA(n_components=2)
    assert m.get_params()["n_components"] == 2 and m.set_params(method="stacked") is m
    m.fit(X)
    np.testing.assert_allclose(m.inverse_transform(m.transform(X)), X, atol=1e-8)
    assert m.score(X) == pytest.approx(0.0, abs=1e-12)
    back = MFPCA.from_json(json.loads(json.dumps(m.to_json())))
    np.testing.assert_allclose(back.transform(X), m.transform(X))


def test_manipulation_synergies_round_trip_and_reload_from_their_export() -> None:
    rng = np.random.default_rng(2)
    C = rng.standard_normal((10, 2)) @ rng.standard_normal((2, 5))  # grasps in a 2-D space
    M = C[[0, 0, 1, 1]] + 0.1 * rng.standard_normal((4, 5))
    model = fit_manipulation_synergies(C, M, np.array([0, 0, 1, 1]), n_grasp=2, n_manip=2)
    # alpha -> posture: the two grasp synergies hold these grasps exactly (eqs. 3, 4)
    np.testing.assert_allclose(model.mean + model.alpha(C) @ model.E.T, C, atol=1e-10)
    np.testing.assert_allclose(model.grasp_reconstruction(C), C, atol=1e-10)
    back = ManipulationSynergies.from_json(json.loads(json.dumps(model.to_json())))
    np.testing.assert_allclose(back.alpha(C), model.alpha(C))


def test_postural_synergies_reload_from_the_report_export() -> None:
    X = _postures()
    m = PosturalSynergies().fit(X)
    k = 2  # what fit writes to model.json (the models/ export of the report)
    doc = {"format": EXPORT_FORMAT, "n_synergies": k, "mean": m.mean_.tolist(), "scale": m.scale_.tolist(),
           "components": m.components_[:k].tolist(),
           "explained_variance": m.explained_variance_.tolist(),
           "explained_variance_ratio": m.explained_variance_ratio_.tolist()}
    back = PosturalSynergies.from_json(json.loads(json.dumps(doc)))
    np.testing.assert_allclose(back.transform(X), m.transform(X, k))
    np.testing.assert_allclose(back.inverse_transform(back.transform(X)), m.reconstruct(X, k))
    with pytest.raises(DataError, match=r"expected a synpipe-synergies/1 export, got format 'other/1'"):
        PosturalSynergies.from_json({**doc, "format": "other/1"})


def test_no_rows_after_fit_give_no_coefficients() -> None:
    """A recording with no fully measured frame adds nothing to the test errors, as before."""
    X = _postures()
    for m in (PosturalSynergies().fit(X), SynergyAE(**TINY).fit(X)):
        assert m.transform(np.zeros((0, X.shape[1]))).shape[0] == 0
