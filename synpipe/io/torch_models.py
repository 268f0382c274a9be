"""The torch models' ``.pt`` files: what the report exports beside each neural model's JSON.

The estimators in :mod:`synpipe.core` give and take their state as a dict
(``to_state`` / ``from_state``) and write no files; these two functions are the files.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

from synpipe.errors import FormatError
from synpipe.fsutil import atomic_write


def save_torch_model(model: Any, path: Path | str) -> None:
    """Write a torch-based estimator's ``to_state()`` with ``torch.save`` to ``path`` (a .pt file),
    atomically."""
    import torch

    buf = io.BytesIO()
    torch.save(model.to_state(), buf)
    atomic_write(Path(path), [buf.getbuffer()])


def load_torch_model(path: Path | str | bytes, device: str | None = None) -> Any:
    """The estimator a ``.pt`` file of :func:`save_torch_model` (or the report's export; or its
    bytes, as a fit's ``model.npz`` holds them in ``torch_state``) holds:
    a :class:`~synpipe.core.vae.SynergyAE` (AE, VAE, CVAE) or a
    :class:`~synpipe.core.gplvm.SynergyGPLVM`, by the state's format
    (``torch.load(weights_only=True)``: no code runs from the file)."""
    import pickle

    import torch

    try:
        source = io.BytesIO(path) if isinstance(path, bytes) else Path(path)
        state = torch.load(source, map_location="cpu", weights_only=True)
    except (OSError, RuntimeError, EOFError, ValueError, pickle.UnpicklingError) as exc:
        # not a torch file, truncated, or holding types weights_only refuses
        where = "<bytes>" if isinstance(path, bytes) else path
        raise FormatError(f"{where}: expected a synpipe torch model (.pt), got an unreadable file "
                          f"({type(exc).__name__})") from None
    from synpipe.core.gplvm import STATE_FORMAT as GPLVM_FORMAT

    if isinstance(state, dict) and state.get("format") == GPLVM_FORMAT:
        from synpipe.core.gplvm import SynergyGPLVM

        return SynergyGPLVM.from_state(state)
    from synpipe.core.vae import SynergyAE

    return SynergyAE.from_state(state, device=device)
