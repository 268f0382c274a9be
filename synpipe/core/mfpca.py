"""Multivariate functional PCA (MFPCA) of time-aligned joint trajectories (seed 004, 2.5).

Every recording ``i`` is a vector of curves :math:`m_i(t) = (m_i^{(1)}(t), \\dots, m_i^{(p)}(t))`, one
per joint, sampled on a common grid ``t`` (eq. 10).  The Karhunen-Loève expansion (eq. 11)

.. math:: m_i(t) = \\mu(t) + \\sum_k \\xi_{ik} \\varphi_k(t)

splits it into the mean functions :math:`\\mu` (``mean_``), the multivariate eigenfunctions
:math:`\\varphi_k` (``eigenfunctions_``, the arm synergies) and the scores :math:`\\xi_{ik}`.

Inner product and weights
-------------------------
Both methods use the same weighted inner product of multivariate curves,

.. math:: \\langle f, g \\rangle_w = \\sum_j w_j \\int f_j(t) g_j(t) \\, dt,

with the integral taken by the trapezoid rule on ``t`` (non-uniform grids are fine).  The joint
weights :math:`w_j` are ``"unit"`` (all 1), ``"inverse_variance"`` (:math:`w_j = 1 / \\int
\\widehat{\\mathrm{Var}}(m^{(j)}(t)) dt`, the training data's integrated variance of joint ``j``, so
every joint carries the same total variance 1 and the total is ``n_joints``) or explicit positive
numbers.  The covariance operator is :math:`(\\Gamma f)_j(s) = \\sum_k w_k \\int C_{jk}(s, t) f_k(t) dt`
with the sample covariance :math:`C` (divisor ``n - 1``); it is self-adjoint in
:math:`\\langle\\cdot,\\cdot\\rangle_w`, its eigenvalues are ``eigenvalues_``, its eigenfunctions are
orthonormal in :math:`\\langle\\cdot,\\cdot\\rangle_w` and the scores are
:math:`\\xi_{ik} = \\langle m_i - \\mu, \\varphi_k \\rangle_w`.  ``explained_variance_ratio_`` divides by
the total weighted variance of the data, :math:`\\sum_j w_j \\int \\widehat{\\mathrm{Var}}(m^{(j)}) dt`.

Methods
-------
``"stacked"``
    The approach cited by seed 004 (its ref. 29): the joints' curves are concatenated into one
    long vector and one functional PCA is done.  Discretised, with the diagonal matrix ``D`` of
    joint weight × trapezoid weight per stacked sample, the eigenproblem :math:`C D \\varphi =
    \\lambda \\varphi` is symmetrised to :math:`D^{1/2} C D^{1/2} u = \\lambda u` (solved as an SVD of
    the centred data times :math:`D^{1/2}`) and mapped back, :math:`\\varphi = D^{-1/2} u`.
``"happ_greven"`` (default)
    Happ & Greven (2018), "Multivariate functional principal component analysis for data
    observed on different domains", JASA 113(522), 649-659 (seed 004's ref. 31).  A univariate
    FPCA per joint (eigenfunctions :math:`\\phi^{(j)}_m`, scores :math:`\\rho^{(j)}_{im}`, truncated at
    ``univariate_threshold`` of that joint's variance, or all non-zero components when None),
    then an eigen-analysis of the covariance of the concatenated weighted scores
    :math:`Z = [w_1^{1/2} \\rho^{(1)}, \\dots, w_p^{1/2} \\rho^{(p)}]` with eigenvectors :math:`c_k`, and
    the multivariate eigenfunctions :math:`\\varphi_k^{(j)} = w_j^{-1/2} \\sum_m [c_k]^{(j)}_m
    \\phi^{(j)}_m`.

With all univariate components kept the two methods solve the same eigenproblem and agree (for
any weights; tested).  ``"happ_greven"`` with ``"inverse_variance"`` weights is the default
because joints in different units or of very different ranges of motion (a shoulder and a wrist,
radians and metres) then have comparable influence instead of the largest joint dominating the
synergies, because per-joint truncation removes the high-order noise components of each joint
before the joint analysis (and makes that eigenproblem small: at most ``n_joints * (n - 1)``
instead of ``n_joints * N``), and because the per-joint step does not need a common grid across
joints (this API takes one grid, as the pipeline resamples all joints onto it).

Signs are deterministic: each eigenfunction is flipped so that its largest-magnitude value (the
first one, over joints then time, of those within 1e-8 relative of the maximum) is positive.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, TransformerMixin

from synpipe.errors import DataError

__all__ = ["METHODS", "WEIGHTS", "MFPCA", "trapezoid_weights"]

#: Decomposition methods, see the module docstring.
METHODS: tuple[str, ...] = ("happ_greven", "stacked")
#: Named joint weightings, see the module docstring.
WEIGHTS: tuple[str, ...] = ("inverse_variance", "unit")

Array = NDArray[np.float64]


def trapezoid_weights(t: ArrayLike) -> Array:
    """Trapezoid quadrature weights ``q`` on a grid, so that ``q @ f(t) ≈ ∫ f dt``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Strictly increasing grid, N >= 2.

    Returns
    -------
    q : ndarray, shape (N,)
        Positive weights summing to ``t[-1] - t[0]``.

    Raises
    ------
    DataError
        For a grid that is not 1-D, has fewer than 2 points, is not finite or not strictly
        increasing.
    """
    g = np.asarray(t, dtype=np.float64)
    if g.ndim != 1 or g.shape[0] < 2:
        raise DataError(f"expected a 1-D time grid of at least 2 points, got shape {g.shape}")
    if not np.all(np.isfinite(g)):
        raise DataError("expected a finite time grid, got NaN or inf values")
    dt = np.diff(g)
    if np.any(dt <= 0):
        raise DataError(f"expected a strictly increasing time grid, got a step of {float(dt.min()):g}")
    q = np.zeros_like(g)
    q[:-1] += dt / 2
    q[1:] += dt / 2
    return q


def _rank_tol(s2: Array, shape: tuple[int, int]) -> float:
    """Eigenvalues at or below this are numerically zero (as in numpy's matrix_rank)."""
    if s2.size == 0:
        return 0.0
    return float(s2.max()) * max(shape) * float(np.finfo(np.float64).eps)


def _n_for_ratio(ratio: Array, threshold: float) -> int:
    """Fewest leading components whose cumulative ratio reaches ``threshold`` (all for 1.0)."""
    if threshold >= 1.0:
        return int(ratio.shape[0])
    cum = np.cumsum(ratio)
    return int(min(np.searchsorted(cum, threshold - 1e-12) + 1, ratio.shape[0]))


def _fix_signs(phi: Array) -> Array:
    """Flip each row of ``phi`` (shape (K, ...)) so that its largest-magnitude entry is positive."""
    flat = phi.reshape(phi.shape[0], -1)
    a = np.abs(flat)
    first = np.argmax(a >= (1 - 1e-8) * a.max(axis=1, keepdims=True), axis=1)
    sign = np.where(flat[np.arange(flat.shape[0]), first] < 0, -1.0, 1.0)
    out: Array = phi * sign.reshape((-1,) + (1,) * (phi.ndim - 1))
    return out


class MFPCA(TransformerMixin, BaseEstimator):
    """Multivariate functional PCA of curves on a common grid.

    Parameters
    ----------
    method : {"happ_greven", "stacked"}
        Decomposition, see the module docstring.
    variance_threshold : float
        In (0, 1]: ``n_components_`` is the fewest leading components whose explained variance
        ratio sums to at least this (1.0 keeps all available components).  Ignored when
        ``n_components`` is given.
    n_components : int or None
        Fixed number of components kept, >= 1 and at most the number available.
    weights : {"inverse_variance", "unit"} or sequence of float
        Joint weights of the inner product; a sequence gives one positive weight per joint.
    univariate_threshold : float or None
        ``"happ_greven"`` only: the univariate FPCA of each joint keeps the fewest components
        explaining at least this fraction, in (0, 1], of that joint's variance; None keeps all
        non-zero components (then the result equals ``"stacked"``).

    Attributes
    ----------
    t_ : ndarray, shape (N,)
        Grid of the training curves.
    mean_ : ndarray, shape (n_joints, N)
        Mean function of each joint.
    weights_ : ndarray, shape (n_joints,)
        Joint weights used in the inner product.
    eigenfunctions_ : ndarray, shape (K, n_joints, N)
        Leading eigenfunctions, orthonormal in the weighted inner product, decreasing eigenvalue.
    eigenvalues_ : ndarray, shape (K,)
        Their eigenvalues (score variances, divisor n - 1).
    explained_variance_ratio_ : ndarray, shape (n_available,)
        Eigenvalue over total weighted variance, for every available (non-zero) component.
    n_components_ : int
        K, from ``n_components`` or ``variance_threshold``.
    scores_ : ndarray, shape (n_recordings, K)
        Scores of the training recordings.
    total_variance_ : float
        Total weighted variance of the training data.
    univariate_n_components_ : ndarray of int, shape (n_joints,)
        ``"happ_greven"``: univariate components kept per joint; ``"stacked"``: empty.
    """

    def __init__(self, method: str = "happ_greven", variance_threshold: float = 0.9,
                 n_components: int | None = None,
                 weights: str | Sequence[float] | NDArray[np.floating[Any]] = "inverse_variance",
                 univariate_threshold: float | None = None) -> None:
        # stored as given and checked by fit (scikit-learn's contract: get_params / set_params)
        self.method = method
        self.variance_threshold = variance_threshold
        self.n_components = n_components
        self.weights = weights
        self.univariate_threshold = univariate_threshold

    def _check_params(self) -> None:
        method, variance_threshold, n_components = self.method, self.variance_threshold, self.n_components
        univariate_threshold, weights = self.univariate_threshold, self.weights
        if method not in METHODS:
            raise DataError(f"expected method in {METHODS}, got {method!r}")
        if not 0.0 < float(variance_threshold) <= 1.0:
            raise DataError(f"expected variance_threshold in (0, 1], got {variance_threshold}")
        if n_components is not None and (isinstance(n_components, bool)
                                         or int(n_components) != n_components or n_components < 1):
            raise DataError(f"expected n_components >= 1 or None, got {n_components}")
        if univariate_threshold is not None and not 0.0 < float(univariate_threshold) <= 1.0:
            raise DataError(f"expected univariate_threshold in (0, 1] or None, got {univariate_threshold}")
        if isinstance(weights, str):
            if weights not in WEIGHTS:
                raise DataError(f"expected weights in {WEIGHTS} or one positive number per joint, "
                                 f"got {weights!r}")
        else:
            w = np.asarray(weights, dtype=np.float64)
            if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)) or np.any(w <= 0):
                raise DataError(f"expected weights to be positive finite numbers, one per joint, "
                                 f"got {np.asarray(weights).tolist()}")

    # ------------------------------------------------------------------ fitting

    def fit(self, X: ArrayLike, t: ArrayLike | None = None) -> MFPCA:
        """Learn mean functions and eigenfunctions from curves.

        Parameters
        ----------
        X : array_like, shape (n_recordings, n_joints, N)
            Time-aligned recordings on the common grid ``t``; n_recordings >= 2.
        t : array_like, shape (N,), optional
            Strictly increasing grid; default ``linspace(0, 1, N)``.

        Returns
        -------
        self : MFPCA

        Raises
        ------
        DataError
            For input of the wrong shape, fewer than 2 recordings, NaN or inf values, a bad grid,
            a joint without variance under ``"inverse_variance"`` weights, no variance at all, or
            more ``n_components`` than available, and for a bad parameter.
        """
        self._check_params()
        Xa = np.asarray(X, dtype=np.float64)
        if Xa.ndim != 3:
            raise DataError(f"expected curves of shape (n_recordings, n_joints, N), got ndim {Xa.ndim}")
        n, p, N = Xa.shape
        if n < 2:
            raise DataError(f"expected at least 2 recordings, got {n}")
        if p < 1 or N < 2:
            raise DataError(f"expected at least 1 joint and 2 grid points, got shape {Xa.shape}")
        if not np.all(np.isfinite(Xa)):
            raise DataError("expected finite curve values, got NaN or inf values")
        grid = np.linspace(0.0, 1.0, N) if t is None else np.asarray(t, dtype=np.float64)
        if grid.shape != (N,):
            raise DataError(f"expected a grid of shape ({N},) matching the curves, got {grid.shape}")
        q = trapezoid_weights(grid)

        mean = Xa.mean(axis=0)
        Y = Xa - mean
        joint_var = (Y**2).sum(axis=0) @ q / (n - 1)  # (p,) integrated variance of each joint
        w = self._joint_weights(joint_var, p)
        total = float(w @ joint_var)
        if not total > 0:
            raise DataError("expected curves that vary across recordings, got zero variance")

        if self.method == "stacked":
            phi, lam = self._fit_stacked(Y, q, w)
            self.univariate_n_components_ = np.zeros(0, dtype=np.int64)
        else:
            phi, lam, m_j = self._fit_happ_greven(Y, q, w)
            self.univariate_n_components_ = m_j
        if lam.size == 0:
            raise DataError("expected curves that vary across recordings, got zero variance")
        ratio = lam / total
        if self.n_components is not None:
            if int(self.n_components) > lam.size:
                raise DataError(f"expected n_components <= {lam.size} available components, "
                                 f"got {self.n_components}")
            k = int(self.n_components)
        else:
            k = _n_for_ratio(ratio, float(self.variance_threshold))

        self.t_ = grid
        self._q = q
        self.mean_ = mean
        self.weights_ = w
        self.total_variance_ = total
        self.explained_variance_ratio_ = ratio
        self.n_components_ = k
        self.eigenvalues_ = lam[:k].copy()
        self.eigenfunctions_ = _fix_signs(phi[:k])
        self.scores_ = self.transform(Xa)
        return self

    def fit_transform(self, X: ArrayLike, t: ArrayLike | None = None) -> Array:
        """``fit(X, t)`` and return the training scores, shape (n_recordings, K)."""
        return self.fit(X, t).scores_

    def score(self, X: ArrayLike, y: object = None) -> float:
        """The negative mean squared reconstruction error of the curves ``X`` (n, n_joints, N) from
        the ``n_components_`` kept components: larger is better, as scikit-learn's model
        selection expects."""
        Xa = np.asarray(X, dtype=np.float64)
        return -float(np.mean((self.inverse_transform(self.transform(Xa)) - Xa) ** 2))

    def _joint_weights(self, joint_var: Array, p: int) -> Array:
        if isinstance(self.weights, str):
            if self.weights == "unit":
                return np.ones(p)
            if np.any(joint_var <= 0):
                j = int(np.argmax(joint_var <= 0))
                raise DataError(f"expected every joint to vary for inverse_variance weights, "
                                 f"got zero variance in joint {j}")
            out: Array = 1.0 / joint_var
            return out
        w = np.asarray(self.weights, dtype=np.float64)
        if w.shape != (p,):
            raise DataError(f"expected {p} joint weights, got {w.shape[0]}")
        return w

    @staticmethod
    def _fit_stacked(Y: Array, q: Array, w: Array) -> tuple[Array, Array]:
        """Eigenfunctions (n_avail, p, N) and eigenvalues of D^{1/2} C D^{1/2}, mapped back."""
        n, p, N = Y.shape
        sd = np.sqrt(np.kron(w, q))  # (p*N,) D^{1/2}, joint-major like Y.reshape
        A = Y.reshape(n, p * N) * sd / np.sqrt(n - 1)
        _, s, vt = np.linalg.svd(A, full_matrices=False)
        lam = s**2
        keep = lam > _rank_tol(lam, A.shape)
        phi = (vt[keep] / sd).reshape(-1, p, N)
        return phi, lam[keep]

    def _fit_happ_greven(self, Y: Array, q: Array, w: Array) -> tuple[Array, Array, NDArray[np.int64]]:
        """Univariate FPCA per joint, then PCA of the weighted concatenated scores."""
        n, p, N = Y.shape
        sq = np.sqrt(q)
        basis: list[Array] = []  # per joint (M_j, N), orthonormal in the q inner product
        blocks: list[Array] = []  # per joint (n, M_j) weighted scores w_j^{1/2} rho^{(j)}
        m_j = np.zeros(p, dtype=np.int64)
        for j in range(p):
            A = Y[:, j, :] * sq / np.sqrt(n - 1)
            _, s, vt = np.linalg.svd(A, full_matrices=False)
            lam = s**2
            m = int(np.count_nonzero(lam > _rank_tol(lam, A.shape)))
            if self.univariate_threshold is not None and m > 0:
                m = min(m, _n_for_ratio(lam / lam.sum(), float(self.univariate_threshold)))
            phi_j = vt[:m] / sq
            basis.append(phi_j)
            blocks.append(np.sqrt(w[j]) * ((Y[:, j, :] * q) @ phi_j.T))
            m_j[j] = m
        Z = np.concatenate(blocks, axis=1) / np.sqrt(n - 1)
        if Z.shape[1] == 0:
            return np.zeros((0, p, N)), np.zeros(0), m_j
        _, s, ct = np.linalg.svd(Z, full_matrices=False)
        lam = s**2
        keep = lam > _rank_tol(lam, Z.shape)
        c = ct[keep]  # (K, M+)
        phi = np.empty((c.shape[0], p, N))
        start = 0
        for j in range(p):
            stop = start + int(m_j[j])
            phi[:, j, :] = (c[:, start:stop] @ basis[j]) / np.sqrt(w[j])
            start = stop
        return phi, lam[keep], m_j

    # ------------------------------------------------------------------ using a fit

    def _check_fitted(self) -> None:
        if not hasattr(self, "eigenfunctions_"):
            raise RuntimeError("MFPCA is not fitted; call fit() or from_json() first")

    def transform(self, X: ArrayLike, n_components: int | None = None) -> Array:
        """Scores ξ_ik = <x_i - μ, φ_k>_w of curves on the training grid.

        Parameters
        ----------
        X : array_like, shape (n, n_joints, N)
        n_components : int or None
            Leading components to score, at most ``n_components_``; None: all K.

        Returns
        -------
        scores : ndarray, shape (n, k)
        """
        self._check_fitted()
        Xa = np.asarray(X, dtype=np.float64)
        if Xa.ndim != 3 or Xa.shape[1:] != self.mean_.shape:
            raise DataError(f"expected curves of shape (n, {self.mean_.shape[0]}, {self.mean_.shape[1]}), "
                             f"got {Xa.shape}")
        if not np.all(np.isfinite(Xa)):
            raise DataError("expected finite curve values, got NaN or inf values")
        k = self.n_components_ if n_components is None else int(n_components)
        if not 1 <= k <= self.n_components_:
            raise DataError(f"expected 1 <= n_components <= {self.n_components_}, got {k}")
        D = self.weights_[:, None] * self._q[None, :]  # (p, N)
        phi = self.eigenfunctions_[:k]
        out: Array = np.einsum("ijl,kjl->ik", (Xa - self.mean_) * D, phi)
        return out

    def inverse_transform(self, scores: ArrayLike) -> Array:
        """Curves μ + Σ_k ξ_k φ_k from scores of the first ``k`` components.

        Parameters
        ----------
        scores : array_like, shape (n, k), k <= ``n_components_``

        Returns
        -------
        X_hat : ndarray, shape (n, n_joints, N)
        """
        self._check_fitted()
        S = np.asarray(scores, dtype=np.float64)
        if S.ndim != 2 or not 1 <= S.shape[1] <= self.n_components_:
            raise DataError(f"expected scores of shape (n, k) with 1 <= k <= {self.n_components_}, "
                             f"got {S.shape}")
        if not np.all(np.isfinite(S)):
            raise DataError("expected finite scores, got NaN or inf values")
        out: Array = self.mean_ + np.einsum("ik,kjl->ijl", S, self.eigenfunctions_[: S.shape[1]])
        return out

    # ------------------------------------------------------------------ export

    def to_json(self) -> dict[str, Any]:
        """The fitted model as plain Python values (lists, floats, ints, str), for export."""
        self._check_fitted()
        return {
            "method": self.method,
            "weights": self.weights if isinstance(self.weights, str) else "explicit",
            "variance_threshold": self.variance_threshold,
            "univariate_threshold": self.univariate_threshold,
            "n_components": self.n_components_,
            "t": self.t_.tolist(),
            "mean": self.mean_.tolist(),
            "joint_weights": self.weights_.tolist(),
            "eigenfunctions": self.eigenfunctions_.tolist(),
            "eigenvalues": self.eigenvalues_.tolist(),
            "explained_variance_ratio": self.explained_variance_ratio_.tolist(),
            "total_variance": self.total_variance_,
            "univariate_n_components": self.univariate_n_components_.tolist(),
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> MFPCA:
        """A fitted model from :meth:`to_json` output (``scores_`` is not restored)."""
        w = np.asarray(d["joint_weights"], dtype=np.float64)
        m = cls(method=d["method"], variance_threshold=d["variance_threshold"],
                n_components=int(d["n_components"]),
                weights=d["weights"] if d["weights"] in WEIGHTS else w,
                univariate_threshold=d["univariate_threshold"])
        m.t_ = np.asarray(d["t"], dtype=np.float64)
        m._q = trapezoid_weights(m.t_)
        m.mean_ = np.asarray(d["mean"], dtype=np.float64)
        m.weights_ = w
        m.eigenfunctions_ = np.asarray(d["eigenfunctions"], dtype=np.float64).reshape(
            -1, *m.mean_.shape)
        m.eigenvalues_ = np.asarray(d["eigenvalues"], dtype=np.float64)
        m.explained_variance_ratio_ = np.asarray(d["explained_variance_ratio"], dtype=np.float64)
        m.total_variance_ = float(d["total_variance"])
        m.n_components_ = int(d["n_components"])
        m.univariate_n_components_ = np.asarray(d["univariate_n_components"], dtype=np.int64)
        return m
