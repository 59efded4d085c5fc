"""The shape of the library and the stage scripts: short functions, no helper that only tests use,
and the code linted and formatted by ruff."""

import ast
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from tests.conftest import PROJECT

MODULES = sorted([*(PROJECT / "binpick").glob("*/[!_]*.py"), *(PROJECT / "stages").glob("*.py")])
MAX_FUNCTION_LINES = 60
# Used only by a benchmark, which is the documented way to measure it (docs/benchmarks.md).
BENCHMARK_ONLY = {
    "many_weights_f1": "benchmarks/scorer_speed.py",
    "frame_files": "benchmarks/serve_load.py",  # the default data's frames as pick requests
}


def functions(path: Path) -> list[ast.FunctionDef]:
    return [
        node
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
    ]


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PROJECT)))
def test_no_function_is_longer_than_60_lines(path: Path) -> None:
    assert functions(path), f"{path} defines no function: is the module list right?"
    long = [
        f"{f.name} ({f.end_lineno - f.lineno + 1} lines)"
        for f in functions(path)
        if f.end_lineno - f.lineno + 1 > MAX_FUNCTION_LINES
    ]
    assert not long, f"{path.relative_to(PROJECT)}: split {', '.join(long)} into named helpers"


def test_every_top_level_helper_is_used_by_the_code_not_only_by_tests() -> None:
    sources = {p: p.read_text() for folder in ("binpick", "stages") for p in (PROJECT / folder).rglob("*.py")}
    words = Counter(word for text in sources.values() for word in re.findall(r"\w+", text))
    unused = {}
    for path in MODULES:
        tree = ast.parse(sources[path])
        names = [n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef)) and n.name != "main"]
        for name in names:
            uses = words[name] - 1  # less its definition
            if uses == 0 and name not in BENCHMARK_ONLY:
                unused[name] = str(path.relative_to(PROJECT))
    assert len(MODULES) > 30, "is the module list right?"
    assert not unused, f"helpers used by no code (only by tests, or not at all): {unused}"
    for name, benchmark in BENCHMARK_ONLY.items():
        assert re.search(rf"\b{name}\b", (PROJECT / benchmark).read_text()), f"{benchmark} no longer uses {name}"


def module_constants(path: Path) -> list[tuple[str, str]]:
    """The (name, value's source) of each upper-case name a module assigns at its top level."""
    return [
        (node.targets[0].id, ast.unparse(node.value))
        for node in ast.parse(path.read_text()).body
        if isinstance(node, ast.Assign)
        and len(node.targets) == 1
        and isinstance(node.targets[0], ast.Name)
        and node.targets[0].id.isupper()
    ]


# The code that imports from one place: the library and its stage scripts; the tests (from tests.conftest);
# the benchmark scripts (from benchmarks/arguments.py). Each holds one project root, for example.
CODE_FAMILIES = {"library and stages": ("binpick", "stages"), "tests": ("tests",), "benchmarks": ("benchmarks",)}


@pytest.mark.parametrize("folders", CODE_FAMILIES.values(), ids=CODE_FAMILIES.keys())
def test_no_constant_is_defined_twice(folders: tuple[str, ...]) -> None:
    defined: dict[tuple[str, str], list[str]] = {}
    for path in sorted(p for folder in folders for p in (PROJECT / folder).rglob("*.py")):
        for constant in module_constants(path):
            defined.setdefault(constant, []).append(str(path.relative_to(PROJECT)))
    assert len(defined) > 10, "is the module list right?"
    twice = {f"{name} = {value}": paths for (name, value), paths in defined.items() if len(paths) > 1}
    assert not twice, f"constants defined in more than one module (import them from one): {twice}"


@pytest.mark.parametrize("command", [["check"], ["format", "--check"]], ids=["lint", "format"])
def test_the_code_passes_ruff(command: list[str]) -> None:
    """pyproject.toml's [tool.ruff] rules: `ruff check --fix . && ruff format .` repairs most findings."""
    ruff = Path(sys.executable).with_name("ruff")
    assert ruff.is_file(), f"ruff is not installed beside {sys.executable}: pip install -e '.[test]' (make check does)"
    result = subprocess.run([str(ruff), *command, "--no-cache", str(PROJECT)], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]


# The library's packages in the order its imports run: a package imports only those before it.
LAYERS = ("core", "data", "hardware", "synth", "proposals", "scoring", "picking", "trial", "shift", "report", "service")


def test_imports_run_one_way() -> None:
    """Each package imports only the packages before it in LAYERS (the command line, binpick/__main__.py,
    any); the report reads trials only through binpick/trial/__init__.py, which imports no pybullet."""
    from binpick.core.code import module_imports

    for module in sorted((PROJECT / "binpick").rglob("*.py")):
        name = module.relative_to(PROJECT).as_posix()
        parts = name.split("/")
        if len(parts) < 3:
            continue
        allowed = set(LAYERS[: LAYERS.index(parts[1]) + 1])
        imported = {m.split("/")[1] for m in module_imports(name) if m.count("/") > 1}
        assert imported <= allowed, (name, sorted(imported - allowed))
        if parts[1] == "report":
            assert {m for m in module_imports(name) if m.startswith("binpick/trial/")} <= {"binpick/trial/__init__.py"}
    assert "import pybullet" not in (PROJECT / "binpick" / "trial" / "__init__.py").read_text()
