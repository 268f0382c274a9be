"""Peer primitives for the VMP comparison (seed 002, IV-A): ProMP and DMP of movement_primitives."""

from __future__ import annotations

import sys
from collections.abc import Callable

import numpy as np
import pytest

pytest.importorskip("movement_primitives", reason="the peer primitives need movement_primitives "
                    "(pip install 'synpipe[bench]')")

from synpipe.core.primitive_peers import (  # noqa: E402
    check_demos,
    dmp_reproductions,
    peers_available,
    promp_reproductions,
    via_phases,
)
from synpipe.errors import DataError  # noqa: E402


def random_demos(rng: np.random.Generator, n_demos: int, n_dims: int = 3) -> list[np.ndarray]:
    """Sigmoid reach-and-close motions of one "grasp type": amplitude, timing, slope and offset
    vary per demonstration and dimension.  Lengths 81 .. 161 with (n_steps - 1) divisible by 4,
    so the quarter via-points fall on samples."""
    base_amp = rng.uniform(0.5, 1.5, n_dims) * rng.choice([-1.0, 1.0], n_dims)
    out = []
    for _ in range(n_demos):
        n = 4 * int(rng.integers(20, 41)) + 1
        u = np.linspace(0.0, 1.0, n)[:, None]
        amp = base_amp * (1 + 0.2 * rng.standard_normal(n_dims))
        centre = 0.5 + 0.08 * rng.standard_normal(n_dims)
        slope = 12 * (1 + 0.15 * rng.standard_normal(n_dims))
        out.append(0.1 * rng.standard_normal(n_dims) + amp / (1 + np.exp(-slope * (u - centre))))
    return out


def reproduction_error(y_hat: np.ndarray, y: np.ndarray) -> float:
    """Seed 002's error: RMS over every step and dimension, in % of the largest |value|."""
    return float(100 * np.sqrt(np.mean((y_hat - y) ** 2)) / np.max(np.abs(y)))


def _mean_error(reps: list[np.ndarray], demos: list[np.ndarray]) -> float:
    return float(np.mean([reproduction_error(r, d) for r, d in zip(reps, demos, strict=True)]))


@pytest.fixture(scope="module")
def demos5() -> list[np.ndarray]:
    return random_demos(np.random.default_rng(0), 5)


@pytest.fixture(scope="module")
def demos12() -> list[np.ndarray]:
    return random_demos(np.random.default_rng(0), 12)


def test_peers_available() -> None:
    assert peers_available()


def test_via_phases_are_the_quarters() -> None:
    np.testing.assert_array_equal(via_phases(3), [0.25, 0.5, 0.75])
    assert via_phases(0).shape == (0,)


def test_promp_start_goal_hits_them(demos5: list[np.ndarray]) -> None:
    reps, fit_time = promp_reproductions(demos5, n_weights=20, n_via=0)
    assert fit_time > 0
    assert [r.shape for r in reps] == [d.shape for d in demos5]
    for r, d in zip(reps, demos5, strict=True):
        # measured misses <= 2e-7 with obs_var = 1e-12 (the miss scales with obs_var)
        np.testing.assert_allclose(r[0], d[0], rtol=0, atol=1e-6)
        np.testing.assert_allclose(r[-1], d[-1], rtol=0, atol=1e-6)


