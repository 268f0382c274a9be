"""Joint limits by joint name, from the built-in tables or an MMM reference model."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from synpipe.io.registry import AuxSpec, register_aux, xml_root


def joint_limits(names: Sequence[str], model: Path | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper limits in rad, shape (n_joints,) each; ±inf where unknown.

    Parameters
    ----------
    names : sequence of str
        Joint names.
    model : Path, optional
        An MMM reference model XML; its limits win over the built-in tables.
    """
    from synpipe.io.mmm import MMM_ARM_LIMITS, read_mmm_model_limits
    from synpipe.joints import CYBERGLOVE_LIMITS

    table: dict[str, tuple[float, float]] = {**MMM_ARM_LIMITS, **CYBERGLOVE_LIMITS}
    if model is not None:
        table.update(read_mmm_model_limits(model))
    lo = np.array([table.get(n, (-np.inf, np.inf))[0] for n in names], dtype=np.float64)
    hi = np.array([table.get(n, (-np.inf, np.inf))[1] for n in names], dtype=np.float64)
    return lo, hi


def _sniff_mmm_model(head: bytes, path: Path) -> bool:
    """An XML document whose root element is ``<Robot>`` (Simox / MMM model), after any prolog."""
    return xml_root(head, path) == "Robot"


def _describe_mmm_model(path: Path) -> str:
    from synpipe.io.mmm import read_mmm_model_limits

    limits = read_mmm_model_limits(path)
    return (f"MMM reference model, {len(limits)} revolute joints with limits "
            "(use it as datasets.<name>.limits_model)")


register_aux(AuxSpec(format="mmm_model", kind="model", sniff=_sniff_mmm_model,
                     describe=_describe_mmm_model))
