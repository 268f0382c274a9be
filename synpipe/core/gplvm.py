"""Bayesian GP-LVM synergies: the probabilistic non-linear baseline of seed 001.

Seed 001 ("Models and Evaluation") compares the smoothness of the latent spaces of PCA, an
autoencoder, a VAE and a Gaussian Process Latent Variable Model (GP-LVM; Romero et al. 2013,
Xu et al. 2016).  :class:`SynergyGPLVM` is that baseline, with the scikit-learn contract and
the public interface of :class:`synpipe.core.vae.SynergyAE` (``transform`` gives latent
points, ``inverse_transform`` / :meth:`SynergyGPLVM.decode_mean_std` /
:meth:`SynergyGPLVM.decoder_torch` postures, all in data units; ``to_state`` / ``save`` /
``load``), so evaluation, smoothness and generation code treats both alike.

Model and library
-----------------
The Bayesian GP-LVM of Titsias & Lawrence (2010) as implemented by gpytorch
(:class:`gpytorch.models.gplvm.BayesianGPLVM` with a
:class:`~gpytorch.models.gplvm.VariationalLatentVariable`), trained by stochastic variational
inference on the uncollapsed bound (Hensman et al. 2013), the set-up of gpytorch's GP-LVM
example:

- every standardised feature ``d`` is a GP of the latent point ``z`` (``n_latent``
  dimensions) with zero mean and one shared ``ScaleKernel(RBFKernel(ard_num_dims=n_latent))``;
- ``n_inducing`` inducing points in the latent space, shared by all features (their
  locations are learnt), with a full-rank Gaussian ``q(u_d)`` per feature (a
  ``CholeskyVariationalDistribution`` with batch shape ``(n_features,)``, whitened
  ``VariationalStrategy``).  gpytorch's example gives every feature its own inducing
  locations; with a shared kernel that multiplied the cost of a step by 2.5 for 22
  features and fitted 3000 synthetic frames on a 2-D manifold no better, so they are
  shared here;
- a ``GaussianLikelihood`` with one noise variance per feature;
- ``q(z_n) = N(μ_n, diag σ_n²)`` for every training frame, prior ``p(z) = N(0, I)``.
  The means start at the PCA scores of the standardised training frames, each scaled to
  unit variance to match the prior (GPy's initialisation); the standard deviations start
  at 0.1 (gpytorch would draw ``softplus(N(0, 1))``, about as wide as the whole PCA
  layout, which blurs it: at the default epochs that ended at a negative ELBO per frame of
  −2.1 instead of −15.8 and twice the reconstruction error, on 3000 synthetic frames); the
  inducing points start at ``n_inducing`` training frames' initial means, drawn with
  ``seed``.  Kernel and noise keep gpytorch's initial values (0.69 in standardised units):
  starting the noise at 0.01 instead trapped the same fit in a worse optimum (noise 0.024
  rather than 0.008, twice the error).

Training maximises the ELBO with Adam (``lr``) on mini-batches of ``batch_size`` frames,
``epochs`` passes over the training frames; every step draws ``z`` from ``q(z)`` by
reparameterisation.  :attr:`SynergyGPLVM.history_` holds the per-epoch means of the
mini-batch estimates of the negative ELBO per frame (nats, standardised units) and its
parts.

Subsampling
-----------
A GP-LVM has one ``q(z_n)`` per training frame, and consecutive frames of a recording are
nearly identical, so ``fit`` keeps at most ``max_points`` frames: a uniform
random subset without replacement drawn with ``numpy.random.default_rng(seed)``, in their
original order (``train_index_``).  The standardisation (``mean_``, ``scale_``) uses all
frames passed to ``fit``.

Prediction
----------
After training the model is frozen and its predictive distribution is evaluated in closed
form from the fitted tensors (the same whitened SVGP formulas and jitter as gpytorch's
``VariationalStrategy`` in eval mode; a test checks that they agree): for a latent point
``z`` the mean is ``k_zu L⁻ᵀ m_d`` and the latent-function variance
``k_zz − ‖L⁻¹k_uz‖² + ‖R_dᵀL⁻¹k_uz‖²`` (``L`` the Cholesky factor of ``K_uu``, ``q(u_d) =
N(m_d, R_d R_dᵀ)`` whitened).  This is plain torch, so :meth:`SynergyGPLVM.decoder_torch`
works with autograd and :mod:`torch.func` (``vmap`` of ``jacfwd``) for the Riemannian
metric, like the VAE's.  The standard deviation reported is the predictive one of a
posture, ``sqrt(var_f + noise_d)``: close to ``sqrt(noise_d)`` among the training frames'
latent points, growing to ``sqrt(outputscale + noise_d)`` far from them.

Encoding new postures
---------------------
A GP-LVM has no encoder.  :meth:`SynergyGPLVM.transform` returns, for a row equal to one of
the kept training frames, that frame's variational mean ``μ_n``.  Any other row ``x`` is
encoded by maximum a posteriori: ``z`` starts at ``μ`` of the training frame nearest to ``x``
(Euclidean, standardised units) and minimises
``−log N(x | mean(z), diag var(z)) − log N(z | 0, I)`` (the predictive density above, noise
included) with the model frozen, by ``encode_steps`` Adam steps of size ``encode_lr`` on
chunks of rows; the best iterate of each row is kept.  Adam's update is element-wise, so
batching rows does not couple them: each row gets the result it would get alone (up to
rounding).

Determinism: everything random (subsample, inducing points, ``q(z)`` samples, batches and
gpytorch's own initialisation noise) is drawn from ``seed``, inside
``torch.random.fork_rng`` so that the global torch RNG is left as it was;
``torch.use_deterministic_algorithms`` is on during ``fit``, and torch runs on ``n_threads``
threads (1 by default), so two fits with the same seed and data on the same CPU are
bit-identical.  CPU only; float64 by default.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import gpytorch
import numpy as np
import torch
from gpytorch.models.gplvm import BayesianGPLVM, VariationalLatentVariable
from gpytorch.variational import CholeskyVariationalDistribution, VariationalStrategy
from linear_operator.utils.cholesky import psd_safe_cholesky
from scipy.spatial import cKDTree
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted

from synpipe.core.checks import check_matrix, checked_input
from synpipe.errors import DataError

STATE_FORMAT = "synpipe.synergy_gplvm/1"
"""Value of ``"format"`` in :meth:`SynergyGPLVM.to_state`; bumped when the layout changes."""

_DTYPES = {"float32": torch.float32, "float64": torch.float64}
_Q_STD_INIT = 0.1  # initial std of every q(z_n) (module docstring)
_CHUNK = 4096  # rows per chunk of prediction and encoding

ProgressCallback = Callable[[dict[str, float]], None]


@contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Run the block on ``n`` torch threads (None: unchanged), restoring the count after."""
    was = torch.get_num_threads()
    if n is not None:
        torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(was)


