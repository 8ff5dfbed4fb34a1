"""The house's walls: the core touches no MAVLink, sockets, files or clocks; companion never imports sitl."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CORE = ["companion/types.py", "companion/geo.py", "companion/core.py", "companion/engage.py", "companion/nav",
        "companion/guidance"]
CORE_FORBIDDEN = {"pymavlink", "companion.mavlink", "companion.service", "companion.cli", "sitl", "socket",
                  "serial", "time", "datetime", "select", "threading", "asyncio", "random"}


def files(spec: str) -> list[Path]:
    p = ROOT / spec
    return sorted(p.rglob("*.py")) if p.is_dir() else [p]


def imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def hits(names: set[str], forbidden: set[str]) -> set[str]:
    return {n for n in names for f in forbidden if n == f or n.startswith(f + ".")}


@pytest.mark.parametrize("path", [p for spec in CORE for p in files(spec)], ids=lambda p: str(p.relative_to(ROOT)))
def test_core_imports_no_io_and_no_clock(path: Path) -> None:
    assert not hits(imports(path), CORE_FORBIDDEN)
    text = path.read_text(encoding="utf-8")
    assert "open(" not in text


@pytest.mark.parametrize("path", files("companion"), ids=lambda p: str(p.relative_to(ROOT)))
def test_companion_never_imports_sitl(path: Path) -> None:
    assert not hits(imports(path), {"sitl"})


@pytest.mark.parametrize("path", [p for p in files("companion") if "mavlink" not in p.parts],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_pymavlink_stays_in_the_mavlink_package(path: Path) -> None:
    assert not hits(imports(path), {"pymavlink"})


def test_the_guard_itself_sees_imports() -> None:
    assert "companion.mavlink.dialect" in imports(ROOT / "companion/mavlink/link.py")
    assert hits({"pymavlink.dialects"}, {"pymavlink"})
