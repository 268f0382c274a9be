"""Neural synergy models: autoencoder, VAE with a Riemannian latent metric, conditional VAE.

Seed 000 (IV-A to IV-C, Table I) learns bimanual posture synergies with a variational
autoencoder; seed 001 ("Models and Evaluation") conditions a VAE on the grasp type and size.
All three estimators here follow the scikit-learn contract (STYLE §2): ``__init__`` stores
parameters, ``fit`` learns the state ending in ``_``, ``transform`` gives latent codes (the
encoder means) and ``inverse_transform`` postures (the decoder means), in data units.

Architecture (seed 000, IV-A)
-----------------------------
Encoder and decoder have three fully connected layers each.  With ``hidden = (h1, h2)`` the
encoder is ``D -> h1 -> h2 -> latent`` and the decoder ``latent -> h2 -> h1 -> D``; the hidden
layers use tanh, the last layer of each is affine, because its outputs are the parameters of a
Gaussian (a tanh would bound the means to [-1, 1] standardised units).  The VAE encoder has a
mean and a log-std head in parallel on the last hidden layer; the autoencoder has only the mean
head (deterministic).  The decoder's output is Gaussian: the mean head is the network's last
layer, the standard deviation is the "σ-layer" of seed 000's Fig. 1, described next.

Two-step training (seed 000, IV-B and IV-C) and how the seed is read here
--------------------------------------------------------------------------
The seed says "the latent mean and the reconstructed bimanual postures are trained in a
classical way", that "the latent variance is kept constant throughout this part of the
training", and in IV-C that "the variance σ (corresponding to the σ-layer in Fig. 1) is
represented by modeling the precision β = σ⁻² with a radial basis function (RBF) neural
network" whose β extrapolates towards zero away from the training data, "as described by
Arvanitidis et al." (Latent Space Oddity, ICLR 2018).  In that method the variance that is
held fixed while the means are trained, and then modelled by the RBF precision network, is the
*decoder's* output variance σ(z) as a function of the latent point; the encoder's variance is
an ordinary part of the first step (the KL term needs it).  So:

1. ``fit`` trains the encoder (mean and log-std heads) and the decoder mean on
   ``L = α·KLD − RQ`` (eq. 1), RQ being the Gaussian log-likelihood of the standardised input
   under the decoder with its standard deviation *held constant* at ``decoder_std`` (same for
   every feature and every z, not trained).  α = 0 exactly for the first ``epochs // 2``
   epochs, then rises linearly to 1 at the last epoch (:func:`kl_schedule`).  Adam with ``lr``,
   L1 penalty ``l1 · Σ|w|`` on the weight matrices (not the biases) added to the batch-mean
   loss, gradient-norm clipping at ``grad_clip`` (Table I).
2. The decoder precision is then fitted with the networks frozen.  The training data are
   encoded (encoder means; for the CVAE the decoder's input ``[z, c]``), ``rbf_units`` centres
   are found by k-means (scikit-learn, ``random_state=seed``, 100 iterations as Table I's "RBF
   training iterations"), and each centre gets the bandwidth of Arvanitidis et al.,
   ``λ_k = ½ (rbf_scale · r_k)⁻²`` with ``r_k`` the mean distance of the centre's members to it.
   ``β_d(z) = Σ_k w_kd exp(−λ_k ‖z − c_k‖²) + rbf_floor`` per output feature, with ``w ≥ 0``
   from non-negative least squares (:func:`scipy.optimize.nnls`).  The seed gives "a least
   squares objective" without its target; here the target is the local residual variance
   ``v`` (the mean squared reconstruction residual of the k-means cluster a training point
   belongs to, per feature) and the objective is the relative error ``Σ_i (v_i β(z_i) − 1)²``,
   which fits ``β ≈ 1 / v`` equally well in well and badly reconstructed regions.  Far from
   the data every kernel vanishes, so β falls to ``rbf_floor`` and σ grows to
   ``rbf_floor^-½`` standardised units: the metric ``M = J_μᵀJ_μ + J_σᵀJ_σ`` (seed 000, IV-C)
   becomes large outside the data.

Units: the networks work in standardised units (``(x − mean_) / scale_``, training statistics
only); every public array, :meth:`decode_mean_std` and :meth:`decoder_torch` are in data units.
``rbf_floor`` and ``decoder_std`` are in standardised units.

Where it trains: on the CPU the first step runs in NumPy (:mod:`synpipe.core._mlp`: the same
objective, Adam and random streams, written out because torch's per-operator dispatch is most
of a step's time for networks this small: 2-3 times fewer CPU-s), on a GPU through torch's autograd.

Determinism: parameters are initialised, batches shuffled and the reparameterisation noise
drawn from ``torch.Generator`` objects seeded from ``seed`` (the global torch RNG is neither
used nor changed); on a GPU ``torch.use_deterministic_algorithms`` is on during ``fit``
(restored afterwards).  Two fits with the same seed and data on the same CPU give bit-identical
weights (training runs on ``n_threads`` = 1 BLAS thread by default, so the float reductions
do not depend on the machine's core count).  The default dtype is float64: for these small
networks it costs little over float32 on a CPU, and Jacobians for the Riemannian metric are
then accurate.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch
from scipy.optimize import nnls
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.cluster import KMeans
from sklearn.utils.validation import check_is_fitted
from torch import nn

from synpipe.core.checks import check_matrix, checked_input
from synpipe.errors import DataError

STATE_FORMAT = "synpipe.synergy_ae/1"
"""Value of ``"format"`` in :meth:`SynergyAE.to_state`; bumped when the layout changes."""

_RBF_MAX_POINTS = 5000  # NNLS design-matrix rows (50 per centre); a seeded subsample above this
_LOGSTD_RANGE = (-12.0, 4.0)  # encoder log-std clamp, keeps exp() finite early in training
_DTYPES = {"float32": torch.float32, "float64": torch.float64}

ProgressCallback = Callable[[dict[str, float]], None]


# ----------------------------------------------------------------------------- helpers


def kl_schedule(epochs: int) -> np.ndarray:
    """The KL weight α of every epoch (seed 000, IV-B).

    α = 0 exactly for the first ``epochs // 2`` epochs, then rises linearly to 1, reaching it
    at the last epoch: ``α_e = (e − h + 1) / (epochs − h)`` for ``e ≥ h = epochs // 2``.

    Returns
    -------
    alpha : ndarray, shape (epochs,)
    """
    h = epochs // 2
    e = np.arange(epochs)
    return np.where(e < h, 0.0, (e - h + 1) / max(epochs - h, 1))


def condition_matrix(types: Sequence[str], sizes: np.ndarray | Sequence[float],
                     categories: Sequence[str]) -> np.ndarray:
    """The CVAE condition: one-hot grasp type, then the grasp size (seed 001).

    Parameters
    ----------
    types : sequence of str, length n_samples
        Grasp type of every sample, each one of ``categories``.
    sizes : array-like, shape (n_samples,)
        Grasp size (any unit, e.g. thumb-index fingertip distance in m); the CVAE
        standardises it with its training statistics.
    categories : sequence of str
        The grasp types, in column order.

    Returns
    -------
    c : ndarray, shape (n_samples, len(categories) + 1)
    """
    cats = list(categories)
    if not cats or len(set(cats)) != len(cats):
        raise DataError(f"expected distinct, non-empty grasp categories, got {cats}")
    try:
        s = np.asarray(sizes, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(f"expected numeric grasp sizes, got {sizes!r}") from None
    types = list(types)
    if s.ndim != 1 or s.shape[0] != len(types):
        raise DataError(f"expected one grasp size per grasp type ({len(types)}), got shape {s.shape}")
    bad = np.flatnonzero(~np.isfinite(s))
    if bad.size:
        raise DataError(f"expected finite grasp sizes, got {s[bad[0]]} at row {bad[0]}")
    index = {c: i for i, c in enumerate(cats)}
    out = np.zeros((len(types), len(cats) + 1))
    for row, t in enumerate(types):
        if t not in index:
            raise DataError(f"expected grasp type one of {cats}, got {t!r} at row {row}")
        out[row, index[t]] = 1.0
    out[:, -1] = s
    return out


def _rbf_design(Z: np.ndarray, centers: np.ndarray, lambdas: np.ndarray) -> np.ndarray:
    d2 = ((Z[:, None, :] - centers[None, :, :]) ** 2).sum(-1)
    return np.exp(-lambdas * d2)


def fit_rbf_precision(codes: np.ndarray, sq_resid: np.ndarray, n_units: int, floor: float,
                      scale: float = 1.0, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fit the RBF precision network β(z) = exp(−λ‖z − C‖²) W + floor (module docstring).

    Parameters
    ----------
    codes : ndarray, shape (n_samples, n_in)
        Decoder inputs of the training data.
    sq_resid : ndarray, shape (n_samples, n_out)
        Squared reconstruction residuals of the training data.
    n_units : int
        Centres (capped at ``n_samples``).
    floor : float
        Precision far from the data, > 0.
    scale : float
        Bandwidth multiplier ``a`` in ``λ_k = ½ (a r_k)⁻²``.
    seed : int
        k-means ``random_state`` and the subsample of NNLS rows above 5000 samples.

    Returns
    -------
    centers : ndarray, shape (K, n_in)
    lambdas : ndarray, shape (K,)
    weights : ndarray, shape (K, n_out), non-negative
    """
    n = codes.shape[0]
    k = int(min(n_units, n))
    km = KMeans(n_clusters=k, n_init=1, max_iter=100, random_state=seed).fit(codes)
    centers = km.cluster_centers_.astype(np.float64)
    labels = km.labels_
    counts = np.bincount(labels, minlength=k).astype(np.float64)
    dist = np.linalg.norm(codes - centers[labels], axis=1)
    radius = np.bincount(labels, weights=dist, minlength=k) / np.maximum(counts, 1.0)
    positive = radius[radius > 0]
    fallback = float(np.median(positive)) if positive.size else 1.0
    radius = np.where(radius > 0, radius, fallback)  # single-member clusters
    lambdas = 0.5 / (scale * radius) ** 2
    var = np.zeros((k, sq_resid.shape[1]))
    np.add.at(var, labels, sq_resid)
    var /= np.maximum(counts, 1.0)[:, None]
    # bound the dynamic range: a perfectly reconstructed cluster would ask for β = inf
    var = np.maximum(var, 1e-6 * np.maximum(var.mean(axis=0), 1e-300))
    rows = np.arange(n)
    if n > _RBF_MAX_POINTS:
        rows = np.sort(np.random.default_rng(seed).choice(n, _RBF_MAX_POINTS, replace=False))
    Phi = _rbf_design(codes[rows], centers, lambdas)
    v = var[labels[rows]]
    weights = np.empty((k, sq_resid.shape[1]))
    for d in range(sq_resid.shape[1]):
        b = np.clip(1.0 - floor * v[:, d], 0.0, None)
        weights[:, d], _ = nnls(Phi * v[:, d:d + 1], b, maxiter=50 * k)
    return centers, lambdas, weights


