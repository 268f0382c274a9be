"""The declarative stage definitions (``stages/pipeline.yaml``) and their expansion."""

from __future__ import annotations

import dataclasses
import importlib.resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from synpipe.errors import ConfigError

if TYPE_CHECKING:  # the CLI reads the stage specs at start, without the config's pydantic
    from synpipe.config import PipelineConfig

SPEC_FILE = "pipeline.yaml"


@dataclasses.dataclass(frozen=True)
class StageSpec:
    name: str
    module: str
    help: str
    foreach: tuple[str, ...]
    inputs: dict[str, str]
    params: tuple[str, ...]
    outputs: tuple[str, ...]
    when: str | None = None  # config key: an instance exists only where it is set
    vars: tuple[tuple[str, str], ...] = ()  # extra names: var -> config key holding its value
    #: input name -> "module:function": ``function(path)`` lists the other files that ``file:``
    #: input is made of (a xacro's includes, a URDF's meshes); their hashes are in the key too
    input_files: tuple[tuple[str, str], ...] = ()
    #: "registry.module:config key": the registry's ``code_modules(value of the key)`` are code of
    #: the instance too (the adapter of a model's kind), beside ``module``
    plugin: str | None = None
    #: (config key, keys left out): every key under the config key is a param too (a model's whole
    #: section but the keys only other stages read), so a new field needs no edit here
    subtrees: tuple[tuple[str, tuple[str, ...]], ...] = ()


@dataclasses.dataclass(frozen=True)
class InputRef:
    """One input of a stage instance: raw files or upstream outputs."""

    name: str
    raw_dataset: str | None = None  # "raw:{dataset}"
    file_key: str | None = None  # "file:<config key>": the file a config key names (or none)
    file_path: str | None = None
    file_deps: str | None = None  # "module:function" listing the files a file: input is made of
    upstream: tuple[str, ...] = ()  # instance ids
    file: str = ""  # output file name of the upstream instances
    many: bool = False  # a "*" reference: a list of (instance, path)


@dataclasses.dataclass(frozen=True)
class Instance:
    """A stage applied to one dataset / (dataset, model) / the whole pipeline."""

    id: str
    stage: StageSpec
    vars: dict[str, str]
    inputs: tuple[InputRef, ...]
    params: dict[str, Any]
    #: modules besides the stage's whose import closure is the instance's code (``plugin``)
    code_modules: tuple[str, ...] = ()

    @property
    def upstream(self) -> set[str]:
        return {u for ref in self.inputs for u in ref.upstream}


def spec_path() -> Path:
    """The stage definitions shipped in the package (``stages/pipeline.yaml`` links to it)."""
    return Path(str(importlib.resources.files("synpipe.stages").joinpath(SPEC_FILE)))


def load_specs(path: Path | None = None) -> list[StageSpec]:
    data = yaml.safe_load((path or spec_path()).read_text())
    return [
        StageSpec(
            name=s["name"], module=s["module"], help=s.get("help", ""),
            foreach=tuple(s.get("foreach", [])), inputs=dict(s.get("inputs", {})),
            params=tuple(p for p in s.get("params", []) if isinstance(p, str)),
            subtrees=tuple((str(p["subtree"]), tuple(p.get("except", []))) for p in s.get("params", [])
                           if isinstance(p, dict)),
            outputs=tuple(s.get("outputs", [])),
            when=s.get("when"), vars=tuple((str(k), str(v)) for k, v in (s.get("vars") or {}).items()),
            plugin=s.get("plugin"),
            input_files=tuple((str(k), str(v)) for k, v in (s.get("input_files") or {}).items()),
        )
        for s in data["stages"]
    ]


def instance_id(stage: str, vars: dict[str, str]) -> str:
    return stage if not vars else f"{stage}:{'/'.join(vars.values())}"


def lookup(cfg: dict[str, Any], dotted: str) -> Any:
    node: Any = cfg
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            raise ConfigError(f"stage parameter {dotted!r} is not a config key")
        node = node[part]
    return node


def _is_set(data: dict[str, Any], dotted: str) -> bool:
    try:
        return lookup(data, dotted) is not None
    except ConfigError:
        return False


