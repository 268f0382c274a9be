"""Hash of the code a stage runs: its module and every synpipe module it imports.

joblib.Memory hashes one function and DVC only the files listed as dependencies, so
both miss a change in a helper.  Here the stage module is parsed, its ``synpipe``
imports followed transitively (static ``ast`` analysis, nothing is executed), and
each module contributes the hash of its AST dump, so comments, blank lines and
formatting do not invalidate a cache while any change to code does.  The versions
of the third-party distributions those modules import are part of the hash too:
upgrading numpy or scikit-learn can change results.

Reference data a module reads at run time is part of its code: a module that assigns a
literal tuple of paths to ``__reference_files__`` (relative to
:func:`synpipe.fsutil.reference_dir`, ``shared/data/real/reference``) adds each file's
content hash (``data:<path>``, or ``absent``) to every closure it is in, so a new URDF or
table in ``../shared`` reruns what was computed from the old one.  A path ending in ``/`` is a
folder: the hashes of every file under it (a hand's collision meshes).  Files that ship in the
package beside a module and that it reads at run time (the report's templates) are declared
the same way, as ``__package_files__`` (paths relative to the module's folder), and enter as
``<module>:<path>``.
"""

from __future__ import annotations

import ast
import functools
import importlib.metadata
import importlib.util
import inspect
import json
import sys
from pathlib import Path

from synpipe.engine.hashing import hash_bytes, hash_json

PACKAGE = "synpipe"


@functools.cache
def _package_root(top: str) -> Path | None:
    try:
        spec = importlib.util.find_spec(top)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    return Path(next(iter(spec.submodule_search_locations)))


@functools.cache
def _module_file(name: str) -> Path | None:
    """Source file of a module of a package, found on disk without importing anything.

    (``importlib.util.find_spec`` of a submodule imports its parents, which would
    pull numpy, h5py, matplotlib ... into a run that only checks the cache.)
    """
    top, *rest = name.split(".")
    root = _package_root(top)
    if root is None:
        return None
    base = root.joinpath(*rest)
    for cand in (base.with_suffix(".py") if rest else None, base / "__init__.py"):
        if cand is not None and cand.is_file():
            return cand
    return None


def _reference_files(tree: ast.Module, name: str = "__reference_files__") -> list[str]:
    """The literal ``__reference_files__ = ("a/b.urdf", ...)`` (or another ``name``) of a module,
    in order."""
    for node in tree.body:
        if (isinstance(node, (ast.Assign, ast.AnnAssign))
                and any(isinstance(t, ast.Name) and t.id == name
                        for t in (node.targets if isinstance(node, ast.Assign) else [node.target]))):
            try:
                value = ast.literal_eval(node.value) if node.value is not None else ()
            except ValueError:
                return []
            return [str(v) for v in value] if isinstance(value, (tuple, list)) else []
    return []


def _imported_names(tree: ast.Module, module: str, is_pkg: bool) -> list[str]:
    """Every dotted name an import statement of ``tree`` names (``from a import b``: a, a.b)."""
    out: list[str] = []
    package = module if is_pkg else module.rpartition(".")[0]
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                prefix = ".".join(base)
                mod = f"{prefix}.{node.module}" if node.module else prefix
            else:
                mod = node.module or ""
            names = [mod] + [f"{mod}.{a.name}" for a in node.names]
        out.extend(names)
    return out


def _imports(names: list[str], module: str) -> tuple[set[str], set[str]]:
    """Modules of synpipe (or of the module's own package) and third-party names imported."""
    ours: set[str] = set()
    theirs: set[str] = set()
    for n in names:
        top = n.split(".")[0]
        if top in (PACKAGE, module.split(".")[0]):
            if _module_file(n) is not None:
                ours.add(n)
        elif top and top not in sys.stdlib_module_names and top != "__future__":
            theirs.add(top)
    return ours, theirs


#: source digest -> (AST digest, imported names) of modules parsed in this or an earlier run
#: (:func:`load_memo`): parsing and dumping the ~60 modules of a pipeline cost 0.6 s of CPU
#: per run; keyed by the source bytes (with the module's name, which resolves relative imports,
#: and the interpreter's version), so an edited file is parsed again, nothing is trusted by its
#: time stamp, and a key is the same whether its parse came from the memo or not
_MEMO: dict[str, tuple[str, list[str], list[str], list[str]]] = {}
_USED: set[str] = set()  # the entries this process looked up (only these are saved)
_MEMO_VERSION = 3


def _parsed(name: str, path: Path) -> tuple[str, list[str], list[str], list[str]]:
    src = path.read_bytes()
    is_pkg = path.name == "__init__.py"
    # the interpreter's version too: ``ast.dump`` of the same source differs between versions
    key = hash_bytes(f"{sys.version}\0{name}\0{int(is_pkg)}\0".encode() + src)
    hit = _MEMO.get(key)
    if hit is None:
        tree = ast.parse(src, filename=str(path))
        hit = (hash_bytes(ast.dump(tree, include_attributes=False).encode()),
               _imported_names(tree, name, is_pkg), _reference_files(tree),
               _reference_files(tree, "__package_files__"))
        _MEMO[key] = hit
    _USED.add(key)
    return hit


def load_memo(path: Path) -> None:
    """Add the parses an earlier run saved at ``path`` (:func:`save_memo`); a missing or
    unreadable file is an empty memo."""
    try:
        data = json.loads(path.read_text())
        if data.get("version") == _MEMO_VERSION:
            _MEMO.update({k: (str(d), [str(n) for n in names], [str(f) for f in files],
                              [str(f) for f in own])
                          for k, (d, names, files, own) in data["modules"].items()})
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass


