"""Who may import whom (docs/design.md, "Parts and who may import whom"), checked on the source.

Inside ``robot`` the parts are layered too (ROBOT_LAYERS): the INTERRAP
layers world <- bbl <- lpl <- cpl, the agents above them, then the
dashboard, the fleet, and the programs on top.  A part imports only parts
of lower layers, so the subpackages form a one-way graph and a new cycle
fails here.

Every module of every package is parsed with ``ast`` and every import in it
is resolved to the module it names: ``import``, ``from ... import``,
relative imports, imports inside functions and under ``if TYPE_CHECKING``,
and ``importlib.import_module``/``__import__`` with a literal name.  A call
of ``import_module`` with a computed name cannot be checked, so it is
allowed only where listed below with the reason.  Nothing is imported to
run the check: a boundary crossed only in a branch that never runs is
still found.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
OURS = ("clamr", "shop", "workstation", "robot", "warehouse_maps")

#: Packages of ours each package may import besides itself.
ALLOWED: dict[str, frozenset[str]] = {
    "clamr": frozenset(),
    "shop": frozenset(),
    "warehouse_maps": frozenset(),
    "workstation": frozenset({"clamr", "shop"}),
    "robot": frozenset({"clamr", "warehouse_maps", "shop"}),
}

#: (package, imported package) -> the only modules that may import it.
ONLY_IN: dict[tuple[str, str], frozenset[str]] = {
    # The robot carries shop for its onboard fallback planner and its plan validator only.
    ("robot", "shop"): frozenset({"robot.lpl.onboard"}),
}

#: Modules that call import_module with a computed name, and why that is safe.
DYNAMIC_ALLOWED: dict[str, str] = {
    "robot": "robot/__init__.py resolves its lazy names from its own _LAZY table "
    "(test_robot_lazy_names_are_its_own checks the table)",
}


#: robot's parts (a subpackage, or a top-level module), lowest layer first.  A part may import
#: parts of lower layers only; parts of one layer do not import each other.
ROBOT_LAYERS: tuple[frozenset[str], ...] = (
    frozenset({"errors", "stopping"}),
    frozenset({"caps", "comms", "world"}),
    frozenset({"bbl"}),
    frozenset({"lpl"}),
    frozenset({"cpl"}),
    frozenset({"layers"}),          # the one assembly of the layers, for both agents
    frozenset({"agent", "summary", "view"}),
    frozenset({"dashboard"}),
    frozenset({"fleet"}),
    frozenset({"process", "demo"}),
    frozenset({"cli"}),
    frozenset({"__main__", ""}),      # "" is robot/__init__.py (its lazy names reach robot.agent and robot.cli)
)


@dataclass(frozen=True)
class Import:
    """One import found in a source file; ``target`` is None for a computed name."""

    module: str
    path: Path
    line: int
    target: str | None


def _module_name(root: Path, path: Path) -> tuple[str, str]:
    """(module name, package it resolves relative imports against) of a source file."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
        return ".".join(parts), ".".join(parts)
    return ".".join(parts), ".".join(parts[:-1])


def _resolve(package: str, level: int, name: str | None, where: str) -> str:
    if level == 0:
        assert name is not None
        return name
    base = package.split(".")
    if level - 1 >= len(base):
        raise AssertionError(f"{where}: expected a relative import inside the package, found one above its top")
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def _is_dynamic_import(call: ast.Call) -> bool:
    func = call.func
    name = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else ""
    return name in ("import_module", "__import__")


