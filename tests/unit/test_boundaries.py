"""The house's walls, followed through every import: the pure core reaches no MAVLink, sockets, files or clocks, not
even through another of our modules; companion never imports sitl or studies; pymavlink stays in companion.mavlink.

The guard parses our own modules (no import is executed), follows ``companion.*`` imports transitively, relative
ones included (and the packages a module's import runs: ``companion/nav/__init__.py`` for ``companion.nav.x``), and
collects every module outside ``companion`` that the closure imports. Imports under ``if TYPE_CHECKING:`` are
annotations only and are not followed. A violation is reported with the chain of imports that leads to it.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = "companion"

# The pure core: modules and packages (a package means every module in it).
CORE = ["companion.types", "companion.geo", "companion.core", "companion.engage", "companion.schedule",
        "companion.sink", "companion.nav", "companion.guidance", "companion.config", "companion.params",
        "companion.factory", "companion.errors"]
CORE_FORBIDDEN = {
    "pymavlink", "serial", "socket", "select", "selectors", "ssl", "time", "datetime", "threading", "asyncio",
    "multiprocessing", "concurrent", "random", "secrets", "os", "io", "pathlib", "shutil", "tempfile", "glob",
    "tomllib", "tomli", "json", "csv", "sqlite3", "subprocess", "signal", "logging.handlers", "sitl", "studies",
    "companion.mavlink", "companion.service", "companion.cli", "companion.config_file", "companion.nmea",
}
EVERYWHERE_FORBIDDEN = {"sitl", "studies"}


def module_file(root: Path, name: str) -> Path | None:
    """The file of one of our modules (a package's ``__init__.py``), or None if ``name`` is not a module of ours."""
    base = root.joinpath(*name.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _runtime_nodes(tree: ast.AST) -> Iterator[ast.AST]:
    """Every node, except the bodies of ``if TYPE_CHECKING:`` blocks."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            stack.extend(node.orelse)
            continue
        stack.extend(ast.iter_child_nodes(node))


def imported_names(root: Path, module: str, path: Path) -> set[str]:
    """Absolute names of the modules a module imports (``from a import b`` gives ``a``, and ``a.b`` if a module)."""
    is_package = path.name == "__init__.py"
    names: set[str] = set()
    for node in _runtime_nodes(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = module.split(".") if is_package else module.split(".")[:-1]
                parts = parts[: len(parts) - (node.level - 1)]
                base = ".".join(parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            names.add(base)
            for alias in node.names:
                if module_file(root, f"{base}.{alias.name}") is not None:
                    names.add(f"{base}.{alias.name}")
    return names


def _with_parents(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[: i + 1]) for i in range(len(parts))]


def closure(root: Path, start: str, package: str = PACKAGE) -> dict[str, list[str]]:
    """Every module reached from ``start`` (ours and others), each with the chain of imports that reaches it."""
    chains: dict[str, list[str]] = {start: [start]}
    todo = [start]
    while todo:
        module = todo.pop()
        path = module_file(root, module)
        if path is None:
            continue
        for name in sorted(imported_names(root, module, path)):
            for reached in _with_parents(name) if name.split(".")[0] == package else [name]:
                if reached not in chains:
                    chains[reached] = [*chains[module], reached]
                    if module_file(root, reached) is not None and reached.split(".")[0] == package:
                        todo.append(reached)
    return chains


def violations(chains: dict[str, list[str]], forbidden: set[str]) -> list[str]:
    bad = [name for name in chains for f in forbidden if name == f or name.startswith(f + ".")]
    return sorted(" -> ".join(chains[name]) for name in bad)


def modules_under(root: Path, spec: str) -> list[str]:
    """A module, or every module of a package."""
    path = root.joinpath(*spec.split("."))
    if path.is_dir():
        return sorted(".".join(p.relative_to(root).with_suffix("").parts).removesuffix(".__init__")
                      for p in path.rglob("*.py"))
    return [spec]


CORE_MODULES = [m for spec in CORE for m in modules_under(ROOT, spec)]
ALL_MODULES = modules_under(ROOT, PACKAGE)


@pytest.mark.parametrize("module", CORE_MODULES)
def test_the_core_reaches_no_io_no_clock_and_no_link(module: str) -> None:
    assert violations(closure(ROOT, module), CORE_FORBIDDEN) == []


@pytest.mark.parametrize("module", CORE_MODULES)
def test_the_core_opens_no_file(module: str) -> None:
    for name in closure(ROOT, module):
        path = module_file(ROOT, name)
        if path is not None and name.startswith(PACKAGE):
            assert "open(" not in path.read_text(encoding="utf-8"), name


@pytest.mark.parametrize("module", ALL_MODULES)
def test_companion_never_imports_sitl_or_studies(module: str) -> None:
    assert violations(closure(ROOT, module), EVERYWHERE_FORBIDDEN) == []


@pytest.mark.parametrize("module", [m for m in ALL_MODULES if not m.startswith("companion.mavlink")])
def test_pymavlink_is_imported_only_in_the_mavlink_package(module: str) -> None:
    path = module_file(ROOT, module)
    assert path is not None
    assert not [n for n in imported_names(ROOT, module, path) if n.split(".")[0] == "pymavlink"]


def test_the_config_types_are_apart_from_the_file_reader() -> None:
    reader = closure(ROOT, "companion.config_file")
    assert "tomllib" in reader and "companion.config" in reader  # the reader reads, and uses the pure types
    assert violations(closure(ROOT, "companion.config"), {"tomllib", "pathlib"}) == []


def _plant(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def test_the_guard_catches_a_violation_three_imports_away(tmp_path: Path) -> None:
    _plant(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/core.py": "from . import helper\n",  # relative
        "pkg/helper.py": "from pkg.sub import deep\n",  # from-import of a submodule
        "pkg/sub/__init__.py": "",
        "pkg/sub/deep.py": "def f():\n    import socket\n    return socket\n",  # lazy, inside a function
        "pkg/clean.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import socket\nimport math\n",
    })
    assert violations(closure(tmp_path, "pkg.core", "pkg"), {"socket"}) == [
        "pkg.core -> pkg.helper -> pkg.sub.deep -> socket"]
    assert violations(closure(tmp_path, "pkg.clean", "pkg"), {"socket"}) == []  # annotations only


def test_the_guard_runs_a_packages_init(tmp_path: Path) -> None:
    _plant(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/a.py": "import pkg.nav.b\n",
        "pkg/nav/__init__.py": "from .. import c\n",  # importing pkg.nav.b runs pkg/nav/__init__.py
        "pkg/nav/b.py": "",
        "pkg/c.py": "import time\n",
    })
    assert violations(closure(tmp_path, "pkg.a", "pkg"), {"time"}) == ["pkg.a -> pkg.nav -> pkg.c -> time"]
