"""The NumPy training step of the synergy networks (synpipe.core._mlp) against torch's autograd,
``clip_grad_norm_`` and ``torch.optim.Adam``: the fast path must train the same networks."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from synpipe.core import _mlp
from synpipe.core.vae import _LOGSTD_RANGE, SynergyAE, SynergyCVAE, SynergyVAE, _init_net, _Net

KINDS = {"ae": (False, 0), "vae": (True, 0), "cvae": (True, 4)}


def _nets(kind: str, hidden: tuple[int, ...], seed: int = 0) -> tuple[_Net, _mlp.FlatParams, _mlp.Net]:
    variational, n_cond = KINDS[kind]
    net = _Net(7, n_cond, 3, hidden, variational, torch.float64)
    _init_net(net, torch.Generator().manual_seed(seed))
    with torch.no_grad():  # non-zero biases, so that their gradients are tested too
        for p in net.parameters():
            if p.ndim == 1:
                p.add_(torch.randn(p.shape, generator=torch.Generator().manual_seed(seed + 1),
                                   dtype=p.dtype) * 0.3)
    flat = _mlp.FlatParams([p.detach().numpy() for p in net.parameters()])
    layers = flat.layers()
    k, v = len(hidden), int(variational)
    mlp = _mlp.Net(layers[:k], layers[k], layers[k + 1] if v else None, layers[k + 1 + v:2 * k + 1 + v],
                   layers[2 * k + 1 + v], _LOGSTD_RANGE)
    return net, flat, mlp


@pytest.mark.parametrize("hidden", [(16, 8), (5,)])
@pytest.mark.parametrize("kind", sorted(KINDS))
def test_the_gradient_is_torchs_autograd(kind: str, hidden: tuple[int, ...]) -> None:
    net, flat, mlp = _nets(kind, hidden)
    rng = np.random.default_rng(1)
    x = rng.standard_normal((11, 7))
    c = rng.standard_normal((11, KINDS[kind][1])) if KINDS[kind][1] else None
    eps = rng.standard_normal((11, 3)) if KINDS[kind][0] else None
    alpha, inv_var, const, l1 = 0.7, 100.0, 1.5, 1e-3
    if KINDS[kind][0]:  # one log-std outside the clamp: no gradient through it
        with torch.no_grad():
            net.enc_logstd.bias[0] = 20.0
        mlp.enc_logstd.b[0] = 20.0
    nll, kld, l1_term = _mlp.loss_and_grad(mlp, flat, x, c, eps, alpha, inv_var, const, l1)

    xt = torch.from_numpy(x)
    ct = None if c is None else torch.from_numpy(c)
    mu, logstd = net.encode(xt, ct)
    if logstd is not None:
        std = logstd.exp()
        z = mu + std * torch.from_numpy(eps)
        kld_t = 0.5 * (mu ** 2 + std ** 2 - 1.0 - 2.0 * logstd).sum(-1).mean()
    else:
        z, kld_t = mu, torch.zeros((), dtype=torch.float64)
    nll_t = 0.5 * inv_var * ((xt - net.decode(z, ct)) ** 2).sum(-1).mean() + const
    weights = [m.weight for m in net.modules() if isinstance(m, torch.nn.Linear)]
    l1_t = l1 * torch.stack([w.abs().sum() for w in weights]).sum()
    (alpha * kld_t + nll_t + l1_t).backward()
    g_t = torch.cat([p.grad.flatten() for p in net.parameters()]).numpy()
    np.testing.assert_allclose([nll, kld, l1_term], [nll_t.item(), kld_t.item(), l1_t.item()], rtol=1e-12)
    assert np.abs(g_t).max() > 1e-3
    np.testing.assert_allclose(flat.grad, g_t, rtol=1e-10, atol=1e-12 * np.abs(g_t).max())
    if KINDS[kind][0]:
        assert flat.views[2 * len(hidden) + 3][1][0] == 0.0  # the clamped log-std's bias


def test_clipping_and_adam_are_torchs() -> None:
    rng = np.random.default_rng(2)
    theta0 = rng.standard_normal(50)
    p = torch.nn.Parameter(torch.from_numpy(theta0.copy()))
    opt_t = torch.optim.Adam([p], lr=1e-2)
    theta = theta0.copy()
    opt = _mlp.Adam(theta, lr=1e-2)
    for step in range(40):
        g = rng.standard_normal(50) * (5.0 if step % 2 else 0.01)  # clipped on odd steps only
        p.grad = torch.from_numpy(g.copy())
        torch.nn.utils.clip_grad_norm_([p], 1.0)
        opt_t.step()
        _mlp.clip_grad_norm(g, 1.0)
        np.testing.assert_allclose(g, p.grad.numpy(), rtol=1e-14)
        opt.step(g)
    np.testing.assert_allclose(theta, p.detach().numpy(), rtol=1e-12, atol=1e-14)
    assert np.abs(theta - theta0).max() > 0.1


@pytest.mark.parametrize("cls", [SynergyAE, SynergyVAE, SynergyCVAE])
def test_a_numpy_fit_is_the_torch_fit_up_to_rounding(cls: type[SynergyAE]) -> None:
    """Same initialisation, batches and noise (torch's generators): after 4 epochs (120 Adam
    steps) the two trainers' weights agree to rounding; float32 to its rounding."""
    rng = np.random.default_rng(3)
    X = rng.standard_normal((900, 6)).cumsum(0) * 0.05
    y = np.c_[np.eye(2)[rng.integers(0, 2, 900)], rng.random(900)] if cls is SynergyCVAE else None
    for dtype, tol in (("float64", 1e-9), ("float32", 2e-4)):
        fits = []
        for trainer in ("torch", "numpy"):
            m = cls(n_latent=2, hidden=(16, 8), epochs=4, batch_size=32, rbf_units=5, dtype=dtype)
            m._cpu_trainer = trainer
            fits.append(m.fit(X, y))
        w = [torch.cat([p.flatten() for p in f.network_.parameters()]).double().numpy() for f in fits]
        assert np.abs(w[1] - w[0]).max() < tol * np.abs(w[0]).max(), dtype
        np.testing.assert_allclose(fits[1].history_["total"], fits[0].history_["total"], rtol=tol)
        assert all(type(v) is float for v in fits[1].history_["total"])
