"""The objects grasped: shapes, dimensions, mass, friction, and where each grasp type holds them.

A recording names its object (``object`` in its metadata); an object catalogue (YAML, the
``grasp.objects`` file) gives each name a shape and its dimensions in m, a mass in kg and a
Coulomb friction coefficient::

    can:   {shape: cylinder, radius_m: 0.033, height_m: 0.12, mass_kg: 0.35, friction: 0.6}
    apple: {shape: sphere, radius_m: 0.0375, mass_kg: 0.2, friction: 0.7}
    dice:  {shape: box, size_m: [0.02, 0.02, 0.02], mass_kg: 0.008, friction: 0.6}
    key:   {shape: disc, radius_m: 0.012, height_m: 0.003, mass_kg: 0.006, friction: 0.4}

(``disc`` is a cylinder held by its faces: a lateral pinch's thin object).  The demo writes its
catalogue beside its recordings (``data/raw/demo/objects.yaml``).

Where the hand holds the object (the palm frame: x distal, y thumb side, z dorsal) follows the
grasp type's class (:data:`GRASP_CLASSES`, Feix et al.'s GRASP taxonomy): ``power`` grasps hold it
against the palm, ``precision`` grasps between the thumb and the fingertips that oppose it,
``lateral`` grasps between the thumb pad and the side of the index (see
:func:`synpipe.grasp.simulate.place_object`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from synpipe.errors import ConfigError

__all__ = ["GRASP_CLASSES", "GraspObject", "load_objects", "objects_from_mapping"]

#: Grasp type -> how it holds the object: against the palm, at the fingertips, or laterally.
GRASP_CLASSES: dict[str, str] = {
    "large_diameter": "power", "small_diameter": "power", "medium_wrap": "power",
    "power_sphere": "power", "power_disk": "power", "adducted_thumb": "power",
    "precision_sphere": "precision", "precision_disk": "precision", "tripod": "precision",
    "prismatic_2_finger": "precision", "prismatic_3_finger": "precision",
    "prismatic_4_finger": "precision", "writing_tripod": "precision", "palmar_pinch": "precision",
    "tip_pinch": "precision", "lateral_pinch": "lateral", "lateral": "lateral",
}

#: The fingers that oppose the thumb in a precision grasp, by grasp type (else thumb + index).
PRECISION_FINGERS: dict[str, tuple[str, ...]] = {
    "tripod": ("thumb", "index", "middle"), "writing_tripod": ("thumb", "index", "middle"),
    "precision_sphere": ("thumb", "index", "middle"), "precision_disk": ("thumb", "index", "middle"),
    "prismatic_3_finger": ("thumb", "index", "middle"),
    "prismatic_4_finger": ("thumb", "index", "middle", "ring"),
}

Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]


class GraspObject(BaseModel):
    """One object of the catalogue (dimensions in m, mass in kg)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = ""
    shape: Literal["cylinder", "sphere", "box", "disc"]
    radius_m: Positive | None = None
    height_m: Positive | None = None
    size_m: tuple[Positive, Positive, Positive] | None = Field(None, description="box: full edge lengths")
    mass_kg: Positive
    friction: Annotated[float, Field(ge=0, le=5, allow_inf_nan=False)] = 0.6

    @model_validator(mode="after")
    def _dimensions(self) -> GraspObject:
        need = {"cylinder": ("radius_m", "height_m"), "disc": ("radius_m", "height_m"),
                "sphere": ("radius_m",), "box": ("size_m",)}[self.shape]
        missing = [k for k in need if getattr(self, k) is None]
        if missing:
            raise ValueError(f"a {self.shape} needs {list(need)}, got no {missing}")
        extra = [k for k in ("radius_m", "height_m", "size_m")
                 if k not in need and getattr(self, k) is not None]
        if extra:
            raise ValueError(f"a {self.shape} takes {list(need)}, got also {extra}")
        return self

    @property
    def half_extents(self) -> np.ndarray:
        """Half the extent along the object's own x, y, z (a cylinder's axis is its z), m."""
        if self.shape == "box":
            assert self.size_m is not None
            return np.asarray(self.size_m, dtype=np.float64) / 2
        assert self.radius_m is not None
        if self.shape == "sphere":
            return np.full(3, self.radius_m)
        assert self.height_m is not None
        return np.array([self.radius_m, self.radius_m, self.height_m / 2])

    @property
    def characteristic_length(self) -> float:
        """The largest distance from the centre to the surface, m: what ε divides torques by."""
        h = self.half_extents
        if self.shape == "sphere":
            return float(h[0])
        if self.shape == "box":
            return float(np.linalg.norm(h))
        return float(np.hypot(h[0], h[2]))

    def scaled(self, factor: float) -> GraspObject:
        """The same object with every dimension times ``factor`` (mass times its cube)."""
        upd: dict[str, Any] = {"mass_kg": self.mass_kg * factor ** 3}
        for k in ("radius_m", "height_m"):
            if getattr(self, k) is not None:
                upd[k] = getattr(self, k) * factor
        if self.size_m is not None:
            upd["size_m"] = tuple(s * factor for s in self.size_m)
        return self.model_copy(update=upd)


def objects_from_mapping(data: Any, where: str) -> dict[str, GraspObject]:
    """Validate a catalogue mapping name -> fields; errors name ``where`` and the object."""
    if not isinstance(data, Mapping) or not data:
        raise ConfigError(f"{where}: expected a mapping of object name -> shape, dimensions, mass_kg, "
                          f"friction, got {type(data).__name__}")
    out: dict[str, GraspObject] = {}
    for name, fields in data.items():
        try:
            out[str(name)] = GraspObject(name=str(name), **dict(fields or {}))
        except (ValidationError, TypeError) as exc:
            msg = exc.errors()[0]["msg"] if isinstance(exc, ValidationError) else str(exc)
            loc = ".".join(str(x) for x in exc.errors()[0]["loc"]) if isinstance(exc, ValidationError) else ""
            raise ConfigError(f"{where}: object {name!r}{': ' + loc if loc else ''}: {msg}") from None
    return out


def load_objects(path: Path | str) -> dict[str, GraspObject]:
    """Read an object catalogue (module docstring)."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{p}: expected an object catalogue, got {exc.strerror}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{p}{line}: expected YAML, got {getattr(exc, 'problem', exc)}") from None
    return objects_from_mapping(data, str(p))
