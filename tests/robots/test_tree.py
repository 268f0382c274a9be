"""KinematicTree: FK against an independent transform product, Jacobians, scaling, errors."""

from __future__ import annotations

import numpy as np
import pytest

from synpipe.robots import (
    Coupling,
    DHChain,
    DHLink,
    KinematicTree,
    OriginJoint,
    RobotModelError,
    Tip,
    coupling_from_mimic,
    tree_from_dh,
    tree_from_joint_origins,
    ub_hand_iv,
)


def random_dh_chains(rng: np.random.Generator, n_chains: int = 3, n_links: int = 4) -> list[DHChain]:
    chains = []
    for c in range(n_chains):
        links = tuple(DHLink(d=rng.uniform(-0.05, 0.05), theta_offset=rng.uniform(-np.pi, np.pi),
                             a=rng.uniform(-0.05, 0.05), alpha=rng.uniform(-np.pi, np.pi),
                             lower=-2.0, upper=2.0) for _ in range(n_links))
        base = np.eye(4)
        base[:3, 3] = rng.uniform(-0.1, 0.1, 3)
        chains.append(DHChain(name=f"c{c}", links=links, base=base))
    return chains


def dh_matrix(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """The textbook standard DH link matrix, written out element by element."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct],
                     [st, ct * ca, -ct * sa, a * st],
                     [0.0, sa, ca, d],
                     [0.0, 0.0, 0.0, 1.0]])


def reference_dh_fk(chains: list[DHChain], q: np.ndarray) -> np.ndarray:
    """Per-frame, per-joint loop: the independent reference."""
    out = np.zeros((q.shape[0], len(chains), 3))
    for f in range(q.shape[0]):
        k = 0
        for c, chain in enumerate(chains):
            T = np.array(chain.base)
            for link in chain.links:
                T = T @ dh_matrix(q[f, k] + link.theta_offset, link.d, link.a, link.alpha)
                k += 1
            out[f, c] = (T @ chain.tip)[:3, 3]
    return out


def assert_jacobian_close(tree: KinematicTree, q: np.ndarray, *, angular: bool = False,
                          atol: float = 1e-7) -> None:
    """Central finite differences of the tip positions (and orientations) against the Jacobian."""
    J = tree.jacobian(q, angular=angular)
    h = 1e-6
    for j in range(tree.n_joints):
        dq = np.zeros_like(q)
        dq[:, j] = h
        Tp, Tm = tree.fk_poses(q + dq), tree.fk_poses(q - dq)
        num = (Tp[..., :3, 3] - Tm[..., :3, 3]) / (2 * h)
        np.testing.assert_allclose(J[:, :, :3, j], num, atol=atol)
        if angular:
            dR = (Tp[..., :3, :3] - Tm[..., :3, :3]) / (2 * h)
            W = dR @ np.swapaxes(Tp[..., :3, :3] + Tm[..., :3, :3], -1, -2) / 2
            w = np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], axis=-1)
            np.testing.assert_allclose(J[:, :, 3:, j], w, atol=atol)


def test_dh_fk_matches_independent_product() -> None:
    rng = np.random.default_rng(1)
    chains = random_dh_chains(rng)
    tree = tree_from_dh(chains)
    q = rng.uniform(-2, 2, (50, tree.n_joints))
    np.testing.assert_allclose(tree.fk(q), reference_dh_fk(chains, q), atol=1e-13)
    assert tree.fk_poses(q).shape == (50, 3, 4, 4)
    assert tree.joint_frames(q).shape == (50, 12, 4, 4)


def test_ub_hand_fk_matches_table1_product() -> None:
    # seed 003, Table 1, index finger, typed again here (mm, deg) for an independent check
    rows = [(-2.91, 0.0, 18.0, 90.0), (0.0, -20.0, 38.0, 0.0), (0.0, 0.0, 28.0, 0.0),
            (0.0, 0.0, 28.5, 0.0)]
    tree = ub_hand_iv(coupled=False, bases="identity")
    rng = np.random.default_rng(2)
    q = rng.uniform(-1, 1, (20, tree.n_joints))
    i0 = tree.joint_names.index("index_1")
    # the assumed anthropomorphic bases only move each long finger's base on the palm
    placed = ub_hand_iv(coupled=False)
    k = placed.chain_names.index("index")
    np.testing.assert_allclose(placed.fk(q)[:, placed.tip_index("index")],
                               tree.fk(q)[:, tree.tip_index("index")] + placed.bases[k, :3, 3], atol=1e-14)
    np.testing.assert_allclose(placed.bases[:, :3, :3], np.tile(np.eye(3), (5, 1, 1)))
    for f in range(q.shape[0]):
        T = np.eye(4)
        for k, (d, th, a, al) in enumerate(rows):
            T = T @ dh_matrix(q[f, i0 + k] + np.deg2rad(th), d * 1e-3, a * 1e-3, np.deg2rad(al))
        np.testing.assert_allclose(tree.fk(q[f])[0, tree.tip_index("index")], T[:3, 3], atol=1e-14)


def urdf_matrix(xyz: tuple[float, ...], rpy: tuple[float, ...]) -> np.ndarray:
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = Rz @ Ry @ Rx
    T[:3, 3] = xyz
    return T


def axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation about a unit axis via the matrix exponential of its skew matrix."""
    from scipy.linalg import expm

    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    T = np.eye(4)
    T[:3, :3] = expm(K * angle)
    return T


def random_origin_tree(rng: np.random.Generator) -> tuple[list[OriginJoint], list[Tip]]:
    joints = []
    for c in range(2):
        parent = None
        for k in range(3):
            name = f"c{c}j{k}"
            joints.append(OriginJoint(name, parent, f"c{c}", tuple(rng.uniform(-0.05, 0.05, 3)),
                                      tuple(rng.uniform(-np.pi, np.pi, 3)),
                                      tuple(rng.normal(size=3)), -2.0, 2.0))
            parent = name
    # a branch: a third chain that hangs off c0j0
    joints.append(OriginJoint("b0", "c0j0", "branch", (0.01, 0.02, 0.0), (0.1, 0.2, 0.3),
                              (0.0, 1.0, 0.0), -1.0, 1.0))
    tips = [Tip("t0", "c0j2", (0.02, 0.0, 0.0)), Tip("t1", "c1j2", (0.0, 0.01, 0.0), (0.1, 0, 0)),
            Tip("t2", "b0", (0.0, 0.0, 0.03))]
    return joints, tips


def test_origin_fk_matches_independent_product() -> None:
    rng = np.random.default_rng(3)
    joints, tips = random_origin_tree(rng)
    base1 = urdf_matrix((0.1, 0.0, 0.0), (0.0, 0.0, 0.5))
    tree = tree_from_joint_origins(joints, tips, bases={"c1": base1})
    q = rng.uniform(-2, 2, (10, tree.n_joints))
    names = [j.name for j in joints]
    for f in range(q.shape[0]):
        frames: dict[str, np.ndarray] = {}
        for k, j in enumerate(joints):
            parent = frames[j.parent] if j.parent else (base1 if j.chain == "c1" else np.eye(4))
            frames[j.name] = parent @ urdf_matrix(j.xyz, j.rpy) @ axis_angle_matrix(
                np.asarray(j.axis), q[f, names.index(j.name)])
            assert k == names.index(j.name)
        for t, tip in enumerate(tips):
            ref = frames[tip.parent] @ urdf_matrix(tip.xyz, tip.rpy)
            np.testing.assert_allclose(tree.fk_poses(q[f])[0, t], ref, atol=1e-13)


def test_jacobian_matches_finite_differences() -> None:
    rng = np.random.default_rng(4)
    joints, tips = random_origin_tree(rng)
    for tree in (tree_from_dh(random_dh_chains(rng)), tree_from_joint_origins(joints, tips),
                 ub_hand_iv(coupled=False)):
        q = rng.uniform(-1.5, 1.5, (5, tree.n_joints))
        assert_jacobian_close(tree, q, angular=True)
        # entries of joints that do not move a tip are exactly zero
        J = tree.jacobian(q)
        mask = np.broadcast_to(~tree.tip_ancestors[None, :, None, :], J.shape)
        assert np.all(J[mask] == 0.0)


def test_motor_jacobian_is_joint_jacobian_times_coupling() -> None:
    tree = ub_hand_iv()
    rng = np.random.default_rng(5)
    m = rng.uniform(tree.motor_lower, tree.motor_upper, (4, tree.n_motors))
    Jm = tree.motor_jacobian(m)
    np.testing.assert_allclose(Jm, tree.jacobian(tree.joints_from_motors(m)) @ tree.S)
    h = 1e-6
    for k in range(tree.n_motors):
        dm = np.zeros_like(m)
        dm[:, k] = h
        num = (tree.fk(tree.joints_from_motors(m + dm)) - tree.fk(tree.joints_from_motors(m - dm))) / (2 * h)
        np.testing.assert_allclose(Jm[..., k], num, atol=1e-8)


def test_coupling_round_trip_in_motor_space() -> None:
    tree = ub_hand_iv()
    rng = np.random.default_rng(6)
    m = rng.uniform(tree.motor_lower, tree.motor_upper, (100, tree.n_motors))
    q = tree.joints_from_motors(m)
    np.testing.assert_allclose(tree.motors_from_joints(q), m, atol=1e-12)
    assert np.all(tree.coupling_residual(q) < 1e-12)
    q_bad = q.copy()
    q_bad[:, 3] += 0.1  # distal no longer follows medial
    assert np.all(tree.coupling_residual(q_bad) > 0.05)


def test_mimic_coupling() -> None:
    cp = coupling_from_mimic(["a", "b", "c", "d"], ["a", "c"], {"b": ("a", 2.0, 0.1)})
    np.testing.assert_allclose(cp.S, [[1, 0], [2, 0], [0, 1], [0, 0]])
    np.testing.assert_allclose(cp.q0, [0, 0.1, 0, 0])
    with pytest.raises(RobotModelError, match="expected its master among the actuated"):
        coupling_from_mimic(["a", "b"], ["a"], {"b": ("z", 1.0, 0.0)})


def test_motor_limits_follow_joint_limits() -> None:
    tree = tree_from_dh([DHChain("f", (DHLink(0, 0, 0.01, 0, 0.0, 1.0), DHLink(0, 0, 0.01, 0, 0.0, 0.5)))])
    coupled = tree.with_coupling(Coupling(S=np.array([[1.0], [0.25]])))
    np.testing.assert_allclose([coupled.motor_lower[0], coupled.motor_upper[0]], [0.0, 1.0])
    coupled = tree.with_coupling(Coupling(S=np.array([[1.0], [1.0]])))
    np.testing.assert_allclose(coupled.motor_upper, [0.5])
    with pytest.raises(RobotModelError, match="no feasible range"):
        tree.with_coupling(Coupling(S=np.array([[1.0], [1.0]]), q0=np.array([0.0, 2.0])))


def test_scaling_multiplies_dh_lengths() -> None:
    rng = np.random.default_rng(7)
    chains = random_dh_chains(rng)
    tree = tree_from_dh(chains)
    q = rng.uniform(-2, 2, (5, tree.n_joints))
    scaled = tree.scaled({"c1": 1.3})
    ref = [chains[0], DHChain("c1", tuple(DHLink(lk.d * 1.3, lk.theta_offset, lk.a * 1.3, lk.alpha)
                                          for lk in chains[1].links), chains[1].base), chains[2]]
    np.testing.assert_allclose(scaled.fk(q), reference_dh_fk(ref, q), atol=1e-13)
    np.testing.assert_allclose(tree.scaled(1.0).fk(q), tree.fk(q))


@pytest.mark.parametrize("factor", [0.0, -1.0, np.nan, np.inf])
def test_bad_scale_is_an_error(factor: float) -> None:
    tree = ub_hand_iv()
    with pytest.raises(RobotModelError, match="expected a finite scale factor > 0 for chain 'thumb'"):
        tree.scaled(factor)
    with pytest.raises(RobotModelError, match="expected a finite scale factor > 0 for chain 'ring'"):
        tree.scaled({"ring": factor})


def test_unknown_scale_chain_is_an_error() -> None:
    with pytest.raises(RobotModelError, match="unknown \\['pinky'\\]"):
        ub_hand_iv().scaled({"pinky": 1.1})


def test_coupling_of_wrong_shape_is_an_error() -> None:
    tree = ub_hand_iv(coupled=False)
    shape_msg = r"expected a coupling matrix S of shape \(n_joints=20, n_motors\), got \(19, 15\)"
    with pytest.raises(RobotModelError, match=shape_msg):
        tree.with_coupling(Coupling(S=np.zeros((19, 15))))
    with pytest.raises(RobotModelError, match=r"expected q0 of shape \(20,\), got \(3,\)"):
        tree.with_coupling(Coupling(S=np.eye(20), q0=np.zeros(3)))
    with pytest.raises(RobotModelError, match="expected 20 motor names"):
        tree.with_coupling(Coupling(S=np.eye(20), motor_names=("a",)))
    with pytest.raises(RobotModelError, match=r"expected motor_lower of shape \(20,\)"):
        tree.with_coupling(Coupling(S=np.eye(20), motor_lower=np.zeros(3)))


def test_bad_inputs_are_errors() -> None:
    tree = ub_hand_iv()
    with pytest.raises(RobotModelError, match=r"expected joint values q of shape \(n_frames, n_joints=20\), "
                                              r"got \(3, 15\)"):
        tree.fk(np.zeros((3, 15)))
    with pytest.raises(RobotModelError, match=r"expected motor values m of shape \(n_frames, n_motors=15\)"):
        tree.joints_from_motors(np.zeros((3, 20)))
    with pytest.raises(RobotModelError, match="expected a tip in"):
        tree.tip_index("pinky")


def test_bad_models_are_errors() -> None:
    link = DHLink(0.0, 0.0, 0.01, 0.0)
    with pytest.raises(RobotModelError, match="chain 'f' has no links"):
        tree_from_dh([DHChain("f", ())])
    with pytest.raises(RobotModelError, match="expected finite d, theta, a, alpha"):
        tree_from_dh([DHChain("f", (DHLink(np.nan, 0.0, 0.0, 0.0),))])
    with pytest.raises(RobotModelError, match="expected lower <= upper for 'f_1'"):
        tree_from_dh([DHChain("f", (DHLink(0.0, 0.0, 0.01, 0.0, 1.0, -1.0),))])
    with pytest.raises(RobotModelError, match="expected at least one DH chain"):
        tree_from_dh([])
    with pytest.raises(RobotModelError, match="joint names must be unique"):
        tree_from_dh([DHChain("f", (link,)), DHChain("f", (link,))])
    with pytest.raises(RobotModelError, match="expected its parent among the joints listed before it"):
        tree_from_joint_origins([OriginJoint("a", "b", "c", (0, 0, 0), (0, 0, 0), (0, 0, 1))], [])
    with pytest.raises(RobotModelError, match="expected a non-zero axis"):
        tree_from_joint_origins([OriginJoint("a", None, "c", (0, 0, 0), (0, 0, 0), (0, 0, 0))], [])
    with pytest.raises(RobotModelError, match="expected a parent joint in"):
        tree_from_joint_origins([OriginJoint("a", None, "c", (0, 0, 0), (0, 0, 0), (0, 0, 1))],
                                [Tip("t", "zz")])
    with pytest.raises(RobotModelError, match="bases given for unknown chains"):
        tree_from_joint_origins([OriginJoint("a", None, "c", (0, 0, 0), (0, 0, 0), (0, 0, 1))],
                                [Tip("t", "a")], bases={"x": np.eye(4)})


def test_arrays_are_read_only() -> None:
    tree = ub_hand_iv()
    with pytest.raises(ValueError):
        tree.S[0, 0] = 2.0


def test_fk_is_vectorised_over_frames_consistently() -> None:
    tree = ub_hand_iv()
    rng = np.random.default_rng(8)
    q = rng.uniform(-1, 1, (7, tree.n_joints))
    batched = tree.fk(q)
    for f in range(7):
        np.testing.assert_allclose(tree.fk(q[f])[0], batched[f], atol=1e-15)


def test_fk_matches_roboticstoolbox_dhrobot() -> None:
    rtb = pytest.importorskip("roboticstoolbox", reason="roboticstoolbox-python is an optional test extra")
    rng = np.random.default_rng(9)
    for chain in [*random_dh_chains(rng), *[DHChain(c.name, c.links) for c in random_dh_chains(rng)]]:
        tree = tree_from_dh([chain])
        robot = rtb.DHRobot([rtb.RevoluteDH(d=lk.d, a=lk.a, alpha=lk.alpha, offset=lk.theta_offset)
                             for lk in chain.links], base=chain.base)
        q = rng.uniform(-2, 2, (20, tree.n_joints))
        ours = tree.fk_poses(q)[:, 0]
        for f in range(q.shape[0]):
            np.testing.assert_allclose(ours[f], np.asarray(robot.fkine(q[f]).A), atol=1e-9)
