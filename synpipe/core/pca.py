"""Linear postural synergies (PCA), as in seeds 000, 003 and 004.

The estimator follows scikit-learn's contract: ``__init__`` stores parameters,
``fit`` learns ``mean_``, ``components_`` (the synergy basis Ê, one synergy per
row), ``explained_variance_`` and ``explained_variance_ratio_``; ``transform`` gives
the synergy coefficients α = Ê⁺(c − c̄) and ``inverse_transform`` the posture
ĉ = c̄ + Êα.  The decomposition itself is scikit-learn's PCA with the covariance
eigen-solver (exact, and fast for many frames of few joints).

Out of core: :class:`Moments` holds a recording's sufficient statistics (frame count,
mean, scatter about the mean); moments of any number of recordings combine exactly
(Chan, Golub and LeVeque's pairwise update, stable where raw sums of squares cancel) and
:meth:`PosturalSynergies.fit_moments` gives the same synergies as :meth:`~PosturalSynergies.fit`
on the stacked frames, with memory of one recording plus d × d, whatever the corpus size.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.decomposition import PCA
from sklearn.utils.validation import check_is_fitted

from synpipe.core.checks import checked_input
from synpipe.errors import DataError


@dataclasses.dataclass(frozen=True)
class Moments:
    """Sufficient statistics of frames for PCA: count ``n``, ``mean`` (d,), ``scatter`` (d, d) =
    Σ (x − mean)(x − mean)ᵀ, and ``n_unmeasured``, the frames left out for a non-finite value."""

    n: int
    mean: np.ndarray
    scatter: np.ndarray
    n_unmeasured: int = 0

    @classmethod
    def of(cls, X: np.ndarray) -> Moments:
        """The moments of the finite rows of ``X`` (n_frames, d)."""
        X = np.asarray(X, dtype=np.float64)
        ok = np.isfinite(X).all(axis=1)
        Y = X if ok.all() else X[ok]
        n = Y.shape[0]
        if n == 0:
            return cls(0, np.zeros(X.shape[1]), np.zeros((X.shape[1], X.shape[1])), int((~ok).sum()))
        mean = Y.mean(axis=0)
        Z = Y - mean
        return cls(n, mean, Z.T @ Z, int((~ok).sum()))

    def __add__(self, other: Moments) -> Moments:
        """The moments of both sets of frames (Chan et al. 1979, pairwise)."""
        if other.n == 0:
            return dataclasses.replace(self, n_unmeasured=self.n_unmeasured + other.n_unmeasured)
        if self.n == 0:
            return dataclasses.replace(other, n_unmeasured=self.n_unmeasured + other.n_unmeasured)
        n = self.n + other.n
        delta = other.mean - self.mean
        mean = self.mean + delta * (other.n / n)
        scatter = self.scatter + other.scatter + np.outer(delta, delta) * (self.n * other.n / n)
        return Moments(n, mean, scatter, self.n_unmeasured + other.n_unmeasured)

    @staticmethod
    def reduce(parts: Sequence[Moments]) -> Moments:
        """The moments of all ``parts``, combined in a balanced tree (log depth: the rounding of a
        long chain of updates does not accumulate)."""
        if not parts:
            raise DataError("expected moments of at least one recording, got none")
        level = list(parts)
        while len(level) > 1:
            level = [level[i] + level[i + 1] if i + 1 < len(level) else level[i]
                     for i in range(0, len(level), 2)]
        return level[0]


#: ``format`` of the language-neutral JSON export of a fitted PCA model (``model.json``)
EXPORT_FORMAT = "synpipe-synergies/1"


class PosturalSynergies(TransformerMixin, BaseEstimator):
    """PCA postural synergies.

    Parameters
    ----------
    n_components : int or None
        Synergies kept by ``transform``; None keeps all (``n_features``).
    standardize : bool
        Divide every feature by its training standard deviation before the PCA
        (``scale_``); the synergies are then defined in those units.

    Attributes
    ----------
    mean_ : ndarray, shape (n_features,)
        Zero-offset posture c̄.
    scale_ : ndarray, shape (n_features,)
        Ones unless ``standardize``.
    components_ : ndarray, shape (n_features_kept, n_features)
        All principal directions, orthonormal rows, largest variance first; the
        sign of each is fixed so that its largest-magnitude entry is positive.
    explained_variance_, explained_variance_ratio_ : ndarray, shape (n_features_kept,)
    """

    def __init__(self, n_components: int | None = None, standardize: bool = False) -> None:
        self.n_components = n_components
        self.standardize = standardize

    def __sklearn_tags__(self) -> Any:
        tags = super().__sklearn_tags__()
        tags.input_tags.allow_nan = True  # an unmeasured frame: left out of fit, NaN coefficients
        return tags

    def fit(self, X: np.ndarray, y: object = None) -> PosturalSynergies:
        """Learn the synergies from postures ``X``, shape (n_samples, n_features); rows with an
        unmeasured (NaN) value are left out, as :meth:`fit_moments` leaves them out."""
        X = checked_input(self, X, reset=True, allow_nan=True)
        ok = np.isfinite(X).all(axis=1)
        if not ok.all():
            X = X[ok]
        if X.shape[0] < 2:
            raise DataError(f"expected at least 2 fully measured samples, got {X.shape[0]}")
        self.mean_ = X.mean(axis=0)
        if self.standardize:
            sd = X.std(axis=0)
            self.scale_ = np.where(sd > 0, sd, 1.0)
        else:
            self.scale_ = np.ones(X.shape[1])
        Z = (X - self.mean_) / self.scale_
        pca = PCA(svd_solver="covariance_eigh").fit(Z)
        self._set_basis(pca.components_, pca.explained_variance_, pca.explained_variance_ratio_)
        return self

    def fit_moments(self, m: Moments) -> PosturalSynergies:
        """Learn the synergies from the :class:`Moments` of the frames: the result of :meth:`fit` on
        those frames (to rounding), without them.

        The same decomposition as scikit-learn's ``covariance_eigh`` solver: the eigenvectors of
        the (standardised) covariance, negative eigenvalues of rounding set to 0, components in
        decreasing order of variance with the largest entry of each positive.
        """
        if m.n < 2:
            raise DataError(f"expected at least 2 samples, got {m.n}")
        self.mean_ = m.mean.copy()
        if self.standardize:
            sd = np.sqrt(np.clip(np.diag(m.scatter), 0.0, None) / m.n)  # np.std, ddof 0
            self.scale_ = np.where(sd > 0, sd, 1.0)
        else:
            self.scale_ = np.ones(m.mean.shape[0])
        cov = m.scatter / np.outer(self.scale_, self.scale_) / (m.n - 1)
        vals, vecs = np.linalg.eigh((cov + cov.T) / 2)
        vals = np.clip(vals[::-1], 0.0, None)
        total = vals.sum()
        self._set_basis(vecs[:, ::-1].T, vals, vals / total if total > 0 else np.zeros_like(vals))
        self.n_features_in_ = m.mean.shape[0]
        return self

    def _set_basis(self, comp: np.ndarray, variance: np.ndarray, ratio: np.ndarray) -> None:
        flip = np.sign(comp[np.arange(comp.shape[0]), np.argmax(np.abs(comp), axis=1)])
        self.components_ = comp * flip[:, None]
        self.explained_variance_ = variance
        self.explained_variance_ratio_ = ratio

    @classmethod
    def from_arrays(cls, *, mean: np.ndarray, scale: np.ndarray, components: np.ndarray,
                    explained_variance: np.ndarray,
                    explained_variance_ratio: np.ndarray) -> PosturalSynergies:
        """A fitted model from stored arrays (the inverse of saving its attributes)."""
        m = cls(standardize=bool(np.any(np.asarray(scale) != 1)))
        m.mean_, m.scale_ = np.asarray(mean), np.asarray(scale)
        m.components_ = np.asarray(components)
        m.explained_variance_ = np.asarray(explained_variance)
        m.explained_variance_ratio_ = np.asarray(explained_variance_ratio)
        m.n_features_in_ = m.mean_.shape[0]
        return m

    @classmethod
    def from_json(cls, doc: dict[str, Any]) -> PosturalSynergies:
        """The model of a ``synpipe-synergies/1`` export (``reports/<name>/models/<dataset>.<model>.json``,
        as ``fit`` writes it): its ``n_synergies`` components, mean and scale."""
        fmt = doc.get("format") if isinstance(doc, dict) else None
        if fmt != EXPORT_FORMAT:
            raise DataError(f"expected a {EXPORT_FORMAT} export, got format {fmt!r}")
        try:
            k = int(doc["n_synergies"])
            comp = np.asarray(doc["components"], dtype=np.float64)[:k]
            mean = np.asarray(doc["mean"], dtype=np.float64)
            scale = np.asarray(doc["scale"], dtype=np.float64)
            var = np.asarray(doc["explained_variance"], dtype=np.float64)[:k]
            ratio = np.asarray(doc["explained_variance_ratio"], dtype=np.float64)[:k]
        except (KeyError, TypeError, ValueError) as exc:
            raise DataError(f"expected a complete {EXPORT_FORMAT} export, got one without {exc}") from None
        if comp.ndim != 2 or comp.shape[1] != mean.shape[0] or scale.shape != mean.shape:
            raise DataError(f"expected components of shape (k, {mean.shape[0]}) and a scale per feature, "
                            f"got {comp.shape} and {scale.shape}")
        return cls.from_arrays(mean=mean, scale=scale, components=comp, explained_variance=var,
                               explained_variance_ratio=ratio)

    def posture_basis(self, k: int, n_joints: int) -> np.ndarray:
        """The posture part of the first ``k`` synergies in feature units, shape (k, n_joints)."""
        return self.components_[:k, :n_joints] * self.scale_[:n_joints]

    def _basis(self, k: int | None) -> np.ndarray:
        k = self.n_components if k is None else k
        return self.components_ if k is None else self.components_[:k]

    def projection(self, n_components: int | None = None) -> np.ndarray:
        """Ê⁺ᵀ, shape (n_features, k): α = ((c − c̄) / scale) @ projection, what :meth:`transform`
        computes; for many small inputs (the frames of each recording) compute it once."""
        check_is_fitted(self, "components_")
        return np.linalg.pinv(self._basis(n_components).T).T

    def transform(self, X: np.ndarray, n_components: int | None = None) -> np.ndarray:
        """Synergy coefficients α = Ê⁺(c − c̄), shape (n_samples, k); NaN for a frame with an
        unmeasured value."""
        check_is_fitted(self, "components_")
        X = checked_input(self, X, reset=False, allow_nan=True)
        return self.project(X, self.projection(n_components))

    def project(self, X: np.ndarray, projection: np.ndarray) -> np.ndarray:
        """:meth:`transform` with a :meth:`projection` computed beforehand and without the input
        checks: for many small inputs already checked (the frames of each stored recording)."""
        return ((X - self.mean_) / self.scale_) @ projection

    def inverse_transform(self, A: np.ndarray) -> np.ndarray:
        """Postures ĉ = c̄ + Êα from coefficients (one column per synergy, at most
        ``components_``' rows), shape (n_samples, n_features)."""
        check_is_fitted(self, "components_")
        try:
            A = np.asarray(A, dtype=np.float64)
        except (TypeError, ValueError):
            raise DataError(f"expected coefficients as a numeric array, got {type(A).__name__}") from None
        if A.ndim != 2 or A.shape[1] > self.components_.shape[0]:
            raise DataError(f"expected coefficients of shape (n, k <= {self.components_.shape[0]}), "
                            f"got {A.shape}")
        E = self.components_[: A.shape[1]].T
        return (A @ E.T) * self.scale_ + self.mean_

    def score(self, X: np.ndarray, y: object = None) -> float:
        """The negative mean squared reconstruction error of ``X`` from ``n_components`` synergies
        (all when None), over its fully measured frames: larger is better, as scikit-learn's
        model selection (``GridSearchCV``, ``cross_val_score``) expects."""
        X = checked_input(self, X, reset=False, allow_nan=True)
        X = X[np.isfinite(X).all(axis=1)]
        if X.shape[0] == 0:
            raise DataError("expected at least one fully measured sample to score, got none")
        k = self.components_.shape[0] if self.n_components is None else int(self.n_components)
        return -float(np.mean((self.reconstruct(X, k) - X) ** 2))

    def reconstruct(self, X: np.ndarray, n_components: int) -> np.ndarray:
        """Projection of ``X`` onto the first ``n_components`` synergies."""
        return self.inverse_transform(self.transform(X, n_components))


def n_for_variance(ratio: np.ndarray, threshold: float) -> int:
    """Fewest components whose cumulative explained variance reaches ``threshold``."""
    cum = np.cumsum(ratio)
    return int(min(np.searchsorted(cum, threshold - 1e-12) + 1, ratio.shape[0]))


def synergy_ranges(mean: np.ndarray, components: np.ndarray, lo: np.ndarray,
                   hi: np.ndarray) -> np.ndarray:
    """Coefficient range of each synergy that keeps c̄ + α·e_i inside the joint limits.

    The minimum and maximum configuration of a synergy (seed 003, 3.2) are the
    postures at the ends of this range.

    Parameters
    ----------
    mean : ndarray, shape (n_joints,)
        Zero-offset posture c̄ in rad.
    components : ndarray, shape (k, n_joints)
        Synergy directions, in rad per unit coefficient.
    lo, hi : ndarray, shape (n_joints,)
        Joint limits in rad (±inf where unknown).

    Returns
    -------
    ranges : ndarray, shape (k, 2)
        (α_min, α_max); NaN where c̄ itself violates a limit.
    """
    out = np.empty((components.shape[0], 2))
    inside = np.all((mean >= lo) & (mean <= hi))
    for i, e in enumerate(components):
        with np.errstate(divide="ignore", invalid="ignore"):
            a_hi = np.where(e > 0, (hi - mean) / e, np.where(e < 0, (lo - mean) / e, np.inf))
            a_lo = np.where(e > 0, (lo - mean) / e, np.where(e < 0, (hi - mean) / e, -np.inf))
        out[i] = (np.max(a_lo), np.min(a_hi)) if inside else (np.nan, np.nan)
    return out


def synergy_extremes(mean: np.ndarray, components: np.ndarray,
                     ranges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Minimum and maximum configuration of each synergy (seed 003, 3.2).

    Parameters
    ----------
    mean : ndarray, shape (n_joints,)
    components : ndarray, shape (k, n_joints)
    ranges : ndarray, shape (k, 2)
        From :func:`synergy_ranges`; ±inf where a direction is unbounded.

    Returns
    -------
    lo_conf, hi_conf : ndarray, shape (k, n_joints)
        ``mean + alpha_min e_i`` and ``mean + alpha_max e_i`` (NaN or ±inf entries where
        the range is NaN or unbounded).
    """
    with np.errstate(invalid="ignore"):
        lo_conf = mean + ranges[:, :1] * components
        hi_conf = mean + ranges[:, 1:] * components
    return lo_conf, hi_conf


def reconstruction_curve(model: PosturalSynergies, X: np.ndarray,
                         n_joints: int) -> dict[str, np.ndarray]:
    """Reconstruction errors of ``X`` from k = 1 .. n_components synergies, in one pass.

    The coefficients are computed once; the reconstruction from k synergies is that
    from k - 1 plus one rank-one term, so the whole curve costs about one projection
    rather than n_components of them.

    Parameters
    ----------
    X : ndarray, shape (n_samples, n_features)
        The first ``n_joints`` features are postures (angles in rad or positions
        in m), any further ones their velocities.

    Returns
    -------
    dict of ndarray, each shape (n_components,)
        ``mse`` (units²) and ``error_pct`` (100·RMSE / max|x|) of the postures,
        ``mse_velocity`` when ``X`` has velocity features, and
        ``cumulative_explained_variance``: 1 − SSE_k / SST of ``X`` about the model's
        mean, in the model's (possibly standardised) feature space, so on the
        training data it equals the cumulative ``explained_variance_ratio_``.
    """
    return CurveSums.of(model, X, n_joints).curve()


@dataclasses.dataclass(frozen=True)
class CurveSums:
    """The additive parts of :func:`reconstruction_curve` over some frames: computed per
    recording (a task each) and summed, the curve of a whole split streams through memory.

    ``sse_posture``, ``sse_velocity``, ``sse_scaled``: sums of squared residuals per k (posture
    and velocity in feature units, all features in the model's scaled space); ``sst``: the scaled
    squares about the model's mean; ``n`` frames, ``peak`` max |posture|.
    """

    n: int
    n_joints: int
    n_features: int
    peak: float
    sst: float
    sse_posture: np.ndarray
    sse_velocity: np.ndarray
    sse_scaled: np.ndarray

    @classmethod
    def of(cls, model: PosturalSynergies, X: np.ndarray, n_joints: int) -> CurveSums:
        X = np.asarray(X, dtype=np.float64)
        n = model.components_.shape[0]
        A = model.transform(X, n)
        resid = X - model.mean_  # in feature units
        peak = float(np.max(np.abs(X[:, :n_joints]))) if X.shape[0] else 0.0
        sse_p, sse_v, sse_s = np.empty(n), np.zeros(n), np.empty(n)
        sst = float(np.sum((resid / model.scale_) ** 2))
        for k in range(n):
            resid -= np.outer(A[:, k], model.components_[k] * model.scale_)
            sse_s[k] = float(np.sum((resid / model.scale_) ** 2))
            sse_p[k] = float(np.sum(resid[:, :n_joints] ** 2))
            if X.shape[1] > n_joints:
                sse_v[k] = float(np.sum(resid[:, n_joints:] ** 2))
        return cls(X.shape[0], n_joints, X.shape[1], peak, sst, sse_p, sse_v, sse_s)

    def __add__(self, other: CurveSums) -> CurveSums:
        return CurveSums(self.n + other.n, self.n_joints, self.n_features, max(self.peak, other.peak),
                         self.sst + other.sst, self.sse_posture + other.sse_posture,
                         self.sse_velocity + other.sse_velocity, self.sse_scaled + other.sse_scaled)

    def curve(self) -> dict[str, np.ndarray]:
        """The :func:`reconstruction_curve` of the frames summed."""
        if self.n == 0:
            raise DataError("expected at least one measured frame, got none")
        mse = self.sse_posture / (self.n * self.n_joints)
        out = {"mse": mse,
               "error_pct": 100.0 * np.sqrt(mse) / self.peak if self.peak > 0 else np.full_like(mse, np.nan),
               "cumulative_explained_variance": 1.0 - self.sse_scaled / self.sst if self.sst > 0
               else np.full_like(mse, np.nan)}
        if self.n_features > self.n_joints:
            out["mse_velocity"] = self.sse_velocity / (self.n * (self.n_features - self.n_joints))
        return out