def test_promp_via_points_hits_them_too(demos5: list[np.ndarray]) -> None:
    reps, _ = promp_reproductions(demos5, n_weights=20, n_via=3)
    for r, d in zip(reps, demos5, strict=True):
        n = d.shape[0]
        for i in [0, (n - 1) // 4, (n - 1) // 2, 3 * (n - 1) // 4, n - 1]:
            np.testing.assert_allclose(r[i], d[i], rtol=0, atol=1e-6)  # measured <= 3.1e-7


def test_promp_via_points_reduce_the_error(demos12: list[np.ndarray]) -> None:
    # 12 demonstrations: their weights span an 11-dimensional spread, more than the 6 values
    # (start and goal in 3 dimensions) conditioning fixes, so start/goal alone leaves an error
    # (measured 6.6 %) that via-points remove (0.045 %).  With 5 demonstrations (a 4-dimensional
    # spread) start/goal already pin each training demonstration down (0.035 % either way).
    e0 = _mean_error(promp_reproductions(demos12, n_via=0)[0], demos12)
    e3 = _mean_error(promp_reproductions(demos12, n_via=3)[0], demos12)
    assert e0 > 1.0
    assert e3 < 0.1 * e0


def test_promp_resampled_fit_keeps_the_demo_lengths(demos12: list[np.ndarray]) -> None:
    full, _ = promp_reproductions(demos12, n_via=3)
    fast, _ = promp_reproductions(demos12, n_via=3, n_fit_steps=60)
    assert [r.shape for r in fast] == [d.shape for d in demos12]
    assert abs(_mean_error(fast, demos12) - _mean_error(full, demos12)) < 0.5


def test_promp_does_not_modify_its_input(demos5: list[np.ndarray]) -> None:
    copies = [d.copy() for d in demos5]
    promp_reproductions(demos5, n_via=3)
    dmp_reproductions(demos5)
    for d, c in zip(demos5, copies, strict=True):
        np.testing.assert_array_equal(d, c)


def test_dmp_starts_at_the_start_and_reaches_the_goal(demos12: list[np.ndarray]) -> None:
    result = dmp_reproductions(demos12, n_weights=20)
    assert result is not None
    reps, fit_time = result
    assert fit_time > 0
    assert [r.shape for r in reps] == [d.shape for d in demos12]
    for r, d in zip(reps, demos12, strict=True):
        np.testing.assert_allclose(r[0], d[0], rtol=0, atol=1e-12)  # the integration starts there
        # A DMP only converges to its goal: at t = execution time the phase is z = 0.01, so the
        # forcing term is down to 1 % and the critically damped spring (alpha_y = 25,
        # beta_y = 6.25) has settled but not exactly.  Measured misses <= 2.2e-4 of max|y| on
        # these demonstrations; 1e-3 leaves a margin of 4.5.
        assert np.max(np.abs(r[-1] - d[-1])) < 1e-3 * np.max(np.abs(d))
    # one DMP of the mean trajectory does not follow each demonstration's timing (measured 10 %)
    assert 1.0 < _mean_error(reps, demos12) < 20.0


def test_dmp_has_no_via_points(demos5: list[np.ndarray]) -> None:
    assert dmp_reproductions(demos5, n_via=3) is None


@pytest.mark.parametrize("fn", [promp_reproductions, dmp_reproductions])
@pytest.mark.parametrize(("demos", "kwargs", "match"), [
    ([np.zeros((10, 3)), np.zeros((12, 4))], {}, r"demos\[1\]: expected 3 dimensions like demos\[0\], got 4"),
    ([], {}, "demos: expected at least one trajectory, got none"),
    ([np.zeros(10)], {}, r"demos\[0\]: expected shape \(n_steps >= 2, n_dims >= 1\), got \(10,\)"),
    ([np.zeros((1, 3))], {}, r"demos\[0\]: expected shape .*, got \(1, 3\)"),
    ([np.zeros((10, 3)), np.full((10, 3), np.nan)], {}, r"demos\[1\]: expected finite values, got NaN"),
    ([np.zeros((10, 3))], {"n_weights": 1}, "expected n_weights >= 2 .*, got 1"),
    ([np.zeros((10, 3))], {"n_via": -1}, "expected n_via >= 0 .*, got -1"),
])
def test_bad_input_raises(fn: Callable[..., object], demos: list[np.ndarray], kwargs: dict[str, int],
                          match: str) -> None:
    with pytest.raises(DataError, match=match):
        fn(demos, **kwargs)


def test_bad_promp_options_raise(demos5: list[np.ndarray]) -> None:
    with pytest.raises(DataError, match="expected obs_var > 0, got 0.0"):
        promp_reproductions(demos5, obs_var=0.0)
    with pytest.raises(DataError, match="expected n_fit_steps >= 2 or None, got 1"):
        promp_reproductions(demos5, n_fit_steps=1)


@pytest.mark.parametrize("fn", [promp_reproductions, dmp_reproductions])
def test_bad_targets_raise(fn: Callable[..., object], demos5: list[np.ndarray]) -> None:
    with pytest.raises(DataError, match=r"targets: expected 3 dimensions like demos, got 2"):
        fn(demos5, targets=[np.zeros((10, 2))])
    with pytest.raises(DataError, match=r"targets\[0\]: expected finite values"):
        fn(demos5, targets=[np.full((10, 3), np.inf)])


def test_held_out_targets(demos12: list[np.ndarray]) -> None:
    # leave-one-out: the ProMP of the other 11 reproduces the held-out demonstration.  Its
    # conditioning points are met less exactly than in-sample (measured miss 2.1e-5): where the
    # held-out demonstration leaves the span of the training weights, the learned weight
    # covariance has only its EM floor (eigenvalues ~1e-9), not much above obs_var = 1e-12 ...
    train, held_out = demos12[1:], demos12[:1]
    (rep,), _ = promp_reproductions(train, n_via=3, targets=held_out)
    assert rep.shape == held_out[0].shape
    n = rep.shape[0]
    idx = [0, (n - 1) // 4, (n - 1) // 2, 3 * (n - 1) // 4, n - 1]
    np.testing.assert_allclose(rep[idx], held_out[0][idx], rtol=0, atol=1e-4)
    # ... and it is no longer recovered exactly in between
    in_sample = reproduction_error(promp_reproductions(demos12, n_via=3)[0][0], demos12[0])
    assert reproduction_error(rep, held_out[0]) > in_sample
    result = dmp_reproductions(train, targets=held_out)
    assert result is not None and result[0][0].shape == held_out[0].shape


def test_check_demos_copies_as_float() -> None:
    d = np.arange(6).reshape(3, 2)
    (out,) = check_demos([d])
    assert out.dtype == np.float64 and out is not d


def test_missing_package_says_how_to_install(monkeypatch: pytest.MonkeyPatch,
                                             demos5: list[np.ndarray]) -> None:
    for name in ("movement_primitives", "movement_primitives.promp", "movement_primitives.dmp"):
        monkeypatch.setitem(sys.modules, name, None)
    assert not peers_available()
    msg = r"movement_primitives is not installed \(pip install 'synpipe\[bench\]'\)"
    with pytest.raises(DataError, match=msg):
        promp_reproductions(demos5)
    with pytest.raises(DataError, match=msg):
        dmp_reproductions(demos5)


def test_missing_pytransform3d_is_named(monkeypatch: pytest.MonkeyPatch, demos5: list[np.ndarray]) -> None:
    for name in [m for m in sys.modules if m.startswith("movement_primitives.dmp")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "pytransform3d", None)
    monkeypatch.setitem(sys.modules, "pytransform3d.rotations", None)
    with pytest.raises(DataError, match=r"movement_primitives.dmp needs pytransform3d.* not installed"):
        dmp_reproductions(demos5)
