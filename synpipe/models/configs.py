"""The config of each model kind: one pydantic class per kind, so that a setting of another kind
is an error (``kind: pca, n_kernels: 7`` names ``vmp``) instead of a value nobody reads.

:func:`model_config_type` joins the registered kinds' classes into one union keyed on ``kind``
(``kind`` left out means ``pca``); :mod:`synpipe.config` uses it for every dataset's ``models``.
Only pydantic here: loading a config imports no model's numerics.
"""

from __future__ import annotations

import enum
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, field_validator, model_validator


class Strict(BaseModel):
    """A config section: unknown keys are errors (usually typos), values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class Features(enum.StrEnum):
    POSTURE = "posture"
    POSTURE_VELOCITY = "posture_velocity"


class GenerateConfig(Strict):
    """Motions generated in synergy space from the fitted model (the ``generate`` stage)."""

    frames: int = Field(50, ge=1, description="frames per straight segment of a generated path")
    tasks: list[str] | None = Field(None, min_length=1, description="ae / vae: the example actions (one "
                                    "segmented test recording each); default the first two tasks")
    geodesic_points: int = Field(50, ge=3, description="ae / vae: collocation points per geodesic")

    @field_validator("tasks")
    @classmethod
    def _distinct(cls, v: list[str] | None) -> list[str] | None:
        if v is not None and len(set(v)) != len(v):
            raise ValueError(f"expected distinct tasks, got {v}")
        return v


class SweepConfig(Strict):
    """Reconstruction error against the latent dimension on the validation split (seed 000, Fig. 2)."""

    dims: list[int] = Field(default_factory=lambda: list(range(1, 15)), min_length=1,
                            description="latent dimensions (synergies) to fit, each >= 1")
    epochs: int | None = Field(None, ge=1, description="ae / vae: training epochs per dimension "
                               "(default: the model's epochs)")

    @field_validator("dims")
    @classmethod
    def _dims(cls, v: list[int]) -> list[int]:
        if any(d < 1 for d in v):
            raise ValueError(f"expected latent dimensions >= 1, got {v}")
        return sorted(set(v))


class SmoothnessConfig(Strict):
    """Seed 001's latent smoothness S and V, measured by ``evaluate`` on posture models."""

    neighbourhood: Literal["full", "axis"] = Field(
        "full", description="neighbours of a grid vertex: 'full' = all 3^d - 1 surrounding vertices "
        "(seed 001), 'axis' = the 2*d one step along an axis (cheaper; a lower S)")


#: the defaults of the one flat model section before the config had a class per kind: files that
#: ``synpipe init`` wrote then list every key with its default; another kind's key holding exactly
#: that default is dropped (a value anybody set is still an error)
_FLAT_DEFAULTS: dict[str, Any] = {
    "features": "posture", "n_synergies": "auto", "variance_threshold": 0.9, "standardize": False,
    "method": "happ_greven", "weights": "inverse_variance", "n_manipulation": 4, "hidden": [128, 64],
    "epochs": 300, "seed": 0, "n_kernels": 20}


class ModelBase(Strict):
    """What every kind has: its name and an optional ``generate`` section."""

    kind: str
    generate: GenerateConfig | None = Field(
        None, description="generate motions in synergy space with this model ({} for the defaults)")

    @model_validator(mode="before")
    @classmethod
    def _flat_defaults(cls, data: Any) -> Any:
        if isinstance(data, dict):
            return {k: v for k, v in data.items()
                    if k in cls.model_fields or k not in _FLAT_DEFAULTS or v != _FLAT_DEFAULTS[k]}
        return data

    @field_validator("n_synergies", check_fields=False)
    @classmethod
    def _positive(cls, v: int | str) -> int | str:
        if isinstance(v, int) and v < 1:
            raise ValueError(f"expected a positive number of synergies or 'auto', got {v}")
        return v


class _Counted(ModelBase):
    n_synergies: int | Literal["auto"] = Field(
        "auto", description="synergies used for the headline numbers; 'auto' = fewest reaching "
        "`variance_threshold` of the training variance")
    variance_threshold: float = Field(0.9, gt=0, le=1)


