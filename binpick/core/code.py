"""Which of the project's source files decide a result: import closures and their hashes.

A stage's code dependencies (dvc.yaml, through the `config` stage's code identity files),
a proposer's identity (`binpick.proposals.identity`) and the keys of computed-once results
(`binpick.core.memo`) all hash the same thing: a module and every `binpick` module it imports,
directly or through another (imports inside functions included). Paths are relative to the
project root (`PROJECT`), e.g. `binpick/trial/suction.py` or `stages/trial.py`.
"""

import ast
import functools
import hashlib
from collections.abc import Iterable, Iterator
from pathlib import Path

PROJECT = Path(__file__).resolve().parents[2]  # the project root: binpick/ and stages/ lie in it


def _statements(node: ast.AST) -> Iterator[ast.stmt]:
    """Every statement under `node`, at any depth (in function bodies, branches, handlers and
    cases too), without visiting the expressions, where no import can stand."""
    for field in ("body", "orelse", "finalbody", "handlers", "cases"):
        for child in getattr(node, field, ()):
            if isinstance(child, ast.stmt):
                yield child
            yield from _statements(child)


def imported_modules(source: str, path: str) -> list[str]:
    """The `binpick` modules (paths relative to the project root) that the Python `source` of
    the file `path` imports; a name imported from a package that is not a module file of it
    (`from binpick.trial import ATTACHED`) is the package's `__init__.py`."""
    imported = []
    for node in _statements(ast.parse(source, filename=path)):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "binpick":
            base = node.module.replace(".", "/")
            if (PROJECT / base).is_dir():
                modules = [f"{base}/{alias.name}.py" for alias in node.names]
                imported += [m for m in modules if (PROJECT / m).is_file()]
                if not all((PROJECT / m).is_file() for m in modules):
                    imported.append(f"{base}/__init__.py")
            else:
                imported.append(f"{base}.py")
        elif isinstance(node, ast.Import):
            imported += [a.name.replace(".", "/") + ".py" for a in node.names if a.name.split(".")[0] == "binpick"]
    return [m for m in imported if (PROJECT / m).is_file()]


@functools.cache
def module_imports(name: str) -> tuple[str, ...]:
    """`imported_modules` of the module `name` (a path relative to the project root), parsed once."""
    return tuple(imported_modules((PROJECT / name).read_text(), name))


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


def sources_sha256(modules: Iterable[str]) -> str:
    """SHA-256 of the named files' bytes, in the given order (paths relative to the project root)."""
    digest = hashlib.sha256()
    for name in modules:
        digest.update((PROJECT / name).read_bytes())
    return digest.hexdigest()


def code_sha256(module: str, value_only: frozenset[str] = frozenset()) -> str:
    """SHA-256 of `module`'s import closure (`module_closure`): what changes when any code it runs changes."""
    return sources_sha256(module_closure(module, value_only))


def code_identity(script: str) -> dict:
    """What code a stage script runs, as the code stage writes it for DVC (`data/code/<stage>.json`,
    the dependency of the stages that run it): each module of its import closure with the
    SHA-256 of its bytes. It changes exactly when one of those files does."""
    return {
        "script": script,
        "modules": {name: hashlib.sha256((PROJECT / name).read_bytes()).hexdigest() for name in module_closure(script)},
    }
