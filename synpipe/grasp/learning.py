r"""Learning in synergy space (seed 004, section 3): a network from object features to synergy
coefficients, refined on the simulated hand by PI² (pure apart from the simulation it calls).

The network
-----------
Inputs: the object's shape (one-hot: cylinder, sphere, box, disc), its three extents sorted
largest first (m, times 10), and the grasp type (one-hot over the training types).  One hidden
layer of ``hidden`` tanh units, linear output: the coefficients of the first ``k`` hand synergies
of the final grasp posture, standardised per coefficient.  Trained by Adam (lr 0.01, weight decay
1e-4, full batch) for ``epochs`` epochs, seeded.

PI² (policy improvement with path integrals; Theodorou, Buchli & Schaal 2010, the
probability-weighted variant of Stulp & Sigaud 2012 that seed 004 describes)
------------------------------------------------------------------------------------------------
θ (the coefficients) is the mean of a Gaussian with covariance Σ.  Each update draws K samples
θ_k ~ N(θ, Σ), executes each, and scores it with the cost of seed 004 eqs. 12-13,

.. math::  r(θ_k) = V(θ_k) + φ_k, \quad φ_k = 10^3 \text{ if the grasp fails, else } 0 .

The seed's ``r`` is minimised (φ penalises failure), so its quality index ``V`` must be a cost:
we take ``V = -ε`` (the better the grasp, the lower the cost; the seed cites its own index [36],
which the text does not define).  The weights are ``P_k = exp(-h (r_k - min r) / (max r - min r))``
normalised to sum 1 (all equal when every r_k is the same), the new mean ``θ = Σ_k P_k θ_k``, and
``Σ ← γ Σ``.  After every update the mean is executed once more: that is the learning curve.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from synpipe.errors import StageError
from synpipe.grasp.objects import GraspObject

__all__ = ["FAIL_COST", "PI2Step", "SynergyNet", "object_features", "pi2"]

#: φ of seed 004 eq. 13: the cost of a failed grasp
FAIL_COST = 1e3
SHAPES = ("cylinder", "sphere", "box", "disc")


def object_features(obj: GraspObject, grasp_type: str, types: Sequence[str]) -> np.ndarray:
    """The network's input for one object and grasp type (module docstring)."""
    if grasp_type not in types:
        raise StageError(f"grasp type {grasp_type!r}: expected one the network was trained on "
                         f"({list(types)})")
    shape = np.array([obj.shape == s for s in SHAPES], dtype=np.float64)
    ext = np.sort(2 * obj.half_extents)[::-1] * 10.0
    gt = np.array([grasp_type == t for t in types], dtype=np.float64)
    return np.concatenate([shape, ext, gt])


class SynergyNet:
    """Object features -> synergy coefficients: one tanh hidden layer (scikit-learn style)."""

    def __init__(self, hidden: int = 16, epochs: int = 600, seed: int = 0) -> None:
        self.hidden, self.epochs, self.seed = hidden, epochs, seed

    def fit(self, X: np.ndarray, Y: np.ndarray) -> SynergyNet:
        import torch

        X = np.asarray(X, dtype=np.float64)
        Y = np.asarray(Y, dtype=np.float64)
        if X.ndim != 2 or Y.ndim != 2 or len(X) != len(Y) or len(X) < 2:
            raise StageError(f"expected at least 2 training grasps with features and coefficients, got "
                             f"{X.shape} and {Y.shape}")
        self.x_mean_, self.x_scale_ = X.mean(axis=0), np.where(X.std(axis=0) > 1e-12, X.std(axis=0), 1.0)
        self.y_mean_, self.y_scale_ = Y.mean(axis=0), np.where(Y.std(axis=0) > 1e-12, Y.std(axis=0), 1.0)
        gen = torch.Generator().manual_seed(self.seed)
        xs = torch.as_tensor((X - self.x_mean_) / self.x_scale_, dtype=torch.float64)
        ys = torch.as_tensor((Y - self.y_mean_) / self.y_scale_, dtype=torch.float64)
        net = torch.nn.Sequential(torch.nn.Linear(X.shape[1], self.hidden), torch.nn.Tanh(),
                                  torch.nn.Linear(self.hidden, Y.shape[1])).double()
        with torch.no_grad():
            for p in net.parameters():
                p.copy_(torch.randn(p.shape, generator=gen, dtype=torch.float64) * 0.3)
        opt = torch.optim.Adam(net.parameters(), lr=0.01, weight_decay=1e-4)
        for _ in range(self.epochs):
            opt.zero_grad()
            loss = torch.mean((net(xs) - ys) ** 2)
            loss.backward()
            opt.step()
        self.net_ = net
        self.train_mse_ = float(loss.detach())
        return self

    def predict(self, X: np.ndarray) -> np.ndarray:
        import torch

        xs = torch.as_tensor((np.atleast_2d(X) - self.x_mean_) / self.x_scale_, dtype=torch.float64)
        with torch.no_grad():
            out = self.net_(xs).numpy()
        return out * self.y_scale_ + self.y_mean_


@dataclass(frozen=True)
class PI2Step:
    """One PI² update: the mean before it, the samples and their costs, and the mean after it with
    its own execution (cost, ε, success)."""

    update: int
    theta: np.ndarray
    samples: np.ndarray
    costs: np.ndarray
    new_theta: np.ndarray
    cost: float
    epsilon: float
    success: bool


def pi2(theta0: np.ndarray, execute: Callable[[np.ndarray], tuple[float, bool]], *, sigma0: np.ndarray,
        samples: int, updates: int, decay: float, sensitivity: float = 10.0, seed: int = 0
        ) -> tuple[tuple[float, float, bool], list[PI2Step]]:
    """Refine ``theta0`` by PI² (module docstring).

    ``execute(θ) -> (ε, success)`` runs one grasp.  Returns the initial mean's (cost, ε, success)
    and one :class:`PI2Step` per update.
    """
    rng = np.random.default_rng(seed)

    def cost_of(theta: np.ndarray) -> tuple[float, float, bool]:
        eps, ok = execute(theta)
        return -eps + (0.0 if ok else FAIL_COST), eps, ok

    theta = np.asarray(theta0, dtype=np.float64).copy()
    sigma = np.diag(np.asarray(sigma0, dtype=np.float64) ** 2)
    first = cost_of(theta)
    steps: list[PI2Step] = []
    for u in range(1, updates + 1):
        draws = rng.multivariate_normal(theta, sigma, size=samples)
        costs = np.array([cost_of(t)[0] for t in draws])
        span = costs.max() - costs.min()
        w = np.exp(-sensitivity * (costs - costs.min()) / span) if span > 0 else np.ones(samples)
        w /= w.sum()
        new = w @ draws
        c, eps, ok = cost_of(new)
        steps.append(PI2Step(update=u, theta=theta, samples=draws, costs=costs, new_theta=new, cost=c,
                             epsilon=eps, success=ok))
        theta, sigma = new, sigma * decay
    return first, steps
