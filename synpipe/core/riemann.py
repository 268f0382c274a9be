"""Riemannian geometry of a stochastic decoder's latent space.

Seed 000 (IV-C) equips the VAE synergy space with the pull-back metric of the
decoder's mean and standard deviation,

    M_z = J_μ(z)ᵀ J_μ(z) + J_σ(z)ᵀ J_σ(z),

(Arvanitidis et al., "Latent space oddity", ICLR 2018) and generates motions along
its shortest paths, computed "by solving the boundary value problem ... using the
fixed-point method" of Arvanitidis, Hauberg, Hennig and Schober, "Fast and robust
shortest paths on manifolds learned from data", AISTATS 2019 (seed 000, V-C).  The
metric is exactly the pull-back of the Euclidean metric through the stacked map
f(z) = [μ(z); σ(z)] ∈ R^{2D}, which is how every function here computes it.

Everything geometric takes a decoder callable ``decoder(z) -> (mu, sigma)`` with
``z`` a torch tensor of shape (n, d) and ``mu``, ``sigma`` of shape (n, D); it must
be a differentiable torch function that treats the rows independently (any VAE
decoder, or an analytic function in the tests).  Jacobians are taken with
:mod:`torch.func` (``vmap`` of ``jacfwd``: forward mode, d ≪ 2D), unless the decoder
also has a method ``jet(z, v) -> (f, J_f, f''[v, v])`` (shapes (n, 2D), (n, 2D, d),
(n, 2D)): then the metric and the geodesic ODE take their derivatives from it.  The
autoencoders' :meth:`~synpipe.core.vae.SynergyAE.geometry` is such a decoder, with the
derivatives written out for its architecture (tanh layers and RBF precision), because
the nested ``torch.func`` transforms spend most of a geodesic's time in dispatch.

The smoothness measures (seed 000, V-A, after Dimou et al.; seed 001, S and V) are in
:mod:`synpipe.core.smoothness` (numpy only); :func:`mean_decoder` turns a torch decoder
into the decoder-mean callable they take.

Geodesic ODE
------------
A geodesic minimises the energy E[c] = ∫₀¹ ċᵀ M(c) ċ dt.  Its Euler-Lagrange
equation d/dt(2 M ċ) − ∇_c(ċᵀ M(c) ċ) = 0 with d/dt M = Σ_l ∂_l M ċ_l gives

    c̈ = −½ M⁻¹ [ 2 (∂_ċ M) ċ − ∇_c(ċᵀ M ċ) ]
       = −½ M⁻¹ [ 2 (I_d ⊗ ċᵀ) ∂vec M/∂c ċ − (∂vec M/∂c)ᵀ (ċ ⊗ ċ) ],

the form in which the AISTATS paper writes the geodesic ODE.  For a
pull-back metric M = JᵀJ of f, ∂_ċM ċ = (∂_ċJ)ᵀJ ċ + Jᵀ f''[ċ, ċ] and
∇_c(ċᵀMċ) = 2 (∂_ċJ)ᵀ J ċ, so the bracket collapses to 2 Jᵀ f''[ċ, ċ] and

    c̈ = −M⁻¹ Jᵀ f''(c)[ċ, ċ],

i.e. the decoded curve's acceleration d²f(c)/dt² = J c̈ + f''[ċ, ċ] is normal to
the decoded manifold.  :func:`geodesic_acceleration` evaluates this second form
(one Jacobian and one second directional derivative per point, both by forward
mode); ``form="christoffel"`` evaluates the first one from :func:`metric` by
automatic differentiation, and the tests check that the two agree.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import torch
from torch import func as tf

from synpipe.core.smoothness import Decode
from synpipe.errors import DataError

Decoder = Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor]]
"""``decoder(z (n, d)) -> (mu (n, D), sigma (n, D))``, differentiable, row-wise."""

EnergyForm = Literal["difference", "metric"]


# --------------------------------------------------------------------------- helpers


def _as_tensor(z: object, dtype: torch.dtype | None, name: str) -> torch.Tensor:
    """``z`` as a floating tensor; a tensor keeps its dtype unless ``dtype`` is given, anything else
    (numpy arrays, lists) becomes float64 unless ``dtype`` is given."""
    if isinstance(z, torch.Tensor):
        t = z if dtype is None else z.to(dtype)
    else:
        t = torch.as_tensor(np.asarray(z, dtype=np.float64),
                            dtype=dtype if dtype is not None else torch.float64)
    if not t.is_floating_point():
        t = t.to(torch.get_default_dtype())
    if not bool(torch.isfinite(t).all()):
        raise DataError(f"expected finite values in {name}, got NaN or infinity")
    return t


def _as_points(z: object, name: str, dtype: torch.dtype | None = None) -> torch.Tensor:
    t = _as_tensor(z, dtype, name)
    if t.ndim != 2 or t.shape[0] < 1 or t.shape[1] < 1:
        raise DataError(f"expected {name} of shape (n, d) with n, d >= 1, got {tuple(t.shape)}")
    return t


def _stacked(decoder: Decoder, z: torch.Tensor) -> torch.Tensor:
    """f(z) = [μ(z); σ(z)], shape (n, 2D), with the decoder's output checked."""
    out = decoder(z)
    if not isinstance(out, tuple | list) or len(out) != 2:
        raise DataError(f"expected the decoder to return (mu, sigma), got {type(out).__name__}")
    mu, sigma = out
    n = z.shape[0]
    if mu.ndim != 2 or sigma.shape != mu.shape or mu.shape[0] != n:
        raise DataError(f"expected decoder outputs mu, sigma of equal shape ({n}, D), "
                         f"got {tuple(mu.shape)} and {tuple(sigma.shape)}")
    return torch.cat([mu, sigma], dim=1)


