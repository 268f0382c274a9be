"""Latent smoothness and regrasp rows of evaluate, for every latent synergy model (seeds 000, 001).

Measured the same way for PCA, AE, VAE, CVAE and GP-LVM posture models, on the decoder mean
restricted to the posture joints, over the region the training codes cover:

- ``latent_smoothness_S`` / ``latent_smoothness_V``: seed 001's S and V on a Cartesian grid of
  the training codes' bounding box, with the model's ``smoothness.neighbourhood``: ``"full"``
  (default; the seed's 3^d − 1 surrounding vertices) or ``"axis"`` (the 2·d axis neighbours);
  every vertex is decoded once.  The grid has as many vertices per axis (4 to 20) as keep it
  near :data:`GRID_VERTICES` in all — at least 4, so that 2^d interior vertices are scored and
  V is a variance over more than one vertex — and S and V are left out (with a note) above
  :data:`MAX_GRID_DIM` dimensions, where even 4 per axis is more than 2·10^6 vertices, except
  for a PCA, whose affine decoder gives them in closed form up to :data:`MAX_AFFINE_DIM`;
- ``posture_variation``: seed 000's mean posture variation between latent neighbours
  one step of 0.1 apart (10 000 random points of the box).  The step is in latent units, so
  the number compares models of one kind (or one latent scaling): a PCA's coefficients are
  joint-space lengths (an orthonormal basis: exactly 0.1 unstandardised), a VAE's latent is
  N(0, I);
- ``regrasp_*`` (datasets with several grasp types in the test split, seed 001): the final
  postures of the first test grasp of every type are encoded, every pair joined by a straight
  latent line of :data:`REGRASP_STEPS` steps (a CVAE's condition interpolated alongside) and
  decoded; the decoded trajectory is scored by its largest step over its mean step
  (``regrasp_step_ratio``, 1 for a uniformly traversed path) and by its joint-space length over
  the straight joint-space distance (``regrasp_path_ratio``, 1 for a straight path).

For a CVAE, S, V and the posture variation are averaged over the grasp types, each with its
own condition (one-hot type, the type's mean size).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import TYPE_CHECKING, Literal

import numpy as np

from synpipe.core.features import grasp_posture
from synpipe.core.smoothness import affine_grid_smoothness, grid_smoothness, mean_posture_variation
from synpipe.models._metrics import Row
from synpipe.models.configs import SmoothnessConfig
from synpipe.recording import Recording

if TYPE_CHECKING:
    from synpipe.engine.context import StageContext

GRID_VERTICES = 100_000
REGRASP_STEPS = 50
MIN_PER_AXIS = 4  # 2 interior vertices per axis: a 3-per-axis grid scores one vertex (V = 0)
MAX_AFFINE_DIM = 15  # a PCA's S and V (closed form): 3^15 - 1 = 14 M neighbour offsets
MAX_GRID_DIM = 10  # 4^10 = 1.05 M vertices (1 024 interior x 59 048 full neighbours = 60 M
# distances), the coarsest such grid below grid_smoothness's 2 M vertices; above it S and V are
# left out (the posture variation samples points and has no such limit)

Encode = Callable[[np.ndarray, np.ndarray | None], np.ndarray]
Decode = Callable[[np.ndarray, np.ndarray | None], np.ndarray]


def _per_axis(d: int) -> int:
    return int(min(20, max(MIN_PER_AXIS, np.floor(GRID_VERTICES ** (1.0 / d)))))


def neighbourhood(ctx: StageContext) -> Literal["full", "axis"]:
    """The evaluated model's ``smoothness.neighbourhood`` (its config default where unset)."""
    sec = ctx.params.get(f"datasets.{ctx.vars['dataset']}.models.{ctx.vars['model']}.smoothness")
    value = (sec or {}).get("neighbourhood", SmoothnessConfig().neighbourhood)
    return "axis" if value == "axis" else "full"


