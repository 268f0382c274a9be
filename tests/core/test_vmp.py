"""Known-answer tests of the via-point movement primitives (seed 002, II-B, III-B, IV-A)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError

from synpipe.core.vmp import VMP, error_pct, kernel_sweep, via_point_from_joints
from synpipe.errors import DataError, SynpipeError

D = 3  # synergies


def smooth_demo(n: int) -> np.ndarray:
    """A smooth 3-D trajectory on n steps, shape (n, 3)."""
    p = np.linspace(0, 1, n)
    return np.column_stack([np.sin(np.pi * p) + p, np.cos(3 * p) * p, np.exp(-p)])


def grasp_demos(n_demos: int = 12, seed: int = 0) -> tuple[list[np.ndarray], np.ndarray]:
    """Demos of one "grasp type": line start → goal plus a random mix of two bumps.

    Synergy 0 is the hand closing (0 open, ~1 closed).  Lengths differ (60..140 steps).  Returns
    the demos and their shape-term amplitudes at progress 0.5, shape (n_demos, 3).
    """
    rng = np.random.default_rng(seed)
    u = np.array([0.3, -0.2, 0.1])
    v = np.array([0.1, 0.25, -0.15])
    demos, mid = [], []
    for _ in range(n_demos):
        n = int(rng.integers(60, 141))
        p = np.linspace(0, 1, n)[:, None]
        s = np.array([0.0, 0.1, -0.1]) + 0.03 * rng.normal(size=D)
        g = np.array([1.0, -0.3, 0.4]) + 0.1 * rng.normal(size=D)
        a, b = 1.0 + 0.3 * rng.normal(), 0.5 * rng.normal()
        demos.append((1 - p) * s + p * g + a * np.sin(np.pi * p) * u + b * np.sin(2 * np.pi * p) * v)
        mid.append(a * u)  # sin(2π·0.5) = 0
    return demos, np.array(mid)


@pytest.fixture(scope="module")
def fitted() -> tuple[VMP, list[np.ndarray]]:
    demos, _ = grasp_demos()
    return VMP().fit(demos, durations=np.linspace(0.8, 1.2, len(demos))), demos


# ---------------------------------------------------------------- fitting


def test_fitted_shapes_and_kernels(fitted):
    vmp, demos = fitted
    K = vmp.n_kernels
    assert vmp.weights_.shape == (len(demos), K, D)
    assert vmp.weight_mean_.shape == (K, D)
    assert vmp.weight_cov_.shape == (K * D, K * D)
    np.testing.assert_allclose(vmp.weight_cov_, vmp.weight_cov_.T)
    np.testing.assert_allclose(vmp.centers_, np.linspace(0, 1, K))
    np.testing.assert_allclose(vmp.widths_, 1 / (2 * (1 / (K - 1)) ** 2))
    np.testing.assert_allclose(vmp.start_mean_, np.mean([d[0] for d in demos], axis=0))
    np.testing.assert_allclose(vmp.goal_mean_, np.mean([d[-1] for d in demos], axis=0))
    assert vmp.duration_ == pytest.approx(1.0)
    assert VMP().fit(demos).duration_ == 1.0
    x = np.linspace(1, 0, 7)
    np.testing.assert_allclose(vmp.shape(x), vmp.shape(x, vmp.weight_mean_))
    assert vmp.shape(x).shape == (7, D)


def test_reproduces_single_demo_exactly():
    demo = smooth_demo(100)
    vmp = VMP(n_kernels=100, width=0.2, n_phase=100).fit([demo])
    rep = vmp.reproduce(demo)
    assert rep.shape == demo.shape
    assert np.max(np.abs(rep - demo)) / np.max(np.abs(demo)) < 1e-6


def test_default_kernels_represent_a_smooth_demo_closely():
    demo = smooth_demo(137)  # other length than n_phase: resampled
    vmp = VMP().fit([demo])
    assert error_pct(vmp.reproduce(demo), demo, float(np.max(np.abs(demo)))) < 0.5


def test_mean_trajectory_is_the_demo_mean(fitted):
    vmp, demos = fitted
    Y = np.stack([np.column_stack([np.interp(np.linspace(0, 1, 100), np.linspace(0, 1, len(d)), d[:, j])
                                   for j in range(D)]) for d in demos])
    _, y = vmp.trajectory(start=Y[:, 0].mean(axis=0), goal=Y[:, -1].mean(axis=0))
    assert np.max(np.abs(y - Y.mean(axis=0))) / np.max(np.abs(Y)) < 5e-3


def test_via_points_reduce_the_reproduction_error(fitted):
    vmp, demos = fitted
    peak = max(float(np.max(np.abs(d))) for d in demos)
    e0 = np.mean([error_pct(vmp.reproduce(d), d, peak) for d in demos])
    e3 = np.mean([error_pct(vmp.reproduce(d, n_via=3), d, peak) for d in demos])
    assert e3 < e0


# ---------------------------------------------------------------- conditioning


def test_start_and_goal_hit_exactly(fitted):
    vmp, _ = fitted
    rng = np.random.default_rng(1)
    s, g = rng.normal(size=D), rng.normal(size=D)
    _, y = vmp.trajectory(start=s, goal=g)
    assert np.max(np.abs(y[0] - s)) < 1e-12
    assert np.max(np.abs(y[-1] - g)) < 1e-12
    _, y = vmp.trajectory()
    assert np.max(np.abs(y[0] - vmp.start_mean_)) < 1e-12
    assert np.max(np.abs(y[-1] - vmp.goal_mean_)) < 1e-12


def test_passes_every_via_point_exactly(fitted):
    vmp, _ = fitted
    rng = np.random.default_rng(2)
    via = [(0.8, rng.normal(size=D)), (0.1, rng.normal(size=D)), (0.37, rng.normal(size=D))]
    pv = np.array([p for p, _ in via])
    y = vmp.at(pv, via=via)
    for (_, yv), yi in zip(via, y, strict=True):
        assert np.max(np.abs(yi - yv)) < 1e-9
    t, traj = vmp.trajectory(via=via, n_steps=11)  # the grid does not hold the via phases
    assert traj.shape == (11, D) and t.shape == (11,)
    np.testing.assert_allclose(traj, vmp.at(np.linspace(0, 1, 11), via=via))


def test_via_point_at_an_end_replaces_start(fitted):
    vmp, _ = fitted
    y0 = np.array([0.5, 0.5, 0.5])
    _, y = vmp.trajectory(via=[(0.0, y0)])
    assert np.max(np.abs(y[0] - y0)) < 1e-12


def test_tau_scales_duration_and_keeps_the_path(fitted):
    vmp, _ = fitted
    via = [(0.5, np.zeros(D))]
    t1, y1 = vmp.trajectory(via=via)
    t2, y2 = vmp.trajectory(via=via, tau=2.0)
    t3, y3 = vmp.trajectory(via=via, tau=0.5)
    assert t1[0] == 0 and t1[-1] == pytest.approx(vmp.duration_)
    np.testing.assert_allclose(t2, t1 / 2)
    np.testing.assert_allclose(t3, t1 * 2)
    np.testing.assert_array_equal(y1, y2)
    np.testing.assert_array_equal(y1, y3)


def test_goal_adaptation_keeps_the_shape(fitted):
    vmp, _ = fitted
    g = np.array([1.3, 0.2, -0.5])  # any goal
    _, y = vmp.trajectory(goal=g)
    _, ym = vmp.trajectory()
    p = np.linspace(0, 1, vmp.n_phase)[:, None]
    assert np.max(np.abs(y[-1] - g)) < 1e-12
    # only the goal knot of h moves, so the difference is the linear ramp to the new goal
    np.testing.assert_allclose(y - ym, p * (g - vmp.goal_mean_), atol=1e-12)


def test_open_first_from_a_flexed_start(fitted):
    vmp, _ = fitted
    start = vmp.start_mean_ + np.array([0.5, 0.0, 0.0])  # partially flexed hand
    opened = vmp.start_mean_ - np.array([0.1, 0.0, 0.0])  # more open than the start
    via = [(0.65, opened)]
    _, y = vmp.trajectory(start=start, via=via, n_steps=201)
    assert np.max(np.abs(vmp.at(0.65, start=start, via=via)[0] - opened)) < 1e-9
    closing = y[:, 0]
    i_min = int(np.argmin(closing))
    assert closing[i_min] <= opened[0] + 1e-9  # the hand opens first ...
    assert 0.5 < i_min / 200 < 0.8
    assert closing[-1] > closing[i_min] + 0.5  # ... and then closes to the grasp


def test_regrasp_between_two_variants(fitted):
    vmp, _ = fitted
    delta = np.array([0.0, 0.3, -0.2])
    variant_a, variant_b = vmp.goal_mean_ + delta, vmp.goal_mean_ - delta
    via = [(0.7, variant_a)]
    y = vmp.at([0.7, 1.0], goal=variant_b, via=via)
    assert np.max(np.abs(y[0] - variant_a)) < 1e-9
    assert np.max(np.abs(y[1] - variant_b)) < 1e-12


# ---------------------------------------------------------------- weight distribution


def test_sampled_weights_have_the_fitted_covariance():
    demos, _ = grasp_demos(n_demos=8, seed=3)
    vmp = VMP(n_kernels=5).fit(demos)
    W = vmp.sample(40000, seed=4)
    assert W.shape == (40000, 5, D)
    flat = W.reshape(W.shape[0], -1)
    C = np.cov(flat, rowvar=False)
    assert np.linalg.norm(C - vmp.weight_cov_) / np.linalg.norm(vmp.weight_cov_) < 0.03
    np.testing.assert_allclose(flat.mean(axis=0), vmp.weight_mean_.ravel(),
                               atol=0.03 * np.sqrt(np.max(np.diag(vmp.weight_cov_))))
    np.testing.assert_array_equal(vmp.sample(3, seed=5), vmp.sample(3, seed=5))


def test_novel_grasps_from_sampled_weights():
    demos, mid = grasp_demos(n_demos=30, seed=6)
    vmp = VMP().fit(demos)
    W = vmp.sample(400, seed=7)
    ys = np.stack([vmp.at([0.0, 0.5, 1.0], w=w) for w in W])
    np.testing.assert_allclose(ys[:, 0], np.broadcast_to(vmp.start_mean_, (400, D)), atol=1e-12)
    np.testing.assert_allclose(ys[:, 2], np.broadcast_to(vmp.goal_mean_, (400, D)), atol=1e-12)
    # the spread of the novel motions at mid-motion is that of the demonstrations' shapes
    ratio = ys[:, 1].std(axis=0) / mid.std(axis=0, ddof=1)
    assert np.all((0.8 < ratio) & (ratio < 1.25))
    assert np.max(np.abs(ys[0, 1] - ys[1, 1])) > 1e-3  # novel: they differ


# ---------------------------------------------------------------- helpers


def test_error_pct_known_answer():
    y = np.zeros((10, 2))
    assert error_pct(y + 0.1, y, peak=2.0) == pytest.approx(5.0)
    with pytest.raises(DataError, match=r"same non-empty shape, got \(10, 2\) and \(9, 2\)"):
        error_pct(y, y[:-1], 1.0)
    with pytest.raises(DataError, match=r"expected peak > 0"):
        error_pct(y, y, 0.0)


def test_via_point_from_joints_round_trip():
    rng = np.random.default_rng(8)
    B = np.linalg.qr(rng.normal(size=(7, 3)))[0].T  # (3 synergies, 7 joints), orthonormal rows
    mean = rng.normal(size=7)
    s = rng.normal(size=3)
    np.testing.assert_allclose(via_point_from_joints(mean + s @ B, mean, B), s)
    S = rng.normal(size=(4, 3))
    np.testing.assert_allclose(via_point_from_joints(mean + S @ B, mean, B), S)
    with pytest.raises(DataError, match=r"expected q of shape \(7,\) or \(n_postures, 7\), got shape \(6,"):
        via_point_from_joints(np.zeros(6), mean, B)
    with pytest.raises(DataError, match=r"expected mean of shape \(7,\), got shape \(3,\)"):
        via_point_from_joints(np.zeros(7), np.zeros(3), B)
    with pytest.raises(DataError, match=r"expected basis of shape \(n_synergies, n_joints\)"):
        via_point_from_joints(np.zeros(7), mean, B[0])
    with pytest.raises(DataError, match=r"orthonormal rows"):
        via_point_from_joints(np.zeros(7), mean, 2 * B)


def test_kernel_sweep_error_falls_with_kernels():
    p = np.linspace(0, 1, 120)[:, None]
    wiggly = np.hstack([np.sin(3 * np.pi * p) + p, np.cos(5 * np.pi * p) * p])
    errs = kernel_sweep([wiggly], [2, 5, 10, 20])
    assert errs.shape == (4,)
    assert np.all(np.diff(errs) < 0) and errs[-1] < 1.0
    demos, _ = grasp_demos(n_demos=4, seed=9)
    assert kernel_sweep(demos, [20], n_via=3)[0] < 0.5 * kernel_sweep(demos, [20])[0]
    with pytest.raises(DataError, match=r"same number of dimensions, got \[2, 3\]"):
        kernel_sweep([wiggly, demos[0]], [5])


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize("p, shown", [(-0.1, "-0.1"), (1.5, "1.5"), (np.nan, "nan")])
def test_via_progress_outside_unit_interval(fitted, p, shown):
    vmp, _ = fitted
    with pytest.raises(DataError, match=rf"expected via-point 0 progress in \[0, 1\], got {shown}"):
        vmp.trajectory(via=[(p, np.zeros(D))])


def test_dimension_mismatches(fitted):
    vmp, _ = fitted
    with pytest.raises(DataError,
                       match=r"expected via-point 0 \(progress 0.5\) of shape \(3,\), got shape \(2,\)"):
        vmp.trajectory(via=[(0.5, np.zeros(2))])
    with pytest.raises(DataError, match=r"expected start of shape \(3,\), got shape \(4,\)"):
        vmp.trajectory(start=np.zeros(4))
    with pytest.raises(DataError, match=r"expected goal of shape \(3,\), got shape \(2,\)"):
        vmp.trajectory(goal=np.zeros(2))
    with pytest.raises(DataError, match=r"expected weights w of shape \(20, 3\), got shape \(20, 2\)"):
        vmp.trajectory(w=np.zeros((20, 2)))
    with pytest.raises(DataError, match=r"expected demo with 3 dimensions, got 2"):
        vmp.reproduce(np.zeros((10, 2)))


def test_other_trajectory_errors(fitted):
    vmp, _ = fitted
    for tau in (0.0, -1.0):
        with pytest.raises(DataError, match=rf"expected tau > 0 and finite, got {tau}"):
            vmp.trajectory(tau=tau)
    with pytest.raises(DataError, match=r"expected n_steps to be an integer >= 2, got 1"):
        vmp.trajectory(n_steps=1)
    with pytest.raises(DataError, match=r"distinct progress, got two at 0.5"):
        vmp.trajectory(via=[(0.5, np.zeros(D)), (0.5, np.ones(D))])
    with pytest.raises(DataError, match=r"expected via-point 0 as \(progress, values\)"):
        vmp.trajectory(via=[0.5])  # type: ignore[list-item]
    with pytest.raises(DataError, match=r"expected progress in \[0, 1\], got 2"):
        vmp.at([0.5, 2.0])
    with pytest.raises(DataError, match=r"expected n to be an integer >= 1, got 0"):
        vmp.sample(0)


def test_sample_needs_two_demos():
    vmp = VMP().fit([smooth_demo(50)])
    np.testing.assert_array_equal(vmp.weight_cov_, 0.0)
    with pytest.raises(DataError, match=r"at least 2 demonstrations to sample, got 1"):
        vmp.sample(1)


def test_bad_demos():
    with pytest.raises(DataError, match=r"expected demo 1 with 3 dimensions, got 2"):
        VMP().fit([smooth_demo(20), np.zeros((20, 2))])
    with pytest.raises(DataError, match=r"expected demo 1 with at least 2 steps, got 1"):
        VMP().fit([smooth_demo(20), np.zeros((1, 3))])
    with pytest.raises(DataError, match=r"expected demo 0 of shape \(n_steps, n_dims\), got shape \(20,\)"):
        VMP().fit([np.zeros(20)])
    bad = smooth_demo(20)
    bad[3, 1] = np.nan
    with pytest.raises(DataError, match=r"expected finite values in demo 0"):
        VMP().fit([bad])
    with pytest.raises(DataError, match=r"expected at least 1 demonstration, got none"):
        VMP().fit([])
    with pytest.raises(DataError, match=r"expected 2 durations, one per demonstration, got shape \(1,\)"):
        VMP().fit([smooth_demo(20)] * 2, durations=[1.0])
    with pytest.raises(DataError, match=r"expected durations > 0 s, got -1"):
        VMP().fit([smooth_demo(20)] * 2, durations=[1.0, -1.0])


@pytest.mark.parametrize("params, match", [
    ({"n_kernels": 0}, r"expected n_kernels to be an integer >= 1, got 0"),
    ({"n_phase": 1}, r"expected n_phase to be an integer >= 2, got 1"),
    ({"width": 0.0}, r"expected width > 0 and finite, got 0.0"),
    ({"ridge": -1.0}, r"expected ridge >= 0 and finite, got -1.0"),
])
def test_bad_parameters(params, match):
    with pytest.raises(DataError, match=match):
        VMP(**params).fit([smooth_demo(20)])


def test_errors_are_synpipe_errors():
    assert issubclass(DataError, SynpipeError)


# ---------------------------------------------------------------- export and contract


def test_json_round_trip(fitted):
    vmp, _ = fitted
    data = json.loads(json.dumps(vmp.to_json()))
    back = VMP.from_json(data)
    via = [(0.3, np.array([0.2, 0.0, 0.1]))]
    t1, y1 = vmp.trajectory(via=via, tau=1.5)
    t2, y2 = back.trajectory(via=via, tau=1.5)
    np.testing.assert_array_equal(t1, t2)
    np.testing.assert_array_equal(y1, y2)
    np.testing.assert_array_equal(vmp.sample(4, seed=1), back.sample(4, seed=1))
    assert back.get_params() == vmp.get_params()
    del data["weight_cov"]
    with pytest.raises(DataError, match=r"expected key 'weight_cov' in VMP"):
        VMP.from_json(data)


def test_json_shape_check(fitted):
    vmp, _ = fitted
    data = vmp.to_json()
    data["weight_cov"] = [[0.0]]
    with pytest.raises(DataError, match=r"expected weight_cov of shape \(60, 60\), got shape \(1, 1\)"):
        VMP.from_json(data)


def test_estimator_contract():
    vmp = VMP(n_kernels=7, width=0.5)
    assert vmp.get_params() == {"n_kernels": 7, "width": 0.5, "ridge": 1e-8, "n_phase": 100}
    assert vmp.set_params(n_phase=50) is vmp and vmp.n_phase == 50
    vmp.fit([smooth_demo(30), smooth_demo(40)])
    c = clone(vmp)
    assert c.get_params() == vmp.get_params()
    assert not hasattr(c, "weight_mean_")
    for call in (lambda: c.trajectory(), lambda: c.sample(2), lambda: c.reproduce(smooth_demo(5)),
                 lambda: c.shape([0.5]), lambda: c.to_json()):
        with pytest.raises(NotFittedError):
            call()