def _stacked_one(decoder: Decoder) -> Callable[[torch.Tensor], torch.Tensor]:
    """f for a single point: (d,) -> (2D,)."""
    def f1(z: torch.Tensor) -> torch.Tensor:
        mu, sigma = decoder(z.unsqueeze(0))
        return torch.cat([mu[0], sigma[0]])
    return f1


def _jet(decoder: Decoder) -> Callable[[torch.Tensor, torch.Tensor],
                                        tuple[torch.Tensor, torch.Tensor, torch.Tensor]] | None:
    """The decoder's own ``jet(z, v) -> (f, J_f, f''[v, v])``, if it has one (module docstring)."""
    jet = getattr(decoder, "jet", None)
    return jet if callable(jet) else None


def _jacobian(decoder: Decoder, z: torch.Tensor) -> torch.Tensor:
    """J_f(z) for every row, shape (n, 2D, d)."""
    jet = _jet(decoder)
    if jet is not None:
        return jet(z, torch.zeros_like(z))[1]
    _stacked(decoder, z)  # shape check, outside vmap
    jac: torch.Tensor = tf.vmap(tf.jacfwd(_stacked_one(decoder)))(z)
    return jac


# --------------------------------------------------------------------------- metric


def metric(decoder: Decoder, z: torch.Tensor | np.ndarray) -> torch.Tensor:
    """Pull-back metric M_z = J_μᵀJ_μ + J_σᵀJ_σ (seed 000, IV-C).

    Parameters
    ----------
    decoder : callable
        ``decoder(z (n, d)) -> (mu (n, D), sigma (n, D))``.
    z : tensor or ndarray, shape (n, d)
        Latent points; an array becomes a tensor of the default dtype.

    Returns
    -------
    M : tensor, shape (n, d, d)
        Symmetric positive semi-definite (definite where f = [μ; σ] is an immersion).
    """
    zt = _as_points(z, "z")
    J = _jacobian(decoder, zt)
    M = J.transpose(1, 2) @ J
    return 0.5 * (M + M.transpose(1, 2))


def log_volume(decoder: Decoder, z: torch.Tensor | np.ndarray) -> torch.Tensor:
    """Log magnification factor ½ log det M_z, shape (n,); −inf where M_z is singular."""
    M = metric(decoder, z)
    sign, logabs = torch.linalg.slogdet(M)
    return torch.where(sign > 0, 0.5 * logabs, torch.full_like(logabs, -math.inf))