def save_memo(path: Path) -> None:
    """Write the parses this process used to ``path`` (atomically), for the next run; the
    entries of edited-away sources drop out."""
    from synpipe.fsutil import atomic_write_text

    used = {k: _MEMO[k] for k in sorted(_USED)}
    try:  # only a speed-up: a full disk here costs the next run 0.6 s, and says so nowhere
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(path, json.dumps({"version": _MEMO_VERSION, "modules": used}) + "\n")
    except OSError:
        pass


@functools.cache
def _module_digest(name: str) -> tuple[str, frozenset[str], frozenset[str], tuple[str, ...],
                                       tuple[tuple[str, str], ...]]:
    path = _module_file(name)
    if path is None:
        return "", frozenset(), frozenset(), (), ()
    digest, names, files, own = _parsed(name, path)
    ours, theirs = _imports(names, name)
    # a module's parent packages run on import too
    parts = name.split(".")
    ours |= {".".join(parts[:i]) for i in range(1, len(parts))}
    ours.discard(name)
    package = tuple((rel, _file_digest(path.parent / rel)) for rel in own)
    return digest, frozenset(ours), frozenset(theirs), tuple(files), package


def _file_digest(path: Path) -> str:
    try:
        return hash_bytes(path.read_bytes())
    except OSError:
        return "absent"


#: folder digests by (folder, every file's name, size and mtime): a folder of meshes is hashed
#: once, not at every stage instance whose closure holds it; a changed file changes the key
_FOLDER_MEMO: dict[tuple[str, tuple[tuple[str, int, int], ...]], str] = {}


def _data_digest(rel: str) -> str:
    """Content hash of a reference file, or of every file under a folder (``rel`` ending in
    ``/``: the hashes by relative name); ``absent`` where there is none."""
    from synpipe.fsutil import reference_dir

    path = reference_dir() / rel
    if not rel.endswith("/"):
        return _file_digest(path)
    if not path.is_dir():
        return "absent"
    try:
        files = sorted(p for p in path.rglob("*") if p.is_file())
        sig = tuple((p.relative_to(path).as_posix(), st.st_size, st.st_mtime_ns)
                    for p in files for st in (p.stat(),))
        key = (str(path), sig)
        hit = _FOLDER_MEMO.get(key)
        if hit is None:
            hit = _FOLDER_MEMO[key] = hash_json({name: hash_bytes(p.read_bytes())
                                                 for (name, _, _), p in zip(sig, files, strict=True)})
        return hit
    except OSError:
        return "absent"


@functools.cache
def _distributions() -> dict[str, list[str]]:
    """Top-level import name -> the distributions that provide it, as
    ``importlib.metadata.packages_distributions()``: the names a distribution's ``top_level.txt``
    declares, else the importable names at the top of its ``RECORD`` (packages, modules and
    extension modules: Python 3.11's inference counts ``.py`` files only).  The ``RECORD`` is read
    as text: the standard library makes a ``PackagePath`` of every line (32 000 here), which cost
    0.5 of the 1.3 CPU-s of a run that finds everything cached (under cProfile)."""
    out: dict[str, list[str]] = {}
    for dist in importlib.metadata.distributions():
        # as the standard library: the declared names as they are, else the importable names
        # of the files' top level
        tops = set((dist.read_text("top_level.txt") or "").split())
        if not tops:
            for line in (dist.read_text("RECORD") or "").splitlines():
                path = line.split(",", 1)[0].strip('"')
                first, sep, _ = path.partition("/")
                tops.add(first if sep else (inspect.getmodulename(path) or path))
            tops = {t for t in tops if t and "." not in t and t != "__pycache__"}
        name = dist.metadata["Name"]
        for top in sorted(tops):
            out.setdefault(top, []).append(name)
    return out


@functools.cache
def _dist_version(top: str) -> str:
    dists = _distributions().get(top, [])
    out = []
    for d in sorted(set(dists)):
        try:
            out.append(f"{d}=={importlib.metadata.version(d)}")
        except importlib.metadata.PackageNotFoundError:
            pass
    return ",".join(out)


def code_closure(module: str) -> dict[str, str]:
    """Digest of every module in the import closure of ``module``.

    Returns
    -------
    dict
        ``{"synpipe.x": digest, ..., "dist:numpy": "numpy==2.x", ..., "data:robot_hands/...":
        digest}``, sorted.
    """
    seen: dict[str, str] = {}
    third: set[str] = set()
    data: set[str] = set()
    todo = [module]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        digest, ours, theirs, files, package = _module_digest(name)
        if not digest:
            continue
        seen[name] = digest
        for rel, file_digest in package:  # the module's own data files (templates): its code
            seen[f"{name}:{rel}"] = file_digest
        third |= theirs
        data |= set(files)
        todo.extend(sorted(ours - seen.keys()))
    for top in sorted(third):
        seen[f"dist:{top}"] = _dist_version(top)
    for rel in sorted(data):
        seen[f"data:{rel}"] = _data_digest(rel)
    return dict(sorted(seen.items()))


def code_hash(*modules: str) -> tuple[str, dict[str, str]]:
    """The hash of the union of the import closures of ``modules`` (a stage's module, and the
    adapter of the model kind a (dataset, model) instance runs), and that union."""
    closure: dict[str, str] = {}
    for m in modules:
        closure.update(code_closure(m))
    closure = dict(sorted(closure.items()))
    return hash_json(closure), closure


def clear_caches() -> None:
    """Forget parsed modules (tests edit code between runs)."""
    _package_root.cache_clear()
    _module_file.cache_clear()
    _module_digest.cache_clear()
    _MEMO.clear()
    _USED.clear()
    _FOLDER_MEMO.clear()
