"""The block solver (flat (frame, finger) batches) against the whole-hand reference solver."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from synpipe.robots import Coupling, KinematicTree, clik, schunk_svh, ub_hand_iv

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "real"
HAVE_SVH = (REAL / "reference" / "robot_hands" / "schunk_svh" / "schunk_svh_hand_right.urdf").is_file()


def _uncoupled(tree: KinematicTree) -> KinematicTree:
    return tree.with_coupling(Coupling(S=np.eye(tree.n_joints), motor_names=tree.joint_names))


CASES: list[tuple[str, Callable[[], KinematicTree], bool]] = [
    ("ub_hand_iv", ub_hand_iv, True),
    ("ub_hand_iv_uncoupled", lambda: ub_hand_iv(coupled=False), True),
    ("svh_urdf", schunk_svh, HAVE_SVH),
    ("svh_eq1", lambda: schunk_svh(coupling="eq1"), HAVE_SVH),
    ("svh_uncoupled", lambda: _uncoupled(schunk_svh()), HAVE_SVH),
]
KW = {"tol": 1e-6, "max_iter": 100, "initial": None, "warm_start": True, "stride": 64,
      "n_restarts": 6, "n_candidates": 32, "seed": 0}


@pytest.mark.parametrize(("name", "make", "available"), CASES, ids=[c[0] for c in CASES])
def test_block_solver_matches_whole_hand_solver(name: str, make: Callable[[], KinematicTree],
                                                available: bool) -> None:
    if not available:
        pytest.skip("shared/.../robot_hands is absent")
    tree = make()
    rng = np.random.default_rng(7)
    m = rng.uniform(tree.motor_lower, tree.motor_upper, (300, tree.n_motors))
    targets = tree.fk(tree.joints_from_motors(m))
    targets[11, 2] = np.nan  # an invalid block
    dense = clik._solve_fingertips(tree, targets, clik._lm_dense, **KW)
    block = clik._solve_fingertips(tree, targets, clik._lm_blocks, **KW)
    np.testing.assert_array_equal(block.status, dense.status)
    np.testing.assert_array_equal(np.isnan(block.motors), np.isnan(dense.motors))
    ok = dense.converged
    assert ok.mean() >= 0.99
    # the same LM steps on the same (block-diagonal) systems: the same solutions
    np.testing.assert_allclose(block.motors[ok], dense.motors[ok], atol=1e-6)
    np.testing.assert_allclose(block.residual[ok], dense.residual[ok], atol=1e-7)
    assert np.abs(block.iterations - dense.iterations).mean() < 0.5
    np.testing.assert_array_equal(block.at_limit[ok], dense.at_limit[ok])


@pytest.mark.skipif(not HAVE_SVH, reason="shared/.../robot_hands is absent")
def test_weighted_block_solver_matches_whole_hand_solver() -> None:
    """Tip weights in the coupled SVH block: the two solvers agree, and where the block's tips
    cannot all be reached the heavy tip is reached closer than with equal weights."""
    tree = schunk_svh()
    rng = np.random.default_rng(3)
    m = rng.uniform(tree.motor_lower, tree.motor_upper, (200, tree.n_motors))
    targets = tree.fk(tree.joints_from_motors(m)) + rng.normal(0.0, 0.004, (200, tree.n_tips, 3))
    w = np.array([1.0, 4.0, 1.0, 0.25, 0.25])  # tips thumb, index, middle, ring, little
    kw = {**KW, "tol": 1e-4}
    dense = clik._solve_fingertips(tree, targets, clik._lm_dense, weights=w, **kw)
    block = clik._solve_fingertips(tree, targets, clik._lm_blocks, weights=w, **kw)
    np.testing.assert_allclose(block.residual, dense.residual, atol=1e-6)
    equal = clik._solve_fingertips(tree, targets, clik._lm_blocks, **kw)
    index = tree.tip_index("index")
    assert np.median(block.residual[:, index]) < 0.8 * np.median(equal.residual[:, index])


def test_group_kinematics_match_the_tree() -> None:
    tree = ub_hand_iv()
    rng = np.random.default_rng(8)
    m = rng.uniform(tree.motor_lower, tree.motor_upper, (64, tree.n_motors))
    q = tree.joints_from_motors(m)
    poses, jac = tree.fk_and_jacobian(q)
    jm = jac @ tree.S
    for grp in clik._groups(tree):
        for small in (False, True):
            n = 64 if not small else 8
            flat_m = m[:n, grp.motors].transpose(1, 0, 2).reshape(-1, grp.K)
            blk = np.repeat(np.arange(grp.G), n)
            x = np.zeros((grp.T, flat_m.shape[0], 3))
            e, sq, J = clik._group_eval(grp, flat_m, blk, x)
            p = -e.reshape(grp.T, grp.G, n, 3)
            want_p = poses[:n][:, grp.tips][..., :3, 3].transpose(2, 1, 0, 3)
            np.testing.assert_allclose(p, want_p, atol=1e-12)
            want_j = np.stack([jm[:n, grp.tips[g]][:, :, :, grp.motors[g]] for g in range(grp.G)])
            np.testing.assert_allclose(J.reshape(grp.T, grp.G, n, 3, grp.K),
                                       want_j.transpose(2, 0, 1, 3, 4), atol=1e-12)


def test_spd_solve_matches_lapack() -> None:
    rng = np.random.default_rng(9)
    for k in (1, 2, 3, 4, 5):
        B = rng.normal(size=(100, k, k))
        A = B @ np.swapaxes(B, 1, 2) + 1e-3 * np.eye(k)
        g = rng.normal(size=(100, k))
        got = clik._spd_solve(np.ascontiguousarray(A.transpose(1, 2, 0)), g.T.copy()).T
        np.testing.assert_allclose(got, np.linalg.solve(A, g[:, :, None])[:, :, 0], rtol=1e-6, atol=1e-8)