def pca_scores(Xs: np.ndarray, n_latent: int) -> np.ndarray:
    """PCA scores of ``Xs``, each component scaled to unit variance (the latent initialisation).

    Signs are fixed so that the largest-magnitude loading of every component is positive.

    Parameters
    ----------
    Xs : ndarray, shape (n_frames, n_features)
    n_latent : int
        Components, at most ``n_features``.

    Returns
    -------
    Z : ndarray, shape (n_frames, n_latent)
        Zero-mean columns of unit standard deviation (or zero where the data have no
        variance left).
    """
    Xc = Xs - Xs.mean(axis=0)
    U, S, Vt = np.linalg.svd(Xc, full_matrices=False)
    k = min(n_latent, S.shape[0])
    signs = np.sign(Vt[np.arange(k), np.argmax(np.abs(Vt[:k]), axis=1)])
    signs[signs == 0] = 1.0
    Z = np.zeros((Xs.shape[0], n_latent))
    Z[:, :k] = U[:, :k] * S[:k] * signs
    sd = Z.std(axis=0)
    tol = 1e-12 * float(S[0]) / math.sqrt(Xs.shape[0]) if S.size else 0.0
    return Z / np.where(sd > tol, sd, 1.0)


class _BayesianGPLVM(BayesianGPLVM):
    """gpytorch's Bayesian GP-LVM: shared inducing points and kernel, one q(u) per feature."""

    def __init__(self, z_init: torch.Tensor, inducing: torch.Tensor, n_features: int) -> None:
        n, n_latent = z_init.shape
        q_u = CholeskyVariationalDistribution(inducing.shape[0], batch_shape=torch.Size([n_features]))
        strategy = VariationalStrategy(self, inducing, q_u, learn_inducing_locations=True)
        prior = gpytorch.priors.NormalPrior(torch.zeros_like(z_init), torch.ones_like(z_init))
        latent = VariationalLatentVariable(n, n_features, n_latent, z_init.clone(), prior)
        super().__init__(latent, strategy)
        self.mean_module = gpytorch.means.ZeroMean()
        self.covar_module = gpytorch.kernels.ScaleKernel(gpytorch.kernels.RBFKernel(ard_num_dims=n_latent))

    def forward(self, z: torch.Tensor) -> gpytorch.distributions.MultivariateNormal:
        return gpytorch.distributions.MultivariateNormal(self.mean_module(z), self.covar_module(z))


