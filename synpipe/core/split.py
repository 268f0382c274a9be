"""Train / validation / test assignment by recording."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from synpipe.errors import DataError

SPLITS = ("train", "val", "test")


def _largest_remainder(exact: np.ndarray, total: int, rng: np.random.Generator) -> np.ndarray:
    """Integer counts summing to ``total`` closest to ``exact`` (ties broken by ``rng``)."""
    counts = np.floor(exact).astype(int)
    order = np.lexsort((rng.random(exact.shape[0]), -(exact - counts)))
    counts[order[: total - counts.sum()]] += 1
    return counts


def split_counts(sizes: Sequence[int], ratios: Sequence[float],
                 rng: np.random.Generator) -> np.ndarray:
    """Recordings per (group, split), shape (n_groups, 3).

    The totals per split are the largest-remainder rounding of the ratios over all
    recordings, so many small groups still give 2:1:1 overall; each group gets its
    share as evenly as those totals allow, and every group of two or more keeps at
    least one training and (from three on, or when the ratios allow) one test
    recording.
    """
    r = np.asarray(ratios, dtype=np.float64)
    r = r / r.sum()
    sizes_a = np.asarray(sizes, dtype=int)
    n = int(sizes_a.sum())
    totals = _largest_remainder(r * n, n, rng)
    exact = sizes_a[:, None] * r[None, :]
    counts = np.floor(exact).astype(int)
    # hand out the remaining recordings cell by cell, largest remainder first,
    # while the group has recordings left and the split is below its total
    frac = exact - counts
    cells = np.argwhere(np.ones_like(counts, dtype=bool))
    order = np.lexsort((rng.random(len(cells)), -frac[cells[:, 0], cells[:, 1]]))
    for g, s in cells[order]:
        if counts[g].sum() < sizes_a[g] and counts[:, s].sum() < totals[s]:
            counts[g, s] += 1
    for g in np.flatnonzero(counts.sum(axis=1) < sizes_a):  # totals exhausted: largest deficit
        while counts[g].sum() < sizes_a[g]:
            counts[g, int(np.argmax(totals - counts.sum(axis=0)))] += 1
    for g in range(len(sizes_a)):
        need = [0] if sizes_a[g] == 2 else [0, 2] if sizes_a[g] >= 3 else []
        for k in need:
            if counts[g, k] == 0:
                donor = int(np.argmax(np.where(np.arange(3) == k, -1, counts[g])))
                counts[g, donor] -= 1
                counts[g, k] += 1
    return counts


def split_recordings(ids: Sequence[str], groups: Sequence[str] | None,
                     ratios: Sequence[float] = (2, 1, 1), seed: int = 0) -> dict[str, str]:
    """Assign whole recordings to train / val / test.

    Each recording goes to exactly one split, so no recording spans two.  With
    ``groups`` (task or grasp type) the split is stratified: every group is spread
    over the splits in the ratios (see :func:`split_counts`).

    Parameters
    ----------
    ids : sequence of str, length n_recordings
    groups : sequence of str, length n_recordings, optional
    ratios : (train, val, test)
    seed : int
        The same ids, groups, ratios and seed give the same assignment.

    Returns
    -------
    dict
        id -> "train" | "val" | "test".
    """
    if len(set(ids)) != len(ids):
        raise DataError("expected unique recording ids, got duplicates")
    if len(ids) < 2:
        raise DataError(f"expected at least 2 recordings to split, got {len(ids)}")
    groups = list(groups) if groups is not None else [""] * len(ids)
    rng = np.random.default_rng(seed)
    names = sorted(set(groups))
    members = [sorted(i for i, gg in zip(ids, groups, strict=True) if gg == g) for g in names]
    counts = split_counts([len(m) for m in members], ratios, rng)
    out: dict[str, str] = {}
    for mem, cnt in zip(members, counts, strict=True):
        shuffled = [mem[k] for k in rng.permutation(len(mem))]
        edges = np.cumsum(cnt)
        for pos, rid in enumerate(shuffled):
            out[rid] = SPLITS[int(np.searchsorted(edges, pos, side="right"))]
    return {k: out[k] for k in ids}
