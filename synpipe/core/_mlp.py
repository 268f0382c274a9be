"""The first training step of :mod:`synpipe.core.vae` on the CPU, in NumPy.

Why by hand: the synergy networks are tiny (``14 -> 128 -> 64 -> 5`` and back, batches of 128
rows), so a torch training step is bound by the operator dispatch of eager mode, not by
arithmetic: ``bench/neural.py`` measured 5.56 CPU-ms per step of seed 000's posture VAE
(float64, one thread) for a plain PyTorch loop, against 1.85 CPU-ms for the same forward pass,
backward pass and Adam update written as NumPy calls on one flat parameter vector.
torch.compile would remove the dispatch but needs a C++ toolchain and a compilation
in every worker process; JAX is a second framework for one loop.  The trainings
were most of the demo's CPU time (issue 17), so the loop is written here and checked against
torch's autograd and ``torch.optim.Adam`` (``tests/core/test_mlp.py``).

What is computed is exactly :meth:`synpipe.core.vae.SynergyAE._train_torch`'s objective: the
batch-mean Gaussian negative log-likelihood at a fixed decoder standard deviation, ``α`` times
the batch-mean KL divergence of the encoder's Gaussian (VAE and CVAE), the L1 penalty on the
weight matrices, global gradient-norm clipping (``torch.nn.utils.clip_grad_norm_``, including
its 1e-6) and Adam with torch's defaults (β = 0.9, 0.999; ε = 1e-8; no weight decay).  The
random streams are torch's: the caller draws each epoch's permutation and each batch's
reparameterisation noise from the same ``torch.Generator`` objects in the same order, so the
two trainers differ by floating-point rounding only (OpenBLAS against MKL sums).

The parameters live in one contiguous vector whose slices are the layers' weight matrices
(torch's ``(out, in)`` layout) and biases, in the order of ``net.parameters()``; the gradient is
a vector of the same layout, so clipping and Adam are a handful of whole-vector operations.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

Array = np.ndarray
Noise = Callable[[int], Array]
"""``noise(rows)``: the standard-normal reparameterisation draws of one batch, (rows, latent)."""


@dataclass
class Layer:
    """Views of one affine layer's weight ``(out, in)`` and bias into the flat vectors."""

    w: Array
    b: Array
    gw: Array
    gb: Array


class FlatParams:
    """Parameters as one vector with per-tensor views (torch layout), and its gradient."""

    def __init__(self, tensors: Sequence[Array]) -> None:
        dtype = tensors[0].dtype
        self.theta = np.concatenate([np.asarray(t, dtype=dtype).ravel() for t in tensors])
        self.grad = np.zeros_like(self.theta)
        self.views: list[tuple[Array, Array]] = []
        start = 0
        for t in tensors:
            n = int(np.prod(t.shape))
            self.views.append((self.theta[start:start + n].reshape(t.shape),
                               self.grad[start:start + n].reshape(t.shape)))
            start += n

    def layers(self) -> list[Layer]:
        """Consecutive (weight, bias) pairs as layers."""
        v = self.views
        return [Layer(v[i][0], v[i + 1][0], v[i][1], v[i + 1][1]) for i in range(0, len(v), 2)]


class Adam:
    """``torch.optim.Adam`` (defaults, no weight decay, no amsgrad) on one flat vector."""

    def __init__(self, theta: Array, lr: float, betas: tuple[float, float] = (0.9, 0.999),
                 eps: float = 1e-8) -> None:
        self.theta, self.lr, self.betas, self.eps = theta, lr, betas, eps
        self.m = np.zeros_like(theta)
        self.v = np.zeros_like(theta)
        self.t = 0
        self._tmp = np.empty_like(theta)

    def step(self, g: Array) -> None:
        b1, b2 = self.betas
        self.t += 1
        m, v, tmp = self.m, self.v, self._tmp
        m += (g - m) * (1.0 - b1)                      # torch: exp_avg.lerp_(grad, 1 - β1)
        v *= b2
        np.multiply(g, g, out=tmp)
        v += tmp * (1.0 - b2)                          # exp_avg_sq.mul_(β2).addcmul_(g, g, 1 - β2)
        bc1 = 1.0 - b1 ** self.t
        bc2_sqrt = (1.0 - b2 ** self.t) ** 0.5
        np.sqrt(v, out=tmp)
        tmp /= bc2_sqrt
        tmp += self.eps                                # denom = sqrt(v) / sqrt(bc2) + ε
        np.divide(m, tmp, out=tmp)
        tmp *= self.lr / bc1
        self.theta -= tmp                              # θ -= lr / bc1 · m / denom


