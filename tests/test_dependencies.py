"""Every dependency pyproject.toml declares is used: imported by the code that needs it, or used as it says."""

from __future__ import annotations

import ast
import importlib.metadata
import re
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]

#: Dependencies that are used without being imported, and the file that shows the use.
NOT_IMPORTED = {
    # Dr.Jit's LLVM backend loads the wheel's libLLVM by path (harness.mitsuba.variant finds it).
    "karellen-llvm-core": (ROOT / "harness" / "mitsuba" / "variant.py", "karellen-llvm-core"),
    # The linter `make test` runs first.
    "ruff": (ROOT / "Makefile", "ruff check"),
}


def _name(requirement: str) -> str:
    """The distribution name of a requirement, normalised: ``dask[distributed]>=2024.1`` -> ``dask``."""
    return re.split(r"[\s\[<>=!~;]", requirement, maxsplit=1)[0].lower().replace("_", "-")


def _extras(requirement: str) -> list[str]:
    match = re.search(r"\[([^\]]+)\]", requirement)
    return [e.strip().lower() for e in match[1].split(",")] if match else []


def _imported_top_level(*folders: str) -> set[str]:
    names = set()
    for folder in folders:
        for path in (ROOT / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.Import):
                    names |= {alias.name.split(".")[0] for alias in node.names}
                elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    names.add(node.module.split(".")[0])
    return names


def _modules_of(distribution: str) -> set[str]:
    """The top-level modules an installed distribution provides, from its file list (packages and modules,
    extension modules such as OpenEXR's ``OpenEXR.cpython-311-….so`` included)."""
    modules = set()
    for file in importlib.metadata.distribution(distribution).files or ():
        top = file.parts[0]
        if len(file.parts) == 1:
            if top.endswith((".py", ".so", ".pyd")):
                modules.add(top.split(".")[0])
        elif not top.endswith((".dist-info", ".data")) and top not in ("__pycache__", "..") and top.isidentifier():
            modules.add(top)
    return modules


def _check(requirements: list[str], folders: tuple[str, ...]) -> list[str]:
    imported = _imported_top_level(*folders)
    unused = []
    for requirement in requirements:
        for name in [_name(requirement), *_extras(requirement)]:
            if name in NOT_IMPORTED:
                file, use = NOT_IMPORTED[name]
                if use not in file.read_text():
                    unused.append(f"{name} (expected {use!r} in {file.relative_to(ROOT)})")
                continue
            modules = _modules_of(name)
            assert modules, f"{name} is declared but not installed"
            if not modules & imported:
                unused.append(f"{name} (provides {', '.join(sorted(modules))}; none imported in {', '.join(folders)})")
    return unused


def test_every_runtime_dependency_is_imported_by_the_package():
    assert _check(PROJECT["dependencies"], ("harness", "plugins")) == []


@pytest.mark.parametrize("extra", sorted(PROJECT["optional-dependencies"]))
def test_every_optional_dependency_is_used_by_the_tests_or_examples(extra):
    assert _check(PROJECT["optional-dependencies"][extra], ("tests", "examples", "harness")) == []


def test_the_check_finds_a_dependency_nothing_imports():
    # typer was declared once and never imported: the check must name such a dependency.
    assert _check(["numpy>=1", "colour-science"], ("plugins",)) == ["colour-science (provides colour; none imported "
                                                                    "in plugins)"]
