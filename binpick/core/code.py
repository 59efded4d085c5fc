"""Which of the project's source files decide a result: import closures and their hashes.

A stage's code dependencies (dvc.yaml, through the `config` stage's code identity files),
a proposer's identity (`binpick.proposals.identity`) and the keys of computed-once results
(`binpick.core.memo`) all hash the same thing: a module and every `binpick` module it imports,
directly or through another (imports inside functions included); the keys leave out the store
and its key code (`STORE_MODULES`) and name the libraries outside the project that those modules
import (`closure_libraries`). Paths are
relative to the project root (`PROJECT`), e.g. `binpick/trial/suction.py` or `stages/trial.py`.
"""

import ast
import functools
import hashlib
import json
import os
import sys
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from binpick.core.memo import Memo

PROJECT = Path(__file__).resolve().parents[2]  # the project root: binpick/ and stages/ lie in it
# The store of results computed once and its keys: they decide where a result is kept, never what it is.
STORE_MODULES = frozenset({"binpick/core/code.py", "binpick/core/memo.py"})


@dataclass(frozen=True)
class ImportStatement:
    """One import statement of a module: `from <module> import <names>` (`is_from`, with its
    relative `level`; `module` None for `from . import x`) or `import <names>`, and whether it
    stands inside a function (an import on demand)."""

    is_from: bool
    module: str | None
    level: int
    names: tuple[str, ...]
    in_function: bool


def _import_nodes(node: ast.AST, in_function: bool = False) -> Iterator[ImportStatement]:
    """The import statements under `node`, at any depth (in branches, handlers, cases and
    function bodies), without visiting the expressions, where no import can stand."""
    for field in ("body", "orelse", "finalbody", "handlers", "cases"):
        for child in getattr(node, field, ()):
            if isinstance(child, ast.Import | ast.ImportFrom):
                names = tuple(alias.name for alias in child.names)
                is_from = isinstance(child, ast.ImportFrom)
                module, level = (child.module, child.level) if is_from else (None, 0)
                yield ImportStatement(is_from, module, level, names, in_function)
            inside = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            yield from _import_nodes(child, inside)


def parsed_import_statements(source: bytes, name: str) -> tuple[ImportStatement, ...]:
    """Every import statement of the module source `source` (its path `name` for errors)."""
    return tuple(_import_nodes(ast.parse(source, filename=name)))


@functools.cache
def code_store() -> Memo:
    """The store of results computed once that keeps this module's results (parsed import
    statements, library versions), one per process: a store that cannot be written is reported once."""
    return Memo()


@functools.cache
def every_import_statement(name: str) -> tuple[ImportStatement, ...]:
    """The import statements of the module `name` (a path relative to the project root): parsed
    once per content, kept in the store of results computed once (`binpick.core.memo`) under the
    SHA-256 of its bytes, since parsing a stage's closure costs 0.3 s a process."""
    source = (PROJECT / name).read_bytes()
    fields = list(ImportStatement.__dataclass_fields__)  # what a stored statement holds
    key = {"source": hashlib.sha256(source).hexdigest(), "python": list(sys.version_info[:2]), "fields": fields}
    return code_store().get("import_statements", key, lambda: parsed_import_statements(source, name))


def import_statements(name: str, in_functions: bool = True) -> tuple[ImportStatement, ...]:
    """The import statements of the module `name`, inside functions too unless `in_functions` is False."""
    return tuple(s for s in every_import_statement(name) if in_functions or not s.in_function)


@functools.cache
def module_imports(name: str, in_functions: bool = True) -> tuple[str, ...]:
    """The `binpick` modules (paths relative to the project root) that the module `name` imports
    (`import_statements`); a name imported from a package that is not a module file of it
    (`from binpick.trial import ATTACHED`) is the package's `__init__.py`."""
    imported = []
    for node in import_statements(name, in_functions):
        if node.is_from and node.module and node.module.split(".")[0] == "binpick":
            base = node.module.replace(".", "/")
            if (PROJECT / base).is_dir():
                modules = [f"{base}/{alias}.py" for alias in node.names]
                imported += [m for m in modules if (PROJECT / m).is_file()]
                if not all((PROJECT / m).is_file() for m in modules):
                    imported.append(f"{base}/__init__.py")
            else:
                imported.append(f"{base}.py")
        elif not node.is_from:
            imported += [a.replace(".", "/") + ".py" for a in node.names if a.split(".")[0] == "binpick"]
    return tuple(m for m in imported if (PROJECT / m).is_file())


def imported_libraries(name: str) -> set[str]:
    """The top-level names of the modules outside `binpick` that the module `name` imports when it
    is imported (`numpy`, `cv2`, `json`; not inside functions); relative imports are left out."""
    names = set()
    for node in import_statements(name, in_functions=False):
        if node.is_from and node.module and not node.level:
            names.add(node.module.split(".")[0])
        elif not node.is_from:
            names |= {alias.split(".")[0] for alias in node.names}
    return names - {"binpick"}


