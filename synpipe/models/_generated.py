"""What an adapter's ``generate`` returns: generated motions, each with the demonstration it
is compared with (the generate stage writes them, compares them and sums up)."""

from __future__ import annotations

import dataclasses

import numpy as np

from synpipe.recording import Recording


@dataclasses.dataclass(frozen=True)
class Generated:
    """One generated motion.

    Attributes
    ----------
    rec : Recording
        The motion, an ordinary recording (``meta``: ``source_recording``, ``generated``).
    demo : array (n, n_joints) or None
        The human demonstration it reproduces, if any.
    clipped : int
        Frames that needed clipping to the joint limits.
    compare_from : int
        First frame of ``rec`` compared with ``demo`` (the grasp path's open hand -> grasp half).
    span_s : float or None
        Duration of the compared part (None: the whole motion).
    """

    rec: Recording
    demo: np.ndarray | None
    clipped: int
    compare_from: int = 0
    span_s: float | None = None


def generated_recording(src: Recording, rid: str, values: np.ndarray, duration: float,
                        kind: str) -> Recording:
    """A generated motion of ``src``'s joints and units, ``duration`` seconds long, uniformly sampled."""
    meta = {k: v for k, v in src.meta.items() if isinstance(v, (str, int, float, bool))}
    meta.update({"source_recording": src.id, "generated": kind})
    return Recording(id=rid, joint_names=src.joint_names, time=np.linspace(0.0, duration, values.shape[0]),
                     values=values, units=src.units, meta=meta)
