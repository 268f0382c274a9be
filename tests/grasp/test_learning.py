"""Seed 004's learning in synergy space: PI² finds a grasp the start misses, reproducibly; the
network learns object features -> coefficients."""

from __future__ import annotations

import numpy as np
import pytest

from synpipe.errors import StageError
from synpipe.grasp.learning import FAIL_COST, SynergyNet, object_features, pi2
from synpipe.grasp.objects import objects_from_mapping

GOAL = np.array([0.6, -0.3, 0.2])


def toy(theta: np.ndarray) -> tuple[float, bool]:
    """A grasp that holds within 0.25 of GOAL, with ε rising towards it (0 outside)."""
    d = float(np.linalg.norm(theta - GOAL))
    return max(0.0, 0.3 * (1 - d / 0.25)), d < 0.25


def test_pi2_moves_a_failing_start_to_a_grasp_that_holds() -> None:
    first, steps = pi2(np.zeros(3), toy, sigma0=np.full(3, 0.4), samples=16, updates=12, decay=0.85, seed=3)
    assert first[0] == pytest.approx(FAIL_COST)  # the start fails
    assert steps[-1].success
    assert steps[-1].epsilon > 0.1
    assert np.linalg.norm(steps[-1].new_theta - GOAL) < 0.2


def test_pi2_is_reproducible_and_decays_its_search() -> None:
    a = pi2(np.zeros(3), toy, sigma0=np.full(3, 0.4), samples=8, updates=4, decay=0.5, seed=1)[1]
    b = pi2(np.zeros(3), toy, sigma0=np.full(3, 0.4), samples=8, updates=4, decay=0.5, seed=1)[1]
    assert all(np.array_equal(x.new_theta, y.new_theta) for x, y in zip(a, b, strict=True))
    spread = [np.std(s.samples - s.theta, axis=0).mean() for s in a]
    assert spread[-1] < spread[0]  # Σ shrinks by γ every update


def test_pi2_weights_equal_costs_equally() -> None:
    # every sample fails alike: the new mean is the samples' plain average
    steps = pi2(np.zeros(2), lambda t: (0.0, False), sigma0=np.ones(2), samples=6, updates=1, decay=1.0)[1]
    assert np.allclose(steps[0].new_theta, steps[0].samples.mean(axis=0))


def test_network_learns_coefficients_from_object_features() -> None:
    objs = objects_from_mapping({
        f"c{i}": {"shape": "cylinder", "radius_m": r, "height_m": 0.1, "mass_kg": 0.1} for i, r in
        enumerate(np.linspace(0.01, 0.05, 9))}, "x")
    types = ["large_diameter", "tripod"]
    X = np.stack([object_features(o, t, types) for o in objs.values() for t in types])
    Y = np.stack([[10 * o.radius_m, 1.0 if t == "tripod" else -1.0, 0.0]
                  for o in objs.values() for t in types])
    net = SynergyNet(hidden=8, epochs=800, seed=0).fit(X, Y)
    assert net.train_mse_ < 0.05
    pred = net.predict(X)
    assert np.abs(pred - Y).max() < 0.3
    assert np.allclose(net.predict(X), SynergyNet(hidden=8, epochs=800, seed=0).fit(X, Y).predict(X))
    with pytest.raises(StageError, match="grasp type 'juggle'"):
        object_features(next(iter(objs.values())), "juggle", types)