@functools.cache
def module_closure(module: str, value_only: frozenset[str] = frozenset()) -> tuple[str, ...]:
    """`module` and every binpick module it imports, directly or through another, sorted;
    less the modules of `value_only` and what only they import (a schema whose values the
    caller hashes instead)."""
    found, todo = set(), [module]
    while todo:
        name = todo.pop()
        if name in found or name in value_only:
            continue
        found.add(name)
        todo += module_imports(name)
    return tuple(sorted(found))


@functools.cache
def closure_libraries(module: str) -> tuple[str, ...]:
    """`imported_libraries` of every binpick module that importing `module` loads (its imports at
    module level, followed through the modules they load), sorted. A library a function imports
    on demand, for a backend the configuration chooses (SAM's torch, Ray), is not in it: what
    decides a proposer's output is its identity's (`binpick.proposals.identity`)."""
    found, todo, names = set(), [module], set()
    while todo:
        name = todo.pop()
        if name not in found:
            found.add(name)
            names |= imported_libraries(name)
            todo += module_imports(name, in_functions=False)
    return tuple(sorted(names))


def sources_sha256(modules: Iterable[str]) -> str:
    """SHA-256 of the named files' bytes, in the given order (paths relative to the project root)."""
    digest = hashlib.sha256()
    for name in modules:
        digest.update((PROJECT / name).read_bytes())
    return digest.hexdigest()


def code_sha256(module: str, value_only: frozenset[str] = frozenset()) -> str:
    """SHA-256 of `module`'s import closure (`module_closure`): what changes when any code it runs changes."""
    return sources_sha256(module_closure(module, value_only))


def installed_metadata_folders() -> list[str]:
    """The metadata folder of every installed distribution (`<entry of sys.path>/numpy-2.4.6.dist-info`),
    sorted: what changes when a distribution is installed, upgraded or removed."""
    entries = (Path(entry) for entry in sys.path if entry and Path(entry).is_dir())
    folders = (e / name for e in entries for name in os.listdir(e) if name.endswith((".dist-info", ".egg-info")))
    return sorted(str(folder) for folder in folders)


@functools.cache
def distribution_providers() -> dict[str, list[str]]:
    """`importlib.metadata.packages_distributions()`, the distributions that provide each top-level
    module name. It reads every distribution's file list (0.3-0.5 s), so it is kept in the store of
    results computed once (`binpick.core.memo`) under `installed_metadata_folders()`."""
    return code_store().get("distribution_providers", installed_metadata_folders(), metadata.packages_distributions)


def installed_versions(libraries: tuple[str, ...]) -> dict[str, str]:
    """The installed version of every distribution that provides one of the top-level module
    names `libraries` and, recursively, of what it requires (extras left out), by canonical
    name. The standard library and what is not installed are not in it."""
    providers = distribution_providers()
    todo = [d for name in libraries for d in providers.get(name, ())]
    versions: dict[str, str] = {}
    while todo:
        name = canonicalize_name(todo.pop())
        if name in versions:
            continue
        try:
            distribution = metadata.distribution(name)
        except metadata.PackageNotFoundError:
            continue
        versions[name] = distribution.version
        requirements = (Requirement(line) for line in distribution.requires or ())
        todo += [r.name for r in requirements if r.marker is None or r.marker.evaluate({"extra": ""})]
    return dict(sorted(versions.items()))


@functools.cache
def library_versions(module: str) -> dict[str, str]:
    """`installed_versions` of the libraries whose code importing `module` loads
    (`closure_libraries`): what they require is read from every distribution's metadata (0.15 s),
    so it is kept in the store of results computed once under `installed_metadata_folders()`."""
    libraries = closure_libraries(module)
    key = {"installed": installed_metadata_folders(), "libraries": libraries}
    return code_store().get("library_versions", key, lambda: installed_versions(libraries))


@functools.cache
def code_and_libraries_sha256(module: str) -> str:
    """SHA-256 of `module`'s import closure (`code_sha256`, less `STORE_MODULES`) and of
    `library_versions(module)`: the code of a result computed once (`binpick.core.memo`), which
    changes when a project file or a library that computes it does, and not when a library it
    never runs is installed."""
    libraries = json.dumps(library_versions(module), sort_keys=True)
    return hashlib.sha256(f"{code_sha256(module, STORE_MODULES)}\n{libraries}".encode()).hexdigest()


def code_identity(script: str) -> dict:
    """What code a stage script runs, as the code stage writes it for DVC (`data/code/<stage>.json`,
    the dependency of the stages that run it): each module of its import closure with the
    SHA-256 of its bytes. It changes exactly when one of those files does."""
    return {
        "script": script,
        "modules": {name: hashlib.sha256((PROJECT / name).read_bytes()).hexdigest() for name in module_closure(script)},
    }
