"""Known-answer tests of the latent Riemannian metric, geodesics and smoothness measures."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

import synpipe.core.riemann as riemann
from synpipe.core.riemann import (
    curve_energy,
    curve_length,
    energy_stationarity,
    geodesic,
    geodesic_acceleration,
    log_volume,
    mean_decoder,
    metric,
    minimise_energy,
    straight_line,
)
from synpipe.core.smoothness import affine_grid_smoothness, grid_smoothness, mean_posture_variation
from synpipe.errors import DataError

F64 = torch.float64


def tanh_decoder(d: int = 3, D: int = 5, seed: int = 0):
    """A fixed random smooth decoder: tanh network mean, softplus (positive) sigma head."""
    g = torch.Generator().manual_seed(seed)
    W1 = torch.randn(d, 16, generator=g, dtype=F64)
    b1 = 0.5 * torch.randn(16, generator=g, dtype=F64)
    W2 = torch.randn(16, D, generator=g, dtype=F64) / 4
    W3 = torch.randn(d, D, generator=g, dtype=F64)

    def decoder(z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mu = torch.tanh(z @ W1 + b1) @ W2
        sigma = torch.nn.functional.softplus(torch.tanh(z @ W3)) + 0.1
        return mu, sigma

    return decoder


def isometric_decoder(d: int = 3, D: int = 6, seed: int = 1):
    """mu = Q z with orthonormal columns of Q, sigma constant: M = I everywhere."""
    Q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(D, d)))
    Qt = torch.as_tensor(Q, dtype=F64)

    def decoder(z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return z @ Qt.T, torch.full((z.shape[0], D), 0.3, dtype=z.dtype)

    return decoder, Q


def bump_decoder(z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Nonlinear mean and a sigma "wall" (a bump of height 4) across the straight line."""
    mu = torch.stack([z[:, 0], z[:, 1], 0.3 * torch.sin(2 * z[:, 0]) * z[:, 1]], dim=1)
    s = 4.0 * torch.exp(-((z[:, 0] / 0.5) ** 2) - ((z[:, 1] - 0.1) / 0.7) ** 2)
    return mu, torch.stack([s, 0.1 + 0 * s, 0.1 + 0 * s], dim=1)


def stacked_fd_jacobian(decoder, z: torch.Tensor, h: float = 1e-6) -> torch.Tensor:
    n, d = z.shape
    cols = []
    for k in range(d):
        e = torch.zeros(d, dtype=F64)
        e[k] = h
        fp = torch.cat(decoder(z + e), 1)
        fm = torch.cat(decoder(z - e), 1)
        cols.append((fp - fm) / (2 * h))
    return torch.stack(cols, 2)


# ----------------------------------------------------------------------------- metric


def test_metric_is_symmetric_positive_definite() -> None:
    dec = tanh_decoder()
    z = torch.as_tensor(np.random.default_rng(0).normal(size=(20, 3)), dtype=F64)
    M = metric(dec, z)
    assert M.shape == (20, 3, 3)
    torch.testing.assert_close(M, M.transpose(1, 2), rtol=0, atol=0)
    eig = torch.linalg.eigvalsh(M)
    assert bool((eig > 1e-8).all())
    torch.testing.assert_close(log_volume(dec, z), 0.5 * torch.log(eig).sum(1), rtol=1e-10, atol=1e-12)


def test_metric_matches_finite_differences() -> None:
    dec = tanh_decoder(seed=3)
    z = torch.as_tensor(np.random.default_rng(1).normal(size=(8, 3)), dtype=F64)
    J = stacked_fd_jacobian(dec, z)
    M_fd = J.transpose(1, 2) @ J
    torch.testing.assert_close(metric(dec, z), M_fd, rtol=1e-7, atol=1e-9)


