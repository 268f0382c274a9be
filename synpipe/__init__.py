"""synpipe: raw hand and arm recordings to kinematic synergies for robots.

The Python API (docs/python-api.md): :func:`read` a recording, :func:`load_model` an exported
model, :func:`run` a pipeline (a :class:`Result`).  They are loaded on first use, so that
``import synpipe`` (and the command line's start) imports none of numpy, pandas or the pipeline.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: the names :mod:`synpipe.api` provides as attributes of the package
_API = ("Result", "SynergyPrimitives", "load_model", "read", "read_all", "run")
__all__ = ["Result", "SynergyPrimitives", "__version__", "load_model", "read", "read_all", "run"]


def __getattr__(name: str) -> Any:
    # importlib, not an import statement: the code key of every stage covers this package's
    # imports (synpipe.engine.codehash reads them from the source), and the API is no stage's code
    if name in _API:
        return getattr(importlib.import_module("synpipe.api"), name)
    raise AttributeError(f"module 'synpipe' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_API})