def _build(n: int, n_features: int, n_latent: int, n_inducing: int, dtype: torch.dtype,
           z_init: torch.Tensor | None = None, inducing: torch.Tensor | None = None,
           ) -> tuple[_BayesianGPLVM, gpytorch.likelihoods.GaussianLikelihood]:
    """The untrained gpytorch model and likelihood (zeros where no initial values are given)."""
    z0 = torch.zeros(n, n_latent, dtype=dtype) if z_init is None else z_init
    u0 = torch.zeros(n_inducing, n_latent, dtype=dtype) if inducing is None else inducing
    gp = _BayesianGPLVM(z0, u0, n_features).to(dtype)
    lik = gpytorch.likelihoods.GaussianLikelihood(batch_shape=torch.Size([n_features])).to(dtype)
    with torch.no_grad():
        gp.X.q_log_sigma.fill_(math.log(math.expm1(_Q_STD_INIT)))  # softplus⁻¹
    return gp, lik


def _decoder_tensors(gp: _BayesianGPLVM,
                     lik: gpytorch.likelihoods.GaussianLikelihood) -> dict[str, torch.Tensor]:
    """The frozen model as the tensors of the closed-form predictive (module docstring)."""
    with torch.no_grad():
        strat = gp.variational_strategy
        u = strat.inducing_points.detach().clone()
        jitter = float(strat.jitter_val)
        kuu = gp.covar_module(u).to_dense()
        chol = psd_safe_cholesky(kuu + jitter * torch.eye(u.shape[0], dtype=u.dtype))
        eye = torch.eye(u.shape[0], dtype=u.dtype)
        q = strat.variational_distribution
        root = q.lazy_covariance_matrix.root_decomposition().root.to_dense()
        return {
            "inducing": u,
            "lengthscale": gp.covar_module.base_kernel.lengthscale.detach().reshape(-1).clone(),
            "outputscale": gp.covar_module.outputscale.detach().reshape(()).clone(),
            "chol_inv": torch.linalg.solve_triangular(chol, eye, upper=False),
            "q_mean": q.loc.detach().clone(),  # (D, M), whitened
            "q_root": root.detach().clone(),  # (D, M, M)
            "noise": lik.noise.detach().reshape(-1).clone(),  # (D,)
            "jitter": torch.tensor(jitter, dtype=u.dtype),
        }