def expand(specs: list[StageSpec], cfg: PipelineConfig) -> list[Instance]:
    """Every stage instance of the pipeline, in run order (upstream first).

    A stage with ``when: <key>`` has instances only where that config key is set (ingest
    for datasets with a ``raw`` folder, retarget for those with a ``retarget`` section);
    ``vars: {name: <key>}`` makes a config value usable in the input references, and an
    input ``"a:{dataset}/f | b:{dataset}/f"`` is the first alternative whose instance exists.
    """
    data = cfg.model_dump(mode="json")
    out: list[Instance] = []
    combos_of: dict[str, list[dict[str, str]]] = {}
    for spec in specs:  # every instance first: an input may name a later stage's instance
        combos: list[dict[str, str]] = [{}]
        if "dataset" in spec.foreach:
            combos = [{"dataset": d} for d in cfg.datasets]
        if "model" in spec.foreach:
            combos = [{**c, "model": m} for c in combos for m in cfg.datasets[c["dataset"]].models]
        if spec.when is not None:
            combos = [c for c in combos if _is_set(data, spec.when.format(**c))]
        combos_of[spec.name] = combos
    by_stage = {name: [instance_id(name, c) for c in combos] for name, combos in combos_of.items()}
    ids = {i for group in by_stage.values() for i in group}
    for spec in specs:
        insts = []
        for vars in combos_of[spec.name]:
            extra = {k: str(lookup(data, key.format(**vars))) for k, key in spec.vars}
            refs = []
            for name, alternatives in spec.inputs.items():
                ref = _choose(alternatives, {**vars, **extra}, ids, spec.name, name)
                src, _, rest = ref.partition(":")
                if src == "raw":
                    refs.append(InputRef(name=name, raw_dataset=rest))
                    continue
                if src == "file" and not rest:  # "none": an optional input that is absent
                    refs.append(InputRef(name=name, file_key="", file_path=None))
                    continue
                if src == "file":
                    value = lookup(data, rest)
                    refs.append(InputRef(name=name, file_key=rest,
                                         file_path=None if value is None else str(value),
                                         file_deps=dict(spec.input_files).get(name)))
                    continue
                inst_part, _, fname = rest.rpartition("/")
                if _is_many(inst_part):  # "*": every instance; "{dataset}/*": every one of a dataset
                    head = "" if inst_part == "*" else f"{instance_id(src, {'dataset': inst_part[:-2]})}/"
                    ups = tuple(i for i in by_stage[src] if i.startswith(head))
                    refs.append(InputRef(name=name, upstream=ups, file=fname, many=True))
                else:
                    refs.append(InputRef(name=name, upstream=(_upstream_id(src, inst_part),), file=fname))
            params = {p.format(**vars): lookup(data, p.format(**vars)) for p in spec.params}
            for key, left_out in spec.subtrees:
                node = lookup(data, key.format(**vars))
                if not isinstance(node, dict):
                    raise ConfigError(f"stage {spec.name}: parameter section {key!r} is not a section")
                params.update({f"{key.format(**vars)}.{k}": v for k, v in sorted(node.items())
                               if k not in left_out})
            params = dict(sorted(params.items())) if spec.subtrees else params
            insts.append(Instance(id=instance_id(spec.name, vars), stage=spec, vars=vars,
                                  inputs=tuple(refs), params=params,
                                  code_modules=_plugin_modules(spec, data, vars)))
        out.extend(insts)
    return _upstream_first(out)


def _plugin_modules(spec: StageSpec, data: dict[str, Any], vars: dict[str, str]) -> tuple[str, ...]:
    """The modules a ``plugin: "registry:key"`` stage runs for this instance (its model kind's
    adapter): ``registry.code_modules(value of key)``; a key with ``*`` takes every value there
    (the report: the adapters of every model's kind)."""
    if spec.plugin is None:
        return ()
    import importlib

    registry, _, key = spec.plugin.partition(":")
    code_modules = importlib.import_module(registry).code_modules
    values = _values_at(data, key.format(**vars).split("."))
    return tuple(sorted({m for v in values for m in code_modules(str(v))}))


def _values_at(node: Any, parts: list[str]) -> list[Any]:
    """The values at a dotted key whose ``*`` parts stand for every key at that level (the kinds of
    every model: ``datasets.*.models.*.kind``)."""
    if not parts:
        return [node]
    if not isinstance(node, dict):
        return []
    head, rest = parts[0], parts[1:]
    if head == "*":
        return [v for k in sorted(node) for v in _values_at(node[k], rest)]
    if head not in node:
        raise ConfigError(f"stage parameter {'.'.join(parts)!r} is not a config key")
    return _values_at(node[head], rest)


def _upstream_first(instances: list[Instance]) -> list[Instance]:
    """The instances in spec order, except that each comes after everything it reads (a stable
    topological order: a retarget of generated motions runs after their generate)."""
    done: set[str] = set()
    left = list(instances)
    ordered: list[Instance] = []
    while left:
        i = next((k for k, inst in enumerate(left) if inst.upstream <= done), None)
        if i is None:
            raise ConfigError(f"expected stage inputs without a cycle, got one through {left[0].id}")
        inst = left.pop(i)
        ordered.append(inst)
        done.add(inst.id)
    return ordered


def _is_many(inst_part: str) -> bool:
    """``*`` (every instance of the stage) or ``<dataset>/*`` (every one of that dataset)."""
    return inst_part == "*" or (inst_part.endswith("/*") and "/" not in inst_part[:-2])


def _upstream_id(stage: str, inst_part: str) -> str:
    return instance_id(stage, dict(zip(("dataset", "model"), inst_part.split("/"), strict=False)))


def _choose(alternatives: str, vars: dict[str, str], ids: set[str], stage: str, name: str) -> str:
    """The first of ``"a | b | ..."`` that is not an upstream reference to a missing instance
    (``none``: no input, the stage gets None)."""
    options = [a.strip().format(**vars) for a in alternatives.split("|")]
    for ref in options:
        if ref == "none":
            return "file:"
        src, _, rest = ref.partition(":")
        inst_part = rest.rpartition("/")[0]
        if src in ("raw", "file") or _is_many(inst_part) or _upstream_id(src, inst_part) in ids:
            return ref
    raise ConfigError(f"stage {stage}: input {name!r}: expected one of {options} to exist, got none")


def downstream_of(instances: list[Instance], roots: set[str]) -> set[str]:
    """``roots`` and every instance that depends on one of them."""
    hit = set(roots)
    for inst in instances:  # run order: upstream first
        if inst.upstream & hit:
            hit.add(inst.id)
    return hit
