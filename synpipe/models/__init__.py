"""The model-kind registry: every synergy model kind is an adapter module registered here.

Like the reader registry (:mod:`synpipe.io.registry`), one line per kind; unlike it, the
adapters are named by module, not imported: a stage looks the kind up (:func:`adapter`) and
imports only that kind's module, and the runner adds only that module's import closure to the
code key of a (dataset, model) instance (:func:`code_modules`).  So editing the VAE, or
upgrading torch, leaves every PCA fit fresh, and a PCA-only run never imports torch.

An adapter module provides, as plain functions of a :class:`~synpipe.engine.context.StageContext`:

- ``fit(ctx, mc)``: fit on the training split and write ``model.npz`` (with ``kind``),
  ``model.json`` and ``coefficients.h5``; ``mc`` is the model's config section;
- ``evaluate(ctx, z)``: the metrics of the fitted model (``z`` its ``model.npz``), written as
  ``metrics.parquet`` and ``example.npz``;
- ``generate(ctx, z, recs, gc, lo, hi)`` where :attr:`KindSpec.generates`: either the list of
  :class:`synpipe.models._generated.Generated` motions (the stage writes and compares them) or
  None when the adapter wrote the stage's outputs itself;
- ``sweep(mc, Xtr, Xval, dims, map_dims)`` where :attr:`KindSpec.sweeps`: the validation
  reconstructions at every latent dimension, and the epochs each was trained for (None: no
  training); ``map_dims(fn, dims)`` runs independent per-dimension work as the stage's map
  (tasks on the cluster).

and, for the report stage, optionally:

- ``export(folder, m, model_npz)``: files beside the model's JSON export (a neural model's ``.pt``);
- ``matlab(m, z)``: the fields of the model's MAT-file (``m`` its ``model.json``, ``z`` its
  ``model.npz`` as :func:`synpipe.io.model_store.load_model` reads it), in SynGrasp's conventions
  (``S`` with synergies as columns, ``qm``; ``docs/exports.md``); a kind without it gets the
  common fields and a note;
- ``report(rc, dataset, models)``: figures and tables of the dataset's models of this adapter
  (:class:`synpipe.models._report.ReportContext`);
- ``report_generated(rc, summary, ex)``: figures of the generated motions; returns None where
  there is no common motion figure, else what its caption, labels and x label say (``{}``: the
  defaults).

Which inputs a kind needs beyond the recordings (the aligned tensor for MFPCA) are the stage's
optional inputs (``stages/pipeline.yaml``); the adapter says so with a clear error when absent.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import sys
from types import ModuleType

from synpipe.errors import ConfigError
from synpipe.models.configs import (
    GPLVMConfig,
    ManipulationConfig,
    MFPCAConfig,
    ModelBase,
    NeuralConfig,
    PCAConfig,
    VMPConfig,
)


@dataclasses.dataclass(frozen=True)
class KindSpec:
    """A registered model kind.

    Attributes
    ----------
    name : str
        The config's ``kind``.
    module : str
        The adapter module (``fit``, ``evaluate`` and, where the kind has them, ``generate``
        and ``sweep``).
    config : type
        The pydantic class of the kind's config section (:mod:`synpipe.models.configs`):
        a key it does not have is an error.
    generates, sweeps : bool
        Whether the adapter has ``generate`` / ``sweep`` (a kind that sweeps has ``features``).
    needs : tuple of str
        Dataset sections the kind needs (``align``: the aligned motions).
    extras : tuple of str
        The optional dependencies its adapter imports (:data:`synpipe.extras.EXTRAS`: ``neural``);
        a config naming the kind without them is refused before anything runs.
    description : str
        One line for the README and ``synpipe inspect``.
    """

    name: str
    module: str
    config: type[ModelBase]
    generates: bool = False
    sweeps: bool = False
    needs: tuple[str, ...] = ()
    description: str = ""
    extras: tuple[str, ...] = ()


KINDS: dict[str, KindSpec] = {}


def register(spec: KindSpec) -> KindSpec:
    """Add a model kind (a later registration of the same name replaces the earlier); the
    config accepts it from then on."""
    KINDS[spec.name] = spec
    config = sys.modules.get("synpipe.config")
    if config is not None and hasattr(config, "refresh_model_kinds"):
        config.refresh_model_kinds()
    return spec


def unregister(name: str) -> None:
    """Remove a model kind (a test's toy kind)."""
    KINDS.pop(name, None)
    config = sys.modules.get("synpipe.config")
    if config is not None and hasattr(config, "refresh_model_kinds"):
        config.refresh_model_kinds()


def kind_spec(name: str) -> KindSpec:
    """The registered kind ``name``; a ConfigError naming the closest one otherwise."""
    spec = KINDS.get(name)
    if spec is None and name in BROKEN:
        raise ConfigError(f"model kind {name!r}: its plugin did not load ({BROKEN[name]})")
    if spec is None:
        close = difflib.get_close_matches(name, list(KINDS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ConfigError(f"model kind: expected one of {', '.join(KINDS)}, got {name!r}{hint}")
    return spec


def adapter(name: str) -> ModuleType:
    """The adapter module of kind ``name`` (imported on first use)."""
    return importlib.import_module(kind_spec(name).module)


def code_modules(name: str) -> tuple[str, ...]:
    """The modules whose import closure is the code of a (dataset, model) instance of kind ``name``
    besides its stage's module (the runner adds them to its code key)."""
    return (kind_spec(name).module,)


register(KindSpec("pca", "synpipe.models.pca", PCAConfig, generates=True, sweeps=True,
                  description="postural synergies (seeds 002-004): PCA of posture or posture + velocity"))
register(KindSpec("mfpca", "synpipe.models.mfpca", MFPCAConfig, generates=True, needs=("align",),
                  description="multivariate functional PCA of the aligned motions (seed 004)"))
register(KindSpec("manipulation", "synpipe.models.manipulation", ManipulationConfig, generates=True,
                  description="grasp synergies extended by manipulation synergies (seed 003)"))
register(KindSpec("vmp", "synpipe.models.vmp", VMPConfig, generates=True,
                  description="via-point movement primitives per grasp type (seed 002)"))
for _kind, _what in (("ae", "autoencoder synergy space (seed 000)"),
                     ("vae", "variational autoencoder synergy space (seed 000)"),
                     ("cvae", "conditional VAE on grasp type and size (seed 001)"),
                     ("gplvm", "Bayesian GP-LVM baseline (seed 001)")):
    register(KindSpec(_kind, "synpipe.models.neural", GPLVMConfig if _kind == "gplvm" else NeuralConfig,
                      generates=True, sweeps=_kind in ("ae", "vae"), description=_what,
                      extras=("neural",)))


#: entry point group a package outside synpipe registers its kinds under:
#: ``[project.entry-points."synpipe.model_kinds"] mykind = "mypackage.adapter:SPEC"`` (a KindSpec)
ENTRY_POINTS = "synpipe.model_kinds"
#: kinds whose entry point failed to load: name -> why (said when a config names them)
BROKEN: dict[str, str] = {}


def _load_entry_points() -> None:
    """Register the kinds installed packages declare: every process that imports the registry (a
    Dask worker too) sees the same kinds, unlike a ``register`` call at run time."""
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINTS):
        try:
            spec = ep.load()
            if not isinstance(spec, KindSpec):
                raise TypeError(f"expected a KindSpec, got {type(spec).__name__}")
            register(spec)
        except Exception as exc:  # noqa: BLE001 - a broken plugin must not break synpipe itself
            BROKEN[ep.name] = f"entry point {ep.value}: {type(exc).__name__}: {exc}"


_load_entry_points()