def _predict(t: dict[str, torch.Tensor], z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Predictive mean and latent-function variance, standardised units, each (..., D)."""
    d2 = (((z.unsqueeze(-2) - t["inducing"]) / t["lengthscale"]) ** 2).sum(-1)  # (..., M)
    a = (t["outputscale"] * torch.exp(-0.5 * d2)) @ t["chol_inv"].mT  # L⁻¹ k_uz, (..., M)
    mean = a @ t["q_mean"].mT
    quad = (torch.einsum("dmk,...m->...dk", t["q_root"], a) ** 2).sum(-1)  # ‖R_dᵀ a‖², (..., D)
    var = t["outputscale"] + t["jitter"] - (a ** 2).sum(-1, keepdim=True) + quad
    return mean, var.clamp_min(t["jitter"])


# ----------------------------------------------------------------------------- estimator


class SynergyGPLVM(TransformerMixin, BaseEstimator):
    """Bayesian GP-LVM synergies with gpytorch (module docstring).

    Parameters
    ----------
    n_latent : int
        Latent dimensions (synergies); seed 001 compares 2-D latent spaces.
    n_inducing : int
        Inducing points in the latent space (capped at the training frames kept).  64 left
        0.3% of the variance of 3000 frames on a synthetic 2-D manifold in 22 dimensions
        unexplained; the cost of a step grows with their square.
    epochs : int
        Passes over the (subsampled) training frames.  100 epochs of 3000 frames in batches
        of 256 are 1200 Adam steps: 25 to 40 s on one (shared) CPU thread for 22 features.
        The fit has not fully converged there: 200 epochs lowered the error of the training
        frames' means by a further 40% and of new frames by 10%, for twice the time.
    lr : float
        Adam learning rate of all parameters (gpytorch's GP-LVM example: 0.01).
    batch_size : int or None
        Frames per step; None for the full (subsampled) training set every step.
    max_points : int or None
        Training frames kept, a seeded random subset (module docstring); None keeps all.
        A fit costs ``epochs · max_points / batch_size`` steps and stores one latent
        Gaussian per frame kept.
    encode_steps : int
        Adam steps of the MAP encoding of postures that are not training frames; 0 returns
        the nearest training frame's latent mean.  About 1 ms per frame for 22 features and
        64 inducing points at 30 steps, which came within 1% of the error after 100 steps.
    encode_lr : float
        Step size of that encoding, in latent units (the prior is N(0, I)).
    standardize : bool
        Centre and scale every feature with the training mean and standard deviation
        (``mean_``, ``scale_``); otherwise ``mean_`` is 0 and ``scale_`` 1.  The GPs have
        zero mean and one shared kernel, so this should stay on.
    seed : int
        Seeds the subsample, initialisation, sampling and batching.
    dtype : {"float64", "float32"}
    n_threads : int or None
        torch intra-op CPU threads in ``fit``, ``transform`` and decoding (restored
        afterwards); None keeps torch's setting.
    progress : callable or None
        Called after every epoch with ``{"epoch", "total", "reconstruction",
        "kl_inducing", "kl_latent"}``.

    Attributes
    ----------
    mean_, scale_ : ndarray, shape (n_features,)
        Standardisation (all frames passed to ``fit``).
    train_index_ : ndarray of int, shape (n_train,)
        Rows of ``fit``'s ``X`` that were kept, increasing.
    latent_mean_, latent_std_ : ndarray, shape (n_train, n_latent)
        ``q(z)`` of every kept training frame.
    gp_ : gpytorch.models.gplvm.BayesianGPLVM
        The trained gpytorch model, eval mode, gradients off (standardised units).
    likelihood_ : gpytorch.likelihoods.GaussianLikelihood
    noise_ : ndarray, shape (n_features,)
        Likelihood noise variance, standardised units².
    n_inducing_ : int
        Inducing points actually used.
    history_ : dict of list of float
        Per epoch: ``total`` (negative ELBO per frame), ``reconstruction`` (expected negative
        log-likelihood per frame), ``kl_inducing`` (KL of q(u) per frame) and ``kl_latent``
        (KL of q(z) per frame); nats, standardised units.
    n_features_in_ : int
    """

    def __init__(self, n_latent: int = 2, n_inducing: int = 64, epochs: int = 100, lr: float = 0.01,
                 batch_size: int | None = 256, max_points: int | None = 3000, encode_steps: int = 30,
                 encode_lr: float = 0.05, standardize: bool = True, seed: int = 0, dtype: str = "float64",
                 n_threads: int | None = 1, progress: ProgressCallback | None = None) -> None:
        self.n_latent = n_latent
        self.n_inducing = n_inducing
        self.epochs = epochs
        self.lr = lr
        self.batch_size = batch_size
        self.max_points = max_points
        self.encode_steps = encode_steps
        self.encode_lr = encode_lr
        self.standardize = standardize
        self.seed = seed
        self.dtype = dtype
        self.n_threads = n_threads
        self.progress = progress

    # -- parameters and inputs

    def _check_params(self) -> None:
        def integer(name: str, minimum: int = 1, allow_none: bool = False) -> None:
            v = getattr(self, name)
            if v is None and allow_none:
                return
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < minimum:
                what = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
                raise DataError(f"expected {name} {what}{' or None' if allow_none else ''}, got {v!r}")

        def positive(name: str) -> None:
            v = getattr(self, name)
            ok = isinstance(v, int | float | np.number) and not isinstance(v, bool) and math.isfinite(v)
            if not ok or v <= 0:
                raise DataError(f"expected {name} a positive number, got {v!r}")

        for name in ("n_latent", "n_inducing", "epochs"):
            integer(name)
        integer("batch_size", allow_none=True)
        integer("max_points", minimum=2, allow_none=True)
        integer("n_threads", allow_none=True)
        integer("encode_steps", minimum=0)
        integer("seed", minimum=0)
        positive("lr")
        positive("encode_lr")
        if self.dtype not in _DTYPES:
            raise DataError(f"expected dtype one of {sorted(_DTYPES)}, got {self.dtype!r}")

    def _check_no_c(self, c: Any) -> None:
        if c is not None:
            raise DataError(f"expected no condition for {type(self).__name__}, got c of shape {np.shape(c)}")

    def _check_x(self, X: Any, c: Any) -> np.ndarray:
        check_is_fitted(self, "gp_")
        self._check_no_c(c)
        return checked_input(self, X, reset=False)

    def _check_z(self, Z: Any, c: Any) -> np.ndarray:
        check_is_fitted(self, "gp_")
        self._check_no_c(c)
        return check_matrix(Z, "Z", "latent", width=int(self.n_latent))

    def _t(self, A: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(A, dtype=_DTYPES[self.dtype])

    # -- fitting

    def fit(self, X: np.ndarray, y: np.ndarray | None = None) -> SynergyGPLVM:
        """Train on postures ``X``, shape (n_frames, n_features), data units.

        ``y`` is ignored (the GP-LVM is unconditional), as a transformer ignores the targets a
        scikit-learn pipeline passes every step.
        """
        self._check_params()
        X = checked_input(self, X, reset=True)
        n_all, d = X.shape
        L = int(self.n_latent)
        if L > d:
            raise DataError(f"expected n_latent at most n_features = {d}, got {L}")
        dt = _DTYPES[self.dtype]
        if self.standardize:
            sd = X.std(axis=0)
            self.mean_, self.scale_ = X.mean(axis=0), np.where(sd > 0, sd, 1.0)
        else:
            self.mean_, self.scale_ = np.zeros(d), np.ones(d)
        rng = np.random.default_rng(int(self.seed))
        keep = np.arange(n_all)
        if self.max_points is not None and n_all > int(self.max_points):
            keep = np.sort(rng.choice(n_all, int(self.max_points), replace=False))
        Xs = (X[keep] - self.mean_) / self.scale_
        n = Xs.shape[0]
        m = min(int(self.n_inducing), n)
        z0 = pca_scores(Xs, L)
        u0 = z0[np.sort(rng.choice(n, m, replace=False))]

        was_det = torch.are_deterministic_algorithms_enabled()
        was_warn = torch.is_deterministic_algorithms_warn_only_enabled()
        torch.use_deterministic_algorithms(True, warn_only=True)
        try:
            with torch_threads(self.n_threads), torch.random.fork_rng(devices=[]):
                torch.manual_seed(int(self.seed))
                gp, lik = _build(n, d, L, m, dt, torch.as_tensor(z0, dtype=dt), torch.as_tensor(u0, dtype=dt))
                history = self._train(gp, lik, torch.as_tensor(Xs, dtype=dt))
        finally:
            torch.use_deterministic_algorithms(was_det, warn_only=was_warn)
        self.n_features_in_ = d
        self.n_inducing_ = m
        self.train_index_ = keep
        self.history_ = history
        self._set_fitted(gp, lik, Xs)
        return self

    def _train(self, gp: _BayesianGPLVM, lik: gpytorch.likelihoods.GaussianLikelihood,
               Y: torch.Tensor) -> dict[str, list[float]]:
        n = Y.shape[0]
        bs = n if self.batch_size is None else min(int(self.batch_size), n)
        elbo = gpytorch.mlls.VariationalELBO(lik, gp, num_data=n, combine_terms=False)
        opt = torch.optim.Adam([*gp.parameters(), *lik.parameters()], lr=float(self.lr))
        keys = ("total", "reconstruction", "kl_inducing", "kl_latent")
        history: dict[str, list[float]] = {k: [] for k in keys}
        gp.train()
        lik.train()
        Yt = Y.T  # (D, n): the GP's batch dimension is the feature
        for epoch in range(int(self.epochs)):
            perm = torch.randperm(n)
            sums = torch.zeros(4, dtype=Y.dtype)
            for start in range(0, n, bs):
                idx = perm[start:start + bs]
                z = gp.sample_latent_variable()[idx]  # also refreshes the KL of q(z)
                loglik, kl_u, log_prior, kl_z = elbo(gp(z), Yt[:, idx])
                # summed over the features; kl_z is spread over them by gpytorch
                parts = torch.stack([-loglik.sum(), kl_u.sum(), kl_z.sum()])
                loss = parts.sum() - log_prior.sum()
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                sums += torch.cat([loss.detach().reshape(1), parts.detach()]) * idx.shape[0]
            row = dict(zip(keys, (sums / n).tolist(), strict=True))
            for k, v in row.items():
                history[k].append(v)
            if self.progress is not None:
                self.progress({"epoch": epoch, **row})
        return history

    def _set_fitted(self, gp: _BayesianGPLVM, lik: gpytorch.likelihoods.GaussianLikelihood,
                    Xs: np.ndarray) -> None:
        gp.eval().requires_grad_(False)
        lik.eval().requires_grad_(False)
        self.gp_, self.likelihood_ = gp, lik
        with torch.no_grad():
            self.latent_mean_ = gp.X.q_mu.double().numpy().copy()
            self.latent_std_ = torch.nn.functional.softplus(gp.X.q_log_sigma).double().numpy().copy()
        self._dec = _decoder_tensors(gp, lik)
        self._dec["scale"], self._dec["offset"] = self._t(self.scale_), self._t(self.mean_)
        self.noise_ = self._dec["noise"].double().numpy().copy()
        self._train_std = Xs  # standardised kept frames, for the nearest-frame initialisation
        self._tree: cKDTree | None = cKDTree(Xs)  # built now: transform leaves the model as it is

    def fit_transform(self, X: np.ndarray, y: np.ndarray | None = None) -> np.ndarray:
        """``fit(X).transform(X)``."""
        return self.fit(X, y).transform(X)

    # -- mapping

    def transform(self, X: np.ndarray, c: np.ndarray | None = None) -> np.ndarray:
        """Latent points, shape (n_frames, n_latent) (module docstring, "Encoding new postures").

        Rows equal to a kept training frame get its variational mean; other rows the MAP
        latent point, started at the nearest training frame's mean.
        """
        X = self._check_x(X, c)
        Xs = (X - self.mean_) / self.scale_
        if self._tree is None:
            self._tree = cKDTree(self._train_std)
        dist, nearest = self._tree.query(Xs, k=1)
        Z = self.latent_mean_[nearest].copy()
        new = np.flatnonzero(dist > 0)
        if new.size and int(self.encode_steps) > 0:
            with torch_threads(self.n_threads):
                for s in range(0, new.size, _CHUNK):
                    rows = new[s:s + _CHUNK]
                    Z[rows] = self._encode(Xs[rows], Z[rows])
        return Z

    def _encode(self, Xs: np.ndarray, Z0: np.ndarray) -> np.ndarray:
        """MAP latent points of standardised postures ``Xs`` from the start ``Z0``."""
        x = self._t(Xs)
        z = self._t(Z0).clone().requires_grad_(True)
        noise = self._dec["noise"]
        opt = torch.optim.Adam([z], lr=float(self.encode_lr))
        best_z = z.detach().clone()
        best = torch.full((x.shape[0],), math.inf, dtype=x.dtype)
        for step in range(int(self.encode_steps) + 1):
            mean, var_f = _predict(self._dec, z)
            v = var_f + noise
            nll = 0.5 * (torch.log(v) + (x - mean) ** 2 / v).sum(-1) + 0.5 * (z ** 2).sum(-1)
            with torch.no_grad():
                better = nll < best
                best = torch.where(better, nll, best)
                best_z[better] = z[better]
            if step == int(self.encode_steps):
                break
            opt.zero_grad(set_to_none=True)
            nll.sum().backward()
            opt.step()
        return best_z.double().numpy()

    def decoder_torch(self, z: torch.Tensor,
                      c: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Differentiable decoder: predictive mean and standard deviation in data units.

        Works with autograd and :mod:`torch.func` (``jacrev``, ``jacfwd``, ``vmap``).

        Parameters
        ----------
        z : Tensor, shape (..., n_latent)
            Latent points (converted to the model's dtype).
        c : None
            Accepted for the common signature; must be None.

        Returns
        -------
        mu, sigma : Tensor, shape (..., n_features)
            Predictive mean and ``sqrt(var_f + noise)``, data units.
        """
        check_is_fitted(self, "gp_")
        if c is not None:
            raise DataError(f"expected no condition for {type(self).__name__}, got c of shape "
                             f"{tuple(c.shape)}")
        t = self._dec
        mean, var_f = _predict(t, z.to(dtype=t["noise"].dtype))
        return mean * t["scale"] + t["offset"], torch.sqrt(var_f + t["noise"]) * t["scale"]

    def decode_mean_std(self, Z: np.ndarray, c: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Predictive mean and standard deviation in data units, each (n_samples, n_features)."""
        Zm = self._check_z(Z, c)
        mus, sds = [], []
        with torch_threads(self.n_threads), torch.no_grad():
            for s in range(0, max(Zm.shape[0], 1), _CHUNK):
                mu, sd = self.decoder_torch(self._t(Zm[s:s + _CHUNK]))
                mus.append(mu.double().numpy())
                sds.append(sd.double().numpy())
        return np.concatenate(mus), np.concatenate(sds)

    def inverse_transform(self, Z: np.ndarray, c: np.ndarray | None = None) -> np.ndarray:
        """Postures (predictive means) in data units, shape (n_samples, n_features)."""
        return self.decode_mean_std(Z, c)[0]

    def reconstruct(self, X: np.ndarray, c: np.ndarray | None = None) -> np.ndarray:
        """``inverse_transform(transform(X))``, shape (n_samples, n_features)."""
        return self.inverse_transform(self.transform(X, c), c)

    def mse(self, X: np.ndarray, c: np.ndarray | None = None) -> float:
        """Mean squared reconstruction error over all samples and features, data units²."""
        X = self._check_x(X, c)
        return float(np.mean((self.reconstruct(X) - X) ** 2))

    def score(self, X: np.ndarray, y: np.ndarray | None = None) -> float:
        """The negative :meth:`mse`: larger is better, as scikit-learn's model selection expects."""
        return -self.mse(X)

    # -- export

    def to_state(self) -> dict[str, Any]:
        """Everything needed to rebuild the fitted model, loadable with ``weights_only=True``.

        Returns
        -------
        dict
            ``format``, ``class``, ``params`` (constructor parameters but ``progress``),
            ``inputs`` (features, training frames kept, inducing points), ``normalisation``
            (mean, scale as lists of float, data units), ``train_index`` and ``train_data``
            (the kept frames, standardised, for the encoding's start), ``model`` and
            ``likelihood`` (gpytorch state dicts, CPU tensors) and ``history``.  Only dicts,
            lists, str, int, float, bool, None and tensors.
        """
        check_is_fitted(self, "gp_")
        params = {k: v for k, v in self.get_params().items() if k != "progress"}
        return {
            "format": STATE_FORMAT,
            "class": type(self).__name__,
            "params": params,
            "inputs": {"n_features": int(self.n_features_in_), "n_train": int(self._train_std.shape[0]),
                       "n_inducing": int(self.n_inducing_)},
            "normalisation": {"mean": self.mean_.tolist(), "scale": self.scale_.tolist()},
            "train_index": torch.from_numpy(self.train_index_.astype(np.int64)),
            "train_data": torch.from_numpy(self._train_std.copy()),
            "model": {k: v.detach().cpu().clone() for k, v in self.gp_.state_dict().items()},
            "likelihood": {k: v.detach().cpu().clone() for k, v in self.likelihood_.state_dict().items()},
            "history": {k: list(v) for k, v in self.history_.items()},
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> SynergyGPLVM:
        """The fitted model of :meth:`to_state`."""
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            got = state.get("format") if isinstance(state, dict) else type(state).__name__
            raise DataError(f"expected a GP-LVM model state of format {STATE_FORMAT!r}, got {got!r}")
        if state.get("class") != cls.__name__:
            raise DataError(f"expected a {cls.__name__} state, got class {state.get('class')!r}")
        m = cls(**state["params"])
        m._check_params()
        inputs = state["inputs"]
        d, n, k = int(inputs["n_features"]), int(inputs["n_train"]), int(inputs["n_inducing"])
        with torch.random.fork_rng(devices=[]):
            gp, lik = _build(n, d, int(m.n_latent), k, _DTYPES[m.dtype])
        gp.load_state_dict(state["model"])
        lik.load_state_dict(state["likelihood"])
        norm = state["normalisation"]
        m.mean_, m.scale_ = np.asarray(norm["mean"], float), np.asarray(norm["scale"], float)
        m.n_features_in_, m.n_inducing_ = d, k
        m.train_index_ = state["train_index"].numpy().astype(np.intp)
        m.history_ = {key: list(v) for key, v in state["history"].items()}
        m._set_fitted(gp, lik, state["train_data"].double().numpy().copy())
        return m