def geodesic_acceleration(decoder: Decoder, c: torch.Tensor, dc: torch.Tensor,
                          form: Literal["pullback", "christoffel"] = "pullback") -> torch.Tensor:
    """Right-hand side of the geodesic ODE c̈ = F(c, ċ), for n points at once.

    Parameters
    ----------
    decoder : callable
        The stochastic decoder.
    c, dc : tensor, shape (n, d)
        Points on the curve and velocities there.
    form : {"pullback", "christoffel"}
        ``"pullback"``: −M⁻¹ Jᵀ f''[ċ, ċ] (cheap, exact for M = JᵀJ);
        ``"christoffel"``: −½ M⁻¹ [2 (∂_ċM) ċ − ∇_c(ċᵀMċ)] from the metric by autodiff.
        Both are derived in the module docstring.

    Returns
    -------
    tensor, shape (n, d)
    """
    c = _as_points(c, "c")
    dc = _as_points(dc, "dc", dtype=c.dtype)
    if dc.shape != c.shape:
        raise DataError(f"expected velocities of the curve's shape {tuple(c.shape)}, got {tuple(dc.shape)}")
    jet = _jet(decoder)
    if form == "pullback" and jet is not None:
        _, J, h = jet(c, dc)
        Jt = J.transpose(1, 2)
        try:
            return -torch.linalg.solve(Jt @ J, (Jt @ h.unsqueeze(-1)))[..., 0]
        except torch.linalg.LinAlgError as exc:
            raise DataError("expected a non-singular metric along the curve, got a singular one") from exc
    _stacked(decoder, c)
    f1 = _stacked_one(decoder)

    if form == "pullback":
        def one(z: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
            J = tf.jacfwd(f1)(z)

            def df(x: torch.Tensor) -> torch.Tensor:
                return tf.jvp(f1, (x,), (v,))[1]

            h = tf.jvp(df, (z,), (v,))[1]  # f''(z)[v, v]
            M = J.T @ J
            return -torch.linalg.solve(M, J.T @ h)
    elif form == "christoffel":
        def metric1(x: torch.Tensor) -> torch.Tensor:
            J = tf.jacfwd(f1)(x)
            return J.T @ J

        def one(z: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
            M = metric1(z)
            dMv = tf.jvp(lambda x: metric1(x) @ v, (z,), (v,))[1]  # (∂_v M) v
            grad_q = tf.grad(lambda x: v @ metric1(x) @ v)(z)  # ∇_z (vᵀ M(z) v)
            return -0.5 * torch.linalg.solve(M, 2.0 * dMv - grad_q)
    else:
        raise DataError(f"expected form 'pullback' or 'christoffel', got {form!r}")
    try:
        out: torch.Tensor = tf.vmap(one)(c, dc)
    except torch.linalg.LinAlgError as exc:
        raise DataError("expected a non-singular metric along the curve, got a singular one") from exc
    return out


# --------------------------------------------------------------------------- curve energy


def _check_curve(curve: object, name: str = "curve") -> torch.Tensor:
    t = _as_points(curve, name)
    if t.shape[0] < 2:
        raise DataError(f"expected a {name} of at least 2 points, got {t.shape[0]}")
    return t


def _segment_terms(decoder: Decoder, curve: torch.Tensor, form: EnergyForm) -> torch.Tensor:
    """Squared Riemannian length of each segment, shape (T-1,)."""
    if form == "difference":
        f = _stacked(decoder, curve)
        return ((f[1:] - f[:-1]) ** 2).sum(dim=1)
    if form == "metric":
        dz = curve[1:] - curve[:-1]
        M = metric(decoder, 0.5 * (curve[1:] + curve[:-1]))
        return torch.einsum("ni,nij,nj->n", dz, M, dz)
    raise DataError(f"expected form 'difference' or 'metric', got {form!r}")


def curve_energy(decoder: Decoder, curve: torch.Tensor | np.ndarray,
                 form: EnergyForm = "difference") -> torch.Tensor:
    """Riemannian energy of a discretised curve, parametrised uniformly on t ∈ [0, 1].

    Parameters
    ----------
    decoder : callable
        The stochastic decoder.
    curve : tensor or ndarray, shape (T, d)
        Curve points at t = 0, 1/(T-1), ..., 1 (endpoints included).
    form : {"difference", "metric"}
        ``"difference"`` (default): the expected energy of the stochastic decoder's
        curve (Arvanitidis et al. 2018), E = (T−1) Σ_t ‖μ(z_{t+1}) − μ(z_t)‖² +
        ‖σ(z_{t+1}) − σ(z_t)‖², i.e. ∫‖∂_t f(c)‖² dt with forward differences; no
        Jacobians, and exact for a curve that is straight in the decoded space.
        ``"metric"``: (T−1) Σ_t Δzᵀ M(z̄_t) Δz with z̄_t the segment midpoints.  Both
        converge to ∫ ċᵀ M ċ dt.

    Returns
    -------
    tensor, scalar
        Differentiable with respect to ``curve`` (if it is a tensor that requires grad).
    """
    c = _check_curve(curve)
    return (c.shape[0] - 1) * _segment_terms(decoder, c, form).sum()


def curve_length(decoder: Decoder, curve: torch.Tensor | np.ndarray,
                 form: EnergyForm = "difference") -> torch.Tensor:
    """Riemannian length Σ_t ‖f(z_{t+1}) − f(z_t)‖ (or Σ √(Δzᵀ M Δz)); see :func:`curve_energy`."""
    c = _check_curve(curve)
    return torch.sqrt(_segment_terms(decoder, c, form).clamp_min(0.0)).sum()


# --------------------------------------------------------------------------- geodesics


@dataclass
class GeodesicResult:
    """A shortest-path estimate between two latent points.

    Attributes
    ----------
    curve : ndarray, shape (n_points, d)
        Curve points at ``t`` (endpoints exactly ``z0``, ``z1``).
    t : ndarray, shape (n_points,)
        Uniform parameter grid on [0, 1].
    energy, length : float
        :func:`curve_energy` and :func:`curve_length` (``"difference"`` form) of ``curve``.
    converged : bool
        Fixed point reached within ``tol``, or (``fixed_point+minimise``) the polished curve a
        critical point of the discrete energy (``stationarity`` <= ``stationary_tol``) (geodesic);
        optimiser finished (baseline).
    n_iter : int
        Fixed-point iterations or optimiser steps taken.
    residual : float
        Geodesic: max over the nodes of ‖F(c, ċ) − c̈‖ / ‖z1 − z0‖ at the returned
        curve's accelerations; baseline: relative energy change in the last step.
    method : str
        ``"fixed_point"``, ``"fixed_point_best"`` (not converged: best iterate by
        energy, possibly the straight line), ``"fixed_point+minimise"`` (the fixed point
        did not converge; polished by :func:`minimise_energy`), ``"minimise+fixed_point"``
        (converged, from the polished curve), ``"line"`` or ``"minimise"``.
    acceleration : ndarray or None, shape (n_points, d)
        Node accelerations of the fixed-point spline; None for other methods.
    stationarity : float
        How far ``curve`` is from a critical point of the discretised energy ``energy``:
        max over the interior nodes of ‖∂E/∂z_i‖ · ‖z1 − z0‖ / E (:func:`energy_stationarity`;
        0 at a critical point, of order 1 for a generic curve).  The fixed point solves the
        geodesic ODE by collocation, a second discretisation of the same problem: its curves
        sit off the discrete energy's critical points by the two discretisations' difference,
        which grows where the metric changes faster than the nodes (on the demo's VAEs with 20
        and 30 nodes: 6e-5 to 0.8).
    """

    curve: np.ndarray
    t: np.ndarray
    energy: float
    length: float
    converged: bool
    n_iter: int
    residual: float
    method: str
    acceleration: np.ndarray | None = field(default=None, repr=False)
    stationarity: float = float("nan")

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        """The curve at parameters ``t`` in [0, 1], shape (len(t), d).

        The fixed-point curve is the C² cubic spline with piecewise-linear
        acceleration through the nodes (see :func:`geodesic`); other curves are
        interpolated linearly.
        """
        tt = np.asarray(t, dtype=np.float64).ravel()
        if tt.size and (tt.min() < 0.0 or tt.max() > 1.0 or not np.all(np.isfinite(tt))):
            raise DataError(f"expected curve parameters in [0, 1], got [{tt.min():g}, {tt.max():g}]")
        if self.acceleration is None:
            return np.stack([np.interp(tt, self.t, self.curve[:, k]) for k in range(self.curve.shape[1])],
                            axis=1)
        W, _ = _green_weights(self.t, tt)
        z0, z1 = self.curve[0], self.curve[-1]
        return z0 + tt[:, None] * (z1 - z0) - W @ self.acceleration


def _green_weights(nodes: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weights of the node accelerations in c(t) and ċ(t).

    With c̈ = a piecewise linear through the nodes (hat functions φ_m) and
    c(0) = z0, c(1) = z1:

        c(t) = z0 + t (z1 − z0) − Σ_m W_m(t) a_m,   W_m(t) = ∫₀¹ G(t, s) φ_m(s) ds,
        ċ(t) = (z1 − z0) − Σ_m V_m(t) a_m,          V_m(t) = ∫₀¹ ∂_t G(t, s) φ_m(s) ds,

    with G the Green's function of −d²/dt² on [0, 1] with zero boundary values,
    G(t, s) = s (1 − t) for s ≤ t and t (1 − s) for s ≥ t.  The integrands are
    polynomials of degree ≤ 2 between the nodes and t, so two-point Gauss-Legendre
    quadrature on those pieces is exact.
    """
    gx, gw = np.polynomial.legendre.leggauss(2)
    n = nodes.size
    W = np.zeros((t.size, n))
    V = np.zeros((t.size, n))
    for i, ti in enumerate(t):
        b = np.unique(np.concatenate([nodes, [ti]]))
        lo, hi = b[:-1], b[1:]
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        s = (mid[:, None] + half[:, None] * gx[None, :]).ravel()
        w = (half[:, None] * gw[None, :]).ravel()
        j = np.clip(np.searchsorted(nodes, s, side="right") - 1, 0, n - 2)
        frac = (s - nodes[j]) / (nodes[j + 1] - nodes[j])
        phi = np.zeros((s.size, n))
        phi[np.arange(s.size), j] = 1.0 - frac
        phi[np.arange(s.size), j + 1] = frac
        left = s <= ti
        G = np.where(left, s * (1.0 - ti), ti * (1.0 - s))
        dG = np.where(left, -s, 1.0 - s)
        W[i] = (w * G) @ phi
        V[i] = (w * dG) @ phi
    return W, V


def _endpoints(z0: object, z1: object, dtype: torch.dtype | None) -> tuple[torch.Tensor, torch.Tensor]:
    a = _as_tensor(z0, dtype, "z0").reshape(-1)
    b = _as_tensor(z1, a.dtype, "z1").reshape(-1)
    if a.numel() < 1 or a.shape != b.shape:
        raise DataError(f"expected endpoints z0, z1 of equal shape (d,), got {tuple(a.shape)} and "
                         f"{tuple(b.shape)}")
    return a, b


def _check_n_points(n_points: int) -> None:
    if not isinstance(n_points, int) or n_points < 3:
        raise DataError(f"expected n_points >= 3, got {n_points}")


def straight_line(z0: torch.Tensor | np.ndarray, z1: torch.Tensor | np.ndarray, n_points: int,
                  dtype: torch.dtype | None = None) -> torch.Tensor:
    """The Euclidean shortest path: ``n_points`` equally spaced points from z0 to z1."""
    a, b = _endpoints(z0, z1, dtype)
    if not isinstance(n_points, int) or n_points < 2:
        raise DataError(f"expected n_points >= 2, got {n_points}")
    t = torch.linspace(0.0, 1.0, n_points, dtype=a.dtype)[:, None]
    return a + t * (b - a)


def energy_stationarity(decoder: Decoder, curve: torch.Tensor | np.ndarray) -> float:
    """First-order optimality of a discretised curve for :func:`curve_energy` (``"difference"``
    form): max over the interior nodes of ‖∂E/∂z_i‖, times the end points' distance, over E.
    Dimensionless: 0 at a critical point of the discrete energy (a discrete geodesic), of order 1
    for a generic curve; NaN for a curve of zero energy or fewer than three points."""
    c = _check_curve(curve).detach().clone()
    if c.shape[0] < 3:
        return float("nan")
    with torch.enable_grad():
        c.requires_grad_(True)
        e = curve_energy(decoder, c)
        (grad,) = torch.autograd.grad(e, c)
    span = float(torch.linalg.vector_norm(c.detach()[-1] - c.detach()[0]))
    energy = float(e.detach())
    if not energy > 0.0:
        return float("nan")
    return float(torch.linalg.vector_norm(grad[1:-1], dim=1).max()) * span / energy


def _result(decoder: Decoder, curve: torch.Tensor, **kw: object) -> GeodesicResult:
    with torch.no_grad():
        e = float(curve_energy(decoder, curve))
        ln = float(curve_length(decoder, curve))
    n = curve.shape[0]
    return GeodesicResult(curve=curve.detach().cpu().numpy().astype(np.float64),
                          t=np.linspace(0.0, 1.0, n), energy=e, length=ln,
                          stationarity=energy_stationarity(decoder, curve), **kw)  # type: ignore[arg-type]


def geodesic(decoder: Decoder, z0: torch.Tensor | np.ndarray, z1: torch.Tensor | np.ndarray,
             n_points: int = 50, *, max_iter: int = 1000, tol: float | None = None,
             damping: float = 0.5, fallback: Literal["best", "minimise"] = "best",
             polish_steps: int = 100, polish_optimizer: Literal["adam", "lbfgs"] = "lbfgs",
             anderson: int = 5, stationary_tol: float = 1e-4, patience: int | None = 150,
             dtype: torch.dtype | None = None) -> GeodesicResult:
    """Shortest path between two latent points by the fixed-point method (seed 000, V-C).

    This is the deterministic ("simple") fixed-point solver of the geodesic
    boundary value problem of Arvanitidis, Hauberg, Hennig and Schober (AISTATS
    2019; its fixed-point formulation of the BVP): there the curve is a
    Gaussian-process posterior conditioned on the boundary values and on
    accelerations c̈(t_n) = F(c(t_n), ċ(t_n)) at N collocation points, and the
    accelerations are refreshed from the current curve until they stop changing.
    Here the probabilistic model is replaced by its noise-free limit: the curve
    is the unique C² cubic spline with c(0) = z0, c(1) = z1 whose acceleration
    is the piecewise-linear interpolant of node values a_n at the N =
    ``n_points`` uniform nodes t_n (collocation with the Green's function of
    d²/dt², :func:`_green_weights`), and the iteration is

        a⁽ᵏ⁺¹⁾ = a⁽ᵏ⁾ + α_k (F(c_{a⁽ᵏ⁾}(t_n), ċ_{a⁽ᵏ⁾}(t_n)) − a⁽ᵏ⁾),

    F the geodesic ODE's right-hand side (:func:`geodesic_acceleration`, module
    docstring).  It starts from a⁽⁰⁾ = 0, the straight line.  α_0 = ``damping``;
    whenever the residual max_n ‖F − a‖ grows, α is halved (down to 1/64) and
    restored gradually (×1.25 per decrease, at most ``damping``).  Plain Picard
    iteration (α = 1) is the paper's scheme; it converges for moderately curved
    metrics but overshoots on a strongly non-uniform one, hence α_0 = 0.5.  It stops
    when the residual, relative to ‖z1 − z0‖, is below ``tol``.

    ``anderson`` > 0 (the default, 5) first runs the same fixed point with Anderson mixing of
    that depth (Walker and Ni, SIAM J. Numer. Anal. 49(4), 2011: the next iterate combines the
    last ``anderson`` + 1 iterates and residuals by the least-squares fit of the residual
    differences, mixing β = ``damping``); where that does not converge within ``max_iter``
    (it gets at most half of ``max_iter``), the damped scheme above goes on from its last
    iterate with the iterations left, or from the straight line where Anderson left the
    decoder's support.  ``method`` is ``"fixed_point"`` either way.  On the demo's two
    bimanual VAEs (small corpus, Table II's 28 segments, 200 iterations) this converged 22
    segments against 17 for the damped scheme alone (which converged none that Anderson did
    not), in 51 against 82 CPU-seconds (derivatives through ``torch.func``; with a decoder's
    ``jet`` and 1000 iterations, 10 CPU-seconds).  ``anderson=0``: the damped scheme only.

    If it does not converge (or F becomes non-finite), ``fallback="best"`` returns
    the iterate of lowest energy (the straight line among them), and
    ``fallback="minimise"`` polishes that iterate with :func:`minimise_energy`;
    ``converged`` is False in both cases.  With ``fallback="minimise"`` the fixed point
    (Anderson, at most half of ``max_iter`` more) is then started once more from the polished
    curve (its node accelerations by least squares): where the straight line lies outside the
    iteration's basin, the minimiser's curve often lies inside.  If that converges, to an energy
    at most 1 % above the polished curve's, it is returned, ``converged`` True and ``method``
    ``"minimise+fixed_point"``.  Otherwise the polished curve is returned, ``method``
    ``"fixed_point+minimise"``, and ``converged`` says whether it is a critical point of the
    discretised energy (``stationarity`` <= ``stationary_tol``: a discrete geodesic, the kind of
    solution an energy minimiser such as stochman's ``connecting_geodesic`` returns).  On the
    demo's 28 segments the 3 the fixed point does not solve end there at 2e-5 to 4e-5.  A
    converged fixed point solves the ODE,
    i.e. it is a critical point of the energy, normally but not necessarily its
    minimum (a symmetric wall crossed in its middle is a geodesic too).

    Anderson's runs, and the damped scheme where it continues after them, also stop early once
    they have stalled: when ``patience`` iterations in a row have not brought the residual below
    half the lowest it had reached (the fallback then goes on as after ``max_iter``).  Why: a
    segment the fixed point does not solve spent its whole ``max_iter``, and half of it again in
    the restart, with the residual wandering at 1e1 relative; on the bench's 5-D VAE that one
    segment of 10 was three quarters of the solver's time.  Over 70 pairs of that VAE and the
    demo's 28 Table II segments, the longest wait for a halving in an Anderson run that did
    converge was 97 iterations, hence 150.  The damped scheme alone (``anderson=0``, the paper's)
    is left to run: its residual first grows while α adapts (234 iterations before it first
    fell below its start, on a test decoder, then it converged).  ``None``: no early stop.

    Like any Picard iteration it converges only where the map is contractive:
    for long paths through strongly curved metrics (a steep, narrow σ-wall, a
    saturating network far from its data) it can stall or diverge, and coarse
    grids (n_points ≲ 30) fail more often than fine ones.  Check ``converged``;
    ``fallback="minimise"`` gives a usable curve regardless.

    Parameters
    ----------
    decoder : callable
        ``decoder(z (n, d)) -> (mu (n, D), sigma (n, D))``, differentiable.
    z0, z1 : tensor or ndarray, shape (d,)
        Endpoints.
    n_points : int
        Collocation nodes, also the points of the returned curve (>= 3).
    max_iter : int
        Fixed-point iterations at most.
    tol : float or None
        Relative residual at convergence; None: 1e-8 for float64, 1e-4 for float32.
    damping : float
        Initial relaxation α in (0, 1].
    fallback : {"best", "minimise"}
        What to return when the iteration does not converge.
    stationary_tol : float
        ``fallback="minimise"``: the largest ``stationarity`` at which a polished curve the
        fixed point did not solve counts as converged (a critical point of the discrete energy).
    polish_steps : int
        ``fallback="minimise"``: the optimiser steps of :func:`minimise_energy` (L-BFGS: outer
        steps of up to 20 evaluations each, stopping once the energy changes by < 1e-10).
    polish_optimizer : {"lbfgs", "adam"}
        The polishing optimiser.  L-BFGS by default: on the demo's Table II segments 20 of its
        steps reached lower energies than 500 Adam steps, and the restarted fixed point then
        converged more often (docs/neural.md).
    anderson : int
        Depth of the Anderson mixing tried first (0: none).
    patience : int or None
        Iterations without the residual halving after which Anderson's runs and the damped
        continuation count as stalled (None: never).
    dtype : torch.dtype or None
        Computation dtype; None: that of ``z0`` if it is a tensor, else the default.

    Returns
    -------
    GeodesicResult
        With ``energy ≈ length²`` for a converged (constant-speed) geodesic.
    """
    _check_n_points(n_points)
    if not 0.0 < damping <= 1.0:
        raise DataError(f"expected damping in (0, 1], got {damping}")
    if not isinstance(max_iter, int) or max_iter < 1:
        raise DataError(f"expected max_iter >= 1, got {max_iter}")
    if fallback not in ("best", "minimise"):
        raise DataError(f"expected fallback 'best' or 'minimise', got {fallback!r}")
    if not isinstance(anderson, int) or anderson < 0:
        raise DataError(f"expected anderson >= 0 (a depth), got {anderson}")
    a0, b0 = _endpoints(z0, z1, dtype)
    dt = a0.dtype
    if tol is None:
        tol = 1e-8 if dt == torch.float64 else 1e-4
    if not tol > 0:
        raise DataError(f"expected tol > 0, got {tol}")
    if not stationary_tol >= 0:
        raise DataError(f"expected stationary_tol >= 0, got {stationary_tol}")
    if patience is not None and (not isinstance(patience, int) or patience < 1):
        raise DataError(f"expected patience >= 1 (iterations) or None, got {patience!r}")
    disp = b0 - a0
    scale = float(torch.linalg.vector_norm(disp))
    if scale == 0.0:
        curve = straight_line(a0, b0, n_points)
        return _result(decoder, curve, converged=True, n_iter=0, residual=0.0, method="line",
                       acceleration=np.zeros((n_points, a0.numel())))

    nodes = np.linspace(0.0, 1.0, n_points)
    Wn, Vn = _green_weights(nodes, nodes)
    W = torch.as_tensor(Wn, dtype=dt)
    V = torch.as_tensor(Vn, dtype=dt)
    tcol = torch.as_tensor(nodes, dtype=dt)[:, None]
    line = a0 + tcol * disp

    def curve_of(acc: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return line - W @ acc, disp - V @ acc

    zero = torch.zeros((n_points, a0.numel()), dtype=dt)
    run = _FixedPoint(decoder, curve_of, scale, tol, float(damping))
    schemes = ([anderson] if anderson else []) + [0]
    acc = zero
    with torch.no_grad():
        for depth in schemes:
            # Anderson gets half the iterations (where it converges it takes a few dozen), the
            # damped scheme what is left
            cap = max_iter // 2 if depth and len(schemes) > 1 else max_iter
            acc, left, ran = run(acc, depth, cap, None if depth == 0 and len(schemes) == 1 else patience)
            if run.converged or not ran:
                break
            # the damped scheme goes on from where Anderson stopped, or, where that left the
            # decoder's support, from the straight line
            acc = zero if left else acc

    if run.converged:
        c, _ = curve_of(acc)
        return _result(decoder, c, converged=True, n_iter=run.it, residual=run.res, method="fixed_point",
                       acceleration=acc.cpu().numpy().astype(np.float64))
    c, _ = curve_of(run.best_acc)
    if fallback == "minimise":
        polished = minimise_energy(decoder, a0, b0, n_points, steps=polish_steps, init=c,
                                   **_POLISH[polish_optimizer])
        # the fixed point once more, from the minimiser's curve: where the straight line lies
        # outside the iteration's basin, a curve near the minimum often lies inside it
        start = torch.as_tensor(polished.curve, dtype=dt)
        acc0 = _lstsq(W[1:-1], (line - start)[1:-1])  # its node accelerations
        again = _FixedPoint(decoder, curve_of, scale, tol, float(damping), it=run.it)
        with torch.no_grad():
            acc, _, _ = again(acc0, anderson or 0, run.it + max(max_iter // 2, 1),
                              patience if anderson else None)
        if again.converged:
            c, _ = curve_of(acc)
            found = _result(decoder, c, converged=True, n_iter=again.it + polished.n_iter,
                            residual=again.res, method="minimise+fixed_point",
                            acceleration=acc.cpu().numpy().astype(np.float64))
            # a critical point of the energy near the minimiser's curve, not a different one
            # (a geodesic over a ridge the minimiser went round)
            if found.energy <= polished.energy * (1.0 + _RESTART_ENERGY_SLACK):
                return found
        # the minimiser's curve is a geodesic of the discretised energy where it is a critical
        # point of it: converged by that first-order test, not by the ODE's
        polished.converged = bool(polished.stationarity <= stationary_tol)
        polished.n_iter += again.it
        polished.method = "fixed_point+minimise"
        return polished
    return _result(decoder, c, converged=False, n_iter=run.it, residual=run.best_res,
                   method="fixed_point_best", acceleration=run.best_acc.cpu().numpy().astype(np.float64))


_POLISH: dict[str, dict[str, Any]] = {"adam": {"optimizer": "adam"},
                                       "lbfgs": {"optimizer": "lbfgs", "lr": 1.0, "rtol": 1e-10}}
""":func:`minimise_energy`'s settings for each ``polish_optimizer`` of :func:`geodesic`."""

_RESTART_ENERGY_SLACK = 0.01
"""How far (relative) the restarted fixed point's energy may lie above the minimiser's curve it
started from: the minimiser's is the discrete energy's minimum on the same nodes, the fixed
point solves the ODE, so the two differ by the discretisation."""


class _FixedPoint:
    """The fixed-point iteration of :func:`geodesic` over the node accelerations, keeping the
    iteration count, the last residual and the iterate of lowest energy across calls."""

    def __init__(self, decoder: Decoder,
                 curve_of: Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor]],
                 scale: float, tol: float, damping: float, it: int = 0) -> None:
        self.decoder, self.curve_of = decoder, curve_of
        self.scale, self.tol, self.damping = scale, tol, damping
        self.it, self.res, self.converged = it, math.inf, False
        self.best_e, self.best_acc, self.best_res = math.inf, torch.empty(0), math.inf

    def __call__(self, acc: torch.Tensor, depth: int, cap: int,
                 patience: int | None = None) -> tuple[torch.Tensor, bool, bool]:
        """Iterate from ``acc`` until convergence, iteration ``cap`` or a stall (``patience``
        iterations without halving the lowest residual; Anderson of ``depth``, or the damped
        scheme for 0).  Returns the last iterate, whether the iteration left the decoder's
        support (or overflowed), and whether it ran at all."""
        if self.best_acc.numel() == 0:
            self.best_acc = acc
        alpha, prev_res = self.damping, math.inf
        xs: list[torch.Tensor] = []  # Anderson's history: iterates and their residuals
        fs: list[torch.Tensor] = []
        start = self.it
        mark_res, mark_it = math.inf, self.it  # the residual to halve, and since when
        while self.it < cap:
            self.it += 1
            c, dc = self.curve_of(acc)
            if not bool(torch.isfinite(c).all() and torch.isfinite(dc).all()):
                return acc, True, True
            try:
                F = geodesic_acceleration(self.decoder, c, dc)
            except DataError:  # singular metric: the iteration left the decoder's support
                return acc, True, True
            if not bool(torch.isfinite(F).all()):
                return acc, True, True
            self.res = float(torch.linalg.vector_norm(F - acc, dim=1).max()) / self.scale
            e = float(curve_energy(self.decoder, c))
            if e < self.best_e:
                self.best_e, self.best_acc, self.best_res = e, acc, self.res
            if self.res < self.tol:
                self.converged = True
                return acc, False, True
            if self.res < 0.5 * mark_res:
                mark_res, mark_it = self.res, self.it
            elif patience is not None and self.it - mark_it >= patience:
                return acc, False, True  # stalled
            if depth:
                acc = _anderson_step(acc, F - acc, xs, fs, depth, self.damping)
                continue
            if self.res > prev_res:
                alpha = max(alpha / 2.0, 1.0 / 64.0)
            else:
                alpha = min(alpha * 1.25, self.damping)
            prev_res = self.res
            acc = acc + alpha * (F - acc)
        return acc, False, self.it > start


def _lstsq(A: torch.Tensor, B: torch.Tensor) -> torch.Tensor:
    """argmin ‖A X − B‖ by LAPACK's gelsy (rank-revealing QR, the driver torch uses on the CPU, with
    its cutoff eps · max(m, n)), through SciPy's LAPACK.  Not ``torch.linalg.lstsq``: with torch
    2.13's MKL it returned a different last bit from call to call on the same input (7 results in
    20 calls on a 150 x 5 system), which the fixed point amplified into run-to-run differences of
    Table II (1 % on a segment, another converging to a different geodesic); SciPy's gives one."""
    from scipy.linalg import lstsq

    a, b = A.detach().cpu().numpy(), B.detach().cpu().numpy()
    x = lstsq(a, b, cond=np.finfo(a.dtype).eps * max(a.shape), lapack_driver="gelsy",
              check_finite=False)[0]
    return torch.as_tensor(x, dtype=A.dtype, device=A.device)


def _anderson_step(x: torch.Tensor, f: torch.Tensor, xs: list[torch.Tensor], fs: list[torch.Tensor],
                   depth: int, beta: float) -> torch.Tensor:
    """The next iterate of Anderson mixing (type II, Walker and Ni 2011) for the fixed point
    x = x + f(x): with ΔX, ΔF the differences of the last ``depth`` + 1 iterates and residuals
    (kept in ``xs``, ``fs``), γ = argmin ‖f − ΔF γ‖ and x⁺ = x + βf − (ΔX + βΔF)γ; the plain
    relaxation x + βf while the history holds one point."""
    xs.append(x.reshape(-1).clone())
    fs.append(f.reshape(-1).clone())
    if len(xs) > depth + 1:
        del xs[0], fs[0]
    flat = xs[-1] + beta * fs[-1]
    if len(xs) >= 2:
        dF = torch.stack([fs[i + 1] - fs[i] for i in range(len(fs) - 1)], dim=1)
        dX = torch.stack([xs[i + 1] - xs[i] for i in range(len(xs) - 1)], dim=1)
        gamma = _lstsq(dF, fs[-1][:, None])[:, 0]
        flat = flat - (dX + beta * dF) @ gamma
    return flat.reshape(x.shape)


def minimise_energy(decoder: Decoder, z0: torch.Tensor | np.ndarray, z1: torch.Tensor | np.ndarray,
                    n_points: int = 50, steps: int = 500, lr: float = 0.01, *,
                    optimizer: Literal["adam", "lbfgs"] = "adam", init: torch.Tensor | None = None,
                    rtol: float = 0.0, dtype: torch.dtype | None = None) -> GeodesicResult:
    """Baseline shortest path: minimise the discretised curve energy over the interior points.

    The curve is ``n_points`` latent points with the endpoints fixed;
    :func:`curve_energy` (``"difference"`` form) is minimised over the n_points − 2
    interior points with :class:`torch.optim.Adam` (``steps`` steps of rate ``lr``)
    or :class:`torch.optim.LBFGS` (``steps`` outer steps, each up to 20 function
    evaluations, strong-Wolfe line search; ``lr`` is its initial step).  Starts
    from ``init`` (shape (n_points, d), endpoints ignored) or the straight line.

    Parameters
    ----------
    rtol : float
        Stop early when the relative energy change of a step is below it (0: never).

    Returns
    -------
    GeodesicResult
        ``method="minimise"``, ``converged`` True if it stopped on ``rtol`` or ran all steps.
    """
    _check_n_points(n_points)
    if not isinstance(steps, int) or steps < 0:
        raise DataError(f"expected steps >= 0, got {steps}")
    if not lr > 0:
        raise DataError(f"expected lr > 0, got {lr}")
    if optimizer not in ("adam", "lbfgs"):
        raise DataError(f"expected optimizer 'adam' or 'lbfgs', got {optimizer!r}")
    a0, b0 = _endpoints(z0, z1, dtype)
    start = straight_line(a0, b0, n_points) if init is None else _as_points(init, "init", a0.dtype)
    if start.shape != (n_points, a0.numel()):
        raise DataError(f"expected init of shape ({n_points}, {a0.numel()}), got {tuple(start.shape)}")
    inner = start[1:-1].detach().clone().requires_grad_(True)

    def energy() -> torch.Tensor:
        return curve_energy(decoder, torch.cat([a0[None], inner, b0[None]]))

    opt: torch.optim.Optimizer
    if optimizer == "adam":
        opt = torch.optim.Adam([inner], lr=lr)
    else:
        opt = torch.optim.LBFGS([inner], lr=lr, max_iter=20, line_search_fn="strong_wolfe")

    def closure() -> torch.Tensor:
        opt.zero_grad()
        e = energy()
        e.backward()
        return e

    prev = math.inf
    change = math.inf
    n = 0
    for n in range(1, steps + 1):  # noqa: B007 - n is reported
        loss = opt.step(closure)
        e_val = float(torch.as_tensor(loss).detach())
        change = abs(prev - e_val) / max(abs(e_val), 1e-300) if math.isfinite(prev) else math.inf
        prev = e_val
        if change < rtol:
            break
    curve = torch.cat([a0[None], inner.detach(), b0[None]])
    return _result(decoder, curve, converged=True, n_iter=n, residual=change, method="minimise")


# --------------------------------------------------------------------------- smoothness


def mean_decoder(decoder: Decoder, dtype: torch.dtype | None = None) -> Decode:
    """The numpy decoder-mean callable of a torch decoder (for the smoothness measures)."""
    def decode(z: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            zt = torch.as_tensor(np.asarray(z, dtype=np.float64),
                                 dtype=dtype if dtype is not None else torch.get_default_dtype())
            mu, _ = decoder(zt)
        return mu.detach().cpu().numpy().astype(np.float64)
    return decode
