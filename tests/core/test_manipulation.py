"""Manipulation synergies of seed 003 (eqs. 5–10, Figs. 3 and 4) on synthetic hands.

The fixture: d = 15 joints; 36 grasps c̄₀ + L z + noise, L three orthonormal latent
directions; 6 of them admit manipulation, 5 configurations each, c_ij = c_i0 + D t_ij
with D four orthonormal directions orthogonal to L (the four object DoF).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from synpipe.core.manipulation import (
    ManipulationSynergies,
    error_curves,
    fit_manipulation_synergies,
)
from synpipe.core.pca import PosturalSynergies
from synpipe.errors import DataError

D_JOINTS = 15
PROJECTIONS = ("grasp_on_grasps", "grasp_on_manipulation", "recomputed", "extended")


def make_hand(noise: float = 0.01, seed: int = 0, n_grasps: int = 36, leak: float = 0.0,
              n_ref: int = 6, per_ref: int = 5):
    """Grasps, manipulations, reference, and the true L (d, 3), D (d, 4), displacements T.

    ``leak`` adds a component of each displacement along the latent grasp directions.
    """
    rng = np.random.default_rng(seed)
    basis, _ = np.linalg.qr(rng.normal(size=(D_JOINTS, 7)))
    L, D = basis[:, :3], basis[:, 3:]
    z = rng.normal(size=(n_grasps, 3)) * [3.0, 2.0, 1.5]
    C = rng.uniform(-0.5, 1.0, size=D_JOINTS) + z @ L.T + noise * rng.normal(size=(n_grasps, D_JOINTS))
    ref = np.repeat(np.arange(n_ref), per_ref)
    T = rng.normal(size=(ref.shape[0], 4)) * 0.4
    disp = T @ D.T + leak * rng.normal(size=(ref.shape[0], 3)) @ L.T
    return C, C[ref] + disp, ref, L, D, disp


def offsets(C, Cm):
    """The set M of seed 003: grasps and manipulation configurations minus the grasp mean."""
    return np.vstack([C, Cm]) - C.mean(axis=0)


def tail_energy(X, r):
    """Σ_{l>r} σ_l(X)², the least ‖X − X P‖² over rank-r orthogonal projections P."""
    s = np.linalg.svd(X, compute_uv=False)
    return float(np.sum(s[r:] ** 2))


# ---- the synergies ---------------------------------------------------------------------------


@pytest.mark.parametrize("noise", [0.0, 0.01])
def test_manipulation_synergies_are_orthonormal_and_orthogonal_to_grasp_synergies(noise) -> None:
    C, Cm, ref, *_ = make_hand(noise)
    m = fit_manipulation_synergies(C, Cm, ref)
    assert m.E.shape == (D_JOINTS, 3) and m.W.shape == (D_JOINTS, 4) and m.E_ext.shape == (D_JOINTS, 7)
    np.testing.assert_allclose(m.E.T @ m.W, 0, atol=1e-13)
    np.testing.assert_allclose(m.E_ext.T @ m.E_ext, np.eye(7), atol=1e-13)


def test_orthogonality_holds_even_past_the_rank_of_the_residual() -> None:
    # noise-free grasps and two manipulation configurations: Q has rank 2, so two of the
    # four manipulation synergies have eigenvalue zero; they must still avoid span(Ê)
    C, Cm, ref, *_ = make_hand(0.0, n_ref=1, per_ref=2)
    m = fit_manipulation_synergies(C, Cm, ref)
    np.testing.assert_allclose(m.manip_variance_ratio[2:], 0, atol=1e-12)
    np.testing.assert_allclose(m.E.T @ m.W, 0, atol=1e-13)
    np.testing.assert_allclose(m.W.T @ m.W, np.eye(4), atol=1e-13)


def test_first_synergies_of_the_extended_basis_are_the_grasp_synergies_exactly() -> None:
    C, Cm, ref, *_ = make_hand()
    m = fit_manipulation_synergies(C, Cm, ref)
    grasp = PosturalSynergies().fit(C)  # eq. 1 on the grasp set alone
    assert np.array_equal(m.E_ext[:, :3], m.E)
    assert np.array_equal(m.E, grasp.components_[:3].T)
    assert np.array_equal(m.mean, grasp.mean_)
    assert np.array_equal(m.grasp_variance_ratio, grasp.explained_variance_ratio_[:3])
    # adding manipulation configurations changes Ŵ, never Ê
    m2 = fit_manipulation_synergies(C, Cm[:7], ref[:7])
    assert np.array_equal(m2.E, m.E) and not np.allclose(m2.W, m.W)


def test_W_is_the_pca_of_the_residual_Q() -> None:
    C, Cm, ref, *_ = make_hand(seed=3)
    m = fit_manipulation_synergies(C, Cm, ref)
    M = offsets(C, Cm)
    E = m.E
    Q = M - (M @ np.linalg.pinv(E).T) @ E.T  # eqs. 5, 6
    np.testing.assert_allclose(Q @ E, 0, atol=1e-12)  # Q ⊥ span(Ê), as the seed notes
    lam, V = np.linalg.eigh(Q.T @ Q)  # eq. 7 (QQᵀ with configurations as columns)
    lam, V = lam[::-1], V[:, ::-1]
    for i in range(4):  # up to sign; the sign makes the largest entry positive
        assert abs(m.W[:, i] @ V[:, i]) == pytest.approx(1, abs=1e-10)
        assert m.W[np.argmax(np.abs(m.W[:, i])), i] > 0
    np.testing.assert_allclose(m.manip_variance_ratio, lam[:4] / lam.sum(), rtol=1e-10)
    # eq. 7 does not centre Q: the centred PCA of Q gives another basis on this data
    Qc = Q - Q.mean(axis=0)
    Vc = np.linalg.eigh(Qc.T @ Qc)[1][:, ::-1]
    assert abs(Vc[:, 0] @ m.W[:, 0]) < 1 - 1e-6


def test_alpha_is_eq3_and_preserved_for_the_grasps() -> None:
    C, Cm, ref, *_ = make_hand()
    m = fit_manipulation_synergies(C, Cm, ref)
    grasp = PosturalSynergies().fit(C)
    np.testing.assert_allclose(m.alpha(C), grasp.transform(C, 3), atol=1e-12)
    np.testing.assert_allclose(m.alpha(C[4]), grasp.transform(C[4:5], 3)[0], atol=1e-12)
    np.testing.assert_allclose(m.grasp_reconstruction(C), grasp.reconstruct(C, 3), atol=1e-12)


# ---- β and the reconstructions (eqs. 9, 10) --------------------------------------------------


def test_beta_recovers_known_displacements_exactly_without_noise() -> None:
    C, Cm, ref, L, D, disp = make_hand(0.0)
    m = fit_manipulation_synergies(C, Cm, ref)
    beta = m.beta(Cm, C[ref])
    assert beta.shape == (30, 4)
    np.testing.assert_allclose(beta @ m.W.T, disp, atol=1e-12)  # Ŵβ = D t
    np.testing.assert_allclose(m.W @ m.W.T, D @ D.T, atol=1e-12)  # span(Ŵ) = span(D)
    np.testing.assert_allclose(m.reconstruct(Cm, C[ref]), Cm, atol=1e-12)  # eq. 9 exact
    np.testing.assert_allclose(m.beta(C[ref], C[ref]), 0, atol=1e-12)  # a grasp needs no β


def test_beta_recovers_known_displacements_with_noise() -> None:
    C, Cm, ref, L, D, disp = make_hand(0.01)
    m = fit_manipulation_synergies(C, Cm, ref)
    beta = m.beta(Cm, C[ref])
    # error: the grasp's own residual inside span(Ŵ) (about 0.01·√4 per configuration)
    # plus the tilt of span(Ŵ) away from span(D) caused by the noise
    rel = np.linalg.norm(beta @ m.W.T - disp) / np.linalg.norm(disp)
    assert rel < 0.05
    # the change of β along a manipulation is the displacement, to the tilt only
    step = (m.beta(Cm, C[ref]) - m.beta(C[ref], C[ref])) @ m.W.T
    assert np.linalg.norm(step - disp) / np.linalg.norm(disp) < 0.02
    # the coefficients of D t in the true basis are recovered up to a rotation
    R = D.T @ m.W  # 4 × 4, nearly orthogonal
    np.testing.assert_allclose(R @ R.T, np.eye(4), atol=0.01)


def test_beta_and_reconstruct_follow_eqs_9_and_10() -> None:
    C, Cm, ref, *_ = make_hand(0.01, leak=0.3)
    m = fit_manipulation_synergies(C, Cm, ref)
    c_hat_ref = m.mean + (C[ref] - m.mean) @ np.linalg.pinv(m.E).T @ m.E.T  # eq. 4
    beta = (Cm - c_hat_ref) @ np.linalg.pinv(m.W).T  # eq. 10
    np.testing.assert_allclose(m.beta(Cm, C[ref]), beta, atol=1e-12)
    np.testing.assert_allclose(m.beta(Cm[3], C[ref[3]]), beta[3], atol=1e-12)
    np.testing.assert_allclose(m.beta(Cm[:5], C[0]), beta[:5], atol=1e-12)  # one reference for all
    alpha_ref = m.alpha(C[ref])
    np.testing.assert_allclose(m.reconstruct(Cm, C[ref]),  # eq. 9
                               m.mean + np.hstack([alpha_ref, beta]) @ m.E_ext.T, atol=1e-12)
    # with Ŵ ⊥ Ê, β does not depend on the reference grasp
    np.testing.assert_allclose(m.beta(Cm, C[(ref + 7) % 36]), beta, atol=1e-12)
    # ... but eq. 9 does, and with a displacement along Ê it is not the projection
    full = m.project(Cm)
    np.testing.assert_allclose(full, m.mean + np.hstack([m.alpha(Cm), beta]) @ m.E_ext.T, atol=1e-12)
    assert np.sum((Cm - full) ** 2) < 0.5 * np.sum((Cm - m.reconstruct(Cm, C[ref])) ** 2)


def test_project_with_k_synergies() -> None:
    C, Cm, ref, *_ = make_hand()
    m = fit_manipulation_synergies(C, Cm, ref)
    np.testing.assert_allclose(m.project(Cm, 3), m.grasp_reconstruction(Cm), atol=1e-12)
    np.testing.assert_allclose(m.project(Cm, 0), np.broadcast_to(m.mean, Cm.shape), atol=0)
    G = m.E_ext[:, :5]
    np.testing.assert_allclose(m.project(Cm[0], 5), m.mean + G @ G.T @ (Cm[0] - m.mean), atol=1e-12)


def test_json_round_trip_and_frozen() -> None:
    C, Cm, ref, *_ = make_hand()
    m = fit_manipulation_synergies(C, Cm, ref, n_grasp=2, n_manip=5)
    js = m.to_json()
    assert len(js["E"]) == D_JOINTS and len(js["E"][0]) == 2 and len(js["W"][0]) == 5
    back = ManipulationSynergies.from_json(js)
    for f in ("mean", "E", "W", "grasp_variance_ratio", "manip_variance_ratio"):
        assert np.array_equal(getattr(back, f), getattr(m, f))
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.E = np.zeros((D_JOINTS, 2))  # type: ignore[misc]
    with pytest.raises(ValueError):
        m.W[0, 0] = 1.0
    with pytest.raises(DataError, match="expected key 'W'"):
        ManipulationSynergies.from_json({k: v for k, v in js.items() if k != "W"})


# ---- the curves of Figs. 3 and 4 -------------------------------------------------------------


def test_curve_shapes_keys_and_definitions() -> None:
    C, Cm, ref, *_ = make_hand()
    cu = error_curves(C, Cm, ref)
    names = (*PROJECTIONS, "eq9")
    assert set(cu) == {"n_synergies", *names, *(n + "_normalised" for n in names)}
    for v in cu.values():
        assert v.shape == (D_JOINTS,)
    np.testing.assert_array_equal(cu["n_synergies"], np.arange(1, 16))
    # absolute: squared error summed over joints, averaged over configurations
    M = offsets(C, Cm)
    E = PosturalSynergies().fit(C).components_[:2].T
    sse = np.sum((M - M @ E @ E.T) ** 2)
    assert cu["grasp_on_manipulation"][1] == pytest.approx(sse / M.shape[0], rel=1e-10)
    # normalised: over the total squared offset of that set from c̄
    assert cu["grasp_on_manipulation_normalised"][1] == pytest.approx(sse / np.sum(M**2), rel=1e-10)
    F = C - C.mean(axis=0)
    np.testing.assert_allclose(cu["grasp_on_grasps"] * C.shape[0] / np.sum(F**2),
                               cu["grasp_on_grasps_normalised"], rtol=1e-10, atol=1e-15)
    ratio = PosturalSynergies().fit(C).explained_variance_ratio_
    np.testing.assert_allclose(cu["grasp_on_grasps_normalised"], 1 - np.cumsum(ratio), atol=1e-12)


def test_curves_are_non_increasing_and_end_at_zero() -> None:
    C, Cm, ref, *_ = make_hand(0.05, seed=4, leak=0.2)
    cu = error_curves(C, Cm, ref)
    for name in PROJECTIONS:
        for v in (cu[name], cu[name + "_normalised"]):
            assert np.all(np.diff(v) <= 1e-12), name
            assert v[-1] == pytest.approx(0, abs=1e-12), name
        assert 0 <= cu[name + "_normalised"][0] <= 1


def test_grasp_synergies_represent_manipulations_worse_than_grasps() -> None:
    # the red line above the blue one (normalised, Fig. 4)
    C, Cm, ref, *_ = make_hand()
    cu = error_curves(C, Cm, ref)
    assert np.all(cu["grasp_on_manipulation_normalised"][2:6] > 10 * cu["grasp_on_grasps_normalised"][2:6])


def test_extended_curve_starts_as_the_grasp_curve() -> None:
    C, Cm, ref, *_ = make_hand()
    cu = error_curves(C, Cm, ref)
    np.testing.assert_allclose(cu["extended"][:3], cu["grasp_on_manipulation"][:3], rtol=1e-12)
    assert np.all(cu["extended"][3:7] < cu["grasp_on_manipulation"][3:7])


def test_recomputed_curve_is_the_eckart_young_bound() -> None:
    C, Cm, ref, *_ = make_hand(0.05, seed=5, leak=0.3)
    cu = error_curves(C, Cm, ref)
    M = offsets(C, Cm)
    want = [tail_energy(M, k) / M.shape[0] for k in range(1, 16)]
    np.testing.assert_allclose(cu["recomputed"], want, rtol=1e-9, atol=1e-14)


def test_extended_curve_is_the_best_basis_containing_the_grasp_synergies() -> None:
    """The black line of Fig. 3, as far as it is exact.

    Seed 003 says the extended basis gives "the same result" as synergies recomputed on
    the whole set.  What holds for any data: with n_grasp + r synergies Ê_ext has the
    least error of all bases that contain Ê, Σ_{l>r} σ_l(Q)²; the recomputed basis
    has the least of all bases (Eckart–Young); since σ_l(Q) ≤ σ_l(M),
    recomputed(n_grasp + r) ≤ extended(n_grasp + r) ≤ recomputed(r).  Equality with
    the recomputed curve needs span(Ê) inside the leading principal subspace of M
    (next two tests).
    """
    C, Cm, ref, *_ = make_hand(0.05, seed=5, leak=0.3)
    cu = error_curves(C, Cm, ref)
    M = offsets(C, Cm)
    m = fit_manipulation_synergies(C, Cm, ref)
    Q = M - M @ m.E @ m.E.T
    N = M.shape[0]
    for r in range(0, 13):
        assert cu["extended"][2 + r] == pytest.approx(tail_energy(Q, r) / N, rel=1e-9, abs=1e-14)
    rec, ext = cu["recomputed"], cu["extended"]
    assert np.all(rec <= ext + 1e-12)
    assert np.all(ext[3:] <= rec[:-3] + 1e-12)
    # a random basis containing Ê does no better
    rng = np.random.default_rng(0)
    for _ in range(20):
        B, _ = np.linalg.qr(np.hstack([m.E, rng.normal(size=(D_JOINTS, 4))]))
        assert np.sum((M - M @ B @ B.T) ** 2) / N >= ext[6] - 1e-12


def test_extended_reaches_recomputed_where_the_grasp_subspace_is_principal() -> None:
    # noise-free: M lies in span(L, D) ⊃ span(Ê), both errors vanish at 3 + 4 synergies
    C, Cm, ref, *_ = make_hand(0.0)
    cu = error_curves(C, Cm, ref)
    assert cu["recomputed_normalised"][5] > 1e-4 and cu["extended_normalised"][5] > 1e-4
    assert cu["recomputed_normalised"][6] < 1e-25 and cu["extended_normalised"][6] < 1e-25
    # with noise the two agree closely from there on (the black and green lines of Fig. 3)
    C, Cm, ref, *_ = make_hand(0.01)
    cu = error_curves(C, Cm, ref)
    np.testing.assert_allclose(cu["extended"][6:], cu["recomputed"][6:], rtol=0.15, atol=1e-20)


def test_extended_does_not_reach_recomputed_in_general() -> None:
    # grasps vary little, along x₀ only; manipulations vary a lot along x₁ and x₂: the best
    # two-synergy basis is (x₁, x₂), but the extended one must keep x₀
    rng = np.random.default_rng(1)
    d = 4
    C = np.zeros((10, d))
    C[:, 0] = 0.1 * rng.normal(size=10)
    Cm = np.zeros((20, d))
    Cm[:, 1:3] = rng.normal(size=(20, 2)) * [3.0, 2.0]
    ref = np.zeros(20, dtype=int)
    cu = error_curves(C, Cm, ref, n_grasp=1, max_synergies=4)
    assert cu["extended"][1] > 10 * cu["recomputed"][1]
    assert cu["extended"][2] == pytest.approx(cu["recomputed"][2], abs=1e-12)


def test_eq9_curve_is_never_below_the_projection() -> None:
    C, Cm, ref, *_ = make_hand(0.01, leak=0.0)
    cu = error_curves(C, Cm, ref)
    assert np.all(cu["eq9"] >= cu["extended"] - 1e-12)
    np.testing.assert_allclose(cu["eq9"][:7], cu["extended"][:7], rtol=0.05)
    # displacements with a part along the grasp synergies: eq. 9 drops it
    C, Cm, ref, *_ = make_hand(0.01, leak=0.3)
    cu = error_curves(C, Cm, ref)
    assert np.all(cu["eq9"] >= cu["extended"] - 1e-12)
    assert cu["eq9"][6] > 10 * cu["extended"][6]


def test_max_synergies_and_few_grasps() -> None:
    C, Cm, ref, *_ = make_hand()
    full = error_curves(C, Cm, ref)
    cut = error_curves(C, Cm, ref, max_synergies=5)
    for k, v in cut.items():
        assert v.shape == (5,)
        np.testing.assert_allclose(v, full[k][:5], rtol=1e-12, atol=1e-15)
    C, Cm, ref, *_ = make_hand(n_grasps=8)  # fewer grasps than joints: 8 grasp synergies
    assert error_curves(C, Cm, ref)["extended"].shape == (8,)
    with pytest.raises(DataError, match=r"expected 1 <= max_synergies <= 8 \(joints 15, grasps 8\), got 9"):
        error_curves(C, Cm, ref, max_synergies=9)


# ---- bad input ---------------------------------------------------------------------------------


def _bad(case):
    C, Cm, ref, *_ = make_hand()
    kw: dict = {}
    if case == "grasps_1d":
        C = C[0]
    elif case == "one_grasp":
        C, Cm, ref = C[:1], Cm[:5], ref[:5]
    elif case == "joints":
        Cm = Cm[:, :14]
    elif case == "nan_grasp":
        C = C.copy()
        C[3, 4] = np.nan
    elif case == "inf_manip":
        Cm = Cm.copy()
        Cm[0, 0] = np.inf
    elif case == "ref_len":
        ref = ref[:-1]
    elif case == "ref_float":
        ref = ref.astype(float)
    elif case == "ref_high":
        ref = ref.copy()
        ref[2] = 36
    elif case == "ref_neg":
        ref = ref.copy()
        ref[2] = -1
    elif case == "n_grasp":
        kw = {"n_grasp": 16}
    elif case == "n_grasp_0":
        kw = {"n_grasp": 0}
    elif case == "n_manip":
        kw = {"n_manip": 13}
    elif case == "no_manip":
        Cm, ref = Cm[:0], ref[:0]
    elif case == "same":
        C = np.ones_like(C)
    return C, Cm, ref, kw


@pytest.mark.parametrize("case, message", [
    ("grasps_1d", r"expected grasps of shape \(n_grasps, n_joints\), got \(15,\)"),
    ("one_grasp", r"expected at least 2 rows of grasps, got 1"),
    ("joints", r"expected manipulations of shape \(n_manipulations, 15\), got \(30, 14\)"),
    ("nan_grasp", r"expected finite grasps, got 1 NaN or infinite values"),
    ("inf_manip", r"expected finite manipulations, got 1 NaN or infinite values"),
    ("ref_len", r"expected reference of shape \(30,\), got \(29,\)"),
    ("ref_float", r"expected integer reference indices, got dtype float64"),
    ("ref_high", r"expected reference indices in \[0, 36\), got 36"),
    ("ref_neg", r"expected reference indices in \[0, 36\), got -1"),
    ("n_grasp", r"expected 1 <= n_grasp <= 15 \(joints 15, grasps 36\), got 16"),
    ("n_grasp_0", r"expected 1 <= n_grasp <= 15 \(joints 15, grasps 36\), got 0"),
    ("n_manip", r"expected 0 <= n_manip <= 12 \(joints 15 minus n_grasp 3\), got 13"),
    ("no_manip", r"expected at least 1 rows of manipulations, got 0"),
    ("same", r"expected grasps that differ, got identical postures"),
])
def test_bad_input(case, message) -> None:
    C, Cm, ref, kw = _bad(case)
    with pytest.raises(DataError, match=message):
        fit_manipulation_synergies(C, Cm, ref, **kw)
    if case != "n_manip":
        with pytest.raises(DataError, match=message):
            error_curves(C, Cm, ref, n_grasp=kw.get("n_grasp", 3))


def test_zero_residual_is_an_error() -> None:
    # noise-free grasps and displacements inside span(Ê): nothing is left for Ŵ
    C, Cm, ref, L, *_ = make_hand(0.0)
    Cm = C[ref] + np.random.default_rng(2).normal(size=(30, 3)) @ L.T
    with pytest.raises(DataError, match="expected configurations outside the grasp synergy subspace"):
        fit_manipulation_synergies(C, Cm, ref)


def test_bad_input_to_the_fitted_model() -> None:
    C, Cm, ref, *_ = make_hand()
    m = fit_manipulation_synergies(C, Cm, ref)
    with pytest.raises(DataError, match=r"expected postures of shape \(n_postures, 15\), got \(4, 14\)"):
        m.alpha(C[:4, :14])
    msg = r"expected reference grasps of shape \(5, 15\) or \(15,\), got \(4, 15\)"
    with pytest.raises(DataError, match=msg):
        m.beta(Cm[:5], C[:4])
    with pytest.raises(DataError, match=r"expected finite configurations, got 1 NaN"):
        m.beta(np.where(np.arange(15) == 3, np.nan, 0.0), C[0])
    with pytest.raises(DataError, match=r"expected 0 <= k <= 7 synergies, got 8"):
        m.project(Cm, 8)
    with pytest.raises(DataError, match=r"expected W of shape \(15, k\), got \(14, 4\)"):
        ManipulationSynergies(mean=m.mean, E=m.E, W=m.W[:14], grasp_variance_ratio=m.grasp_variance_ratio,
                              manip_variance_ratio=m.manip_variance_ratio)
