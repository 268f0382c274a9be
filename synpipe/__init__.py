"""synpipe: raw hand and arm recordings to kinematic synergies for robots.

The Python API (docs/python-api.md): :func:`read` a recording, :func:`load_model` an exported
model, :func:`run` a pipeline (a :class:`Result`).  They are loaded on first use, so that
``import synpipe`` (and the command line's start) imports none of numpy, pandas or the pipeline.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: the names :mod:`synpipe.api` provides as attributes of the package
_API = ("Result", "SynergyPrimitives", "load_model", "read", "read_all", "run")
__all__ = ["Result", "SynergyPrimitives", "__version__", "load_model", "read", "read_all", "run"]

if TYPE_CHECKING:
    from synpipe.api import Result, SynergyPrimitives, load_model, read, read_all, run


def __getattr__(name: str) -> Any:
    if name in _API:
        from synpipe import api

        return getattr(api, name)
    raise AttributeError(f"module 'synpipe' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_API})