def smoothness_rows(decode: Decode, Z_train: np.ndarray, nj: int,
                    conditions: list[np.ndarray | None] | None = None, *,
                    neighbourhood: Literal["full", "axis"] = "full",
                    note: Callable[[str], None] | None = None,
                    linear: np.ndarray | None = None) -> list[Row]:
    """S, V and the posture variation of the training region; ``conditions``: CVAE only;
    ``note`` receives the reason where S and V are left out.  ``linear`` (d, D): the linear
    part of an affine ``decode`` (PCA), whose S and V are then taken in closed form
    (:func:`~synpipe.core.smoothness.affine_grid_smoothness`, the same grid)."""
    d = Z_train.shape[1]
    # PCA: S and V in closed form, from the 3^d - 1 offsets (d = 15: 14 M, a few seconds)
    closed = linear is not None and not conditions and (d <= MAX_AFFINE_DIM or neighbourhood == "axis")
    if d > MAX_GRID_DIM and not closed and note is not None:
        why = (f"{MAX_AFFINE_DIM} (3^{d} - 1 neighbour offsets are too many)" if linear is not None
               else f"{MAX_GRID_DIM} (a grid of {MIN_PER_AXIS}^{d} vertices is too large to decode)")
        note(f"latent_smoothness_S/V left out: latent dimension {d} > {why}")
    S, V, P = [], [], []
    for c in conditions or [None]:
        def dec(Z: np.ndarray, c: np.ndarray | None = c) -> np.ndarray:
            C = None if c is None else np.tile(c, (Z.shape[0], 1))
            return decode(Z, C)[:, :nj]
        if d <= MAX_GRID_DIM or closed:
            g = (affine_grid_smoothness(np.asarray(linear)[:, :nj], Z_train, n_per_axis=_per_axis(d),
                                        neighbourhood=neighbourhood)
                 if linear is not None and c is None else
                 grid_smoothness(dec, Z_train, n_per_axis=_per_axis(d), neighbourhood=neighbourhood))
            S.append(g.S)
            V.append(g.V)
        P.append(mean_posture_variation(dec, Z_train, step=0.1))
    rows: list[Row] = [("train", "posture_variation", float(np.mean(P)), d)]
    if S:
        how = {"method": neighbourhood}
        rows += [("train", "latent_smoothness_S", float(np.mean(S)), d, how),
                 ("train", "latent_smoothness_V", float(np.mean(V)), d, how)]
    return rows


def is_grasp_dataset(recs: list[Recording]) -> bool:
    """Whether regrasps make sense: recordings of grasps (an object size, or a grasp segment) of
    at least two types (the ``task``), not in-hand manipulations."""
    grasps = [r for r in recs if "manipulation" not in r.meta and (
        "object_size_m" in r.meta or any("grasp" in str(s.get("label", "")).lower()
                                         for s in r.meta.get("segments") or ()))]
    return len({str(r.meta.get("task", "")) for r in grasps}) >= 2


def final_postures(recs: list[Recording]) -> list[tuple[str, Recording, np.ndarray]]:
    """(type, recording, grasp posture) of the first test grasp of every type (sorted; the grasp
    posture of :func:`synpipe.core.features.grasp_posture`)."""
    out = []
    grasps = [r for r in recs if "manipulation" not in r.meta]
    for task in sorted({str(r.meta.get("task", "")) for r in grasps}):
        r = next(r for r in grasps if str(r.meta.get("task", "")) == task)
        q = grasp_posture(r.time, r.values, r.meta.get("segments"))
        if q is not None:
            out.append((task, r, q))
    return out


def regrasp_rows(encode: Encode, decode: Decode, finals: list[tuple[np.ndarray, np.ndarray | None]],
                 nj: int, d: int) -> list[Row]:
    """Straight latent regrasps between every pair of ``finals`` (posture, condition)."""
    if len(finals) < 2:
        return []
    step_ratio, path_ratio = [], []
    s = np.linspace(0.0, 1.0, REGRASP_STEPS + 1)[:, None]
    for (q0, c0), (q1, c1) in itertools.combinations(finals, 2):
        z0 = encode(q0[None], None if c0 is None else c0[None])[0]
        z1 = encode(q1[None], None if c1 is None else c1[None])[0]
        C = None if c0 is None or c1 is None else c0 + s * (c1 - c0)
        Q = decode(z0 + s * (z1 - z0), C)[:, :nj]
        steps = np.linalg.norm(np.diff(Q, axis=0), axis=1)
        chord = float(np.linalg.norm(Q[-1] - Q[0]))
        step_ratio.append(float(steps.max() / steps.mean()) if steps.mean() > 0 else np.nan)
        path_ratio.append(float(steps.sum() / chord) if chord > 0 else np.nan)
    return [("test", "regrasp_step_ratio", float(np.nanmean(step_ratio)), d),
            ("test", "regrasp_path_ratio", float(np.nanmean(path_ratio)), d),
            ("test", "regrasp_pairs", float(len(step_ratio)), np.nan)]


def decoded_grid(decode: Decode, Z_train: np.ndarray, nj: int, c: np.ndarray | None = None,
                 n: int = 5) -> np.ndarray:
    """Postures decoded from an n×n grid over the first two latent axes of the training codes'
    bounding box, the other axes at the codes' mean (seed 001, Fig. 3); shape (n, n, nj),
    ``[i, j]`` at the i-th value of axis 2 and the j-th of axis 1."""
    lo, hi = Z_train.min(axis=0), Z_train.max(axis=0)
    d = Z_train.shape[1]
    g1 = np.linspace(lo[0], hi[0], n)
    g2 = np.linspace(lo[1], hi[1], n) if d > 1 else np.zeros(n)
    Z = np.tile(Z_train.mean(axis=0), (n * n, 1))
    Z[:, 0] = np.tile(g1, n)
    if d > 1:
        Z[:, 1] = np.repeat(g2, n)
    C = None if c is None else np.tile(c, (n * n, 1))
    return decode(Z, C)[:, :nj].reshape(n, n, nj)