def _tanh_stack(sizes: Sequence[int], dtype: torch.dtype) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(a, b, dtype=dtype), nn.Tanh()]
    return nn.Sequential(*layers)


class _Net(nn.Module):
    """Encoder (mean [and log-std] heads) and decoder mean; see the module docstring."""

    def __init__(self, n_in: int, n_cond: int, n_latent: int, hidden: Sequence[int],
                 variational: bool, dtype: torch.dtype) -> None:
        super().__init__()
        self.variational = variational
        self.encoder = _tanh_stack([n_in + n_cond, *hidden], dtype)
        self.enc_mean = nn.Linear(hidden[-1], n_latent, dtype=dtype)
        self.enc_logstd = nn.Linear(hidden[-1], n_latent, dtype=dtype) if variational else None
        self.decoder = _tanh_stack([n_latent + n_cond, *reversed(hidden)], dtype)
        self.dec_mean = nn.Linear(hidden[0], n_in, dtype=dtype)

    def encode(self, x: torch.Tensor, c: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor | None]:
        h = self.encoder(x if c is None else torch.cat([x, c], dim=-1))
        logstd = None
        if self.enc_logstd is not None:
            logstd = self.enc_logstd(h).clamp(*_LOGSTD_RANGE)
        return self.enc_mean(h), logstd

    def decode(self, z: torch.Tensor, c: torch.Tensor | None) -> torch.Tensor:
        out: torch.Tensor = self.dec_mean(self.decoder(z if c is None else torch.cat([z, c], dim=-1)))
        return out


