"""The Python API: read a recording, load an exported model, run a pipeline (docs/python-api.md).

``import synpipe`` stays cheap: these names are attributes of the package loaded on first use
(``synpipe.read``, ``synpipe.load_model``, ``synpipe.run``, ``synpipe.Result``), and each imports
only what it needs.  Nothing here prints unless asked (``run(..., verbose=True)``); every error
caused by the input is a :class:`synpipe.errors.SynpipeError`, as on the command line.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from synpipe.errors import ConfigError, FormatError, StageError

if TYPE_CHECKING:
    import numpy as np
    import pandas as pd

    from synpipe.config import PipelineConfig
    from synpipe.core.pca import PosturalSynergies
    from synpipe.core.vmp import VMP
    from synpipe.engine.runner import Outcome
    from synpipe.recording import Recording

__all__ = ["Result", "SynergyPrimitives", "load_model", "read", "read_all", "run"]


# ----------------------------------------------------------------------------- reading


def read_all(path: Path | str, format: str | None = None, **options: Any) -> list[Recording]:
    """Every recording in ``path`` (a file, or a ROS 2 bag folder), its format sniffed unless
    ``format`` names a reader; ``options`` go to the reader (``topic="/glove/raw"``).

    Raises
    ------
    FormatError
        No reader claims the file, or it is malformed (the message names the file and line).
    """
    from synpipe.io.registry import read_any

    return read_any(path, format, options or None)


def read(path: Path | str, format: str | None = None, **options: Any) -> Recording:
    """The one recording in ``path`` (see :func:`read_all`, which returns all of a file that holds
    several, such as a bag or an MVNX file with more than one subject).

    Returns
    -------
    Recording
        ``joint_names``, ``time`` (s), ``values`` (frames x joints, in ``units``), ``meta``.
    """
    recs = read_all(path, format, **options)
    if len(recs) != 1:
        raise FormatError(f"{path}: expected one recording, got {len(recs)}; synpipe.read_all(path) "
                          "returns them all")
    return recs[0]


# ----------------------------------------------------------------------------- models


@dataclasses.dataclass
class SynergyPrimitives:
    """A fitted ``vmp`` model: the PCA synergy space and a via-point movement primitive per grasp
    type, in the first ``n_synergies`` synergies.

    Attributes
    ----------
    synergies : PosturalSynergies
        The posture PCA cut to ``n_synergies`` components (``transform`` gives the primitives'
        coordinates, ``inverse_transform`` the joint angles).
    primitives : dict of str -> VMP
        Grasp type -> its primitive (:class:`synpipe.core.vmp.VMP`).
    joint_names : list of str
    export : dict
        The exported JSON document itself.
    """

    synergies: PosturalSynergies
    primitives: dict[str, VMP]
    joint_names: list[str]
    export: dict[str, Any]

    def transform(self, X: np.ndarray) -> np.ndarray:
        return self.synergies.transform(X)

    def inverse_transform(self, A: np.ndarray) -> np.ndarray:
        return self.synergies.inverse_transform(A)

    def trajectory(self, grasp_type: str, **kwargs: Any) -> Recording:
        """One grasp of ``grasp_type``'s primitive, decoded to the joints and clipped to the joint
        limits: :func:`synpipe.models.vmp.primitive_trajectory` (``start``, ``goal``, ``via``,
        ``tau``, ``n_steps``, ``joint_space``), as ``synpipe generate --primitive`` writes it."""
        from synpipe.models.vmp import primitive_trajectory

        return primitive_trajectory(self.export, grasp_type, **kwargs)


def _pca(doc: Mapping[str, Any], k: int | None = None) -> PosturalSynergies:
    import numpy as np

    from synpipe.core.pca import PosturalSynergies

    k = int(doc["n_synergies"]) if k is None else k
    return PosturalSynergies.from_arrays(
        mean=np.asarray(doc["mean"], dtype=np.float64), scale=np.asarray(doc["scale"], dtype=np.float64),
        components=np.asarray(doc["components"], dtype=np.float64)[:k],
        explained_variance=np.asarray(doc["explained_variance"], dtype=np.float64)[:k],
        explained_variance_ratio=np.asarray(doc["explained_variance_ratio"], dtype=np.float64)[:k])


def _torch_model(source: Path | bytes, what: str) -> Any:
    from synpipe.extras import require

    require("neural", what)
    from synpipe.io.torch_models import load_torch_model

    return load_torch_model(source)


def _from_export(path: Path, doc: dict[str, Any]) -> Any:
    """The estimator of an exported model JSON (by its ``format``)."""
    from synpipe.errors import DataError

    fmt = doc.get("format")
    try:
        if fmt == "synpipe-synergies/1":
            from synpipe.core.pca import PosturalSynergies

            return PosturalSynergies.from_json(doc)
        if fmt == "synpipe-mfpca/1":
            from synpipe.core.mfpca import MFPCA

            return MFPCA.from_json(doc)
        if fmt == "synpipe-manipulation-synergies/1":
            from synpipe.core.manipulation import ManipulationSynergies

            return ManipulationSynergies.from_json(doc)
        if fmt == "synpipe-synergy-primitives/1":
            from synpipe.core.vmp import VMP
            from synpipe.models.vmp import load_primitive_export

            doc = load_primitive_export(path)
            return SynergyPrimitives(_pca(doc), {t: VMP.from_json(v) for t, v in doc["primitives"].items()},
                                     [str(j) for j in doc["joint_names"]], doc)
        if fmt == "synpipe-neural-synergies/1":
            # the report's models/<dataset>.<model>.pt beside the JSON; a fit's model.json has its
            # model.npz beside it instead (the same torch state)
            what = f"{path}: a {doc.get('kind')} model"
            if path.with_suffix(".pt").is_file():
                return _torch_model(path.with_suffix(".pt"), what)
            if (path.parent / "model.npz").is_file():
                return _from_npz(path.parent / "model.npz")
            raise FormatError(f"{path}: expected its weights beside it ({path.with_suffix('.pt').name}, as "
                              "the report exports them), got no such file")
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, DataError):
            raise FormatError(f"{path}: {exc}") from None
        raise FormatError(f"{path}: expected a complete {fmt} export, got {type(exc).__name__}: "
                          f"{exc}") from None
    from synpipe.core.pca import EXPORT_FORMAT

    raise FormatError(f"{path}: expected a synpipe model export (format {EXPORT_FORMAT} or a sibling), got "
                      f"format {fmt!r}")


def _from_npz(path: Path) -> Any:
    """The estimator of a fit's ``model.npz`` (:mod:`synpipe.io.model_store`)."""
    import numpy as np

    from synpipe.io.model_store import load_model as load_artifact

    art = load_artifact(path)
    if art.kind == "pca":
        from synpipe.models.pca import model_from_npz

        return model_from_npz(art)
    if art.kind == "mfpca":
        from synpipe.core.mfpca import MFPCA

        return MFPCA.from_json(json.loads(str(art["mfpca_json"])))
    if art.kind == "manipulation":
        from synpipe.core.manipulation import ManipulationSynergies

        return ManipulationSynergies.from_json(json.loads(str(art["model_json"])))
    if "torch_state" in art.arrays:
        return _torch_model(np.asarray(art["torch_state"]).tobytes(), f"{path}: a {art.kind} model")
    if (path.parent / "model.json").is_file():  # a vmp fit: its export beside it
        return load_model(path.parent / "model.json")
    raise FormatError(f"{path}: a {art.kind} model: expected its model.json beside it, got none")


