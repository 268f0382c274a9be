"""Train / validation / test assignment by recording."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from synpipe.errors import StageError

SPLITS = ("train", "val", "test")


def split_recordings(ids: Sequence[str], groups: Sequence[str] | None,
                     ratios: Sequence[float] = (2, 1, 1), seed: int = 0) -> dict[str, str]:
    """Assign whole recordings to train / val / test.

    Each recording goes to exactly one split, so no recording spans two.  With
    ``groups`` (task or grasp type) every group is split on its own in the same
    ratios (stratified); the counts per group are found by largest remainder, and a
    group of at least three recordings always gets one train and one test recording.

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
        raise StageError("expected unique recording ids, got duplicates")
    if len(ids) < 2:
        raise StageError(f"expected at least 2 recordings to split, got {len(ids)}")
    r = np.asarray(ratios, dtype=np.float64)
    r = r / r.sum()
    groups = list(groups) if groups is not None else [""] * len(ids)
    rng = np.random.default_rng(seed)
    out: dict[str, str] = {}
    for g in sorted(set(groups)):
        members = sorted(i for i, gg in zip(ids, groups, strict=True) if gg == g)
        members = [members[k] for k in rng.permutation(len(members))]
        n = len(members)
        exact = r * n
        counts = np.floor(exact).astype(int)
        for k in np.argsort(-(exact - counts), kind="stable")[: n - counts.sum()]:
            counts[k] += 1
        if n >= 3:
            for k in (0, 2):  # train and test must not be empty
                if counts[k] == 0:
                    donor = int(np.argmax(counts))
                    counts[donor] -= 1
                    counts[k] += 1
        edges = np.cumsum(counts)
        for pos, rid in enumerate(members):
            out[rid] = SPLITS[int(np.searchsorted(edges, pos, side="right"))]
    return {k: out[k] for k in ids}
