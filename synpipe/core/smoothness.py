"""Latent smoothness of a synergy space, in numpy (seed 000, V-A, after Dimou et al.; seed 001).

The measures take a plain decoder-mean callable ``decode(z: ndarray (n, d)) -> ndarray (n, D)``
so that PCA, VAE and GP-LVM synergy spaces are measured the same way
(:func:`synpipe.core.riemann.mean_decoder` turns a torch decoder into one).  They need no
torch: a PCA evaluation imports only numpy (torch costs 1.7 s of CPU per process).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Literal

import numpy as np

from synpipe.errors import DataError

Decode = Callable[[np.ndarray], np.ndarray]
"""``decode(z (n, d)) -> posture (n, D)``: the decoder mean, in numpy."""


def _bounding_box(Z_train: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    Z = np.asarray(Z_train, dtype=np.float64)
    if Z.ndim != 2 or Z.shape[0] < 1 or Z.shape[1] < 1:
        raise DataError(f"expected latent codes Z_train of shape (n, d) with n, d >= 1, got {Z.shape}")
    if not np.all(np.isfinite(Z)):
        raise DataError("expected finite latent codes Z_train, got NaN or infinity")
    lo, hi = Z.min(axis=0), Z.max(axis=0)
    flat = np.flatnonzero(hi <= lo)
    if flat.size:
        raise DataError(f"expected latent codes spanning a box of positive extent, got zero extent on "
                         f"axis {int(flat[0])}")
    return lo, hi


def _check_batch(batch_size: int) -> None:
    if not isinstance(batch_size, int) or batch_size < 1:
        raise DataError(f"expected batch_size >= 1, got {batch_size}")


def _decode_batched(decode: Decode, coords: Callable[[np.ndarray], np.ndarray], n: int,
                    batch_size: int) -> np.ndarray:
    """Decode points ``coords(idx)`` for idx in range(n), in batches; shape (n, D)."""
    out: np.ndarray | None = None
    for start in range(0, n, batch_size):
        idx = np.arange(start, min(start + batch_size, n))
        z = coords(idx)
        q = np.asarray(decode(z), dtype=np.float64)
        if q.ndim != 2 or q.shape[0] != idx.size:
            raise DataError(f"expected decode to return shape ({idx.size}, D), got {q.shape}")
        if out is None:
            out = np.empty((n, q.shape[1]))
        out[idx] = q
    assert out is not None
    return out


def _distance(dq: np.ndarray, distance: Literal["euclidean", "mse"]) -> np.ndarray:
    if distance == "euclidean":
        return np.sqrt(np.einsum("...k,...k->...", dq, dq))
    return np.mean(dq * dq, axis=-1)


@dataclass
class GridSmoothness:
    """Seed 001's latent smoothness on a Cartesian grid.

    Attributes
    ----------
    S : float
        Mean of ``s`` over the scored vertices.
    V : float
        Variance of ``s`` (population variance, ddof = 0).
    s, v : ndarray, shape (N,)
        Per vertex: mean and variance (ddof = 0) of the distances d_ij to its neighbours.
    axes : list of ndarray
        Grid coordinates along each latent axis (the scored vertices are the interior ones).
    n_neighbours : int
        K: 3^d − 1 (``"full"``) or 2·d (``"axis"``).
    """

    S: float
    V: float
    s: np.ndarray
    v: np.ndarray
    axes: list[np.ndarray]
    n_neighbours: int


def _grid_axes(lo: np.ndarray, hi: np.ndarray, n_per_axis: int | None,
               step: float | None) -> list[np.ndarray]:
    if (n_per_axis is None) == (step is None):
        raise DataError(f"expected exactly one of n_per_axis and step, got n_per_axis={n_per_axis}, "
                         f"step={step}")
    if step is not None:
        if not step > 0:
            raise DataError(f"expected step > 0, got {step}")
        return [l_ + step * np.arange(int(np.floor((h - l_) / step + 1e-9)) + 1)
                for l_, h in zip(lo, hi, strict=True)]
    assert n_per_axis is not None
    if not isinstance(n_per_axis, int) or n_per_axis < 3:
        raise DataError(f"expected n_per_axis >= 3, got {n_per_axis}")
    return [np.linspace(l_, h, n_per_axis) for l_, h in zip(lo, hi, strict=True)]


NEIGHBOURHOODS = ("full", "axis")
"""``"full"``: the 3^d − 1 surrounding vertices (seed 001); ``"axis"``: the 2·d along the axes."""

PAIR_BLOCK = 1 << 22
"""Joint-space differences held at once (vertex-neighbour pairs times D) in :func:`grid_smoothness`."""


def _flat_offsets(shape: tuple[int, ...], neighbourhood: str) -> np.ndarray:
    """The neighbours' offsets in the C-order flattened grid (int64, the centre left out).

    ``"full"`` is built axis by axis (3^d entries, no (3^d, d) table), in the order of
    ``itertools.product((-1, 0, 1), repeat=d)``."""
    d = len(shape)
    strides = [math.prod(shape[k + 1:]) for k in range(d)]
    if neighbourhood == "axis":
        return np.array([-s for s in strides] + list(strides), dtype=np.int64)
    if neighbourhood == "full":
        off = np.zeros(1, dtype=np.int64)
        for st in strides:
            off = (off[:, None] + np.array([-st, 0, st], dtype=np.int64)[None, :]).ravel()
        return np.delete(off, off.size // 2)  # the centre: (0, ..., 0) is the middle entry
    raise DataError(f"expected neighbourhood 'full' or 'axis', got {neighbourhood!r}")


def n_neighbours(d: int, neighbourhood: str) -> int:
    """K: 3^d − 1 (``"full"``) or 2·d (``"axis"``) neighbours of an interior vertex."""
    if neighbourhood not in NEIGHBOURHOODS:
        raise DataError(f"expected neighbourhood 'full' or 'axis', got {neighbourhood!r}")
    return 3**d - 1 if neighbourhood == "full" else 2 * d


def grid_smoothness(decode: Decode, Z_train: np.ndarray, n_per_axis: int | None = 10, *,
                    step: float | None = None, neighbourhood: Literal["full", "axis"] = "full",
                    batch_size: int = 65536, max_vertices: int = 2_000_000,
                    max_pairs: int = 200_000_000) -> GridSmoothness:
    """Latent smoothness S and its variance V (seed 001, Dimou et al. 2021/2023).

    A Cartesian grid fills the bounding box of the training codes ``Z_train`` —
    ``n_per_axis`` vertices per axis (spacing follows each axis' extent) or a
    common spacing ``step`` from the box's lower corner.  For every vertex z_i
    whose whole neighbourhood lies in the grid (the interior vertices; the outer
    layer of the grid only serves as neighbours, so every s_i averages the same
    number of terms, as the seed's Σ_{j=1}^{8}/8 does)

        s_i = (1/K) Σ_j d_ij,  d_ij = ‖D(z_i) − D(z_j)‖₂,  v_i = Var_j(d_ij),

    and S = mean_i s_i, V = Var_i(s_i).  ``neighbourhood="full"`` (default) is the
    seed's: all K = 3^d − 1 surrounding vertices (its 8 for d = 2).  ``"axis"``
    uses the K = 2·d vertices one step along each axis (a cheaper, different
    measure: the diagonal neighbours are farther, so its S is lower).

    Every grid vertex is decoded exactly once (in batches of ``batch_size``); the
    distances are then differences between rows of the decoded grid at fixed
    flat-index shifts (a vertex's neighbour along offset o is the row ``i + o·strides``;
    for an interior vertex no shift leaves the grid), taken in blocks of at most
    :data:`PAIR_BLOCK` numbers, so memory stays at the decoded grid plus one block.
    The work is (interior vertices) × K distances: grids above ``max_vertices``
    vertices or ``max_pairs`` vertex-neighbour pairs are refused (an error naming
    both numbers), never replaced by another neighbourhood.  On an n^d grid the
    full neighbourhood costs (n − 2)^d · (3^d − 1) pairs — 7.9 M at n = 10, d = 5;
    1 024 · 59 048 = 60 M at n = 4, d = 10; above d ≈ 17 even the single interior
    vertex of a 3^d grid needs more than the default 2·10^8.

    Parameters
    ----------
    decode : callable
        ``decode(z (n, d)) -> (n, D)`` decoder mean (PCA, VAE, GP-LVM, ...).
    Z_train : ndarray, shape (n, d)
        Latent codes of the training data.
    n_per_axis, step : int or None, float or None
        Grid resolution; give exactly one.
    neighbourhood : {"full", "axis"}
    batch_size : int
        Points per ``decode`` call.
    max_vertices, max_pairs : int
        Refuse grids with more vertices, or more vertex-neighbour distances, than these.

    Returns
    -------
    GridSmoothness
    """
    _check_batch(batch_size)
    lo, hi = _bounding_box(Z_train)
    d = lo.size
    K = n_neighbours(d, neighbourhood)
    axes = _grid_axes(lo, hi, n_per_axis, step)
    shape = tuple(a.size for a in axes)
    if min(shape) < 3:
        raise DataError(f"expected at least 3 grid vertices per axis (an interior), got {shape}")
    total = math.prod(shape)
    if total > max_vertices:
        raise DataError(f"expected at most {max_vertices} grid vertices, got {total} ({shape}); "
                         "lower the resolution or use neighbourhood-free sampling")
    n_inner = math.prod(n - 2 for n in shape)
    if n_inner * K > max_pairs:
        raise DataError(f"expected at most {max_pairs} vertex-neighbour pairs, got {n_inner * K} "
                         f"({n_inner} interior vertices x {K} {neighbourhood!r} neighbours, d = {d}, "
                         f"grid {shape}); lower the resolution or use neighbourhood='axis'")
    flat_off = _flat_offsets(shape, neighbourhood)

    def coords(idx: np.ndarray) -> np.ndarray:
        multi = np.unravel_index(idx, shape)
        return np.stack([axes[k][multi[k]] for k in range(d)], axis=1)

    Q = _decode_batched(decode, coords, total, batch_size)
    inner = np.ravel_multi_index(np.meshgrid(*[np.arange(1, n - 1) for n in shape], indexing="ij"),
                                 shape).ravel()
    pairs = max(1, PAIR_BLOCK // Q.shape[1])
    kb = min(K, pairs)  # neighbours per block, then as many vertices as fill it
    vb = max(1, pairs // kb)
    s = np.empty(inner.size)
    v = np.empty(inner.size)
    for start in range(0, inner.size, vb):
        i = inner[start:start + vb]
        Qi = Q[i][:, None, :]
        # per vertex: mean and sum of squared deviations, merged over neighbour blocks (Chan et al.)
        n_a, mean, m2 = 0, np.zeros(i.size), np.zeros(i.size)
        for k0 in range(0, K, kb):
            dij = _distance(Qi - Q[i[:, None] + flat_off[None, k0:k0 + kb]], "euclidean")
            n_b = dij.shape[1]
            mean_b = dij.mean(axis=1)
            m2_b = np.sum((dij - mean_b[:, None]) ** 2, axis=1)
            delta = mean_b - mean
            n_ab = n_a + n_b
            mean = mean + delta * (n_b / n_ab)
            m2 = m2 + m2_b + delta**2 * (n_a * n_b / n_ab)
            n_a = n_ab
        s[start:start + vb] = mean
        v[start:start + vb] = m2 / K
    return GridSmoothness(S=float(s.mean()), V=float(s.var()), s=s, v=v, axes=axes, n_neighbours=K)


def affine_grid_smoothness(W: np.ndarray, Z_train: np.ndarray, n_per_axis: int | None = 10, *,
                           step: float | None = None,
                           neighbourhood: Literal["full", "axis"] = "full") -> GridSmoothness:
    """:func:`grid_smoothness` of an affine decoder ``D(z) = c + z W`` (PCA), in closed form.

    Between a vertex and its neighbour along the grid offset ``o`` (entries -1, 0, 1 times each
    axis' spacing h_k), ``D(z_i) - D(z_j) = -(o ⊙ h) W`` whatever the vertex, so every interior
    vertex has the same ``s_i = (1/K) Σ_o ‖(o ⊙ h) W‖₂`` and ``v_i`` (their variance), and
    ``V = 0`` exactly (the grid computation gives rounding noise around 0).  The cost is the K
    offsets instead of (interior vertices) × K decoded differences: 59 048 distances instead of
    60 M at d = 10.  Same grid (box, spacing, interior) and the same refusals for grids below 3
    vertices per axis; no vertex limit is needed, and above d = 10 the offsets are taken in
    chunks (d = 14: 4.8 M offsets, about a second).

    Parameters
    ----------
    W : ndarray, shape (d, D)
        The decoder's linear part (row k: the posture change per unit of latent coordinate k).
    Z_train, n_per_axis, step, neighbourhood :
        As :func:`grid_smoothness`.
    """
    lo, hi = _bounding_box(Z_train)
    d = lo.size
    W = np.asarray(W, dtype=np.float64)
    if W.ndim != 2 or W.shape[0] != d or not np.all(np.isfinite(W)):
        raise DataError(f"expected a finite linear part of shape ({d}, D), got {W.shape}")
    K = n_neighbours(d, neighbourhood)
    axes = _grid_axes(lo, hi, n_per_axis, step)
    shape = tuple(a.size for a in axes)
    if min(shape) < 3:
        raise DataError(f"expected at least 3 grid vertices per axis (an interior), got {shape}")
    h = np.array([a[1] - a[0] for a in axes])
    n_inner = math.prod(n - 2 for n in shape)
    if neighbourhood == "axis" or d <= _AFFINE_DENSE_DIM:
        if neighbourhood == "axis":
            steps = np.concatenate([-np.eye(d), np.eye(d)])
        else:  # itertools.product((-1, 0, 1), repeat=d) order, the centre left out
            grids = np.meshgrid(*[np.array([-1.0, 0.0, 1.0])] * d, indexing="ij")
            steps = np.delete(np.stack([g.ravel() for g in grids], axis=1), 3**d // 2, axis=0)
        dist = np.sqrt(np.einsum("ok,ok->o", *(2 * [(steps * h) @ W])))
        mean, var = float(dist.mean()), float(dist.var())
    else:
        mean, var = _offset_moments(W, h)
    s = np.full(n_inner, mean)
    v = np.full(n_inner, var)
    return GridSmoothness(S=mean, V=0.0, s=s, v=v, axes=axes, n_neighbours=K)


#: Up to this latent dimension the 3^d − 1 offsets are one array (3^10 x 10 floats: 4.7 MB);
#: above it they are taken in chunks (3^14 offsets would be 535 MB at once).
_AFFINE_DENSE_DIM = 10
_OFFSET_CHUNK = 3**9


def _offset_moments(W: np.ndarray, h: np.ndarray) -> tuple[float, float]:
    """Mean and variance of ‖(o ⊙ h) W‖₂ over the 3^d − 1 full-neighbourhood offsets o, in chunks
    (two passes: the mean, then the squared deviations from it)."""
    d = h.size
    powers = 3 ** np.arange(d - 1, -1, -1)
    total, centre = 3**d, 3**d // 2

    def chunks() -> Iterator[np.ndarray]:
        for start in range(0, total, _OFFSET_CHUNK):
            idx = np.arange(start, min(total, start + _OFFSET_CHUNK))
            idx = idx[idx != centre]
            steps = (idx[:, None] // powers) % 3 - 1.0  # itertools.product((-1, 0, 1)) order
            yield np.sqrt(np.einsum("ok,ok->o", *(2 * [(steps * h) @ W])))

    n = total - 1
    mean = sum(float(c.sum()) for c in chunks()) / n
    var = sum(float(((c - mean) ** 2).sum()) for c in chunks()) / n
    return mean, var


def mean_posture_variation(decode: Decode, Z_train: np.ndarray, step: float = 0.1, *,
                           sampling: Literal["random", "grid"] = "random", n_samples: int = 10_000,
                           seed: int = 0, distance: Literal["euclidean", "mse"] = "euclidean",
                           batch_size: int = 65536, max_vertices: int = 2_000_000) -> float:
    """Mean posture variation between latent neighbours at ``step`` (seed 000, V-A).

    Seed 000 samples postures "uniformly ... from the area of latent space that is
    covered by the training data", with step 0.1, and averages the distance
    between postures adjacent in latent space, following Dimou et al. (seed 001):
    the area is the bounding box of the training codes, adjacency is one step
    along one latent axis.

    ``sampling="grid"``: the grid of spacing ``step`` from the box's lower corner,
    averaged over every pair of axis-adjacent vertices (feasible for few latent
    dimensions only: the seed's 5–10-D spaces give ~(extent/0.1)^d vertices).
    ``sampling="random"`` (default): ``n_samples`` points u uniform in the box and,
    for every axis k, the pair u ± ½·step·e_k — an unbiased Monte-Carlo estimate
    of the same average, at 2·d·n_samples decodings whatever d.

    Parameters
    ----------
    decode : callable
        ``decode(z (n, d)) -> (n, D)`` decoder mean.
    Z_train : ndarray, shape (n, d)
        Latent codes of the training data.
    step : float
        Latent distance between neighbours (seed: 0.1).
    sampling : {"random", "grid"}
    n_samples : int
        Random anchors (``"random"``).
    seed : int
        Random generator seed (``"random"``).
    distance : {"euclidean", "mse"}
        ``‖ΔD‖₂`` (Dimou's d_ij; default) or the mean over joints of ΔD², the
        squared-error reading of the seed's MSE-style numbers; the seed does not
        say which, and only relative comparisons are meaningful (seed 000).
    batch_size, max_vertices : int
        Points per ``decode`` call; the grid's size limit.

    Returns
    -------
    float
    """
    _check_batch(batch_size)
    if not step > 0:
        raise DataError(f"expected step > 0, got {step}")
    if distance not in ("euclidean", "mse"):
        raise DataError(f"expected distance 'euclidean' or 'mse', got {distance!r}")
    lo, hi = _bounding_box(Z_train)
    d = lo.size
    if sampling == "grid":
        axes = _grid_axes(lo, hi, None, step)
        shape = tuple(a.size for a in axes)
        total = math.prod(shape)
        if total > max_vertices:
            raise DataError(f"expected at most {max_vertices} grid vertices, got {total} ({shape}); "
                             "use sampling='random'")
        if max(shape) < 2:
            raise DataError(f"expected a box at least one step wide, got grid shape {shape}")

        def coords(idx: np.ndarray) -> np.ndarray:
            multi = np.unravel_index(idx, shape)
            return np.stack([axes[k][multi[k]] for k in range(d)], axis=1)

        Q = _decode_batched(decode, coords, total, batch_size)
        multi = np.unravel_index(np.arange(total), shape)
        total_dist, n_pairs = 0.0, 0
        for k in range(d):
            stride = math.prod(shape[k + 1:])
            i = np.flatnonzero(multi[k] < shape[k] - 1)
            for start in range(0, i.size, batch_size):
                j = i[start:start + batch_size]
                total_dist += float(_distance(Q[j + stride] - Q[j], distance).sum())
            n_pairs += i.size
        return total_dist / n_pairs
    if sampling != "random":
        raise DataError(f"expected sampling 'random' or 'grid', got {sampling!r}")
    if not isinstance(n_samples, int) or n_samples < 1:
        raise DataError(f"expected n_samples >= 1, got {n_samples}")
    rng = np.random.default_rng(seed)
    u = lo + rng.random((n_samples, d)) * (hi - lo)
    half = 0.5 * step * np.eye(d)
    # rows: for anchor a and axis k, index (a * d + k); first the minus, then the plus points
    minus = (u[:, None, :] - half[None]).reshape(-1, d)
    plus = (u[:, None, :] + half[None]).reshape(-1, d)
    pts = np.concatenate([minus, plus])
    Q = _decode_batched(decode, lambda idx: pts[idx], pts.shape[0], batch_size)
    m = minus.shape[0]
    return float(_distance(Q[m:] - Q[:m], distance).mean())
