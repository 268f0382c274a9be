r"""The Ferrari–Canny grasp quality ε (pure).

Ferrari & Canny (1992), "Planning optimal grasps", ICRA, the metric seed 002 (section IV-B,
Fig. 4) scores its simulated grasps with.  Each contact ``i`` at ``p_i`` with inward unit normal
``n_i`` (the direction the hand pushes the object) and Coulomb friction ``mu_i`` can apply any
force in its friction cone; the cone is linearised by ``m`` edges

.. math::  f_{ij} = n_i + \mu_i (\cos\phi_j\, t_i + \sin\phi_j\, b_i), \quad \phi_j = 2\pi j / m,

each scaled to unit length (a unit normal force per contact: the L1 variant, the sum of the
contact forces is bounded).  The primitive wrenches are ``w_ij = (f_ij, (p_i - c) x f_ij / L)``:
torques about the object's centre ``c``, divided by a characteristic length ``L`` (the object's
largest radius) so that forces and torques are in the same unit and ε does not depend on the
object's size.  ε is the radius of the largest ball centred at the origin of wrench space inside
the convex hull of all ``w_ij``: the smallest disturbance wrench, in any direction, the grasp can
resist with unit total contact force.  ``ε = 0`` when the origin is not strictly inside (the
grasp cannot resist some wrench at all: fewer than 7 independent wrenches, all contacts on one
side, ...).

Two formulations, checked against each other by the tests:

- :func:`epsilon_from_wrenches`: the hull's facets from qhull (``scipy.spatial.ConvexHull``), ε =
  the smallest facet offset ``-b / |a|`` (qhull's facets are ``a·x + b <= 0`` with unit ``a``).
  Where a direction puts every wrench clearly on one side of the origin (found by a few steps of
  Gilbert's nearest-point iteration, :func:`_clearly_outside`), the origin is outside, ε = 0, and
  qhull is not called: the same 0.0 qhull would give, at a fraction of its cost (a grasp whose
  contacts all push one way is the common failure).
- :func:`epsilon_lp`: no facet offsets: for each facet normal ``u`` a linear program finds how far
  the ray ``t u`` from the origin stays inside the hull (``max t`` s.t. ``t u = W^T λ``,
  ``λ >= 0``, ``Σ λ = 1``), and ε is the smallest of those distances; the origin's membership is
  its own LP (``0 = W^T λ`` with every ``λ_i >= δ``, strictly inside).  The ray along a facet's
  normal meets that facet's plane at the facet's offset and never earlier than the nearest
  plane, so the minimum over facets is ε exactly.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, QhullError

__all__ = ["contact_wrenches", "epsilon_from_wrenches", "epsilon_lp", "epsilon_quality"]

#: Friction-cone edges per contact (the linearisation most grasp planners use; GraspIt uses 8).
DEFAULT_CONE_EDGES = 8
# the wrench set spans fewer than 6 dimensions when its singular values fall below this, relative
# to the largest: such a hull is flat, the origin is on its boundary at best, ε = 0
_RANK_TOL = 1e-9
# the origin is certified outside the hull (ε = 0 without qhull) when every wrench lies beyond a
# plane through it by this much, relative to the largest wrench coordinate: far above qhull's
# rounding, so its facets would put the origin outside too
_OUTSIDE_TOL = 1e-6
_OUTSIDE_ITERATIONS = 64


def _tangents(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors orthogonal to each unit normal and to each other, shape (k, 3) each."""
    helper = np.where(np.abs(n[:, [0]]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t = np.cross(n, helper)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return t, np.cross(n, t)


def contact_wrenches(points: ArrayLike, normals: ArrayLike, friction: ArrayLike | float, *,
                     center: ArrayLike, length: float, n_edges: int = DEFAULT_CONE_EDGES) -> np.ndarray:
    """The primitive wrenches of frictional point contacts, linearised cones.

    Parameters
    ----------
    points : ndarray, shape (n_contacts, 3)
        Contact positions, m.
    normals : ndarray, shape (n_contacts, 3)
        Inward contact normals (the direction the hand pushes the object); normalised here.
    friction : float or ndarray, shape (n_contacts,)
        Coulomb friction coefficient of each contact, ``>= 0``.
    center : ndarray, shape (3,)
        The point torques are taken about (the object's centre of mass).
    length : float
        The characteristic length torques are divided by, m, ``> 0``.
    n_edges : int
        Edges of each linearised friction cone, ``>= 3``.

    Returns
    -------
    wrenches : ndarray, shape (n_contacts * n_edges, 6)
        Force (unit length) and scaled torque of each cone edge.
    """
    p = np.atleast_2d(np.asarray(points, dtype=np.float64))
    n = np.atleast_2d(np.asarray(normals, dtype=np.float64))
    if p.shape != n.shape or p.shape[1:] != (3,):
        raise ValueError(f"expected points and normals of shape (n_contacts, 3), got {p.shape} and {n.shape}")
    mu = np.broadcast_to(np.asarray(friction, dtype=np.float64), (p.shape[0],))
    if not (np.all(np.isfinite(mu)) and np.all(mu >= 0)):
        raise ValueError(f"expected friction coefficients >= 0, got {mu}")
    if not (np.isfinite(length) and length > 0):
        raise ValueError(f"expected a positive characteristic length, got {length!r}")
    if n_edges < 3:
        raise ValueError(f"expected at least 3 friction-cone edges, got {n_edges}")
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    if np.any(norm < 1e-12):
        raise ValueError("expected non-zero contact normals")
    n = n / norm
    t, b = _tangents(n)
    phi = 2.0 * np.pi * np.arange(n_edges) / n_edges
    f = n[:, None, :] + mu[:, None, None] * (np.cos(phi)[None, :, None] * t[:, None, :]
                                             + np.sin(phi)[None, :, None] * b[:, None, :])
    f /= np.linalg.norm(f, axis=2, keepdims=True)
    r = p - np.asarray(center, dtype=np.float64)
    tau = np.cross(r[:, None, :], f) / length
    return np.concatenate([f, tau], axis=2).reshape(-1, 6)


def _full_rank(w: np.ndarray) -> bool:
    if w.shape[0] < w.shape[1] + 1:
        return False
    s = np.linalg.svd(w - w.mean(axis=0), compute_uv=False)
    return bool(s[-1] > _RANK_TOL * max(s[0], 1e-300))


def _clearly_outside(w: np.ndarray) -> bool:
    """True when a direction ``u`` puts every wrench at ``w_i · u > _OUTSIDE_TOL · max|w|``: the
    origin is then outside the hull (ε = 0) and qhull, the dearest part of ε, is not needed.

    The direction is searched by Gilbert's (1966) Frank–Wolfe iteration towards the hull's point
    nearest the origin, a few matrix-vector products; ``False`` (not certified, qhull decides)
    when the origin is inside, on the boundary, or the iterations run out.
    """
    tol = _OUTSIDE_TOL * float(np.abs(w).max())
    x = w[int(np.argmin(np.einsum("ij,ij->i", w, w)))].copy()
    for _ in range(_OUTSIDE_ITERATIONS):
        s = w @ x
        i = int(np.argmin(s))
        norm = float(np.sqrt(x @ x))
        if norm <= tol:
            return False  # the nearest point is (nearly) the origin: inside or on the boundary
        if s[i] > tol * norm:
            return True
        d = x - w[i]
        dd = float(d @ d)
        if dd == 0.0:
            return False
        x -= min(max(float(x @ d) / dd, 0.0), 1.0) * d
    return False


def _hull(w: np.ndarray) -> ConvexHull | None:
    if not _full_rank(w):
        return None
    try:
        return ConvexHull(w)
    except QhullError:  # degenerate beyond the rank test (qhull's own precision)
        return None


def epsilon_from_wrenches(wrenches: ArrayLike) -> float:
    """ε of a wrench set: the largest origin-centred ball in its convex hull (qhull facets).

    Parameters
    ----------
    wrenches : ndarray, shape (n_wrenches, 6)

    Returns
    -------
    float
        The ball's radius, ``0.0`` when the origin is not strictly inside the hull.
    """
    w = np.asarray(wrenches, dtype=np.float64)
    if w.ndim == 2 and len(w) and _clearly_outside(w):
        return 0.0
    hull = _hull(w)
    if hull is None:
        return 0.0
    offsets = -hull.equations[:, -1]  # unit normals: the origin's distance to each facet plane
    return float(max(offsets.min(), 0.0))


def _origin_strictly_inside(w: np.ndarray, delta: float) -> bool:
    """The LP ``0 = W^T λ``, ``Σ λ = 1``, ``λ_i >= delta``: feasible iff the origin is a strictly
    positive combination of every wrench (inside the hull's relative interior)."""
    k = w.shape[0]
    res = linprog(np.zeros(k), A_eq=np.vstack([w.T, np.ones((1, k))]),
                  b_eq=np.r_[np.zeros(w.shape[1]), 1.0], bounds=[(delta, None)] * k, method="highs")
    return bool(res.status == 0)


def _ray_exit(w: np.ndarray, u: np.ndarray) -> float:
    """``max t`` such that ``t u`` is in the hull of ``w``: an LP over convex weights."""
    k = w.shape[0]
    c = np.r_[np.zeros(k), -1.0]  # variables (λ, t); maximise t
    a_eq = np.vstack([np.hstack([w.T, -u[:, None]]), np.r_[np.ones(k), 0.0][None, :]])
    res = linprog(c, A_eq=a_eq, b_eq=np.r_[np.zeros(w.shape[1]), 1.0],
                  bounds=[(0, None)] * k + [(0, None)], method="highs")
    if res.status != 0:
        return 0.0
    return float(res.x[-1])


def epsilon_lp(wrenches: ArrayLike) -> float:
    """ε by linear programs: the shortest ray exit along the hull's facet directions (see the
    module docstring); the second formulation :func:`epsilon_from_wrenches` is checked against.

    Parameters
    ----------
    wrenches : ndarray, shape (n_wrenches, 6)

    Returns
    -------
    float
    """
    w = np.asarray(wrenches, dtype=np.float64)
    hull = _hull(w)
    if hull is None or not _origin_strictly_inside(w, 1e-12 / max(w.shape[0], 1)):
        return 0.0
    normals = hull.equations[:, :-1]
    return float(min(_ray_exit(w, u) for u in np.unique(np.round(normals, 12), axis=0)))


def epsilon_quality(points: ArrayLike, normals: ArrayLike, friction: ArrayLike | float, *,
                    center: ArrayLike, length: float, n_edges: int = DEFAULT_CONE_EDGES) -> float:
    """ε of a set of frictional point contacts (:func:`contact_wrenches`, then the hull).

    Returns ``0.0`` for no contacts.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.size == 0:
        return 0.0
    return epsilon_from_wrenches(contact_wrenches(p, normals, friction, center=center, length=length,
                                                  n_edges=n_edges))