def imports_of(root: Path, path: Path) -> list[Import]:
    """Every import in the file at ``path`` (under ``root``), resolved to absolute names."""
    module, package = _module_name(root, path)
    found: list[Import] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        where = f"{path.relative_to(root)}:{getattr(node, 'lineno', 0)}"
        if isinstance(node, ast.Import):
            found += [Import(module, path, node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(package, node.level, node.module, where)
            if node.module is None:  # from . import a, b: each name is a module of the package
                found += [Import(module, path, node.lineno, f"{base}.{alias.name}") for alias in node.names]
            else:
                found.append(Import(module, path, node.lineno, base))
        elif isinstance(node, ast.Call) and _is_dynamic_import(node):
            first = node.args[0] if node.args else None
            literal = isinstance(first, ast.Constant) and isinstance(first.value, str)
            target = first.value if literal else None  # type: ignore[union-attr]
            found.append(Import(module, path, node.lineno, target))
    return found


def violations(root: Path) -> list[str]:
    """Every import under ``root`` that crosses a boundary of ALLOWED, ONLY_IN or DYNAMIC_ALLOWED."""
    out: list[str] = []
    for package in OURS:
        for path in sorted((root / package).rglob("*.py")):
            for found in imports_of(root, path):
                where = f"{found.path.relative_to(root)}:{found.line}"
                if found.target is None:
                    if package not in DYNAMIC_ALLOWED:
                        out.append(f"{where}: {found.module} imports a module by a computed name")
                    continue
                top = found.target.split(".")[0]
                if top not in OURS or top == package:
                    continue
                if top not in ALLOWED[package]:
                    out.append(f"{where}: {found.module} imports {found.target}; {package} may not import {top}")
                elif (package, top) in ONLY_IN and found.module not in ONLY_IN[(package, top)]:
                    only = ", ".join(sorted(ONLY_IN[(package, top)]))
                    out.append(f"{where}: {found.module} imports {found.target}; only {only} may")
    return out


def _robot_part(module: str) -> str:
    """``robot.lpl.job`` -> ``lpl``, ``robot.agent`` -> ``agent``, ``robot`` -> ``""``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def robot_layer_violations(root: Path) -> list[str]:
    """Every import inside ``robot`` from one part to a part of its own or a higher layer of ROBOT_LAYERS."""
    rank = {part: i for i, layer in enumerate(ROBOT_LAYERS) for part in layer}
    out: list[str] = []
    for path in sorted((root / "robot").rglob("*.py")):
        for found in imports_of(root, path):
            if found.target is None or found.target.split(".")[0] != "robot":
                continue
            where = f"{found.path.relative_to(root)}:{found.line}"
            source, target = _robot_part(found.module), _robot_part(found.target)
            if source == target:
                continue
            unknown = [p for p in (source, target) if p not in rank]
            if unknown:
                out.append(f"{where}: expected robot parts of ROBOT_LAYERS, found {', '.join(unknown)}")
            elif rank[target] >= rank[source]:
                out.append(f"{where}: {found.module} imports {found.target}; robot.{source} is below or beside "
                           f"robot.{target}" if source else f"{where}: robot imports {found.target} beside it")
    return out


def test_every_package_keeps_to_its_imports() -> None:
    assert violations(ROOT) == []


def test_robot_parts_import_only_lower_layers() -> None:
    assert robot_layer_violations(ROOT) == []


def test_every_robot_part_has_a_layer() -> None:
    """A new subpackage or top-level module must be given its place (else the check reports it)."""
    parts = {p.stem if p.is_file() else p.name for p in (ROOT / "robot").iterdir()
             if (p.suffix == ".py" and p.stem != "__init__") or (p / "__init__.py").is_file()}
    placed = set().union(*ROBOT_LAYERS) - {""}
    assert parts == placed


def test_a_cycle_between_robot_parts_is_found(tmp_path: Path) -> None:
    """Real files: cpl importing the fleet (the cycle that was), a relative one, and allowed imports."""
    _write(tmp_path, "robot/__init__.py", "")
    _write(tmp_path, "robot/errors.py", "")
    _write(tmp_path, "robot/cpl/contract.py", (
        "from ..errors import FleetError\n"
        "from ..lpl.world_model import WorldModel\n"
        "from ..fleet import speech\n"                    # upward: the old cpl <-> fleet cycle
        "def offer():\n    from robot.fleet.layout import FleetLayout\n"
    ))
    _write(tmp_path, "robot/fleet/coordinator.py", "from ..cpl.fleet_speech import track_key\n")
    _write(tmp_path, "robot/dashboard/fleet.py", "from ..fleet.hub import FleetHub\n")
    _write(tmp_path, "robot/world/floor.py", "from robot.comms import peer\n")
    assert robot_layer_violations(tmp_path) == [
        "robot/cpl/contract.py:3: robot.cpl.contract imports robot.fleet; robot.cpl is below or beside robot.fleet",
        "robot/cpl/contract.py:5: robot.cpl.contract imports robot.fleet.layout; robot.cpl is below or beside "
        "robot.fleet",
        "robot/dashboard/fleet.py:1: robot.dashboard.fleet imports robot.fleet.hub; robot.dashboard is below or "
        "beside robot.fleet",
        "robot/world/floor.py:1: robot.world.floor imports robot.comms; robot.world is below or beside "
        "robot.comms",
    ]


@pytest.mark.parametrize("package", OURS)
def test_the_check_sees_the_package(package: str) -> None:
    # A check that parsed nothing would pass: every package has modules and imports.
    files = list((ROOT / package).rglob("*.py"))
    assert len(files) >= 3, package
    assert any(imports_of(ROOT, path) for path in files), package


def test_robot_and_workstation_never_import_each_other() -> None:
    assert "workstation" not in ALLOWED["robot"] and "robot" not in ALLOWED["workstation"]


def test_robot_lazy_names_are_its_own() -> None:
    import robot

    lazy = robot._LAZY  # type: ignore[attr-defined]
    assert lazy and all(target.split(".")[0] == "robot" for target in lazy.values()), lazy


def _write(root: Path, relative: str, text: str) -> None:
    path = root / relative
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")


def test_a_forbidden_import_is_found_wherever_it_hides(tmp_path: Path) -> None:
    """A tree of real files on disk, one forbidden import of each form, and a few allowed ones."""
    for package in OURS:
        _write(tmp_path, f"{package}/__init__.py", "")
    _write(tmp_path, "robot/lpl/__init__.py", "from . import onboard\n")
    _write(tmp_path, "robot/lpl/onboard.py", "import shop\nfrom ..bbl import names\n")
    _write(tmp_path, "robot/lpl/job.py", (
        "import clamr\n"
        "from warehouse_maps import load_map\n"
        "def plan():\n"
        "    from workstation.server import serve\n"       # function-level
        "    import shop.planner\n"                         # shop outside onboard
    ))
    _write(tmp_path, "robot/cli.py", "import importlib\nimportlib.import_module('workstation.cli')\n")
    _write(tmp_path, "workstation/pool.py", (
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n"
        "    from robot.agent import RobotAgent\n"
        "from clamr import Message\nfrom shop import find_plans\nfrom .errors import WorkstationError\n"
    ))
    _write(tmp_path, "warehouse_maps/loader.py", "from robot.world import World\nfrom .model import Node\n")
    _write(tmp_path, "clamr/aio.py", "import warehouse_maps.model as maps\n")
    _write(tmp_path, "shop/cli.py", "from importlib import import_module\nimport_module(name)\n")
    assert violations(tmp_path) == [
        "clamr/aio.py:1: clamr.aio imports warehouse_maps.model; clamr may not import warehouse_maps",
        "shop/cli.py:2: shop.cli imports a module by a computed name",
        "workstation/pool.py:3: workstation.pool imports robot.agent; workstation may not import robot",
        "robot/cli.py:2: robot.cli imports workstation.cli; robot may not import workstation",
        "robot/lpl/job.py:4: robot.lpl.job imports workstation.server; robot may not import workstation",
        "robot/lpl/job.py:5: robot.lpl.job imports shop.planner; only robot.lpl.onboard may",
        "warehouse_maps/loader.py:1: warehouse_maps.loader imports robot.world; warehouse_maps may not import robot",
    ]


def test_relative_imports_resolve_against_the_right_package(tmp_path: Path) -> None:
    _write(tmp_path, "robot/lpl/__init__.py", "from .job import x\nfrom .. import errors\n")
    _write(tmp_path, "robot/lpl/job.py", "from ..bbl import y\nfrom . import pose\n")
    targets = {
        name: [i.target for i in imports_of(tmp_path, tmp_path / "robot" / "lpl" / name)]
        for name in ("__init__.py", "job.py")
    }
    assert targets == {
        "__init__.py": ["robot.lpl.job", "robot.errors"],
        "job.py": ["robot.bbl", "robot.lpl.pose"],
    }


def test_the_workstation_package_leaves_its_test_harness_unloaded() -> None:
    """A server that imports ``workstation`` never loads workstation.testing; a test still finds its names there."""
    import subprocess
    import sys

    script = ("import sys, workstation\n"
              "assert 'workstation.testing' not in sys.modules, 'imported with the package'\n"
              "from workstation import running_workstation, start_workstation_process\n"
              "assert 'workstation.testing' in sys.modules\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert done.returncode == 0, done.stderr
