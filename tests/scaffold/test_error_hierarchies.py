"""One exception hierarchy per package: every error a package defines or raises is its own.

A caller catches a whole package with its root error (``ClamrError``,
``RobotError``, ``MapError``) and still tells faults apart by type.  Checked
here for the packages whose hierarchies are complete; ``shop`` has its own
checks where it is maintained.
"""

from __future__ import annotations

import ast
import builtins
import importlib
import inspect
import pkgutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

#: package -> (module holding the root error, root error's name)
ROOTS = {
    "clamr": ("clamr.errors", "ClamrError"),
    "robot": ("robot.errors", "RobotError"),
    "warehouse_maps": ("warehouse_maps.errors", "MapError"),
    "workstation": ("workstation.errors", "WorkstationError"),
}

#: Builtin exceptions a package may raise itself, and why.
BUILTIN_RAISES_ALLOWED = {
    "SystemExit": "a console script's exit status",
    "KeyboardInterrupt": "SIGTERM takes Ctrl-C's path (clamr.interrupted), and a demo that passed Ctrl-C on to its "
                         "child ends as interrupted once the child has gone, so the same clean-up runs",
    "AttributeError": "a module __getattr__ must raise it for a name it does not have, and an immutable "
                      "object's __setattr__ for any name",
}

_BUILTIN_EXCEPTIONS = {
    name for name, value in vars(builtins).items() if inspect.isclass(value) and issubclass(value, BaseException)
}


def _modules(package: str) -> list[str]:
    root = importlib.import_module(package)
    names = [package]
    names += [info.name for info in pkgutil.walk_packages(root.__path__, f"{package}.") if "__main__" not in info.name]
    return names


@pytest.mark.parametrize("package", sorted(ROOTS))
def test_every_exception_a_package_defines_derives_from_its_root(package: str) -> None:
    module_name, root_name = ROOTS[package]
    root = getattr(importlib.import_module(module_name), root_name)
    outside: list[str] = []
    seen = 0
    for name in _modules(package):
        module = importlib.import_module(name)
        for cls in vars(module).values():
            if inspect.isclass(cls) and issubclass(cls, BaseException) and cls.__module__ == name:
                seen += 1
                if not issubclass(cls, root):
                    outside.append(f"{name}.{cls.__qualname__}")
    assert seen >= 5, f"expected {package} to define its errors, found {seen}"
    assert outside == [], f"expected every error of {package} under {root_name}, found {outside}"


@pytest.mark.parametrize("package", ["clamr", "robot", "warehouse_maps", "workstation"])
def test_a_package_raises_only_its_own_errors(package: str) -> None:
    found: list[str] = []
    for path in sorted((ROOT / package).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.Raise) or node.exc is None:
                continue
            exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
            name = exc.id if isinstance(exc, ast.Name) else None
            if name in _BUILTIN_EXCEPTIONS and name not in BUILTIN_RAISES_ALLOWED:
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}: raise {name}")
    assert found == []