def _init_net(net: _Net, gen: torch.Generator) -> None:
    """Glorot-uniform weights (tanh gain in the hidden layers), zero biases, from ``gen``."""
    tanh_gain = nn.init.calculate_gain("tanh")
    for name, m in net.named_modules():
        if isinstance(m, nn.Linear):
            hidden_layer = name.startswith(("encoder.", "decoder."))
            with torch.no_grad():
                nn.init.xavier_uniform_(m.weight, gain=tanh_gain if hidden_layer else 1.0, generator=gen)
                m.bias.zero_()


# ----------------------------------------------------------------------------- estimators


class SynergyAE(TransformerMixin, BaseEstimator):
    """Autoencoder synergies: deterministic encoder, Gaussian decoder (module docstring).

    Parameters
    ----------
    n_latent : int
        Synergies (latent dimensions); seed 000 uses 5 for 14 joint angles and 10 for
        14 angles + 14 velocities.
    hidden : tuple of int
        Widths of the hidden layers of the encoder; the decoder mirrors them.  With the
        latent (encoder) or output (decoder) layer, ``(128, 64)`` gives seed 000's three
        layers each.  The seed's widths came from a hyper-parameter search it does not
        report; ours is ``bench/vae_widths.py`` (validation MSE of the bimanual demo
        motions, 300 epochs): (128, 64) was best for posture (latent 5) and second to
        (256, 128), within 11 %, for posture + velocity (latent 10), at 60 % of its time.
    epochs : int
        Training epochs (Table I: 300).
    lr : float
        Adam learning rate (seed 000: 1e-3).
    batch_size : int
        Mini-batch size; the last batch of an epoch may be smaller.
    l1 : float
        L1 penalty on the weight matrices (Table I: 1e-7).
    grad_clip : float or None
        Maximum global gradient norm (Table I: 1); None disables clipping.
    decoder_std : float
        Decoder standard deviation held constant during the first training step, in
        standardised units; it weights the reconstruction against the KL term (a VAE
        with ``decoder_std = s`` is a β-VAE on the squared error with weight ``2 s²``).
    rbf_units : int
        Hidden units of the RBF precision network (seed 000: 100).
    rbf_scale : float
        Bandwidth multiplier ``a`` of the RBF kernels, ``λ_k = ½ (a r_k)⁻²``.
    rbf_floor : float
        Precision far from the data (standardised units), > 0: σ grows to ``rbf_floor^-½``.
    standardize : bool
        Centre and scale every input feature with the training mean and standard deviation
        (``mean_``, ``scale_``); otherwise ``mean_`` is 0 and ``scale_`` 1.
    seed : int
        Seeds initialisation, batching, sampling and k-means.
    device : str
        "cpu", a CUDA device ("cuda", "cuda:1") or "auto" (CUDA if available).
    dtype : {"float64", "float32"}
        Precision of the networks.
    n_threads : int or None
        CPU threads of the BLAS and OpenMP calls during ``fit`` (threadpoolctl; torch's
        intra-op threads on the torch path), restored afterwards; None keeps the libraries' setting.
        One is the default: these networks are too small to gain from more, and on a loaded
        machine spinning OpenMP threads made a training step 30 times slower.  A fixed count
        also keeps the float reductions, hence the fit, independent of the machine.
    progress : callable or None
        Called after every epoch with ``{"epoch", "total", "reconstruction", "kld", "l1",
        "alpha"}``; nothing is printed otherwise.

    Attributes
    ----------
    mean_, scale_ : ndarray, shape (n_features,)
        Input standardisation (training data only).
    network_ : torch.nn.Module
        Encoder and decoder mean networks, on ``device_``, in eval mode with gradients off.
    rbf_centers_ : ndarray, shape (rbf_units, n_latent [+ n_conditions])
    rbf_bandwidths_ : ndarray, shape (rbf_units,)
        λ_k of every kernel.
    rbf_weights_ : ndarray, shape (rbf_units, n_features)
        Non-negative output weights of the precision network.
    history_ : dict of list of float
        Per-epoch means over the training samples: ``total`` (the minimised loss),
        ``reconstruction`` (−RQ, nats per sample), ``kld`` (nats per sample; 0 for the
        autoencoder), ``l1`` (the penalty) and ``alpha`` (KL weight; 0 for the autoencoder).
    n_features_in_ : int
    n_conditions_in_ : int
        0 except for :class:`SynergyCVAE`.
    device_ : str
        The device actually used.
    """

    _variational = False
    _conditional = False

    def __init__(self, n_latent: int = 5, hidden: tuple[int, ...] = (128, 64), epochs: int = 300,
                 lr: float = 1e-3, batch_size: int = 128, l1: float = 1e-7,
                 grad_clip: float | None = 1.0, decoder_std: float = 0.1, rbf_units: int = 100,
                 rbf_scale: float = 1.0, rbf_floor: float = 1e-3, standardize: bool = True,
                 seed: int = 0, device: str = "cpu", dtype: str = "float64", n_threads: int | None = 1,
                 progress: ProgressCallback | None = None) -> None:
        self.n_latent = n_latent
        self.hidden = hidden
        self.epochs = epochs
        self.lr = lr
        self.batch_size = batch_size
        self.l1 = l1
        self.grad_clip = grad_clip
        self.decoder_std = decoder_std
        self.rbf_units = rbf_units
        self.rbf_scale = rbf_scale
        self.rbf_floor = rbf_floor
        self.standardize = standardize
        self.seed = seed
        self.device = device
        self.dtype = dtype
        self.n_threads = n_threads
        self.progress = progress

    # -- parameters and inputs

    def _check_params(self) -> None:
        def positive_int(name: str) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
                raise DataError(f"expected {name} a positive integer, got {v!r}")

        def positive(name: str, allow_zero: bool = False, allow_none: bool = False) -> None:
            v = getattr(self, name)
            if v is None and allow_none:
                return
            ok = isinstance(v, int | float | np.number) and not isinstance(v, bool) and math.isfinite(v)
            if not ok or v < 0 or (v == 0 and not allow_zero):
                what = "a non-negative" if allow_zero else "a positive"
                raise DataError(f"expected {name} {what} number, got {v!r}")

        for name in ("n_latent", "epochs", "batch_size", "rbf_units"):
            positive_int(name)
        if self.n_threads is not None:
            positive_int("n_threads")
        for name in ("lr", "decoder_std", "rbf_scale", "rbf_floor"):
            positive(name)
        positive("l1", allow_zero=True)
        positive("grad_clip", allow_none=True)
        h = self.hidden
        if (not isinstance(h, tuple | list) or not h
                or not all(isinstance(w, int | np.integer) and not isinstance(w, bool) and w >= 1
                           for w in h)):
            raise DataError(f"expected hidden a non-empty tuple of positive integers, got {h!r}")
        if self.dtype not in _DTYPES:
            raise DataError(f"expected dtype one of {sorted(_DTYPES)}, got {self.dtype!r}")

    def _resolve_device(self) -> torch.device:
        if self.device == "auto":
            return torch.device("cuda" if torch.cuda.is_available() else "cpu")
        try:
            dev = torch.device(self.device)
        except (RuntimeError, TypeError):
            raise DataError(f"expected device 'cpu', 'cuda[:n]' or 'auto', got {self.device!r}") from None
        if dev.type == "cuda" and not torch.cuda.is_available():
            raise DataError(f"expected device 'cpu' or 'auto' (CUDA is not available), got {self.device!r}")
        if dev.type not in ("cpu", "cuda"):
            raise DataError(f"expected device 'cpu', 'cuda[:n]' or 'auto', got {self.device!r}")
        return dev

    def _check_c(self, c: Any, rows: int, fitting: bool = False) -> np.ndarray | None:
        name = type(self).__name__
        if not self._conditional:
            if c is not None:
                raise DataError(f"expected no condition for {name} (use SynergyCVAE), got c "
                                 f"of shape {np.shape(c)}")
            return None
        if c is None:
            raise DataError(f"expected a condition matrix c with one row per sample for {name}, got None")
        width = None if fitting else self.n_conditions_in_
        return check_matrix(c, "c", "condition", width=width, rows=rows)

    def _check_x(self, X: Any) -> np.ndarray:
        check_is_fitted(self, "network_")
        return checked_input(self, X, reset=False)

    def _fit_conditions(self, y: Any, rows: int) -> np.ndarray | None:
        """The conditions ``fit`` trains on: ``y`` for :class:`SynergyCVAE` (a vector is one
        condition column); ignored otherwise, as a transformer ignores the targets a
        scikit-learn pipeline passes every step."""
        if not self._conditional:
            return None
        if y is not None:
            try:
                y = np.asarray(y, dtype=np.float64)
            except (TypeError, ValueError):
                raise DataError(f"expected conditions as a numeric array, got {type(y).__name__}") from None
            if y.ndim == 1:
                y = y[:, None]
        return self._check_c(y, rows, fitting=True)

    # -- torch plumbing

    def _t(self, A: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(A, dtype=_DTYPES[self.dtype], device=torch.device(self.device_))

    def _tensors(self) -> dict[str, torch.Tensor]:
        """Normalisation and RBF parameters as tensors on the model's device (cached)."""
        cache: dict[str, torch.Tensor] | None = self.__dict__.get("_tensor_cache")
        if cache is None:
            cache = {k: self._t(getattr(self, k + "_")) for k in
                     ("mean", "scale", "c_mean", "c_scale", "rbf_centers", "rbf_bandwidths",
                      "rbf_weights")}
            self.__dict__["_tensor_cache"] = cache
        return cache

    def _std_c(self, c: torch.Tensor | None) -> torch.Tensor | None:
        if c is None:
            return None
        t = self._tensors()
        return (c - t["c_mean"]) / t["c_scale"]

    # -- fitting

    def fit(self, X: np.ndarray, y: np.ndarray | None = None) -> SynergyAE:
        """Train on postures ``X``, shape (n_samples, n_features) (both steps; module docstring).

        ``y`` is the condition matrix, shape (n_samples, n_conditions), for
        :class:`SynergyCVAE`; the other kinds ignore it.
        """
        self._check_params()
        X = checked_input(self, X, reset=True)
        C = self._fit_conditions(y, X.shape[0])
        dev = self._resolve_device()
        dt = _DTYPES[self.dtype]
        self.__dict__.pop("_tensor_cache", None)

        self.n_conditions_in_ = 0 if C is None else C.shape[1]
        self.device_ = str(dev)
        self.mean_, self.scale_ = self._moments(X)
        if C is None:
            self.c_mean_, self.c_scale_ = np.zeros(0), np.ones(0)
        else:
            self.c_mean_, self.c_scale_ = self._moments(C)
        Xs = torch.as_tensor((X - self.mean_) / self.scale_, dtype=dt, device=dev)
        Cs = None if C is None else torch.as_tensor((C - self.c_mean_) / self.c_scale_, dtype=dt,
                                                    device=dev)

        gen = torch.Generator().manual_seed(int(self.seed))
        noise = torch.Generator(device=dev).manual_seed(int(self.seed) + 1)
        with torch.random.fork_rng(devices=[]):  # nn.Linear's own init draws from the global RNG
            net = _Net(X.shape[1], self.n_conditions_in_, int(self.n_latent), tuple(self.hidden),
                       self._variational, dt)
        _init_net(net, gen)
        net.to(dev)
        from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]

        # the k-means and NNLS of step 2 too: their sums then do not depend on the threads the
        # caller runs (the serial executor's process had two, a Dask worker one: RBF weights 1e-11 apart)
        with threadpool_limits(limits=self.n_threads):  # None: the libraries' own setting
            self.history_ = self._train(net, Xs, Cs, gen, noise)
            net.eval().requires_grad_(False)  # frozen: decoder_torch differentiates w.r.t. z only
            self.network_ = net
            with torch.no_grad():
                mu, _ = net.encode(Xs, Cs)
                codes = mu if Cs is None else torch.cat([mu, Cs], dim=-1)
                sq = (net.decode(mu, Cs) - Xs) ** 2
            centers, lambdas, weights = fit_rbf_precision(
                codes.cpu().double().numpy(), sq.cpu().double().numpy(), int(self.rbf_units),
                float(self.rbf_floor), float(self.rbf_scale), int(self.seed))
        self.rbf_centers_, self.rbf_bandwidths_, self.rbf_weights_ = centers, lambdas, weights
        self._tensors()  # built now: transform leaves the estimator as it is
        return self

    def _moments(self, A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not self.standardize:
            return np.zeros(A.shape[1]), np.ones(A.shape[1])
        sd = A.std(axis=0)
        return A.mean(axis=0), np.where(sd > 0, sd, 1.0)

    _cpu_trainer = "numpy"  # "torch" runs the CPU training through autograd (the tests' reference)

    def _train(self, net: _Net, Xs: torch.Tensor, Cs: torch.Tensor | None, gen: torch.Generator,
               noise: torch.Generator) -> dict[str, list[float]]:
        """The first training step (module docstring): on the CPU in NumPy (:mod:`._mlp`, why
        there), on a GPU through torch's autograd; the same objective, optimiser and random
        streams either way."""
        if Xs.device.type == "cpu" and self._cpu_trainer == "numpy":
            return self._train_numpy(net, Xs, Cs, gen, noise)
        return self._train_torch(net, Xs, Cs, gen, noise)

    def _loss_constants(self, d: int) -> tuple[float, float, np.ndarray]:
        """(NLL constant per sample, 1 / σ², the KL weight α per epoch)."""
        nll_const = d * (math.log(float(self.decoder_std)) + 0.5 * math.log(2.0 * math.pi))
        alphas = kl_schedule(int(self.epochs)) if self._variational else np.zeros(int(self.epochs))
        return nll_const, 1.0 / float(self.decoder_std) ** 2, alphas

    def _train_numpy(self, net: _Net, Xs: torch.Tensor, Cs: torch.Tensor | None, gen: torch.Generator,
                     noise: torch.Generator) -> dict[str, list[float]]:
        from synpipe.core import _mlp

        n, d = Xs.shape
        nll_const, inv_var, alphas = self._loss_constants(d)
        params = list(net.parameters())  # encoder, enc_mean[, enc_logstd], decoder, dec_mean
        flat = _mlp.FlatParams([p.detach().numpy() for p in params])
        layers = flat.layers()
        k, v = len(self.hidden), int(self._variational)
        mlp = _mlp.Net(encoder=layers[:k], enc_mean=layers[k], enc_logstd=layers[k + 1] if v else None,
                       decoder=layers[k + 1 + v:2 * k + 1 + v], dec_mean=layers[2 * k + 1 + v],
                       logstd_range=_LOGSTD_RANGE)
        X = Xs.numpy()
        C = None if Cs is None else Cs.numpy()
        opt = _mlp.Adam(flat.theta, float(self.lr))
        bs, latent, l1 = int(self.batch_size), int(self.n_latent), float(self.l1)
        history: dict[str, list[float]] = {k: [] for k in ("total", "reconstruction", "kld", "l1", "alpha")}
        for epoch in range(int(self.epochs)):
            alpha = float(alphas[epoch])
            perm = torch.randperm(n, generator=gen).numpy()
            sums = np.zeros(3)  # nll, kld, l1 (sample-weighted)
            for start in range(0, n, bs):
                idx = perm[start:start + bs]
                eps = (torch.randn((idx.shape[0], latent), generator=noise, dtype=Xs.dtype).numpy()
                       if v else None)
                parts = _mlp.loss_and_grad(mlp, flat, X[idx], None if C is None else C[idx], eps,
                                           alpha, inv_var, nll_const, l1)
                if self.grad_clip is not None:
                    _mlp.clip_grad_norm(flat.grad, float(self.grad_clip))
                opt.step(flat.grad)
                sums += np.asarray(parts) * idx.shape[0]
            self._record(history, epoch, alpha, *(sums / n).tolist())
        with torch.no_grad():
            for p, (view, _) in zip(params, flat.views, strict=True):
                p.copy_(torch.from_numpy(view))
        return history

    def _record(self, history: dict[str, list[float]], epoch: int, alpha: float, nll_e: float,
                kld_e: float, l1_e: float) -> None:
        row = {"total": alpha * kld_e + nll_e + l1_e, "reconstruction": nll_e, "kld": kld_e,
               "l1": l1_e, "alpha": alpha}
        for k, v in row.items():
            history[k].append(v)
        if self.progress is not None:
            self.progress({"epoch": epoch, **row})

    def _train_torch(self, net: _Net, Xs: torch.Tensor, Cs: torch.Tensor | None, gen: torch.Generator,
                     noise: torch.Generator) -> dict[str, list[float]]:
        n, d = Xs.shape
        nll_const, inv_var, alphas = self._loss_constants(d)
        params = list(net.parameters())
        weights = [m.weight for m in net.modules() if isinstance(m, nn.Linear)]
        opt = torch.optim.Adam(params, lr=float(self.lr))
        bs = int(self.batch_size)
        history: dict[str, list[float]] = {k: [] for k in ("total", "reconstruction", "kld", "l1", "alpha")}
        was_det = torch.are_deterministic_algorithms_enabled()
        was_warn = torch.is_deterministic_algorithms_warn_only_enabled()
        was_threads = torch.get_num_threads()
        torch.use_deterministic_algorithms(True, warn_only=True)
        if self.n_threads is not None:
            torch.set_num_threads(int(self.n_threads))
        net.train()
        try:
            for epoch in range(int(self.epochs)):
                alpha = float(alphas[epoch])
                perm = torch.randperm(n, generator=gen).to(Xs.device)
                sums = torch.zeros(3, dtype=Xs.dtype, device=Xs.device)  # nll, kld, l1 (sample-weighted)
                for start in range(0, n, bs):
                    idx = perm[start:start + bs]
                    xb = Xs[idx]
                    cb = None if Cs is None else Cs[idx]
                    mu, logstd = net.encode(xb, cb)
                    if logstd is not None:
                        std = logstd.exp()
                        eps = torch.randn(mu.shape, generator=noise, dtype=mu.dtype, device=mu.device)
                        z = mu + std * eps
                        kld = 0.5 * (mu ** 2 + std ** 2 - 1.0 - 2.0 * logstd).sum(-1).mean()
                    else:
                        z = mu
                        kld = torch.zeros((), dtype=mu.dtype, device=mu.device)
                    nll = 0.5 * inv_var * ((xb - net.decode(z, cb)) ** 2).sum(-1).mean() + nll_const
                    l1 = float(self.l1) * torch.stack([w.abs().sum() for w in weights]).sum()
                    loss = alpha * kld + nll + l1
                    opt.zero_grad(set_to_none=True)
                    loss.backward()
                    if self.grad_clip is not None:
                        nn.utils.clip_grad_norm_(params, float(self.grad_clip))
                    opt.step()
                    sums += torch.stack([nll, kld, l1]).detach() * idx.shape[0]
                self._record(history, epoch, alpha, *(sums / n).tolist())
        finally:
            torch.use_deterministic_algorithms(was_det, warn_only=was_warn)
            torch.set_num_threads(was_threads)
        return history

    def fit_transform(self, X: np.ndarray, y: np.ndarray | None = None) -> np.ndarray:
        """``fit(X, y).transform(X)`` (with the conditions ``y`` for :class:`SynergyCVAE`)."""
        self.fit(X, y)
        Xc = self._check_x(X)
        return self.transform(Xc, self._fit_conditions(y, Xc.shape[0]))

    # -- mapping

    def transform(self, X: np.ndarray, c: np.ndarray | None = None) -> np.ndarray:
        """Latent codes (encoder means), shape (n_samples, n_latent)."""
        X = self._check_x(X)
        C = self._check_c(c, X.shape[0])
        t = self._tensors()
        with torch.no_grad():
            xs = (self._t(X) - t["mean"]) / t["scale"]
            mu, _ = self.network_.encode(xs, None if C is None else self._std_c(self._t(C)))
        return np.asarray(mu.cpu().double().numpy())

    def _check_z(self, Z: Any, c: Any) -> tuple[np.ndarray, np.ndarray | None]:
        check_is_fitted(self, "network_")
        Zm = check_matrix(Z, "Z", "latent", width=int(self.n_latent))
        return Zm, self._check_c(c, Zm.shape[0])

    def decoder_torch(self, z: torch.Tensor,
                      c: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """Differentiable decoder: mean and standard deviation in data units.

        Works with autograd and :mod:`torch.func` (``jacrev``, ``jacfwd``, ``vmap``), for the
        Riemannian metric ``M(z) = J_μᵀJ_μ + J_σᵀJ_σ``.

        Parameters
        ----------
        z : Tensor, shape (..., n_latent)
            Latent points (converted to the model's dtype and device).
        c : Tensor, shape (..., n_conditions), optional
            Raw condition (as from :func:`condition_matrix`), :class:`SynergyCVAE` only.

        Returns
        -------
        mu, sigma : Tensor, shape (..., n_features)
            Decoder mean and RBF standard deviation ``σ = β^-½`` in data units.
        """
        check_is_fitted(self, "network_")
        name = type(self).__name__
        if self._conditional and c is None:
            raise DataError(f"expected a condition tensor c for {name}, got None")
        if not self._conditional and c is not None:
            raise DataError(f"expected no condition for {name} (use SynergyCVAE), got c of shape "
                             f"{tuple(c.shape)}")
        t = self._tensors()
        z = z.to(dtype=t["mean"].dtype, device=t["mean"].device)
        cs = None if c is None else self._std_c(c.to(dtype=t["mean"].dtype, device=t["mean"].device))
        mu = self.network_.decode(z, cs)
        zin = z if cs is None else torch.cat([z, cs], dim=-1)
        d2 = ((zin.unsqueeze(-2) - t["rbf_centers"]) ** 2).sum(-1)
        beta = torch.exp(-t["rbf_bandwidths"] * d2) @ t["rbf_weights"] + float(self.rbf_floor)
        return mu * t["scale"] + t["mean"], torch.rsqrt(beta) * t["scale"]

    def decoder_jet(self, z: torch.Tensor, v: torch.Tensor, c: torch.Tensor | None = None
                    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The stacked decoder f = [μ; σ], its Jacobian and its second derivative along ``v``.

        One forward pass that carries, beside each layer's values, their derivatives with respect
        to ``z`` (the chain rule through the tanh layers, the affine mean head, the RBF precision
        and σ = β^-½).  This is what the geodesic solver needs at every iteration
        (:func:`synpipe.core.riemann.geodesic_acceleration`); the generic path there nests
        ``torch.func`` transforms (``vmap`` of ``jacfwd`` and of a ``jvp`` of a ``jvp``), whose
        dispatch made one evaluation of the geodesic ODE cost 30-40 times these few batched
        matrix products for networks of this size (29-38 ms against 0.9 ms, 30 points, a 5-D
        VAE).  ``tests/core/test_vae.py`` checks that both agree.

        Parameters
        ----------
        z, v : Tensor, shape (n, n_latent)
            Latent points and a direction at each.
        c : Tensor, shape (n, n_conditions), optional
            Raw condition (:class:`SynergyCVAE`); held fixed (no derivative with respect to it).

        Returns
        -------
        f : Tensor, shape (n, 2 n_features)
            ``[μ(z), σ(z)]`` in data units, as :meth:`decoder_torch`.
        J : Tensor, shape (n, 2 n_features, n_latent)
            ∂f/∂z.
        h : Tensor, shape (n, 2 n_features)
            f''(z)[v, v], the second derivative of f along ``v``.
        """
        check_is_fitted(self, "network_")
        t = self._tensors()
        dt, dev = t["mean"].dtype, t["mean"].device
        z = z.to(dtype=dt, device=dev)
        v = v.to(dtype=dt, device=dev)
        if z.ndim != 2 or v.shape != z.shape or z.shape[1] != int(self.n_latent):
            raise DataError(f"expected z and v of equal shape (n, {int(self.n_latent)}), got "
                             f"{tuple(z.shape)} and {tuple(v.shape)}")
        if self._conditional != (c is not None):
            raise DataError(f"expected {'a' if self._conditional else 'no'} condition tensor c for "
                             f"{type(self).__name__}")
        n, d = z.shape
        cs = None if c is None else self._std_c(c.to(dtype=dt, device=dev))
        x = z if cs is None else torch.cat([z, cs], dim=-1)
        # rows of Jx: ∂x/∂z_k (the condition's columns do not move); hx: x''[v, v]
        Jx = torch.eye(d, x.shape[1], dtype=dt, device=dev).expand(n, d, x.shape[1])
        hx = torch.zeros_like(x)
        layers = list(self.network_.decoder)
        for lin, act in zip(layers[0::2], layers[1::2], strict=True):
            if not isinstance(lin, nn.Linear) or not isinstance(act, nn.Tanh):
                raise DataError(f"expected tanh layers in the decoder, got {type(lin).__name__}, "
                                 f"{type(act).__name__}")
            u, Ju, hu = lin(x), Jx @ lin.weight.T, hx @ lin.weight.T
            du = torch.einsum("nk,nkm->nm", v, Ju)  # u̇ = ∂u v
            x = torch.tanh(u)
            s = 1.0 - x * x  # tanh'
            Jx = s.unsqueeze(1) * Ju
            hx = s * hu - 2.0 * x * s * du * du  # tanh'' = -2 tanh tanh'
        head = self.network_.dec_mean
        mu = head(x) * t["scale"] + t["mean"]
        J_mu = (Jx @ head.weight.T) * t["scale"]
        h_mu = (hx @ head.weight.T) * t["scale"]
        # σ = β^-½ with β = Σ_k w_k exp(-λ_k ‖x - c_k‖²) + floor; derivatives along z only
        zin = z if cs is None else torch.cat([z, cs], dim=-1)
        diff = zin.unsqueeze(-2) - t["rbf_centers"]  # (n, K, p)
        lam = t["rbf_bandwidths"]
        phi = torch.exp(-lam * (diff * diff).sum(-1))  # (n, K)
        dz = diff[..., :d]
        proj = (dz * v.unsqueeze(1)).sum(-1)  # (x - c_k)·v
        J_phi = (-2.0 * lam * phi).unsqueeze(1) * dz.transpose(1, 2)  # (n, d, K)
        d_phi = -2.0 * lam * proj * phi
        h_phi = phi * ((2.0 * lam * proj) ** 2 - 2.0 * lam * (v * v).sum(-1, keepdim=True))
        W = t["rbf_weights"]
        beta = phi @ W + float(self.rbf_floor)
        J_beta, d_beta, h_beta = J_phi @ W, d_phi @ W, h_phi @ W
        s1 = -0.5 * beta ** -1.5  # (β^-½)'
        s2 = 0.75 * beta ** -2.5  # (β^-½)''
        sigma = torch.rsqrt(beta) * t["scale"]
        J_sigma = s1.unsqueeze(1) * J_beta * t["scale"]
        h_sigma = (s2 * d_beta * d_beta + s1 * h_beta) * t["scale"]
        f = torch.cat([mu, sigma], dim=1)
        J = torch.cat([J_mu, J_sigma], dim=2).transpose(1, 2)
        return f, J, torch.cat([h_mu, h_sigma], dim=1)

    def geometry(self, c: np.ndarray | None = None) -> DecoderGeometry:
        """The decoder for :mod:`synpipe.core.riemann`, with its fast derivatives.

        A callable ``z -> (μ, σ)`` (as :meth:`decoder_torch`) that also has ``jet``
        (:meth:`decoder_jet`), which the geodesic solver and the metric use instead of
        differentiating the callable.  ``c``: the condition (one row, or one per point) of a
        :class:`SynergyCVAE`.
        """
        check_is_fitted(self, "network_")
        C = self._check_c(c, 1)
        return DecoderGeometry(self, None if C is None else self._t(C))

    def decode_mean_std(self, Z: np.ndarray, c: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Decoder mean and standard deviation in data units, each (n_samples, n_features)."""
        Zm, C = self._check_z(Z, c)
        with torch.no_grad():
            mu, sigma = self.decoder_torch(self._t(Zm), None if C is None else self._t(C))
        return np.asarray(mu.cpu().double().numpy()), np.asarray(sigma.cpu().double().numpy())

    def precision(self, Z: np.ndarray, c: np.ndarray | None = None) -> np.ndarray:
        """Decoder precision β = σ⁻² in data units⁻², shape (n_samples, n_features)."""
        return np.asarray(self.decode_mean_std(Z, c)[1] ** -2.0)

    def inverse_transform(self, Z: np.ndarray, c: np.ndarray | None = None) -> np.ndarray:
        """Postures (decoder means) in data units, shape (n_samples, n_features).

        The mean network only: the RBF standard deviation (:meth:`decode_mean_std`) is not
        evaluated, which makes decoding the many points of the smoothness measures several
        times faster.
        """
        check_is_fitted(self, "network_")
        Zm, C = self._check_z(Z, c)
        t = self._tensors()
        with torch.no_grad():
            cs = None if C is None else self._std_c(self._t(C))
            mu = self.network_.decode(self._t(Zm), cs) * t["scale"] + t["mean"]
        return np.asarray(mu.cpu().double().numpy())

    def reconstruct(self, X: np.ndarray, c: np.ndarray | None = None) -> np.ndarray:
        """``inverse_transform(transform(X))``, shape (n_samples, n_features)."""
        return self.inverse_transform(self.transform(X, c), c)

    def mse(self, X: np.ndarray, c: np.ndarray | None = None) -> float:
        """Mean squared reconstruction error over all samples and features, data units²."""
        X = self._check_x(X)
        return float(np.mean((self.reconstruct(X, c) - X) ** 2))

    def score(self, X: np.ndarray, y: np.ndarray | None = None) -> float:
        """The negative :meth:`mse` (``y``: the conditions of :class:`SynergyCVAE`): larger is
        better, as scikit-learn's model selection (``GridSearchCV``) expects."""
        Xc = self._check_x(X)
        return -self.mse(Xc, self._fit_conditions(y, Xc.shape[0]))

    # -- export

    def _json_params(self) -> dict[str, Any]:
        p = {k: v for k, v in self.get_params().items() if k != "progress"}
        p["hidden"] = [int(w) for w in p["hidden"]]
        return p

    def to_state(self) -> dict[str, Any]:
        """Everything needed to rebuild the fitted model, loadable with ``weights_only=True``.

        Returns
        -------
        dict
            ``format``, ``class``, ``params`` (constructor parameters but ``progress``),
            ``inputs`` (feature and condition counts), ``normalisation`` (mean, scale,
            c_mean, c_scale as lists of float, data units), ``architecture`` (layer sizes,
            activation, latent kind, units), ``rbf`` (centers, bandwidths, weights tensors,
            float64, and the floor), ``state_dict`` (network tensors, CPU) and ``history``.
            Only dicts, lists, str, int, float, bool, None and tensors.
        """
        check_is_fitted(self, "network_")
        h = [int(w) for w in self.hidden]
        nc, d, L = self.n_conditions_in_, self.n_features_in_, int(self.n_latent)
        enc = [d + nc, *h, L]
        dec = [L + nc, *reversed(h), d]
        return {
            "format": STATE_FORMAT,
            "class": type(self).__name__,
            "params": self._json_params(),
            "inputs": {"n_features": d, "n_conditions": nc},
            "normalisation": {"mean": self.mean_.tolist(), "scale": self.scale_.tolist(),
                              "c_mean": self.c_mean_.tolist(), "c_scale": self.c_scale_.tolist()},
            "architecture": {
                "encoder_sizes": enc, "decoder_sizes": dec, "activation": "tanh",
                "encoder": "gaussian (mean, log-std heads)" if self._variational else "deterministic",
                "decoder": "gaussian: mean head; std = rbf_precision^-1/2",
                "units": "networks in standardised units; decoder_torch in data units",
            },
            "rbf": {"centers": torch.from_numpy(self.rbf_centers_.copy()),
                    "bandwidths": torch.from_numpy(self.rbf_bandwidths_.copy()),
                    "weights": torch.from_numpy(self.rbf_weights_.copy()),
                    "floor": float(self.rbf_floor)},
            "state_dict": {k: v.detach().cpu().clone() for k, v in self.network_.state_dict().items()},
            "history": {k: list(v) for k, v in self.history_.items()},
        }

    @classmethod
    def from_state(cls, state: dict[str, Any], device: str | None = None) -> SynergyAE:
        """The fitted model of :meth:`to_state`; ``device`` overrides the stored one."""
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            got = state.get("format") if isinstance(state, dict) else type(state).__name__
            raise DataError(f"expected a synergy model state of format {STATE_FORMAT!r}, got {got!r}")
        kinds: dict[str, type[SynergyAE]] = {k.__name__: k for k in (SynergyAE, SynergyVAE, SynergyCVAE)}
        name = state.get("class")
        klass = kinds.get(str(name))
        if klass is None or not issubclass(klass, cls):
            raise DataError(f"expected a {cls.__name__} state, got class {name!r}")
        params = dict(state["params"])
        params["hidden"] = tuple(params["hidden"])
        if device is not None:
            params["device"] = device
        m = klass(**params)
        m._check_params()
        dev = m._resolve_device()
        norm = state["normalisation"]
        m.mean_, m.scale_ = np.asarray(norm["mean"], float), np.asarray(norm["scale"], float)
        m.c_mean_, m.c_scale_ = np.asarray(norm["c_mean"], float), np.asarray(norm["c_scale"], float)
        m.n_features_in_ = int(state["inputs"]["n_features"])
        m.n_conditions_in_ = int(state["inputs"]["n_conditions"])
        m.device_ = str(dev)
        with torch.random.fork_rng(devices=[]):
            net = _Net(m.n_features_in_, m.n_conditions_in_, int(m.n_latent), m.hidden,
                       m._variational, _DTYPES[m.dtype])
        net.load_state_dict(state["state_dict"])
        net.to(dev).eval().requires_grad_(False)
        m.network_ = net
        rbf = state["rbf"]
        m.rbf_centers_ = rbf["centers"].double().numpy().copy()
        m.rbf_bandwidths_ = rbf["bandwidths"].double().numpy().copy()
        m.rbf_weights_ = rbf["weights"].double().numpy().copy()
        m.history_ = {k: list(v) for k, v in state["history"].items()}
        return m

class SynergyVAE(SynergyAE):
    """Variational autoencoder synergies with an RBF decoder precision (seed 000, IV).

    Same parameters and attributes as :class:`SynergyAE`; the encoder is Gaussian (mean and
    log-std heads) and training minimises ``α·KLD − RQ`` with the KL schedule of
    :func:`kl_schedule`.  Defaults follow Table I (300 epochs, Adam 1e-3, L1 1e-7, clip 1,
    100 RBF units); use ``n_latent=10`` for posture + velocity.
    """

    _variational = True


class SynergyCVAE(SynergyVAE):
    """Conditional VAE: encoder and decoder also see a condition ``c`` (seed 001).

    ``c`` is typically :func:`condition_matrix` (one-hot grasp type and the grasp size);
    every column is standardised with its training mean and standard deviation
    (``c_mean_``, ``c_scale_``) when ``standardize``.  All methods take the raw ``c`` with
    one row per sample; the RBF precision network is a function of ``[z, c]`` (standardised
    c), so conditions never seen in training are uncertain too.

    Attributes
    ----------
    c_mean_, c_scale_ : ndarray, shape (n_conditions,)
    (and those of :class:`SynergyAE`)
    """

    _conditional = True

    def generate(self, c: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
        """Postures for condition ``c`` decoded from ``n`` latent draws z ~ N(0, I).

        Parameters
        ----------
        c : ndarray, shape (n_conditions,) or (1, n_conditions) or (n, n_conditions)
            The requested condition (raw units, as from :func:`condition_matrix`).
        n : int
            Number of postures.
        seed : int
            Seed of the latent draws.

        Returns
        -------
        X : ndarray, shape (n, n_features)
            Decoder means in data units.
        """
        check_is_fitted(self, "network_")
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise DataError(f"expected n a positive integer, got {n!r}")
        try:
            C = np.atleast_2d(np.asarray(c, dtype=np.float64))
        except (TypeError, ValueError):
            raise DataError(f"expected c as a numeric array, got {type(c).__name__}") from None
        if C.ndim == 2 and C.shape[0] == 1:
            C = np.repeat(C, n, axis=0)
        Z = np.random.default_rng(seed).standard_normal((int(n), int(self.n_latent)))
        return self.inverse_transform(Z, C)


class DecoderGeometry:
    """A fitted autoencoder's decoder as :mod:`synpipe.core.riemann` takes it (see
    :meth:`SynergyAE.geometry`): ``decoder(z) -> (mu, sigma)`` plus ``jet(z, v)``."""

    def __init__(self, model: SynergyAE, c: torch.Tensor | None) -> None:
        self.model, self.c = model, c

    def _cond(self, n: int) -> torch.Tensor | None:
        return None if self.c is None else self.c.expand(n, self.c.shape[-1])

    def __call__(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.model.decoder_torch(z, self._cond(z.shape[0]))

    def jet(self, z: torch.Tensor, v: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        return self.model.decoder_jet(z, v, self._cond(z.shape[0]))