class PCAConfig(_Counted):
    """Postural synergies (seeds 002-004): PCA of posture or posture + velocity."""

    kind: Literal["pca"] = "pca"
    features: Features = Features.POSTURE
    standardize: bool = Field(False, description="scale every feature to unit variance "
                              "(training split) before the PCA; sensible for posture+velocity")
    sweep: SweepConfig | None = Field(
        None, description="error against the latent dimension on the validation split ({} for 1..14)")
    smoothness: SmoothnessConfig = Field(
        default_factory=SmoothnessConfig, description="posture features: seed 001's latent smoothness")


class MFPCAConfig(_Counted):
    """Multivariate functional PCA of the aligned motions (seed 004; needs the dataset's align)."""

    kind: Literal["mfpca"] = "mfpca"
    method: Literal["happ_greven", "stacked"] = Field(
        "happ_greven", description="Happ-Greven (univariate FPCA per joint, then PCA of the "
        "weighted scores) or the stacked FPCA seed 004 cites")
    weights: Literal["inverse_variance", "unit"] = Field(
        "inverse_variance", description="joint weights of the inner product")


class ManipulationConfig(_Counted):
    """Grasp synergies extended by manipulation synergies on the residual (seed 003)."""

    kind: Literal["manipulation"] = "manipulation"
    n_manipulation: int = Field(4, ge=1, description="manipulation synergies (seed 003: four object DoF)")


class VMPConfig(_Counted):
    """Via-point movement primitives per grasp type on n_synergies PCA synergies (seed 002)."""

    kind: Literal["vmp"] = "vmp"
    features: Literal["posture"] = Field(
        "posture", description="primitives on posture synergy trajectories only")
    standardize: bool = False
    n_kernels: int = Field(20, ge=1, description="Gaussian kernels of the shape modulation (seed 002: 20)")


class _Latent(ModelBase):
    features: Features = Features.POSTURE
    n_synergies: int | Literal["auto"] = Field("auto", description="the latent dimension (a number)")
    epochs: int = Field(300, ge=1, description="training epochs (seed 000: 300)")
    seed: int = Field(0, ge=0, description="seed of the initialisation and batching")
    smoothness: SmoothnessConfig = Field(
        default_factory=SmoothnessConfig, description="posture features: seed 001's latent smoothness")

    @model_validator(mode="after")
    def _latent(self) -> _Latent:
        if self.n_synergies == "auto":
            raise ValueError(f"n_synergies: expected the latent dimension (a number) for a {self.kind}, "
                             "got auto")
        return self


class NeuralConfig(_Latent):
    """Neural synergy spaces (seeds 000, 001): autoencoder, VAE, or VAE conditioned on grasp type
    and size."""

    kind: Literal["ae", "vae", "cvae"]
    hidden: list[int] = Field([128, 64], min_length=1, description="hidden layer widths (with the "
                              "latent layer, three layers in the encoder and the decoder)")
    sweep: SweepConfig | None = Field(
        None, description="ae / vae: error against the latent dimension on the validation split "
        "({} for 1..14)")

    @model_validator(mode="after")
    def _sweepable(self) -> NeuralConfig:
        if self.sweep is not None and self.kind == "cvae":
            raise ValueError("sweep: expected a model of kind pca, ae or vae, got cvae")
        return self


class GPLVMConfig(_Latent):
    """Bayesian GP-LVM baseline (seed 001, gpytorch)."""

    kind: Literal["gplvm"] = "gplvm"


def _kind_of(v: Any) -> str:
    if isinstance(v, dict):
        return str(v.get("kind", "pca"))
    return str(getattr(v, "kind", "pca"))


def model_config_type(configs: dict[str, type[ModelBase]]) -> Any:
    """The union of ``configs`` (kind -> class) keyed on ``kind`` (default ``pca``)."""
    members = tuple(Annotated[cls, Tag(name)] for name, cls in configs.items())
    return Annotated[Union[members], Discriminator(_kind_of)]  # noqa: UP007 (a runtime tuple)
