"""The Ferrari-Canny ε: hand-derived cases, the two formulations against each other, invariances."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from synpipe.grasp.quality import contact_wrenches, epsilon_from_wrenches, epsilon_lp, epsilon_quality


def _equator(n: int, radius: float = 1.0, phase: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    th = phase + 2 * np.pi * np.arange(n) / n
    p = radius * np.column_stack([np.cos(th), np.sin(th), np.zeros(n)])
    return p, -p / radius  # inward normals


def test_cross_polytope_ball_is_one_over_sqrt6() -> None:
    # the hull of ±e_k in 6-D: every facet x·(±1, ..., ±1)/√6 = 1/√6
    w = np.vstack([np.eye(6), -np.eye(6)])
    assert epsilon_from_wrenches(w) == pytest.approx(1 / np.sqrt(6), abs=1e-12)
    assert epsilon_lp(w) == pytest.approx(1 / np.sqrt(6), abs=1e-9)


def test_two_antipodal_contacts_resist_no_torque_about_their_axis() -> None:
    # point contacts on one line: no force can twist the object about that line, ε = 0
    p, n = _equator(2)
    for mu in (0.3, 1.0, 2.0):
        w = contact_wrenches(p, n, mu, center=[0, 0, 0], length=1.0)
        assert epsilon_from_wrenches(w) == 0.0
        assert epsilon_lp(w) == 0.0


def test_frictionless_contacts_on_a_sphere_resist_no_torque() -> None:
    rng = np.random.default_rng(0)
    u = rng.normal(size=(12, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    assert epsilon_quality(0.05 * u, -u, 0.0, center=[0, 0, 0], length=0.05) == 0.0


def test_contacts_all_on_one_side_score_zero() -> None:
    rng = np.random.default_rng(1)
    u = rng.normal(size=(10, 3))
    u[:, 2] = np.abs(u[:, 2]) + 2.0  # a cap around the pole only: no cone edge pushes the object up
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    assert epsilon_quality(u, -u, 0.8, center=[0, 0, 0], length=1.0) == 0.0


@pytest.mark.parametrize("n", [3, 4, 6])
@pytest.mark.parametrize("mu", [0.3, 0.5, 1.0])
def test_equator_contacts_below_the_hand_derived_support_bounds(n: int, mu: float) -> None:
    # ε = min over unit wrench directions u of max_j w_j·u, so each direction bounds it from above.
    # Contacts on the equator of a unit sphere (L = 1), 8-edge cones, an edge along the pole: a pure
    # force along z is resisted at most by the edge along z, |f_z| = μ/√(1+μ²); a pure torque about z
    # the same (the tangential edge, lever 1).  Four contacts: a torque about the horizontal axis
    # between two contacts is met at most μ/√2/√(1+μ²) (the z-edges, lever cos 45°).
    p, nrm = _equator(n)
    e = epsilon_quality(p, nrm, mu, center=[0, 0, 0], length=1.0)
    s = np.sqrt(1 + mu * mu)
    assert 0 < e <= mu / s + 1e-12
    if n == 4:
        assert e <= mu / np.sqrt(2) / s + 1e-12


@pytest.mark.parametrize("mu", [0.3, 0.5, 1.0, 1.5])
def test_six_face_contacts_on_a_cube_give_the_hand_derived_ball(mu: float) -> None:
    # Contacts at the face centres of a cube of half-width 1 (L = 1), 4-edge cones along the cube's
    # axes.  Face +x pushes f = (-1, ±μ, 0)/s or (-1, 0, ±μ)/s, s = √(1+μ²), with torque
    # p × f = (0, -f_z, f_y): every wrench has one force axis at 1/s, one at μ/s, and one torque
    # axis at μ/s.  Along a torque direction (1, 1, 1)/√3 the best wrench reaches μ/(s√3); adding
    # any force component raises one of the two opposite faces' wrenches that reach it, and a pure
    # force is met at 1/s > μ/(s√3) (μ < √3).  So ε = μ / (√3 √(1+μ²)).
    p = np.vstack([np.eye(3), -np.eye(3)])
    w = contact_wrenches(p, -p, mu, center=[0, 0, 0], length=1.0, n_edges=4)
    expected = mu / np.sqrt(3) / np.sqrt(1 + mu * mu)
    assert epsilon_from_wrenches(w) == pytest.approx(expected, abs=1e-12)
    assert epsilon_lp(w) == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("mu", [0.3, 1.0, 2.0, 3.0, 10.0])
def test_four_equator_contacts_give_the_hand_derived_ball(mu: float) -> None:
    # Contacts at ±x, ±y of a unit sphere (L = 1), inward normals -u, 4-edge cones along the pole z
    # and the tangent t = z × u.  With s = √(1+μ²) the wrenches are s⁻¹ (-u ± μz, ∓μt) and
    # s⁻¹ (-u ± μt, ±μz) (u × z = -t, u × t = z).  Two families of supporting hyperplanes, from the
    # 16 wrenches by hand:
    #  - normal (0, 0, 0, ±1, ±1, ±1)/√3 (a pure torque): every wrench has one torque component, ±μ/s,
    #    so the largest projection is μ/(s√3), reached by the 8 with a + component;
    #  - normal (μ, μ, -1, -(μ+1), μ+1, 0)/N, N = √(4μ² + 4μ + 3) (and its images under the
    #    contacts' symmetries): the projections of (-x, -μz; μy-torque), (x, μz; μy-torque),
    #    (-y, -μz; -μx-torque), (y, μz; -μx-torque), (x + μy; -μz-torque), (μx + y; μz-torque)
    #    are μ(μ+1)/(sN), the other ten's smaller.
    # So ε <= min(μ/(s√3), μ(μ+1)/(sN)): the torque family below μ = 2 (where 3(μ+1)² = 4μ²+4μ+3),
    # the mixed one above.  Both formulations find exactly that ball: no other facet is nearer.
    p, nrm = _equator(4)
    w = contact_wrenches(p, nrm, mu, center=[0, 0, 0], length=1.0, n_edges=4)
    s = np.sqrt(1 + mu * mu)
    expected = min(mu / (s * np.sqrt(3)), mu * (mu + 1) / (s * np.sqrt(4 * mu * mu + 4 * mu + 3)))
    assert epsilon_from_wrenches(w) == pytest.approx(expected, abs=1e-12)
    assert epsilon_lp(w) == pytest.approx(expected, abs=1e-9)


def test_formulations_agree_on_random_grasps() -> None:
    rng = np.random.default_rng(2)
    seen = 0
    for _ in range(8):
        k = int(rng.integers(3, 5))
        u = rng.normal(size=(k, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        mu = rng.uniform(0.2, 1.2, k)
        w = contact_wrenches(0.03 * u, -u, mu, center=[0, 0, 0], length=0.03)
        a, b = epsilon_from_wrenches(w), epsilon_lp(w)
        assert a == pytest.approx(b, abs=1e-9)
        seen += a > 0
    assert seen >= 3  # the comparison covered grasps with a ball, not only zeros


def test_epsilon_is_invariant_to_rotation_and_to_the_objects_scale() -> None:
    p, nrm = _equator(5)
    p = p + [0, 0, 0.2]  # off the equator: a less symmetric set
    nrm = -p / np.linalg.norm(p, axis=1, keepdims=True)
    base = epsilon_quality(p, nrm, 0.6, center=[0, 0, 0], length=1.0)
    R = Rotation.from_euler("xyz", [0.3, -0.7, 1.1]).as_matrix()
    # the cones' edges turn with their normals only up to the choice of tangent: compare with many edges
    e_rot = epsilon_quality(p @ R.T, nrm @ R.T, 0.6, center=[0, 0, 0], length=1.0, n_edges=24)
    e_ref = epsilon_quality(p, nrm, 0.6, center=[0, 0, 0], length=1.0, n_edges=24)
    assert e_rot == pytest.approx(e_ref, rel=2e-2)
    small = epsilon_quality(0.04 * p, nrm, 0.6, center=[0, 0, 0], length=0.04)
    assert small == pytest.approx(base, abs=1e-12)


def test_more_friction_and_more_contacts_never_lower_epsilon() -> None:
    p, nrm = _equator(4)
    es = [epsilon_quality(p, nrm, mu, center=[0, 0, 0], length=1.0) for mu in (0.2, 0.4, 0.8)]
    assert es[0] < es[1] < es[2]
    p6, n6 = _equator(6)
    p3, n3 = _equator(3)
    assert epsilon_quality(p6, n6, 0.5, center=[0, 0, 0], length=1.0) > \
        epsilon_quality(p3, n3, 0.5, center=[0, 0, 0], length=1.0)


def test_bad_contacts_are_refused() -> None:
    p, n = _equator(3)
    with pytest.raises(ValueError, match="friction"):
        contact_wrenches(p, n, -0.1, center=[0, 0, 0], length=1.0)
    with pytest.raises(ValueError, match="length"):
        contact_wrenches(p, n, 0.5, center=[0, 0, 0], length=0.0)
    with pytest.raises(ValueError, match="shape"):
        contact_wrenches(p[:, :2], n, 0.5, center=[0, 0, 0], length=1.0)
    with pytest.raises(ValueError, match="3 friction-cone edges"):
        contact_wrenches(p, n, 0.5, center=[0, 0, 0], length=1.0, n_edges=2)
    assert epsilon_quality(np.zeros((0, 3)), np.zeros((0, 3)), 0.5, center=[0, 0, 0], length=1.0) == 0.0


def _hull_only(w: np.ndarray) -> float:
    """ε from qhull's facets alone, without the outside certificate."""
    from synpipe.grasp.quality import _hull

    hull = _hull(w)
    return 0.0 if hull is None else float(max((-hull.equations[:, -1]).min(), 0.0))


def test_the_outside_certificate_never_changes_epsilon() -> None:
    from synpipe.grasp.quality import _clearly_outside

    rng = np.random.default_rng(16)
    certified = inside = 0
    for k in range(120):
        n = int(rng.integers(2, 9))
        nrm = rng.normal(size=(n, 3))
        if k % 2:  # every normal in one half-space: the hand pushes the object one way
            nrm[:, 2] = np.abs(nrm[:, 2]) + rng.uniform(0, 1)
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        w = contact_wrenches(-0.03 * nrm + rng.normal(scale=0.005, size=(n, 3)), nrm, rng.uniform(0.1, 1.0),
                             center=[0, 0, 0], length=0.03)
        certified += _clearly_outside(w)
        inside += _hull_only(w) > 0
        assert not (_clearly_outside(w) and _hull_only(w) > 0)
        assert epsilon_from_wrenches(w) == _hull_only(w)  # the same float, certificate or qhull
    assert certified >= 30 and inside >= 10  # both paths ran