@dataclass
class Net:
    """The encoder and decoder of :class:`synpipe.core.vae._Net` as flat-vector layers.

    ``encoder`` and ``decoder`` are the tanh layers; ``enc_mean``, ``enc_logstd`` (VAE and
    CVAE only) and ``dec_mean`` the affine heads.
    """

    encoder: list[Layer]
    enc_mean: Layer
    enc_logstd: Layer | None
    decoder: list[Layer]
    dec_mean: Layer
    logstd_range: tuple[float, float]

    def weights(self) -> list[Layer]:
        heads = [self.enc_mean, *([self.enc_logstd] if self.enc_logstd is not None else [])]
        return [*self.encoder, *heads, *self.decoder, self.dec_mean]


def _tanh_forward(layers: Sequence[Layer], a: Array) -> list[Array]:
    """Inputs of every layer and the last output: ``[a, tanh(a W1ᵀ + b1), ...]``."""
    acts = [a]
    for L in layers:
        h = acts[-1] @ L.w.T
        h += L.b
        np.tanh(h, out=h)
        acts.append(h)
    return acts


def _affine_back(L: Layer, x: Array, d: Array) -> None:
    """Accumulate the gradient of ``y = x Wᵀ + b`` given ``d = ∂loss/∂y``."""
    L.gw += d.T @ x
    L.gb += d.sum(axis=0)


def _tanh_back(layers: Sequence[Layer], acts: Sequence[Array], d: Array, need_input: bool) -> Array | None:
    """Back through the tanh layers from ``d = ∂loss/∂(last output)``; ∂loss/∂input if asked."""
    for i in range(len(layers) - 1, -1, -1):
        h = acts[i + 1]
        d = d * (1.0 - h * h)
        _affine_back(layers[i], acts[i], d)
        if i > 0 or need_input:
            d = d @ layers[i].w
    return d if need_input else None


def loss_and_grad(net: Net, flat: FlatParams, x: Array, c: Array | None, eps: Array | None,
                  alpha: float, inv_var: float, nll_const: float, l1: float) -> tuple[float, float, float]:
    """Forward and backward pass of one batch: fills ``flat.grad``, returns (nll, kld, l1 term).

    ``x`` (rows, D) standardised postures, ``c`` their conditions (CVAE) or None, ``eps`` the
    batch's standard-normal draws (VAE and CVAE) or None.
    """
    rows = x.shape[0]
    flat.grad.fill(0.0)
    enc_in = x if c is None else np.concatenate([x, c], axis=1)
    enc = _tanh_forward(net.encoder, enc_in)
    h = enc[-1]
    mu = h @ net.enc_mean.w.T
    mu += net.enc_mean.b
    if net.enc_logstd is not None:
        raw = h @ net.enc_logstd.w.T
        raw += net.enc_logstd.b
        lo, hi = net.logstd_range
        logstd = np.clip(raw, lo, hi)
        std = np.exp(logstd)
        z = mu + std * eps
        kld = 0.5 * float((mu * mu + std * std - 1.0 - 2.0 * logstd).sum()) / rows
    else:
        z, kld = mu, 0.0
    dec_in = z if c is None else np.concatenate([z, c], axis=1)
    dec = _tanh_forward(net.decoder, dec_in)
    out = dec[-1] @ net.dec_mean.w.T
    out += net.dec_mean.b
    resid = x - out
    nll = 0.5 * inv_var * float((resid * resid).sum()) / rows + nll_const
    l1_term = l1 * float(sum(np.abs(L.w).sum() for L in net.weights()))

    d_out = resid * (-inv_var / rows)
    _affine_back(net.dec_mean, dec[-1], d_out)
    d_z = _tanh_back(net.decoder, dec, d_out @ net.dec_mean.w, need_input=True)
    assert d_z is not None
    d_z = d_z[:, :mu.shape[1]]
    if net.enc_logstd is not None:
        d_mu = d_z + mu * (alpha / rows)
        d_logstd = d_z * eps * std + (std * std - 1.0) * (alpha / rows)
        d_logstd *= (raw >= lo) & (raw <= hi)                # torch.clamp passes the gradient inside
        _affine_back(net.enc_logstd, h, d_logstd)
        d_h = d_mu @ net.enc_mean.w + d_logstd @ net.enc_logstd.w
    else:
        d_mu = d_z
        d_h = d_mu @ net.enc_mean.w
    _affine_back(net.enc_mean, h, d_mu)
    _tanh_back(net.encoder, enc, d_h, need_input=False)
    if l1:
        for L in net.weights():
            L.gw += l1 * np.sign(L.w)
    return nll, kld, l1_term


def clip_grad_norm(g: Array, max_norm: float) -> None:
    """``torch.nn.utils.clip_grad_norm_`` on one flat gradient (in place)."""
    total = float(np.sqrt(np.dot(g, g)))
    coef = max_norm / (total + 1e-6)
    if coef < 1.0:
        g *= coef