def test_metric_sums_mean_and_sigma_parts() -> None:
    dec = tanh_decoder(seed=4)
    z = torch.as_tensor(np.random.default_rng(2).normal(size=(5, 3)), dtype=F64)

    def mean_only(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mu, sigma = dec(x)
        return mu, 0 * sigma

    def sigma_only(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mu, sigma = dec(x)
        return 0 * mu, sigma

    torch.testing.assert_close(metric(dec, z), metric(mean_only, z) + metric(sigma_only, z))


def test_acceleration_pullback_form_equals_christoffel_form() -> None:
    dec = tanh_decoder(seed=5)
    rng = np.random.default_rng(3)
    c = torch.as_tensor(rng.normal(size=(10, 3)), dtype=F64)
    v = torch.as_tensor(rng.normal(size=(10, 3)), dtype=F64)
    a1 = geodesic_acceleration(dec, c, v, form="pullback")
    a2 = geodesic_acceleration(dec, c, v, form="christoffel")
    assert float(a1.abs().max()) > 1e-3  # a curved metric: the test is not vacuous
    torch.testing.assert_close(a1, a2, rtol=1e-9, atol=1e-10)


# ----------------------------------------------------------------------------- isometric decoder


def test_isometric_linear_decoder_is_flat() -> None:
    dec, _ = isometric_decoder()
    z = torch.as_tensor(np.random.default_rng(4).normal(size=(7, 3)), dtype=F64)
    torch.testing.assert_close(metric(dec, z), torch.eye(3, dtype=F64).expand(7, 3, 3), rtol=0, atol=1e-14)
    torch.testing.assert_close(log_volume(dec, z), torch.zeros(7, dtype=F64), rtol=0, atol=1e-14)

    z0 = torch.tensor([-1.0, 0.5, 2.0], dtype=F64)
    z1 = torch.tensor([2.0, -1.0, 0.0], dtype=F64)
    dist = float(torch.linalg.vector_norm(z1 - z0))
    g = geodesic(dec, z0, z1, n_points=20)
    assert g.converged and g.method == "fixed_point" and g.n_iter == 1
    line = straight_line(z0, z1, 20)
    np.testing.assert_allclose(g.curve, line.numpy(), rtol=0, atol=1e-13)
    assert g.length == pytest.approx(dist, rel=1e-12)
    assert g.energy == pytest.approx(dist**2, rel=1e-12)
    for form in ("difference", "metric"):
        assert float(curve_length(dec, line, form=form)) == pytest.approx(dist, rel=1e-12)
        assert float(curve_energy(dec, line, form=form)) == pytest.approx(dist**2, rel=1e-12)
    base = minimise_energy(dec, z0, z1, n_points=20, steps=5, lr=1.0, optimizer="lbfgs")
    np.testing.assert_allclose(base.curve, line.numpy(), rtol=0, atol=1e-12)  # already optimal
    np.testing.assert_allclose(g.evaluate(np.array([0.0, 0.3, 1.0])),
                               (z0 + torch.tensor([[0.0], [0.3], [1.0]], dtype=F64) * (z1 - z0)).numpy(),
                               rtol=0, atol=1e-13)


def test_energy_forms_agree_on_a_fine_curve() -> None:
    dec = tanh_decoder(seed=6)
    t = torch.linspace(0, 1, 801, dtype=F64)[:, None]
    curve = torch.cat([torch.cos(2 * t), torch.sin(3 * t), t**2], 1)
    e_diff = float(curve_energy(dec, curve, form="difference"))
    e_metric = float(curve_energy(dec, curve, form="metric"))
    assert e_diff == pytest.approx(e_metric, rel=1e-4)
    assert float(curve_length(dec, curve)) == pytest.approx(float(curve_length(dec, curve, form="metric")),
                                                          rel=1e-4)


# ----------------------------------------------------------------------------- geodesics vs baseline


def test_fixed_point_geodesic_beats_baseline_and_avoids_the_wall() -> None:
    z0 = torch.tensor([-2.0, 0.0], dtype=F64)
    z1 = torch.tensor([2.0, 0.2], dtype=F64)
    n = 30
    g = geodesic(bump_decoder, z0, z1, n_points=n)
    assert g.converged and g.method == "fixed_point" and g.residual < 1e-8
    base = minimise_energy(bump_decoder, z0, z1, n_points=n, steps=500, lr=0.05)
    e_line = float(curve_energy(bump_decoder, straight_line(z0, z1, n)))
    assert g.energy <= base.energy * (1 + 1e-4)
    assert g.energy < e_line / 5
    # same path as the baseline, well off the straight line, at constant speed (E = L²)
    assert np.abs(g.curve - base.curve).max() < 0.05
    assert np.abs(g.curve[:, 1] - np.linspace(0.0, 0.2, n)).max() > 0.5
    assert g.energy == pytest.approx(g.length**2, rel=1e-3)
    np.testing.assert_allclose(g.curve[[0, -1]], [z0.numpy(), z1.numpy()], rtol=0, atol=1e-14)
    # the spline evaluates back to its nodes, and in between it stays close to the polyline
    np.testing.assert_allclose(g.evaluate(g.t), g.curve, rtol=0, atol=1e-12)
    mid = 0.5 * (g.t[1:] + g.t[:-1])
    assert np.abs(g.evaluate(mid) - 0.5 * (g.curve[1:] + g.curve[:-1])).max() < 0.02


def test_anderson_mixing_reaches_the_damped_scheme_s_geodesic_in_fewer_iterations() -> None:
    """The default (Anderson mixing first) and ``anderson=0`` (the damped fixed point alone) solve
    the same collocation equations: both converge, to the same curve, Anderson in fewer steps."""
    z0 = torch.tensor([-2.0, 0.0], dtype=F64)
    z1 = torch.tensor([2.0, 0.2], dtype=F64)
    fast = geodesic(bump_decoder, z0, z1, n_points=30)
    damped = geodesic(bump_decoder, z0, z1, n_points=30, anderson=0)
    assert fast.converged and damped.converged
    assert fast.n_iter < damped.n_iter, (fast.n_iter, damped.n_iter)
    np.testing.assert_allclose(fast.curve, damped.curve, rtol=0, atol=1e-6)
    assert fast.energy == pytest.approx(damped.energy, rel=1e-8)
    with pytest.raises(DataError, match="anderson"):
        geodesic(bump_decoder, z0, z1, anderson=-1)


def test_unconverged_geodesic_falls_back() -> None:
    z0 = torch.tensor([-2.0, 0.0], dtype=F64)
    z1 = torch.tensor([2.0, 0.2], dtype=F64)
    e_line = float(curve_energy(bump_decoder, straight_line(z0, z1, 20)))
    best = geodesic(bump_decoder, z0, z1, n_points=20, max_iter=2)
    assert not best.converged and best.method == "fixed_point_best"
    assert best.energy <= e_line
    polished = geodesic(bump_decoder, z0, z1, n_points=20, max_iter=2, fallback="minimise",
                        stationary_tol=0.0)
    assert not polished.converged and polished.method == "fixed_point+minimise"
    assert polished.energy < e_line / 5


def test_a_polished_curve_at_a_critical_point_of_the_energy_counts_as_converged() -> None:
    """Where the fixed point fails (here: 2 iterations) the L-BFGS polish ends at a critical point
    of the discrete energy: converged by the first-order test, method still fixed_point+minimise;
    a curve only partly polished is not."""
    z0 = torch.tensor([-2.0, 0.0], dtype=F64)
    z1 = torch.tensor([2.0, 0.2], dtype=F64)
    full = geodesic(bump_decoder, z0, z1, n_points=20, max_iter=2, fallback="minimise", polish_steps=200)
    assert full.method == "fixed_point+minimise" and full.converged
    assert full.stationarity <= 1e-4
    part = geodesic(bump_decoder, z0, z1, n_points=20, max_iter=2, fallback="minimise", polish_steps=1)
    assert part.method == "fixed_point+minimise" and part.stationarity > 1e-4 and not part.converged
    with pytest.raises(DataError, match="stationary_tol"):
        geodesic(bump_decoder, z0, z1, stationary_tol=-1.0)


def _scripted_fixed_point(monkeypatch: pytest.MonkeyPatch, residuals: list[float]) -> riemann._FixedPoint:
    """A fixed point whose residual max_n ||F - a|| / scale follows ``residuals``, one per iteration
    (F - a: that times a seeded random direction per iteration, so that Anderson's least squares
    stay well posed; the energy is constant)."""
    seen: dict[str, torch.Tensor] = {}
    script = iter(residuals)
    rng = np.random.default_rng(0)

    def curve_of(acc: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        seen["acc"] = acc
        return torch.zeros(4, 2, dtype=F64), torch.zeros(4, 2, dtype=F64)

    def F(decoder: object, c: torch.Tensor, dc: torch.Tensor) -> torch.Tensor:
        u = rng.normal(size=(4, 2))
        u /= np.linalg.norm(u, axis=1).max()  # largest row norm 1
        return seen["acc"] + next(script) * torch.as_tensor(u)

    monkeypatch.setattr(riemann, "geodesic_acceleration", F)
    monkeypatch.setattr(riemann, "curve_energy", lambda decoder, c: torch.tensor(1.0, dtype=F64))
    return riemann._FixedPoint(None, curve_of, scale=1.0, tol=1e-8, damping=0.5)  # type: ignore[arg-type]


@pytest.mark.parametrize("depth", [0, 5])
def test_a_scheme_whose_residual_stops_halving_stops_after_patience_iterations(
        monkeypatch: pytest.MonkeyPatch, depth: int) -> None:
    """Residual 1 at the first iteration, then never below 0.5: stalled after iteration 1 + 40."""
    wander = [1.0] + [0.6, 0.9, 0.51, 3.0] * 100
    fp = _scripted_fixed_point(monkeypatch, wander)
    _, left, ran = fp(torch.zeros(4, 2, dtype=F64), depth, cap=300, patience=40)
    assert (fp.it, fp.converged, left, ran) == (41, False, False, True)
    fp = _scripted_fixed_point(monkeypatch, wander)
    fp(torch.zeros(4, 2, dtype=F64), depth, cap=300, patience=None)
    assert fp.it == 300 and not fp.converged
    # halving every 39 iterations, never stalled: it runs until the residual is below tol
    slow = [0.49 ** (k // 39) for k in range(39 * 30)]
    fp = _scripted_fixed_point(monkeypatch, slow)
    fp(torch.zeros(4, 2, dtype=F64), depth, cap=39 * 30, patience=40)
    assert fp.converged and fp.it == 39 * 26 + 1  # the first iteration with 0.49**26 < 1e-8


def test_patience_stops_anderson_and_its_continuation_not_the_damped_scheme_alone(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Which runs of geodesic() get the patience: Anderson's (the first and the restart from the
    polished curve) and the damped scheme after Anderson; the damped scheme alone (anderson=0)
    runs to max_iter (its residual first grows while the damping adapts)."""
    calls: list[tuple[int, int | None]] = []
    real = riemann._FixedPoint.__call__

    def spy(self: riemann._FixedPoint, acc: torch.Tensor, depth: int, cap: int,
            patience: int | None = None) -> tuple[torch.Tensor, bool, bool]:
        calls.append((depth, patience))
        return real(self, acc, depth, cap, patience)

    monkeypatch.setattr(riemann._FixedPoint, "__call__", spy)
    z0 = torch.tensor([-2.0, 0.0], dtype=F64)
    z1 = torch.tensor([2.0, 0.2], dtype=F64)
    geodesic(bump_decoder, z0, z1, n_points=20, max_iter=4, fallback="minimise", polish_steps=1, patience=7)
    assert calls == [(5, 7), (0, 7), (5, 7)]
    calls.clear()
    geodesic(bump_decoder, z0, z1, n_points=20, max_iter=4, fallback="minimise", polish_steps=1,
             anderson=0, patience=7)
    assert calls == [(0, None), (0, None)]
    with pytest.raises(DataError, match=r"^expected patience >= 1 \(iterations\) or None, got 0$"):
        geodesic(bump_decoder, z0, z1, patience=0)


def test_energy_stationarity_is_zero_at_a_discrete_geodesic_and_order_one_off_it() -> None:
    """0 for a straight line under an isometric decoder (its discrete energy's minimiser), of
    order 1 once an interior node moves off it, and the same under a change of units."""
    def iso(z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return 3.0 * z, torch.zeros_like(z)

    line = straight_line(torch.tensor([0.0, 0.0], dtype=F64), torch.tensor([1.0, 2.0], dtype=F64), 11)
    assert energy_stationarity(iso, line) < 1e-12
    bent = line.clone()
    bent[5] += torch.tensor([0.2, -0.1], dtype=F64)
    s = energy_stationarity(iso, bent)
    assert 0.05 < s < 10
    assert energy_stationarity(iso, 1e3 * bent) == pytest.approx(s, rel=1e-9)


def test_fixed_point_restarts_from_the_polished_curve() -> None:
    """A budget too small from the straight line: the fixed point, restarted from the
    energy minimiser's curve, reaches the geodesic the full budget reaches from the line."""
    z0 = torch.tensor([-2.0, 0.0], dtype=F64)
    z1 = torch.tensor([2.0, 0.2], dtype=F64)
    full = geodesic(bump_decoder, z0, z1, n_points=20, max_iter=400)
    assert full.converged and full.method == "fixed_point"
    short = geodesic(bump_decoder, z0, z1, n_points=20, max_iter=50)
    assert not short.converged
    again = geodesic(bump_decoder, z0, z1, n_points=20, max_iter=50, fallback="minimise")
    assert again.converged and again.method == "minimise+fixed_point" and again.residual < 1e-8
    assert again.energy == pytest.approx(full.energy, rel=1e-8)
    np.testing.assert_allclose(again.curve, full.curve, atol=1e-7)
    np.testing.assert_allclose(again.evaluate(np.linspace(0, 1, 7)), full.evaluate(np.linspace(0, 1, 7)),
                               atol=1e-7)


def test_lbfgs_baseline_reaches_the_same_energy() -> None:
    dec = tanh_decoder(seed=0)
    z0 = torch.tensor([-1.0, -1.0, 0.5], dtype=F64)
    z1 = torch.tensor([1.5, 1.0, -1.0], dtype=F64)
    g = geodesic(dec, z0, z1, n_points=40)
    lb = minimise_energy(dec, z0, z1, n_points=40, steps=30, lr=1.0, optimizer="lbfgs")
    e_line = float(curve_energy(dec, straight_line(z0, z1, 40)))
    assert g.converged
    assert g.energy < e_line * 0.99
    # both solve the same problem; they differ only by the O(h²) discretisation
    assert g.energy == pytest.approx(lb.energy, rel=1e-3)


# ----------------------------------------------------------------------------- smoothness


def linear_decode(A: np.ndarray, b: np.ndarray):
    return lambda z: np.asarray(z) @ A.T + b


def test_grid_smoothness_linear_decoder_known_answer() -> None:
    rng = np.random.default_rng(5)
    A = rng.normal(size=(4, 2))
    b = rng.normal(size=4)
    Z = np.array([[0.0, 0.0], [2.0, 1.0], [1.0, 0.5]])
    h = 0.25
    a1, a2 = np.linalg.norm(A[:, 0]), np.linalg.norm(A[:, 1])
    ax = grid_smoothness(linear_decode(A, b), Z, None, step=h, batch_size=7, neighbourhood="axis")
    assert ax.n_neighbours == 4
    assert ax.s.size == (9 - 2) * (5 - 2)
    assert ax.S == pytest.approx(h * (a1 + a2) / 2, rel=1e-12)
    assert ax.V == pytest.approx(0.0, abs=1e-24)
    np.testing.assert_allclose(ax.v, np.var([h * a1, h * a1, h * a2, h * a2]), rtol=1e-9)
    full = grid_smoothness(linear_decode(A, b), Z, None, step=h)  # the default: seed 001's 8
    diag = np.linalg.norm(A[:, 0] + A[:, 1]) + np.linalg.norm(A[:, 0] - A[:, 1])
    assert full.n_neighbours == 8
    assert full.S == pytest.approx(h * (2 * a1 + 2 * a2 + 2 * diag) / 8, rel=1e-12)
    assert full.V == pytest.approx(0.0, abs=1e-24)


def test_grid_smoothness_neighbour_counts() -> None:
    rng = np.random.default_rng(6)
    for d in (2, 3, 4):
        A = rng.normal(size=(3, d))
        Z = rng.uniform(-1, 1, size=(50, d))
        ax = grid_smoothness(linear_decode(A, np.zeros(3)), Z, 4, neighbourhood="axis")
        full = grid_smoothness(linear_decode(A, np.zeros(3)), Z, 4)
        assert ax.n_neighbours == 2 * d and full.n_neighbours == 3**d - 1
        assert ax.s.size == full.s.size == 2**d
    A = rng.normal(size=(3, 5))
    ax5 = grid_smoothness(linear_decode(A, np.zeros(3)), rng.uniform(size=(20, 5)), 3, neighbourhood="axis")
    assert ax5.n_neighbours == 10 and ax5.s.size == 1


def test_grid_smoothness_full_neighbourhood_by_brute_force() -> None:
    """A nonlinear decoder on a 3-D grid: s_i and v_i recomputed vertex by vertex."""
    rng = np.random.default_rng(7)
    Z = rng.uniform(-1, 1, size=(30, 3))

    def decode(z: np.ndarray) -> np.ndarray:
        return np.stack([np.sin(z[:, 0] * z[:, 1]), z[:, 2] ** 2, np.tanh(z.sum(1))], axis=1)

    res = grid_smoothness(decode, Z, 5, neighbourhood="full", batch_size=10)
    axes = res.axes
    s, v = [], []
    for i, j, k in itertools.product(range(1, 4), repeat=3):
        zi = np.array([[axes[0][i], axes[1][j], axes[2][k]]])
        nbrs = [np.array([[axes[0][i + a], axes[1][j + b], axes[2][k + c]]])
                for a, b, c in itertools.product((-1, 0, 1), repeat=3) if (a, b, c) != (0, 0, 0)]
        dij = [np.linalg.norm(decode(zi) - decode(zj)) for zj in nbrs]
        s.append(np.mean(dij))
        v.append(np.var(dij))
    np.testing.assert_allclose(res.s, s, rtol=1e-12)
    np.testing.assert_allclose(res.v, v, rtol=1e-10)
    assert res.S == pytest.approx(np.mean(s), rel=1e-12)
    assert res.V == pytest.approx(np.var(s), rel=1e-10)
    assert res.V > 0


def test_grid_smoothness_full_neighbourhood_closed_form_in_6d() -> None:
    """D(z) = A z with orthogonal columns of norms a_k, grid spacings h_k: a neighbour that moves
    along the axes of a set T (2^|T| of them per T) is ‖Σ_{k∈T} ±a_k h_k e_k‖ = sqrt(Σ_{k∈T} a_k² h_k²)
    away, the same at every vertex, so s_i, v_i are sums over the 3^d − 1 sets and V = 0; the
    mean squared distance is Σ_k a_k² h_k² · 2·3^(d−1) / (3^d − 1).  d = 6 (the old limit was 4)."""
    rng = np.random.default_rng(11)
    d = 6
    a = rng.uniform(0.5, 2.0, size=d)
    A = np.linalg.qr(rng.normal(size=(9, d)))[0] * a
    Z = rng.uniform(-1, 1, size=(40, d))
    res = grid_smoothness(linear_decode(A, rng.normal(size=9)), Z, 4)
    h = (Z.max(0) - Z.min(0)) / 3
    dist, count = [], []
    for r in range(1, d + 1):
        for T in itertools.combinations(range(d), r):
            dist.append(np.sqrt(np.sum((a[list(T)] * h[list(T)]) ** 2)))
            count.append(2**r)
    dist_a, count_a = np.array(dist), np.array(count)
    K = 3**d - 1
    assert count_a.sum() == K == res.n_neighbours
    assert res.s.size == 2**d
    s_exact = float(count_a @ dist_a) / K
    np.testing.assert_allclose(res.s, s_exact, rtol=1e-12)
    np.testing.assert_allclose(res.v + res.s**2, np.sum((a * h) ** 2) * 2 * 3 ** (d - 1) / K, rtol=1e-10)
    np.testing.assert_allclose(res.v, float(count_a @ dist_a**2) / K - s_exact**2, rtol=1e-9)
    assert res.S == pytest.approx(s_exact, rel=1e-12)
    assert res.V == pytest.approx(0.0, abs=1e-24)
    # the axis neighbours of the same grid: only the sets of one axis, two neighbours each
    ax = grid_smoothness(linear_decode(A, np.zeros(9)), Z, 4, neighbourhood="axis")
    assert ax.S == pytest.approx(np.mean(a * h), rel=1e-12) and ax.S < res.S


@pytest.mark.parametrize("neighbourhood", ["full", "axis"])
@pytest.mark.parametrize(("d", "n", "step"), [(1, 9, None), (2, 7, None), (3, None, 0.35), (5, 4, None),
                                              (7, 3, None)])
def test_affine_closed_form_equals_the_decoded_grid(d: int, n: int | None, step: float | None,
                                                    neighbourhood: str) -> None:
    """PCA's S and V in closed form (one distance per neighbour offset) against decoding the grid:
    the same grid axes, interior size, per-vertex s and v, S; and V exactly 0."""
    rng = np.random.default_rng(20 + d)
    A = rng.normal(size=(6, d)) * rng.uniform(0.2, 3.0, size=d)
    b = rng.normal(size=6)
    Z = rng.uniform(-1, 1, size=(40, d)) * rng.uniform(0.5, 2.0, size=d)
    grid = grid_smoothness(linear_decode(A, b), Z, n, step=step, neighbourhood=neighbourhood)  # type: ignore[arg-type]
    closed = affine_grid_smoothness(A.T, Z, n, step=step, neighbourhood=neighbourhood)  # type: ignore[arg-type]
    assert closed.n_neighbours == grid.n_neighbours
    assert [a.size for a in closed.axes] == [a.size for a in grid.axes]
    np.testing.assert_allclose(closed.s, grid.s, rtol=1e-11)
    np.testing.assert_allclose(closed.v, grid.v, rtol=1e-8, atol=1e-14)
    assert closed.S == pytest.approx(grid.S, rel=1e-11)
    assert closed.V == 0.0 and grid.V == pytest.approx(0.0, abs=1e-20)
    with pytest.raises(DataError, match="linear part of shape"):
        affine_grid_smoothness(A, Z, n, step=step)


@pytest.mark.parametrize(("d", "n", "neighbourhood"), [(2, 7, "full"), (3, 5, "full"), (5, 4, "full"),
                                                       (3, 5, "axis")])
def test_grid_smoothness_decodes_every_vertex_once(d: int, n: int, neighbourhood: str) -> None:
    """The decoder sees each grid vertex exactly once, whatever the neighbourhood and the batches."""
    rng = np.random.default_rng(12)
    W = rng.normal(size=(d, 4))
    seen: list[np.ndarray] = []

    def decode(z: np.ndarray) -> np.ndarray:
        seen.append(np.array(z))
        return np.tanh(z @ W)

    res = grid_smoothness(decode, rng.normal(size=(30, d)), n, neighbourhood=neighbourhood,  # type: ignore[arg-type]
                          batch_size=37)
    rows = np.concatenate(seen)
    assert rows.shape[0] == n**d
    assert np.unique(rows, axis=0).shape[0] == n**d
    assert max(b.shape[0] for b in seen) <= 37
    assert res.s.size == (n - 2) ** d


@pytest.mark.parametrize("neighbourhood", ["full", "axis"])
def test_grid_smoothness_blocks_give_the_same_numbers(neighbourhood: str,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """Distances taken a few neighbours at a time (mean and variance merged over the blocks) equal
    the one-block result, and both equal the vertex-by-vertex definition."""
    import synpipe.core.smoothness as sm

    rng = np.random.default_rng(13)
    W = rng.normal(size=(4, 5))

    def decode(z: np.ndarray) -> np.ndarray:
        return np.sin(z @ W) + z[:, :1] ** 2

    Z = rng.normal(size=(30, 4))
    whole = grid_smoothness(decode, Z, 5, neighbourhood=neighbourhood)  # type: ignore[arg-type]
    monkeypatch.setattr(sm, "PAIR_BLOCK", 5 * 3)  # 3 neighbours of one vertex per block
    blocked = grid_smoothness(decode, Z, 5, neighbourhood=neighbourhood)  # type: ignore[arg-type]
    np.testing.assert_allclose(blocked.s, whole.s, rtol=1e-13)
    np.testing.assert_allclose(blocked.v, whole.v, rtol=1e-10)
    axes = whole.axes
    offs = [o for o in itertools.product((-1, 0, 1), repeat=4)
            if any(o) and (neighbourhood == "full" or sum(map(abs, o)) == 1)]
    s, v = [], []
    for idx in itertools.product(range(1, 4), repeat=4):
        zi = np.array([[axes[k][idx[k]] for k in range(4)]])
        dij = [np.linalg.norm(decode(zi) - decode(np.array([[axes[k][idx[k] + o[k]] for k in range(4)]])))
               for o in offs]
        s.append(np.mean(dij))
        v.append(np.var(dij))
    np.testing.assert_allclose(whole.s, s, rtol=1e-12)
    np.testing.assert_allclose(whole.v, v, rtol=1e-9)
    assert whole.n_neighbours == len(offs)


def test_mean_posture_variation_linear_decoder() -> None:
    rng = np.random.default_rng(8)
    A = rng.normal(size=(5, 3))
    b = rng.normal(size=5)
    Z = np.array([[0.0, 0.0, 0.0], [0.5, 0.3, 0.2]])
    norms = np.linalg.norm(A, axis=0)
    dec = linear_decode(A, b)
    random = mean_posture_variation(dec, Z, 0.1, n_samples=200, batch_size=64)
    assert random == pytest.approx(0.1 * norms.mean(), rel=1e-10)
    mse = mean_posture_variation(dec, Z, 0.1, n_samples=50, distance="mse")
    assert mse == pytest.approx(0.01 * np.mean(norms**2) / 5, rel=1e-10)
    grid = mean_posture_variation(dec, Z, 0.1, sampling="grid", batch_size=16)
    shape = np.array([6, 4, 3])  # vertices per axis at step 0.1 over the box
    pairs = np.array([(shape[k] - 1) * np.prod(np.delete(shape, k)) for k in range(3)])
    assert grid == pytest.approx(0.1 * (pairs @ norms) / pairs.sum(), rel=1e-10)


def test_mean_decoder_wraps_a_torch_decoder() -> None:
    dec = tanh_decoder()
    z = np.random.default_rng(9).normal(size=(4, 3))
    expected = dec(torch.as_tensor(z))[0].numpy()
    np.testing.assert_allclose(mean_decoder(dec, dtype=F64)(z), expected, rtol=1e-15)


# ----------------------------------------------------------------------------- errors


def test_bad_input_errors() -> None:
    dec = tanh_decoder()
    lin = linear_decode(np.eye(2), np.zeros(2))
    Z = np.random.default_rng(10).uniform(size=(10, 2))
    with pytest.raises(DataError, match=r"^expected z of shape \(n, d\) with n, d >= 1, got \(3,\)$"):
        metric(dec, torch.zeros(3, dtype=F64))
    with pytest.raises(DataError, match=r"^expected finite values in z, got NaN or infinity$"):
        metric(dec, torch.full((2, 3), float("nan"), dtype=F64))
    with pytest.raises(DataError, match=r"^expected decoder outputs mu, sigma of equal shape \(2, D\), "
                                         r"got \(2, 5\) and \(2, 4\)$"):
        metric(lambda z: (z @ torch.ones(3, 5, dtype=F64), z @ torch.ones(3, 4, dtype=F64)),
               torch.zeros(2, 3, dtype=F64))
    with pytest.raises(DataError, match=r"^expected a curve of at least 2 points, got 1$"):
        curve_energy(dec, torch.zeros(1, 3, dtype=F64))
    with pytest.raises(DataError, match=r"^expected form 'difference' or 'metric', got 'x'$"):
        curve_energy(dec, torch.zeros(2, 3, dtype=F64), form="x")  # type: ignore[arg-type]
    with pytest.raises(DataError, match=r"^expected endpoints z0, z1 of equal shape \(d,\), got \(3,\) "
                                         r"and \(2,\)$"):
        geodesic(dec, torch.zeros(3, dtype=F64), torch.zeros(2, dtype=F64))
    with pytest.raises(DataError, match=r"^expected n_points >= 3, got 2$"):
        geodesic(dec, torch.zeros(3, dtype=F64), torch.ones(3, dtype=F64), n_points=2)
    with pytest.raises(DataError, match=r"^expected damping in \(0, 1\], got 0.0$"):
        geodesic(dec, torch.zeros(3, dtype=F64), torch.ones(3, dtype=F64), damping=0.0)
    with pytest.raises(DataError, match=r"^expected optimizer 'adam' or 'lbfgs', got 'sgd'$"):
        minimise_energy(dec, torch.zeros(3, dtype=F64), torch.ones(3, dtype=F64),
                        optimizer="sgd")  # type: ignore[arg-type]
    with pytest.raises(DataError, match=r"^expected latent codes Z_train of shape \(n, d\) with n, d >= 1, "
                                         r"got \(10,\)$"):
        grid_smoothness(lin, Z[:, 0])
    with pytest.raises(DataError, match=r"^expected latent codes spanning a box of positive extent, "
                                         r"got zero extent on axis 1$"):
        grid_smoothness(lin, np.c_[Z[:, 0], np.ones(10)])
    with pytest.raises(DataError, match=r"^expected at most 1000 vertex-neighbour pairs, got 7744 "
                                         r"\(32 interior vertices x 242 'full' neighbours, d = 5, "
                                         r"grid \(4, 4, 4, 4, 4\)\); lower the resolution or use "
                                         r"neighbourhood='axis'$"):
        grid_smoothness(linear_decode(np.ones((2, 5)), np.zeros(2)),
                        np.random.default_rng(0).uniform(size=(9, 5)), 4, max_pairs=1000)
    with pytest.raises(DataError, match=r"^expected neighbourhood 'full' or 'axis', got 'moore'$"):
        grid_smoothness(lin, Z, neighbourhood="moore")  # type: ignore[arg-type]
    with pytest.raises(DataError, match=r"^expected n_per_axis >= 3, got 2$"):
        grid_smoothness(lin, Z, 2)
    with pytest.raises(DataError, match=r"^expected exactly one of n_per_axis and step, got n_per_axis=5, "
                                         r"step=0.1$"):
        grid_smoothness(lin, Z, 5, step=0.1)
    with pytest.raises(DataError, match=r"^expected at most 100 grid vertices, got 400 \(\(20, 20\)\); "):
        grid_smoothness(lin, Z, 20, max_vertices=100)
    with pytest.raises(DataError, match=r"^expected batch_size >= 1, got 0$"):
        grid_smoothness(lin, Z, batch_size=0)
    with pytest.raises(DataError, match=r"^expected decode to return shape \(100, D\), got \(100,\)$"):
        grid_smoothness(lambda z: z[:, 0], Z)
    with pytest.raises(DataError, match=r"^expected step > 0, got -0.1$"):
        mean_posture_variation(lin, Z, -0.1)
    with pytest.raises(DataError, match=r"^expected sampling 'random' or 'grid', got 'sobol'$"):
        mean_posture_variation(lin, Z, sampling="sobol")  # type: ignore[arg-type]
    with pytest.raises(DataError, match=r"^expected distance 'euclidean' or 'mse', got 'l1'$"):
        mean_posture_variation(lin, Z, distance="l1")  # type: ignore[arg-type]


def test_a_geodesic_is_the_same_to_the_last_bit_call_after_call() -> None:
    """The same endpoints give the same curve, bit for bit (torch's MKL least squares in the
    Anderson step and the restart did not: Table II moved by 1 % between identical runs)."""
    dec = tanh_decoder(seed=0)
    z0 = torch.tensor([-1.0, -1.0, 0.5], dtype=F64)
    z1 = torch.tensor([1.5, 1.0, -1.0], dtype=F64)
    runs = [geodesic(dec, z0, z1, n_points=40) for _ in range(6)]
    assert runs[0].converged and runs[0].n_iter > 10  # Anderson's least squares ran
    b0 = torch.tensor([-2.0, 0.0], dtype=F64)
    b1 = torch.tensor([2.0, 0.2], dtype=F64)
    restarts = [geodesic(bump_decoder, b0, b1, n_points=20, max_iter=50, fallback="minimise")
                for _ in range(4)]
    assert restarts[0].method == "minimise+fixed_point"
    for group in (runs, restarts):
        for g in group[1:]:
            assert g.curve.tobytes() == group[0].curve.tobytes() and g.n_iter == group[0].n_iter
