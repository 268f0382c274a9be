"""The optional dependencies (``pip install 'synpipe[EXTRA]'``) and the check that a config's
sections have theirs.

The base install fits PCA, MFPCA, manipulation synergies and synergy primitives, retargets and
reports; the neural model kinds (``ae``, ``vae``, ``cvae``, ``gplvm``) and ``grasp.learning``'s
network need the ``neural`` extra (torch, gpytorch), a dataset's ``grasp`` section (the MuJoCo
simulation) the ``sim`` extra, the robot hands read from URDF (``schunk_svh``, ``shadow_hand``,
``allegro_hand``, ``target: urdf``) the ``urdf`` extra (yourdfpy, whose trimesh brings ~100 MB of
mesh libraries, and xacro); ``all`` is the three.  :func:`check_config` runs before a pipeline runs
anything, so that a missing extra is one ``error:`` line naming it, not a traceback in a worker.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterable
from typing import Any

from synpipe.errors import ConfigError

#: extra -> the top-level modules it installs (pyproject.toml's [project.optional-dependencies])
EXTRAS: dict[str, tuple[str, ...]] = {"neural": ("torch", "gpytorch"), "sim": ("mujoco",),
                                      "urdf": ("yourdfpy", "xacro", "lxml")}


class MissingExtraError(ConfigError):
    """A config (or an API call) needs an optional dependency that is not installed."""


def missing_modules(extra: str) -> list[str]:
    """The modules of ``extra`` that cannot be imported here (found by
    :func:`importlib.util.find_spec`, which imports nothing)."""
    out = []
    for name in EXTRAS[extra]:
        try:
            found = importlib.util.find_spec(name) is not None
        except (ImportError, ValueError):  # a broken install; a module set to None in sys.modules
            found = False
        if not found:
            out.append(name)
    return out


def require(extra: str, what: str) -> None:
    """Raise :class:`MissingExtraError` (``<what> needs the <extra> extra: pip install
    'synpipe[<extra>]' (<module> is not installed)``) unless every module of ``extra`` is found."""
    gone = missing_modules(extra)
    if gone:
        raise MissingExtraError(f"{what} needs the {extra} extra: pip install 'synpipe[{extra}]' "
                                f"({', '.join(gone)} {'is' if len(gone) == 1 else 'are'} not installed)")


#: stage -> the extras every instance of it needs (besides its model kind's)
STAGE_EXTRAS: dict[str, tuple[str, ...]] = {"grasp": ("sim",), "grasp_learning": ("sim", "neural")}
_STAGE_WHAT = {"grasp": "the grasp section (the MuJoCo simulation)",
               "grasp_learning": "grasp.learning (the MuJoCo simulation and its network)"}


def check_plan(cfg: Any, instances: Iterable[Any]) -> None:
    """Raise :class:`MissingExtraError` for the first of ``instances`` (stage instances of ``cfg``, a
    :class:`~synpipe.config.PipelineConfig`) whose extra is not installed: a (dataset, model)
    instance of a neural kind, a grasp or grasp_learning instance.  The message names the dataset,
    the model or section, and the extra to install."""
    from synpipe.models import kind_spec

    for inst in instances:
        ds, model = inst.vars.get("dataset"), inst.vars.get("model")
        # a per-model instance: its model; the report (no dataset): every model (it exports them)
        models = ([(ds, model)] if model is not None else [] if ds is not None else
                  [(d, m) for d in sorted(cfg.datasets) for m in cfg.datasets[d].models])
        for d, m in models:
            mc = cfg.datasets[d].models[m]
            for extra in kind_spec(mc.kind).extras:
                require(extra, f"{d}/{m}: model kind {mc.kind}")
        for extra in STAGE_EXTRAS.get(inst.stage.name, ()):
            require(extra, f"{ds}: {_STAGE_WHAT[inst.stage.name]}")
        if ds is not None and inst.stage.name in ("retarget", "grasp", "grasp_learning"):
            dc = cfg.datasets[ds]
            target = dc.retarget.target if dc.retarget is not None else None
            if target is not None and _is_urdf_hand(target):
                require("urdf", f"{ds}: retarget target {target} (a robot hand read from URDF)")
            hand = dc.grasp.hand if dc.grasp is not None else None
            if hand is not None and _is_urdf_hand(hand):
                require("urdf", f"{ds}: grasp.hand {hand} (a robot hand read from URDF)")


def _is_urdf_hand(target: str) -> bool:
    from synpipe.robots.models import ROBOT_HANDS

    return target == "urdf" or target in ROBOT_HANDS