def load_model(path: Path | str) -> Any:
    """The fitted estimator of an exported model.

    ``path`` is what the report exports (``reports/<name>/models/<dataset>.<model>.json``, and
    the ``.pt`` beside a neural model's JSON), or a fit's own ``model.json`` / ``model.npz``.

    Returns
    -------
    estimator
        By kind: ``pca`` :class:`~synpipe.core.pca.PosturalSynergies`, ``mfpca``
        :class:`~synpipe.core.mfpca.MFPCA` (both scikit-learn transformers: ``transform`` /
        ``inverse_transform``); ``manipulation``
        :class:`~synpipe.core.manipulation.ManipulationSynergies`; ``vmp``
        :class:`SynergyPrimitives`; ``ae`` / ``vae`` / ``cvae``
        :class:`~synpipe.core.vae.SynergyAE` and ``gplvm``
        :class:`~synpipe.core.gplvm.SynergyGPLVM` (``transform`` / ``inverse_transform``; these
        need the ``neural`` extra).

    Raises
    ------
    FormatError
        Not a synpipe model, or an incomplete one.
    MissingExtraError
        A neural model without torch installed (names the extra to install).
    """
    path = Path(path)
    if not path.is_file():
        raise FormatError(f"{path}: expected a model file (.json, .pt or .npz), got "
                          f"{'a folder' if path.is_dir() else 'nothing there'}")
    suffix = path.suffix.lower()
    if suffix == ".pt":
        return _torch_model(path, f"{path}: a neural model")
    if suffix == ".npz":
        return _from_npz(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FormatError(f"{path}: expected a synpipe model export (JSON), got an unreadable file "
                          f"({exc})") from None
    if not isinstance(doc, dict):
        raise FormatError(f"{path}: expected a JSON object (a synpipe model export), got "
                          f"{type(doc).__name__}")
    return _from_export(path, doc)


# ----------------------------------------------------------------------------- running


@dataclasses.dataclass
class Result:
    """What :func:`run` did and wrote.

    Attributes
    ----------
    name : str
        The pipeline's name (``reports/<name>/``).
    report_dir : Path
        ``reports/<name>/`` in the workspace.
    metrics : DataFrame
        ``metrics.parquet``: one row per (dataset, model, split, metric, n_synergies, ...), long
        format (docs/metrics.md); empty where the report wrote none (every model dropped).
    quality : DataFrame
        ``quality.parquet``: one verdict per check (``status`` ok / warn / fail, ``message``).
    paths : list of Path
        Every file of the report (index.html, the tables, figures, model exports), sorted.
    outcomes : list of Outcome
        One per stage instance: ``id``, ``state`` (ran / skipped / dropped), ``reason``, ``seconds``.
    config : PipelineConfig
        The config that ran (paths resolved against the workspace).
    lock_file : Path
        ``<name>.lock.json``: the cache keys and raw-file hashes of the run.
    notes : list of str
        What the default config for ``raw`` decided (formats, joint sets); empty for a config.
    """

    name: str
    report_dir: Path
    metrics: pd.DataFrame
    quality: pd.DataFrame
    paths: list[Path]
    outcomes: list[Outcome]
    config: PipelineConfig
    lock_file: Path
    notes: list[str] = dataclasses.field(default_factory=list)

    @property
    def failed(self) -> pd.DataFrame:
        """The quality checks that failed (rows of :attr:`quality`)."""
        return self.quality[self.quality["status"] == "fail"]

    def model_paths(self) -> list[Path]:
        """The exported models (``models/<dataset>.<model>.json``), for :func:`load_model`."""
        return [p for p in self.paths if p.parent == self.report_dir / "models" and p.suffix == ".json"]


def pipeline_config(config: Path | str | Mapping[str, Any] | None, raw: Path | str | None,
                    name: str | None, workspace: Path, overrides: dict[str, Any],
                    sets: list[str]) -> tuple[PipelineConfig, list[str]]:
    """The validated config of a run, as :func:`run` and ``synpipe run`` build it: ``raw``'s default
    pipeline (with its notes), or ``config`` (a file or a mapping; None: the workspace's default,
    :func:`synpipe.demo.config.default_config`) with ``name``, ``overrides`` and the ``--set`` items
    ``sets`` applied; paths not yet resolved against the workspace."""
    from synpipe.config import default_config_for, load_config

    if config is not None and raw is not None:
        raise ConfigError("run: expected config= or raw=, got both")
    if raw is not None:
        if not name:
            raise ConfigError("run: raw= expected name= for the outputs (reports/NAME/), got none")
        data, notes = default_config_for(Path(raw), name, workspace)
        return load_config(data=data, overrides=overrides, sets=sets), notes
    if name:
        overrides = {**overrides, "name": name}
    if isinstance(config, Mapping):
        return load_config(data=dict(config), overrides=overrides, sets=sets), []
    if config is None:
        from synpipe.demo.config import default_config

        config = default_config(workspace)
    return load_config(Path(config), overrides=overrides, sets=sets), []


def _table(path: Path) -> Any:
    """A report's table, or an empty one where the report wrote none (no rows: every model dropped)."""
    import pandas as pd

    return pd.read_parquet(path) if path.is_file() else pd.DataFrame()


def run(config: Path | str | Mapping[str, Any] | None = None, *, raw: Path | str | None = None,
        name: str | None = None, workspace: Path | str = ".", force: Sequence[str] = (),
        on_error: str | None = None, jobs: int | None = None, sets: Sequence[str] = (),
        executor: str | None = None, verbose: bool = False) -> Result:
    """Run a pipeline (every stage whose inputs, params or code changed) and read its report.

    Parameters
    ----------
    config : path or mapping, optional
        A pipeline YAML file, or its content as a dict; default the workspace's
        ``configs/demo.yaml`` or the ``data/raw/demo/synpipe.yaml`` that ``synpipe demo`` writes.
    raw : path, optional
        Instead of a config: the default pipeline on this folder of recordings (each sub-folder
        with recordings a dataset), as ``synpipe run --raw``; needs ``name``.
    name : str, optional
        The outputs go to ``reports/<name>/``; overrides the config's name.
    workspace : path
        The project folder holding ``data/`` and ``reports/`` (relative paths of the config are
        relative to it; ``raw`` is relative to the current folder).
    force, on_error, jobs, sets, executor
        As the command line's ``--force``, ``--on-error``, ``--jobs``, ``--set`` (``KEY=VALUE``
        items, e.g. ``["split.seed=1"]``), ``--executor`` (``"serial"``: one stage at a time in
        this process).
    verbose : bool
        Print the run's progress (the command line's output); default silent.

    Returns
    -------
    Result

    Raises
    ------
    SynpipeError
        A bad config, an unreadable recording, a stage that cannot run (with ``on_error="fail"``),
        a missing extra (:class:`synpipe.extras.MissingExtraError`).
    """
    from rich.console import Console

    from synpipe.engine.executor import refuse_in_a_starting_worker, resolve_executor
    from synpipe.engine.runner import Pipeline, Workspace

    refuse_in_a_starting_worker()
    ws_root = Path(workspace)
    overrides: dict[str, Any] = {}
    if on_error is not None:
        overrides["on_error"] = on_error
    if jobs is not None:
        overrides["jobs"] = jobs
    cfg, notes = pipeline_config(config, raw, name, ws_root, overrides, list(sets))
    cfg = cfg.resolve_paths(ws_root)
    if executor is not None:
        resolve_executor(executor)
    console = Console(quiet=not verbose, highlight=False, soft_wrap=True, emoji=False)
    ws = Workspace(ws_root, console=console)
    with ws.exclusive(wait=True):
        outcomes = Pipeline(cfg, ws, executor=executor).run(force=list(force))
    report = ws.root / "reports" / cfg.name
    if not any(o.id == "report" and o.state in ("ran", "skipped") for o in outcomes):
        dropped = [f"{o.id}: {o.reason}" for o in outcomes if o.state == "dropped"]
        raise StageError(f"run: expected the report in {report}, got none written (dropped: "
                         f"{'; '.join(dropped) or 'none'})")
    return Result(name=cfg.name, report_dir=report,
                  metrics=_table(report / "metrics.parquet"), quality=_table(report / "quality.parquet"),
                  paths=sorted(p for p in report.rglob("*") if p.is_file()),
                  outcomes=outcomes, config=cfg, lock_file=ws.lock_path(cfg.name), notes=notes)
